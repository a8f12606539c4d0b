//! `batch`: one setup (A, one or more B, the settings, pairs and constraints) over many
//! A' clips. Every A' goes onto every B; A and each B are read once per run and shared
//! by the jobs, each A' is read once for all its B. The jobs run on `--jobs` threads,
//! each output is written atomically, and `summary.jsonl` / `summary.csv` hold one line
//! per job: its inputs, status and cause, iterations, time and the quality measures
//! with their warnings. A re-run skips a job whose output is there and whose inputs and
//! settings hash as before; `--shard K/N` keeps every N-th job for a job runner to fan
//! out, and `--merge` joins the shards' summaries. Ctrl-C stops after the running jobs,
//! leaving only complete outputs.

use super::commands::{load_arg, read_json, ClipArg};
use super::settings::{positive, time_range, TransferSettingsArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use motion_engine::clip::Clip;
use motion_engine::constraints::PoseConstraint;
use motion_engine::correspondence::ManualPair;
use motion_engine::export::gltf::onto::{default_name_for, OntoOptions};
use motion_engine::export::{self, is_gltf};
use motion_engine::import::{import_clip, ImportOptions};
use motion_engine::job::{self, safe_stem, JobFailure, JobSummary, Transfer};
use motion_engine::pipeline::{PipelineSettings, TransferRequest};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The clip formats a folder of A' clips is searched for.

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("work").required(true).args(["source", "session", "merge"])))]
pub struct BatchArgs {
    /// Q_A: the source character's example motion, shared by every job.
    #[arg(long, value_name = "A", help_heading = "Clips", requires = "targets")]
    source: Option<PathBuf>,
    /// A target character with its example motion (repeat for several); every A' goes
    /// onto each.
    #[arg(long = "target", value_name = "B", help_heading = "Clips")]
    targets: Vec<PathBuf>,
    /// The animation of A to read (glTF/FBX), by name or index.
    #[arg(long, value_name = "N", help_heading = "Clips")]
    source_animation: Option<String>,
    /// The animation of B to read (glTF/FBX), by name or index: once for every B, or
    /// once per --target, in their order.
    #[arg(long, value_name = "N", help_heading = "Clips")]
    target_animation: Vec<String>,
    /// Use only this part of A, in seconds.
    #[arg(long, value_name = "S:E", value_parser = time_range, help_heading = "Clips")]
    source_range: Option<(f64, f64)>,
    /// Use only this part of B, in seconds: once for every B, or once per --target, in
    /// their order.
    #[arg(long, value_name = "S:E", value_parser = time_range, help_heading = "Clips")]
    target_range: Vec<(f64, f64)>,
    /// Metres per file unit for every clip, overriding the format's.
    #[arg(long, value_name = "M", value_parser = positive, help_heading = "Clips")]
    units_m: Option<f64>,
    /// Manual marker pairs for every job (as `correspond --out` writes).
    #[arg(long, value_name = "pairs.json", help_heading = "Clips")]
    pairs: Option<PathBuf>,
    /// Pose constraints for every job.
    #[arg(long, value_name = "constraints.json", help_heading = "Clips")]
    constraints: Option<PathBuf>,
    /// Take A, B, the pairs, the part map, the constraints and the settings from a
    /// session saved by the app (File → Save session).
    #[arg(long, value_name = "FILE", help_heading = "Clips", conflicts_with_all = ["source", "targets", "pairs", "constraints", "source_animation", "target_animation"])]
    session: Option<PathBuf>,
    /// Take every animation of each A' file that moves (glTF/FBX), not only the first.
    #[arg(long, help_heading = "Jobs")]
    all_animations: bool,
    /// The A' jobs, one per line: CSV with a header `file,animation,range,output`
    /// (animation, range S:E and output name may be empty), or JSON lines with those
    /// keys. Relative files are read from the manifest's folder.
    #[arg(long, value_name = "FILE", help_heading = "Jobs")]
    manifest: Option<PathBuf>,
    /// Parallel jobs (default: the machine's cores).
    #[arg(long, value_name = "N", help_heading = "Jobs", value_parser = clap::value_parser!(u32).range(1..))]
    jobs: Option<u32>,
    /// Run only the K-th of N deterministic shares of the jobs (1 ≤ K ≤ N).
    #[arg(long, value_name = "K/N", value_parser = shard, help_heading = "Jobs")]
    shard: Option<(usize, usize)>,
    /// Join the summaries of the shards written in these folders (the positional
    /// arguments) into --out-dir's summary.jsonl and summary.csv.
    #[arg(long, help_heading = "Jobs")]
    merge: bool,
    #[command(flatten, next_help_heading = "Settings")]
    settings: TransferSettingsArgs,
    /// Where B' files and the summary go (created if missing).
    #[arg(long, value_name = "DIR", help_heading = "Output")]
    out_dir: PathBuf,
    /// Write B' as .bvh instead of .glb (a glTF B's .glb holds B's own file with B'
    /// added).
    #[arg(long, help_heading = "Output")]
    bvh: bool,
    /// Print no progress.
    #[arg(long, help_heading = "Output")]
    quiet: bool,
    /// A' clips: files, or folders searched (recursively) for .bvh, .glb, .gltf and
    /// .fbx files. With --merge: the shards' output folders.
    #[arg(value_name = "A'_CLIPS")]
    inputs: Vec<PathBuf>,
}

