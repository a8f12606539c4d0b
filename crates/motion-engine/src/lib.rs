//! The motion engine of Motion Analogies (Jain & Liu): everything the app and the
//! command line do to motion, with no UI, no GPU and no threads of its own. The solver
//! reports through a callback (the app's worker owns the thread); hot loops split work
//! with scoped threads. Cargo enforces the boundary: this crate does not depend on
//! egui, eframe, wgpu, winit or rfd.
//!
//! The stages, in the order `pipeline::run` chains them (ALGORITHM.md §1–§7):
//! [`import`] reads clips, [`character`] finds the body and its DOFs, [`markers`] and
//! [`pca`] give the eigen analysis, [`correspondence`] matches B's markers to A's,
//! [`transfer`] solves for B's coordinations and mean pose, [`locomotion`] retimes and
//! plants the feet, [`report`] measures the result and [`export`] writes it.
//! [`job`] is the one sequence every front end runs (prepare, solve or warm start,
//! synthesise, report). [`demo`] holds the built-in demo cases on the project's own assets
//! ([`demo_assets`] makes those assets).

#![warn(missing_docs)]

pub mod body_mesh;
pub mod body_root;
pub mod character;
pub mod clip;
pub mod constraints;
pub mod controls;
pub mod correspondence;
pub mod curves;
pub mod demo;
pub mod demo_assets;
pub mod export;
pub mod import;
pub mod job;
pub mod limits;
pub mod locomotion;
pub mod markers;
pub mod math;
pub mod measures;
pub mod mesh;
pub mod pca;
pub mod pipeline;
pub mod quality;
pub mod report;
pub mod skeleton;
pub mod transfer;
