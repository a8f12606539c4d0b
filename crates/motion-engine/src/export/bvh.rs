//! BVH export of a clip on its own skeleton: each joint keeps its rotation order and its
//! position channels, and its rotation channels (`to_bvh_string`) or three of them
//! (`to_bvh_string_with`, `RotationChannels::Three`, what other tools read); rotations are
//! written continuous over time (no ±180° flips).

use crate::clip::Clip;
use crate::math::EulerOrder;
use crate::skeleton::{Channel, Skeleton};
use std::fmt::Write as _;

/// The rotation channels of the exported joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RotationChannels {
    /// Each joint's own: a hinge keeps its one rotation channel, so the file reads back to
    /// the same skeleton and DOF model (the demo assets).
    Own,
    /// Three on every joint with one or two, in its rotation order (the axes of its
    /// channels completed with the missing ones, whose angles are then written too: zero
    /// for a pose that turns only about the joint's own axes). Blender 5.0's BVH importer
    /// reads a joint with no or three rotation channels only (`CHANNELS 1 Xrotation`
    /// stops it with `KeyError: (0, None, None)`); the command line writes these.
    Three,
}

/// The channels a joint is written with: its own (rotations completed to three under
/// `RotationChannels::Three`), or three rotations (Z X Y) for a non-leaf joint that has
/// none (BVH requires channels on every JOINT).
fn export_channels(skeleton: &Skeleton, joint: usize, rotations: RotationChannels) -> Vec<Channel> {
    let j = &skeleton.joints[joint];
    let order = j.rotation_order.unwrap_or(EulerOrder::ZXY);
    let rotation_axes = j.rotation_channel_axes().len();
    if rotations == RotationChannels::Three && (1..3).contains(&rotation_axes) {
        let positions = j
            .channels
            .iter()
            .filter(|c| matches!(c, Channel::Position(_)))
            .copied();
        return positions
            .chain(order.0.iter().map(|a| Channel::Rotation(*a)))
            .collect();
    }
    if !j.channels.is_empty() || j.end_site {
        return j.channels.clone();
    }
    order.0.iter().map(|a| Channel::Rotation(*a)).collect()
}

/// Accumulated uniform scale of each joint's parent (glTF node scale, baked into BVH
/// offsets).
fn parent_scales(skeleton: &Skeleton) -> Vec<f64> {
    let mut world = Vec::with_capacity(skeleton.len());
    let mut parent_scale = Vec::with_capacity(skeleton.len());
    for j in &skeleton.joints {
        let ps = j.parent.map_or(1.0, |p| world[p]);
        parent_scale.push(ps);
        world.push(ps * j.scale);
    }
    parent_scale
}

fn fmt_f(v: f64) -> String {
    let s = format!("{v:.6}");
    if s == "-0.000000" {
        "0.000000".into()
    } else {
        s
    }
}

/// The BVH text of `clip`, every joint with its own channels.
pub fn to_bvh_string(clip: &Clip) -> String {
    to_bvh_string_with(clip, RotationChannels::Own)
}

/// The BVH text of `clip`, with `rotations` channels.
pub fn to_bvh_string_with(clip: &Clip, rotations: RotationChannels) -> String {
    let sk = &clip.skeleton;
    let scales = parent_scales(sk);
    let channels: Vec<Vec<Channel>> = (0..sk.len())
        .map(|j| export_channels(sk, j, rotations))
        .collect();
    let mut out = String::from("HIERARCHY\n");
    write_hierarchy(sk, &channels, &scales, &mut out);
    let frames = clip.poses.len();
    let _ = writeln!(
        out,
        "MOTION\nFrames: {frames}\nFrame Time: {:.7}",
        1.0 / clip.fps
    );
    let mut prev: Vec<[f64; 3]> = vec![[0.0; 3]; sk.len()];
    for pose in &clip.poses {
        let mut row: Vec<String> = Vec::new();
        for (j, chans) in channels.iter().enumerate() {
            let rot_axes: Vec<_> = chans
                .iter()
                .filter_map(|c| match c {
                    Channel::Rotation(a) => Some(*a),
                    Channel::Position(_) => None,
                })
                .collect();
            let angles = if rot_axes.is_empty() {
                [0.0; 3]
            } else {
                let order = sk.joints[j].rotation_order.unwrap_or(EulerOrder::ZXY);
                let a = order.from_quat_near(pose.rotations[j], prev[j]);
                prev[j] = a;
                a
            };
            let order = sk.joints[j].rotation_order.unwrap_or(EulerOrder::ZXY);
            for c in chans {
                let v = match c {
                    Channel::Position(a) => pose.translations[j][a.index()] * scales[j],
                    Channel::Rotation(a) => {
                        let k = order.0.iter().position(|x| x == a).unwrap_or(0);
                        angles[k].to_degrees()
                    }
                };
                row.push(fmt_f(v));
            }
        }
        out.push_str(&row.join(" "));
        out.push('\n');
    }
    out
}

