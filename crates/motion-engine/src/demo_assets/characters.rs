//! The four demo skeletons. Offsets are in centimetres with at most two decimals, so a
//! BVH file (six decimals) reads them back exactly. Y is up, the characters face +Z and
//! their left side is at +X. Every rest pose (all angles zero) stands on the floor, so
//! a character is usable without an example clip.

use super::rig::{SkeletonBuilder, HINGE_X, HINGE_Z, ZXY};
use crate::skeleton::Skeleton;

/// The two sides, left (+X) first.
pub const SIDES: [(&str, f64); 2] = [("Left", 1.0), ("Right", -1.0)];

fn mirrored(offset: [f64; 3], side: f64) -> [f64; 3] {
    [offset[0] * side, offset[1], offset[2]]
}

/// Segment offsets of a biped's leg, left side.
struct LegDims {
    up_leg: [f64; 3],
    knee: [f64; 3],
    ankle: [f64; 3],
    /// The ball of the foot (a Toe joint) and the toe tip, or just the foot's tip.
    toe: Option<[f64; 3]>,
    tip: [f64; 3],
}

/// Segment offsets of a biped's arm, left side.
struct ArmDims {
    shoulder: Option<[f64; 3]>,
    arm: [f64; 3],
    elbow: [f64; 3],
    wrist: [f64; 3],
    tip: [f64; 3],
}

fn biped_leg(b: &mut SkeletonBuilder, hips: usize, side: (&str, f64), d: &LegDims) {
    let (name, s) = side;
    let up_leg = b.joint(&format!("{name}UpLeg"), hips, mirrored(d.up_leg, s), ZXY);
    let leg = b.joint(&format!("{name}Leg"), up_leg, mirrored(d.knee, s), HINGE_X);
    let foot = b.joint(&format!("{name}Foot"), leg, mirrored(d.ankle, s), HINGE_X);
    match d.toe {
        Some(toe) => {
            let toe = b.joint(&format!("{name}Toe"), foot, mirrored(toe, s), HINGE_X);
            b.end_site(toe, mirrored(d.tip, s));
        }
        None => {
            b.end_site(foot, mirrored(d.tip, s));
        }
    }
}

fn biped_arm(b: &mut SkeletonBuilder, chest: usize, side: (&str, f64), d: &ArmDims) {
    let (name, s) = side;
    let parent = match d.shoulder {
        Some(o) => b.joint(&format!("{name}Shoulder"), chest, mirrored(o, s), HINGE_Z),
        None => chest,
    };
    let arm = b.joint(&format!("{name}Arm"), parent, mirrored(d.arm, s), ZXY);
    let fore_arm = b.joint(
        &format!("{name}ForeArm"),
        arm,
        mirrored(d.elbow, s),
        HINGE_X,
    );
    let hand = b.joint(
        &format!("{name}Hand"),
        fore_arm,
        mirrored(d.wrist, s),
        HINGE_X,
    );
    b.end_site(hand, mirrored(d.tip, s));
}

/// An adult, 1.74 m tall with the hips at 99 cm standing (93.5 cm on average in the
/// walk and the march): 21 joints and 5 end sites (25 bones), 42 DOFs. Knees, elbows,
/// wrists, ankles and toes are hinges about X and the clavicles shrug about Z; the rest
/// have three channels.
pub fn human() -> Skeleton {
    let mut b = SkeletonBuilder::new();
    let hips = b.root("Hips", [0.0, 99.0, 0.0]);
    let leg = LegDims {
        up_leg: [9.0, -5.0, 0.0],
        knee: [0.0, -44.0, 0.0],
        ankle: [0.0, -43.0, 0.0],
        toe: Some([0.0, -7.0, 12.0]),
        tip: [0.0, 0.0, 6.0],
    };
    for side in SIDES {
        biped_leg(&mut b, hips, side, &leg);
    }
    let spine = b.joint("Spine", hips, [0.0, 10.0, -1.0], ZXY);
    let chest = b.joint("Chest", spine, [0.0, 15.0, 0.0], ZXY);
    let neck = b.joint("Neck", chest, [0.0, 22.0, -1.0], ZXY);
    let head = b.joint("Head", neck, [0.0, 9.0, 2.0], ZXY);
    b.end_site(head, [0.0, 19.0, 1.0]);
    let arm = ArmDims {
        shoulder: Some([3.0, 17.0, -1.0]),
        arm: [15.0, 0.0, 0.0],
        elbow: [1.0, -29.0, 0.0],
        wrist: [0.0, -26.0, 0.0],
        tip: [0.0, -18.0, 0.0],
    };
    for side in SIDES {
        biped_arm(&mut b, chest, side, &arm);
    }
    b.build()
}

/// A child of about five, 1.13 m tall with the hips at 60 cm: shorter legs for the
/// torso and a bigger head than the adult, no chest, clavicle or toe joints. 16 joints
/// and 5 end sites (20 bones), 35 DOFs.
pub fn child() -> Skeleton {
    let mut b = SkeletonBuilder::new();
    let hips = b.root("Hips", [0.0, 60.0, 0.0]);
    let leg = LegDims {
        up_leg: [6.0, -4.0, 0.0],
        knee: [0.0, -25.0, 0.0],
        ankle: [0.0, -25.0, 0.0],
        toe: None,
        tip: [0.0, -6.0, 10.0],
    };
    for side in SIDES {
        biped_leg(&mut b, hips, side, &leg);
    }
    let spine = b.joint("Spine", hips, [0.0, 13.0, -1.0], ZXY);
    let neck = b.joint("Neck", spine, [0.0, 16.0, -1.0], ZXY);
    let head = b.joint("Head", neck, [0.0, 5.0, 1.0], ZXY);
    b.end_site(head, [0.0, 19.0, 1.0]);
    let arm = ArmDims {
        shoulder: None,
        arm: [11.0, 13.0, -1.0],
        elbow: [0.5, -17.0, 0.0],
        wrist: [0.0, -14.0, 0.0],
        tip: [0.0, -10.0, 0.0],
    };
    for side in SIDES {
        biped_arm(&mut b, spine, side, &arm);
    }
    b.build()
}

