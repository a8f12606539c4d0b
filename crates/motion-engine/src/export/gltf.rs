//! glTF 2.0 export of a clip (.glb, or .gltf with a sibling .bin): every joint a node,
//! one skin over all joints, one skinned mesh (the clip's own, or a generated bone mesh)
//! on a root node without a transform, and one animation. Lengths are converted to
//! metres. The output passes Khronos's glTF validator with no errors or warnings
//! (tests/gltf_roundtrip.rs runs it), and never contains a NaN: the clip is checked first.

mod animation;
mod buffer;
mod mesh;
pub mod onto;

use crate::clip::Clip;
use buffer::BinBuilder;
use serde_json::{json, Value};
use std::path::Path;

/// Why a clip could not be exported (glTF or BVH).
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The file could not be written.
    #[error("cannot write {path}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The clip has no frame.
    #[error("the clip has no frames to export")]
    EmptyClip,
    /// The skeleton has no joint.
    #[error("the clip's skeleton has no joints")]
    EmptySkeleton,
    /// More joints than a glTF skin can index.
    #[error("the skeleton has {0} joints, more than the 65535 a glTF skin can index")]
    TooManyJoints(usize),
    /// A pose value is NaN or infinite.
    #[error("frame {frame}, joint '{joint}': the {what} is not finite")]
    NonFinite {
        /// The frame.
        frame: usize,
        /// The joint's name.
        joint: String,
        /// Which value (translation, rotation, scale).
        what: &'static str,
    },
    /// A rest transform is NaN or infinite.
    #[error("joint '{joint}': the rest {what} is not finite")]
    NonFiniteRest {
        /// The joint's name.
        joint: String,
        /// Which value (offset, rotation).
        what: &'static str,
    },
    /// The frame rate is not a positive number.
    #[error("the frame rate {0} is not a positive number")]
    BadFrameRate(f64),
    /// The unit (metres per file unit) is not a positive number.
    #[error("the unit {0} metres per unit is not a positive number")]
    BadUnits(f64),
    /// The skinned mesh does not fit the skeleton or itself.
    #[error("the clip's mesh is inconsistent: {0}")]
    Mesh(String),
    /// A value does not fit a 32-bit float.
    #[error("accessor {0} would hold a value too large for a 32-bit float (is the clip's scale extreme?)")]
    OutOfRange(usize),
    /// More data than a GLB file can hold.
    #[error("the exported data would be {0} bytes, more than a GLB file can hold")]
    TooLarge(usize),
    /// A glTF output whose name ends in neither .glb nor .gltf.
    #[error("{0}: expected a .glb or .gltf file name")]
    UnknownExtension(String),
    /// An output whose name ends in none of .glb, .gltf, .bvh.
    #[error("{0}: the output must end in .glb, .gltf or .bvh")]
    UnknownOutput(String),
    /// B's own file, to export onto, could not be read.
    #[error("reading B's file to export onto: {0}")]
    Original(#[from] crate::import::ImportError),
    /// B' does not fit B's file (another skeleton, a missing node).
    #[error("B' does not fit B's file {file}: {message}")]
    NotOnto {
        /// B's file.
        file: String,
        /// What does not fit.
        message: String,
    },
}

const GENERATOR: &str = "Motion Analogies";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// The clip as one binary glTF file.
pub fn to_glb(clip: &Clip) -> Result<Vec<u8>, ExportError> {
    let (json, bin) = document(clip, None)?;
    glb_bytes(&json, &bin)
}

/// A GLB file of a glTF JSON document and its BIN chunk (buffer 0).
fn glb_bytes(json: &Value, bin: &[u8]) -> Result<Vec<u8>, ExportError> {
    let json = serde_json::to_vec(json).expect("a serde_json::Value always serialises");
    let json_len = json.len().next_multiple_of(4);
    let bin_len = bin.len().next_multiple_of(4);
    let total = 12 + 8 + json_len + 8 + bin_len;
    let too_large = |n: usize| u32::try_from(n).map_err(|_| ExportError::TooLarge(total));
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&too_large(total)?.to_le_bytes());
    out.extend_from_slice(&too_large(json_len)?.to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&json);
    out.resize(out.len() + json_len - json.len(), b' ');
    out.extend_from_slice(&too_large(bin_len)?.to_le_bytes());
    out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
    out.extend_from_slice(bin);
    out.resize(total, 0);
    Ok(out)
}

