//! What a clip's gait is, measured from its analysis alone (any rig, any take): its
//! feet, its stride period, how fast it travels or, in place, how fast its stance feet
//! sweep back, and how well its feet hold. The same rules measure A, A', B and B', so
//! that B''s numbers can be read against B's own.

use crate::character::ClipAnalysis;
use crate::markers::{MarkerKind, MarkerSet};
use crate::measures::CONTACT_HEIGHT_H;
use crate::skeleton::Skeleton;
use nalgebra::DMatrix;
use serde::Serialize;

/// A leaf whose median height is below this many h can be a foot.
pub const FOOT_HEIGHT_H: f64 = 0.25;
/// ... if it also comes this close to the ground (5th percentile of its height, h).
const FOOT_REACH_H: f64 = 0.1;
/// Leaves whose common ancestor is nearer than this (h, both of them) are one foot
/// (the toes of one paw, a heel and a toe).
const SAME_FOOT_H: f64 = 0.35;
/// Periods are searched between these (seconds).
const MIN_PERIOD_SECS: f64 = 0.25;
const MAX_PERIOD_SECS: f64 = 3.0;
/// A clip too short for two strides that does not tile is still taken as one cycle
/// when its end comes back to within this share of the farthest it goes from its first
/// frame (a game loop whose last key misses its first: the M2M horse's and dragon's
/// walks, 30 % and 37 %). A clip that goes one way (a start, a turn) ends far from
/// where it began.
const MAX_SEAM_SHARE: f64 = 0.5;
/// A clip whose root moves slower than this (h/s), or than this share of its stance
/// feet's sweep, walks in place.
pub const IN_PLACE_SPEED_H_PER_SEC: f64 = 0.05;
const IN_PLACE_SHARE_OF_SWEEP: f64 = 0.25;

/// A number, or why there is none.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Measure {
    /// The number; `None` (with `reason`) when it cannot be measured.
    pub value: Option<f64>,
    /// Why there is no number.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl Measure {
    /// A number.
    pub fn of(value: f64) -> Measure {
        Measure {
            value: Some(value),
            reason: None,
        }
    }

    /// No number, and why.
    pub fn none(reason: impl Into<String>) -> Measure {
        Measure {
            value: None,
            reason: Some(reason.into()),
        }
    }

    /// `value` when it is a finite number, else no number for `reason`.
    pub fn from_option(value: Option<f64>, reason: impl FnOnce() -> String) -> Measure {
        match value {
            Some(v) if v.is_finite() => Measure::of(v),
            _ => Measure::none(reason()),
        }
    }

    /// `self / other`, or why not.
    pub fn ratio(&self, other: &Measure, what: &str) -> Measure {
        match (self.value, other.value) {
            (Some(a), Some(b)) if b.abs() > 1e-9 => Measure::of(a / b),
            (Some(_), Some(_)) => Measure::none(format!("{what}: the denominator is zero")),
            _ => Measure::none(format!(
                "{what}: {}",
                self.reason
                    .clone()
                    .or_else(|| other.reason.clone())
                    .unwrap_or_default()
            )),
        }
    }
}

