//! The report's quality section on a real transfer (the README's human → dog case):
//! every measure is judged, and a B' that is wrong in a known way (collapsed to the
//! ground, frozen) is flagged with a warning naming what is off.

mod common;

use motion_analogies::evaluate;
use motion_engine::clip::Clip;
use motion_engine::locomotion::gait::fastest_turns_deg;
use motion_engine::pipeline::{self, PipelineSettings, TransferOutcome, TransferRequest};
use motion_engine::quality::Quality;
use motion_engine::report;
use std::ops::ControlFlow;
use std::path::Path;

/// Bandai normal → old onto `target` (with its example motion) under `settings`.
fn walk_onto(dir: &Path, target: Clip, settings: PipelineSettings) -> TransferOutcome {
    let request = TransferRequest {
        source: evaluate::bandai(dir, "normal").unwrap(),
        source_new: evaluate::bandai(dir, "old").unwrap(),
        target,
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings,
    };
    pipeline::run(&request, |_| ControlFlow::Continue(())).expect("the transfer runs")
}

/// A shared rig (`file` under ../rigs of the mocap folder), on `animation` if given.
fn rig(dir: &Path, file: &str, animation: Option<&str>) -> Clip {
    evaluate::load(
        &dir.join("../rigs").join(file),
        animation.map(str::to_string),
        None,
        None,
    )
    .unwrap_or_else(|e| panic!("{file} reads: {e:#}"))
}

fn dog_transfer() -> Option<TransferOutcome> {
    let dir = common::mocap_dir()?;
    let dog = evaluate::dog_walk(&dir).unwrap();
    Some(walk_onto(&dir, dog, PipelineSettings::default()))
}

fn quality_of(o: &TransferOutcome, clip: &Clip) -> Quality {
    report::build(&o.prepared, &o.result, clip, o.prepared.timings()).quality
}

/// The value of `measure` on `o`'s B' (it must be measured) and the check's message.
fn measured(o: &TransferOutcome, measure: &str) -> (f64, String) {
    let check = judged(&quality_of(o, &o.clip), measure).clone();
    let value = check
        .value
        .unwrap_or_else(|| panic!("the {measure} is not measured: {}", check.message));
    (value, check.message)
}

fn judged<'a>(q: &'a Quality, measure: &str) -> &'a motion_engine::quality::QualityCheck {
    q.checks
        .iter()
        .find(|c| c.measure == measure)
        .unwrap_or_else(|| panic!("no '{measure}' check in {:?}", q.checks))
}

#[test]
fn every_measure_is_judged_and_a_wrong_result_is_flagged() {
    let Some(o) = dog_transfer() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    let q = quality_of(&o, &o.clip);
    for measure in [
        "height", "floor", "ranges", "cadence", "speed", "skate", "turns", "frozen",
    ] {
        let c = judged(&q, measure);
        assert!(
            c.ok.is_some(),
            "'{measure}' could not be judged on the dog: {}",
            c.message
        );
    }
    // The real result keeps its height, its cadence and its speed.
    for measure in ["height", "cadence", "speed"] {
        assert_eq!(
            judged(&q, measure).ok,
            Some(true),
            "{:?}",
            judged(&q, measure)
        );
    }
    // Every warning is a check that is off, and every check that is off warns.
    let off = q.checks.iter().filter(|c| c.ok == Some(false)).count();
    assert_eq!(off, q.warnings.len());

    // Collapsed: the body root sunk to a third of its height.
    let root = o.prepared.target().body_root;
    let mut collapsed = o.clip.clone();
    for pose in &mut collapsed.poses {
        pose.translations[root].y /= 3.0;
    }
    let q = quality_of(&o, &collapsed);
    for measure in ["height", "floor"] {
        let c = judged(&q, measure);
        assert_eq!(
            c.ok,
            Some(false),
            "a collapsed B' passes '{measure}': {c:?}"
        );
        assert!(q.warnings.contains(&c.message));
    }

    // Frozen: every joint held at its first pose while the root travels on.
    let mut frozen = o.clip.clone();
    let first = frozen.poses[0].rotations.clone();
    for pose in &mut frozen.poses {
        pose.rotations.clone_from(&first);
    }
    let q = quality_of(&o, &frozen);
    let c = judged(&q, "frozen");
    assert_eq!(c.ok, Some(false), "a frozen B' passes: {c:?}");
    assert!(c.value.unwrap() >= 4.0, "{c:?}");
}

