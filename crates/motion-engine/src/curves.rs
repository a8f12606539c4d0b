//! Where B' goes wrong, frame by frame: the curves the app draws under its timeline
//! (each foot's height with its contacts, the body's speed, the worst joint's speed),
//! B''s beside B's own, and the spans of frames where a measure of the report's
//! quality section is off (a sliding foot, a joint turning faster than B's own, a joint
//! beyond B's range). The spans use the quality section's own limits, so a span marks
//! the frames behind a warning.

use crate::character::ClipAnalysis;
use crate::clip::Clip;
use crate::locomotion::gait::{self, Gait};
use crate::measures::CONTACT_HEIGHT_H;
use crate::pipeline::Prepared;
use crate::quality::{
    MAX_SKATE_H_PER_SEC, RANGE_EXCESS_DEG, SKATE_OVER_OWN, TURN_OVER_OWN, TURN_SLACK_DEG,
};
use serde::Serialize;

/// One quantity per frame, of B' and of B's own example (empty without one). Each is
/// at the prepared rate, from its own clip's first frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Series {
    /// B''s, per frame.
    pub result: Vec<f64>,
    /// B's own example's, per frame.
    pub example: Vec<f64>,
}

/// One foot found on B.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FootCurve {
    /// The foot's marker.
    pub marker: String,
    /// The joint the marker sits on.
    pub joint: usize,
    /// Height above the ground (h).
    pub height_h: Series,
    /// Per frame of B', whether the foot is in contact (below the contact height).
    pub contact: Vec<bool>,
    /// The same on B's example.
    pub example_contact: Vec<bool>,
}

/// What a mark says is off.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum MarkKind {
    /// A foot in contact slides faster than the skate limit.
    Sliding,
    /// A joint turns in one frame faster than B's own fastest turn allows.
    FastTurn,
    /// A joint is beyond B's range (and its margin) by over `RANGE_EXCESS_DEG`.
    BeyondRange,
}

impl MarkKind {
    /// In words.
    pub fn name(self) -> &'static str {
        match self {
            MarkKind::Sliding => "sliding foot",
            MarkKind::FastTurn => "joint turns too fast",
            MarkKind::BeyondRange => "joint beyond B's range",
        }
    }
}

/// A span of frames of B' where one measure is off, on one joint.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Mark {
    /// What is off.
    pub kind: MarkKind,
    /// The joint: a foot's joint, the turning joint.
    pub joint: usize,
    /// Its name.
    pub joint_name: String,
    /// The span's first frame.
    pub first: usize,
    /// The span's last frame (inclusive).
    pub last: usize,
    /// The frame where it is worst.
    pub worst_frame: usize,
    /// The value there: h/s for a slide, degrees per frame for a turn, degrees
    /// beyond the range.
    pub worst: f64,
    /// Its limit, in the same unit.
    pub limit: f64,
}

impl Mark {
    /// One line for a tooltip.
    pub fn describe(&self, fps: f64) -> String {
        let what = match self.kind {
            MarkKind::Sliding => format!("slides {:.2} h/s (limit {:.2})", self.worst, self.limit),
            MarkKind::FastTurn => format!(
                "turns {:.0}° in a frame (limit {:.0}°)",
                self.worst, self.limit
            ),
            MarkKind::BeyondRange => format!("{:.0}° beyond B's range", self.worst),
        };
        format!(
            "'{}' {what}, frames {}–{} ({:.2}–{:.2} s)",
            self.joint_name,
            self.first,
            self.last,
            self.first as f64 / fps,
            self.last as f64 / fps
        )
    }

    /// How far it is over its limit, as a ratio (to rank marks).
    pub fn severity(&self) -> f64 {
        self.worst / self.limit.max(1e-9)
    }

    /// Whether the span holds `frame`.
    pub fn covers(&self, frame: usize) -> bool {
        (self.first..=self.last).contains(&frame)
    }
}

