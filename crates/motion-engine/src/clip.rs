//! A clip: a skeleton with a pose per frame at a fixed rate, plus the mesh it came with.

use crate::mesh::SkinnedMesh;
use crate::skeleton::{Pose, Skeleton, WorldTransform};
use glam::DVec3;

/// A motion: a skeleton with one pose per frame at a fixed rate.
#[derive(Clone, Debug)]
pub struct Clip {
    /// A display name (file stem and animation name).
    pub name: String,
    /// The joints and their rest transforms.
    pub skeleton: Skeleton,
    /// Frames per second.
    pub fps: f64,
    /// One local pose per frame.
    pub poses: Vec<Pose>,
    /// The skinned mesh of a glTF character, kept for display and export.
    pub mesh: Option<SkinnedMesh>,
}

impl Clip {
    /// Frames in the clip.
    pub fn frame_count(&self) -> usize {
        self.poses.len()
    }

    /// Seconds from the first frame to the last (0 for fewer than two frames).
    pub fn duration_secs(&self) -> f64 {
        if self.poses.len() < 2 {
            0.0
        } else {
            (self.poses.len() - 1) as f64 / self.fps
        }
    }

    /// World transforms of every joint at `frame`.
    pub fn world_transforms(&self, frame: usize) -> Vec<WorldTransform> {
        self.skeleton.world_transforms(&self.poses[frame])
    }

    /// World positions of every joint at every frame.
    pub fn world_positions(&self) -> Vec<Vec<DVec3>> {
        self.poses
            .iter()
            .map(|p| {
                self.skeleton
                    .world_transforms(p)
                    .iter()
                    .map(|w| w.position)
                    .collect()
            })
            .collect()
    }

    /// Resamples to `fps` (ALGORITHM.md §1): linear translations, slerped rotations.
    /// The last sample never passes the clip's last frame.
    pub fn resampled(&self, fps: f64) -> Clip {
        let n = self.poses.len();
        if n < 2 || (fps - self.fps).abs() < 1e-9 {
            let mut c = self.clone();
            c.fps = fps;
            return c;
        }
        let count = ((self.duration_secs() * fps) + 1e-6).floor() as usize + 1;
        let poses = (0..count)
            .map(|k| {
                let t = k as f64 / fps * self.fps;
                let i = (t.floor() as usize).min(n - 2);
                let a = (t - i as f64).clamp(0.0, 1.0);
                let (p0, p1) = (&self.poses[i], &self.poses[i + 1]);
                Pose {
                    translations: p0
                        .translations
                        .iter()
                        .zip(&p1.translations)
                        .map(|(x, y)| x.lerp(*y, a))
                        .collect(),
                    rotations: p0
                        .rotations
                        .iter()
                        .zip(&p1.rotations)
                        .map(|(x, y)| x.slerp(*y, a).normalize())
                        .collect(),
                }
            })
            .collect();
        Clip {
            name: self.name.clone(),
            skeleton: self.skeleton.clone(),
            fps,
            poses,
            mesh: self.mesh.clone(),
        }
    }

    /// Whether nothing moves: fewer than two frames, or every joint's local transform
    /// stays within `STILL_DEGREES` of turn and `STILL_SHARE` of the skeleton's size of
    /// its first frame (a rest pose, a T-pose or an empty stack exported as two keys).
    pub fn is_static(&self) -> bool {
        /// Turns below this many degrees are taken as no motion.
        const STILL_DEGREES: f64 = 0.05;
        /// Moves below this share of the skeleton's extent are taken as no motion.
        const STILL_SHARE: f64 = 1e-4;
        let Some(first) = self.poses.first() else {
            return true;
        };
        if self.poses.len() < 2 {
            return true;
        }
        let world = self.skeleton.world_transforms(first);
        let (lo, hi) = world.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), w| (lo.min(w.position), hi.max(w.position)),
        );
        let size = (hi - lo).max_element().max(1e-9);
        let cos_half = (STILL_DEGREES.to_radians() / 2.0).cos();
        self.poses.iter().skip(1).all(|p| {
            p.translations
                .iter()
                .zip(&first.translations)
                .all(|(a, b)| (*a - *b).length() <= STILL_SHARE * size)
                && p.rotations
                    .iter()
                    .zip(&first.rotations)
                    .all(|(a, b)| a.dot(*b).abs() >= cos_half)
        })
    }

    /// Frames `start..end` as a new clip.
    pub fn trimmed(&self, start: usize, end: usize) -> Clip {
        let end = end.min(self.poses.len());
        let start = start.min(end);
        Clip {
            poses: self.poses[start..end].to_vec(),
            ..self.clone()
        }
    }

    /// Frames between two times in seconds.
    pub fn trimmed_secs(&self, start_secs: f64, end_secs: f64) -> Clip {
        let s = (start_secs * self.fps).round().max(0.0) as usize;
        let e = (end_secs * self.fps).round().max(0.0) as usize + 1;
        self.trimmed(s, e)
    }

    /// The clip of a Z-up file turned to the core's Y-up world (a −90° turn about X
    /// applied to every root joint; the mesh follows its joints).
    pub fn z_up_to_y_up(&self) -> Clip {
        self.turned_about_x(-std::f64::consts::FRAC_PI_2)
    }

    /// The clip with every root joint turned about the world X axis by `angle`.
    pub fn turned_about_x(&self, angle: f64) -> Clip {
        let turn = glam::DQuat::from_rotation_x(angle);
        let mut clip = self.clone();
        let roots: Vec<usize> = (0..clip.skeleton.len())
            .filter(|&j| clip.skeleton.joints[j].parent.is_none())
            .collect();
        for &j in &roots {
            let joint = &mut clip.skeleton.joints[j];
            joint.offset = turn * joint.offset;
            joint.rest_rotation = turn * joint.rest_rotation;
            for pose in &mut clip.poses {
                pose.translations[j] = turn * pose.translations[j];
                pose.rotations[j] = turn * pose.rotations[j];
            }
        }
        clip
    }
}

#[cfg(test)]
mod up_axis_tests {
    use super::*;
    use crate::skeleton::Joint;
    use glam::DQuat;

    #[test]
    fn a_z_up_leg_stands_up() {
        let joint = |name: &str, parent, offset| Joint {
            name: name.into(),
            parent,
            offset,
            rest_rotation: DQuat::IDENTITY,
            scale: 1.0,
            channels: Vec::new(),
            rotation_order: None,
            end_site: false,
        };
        let skeleton = Skeleton {
            joints: vec![
                joint("Hips", None, DVec3::new(0.0, 0.0, 1.0)),
                joint("Head", Some(0), DVec3::new(0.0, 0.0, 0.5)),
            ],
            metres_per_unit: 1.0,
        };
        let clip = Clip {
            name: "z".into(),
            poses: vec![skeleton.rest_pose()],
            skeleton,
            fps: 30.0,
            mesh: None,
        };
        let world = clip.z_up_to_y_up().world_transforms(0);
        assert!((world[1].position - DVec3::new(0.0, 1.5, 0.0)).length() < 1e-12);
    }
}
