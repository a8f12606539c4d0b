//! The dock: the 3D viewport is the main area and the panels dock around it
//! (egui_dock). Each panel is a tab the user can drag to another side, resize by its
//! separator, collapse or stack with others; the arrangement is saved with the session.

use super::{constraints, correspondence, eigen, slots, solver, viewport, UiState};
use crate::state::layout::{PanelLayout, Tab};
use crate::state::{AppState, Command};
use eframe::egui::{self, Ui, WidgetText};
use egui_dock::{DockArea, DockState, Style, TabViewer};

struct Viewer<'a> {
    state: &'a AppState,
    ui_state: &'a mut UiState,
    out: &'a mut Vec<Command>,
}

impl TabViewer for Viewer<'_> {
    type Tab = Tab;

    fn id(&mut self, tab: &mut Tab) -> egui::Id {
        egui::Id::unique(("dock tab", *tab))
    }

    fn title(&mut self, tab: &mut Tab) -> WidgetText {
        tab.title().into()
    }

    fn ui(&mut self, ui: &mut Ui, tab: &mut Tab) {
        let (state, ui_state, out) = (self.state, &mut *self.ui_state, &mut *self.out);
        match tab {
            Tab::Viewport => viewport::viewport_ui(ui, state, ui_state, out),
            Tab::Clips => slots::slots_ui(ui, state, ui_state, out),
            Tab::Solver => solver::solver_ui(ui, state, out),
            Tab::Correspondence => correspondence::correspondence_ui(ui, state, ui_state, out),
            Tab::Constraints => constraints::constraints_ui(ui, state, out),
            Tab::Eigenmotion => eigen::eigenmotion_ui(ui, state, out),
        }
    }

    fn is_closeable(&self, _tab: &Tab) -> bool {
        // Panels are moved or collapsed, not lost: View → Reset panel layout is the
        // only way back from a closed one.
        false
    }

    fn allowed_in_windows(&self, tab: &mut Tab) -> bool {
        *tab != Tab::Viewport
    }

    fn scroll_bars(&self, tab: &Tab) -> [bool; 2] {
        match tab {
            Tab::Viewport => [false, false],
            // These tables scroll themselves.
            Tab::Correspondence | Tab::Constraints | Tab::Eigenmotion => [false, false],
            _ => [false, true],
        }
    }

    fn clear_background(&self, tab: &Tab) -> bool {
        *tab != Tab::Viewport
    }
}

/// The dock over the area left by the menu, timeline and status bars.
pub fn dock_ui(ui: &mut Ui, state: &AppState, ui_state: &mut UiState, out: &mut Vec<Command>) {
    // The dock's arrangement is the panels' own state; it is taken out for the frame so
    // the tabs can borrow the rest of it.
    let mut layout = std::mem::replace(
        &mut ui_state.layout,
        PanelLayout(DockState::new(Vec::new())),
    );
    let mut style = Style::from_egui(ui.style());
    style.tab_bar.height = 26.0;
    DockArea::new(&mut layout.0)
        .id(egui::Id::unique("dock"))
        .style(style)
        .show_close_buttons(false)
        .show_leaf_close_all_buttons(false)
        .show_leaf_collapse_buttons(true)
        .show_inside(
            ui,
            &mut Viewer {
                state,
                ui_state: &mut *ui_state,
                out,
            },
        );
    ui_state.layout = layout;
}
