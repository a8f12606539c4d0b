//! `demo CASE --out DIR`: runs the paper's demo cases (`motion_engine::demo`) as `transfer` jobs
//! into a folder, each written as CASE.glb, CASE.bvh and CASE.report.json.

use super::commands::{run_job, Job};
use anyhow::{Context, Result};
use clap::builder::PossibleValuesParser;
use clap::Args;
use motion_engine::demo::{case_request, describe_constraints, spider_march, CASES};
use motion_engine::import::{load_clip, ImportOptions};
use motion_engine::report::TransferReport;
use motion_engine::skeleton::Skeleton;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// The case to run, or all of them in order (spider-march then uses the
    /// spider-walk it just wrote).
    #[arg(value_name = "CASE", value_parser = PossibleValuesParser::new(CASES.iter().copied().chain(["all"])))]
    case: String,
    /// The folder to write into (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Print no solver progress.
    #[arg(long)]
    quiet: bool,
}

fn summary(case: &str, r: &TransferReport, target: &Skeleton) -> String {
    let joints = target.joints.iter().filter(|j| !j.end_site).count();
    let residual = r
        .pose_constraint_residuals_rad
        .iter()
        .copied()
        .reduce(f64::max);
    format!(
        "{case:<15} {} frames, {joints} joints, {} pairs, {:>3} iterations, E {:.5} -> {:.5}, {}{}, foot skate {} h/s, {:.2} s",
        r.frames,
        r.correspondence.len(),
        r.iterations,
        r.initial_objective,
        r.objective.total,
        if r.converged { "converged" } else { "NOT converged" },
        residual.map_or(String::new(), |x| format!(", pose residual {x:.4} rad")),
        r.foot_skate_h_per_sec
            .mean
            .map_or("n/a".into(), |m| format!("{m:.3}")),
        r.timings_secs.total,
    )
}

/// Runs one case into `dir` and returns its summary line and whether it converged;
/// spider-march reads spider-walk's BVH there when this run wrote it.
fn run_case(
    case: &str,
    dir: &Path,
    spider_walk_written: bool,
    quiet: bool,
) -> Result<(String, bool)> {
    println!("== {case}");
    let started = Instant::now();
    let request = if case == "spider-march" && spider_walk_written {
        let walk = load_clip(&dir.join("spider-walk.bvh"), &ImportOptions::default())?;
        spider_march(walk)?
    } else {
        case_request(case)?
    };
    if case == "spider-walk" {
        let pairs: Vec<String> = request
            .pairs
            .iter()
            .map(|p| format!("{} <- {}", p.target, p.source))
            .collect();
        println!(
            "manual pairs (spider <- human, sign +1, default gain): {}",
            pairs.join(", ")
        );
    }
    for c in describe_constraints(&request.constraints) {
        println!("pose constraint: {c}");
    }
    let target = request.target.skeleton.clone();
    let job = Job {
        request,
        outputs: vec![
            dir.join(format!("{case}.glb")),
            dir.join(format!("{case}.bvh")),
        ],
        report: Some(dir.join(format!("{case}.report.json"))),
        quiet,
        summary_on_stderr: false,
        import_secs: started.elapsed().as_secs_f64(),
        onto: None,
    };
    let r = run_job(&job)?;
    Ok((summary(case, &r, &target), r.converged))
}

/// Exit code 0 when every case converged, 1 otherwise (the files are written either
/// way).
pub fn run(a: &DemoArgs) -> Result<i32> {
    let cases: Vec<&str> = match a.case.as_str() {
        "all" => CASES.to_vec(),
        c => vec![c],
    };
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("--out {}: cannot create the folder", a.out.display()))?;
    motion_engine::export::check_writable(&a.out.join(format!("{}.glb", cases[0])))
        .with_context(|| format!("--out {}: cannot write into the folder", a.out.display()))?;
    let mut summaries = Vec::new();
    for (k, case) in cases.iter().enumerate() {
        let spider_walk_written = cases[..k].contains(&"spider-walk");
        summaries.push(run_case(case, &a.out, spider_walk_written, a.quiet)?);
    }
    println!();
    for (line, _) in &summaries {
        println!("{line}");
    }
    let all_converged = summaries.iter().all(|(_, c)| *c);
    Ok(if all_converged { 0 } else { 1 })
}
