//! The 3D viewport: A' and B' side by side (and the examples A and B when asked), in
//! one view or in panes of their own (`panes`); orbit (drag), pan (right or middle
//! drag, or Shift+drag), zoom (scroll), frame all (F); a click picks a marker or
//! joint, named in a tooltip; in pairing mode two clicks make a manual pair.

use super::UiState;
use crate::render::scene::SceneStyle;
use crate::render::ViewportCallback;
use crate::state::scene::{
    self, Figure, FigureInput, Pick, PickKind, Pickable, PreparedScene, SceneInput,
};
use crate::state::session::Slot;
use crate::state::{AppState, Command};
use eframe::egui::{self, Sense, Ui};
use eframe::egui_wgpu;
use glam::Vec2;
use motion_engine::correspondence::ManualPair;
use std::sync::Arc;

/// What the viewport laid out and drew last frame (for tooltips, the next frame's
/// hover, and tests).
#[derive(Default)]
pub struct ViewportState {
    pub rect: Option<egui::Rect>,
    /// Every pane's pickables, each in its pane's world (seen through `PaneView::camera`).
    pub pickables: Vec<Pickable>,
    /// Vertices drawn last frame (lit, lines), all panes together: for tests.
    pub vertex_counts: (usize, usize),
    /// Correspondence lines drawn last frame.
    pub pair_lines: usize,
    /// What the pointer was over last frame (its pair lines show this frame).
    pub hovered: Option<Pick>,
    /// The rotation gizmo drawn last frame.
    pub gizmo: Option<super::gizmo::Gizmo>,
    /// The panes drawn last frame: one for a single view, two for the split view.
    pub panes: Vec<PaneView>,
}

/// One pane as drawn last frame.
#[derive(Clone, Debug)]
pub struct PaneView {
    pub rect: egui::Rect,
    /// The figures drawn in it, left to right.
    pub figures: Vec<Figure>,
    /// The camera it was seen through: the shared camera scaled to its character.
    pub camera: crate::render::OrbitCamera,
    /// Vertices drawn (lit, lines).
    pub vertex_counts: (usize, usize),
}

fn figure_inputs<'a>(
    state: &'a AppState,
    preview: Option<&'a motion_engine::clip::Clip>,
    figures: &[Figure],
) -> Vec<FigureInput<'a>> {
    let mut out = Vec::new();
    let solve = state.solve();
    for &figure in figures {
        let (slot, color) = match figure {
            Figure::Source => (Slot::Source, SceneStyle::EXAMPLE),
            Figure::SourceNew => (Slot::SourceNew, SceneStyle::SOURCE),
            Figure::Result => (Slot::Target, SceneStyle::TARGET),
            Figure::Target => (Slot::Target, SceneStyle::EXAMPLE),
        };
        let loaded = state.project().slot(slot);
        let parts = solve.eigen().map(|e| {
            if figure.is_source() {
                &e.body_parts.source
            } else {
                &e.body_parts.target
            }
        });
        let shown = match figure {
            // B' while there is one (or the constraint preview of it), else B.
            Figure::Result => preview.or(solve.result_clip().map(|c| &**c)),
            _ => None,
        };
        let Some(clip) = shown.or(loaded.map(|l| &*l.clip)) else {
            continue;
        };
        // `prepare_scene` skips markers that do not fit the clip's skeleton.
        let (markers, body_root) = scene::figure_markers(solve.prepared().map(|p| &**p), figure);
        out.push(FigureInput {
            figure,
            clip,
            time_secs: if figure == Figure::Result && preview.is_some() {
                0.0
            } else {
                state.playback().time_secs()
            },
            markers,
            body_root: body_root.min(clip.skeleton.len().saturating_sub(1)),
            scale_m: loaded.map_or(1.0, |l| l.body_scale_m as f32),
            color,
            body: loaded.and_then(|l| l.body.as_deref()),
            part_colors: parts.filter(|p| p.len() == clip.skeleton.len()).map(|p| {
                p.iter()
                    .map(|&part| scene::part_color(part, color))
                    .collect()
            }),
        });
    }
    out
}

