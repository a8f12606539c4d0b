//! Foot planting (ALGORITHM.md §8: "a small IK clean-up"), after the root has its
//! path. Each contact of a foot of Q_B' is pinned to one place on the floor, its mean
//! position over the contact along the path B' travels, so the legs sweep back under
//! the moving body at the travel speed (stride length = speed / cadence) even where
//! v + F n swings them less. Between two contacts the correction is blended from the
//! one that ends to the one that begins, so the swing carries the foot forward without
//! a jump. A damped least-squares IK on each leg's last joints that move the foot (hip
//! to toe) reaches the targets, with ankle and toe turning no faster than B's own;
//! pose-constrained DOFs are left alone. Nothing here knows names.

use crate::limits::JointLimits;
use crate::measures::CONTACT_HEIGHT_H;
use crate::transfer::kinematics::{BodyKinematics, FrameKinematics};
use crate::transfer::problem::DofConstraint;
use glam::{DQuat, DVec3};
use nalgebra::{DMatrix, DVector};

/// The joints nearest a foot that move it and that its IK may turn: hip, knee, ankle
/// and toe of a foot marked at the toe's tip.
const LEG_JOINTS: usize = 4;
/// A leg joint nearer the foot than this share of the leg's top joint's distance is on
/// a short lever (an ankle, a toe): reaching through it takes large turns.
const SHORT_LEVER_SHARE: f64 = 0.3;
/// In a frame, a DOF on a short lever turns at most this many times B's fastest turn
/// of it...
const STEP_MARGIN: f64 = 1.2;
/// ... or this much (radians, 5°), or as fast as the solve turns it, whichever is most.
const MIN_STEP_RAD: f64 = 0.087;
const IK_ITERATIONS: usize = 12;
/// Levenberg damping of each IK step.
const IK_DAMPING: f64 = 1e-3;
/// A leg whose DOFs move less than this in an IK step (radians) is done for the frame.
const IK_MIN_STEP: f64 = 1e-6;
/// Weight of the pull back to the solved pose (per DOF, against h² of foot error): it
/// fixes the legs' redundant directions, so the answer does not depend on the start.
const IK_POSE_PULL: f64 = 1e-4;
/// Largest change of one DOF in one IK step (radians): no flips through a singular,
/// stretched leg.
const IK_MAX_STEP: f64 = 0.2;
/// A foot is in contact below its own lowest height plus this multiple of the contact
/// height, so a paw that never quite reaches the common floor still plants.
const PIN_MARGIN: f64 = 2.0;
/// A marker the IK moves may dip this far (h) below the floor before it is lifted.
const FLOOR_SLACK_H: f64 = 1e-3;
/// Contacts shorter than this (frames) are not pinned.
const MIN_CONTACT_FRAMES: usize = 3;
/// A stance frame whose foot the IK leaves farther than this (h) from its anchor is
/// out of the leg's reach: the contact is shortened there and planned again, at most
/// `MAX_TRIM_PASSES` times.
const REACH_TOLERANCE_H: f64 = 0.01;
const MAX_TRIM_PASSES: usize = 3;
/// A foot whose fore-aft range is below this (h) does not sweep: its height decides
/// its contacts.
const MIN_SWEEP_H: f64 = 0.03;

/// Where B' is, frame by frame: the root's ground position (file units), heading
/// (radians, world) and the constants that turn travel-frame points into the world.
pub struct Path<'a> {
    /// The root's ground position per frame (file units, world).
    pub ground: &'a [[f64; 2]],
    /// The heading per frame (radians, world).
    pub heading: &'a [f64],
    /// Body scale h_B (file units).
    pub h: f64,
    /// B's travel angle (radians about +Y), from its travel frame to the world.
    pub travel_angle: f64,
}

impl Path<'_> {
    /// Horizontal world position (units of h) of a travel-frame point at frame t.
    fn to_world(&self, t: usize, x: DVec3) -> [f64; 2] {
        let r = DQuat::from_rotation_y(self.heading[t] - self.travel_angle) * x;
        [
            r.x + self.ground[t][0] / self.h,
            r.z + self.ground[t][1] / self.h,
        ]
    }

    fn to_travel(&self, t: usize, w: [f64; 2], y: f64) -> DVec3 {
        let x = DQuat::from_rotation_y(self.travel_angle - self.heading[t])
            * DVec3::new(
                w[0] - self.ground[t][0] / self.h,
                0.0,
                w[1] - self.ground[t][1] / self.h,
            );
        DVec3::new(x.x, y, x.z)
    }
}

