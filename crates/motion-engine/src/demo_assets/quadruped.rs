//! The dog: a four-beat lateral-sequence walk (left hind, left fore, right hind, right
//! fore touch down a quarter cycle apart) and a crouch. Paws are solved by IK onto
//! their foot paths (`gait`) or onto the floor; spine, neck and tail follow sinusoids.

use super::gait::{leg_phase, wave, FootPath, FootShape, FootStyle, Gait, LegPhase};
use super::ik::{self, Dof, Target};
use super::rig::{clip_from_frames, Frame, FPS};
use crate::clip::Clip;
use crate::math::Axis;
use crate::skeleton::Skeleton;
use glam::DVec3;
use std::f64::consts::PI;

/// Everything that makes the dog's walk, angles in radians.
#[derive(Clone, Copy, Debug)]
pub struct DogStyle {
    pub gait: Gait,
    pub cycles: usize,
    pub fore_foot: FootStyle,
    pub hind_foot: FootStyle,
    pub hips_height_cm: f64,
    pub bob_cm: f64,
    pub sway_cm: f64,
    pub yaw: f64,
    pub roll: f64,
    /// Side-to-side bend of each spine joint.
    pub spine_bend: f64,
    /// Nod of the neck, twice per cycle.
    pub head_nod: f64,
    pub tail_raise: f64,
    pub tail_wag: f64,
    /// Footprints ahead of where the paw stands in the rest pose, at mid-stance.
    pub fore_ahead_cm: f64,
    pub hind_ahead_cm: f64,
}

struct DogLeg {
    /// `Shoulder`, `Arm`, `ForeArm`, `Hand` or `UpLeg`, `Leg`, `Foot`, `Toe`.
    chain: [usize; 4],
    tip: usize,
    front: bool,
    path: FootPath,
}

struct DogRig {
    hips: usize,
    spine: [usize; 2],
    neck: [usize; 2],
    head: usize,
    tail: [usize; 3],
    legs: Vec<DogLeg>,
}

fn joint(skeleton: &Skeleton, name: &str) -> usize {
    skeleton
        .find(name)
        .unwrap_or_else(|| panic!("the demo dog has no joint '{name}'"))
}

/// Touchdown phases of the lateral-sequence walk.
const LEGS: [(&str, bool, f64); 4] = [
    ("Left", false, 0.0),
    ("Left", true, 0.25),
    ("Right", false, 0.5),
    ("Right", true, 0.75),
];

impl DogRig {
    fn new(skeleton: &Skeleton, style: Option<&DogStyle>) -> DogRig {
        let rest = skeleton.world_transforms(&skeleton.rest_pose());
        let root = rest[0].position;
        let legs = LEGS
            .iter()
            .map(|&(side, front, touchdown)| {
                let names = if front {
                    ["Shoulder", "Arm", "ForeArm", "Hand"]
                } else {
                    ["UpLeg", "Leg", "Foot", "Toe"]
                };
                let chain = names.map(|n| joint(skeleton, &format!("{side}{n}")));
                let tip = joint(skeleton, &format!("{}.end", skeleton.joints[chain[3]].name));
                let paw = rest[chain[3]].position - root;
                let (foot, ahead) = match style {
                    Some(s) if front => (s.fore_foot, s.fore_ahead_cm),
                    Some(s) => (s.hind_foot, s.hind_ahead_cm),
                    None => (STILL_FOOT, 0.0),
                };
                let path = FootPath {
                    shape: FootShape {
                        contact: skeleton.joints[tip].offset,
                        heel: None,
                        toe_tip: None,
                    },
                    style: foot,
                    touchdown,
                    x_cm: paw.x,
                    ahead_cm: paw.z + ahead,
                };
                DogLeg {
                    chain,
                    tip,
                    front,
                    path,
                }
            })
            .collect();
        DogRig {
            hips: joint(skeleton, "Hips"),
            spine: [joint(skeleton, "Spine"), joint(skeleton, "Spine1")],
            neck: [joint(skeleton, "Neck"), joint(skeleton, "Neck1")],
            head: joint(skeleton, "Head"),
            tail: [
                joint(skeleton, "Tail"),
                joint(skeleton, "Tail1"),
                joint(skeleton, "Tail2"),
            ],
            legs,
        }
    }
}

