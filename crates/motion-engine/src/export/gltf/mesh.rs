//! The exported mesh: the clip's own skinned mesh (positions converted to metres, joint
//! slots remapped to the exported skin, weights cleaned to what the glTF validator
//! requires), or, for a clip without one, a generated bone mesh.

use super::buffer::{BinBuilder, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER};
use super::ExportError;
use crate::mesh::{MeshPrimitive, SkinnedMesh};
use crate::skeleton::Skeleton;
use glam::{DAffine3, DMat4, DVec3};
use serde_json::{json, Value};

const BONE_COLOR: [f32; 4] = [0.78, 0.74, 0.66, 1.0];

/// Primitives with joints given as exported skin indices (= skeleton joint indices).
pub struct ExportMesh {
    pub primitives: Vec<MeshPrimitive>,
    /// Column-major inverse bind matrix of every skeleton joint, in metres.
    pub inverse_bind_matrices: Vec<[f32; 16]>,
}

/// Inverse bind matrices of every joint from the rest pose, in metres.
fn rest_inverse_binds(skeleton: &Skeleton) -> Vec<DAffine3> {
    let mpu = skeleton.metres_per_unit;
    skeleton
        .world_transforms(&skeleton.rest_pose())
        .iter()
        .map(|w| {
            DAffine3::from_scale_rotation_translation(
                DVec3::splat(w.scale),
                w.rotation,
                w.position * mpu,
            )
            .inverse()
        })
        .collect()
}

fn to_cols(m: DAffine3) -> [f32; 16] {
    with_affine_last_row(DMat4::from(m).to_cols_array().map(|v| v as f32))
}

/// The last row exactly 0 0 0 1, as the validator requires of an inverse bind matrix.
fn with_affine_last_row(mut cols: [f32; 16]) -> [f32; 16] {
    cols[3] = 0.0;
    cols[7] = 0.0;
    cols[11] = 0.0;
    cols[15] = 1.0;
    cols
}

/// The mesh to export for `skeleton`: `mesh` remapped, or bones.
pub fn export_mesh(
    skeleton: &Skeleton,
    mesh: Option<&SkinnedMesh>,
) -> Result<ExportMesh, ExportError> {
    let rest = rest_inverse_binds(skeleton);
    let mut inverse_bind_matrices: Vec<[f32; 16]> = rest.iter().map(|m| to_cols(*m)).collect();
    let Some(mesh) = mesh else {
        return Ok(ExportMesh {
            primitives: vec![bone_mesh(skeleton)],
            inverse_bind_matrices,
        });
    };
    let mpu = skeleton.metres_per_unit as f32;
    if mesh.inverse_bind_matrices.len() != mesh.skin_joints.len() {
        return Err(ExportError::Mesh(format!(
            "{} inverse bind matrices for {} skin joints",
            mesh.inverse_bind_matrices.len(),
            mesh.skin_joints.len()
        )));
    }
    for (slot, (&joint, ibm)) in mesh
        .skin_joints
        .iter()
        .zip(&mesh.inverse_bind_matrices)
        .enumerate()
    {
        if joint >= skeleton.len() {
            return Err(ExportError::Mesh(format!(
                "skin slot {slot} names joint {joint}, but the skeleton has {}",
                skeleton.len()
            )));
        }
        if ibm.iter().any(|v| !v.is_finite()) {
            return Err(ExportError::Mesh(format!(
                "the inverse bind matrix of skin slot {slot} is not finite"
            )));
        }
        // Bind space in metres: IBM' = S · IBM · S⁻¹ scales only the translation.
        let mut m = *ibm;
        for t in &mut m[12..15] {
            *t *= mpu;
        }
        inverse_bind_matrices[joint] = with_affine_last_row(m);
    }
    let primitives: Vec<MeshPrimitive> = mesh
        .primitives
        .iter()
        .enumerate()
        .map(|(p, prim)| clean_primitive(prim, p, &mesh.skin_joints, mpu))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
        .collect();
    if primitives.is_empty() {
        // A glTF mesh needs a primitive: show the bones instead.
        return export_mesh(skeleton, None);
    }
    Ok(ExportMesh {
        primitives,
        inverse_bind_matrices,
    })
}

