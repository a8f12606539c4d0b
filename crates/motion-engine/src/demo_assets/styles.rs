//! The numbers behind each demo clip. Angles in radians; see `BipedStyle` and
//! `DogStyle` for what each one moves.

use super::biped::BipedStyle;
use super::gait::{FootStyle, Gait};
use super::quadruped::DogStyle;

const HUMAN_FOOT: FootStyle = FootStyle {
    heel_strike_pitch: 0.25,
    heel_roll_end: 0.15,
    toe_off_pitch: 0.6,
    heel_off_start: 0.5,
    lift_cm: 7.0,
    lift_peak: 0.35,
    swing_fold: 0.0,
    swing_lead: 1.0,
};

/// An ordinary walk: 1.0 s per cycle (two steps), 1.3 m strides, 1.3 m/s.
pub const HUMAN_WALK: BipedStyle = BipedStyle {
    gait: Gait {
        cycle_secs: 1.0,
        duty: 0.6,
        stride_cm: 130.0,
    },
    cycles: 5,
    foot: HUMAN_FOOT,
    step_half_width_cm: 8.0,
    foot_ahead_cm: -3.0,
    pelvis_height_cm: 93.5,
    bob_cm: 2.0,
    sway_cm: 2.5,
    pelvis_yaw: 0.08,
    pelvis_roll: 0.05,
    pelvis_tilt: 0.05,
    spine_lean: 0.03,
    chest_counter: 0.5,
    head_pitch: 0.05,
    arm_flex: -0.05,
    arm_swing: 0.3,
    arm_abduct: 0.08,
    elbow_flex: 0.2,
    elbow_swing: 0.25,
    knee_prior: 0.3,
};

/// A march: the knee lifted high, straight arms swung far, upright, 1.2 s per cycle.
pub const HUMAN_MARCH: BipedStyle = BipedStyle {
    gait: Gait {
        cycle_secs: 1.2,
        duty: 0.6,
        stride_cm: 120.0,
    },
    cycles: 4,
    foot: FootStyle {
        heel_strike_pitch: 0.1,
        heel_roll_end: 0.1,
        toe_off_pitch: 0.5,
        heel_off_start: 0.55,
        lift_cm: 34.0,
        lift_peak: 0.5,
        swing_fold: 0.0,
        swing_lead: 0.5,
    },
    step_half_width_cm: 8.0,
    foot_ahead_cm: -3.0,
    pelvis_height_cm: 93.5,
    bob_cm: 1.5,
    sway_cm: 2.5,
    pelvis_yaw: 0.04,
    pelvis_roll: 0.04,
    pelvis_tilt: 0.0,
    spine_lean: -0.04,
    chest_counter: 0.3,
    head_pitch: -0.03,
    arm_flex: -0.15,
    arm_swing: 0.6,
    arm_abduct: 0.06,
    elbow_flex: 0.03,
    elbow_swing: 0.0,
    knee_prior: 0.4,
};

/// A sneak: crouched on bent knees, leaning forward with the hands up in front, short
/// slow steps (1.6 s per cycle, 0.6 m strides).
pub const HUMAN_SNEAKY: BipedStyle = BipedStyle {
    gait: Gait {
        cycle_secs: 1.6,
        duty: 0.7,
        stride_cm: 60.0,
    },
    cycles: 3,
    foot: FootStyle {
        heel_strike_pitch: 0.05,
        heel_roll_end: 0.1,
        toe_off_pitch: 0.45,
        heel_off_start: 0.55,
        lift_cm: 9.0,
        lift_peak: 0.4,
        swing_fold: 0.0,
        swing_lead: 1.0,
    },
    step_half_width_cm: 10.0,
    foot_ahead_cm: 3.0,
    pelvis_height_cm: 80.0,
    bob_cm: 1.0,
    sway_cm: 3.0,
    pelvis_yaw: 0.05,
    pelvis_roll: 0.03,
    pelvis_tilt: 0.25,
    spine_lean: 0.35,
    chest_counter: 0.3,
    head_pitch: -0.05,
    arm_flex: -1.5,
    arm_swing: 0.08,
    arm_abduct: 0.15,
    elbow_flex: 1.2,
    elbow_swing: 0.1,
    knee_prior: 0.8,
};

/// A child's walk: 0.8 s per cycle, 0.72 m strides, 0.9 m/s.
pub const CHILD_WALK: BipedStyle = BipedStyle {
    gait: Gait {
        cycle_secs: 0.8,
        duty: 0.6,
        stride_cm: 72.0,
    },
    cycles: 6,
    foot: FootStyle {
        heel_strike_pitch: 0.2,
        heel_roll_end: 0.15,
        toe_off_pitch: 0.5,
        heel_off_start: 0.5,
        lift_cm: 5.0,
        lift_peak: 0.35,
        swing_fold: 0.0,
        swing_lead: 1.0,
    },
    step_half_width_cm: 6.0,
    foot_ahead_cm: -2.0,
    pelvis_height_cm: 58.0,
    bob_cm: 1.5,
    sway_cm: 2.0,
    pelvis_yaw: 0.08,
    pelvis_roll: 0.05,
    pelvis_tilt: 0.04,
    spine_lean: 0.02,
    chest_counter: 0.4,
    head_pitch: 0.05,
    arm_flex: -0.05,
    arm_swing: 0.35,
    arm_abduct: 0.12,
    elbow_flex: 0.25,
    elbow_swing: 0.25,
    knee_prior: 0.3,
};

/// The dog's walk: 0.6 s per cycle, 0.5 m strides, 0.83 m/s.
pub const DOG_WALK: DogStyle = DogStyle {
    gait: Gait {
        cycle_secs: 0.6,
        duty: 0.62,
        stride_cm: 50.0,
    },
    cycles: 7,
    fore_foot: FootStyle {
        heel_strike_pitch: 0.0,
        heel_roll_end: 0.0,
        toe_off_pitch: 0.35,
        heel_off_start: 0.6,
        lift_cm: 7.0,
        lift_peak: 0.4,
        swing_fold: 1.0,
        swing_lead: 0.6,
    },
    hind_foot: FootStyle {
        heel_strike_pitch: 0.0,
        heel_roll_end: 0.0,
        toe_off_pitch: 0.4,
        heel_off_start: 0.6,
        lift_cm: 7.0,
        lift_peak: 0.4,
        swing_fold: 0.3,
        swing_lead: 1.0,
    },
    hips_height_cm: 43.5,
    bob_cm: 0.8,
    sway_cm: 0.6,
    yaw: 0.03,
    roll: 0.02,
    spine_bend: 0.04,
    head_nod: 0.04,
    tail_raise: 0.3,
    tail_wag: 0.25,
    fore_ahead_cm: -3.0,
    hind_ahead_cm: 0.0,
};
