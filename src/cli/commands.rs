//! The user's commands: `app`, `inspect`, `correspond` and `transfer`, each with its
//! arguments, and the transfer job the `demo` command runs too.

use super::progress::Progress;
use super::settings::{positive, time_range, CorrespondenceArgs, TransferSettingsArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use motion_engine::character::Character;
use motion_engine::clip::Clip;
use motion_engine::constraints::PoseConstraint;
use motion_engine::correspondence::ManualPair;
use motion_engine::export::gltf::onto::{default_name_for, OntoOptions};
use motion_engine::export::{self, is_gltf, OutputFormat};
use motion_engine::import::{
    describe_units, import_clip, moving_animations, ImportOptions, Imported,
};
use motion_engine::job::Transfer;
use motion_engine::locomotion::gait::Measure;
use motion_engine::pipeline::{self, PipelineSettings, TransferRequest};
use motion_engine::{demo, report};
use serde::Serialize;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Args)]
pub struct AppArgs {
    /// Open this demo case (default: dog-march).
    #[arg(long, value_name = "CASE", value_parser = clap::builder::PossibleValuesParser::new(demo::CASES), conflicts_with = "session")]
    demo: Option<String>,
    /// Open this session file (saved from the app's File menu).
    #[arg(long, value_name = "FILE")]
    session: Option<PathBuf>,
    /// Solve as soon as the clips are in.
    #[arg(long)]
    solve: bool,
    /// Print UI frame-time statistics on exit.
    #[arg(long)]
    frame_stats: bool,
    /// Do not autosave the session (nor offer an autosaved one).
    #[arg(long)]
    no_autosave: bool,
    /// A (the source's example) for its slot.
    #[arg(long, value_name = "A", conflicts_with_all = ["demo", "session"])]
    source: Option<PathBuf>,
    /// A' (the source's new motion) for its slot.
    #[arg(long, value_name = "A2", conflicts_with_all = ["demo", "session"])]
    source_new: Option<PathBuf>,
    /// B (the target) for its slot.
    #[arg(long, value_name = "B", conflicts_with_all = ["demo", "session"])]
    target: Option<PathBuf>,
    /// A session file (.json), or up to three clips for A, A' and B in that order.
    #[arg(value_name = "FILES", conflicts_with = "demo")]
    files: Vec<PathBuf>,
}

/// `app`: the window, on a demo case or a session file.
pub fn app(a: AppArgs) -> Result<i32> {
    let mut options = motion_app::app::AppOptions::demo_default();
    if let Some(case) = a.demo {
        options.demo = Some(case);
    }
    if let Some(session) = a.session {
        options.session = Some(session);
        options.demo = None;
    }
    options.solve_on_start = a.solve;
    options.frame_stats = a.frame_stats;
    use motion_app::state::session::Slot;
    let is_session = |p: &Path| {
        p.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    };
    match a.files.as_slice() {
        [one] if is_session(one) => {
            options.session = Some(one.clone());
            options.demo = None;
        }
        files if files.iter().any(|f| is_session(f)) => {
            bail!("give one session file alone, or up to three clips (A, A', B)")
        }
        files if files.len() > 3 => bail!(
            "at most three clips: A, A' and B in that order ({} given)",
            files.len()
        ),
        files => {
            let given = [a.source.as_ref(), a.source_new.as_ref(), a.target.as_ref()];
            let mut positional = files.iter();
            for (slot, flag) in Slot::ALL.into_iter().zip(given) {
                if let Some(path) = flag.or_else(|| positional.next()) {
                    if !path.exists() {
                        bail!("{} {}: no such file", slot.short(), path.display());
                    }
                    options.clips.push((slot, path.clone()));
                }
            }
            if !options.clips.is_empty() {
                options.demo = None;
                // All three in: solve at once, as the demo does.
                options.solve_on_start |= options.clips.len() == 3;
            }
        }
    }
    if a.no_autosave {
        options.autosave = None;
    }
    motion_app::app::run_native(options)?;
    Ok(0)
}

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// The clip: .bvh, .gltf, .glb or .fbx.
    #[arg(value_name = "CLIP")]
    clip: PathBuf,
    /// The glTF/FBX animation to read, by name or index (default: the first).
    #[arg(long, value_name = "NAME")]
    animation: Option<String>,
    /// Metres per file unit, overriding the format's (BVH: centimetres).
    #[arg(long, value_name = "M", value_parser = positive)]
    units_m: Option<f64>,
    /// Print the inspection as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct Inspection {
    file: String,
    name: String,
    joints: usize,
    end_sites: usize,
    dofs: usize,
    body_dofs: usize,
    markers: usize,
    frames: usize,
    fps: f64,
    duration_secs: f64,
    body_root: String,
    body_scale: f64,
    body_scale_m: f64,
    mean_speed_h_per_sec: f64,
    /// Its gait: stride period, speed, feet (`None` when it cannot be analysed).
    gait: Option<motion_engine::locomotion::gait::Gait>,
    /// What the file's unit was taken to be, and why.
    units: String,
    has_mesh: bool,
    animations: Vec<String>,
    /// The animation read (without `--animation`, the first that moves).
    animation: Option<String>,
    /// Whether nothing moves in the clip read.
    is_static: bool,
    /// What the reader chose, repaired or left out.
    notes: Vec<String>,
    /// Where the motion changes within the take (more than one: pick with a range).
    segments: Vec<motion_engine::locomotion::segments::Segment>,
}

