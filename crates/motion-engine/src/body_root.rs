//! Which joint is the body root (ALGORITHM.md §1), decided so that it holds on rigs the
//! engine was not built around: glTF skins whose joints form a forest (foot and leg IK
//! controls as extra roots beside the body, as in the Quaternius cow and rat), armature
//! and up-axis nodes above the body, and rigs whose every joint carries a translation.
//!
//! The rule, from topology and the rest (or mean) pose first and motion only where they
//! cannot tell, so that every take of one rig gets the same body root, and never from
//! names:
//!
//! 1. The *deforming* joints are those carrying skin weights when the clip has a skinned
//!    mesh, every joint but end sites otherwise (BVH).
//! 2. Start at the root of the tree holding most deforming joints.
//! 3. Descend to the child holding most deforming joints while the current joint is not
//!    the body but something above it: its other children are only *controls* (they
//!    deform nothing, like pole targets, or are leaf-ish subtrees of at most a fifth of
//!    the heavy child's deforming joints, like IK foot targets parented to the
//!    armature; beside a deforming joint they must also be translation-driven, since a
//!    leg hanging from a pelvis is rotation-driven, or hold at most a tenth) and the
//!    joint itself either
//!    deforms nothing (an armature or control root), never moves over the clip (BVH's
//!    static `joint_Root` above the moving `Hips`), or sits on the ground under a body
//!    that rises above it (an up-axis node at the origin).
//! 4. Stop at the first joint where none of this holds: a branching body (pelvis, a
//!    quadruped's body bone), a moving joint above the ground, or a leaf.

use crate::clip::Clip;
use crate::mesh::SkinnedMesh;
use crate::skeleton::Skeleton;

/// Another child of a pass-through joint is a control when it holds at most this share
/// of the heavy child's deforming joints.
pub const CONTROL_SHARE: f64 = 0.2;
/// ... and whatever it does when it holds at most this share (a rig without its mesh,
/// whose IK targets and poles count as deforming).
pub const TINY_CONTROL_SHARE: f64 = 0.1;
/// A joint is on the ground when its mean height is within this share of the
/// character's height range above the ground.
pub const GROUND_SHARE: f64 = 0.05;
/// ... and the body rises above it when the heavy child's subtree reaches this share of
/// the height range above the joint.
pub const RISE_SHARE: f64 = 0.25;

/// Per joint: whether it deforms the body (see the module documentation).
pub fn deforming_joints(skeleton: &Skeleton, mesh: Option<&SkinnedMesh>) -> Vec<bool> {
    let n = skeleton.len();
    if let Some(mesh) = mesh {
        let mut weighted = vec![false; n];
        for prim in &mesh.primitives {
            for (joints, weights) in prim.joints.iter().zip(&prim.weights) {
                for (&slot, &w) in joints.iter().zip(weights) {
                    if w > 0.0 {
                        if let Some(&j) = mesh.skin_joints.get(slot as usize) {
                            if j < n {
                                weighted[j] = true;
                            }
                        }
                    }
                }
            }
        }
        if weighted.iter().any(|&w| w) {
            return weighted;
        }
    }
    skeleton.joints.iter().map(|j| !j.end_site).collect()
}

/// Per joint: whether its local translation, and whether its local transform, change
/// over the clip (without a clip: whether it has position channels, any channels).
fn moving_joints(skeleton: &Skeleton, example: Option<&Clip>) -> (Vec<bool>, Vec<bool>) {
    match example {
        Some(clip) if !clip.poses.is_empty() => (0..skeleton.len())
            .map(|j| {
                let (t0, r0) = (clip.poses[0].translations[j], clip.poses[0].rotations[j]);
                let translates = clip
                    .poses
                    .iter()
                    .any(|p| (p.translations[j] - t0).length() > 1e-6 * (1.0 + t0.length()));
                let rotates = clip
                    .poses
                    .iter()
                    .any(|p| p.rotations[j].dot(r0).abs() < 1.0 - 1e-9);
                (translates, translates || rotates)
            })
            .unzip(),
        _ => skeleton
            .joints
            .iter()
            .map(|j| (j.has_position_channels(), !j.channels.is_empty()))
            .unzip(),
    }
}

