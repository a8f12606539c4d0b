//! The egui panels. Every function taking `&mut Ui` is named `*_ui`; panels read the
//! `AppState` (shared, so they cannot change it) and push `Command`s for every change
//! of it, the view and camera included. What they keep for themselves is `UiState`:
//! widget state the app never reads (the dock's arrangement as the user drags it, the
//! sort order of a table, a gizmo drag under way) and what was laid out last frame.
//! Depends on `state` and `render`, never on `app`.

mod batch;
mod constraints;
mod correspondence;
mod curves;
mod eigen;
pub mod gizmo;
pub mod layout;
mod menu;
mod overlays;
pub mod panes;
mod slots;
mod solver;
mod timeline;
mod viewport;

use crate::state::layout::PanelLayout;
use crate::state::session::Slot;
use crate::state::status::Level;
use crate::state::{AppState, Command};
use eframe::egui::{self, Ui};
pub use viewport::{PaneView, ViewportState};

/// The panels' own state: neither part of the document nor read by the app, except the
/// layout, which a saved session takes as it stands.
#[derive(Default)]
pub struct UiState {
    /// Where the panels are docked around the viewport; the dock changes it in place.
    layout: PanelLayout,
    slot_rects: [Option<egui::Rect>; 3],
    pair_sort: PairSort,
    viewport: ViewportState,
    /// The rotation gizmo's ring being dragged.
    gizmo_drag: Option<gizmo::GizmoDrag>,
    /// How File → Batch…'s summary table is sorted.
    batch_sort: batch::BatchSort,
}

impl UiState {
    pub fn layout(&self) -> &PanelLayout {
        &self.layout
    }

    /// A session was opened, or the layout was reset.
    pub(crate) fn set_layout(&mut self, layout: PanelLayout) {
        self.layout = layout;
    }

    /// Where `slot`'s card was laid out last frame (files dropped on it go there).
    pub fn slot_rect(&self, slot: Slot) -> Option<egui::Rect> {
        self.slot_rects[slot.index()]
    }

    /// What the viewport laid out and drew last frame.
    pub fn viewport(&self) -> &ViewportState {
        &self.viewport
    }

    /// Whether a ring of the rotation gizmo is being dragged (the button held).
    pub fn gizmo_dragging(&self) -> bool {
        self.gizmo_drag.is_some()
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PairSort {
    #[default]
    Target,
    Source,
    ScoreDescending,
}

/// The whole window for one frame: reads `state`, pushes what the user asked for on
/// `out`.
pub fn app_ui(ui: &mut Ui, state: &AppState, ui_state: &mut UiState, out: &mut Vec<Command>) {
    readable_text(ui.ctx());
    shortcuts(ui, state, out);
    egui::Panel::top("menu").show(ui, |ui| {
        menu::menu_ui(ui, state, out);
        toolbar_ui(ui, state, out);
    });
    egui::Panel::bottom("status").show(ui, |ui| status_ui(ui, state));
    egui::Panel::bottom("timeline").show(ui, |ui| timeline::timeline_ui(ui, state, out));
    egui::CentralPanel::default()
        .frame(egui::Frame::NONE)
        .show(ui, |ui| layout::dock_ui(ui, state, ui_state, out));
    recovery_ui(ui, state, out);
    batch::batch_ui(ui, state, &mut ui_state.batch_sort, out);
    handle_drops(ui, ui_state, out);
}

/// Text a little larger than egui's defaults (body 12.5 pt, small 9 pt), which read as
/// tiny on a 1400 × 900 window.
fn readable_text(ctx: &egui::Context) {
    use egui::{FontId, TextStyle};
    let already = ctx
        .global_style()
        .text_styles
        .get(&TextStyle::Body)
        .map(|f| f.size)
        == Some(14.5);
    if already {
        return;
    }
    ctx.all_styles_mut(|style| {
        style.text_styles = [
            (TextStyle::Heading, FontId::proportional(19.0)),
            (TextStyle::Body, FontId::proportional(14.5)),
            (TextStyle::Button, FontId::proportional(14.5)),
            (TextStyle::Small, FontId::proportional(12.5)),
            (TextStyle::Monospace, FontId::monospace(13.5)),
        ]
        .into();
    });
}

/// The solve's buttons, always in the same place whatever the panel layout.
fn toolbar_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        let solving = state.is_solving();
        if ui
            .add_enabled(!solving, egui::Button::new("Run"))
            .on_hover_text("Solve for B' (the target doing what A' does)")
            .clicked()
        {
            out.push(Command::Solve);
        }
        if ui.add_enabled(solving, egui::Button::new("Stop")).clicked() {
            out.push(Command::Stop);
        }
        if ui
            .add_enabled(!solving, egui::Button::new("Reset"))
            .on_hover_text("Forget B': the next solve starts from the initial guess")
            .clicked()
        {
            out.push(Command::Reset);
        }
    });
}