/// The curves and marks of one B'.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Curves {
    /// The rate of every series (the prepared rate).
    pub fps: f64,
    /// B''s frames.
    pub frames: usize,
    /// Each foot found on B.
    pub feet: Vec<FootCurve>,
    /// The body root's speed over the ground (h/s), smoothed over a few frames.
    pub body_speed_h_per_sec: Series,
    /// The joint of B' that turns fastest against B's own, and its name (`None` on
    /// a still rig).
    pub worst_joint: Option<(usize, String)>,
    /// That joint's turning speed (degrees per second).
    pub worst_joint_deg_per_sec: Series,
    /// The spans where a measure is off, in frame order.
    pub marks: Vec<Mark>,
}

impl Curves {
    /// The marks that cover `frame`.
    pub fn marks_at(&self, frame: usize) -> impl Iterator<Item = &Mark> {
        self.marks.iter().filter(move |m| m.covers(frame))
    }

    /// The `n` most severe marks that cover `frame`, the most severe first.
    pub fn worst_at(&self, frame: usize, n: usize) -> Vec<&Mark> {
        let mut at: Vec<&Mark> = self.marks_at(frame).collect();
        at.sort_by(|a, b| b.severity().total_cmp(&a.severity()));
        at.truncate(n);
        at
    }
}

/// Frames either side over which the body speed is averaged.
const SPEED_HALF_WINDOW: usize = 2;

fn heights(a: &ClipAnalysis, marker: usize) -> Vec<f64> {
    a.markers.row(3 * marker + 1).iter().copied().collect()
}

fn body_speed(a: &ClipAnalysis) -> Vec<f64> {
    gait::smoothed(&a.ground_velocity, SPEED_HALF_WINDOW)
        .iter()
        .map(|v| v[0].hypot(v[1]))
        .collect()
}

/// Per frame, joint `j`'s turn from the frame before (degrees; 0 at the first).
fn turn_per_frame(clip: &Clip, j: usize) -> Vec<f64> {
    let mut out = vec![0.0; clip.frame_count()];
    for (t, w) in clip.poses.windows(2).enumerate() {
        out[t + 1] = w[0].rotations[j]
            .angle_between(w[1].rotations[j])
            .to_degrees();
    }
    out
}

/// Joins the frames where `off(t)` gives a value into spans.
fn spans(
    kind: MarkKind,
    joint: usize,
    joint_name: &str,
    limit: f64,
    values: impl Iterator<Item = Option<f64>>,
    out: &mut Vec<Mark>,
) {
    let mut open: Option<Mark> = None;
    for (t, v) in values.enumerate() {
        match (v, open.as_mut()) {
            (Some(v), Some(m)) => {
                m.last = t;
                if v > m.worst {
                    (m.worst, m.worst_frame) = (v, t);
                }
            }
            (Some(v), None) => {
                open = Some(Mark {
                    kind,
                    joint,
                    joint_name: joint_name.to_owned(),
                    first: t,
                    last: t,
                    worst_frame: t,
                    worst: v,
                    limit,
                })
            }
            (None, _) => out.extend(open.take()),
        }
    }
    out.extend(open);
}

/// The curves and marks of B' (`clip`, at the prepared rate) against B's example.
/// A B' that cannot be analysed gives no curves.
pub fn build(p: &Prepared, clip: &Clip) -> Curves {
    let Ok(a) = p.target.analyze(clip) else {
        return Curves::default();
    };
    let feet = &p.locomotion.feet;
    let result_gait = gait::measure(&a, &p.target.markers, feet);
    build_from(p, clip, &a, &result_gait)
}

