//! Blender (PyPI `bpy` 5.0.1, Blender as a Python module, in `.venv-blender`, which
//! `.ci/run` installs) reads our exports. Each .glb (Blender's glTF importer) and .bvh
//! (its BVH importer) of the six demo cases and of the Bandai → MANN dog transfer on the
//! real clips gives one armature with B's bones (glTF: every joint, a skin joint each;
//! BVH: every JOINT, since an End Site is only its parent's tail) and one action with a
//! key per frame on every F-curve, and at five frames (first to last) every bone head,
//! and for BVH every End Site (its parent's tail), is where our forward kinematics puts
//! the joint, within 1e-3 h (tests/blender/check_import.py samples them). The files are
//! written as the command line writes them (`write_clip`: BVH with three rotation
//! channels per joint, since Blender's importer reads no other count). The other way, the
//! GLB that Blender's glTF exporter writes from its import of our glb or bvh (scaled to
//! metres) of the demo human walk, the MANN dog walk and Cesium Man
//! (tests/blender/export_gltf.py) reads back with our importer to the clip's joint
//! positions at every frame, joints matched by name (Blender adds its armature as a root
//! node; a BVH End Site is no bone, so no node). The interpreter is
//! `.venv-blender/bin/python`, or `MA_BLENDER_PYTHON`; without it the tests skip with a
//! message.
mod common;

use motion_analogies::evaluate;
use motion_analogies::evaluate::load;
use motion_engine::character::Character;
use motion_engine::clip::Clip;
use motion_engine::demo::{self, CASES};
use motion_engine::export::write_clip;
use motion_engine::import::{load_clip, ImportOptions};
use motion_engine::pipeline::{self, PipelineSettings, TransferRequest};
use serde_json::{json, Value};
use std::collections::BTreeSet;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Blender's joints within this many body heights of ours.
const TOLERANCE_H: f64 = 1e-3;