/// `K/N`, 1 ≤ K ≤ N.
fn shard(s: &str) -> Result<(usize, usize), String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("'{s}' is not K/N (as 2/8)"))?;
    let k: usize = k
        .trim()
        .parse()
        .map_err(|_| format!("'{k}' is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .map_err(|_| format!("'{n}' is not a number"))?;
    if n == 0 || k == 0 || k > n {
        return Err(format!("shard {k}/{n}: need 1 ≤ K ≤ N"));
    }
    Ok((k, n))
}

/// One A' clip to transfer: a file, which of its animations, which part, and the
/// stem of its outputs.
#[derive(Clone, Debug, PartialEq)]
struct ClipItem {
    file: PathBuf,
    animation: Option<String>,
    range: Option<(f64, f64)>,
    output: Option<String>,
}

/// A manifest line.
#[derive(Debug, Deserialize)]
struct ManifestLine {
    file: PathBuf,
    #[serde(default)]
    animation: Option<String>,
    #[serde(default)]
    range: Option<String>,
    #[serde(default)]
    output: Option<String>,
}

/// One line of the summary.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct JobRecord {
    /// The job's place in the whole batch (the same in every shard).
    pub job: usize,
    /// A' file.
    pub source_new: String,
    /// A' animation asked for, if any.
    pub animation: Option<String>,
    /// A' range, `S:E`, if any.
    pub range: Option<String>,
    /// B file.
    pub target: String,
    /// B' file written (relative to the output folder).
    pub output: String,
    /// `ok`, `failed`, `cancelled` or `skipped` (complete from an earlier run).
    pub status: String,
    /// The cause of a failure.
    pub error: Option<String>,
    /// Solver iterations.
    pub iterations: Option<usize>,
    /// Whether the solve converged.
    pub converged: Option<bool>,
    /// Wall time of the job (s).
    pub secs: f64,
    /// cadence(B')/cadence(B) and what the analogy asks.
    pub cadence_ratio: Option<f64>,
    /// See `cadence_ratio`.
    pub cadence_target: Option<f64>,
    /// speed(B')/speed(B) and what the analogy asks.
    pub speed_ratio: Option<f64>,
    /// See `speed_ratio`.
    pub speed_target: Option<f64>,
    /// Mean foot skate of B' (h/s).
    pub skate_h_per_sec: Option<f64>,
    /// B''s body height over B's.
    pub height_ratio: Option<f64>,
    /// The quality warnings, one per measure off.
    pub warnings: Vec<String>,
    /// Hash of the inputs' bytes, the job's choices and the settings.
    pub hash: String,
}

const CSV_COLUMNS: [&str; 19] = [
    "job",
    "source_new",
    "animation",
    "range",
    "target",
    "output",
    "status",
    "error",
    "iterations",
    "converged",
    "secs",
    "cadence_ratio",
    "cadence_target",
    "speed_ratio",
    "speed_target",
    "skate_h_per_sec",
    "height_ratio",
    "warnings",
    "hash",
];

impl JobRecord {
    fn csv_row(&self) -> String {
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.4}"));
        let fields = [
            self.job.to_string(),
            self.source_new.clone(),
            self.animation.clone().unwrap_or_default(),
            self.range.clone().unwrap_or_default(),
            self.target.clone(),
            self.output.clone(),
            self.status.clone(),
            self.error.clone().unwrap_or_default(),
            self.iterations.map_or(String::new(), |i| i.to_string()),
            self.converged.map_or(String::new(), |c| c.to_string()),
            format!("{:.3}", self.secs),
            opt(self.cadence_ratio),
            opt(self.cadence_target),
            opt(self.speed_ratio),
            opt(self.speed_target),
            opt(self.skate_h_per_sec),
            opt(self.height_ratio),
            self.warnings.join("; "),
            self.hash.clone(),
        ];
        fields
            .iter()
            .map(|f| csv_field(f))
            .collect::<Vec<_>>()
            .join(",")
    }

    fn succeeded(&self) -> bool {
        self.status == "ok" || self.status == "skipped"
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Splits one CSV line into fields (quotes as `csv_field` writes them).
fn csv_split(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                fields.last_mut().unwrap().push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(String::new()),
            (c, _) => fields.last_mut().unwrap().push(c),
        }
    }
    fields
}

