//! Damped least-squares inverse kinematics over a few joint angles: puts chosen joints
//! and end sites at world targets (a planted foot, a paw on the floor) while staying
//! near a preferred pose. The Jacobian is analytic: a rotation channel with world axis
//! ω at joint position p moves a point x below it by ω × (x − p) per radian.

use super::rig::Frame;
use crate::math::Axis;
use crate::skeleton::Skeleton;
use glam::DVec3;
use nalgebra::{DMatrix, DVector};

/// One angle the solver may change, with its range in radians and how strongly it is
/// held at its preferred value.
#[derive(Clone, Copy, Debug)]
pub struct Dof {
    pub joint: usize,
    pub axis: Axis,
    pub min: f64,
    pub max: f64,
    pub stiffness: f64,
}

impl Dof {
    pub fn new(joint: usize, axis: Axis, min: f64, max: f64, stiffness: f64) -> Dof {
        Dof {
            joint,
            axis,
            min,
            max,
            stiffness,
        }
    }
}

/// A world position (skeleton units) that a joint or end site should reach.
#[derive(Clone, Copy, Debug)]
pub struct Target {
    pub joint: usize,
    pub position: DVec3,
    pub weight: f64,
}

/// Largest change of one angle in one iteration: keeps Gauss–Newton from overshooting
/// when it starts far from the targets.
const MAX_STEP_RADIANS: f64 = 0.25;
const ITERATIONS: usize = 100;

/// Moves the `dofs` of `frame` so that the targets are met in the least-squares sense,
/// each angle pulled towards the value it had on entry with its `stiffness`
/// (cost `stiffness · Δθ²` against `weight · |x − target|²` in skeleton units).
/// Levenberg–Marquardt: a step is kept only if it lowers the cost; angles held at a
/// limit that the step would push past are left out of it.
pub fn solve(skeleton: &Skeleton, frame: &mut Frame, dofs: &[Dof], targets: &[Target]) {
    let preferred: Vec<f64> = dofs.iter().map(|d| frame.get(d.joint, d.axis)).collect();
    let prior_cost = |f: &Frame| -> f64 {
        dofs.iter()
            .zip(&preferred)
            .map(|(d, p)| d.stiffness * (f.get(d.joint, d.axis) - p).powi(2))
            .sum()
    };
    let (mut jacobian, mut residual) = linearise(skeleton, frame, dofs, targets);
    let mut cost = residual.norm_squared() + prior_cost(frame);
    let mut damping = 1e-4;
    for _ in 0..ITERATIONS {
        let mut normal = jacobian.transpose() * &jacobian;
        let mut gradient = jacobian.transpose() * &residual;
        for (k, d) in dofs.iter().enumerate() {
            normal[(k, k)] += d.stiffness + damping * (1.0 + normal[(k, k)]);
            gradient[k] -= d.stiffness * (frame.get(d.joint, d.axis) - preferred[k]);
            let value = frame.get(d.joint, d.axis);
            let pinned =
                (value <= d.min && gradient[k] < 0.0) || (value >= d.max && gradient[k] > 0.0);
            if pinned {
                for m in 0..dofs.len() {
                    normal[(k, m)] = 0.0;
                    normal[(m, k)] = 0.0;
                }
                normal[(k, k)] = 1.0;
                gradient[k] = 0.0;
            }
        }
        let Some(step) = normal.cholesky().map(|c| c.solve(&gradient)) else {
            return;
        };
        let mut trial = frame.clone();
        let mut largest: f64 = 0.0;
        for (k, d) in dofs.iter().enumerate() {
            let old = frame.get(d.joint, d.axis);
            let new =
                (old + step[k].clamp(-MAX_STEP_RADIANS, MAX_STEP_RADIANS)).clamp(d.min, d.max);
            trial.set(d.joint, d.axis, new);
            largest = largest.max((new - old).abs());
        }
        if largest < 1e-10 {
            return;
        }
        let (trial_jacobian, trial_residual) = linearise(skeleton, &trial, dofs, targets);
        let trial_cost = trial_residual.norm_squared() + prior_cost(&trial);
        if trial_cost < cost {
            *frame = trial;
            (jacobian, residual, cost) = (trial_jacobian, trial_residual, trial_cost);
            damping = (damping / 3.0).max(1e-9);
        } else {
            damping *= 10.0;
            if damping > 1e6 {
                return;
            }
        }
    }
}