/// The contacts of one foot: half-open frame ranges. With `duty` (the share of the
/// time the foot is down in B's own gait) and the stride `period` of B' (frames), the
/// foot is down in the lowest `duty` of the frames of each stride around it, so B'
/// keeps B's rhythm of support even where v + F n lifts the paws less or their height
/// drifts; otherwise, below its lowest height plus `PIN_MARGIN` contact heights.
pub fn contacts(heights: &[f64], duty: Option<f64>, period: Option<f64>) -> Vec<(usize, usize)> {
    let k = heights.len();
    let mut sorted = heights.to_vec();
    sorted.sort_by(f64::total_cmp);
    let Some(&lowest) = sorted.get(k / 20) else {
        return Vec::new();
    };
    let down: Vec<bool> = match (duty, period) {
        (Some(d), Some(p)) if p >= 4.0 => {
            let half = (p / 2.0).round() as usize;
            (0..k)
                .map(|t| {
                    let (a, b) = (t.saturating_sub(half), (t + half).min(k - 1));
                    let mut window = heights[a..=b].to_vec();
                    window.sort_by(f64::total_cmp);
                    let q =
                        window[((window.len() - 1) as f64 * d.clamp(0.0, 1.0)).round() as usize];
                    heights[t] < q || heights[t] <= window[0]
                })
                .collect()
        }
        _ => heights
            .iter()
            .map(|&y| y < lowest + PIN_MARGIN * CONTACT_HEIGHT_H)
            .collect(),
    };
    // A lift shorter than half of B's swing is a wobble within one stance, not a step.
    let min_swing = match (duty, period) {
        (Some(d), Some(p)) => (0.5 * (1.0 - d) * p).max(1.0),
        _ => 1.0,
    };
    let mut out: Vec<(usize, usize)> = Vec::new();
    let mut t = 0;
    while t < k {
        if !down[t] {
            t += 1;
            continue;
        }
        let start = t;
        while t < k && down[t] {
            t += 1;
        }
        match out.last_mut() {
            Some(last) if ((start - last.1) as f64) < min_swing => last.1 = t,
            _ => out.push((start, t)),
        }
    }
    out.retain(|&(a, b)| b - a >= MIN_CONTACT_FRAMES);
    out
}

/// The contacts of one foot of B' from how it sweeps: a foot is down while it moves
/// back under the body, so each stride's contact is centred where the foot moves back
/// fastest (relative to the body, along the travel direction `fore_aft`) and lasts
/// `duty` of the stride `period`, as in B's own gait. There is one contact a stride, a
/// period apart, each free to move a quarter period: a stride whose sweep is weak
/// keeps its step. `None` when the foot does not sweep fore and aft (then its height
/// decides, `contacts`).
pub fn contacts_by_sweep(fore_aft: &[f64], duty: f64, period: f64) -> Option<Vec<(usize, usize)>> {
    let k = fore_aft.len();
    if k < 5 || period < 4.0 {
        return None;
    }
    let range = fore_aft.iter().copied().fold(f64::MIN, f64::max)
        - fore_aft.iter().copied().fold(f64::MAX, f64::min);
    if range < MIN_SWEEP_H {
        return None;
    }
    let velocity: Vec<f64> = (0..k)
        .map(|t| {
            let (a, b) = (t.saturating_sub(2), (t + 2).min(k - 1));
            (fore_aft[b] - fore_aft[a]) / (b - a) as f64
        })
        .collect();
    let fastest = velocity.iter().copied().fold(0.0, f64::min);
    if fastest >= 0.0 {
        return None;
    }
    // One step a stride, at B''s rhythm: the strides' centres lie a period apart, each
    // free to move a quarter of a period to where the foot sweeps back fastest. The
    // phase is the one whose centres sweep back fastest in all.
    let window = (0.25 * period).round() as isize;
    let centre_near = |at: f64| -> Option<usize> {
        let c = at.round() as isize;
        (c - window..=c + window)
            .filter(|&t| t >= 0 && (t as usize) < k)
            .map(|t| t as usize)
            .min_by(|&a, &b| velocity[a].total_cmp(&velocity[b]))
    };
    let grid = |phase: f64| -> Vec<usize> {
        let mut at = phase - period * (phase / period).floor();
        let mut out = Vec::new();
        while at < k as f64 + 0.5 * period {
            if let Some(c) = centre_near(at) {
                if out.last() != Some(&c) {
                    out.push(c);
                }
            }
            at += period;
        }
        out
    };
    let score = |centres: &[usize]| centres.iter().map(|&c| velocity[c]).sum::<f64>();
    let steps = period.ceil() as usize;
    let mut centres = (0..steps)
        .map(|o| grid(o as f64))
        .min_by(|a, b| score(a).total_cmp(&score(b)))
        .unwrap_or_default();
    // A centre where the foot does not sweep back at all (the end of the clip cut
    // through a swing) is no stance.
    centres.retain(|&c| velocity[c] < 0.0);
    if centres.is_empty() {
        return None;
    }
    let half = 0.5 * duty.clamp(0.05, 0.95) * period;
    let min_swing = ((1.0 - duty) * period).max(1.0).round() as usize;
    let mut spans: Vec<(usize, usize)> = centres
        .iter()
        .map(|&c| {
            let a = (c as f64 - half).round().max(0.0) as usize;
            let b = ((c as f64 + half).round() as usize + 1).min(k);
            (a, b)
        })
        .collect();
    // Neighbouring strides keep a swing between them.
    for i in 1..spans.len() {
        let (prev_end, next_start) = (spans[i - 1].1, spans[i].0);
        if next_start < prev_end + min_swing {
            let middle = (prev_end + next_start) / 2;
            spans[i - 1].1 = middle.saturating_sub(min_swing / 2).max(spans[i - 1].0 + 1);
            spans[i].0 = (middle + min_swing.div_ceil(2)).min(spans[i].1 - 1);
        }
    }
    spans.retain(|&(a, b)| b > a + MIN_CONTACT_FRAMES);
    Some(spans)
}

fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// How B's own feet step, per foot: what B' copies.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Stepping {
    /// Share of the time each foot is down in B's gait.
    pub duty: Vec<Option<f64>>,
    /// How high each foot lifts in B's swings (median apex above its stance, h).
    pub clearance: Vec<Option<f64>>,
    /// Stride period of B' (its frames).
    pub period: Option<f64>,
    /// Per body DOF, its largest change from one frame to the next in B's example
    /// (B' is at the same rate; empty without an example).
    pub dof_step: Vec<f64>,
}

impl Stepping {
    /// Measured on B's example: `heights[f]` is foot f's height per frame (h), `dofs`
    /// its body DOFs (d × K).
    pub fn of_example(heights: &[Vec<f64>], dofs: &DMatrix<f64>) -> Stepping {
        let mut s = Stepping {
            dof_step: dofs
                .row_iter()
                .map(|r| {
                    r.iter()
                        .zip(r.iter().skip(1))
                        .map(|(a, b)| (b - a).abs())
                        .fold(0.0, f64::max)
                })
                .collect(),
            ..Stepping::default()
        };
        for y in heights {
            let (duty, clearance) = foot_steps(y);
            s.duty.push(duty);
            s.clearance.push(clearance);
        }
        s
    }
}

/// One foot's share of the time down and its clearance (median apex above its stance)
/// in B's example, from its height per frame (h); `None` for a clearance when it never
/// swings between contacts.
pub fn foot_steps(y: &[f64]) -> (Option<f64>, Option<f64>) {
    let spans = contacts(y, None, None);
    let down: usize = spans.iter().map(|c| c.1 - c.0).sum();
    let duty = Some(down as f64 / y.len().max(1) as f64);
    let stance = spans
        .iter()
        .flat_map(|&(a, b)| y[a..b].iter().copied())
        .fold(f64::INFINITY, f64::min);
    let apex =
        |from: usize, to: usize| y[from..to].iter().copied().fold(f64::MIN, f64::max) - stance;
    let mut apexes: Vec<f64> = spans.windows(2).map(|w| apex(w[0].1, w[1].0)).collect();
    // One contact in the clip (a single-cycle loop): its swing is what lies around it,
    // before and after, which the loop joins across its seam.
    if let ([(first, last)], true) = (spans.as_slice(), apexes.is_empty()) {
        let around = apex(0, *first).max(apex(*last, y.len()));
        if around > 0.0 {
            apexes.push(around);
        }
    }
    let clearance = (!apexes.is_empty()).then(|| {
        apexes.sort_by(f64::total_cmp);
        apexes[apexes.len() / 2]
    });
    (duty, clearance)
}

/// Pins planted feet of body DOFs `q` (d × K) walking along `path`. Returns the
/// corrected body DOFs, standing on B's floor.
pub fn plant_feet(
    kin: &BodyKinematics,
    q: &DMatrix<f64>,
    feet: &[usize],
    steps: &Stepping,
    path: &Path,
    constraints: &[DofConstraint],
    limits: Option<&JointLimits>,
) -> DMatrix<f64> {
    let k = q.ncols();
    if feet.is_empty() || k < 2 {
        return q.clone();
    }
    let mut fk = FrameKinematics::default();
    let mut heights: Vec<f64> = Vec::new();
    let original: Vec<Vec<DVec3>> = (0..k)
        .map(|t| {
            kin.forward(q.column(t).as_slice(), &mut fk);
            heights.extend(fk.markers.iter().map(|x| x.y));
            feet.iter().map(|&f| fk.markers[f]).collect()
        })
        .collect();
    heights.sort_by(f64::total_cmp);
    let floor = heights[((heights.len() - 1) as f64 * 0.02).round() as usize];
    let mut spans: Vec<Vec<(usize, usize)>> = (0..feet.len())
        .map(|fi| {
            let y: Vec<f64> = original.iter().map(|o| o[fi].y).collect();
            let duty = steps.duty.get(fi).copied().flatten();
            let fore_aft: Vec<f64> = original.iter().map(|o| o[fi].z).collect();
            match (duty, steps.period) {
                (Some(d), Some(p)) => contacts_by_sweep(&fore_aft, d, p),
                _ => None,
            }
            .unwrap_or_else(|| contacts(&y, duty, steps.period))
        })
        .collect();
    let legs = legs_of(kin, &q.column(0).clone_owned(), feet);
    // Per foot, the frames where a pose key holds its leg.
    let keyed: Vec<Vec<usize>> = legs
        .iter()
        .map(|leg| {
            constraints
                .iter()
                .filter(|c| c.frame < k && c.values.iter().any(|v| leg.dofs.contains(&v.0)))
                .map(|c| c.frame)
                .collect()
        })
        .collect();
    let plan = Plan {
        original: &original,
        path,
        floor,
        clearance: &steps.clearance,
        keyed: &keyed,
    };
    let mut out = q.clone();
    for pass in 0..=MAX_TRIM_PASSES {
        let offsets: Vec<Vec<Option<DVec3>>> = (0..feet.len())
            .map(|fi| plan.offsets(fi, &spans[fi]))
            .collect();
        let (planted, errors) = track(
            kin,
            q,
            &original,
            &offsets,
            floor,
            feet,
            &legs,
            constraints,
            limits,
            &steps.dof_step,
        );
        out = planted;
        // Where a leg cannot reach its anchor, the stance is shorter: its ends are
        // given to the swings around it, and the anchors are placed again.
        let mut trimmed = false;
        for (fi, foot_spans) in spans.iter_mut().enumerate() {
            for span in foot_spans.iter_mut() {
                // A frame a pose key holds stays in its contact: the key, not the
                // reach, decides where the foot is there.
                let bad = |t: usize| errors[fi][t] > REACH_TOLERANCE_H && !keyed[fi].contains(&t);
                while span.1 > span.0 + MIN_CONTACT_FRAMES && bad(span.0) {
                    span.0 += 1;
                    trimmed = true;
                }
                while span.1 > span.0 + MIN_CONTACT_FRAMES && bad(span.1 - 1) {
                    span.1 -= 1;
                    trimmed = true;
                }
            }
        }
        if !trimmed || pass == MAX_TRIM_PASSES {
            break;
        }
    }
    // Stand on the floor: B's ground is where its planted feet are.
    for t in 0..k {
        out[(0, t)] -= floor;
    }
    out
}

