//! The whole transfer, stage by stage (ALGORITHM.md §1–§7): characters and analyses,
//! correspondence, the transfer problem, and the synthesis of Q_B' from a solution.
//! `run` chains the stages for the command line; the app's worker calls `prepare` and
//! `transfer::solve` itself so that it can stream iterates and start from the previous
//! solution. Every solve prepares again: an edit redoes the analysis and the
//! correspondence, and only the solution is carried over (as a warm start).

use crate::character::{AnalysisError, Character, ClipAnalysis};
use crate::clip::Clip;
use crate::constraints::{to_dof_constraints, ConstraintError, PoseConstraint};
use crate::controls::{Follower, Followers};
use crate::correspondence::structure::BodyStructure;
use crate::correspondence::{
    automatic, with_manual_pairs, Correspondence, CorrespondenceError, CorrespondenceSettings,
    ManualPair, MotionSide,
};
use crate::limits::JointLimits;
use crate::locomotion::gait::FOOT_HEIGHT_H;
use crate::locomotion::planting::{foot_steps, plant_feet, plant_feet_looped, Path};
use crate::locomotion::retime::Retiming;
use crate::locomotion::{GaitInputs, LocomotionPlan, RootMotion, Travel};
use crate::markers::MarkerKind;
use crate::pca::Pca;
use crate::skeleton::Pose;
use crate::transfer::kinematics::BodyKinematics;
use crate::transfer::{Coordinations, TrackedMarker, TransferProblem, TransferSettings};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Common analysis rate (ALGORITHM.md §1).
pub const DEFAULT_FPS: f64 = 30.0;
/// A joint outside the body moves in B when it turns more than this (rad) from B's first
/// frame (`free_joints_from_b`)...
const FREE_JOINT_MOVES_RAD: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// ... or shifts more than this (h).
const FREE_JOINT_MOVES_H: f64 = 1e-3;

/// The settings of a whole transfer: analysis rate, correspondence, components, the
/// solver's terms and the locomotion rules. `Default` is the project's measured best;
/// `reference()` is the paper's formulation as ALGORITHM.md fixes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipelineSettings {
    /// Common rate the clips are resampled to before analysis (ALGORITHM.md §1).
    pub fps: f64,
    /// How markers are matched (ALGORITHM.md §4).
    pub correspondence: CorrespondenceSettings,
    /// Components L; the rule of ALGORITHM.md §3 on Q_A' when `None`.
    pub components: Option<usize>,
    /// Terms, weights and solver of the space-time transfer (ALGORITHM.md §5).
    pub transfer: TransferSettings,
    /// Pin B''s feet in contact to the floor along its path (`locomotion::planting`);
    /// off in the reference (ALGORITHM.md §6 has no planting).
    pub foot_planting: bool,
    /// When B' steps: at B's cadence scaled by A''s (the default) or frame by frame as
    /// A' does (the reference).
    #[serde(default)]
    pub retiming: Retiming,
    /// Where B' goes: walking speeds in analogy (the default) or §6's rule.
    #[serde(default)]
    pub travel: Travel,
    /// Hold each rotational DOF of B' within B's own range plus a margin
    /// (`limits`). Off by default: measured on the evaluation it raised the
    /// ground-truth error 0.0332 → 0.0345 h and paw skate (old / proud / tired) 0.092 /
    /// 0.132 / 0.148 → 0.105 / 0.231 / 0.197 h/s, while lowering the largest joint
    /// turn 50 → 36°. The violations are reported either way.
    #[serde(default)]
    pub joint_limits: bool,
    /// Whether B''s root travels or stays in place (by default as B's own walk).
    #[serde(default)]
    pub root_motion: RootMotion,
    /// How much larger a B marker moves than the A marker it follows: one gain per
    /// match (ALGORITHM.md §4, the reference) or per axis of the travel frame.
    #[serde(default)]
    pub gains: Gains,
    /// A DOF of B that no tracked marker sees and no pose constraint holds (a tail, an
    /// ear, a toe no A marker follows) plays B's own motion in B', at B''s stride:
    /// the solve leaves it at B's mean pose, which froze it (the reference).
    #[serde(default = "default_true")]
    pub unseen_from_b: bool,
}

fn default_true() -> bool {
    true
}

/// The gain of a match in the tracking term (`--gains`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Gains {
    /// ρ = rms(B marker) / rms(A marker), capped at 3, on all three axes (ALGORITHM.md
    /// §4).
    Scalar,
    /// On each axis of the travel frame (forward, up, side), rms(B) / rms(A) on that
    /// axis, at most the match's ρ: a direction B's marker hardly moves in is not
    /// amplified because B's marker moves a lot in another (a dog's head bobs but does
    /// not sway, so a marching human's head sway is not tripled onto it). Measured
    /// against `Scalar` (docs/measurements.md, 2026-12-25): over the 27 shared rigs,
    /// joints beyond B's range 119 → 88 and turning faster than B's 283 → 251; the
    /// demo dog's neck swings ±12° instead of ±55°; truth errors 0.0429 → 0.0419 h
    /// (setup 1) and 0.0549 → 0.0566 h (setup 2).
    #[default]
    PerAxis,
}

impl Gains {
    /// The option's name, as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Gains::Scalar => "scalar",
            Gains::PerAxis => "per-axis",
        }
    }
}

