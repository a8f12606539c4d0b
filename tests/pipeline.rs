//! The whole pipeline (ALGORITHM.md §5, §7) through `pipeline::run`, `prepare`, `solve`
//! and `solve_from`: convergence and a falling objective, exact orthogonality of F,
//! pose constraints, the progress callback and cancellation, warm starts, manual pairs
//! for a target without example motion, input errors, and (when ../shared/data is
//! present) the Bandai normal → old walk onto the MANN dog.
mod common;

use glam::DQuat;
use motion_analogies::evaluate;
use motion_engine::clip::Clip;
use motion_engine::constraints::{ConstraintError, PoseConstraint};
use motion_engine::correspondence::{CorrespondenceError, ManualPair};
use motion_engine::demo_assets;
use motion_engine::pipeline::{
    self, PipelineError, PipelineSettings, TransferOutcome, TransferRequest, DEFAULT_FPS,
};
use motion_engine::report;
use motion_engine::skeleton::Channel;
use motion_engine::transfer::{self, Coordinations, SolveResult, StopReason};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::sync::OnceLock;
use std::time::Instant;

/// Human walk → human march onto the dog walk, all procedural (no files).
fn dog_march() -> TransferRequest {
    TransferRequest {
        source: demo_assets::human_walk(),
        source_new: demo_assets::human_march(),
        target: demo_assets::dog_walk(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    }
}

fn run(request: &TransferRequest) -> TransferOutcome {
    let started = Instant::now();
    let outcome = pipeline::run(request, |_| ControlFlow::Continue(())).expect("the transfer runs");
    eprintln!(
        "{}: {} iterations, E {:.6e} -> {:.6e}, {:?}, {:.2} s",
        outcome.clip.name,
        outcome.result.iterations,
        outcome.result.initial_terms.total,
        outcome.result.terms.total,
        outcome.result.stop_reason,
        started.elapsed().as_secs_f64()
    );
    outcome
}

/// The default dog march, solved once for the tests that only read it, with what the
/// progress callback saw: (iteration, E) of every call.
struct Base {
    outcome: TransferOutcome,
    seen: Vec<(usize, f64)>,
}

fn base() -> &'static Base {
    static BASE: OnceLock<Base> = OnceLock::new();
    BASE.get_or_init(|| {
        let started = Instant::now();
        let mut seen = Vec::new();
        let outcome = pipeline::run(&dog_march(), |it| {
            seen.push((it.iteration, it.terms.total));
            ControlFlow::Continue(())
        })
        .expect("the dog march runs");
        eprintln!(
            "base dog march: {} iterations, E {:.6e} -> {:.6e}, {:?}, {:.2} s",
            outcome.result.iterations,
            outcome.result.initial_terms.total,
            outcome.result.terms.total,
            outcome.result.stop_reason,
            started.elapsed().as_secs_f64()
        );
        Base { outcome, seen }
    })
}

fn clip_is_finite(clip: &Clip) -> bool {
    clip.poses.iter().all(|p| {
        p.rotations.iter().all(|q| q.is_finite()) && p.translations.iter().all(|t| t.is_finite())
    })
}

fn solution_is_finite(x: &Coordinations) -> bool {
    x.mean_pose.iter().all(|v| v.is_finite()) && x.coordinations.iter().all(|v| v.is_finite())
}

/// E fell strictly from the initial guess, never rose on the way, and the history
/// starts at the initial guess and ends at the reported E.
fn assert_descends(case: &str, r: &SolveResult) {
    assert!(
        r.terms.total < r.initial_terms.total,
        "{case}: E went from {} to {}",
        r.initial_terms.total,
        r.terms.total
    );
    assert_eq!(
        r.history.first(),
        Some(&r.initial_terms.total),
        "{case}: history starts at the initial E"
    );
    assert_eq!(
        r.history.last(),
        Some(&r.terms.total),
        "{case}: history ends at the final E"
    );
    for (i, w) in r.history.windows(2).enumerate() {
        assert!(
            w[1] <= w[0],
            "{case}: E rose at iteration {}: {} -> {}",
            i + 1,
            w[0],
            w[1]
        );
    }
    assert!(
        r.history.iter().all(|e| e.is_finite()),
        "{case}: a non-finite E in the history"
    );
}