/// `plant_feet` for a B' that is one cycle of a loop (`cycle` frames; `q` has `cycle`
/// frames, or `cycle + 1` when its last repeats its first): the loop is planted tiled
/// three times, so that a contact or a swing across the seam is one, and the middle
/// cycle is kept; what still differs at the seam is spread over the cycle. B' then
/// tiles without a pop. `None` when `q` is not such a cycle.
#[allow(clippy::too_many_arguments)]
pub fn plant_feet_looped(
    kin: &BodyKinematics,
    q: &DMatrix<f64>,
    cycle: usize,
    feet: &[usize],
    steps: &Stepping,
    path: &Path,
    constraints: &[DofConstraint],
    limits: Option<&JointLimits>,
) -> Option<DMatrix<f64>> {
    let k = q.ncols();
    let repeats_first = k == cycle + 1;
    if cycle < 4 || !(k == cycle || repeats_first) || path.ground.len() < k {
        return None;
    }
    // One cycle's change of the path: to the repeated frame, else one step past the end.
    let step_past = |v: &[f64]| {
        if repeats_first {
            v[cycle] - v[0]
        } else {
            v[cycle - 1] - v[0] + (v[cycle - 1] - v[cycle - 2])
        }
    };
    let ground_x: Vec<f64> = path.ground.iter().map(|g| g[0]).collect();
    let ground_z: Vec<f64> = path.ground.iter().map(|g| g[1]).collect();
    let (dx, dz, dh) = (
        step_past(&ground_x),
        step_past(&ground_z),
        step_past(path.heading),
    );
    let tiled = 3 * cycle + usize::from(repeats_first);
    let at = |t: usize| (t % cycle, (t / cycle) as f64);
    let mut q3 = DMatrix::zeros(q.nrows(), tiled);
    let mut ground = Vec::with_capacity(tiled);
    let mut heading = Vec::with_capacity(tiled);
    for t in 0..tiled {
        let (i, c) = if t == tiled - 1 && repeats_first {
            (cycle, 2.0)
        } else {
            at(t)
        };
        q3.set_column(t, &q.column(i));
        let g = path.ground[i];
        ground.push([g[0] + c * dx, g[1] + c * dz]);
        heading.push(path.heading[i] + c * dh);
    }
    let tiled_path = Path {
        ground: &ground,
        heading: &heading,
        h: path.h,
        travel_angle: path.travel_angle,
    };
    // Pose constraints hold in the middle cycle.
    let shifted: Vec<DofConstraint> = constraints
        .iter()
        .map(|c| DofConstraint {
            frame: c.frame + cycle,
            ..c.clone()
        })
        .collect();
    let planted = plant_feet(kin, &q3, feet, steps, &tiled_path, &shifted, limits);
    let mut out = planted.columns(cycle, k).clone_owned();
    // The middle cycle ends where the next begins (tiled frame 2·cycle, which is also
    // its own repeated last frame); what is left of the seam (the trimming and the
    // IK's warm start differ a little between cycles) is spread over the cycle.
    let seam = out.column(0) - planted.column(2 * cycle);
    for t in 0..k {
        let s = t as f64 / cycle as f64 - 0.5;
        out.column_mut(t).axpy(s, &seam, 1.0);
    }
    Some(out)
}