/// A primitive in metres with unit normals, skin indices and normalised weights; `None`
/// when it draws nothing.
fn clean_primitive(
    prim: &MeshPrimitive,
    p: usize,
    skin_joints: &[usize],
    mpu: f32,
) -> Result<Option<MeshPrimitive>, ExportError> {
    let n = prim.positions.len();
    if n == 0 || prim.indices.len() < 3 {
        return Ok(None);
    }
    if prim.joints.len() != n || prim.weights.len() != n {
        return Err(ExportError::Mesh(format!(
            "primitive {p}: {n} positions but {} joints and {} weights",
            prim.joints.len(),
            prim.weights.len()
        )));
    }
    if let Some(i) = prim.indices.iter().position(|&i| i as usize >= n) {
        return Err(ExportError::Mesh(format!(
            "primitive {p}: index {i} is {}, beyond its {n} vertices",
            prim.indices[i]
        )));
    }
    if prim.positions.iter().flatten().any(|v| !v.is_finite()) {
        return Err(ExportError::Mesh(format!(
            "primitive {p} has a non-finite vertex position"
        )));
    }
    let indices: Vec<u32> = prim.indices[..prim.indices.len() / 3 * 3].to_vec();
    let positions: Vec<[f32; 3]> = prim.positions.iter().map(|v| v.map(|c| c * mpu)).collect();
    let normals = if prim.normals.len() == n {
        prim.normals.iter().map(|v| unit_or_up(*v)).collect()
    } else {
        crate::import::gltf::smooth_normals(&positions, &indices)
    };
    let mut joints = Vec::with_capacity(n);
    let mut weights = Vec::with_capacity(n);
    for (v, (j, w)) in prim.joints.iter().zip(&prim.weights).enumerate() {
        let (j, w) = clean_influences(j, w, skin_joints).ok_or_else(|| {
            ExportError::Mesh(format!(
                "primitive {p}, vertex {v}: a joint slot is beyond the skin's {}",
                skin_joints.len()
            ))
        })?;
        joints.push(j);
        weights.push(w);
    }
    Ok(Some(MeshPrimitive {
        positions,
        normals,
        indices,
        joints,
        weights,
        color: prim.color.map(|c| {
            if c.is_finite() {
                c.clamp(0.0, 1.0)
            } else {
                1.0
            }
        }),
    }))
}

fn unit_or_up(v: [f32; 3]) -> [f32; 3] {
    let n = glam::Vec3::from(v);
    if n.is_finite() {
        n.try_normalize().unwrap_or(glam::Vec3::Y).to_array()
    } else {
        [0.0, 1.0, 0.0]
    }
}

/// One vertex's influences as skin indices: repeated joints merged, weights non-negative
/// and summing to 1 (in f32), unused slots on joint 0. `None` for a slot beyond the skin.
pub(super) fn clean_influences(
    slots: &[u16; 4],
    weights: &[f32; 4],
    skin_joints: &[usize],
) -> Option<([u16; 4], [f32; 4])> {
    let mut merged: Vec<(usize, f64)> = Vec::with_capacity(4);
    for (&s, &w) in slots.iter().zip(weights) {
        let joint = *skin_joints.get(s as usize)?;
        let w = if w.is_finite() {
            f64::from(w).max(0.0)
        } else {
            0.0
        };
        match merged.iter_mut().find(|(j, _)| *j == joint) {
            Some(m) => m.1 += w,
            None => merged.push((joint, w)),
        }
    }
    merged.retain(|m| m.1 > 0.0);
    let total: f64 = merged.iter().map(|m| m.1).sum();
    if merged.is_empty() || total <= 0.0 {
        // No influence: follow the first slot's joint rigidly.
        let joint = *skin_joints.get(slots[0] as usize)?;
        return Some(([joint as u16, 0, 0, 0], [1.0, 0.0, 0.0, 0.0]));
    }
    let mut j = [0u16; 4];
    let mut w = [0f32; 4];
    for (k, (joint, weight)) in merged.iter().enumerate() {
        j[k] = *joint as u16;
        w[k] = (weight / total) as f32;
    }
    // Put the f32 rounding error on the largest weight.
    let largest = (0..4).max_by(|&a, &b| w[a].total_cmp(&w[b])).unwrap_or(0);
    let rest: f32 = (0..4).filter(|&k| k != largest).map(|k| w[k]).sum();
    w[largest] = 1.0 - rest;
    Some((j, w))
}

