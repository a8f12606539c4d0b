//! glTF 2.0 import (.glb, or .gltf with external .bin files or data: URIs) into a `Clip`.
//!
//! The gltf crate parses and validates the JSON; everything that touches binary data is
//! ours, so that every accessor and bufferView range is checked against the real buffer
//! lengths before anything is read or allocated. The skeleton is the skin's joints plus
//! all their ancestors (ALGORITHM.md §1: a glTF rest rotation is the node's rotation), the
//! chosen animation is sampled at a uniform rate, and the skin's meshes are kept for
//! display and export.

mod accessor;
mod animation;
mod container;
mod mesh;
mod nodes;

use super::{ImportError, Imported};
use crate::clip::Clip;
use crate::math::{Axis, EulerOrder};
use crate::skeleton::{Channel, Skeleton};
use gltf::json;
use std::path::Path;

pub(crate) use mesh::smooth_normals;

/// Names the file in every error, and gathers what was repaired or left out.
pub(crate) struct Ctx<'a> {
    file: &'a str,
    notes: std::cell::RefCell<Vec<String>>,
}

impl<'a> Ctx<'a> {
    pub(crate) fn new(file: &'a str) -> Ctx<'a> {
        Ctx {
            file,
            notes: std::cell::RefCell::new(Vec::new()),
        }
    }

    fn err(&self, path: impl Into<String>, message: impl Into<String>) -> ImportError {
        ImportError::Gltf {
            file: self.file.to_string(),
            path: path.into(),
            message: message.into(),
        }
    }

    /// Says, once, what the reader repaired or left out.
    fn note(&self, message: impl Into<String>) {
        let message = message.into();
        let mut notes = self.notes.borrow_mut();
        if !notes.contains(&message) {
            notes.push(message);
        }
    }

    fn take_notes(&self) -> Vec<String> {
        std::mem::take(&mut self.notes.borrow_mut())
    }
}

/// Loads a .gltf or .glb file; external buffers are resolved beside it.
pub fn load(path: &Path, animation: Option<&str>) -> Result<Clip, ImportError> {
    load_imported(path, animation).map(|i| i.clip)
}

/// `load`, and the names of all the file's animations (one read of the file).
pub fn load_with_animations(
    path: &Path,
    animation: Option<&str>,
) -> Result<(Clip, Vec<String>), ImportError> {
    load_imported(path, animation).map(|i| (i.clip, i.animations))
}

/// `load`, with the animations, the one chosen and what the reader repaired.
pub fn load_imported(path: &Path, animation: Option<&str>) -> Result<Imported, ImportError> {
    let bytes = super::read_bytes(path)?;
    parse_imported(
        &bytes,
        &super::file_label(path),
        base_dir_of(path),
        animation,
    )
}

fn base_dir_of(path: &Path) -> Option<&Path> {
    path.parent().map(|p| {
        if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        }
    })
}

fn names_of(root: &json::Root) -> Vec<String> {
    root.animations
        .iter()
        .enumerate()
        .map(|(i, a)| a.name.clone().unwrap_or_else(|| format!("#{i}")))
        .collect()
}

/// The names of a glTF file's animations, in file order (`#i` for unnamed ones).
pub fn animation_names(path: &Path) -> Result<Vec<String>, ImportError> {
    let bytes = super::read_bytes(path)?;
    let label = super::file_label(path);
    let ctx = Ctx::new(&label);
    let parts = container::split(&bytes, &ctx)?;
    let root = parse_json(parts.json, &ctx)?;
    Ok(names_of(&root))
}

/// Parses glTF or GLB bytes. `file` names the file in errors; external buffer URIs are
/// resolved relative to `base_dir` (refused when it is `None`). `animation` picks one by
/// name, or by index when it is a number; when `None`, the first that moves (see
/// `parse_imported`).
pub fn parse(
    bytes: &[u8],
    file: &str,
    base_dir: Option<&Path>,
    animation: Option<&str>,
) -> Result<Clip, ImportError> {
    parse_imported(bytes, file, base_dir, animation).map(|i| i.clip)
}

/// `parse`, and the names of all the file's animations.
pub fn parse_with_animations(
    bytes: &[u8],
    file: &str,
    base_dir: Option<&Path>,
    animation: Option<&str>,
) -> Result<(Clip, Vec<String>), ImportError> {
    parse_imported(bytes, file, base_dir, animation).map(|i| (i.clip, i.animations))
}

