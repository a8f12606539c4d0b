//! BVH import. Honours per-joint channel orders (CMU files mix ZYX and ZXY), position
//! channels on any joint (they replace the OFFSET, as every file in the data set needs),
//! End Sites, and frame times snapped to whole rates (`.0083333` is 120 fps).
//! Parsing is iterative (no recursion), so nesting depth cannot overflow the stack.

use super::{ImportError, MAX_DEPTH, MAX_FRAMES, MAX_JOINTS};
use crate::clip::Clip;
use crate::math::Axis;
use crate::skeleton::{Channel, Joint, Pose, Skeleton};
use glam::{DQuat, DVec3};

struct Tokens<'a> {
    items: Vec<(&'a str, usize)>,
    pos: usize,
    file: &'a str,
}

impl<'a> Tokens<'a> {
    fn err(&self, line: usize, message: impl Into<String>) -> ImportError {
        ImportError::Bvh {
            file: self.file.to_string(),
            line,
            message: message.into(),
        }
    }

    fn line(&self) -> usize {
        self.items
            .get(self.pos)
            .or_else(|| self.items.last())
            .map_or(1, |t| t.1)
    }

    fn next(&mut self, expected: &str) -> Result<(&'a str, usize), ImportError> {
        match self.items.get(self.pos) {
            Some(&t) => {
                self.pos += 1;
                Ok(t)
            }
            None => Err(self.err(
                self.line(),
                format!("the file ends where {expected} was expected"),
            )),
        }
    }

    fn peek(&self) -> Option<&'a str> {
        self.items.get(self.pos).map(|t| t.0)
    }

    fn expect(&mut self, word: &str) -> Result<usize, ImportError> {
        let (t, line) = self.next(&format!("'{word}'"))?;
        if t.eq_ignore_ascii_case(word) {
            Ok(line)
        } else {
            Err(self.err(line, format!("expected '{word}', found '{t}'")))
        }
    }

    fn number(&mut self, what: &str) -> Result<f64, ImportError> {
        let (t, line) = self.next(what)?;
        parse_number(t).ok_or_else(|| {
            self.err(
                line,
                format!("expected {what} (a finite number), found '{t}'"),
            )
        })
    }
}

fn parse_number(t: &str) -> Option<f64> {
    let v: f64 = t.parse().ok()?;
    v.is_finite().then_some(v)
}

fn parse_channel(t: &str) -> Option<Channel> {
    let lower = t.to_ascii_lowercase();
    let axis = Axis::from_letter(lower.chars().next()?)?;
    match &lower[1..] {
        "position" => Some(Channel::Position(axis)),
        "rotation" => Some(Channel::Rotation(axis)),
        _ => None,
    }
}

/// Snaps a rate within 0.01 of a whole number to it (ALGORITHM.md §1).
pub fn snap_fps(fps: f64) -> f64 {
    let r = fps.round();
    if (fps - r).abs() < 0.01 {
        r
    } else {
        fps
    }
}

/// Parses a BVH file's bytes. `file` names it in errors.
pub fn parse(bytes: &[u8], file: &str) -> Result<Clip, ImportError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1;
        ImportError::Bvh {
            file: file.to_string(),
            line,
            message: "the file is not UTF-8 text; a BVH file is plain text".into(),
        }
    })?;
    let items = text
        .lines()
        .enumerate()
        .flat_map(|(i, l)| l.split_whitespace().map(move |t| (t, i + 1)))
        .collect();
    let mut tok = Tokens {
        items,
        pos: 0,
        file,
    };
    tok.expect("HIERARCHY")?;
    let joints = parse_hierarchy(&mut tok)?;
    let (frames, frame_time, motion_line) = parse_motion_header(&mut tok)?;
    let channel_count: usize = joints.iter().map(|j| j.channels.len()).sum();
    let expected = frames
        .checked_mul(channel_count)
        .ok_or_else(|| tok.err(motion_line, "frame count times channel count overflows"))?;
    // Poses cost ~56 bytes per joint and frame; a file may not ask for more than a
    // small multiple of its own size (a skeleton without channels needs no values).
    let pose_bytes = (frames as u128) * (joints.len() as u128) * 56;
    if pose_bytes > 16 * bytes.len() as u128 + (64 << 20) {
        return Err(tok.err(
            motion_line,
            format!(
                "{frames} frames of {} joints would need {} MiB of memory, over the limit for a {}-byte file",
                joints.len(),
                pose_bytes >> 20,
                bytes.len()
            ),
        ));
    }
    let available = tok.items.len() - tok.pos;
    if available < expected {
        let whole = available.checked_div(channel_count).unwrap_or(0);
        let last_line = tok.items.last().map_or(motion_line, |t| t.1);
        return Err(tok.err(
            last_line,
            format!(
                "the file ends after {whole} of {frames} declared frames: expected {expected} motion values \
                 ({channel_count} channels per frame), found {available}"
            ),
        ));
    }
    if available > expected {
        let (t, line) = tok.items[tok.pos + expected];
        return Err(tok.err(
            line,
            format!(
                "more motion values than {frames} frames × {channel_count} channels; unexpected '{t}' \
                 (check the Frames count and each joint's CHANNELS)"
            ),
        ));
    }
    let skeleton = Skeleton {
        joints,
        metres_per_unit: 0.01,
    };
    let mut poses = Vec::with_capacity(frames);
    let mut values = vec![0.0; channel_count];
    for _ in 0..frames {
        for v in values.iter_mut() {
            *v = tok.number("a motion value")?;
        }
        poses.push(pose_from_channels(&skeleton, &values));
    }
    let stem = std::path::Path::new(file)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("clip")
        .to_string();
    Ok(Clip {
        name: stem,
        skeleton,
        fps: snap_fps(1.0 / frame_time),
        poses,
        mesh: None,
    })
}

