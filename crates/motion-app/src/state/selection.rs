//! What the user has picked: a marker or joint in the viewport, the pose constraint
//! being edited, and the pairing mode's first click.

use super::scene::Pick;

#[derive(Debug, Default)]
pub struct Selection {
    pick: Option<Pick>,
    constraint: Option<usize>,
    /// Pairing mode: clicks on markers make manual pairs.
    pairing: bool,
    /// Pairing: the source marker picked first, waiting for a target marker.
    pending_pair_source: Option<usize>,
}

impl Selection {
    /// The marker or joint picked in the viewport.
    pub fn pick(&self) -> Option<Pick> {
        self.pick
    }

    /// The pose constraint shown in the constraint panel (an index into the document's).
    pub fn constraint(&self) -> Option<usize> {
        self.constraint
    }

    pub fn is_pairing(&self) -> bool {
        self.pairing
    }

    pub fn pending_pair_source(&self) -> Option<usize> {
        self.pending_pair_source
    }

    pub(crate) fn set_pick(&mut self, pick: Option<Pick>) {
        self.pick = pick;
    }

    pub(crate) fn set_constraint(&mut self, constraint: Option<usize>) {
        self.constraint = constraint;
    }

    pub(crate) fn set_pairing(&mut self, on: bool) {
        self.pairing = on;
    }

    pub(crate) fn set_pending_pair_source(&mut self, marker: Option<usize>) {
        self.pending_pair_source = marker;
    }
}
