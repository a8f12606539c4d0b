//! A character's degrees of freedom (ALGORITHM.md §1) and one clip analysed on it (§2):
//! body root, reference rotations, heading, travel frame, body scale, body DOFs, and the
//! way back from body DOFs to a pose.

use crate::clip::Clip;
use crate::markers::MarkerSet;
use crate::math::{self, EulerOrder};
use crate::skeleton::{Pose, Skeleton, WorldTransform};
use glam::{DQuat, DVec3};
use nalgebra::DMatrix;

/// Heading is the root's yaw smoothed over about this long (ALGORITHM.md §1).
pub const HEADING_SMOOTHING_SECS: f64 = 0.5;
/// Below this mean speed (h per second) a clip does not travel: no travel rotation.
pub const MIN_TRAVEL_SPEED_H_PER_SEC: f64 = 0.05;

/// What one body DOF is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DofKind {
    /// Body-root height above the ground, in units of h.
    RootHeight,
    /// Euler channel `channel` (0..3, in the joint's order) of a joint, radians from its
    /// reference rotation. For the body root, of the heading-free rotation.
    Rotation {
        /// The joint.
        joint: usize,
        /// Its Euler channel, 0..3 in the joint's order.
        channel: usize,
    },
    /// A varying position channel below the body root, in units of h.
    Translation {
        /// The joint.
        joint: usize,
        /// The axis, 0..3 for x, y, z.
        axis: usize,
    },
}

/// A skeleton made a character for the transfer (ALGORITHM.md §1): its body root, its
/// DOFs with their reference rotations and Euler orders, and its markers.
#[derive(Clone, Debug)]
pub struct Character {
    /// The joints, as the clip gave them.
    pub skeleton: Skeleton,
    /// The root of the deforming body, below static, armature, up-axis and control
    /// joints (see `body_root.rs`).
    pub body_root: usize,
    /// R_ref per joint: mean local rotation over the example (the body root's is the
    /// mean heading-free rotation); rest rotation without an example.
    pub reference_rotations: Vec<DQuat>,
    /// Euler order per joint for DOF angles (its file order, Z X Y otherwise).
    pub orders: Vec<EulerOrder>,
    /// The body DOFs, in the order of a pose vector q.
    pub dofs: Vec<DofKind>,
    /// Rotation DOFs per joint: its rotation channels (a hinge has one), 3 for the
    /// body root, 0 for joints without DOFs (ALGORITHM.md §1: a DOF is one channel).
    pub rotation_channels: Vec<usize>,
    /// Local transforms of joints above the body root and of joints without DOFs.
    pub fixed_pose: Pose,
    /// The marker set on this skeleton (ALGORITHM.md §2).
    pub markers: MarkerSet,
    /// Body scale of the example clip (or of the rest pose), in file units.
    pub example_scale: f64,
}

/// One clip analysed on a character (ALGORITHM.md §1–§2).
#[derive(Clone, Debug)]
pub struct ClipAnalysis {
    /// Frame rate of the analysed clip.
    pub fps: f64,
    /// Frames of the analysed clip.
    pub frames: usize,
    /// Body scale h in file units.
    pub h: f64,
    /// Height of the ground under the body in the example (file units).
    pub ground_height: f64,
    /// Smoothed, unwrapped heading ψ(t) in radians.
    pub heading: Vec<f64>,
    /// The constant rotation c that turns the mean travel direction to +Z.
    pub travel_angle: f64,
    /// Body-root ground position (x, z) in world, file units.
    pub root_ground: Vec<[f64; 2]>,
    /// Body-root ground velocity in the travel frame, h per second (x, z).
    pub ground_velocity: Vec<[f64; 2]>,
    /// Body DOFs, one column per frame (d × K).
    pub body_dofs: DMatrix<f64>,
    /// Markers in the travel frame divided by h, one column per frame (3m × K).
    pub markers: DMatrix<f64>,
}

impl ClipAnalysis {
    /// Mean horizontal speed of the body root, in body scales h per second.
    pub fn mean_speed_h_per_sec(&self) -> f64 {
        if self.ground_velocity.is_empty() {
            return 0.0;
        }
        self.ground_velocity
            .iter()
            .map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
            .sum::<f64>()
            / self.ground_velocity.len() as f64
    }
}

