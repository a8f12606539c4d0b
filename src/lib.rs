//! The root package of Motion Analogies: the `motion-analogies` binary's command line
//! (`cli`) and the developer tools it runs (`evaluate`, `bench`). The layers below are
//! their own crates: `motion_engine` (motion only) and `motion_app` (render, ui, app,
//! worker), so Cargo enforces what depends on what.
pub mod bench;
pub mod cli;
pub mod evaluate;

/// No command: the app on the built-in demo, solved and playing.
pub fn app_entry() -> anyhow::Result<i32> {
    motion_app::app::run_native(motion_app::app::AppOptions::demo_default())?;
    Ok(0)
}