/// The feet of a character: leaf markers (end sites, or joints without children) that
/// sit low and reach the ground in `analysis`, one per foot. Decided from the motion
/// given (B's example, or its rest pose as a one-frame analysis), never from names.
pub fn find_feet(skeleton: &Skeleton, markers: &MarkerSet, analysis: &DMatrix<f64>) -> Vec<usize> {
    let k = analysis.ncols();
    if k == 0 {
        return Vec::new();
    }
    let has_marked_child = |j: usize| {
        markers.markers.iter().any(|m| {
            matches!(m.kind, MarkerKind::Joint | MarkerKind::EndSite)
                && skeleton.joints[m.joint].parent == Some(j)
        })
    };
    let height = |i: usize, q: f64| {
        let mut y: Vec<f64> = analysis.row(3 * i + 1).iter().copied().collect();
        percentile(&mut y, q)
    };
    let mut leaves: Vec<(usize, f64)> = markers
        .markers
        .iter()
        .enumerate()
        .filter(|(_, m)| match m.kind {
            MarkerKind::EndSite | MarkerKind::Tip => true,
            MarkerKind::Joint => !has_marked_child(m.joint),
            MarkerKind::Midpoint { .. } => false,
        })
        .map(|(i, _)| (i, height(i, 0.5)))
        .filter(|&(i, median)| median < FOOT_HEIGHT_H && height(i, 0.05) < FOOT_REACH_H)
        .collect();
    leaves.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    // Lowest first, so that each foot is represented by its lowest leaf.
    let mut feet: Vec<usize> = Vec::new();
    for (leaf, _) in leaves {
        let same = feet
            .iter()
            .any(|&f| same_foot(skeleton, markers, analysis, f, leaf));
        if !same {
            feet.push(leaf);
        }
    }
    feet.sort_unstable();
    feet
}

/// Whether two leaf markers belong to one foot: their nearest common joint is close to
/// both.
fn same_foot(
    skeleton: &Skeleton,
    markers: &MarkerSet,
    x: &DMatrix<f64>,
    a: usize,
    b: usize,
) -> bool {
    let ancestors = |mut j: usize| {
        let mut v = vec![j];
        while let Some(p) = skeleton.joints[j].parent {
            v.push(p);
            j = p;
        }
        v
    };
    let (pa, pb) = (
        ancestors(markers.markers[a].joint),
        ancestors(markers.markers[b].joint),
    );
    // A limb tip and its own leaf joint are one foot, however long the paw.
    if pa[0] == pb[0] {
        return true;
    }
    let Some(&common) = pa.iter().find(|j| pb.contains(j)) else {
        return false;
    };
    let Some(c) = markers
        .markers
        .iter()
        .position(|m| m.kind == MarkerKind::Joint && m.joint == common)
    else {
        return false;
    };
    let mean_distance = |i: usize| {
        (0..x.ncols())
            .map(|t| (x.fixed_view::<3, 1>(3 * i, t) - x.fixed_view::<3, 1>(3 * c, t)).norm())
            .sum::<f64>()
            / x.ncols() as f64
    };
    mean_distance(a) < SAME_FOOT_H && mean_distance(b) < SAME_FOOT_H
}

fn percentile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * q).round() as usize]
}

