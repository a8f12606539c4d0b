//! File → Batch…: the current setup (A, B, pairs, constraints, settings) over chosen A'
//! clips, on a thread of its own, through the engine's one job sequence
//! (`job::Transfer::run`, as the CLI's `batch` runs it), each B' written atomically
//! into the chosen folder. The window polls the rows once a frame; Cancel stops the job
//! under way within one solver iteration and starts no more, so the folder only ever
//! holds complete files.

use super::loading;
use super::session::ClipSource;
use crate::worker::Wake;
use motion_engine::export::gltf::onto::{default_animation_name, OntoOptions};
use motion_engine::job::{self, JobFailure, JobSummary, Transfer};
use motion_engine::pipeline::TransferRequest;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

/// How a job of the batch ended.
#[derive(Clone, Debug, PartialEq)]
pub enum RowStatus {
    /// B' written.
    Done,
    /// Why it gave no B'.
    Failed(String),
    /// Cancelled before it finished (nothing written).
    Cancelled,
}

/// One line of the summary table.
#[derive(Clone, Debug)]
pub struct BatchRow {
    /// The A' file.
    pub clip: PathBuf,
    /// The B' written.
    pub output: Option<PathBuf>,
    pub status: RowStatus,
    /// Wall time of the job (s).
    pub secs: f64,
    /// How it solved and how B' measures (a finished job).
    pub summary: Option<JobSummary>,
}

/// Export onto B's own glTF file: the options (the animation named after each A'),
/// whether B was turned from Z-up, and B's animation the default name is built on.
#[derive(Clone, Debug)]
pub struct BatchOnto {
    pub options: OntoOptions,
    pub z_up: bool,
    pub b_animation: Option<String>,
}

/// What a batch runs: the setup, the clips and where B' goes.
pub struct BatchPlan {
    /// The current setup; each job replaces its A'.
    pub request: TransferRequest,
    pub clips: Vec<PathBuf>,
    pub out_dir: PathBuf,
    /// B's file stem, the second half of each output's name.
    pub target_stem: String,
    pub onto: Option<BatchOnto>,
}

/// The Batch window's setup (the clips and the folder) and its run.
pub struct Batch {
    open: bool,
    clips: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
    run: Option<BatchRun>,
    wake: Wake,
    /// How many of the files a run would write are in the folder already, and the
    /// outputs it counted (`AppState::refresh_batch_replaces`).
    replaces: (Vec<PathBuf>, usize),
}

impl Batch {
    pub(crate) fn new(wake: Wake) -> Batch {
        Batch {
            open: false,
            clips: Vec::new(),
            out_dir: None,
            run: None,
            wake,
            replaces: (Vec::new(), 0),
        }
    }

    /// How many of the files a run would write are in its folder already (a run
    /// replaces them).
    pub fn replaces(&self) -> usize {
        self.replaces.1
    }

    /// Counts which of `outputs` exist, when they are not the ones last counted or
    /// `recount` (a batch just wrote some).
    pub(crate) fn count_replaced(&mut self, outputs: Vec<PathBuf>, recount: bool) {
        if recount || outputs != self.replaces.0 {
            let n = outputs.iter().filter(|p| p.exists()).count();
            self.replaces = (outputs, n);
        }
    }

    /// Whether the window is shown.
    pub fn is_open(&self) -> bool {
        self.open
    }

    /// The A' clips chosen, in the order they run.
    pub fn clips(&self) -> &[PathBuf] {
        &self.clips
    }

    /// Where B' goes.
    pub fn out_dir(&self) -> Option<&Path> {
        self.out_dir.as_deref()
    }

    /// The last batch run (under way or done).
    pub fn run(&self) -> Option<&BatchRun> {
        self.run.as_ref()
    }

    pub fn is_running(&self) -> bool {
        self.run.as_ref().is_some_and(BatchRun::is_running)
    }

    pub(crate) fn set_open(&mut self, open: bool) {
        self.open = open;
    }

    /// Adds files and the clip files in folders (searched recursively), each once;
    /// how many were new.
    pub(crate) fn add(&mut self, paths: &[PathBuf]) -> Result<usize, String> {
        let files = job::clip_files(paths).map_err(|e| e.to_string())?;
        let before = self.clips.len();
        for f in files {
            if !self.clips.contains(&f) {
                self.clips.push(f);
            }
        }
        Ok(self.clips.len() - before)
    }

