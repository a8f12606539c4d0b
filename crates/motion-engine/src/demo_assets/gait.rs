//! Gait timing and foot paths shared by the biped and quadruped generators.
//!
//! A leg touches down at phase `touchdown` of the gait cycle and stays on the ground
//! for the fraction `duty` of it. While it is down its foot is planted: the contact
//! point does not move in the world, so the body's forward speed is the stride length
//! over the cycle and nothing skates. A foot is a rigid segment from its foot joint to
//! a contact point (the ball, or a paw's tip) with an optional heel behind: it lands
//! on the heel, rolls flat, and peels off about the contact point, then swings along an
//! arc to the next footprint.

use super::rig::{lerp, smoothstep};
use glam::{DQuat, DVec3};
use std::f64::consts::PI;

/// Timing and speed of a periodic gait.
#[derive(Clone, Copy, Debug)]
pub struct Gait {
    pub cycle_secs: f64,
    /// Fraction of the cycle each foot is on the ground.
    pub duty: f64,
    /// Forward travel per cycle (one stride of each leg), skeleton units.
    pub stride_cm: f64,
}

impl Gait {
    pub fn speed_cm_per_sec(&self) -> f64 {
        self.stride_cm / self.cycle_secs
    }

    /// Phase in [0, 1) of the cycle at `t`.
    pub fn phase(&self, t: f64) -> f64 {
        (t / self.cycle_secs).rem_euclid(1.0)
    }

    /// Forward root position at `t` (constant speed from z = 0).
    pub fn travel_cm(&self, t: f64) -> f64 {
        self.speed_cm_per_sec() * t
    }
}

/// Where one leg is in its cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LegPhase {
    /// On the ground for footprint `step`; `u` runs 0 → 1 over the stance.
    Stance { step: i64, u: f64 },
    /// In the air from footprint `step` to `step + 1`; `v` runs 0 → 1.
    Swing { step: i64, v: f64 },
}

pub fn leg_phase(gait: &Gait, touchdown: f64, t: f64) -> LegPhase {
    let s = t / gait.cycle_secs - touchdown;
    let step = s.floor();
    let phi = s - step;
    if phi < gait.duty {
        LegPhase::Stance {
            step: step as i64,
            u: phi / gait.duty,
        }
    } else {
        LegPhase::Swing {
            step: step as i64,
            v: (phi - gait.duty) / (1.0 - gait.duty),
        }
    }
}

/// The rigid foot, in the foot joint's frame (equal to the world's when the foot is
/// flat and points along +Z).
#[derive(Clone, Copy, Debug)]
pub struct FootShape {
    /// From the foot joint to the contact point: the ball, or a paw's tip.
    pub contact: DVec3,
    /// A point on the sole behind the foot joint that touches down first.
    pub heel: Option<DVec3>,
    /// From the contact point to the tip of a toe segment, when the contact point is a
    /// toe joint.
    pub toe_tip: Option<DVec3>,
}

/// How a foot moves through one cycle.
#[derive(Clone, Copy, Debug)]
pub struct FootStyle {
    /// Toes-up pitch at heel strike (radians); the foot rolls flat by `heel_roll_end`.
    pub heel_strike_pitch: f64,
    pub heel_roll_end: f64,
    /// Heel-up pitch reached at toe-off, rolling about the contact point from
    /// `heel_off_start` of the stance.
    pub toe_off_pitch: f64,
    pub heel_off_start: f64,
    /// Extra height of the foot joint at the top of the swing, above the line from
    /// lift-off to touchdown.
    pub lift_cm: f64,
    /// Where in the swing (0..1) the foot is highest.
    pub lift_peak: f64,
    /// Extra heel-up pitch at mid-swing: a paw folding back as it is carried forward.
    pub swing_fold: f64,
    /// Below 1 the foot is carried forward early in the swing and comes down in front
    /// (a marching knee lift); 1 moves it at an even ease.
    pub swing_lead: f64,
}

/// Where a foot is and how it is tilted: the foot joint's world position, the foot's
/// pitch about the world X axis (positive: heel up) and the toe segment's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootPose {
    pub foot_joint: DVec3,
    pub pitch: f64,
    pub toe_pitch: f64,
}

impl FootPose {
    fn rotation(pitch: f64) -> DQuat {
        DQuat::from_rotation_x(pitch)
    }

    /// World position of the contact point.
    pub fn contact(&self, shape: &FootShape) -> DVec3 {
        self.foot_joint + Self::rotation(self.pitch) * shape.contact
    }

    /// World position of the toe tip, when the foot has a toe segment.
    pub fn toe_tip(&self, shape: &FootShape) -> Option<DVec3> {
        shape
            .toe_tip
            .map(|tip| self.contact(shape) + Self::rotation(self.toe_pitch) * tip)
    }

    /// The pose with the foot pitched by `pitch` about a sole point fixed in the world,
    /// from the flat pose with the foot joint at `flat_foot_joint`.
    fn rolled(flat_foot_joint: DVec3, pivot_in_foot: DVec3, pitch: f64) -> FootPose {
        let pivot = flat_foot_joint + pivot_in_foot;
        FootPose {
            foot_joint: pivot - Self::rotation(pitch) * pivot_in_foot,
            pitch,
            toe_pitch: pitch.min(0.0),
        }
    }
}

