//! The motion engine: everything the app does to motion, with no UI, no GPU and no
//! threads of its own (the solver reports through a callback).
pub mod body_root;
pub mod character;
pub mod clip;
pub mod constraints;
pub mod controls;
pub mod correspondence;
pub mod demo;
pub mod demo_assets;
pub mod export;
pub mod import;
pub mod limits;
pub mod locomotion;
pub mod markers;
pub mod math;
pub mod measures;
pub mod mesh;
pub mod pca;
pub mod pipeline;
pub mod report;
pub mod skeleton;
pub mod transfer;
