//! glTF export → Khronos validator → glTF import round trips, on a small BVH made here and
//! on the real clips in ../shared/data (skipped with a message when absent). The
//! validator runs when tests/validator/node_modules exists (`npm ci` there).

mod common;
use glam::{DMat4, DVec3, DVec4};
use motion_engine::clip::Clip;
use motion_engine::export::gltf as export;
use motion_engine::import::{bvh, gltf as import};
use std::path::{Path, PathBuf};

const SMALL_BVH: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT Head
    {
      OFFSET 0 20 2
      CHANNELS 3 Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 8 0
      }
    }
  }
  JOINT LeftLeg
  {
    OFFSET 8 -2 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
  JOINT RightLeg
  {
    OFFSET -8 -2 0
    CHANNELS 3 Yrotation Zrotation Xrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
}
MOTION
Frames: 4
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0 0 0 0 10 0 0 0 0 -10
1 91 2 10 5 170 -20 30 5 60 -30 20 -45 10 0 5 20 -10
2 92 4 -175 10 -179 100 -20 30 170 85 10 -90 -80 30 0 -170 179
3 91 6 -120 -40 90 15 5 0 -60 10 -20 30 10 10 90 0 0
";

fn data_dir() -> Option<PathBuf> {
    let candidates = [
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data"),
        PathBuf::from("/work/shared/data"),
    ];
    let found = candidates.into_iter().find(|p| p.is_dir());
    if found.is_none() {
        common::missing(
            "the shared data set ../shared/data",
            "check out the project beside its shared/ folder",
        );
    }
    found
}

/// Largest extent of the joints' bounding box at frame 0, in metres.
fn body_size_m(clip: &Clip) -> f64 {
    let world = &clip.world_positions()[0];
    let lo = world.iter().fold(DVec3::INFINITY, |m, p| m.min(*p));
    let hi = world.iter().fold(DVec3::NEG_INFINITY, |m, p| m.max(*p));
    (hi - lo).max_element() * clip.skeleton.metres_per_unit
}

/// Every joint of `original` (matched by name) is within 1e-4 body sizes of its
/// re-imported self at every frame, in metres.
fn assert_same_motion(original: &Clip, back: &Clip) {
    assert_eq!(back.frame_count(), original.frame_count(), "frame count");
    assert!(
        (back.fps - original.fps).abs() < 1e-9,
        "fps {} vs {}",
        back.fps,
        original.fps
    );
    let tolerance = 1e-4 * body_size_m(original);
    let worst = common::worst_joint_distance_m(original, back, false);
    assert!(
        worst <= tolerance,
        "{}: joints {worst} m apart (tolerance {tolerance} m)",
        original.name
    );
    println!(
        "{}: worst joint distance {worst:.3e} m (tolerance {tolerance:.3e} m)",
        original.name
    );
}

/// Skinned vertex positions in metres at `frame` (linear blend skinning, glTF rules).
fn skinned_vertices(clip: &Clip, frame: usize) -> Vec<DVec3> {
    let mesh = clip.mesh.as_ref().expect("the clip has a mesh");
    let mpu = clip.skeleton.metres_per_unit;
    let world: Vec<DMat4> = clip
        .world_transforms(frame)
        .iter()
        .map(|w| {
            DMat4::from_scale_rotation_translation(
                DVec3::splat(w.scale),
                w.rotation,
                w.position * mpu,
            )
        })
        .collect();
    let mut out = Vec::new();
    for prim in &mesh.primitives {
        for ((p, j), w) in prim.positions.iter().zip(&prim.joints).zip(&prim.weights) {
            let v = DVec4::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]), 1.0);
            let mut sum = DVec3::ZERO;
            for k in 0..4 {
                let slot = j[k] as usize;
                let ibm = DMat4::from_cols_array(&mesh.inverse_bind_matrices[slot].map(f64::from));
                sum += f64::from(w[k]) * (world[mesh.skin_joints[slot]] * ibm * v).truncate();
            }
            out.push(sum);
        }
    }
    out
}

/// Exports `clip` as .glb and .gltf into a temporary folder, validates both, re-imports
/// both and checks the motion survives; returns the re-imported .glb clip.
fn round_trip(clip: &Clip) -> Clip {
    let dir = tempfile::tempdir().unwrap();
    let stem = clip.name.replace(':', "_");
    let glb = dir.path().join(format!("{stem}.glb"));
    let gltf = dir.path().join(format!("{stem} copy.gltf"));
    export::write(&glb, clip).unwrap();
    export::write(&gltf, clip).unwrap();
    assert!(
        dir.path().join(format!("{stem} copy.bin")).is_file(),
        "the .gltf gets a sibling .bin"
    );
    common::validate_gltf(&[glb.clone(), gltf.clone()]);
    let from_glb = import::load(&glb, None).unwrap();
    let from_gltf = import::load(&gltf, None).unwrap();
    assert_same_motion(clip, &from_glb);
    assert_same_motion(clip, &from_gltf);
    assert_eq!(from_glb.skeleton.metres_per_unit, 1.0);
    from_glb
}

#[test]
fn small_bvh_round_trips_in_metres_with_a_bone_mesh() {
    let clip = bvh::parse(SMALL_BVH.as_bytes(), "small.bvh").unwrap();
    assert_eq!(clip.skeleton.metres_per_unit, 0.01);
    let back = round_trip(&clip);
    // Centimetres became metres: the hips stand 0.9 m up at frame 0.
    let hips = back.skeleton.find("Hips").unwrap();
    assert!((back.world_positions()[0][hips].y - 0.9).abs() < 1e-6);
    // The root keeps its translation channels; the bone mesh is skinned to the joints.
    assert!(back.skeleton.joints[hips].has_position_channels());
    let mesh = back.mesh.as_ref().expect("a generated bone mesh");
    assert_eq!(mesh.skin_joints.len(), clip.skeleton.len());
    assert!(mesh.primitives[0].positions.len() >= 24 * clip.skeleton.len());
}