/// A foot that never lifts (for the crouch).
const STILL_FOOT: FootStyle = FootStyle {
    heel_strike_pitch: 0.0,
    heel_roll_end: 0.0,
    toe_off_pitch: 0.0,
    heel_off_start: 1.0,
    lift_cm: 0.0,
    lift_peak: 0.5,
    swing_fold: 0.0,
    swing_lead: 1.0,
};

/// Per chain joint (shoulder blade or hip first, paw last): how stiffly the IK holds its
/// flexion, the flexion of the crouch, and the extra flexion at mid-swing. Positive X
/// turns a hanging segment's lower end backwards.
struct LegShape {
    stiffness: [f64; 4],
    crouch: [f64; 4],
    fold: [f64; 4],
}

/// The front leg: the elbow points back, the carpus folds the paw back in the swing.
const FORE_LEG: LegShape = LegShape {
    stiffness: [5e-2, 3e-2, 5e-3, 5e-3],
    crouch: [0.0, 0.7, -1.0, 0.35],
    fold: [0.0, -0.1, -0.7, 1.0],
};

/// The hind leg: the stifle points forward, the hock back.
const HIND_LEG: LegShape = LegShape {
    stiffness: [2e-2, 5e-3, 5e-3, 5e-3],
    crouch: [-0.5, 0.9, -0.7, 0.3],
    fold: [-0.2, 0.6, -0.5, 0.2],
};

fn shape(leg: &DogLeg) -> &'static LegShape {
    if leg.front {
        &FORE_LEG
    } else {
        &HIND_LEG
    }
}

/// The leg's angles the IK may use, stiffer away from the sagittal plane.
fn leg_dofs(leg: &DogLeg) -> Vec<Dof> {
    let mut dofs = Vec::with_capacity(12);
    for (&j, &bend) in leg.chain.iter().zip(&shape(leg).stiffness) {
        dofs.push(Dof::new(j, Axis::X, -1.8, 1.8, bend));
        dofs.push(Dof::new(j, Axis::Y, -0.5, 0.5, 0.3));
        dofs.push(Dof::new(j, Axis::Z, -0.5, 0.5, 0.3));
    }
    dofs
}

/// Sets the preferred flexion of the leg: `crouch` and `fold` from 0 (standing) to 1.
fn prefer(leg: &DogLeg, crouch: f64, fold: f64, frame: &mut Frame) {
    let s = shape(leg);
    for (k, &j) in leg.chain.iter().enumerate() {
        frame.set(j, Axis::X, crouch * s.crouch[k] + fold * s.fold[k]);
    }
}

fn solve_leg(skeleton: &Skeleton, leg: &DogLeg, paw: DVec3, tip: DVec3, frame: &mut Frame) {
    let targets = [
        Target {
            joint: leg.chain[3],
            position: paw,
            weight: 1.0,
        },
        Target {
            joint: leg.tip,
            position: tip,
            weight: 1.0,
        },
    ];
    ik::solve(skeleton, frame, &leg_dofs(leg), &targets);
}

fn body(rig: &DogRig, style: &DogStyle, t: f64, frame: &mut Frame) {
    let g = &style.gait;
    let phase = g.phase(t);
    frame.root_cm = DVec3::new(
        style.sway_cm * wave(phase, 0.25),
        style.hips_height_cm - style.bob_cm * wave(2.0 * phase, 0.2),
        g.travel_cm(t),
    );
    frame.set(rig.hips, Axis::Y, style.yaw * wave(phase, 0.1));
    frame.set(rig.hips, Axis::Z, style.roll * wave(phase, 0.3));
    for (k, &j) in rig.spine.iter().enumerate() {
        frame.set(
            j,
            Axis::Y,
            style.spine_bend * wave(phase, 0.15 + 0.1 * k as f64),
        );
    }
    let nod = style.head_nod * wave(2.0 * phase, 0.4);
    frame.set(rig.neck[0], Axis::X, nod);
    frame.set(rig.head, Axis::X, -0.6 * nod);
    frame.set(rig.head, Axis::Y, -0.5 * frame.get(rig.hips, Axis::Y));
    for (k, &j) in rig.tail.iter().enumerate() {
        let lag = 0.12 * k as f64;
        frame.set(j, Axis::X, if k == 0 { style.tail_raise } else { 0.0 });
        frame.set(
            j,
            Axis::Y,
            style.tail_wag * (2.0 * PI * (phase - lag)).sin(),
        );
    }
}

