//! The arrangement of the dockable panels around the viewport: which tab is where,
//! as the session file keeps it. Plain data (egui_dock's state); the dock itself is
//! drawn by `ui::layout`.

use egui_dock::{DockState, NodeIndex};
use serde::{Deserialize, Serialize};

/// A dockable panel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Tab {
    Viewport,
    Clips,
    Solver,
    Correspondence,
    Constraints,
    Eigenmotion,
}

impl Tab {
    pub const ALL: [Tab; 6] = [
        Tab::Viewport,
        Tab::Clips,
        Tab::Solver,
        Tab::Correspondence,
        Tab::Constraints,
        Tab::Eigenmotion,
    ];

    pub fn title(self) -> &'static str {
        match self {
            Tab::Viewport => "Viewport",
            Tab::Clips => "Clips",
            Tab::Solver => "Solver",
            Tab::Correspondence => "Correspondence",
            Tab::Constraints => "Constraints",
            Tab::Eigenmotion => "Eigenmotion",
        }
    }
}

/// The arrangement of the panels, as the session file keeps it.
#[derive(Clone, Debug, Deserialize)]
#[serde(transparent)]
pub struct PanelLayout(pub DockState<Tab>);

impl Serialize for PanelLayout {
    /// egui_dock keeps each node's last screen rectangle, `Rect::NOTHING` (infinite)
    /// until the node is shown, and JSON has no infinity: those corners are written as
    /// zeros (the dock lays every node out afresh on the next frame anyway).
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut value = serde_json::to_value(&self.0).map_err(serde::ser::Error::custom)?;
        finite_points(&mut value);
        value.serialize(serializer)
    }
}

/// Replaces the null (non-finite) coordinates of every `{x, y}` point by zero.
fn finite_points(value: &mut serde_json::Value) {
    match value {
        serde_json::Value::Object(map) => {
            let is_point = map.len() == 2 && map.contains_key("x") && map.contains_key("y");
            for v in map.values_mut() {
                if is_point && v.is_null() {
                    *v = serde_json::Value::from(0.0);
                } else {
                    finite_points(v);
                }
            }
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(finite_points),
        _ => {}
    }
}

impl PartialEq for PanelLayout {
    /// Two layouts are equal when they serialise alike (egui_dock's state has no
    /// `PartialEq` of its own).
    fn eq(&self, other: &Self) -> bool {
        serde_json::to_value(self).ok() == serde_json::to_value(other).ok()
    }
}

impl Default for PanelLayout {
    /// Clips above the solver and eigenmotion on the left, correspondence and
    /// constraints stacked on the right (a third title does not fit there), the viewport
    /// between them with over 60 % of the width.
    fn default() -> Self {
        let mut dock = DockState::new(vec![Tab::Viewport]);
        let tree = dock.main_surface_mut();
        let [centre, _right] = tree.split_right(
            NodeIndex::root(),
            0.8,
            vec![Tab::Correspondence, Tab::Constraints],
        );
        // `fraction` is the share of the left (or upper) node of a split.
        let [_viewport, left] = tree.split_left(centre, 0.22, vec![Tab::Clips]);
        tree.split_below(left, 0.56, vec![Tab::Solver, Tab::Eigenmotion]);
        PanelLayout(dock)
    }
}

impl PanelLayout {
    /// Makes the layout usable whatever a session file held: every panel appears once
    /// (a missing one is added beside the first), the viewport included.
    pub fn repaired(mut self) -> PanelLayout {
        for tab in Tab::ALL {
            if self.0.find_tab(&tab).is_none() {
                self.0.main_surface_mut().push_to_first_leaf(tab);
            }
        }
        self
    }

    /// Brings `tab` to the front of its stack.
    pub fn show(&mut self, tab: Tab) {
        if let Some(path) = self.0.find_tab(&tab) {
            let _ = self.0.set_active_tab(path);
        }
    }

    pub fn is_active(&self, tab: Tab) -> bool {
        self.0.find_tab(&tab).is_some_and(|path| {
            self.0
                .leaf(path.node_path())
                .is_ok_and(|leaf| leaf.active.0 == path.tab.0)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_layout_holds_every_panel_once_and_round_trips() {
        let layout = PanelLayout::default();
        for tab in Tab::ALL {
            assert!(layout.0.find_tab(&tab).is_some(), "{tab:?}");
        }
        assert_eq!(layout.0.iter_all_tabs().count(), Tab::ALL.len());
        let json = serde_json::to_string(&layout).unwrap();
        let back: PanelLayout = serde_json::from_str(&json).unwrap();
        assert_eq!(back, layout);
        assert!(layout.is_active(Tab::Correspondence));
        assert!(!layout.is_active(Tab::Constraints));
    }

    #[test]
    fn a_layout_missing_panels_gets_them_back() {
        let layout = PanelLayout(DockState::new(vec![Tab::Solver])).repaired();
        for tab in Tab::ALL {
            assert!(layout.0.find_tab(&tab).is_some(), "{tab:?}");
        }
    }
}