#[test]
fn two_root_bvh_gets_a_common_root_that_validates() {
    let two = SMALL_BVH.replace(
        "MOTION",
        "ROOT Prop\n{\n  OFFSET 50 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n    OFFSET 0 5 0\n  }\n}\nMOTION",
    );
    let rows: Vec<String> = two.lines().map(str::to_string).collect();
    let motion = rows
        .iter()
        .position(|l| l.starts_with("Frame Time"))
        .unwrap();
    let text: Vec<String> = rows
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if i > motion {
                format!("{l} 0 {} 0", i * 20)
            } else {
                l.clone()
            }
        })
        .collect();
    let clip = bvh::parse((text.join("\n") + "\n").as_bytes(), "two.bvh").unwrap();
    let back = round_trip(&clip);
    assert_eq!(back.skeleton.joints[0].name, "skeleton_root");
    assert_eq!(back.skeleton.len(), clip.skeleton.len() + 1);
}

#[test]
fn fox_walk_round_trips_with_its_mesh() {
    let Some(data) = data_dir() else { return };
    let fox = import::load(&data.join("mocap/quadruped/fox.glb"), Some("Walk")).unwrap();
    let back = round_trip(&fox);
    let (a, b) = (fox.mesh.as_ref().unwrap(), back.mesh.as_ref().unwrap());
    assert_eq!(
        a.primitives[0].positions.len(),
        b.primitives[0].positions.len()
    );
    assert_eq!(
        b.skin_joints.len(),
        back.skeleton.len(),
        "the exported skin spans every joint"
    );
    // The original inverse bind matrices survive the slot remapping: skinned vertices agree.
    let tolerance = 1e-4 * body_size_m(&fox) * 10.0;
    for frame in [0, fox.frame_count() / 2] {
        let (va, vb) = (
            skinned_vertices(&fox, frame),
            skinned_vertices(&back, frame),
        );
        let worst = va
            .iter()
            .zip(&vb)
            .map(|(x, y)| (*x - *y).length())
            .fold(0.0, f64::max);
        assert!(
            worst < tolerance,
            "frame {frame}: skinned vertices differ by {worst}"
        );
    }
}

#[test]
fn dog_bvh_round_trips() {
    let Some(data) = data_dir() else { return };
    let path = data.join("mocap/quadruped/dog_mann_D1_007_KAN01_001_walk.bvh");
    let dog = bvh::parse(&std::fs::read(&path).unwrap(), &path.display().to_string())
        .unwrap()
        .trimmed(0, 60);
    assert_eq!(dog.frame_count(), 60);
    round_trip(&dog);
}

#[test]
fn cesium_man_round_trips() {
    let Some(data) = data_dir() else { return };
    let man = import::load(&data.join("mocap/human/cesiumman_walk.glb"), None).unwrap();
    round_trip(&man);
}

#[test]
fn fox_imports_every_animation_at_its_key_rate() {
    let Some(data) = data_dir() else { return };
    let path = data.join("mocap/quadruped/fox.glb");
    let walk = import::load(&path, Some("Walk")).unwrap();
    assert_eq!(walk.name, "fox:Walk");
    assert_eq!(walk.fps, 24.0);
    assert_eq!(walk.frame_count(), 18, "0 to 17/24 s at 24 fps");
    assert_eq!(walk.mesh.as_ref().unwrap().skin_joints.len(), 24);
    assert_eq!(
        walk.skeleton.len(),
        25,
        "24 skin joints and the 'root' node above them"
    );
    assert!(walk.skeleton.validate().is_ok());
    let run = import::load(&path, Some("2")).unwrap();
    assert_eq!(run.name, "fox:Run");
    let first = import::load(&path, None).unwrap();
    assert_eq!(first.name, "fox:Survey");
    let err = import::load(&path, Some("Trot")).unwrap_err().to_string();
    assert!(
        err.contains("Survey") && err.contains("Walk") && err.contains("Run"),
        "{err}"
    );
    // The legs swing: a foot moves over the walk cycle.
    let foot = walk.skeleton.find("b_LeftFoot02_018").unwrap();
    let w = walk.world_positions();
    let travel = w
        .iter()
        .map(|f| (f[foot] - w[0][foot]).length())
        .fold(0.0, f64::max);
    assert!(travel > 5.0, "the fox's foot moves {travel} units");
}

#[test]
fn cesium_man_stands_up_through_its_matrix_nodes() {
    let Some(data) = data_dir() else { return };
    let man = import::load(&data.join("mocap/human/cesiumman_walk.glb"), None).unwrap();
    assert_eq!(man.name, "cesiumman_walk");
    assert_eq!(man.fps, 24.0);
    assert_eq!(man.mesh.as_ref().unwrap().skin_joints.len(), 19);
    assert_eq!(man.skeleton.joints[0].name, "Z_UP");
    let w = &man.world_positions()[0];
    let neck = man.skeleton.find("Skeleton_neck_joint_2").unwrap();
    let ground = w.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    // Z_UP turns the Blender Z-up skeleton to glTF's +Y up: the neck is ~1.1 m above the
    // lowest foot (it would be near 0 along Y without the matrix nodes).
    let height = w[neck].y - ground;
    assert!(
        (0.9..1.4).contains(&height),
        "neck {height} m above the ground"
    );
}
