//! three.js loads our .glb exports: GLTFLoader (tests/validator/three_load.mjs, run with
//! node) finds one SkinnedMesh whose skeleton holds every joint of the clip as a Bone,
//! and one animation clip as long as ours with a track per channel, every track bound to
//! a node; played to its end by an AnimationMixer, the clip puts every bone where our
//! last frame puts its joint (within 0.1 mm). On the demo assets, a two-root skeleton (exported under an added common root
//! node, which is not a joint and so not a Bone) and Q_B' of the dog-march demo case.
//! Fails (or, with MOTION_ANALOGIES_ALLOW_SKIP=1, skips) when node or
//! tests/validator/node_modules/three is absent
//! (`npm ci` in tests/validator installs it).

mod common;

use common::validator_dir;
use motion_engine::clip::Clip;
use motion_engine::demo::case_request;
use motion_engine::demo_assets::{child_walk, dog_walk, human_walk};
use motion_engine::export::gltf::to_glb;
use motion_engine::import::bvh;
use motion_engine::pipeline;
use serde_json::Value;
use std::ops::ControlFlow;
use std::process::Command;

/// Durations agree within this many seconds (three.js reads the f32 key times).
const DURATION_TOLERANCE_S: f64 = 1e-3;
/// Bones posed by three.js at the last key are within this many metres of our joints
/// (glTF stores f32; a wrong axis, order or unit moves them by centimetres or more).
const POSITION_TOLERANCE_M: f64 = 1e-4;

/// Whether three.js and node are installed; prints why not when they are not.
fn three_available() -> bool {
    if !validator_dir().join("node_modules/three").is_dir() {
        common::missing(
            "three.js (tests/validator/node_modules/three)",
            "run `npm ci` in tests/validator",
        );
        return false;
    }
    if Command::new("node").arg("--version").output().is_err() {
        common::missing("node", "apt-get install nodejs npm");
        return false;
    }
    true
}

/// The JSON chunk of a GLB file.
fn glb_json(glb: &[u8]) -> Value {
    assert_eq!(&glb[0..4], b"glTF");
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    assert_eq!(&glb[16..20], b"JSON");
    serde_json::from_slice(&glb[20..20 + len]).expect("the JSON chunk parses")
}

/// Exports each clip to a .glb in a temporary folder, loads them all with three.js in one
/// node run and checks what it found against each clip.
fn check_three_loads(clips: &[Clip]) {
    if !three_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    let mut channels = Vec::new();
    for clip in clips {
        let glb = to_glb(clip).unwrap_or_else(|e| panic!("exporting {}: {e}", clip.name));
        let doc = glb_json(&glb);
        channels.push(doc["animations"][0]["channels"].as_array().unwrap().len());
        let path = dir.path().join(format!("{}.glb", clip.name));
        std::fs::write(&path, glb).unwrap();
        files.push(path);
    }
    let output = Command::new("node")
        .current_dir(validator_dir())
        .arg("three_load.mjs")
        .args(&files)
        .output()
        .expect("node runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    println!("{stdout}");
    assert!(
        output.status.success(),
        "three.js could not load an export:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let reports: Vec<Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(reports.len(), clips.len(), "one report line per file");
    for ((clip, r), channels) in clips.iter().zip(&reports).zip(channels) {
        let joints = clip.skeleton.len() as u64;
        let name = &clip.name;
        assert_eq!(r["skinned_meshes"], 1, "{name}: one SkinnedMesh: {r}");
        // Every joint is a skin joint, so a Bone; an added common root is not.
        assert_eq!(r["bones"], joints, "{name}: a Bone per joint: {r}");
        assert_eq!(r["skeleton_bones"][0], joints, "{name}: skeleton: {r}");
        assert_eq!(r["clips"], 1, "{name}: one animation: {r}");
        let expected = (clip.frame_count() - 1) as f64 / clip.fps;
        let duration = r["durations"][0].as_f64().unwrap();
        assert!(
            (duration - expected).abs() <= DURATION_TOLERANCE_S,
            "{name}: three.js reads {duration} s, the clip lasts {expected} s"
        );
        assert_eq!(
            r["tracks"][0], channels as u64,
            "{name}: a track per channel"
        );
        assert_eq!(
            r["unbound_tracks"], 0,
            "{name}: every track targets a node: {r}"
        );
        assert_eq!(
            r["warnings"],
            serde_json::json!([]),
            "{name}: three.js warned: {r}"
        );
        // three.js's bones, in skin order (our joint order), against our last frame.
        let ours = clip.world_positions().pop().unwrap();
        let mpu = clip.skeleton.metres_per_unit;
        let theirs = r["end_positions"].as_array().expect("end positions");
        assert_eq!(theirs.len(), ours.len(), "{name}: a position per bone");
        let mut worst = 0.0f64;
        for (joint, (p, q)) in clip.skeleton.joints.iter().zip(theirs.iter().zip(&ours)) {
            let p: Vec<f64> = p
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let d = (glam::DVec3::new(p[0], p[1], p[2]) - *q * mpu).length();
            assert!(
                d <= POSITION_TOLERANCE_M,
                "{name}: three.js puts joint '{}' at {p:?}, {d} m from ours ({:?})",
                joint.name,
                (*q * mpu).to_array()
            );
            worst = worst.max(d);
        }
        eprintln!("{name}: three.js's bones within {worst:.2e} m of our joints at the last frame");
    }
}

/// Two ROOTs: the exporter adds a `skeleton_root` node above them, not in the skin.
const TWO_ROOT_BVH: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 20 0
    }
  }
}
ROOT Prop
{
  OFFSET 50 0 0
  CHANNELS 3 Zrotation Xrotation Yrotation
  End Site
  {
    OFFSET 0 5 0
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 0 0 0 0 0 0 0 0 0 0 0
1 0 0 10 0 0 5 0 0 0 20 0
2 0 0 20 0 0 10 0 0 0 40 0
";

#[test]
fn three_loads_the_demo_assets_and_a_two_root_skeleton() {
    let two_root = bvh::parse(TWO_ROOT_BVH.as_bytes(), "two_root.bvh").unwrap();
    assert_eq!(
        two_root
            .skeleton
            .joints
            .iter()
            .filter(|j| j.parent.is_none())
            .count(),
        2
    );
    check_three_loads(&[dog_walk(), human_walk(), child_walk(), two_root]);
}

#[test]
fn three_loads_the_dog_march_transfer() {
    if !three_available() {
        return;
    }
    let request = case_request("dog-march").expect("the dog-march request builds");
    let outcome =
        pipeline::run(&request, |_| ControlFlow::Continue(())).expect("the transfer runs");
    let mut clip = outcome.clip;
    clip.name = "dog_march".into();
    check_three_loads(&[clip]);
}