fn pair_click(state: &AppState, pick: Pick, out: &mut Vec<Command>) {
    let (Some(p), PickKind::Marker(i)) = (state.solve().prepared(), pick.kind) else {
        return;
    };
    if pick.figure.is_source() {
        out.push(Command::PairSource(Some(i)));
        return;
    }
    let Some(j) = state.selection().pending_pair_source() else {
        return;
    };
    let pair = ManualPair {
        target: p.target().markers.markers[i].name.clone(),
        source: p.source().markers.markers[j].name.clone(),
        sign: None,
        gain: None,
    };
    out.push(Command::PairSource(None));
    out.push(Command::edit("add pair", move |d| {
        d.pairs.retain(|q| q.target != pair.target);
        d.pairs.push(pair);
    }));
}

/// One pane's scene, prepared before the panes take their input.
struct Pane {
    rect: egui::Rect,
    size: Vec2,
    prepared: PreparedScene,
    /// The pane's scale of the shared camera (`panes::pane_scales`).
    scale: f32,
    /// Whether B' is in this pane (its gizmo is).
    has_result: bool,
}

pub fn viewport_ui(ui: &mut Ui, state: &AppState, ui_state: &mut UiState, out: &mut Vec<Command>) {
    let rect = ui.available_rect_before_wrap();
    ui.allocate_rect(rect, Sense::hover());
    let preview = scene::constraint_preview(state);
    let panes = prepare_panes(state, ui_state, preview.as_ref(), rect);
    // The camera of this frame: the state's, framed or moved by this frame's input; a
    // change goes back as a command (and so into the autosave).
    let mut camera = *state.project().camera();
    let framed = state.project().frame_all_requested()
        && panes.iter().any(|p| !p.prepared.geometry.is_empty());
    if framed {
        let bounds: Vec<_> = panes
            .iter()
            .filter(|p| !p.prepared.geometry.is_empty())
            .map(|p| (p.prepared.geometry.min, p.prepared.geometry.max, p.scale))
            .collect();
        super::panes::frame_panes(&mut camera, &bounds, panes[0].size.x / panes[0].size.y);
    }
    let mut hovered = None;
    let mut gizmo = None;
    let mut drawn = Vec::new();
    let mut pickables = Vec::new();
    let mut pair_lines = 0;
    for (index, pane) in panes.into_iter().enumerate() {
        let done = pane_ui(
            ui,
            state,
            ui_state,
            (index, pane),
            &mut camera,
            preview.as_ref(),
            out,
        );
        hovered = hovered.or(done.hovered);
        gizmo = gizmo.or(done.gizmo);
        pair_lines += done.pair_lines;
        pickables.extend(done.pickables);
        drawn.push(done.view);
    }
    if framed {
        out.push(Command::Framed(camera));
    } else if camera != *state.project().camera() {
        out.push(Command::SetCamera(camera));
    }
    let counts = drawn.iter().fold((0, 0), |(l, n), p| {
        (l + p.vertex_counts.0, n + p.vertex_counts.1)
    });
    ui_state.viewport.hovered = hovered;
    ui_state.viewport.pair_lines = pair_lines;
    ui_state.viewport.vertex_counts = counts;
    if let Some((g, ring_hovered)) = &gizmo {
        let axes = state
            .project()
            .slot(Slot::Target)
            .and_then(|l| l.clip.skeleton.joints.get(g.joint))
            .map(|j| j.rotation_channel_axes())
            .unwrap_or_default();
        let active = ui_state.gizmo_drag.map(|d| d.channel);
        super::gizmo::paint(ui.painter(), g, &axes, active, *ring_hovered);
    }
    ui_state.viewport.gizmo = gizmo.map(|(g, _)| g);
    super::overlays::overlays_ui(ui, state, rect, &pickables, preview.is_some(), out);
    ui_state.viewport.rect = Some(rect);
    ui_state.viewport.pickables = pickables;
    ui_state.viewport.panes = drawn;
}

