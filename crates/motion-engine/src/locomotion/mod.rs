//! Locomotion of Q_B': when it steps (re-timing to B's cadence), where it goes (the
//! root path by the analogy of speeds), and that its feet hold (planting). It reads
//! analyses and the transfer problem, never the pipeline, so the pipeline can call it
//! without a cycle.
//!
//! The analogy (issue: locomotion): B' walks as much faster or slower than B as A'
//! walks than A, `speed(B')/speed(B) = speed(A')/speed(A)`, with speeds measured as
//! walking speeds (the root's over the ground, or for a clip in place the sweep of its
//! stance feet), and B' steps at `cadence(B) · cadence(A')/cadence(A)`. When A' walks
//! in place B' walks in place at its analogous treadmill speed; travel is never
//! invented from nothing, nor lost.

pub mod gait;
pub mod planting;
pub mod retime;
pub mod segments;

use crate::character::{rotate_ground, ClipAnalysis};
use crate::markers::MarkerSet;
use crate::skeleton::Skeleton;
use gait::{find_feet, measure, Gait, Measure};
use nalgebra::DMatrix;
use retime::{Retiming, TimeWarp};
use serde::{Deserialize, Serialize};

/// How B''s root moves over the ground.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Travel {
    /// ALGORITHM.md §6: A''s ground velocity frame by frame, scaled by the ratio of B's
    /// to A's mean root speeds.
    Reference,
    /// Walking speeds in analogy (in-place clips measured by their stance feet), A''s
    /// velocity averaged over a stride so that B' does not lurge at A''s step rhythm,
    /// turning as A' turns; in place when A' is.
    #[default]
    Analogy,
}

impl Travel {
    /// The rule's name, as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Travel::Reference => "reference",
            Travel::Analogy => "analogy",
        }
    }
}

/// Whether B''s root carries its travel (root motion, as a game engine that moves the
/// character by its animation wants) or stays in place (an in-place loop, as a game
/// engine that moves the character's capsule itself wants). In place, the planted feet
/// sweep back at the speed the analogy asks, and the report gives that speed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RootMotion {
    /// As B: in place when B's own walk is in place (a game loop) or when A' walks in
    /// place, else travelling.
    #[default]
    Auto,
    /// The root travels, even when B's example is in place (not when A' walks in place:
    /// A' then has no speed to travel at).
    Travel,
    /// The root stays in place; the feet sweep at the analogy's speed.
    InPlace,
}

impl RootMotion {
    /// The option's name, as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            RootMotion::Auto => "auto",
            RootMotion::Travel => "travel",
            RootMotion::InPlace => "in-place",
        }
    }
}

/// The clips the plan is made from.
pub struct GaitInputs<'a> {
    /// Q_A analysed.
    pub source: &'a ClipAnalysis,
    /// A's markers.
    pub source_markers: &'a MarkerSet,
    /// A's skeleton.
    pub source_skeleton: &'a Skeleton,
    /// Q_A' analysed.
    pub source_new: &'a ClipAnalysis,
    /// Q_B analysed, when B has an example motion.
    pub target: Option<&'a ClipAnalysis>,
    /// B's markers.
    pub target_markers: &'a MarkerSet,
    /// B's skeleton.
    pub target_skeleton: &'a Skeleton,
    /// B's markers in its rest (or mean) pose, travel frame / h, one column: where its
    /// feet are found when it has no example motion.
    pub target_rest_markers: DMatrix<f64>,
}

/// How B' will step and travel, decided before the solve.
#[derive(Clone, Debug)]
pub struct LocomotionPlan {
    /// The timing applied (frame by frame when the requested one was not possible).
    pub retiming: Retiming,
    /// The travel rule applied.
    pub travel: Travel,
    /// Why the requested timing or travel could not be applied as asked.
    pub notes: Vec<String>,
    /// Which frame of Q_A' each frame of B' is made from.
    pub warp: TimeWarp,
    /// Gait of Q_A.
    pub source: Gait,
    /// Gait of Q_A'.
    pub source_new: Gait,
    /// Gait of Q_B, when B has an example motion.
    pub target: Option<Gait>,
    /// B's foot markers.
    pub feet: Vec<usize>,
    /// How B's feet step (duty, clearance) and B''s stride period.
    pub stepping: planting::Stepping,
    /// A's feet, for measuring A and A'.
    pub source_feet: Vec<usize>,
    /// Per output frame: the ground velocity B' walks at (B's travel frame, h_B/s).
    /// When `in_place` it is the treadmill's: the feet sweep at it, the root stays.
    pub velocity: Vec<[f64; 2]>,
    /// Per output frame, the heading change since the first frame (radians).
    pub turn: Vec<f64>,
    /// B' walks in place (as A' does, as B does, or as asked): the root stays, the feet
    /// sweep.
    pub in_place: bool,
    /// The root motion asked for.
    pub root_motion: RootMotion,
    /// speed(A')/speed(A): what speed(B')/speed(B) should be.
    pub speed_ratio_target: Measure,
    /// cadence(A')/cadence(A): what cadence(B')/cadence(B) should be.
    pub cadence_ratio_target: Measure,
}

