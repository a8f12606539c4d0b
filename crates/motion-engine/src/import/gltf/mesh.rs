//! The skinned mesh of the chosen skin: the triangle primitives of every node that uses
//! it, in bind space, with normals computed when the file has none and indices generated
//! for non-indexed primitives.

use super::accessor::{Decoded, Reader, Want};
use crate::import::ImportError;
use crate::mesh::{MeshPrimitive, SkinnedMesh};
use gltf::json::accessor::Type;
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;

const IDENTITY: [f32; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

/// The mesh of skin `skin`, or `None` when no node draws a triangle mesh with it.
pub fn read(
    reader: &Reader,
    skin: usize,
    joint_of_node: &[Option<usize>],
) -> Result<Option<SkinnedMesh>, ImportError> {
    let root = reader.root;
    let path = format!("/skins/{skin}");
    let skin_json = &root.skins[skin];
    let skin_joints = skin_json
        .joints
        .iter()
        .map(|j| joint_of_node.get(j.value()).copied().flatten())
        .collect::<Option<Vec<usize>>>()
        .ok_or_else(|| {
            reader.ctx.err(
                format!("{path}/joints"),
                "a joint node is missing from the skeleton",
            )
        })?;
    let inverse_bind_matrices = match skin_json.inverse_bind_matrices {
        Some(acc) => {
            let m = reader.floats(acc.value(), &[Type::Mat4], Want::FloatsOnly)?;
            if m.count < skin_joints.len() {
                return Err(reader.ctx.err(
                    format!("/accessors/{}", acc.value()),
                    format!(
                        "expected {} inverse bind matrices (one per joint), found {}",
                        skin_joints.len(),
                        m.count
                    ),
                ));
            }
            (0..skin_joints.len())
                .map(|i| std::array::from_fn(|k| m.element(i)[k]))
                .collect()
        }
        None => vec![IDENTITY; skin_joints.len()],
    };
    let mut primitives = Vec::new();
    let mut seen_meshes = Vec::new();
    for node in root
        .nodes
        .iter()
        .filter(|n| n.skin.map(|s| s.value()) == Some(skin))
    {
        let Some(m) = node.mesh.map(|m| m.value()) else {
            continue;
        };
        if seen_meshes.contains(&m) {
            continue;
        }
        seen_meshes.push(m);
        let mesh = root
            .meshes
            .get(m)
            .ok_or_else(|| reader.ctx.err("/nodes", format!("mesh {m} does not exist")))?;
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let ppath = format!("/meshes/{m}/primitives/{p}");
            if let Some(prim) = read_primitive(reader, &ppath, prim, skin_joints.len())? {
                primitives.push(prim);
            }
        }
    }
    if primitives.is_empty() {
        return Ok(None);
    }
    Ok(Some(SkinnedMesh {
        primitives,
        skin_joints,
        inverse_bind_matrices,
    }))
}

fn arrays<const N: usize, T: Copy + Default>(d: &Decoded<T>) -> Vec<[T; N]> {
    d.values
        .chunks_exact(N)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect()
}

/// One triangle primitive; `None` for other modes and for primitives without skinning
/// attributes (nothing here could draw them).
fn read_primitive(
    reader: &Reader,
    path: &str,
    prim: &gltf::json::mesh::Primitive,
    skin_len: usize,
) -> Result<Option<MeshPrimitive>, ImportError> {
    if prim.mode != Checked::Valid(Mode::Triangles) {
        return Ok(None);
    }
    let attr = |s: Semantic| prim.attributes.get(&Checked::Valid(s)).map(|i| i.value());
    let (Some(pos), Some(joints), Some(weights)) = (
        attr(Semantic::Positions),
        attr(Semantic::Joints(0)),
        attr(Semantic::Weights(0)),
    ) else {
        return Ok(None);
    };
    if !reader.has_data(pos) {
        // Compressed (KHR_draco_mesh_compression): its accessors hold no data of their own.
        reader.ctx.note(format!(
            "{path} is compressed (its POSITION accessor has no data of its own) and is not drawn"
        ));
        return Ok(None);
    }
    let positions = reader.floats(pos, &[Type::Vec3], Want::FloatsOnly)?;
    let n = positions.count;
    let same_count = |d_count: usize, acc: usize| {
        if d_count == n {
            Ok(())
        } else {
            Err(reader.ctx.err(
                format!("/accessors/{acc}"),
                format!("expected {n} elements (as many as POSITION in {path}), found {d_count}"),
            ))
        }
    };
    let joints_d = reader.unsigned(joints, &[Type::Vec4])?;
    same_count(joints_d.count, joints)?;
    check_slots(reader, joints, &joints_d.values, skin_len)?;
    let weights_d = reader.floats(weights, &[Type::Vec4], Want::Floats)?;
    same_count(weights_d.count, weights)?;
    let indices = read_indices(reader, path, prim, n)?;
    let positions: Vec<[f32; 3]> = arrays(&positions);
    let normals = match attr(Semantic::Normals) {
        Some(acc) => {
            let d = reader.floats(acc, &[Type::Vec3], Want::FloatsOnly)?;
            same_count(d.count, acc)?;
            arrays(&d)
        }
        None => smooth_normals(&positions, &indices),
    };
    let color = prim
        .material
        .and_then(|m| reader.root.materials.get(m.value()))
        .map_or([1.0; 4], |m| m.pbr_metallic_roughness.base_color_factor.0);
    Ok(Some(MeshPrimitive {
        positions,
        normals,
        indices,
        joints: arrays::<4, u32>(&joints_d)
            .into_iter()
            .map(|j| j.map(|v| v as u16))
            .collect(),
        weights: normalised_weights(reader, path, &weights_d),
        color,
    }))
}

