//! The command line: the same jobs as the app, for scripts and tests. The arguments are
//! declared with clap's derive API, so every subcommand has `--help`, an unknown flag
//! gets a suggestion, and every value is checked (numbers, ranges, output paths) before
//! any clip is loaded or any solve starts. Each subcommand's `run` lives beside its
//! arguments; nothing in the engine or the app calls into this module.

mod batch;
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
    /// Transfer many A' clips onto one or more B with one setup, into a folder with a
    /// summary; resumable, sharded for job runners.
    Batch(Box<batch::BatchArgs>),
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
            if let Some(flag) = near_flag(&e, raw) {
                eprintln!("\n  tip: did you mean '{flag}'?");
            }
            return Ok(e.exit_code());
        }
    };
    match cli.command {
        None => crate::app_entry(),
        Some(Command::App(a)) => commands::app(a),
        Some(Command::Inspect(a)) => commands::inspect(&a),
        Some(Command::Correspond(a)) => commands::correspond(&a),
        Some(Command::Transfer(a)) => commands::transfer(&a),
        Some(Command::Batch(a)) => batch::run(&a),
        Some(Command::Demo(a)) => demo::run(&a),
        Some(Command::Evaluate(a)) => tools::evaluate(&a),
        Some(Command::Bench(a)) => tools::bench(&a),
    }
}

/// For an unknown flag that clap found nothing like (its own suggestion takes the
/// closest by Jaro similarity, which misses a typo such as `--ouput` for `--out`): the
/// subcommand's long flag within two edits of it, if exactly one is nearest.
fn near_flag(e: &clap::Error, raw: &[String]) -> Option<String> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    use clap::CommandFactory;
    if e.kind() != ErrorKind::UnknownArgument || e.get(ContextKind::SuggestedArg).is_some() {
        return None;
    }
    let Some(ContextValue::String(bad)) = e.get(ContextKind::InvalidArg) else {
        return None;
    };
    let bad = bad.split('=').next()?.strip_prefix("--")?;
    let root = Cli::command();
    let command = raw
        .iter()
        .find_map(|a| root.find_subcommand(a))
        .unwrap_or(&root);
    let mut best: Option<(usize, &str, bool)> = None;
    for arg in command.get_arguments() {
        let Some(long) = arg.get_long() else { continue };
        let d = edit_distance(bad, long);
        best = match best {
            Some((bd, _, _)) if d > bd => best,
            Some((bd, b, _)) if d == bd => Some((bd, b, true)),
            _ => Some((d, long, false)),
        };
    }
    match best {
        Some((d, long, false)) if d <= 2 && d < bad.len() => Some(format!("--{long}")),
        _ => None,
    }
}

/// Levenshtein distance between `a` and `b` (characters).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let next = (row[j + 1] + 1)
                .min(row[j] + 1)
                .min(diagonal + usize::from(ca != cb));
            diagonal = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn a_mistyped_flag_gets_the_nearest_one() {
        let raw: Vec<String> = ["transfer", "--ouput", "x.glb"].map(String::from).into();
        let argv = std::iter::once("motion-analogies".to_owned()).chain(raw.iter().cloned());
        let e = Cli::try_parse_from(argv).unwrap_err();
        assert_eq!(near_flag(&e, &raw).as_deref(), Some("--out"));
        assert_eq!(edit_distance("ouput", "out"), 2);
        assert_eq!(edit_distance("", "ab"), 2);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }
}
