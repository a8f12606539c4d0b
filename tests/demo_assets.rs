//! The generated demo assets (`crates/motion-engine/src/demo_assets`): the files in `assets/` are what
//! the generator makes now, they parse, and the motion is physically plausible: feet
//! on the floor and planted while down, the right heights, speeds and sides.
//!
//! `cargo test --test demo_assets -- --ignored` rewrites `assets/` (test
//! `regenerate_assets`).

use motion_engine::clip::Clip;
use motion_engine::demo_assets;
use motion_engine::export::bvh::to_bvh_string;
use motion_engine::import::bvh;
use motion_engine::skeleton::Channel;
use std::path::PathBuf;

fn assets_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets")
}

fn load(file: &str) -> Clip {
    let path = assets_dir().join(file);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bvh::parse(&bytes, file).unwrap_or_else(|e| panic!("{e}"))
}

/// Heights, in cm, of one joint over the clip.
fn heights(clip: &Clip, joint: &str) -> Vec<f64> {
    let j = clip
        .skeleton
        .find(joint)
        .unwrap_or_else(|| panic!("no joint {joint}"));
    clip.world_positions().iter().map(|p| p[j].y).collect()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

fn min(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::MAX, f64::min)
}

fn max(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::MIN, f64::max)
}

/// Mean root ground speed in cm/s, from the first to the last frame.
fn root_speed(clip: &Clip) -> f64 {
    let p = clip.world_positions();
    let (a, b) = (p[0][0], p[p.len() - 1][0]);
    ((b.x - a.x).powi(2) + (b.z - a.z).powi(2)).sqrt() / clip.duration_secs()
}

/// Mean horizontal speed (cm/s) of a joint over the frames where it is below 3 cm.
fn planted_speed(clip: &Clip, joint: &str) -> f64 {
    let j = clip.skeleton.find(joint).unwrap();
    let p = clip.world_positions();
    let speeds: Vec<f64> = p
        .windows(2)
        .filter(|w| w[0][j].y < 3.0)
        .map(|w| {
            let d = w[1][j] - w[0][j];
            (d.x * d.x + d.z * d.z).sqrt() * clip.fps
        })
        .collect();
    assert!(
        !speeds.is_empty(),
        "{joint} never goes below 3 cm in {}",
        clip.name
    );
    mean(&speeds)
}

/// Checks every walk shares: feet reach the floor and never sink through it, stance
/// feet stay put, travel is along +Z at `speed` (cm/s, ±15 %), left is +X.
fn check_walk(clip: &Clip, feet: &[&str], speed: f64) {
    for foot in feet {
        let h = heights(clip, foot);
        assert!(
            min(&h) < 3.0,
            "{}: {foot} never comes lower than {:.2} cm",
            clip.name,
            min(&h)
        );
        assert!(
            min(&h) > -1.0,
            "{}: {foot} sinks to {:.2} cm",
            clip.name,
            min(&h)
        );
    }
    let v = root_speed(clip);
    assert!(
        (v - speed).abs() < 0.15 * speed,
        "{}: root speed {v:.1} cm/s, expected about {speed}",
        clip.name
    );
    let p = clip.world_positions();
    let (first, last) = (p[0][0], p[p.len() - 1][0]);
    assert!(
        last.z - first.z > 150.0,
        "{} travels {:.0} cm along +Z",
        clip.name,
        last.z - first.z
    );
    assert!(
        (last.x - first.x).abs() < 5.0,
        "{} drifts sideways",
        clip.name
    );
    for foot in feet {
        let skate = planted_speed(clip, foot);
        assert!(
            skate < 0.3 * v,
            "{}: {foot} skates at {skate:.1} cm/s while down (root {v:.1})",
            clip.name
        );
        eprintln!("{}: {foot} moves at {skate:.2} cm/s while down", clip.name);
    }
    for foot in feet.iter().filter(|f| f.starts_with("Left")) {
        let left = clip.skeleton.find(foot).unwrap();
        let right = clip.skeleton.find(&foot.replace("Left", "Right")).unwrap();
        assert!(
            p.iter().all(|f| f[left].x > f[right].x),
            "{}: {foot} crosses to the right",
            clip.name
        );
        assert!(mean(&p.iter().map(|f| f[left].x - f[0].x).collect::<Vec<_>>()) > 2.0);
    }
}