/// Writes the primitives' accessors and returns the glTF mesh and its materials.
pub fn write_mesh(
    bin: &mut BinBuilder,
    primitives: &[MeshPrimitive],
    vertex_limit_u16: usize,
) -> (Value, Vec<Value>) {
    let mut materials: Vec<[f32; 4]> = Vec::new();
    let mut prims = Vec::new();
    for prim in primitives {
        let material = materials
            .iter()
            .position(|c| c == &prim.color)
            .unwrap_or_else(|| {
                materials.push(prim.color);
                materials.len() - 1
            });
        let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let position = bin.floats(&flat(&prim.positions), 3, Some(ARRAY_BUFFER), true);
        let normal = bin.floats(&flat(&prim.normals), 3, Some(ARRAY_BUFFER), false);
        let joints: Vec<u16> = prim.joints.iter().flatten().copied().collect();
        let joints = bin.u16s(&joints, 4, ARRAY_BUFFER);
        let weights: Vec<f32> = prim.weights.iter().flatten().copied().collect();
        let weights = bin.floats(&weights, 4, Some(ARRAY_BUFFER), false);
        let indices = if prim.positions.len() <= vertex_limit_u16 {
            let short: Vec<u16> = prim.indices.iter().map(|&i| i as u16).collect();
            bin.u16s(&short, 1, ELEMENT_ARRAY_BUFFER)
        } else {
            bin.u32_indices(&prim.indices)
        };
        prims.push(json!({
            "attributes": { "POSITION": position, "NORMAL": normal, "JOINTS_0": joints, "WEIGHTS_0": weights },
            "indices": indices,
            "material": material,
            "mode": 4,
        }));
    }
    let materials = materials
        .iter()
        .enumerate()
        .map(|(k, c)| {
            json!({
                "name": format!("material{k}"),
                "pbrMetallicRoughness": { "baseColorFactor": c, "metallicFactor": 0.0, "roughnessFactor": 0.8 },
            })
        })
        .collect();
    (json!({ "name": "skin", "primitives": prims }), materials)
}

/// A bone display mesh in the rest pose (metres): an octahedron from each joint's parent
/// to the joint, rigidly on the parent, and a small octahedron at every joint.
fn bone_mesh(skeleton: &Skeleton) -> MeshPrimitive {
    let mpu = skeleton.metres_per_unit;
    let world: Vec<DVec3> = skeleton
        .world_transforms(&skeleton.rest_pose())
        .iter()
        .map(|w| w.position * mpu)
        .collect();
    let (lo, hi) = world
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
    let size = (hi - lo).length().max(0.01);
    let mut out = MeshPrimitive {
        color: BONE_COLOR,
        ..MeshPrimitive::default()
    };
    for (j, joint) in skeleton.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            let d = world[j] - world[p];
            let len = d.length();
            if len > 1e-4 * size {
                let axis = d / len;
                let (u, v) = (
                    axis.any_orthonormal_vector(),
                    axis.cross(axis.any_orthonormal_vector()),
                );
                let centre = world[p] + 0.2 * d;
                let r = (0.1 * len).min(0.04 * size);
                let ring = [u, v, -u, -v].map(|dir| centre + r * dir);
                push_octahedron(&mut out, world[p], world[j], ring, centre, p);
            }
        }
        let s = 0.012 * size;
        let c = world[j];
        let ring = [DVec3::X, DVec3::Z, -DVec3::X, -DVec3::Z].map(|dir| c + s * dir);
        push_octahedron(&mut out, c - s * DVec3::Y, c + s * DVec3::Y, ring, c, j);
    }
    out
}

/// Eight flat-shaded triangles between two tips and a ring of four points, facing away
/// from `centre`, all on joint `joint`.
fn push_octahedron(
    out: &mut MeshPrimitive,
    tip_a: DVec3,
    tip_b: DVec3,
    ring: [DVec3; 4],
    centre: DVec3,
    joint: usize,
) {
    for k in 0..4 {
        let (r0, r1) = (ring[k], ring[(k + 1) % 4]);
        for tip in [tip_a, tip_b] {
            let mut tri = [tip, r0, r1];
            let mut n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
            let mid = (tri[0] + tri[1] + tri[2]) / 3.0;
            if n.dot(mid - centre) < 0.0 {
                tri.swap(1, 2);
                n = -n;
            }
            let n = n.normalize_or(DVec3::Y).as_vec3().to_array();
            for p in tri {
                out.indices.push(out.positions.len() as u32);
                out.positions.push(p.as_vec3().to_array());
                out.normals.push(n);
                out.joints.push([joint as u16, 0, 0, 0]);
                out.weights.push([1.0, 0.0, 0.0, 0.0]);
            }
        }
    }
}
