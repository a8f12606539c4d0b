//! The egui panels. Every function taking `&mut Ui` is named `*_ui`; panels read the
//! app and push `Command`s, they never change the document themselves.

mod constraints;
mod correspondence;
mod eigen;
pub mod gizmo;
pub mod layout;
mod menu;
mod slots;
mod solver;
mod timeline;
mod viewport;

use crate::app::{App, Command, Level};
use eframe::egui::{self, Ui};

/// UI-only state that is neither persisted nor part of the document.
#[derive(Default)]
pub struct UiState {
    /// Where the panels are docked around the viewport (saved with the session).
    pub layout: layout::PanelLayout,
    pub slot_rects: [Option<egui::Rect>; 3],
    pub frame_all_requested: bool,
    pub pair_sort: PairSort,
    pub selected_constraint: Option<usize>,
    /// Pairing mode: clicks on markers make manual pairs.
    pub pairing: bool,
    /// The last viewport's size in pixels and its pickables (for tests and tooltips).
    pub viewport: viewport::ViewportState,
    /// The rotation gizmo's ring being dragged.
    pub gizmo_drag: Option<gizmo::GizmoDrag>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PairSort {
    #[default]
    Target,
    Source,
    ScoreDescending,
}

pub fn app_ui(ui: &mut Ui, app: &mut App, out: &mut Vec<Command>) {
    readable_text(ui.ctx());
    shortcuts(ui, app, out);
    egui::Panel::top("menu").show(ui, |ui| {
        menu::menu_ui(ui, app, out);
        toolbar_ui(ui, app, out);
    });
    egui::Panel::bottom("status").show(ui, |ui| status_ui(ui, app));
    egui::Panel::bottom("timeline").show(ui, |ui| timeline::timeline_ui(ui, app, out));
    egui::CentralPanel::default()
        .frame(egui::Frame::NONE)
        .show(ui, |ui| layout::dock_ui(ui, app, out));
    recovery_ui(ui, app, out);
    handle_drops(ui, app, out);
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
fn toolbar_ui(ui: &mut Ui, app: &App, out: &mut Vec<Command>) {
    ui.horizontal(|ui| {
        let solving = app.is_solving();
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

fn shortcuts(ui: &mut Ui, app: &mut App, out: &mut Vec<Command>) {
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
        let step = 1.0 / app.fps();
        if i.consume_key(Modifiers::NONE, Key::ArrowRight) {
            out.push(Command::Seek(app.current_frame() as f64 * step + step));
        }
        if i.consume_key(Modifiers::NONE, Key::ArrowLeft) {
            out.push(Command::Seek(
                (app.current_frame() as f64 * step - step).max(0.0),
            ));
        }
    });
    if !typing && ui.input(|i| i.key_pressed(Key::F)) {
        app.ui_state.frame_all_requested = true;
    }
}

fn status_ui(ui: &mut Ui, app: &App) {
    ui.horizontal(|ui| {
        if app.is_busy() {
            ui.spinner();
            let what = if app.is_solving() {
                let it = app.objective_history.len().saturating_sub(1);
                let e = app.objective_history.last().copied().unwrap_or(f64::NAN);
                format!("Solving: iteration {it}, E = {e:.5}")
            } else if let Some((slot, t)) = app.imports.first() {
                format!("Importing {} into {}…", t.label, slot.short())
            } else if app.demo_load.is_some() {
                "Opening the demo case…".to_owned()
            } else if app.export_task.is_some() {
                "Exporting…".to_owned()
            } else {
                "Analysing…".to_owned()
            };
            ui.label(what);
            ui.separator();
        }
        if let Some(m) = app.status.last() {
            let color = match m.level {
                Level::Info => ui.visuals().text_color(),
                Level::Error => ui.visuals().error_fg_color,
            };
            ui.colored_label(color, &m.text);
        }
    });
}

fn recovery_ui(ui: &mut Ui, app: &App, out: &mut Vec<Command>) {
    let Some(s) = &app.recovery else { return };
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
fn handle_drops(ui: &mut Ui, app: &App, out: &mut Vec<Command>) {
    let (dropped, pointer) = ui.input(|i| (i.raw.dropped_files.clone(), i.pointer.latest_pos()));
    let paths: Vec<_> = dropped
        .into_iter()
        .map(|f| f.path().to_path_buf())
        .collect();
    if paths.is_empty() {
        return;
    }
    let slot = pointer.and_then(|p| slots::slot_at(app, p));
    out.push(Command::LoadFiles { slot, paths });
}
