//! Export onto B's own glTF file: B' written into a copy of the document B was imported
//! from. Every node, mesh, material, texture, image, sampler, camera, skin, extension and
//! extra of the original is kept as it was; the new animation is appended (B's other
//! animations kept or dropped), with channels only for the joints that move off their
//! rest transform, in the file's own units.
//!
//! All of the original's buffers become one (GLB: its BIN chunk): the original's first
//! buffer comes first, byte for byte, so its bufferViews keep their offsets; any further
//! buffers follow (their bufferViews are re-based); images stored as files beside a
//! .gltf are embedded as bufferViews (data: URIs and bufferView images are kept); the
//! animation's keys come last.

use super::buffer::BinBuilder;
use super::{animation, check, glb_bytes, io, percent_encode, ExportError};
use crate::clip::Clip;
use crate::import::gltf::{read_original, read_uri};
use glam::{DMat4, DQuat, DVec3};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// How to export onto B's file.
#[derive(Clone, Debug)]
pub struct OntoOptions {
    /// B's .glb or .gltf file.
    pub original: PathBuf,
    /// The animation B was loaded with (it chose the skin, so the skeleton, as on import).
    pub original_animation: Option<String>,
    /// The new animation's name (made unique among the animations kept).
    pub animation_name: String,
    /// Keep B's own animations (after them comes the new one), or drop them.
    pub keep_other_animations: bool,
}

/// The default name of the new animation: B's animation and A''s clip, `Walk (old)`;
/// A''s name alone when B had no animation.
pub fn default_animation_name(b_animation: Option<&str>, a2_clip: &str) -> String {
    let a2 = a2_clip.rsplit(':').next().unwrap_or(a2_clip);
    match b_animation {
        Some(b) if !b.trim().is_empty() => format!("{b} ({a2})"),
        _ => a2.to_string(),
    }
}

/// The default name of the new animation for B's file `original`, loaded with the
/// animation `original_animation` (by name or index; the first when `None`).
pub fn default_name_for(
    original: &Path,
    original_animation: Option<&str>,
    a2_clip: &str,
) -> Result<String, ExportError> {
    let names = crate::import::gltf::animation_names(original)?;
    let chosen = match original_animation {
        None => names.first().cloned(),
        Some(a) if names.iter().any(|n| n == a) => Some(a.to_string()),
        Some(a) => a.parse::<usize>().ok().and_then(|i| names.get(i).cloned()),
    };
    Ok(default_animation_name(chosen.as_deref(), a2_clip))
}

/// The animation names the exported file will hold, in order: B's (when kept), then the
/// new one, renamed `NAME 2`, `NAME 3`… if a kept one has its name.
pub fn output_animation_names(original: &[String], keep: bool, new_name: &str) -> Vec<String> {
    let mut names: Vec<String> = if keep { original.to_vec() } else { Vec::new() };
    let mut name = new_name.to_string();
    let mut k = 2;
    while names.contains(&name) {
        name = format!("{new_name} {k}");
        k += 1;
    }
    names.push(name);
    names
}

/// B' onto B's file, as one binary glTF file.
pub fn onto_glb(clip: &Clip, options: &OntoOptions) -> Result<Vec<u8>, ExportError> {
    let (json, bin) = document_onto(clip, options, None)?;
    glb_bytes(&json, &bin)
}

/// B' onto B's file as glTF JSON text and its one buffer, which the JSON names `bin_uri`.
pub fn onto_gltf(
    clip: &Clip,
    options: &OntoOptions,
    bin_uri: &str,
) -> Result<(String, Vec<u8>), ExportError> {
    let (json, bin) = document_onto(clip, options, Some(bin_uri))?;
    let text = serde_json::to_string_pretty(&json).expect("a serde_json::Value always serialises");
    Ok((text, bin))
}

/// Writes B' onto B's file to `path`: a .glb, or a .gltf plus a .bin of the same stem.
pub fn write_onto(path: &Path, clip: &Clip, options: &OntoOptions) -> Result<(), ExportError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("glb") => {
            crate::export::write_atomically(path, &onto_glb(clip, options)?).map_err(io(path))
        }
        Some("gltf") => {
            let bin_path = path.with_extension("bin");
            let bin_name = bin_path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("buffer.bin");
            let (text, bin) = onto_gltf(clip, options, &percent_encode(bin_name))?;
            crate::export::write_atomically(&bin_path, &bin).map_err(io(&bin_path))?;
            crate::export::write_atomically(path, text.as_bytes()).map_err(io(path))
        }
        _ => Err(ExportError::UnknownExtension(path.display().to_string())),
    }
}

