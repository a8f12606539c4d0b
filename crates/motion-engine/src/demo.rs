//! The built-in demo cases: the six results of Jain & Liu's §3 on the project's own
//! assets (`assets/`, written by `demo_assets`): child march, dog march, dog march with a
//! pose constraint, dog sneaky walk, spider walk (manual pairs, no example motion) and
//! spider march. Q_A is the adult's walk in every case. Each case is a `TransferRequest`
//! whose clips are read through `import::load_clip`, the path a user's file takes; the
//! command line's `demo` and the app's demo menu both start from `case_request`.

use crate::character::{AnalysisError, Character};
use crate::clip::Clip;
use crate::constraints::{from_body_dofs, PoseConstraint};
use crate::correspondence::ManualPair;
use crate::export::bvh::{to_bvh_string_with, RotationChannels};
use crate::import::{bvh, load_clip, ImportError, ImportOptions};
use crate::pipeline::{self, PipelineError, PipelineSettings, Prepared, TransferRequest};
use glam::DQuat;
use std::ops::ControlFlow;
use std::path::PathBuf;

/// Why a demo case could not be built.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// No case of that name (`CASES`).
    #[error("unknown demo case '{0}'; the cases are {cases} and all", cases = CASES.join(", "))]
    UnknownCase(String),
    /// A demo asset did not load.
    #[error("loading the demo asset: {0}")]
    Asset(#[from] ImportError),
    /// Preparing or solving the case failed.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// Analysing a pose clip failed.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// A joint or marker the case names is not on its character.
    #[error("{0}")]
    Rig(String),
}

/// The paper's six results, in the order `all` runs them (spider-march needs
/// spider-walk's result).
pub const CASES: [&str; 6] = [
    "child-march",
    "dog-march",
    "dog-march-pose",
    "dog-sneaky",
    "spider-walk",
    "spider-march",
];

/// Sparse correspondence for the spider, which has no example motion (paper §3, "Spider
/// walk"), as (spider marker, human marker), sign +1 and the default gain. The legs walk
/// in the alternating tetrapod gait of real spiders: L1, R2, L3, R4 step together, in
/// phase with the human's left foot, and R1, L2, R3, L4 with the right, so each side
/// alternates and four legs are always down. Legs 2 to 4 follow the ankles, which lift
/// clear of the floor in the swing (the toe tips barely rise). The front legs follow the
/// hand that swings in phase with their group (the contralateral one, as arms swing
/// against the legs), so they reach forward like a spider's feelers. Head and abdomen
/// tips follow the human's head and hips, which hardly move in the travel frame: with
/// no tracked body marker the solver bobs the body to help the legs. Measured on this
/// walk: the body stays 29.7 to 30.3 cm high (rest 30) with these pairs against 19.5 to
/// 37.6 cm with the eight leg tips alone, and the front legs on the hands rather than the
/// feet cut the body's roll from ±12° to ±4.5°. Tibia (knee) markers driven by the
/// hands as well fought the leg tips: the solve left three legs in the air.
pub const SPIDER_PAIRS: [(&str, &str); 10] = [
    ("LegL1Tibia.end", "RightHand.end"),
    ("LegR1Tibia.end", "LeftHand.end"),
    ("LegR2Tibia.end", "LeftFoot"),
    ("LegL3Tibia.end", "LeftFoot"),
    ("LegR4Tibia.end", "LeftFoot"),
    ("LegL2Tibia.end", "RightFoot"),
    ("LegR3Tibia.end", "RightFoot"),
    ("LegL4Tibia.end", "RightFoot"),
    ("Head.end", "Head.end"),
    ("Abdomen.end", "Hips"),
];

