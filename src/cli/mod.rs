//! The headless command line: the same jobs as the app, for scripts and tests.

pub mod args;
pub mod commands;

pub use commands::run;