    pub(crate) fn remove(&mut self, i: usize) {
        if i < self.clips.len() {
            self.clips.remove(i);
        }
    }

    pub(crate) fn clear(&mut self) {
        self.clips.clear();
    }

    pub(crate) fn set_out_dir(&mut self, dir: PathBuf) {
        self.out_dir = Some(dir);
    }

    /// Starts `plan`, replacing the last run's table.
    pub(crate) fn start(&mut self, plan: BatchPlan) {
        self.run = Some(BatchRun::spawn(plan, self.wake.clone()));
    }

    pub(crate) fn cancel(&self) {
        if let Some(r) = &self.run {
            r.cancel();
        }
    }

    /// The message for the status bar on the frame a batch ended.
    pub(crate) fn poll(&mut self) -> Option<String> {
        let run = self.run.as_mut()?;
        if !run.poll() {
            return None;
        }
        let (done, failed) = run.counts();
        let written = run
            .rows()
            .iter()
            .filter(|r| r.status == RowStatus::Done)
            .count();
        let cancelled = if run.is_cancelled() {
            ", cancelled"
        } else {
            ""
        };
        Some(format!(
            "Batch: {written} of {} B' written to {} ({failed} failed{cancelled}; {done} ended) in {:.1} s",
            run.total(),
            run.out_dir().display(),
            run.elapsed_secs()
        ))
    }
}

/// A batch under way or done.
pub struct BatchRun {
    total: usize,
    out_dir: PathBuf,
    rows: Arc<Mutex<Vec<BatchRow>>>,
    cancel: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
    started: Instant,
    /// Wall time of the whole batch, once done.
    finished_secs: Option<f64>,
}

impl BatchRun {
    /// Starts `plan` on a thread named `batch`.
    pub(crate) fn spawn(plan: BatchPlan, wake: Wake) -> BatchRun {
        let rows = Arc::new(Mutex::new(Vec::new()));
        let cancel = Arc::new(AtomicBool::new(false));
        let (total, out_dir) = (plan.clips.len(), plan.out_dir.clone());
        let handle = {
            let (rows, cancel) = (rows.clone(), cancel.clone());
            std::thread::Builder::new()
                .name("batch".into())
                .spawn(move || run(&plan, &rows, &cancel, &wake))
                .ok()
        };
        if handle.is_none() {
            let mut rows = rows.lock().unwrap_or_else(|e| e.into_inner());
            rows.push(BatchRow {
                clip: PathBuf::new(),
                output: None,
                status: RowStatus::Failed("could not start the batch thread".into()),
                secs: 0.0,
                summary: None,
            });
        }
        BatchRun {
            total,
            out_dir,
            rows,
            cancel,
            handle,
            started: Instant::now(),
            finished_secs: None,
        }
    }

