//! Animation: choosing one, reading its translation and rotation channels (scale and
//! morph weights are ignored), finding the rate it was keyed at, and sampling every
//! channel at that uniform rate (LINEAR with slerp, STEP, CUBICSPLINE).

use super::accessor::{Decoded, Reader, Want};
use super::Ctx;
use crate::import::{ImportError, MAX_FRAMES};
use crate::skeleton::{Pose, Skeleton};
use glam::{DQuat, DVec3};
use gltf::json;
use gltf::json::accessor::Type;
use gltf::json::animation::{Interpolation, Property};
use gltf::json::validation::Checked;

/// The rate used when the keys are not on a whole-number frame grid (ALGORITHM.md §1).
pub const DEFAULT_FPS: f64 = 30.0;
/// The highest key rate taken as the clip's own.
const MAX_KEY_FPS: f64 = 120.0;

/// The animation named `wanted` (or at that index when it is a number), else the first.
pub fn choose(
    root: &json::Root,
    wanted: Option<&str>,
    ctx: &Ctx,
) -> Result<Option<usize>, ImportError> {
    let Some(wanted) = wanted else {
        return Ok((!root.animations.is_empty()).then_some(0));
    };
    if let Some(i) = root
        .animations
        .iter()
        .position(|a| a.name.as_deref() == Some(wanted))
    {
        return Ok(Some(i));
    }
    if let Ok(i) = wanted.trim().parse::<usize>() {
        if i < root.animations.len() {
            return Ok(Some(i));
        }
    }
    let available: Vec<String> = root
        .animations
        .iter()
        .enumerate()
        .map(|(i, a)| match &a.name {
            Some(n) => format!("'{n}'"),
            None => format!("#{i} (unnamed)"),
        })
        .collect();
    let list = if available.is_empty() {
        "none".to_string()
    } else {
        available.join(", ")
    };
    Err(ctx.err(
        "/animations",
        format!("no animation '{wanted}'; available: {list}"),
    ))
}

/// Nodes whose translation or rotation the animation drives.
pub fn targeted_nodes(anim: &json::Animation) -> Vec<usize> {
    let mut nodes: Vec<usize> = anim
        .channels
        .iter()
        .filter(|c| {
            matches!(
                c.target.path,
                Checked::Valid(Property::Translation | Property::Rotation)
            )
        })
        .map(|c| c.target.node.value())
        .collect();
    nodes.sort_unstable();
    nodes.dedup();
    nodes
}

/// One sampled channel.
pub struct Track {
    pub joint: usize,
    /// A rotation channel (quaternions); otherwise a translation channel.
    pub rotation: bool,
    interpolation: Interpolation,
    times: Vec<f32>,
    values: Decoded<f32>,
}

/// The translation and rotation channels of animation `index` whose node is a joint.
pub fn read_tracks(
    reader: &Reader,
    index: usize,
    joint_of_node: &[Option<usize>],
) -> Result<Vec<Track>, ImportError> {
    let anim = &reader.root.animations[index];
    let mut tracks = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (k, channel) in anim.channels.iter().enumerate() {
        let path = format!("/animations/{index}/channels/{k}");
        // The spec allows one channel per node and property; duplicates would only
        // multiply the sampling work.
        let target_key = (
            channel.target.node.value(),
            format!("{:?}", channel.target.path),
        );
        if !seen.insert(target_key) {
            return Err(reader.ctx.err(
                format!("{path}/target"),
                "a second channel for the same node and path; each node property may be animated once",
            ));
        }
        let rotation = match channel.target.path {
            Checked::Valid(Property::Rotation) => true,
            Checked::Valid(Property::Translation) => false,
            Checked::Valid(_) => continue,
            Checked::Invalid => {
                return Err(reader.ctx.err(
                    format!("{path}/target/path"),
                    "expected translation, rotation, scale or weights",
                ))
            }
        };
        let node = channel.target.node.value();
        if node >= joint_of_node.len() {
            return Err(reader.ctx.err(
                format!("{path}/target/node"),
                format!("node {node} does not exist"),
            ));
        }
        let Some(joint) = joint_of_node[node] else {
            continue;
        };
        let sampler = anim.samplers.get(channel.sampler.value()).ok_or_else(|| {
            reader
                .ctx
                .err(format!("{path}/sampler"), "the sampler does not exist")
        })?;
        let spath = format!("/animations/{index}/samplers/{}", channel.sampler.value());
        tracks.push(read_track(reader, &spath, sampler, joint, rotation)?);
    }
    Ok(tracks)
}