/// The stride period of a clip in frames (fractional), from the autocorrelation summed
/// over every centred marker coordinate: the first peak after it has gone negative.
/// `None` when the clip is not periodic (or shorter than two periods).
pub fn stride_period_frames(markers: &DMatrix<f64>, fps: f64) -> Option<f64> {
    let k = markers.ncols();
    let min_lag = ((MIN_PERIOD_SECS * fps).round() as usize).max(2);
    let max_lag = ((MAX_PERIOD_SECS * fps).round() as usize).min(k / 2);
    if k < 4 || max_lag <= min_lag + 1 {
        return None;
    }
    let mean = markers.column_mean();
    let centred: Vec<Vec<f64>> = (0..markers.nrows())
        .map(|r| (0..k).map(|t| markers[(r, t)] - mean[r]).collect())
        .collect();
    let r = |lag: usize| -> f64 {
        let s: f64 = centred
            .iter()
            .map(|x| (0..k - lag).map(|t| x[t] * x[t + lag]).sum::<f64>())
            .sum();
        s / (k - lag) as f64
    };
    let r0 = r(0);
    if r0 <= 1e-18 {
        return None;
    }
    let values: Vec<f64> = (0..=max_lag).map(|l| r(l) / r0).collect();
    let mut seen_negative = false;
    let mut best: Option<usize> = None;
    for lag in min_lag..max_lag {
        let v = values[lag];
        if v < 0.0 {
            seen_negative = true;
        }
        let is_peak = v >= values[lag - 1] && v >= values[lag + 1];
        if seen_negative && v > 0.3 && is_peak && best.is_none_or(|b| v > values[b]) {
            best = Some(lag);
        } else if let Some(b) = best {
            if v < values[b] - 0.2 {
                break;
            }
        }
    }
    let lag = best?;
    // Parabolic refinement of the peak.
    let (a, b, c) = (values[lag - 1], values[lag], values[lag + 1]);
    let denominator = a - 2.0 * b + c;
    let shift = if denominator.abs() > 1e-12 {
        (0.5 * (a - c) / denominator).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Some(lag as f64 + shift)
}

/// The loop length in frames of a game loop (one cycle or a few that end where they
/// start): the first return to the first frame (within 2 % of the farthest the clip
/// goes from it, once it has gone half that far), which is one cycle of a loop of
/// several and the cycle of one followed by a hold; else the whole clip when it tiles:
/// `k − 1` when its last frame repeats the first (a duplicated end key, within half
/// the median step between moving frames), `k` when the last frame is one ordinary
/// step before the first (within twice it). `None` for a clip that never comes back, or
/// does not move.
pub fn loop_length_frames(markers: &DMatrix<f64>) -> Option<usize> {
    let k = markers.ncols();
    if k < 4 {
        return None;
    }
    let distance = |a: usize, b: usize| (markers.column(a) - markers.column(b)).norm();
    // The median step among the frames that move (a hold has none).
    let mut steps: Vec<f64> = (0..k - 1)
        .map(|t| distance(t, t + 1))
        .filter(|&d| d > 1e-12)
        .collect();
    let step = percentile(&mut steps, 0.5);
    if step.is_nan() || step <= 1e-9 {
        return None;
    }
    // A cycle inside the clip (a loop of several cycles, or one cycle and then a hold,
    // as the farm cow's Walk): the first return to within 2 % of the farthest the clip
    // goes from its first frame, once it has gone half that far.
    let from_first: Vec<f64> = (0..k).map(|t| distance(t, 0)).collect();
    let far = from_first.iter().copied().fold(0.0, f64::max);
    let away = from_first.iter().position(|&d| d > 0.5 * far)?;
    if let Some(t) = (away..k - 1).find(|&t| from_first[t] <= 0.02 * far) {
        return Some(t);
    }
    let seam = from_first[k - 1];
    if seam <= 0.5 * step {
        Some(k - 1)
    } else if seam <= 2.0 * step {
        Some(k)
    } else {
        None
    }
}

/// The stride period (frames) of a clip that tiles with loop length `n`: the loop
/// holds a whole number m of strides, so the period is n/m for the largest m (at most
/// 4) whose circular autocorrelation at n/m is over 0.7, within the plausible periods.
fn loop_period_frames(markers: &DMatrix<f64>, n: usize, fps: f64) -> Option<f64> {
    let centred: Vec<Vec<f64>> = (0..markers.nrows())
        .map(|r| {
            let row: Vec<f64> = (0..n).map(|t| markers[(r, t)]).collect();
            let mean = row.iter().sum::<f64>() / n as f64;
            row.iter().map(|x| x - mean).collect()
        })
        .collect();
    let r = |lag: usize| -> f64 {
        centred
            .iter()
            .map(|x| (0..n).map(|t| x[t] * x[(t + lag) % n]).sum::<f64>())
            .sum()
    };
    let r0 = r(0);
    if r0 <= 1e-18 {
        return None;
    }
    let at = |lag: f64| {
        let (lo, a) = (lag.floor() as usize, lag.fract());
        ((1.0 - a) * r(lo % n) + a * r((lo + 1) % n)) / r0
    };
    let plausible = |p: f64| (MIN_PERIOD_SECS * fps..=MAX_PERIOD_SECS * fps).contains(&p);
    (1..=4)
        .rev()
        .map(|m| n as f64 / m as f64)
        .find(|&p| plausible(p) && (p == n as f64 || at(p) > 0.7))
}

/// The stride period in frames and whether it was found by taking the clip as a loop:
/// `stride_period_frames`, else, for a clip that tiles (`loop_length_frames`), its
/// loop length over the number of strides it holds.
pub fn stride_period_or_loop(markers: &DMatrix<f64>, fps: f64) -> Option<(f64, bool)> {
    if let Some(p) = stride_period_frames(markers, fps) {
        return Some((p, false));
    }
    let n = loop_length_frames(markers)?;
    loop_period_frames(markers, n, fps).map(|p| (p, true))
}

/// The stride period in frames of a clip that is one cycle of a loop whose end misses
/// its start (`MAX_SEAM_SHARE`), with that miss as a share of the clip's range: for a
/// clip that `stride_period_or_loop` finds no period in. `None` for a clip long enough
/// for two strides, one that does not move, or one that ends far from where it began.
pub fn seamed_cycle_frames(markers: &DMatrix<f64>, fps: f64) -> Option<(f64, f64)> {
    let k = markers.ncols();
    if k < 4 || k as f64 > 2.0 * MAX_PERIOD_SECS * fps {
        return None;
    }
    let distance = |a: usize| (markers.column(a) - markers.column(0)).norm();
    let far = (0..k).map(distance).fold(0.0, f64::max);
    if far <= 1e-9 {
        return None;
    }
    let share = distance(k - 1) / far;
    if share > MAX_SEAM_SHARE {
        return None;
    }
    loop_period_frames(markers, k, fps).map(|p| (p, share))
}

/// One foot's measures over a clip.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FootMeasures {
    /// The foot's marker.
    pub marker: String,
    /// Share of frames below the contact height (ALGORITHM.md §7).
    pub contact_share: f64,
    /// Mean horizontal speed while in contact (h/s), world frame.
    pub skate_h_per_sec: Measure,
    /// Lowest height over the clip (h above the ground).
    pub lowest_height_h: f64,
    /// Per frame, how fast the foot slides while in contact (h/s, the quantity
    /// `skate_h_per_sec` averages: its world speed, or in place its departure from the
    /// belt); `None` out of contact. Not in the report (the timeline draws it).
    #[serde(skip)]
    pub slide_h_per_sec: Vec<Option<f64>>,
}