/// 64-bit FNV-1a: a hash that is the same on every run and machine.
#[derive(Clone, Copy)]
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn bytes(mut self, bytes: &[u8]) -> Fnv {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        // A separator, so that ("ab", "c") and ("a", "bc") differ.
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        self
    }

    fn hex(self) -> String {
        format!("{:016x}", self.0)
    }
}

/// The hash of a file's bytes (a file that cannot be read hashes its error).
fn file_hash(path: &Path) -> Fnv {
    match std::fs::read(path) {
        Ok(bytes) => Fnv::new().bytes(&bytes),
        Err(e) => Fnv::new().bytes(e.to_string().as_bytes()),
    }
}

/// A manifest's output name, which must stay in the output folder: a plain file name
/// (no folder, no `..`), its extension dropped.
fn output_stem(name: &str) -> Result<String, String> {
    let path = Path::new(name);
    let plain = path.components().count() == 1
        && matches!(
            path.components().next(),
            Some(std::path::Component::Normal(_))
        );
    if !plain || name.contains(['/', '\\']) {
        return Err(format!(
            "output name '{name}' is not a plain file name: outputs stay in --out-dir"
        ));
    }
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or(name);
    Ok(safe_stem(stem))
}

fn manifest_items(path: &Path) -> Result<Vec<ClipItem>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("--manifest {}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("jsonl") || e.eq_ignore_ascii_case("json"));
    let mut lines: Vec<ManifestLine> = Vec::new();
    let mut rows = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    if json {
        for (i, line) in rows {
            lines.push(serde_json::from_str(line).with_context(|| {
                format!(
                    "--manifest {} line {}: not a JSON object of file, animation, range, output",
                    path.display(),
                    i + 1
                )
            })?);
        }
    } else {
        let header: Vec<String> = rows
            .next()
            .map(|(_, h)| {
                csv_split(h)
                    .iter()
                    .map(|f| f.trim().to_ascii_lowercase())
                    .collect()
            })
            .unwrap_or_default();
        let column = |name: &str| header.iter().position(|h| h == name);
        let Some(file_col) = column("file") else {
            bail!(
                "--manifest {}: the CSV header has no 'file' column (file,animation,range,output)",
                path.display()
            );
        };
        for (_, line) in rows {
            let f = csv_split(line);
            let get = |name: &str| {
                column(name)
                    .and_then(|c| f.get(c))
                    .map(|s| s.trim().to_string())
                    .filter(|s| !s.is_empty())
            };
            lines.push(ManifestLine {
                file: PathBuf::from(f.get(file_col).map_or("", |s| s.trim())),
                animation: get("animation"),
                range: get("range"),
                output: get("output"),
            });
        }
    }
    lines
        .into_iter()
        .enumerate()
        .map(|(i, l)| {
            let range = l
                .range
                .as_deref()
                .map(time_range)
                .transpose()
                .map_err(|e| {
                    anyhow::anyhow!("--manifest {} entry {}: range {e}", path.display(), i + 1)
                })?;
            Ok(ClipItem {
                file: if l.file.is_absolute() {
                    l.file
                } else {
                    base.join(l.file)
                },
                animation: l.animation,
                range,
                output: l.output,
            })
        })
        .collect()
}

/// The A' items: the manifest's, or the inputs' files, each animation that moves
/// with `--all-animations`.
fn clip_items(a: &BatchArgs) -> Result<Vec<ClipItem>> {
    let mut items = match &a.manifest {
        Some(m) => manifest_items(m)?,
        None => Vec::new(),
    };
    for file in job::clip_files(&a.inputs)? {
        let animations = if a.all_animations
            && !file
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("bvh"))
        {
            let options = ImportOptions {
                metres_per_unit: a.units_m,
                ..ImportOptions::default()
            };
            match import_clip(&file, &options) {
                Ok(imported) if imported.animations.len() > 1 => {
                    let moving = motion_engine::import::moving_animations(&file, &options);
                    let still: Vec<&String> = imported
                        .animations
                        .iter()
                        .filter(|n| !moving.contains(n))
                        .collect();
                    if !still.is_empty() && !a.quiet {
                        eprintln!(
                            "note: {}: animations that do not move are left out: {}",
                            file.display(),
                            still
                                .iter()
                                .map(|s| s.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        );
                    }
                    // A file whose animations all hold still is one job that fails
                    // with that cause, not nothing.
                    if moving.is_empty() {
                        vec![None]
                    } else {
                        moving.into_iter().map(Some).collect()
                    }
                }
                _ => vec![None],
            }
        } else {
            vec![None]
        };
        for animation in animations {
            items.push(ClipItem {
                file: file.clone(),
                animation,
                range: None,
                output: None,
            });
        }
    }
    if items.is_empty() {
        bail!(
            "no A' clips: give files or folders holding .bvh, .glb, .gltf or .fbx, or --manifest"
        );
    }
    Ok(items)
}