/// Why a clip could not be analysed on a character.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The clip's skeleton is not the character's.
    #[error("clip '{clip}' is on a skeleton of {got} joints, but the character has {expected}")]
    SkeletonMismatch {
        /// The clip's name.
        clip: String,
        /// Joints of the clip's skeleton.
        got: usize,
        /// Joints of the character's skeleton.
        expected: usize,
    },
    /// Too few frames for eigen analysis.
    #[error(
        "clip '{clip}' has {frames} frame(s); at least {needed} are needed for eigen analysis"
    )]
    TooShort {
        /// The clip's name.
        clip: String,
        /// Frames the clip has.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
    /// The clip cannot be analysed (no body scale, no DOFs, a non-finite pose…).
    #[error("clip '{clip}': {message}")]
    Degenerate {
        /// The clip's name.
        clip: String,
        /// What is wrong with it.
        message: String,
    },
}

/// The inverse of the body root's world rotation in the rest pose: the heading is the
/// yaw of the root's turn away from its rest frame, so a rig's bone rolls, or a root
/// whose frame a tool turned, do not change it (ALGORITHM.md §1 takes the yaw of the
/// root's world rotation; for a root whose rest frame is upright, as in BVH, the two
/// agree).
fn rest_frame_inverse(skeleton: &Skeleton, root: usize) -> DQuat {
    skeleton.world_transforms(&skeleton.rest_pose())[root]
        .rotation
        .inverse()
}

fn heading_of(world: &[WorldTransform], root: usize, rest_inverse: DQuat, prev: f64) -> f64 {
    math::yaw_of(world[root].rotation * rest_inverse, prev)
}

/// Raw-then-smoothed heading over a clip (ALGORITHM.md §1).
fn headings(
    worlds: &[Vec<WorldTransform>],
    root: usize,
    rest_inverse: DQuat,
    fps: f64,
) -> Vec<f64> {
    let mut raw = Vec::with_capacity(worlds.len());
    let mut prev = 0.0;
    for w in worlds {
        let y = math::unwrap_near(heading_of(w, root, rest_inverse, prev), prev);
        raw.push(y);
        prev = y;
    }
    let half = ((HEADING_SMOOTHING_SECS * fps) / 2.0).round() as usize;
    math::smooth(&raw, half)
}

/// Body scale h: mean body-root height minus the ground height, the 2nd percentile of
/// all joint heights (ALGORITHM.md §2). A body root that stays on the ground (an
/// armature the legs hang from, as on a robot bug, or a snake lying flat) gives no
/// scale that way; then h is `ground_root_scale`.
pub fn body_scale(worlds: &[Vec<WorldTransform>], root: usize) -> (f64, f64) {
    let (h, ground) = root_height_scale(worlds, root);
    let fallback = ground_root_scale(worlds);
    if h < GROUNDED_ROOT_SHARE * fallback {
        (fallback, ground)
    } else {
        (h, ground)
    }
}

/// A body root lower than this share of `ground_root_scale` is taken to stay on the
/// ground.
const GROUNDED_ROOT_SHARE: f64 = 0.1;

/// The scale of a body whose root stays on the ground, from the extent of its joints
/// (medians over frames): 0.55 of its height (where a standing body's root would be),
/// or a quarter of its length over the ground when it lies flat, whichever is larger.
fn ground_root_scale(worlds: &[Vec<WorldTransform>]) -> f64 {
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    let (mut tall, mut long) = (Vec::new(), Vec::new());
    for w in worlds {
        let (lo, hi) = w
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), t| {
                (lo.min(t.position), hi.max(t.position))
            });
        if lo.is_finite() && hi.is_finite() {
            tall.push(hi.y - lo.y);
            long.push((hi.x - lo.x).hypot(hi.z - lo.z));
        }
    }
    (0.55 * median(tall)).max(0.25 * median(long))
}

fn root_height_scale(worlds: &[Vec<WorldTransform>], root: usize) -> (f64, f64) {
    let mut heights: Vec<f64> = worlds
        .iter()
        .flat_map(|w| w.iter().map(|t| t.position.y))
        .collect();
    heights.sort_by(f64::total_cmp);
    let ground = heights
        .get(((heights.len() as f64 - 1.0) * 0.02).round() as usize)
        .copied()
        .unwrap_or(0.0);
    let mean_root =
        worlds.iter().map(|w| w[root].position.y).sum::<f64>() / worlds.len().max(1) as f64;
    (mean_root - ground, ground)
}