fn write_hierarchy(sk: &Skeleton, channels: &[Vec<Channel>], scales: &[f64], out: &mut String) {
    // Iterative depth-first walk: (joint, depth, closing?)
    let roots: Vec<usize> = (0..sk.len())
        .filter(|&j| sk.joints[j].parent.is_none())
        .collect();
    let mut stack: Vec<(usize, usize, bool)> = roots.iter().rev().map(|&r| (r, 0, false)).collect();
    while let Some((j, depth, closing)) = stack.pop() {
        let pad = "  ".repeat(depth);
        if closing {
            let _ = writeln!(out, "{pad}}}");
            continue;
        }
        let joint = &sk.joints[j];
        let o = joint.offset * scales[j];
        if joint.end_site {
            let _ = writeln!(
                out,
                "{pad}End Site\n{pad}{{\n{pad}  OFFSET {} {} {}\n{pad}}}",
                fmt_f(o.x),
                fmt_f(o.y),
                fmt_f(o.z)
            );
            continue;
        }
        let kw = if joint.parent.is_none() {
            "ROOT"
        } else {
            "JOINT"
        };
        let _ = writeln!(
            out,
            "{pad}{kw} {}\n{pad}{{\n{pad}  OFFSET {} {} {}",
            joint.name,
            fmt_f(o.x),
            fmt_f(o.y),
            fmt_f(o.z)
        );
        let names: Vec<String> = channels[j]
            .iter()
            .map(|c| match c {
                Channel::Position(a) => format!("{}position", a.letter()),
                Channel::Rotation(a) => format!("{}rotation", a.letter()),
            })
            .collect();
        let _ = writeln!(out, "{pad}  CHANNELS {} {}", names.len(), names.join(" "));
        stack.push((j, depth, true));
        let children: Vec<usize> = sk.children(j).collect();
        if children.is_empty() {
            let _ = writeln!(
                out,
                "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET 0 0 0\n{pad}  }}"
            );
        }
        for &c in children.iter().rev() {
            stack.push((c, depth + 1, false));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::import::bvh;

    #[test]
    fn bvh_round_trips_through_the_importer() {
        let src = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Leg\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 -5 0\n  }\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.0333333\n0 90 0 10 20 30 40 50 60\n1 91 0 170 -80 179 -170 85 10\n2 92 0 -175 10 -179 100 -20 30\n";
        let clip = bvh::parse(src.as_bytes(), "a.bvh").unwrap();
        let text = to_bvh_string(&clip);
        let back = bvh::parse(text.as_bytes(), "b.bvh").unwrap();
        assert_eq!(back.skeleton.len(), clip.skeleton.len());
        for f in 0..3 {
            let (a, b) = (clip.world_transforms(f), back.world_transforms(f));
            for (x, y) in a.iter().zip(&b) {
                assert!((x.position - y.position).length() < 1e-5);
            }
        }
    }

    #[test]
    fn three_rotation_channels_complete_a_hinge_and_keep_its_positions() {
        let src = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Knee\n {\n  OFFSET 0 -10 0\n  CHANNELS 1 Xrotation\n  JOINT Ankle\n  {\n   OFFSET 0 -10 0\n   CHANNELS 2 Yrotation Xrotation\n   End Site\n   {\n    OFFSET 0 0 5\n   }\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n0 90 0 10 20 30 40 50 60\n1 91 0 170 -80 179 -95 -20 30\n";
        let clip = bvh::parse(src.as_bytes(), "a.bvh").unwrap();
        let own = to_bvh_string(&clip);
        assert!(
            own.contains("CHANNELS 1 Xrotation") && own.contains("CHANNELS 2 Yrotation Xrotation")
        );
        let three = to_bvh_string_with(&clip, RotationChannels::Three);
        assert!(
            three.contains("CHANNELS 3 Xrotation Yrotation Zrotation"),
            "{three}"
        );
        assert!(
            three.contains("CHANNELS 3 Yrotation Xrotation Zrotation"),
            "{three}"
        );
        assert!(three
            .contains("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"));
        let back = bvh::parse(three.as_bytes(), "b.bvh").unwrap();
        for f in 0..2 {
            let (a, b) = (clip.world_transforms(f), back.world_transforms(f));
            for (x, y) in a.iter().zip(&b) {
                assert!((x.position - y.position).length() < 1e-5);
            }
        }
    }
}
