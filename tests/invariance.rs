//! Invariance on generated variants (issue 20 §8): the same character and motion as
//! another tool would have written it (joints renamed, an extra root, IK controls, bone
//! rolls, another rest pose, centimetres, Z-up) must get the same body root, body parts,
//! sides and B'; a loop cut from a take, and a take made of a loop played three times,
//! the same parts and a cadence within 10 % of the analogy. Variants come from
//! `motion_analogies::evaluate::variants`, of every rig's walk in ../shared/data.

mod common;

use motion_analogies::evaluate::variants::{
    parts_of, track_distance_h, variant, variants, world_metres, VariantKind,
};
use motion_engine::clip::Clip;
use motion_engine::import::{load_clip_with_animations, ImportOptions};
use motion_engine::job::Transfer;
use motion_engine::pipeline::{PipelineSettings, TransferRequest};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

/// A rig file's walk (the first animation whose name says walk, else the default).
fn walk_of(path: &Path) -> Clip {
    let (clip, animations) = load_clip_with_animations(path, &ImportOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    match animations
        .iter()
        .find(|a| a.to_ascii_lowercase().contains("walk"))
    {
        Some(walk) if animations.len() > 1 => {
            let options = ImportOptions {
                animation: Some(walk.clone()),
                ..ImportOptions::default()
            };
            load_clip_with_animations(path, &options).unwrap().0
        }
        _ => clip,
    }
}

fn rig_files(mocap: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    common::clip_files(&mocap.join("../rigs"), &mut files);
    files.push(mocap.join("quadruped/dog_mann_D1_007_KAN01_001_walk.bvh"));
    files.push(mocap.join("human/bandai1_walk_normal_001.bvh"));
    files
}

#[test]
fn body_root_parts_and_sides_survive_every_variant() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let files = rig_files(&mocap);
    assert!(files.len() >= 25, "found only {}", files.len());
    let mut failures = Vec::new();
    let mut checked = 0;
    let mut rest_poses_changed = 0;
    for path in &files {
        let base = walk_of(path).trimmed_secs(0.0, 6.0);
        let identity: Vec<usize> = (0..base.skeleton.len()).collect();
        let (expected, _) =
            parts_of(&base, &identity).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for v in variants(&base, 17) {
            checked += 1;
            if v.kind == VariantKind::RestPose
                && v.clip
                    .skeleton
                    .joints
                    .iter()
                    .zip(&base.skeleton.joints)
                    .any(|(a, b)| a.rest_rotation.dot(b.rest_rotation).abs() < 1.0 - 1e-9)
            {
                rest_poses_changed += 1;
            }
            let what = format!("{} / {}", path.display(), v.kind.name());
            match parts_of(&v.clip, &v.joint_of) {
                Err(e) => failures.push(format!("{what}: {e}")),
                Ok((got, added)) => {
                    if got != expected {
                        failures.push(format!(
                            "{what}: body root {} → {}, spine {:?} → {:?}, pairs {:?} → {:?}",
                            expected.body_root,
                            got.body_root,
                            expected.spine,
                            got.spine,
                            expected.limb_pairs,
                            got.limb_pairs
                        ));
                    }
                    if let Some(c) = added.iter().flatten().next() {
                        failures.push(format!("{what}: an added joint is part of {c:?}"));
                    }
                }
            }
        }
    }
    println!("{checked} variants checked, {rest_poses_changed} rest poses changed");
    // The rest-pose variant turns only limbs held out sideways: it must find some.
    assert!(
        rest_poses_changed >= 3,
        "only {rest_poses_changed} rest poses changed"
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

fn bandai(mocap: &Path, style: &str) -> Clip {
    let path = mocap.join(format!("human/bandai1_walk_{style}_001.bvh"));
    load_clip_with_animations(&path, &ImportOptions::default())
        .unwrap()
        .0
}

struct Run {
    clip: Clip,
    h_metres: f64,
    cadence_ratio: Option<f64>,
    cadence_ratio_target: Option<f64>,
    looped: bool,
}

fn run(a: &Clip, a_new: &Clip, b: &Clip) -> Run {
    let request = TransferRequest {
        source: a.clone(),
        source_new: a_new.clone(),
        target: b.clone(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    let job = Transfer::prepare(&request).unwrap_or_else(|e| panic!("{}: {e}", b.name));
    let solved = job
        .solve(None, |_| ControlFlow::Continue(()))
        .unwrap_or_else(|e| panic!("{}: {e}", b.name));
    let report = job.report(&solved);
    assert!(report.converged, "{}: not converged", b.name);
    let l = &report.locomotion;
    Run {
        h_metres: job.prepared().target_scale() * b.skeleton.metres_per_unit,
        cadence_ratio: l.cadence_ratio.value,
        cadence_ratio_target: l.cadence_ratio_target.value,
        looped: l.target.as_ref().is_some_and(|g| g.looped),
        clip: solved.clip,
    }
}

/// B' on each variant that keeps the motion lies within 0.02 h of B' on the base
/// (mean over joints and frames, in the world; 0.05 h for bone rolls), on the MANN dog
/// and on a game rig.
#[test]
fn bprime_survives_every_variant() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let a = bandai(&mocap, "normal");
    let a_new = bandai(&mocap, "old").trimmed_secs(0.0, 4.0);
    let bases = [
        mocap.join("quadruped/dog_mann_D1_007_KAN01_001_walk.bvh"),
        mocap.join("../rigs/quadruped/quaternius_wolf.glb"),
    ];
    let mut failures = Vec::new();
    for path in &bases {
        let base = walk_of(path).trimmed_secs(0.0, 6.0);
        let identity: Vec<usize> = (0..base.skeleton.len()).collect();
        let expected = run(&a, &a_new, &base);
        let expected_track = world_metres(&expected.clip, &identity);
        for kind in VariantKind::ALL.into_iter().filter(|k| k.keeps_motion()) {
            let Some(v) = variant(&base, kind, 5) else {
                failures.push(format!("{}: no {} variant", path.display(), kind.name()));
                continue;
            };
            let got = run(&a, &a_new, &v.clip);
            let d = track_distance_h(
                &world_metres(&got.clip, &v.joint_of),
                &expected_track,
                expected.h_metres,
            );
            println!("{} / {}: B' off by {d:?} h", path.display(), kind.name());
            // Rolls change the joints' frames, so the Euler DOFs that the model q = v +
            // F n(t) is linear in are not the same functions of the motion: B' can only
            // be close, not equal (0.033 h on the dog, 0.003 h on the wolf). Every
            // other variant keeps the DOFs.
            let tolerance = if kind == VariantKind::BoneRolls {
                0.05
            } else {
                0.02
            };
            if d.is_none_or(|d| d > tolerance) {
                failures.push(format!(
                    "{} / {}: B' off by {d:?} h",
                    path.display(),
                    kind.name()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A loop cut from the dog's long take, and the wolf's game loop played three times,
/// are taken as what they are, and B' keeps the analogy's cadence within 10 %.
#[test]
fn loops_cut_and_repeated_keep_the_cadence() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let a = bandai(&mocap, "normal");
    let a_new = bandai(&mocap, "old").trimmed_secs(0.0, 4.0);
    let dog =
        walk_of(&mocap.join("quadruped/dog_mann_D1_007_KAN01_001_walk.bvh")).trimmed_secs(1.6, 9.4);
    let wolf = walk_of(&mocap.join("../rigs/quadruped/quaternius_wolf.glb"));
    for (base, kind, looped) in [
        (&dog, VariantKind::LoopCut, true),
        (&wolf, VariantKind::RepeatedLoops, false),
    ] {
        let v = variant(base, kind, 3)
            .unwrap_or_else(|| panic!("{}: no {} variant", base.name, kind.name()));
        let r = run(&a, &a_new, &v.clip);
        let (got, want) = (
            r.cadence_ratio.expect("a cadence ratio"),
            r.cadence_ratio_target.expect("the analogy's cadence ratio"),
        );
        println!(
            "{} / {}: {} frames, looped {}, cadence {got:.3} (analogy {want:.3})",
            base.name,
            kind.name(),
            v.clip.frame_count(),
            r.looped
        );
        assert_eq!(r.looped, looped, "{}: taken as a loop?", v.clip.name);
        assert!(
            (got / want - 1.0).abs() <= 0.10,
            "{}: cadence ratio {got:.3} against the analogy's {want:.3}",
            v.clip.name
        );
    }
}

/// The largest turn of one joint below the root between two frames of `clip`, degrees.
fn largest_turn_deg(clip: &Clip, a: usize, b: usize) -> f64 {
    (1..clip.skeleton.len())
        .map(|j| {
            clip.poses[a].rotations[j]
                .angle_between(clip.poses[b].rotations[j])
                .to_degrees()
        })
        .fold(0.0, f64::max)
}

/// A game loop as A' (one stride cut from the old walk) gives a B' that is one whole
/// cycle of the dog's and tiles: the step from its last frame to its first is no larger
/// than twice its median step, with the feet planted. (Before, B' kept A''s 37 frames,
/// 1.7 dog strides, and its seam was 6.4× the median step in body DOFs.)
#[test]
fn a_looping_source_gives_a_looping_target() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let a = bandai(&mocap, "normal");
    let a_new = variant(&bandai(&mocap, "old"), VariantKind::LoopCut, 1)
        .expect("a stride cut from the old walk")
        .clip;
    let dog =
        walk_of(&mocap.join("quadruped/dog_mann_D1_007_KAN01_001_walk.bvh")).trimmed_secs(1.6, 9.4);
    let r = run(&a, &a_new, &dog);
    let clip = &r.clip;
    let k = clip.frame_count();
    let mut steps: Vec<f64> = (0..k - 1)
        .map(|t| largest_turn_deg(clip, t, t + 1))
        .collect();
    steps.sort_by(f64::total_cmp);
    let (median, seam) = (steps[steps.len() / 2], largest_turn_deg(clip, k - 1, 0));
    println!(
        "A' {} frames, B' {k} frames; seam {seam:.1}°, median step {median:.1}°, largest {:.1}°",
        a_new.frame_count(),
        steps[steps.len() - 1]
    );
    assert!(
        k < a_new.frame_count(),
        "B' is one dog stride, shorter than A''s"
    );
    assert!(
        seam <= 2.0 * median,
        "B' pops at the seam: {seam:.1}° against a median step of {median:.1}°"
    );
}
