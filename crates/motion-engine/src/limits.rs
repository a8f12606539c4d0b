//! Plausible joints (issue: any rig): each rotational DOF of Q_B' stays within what
//! B's own example does with it, widened by a margin, so that a spine the target only
//! ever bends 10° is not twisted by 120° because the source swings a joint it was
//! matched to. Limits are learnt from B's example only; without one there are none.

use crate::character::{Character, DofKind};
use nalgebra::DMatrix;
use serde::Serialize;

/// A limit is B's range of the DOF widened by this share of the range on each side...
const MARGIN_SHARE: f64 = 0.25;
/// ... and by at least this much (radians, 10°).
const MIN_MARGIN_RAD: f64 = 0.1745;

/// Per body DOF, the range Q_B' may use (`None` for DOFs that are not rotations).
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    /// (low, high) in radians per body DOF, in the order of `Character::dofs`.
    pub range: Vec<Option<(f64, f64)>>,
}

/// How far one joint of B' went beyond B's range before it was held.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LimitViolation {
    /// The joint's name.
    pub joint: String,
    /// Largest excess over the limit, degrees.
    pub max_excess_deg: f64,
    /// Share of frames with some DOF of the joint beyond its limit.
    pub frame_share: f64,
}

impl JointLimits {
    /// Limits from B's example body DOFs (d × K).
    pub fn learn(target: &Character, example_dofs: &DMatrix<f64>) -> JointLimits {
        let range = target
            .dofs
            .iter()
            .enumerate()
            .map(|(d, kind)| match kind {
                DofKind::Rotation { .. } if example_dofs.ncols() > 0 => {
                    let row = example_dofs.row(d);
                    let (lo, hi) = (row.min(), row.max());
                    let margin = (MARGIN_SHARE * (hi - lo)).max(MIN_MARGIN_RAD);
                    Some((lo - margin, hi + margin))
                }
                _ => None,
            })
            .collect();
        JointLimits { range }
    }

    /// Widens the limits to take in what the pose constraints ask: a key the user set
    /// wins over what B's example shows.
    pub fn admit(&mut self, constraints: &[crate::transfer::problem::DofConstraint]) {
        for c in constraints {
            for &(d, v) in &c.values {
                if let Some(Some((lo, hi))) = self.range.get_mut(d) {
                    *lo = lo.min(v - MIN_MARGIN_RAD);
                    *hi = hi.max(v + MIN_MARGIN_RAD);
                }
            }
        }
    }

    /// Holds `q` (d × K) within the limits.
    pub fn clamp(&self, q: &mut DMatrix<f64>) {
        for (d, range) in self.range.iter().enumerate() {
            if let Some((lo, hi)) = *range {
                for v in q.row_mut(d).iter_mut() {
                    *v = v.clamp(lo, hi);
                }
            }
        }
    }

    /// Holds one DOF within its limit.
    pub fn clamp_dof(&self, d: usize, value: f64) -> f64 {
        match self.range.get(d).copied().flatten() {
            Some((lo, hi)) => value.clamp(lo, hi),
            None => value,
        }
    }