/// A B as every job shares it: read once.
struct Target {
    path: PathBuf,
    clip: Option<Arc<Clip>>,
    animation: Option<String>,
    error: Option<String>,
    hash: Fnv,
}

/// One job: an A' item onto a B.
struct JobSpec {
    job: usize,
    item: usize,
    target: usize,
    output: PathBuf,
    output_name: String,
    hash: String,
}

/// The batch's fixed inputs, shared by the worker threads.
struct Shared<'a> {
    args: &'a BatchArgs,
    source: Arc<Clip>,
    targets: Vec<Target>,
    items: Vec<ClipItem>,
    settings: PipelineSettings,
    pairs: Vec<ManualPair>,
    constraints: Vec<PoseConstraint>,
    target_has_example: bool,
    cancelled: &'a AtomicBool,
}

/// One clip of the setup: its file and how to read it.
#[derive(Debug)]
struct SetupClip {
    /// Where it came from, for errors (`--source`, `the session's A`).
    flag: &'static str,
    path: PathBuf,
    animation: Option<String>,
    units_m: Option<f64>,
    z_up: bool,
    /// The part of the take a session's slot reads (`--source-range` /
    /// `--target-range` override it).
    range: Option<(f64, f64)>,
}

/// What every job shares: A, the B's, pairs, constraints and settings, from the flags
/// or from a session saved by the app.
struct Setup {
    source: SetupClip,
    targets: Vec<SetupClip>,
    pairs: Vec<ManualPair>,
    constraints: Vec<PoseConstraint>,
    settings: PipelineSettings,
    target_has_example: bool,
}

impl Setup {
    fn of(a: &BatchArgs) -> Result<Setup> {
        let Some(path) = &a.session else {
            let source = a
                .source
                .clone()
                .expect("clap requires --source or --session");
            if a.targets.is_empty() {
                bail!("batch needs at least one --target");
            }
            let mut settings = a.settings.resolve();
            a.settings.correspondence.read_part_map(&mut settings)?;
            let n = a.targets.len();
            let animations = per_target("--target-animation", &a.target_animation, n)?;
            let ranges = per_target("--target-range", &a.target_range, n)?;
            let clip = |flag, path: &PathBuf, animation: &Option<String>, range| SetupClip {
                flag,
                path: path.clone(),
                animation: animation.clone(),
                units_m: a.units_m,
                z_up: false,
                range,
            };
            return Ok(Setup {
                source: clip("--source", &source, &a.source_animation, None),
                targets: a
                    .targets
                    .iter()
                    .zip(animations.iter().zip(&ranges))
                    .map(|(t, (animation, range))| clip("--target", t, animation, *range))
                    .collect(),
                pairs: match &a.pairs {
                    Some(p) => read_json("--pairs", p)?,
                    None => Vec::new(),
                },
                constraints: match &a.constraints {
                    Some(p) => read_json("--constraints", p)?,
                    None => Vec::new(),
                },
                settings,
                target_has_example: true,
            });
        };
        // The session's settings are the setup: a setting flag beside it would be
        // silently lost, so it is refused.
        if a.settings.resolve() != PipelineSettings::default()
            || a.settings.correspondence.part_map.is_some()
        {
            bail!("--session {}: the settings come from the session; leave out the setting flags (or save the session again with them)", path.display());
        }
        let session = motion_app::state::session::Session::load(path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        let clip = |i: usize, flag: &'static str, what: &str| -> Result<SetupClip> {
            use motion_app::state::session::ClipOrigin;
            let source = session.slots[i]
                .as_ref()
                .ok_or_else(|| anyhow::anyhow!("--session {}: it has no {what}", path.display()))?;
            let file = match &source.origin {
                ClipOrigin::File { path: p } if p.is_absolute() => p.clone(),
                ClipOrigin::File { path: p } => base.join(p),
                ClipOrigin::DemoCase { case } => bail!(
                    "--session {}: its {what} is the demo case {case}, not a file; batch runs on files",
                    path.display()
                ),
            };
            Ok(SetupClip {
                flag,
                path: file,
                animation: source.animation.clone(),
                units_m: source.metres_per_unit.or(a.units_m),
                z_up: source.z_up,
                range: source.range_secs,
            })
        };
        let d = &session.document;
        let mut target = clip(2, "the session's B", "target (B)")?;
        // The session has one B: a --target-range given once replaces its part.
        if let Some(range) = per_target("--target-range", &a.target_range, 1)?[0] {
            target.range = Some(range);
        }
        Ok(Setup {
            source: clip(0, "the session's A", "source example (A)")?,
            targets: vec![target],
            pairs: d.pairs.clone(),
            constraints: d.constraints.clone(),
            settings: d.settings.clone(),
            target_has_example: d.target_has_example,
        })
    }
}

