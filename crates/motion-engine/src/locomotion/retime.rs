//! Re-timing the source's new motion for the target (issue: cadence). The paper plays
//! n_A'(t) frame by frame, so B' steps at A''s rhythm (a dog striding at human tempo).
//! Here B' steps at B's own stride period scaled as A''s is to A's:
//! P_B' = P_B · P_A' / P_A, by playing A' at the rate r = P_A / P_B source frames per
//! output frame. Either the clip keeps A''s duration (the phase wraps: each output
//! frame blends the two A' frames of its phase nearest in time, so the blend is
//! continuous) or it keeps A''s number of strides (a uniform time warp).

use crate::character::ClipAnalysis;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// How B' is timed against A'.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Retiming {
    /// The paper's timing (ALGORITHM.md §6): frame t of B' is frame t of A'.
    FrameByFrame,
    /// B''s cadence, over A''s duration.
    #[default]
    KeepDuration,
    /// B''s cadence, over A''s number of strides (the clip gets shorter or longer).
    KeepSteps,
}

impl Retiming {
    /// Every timing, in the order the app lists them.
    pub const ALL: [Retiming; 3] = [
        Retiming::FrameByFrame,
        Retiming::KeepDuration,
        Retiming::KeepSteps,
    ];

    /// The timing's name, as the command line and the files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Retiming::FrameByFrame => "frame-by-frame",
            Retiming::KeepDuration => "keep-duration",
            Retiming::KeepSteps => "keep-steps",
        }
    }

    /// The timing of its `name`; `None` for any other word.
    pub fn parse(s: &str) -> Option<Retiming> {
        Retiming::ALL.into_iter().find(|r| r.name() == s)
    }
}

/// A map from output frames to A' frames.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeWarp {
    /// Source frames per output frame.
    pub rate: f64,
    /// Per output frame, the A' frames (with weights summing to one) whose pose it
    /// shows.
    taps: Vec<Vec<(usize, f64)>>,
    /// Per output frame, the (fractional) A' frame whose place on the path it takes:
    /// real time when the duration is kept, warped time when the strides are.
    path_time: Vec<f64>,
    /// Output frames of one cycle when B' is a loop (`looped`): B' tiles with it.
    pub cycle: Option<usize>,
}

impl TimeWarp {
    /// Frame t of the output is frame t of A' (the paper's timing).
    pub fn identity(frames: usize) -> TimeWarp {
        TimeWarp {
            rate: 1.0,
            taps: (0..frames).map(|t| vec![(t, 1.0)]).collect(),
            path_time: (0..frames).map(|t| t as f64).collect(),
            cycle: None,
        }
    }

    /// The warp for a clip of `frames` A' frames with stride period `period` (A'
    /// frames), played at `rate`.
    pub fn new(retiming: Retiming, frames: usize, period: f64, rate: f64) -> TimeWarp {
        if retiming == Retiming::FrameByFrame
            || frames < 2
            || rate.is_nan()
            || rate <= 0.0
            || period.is_nan()
            || period <= 1.0
        {
            return TimeWarp::identity(frames);
        }
        let last = (frames - 1) as f64;
        match retiming {
            Retiming::KeepSteps => {
                let out = ((last / rate).round() as usize + 1).max(2);
                let times: Vec<f64> = (0..out).map(|t| (t as f64 * rate).min(last)).collect();
                TimeWarp {
                    rate,
                    taps: times.iter().map(|&s| linear_taps(s, frames)).collect(),
                    path_time: times,
                    cycle: None,
                }
            }
            _ => {
                // Periodic extension: past either end a phase is read one stride in.
                let fold = |mut s: f64| {
                    while s > last {
                        s -= period;
                    }
                    while s < 0.0 {
                        s += period;
                    }
                    s.min(last)
                };
                let taps = (0..frames)
                    .map(|t| {
                        let t = t as f64;
                        let phase = (rate * t).rem_euclid(period);
                        // The two frames of this phase nearest to t, weighted by how near.
                        let below = t - (t - phase).rem_euclid(period);
                        let mut out: Vec<(usize, f64)> = Vec::new();
                        for s in [below, below + period] {
                            let w = 1.0 - (s - t).abs() / period;
                            if w > 0.0 {
                                for (i, lw) in linear_taps(fold(s), frames) {
                                    out.push((i, w * lw));
                                }
                            }
                        }
                        let total: f64 = out.iter().map(|x| x.1).sum();
                        out.iter_mut().for_each(|x| x.1 /= total);
                        out
                    })
                    .collect();
                TimeWarp {
                    rate,
                    taps,
                    path_time: (0..frames).map(|t| t as f64).collect(),
                    cycle: None,
                }
            }
        }
    }

