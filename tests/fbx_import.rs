//! FBX import (crates/motion-engine/src/import/fbx.rs): the FBX and the glTF of the same character import
//! to the same joints. Blender (PyPI `bpy` in `.venv-blender`) imports the Fox, Cesium Man
//! and a Bandai BVH walk and writes each scene both as FBX (binary 7.4, centimetres, Y up
//! or Z up, the BVH's bones renamed `mixamorig:*` as Mixamo names them) and as GLB
//! (tests/blender/export_fbx.py); our importers read both, and at every frame every joint
//! of the glTF is within 1e-4 h of the FBX joint of the same name (Mixamo's namespace
//! dropped). A hand-written ASCII FBX checks the unit and axis conversion and the names
//! without Blender, and an animated skeleton written at test time as ASCII FBX 7.4 and
//! as FBX 6.1 (tests/hostile/fbx_text.rs) the joint positions at every frame.

mod common;
#[path = "hostile/fbx_text.rs"]
mod fbx_text;

use motion_engine::clip::Clip;
use motion_engine::import::{fbx, load_clip, ImportOptions};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::Command;

const TOLERANCE_H: f64 = 1e-4;

/// Body height (first frame, metres).
fn height_m(clip: &Clip) -> f64 {
    let ys: Vec<f64> = clip
        .world_transforms(0)
        .iter()
        .map(|w| w.position.y)
        .collect();
    let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (hi - lo) * clip.skeleton.metres_per_unit
}

