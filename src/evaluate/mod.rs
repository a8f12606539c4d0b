//! `evaluate`: how good the transfer is, measured on the real clips in ../shared/data
//! (README "Quality"): correspondence accuracy per mode, transfer error against a
//! constructed ground truth, and foot skate from human to dog.

pub mod edit;
pub mod labels;
pub mod variants;

use anyhow::{bail, Context, Result};
use edit::{EditSpec, SkeletonEdit};
use motion_engine::character::Character;
use motion_engine::clip::Clip;
use motion_engine::correspondence::CorrespondenceMode;
use motion_engine::import::{load_clip, ImportOptions};
use motion_engine::locomotion::gait::{self, Gait, Measure};
use motion_engine::measures::{dtw_path, mean_marker_error};
use motion_engine::pipeline::{self, PipelineSettings, TransferRequest};
use nalgebra::DMatrix;
use serde::Serialize;
use std::path::{Path, PathBuf};

pub const STYLES: [&str; 6] = [
    "childish",
    "giant",
    "not-confident",
    "old",
    "proud",
    "tired",
];
/// The dog walk clip starts lying down; this is its walking part (SOURCES.md).
pub const DOG_WALK_RANGE: (f64, f64) = (1.6, 9.4);

/// Loads a clip through the engine's importer with an optional animation name, time
/// range (seconds) and metres per unit: the path a user's file takes.
pub fn load(
    path: &Path,
    animation: Option<String>,
    range_secs: Option<(f64, f64)>,
    metres_per_unit: Option<f64>,
) -> Result<Clip> {
    let options = ImportOptions {
        animation,
        metres_per_unit,
        range_secs,
        z_up: false,
    };
    Ok(load_clip(path, &options)?)
}

/// The data set: `--data`, else ../shared/data beside the working directory or the crate.
pub fn data_dir(arg: Option<String>) -> Result<PathBuf> {
    let candidates: Vec<PathBuf> = match arg {
        Some(a) => vec![PathBuf::from(a)],
        None => vec![
            PathBuf::from("../shared/data"),
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"),
        ],
    };
    for c in &candidates {
        if c.join("mocap").is_dir() {
            return Ok(c.join("mocap"));
        }
    }
    bail!(
        "the data set is not at {}; give --data DIR (the folder holding mocap/)",
        candidates[0].display()
    )
}

pub fn bandai(dir: &Path, style: &str) -> Result<Clip> {
    load(
        &dir.join(format!("human/bandai1_walk_{style}_001.bvh")),
        None,
        None,
        None,
    )
}

pub fn dog_walk(dir: &Path) -> Result<Clip> {
    load(
        &dir.join("quadruped/dog_mann_D1_007_KAN01_001_walk.bvh"),
        None,
        Some(DOG_WALK_RANGE),
        None,
    )
}

#[derive(Clone, Debug, Serialize)]
pub struct CorrespondenceRow {
    pub target: String,
    pub mode: &'static str,
    pub matched: usize,
    pub target_markers: usize,
    pub accuracy: f64,
    pub accuracy_ignoring_sides: f64,
}

/// How many matches join markers of the same label, and of the same body part.
fn label_agreement(
    matches: &[motion_engine::correspondence::Match],
    la: &[labels::Label],
    lb: &[labels::Label],
) -> (usize, usize) {
    let same = |f: &dyn Fn(&labels::Label, &labels::Label) -> bool| {
        matches
            .iter()
            .filter(|m| f(&la[m.source_marker], &lb[m.target_marker]))
            .count()
    };
    (same(&|a, b| a == b), same(&|a, b| a.part == b.part))
}

/// Share of matched B markers whose A marker has B's label.
pub fn correspondence_accuracy(
    source: &Clip,
    target: &Clip,
    mode: CorrespondenceMode,
    name: &str,
) -> Result<CorrespondenceRow> {
    let mut settings = PipelineSettings::default();
    settings.correspondence.mode = mode;
    let (ca, aa) = Character::from_example(source, settings.fps)?;
    let (cb, ab) = Character::from_example(target, settings.fps)?;
    let c = pipeline::correspond(&ca, &aa, &cb, Some(&ab), &[], &settings.correspondence);
    let matches = match c {
        Ok(c) => c.matches,
        Err(pipeline::PipelineError::NoMatches { .. }) => Vec::new(),
        Err(e) => return Err(e.into()),
    };
    let (la, lb) = (labels::marker_labels(&ca), labels::marker_labels(&cb));
    let (correct, part_correct) = label_agreement(&matches, &la, &lb);
    let n = matches.len().max(1) as f64;
    Ok(CorrespondenceRow {
        target: name.into(),
        mode: mode.name(),
        matched: matches.len(),
        target_markers: cb.markers.len(),
        accuracy: correct as f64 / n,
        accuracy_ignoring_sides: part_correct as f64 / n,
    })
}