    /// Per joint, how far `q` goes beyond the limits (joints within them left out),
    /// the worst first.
    pub fn violations(&self, target: &Character, q: &DMatrix<f64>) -> Vec<LimitViolation> {
        let k = q.ncols().max(1);
        let mut per_joint: Vec<(usize, f64, Vec<bool>)> = Vec::new();
        for (d, range) in self.range.iter().enumerate() {
            let (Some((lo, hi)), DofKind::Rotation { joint, .. }) = (*range, target.dofs[d]) else {
                continue;
            };
            let slot = match per_joint.iter().position(|e| e.0 == joint) {
                Some(s) => s,
                None => {
                    per_joint.push((joint, 0.0, vec![false; k]));
                    per_joint.len() - 1
                }
            };
            for (t, &v) in q.row(d).iter().enumerate() {
                let excess = (lo - v).max(v - hi);
                if excess > 0.0 {
                    per_joint[slot].1 = per_joint[slot].1.max(excess);
                    per_joint[slot].2[t] = true;
                }
            }
        }
        let mut out: Vec<LimitViolation> = per_joint
            .into_iter()
            .filter(|e| e.1 > 0.0)
            .map(|(joint, excess, frames)| LimitViolation {
                joint: target.skeleton.joints[joint].name.clone(),
                max_excess_deg: excess.to_degrees(),
                frame_share: frames.iter().filter(|&&b| b).count() as f64 / k as f64,
            })
            .collect();
        out.sort_by(|a, b| b.max_excess_deg.total_cmp(&a.max_excess_deg));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clip::Clip;
    use crate::skeleton::{Channel, Joint, Pose, Skeleton};
    use glam::{DQuat, DVec3};

    /// A two-joint chain whose knee bends between 0 and `bend` radians.
    fn bending(bend: f64) -> (Character, DMatrix<f64>) {
        let joint = |name: &str, parent: Option<usize>, channels: Vec<Channel>| Joint {
            name: name.into(),
            parent,
            offset: DVec3::new(0.0, -10.0, 0.0),
            rest_rotation: DQuat::IDENTITY,
            scale: 1.0,
            rotation_order: Joint::completed_rotation_order(&channels),
            channels,
            end_site: false,
        };
        use crate::math::Axis;
        let rot = || {
            vec![
                Channel::Rotation(Axis::Z),
                Channel::Rotation(Axis::X),
                Channel::Rotation(Axis::Y),
            ]
        };
        let mut root_channels = vec![
            Channel::Position(Axis::X),
            Channel::Position(Axis::Y),
            Channel::Position(Axis::Z),
        ];
        root_channels.extend(rot());
        let skeleton = Skeleton {
            joints: vec![
                joint("Hips", None, root_channels),
                joint("Knee", Some(0), rot()),
            ],
            metres_per_unit: 0.01,
        };
        let poses: Vec<Pose> = (0..20)
            .map(|t| {
                let mut p = skeleton.rest_pose();
                p.translations[0] = DVec3::new(0.0, 20.0 + (t % 2) as f64, t as f64);
                p.rotations[1] = DQuat::from_rotation_x(bend * t as f64 / 19.0);
                p
            })
            .collect();
        let clip = Clip {
            name: "bend".into(),
            skeleton: skeleton.clone(),
            fps: 30.0,
            poses,
            mesh: None,
        };
        let (c, a) = Character::from_example(&clip, 30.0).unwrap();
        (c, a.body_dofs)
    }

    #[test]
    fn a_joint_is_held_within_its_range_and_the_excess_reported() {
        let (character, dofs) = bending(0.5);
        let limits = JointLimits::learn(&character, &dofs);
        assert!(limits.range[0].is_none(), "the root height has no limit");
        let knee = (0..character.dofs.len())
            .find(|&d| {
                matches!(character.dofs[d], DofKind::Rotation { joint: 1, .. })
                    && dofs.row(d).max() - dofs.row(d).min() > 0.4
            })
            .expect("the knee's bending DOF");
        let (lo, hi) = limits.range[knee].unwrap();
        // Angles are measured from the mean rotation: B's range is ±0.25 about it, then
        // widened by the 10° margin on each side.
        assert!(lo < 0.0 && hi > 0.0, "{lo} {hi}");
        assert!(
            (hi - lo - (0.5 + 2.0 * MIN_MARGIN_RAD)).abs() < 0.02,
            "{lo} {hi}"
        );
        let mut q = dofs.clone();
        q[(knee, 3)] = 2.0;
        let v = limits.violations(&character, &q);
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].joint, "Knee");
        assert!((v[0].max_excess_deg - (2.0 - hi).to_degrees()).abs() < 1e-9);
        limits.clamp(&mut q);
        assert_eq!(q[(knee, 3)], hi);
        assert!(limits.violations(&character, &q).is_empty());
        // A pose constraint beyond the range widens it.
        let mut wide = limits.clone();
        wide.admit(&[crate::transfer::problem::DofConstraint {
            frame: 3,
            weight: 1.0,
            values: vec![(knee, 2.0)],
        }]);
        assert!(wide.clamp_dof(knee, 2.0) == 2.0);
    }
}
