//! The transfer problem on the DOFs its objective sees (`TransferProblem::seen_dofs`).
//!
//! A DOF that moves no tracked marker and that no pose constraint fixes (a finger when
//! A has no hands, a tail tip B's markers do not follow) enters E only through its
//! priors, which v_d = v_B,d and F[d, :] = 0 minimise; rows of zeros leave the
//! orthogonality of F as it is. So the solve runs on the seen DOFs alone and the
//! others are filled in afterwards: the same minimum with fewer unknowns, and without
//! the flat valleys those DOFs add to the model.

use super::problem::{Coordinations, DofConstraint, TransferProblem};
use nalgebra::{DMatrix, DVector};

/// The unknowns the solver works on for `problem` under its settings.
pub fn solved_unknowns(problem: &TransferProblem) -> usize {
    let held = problem
        .settings
        .hold_unseen_dofs
        .then(|| HeldDofs::of(problem))
        .flatten();
    held.map_or(problem.unknowns(), |h| h.problem.unknowns())
}

/// A problem restricted to some of its DOFs, and the way back to the full one.
pub struct HeldDofs {
    /// The problem over the kept DOFs.
    pub problem: TransferProblem,
    /// Full index of each kept DOF.
    kept: Vec<usize>,
    /// B's mean pose over every DOF: where the held DOFs stay.
    mean_pose_b: DVector<f64>,
}

impl HeldDofs {
    /// The problem on its seen DOFs, or `None` when it sees all of them.
    pub fn of(problem: &TransferProblem) -> Option<HeldDofs> {
        let seen = problem.seen_dofs();
        if seen.iter().all(|&s| s) {
            return None;
        }
        let (kinematics, kept) = problem
            .kinematics
            .with_dofs_held(&seen, problem.mean_pose_b.as_slice());
        if kept.len() == problem.dofs() {
            return None;
        }
        let mut renumbered = vec![None; problem.dofs()];
        for (new, &old) in kept.iter().enumerate() {
            renumbered[old] = Some(new);
        }
        let constraints = problem
            .constraints
            .iter()
            .map(|c| DofConstraint {
                frame: c.frame,
                weight: c.weight,
                values: c
                    .values
                    .iter()
                    .filter_map(|&(d, value)| renumbered[d].map(|d| (d, value)))
                    .collect(),
            })
            .collect();
        let reduced = TransferProblem {
            kinematics,
            eigenmotion: problem.eigenmotion.clone(),
            tracked: problem.tracked.clone(),
            mean_pose_b: DVector::from_iterator(
                kept.len(),
                kept.iter().map(|&d| problem.mean_pose_b[d]),
            ),
            constraints,
            settings: problem.settings.clone(),
            reg_scale: if problem.reg_scale.is_empty() {
                Vec::new()
            } else {
                kept.iter().map(|&d| problem.reg_scale[d]).collect()
            },
        };
        Some(HeldDofs {
            problem: reduced,
            kept,
            mean_pose_b: problem.mean_pose_b.clone(),
        })
    }

    /// The kept rows of a full solution.
    pub fn restrict(&self, x: &Coordinations) -> Coordinations {
        let l = x.coordinations.ncols();
        Coordinations {
            mean_pose: DVector::from_iterator(
                self.kept.len(),
                self.kept.iter().map(|&d| x.mean_pose[d]),
            ),
            coordinations: DMatrix::from_fn(self.kept.len(), l, |r, c| {
                x.coordinations[(self.kept[r], c)]
            }),
        }
    }

    /// A full solution from a reduced one: held DOFs at B's mean pose, their rows of F
    /// zero.
    pub fn expand(&self, x: &Coordinations) -> Coordinations {
        let mut mean_pose = self.mean_pose_b.clone();
        let mut coordinations = DMatrix::zeros(self.mean_pose_b.len(), x.coordinations.ncols());
        for (new, &old) in self.kept.iter().enumerate() {
            mean_pose[old] = x.mean_pose[new];
            coordinations
                .row_mut(old)
                .copy_from(&x.coordinations.row(new));
        }
        Coordinations {
            mean_pose,
            coordinations,
        }
    }
}