fn assert_converged(case: &str, r: &SolveResult) {
    assert!(
        r.converged,
        "{case}: not converged ({:?} after {} iterations)",
        r.stop_reason, r.iterations
    );
    assert!(
        !matches!(
            r.stop_reason,
            StopReason::IterationCap | StopReason::Cancelled
        ),
        "{case}: stopped by {:?}",
        r.stop_reason
    );
}

#[test]
fn demo_transfer_converges_with_orthogonal_coordinations() {
    let request = dog_march();
    let outcome = &base().outcome;
    let r = &outcome.result;
    assert_converged("dog march", r);
    assert_descends("dog march", r);
    let cos = r.solution.max_abs_cos_between_columns();
    assert!(
        cos < 1e-6,
        "orthogonality on, yet max |cos| between F columns is {cos:e}"
    );
    assert!(
        r.solution.coordinations.ncols() >= 2,
        "L = {}: orthogonality is not exercised",
        r.solution.coordinations.ncols()
    );
    assert!(solution_is_finite(&r.solution));
    assert!(clip_is_finite(&outcome.clip));
    let frames = request.source_new.resampled(DEFAULT_FPS).frame_count();
    assert_eq!(
        outcome.clip.frame_count(),
        frames,
        "Q_B' is as long as Q_A'"
    );
    assert_eq!(outcome.clip.fps, DEFAULT_FPS);
    assert_eq!(
        outcome.clip.skeleton, request.target.skeleton,
        "Q_B' is on B's skeleton"
    );

    // Without the orthogonality constraint the same problem still solves.
    let mut free = dog_march();
    free.settings.transfer.orthogonal = false;
    let outcome_free = run(&free);
    let rf = &outcome_free.result;
    assert_converged("dog march, no orthogonality", rf);
    assert_descends("dog march, no orthogonality", rf);
    assert!(solution_is_finite(&rf.solution));
    assert!(clip_is_finite(&outcome_free.clip));
    let cos_free = rf.solution.max_abs_cos_between_columns();
    eprintln!(
        "max |cos|: {cos:e} with orthogonality, {cos_free:e} without; E {} vs {}",
        r.terms.total, rf.terms.total
    );
    // Measured 0.37: the setting is what makes the columns orthogonal (were it ignored,
    // this would be below 1e-6 too).
    assert!(
        cos_free > 1e-3,
        "without orthogonality max |cos| is still {cos_free:e}"
    );
}

/// The local rotation of `joint` that `angles` (degrees, in the joint's rotation channel
/// order) request, composed here with glam from the channel axes.
fn requested_rotation(clip: &Clip, joint: &str, angles: &[f64]) -> DQuat {
    let j = clip.skeleton.find(joint).unwrap();
    let axes: Vec<char> = clip.skeleton.joints[j]
        .channels
        .iter()
        .filter_map(|c| match c {
            Channel::Rotation(a) => Some(a.letter()),
            Channel::Position(_) => None,
        })
        .collect();
    assert_eq!(
        axes.len(),
        angles.len(),
        "{joint}: one angle per rotation channel"
    );
    axes.iter()
        .zip(angles)
        .fold(DQuat::IDENTITY, |q, (axis, deg)| {
            let r = deg.to_radians();
            q * match axis {
                'X' => DQuat::from_rotation_x(r),
                'Y' => DQuat::from_rotation_y(r),
                _ => DQuat::from_rotation_z(r),
            }
        })
}

/// Angle of q_req⁻¹ q_got, radians.
fn rotation_distance(want: DQuat, got: DQuat) -> f64 {
    let d = (want.inverse() * got).normalize();
    2.0 * d.w.abs().min(1.0).acos()
}

const HELD_FRAME: usize = 5;
/// Two dog joints, Z X Y channels, degrees: the left front leg swung forward and the
/// neck turned to the side, neither of which the march asks for.
const HELD_JOINTS: [(&str, [f64; 3]); 2] = [
    ("LeftArm", [10.0, -50.0, 5.0]),
    ("Neck", [-20.0, 15.0, 35.0]),
];

