//! Whether B' is right: the report's quality section. B' is judged against B's own
//! example and against what the analogy asks (cadence and speed ratios of A' to A):
//! body height kept, nothing sinking below the floor, joints within B's ranges,
//! cadence, speed, foot skate, joints that flip, joints that freeze. Each check is a
//! measured value beside its limit, and each one that is off gives one warning line
//! (the CLI prints them; the app shows them). A check that cannot be made says why.

use crate::clip::Clip;
use crate::limits::LimitViolation;
use crate::locomotion::gait::{fastest_turns_deg, Gait, Measure};
use crate::pipeline::Prepared;
use glam::DVec3;
use serde::Serialize;

/// B''s body height (its root above the ground) must be at least this share of B's.
pub const MIN_HEIGHT_RATIO: f64 = 0.8;
/// How far (in h) a joint of B' may go below the floor, or below B's own lowest.
pub const FLOOR_TOLERANCE_H: f64 = 0.01;
/// Cadence and speed ratios within this share of the analogy's.
pub const RATIO_TOLERANCE: f64 = 0.1;
/// Planted feet slide at most this (h/s), or `SKATE_OVER_OWN` times B's own when B
/// travels.
pub const MAX_SKATE_H_PER_SEC: f64 = 0.2;
/// See `MAX_SKATE_H_PER_SEC`.
pub const SKATE_OVER_OWN: f64 = 1.2;
/// A joint of B' may turn per frame at most this times B's own fastest turn of it
/// (plus `TURN_SLACK_DEG`).
pub const TURN_OVER_OWN: f64 = 1.2;
/// See `TURN_OVER_OWN`.
pub const TURN_SLACK_DEG: f64 = 2.0;
/// A joint that turns over this many degrees in B and under `FROZEN_DEG` in B' is
/// frozen.
pub const MOVES_DEG: f64 = 5.0;
/// See `MOVES_DEG`.
pub const FROZEN_DEG: f64 = 0.5;
/// A joint whose place in the world moves over this (h) in B and under `STILL_H` in
/// B' is frozen too (left behind: a control that does not follow the body).
pub const MOVES_H: f64 = 0.05;
/// See `MOVES_H`.
pub const STILL_H: f64 = 1e-3;
/// A joint beyond B's range (plus its margin) by more than this many degrees on more
/// than `RANGE_FRAME_SHARE` of the frames is reported.
pub const RANGE_EXCESS_DEG: f64 = 10.0;
/// See `RANGE_EXCESS_DEG`.
pub const RANGE_FRAME_SHARE: f64 = 0.1;

/// One measure of B' beside its limit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QualityCheck {
    /// What is measured (`height`, `floor`, `ranges`, `cadence`, `speed`, `skate`,
    /// `turns`, `frozen`).
    pub measure: &'static str,
    /// The measured value (`None` when it cannot be measured; `message` says why).
    pub value: Option<f64>,
    /// The limit it is held to, in words.
    pub limit: String,
    /// Whether it is within the limit (`None` when it cannot be judged).
    pub ok: Option<bool>,
    /// One line for the user.
    pub message: String,
}

/// The quality section of the report.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Quality {
    /// Every check made.
    pub checks: Vec<QualityCheck>,
    /// One line per check that is off.
    pub warnings: Vec<String>,
}

impl Quality {
    fn push(&mut self, check: QualityCheck) {
        if check.ok == Some(false) {
            self.warnings.push(check.message.clone());
        }
        self.checks.push(check);
    }
}

fn check(
    measure: &'static str,
    value: f64,
    limit: String,
    ok: bool,
    message: String,
) -> QualityCheck {
    QualityCheck {
        measure,
        value: Some(value),
        limit,
        ok: Some(ok),
        message,
    }
}

fn unmeasured(measure: &'static str, limit: String, why: String) -> QualityCheck {
    QualityCheck {
        measure,
        value: None,
        limit,
        ok: None,
        message: format!("{measure} not judged: {why}"),
    }
}

/// Per joint: the largest turn from its first frame (degrees).
fn turn_ranges(clip: &Clip) -> Vec<f64> {
    let n = clip.skeleton.len();
    let Some(first) = clip.poses.first() else {
        return vec![0.0; n];
    };
    let mut out = vec![0.0f64; n];
    for p in &clip.poses {
        for (j, o) in out.iter_mut().enumerate() {
            *o = o.max(
                first.rotations[j]
                    .angle_between(p.rotations[j])
                    .to_degrees(),
            );
        }
    }
    out
}