/// The gait of one clip.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Gait {
    /// Stride period: seconds from one footfall of a foot to its next.
    pub period_secs: Measure,
    /// The clip was taken as a loop (it ends where it starts): its period is its length
    /// over the strides it holds.
    pub looped: bool,
    /// The clip was taken as one cycle although its end misses its start (a game loop
    /// whose last key does not meet its first): the miss, as a share of how far the
    /// clip goes from its first frame (`seamed_cycle_frames`). Its own motion is then
    /// read forth and back, not around, so the miss does not pop. Left out of the
    /// report when the clip is not such a cycle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seam_share: Option<f64>,
    /// Strides per second.
    pub cadence_hz: Measure,
    /// Mean speed of the root over the ground, averaged over a stride (h/s).
    pub root_speed_h_per_sec: f64,
    /// Mean speed of the stance feet relative to the root (h/s): the walking speed of
    /// a treadmill clip.
    pub stance_sweep_h_per_sec: Measure,
    /// The clip does not travel (its root stays put while its feet step, or nothing
    /// moves).
    pub in_place: bool,
    /// Walking speed: the root's when it travels, the stance feet's sweep in place.
    pub speed_h_per_sec: Measure,
    /// Speed × period (h).
    pub stride_length_h: Measure,
    /// Each foot found, measured.
    pub feet: Vec<FootMeasures>,
    /// Mean skate over the feet that touch the ground (h/s).
    /// (In place, against the treadmill: the stance feet's departure from their mean
    /// stance velocity.)
    pub foot_skate_h_per_sec: Measure,
    /// Feet that touch the ground somewhere in the clip.
    pub feet_in_contact: usize,
    /// The lowest any foot goes (h above the ground).
    pub lowest_foot_h: Measure,
}

