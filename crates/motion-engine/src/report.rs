//! The report of one transfer (ALGORITHM.md §7), as the command line writes it to JSON
//! and the app shows it.

use crate::clip::Clip;
use crate::locomotion::gait::{self, Gait, Measure};
use crate::pipeline::{Prepared, Timings};
use crate::transfer::objective::ObjectiveTerms;
use crate::transfer::{SolveResult, StopReason};
use serde::Serialize;
use std::collections::BTreeMap;

/// One match of the correspondence, by marker name.
#[derive(Clone, Debug, Serialize)]
pub struct MatchReport {
    /// B's marker.
    pub target_marker: String,
    /// The marker of A it follows.
    pub source_marker: String,
    /// Match score (the mode's similarity; 1 for a manual pair).
    pub score: f64,
    /// +1 or −1: whether B's marker moves with A's or mirrored.
    pub sign: f64,
    /// Scale from A's marker motion to B's (ALGORITHM.md §4, capped at `MAX_GAIN`).
    pub gain: f64,
    /// Given by the user (a manual pair) rather than found.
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
    /// Feet of B that touch the ground somewhere in B'.
    pub feet_in_contact: usize,
    /// Why `mean` is `null`, when it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// How B' steps and travels against the analogy (issue: locomotion).
#[derive(Clone, Debug, Serialize)]
pub struct LocomotionReport {
    /// The retiming applied (`Retiming::name`).
    pub retiming: &'static str,
    /// The travel rule applied (`Travel::name`).
    pub travel: &'static str,
    /// What could not be done as asked, one sentence each.
    pub notes: Vec<String>,
    /// A' frames per B' frame.
    pub time_rate: f64,
    /// Whether B' walks in place (as A' does, as B's own walk does, or as asked).
    pub in_place: bool,
    /// The root motion asked for (`auto`, `travel`, `in-place`).
    pub root_motion: &'static str,
    /// The speed B' walks at as the analogy asks (h_B/s): its root's, or in place its
    /// stance feet's sweep, which is the speed a game engine moves its capsule at.
    pub walking_speed_h_per_sec: f64,
    /// `walking_speed_h_per_sec` in B's file units per second.
    pub walking_speed_units_per_sec: f64,
    /// Gait of Q_A.
    pub source: Gait,
    /// Gait of Q_A'.
    pub source_new: Gait,
    /// Gait of Q_B, when B has an example motion.
    pub target: Option<Gait>,
    /// Gait of Q_B'.
    pub result: Gait,
    /// speed(B')/speed(B), and what the analogy asks: speed(A')/speed(A).
    pub speed_ratio: Measure,
    /// speed(A')/speed(A): the ratio the analogy asks of B.
    pub speed_ratio_target: Measure,
    /// cadence(B')/cadence(B), and cadence(A')/cadence(A).
    pub cadence_ratio: Measure,
    /// cadence(A')/cadence(A): the ratio the analogy asks of B.
    pub cadence_ratio_target: Measure,
    /// Largest frame-to-frame change of one joint's rotation in B' (degrees).
    pub max_joint_jump_deg: f64,
    /// The joint of `max_joint_jump_deg`.
    pub max_joint_jump_joint: Option<String>,
}

/// The report of one transfer (ALGORITHM.md §7): objective, convergence, timings,
/// the correspondence and the locomotion of B'.
#[derive(Clone, Debug, Serialize)]
pub struct TransferReport {
    /// The objective's terms at the solution.
    pub objective: ObjectiveTerms,
    /// The objective at the start.
    pub initial_objective: f64,
    /// The objective after each iteration.
    pub objective_per_iteration: Vec<f64>,
    /// Iterations the solver took.
    pub iterations: usize,
    /// Whether the solver met its tolerance (else it stopped for `stop_reason`).
    pub converged: bool,
    /// Why the solver stopped.
    pub stop_reason: StopReason,
    /// Norm of the objective's gradient at the solution, projected on the tangent space of
    /// the orthogonality constraints when they are kept.
    pub projected_gradient_norm: f64,
    /// Wall time of the stages.
    pub timings_secs: Timings,
    /// Components L of the eigenmotion.
    pub components: usize,
    /// Unknowns of the solve: d_B (L + 1).
    pub unknowns: usize,
    /// Residuals of the objective.
    pub residuals: usize,
    /// Largest |cos| between two columns of F (about 1e-15 when they are kept orthogonal).
    pub max_abs_cos_between_columns: f64,
    /// Per pose constraint, the largest difference of one of its DOFs from the pose in
    /// B' (radians; the root height DOF is left out).
    pub pose_constraint_residuals_rad: Vec<f64>,
    /// Foot skate of B'.
    pub foot_skate_h_per_sec: FootSkate,
    /// How B' steps and travels against the analogy.
    pub locomotion: LocomotionReport,
    /// Joints of v + F n beyond B's own range plus a margin before they were held
    /// (ALGORITHM.md has no limits; `limits`), the worst first; empty when
    /// every joint stays within or B has no example.
    pub joint_limit_violations: Vec<crate::limits::LimitViolation>,
    /// B' judged against B and the analogy: each check and a warning for each one off.
    pub quality: crate::quality::Quality,
    /// The body-part map (structural mode): B's chains, the A chains they follow, with
    /// confidence and doubts.
    pub part_map: Vec<crate::correspondence::parts::PartPairing>,
    /// Frames of Q_B'.
    pub frames: usize,
    /// Frame rate of Q_B'.
    pub fps: f64,
    /// DOFs of B that the solve drives.
    pub target_dofs: usize,
    /// The correspondence mode's name.
    pub correspondence_mode: &'static str,
    /// Every match, by marker name.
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

/// Per constraint, the largest `|q(t_c)[d] − q_c[d]|` over its rotational DOFs.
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

/// The gait of Q_B', measured as B's own (same feet, same rules; in place, the
/// stance feet's skate is measured against the treadmill's belt, as B's own is).
pub fn result_gait(p: &Prepared, clip: &Clip) -> Gait {
    match p.target.analyze(clip) {
        Ok(a) => gait::measure(&a, &p.target.markers, &p.locomotion.feet),
        Err(e) => Gait::unmeasured(&format!("Q_B' cannot be analysed: {e}")),
    }
}

/// speed(B')/speed(B); no number when B does not walk: in place, its stance feet
/// sweep slower than a clip must travel to walk (an idle, say), so the ratio would
/// divide by noise (measured: 6.8 on a mannequin's idle, 0.002 h/s).
fn speed_ratio(result: &Gait, b: &Gait) -> Measure {
    let sweep = b.stance_sweep_h_per_sec.value.unwrap_or(0.0);
    if b.in_place && sweep < gait::IN_PLACE_SPEED_H_PER_SEC {
        return Measure::none(format!(
            "speed(B')/speed(B): B does not walk (in place, its stance feet sweep at \
             {sweep:.3} h/s, under {} h/s)",
            gait::IN_PLACE_SPEED_H_PER_SEC
        ));
    }
    result
        .speed_h_per_sec
        .ratio(&b.speed_h_per_sec, "speed(B')/speed(B)")
}

/// How B' steps and travels (the `locomotion` section of the report).
pub fn locomotion_report(p: &Prepared, result: &Gait, clip: &Clip) -> LocomotionReport {
    let plan = &p.locomotion;
    let (jump, joint) = gait::max_joint_jump_deg(clip);
    let (speed_ratio, cadence_ratio) = match &plan.target {
        Some(b) => (
            speed_ratio(result, b),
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
        root_motion: plan.root_motion.name(),
        walking_speed_h_per_sec: plan.walking_speed_h_per_sec(),
        walking_speed_units_per_sec: plan.walking_speed_h_per_sec() * p.target_scale(),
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

/// The joints of B' (the solve `result`) beyond B's ranges.
pub fn limit_violations(p: &Prepared, result: &SolveResult) -> Vec<crate::limits::LimitViolation> {
    p.limits.as_ref().map_or_else(Vec::new, |l| {
        l.violations(&p.target, &result.solution.motion(&p.problem.eigenmotion))
    })
}

/// The quality section for B' (`clip`, whose gait is `gait`), as the report and the
/// app's solver panel show it.
pub fn judge_quality(
    p: &Prepared,
    clip: &Clip,
    gait: &Gait,
    locomotion: &LocomotionReport,
    violations: &[crate::limits::LimitViolation],
) -> crate::quality::Quality {
    crate::quality::judge(
        p,
        clip,
        &crate::quality::Measured {
            result: gait,
            target: locomotion.target.as_ref(),
            cadence: (&locomotion.cadence_ratio, &locomotion.cadence_ratio_target),
            speed: (&locomotion.speed_ratio, &locomotion.speed_ratio_target),
            violations,
        },
    )
}

/// The report of a solved transfer: `p` prepared it, `result` is the solve, `clip` is
/// Q_B', `timings` the stages' wall times.
pub fn build(p: &Prepared, result: &SolveResult, clip: &Clip, timings: Timings) -> TransferReport {
    let gait = result_gait(p, clip);
    let locomotion = locomotion_report(p, &gait, clip);
    let joint_limit_violations = limit_violations(p, result);
    let quality = judge_quality(p, clip, &gait, &locomotion, &joint_limit_violations);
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
        locomotion,
        joint_limit_violations,
        quality,
        part_map: p.part_map.clone(),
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
