//! The report of one transfer (ALGORITHM.md §7), as the command line writes it to JSON
//! and the app shows it.

use crate::core::clip::Clip;
use crate::core::measures::{foot_skate, FootSkate};
use crate::core::pipeline::{Prepared, Timings};
use crate::core::transfer::objective::ObjectiveTerms;
use crate::core::transfer::{SolveResult, StopReason};
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
pub struct MatchReport {
    pub target_marker: String,
    pub source_marker: String,
    pub score: f64,
    pub sign: f64,
    pub gain: f64,
    pub manual: bool,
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

pub fn build(p: &Prepared, result: &SolveResult, clip: &Clip, timings: Timings) -> TransferReport {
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
        foot_skate_h_per_sec: foot_skate(clip, p.target.body_root),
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
