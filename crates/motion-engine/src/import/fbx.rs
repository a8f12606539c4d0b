//! FBX import (binary and ASCII, FBX 6.x–7.x) through ufbx into a `Clip`.
//!
//! ufbx parses the file (with memory limits scaled to the file's size, no external files)
//! and converts it to the core's space: right-handed, +Y up, +Z front, metres (the file's
//! `UnitScaleFactor` and axis system are applied to geometry, transforms and animation).
//! The skeleton is every bone (LimbNode/Skeleton) and skin-cluster node plus their
//! ancestors below the scene root, parents first; a joint's rest is its node's local
//! transform, as for glTF nodes. Names lose their namespace (`mixamorig:Hips` → `Hips`)
//! and are made unique. The chosen animation stack (by name or index; the first when
//! none is given) is sampled at the scene's frame rate over its time span. Skinned meshes
//! are kept for display and export, a vertex per triangle corner.

use super::{ImportError, Imported, MAX_FRAMES, MAX_JOINTS};
use crate::clip::Clip;
use crate::math::{Axis, EulerOrder};
use crate::mesh::{MeshPrimitive, SkinnedMesh};
use crate::skeleton::{Channel, Joint, Pose, Skeleton};
use glam::{DQuat, DVec3};
use std::collections::HashSet;
use std::path::Path;

/// Joint-frames a clip may hold: this many, or one per byte of a larger file.
const MAX_JOINT_FRAMES: usize = 4_000_000;
/// Mesh corners (a vertex each) kept at most; larger meshes are left out.
const MAX_CORNERS: usize = 3_000_000;
/// Faces with more corners than this are left out of the display mesh.
const MAX_FACE_CORNERS: usize = 4096;
/// Rates outside this range are refused.
const FPS_RANGE: std::ops::RangeInclusive<f64> = 1.0..=1000.0;

fn err(file: &str, message: impl Into<String>) -> ImportError {
    ImportError::Fbx {
        file: file.to_string(),
        message: message.into(),
    }
}

/// Loads an .fbx file, and the names of its animation stacks.
pub fn load_with_animations(
    path: &Path,
    animation: Option<&str>,
) -> Result<(Clip, Vec<String>), ImportError> {
    load_imported(path, animation).map(|i| (i.clip, i.animations))
}

/// Loads an .fbx file with its stacks, the one read and what was repaired.
pub fn load_imported(path: &Path, animation: Option<&str>) -> Result<Imported, ImportError> {
    let bytes = super::read_bytes(path)?;
    parse_imported(&bytes, &super::file_label(path), animation)
}

/// The names of an FBX file's animation stacks, in file order.
pub fn animation_names(path: &Path) -> Result<Vec<String>, ImportError> {
    let bytes = super::read_bytes(path)?;
    let label = super::file_label(path);
    let scene = load_scene(&bytes, &label)?;
    Ok(stack_names(&scene))
}

/// Parses FBX bytes; `file` names the file in errors.
pub fn parse(bytes: &[u8], file: &str, animation: Option<&str>) -> Result<Clip, ImportError> {
    parse_with_animations(bytes, file, animation).map(|(c, _)| c)
}

fn stack_names(scene: &ufbx::Scene) -> Vec<String> {
    scene
        .anim_stacks
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let name = s.element.name.to_string();
            if name.trim().is_empty() {
                format!("#{i}")
            } else {
                name
            }
        })
        .collect()
}

