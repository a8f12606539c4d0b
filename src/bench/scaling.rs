//! `bench --scaling`: how the solve grows with the target's DOFs and with the length of
//! A'. The DOF axis uses the real rigs (the MANN dog, the Xia CMU-style walk) and the
//! Xia walk grown with finger chains to Mixamo-like DOF counts; the frame axis repeats
//! the README case's A' (the Bandai old walk, travel continued) up to 30 000 frames.
//! Each row is the median of the repeats, with the spread, the peak memory of the case
//! (VmHWM reset before it) and the objective, so that a faster solve can be checked
//! for reaching the same minimum.

use crate::evaluate;
use anyhow::Result;
use glam::{DQuat, DVec3};
use motion_engine::clip::Clip;
use motion_engine::math::Axis;
use motion_engine::pipeline::{self, PipelineSettings, TransferRequest};
use motion_engine::skeleton::{Channel, Joint};
use motion_engine::transfer;
use serde::Serialize;
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

/// One solved case of the scaling table.
#[derive(Clone, Debug, Serialize)]
pub struct ScalingRow {
    /// "dofs" or "frames": which axis the row belongs to.
    pub axis: &'static str,
    pub case: String,
    pub dofs: usize,
    pub frames: usize,
    pub unknowns: usize,
    /// Unknowns the solver works on (`transfer::held`).
    pub solved_unknowns: usize,
    pub iterations: usize,
    /// Conjugate-gradient iterations in all (0 with the direct solver).
    pub linear_iterations: usize,
    pub converged: bool,
    /// Median solve time over the repeats, and the fastest and slowest.
    pub solve_secs: f64,
    pub solve_min_secs: f64,
    pub solve_max_secs: f64,
    /// Prepare + solve + synthesis (median).
    pub transfer_secs: f64,
    pub objective: f64,
    /// Peak resident memory during the case, MiB (`None` off Linux).
    pub peak_mib: Option<f64>,
}

/// The table, with the growth exponents fitted on each axis (log time against log size).
#[derive(Clone, Debug, Serialize)]
pub struct Scaling {
    pub rows: Vec<ScalingRow>,
    pub dof_exponent: Option<f64>,
    pub frame_exponent: Option<f64>,
}

/// `clip` with chains of three three-DOF joints hung from its limb tips (the joints
/// whose children are all end sites), round-robin, until it has `extra_dofs` more
/// rotational DOFs: a stand-in for a Mixamo rig's fingers. The chains curl with a
/// phase of their own, so that they move as fingers do while the body walks.
pub fn with_finger_chains(clip: &Clip, extra_dofs: usize) -> Clip {
    let mut out = clip.clone();
    let sk = &clip.skeleton;
    let tips: Vec<(usize, DVec3)> = (0..sk.len())
        .filter(|&j| !sk.joints[j].end_site && !sk.joints[j].channels.is_empty())
        .filter_map(|j| {
            let kids: Vec<usize> = sk.children(j).collect();
            let all_ends = !kids.is_empty() && kids.iter().all(|&k| sk.joints[k].end_site);
            all_ends.then(|| (j, sk.joints[kids[0]].offset))
        })
        .collect();
    if tips.is_empty() {
        return out;
    }
    let chains = extra_dofs.div_ceil(9);
    let rotation = vec![
        Channel::Rotation(Axis::Z),
        Channel::Rotation(Axis::X),
        Channel::Rotation(Axis::Y),
    ];
    let mut new_joints: Vec<(usize, f64)> = Vec::new();
    for c in 0..chains {
        let (tip, dir) = tips[c % tips.len()];
        let spread = (c / tips.len()) as f64 * 0.35 - 0.7;
        let bone = dir.normalize_or(DVec3::Y) * (dir.length().max(1e-3) * 0.35);
        let bone = DQuat::from_rotation_z(spread).mul_vec3(bone);
        let mut parent = tip;
        for link in 0..3 {
            out.skeleton.joints.push(Joint {
                name: format!("finger_{c}_{link}"),
                parent: Some(parent),
                offset: bone,
                rest_rotation: DQuat::IDENTITY,
                scale: 1.0,
                channels: rotation.clone(),
                rotation_order: Joint::completed_rotation_order(&rotation),
                end_site: false,
            });
            parent = out.skeleton.joints.len() - 1;
            new_joints.push((parent, c as f64 * 0.7 + link as f64 * 0.3));
        }
        out.skeleton.joints.push(Joint {
            name: format!("finger_{c}_end"),
            parent: Some(parent),
            offset: bone,
            rest_rotation: DQuat::IDENTITY,
            scale: 1.0,
            channels: Vec::new(),
            rotation_order: None,
            end_site: true,
        });
    }
    let fps = clip.fps;
    for (f, pose) in out.poses.iter_mut().enumerate() {
        let t = f as f64 / fps;
        for j in clip.skeleton.len()..out.skeleton.len() {
            let joint = &out.skeleton.joints[j];
            pose.translations.push(joint.offset);
            let phase = new_joints.iter().find(|(k, _)| *k == j).map(|&(_, p)| p);
            pose.rotations.push(match phase {
                Some(p) => DQuat::from_rotation_x(0.4 * (std::f64::consts::TAU * t + p).sin()),
                None => DQuat::IDENTITY,
            });
        }
    }
    out.name = format!("{} + {} finger DOFs", clip.name, chains * 9);
    out
}