/// What the targets of a foot are made from.
struct Plan<'a> {
    original: &'a [Vec<DVec3>],
    path: &'a Path<'a>,
    floor: f64,
    clearance: &'a [Option<f64>],
    /// Per foot, the frames a pose key holds its leg at.
    keyed: &'a [Vec<usize>],
}

impl Plan<'_> {
    /// Per frame, the travel-frame offset that takes the solved foot `fi` to its
    /// target: pinned to one anchor per contact, carried over the ground between them.
    fn offsets(&self, fi: usize, spans: &[(usize, usize)]) -> Vec<Option<DVec3>> {
        let (original, path, floor) = (self.original, self.path, self.floor);
        let mut row = vec![None; original.len()];
        // A contact's anchor is the foot's mean place over it; where a pose key holds
        // the leg within it, the place the key gives the foot (the key wins, and the
        // foot stays where it puts it rather than leaping to the mean the frame after).
        let keyed = self.keyed.get(fi).map_or(&[][..], Vec::as_slice);
        let anchors: Vec<[f64; 2]> = spans
            .iter()
            .map(|&(start, end)| {
                if let Some(&t) = keyed.iter().find(|&&t| (start..end).contains(&t)) {
                    return path.to_world(t, original[t][fi]);
                }
                let n = (end - start) as f64;
                (start..end).fold([0.0, 0.0], |a, s| {
                    let w = path.to_world(s, original[s][fi]);
                    [a[0] + w[0] / n, a[1] + w[1] / n]
                })
            })
            .collect();
        for (&(start, end), &anchor) in spans.iter().zip(&anchors) {
            for t in start..end {
                row[t] = Some(path.to_travel(t, anchor, floor) - original[t][fi]);
            }
        }
        blend_swings(&mut row, spans);
        let clearance = self.clearance.get(fi).copied().flatten().unwrap_or(0.0);
        for (i, pair) in spans.windows(2).enumerate() {
            let swing = Swing {
                from: anchors[i],
                to: anchors[i + 1],
                last_down: pair[0].1 - 1,
                next_down: pair[1].0,
                clearance,
                floor,
            };
            for t in swing.last_down + 1..swing.next_down {
                let target = swing.at(t, path, original[t][fi].y + row[t].unwrap_or_default().y);
                row[t] = Some(target - original[t][fi]);
            }
        }
        row
    }
}

/// The IK over the clip: each frame starts from the solved pose plus the previous
/// frame's correction, so the legs follow their targets continuously; the DOFs on a
/// leg's short levers turn at most `max_step` (B's fastest, per DOF; `STEP_MARGIN`,
/// `MIN_STEP_RAD`) from the frame before. Returns the corrected DOFs and, per foot and
/// frame, how far the foot stays from its target (h).
#[allow(clippy::too_many_arguments)]
fn track(
    kin: &BodyKinematics,
    q: &DMatrix<f64>,
    original: &[Vec<DVec3>],
    offsets: &[Vec<Option<DVec3>>],
    floor: f64,
    feet: &[usize],
    legs: &[Leg],
    constraints: &[DofConstraint],
    limits: Option<&JointLimits>,
    max_step: &[f64],
) -> (DMatrix<f64>, Vec<Vec<f64>>) {
    let k = q.ncols();
    let mut out = q.clone();
    let mut errors = vec![vec![0.0; k]; feet.len()];
    let mut correction = DVector::<f64>::zeros(q.nrows());
    let mut previous: Option<(DVector<f64>, DVector<f64>)> = None;
    let mut fk = FrameKinematics::default();
    for (t, mut column) in out.column_iter_mut().enumerate() {
        let targets: Vec<(usize, DVec3)> = offsets
            .iter()
            .enumerate()
            .filter_map(|(fi, row)| {
                row[t].map(|o| {
                    let mut x = original[t][fi] + o;
                    x.y = x.y.max(floor);
                    (fi, x)
                })
            })
            .collect();
        if targets.is_empty() {
            continue;
        }
        // A pose constraint at this frame wins over planting for the DOFs it holds.
        let held: Vec<usize> = constraints
            .iter()
            .filter(|c| c.frame == t)
            .flat_map(|c| c.values.iter().map(|v| v.0))
            .collect();
        let solved = column.clone_owned();
        let mut start = &solved + &correction;
        for &d in &held {
            start[d] = solved[d];
        }
        let mut planted = leg_ik(
            kin,
            &solved,
            &start,
            (&targets, floor),
            feet,
            legs,
            &held,
            limits,
        );
        // An ankle or a toe turns no faster than B's own fastest turn of it (with a
        // margin), or than the solve turns it: where the targets ask more of the leg
        // than it gives smoothly, the IK does not flip the foot from one frame to the
        // next to reach. A pose constraint's DOFs keep the value it gives.
        if let Some((solved_before, before)) = &previous {
            let mut limited = held.clone();
            let mut any = false;
            for &d in legs
                .iter()
                .flat_map(|l| &l.short)
                .filter(|d| !held.contains(d))
            {
                let own = (solved[d] - solved_before[d]).abs();
                let allowed = (STEP_MARGIN * max_step.get(d).copied().unwrap_or(f64::INFINITY))
                    .max(own)
                    .max(MIN_STEP_RAD);
                let clamped = planted[d].clamp(before[d] - allowed, before[d] + allowed);
                any |= clamped != planted[d];
                planted[d] = clamped;
                limited.push(d);
            }
            // Where one was held back, the hip and knee reach for what it no longer
            // does, with every short lever kept where the limit left it.
            if any {
                planted = leg_ik(
                    kin,
                    &solved,
                    &planted,
                    (&targets, floor),
                    feet,
                    legs,
                    &limited,
                    limits,
                );
            }
        }
        kin.forward(planted.as_slice(), &mut fk);
        for &(fi, x) in &targets {
            errors[fi][t] = (fk.markers[feet[fi]] - x).length();
        }
        correction = &planted - &solved;
        column.copy_from(&planted);
        previous = Some((solved, planted));
    }
    (out, errors)
}

