//! What the viewport draws, as plain vertex lists built on the CPU each frame: shaded
//! bone geometry or a skinned mesh per character, marker spheres, correspondence lines
//! and the ground grid. No GPU here, so it is tested headless and timed by `bench`.

use bytemuck::{Pod, Zeroable};
use glam::{DVec3, Vec3};
use motion_engine::mesh::SkinnedMesh;
use motion_engine::skeleton::{Skeleton, WorldTransform};

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct LitVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub color: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct LineVertex {
    pub position: [f32; 3],
    pub color: [f32; 4],
}

/// Linear RGBA colours of the scene.
pub struct SceneStyle;

impl SceneStyle {
    pub const SOURCE: [f32; 4] = [0.30, 0.55, 0.90, 1.0];
    pub const TARGET: [f32; 4] = [0.90, 0.45, 0.20, 1.0];
    pub const EXAMPLE: [f32; 4] = [0.55, 0.55, 0.58, 1.0];
    pub const SELECTED: [f32; 4] = [1.0, 0.95, 0.2, 1.0];
    pub const UNMATCHED: [f32; 4] = [0.35, 0.35, 0.38, 1.0];
    pub const PAIR_LINE: [f32; 4] = [0.95, 0.90, 0.35, 1.0];
    pub const BONE_OVERLAY: [f32; 4] = [0.92, 0.92, 0.95, 1.0];
    pub const GRID: [f32; 4] = [0.22, 0.22, 0.24, 1.0];
    pub const GRID_AXIS: [f32; 4] = [0.35, 0.35, 0.40, 1.0];

    /// A correspondence score in [0, 1] as a colour: red (weak) through yellow to green.
    pub fn score_color(score: f64) -> [f32; 4] {
        let s = score.clamp(0.0, 1.0) as f32;
        let (r, g) = if s < 0.5 {
            (0.9, 0.2 + 1.4 * s)
        } else {
            (0.9 - 1.5 * (s - 0.5), 0.9)
        };
        [r, g, 0.15, 1.0]
    }
}

/// Where a character stands in the viewport: file units to metres, less its own
/// ground position when the view follows it, plus its slot's side offset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub metres_per_unit: f64,
    /// Subtracted before scaling (file units): the body root's ground point when
    /// following, zero otherwise.
    pub origin: DVec3,
    /// Added after scaling, metres.
    pub offset: Vec3,
}

impl Placement {
    pub fn place(&self, p: DVec3) -> Vec3 {
        ((p - self.origin) * self.metres_per_unit).as_vec3() + self.offset
    }
}

#[derive(Clone, Debug, Default)]
pub struct SceneGeometry {
    pub lit: Vec<LitVertex>,
    /// Lit triangles drawn over everything (markers inside a skinned mesh).
    pub overlay: Vec<LitVertex>,
    pub lines: Vec<LineVertex>,
    /// Bounds of what was added except the grid, metres.
    pub min: Vec3,
    pub max: Vec3,
    empty: bool,
}

impl SceneGeometry {
    pub fn new() -> SceneGeometry {
        SceneGeometry {
            min: Vec3::splat(f32::INFINITY),
            max: Vec3::splat(f32::NEG_INFINITY),
            empty: true,
            ..SceneGeometry::default()
        }
    }

    pub fn is_empty(&self) -> bool {
        self.empty
    }

    fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
        self.empty = false;
    }

    pub fn line(&mut self, a: Vec3, b: Vec3, color: [f32; 4]) {
        self.lines.push(LineVertex {
            position: a.into(),
            color,
        });
        self.lines.push(LineVertex {
            position: b.into(),
            color,
        });
    }

    fn triangle(&mut self, a: Vec3, b: Vec3, c: Vec3, color: [f32; 4]) {
        let n = (b - a).cross(c - a).normalize_or_zero();
        for p in [a, b, c] {
            self.lit.push(LitVertex {
                position: p.into(),
                normal: n.into(),
                color,
            });
        }
    }

    /// A square grid on y = 0, `half_extent` metres each way.
    pub fn grid(&mut self, half_extent: f32, spacing: f32) {
        let n = (half_extent / spacing).round() as i32;
        let e = n as f32 * spacing;
        for i in -n..=n {
            let x = i as f32 * spacing;
            let c = if i == 0 {
                SceneStyle::GRID_AXIS
            } else {
                SceneStyle::GRID
            };
            self.line(Vec3::new(x, 0.0, -e), Vec3::new(x, 0.0, e), c);
            self.line(Vec3::new(-e, 0.0, x), Vec3::new(e, 0.0, x), c);
        }
    }

    /// An octahedral bone from `a` to `b`, `width` metres thick at its widest.
    pub fn bone(&mut self, a: Vec3, b: Vec3, width: f32, color: [f32; 4]) {
        let d = b - a;
        let len = d.length();
        if len < 1e-6 {
            return;
        }
        let axis = d / len;
        let u = axis.any_orthonormal_vector() * width;
        let w = axis.cross(u);
        let mid = a + d * 0.2;
        let ring = [mid + u, mid + w, mid - u, mid - w];
        for k in 0..4 {
            let (p, q) = (ring[k], ring[(k + 1) % 4]);
            self.triangle(a, q, p, color);
            self.triangle(b, p, q, color);
        }
        self.grow(a);
        self.grow(b);
    }

    /// A sphere drawn over everything else (x-ray), for markers hidden by a mesh.
    pub fn overlay_sphere(&mut self, centre: Vec3, radius: f32, color: [f32; 4]) {
        let start = self.lit.len();
        self.sphere(centre, radius, color);
        let moved: Vec<LitVertex> = self.lit.drain(start..).collect();
        self.overlay.extend(moved);
    }

    /// A small sphere (an icosahedron), `radius` metres.
    pub fn sphere(&mut self, centre: Vec3, radius: f32, color: [f32; 4]) {
        let t = (1.0 + 5f32.sqrt()) / 2.0;
        let v = [
            Vec3::new(-1.0, t, 0.0),
            Vec3::new(1.0, t, 0.0),
            Vec3::new(-1.0, -t, 0.0),
            Vec3::new(1.0, -t, 0.0),
            Vec3::new(0.0, -1.0, t),
            Vec3::new(0.0, 1.0, t),
            Vec3::new(0.0, -1.0, -t),
            Vec3::new(0.0, 1.0, -t),
            Vec3::new(t, 0.0, -1.0),
            Vec3::new(t, 0.0, 1.0),
            Vec3::new(-t, 0.0, -1.0),
            Vec3::new(-t, 0.0, 1.0),
        ]
        .map(|p| centre + p.normalize() * radius);
        const FACES: [[usize; 3]; 20] = [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for [a, b, c] in FACES {
            let (pa, pb, pc) = (v[a], v[b], v[c]);
            // Smooth normals from the centre read better than flat facets.
            for p in [pa, pb, pc] {
                self.lit.push(LitVertex {
                    position: p.into(),
                    normal: (p - centre).normalize_or_zero().into(),
                    color,
                });
            }
        }
        self.grow(centre);
    }

    /// Shaded bones of a skeleton at one pose; `highlight` is drawn in the selection
    /// colour. `scale_m` sets bone thickness (the character's body scale in metres).
    pub fn skeleton(
        &mut self,
        skeleton: &Skeleton,
        world: &[WorldTransform],
        place: &Placement,
        color: [f32; 4],
        scale_m: f32,
        highlight: Option<usize>,
    ) {
        for (j, joint) in skeleton.joints.iter().enumerate() {
            let Some(parent) = joint.parent else { continue };
            let a = place.place(world[parent].position);
            let b = place.place(world[j].position);
            let len = (b - a).length();
            let width = (0.12 * len).clamp(0.004 * scale_m, 0.05 * scale_m);
            let c = if highlight == Some(j) {
                SceneStyle::SELECTED
            } else {
                color
            };
            self.bone(a, b, width, c);
        }
        if let Some(j) = highlight.filter(|&j| j < world.len()) {
            self.sphere(
                place.place(world[j].position),
                0.025 * scale_m,
                SceneStyle::SELECTED,
            );
        }
    }

    /// A skinned mesh posed by linear blend skinning on the CPU (a few thousand
    /// vertices: cheaper than a GPU skinning path for the meshes animators bring).
    pub fn skinned_mesh(
        &mut self,
        mesh: &SkinnedMesh,
        world: &[WorldTransform],
        place: &Placement,
        tint: [f32; 4],
    ) {
        let colors: Vec<[f32; 4]> = mesh
            .primitives
            .iter()
            .map(|p| {
                [
                    p.color[0] * tint[0],
                    p.color[1] * tint[1],
                    p.color[2] * tint[2],
                    1.0,
                ]
            })
            .collect();
        self.skinned_mesh_colored(mesh, world, place, &colors);
    }

    /// A skinned mesh with one colour per primitive (a generated body coloured by its
    /// body parts).
    pub fn skinned_mesh_colored(
        &mut self,
        mesh: &SkinnedMesh,
        world: &[WorldTransform],
        place: &Placement,
        colors: &[[f32; 4]],
    ) {
        let joint_from_bind = mesh.joint_matrices(world);
        self.lit
            .reserve(mesh.primitives.iter().map(|p| p.indices.len()).sum());
        for (k, prim) in mesh.primitives.iter().enumerate() {
            let (positions, normals) = mesh.skin_primitive(prim, &joint_from_bind);
            let color = colors.get(k).copied().unwrap_or(prim.color);
            for &i in &prim.indices {
                let i = i as usize;
                let (Some(p), Some(n)) = (positions.get(i), normals.get(i)) else {
                    continue;
                };
                let p = place.place(p.as_dvec3());
                self.lit.push(LitVertex {
                    position: p.into(),
                    normal: (*n).into(),
                    color,
                });
                self.grow(p);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bone_is_eight_triangles_with_outward_normals() {
        let mut g = SceneGeometry::new();
        g.bone(Vec3::ZERO, Vec3::Y, 0.1, SceneStyle::SOURCE);
        assert_eq!(g.lit.len(), 8 * 3);
        let centre = Vec3::new(0.0, 0.35, 0.0);
        for tri in g.lit.chunks(3) {
            let c = tri.iter().map(|v| Vec3::from(v.position)).sum::<Vec3>() / 3.0;
            assert!(
                Vec3::from(tri[0].normal).dot(c - centre) > 0.0,
                "inward face"
            );
        }
        assert_eq!((g.min, g.max), (Vec3::ZERO, Vec3::Y));
    }

    #[test]
    fn x_ray_markers_go_to_the_overlay_and_still_count_in_the_bounds() {
        let mut g = SceneGeometry::new();
        g.overlay_sphere(Vec3::new(1.0, 2.0, 3.0), 0.1, SceneStyle::SELECTED);
        assert!(g.lit.is_empty());
        assert_eq!(g.overlay.len(), 60);
        assert_eq!(g.max, Vec3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn placement_converts_units_and_follows_the_root() {
        let place = Placement {
            metres_per_unit: 0.01,
            origin: DVec3::new(100.0, 0.0, 50.0),
            offset: Vec3::new(1.0, 0.0, 0.0),
        };
        assert_eq!(
            place.place(DVec3::new(100.0, 90.0, 50.0)),
            Vec3::new(1.0, 0.9, 0.0)
        );
    }
}
