//! Body-part labels from joint names, used only to *score* a correspondence (the
//! correspondence itself never reads names): left/right × arm/leg, spine, head, tail.
//! A dog's Arm chains are its front legs, so front legs are labelled arms.

use motion_engine::character::Character;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    Spine,
    Head,
    Tail,
    Arm,
    Leg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
    Centre,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Label {
    pub part: Part,
    pub side: Side,
}

fn side_of(name: &str) -> Side {
    let lower = name.to_ascii_lowercase();
    let bytes: Vec<char> = name.chars().collect();
    let prefixed = |c: char| bytes.len() > 1 && bytes[0] == c && bytes[1].is_ascii_uppercase();
    if lower.contains("left")
        || lower.ends_with("_l")
        || lower.contains("_l_")
        || lower.ends_with(".l")
        || prefixed('l')
        || prefixed('L')
    {
        Side::Left
    } else if lower.contains("right")
        || lower.ends_with("_r")
        || lower.contains("_r_")
        || lower.ends_with(".r")
        || prefixed('r')
        || prefixed('R')
    {
        Side::Right
    } else {
        Side::Centre
    }
}

/// The label of a joint name.
pub fn label_of(name: &str) -> Label {
    // Leaf nodes of glTF rigs repeat their joint's name with `_end`.
    let name = name.strip_suffix("_end").unwrap_or(name);
    let lower = name.to_ascii_lowercase();
    let has = |words: &[&str]| words.iter().any(|w| lower.contains(w));
    let limb = has(&["leg", "shoulder", "foot"]);
    let part = if has(&["tail"]) {
        Part::Tail
    } else if has(&["head", "neck", "eye", "jaw", "skull"]) || lower.starts_with("ear") {
        Part::Head
    } else if limb && lower.starts_with("front") {
        // Quaternius quadrupeds: FrontLeg, FrontShoulder... are front legs, labelled
        // arms like the MANN dog's Arm chains.
        Part::Arm
    } else if limb && lower.starts_with("back") {
        Part::Leg
    } else if has(&[
        "shoulder", "arm", "hand", "collar", "shldr", "elbow", "wrist", "finger", "thumb", "index",
        "mid", "ring", "pinky", "clavicle", "fist",
    ]) {
        Part::Arm
    } else if has(&[
        "upleg", "leg", "thigh", "shin", "foot", "toe", "knee", "ankle", "buttock", "calf",
        "hipjoint",
    ]) {
        Part::Leg
    } else {
        Part::Spine
    };
    let side = if matches!(part, Part::Arm | Part::Leg) {
        side_of(name)
    } else {
        Side::Centre
    };
    Label { part, side }
}

/// Joints whose part the naming rules get wrong on one rig, by name: `(rig file name,
/// joint, part)`. On the Quaternius cow and rat `Back` is the root of the tail alone and
/// `Shoulders` the front of the body, from which the neck grows (the legs hang from
/// `Body`).
pub const OVERRIDES: &[(&str, &str, Part)] = &[
    ("quaternius_farm_cow.glb", "Back", Part::Tail),
    ("quaternius_rat.glb", "Back", Part::Tail),
    ("quaternius_farm_cow.glb", "Shoulders", Part::Spine),
    ("quaternius_rat.glb", "Shoulders", Part::Spine),
];

/// `label_of` with the overrides of rig `file` (a file name).
pub fn label_on_rig(file: &str, name: &str) -> Label {
    match OVERRIDES.iter().find(|(f, j, _)| *f == file && *j == name) {
        Some(&(_, _, part)) => Label {
            part,
            side: Side::Centre,
        },
        None => label_of(name),
    }
}

/// The label of every marker of a character (a marker takes its label joint's label).
pub fn marker_labels(character: &Character) -> Vec<Label> {
    marker_labels_on_rig(character, "")
}

/// `marker_labels` with the overrides of rig `file` (a file name).
pub fn marker_labels_on_rig(character: &Character, file: &str) -> Vec<Label> {
    (0..character.markers.len())
        .map(|m| {
            let j = character.markers.label_joint(&character.skeleton, m);
            label_on_rig(file, &character.skeleton.joints[j].name)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_the_three_naming_schemes() {
        assert_eq!(
            label_of("UpperLeg_L"),
            Label {
                part: Part::Leg,
                side: Side::Left
            }
        );
        assert_eq!(
            label_of("rShldr"),
            Label {
                part: Part::Arm,
                side: Side::Right
            }
        );
        assert_eq!(
            label_of("LeftForeArm"),
            Label {
                part: Part::Arm,
                side: Side::Left
            }
        );
        assert_eq!(
            label_of("RightUpLeg"),
            Label {
                part: Part::Leg,
                side: Side::Right
            }
        );
        assert_eq!(label_of("Tail1").part, Part::Tail);
        assert_eq!(label_of("Hips").part, Part::Spine);
        assert_eq!(
            label_of("lThumb1"),
            Label {
                part: Part::Arm,
                side: Side::Left
            }
        );
        assert_eq!(label_of("Spine1").part, Part::Spine);
        assert_eq!(
            label_of("FrontLowLeg.R_end"),
            Label {
                part: Part::Arm,
                side: Side::Right
            }
        );
        assert_eq!(
            label_of("BackShoulder.L"),
            Label {
                part: Part::Leg,
                side: Side::Left
            }
        );
        assert_eq!(label_of("Ear2.L").part, Part::Head);
        assert_eq!(label_of("LeftForeArm").part, Part::Arm);
        assert_eq!(
            label_of("LHipJoint"),
            Label {
                part: Part::Leg,
                side: Side::Left
            }
        );
        assert_eq!(label_of("Fist.R").part, Part::Arm);
        assert_eq!(label_of("Back").part, Part::Spine);
        assert_eq!(
            label_on_rig("quaternius_farm_cow.glb", "Back").part,
            Part::Tail
        );
    }
}
