//! The six demo cases of the paper's §3 (`motion-analogies demo`): each request builds
//! from the committed assets, the transfer lowers the objective and gives a finite clip
//! on B's skeleton as long as A', the dog holds its crouch, the spider walks, and
//! `demo all` writes every file.

use motion_engine::clip::Clip;
use motion_engine::demo::{self, CASES};
use motion_engine::pipeline::{self, TransferOutcome, TransferRequest, DEFAULT_FPS};
use motion_engine::report::{self, TransferReport};
use std::ops::ControlFlow;
use std::time::Instant;

fn finite(clip: &Clip) -> bool {
    clip.poses.iter().all(|p| {
        p.rotations.iter().all(|q| q.is_finite()) && p.translations.iter().all(|t| t.is_finite())
    })
}

/// Largest range over the clip, in cm, of any coordinate of `joint` relative to the
/// body root (so the travel of the root does not count).
fn range_about_root_cm(clip: &Clip, joint: usize) -> f64 {
    let relative: Vec<_> = clip
        .world_positions()
        .iter()
        .map(|p| p[joint] - p[0])
        .collect();
    (0..3)
        .map(|k| {
            let v = relative.iter().map(|p| p[k]);
            v.clone().fold(f64::MIN, f64::max) - v.fold(f64::MAX, f64::min)
        })
        .fold(0.0, f64::max)
}

fn check_common(case: &str, request: &TransferRequest, clip: &Clip, r: &TransferReport) {
    assert!(
        r.objective.total < r.initial_objective,
        "{case}: E went from {} to {}",
        r.initial_objective,
        r.objective.total
    );
    let frames = request.source_new.resampled(DEFAULT_FPS).frame_count();
    assert_eq!(
        clip.frame_count(),
        frames,
        "{case}: Q_B' is not as long as Q_A'"
    );
    assert_eq!(
        clip.skeleton.len(),
        request.target.skeleton.len(),
        "{case}: not B's joints"
    );
    assert_eq!(
        clip.skeleton, request.target.skeleton,
        "{case}: not B's skeleton"
    );
    assert!(finite(clip), "{case}: a pose is not finite");
}

/// Height above the floor, in h_B, of a joint at one frame of Q_B'.
fn height_h(outcome: &TransferOutcome, joint: &str, frame: usize) -> f64 {
    let j = outcome.clip.skeleton.find(joint).unwrap();
    outcome.clip.world_transforms(frame)[j].position.y / outcome.prepared.target_scale()
}

/// The pose constraints hold: the crouch at frame 0 with its root height, the reared
/// dog at the human's highest knee with both front paws off the floor.
fn check_constraint(
    case: &str,
    request: &TransferRequest,
    outcome: &TransferOutcome,
    r: &TransferReport,
) {
    assert_eq!(
        r.pose_constraint_residuals_rad.len(),
        1,
        "{case}: one constraint"
    );
    let residual = r.pose_constraint_residuals_rad[0];
    let c = &request.constraints[0];
    if case == "dog-sneaky" {
        assert!(
            residual < 0.05,
            "{case}: the crouch is off by {residual} rad"
        );
        let want = c.root_height_h.unwrap();
        let got = height_h(outcome, "Hips", 0);
        assert!(
            (got - want).abs() < 0.05,
            "{case}: root at {got} h, the crouch at {want} h"
        );
    } else {
        // A subset constraint against the march's tracking: held less tightly.
        assert!(
            residual < 0.1,
            "{case}: the reared pose is off by {residual} rad"
        );
        for paw in ["LeftHand.end", "RightHand.end"] {
            let up = height_h(outcome, paw, c.frame);
            assert!(
                up > 0.2, // on the floor it would be 0
                "{case}: {paw} only {up:.2} h off the floor when reared"
            );
        }
    }
}

/// Every leg tip of the spider moves about its body.
fn check_spider(clip: &Clip, r: &TransferReport) {
    assert_eq!(
        r.correspondence.len(),
        demo::SPIDER_PAIRS.len(),
        "only the manual pairs"
    );
    let tips: Vec<usize> = (0..clip.skeleton.len())
        .filter(|&j| clip.skeleton.joints[j].name.ends_with("Tibia.end"))
        .collect();
    assert_eq!(tips.len(), 8);
    for j in tips {
        let range = range_about_root_cm(clip, j);
        let name = &clip.skeleton.joints[j].name;
        assert!(
            range > 1.0,
            "leg tip {name} moves only {range:.2} cm about the body"
        );
    }
}