impl LocomotionPlan {
    /// The plan for B' from the clips' gaits and the timing and travel asked for; what
    /// cannot be done as asked falls back (frame by frame, §6's travel) with a note.
    pub fn new(
        inputs: &GaitInputs,
        retiming: Retiming,
        travel: Travel,
        root_motion: RootMotion,
    ) -> LocomotionPlan {
        let mut notes = Vec::new();
        let source_feet = find_feet(
            inputs.source_skeleton,
            inputs.source_markers,
            &inputs.source.markers,
        );
        let feet = find_feet(
            inputs.target_skeleton,
            inputs.target_markers,
            inputs
                .target
                .map_or(&inputs.target_rest_markers, |b| &b.markers),
        );
        let source = measure(inputs.source, inputs.source_markers, &source_feet);
        let source_new = measure(inputs.source_new, inputs.source_markers, &source_feet);
        let target = inputs
            .target
            .map(|b| measure(b, inputs.target_markers, &feet));
        let mut stepping = match inputs.target {
            Some(b) => planting::Stepping::of_example(
                &feet
                    .iter()
                    .map(|&f| b.markers.row(3 * f + 1).iter().copied().collect())
                    .collect::<Vec<_>>(),
                &b.body_dofs,
            ),
            None => planting::Stepping::default(),
        };
        let a2 = inputs.source_new;
        let fps = a2.fps;
        let frames = |g: &Gait| g.period_secs.value.map(|p| p * fps);
        let periods = (
            frames(&source),
            frames(&source_new),
            target.as_ref().and_then(frames),
        );
        // A' as a game loop: its cycle in frames (`None` for a take).
        let a2_cycle = source_new
            .looped
            .then(|| gait::loop_length_frames(&a2.markers))
            .flatten();
        let (applied, warp) = match (retiming, periods) {
            (Retiming::FrameByFrame, _) => (Retiming::FrameByFrame, TimeWarp::identity(a2.frames)),
            (_, (Some(pa), Some(pa2), Some(pb))) => {
                // A game loop as A' gives a B' that is one whole cycle of its own, so
                // that it tiles as A' does (issue 20: no pop at the seam).
                let looped = a2_cycle
                    .filter(|_| retiming == Retiming::KeepDuration)
                    .and_then(|cycle| TimeWarp::looped(a2.frames, cycle, pa / pb));
                let warp =
                    looped.unwrap_or_else(|| TimeWarp::new(retiming, a2.frames, pa2, pa / pb));
                (retiming, warp)
            }
            (_, (pa, pa2, pb)) => {
                let missing: Vec<&str> = [(pa, "A"), (pa2, "A'"), (pb, "B")]
                    .iter()
                    .filter(|(p, _)| p.is_none())
                    .map(|(_, n)| *n)
                    .collect();
                notes.push(format!(
                    "B' steps at A''s timing (frame by frame): no stride period in {}{}",
                    missing.join(", "),
                    if inputs.target.is_none() {
                        " (B has no example motion)"
                    } else {
                        ""
                    }
                ));
                (Retiming::FrameByFrame, TimeWarp::identity(a2.frames))
            }
        };
        stepping.period = periods.1.map(|p| p / warp.rate);
        let speed_ratio_target = source_new
            .speed_h_per_sec
            .ratio(&source.speed_h_per_sec, "speed(A')/speed(A)");
        let cadence_ratio_target = source_new
            .cadence_hz
            .ratio(&source.cadence_hz, "cadence(A')/cadence(A)");
        let turn_a2: Vec<f64> = a2.heading.iter().map(|h| h - a2.heading[0]).collect();
        let turn = warp.path(&turn_a2);
        let (velocity, in_place) = match travel {
            Travel::Reference => (reference_velocity(inputs, &warp), false),
            Travel::Analogy => analogy_velocity(
                inputs,
                &warp,
                &source,
                &source_new,
                target.as_ref(),
                a2_cycle,
                &mut notes,
            ),
        };
        let b_in_place = target.as_ref().is_some_and(|b| b.in_place);
        let keep_in_place = match root_motion {
            RootMotion::Auto => b_in_place && travel == Travel::Analogy,
            RootMotion::Travel => false,
            RootMotion::InPlace => true,
        };
        let in_place = if keep_in_place && !in_place {
            let speed = mean_speed(&velocity);
            notes.push(format!(
                "B' stays in place{}: its root motion is taken out, and its stance feet sweep at \
                 the analogy's {speed:.2} h/s ({})",
                if root_motion == RootMotion::InPlace {
                    " as asked"
                } else {
                    ", as B's own walk does"
                },
                "`--root-motion` travels instead"
            ));
            true
        } else {
            in_place
        };
        LocomotionPlan {
            retiming: applied,
            travel,
            notes,
            warp,
            source,
            source_new,
            target,
            feet,
            stepping,
            source_feet,
            velocity,
            turn,
            in_place,
            root_motion,
            speed_ratio_target,
            cadence_ratio_target,
        }
    }