fn read_track(
    reader: &Reader,
    path: &str,
    sampler: &json::animation::Sampler,
    joint: usize,
    rotation: bool,
) -> Result<Track, ImportError> {
    let Checked::Valid(interpolation) = sampler.interpolation else {
        return Err(reader.ctx.err(
            format!("{path}/interpolation"),
            "expected LINEAR, STEP or CUBICSPLINE",
        ));
    };
    let input = sampler.input.value();
    let times = reader
        .floats(input, &[Type::Scalar], Want::FloatsOnly)?
        .values;
    if times.is_empty() {
        return Err(reader.ctx.err(
            format!("/accessors/{input}"),
            "expected at least one keyframe time",
        ));
    }
    if let Some(i) = times.windows(2).position(|w| w[1] < w[0]) {
        return Err(reader.ctx.err(
            format!("/accessors/{input}"),
            format!(
                "keyframe times must increase; time {} is {} after {}",
                i + 1,
                times[i + 1],
                times[i]
            ),
        ));
    }
    let output = sampler.output.value();
    let values = if rotation {
        reader.floats(output, &[Type::Vec4], Want::Floats)?
    } else {
        reader.floats(output, &[Type::Vec3], Want::FloatsOnly)?
    };
    let per_key = if interpolation == Interpolation::CubicSpline {
        3
    } else {
        1
    };
    if values.count != times.len() * per_key {
        return Err(reader.ctx.err(
            format!("/accessors/{output}"),
            format!(
                "expected {} output values for {} keyframes ({interpolation:?}), found {}",
                times.len() * per_key,
                times.len(),
                values.count
            ),
        ));
    }
    let track = Track {
        joint,
        rotation,
        interpolation,
        times,
        values,
    };
    if rotation {
        if let Some(k) = (0..track.times.len())
            .find(|&k| track.key(k).iter().map(|v| v * v).sum::<f64>() < 1e-12)
        {
            return Err(reader.ctx.err(
                format!("/accessors/{output}"),
                format!("keyframe {k} is a zero quaternion; expected a unit one"),
            ));
        }
    }
    Ok(track)
}

impl Track {
    fn element(&self, i: usize) -> [f64; 4] {
        let mut out = [0.0; 4];
        for (o, v) in out.iter_mut().zip(self.values.element(i)) {
            *o = f64::from(*v);
        }
        out
    }

    fn per_key(&self) -> usize {
        if self.interpolation == Interpolation::CubicSpline {
            3
        } else {
            1
        }
    }

    /// The value at keyframe `k` (the middle of a cubic spline's in-tangent, value,
    /// out-tangent triple).
    fn key(&self, k: usize) -> [f64; 4] {
        match self.per_key() {
            3 => self.element(3 * k + 1),
            _ => self.element(k),
        }
    }

    /// The channel at time `t`, held at the first and last keys outside their range.
    fn sample(&self, t: f64) -> [f64; 4] {
        let n = self.times.len();
        let i = self.times.partition_point(|&x| f64::from(x) <= t);
        if i == 0 {
            return self.key(0);
        }
        if i >= n {
            return self.key(n - 1);
        }
        let k = i - 1;
        let (t0, t1) = (f64::from(self.times[k]), f64::from(self.times[k + 1]));
        let dt = t1 - t0;
        let u = ((t - t0) / dt).clamp(0.0, 1.0);
        let (a, b) = (self.key(k), self.key(k + 1));
        match self.interpolation {
            Interpolation::Step => a,
            Interpolation::Linear if self.rotation => quat(a).slerp(quat(b), u).to_array(),
            Interpolation::Linear => std::array::from_fn(|c| a[c] + (b[c] - a[c]) * u),
            Interpolation::CubicSpline => {
                let (out_a, in_b) = (self.element(3 * k + 2), self.element(3 * (k + 1)));
                let (u2, u3) = (u * u, u * u * u);
                let h = [
                    2.0 * u3 - 3.0 * u2 + 1.0,
                    u3 - 2.0 * u2 + u,
                    -2.0 * u3 + 3.0 * u2,
                    u3 - u2,
                ];
                std::array::from_fn(|c| {
                    h[0] * a[c] + h[1] * dt * out_a[c] + h[2] * b[c] + h[3] * dt * in_b[c]
                })
            }
        }
    }
}