/// The panes of the view and their scenes, each with its scale of the shared camera.
fn prepare_panes(
    state: &AppState,
    ui_state: &UiState,
    preview: Option<&motion_engine::clip::Clip>,
    rect: egui::Rect,
) -> Vec<Pane> {
    let view = state.project().view();
    let specs = super::panes::pane_specs(view.panes, rect, view.show_examples);
    let mut sizes = Vec::new();
    let mut panes: Vec<Pane> = specs
        .into_iter()
        .map(|spec| {
            let figures = figure_inputs(state, preview, &spec.figures);
            sizes.push(figures.iter().map(|f| f.scale_m).fold(0.0f32, f32::max));
            Pane {
                rect: spec.rect,
                size: Vec2::new(spec.rect.width().max(1.0), spec.rect.height().max(1.0)),
                prepared: prepare_pane(state, ui_state, figures),
                scale: 1.0,
                has_result: spec.figures.contains(&Figure::Result),
            }
        })
        .collect();
    for (pane, k) in panes
        .iter_mut()
        .zip(super::panes::pane_scales(view.panes, &sizes))
    {
        pane.scale = k;
    }
    panes
}

/// What a pane leaves for the viewport as a whole.
struct PaneDone {
    view: PaneView,
    pickables: Vec<Pickable>,
    hovered: Option<Pick>,
    /// B''s pane: the gizmo, and its ring under the pointer.
    gizmo: Option<(super::gizmo::Gizmo, Option<usize>)>,
    pair_lines: usize,
}

/// One pane: its input (the gizmo in B''s pane, the camera, hover and click) and its
/// drawing. `camera` is the shared camera; the pane sees it scaled.
fn pane_ui(
    ui: &Ui,
    state: &AppState,
    ui_state: &mut UiState,
    (index, mut pane): (usize, Pane),
    camera: &mut crate::render::OrbitCamera,
    preview: Option<&motion_engine::clip::Clip>,
    out: &mut Vec<Command>,
) -> PaneDone {
    let response = ui.interact(
        pane.rect,
        egui::Id::unique(("viewport pane", index)),
        Sense::click_and_drag(),
    );
    // Input turns this pane's camera; the shared camera is it unscaled.
    let mut pane_camera = camera.scaled(pane.scale);
    let mut gizmo = None;
    if pane.has_result {
        let g = pane_gizmo(state, preview, &pane, &pane_camera);
        let ring = g
            .as_ref()
            .zip(response.hover_pos())
            .and_then(|(g, p)| g.ring_at(p).map(|r| r.channel));
        super::gizmo::gizmo_drag(ui, state, ui_state, &response, g.as_ref(), out);
        gizmo = g.map(|g| (g, ring));
    }
    if camera_input(ui, ui_state, &response, &mut pane_camera, pane.size) {
        *camera = pane_camera.scaled(1.0 / pane.scale);
    }
    let pane_camera = camera.scaled(pane.scale);
    let rect = pane.rect;
    let local = |p: egui::Pos2| Vec2::new(p.x - rect.left(), p.y - rect.top());
    let pick = |p: egui::Pos2| {
        scene::pick_at(
            &pane.prepared.pickables,
            &pane_camera,
            pane.size,
            local(p),
            10.0,
        )
    };
    let mut hovered = None;
    if let Some(i) = response.hover_pos().and_then(pick) {
        response
            .clone()
            .on_hover_text_at_pointer(&pane.prepared.pickables[i].name);
        hovered = Some(pane.prepared.pickables[i].pick);
    }
    if response.clicked() {
        let picked = response
            .interact_pointer_pos()
            .and_then(pick)
            .map(|i| pane.prepared.pickables[i].pick);
        if let (true, Some(pick)) = (state.selection().is_pairing(), picked) {
            pair_click(state, pick, out);
        }
        out.push(Command::Select(picked));
    }
    let geometry = std::mem::take(&mut pane.prepared.geometry);
    let vertex_counts = (geometry.lit.len(), geometry.lines.len());
    draw_pane(ui, state, index, &pane, Arc::new(geometry), &pane_camera);
    if pane.has_result {
        super::overlays::result_marks_ui(
            ui,
            state,
            pane.rect,
            &pane_camera,
            pane.size,
            &pane.prepared.pickables,
        );
    }
    PaneDone {
        view: PaneView {
            rect: pane.rect,
            figures: pane.prepared.labels.iter().map(|(f, _)| *f).collect(),
            camera: pane_camera,
            vertex_counts,
        },
        pickables: pane.prepared.pickables,
        hovered,
        gizmo,
        pair_lines: pane.prepared.pair_lines,
    }
}

