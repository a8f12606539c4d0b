//! Motion Analogies: transfer a motion between characters of different morphologies.
//!
//! Layering rule: `core` <- `render` <- `ui` <- `app`. `core` is motion only (glam +
//! nalgebra); it never depends on the UI or the GPU and owns no threads (its solver
//! reports through a callback; hot loops split work with scoped threads). `cli`,
//! `evaluate` and `bench` are headless shells over `core`.
pub mod bench;
pub mod cli;
pub mod core;
pub mod demo;
pub mod evaluate;

/// No command: the app. Until the app lands, say how to run the demo headless.
pub fn app_entry() -> anyhow::Result<i32> {
    print!("{}", cli::commands::USAGE);
    Ok(0)
}
