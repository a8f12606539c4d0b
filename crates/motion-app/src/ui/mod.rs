//! The egui panels. Every function taking `&mut Ui` is named `*_ui`; panels read the
//! app and push `Command`s, they never change the document themselves.

mod constraints;
mod correspondence;
mod eigen;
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
    pub right_tab: RightTab,
    pub slot_rects: [Option<egui::Rect>; 3],
    pub frame_all_requested: bool,
    pub pair_sort: PairSort,
    pub selected_constraint: Option<usize>,
    /// Pairing mode: clicks on markers make manual pairs.
    pub pairing: bool,
    /// The last viewport's size in pixels and its pickables (for tests and tooltips).
    pub viewport: viewport::ViewportState,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RightTab {
    #[default]
    Correspondence,
    Constraints,
    Eigenmotion,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PairSort {
    #[default]
    Target,
    Source,
    ScoreDescending,
}

pub fn app_ui(ui: &mut Ui, app: &mut App, out: &mut Vec<Command>) {
    shortcuts(ui, app, out);
    egui::Panel::top("menu").show(ui, |ui| menu::menu_ui(ui, app, out));
    egui::Panel::bottom("status").show(ui, |ui| status_ui(ui, app));
    egui::Panel::bottom("timeline").show(ui, |ui| timeline::timeline_ui(ui, app, out));
    egui::Panel::left("left")
        .default_size(300.0)
        .resizable(true)
        .show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                slots::slots_ui(ui, app, out);
                ui.separator();
                solver::solver_ui(ui, app, out);
            });
        });
    egui::Panel::right("right")
        .default_size(400.0)
        .resizable(true)
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                let tab = &mut app.ui_state.right_tab;
                ui.selectable_value(tab, RightTab::Correspondence, "Correspondence");
                ui.selectable_value(tab, RightTab::Constraints, "Constraints");
                ui.selectable_value(tab, RightTab::Eigenmotion, "Eigenmotion");
            });
            ui.separator();
            match app.ui_state.right_tab {
                RightTab::Correspondence => correspondence::correspondence_ui(ui, app, out),
                RightTab::Constraints => constraints::constraints_ui(ui, app, out),
                RightTab::Eigenmotion => eigen::eigenmotion_ui(ui, app, out),
            }
        });
    egui::CentralPanel::default().show(ui, |ui| viewport::viewport_ui(ui, app, out));
    recovery_ui(ui, app, out);
    handle_drops(ui, app, out);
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