/// `parse`, with the file's animations, the one read and what was repaired. Without
/// `animation`, the first animation that moves is read (an empty stack, a rest or
/// T-pose are passed over, and so is one whose data cannot be read, each said in a
/// note); when none moves, the first.
pub fn parse_imported(
    bytes: &[u8],
    file: &str,
    base_dir: Option<&Path>,
    animation: Option<&str>,
) -> Result<Imported, ImportError> {
    let ctx = Ctx::new(file);
    let parts = container::split(bytes, &ctx)?;
    let root = parse_json(parts.json, &ctx)?;
    let buffers = container::Buffers::load(&root, parts.bin, base_dir, &ctx)?;
    let reader = accessor::Reader::new(
        &root,
        &buffers,
        &ctx,
        bytes.len() + buffers.external_bytes(),
    );
    let parents = nodes::parents(&root, &ctx)?;
    let names = names_of(&root);
    let (clip, anim) = match animation {
        Some(_) => {
            let anim = animation::choose(&root, animation, &ctx)?;
            (read_clip(&reader, &parents, anim, file)?, anim)
        }
        None if root.animations.len() < 2 => {
            let anim = (!root.animations.is_empty()).then_some(0);
            (read_clip(&reader, &parents, anim, file)?, anim)
        }
        None => {
            let candidates = (0..root.animations.len()).map(|a| {
                let clip = read_clip(&reader, &parents, Some(a), file);
                (a, clip)
            });
            let (a, clip) = super::first_moving(candidates, &names, |m| ctx.note(m))?;
            (clip, Some(a))
        }
    };
    Ok(Imported {
        clip,
        animations: names,
        animation: anim,
        notes: ctx.take_notes(),
    })
}

/// The clip of animation `anim` (the rest pose when `None`): its skeleton, poses and
/// the skin's mesh.
fn read_clip(
    reader: &accessor::Reader,
    parents: &[Option<usize>],
    anim: Option<usize>,
    file: &str,
) -> Result<Clip, ImportError> {
    let root = reader.root;
    let ctx = reader.ctx;
    let skin = choose_skin(root, anim);
    let seeds = skeleton_seeds(root, skin, anim, ctx)?;
    let (joints, joint_of_node) = nodes::build(root, parents, &seeds, ctx)?;
    let mut skeleton = Skeleton {
        joints,
        metres_per_unit: 1.0,
    };
    let tracks = match anim {
        Some(a) => animation::read_tracks(reader, a, &joint_of_node)?,
        None => Vec::new(),
    };
    assign_channels(&mut skeleton, &tracks);
    let fps = animation::detect_fps(&tracks);
    let poses = animation::sample(&skeleton, &tracks, fps, reader)?;
    let mesh = match skin {
        Some(s) => mesh::read(reader, s, &joint_of_node)?,
        None => None,
    };
    Ok(Clip {
        name: clip_name(file, anim.and_then(|a| root.animations[a].name.as_deref())),
        skeleton,
        fps,
        poses,
        mesh,
    })
}

/// A glTF file as the exporter needs it to write a clip back onto it: its JSON as it is
/// (every extension and extra kept), the bytes of every buffer, and the node of every
/// joint of the skeleton that `parse` builds from it with the same `animation`.
pub struct Original {
    /// The document's JSON, unchanged.
    pub json: serde_json::Value,
    /// Each buffer's bytes, exactly its declared length.
    pub buffers: Vec<Vec<u8>>,
    /// The node index of every skeleton joint, in the importer's joint order.
    pub joint_nodes: Vec<usize>,
    /// The importer's joints (names and rest transforms, in the file's units).
    pub joints: Vec<crate::skeleton::Joint>,
    /// The file's animation names (`#i` for unnamed ones).
    pub animation_names: Vec<String>,
    /// The animation `parse` would take.
    pub chosen_animation: Option<usize>,
    /// Where relative URIs (images) are resolved.
    pub base_dir: Option<std::path::PathBuf>,
}

