//! The exported animation: one LINEAR sampler per channel over one shared time accessor;
//! a rotation channel per joint (sign-continuous quaternions) and a translation channel
//! (in metres) per joint whose translation is animated.

use super::buffer::BinBuilder;
use crate::clip::Clip;
use crate::math::make_sign_continuous;
use serde_json::{json, Value};

/// Whether joint `j` is animated in translation: it has position channels, or some frame
/// moves it off its offset.
fn animates_translation(clip: &Clip, j: usize) -> bool {
    let joint = &clip.skeleton.joints[j];
    let tolerance = 1e-12 * (1.0 + joint.offset.length());
    joint.has_position_channels()
        || clip
            .poses
            .iter()
            .any(|p| (p.translations[j] - joint.offset).length() > tolerance)
}

/// Whether joint `j` gets a rotation channel: every joint but an end site that never turns.
fn animates_rotation(clip: &Clip, j: usize) -> bool {
    let joint = &clip.skeleton.joints[j];
    !joint.end_site
        || clip
            .poses
            .iter()
            .any(|p| p.rotations[j].dot(joint.rest_rotation).abs() < 1.0 - 1e-12)
}

/// Writes the animation's accessors and returns its JSON. `node_of_joint` maps joints to
/// node indices. Poses must be finite with non-zero quaternions (checked by the caller).
/// `None` when no joint has a channel (a skeleton of end sites only).
pub fn write_animation(
    bin: &mut BinBuilder,
    clip: &Clip,
    node_of_joint: &[usize],
) -> Option<Value> {
    let channels: Vec<(bool, bool)> = (0..clip.skeleton.len())
        .map(|j| (animates_translation(clip, j), animates_rotation(clip, j)))
        .collect();
    let mpu = clip.skeleton.metres_per_unit;
    write_channels(bin, clip, node_of_joint, &channels, mpu, &clip.name)
}

/// Whether joint `j` moves off its rest transform at some frame: (in translation, in
/// rotation). Tolerances are far below what f32 keys can tell apart.
pub fn moves(clip: &Clip, j: usize) -> (bool, bool) {
    let joint = &clip.skeleton.joints[j];
    let tolerance = 1e-7 * (1.0 + joint.offset.length());
    let rest = joint.rest_rotation.normalize();
    let translated = clip
        .poses
        .iter()
        .any(|p| (p.translations[j] - joint.offset).length() > tolerance);
    let rotated = clip
        .poses
        .iter()
        .any(|p| p.rotations[j].normalize().dot(rest).abs() < 1.0 - 1e-12);
    (translated, rotated)
}

/// Writes one animation named `name` with, for joint `j`, a translation channel when
/// `channels[j].0` (values times `scale`) and a rotation channel when `channels[j].1`.
/// `None` when no joint has a channel.
pub fn write_channels(
    bin: &mut BinBuilder,
    clip: &Clip,
    node_of_joint: &[usize],
    channels_of_joint: &[(bool, bool)],
    scale: f64,
    name: &str,
) -> Option<Value> {
    if !channels_of_joint.iter().any(|&(t, r)| t || r) {
        return None;
    }
    let times: Vec<f32> = (0..clip.poses.len())
        .map(|k| (k as f64 / clip.fps) as f32)
        .collect();
    let input = bin.floats(&times, 1, None, true);
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut add = |bin: &mut BinBuilder, values: Vec<f32>, dims: usize, node: usize, path: &str| {
        let output = bin.floats(&values, dims, None, false);
        samplers.push(json!({ "input": input, "output": output, "interpolation": "LINEAR" }));
        channels.push(
            json!({ "sampler": samplers.len() - 1, "target": { "node": node, "path": path } }),
        );
    };
    for ((j, &node), &(translated, rotated)) in
        node_of_joint.iter().enumerate().zip(channels_of_joint)
    {
        if translated {
            let values = clip
                .poses
                .iter()
                .flat_map(|p| (p.translations[j] * scale).as_vec3().to_array())
                .collect();
            add(bin, values, 3, node, "translation");
        }
        if rotated {
            let mut quats: Vec<_> = clip
                .poses
                .iter()
                .map(|p| p.rotations[j].normalize())
                .collect();
            make_sign_continuous(&mut quats);
            let values = quats
                .iter()
                .flat_map(|q| q.as_quat().normalize().to_array())
                .collect();
            add(bin, values, 4, node, "rotation");
        }
    }
    Some(json!({ "name": name, "samplers": samplers, "channels": channels }))
}