/// Weighted Jacobian of the target points with respect to the angles, and the weighted
/// residual `target − current`.
fn linearise(
    skeleton: &Skeleton,
    frame: &Frame,
    dofs: &[Dof],
    targets: &[Target],
) -> (DMatrix<f64>, DVector<f64>) {
    let world = skeleton.world_transforms(&frame.to_pose(skeleton));
    let mut jacobian = DMatrix::zeros(3 * targets.len(), dofs.len());
    let mut residual = DVector::zeros(3 * targets.len());
    for (t, target) in targets.iter().enumerate() {
        let w = target.weight.sqrt();
        let error = target.position - world[target.joint].position;
        for c in 0..3 {
            residual[3 * t + c] = w * error[c];
        }
    }
    for (k, dof) in dofs.iter().enumerate() {
        let joint = &skeleton.joints[dof.joint];
        let (Some(order), Some(angles)) = (
            joint.rotation_order,
            frame.channel_angles(skeleton, dof.joint),
        ) else {
            continue;
        };
        let slot = order.0.iter().position(|a| *a == dof.axis).unwrap_or(0);
        let axis_in_parent = order.channel_axes(angles)[slot];
        let parent_rotation = joint
            .parent
            .map_or(glam::DQuat::IDENTITY, |p| world[p].rotation);
        let axis_in_world = parent_rotation * axis_in_parent;
        let pivot = world[dof.joint].position;
        for (t, target) in targets.iter().enumerate() {
            if !skeleton.is_descendant(target.joint, dof.joint) {
                continue;
            }
            let w = target.weight.sqrt();
            let d = axis_in_world.cross(world[target.joint].position - pivot) * w;
            for c in 0..3 {
                jacobian[(3 * t + c, k)] = d[c];
            }
        }
    }
    (jacobian, residual)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo_assets::rig::{SkeletonBuilder, HINGE_X, ZXY};

    /// A hip at 90 cm with two 40 cm bones and a hinge knee, and its DOFs.
    fn leg() -> (Skeleton, [Dof; 4], usize) {
        let mut b = SkeletonBuilder::new();
        let root = b.root("Hips", [0.0, 90.0, 0.0]);
        let hip = b.joint("UpLeg", root, [0.0, 0.0, 0.0], ZXY);
        let knee = b.joint("Leg", hip, [0.0, -40.0, 0.0], HINGE_X);
        let ankle = b.end_site(knee, [0.0, -40.0, 0.0]);
        let dofs = [
            Dof::new(hip, Axis::X, -2.0, 2.0, 1e-3),
            Dof::new(hip, Axis::Y, -1.0, 1.0, 1e-3),
            Dof::new(hip, Axis::Z, -1.0, 1.0, 1e-3),
            Dof::new(knee, Axis::X, 0.0, 2.5, 1e-3),
        ];
        (b.build(), dofs, ankle)
    }

    fn reach(goal: DVec3) -> (Vec<DVec3>, Frame) {
        let (skeleton, dofs, ankle) = leg();
        let mut frame = Frame::rest(&skeleton);
        frame.set(dofs[3].joint, Axis::X, 0.3);
        let target = Target {
            joint: ankle,
            position: goal,
            weight: 1.0,
        };
        solve(&skeleton, &mut frame, &dofs, &[target]);
        let world = skeleton.world_transforms(&frame.to_pose(&skeleton));
        (world.iter().map(|w| w.position).collect(), frame)
    }

    #[test]
    fn a_leg_reaches_a_target_in_front_with_the_knee_forward() {
        let goal = DVec3::new(5.0, 20.0, 30.0);
        let (p, frame) = reach(goal);
        assert!((p[3] - goal).length() < 0.05, "{:?}", p[3]);
        assert!(frame.get(2, Axis::X) > 0.5);
        // The knee lies ahead of the straight line from hip to ankle.
        let along = (p[2].y - p[1].y) / (p[3].y - p[1].y);
        assert!(p[2].z > p[1].z + along * (p[3].z - p[1].z) + 5.0, "{p:?}");
    }

    #[test]
    fn an_unreachable_target_straightens_the_leg_towards_it() {
        let goal = DVec3::new(0.0, 0.0, 60.0);
        let (p, frame) = reach(goal);
        assert!(
            frame.get(2, Axis::X) < 1e-6,
            "knee {}",
            frame.get(2, Axis::X)
        );
        let gap = (goal - p[1]).length() - 80.0;
        assert!(((p[3] - goal).length() - gap).abs() < 0.05, "{:?}", p[3]);
    }
}
