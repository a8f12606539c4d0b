//! A body for a skeleton that comes without a mesh (BVH files, the demo characters):
//! a tapered capsule around every bone, skinned by distance to the bones, so that the
//! viewport shows a human, a dog or a spider instead of bone shapes. One primitive per
//! bone, so the viewport can colour each by its body part.
//!
//! Plain geometry on the skeleton's rest pose (glam only); knows nothing of the UI.

use crate::mesh::{MeshPrimitive, SkinnedMesh};
use crate::skeleton::Skeleton;
use glam::{Mat4, Vec3};

/// Vertices around a capsule, and rings along one (caps included).
const AROUND: usize = 12;
const ALONG: usize = 10;
/// Joints blended per vertex.
const BLEND: usize = 4;

/// How thick the parts of a body are, in the skeleton's units per unit of its height
/// (the rest pose's highest point above its lowest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyShape {
    /// Torso radius along the spine.
    pub torso: f32,
    /// Hips to leg roots, chest to shoulders.
    pub girdle: f32,
    /// Neck radius.
    pub neck: f32,
    /// Head radius where the head joint is, and at its end site.
    pub head: (f32, f32),
    /// Limb radius as a share of the bone's length, and its bounds (per height).
    pub limb: f32,
    /// Thinnest limb radius (per height).
    pub limb_min: f32,
    /// Thickest limb radius (per height).
    pub limb_max: f32,
    /// Tail radius at its root (per height), tapering to its tip.
    pub tail: f32,
}

impl BodyShape {
    /// An upright biped (adult proportions; a child's bigger head comes from its bones).
    pub const BIPED: BodyShape = BodyShape {
        torso: 0.075,
        girdle: 0.05,
        neck: 0.03,
        head: (0.058, 0.05),
        limb: 0.15,
        limb_min: 0.021,
        limb_max: 0.042,
        tail: 0.02,
    };
    /// A four-legged mammal, about as tall at the head as it is long.
    pub const QUADRUPED: BodyShape = BodyShape {
        torso: 0.19,
        girdle: 0.13,
        neck: 0.09,
        head: (0.1, 0.05),
        limb: 0.2,
        limb_min: 0.035,
        limb_max: 0.08,
        tail: 0.04,
    };
    /// A spider: a round body and abdomen, thin legs.
    pub const ARACHNID: BodyShape = BodyShape {
        torso: 0.16,
        girdle: 0.09,
        neck: 0.1,
        head: (0.11, 0.08),
        limb: 0.07,
        limb_min: 0.025,
        limb_max: 0.045,
        tail: 0.05,
    };