/// A walk onto a B that idles in place (the UE-style mannequin's default animation:
/// its stance feet sweep at 0.004 h/s): speed(B')/speed(B) would divide by noise, so
/// the report gives no number and says why, and the quality section does not judge it
/// (before: "speed ratio 6.771 is +1182 % from the analogy's"). The README's dog,
/// which walks, keeps its judged ratio (`every_measure_is_judged_…`).
#[test]
fn an_idle_b_gets_no_speed_ratio_and_says_why() {
    let Some(dir) = common::mocap_dir() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    let target = rig(&dir, "humanoid/gdquest_mannequiny_uelike.glb", None);
    let o = walk_onto(&dir, target, PipelineSettings::default());
    let r = report::build(&o.prepared, &o.result, &o.clip, o.prepared.timings());
    let b = r.locomotion.target.as_ref().expect("B is measured");
    assert!(b.in_place, "the mannequin's idle is in place");
    let ratio = &r.locomotion.speed_ratio;
    assert_eq!(ratio.value, None, "a speed ratio over an idle: {ratio:?}");
    let reason = ratio.reason.as_deref().unwrap_or_default();
    assert!(reason.contains("B does not walk"), "{reason}");
    let speed = judged(&r.quality, "speed");
    assert_eq!(speed.ok, None, "{}", speed.message);
    assert!(
        !r.quality.warnings.iter().any(|w| w.contains("speed ratio")),
        "{:?}",
        r.quality.warnings
    );
}

/// Planting keeps what the legs move above the floor, not only the planted foot: on
/// the Mixamo rig with fingers (its Walk) a right toe sank 0.114 h below the floor and
/// on the bird (its Walk) a toe 0.152 h, because the leg IK pinned the ankle and let the
/// toes turn through the ground. The IK now lifts every marker of the leg that is under
/// the floor (measured after: 0.040 h and 0.042 h, the rest of the table unchanged;
/// docs/measurements.md).
#[test]
fn planted_legs_keep_their_toes_out_of_the_floor() {
    let Some(dir) = common::mocap_dir() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    for (file, before) in [
        ("humanoid/mixamo_ybot_fingers.glb", 0.114),
        ("bird/m2m_bird_walk.glb", 0.152),
    ] {
        let o = walk_onto(
            &dir,
            rig(&dir, file, Some("Walk")),
            PipelineSettings::default(),
        );
        let (depth, message) = measured(&o, "floor");
        assert!(
            depth < 0.5 * before,
            "{file}: sinks {depth:.3} h (before the fix {before} h): {message}"
        );
    }
}

/// A foot marked at its toe's tip is planted through its hip and knee, and its ankle
/// and toe turn no faster than B's own. The leg IK took each leg's last three joints by
/// count, which on the Mixamo rig (an end joint past the toe) left out hip and knee: it
/// reached through ankle and toe, turned 'mixamorig:RightFoot' 115° in one frame (B:
/// 16°) and left the feet sliding 0.32 h/s. On Xia (CMU-style, its foot at the toe
/// joint) it turned 'RightFoot' 47° (B: 10°).
#[test]
fn a_foot_plants_through_its_hip_and_does_not_flip() {
    let Some(dir) = common::mocap_dir() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    for (file, animation, prefix, skate_before) in [
        (
            "humanoid/mixamo_ybot_fingers.glb",
            Some("Walk"),
            "mixamorig:",
            0.324,
        ),
        ("humanoid/xia_normal_walk.bvh", None, "", 0.023),
    ] {
        let o = walk_onto(
            &dir,
            rig(&dir, file, animation),
            PipelineSettings::default(),
        );
        let b = o.prepared.target_clip();
        let (fast_b, fast_b2) = (fastest_turns_deg(b), fastest_turns_deg(&o.clip));
        for side in ["Left", "Right"] {
            for part in ["Foot", "ToeBase"] {
                let name = format!("{prefix}{side}{part}");
                let j = b
                    .skeleton
                    .find(&name)
                    .unwrap_or_else(|| panic!("{file}: {name}"));
                eprintln!(
                    "{file} {name}: B' {:.1}° in a frame, B {:.1}°",
                    fast_b2[j], fast_b[j]
                );
                assert!(
                    fast_b2[j] <= 1.2 * fast_b[j] + 5.0,
                    "{file}: '{name}' turns {:.1}° in a frame (B: {:.1}°)",
                    fast_b2[j],
                    fast_b[j]
                );
            }
        }
        let (value, message) = measured(&o, "skate");
        eprintln!("{file}: skate {value:.3} h/s (before {skate_before})");
        assert!(
            value <= 1.1 * skate_before,
            "{file}: feet slide {value:.3} h/s (before the fix {skate_before}): {message}"
        );
    }
}

/// On a single-cycle game loop each foot shows one contact; the clearance of its swing
/// (split by the seam) was not measured, so the planting IK kept that foot on the
/// ground through its swing, and the slide measure counted it: the casual man's feet
/// slid 0.83 h/s, the bird's 0.93, the husky's 0.63.
#[test]
fn a_loops_feet_lift_in_their_swings() {
    let Some(dir) = common::mocap_dir() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    for (file, before) in [
        ("humanoid/quaternius_casual_male.glb", 0.828),
        ("bird/m2m_bird_walk.glb", 0.929),
    ] {
        let o = walk_onto(
            &dir,
            rig(&dir, file, Some("Walk")),
            PipelineSettings::default(),
        );
        let (value, message) = measured(&o, "skate");
        assert!(
            value < 0.5 * before,
            "{file}: feet slide {value:.3} h/s (before the fix {before}): {message}"
        );
    }
}

