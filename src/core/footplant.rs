//! Foot planting, the clean-up after the root speed (ALGORITHM.md §8: "solve the root
//! speed that keeps planted feet still, then a small IK clean-up"). Feet of Q_B' that
//! are in contact (below `CONTACT_HEIGHT_H` above B''s ground) are pinned, for each
//! contact, to their mean ground position over it and onto the floor (no sliding, no
//! sinking); a damped least-squares IK on the last three joints of each leg moves them
//! there. Only those leg DOFs change, at frames where a foot is down; the root height
//! is then shifted so that the floor is B's ground.

use crate::core::measures::CONTACT_HEIGHT_H;
use crate::core::pipeline::Prepared;
use crate::core::trajectory::foot_markers;
use crate::core::transfer::kinematics::FrameKinematics;
use glam::DVec3;
use nalgebra::{DMatrix, DVector};

/// Rotational DOFs nearest the foot that the IK may move (three joints).
const LEG_DOFS: usize = 9;
const IK_ITERATIONS: usize = 6;
/// Damping of the IK, against moving far from the solved pose.
const IK_DAMPING: f64 = 1e-3;
/// Feet below this multiple of the contact height are pinned.
const PIN_MARGIN: f64 = 2.0;

/// Pins planted feet; `ground` and `heading` are the root trajectory (file units,
/// radians). Returns the corrected body DOFs.
pub fn plant_feet(
    p: &Prepared,
    q: &DMatrix<f64>,
    ground: &[[f64; 2]],
    heading: &[f64],
) -> DMatrix<f64> {
    let feet = foot_markers(p);
    let k = q.ncols();
    if feet.is_empty() || k < 2 {
        return q.clone();
    }
    let kin = &p.problem.kinematics;
    let (h, c) = (p.target_scale(), p.target_travel_angle());
    let mut fk = FrameKinematics::default();
    let mut heights: Vec<f64> = Vec::new();
    let travel: Vec<Vec<DVec3>> = (0..k)
        .map(|t| {
            kin.forward(q.column(t).as_slice(), &mut fk);
            heights.extend(fk.markers.iter().map(|x| x.y));
            feet.iter().map(|&f| fk.markers[f]).collect()
        })
        .collect();
    heights.sort_by(f64::total_cmp);
    let floor = heights[((heights.len() - 1) as f64 * 0.02).round() as usize];
    // Horizontal world position of a travel-frame point at frame t (units of h).
    let to_world = |t: usize, x: DVec3| {
        let r = glam::DQuat::from_rotation_y(heading[t] - c) * x;
        [r.x + ground[t][0] / h, r.z + ground[t][1] / h]
    };
    let to_travel = |t: usize, w: [f64; 2]| {
        let x = glam::DQuat::from_rotation_y(c - heading[t])
            * DVec3::new(w[0] - ground[t][0] / h, 0.0, w[1] - ground[t][1] / h);
        DVec3::new(x.x, floor, x.z)
    };
    // Per foot, per frame: the anchor it is pinned to, if in contact (with a margin
    // over the contact height, so that frames at the edge of a contact are held too).
    let contact = PIN_MARGIN * CONTACT_HEIGHT_H;
    let mut anchors: Vec<Vec<Option<[f64; 2]>>> = vec![vec![None; k]; feet.len()];
    for (fi, row) in anchors.iter_mut().enumerate() {
        let mut t = 0;
        while t < k {
            if travel[t][fi].y - floor >= contact {
                t += 1;
                continue;
            }
            let start = t;
            while t < k && travel[t][fi].y - floor < contact {
                t += 1;
            }
            let n = (t - start) as f64;
            let mean = (start..t).fold([0.0, 0.0], |a, s| {
                let w = to_world(s, travel[s][fi]);
                [a[0] + w[0] / n, a[1] + w[1] / n]
            });
            for slot in row.iter_mut().take(t).skip(start) {
                *slot = Some(mean);
            }
        }
    }
    let mut out = q.clone();
    for (t, mut column) in out.column_iter_mut().enumerate() {
        let targets: Vec<(usize, DVec3)> = anchors
            .iter()
            .enumerate()
            .filter_map(|(fi, row)| row[t].map(|w| (fi, to_travel(t, w))))
            .collect();
        if !targets.is_empty() {
            // A pose constraint at this frame wins over planting for the DOFs it holds.
            let held: Vec<usize> = p
                .problem
                .constraints
                .iter()
                .filter(|c| c.frame == t)
                .flat_map(|c| c.values.iter().map(|v| v.0))
                .collect();
            let solved = leg_ik(p, column.clone_owned(), &feet, &targets, &held);
            column.copy_from(&solved);
        }
    }
    // Stand on the floor: B's ground is where its planted feet are.
    for t in 0..k {
        out[(0, t)] -= floor;
    }
    out
}

/// Damped Gauss–Newton on the leg DOFs so that each targeted foot reaches its target
/// (its anchor on the floor).
fn leg_ik(
    p: &Prepared,
    mut q: DVector<f64>,
    feet: &[usize],
    targets: &[(usize, DVec3)],
    held: &[usize],
) -> DVector<f64> {
    let kin = &p.problem.kinematics;
    let root_dofs = 1..4;
    let mut fk = FrameKinematics::default();
    for _ in 0..IK_ITERATIONS {
        kin.forward(q.as_slice(), &mut fk);
        let mut dofs: Vec<usize> = Vec::new();
        let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::new();
        for &(fi, target) in targets {
            let mut cols = Vec::new();
            kin.marker_jacobian(&fk, feet[fi], |d, j, axis| {
                if axis.is_some() && !root_dofs.contains(&d) && !held.contains(&d) {
                    cols.push((d, j));
                }
            });
            let leg = &cols[cols.len().saturating_sub(LEG_DOFS)..];
            for &(d, _) in leg {
                if !dofs.contains(&d) {
                    dofs.push(d);
                }
            }
            let x = fk.markers[feet[fi]];
            rows.push((leg.iter().map(|&(d, j)| (d, j.x)).collect(), x.x - target.x));
            rows.push((leg.iter().map(|&(d, j)| (d, j.z)).collect(), x.z - target.z));
            rows.push((leg.iter().map(|&(d, j)| (d, j.y)).collect(), x.y - target.y));
        }
        if dofs.is_empty() {
            return q;
        }
        let mut jac = DMatrix::<f64>::zeros(rows.len(), dofs.len());
        let mut r = DVector::<f64>::zeros(rows.len());
        for (i, (entries, value)) in rows.iter().enumerate() {
            r[i] = *value;
            for &(d, v) in entries {
                let c = dofs.iter().position(|&x| x == d).unwrap();
                jac[(i, c)] += v;
            }
        }
        if r.norm() < 1e-6 {
            break;
        }
        let mut a = jac.transpose() * &jac;
        for i in 0..dofs.len() {
            a[(i, i)] += IK_DAMPING;
        }
        let Some(ch) = a.cholesky() else { break };
        let step = ch.solve(&(jac.transpose() * r));
        for (c, &d) in dofs.iter().enumerate() {
            q[d] -= step[c];
        }
    }
    q
}