/// Runs `tests/blender/SCRIPT` on a JSON spec and returns the JSON of each output line
/// starting with `PREFIX ` (Blender prints its own lines too).
fn run_script(python: &Path, script: &str, spec: &Value, dir: &Path, prefix: &str) -> Vec<Value> {
    let spec_path = dir.join(format!("{script}.json"));
    std::fs::write(&spec_path, serde_json::to_vec(spec).unwrap()).unwrap();
    let started = Instant::now();
    let output = Command::new(python)
        .arg(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/blender")
                .join(script),
        )
        .arg(&spec_path)
        .output()
        .unwrap_or_else(|e| panic!("running {}: {e}", python.display()));
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{script} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    eprintln!(
        "{script}: {} files in {:.1} s",
        spec.as_array().unwrap().len(),
        started.elapsed().as_secs_f64()
    );
    let tag = format!("{prefix} ");
    stdout
        .lines()
        .filter_map(|l| l.strip_prefix(&tag))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// A clip and its body scale h in the clip's units.
struct Case {
    clip: Clip,
    h: f64,
}

/// Q_B' of a transfer, named `name`, with h = the prepared target scale.
fn transfer(name: &str, request: &TransferRequest) -> Case {
    let started = Instant::now();
    let outcome =
        pipeline::run(request, |_| ControlFlow::Continue(())).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "{name}: transfer in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    let mut clip = outcome.clip;
    clip.name = name.into();
    Case {
        clip,
        h: outcome.prepared.target_scale(),
    }
}

/// Frames 0, n/4, n/2, 3n/4 and n - 1.
fn sample_frames(clip: &Clip) -> Vec<usize> {
    let last = clip.frame_count() - 1;
    let frames: BTreeSet<usize> = [0, last / 4, last / 2, 3 * last / 4, last].into();
    frames.into_iter().collect()
}

fn point(v: &Value) -> glam::DVec3 {
    let a: Vec<f64> = v
        .as_array()
        .unwrap_or_else(|| panic!("a position: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    glam::DVec3::new(a[0], a[1], a[2])
}

/// Checks Blender's report on the `format` export of `case` and returns the worst joint
/// distance in h. Blender's units are metres for glTF, the file's (the clip's) for BVH.
fn check_report(case: &Case, format: &str, r: &Value) -> f64 {
    let clip = &case.clip;
    let sk = &clip.skeleton;
    let name = format!("{}.{format}", clip.name);
    let n = clip.frame_count();
    // glTF: every joint is a node of the skin, so a bone. BVH: End Sites are not bones.
    let want: BTreeSet<&str> = sk
        .joints
        .iter()
        .filter(|j| format == "glb" || !j.end_site)
        .map(|j| j.name.as_str())
        .collect();
    let bones: Vec<&str> = r["bones"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_str().unwrap())
        .collect();
    let got: BTreeSet<&str> = bones.iter().copied().collect();
    assert_eq!(
        bones.len(),
        got.len(),
        "{name}: a bone name twice: {bones:?}"
    );
    assert_eq!(got, want, "{name}: Blender's bones are not B's joints");
    for joint in sk.joints.iter().filter(|j| want.contains(j.name.as_str())) {
        let parent = joint.parent.map(|p| sk.joints[p].name.as_str());
        assert_eq!(
            r["parents"][&joint.name].as_str(),
            parent,
            "{name}: the parent of bone '{}'",
            joint.name
        );
    }
    // One action with a key per frame on every F-curve, on consecutive scene frames.
    let first = if format == "glb" { 0.0 } else { 1.0 };
    assert!(r["action"].is_string(), "{name}: no action: {r}");
    assert!(r["fcurves"].as_u64().unwrap() > 0, "{name}: no F-curves");
    for key in ["keys_min", "keys_max", "keyed_frames"] {
        assert_eq!(r[key], n as u64, "{name}: {key} for {n} frames");
    }
    let range: Vec<f64> = r["frame_range"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let want_range = [first, first + (n - 1) as f64];
    for (a, b) in range.iter().zip(want_range) {
        assert!(
            (a - b).abs() < 1e-3,
            "{name}: frame range {range:?}, want {want_range:?}"
        );
    }
    assert!((r["scene_fps"].as_f64().unwrap() - clip.fps).abs() < 1e-6);

    // Clip units per Blender unit.
    let units = if format == "glb" {
        sk.metres_per_unit
    } else {
        1.0
    };
    let tolerance = TOLERANCE_H * case.h;
    let mut worst = 0.0f64;
    let mut worst_shifted = f64::INFINITY;
    for frame in sample_frames(clip) {
        let ours = clip.world_transforms(frame);
        let sample = &r["positions"][frame.to_string()];
        let mut shifted = 0.0f64;
        let next = clip.world_transforms((frame + 1).min(n - 1));
        for (j, joint) in sk.joints.iter().enumerate() {
            // An End Site of the BVH is the tail of its parent's bone, when it is the
            // parent's only child and not of zero length (Blender lengthens those).
            let theirs = if format == "bvh" && joint.end_site {
                let parent = joint.parent.unwrap();
                let only_child = sk.children(parent).count() == 1;
                if !only_child || joint.offset.length() <= 1e-3 {
                    continue;
                }
                &sample["tails"][&sk.joints[parent].name]
            } else {
                &sample["heads"][&joint.name]
            };
            let p = point(theirs) / units;
            let d = (p - ours[j].position).length();
            assert!(
                d <= tolerance,
                "{name}, frame {frame}: Blender puts '{}' at {p:?}, ours at {:?}: {:.2e} h",
                joint.name,
                ours[j].position,
                d / case.h
            );
            worst = worst.max(d);
            shifted = shifted.max((p - next[j].position).length());
        }
        if frame + 1 < n {
            worst_shifted = worst_shifted.min(shifted);
        }
    }
    // The comparison can fail: against our next frame, some joint is off at every frame.
    assert!(
        worst_shifted > 10.0 * tolerance,
        "{name}: Blender's frames are within {worst_shifted} of our next ones too"
    );
    worst / case.h
}

/// Writes `clip` as `dir/NAME.glb` and `dir/NAME.bvh` as the command line does.
fn write_exports(dir: &Path, clip: &Clip) -> (PathBuf, PathBuf) {
    let paths = ["glb", "bvh"].map(|ext| dir.join(format!("{}.{ext}", clip.name)));
    for path in &paths {
        write_clip(path, clip).unwrap_or_else(|e| panic!("writing {}: {e:#}", path.display()));
    }
    let [glb, bvh] = paths;
    (glb, bvh)
}

/// Exports every case as .glb and .bvh, has Blender import them all in one run and
/// checks each report.
fn check_blender_imports(python: &Path, cases: &[Case]) {
    let dir = tempfile::tempdir().unwrap();
    let mut spec = Vec::new();
    for case in cases {
        let clip = &case.clip;
        let (glb, bvh) = write_exports(dir.path(), clip);
        for (path, format) in [(glb, "glb"), (bvh, "bvh")] {
            spec.push(json!({
                "path": path, "format": format, "fps": clip.fps, "frames": sample_frames(clip),
            }));
        }
    }
    let reports = run_script(
        python,
        "check_import.py",
        &json!(spec),
        dir.path(),
        "REPORT",
    );
    assert_eq!(reports.len(), spec.len(), "a report per file");
    for (case, pair) in cases.iter().zip(reports.chunks(2)) {
        let glb = check_report(case, "glb", &pair[0]);
        let bvh = check_report(case, "bvh", &pair[1]);
        eprintln!(
            "{}: {} joints, {} frames; Blender's joints within {glb:.2e} h (glb), {bvh:.2e} h (bvh)",
            case.clip.name,
            case.clip.skeleton.len(),
            case.clip.frame_count()
        );
    }
}

#[test]
fn blender_imports_the_six_demo_cases() {
    let Some(python) = common::blender_python() else {
        return;
    };
    let cases: Vec<Case> = CASES
        .iter()
        .map(|case| transfer(case, &demo::case_request(case).unwrap()))
        .collect();
    check_blender_imports(&python, &cases);
}

#[test]
fn blender_imports_the_human_to_dog_transfer_on_the_real_clips() {
    let Some(python) = common::blender_python() else {
        return;
    };
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let request = TransferRequest {
        source: evaluate::bandai(&dir, "normal").unwrap(),
        source_new: evaluate::bandai(&dir, "old").unwrap(),
        target: evaluate::dog_walk(&dir).unwrap(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    check_blender_imports(&python, &[transfer("bandai_old_to_dog", &request)]);
}

/// Worst distance in metres, over every frame and every joint of `original` (but its End
/// Sites when `skip_end_sites`), to the joint of the same name in `back`.
fn worst_distance_m(original: &Clip, back: &Clip, skip_end_sites: bool) -> f64 {
    let name = &original.name;
    assert_eq!(back.frame_count(), original.frame_count(), "{name}: frames");
    assert!(
        (back.fps - original.fps).abs() < 1e-6,
        "{name}: fps {} after Blender, {} before",
        back.fps,
        original.fps
    );
    common::worst_joint_distance_m(original, back, skip_end_sites)
}

#[test]
fn blender_gltf_exports_of_our_exports_read_back_to_the_same_joints() {
    let Some(python) = common::blender_python() else {
        return;
    };
    let assets = demo::assets_dir();
    let mut clips = vec![load(&assets.join("human_walk.bvh"), None, None, None).unwrap()];
    if let Some(dir) = common::mocap_dir() {
        clips.push(evaluate::dog_walk(&dir).unwrap());
        // A glTF character: rest rotations on the joints, its own skinned mesh.
        clips.push(load(&dir.join("human/cesiumman_walk.glb"), None, None, None).unwrap());
    }
    let dir = tempfile::tempdir().unwrap();
    let mut spec = Vec::new();
    let mut expected = Vec::new();
    for clip in &clips {
        let h = Character::from_example(clip, clip.fps).unwrap().1.h;
        let (glb, bvh) = write_exports(dir.path(), clip);
        for (path, format) in [(glb, "glb"), (bvh, "bvh")] {
            let out = dir
                .path()
                .join(format!("{}_{format}_blender.glb", clip.name));
            // Blender's BVH importer reads file units as its own (metres in glTF).
            spec.push(json!({
                "path": path, "format": format, "fps": clip.fps, "out": out,
                "bvh_scale": clip.skeleton.metres_per_unit,
            }));
            expected.push((clip, h, format, out));
        }
    }
    let reports = run_script(
        python.as_path(),
        "export_gltf.py",
        &json!(spec),
        dir.path(),
        "EXPORTED",
    );
    assert_eq!(reports.len(), spec.len(), "a line per export");
    for (clip, h, format, out) in expected {
        let back = load_clip(&out, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        // A BVH End Site is no bone in Blender, so no node of its export.
        let worst =
            worst_distance_m(clip, &back, format == "bvh") / (h * clip.skeleton.metres_per_unit);
        eprintln!(
            "{}: our {format} → Blender → glb → ours: {} joints ({} before), within {worst:.2e} h",
            clip.name,
            back.skeleton.len(),
            clip.skeleton.len()
        );
        assert!(
            worst <= TOLERANCE_H,
            "{}: Blender's glb of our {format} is {worst:.2e} h off",
            clip.name
        );
    }
}
