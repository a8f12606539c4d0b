//! The node hierarchy: parents (checked for shared children and cycles), node transforms
//! (matrices decomposed into T/R/S) and the skeleton of a set of nodes plus their
//! ancestors, stored parents-first.

use super::Ctx;
use crate::import::{ImportError, MAX_DEPTH, MAX_JOINTS};
use crate::skeleton::Joint;
use glam::{DMat4, DQuat, DVec3, DVec4};
use gltf::json;
use std::collections::HashSet;

/// The parent of every node; refuses a node listed as the child of two nodes or of itself.
pub fn parents(root: &json::Root, ctx: &Ctx) -> Result<Vec<Option<usize>>, ImportError> {
    let n = root.nodes.len();
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for (p, node) in root.nodes.iter().enumerate() {
        for (k, child) in node.children.iter().flatten().enumerate() {
            let c = child.value();
            let path = format!("/nodes/{p}/children/{k}");
            if c >= n {
                return Err(ctx.err(
                    path,
                    format!("node {c} does not exist (the file has {n} nodes)"),
                ));
            }
            if c == p {
                return Err(ctx.err(path, "a node cannot be its own child"));
            }
            if let Some(other) = parent[c] {
                return Err(ctx.err(path, format!("node {c} is already a child of node {other}; a node has at most one parent")));
            }
            parent[c] = Some(p);
        }
    }
    Ok(parent)
}

/// The local rest transform of node `index`: translation, rotation and uniform scale (the
/// mean of the scale components).
pub fn local_transform(
    node: &json::Node,
    index: usize,
    ctx: &Ctx,
) -> Result<(DVec3, DQuat, f64), ImportError> {
    let path = format!("/nodes/{index}");
    let (t, r, s) = match node.matrix {
        Some(m) => {
            let m = DMat4::from_cols_array(&m.map(f64::from));
            if !m.is_finite() || m.row(3) != DVec4::W {
                return Err(ctx.err(
                    format!("{path}/matrix"),
                    "expected a finite affine matrix (last row 0 0 0 1)",
                ));
            }
            if m.determinant().abs() < 1e-12 {
                return Err(ctx.err(
                    format!("{path}/matrix"),
                    "the matrix is singular; expected a rotation, translation and scale",
                ));
            }
            let (s, r, t) = m.to_scale_rotation_translation();
            (t, r, s)
        }
        None => {
            let t = DVec3::from(node.translation.unwrap_or([0.0; 3]).map(f64::from));
            let q = node
                .rotation
                .map_or([0.0, 0.0, 0.0, 1.0], |r| r.0)
                .map(f64::from);
            let s = DVec3::from(node.scale.unwrap_or([1.0; 3]).map(f64::from));
            (t, DQuat::from_array(q), s)
        }
    };
    if !t.is_finite() || !r.is_finite() || !s.is_finite() {
        return Err(ctx.err(path, "the transform has a non-finite value"));
    }
    if r.length() < 1e-6 {
        return Err(ctx.err(
            format!("{path}/rotation"),
            "expected a unit quaternion, found a zero one",
        ));
    }
    if s.min_element() <= 0.0 {
        return Err(ctx.err(
            format!("{path}/scale"),
            format!("expected a positive scale, found {s} (mirrored or collapsed joints are not supported)"),
        ));
    }
    Ok((t, r.normalize(), s.element_sum() / 3.0))
}

/// A skeleton of `seeds` and all their ancestors, parents-first (ascending node index,
/// each node after its ancestors), and for each node its joint index.
pub fn build(
    root: &json::Root,
    parents: &[Option<usize>],
    seeds: &[usize],
    ctx: &Ctx,
) -> Result<(Vec<Joint>, Vec<Option<usize>>), ImportError> {
    let n = root.nodes.len();
    // Number of ancestors of every node known to reach a root; a walk that meets its own
    // chain has found a cycle.
    let mut depth: Vec<Option<usize>> = vec![None; n];
    let mut on_chain = vec![false; n];
    let mut chain = Vec::new();
    for &seed in seeds {
        if seed >= n {
            return Err(ctx.err(
                "/skins",
                format!("joint node {seed} does not exist (the file has {n} nodes)"),
            ));
        }
        let mut cur = Some(seed);
        let base = loop {
            let Some(c) = cur else { break 0 };
            if let Some(d) = depth[c] {
                break d + 1;
            }
            if on_chain[c] {
                return Err(ctx.err(
                    format!("/nodes/{c}"),
                    "the node hierarchy has a cycle through this node",
                ));
            }
            on_chain[c] = true;
            chain.push(c);
            cur = parents[c];
        };
        for (i, c) in chain.drain(..).rev().enumerate() {
            if base + i >= MAX_DEPTH {
                return Err(ctx.err(
                    format!("/nodes/{c}"),
                    format!("the node is nested deeper than {MAX_DEPTH} levels"),
                ));
            }
            depth[c] = Some(base + i);
        }
    }
    let included: Vec<bool> = depth.iter().map(Option::is_some).collect();
    let count = included.iter().filter(|&&b| b).count();
    if count > MAX_JOINTS {
        return Err(ctx.err(
            "/nodes",
            format!(
                "the skeleton would have {count} joints, more than the {MAX_JOINTS}-joint limit"
            ),
        ));
    }
    let order = parents_first(&included, parents);
    let mut joint_of_node: Vec<Option<usize>> = vec![None; n];
    let mut joints = Vec::with_capacity(order.len());
    let mut names = HashSet::new();
    for node_index in order {
        let node = &root.nodes[node_index];
        let (offset, rest_rotation, scale) = local_transform(node, node_index, ctx)?;
        joints.push(Joint {
            name: unique_name(node.name.as_deref(), node_index, &mut names),
            parent: parents[node_index].and_then(|p| joint_of_node[p]),
            offset,
            rest_rotation,
            scale,
            channels: Vec::new(),
            rotation_order: None,
            end_site: false,
        });
        joint_of_node[node_index] = Some(joints.len() - 1);
    }
    Ok((joints, joint_of_node))
}

/// Included nodes in ascending index, each preceded by its not yet emitted ancestors
/// (all of which are included). Chains are acyclic: `build` has walked them.
fn parents_first(included: &[bool], parents: &[Option<usize>]) -> Vec<usize> {
    let mut emitted = vec![false; included.len()];
    let mut order = Vec::new();
    let mut chain = Vec::new();
    for start in (0..included.len()).filter(|&i| included[i]) {
        let mut cur = Some(start);
        while let Some(c) = cur.filter(|&c| !emitted[c]) {
            chain.push(c);
            emitted[c] = true;
            cur = parents[c];
        }
        order.extend(chain.drain(..).rev());
    }
    order
}

/// The node's name, or `node<i>`, made unique among `taken`.
fn unique_name(name: Option<&str>, index: usize, taken: &mut HashSet<String>) -> String {
    let base = match name {
        Some(n) if !n.trim().is_empty() => n.to_string(),
        _ => format!("node{index}"),
    };
    let mut candidate = base.clone();
    let mut k = 1;
    while taken.contains(&candidate) {
        candidate = if k == 1 {
            format!("{base}_{index}")
        } else {
            format!("{base}_{index}_{k}")
        };
        k += 1;
    }
    taken.insert(candidate.clone());
    candidate
}