/// A foot's path: its footprints and its stance and swing motion.
#[derive(Clone, Copy, Debug)]
pub struct FootPath {
    pub shape: FootShape,
    pub style: FootStyle,
    /// Touchdown phase of this leg in the cycle.
    pub touchdown: f64,
    /// Lateral position of the footprints.
    pub x_cm: f64,
    /// Footprint (flat foot joint) ahead of the root at mid-stance.
    pub ahead_cm: f64,
}

impl FootPath {
    /// The flat foot-joint position of footprint `step`.
    pub fn footprint(&self, gait: &Gait, step: i64) -> DVec3 {
        let mid_stance_secs = (step as f64 + self.touchdown + gait.duty / 2.0) * gait.cycle_secs;
        DVec3::new(
            self.x_cm,
            -self.shape.contact.y,
            gait.travel_cm(mid_stance_secs) + self.ahead_cm,
        )
    }

    fn stance(&self, gait: &Gait, step: i64, u: f64) -> FootPose {
        let flat = self.footprint(gait, step);
        let s = &self.style;
        if let Some(heel) = self.shape.heel.filter(|_| u < s.heel_roll_end) {
            let pitch = -s.heel_strike_pitch * (1.0 - smoothstep(u / s.heel_roll_end));
            return FootPose::rolled(flat, heel, pitch);
        }
        let peel = smoothstep((u - s.heel_off_start) / (1.0 - s.heel_off_start));
        FootPose::rolled(flat, self.shape.contact, s.toe_off_pitch * peel)
    }

    fn swing(&self, gait: &Gait, step: i64, v: f64) -> FootPose {
        let from = self.stance(gait, step, 1.0);
        let to = self.stance(gait, step + 1, 0.0);
        let along = smoothstep(1.0 - (1.0 - v).powf(1.0 / self.style.swing_lead));
        // A bump that rises from lift-off, peaks at `lift_peak` and settles at touchdown.
        let skew = v.powf((0.5f64).ln() / self.style.lift_peak.ln());
        let bump = (PI * skew).sin();
        let mut foot_joint = from.foot_joint.lerp(to.foot_joint, along);
        foot_joint.y =
            lerp(from.foot_joint.y, to.foot_joint.y, smoothstep(v)) + self.style.lift_cm * bump;
        // The fold is undone by 80 % of the swing so the paw lands already open.
        let fold = (PI * (v / 0.8).min(1.0)).sin();
        let pitch = lerp(from.pitch, to.pitch, smoothstep(v)) + self.style.swing_fold * fold;
        // The toe stays flat as it leaves the floor, then lines up with the foot.
        let toe_pitch = lerp(from.toe_pitch, pitch, smoothstep((v - 0.1) / 0.4));
        FootPose {
            foot_joint,
            pitch,
            toe_pitch,
        }
    }

    pub fn pose(&self, gait: &Gait, t: f64) -> FootPose {
        match leg_phase(gait, self.touchdown, t) {
            LegPhase::Stance { step, u } => self.stance(gait, step, u),
            LegPhase::Swing { step, v } => self.swing(gait, step, v),
        }
    }
}

/// `cos(2π(phase − at))`: 1 at `at`, −1 half a cycle later.
pub fn wave(phase: f64, at: f64) -> f64 {
    (2.0 * PI * (phase - at)).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> (Gait, FootPath) {
        let gait = Gait {
            cycle_secs: 1.0,
            duty: 0.6,
            stride_cm: 100.0,
        };
        let path = FootPath {
            shape: FootShape {
                contact: DVec3::new(0.0, -7.0, 12.0),
                heel: Some(DVec3::new(0.0, -7.0, -5.0)),
                toe_tip: Some(DVec3::new(0.0, 0.0, 6.0)),
            },
            style: FootStyle {
                heel_strike_pitch: 0.2,
                heel_roll_end: 0.15,
                toe_off_pitch: 0.6,
                heel_off_start: 0.6,
                lift_cm: 10.0,
                lift_peak: 0.4,
                swing_fold: 0.0,
                swing_lead: 1.0,
            },
            touchdown: 0.0,
            x_cm: 9.0,
            ahead_cm: 0.0,
        };
        (gait, path)
    }

    #[test]
    fn the_contact_point_is_still_and_on_the_floor_from_foot_flat_to_toe_off() {
        let (gait, path) = path();
        let first = path.pose(&gait, 0.2).contact(&path.shape);
        for k in 0..=30 {
            let t = 0.1 + 0.5 * k as f64 / 30.0;
            let p = path.pose(&gait, t);
            assert!((p.contact(&path.shape) - first).length() < 1e-9, "t {t}");
            assert!(first.y.abs() < 1e-9);
            assert!(p.toe_tip(&path.shape).unwrap().y.abs() < 1e-9);
        }
    }

    #[test]
    fn the_foot_moves_one_stride_per_cycle_and_continuously() {
        let (gait, path) = path();
        let a = path.pose(&gait, 0.3).foot_joint;
        let b = path.pose(&gait, 1.3).foot_joint;
        assert!((b - a - DVec3::new(0.0, 0.0, 100.0)).length() < 1e-9);
        let mut prev = path.pose(&gait, 0.0).foot_joint;
        for k in 1..=300 {
            let p = path.pose(&gait, k as f64 / 150.0).foot_joint;
            assert!((p - prev).length() < 3.0, "jump at {k}");
            prev = p;
        }
    }
}
