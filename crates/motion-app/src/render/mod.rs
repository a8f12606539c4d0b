//! The viewport's GPU side: wgpu only. It reads core types (skeletons, clips, meshes,
//! markers) and turns them into triangles and lines; it knows nothing of egui panels.
//! `scene` and `camera` are plain CPU code (tested headless); `viewport` owns the
//! pipelines, kept in egui_wgpu's callback resources.
pub mod camera;
pub mod scene;
pub mod viewport;

pub use camera::OrbitCamera;
pub use scene::{SceneGeometry, SceneStyle};
pub use viewport::{ViewportCallback, ViewportRenderer};
