//! The orbit camera of the viewport, in metres, Y up (the core's world). Orbit turns
//! about `target`, pan moves it in the view plane, zoom scales `distance`.

use glam::{Mat4, Vec2, Vec3};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrbitCamera {
    pub target: Vec3,
    pub distance: f32,
    /// Turn about +Y in radians; 0 looks down −Z from +Z.
    pub yaw: f32,
    /// Elevation in radians, positive looking down.
    pub pitch: f32,
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        OrbitCamera {
            target: Vec3::new(0.0, 0.8, 0.0),
            distance: 5.0,
            yaw: 0.6,
            pitch: 0.3,
            fov_y: 40f32.to_radians(),
        }
    }
}

const MAX_PITCH: f32 = 1.5;

impl OrbitCamera {
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(sy * cp, sp, cy * cp)
    }

    pub fn view_from_world(&self) -> Mat4 {
        Mat4::look_at_rh(self.eye(), self.target, Vec3::Y)
    }

    /// wgpu clip space (depth 0..1).
    pub fn clip_from_world(&self, aspect: f32) -> Mat4 {
        let near = (self.distance * 0.01).max(0.005);
        let far = self.distance * 50.0 + 10.0;
        Mat4::perspective_rh(self.fov_y, aspect.max(1e-3), near, far) * self.view_from_world()
    }

    /// Drag by `delta` pixels: orbit.
    pub fn orbit(&mut self, delta: Vec2) {
        self.yaw -= delta.x * 0.008;
        self.pitch = (self.pitch + delta.y * 0.008).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Drag by `delta` pixels in a view `height_px` tall: the point under the pointer
    /// stays under it (at the target's depth).
    pub fn pan(&mut self, delta: Vec2, height_px: f32) {
        let view = self.view_from_world();
        let right = view.row(0).truncate();
        let up = view.row(1).truncate();
        let metres_per_px = 2.0 * self.distance * (self.fov_y * 0.5).tan() / height_px.max(1.0);
        self.target += (-delta.x * right + delta.y * up) * metres_per_px;
    }

    /// Scroll by `steps` (positive zooms in).
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * (-steps * 0.1).exp()).clamp(0.05, 500.0);
    }

    /// This camera scaled by `k` about the world origin (on the ground under the
    /// characters): a point `p` seen by `self` appears where `k p` appears to the scaled
    /// camera. A pane of the split view sees its character through the shared camera
    /// scaled by the character's size, so that a dog fills its pane as a human fills his.
    #[must_use]
    pub fn scaled(&self, k: f32) -> OrbitCamera {
        OrbitCamera {
            target: self.target * k,
            distance: self.distance * k,
            ..*self
        }
    }

    /// Looks at the box `min..max` so all of it fits a view of `aspect` (width/height).
    pub fn frame(&mut self, min: Vec3, max: Vec3, aspect: f32) {
        if !(min.is_finite() && max.is_finite()) || min.cmpgt(max).any() {
            return;
        }
        self.target = 0.5 * (min + max);
        // Half extents of the box as this view sees it: across, deep, and up.
        let e = (0.5 * (max - min)).max(Vec3::splat(0.05));
        let (sy, cy) = (self.yaw.sin().abs(), self.yaw.cos().abs());
        let (sp, cp) = (self.pitch.sin().abs(), self.pitch.cos().abs());
        let across = e.x * cy + e.z * sy;
        let deep = e.x * sy + e.z * cy;
        let up = e.y * cp + deep * sp;
        let tan_y = (self.fov_y * 0.5).tan();
        let tan_x = tan_y * aspect.max(0.05);
        self.distance = (across / tan_x).max(up / tan_y) * 1.3 + deep;
    }

    /// Screen position in pixels (origin top-left) of a world point, with its depth
    /// (view-space distance); `None` behind the camera.
    pub fn project(&self, point: Vec3, size_px: Vec2) -> Option<(Vec2, f32)> {
        let clip = self.clip_from_world(size_px.x / size_px.y) * point.extend(1.0);
        if clip.w <= 1e-6 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        let screen = Vec2::new(
            (ndc.x + 1.0) * 0.5 * size_px.x,
            (1.0 - ndc.y) * 0.5 * size_px.y,
        );
        Some((screen, clip.w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_projects_to_the_centre_and_framing_keeps_the_box_in_view() {
        let mut cam = OrbitCamera::default();
        let size = Vec2::new(800.0, 600.0);
        let (p, _) = cam.project(cam.target, size).unwrap();
        assert!((p - size * 0.5).length() < 1e-3, "{p}");
        cam.frame(Vec3::new(-3.0, 0.0, -1.0), Vec3::new(3.0, 2.0, 1.0), 0.5);
        let size = Vec2::new(300.0, 600.0);
        for corner in [Vec3::new(-3.0, 0.0, -1.0), Vec3::new(3.0, 2.0, 1.0)] {
            let (p, _) = cam.project(corner, size).unwrap();
            assert!(
                p.x >= 0.0 && p.x <= size.x && p.y >= 0.0 && p.y <= size.y,
                "{p}"
            );
        }
    }

    #[test]
    fn a_scaled_camera_sees_the_scaled_point_where_the_camera_saw_the_point() {
        let mut cam = OrbitCamera::default();
        cam.orbit(Vec2::new(35.0, -12.0));
        let size = Vec2::new(640.0, 480.0);
        let p = Vec3::new(0.3, 1.1, -0.4);
        let (seen, _) = cam.project(p, size).unwrap();
        let small = cam.scaled(0.4);
        let (seen_small, _) = small.project(0.4 * p, size).unwrap();
        assert!((seen - seen_small).length() < 1e-2, "{seen} {seen_small}");
        // The unscaled point is elsewhere for the scaled camera.
        let (elsewhere, _) = small.project(p, size).unwrap();
        assert!((seen - elsewhere).length() > 10.0, "{seen} {elsewhere}");
        let back = small.scaled(1.0 / 0.4);
        assert!((back.target - cam.target).length() < 1e-5);
        assert!((back.distance - cam.distance).abs() < 1e-5);
    }

    #[test]
    fn panning_moves_the_scene_with_the_pointer() {
        let mut cam = OrbitCamera::default();
        let size = Vec2::new(800.0, 600.0);
        let point = cam.target;
        let (before, _) = cam.project(point, size).unwrap();
        cam.pan(Vec2::new(40.0, -25.0), size.y);
        let (after, _) = cam.project(point, size).unwrap();
        assert!(
            (after - before - Vec2::new(40.0, -25.0)).length() < 0.5,
            "{before} {after}"
        );
    }
}