/// `clip` played `times` times in a row, the root's ground travel continued from one
/// copy to the next.
pub fn repeated(clip: &Clip, times: usize) -> Clip {
    let mut out = clip.clone();
    let n = clip.poses.len();
    if n < 2 || times < 2 {
        return out;
    }
    let step = clip.poses[n - 1].translations[0] - clip.poses[0].translations[0];
    let step = DVec3::new(step.x, 0.0, step.z);
    for k in 1..times {
        out.poses.extend(clip.poses.iter().map(|p| {
            let mut p = p.clone();
            p.translations[0] += step * k as f64;
            p
        }));
    }
    out.name = format!("{} ×{times}", clip.name);
    out
}

fn reset_peak_memory() {
    // Linux ≥ 4.0: writing 5 resets VmHWM to the current RSS. Elsewhere the peak
    // is simply not reported.
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn run_case(
    axis: &'static str,
    case: String,
    request: &TransferRequest,
    repeats: usize,
) -> Result<ScalingRow> {
    reset_peak_memory();
    let mut solves = Vec::new();
    let mut totals = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let started = Instant::now();
        let prepared = pipeline::prepare(request)?;
        let t0 = Instant::now();
        let result = transfer::solve(prepared.problem(), |_| ControlFlow::Continue(()));
        solves.push(t0.elapsed().as_secs_f64());
        let _clip = pipeline::synthesize(&prepared, &result.solution);
        totals.push(started.elapsed().as_secs_f64());
        last = Some((prepared, result));
    }
    let (prepared, result) = last.expect("at least one repeat");
    let p = prepared.problem();
    let spread = |v: &[f64]| {
        (
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(0.0, f64::max),
        )
    };
    let (solve_min_secs, solve_max_secs) = spread(&solves);
    Ok(ScalingRow {
        axis,
        case,
        dofs: p.dofs(),
        frames: p.frames(),
        unknowns: p.unknowns(),
        solved_unknowns: transfer::held::solved_unknowns(p),
        iterations: result.iterations,
        linear_iterations: result.linear_iterations,
        converged: result.converged,
        solve_secs: super::median(solves),
        solve_min_secs,
        solve_max_secs,
        transfer_secs: super::median(totals),
        objective: result.terms.total,
        peak_mib: super::peak_memory_kb().map(|kb| kb as f64 / 1024.0),
    })
}

fn request(source: Clip, source_new: Clip, target: Clip) -> TransferRequest {
    TransferRequest {
        source,
        source_new,
        target,
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    }
}

