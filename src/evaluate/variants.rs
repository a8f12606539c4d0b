//! Variants of a rig that a tool could have written for the same character and motion:
//! joints renamed, an extra root, IK controls added, bone rolls and the rest pose
//! changed, other units and up axis, a loop cut from a take and a take made of loops.
//! Every variant but the two timing ones keeps each joint's world motion, so the body
//! parts, the sides and B' must not change (issue 20 §8; `tests/invariance.rs`).
//! Deterministic: the same base, kind and seed give the same variant.

use glam::{DMat4, DQuat, DVec3};
use motion_engine::character::Character;
use motion_engine::clip::Clip;
use motion_engine::locomotion::gait;
use motion_engine::skeleton::{Channel, Joint, Pose};

/// What a variant changes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VariantKind {
    /// Every joint renamed to a random word of letters and digits.
    RandomNames,
    /// Every joint renamed to a UUID.
    UuidNames,
    /// Every joint renamed in Japanese and Cyrillic words with no side in Latin letters.
    NonEnglishNames,
    /// A static armature root above the old roots, turned and moved.
    ArmatureRoot,
    /// An armature root with an IK target following each foot and a pole target per leg
    /// (control bones outside the deforming chain, as game rigs have).
    IkControls,
    /// Every joint's frame turned about its bone (bone roll), the motion unchanged.
    BoneRolls,
    /// The limbs' rest rotations lowered or raised by 40° (A-pose against T-pose), the
    /// motion unchanged.
    RestPose,
    /// Lengths in centimetres (×100, 0.01 m per unit).
    Centimetres,
    /// A Z-up body in centimetres under a root that turns it Y-up and scales it to
    /// metres (a Blender or Maya FBX armature).
    ZUpCentimetres,
    /// One cycle cut from the take (timing changes: a game loop).
    LoopCut,
    /// A loop played three times in a row (timing changes: a long take).
    RepeatedLoops,
}

impl VariantKind {
    /// Every kind, in table order.
    pub const ALL: [VariantKind; 11] = [
        VariantKind::RandomNames,
        VariantKind::UuidNames,
        VariantKind::NonEnglishNames,
        VariantKind::ArmatureRoot,
        VariantKind::IkControls,
        VariantKind::BoneRolls,
        VariantKind::RestPose,
        VariantKind::Centimetres,
        VariantKind::ZUpCentimetres,
        VariantKind::LoopCut,
        VariantKind::RepeatedLoops,
    ];

    /// The kinds that keep every joint's world motion frame by frame.
    pub fn keeps_motion(self) -> bool {
        !matches!(self, VariantKind::LoopCut | VariantKind::RepeatedLoops)
    }

    pub fn name(self) -> &'static str {
        match self {
            VariantKind::RandomNames => "random names",
            VariantKind::UuidNames => "UUID names",
            VariantKind::NonEnglishNames => "non-English names",
            VariantKind::ArmatureRoot => "armature root",
            VariantKind::IkControls => "IK controls",
            VariantKind::BoneRolls => "bone rolls",
            VariantKind::RestPose => "rest pose A/T",
            VariantKind::Centimetres => "centimetres",
            VariantKind::ZUpCentimetres => "Z-up centimetres",
            VariantKind::LoopCut => "loop cut from the take",
            VariantKind::RepeatedLoops => "loop repeated 3x",
        }
    }
}

/// A variant of a base clip.
#[derive(Clone, Debug)]
pub struct Variant {
    pub kind: VariantKind,
    pub clip: Clip,
    /// The variant's index of each of the base's joints.
    pub joint_of: Vec<usize>,
}