/// `inspect CLIP`: what the engine makes of a clip.
pub fn inspect(a: &InspectArgs) -> Result<i32> {
    let path = &a.clip;
    let imported = import_clip(
        path,
        &ImportOptions {
            animation: a.animation.clone(),
            metres_per_unit: a.units_m,
            ..ImportOptions::default()
        },
    )?;
    let animation = imported.animation_name().map(str::to_string);
    let Imported {
        clip,
        animations,
        notes,
        ..
    } = imported;
    let resampled = clip.resampled(pipeline::DEFAULT_FPS);
    let ch = Character::new(resampled.skeleton.clone(), Some(&resampled));
    let analysis = ch.analyze(&resampled).ok();
    let body_scale = analysis.as_ref().map_or(ch.example_scale, |x| x.h);
    let info = Inspection {
        file: path.display().to_string(),
        name: clip.name.clone(),
        joints: clip.skeleton.joints.iter().filter(|j| !j.end_site).count(),
        end_sites: clip.skeleton.joints.iter().filter(|j| j.end_site).count(),
        dofs: clip.skeleton.joints.iter().map(|j| j.channels.len()).sum(),
        body_dofs: ch.dof_count(),
        markers: ch.markers.len(),
        frames: clip.frame_count(),
        fps: clip.fps,
        duration_secs: clip.duration_secs(),
        body_root: ch.skeleton.joints[ch.body_root].name.clone(),
        body_scale,
        body_scale_m: body_scale * clip.skeleton.metres_per_unit,
        mean_speed_h_per_sec: analysis.as_ref().map_or(0.0, |x| x.mean_speed_h_per_sec()),
        gait: analysis.as_ref().map(|x| {
            let feet = motion_engine::locomotion::gait::find_feet(
                &resampled.skeleton,
                &ch.markers,
                &x.markers,
            );
            motion_engine::locomotion::gait::measure(x, &ch.markers, &feet)
        }),
        has_mesh: clip.mesh.is_some(),
        animations,
        animation,
        is_static: clip.is_static(),
        notes,
        segments: analysis
            .as_ref()
            .map(motion_engine::locomotion::segments::segments)
            .unwrap_or_default(),
        units: describe_units(path, &clip, a.units_m),
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
        return Ok(0);
    }
    println!("{}  ({})", info.name, info.file);
    println!(
        "  joints {} (+{} end sites), channels {}, body DOFs {}, markers {}",
        info.joints, info.end_sites, info.dofs, info.body_dofs, info.markers
    );
    println!(
        "  {} frames at {} fps ({:.2} s)",
        info.frames, info.fps, info.duration_secs
    );
    println!(
        "  body root {}, body scale h = {:.3} units ({:.3} m), speed {:.2} h/s",
        info.body_root, info.body_scale, info.body_scale_m, info.mean_speed_h_per_sec
    );
    if let Some(g) = &info.gait {
        let period = match g.period_secs.value {
            Some(p) if g.looped => {
                format!("stride {p:.2} s, taken as a loop (it ends where it starts)")
            }
            Some(p) => match g.seam_share {
                Some(share) => format!(
                    "stride {p:.2} s, taken as one cycle (its end misses its start by {:.0} % of its range)",
                    100.0 * share
                ),
                None => format!("stride {p:.2} s"),
            },
            None => g.period_secs.reason.clone().unwrap_or_default(),
        };
        println!(
            "  {period}; {} feet found{}",
            g.feet.len(),
            if g.in_place { ", walks in place" } else { "" }
        );
    }
    if info.segments.len() > 1 {
        println!("  the motion changes within the take; pick a part with --*-range S:E:");
        for seg in &info.segments {
            println!("    {}", seg.describe());
        }
    }
    if !info.animations.is_empty() {
        println!("  animations: {}", info.animations.join(", "));
    }
    if let Some(name) = &info.animation {
        println!("  animation read: {name}");
    }
    if info.is_static {
        println!("  no motion: every joint holds one pose");
    }
    for note in &info.notes {
        println!("  note: {note}");
    }
    if info.has_mesh {
        println!("  skinned mesh: yes");
    }
    println!("  units: {}", info.units);
    Ok(0)
}