/// Every clip repeats itself one cycle later, one stride further on: it loops.
fn check_period(clip: &Clip, frames_per_cycle: usize) {
    let p = &clip.poses;
    for k in 0..p.len() - frames_per_cycle {
        for (a, b) in p[k]
            .rotations
            .iter()
            .zip(&p[k + frames_per_cycle].rotations)
        {
            assert!(
                a.dot(*b).abs() > 1.0 - 1e-9,
                "{} frame {k} differs from one cycle later",
                clip.name
            );
        }
    }
}

#[test]
#[ignore = "rewrites assets/; run on purpose after changing the generator"]
fn regenerate_assets() {
    let written = demo_assets::write_assets(&assets_dir()).unwrap();
    for path in written {
        eprintln!("wrote {}", path.display());
    }
}

/// Same tokens; numbers equal to the last printed digit (1e-5 allows a libm that
/// rounds differently in the last place).
fn same_bvh_text(a: &str, b: &str) -> Result<(), String> {
    if a == b {
        return Ok(());
    }
    let (ta, tb): (Vec<&str>, Vec<&str>) = (
        a.split_whitespace().collect(),
        b.split_whitespace().collect(),
    );
    if ta.len() != tb.len() {
        return Err(format!("{} tokens against {}", ta.len(), tb.len()));
    }
    for (k, (x, y)) in ta.iter().zip(&tb).enumerate() {
        let close = match (x.parse::<f64>(), y.parse::<f64>()) {
            (Ok(u), Ok(v)) => (u - v).abs() <= 1e-5,
            _ => x == y,
        };
        if !close {
            return Err(format!("token {k}: '{x}' against '{y}'"));
        }
    }
    Ok(())
}

#[test]
fn committed_assets_are_what_the_generator_makes() {
    for (file, clip) in demo_assets::asset_clips() {
        let path = assets_dir().join(file);
        let committed =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if let Err(why) = same_bvh_text(&committed, &to_bvh_string(&clip)) {
            panic!("{file} differs from the generator ({why}); run `cargo test --test demo_assets -- --ignored`");
        }
    }
    let mut on_disk: Vec<String> = std::fs::read_dir(assets_dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".bvh"))
        .collect();
    on_disk.sort();
    let mut made: Vec<String> = demo_assets::asset_clips()
        .iter()
        .map(|(f, _)| f.to_string())
        .collect();
    made.sort();
    assert_eq!(
        on_disk, made,
        "assets/ holds BVH files the generator does not make"
    );
}

#[test]
fn write_assets_writes_every_file_and_leaves_no_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let written = demo_assets::write_assets(dir.path()).unwrap();
    assert_eq!(written.len(), demo_assets::asset_clips().len());
    for path in &written {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let fresh = std::fs::read_to_string(path).unwrap();
        let committed = std::fs::read_to_string(assets_dir().join(&name)).unwrap();
        same_bvh_text(&committed, &fresh).unwrap_or_else(|why| panic!("{name}: {why}"));
    }
    let files = std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(files, written.len(), "stray files beside the assets");
}