/// A small deterministic generator (xorshift64*).
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [−1, 1).
    fn signed(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// The variant `kind` of `base`; `None` when the base does not allow it (a loop cut
/// from a clip with no stride period, a repeat of a clip that is not a loop).
pub fn variant(base: &Clip, kind: VariantKind, seed: u64) -> Option<Variant> {
    let mut rng = Rng::new(seed);
    let identity: Vec<usize> = (0..base.skeleton.len()).collect();
    let clip = match kind {
        VariantKind::RandomNames => renamed(base, |_, _| random_word(&mut rng)),
        VariantKind::UuidNames => renamed(base, |_, _| uuid(&mut rng)),
        VariantKind::NonEnglishNames => renamed(base, |i, _| non_english(i, &mut rng)),
        VariantKind::ArmatureRoot => {
            let turn = DQuat::from_rotation_y(1.1 + 0.3 * rng.signed());
            let shift = DVec3::new(0.7, 0.0, -1.3) * body_size(base);
            let v = under_root(base, "Armature", turn, shift, 1.0, 1.0);
            return Some(Variant {
                kind,
                clip: v,
                joint_of: identity.iter().map(|j| j + 1).collect(),
            });
        }
        VariantKind::IkControls => {
            let v = under_root(base, "Root", DQuat::IDENTITY, DVec3::ZERO, 1.0, 1.0);
            let v = with_ik_controls(&v);
            return Some(Variant {
                kind,
                clip: v,
                joint_of: identity.iter().map(|j| j + 1).collect(),
            });
        }
        VariantKind::BoneRolls => rolled(base, &mut rng),
        VariantKind::RestPose => rest_pose_changed(base),
        VariantKind::Centimetres => scaled(base, 100.0),
        VariantKind::ZUpCentimetres => {
            // Z up: a body point p (Y up) is stored as Q p with Q taking +Y to +Z; the
            // root turns it back (Q⁻¹) and scales centimetres to the base's units.
            let q = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
            let v = under_root(base, "Armature", q.inverse(), DVec3::ZERO, 0.01, 100.0);
            return Some(Variant {
                kind,
                clip: v,
                joint_of: identity.iter().map(|j| j + 1).collect(),
            });
        }
        VariantKind::LoopCut => loop_cut(base)?,
        VariantKind::RepeatedLoops => repeated(base, 3)?,
    };
    Some(Variant {
        kind,
        clip,
        joint_of: identity,
    })
}

/// Every variant of `base` that it allows.
pub fn variants(base: &Clip, seed: u64) -> Vec<Variant> {
    VariantKind::ALL
        .iter()
        .enumerate()
        .filter_map(|(k, &kind)| variant(base, kind, seed.wrapping_add(k as u64)))
        .collect()
}

fn renamed(base: &Clip, mut name: impl FnMut(usize, &Joint) -> String) -> Clip {
    let mut clip = base.clone();
    let mut used = std::collections::HashSet::new();
    for (i, j) in clip.skeleton.joints.iter_mut().enumerate() {
        let mut n = name(i, j);
        while !used.insert(n.clone()) {
            n.push('_');
        }
        j.name = n;
    }
    clip.name = format!("{} ({})", base.name, "renamed");
    clip
}

fn random_word(rng: &mut Rng) -> String {
    const LETTERS: &[u8] = b"abcdefghijklmnopqrstuvwxyz0123456789";
    let n = 4 + (rng.next() % 8) as usize;
    (0..n)
        .map(|_| LETTERS[(rng.next() % LETTERS.len() as u64) as usize] as char)
        .collect()
}

fn uuid(rng: &mut Rng) -> String {
    let (a, b) = (rng.next(), rng.next());
    format!(
        "{:08x}-{:04x}-4{:03x}-{:04x}-{:012x}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xfff,
        0x8000 | (b >> 48) & 0x3fff,
        b & 0xffff_ffff_ffff
    )
}

fn non_english(i: usize, rng: &mut Rng) -> String {
    const WORDS: [&str; 8] = [
        "骨",
        "関節",
        "кость",
        "сустав",
        "ボーン",
        "節点",
        "звено",
        "枝",
    ];
    format!("{}{}", WORDS[(rng.next() % WORDS.len() as u64) as usize], i)
}

/// The base's height span in its own units (a length for offsets).
fn body_size(base: &Clip) -> f64 {
    let world = base.skeleton.world_transforms(&base.poses[0]);
    let (lo, hi) = world.iter().fold((f64::MAX, f64::MIN), |(lo, hi), w| {
        (lo.min(w.position.y), hi.max(w.position.y))
    });
    (hi - lo).max(1e-9)
}

/// The base under a new static root `name` with rotation `turn`, translation `shift`
/// and scale `scale`; every length below it is multiplied by `units` (so a root scale of
/// 1/units keeps the world). The old roots' placement is undone against the new root,
/// so every joint keeps its world motion.
fn under_root(base: &Clip, name: &str, turn: DQuat, shift: DVec3, scale: f64, units: f64) -> Clip {
    let mut clip = base.clone();
    let root = Joint {
        name: unique_name(base, name),
        parent: None,
        offset: shift,
        rest_rotation: turn,
        scale,
        channels: Vec::new(),
        rotation_order: None,
        end_site: false,
    };
    let inverse = turn.inverse();
    let into_root = |p: DVec3| inverse * (p - shift) / scale;
    for j in &mut clip.skeleton.joints {
        j.parent = Some(j.parent.map_or(0, |p| p + 1));
        j.offset *= units;
    }
    let old_roots: Vec<usize> = (0..base.skeleton.len())
        .filter(|&j| base.skeleton.joints[j].parent.is_none())
        .collect();
    for &r in &old_roots {
        let j = &mut clip.skeleton.joints[r];
        j.offset = into_root(base.skeleton.joints[r].offset);
        j.rest_rotation = inverse * j.rest_rotation;
    }
    for pose in &mut clip.poses {
        for (j, t) in pose.translations.iter_mut().enumerate() {
            *t = if old_roots.contains(&j) {
                into_root(*t)
            } else {
                *t * units
            };
        }
        for &r in &old_roots {
            pose.rotations[r] = inverse * pose.rotations[r];
        }
        pose.translations.insert(0, shift);
        pose.rotations.insert(0, turn);
    }
    clip.skeleton.joints.insert(0, root);
    if let Some(mesh) = &mut clip.mesh {
        for j in &mut mesh.skin_joints {
            *j += 1;
        }
        // The joints' world matrices gain the root's scale: the bind matrices lose it.
        for m in &mut mesh.inverse_bind_matrices {
            let mat = DMat4::from_scale(DVec3::splat(1.0 / scale)) * to_mat(m);
            *m = from_mat(&mat);
        }
    }
    clip
}

fn unique_name(base: &Clip, name: &str) -> String {
    let mut n = name.to_string();
    while base.skeleton.find(&n).is_some() {
        n.push('_');
    }
    n
}

/// Every length ×`factor`, the unit shrunk to match.
fn scaled(base: &Clip, factor: f64) -> Clip {
    let mut clip = base.clone();
    for j in &mut clip.skeleton.joints {
        j.offset *= factor;
    }
    clip.skeleton.metres_per_unit /= factor;
    for pose in &mut clip.poses {
        for t in &mut pose.translations {
            *t *= factor;
        }
    }
    if let Some(mesh) = &mut clip.mesh {
        for p in mesh
            .primitives
            .iter_mut()
            .flat_map(|p| p.positions.iter_mut())
        {
            for c in p {
                *c *= factor as f32;
            }
        }
        for m in &mut mesh.inverse_bind_matrices {
            m[12] *= factor as f32;
            m[13] *= factor as f32;
            m[14] *= factor as f32;
        }
    }
    clip
}

/// Each joint with children gets its frame turned about its bone (towards its first
/// child) by a random angle: its rotation gains the roll, its children's placement and
/// rotation lose it. Channel axes stay as they are (they now turn about other axes).
fn rolled(base: &Clip, rng: &mut Rng) -> Clip {
    let mut clip = base.clone();
    let sk = &base.skeleton;
    let n = sk.len();
    let mut roll = vec![DQuat::IDENTITY; n];
    for (j, r) in roll.iter_mut().enumerate() {
        let Some(first) = sk.children(j).next() else {
            continue;
        };
        if sk.joints[j].parent.is_none() {
            continue; // the root's roll would turn the world
        }
        let axis = sk.joints[first].offset.normalize_or(DVec3::Y);
        *r = DQuat::from_axis_angle(axis, 0.6 + 1.2 * rng.signed().abs());
    }
    for j in 0..n {
        let inv_parent = sk.joints[j]
            .parent
            .map_or(DQuat::IDENTITY, |p| roll[p].inverse());
        let joint = &mut clip.skeleton.joints[j];
        joint.offset = inv_parent * joint.offset;
        joint.rest_rotation = inv_parent * joint.rest_rotation * roll[j];
        for pose in &mut clip.poses {
            pose.translations[j] = inv_parent * pose.translations[j];
            pose.rotations[j] = inv_parent * pose.rotations[j] * roll[j];
        }
    }
    if let Some(mesh) = &mut clip.mesh {
        // A joint's world frame gained its roll: its bind matrix loses it.
        for (slot, &j) in mesh.skin_joints.iter().enumerate() {
            if let Some(m) = mesh.inverse_bind_matrices.get_mut(slot) {
                let mat = DMat4::from_quat(roll[j].inverse()) * to_mat(m);
                *m = from_mat(&mat);
            }
        }
    }
    clip.name = format!("{} (rolled)", base.name);
    clip
}

/// The rest rotation of the first joint of each limb of a left–right pair that lies
/// across the body (to its furthest end) turned 40° about the body's front axis: down
/// when the limb is level (a T-pose rig becomes an A-pose rig), up when it already
/// hangs (A-pose to T-pose). The pairs and the across axis are the base's own, so a
/// rig that faces any way gets its limbs, not its spine, turned. The rest pose moves;
/// the animation does not.
fn rest_pose_changed(base: &Clip) -> Clip {
    use motion_engine::correspondence::structure::BodyStructure;
    let mut clip = base.clone();
    clip.name = format!("{} (rest pose)", base.name);
    let Ok((character, analysis)) = Character::from_example(base, 30.0) else {
        return clip;
    };
    let structure = BodyStructure::new(&character, &analysis.markers);
    let sk = &base.skeleton;
    let rest = sk.world_transforms(&sk.rest_pose());
    let horizontal = |v: DVec3| DVec3::new(v.x, 0.0, v.z);
    // The furthest joint of each subtree from its top.
    let far_end = |top: usize| {
        (0..sk.len())
            .filter(|&d| sk.is_descendant(d, top))
            .max_by(|&a, &b| {
                let da = rest[a].position.distance(rest[top].position);
                let db = rest[b].position.distance(rest[top].position);
                da.total_cmp(&db)
            })
            .unwrap_or(top)
    };
    for &(_, [right, left]) in &structure.limb_pairs {
        let Some(across) = horizontal(rest[left].position - rest[right].position).try_normalize()
        else {
            continue;
        };
        for (j, outward) in [(right, -across), (left, across)] {
            let Some(p) = sk.joints[j].parent else {
                continue;
            };
            let limb = rest[far_end(j)].position - rest[j].position;
            let length = limb.length();
            if length < 1e-9 || limb.dot(outward) < 0.6 * length {
                continue; // not a limb held out sideways
            }
            let hangs = limb.y < -0.35 * length;
            // About Y × outward, a positive angle takes the limb's end down.
            let axis = DVec3::Y.cross(outward);
            let angle = 40f64.to_radians() * if hangs { -1.0 } else { 1.0 };
            let parent_rot = rest[p].rotation;
            let turn = parent_rot.inverse() * DQuat::from_axis_angle(axis, angle) * parent_rot;
            clip.skeleton.joints[j].rest_rotation = turn * sk.joints[j].rest_rotation;
        }
    }
    clip
}

/// The stride period of a clip in frames, from its markers.
fn period_frames(clip: &Clip) -> Option<f64> {
    let (_, analysis) = Character::from_example(clip, clip.fps).ok()?;
    gait::stride_period_frames(&analysis.markers, analysis.fps)
}

/// One stride cut from the middle of the take, ending where it starts (the last frame
/// a copy of the first, as game exporters key it): a game loop.
fn loop_cut(base: &Clip) -> Option<Clip> {
    let period = period_frames(base)?.round() as usize;
    let k = base.frame_count();
    if period < 4 || 2 * period > k {
        return None;
    }
    let start = (k - period) / 2;
    let mut clip = base.trimmed(start, start + period);
    let mut last = clip.poses[0].clone();
    // A loop ends where it starts, but where it started on the floor: keep the root's
    // travel over the cycle so the loop walks on when tiled.
    let travel = base.poses[start + period].translations.clone();
    for (r, t) in last.translations.iter_mut().enumerate() {
        if base.skeleton.joints[r].parent.is_none() {
            *t = travel[r];
        }
    }
    clip.poses.push(last);
    clip.name = format!("{} (one cycle)", base.name);
    Some(clip)
}

/// A loop played `times` times: each copy's roots carried on by the loop's travel.
fn repeated(base: &Clip, times: usize) -> Option<Clip> {
    let (_, analysis) = Character::from_example(base, base.fps).ok()?;
    let n = gait::loop_length_frames(&analysis.markers)?;
    let one = base.trimmed(0, n);
    let roots: Vec<usize> = (0..base.skeleton.len())
        .filter(|&j| base.skeleton.joints[j].parent.is_none())
        .collect();
    // The travel over one loop: to the frame that repeats the first, else one step on
    // from the last.
    let travel: Vec<DVec3> = roots
        .iter()
        .map(|&r| {
            let first = one.poses[0].translations[r];
            match base.poses.get(n) {
                Some(end) => end.translations[r] - first,
                None => (base.poses[n - 1].translations[r] - first) * n as f64 / (n - 1) as f64,
            }
        })
        .collect();
    let mut clip = one.clone();
    clip.poses.clear();
    for copy in 0..times {
        for pose in &one.poses {
            let mut p: Pose = pose.clone();
            for (&r, d) in roots.iter().zip(&travel) {
                p.translations[r] += *d * copy as f64;
            }
            clip.poses.push(p);
        }
    }
    clip.name = format!("{} (x{times})", base.name);
    Some(clip)
}

/// An IK target for each foot (a leaf at the bottom of the rest pose) under the root
/// (joint 0), following the foot's world placement, and a pole target per foot a body
/// size in front of its knee, following the body root's turn: translation and rotation
/// channels, as exporters write controls.
fn with_ik_controls(clip: &Clip) -> Clip {
    let mut out = clip.clone();
    let sk = &clip.skeleton;
    let rest = sk.world_transforms(&sk.rest_pose());
    let lowest = rest.iter().map(|w| w.position.y).fold(f64::MAX, f64::min);
    let size = body_size(clip);
    let feet: Vec<usize> = (1..sk.len())
        .filter(|&j| sk.children(j).next().is_none())
        .filter(|&j| rest[j].position.y < lowest + 0.08 * size)
        .filter_map(|j| {
            sk.joints[j]
                .parent
                .filter(|_| sk.joints[j].end_site)
                .or(Some(j))
        })
        .collect::<std::collections::BTreeSet<usize>>()
        .into_iter()
        .collect();
    let world: Vec<_> = clip.poses.iter().map(|p| sk.world_transforms(p)).collect();
    let root_world = |t: usize| world[t][0];
    let channels = Channel::BVH_ROOT.to_vec();
    let order = Joint::completed_rotation_order(&channels);
    for (k, &foot) in feet.iter().enumerate() {
        for (what, pole) in [("ik_target", false), ("ik_pole", true)] {
            let name = unique_name(clip, &format!("{what}_{k}"));
            let knee = sk.joints[foot]
                .parent
                .and_then(|p| sk.joints[p].parent)
                .unwrap_or(foot);
            let place = |t: usize| {
                let r = root_world(t);
                let local = |p: DVec3| r.rotation.inverse() * (p - r.position) / r.scale;
                if pole {
                    let front = DVec3::new(0.0, 0.0, size);
                    (local(world[t][knee].position + front), DQuat::IDENTITY)
                } else {
                    (
                        local(world[t][foot].position),
                        r.rotation.inverse() * world[t][foot].rotation,
                    )
                }
            };
            let (offset, rot) = place(0);
            out.skeleton.joints.push(Joint {
                name,
                parent: Some(0),
                offset,
                rest_rotation: rot,
                scale: 1.0,
                channels: channels.clone(),
                rotation_order: order,
                end_site: false,
            });
            for (t, pose) in out.poses.iter_mut().enumerate() {
                let (p, r) = place(t);
                pose.translations.push(p);
                pose.rotations.push(r);
            }
        }
    }
    out
}

fn to_mat(m: &[f32; 16]) -> DMat4 {
    DMat4::from_cols_array(&m.map(f64::from))
}

fn from_mat(m: &DMat4) -> [f32; 16] {
    m.to_cols_array().map(|x| x as f32)
}

/// The body decomposition of a clip, by the base's joint indices where a variant is
/// read through `joint_of` (joints outside the image are the variant's additions).
#[derive(Clone, Debug, PartialEq)]
pub struct Parts {
    pub body_root: usize,
    pub spine: Vec<usize>,
    /// (attachment joint, [right joint, left joint]).
    pub limb_pairs: Vec<(usize, [usize; 2])>,
    pub appendages: Vec<(usize, usize)>,
    /// Per joint of the base, its chain.
    pub chains: Vec<Option<Chain>>,
}

pub use motion_engine::correspondence::structure::Chain;

/// `clip`'s parts, with its joints renamed to the base's by `joint_of` (the variant's
/// index of each base joint); a joint of the variant with no base joint is `usize::MAX`.
pub fn parts_of(clip: &Clip, joint_of: &[usize]) -> Result<(Parts, Vec<Option<Chain>>), String> {
    use motion_engine::correspondence::structure::BodyStructure;
    let (c, a) = Character::from_example(clip, 30.0).map_err(|e| e.to_string())?;
    let s = BodyStructure::new(&c, &a.markers);
    let mut base_of = vec![usize::MAX; clip.skeleton.len()];
    for (b, &v) in joint_of.iter().enumerate() {
        base_of[v] = b;
    }
    let m = |j: usize| base_of[j];
    let parts = Parts {
        body_root: m(c.body_root),
        spine: s.spine.iter().map(|&j| m(j)).collect(),
        limb_pairs: s
            .limb_pairs
            .iter()
            .map(|&(i, [r, l])| (m(s.spine[i]), [m(r), m(l)]))
            .collect(),
        appendages: s
            .appendages
            .iter()
            .map(|&(i, j)| (m(s.spine[i]), m(j)))
            .collect(),
        chains: joint_of
            .iter()
            .map(|&v| s.joint_parts[v].map(Chain::of))
            .collect(),
    };
    // The chains of the variant's own additions (a root, controls): outside the body.
    let added = (0..clip.skeleton.len())
        .filter(|&j| base_of[j] == usize::MAX)
        .map(|j| s.joint_parts[j].map(Chain::of))
        .collect();
    Ok((parts, added))
}

/// World positions of every base joint of `clip` over its frames, in metres.
pub fn world_metres(clip: &Clip, joint_of: &[usize]) -> Vec<Vec<DVec3>> {
    let mpu = clip.skeleton.metres_per_unit;
    clip.world_positions()
        .iter()
        .map(|frame| joint_of.iter().map(|&v| frame[v] * mpu).collect())
        .collect()
}

/// Mean distance (over frames and joints) between two equally long position tracks,
/// in units of `h_metres`; `None` when their frame counts differ.
pub fn track_distance_h(a: &[Vec<DVec3>], b: &[Vec<DVec3>], h_metres: f64) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let (mut sum, mut n) = (0.0, 0usize);
    for (fa, fb) in a.iter().zip(b) {
        for (pa, pb) in fa.iter().zip(fb) {
            sum += pa.distance(*pb);
            n += 1;
        }
    }
    Some(sum / n.max(1) as f64 / h_metres)
}
