//! Walks of the two-legged characters (human and child): the pelvis travels at the
//! speed the stride gives, bobs twice and sways once per cycle, turns and rolls with
//! the legs; the chest counter-rotates, the head stays level, the arms swing against
//! the legs, and each leg is solved by IK onto its foot path (`gait`), so stance feet
//! stay planted.

use super::gait::{wave, FootPath, FootShape, FootStyle, Gait};
use super::ik::{self, Dof, Target};
use super::rig::{clip_from_frames, Frame, FPS};
use crate::clip::Clip;
use crate::math::Axis;
use crate::skeleton::Skeleton;
use glam::DVec3;

/// Everything that makes one walking style, angles in radians.
#[derive(Clone, Copy, Debug)]
pub struct BipedStyle {
    pub gait: Gait,
    pub cycles: usize,
    pub foot: FootStyle,
    /// Lateral distance of each footprint from the line of travel.
    pub step_half_width_cm: f64,
    /// Footprint ahead of the pelvis at mid-stance.
    pub foot_ahead_cm: f64,
    pub pelvis_height_cm: f64,
    pub bob_cm: f64,
    pub sway_cm: f64,
    pub pelvis_yaw: f64,
    pub pelvis_roll: f64,
    /// Forward tilt of the pelvis.
    pub pelvis_tilt: f64,
    /// Forward lean of the spine above the pelvis.
    pub spine_lean: f64,
    /// How far the chest turns against the pelvis, as a fraction of the pelvis's turn.
    pub chest_counter: f64,
    /// Pitch of the head in the world (positive looks down).
    pub head_pitch: f64,
    /// Mean shoulder flexion (negative: arm forward), swing amplitude and abduction.
    pub arm_flex: f64,
    pub arm_swing: f64,
    pub arm_abduct: f64,
    /// Elbow flexion at the back of the swing, and its extra at the front.
    pub elbow_flex: f64,
    pub elbow_swing: f64,
    /// Knee flexion the leg IK starts from and prefers.
    pub knee_prior: f64,
}

struct LegRig {
    up_leg: usize,
    leg: usize,
    foot: usize,
    toe: Option<usize>,
    tip: usize,
    path: FootPath,
}

struct ArmRig {
    shoulder: Option<usize>,
    arm: usize,
    fore_arm: usize,
    hand: usize,
    side: f64,
    /// Touchdown phase of the leg on the same side.
    touchdown: f64,
}

struct BipedRig {
    hips: usize,
    spine: Vec<usize>,
    neck: usize,
    head: usize,
    legs: Vec<LegRig>,
    arms: Vec<ArmRig>,
}

fn joint(skeleton: &Skeleton, name: &str) -> usize {
    skeleton
        .find(name)
        .unwrap_or_else(|| panic!("the demo biped has no joint '{name}'"))
}

impl BipedRig {
    fn new(skeleton: &Skeleton, style: &BipedStyle) -> BipedRig {
        let spine = ["Spine", "Chest"]
            .iter()
            .filter_map(|n| skeleton.find(n))
            .collect();
        let mut legs = Vec::new();
        let mut arms = Vec::new();
        for (k, (name, side)) in super::characters::SIDES.iter().enumerate() {
            let touchdown = 0.5 * k as f64;
            let foot = joint(skeleton, &format!("{name}Foot"));
            let toe = skeleton.find(&format!("{name}Toe"));
            let tip = joint(
                skeleton,
                &format!("{}.end", skeleton.joints[toe.unwrap_or(foot)].name),
            );
            let contact = toe.map_or(skeleton.joints[tip].offset, |t| skeleton.joints[t].offset);
            let shape = FootShape {
                contact,
                heel: Some(DVec3::new(0.0, contact.y, -0.4 * contact.z)),
                toe_tip: toe.map(|_| skeleton.joints[tip].offset),
            };
            let path = FootPath {
                shape,
                style: style.foot,
                touchdown,
                x_cm: side * style.step_half_width_cm,
                ahead_cm: style.foot_ahead_cm,
            };
            legs.push(LegRig {
                up_leg: joint(skeleton, &format!("{name}UpLeg")),
                leg: joint(skeleton, &format!("{name}Leg")),
                foot,
                toe,
                tip,
                path,
            });
            arms.push(ArmRig {
                shoulder: skeleton.find(&format!("{name}Shoulder")),
                arm: joint(skeleton, &format!("{name}Arm")),
                fore_arm: joint(skeleton, &format!("{name}ForeArm")),
                hand: joint(skeleton, &format!("{name}Hand")),
                side: *side,
                touchdown,
            });
        }
        BipedRig {
            hips: joint(skeleton, "Hips"),
            spine,
            neck: joint(skeleton, "Neck"),
            head: joint(skeleton, "Head"),
            legs,
            arms,
        }
    }
}

