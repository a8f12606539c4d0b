//! The command line: the same jobs as the app, for scripts and tests. The arguments are
//! declared with clap's derive API, so every subcommand has `--help`, an unknown flag
//! gets a suggestion, and every value is checked (numbers, ranges, output paths) before
//! any clip is loaded or any solve starts. Each subcommand's `run` lives beside its
//! arguments; nothing in the engine or the app calls into this module.

mod commands;
mod demo;
mod progress;
mod settings;
mod tools;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::ffi::OsString;

pub use settings::TransferSettingsArgs;

/// Transfer a motion between characters of different builds (Jain & Liu, Motion
/// Analogies). With no command, opens the app on the built-in demo.
#[derive(Debug, Parser)]
#[command(
    name = "motion-analogies",
    version,
    after_help = "\
Clips are BVH (.bvh, centimetres unless --units-m sets metres per unit), glTF 2.0
(.gltf, .glb) or FBX (.fbx). Ranges are START:END in seconds. Marker names: JOINT,
JOINT.end, PARENT~CHILD. See README.md, \"Command line\", for the report's fields."
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Open the window, on a demo case or a session file.
    App(commands::AppArgs),
    /// Print a clip's joints, frames, rate, body scale and units.
    Inspect(commands::InspectArgs),
    /// Match the target's markers to the source's and print (or save) the pairs.
    Correspond(commands::CorrespondArgs),
    /// Synthesise B' (Q_B') from A, A' and B, and write it with its report.
    Transfer(Box<commands::TransferArgs>),
    /// Run the paper's demo cases on the project's own assets into a folder.
    Demo(demo::DemoArgs),
    /// Measure the transfer's quality on the real clips in ../shared/data.
    Evaluate(tools::EvaluateArgs),
    /// Time the stages, the demo cases and the UI frames, or the solver's scaling.
    Bench(tools::BenchArgs),
}

/// Parses `raw` (the arguments after the program name) and runs the command; returns
/// the process exit code. `--help`, `--version` and argument errors are printed here
/// (help on stdout, errors on stderr with clap's suggestion) and give clap's exit code.
pub fn run(raw: &[String]) -> Result<i32> {
    let argv =
        std::iter::once(OsString::from("motion-analogies")).chain(raw.iter().map(Into::into));
    let cli = match Cli::try_parse_from(argv) {
        Ok(cli) => cli,
        Err(e) => {
            e.print()?;
            return Ok(e.exit_code());
        }
    };
    match cli.command {
        None => crate::app_entry(),
        Some(Command::App(a)) => commands::app(a),
        Some(Command::Inspect(a)) => commands::inspect(&a),
        Some(Command::Correspond(a)) => commands::correspond(&a),
        Some(Command::Transfer(a)) => commands::transfer(&a),
        Some(Command::Demo(a)) => demo::run(&a),
        Some(Command::Evaluate(a)) => tools::evaluate(&a),
        Some(Command::Bench(a)) => tools::bench(&a),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }
}