/// One clip of a command: its file, animation and time range.
pub(super) struct ClipArg<'a> {
    /// The flag it came from (`--source`), for errors.
    pub flag: &'static str,
    pub path: &'a Path,
    pub animation: Option<&'a String>,
    pub range: Option<(f64, f64)>,
    /// The command needs it to move (an example or new motion, not a bare skeleton).
    pub must_move: bool,
    /// The file is Z-up (a session's clip may say so).
    pub z_up: bool,
}

/// A clip as loaded for a command, and the animation read (by index, `#i`, so that an
/// export onto the file takes the same one).
pub(super) struct LoadedArg {
    pub clip: Clip,
    pub animation: Option<String>,
}

/// Loads a clip the command needs moving: the reader's notes (the animation chosen,
/// what was repaired) go to stderr; a clip that holds one pose is an error naming the
/// file's animations that move.
fn load(c: &ClipArg<'_>, units: Option<f64>) -> Result<Clip> {
    load_arg(c, units).map(|l| l.clip)
}

pub(super) fn load_arg(c: &ClipArg<'_>, units: Option<f64>) -> Result<LoadedArg> {
    let options = ImportOptions {
        animation: c.animation.cloned(),
        metres_per_unit: units,
        range_secs: c.range,
        z_up: c.z_up,
    };
    if !c.path.exists() {
        bail!("{} {}: no such file", c.flag, c.path.display());
    }
    let imported = import_clip(c.path, &options)
        .with_context(|| format!("{} {}", c.flag, c.path.display()))?;
    for note in &imported.notes {
        eprintln!("note: {}: {note}", c.path.display());
    }
    if c.must_move && imported.clip.is_static() {
        let moving = moving_animations(c.path, &options);
        let which = imported
            .animation_name()
            .map_or_else(String::new, |n| format!(" (animation '{n}')"));
        bail!(
            "{}{which} does not move: every joint holds one pose; {}",
            c.path.display(),
            if moving.is_empty() {
                "no animation of the file moves".to_string()
            } else {
                format!("animations that move: {}", moving.join(", "))
            }
        );
    }
    Ok(LoadedArg {
        animation: imported.animation.map(|i| i.to_string()),
        clip: imported.clip,
    })
}

#[derive(Debug, Args)]
pub struct CorrespondArgs {
    /// A: the source character's clip.
    #[arg(long, value_name = "A")]
    source: PathBuf,
    /// B: the target character's clip.
    #[arg(long, value_name = "B")]
    target: PathBuf,
    /// The animation of A to read (glTF/FBX), by name or index.
    #[arg(long, value_name = "N")]
    source_animation: Option<String>,
    /// The animation of B to read (glTF/FBX), by name or index.
    #[arg(long, value_name = "N")]
    target_animation: Option<String>,
    /// Use only this part of A, in seconds.
    #[arg(long, value_name = "S:E", value_parser = time_range)]
    source_range: Option<(f64, f64)>,
    /// Use only this part of B, in seconds.
    #[arg(long, value_name = "S:E", value_parser = time_range)]
    target_range: Option<(f64, f64)>,
    /// Metres per file unit for every clip, overriding the format's.
    #[arg(long, value_name = "M", value_parser = positive)]
    units_m: Option<f64>,
    #[command(flatten)]
    correspondence: CorrespondenceArgs,
    /// Save the pairs as JSON (a `--pairs` file for `transfer`).
    #[arg(long, value_name = "pairs.json")]
    out: Option<PathBuf>,
}

