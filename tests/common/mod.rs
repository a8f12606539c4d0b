//! Shared helpers for the integration tests: where the real clips live.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// A check needs something this machine lacks. It fails, saying how to install it,
/// unless `MOTION_ANALOGIES_ALLOW_SKIP=1` is set: then it is skipped, and the skip is
/// recorded in `target/skipped-checks.txt` so that `scripts/test` can count it.
pub fn missing(what: &str, install: &str) {
    if std::env::var("MOTION_ANALOGIES_ALLOW_SKIP").as_deref() != Ok("1") {
        panic!(
            "{what} is missing: {install} (`scripts/test` installs everything; or set \
             MOTION_ANALOGIES_ALLOW_SKIP=1 to skip this check)"
        );
    }
    println!("skipping: {what} is missing ({install})");
    let log = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/skipped-checks.txt");
    if let Ok(mut f) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
    {
        use std::io::Write;
        let _ = writeln!(f, "{what}");
    }
}

/// `../shared/data/mocap`, or `None` when the data set is absent (see `missing`).
pub fn mocap_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/mocap");
    if dir.is_dir() {
        Some(dir)
    } else {
        missing(
            &format!("the shared data set {}", dir.display()),
            "check out the project beside its shared/ folder",
        );
        None
    }
}

/// The interpreter of Blender as a Python module (`.venv-blender`, or
/// `MA_BLENDER_PYTHON`); `None`, through `missing`, when absent.
pub fn blender_python() -> Option<PathBuf> {
    let python = std::env::var_os("MA_BLENDER_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-blender/bin/python"));
    if python.exists() {
        Some(python)
    } else {
        missing(
            &format!("Blender as a Python module ({})", python.display()),
            "python3.11 -m venv .venv-blender && .venv-blender/bin/pip install bpy==5.0.1",
        );
        None
    }
}

pub fn validator_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/validator")
}

/// Runs Khronos's validator on `files`: no errors and no warnings. Skips (with a message)
/// when the validator's node modules are not installed.
pub fn validate_gltf(files: &[PathBuf]) {
    let dir = validator_dir();
    if !dir.join("node_modules").is_dir() {
        missing(
            "Khronos's glTF validator (tests/validator/node_modules)",
            "run `npm ci` in tests/validator",
        );
        return;
    }
    let output = Command::new("node")
        .current_dir(&dir)
        .arg("validate.mjs")
        .args(files)
        .output()
        .expect(
            "tests/validator/node_modules exists, so node must be installed to run the validator",
        );
    let stdout = String::from_utf8_lossy(&output.stdout);
    println!("{stdout}");
    assert!(
        output.status.success(),
        "the glTF validator reported errors or warnings:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let reports: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(reports.len(), files.len(), "one report line per file");
    for r in &reports {
        assert_eq!(r["errors"], 0, "{r}");
        assert_eq!(r["warnings"], 0, "{r}");
    }
}

/// Worst distance in metres, over every frame, from each joint of `original` (but its
/// End Sites when `skip_end_sites`) to the joint of the same name in `back`. Panics when
/// a joint is missing from `back` or a distance is not finite. Callers check frame
/// counts and rates first (with their own tolerances).
pub fn worst_joint_distance_m(
    original: &motion_engine::clip::Clip,
    back: &motion_engine::clip::Clip,
    skip_end_sites: bool,
) -> f64 {
    let (a, b) = (original.world_positions(), back.world_positions());
    let (mpu_a, mpu_b) = (
        original.skeleton.metres_per_unit,
        back.skeleton.metres_per_unit,
    );
    let mut worst = 0.0f64;
    for (j, joint) in original.skeleton.joints.iter().enumerate() {
        if skip_end_sites && joint.end_site {
            continue;
        }
        let k = back.skeleton.find(&joint.name).unwrap_or_else(|| {
            panic!(
                "{}: joint '{}' is missing from {}",
                original.name, joint.name, back.name
            )
        });
        for f in 0..a.len().min(b.len()) {
            let d = (a[f][j] * mpu_a - b[f][k] * mpu_b).length();
            assert!(
                d.is_finite(),
                "frame {f}, joint '{}': not finite",
                joint.name
            );
            worst = worst.max(d);
        }
    }
    worst
}

/// Every clip file (.bvh, .glb, .gltf, .fbx) under `dir`, recursively, in sorted order,
/// appended to `out`; a folder that cannot be read adds nothing.
pub fn clip_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            clip_files(&path, out);
        } else if matches!(
            path.extension().and_then(|e| e.to_str()),
            Some("bvh" | "glb" | "gltf" | "fbx")
        ) {
            out.push(path);
        }
    }
}
