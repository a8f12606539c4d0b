//! Where the motion changes within one take: a capture that holds an idle, a walk and a
//! run in one stack is split into segments by how fast the body travels and how much
//! it moves, so that `inspect` and the slot card can show them and `--*-range S:E`
//! pick one. Measured over a sliding window of `WINDOW_SECS`; segments shorter than
//! `MIN_SEGMENT_SECS` merge into their neighbours.

use crate::character::ClipAnalysis;
use serde::Serialize;

/// The window the speeds are averaged over (s).
pub const WINDOW_SECS: f64 = 0.6;
/// Segments shorter than this merge into a neighbour (s).
pub const MIN_SEGMENT_SECS: f64 = 0.8;
/// Below this body speed (h/s) and marker activity, the body holds still.
pub const STILL_ACTIVITY_H_PER_SEC: f64 = 0.08;
/// Below this body speed (h/s) a moving body moves in place.
pub const IN_PLACE_SPEED_H_PER_SEC: f64 = 0.15;
/// Travelling speeds whose ratio exceeds this are different motions (a walk, a run).
pub const SPEED_CHANGE_RATIO: f64 = 1.6;

/// What the body does over a segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Activity {
    /// It holds (nearly) still.
    Still,
    /// It moves without travelling (an idle, a turn, a walk in place).
    InPlace,
    /// It travels.
    Travels,
}

/// A stretch of the take with one kind of motion.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Segment {
    /// Start (s).
    pub start_secs: f64,
    /// End (s).
    pub end_secs: f64,
    /// What the body does.
    pub activity: Activity,
    /// Mean travelling speed over it (h/s).
    pub speed_h_per_sec: f64,
}

impl Segment {
    /// The segment in words: `1.2-6.8 s travels at 1.10 h/s` (ASCII: the app's
    /// fonts draw it).
    pub fn describe(&self) -> String {
        let what = match self.activity {
            Activity::Still => "holds still".to_string(),
            Activity::InPlace => "moves in place".to_string(),
            Activity::Travels => format!("travels at {:.2} h/s", self.speed_h_per_sec),
        };
        format!("{:.1}-{:.1} s {what}", self.start_secs, self.end_secs)
    }
}

