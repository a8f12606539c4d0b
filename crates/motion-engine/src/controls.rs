//! Joints outside the body that move with it (issue: any rig, "control bones follow"):
//! IK targets, foot and pole controls, bones skinned to them. In B's example each such
//! joint keeps a nearly fixed placement relative to one body joint (a foot control
//! travels with its foot); B' keeps that placement, so the mesh skinned to them moves
//! as the solved body says. Joints that do not follow any body joint (an armature at
//! the origin, a static prop) stay as they are. Decided from motion, never from names.

use crate::character::Character;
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
    offset: DVec3,
    rotation: DQuat,
}

/// Every follower of a character, found on its example.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Followers {
    /// The followers, each once.
    pub list: Vec<Follower>,
}

impl Followers {
    /// The joints outside `character`'s body that follow a body joint in `example`
    /// (B's example at the analysis rate), with body scale `h`.
    pub fn learn(character: &Character, example: &Clip, h: f64) -> Followers {
        let sk = &character.skeleton;
        let root = character.body_root;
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
