//! Shared helpers for the integration tests: where the real clips live.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// `../shared/data/mocap`, or `None` (and a message) when the data set is absent.
pub fn mocap_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/mocap");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: {} is absent", dir.display());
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
        println!("skipping validation: run `npm ci` in tests/validator to enable it");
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