/// A per-target flag's values for `n` targets: none, one for every target, or one per
/// target in their order; any other count is an error saying so.
fn per_target<T: Clone>(flag: &str, values: &[T], n: usize) -> Result<Vec<Option<T>>> {
    match values.len() {
        0 => Ok(vec![None; n]),
        1 => Ok(vec![Some(values[0].clone()); n]),
        k if k == n => Ok(values.iter().cloned().map(Some).collect()),
        k => bail!(
            "{flag} is given {k} times for {n} --target: give it once (for every B) or once per --target, in their order"
        ),
    }
}

fn range_text(r: Option<(f64, f64)>) -> Option<String> {
    r.map(|(s, e)| format!("{s}:{e}"))
}

/// `batch`.
pub fn run(a: &BatchArgs) -> Result<i32> {
    if a.merge {
        return merge(a);
    }
    let started = Instant::now();
    let setup = Setup::of(a)?;
    std::fs::create_dir_all(&a.out_dir)
        .with_context(|| format!("--out-dir {}: cannot be created", a.out_dir.display()))?;
    let items = clip_items(a)?;
    let source = load_arg(
        &ClipArg {
            flag: setup.source.flag,
            path: &setup.source.path,
            animation: setup.source.animation.as_ref(),
            range: a.source_range.or(setup.source.range),
            must_move: true,
            z_up: setup.source.z_up,
        },
        setup.source.units_m,
    )?
    .clip;
    let (settings, pairs, constraints) = (setup.settings, setup.pairs, setup.constraints);
    // Everything every job shares goes into each job's hash.
    let common = Fnv::new()
        .bytes(env!("CARGO_PKG_VERSION").as_bytes())
        .bytes(&file_hash(&setup.source.path).0.to_le_bytes())
        .bytes(format!("{:?}{:?}", setup.source, a.source_range).as_bytes())
        .bytes(format!("{:?}{:?}{}", a.target_range, a.units_m, a.bvh).as_bytes())
        .bytes(format!("{}", setup.target_has_example).as_bytes())
        .bytes(serde_json::to_string(&settings)?.as_bytes())
        .bytes(serde_json::to_string(&pairs)?.as_bytes())
        .bytes(serde_json::to_string(&constraints)?.as_bytes());
    let targets: Vec<Target> = setup
        .targets
        .iter()
        .map(|t| {
            let loaded = load_arg(
                &ClipArg {
                    flag: t.flag,
                    path: &t.path,
                    animation: t.animation.as_ref(),
                    range: t.range,
                    must_move: setup.target_has_example,
                    z_up: t.z_up,
                },
                t.units_m,
            );
            let (clip, animation, error) = match loaded {
                Ok(l) => (Some(Arc::new(l.clip)), l.animation, None),
                Err(e) => (None, None, Some(format!("{e:#}"))),
            };
            Target {
                path: t.path.clone(),
                clip,
                animation,
                error,
                hash: file_hash(&t.path).bytes(format!("{t:?}").as_bytes()),
            }
        })
        .collect();
    // The jobs, in a fixed order: each A' item onto each B.
    let mut jobs = Vec::new();
    let mut names: HashMap<String, usize> = HashMap::new();
    let b_stems: Vec<String> = targets
        .iter()
        .map(|t| {
            safe_stem(
                &t.path
                    .file_stem()
                    .map(|s| s.to_string_lossy())
                    .unwrap_or_default(),
            )
        })
        .collect();
    let mut bad_names: BTreeMap<usize, String> = BTreeMap::new();
    for (i, item) in items.iter().enumerate() {
        let stem = match &item.output {
            Some(o) => match output_stem(o) {
                Ok(s) => s,
                Err(e) => {
                    bad_names.insert(i, e);
                    format!("job{i}")
                }
            },
            None => {
                let mut s = safe_stem(
                    &item
                        .file
                        .file_stem()
                        .map(|s| s.to_string_lossy())
                        .unwrap_or_default(),
                );
                if let Some(anim) = &item.animation {
                    s = format!("{s}-{}", safe_stem(anim));
                }
                if let Some(r) = item.range {
                    s = format!("{s}-{}", safe_stem(&format!("{}-{}", r.0, r.1)));
                }
                s
            }
        };
        let item_hash = common
            .bytes(&file_hash(&item.file).0.to_le_bytes())
            .bytes(format!("{:?}{:?}", item.animation, item.range).as_bytes());
        for (t, target) in targets.iter().enumerate() {
            let mut name = if targets.len() > 1 || item.output.is_none() {
                format!("{stem}__{}", b_stems[t])
            } else {
                stem.clone()
            };
            let count = names.entry(name.clone()).or_insert(0);
            *count += 1;
            if *count > 1 {
                name = format!("{name}_{count}");
            }
            let file_name = format!("{name}.{}", if a.bvh { "bvh" } else { "glb" });
            jobs.push(JobSpec {
                job: jobs.len(),
                item: i,
                target: t,
                output: a.out_dir.join(&file_name),
                output_name: file_name,
                hash: item_hash.bytes(&target.hash.0.to_le_bytes()).hex(),
            });
        }
    }
    let total_jobs = jobs.len();
    if let Some((k, n)) = a.shard {
        jobs.retain(|j| j.job % n == k - 1);
    }
    // What an earlier run left complete.
    let summary_name = summary_stem(a.shard);
    let previous: HashMap<usize, JobRecord> =
        read_records(&a.out_dir.join(format!("{summary_name}.jsonl")))
            .unwrap_or_default()
            .into_iter()
            .map(|r| (r.job, r))
            .collect();
    install_ctrlc();
    let cancelled = &CANCELLED;
    let shared = Shared {
        args: a,
        source: Arc::new(source),
        targets,
        items,
        settings,
        pairs,
        constraints,
        target_has_example: setup.target_has_example,
        cancelled,
    };
    let workers = a
        .jobs
        .map(|j| j as usize)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(jobs.len().max(1));
    // The cores the jobs leave to each solve's own threads (none when they fill them).
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    motion_engine::transfer::set_solve_threads(Some((cores / workers).max(1)));
    let progress = BatchProgress::new(jobs.len(), a.quiet);
    let records: Mutex<Vec<JobRecord>> = Mutex::new(Vec::new());
    // Jobs grouped by A' item, so that each A' is read once for all its B.
    let mut groups: Vec<Vec<&JobSpec>> = Vec::new();
    for job in &jobs {
        match groups.last_mut() {
            Some(g) if g[0].item == job.item => g.push(job),
            _ => groups.push(vec![job]),
        }
    }
    let next = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let g = next.fetch_add(1, Ordering::SeqCst);
                let Some(group) = groups.get(g) else { break };
                let mut source_new: Option<Result<Arc<Clip>, String>> = None;
                for job in group {
                    let record = if let Some(done) = previous
                        .get(&job.job)
                        .filter(|r| r.succeeded() && r.hash == job.hash && job.output.is_file())
                    {
                        JobRecord {
                            status: "skipped".into(),
                            ..done.clone()
                        }
                    } else if let Some(e) = bad_names.get(&job.item) {
                        failed_record(&shared, job, e.clone(), 0.0)
                    } else if cancelled.load(Ordering::SeqCst) {
                        JobRecord {
                            status: "cancelled".into(),
                            ..failed_record(&shared, job, "cancelled (Ctrl-C)".into(), 0.0)
                        }
                    } else {
                        let a2 =
                            source_new.get_or_insert_with(|| load_source_new(&shared, job.item));
                        run_one(&shared, job, a2.clone())
                    };
                    progress.done(&record);
                    records.lock().unwrap().push(record);
                }
            });
        }
    });
    progress.finish();
    let mut records = records.into_inner().unwrap();
    records.sort_by_key(|r| r.job);
    write_summary(&a.out_dir, &summary_name, &records)?;
    let failed = records.iter().filter(|r| !r.succeeded()).count();
    let skipped = records.iter().filter(|r| r.status == "skipped").count();
    if !a.quiet {
        eprintln!(
            "batch: {} of {} jobs{}: {} done, {} skipped (complete already), {} failed, in {:.1} s on {} thread(s); peak memory {}; summary in {}",
            records.len(),
            total_jobs,
            a.shard.map_or(String::new(), |(k, n)| format!(" (shard {k}/{n})")),
            records.len() - failed - skipped,
            skipped,
            failed,
            started.elapsed().as_secs_f64(),
            workers,
            peak_memory().map_or("unknown".into(), |mb| format!("{mb:.0} MB")),
            a.out_dir.join(format!("{summary_name}.csv")).display()
        );
        for r in records.iter().filter(|r| !r.succeeded()) {
            eprintln!(
                "  failed: job {} ({} onto {}): {}",
                r.job,
                r.source_new,
                r.target,
                r.error.as_deref().unwrap_or("")
            );
        }
    }
    Ok(if failed == 0 { 0 } else { 1 })
}