    /// A guess from the skeleton: legs named like a spider's (`Coxa`, `Femur`,
    /// `Tibia`), more than two leg roots (`UpLeg` and front legs named as arms below a
    /// horizontal spine), or a biped.
    pub fn guess(skeleton: &Skeleton) -> BodyShape {
        let named = |part: &str| skeleton.joints.iter().any(|j| j.name.contains(part));
        if named("Coxa") || named("Tibia") {
            return BodyShape::ARACHNID;
        }
        let rest = skeleton.world_transforms(&skeleton.rest_pose());
        let (Some(hips), Some(head)) =
            (Some(0).filter(|_| !rest.is_empty()), skeleton.find("Head"))
        else {
            return BodyShape::BIPED;
        };
        let d = rest[head].position - rest[hips].position;
        if d.y.abs() < d.length() * 0.7 {
            BodyShape::QUADRUPED
        } else {
            BodyShape::BIPED
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Torso,
    Girdle,
    Neck,
    Head,
    Tail,
    Limb,
}

fn kind(skeleton: &Skeleton, owner: usize, child: usize) -> Kind {
    let name = |j: usize| skeleton.joints[j].name.as_str();
    let torso = |n: &str| {
        [
            "Hips", "Pelvis", "Spine", "Chest", "Body", "Abdomen", "Root",
        ]
        .iter()
        .any(|t| n.contains(t))
    };
    let (o, c) = (name(owner), name(child));
    if o.contains("Head") {
        Kind::Head
    } else if o.contains("Neck") {
        Kind::Neck
    } else if o.contains("Tail") || c.contains("Tail") {
        Kind::Tail
    } else if torso(o) && (torso(c) || c.contains("Neck") || c.contains("Head")) {
        Kind::Torso
    } else if torso(o) {
        Kind::Girdle
    } else {
        Kind::Limb
    }
}

/// A bone's capsule: from `a` to `b` (bind space), radius `ra` at `a` and `rb` at `b`.
struct Capsule {
    a: Vec3,
    b: Vec3,
    ra: f32,
    rb: f32,
}

impl Capsule {
    /// Distance from `p` to the capsule's surface (negative inside).
    fn distance(&self, p: Vec3) -> f32 {
        let d = self.b - self.a;
        let t = ((p - self.a).dot(d) / d.length_squared().max(1e-12)).clamp(0.0, 1.0);
        (p - (self.a + d * t)).length() - (self.ra + (self.rb - self.ra) * t)
    }
}

/// The body mesh of `skeleton` in its rest pose: one primitive per bone (`bones[k]` is
/// the joint that bone `k` turns with), skinned to the four nearest bones. Only the
/// body gets a body: a bone from a joint outside `body_root`'s subtree (a static
/// container or armature joint above the hips, a control hanging off it) gets none,
/// since its ends part as the body walks away from the container.
pub fn body_mesh(
    skeleton: &Skeleton,
    shape: &BodyShape,
    body_root: usize,
) -> (SkinnedMesh, Vec<usize>) {
    let rest = skeleton.world_transforms(&skeleton.rest_pose());
    let height = {
        let ys = rest.iter().map(|w| w.position.y as f32);
        let (lo, hi) = ys.fold((f32::MAX, f32::MIN), |(l, h), y| (l.min(y), h.max(y)));
        (hi - lo).max(1e-3)
    };
    let mut capsules = Vec::new();
    let mut owners = Vec::new();
    for (c, joint) in skeleton.joints.iter().enumerate() {
        let Some(p) = joint.parent else { continue };
        if !skeleton.is_descendant(p, body_root) {
            continue;
        }
        let (a, b) = (rest[p].position.as_vec3(), rest[c].position.as_vec3());
        let len = (b - a).length();
        if len < 1e-4 * height {
            continue;
        }
        let limb = (shape.limb * len).clamp(shape.limb_min * height, shape.limb_max * height);
        let (ra, rb, a, b) = match kind(skeleton, p, c) {
            Kind::Torso => (shape.torso * height, shape.torso * height * 0.95, a, b),
            Kind::Girdle => (shape.girdle * height, shape.girdle * height * 0.8, a, b),
            Kind::Neck => (shape.neck * height, shape.neck * height * 0.9, a, b),
            // The skull sits on the neck's end: its capsule is drawn inward from both
            // ends so its caps stay near the joint and the end site.
            Kind::Head => {
                let (r0, r1) = (shape.head.0 * height, shape.head.1 * height);
                let d = (b - a) / len;
                let a2 = a + d * r0.min(0.5 * len);
                let b2 = b - d * r1.min(0.45 * len);
                let b2 = if (b2 - a).dot(d) < (a2 - a).dot(d) {
                    a2
                } else {
                    b2
                };
                (r0, r1, a2, b2)
            }
            Kind::Tail => (shape.tail * height, shape.tail * height * 0.5, a, b),
            Kind::Limb => (limb, limb * 0.8, a, b),
        };
        capsules.push(Capsule { a, b, ra, rb });
        owners.push(p);
    }
    let inverse_bind_matrices = rest
        .iter()
        .map(|w| {
            Mat4::from_scale_rotation_translation(
                Vec3::splat(w.scale as f32),
                w.rotation.as_quat(),
                w.position.as_vec3(),
            )
            .inverse()
            .to_cols_array()
        })
        .collect();
    let falloff = 0.012 * height;
    let parent = |j: usize| skeleton.joints[j].parent;
    let primitives = capsules
        .iter()
        .zip(&owners)
        .map(|(cap, &owner)| {
            // A bone's skin blends with the bones it meets: its parent's and its
            // children's (never a neighbouring limb that merely passes close).
            let near: Vec<(&Capsule, usize)> = capsules
                .iter()
                .zip(owners.iter().copied())
                .filter(|&(_, o)| {
                    o == owner || Some(o) == parent(owner) || parent(o) == Some(owner)
                })
                .collect();
            let mut prim = capsule_primitive(cap);
            for p in &prim.positions {
                let (joints, weights) = skin_weights(Vec3::from(*p), &near, falloff);
                prim.joints.push(joints);
                prim.weights.push(weights);
            }
            prim
        })
        .collect();
    (
        SkinnedMesh {
            primitives,
            skin_joints: (0..skeleton.len()).collect(),
            inverse_bind_matrices,
        },
        owners,
    )
}

/// Weights of the joints whose bones are nearest `p` (by distance to their surface),
/// falling off as the fourth power of distance: a vertex deep in one bone follows it,
/// one where two capsules meet (an elbow) blends them.
fn skin_weights(p: Vec3, near: &[(&Capsule, usize)], falloff: f32) -> ([u16; 4], [f32; 4]) {
    let mut by_joint: Vec<(usize, f32)> = Vec::new();
    for &(cap, joint) in near {
        let d = cap.distance(p).max(0.0) + falloff;
        let w = 1.0 / (d * d * d * d);
        match by_joint.iter_mut().find(|(j, _)| *j == joint) {
            Some(e) => e.1 = e.1.max(w),
            None => by_joint.push((joint, w)),
        }
    }
    by_joint.sort_by(|x, y| y.1.total_cmp(&x.1));
    by_joint.truncate(BLEND);
    let total: f32 = by_joint.iter().map(|(_, w)| w).sum();
    let mut joints = [0u16; 4];
    let mut weights = [0f32; 4];
    for (k, (j, w)) in by_joint.into_iter().enumerate() {
        joints[k] = u16::try_from(j).unwrap_or(0);
        weights[k] = w / total.max(1e-30);
    }
    (joints, weights)
}

/// Rings along the capsule's axis: a hemisphere of radius `ra` behind `a`, a taper to
/// `rb`, a hemisphere beyond `b`; the poles are rings of radius zero.
fn capsule_primitive(cap: &Capsule) -> MeshPrimitive {
    let d = cap.b - cap.a;
    let len = d.length();
    let axis = if len > 1e-9 { d / len } else { Vec3::Y };
    let u = axis.any_orthonormal_vector();
    let w = axis.cross(u);
    let cap_rings = ALONG / 2;
    let mut prim = MeshPrimitive {
        color: [1.0; 4],
        ..MeshPrimitive::default()
    };
    // (centre on the axis, ring radius, the normal's tilt along the axis) per ring.
    let mut rings = Vec::new();
    for k in 0..cap_rings {
        let theta = std::f32::consts::FRAC_PI_2 * (1.0 - k as f32 / cap_rings as f32);
        rings.push((
            cap.a - axis * cap.ra * theta.sin(),
            cap.ra * theta.cos(),
            -theta.sin(),
        ));
    }
    for k in 0..=cap_rings {
        let theta = std::f32::consts::FRAC_PI_2 * k as f32 / cap_rings as f32;
        rings.push((
            cap.b + axis * cap.rb * theta.sin(),
            cap.rb * theta.cos(),
            theta.sin(),
        ));
    }
    for (centre, r, tilt) in &rings {
        let radial_share = (1.0 - tilt * tilt).max(0.0).sqrt();
        for k in 0..AROUND {
            let phi = std::f32::consts::TAU * k as f32 / AROUND as f32;
            let radial = u * phi.cos() + w * phi.sin();
            prim.positions.push((*centre + radial * *r).into());
            prim.normals.push(
                (radial * radial_share + axis * *tilt)
                    .normalize_or(axis)
                    .into(),
            );
        }
    }
    for ring in 0..rings.len() - 1 {
        for k in 0..AROUND {
            let i = |ring: usize, k: usize| (ring * AROUND + k % AROUND) as u32;
            let (a, b, c, e) = (
                i(ring, k),
                i(ring, k + 1),
                i(ring + 1, k),
                i(ring + 1, k + 1),
            );
            // Counter-clockwise seen from outside.
            prim.indices.extend([a, b, c, b, e, c]);
        }
    }
    prim
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo_assets;

    #[test]
    fn a_joint_outside_the_body_gets_no_capsule() {
        // As a container joint above the hips: every bone outside the body root's
        // subtree is left without a body.
        let skeleton = demo_assets::human();
        let spine = skeleton
            .joints
            .iter()
            .position(|j| j.name.contains("Spine"))
            .expect("the demo human has a spine");
        let (_, bones) = body_mesh(&skeleton, &BodyShape::BIPED, spine);
        assert!(!bones.is_empty());
        assert!(bones.iter().all(|&b| skeleton.is_descendant(b, spine)));
        assert!(bones.len() < skeleton.len() - 1);
    }

    #[test]
    fn every_bone_gets_a_closed_capsule_with_outward_normals_and_unit_weights() {
        let skeleton = demo_assets::human();
        let (mesh, bones) = body_mesh(&skeleton, &BodyShape::BIPED, 0);
        assert_eq!(mesh.primitives.len(), bones.len());
        assert_eq!(bones.len(), skeleton.len() - 1, "one capsule per bone");
        for prim in &mesh.primitives {
            let n = prim.positions.len();
            assert!(prim.indices.iter().all(|&i| (i as usize) < n));
            for w in &prim.weights {
                assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-4, "{w:?}");
            }
            let centre = prim.positions.iter().map(|p| Vec3::from(*p)).sum::<Vec3>() / n as f32;
            for t in prim.indices.chunks(3) {
                let [a, b, c] = [t[0], t[1], t[2]].map(|i| Vec3::from(prim.positions[i as usize]));
                let normal = (b - a).cross(c - a);
                let mid = (a + b + c) / 3.0;
                // Triangles at a pole have two corners in one point: no facing.
                let degenerate =
                    normal.length() < 1e-4 * (b - a).length_squared().max((c - a).length_squared());
                assert!(
                    degenerate || normal.dot(mid - centre) > 0.0,
                    "an inward triangle"
                );
            }
        }
    }

    #[test]
    fn the_rest_pose_skins_to_the_bind_shape_and_a_turned_knee_moves_only_the_shin() {
        let skeleton = demo_assets::human();
        let (mesh, bones) = body_mesh(&skeleton, &BodyShape::BIPED, 0);
        let rest = skeleton.world_transforms(&skeleton.rest_pose());
        let m = mesh.joint_matrices(&rest);
        for prim in &mesh.primitives {
            let (p, _) = mesh.skin_primitive(prim, &m);
            for (got, bind) in p.iter().zip(&prim.positions) {
                assert!(got.distance(Vec3::from(*bind)) < 1e-3);
            }
        }
        let knee = skeleton.find("LeftLeg").unwrap();
        let mut pose = skeleton.rest_pose();
        pose.rotations[knee] = glam::DQuat::from_rotation_x(1.2);
        let m = mesh.joint_matrices(&skeleton.world_transforms(&pose));
        let moved = |joint: usize| {
            let k = bones.iter().position(|&b| b == joint).unwrap();
            let prim = &mesh.primitives[k];
            let (p, _) = mesh.skin_primitive(prim, &m);
            p.iter()
                .zip(&prim.positions)
                .map(|(a, b)| a.distance(Vec3::from(*b)))
                .fold(0.0f32, f32::max)
        };
        assert!(moved(knee) > 10.0, "the shin turns: {}", moved(knee));
        assert!(
            moved(skeleton.find("Spine").unwrap()) < 1e-3,
            "the torso stays"
        );
        assert!(
            moved(skeleton.find("RightLeg").unwrap()) < 1e-3,
            "the other shin stays"
        );
    }

    #[test]
    fn the_demo_characters_get_their_shapes() {
        assert_eq!(BodyShape::guess(&demo_assets::human()), BodyShape::BIPED);
        assert_eq!(BodyShape::guess(&demo_assets::child()), BodyShape::BIPED);
        assert_eq!(BodyShape::guess(&demo_assets::dog()), BodyShape::QUADRUPED);
        assert_eq!(
            BodyShape::guess(&demo_assets::spider()),
            BodyShape::ARACHNID
        );
    }
}