impl Character {
    /// Builds the DOF model from the skeleton and its example clip (`None` for a
    /// character with no example motion, like the spider).
    pub fn new(skeleton: Skeleton, example: Option<&Clip>) -> Character {
        let n = skeleton.len();
        let body_root = crate::body_root::find_body_root(&skeleton, example);
        let orders: Vec<EulerOrder> = skeleton
            .joints
            .iter()
            .map(|j| j.rotation_order.unwrap_or(EulerOrder::ZXY))
            .collect();
        let rest = skeleton.rest_pose();
        let rest_world = skeleton.world_transforms(&rest);
        let rest_inverse = rest_world[body_root].rotation.inverse();
        let fixed_pose = match example {
            Some(c) => c.poses[0].clone(),
            None => rest.clone(),
        };
        let mut reference_rotations = rest.rotations.clone();
        if let Some(clip) = example {
            for (j, r) in reference_rotations.iter_mut().enumerate() {
                let rots: Vec<DQuat> = clip.poses.iter().map(|p| p.rotations[j]).collect();
                *r = math::mean_rotation(&rots);
            }
            let worlds: Vec<_> = clip
                .poses
                .iter()
                .map(|p| skeleton.world_transforms(p))
                .collect();
            let heading = headings(&worlds, body_root, rest_inverse, clip.fps);
            let body: Vec<DQuat> = worlds
                .iter()
                .zip(&heading)
                .map(|(w, &psi)| DQuat::from_rotation_y(-psi) * w[body_root].rotation)
                .collect();
            reference_rotations[body_root] = math::mean_rotation(&body);
        } else {
            let psi = heading_of(&rest_world, body_root, rest_inverse, 0.0);
            reference_rotations[body_root] =
                DQuat::from_rotation_y(-psi) * rest_world[body_root].rotation;
        }
        let mut dofs = vec![DofKind::RootHeight];
        let mut rotation_channels = vec![0; n];
        for (j, joint) in skeleton.joints.iter().enumerate() {
            let count = if j == body_root {
                3
            } else if skeleton.is_descendant(j, body_root) && joint.rotation_order.is_some() {
                match joint.rotation_channel_axes().len() {
                    0 => 3,
                    k => k,
                }
            } else {
                0
            };
            rotation_channels[j] = count;
            dofs.extend((0..count).map(|channel| DofKind::Rotation { joint: j, channel }));
        }
        let example_scale = match example {
            Some(clip) => {
                let worlds: Vec<_> = clip
                    .poses
                    .iter()
                    .map(|p| skeleton.world_transforms(p))
                    .collect();
                body_scale(&worlds, body_root).0
            }
            None => body_scale(&[skeleton.world_transforms(&fixed_pose)], body_root).0,
        };
        let example_scale = if example_scale > 1e-9 {
            example_scale
        } else {
            1.0
        };
        // A joint's translation is a DOF when it moves by more than 1e-6 h (in the
        // world, so the units and a parent's scale do not decide it): below that it is
        // the file's rounding.
        if let Some(clip) = example {
            for j in 0..n {
                if j == body_root || !skeleton.is_descendant(j, body_root) {
                    continue;
                }
                let parent_scale = skeleton.joints[j]
                    .parent
                    .map_or(1.0, |p| rest_world[p].scale);
                let first = clip.poses[0].translations[j];
                if clip.poses.iter().any(|p| {
                    (p.translations[j] - first).length() * parent_scale > 1e-6 * example_scale
                }) {
                    dofs.extend((0..3).map(|axis| DofKind::Translation { joint: j, axis }));
                }
            }
        }
        let markers = MarkerSet::new(&skeleton, body_root, example_scale);
        let mut character = Character {
            skeleton,
            body_root,
            reference_rotations,
            orders,
            dofs,
            rotation_channels,
            fixed_pose,
            markers,
            example_scale,
        };
        if let Some(clip) = example {
            let tips = crate::controls::tip_markers(
                &character.skeleton,
                character.body_root,
                clip,
                example_scale,
            );
            character.markers.markers.extend(tips);
        }
        character
    }

    /// The character of an example clip, resampled to `fps`, with that clip analysed.
    pub fn from_example(clip: &Clip, fps: f64) -> Result<(Character, ClipAnalysis), AnalysisError> {
        let clip = clip.resampled(fps);
        let character = Character::new(clip.skeleton.clone(), Some(&clip));
        let analysis = character.analyze(&clip)?;
        Ok((character, analysis))
    }

    /// DOFs d of a pose vector q (`dofs.len()`).
    pub fn dof_count(&self) -> usize {
        self.dofs.len()
    }

