//! Structural correspondence, the default mode. The eigenvector modes confuse limbs
//! and sides (ALGORITHM.md §8: 18 % right from one human skeleton to another, 25 % to
//! the dog) because a walk's leading component swings every limb. Here the body parts
//! come first, from topology and rest-pose bone lengths (never from names); the clip's
//! mean pose says which end is forward and breaks ties, so that every take of one rig
//! gets the same parts (a canter's lopsided mean pose must not turn a front leg into the
//! spine, nor a tail into a leg), and the body's own front, not the direction of travel,
//! says which side is left (a backward walk or a lying take keeps its sides):
//!
//! 1. From the body root, follow the *spine*: at each joint, children whose subtrees are
//!    alike (joint counts within one, rest lengths within 20 %) and mirror images in the
//!    rest pose (or sit mirrored left and right of the travel direction in the mean
//!    pose) form a *limb pair*, the closest rest-pose mirrors first (left and right
//!    legs before a front and a hind one), the mean pose's symmetry breaking ties, and
//!    the one on the body's right on side −1 (right of the body's own front: towards the
//!    head end of a flat spine or where the feet point, the clearer of the two, the
//!    way the lowest limbs move while lifted, the travel direction only when nothing
//!    tells); of the remaining (central) children the one leading to more limb
//!    pairs continues the spine, then the one whose far end sits highest in the rest
//!    pose (a head above a tail), then furthest (a head beyond a belly bone), then
//!    the one reaching furthest forward and up in the mean pose, then the largest; the
//!    others are *appendages* (a tail) unless they run along the trunk towards the head
//!    (a quadruped's torso bone beside its spine). Branches shorter than 0.15 h, those
//!    along the trunk, and pairs less than half as long as the longest pair (ears,
//!    eyes), belong to the spine where they attach.
//! 2. Limb pairs are ordered by where they attach along the spine (legs at the hips,
//!    then arms at the chest; a dog's hind legs, then front legs), then from back to
//!    front along the rest-pose spine (a cow's four legs hang from one joint). B's k-th
//!    pair is matched to A's k-th pair, side to side (same sign of lateral position).
//! 3. Each marker gets an arc coordinate along its chain, between mean positions (the
//!    spine is measured piecewise between limb attachments, so necks match necks; arcs
//!    only choose among markers of chains already matched); a B marker takes the
//!    moving A marker of the matched chain nearest in arc coordinate.
//! 4. The score is how alike the two markers move: the cosine similarity of their 3×3
//!    displacement covariances (1 = same directions and proportions). The sign is +1:
//!    both travel frames face +Z, so displacements correspond directly.

use super::{
    gain, marker_energy, moving_markers, Correspondence, CorrespondenceSettings, Match, MotionSide,
};
use crate::character::Character;
use crate::markers::MarkerKind;
use glam::DVec3;
use nalgebra::{DMatrix, Matrix3};

/// Branches shorter than this (in h) are part of the spine (eyes, small fingers).
pub const MIN_LIMB_LENGTH_H: f64 = 0.15;
/// Two branches are alike when their rest lengths differ by at most this share.
pub const PAIR_LENGTH_TOLERANCE: f64 = 0.2;
/// A mirrored pair's asymmetry (lateral offset of its midpoint, fore-aft and height
/// differences) must stay below this share of its lateral separation.
pub const MAX_PAIR_ASYMMETRY: f64 = 1.0;
/// Two subtrees are rest-pose mirror images when reflecting one lands within this
/// share of the branch length of the other.
pub const MAX_MIRROR_ERROR: f64 = 0.15;
/// Weight of the mean-pose asymmetry (capped at 1) against the rest-pose mirror error
/// when ranking candidate pairs: a tie-break (measured on the Quaternius cow: left and
/// right legs mirror to 1e-7, a front and a hind leg to 0.04).
pub const MIRROR_TIE: f64 = 0.01;
/// Central branches whose far ends' rest heights differ by less than this (in h) are
/// ranked by the mean pose instead.
pub const SPINE_HEIGHT_TIE_H: f64 = 0.1;
/// Pairs shorter than this share of the longest pair are part of the spine (ears).
pub const MIN_PAIR_SHARE: f64 = 0.5;

/// Which chain a marker belongs to and where along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Part {
    /// On the spine.
    Spine {
        /// Arc coordinate along the spine.
        s: f64,
    },
    /// `pair` in attachment order; `side` is the sign of the lateral position.
    Limb {
        /// The limb pair's index, in attachment order.
        pair: usize,
        /// −1 or +1: the sign of the limb's lateral position.
        side: i8,
        /// Arc coordinate along the limb.
        s: f64,
    },
    /// On an appendage: a branch off the trunk that is neither a limb nor spine detail
    /// (a tail).
    Appendage {
        /// The appendage's index.
        index: usize,
        /// Arc coordinate along it.
        s: f64,
    },
}

impl Part {
    fn arc(self) -> f64 {
        match self {
            Part::Spine { s } | Part::Limb { s, .. } | Part::Appendage { s, .. } => s,
        }
    }
}

