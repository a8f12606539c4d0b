//! The open work: the session (what is persisted: clip sources, the document, camera,
//! view options, panel layout), the undo history of the document, the clips loaded
//! into the slots, and the autosave that keeps the session while the app runs.

use super::layout::PanelLayout;
use super::loading::LoadedClip;
use super::session::{Autosave, Document, History, Session, Slot, ViewOptions};
use crate::render::OrbitCamera;
use std::time::{Duration, Instant};

pub struct Project {
    session: Session,
    history: History,
    /// The last edit's label and time, so that a slider drag is one undo step.
    last_edit: Option<(String, Instant)>,
    slots: [Option<LoadedClip>; 3],
    slot_errors: [Option<String>; 3],
    autosave: Option<Autosave>,
    autosave_due: Option<Instant>,
    /// The camera is to frame the whole scene on the next frame.
    frame_all_requested: bool,
    /// A session was opened: keep its camera until its clips are in and analysed.
    keep_camera: bool,
}

impl Project {
    pub(crate) fn new(autosave: Option<Autosave>) -> Project {
        Project {
            session: Session::default(),
            history: History::default(),
            last_edit: None,
            slots: [None, None, None],
            slot_errors: [None, None, None],
            autosave,
            autosave_due: None,
            frame_all_requested: false,
            keep_camera: false,
        }
    }

    pub fn session(&self) -> &Session {
        &self.session
    }

    /// The undoable part of the session: pairs, constraints, settings.
    pub fn document(&self) -> &Document {
        &self.session.document
    }

    pub fn view(&self) -> &ViewOptions {
        &self.session.view
    }

    pub fn camera(&self) -> &OrbitCamera {
        &self.session.camera
    }

    pub fn slot(&self, slot: Slot) -> Option<&LoadedClip> {
        self.slots[slot.index()].as_ref()
    }

    /// Why the last load into `slot` failed (the slot keeps its previous clip).
    pub fn slot_error(&self, slot: Slot) -> Option<&str> {
        self.slot_errors[slot.index()].as_deref()
    }

    pub fn slots_full(&self) -> bool {
        self.slots.iter().all(Option::is_some)
    }

    pub fn slots_empty(&self) -> bool {
        self.slots.iter().all(Option::is_none)
    }

    pub fn can_undo(&self) -> bool {
        self.history.can_undo()
    }

    pub fn can_redo(&self) -> bool {
        self.history.can_redo()
    }

    pub fn autosave(&self) -> Option<&Autosave> {
        self.autosave.as_ref()
    }

    /// The viewport is to frame the whole scene.
    pub fn frame_all_requested(&self) -> bool {
        self.frame_all_requested
    }

    /// Applies `edit` to the document; returns whether it changed anything. Edits with
    /// the same label in quick succession (a slider drag) are one undo step.
    pub(crate) fn edit(&mut self, label: &str, edit: impl FnOnce(&mut Document)) -> bool {
        let before = self.session.document.clone();
        let mut doc = before.clone();
        edit(&mut doc);
        if doc == before {
            return false;
        }
        let now = Instant::now();
        let coalesce = self.last_edit.as_ref().is_some_and(|(l, t)| {
            l == label && now.duration_since(*t) < Duration::from_millis(700)
        });
        if !coalesce {
            self.history.record(before);
        }
        self.last_edit = Some((label.to_owned(), now));
        self.session.document = doc;
        true
    }

    pub(crate) fn undo(&mut self) -> bool {
        let done = self.history.undo(&mut self.session.document);
        if done {
            self.last_edit = None;
        }
        done
    }

    pub(crate) fn redo(&mut self) -> bool {
        let done = self.history.redo(&mut self.session.document);
        if done {
            self.last_edit = None;
        }
        done
    }

    pub(crate) fn set_view(&mut self, view: ViewOptions) -> bool {
        let changed = self.session.view != view;
        // Panes apart (or together again) frame their characters afresh.
        if view.panes != self.session.view.panes {
            self.frame_all_requested = true;
        }
        self.session.view = view;
        changed
    }

    pub(crate) fn set_camera(&mut self, camera: OrbitCamera) -> bool {
        let changed = self.session.camera != camera;
        self.session.camera = camera;
        changed
    }

    pub(crate) fn request_frame_all(&mut self, on: bool) {
        self.frame_all_requested = on;
    }

    /// Frames the scene on the next frame unless an opened session's camera is kept.
    pub(crate) fn request_frame_all_unless_kept(&mut self) {
        self.frame_all_requested = !self.keep_camera;
    }

    /// A problem was prepared: the camera frames the scene the first time, except once
    /// after a session was opened (its camera is kept).
    pub(crate) fn prepared(&mut self, first: bool) {
        if self.keep_camera {
            self.keep_camera = false;
            self.frame_all_requested = false;
        } else if first {
            self.frame_all_requested = true;
        }
    }

    /// Puts a loaded clip into `slot` (and its source into the session).
    pub(crate) fn set_slot(&mut self, slot: Slot, loaded: LoadedClip) {
        self.session.slots[slot.index()] = Some(loaded.source.clone());
        self.slots[slot.index()] = Some(loaded);
        self.slot_errors[slot.index()] = None;
    }

    pub(crate) fn set_slot_error(&mut self, slot: Slot, message: String) {
        self.slot_errors[slot.index()] = Some(message);
    }

    /// A demo case's document replaces the current one, as one undoable step.
    pub(crate) fn replace_document(&mut self, document: Document) {
        self.history.record(self.session.document.clone());
        self.session.document = document;
    }

    /// An opened session replaces everything: no history, no clips until they load, its
    /// camera kept.
    pub(crate) fn open(&mut self, session: Session) {
        self.history.clear();
        self.last_edit = None;
        self.session = session;
        self.slots = [None, None, None];
        self.keep_camera = true;
    }

    /// The session is about to be written: it takes the panel layout as it stands.
    pub(crate) fn keep_layout(&mut self, layout: &PanelLayout) {
        self.session.layout = Some(layout.clone());
    }

    /// Autosaves a moment after the last change.
    pub(crate) fn schedule_autosave(&mut self) {
        if self.autosave.is_some() {
            self.autosave_due = Some(Instant::now() + Duration::from_millis(300));
        }
    }

    /// Whether an autosave is due now (it is then no longer due).
    pub(crate) fn take_due_autosave(&mut self) -> bool {
        if self.autosave_due.is_some_and(|t| Instant::now() >= t) {
            self.autosave_due = None;
            return self.autosave.is_some();
        }
        false
    }

    /// Ends autosaving (a clean exit: no autosave is left to be offered as lost).
    pub(crate) fn stop_autosave(&mut self) {
        if let Some(a) = self.autosave.take() {
            a.clear();
        }
        self.autosave_due = None;
    }
}