    /// Index of a joint's first Euler DOF, if it has DOFs.
    pub fn rotation_dof(&self, joint: usize) -> Option<usize> {
        self.dofs
            .iter()
            .position(|d| matches!(d, DofKind::Rotation { joint: j, channel: 0 } if *j == joint))
    }

    /// Human-readable name of a DOF, e.g. `LeftLeg.X` or `root.height`.
    pub fn dof_name(&self, dof: usize) -> String {
        match self.dofs[dof] {
            DofKind::RootHeight => format!("{}.height", self.skeleton.joints[self.body_root].name),
            DofKind::Rotation { joint, channel } => {
                format!(
                    "{}.{}rot",
                    self.skeleton.joints[joint].name,
                    self.orders[joint].0[channel].letter()
                )
            }
            DofKind::Translation { joint, axis } => {
                format!(
                    "{}.{}pos",
                    self.skeleton.joints[joint].name,
                    ["X", "Y", "Z"][axis]
                )
            }
        }
    }

    /// Analyses a clip of this character (already at the common rate).
    pub fn analyze(&self, clip: &Clip) -> Result<ClipAnalysis, AnalysisError> {
        if clip.skeleton.len() != self.skeleton.len() {
            return Err(AnalysisError::SkeletonMismatch {
                clip: clip.name.clone(),
                got: clip.skeleton.len(),
                expected: self.skeleton.len(),
            });
        }
        let k = clip.frame_count();
        if k < 2 {
            return Err(AnalysisError::TooShort {
                clip: clip.name.clone(),
                frames: k,
                needed: 2,
            });
        }
        let root = self.body_root;
        let worlds: Vec<Vec<WorldTransform>> = clip
            .poses
            .iter()
            .map(|p| self.skeleton.world_transforms(p))
            .collect();
        let heading = headings(
            &worlds,
            root,
            rest_frame_inverse(&self.skeleton, root),
            clip.fps,
        );
        let (h, ground_height) = body_scale(&worlds, root);
        if h.is_nan() || h <= 1e-9 || !h.is_finite() {
            return Err(AnalysisError::Degenerate {
                clip: clip.name.clone(),
                message: format!(
                    "its body root '{}' never rises above the ground (body scale {h:.3e}); check the up axis",
                    self.skeleton.joints[root].name
                ),
            });
        }
        let root_ground: Vec<[f64; 2]> = worlds
            .iter()
            .map(|w| [w[root].position.x, w[root].position.z])
            .collect();
        let velocity_heading = ground_velocity_in_heading(&root_ground, &heading, clip.fps, h);
        let mean = velocity_heading.iter().fold([0.0, 0.0], |a, v| {
            [a[0] + v[0] / k as f64, a[1] + v[1] / k as f64]
        });
        let travel_angle =
            if (mean[0] * mean[0] + mean[1] * mean[1]).sqrt() < MIN_TRAVEL_SPEED_H_PER_SEC {
                0.0
            } else {
                (-mean[0]).atan2(mean[1])
            };
        let ground_velocity = velocity_heading
            .iter()
            .map(|v| rotate_y_2d(*v, travel_angle))
            .collect();
        let m = self.markers.len();
        let mut markers = DMatrix::zeros(3 * m, k);
        let mut body_dofs = DMatrix::zeros(self.dof_count(), k);
        let mut prev = vec![[0.0; 3]; self.skeleton.len()];
        for t in 0..k {
            let to_travel =
                DQuat::from_rotation_y(travel_angle) * DQuat::from_rotation_y(-heading[t]);
            let origin = DVec3::new(root_ground[t][0], ground_height, root_ground[t][1]);
            for (i, marker) in self.markers.markers.iter().enumerate() {
                let p = worlds[t][marker.joint].transform_point(marker.point_in_joint);
                let x = to_travel * (p - origin) / h;
                markers[(3 * i, t)] = x.x;
                markers[(3 * i + 1, t)] = x.y;
                markers[(3 * i + 2, t)] = x.z;
            }
            let body_rotation = DQuat::from_rotation_y(-heading[t]) * worlds[t][root].rotation;
            for (d, kind) in self.dofs.iter().enumerate() {
                body_dofs[(d, t)] = match *kind {
                    DofKind::RootHeight => (worlds[t][root].position.y - ground_height) / h,
                    DofKind::Rotation { joint, channel } => {
                        if channel == 0 {
                            let local = if joint == root {
                                body_rotation
                            } else {
                                clip.poses[t].rotations[joint]
                            };
                            let rel = self.reference_rotations[joint].inverse() * local;
                            prev[joint] = self.orders[joint].from_quat_near(rel, prev[joint]);
                        }
                        prev[joint][channel]
                    }
                    DofKind::Translation { joint, axis } => {
                        clip.poses[t].translations[joint][axis] / h
                    }
                };
            }
        }
        Ok(ClipAnalysis {
            fps: clip.fps,
            frames: k,
            h,
            ground_height,
            heading,
            travel_angle,
            root_ground,
            ground_velocity,
            body_dofs,
            markers,
        })
    }