/// A chain of the body, as `BodyStructure` decomposes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Chain {
    /// The spine with the head (and the small branches on it).
    Spine,
    /// One limb of limb pair `pair`; `side` −1 is the body's right.
    Limb {
        /// The pair, in attachment order.
        pair: usize,
        /// −1 right, +1 left.
        side: i8,
    },
    /// A branch off the trunk that is neither limb nor spine (a tail).
    Appendage {
        /// The appendage's index.
        index: usize,
    },
}

impl Chain {
    /// The chain a part lies on.
    pub fn of(part: Part) -> Chain {
        match part {
            Part::Spine { .. } => Chain::Spine,
            Part::Limb { pair, side, .. } => Chain::Limb { pair, side },
            Part::Appendage { index, .. } => Chain::Appendage { index },
        }
    }

    /// The chain as a part at its start (for matching chains in `structural`).
    pub(super) fn part(self) -> Part {
        match self {
            Chain::Spine => Part::Spine { s: 0.0 },
            Chain::Limb { pair, side } => Part::Limb { pair, side, s: 0.0 },
            Chain::Appendage { index } => Part::Appendage { index, s: 0.0 },
        }
    }

    /// `spine`, `limb0.R`, `limb1.L`, `appendage0`.
    pub fn id(self) -> String {
        match self {
            Chain::Spine => "spine".into(),
            Chain::Limb { pair, side } => {
                format!("limb{pair}.{}", if side < 0 { "R" } else { "L" })
            }
            Chain::Appendage { index } => format!("appendage{index}"),
        }
    }

    /// Reads an id as `id` writes it (case-insensitive).
    pub fn parse(s: &str) -> Option<Chain> {
        let s = s.trim().to_ascii_lowercase();
        if s == "spine" {
            return Some(Chain::Spine);
        }
        if let Some(rest) = s.strip_prefix("appendage") {
            return rest.parse().ok().map(|index| Chain::Appendage { index });
        }
        let rest = s.strip_prefix("limb")?;
        let (pair, side) = rest.split_once('.')?;
        let side = match side {
            "r" | "right" => -1,
            "l" | "left" => 1,
            _ => return None,
        };
        pair.parse().ok().map(|pair| Chain::Limb { pair, side })
    }
}

/// The body-part decomposition of one character.
#[derive(Clone, Debug)]
pub struct BodyStructure {
    /// The spine's joints, from the body root up.
    pub spine: Vec<usize>,
    /// (spine index of attachment, [joint on side -1, joint on side +1]).
    pub limb_pairs: Vec<(usize, [usize; 2])>,
    /// Appendages: (spine index of attachment, first joint).
    pub appendages: Vec<(usize, usize)>,
    /// Per marker, its chain and arc coordinate.
    pub marker_parts: Vec<Part>,
    /// Per joint, its chain (`None` outside the body).
    pub joint_parts: Vec<Option<Part>>,
    /// What said which side of the body is left.
    pub side_cue: SideCue,
    /// Per limb pair, how clearly its two limbs sit left and right of the body's front:
    /// the lateral share of the offset between them (1: straight across; near 0: one
    /// in front of the other, so the sides are a guess).
    pub side_margins: Vec<f64>,
}

/// What decided the body's front, and so its left and right.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SideCue {
    /// The spine lies flat: its head end is the front (a quadruped).
    FlatSpine,
    /// Where the lowest pair's distal bones point, across the body (a human's feet).
    Feet,
    /// Where the lowest pair's ends move while they are lifted (a leg swings forward,
    /// and in an in-place loop its stance slides back): legs that end at the knee.
    Swing,
    /// Neither: the direction of travel, which a backward walk would turn around.
    Travel,
}

impl SideCue {
    /// How far the cue is trusted, in [0, 1].
    pub fn strength(self) -> f64 {
        match self {
            SideCue::FlatSpine => 1.0,
            SideCue::Feet => 0.9,
            SideCue::Swing => 0.7,
            SideCue::Travel => 0.4,
        }
    }

    /// The cue in words.
    pub fn describe(self) -> &'static str {
        match self {
            SideCue::FlatSpine => "the flat spine's head end",
            SideCue::Feet => "where the feet point",
            SideCue::Swing => "where the lowest limbs move while lifted",
            SideCue::Travel => "the direction of travel (a weak cue)",
        }
    }
}

struct Tree {
    children: Vec<Vec<usize>>,
    position: Vec<DVec3>,
    size: Vec<usize>,
    /// Longest rest-pose path from each joint down to a leaf, in h.
    reach: Vec<f64>,
    /// Rest-pose length of each joint's bone from its parent, in h.
    length: Vec<f64>,
    /// Each joint's parent (itself for a root).
    parent: Vec<usize>,
    /// Longest path down to a leaf between mean positions, for arc coordinates.
    mean_reach: Vec<f64>,
    /// Highest forward + up coordinate over each subtree.
    front: Vec<f64>,
    /// Rest-pose positions in h, when the rest pose is not degenerate.
    rest: Option<Vec<DVec3>>,
    /// Rest position (mean position without a rest pose) of the end of each subtree's
    /// longest rest path.
    end: Vec<DVec3>,
    /// The joint at the end of each subtree's longest rest path.
    end_joint: Vec<usize>,
    /// Rest position (mean position without a rest pose) of each joint.
    own: Vec<DVec3>,
}

