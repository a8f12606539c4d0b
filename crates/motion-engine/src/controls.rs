//! Joints outside the body that move with it (issue: any rig, "control bones follow"):
//! IK targets, foot and pole controls, bones skinned to them. In B's example each such
//! joint keeps a nearly fixed placement relative to one body joint (a foot control
//! travels with its foot); B' keeps that placement, so the mesh skinned to them moves
//! as the solved body says. Joints that do not follow any body joint (an armature at
//! the origin, a static prop) stay as they are. Decided from motion, never from names.

use crate::clip::Clip;
use crate::math::mean_rotation;
use crate::skeleton::{Pose, Skeleton, WorldTransform};
use glam::{DQuat, DVec3};

/// A joint follows a body joint when its position in that joint's frame varies by less
/// than this over B's example (root-mean-square, in units of h).
const FOLLOW_TOLERANCE_H: f64 = 0.05;

/// One joint outside the body and the body joint it follows.
#[derive(Clone, Debug, PartialEq)]
pub struct Follower {
    /// The joint outside the body.
    pub joint: usize,
    /// The body joint it follows.
    pub leader: usize,
    /// Its mean placement in the leader's frame (file units; rotation leader→joint).
    pub(crate) offset: DVec3,
    rotation: DQuat,
}

/// Every follower of a character, found on its example.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Followers {
    /// The followers, each once.
    pub list: Vec<Follower>,
}

impl Followers {
    /// The joints of `sk` outside the body below `root` that follow a body joint in
    /// `example` (B's example at the analysis rate), with body scale `h`.
    pub fn learn(sk: &Skeleton, root: usize, example: &Clip, h: f64) -> Followers {
        let worlds: Vec<Vec<WorldTransform>> = example
            .poses
            .iter()
            .map(|p| sk.world_transforms(p))
            .collect();
        if worlds.len() < 2 || h <= 0.0 {
            return Followers::default();
        }
        let body: Vec<usize> = (0..sk.len())
            .filter(|&j| sk.is_descendant(j, root))
            .collect();
        let above_body = |j: usize| sk.is_descendant(root, j);
        let mut list = Vec::new();
        for j in 0..sk.len() {
            if sk.is_descendant(j, root) || above_body(j) {
                continue;
            }
            let placement = |c: usize, w: &[WorldTransform]| {
                w[c].rotation.inverse() * (w[j].position - w[c].position) / w[c].scale
            };
            let best = body
                .iter()
                .map(|&c| {
                    let local: Vec<DVec3> = worlds.iter().map(|w| placement(c, w)).collect();
                    let mean = local.iter().copied().sum::<DVec3>() / local.len() as f64;
                    let spread = (local
                        .iter()
                        .map(|x| (*x - mean).length_squared())
                        .sum::<f64>()
                        / local.len() as f64)
                        .sqrt();
                    (c, mean, spread)
                })
                .min_by(|a, b| {
                    a.2.total_cmp(&b.2)
                        .then(a.1.length().total_cmp(&b.1.length()))
                });
            let Some((leader, offset, spread)) = best else {
                continue;
            };
            // A joint that does not move relative to the world does not follow.
            let moves = worlds
                .iter()
                .any(|w| (w[j].position - worlds[0][j].position).length() > FOLLOW_TOLERANCE_H * h);
            if spread > FOLLOW_TOLERANCE_H * h || !moves {
                continue;
            }
            let rotations: Vec<DQuat> = worlds
                .iter()
                .map(|w| w[leader].rotation.inverse() * w[j].rotation)
                .collect();
            list.push(Follower {
                joint: j,
                leader,
                offset,
                rotation: mean_rotation(&rotations),
            });
        }
        Followers { list }
    }

    /// Places every follower of `pose` where its leader now is (parents first).
    pub fn apply(&self, skeleton: &Skeleton, pose: &mut Pose) {
        if self.list.is_empty() {
            return;
        }
        for f in &self.list {
            let world = skeleton.world_transforms(pose);
            let lead = world[f.leader];
            let position = lead.position + lead.rotation * (f.offset * lead.scale);
            let rotation = lead.rotation * f.rotation;
            let parent = skeleton.joints[f.joint]
                .parent
                .map_or(WorldTransform::IDENTITY, |p| world[p]);
            let inv = parent.rotation.inverse();
            pose.rotations[f.joint] = (inv * rotation).normalize();
            pose.translations[f.joint] = inv * (position - parent.position) / parent.scale;
        }
    }
}

