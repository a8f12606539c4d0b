//! A skinned triangle mesh as imported from glTF (or generated for bone display), kept
//! for the viewport and for export. Positions are in the mesh's bind space.

use crate::skeleton::WorldTransform;
use glam::{Mat4, Vec3};

/// A skinned mesh: primitives bound to a skeleton through skin joint slots.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkinnedMesh {
    /// The triangle lists, each with its own colour.
    pub primitives: Vec<MeshPrimitive>,
    /// For each skin joint slot, the index of the skeleton joint it drives.
    pub skin_joints: Vec<usize>,
    /// Column-major 4×4 inverse bind matrices, one per skin joint slot.
    pub inverse_bind_matrices: Vec<[f32; 16]>,
}

/// One triangle list with per-vertex skinning.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshPrimitive {
    /// Vertex positions in bind space.
    pub positions: Vec<[f32; 3]>,
    /// Vertex normals in bind space.
    pub normals: Vec<[f32; 3]>,
    /// Three vertex indices per triangle.
    pub indices: Vec<u32>,
    /// Skin joint slots (indices into `SkinnedMesh::skin_joints`).
    pub joints: Vec<[u16; 4]>,
    /// Skin weights of `joints`, summing to one per vertex.
    pub weights: Vec<[f32; 4]>,
    /// Base colour, linear RGBA.
    pub color: [f32; 4],
}

/// Four skin weights made to sum to 1: a non-finite or negative weight is dropped, the
/// others scaled; with none left, the first slot takes all. The flag says whether a
/// weight was dropped or the sum was more than 1e-3 from 1 (what an importer reports).
pub fn normalise_weights(w: [f32; 4]) -> ([f32; 4], bool) {
    let mut dropped = false;
    let kept = w.map(|x| {
        if x.is_finite() && x >= 0.0 {
            x
        } else {
            dropped = true;
            0.0
        }
    });
    let total: f32 = kept.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return ([1.0, 0.0, 0.0, 0.0], true);
    }
    let off = (total - 1.0).abs() > 1e-3;
    if (total - 1.0).abs() <= 1e-7 {
        return (kept, dropped);
    }
    (kept.map(|x| x / total), dropped || off)
}

impl SkinnedMesh {
    /// `world_from_joint · joint_from_bind` per skin joint slot at one pose (linear
    /// blend skinning, glTF §3.7.3.3). Slots naming a missing joint keep the bind pose.
    pub fn joint_matrices(&self, world: &[WorldTransform]) -> Vec<Mat4> {
        self.skin_joints
            .iter()
            .enumerate()
            .map(|(slot, &joint)| {
                let ibm = self
                    .inverse_bind_matrices
                    .get(slot)
                    .map_or(Mat4::IDENTITY, Mat4::from_cols_array);
                world.get(joint).map_or(Mat4::IDENTITY, |w| {
                    Mat4::from_scale_rotation_translation(
                        Vec3::splat(w.scale as f32),
                        w.rotation.as_quat(),
                        w.position.as_vec3(),
                    ) * ibm
                })
            })
            .collect()
    }

    /// Skinned positions and normals of one primitive, in the world's units.
    pub fn skin_primitive(
        &self,
        prim: &MeshPrimitive,
        joint_matrices: &[Mat4],
    ) -> (Vec<Vec3>, Vec<Vec3>) {
        let mut positions = Vec::with_capacity(prim.positions.len());
        let mut normals = Vec::with_capacity(prim.positions.len());
        for (i, p) in prim.positions.iter().enumerate() {
            let (joints, weights) = (prim.joints.get(i), prim.weights.get(i));
            let mut m = Mat4::ZERO;
            let mut total = 0.0;
            if let (Some(js), Some(ws)) = (joints, weights) {
                for (&j, &w) in js.iter().zip(ws) {
                    if w > 0.0 {
                        if let Some(jm) = joint_matrices.get(j as usize) {
                            m += *jm * w;
                            total += w;
                        }
                    }
                }
            }
            let m = if total > 1e-6 {
                m * (1.0 / total)
            } else {
                Mat4::IDENTITY
            };
            positions.push(m.transform_point3(Vec3::from(*p)));
            let n = prim.normals.get(i).copied().unwrap_or([0.0, 1.0, 0.0]);
            normals.push(m.transform_vector3(Vec3::from(n)).normalize_or(Vec3::Y));
        }
        (positions, normals)
    }
}

#[cfg(test)]
mod skinning_tests {
    use super::*;
    use glam::{DQuat, DVec3};

    #[test]
    fn a_vertex_bound_to_a_turned_joint_turns_with_it() {
        let mesh = SkinnedMesh {
            primitives: vec![MeshPrimitive {
                positions: vec![[1.0, 0.0, 0.0]],
                normals: vec![[1.0, 0.0, 0.0]],
                indices: vec![0],
                joints: vec![[0, 1, 0, 0]],
                weights: vec![[0.5, 0.5, 0.0, 0.0]],
                color: [1.0; 4],
            }],
            skin_joints: vec![0, 1],
            inverse_bind_matrices: vec![Mat4::IDENTITY.to_cols_array(); 2],
        };
        let turned = WorldTransform {
            position: DVec3::new(0.0, 2.0, 0.0),
            rotation: DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2),
            scale: 1.0,
        };
        let world = [WorldTransform::IDENTITY, turned];
        let m = mesh.joint_matrices(&world);
        let (p, n) = mesh.skin_primitive(&mesh.primitives[0], &m);
        // Half identity (1,0,0), half turned (0,2,-1): the blend of the two.
        assert!(
            (p[0] - Vec3::new(0.5, 1.0, -0.5)).length() < 1e-5,
            "{}",
            p[0]
        );
        assert!((n[0].length() - 1.0).abs() < 1e-5);
    }
}