/// A medium dog with the hips at 45 cm, head at +Z: spine, neck and tail chains, front
/// legs named as arms (`Shoulder`, `Arm`, `ForeArm`, `Hand`) like the MANN dog, hind legs
/// as legs (`UpLeg`, `Leg`, `Foot`, `Toe`). 25 joints with three channels each and 6 end sites
/// (30 bones), 78 DOFs.
pub fn dog() -> Skeleton {
    let mut b = SkeletonBuilder::new();
    let hips = b.root("Hips", [0.0, 45.0, 0.0]);
    let spine = b.joint("Spine", hips, [0.0, 1.0, 12.0], ZXY);
    let spine1 = b.joint("Spine1", spine, [0.0, 0.0, 14.0], ZXY);
    let neck = b.joint("Neck", spine1, [0.0, 2.0, 10.0], ZXY);
    let neck1 = b.joint("Neck1", neck, [0.0, 7.0, 6.0], ZXY);
    let head = b.joint("Head", neck1, [0.0, 6.0, 5.0], ZXY);
    b.end_site(head, [0.0, -3.0, 16.0]);
    for (name, s) in SIDES {
        let shoulder = b.joint(
            &format!("{name}Shoulder"),
            spine1,
            mirrored([5.0, -2.0, 6.0], s),
            ZXY,
        );
        let arm = b.joint(
            &format!("{name}Arm"),
            shoulder,
            mirrored([1.0, -10.0, 3.0], s),
            ZXY,
        );
        let fore_arm = b.joint(&format!("{name}ForeArm"), arm, [0.0, -12.0, -4.0], ZXY);
        let hand = b.joint(&format!("{name}Hand"), fore_arm, [0.0, -15.0, 1.0], ZXY);
        b.end_site(hand, [0.0, -7.0, 4.0]);
    }
    let tail = b.joint("Tail", hips, [0.0, 2.0, -7.0], ZXY);
    let tail1 = b.joint("Tail1", tail, [0.0, -2.0, -9.0], ZXY);
    let tail2 = b.joint("Tail2", tail1, [0.0, -4.0, -9.0], ZXY);
    b.end_site(tail2, [0.0, -5.0, -9.0]);
    for (name, s) in SIDES {
        let up_leg = b.joint(
            &format!("{name}UpLeg"),
            hips,
            mirrored([7.0, -4.0, -2.0], s),
            ZXY,
        );
        let leg = b.joint(&format!("{name}Leg"), up_leg, [0.0, -14.0, 7.0], ZXY);
        let foot = b.joint(&format!("{name}Foot"), leg, [0.0, -13.0, -8.0], ZXY);
        let toe = b.joint(&format!("{name}Toe"), foot, [0.0, -11.0, 1.0], ZXY);
        b.end_site(toe, [0.0, -3.0, 4.0]);
    }
    b.build()
}

/// Rounds to the 0.01 cm that a BVH offset keeps exactly.
fn cm(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// A leg of the spider, `splay` radians from straight sideways towards the front and
/// `reach` times the middle legs' length.
fn spider_leg(
    b: &mut SkeletonBuilder,
    body: usize,
    name: &str,
    side: f64,
    attach_z: f64,
    splay: f64,
    reach: f64,
) {
    let out = |length: f64, rise: f64| {
        [
            cm(side * length * reach * splay.cos()),
            rise,
            cm(length * reach * splay.sin()),
        ]
    };
    let coxa = b.joint(
        &format!("{name}Coxa"),
        body,
        [side * 5.0, 0.0, attach_z],
        ZXY,
    );
    let femur = b.joint(&format!("{name}Femur"), coxa, out(5.0, 1.0), ZXY);
    let tibia = b.joint(&format!("{name}Tibia"), femur, out(18.0, 14.0), ZXY);
    b.end_site(tibia, out(20.0, -45.0));
}

/// An eight-legged spider with the body at 30 cm: Body, Head and Abdomen, and legs
/// `Leg{L|R}{1..4}` of Coxa, Femur and Tibia, the front and back pairs longer. In the
/// rest pose each leg rises to its knee and comes down to the floor. 27 joints with three
/// channels each and 10 end sites (36 bones), 84 DOFs (the paper's 48 would need hinge
/// femurs and tibias).
pub fn spider() -> Skeleton {
    let mut b = SkeletonBuilder::new();
    let body = b.root("Body", [0.0, 30.0, 0.0]);
    let head = b.joint("Head", body, [0.0, 1.0, 9.0], ZXY);
    b.end_site(head, [0.0, 0.0, 7.0]);
    let abdomen = b.joint("Abdomen", body, [0.0, 2.0, -8.0], ZXY);
    b.end_site(abdomen, [0.0, 3.0, -22.0]);
    // (attachment z, splay towards the front, relative length) of legs 1 to 4.
    let legs = [
        (7.0, 0.9, 1.15),
        (2.5, 0.3, 1.0),
        (-2.5, -0.3, 0.95),
        (-7.0, -0.9, 1.1),
    ];
    for (letter, side) in [("L", 1.0), ("R", -1.0)] {
        for (k, (z, splay, reach)) in legs.iter().enumerate() {
            spider_leg(
                &mut b,
                body,
                &format!("Leg{letter}{}", k + 1),
                side,
                *z,
                *splay,
                *reach,
            );
        }
    }
    b.build()
}