#[test]
fn every_case_transfers() {
    for case in CASES {
        let started = Instant::now();
        let request = demo::case_request(case).unwrap_or_else(|e| panic!("{case}: {e:#}"));
        let outcome = pipeline::run(&request, |_| ControlFlow::Continue(()))
            .unwrap_or_else(|e| panic!("{case}: {e}"));
        let r = report::build(
            &outcome.prepared,
            &outcome.result,
            &outcome.clip,
            outcome.prepared.timings(),
        );
        check_common(case, &request, &outcome.clip, &r);
        match case {
            "dog-sneaky" | "dog-march-pose" => check_constraint(case, &request, &outcome, &r),
            "spider-walk" => check_spider(&outcome.clip, &r),
            _ => assert!(request.constraints.is_empty(), "{case}"),
        }
        eprintln!(
            "{case}: {} iterations, {:.1} s",
            r.iterations,
            started.elapsed().as_secs_f64()
        );
    }
}

#[test]
fn dog_sneaky_starts_in_the_crouch() {
    let request = demo::case_request("dog-sneaky").unwrap();
    let c = &request.constraints;
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].frame, 0);
    assert_eq!(c[0].joints.len(), 25, "every joint of the dog");
    let h = c[0]
        .root_height_h
        .expect("the crouch holds the root height");
    assert!(
        h > 0.5 && h < 0.9,
        "the crouch is lower than the walk: {h} h"
    );
}

#[test]
fn dog_march_pose_holds_only_the_joints_it_turns() {
    let request = demo::case_request("dog-march-pose").unwrap();
    let c = &request.constraints;
    assert_eq!(c.len(), 1);
    assert!(
        c[0].frame > 0,
        "the constraint is at the human's highest knee, not frame 0"
    );
    assert!(
        c[0].joints.len() < 10,
        "a subset constraint: {:?}",
        c[0].joints.keys()
    );
    assert!(c[0].joints.contains_key("Hips") && c[0].root_height_h.is_none());
    let unknown = demo::case_request("no-such-case");
    assert!(unknown.is_err());
}

#[test]
fn demo_all_writes_every_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo-out");
    let args: Vec<String> = ["demo", "all", "--out", out.to_str().unwrap()]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let code = motion_analogies::cli::run(&args).unwrap();
    let mut all_converged = true;
    let mut files = 0;
    for case in CASES {
        let glb = std::fs::read(out.join(format!("{case}.glb"))).unwrap();
        assert!(glb.len() > 12 && &glb[..4] == b"glTF", "{case}.glb");
        let bvh = std::fs::read_to_string(out.join(format!("{case}.bvh"))).unwrap();
        assert!(
            bvh.starts_with("HIERARCHY") && bvh.contains("MOTION"),
            "{case}.bvh"
        );
        let text = std::fs::read_to_string(out.join(format!("{case}.report.json"))).unwrap();
        let report: serde_json::Value =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{case}.report.json: {e}"));
        let converged = report["converged"].as_bool();
        assert!(converged.is_some(), "{case}.report.json has no 'converged'");
        all_converged &= converged == Some(true);
        files += 3;
    }
    assert_eq!(files, 18);
    let want = if all_converged { 0 } else { 1 };
    assert_eq!(
        code, want,
        "the exit code says whether every case converged"
    );
    assert_eq!(
        std::fs::read_dir(&out).unwrap().count(),
        18,
        "nothing else left in the folder"
    );
}

/// The side-to-side sway of the dog's head in B' against its own walk's: rms of the head
/// tip's side coordinate in the travel frame (h), B' then B.
fn head_sway(outcome: &TransferOutcome) -> (f64, f64) {
    let p = &outcome.prepared;
    let tip = p
        .target()
        .markers
        .find("Head.end")
        .expect("the dog has a head tip");
    let side_rms = |a: &motion_engine::character::ClipAnalysis| {
        let row = a.markers.row(3 * tip + 2);
        let mean = row.mean();
        (row.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / row.len() as f64).sqrt()
    };
    let result = p.target().analyze(&outcome.clip).expect("B' analyses");
    (
        side_rms(&result),
        side_rms(p.target_analysis().as_ref().unwrap()),
    )
}

/// The dog's head follows the marching human's head, whose gain (the dog's head bobs
/// far more than a human's) must not triple the human's sideways sway: with gains per
/// axis the head sways no more than in the dog's own walk (0.6×); with the paper's one
/// gain per match it shook ±45° (docs/measurements.md, 2026-12-25).
#[test]
fn the_marching_dog_does_not_shake_its_head() {
    let run = |gains| {
        let mut request = demo::case_request("dog-march").unwrap();
        request.settings.gains = gains;
        let outcome = pipeline::run(&request, |_| ControlFlow::Continue(())).unwrap();
        head_sway(&outcome)
    };
    let (per_axis, own) = run(pipeline::Gains::PerAxis);
    let (scalar, _) = run(pipeline::Gains::Scalar);
    assert!(
        per_axis < 1.5 * own,
        "the head sways {per_axis:.4} h against the dog's own {own:.4} h"
    );
    assert!(
        scalar > 3.0 * per_axis,
        "the single gain sways it {scalar:.4} h, per axis {per_axis:.4} h"
    );
}
