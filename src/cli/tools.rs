//! The developer tools' arguments: `evaluate` (quality on ../shared/data) and `bench`
//! (speed). Their work lives in `crate::evaluate` and `crate::bench`.

use super::settings::{SolverArg, TransferSettingsArgs};
use anyhow::Result;
use clap::Args;

#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// The data set: the folder holding mocap/ (default: ../shared/data beside the
    /// working directory or the repository).
    #[arg(long, value_name = "DIR")]
    data: Option<String>,
    /// Print the tables as JSON.
    #[arg(long)]
    json: bool,
    /// The transfers' settings, as `transfer` takes them (`--reference` evaluates the
    /// paper's formulation).
    #[command(flatten)]
    settings: TransferSettingsArgs,
    /// Only the correspondence tables (a quick look at the rigs), no transfers.
    #[arg(long, conflicts_with = "truth_only")]
    correspondence_only: bool,
    /// Only the transfers against ground truth (fidelity).
    #[arg(long)]
    truth_only: bool,
}

/// `evaluate`: the quality tables of README "Quality".
pub fn evaluate(a: &EvaluateArgs) -> Result<i32> {
    let dir = crate::evaluate::data_dir(a.data.clone())?;
    let settings = a.settings.resolve();
    let scope = if a.correspondence_only {
        crate::evaluate::Scope::CorrespondenceOnly
    } else if a.truth_only {
        crate::evaluate::Scope::TruthOnly
    } else {
        crate::evaluate::Scope::All
    };
    let e = crate::evaluate::evaluate(&dir, &settings, scope, &mut |s| {
        eprintln!("evaluating: {s}");
    })?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&e)?);
    } else {
        crate::evaluate::print_tables(&e);
    }
    Ok(0)
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// The data set: the folder holding mocap/ (default: ../shared/data).
    #[arg(long, value_name = "DIR")]
    data: Option<String>,
    /// Print the results as JSON.
    #[arg(long)]
    json: bool,
    /// Repeats of each timed case (the median is reported; default 3).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    repeat: Option<u32>,
    /// The solver's scaling table: DOF and frame axes instead of the stage timings.
    #[arg(long)]
    scaling: bool,
    /// Live authoring: from an edit (a pair, a constraint, a weight) to the updated B'
    /// on the app's demo, through the engine and through the app, instead of the stage
    /// timings.
    #[arg(long, conflicts_with = "scaling")]
    live: bool,
    /// With --scaling: the largest DOF count (default 500).
    #[arg(long, value_name = "N", requires = "scaling", value_parser = clap::value_parser!(u32).range(1..))]
    max_dofs: Option<u32>,
    /// With --scaling: the largest frame count (default 30000).
    #[arg(long, value_name = "N", requires = "scaling", value_parser = clap::value_parser!(u32).range(1..))]
    max_frames: Option<u32>,
    /// With --scaling: the linear algebra of every case's steps (default auto).
    #[arg(long, value_enum, value_name = "SOLVER", requires = "scaling")]
    linear_solver: Option<SolverArg>,
}

/// `bench`: clap has checked the flags above.
pub fn bench(a: &BenchArgs) -> Result<i32> {
    let whole = |n: u32| n as usize;
    crate::bench::run(&crate::bench::BenchOptions {
        data: a.data.clone(),
        json: a.json,
        repeats: a.repeat.map_or(3, whole),
        live: a.live,
        scaling: a.scaling.then(|| crate::bench::ScalingLimits {
            max_dofs: a.max_dofs.map_or(500, whole),
            max_frames: a.max_frames.map_or(30_000, whole),
            linear_solver: a.linear_solver.map(Into::into).unwrap_or_default(),
        }),
    })
}