/// The MIME type of an image file by its extension.
fn mime_of(uri: &str) -> Option<&'static str> {
    let ext = uri.rsplit('.').next()?.to_ascii_lowercase();
    Some(match ext.as_str() {
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "webp" => "image/webp",
        "ktx2" => "image/ktx2",
        _ => return None,
    })
}

fn index_of(v: &Value) -> Option<usize> {
    v.as_u64().and_then(|i| usize::try_from(i).ok())
}

/// The document and its one buffer.
fn document_onto(
    clip: &Clip,
    options: &OntoOptions,
    bin_uri: Option<&str>,
) -> Result<(Value, Vec<u8>), ExportError> {
    check(clip)?;
    let original = read_original(&options.original, options.original_animation.as_deref())?;
    let file = options.original.display().to_string();
    let not_onto = |message: String| ExportError::NotOnto {
        file: file.clone(),
        message,
    };
    let sk = &clip.skeleton;
    if original.joints.len() != sk.len() {
        return Err(not_onto(format!(
            "B' has {} joints, the file's skeleton {} (was B loaded from another file or animation?)",
            sk.len(),
            original.joints.len()
        )));
    }
    for (ours, theirs) in sk.joints.iter().zip(&original.joints) {
        if ours.name != theirs.name {
            return Err(not_onto(format!(
                "B' has joint '{}' where the file has '{}'",
                ours.name, theirs.name
            )));
        }
        let tolerance = 1e-5 * (1.0 + theirs.offset.length());
        if (ours.offset - theirs.offset).length() > tolerance
            || ours.rest_rotation.dot(theirs.rest_rotation).abs() < 1.0 - 1e-9
        {
            return Err(not_onto(format!(
                "joint '{}' rests elsewhere in B' than in the file (was B turned or re-scaled?)",
                ours.name
            )));
        }
    }
    let mut doc = original.json;
    // One buffer: the original's in order, each at a multiple of 8 bytes.
    let mut bytes: Vec<u8> = Vec::new();
    let mut base = Vec::with_capacity(original.buffers.len());
    for b in &original.buffers {
        bytes.resize(bytes.len().next_multiple_of(8), 0);
        base.push(bytes.len());
        bytes.extend_from_slice(b);
    }
    let mut views = match doc.get_mut("bufferViews").map(Value::take) {
        Some(Value::Array(v)) => v,
        _ => Vec::new(),
    };
    for (v, view) in views.iter_mut().enumerate() {
        let b = view.get("buffer").and_then(index_of).unwrap_or(0);
        let Some(&start) = base.get(b) else {
            return Err(not_onto(format!(
                "bufferView {v} names buffer {b}, which does not exist"
            )));
        };
        view["buffer"] = json!(0);
        if start != 0 {
            let offset = view.get("byteOffset").and_then(index_of).unwrap_or(0);
            view["byteOffset"] = json!(offset + start);
        }
    }
    let accessors = match doc.get_mut("accessors").map(Value::take) {
        Some(Value::Array(a)) => a,
        _ => Vec::new(),
    };
    let mut bin = BinBuilder {
        bytes,
        views,
        accessors,
        first_non_finite: None,
    };
    embed_images(&mut doc, &mut bin, original.base_dir.as_deref(), &not_onto)?;
    // Channels for the joints that move (the root turns, at least: an animation needs a
    // channel).
    let mut channels: Vec<(bool, bool)> =
        (0..sk.len()).map(|j| animation::moves(clip, j)).collect();
    if !channels.iter().any(|&(t, r)| t || r) {
        channels[0].1 = true;
    }
    for (j, &(t, r)) in channels.iter().enumerate() {
        if t || r {
            untie_matrix(&mut doc["nodes"][original.joint_nodes[j]]);
        }
    }
    let names = output_animation_names(
        &original.animation_names,
        options.keep_other_animations,
        &options.animation_name,
    );
    let name = names.last().cloned().unwrap_or_default();
    let anim =
        animation::write_channels(&mut bin, clip, &original.joint_nodes, &channels, 1.0, &name)
            .expect("some joint has a channel");
    let mut animations = match doc.get_mut("animations").map(Value::take) {
        Some(Value::Array(a)) if options.keep_other_animations => a,
        _ => Vec::new(),
    };
    animations.push(anim);
    doc["animations"] = Value::Array(animations);
    bin.pad();
    if let Some(accessor) = bin.first_non_finite {
        return Err(ExportError::OutOfRange(accessor));
    }
    if u32::try_from(bin.bytes.len()).is_err() {
        return Err(ExportError::TooLarge(bin.bytes.len()));
    }
    // The first buffer's object (name, extras) stays, with the new length and place.
    let mut buffer = match doc.get_mut("buffers").map(Value::take) {
        Some(Value::Array(mut b)) if !b.is_empty() && b[0].is_object() => b.swap_remove(0),
        _ => json!({}),
    };
    buffer["byteLength"] = json!(bin.bytes.len());
    match bin_uri {
        Some(uri) => buffer["uri"] = json!(uri),
        None => {
            if let Some(o) = buffer.as_object_mut() {
                o.remove("uri");
            }
        }
    }
    doc["buffers"] = json!([buffer]);
    doc["bufferViews"] = Value::Array(std::mem::take(&mut bin.views));
    doc["accessors"] = Value::Array(std::mem::take(&mut bin.accessors));
    Ok((doc, bin.bytes))
}