fn window_mean(v: &[f64], half: usize) -> Vec<f64> {
    let n = v.len();
    let mut prefix = vec![0.0; n + 1];
    for (i, x) in v.iter().enumerate() {
        prefix[i + 1] = prefix[i] + x;
    }
    (0..n)
        .map(|t| {
            let (lo, hi) = (t.saturating_sub(half), (t + half + 1).min(n));
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// The segments of an analysed take, in order, covering it. One segment when the
/// motion does not change.
pub fn segments(analysis: &ClipAnalysis) -> Vec<Segment> {
    let k = analysis.frames;
    let fps = analysis.fps;
    if k < 2 || fps <= 0.0 {
        return Vec::new();
    }
    let half = ((WINDOW_SECS * fps) / 2.0).round().max(1.0) as usize;
    let speed: Vec<f64> = analysis
        .ground_velocity
        .iter()
        .map(|v| v[0].hypot(v[1]))
        .collect();
    let speed = window_mean(&speed, half);
    // Activity: the markers' mean speed in the travel frame (h/s).
    let x = &analysis.markers;
    let markers = x.nrows() / 3;
    let mut activity = vec![0.0; k];
    for t in 1..k {
        let mut sum = 0.0;
        for m in 0..markers {
            let d = (0..3).map(|r| (x[(3 * m + r, t)] - x[(3 * m + r, t - 1)]).powi(2));
            sum += d.sum::<f64>().sqrt();
        }
        activity[t] = sum / markers.max(1) as f64 * fps;
    }
    activity[0] = activity.get(1).copied().unwrap_or(0.0);
    let activity = window_mean(&activity, half);
    let class = |t: usize| {
        if speed[t] >= IN_PLACE_SPEED_H_PER_SEC {
            Activity::Travels
        } else if activity[t] < STILL_ACTIVITY_H_PER_SEC {
            Activity::Still
        } else {
            Activity::InPlace
        }
    };
    // Runs of one class; a travelling run splits where the speed changes by more than
    // SPEED_CHANGE_RATIO from the run's mean so far.
    let mut runs: Vec<(usize, usize, Activity)> = Vec::new();
    let mut start = 0;
    let mut sum = speed[0];
    for (t, &v) in speed.iter().enumerate().skip(1) {
        let reference = sum / (t - start) as f64;
        let boundary = class(t) != class(start) || {
            class(t) == Activity::Travels
                && reference > 1e-9
                && (v / reference).max(reference / v.max(1e-9)) > SPEED_CHANGE_RATIO
        };
        if boundary {
            runs.push((start, t, class(start)));
            start = t;
            sum = 0.0;
        }
        sum += v;
    }
    runs.push((start, k, class(start)));
    // Short runs merge into the longer neighbour.
    let min = (MIN_SEGMENT_SECS * fps).round() as usize;
    while runs.len() > 1 {
        let Some(i) = (0..runs.len())
            .filter(|&i| runs[i].1 - runs[i].0 < min)
            .min_by_key(|&i| runs[i].1 - runs[i].0)
        else {
            break;
        };
        let j = match (i.checked_sub(1), runs.get(i + 1)) {
            (Some(p), Some(n)) if runs[p].1 - runs[p].0 >= n.1 - n.0 => p,
            (Some(p), None) => p,
            _ => i + 1,
        };
        let (a, b) = (i.min(j), i.max(j));
        let keep = if runs[a].1 - runs[a].0 >= runs[b].1 - runs[b].0 {
            a
        } else {
            b
        };
        let merged = (runs[a].0, runs[b].1, runs[keep].2);
        runs.splice(a..=b, [merged]);
    }
    // Neighbours of one kind (after merging) join; travelling ones when their mean
    // speeds are alike (an acceleration split in two).
    let mean = |a: usize, b: usize| speed[a..b].iter().sum::<f64>() / (b - a).max(1) as f64;
    let mut joined: Vec<(usize, usize, Activity)> = Vec::new();
    for r in runs {
        match joined.last_mut() {
            Some(last) if last.2 == r.2 => {
                let (m1, m2) = (mean(last.0, last.1), mean(r.0, r.1));
                let alike = r.2 != Activity::Travels
                    || m1.max(m2) <= SPEED_CHANGE_RATIO * m1.min(m2).max(1e-9);
                if alike {
                    last.1 = r.1;
                } else {
                    joined.push(r);
                }
            }
            _ => joined.push(r),
        }
    }
    joined
        .into_iter()
        .map(|(a, b, activity)| Segment {
            start_secs: a as f64 / fps,
            end_secs: (b - 1).max(a) as f64 / fps,
            activity,
            speed_h_per_sec: speed[a..b].iter().sum::<f64>() / (b - a) as f64,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::character::Character;
    use crate::clip::Clip;

    /// The demo human's walk with a still start and a still end: three segments, the
    /// walk between the holds.
    #[test]
    fn a_take_with_a_hold_a_walk_and_a_hold_gets_three_segments() {
        let walk = crate::demo_assets::human_walk();
        let k = walk.frame_count();
        let hold = |pose: &crate::skeleton::Pose, n: usize| vec![pose.clone(); n];
        let mut poses = hold(&walk.poses[0], 45);
        poses.extend(walk.poses.iter().cloned());
        poses.extend(hold(&walk.poses[k - 1], 45));
        let take = Clip {
            poses,
            ..walk.clone()
        };
        let (_, analysis) = Character::from_example(&take, 30.0).unwrap();
        let segs = segments(&analysis);
        let kinds: Vec<Activity> = segs.iter().map(|s| s.activity).collect();
        assert_eq!(
            kinds,
            [Activity::Still, Activity::Travels, Activity::Still],
            "{segs:?}"
        );
        let walk_secs = segs[1].end_secs - segs[1].start_secs;
        assert!((walk_secs - walk.duration_secs()).abs() < 0.6, "{segs:?}");
        // The walk alone is one segment.
        let (_, analysis) = Character::from_example(&walk, 30.0).unwrap();
        assert_eq!(segments(&analysis).len(), 1);
    }
}