/// Mean world height of every joint over the clip (the rest pose without one).
fn mean_heights(skeleton: &Skeleton, example: Option<&Clip>) -> Vec<f64> {
    let poses = match example {
        Some(clip) if !clip.poses.is_empty() => clip.poses.clone(),
        _ => vec![skeleton.rest_pose()],
    };
    let mut heights = vec![0.0; skeleton.len()];
    for p in &poses {
        for (h, w) in heights.iter_mut().zip(skeleton.world_transforms(p)) {
            *h += w.position.y / poses.len() as f64;
        }
    }
    heights
}

/// The body root of a skeleton and its example clip (module documentation).
pub fn find_body_root(skeleton: &Skeleton, example: Option<&Clip>) -> usize {
    let n = skeleton.len();
    if n == 0 {
        return 0;
    }
    let deforming = deforming_joints(skeleton, example.and_then(|c| c.mesh.as_ref()));
    let (translating, moving) = moving_joints(skeleton, example);
    let heights = mean_heights(skeleton, example);
    let mut children = vec![Vec::new(); n];
    for (j, joint) in skeleton.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            children[p].push(j);
        }
    }
    // Deforming joints, joints and highest mean height of every subtree (parents first,
    // so one reverse pass).
    let mut weight: Vec<usize> = deforming.iter().map(|&d| usize::from(d)).collect();
    let mut size = vec![1usize; n];
    let mut top = heights.clone();
    for j in (0..n).rev() {
        if let Some(p) = skeleton.joints[j].parent {
            weight[p] += weight[j];
            size[p] += size[j];
            top[p] = top[p].max(top[j]);
        }
    }
    let heavier = |a: usize, b: usize| (weight[a], size[a]).cmp(&(weight[b], size[b]));
    let heaviest = |kids: &mut dyn Iterator<Item = usize>| {
        // The first of equals, so that the choice follows the file order.
        kids.fold(None, |best: Option<usize>, c| match best {
            Some(b) if heavier(c, b) != std::cmp::Ordering::Greater => Some(b),
            _ => Some(c),
        })
    };
    let mut sorted = heights.clone();
    sorted.sort_by(f64::total_cmp);
    let ground = sorted[((n as f64 - 1.0) * 0.02).round() as usize];
    let range = (sorted[n - 1] - ground).max(0.0);
    let roots = (0..n).filter(|&j| skeleton.joints[j].parent.is_none());
    let mut cur = heaviest(&mut roots.into_iter()).unwrap_or(0);
    while let Some(heavy) = heaviest(&mut children[cur].iter().copied()) {
        if weight[heavy] == 0 {
            break;
        }
        // Beside a joint that deforms nothing (an armature or control root) any small
        // subtree is a control, whatever this take does with it; beside a deforming
        // joint a small one that translates is (a leg hanging from a pelvis rotates), and
        // a tiny one whatever it does (IK targets and poles of a rig without its mesh).
        let controls_only = children[cur].iter().all(|&c| {
            let share = weight[c] as f64 / weight[heavy] as f64;
            c == heavy
                || weight[c] == 0
                || share <= TINY_CONTROL_SHARE
                || (share <= CONTROL_SHARE && (!deforming[cur] || translating[c]))
        });
        let grounded = heights[cur] <= ground + GROUND_SHARE * range
            && top[heavy] >= heights[cur] + RISE_SHARE * range
            && range > 0.0;
        let above_body = !deforming[cur] || !moving[cur] || grounded;
        if !(controls_only && above_body) {
            break;
        }
        cur = heavy;
    }
    cur
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Axis, EulerOrder};
    use crate::skeleton::{Channel, Joint, Pose};
    use glam::{DQuat, DVec3};

    fn joint(name: &str, parent: Option<usize>, offset: [f64; 3]) -> Joint {
        let axes = EulerOrder::ZXY.0;
        let position = (name == "control").then_some([Axis::X, Axis::Y, Axis::Z]);
        Joint {
            name: name.into(),
            parent,
            offset: DVec3::from(offset),
            rest_rotation: DQuat::IDENTITY,
            scale: 1.0,
            channels: position
                .into_iter()
                .flatten()
                .map(Channel::Position)
                .chain(axes.iter().map(|&a| Channel::Rotation(a)))
                .collect(),
            rotation_order: Some(EulerOrder::ZXY),
            end_site: false,
        }
    }

    /// A quadruped-like body under a static root, with four foot controls beside it.
    fn forest() -> Skeleton {
        let mut joints = vec![joint("root", None, [0.0; 3])];
        for k in 0..2 {
            joints.push(joint("control", Some(0), [0.3 * k as f64, 0.0, 1.0]));
        }
        joints.push(joint("body", Some(0), [0.0, 1.0, 0.0]));
        let body = joints.len() - 1;
        for side in [-1.0, 1.0] {
            for z in [-1.0, 1.0] {
                joints.push(joint("hip", Some(body), [0.3 * side, 0.0, z]));
                let hip = joints.len() - 1;
                joints.push(joint("knee", Some(hip), [0.0, -0.5, 0.0]));
                let knee = joints.len() - 1;
                joints.push(joint("paw", Some(knee), [0.0, -0.5, 0.0]));
            }
        }
        for k in 0..2 {
            joints.push(joint("control", Some(0), [-0.3 * k as f64, 0.0, -1.0]));
        }
        Skeleton {
            joints,
            metres_per_unit: 1.0,
        }
    }

    fn clip(skeleton: &Skeleton, moving: &[usize]) -> Clip {
        let rest = skeleton.rest_pose();
        let poses = (0..10)
            .map(|t| {
                let mut p: Pose = rest.clone();
                for &j in moving {
                    p.translations[j] += DVec3::new(0.0, 0.0, 0.05 * t as f64);
                }
                p
            })
            .collect();
        Clip {
            name: "test".into(),
            skeleton: skeleton.clone(),
            fps: 30.0,
            poses,
            mesh: None,
        }
    }

    #[test]
    fn foot_controls_beside_the_body_are_not_the_body_root() {
        let sk = forest();
        let body = sk.joints.iter().position(|j| j.name == "body").unwrap();
        // The controls translate and come first; the body only in the second take.
        let controls: Vec<usize> = (0..sk.len())
            .filter(|&j| sk.joints[j].name == "control")
            .collect();
        assert_eq!(find_body_root(&sk, Some(&clip(&sk, &controls))), body);
        let mut all = controls.clone();
        all.push(body);
        assert_eq!(find_body_root(&sk, Some(&clip(&sk, &all))), body);
        assert_eq!(find_body_root(&sk, None), body);
    }

    #[test]
    fn a_moving_branching_root_stays_the_body_root() {
        // A pelvis at the top with a spine and two legs, as in a BVH walk.
        let joints = vec![
            joint("pelvis", None, [0.0, 1.0, 0.0]),
            joint("spine", Some(0), [0.0, 0.3, 0.0]),
            joint("chest", Some(1), [0.0, 0.3, 0.0]),
            joint("thigh", Some(0), [-0.2, 0.0, 0.0]),
            joint("shin", Some(3), [0.0, -0.5, 0.0]),
            joint("thigh", Some(0), [0.2, 0.0, 0.0]),
            joint("shin", Some(5), [0.0, -0.5, 0.0]),
        ];
        let sk = Skeleton {
            joints,
            metres_per_unit: 1.0,
        };
        assert_eq!(find_body_root(&sk, Some(&clip(&sk, &[0]))), 0);
        assert_eq!(find_body_root(&sk, None), 0);
        // A static up-axis node at the origin above it is not the body.
        let mut joints = vec![joint("up", None, [0.0; 3])];
        joints.extend(sk.joints.iter().cloned().map(|mut j| {
            j.parent = Some(j.parent.map_or(0, |p| p + 1));
            j
        }));
        let sk = Skeleton {
            joints,
            metres_per_unit: 1.0,
        };
        let every_joint: Vec<usize> = (0..sk.len()).collect();
        assert_eq!(find_body_root(&sk, Some(&clip(&sk, &every_joint))), 1);
    }
}