/// `correspond`: the markers of B matched to A's.
pub fn correspond(a: &CorrespondArgs) -> Result<i32> {
    if let Some(out) = &a.out {
        check_output("--out", out, &["json"])?;
    }
    let mut settings = PipelineSettings::default();
    a.correspondence.apply(&mut settings);
    a.correspondence.read_part_map(&mut settings)?;
    let source = load(
        &ClipArg {
            flag: "--source",
            path: &a.source,
            animation: a.source_animation.as_ref(),
            range: a.source_range,
            must_move: true,
            z_up: false,
        },
        a.units_m,
    )?;
    let target = load(
        &ClipArg {
            flag: "--target",
            path: &a.target,
            animation: a.target_animation.as_ref(),
            range: a.target_range,
            must_move: true,
            z_up: false,
        },
        a.units_m,
    )?;
    let (sa, san) = Character::from_example(&source, settings.fps)?;
    let (ta, tan) = Character::from_example(&target, settings.fps)?;
    let c = pipeline::correspond(&sa, &san, &ta, Some(&tan), &[], &settings.correspondence)?;
    println!(
        "{:>28}  {:<28} {:>6} {:>5} {:>6}",
        "target marker", "source marker", "score", "sign", "gain"
    );
    let mut pairs = Vec::new();
    for m in &c.matches {
        let (t, s) = (
            &ta.markers.markers[m.target_marker].name,
            &sa.markers.markers[m.source_marker].name,
        );
        println!(
            "{t:>28}  {s:<28} {:>6.3} {:>+5.0} {:>6.3}",
            m.score, m.sign, m.gain
        );
        pairs.push(ManualPair {
            target: t.clone(),
            source: s.clone(),
            sign: Some(m.sign),
            gain: Some(m.gain),
        });
    }
    println!(
        "{} of {} target markers matched ({} mode)",
        c.matches.len(),
        ta.markers.len(),
        settings.correspondence.mode.name()
    );
    if settings.correspondence.mode == motion_engine::correspondence::CorrespondenceMode::Structural
    {
        let map = pipeline::body_part_map(&sa, &san, &ta, Some(&tan), &c, &settings.correspondence);
        print_part_map(&map);
    }
    if let Some(out) = &a.out {
        export::write_atomically(out, serde_json::to_string_pretty(&pairs)?.as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
        println!("wrote {}", out.display());
    }
    Ok(0)
}

pub(super) fn read_json<T: serde::de::DeserializeOwned>(flag: &str, path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{flag} {}: cannot read the file", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{flag} {}: not the expected JSON", path.display()))
}

