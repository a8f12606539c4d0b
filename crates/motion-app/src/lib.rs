//! The Motion Analogies app over `motion_engine`: `render` (wgpu only) <- `state` (the
//! app's state types and the commands that change them) <- `ui` (egui panels that read
//! the state and emit commands) <- `app` (the eframe::App, which applies them), with
//! `worker` (the solver thread and short tasks) and `analysis` (what the eigenmotion
//! panel shows) below the state. The engine knows nothing of this crate; this crate
//! knows nothing of the command line.
pub mod analysis;
pub mod app;
pub mod render;
pub mod state;
pub mod ui;
pub mod worker;