    /// The root's ground position (file units) and heading per output frame, and
    /// the path the feet are planted along (the same, unless B' walks in place).
    pub fn root_path(&self, h: f64, fps: f64, travel_angle: f64) -> RootPath {
        let mut walked = Vec::with_capacity(self.velocity.len());
        let mut pos = [0.0, 0.0];
        for (t, v) in self.velocity.iter().enumerate() {
            walked.push(pos);
            let w = rotate_ground(*v, self.turn[t]);
            pos = [pos[0] + w[0] * h / fps, pos[1] + w[1] * h / fps];
        }
        let ground = if self.in_place {
            vec![[0.0, 0.0]; walked.len()]
        } else {
            walked.clone()
        };
        RootPath {
            ground,
            feet_path: walked,
            heading: self.turn.iter().map(|t| travel_angle + t).collect(),
        }
    }

    /// The mean ground speed B' walks at (h_B/s): its root's when it travels, its
    /// stance feet's sweep when it stays in place.
    pub fn walking_speed_h_per_sec(&self) -> f64 {
        mean_speed(&self.velocity)
    }
}

/// The mean magnitude of ground velocities.
fn mean_speed(velocity: &[[f64; 2]]) -> f64 {
    velocity.iter().map(|v| v[0].hypot(v[1])).sum::<f64>() / velocity.len().max(1) as f64
}

/// Where B''s root goes, and the path its planted feet hold still on.
pub struct RootPath {
    /// The root's ground position per output frame (file units, world).
    pub ground: Vec<[f64; 2]>,
    /// The path the planted feet hold still on: `ground`, unless B' walks in place.
    pub feet_path: Vec<[f64; 2]>,
    /// The heading per output frame (radians, world).
    pub heading: Vec<f64>,
}

/// u_B'(t) = u_A'(t) · (mean speed of B / mean speed of A), travel frame, h/s.
fn reference_velocity(inputs: &GaitInputs, warp: &TimeWarp) -> Vec<[f64; 2]> {
    let speed_a = inputs.source.mean_speed_h_per_sec();
    let ratio = match inputs.target {
        Some(b) if speed_a > 1e-9 => b.mean_speed_h_per_sec() / speed_a,
        _ => 1.0,
    };
    warp.path(&inputs.source_new.ground_velocity)
        .iter()
        .map(|u| [u[0] * ratio, u[1] * ratio])
        .collect()
}

fn analogy_velocity(
    inputs: &GaitInputs,
    warp: &TimeWarp,
    source: &Gait,
    source_new: &Gait,
    target: Option<&Gait>,
    a2_cycle: Option<usize>,
    notes: &mut Vec<String>,
) -> (Vec<[f64; 2]>, bool) {
    let frames = warp.frames();
    // speed(B') / speed(A'), h_B/s per h_A/s.
    let scale = match (
        target.and_then(|b| b.speed_h_per_sec.value),
        source.speed_h_per_sec.value,
    ) {
        (Some(b), Some(a)) if a > 1e-6 => b / a,
        (None, _) if inputs.target.is_none() => {
            notes.push(
                "B has no example motion: B' walks as fast as A' in body heights per second".into(),
            );
            1.0
        }
        _ => {
            notes.push(
                "no walking speed in A or B: B' walks as fast as A' in body heights per second"
                    .into(),
            );
            1.0
        }
    };
    let speed_a2 = source_new.speed_h_per_sec.value.unwrap_or(0.0);
    if source_new.in_place {
        notes.push(format!(
            "A' walks in place: so does B' (its stance feet sweep at {:.2} h/s)",
            speed_a2 * scale
        ));
        return (vec![[0.0, speed_a2 * scale]; frames], true);
    }
    let a2 = inputs.source_new;
    let half = source_new
        .period_secs
        .value
        .map_or((0.5 * a2.fps) as usize, |p| {
            (p * a2.fps / 2.0).round() as usize
        });
    // Over a stride, around the loop when A' is one (the ends of a game loop have no
    // frames beyond them to average with: the loop's own other end is their neighbour).
    let cycle = a2_cycle.filter(|&n| n >= 2 && n <= a2.ground_velocity.len());
    let smoothed = match cycle {
        Some(n) => gait::smoothed_cyclic(&a2.ground_velocity, half, n),
        None => gait::smoothed(&a2.ground_velocity, half),
    };
    let averaged: Vec<[f64; 2]> = smoothed
        .iter()
        .map(|v| [v[0] * scale, v[1] * scale])
        .collect();
    (warp.path(&averaged), false)
}
