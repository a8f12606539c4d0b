//! The solver's progress on stderr: an `indicatif` spinner line on a terminal, one plain
//! line per iteration when stderr is a file or a pipe (so a log stays one line per
//! iterate, with no carriage returns), nothing with `--quiet`.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// Where iterations are reported.
pub enum Progress {
    /// Nothing (`--quiet`).
    Quiet,
    /// A spinner redrawn in place on a terminal.
    Terminal(ProgressBar),
    /// One line per iteration.
    Plain,
}

impl Progress {
    /// The reporter for this process's stderr.
    pub fn new(quiet: bool) -> Progress {
        if quiet {
            Progress::Quiet
        } else if std::io::stderr().is_terminal() {
            let bar = ProgressBar::new_spinner();
            bar.set_style(
                ProgressStyle::with_template("{spinner} {elapsed:>4} {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            bar.enable_steady_tick(Duration::from_millis(120));
            bar.set_message("preparing (analysis and correspondence)");
            Progress::Terminal(bar)
        } else {
            Progress::Plain
        }
    }

    /// Reports iterate `iteration` with objective `energy`.
    pub fn iteration(&self, iteration: usize, energy: f64) {
        match self {
            Progress::Quiet => {}
            Progress::Terminal(bar) => {
                bar.set_message(format!("iteration {iteration:>3}: E = {energy:.6}"))
            }
            Progress::Plain => eprintln!("iteration {iteration:>3}: E = {energy:.6}"),
        }
    }

    /// Ends the spinner (its last line stays on the terminal).
    pub fn finish(&self) {
        if let Progress::Terminal(bar) = self {
            bar.finish();
        }
    }
}