/// Fills the frames between contacts: the offset eases from the end of one contact to
/// the start of the next (constant before the first and after the last).
fn blend_swings(row: &mut [Option<DVec3>], spans: &[(usize, usize)]) {
    let k = row.len();
    let Some(&(first, _)) = spans.first() else {
        return;
    };
    let last_end = spans.last().map_or(0, |s| s.1);
    let start_offset = row[first].unwrap_or_default();
    for slot in row.iter_mut().take(first) {
        *slot = Some(start_offset);
    }
    let end_offset = row[last_end - 1].unwrap_or_default();
    for slot in row.iter_mut().take(k).skip(last_end) {
        *slot = Some(end_offset);
    }
    for pair in spans.windows(2) {
        let (a, b) = (pair[0].1 - 1, pair[1].0);
        let (oa, ob) = (row[a].unwrap_or_default(), row[b].unwrap_or_default());
        for (t, slot) in row.iter_mut().enumerate().take(b).skip(a + 1) {
            let s = smoothstep((t - a) as f64 / (b - a) as f64);
            *slot = Some(oa + (ob - oa) * s);
        }
    }
}

/// A foot's way from one contact to the next: over the ground from the one anchor to
/// the other, easing out and in (so it neither slides as it lifts nor as it lands),
/// and lifted at least to B's own clearance at its middle (a half sine) or as high as
/// v + F n carries it.
struct Swing {
    from: [f64; 2],
    to: [f64; 2],
    last_down: usize,
    next_down: usize,
    clearance: f64,
    floor: f64,
}

impl Swing {
    /// The travel-frame target at frame t, given the height the blended solve gives.
    fn at(&self, t: usize, path: &Path, solved_height: f64) -> DVec3 {
        let u = (t - self.last_down) as f64 / (self.next_down - self.last_down) as f64;
        let s = smoothstep(u);
        let w = [
            self.from[0] + (self.to[0] - self.from[0]) * s,
            self.from[1] + (self.to[1] - self.from[1]) * s,
        ];
        let lift = self.floor + self.clearance * (std::f64::consts::PI * u).sin();
        path.to_travel(t, w, solved_height.max(lift))
    }
}

/// What the IK of one foot may move, and what that moves.
struct Leg {
    /// The rotational DOFs of `leg_dofs`.
    dofs: Vec<usize>,
    /// Those of `dofs` on a short lever, whose turn per frame is limited (`track`).
    short: Vec<usize>,
    /// The markers those DOFs move (the foot's, a toe past it, the knee's).
    markers: Vec<usize>,
}

/// Per foot, its `Leg`: the rotational DOFs its IK may move (`leg_dofs`) and the
/// markers they move.
fn legs_of(kin: &BodyKinematics, q: &DVector<f64>, feet: &[usize]) -> Vec<Leg> {
    let mut fk = FrameKinematics::default();
    kin.forward(q.as_slice(), &mut fk);
    leg_dofs(kin, &fk, feet)
        .into_iter()
        .map(|joints| {
            let dofs: Vec<usize> = joints.iter().flat_map(|(d, _)| d.clone()).collect();
            let short = joints
                .iter()
                .filter(|(_, short)| *short)
                .flat_map(|(d, _)| d.clone())
                .collect();
            let markers = (0..fk.markers.len())
                .filter(|&m| {
                    let mut moved = false;
                    kin.marker_jacobian(&fk, m, |d, _, axis| {
                        moved |= axis.is_some() && dofs.contains(&d);
                    });
                    moved
                })
                .collect();
            Leg {
                dofs,
                short,
                markers,
            }
        })
        .collect()
}

