//! Shared helpers for the integration tests: where the real clips live.
#![allow(dead_code)]

use std::path::PathBuf;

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
