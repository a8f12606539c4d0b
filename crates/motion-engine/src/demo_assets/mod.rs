//! The demo's own characters and clips, made from code so the app ships motion it may
//! redistribute (the real mocap in `../shared/data` may not be): an adult human (walk,
//! march, sneaky walk), a child (walk), a dog (walk, and a crouch for the paper's
//! dog-sneaky pose constraint) and a spider (skeleton only), after the examples of Jain
//! & Liu's §3 "Results".
//!
//! Skeletons are BVH-style: identity rest rotations, centimetre offsets
//! (`metres_per_unit` 0.01), Y up, facing and walking along +Z, left side at +X; the
//! root has `Xposition Yposition Zposition Zrotation Xrotation Yrotation`, other joints
//! rotation channels in Z X Y order (the bipeds' knees, elbows, wrists, ankles and toes
//! are hinges with one `Xrotation`, the clavicles one `Zrotation`), and every limb,
//! the head and the tail end in an End Site named `<parent>.end`. Walks are whole gait
//! cycles at 30 fps driven by a gait phase: sinusoids for pelvis, spine, head, arms and
//! tail, and IK onto planted footprints for the legs (`gait`, `ik`), so the root's speed
//! is the stride over the cycle and stance feet do not skate. Output is deterministic.
//!
//! The files in `assets/` (one BVH per clip, plus `dog_crouch.bvh`, the crouch as a
//! one-frame clip, and `spider.bvh`, the spider's rest pose) are written by
//! [`write_assets`]; regenerate them with
//! `cargo test --test demo_assets -- --ignored` (test `regenerate_assets`), and the
//! other tests there fail when they drift from this code.
//!
//! Depends only on the core skeleton, clip, math and BVH export (and nalgebra for the
//! IK's normal equations); nothing here knows of the UI, the GPU or the solver.

mod biped;
mod characters;
mod gait;
mod ik;
mod quadruped;
mod rig;
mod styles;

pub use characters::{child, dog, human, spider};
pub use rig::dof_count;

use crate::clip::Clip;
use crate::export::{bvh::to_bvh_string, write_atomically};
use crate::skeleton::Pose;
use std::path::{Path, PathBuf};

/// The adult's ordinary walk (`Q_A` of every example in the paper).
pub fn human_walk() -> Clip {
    biped::walk("human_walk", &human(), &styles::HUMAN_WALK)
}

/// The adult marching: high knees, straight arms swung far (`Q_A'` of "child march" and
/// "dog march").
pub fn human_march() -> Clip {
    biped::walk("human_march", &human(), &styles::HUMAN_MARCH)
}

/// The adult sneaking: crouched, leaning forward, small slow steps, hands up in front
/// (`Q_A'` of "dog sneaky walk").
pub fn human_sneaky() -> Clip {
    biped::walk("human_sneaky", &human(), &styles::HUMAN_SNEAKY)
}

/// The child's walk (`Q_B` of "child march").
pub fn child_walk() -> Clip {
    biped::walk("child_walk", &child(), &styles::CHILD_WALK)
}

/// The dog's four-beat walk (`Q_B` of the dog examples).
pub fn dog_walk() -> Clip {
    quadruped::walk("dog_walk", &dog(), &styles::DOG_WALK)
}

/// The dog crouched, head and tail low, paws on the floor: the pose constraint of the
/// paper's "dog sneaky walk".
pub fn dog_crouch_pose() -> Pose {
    let skeleton = dog();
    quadruped::crouch(&skeleton).to_pose(&skeleton)
}

/// The crouch as a one-frame clip on the dog's skeleton.
pub fn dog_crouch() -> Clip {
    let skeleton = dog();
    let frame = quadruped::crouch(&skeleton);
    rig::clip_from_frames("dog_crouch", &skeleton, &[frame])
}

/// The spider standing in its rest pose, one frame.
pub fn spider_rest() -> Clip {
    let skeleton = spider();
    let frame = rig::Frame::rest(&skeleton);
    rig::clip_from_frames("spider", &skeleton, &[frame])
}

/// Every asset as (file name, clip).
pub fn asset_clips() -> Vec<(&'static str, Clip)> {
    vec![
        ("human_walk.bvh", human_walk()),
        ("human_march.bvh", human_march()),
        ("human_sneaky.bvh", human_sneaky()),
        ("child_walk.bvh", child_walk()),
        ("dog_walk.bvh", dog_walk()),
        ("dog_crouch.bvh", dog_crouch()),
        ("spider.bvh", spider_rest()),
    ]
}

/// Writes every asset into `dir` as BVH (each file atomically) and returns the paths.
///
/// # Errors
/// When `dir` cannot be created or a file cannot be written.
pub fn write_assets(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    for (file, clip) in asset_clips() {
        let path = dir.join(file);
        write_atomically(&path, to_bvh_string(&clip).as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::import::bvh;

    #[test]
    fn skeletons_come_back_unchanged_from_bvh() {
        for clip in [spider_rest(), dog_crouch()] {
            let back = bvh::parse(to_bvh_string(&clip).as_bytes(), "x.bvh").unwrap();
            assert_eq!(back.skeleton, clip.skeleton, "{}", clip.name);
        }
        for skeleton in [human(), child()] {
            let clip = rig::clip_from_frames("x", &skeleton, &[rig::Frame::rest(&skeleton)]);
            let back = bvh::parse(to_bvh_string(&clip).as_bytes(), "x.bvh").unwrap();
            assert_eq!(back.skeleton, skeleton);
        }
    }

    #[test]
    fn dof_counts_are_near_the_papers() {
        assert_eq!(dof_count(&human()), 42);
        assert_eq!(dof_count(&child()), 35);
        assert_eq!(dof_count(&dog()), 78);
        assert_eq!(dof_count(&spider()), 84);
    }

    #[test]
    fn every_rest_pose_stands_on_the_floor() {
        for skeleton in [human(), child(), dog(), spider()] {
            let world = skeleton.world_transforms(&skeleton.rest_pose());
            let lowest = world.iter().map(|w| w.position.y).fold(f64::MAX, f64::min);
            assert!(lowest.abs() < 1e-9, "lowest point at {lowest}");
        }
    }
}