/// Each vertex's four weights summing to 1: a non-finite or negative weight is dropped,
/// the others are scaled (exporters round: Blender 2.7x's FBX sums to 1.0108), and a
/// vertex left with none is bound wholly to its first slot. Says how many were mended.
fn normalised_weights(reader: &Reader, path: &str, d: &Decoded<f32>) -> Vec<[f32; 4]> {
    let mut mended = 0usize;
    let weights = arrays::<4, f32>(d)
        .into_iter()
        .map(|w| {
            let (w, changed) = crate::mesh::normalise_weights(w);
            mended += usize::from(changed);
            w
        })
        .collect();
    if mended > 0 {
        reader.ctx.note(format!(
            "{path}: the skin weights of {mended} vertices did not sum to 1 (or were not finite) and were normalised"
        ));
    }
    weights
}

/// The primitive's triangle indices (all below `n`), or 0..n when it has none; a
/// trailing partial triangle is dropped.
fn read_indices(
    reader: &Reader,
    path: &str,
    prim: &gltf::json::mesh::Primitive,
    n: usize,
) -> Result<Vec<u32>, ImportError> {
    let mut indices: Vec<u32> = match prim.indices.map(|i| i.value()) {
        Some(acc) => {
            let d = reader.unsigned(acc, &[Type::Scalar])?;
            if let Some(i) = d.values.iter().position(|&v| v as usize >= n) {
                return Err(reader.ctx.err(
                    format!("/accessors/{acc}"),
                    format!("index {i} is {}, but {path} has {n} vertices", d.values[i]),
                ));
            }
            d.values
        }
        None => (0..n as u32).collect(),
    };
    indices.truncate(indices.len() / 3 * 3);
    Ok(indices)
}

/// Every JOINTS_0 value must name one of the skin's slots.
fn check_slots(
    reader: &Reader,
    acc: usize,
    slots: &[u32],
    skin_len: usize,
) -> Result<(), ImportError> {
    match slots.iter().position(|&j| j as usize >= skin_len) {
        Some(i) => Err(reader.ctx.err(
            format!("/accessors/{acc}"),
            format!(
                "vertex {} uses joint slot {}, but the skin has {skin_len} joints",
                i / 4,
                slots[i]
            ),
        )),
        None => Ok(()),
    }
}

/// Area-weighted vertex normals (flat for non-indexed meshes, whose triangles share no
/// vertices); +Y where a vertex touches only degenerate triangles.
pub(crate) fn smooth_normals(positions: &[[f32; 3]], indices: &[u32]) -> Vec<[f32; 3]> {
    let mut sum = vec![glam::Vec3::ZERO; positions.len()];
    for tri in indices.chunks_exact(3) {
        let [a, b, c] = [tri[0], tri[1], tri[2]].map(|i| glam::Vec3::from(positions[i as usize]));
        let n = (b - a).cross(c - a);
        for &i in tri {
            sum[i as usize] += n;
        }
    }
    sum.into_iter()
        .map(|n| n.try_normalize().unwrap_or(glam::Vec3::Y).to_array())
        .collect()
}