/// The dog march with `HELD_JOINTS` held at `HELD_FRAME`, weight 1, solved once.
fn constrained() -> &'static TransferOutcome {
    static HELD: OnceLock<TransferOutcome> = OnceLock::new();
    HELD.get_or_init(|| {
        let mut request = dog_march();
        request.constraints.push(PoseConstraint {
            frame: HELD_FRAME,
            weight: 1.0,
            joints: HELD_JOINTS
                .iter()
                .map(|(j, a)| ((*j).to_string(), a.to_vec()))
                .collect::<BTreeMap<_, _>>(),
            root_height_h: None,
        });
        run(&request)
    })
}

#[test]
fn pose_constraint_holds_the_requested_joint_rotations() {
    let held = constrained();
    let free = &base().outcome;
    assert_converged("constrained", &held.result);
    assert!(clip_is_finite(&held.clip));
    let residuals = report::pose_constraint_residuals(&held.prepared, &held.result);
    assert_eq!(residuals.len(), 1);
    assert!(
        residuals[0] < 0.05,
        "the constraint's DOF residual is {} rad",
        residuals[0]
    );
    // (joint, distance in Q_B', in the solution, in Q_B' without the constraint)
    let distances: Vec<(&str, f64, f64, f64)> = HELD_JOINTS
        .iter()
        .map(|(joint, angles)| {
            let j = held.clip.skeleton.find(joint).unwrap();
            let want = requested_rotation(&held.clip, joint, angles);
            let with = rotation_distance(want, held.clip.poses[HELD_FRAME].rotations[j]);
            let without = rotation_distance(want, free.clip.poses[HELD_FRAME].rotations[j]);
            // The solve's own pose at that frame, before synthesis post-processes it.
            let q = held.result.solution.pose(&held.prepared.problem().eigenmotion, HELD_FRAME);
            let solved = rotation_distance(want, held.prepared.target().joint_rotation(q.as_slice(), j));
            eprintln!(
                "{joint}: {with:.4} rad from the request in Q_B' ({solved:.4} in the solution), {without:.4} rad without the constraint"
            );
            (*joint, with, solved, without)
        })
        .collect();
    for (joint, with, solved, without) in distances {
        assert!(
            with < 0.05,
            "{joint} at frame {HELD_FRAME} of Q_B' is {with} rad from the requested rotation \
             (the solution's pose is {solved} rad from it)"
        );
        assert!(
            without > 0.2 && without > 4.0 * with,
            "{joint}: without the constraint it is {without} rad away, with it {with} rad: the constraint made no difference"
        );
    }
}

#[test]
fn progress_sees_every_iteration_and_can_cancel() {
    let request = dog_march();
    let Base { outcome, seen } = base();
    let r = &outcome.result;
    assert!(
        r.iterations >= 3,
        "only {} iterations: cancelling at 2 tests nothing",
        r.iterations
    );
    assert_eq!(
        seen.len(),
        r.iterations,
        "the callback saw {} of {} iterations",
        seen.len(),
        r.iterations
    );
    for (k, (iteration, e)) in seen.iter().enumerate() {
        assert_eq!(*iteration, k + 1, "iterates are numbered from 1 in order");
        assert_eq!(
            *e,
            r.history[k + 1],
            "iterate {iteration} reports the E of the history"
        );
    }

    let mut calls = 0;
    let cancelled = pipeline::run(&request, |it| {
        calls += 1;
        if it.iteration == 2 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })
    .unwrap();
    let c = &cancelled.result;
    assert_eq!(c.stop_reason, StopReason::Cancelled);
    assert!(!c.converged, "a cancelled solve is not converged");
    assert_eq!(c.iterations, 2);
    assert_eq!(calls, 2, "no iteration after the cancel");
    assert_eq!(c.history.len(), 3, "initial E and two iterations");
    assert_eq!(
        c.terms.total, r.history[2],
        "the cancelled solve keeps the second iterate"
    );
    assert!(
        clip_is_finite(&cancelled.clip),
        "Q_B' of the cancelled iterate is usable"
    );
}