fn summary_stem(shard: Option<(usize, usize)>) -> String {
    match shard {
        Some((k, n)) => format!("summary-{k}-of-{n}"),
        None => "summary".into(),
    }
}

/// Set by Ctrl-C: no job starts after it, the running ones finish and are written.
static CANCELLED: AtomicBool = AtomicBool::new(false);

/// Installs the Ctrl-C handler (once per process; a process that has one already, as
/// a test harness may, keeps it).
fn install_ctrlc() {
    let _ = ctrlc::set_handler(|| {
        eprintln!("batch: Ctrl-C: finishing the running jobs, starting no more");
        CANCELLED.store(true, Ordering::SeqCst);
    });
}

fn base_record(shared: &Shared, job: &JobSpec) -> JobRecord {
    let item = &shared.items[job.item];
    JobRecord {
        job: job.job,
        source_new: item.file.display().to_string(),
        animation: item.animation.clone(),
        range: range_text(item.range),
        target: shared.targets[job.target].path.display().to_string(),
        output: job.output_name.clone(),
        hash: job.hash.clone(),
        ..JobRecord::default()
    }
}

fn failed_record(shared: &Shared, job: &JobSpec, error: String, secs: f64) -> JobRecord {
    JobRecord {
        status: "failed".into(),
        error: Some(error),
        secs,
        ..base_record(shared, job)
    }
}

