//! A clip: a skeleton with a pose per frame at a fixed rate, plus the mesh it came with.

use crate::core::mesh::SkinnedMesh;
use crate::core::skeleton::{Pose, Skeleton, WorldTransform};
use glam::DVec3;

#[derive(Clone, Debug)]
pub struct Clip {
    /// A display name (file stem and animation name).
    pub name: String,
    pub skeleton: Skeleton,
    pub fps: f64,
    pub poses: Vec<Pose>,
    /// The skinned mesh of a glTF character, kept for display and export.
    pub mesh: Option<SkinnedMesh>,
}

impl Clip {
    pub fn frame_count(&self) -> usize {
        self.poses.len()
    }

    pub fn duration_secs(&self) -> f64 {
        if self.poses.len() < 2 {
            0.0
        } else {
            (self.poses.len() - 1) as f64 / self.fps
        }
    }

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
}
