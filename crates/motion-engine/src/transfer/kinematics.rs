//! Forward kinematics of a character's markers in its travel frame, from body DOFs,
//! with the analytic Jacobian (ALGORITHM.md §5): for a rotational DOF with world axis
//! ω at joint position p, ∂x/∂θ = ω × (x − p) for every marker x below that joint;
//! ∂x/∂(root height) = +Y. Lengths are in units of the character's body scale h.

use crate::character::{Character, DofKind};
use glam::{DQuat, DVec3};

/// What moves one joint: its rotation DOFs and translation DOFs.
#[derive(Clone, Debug)]
struct JointDofs {
    rotation: Option<usize>,
    rotation_count: usize,
    translation: Option<usize>,
}

/// Precomputed kinematic structure of a character's body (the body root and below).
#[derive(Clone, Debug)]
pub struct BodyKinematics {
    /// Joints of the body, parents first.
    joints: Vec<usize>,
    /// Position in `joints` of each joint's parent within the body (None for the root).
    parent_slot: Vec<Option<usize>>,
    dofs: Vec<JointDofs>,
    translations_h: Vec<DVec3>,
    fixed_rotations: Vec<DQuat>,
    reference: Vec<DQuat>,
    orders: Vec<crate::math::EulerOrder>,
    world_scale: Vec<f64>,
    /// Markers: (slot of carrying joint, point in joint / h · scale).
    markers: Vec<(usize, DVec3)>,
    /// For each marker, the slots of the joints from the root down to its joint.
    chains: Vec<Vec<usize>>,
    root_rotation: DQuat,
    dof_count: usize,
}

/// A marker closer than this (h) to a joint's origin, along every offset below the
/// joint, does not move when the joint turns (`BodyKinematics::dofs_moving`).
const MARKER_AT_JOINT_H: f64 = 1e-9;

/// Marker positions and the per-DOF derivatives needed for the Jacobian at one frame.
#[derive(Clone, Debug, Default)]
pub struct FrameKinematics {
    /// World position of every marker (travel frame, in h).
    pub markers: Vec<DVec3>,
    /// Per joint slot: world position and, per rotation channel, world axis.
    positions: Vec<DVec3>,
    axes: Vec<[DVec3; 3]>,
    /// Per joint slot: world direction per translation axis.
    translation_axes: Vec<[DVec3; 3]>,
}

impl BodyKinematics {
    /// `h` is the body scale to measure in; `travel_angle` the constant travel rotation.
    pub fn new(character: &Character, h: f64, travel_angle: f64) -> BodyKinematics {
        let sk = &character.skeleton;
        let root = character.body_root;
        let joints: Vec<usize> = (0..sk.len())
            .filter(|&j| sk.is_descendant(j, root))
            .collect();
        let slot_of = |j: usize| joints.iter().position(|&x| x == j);
        let mut world_scale_all = vec![1.0; sk.len()];
        for (j, joint) in sk.joints.iter().enumerate() {
            world_scale_all[j] = joint.parent.map_or(1.0, |p| world_scale_all[p]) * joint.scale;
        }
        let parent_slot: Vec<Option<usize>> = joints
            .iter()
            .map(|&j| {
                if j == root {
                    None
                } else {
                    sk.joints[j].parent.and_then(slot_of)
                }
            })
            .collect();
        let dofs = joints
            .iter()
            .map(|&j| JointDofs {
                rotation: character.rotation_dof(j),
                rotation_count: character.rotation_channels[j],
                translation: character.dofs.iter().position(
                    |d| matches!(d, DofKind::Translation { joint, axis: 0 } if *joint == j),
                ),
            })
            .collect();
        let translations_h = joints
            .iter()
            .map(|&j| character.fixed_pose.translations[j] / h)
            .collect();
        let markers: Vec<(usize, DVec3)> = character
            .markers
            .markers
            .iter()
            .map(|m| {
                (
                    slot_of(m.joint).unwrap_or(0),
                    m.point_in_joint * world_scale_all[m.joint] / h,
                )
            })
            .collect();
        let chains = markers
            .iter()
            .map(|&(slot, _)| {
                let mut chain = vec![slot];
                while let Some(p) = parent_slot[*chain.last().unwrap()] {
                    chain.push(p);
                }
                chain.reverse();
                chain
            })
            .collect();
        BodyKinematics {
            fixed_rotations: joints
                .iter()
                .map(|&j| character.fixed_pose.rotations[j])
                .collect(),
            reference: joints
                .iter()
                .map(|&j| character.reference_rotations[j])
                .collect(),
            orders: joints.iter().map(|&j| character.orders[j]).collect(),
            world_scale: joints
                .iter()
                .map(|&j| sk.joints[j].parent.map_or(1.0, |p| world_scale_all[p]))
                .collect(),
            joints,
            parent_slot,
            dofs,
            translations_h,
            markers,
            chains,
            root_rotation: DQuat::from_rotation_y(travel_angle),
            dof_count: character.dof_count(),
        }
    }