#[test]
fn assets_parse_into_the_characters_with_their_dof_counts() {
    // (file, skeleton, DOFs, the paper's count for that character)
    let expected = [
        ("human_walk.bvh", demo_assets::human(), 42, 42),
        ("human_march.bvh", demo_assets::human(), 42, 42),
        ("human_sneaky.bvh", demo_assets::human(), 42, 42),
        ("child_walk.bvh", demo_assets::child(), 35, 35),
        ("dog_walk.bvh", demo_assets::dog(), 78, 81),
        ("dog_crouch.bvh", demo_assets::dog(), 78, 81),
        ("spider.bvh", demo_assets::spider(), 84, 48),
    ];
    for (file, skeleton, dofs, paper) in expected {
        let clip = load(file);
        assert_eq!(clip.skeleton, skeleton, "{file}");
        let rotations = clip.skeleton.joints.iter().flat_map(|j| &j.channels);
        let rotations = rotations
            .filter(|c| matches!(c, Channel::Rotation(_)))
            .count();
        assert_eq!(
            rotations + 3,
            dofs,
            "{file} (the paper's character has {paper})"
        );
        assert_eq!(demo_assets::dof_count(&clip.skeleton), dofs);
        assert_eq!(clip.fps, 30.0);
        let end_sites = clip
            .skeleton
            .joints
            .iter()
            .filter(|j| j.end_site)
            .collect::<Vec<_>>();
        assert!(end_sites
            .iter()
            .all(|j| j.offset.length() > 1.0 && j.name.ends_with(".end")));
    }
    for file in [
        "human_walk.bvh",
        "human_march.bvh",
        "human_sneaky.bvh",
        "child_walk.bvh",
        "dog_walk.bvh",
    ] {
        let clip = load(file);
        assert!(
            clip.duration_secs() >= 4.0,
            "{file} lasts {:.2} s",
            clip.duration_secs()
        );
    }
}

#[test]
fn the_human_walks_at_1_3_m_per_s_with_planted_feet_and_hips_near_95_cm() {
    let walk = load("human_walk.bvh");
    check_walk(&walk, &["LeftToe.end", "RightToe.end"], 130.0);
    check_period(&walk, 30);
    let hips = mean(&heights(&walk, "Hips"));
    assert!((90.0..98.0).contains(&hips), "hips at {hips:.1} cm");
    // The arms swing against the legs: the left hand is ahead when the right foot is.
    let p = walk.world_positions();
    let j = |n: &str| walk.skeleton.find(n).unwrap();
    let (lh, rh, lf, rf) = (j("LeftHand"), j("RightHand"), j("LeftFoot"), j("RightFoot"));
    let agree = p
        .iter()
        .filter(|f| (f[lh].z - f[rh].z) * (f[rf].z - f[lf].z) > 0.0)
        .count();
    assert!(
        agree as f64 > 0.8 * p.len() as f64,
        "arms swing with the legs in {agree} of {} frames",
        p.len()
    );
}

#[test]
fn the_march_lifts_the_knees_higher_and_the_sneak_crouches() {
    let walk = load("human_walk.bvh");
    let march = load("human_march.bvh");
    let sneaky = load("human_sneaky.bvh");
    check_walk(&march, &["LeftToe.end", "RightToe.end"], 100.0);
    check_walk(&sneaky, &["LeftToe.end", "RightToe.end"], 37.5);
    check_period(&march, 36);
    check_period(&sneaky, 48);
    let knee = |c: &Clip| max(&heights(c, "LeftLeg")) - mean(&heights(c, "Hips"));
    assert!(
        knee(&march) > knee(&walk) + 10.0,
        "march knee {:.1}, walk {:.1}",
        knee(&march),
        knee(&walk)
    );
    let hips = |c: &Clip| mean(&heights(c, "Hips"));
    assert!(
        hips(&sneaky) < hips(&walk) - 8.0,
        "sneaky hips {:.1}, walk {:.1}",
        hips(&sneaky),
        hips(&walk)
    );
    // Hands up in front of the chest.
    let hand = |c: &Clip| mean(&heights(c, "LeftHand"));
    assert!(hand(&sneaky) > hand(&walk) + 10.0);
}