/// Mean travel-frame position (in h) of every joint with a joint or end-site marker.
fn mean_positions(character: &Character, markers: &DMatrix<f64>) -> (Vec<DVec3>, Vec<bool>) {
    let n = character.skeleton.len();
    let mean = markers.column_mean();
    let mut position = vec![DVec3::ZERO; n];
    let mut known = vec![false; n];
    for (i, m) in character.markers.markers.iter().enumerate() {
        if matches!(m.kind, MarkerKind::Joint | MarkerKind::EndSite) {
            position[m.joint] = DVec3::new(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]);
            known[m.joint] = true;
        }
    }
    (position, known)
}

/// Rest-pose joint positions in h (world frame of the rest pose): take-invariant,
/// unlike mean positions (a swinging limb's mean joints sit closer together than its
/// bones). `None` when the rest pose is degenerate (all offsets zero, the clip's
/// translations carrying the shape).
fn rest_positions(character: &Character, mean: &[DVec3], known: &[bool]) -> Option<Vec<DVec3>> {
    let sk = &character.skeleton;
    let world = sk.world_transforms(&sk.rest_pose());
    let h = character.example_scale;
    let bone = |p: &[DVec3], j: usize| sk.joints[j].parent.map_or(0.0, |q| (p[j] - p[q]).length());
    let rest: Vec<DVec3> = world.iter().map(|w| w.position / h).collect();
    let body: Vec<usize> = (0..sk.len())
        .filter(|&j| {
            known[j] && j != character.body_root && sk.is_descendant(j, character.body_root)
        })
        .collect();
    let rest_total: f64 = body.iter().map(|&j| bone(&rest, j)).sum();
    let mean_total: f64 = body.iter().map(|&j| bone(mean, j)).sum();
    (rest_total.is_finite() && rest_total >= 0.1 * mean_total).then_some(rest)
}

fn tree(character: &Character, markers: &DMatrix<f64>) -> Tree {
    let sk = &character.skeleton;
    let n = sk.len();
    let (mut position, known) = mean_positions(character, markers);
    for j in 0..n {
        if !known[j] {
            if let Some(p) = sk.joints[j].parent {
                position[j] = position[p];
            }
        }
    }
    let rest = rest_positions(character, &position, &known);
    let shape = rest.as_ref().unwrap_or(&position);
    let length: Vec<f64> = (0..n)
        .map(|j| {
            sk.joints[j]
                .parent
                .map_or(0.0, |p| (shape[j] - shape[p]).length())
        })
        .collect();
    let in_body = |j: usize| sk.is_descendant(j, character.body_root);
    let mut children = vec![Vec::new(); n];
    for (j, joint) in sk.joints.iter().enumerate() {
        if let Some(p) = joint.parent {
            if in_body(j) && known[j] {
                children[p].push(j);
            }
        }
    }
    let mut size = vec![1usize; n];
    let mut reach = vec![0.0f64; n];
    let mut end: Vec<DVec3> = shape.clone();
    let mut end_joint: Vec<usize> = (0..n).collect();
    let own = shape.clone();
    let mut front: Vec<f64> = position.iter().map(|p| p.y + p.z).collect();
    let mut mean_reach = vec![0.0f64; n];
    let parent: Vec<usize> = (0..n).map(|j| sk.joints[j].parent.unwrap_or(j)).collect();
    for j in (0..n).rev() {
        for &c in &children[j] {
            size[j] += size[c];
            if reach[c] + length[c] > reach[j] {
                reach[j] = reach[c] + length[c];
                end[j] = end[c];
                end_joint[j] = end_joint[c];
            }
            mean_reach[j] = mean_reach[j].max(mean_reach[c] + (position[c] - position[j]).length());
            front[j] = front[j].max(front[c]);
        }
    }
    Tree {
        children,
        position,
        size,
        reach,
        length,
        parent,
        mean_reach,
        front,
        rest,
        end,
        end_joint,
        own,
    }
}

/// Rest length of the branch from `child`'s parent through `child` to its farthest leaf.
fn branch_length(t: &Tree, child: usize) -> f64 {
    t.length[child] + t.reach[child]
}

/// Mean position of a subtree in the mean pose.
fn centroid(t: &Tree, root: usize) -> DVec3 {
    centroid_of(&t.position, t, root)
}

/// How far two subtrees of the same topology are from mirror images in the rest pose:
/// the largest distance, as a share of the branch length, between a joint of one
/// reflected across the plane bisecting their centroids and its counterpart in the
/// other (`None` without a rest pose or with different topologies).
fn rest_mirror_error(t: &Tree, a: usize, b: usize) -> Option<f64> {
    let rest = t.rest.as_ref()?;
    let (ja, jb) = (subtree(t, a), subtree(t, b));
    if ja.len() != jb.len() {
        return None;
    }
    let centroid = |js: &[usize]| js.iter().map(|&j| rest[j]).sum::<DVec3>() / js.len() as f64;
    let (ca, cb) = (centroid(&ja), centroid(&jb));
    let normal = (ca - cb).try_normalize()?;
    let mid = 0.5 * (ca + cb);
    let error = ja
        .iter()
        .zip(&jb)
        .map(|(&x, &y)| {
            let p = rest[x];
            let mirrored = p - 2.0 * (p - mid).dot(normal) * normal;
            (mirrored - rest[y]).length()
        })
        .fold(0.0, f64::max);
    let length = branch_length(t, a).max(branch_length(t, b));
    (length > 1e-12).then(|| error / length)
}

