//! What the viewport says over its panes: each figure's name over its head, the
//! selection, the first-run hint, the constraint preview. Painted with egui over the
//! panes' 3D images.

use crate::state::scene::{Figure, Pickable};
use crate::state::{AppState, Command};
use eframe::egui::{self, Ui};
use glam::Vec2;

/// What the viewport says over its panes: the selection, the first-run hint, the
/// constraint preview.
pub(super) fn overlays_ui(
    ui: &mut Ui,
    state: &AppState,
    rect: egui::Rect,
    pickables: &[Pickable],
    previewing: bool,
    out: &mut Vec<Command>,
) {
    if let Some(sel) = state.selection().pick() {
        if let Some(p) = pickables.iter().find(|p| p.pick == sel) {
            let text = format!("Selected: {}", p.name);
            ui.painter().text(
                rect.left_top() + egui::vec2(8.0, 8.0),
                egui::Align2::LEFT_TOP,
                text,
                egui::FontId::proportional(14.0),
                ui.visuals().strong_text_color(),
            );
        }
    }
    if state.project().slots_empty() && !state.jobs().is_loading() {
        first_run_hint_ui(ui, rect, out);
    }
    if previewing {
        ui.painter().text(
            rect.left_bottom() + egui::vec2(8.0, -8.0),
            egui::Align2::LEFT_BOTTOM,
            "Previewing the selected pose constraint: re-solve to apply it",
            egui::FontId::proportional(14.0),
            ui.visuals().warn_fg_color,
        );
    }
}

/// An empty viewport says how to begin: drop clips, or open a demo.
fn first_run_hint_ui(ui: &mut Ui, rect: egui::Rect, out: &mut Vec<Command>) {
    let hint = egui::Rect::from_center_size(rect.center(), egui::vec2(520.0, 230.0));
    let mut child = ui.new_child(egui::UiBuilder::new().max_rect(hint));
    egui::Frame::popup(child.style()).show(&mut child, |ui| {
        ui.vertical_centered(|ui| {
            ui.heading("Motion Analogies: make B do what A' does");
            ui.label(
                "Drag three clips into the window (BVH, glTF or FBX): A, the source character's \
                 example motion; A', its new motion; B, the target character.",
            );
            ui.add_space(6.0);
            ui.label("Or open a demo:");
            ui.horizontal_wrapped(|ui| {
                for case in motion_engine::demo::CASES {
                    if ui.button(format!("Open demo {case}")).clicked() {
                        out.push(Command::LoadDemo(case.to_owned()));
                    }
                }
            });
        });
    });
}

/// Each figure's name over its head: what A, A', B and B' are, on the screen.
pub(super) fn figure_labels_ui(
    ui: &Ui,
    rect: egui::Rect,
    camera: &crate::render::OrbitCamera,
    size: Vec2,
    labels: &[(Figure, glam::Vec3)],
    solved: bool,
) {
    for (figure, at) in labels {
        let Some((screen, _)) = camera.project(*at, size) else {
            continue;
        };
        let pos = rect.left_top() + egui::vec2(screen.x, screen.y);
        if !rect.contains(pos) {
            continue;
        }
        let text = match figure {
            Figure::Source => "A: source example",
            Figure::SourceNew => "A': source, new motion",
            Figure::Result if solved => "B': result (B doing A')",
            Figure::Result => "B (not solved yet)",
            Figure::Target => "B: target example",
        };
        let color = match figure {
            Figure::SourceNew => egui::Color32::from_rgb(120, 170, 240),
            Figure::Result => egui::Color32::from_rgb(240, 150, 90),
            _ => egui::Color32::from_gray(200),
        };
        let galley =
            ui.painter()
                .layout_no_wrap(text.to_owned(), egui::FontId::proportional(16.0), color);
        let r = egui::Align2::CENTER_BOTTOM.anchor_size(pos, galley.size());
        ui.painter().rect_filled(
            r.expand2(egui::vec2(6.0, 2.0)),
            4.0,
            egui::Color32::from_black_alpha(150),
        );
        ui.painter().galley(r.min, galley, color);
    }
}

/// Marks ringed in the viewport at once.
const SHOWN_MARKS: usize = 3;

/// The colour of a mark of `kind`, on the timeline and in the viewport.
pub(super) fn mark_color(kind: motion_engine::curves::MarkKind) -> egui::Color32 {
    use motion_engine::curves::MarkKind;
    match kind {
        MarkKind::Sliding => egui::Color32::from_rgb(235, 70, 60),
        MarkKind::FastTurn => egui::Color32::from_rgb(220, 90, 230),
        MarkKind::BeyondRange => egui::Color32::from_rgb(240, 200, 40),
    }
}

/// On B', a ring round each joint that a mark of the current frame names (a sliding
/// foot, a joint turning too fast, one beyond B's range), with what is off: the three
/// most severe, so that the labels stay readable. Shown for the last finished solve
/// only (a streaming iterate has no measures yet).
pub(super) fn result_marks_ui(
    ui: &Ui,
    state: &AppState,
    rect: egui::Rect,
    camera: &crate::render::OrbitCamera,
    size: Vec2,
    pickables: &[Pickable],
) {
    let solve = state.solve();
    let Some(curves) = solve.last_solve().map(|s| &s.curves) else {
        return;
    };
    if state.is_solving() {
        return;
    }
    let frame = state.current_frame();
    let shown = curves.worst_at(frame, SHOWN_MARKS);
    let total = curves.marks_at(frame).count();
    // What is off, listed at the pane's bottom left (labels by the joints would
    // overlap on a small figure); each line in its ring's colour.
    let mut line = rect.left_bottom() + egui::vec2(8.0, -8.0);
    if total > shown.len() {
        ui.painter().text(
            line,
            egui::Align2::LEFT_BOTTOM,
            format!(
                "and {} more marks at this frame (the timeline lists them)",
                total - shown.len()
            ),
            egui::FontId::proportional(12.0),
            egui::Color32::from_gray(190),
        );
        line.y -= 16.0;
    }
    for m in shown.iter().rev() {
        ui.painter().text(
            line,
            egui::Align2::LEFT_BOTTOM,
            format!("B' {}", m.describe(curves.fps)),
            egui::FontId::proportional(13.0),
            mark_color(m.kind),
        );
        line.y -= 16.0;
    }
    for m in shown {
        let at = pickables.iter().find(|p| {
            p.pick.figure == Figure::Result
                && p.pick.kind == crate::state::scene::PickKind::Joint(m.joint)
        });
        let Some((screen, _)) = at.and_then(|p| camera.project(p.position, size)) else {
            continue;
        };
        let pos = rect.left_top() + egui::vec2(screen.x, screen.y);
        if !rect.contains(pos) {
            continue;
        }
        let color = mark_color(m.kind);
        ui.painter()
            .circle_stroke(pos, 11.0, egui::Stroke::new(2.5, color));
    }
}