    /// How many markers the body carries.
    pub fn marker_count(&self) -> usize {
        self.markers.len()
    }

    /// How many body DOFs a pose has.
    pub fn dof_count(&self) -> usize {
        self.dof_count
    }

    /// Which body DOFs move at least one of `markers`: the translations of the joints
    /// on the markers' chains, their rotations where the marker lies away from the
    /// joint, and the root height. The others leave every one of these markers where
    /// it is, whatever their value.
    pub fn dofs_moving(&self, markers: impl IntoIterator<Item = usize>) -> Vec<bool> {
        let mut moving = vec![false; self.dof_count];
        if let Some(root_height) = moving.first_mut() {
            *root_height = true;
        }
        // Per joint slot: whether its translation, and its rotation, move some marker.
        let mut translates = vec![false; self.joints.len()];
        let mut turns = vec![false; self.joints.len()];
        for m in markers {
            // Walking up from the marker's joint: a joint's rotation moves the marker
            // only when the marker lies away from the joint's origin, which holds once
            // some offset below it (a bone, the marker's own point, a translating
            // joint) has length. A marker at the joint's origin (a BVH end site of
            // length 0, a leaf bone's own place) does not turn with it.
            let mut away = self.markers[m].1.length() > MARKER_AT_JOINT_H;
            for &s in self.chains[m].iter().rev() {
                translates[s] = true;
                turns[s] |= away;
                away |= self.translations_h[s].length() > MARKER_AT_JOINT_H
                    || self.dofs[s].translation.is_some();
            }
        }
        for (s, dofs) in self.dofs.iter().enumerate() {
            if let (Some(d), true) = (dofs.translation, translates[s]) {
                moving[d..d + 3].iter_mut().for_each(|m| *m = true);
            }
            if let (Some(d), true) = (dofs.rotation, turns[s]) {
                moving[d..d + dofs.rotation_count]
                    .iter_mut()
                    .for_each(|m| *m = true);
            }
        }
        moving
    }

    /// These kinematics with only some DOFs free, renumbered in order, and every other
    /// DOF held at its value in `held` (baked into the joint's fixed rotation or
    /// offset). A joint's rotation DOFs, and its translation DOFs, are kept or held
    /// together: the group is kept when `keep` asks for any of it. The root height is
    /// always kept. Returns the kinematics and the full index of each kept DOF.
    pub fn with_dofs_held(&self, keep: &[bool], held: &[f64]) -> (BodyKinematics, Vec<usize>) {
        let mut kept = vec![false; self.dof_count];
        let mut grouped = vec![false; self.dof_count];
        for dofs in &self.dofs {
            let groups = [
                dofs.translation.map(|d| d..d + 3),
                dofs.rotation.map(|d| d..d + dofs.rotation_count),
            ];
            for range in groups.into_iter().flatten() {
                let any = keep[range.clone()].iter().any(|&k| k);
                kept[range.clone()].iter_mut().for_each(|k| *k = any);
                grouped[range].iter_mut().for_each(|g| *g = true);
            }
        }
        for d in 0..self.dof_count {
            if !grouped[d] {
                kept[d] = keep[d] || d == 0;
            }
        }
        let kept_dofs: Vec<usize> = (0..self.dof_count).filter(|&d| kept[d]).collect();
        let mut renumbered = vec![usize::MAX; self.dof_count];
        for (new, &old) in kept_dofs.iter().enumerate() {
            renumbered[old] = new;
        }
        let mut out = self.clone();
        out.dof_count = kept_dofs.len();
        for (s, dofs) in out.dofs.iter_mut().enumerate() {
            if let Some(d) = dofs.translation {
                if kept[d] {
                    dofs.translation = Some(renumbered[d]);
                } else {
                    dofs.translation = None;
                    out.translations_h[s] = DVec3::new(held[d], held[d + 1], held[d + 2]);
                }
            }
            if let Some(d) = dofs.rotation {
                if kept[d] {
                    dofs.rotation = Some(renumbered[d]);
                } else {
                    let mut angles = [0.0; 3];
                    angles[..dofs.rotation_count]
                        .copy_from_slice(&held[d..d + dofs.rotation_count]);
                    dofs.rotation = None;
                    out.fixed_rotations[s] = self.reference[s] * self.orders[s].to_quat(angles);
                }
            }
        }
        (out, kept_dofs)
    }