#[test]
fn warm_start_converges_in_fewer_iterations() {
    let prepared = &base().outcome.prepared;
    let cold = &base().outcome.result;
    assert_converged("cold", cold);
    let warm = transfer::solve_from(prepared.problem(), cold.solution.clone(), |_| {
        ControlFlow::Continue(())
    });
    eprintln!(
        "cold {} iterations, warm {}",
        cold.iterations, warm.iterations
    );
    assert_converged("warm", &warm);
    assert!(
        warm.iterations < cold.iterations,
        "warm start took {} iterations, the cold start {}",
        warm.iterations,
        cold.iterations
    );
    assert!(
        warm.terms.total <= cold.terms.total * (1.0 + 1e-9),
        "warm start ended higher: {} vs {}",
        warm.terms.total,
        cold.terms.total
    );
    assert!(
        (warm.initial_terms.total - cold.terms.total).abs() <= 1e-9 * cold.terms.total,
        "the warm start begins at the previous solution's E: {} vs {}",
        warm.initial_terms.total,
        cold.terms.total
    );
}

fn spider_request(pairs: Vec<ManualPair>) -> TransferRequest {
    TransferRequest {
        source: demo_assets::human_walk(),
        source_new: demo_assets::human_march(),
        target: demo_assets::spider_rest(),
        target_has_example: false,
        pairs,
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    }
}

fn pair(target: &str, source: &str) -> ManualPair {
    ManualPair {
        target: target.into(),
        source: source.into(),
        sign: Some(1.0),
        gain: None,
    }
}

