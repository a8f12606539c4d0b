//! Building skeletons the way the BVH importer would read them back, and the joint-angle
//! frames the generators fill in.

use crate::clip::Clip;
use crate::math::Axis;
use crate::skeleton::{Channel, Joint, Pose, Skeleton};
use glam::{DQuat, DVec3};

/// Every generated clip runs at this rate.
pub const FPS: f64 = 30.0;

/// All three rotation axes, in the Z X Y order the skeletons use.
pub const ZXY: &[Axis] = &[Axis::Z, Axis::X, Axis::Y];
/// A hinge about the joint's X axis (knees, elbows, ankles, toes).
pub const HINGE_X: &[Axis] = &[Axis::X];
/// A single rotation about Z (the clavicle's shrug).
pub const HINGE_Z: &[Axis] = &[Axis::Z];

/// Builds a skeleton joint by joint. Joints must be added depth first, parents before
/// children and each subtree whole (BVH file order), so that export and re-import keep
/// every index.
pub struct SkeletonBuilder {
    joints: Vec<Joint>,
}

impl SkeletonBuilder {
    pub fn new() -> Self {
        SkeletonBuilder { joints: Vec::new() }
    }

    fn push(
        &mut self,
        name: String,
        parent: Option<usize>,
        offset_cm: [f64; 3],
        channels: Vec<Channel>,
        end_site: bool,
    ) -> usize {
        let rotation_order = Joint::completed_rotation_order(&channels);
        self.joints.push(Joint {
            name,
            parent,
            offset: DVec3::from_array(offset_cm),
            rest_rotation: DQuat::IDENTITY,
            scale: 1.0,
            channels,
            rotation_order,
            end_site,
        });
        self.joints.len() - 1
    }

    /// The body root: three position and three rotation channels. Its offset is the
    /// standing rest position (the position channels replace it in every frame).
    pub fn root(&mut self, name: &str, offset_cm: [f64; 3]) -> usize {
        self.push(
            name.into(),
            None,
            offset_cm,
            Channel::BVH_ROOT.to_vec(),
            false,
        )
    }

    /// A joint rotating about `axes`, in that channel order.
    pub fn joint(
        &mut self,
        name: &str,
        parent: usize,
        offset_cm: [f64; 3],
        axes: &[Axis],
    ) -> usize {
        let channels = axes.iter().map(|a| Channel::Rotation(*a)).collect();
        self.push(name.into(), Some(parent), offset_cm, channels, false)
    }

    /// An End Site below `parent`, named `<parent>.end` as the importer names it.
    pub fn end_site(&mut self, parent: usize, offset_cm: [f64; 3]) -> usize {
        let name = format!("{}.end", self.joints[parent].name);
        self.push(name, Some(parent), offset_cm, Vec::new(), true)
    }

    pub fn build(self) -> Skeleton {
        Skeleton {
            joints: self.joints,
            metres_per_unit: 0.01,
        }
    }
}

/// One frame of a generated motion: the root position and, per joint, Euler angles in
/// radians indexed by axis (x, y, z). Angles on axes a joint has no channel for are
/// ignored.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub root_cm: DVec3,
    pub angles: Vec<DVec3>,
}

impl Frame {
    /// The rest pose: root at its offset, every angle zero.
    pub fn rest(skeleton: &Skeleton) -> Frame {
        Frame {
            root_cm: skeleton.joints[0].offset,
            angles: vec![DVec3::ZERO; skeleton.len()],
        }
    }

    pub fn get(&self, joint: usize, axis: Axis) -> f64 {
        self.angles[joint][axis.index()]
    }

    pub fn set(&mut self, joint: usize, axis: Axis, radians: f64) {
        self.angles[joint][axis.index()] = radians;
    }

    /// The joint's angles in its Euler order, zero on axes it has no channel for (which
    /// export would drop).
    pub fn channel_angles(&self, skeleton: &Skeleton, joint: usize) -> Option<[f64; 3]> {
        let j = &skeleton.joints[joint];
        let order = j.rotation_order?;
        Some(order.0.map(|a| {
            if j.channels.contains(&Channel::Rotation(a)) {
                self.angles[joint][a.index()]
            } else {
                0.0
            }
        }))
    }

    /// Local transforms, as the importer would read this frame back.
    pub fn to_pose(&self, skeleton: &Skeleton) -> Pose {
        let translations = (0..skeleton.len())
            .map(|j| {
                if j == 0 {
                    self.root_cm
                } else {
                    skeleton.joints[j].offset
                }
            })
            .collect();
        let rotations = skeleton
            .joints
            .iter()
            .enumerate()
            .map(
                |(j, joint)| match (joint.rotation_order, self.channel_angles(skeleton, j)) {
                    (Some(order), Some(angles)) => order.to_quat(angles),
                    _ => DQuat::IDENTITY,
                },
            )
            .collect();
        Pose {
            translations,
            rotations,
        }
    }
}

/// A clip at `FPS` from frames.
pub fn clip_from_frames(name: &str, skeleton: &Skeleton, frames: &[Frame]) -> Clip {
    Clip {
        name: name.into(),
        skeleton: skeleton.clone(),
        fps: FPS,
        poses: frames.iter().map(|f| f.to_pose(skeleton)).collect(),
        mesh: None,
    }
}

/// All channels: the rotations plus the root's three translations, the DOF count the
/// paper quotes for a character.
pub fn dof_count(skeleton: &Skeleton) -> usize {
    skeleton.joints.iter().map(|j| j.channels.len()).sum()
}

/// Cubic ease from 0 at `x <= 0` to 1 at `x >= 1`, flat at both ends.
pub fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

pub fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}