/// Per foot, the joints its IK may turn, each as its rotational DOFs and whether it
/// is on a short lever: the last `LEG_JOINTS` joints of its chain that move the foot
/// and that no other foot's chain shares (a leg moves, not the spine both legs hang
/// from; never the body root). A leg's last joints by count alone left out the hip of
/// a foot marked at the toe's tip, and the IK reached through ankle and toe instead,
/// turning them 60–115° in a frame.
fn leg_dofs(
    kin: &BodyKinematics,
    fk: &FrameKinematics,
    feet: &[usize],
) -> Vec<Vec<(std::ops::Range<usize>, bool)>> {
    let chains: Vec<Vec<(std::ops::Range<usize>, f64)>> = feet
        .iter()
        .map(|&f| {
            let mut v = Vec::new();
            kin.rotation_levers(fk, f, |dofs, lever| {
                // The body root's rotation (DOFs 1..4) belongs to the whole body.
                if dofs.start >= 4 {
                    v.push((dofs, lever));
                }
            });
            v
        })
        .collect();
    let shared = |dofs: &std::ops::Range<usize>| {
        chains
            .iter()
            .filter(|c| c.iter().any(|(d, _)| d == dofs))
            .count()
            > 1
    };
    chains
        .iter()
        .map(|chain| {
            // A joint at the foot's own place (an end joint) does not move it.
            let own: Vec<&(std::ops::Range<usize>, f64)> = chain
                .iter()
                .filter(|(dofs, lever)| *lever > 1e-6 && !shared(dofs))
                .collect();
            let leg = &own[own.len().saturating_sub(LEG_JOINTS)..];
            let length = leg.first().map_or(0.0, |j| j.1);
            leg.iter()
                .map(|(dofs, lever)| (dofs.clone(), *lever < SHORT_LEVER_SHARE * length))
                .collect()
        })
        .collect()
}