impl Default for PipelineSettings {
    fn default() -> Self {
        PipelineSettings {
            fps: DEFAULT_FPS,
            correspondence: CorrespondenceSettings::default(),
            components: None,
            transfer: TransferSettings::default(),
            foot_planting: true,
            retiming: Retiming::default(),
            travel: Travel::default(),
            joint_limits: false,
            root_motion: RootMotion::default(),
            gains: Gains::default(),
            unseen_from_b: true,
        }
    }
}

impl PipelineSettings {
    /// The paper's formulation as ALGORITHM.md fixes it: paper-mode correspondence, no
    /// mean-shift term, w_mean 10, w_pose 100, w_reg 1e-3, frame-by-frame timing, the §6
    /// root speed (the root always travels) and no foot planting.
    pub fn reference() -> PipelineSettings {
        let mut s = PipelineSettings::default();
        s.correspondence.mode = crate::correspondence::CorrespondenceMode::Paper;
        s.transfer.w_mean_shift = 0.0;
        s.transfer.w_mean = 10.0;
        s.transfer.w_pose = 100.0;
        s.transfer.w_reg = 1e-3;
        s.foot_planting = false;
        s.retiming = Retiming::FrameByFrame;
        s.travel = Travel::Reference;
        s.joint_limits = false;
        s.root_motion = RootMotion::Travel;
        s.gains = Gains::Scalar;
        s.unseen_from_b = false;
        s
    }
}

/// The inputs of one transfer.
#[derive(Clone, Debug)]
pub struct TransferRequest {
    /// Q_A: the source's example motion.
    pub source: Clip,
    /// Q_A': the source's new motion.
    pub source_new: Clip,
    /// B: its example motion Q_B, or only its skeleton (`target_has_example` false).
    pub target: Clip,
    /// Whether `target` carries an example motion Q_B (else only manual pairs match).
    pub target_has_example: bool,
    /// Manual marker pairs, applied over (or, without Q_B, instead of) the automatic ones.
    pub pairs: Vec<ManualPair>,
    /// Poses B' must hold at given frames (paper §3, "Dog march with pose").
    pub constraints: Vec<PoseConstraint>,
    /// The settings of every stage.
    pub settings: PipelineSettings,
}

/// Why a transfer could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A clip could not be analysed (its skeleton, DOFs or motion).
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// The correspondence could not be formed (bad manual pairs, no markers).
    #[error(transparent)]
    Correspondence(#[from] CorrespondenceError),
    /// A pose constraint names a joint or frame B does not have.
    #[error(transparent)]
    Constraint(#[from] ConstraintError),
    /// Q_A and Q_A' are on skeletons of different sizes.
    #[error("the source example and the source's new motion are on different skeletons ({a} and {b} joints); Q_A and Q_A' must share one")]
    SourceSkeletons {
        /// Joints of Q_A's skeleton.
        a: usize,
        /// Joints of Q_A''s skeleton.
        b: usize,
    },
    /// B has no example motion and no manual pair was given.
    #[error("the target has no example motion and no manual pairs were given: without Q_B only manual pairs can say which markers correspond (give --pairs)")]
    NoPairsWithoutExample,
    /// Nothing was matched at this mode and threshold.
    #[error("no target marker is matched to a source marker ({mode} mode, threshold {threshold}); lower the threshold or add manual pairs")]
    NoMatches {
        /// The correspondence mode's name.
        mode: &'static str,
        /// The score threshold used.
        threshold: f64,
    },
    /// B has no DOF below its body root to drive.
    #[error("the target has no degrees of freedom below its body root")]
    NoTargetDofs,
    /// Q_A' holds still: every DOF is constant.
    #[error(
        "the source's new motion does not move (all its DOFs are constant); nothing to transfer"
    )]
    StaticSource,
    /// A clip that must carry motion holds one pose (an empty animation stack, a rest
    /// or T-pose).
    #[error("{role} ('{name}') does not move: every joint holds one pose (an empty animation stack, a rest or T-pose?); choose an animation that moves")]
    StaticClip {
        /// Which input: "the source example (A)", "the target example (B)".
        role: &'static str,
        /// The clip's name (file and animation).
        name: String,
    },
    /// The solve diverged: its objective is not finite.
    #[error("the solve diverged (the objective is not finite): lower the weights, or reset and solve again")]
    Diverged,
    /// The synthesised B' holds one pose although A' moves: nothing was transferred.
    #[error("the result B' does not move although A' does: nothing was transferred (check the correspondence: {matched} target markers matched)")]
    StillResult {
        /// Target markers matched to a source marker.
        matched: usize,
    },
}

/// Wall time of each stage, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Timings {
    /// Reading the clips (filled in by the caller, which does the import).
    pub import: f64,
    /// Characters, marker analyses and eigen analysis.
    pub pca: f64,
    /// Matching B's markers to A's.
    pub correspondence: f64,
    /// The space-time solve.
    pub solve: f64,
    /// Writing the outputs (filled in by the caller).
    pub export: f64,
    /// From the first import to the last write.
    pub total: f64,
}