    /// Forward kinematics at body DOFs `q`.
    pub fn forward(&self, q: &[f64], out: &mut FrameKinematics) {
        let n = self.joints.len();
        out.positions.resize(n, DVec3::ZERO);
        out.axes.resize(n, [DVec3::ZERO; 3]);
        out.translation_axes.resize(n, [DVec3::ZERO; 3]);
        let mut rotations = vec![DQuat::IDENTITY; n];
        for s in 0..n {
            let (base_rotation, base_position) = match self.parent_slot[s] {
                Some(p) => (rotations[p], out.positions[p]),
                None => (self.root_rotation, DVec3::new(0.0, q[0], 0.0)),
            };
            let mut t = self.translations_h[s];
            if let Some(d) = self.dofs[s].translation {
                t = DVec3::new(q[d], q[d + 1], q[d + 2]);
                let sc = self.world_scale[s];
                out.translation_axes[s] = [
                    base_rotation * DVec3::X * sc,
                    base_rotation * DVec3::Y * sc,
                    base_rotation * DVec3::Z * sc,
                ];
            }
            out.positions[s] = if self.parent_slot[s].is_some() {
                base_position + base_rotation * (t * self.world_scale[s])
            } else {
                base_position
            };
            let local = match self.dofs[s].rotation {
                Some(d) => {
                    let mut angles = [0.0; 3];
                    for (k, a) in angles
                        .iter_mut()
                        .enumerate()
                        .take(self.dofs[s].rotation_count)
                    {
                        *a = q[d + k];
                    }
                    let frame = base_rotation * self.reference[s];
                    let axes = self.orders[s].channel_axes(angles);
                    out.axes[s] = axes.map(|a| frame * a);
                    self.reference[s] * self.orders[s].to_quat(angles)
                }
                None => self.fixed_rotations[s],
            };
            rotations[s] = base_rotation * local;
        }
        out.markers.clear();
        out.markers.extend(
            self.markers
                .iter()
                .map(|&(s, p)| out.positions[s] + rotations[s] * p),
        );
    }

    /// Each joint with rotational DOFs on `marker`'s chain (root first): its DOFs and
    /// the distance (h) from it to the marker, how far turning it moves the marker per
    /// radian at most.
    pub fn rotation_levers(
        &self,
        frame: &FrameKinematics,
        marker: usize,
        mut f: impl FnMut(std::ops::Range<usize>, f64),
    ) {
        let x = frame.markers[marker];
        for &s in &self.chains[marker] {
            if let Some(d) = self.dofs[s].rotation {
                f(
                    d..d + self.dofs[s].rotation_count,
                    (x - frame.positions[s]).length(),
                );
            }
        }
    }

