//! The timeline: play/pause (Space), step (←/→), loop, speed, frame and time readout,
//! a scrubber with the pose-constraint keyframes drawn on it, and under it the last
//! solve's curves and marks (`curves`).

use crate::state::{AppState, Command};
use eframe::egui::{self, Color32, Sense, Ui};

pub fn timeline_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    let fps = state.fps();
    let duration = state.duration_secs();
    let last_frame = (duration * fps).round() as usize;
    let frame = state.current_frame();
    let time_secs = state.playback().time_secs();
    ui.horizontal(|ui| {
        let label = if state.playback().is_playing() {
            "Pause"
        } else {
            "Play"
        };
        if ui.button(label).on_hover_text("Space").clicked() {
            out.push(Command::TogglePlay);
        }
        if ui
            .button("<")
            .on_hover_text("Previous frame (Left arrow)")
            .clicked()
        {
            out.push(Command::Seek((frame as f64 - 1.0).max(0.0) / fps));
        }
        if ui
            .button(">")
            .on_hover_text("Next frame (Right arrow)")
            .clicked()
        {
            out.push(Command::Seek((frame + 1) as f64 / fps));
        }
        let mut view = state.project().view().clone();
        ui.checkbox(&mut view.looping, "Loop");
        ui.checkbox(&mut view.show_curves, "Curves").on_hover_text(
            "Under the timeline: each foot's height and contacts, the body's speed and the \
             fastest-turning joint, B' coloured and B grey, with marks where B' is off",
        );
        let speed = ui.label("Speed");
        ui.add(
            egui::DragValue::new(&mut view.speed)
                .range(0.05..=4.0)
                .speed(0.01)
                .suffix("×"),
        )
        .labelled_by(speed.id);
        if view != *state.project().view() {
            out.push(Command::SetView(view));
        }
        ui.separator();
        ui.monospace(format!(
            "frame {frame:>4} / {last_frame}   {:>6.2} s / {:.2} s",
            time_secs, duration
        ));
    });
    let width = ui.available_width();
    let (rect, response) = ui.allocate_exact_size(egui::vec2(width, 22.0), Sense::click_and_drag());
    let response = response.on_hover_text("Drag to scrub; diamonds are pose constraints");
    let painter = ui.painter_at(rect);
    let track = rect.shrink2(egui::vec2(6.0, 8.0));
    painter.rect_filled(track, 2.0, ui.visuals().widgets.inactive.bg_fill);
    let x_of = |f: f64| {
        if last_frame == 0 {
            track.left()
        } else {
            track.left() + (f / last_frame as f64) as f32 * track.width()
        }
    };
    for (i, c) in state.project().document().constraints.iter().enumerate() {
        let x = x_of(c.frame as f64);
        let selected = state.selection().constraint() == Some(i);
        let color = if selected {
            Color32::from_rgb(255, 230, 60)
        } else {
            Color32::from_rgb(230, 140, 50)
        };
        let cy = rect.center().y;
        let pts = vec![
            egui::pos2(x, cy - 7.0),
            egui::pos2(x + 5.0, cy),
            egui::pos2(x, cy + 7.0),
            egui::pos2(x - 5.0, cy),
        ];
        painter.add(egui::Shape::convex_polygon(pts, color, egui::Stroke::NONE));
    }
    let head = x_of(time_secs * fps);
    painter.line_segment(
        [
            egui::pos2(head, rect.top()),
            egui::pos2(head, rect.bottom()),
        ],
        egui::Stroke::new(2.0, Color32::from_rgb(90, 170, 255)),
    );
    if let Some(p) = response.interact_pointer_pos() {
        if response.clicked() || response.dragged() {
            let u = ((p.x - track.left()) / track.width()).clamp(0.0, 1.0) as f64;
            let f = (u * last_frame as f64).round();
            out.push(Command::Seek(f / fps));
        }
    }
    if state.project().view().show_curves {
        let axis = super::curves::TimeAxis {
            left: track.left(),
            width: track.width(),
            duration_secs: last_frame as f64 / fps,
        };
        super::curves::curves_ui(ui, state, axis, time_secs, out);
    }
}
