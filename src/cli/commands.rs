//! The commands: inspect, correspond, transfer, evaluate, bench, demo.

use super::args::{time_range, Args};
use crate::core::character::Character;
use crate::core::clip::Clip;
use crate::core::constraints::PoseConstraint;
use crate::core::correspondence::{CorrespondenceMode, ManualPair};
use crate::core::import::{load_clip, load_clip_with_animations, ImportOptions};
use crate::core::locomotion::retime::Retiming;
use crate::core::locomotion::Travel;
use crate::core::pipeline::{self, PipelineSettings, TransferRequest};
use crate::core::transfer::LinearSolver;
use crate::core::{export, report};
use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub const USAGE: &str = "\
motion-analogies — transfer a motion between characters of different builds

USAGE
  motion-analogies                         open the app on the built-in demo
  motion-analogies app [--demo CASE | --session FILE] [--solve] [--frame-stats] [--no-autosave]
  motion-analogies inspect CLIP [--animation NAME] [--json]
  motion-analogies correspond --source A --target B [--mode structural|paper|aligned]
                   [--threshold S] [--source-range S:E] [--target-range S:E] [--out pairs.json]
  motion-analogies transfer --source A --source-new A2 (--target B | --target-skeleton B)
                   [--source-animation N] [--source-new-animation N] [--target-animation N]
                   [--source-range S:E] [--source-new-range S:E] [--target-range S:E]
                   [--pairs pairs.json] [--constraints constraints.json]
                   [--mode structural|paper|aligned] [--threshold S] [--components L]
                   [--no-orthogonal] [--no-foot-planting] [--mean-shift W] [--reference]
                   [--linear-solver auto|iterative|direct] [--hessian-frames N]
                   [--quiet] --out OUT.glb|.gltf|.bvh [--report report.json]
                   [--animation-name NAME] [--drop-other-animations] [--bare-export]
  motion-analogies evaluate [--data DIR] [--json] [--reference] [--mode M] [--correspondence-only]
  motion-analogies bench [--data DIR] [--json] [--repeat N]
  motion-analogies bench --scaling [--max-dofs N] [--max-frames N] [--repeat N] [--json]
  motion-analogies demo CASE --out DIR      (CASE: child-march, dog-march, dog-march-pose,
                                             dog-sneaky, spider-walk, spider-march, all)

--reference runs the paper's formulation as ALGORITHM.md fixes it (paper-mode
correspondence, no mean-shift term, the §6 root speed without foot planting).
Clips are BVH (.bvh, centimetres unless --units-m sets metres per unit), glTF 2.0
(.gltf, .glb) or FBX (.fbx). Ranges are in seconds. Marker names: JOINT, JOINT.end,
PARENT~CHILD.

