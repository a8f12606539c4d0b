//! One transfer through its stages, the one sequence every front end runs: `transfer`,
//! `batch`, the app's solver worker, `evaluate` and `bench`. Prepare (analysis,
//! correspondence, the problem), solve from the initial guess or warm from an earlier
//! solution (streaming each iterate to a callback that may stop it), synthesise Q_B'
//! with its feet planted and check that it moves, then report.
//!
//! ```
//! use motion_engine::{demo, job::Transfer};
//! use std::ops::ControlFlow;
//!
//! let request = demo::case_request("dog-march").unwrap();
//! let transfer = Transfer::prepare(&request).unwrap();
//! let solved = transfer.solve(None, |_| ControlFlow::Continue(())).unwrap();
//! let report = transfer.report(&solved);
//! assert!(report.converged && solved.clip.frame_count() > 1);
//! ```

pub use crate::pipeline::Solved;
use crate::pipeline::{self, PipelineError, Prepared, TransferRequest};
use crate::report::{self, TransferReport};
use crate::transfer::{Coordinations, Iterate};
use serde::Serialize;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A prepared transfer: what the panels read (`prepared`), and the stages after it.
pub struct Transfer {
    prepared: Arc<Prepared>,
}

impl Transfer {
    /// Analysis, correspondence and the problem (`pipeline::prepare`).
    pub fn prepare(request: &TransferRequest) -> Result<Transfer, PipelineError> {
        Ok(Transfer {
            prepared: Arc::new(pipeline::prepare(request)?),
        })
    }

    /// What was prepared.
    pub fn prepared(&self) -> &Prepared {
        &self.prepared
    }

    /// The prepared problem, shared (a preview thread synthesises iterates from it).
    pub fn shared(&self) -> Arc<Prepared> {
        self.prepared.clone()
    }

    /// Solves (warm from `warm` when it fits), synthesises Q_B' and checks it
    /// (`pipeline::solve_prepared`).
    pub fn solve(
        &self,
        warm: Option<Coordinations>,
        progress: impl FnMut(&Iterate) -> ControlFlow<()>,
    ) -> Result<Solved, PipelineError> {
        pipeline::solve_prepared(&self.prepared, warm, progress)
    }

    /// One job of a batch: prepares `request` and solves it from the initial guess,
    /// stopping within one iteration once `cancelled` is set (the CLI's `batch` and the
    /// app's File → Batch… run every job through this).
    pub fn run(
        request: &TransferRequest,
        cancelled: &AtomicBool,
    ) -> Result<(Transfer, Solved), JobFailure> {
        let failed = |e: PipelineError| JobFailure::Failed(e.to_string());
        let transfer = Transfer::prepare(request).map_err(failed)?;
        let solved = transfer.solve(None, |_| {
            if cancelled.load(Ordering::SeqCst) {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        });
        if cancelled.load(Ordering::SeqCst) {
            return Err(JobFailure::Cancelled);
        }
        Ok((transfer, solved.map_err(failed)?))
    }

    /// The report (ALGORITHM.md §7 and the quality section) of `solved`, with the
    /// stages' times: prepare's, and the solve's.
    pub fn report(&self, solved: &Solved) -> TransferReport {
        let mut timings = self.prepared.timings;
        timings.solve = solved.total_secs;
        report::build(&self.prepared, &solved.result, &solved.clip, timings)
    }
}

/// Why a job of a batch gave no B'.
#[derive(Clone, Debug, PartialEq)]
pub enum JobFailure {
    /// Stopped by its cancel flag before it finished: nothing to write.
    Cancelled,
    /// What went wrong, as the summary says it.
    Failed(String),
}

/// A job's line in a batch summary: how the solve ended and how B' measures against B
/// and the analogy (`TransferReport`'s locomotion and quality sections, in brief).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JobSummary {
    /// Solver iterations.
    pub iterations: usize,
    /// Whether the solve converged.
    pub converged: bool,
    /// cadence(B')/cadence(B).
    pub cadence_ratio: Option<f64>,
    /// The cadence ratio the analogy asks.
    pub cadence_target: Option<f64>,
    /// speed(B')/speed(B).
    pub speed_ratio: Option<f64>,
    /// The speed ratio the analogy asks.
    pub speed_target: Option<f64>,
    /// Mean foot skate of B' (h/s).
    pub skate_h_per_sec: Option<f64>,
    /// B''s body height over B's.
    pub height_ratio: Option<f64>,
    /// The quality warnings, one per measure off.
    pub warnings: Vec<String>,
}

impl JobSummary {
    /// The summary of a report.
    pub fn of(r: &TransferReport) -> JobSummary {
        let l = &r.locomotion;
        JobSummary {
            iterations: r.iterations,
            converged: r.converged,
            cadence_ratio: l.cadence_ratio.value,
            cadence_target: l.cadence_ratio_target.value,
            speed_ratio: l.speed_ratio.value,
            speed_target: l.speed_ratio_target.value,
            skate_h_per_sec: r.foot_skate_h_per_sec.mean,
            height_ratio: r
                .quality
                .checks
                .iter()
                .find(|c| c.measure == "height")
                .and_then(|c| c.value),
            warnings: r.quality.warnings.clone(),
        }
    }
}

/// The clip files a batch reads (BVH, glTF, GLB, FBX).
pub const CLIP_EXTENSIONS: [&str; 4] = ["bvh", "glb", "gltf", "fbx"];

/// Whether `path` names a clip file by its extension (`CLIP_EXTENSIONS`).
pub fn is_clip_file(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| CLIP_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// The clips of `inputs`: files as given, folders searched recursively (in sorted
/// order) for clip files. A path that does not exist is an error naming it.
pub fn clip_files(inputs: &[PathBuf]) -> std::io::Result<Vec<PathBuf>> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out)?;
            } else if is_clip_file(&p) {
                out.push(p);
            }
        }
        Ok(())
    }
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            walk(input, &mut files).map_err(|e| {
                std::io::Error::new(e.kind(), format!("reading folder {}: {e}", input.display()))
            })?;
        } else if input.exists() {
            files.push(input.clone());
        } else {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotFound,
                format!("A' clip {}: no such file or folder", input.display()),
            ));
        }
    }
    Ok(files)
}

/// A file-name stem made of letters, digits, `-`, `_` and `.` only (never empty, never
/// a folder's name): what a batch names its outputs after.
pub fn safe_stem(s: &str) -> String {
    let stem: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let stem = stem.trim_matches('.').to_string();
    if stem.is_empty() {
        "clip".into()
    } else {
        stem
    }
}
