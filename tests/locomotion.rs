//! Locomotion of B' on the real clips: it travels at the analogy's speed with its feet
//! planted, steps at the analogy's cadence, stays in place when A' does, and its feet
//! are found on glTF rigs without end sites.

mod common;

use motion_analogies::evaluate;
use motion_engine::clip::Clip;
use motion_engine::pipeline::{self, PipelineSettings, TransferOutcome, TransferRequest};
use motion_engine::report::{self, TransferReport};
use std::ops::ControlFlow;
use std::path::Path;

fn transfer(dir: &Path, style: &str, target: Clip, settings: PipelineSettings) -> TransferOutcome {
    let request = TransferRequest {
        source: evaluate::bandai(dir, "normal").unwrap(),
        source_new: evaluate::bandai(dir, style).unwrap(),
        target,
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings,
    };
    pipeline::run(&request, |_| ControlFlow::Continue(())).expect("the transfer runs")
}

fn report_of(o: &TransferOutcome) -> TransferReport {
    report::build(&o.prepared, &o.result, &o.clip, o.prepared.timings())
}

fn value(m: &motion_engine::locomotion::gait::Measure, what: &str) -> f64 {
    m.value
        .unwrap_or_else(|| panic!("{what} is null: {:?}", m.reason))
}

/// Horizontal distance the body root covers over the clip, in file units.
fn root_travel(clip: &Clip, root: usize) -> f64 {
    let first = clip.world_transforms(0)[root].position;
    let last = clip.world_transforms(clip.frame_count() - 1)[root].position;
    (last.x - first.x).hypot(last.z - first.z)
}

#[test]
fn human_to_dog_travels_at_the_analogy_speed_and_cadence_with_planted_paws() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    for style in ["old", "proud"] {
        let o = transfer(
            &dir,
            style,
            evaluate::dog_walk(&dir).unwrap(),
            PipelineSettings::default(),
        );
        let r = report_of(&o);
        let l = &r.locomotion;
        let speed = value(&l.speed_ratio, "speed ratio");
        let speed_target = value(&l.speed_ratio_target, "speed ratio target");
        assert!(
            (speed / speed_target - 1.0).abs() < 0.1,
            "{style}: speed(B')/speed(B) {speed:.3}, analogy {speed_target:.3}"
        );
        let cadence = value(&l.cadence_ratio, "cadence ratio");
        let cadence_target = value(&l.cadence_ratio_target, "cadence ratio target");
        assert!(
            (cadence / cadence_target - 1.0).abs() < 0.1,
            "{style}: cadence(B')/cadence(B) {cadence:.3}, analogy {cadence_target:.3}"
        );
        // It really travels: the root covers speed × duration.
        let h = o.prepared.target_scale();
        let expected = value(&l.result.speed_h_per_sec, "speed") * h * o.clip.duration_secs();
        let travelled = root_travel(&o.clip, o.prepared.target().body_root);
        assert!(
            travelled > 0.8 * expected && expected > 0.0,
            "{style}: the dog covers {travelled:.1} of {expected:.1} units"
        );
        // ... on paws that hold: skate within 1.2× the dog's own, not below the floor.
        let skate = r.foot_skate_h_per_sec.mean.expect("paws touch the ground");
        let own = value(
            &l.target.as_ref().unwrap().foot_skate_h_per_sec,
            "the dog's own skate",
        );
        assert!(
            skate <= 1.2 * own,
            "{style}: skate {skate:.3} h/s, the dog's own {own:.3}"
        );
        assert_eq!(r.foot_skate_h_per_sec.feet, 4, "a dog has four paws");
        let lowest = value(&l.result.lowest_foot_h, "lowest paw");
        assert!(lowest >= -0.01, "{style}: a paw sinks to {lowest:.3} h");
    }
}