/// Local transforms from one frame of channel values (degrees for rotations).
pub fn pose_from_channels(skeleton: &Skeleton, values: &[f64]) -> Pose {
    let mut translations = Vec::with_capacity(skeleton.len());
    let mut rotations = Vec::with_capacity(skeleton.len());
    let mut k = 0;
    for joint in &skeleton.joints {
        let mut t = joint.offset;
        let mut r = DQuat::IDENTITY;
        for c in &joint.channels {
            let v = values[k];
            k += 1;
            match c {
                Channel::Position(a) => t[a.index()] = v,
                Channel::Rotation(a) => r *= a.rotation(v.to_radians()),
            }
        }
        translations.push(t);
        rotations.push(r.normalize());
    }
    Pose {
        translations,
        rotations,
    }
}

fn parse_hierarchy(tok: &mut Tokens) -> Result<Vec<Joint>, ImportError> {
    let mut joints: Vec<Joint> = Vec::new();
    // Open braces: the joint each belongs to (None for an End Site).
    let mut stack: Vec<Option<usize>> = Vec::new();
    loop {
        let Some(word) = tok.peek() else {
            return Err(tok.err(
                tok.line(),
                "the file ends inside the HIERARCHY; expected MOTION",
            ));
        };
        let upper = word.to_ascii_uppercase();
        match upper.as_str() {
            "MOTION" if stack.is_empty() => {
                if joints.is_empty() {
                    return Err(tok.err(tok.line(), "the HIERARCHY has no ROOT joint"));
                }
                return Ok(joints);
            }
            "ROOT" | "JOINT" | "END" => {
                let (_, line) = tok.next("a joint")?;
                if upper == "ROOT" && !stack.is_empty() {
                    return Err(tok.err(
                        line,
                        "ROOT inside another joint; expected JOINT or End Site",
                    ));
                }
                if upper != "ROOT" && stack.is_empty() {
                    return Err(tok.err(line, format!("{word} outside any ROOT")));
                }
                let parent = match stack.last() {
                    Some(Some(p)) => Some(*p),
                    Some(None) => return Err(tok.err(line, "an End Site cannot have children")),
                    None => None,
                };
                let end_site = upper == "END";
                let name = if end_site {
                    tok.expect("Site")?;
                    let p = parent.expect("End Site has a parent joint");
                    let base = format!("{}.end", joints[p].name);
                    let taken = joints.iter().filter(|j| j.name.starts_with(&base)).count();
                    if taken == 0 {
                        base
                    } else {
                        format!("{base}{taken}")
                    }
                } else {
                    let (n, _) = tok.next("a joint name")?;
                    n.to_string()
                };
                tok.expect("{")?;
                if stack.len() >= MAX_DEPTH {
                    return Err(tok.err(
                        line,
                        format!("joints nested deeper than {MAX_DEPTH} levels"),
                    ));
                }
                if joints.len() >= MAX_JOINTS {
                    return Err(tok.err(line, format!("more than {MAX_JOINTS} joints")));
                }
                if !end_site && joints.iter().any(|j| j.name == name) {
                    return Err(tok.err(
                        line,
                        format!("a second joint named '{name}'; joint names must be unique"),
                    ));
                }
                joints.push(Joint {
                    name,
                    parent,
                    offset: DVec3::ZERO,
                    rest_rotation: DQuat::IDENTITY,
                    scale: 1.0,
                    channels: Vec::new(),
                    rotation_order: None,
                    end_site,
                });
                stack.push((!end_site).then_some(joints.len() - 1));
                parse_joint_body(tok, &mut joints)?;
            }
            "}" => {
                let (_, line) = tok.next("'}'")?;
                if stack.pop().is_none() {
                    return Err(tok.err(line, "'}' without a matching '{'"));
                }
            }
            _ => {
                let (w, line) = tok.next("a keyword")?;
                return Err(tok.err(
                    line,
                    format!("expected ROOT, JOINT, End Site, '}}' or MOTION, found '{w}'"),
                ));
            }
        }
    }
}