    /// A joint's three Euler angles from body DOFs (zero for channels it lacks).
    pub fn euler_angles(&self, q: &[f64], joint: usize) -> [f64; 3] {
        let mut a = [0.0; 3];
        if let Some(d) = self.rotation_dof(joint) {
            for (k, v) in a.iter_mut().enumerate().take(self.rotation_channels[joint]) {
                *v = q[d + k];
            }
        }
        a
    }

    /// Local joint rotation (or the body root's heading-free world rotation) for the
    /// given body DOF vector.
    pub fn joint_rotation(&self, q: &[f64], joint: usize) -> DQuat {
        match self.rotation_dof(joint) {
            Some(_) => {
                self.reference_rotations[joint]
                    * self.orders[joint].to_quat(self.euler_angles(q, joint))
            }
            None => self.fixed_pose.rotations[joint],
        }
    }

    /// A full pose from body DOFs plus the root's world heading and ground position
    /// (file units): the inverse of `analyze` (ALGORITHM.md §6).
    pub fn pose_from_body_dofs(
        &self,
        q: &[f64],
        heading: f64,
        root_ground: [f64; 2],
        h: f64,
        ground: f64,
    ) -> Pose {
        let root = self.body_root;
        let mut pose = self.fixed_pose.clone();
        for (j, joint) in self.skeleton.joints.iter().enumerate() {
            if self.skeleton.is_descendant(j, root) && j != root && joint.rotation_order.is_some() {
                pose.rotations[j] = self.joint_rotation(q, j);
            }
        }
        for (d, kind) in self.dofs.iter().enumerate() {
            if let DofKind::Translation { joint, axis } = *kind {
                pose.translations[joint][axis] = q[d] * h;
            }
        }
        let world_rotation = DQuat::from_rotation_y(heading) * self.joint_rotation(q, root);
        let world_position = DVec3::new(root_ground[0], q[0] * h + ground, root_ground[1]);
        let parent = match self.skeleton.joints[root].parent {
            Some(p) => self.skeleton.world_transforms(&pose)[p],
            None => WorldTransform::IDENTITY,
        };
        let inv = parent.rotation.inverse();
        pose.rotations[root] = (inv * world_rotation).normalize();
        pose.translations[root] = inv * (world_position - parent.position) / parent.scale;
        pose
    }
}

fn rotate_y_2d(v: [f64; 2], angle: f64) -> [f64; 2] {
    // R_y(angle) applied to (x, 0, z).
    let (s, c) = angle.sin_cos();
    [v[0] * c + v[1] * s, -v[0] * s + v[1] * c]
}

/// Root ground velocity per frame, rotated by minus the heading, in h per second
/// (central differences).
fn ground_velocity_in_heading(
    ground: &[[f64; 2]],
    heading: &[f64],
    fps: f64,
    h: f64,
) -> Vec<[f64; 2]> {
    let k = ground.len();
    (0..k)
        .map(|t| {
            let (a, b) = (t.saturating_sub(1), (t + 1).min(k - 1));
            let dt = (b - a) as f64 / fps;
            let v = [
                (ground[b][0] - ground[a][0]) / dt / h,
                (ground[b][1] - ground[a][1]) / dt / h,
            ];
            rotate_y_2d(v, -heading[t])
        })
        .collect()
}

/// The world-from-travel rotation of a frame: inverse of `R_y(c) · R_y(-ψ)`.
pub fn world_from_travel(heading: f64, travel_angle: f64) -> DQuat {
    DQuat::from_rotation_y(heading - travel_angle)
}

/// Rotates a 2-D ground vector (x, z) about +Y.
pub fn rotate_ground(v: [f64; 2], angle: f64) -> [f64; 2] {
    rotate_y_2d(v, angle)
}