/// Box average over `half` frames either side.
pub(crate) fn smoothed(v: &[[f64; 2]], half: usize) -> Vec<[f64; 2]> {
    let k = v.len();
    (0..k)
        .map(|t| {
            let (a, b) = (t.saturating_sub(half), (t + half).min(k - 1));
            let n = (b - a + 1) as f64;
            (a..=b).fold([0.0, 0.0], |s, i| [s[0] + v[i][0] / n, s[1] + v[i][1] / n])
        })
        .collect()
}

/// `smoothed` for a loop of `cycle` frames (the frames from `cycle` on repeat the
/// first): the window wraps around the loop.
pub(crate) fn smoothed_cyclic(v: &[[f64; 2]], half: usize, cycle: usize) -> Vec<[f64; 2]> {
    let half = half.min(cycle.saturating_sub(1) / 2);
    let n = (2 * half + 1) as f64;
    (0..v.len())
        .map(|t| {
            (0..=2 * half).fold([0.0, 0.0], |s, i| {
                let j = (t % cycle + cycle + i - half) % cycle;
                [s[0] + v[j][0] / n, s[1] + v[j][1] / n]
            })
        })
        .collect()
}

/// Measures the gait of an analysed clip on its character's markers, with the feet
/// given (from `find_feet` on the character's example).
pub fn measure(analysis: &ClipAnalysis, markers: &MarkerSet, feet: &[usize]) -> Gait {
    let fps = analysis.fps;
    let k = analysis.frames;
    let (found, seam_share) = match stride_period_or_loop(&analysis.markers, fps) {
        Some(found) => (Some(found), None),
        None => match seamed_cycle_frames(&analysis.markers, fps) {
            Some((p, share)) => (Some((p, false)), Some(share)),
            None => (None, None),
        },
    };
    let period = found.map(|(p, _)| p);
    let looped = found.is_some_and(|(_, l)| l);
    let period_secs = Measure::from_option(period.map(|p| p / fps), || {
        "no stride period: the clip is not periodic, shorter than two strides, and does not tile as a loop".into()
    });
    let half = period.map_or((0.5 * fps) as usize, |p| (p / 2.0).round() as usize);
    let root_speed = smoothed(&analysis.ground_velocity, half)
        .iter()
        .map(|v| v[0].hypot(v[1]))
        .sum::<f64>()
        / k.max(1) as f64;
    let x = &analysis.markers;
    let (mut sweep_sum, mut sweep_n) = (0.0, 0usize);
    let mut foot_measures = Vec::new();
    let (mut skate_sum, mut skate_n) = (0.0, 0usize);
    let mut lowest = f64::INFINITY;
    let world = world_ground_positions(analysis);
    // Per foot, its stance velocities in the travel frame (h/s): on a treadmill (an
    // in-place clip) a planted foot moves at the belt's speed, and its skate is how far
    // it strays from that.
    let mut stance_velocities: Vec<Vec<(usize, [f64; 2])>> = Vec::with_capacity(feet.len());
    for &f in feet {
        let mut stance_v = Vec::new();
        let mut slide = vec![None; k];
        let y: Vec<f64> = x.row(3 * f + 1).iter().copied().collect();
        let low = y.iter().copied().fold(f64::INFINITY, f64::min);
        lowest = lowest.min(low);
        let in_contact = |t: usize| y[t] < CONTACT_HEIGHT_H;
        let contact_frames = (0..k).filter(|&t| in_contact(t)).count();
        // Stance sweep from a per-foot floor, so that a foot that never quite reaches
        // the clip's ground still shows its stance.
        let mut sorted = y.clone();
        let floor = percentile(&mut sorted, 0.05);
        let (mut distance, mut time) = (0.0, 0.0);
        for t in 1..k {
            if in_contact(t - 1) && in_contact(t) {
                let (a, b) = (world[t - 1][f], world[t][f]);
                let step = (b[0] - a[0]).hypot(b[1] - a[1]);
                distance += step;
                time += 1.0 / fps;
                slide[t] = Some(step * fps);
                stance_v.push((
                    t,
                    [
                        (x[(3 * f, t)] - x[(3 * f, t - 1)]) * fps,
                        (x[(3 * f + 2, t)] - x[(3 * f + 2, t - 1)]) * fps,
                    ],
                ));
            }
            if y[t - 1] < floor + CONTACT_HEIGHT_H && y[t] < floor + CONTACT_HEIGHT_H {
                let dx = x[(3 * f, t)] - x[(3 * f, t - 1)];
                let dz = x[(3 * f + 2, t)] - x[(3 * f + 2, t - 1)];
                sweep_sum += dx.hypot(dz) * fps;
                sweep_n += 1;
            }
        }
        let skate = if time > 0.0 {
            skate_sum += distance / time;
            skate_n += 1;
            Measure::of(distance / time)
        } else {
            Measure::none("the foot never comes below the contact height")
        };
        foot_measures.push(FootMeasures {
            marker: markers.markers[f].name.clone(),
            contact_share: contact_frames as f64 / k.max(1) as f64,
            skate_h_per_sec: skate,
            lowest_height_h: low,
            slide_h_per_sec: slide,
        });
        stance_velocities.push(stance_v);
    }
    let sweep = mean_over_feet(sweep_sum, sweep_n, feet, "no foot is ever in contact");
    let sweep_value = sweep.value.unwrap_or(0.0);
    let in_place = root_speed < IN_PLACE_SPEED_H_PER_SEC.max(IN_PLACE_SHARE_OF_SWEEP * sweep_value);
    let speed = if in_place {
        sweep.clone()
    } else {
        Measure::of(root_speed)
    };
    let stride_length_h = match (speed.value, period_secs.value) {
        (Some(s), Some(p)) => Measure::of(s * p),
        _ => Measure::none("needs both a speed and a stride period"),
    };
    if in_place {
        // In place, the floor is a treadmill: skate is the stance feet's departure from
        // the belt's velocity, not their world speed. The belt is the stance feet's mean
        // velocity over a stride around each frame (it may change speed and turn).
        let mut belt_sum = vec![[0.0f64; 2]; k];
        let mut belt_n = vec![0usize; k];
        for &(t, v) in stance_velocities.iter().flatten() {
            belt_sum[t][0] += v[0];
            belt_sum[t][1] += v[1];
            belt_n[t] += 1;
        }
        let window = half.max(1);
        let belt = |t: usize| {
            let (lo, hi) = (t.saturating_sub(window), (t + window).min(k - 1));
            let n: usize = belt_n[lo..=hi].iter().sum();
            let sum = belt_sum[lo..=hi]
                .iter()
                .fold([0.0, 0.0], |a, s| [a[0] + s[0], a[1] + s[1]]);
            [sum[0] / n.max(1) as f64, sum[1] / n.max(1) as f64]
        };
        skate_sum = 0.0;
        for (m, v) in foot_measures.iter_mut().zip(&stance_velocities) {
            if v.is_empty() {
                continue;
            }
            let mut sum = 0.0;
            for &(t, v) in v {
                let b = belt(t);
                let off = (v[0] - b[0]).hypot(v[1] - b[1]);
                m.slide_h_per_sec[t] = Some(off);
                sum += off;
            }
            let s = sum / v.len() as f64;
            m.skate_h_per_sec = Measure::of(s);
            skate_sum += s;
        }
    }
    let foot_skate = mean_over_feet(
        skate_sum,
        skate_n,
        feet,
        "no foot comes below the contact height",
    );
    Gait {
        cadence_hz: Measure::from_option(period_secs.value.map(|p| 1.0 / p), || {
            period_secs.reason.clone().unwrap_or_default()
        }),
        period_secs,
        looped,
        seam_share,
        root_speed_h_per_sec: root_speed,
        stance_sweep_h_per_sec: sweep,
        in_place,
        speed_h_per_sec: speed,
        stride_length_h,
        feet: foot_measures,
        foot_skate_h_per_sec: foot_skate,
        feet_in_contact: skate_n,
        lowest_foot_h: if feet.is_empty() {
            Measure::none("no feet found")
        } else {
            Measure::of(lowest)
        },
    }
}

