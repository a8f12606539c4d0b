//! Body-part labels from joint names, used only to *score* a correspondence (the
//! correspondence itself never reads names): left/right × arm/leg, spine, head, tail.
//! A dog's Arm chains are its front legs, so front legs are labelled arms.

use crate::core::character::Character;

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
    let lower = name.to_ascii_lowercase();
    let has = |words: &[&str]| words.iter().any(|w| lower.contains(w));
    let part = if has(&["tail"]) {
        Part::Tail
    } else if has(&["head", "neck", "eye", "jaw", "skull"]) {
        Part::Head
    } else if has(&[
        "shoulder", "arm", "hand", "collar", "shldr", "elbow", "wrist", "finger", "thumb", "index",
        "mid", "ring", "pinky", "clavicle",
    ]) {
        Part::Arm
    } else if has(&[
        "upleg", "leg", "thigh", "shin", "foot", "toe", "knee", "ankle", "buttock", "calf",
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

/// The label of every marker of a character (a marker takes its label joint's label).
pub fn marker_labels(character: &Character) -> Vec<Label> {
    (0..character.markers.len())
        .map(|m| {
            let j = character.markers.label_joint(&character.skeleton, m);
            label_of(&character.skeleton.joints[j].name)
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
    }
}
