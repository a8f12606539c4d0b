//! Pose constraints (paper §2.2, ALGORITHM.md §5): at one frame, some or all of B's
//! joints held at given angles. The file format (`constraints.json`) is a list of
//! `{frame, weight, joints: {JOINT: [angles in degrees, in that joint's channel
//! order]}, root_height_h?}`. For the body root the angles are its heading-free
//! rotation (the character facing its own rest direction).

use crate::character::Character;
use crate::transfer::DofConstraint;
use glam::DQuat;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A pose held at one frame of B' (one entry of `constraints.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseConstraint {
    /// The frame of B' (of Q_A', as B' is timed).
    pub frame: usize,
    /// Weight of the term in the objective (default 1).
    #[serde(default = "one")]
    pub weight: f64,
    /// Angles in degrees per joint name, in that joint's channel order; the joints left
    /// out are free.
    pub joints: BTreeMap<String, Vec<f64>>,
    /// Body-root height above the ground in units of h, when held too.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_height_h: Option<f64>,
}

fn one() -> f64 {
    1.0
}

/// Why a pose constraint does not fit the target.
#[derive(Debug, thiserror::Error)]
pub enum ConstraintError {
    /// The frame is past the end of the clip.
    #[error("constraint {index}: frame {frame} is outside the clip (frames 0 to {last})")]
    FrameOutOfRange {
        /// The constraint's index in the list.
        index: usize,
        /// The frame it asks for.
        frame: usize,
        /// The last frame there is.
        last: usize,
    },
    /// The target has no joint of that name.
    #[error("constraint {index}: the target has no joint named '{joint}'")]
    UnknownJoint {
        /// The constraint's index in the list.
        index: usize,
        /// The joint name it gives.
        joint: String,
    },
    /// The joint has no rotation DOF.
    #[error("constraint {index}: joint '{joint}' has no rotation DOFs to constrain")]
    NoDofs {
        /// The constraint's index in the list.
        index: usize,
        /// The joint name it gives.
        joint: String,
    },
    /// The joint is given more or fewer angles than it has rotation channels.
    #[error("constraint {index}: joint '{joint}' needs {expected} angles (its rotation channels), found {found}")]
    WrongAngleCount {
        /// The constraint's index in the list.
        index: usize,
        /// The joint name.
        joint: String,
        /// Its rotation channels.
        expected: usize,
        /// Angles given.
        found: usize,
    },
    /// A weight, angle or height that cannot be used.
    #[error("constraint {index}: {message}")]
    BadValue {
        /// The constraint's index in the list.
        index: usize,
        /// What is wrong (a weight or angle that is not finite…).
        message: String,
    },
}

/// The rotation axes of a joint's channels in file order (three for joints whose
/// file gave none, in its Euler order).
fn rotation_axes(character: &Character, joint: usize) -> Vec<crate::math::Axis> {
    let axes = character.skeleton.joints[joint].rotation_channel_axes();
    if axes.is_empty() {
        character.orders[joint].0.to_vec()
    } else {
        axes
    }
}

/// Converts pose constraints to body-DOF constraints on `character`, for a clip of
/// `frames` frames; angles are unwrapped near `near` (B's mean pose).
pub fn to_dof_constraints(
    constraints: &[PoseConstraint],
    character: &Character,
    frames: usize,
    near: &[f64],
) -> Result<Vec<DofConstraint>, ConstraintError> {
    let mut out = Vec::with_capacity(constraints.len());
    for (index, c) in constraints.iter().enumerate() {
        if c.frame >= frames {
            return Err(ConstraintError::FrameOutOfRange {
                index,
                frame: c.frame,
                last: frames.saturating_sub(1),
            });
        }
        if !c.weight.is_finite() || c.weight < 0.0 {
            return Err(ConstraintError::BadValue {
                index,
                message: format!("weight must be a finite number ≥ 0, found {}", c.weight),
            });
        }
        let mut values = Vec::new();
        for (name, angles) in &c.joints {
            let joint =
                character
                    .skeleton
                    .find(name)
                    .ok_or_else(|| ConstraintError::UnknownJoint {
                        index,
                        joint: name.clone(),
                    })?;
            let dof = character
                .rotation_dof(joint)
                .ok_or_else(|| ConstraintError::NoDofs {
                    index,
                    joint: name.clone(),
                })?;
            let axes = rotation_axes(character, joint);
            if angles.len() != axes.len() {
                return Err(ConstraintError::WrongAngleCount {
                    index,
                    joint: name.clone(),
                    expected: axes.len(),
                    found: angles.len(),
                });
            }
            if let Some(bad) = angles.iter().find(|a| !a.is_finite()) {
                return Err(ConstraintError::BadValue {
                    index,
                    message: format!("joint '{name}' has a non-finite angle {bad}"),
                });
            }
            let rotation = axes
                .iter()
                .zip(angles)
                .fold(DQuat::IDENTITY, |r, (axis, deg)| {
                    r * axis.rotation(deg.to_radians())
                });
            let relative = character.reference_rotations[joint].inverse() * rotation;
            let prev = character.euler_angles(near, joint);
            let dof_angles = character.orders[joint].from_quat_near(relative, prev);
            values
                .extend((0..character.rotation_channels[joint]).map(|k| (dof + k, dof_angles[k])));
        }
        if let Some(hgt) = c.root_height_h {
            if !hgt.is_finite() {
                return Err(ConstraintError::BadValue {
                    index,
                    message: format!("root_height_h must be finite, found {hgt}"),
                });
            }
            values.push((0, hgt));
        }
        out.push(DofConstraint {
            frame: c.frame,
            weight: c.weight,
            values,
        });
    }
    Ok(out)
}

/// A constraint holding every joint of `character` at the body-DOF pose `q` (e.g. a
/// crouch made in the app), expressed in file channel angles.
pub fn from_body_dofs(
    character: &Character,
    q: &[f64],
    frame: usize,
    weight: f64,
    include_root_height: bool,
) -> PoseConstraint {
    let mut joints = BTreeMap::new();
    for j in 0..character.skeleton.len() {
        if character.rotation_dof(j).is_none() {
            continue;
        }
        let rotation = character.joint_rotation(q, j);
        let axes = rotation_axes(character, j);
        let angles = if axes.len() == 3 {
            let order = crate::math::EulerOrder([axes[0], axes[1], axes[2]]);
            order
                .from_quat(rotation)
                .iter()
                .map(|a| a.to_degrees())
                .collect()
        } else {
            character.orders[j]
                .from_quat(rotation)
                .iter()
                .take(axes.len())
                .map(|a| a.to_degrees())
                .collect()
        };
        joints.insert(character.skeleton.joints[j].name.clone(), angles);
    }
    PoseConstraint {
        frame,
        weight,
        joints,
        root_height_h: include_root_height.then_some(q[0]),
    }
}
