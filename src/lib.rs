//! Motion Analogies: transfer a motion between characters of different morphologies.
//!
//! Layering rule: `core` <- `render` <- `ui` <- `app` (with `worker`, the threads). `core` is motion only (glam +
//! nalgebra); it never depends on the UI or the GPU and owns no threads (its solver
//! reports through a callback; hot loops split work with scoped threads). `cli`,
//! `evaluate` and `bench` are headless shells over `core`.
pub mod analysis;
pub mod app;
pub mod args;
pub mod bench;
pub mod cli;
pub mod core;
pub mod evaluate;
pub mod render;
pub mod ui;
pub mod worker;

/// No command: the app on the built-in demo, solved and playing.
pub fn app_entry() -> anyhow::Result<i32> {
    app::run_native(app::AppOptions::demo_default())?;
    Ok(0)
}