    /// The jobs that ended so far, in the clips' order.
    pub fn rows(&self) -> Vec<BatchRow> {
        self.rows.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Jobs in all.
    pub fn total(&self) -> usize {
        self.total
    }

    /// The folder B' goes to.
    pub fn out_dir(&self) -> &Path {
        &self.out_dir
    }

    /// Jobs ended and, of those, failed.
    pub fn counts(&self) -> (usize, usize) {
        let rows = self.rows.lock().unwrap_or_else(|e| e.into_inner());
        let failed = rows
            .iter()
            .filter(|r| matches!(r.status, RowStatus::Failed(_)))
            .count();
        (rows.len(), failed)
    }

    pub fn is_running(&self) -> bool {
        self.handle.as_ref().is_some_and(|h| !h.is_finished())
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }

    /// Seconds since the start, or of the whole batch once done.
    pub fn elapsed_secs(&self) -> f64 {
        self.finished_secs
            .unwrap_or_else(|| self.started.elapsed().as_secs_f64())
    }

    /// Seconds left at the pace so far (after the first job ends).
    pub fn eta_secs(&self) -> Option<f64> {
        let (done, _) = self.counts();
        (done > 0 && done < self.total && self.is_running())
            .then(|| self.elapsed_secs() / done as f64 * (self.total - done) as f64)
    }

    /// Stops the job under way within one iteration, and starts no more.
    pub(crate) fn cancel(&self) {
        self.cancel.store(true, Ordering::SeqCst);
    }

    /// Notes the end once the thread is done; true on the frame it ended.
    pub(crate) fn poll(&mut self) -> bool {
        if self.finished_secs.is_some() || self.is_running() {
            return false;
        }
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        self.finished_secs = Some(self.started.elapsed().as_secs_f64());
        true
    }

    /// Waits for the thread (tests, and the app's exit).
    pub fn wait(&mut self) {
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        self.poll();
    }
}

impl Drop for BatchRun {
    fn drop(&mut self) {
        self.cancel();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The file each clip's B' is written to in `out_dir`: `<clip>__<B>.glb`, with `_2`,
/// `_3`… where clips share a stem.
pub fn output_paths(clips: &[PathBuf], target_stem: &str, out_dir: &Path) -> Vec<PathBuf> {
    let mut names = std::collections::HashMap::new();
    clips
        .iter()
        .map(|clip| {
            let stem = job::safe_stem(
                &clip
                    .file_stem()
                    .map(|s| s.to_string_lossy())
                    .unwrap_or_default(),
            );
            let mut name = format!("{stem}__{target_stem}");
            let count = names.entry(name.clone()).or_insert(0);
            *count += 1;
            if *count > 1 {
                name = format!("{name}_{count}");
            }
            out_dir.join(format!("{name}.glb"))
        })
        .collect()
}

/// The batch thread: every clip in order, one row each (the ones a cancel kept from
/// starting say so).
fn run(plan: &BatchPlan, rows: &Mutex<Vec<BatchRow>>, cancel: &AtomicBool, wake: &Wake) {
    let outputs = output_paths(&plan.clips, &plan.target_stem, &plan.out_dir);
    for (clip, output) in plan.clips.iter().zip(outputs) {
        let started = Instant::now();
        let row = if cancel.load(Ordering::SeqCst) {
            cancelled_row(clip)
        } else {
            run_one(plan, clip, output, cancel)
        };
        let row = BatchRow {
            secs: started.elapsed().as_secs_f64(),
            ..row
        };
        rows.lock().unwrap_or_else(|e| e.into_inner()).push(row);
        wake();
    }
}

fn cancelled_row(clip: &Path) -> BatchRow {
    BatchRow {
        clip: clip.to_path_buf(),
        output: None,
        status: RowStatus::Cancelled,
        secs: 0.0,
        summary: None,
    }
}

/// Reads `clip`, transfers it and writes B' to `output`.
fn run_one(plan: &BatchPlan, clip: &Path, output: PathBuf, cancel: &AtomicBool) -> BatchRow {
    let failed = |e: String| BatchRow {
        status: RowStatus::Failed(e),
        ..cancelled_row(clip)
    };
    let loaded = match loading::load_file(&ClipSource::file(clip.to_path_buf())) {
        Ok(l) => l,
        Err(e) => return failed(format!("{e:#}")),
    };
    let mut request = plan.request.clone();
    request.source_new = (*loaded.clip).clone();
    let (transfer, solved) = match Transfer::run(&request, cancel) {
        Ok(done) => done,
        Err(JobFailure::Cancelled) => return cancelled_row(clip),
        Err(JobFailure::Failed(e)) => return failed(e),
    };
    let written = match &plan.onto {
        Some(onto) => {
            let options = OntoOptions {
                animation_name: default_animation_name(
                    onto.b_animation.as_deref(),
                    &loaded.clip.name,
                ),
                ..onto.options.clone()
            };
            // B was turned from Z-up on load: its file is not.
            let clip = if onto.z_up {
                solved.clip.turned_about_x(std::f64::consts::FRAC_PI_2)
            } else {
                solved.clip.clone()
            };
            motion_engine::export::write_clip_onto(&output, &clip, Some(&options))
        }
        None => motion_engine::export::write_clip(&output, &solved.clip),
    };
    if let Err(e) = written {
        return failed(format!("writing {}: {e}", output.display()));
    }
    BatchRow {
        clip: clip.to_path_buf(),
        output: Some(output),
        status: RowStatus::Done,
        secs: 0.0,
        summary: Some(JobSummary::of(&transfer.report(&solved))),
    }
}