/// Everything computed before the solve.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// A, built from Q_A.
    pub(crate) source: Character,
    /// B, built from its clip (with or without example motion).
    pub(crate) target: Character,
    /// Q_A resampled and analysed (markers, DOFs, body scale h_A).
    pub(crate) source_analysis: ClipAnalysis,
    /// Q_A' as B' is timed (`locomotion::retime`): its poses and markers at B''s
    /// frames.
    pub(crate) source_new_analysis: ClipAnalysis,
    /// Q_B analysed, when B has an example motion.
    pub(crate) target_analysis: Option<ClipAnalysis>,
    /// Which marker of B follows which of A, with sign and gain.
    pub(crate) correspondence: Correspondence,
    /// The body-part map with its confidence (structural mode; empty otherwise).
    pub(crate) part_map: Vec<crate::correspondence::parts::PartPairing>,
    /// The solver's problem: tracked markers, eigenmotion n_A'(t), weights.
    pub(crate) problem: TransferProblem,
    /// B's clip as given (skeleton, rest pose, mesh), from which Q_B' is built.
    pub(crate) target_clip: Clip,
    /// Q_A''s clip name (names the exported animation).
    pub(crate) source_new_name: String,
    /// The correspondence mode's name, for the report.
    pub(crate) correspondence_mode: &'static str,
    /// Whether B''s contact feet are pinned to the floor after the solve.
    pub(crate) foot_planting: bool,
    /// When B' steps and where it goes.
    pub(crate) locomotion: LocomotionPlan,
    /// B's joint ranges (when B has an example): reported against, and held to when
    /// `apply_limits`.
    pub(crate) limits: Option<JointLimits>,
    /// Whether B' is held within `limits`.
    pub(crate) apply_limits: bool,
    /// Whether the DOFs the solve does not see play B's own motion
    /// (`PipelineSettings::unseen_from_b`).
    pub(crate) unseen_from_b: bool,
    /// Joints outside B's body that follow a body joint in B's example (IK targets,
    /// foot controls); B' keeps them with their leaders.
    pub(crate) followers: Followers,
    /// Wall time of the stages so far.
    pub(crate) timings: Timings,
}

impl Prepared {
    /// A, built from Q_A.
    pub fn source(&self) -> &Character {
        &self.source
    }

    /// B, built from its clip (with or without example motion).
    pub fn target(&self) -> &Character {
        &self.target
    }

    /// Q_A resampled and analysed (markers, DOFs, body scale h_A).
    pub fn source_analysis(&self) -> &ClipAnalysis {
        &self.source_analysis
    }

    /// Q_A' as B' is timed: its poses and markers at B''s frames.
    pub fn source_new_analysis(&self) -> &ClipAnalysis {
        &self.source_new_analysis
    }

    /// Q_B analysed, when B has an example motion.
    pub fn target_analysis(&self) -> Option<&ClipAnalysis> {
        self.target_analysis.as_ref()
    }

    /// Which marker of B follows which of A, with sign and gain.
    pub fn correspondence(&self) -> &Correspondence {
        &self.correspondence
    }

    /// The body-part map with its confidence (structural mode; empty otherwise).
    pub fn part_map(&self) -> &[crate::correspondence::parts::PartPairing] {
        &self.part_map
    }

    /// The solver's problem: tracked markers, eigenmotion n_A'(t), weights.
    pub fn problem(&self) -> &TransferProblem {
        &self.problem
    }

    /// B's clip as given (skeleton, rest pose, mesh), from which Q_B' is built.
    pub fn target_clip(&self) -> &Clip {
        &self.target_clip
    }

    /// When B' steps and where it goes.
    pub fn locomotion(&self) -> &LocomotionPlan {
        &self.locomotion
    }

    /// Joints outside B's body that follow a body joint in B's example (IK targets,
    /// foot controls).
    pub fn followers(&self) -> &Followers {
        &self.followers
    }

    /// Wall time of the stages so far.
    pub fn timings(&self) -> Timings {
        self.timings
    }

    /// Body scale h_B of the target.
    pub fn target_scale(&self) -> f64 {
        self.target_analysis
            .as_ref()
            .map_or(self.target.example_scale, |a| a.h)
    }

    /// The correspondence mode the problem was built with, for the report.
    pub fn problem_mode_name(&self) -> &'static str {
        self.correspondence_mode
    }

    /// B's travel direction in its example (radians about +Y; 0 without an example), the
    /// frame B''s root path is laid out in.
    pub fn target_travel_angle(&self) -> f64 {
        self.target_analysis
            .as_ref()
            .map_or(0.0, |a| a.travel_angle)
    }
}

/// F's regulariser per DOF from B's own motion (`TransferSettings::reg_from_target`):
/// 1 for a DOF that moves at least as much as B's median moving DOF (by standard
/// deviation), up to `max` for one B holds still. Empty when off or without B's motion.
fn reg_scale_from(b: Option<&ClipAnalysis>, max: f64) -> Vec<f64> {
    match b {
        Some(b) if max > 1.0 => reg_scale_of(&b.body_dofs, max),
        _ => Vec::new(),
    }
}

