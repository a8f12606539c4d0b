//! A skinned triangle mesh as imported from glTF (or generated for bone display), kept
//! for the viewport and for export. Positions are in the mesh's bind space.

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkinnedMesh {
    pub primitives: Vec<MeshPrimitive>,
    /// For each skin joint slot, the index of the skeleton joint it drives.
    pub skin_joints: Vec<usize>,
    /// Column-major 4×4 inverse bind matrices, one per skin joint slot.
    pub inverse_bind_matrices: Vec<[f32; 16]>,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshPrimitive {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub indices: Vec<u32>,
    /// Skin joint slots (indices into `SkinnedMesh::skin_joints`).
    pub joints: Vec<[u16; 4]>,
    pub weights: Vec<[f32; 4]>,
    /// Base colour, linear RGBA.
    pub color: [f32; 4],
}