    /// The warp for a game loop of `frames` A' frames whose cycle is `cycle` frames
    /// (`frames` is `cycle`, or `cycle + 1` when the last frame repeats the first),
    /// played at about `rate`: B' is one whole cycle of its own, round(cycle / rate)
    /// frames (the rate nudged so that the cycle is a whole number of frames; plus the
    /// repeated last frame when A' has one), and reads A' around the loop, so that B'
    /// tiles as A' does. `None` when `frames` is not one cycle (several, or a hold after
    /// it) or the rate is not usable.
    pub fn looped(frames: usize, cycle: usize, rate: f64) -> Option<TimeWarp> {
        let repeats_first = frames == cycle + 1;
        if !(frames == cycle || repeats_first)
            || cycle < 4
            || rate.is_nan()
            || rate <= 0.0
            || rate.is_infinite()
        {
            return None;
        }
        let out_cycle = ((cycle as f64 / rate).round() as usize).max(4);
        let rate = cycle as f64 / out_cycle as f64;
        let out = out_cycle + usize::from(repeats_first);
        let times: Vec<f64> = (0..out).map(|t| t as f64 * rate).collect();
        let taps = times
            .iter()
            .map(|&s| {
                let i = s.floor() as usize;
                let f = s - i as f64;
                let (a, b) = (i % cycle, (i + 1) % cycle);
                if f < 1e-9 {
                    vec![(a, 1.0)]
                } else {
                    vec![(a, 1.0 - f), (b, f)]
                }
            })
            .collect();
        Some(TimeWarp {
            rate,
            taps,
            // The path runs once through A''s loop.
            path_time: times.iter().map(|&s| s.min((frames - 1) as f64)).collect(),
            cycle: Some(out_cycle),
        })
    }

    /// Output frames.
    pub fn frames(&self) -> usize {
        self.taps.len()
    }

    /// Whether every output frame is the A' frame of the same index.
    pub fn is_identity(&self) -> bool {
        self.taps
            .iter()
            .enumerate()
            .all(|(t, taps)| taps.len() == 1 && taps[0].0 == t)
    }

    /// Columns of `m` (one per A' frame) blended per output frame.
    pub fn content(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(m.nrows(), self.frames());
        for (t, taps) in self.taps.iter().enumerate() {
            for &(s, w) in taps {
                out.column_mut(t).axpy(w, &m.column(s), 1.0);
            }
        }
        out
    }

    /// A per-frame path signal (heading, ground velocity) at the path times.
    pub fn path<T: Copy + Lerp>(&self, values: &[T]) -> Vec<T> {
        self.path_time
            .iter()
            .map(|&s| {
                let taps = linear_taps(s, values.len());
                let (i, w) = taps[0];
                match taps.get(1) {
                    Some(&(j, _)) => values[i].lerp(values[j], 1.0 - w),
                    None => values[i],
                }
            })
            .collect()
    }