/// Reads the A' of item `i` (once for all its B).
fn load_source_new(shared: &Shared, i: usize) -> Result<Arc<Clip>, String> {
    let item = &shared.items[i];
    load_arg(
        &ClipArg {
            flag: "A'",
            path: &item.file,
            animation: item.animation.as_ref(),
            range: item.range,
            must_move: true,
            z_up: false,
        },
        shared.args.units_m,
    )
    .map(|l| Arc::new(l.clip))
    .map_err(|e| format!("{e:#}"))
}

/// Solves one job and writes its B' atomically; every failure is a record.
fn run_one(shared: &Shared, job: &JobSpec, source_new: Result<Arc<Clip>, String>) -> JobRecord {
    let started = Instant::now();
    let target = &shared.targets[job.target];
    let fail = |e: String| failed_record(shared, job, e, started.elapsed().as_secs_f64());
    let source_new = match source_new {
        Ok(c) => c,
        Err(e) => return fail(e),
    };
    let Some(b) = &target.clip else {
        return fail(target.error.clone().unwrap_or_default());
    };
    let request = TransferRequest {
        source: (*shared.source).clone(),
        source_new: (*source_new).clone(),
        target: (**b).clone(),
        target_has_example: shared.target_has_example,
        pairs: shared.pairs.clone(),
        constraints: shared.constraints.clone(),
        settings: shared.settings.clone(),
    };
    let (transfer, solved) = match Transfer::run(&request, shared.cancelled) {
        Ok(done) => done,
        Err(JobFailure::Cancelled) => {
            return JobRecord {
                status: "cancelled".into(),
                ..fail("cancelled (Ctrl-C) before it finished: nothing written".into())
            }
        }
        Err(JobFailure::Failed(e)) => return fail(e),
    };
    let onto = if is_gltf(&target.path) && !shared.args.bvh {
        match default_name_for(&target.path, target.animation.as_deref(), &source_new.name) {
            Ok(animation_name) => Some(OntoOptions {
                original: target.path.clone(),
                original_animation: target.animation.clone(),
                animation_name,
                keep_other_animations: true,
            }),
            Err(e) => return fail(e.to_string()),
        }
    } else {
        None
    };
    if let Err(e) = export::write_clip_onto(&job.output, &solved.clip, onto.as_ref()) {
        return fail(format!("writing {}: {e}", job.output.display()));
    }
    let r = JobSummary::of(&transfer.report(&solved));
    JobRecord {
        status: "ok".into(),
        iterations: Some(r.iterations),
        converged: Some(r.converged),
        secs: started.elapsed().as_secs_f64(),
        cadence_ratio: r.cadence_ratio,
        cadence_target: r.cadence_target,
        speed_ratio: r.speed_ratio,
        speed_target: r.speed_target,
        skate_h_per_sec: r.skate_h_per_sec,
        height_ratio: r.height_ratio,
        warnings: r.warnings,
        ..base_record(shared, job)
    }
}