fn quat(v: [f64; 4]) -> DQuat {
    let q = DQuat::from_array(v);
    if q.length_squared() < 1e-24 {
        DQuat::IDENTITY
    } else {
        q.normalize()
    }
}

/// The rate the keys were made at: 1 / (smallest key interval) when that is within 0.01
/// of a whole rate of at most 120 fps and every key lies on that grid; else 30 fps.
pub fn detect_fps(tracks: &[Track]) -> f64 {
    let min_dt = tracks
        .iter()
        .flat_map(|t| {
            t.times
                .windows(2)
                .map(|w| f64::from(w[1]) - f64::from(w[0]))
        })
        .filter(|&dt| dt > 1e-6)
        .fold(f64::INFINITY, f64::min);
    let rate = 1.0 / min_dt;
    let whole = rate.round();
    if !rate.is_finite() || (rate - whole).abs() >= 0.01 || !(1.0..=MAX_KEY_FPS).contains(&whole) {
        return DEFAULT_FPS;
    }
    let (start, _) = time_range(tracks);
    let on_grid = tracks.iter().flat_map(|t| &t.times).all(|&x| {
        let frame = (f64::from(x) - start) * whole;
        (frame - frame.round()).abs() < 0.02
    });
    if on_grid {
        whole
    } else {
        DEFAULT_FPS
    }
}

/// First and last key time over all tracks ((0, 0) without tracks).
fn time_range(tracks: &[Track]) -> (f64, f64) {
    let first = tracks
        .iter()
        .filter_map(|t| t.times.first())
        .fold(f64::INFINITY, |m, &x| m.min(f64::from(x)));
    let last = tracks
        .iter()
        .filter_map(|t| t.times.last())
        .fold(f64::NEG_INFINITY, |m, &x| m.max(f64::from(x)));
    if first.is_finite() && last.is_finite() {
        (first, last)
    } else {
        (0.0, 0.0)
    }
}

/// Poses at `fps` from the first to the last key (one rest pose without tracks).
/// Joints no channel drives keep their rest transform.
pub fn sample(
    skeleton: &Skeleton,
    tracks: &[Track],
    fps: f64,
    reader: &Reader,
) -> Result<Vec<Pose>, ImportError> {
    let (start, end) = time_range(tracks);
    let span_frames = (end - start) * fps;
    if span_frames > MAX_FRAMES as f64 {
        return Err(reader.ctx.err(
            "/animations",
            format!(
                "the animation spans {:.1} s, more than {MAX_FRAMES} frames at {fps} fps",
                end - start
            ),
        ));
    }
    let whole = if (span_frames - span_frames.round()).abs() < 1e-3 {
        span_frames.round()
    } else {
        span_frames.ceil()
    };
    let frames = whole as usize + 1;
    let per_pose = skeleton.len() * (std::mem::size_of::<DVec3>() + std::mem::size_of::<DQuat>());
    reader.charge("/animations", frames.saturating_mul(per_pose))?;
    let rest = skeleton.rest_pose();
    let poses = (0..frames)
        .map(|k| {
            let t = (start + k as f64 / fps).min(end);
            let mut pose = rest.clone();
            for track in tracks {
                let v = track.sample(t);
                if track.rotation {
                    pose.rotations[track.joint] = quat(v);
                } else {
                    pose.translations[track.joint] = DVec3::new(v[0], v[1], v[2]);
                }
            }
            pose
        })
        .collect();
    Ok(poses)
}
