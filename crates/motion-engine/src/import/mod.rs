//! Importers: BVH, glTF 2.0 (.gltf + .bin, .glb) and FBX into `Clip`s. Every failure is an
//! `ImportError` naming the file, the line or JSON path, and what was expected; no input
//! panics, and no input makes us allocate more than a small multiple of its size.

pub mod bvh;
pub mod fbx;
pub mod gltf;

use crate::clip::Clip;
use std::path::Path;

/// Files larger than this are refused before reading.
pub const MAX_FILE_BYTES: u64 = 512 * 1024 * 1024;
/// Skeletons with more joints than this are refused.
pub const MAX_JOINTS: usize = 4096;
/// Hierarchies nested deeper than this are refused.
pub const MAX_DEPTH: usize = 256;
/// Clips with more frames than this are refused.
pub const MAX_FRAMES: usize = 1_000_000;

/// Why a file could not be imported; each names the file and, where it can, the line
/// or JSON path.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file could not be read (missing, not a file, too large).
    #[error("{file}: cannot read the file: {message}")]
    Io {
        /// The file.
        file: String,
        /// What went wrong.
        message: String,
    },
    /// A BVH file is malformed.
    #[error("{file}, line {line}: {message}")]
    Bvh {
        /// The file.
        file: String,
        /// The line (from 1).
        line: usize,
        /// What was expected.
        message: String,
    },
    /// A glTF file is malformed.
    #[error("{file}, {path}: {message}")]
    Gltf {
        /// The file.
        file: String,
        /// The JSON path (`nodes[3].children`…) or the binary part.
        path: String,
        /// What was expected.
        message: String,
    },
    /// An FBX file is malformed or holds no usable skeleton.
    #[error("{file}: {message}")]
    Fbx {
        /// The file.
        file: String,
        /// What ufbx or our checks said.
        message: String,
    },
    /// The extension is none of .bvh, .gltf, .glb, .fbx.
    #[error("{file}: unknown file type; expected a .bvh, .gltf, .glb or .fbx file")]
    UnknownFormat {
        /// The file.
        file: String,
    },
    /// `ImportOptions::range_secs` keeps fewer than two frames.
    #[error("{file}: {message}")]
    Range {
        /// The file.
        file: String,
        /// The range and what it keeps.
        message: String,
    },
}

/// A clip as read from its file, with what the reader chose and repaired.
#[derive(Clone, Debug)]
pub struct Imported {
    /// The clip.
    pub clip: Clip,
    /// The file's animation names in file order (glTF and FBX; none for BVH).
    pub animations: Vec<String>,
    /// The index in `animations` of the one read (`None` for BVH, or a file without
    /// animations).
    pub animation: Option<usize>,
    /// What the reader chose, repaired or left out, one sentence each, for the user.
    pub notes: Vec<String>,
}

impl Imported {
    /// The name of the animation read, if the file has animations.
    pub fn animation_name(&self) -> Option<&str> {
        self.animation
            .and_then(|i| self.animations.get(i))
            .map(String::as_str)
    }
}

/// The first candidate animation whose clip moves (`Clip::is_static` false), saying
/// in `note` which were passed over (static, or unreadable with their error). When none
/// moves, the first that reads, with a note; when none reads, the first error.
pub(crate) fn first_moving(
    candidates: impl Iterator<Item = (usize, Result<Clip, ImportError>)>,
    names: &[String],
    mut note: impl FnMut(String),
) -> Result<(usize, Clip), ImportError> {
    let name = |i: usize| {
        names
            .get(i)
            .map_or_else(|| format!("#{i}"), |n| format!("'{n}'"))
    };
    let mut still: Vec<(usize, Clip)> = Vec::new();
    let mut broken: Vec<(usize, ImportError)> = Vec::new();
    let passed = |still: &[(usize, Clip)], broken: &[(usize, ImportError)]| {
        let mut parts = Vec::new();
        if !still.is_empty() {
            let list: Vec<String> = still.iter().map(|(i, _)| name(*i)).collect();
            parts.push(format!("{} without motion", list.join(", ")));
        }
        for (i, e) in broken {
            parts.push(format!("{} unreadable ({e})", name(*i)));
        }
        parts.join("; ")
    };
    for (i, clip) in candidates {
        match clip {
            Ok(c) if !c.is_static() => {
                if !still.is_empty() || !broken.is_empty() {
                    note(format!(
                        "read animation {}, the first that moves: passed over {}",
                        name(i),
                        passed(&still, &broken)
                    ));
                }
                return Ok((i, c));
            }
            Ok(c) => still.push((i, c)),
            Err(e) => broken.push((i, e)),
        }
    }
    if !still.is_empty() {
        let (i, c) = still.remove(0);
        note(format!(
            "no animation of the file moves; read {}, which holds a still pose",
            name(i)
        ));
        return Ok((i, c));
    }
    match broken.into_iter().next() {
        Some((_, e)) => Err(e),
        None => unreachable_none(),
    }
}