#[test]
fn the_child_is_smaller_and_steps_faster() {
    let child = load("child_walk.bvh");
    check_walk(&child, &["LeftFoot.end", "RightFoot.end"], 90.0);
    check_period(&child, 24);
    let hips = mean(&heights(&child, "Hips"));
    assert!((55.0..63.0).contains(&hips), "child hips at {hips:.1} cm");
    let skeleton = demo_assets::child();
    let rest = skeleton.world_transforms(&skeleton.rest_pose());
    let y = |n: &str| rest[skeleton.find(n).unwrap()].position.y;
    // Legs are about half the height (the adult's are 0.56 of it), the head a sixth.
    let height = y("Head.end");
    assert!(y("LeftUpLeg") / height < 0.52 && (y("Head.end") - y("Head")) / height > 0.15);
}

#[test]
fn the_dog_walks_on_four_planted_paws_in_lateral_sequence() {
    let dog = load("dog_walk.bvh");
    let paws = [
        "LeftToe.end",
        "LeftHand.end",
        "RightToe.end",
        "RightHand.end",
    ];
    check_walk(&dog, &paws, 83.3);
    check_period(&dog, 18);
    let hips = mean(&heights(&dog, "Hips"));
    assert!((40.0..48.0).contains(&hips), "dog hips at {hips:.1} cm");
    let p = dog.world_positions();
    let (hips_j, head) = (
        dog.skeleton.find("Hips").unwrap(),
        dog.skeleton.find("Head").unwrap(),
    );
    assert!(
        p.iter().all(|f| f[head].z > f[hips_j].z + 30.0),
        "the head leads along +Z"
    );
    // Mean stance phase of each paw: left hind, left fore, right hind, right fore a
    // quarter cycle (18 frames) apart.
    let stance_phase = |paw: &str| {
        let h = heights(&dog, paw);
        let (mut s, mut c) = (0.0, 0.0);
        for (k, y) in h.iter().enumerate() {
            if *y < 1.0 {
                let a = 2.0 * std::f64::consts::PI * k as f64 / 18.0;
                (s, c) = (s + a.sin(), c + a.cos());
            }
        }
        f64::atan2(s, c) / (2.0 * std::f64::consts::PI)
    };
    let phases: Vec<f64> = paws.iter().map(|p| stance_phase(p)).collect();
    for k in 0..4 {
        let gap = (phases[(k + 1) % 4] - phases[k]).rem_euclid(1.0);
        assert!((gap - 0.25).abs() < 0.05, "stance phases {phases:?}");
    }
}

#[test]
fn the_crouch_lowers_the_dog_on_bent_legs_with_paws_down() {
    let crouch = load("dog_crouch.bvh");
    assert_eq!(crouch.frame_count(), 1);
    let pose = demo_assets::dog_crouch_pose();
    assert_eq!(pose.rotations.len(), crouch.skeleton.len());
    let w = crouch.world_transforms(0);
    let rest = crouch
        .skeleton
        .world_transforms(&crouch.skeleton.rest_pose());
    let j = |n: &str| crouch.skeleton.find(n).unwrap();
    assert!(w[j("Hips")].position.y < rest[j("Hips")].position.y - 10.0);
    assert!(w[j("Head")].position.y < rest[j("Head")].position.y - 15.0);
    for paw in [
        "LeftToe.end",
        "LeftHand.end",
        "RightToe.end",
        "RightHand.end",
    ] {
        assert!(
            w[j(paw)].position.y.abs() < 1.0,
            "{paw} at {:.2} cm",
            w[j(paw)].position.y
        );
    }
    let from_code = crouch.skeleton.world_transforms(&pose);
    for (a, b) in w.iter().zip(&from_code) {
        assert!((a.position - b.position).length() < 1e-3);
    }
}

#[test]
fn the_spider_stands_on_eight_legs() {
    let spider = load("spider.bvh");
    let w = spider.world_transforms(0);
    for side in ["L", "R"] {
        for k in 1..=4 {
            let tip = &w[spider
                .skeleton
                .find(&format!("Leg{side}{k}Tibia.end"))
                .unwrap()]
            .position;
            assert!(tip.y.abs() < 1e-6);
            assert!(
                if side == "L" {
                    tip.x > 20.0
                } else {
                    tip.x < -20.0
                },
                "leg {side}{k} at {tip:?}"
            );
        }
    }
}