/// The dog rearing up to "march on two feet" (paper §3, "Dog march with pose"): the
/// trunk pitched nose-up about the hips, the hind legs turned back so they stay under
/// it, the front legs lifted forward. The spine is held straight (pitch 0 from B's mean
/// pose): left free, the solver bends it back down to keep the tracked shoulder and
/// neck markers where the human's would put them, and the dog does not rear at all.
/// (joint, nose-up pitch in degrees about the joint's parent X axis).
const REARED_PITCH_DEG: [(&str, f64); 7] = [
    ("Hips", 35.0),
    ("Spine", 0.0),
    ("Spine1", 0.0),
    ("LeftUpLeg", -35.0),
    ("RightUpLeg", -35.0),
    ("LeftArm", 45.0),
    ("RightArm", 45.0),
];

/// The committed assets: `assets/` at the repository's root, else `./assets`.
pub fn assets_dir() -> PathBuf {
    let crate_assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    if crate_assets.is_dir() {
        crate_assets
    } else {
        PathBuf::from("assets")
    }
}

/// Loads one of the demo's assets by file name.
pub fn asset(file: &str) -> Result<Clip, DemoError> {
    Ok(load_clip(
        &assets_dir().join(file),
        &ImportOptions::default(),
    )?)
}

/// A request with Q_A the adult's walk and the default `PipelineSettings` (the demo
/// cases are the project's defaults at work, mean-shift term included).
fn request(
    source_new: Clip,
    target: Clip,
    target_has_example: bool,
) -> Result<TransferRequest, DemoError> {
    Ok(TransferRequest {
        source: asset("human_walk.bvh")?,
        source_new,
        target,
        target_has_example,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    })
}

/// The request of one case (`CASES`). spider-march first synthesises spider-walk.
pub fn case_request(case: &str) -> Result<TransferRequest, DemoError> {
    match case {
        "child-march" => request(asset("human_march.bvh")?, asset("child_walk.bvh")?, true),
        "dog-march" => request(asset("human_march.bvh")?, asset("dog_walk.bvh")?, true),
        "dog-march-pose" => dog_march_pose(),
        "dog-sneaky" => dog_sneaky(),
        "spider-walk" => spider_walk(),
        "spider-march" => {
            let walk = pipeline::run(&spider_walk()?, |_| ControlFlow::Continue(()))?.clip;
            spider_march(as_written(&walk)?)
        }
        other => Err(DemoError::UnknownCase(other.to_owned())),
    }
}

/// `clip` as it reads back from the BVH file the demo writes, so spider-march uses the
/// same example whether spider-walk ran in this process or not.
fn as_written(clip: &Clip) -> Result<Clip, DemoError> {
    Ok(bvh::parse(
        to_bvh_string_with(clip, RotationChannels::Three).as_bytes(),
        "spider-walk.bvh",
    )?)
}

/// The frame of Q_A' at which one of the human's knees is highest above the ground.
fn highest_knee_frame(p: &Prepared) -> Result<usize, DemoError> {
    let a2 = &p.source_new_analysis;
    let mut best = (0, f64::MIN);
    for knee in ["LeftLeg", "RightLeg"] {
        let i = p
            .source
            .markers
            .find(knee)
            .ok_or_else(|| DemoError::Rig(format!("the human has no marker {knee}")))?;
        for t in 0..a2.frames {
            let height = a2.markers[(3 * i + 1, t)];
            if height > best.1 {
                best = (t, height);
            }
        }
    }
    Ok(best.0)
}

/// Turns `joint` of body-DOF pose `q` by `delta` in its parent's frame (the world's,
/// less heading, for the body root).
fn rotate_joint(
    character: &Character,
    q: &mut [f64],
    joint: &str,
    delta: DQuat,
) -> Result<(), DemoError> {
    let j = character
        .skeleton
        .find(joint)
        .ok_or_else(|| DemoError::Rig(format!("the target has no joint {joint}")))?;
    let d = character
        .rotation_dof(j)
        .ok_or_else(|| DemoError::Rig(format!("joint {joint} has no rotation DOFs")))?;
    let turned = delta * character.joint_rotation(q, j);
    let relative = character.reference_rotations[j].inverse() * turned;
    let angles = character.orders[j].from_quat_near(relative, character.euler_angles(q, j));
    // A hinge keeps only its own channels of the turn.
    let n = character.rotation_channels[j];
    q[d..d + n].copy_from_slice(&angles[..n]);
    Ok(())
}

