//! The motion transfer of paper §2.2 (ALGORITHM.md §5): problem, objective, solver.
pub mod kinematics;
pub mod objective;
pub mod operator;
pub mod problem;
pub mod solver;

pub use objective::ObjectiveTerms;
pub use problem::{
    Coordinations, DofConstraint, LinearSolver, TrackedMarker, TransferProblem, TransferSettings,
};
pub use solver::{initial_guess, solve, solve_from, Iterate, SolveResult, StopReason};