/// Refuses an output (`flag` names it) that could not be written, before any work: an
/// extension not in `extensions`, a missing folder, a folder that cannot be written.
pub fn check_output(flag: &str, path: &Path, extensions: &[&str]) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !ext.as_deref().is_some_and(|e| extensions.contains(&e)) {
        let list: Vec<String> = extensions.iter().map(|e| format!(".{e}")).collect();
        bail!(
            "{flag} {}: the output must end in {}",
            path.display(),
            list.join(", ")
        );
    }
    if let Err(e) = export::check_writable(path) {
        let what_to_do = if e.kind() == std::io::ErrorKind::NotFound {
            "create it first"
        } else {
            "choose a folder you can write to"
        };
        bail!(
            "{flag} {}: cannot be written ({e}); {what_to_do}",
            path.display()
        );
    }
    Ok(())
}

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("target_clip").required(true).args(["target", "target_skeleton"])))]
pub struct TransferArgs {
    /// Q_A: the source character's example motion.
    #[arg(long, value_name = "A", help_heading = "Clips")]
    source: PathBuf,
    /// Q_A': the source character's new motion, to transfer.
    #[arg(long, value_name = "A2", help_heading = "Clips")]
    source_new: PathBuf,
    /// Q_B: the target character with its example motion (the same behaviour as Q_A).
    #[arg(long, value_name = "B", help_heading = "Clips")]
    target: Option<PathBuf>,
    /// The target character's skeleton alone, no example motion: only manual pairs
    /// (--pairs) say which markers correspond.
    #[arg(long, value_name = "B", help_heading = "Clips")]
    target_skeleton: Option<PathBuf>,
    /// The animation of A to read (glTF/FBX), by name or index.
    #[arg(long, value_name = "N", help_heading = "Clips")]
    source_animation: Option<String>,
    /// The animation of A' to read (glTF/FBX), by name or index.
    #[arg(long, value_name = "N", help_heading = "Clips")]
    source_new_animation: Option<String>,
    /// The animation of B to read (glTF/FBX), by name or index.
    #[arg(long, value_name = "N", help_heading = "Clips")]
    target_animation: Option<String>,
    /// Use only this part of A, in seconds.
    #[arg(long, value_name = "S:E", value_parser = time_range, help_heading = "Clips")]
    source_range: Option<(f64, f64)>,
    /// Use only this part of A', in seconds.
    #[arg(long, value_name = "S:E", value_parser = time_range, help_heading = "Clips")]
    source_new_range: Option<(f64, f64)>,
    /// Use only this part of B, in seconds.
    #[arg(long, value_name = "S:E", value_parser = time_range, help_heading = "Clips")]
    target_range: Option<(f64, f64)>,
    /// Metres per file unit for every clip, overriding the format's.
    #[arg(long, value_name = "M", value_parser = positive, help_heading = "Clips")]
    units_m: Option<f64>,
    /// Manual marker pairs, a JSON list of {target, source, sign, gain} (as `correspond
    /// --out` writes).
    #[arg(long, value_name = "pairs.json", help_heading = "Clips")]
    pairs: Option<PathBuf>,
    /// Pose constraints, a JSON list of {frame, weight, joints: {JOINT: [degrees]},
    /// root_height_h?}.
    #[arg(long, value_name = "constraints.json", help_heading = "Clips")]
    constraints: Option<PathBuf>,
    #[command(flatten, next_help_heading = "Settings")]
    settings: TransferSettingsArgs,
    /// Where to write B': .glb, .gltf (+ .bin) or .bvh.
    #[arg(long, value_name = "OUT", help_heading = "Output")]
    out: PathBuf,
    /// Write the report (ALGORITHM.md §7) as JSON here.
    #[arg(long, value_name = "report.json", help_heading = "Output")]
    report: Option<PathBuf>,
    /// Print no progress and no summary.
    #[arg(long, help_heading = "Output")]
    quiet: bool,
    /// Print the resolved settings, the outputs and the report as one JSON object on
    /// stdout (the summary goes to stderr).
    #[arg(long, help_heading = "Output")]
    json: bool,
    /// Check the arguments, print the resolved settings as JSON and stop: no clip is
    /// loaded, nothing is solved or written.
    #[arg(long, help_heading = "Output")]
    print_settings: bool,
    /// Name of the animation added to B's glTF file (default: B's animation and A''s
    /// clip, `Walk (old)`).
    #[arg(long, value_name = "NAME", help_heading = "Export onto B's glTF file")]
    animation_name: Option<String>,
    /// Leave B's own animations out of the output.
    #[arg(long, help_heading = "Export onto B's glTF file")]
    drop_other_animations: bool,
    /// Write a new file of B's skeleton and mesh only, not B's file with B' added.
    #[arg(long, help_heading = "Export onto B's glTF file")]
    bare_export: bool,
}