#[test]
fn the_reference_keeps_the_papers_timing() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let o = transfer(
        &dir,
        "old",
        evaluate::dog_walk(&dir).unwrap(),
        PipelineSettings::reference(),
    );
    let l = report_of(&o).locomotion;
    assert_eq!(l.retiming, "frame-by-frame");
    assert_eq!(l.time_rate, 1.0);
    // Frame by frame, B' takes A''s stride period: far from the analogy's cadence.
    let a2 = value(&l.source_new.period_secs, "A' period");
    let b2 = value(&l.result.period_secs, "B' period");
    assert!((b2 / a2 - 1.0).abs() < 0.1, "A' {a2:.3} s, B' {b2:.3} s");
}

/// A' with its root held at its first ground position: a treadmill walk.
fn in_place(clip: &Clip) -> Clip {
    let mut out = clip.clone();
    let root = (0..clip.skeleton.len())
        .find(|&j| {
            let p0 = clip.poses[0].translations[j];
            clip.poses
                .iter()
                .any(|p| (p.translations[j] - p0).length() > 1e-6)
        })
        .expect("the walk has a moving root");
    let first = clip.poses[0].translations[root];
    for p in &mut out.poses {
        p.translations[root].x = first.x;
        p.translations[root].z = first.z;
    }
    out.name = format!("{} in place", clip.name);
    out
}