/// Reads `path` for export onto it (see `Original`).
pub fn read_original(path: &Path, animation: Option<&str>) -> Result<Original, ImportError> {
    let bytes = super::read_bytes(path)?;
    let label = super::file_label(path);
    let ctx = Ctx::new(&label);
    let base_dir = path.parent().map(|p| {
        if p.as_os_str().is_empty() {
            Path::new(".").to_path_buf()
        } else {
            p.to_path_buf()
        }
    });
    let parts = container::split(&bytes, &ctx)?;
    let json: serde_json::Value = serde_json::from_slice(parts.json)
        .map_err(|e| ctx.err("/", format!("expected glTF JSON: {e}")))?;
    let root = parse_json(parts.json, &ctx)?;
    let buffers = container::Buffers::load(&root, parts.bin, base_dir.as_deref(), &ctx)?;
    let buffers = (0..buffers.len())
        .map(|i| buffers.get(i).unwrap_or_default().to_vec())
        .collect();
    let parents = nodes::parents(&root, &ctx)?;
    // The animation `parse` takes: without a name, the first that moves.
    let anim = match animation {
        Some(_) => animation::choose(&root, animation, &ctx)?,
        None => parse_imported(&bytes, &label, base_dir.as_deref(), None)?.animation,
    };
    let seeds = skeleton_seeds(&root, choose_skin(&root, anim), anim, &ctx)?;
    let (joints, joint_of_node) = nodes::build(&root, &parents, &seeds, &ctx)?;
    let mut joint_nodes = vec![0; joints.len()];
    for (node, joint) in joint_of_node.iter().enumerate() {
        if let Some(j) = *joint {
            joint_nodes[j] = node;
        }
    }
    Ok(Original {
        json,
        buffers,
        joint_nodes,
        joints,
        animation_names: names_of(&root),
        chosen_animation: anim,
        base_dir,
    })
}

/// The bytes of an image's URI (a data: URI, or a file beside the glTF file).
pub fn read_uri(uri: &str, base_dir: Option<&Path>) -> Result<Vec<u8>, String> {
    container::read_uri(uri, base_dir)
}

/// Extensions a file may require that the motion can do without: mesh compression (the
/// skeleton, skin and animation are plain; the compressed primitives are left out of the
/// display mesh) and texture formats and materials (never read).
const EXTENSIONS_NOT_NEEDED: &[&str] = &[
    "KHR_draco_mesh_compression",
    "EXT_texture_webp",
    "EXT_texture_avif",
    "KHR_texture_basisu",
    "KHR_texture_transform",
];

/// The JSON through the gltf crate's parser and validator. Where the crate is stricter
/// than the glTF specification, the file is read as the specification allows, with a
/// note: a scene without `nodes` (optional), an accessor without a `bufferView` (zeros;
/// an error only if it is ever read), an extension in `extensionsRequired` that motion
/// does without (`EXTENSIONS_NOT_NEEDED`, and every `KHR_materials_*`).
fn parse_json(json_bytes: &[u8], ctx: &Ctx) -> Result<json::Root, ImportError> {
    let root: json::Root = match serde_json::from_slice(json_bytes) {
        Ok(root) => root,
        Err(first) => parse_lenient(json_bytes, ctx)
            .ok_or_else(|| ctx.err("/", format!("expected glTF JSON: {first}")))?,
    };
    // The gltf crate's validator indexes a primitive's POSITION accessor unchecked.
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let position = prim.attributes.get(&json::validation::Checked::Valid(
                json::mesh::Semantic::Positions,
            ));
            if let Some(a) = position
                .map(|a| a.value())
                .filter(|&a| a >= root.accessors.len())
            {
                return Err(ctx.err(
                    format!("/meshes/{m}/primitives/{p}/attributes/POSITION"),
                    format!("accessor {a} does not exist"),
                ));
            }
        }
    }
    let kept = root.clone();
    match gltf::Document::from_json(root) {
        Ok(doc) => Ok(doc.into_json()),
        Err(gltf::Error::Validation(errors)) => {
            let serious: Vec<_> = errors
                .iter()
                .filter(|(path, error)| !tolerated(&kept, &path.0, error))
                .collect();
            let Some((path, error)) = serious.first() else {
                for ext in &kept.extensions_required {
                    if !gltf::json::extensions::ENABLED_EXTENSIONS.contains(&ext.as_str()) {
                        ctx.note(format!(
                            "the file requires {ext}, which motion does without: {}",
                            if ext.contains("mesh") {
                                "the skeleton and animations are read; compressed mesh parts are not drawn"
                            } else {
                                "it is not read"
                            }
                        ));
                    }
                }
                return Ok(kept);
            };
            let more = match serious.len() {
                1 => String::new(),
                n => format!(" (and {} more problems)", n - 1),
            };
            Err(ctx.err(json_pointer(&path.0), format!("{error}{more}")))
        }
        Err(e) => Err(ctx.err("/", e.to_string())),
    }
}