/// The rms of a row about its mean (a DOF's or a marker coordinate's spread over
/// frames).
fn row_spread(x: &DMatrix<f64>, row: usize) -> f64 {
    let r = x.row(row);
    let mean = r.mean();
    (r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

/// `reg_scale_from` on B's body DOFs (d × K).
fn reg_scale_of(body_dofs: &DMatrix<f64>, max: f64) -> Vec<f64> {
    let sd: Vec<f64> = (0..body_dofs.nrows())
        .map(|r| row_spread(body_dofs, r))
        .collect();
    let mut moving: Vec<f64> = sd.iter().copied().filter(|&v| v > 1e-9).collect();
    if moving.is_empty() {
        return Vec::new();
    }
    moving.sort_by(f64::total_cmp);
    let median = moving[moving.len() / 2];
    sd.iter()
        .map(|&v| (median / v.max(median / max)).clamp(1.0, max))
        .collect()
}

fn mean_of_rows(m: &DMatrix<f64>) -> DVector<f64> {
    m.column_mean()
}

/// B's mean pose v_B: the mean body DOFs of Q_B, or the rest pose.
fn target_mean_pose(target: &Character, analysis: Option<&ClipAnalysis>) -> DVector<f64> {
    match analysis {
        Some(a) => mean_of_rows(&a.body_dofs),
        None => {
            let world = target.skeleton.world_transforms(&target.fixed_pose);
            let (h, ground) =
                crate::character::body_scale(std::slice::from_ref(&world), target.body_root);
            let mut v = DVector::zeros(target.dof_count());
            v[0] = (world[target.body_root].position.y - ground) / h.max(1e-9);
            v
        }
    }
}

/// Correspondence for a request: automatic (when B has an example) with manual pairs
/// overriding.
pub fn correspond(
    source: &Character,
    source_analysis: &ClipAnalysis,
    target: &Character,
    target_analysis: Option<&ClipAnalysis>,
    pairs: &[ManualPair],
    settings: &CorrespondenceSettings,
) -> Result<Correspondence, PipelineError> {
    let auto = match target_analysis {
        Some(b) => {
            let a_side = MotionSide {
                character: source,
                markers: &source_analysis.markers,
                fps: source_analysis.fps,
            };
            let b_side = MotionSide {
                character: target,
                markers: &b.markers,
                fps: b.fps,
            };
            if !settings.part_map.is_empty() {
                // A hand-made part map that names what the characters lack is an
                // error, never an override silently ignored.
                let sa = BodyStructure::new(source, &source_analysis.markers);
                let sb = BodyStructure::new(target, &b.markers);
                crate::correspondence::parts::resolve(
                    source,
                    &sa,
                    target,
                    &sb,
                    &settings.part_map,
                )?;
            }
            automatic(&a_side, &b_side, settings)
        }
        None if pairs.is_empty() => return Err(PipelineError::NoPairsWithoutExample),
        None => Correspondence::default(),
    };
    let c = with_manual_pairs(auto, pairs, source, target)?;
    if c.matches.is_empty() {
        return Err(PipelineError::NoMatches {
            mode: settings.mode.name(),
            threshold: settings.threshold(),
        });
    }
    Ok(c)
}

/// The body-part map of a structural correspondence `c` of `target` to `source` (their
/// analyses' markers): every chain of B, the chain of A it follows, with confidence.
/// Empty without B's example motion (no structure from motion to map).
pub fn body_part_map(
    source: &Character,
    source_analysis: &ClipAnalysis,
    target: &Character,
    target_analysis: Option<&ClipAnalysis>,
    c: &Correspondence,
    settings: &CorrespondenceSettings,
) -> Vec<crate::correspondence::parts::PartPairing> {
    let Some(b) = target_analysis else {
        return Vec::new();
    };
    let sa = BodyStructure::new(source, &source_analysis.markers);
    let sb = BodyStructure::new(target, &b.markers);
    let overrides =
        crate::correspondence::parts::resolve(source, &sa, target, &sb, &settings.part_map)
            .unwrap_or_default();
    crate::correspondence::parts::part_map(source, &sa, target, &sb, c, &overrides)
}

/// Per axis of the travel frame (forward, up, side), how much larger B's marker moves
/// than A's (`Gains`). A manual pair keeps its own gain on every axis, as does a match
/// without B's example motion.
fn axis_gains_of(
    gains: Gains,
    m: &crate::correspondence::Match,
    a: &ClipAnalysis,
    b: Option<&ClipAnalysis>,
) -> [f64; 3] {
    let (Some(b), false, Gains::PerAxis) = (b, m.manual, gains) else {
        return [m.gain; 3];
    };
    [0, 1, 2].map(|r| {
        let (rb, ra) = (
            row_spread(&b.markers, 3 * m.target_marker + r),
            row_spread(&a.markers, 3 * m.source_marker + r),
        );
        if ra <= 0.0 {
            return m.gain;
        }
        (rb / ra).min(m.gain)
    })
}

/// Tracked markers of the transfer: B' marker i moves like s ρ (x_A',j − x̄_A',j), ρ
/// one gain or one per axis (`Gains`).
fn tracked_markers(
    gains: Gains,
    correspondence: &Correspondence,
    source_analysis: &ClipAnalysis,
    source_new: &ClipAnalysis,
    target_analysis: Option<&ClipAnalysis>,
) -> Vec<TrackedMarker> {
    let mean_new = source_new.markers.column_mean();
    let mean_a = source_analysis.markers.column_mean();
    let mean_b = target_analysis.map(|b| b.markers.column_mean());
    correspondence
        .matches
        .iter()
        .map(|m| {
            let j = m.source_marker;
            let k = source_new.frames;
            let sg = axis_gains_of(gains, m, source_analysis, target_analysis).map(|g| m.sign * g);
            let target = DMatrix::from_fn(3, k, |r, t| {
                sg[r] * (source_new.markers[(3 * j + r, t)] - mean_new[3 * j + r])
            });
            let mean_target = mean_b.as_ref().map(|mb| {
                let i = m.target_marker;
                let mut t = [0, 1, 2]
                    .map(|r| mb[3 * i + r] + sg[r] * (mean_new[3 * j + r] - mean_a[3 * j + r]));
                // A foot keeps its mean height: B stands on the same ground whatever A
                // does with the marker it follows (a human's hands lifting in a march
                // must not lift a dog's front paws off the floor).
                if mb[3 * i + 1] < FOOT_HEIGHT_H {
                    t[1] = mb[3 * i + 1];
                }
                t
            });
            TrackedMarker {
                marker: m.target_marker,
                weight: m.score.max(1e-3),
                target,
                mean_target,
            }
        })
        .collect()
}

/// All stages before the solve.
pub fn prepare(request: &TransferRequest) -> Result<Prepared, PipelineError> {
    let started = Instant::now();
    let s = &request.settings;
    if request.source.skeleton.len() != request.source_new.skeleton.len() {
        return Err(PipelineError::SourceSkeletons {
            a: request.source.skeleton.len(),
            b: request.source_new.skeleton.len(),
        });
    }
    let moving = [
        ("the source example (A)", &request.source, true),
        ("the source's new motion (A')", &request.source_new, true),
        (
            "the target example (B)",
            &request.target,
            request.target_has_example,
        ),
    ];
    for (role, clip, must_move) in moving {
        if must_move && clip.is_static() {
            return Err(PipelineError::StaticClip {
                role,
                name: clip.name.clone(),
            });
        }
    }
    let source_clip = request.source.resampled(s.fps);
    let source_new_clip = request.source_new.resampled(s.fps);
    let target_clip = request.target.resampled(s.fps);
    let source = Character::new(source_clip.skeleton.clone(), Some(&source_clip));
    let target_example = request.target_has_example.then_some(&target_clip);
    let target = Character::new(target_clip.skeleton.clone(), target_example);
    if target.dof_count() <= 1 {
        return Err(PipelineError::NoTargetDofs);
    }
    let source_analysis = source.analyze(&source_clip)?;
    let source_new_analysis = source.analyze(&source_new_clip)?;
    let target_analysis = target_example.map(|c| target.analyze(c)).transpose()?;
    let dof_pca_full = Pca::new(&source_new_analysis.body_dofs);
    if dof_pca_full.total_variance() <= 1e-18 {
        return Err(PipelineError::StaticSource);
    }
    let l = s
        .components
        .unwrap_or_else(|| s.correspondence.components.count(&dof_pca_full))
        // No more components than either side has DOFs: F is d_B × L with orthogonal
        // columns, so L > d_B cannot be honoured.
        .min(target.dof_count())
        .clamp(1, dof_pca_full.variances.len());
    let mut source_new_dof_pca = dof_pca_full.truncated(l);
    let pca_done = Instant::now();
    let correspondence = correspond(
        &source,
        &source_analysis,
        &target,
        target_analysis.as_ref(),
        &request.pairs,
        &s.correspondence,
    )?;
    let part_map = if s.correspondence.mode == crate::correspondence::CorrespondenceMode::Structural
    {
        body_part_map(
            &source,
            &source_analysis,
            &target,
            target_analysis.as_ref(),
            &correspondence,
            &s.correspondence,
        )
    } else {
        Vec::new()
    };
    let correspondence_done = Instant::now();
    let mean_pose_b = target_mean_pose(&target, target_analysis.as_ref());
    let h_b = target_analysis
        .as_ref()
        .map_or(target.example_scale, |a| a.h);
    let c_b = target_analysis.as_ref().map_or(0.0, |a| a.travel_angle);
    let kinematics = BodyKinematics::new(&target, h_b, c_b);
    let mut locomotion = LocomotionPlan::new(
        &GaitInputs {
            source: &source_analysis,
            source_markers: &source.markers,
            source_skeleton: &source.skeleton,
            source_new: &source_new_analysis,
            target: target_analysis.as_ref(),
            target_markers: &target.markers,
            target_skeleton: &target.skeleton,
            target_rest_markers: rest_markers(&kinematics, &mean_pose_b),
        },
        s.retiming,
        s.travel,
        s.root_motion,
    );
    let source_new_analysis = locomotion.warp.analysis(&source_new_analysis);
    source_new_dof_pca.eigenmotion = locomotion.warp.content(&source_new_dof_pca.eigenmotion);
    let constraints = to_dof_constraints(
        &request.constraints,
        &target,
        source_new_analysis.frames,
        mean_pose_b.as_slice(),
    )?;
    let problem = TransferProblem {
        kinematics,
        eigenmotion: source_new_dof_pca.eigenmotion.clone(),
        tracked: tracked_markers(
            s.gains,
            &correspondence,
            &source_analysis,
            &source_new_analysis,
            target_analysis.as_ref(),
        ),
        reg_scale: reg_scale_from(target_analysis.as_ref(), s.transfer.reg_from_target),
        mean_pose_b,
        constraints,
        settings: s.transfer.clone(),
    };
    let limits = target_analysis.as_ref().map(|b| {
        let mut l = JointLimits::learn(&target, &b.body_dofs);
        l.admit(&problem.constraints);
        l
    });
    let followers = target_analysis
        .as_ref()
        .map_or_else(Followers::default, |b| {
            Followers::learn(&target.skeleton, target.body_root, &target_clip, b.h)
        });
    if let Some(b) = &target_analysis {
        clear_as_the_feet_in_b(&mut locomotion, &target, &followers, &target_clip, b.h);
    }
    let timings = Timings {
        pca: (pca_done - started).as_secs_f64(),
        correspondence: (correspondence_done - pca_done).as_secs_f64(),
        ..Timings::default()
    };
    Ok(Prepared {
        source,
        target,
        source_analysis,
        source_new_analysis,
        target_analysis,
        part_map,
        correspondence,
        problem,
        target_clip,
        source_new_name: request.source_new.name.clone(),
        correspondence_mode: s.correspondence.mode.name(),
        foot_planting: s.foot_planting,
        limits,
        apply_limits: s.joint_limits,
        unseen_from_b: s.unseen_from_b,
        followers,
        locomotion,
        timings,
    })
}

/// A foot marked at a limb tip that stands for a paw on an IK control (`Followers`) lifts
/// in B''s swings as high as that paw does in B, not as the tip does. The tip is a point
/// fixed to the shin (`controls::tip_markers`), and in B the paw folds under the shin
/// as it swings back: on the Quaternius T-rex the tip rises 0.76 h in B's swing where
/// the paw rises 0.31 h, and B', whose paw follows the shin, kicked it up 0.95 h.
fn clear_as_the_feet_in_b(
    plan: &mut LocomotionPlan,
    target: &Character,
    followers: &Followers,
    example: &Clip,
    h: f64,
) {
    // Per foot marked at a tip, the paw it stands for: the follower of the tip's joint
    // nearest the tip.
    let paws: Vec<(usize, usize)> = plan
        .feet
        .iter()
        .enumerate()
        .filter_map(|(fi, &m)| {
            let marker = &target.markers.markers[m];
            if marker.kind != MarkerKind::Tip {
                return None;
            }
            let distance = |f: &Follower| (f.offset - marker.point_in_joint).length();
            followers
                .list
                .iter()
                .filter(|f| f.leader == marker.joint)
                .min_by(|a, b| distance(a).total_cmp(&distance(b)))
                .map(|paw| (fi, paw.joint))
        })
        .collect();
    if paws.is_empty() {
        return;
    }
    let worlds: Vec<_> = example
        .poses
        .iter()
        .map(|p| target.skeleton.world_transforms(p))
        .collect();
    for (fi, paw) in paws {
        let heights: Vec<f64> = worlds.iter().map(|w| w[paw].position.y / h).collect();
        if let (Some(slot), (_, Some(clearance))) =
            (plan.stepping.clearance.get_mut(fi), foot_steps(&heights))
        {
            *slot = Some(clearance);
        }
    }
}

/// Where each frame of B' reads B's own motion: at the same phase of its stride, between
/// frames. B' frame t reads B at t · P_B / P_B' (B's stride period over B''s, in their
/// frames). A loop B is read around its cycle; a take forth and back over its length
/// (read around, the end of a take that is not exactly periodic pops: 81° in a frame on
/// the MANN dog's tail). When B' is itself a loop of c frames, it reads exactly one
/// stride of B per cycle, so that it tiles: around B's cycle when B loops, else a stride
/// of the take cross-faded into the stride before it (frame c is frame 0 again).
struct PhaseInB {
    /// Per B' frame, up to two (fractional frame of B, weight) pairs.
    read: Box<dyn Fn(usize) -> [(f64, f64); 2]>,
    /// B's frames.
    frames: usize,
    /// B is a loop: its last frame reads into its first.
    looped: bool,
}

impl PhaseInB {
    /// `None` without B's motion or either period.
    fn of(p: &Prepared) -> Option<PhaseInB> {
        let (b, gait) = (p.target_analysis.as_ref()?, p.locomotion.target.as_ref()?);
        let period_b = gait.period_secs.value.map(|s| s * b.fps)?;
        let period_bp = p.locomotion.stepping.period?;
        let frames_b = b.body_dofs.ncols();
        if !(period_b > 1.0 && period_bp > 1.0) || frames_b < 2 {
            return None;
        }
        let cycle = p.locomotion.warp.cycle.filter(|&c| c > 1);
        // Where B' frame t reads B, as (frame, weight) pairs.
        let last = (frames_b - 1) as f64;
        let whole = (frames_b as f64 / period_b).floor() * period_b;
        let read: Box<dyn Fn(usize) -> [(f64, f64); 2]> = match cycle {
            Some(c) if gait.looped => {
                let rate = period_b / c as f64;
                Box::new(move |t| [((t as f64 * rate).rem_euclid(period_b), 1.0), (0.0, 0.0)])
            }
            Some(c) if last >= 2.0 * period_b => {
                let rate = period_b / c as f64;
                Box::new(move |t| {
                    let w = (t as f64 / c as f64).min(1.0);
                    let s = period_b + t as f64 * rate;
                    [(s.min(last), 1.0 - w), ((s - period_b).min(last), w)]
                })
            }
            Some(_) => return None,
            None if gait.looped && whole >= 2.0 => {
                let rate = period_b / period_bp;
                Box::new(move |t| [((t as f64 * rate).rem_euclid(whole), 1.0), (0.0, 0.0)])
            }
            None => {
                let rate = period_b / period_bp;
                Box::new(move |t| {
                    let s = (t as f64 * rate).rem_euclid(2.0 * last);
                    [(if s > last { 2.0 * last - s } else { s }, 1.0), (0.0, 0.0)]
                })
            }
        };
        Some(PhaseInB {
            read,
            frames: frames_b,
            looped: gait.looped,
        })
    }

    /// The two frames of B around fractional frame `s` and the weight of the second.
    fn between(&self, s: f64) -> (usize, usize, f64) {
        let i0 = (s.floor() as usize).min(self.frames - 1);
        let i1 = if i0 + 1 < self.frames {
            i0 + 1
        } else if self.looped {
            0
        } else {
            i0
        };
        (i0, i1, s - i0 as f64)
    }
}

/// The DOFs the solve does not see (`TransferProblem::seen_dofs`) take B's own values
/// at the same phase of its stride (`PhaseInB`). Nothing changes without B's motion or
/// either period.
fn play_unseen_from_b(p: &Prepared, q: &mut DMatrix<f64>) {
    let (Some(b), Some(phase)) = (p.target_analysis.as_ref(), PhaseInB::of(p)) else {
        return;
    };
    if b.body_dofs.nrows() != q.nrows() {
        return;
    }
    let at = |d: usize, s: f64| {
        let (i0, i1, a) = phase.between(s);
        (1.0 - a) * b.body_dofs[(d, i0)] + a * b.body_dofs[(d, i1)]
    };
    let unseen: Vec<usize> = p
        .problem
        .seen_dofs()
        .iter()
        .enumerate()
        .filter(|(_, &seen)| !seen)
        .map(|(d, _)| d)
        .collect();
    for t in 0..q.ncols() {
        let [(s0, w0), (s1, w1)] = (phase.read)(t);
        for &d in &unseen {
            q[(d, t)] = w0 * at(d, s0) + if w1 > 0.0 { w1 * at(d, s1) } else { 0.0 };
        }
    }
}

/// The joints outside the body that follow no body joint (`Followers`) and move in B
/// (a pole target, a control that sways on its own) play B's own local motion at the
/// same phase of its stride, as the unseen DOFs do; before, they held B's first frame
/// and stood frozen in B'. Returns what sets them in B' frame t, before the followers
/// are placed (a follower may hang below one); `None` when there are none.
fn free_joints_from_b(p: &Prepared) -> Option<impl Fn(usize, &mut Pose) + '_> {
    let phase = PhaseInB::of(p)?;
    let (sk, b) = (&p.target.skeleton, &p.target_clip.poses);
    if b.len() != phase.frames {
        return None;
    }
    let root = p.target.body_root;
    let h = p.target_scale();
    let free: Vec<usize> = (0..sk.len())
        .filter(|&j| {
            !sk.is_descendant(j, root)
                && !sk.is_descendant(root, j)
                && !p.followers.list.iter().any(|f| f.joint == j)
                && b.iter().any(|pose| {
                    pose.rotations[j].angle_between(b[0].rotations[j]) > FREE_JOINT_MOVES_RAD
                        || (pose.translations[j] - b[0].translations[j]).length()
                            > FREE_JOINT_MOVES_H * h
                })
        })
        .collect();
    if free.is_empty() {
        return None;
    }
    Some(move |t: usize, pose: &mut Pose| {
        let local = |j: usize, s: f64| {
            let (i0, i1, a) = phase.between(s);
            (
                b[i0].rotations[j].slerp(b[i1].rotations[j], a),
                b[i0].translations[j].lerp(b[i1].translations[j], a),
            )
        };
        let [(s0, w0), (s1, w1)] = (phase.read)(t);
        for &j in &free {
            let (mut r, mut x) = local(j, s0);
            if w1 > 0.0 {
                let (r1, x1) = local(j, s1);
                r = r.slerp(r1, w1 / (w0 + w1));
                x = x * w0 + x1 * w1;
            }
            pose.rotations[j] = r.normalize();
            pose.translations[j] = x;
        }
    })
}

/// B's markers (travel frame / h) in pose `q`, one column.
fn rest_markers(kinematics: &BodyKinematics, q: &DVector<f64>) -> DMatrix<f64> {
    let mut fk = crate::transfer::kinematics::FrameKinematics::default();
    kinematics.forward(q.as_slice(), &mut fk);
    DMatrix::from_iterator(
        3 * fk.markers.len(),
        1,
        fk.markers.iter().flat_map(|x| [x.x, x.y, x.z]),
    )
}

/// Q_B' on B's skeleton from a solution (any iterate), at the common rate.
pub fn synthesize(p: &Prepared, x: &Coordinations) -> Clip {
    synthesize_with(p, x, p.foot_planting)
}

/// `synthesize`, planting the feet or not (a quick preview of an iterate).
pub fn synthesize_with(p: &Prepared, x: &Coordinations, plant: bool) -> Clip {
    let mut q = x.motion(&p.problem.eigenmotion);
    if p.unseen_from_b {
        play_unseen_from_b(p, &mut q);
    }
    let limits = p.limits.as_ref().filter(|_| p.apply_limits);
    if let Some(limits) = limits {
        limits.clamp(&mut q);
    }
    let h_b = p.target_scale();
    let fps = p.source_new_analysis.fps;
    let path = p.locomotion.root_path(h_b, fps, p.target_travel_angle());
    let q = if plant {
        let feet_path = Path {
            ground: &path.feet_path,
            heading: &path.heading,
            h: h_b,
            travel_angle: p.target_travel_angle(),
        };
        p.locomotion
            .warp
            .cycle
            .and_then(|cycle| {
                plant_feet_looped(
                    &p.problem.kinematics,
                    &q,
                    cycle,
                    &p.locomotion.feet,
                    &p.locomotion.stepping,
                    &feet_path,
                    &p.problem.constraints,
                    limits,
                )
            })
            .unwrap_or_else(|| {
                plant_feet(
                    &p.problem.kinematics,
                    &q,
                    &p.locomotion.feet,
                    &p.locomotion.stepping,
                    &feet_path,
                    &p.problem.constraints,
                    limits,
                )
            })
    } else {
        q
    };
    let free_joints = p.unseen_from_b.then(|| free_joints_from_b(p)).flatten();
    let poses = (0..q.ncols())
        .map(|t| {
            let col: Vec<f64> = q.column(t).iter().copied().collect();
            let mut pose =
                p.target
                    .pose_from_body_dofs(&col, path.heading[t], path.ground[t], h_b, 0.0);
            if let Some(set) = &free_joints {
                set(t, &mut pose);
            }
            p.followers.apply(&p.target.skeleton, &mut pose);
            pose
        })
        .collect();
    Clip {
        name: format!("{} as {}", p.source_new_name, p.target_clip.name),
        skeleton: p.target.skeleton.clone(),
        fps,
        poses,
        mesh: p.target_clip.mesh.clone(),
    }
}

/// An error when B' holds one pose though A' moves (a silent nothing must not pass
/// for a result).
pub fn check_result(p: &Prepared, clip: &Clip) -> Result<(), PipelineError> {
    if clip.is_static() {
        return Err(PipelineError::StillResult {
            matched: p.correspondence.matches.len(),
        });
    }
    Ok(())
}

/// The outcome of `run`: the prepared problem, the solve and Q_B'.
pub struct TransferOutcome {
    /// Everything computed before the solve.
    pub prepared: Prepared,
    /// The solver's result: coordinations F, mean pose v, objective history, stop reason.
    pub result: crate::transfer::SolveResult,
    /// Q_B': the synthesised clip on B's skeleton.
    pub clip: Clip,
}

/// Prepare, solve (reporting every iterate to `progress`, which may cancel) and
/// synthesise Q_B'. `timings` of the outcome cover pca, correspondence and solve.
///
/// ```
/// use motion_engine::{demo, pipeline};
/// use std::ops::ControlFlow;
///
/// // The child-march demo case on the first 20 frames of the human's march.
/// let mut request = demo::case_request("child-march").unwrap();
/// request.source_new = request.source_new.trimmed(0, 20);
/// let mut iterates = 0;
/// let outcome = pipeline::run(&request, |_| {
///     iterates += 1;
///     ControlFlow::Continue(())
/// })
/// .unwrap();
/// assert!(iterates > 0);
/// assert_eq!(outcome.clip.skeleton.len(), request.target.skeleton.len());
/// assert!(outcome.result.history.last() <= outcome.result.history.first());
/// ```
pub fn run(
    request: &TransferRequest,
    progress: impl FnMut(&crate::transfer::Iterate) -> std::ops::ControlFlow<()>,
) -> Result<TransferOutcome, PipelineError> {
    let mut prepared = prepare(request)?;
    let solved = solve_prepared(&prepared, None, progress)?;
    prepared.timings.solve = solved.total_secs;
    Ok(TransferOutcome {
        prepared,
        result: solved.result,
        clip: solved.clip,
    })
}

/// A solved transfer: the solver's result and Q_B'.
pub struct Solved {
    /// Coordinations F, mean pose v, objective history, stop reason.
    pub result: crate::transfer::SolveResult,
    /// Q_B' on B's skeleton, feet planted.
    pub clip: Clip,
    /// Whether the solve started from the given earlier solution (it fitted).
    pub warm_started: bool,
    /// The solver's own time (s).
    pub solver_secs: f64,
    /// From the solve's start to the checked Q_B' (s).
    pub total_secs: f64,
}

/// Whether `x` has the shape of `p`'s problem (a warm start from an earlier solve fits).
pub fn fits(p: &Prepared, x: &Coordinations) -> bool {
    let problem = &p.problem;
    x.mean_pose.len() == problem.dofs()
        && x.coordinations.shape() == (problem.dofs(), problem.components())
}

/// The stages after `prepare`: solve (warm from `warm` when it fits), reporting each
/// iterate to `progress` (which may stop it), synthesise Q_B' and check it. A diverged
/// solve or a B' that holds still is an error, never a result.
pub fn solve_prepared(
    p: &Prepared,
    warm: Option<Coordinations>,
    progress: impl FnMut(&crate::transfer::Iterate) -> std::ops::ControlFlow<()>,
) -> Result<Solved, PipelineError> {
    let started = Instant::now();
    let warm = warm.filter(|x| fits(p, x));
    let warm_started = warm.is_some();
    let result = match warm {
        Some(start) => crate::transfer::solve_from(&p.problem, start, progress),
        None => crate::transfer::solve(&p.problem, progress),
    };
    let solver_secs = started.elapsed().as_secs_f64();
    if !result.terms.total.is_finite() {
        return Err(PipelineError::Diverged);
    }
    let clip = synthesize(p, &result.solution);
    check_result(p, &clip)?;
    Ok(Solved {
        result,
        clip,
        warm_started,
        solver_secs,
        total_secs: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::reg_scale_of;
    use nalgebra::DMatrix;

    #[test]
    fn the_regulariser_from_b_weighs_the_dofs_b_holds_still() {
        // Four DOFs over 40 frames: swinging by 1, 0.5 and 0.01, and still.
        let amplitude = [1.0, 0.5, 0.01, 0.0];
        let q = DMatrix::from_fn(4, 40, |r, t| amplitude[r] * (t as f64 * 0.3).sin());
        let scale = reg_scale_of(&q, 100.0);
        assert_eq!(scale[0], 1.0, "a DOF moving more than the median: w_reg");
        assert_eq!(scale[1], 1.0, "the median DOF: w_reg");
        assert!(
            (scale[2] - 50.0).abs() < 1e-9,
            "50 times less: 50 w_reg, {scale:?}"
        );
        assert_eq!(scale[3], 100.0, "still in B: the most");
        assert!(reg_scale_of(&DMatrix::zeros(3, 10), 100.0).is_empty());
    }
}
