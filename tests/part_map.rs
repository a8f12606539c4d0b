//! The body-part map: `correspond` prints it as a table with confidence, the report
//! carries it, and a hand-made `--part-map` overrides a chain (a one-line fix of a
//! wrong guess); a map naming what the rig lacks is an error.

mod common;

use motion_engine::character::Character;
use motion_engine::correspondence::parts::{Chain, PartOverride};
use motion_engine::correspondence::structure::BodyStructure;
use motion_engine::correspondence::CorrespondenceSettings;
use motion_engine::import::{import_clip, ImportOptions};
use motion_engine::pipeline::{self, DEFAULT_FPS};

fn characters() -> Option<(
    Character,
    motion_engine::character::ClipAnalysis,
    Character,
    motion_engine::character::ClipAnalysis,
)> {
    let dir = common::mocap_dir()?;
    let human = motion_analogies::evaluate::bandai(&dir, "normal").unwrap();
    let ybot = import_clip(
        &dir.join("../rigs/humanoid/mixamo_ybot_fingers.glb"),
        &ImportOptions {
            animation: Some("Walk".into()),
            ..ImportOptions::default()
        },
    )
    .unwrap()
    .clip;
    let (a, aa) = Character::from_example(&human, DEFAULT_FPS).unwrap();
    let (b, ba) = Character::from_example(&ybot, DEFAULT_FPS).unwrap();
    Some((a, aa, b, ba))
}

#[test]
fn a_hand_made_part_map_swaps_a_limbs_side_and_a_wrong_name_is_an_error() {
    let Some((a, aa, b, ba)) = characters() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    let settings = CorrespondenceSettings::default();
    let c = pipeline::correspond(&a, &aa, &b, Some(&ba), &[], &settings).unwrap();
    let map = pipeline::body_part_map(&a, &aa, &b, Some(&ba), &c, &settings);
    let arm = map
        .iter()
        .find(|p| p.target_joints.contains("RightShoulder"))
        .expect("the Mixamo rig's right arm is a chain");
    assert_eq!(arm.source.as_deref(), Some(arm.target.as_str()), "{map:?}");
    assert!(arm.confidence > 0.6 && arm.markers_matched > 0, "{arm:?}");
    assert!(map.iter().all(|p| (0.0..=1.0).contains(&p.confidence)));

    // One line: B's right arm follows A's left one.
    let (sa, sb) = (
        BodyStructure::new(&a, &aa.markers),
        BodyStructure::new(&b, &ba.markers),
    );
    let swapped = Chain::parse(&arm.target)
        .map(|c| match c {
            Chain::Limb { pair, side } => Chain::Limb { pair, side: -side },
            c => c,
        })
        .unwrap();
    let by_hand = CorrespondenceSettings {
        part_map: vec![PartOverride {
            target: "mixamorig:RightForeArm".into(),
            source: Some(swapped.id()),
        }],
        ..CorrespondenceSettings::default()
    };
    let c2 = pipeline::correspond(&a, &aa, &b, Some(&ba), &[], &by_hand).unwrap();
    let arm_chain = Chain::parse(&arm.target).unwrap();
    let on_arm: Vec<_> = c2
        .matches
        .iter()
        .filter(|m| Chain::of(sb.marker_parts[m.target_marker]) == arm_chain)
        .collect();
    assert!(!on_arm.is_empty());
    for m in on_arm {
        assert_eq!(
            Chain::of(sa.marker_parts[m.source_marker]),
            swapped,
            "{} follows {}",
            b.markers.markers[m.target_marker].name,
            a.markers.markers[m.source_marker].name
        );
    }
    let map2 = pipeline::body_part_map(&a, &aa, &b, Some(&ba), &c2, &by_hand);
    let arm2 = map2.iter().find(|p| p.target == arm.target).unwrap();
    assert!(arm2.manual && arm2.source == Some(swapped.id()), "{arm2:?}");
    // The other chains keep the automatic map.
    assert_eq!(
        map.iter()
            .filter(|p| p.target != arm.target)
            .collect::<Vec<_>>(),
        map2.iter()
            .filter(|p| p.target != arm.target)
            .collect::<Vec<_>>()
    );

    // Unassigning a chain leaves its markers unmatched.
    let none = CorrespondenceSettings {
        part_map: vec![PartOverride {
            target: arm.target.clone(),
            source: None,
        }],
        ..CorrespondenceSettings::default()
    };
    let c3 = pipeline::correspond(&a, &aa, &b, Some(&ba), &[], &none).unwrap();
    assert!(c3
        .matches
        .iter()
        .all(|m| Chain::of(sb.marker_parts[m.target_marker]) != arm_chain));

    // A name the rig lacks is an error naming what it has.
    for (target, source) in [("Tentacle", "spine"), ("spine", "limb7.L")] {
        let bad = CorrespondenceSettings {
            part_map: vec![PartOverride {
                target: target.into(),
                source: Some(source.into()),
            }],
            ..CorrespondenceSettings::default()
        };
        let e = pipeline::correspond(&a, &aa, &b, Some(&ba), &[], &bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("part map entry 0") && e.contains("limb0.R"),
            "{e}"
        );
    }
}