/// The ratio check of `measure` (cadence or speed) against the analogy's target.
fn ratio_check(measure: &'static str, got: &Measure, target: &Measure) -> QualityCheck {
    let limit = format!("within {:.0} % of the analogy's", RATIO_TOLERANCE * 100.0);
    match (got.value, target.value) {
        (Some(g), Some(t)) if t > 0.0 => {
            let off = g / t - 1.0;
            check(
                measure,
                g,
                limit,
                off.abs() <= RATIO_TOLERANCE,
                format!(
                    "{measure} ratio B'/B {g:.3} is {:+.0} % from the analogy's {t:.3}",
                    off * 100.0
                ),
            )
        }
        _ => unmeasured(
            measure,
            limit,
            got.reason
                .clone()
                .or_else(|| target.reason.clone())
                .unwrap_or_else(|| "no ratio".into()),
        ),
    }
}

/// Per joint, the lowest and highest corner of its world positions over `clip` (file
/// units), each coordinate on its own.
fn world_bounds(clip: &Clip) -> Vec<(DVec3, DVec3)> {
    let mut bounds = vec![(DVec3::INFINITY, DVec3::NEG_INFINITY); clip.skeleton.len()];
    for pose in &clip.poses {
        for (j, w) in clip.skeleton.world_transforms(pose).iter().enumerate() {
            bounds[j] = (bounds[j].0.min(w.position), bounds[j].1.max(w.position));
        }
    }
    bounds
}

/// The largest extent of one joint's world positions on any axis (0 over no frames).
fn spread((lo, hi): (DVec3, DVec3)) -> f64 {
    if lo.x <= hi.x {
        (hi - lo).max_element()
    } else {
        0.0
    }
}

/// What B' is judged on besides its clip: its gait and B's, the ratios B'/B with the
/// analogy's targets, and the joints beyond B's ranges.
pub struct Measured<'a> {
    /// B''s gait.
    pub result: &'a Gait,
    /// B's own gait (`None` without example motion).
    pub target: Option<&'a Gait>,
    /// cadence(B')/cadence(B), and what the analogy asks.
    pub cadence: (&'a Measure, &'a Measure),
    /// speed(B')/speed(B), and what the analogy asks.
    pub speed: (&'a Measure, &'a Measure),
    /// Joints beyond B's ranges.
    pub violations: &'a [LimitViolation],
}

