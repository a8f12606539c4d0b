//! Skeletons: a tree of joints with rest transforms and channels (ALGORITHM.md §1), and
//! forward kinematics. Joints are stored parents-first, so one pass computes the world
//! transforms.

use crate::math::{Axis, EulerOrder};
use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// One scalar channel of a joint, in file order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Channel {
    /// A translation along the axis (file units).
    Position(Axis),
    /// A rotation about the axis (radians in a `Pose`; BVH files give degrees).
    Rotation(Axis),
}

impl Channel {
    /// A root's usual BVH channels: `Xposition Yposition Zposition Zrotation Xrotation
    /// Yrotation`.
    pub const BVH_ROOT: [Channel; 6] = [
        Channel::Position(Axis::X),
        Channel::Position(Axis::Y),
        Channel::Position(Axis::Z),
        Channel::Rotation(Axis::Z),
        Channel::Rotation(Axis::X),
        Channel::Rotation(Axis::Y),
    ];
}

/// One joint of a skeleton: its name, parent, rest transform and animated channels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// The joint's name, unique in its skeleton.
    pub name: String,
    /// Its parent's index; `None` for a root. Parents come before their children.
    pub parent: Option<usize>,
    /// Rest translation in the parent's frame, in the file's units.
    pub offset: DVec3,
    /// Rest rotation (identity for BVH; the node's rotation for glTF).
    pub rest_rotation: DQuat,
    /// Uniform rest scale (glTF node scale; 1 for BVH).
    pub scale: f64,
    /// Channels in file order; empty for end sites and unanimated nodes.
    pub channels: Vec<Channel>,
    /// Euler order of the rotation channels, when the joint has three.
    pub rotation_order: Option<EulerOrder>,
    /// A BVH `End Site` or a glTF leaf: a point, never a DOF.
    pub end_site: bool,
}

impl Joint {
    /// The axes of its rotation channels, in file order.
    pub fn rotation_channel_axes(&self) -> Vec<Axis> {
        self.channels
            .iter()
            .filter_map(|c| match c {
                Channel::Rotation(a) => Some(*a),
                Channel::Position(_) => None,
            })
            .collect()
    }

    /// The Euler order of a joint with these channels: its rotation axes in file
    /// order, completed with the missing ones in X, Y, Z order (their angle is zero).
    pub fn completed_rotation_order(channels: &[Channel]) -> Option<EulerOrder> {
        let mut axes: Vec<Axis> = channels
            .iter()
            .filter_map(|c| match c {
                Channel::Rotation(a) => Some(*a),
                Channel::Position(_) => None,
            })
            .collect();
        if axes.is_empty() {
            return None;
        }
        for a in [Axis::X, Axis::Y, Axis::Z] {
            if !axes.contains(&a) {
                axes.push(a);
            }
        }
        Some(EulerOrder([axes[0], axes[1], axes[2]]))
    }

    /// Whether any channel is a translation.
    pub fn has_position_channels(&self) -> bool {
        self.channels
            .iter()
            .any(|c| matches!(c, Channel::Position(_)))
    }
}

/// Joints in parent-before-child order, with the file's unit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    /// The joints.
    pub joints: Vec<Joint>,
    /// Metres per file unit (0.01 for centimetre BVH, 1 for glTF).
    pub metres_per_unit: f64,
}

/// A joint's world placement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldTransform {
    /// World position (file units).
    pub position: DVec3,
    /// World rotation.
    pub rotation: DQuat,
    /// World uniform scale.
    pub scale: f64,
}

impl WorldTransform {
    /// The world origin.
    pub const IDENTITY: WorldTransform = WorldTransform {
        position: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
        scale: 1.0,
    };

    /// `point_in_joint` (in this joint's frame, file units) in the world.
    pub fn transform_point(&self, point_in_joint: DVec3) -> DVec3 {
        self.position + self.rotation * (point_in_joint * self.scale)
    }
}