    /// A''s analysis as B' will be timed: poses and markers re-timed, path signals at
    /// the path times.
    pub fn analysis(&self, a: &ClipAnalysis) -> ClipAnalysis {
        if self.is_identity() {
            return a.clone();
        }
        ClipAnalysis {
            fps: a.fps,
            frames: self.frames(),
            h: a.h,
            ground_height: a.ground_height,
            heading: self.path(&a.heading),
            travel_angle: a.travel_angle,
            root_ground: self.path(&a.root_ground),
            ground_velocity: self.path(&a.ground_velocity),
            body_dofs: self.content(&a.body_dofs),
            markers: self.content(&a.markers),
        }
    }
}

/// Linear interpolation for path signals.
pub trait Lerp {
    /// `self` at s = 0, `other` at s = 1, in between linearly.
    fn lerp(self, other: Self, s: f64) -> Self;
}

impl Lerp for f64 {
    fn lerp(self, other: f64, s: f64) -> f64 {
        self + (other - self) * s
    }
}

impl Lerp for [f64; 2] {
    fn lerp(self, other: [f64; 2], s: f64) -> [f64; 2] {
        [self[0].lerp(other[0], s), self[1].lerp(other[1], s)]
    }
}

/// The one or two frames around fractional frame `s`, with weights.
fn linear_taps(s: f64, frames: usize) -> Vec<(usize, f64)> {
    let s = s.clamp(0.0, (frames - 1) as f64);
    let i = s.floor() as usize;
    let f = s - i as f64;
    if f < 1e-9 || i + 1 >= frames {
        vec![(i, 1.0)]
    } else {
        vec![(i, 1.0 - f), (i + 1, f)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(frames: usize, period: f64) -> DMatrix<f64> {
        DMatrix::from_fn(1, frames, |_, t| {
            (2.0 * std::f64::consts::PI * t as f64 / period).sin()
        })
    }

    #[test]
    fn keeping_the_duration_plays_a_periodic_signal_faster_and_continuously() {
        let (frames, period, rate) = (200, 32.0, 1.7);
        let w = TimeWarp::new(Retiming::KeepDuration, frames, period, rate);
        assert_eq!(w.frames(), frames);
        let out = w.content(&sine(frames, period));
        let expected = sine(frames, period / rate);
        let worst = (0..frames)
            .map(|t| (out[(0, t)] - expected[(0, t)]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 0.02, "largest deviation {worst}");
        // The path keeps real time.
        let times: Vec<f64> = (0..frames).map(|t| t as f64).collect();
        assert_eq!(w.path(&times), times);
    }

    #[test]
    fn keeping_the_steps_shortens_the_clip() {
        let w = TimeWarp::new(Retiming::KeepSteps, 201, 32.0, 2.0);
        assert_eq!(w.frames(), 101);
        let out = w.content(&sine(201, 32.0));
        let expected = sine(101, 16.0);
        assert!((out - expected).abs().max() < 1e-9);
        assert!(TimeWarp::new(Retiming::FrameByFrame, 50, 32.0, 2.0).is_identity());
    }

    #[test]
    fn a_loop_becomes_one_whole_cycle_that_tiles() {
        // One cycle of 36 frames with its first frame repeated at the end, played 0.9x.
        let (cycle, rate) = (36, 0.9);
        let w = TimeWarp::looped(cycle + 1, cycle, rate).unwrap();
        assert_eq!(w.frames(), 40 + 1);
        let out = w.content(&sine(cycle + 1, cycle as f64));
        let expected = sine(41, 40.0);
        assert!((out - expected).abs().max() < 0.01);
        // Without the repeated frame the output has none either.
        assert_eq!(TimeWarp::looped(cycle, cycle, rate).unwrap().frames(), 40);
        // Two cycles, or a cycle and a hold, are not one loop.
        assert!(TimeWarp::looped(2 * cycle, cycle, rate).is_none());
    }

    #[test]
    fn blend_weights_sum_to_one_everywhere() {
        let w = TimeWarp::new(Retiming::KeepDuration, 120, 25.3, 0.6);
        for taps in &w.taps {
            let sum: f64 = taps.iter().map(|x| x.1).sum();
            assert!((sum - 1.0).abs() < 1e-12);
        }
    }
}