/// `transfer`: every argument is checked, then the clips are loaded and the job runs.
pub fn transfer(a: &TransferArgs) -> Result<i32> {
    let started = Instant::now();
    let mut settings = a.settings.resolve();
    a.settings.correspondence.read_part_map(&mut settings)?;
    let extensions = OutputFormat::EXTENSIONS;
    check_output("--out", &a.out, &extensions)?;
    if let Some(r) = &a.report {
        check_output("--report", r, &["json"])?;
    }
    let (target_path, has_example) = match (&a.target, &a.target_skeleton) {
        (Some(t), None) => (t, true),
        (None, Some(t)) => (t, false),
        _ => bail!("give exactly one of --target (with its example motion) or --target-skeleton"),
    };
    let onto_b = is_gltf(target_path) && !a.bare_export;
    if !onto_b && (a.animation_name.is_some() || a.drop_other_animations) {
        bail!("--animation-name and --drop-other-animations need a glTF --target (B's file to export onto) and no --bare-export");
    }
    if a.print_settings {
        println!("{}", serde_json::to_string_pretty(&settings)?);
        return Ok(0);
    }
    let clip = |flag, path, animation, range| ClipArg {
        flag,
        path,
        animation,
        range,
        must_move: true,
        z_up: false,
    };
    let source = load(
        &clip(
            "--source",
            &a.source,
            a.source_animation.as_ref(),
            a.source_range,
        ),
        a.units_m,
    )?;
    let source_new = load(
        &clip(
            "--source-new",
            &a.source_new,
            a.source_new_animation.as_ref(),
            a.source_new_range,
        ),
        a.units_m,
    )?;
    let LoadedArg {
        clip: target,
        animation: target_animation,
    } = load_arg(
        &ClipArg {
            must_move: has_example,
            z_up: false,
            ..clip(
                if a.target.is_some() {
                    "--target"
                } else {
                    "--target-skeleton"
                },
                target_path,
                a.target_animation.as_ref(),
                a.target_range,
            )
        },
        a.units_m,
    )?;
    let onto = if onto_b {
        let animation_name = match &a.animation_name {
            Some(n) => n.clone(),
            None => default_name_for(target_path, target_animation.as_deref(), &source_new.name)?,
        };
        Some(OntoOptions {
            original: target_path.clone(),
            original_animation: target_animation,
            animation_name,
            keep_other_animations: !a.drop_other_animations,
        })
    } else {
        None
    };
    let pairs: Vec<ManualPair> = match &a.pairs {
        Some(p) => read_json("--pairs", p)?,
        None => Vec::new(),
    };
    let constraints: Vec<PoseConstraint> = match &a.constraints {
        Some(p) => read_json("--constraints", p)?,
        None => Vec::new(),
    };
    if !has_example && !a.quiet {
        eprintln!(
            "target without example motion: using the {} manual pair(s) only",
            pairs.len()
        );
    }
    let job = Job {
        request: TransferRequest {
            source,
            source_new,
            target,
            target_has_example: has_example,
            pairs,
            constraints,
            settings,
        },
        outputs: vec![a.out.clone()],
        report: a.report.clone(),
        quiet: a.quiet,
        summary_on_stderr: a.json,
        import_secs: started.elapsed().as_secs_f64(),
        onto,
    };
    let r = run_job(&job)?;
    if a.json {
        let out = serde_json::json!({
            "settings": job.request.settings,
            "outputs": job.outputs,
            "report": r,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(if r.converged { 0 } else { 1 })
}

/// The body-part map as a table, then one line per doubtful pairing.
fn print_part_map(map: &[motion_engine::correspondence::parts::PartPairing]) {
    println!();
    println!("body-part map (B chain -> A chain; override with --part-map parts.json):");
    println!(
        "{:<12} {:<44} {:<12} {:<44} {:>10} {:>7}",
        "B chain", "B joints", "A chain", "A joints", "confidence", "markers"
    );
    for p in map {
        println!(
            "{:<12} {:<44} {:<12} {:<44} {:>10} {:>7}{}",
            p.target,
            p.target_joints,
            p.source.as_deref().unwrap_or("(none)"),
            p.source_joints.as_deref().unwrap_or(""),
            format!("{:.2}", p.confidence),
            p.markers_matched,
            if p.manual { "  (by hand)" } else { "" }
        );
    }
    for line in doubtful_parts(map) {
        println!("{line}");
    }
}

/// One `doubtful:` line per pairing whose confidence is low.
fn doubtful_parts(map: &[motion_engine::correspondence::parts::PartPairing]) -> Vec<String> {
    map.iter()
        .filter(|p| {
            p.confidence < motion_engine::correspondence::parts::DOUBTFUL && !p.doubts.is_empty()
        })
        .map(|p| {
            format!(
                "doubtful: {} -> {} (confidence {:.2}): {}",
                p.target,
                p.source.as_deref().unwrap_or("(none)"),
                p.confidence,
                p.doubts.join("; ")
            )
        })
        .collect()
}

/// One transfer job as the command line and the demo run it.
pub struct Job {
    /// The clips, pairs, constraints and settings.
    pub request: TransferRequest,
    /// Every file B' is written to (by extension).
    pub outputs: Vec<PathBuf>,
    /// Where the report goes, if anywhere.
    pub report: Option<PathBuf>,
    /// No progress and no summary.
    pub quiet: bool,
    /// The summary on stderr (stdout holds JSON).
    pub summary_on_stderr: bool,
    /// Seconds spent loading the clips, for the report's timings.
    pub import_secs: f64,
    /// Write .glb/.gltf outputs onto B's own glTF file.
    pub onto: Option<OntoOptions>,
}

/// Solves `job`, writes its outputs and report, prints the summary.
pub fn run_job(job: &Job) -> Result<report::TransferReport> {
    let started = Instant::now();
    let progress = Progress::new(job.quiet);
    let run = Transfer::prepare(&job.request).and_then(|t| {
        let solved = t.solve(None, |it| {
            progress.iteration(it.iteration, it.terms.total);
            ControlFlow::Continue(())
        })?;
        Ok((t, solved))
    });
    progress.finish();
    let (transfer, solved) = run?;
    let export_start = Instant::now();
    for out in &job.outputs {
        export::write_clip_onto(out, &solved.clip, job.onto.as_ref())?;
    }
    let mut r = transfer.report(&solved);
    let t = &mut r.timings_secs;
    t.import = job.import_secs;
    t.export = export_start.elapsed().as_secs_f64();
    t.total = job.import_secs + started.elapsed().as_secs_f64();
    if let Some(path) = &job.report {
        export::write_atomically(path, serde_json::to_string_pretty(&r)?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if !job.quiet {
        let lines = summary(&r, &job.outputs);
        if job.summary_on_stderr {
            lines.iter().for_each(|l| eprintln!("{l}"));
        } else {
            lines.iter().for_each(|l| println!("{l}"));
        }
    }
    Ok(r)
}

fn summary(r: &report::TransferReport, outputs: &[PathBuf]) -> Vec<String> {
    let mut lines = vec![format!(
        "{} iterations, E {:.5} -> {:.5} (track {:.5}), {}converged ({:?}); {} matches; foot skate {} h/s over {} feet; {:.2} s",
        r.iterations,
        r.initial_objective,
        r.objective.total,
        r.objective.track,
        if r.converged { "" } else { "NOT " },
        r.stop_reason,
        r.correspondence.len(),
        r.foot_skate_h_per_sec
            .mean
            .map_or("n/a".into(), |m| format!("{m:.3}")),
        r.foot_skate_h_per_sec.feet_in_contact,
        r.timings_secs.total
    )];
    let l = &r.locomotion;
    lines.push(format!(
        "locomotion ({}, {}): speed(B')/speed(B) {} (analogy {}), cadence(B')/cadence(B) {} (analogy {}){}",
        l.retiming,
        l.travel,
        show(&l.speed_ratio),
        show(&l.speed_ratio_target),
        show(&l.cadence_ratio),
        show(&l.cadence_ratio_target),
        if l.in_place {
            format!(
                ", in place (a capsule moves it at {:.3} units/s)",
                l.walking_speed_units_per_sec
            )
        } else {
            String::new()
        }
    ));
    lines.extend(l.notes.iter().map(|n| format!("note: {n}")));
    lines.extend(doubtful_parts(&r.part_map));
    for (clip, gait) in [
        ("A", Some(&l.source)),
        ("A'", Some(&l.source_new)),
        ("B", l.target.as_ref()),
    ] {
        if let (Some(g), Some(p)) = (gait, gait.and_then(|g| g.period_secs.value)) {
            if g.looped {
                lines.push(format!(
                    "note: {clip} is taken as a loop (it ends where it starts): stride {p:.2} s"
                ));
            } else if let Some(share) = g.seam_share {
                lines.push(format!(
                    "note: {clip} is taken as one cycle, though its end misses its start by {:.0} % \
                     of its range: stride {p:.2} s",
                    100.0 * share
                ));
            }
        }
    }
    lines.extend(r.quality.warnings.iter().map(|w| format!("warning: {w}")));
    lines.extend(outputs.iter().map(|o| format!("wrote {}", o.display())));
    lines
}

/// A measure for a summary line: its value, or n/a.
fn show(m: &Measure) -> String {
    m.value.map_or("n/a".into(), |v| format!("{v:.3}"))
}
