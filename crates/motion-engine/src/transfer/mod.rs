//! The motion transfer of paper §2.2 (ALGORITHM.md §5): problem, objective, solver.
mod dense;
pub mod held;
pub mod kinematics;
pub mod objective;
pub mod operator;
pub mod problem;
pub mod solver;
mod sparse;

pub use objective::ObjectiveTerms;
pub use problem::{
    Coordinations, DofConstraint, LinearSolver, TrackedMarker, TransferProblem, TransferSettings,
};
pub use solver::{initial_guess, solve, solve_from, Iterate, SolveResult, StopReason};

/// The demo human-to-dog problem the transfer's unit tests share.
#[cfg(test)]
pub(crate) mod test_support {
    use super::{Coordinations, DofConstraint, TransferProblem};
    use crate::demo_assets;
    use crate::pipeline::{prepare, PipelineSettings, TransferRequest};

    /// The demo human march (its first `frames` frames) onto the demo dog walk.
    pub fn demo_problem(frames: usize) -> TransferProblem {
        let request = TransferRequest {
            source: demo_assets::human_walk(),
            source_new: demo_assets::human_march().trimmed(0, frames),
            target: demo_assets::dog_walk(),
            target_has_example: true,
            pairs: Vec::new(),
            constraints: Vec::new(),
            settings: PipelineSettings::default(),
        };
        prepare(&request).unwrap().problem
    }

    /// `demo_problem` with a pose constraint on two DOFs at frame 3.
    pub fn constrained_problem(frames: usize) -> TransferProblem {
        let mut p = demo_problem(frames);
        p.constraints.push(DofConstraint {
            frame: 3,
            weight: 1.0,
            values: vec![(4, 0.2), (0, 0.9)],
        });
        p
    }

    /// The initial guess moved off its linearisation point, deterministically.
    pub fn perturbed_guess(p: &TransferProblem) -> Coordinations {
        let mut x = super::solver::initial_guess(p);
        for (i, v) in x.coordinations.iter_mut().enumerate() {
            *v += 0.02 * ((i * 29 % 17) as f64 / 17.0 - 0.5);
        }
        x
    }
}