fn load_scene(bytes: &[u8], file: &str) -> Result<ufbx::SceneRoot, ImportError> {
    if bytes.is_empty() {
        return Err(err(file, "the file is empty; expected an FBX file"));
    }
    // ufbx needs a few times the file's size while parsing; more means a bomb.
    let limit = bytes.len().saturating_mul(32).clamp(64 << 20, 1 << 31);
    let allocator = || ufbx::AllocatorOpts {
        memory_limit: limit,
        allocation_limit: 1 << 26,
        ..Default::default()
    };
    let opts = ufbx::LoadOpts {
        temp_allocator: allocator(),
        result_allocator: allocator(),
        load_external_files: false,
        ignore_embedded: true,
        file_format: ufbx::FileFormat::Fbx,
        no_format_from_content: true,
        no_format_from_extension: true,
        node_depth_limit: super::MAX_DEPTH as u32,
        generate_missing_normals: true,
        clean_skin_weights: true,
        target_axes: ufbx::CoordinateAxes {
            right: ufbx::CoordinateAxis::PositiveX,
            up: ufbx::CoordinateAxis::PositiveY,
            front: ufbx::CoordinateAxis::PositiveZ,
        },
        target_unit_meters: 1.0,
        space_conversion: ufbx::SpaceConversion::ModifyGeometry,
        ..Default::default()
    };
    ufbx::load_memory(bytes, opts).map_err(|e| {
        // The innermost frame says what ufbx was reading.
        let info = e.info();
        let frame = e
            .stack
            .get(..(e.stack_size as usize).min(e.stack.len()))
            .and_then(|s| s.first())
            .map(|f| f.description.to_string())
            .filter(|d| !d.is_empty() && d.as_str() != e.description.as_ref() as &str);
        let detail = match (info.is_empty(), frame) {
            (false, Some(f)) => format!(" ({info}; {f})"),
            (false, None) => format!(" ({info})"),
            (true, Some(f)) => format!(" ({f})"),
            (true, None) => String::new(),
        };
        err(
            file,
            format!("cannot read the FBX file: {}{detail}", e.description),
        )
    })
}

fn vec3(v: ufbx::Vec3) -> DVec3 {
    DVec3::new(v.x, v.y, v.z)
}

fn quat(q: ufbx::Quat) -> DQuat {
    DQuat::from_xyzw(q.x, q.y, q.z, q.w)
}

/// `mixamorig:Hips` → `Hips`; made unique among `taken` (`node<i>` when empty).
fn joint_name(raw: &str, index: usize, taken: &mut HashSet<String>) -> String {
    let base = raw.rsplit(':').next().unwrap_or(raw).trim();
    let base = if base.is_empty() {
        format!("node{index}")
    } else {
        base.to_string()
    };
    let mut candidate = base.clone();
    let mut k = 2;
    while taken.contains(&candidate) {
        candidate = format!("{base}_{k}");
        k += 1;
    }
    taken.insert(candidate.clone());
    candidate
}

/// A local transform as offset, rotation and uniform scale (the mean of its components).
fn rest_of(
    t: &ufbx::Transform,
    file: &str,
    name: &str,
) -> Result<(DVec3, DQuat, f64), ImportError> {
    let (o, r, s) = (vec3(t.translation), quat(t.rotation), vec3(t.scale));
    if !(o.is_finite() && r.is_finite() && s.is_finite()) {
        return Err(err(
            file,
            format!("node '{name}': its transform has a non-finite value"),
        ));
    }
    if r.length() < 1e-6 {
        return Err(err(file, format!("node '{name}': its rotation is zero")));
    }
    if s.min_element() <= 0.0 {
        return Err(err(
            file,
            format!("node '{name}': expected a positive scale, found {s} (mirrored or collapsed joints are not supported)"),
        ));
    }
    Ok((o, r.normalize(), s.element_sum() / 3.0))
}

/// Parses FBX bytes, and the names of the file's animation stacks.
pub fn parse_with_animations(
    bytes: &[u8],
    file: &str,
    animation: Option<&str>,
) -> Result<(Clip, Vec<String>), ImportError> {
    parse_imported(bytes, file, animation).map(|i| (i.clip, i.animations))
}

