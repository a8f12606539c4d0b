//! The ground-truth construction of the evaluation: a known skeleton edit (drop the
//! toes and the chest, legs ×0.8, arms ×1.2) applied to Bandai clips so that the
//! "truth" of a transfer onto the edited body is the same edit applied to Q_A'. The
//! edit keeps every kept joint's world rotation; the chest's children fold in the
//! chest's rotation (their offsets fold with its mean rotation over the reference clip,
//! so one edited skeleton serves every clip).

use glam::DQuat;
use motion_engine::clip::Clip;
use motion_engine::math::mean_rotation;
use motion_engine::skeleton::{Joint, Pose, Skeleton};

pub const LEG_SCALE: f64 = 0.8;
pub const ARM_SCALE: f64 = 1.2;

/// The edit, fixed from a reference clip on the Bandai skeleton.
pub struct SkeletonEdit {
    skeleton: Skeleton,
    /// For each new joint, its old index.
    old_of_new: Vec<usize>,
    chest: usize,
    /// The chest's children (old indices).
    chest_children: Vec<usize>,
    root_scale: f64,
}

fn is_leg_bone(name: &str) -> bool {
    name.starts_with("LowerLeg") || name.starts_with("Foot")
}

fn is_arm_bone(name: &str) -> bool {
    name.starts_with("LowerArm") || name.starts_with("Hand")
}

impl SkeletonEdit {
    /// `None` when the clip is not on the Bandai skeleton.
    pub fn new(reference: &Clip) -> Option<SkeletonEdit> {
        let sk = &reference.skeleton;
        let chest = sk.find("Chest")?;
        let spine = sk.joints[chest].parent?;
        let dropped = |j: usize| {
            j == chest
                || sk.joints[j].name.starts_with("Toes")
                || sk.joints[j]
                    .parent
                    .is_some_and(|p| sk.joints[p].name.starts_with("Toes"))
        };
        let chest_mean = mean_rotation(
            &reference
                .poses
                .iter()
                .map(|p| p.rotations[chest])
                .collect::<Vec<_>>(),
        );
        let mut old_of_new = Vec::new();
        let mut new_of_old = vec![None; sk.len()];
        let mut joints = Vec::new();
        let mut chest_children = Vec::new();
        for (j, joint) in sk.joints.iter().enumerate() {
            if dropped(j) {
                continue;
            }
            let mut nj: Joint = joint.clone();
            if joint.parent == Some(chest) {
                chest_children.push(j);
                nj.parent = new_of_old[spine];
                nj.offset = sk.joints[chest].offset + chest_mean * joint.offset;
            } else {
                nj.parent = joint.parent.and_then(|p| new_of_old[p]);
            }
            if is_leg_bone(&joint.name) {
                nj.offset *= LEG_SCALE;
            }
            if is_arm_bone(&joint.name) {
                nj.offset *= ARM_SCALE;
            }
            new_of_old[j] = Some(joints.len());
            old_of_new.push(j);
            joints.push(nj);
        }
        Some(SkeletonEdit {
            skeleton: Skeleton {
                joints,
                metres_per_unit: sk.metres_per_unit,
            },
            old_of_new,
            chest,
            chest_children,
            root_scale: LEG_SCALE,
        })
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// The same motion on the edited skeleton (world rotations kept; the root's
    /// translation scaled with the legs).
    pub fn apply(&self, clip: &Clip) -> Clip {
        let poses = clip
            .poses
            .iter()
            .map(|p| {
                let mut pose = Pose {
                    translations: Vec::new(),
                    rotations: Vec::new(),
                };
                for (n, &o) in self.old_of_new.iter().enumerate() {
                    let mut r = p.rotations[o];
                    if self.chest_children.contains(&o) {
                        r = p.rotations[self.chest] * r;
                    }
                    let moving =
                        (p.translations[o] - clip.skeleton.joints[o].offset).length() > 1e-6;
                    let t = if moving {
                        p.translations[o] * self.root_scale
                    } else {
                        self.skeleton.joints[n].offset
                    };
                    pose.translations.push(t);
                    pose.rotations.push(r);
                }
                pose
            })
            .collect();
        Clip {
            name: format!("{} (edited)", clip.name),
            skeleton: self.skeleton.clone(),
            fps: clip.fps,
            poses,
            mesh: None,
        }
    }

    /// "Copy joint angles by name": each edited joint takes the local rotation of the
    /// same-named joint of `clip` (the chest's rotation is lost); the root translation
    /// is scaled by the ratio of mean root heights of the two examples.
    pub fn copy_by_name(&self, clip: &Clip, root_height_ratio: f64) -> Clip {
        let poses = clip
            .poses
            .iter()
            .map(|p| Pose {
                translations: self
                    .old_of_new
                    .iter()
                    .enumerate()
                    .map(|(n, &o)| {
                        let moving =
                            (p.translations[o] - clip.skeleton.joints[o].offset).length() > 1e-6;
                        if moving {
                            p.translations[o] * root_height_ratio
                        } else {
                            self.skeleton.joints[n].offset
                        }
                    })
                    .collect(),
                rotations: self
                    .old_of_new
                    .iter()
                    .map(|&o| p.rotations[o])
                    .collect::<Vec<DQuat>>(),
            })
            .collect();
        Clip {
            name: format!("{} (copied by name)", clip.name),
            skeleton: self.skeleton.clone(),
            fps: clip.fps,
            poses,
            mesh: None,
        }
    }
}