fn prepare_pane<'a>(
    state: &'a AppState,
    ui_state: &UiState,
    figures: Vec<FigureInput<'a>>,
) -> PreparedScene {
    let view = state.project().view();
    let selection = state.selection();
    let input = SceneInput {
        figures,
        correspondence: state.solve().prepared().map(|p| p.correspondence()),
        show_markers: view.show_markers || selection.is_pairing(),
        show_bones: view.show_bones,
        show_pair_lines: view.show_pair_lines,
        all_pair_lines: view.all_pair_lines,
        follow: view.follow,
        selection: selection.pick(),
        hovered: ui_state.viewport.hovered,
        pending_pair_source: selection.pending_pair_source(),
    };
    scene::prepare_scene(&input)
}

/// The gizmo of the selected joint of B' (or its constraint preview), in B''s pane.
fn pane_gizmo(
    state: &AppState,
    preview: Option<&motion_engine::clip::Clip>,
    pane: &Pane,
    camera: &crate::render::OrbitCamera,
) -> Option<super::gizmo::Gizmo> {
    state.selection().pick()?;
    let shown = preview
        .or(state.solve().result_clip().map(|c| &**c))
        .or(state.project().slot(Slot::Target).map(|l| &*l.clip))?;
    super::gizmo::gizmo(state, shown, &pane.prepared.pickables, pane.rect, camera)
}

/// Orbit (drag), pan (right or middle drag, Shift+drag) and zoom (scroll) of the
/// pane's camera; returns whether it moved.
fn camera_input(
    ui: &Ui,
    ui_state: &UiState,
    response: &egui::Response,
    camera: &mut crate::render::OrbitCamera,
    size: Vec2,
) -> bool {
    let before = *camera;
    let shift = ui.input(|i| i.modifiers.shift);
    if ui_state.gizmo_drag.is_some() {
        // The drag turns the joint, not the camera.
    } else if response.dragged_by(egui::PointerButton::Secondary)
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
    *camera != before
}

/// The pane's paint callback, its figures' names and, in a split view, its frame.
fn draw_pane(
    ui: &Ui,
    state: &AppState,
    index: usize,
    pane: &Pane,
    geometry: Arc<crate::render::scene::SceneGeometry>,
    camera: &crate::render::OrbitCamera,
) {
    let ppp = ui.ctx().pixels_per_point();
    let rect = pane.rect;
    let size_px = [
        (rect.width() * ppp).round().max(1.0) as u32,
        (rect.height() * ppp).round().max(1.0) as u32,
    ];
    let eye_dir = (camera.eye() - camera.target).normalize_or_zero();
    let light_dir = (eye_dir + glam::Vec3::new(0.4, 1.0, 0.2)).normalize_or_zero();
    let callback = ViewportCallback {
        pane: index,
        geometry,
        clip_from_world: camera.clip_from_world(pane.size.x / pane.size.y),
        light_dir,
        size_px,
    };
    ui.painter()
        .add(egui_wgpu::Callback::new_paint_callback(rect, callback));
    if state.project().view().panes.is_split() {
        ui.painter().rect_stroke(
            rect.shrink(0.5),
            0.0,
            egui::Stroke::new(1.0, ui.visuals().widgets.noninteractive.bg_stroke.color),
            egui::StrokeKind::Inside,
        );
    }
    super::overlays::figure_labels_ui(
        ui,
        rect,
        camera,
        pane.size,
        &pane.prepared.labels,
        state.solve().result_clip().is_some(),
    );
}