    /// The non-zero columns of ∂x_marker/∂q after `forward`, outermost DOF first:
    /// calls `f(dof, ∂x/∂q_dof, axis)` where `axis` is the world rotation axis of a
    /// rotational DOF. For DOFs a before b on the chain the second derivative is
    /// ∂²x/∂q_a∂q_b = ω_a × ∂x/∂q_b (zero when a is not rotational), which the objective
    /// uses for its exact Hessian.
    pub fn marker_jacobian(
        &self,
        frame: &FrameKinematics,
        marker: usize,
        mut f: impl FnMut(usize, DVec3, Option<DVec3>),
    ) {
        let x = frame.markers[marker];
        f(0, DVec3::Y, None);
        for &s in &self.chains[marker] {
            if let Some(d) = self.dofs[s].translation {
                for k in 0..3 {
                    f(d + k, frame.translation_axes[s][k], None);
                }
            }
            if let Some(d) = self.dofs[s].rotation {
                let r = x - frame.positions[s];
                for k in 0..self.dofs[s].rotation_count {
                    let w = frame.axes[s][k];
                    f(d + k, w.cross(r), Some(w));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo_assets;

    #[test]
    fn held_dofs_leave_every_marker_where_the_full_kinematics_puts_it() {
        let clip = demo_assets::dog_walk();
        let ch = Character::new(clip.skeleton.clone(), Some(&clip));
        let analysis = ch.analyze(&clip).unwrap();
        let kin = BodyKinematics::new(&ch, analysis.h, analysis.travel_angle);
        let q: Vec<f64> = analysis.body_dofs.column(11).iter().copied().collect();
        // Hold the second half of the DOFs (a joint straddling the cut stays whole).
        let keep: Vec<bool> = (0..q.len()).map(|d| d < q.len() / 2).collect();
        let (held, kept) = kin.with_dofs_held(&keep, &q);
        assert!(kept.len() < q.len() && kept[0] == 0);
        assert_eq!(held.dof_count(), kept.len());
        let reduced: Vec<f64> = kept.iter().map(|&d| q[d]).collect();
        let (mut full, mut part) = (FrameKinematics::default(), FrameKinematics::default());
        kin.forward(&q, &mut full);
        held.forward(&reduced, &mut part);
        for (a, b) in full.markers.iter().zip(&part.markers) {
            assert!((*a - *b).length() < 1e-12, "{a:?} vs {b:?}");
        }
        // The Jacobian of the held kinematics is the full one's kept columns.
        for m in 0..kin.marker_count() {
            let mut want = vec![DVec3::ZERO; q.len()];
            kin.marker_jacobian(&full, m, |d, v, _| want[d] += v);
            let mut got = vec![DVec3::ZERO; kept.len()];
            held.marker_jacobian(&part, m, |d, v, _| got[d] += v);
            for (new, &old) in kept.iter().enumerate() {
                assert!((want[old] - got[new]).length() < 1e-12);
            }
        }
    }

    /// `dofs_moving` of one marker holds exactly the DOFs that move it: a DOF it leaves
    /// out moves the marker nowhere (finite differences), and the joint marker's own
    /// turn is left out, since the marker sits at that joint's origin.
    #[test]
    fn the_dofs_moving_a_marker_are_those_that_move_it() {
        let clip = demo_assets::dog_walk();
        let ch = Character::new(clip.skeleton.clone(), Some(&clip));
        let analysis = ch.analyze(&clip).unwrap();
        let kin = BodyKinematics::new(&ch, analysis.h, analysis.travel_angle);
        let mut q: Vec<f64> = analysis.body_dofs.column(5).iter().copied().collect();
        for (i, v) in q.iter_mut().enumerate() {
            *v += 0.05 * ((i * 37 % 11) as f64 / 11.0 - 0.5);
        }
        let moved_by = |m: usize, d: usize| {
            let eps = 1e-5;
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[d] += eps;
            qm[d] -= eps;
            let (mut fp, mut fm) = (FrameKinematics::default(), FrameKinematics::default());
            kin.forward(&qp, &mut fp);
            kin.forward(&qm, &mut fm);
            (fp.markers[m] - fm.markers[m]).length() / (2.0 * eps)
        };
        let mut own_turns_left_out = 0;
        for m in 0..kin.marker_count() {
            let moving = kin.dofs_moving([m]);
            for d in (1..q.len()).filter(|&d| !moving[d]) {
                let speed = moved_by(m, d);
                assert!(
                    speed < 1e-9,
                    "DOF {d} moves marker {m} ({speed}) but is left out"
                );
            }
            let (slot, point) = kin.markers[m];
            if let (Some(d), true) = (kin.dofs[slot].rotation, point.length() == 0.0) {
                assert!(!moving[d], "marker {m} at its joint's origin turns with it");
                own_turns_left_out += 1;
            }
        }
        assert!(own_turns_left_out > 0, "the dog has joint markers");
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let clip = demo_assets::dog_walk();
        let ch = Character::new(clip.skeleton.clone(), Some(&clip));
        let analysis = ch.analyze(&clip).unwrap();
        let kin = BodyKinematics::new(&ch, analysis.h, analysis.travel_angle);
        let mut q: Vec<f64> = analysis.body_dofs.column(7).iter().copied().collect();
        for (i, v) in q.iter_mut().enumerate() {
            *v += 0.05 * ((i * 37 % 11) as f64 / 11.0 - 0.5);
        }
        let mut fk = FrameKinematics::default();
        kin.forward(&q, &mut fk);
        // FK in the travel frame reproduces the analysed markers at the clip's own DOFs.
        let mut fk0 = FrameKinematics::default();
        let q0: Vec<f64> = analysis.body_dofs.column(7).iter().copied().collect();
        kin.forward(&q0, &mut fk0);
        for (i, x) in fk0.markers.iter().enumerate() {
            let a = DVec3::new(
                analysis.markers[(3 * i, 7)],
                analysis.markers[(3 * i + 1, 7)],
                analysis.markers[(3 * i + 2, 7)],
            );
            assert!((*x - a).length() < 1e-9, "marker {i}: {x:?} vs {a:?}");
        }
        let eps = 1e-6;
        let mut worst: f64 = 0.0;
        for m in 0..kin.marker_count() {
            let mut analytic = vec![DVec3::ZERO; q.len()];
            kin.marker_jacobian(&fk, m, |d, v, _| analytic[d] += v);
            for d in 0..q.len() {
                let mut qp = q.clone();
                qp[d] += eps;
                let mut fp = FrameKinematics::default();
                kin.forward(&qp, &mut fp);
                let mut qm = q.clone();
                qm[d] -= eps;
                let mut fm = FrameKinematics::default();
                kin.forward(&qm, &mut fm);
                let numeric = (fp.markers[m] - fm.markers[m]) / (2.0 * eps);
                worst = worst.max((numeric - analytic[d]).length());
            }
        }
        assert!(worst < 1e-6, "largest Jacobian error {worst}");
    }
}