/// A take of `RIG_TAKES`: (name, file under the data folder, animation, time range in
/// seconds).
pub type RigTake = (
    &'static str,
    &'static str,
    Option<&'static str>,
    Option<(f64, f64)>,
);

/// One take of a rig the engine was not built around (`shared/data/rigs` and the MANN
/// dog's takes): (name, file under the data folder, animation, time range).
pub const RIG_TAKES: [RigTake; 8] = [
    (
        "MANN dog walk",
        "mocap/quadruped/dog_mann_D1_007_KAN01_001_walk.bvh",
        None,
        Some(DOG_WALK_RANGE),
    ),
    (
        "MANN dog trot",
        "mocap/quadruped/dog_mann_D1_009_KAN01_002_trot.bvh",
        None,
        None,
    ),
    (
        "MANN dog canter",
        "mocap/quadruped/dog_mann_D1_010_KAN01_004_canter.bvh",
        None,
        None,
    ),
    (
        "Quaternius wolf",
        "rigs/quadruped/quaternius_wolf.glb",
        Some("Walk"),
        None,
    ),
    (
        "Quaternius cow",
        "rigs/quadruped/quaternius_farm_cow.glb",
        Some("Armature|Armature|Walk"),
        None,
    ),
    (
        "Quaternius rat",
        "rigs/quadruped/quaternius_rat.glb",
        Some("Rat_Walk"),
        None,
    ),
    (
        "Quaternius casual man",
        "rigs/humanoid/quaternius_casual_male.glb",
        Some("Walk"),
        None,
    ),
    (
        "Xia normal",
        "rigs/humanoid/xia_normal_walk.bvh",
        None,
        None,
    ),
];

/// The structural correspondence from the Bandai normal walk onto one rig take.
#[derive(Clone, Debug, Serialize)]
pub struct RigRow {
    pub rig: String,
    /// Display only: the method never reads names.
    pub body_root: String,
    pub body_dofs: usize,
    pub markers: usize,
    /// Markers moving enough to be matched (ALGORITHM.md §4) whose labelled body part
    /// has a counterpart on A (see `rig_correspondence`).
    pub eligible: usize,
    pub matched: usize,
    pub accuracy: f64,
    pub accuracy_ignoring_sides: f64,
    /// Why the take could not be analysed, if it could not.
    pub error: Option<String>,
}

/// The structural correspondence from `source` onto one of `RIG_TAKES` under `data`
/// (the folder holding mocap/ and rigs/).
pub fn rig_row(source: &Clip, data: &Path, take: RigTake) -> RigRow {
    let (name, file, animation, range) = take;
    let failed = |e: String| RigRow {
        rig: name.into(),
        body_root: String::new(),
        body_dofs: 0,
        markers: 0,
        eligible: 0,
        matched: 0,
        accuracy: 0.0,
        accuracy_ignoring_sides: 0.0,
        error: Some(e),
    };
    let path = data.join(file);
    let target = match load(&path, animation.map(Into::into), range, None) {
        Ok(c) => c,
        Err(e) => return failed(format!("{e:#}")),
    };
    let file_name = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    match rig_correspondence(source, &target, &file_name) {
        Ok(mut row) => {
            row.rig = name.into();
            row
        }
        Err(e) => failed(format!("{e:#}")),
    }
}

/// Structural correspondence accuracy on a rig, with its labels' overrides.
pub fn rig_correspondence(source: &Clip, target: &Clip, file_name: &str) -> Result<RigRow> {
    let settings = PipelineSettings::default();
    let (ca, aa) = Character::from_example(source, settings.fps)?;
    let (cb, ab) = Character::from_example(target, settings.fps)?;
    let c = pipeline::correspond(&ca, &aa, &cb, Some(&ab), &[], &settings.correspondence);
    let matches = match c {
        Ok(c) => c.matches,
        Err(pipeline::PipelineError::NoMatches { .. }) => Vec::new(),
        Err(e) => return Err(e.into()),
    };
    let la = labels::marker_labels(&ca);
    let lb = labels::marker_labels_on_rig(&cb, file_name);
    let (correct, part_correct) = label_agreement(&matches, &la, &lb);
    let moving = |c: &Character, x: &DMatrix<f64>| {
        let side = motion_engine::correspondence::MotionSide {
            character: c,
            markers: x,
            fps: settings.fps,
        };
        motion_engine::correspondence::moving_markers(
            &motion_engine::correspondence::marker_energy(&side.centred()),
            settings.correspondence.min_energy_fraction,
        )
    };
    let (moving_a, moving_b) = (moving(&ca, &aa.markers), moving(&cb, &ab.markers));
    // Eligible: a B marker that moves enough to be matched (ALGORITHM.md §4) and whose
    // labelled body part has a counterpart on A, i.e. some moving A marker carries the
    // same part (a dog's tail has none on a human: leaving it unmatched is right). The
    // parts are the ground-truth labels, not the method's own, so that a limb the method
    // fails to find still counts against coverage.
    let parts_a: Vec<labels::Part> = (0..la.len())
        .filter(|&j| moving_a[j])
        .map(|j| la[j].part)
        .collect();
    let eligible = (0..lb.len())
        .filter(|&i| moving_b[i] && parts_a.contains(&lb[i].part))
        .count();
    let n = matches.len().max(1) as f64;
    Ok(RigRow {
        rig: target.name.clone(),
        body_root: cb.skeleton.joints[cb.body_root].name.clone(),
        body_dofs: cb.dof_count(),
        markers: cb.markers.len(),
        eligible,
        matched: matches.len(),
        accuracy: correct as f64 / n,
        accuracy_ignoring_sides: part_correct as f64 / n,
        error: None,
    })
}