#[test]
fn fbx_and_gltf_of_the_same_character_give_the_same_joints() {
    let Some(mocap) = common::mocap_dir() else {
        return;
    };
    let Some(python) = common::blender_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_string_lossy().to_string();
    let fox = mocap.join("quadruped/fox.glb");
    let cesium = mocap.join("human/cesiumman_walk.glb");
    let bvh = mocap.join("human/bandai1_walk_old_001.bvh");
    // Scene rates as the clips' (whole numbers, as tests/blender/common.py needs).
    let fps = |p: &Path| load_clip(p, &ImportOptions::default()).unwrap().fps.round();
    let spec = json!([
        { "path": fox, "format": "glb", "fps": fps(&fox), "fbx": d("fox.fbx"), "glb": d("fox.glb"), "axis_up": "Y" },
        { "path": fox, "format": "glb", "fps": fps(&fox), "fbx": d("fox_zup.fbx"), "glb": d("fox2.glb"), "axis_up": "Z" },
        { "path": cesium, "format": "glb", "fps": fps(&cesium), "fbx": d("cesium.fbx"), "glb": d("cesium.glb"), "axis_up": "Y" },
        { "path": bvh, "format": "bvh", "fps": fps(&bvh), "bvh_scale": 0.01, "fbx": d("old_mixamo.fbx"), "glb": d("old.glb"), "axis_up": "Z", "prefix": "mixamorig:" },
    ]);
    let spec_path = dir.path().join("spec.json");
    std::fs::write(&spec_path, serde_json::to_vec(&spec).unwrap()).unwrap();
    let output = Command::new(&python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/blender/export_fbx.py"))
        .arg(&spec_path)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "export_fbx.py failed:\n{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    let mut worst_overall = 0.0f64;
    for item in spec.as_array().unwrap() {
        let (fbx_path, glb_path) = (
            PathBuf::from(item["fbx"].as_str().unwrap()),
            PathBuf::from(item["glb"].as_str().unwrap()),
        );
        let name = fbx_path.file_name().unwrap().to_string_lossy().to_string();
        let ours =
            load_clip(&fbx_path, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        let mut gltf =
            load_clip(&glb_path, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        for j in &mut gltf.skeleton.joints {
            if let Some(rest) = j.name.strip_prefix("mixamorig:") {
                j.name = rest.to_string();
            }
        }
        assert_eq!(ours.fps, gltf.fps, "{name}: frame rate");
        if gltf.frame_count() == ours.frame_count() + 1 {
            // Blender's glTF exporter starts Cesium Man's action at frame 0, its FBX
            // exporter at the action's first key (frame 1): compare from frame 1.
            println!("{name}: the glTF has one frame more, before the FBX's first; skipped");
            gltf = gltf.trimmed(1, gltf.frame_count());
        }
        assert_eq!(ours.frame_count(), gltf.frame_count(), "{name}: frames");
        assert_eq!(ours.skeleton.metres_per_unit, 1.0, "{name}: read in metres");
        let h = height_m(&gltf);
        let worst = common::worst_joint_distance_m(&gltf, &ours, false) / h;
        println!(
            "{name}: {} joints ({} in the glTF), {} frames, worst joint {worst:.2e} h (h = {h:.3} m)",
            ours.skeleton.len(),
            gltf.skeleton.len(),
            ours.frame_count()
        );
        assert!(
            worst <= TOLERANCE_H,
            "{name}: joints {worst} h from the glTF's"
        );
        assert_eq!(
            ours.mesh.is_some(),
            gltf.mesh.is_some(),
            "{name}: a skinned mesh"
        );
        worst_overall = worst_overall.max(worst);
    }
    println!("worst over all: {worst_overall:.2e} h");
    // Animation stacks by name; a missing one is an error that lists them.
    let fbx_path = dir.path().join("fox.fbx");
    let names = fbx::animation_names(&fbx_path).unwrap();
    assert!(!names.is_empty());
    let e = load_clip(
        &fbx_path,
        &ImportOptions {
            animation: Some("Nope".into()),
            ..Default::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("fox.fbx") && e.contains("Nope") && e.contains(&names[0]),
        "{e}"
    );
}

/// A Z-up FBX in centimetres (UnitScaleFactor 1: FBX counts centimetres per unit) with Mixamo names, written by hand.
pub const ASCII_FBX: &str = r#"; FBX 7.4.0 project file
FBXHeaderExtension:  {
	FBXHeaderVersion: 1003
	FBXVersion: 7400
}
GlobalSettings:  {
	Version: 1000
	Properties70:  {
		P: "UpAxis", "int", "Integer", "",2
		P: "UpAxisSign", "int", "Integer", "",1
		P: "FrontAxis", "int", "Integer", "",1
		P: "FrontAxisSign", "int", "Integer", "",-1
		P: "CoordAxis", "int", "Integer", "",0
		P: "CoordAxisSign", "int", "Integer", "",1
		P: "UnitScaleFactor", "double", "Number", "",1
		P: "TimeMode", "enum", "", "",6
	}
}
Objects:  {
	NodeAttribute: 10, "NodeAttribute::", "LimbNode" {
		TypeFlags: "Skeleton"
	}
	NodeAttribute: 20, "NodeAttribute::", "LimbNode" {
		TypeFlags: "Skeleton"
	}
	Model: 1, "Model::mixamorig:Hips", "LimbNode" {
		Version: 232
		Properties70:  {
			P: "Lcl Translation", "Lcl Translation", "", "A",0,0,100
		}
	}
	Model: 2, "Model::mixamorig:Spine", "LimbNode" {
		Version: 232
		Properties70:  {
			P: "Lcl Translation", "Lcl Translation", "", "A",0,0,50
		}
	}
}
Connections:  {
	C: "OO",1,0
	C: "OO",2,1
	C: "OO",10,1
	C: "OO",20,2
}
"#;

#[test]
fn an_ascii_fbx_in_centimetres_z_up_reads_in_metres_y_up() {
    let clip = fbx::parse(ASCII_FBX.as_bytes(), "hand.fbx", None).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = clip
        .skeleton
        .joints
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(names, ["Hips", "Spine"]);
    assert_eq!(clip.frame_count(), 1);
    let world = clip.world_transforms(0);
    let (hips, spine) = (world[0].position, world[1].position);
    println!("hips {hips}, spine {spine}");
    assert!(
        (hips - glam::DVec3::new(0.0, 1.0, 0.0)).length() < 1e-9,
        "hips at {hips}"
    );
    assert!(
        (spine - glam::DVec3::new(0.0, 1.5, 0.0)).length() < 1e-9,
        "spine at {spine}"
    );
}

/// ASCII FBX 7.4 and 6.1 written at test time: both read as Hips and Spine at 30 fps, 31
/// frames over the one-second take, and at every frame each joint is where the keys put
/// it (in metres: Hips at (t, 0.9, 0), Spine 0.4 m from it turned 90°·t about Z).
#[test]
fn animated_ascii_fbx_7_4_and_6_1_read_to_the_keyed_joint_positions() {
    for (file, text, stack) in [
        ("turn_7400.fbx", fbx_text::ascii_7400_animated(), "Turn"),
        ("turn_6100.fbx", fbx_text::ascii_6100_animated(), "Turn"),
    ] {
        let (clip, stacks) = fbx::parse_with_animations(text.as_bytes(), file, None)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(stacks, [stack], "{file}: animation stacks");
        let names: Vec<&str> = clip
            .skeleton
            .joints
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        assert_eq!(names, ["Hips", "Spine"], "{file}");
        assert_eq!(
            clip.skeleton.joints[1].parent,
            Some(0),
            "{file}: Spine's parent"
        );
        assert_eq!(clip.fps, 30.0, "{file}: frame rate");
        assert_eq!(clip.frame_count(), 31, "{file}: frames");
        let mut worst = 0.0f64;
        for k in 0..clip.frame_count() {
            let t = k as f64 / 30.0;
            let angle = std::f64::consts::FRAC_PI_2 * t;
            let hips = glam::DVec3::new(t, 0.9, 0.0);
            let spine = hips + 0.4 * glam::DVec3::new(-angle.sin(), angle.cos(), 0.0);
            let world = clip.world_transforms(k);
            for (got, want) in [(world[0].position, hips), (world[1].position, spine)] {
                worst = worst.max((got - want).length());
                assert!(
                    (got - want).length() < 1e-6,
                    "{file} frame {k}: a joint at {got}, expected {want}"
                );
            }
        }
        println!("{file}: 31 frames, worst joint {worst:.1e} m from the keys");
        // By name too, and a wrong name is an error naming the file and the stacks.
        assert!(fbx::parse(text.as_bytes(), file, Some("Turn")).is_ok());
        let e = fbx::parse(text.as_bytes(), file, Some("Nope"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(file) && e.contains("Nope") && e.contains("Turn"),
            "{e}"
        );
    }
}
