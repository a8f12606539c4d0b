//! Motion Analogies: transfer a motion between characters of different morphologies.
//!
//! Layering rule: `core` <- `render` <- `ui` <- `app`. `core` is motion only (glam +
//! nalgebra); it never depends on the UI, the GPU or threads of its own.
pub mod core;