/// Parses FBX bytes: the clip, the stacks, the one read and what was repaired. Without
/// `animation`, the first stack that moves is read (an empty stack, as Blender and
/// Mixamo often export first, is passed over with a note).
pub fn parse_imported(
    bytes: &[u8],
    file: &str,
    animation: Option<&str>,
) -> Result<Imported, ImportError> {
    let scene = load_scene(bytes, file)?;
    let mut notes = Vec::new();
    let names = stack_names(&scene);
    let nodes: &[ufbx::Ref<ufbx::Node>] = &scene.nodes;
    // Seeds: bones and the nodes skin clusters bind to.
    let mut wanted = vec![false; nodes.len()];
    let index_of = |n: &ufbx::Node| n.element.typed_id as usize;
    for node in nodes {
        if node.bone.is_some() && !node.is_root {
            wanted[index_of(node)] = true;
        }
    }
    for cluster in scene.skin_clusters.iter() {
        if let Some(b) = cluster.bone_node.as_ref() {
            if !b.is_root {
                if let Some(w) = wanted.get_mut(index_of(b)) {
                    *w = true;
                }
            }
        }
    }
    // Their ancestors below the scene root.
    for i in 0..nodes.len() {
        if !wanted[i] {
            continue;
        }
        let mut cur = nodes[i].parent.as_ref();
        let mut steps = 0;
        while let Some(p) = cur {
            if p.is_root || steps > super::MAX_DEPTH {
                break;
            }
            if let Some(w) = wanted.get_mut(index_of(p)) {
                *w = true;
            }
            cur = p.parent.as_ref();
            steps += 1;
        }
    }
    let mut order: Vec<usize> = (0..nodes.len()).filter(|&i| wanted[i]).collect();
    if order.is_empty() {
        return Err(err(
            file,
            "expected a skeleton (bones or a skin); the file has none",
        ));
    }
    if order.len() > MAX_JOINTS {
        return Err(err(
            file,
            format!(
                "the skeleton would have {} joints, more than the {MAX_JOINTS}-joint limit",
                order.len()
            ),
        ));
    }
    order.sort_by_key(|&i| (nodes[i].node_depth, i));
    let mut joint_of_node: Vec<Option<usize>> = vec![None; nodes.len()];
    let mut joints = Vec::with_capacity(order.len());
    let mut taken = HashSet::new();
    for &i in &order {
        let node = &nodes[i];
        let name = joint_name(&node.element.name, i, &mut taken);
        let (offset, rest_rotation, scale) = rest_of(&node.local_transform, file, &name)?;
        let parent = node
            .parent
            .as_ref()
            .and_then(|p| joint_of_node.get(index_of(p)).copied().flatten());
        joints.push(Joint {
            name,
            parent,
            offset,
            rest_rotation,
            scale,
            channels: Vec::new(),
            rotation_order: None,
            end_site: false,
        });
        joint_of_node[i] = Some(joints.len() - 1);
    }
    // The animation stack.
    let stacks: Vec<&ufbx::AnimStack> = scene.anim_stacks.iter().map(|s| &**s).collect();
    let sample = |stack: Option<&ufbx::AnimStack>| {
        sample_stack(&scene, &order, &joints, stack, file, bytes.len())
    };
    let (stack, fps, poses) = match animation {
        None if stacks.len() < 2 => {
            let stack = stacks.first().copied();
            let (fps, poses) = sample(stack)?;
            (stack, fps, poses)
        }
        None => {
            let candidates = stacks.iter().enumerate().map(|(i, &st)| {
                let clip = sample(Some(st)).map(|(fps, poses)| Clip {
                    name: String::new(),
                    skeleton: Skeleton {
                        joints: joints.clone(),
                        metres_per_unit: 1.0,
                    },
                    fps,
                    poses,
                    mesh: None,
                });
                (i, clip)
            });
            let (i, clip) = super::first_moving(candidates, &names, |m| notes.push(m))?;
            (Some(stacks[i]), clip.fps, clip.poses)
        }
        Some(a) => {
            let found = names
                .iter()
                .position(|n| n == a)
                .or_else(|| a.parse::<usize>().ok().filter(|&i| i < names.len()));
            let Some(i) = found else {
                return Err(err(
                    file,
                    format!(
                        "no animation stack '{a}'; the file has {}",
                        if names.is_empty() {
                            "none".to_string()
                        } else {
                            names.join(", ")
                        }
                    ),
                ));
            };
            let (fps, poses) = sample(Some(stacks[i]))?;
            (Some(stacks[i]), fps, poses)
        }
    };
    let chosen = stack.and_then(|st| stacks.iter().position(|&x| std::ptr::eq(x, st)));
    let mut skeleton = Skeleton {
        joints,
        metres_per_unit: 1.0,
    };
    assign_channels(&mut skeleton, &poses);
    let mesh = read_mesh(&scene, &joint_of_node, file, &mut notes)?;
    let stem = Path::new(file)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("clip");
    let name = match stack {
        Some(s) if !s.element.name.trim().is_empty() => format!("{stem}:{}", s.element.name),
        _ => stem.to_string(),
    };
    Ok(Imported {
        clip: Clip {
            name,
            skeleton,
            fps,
            poses,
            mesh,
        },
        animations: names,
        animation: chosen,
        notes,
    })
}