/// The joints no A marker drives play B's own motion in B': the MANN dog's tail (Tail,
/// Tail1) was held at B's mean pose and flagged "frozen in B'"; now it wags as B's
/// does, at B''s stride. The reference settings keep ALGORITHM.md's behaviour (the
/// solve's mean pose), and the check still flags it there.
#[test]
fn joints_no_marker_drives_play_bs_own_motion() {
    let Some(dir) = common::mocap_dir() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    let dog = evaluate::dog_walk(&dir).unwrap();
    let o = walk_onto(&dir, dog.clone(), PipelineSettings::default());
    let frozen = judged(&quality_of(&o, &o.clip), "frozen").clone();
    assert_eq!(frozen.ok, Some(true), "{}", frozen.message);
    let reference_undriven = PipelineSettings {
        unseen_from_b: false,
        ..PipelineSettings::default()
    };
    let held = walk_onto(&dir, dog, reference_undriven);
    let frozen = judged(&quality_of(&held, &held.clip), "frozen").clone();
    assert_eq!(frozen.ok, Some(false), "{}", frozen.message);
    assert!(frozen.message.contains("Tail"), "{}", frozen.message);
}

/// A bone outside the body that moves in B and follows no body joint plays B's own
/// local motion in B', at B''s stride, as the undriven DOFs do: the rat's front paws
/// (skinned bones under the armature root, each on an IK control) follow no body joint
/// closely enough to be carried, and stood where B's first frame puts them (the
/// independent judge, `tools/judge_bprime.py`, listed them as frozen). The reference
/// settings keep them held, and the frozen check still says so there.
#[test]
fn a_bone_no_body_joint_carries_plays_bs_own_motion() {
    let Some(dir) = common::mocap_dir() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    let rat = rig(&dir, "quadruped/quaternius_rat.glb", Some("Rat_Walk"));
    let o = walk_onto(&dir, rat.clone(), PipelineSettings::default());
    let frozen = judged(&quality_of(&o, &o.clip), "frozen").clone();
    assert_eq!(frozen.ok, Some(true), "{}", frozen.message);
    turn_at_least_half_as_far(&rat, &o.clip, &["FrontFoot.R", "FrontFoot.L"]);
    let reference_undriven = PipelineSettings {
        unseen_from_b: false,
        ..PipelineSettings::default()
    };
    let held = walk_onto(&dir, rat, reference_undriven);
    let frozen = judged(&quality_of(&held, &held.clip), "frozen").clone();
    assert_eq!(frozen.ok, Some(false), "{}", frozen.message);
    assert!(frozen.message.contains("FrontFoot"), "{}", frozen.message);
}

/// A joint whose turn moves no marker plays B's own motion in B', as the undriven DOFs
/// do: the Xia actor's toes end in BVH end sites of length 0, so their markers sit at
/// the toe joints and the toes' own turns move none. They were counted as seen, and
/// the solve, with nothing to fit, held them still ("frozen in B'").
#[test]
fn a_joint_whose_turn_moves_no_marker_plays_bs_own_motion() {
    let Some(dir) = common::mocap_dir() else {
        common::missing("the shared mocap", "../shared/data");
        return;
    };
    let xia = rig(&dir, "humanoid/xia_normal_walk.bvh", None);
    let o = walk_onto(&dir, xia.clone(), PipelineSettings::default());
    let frozen = judged(&quality_of(&o, &o.clip), "frozen").clone();
    assert_eq!(frozen.ok, Some(true), "{}", frozen.message);
    turn_at_least_half_as_far(&xia, &o.clip, &["LeftToeBase", "RightToeBase"]);
}

/// Each of `joints` turns in `b_prime` at least half as far from its first frame as in
/// `b` (degrees, largest over the clip): it moves as B's does, not held.
fn turn_at_least_half_as_far(b: &Clip, b_prime: &Clip, joints: &[&str]) {
    for name in joints {
        let j = b
            .skeleton
            .find(name)
            .unwrap_or_else(|| panic!("B has {name}"));
        let turn = |c: &Clip| {
            c.poses
                .iter()
                .map(|p| p.rotations[j].angle_between(c.poses[0].rotations[j]))
                .fold(0.0, f64::max)
                .to_degrees()
        };
        let (in_b, in_bp) = (turn(b), turn(b_prime));
        assert!(
            in_bp > 0.5 * in_b,
            "{name} turns {in_bp:.1}° in B' and {in_b:.1}° in B"
        );
    }
}