When B is a glTF file, a .glb/.gltf output is B's own file with B' added as one more
animation (every mesh, material, texture and animation of B kept): --animation-name
names it (default: B's animation and A''s clip, `Walk (old)`), --drop-other-animations
leaves out B's own, and --bare-export writes a new file of B's skeleton and mesh only.
";

/// Runs a command; returns the process exit code.
pub fn run(raw: &[String]) -> Result<i32> {
    let Some((cmd, rest)) = raw.split_first() else {
        return crate::app_entry();
    };
    match cmd.as_str() {
        "app" => app(rest),
        "inspect" => inspect(rest),
        "correspond" => correspond(rest),
        "transfer" => transfer(rest),
        "evaluate" => crate::evaluate::command(rest),
        "bench" => crate::bench::command(rest),
        "demo" => crate::demo::command(rest),
        "help" | "--help" | "-h" => {
            print!("{USAGE}");
            Ok(0)
        }
        other => bail!("unknown command '{other}'\n\n{USAGE}"),
    }
}

/// Loads a clip with an optional animation name and time range.
pub fn load(
    path: &Path,
    animation: Option<String>,
    range: Option<String>,
    metres_per_unit: Option<f64>,
) -> Result<Clip> {
    let options = ImportOptions {
        animation,
        metres_per_unit,
    };
    let clip = load_clip(path, &options)?;
    Ok(match range {
        Some(r) => {
            let (a, b) = time_range(&r)?;
            let c = clip.trimmed_secs(a, b);
            if c.frame_count() < 2 {
                bail!(
                    "{}: the range {r} keeps {} frame(s) of a {:.2} s clip",
                    path.display(),
                    c.frame_count(),
                    clip.duration_secs()
                );
            }
            c
        }
        None => clip,
    })
}

/// Loads `--ROLE` with its `--ROLE-animation` and `--ROLE-range` options.
fn load_role(a: &mut Args, role: &str, units: Option<f64>) -> Result<Clip> {
    let path = a.required(role)?;
    load(
        Path::new(&path),
        a.value(&format!("{role}-animation")),
        a.value(&format!("{role}-range")),
        units,
    )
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
    /// What the file's unit was taken to be, and why.
    units: String,
    has_mesh: bool,
    animations: Vec<String>,
}

fn inspect(raw: &[String]) -> Result<i32> {
    let mut a = Args::parse(raw, &["json"])?;
    let json = a.flag("json");
    let animation = a.value("animation");
    let units = a.number("units-m")?;
    a.finish()?;
    let [path] = a.positional() else {
        bail!("inspect takes one CLIP\n\n{USAGE}")
    };
    let path = PathBuf::from(path);
    let (clip, animations) = load_clip_with_animations(
        &path,
        &ImportOptions {
            animation,
            metres_per_unit: units,
        },
    )?;
    let resampled = clip.resampled(pipeline::DEFAULT_FPS);
    let ch = Character::new(resampled.skeleton.clone(), Some(&resampled));
    let analysis = ch.analyze(&resampled).ok();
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
        body_scale: analysis.as_ref().map_or(ch.example_scale, |x| x.h),
        body_scale_m: analysis.as_ref().map_or(ch.example_scale, |x| x.h)
            * clip.skeleton.metres_per_unit,
        mean_speed_h_per_sec: analysis.as_ref().map_or(0.0, |x| x.mean_speed_h_per_sec()),
        has_mesh: clip.mesh.is_some(),
        animations,
        units: crate::core::import::describe_units(&path, &clip, units),
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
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
        if !info.animations.is_empty() {
            println!("  animations: {}", info.animations.join(", "));
        }
        if info.has_mesh {
            println!("  skinned mesh: yes");
        }
        println!("  units: {}", info.units);
    }
    Ok(0)
}

fn correspondence_settings(a: &mut Args, settings: &mut PipelineSettings) -> Result<()> {
    if let Some(m) = a.value("mode") {
        settings.correspondence.mode = CorrespondenceMode::parse(&m).ok_or_else(|| {
            anyhow::anyhow!("--mode expects structural, paper or aligned, found '{m}'")
        })?;
    }
    settings.correspondence.threshold = a.number("threshold")?;
    Ok(())
}

fn correspond(raw: &[String]) -> Result<i32> {
    let mut a = Args::parse(raw, &[])?;
    let mut settings = PipelineSettings::default();
    correspondence_settings(&mut a, &mut settings)?;
    let units = a.number("units-m")?;
    let source = load_role(&mut a, "source", units)?;
    let target = load_role(&mut a, "target", units)?;
    let out = a.value("out");
    a.finish()?;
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
    if let Some(out) = out {
        export::write_atomically(
            Path::new(&out),
            serde_json::to_string_pretty(&pairs)?.as_bytes(),
        )
        .with_context(|| format!("writing {out}"))?;
        println!("wrote {out}");
    }
    Ok(0)
}

fn read_json<T: serde::de::DeserializeOwned>(path: &str) -> Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {path}"))?;
    serde_json::from_str(&text).with_context(|| format!("{path}: not the expected JSON"))
}

/// Writes Q_B' by extension, onto B's glTF file when `onto` is given (a .glb or .gltf
/// output), else as `write_clip` does.
pub fn write_clip_onto(
    path: &Path,
    clip: &Clip,
    onto: Option<&export::gltf::onto::OntoOptions>,
) -> Result<()> {
    let gltf_out = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"));
    match onto {
        Some(options) if gltf_out => Ok(export::gltf::onto::write_onto(path, clip, options)?),
        _ => write_clip(path, clip),
    }
}

/// Whether `path` is a glTF file (.glb or .gltf) by its extension.
pub fn is_gltf(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"))
}