/// A validation error of the gltf crate that the glTF specification allows.
fn tolerated(root: &json::Root, path: &str, error: &json::validation::Error) -> bool {
    use json::validation::Error;
    let index_in = |prefix: &str| -> Option<usize> {
        path.strip_prefix(prefix)?.split(']').next()?.parse().ok()
    };
    match error {
        Error::Unsupported => index_in("extensionsRequired[")
            .and_then(|i| root.extensions_required.get(i))
            .is_some_and(|ext| {
                EXTENSIONS_NOT_NEEDED.contains(&ext.as_str()) || ext.starts_with("KHR_materials_")
            }),
        Error::Missing => path.starts_with("accessors[") && path.ends_with("].bufferView"),
        _ => false,
    }
}

/// The JSON with the gltf crate's stricter-than-specification fields filled in: a scene
/// without `nodes` gets an empty list. `None` when that does not make it parse.
fn parse_lenient(json_bytes: &[u8], ctx: &Ctx) -> Option<json::Root> {
    let mut value: serde_json::Value = serde_json::from_slice(json_bytes).ok()?;
    let mut patched = Vec::new();
    if let Some(scenes) = value.get_mut("scenes").and_then(|s| s.as_array_mut()) {
        for (i, scene) in scenes.iter_mut().enumerate() {
            if let Some(scene) = scene.as_object_mut() {
                if !scene.contains_key("nodes") {
                    scene.insert("nodes".into(), serde_json::Value::Array(Vec::new()));
                    patched.push(i.to_string());
                }
            }
        }
    }
    if patched.is_empty() {
        return None;
    }
    let root = serde_json::from_value(value).ok()?;
    ctx.note(format!(
        "scene {} has no nodes (the field is optional): read as empty",
        patched.join(", ")
    ));
    Some(root)
}

/// `accessors[3].sparse` → `/accessors/3/sparse` (the gltf crate's paths as JSON pointers).
fn json_pointer(path: &str) -> String {
    let mut out = String::from("/");
    for c in path.chars() {
        match c {
            '.' | '[' => out.push('/'),
            ']' | '"' => {}
            c => out.push(c),
        }
    }
    out.replace("//", "/")
}

/// The nodes the skeleton is built from: the skin's joints, or without a skin the nodes
/// the animation targets; an error when there are none.
fn skeleton_seeds(
    root: &json::Root,
    skin: Option<usize>,
    anim: Option<usize>,
    ctx: &Ctx,
) -> Result<Vec<usize>, ImportError> {
    let seeds: Vec<usize> = match skin {
        Some(s) => root.skins[s].joints.iter().map(|j| j.value()).collect(),
        None => anim
            .map(|a| animation::targeted_nodes(&root.animations[a]))
            .unwrap_or_default(),
    };
    if seeds.is_empty() {
        return Err(ctx.err(
            "/",
            "expected a skin or an animation to take a skeleton from; the file has neither",
        ));
    }
    Ok(seeds)
}

/// The skin the animation drives most joints of (the first on a tie, or without an
/// animation).
fn choose_skin(root: &json::Root, anim: Option<usize>) -> Option<usize> {
    let targeted: std::collections::HashSet<usize> = anim
        .map(|a| animation::targeted_nodes(&root.animations[a]))
        .unwrap_or_default()
        .into_iter()
        .collect();
    let mut best: Option<(usize, usize)> = None;
    for (i, skin) in root.skins.iter().enumerate() {
        let hits = skin
            .joints
            .iter()
            .filter(|j| targeted.contains(&j.value()))
            .count();
        if best.is_none_or(|(_, h)| hits > h) {
            best = Some((i, hits));
        }
    }
    best.map(|(i, _)| i)
}

/// Rotation channels (Z X Y, relative to the rest rotation: ALGORITHM.md §1) for joints
/// animated in rotation, position channels first for joints animated in translation.
fn assign_channels(skeleton: &mut Skeleton, tracks: &[animation::Track]) {
    for (j, joint) in skeleton.joints.iter_mut().enumerate() {
        let translated = tracks.iter().any(|t| t.joint == j && !t.rotation);
        let rotated = tracks.iter().any(|t| t.joint == j && t.rotation);
        if translated {
            joint
                .channels
                .extend([Axis::X, Axis::Y, Axis::Z].map(Channel::Position));
        }
        if rotated {
            joint
                .channels
                .extend(EulerOrder::ZXY.0.map(Channel::Rotation));
            joint.rotation_order = Some(EulerOrder::ZXY);
        }
    }
}

fn clip_name(file: &str, animation: Option<&str>) -> String {
    let stem = Path::new(file)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("clip");
    match animation {
        Some(a) if !a.is_empty() => format!("{stem}:{a}"),
        _ => stem.to_string(),
    }
}

#[cfg(test)]
mod tests;