/// Least-squares slope of log(time) against log(size) over rows of one axis.
fn exponent(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Runs the table: the DOF axis (DOF counts up to `limits.max_dofs`) and the frame axis
/// (up to `limits.max_frames`), each case `repeats` times with `limits.linear_solver`.
pub fn run(dir: &Path, repeats: usize, limits: super::ScalingLimits) -> Result<Scaling> {
    let (max_dofs, max_frames) = (limits.max_dofs, limits.max_frames);
    let request = |source, source_new, target| {
        let mut r = request(source, source_new, target);
        r.settings.transfer.linear_solver = limits.linear_solver;
        r
    };
    let normal = evaluate::bandai(dir, "normal")?;
    let old = evaluate::bandai(dir, "old")?;
    let dog = evaluate::dog_walk(dir)?;
    let xia = crate::evaluate::load(
        &dir.join("../rigs/humanoid/xia_normal_walk.bvh"),
        None,
        None,
        None,
    )?;
    let mut rows = Vec::new();
    let mut dof_targets: Vec<(String, Clip)> = vec![
        ("MANN dog walk".into(), dog.clone()),
        ("Xia normal walk".into(), xia.clone()),
    ];
    for extra in [102, 356] {
        let grown = with_finger_chains(&xia, extra);
        dof_targets.push((grown.name.clone(), grown));
    }
    for (name, target) in dof_targets {
        let channels: usize = target
            .skeleton
            .joints
            .iter()
            .map(|j| j.channels.len())
            .sum();
        if channels > max_dofs {
            continue;
        }
        let req = request(normal.clone(), old.clone(), target);
        let row = run_case("dofs", name, &req, repeats)?;
        eprintln!(
            "scaling: {} {} DOFs {:.2} s",
            row.case, row.dofs, row.solve_secs
        );
        rows.push(row);
    }
    for times in [1usize, 4, 16, 105] {
        if old.frame_count() * times > max_frames.max(old.frame_count()) {
            break;
        }
        let req = request(normal.clone(), repeated(&old, times), dog.clone());
        let row = run_case("frames", format!("README case, A' ×{times}"), &req, repeats)?;
        eprintln!(
            "scaling: {} {} frames {:.2} s",
            row.case, row.frames, row.solve_secs
        );
        rows.push(row);
    }
    let mut paper = request(normal.clone(), old.clone(), dog.clone());
    paper.settings = PipelineSettings::reference();
    paper.settings.transfer.linear_solver = limits.linear_solver;
    rows.push(run_case(
        "paper",
        "README case, reference settings".into(),
        &paper,
        repeats,
    )?);
    let fit = |axis: &str, size: fn(&ScalingRow) -> usize| {
        exponent(
            &rows
                .iter()
                .filter(|r| r.axis == axis)
                .map(|r| (size(r) as f64, r.solve_secs))
                .collect::<Vec<_>>(),
        )
    };
    Ok(Scaling {
        dof_exponent: fit("dofs", |r| r.unknowns),
        frame_exponent: fit("frames", |r| r.frames),
        rows,
    })
}

pub fn print(s: &Scaling) {
    println!("Scaling (solve: median over repeats [fastest, slowest]; transfer = prepare + solve + synthesis)");
    println!("| axis | case | DOFs | frames | unknowns | solved | iters | CG iters | conv | solve s | spread s | transfer s | E | peak MiB |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &s.rows {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {:.3}–{:.3} | {:.3} | {:.6} | {} |",
            r.axis,
            r.case,
            r.dofs,
            r.frames,
            r.unknowns,
            r.solved_unknowns,
            r.iterations,
            r.linear_iterations,
            if r.converged { "yes" } else { "NO" },
            r.solve_secs,
            r.solve_min_secs,
            r.solve_max_secs,
            r.transfer_secs,
            r.objective,
            r.peak_mib.map_or("n/a".into(), |m| format!("{m:.0}")),
        );
    }
    let show = |e: Option<f64>| e.map_or("n/a".into(), |e| format!("{e:.2}"));
    println!(
        "growth exponent of the solve: {} in unknowns, {} in frames",
        show(s.dof_exponent),
        show(s.frame_exponent)
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use motion_engine::demo_assets;

    #[test]
    fn finger_chains_add_the_asked_dofs_and_repeats_continue_travel() {
        let walk = demo_assets::human_walk();
        let grown = with_finger_chains(&walk, 90);
        let rot = |c: &Clip| {
            c.skeleton
                .joints
                .iter()
                .map(|j| j.rotation_channel_axes().len())
                .sum::<usize>()
        };
        assert_eq!(rot(&grown), rot(&walk) + 90);
        assert!(grown.skeleton.validate().is_ok());
        assert_eq!(grown.poses[3].rotations.len(), grown.skeleton.len());
        let twice = repeated(&walk, 2);
        let n = walk.frame_count();
        assert_eq!(twice.frame_count(), 2 * n);
        let step = walk.poses[n - 1].translations[0] - walk.poses[0].translations[0];
        let gap = twice.poses[n].translations[0] - walk.poses[0].translations[0];
        assert!((gap.x - step.x).abs() < 1e-9 && (gap.z - step.z).abs() < 1e-9);
        assert!(exponent(&[(1.0, 2.0), (10.0, 20.0), (100.0, 200.0)]).unwrap() - 1.0 < 1e-9);
    }
}