/// The poses of `stack` (the scene's rest when `None`), sampled at the scene's rate over
/// the stack's span, and that rate.
fn sample_stack(
    scene: &ufbx::Scene,
    order: &[usize],
    joints: &[Joint],
    stack: Option<&ufbx::AnimStack>,
    file: &str,
    file_bytes: usize,
) -> Result<(f64, Vec<Pose>), ImportError> {
    let nodes: &[ufbx::Ref<ufbx::Node>] = &scene.nodes;
    let fps = scene.settings.frames_per_second;
    let fps = if fps.is_finite() && FPS_RANGE.contains(&fps) {
        fps
    } else if stack.is_none() {
        30.0
    } else {
        return Err(err(
            file,
            format!("the frame rate {fps} is not usable (expected 1 to 1000 frames per second)"),
        ));
    };
    let (anim, begin, frames) = match stack {
        Some(s) => {
            let (b, e) = (s.time_begin, s.time_end);
            if !(b.is_finite() && e.is_finite() && e >= b) {
                return Err(err(
                    file,
                    format!(
                        "animation stack '{}': its time span {b} s to {e} s is not usable",
                        s.element.name
                    ),
                ));
            }
            let span = ((e - b) * fps + 1e-6).floor();
            let limit = MAX_FRAMES.min((MAX_JOINT_FRAMES.max(file_bytes) / joints.len()).max(1));
            if span + 1.0 > limit as f64 {
                return Err(err(
                    file,
                    format!(
                        "animation stack '{}' lasts {:.1} s: {} frames of {} joints is more than the limit of {limit} frames",
                        s.element.name,
                        e - b,
                        span + 1.0,
                        joints.len()
                    ),
                ));
            }
            (&s.anim, b, span as usize + 1)
        }
        None => (&scene.anim, 0.0, 1),
    };
    let mut poses = Vec::with_capacity(frames);
    for k in 0..frames {
        let time = begin + k as f64 / fps;
        let mut pose = Pose {
            translations: Vec::with_capacity(joints.len()),
            rotations: Vec::with_capacity(joints.len()),
        };
        for (&i, joint) in order.iter().zip(joints) {
            let t = nodes[i].evaluate_transform(anim, time);
            let (o, r) = (vec3(t.translation), quat(t.rotation));
            if !(o.is_finite() && r.is_finite()) || r.length() < 1e-6 {
                return Err(err(
                    file,
                    format!(
                        "joint '{}' at {time:.3} s: the animated transform is not finite",
                        joint.name
                    ),
                ));
            }
            pose.translations.push(o);
            pose.rotations.push(r.normalize());
        }
        poses.push(pose);
    }
    Ok((fps, poses))
}

/// Rotation channels (Z X Y, relative to the rest rotation) on every joint that turns in
/// the clip, position channels on every joint that moves; a clip of one frame gets
/// rotation channels on every joint (nothing tells which are fixed).
fn assign_channels(skeleton: &mut Skeleton, poses: &[Pose]) {
    let still = poses.len() < 2;
    for (j, joint) in skeleton.joints.iter_mut().enumerate() {
        let first = &poses[0];
        let moves = poses.iter().any(|p| {
            (p.translations[j] - first.translations[j]).length()
                > 1e-9 * (1.0 + joint.offset.length())
        });
        let turns = poses
            .iter()
            .any(|p| p.rotations[j].dot(first.rotations[j]).abs() < 1.0 - 1e-12);
        if moves {
            joint
                .channels
                .extend([Axis::X, Axis::Y, Axis::Z].map(Channel::Position));
        }
        if turns || still {
            joint
                .channels
                .extend(EulerOrder::ZXY.0.map(Channel::Rotation));
            joint.rotation_order = Some(EulerOrder::ZXY);
        }
    }
}