/// `build`, from B''s analysis and gait (as the report measured them).
fn build_from(p: &Prepared, clip: &Clip, a: &ClipAnalysis, result_gait: &Gait) -> Curves {
    let b = p.target_analysis.as_ref();
    let example_gait = p.locomotion.target.as_ref();
    let markers = &p.target.markers.markers;
    let names = |j: usize| clip.skeleton.joints[j].name.as_str();
    let mut marks = Vec::new();
    // Feet: height and contacts, and the frames where a contact slides.
    let own_skate = example_gait
        .filter(|g| !g.in_place)
        .and_then(|g| g.foot_skate_h_per_sec.value);
    let skate_limit = MAX_SKATE_H_PER_SEC.max(own_skate.map_or(0.0, |o| SKATE_OVER_OWN * o));
    let mut feet = Vec::new();
    for (i, &f) in p.locomotion.feet.iter().enumerate() {
        let joint = markers[f].joint;
        let result = heights(a, f);
        let example = b.map(|b| heights(b, f)).unwrap_or_default();
        let below = |y: &[f64]| y.iter().map(|&y| y < CONTACT_HEIGHT_H).collect::<Vec<_>>();
        if let Some(m) = result_gait.feet.get(i) {
            spans(
                MarkKind::Sliding,
                joint,
                names(joint),
                skate_limit,
                m.slide_h_per_sec
                    .iter()
                    .map(|s| s.filter(|&s| s > skate_limit)),
                &mut marks,
            );
        }
        feet.push(FootCurve {
            marker: markers[f].name.clone(),
            joint,
            contact: below(&result),
            example_contact: below(&example),
            height_h: Series { result, example },
        });
    }
    // Turns: every joint against its limit; the curve of the worst.
    let example = &p.target_clip;
    let (fast_b, fast_b2) = (
        gait::fastest_turns_deg(example),
        gait::fastest_turns_deg(clip),
    );
    let n = clip.skeleton.len().min(example.skeleton.len());
    let turn_limit = |j: usize| TURN_OVER_OWN * fast_b[j] + TURN_SLACK_DEG;
    for (j, &fastest) in fast_b2.iter().enumerate().take(n) {
        if fastest > turn_limit(j) {
            let limit = turn_limit(j);
            let turns = turn_per_frame(clip, j);
            spans(
                MarkKind::FastTurn,
                j,
                names(j),
                limit,
                turns.into_iter().map(|d| (d > limit).then_some(d)),
                &mut marks,
            );
        }
    }
    let worst = (0..n)
        .filter(|&j| fast_b2[j] > 0.0)
        .max_by(|&i, &j| (fast_b2[i] - turn_limit(i)).total_cmp(&(fast_b2[j] - turn_limit(j))));
    let fps = a.fps;
    let worst_joint_deg_per_sec = worst.map_or_else(Series::default, |j| Series {
        result: turn_per_frame(clip, j).iter().map(|d| d * fps).collect(),
        example: turn_per_frame(example, j).iter().map(|d| d * fps).collect(),
    });
    // Ranges: per joint, the frames where a DOF is beyond its limit by over
    // RANGE_EXCESS_DEG.
    if let Some(limits) = &p.limits {
        let mut per_joint: Vec<(usize, Vec<f64>)> = Vec::new();
        for (d, range) in limits.range.iter().enumerate() {
            let (Some((lo, hi)), crate::character::DofKind::Rotation { joint, .. }) =
                (*range, p.target.dofs[d])
            else {
                continue;
            };
            if d >= a.body_dofs.nrows() {
                continue;
            }
            let slot = match per_joint.iter().position(|e| e.0 == joint) {
                Some(s) => s,
                None => {
                    per_joint.push((joint, vec![0.0; a.frames]));
                    per_joint.len() - 1
                }
            };
            for (t, &v) in a.body_dofs.row(d).iter().enumerate() {
                let excess = (lo - v).max(v - hi).to_degrees();
                let e = &mut per_joint[slot].1[t];
                *e = e.max(excess);
            }
        }
        for (joint, excess) in per_joint {
            spans(
                MarkKind::BeyondRange,
                joint,
                names(joint),
                RANGE_EXCESS_DEG,
                excess
                    .into_iter()
                    .map(|e| (e > RANGE_EXCESS_DEG).then_some(e)),
                &mut marks,
            );
        }
    }
    marks.sort_by_key(|m| (m.first, m.kind as u8, m.joint));
    Curves {
        fps,
        frames: a.frames,
        feet,
        body_speed_h_per_sec: Series {
            result: body_speed(a),
            example: b.map(body_speed).unwrap_or_default(),
        },
        worst_joint: worst.map(|j| (j, names(j).to_owned())),
        worst_joint_deg_per_sec,
        marks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo;
    use std::ops::ControlFlow;

    fn solved_demo() -> (Prepared, Clip) {
        let request = demo::case_request("dog-march").unwrap();
        let p = crate::pipeline::prepare(&request).unwrap();
        let solved =
            crate::pipeline::solve_prepared(&p, None, |_| ControlFlow::Continue(())).unwrap();
        (p, solved.clip)
    }

    #[test]
    fn a_sliding_foot_and_a_flipping_joint_are_marked_where_they_happen() {
        let (p, clip) = solved_demo();
        let clean = build(&p, &clip);
        assert_eq!(clean.feet.len(), p.locomotion.feet.len());
        assert!(clean
            .feet
            .iter()
            .all(|f| f.height_h.result.len() == clip.frame_count()));
        assert!(
            clean.feet.iter().any(|f| f.contact.iter().any(|&c| c)),
            "the dog's planted feet touch the ground"
        );
        assert_eq!(clean.body_speed_h_per_sec.result.len(), clip.frame_count());
        assert!(!clean.body_speed_h_per_sec.example.is_empty());
        // Drag one foot's leg along the ground through a contact, and flip a joint for
        // one frame: each is marked, at its frames.
        let foot = &clean.feet[0];
        let slides_within = |c: &Curves, t0: usize, span: usize| {
            c.marks
                .iter()
                .filter(|m| m.kind == MarkKind::Sliding && m.joint == foot.joint)
                .filter(|m| m.last >= t0 && m.first < t0 + span)
                .cloned()
                .collect::<Vec<_>>()
        };
        // Its longest contact that holds (no slide marked in it).
        let (t0, span) = (0..foot.contact.len())
            .filter(|&t| foot.contact[t] && (t == 0 || !foot.contact[t - 1]))
            .map(|t| (t, foot.contact[t..].iter().take_while(|&&c| c).count()))
            .filter(|&(t, n)| slides_within(&clean, t, n).is_empty())
            .max_by_key(|&(_, n)| n)
            .expect("a contact that holds");
        assert!(span >= 3, "a contact of a few frames");
        let mut broken = clip.clone();
        let h = p.target_analysis.as_ref().unwrap().h;
        for (i, t) in (t0..t0 + span).enumerate() {
            // The whole body slides forward fast while this foot is down.
            broken.poses[t].translations[0].x += 0.3 * h * i as f64;
        }
        let spine = p.target.skeleton.find("Head").unwrap();
        let flip = clip.frame_count() / 2;
        broken.poses[flip].rotations[spine] =
            glam::DQuat::from_rotation_x(2.5) * broken.poses[flip].rotations[spine];
        let c = build(&p, &broken);
        let slides = slides_within(&c, t0, span);
        assert!(
            !slides.is_empty(),
            "the dragged foot is marked as sliding: {:#?}",
            c.marks
        );
        for slide in &slides {
            assert!(
                slide.first >= t0 && slide.last < t0 + span,
                "{slide:?} within the contact {t0}+{span}"
            );
        }
        let turn = c
            .marks
            .iter()
            .find(|m| {
                m.kind == MarkKind::FastTurn
                    && m.joint == spine
                    && (m.covers(flip) || m.covers(flip + 1))
            })
            .unwrap_or_else(|| {
                panic!("the head flipped at frame {flip} is marked: {:#?}", c.marks)
            });
        assert!(turn.worst > 100.0, "{turn:?}");
        assert_eq!(c.worst_joint.as_ref().map(|w| w.0), Some(spine));
        assert!(c.marks_at(turn.worst_frame).any(|m| m.joint == spine));
        assert!(turn.describe(c.fps).contains("Head"));
    }
}
