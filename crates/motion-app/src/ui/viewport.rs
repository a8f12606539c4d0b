//! The 3D viewport: A' and B' side by side (and the examples A and B when asked),
//! orbit (drag), pan (right or middle drag, or Shift+drag), zoom (scroll), frame all
//! (F); a click picks a marker or joint, named in a tooltip; in pairing mode two clicks
//! make a manual pair.

use crate::app::scene::{self, Figure, FigureInput, Pick, PickKind, Pickable, SceneInput};
use crate::app::session::Slot;
use crate::app::{App, Command};
use crate::render::scene::SceneStyle;
use crate::render::ViewportCallback;
use eframe::egui::{self, Sense, Ui};
use eframe::egui_wgpu;
use glam::Vec2;
use motion_engine::correspondence::ManualPair;
use std::sync::Arc;

#[derive(Default)]
pub struct ViewportState {
    pub rect: Option<egui::Rect>,
    pub pickables: Vec<Pickable>,
    /// Vertices drawn last frame (lit, lines): for tests.
    pub vertex_counts: (usize, usize),
}

fn figure_inputs<'a>(
    app: &'a App,
    preview: Option<&'a motion_engine::clip::Clip>,
) -> Vec<FigureInput<'a>> {
    let mut out = Vec::new();
    for figure in scene::figure_order(app.session.view.show_examples) {
        let (slot, color) = match figure {
            Figure::Source => (Slot::Source, SceneStyle::EXAMPLE),
            Figure::SourceNew => (Slot::SourceNew, SceneStyle::SOURCE),
            Figure::Result => (Slot::Target, SceneStyle::TARGET),
            Figure::Target => (Slot::Target, SceneStyle::EXAMPLE),
        };
        let loaded = app.slots[slot.index()].as_ref();
        let shown = match figure {
            // B' while there is one (or the constraint preview of it), else B.
            Figure::Result => preview.or(app.result_clip.as_deref()),
            _ => None,
        };
        let Some(clip) = shown.or(loaded.map(|l| &*l.clip)) else {
            continue;
        };
        // `prepare_scene` skips markers that do not fit the clip's skeleton.
        let (markers, body_root) = scene::figure_markers(app.prepared.as_deref(), figure);
        out.push(FigureInput {
            figure,
            clip,
            time_secs: if figure == Figure::Result && preview.is_some() {
                0.0
            } else {
                app.time_secs
            },
            markers,
            body_root: body_root.min(clip.skeleton.len().saturating_sub(1)),
            scale_m: loaded.map_or(1.0, |l| l.body_scale_m as f32),
            color,
        });
    }
    out
}

fn pair_click(app: &App, pick: Pick, out: &mut Vec<Command>) {
    let (Some(p), PickKind::Marker(i)) = (app.prepared.as_ref(), pick.kind) else {
        return;
    };
    if pick.figure.is_source() {
        out.push(Command::PairSource(Some(i)));
        return;
    }
    let Some(j) = app.pending_pair_source else {
        return;
    };
    let pair = ManualPair {
        target: p.target.markers.markers[i].name.clone(),
        source: p.source.markers.markers[j].name.clone(),
        sign: None,
        gain: None,
    };
    out.push(Command::PairSource(None));
    out.push(Command::edit("add pair", move |d| {
        d.pairs.retain(|q| q.target != pair.target);
        d.pairs.push(pair);
    }));
}

pub fn viewport_ui(ui: &mut Ui, app: &mut App, out: &mut Vec<Command>) {
    let rect = ui.available_rect_before_wrap();
    let response = ui.allocate_rect(rect, Sense::click_and_drag());
    let ppp = ui.ctx().pixels_per_point();
    let size = Vec2::new(rect.width().max(1.0), rect.height().max(1.0));
    let preview = scene::constraint_preview(app);
    let prepared = {
        let figures = figure_inputs(app, preview.as_ref());
        let input = SceneInput {
            figures,
            correspondence: app.prepared.as_ref().map(|p| &p.correspondence),
            show_markers: app.session.view.show_markers,
            show_pair_lines: app.session.view.show_pair_lines,
            follow: app.session.view.follow,
            selection: app.selection,
            pending_pair_source: app.pending_pair_source,
        };
        scene::prepare_scene(&input)
    };
    let camera = &mut app.session.camera;
    if app.ui_state.frame_all_requested && !prepared.geometry.is_empty() {
        app.ui_state.frame_all_requested = false;
        camera.frame(
            prepared.geometry.min,
            prepared.geometry.max,
            size.x / size.y,
        );
    }
    let shift = ui.input(|i| i.modifiers.shift);
    if response.dragged_by(egui::PointerButton::Secondary)
        || response.dragged_by(egui::PointerButton::Middle)
        || (shift && response.dragged_by(egui::PointerButton::Primary))
    {
        let d = response.drag_delta();
        camera.pan(Vec2::new(d.x, d.y), size.y);
    } else if response.dragged_by(egui::PointerButton::Primary) {
        let d = response.drag_delta();
        camera.orbit(Vec2::new(d.x, d.y));
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            camera.zoom(scroll / 50.0);
        }
    }
    let camera = *camera;
    let local = |p: egui::Pos2| Vec2::new(p.x - rect.left(), p.y - rect.top());
    let hovered = response
        .hover_pos()
        .and_then(|p| scene::pick_at(&prepared.pickables, &camera, size, local(p), 10.0));
    if response.clicked() {
        let picked = response
            .interact_pointer_pos()
            .and_then(|p| scene::pick_at(&prepared.pickables, &camera, size, local(p), 10.0))
            .map(|i| prepared.pickables[i].pick);
        if let (true, Some(pick)) = (app.ui_state.pairing, picked) {
            pair_click(app, pick, out);
        }
        out.push(Command::Select(picked));
    }
    if let Some(i) = hovered {
        response
            .clone()
            .on_hover_text_at_pointer(&prepared.pickables[i].name);
    }
    let size_px = [
        (rect.width() * ppp).round().max(1.0) as u32,
        (rect.height() * ppp).round().max(1.0) as u32,
    ];
    let eye_dir = (camera.eye() - camera.target).normalize_or_zero();
    let light_dir = (eye_dir + glam::Vec3::new(0.4, 1.0, 0.2)).normalize_or_zero();
    app.ui_state.viewport.vertex_counts =
        (prepared.geometry.lit.len(), prepared.geometry.lines.len());
    let callback = ViewportCallback {
        geometry: Arc::new(prepared.geometry),
        clip_from_world: camera.clip_from_world(size.x / size.y),
        light_dir,
        size_px,
    };
    ui.painter()
        .add(egui_wgpu::Callback::new_paint_callback(rect, callback));
    if let Some(sel) = app.selection {
        if let Some(p) = prepared.pickables.iter().find(|p| p.pick == sel) {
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
    if preview.is_some() {
        ui.painter().text(
            rect.left_bottom() + egui::vec2(8.0, -8.0),
            egui::Align2::LEFT_BOTTOM,
            "Previewing the selected pose constraint: re-solve to apply it",
            egui::FontId::proportional(14.0),
            ui.visuals().warn_fg_color,
        );
    }
    app.ui_state.viewport.rect = Some(rect);
    app.ui_state.viewport.pickables = prepared.pickables;
}