/// `sum / n`, or why there is nothing to average: no feet, or `none_touch`.
fn mean_over_feet(sum: f64, n: usize, feet: &[usize], none_touch: &str) -> Measure {
    if n > 0 {
        Measure::of(sum / n as f64)
    } else if feet.is_empty() {
        Measure::none("no feet found (no low leaf joint that reaches the ground)")
    } else {
        Measure::none(none_touch)
    }
}

impl Gait {
    /// A gait with nothing measured, each measure saying `why`.
    pub fn unmeasured(why: &str) -> Gait {
        let none = || Measure::none(why);
        Gait {
            period_secs: none(),
            looped: false,
            seam_share: None,
            cadence_hz: none(),
            root_speed_h_per_sec: 0.0,
            stance_sweep_h_per_sec: none(),
            in_place: true,
            speed_h_per_sec: none(),
            stride_length_h: none(),
            feet: Vec::new(),
            foot_skate_h_per_sec: none(),
            feet_in_contact: 0,
            lowest_foot_h: none(),
        }
    }
}

/// Every marker's horizontal world position per frame, in h (the analysis's travel
/// frame turned back by the heading and moved by the root's ground position).
fn world_ground_positions(a: &ClipAnalysis) -> Vec<Vec<[f64; 2]>> {
    let m = a.markers.nrows() / 3;
    (0..a.frames)
        .map(|t| {
            let back = a.heading[t] - a.travel_angle;
            let (s, c) = back.sin_cos();
            let g = a.root_ground[t];
            (0..m)
                .map(|i| {
                    let (x, z) = (a.markers[(3 * i, t)], a.markers[(3 * i + 2, t)]);
                    // R_y(back) applied to (x, 0, z).
                    [x * c + z * s + g[0] / a.h, -x * s + z * c + g[1] / a.h]
                })
                .collect()
        })
        .collect()
}