/// OFFSET and CHANNELS of the joint just opened (an End Site has OFFSET only).
fn parse_joint_body(tok: &mut Tokens, joints: &mut [Joint]) -> Result<(), ImportError> {
    let index = joints.len() - 1;
    let line = tok.expect("OFFSET")?;
    let mut offset = DVec3::ZERO;
    for k in 0..3 {
        offset[k] = tok.number("an OFFSET coordinate")?;
    }
    let joint = &mut joints[index];
    joint.offset = offset;
    if joint.end_site {
        return Ok(());
    }
    if tok
        .peek()
        .is_some_and(|w| w.eq_ignore_ascii_case("CHANNELS"))
    {
        tok.next("CHANNELS")?;
        let count = tok.number("the channel count")?;
        if !(0.0..=6.0).contains(&count) || count.fract() != 0.0 {
            return Err(tok.err(
                tok.line(),
                format!("a channel count of 0 to 6 was expected, found {count}"),
            ));
        }
        for _ in 0..count as usize {
            let (t, l) = tok.next("a channel name")?;
            let c = parse_channel(t).ok_or_else(|| {
                tok.err(
                    l,
                    format!("expected a channel such as Xposition or Zrotation, found '{t}'"),
                )
            })?;
            if joint.channels.contains(&c) {
                return Err(tok.err(
                    l,
                    format!("channel '{t}' appears twice on joint '{}'", joint.name),
                ));
            }
            joint.channels.push(c);
        }
    } else {
        let _ = line;
    }
    joint.rotation_order = Joint::completed_rotation_order(&joint.channels);
    Ok(())
}

fn parse_motion_header(tok: &mut Tokens) -> Result<(usize, f64, usize), ImportError> {
    let line = tok.expect("MOTION")?;
    let (w, l) = tok.next("'Frames:'")?;
    if !w.eq_ignore_ascii_case("Frames:") {
        return Err(tok.err(l, format!("expected 'Frames:', found '{w}'")));
    }
    let frames = tok.number("the frame count")?;
    if frames < 1.0 || frames.fract() != 0.0 {
        return Err(tok.err(
            l,
            format!("expected a frame count of at least 1, found {frames}"),
        ));
    }
    if frames > MAX_FRAMES as f64 {
        return Err(tok.err(
            l,
            format!("{frames} frames is more than the {MAX_FRAMES}-frame limit"),
        ));
    }
    let (w1, l1) = tok.next("'Frame Time:'")?;
    let (w2, _) = tok.next("'Frame Time:'")?;
    if !w1.eq_ignore_ascii_case("Frame") || !w2.eq_ignore_ascii_case("Time:") {
        return Err(tok.err(l1, format!("expected 'Frame Time:', found '{w1} {w2}'")));
    }
    let frame_time = tok.number("the frame time in seconds")?;
    if !(1e-4..=10.0).contains(&frame_time) {
        return Err(tok.err(
            l1,
            format!("expected a frame time between 0.0001 and 10 seconds, found {frame_time}"),
        ));
    }
    let _ = line;
    Ok((frames as usize, frame_time, l))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::EulerOrder;

    const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n OFFSET 1 2 3\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Leg\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 -5 0\n  }\n }\n}\nMOTION\nFrames:\t2\nFrame Time: .0083333\n0 90 0 0 0 0 0 0 0\n0 90 0 90 0 0 0 0 0\n";

    #[test]
    fn parses_channels_end_sites_and_snaps_rate() {
        let clip = parse(SMALL.as_bytes(), "small.bvh").unwrap();
        assert_eq!(clip.skeleton.len(), 3);
        assert_eq!(clip.fps, 120.0);
        assert_eq!(clip.skeleton.joints[2].name, "Leg.end");
        assert_eq!(
            clip.skeleton.joints[1].rotation_order,
            Some(EulerOrder([Axis::Z, Axis::Y, Axis::X]))
        );
        // Position channels replace the root OFFSET.
        let w = clip.world_transforms(0);
        assert!((w[0].position - DVec3::new(0.0, 90.0, 0.0)).length() < 1e-9);
        // Frame 1 turns the root 90° about Z: the leg points along +X.
        let w = clip.world_transforms(1);
        assert!((w[2].position - DVec3::new(15.0, 90.0, 0.0)).length() < 1e-9);
    }

    #[test]
    fn truncated_motion_names_the_line_and_counts() {
        let cut = &SMALL[..SMALL.len() - 10];
        let err = parse(cut.as_bytes(), "cut.bvh").unwrap_err().to_string();
        assert!(
            err.contains("cut.bvh") && err.contains("declared frames"),
            "{err}"
        );
    }

    #[test]
    fn nan_values_are_refused() {
        let bad = SMALL.replace("0 90 0 90", "0 nan 0 90");
        let err = parse(bad.as_bytes(), "nan.bvh").unwrap_err().to_string();
        assert!(err.contains("line 20") && err.contains("finite"), "{err}");
    }
}
