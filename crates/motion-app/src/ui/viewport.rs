//! The 3D viewport: A' and B' side by side (and the examples A and B when asked),
//! orbit (drag), pan (right or middle drag, or Shift+drag), zoom (scroll), frame all
//! (F); a click picks a marker or joint, named in a tooltip; in pairing mode two clicks
//! make a manual pair.

use super::UiState;
use crate::render::scene::SceneStyle;
use crate::render::ViewportCallback;
use crate::state::scene::{self, Figure, FigureInput, Pick, PickKind, Pickable, SceneInput};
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
    pub pickables: Vec<Pickable>,
    /// Vertices drawn last frame (lit, lines): for tests.
    pub vertex_counts: (usize, usize),
    /// Correspondence lines drawn last frame.
    pub pair_lines: usize,
    /// What the pointer was over last frame (its pair lines show this frame).
    pub hovered: Option<Pick>,
    /// The rotation gizmo drawn last frame.
    pub gizmo: Option<super::gizmo::Gizmo>,
}

fn figure_inputs<'a>(
    state: &'a AppState,
    preview: Option<&'a motion_engine::clip::Clip>,
) -> Vec<FigureInput<'a>> {
    let mut out = Vec::new();
    let solve = state.solve();
    for figure in scene::figure_order(state.project().view().show_examples) {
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

pub fn viewport_ui(ui: &mut Ui, state: &AppState, ui_state: &mut UiState, out: &mut Vec<Command>) {
    let rect = ui.available_rect_before_wrap();
    let response = ui.allocate_rect(rect, Sense::click_and_drag());
    let ppp = ui.ctx().pixels_per_point();
    let size = Vec2::new(rect.width().max(1.0), rect.height().max(1.0));
    let preview = scene::constraint_preview(state);
    let view = state.project().view();
    let solve = state.solve();
    let selection = state.selection();
    let prepared = {
        let figures = figure_inputs(state, preview.as_ref());
        let input = SceneInput {
            figures,
            correspondence: solve.prepared().map(|p| &p.correspondence),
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
    };
    // The camera of this frame: the state's, framed or moved by this frame's input; a
    // change goes back as a command (and so into the autosave).
    let mut camera = *state.project().camera();
    let framed = state.project().frame_all_requested() && !prepared.geometry.is_empty();
    if framed {
        camera.frame(
            prepared.geometry.min,
            prepared.geometry.max,
            size.x / size.y,
        );
    }
    let shift = ui.input(|i| i.modifiers.shift);
    let gizmo = selection.pick().and_then(|_| {
        let shown = preview
            .as_ref()
            .or(solve.result_clip().map(|c| &**c))
            .or(state.project().slot(Slot::Target).map(|l| &*l.clip))?;
        super::gizmo::gizmo(state, shown, &prepared.pickables, rect, &camera)
    });
    let gizmo_hovered = gizmo
        .as_ref()
        .zip(response.hover_pos())
        .and_then(|(g, p)| g.ring_at(p).map(|r| r.channel));
    gizmo_drag(ui, state, ui_state, &response, gizmo.as_ref(), out);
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
    if framed {
        out.push(Command::Framed(camera));
    } else if camera != *state.project().camera() {
        out.push(Command::SetCamera(camera));
    }
    let local = |p: egui::Pos2| Vec2::new(p.x - rect.left(), p.y - rect.top());
    let hovered = response
        .hover_pos()
        .and_then(|p| scene::pick_at(&prepared.pickables, &camera, size, local(p), 10.0));
    if response.clicked() {
        let picked = response
            .interact_pointer_pos()
            .and_then(|p| scene::pick_at(&prepared.pickables, &camera, size, local(p), 10.0))
            .map(|i| prepared.pickables[i].pick);
        if let (true, Some(pick)) = (selection.is_pairing(), picked) {
            pair_click(state, pick, out);
        }
        out.push(Command::Select(picked));
    }
    if let Some(i) = hovered {
        response
            .clone()
            .on_hover_text_at_pointer(&prepared.pickables[i].name);
    }
    ui_state.viewport.hovered = hovered.map(|i| prepared.pickables[i].pick);
    ui_state.viewport.pair_lines = prepared.pair_lines;
    let size_px = [
        (rect.width() * ppp).round().max(1.0) as u32,
        (rect.height() * ppp).round().max(1.0) as u32,
    ];
    let eye_dir = (camera.eye() - camera.target).normalize_or_zero();
    let light_dir = (eye_dir + glam::Vec3::new(0.4, 1.0, 0.2)).normalize_or_zero();
    ui_state.viewport.vertex_counts = (prepared.geometry.lit.len(), prepared.geometry.lines.len());
    let callback = ViewportCallback {
        geometry: Arc::new(prepared.geometry),
        clip_from_world: camera.clip_from_world(size.x / size.y),
        light_dir,
        size_px,
    };
    ui.painter()
        .add(egui_wgpu::Callback::new_paint_callback(rect, callback));
    figure_labels_ui(
        ui,
        rect,
        &camera,
        size,
        &prepared.labels,
        solve.result_clip().is_some(),
    );
    if let Some(g) = &gizmo {
        let axes = state
            .project()
            .slot(Slot::Target)
            .and_then(|l| l.clip.skeleton.joints.get(g.joint))
            .map(|j| j.rotation_channel_axes())
            .unwrap_or_default();
        let active = ui_state.gizmo_drag.map(|d| d.channel);
        super::gizmo::paint(ui.painter(), g, &axes, active, gizmo_hovered);
    }
    ui_state.viewport.gizmo = gizmo;
    if let Some(sel) = selection.pick() {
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
    if state.project().slots_empty() && !state.jobs().is_loading() {
        first_run_hint_ui(ui, rect, out);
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
    ui_state.viewport.rect = Some(rect);
    ui_state.viewport.pickables = prepared.pickables;
}

/// A drag that starts on a ring of the gizmo turns that channel of the joint, keyed
/// in the pose constraint at the current frame (made from B's current pose if there
/// is none).
fn gizmo_drag(
    ui: &Ui,
    state: &AppState,
    ui_state: &mut UiState,
    response: &egui::Response,
    gizmo: Option<&super::gizmo::Gizmo>,
    out: &mut Vec<Command>,
) {
    use super::gizmo::GizmoDrag;
    let primary = egui::PointerButton::Primary;
    let Some(g) = gizmo else {
        ui_state.gizmo_drag = None;
        return;
    };
    let frame = state.current_frame();
    if response.drag_started_by(primary) {
        let origin = ui.input(|i| i.pointer.press_origin());
        if let Some(ring) = origin.and_then(|p| g.ring_at(p)) {
            ui_state.gizmo_drag = Some(GizmoDrag {
                joint: g.joint,
                channel: ring.channel,
                last_angle: g.angle_of(origin.unwrap_or(g.centre)),
                facing: ring.facing,
            });
            key_joint(state, frame, &g.joint_name, out);
        }
    }
    let Some(mut drag) = ui_state.gizmo_drag.filter(|d| d.joint == g.joint) else {
        ui_state.gizmo_drag = None;
        return;
    };
    if let Some(p) = response.interact_pointer_pos() {
        let angle = g.angle_of(p);
        let mut swept = angle - drag.last_angle;
        if swept > std::f32::consts::PI {
            swept -= std::f32::consts::TAU;
        } else if swept < -std::f32::consts::PI {
            swept += std::f32::consts::TAU;
        }
        if swept != 0.0 {
            let degrees = f64::from(swept * drag.facing).to_degrees();
            out.push(super::gizmo::turn(
                g.joint_name.clone(),
                drag.channel,
                frame,
                degrees,
            ));
        }
        drag.last_angle = angle;
    }
    ui_state.gizmo_drag =
        (response.dragged_by(primary) && !response.drag_stopped()).then_some(drag);
}

/// Makes sure the constraint at `frame` holds `joint` (from B's current pose) and
/// selects it, so the viewport previews the edit.
fn key_joint(state: &AppState, frame: usize, joint: &str, out: &mut Vec<Command>) {
    match super::gizmo::constraint_at(state, frame) {
        Some(i) => {
            out.push(Command::SelectConstraint(Some(i)));
            if !state.project().document().constraints[i]
                .joints
                .contains_key(joint)
            {
                let held = super::constraints::current_constraint(state, frame, Some(joint))
                    .and_then(|mut c| c.joints.remove(joint));
                if let Some(angles) = held {
                    let name = joint.to_owned();
                    out.push(Command::edit("constraint joint", move |d| {
                        if let Some(c) = d.constraints.get_mut(i) {
                            c.joints.insert(name, angles);
                        }
                    }));
                }
            }
        }
        None => {
            let c = super::constraints::current_constraint(state, frame, Some(joint));
            super::constraints::add_constraint(state, out, c);
        }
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
fn figure_labels_ui(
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