/// Pelvis position and rotation. Left heel strike is phase 0, right 0.5.
fn pelvis(rig: &BipedRig, style: &BipedStyle, t: f64, frame: &mut Frame) {
    let g = &style.gait;
    let phase = g.phase(t);
    let mid_left_stance = g.duty / 2.0;
    // Lowest in the middle of double support, highest at mid-stance.
    let lowest = (g.duty - 0.5) / 2.0;
    frame.root_cm = DVec3::new(
        style.sway_cm * wave(phase, mid_left_stance),
        style.pelvis_height_cm - style.bob_cm * wave(2.0 * phase, 2.0 * lowest),
        g.travel_cm(t),
    );
    // The left hip is forward at left heel strike (a positive yaw turns +X backwards),
    // and the swing side drops.
    frame.set(rig.hips, Axis::Y, -style.pelvis_yaw * wave(phase, 0.0));
    frame.set(
        rig.hips,
        Axis::Z,
        style.pelvis_roll * wave(phase, mid_left_stance),
    );
    frame.set(
        rig.hips,
        Axis::X,
        style.pelvis_tilt + 0.02 * wave(2.0 * phase, 2.0 * lowest),
    );
}

/// Spine lean and counter-rotation, and a head that keeps looking ahead.
fn spine_and_head(rig: &BipedRig, style: &BipedStyle, frame: &mut Frame) {
    let yaw = frame.get(rig.hips, Axis::Y);
    let roll = frame.get(rig.hips, Axis::Z);
    let tilt = frame.get(rig.hips, Axis::X);
    let n = rig.spine.len() as f64;
    for &j in &rig.spine {
        frame.set(j, Axis::X, style.spine_lean / n);
        frame.set(j, Axis::Y, -(1.0 + style.chest_counter) * yaw / n);
        frame.set(j, Axis::Z, -0.7 * roll / n);
    }
    let chest_yaw = -style.chest_counter * yaw;
    let pitch_left = style.head_pitch - tilt - style.spine_lean;
    for j in [rig.neck, rig.head] {
        frame.set(j, Axis::X, pitch_left / 2.0);
        frame.set(j, Axis::Y, -chest_yaw / 2.0);
        frame.set(j, Axis::Z, -0.3 * roll / 2.0);
    }
}

/// Each arm swings forward as the opposite leg does.
fn arms(rig: &BipedRig, style: &BipedStyle, t: f64, frame: &mut Frame) {
    let phase = style.gait.phase(t);
    for a in &rig.arms {
        // 1 when this arm is furthest back (its own leg forward), -1 furthest forward.
        let back = wave(phase, a.touchdown);
        frame.set(a.arm, Axis::X, style.arm_flex + style.arm_swing * back);
        frame.set(a.arm, Axis::Z, a.side * style.arm_abduct);
        frame.set(
            a.fore_arm,
            Axis::X,
            -(style.elbow_flex + style.elbow_swing * (1.0 - back) / 2.0),
        );
        frame.set(a.hand, Axis::X, -0.1);
        if let Some(s) = a.shoulder {
            frame.set(s, Axis::Z, a.side * 0.03 * (1.0 - back) / 2.0);
        }
    }
}