/// The clip as glTF JSON text and the bytes of its buffer, which the JSON names `bin_uri`
/// (a URI relative to the .gltf file: percent-encode it).
pub fn to_gltf(clip: &Clip, bin_uri: &str) -> Result<(String, Vec<u8>), ExportError> {
    let (json, bin) = document(clip, Some(bin_uri))?;
    let text = serde_json::to_string_pretty(&json).expect("a serde_json::Value always serialises");
    Ok((text, bin))
}

/// Writes `clip` to `path`: a .glb, or a .gltf plus a .bin of the same stem beside it.
/// Each file is written to a temporary name and renamed.
pub fn write(path: &Path, clip: &Clip) -> Result<(), ExportError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("glb") => super::write_atomically(path, &to_glb(clip)?).map_err(io(path)),
        Some("gltf") => {
            let bin_path = path.with_extension("bin");
            let bin_name = bin_path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("buffer.bin");
            let (text, bin) = to_gltf(clip, &percent_encode(bin_name))?;
            super::write_atomically(&bin_path, &bin).map_err(io(&bin_path))?;
            super::write_atomically(path, text.as_bytes()).map_err(io(path))
        }
        _ => Err(ExportError::UnknownExtension(path.display().to_string())),
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ExportError + '_ {
    move |source| ExportError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Percent-encodes everything but RFC 3986 unreserved characters.