/// Damped Gauss–Newton on the leg DOFs so that each targeted foot reaches its target,
/// staying near the solved pose `solved`, with no marker the leg moves below `floor`;
/// starts from `start`. The legs' DOFs are
/// disjoint (`leg_dofs` keeps each foot's own) and below every shared joint, so the
/// system is block diagonal: each leg is solved on its own, and stops once its DOFs
/// move less than `IK_MIN_STEP` (after the joint limits' clamp).
#[allow(clippy::too_many_arguments)]
fn leg_ik(
    kin: &BodyKinematics,
    solved: &DVector<f64>,
    start: &DVector<f64>,
    (targets, floor): (&[(usize, DVec3)], f64),
    feet: &[usize],
    legs: &[Leg],
    held: &[usize],
    limits: Option<&JointLimits>,
) -> DVector<f64> {
    let mut q = start.clone();
    let mut fk = FrameKinematics::default();
    let mut moving = vec![true; targets.len()];
    let mut leg: Vec<(usize, DVec3)> = Vec::new();
    let mut rows: Vec<(usize, f64)> = Vec::new();
    for _ in 0..IK_ITERATIONS {
        if !moving.contains(&true) {
            break;
        }
        kin.forward(q.as_slice(), &mut fk);
        for (&(fi, target), moving) in targets.iter().zip(moving.iter_mut()) {
            if !*moving {
                continue;
            }
            let marker = feet[fi];
            leg.clear();
            kin.marker_jacobian(&fk, marker, |d, j, axis| {
                if axis.is_some() && legs[fi].dofs.contains(&d) && !held.contains(&d) {
                    leg.push((d, j));
                }
            });
            let r = fk.markers[marker] - target;
            let n = leg.len();
            let mut a = DMatrix::<f64>::zeros(n, n);
            let mut g = DVector::<f64>::zeros(n);
            for (i, &(di, ji)) in leg.iter().enumerate() {
                g[i] = ji.dot(r) + IK_POSE_PULL * (q[di] - solved[di]);
                for (j, &(_, jj)) in leg.iter().enumerate() {
                    a[(i, j)] = ji.dot(jj);
                }
                a[(i, i)] += IK_DAMPING + IK_POSE_PULL;
            }
            // Nothing the leg moves goes below the floor: a one-sided height residual
            // for each of its markers under it (a toe past a planted ankle, a paw's
            // tip), so the leg turns it up rather than through the ground.
            for &m in &legs[fi].markers {
                let x = fk.markers[m];
                if m == marker || x.y >= floor - FLOOR_SLACK_H {
                    continue;
                }
                rows.clear();
                kin.marker_jacobian(&fk, m, |d, j, axis| {
                    if axis.is_some() {
                        if let Some(i) = leg.iter().position(|&(dl, _)| dl == d) {
                            rows.push((i, j.y));
                        }
                    }
                });
                let ry = x.y - floor;
                for &(i, ji) in &rows {
                    g[i] += ji * ry;
                    for &(k, jk) in &rows {
                        a[(i, k)] += ji * jk;
                    }
                }
            }
            if n == 0 || g.norm() < 1e-9 {
                *moving = false;
                continue;
            }
            let Some(ch) = a.cholesky() else {
                *moving = false;
                continue;
            };
            let mut step = ch.solve(&g);
            let largest = step.amax();
            if largest > IK_MAX_STEP {
                step *= IK_MAX_STEP / largest;
            }
            let mut moved: f64 = 0.0;
            for (&(d, _), s) in leg.iter().zip(step.iter()) {
                let before = q[d];
                q[d] -= s;
                if let Some(l) = limits {
                    q[d] = l.clamp_dof(d, q[d]);
                }
                moved = moved.max((q[d] - before).abs());
            }
            *moving = moved >= IK_MIN_STEP;
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contacts_are_the_low_stretches() {
        let mut y = vec![0.3; 40];
        for v in y.iter_mut().take(15).skip(5) {
            *v = 0.0;
        }
        y[25] = 0.0; // too short to plant
        assert_eq!(contacts(&y, None, None), vec![(5, 15)]);
        // A one-frame wobble inside a stance does not split it.
        let mut strides: Vec<f64> = (0..80)
            .map(|t| if t % 20 < 12 { 0.0 } else { 0.3 })
            .collect();
        strides[25] = 0.3;
        assert_eq!(
            contacts(&strides, Some(0.6), Some(20.0)),
            vec![(0, 12), (20, 32), (40, 52), (60, 72)]
        );
        // In each stride of 20 frames, the lowest half.
        let wave: Vec<f64> = (0..60)
            .map(|t| (2.0 * std::f64::consts::PI * t as f64 / 20.0).sin() + 0.01 * t as f64)
            .collect();
        let spans = contacts(&wave, Some(0.5), Some(20.0));
        assert_eq!(spans.len(), 3, "{spans:?}");
        for (a, b) in spans {
            assert!((6..=12).contains(&(b - a)), "{a}..{b}");
        }
    }

    #[test]
    fn a_sweeping_foot_is_down_while_it_moves_back() {
        // z = −sin: the foot moves back fastest at t = 20 n.
        let z: Vec<f64> = (0..80)
            .map(|t| -0.2 * (2.0 * std::f64::consts::PI * t as f64 / 20.0).sin())
            .collect();
        let spans = contacts_by_sweep(&z, 0.6, 20.0).expect("it sweeps");
        assert!(spans.len() >= 3, "{spans:?}");
        for &(a, b) in &spans {
            // A contact the clip's ends cut short is centred off its stride.
            if a == 0 || b == 80 {
                continue;
            }
            let centre = (a + b - 1) as f64 / 2.0;
            let phase = centre % 20.0;
            assert!(!(1.5..=18.5).contains(&phase), "{spans:?}");
            assert!((10..=14).contains(&(b - a)), "{spans:?}");
        }
        assert_eq!(contacts_by_sweep(&[0.0; 80], 0.6, 20.0), None);
    }

    /// A stride whose back-sweep is weak still has its step, at the rhythm of the
    /// others: the solved foot of B' may barely sweep in one stride (the T-rex's did),
    /// and its contact went missing, leaving a swing two strides long (50 frames at a
    /// period of 45) and steps the judge found no period in.
    #[test]
    fn a_weak_stride_keeps_its_step() {
        let period = 20.0;
        let z: Vec<f64> = (0..100)
            .map(|t| {
                // The third stride (frames 40..60) sweeps a tenth as far.
                let amplitude = if (40..60).contains(&t) { 0.02 } else { 0.2 };
                -amplitude * (2.0 * std::f64::consts::PI * t as f64 / period).sin()
            })
            .collect();
        let spans = contacts_by_sweep(&z, 0.6, period).expect("it sweeps");
        let centres: Vec<f64> = spans
            .iter()
            .map(|&(a, b)| (a + b - 1) as f64 / 2.0)
            .collect();
        for pair in centres.windows(2) {
            let gap = pair[1] - pair[0];
            assert!((0.75 * period..=1.25 * period).contains(&gap), "{spans:?}");
        }
        assert!(
            centres.iter().any(|c| (35.0..=45.0).contains(c)),
            "the weak stride's step: {spans:?}"
        );
    }

    /// A single-cycle loop shows a foot's contact once; its swing is the rest of the
    /// clip, split by the seam. Its clearance was not measured, so B' dragged that foot
    /// along the ground (the casual man's right foot: 84 % of frames low, skating 0.92
    /// h/s).
    #[test]
    fn a_loop_with_one_contact_still_has_its_clearance() {
        let y: Vec<f64> = (0..40)
            .map(|t| {
                if (10..28).contains(&t) {
                    0.0
                } else {
                    // Up and down around the seam: highest at frames 0 and 39.
                    let u = if t < 10 { 10 - t } else { t - 27 } as f64;
                    0.3 * (u / 12.0).min(1.0)
                }
            })
            .collect();
        let s = Stepping::of_example(&[y], &DMatrix::zeros(1, 40));
        // The highest point of the swing, at the seam's far side (frame 39).
        let clearance = s.clearance[0].expect("the clearance is measured");
        assert!((clearance - 0.3).abs() < 1e-9, "{clearance}");
    }

    #[test]
    fn swings_blend_between_contacts() {
        let mut row = vec![None; 10];
        row[1] = Some(DVec3::X);
        row[2] = Some(DVec3::X);
        row[7] = Some(DVec3::Z);
        row[8] = Some(DVec3::Z);
        blend_swings(&mut row, &[(1, 3), (7, 9)]);
        assert_eq!(row[0], Some(DVec3::X));
        assert_eq!(row[9], Some(DVec3::Z));
        let mid = row[4].unwrap();
        assert!(mid.x > 0.5 && mid.z > 0.0 && mid.z < 0.5, "{mid}");
        assert!(row.iter().all(|o| o.is_some()));
    }
}