/// Solves one leg onto its foot path.
fn leg(skeleton: &Skeleton, leg: &LegRig, style: &BipedStyle, t: f64, frame: &mut Frame) {
    let pose = leg.path.pose(&style.gait, t);
    let shape = &leg.path.shape;
    let mut targets = vec![
        Target {
            joint: leg.foot,
            position: pose.foot_joint,
            weight: 1.0,
        },
        Target {
            joint: leg.toe.unwrap_or(leg.tip),
            position: pose.contact(shape),
            weight: 1.0,
        },
    ];
    let mut dofs = vec![
        Dof::new(leg.up_leg, Axis::X, -2.0, 1.0, 1e-2),
        Dof::new(leg.up_leg, Axis::Y, -0.7, 0.7, 5e-2),
        Dof::new(leg.up_leg, Axis::Z, -0.6, 0.6, 2e-2),
        Dof::new(leg.leg, Axis::X, 0.02, 2.5, 2e-3),
        Dof::new(leg.foot, Axis::X, -1.0, 1.0, 5e-3),
    ];
    if let (Some(toe), Some(tip)) = (leg.toe, pose.toe_tip(shape)) {
        targets.push(Target {
            joint: leg.tip,
            position: tip,
            weight: 1.0,
        });
        dofs.push(Dof::new(toe, Axis::X, -1.2, 1.0, 5e-3));
    }
    frame.set(leg.leg, Axis::X, style.knee_prior);
    ik::solve(skeleton, frame, &dofs, &targets);
}

fn frame_at(skeleton: &Skeleton, rig: &BipedRig, style: &BipedStyle, t: f64) -> Frame {
    let mut frame = Frame::rest(skeleton);
    pelvis(rig, style, t, &mut frame);
    spine_and_head(rig, style, &mut frame);
    arms(rig, style, t, &mut frame);
    for l in &rig.legs {
        leg(skeleton, l, style, t, &mut frame);
    }
    frame
}

/// `style.cycles` whole cycles of the walk at `FPS`; the frame after the last would
/// repeat the first one stride further on, so the clip loops.
pub fn walk(name: &str, skeleton: &Skeleton, style: &BipedStyle) -> Clip {
    let rig = BipedRig::new(skeleton, style);
    let frames_per_cycle = (style.gait.cycle_secs * FPS).round() as usize;
    let frames: Vec<Frame> = (0..style.cycles * frames_per_cycle)
        .map(|k| frame_at(skeleton, &rig, style, k as f64 / FPS))
        .collect();
    clip_from_frames(name, skeleton, &frames)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo_assets::{characters, styles};

    #[test]
    fn every_leg_follows_its_foot_path_within_a_millimetre_or_two() {
        let cases = [
            (characters::human(), styles::HUMAN_WALK),
            (characters::human(), styles::HUMAN_MARCH),
            (characters::human(), styles::HUMAN_SNEAKY),
            (characters::child(), styles::CHILD_WALK),
        ];
        for (skeleton, style) in cases {
            let rig = BipedRig::new(&skeleton, &style);
            let frames = (style.gait.cycle_secs * FPS).round() as usize;
            for k in 0..frames {
                let t = k as f64 / FPS;
                let world = skeleton
                    .world_transforms(&frame_at(&skeleton, &rig, &style, t).to_pose(&skeleton));
                for l in &rig.legs {
                    let pose = l.path.pose(&style.gait, t);
                    let contact =
                        world[l.toe.unwrap_or(l.tip)].position - pose.contact(&l.path.shape);
                    let ankle = world[l.foot].position - pose.foot_joint;
                    assert!(
                        ankle.length().max(contact.length()) < 0.2,
                        "frame {k}: {ankle:?} {contact:?}"
                    );
                }
            }
        }
    }
}
