//! Importers: BVH and glTF 2.0 (.gltf + .bin, .glb) into `Clip`s. Every failure is an
//! `ImportError` naming the file, the line or JSON path, and what was expected; no input
//! panics, and no input makes us allocate more than a small multiple of its size.

pub mod bvh;
pub mod gltf;

use crate::core::clip::Clip;
use std::path::Path;

/// Files larger than this are refused before reading.
pub const MAX_FILE_BYTES: u64 = 512 * 1024 * 1024;
/// Skeletons with more joints than this are refused.
pub const MAX_JOINTS: usize = 4096;
/// Hierarchies nested deeper than this are refused.
pub const MAX_DEPTH: usize = 256;
/// Clips with more frames than this are refused.
pub const MAX_FRAMES: usize = 1_000_000;

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("{file}: cannot read the file: {message}")]
    Io { file: String, message: String },
    #[error("{file}, line {line}: {message}")]
    Bvh {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{file}, {path}: {message}")]
    Gltf {
        file: String,
        path: String,
        message: String,
    },
    #[error("{file}: unknown file type; expected a .bvh, .gltf or .glb file")]
    UnknownFormat { file: String },
}

/// What the user can override about a file.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// The glTF animation to take, by name (or by index as a number); the first when
    /// absent.
    pub animation: Option<String>,
    /// Metres per file unit, overriding the format's default (BVH: centimetres).
    pub metres_per_unit: Option<f64>,
}

pub fn file_label(path: &Path) -> String {
    path.display().to_string()
}

/// Reads a whole file, refusing sizes beyond `MAX_FILE_BYTES`.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, ImportError> {
    let file = file_label(path);
    let meta = std::fs::metadata(path).map_err(|e| ImportError::Io {
        file: file.clone(),
        message: e.to_string(),
    })?;
    if !meta.is_file() {
        return Err(ImportError::Io {
            file,
            message: "not a regular file (a device, pipe or folder cannot be imported)".into(),
        });
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(ImportError::Io {
            file,
            message: format!(
                "{} bytes is larger than the {MAX_FILE_BYTES}-byte limit",
                meta.len()
            ),
        });
    }
    // Read at most the limit, whatever the size the file system reported.
    use std::io::Read as _;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| ImportError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(ImportError::Io {
            file,
            message: format!("larger than the {MAX_FILE_BYTES}-byte limit"),
        });
    }
    Ok(bytes)
}

/// Loads a clip from a BVH, glTF or GLB file, chosen by extension.
pub fn load_clip(path: &Path, options: &ImportOptions) -> Result<Clip, ImportError> {
    load_clip_with_animations(path, options).map(|(clip, _)| clip)
}

/// `load_clip`, and the file's animation names (glTF; none for BVH), from one read.
pub fn load_clip_with_animations(
    path: &Path,
    options: &ImportOptions,
) -> Result<(Clip, Vec<String>), ImportError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let (mut clip, animations) = match ext.as_str() {
        "bvh" => {
            let bytes = read_bytes(path)?;
            (bvh::parse(&bytes, &file_label(path))?, Vec::new())
        }
        "gltf" | "glb" => gltf::load_with_animations(path, options.animation.as_deref())?,
        _ => {
            return Err(ImportError::UnknownFormat {
                file: file_label(path),
            })
        }
    };
    if let Some(m) = options.metres_per_unit {
        clip.skeleton.metres_per_unit = m;
    }
    Ok((clip, animations))
}