/// `first_moving` is called with at least one candidate.
fn unreachable_none() -> Result<(usize, Clip), ImportError> {
    Err(ImportError::Range {
        file: String::new(),
        message: "no animation to read".into(),
    })
}

/// What the user can override about a file.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// The glTF animation to take, by name (or by index as a number); the first when
    /// absent.
    pub animation: Option<String>,
    /// Metres per file unit, overriding the format's default (BVH: centimetres).
    pub metres_per_unit: Option<f64>,
    /// Keep only this part of the clip, (start, end) in seconds; it must keep at least
    /// two frames.
    pub range_secs: Option<(f64, f64)>,
    /// The file is Z-up: turn it to the engine's Y-up (`Clip::z_up_to_y_up`).
    pub z_up: bool,
}

/// How a file is named in messages.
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

/// Metres per unit assumed for a BVH whose body is implausible in centimetres.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitsGuess {
    /// The metres per unit assumed.
    pub metres_per_unit: f64,
    /// What was assumed and why, for the user.
    pub reason: String,
}

/// CMU's BVH release measures in its own unit (SOURCES.md: 0.056444 m).
pub const CMU_METRES_PER_UNIT: f64 = 0.056444;

/// A BVH is read in centimetres unless its body says otherwise: an upright body (in its
/// first frame at least 1.5 times as tall as it is wide or long, as a person stands)
/// shorter than 80 cm in centimetres is a person in CMU units when it is 15
/// to 50 units tall, in metres when it is 0.5 to 2.5 units tall. `None` when
/// centimetres are plausible (any animal, any person of plausible height).
pub fn units_guess(clip: &Clip) -> Option<UnitsGuess> {
    let pose = clip.poses.first()?;
    let world = clip.skeleton.world_transforms(pose);
    let heights: Vec<f64> = world.iter().map(|w| w.position.y).collect();
    let low = heights.iter().copied().fold(f64::INFINITY, f64::min);
    let top = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max) - low;
    let span = |f: fn(&glam::DVec3) -> f64| {
        let v: Vec<f64> = world.iter().map(|w| f(&w.position)).collect();
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - v.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let wide = span(|p| p.x).max(span(|p| p.z));
    let upright = top > 1e-9 && top >= 1.5 * wide;
    if !upright || !(top.is_finite()) || top * 0.01 >= 0.8 {
        return None;
    }
    let (metres_per_unit, unit) = if (15.0..=50.0).contains(&top) {
        (CMU_METRES_PER_UNIT, "CMU units (0.0564 m)")
    } else if (0.5..=2.5).contains(&top) {
        (1.0, "metres")
    } else {
        return None;
    };
    Some(UnitsGuess {
        metres_per_unit,
        reason: format!(
            "an upright body {top:.1} units tall would be {:.0} cm in centimetres; read as {unit}: {:.2} m (override with the units setting)",
            top,
            top * metres_per_unit
        ),
    })
}

/// What unit a loaded clip's file was read in, and why (`given`: the user's override).
pub fn describe_units(path: &Path, clip: &Clip, given: Option<f64>) -> String {
    let mpu = clip.skeleton.metres_per_unit;
    if given.is_some() {
        return format!("{mpu} m per unit, as given");
    }
    let bvh = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("bvh"));
    match units_guess(clip) {
        Some(g) if bvh && g.metres_per_unit == mpu => g.reason,
        _ if bvh => "centimetres (the BVH default)".into(),
        _ if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("fbx")) =>
        {
            format!("{mpu} m per unit (FBX: converted to metres from its UnitScaleFactor)")
        }
        _ => format!("{mpu} m per unit (glTF: metres)"),
    }
}

/// The names of the file's animations that move (`Clip::is_static` false), with
/// `options`' other settings; each is read in turn, so this is for error messages and
/// listings, not for every load.
pub fn moving_animations(path: &Path, options: &ImportOptions) -> Vec<String> {
    let Ok(first) = import_clip(path, options) else {
        return Vec::new();
    };
    (0..first.animations.len())
        .filter(|&i| {
            let o = ImportOptions {
                animation: Some(i.to_string()),
                ..options.clone()
            };
            import_clip(path, &o).is_ok_and(|x| !x.clip.is_static())
        })
        .map(|i| first.animations[i].clone())
        .collect()
}

