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

use std::sync::atomic::{AtomicUsize, Ordering};

/// Threads one solve may use; 0 for the machine's cores.
static SOLVE_THREADS: AtomicUsize = AtomicUsize::new(0);

/// How many threads each solve may use from now on, in this process (`None`: the
/// machine's cores, the default). A batch running as many jobs as there are cores
/// sets 1: the jobs already fill the cores, and a solve's own threads would only
/// contend with them. Where a solve splits its work is fixed by the problem, never by
/// this, so the numbers are the same at any setting.
pub fn set_solve_threads(threads: Option<usize>) {
    SOLVE_THREADS.store(threads.map_or(0, |n| n.max(1)), Ordering::SeqCst);
}

/// Threads a solve may use now.
pub(crate) fn solve_threads() -> usize {
    match SOLVE_THREADS.load(Ordering::SeqCst) {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
}

/// Runs `a` and `b`, side by side when a solve may use two threads, else one after the
/// other: two halves of a solve's work that share nothing.
pub(crate) fn join<A: Send, B: Send>(
    a: impl FnOnce() -> A + Send,
    b: impl FnOnce() -> B + Send,
) -> (A, B) {
    if solve_threads() < 2 {
        return (a(), b());
    }
    std::thread::scope(|s| {
        let later = s.spawn(b);
        let first = a();
        (first, later.join().expect("solve worker panicked"))
    })
}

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