/// dog-march plus, at the frame of the human's highest knee, the dog reared up on its
/// hind legs: a subset constraint on the joints `REARED_PITCH_DEG` turns, weight 1.
fn dog_march_pose() -> Result<TransferRequest, DemoError> {
    let mut request = case_request("dog-march")?;
    let prepared = pipeline::prepare(&request)?;
    let frame = highest_knee_frame(&prepared)?;
    let target = &prepared.target;
    let mut q: Vec<f64> = prepared.problem.mean_pose_b.iter().copied().collect();
    for (joint, pitch_deg) in REARED_PITCH_DEG {
        // +Z (the dog's nose) turns up under a negative rotation about +X.
        rotate_joint(
            target,
            &mut q,
            joint,
            DQuat::from_rotation_x(-pitch_deg.to_radians()),
        )?;
    }
    let mut constraint = from_body_dofs(target, &q, frame, 1.0, false);
    constraint
        .joints
        .retain(|name, _| REARED_PITCH_DEG.iter().any(|(j, _)| j == name));
    request.constraints.push(constraint);
    Ok(request)
}

/// The crouch of `dog_crouch.bvh` in the target's body DOFs: analysed on a two-frame
/// clip (eigen analysis needs two), the root height rescaled from the crouch's own body
/// scale to the dog walk's.
fn crouch_body_dofs(p: &Prepared, crouch: &Clip) -> Result<Vec<f64>, DemoError> {
    let Some(first) = crouch.poses.first() else {
        return Err(DemoError::Rig("dog_crouch.bvh has no frame".into()));
    };
    let still = Clip {
        poses: vec![first.clone(), first.clone()],
        fps: p.source_new_analysis.fps,
        ..crouch.clone()
    };
    let analysis = p.target.analyze(&still)?;
    let mut q: Vec<f64> = analysis.body_dofs.column(0).iter().copied().collect();
    q[0] *= analysis.h / p.target_scale();
    Ok(q)
}

/// Human sneaky walk onto the dog, with the crouch held at frame 0: every joint and the
/// root height, weight 1 (paper §3, "Dog sneaky walk").
fn dog_sneaky() -> Result<TransferRequest, DemoError> {
    let mut request = request(asset("human_sneaky.bvh")?, asset("dog_walk.bvh")?, true)?;
    let prepared = pipeline::prepare(&request)?;
    let q = crouch_body_dofs(&prepared, &asset("dog_crouch.bvh")?)?;
    request
        .constraints
        .push(from_body_dofs(&prepared.target, &q, 0, 1.0, true));
    Ok(request)
}

fn spider_pairs() -> Vec<ManualPair> {
    SPIDER_PAIRS
        .iter()
        .map(|(target, source)| ManualPair {
            target: (*target).into(),
            source: (*source).into(),
            sign: Some(1.0),
            gain: None,
        })
        .collect()
}

/// The human walk onto the spider's skeleton alone, through `SPIDER_PAIRS`.
fn spider_walk() -> Result<TransferRequest, DemoError> {
    let mut request = request(asset("human_walk.bvh")?, asset("spider.bvh")?, false)?;
    request.pairs = spider_pairs();
    Ok(request)
}

/// The human march onto the spider with `walk` (spider-walk's result) as its Q_B.
pub fn spider_march(walk: Clip) -> Result<TransferRequest, DemoError> {
    request(asset("human_march.bvh")?, walk, true)
}

/// The pose constraints of a request, one line each.
pub fn describe_constraints(constraints: &[PoseConstraint]) -> Vec<String> {
    constraints
        .iter()
        .map(|c| {
            let joints: Vec<&str> = c.joints.keys().map(String::as_str).collect();
            let height = c
                .root_height_h
                .map_or(String::new(), |h| format!(", root height {h:.3} h"));
            format!(
                "frame {}, weight {}, {} joint(s) ({}){height}",
                c.frame,
                c.weight,
                joints.len(),
                joints.join(" ")
            )
        })
        .collect()
}