/// A ground-truth setup: A is the Bandai normal walk `normal_001`; B is the Bandai
/// take `b_take` on the skeleton `edit` makes; the truth is the same edit of A'.
#[derive(Clone, Copy, Debug)]
pub struct TruthSetup {
    pub name: &'static str,
    /// The Bandai take that B is, by its file's suffix: "normal_001" is A itself.
    pub b_take: &'static str,
    pub edit: EditSpec,
}

/// B is A's own clip on the first edit (the setup the method was tuned on).
pub const TRUTH_OWN_TAKE: TruthSetup = TruthSetup {
    name: "B = A's take, edit 1",
    b_take: "normal_001",
    edit: edit::EDIT_SHORT_LEGS,
};

/// B is another take of the same actor (a 1 s snippet) on a second edit.
pub const TRUTH_OTHER_TAKE: TruthSetup = TruthSetup {
    name: "B = another take, edit 2",
    b_take: "normal_002",
    edit: edit::EDIT_LONG_LEGS,
};

pub const TRUTH_SETUPS: [TruthSetup; 2] = [TRUTH_OWN_TAKE, TRUTH_OTHER_TAKE];

/// A limb's amplitude and timing in B' against the truth.
#[derive(Clone, Debug, Serialize)]
pub struct LimbRow {
    /// "left arm", "right leg", "spine and head".
    pub limb: String,
    /// Mean over its moving markers of rms(B') / rms(truth).
    pub amplitude_ratio: f64,
    /// How late B''s limb moves against the truth's (seconds; the lag of the best
    /// cross-correlation within ±0.5 s, no time warping).
    pub phase_lag_s: f64,
    /// Mean distance of its markers' mean positions from the truth's (h).
    pub mean_pose_error_h: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct TransferRow {
    pub setup: String,
    pub style: String,
    pub transfer_error_h: f64,
    pub do_nothing_error_h: f64,
    pub copy_by_name_error_h: f64,
    pub mean_pose_error_h: f64,
    pub amplitude_ratio: f64,
    pub limbs: Vec<LimbRow>,
    /// cadence(B')/cadence(truth) and speed(B')/speed(truth).
    pub cadence_ratio: Measure,
    pub speed_ratio: Measure,
    pub iterations: usize,
    pub converged: bool,
    pub solve_secs: f64,
}

impl TransferRow {
    pub fn error_over_copy(&self) -> f64 {
        self.transfer_error_h / self.copy_by_name_error_h.max(1e-12)
    }
    pub fn error_over_nothing(&self) -> f64 {
        self.transfer_error_h / self.do_nothing_error_h.max(1e-12)
    }
}

/// Travel-frame markers (/h) of a clip on the evaluation character.
fn markers_of(character: &Character, clip: &Clip) -> Result<DMatrix<f64>> {
    Ok(character
        .analyze(&clip.resampled(pipeline::DEFAULT_FPS))?
        .markers)
}

fn centred(x: &DMatrix<f64>) -> DMatrix<f64> {
    let mean = x.column_mean();
    let mut c = x.clone();
    for mut col in c.column_iter_mut() {
        col -= &mean;
    }
    c
}

/// Mean over markers of rms(B') / rms(truth), for markers that move in the truth.
fn amplitude_ratio(result: &DMatrix<f64>, truth: &DMatrix<f64>) -> f64 {
    amplitude_ratio_of(result, truth, &(0..truth.nrows() / 3).collect::<Vec<_>>())
}

/// `amplitude_ratio` over the markers `of`.
fn amplitude_ratio_of(result: &DMatrix<f64>, truth: &DMatrix<f64>, of: &[usize]) -> f64 {
    let (cr, ct) = (centred(result), centred(truth));
    let rms =
        |x: &DMatrix<f64>, p: usize| (x.rows(3 * p, 3).norm_squared() / x.ncols() as f64).sqrt();
    let moving: Vec<usize> = of.iter().copied().filter(|&p| rms(&ct, p) > 0.01).collect();
    moving
        .iter()
        .map(|&p| rms(&cr, p) / rms(&ct, p))
        .sum::<f64>()
        / moving.len().max(1) as f64
}

/// The lag (frames at `fps`) within ±0.5 s at which B''s markers `of` best correlate
/// with the truth's, in seconds: positive when B' is late.
fn phase_lag_s(result: &DMatrix<f64>, truth: &DMatrix<f64>, of: &[usize], fps: f64) -> f64 {
    let (cr, ct) = (centred(result), centred(truth));
    let k = cr.ncols().min(ct.ncols()) as i64;
    let max_lag = ((0.5 * fps).round() as i64).min(k / 2);
    let correlation = |lag: i64| {
        let (mut dot, mut n) = (0.0, 0usize);
        for t in 0..k {
            let u = t + lag;
            if u < 0 || u >= k {
                continue;
            }
            for &p in of {
                dot += cr
                    .fixed_view::<3, 1>(3 * p, u as usize)
                    .dot(&ct.fixed_view::<3, 1>(3 * p, t as usize));
            }
            n += 1;
        }
        dot / n.max(1) as f64
    };
    let best = (-max_lag..=max_lag)
        .max_by(|&a, &b| correlation(a).total_cmp(&correlation(b)))
        .unwrap_or(0);
    best as f64 / fps
}

/// Which markers, by their name labels, belong to a limb.
type LabelFilter<'a> = &'a dyn Fn(&labels::Label) -> bool;

/// B''s limbs against the truth's, by the markers' name labels (display only).
fn limb_rows(
    character: &Character,
    result: &DMatrix<f64>,
    truth: &DMatrix<f64>,
    fps: f64,
) -> Vec<LimbRow> {
    use labels::{Part, Side};
    let la = labels::marker_labels(character);
    let limbs: [(&str, LabelFilter); 5] = [
        ("spine and head", &|l| {
            matches!(l.part, Part::Spine | Part::Head)
        }),
        ("left arm", &|l| l.part == Part::Arm && l.side == Side::Left),
        ("right arm", &|l| {
            l.part == Part::Arm && l.side == Side::Right
        }),
        ("left leg", &|l| l.part == Part::Leg && l.side == Side::Left),
        ("right leg", &|l| {
            l.part == Part::Leg && l.side == Side::Right
        }),
    ];
    limbs
        .iter()
        .filter_map(|(name, of)| {
            let markers: Vec<usize> = (0..la.len()).filter(|&m| of(&la[m])).collect();
            (!markers.is_empty()).then(|| LimbRow {
                limb: (*name).into(),
                amplitude_ratio: amplitude_ratio_of(result, truth, &markers),
                phase_lag_s: phase_lag_s(result, truth, &markers, fps),
                mean_pose_error_h: mean_pose_error_of(result, truth, &markers),
            })
        })
        .collect()
}

fn mean_pose_error(result: &DMatrix<f64>, truth: &DMatrix<f64>) -> f64 {
    mean_pose_error_of(result, truth, &(0..truth.nrows() / 3).collect::<Vec<_>>())
}

/// `mean_pose_error` over the markers `of`.
fn mean_pose_error_of(result: &DMatrix<f64>, truth: &DMatrix<f64>, of: &[usize]) -> f64 {
    let (a, b) = (result.column_mean(), truth.column_mean());
    of.iter()
        .map(|&p| (a.rows(3 * p, 3) - b.rows(3 * p, 3)).norm())
        .sum::<f64>()
        / of.len().max(1) as f64
}

/// Transfer from the Bandai normal walk onto `setup`'s B, against the edited A'.
pub fn transfer_against_truth(
    dir: &Path,
    setup: &TruthSetup,
    style: &str,
    settings: &PipelineSettings,
) -> Result<TransferRow> {
    let normal = bandai(dir, "normal")?;
    let styled = bandai(dir, style)?;
    let b_take = load(
        &dir.join(format!("human/bandai1_walk_{}.bvh", setup.b_take)),
        None,
        None,
        None,
    )?;
    let edit = SkeletonEdit::new(&b_take, &setup.edit)
        .with_context(|| format!("the Bandai clip has no {} joint", setup.edit.fold))?;
    let target = edit.apply(&b_take);
    let truth = edit.apply(&styled);
    let request = TransferRequest {
        source: normal.clone(),
        source_new: styled.clone(),
        target: target.clone(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: settings.clone(),
    };
    let outcome = pipeline::run(&request, |_| std::ops::ControlFlow::Continue(()))?;
    let evaluation_character = Character::new(
        target.skeleton.clone(),
        Some(&target.resampled(pipeline::DEFAULT_FPS)),
    );
    let analyse =
        |clip: &Clip| evaluation_character.analyze(&clip.resampled(pipeline::DEFAULT_FPS));
    let (a_truth, a_result, a_nothing) =
        (analyse(&truth)?, analyse(&outcome.clip)?, analyse(&target)?);
    // The same feet for both gaits: found on B's own walk.
    let feet = gait::find_feet(
        &evaluation_character.skeleton,
        &evaluation_character.markers,
        &a_nothing.markers,
    );
    let gait_truth = gait::measure(&a_truth, &evaluation_character.markers, &feet);
    let gait_result = gait::measure(&a_result, &evaluation_character.markers, &feet);
    let (x_truth, x_result, x_nothing) = (a_truth.markers, a_result.markers, a_nothing.markers);
    let height_ratio = {
        let ha = Character::new(normal.skeleton.clone(), Some(&normal)).example_scale;
        evaluation_character.example_scale / ha
    };
    let x_copy = markers_of(
        &evaluation_character,
        &edit.copy_by_name(&styled, height_ratio),
    )?;
    let error = |x: &DMatrix<f64>| mean_marker_error(x, &x_truth, &dtw_path(x, &x_truth));
    let limbs = limb_rows(
        &evaluation_character,
        &x_result,
        &x_truth,
        pipeline::DEFAULT_FPS,
    );
    Ok(TransferRow {
        setup: setup.name.into(),
        style: style.into(),
        transfer_error_h: error(&x_result),
        do_nothing_error_h: error(&x_nothing),
        copy_by_name_error_h: error(&x_copy),
        mean_pose_error_h: mean_pose_error(&x_result, &x_truth),
        amplitude_ratio: amplitude_ratio(&x_result, &x_truth),
        limbs,
        cadence_ratio: gait_result
            .cadence_hz
            .ratio(&gait_truth.cadence_hz, "cadence(B')/cadence(truth)"),
        speed_ratio: gait_result
            .speed_h_per_sec
            .ratio(&gait_truth.speed_h_per_sec, "speed(B')/speed(truth)"),
        iterations: outcome.result.iterations,
        converged: outcome.result.converged,
        solve_secs: outcome.prepared.timings().solve,
    })
}

/// One transfer's locomotion against the analogy and against B's own gait.
#[derive(Clone, Debug, Serialize)]
pub struct LocomotionRow {
    pub case: String,
    pub run: &'static str,
    pub speed_ratio: Measure,
    pub speed_ratio_target: Measure,
    pub cadence_ratio: Measure,
    pub cadence_ratio_target: Measure,
    pub stride_length_h: Measure,
    pub target_stride_length_h: Measure,
    pub foot_skate_h_per_sec: Measure,
    pub target_foot_skate_h_per_sec: Measure,
    pub feet: usize,
    pub lowest_foot_h: Measure,
    /// Mean share of frames with a foot in contact, B' and B.
    pub contact_share: f64,
    pub target_contact_share: f64,
    pub max_joint_jump_deg: f64,
    /// Joints of B' beyond B's range, and turning faster than B's own (the report's
    /// quality checks `ranges` and `turns`); `None` for B itself.
    pub joints_beyond_range: Option<usize>,
    pub joints_turning_fast: Option<usize>,
    pub in_place: bool,
    pub notes: Vec<String>,
}

fn mean_contact_share(g: &Gait) -> f64 {
    g.feet.iter().map(|f| f.contact_share).sum::<f64>() / g.feet.len().max(1) as f64
}

/// The runs each locomotion case is measured under.
pub fn locomotion_runs() -> Vec<(&'static str, PipelineSettings)> {
    let no_planting = PipelineSettings {
        foot_planting: false,
        ..PipelineSettings::default()
    };
    vec![
        ("default", PipelineSettings::default()),
        ("no-foot-planting", no_planting),
        ("reference", PipelineSettings::reference()),
    ]
}

/// Transfers A → A' onto B under `settings` and measures B''s locomotion.
pub fn locomotion_row(
    case: &str,
    run: &'static str,
    request: TransferRequest,
) -> Result<LocomotionRow> {
    let outcome = pipeline::run(&request, |_| std::ops::ControlFlow::Continue(()))?;
    let r = motion_engine::report::build(
        &outcome.prepared,
        &outcome.result,
        &outcome.clip,
        outcome.prepared.timings(),
    );
    let l = r.locomotion;
    let b = l
        .target
        .clone()
        .context("the locomotion cases have a Q_B")?;
    Ok(LocomotionRow {
        case: case.into(),
        run,
        speed_ratio: l.speed_ratio,
        speed_ratio_target: l.speed_ratio_target,
        cadence_ratio: l.cadence_ratio,
        cadence_ratio_target: l.cadence_ratio_target,
        stride_length_h: l.result.stride_length_h.clone(),
        target_stride_length_h: b.stride_length_h.clone(),
        foot_skate_h_per_sec: l.result.foot_skate_h_per_sec.clone(),
        target_foot_skate_h_per_sec: b.foot_skate_h_per_sec.clone(),
        feet: l.result.feet.len(),
        lowest_foot_h: l.result.lowest_foot_h.clone(),
        contact_share: mean_contact_share(&l.result),
        target_contact_share: mean_contact_share(&b),
        max_joint_jump_deg: l.max_joint_jump_deg,
        joints_beyond_range: quality_count(&r.quality, "ranges"),
        joints_turning_fast: quality_count(&r.quality, "turns"),
        in_place: l.in_place,
        notes: l.notes,
    })
}

/// The count a quality check of the report measured (joints beyond range, turning fast).
fn quality_count(q: &motion_engine::quality::Quality, measure: &str) -> Option<usize> {
    q.checks
        .iter()
        .find(|c| c.measure == measure)
        .and_then(|c| c.value)
        .map(|v| v as usize)
}

/// The do-nothing baseline: B' = B, measured as B' would be.
pub fn do_nothing_row(case: &str, request: &TransferRequest) -> Result<LocomotionRow> {
    let fps = request.settings.fps;
    let target = request.target.resampled(fps);
    let (character, analysis) = Character::from_example(&target, fps)?;
    let feet = gait::find_feet(&character.skeleton, &character.markers, &analysis.markers);
    let b = gait::measure(&analysis, &character.markers, &feet);
    let (jump, _) = gait::max_joint_jump_deg(&target);
    let one = |what: &str| Measure::of(1.0).ratio(&Measure::of(1.0), what);
    Ok(LocomotionRow {
        case: case.into(),
        run: "do nothing (B' = B)",
        speed_ratio: one("speed"),
        speed_ratio_target: Measure::none("not a transfer"),
        cadence_ratio: one("cadence"),
        cadence_ratio_target: Measure::none("not a transfer"),
        stride_length_h: b.stride_length_h.clone(),
        target_stride_length_h: b.stride_length_h.clone(),
        foot_skate_h_per_sec: b.foot_skate_h_per_sec.clone(),
        target_foot_skate_h_per_sec: b.foot_skate_h_per_sec.clone(),
        feet: feet.len(),
        lowest_foot_h: b.lowest_foot_h.clone(),
        contact_share: mean_contact_share(&b),
        target_contact_share: mean_contact_share(&b),
        max_joint_jump_deg: jump,
        joints_beyond_range: None,
        joints_turning_fast: None,
        in_place: b.in_place,
        notes: Vec::new(),
    })
}

/// The locomotion cases: human → dog in four styles, human → child (the demo's own
/// characters), and the Bandai old walk onto each rig in ../shared/data/rigs.
pub fn locomotion_cases(dir: &Path) -> Result<Vec<(String, Result<TransferRequest>)>> {
    let normal = bandai(dir, "normal")?;
    let request = |source_new: Clip, target: Clip| TransferRequest {
        source: normal.clone(),
        source_new,
        target,
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    let mut cases = Vec::new();
    for style in ["old", "proud", "tired", "not-confident"] {
        let r = request(bandai(dir, style)?, dog_walk(dir)?);
        cases.push((format!("human → dog, {style}"), Ok(r)));
    }
    let mut child = motion_engine::demo::case_request("child-march")?;
    child.settings = PipelineSettings::default();
    cases.push(("demo human → child, march".into(), Ok(child)));
    let rigs = dir.join("../rigs");
    for (name, file, animation) in [
        ("wolf", "quadruped/quaternius_wolf.glb", "Walk"),
        (
            "farm cow",
            "quadruped/quaternius_farm_cow.glb",
            "Armature|Armature|Walk",
        ),
        ("rat", "quadruped/quaternius_rat.glb", "Rat_Walk"),
        ("casual man", "humanoid/quaternius_casual_male.glb", "Walk"),
        ("Xia actor", "humanoid/xia_normal_walk.bvh", ""),
    ] {
        let path = rigs.join(file);
        if !path.is_file() {
            continue;
        }
        let animation = (!animation.is_empty()).then(|| animation.to_string());
        let old = bandai(dir, "old")?;
        let r = load(&path, animation, None, None).map(|b| request(old, b));
        cases.push((format!("human → {name}, old"), r));
    }
    Ok(cases)
}

#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    pub correspondence: Vec<CorrespondenceRow>,
    pub rigs: Vec<RigRow>,
    pub transfer: Vec<TransferRow>,
    pub locomotion: Vec<LocomotionRow>,
    /// Cases that could not be run, and why.
    pub failures: Vec<(String, String)>,
}

/// Which tables `evaluate` makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scope {
    All,
    /// The correspondence tables only (a quick look at the rigs), no transfers.
    CorrespondenceOnly,
    /// The transfers against ground truth only (fidelity).
    TruthOnly,
}

/// The tables of `scope`.
pub fn evaluate(
    dir: &Path,
    settings: &PipelineSettings,
    scope: Scope,
    progress: &mut dyn FnMut(&str),
) -> Result<Evaluation> {
    let normal = bandai(dir, "normal")?;
    let edit = SkeletonEdit::new(&normal, &edit::EDIT_SHORT_LEGS)
        .context("the Bandai clip has no Chest joint")?;
    let targets = [
        (
            "CMU 08_01",
            load(
                &dir.join("human/cmu_08_01_walk_trimmed.bvh"),
                None,
                None,
                None,
            )?,
        ),
        ("Bandai edited", edit.apply(&normal)),
        ("MANN dog", dog_walk(dir)?),
    ];
    let mut correspondence = Vec::new();
    let (correspondence_only, truth_only) = (
        scope == Scope::CorrespondenceOnly,
        scope == Scope::TruthOnly,
    );
    let targets = if truth_only {
        &targets[..0]
    } else {
        &targets[..]
    };
    for (name, target) in targets {
        for mode in [
            CorrespondenceMode::Paper,
            CorrespondenceMode::Aligned,
            CorrespondenceMode::Structural,
        ] {
            progress(&format!("correspondence {name} ({})", mode.name()));
            correspondence.push(correspondence_accuracy(&normal, target, mode, name)?);
        }
    }
    let data = dir.parent().unwrap_or(dir);
    let mut rigs = Vec::new();
    let takes = if truth_only {
        &RIG_TAKES[..0]
    } else {
        &RIG_TAKES[..]
    };
    for &take in takes {
        progress(&format!("correspondence on {} (structural)", take.0));
        rigs.push(rig_row(&normal, data, take));
    }
    let mut transfer = Vec::new();
    let styles: &[&str] = if correspondence_only { &[] } else { &STYLES };
    for setup in &TRUTH_SETUPS {
        for &style in styles {
            progress(&format!("transfer normal → {style} ({})", setup.name));
            transfer.push(transfer_against_truth(dir, setup, style, settings)?);
        }
    }
    let mut locomotion = Vec::new();
    let mut failures = Vec::new();
    let runs = if *settings == PipelineSettings::default() {
        locomotion_runs()
    } else {
        vec![("given settings", settings.clone())]
    };
    let cases = if correspondence_only || truth_only {
        Vec::new()
    } else {
        locomotion_cases(dir)?
    };
    for (case, request) in cases {
        progress(&format!("locomotion: {case}"));
        let request = match request {
            Ok(r) => r,
            Err(e) => {
                failures.push((case, format!("{e:#}")));
                continue;
            }
        };
        match do_nothing_row(&case, &request) {
            Ok(r) => locomotion.push(r),
            Err(e) => failures.push((case.clone(), format!("{e:#}"))),
        }
        for (run, s) in &runs {
            let mut r = request.clone();
            r.settings = s.clone();
            // A panic is a bug to report, not a reason to lose the other cases.
            let row = std::panic::catch_unwind(|| locomotion_row(&case, run, r));
            match row {
                Ok(Ok(row)) => locomotion.push(row),
                Ok(Err(e)) => failures.push((format!("{case} ({run})"), format!("{e:#}"))),
                Err(_) => failures.push((format!("{case} ({run})"), "panicked".into())),
            }
        }
    }
    Ok(Evaluation {
        correspondence,
        rigs,
        transfer,
        locomotion,
        failures,
    })
}

pub fn print_tables(e: &Evaluation) {
    println!("\nCorrespondence accuracy (A = Bandai normal walk)");
    println!("| target | mode | matched | accuracy | ignoring sides |\n|---|---|---|---|---|");
    for r in &e.correspondence {
        println!(
            "| {} | {} | {}/{} | {:.1} % | {:.1} % |",
            r.target,
            r.mode,
            r.matched,
            r.target_markers,
            100.0 * r.accuracy,
            100.0 * r.accuracy_ignoring_sides
        );
    }
    println!("\nStructural correspondence on other rigs and takes (A = Bandai normal walk)");
    println!("| rig | body root | body DOFs | markers | matched / eligible | accuracy | ignoring sides |\n|---|---|---|---|---|---|---|");
    for r in &e.rigs {
        match &r.error {
            Some(err) => println!("| {} | error: {} | | | | | |", r.rig, err.replace('|', "/")),
            None => println!(
                "| {} | {} | {} | {} | {}/{} | {:.1} % | {:.1} % |",
                r.rig,
                r.body_root,
                r.body_dofs,
                r.markers,
                r.matched,
                r.eligible,
                100.0 * r.accuracy,
                100.0 * r.accuracy_ignoring_sides
            ),
        }
    }
    if e.transfer.is_empty() && e.locomotion.is_empty() {
        return;
    }
    println!("\nTransfer against ground truth (A = Bandai normal walk; B = a Bandai take on an edited skeleton; errors in h after DTW; cadence and speed as B'/truth)");
    for setup in TRUTH_SETUPS {
        let rows: Vec<&TransferRow> = e
            .transfer
            .iter()
            .filter(|r| r.setup == setup.name)
            .collect();
        if rows.is_empty() {
            continue;
        }
        println!(
            "\n{} (B = {}, {})",
            setup.name, setup.b_take, setup.edit.name
        );
        println!("| A' style | transfer | do nothing | copy by name | x copy | x nothing | mean pose | amplitude | cadence | speed | iterations | solve s |\n|---|---|---|---|---|---|---|---|---|---|---|---|");
        for r in &rows {
            println!(
                "| {} | {:.4} | {:.4} | {:.4} | {:.2} | {:.2} | {:.4} | {:.2} | {} | {} | {}{} | {:.2} |",
                r.style,
                r.transfer_error_h,
                r.do_nothing_error_h,
                r.copy_by_name_error_h,
                r.error_over_copy(),
                r.error_over_nothing(),
                r.mean_pose_error_h,
                r.amplitude_ratio,
                cell(&r.cadence_ratio, 3),
                cell(&r.speed_ratio, 3),
                r.iterations,
                if r.converged { "" } else { " (not converged)" },
                r.solve_secs
            );
        }
        let n = rows.len() as f64;
        let mean = |f: &dyn Fn(&TransferRow) -> f64| rows.iter().map(|r| f(r)).sum::<f64>() / n;
        println!(
            "| mean | {:.4} | {:.4} | {:.4} | {:.2} | {:.2} | {:.4} | {:.2} | | | | |",
            mean(&|r| r.transfer_error_h),
            mean(&|r| r.do_nothing_error_h),
            mean(&|r| r.copy_by_name_error_h),
            mean(&|r| r.error_over_copy()),
            mean(&|r| r.error_over_nothing()),
            mean(&|r| r.mean_pose_error_h),
            mean(&|r| r.amplitude_ratio),
        );
        println!(
            "\nPer limb, {} (amplitude B'/truth / B''s lag in s / mean pose error in h)",
            setup.name
        );
        let limbs: Vec<&str> = rows[0].limbs.iter().map(|l| l.limb.as_str()).collect();
        println!(
            "| A' style | {} |\n|---{}|",
            limbs.join(" | "),
            "|---".repeat(limbs.len())
        );
        for r in &rows {
            let cells: Vec<String> = r
                .limbs
                .iter()
                .map(|l| {
                    format!(
                        "{:.2} / {:+.3} / {:.4}",
                        l.amplitude_ratio, l.phase_lag_s, l.mean_pose_error_h
                    )
                })
                .collect();
            println!("| {} | {} |", r.style, cells.join(" | "));
        }
    }
    println!("\nLocomotion of B' (speeds and strides in h of B; skate in h/s over B's feet; B's own value after the slash)");
    println!("| case | run | speed ratio (analogy) | cadence ratio (analogy) | stride h | skate | feet | lowest foot h | contact | max jump ° | joints beyond range / turning fast |\n|---|---|---|---|---|---|---|---|---|---|---|");
    let count = |n: Option<usize>| n.map_or("-".to_owned(), |n| n.to_string());
    for r in &e.locomotion {
        println!(
            "| {} | {}{} | {} ({}) | {} ({}) | {} / {} | {} / {} | {} | {} | {:.2} / {:.2} | {:.1} | {} / {} |",
            r.case,
            r.run,
            if r.in_place { ", in place" } else { "" },
            cell(&r.speed_ratio, 3),
            cell(&r.speed_ratio_target, 3),
            cell(&r.cadence_ratio, 3),
            cell(&r.cadence_ratio_target, 3),
            cell(&r.stride_length_h, 2),
            cell(&r.target_stride_length_h, 2),
            cell(&r.foot_skate_h_per_sec, 3),
            cell(&r.target_foot_skate_h_per_sec, 3),
            r.feet,
            cell(&r.lowest_foot_h, 3),
            r.contact_share,
            r.target_contact_share,
            r.max_joint_jump_deg,
            count(r.joints_beyond_range),
            count(r.joints_turning_fast),
        );
    }
    for (case, why) in &e.failures {
        println!("\nnot measured: {case}: {why}");
    }
}

/// A table cell: the value, or "null" (the reason is in the JSON).
fn cell(m: &Measure, digits: usize) -> String {
    m.value.map_or("null".into(), |v| format!("{v:.digits$}"))
}