/// Writes `DIR/STEM.jsonl` and `DIR/STEM.csv`, each atomically.
fn write_summary(dir: &Path, stem: &str, records: &[JobRecord]) -> Result<()> {
    let mut jsonl = String::new();
    for r in records {
        jsonl.push_str(&serde_json::to_string(r)?);
        jsonl.push('\n');
    }
    let mut csv = CSV_COLUMNS.join(",");
    csv.push('\n');
    for r in records {
        csv.push_str(&r.csv_row());
        csv.push('\n');
    }
    for (ext, text) in [("jsonl", jsonl), ("csv", csv)] {
        let path = dir.join(format!("{stem}.{ext}"));
        export::write_atomically(&path, text.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn read_records(path: &Path) -> Result<Vec<JobRecord>> {
    let text = std::fs::read_to_string(path)?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            serde_json::from_str(l)
                .with_context(|| format!("{}: not a summary line", path.display()))
        })
        .collect()
}

/// `batch --merge`: the shards' summaries (every `summary-K-of-N.jsonl` in the given
/// folders) joined in job order into `--out-dir`'s summary.
fn merge(a: &BatchArgs) -> Result<i32> {
    if a.inputs.is_empty() {
        bail!("batch --merge needs the shards' output folders");
    }
    let mut records: BTreeMap<usize, JobRecord> = BTreeMap::new();
    let mut shards = 0;
    for dir in &a.inputs {
        let entries =
            std::fs::read_dir(dir).with_context(|| format!("--merge {}", dir.display()))?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("summary-") && n.ends_with(".jsonl"))
            })
            .collect();
        files.sort();
        for f in files {
            shards += 1;
            for r in read_records(&f)? {
                records.insert(r.job, r);
            }
        }
    }
    if shards == 0 {
        bail!(
            "batch --merge: no shard summaries (summary-K-of-N.jsonl) in {}",
            a.inputs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    std::fs::create_dir_all(&a.out_dir)
        .with_context(|| format!("--out-dir {}: cannot be created", a.out_dir.display()))?;
    let records: Vec<JobRecord> = records.into_values().collect();
    write_summary(&a.out_dir, "summary", &records)?;
    let failed = records.iter().filter(|r| !r.succeeded()).count();
    if !a.quiet {
        eprintln!(
            "batch --merge: {} jobs from {shards} shard summaries, {failed} failed; summary in {}",
            records.len(),
            a.out_dir.join("summary.csv").display()
        );
    }
    Ok(if failed == 0 { 0 } else { 1 })
}

/// Jobs done on stderr: a bar with done, failed and an ETA on a terminal, one line per
/// job in a pipe, nothing with `--quiet`.
struct BatchProgress {
    bar: Option<ProgressBar>,
    plain: bool,
    failed: AtomicUsize,
    done: AtomicUsize,
    total: usize,
}

impl BatchProgress {
    fn new(total: usize, quiet: bool) -> BatchProgress {
        let terminal = !quiet && std::io::stderr().is_terminal();
        let bar = terminal.then(|| {
            let bar = ProgressBar::new(total as u64);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} jobs, {msg} (ETA {eta})")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar.set_message("0 failed");
            bar
        });
        BatchProgress {
            bar,
            plain: !quiet && !terminal,
            failed: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            total,
        }
    }

    fn done(&self, r: &JobRecord) {
        let done = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        let failed = if r.succeeded() {
            self.failed.load(Ordering::SeqCst)
        } else {
            self.failed.fetch_add(1, Ordering::SeqCst) + 1
        };
        if let Some(bar) = &self.bar {
            bar.set_message(format!("{failed} failed"));
            bar.inc(1);
        } else if self.plain {
            eprintln!(
                "[{done}/{}] job {} {}: {} onto {} -> {}{}",
                self.total,
                r.job,
                r.status,
                r.source_new,
                r.target,
                r.output,
                r.error.as_ref().map_or(String::new(), |e| format!(": {e}"))
            );
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}

/// The process's peak resident memory (MB), where the system says it (Linux).
fn peak_memory() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