impl Skeleton {
    /// Joints in the skeleton.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    /// Whether the skeleton has no joint.
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// The index of the joint named `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// The joints whose parent is `joint`.
    pub fn children(&self, joint: usize) -> impl Iterator<Item = usize> + '_ {
        self.joints
            .iter()
            .enumerate()
            .filter(move |(_, j)| j.parent == Some(joint))
            .map(|(i, _)| i)
    }

    /// Whether `joint` is `ancestor` or below it.
    pub fn is_descendant(&self, joint: usize, ancestor: usize) -> bool {
        let mut cur = Some(joint);
        while let Some(c) = cur {
            if c == ancestor {
                return true;
            }
            cur = self.joints[c].parent;
        }
        false
    }

    /// Number of joints with rotation channels.
    pub fn rotation_joint_count(&self) -> usize {
        self.joints
            .iter()
            .filter(|j| j.rotation_order.is_some())
            .count()
    }

    /// World transforms of all joints for one pose of local transforms.
    pub fn world_transforms(&self, pose: &Pose) -> Vec<WorldTransform> {
        let mut out: Vec<WorldTransform> = Vec::with_capacity(self.joints.len());
        for (i, joint) in self.joints.iter().enumerate() {
            let parent = joint.parent.map_or(WorldTransform::IDENTITY, |p| out[p]);
            out.push(WorldTransform {
                position: parent.transform_point(pose.translations[i]),
                rotation: (parent.rotation * pose.rotations[i]).normalize(),
                scale: parent.scale * joint.scale,
            });
        }
        out
    }

    /// The rest pose: offsets and rest rotations.
    pub fn rest_pose(&self) -> Pose {
        Pose {
            translations: self.joints.iter().map(|j| j.offset).collect(),
            rotations: self.joints.iter().map(|j| j.rest_rotation).collect(),
        }
    }

    /// Checks the invariants every importer guarantees: parents before children, valid
    /// Euler orders, finite rest values.
    pub fn validate(&self) -> Result<(), String> {
        for (i, j) in self.joints.iter().enumerate() {
            if let Some(p) = j.parent {
                if p >= i {
                    return Err(format!("joint '{}' comes before its parent", j.name));
                }
            }
            if let Some(order) = j.rotation_order {
                if !order.is_valid() {
                    return Err(format!("joint '{}' repeats a rotation axis", j.name));
                }
            }
            if !j.offset.is_finite() || !j.rest_rotation.is_finite() || !j.scale.is_finite() {
                return Err(format!(
                    "joint '{}' has a non-finite rest transform",
                    j.name
                ));
            }
        }
        Ok(())
    }
}

/// Local transforms of every joint at one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    /// Translation of every joint in its parent's frame (file units).
    pub translations: Vec<DVec3>,
    /// Rotation of every joint in its parent's frame.
    pub rotations: Vec<DQuat>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chain() -> Skeleton {
        let joint = |name: &str, parent: Option<usize>, offset: DVec3| Joint {
            name: name.into(),
            parent,
            offset,
            rest_rotation: DQuat::IDENTITY,
            scale: 1.0,
            channels: vec![],
            rotation_order: Some(EulerOrder::ZXY),
            end_site: false,
        };
        Skeleton {
            joints: vec![
                joint("root", None, DVec3::ZERO),
                joint("a", Some(0), DVec3::X),
                joint("b", Some(1), DVec3::X),
            ],
            metres_per_unit: 1.0,
        }
    }

    #[test]
    fn forward_kinematics_composes_rotations_down_the_chain() {
        let s = chain();
        let mut pose = s.rest_pose();
        pose.rotations[1] = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let w = s.world_transforms(&pose);
        assert!((w[1].position - DVec3::X).length() < 1e-12);
        assert!((w[2].position - DVec3::new(1.0, 1.0, 0.0)).length() < 1e-12);
        assert!(s.is_descendant(2, 0) && !s.is_descendant(0, 2));
    }
}