fn percent_encode(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// Refuses what cannot be written: no frames or joints, a bad rate or unit, and
/// non-finite rest or pose values (so no NaN reaches the file).
fn check(clip: &Clip) -> Result<(), ExportError> {
    let sk = &clip.skeleton;
    if sk.is_empty() {
        return Err(ExportError::EmptySkeleton);
    }
    if sk.len() > usize::from(u16::MAX) {
        return Err(ExportError::TooManyJoints(sk.len()));
    }
    if clip.poses.is_empty() {
        return Err(ExportError::EmptyClip);
    }
    // Key times k / fps must be finite and strictly increasing as 32-bit floats.
    let last_secs = (clip.poses.len() - 1) as f64 / clip.fps;
    let step_ok =
        clip.poses.len() < 2 || ((last_secs as f32) - ((last_secs - 1.0 / clip.fps) as f32)) > 0.0;
    if !(clip.fps.is_finite() && clip.fps > 0.0 && (last_secs as f32).is_finite() && step_ok) {
        return Err(ExportError::BadFrameRate(clip.fps));
    }
    if !(sk.metres_per_unit.is_finite() && sk.metres_per_unit > 0.0) {
        return Err(ExportError::BadUnits(sk.metres_per_unit));
    }
    for j in &sk.joints {
        let rest = |what| ExportError::NonFiniteRest {
            joint: j.name.clone(),
            what,
        };
        if !(j.offset * sk.metres_per_unit).as_vec3().is_finite() {
            return Err(rest("offset"));
        }
        if !j.rest_rotation.is_finite() || j.rest_rotation.length() < 1e-9 {
            return Err(rest("rotation"));
        }
        if !(j.scale.is_finite() && j.scale > 0.0) {
            return Err(rest("scale (it must also be positive)"));
        }
    }
    for (frame, pose) in clip.poses.iter().enumerate() {
        if pose.translations.len() != sk.len() || pose.rotations.len() != sk.len() {
            return Err(ExportError::NonFinite {
                frame,
                joint: String::new(),
                what: "pose (it has the wrong number of joints)",
            });
        }
        let bad = |j: usize, what| ExportError::NonFinite {
            frame,
            joint: sk.joints[j].name.clone(),
            what,
        };
        if let Some(j) = pose.translations.iter().position(|t| !t.is_finite()) {
            return Err(bad(j, "translation"));
        }
        if let Some(j) = pose
            .rotations
            .iter()
            .position(|q| !q.is_finite() || q.length() < 1e-9)
        {
            return Err(bad(j, "rotation"));
        }
    }
    Ok(())
}

/// The glTF JSON and binary buffer of `clip`; `bin_uri` is the buffer's URI (`None` for
/// the GLB BIN chunk).
fn document(clip: &Clip, bin_uri: Option<&str>) -> Result<(Value, Vec<u8>), ExportError> {
    check(clip)?;
    let sk = &clip.skeleton;
    let exported = mesh::export_mesh(sk, clip.mesh.as_ref())?;
    let mut bin = BinBuilder::default();
    let mut nodes = joint_nodes(clip);
    let roots: Vec<usize> = (0..sk.len())
        .filter(|&j| sk.joints[j].parent.is_none())
        .collect();
    // The validator wants one common root for the skin's joints.
    let top = if let [root] = roots[..] {
        root
    } else {
        nodes.push(json!({ "name": "skeleton_root", "children": roots }));
        nodes.len() - 1
    };
    let mesh_node = nodes.len();
    nodes.push(json!({ "name": format!("{}_mesh", clip.name), "mesh": 0, "skin": 0 }));
    let ibm: Vec<f32> = exported
        .inverse_bind_matrices
        .iter()
        .flatten()
        .copied()
        .collect();
    let ibm = bin.floats(&ibm, 16, None, false);
    let (mesh_json, materials) =
        mesh::write_mesh(&mut bin, &exported.primitives, usize::from(u16::MAX));
    let node_of_joint: Vec<usize> = (0..sk.len()).collect();
    let animation = animation::write_animation(&mut bin, clip, &node_of_joint);
    bin.pad();
    if let Some(accessor) = bin.first_non_finite {
        return Err(ExportError::OutOfRange(accessor));
    }
    if u32::try_from(bin.bytes.len()).is_err() {
        return Err(ExportError::TooLarge(bin.bytes.len()));
    }
    let mut buffer = json!({ "byteLength": bin.bytes.len() });
    if let Some(uri) = bin_uri {
        buffer["uri"] = json!(uri);
    }
    let mut doc = json!({
        "asset": { "version": "2.0", "generator": GENERATOR },
        "scene": 0,
        "scenes": [{ "name": clip.name, "nodes": [top, mesh_node] }],
        "nodes": nodes,
        "skins": [{ "name": format!("{}_skin", clip.name), "joints": node_of_joint, "inverseBindMatrices": ibm, "skeleton": top }],
        "meshes": [mesh_json],
        "materials": materials,
        "buffers": [buffer],
        "bufferViews": bin.views,
        "accessors": bin.accessors,
    });
    if let Some(a) = animation {
        doc["animations"] = json!([a]);
    }
    Ok((doc, bin.bytes))
}

/// One node per joint, in skeleton order: rest transform in metres, and children.
fn joint_nodes(clip: &Clip) -> Vec<Value> {
    let sk = &clip.skeleton;
    let mpu = sk.metres_per_unit;
    sk.joints
        .iter()
        .enumerate()
        .map(|(j, joint)| {
            let mut node = json!({ "name": joint.name });
            let t = joint.offset * mpu;
            if t != glam::DVec3::ZERO {
                node["translation"] = json!(t.to_array());
            }
            let q = joint.rest_rotation.normalize();
            if q != glam::DQuat::IDENTITY {
                node["rotation"] = json!(q.to_array());
            }
            if joint.scale != 1.0 {
                node["scale"] = json!([joint.scale, joint.scale, joint.scale]);
            }
            let children: Vec<usize> = sk.children(j).collect();
            if !children.is_empty() {
                node["children"] = json!(children);
            }
            node
        })
        .collect()
}

#[cfg(test)]
mod tests;
