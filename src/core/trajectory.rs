//! B''s root trajectory (ALGORITHM.md §6). The reference scales A''s travel-frame
//! ground velocity by the ratio of B's to A's mean speed; B' then steps at A''s
//! cadence with a stride of its own, so its feet skate (§8: 1.0–2.0 h/s against the
//! dog's own 0.35). With foot planting the root instead moves so that the feet in
//! contact stay still: at each frame its velocity is minus the mean velocity of the
//! planted feet relative to the body (including the turn), interpolated across
//! frames where no foot is down.

use crate::core::character::rotate_ground;
use crate::core::markers::MarkerKind;
use crate::core::measures::CONTACT_HEIGHT_H;
use crate::core::pipeline::Prepared;
use crate::core::transfer::kinematics::FrameKinematics;
use glam::DVec3;
use nalgebra::DMatrix;

/// End-site markers low enough (mean height below this, in h) to be feet.
pub const FOOT_HEIGHT_H: f64 = 0.25;

/// Ground position (x, z) in world file units and heading per frame of Q_B', from the
/// body DOFs `q` (d × K).
pub fn root_trajectory(p: &Prepared, q: &DMatrix<f64>) -> (Vec<[f64; 2]>, Vec<f64>) {
    let a2 = &p.source_new_analysis;
    let turn: Vec<f64> = a2.heading.iter().map(|h| h - a2.heading[0]).collect();
    let velocity = if p.foot_planting {
        planted_velocity(p, q, &turn).unwrap_or_else(|| reference_velocity(p))
    } else {
        reference_velocity(p)
    };
    let h_b = p.target_scale();
    let c_b = p.target_travel_angle();
    let mut ground = Vec::with_capacity(a2.frames);
    let mut pos = [0.0, 0.0];
    for t in 0..a2.frames {
        ground.push(pos);
        let w = rotate_ground(velocity[t], turn[t]);
        pos = [pos[0] + w[0] * h_b / a2.fps, pos[1] + w[1] * h_b / a2.fps];
    }
    (ground, turn.iter().map(|t| c_b + t).collect())
}

/// u_B'(t) = u_A'(t) · (mean speed of B / mean speed of A), travel frame, h/s.
fn reference_velocity(p: &Prepared) -> Vec<[f64; 2]> {
    let speed_a = p.source_analysis.mean_speed_h_per_sec();
    let ratio = match &p.target_analysis {
        Some(b) if speed_a > 1e-9 => b.mean_speed_h_per_sec() / speed_a,
        _ => 1.0,
    };
    p.source_new_analysis
        .ground_velocity
        .iter()
        .map(|u| [u[0] * ratio, u[1] * ratio])
        .collect()
}

/// B's foot markers: end sites that sit low in its example (or rest) pose.
pub fn foot_markers(p: &Prepared) -> Vec<usize> {
    let markers = &p.target.markers.markers;
    let mean_height = |i: usize| match &p.target_analysis {
        Some(a) => a.markers.row(3 * i + 1).mean(),
        None => {
            let mut fk = FrameKinematics::default();
            p.problem
                .kinematics
                .forward(p.problem.mean_pose_b.as_slice(), &mut fk);
            fk.markers[i].y
        }
    };
    (0..markers.len())
        .filter(|&i| markers[i].kind == MarkerKind::EndSite && mean_height(i) < FOOT_HEIGHT_H)
        .collect()
}

/// Root velocity that keeps planted feet still, or `None` when no foot ever touches.
fn planted_velocity(p: &Prepared, q: &DMatrix<f64>, turn: &[f64]) -> Option<Vec<[f64; 2]>> {
    let feet = foot_markers(p);
    let k = q.ncols();
    if feet.is_empty() || k < 3 {
        return None;
    }
    let fps = p.source_new_analysis.fps;
    let mut fk = FrameKinematics::default();
    let positions: Vec<Vec<DVec3>> = (0..k)
        .map(|t| {
            let col: Vec<f64> = q.column(t).iter().copied().collect();
            p.problem.kinematics.forward(&col, &mut fk);
            fk.markers.clone()
        })
        .collect();
    let mut heights: Vec<f64> = positions
        .iter()
        .flat_map(|m| m.iter().map(|x| x.y))
        .collect();
    heights.sort_by(f64::total_cmp);
    let ground = heights[((heights.len() - 1) as f64 * 0.02).round() as usize];
    let mut known: Vec<Option<[f64; 2]>> = vec![None; k];
    for t in 0..k {
        let (a, b) = (t.saturating_sub(1), (t + 1).min(k - 1));
        let dt = (b - a) as f64 / fps;
        let omega = (turn[b] - turn[a]) / dt;
        let mut sum = [0.0, 0.0];
        let mut n = 0.0;
        for &f in &feet {
            if positions[t][f].y - ground >= CONTACT_HEIGHT_H {
                continue;
            }
            let x = positions[t][f];
            let v = (positions[b][f] - positions[a][f]) / dt + DVec3::new(x.z, 0.0, -x.x) * omega;
            sum = [sum[0] - v.x, sum[1] - v.z];
            n += 1.0;
        }
        if n > 0.0 {
            known[t] = Some([sum[0] / n, sum[1] / n]);
        }
    }
    fill_gaps(&known)
}

/// Linear interpolation across frames without a value (constant at the ends).
fn fill_gaps(known: &[Option<[f64; 2]>]) -> Option<Vec<[f64; 2]>> {
    let idx: Vec<usize> = (0..known.len()).filter(|&t| known[t].is_some()).collect();
    let (&first, &last) = (idx.first()?, idx.last()?);
    let mut out = vec![[0.0, 0.0]; known.len()];
    for t in 0..known.len() {
        out[t] = if t <= first {
            known[first].unwrap()
        } else if t >= last {
            known[last].unwrap()
        } else if let Some(v) = known[t] {
            v
        } else {
            let next = idx.iter().copied().find(|&i| i > t).unwrap();
            let prev = idx.iter().copied().rev().find(|&i| i < t).unwrap();
            let (a, b) = (known[prev].unwrap(), known[next].unwrap());
            let s = (t - prev) as f64 / (next - prev) as f64;
            [a[0] + (b[0] - a[0]) * s, a[1] + (b[1] - a[1]) * s]
        };
    }
    Some(out)
}