/// Skin weights are fractions of a vertex's binding, 0 to 1; exporters round, so weights
/// from -WEIGHT_SLACK to 1 + WEIGHT_SLACK are as good as in range.
const WEIGHT_SLACK: f64 = 1e-3;

/// A skinned mesh's clusters: every vertex index one of the mesh's vertices, every bind
/// matrix finite, and the mesh's positions finite (an error otherwise). Weights outside
/// 0 to 1 or not finite are mended, not refused (each vertex's weights are normalised
/// when the mesh is read, a bad one dropped): their count and the worst is returned.
fn check_skin(
    mesh: &ufbx::Mesh,
    skin: &ufbx::SkinDeformer,
    file: &str,
) -> Result<Option<(usize, f64)>, ImportError> {
    let mesh_name = mesh.element.name.to_string();
    let mut mended: Option<(usize, f64)> = None;
    for cluster in skin.clusters.iter() {
        let cluster_name = cluster
            .bone_node
            .as_ref()
            .map(|b| b.element.name.to_string())
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| cluster.element.name.to_string());
        let what = format!("mesh '{mesh_name}', skin cluster of bone '{cluster_name}'");
        for (&vertex, &weight) in cluster.vertices.iter().zip(cluster.weights.iter()) {
            if !weight.is_finite() || !(-WEIGHT_SLACK..=1.0 + WEIGHT_SLACK).contains(&weight) {
                let (count, worst) = mended.unwrap_or((0, weight));
                let worse =
                    !weight.is_finite() || (worst.is_finite() && weight.abs() > worst.abs());
                mended = Some((count + 1, if worse { weight } else { worst }));
            }
            // The skin's vertices: those of the largest mesh it deforms.
            let count = skin.vertices.len().max(mesh.num_vertices);
            if vertex as usize >= count {
                return Err(err(
                    file,
                    format!("{what}: weights vertex {vertex}, but the mesh has {count} vertices"),
                ));
            }
        }
        let m = &cluster.geometry_to_bone;
        let values = [
            m.m00, m.m01, m.m02, m.m03, m.m10, m.m11, m.m12, m.m13, m.m20, m.m21, m.m22, m.m23,
        ];
        if values.iter().any(|v| !v.is_finite()) {
            return Err(err(
                file,
                format!("{what}: its bind matrix has a non-finite value"),
            ));
        }
    }
    if let Some(i) = mesh
        .vertex_position
        .values
        .iter()
        .position(|p| !vec3(*p).is_finite())
    {
        return Err(err(
            file,
            format!("mesh '{mesh_name}': vertex position {i} is not finite"),
        ));
    }
    Ok(mended)
}

