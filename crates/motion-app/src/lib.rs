//! The Motion Analogies app over `motion_engine`: `render` (wgpu only) <- `ui` (egui
//! panels) <- `app` (the eframe::App), with `worker` (the solver thread and short
//! tasks) and `analysis` (what the eigenmotion panel shows) below the app. The engine
//! knows nothing of this crate; this crate knows nothing of the command line.
pub mod analysis;
pub mod app;
pub mod render;
pub mod ui;
pub mod worker;