fn frame_at(skeleton: &Skeleton, rig: &DogRig, style: &DogStyle, t: f64) -> Frame {
    let mut frame = Frame::rest(skeleton);
    body(rig, style, t, &mut frame);
    for leg in &rig.legs {
        let fold = match leg_phase(&style.gait, leg.path.touchdown, t) {
            LegPhase::Swing { v, .. } => (PI * v).sin(),
            LegPhase::Stance { .. } => 0.0,
        };
        prefer(leg, 0.0, fold, &mut frame);
        let pose = leg.path.pose(&style.gait, t);
        solve_leg(
            skeleton,
            leg,
            pose.foot_joint,
            pose.contact(&leg.path.shape),
            &mut frame,
        );
    }
    frame
}

/// `style.cycles` whole cycles of the walk at `FPS`, looping like the bipeds' walks.
pub fn walk(name: &str, skeleton: &Skeleton, style: &DogStyle) -> Clip {
    let rig = DogRig::new(skeleton, Some(style));
    let frames_per_cycle = (style.gait.cycle_secs * FPS).round() as usize;
    let frames: Vec<Frame> = (0..style.cycles * frames_per_cycle)
        .map(|k| frame_at(skeleton, &rig, style, k as f64 / FPS))
        .collect();
    clip_from_frames(name, skeleton, &frames)
}

/// The dog crouched to sneak: body lowered by a third, head and tail low, every leg
/// bent with its paw where it stands in the rest pose.
pub fn crouch(skeleton: &Skeleton) -> Frame {
    let rig = DogRig::new(skeleton, None);
    let mut frame = Frame::rest(skeleton);
    frame.root_cm.y = 31.0;
    // Positive X pitches the +Z-pointing body and neck nose-down.
    frame.set(rig.hips, Axis::X, 0.06);
    frame.set(rig.spine[0], Axis::X, -0.05);
    frame.set(rig.neck[0], Axis::X, 0.45);
    frame.set(rig.neck[1], Axis::X, 0.3);
    frame.set(rig.head, Axis::X, -0.35);
    frame.set(rig.tail[0], Axis::X, -0.5);
    frame.set(rig.tail[1], Axis::X, -0.2);
    let rest = skeleton.world_transforms(&skeleton.rest_pose());
    for leg in &rig.legs {
        prefer(leg, 1.0, 0.0, &mut frame);
        solve_leg(
            skeleton,
            leg,
            rest[leg.chain[3]].position,
            rest[leg.tip].position,
            &mut frame,
        );
    }
    frame
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo_assets::{characters, styles};

    #[test]
    fn every_paw_follows_its_path_within_a_millimetre() {
        let skeleton = characters::dog();
        let style = styles::DOG_WALK;
        let rig = DogRig::new(&skeleton, Some(&style));
        for k in 0..(style.gait.cycle_secs * FPS).round() as usize {
            let t = k as f64 / FPS;
            let world =
                skeleton.world_transforms(&frame_at(&skeleton, &rig, &style, t).to_pose(&skeleton));
            for leg in &rig.legs {
                let pose = leg.path.pose(&style.gait, t);
                let paw = world[leg.chain[3]].position - pose.foot_joint;
                let tip = world[leg.tip].position - pose.contact(&leg.path.shape);
                assert!(
                    paw.length().max(tip.length()) < 0.1,
                    "frame {k}: {paw:?} {tip:?}"
                );
            }
        }
    }
}