fn shortcuts(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    use egui::{Key, KeyboardShortcut, Modifiers};
    let typing = ui.ctx().egui_wants_keyboard_input();
    ui.input_mut(|i| {
        if i.consume_shortcut(&KeyboardShortcut::new(
            Modifiers::COMMAND | Modifiers::SHIFT,
            Key::Z,
        )) {
            out.push(Command::Redo);
        }
        if i.consume_shortcut(&KeyboardShortcut::new(Modifiers::COMMAND, Key::Z)) {
            out.push(Command::Undo);
        }
        if typing {
            return;
        }
        if i.consume_key(Modifiers::NONE, Key::Space) {
            out.push(Command::TogglePlay);
        }
        let step = 1.0 / state.fps();
        if i.consume_key(Modifiers::NONE, Key::ArrowRight) {
            out.push(Command::Seek(state.current_frame() as f64 * step + step));
        }
        if i.consume_key(Modifiers::NONE, Key::ArrowLeft) {
            out.push(Command::Seek(
                (state.current_frame() as f64 * step - step).max(0.0),
            ));
        }
    });
    if !typing && ui.input(|i| i.key_pressed(Key::F)) {
        out.push(Command::FrameAll);
    }
}

fn status_ui(ui: &mut Ui, state: &AppState) {
    ui.horizontal(|ui| {
        if state.is_busy() {
            ui.spinner();
            let history = state.solve().objective_history();
            let jobs = state.jobs();
            let what = if state.is_solving() {
                let it = history.len().saturating_sub(1);
                let e = history.last().copied().unwrap_or(f64::NAN);
                format!("Solving: iteration {it}, E = {e:.5}")
            } else if let Some((slot, label)) = jobs.first_import() {
                format!("Importing {label} into {}…", slot.short())
            } else if jobs.is_opening_demo() {
                "Opening the demo case…".to_owned()
            } else if jobs.is_exporting() {
                "Exporting…".to_owned()
            } else if let Some(run) = state.batch().run().filter(|r| r.is_running()) {
                let (done, failed) = run.counts();
                format!("Batch: {done} of {} done, {failed} failed…", run.total())
            } else {
                "Analysing…".to_owned()
            };
            ui.label(what);
            ui.separator();
        }
        if let Some(m) = state.status().last() {
            let color = match m.level {
                Level::Info => ui.visuals().text_color(),
                Level::Error => ui.visuals().error_fg_color,
            };
            ui.colored_label(color, &m.text);
        }
    });
}

fn recovery_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    let Some(s) = state.recovery().map(|r| &r.session) else {
        return;
    };
    egui::Modal::new(egui::Id::unique("recovery")).show(ui.ctx(), |ui| {
        ui.heading("Restore the autosaved session?");
        ui.label("Motion Analogies did not exit cleanly last time. Its session was autosaved:");
        let clips: Vec<String> = s.slots.iter().flatten().map(|c| c.label()).collect();
        ui.label(format!(
            "{} clip(s): {}\n{} manual pairs, {} pose constraints.",
            clips.len(),
            clips.join(", "),
            s.document.pairs.len(),
            s.document.constraints.len()
        ));
        ui.horizontal(|ui| {
            if ui.button("Restore").clicked() {
                out.push(Command::RestoreRecovery);
            }
            if ui.button("Discard").clicked() {
                out.push(Command::DiscardRecovery);
            }
        });
    });
}

/// Files dropped on the window land in the slot under the pointer.
fn handle_drops(ui: &mut Ui, ui_state: &UiState, out: &mut Vec<Command>) {
    let (dropped, pointer) = ui.input(|i| (i.raw.dropped_files.clone(), i.pointer.latest_pos()));
    let paths: Vec<_> = dropped
        .into_iter()
        .map(|f| f.path().to_path_buf())
        .collect();
    if paths.is_empty() {
        return;
    }
    let slot = pointer.and_then(|p| slots::slot_at(ui_state, p));
    out.push(Command::LoadFiles { slot, paths });
}