/// Loads a clip from a BVH, glTF (.gltf, .glb) or FBX file, chosen by extension, with
/// the user's overrides (`ImportOptions`).
///
/// ```
/// use motion_engine::import::{load_clip, ImportError, ImportOptions};
/// use std::path::Path;
///
/// let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
/// let walk = load_clip(&assets.join("dog_walk.bvh"), &ImportOptions::default()).unwrap();
/// assert!(walk.frame_count() > 30 && walk.skeleton.len() > 20);
///
/// // The first second only.
/// let options = ImportOptions { range_secs: Some((0.0, 1.0)), ..ImportOptions::default() };
/// let start = load_clip(&assets.join("dog_walk.bvh"), &options).unwrap();
/// assert_eq!(start.frame_count(), (walk.fps + 1.0).round() as usize);
///
/// // Errors name the file.
/// let err = load_clip(Path::new("no/such.bvh"), &ImportOptions::default()).unwrap_err();
/// assert!(matches!(err, ImportError::Io { .. }) && err.to_string().contains("no/such.bvh"));
/// ```
pub fn load_clip(path: &Path, options: &ImportOptions) -> Result<Clip, ImportError> {
    load_clip_with_animations(path, options).map(|(clip, _)| clip)
}

/// `load_clip`, and the file's animation names (glTF; none for BVH), from one read.
pub fn load_clip_with_animations(
    path: &Path,
    options: &ImportOptions,
) -> Result<(Clip, Vec<String>), ImportError> {
    import_clip(path, options).map(|i| (i.clip, i.animations))
}

/// `load_clip`, with the file's animations, the one read (without
/// `ImportOptions::animation`, the first that moves) and what the reader repaired or
/// left out.
pub fn import_clip(path: &Path, options: &ImportOptions) -> Result<Imported, ImportError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let imported = match ext.as_str() {
        "bvh" => {
            let bytes = read_bytes(path)?;
            let mut clip = bvh::parse(&bytes, &file_label(path))?;
            if let Some(guess) = units_guess(&clip) {
                clip.skeleton.metres_per_unit = guess.metres_per_unit;
            }
            Imported {
                clip,
                animations: Vec::new(),
                animation: None,
                notes: Vec::new(),
            }
        }
        "gltf" | "glb" => gltf::load_imported(path, options.animation.as_deref())?,
        "fbx" => fbx::load_imported(path, options.animation.as_deref())?,
        _ => {
            return Err(ImportError::UnknownFormat {
                file: file_label(path),
            })
        }
    };
    let Imported {
        mut clip,
        animations,
        animation,
        notes,
    } = imported;
    if let Some(m) = options.metres_per_unit {
        clip.skeleton.metres_per_unit = m;
    }
    if options.z_up {
        clip = clip.z_up_to_y_up();
    }
    if let Some((start, end)) = options.range_secs {
        let kept = clip.trimmed_secs(start, end);
        if kept.frame_count() < 2 {
            return Err(ImportError::Range {
                file: file_label(path),
                message: format!(
                    "the range {start}:{end} keeps {} frame(s) of a {:.2} s clip",
                    kept.frame_count(),
                    clip.duration_secs()
                ),
            });
        }
        clip = kept;
    }
    Ok(Imported {
        clip,
        animations,
        animation,
        notes,
    })
}

#[cfg(test)]
mod units_tests {
    use super::*;

    fn chain(offsets: &[[f64; 3]]) -> Clip {
        let mut text = String::from("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n");
        for (i, o) in offsets.iter().enumerate() {
            text += &format!(
                " JOINT J{i}\n {{\n OFFSET {} {} {}\n CHANNELS 3 Zrotation Xrotation Yrotation\n",
                o[0], o[1], o[2]
            );
        }
        text += " End Site\n {\n OFFSET 0 1 0\n }\n";
        for _ in offsets {
            text += " }\n";
        }
        text += "}\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n";
        text += &vec!["0"; 6 + 3 * offsets.len()].join(" ");
        text += "\n";
        bvh::parse(text.as_bytes(), "chain.bvh").unwrap()
    }

    #[test]
    fn a_small_upright_body_is_a_person_in_cmu_units_or_metres() {
        let person_cmu = chain(&[[0.0, -16.0, 0.0], [0.0, 26.0, 0.0]]);
        let g = units_guess(&person_cmu).expect("30 units upright is not a 30 cm person");
        assert_eq!(g.metres_per_unit, CMU_METRES_PER_UNIT);
        let person_m = chain(&[[0.0, -0.9, 0.0], [0.0, 0.8, 0.0]]);
        assert_eq!(units_guess(&person_m).map(|g| g.metres_per_unit), Some(1.0));
        // A 20 cm tall, 40 cm long animal in centimetres stays in centimetres.
        let animal = chain(&[[0.0, -10.0, 0.0], [0.0, 0.0, 40.0], [0.0, 10.0, 0.0]]);
        assert_eq!(units_guess(&animal), None);
        // So does a person of plausible height.
        let tall = chain(&[[0.0, -90.0, 0.0], [0.0, 80.0, 0.0]]);
        assert_eq!(units_guess(&tall), None);
    }
}