/// A limb tip is added below a body leaf only when it is lower than the leaf joint by
/// more than this (in h): a leg chain that ends at the ankle, its paw a bone outside the
/// body or only skin.
const TIP_BELOW_LEAF_H: f64 = 0.03;
/// Candidate tip points farther than this (in h) from their leaf are taken for
/// mis-weighted vertices and ignored.
const TIP_REACH_H: f64 = 0.6;

/// The tips of limbs whose chain of body joints stops short of what reaches the ground
/// (a paw or hoof on an IK control, a foot that is only skin): for each body leaf joint
/// (no child, no end site), the lowest point of what moves with it in `example`: the
/// joints outside the body that follow it (`Followers`), and the skinned vertices bound
/// mostly to it or to one of those followers. A marker `LEAF.tip` at that point in the
/// leaf's frame, where it is lower than the leaf by more than `TIP_BELOW_LEAF_H`.
/// Decided from structure, skin and motion, never from names.
pub fn tip_markers(
    sk: &Skeleton,
    root: usize,
    example: &Clip,
    h: f64,
) -> Vec<crate::markers::Marker> {
    use crate::markers::{Marker, MarkerKind};
    if example.poses.is_empty() || h <= 0.0 {
        return Vec::new();
    }
    let leaves: Vec<usize> = (0..sk.len())
        .filter(|&j| {
            j != root
                && sk.is_descendant(j, root)
                && !sk.joints[j].end_site
                && sk.children(j).next().is_none()
        })
        .collect();
    if leaves.is_empty() {
        return Vec::new();
    }
    let followers = Followers::learn(sk, root, example, h);
    let step = (example.poses.len() / 30).max(1);
    let worlds: Vec<Vec<WorldTransform>> = example
        .poses
        .iter()
        .step_by(step)
        .map(|p| sk.world_transforms(p))
        .collect();
    let median_height = |joint: usize, p: DVec3| {
        let mut y: Vec<f64> = worlds
            .iter()
            .map(|w| w[joint].transform_point(p).y)
            .collect();
        y.sort_by(f64::total_cmp);
        y[y.len() / 2]
    };
    let mut tips = Vec::new();
    for &leaf in &leaves {
        let led: Vec<&Follower> = followers.list.iter().filter(|f| f.leader == leaf).collect();
        let mut candidates: Vec<DVec3> = led.iter().map(|f| f.offset).collect();
        if let Some(mesh) = &example.mesh {
            for prim in &mesh.primitives {
                for ((v, js), ws) in prim.positions.iter().zip(&prim.joints).zip(&prim.weights) {
                    let k = (0..4).max_by(|&a, &b| ws[a].total_cmp(&ws[b])).unwrap_or(0);
                    let slot = usize::from(js[k]);
                    let (Some(&joint), Some(ibm)) = (
                        mesh.skin_joints.get(slot),
                        mesh.inverse_bind_matrices.get(slot),
                    ) else {
                        continue;
                    };
                    let in_joint = glam::Mat4::from_cols_array(ibm)
                        .transform_point3(glam::Vec3::from(*v))
                        .as_dvec3();
                    if joint == leaf {
                        candidates.push(in_joint);
                    } else if let Some(f) = led.iter().find(|f| f.joint == joint) {
                        candidates.push(f.offset + f.rotation * in_joint);
                    }
                }
            }
        }
        let scale = worlds[0][leaf].scale.max(1e-12);
        let lowest = candidates
            .into_iter()
            .filter(|p| p.is_finite() && p.length() * scale < TIP_REACH_H * h)
            .map(|p| (median_height(leaf, p), p))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let Some((tip_height, point)) = lowest else {
            continue;
        };
        if median_height(leaf, DVec3::ZERO) - tip_height > TIP_BELOW_LEAF_H * h {
            tips.push(Marker {
                name: format!("{}.tip", sk.joints[leaf].name),
                joint: leaf,
                point_in_joint: point,
                kind: MarkerKind::Tip,
            });
        }
    }
    tips
}