/// Images stored as files beside the original are embedded (a bufferView and a MIME
/// type), so the export does not depend on where it is written. Images of an unknown
/// type keep their URI.
fn embed_images(
    doc: &mut Value,
    bin: &mut BinBuilder,
    base_dir: Option<&Path>,
    not_onto: &dyn Fn(String) -> ExportError,
) -> Result<(), ExportError> {
    let Some(images) = doc.get_mut("images").and_then(Value::as_array_mut) else {
        return Ok(());
    };
    for (i, image) in images.iter_mut().enumerate() {
        let Some(uri) = image.get("uri").and_then(Value::as_str).map(str::to_owned) else {
            continue;
        };
        if uri.starts_with("data:") {
            continue;
        }
        let Some(mime) = mime_of(&uri) else {
            continue;
        };
        let data =
            read_uri(&uri, base_dir).map_err(|e| not_onto(format!("image {i} ('{uri}'): {e}")))?;
        let view = bin.raw_view(&data);
        if let Some(o) = image.as_object_mut() {
            o.remove("uri");
            o.insert("bufferView".into(), json!(view));
            o.insert("mimeType".into(), json!(mime));
        }
    }
    Ok(())
}

/// A node given by a matrix cannot be animated: it becomes the same translation,
/// rotation and scale.
fn untie_matrix(node: &mut Value) {
    let Some(m) = node.get("matrix").and_then(Value::as_array) else {
        return;
    };
    let values: Vec<f64> = m.iter().filter_map(Value::as_f64).collect();
    let Ok(cols) = <[f64; 16]>::try_from(values) else {
        return;
    };
    let (s, r, t) = DMat4::from_cols_array(&cols).to_scale_rotation_translation();
    let o = node
        .as_object_mut()
        .expect("a node with a matrix is an object");
    o.remove("matrix");
    if t != DVec3::ZERO {
        o.insert("translation".into(), json!(t.to_array()));
    }
    if r != DQuat::IDENTITY {
        o.insert("rotation".into(), json!(r.normalize().to_array()));
    }
    if s != DVec3::ONE {
        o.insert("scale".into(), json!(s.to_array()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_names_and_unique_names() {
        assert_eq!(default_animation_name(Some("Walk"), "old"), "Walk (old)");
        assert_eq!(
            default_animation_name(Some("Walk"), "cesium:Run"),
            "Walk (Run)"
        );
        assert_eq!(default_animation_name(None, "old"), "old");
        let names = ["Walk".to_string(), "Walk (old)".to_string()];
        assert_eq!(
            output_animation_names(&names, true, "Walk (old)"),
            ["Walk", "Walk (old)", "Walk (old) 2"]
        );
        assert_eq!(
            output_animation_names(&names, false, "Walk (old)"),
            ["Walk (old)"]
        );
    }
}