#[test]
fn an_in_place_source_gives_an_in_place_target() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let request = TransferRequest {
        source: evaluate::bandai(&dir, "normal").unwrap(),
        source_new: in_place(&evaluate::bandai(&dir, "old").unwrap()),
        target: evaluate::dog_walk(&dir).unwrap(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    let o = pipeline::run(&request, |_| ControlFlow::Continue(())).unwrap();
    let r = report_of(&o);
    let l = &r.locomotion;
    assert!(l.source_new.in_place, "A' is measured as in place");
    assert!(l.in_place, "B' is planned in place");
    let h = o.prepared.target_scale();
    let travelled = root_travel(&o.clip, o.prepared.target().body_root);
    assert!(travelled < 0.05 * h, "B' drifts {travelled:.2} units");
    // In place, the stance feet sweep over a treadmill at the analogy's speed.
    let sweep = value(&l.result.stance_sweep_h_per_sec, "stance sweep");
    let target = value(&l.target.as_ref().unwrap().speed_h_per_sec, "B's speed")
        * value(&l.speed_ratio_target, "speed ratio target");
    assert!(
        sweep > 0.5 * target,
        "the paws sweep at {sweep:.2} h/s, the treadmill runs at {target:.2}"
    );
    // ... and hold to the belt: skate is measured against it, not against the world.
    // The goal is 0.2 h/s; planting in place reaches 0.230 (measured when this check
    // was written), so this bound guards against it getting worse, and the report's
    // quality section warns.
    let skate = r
        .foot_skate_h_per_sec
        .mean
        .expect("skate against the treadmill");
    assert!(skate < 0.25, "the paws stray {skate:.3} h/s from the belt");
}

#[test]
fn a_gltf_target_without_end_sites_has_its_feet_measured() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let fox = motion_engine::import::load_clip(
        &dir.join("quadruped/fox.glb"),
        &motion_engine::import::ImportOptions {
            animation: Some("Walk".into()),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        !fox.skeleton
            .joints
            .iter()
            .any(|j| j.end_site && j.offset.length() > 1e-9),
        "the Fox has no end sites with an offset"
    );
    let o = transfer(&dir, "old", fox, PipelineSettings::default());
    let r = report_of(&o);
    assert!(
        r.foot_skate_h_per_sec.feet_in_contact >= 2,
        "feet measured on the Fox: {:?}",
        r.foot_skate_h_per_sec
    );
    assert!(r.foot_skate_h_per_sec.mean.is_some());
}

/// The horizontal span the body root covers over the clip (file units): how far it
/// gets from its first frame at most.
fn root_span(clip: &Clip, root: usize) -> f64 {
    let first = clip.world_transforms(0)[root].position;
    (0..clip.frame_count())
        .map(|t| {
            let p = clip.world_transforms(t)[root].position;
            (p.x - first.x).hypot(p.z - first.z)
        })
        .fold(0.0, f64::max)
}

#[test]
fn an_in_place_game_loop_gives_an_in_place_b_prime_unless_root_motion_is_asked() {
    use motion_engine::import::{import_clip, ImportOptions};
    use motion_engine::locomotion::RootMotion;
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let options = ImportOptions {
        animation: Some("Walk".into()),
        ..ImportOptions::default()
    };
    let ybot = import_clip(
        &dir.join("../rigs/humanoid/mixamo_ybot_fingers.glb"),
        &options,
    )
    .expect("the Mixamo rig reads")
    .clip;
    for root_motion in [RootMotion::Auto, RootMotion::Travel] {
        let settings = PipelineSettings {
            root_motion,
            ..PipelineSettings::default()
        };
        let o = transfer(&dir, "old", ybot.clone(), settings);
        let r = report_of(&o);
        let l = &r.locomotion;
        let b = l.target.as_ref().expect("B's gait");
        assert!(b.in_place, "the Mixamo walk is an in-place loop");
        let h = o.prepared.target_scale();
        let span = root_span(&o.clip, o.prepared.target().body_root) / h;
        let speed = value(&l.speed_ratio, "speed ratio");
        let target = value(&l.speed_ratio_target, "speed ratio target");
        assert!(
            (speed / target - 1.0).abs() < 0.1,
            "{root_motion:?}: speed(B')/speed(B) {speed:.3}, analogy {target:.3}"
        );
        assert!(l.walking_speed_h_per_sec > 0.3, "{l:?}");
        match root_motion {
            RootMotion::Auto => {
                assert!(l.in_place && l.root_motion == "auto");
                assert!(span < 0.2, "an in-place B' travels {span:.2} h");
                assert!(
                    l.notes.iter().any(|n| n.contains("stays in place")),
                    "{:?}",
                    l.notes
                );
            }
            _ => {
                assert!(!l.in_place && l.root_motion == "travel");
                let expected = l.walking_speed_h_per_sec * o.clip.duration_secs();
                assert!(
                    span > 0.8 * expected,
                    "with root motion B' covers {span:.2} of {expected:.2} h"
                );
            }
        }
    }
}

/// A pose constraint wins over planting for the DOFs it holds, the ankles' turn limit
/// included: a key that bends the demo dog's front paws at one frame mid-walk is in B'
/// as the solve gives it, planted or not. (The limit had held every short-lever DOF to
/// its previous frame's value give or take 5°, a key's DOFs too.)
#[test]
fn a_pose_key_on_the_paws_survives_planting() {
    use motion_engine::constraints::PoseConstraint;
    let mut request = motion_engine::demo::case_request("dog-march").unwrap();
    let frame = 40;
    let skeleton = &request.target.skeleton;
    let paws: Vec<usize> = ["LeftHand", "RightHand"]
        .iter()
        .map(|n| {
            skeleton.find(n).unwrap_or_else(|| {
                let names: Vec<&str> = skeleton.joints.iter().map(|j| j.name.as_str()).collect();
                panic!("no {n} in {names:?}")
            })
        })
        .collect();
    request.constraints = vec![PoseConstraint {
        frame,
        weight: 1.0,
        joints: paws
            .iter()
            .map(|&j| (skeleton.joints[j].name.clone(), vec![70.0, 0.0, 0.0]))
            .collect(),
        root_height_h: None,
    }];
    let o = pipeline::run(&request, |_| ControlFlow::Continue(())).expect("the transfer runs");
    let unplanted = pipeline::synthesize_with(&o.prepared, &o.result.solution, false);
    for &j in &paws {
        let (planted, solved) = (
            o.clip.poses[frame].rotations[j],
            unplanted.poses[frame].rotations[j],
        );
        let apart = planted.angle_between(solved).to_degrees();
        assert!(
            apart < 0.01,
            "'{}' at the key's frame is {apart:.2}° from the solve's pose",
            o.clip.skeleton.joints[j].name
        );
        let before = o.clip.poses[frame - 1].rotations[j];
        eprintln!(
            "'{}': {:.1}° from frame {} to the key",
            o.clip.skeleton.joints[j].name,
            before.angle_between(planted).to_degrees(),
            frame - 1
        );
    }
}

/// The demo's reared dog (a pose key at mid-walk) keeps its paws planted while its
/// ankles turn no faster than the limit: where the limit holds an ankle back, hip and
/// knee reach for the anchor instead. Before, the held-back ankles left the paws
/// sliding 0.181 h/s (0.056 h/s before the limit, and again now).
#[test]
fn the_reared_dogs_paws_hold_while_its_ankles_are_limited() {
    let request = motion_engine::demo::case_request("dog-march-pose").unwrap();
    let o = pipeline::run(&request, |_| ControlFlow::Continue(())).expect("the transfer runs");
    let r = report_of(&o);
    let skate = r.foot_skate_h_per_sec.mean.expect("paws touch the ground");
    eprintln!("dog-march-pose: skate {skate:.3} h/s");
    assert_eq!(r.foot_skate_h_per_sec.feet, 4, "a dog has four paws");
    assert!(skate < 0.1, "the reared dog's paws slide {skate:.3} h/s");
}

/// A paw on an IK control lifts in B''s swings as high as it does in B: the Quaternius
/// T-rex's feet are bones under the armature root, and its legs are marked at a tip
/// fixed to the shin. In B the paw folds under the shin as it swings back, so the tip
/// rose 0.76 h where the paw rose 0.31 h, and B', lifting the tip as high, kicked the
/// left paw up 0.95 h (3.3× B's) and turned it 40° in a frame.
#[test]
fn a_paw_on_a_control_lifts_as_high_as_in_b() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let trex = shared_rig(&dir, "bird/quaternius_trex.glb", "Armature|TRex_Walk");
    let o = transfer(&dir, "old", trex.clone(), PipelineSettings::default());
    let lift = |c: &Clip, j: usize| {
        let y: Vec<f64> = (0..c.frame_count())
            .map(|t| c.world_transforms(t)[j].position.y)
            .collect();
        y.iter().copied().fold(f64::MIN, f64::max) - y.iter().copied().fold(f64::MAX, f64::min)
    };
    for paw in ["BackFoot.L", "BackFoot.R"] {
        let j = trex.skeleton.find(paw).expect("the T-rex has its paws");
        let (in_b, in_bp) = (lift(&trex, j), lift(&o.clip, j));
        assert!(
            in_bp < 1.6 * in_b,
            "{paw} lifts {in_bp:.2} units in B', {in_b:.2} in B"
        );
    }
}

