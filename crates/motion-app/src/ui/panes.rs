//! The viewport's panes: one view of every figure, or A' and B' apart (side by side,
//! or B' with an A' inset) over the one timeline. All panes see through the session's
//! one camera, scaled about the ground origin by their character's size against the
//! largest in view (`OrbitCamera::scaled`): an orbit or zoom in either pane turns and
//! zooms both alike, and each character fills its own pane whatever its size.

use crate::render::OrbitCamera;
use crate::state::scene::{self, Figure};
use crate::state::session::PaneLayout;
use eframe::egui::{self, Rect};
use glam::Vec3;

/// Where a pane goes and which figures it shows, left to right.
#[derive(Clone, Debug, PartialEq)]
pub struct PaneSpec {
    pub rect: Rect,
    pub figures: Vec<Figure>,
}

/// The inset's share of the viewport's width and height (picture in picture).
const INSET_FRACTION: f32 = 0.34;

pub fn pane_specs(layout: PaneLayout, rect: Rect, show_examples: bool) -> Vec<PaneSpec> {
    let order = scene::figure_order(show_examples);
    let (source, target): (Vec<Figure>, Vec<Figure>) =
        order.iter().copied().partition(|f| f.is_source());
    match layout {
        PaneLayout::Single => vec![PaneSpec {
            rect,
            figures: order,
        }],
        PaneLayout::SideBySide => {
            let (left, right) = rect.split_left_right_at_fraction(0.5);
            vec![
                PaneSpec {
                    rect: left,
                    figures: source,
                },
                PaneSpec {
                    rect: right,
                    figures: target,
                },
            ]
        }
        PaneLayout::PictureInPicture => {
            let size = rect.size() * INSET_FRACTION;
            let inset =
                Rect::from_min_size(rect.right_top() + egui::vec2(-size.x - 8.0, 8.0), size);
            vec![
                PaneSpec {
                    rect,
                    figures: target,
                },
                PaneSpec {
                    rect: inset,
                    figures: source,
                },
            ]
        }
    }
}

/// Each pane's scale of the shared camera: its character's size (`body_size_m`, the
/// largest of its figures) against the largest of all panes; 1 for a single view.
pub fn pane_scales(layout: PaneLayout, body_size_m: &[f32]) -> Vec<f32> {
    let largest = body_size_m.iter().copied().fold(0.0f32, f32::max);
    body_size_m
        .iter()
        .map(|&s| {
            if layout.is_split() && largest > 0.0 && s > 0.0 {
                s / largest
            } else {
                1.0
            }
        })
        .collect()
}

/// The shared camera framed so that every pane shows all of its figures: the panes'
/// bounds brought to the shared camera's scale (divided by their scale) and joined.
pub fn frame_panes(camera: &mut OrbitCamera, bounds: &[(Vec3, Vec3, f32)], aspect: f32) -> bool {
    let (mut min, mut max) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for &(lo, hi, k) in bounds {
        if lo.is_finite() && hi.is_finite() && k > 0.0 {
            min = min.min(lo / k);
            max = max.max(hi / k);
        }
    }
    if !(min.is_finite() && max.is_finite()) {
        return false;
    }
    camera.frame(min, max, aspect);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_layouts_put_a_prime_and_b_prime_in_panes_of_their_own() {
        let rect = Rect::from_min_size(egui::pos2(10.0, 20.0), egui::vec2(800.0, 500.0));
        let single = pane_specs(PaneLayout::Single, rect, false);
        assert_eq!(single.len(), 1);
        assert_eq!(single[0].figures, vec![Figure::SourceNew, Figure::Result]);
        let side = pane_specs(PaneLayout::SideBySide, rect, true);
        assert_eq!(side[0].figures, vec![Figure::Source, Figure::SourceNew]);
        assert_eq!(side[1].figures, vec![Figure::Result, Figure::Target]);
        assert_eq!(side[0].rect.right(), side[1].rect.left());
        assert_eq!(side[0].rect.width(), 400.0);
        let pip = pane_specs(PaneLayout::PictureInPicture, rect, false);
        assert_eq!(pip[0].rect, rect);
        assert_eq!(pip[0].figures, vec![Figure::Result]);
        assert_eq!(pip[1].figures, vec![Figure::SourceNew]);
        assert!(rect.contains_rect(pip[1].rect) && pip[1].rect.width() < 300.0);
    }

    #[test]
    fn the_smaller_character_is_seen_through_a_smaller_camera() {
        assert_eq!(
            pane_scales(PaneLayout::SideBySide, &[1.6, 0.4]),
            vec![1.0, 0.25]
        );
        assert_eq!(pane_scales(PaneLayout::Single, &[0.4]), vec![1.0]);
        let mut cam = OrbitCamera::default();
        let bounds = [
            (Vec3::new(-0.2, 0.0, -0.2), Vec3::new(0.2, 1.6, 0.2), 1.0),
            (Vec3::new(-0.1, 0.0, -0.3), Vec3::new(0.1, 0.4, 0.3), 0.25),
        ];
        assert!(frame_panes(&mut cam, &bounds, 0.8));
        // The dog's box, scaled up fourfold, is the taller and deeper: both fit.
        let size = glam::Vec2::new(400.0, 500.0);
        for (lo, hi, k) in bounds {
            let pane = cam.scaled(k);
            for corner in [lo, hi] {
                let (p, _) = pane.project(corner, size).unwrap();
                assert!(p.x >= 0.0 && p.x <= size.x && p.y >= 0.0 && p.y <= size.y);
            }
        }
    }
}