/// Per joint, its largest frame-to-frame change of local rotation (degrees).
pub fn fastest_turns_deg(clip: &crate::clip::Clip) -> Vec<f64> {
    let mut out = vec![0.0f64; clip.skeleton.len()];
    for w in clip.poses.windows(2) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = o.max(
                w[0].rotations[j]
                    .angle_between(w[1].rotations[j])
                    .to_degrees(),
            );
        }
    }
    out
}

/// Largest frame-to-frame change of any joint's local rotation (degrees), and the
/// joint's index.
pub fn max_joint_jump_deg(clip: &crate::clip::Clip) -> (f64, Option<usize>) {
    fastest_turns_deg(clip)
        .into_iter()
        .enumerate()
        .fold(
            (0.0, None),
            |best, (j, d)| {
                if d > best.0 {
                    (d, Some(j))
                } else {
                    best
                }
            },
        )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_fractional_period() {
        let period = 19.4;
        let x = DMatrix::from_fn(6, 300, |r, t| {
            let phase = 2.0 * std::f64::consts::PI * t as f64 / period + r as f64;
            phase.sin() + 0.3 * (2.0 * phase).cos()
        });
        let p = stride_period_frames(&x, 30.0).expect("periodic");
        assert!((p - period).abs() < 0.15, "{p}");
        let flat = DMatrix::from_element(6, 300, 1.0);
        assert_eq!(stride_period_frames(&flat, 30.0), None);
    }

    /// A walk-like signal: rows are markers, each with its own phase (left and right
    /// half a stride apart), over `frames` frames of a stride of `period` frames.
    fn walk(frames: usize, period: f64) -> DMatrix<f64> {
        DMatrix::from_fn(8, frames, |r, t| {
            let side = if r % 2 == 0 {
                0.0
            } else {
                std::f64::consts::PI
            };
            let phase = 2.0 * std::f64::consts::PI * t as f64 / period + side + 0.3 * r as f64;
            phase.sin() + 0.2 * (2.0 * phase).cos()
        })
    }

    #[test]
    fn a_game_loop_gets_its_period_from_its_length() {
        let fps = 24.0;
        // One stride of 24 frames, the end key repeating the first (25 frames): too
        // short for the autocorrelation, taken as a loop.
        let one = walk(25, 24.0);
        assert_eq!(stride_period_frames(&one, fps), None);
        assert_eq!(loop_length_frames(&one), Some(24));
        let (p, looped) = stride_period_or_loop(&one, fps).expect("a loop");
        assert!(looped && (p - 24.0).abs() < 1e-9, "{p}");
        // Without the repeated end key.
        assert_eq!(loop_length_frames(&walk(24, 24.0)), Some(24));
        // Two strides in one loop: the period is half its length.
        let two = walk(41, 20.0);
        let (p, _) = stride_period_or_loop(&two, fps).expect("a loop");
        assert!((p - 20.0).abs() < 1e-9, "{p}");
        // One stride and a part of the next: the first return to the first frame.
        assert_eq!(loop_length_frames(&walk(31, 24.0)), Some(24));
        // A stride that ends in a hold (the farm cow's Walk).
        let mut hold = walk(60, 24.0);
        for t in 25..60 {
            let first = hold.column(0).into_owned();
            hold.set_column(t, &first);
        }
        assert_eq!(loop_length_frames(&hold), Some(24));
        // Motion that never comes back does not loop.
        let drift = DMatrix::from_fn(8, 30, |r, t| (t * (r + 1)) as f64);
        assert_eq!(loop_length_frames(&drift), None);
        assert_eq!(stride_period_or_loop(&drift, fps), None);
        // A long take keeps the autocorrelation's period, not taken as a loop.
        let (p, looped) = stride_period_or_loop(&walk(300, 19.4), 30.0).unwrap();
        assert!(!looped && (p - 19.4).abs() < 0.15, "{p}");
    }

    /// A one-cycle game loop whose last key misses its first is still one cycle: the
    /// M2M horse's and dragon's walks end 30 % and 37 % of their range from where they
    /// start, and got no stride period (so B' was not re-timed).
    #[test]
    fn a_loop_whose_end_misses_its_start_is_one_cycle() {
        let fps = 30.0;
        // One stride of 28 frames, its second half drifting away by up to 30 % of the
        // range, so that its end misses its start.
        let mut seamed = walk(28, 28.0);
        for t in 14..28 {
            for r in 0..seamed.nrows() {
                seamed[(r, t)] += 0.6 * (t - 14) as f64 / 14.0;
            }
        }
        assert_eq!(stride_period_or_loop(&seamed, fps), None);
        let (p, share) = seamed_cycle_frames(&seamed, fps).expect("one cycle");
        assert!((p - 28.0).abs() < 1e-9, "{p}");
        assert!(share > 0.1 && share <= MAX_SEAM_SHARE, "{share}");
        // Motion that goes one way (a start, a turn) is no cycle.
        let drift = DMatrix::from_fn(8, 30, |r, t| (t * (r + 1)) as f64);
        assert_eq!(seamed_cycle_frames(&drift, fps), None);
        // Nor is a still clip, or one long enough for two strides.
        assert_eq!(
            seamed_cycle_frames(&DMatrix::from_element(8, 30, 1.0), fps),
            None
        );
        assert_eq!(seamed_cycle_frames(&walk(200, 28.0), fps), None);
    }

    #[test]
    fn measures_say_why_they_are_missing() {
        let m = Measure::none("no feet").ratio(&Measure::of(2.0), "speed ratio");
        assert_eq!(m.value, None);
        assert!(m.reason.unwrap().contains("no feet"));
        assert_eq!(
            Measure::of(3.0).ratio(&Measure::of(2.0), "r").value,
            Some(1.5)
        );
    }
}