/// The skinned meshes whose clusters bind to joints, a vertex per triangle corner, in
/// geometry space with each cluster's geometry-to-bone matrix as its inverse bind
/// matrix. `None` when there is none (or it is too large to keep); an error when a skin
/// is broken (see `check_skin`).
fn read_mesh(
    scene: &ufbx::Scene,
    joint_of_node: &[Option<usize>],
    file: &str,
    notes: &mut Vec<String>,
) -> Result<Option<SkinnedMesh>, ImportError> {
    let mut out = SkinnedMesh::default();
    let mut corners = 0usize;
    for mesh in scene.meshes.iter() {
        let Some(skin) = mesh.skin_deformers.iter().next() else {
            continue;
        };
        if let Some((count, worst)) = check_skin(mesh, skin, file)? {
            notes.push(format!(
                "mesh '{}': {count} skin weights outside 0 to 1 (the worst {worst}) were repaired: each vertex's weights normalised, non-finite or negative ones dropped",
                mesh.element.name
            ));
        }
        let base = out.skin_joints.len();
        let mut slot_ok = Vec::with_capacity(skin.clusters.len());
        for cluster in skin.clusters.iter() {
            let joint = cluster.bone_node.as_ref().and_then(|b| {
                joint_of_node
                    .get(b.element.typed_id as usize)
                    .copied()
                    .flatten()
            });
            slot_ok.push(joint.is_some());
            let m = &cluster.geometry_to_bone;
            let ibm = [
                m.m00, m.m10, m.m20, 0.0, m.m01, m.m11, m.m21, 0.0, m.m02, m.m12, m.m22, 0.0,
                m.m03, m.m13, m.m23, 1.0,
            ]
            .map(|v| v as f32);
            out.skin_joints.push(joint.unwrap_or(0));
            out.inverse_bind_matrices.push(ibm);
        }
        if out.skin_joints.len() > usize::from(u16::MAX) {
            return Ok(None);
        }
        let (positions, normals) = (&mesh.vertex_position, &mesh.vertex_normal);
        if !positions.exists {
            continue;
        }
        let mut prim = MeshPrimitive {
            color: [0.8, 0.8, 0.8, 1.0],
            ..MeshPrimitive::default()
        };
        let mut tri = vec![0u32; 3 * MAX_FACE_CORNERS];
        for face in mesh.faces.iter() {
            let n = face.num_indices as usize;
            if !(3..=MAX_FACE_CORNERS).contains(&n) {
                continue;
            }
            let count = mesh.triangulate_face(&mut tri, *face) as usize;
            corners += 3 * count;
            if corners > MAX_CORNERS {
                return Ok(None);
            }
            for &index in &tri[..(3 * count).min(tri.len())] {
                let index = index as usize;
                let (Some(&pi), Some(&vi)) =
                    (positions.indices.get(index), mesh.vertex_indices.get(index))
                else {
                    continue;
                };
                let Some(p) = positions.values.get(pi as usize) else {
                    continue;
                };
                let normal = normals
                    .indices
                    .get(index)
                    .and_then(|&ni| normals.values.get(ni as usize))
                    .map_or([0.0, 1.0, 0.0], |n| [n.x as f32, n.y as f32, n.z as f32]);
                let (mut js, mut ws) = ([0u16; 4], [0f32; 4]);
                if let Some(sv) = skin.vertices.get(vi as usize) {
                    let start = sv.weight_begin as usize;
                    let end = start.saturating_add(sv.num_weights as usize);
                    let weights = skin.weights.get(start..end).unwrap_or(&[]);
                    for (k, w) in weights.iter().take(4).enumerate() {
                        let c = w.cluster_index as usize;
                        if slot_ok.get(c) == Some(&true) && w.weight.is_finite() && w.weight > 0.0 {
                            js[k] = (base + c) as u16;
                            ws[k] = w.weight as f32;
                        }
                    }
                }
                let total: f32 = ws.iter().sum();
                if total > 0.0 {
                    ws.iter_mut().for_each(|w| *w /= total);
                } else {
                    ws[0] = 1.0;
                    js[0] = base as u16;
                }
                prim.indices.push(prim.positions.len() as u32);
                prim.positions.push([p.x as f32, p.y as f32, p.z as f32]);
                prim.normals.push(normal);
                prim.joints.push(js);
                prim.weights.push(ws);
            }
        }
        if prim.indices.len() >= 3 {
            out.primitives.push(prim);
        }
    }
    Ok((!out.primitives.is_empty()).then_some(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_lose_their_namespace_and_stay_unique() {
        let mut taken = HashSet::new();
        assert_eq!(joint_name("mixamorig:Hips", 0, &mut taken), "Hips");
        assert_eq!(joint_name("other:Hips", 1, &mut taken), "Hips_2");
        assert_eq!(joint_name("", 7, &mut taken), "node7");
    }

    #[test]
    fn garbage_is_an_error_naming_the_file() {
        for bytes in [
            &b""[..],
            b"Kaydara FBX Binary  \0\x1a\0",
            b"; FBX 7.4.0 project file\nObjects: {",
            b"\xff\xfe",
        ] {
            let e = parse(bytes, "bad.fbx", None).unwrap_err().to_string();
            assert!(e.starts_with("bad.fbx: "), "{e}");
        }
    }
}