/// Mirrored pairs among the children `kids` of `parent`: alike subtrees (the rest
/// pose and topology decide which can pair) that are mirror images in the rest pose or
/// sit mirrored left and right in the clip's mean pose; the most symmetric in the mean
/// pose first (the motion breaks ties, e.g. among the eight alike legs of a spider, and
/// says which is left).
fn find_pairs(t: &Tree, parent: usize, kids: &[usize]) -> Vec<[usize; 2]> {
    let mut candidates = Vec::new();
    for a in 0..kids.len() {
        for b in a + 1..kids.len() {
            let (ka, kb) = (kids[a], kids[b]);
            let (la, lb) = (branch_length(t, ka), branch_length(t, kb));
            let alike = t.size[ka].abs_diff(t.size[kb]) <= 1
                && (la - lb).abs() <= PAIR_LENGTH_TOLERANCE * la.max(lb);
            let (ca, cb) = (centroid(t, ka), centroid(t, kb));
            let separation = (ca.x - cb.x).abs();
            let asymmetry = (ca.x + cb.x - 2.0 * t.position[parent].x).abs()
                + (ca.y - cb.y).abs()
                + (ca.z - cb.z).abs();
            if !alike || separation <= 1e-9 {
                continue;
            }
            let cost = asymmetry / separation;
            let mirror = rest_mirror_error(t, ka, kb).filter(|&e| e <= MAX_MIRROR_ERROR);
            if cost < MAX_PAIR_ASYMMETRY || mirror.is_some() {
                let pair = if ca.x < cb.x { [ka, kb] } else { [kb, ka] };
                // The rest pose ranks first: left and right limbs are exact mirrors, a
                // front and a hind leg only nearly; the mean pose breaks the ties (a
                // star's legs) and ranks pairs without a rest pose.
                let rank = mirror.unwrap_or(MAX_MIRROR_ERROR) + MIRROR_TIE * cost.min(1.0);
                candidates.push((rank, pair));
            }
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut used: Vec<usize> = Vec::new();
    let mut pairs = Vec::new();
    for (_, pair) in candidates {
        if !used.contains(&pair[0]) && !used.contains(&pair[1]) {
            used.extend(pair);
            pairs.push(pair);
        }
    }
    pairs
}

/// Limb pairs anywhere below each joint (for choosing the spine's continuation).
fn pairs_below(t: &Tree, n: usize) -> Vec<usize> {
    let mut below = vec![0usize; n];
    for j in (0..n).rev() {
        below[j] += find_pairs(t, j, &t.children[j]).len();
        for &c in &t.children[j] {
            below[j] += below[c];
        }
    }
    below
}

fn subtree(t: &Tree, root: usize) -> Vec<usize> {
    let mut out = vec![root];
    let mut k = 0;
    while k < out.len() {
        out.extend(t.children[out[k]].iter().copied());
        k += 1;
    }
    out
}

/// Arc coordinate of every joint of the branch starting at `first`, in [0, 1], along
/// mean positions (measured: rest-pose arcs pick other A markers along the same chains
/// and raised the ground-truth transfer error from 0.0332 to 0.0350 h).
fn branch_arcs(
    t: &Tree,
    first: usize,
    arcs: &mut [Option<f64>],
    make: impl Fn(f64) -> Part,
    parts: &mut [Option<Part>],
) {
    let bone = |j: usize| (t.position[j] - t.position[t.parent[j]]).length();
    let total = bone(first) + t.mean_reach[first];
    let mut stack = vec![(first, bone(first))];
    while let Some((j, d)) = stack.pop() {
        let s = if total > 1e-12 {
            (d / total).min(1.0)
        } else {
            1.0
        };
        arcs[j] = Some(s);
        parts[j] = Some(make(s));
        for &c in &t.children[j] {
            stack.push((c, d + bone(c)));
        }
    }
}

/// Which central child of `cur` continues the spine: the one leading to more limb
/// pairs; among those, of the ones whose far ends sit highest in the rest pose (within
/// `SPINE_HEIGHT_TIE_H`: a head above a tail), the one whose far end lies furthest from
/// `cur` (a head beyond a belly bone); then the one reaching furthest forward and up in
/// the mean pose; then the largest.
fn spine_continuation(t: &Tree, cur: usize, central: &[usize], below: &[usize]) -> Option<usize> {
    let most = central.iter().map(|&c| below[c]).max()?;
    let leading: Vec<usize> = central
        .iter()
        .copied()
        .filter(|&c| below[c] == most)
        .collect();
    let highest = leading
        .iter()
        .map(|&c| t.end[c].y)
        .fold(f64::NEG_INFINITY, f64::max);
    let distance = |c: usize| (t.end[c] - t.own[cur]).length();
    leading
        .into_iter()
        .filter(|&c| t.end[c].y >= highest - SPINE_HEIGHT_TIE_H)
        .max_by(|&a, &b| {
            distance(a)
                .total_cmp(&distance(b))
                .then(t.front[a].total_cmp(&t.front[b]))
                .then(t.size[a].cmp(&t.size[b]))
        })
}

impl BodyStructure {
    /// The structure of `character` from its markers over its example (travel frame / h).
    pub fn new(character: &Character, markers: &DMatrix<f64>) -> BodyStructure {
        let t = tree(character, markers);
        let n = character.skeleton.len();
        let below = pairs_below(&t, n);
        let mut spine = vec![character.body_root];
        let mut pairs: Vec<(usize, [usize; 2])> = Vec::new();
        let mut branches: Vec<(usize, usize)> = Vec::new();
        let mut small: Vec<(usize, usize)> = Vec::new();
        loop {
            let cur = *spine.last().unwrap();
            let idx = spine.len() - 1;
            let kids = &t.children[cur];
            let found = find_pairs(&t, cur, kids);
            for p in &found {
                if branch_length(&t, p[0]).max(branch_length(&t, p[1])) >= MIN_LIMB_LENGTH_H {
                    pairs.push((idx, *p));
                } else {
                    small.extend(p.iter().map(|&c| (c, idx)));
                }
            }
            let central: Vec<usize> = kids
                .iter()
                .copied()
                .filter(|c| !found.iter().any(|p| p.contains(c)))
                .collect();
            let next = spine_continuation(&t, cur, &central, &below);
            for &c in central.iter().filter(|&&c| Some(c) != next) {
                if branch_length(&t, c) >= MIN_LIMB_LENGTH_H {
                    branches.push((idx, c));
                } else {
                    small.push((c, idx));
                }
            }
            match next {
                Some(c) => spine.push(c),
                None => break,
            }
        }
        // Pairs much shorter than the longest (ears beside the head) are spine detail.
        let longest = pairs
            .iter()
            .map(|(_, p)| pair_length(&t, *p))
            .fold(0.0, f64::max);
        let (major, minor): (Vec<_>, Vec<_>) = pairs
            .into_iter()
            .partition(|(_, p)| pair_length(&t, *p) >= MIN_PAIR_SHARE * longest);
        let mut pairs = major;
        for (idx, p) in minor {
            small.extend(p.iter().map(|&c| (c, idx)));
        }
        // Central branches running along the trunk towards the head are spine detail; the
        // others (tails) are appendages.
        let head_end = *spine.last().unwrap();
        let (trunk, appendages): (Vec<_>, Vec<_>) = branches
            .into_iter()
            .partition(|&(_, c)| along_trunk(&t, c, head_end));
        small.extend(trunk.into_iter().map(|(idx, c)| (c, idx)));
        let swing = |joints: [usize; 2]| swing_forward(character, markers, joints);
        let (side_cue, side_margins) = orient_sides(&t, &spine, &mut pairs, &swing);
        let head = spine_direction(&t, &spine);
        pairs.sort_by(|a, b| {
            let (fa, fb) = (
                forward(&t, spine[a.0], a.1, head),
                forward(&t, spine[b.0], b.1, head),
            );
            a.0.cmp(&b.0).then(fa.total_cmp(&fb))
        });
        let mut parts: Vec<Option<Part>> = vec![None; n];
        let mut arcs: Vec<Option<f64>> = vec![None; n];
        let spine_s = spine_arcs(&t, &spine, &pairs);
        for (k, &j) in spine.iter().enumerate() {
            parts[j] = Some(Part::Spine { s: spine_s[k] });
            arcs[j] = Some(spine_s[k]);
        }
        for (pair, (_, joints)) in pairs.iter().enumerate() {
            for (side_k, &first) in joints.iter().enumerate() {
                let side = if side_k == 0 { -1 } else { 1 };
                branch_arcs(
                    &t,
                    first,
                    &mut arcs,
                    |s| Part::Limb { pair, side, s },
                    &mut parts,
                );
            }
        }
        for (index, &(_, first)) in appendages.iter().enumerate() {
            branch_arcs(
                &t,
                first,
                &mut arcs,
                |s| Part::Appendage { index, s },
                &mut parts,
            );
        }
        for &(first, idx) in &small {
            for j in subtree(&t, first) {
                parts[j] = Some(Part::Spine { s: spine_s[idx] });
            }
        }
        let marker_parts = marker_parts(character, &parts);
        // The margins follow the pairs' final order.
        let side_margins = pairs
            .iter()
            .map(|(_, p)| {
                side_margins
                    .iter()
                    .find(|(q, _)| q == p || [q[1], q[0]] == *p)
                    .map_or(0.0, |m| m.1)
            })
            .collect();
        BodyStructure {
            spine,
            limb_pairs: pairs,
            appendages,
            marker_parts,
            joint_parts: parts,
            side_cue,
            side_margins,
        }
    }
}

/// Whether the central branch starting at `first` runs along the trunk: its far end lies
/// nearer the spine's head end `head` than its first joint does, in the rest pose (when
/// there is one) and in the mean pose alike. Such a branch lies inside the body beside the
/// spine (the Quaternius cow's and rat's `Hips`–`Torso` chains, which run from the rump
/// forward): its markers belong to the spine where it attaches, so that they move with the
/// matched spine rather than not at all. A tail runs away from the head and stays an
/// appendage; both poses must agree because a BVH rest pose need not be a body pose (the
/// MANN dog's rest points its tail and legs forward).
fn along_trunk(t: &Tree, first: usize, head: usize) -> bool {
    let end = t.end_joint[first];
    let towards = |p: &[DVec3]| (p[end] - p[head]).length() < (p[first] - p[head]).length();
    towards(&t.position) && t.rest.as_ref().is_none_or(|rest| towards(rest))
}

/// A direction says where the body's front is when at least this share of it is
/// horizontal (across the body, for the feet).
pub const FRONT_CUE_SHARE: f64 = 0.5;

/// The body's own forward direction in the mean pose's frame (horizontal, unit), from the
/// body rather than from where the take travels, so that a backward walk or a lying take
/// keeps its sides: towards the spine's head end when the spine lies flat (a quadruped),
/// or where the distal bones of the lowest limb pair point, across the body (a human's
/// feet), whichever of the two is the more horizontal when both tell; else where the
/// lowest pair's ends move while lifted (legs that end at the knee swing it forward);
/// the travel direction (+Z) only when nothing tells (no steps).
fn body_forward(
    t: &Tree,
    spine: &[usize],
    pairs: &[(usize, [usize; 2])],
    swing: &dyn Fn([usize; 2]) -> Option<DVec3>,
) -> (DVec3, SideCue) {
    let horizontal = |v: DVec3| DVec3::new(v.x, 0.0, v.z);
    let to_head = t.position[*spine.last().unwrap()] - t.position[spine[0]];
    // Each cue with its strength, the horizontal share of its direction: a cue that
    // barely passes must not outvote a clear one (a robot whose short spine leans 30°
    // has feet that point plainly forward), or a take one frame shorter turns sides.
    let spine_cue = horizontal(to_head)
        .try_normalize()
        .map(|f| (f, horizontal(to_head).length() / to_head.length()))
        .filter(|&(_, share)| share >= FRONT_CUE_SHARE);
    let height = |p: &[usize; 2]| t.position[t.end_joint[p[0]]].y + t.position[t.end_joint[p[1]]].y;
    let lowest = pairs
        .iter()
        .map(|(_, p)| p)
        .min_by(|a, b| height(a).total_cmp(&height(b)));
    let lowest_ends = lowest.map(|p| [t.end_joint[p[0]], t.end_joint[p[1]]]);
    let feet_cue = lowest.and_then(|&pair| {
        let across = horizontal(centroid(t, pair[0]) - centroid(t, pair[1])).try_normalize();
        let mut sum = DVec3::ZERO;
        let mut total = 0.0;
        for first in pair {
            // The last bone of non-zero length (end sites may sit on their joint).
            let mut j = t.end_joint[first];
            while j != first && (t.position[j] - t.position[t.parent[j]]).length() < 1e-6 {
                j = t.parent[j];
            }
            let bone = t.position[j] - t.position[t.parent[j]];
            let flat = horizontal(bone);
            sum += across.map_or(flat, |a| flat - flat.dot(a) * a);
            total += bone.length();
        }
        let share = if total > 0.0 {
            sum.length() / total
        } else {
            0.0
        };
        sum.try_normalize()
            .map(|f| (f, share))
            .filter(|&(_, share)| share >= FRONT_CUE_SHARE)
    });
    match (spine_cue, feet_cue) {
        (Some((f, s)), Some((_, r))) if s >= r => (f, SideCue::FlatSpine),
        (_, Some((f, _))) => (f, SideCue::Feet),
        (Some((f, _)), None) => (f, SideCue::FlatSpine),
        (None, None) => match lowest_ends.and_then(swing) {
            Some(f) => (f, SideCue::Swing),
            None => (DVec3::Z, SideCue::Travel),
        },
    }
}

/// The swing cue needs at least this correlation between the lowest limbs' ends' height
/// and their horizontal velocity.
pub const SWING_CUE_CORRELATION: f64 = 0.2;

/// Where the ends `joints` of the lowest limb pair move while they are high, in the
/// travel frame (horizontal, unit): a walking leg lifts as it swings forward and is
/// low while it stays back, also in place. `None` when the two do not go together
/// (correlation below `SWING_CUE_CORRELATION`: no steps in the take) or a joint has no
/// marker.
fn swing_forward(
    character: &Character,
    markers: &DMatrix<f64>,
    joints: [usize; 2],
) -> Option<DVec3> {
    let k = markers.ncols();
    if k < 3 {
        return None;
    }
    let (mut c, mut yy, mut vv) = (DVec3::ZERO, 0.0, 0.0);
    for joint in joints {
        // The limb's tip below its last joint when it has one (a foot on an IK
        // control), else the joint.
        let on = |tip: bool| {
            character.markers.markers.iter().position(|m| {
                m.joint == joint
                    && if tip {
                        m.kind == MarkerKind::Tip
                    } else {
                        matches!(m.kind, MarkerKind::Joint | MarkerKind::EndSite)
                    }
            })
        };
        let i = on(true).or_else(|| on(false))?;
        let at = |t: usize| {
            DVec3::new(
                markers[(3 * i, t)],
                markers[(3 * i + 1, t)],
                markers[(3 * i + 2, t)],
            )
        };
        let mean_y = (0..k).map(|t| at(t).y).sum::<f64>() / k as f64;
        for t in 1..k - 1 {
            let v = at(t + 1) - at(t - 1);
            let v = DVec3::new(v.x, 0.0, v.z);
            let y = at(t).y - mean_y;
            c += y * v;
            yy += y * y;
            vv += v.length_squared();
        }
    }
    let correlation = c.length() / (yy * vv).sqrt().max(1e-300);
    (correlation >= SWING_CUE_CORRELATION)
        .then(|| c.try_normalize())
        .flatten()
}

/// Puts each limb pair's member on the body's right (side −1) first: left is up × forward
/// of the body's own forward (`body_forward`), so that sides do not depend on the direction
/// of travel. With forward = +Z this is the smaller x first, as `find_pairs` orders them.
/// Per limb pair (its joints), the lateral share of the offset between its limbs.
type SideMargins = Vec<([usize; 2], f64)>;

/// Returns the cue that decided the front and, per pair, the lateral share of the offset
/// between its limbs' centroids.
fn orient_sides(
    t: &Tree,
    spine: &[usize],
    pairs: &mut [(usize, [usize; 2])],
    swing: &dyn Fn([usize; 2]) -> Option<DVec3>,
) -> (SideCue, SideMargins) {
    let (f, cue) = body_forward(t, spine, pairs, swing);
    let left = DVec3::Y.cross(f);
    let mut margins = Vec::with_capacity(pairs.len());
    for (_, p) in pairs.iter_mut() {
        if centroid(t, p[0]).dot(left) > centroid(t, p[1]).dot(left) {
            p.swap(0, 1);
        }
        let offset = centroid(t, p[1]) - centroid(t, p[0]);
        let flat = DVec3::new(offset.x, 0.0, offset.z).length();
        let margin = if flat > 1e-12 {
            offset.dot(left).abs() / flat
        } else {
            0.0
        };
        margins.push((*p, margin));
    }
    (cue, margins)
}

/// The rest-pose direction from the body root to the spine's end (towards the head),
/// when the spine has more than its root.
fn spine_direction(t: &Tree, spine: &[usize]) -> Option<DVec3> {
    let (&first, &last) = (spine.first()?, spine.last()?);
    (first != last)
        .then(|| (t.own[last] - t.own[first]).try_normalize())
        .flatten()
}

/// How far forward a pair attached at `attach` sits: along the rest-pose direction of
/// the spine towards the head (pairs attached at one joint, like a cow's four legs,
/// keep their order whatever the take), else along the travel direction of the mean
/// pose.
fn forward(t: &Tree, attach: usize, pair: [usize; 2], head: Option<DVec3>) -> f64 {
    match head {
        Some(direction) => {
            let centre = 0.5 * (centroid_of(&t.own, t, pair[0]) + centroid_of(&t.own, t, pair[1]));
            (centre - t.own[attach]).dot(direction)
        }
        None => 0.5 * (t.position[pair[0]].z + t.position[pair[1]].z),
    }
}

fn centroid_of(positions: &[DVec3], t: &Tree, root: usize) -> DVec3 {
    let joints = subtree(t, root);
    joints.iter().map(|&j| positions[j]).sum::<DVec3>() / joints.len() as f64
}

fn pair_length(t: &Tree, pair: [usize; 2]) -> f64 {
    branch_length(t, pair[0]).max(branch_length(t, pair[1]))
}

/// Spine arc coordinates, piecewise linear between limb attachments, in [0, 1].
fn spine_arcs(t: &Tree, spine: &[usize], pairs: &[(usize, [usize; 2])]) -> Vec<f64> {
    let mut cumulative = vec![0.0];
    for w in spine.windows(2) {
        let d = (t.position[w[1]] - t.position[w[0]]).length();
        cumulative.push(cumulative.last().unwrap() + d);
    }
    let last = spine.len() - 1;
    let mut anchors: Vec<usize> = vec![0];
    anchors.extend(pairs.iter().map(|p| p.0).filter(|&i| i > 0 && i < last));
    anchors.push(last);
    anchors.dedup();
    let segments = (anchors.len() - 1).max(1) as f64;
    (0..spine.len())
        .map(|k| {
            let seg = anchors
                .windows(2)
                .position(|w| k >= w[0] && k <= w[1])
                .unwrap_or(0);
            if anchors.len() < 2 {
                return 0.0;
            }
            let (a, b) = (anchors[seg], anchors[seg + 1]);
            let len = cumulative[b] - cumulative[a];
            let frac = if len > 1e-12 {
                (cumulative[k] - cumulative[a]) / len
            } else {
                0.0
            };
            (seg as f64 + frac) / segments
        })
        .collect()
}

fn marker_parts(character: &Character, parts: &[Option<Part>]) -> Vec<Part> {
    let fallback = Part::Spine { s: 0.0 };
    character
        .markers
        .markers
        .iter()
        .map(|m| match m.kind {
            MarkerKind::Joint | MarkerKind::EndSite | MarkerKind::Tip => {
                parts[m.joint].unwrap_or(fallback)
            }
            MarkerKind::Midpoint { child } => {
                let c = parts[child].unwrap_or(fallback);
                let p = parts[m.joint].unwrap_or(fallback);
                let same_chain = std::mem::discriminant(&c) == std::mem::discriminant(&p) && !matches!(c, Part::Limb { .. })
                    || matches!((c, p), (Part::Limb { pair: a, side: x, .. }, Part::Limb { pair: b, side: y, .. }) if a == b && x == y);
                let s = if same_chain { 0.5 * (c.arc() + p.arc()) } else { 0.5 * c.arc() };
                with_arc(c, s)
            }
        })
        .collect()
}

fn with_arc(p: Part, s: f64) -> Part {
    match p {
        Part::Spine { .. } => Part::Spine { s },
        Part::Limb { pair, side, .. } => Part::Limb { pair, side, s },
        Part::Appendage { index, .. } => Part::Appendage { index, s },
    }
}

/// The A chain that B's chain corresponds to, if any (the automatic map).
pub(super) fn counterpart(
    b: Part,
    a_pairs: usize,
    b_pairs: usize,
    a_appendages: usize,
) -> Option<Part> {
    match b {
        Part::Spine { .. } => Some(Part::Spine { s: 0.0 }),
        Part::Limb { pair, side, .. } => {
            if a_pairs == 0 {
                return None;
            }
            let mapped = if b_pairs <= 1 || a_pairs == b_pairs {
                pair.min(a_pairs - 1)
            } else {
                ((pair as f64) * (a_pairs - 1) as f64 / (b_pairs - 1) as f64).round() as usize
            };
            Some(Part::Limb {
                pair: mapped,
                side,
                s: 0.0,
            })
        }
        Part::Appendage { index, .. } => {
            (index < a_appendages).then_some(Part::Appendage { index, s: 0.0 })
        }
    }
}

fn same_chain(a: Part, b: Part) -> bool {
    match (a, b) {
        (Part::Spine { .. }, Part::Spine { .. }) => true,
        (
            Part::Limb {
                pair: p, side: s, ..
            },
            Part::Limb {
                pair: q, side: t, ..
            },
        ) => p == q && s == t,
        (Part::Appendage { index: i, .. }, Part::Appendage { index: j, .. }) => i == j,
        _ => false,
    }
}

fn covariance(centred: &DMatrix<f64>, marker: usize) -> Matrix3<f64> {
    let rows = centred.rows(3 * marker, 3);
    let c = rows * rows.transpose();
    Matrix3::from_fn(|r, k| c[(r, k)])
}

/// Cosine similarity of two displacement covariances, in [0, 1].
pub fn direction_similarity(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let (na, nb) = (a.norm(), b.norm());
    if na < 1e-300 || nb < 1e-300 {
        return 0.0;
    }
    (a.component_mul(b).sum() / (na * nb)).clamp(0.0, 1.0)
}

/// Structural mode (see the module documentation); `overrides` are the hand-made part
/// map, resolved (`parts::resolve`): B's chain → A's chain or none.
pub fn structural(
    a: &MotionSide,
    b: &MotionSide,
    settings: &CorrespondenceSettings,
    overrides: &[(Chain, Option<Chain>)],
) -> Correspondence {
    let sa = BodyStructure::new(a.character, a.markers);
    let sb = BodyStructure::new(b.character, b.markers);
    let (ca, cb) = (a.centred(), b.centred());
    let (ea, eb) = (marker_energy(&ca), marker_energy(&cb));
    let (ma, mb) = (
        moving_markers(&ea, settings.min_energy_fraction),
        moving_markers(&eb, settings.min_energy_fraction),
    );
    let mut matches = Vec::new();
    for i in (0..eb.len()).filter(|&i| mb[i]) {
        let part_b = sb.marker_parts[i];
        let chain_b = Chain::of(part_b);
        let target_chain = match overrides.iter().find(|(t, _)| *t == chain_b) {
            Some((_, source)) => source.map(|c| c.part()),
            None => counterpart(
                part_b,
                sa.limb_pairs.len(),
                sb.limb_pairs.len(),
                sa.appendages.len(),
            ),
        };
        let Some(target_chain) = target_chain else {
            continue;
        };
        let cov_b = covariance(&cb, i);
        let best = (0..ea.len())
            .filter(|&j| ma[j] && same_chain(sa.marker_parts[j], target_chain))
            .map(|j| {
                let similarity = direction_similarity(&covariance(&ca, j), &cov_b);
                let distance = (sa.marker_parts[j].arc() - part_b.arc()).abs();
                (j, distance - 1e-3 * similarity, similarity)
            })
            .min_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((j, _, similarity)) = best {
            matches.push(Match {
                target_marker: i,
                source_marker: j,
                score: similarity,
                sign: 1.0,
                gain: gain(eb[i], ea[j]),
                manual: false,
            });
        }
    }
    Correspondence { matches }
}