/// Writes Q_B' by extension (.glb, .gltf + .bin, .bvh with three rotation channels on
/// every turning joint, which Blender's importer needs).
pub fn write_clip(path: &Path, clip: &Clip) -> Result<()> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("glb" | "gltf") => export::gltf::write(path, clip)?,
        Some("bvh") => {
            let text = export::bvh::to_bvh_string_with(clip, export::bvh::RotationChannels::Three);
            export::write_atomically(path, text.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?
        }
        _ => bail!(
            "{}: the output must end in .glb, .gltf or .bvh",
            path.display()
        ),
    }
    Ok(())
}

/// Refuses an output the job could not write, before any work: an unknown extension
/// or a folder that does not exist.
pub fn check_output(path: &Path, extensions: &[&str]) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if !ext.as_deref().is_some_and(|e| extensions.contains(&e)) {
        bail!(
            "{}: the output must end in {}",
            path.display(),
            extensions
                .iter()
                .map(|e| format!(".{e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{}: the folder {} does not exist (create it first)",
            path.display(),
            dir.display()
        );
    }
    Ok(())
}

/// One transfer job as the command line and the demo run it.
pub struct Job {
    pub request: TransferRequest,
    pub outputs: Vec<PathBuf>,
    pub report: Option<PathBuf>,
    pub quiet: bool,
    pub import_secs: f64,
    /// Write .glb/.gltf outputs onto B's own glTF file.
    pub onto: Option<export::gltf::onto::OntoOptions>,
}

pub fn run_job(job: &Job) -> Result<report::TransferReport> {
    let started = Instant::now();
    let quiet = job.quiet;
    let mut outcome = pipeline::run(&job.request, |it| {
        if !quiet {
            eprint!(
                "\r  iteration {:>3}: E = {:.6}   ",
                it.iteration, it.terms.total
            );
        }
        ControlFlow::Continue(())
    })?;
    if !quiet {
        eprintln!();
    }
    let export_start = Instant::now();
    for out in &job.outputs {
        write_clip_onto(out, &outcome.clip, job.onto.as_ref())?;
    }
    let t = &mut outcome.prepared.timings;
    t.import = job.import_secs;
    t.export = export_start.elapsed().as_secs_f64();
    t.total = job.import_secs + started.elapsed().as_secs_f64();
    let r = report::build(
        &outcome.prepared,
        &outcome.result,
        &outcome.clip,
        outcome.prepared.timings,
    );
    if let Some(path) = &job.report {
        export::write_atomically(path, serde_json::to_string_pretty(&r)?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if !quiet {
        println!(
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
        );
        let l = &r.locomotion;
        println!(
            "locomotion ({}, {}): speed(B')/speed(B) {} (analogy {}), cadence(B')/cadence(B) {} (analogy {}){}",
            l.retiming,
            l.travel,
            show(&l.speed_ratio),
            show(&l.speed_ratio_target),
            show(&l.cadence_ratio),
            show(&l.cadence_ratio_target),
            if l.in_place { ", in place" } else { "" }
        );
        for note in &l.notes {
            println!("note: {note}");
        }
        for out in &job.outputs {
            println!("wrote {}", out.display());
        }
    }
    Ok(r)
}

/// A measure for a progress line: its value, or n/a.
fn show(m: &crate::core::locomotion::gait::Measure) -> String {
    m.value.map_or("n/a".into(), |v| format!("{v:.3}"))
}

fn transfer(raw: &[String]) -> Result<i32> {
    let mut a = Args::parse(
        raw,
        &[
            "no-orthogonal",
            "quiet",
            "reference",
            "no-foot-planting",
            "joint-limits",
            "drop-other-animations",
            "bare-export",
        ],
    )?;
    let started = Instant::now();
    // The reference is a preset: flags given with it override it.
    let mut settings = if a.flag("reference") {
        PipelineSettings::reference()
    } else {
        PipelineSettings::default()
    };
    correspondence_settings(&mut a, &mut settings)?;
    if let Some(l) = a.number("components")? {
        if l < 1.0 || l.fract() != 0.0 {
            bail!("--components expects a whole number ≥ 1, found {l}");
        }
        settings.components = Some(l as usize);
    }
    if a.flag("no-orthogonal") {
        settings.transfer.orthogonal = false;
    }
    if let Some(r) = a.value("retiming") {
        settings.retiming = Retiming::parse(&r).with_context(|| {
            format!("unknown --retiming '{r}' (frame-by-frame, keep-duration or keep-steps)")
        })?;
    }
    if let Some(t) = a.value("travel") {
        settings.travel = match t.as_str() {
            "analogy" => Travel::Analogy,
            "reference" => Travel::Reference,
            _ => bail!("unknown --travel '{t}' (analogy or reference)"),
        };
    }
    if a.flag("no-foot-planting") {
        settings.foot_planting = false;
    }
    if let Some(l) = a.value("linear-solver") {
        settings.transfer.linear_solver = match l.as_str() {
            "auto" => LinearSolver::Auto,
            "direct" => LinearSolver::Direct,
            "iterative" => LinearSolver::Iterative,
            _ => bail!("unknown --linear-solver '{l}' (auto, direct or iterative)"),
        };
    }
    if let Some(n) = a.number("hessian-frames")? {
        if n < 0.0 || n.fract() != 0.0 {
            bail!("--hessian-frames expects a whole number ≥ 0 (0: every frame), found {n}");
        }
        settings.transfer.hessian_frames = n as usize;
    }
    if a.flag("joint-limits") {
        settings.joint_limits = true;
    }
    if let Some(w) = a.number("mean-shift")? {
        settings.transfer.w_mean_shift = w;
    }
    let quiet = a.flag("quiet");
    let units = a.number("units-m")?;
    let source = load_role(&mut a, "source", units)?;
    let source_new = load_role(&mut a, "source-new", units)?;
    let (target_path, has_example) = match (a.value("target"), a.value("target-skeleton")) {
        (Some(t), None) => (t, true),
        (None, Some(t)) => (t, false),
        _ => bail!("give exactly one of --target (with its example motion) or --target-skeleton"),
    };
    let target_animation = a.value("target-animation");
    let target = load(
        Path::new(&target_path),
        target_animation.clone(),
        a.value("target-range"),
        units,
    )?;
    let animation_name = a.value("animation-name");
    let drop_others = a.flag("drop-other-animations");
    let bare = a.flag("bare-export");
    let onto = if is_gltf(Path::new(&target_path)) && !bare {
        let original = PathBuf::from(&target_path);
        let animation_name = match animation_name {
            Some(n) => n,
            None => export::gltf::onto::default_name_for(
                &original,
                target_animation.as_deref(),
                &source_new.name,
            )?,
        };
        Some(export::gltf::onto::OntoOptions {
            original,
            original_animation: target_animation,
            animation_name,
            keep_other_animations: !drop_others,
        })
    } else {
        if animation_name.is_some() || drop_others {
            bail!("--animation-name and --drop-other-animations need a glTF --target (B's file to export onto) and no --bare-export");
        }
        None
    };
    let pairs: Vec<ManualPair> = a
        .value("pairs")
        .map(|p| read_json(&p))
        .transpose()?
        .unwrap_or_default();
    let constraints: Vec<PoseConstraint> = a
        .value("constraints")
        .map(|p| read_json(&p))
        .transpose()?
        .unwrap_or_default();
    let out = PathBuf::from(a.required("out")?);
    let report = a.value("report").map(PathBuf::from);
    a.finish()?;
    check_output(&out, &["glb", "gltf", "bvh"])?;
    if let Some(r) = &report {
        check_output(r, &["json"])?;
    }
    if !has_example {
        println!(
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
        outputs: vec![out],
        report,
        quiet,
        import_secs: started.elapsed().as_secs_f64(),
        onto,
    };
    let r = run_job(&job)?;
    Ok(if r.converged { 0 } else { 1 })
}

/// `app`: the window, on a demo case or a session file.
fn app(rest: &[String]) -> Result<i32> {
    let mut a = Args::parse(rest, &["solve", "frame-stats", "no-autosave"])?;
    let mut options = crate::app::AppOptions::demo_default();
    options.session = a.value("session").map(PathBuf::from);
    if let Some(case) = a.value("demo") {
        if !crate::demo::CASES.contains(&case.as_str()) {
            bail!(
                "unknown demo case '{case}' (one of {})",
                crate::demo::CASES.join(", ")
            );
        }
        options.demo = Some(case);
    }
    if options.session.is_some() {
        options.demo = None;
    }
    options.solve_on_start = a.flag("solve");
    options.frame_stats = a.flag("frame-stats");
    if a.flag("no-autosave") {
        options.autosave = None;
    }
    a.finish()?;
    crate::app::run_native(options)?;
    Ok(0)
}
