//! glTF 2.0 import (placeholder until the glTF importer lands).
use super::ImportError;
use crate::core::clip::Clip;
use std::path::Path;

pub fn load(path: &Path, _animation: Option<&str>) -> Result<Clip, ImportError> {
    Err(ImportError::Gltf {
        file: super::file_label(path),
        path: "/".into(),
        message: "glTF import is not built yet".into(),
    })
}
