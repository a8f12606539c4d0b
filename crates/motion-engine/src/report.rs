//! The report of one transfer (ALGORITHM.md §7), as the command line writes it to JSON
//! and the app shows it.

use crate::clip::Clip;
use crate::locomotion::gait::{self, Gait, Measure};
use crate::pipeline::{Prepared, Timings};
use crate::transfer::objective::ObjectiveTerms;
use crate::transfer::{SolveResult, StopReason};
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Clone, Debug, Serialize)]
pub struct MatchReport {
    pub target_marker: String,
    pub source_marker: String,
    pub score: f64,
    pub sign: f64,
    pub gain: f64,
    pub manual: bool,
}

/// Foot skate of B' (ALGORITHM.md §7) over the feet found on B (`gait::find_feet`).
#[derive(Clone, Debug, Serialize)]
pub struct FootSkate {
    /// Mean horizontal speed while in contact, h per second, per foot that touches.
    pub per_foot: BTreeMap<String, f64>,
    /// Mean over `per_foot`; `null` (with `reason`) when no foot touches.
    pub mean: Option<f64>,
    /// Feet found on B, and how many of them touch the ground in B'.
    pub feet: usize,
    pub feet_in_contact: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// How B' steps and travels against the analogy (issue: locomotion).
#[derive(Clone, Debug, Serialize)]
pub struct LocomotionReport {
    pub retiming: &'static str,
    pub travel: &'static str,
    pub notes: Vec<String>,
    /// A' frames per B' frame.
    pub time_rate: f64,
    pub in_place: bool,
    pub source: Gait,
    pub source_new: Gait,
    pub target: Option<Gait>,
    pub result: Gait,
    /// speed(B')/speed(B), and what the analogy asks: speed(A')/speed(A).
    pub speed_ratio: Measure,
    pub speed_ratio_target: Measure,
    /// cadence(B')/cadence(B), and cadence(A')/cadence(A).
    pub cadence_ratio: Measure,
    pub cadence_ratio_target: Measure,
    /// Largest frame-to-frame change of one joint's rotation in B' (degrees).
    pub max_joint_jump_deg: f64,
    pub max_joint_jump_joint: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct TransferReport {
    pub objective: ObjectiveTerms,
    pub initial_objective: f64,
    pub objective_per_iteration: Vec<f64>,
    pub iterations: usize,
    pub converged: bool,
    pub stop_reason: StopReason,
    pub projected_gradient_norm: f64,
    pub timings_secs: Timings,
    pub components: usize,
    pub unknowns: usize,
    pub residuals: usize,
    pub max_abs_cos_between_columns: f64,
    pub pose_constraint_residuals_rad: Vec<f64>,
    pub foot_skate_h_per_sec: FootSkate,
    pub locomotion: LocomotionReport,
    /// Joints of v + F n beyond B's own range plus a margin before they were held
    /// (ALGORITHM.md has no limits; `limits`), the worst first; empty when
    /// every joint stays within or B has no example.
    pub joint_limit_violations: Vec<crate::limits::LimitViolation>,
    pub frames: usize,
    pub fps: f64,
    pub target_dofs: usize,
    pub correspondence_mode: &'static str,
    pub correspondence: Vec<MatchReport>,
}

/// The correspondence with marker names.
pub fn match_reports(p: &Prepared) -> Vec<MatchReport> {
    p.correspondence
        .matches
        .iter()
        .map(|m| MatchReport {
            target_marker: p.target.markers.markers[m.target_marker].name.clone(),
            source_marker: p.source.markers.markers[m.source_marker].name.clone(),
            score: m.score,
            sign: m.sign,
            gain: m.gain,
            manual: m.manual,
        })
        .collect()
}

/// Per constraint, the largest |q(t_c)[d] − q_c[d]| over its rotational DOFs.
pub fn pose_constraint_residuals(p: &Prepared, result: &SolveResult) -> Vec<f64> {
    p.problem
        .constraints
        .iter()
        .map(|c| {
            let q = result.solution.pose(&p.problem.eigenmotion, c.frame);
            c.values
                .iter()
                .filter(|(d, _)| *d != 0)
                .map(|&(d, v)| (q[d] - v).abs())
                .fold(0.0, f64::max)
        })
        .collect()
}

/// The gait of Q_B', measured as B's own (same feet, same rules). In place, the feet
/// sweep over a treadmill by design, so their world skate is no measure of planting.
pub fn result_gait(p: &Prepared, clip: &Clip) -> Gait {
    let mut g = match p.target.analyze(clip) {
        Ok(a) => gait::measure(&a, &p.target.markers, &p.locomotion.feet),
        Err(e) => return Gait::unmeasured(&format!("Q_B' cannot be analysed: {e}")),
    };
    if p.locomotion.in_place {
        g.foot_skate_h_per_sec = Measure::none(
            "B' walks in place, as A' does: its stance feet sweep back over a treadmill",
        );
    }
    g
}

pub fn locomotion_report(p: &Prepared, result: &Gait, clip: &Clip) -> LocomotionReport {
    let plan = &p.locomotion;
    let (jump, joint) = gait::max_joint_jump_deg(clip);
    let (speed_ratio, cadence_ratio) = match &plan.target {
        Some(b) => (
            result
                .speed_h_per_sec
                .ratio(&b.speed_h_per_sec, "speed(B')/speed(B)"),
            result
                .cadence_hz
                .ratio(&b.cadence_hz, "cadence(B')/cadence(B)"),
        ),
        None => (
            Measure::none("B has no example motion to compare with"),
            Measure::none("B has no example motion to compare with"),
        ),
    };
    LocomotionReport {
        retiming: plan.retiming.name(),
        travel: plan.travel.name(),
        notes: plan.notes.clone(),
        time_rate: plan.warp.rate,
        in_place: plan.in_place,
        source: plan.source.clone(),
        source_new: plan.source_new.clone(),
        target: plan.target.clone(),
        result: result.clone(),
        speed_ratio,
        speed_ratio_target: plan.speed_ratio_target.clone(),
        cadence_ratio,
        cadence_ratio_target: plan.cadence_ratio_target.clone(),
        max_joint_jump_deg: jump,
        max_joint_jump_joint: joint.map(|j| clip.skeleton.joints[j].name.clone()),
    }
}

fn foot_skate(p: &Prepared, g: &Gait) -> FootSkate {
    let per_foot: BTreeMap<String, f64> = g
        .feet
        .iter()
        .filter_map(|f| f.skate_h_per_sec.value.map(|v| (f.marker.clone(), v)))
        .collect();
    FootSkate {
        mean: g.foot_skate_h_per_sec.value,
        feet: p.locomotion.feet.len(),
        feet_in_contact: per_foot.len(),
        per_foot,
        reason: g.foot_skate_h_per_sec.reason.clone(),
    }
}

pub fn build(p: &Prepared, result: &SolveResult, clip: &Clip, timings: Timings) -> TransferReport {
    let gait = result_gait(p, clip);
    TransferReport {
        objective: result.terms,
        initial_objective: result.initial_terms.total,
        objective_per_iteration: result.history.clone(),
        iterations: result.iterations,
        converged: result.converged,
        stop_reason: result.stop_reason,
        projected_gradient_norm: result.projected_gradient_norm,
        timings_secs: timings,
        components: p.problem.components(),
        unknowns: p.problem.unknowns(),
        residuals: p.problem.residual_count(),
        max_abs_cos_between_columns: result.solution.max_abs_cos_between_columns(),
        pose_constraint_residuals_rad: pose_constraint_residuals(p, result),
        foot_skate_h_per_sec: foot_skate(p, &gait),
        locomotion: locomotion_report(p, &gait, clip),
        joint_limit_violations: p.limits.as_ref().map_or_else(Vec::new, |l| {
            l.violations(&p.target, &result.solution.motion(&p.problem.eigenmotion))
        }),
        frames: clip.frame_count(),
        fps: clip.fps,
        target_dofs: p.target.dof_count(),
        correspondence_mode: if p.target_analysis.is_some() {
            p.problem_mode_name()
        } else {
            "manual"
        },
        correspondence: match_reports(p),
    }
}