/// Judges B' (`clip`, at the prepared rate) against B's example and the analogy.
pub fn judge(p: &Prepared, clip: &Clip, m: &Measured) -> Quality {
    let violations = m.violations;
    let mut q = Quality::default();
    let Some(b) = &p.target_analysis else {
        q.push(unmeasured(
            "height",
            String::new(),
            "B has no example motion to judge B' against".into(),
        ));
        return q;
    };
    let example = &p.target_clip;
    let names = |j: usize| clip.skeleton.joints[j].name.as_str();
    // Height kept: B''s body root above B's floor, against B's own. A body that lies
    // on the ground (a snake) is judged by its scale from its extent instead.
    let height_limit = format!("at least {MIN_HEIGHT_RATIO} of B's");
    let root = p.target.body_root;
    let mean_root_height = |c: &Clip| {
        let sum: f64 = (0..c.frame_count())
            .map(|t| c.world_transforms(t)[root].position.y - b.ground_height)
            .sum();
        sum / c.frame_count().max(1) as f64
    };
    let own = mean_root_height(example);
    let ratio = if own > 0.1 * b.h {
        Ok(mean_root_height(clip) / own)
    } else {
        p.target
            .analyze(clip)
            .map(|a| a.h / b.h)
            .map_err(|e| e.to_string())
    };
    match ratio {
        Ok(ratio) => q.push(check(
            "height",
            ratio,
            height_limit,
            ratio >= MIN_HEIGHT_RATIO,
            format!(
                "B''s body stands {ratio:.2} as high as B's (collapsed below {MIN_HEIGHT_RATIO})"
            ),
        )),
        Err(e) => q.push(unmeasured("height", height_limit, e)),
    }
    // Floor: no joint lower than the floor, nor than B's own lowest for that joint.
    let (bounds_b, bounds_b2) = (world_bounds(example), world_bounds(clip));
    let low_b: Vec<f64> = bounds_b.iter().map(|(lo, _)| lo.y).collect();
    let low_b2: Vec<f64> = bounds_b2.iter().map(|(lo, _)| lo.y).collect();
    let (depth, worst) = (0..clip.skeleton.len())
        .map(|j| {
            let floor = low_b[j].min(b.ground_height);
            ((floor - low_b2[j]) / b.h, j)
        })
        .fold((f64::NEG_INFINITY, 0), |a, x| if x.0 > a.0 { x } else { a });
    q.push(check(
        "floor",
        depth.max(0.0),
        format!("nothing below the floor by more than {FLOOR_TOLERANCE_H} h"),
        depth <= FLOOR_TOLERANCE_H,
        format!(
            "'{}' sinks {depth:.3} h below the floor (or B's own lowest)",
            names(worst)
        ),
    ));
    // Ranges.
    let beyond: Vec<&LimitViolation> = violations
        .iter()
        .filter(|v| v.max_excess_deg > RANGE_EXCESS_DEG && v.frame_share > RANGE_FRAME_SHARE)
        .collect();
    q.push(check(
        "ranges",
        beyond.len() as f64,
        format!(
            "no joint beyond B's range by over {RANGE_EXCESS_DEG}° on over {:.0} % of frames",
            RANGE_FRAME_SHARE * 100.0
        ),
        beyond.is_empty(),
        format!(
            "{} joints go beyond B's ranges: {}",
            beyond.len(),
            beyond
                .iter()
                .take(3)
                .map(|v| format!("{} by {:.0}°", v.joint, v.max_excess_deg))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ));
    // Cadence and speed against the analogy.
    q.push(ratio_check("cadence", m.cadence.0, m.cadence.1));
    q.push(ratio_check("speed", m.speed.0, m.speed.1));
    // Skate, beside B's own when B travels.
    let own = m
        .target
        .filter(|g| !g.in_place)
        .and_then(|g| g.foot_skate_h_per_sec.value);
    let skate_limit = MAX_SKATE_H_PER_SEC.max(own.map_or(0.0, |o| SKATE_OVER_OWN * o));
    let skate = &m.result.foot_skate_h_per_sec;
    let limit = format!("at most {skate_limit:.2} h/s");
    q.push(match skate.value {
        Some(s) => check(
            "skate",
            s,
            limit,
            s <= skate_limit,
            format!("B''s planted feet slide {s:.2} h/s (limit {skate_limit:.2})"),
        ),
        None => unmeasured(
            "skate",
            limit,
            skate.reason.clone().unwrap_or_else(|| "no feet".into()),
        ),
    });
    // Flips: turns faster than B's own.
    let (fast_b, fast_b2) = (fastest_turns_deg(example), fastest_turns_deg(clip));
    let flips: Vec<usize> = (0..clip.skeleton.len())
        .filter(|&j| fast_b2[j] > TURN_OVER_OWN * fast_b[j] + TURN_SLACK_DEG)
        .collect();
    let worst = flips
        .iter()
        .copied()
        .max_by(|&a, &b| (fast_b2[a] - fast_b[a]).total_cmp(&(fast_b2[b] - fast_b[b])));
    q.push(check(
        "turns",
        flips.len() as f64,
        format!("no joint turns per frame faster than {TURN_OVER_OWN}× B's own fastest"),
        flips.is_empty(),
        match worst {
            Some(j) => format!(
                "{} joints turn faster than in B; the worst, '{}', {:.0}° in a frame (B: {:.0}°)",
                flips.len(),
                names(j),
                fast_b2[j],
                fast_b[j]
            ),
            None => String::new(),
        },
    ));
    // Frozen: moving in B, still in B'. A body joint by its turns; any joint, a control
    // or a bone outside the body among them, by its place in the world: one that moves
    // in B and stands still in B' was left behind (an IK control, a paw on it).
    let (range_b, range_b2) = (turn_ranges(example), turn_ranges(clip));
    let frozen: Vec<usize> = (0..clip.skeleton.len())
        .filter(|&j| {
            let turns_still = clip.skeleton.is_descendant(j, p.target.body_root)
                && range_b[j] > MOVES_DEG
                && range_b2[j] < FROZEN_DEG;
            let left_behind = bounds_b.get(j).is_some_and(|&w| spread(w) > MOVES_H * b.h)
                && bounds_b2.get(j).is_some_and(|&w| spread(w) < STILL_H * b.h);
            turns_still || left_behind
        })
        .collect();
    q.push(check(
        "frozen",
        frozen.len() as f64,
        format!("no joint that turns over {MOVES_DEG}° in B holds still in B'"),
        frozen.is_empty(),
        format!(
            "{} joints that move in B are frozen in B': {}",
            frozen.len(),
            frozen
                .iter()
                .take(4)
                .map(|&j| names(j))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ));
    q
}
