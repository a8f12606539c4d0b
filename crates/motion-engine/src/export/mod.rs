//! Exporters: BVH and glTF 2.0, chosen by the output's extension. Files are written to a
//! temporary name and renamed, so a failed export never leaves half a file.
pub mod bvh;
pub mod gltf;

use crate::clip::Clip;
pub use gltf::ExportError;
use std::path::Path;

/// The file formats B' can be written in, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    /// Binary glTF (`.glb`): one file.
    Glb,
    /// glTF (`.gltf`) with its buffer beside it (`.bin`).
    Gltf,
    /// BVH (`.bvh`) with three rotation channels on every turning joint.
    Bvh,
}

impl OutputFormat {
    /// The extensions this exporter writes, lower case, without the dot.
    pub const EXTENSIONS: [&'static str; 3] = ["glb", "gltf", "bvh"];

    /// The format of `path` by its extension (any case); `None` for anything else.
    pub fn from_path(path: &Path) -> Option<OutputFormat> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("glb") => Some(OutputFormat::Glb),
            Some("gltf") => Some(OutputFormat::Gltf),
            Some("bvh") => Some(OutputFormat::Bvh),
            _ => None,
        }
    }

    /// Whether this is a glTF format (.glb or .gltf), which can be written onto B's file.
    pub fn is_gltf(self) -> bool {
        matches!(self, OutputFormat::Glb | OutputFormat::Gltf)
    }
}

/// Whether `path` is a glTF file (.glb or .gltf) by its extension.
pub fn is_gltf(path: &Path) -> bool {
    OutputFormat::from_path(path).is_some_and(OutputFormat::is_gltf)
}

/// Writes Q_B' by extension: .glb, .gltf (+ .bin), or .bvh with three rotation channels
/// on every turning joint (which Blender's importer needs).
pub fn write_clip(path: &Path, clip: &Clip) -> Result<(), ExportError> {
    match OutputFormat::from_path(path) {
        Some(OutputFormat::Glb | OutputFormat::Gltf) => gltf::write(path, clip),
        Some(OutputFormat::Bvh) => {
            let text = bvh::to_bvh_string_with(clip, bvh::RotationChannels::Three);
            write_atomically(path, text.as_bytes()).map_err(|source| ExportError::Io {
                path: path.display().to_string(),
                source,
            })
        }
        None => Err(ExportError::UnknownOutput(path.display().to_string())),
    }
}

/// Writes Q_B' by extension, onto B's glTF file when `onto` is given and the output is
/// .glb or .gltf (`gltf::onto`), else as `write_clip` does.
pub fn write_clip_onto(
    path: &Path,
    clip: &Clip,
    onto: Option<&gltf::onto::OntoOptions>,
) -> Result<(), ExportError> {
    match onto {
        Some(options) if is_gltf(path) => gltf::onto::write_onto(path, clip, options),
        _ => write_clip(path, clip),
    }
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, then a rename.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary_beside(path);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

/// Refuses, before any work, an output `write_atomically` could not write: its folder
/// is missing, or is not writable (probed by creating and removing the temporary file
/// the real write would use). The error names the path and the cause.
pub fn check_writable(path: &Path) -> std::io::Result<()> {
    let dir = folder_of(path);
    if !dir.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!("the folder {} does not exist", dir.display()),
        ));
    }
    if path.is_dir() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "it is a folder",
        ));
    }
    let tmp = temporary_beside(path);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)?;
    std::fs::remove_file(&tmp)
}

fn folder_of(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

fn temporary_beside(path: &Path) -> std::path::PathBuf {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    folder_of(path).join(format!(".{name}.tmp{}", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_by_extension_in_any_case() {
        assert_eq!(
            OutputFormat::from_path(Path::new("a/B.GLB")),
            Some(OutputFormat::Glb)
        );
        assert_eq!(
            OutputFormat::from_path(Path::new("b.bvh")),
            Some(OutputFormat::Bvh)
        );
        assert_eq!(OutputFormat::from_path(Path::new("b.fbx")), None);
        assert_eq!(OutputFormat::from_path(Path::new("b")), None);
        assert!(is_gltf(Path::new("x.gltf")) && !is_gltf(Path::new("x.bvh")));
    }

    #[test]
    fn a_missing_folder_is_not_writable_and_an_existing_one_is() {
        let dir = std::env::temp_dir().join(format!("ma-writable-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = dir.join("out.glb");
        check_writable(&ok).unwrap();
        assert!(!ok.exists(), "the probe must not leave a file");
        let missing = dir.join("no-such-folder/out.glb");
        let e = check_writable(&missing).unwrap_err();
        assert!(e.to_string().contains("no-such-folder"), "{e}");
        assert!(
            check_writable(&dir).is_err(),
            "a folder is not an output file"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
