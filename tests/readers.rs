//! The files real tools write, read as the animator would want (issue 14, "Read the
//! files real tools write"): every rig and clip in ../shared/data reads, repaired where
//! it must be and saying so; the default animation is the first that moves; a flaw that
//! is merely imperfect (a scene without nodes, a compressed mesh, a skin weight of
//! 1.0108) never loses the character.

mod common;

use motion_engine::import::{import_clip, ImportOptions, Imported};
use std::path::{Path, PathBuf};

fn read(path: &Path) -> Imported {
    import_clip(path, &ImportOptions::default())
        .unwrap_or_else(|e| panic!("{} must read: {e}", path.display()))
}

fn rig(mocap: &Path, name: &str) -> PathBuf {
    mocap.join("../rigs").join(name)
}

#[test]
fn every_file_in_the_data_set_reads_and_moves() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let mut all = Vec::new();
    common::clip_files(&mocap.join("../rigs"), &mut all);
    common::clip_files(&mocap, &mut all);
    assert!(all.len() >= 40, "found only {} files", all.len());
    let mut failures = Vec::new();
    for path in &all {
        match import_clip(path, &ImportOptions::default()) {
            Ok(imported) => {
                let clip = &imported.clip;
                let finite = clip.poses.iter().all(|p| {
                    p.translations.iter().all(|t| t.is_finite())
                        && p.rotations.iter().all(|r| r.is_finite())
                });
                if !finite || clip.skeleton.joints.is_empty() {
                    failures.push(format!("{}: non-finite or empty", path.display()));
                }
                // The default animation is one that moves, wherever the file has one.
                if clip.is_static() {
                    failures.push(format!(
                        "{}: read '{:?}', which does not move",
                        path.display(),
                        imported.animation_name()
                    ));
                }
                println!(
                    "{}: {} joints, {} frames, animation {:?}, notes {:?}",
                    path.display(),
                    clip.skeleton.len(),
                    clip.frame_count(),
                    imported.animation_name(),
                    imported.notes
                );
            }
            Err(e) => failures.push(format!("{}: {e}", path.display())),
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// A glTF scene may leave out `nodes`; the gltf crate requires it.
#[test]
fn a_scene_without_nodes_is_read_and_said() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let imported = read(&rig(&mocap, "humanoid/gdquest_gdbot_robot.glb"));
    assert!(imported.clip.skeleton.len() > 40);
    assert!(imported.clip.mesh.is_some());
    assert!(
        imported.notes.iter().any(|n| n.contains("no nodes")),
        "{:?}",
        imported.notes
    );
}

/// A Draco-compressed mesh: the skeleton, skin and animations are plain and are read;
/// the compressed parts are left out of the display mesh, and the reader says so.
#[test]
fn a_draco_mesh_keeps_its_skeleton_and_animations() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let path = rig(&mocap, "humanoid/quaternius_space_mech_draco.glb");
    let imported = read(&path);
    assert!(imported.clip.skeleton.len() >= 13);
    assert!(imported.animations.len() >= 17);
    assert!(!imported.clip.is_static());
    assert!(
        imported
            .notes
            .iter()
            .any(|n| n.contains("KHR_draco_mesh_compression")),
        "{:?}",
        imported.notes
    );
    // Every animation by name.
    let walk = import_clip(
        &path,
        &ImportOptions {
            animation: Some("Walk".into()),
            ..ImportOptions::default()
        },
    )
    .unwrap();
    assert!(walk.clip.frame_count() > 10 && !walk.clip.is_static());
}

/// Blender 2.7x's FBX writes skin weights of 1.0108: normalised, and said.
#[test]
fn skin_weights_a_little_over_one_are_normalised() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let imported = read(&rig(&mocap, "quadruped/quaternius_dog_bone_nnn.fbx"));
    assert!(
        imported.notes.iter().any(|n| n.contains("repaired")),
        "{:?}",
        imported.notes
    );
    let mesh = imported.clip.mesh.expect("the dog keeps its mesh");
    for w in mesh.primitives.iter().flat_map(|p| &p.weights) {
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{w:?}");
    }
}

/// A first stack that is empty (a common Mixamo and Blender export) is passed over for
/// the first that moves; asked for by name, it is read as it is.
#[test]
fn an_empty_first_stack_is_passed_over() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let path = rig(&mocap, "humanoid/quaternius_human_mixamolike.fbx");
    let imported = read(&path);
    assert_eq!(imported.animation, Some(1), "{:?}", imported.animations);
    assert!(!imported.clip.is_static());
    assert!(
        imported
            .notes
            .iter()
            .any(|n| n.contains("first that moves") && n.contains("ArmatureAction.001")),
        "{:?}",
        imported.notes
    );
    let first = import_clip(
        &path,
        &ImportOptions {
            animation: Some("0".into()),
            ..ImportOptions::default()
        },
    )
    .unwrap();
    assert!(first.clip.is_static());
    // A glTF file whose first animation is a one-frame RESET.
    let quadbot = read(&rig(&mocap, "quadruped/godot_quadbot_enemy.glb"));
    assert_ne!(quadbot.animation_name(), Some("RESET"));
    assert!(!quadbot.clip.is_static());
}
