//! The ground-truth constructions of the evaluation: a known skeleton edit applied to
//! Bandai clips, so that the "truth" of a transfer onto the edited body is the same
//! edit applied to Q_A'. An edit scales the legs and the arms, folds one joint into its
//! children (they take its rotation; their offsets fold with its mean rotation over the
//! reference clip, so one edited skeleton serves every clip), may drop the toes and
//! may split bones with a joint that never turns. It keeps every kept joint's world
//! rotation.

use glam::DQuat;
use motion_engine::clip::Clip;
use motion_engine::math::mean_rotation;
use motion_engine::skeleton::{Joint, Pose, Skeleton};

/// What an edit does to the Bandai skeleton.
#[derive(Clone, Copy, Debug)]
pub struct EditSpec {
    /// How the edit reads in a table.
    pub name: &'static str,
    /// Scale of the thigh and shin bones (and of the root's travel).
    pub leg_scale: f64,
    /// Scale of the upper arm and forearm bones.
    pub arm_scale: f64,
    /// The joint folded into its children and dropped.
    pub fold: &'static str,
    pub drop_toes: bool,
    /// Joints whose bone (from the parent to them) gets a joint at its middle.
    pub split: &'static [&'static str],
}

/// The first edit: chest and toes dropped, legs ×0.8, arms ×1.2.
pub const EDIT_SHORT_LEGS: EditSpec = EditSpec {
    name: "legs x0.8, arms x1.2, no chest or toes",
    leg_scale: 0.8,
    arm_scale: 1.2,
    fold: "Chest",
    drop_toes: true,
    split: &[],
};

/// The second edit: the lower spine joint dropped, legs ×1.15, arms ×0.85, a joint added inside each
/// thigh and forearm, toes kept.
pub const EDIT_LONG_LEGS: EditSpec = EditSpec {
    name: "legs x1.15, arms x0.85, no spine joint, thighs and forearms split",
    leg_scale: 1.15,
    arm_scale: 0.85,
    fold: "Spine",
    drop_toes: false,
    split: &["LowerLeg_L", "LowerLeg_R", "Hand_L", "Hand_R"],
};

/// Where an edited joint comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Source {
    /// The old joint of that index.
    Old(usize),
    /// A joint the edit added; it never turns.
    Added,
}

/// The edit, fixed from a reference clip on the Bandai skeleton.
pub struct SkeletonEdit {
    skeleton: Skeleton,
    /// For each new joint, where it comes from.
    source_of_new: Vec<Source>,
    fold: usize,
    /// The folded joint's children (old indices).
    fold_children: Vec<usize>,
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
    pub fn new(reference: &Clip, spec: &EditSpec) -> Option<SkeletonEdit> {
        let sk = &reference.skeleton;
        let fold = sk.find(spec.fold)?;
        let fold_parent = sk.joints[fold].parent?;
        let is_toe = |j: usize| sk.joints[j].name.starts_with("Toes");
        let dropped = |j: usize| {
            j == fold || (spec.drop_toes && (is_toe(j) || sk.joints[j].parent.is_some_and(&is_toe)))
        };
        let fold_mean = mean_rotation(
            &reference
                .poses
                .iter()
                .map(|p| p.rotations[fold])
                .collect::<Vec<_>>(),
        );
        let mut source_of_new = Vec::new();
        let mut new_of_old = vec![None; sk.len()];
        let mut joints: Vec<Joint> = Vec::new();
        let mut fold_children = Vec::new();
        for (j, joint) in sk.joints.iter().enumerate() {
            if dropped(j) {
                continue;
            }
            let mut nj: Joint = joint.clone();
            if joint.parent == Some(fold) {
                fold_children.push(j);
                nj.parent = new_of_old[fold_parent];
                nj.offset = sk.joints[fold].offset + fold_mean * joint.offset;
            } else {
                nj.parent = joint.parent.and_then(|p| new_of_old[p]);
            }
            if is_leg_bone(&joint.name) {
                nj.offset *= spec.leg_scale;
            }
            if is_arm_bone(&joint.name) {
                nj.offset *= spec.arm_scale;
            }
            if spec.split.contains(&joint.name.as_str()) && nj.parent.is_some() {
                nj.offset *= 0.5;
                let mut mid = nj.clone();
                mid.name = format!("{}_split", joint.name);
                mid.rest_rotation = DQuat::IDENTITY;
                nj.parent = Some(joints.len());
                joints.push(mid);
                source_of_new.push(Source::Added);
            }
            new_of_old[j] = Some(joints.len());
            source_of_new.push(Source::Old(j));
            joints.push(nj);
        }
        Some(SkeletonEdit {
            skeleton: Skeleton {
                joints,
                metres_per_unit: sk.metres_per_unit,
            },
            source_of_new,
            fold,
            fold_children,
            root_scale: spec.leg_scale,
        })
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    /// One edited pose from a pose `p` of `clip`: each joint's local rotation from
    /// `rotation` (`None` for an added joint), its translation from the old joint's when
    /// that moves (the root's), scaled by `root_scale`.
    fn pose_with(
        &self,
        moving: &[bool],
        p: &Pose,
        root_scale: f64,
        rotation: impl Fn(usize) -> DQuat,
    ) -> Pose {
        let mut pose = Pose {
            translations: Vec::with_capacity(self.skeleton.len()),
            rotations: Vec::with_capacity(self.skeleton.len()),
        };
        for (n, source) in self.source_of_new.iter().enumerate() {
            let offset = self.skeleton.joints[n].offset;
            match *source {
                Source::Added => {
                    pose.translations.push(offset);
                    pose.rotations.push(DQuat::IDENTITY);
                }
                Source::Old(o) => {
                    pose.translations.push(if moving[o] {
                        p.translations[o] * root_scale
                    } else {
                        offset
                    });
                    pose.rotations.push(rotation(o));
                }
            }
        }
        pose
    }

    /// The old joints whose translation moves in `clip` (by over a millimetre: a take
    /// whose position channels repeat the offsets with rounding has none but the root).
    fn moving_joints(clip: &Clip) -> Vec<bool> {
        let tolerance = 1e-3 / clip.skeleton.metres_per_unit.max(1e-12);
        (0..clip.skeleton.len())
            .map(|o| {
                clip.poses.iter().any(|p| {
                    (p.translations[o] - clip.poses[0].translations[o]).length() > tolerance
                })
            })
            .collect()
    }

    /// The same motion on the edited skeleton (world rotations kept; the root's
    /// translation scaled with the legs).
    pub fn apply(&self, clip: &Clip) -> Clip {
        let moving = Self::moving_joints(clip);
        let poses = clip
            .poses
            .iter()
            .map(|p| {
                self.pose_with(&moving, p, self.root_scale, |o| {
                    if self.fold_children.contains(&o) {
                        p.rotations[self.fold] * p.rotations[o]
                    } else {
                        p.rotations[o]
                    }
                })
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
    /// same-named joint of `clip` (the folded joint's rotation is lost); the root
    /// translation is scaled by the ratio of mean root heights of the two examples.
    pub fn copy_by_name(&self, clip: &Clip, root_height_ratio: f64) -> Clip {
        let moving = Self::moving_joints(clip);
        let poses = clip
            .poses
            .iter()
            .map(|p| self.pose_with(&moving, p, root_height_ratio, |o| p.rotations[o]))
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