/// A single-cycle game loop whose last key misses its first is re-timed as a loop is:
/// the M2M horse's Walk (0.93 s) ends 30 % of its range from where it starts, so it
/// had no stride period, B' stepped at A''s timing (the judge: cadence 0.822 where the
/// analogy asks 0.917) and its tail stood frozen. Its own motion is read forth and
/// back, so the miss does not pop.
#[test]
fn a_loop_whose_end_misses_its_start_is_retimed() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let horse = shared_rig(&dir, "quadruped/m2m_horse_trot.glb", "Walk");
    let o = transfer(&dir, "old", horse, PipelineSettings::default());
    let r = report_of(&o);
    let l = &r.locomotion;
    let b = l.target.as_ref().expect("B has its example");
    assert!(
        !b.looped && b.seam_share.is_some_and(|s| s > 0.2),
        "{:?}",
        b.seam_share
    );
    let cadence = value(&l.cadence_ratio, "cadence ratio");
    let target = value(&l.cadence_ratio_target, "cadence ratio target");
    assert!(
        (cadence / target - 1.0).abs() < 0.05,
        "cadence ratio {cadence:.3}, the analogy's {target:.3}"
    );
    let frozen = r
        .quality
        .checks
        .iter()
        .find(|c| c.measure == "frozen")
        .expect("a frozen check");
    assert_eq!(frozen.ok, Some(true), "{}", frozen.message);
}

/// A shared rig (`file` under ../rigs of the mocap folder) on its `animation`.
fn shared_rig(dir: &Path, file: &str, animation: &str) -> Clip {
    use motion_engine::import::{import_clip, ImportOptions};
    let options = ImportOptions {
        animation: Some(animation.into()),
        ..ImportOptions::default()
    };
    import_clip(&dir.join("../rigs").join(file), &options)
        .unwrap_or_else(|e| panic!("{file} reads: {e:#}"))
        .clip
}
