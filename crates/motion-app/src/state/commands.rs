//! What the panels ask for. The UI emits commands; `App::apply` carries them out in
//! one place: every edit of the document goes through the undo history, and every
//! change of what the session keeps (view options, camera, layout) schedules the
//! autosave.

use super::layout::PanelLayout;
use super::scene::Pick;
use super::session::{ClipSource, Document, Slot, ViewOptions};
use crate::render::OrbitCamera;
use std::path::PathBuf;

/// How File → Export B' writes a .glb or .gltf.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportSettings {
    /// Onto B's own file (when B came from a glTF file): B's character with B' added.
    pub onto_b: bool,
    /// The new animation's name; empty for the default (`Walk (old)`).
    pub animation_name: String,
    /// Keep B's own animations in the file.
    pub keep_other_animations: bool,
}

impl Default for ExportSettings {
    fn default() -> Self {
        ExportSettings {
            onto_b: true,
            animation_name: String::new(),
            keep_other_animations: true,
        }
    }
}

pub enum Command {
    /// Files dropped or opened: the first into `slot` (or the first empty slot).
    LoadFiles {
        slot: Option<Slot>,
        paths: Vec<PathBuf>,
    },
    /// Reload a slot from a changed source (animation, units, up axis).
    SetSlotSource(Slot, ClipSource),
    LoadDemo(String),
    /// An undoable edit of the document, with a label for the undo history.
    Edit(String, Box<dyn FnOnce(&mut Document)>),
    Undo,
    Redo,
    Solve,
    Stop,
    Reset,
    Export(PathBuf),
    SetExportSettings(ExportSettings),
    SaveSession(PathBuf),
    OpenSession(PathBuf),
    SavePairs(PathBuf),
    LoadPairs(PathBuf),
    SaveConstraints(PathBuf),
    LoadConstraints(PathBuf),
    /// The body-part map's overrides as the CLI's `--part-map` JSON.
    SavePartMap(PathBuf),
    LoadPartMap(PathBuf),
    Seek(f64),
    TogglePlay,
    /// The view options (View menu, the timeline's loop and speed).
    SetView(ViewOptions),
    /// The camera after an orbit, pan or zoom.
    SetCamera(OrbitCamera),
    /// Frame the whole scene (F, View → Frame all) on the next frame.
    FrameAll,
    /// The viewport framed the scene as asked: this camera.
    Framed(OrbitCamera),
    /// Where the panels are docked (View → Reset panel layout).
    SetLayout(Box<PanelLayout>),
    Select(Option<Pick>),
    /// The pose constraint shown for editing.
    SelectConstraint(Option<usize>),
    /// Pairing mode: clicks on markers make manual pairs.
    SetPairing(bool),
    /// Pairing: the source marker picked first, waiting for a target marker.
    PairSource(Option<usize>),
    /// Empties the status bar.
    ClearStatus,
    RestoreRecovery,
    DiscardRecovery,
    /// File → Batch…: show or hide its window.
    ShowBatch(bool),
    /// Clip files, and folders searched for them, added to the batch.
    BatchAdd(Vec<PathBuf>),
    /// The batch's i-th clip taken out.
    BatchRemove(usize),
    BatchClear,
    /// The folder the batch writes B' into.
    BatchOutDir(PathBuf),
    /// Run the current setup over the batch's clips.
    BatchRun,
    /// Stop the batch: the job under way within one iteration, no more after it.
    BatchCancel,
}

impl Command {
    pub fn edit(label: &str, f: impl FnOnce(&mut Document) + 'static) -> Command {
        Command::Edit(label.to_owned(), Box::new(f))
    }
}