#[test]
fn target_without_example_uses_manual_pairs_only() {
    let request = spider_request(vec![
        pair("LegL1Tibia.end", "RightHand.end"),
        pair("LegR2Tibia.end", "LeftFoot"),
    ]);
    let outcome = run(&request);
    assert_descends("spider", &outcome.result);
    assert!(clip_is_finite(&outcome.clip));
    assert_eq!(outcome.clip.skeleton, request.target.skeleton);
    let matches = report::match_reports(&outcome.prepared);
    let names: Vec<(&str, &str)> = matches
        .iter()
        .map(|m| (m.target_marker.as_str(), m.source_marker.as_str()))
        .collect();
    assert_eq!(names.len(), 2, "only the manual pairs: {names:?}");
    assert!(
        names.contains(&("LegL1Tibia.end", "RightHand.end")),
        "{names:?}"
    );
    assert!(names.contains(&("LegR2Tibia.end", "LeftFoot")), "{names:?}");
    assert!(
        matches.iter().all(|m| m.manual && m.sign == 1.0),
        "{matches:?}"
    );
    // The tracked leg tip moves: the pair drives it.
    let tip = outcome.clip.skeleton.find("LegL1Tibia.end").unwrap();
    let w = outcome.clip.world_positions();
    let travel = w
        .iter()
        .map(|f| f[tip] - f[0])
        .map(|v| v - (w[0][tip] - w[0][0]))
        .map(|v| v.length())
        .fold(0.0, f64::max);
    assert!(
        travel > 1.0,
        "the paired spider leg tip moves {travel} cm about the body"
    );

    let err = pipeline::run(&spider_request(Vec::new()), |_| ControlFlow::Continue(()))
        .err()
        .expect("no pairs, no example: an error");
    assert!(
        matches!(err, PipelineError::NoPairsWithoutExample),
        "{err:?}"
    );
    assert!(err.to_string().contains("manual pairs"), "{err}");

    let err = pipeline::prepare(&spider_request(vec![
        pair("LegL1Tibia.end", "RightHand.end"),
        pair("NoSuchSpiderMarker", "LeftFoot"),
    ]))
    .expect_err("an unknown target marker is an error");
    assert!(
        matches!(
            err,
            PipelineError::Correspondence(CorrespondenceError::UnknownTarget { index: 1, .. })
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("NoSuchSpiderMarker"), "{err}");

    let err = pipeline::prepare(&spider_request(vec![pair(
        "LegL1Tibia.end",
        "NoSuchHumanMarker",
    )]))
    .expect_err("an unknown source marker is an error");
    assert!(
        matches!(
            err,
            PipelineError::Correspondence(CorrespondenceError::UnknownSource { index: 0, .. })
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("NoSuchHumanMarker"), "{err}");
}

fn constraint_at(frame: usize) -> PoseConstraint {
    PoseConstraint {
        frame,
        weight: 1.0,
        joints: [("Neck".to_string(), vec![0.0, 10.0, 0.0])]
            .into_iter()
            .collect(),
        root_height_h: None,
    }
}

#[test]
fn constraint_frame_out_of_range_is_an_error_and_nothing_is_nan() {
    let frames = demo_assets::human_march()
        .resampled(DEFAULT_FPS)
        .frame_count();
    let mut request = dog_march();
    request.constraints.push(constraint_at(frames));
    let err = pipeline::prepare(&request).expect_err("a frame past the end is an error");
    match &err {
        PipelineError::Constraint(ConstraintError::FrameOutOfRange { index, frame, last }) => {
            assert_eq!((*index, *frame, *last), (0, frames, frames - 1));
        }
        other => panic!("expected FrameOutOfRange, got {other:?}"),
    }
    let message = err.to_string();
    assert!(message.contains(&frames.to_string()), "{message}");
    assert!(!message.to_lowercase().contains("nan"), "{message}");

    // The last frame is in range, and every number of the run is finite.
    let mut request = dog_march();
    request.constraints.push(constraint_at(frames - 1));
    let outcome = run(&request);
    let r = &outcome.result;
    assert_descends("constraint at the last frame", r);
    assert!(solution_is_finite(&r.solution));
    assert!(clip_is_finite(&outcome.clip));
    let built = report::build(
        &outcome.prepared,
        r,
        &outcome.clip,
        outcome.prepared.timings(),
    );
    let json = serde_json::to_string(&built).unwrap();
    // serde_json writes a non-finite f64 as null.
    assert!(
        !json.contains("null") && !json.to_lowercase().contains("nan"),
        "{json}"
    );
    assert!(built
        .pose_constraint_residuals_rad
        .iter()
        .all(|v| v.is_finite()));
}

/// Side ('L'/'R') and limb ("leg"/"arm"/"other") of a Bandai marker: `JOINT`,
/// `JOINT.end` or `PARENT~CHILD` (a bone is labelled by its child).
fn bandai_part(marker: &str) -> (Option<char>, &'static str) {
    let joint = marker.rsplit('~').next().unwrap().trim_end_matches(".end");
    let side = if joint.ends_with("_L") {
        Some('L')
    } else if joint.ends_with("_R") {
        Some('R')
    } else {
        None
    };
    let limb = if ["UpperLeg", "LowerLeg", "Foot", "Toes"]
        .iter()
        .any(|p| joint.starts_with(p))
    {
        "leg"
    } else if ["Shoulder", "UpperArm", "LowerArm", "Hand"]
        .iter()
        .any(|p| joint.starts_with(p))
    {
        "arm"
    } else {
        "other"
    };
    (side, limb)
}

#[test]
fn bandai_old_walk_onto_the_dog_matches_paws_to_limbs() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let source_new = evaluate::bandai(&dir, "old").unwrap();
    let request = TransferRequest {
        source: evaluate::bandai(&dir, "normal").unwrap(),
        source_new: source_new.clone(),
        target: evaluate::dog_walk(&dir).unwrap(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    let outcome = run(&request);
    let matches = report::match_reports(&outcome.prepared);
    for m in &matches {
        eprintln!(
            "  {:>24} <- {:<24} {:.3} {:+} {:.3}",
            m.target_marker, m.source_marker, m.score, m.sign, m.gain
        );
    }
    for (paw, side, limb) in [
        ("LeftFoot.end", 'L', "leg"),
        ("RightFoot.end", 'R', "leg"),
        ("LeftHand.end", 'L', "arm"),
        ("RightHand.end", 'R', "arm"),
    ] {
        let m = matches
            .iter()
            .find(|m| m.target_marker == paw)
            .unwrap_or_else(|| panic!("the dog's {paw} is not matched"));
        assert_eq!(
            bandai_part(&m.source_marker),
            (Some(side), limb),
            "the dog's {paw} follows the human's {}",
            m.source_marker
        );
    }
    assert_descends("Bandai old onto the dog", &outcome.result);
    assert!(outcome.result.converged, "{:?}", outcome.result.stop_reason);
    assert!(clip_is_finite(&outcome.clip));
    assert_eq!(outcome.clip.fps, DEFAULT_FPS);
    assert_eq!(
        outcome.clip.frame_count(),
        source_new.resampled(DEFAULT_FPS).frame_count(),
        "Q_B' has A''s frames"
    );
}
