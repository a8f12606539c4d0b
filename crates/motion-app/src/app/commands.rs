//! What the panels ask for. The UI emits commands; `App::apply` carries them out in
//! one place, so every edit of the document goes through the undo history.

use super::loading::{self, assign_slots};
use super::session::{ClipOrigin, ClipSource, Document, Session, Slot};
use super::App;
use crate::worker::Task;
use motion_engine::constraints::PoseConstraint;
use motion_engine::correspondence::ManualPair;
use std::path::{Path, PathBuf};

/// How File → Export B' writes a .glb or .gltf.
#[derive(Clone, Debug)]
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
    SaveSession(PathBuf),
    OpenSession(PathBuf),
    SavePairs(PathBuf),
    LoadPairs(PathBuf),
    SaveConstraints(PathBuf),
    LoadConstraints(PathBuf),
    Seek(f64),
    TogglePlay,
    Select(Option<super::scene::Pick>),
    /// Pairing: the source marker picked first, waiting for a target marker.
    PairSource(Option<usize>),
    RestoreRecovery,
    DiscardRecovery,
}

impl Command {
    pub fn edit(label: &str, f: impl FnOnce(&mut Document) + 'static) -> Command {
        Command::Edit(label.to_owned(), Box::new(f))
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let bytes = motion_engine::import::read_bytes(path)?;
    let text = std::str::from_utf8(&bytes)
        .map_err(|_| anyhow::anyhow!("{}: not UTF-8 text", path.display()))?;
    serde_json::from_str(text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    motion_engine::export::write_atomically(path, text.as_bytes())
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

impl App {
    pub fn apply(&mut self, command: Command) {
        match command {
            Command::LoadFiles { slot, paths } => {
                let empty = std::array::from_fn(|i| self.slots[i].is_none());
                for (slot, path) in assign_slots(slot, empty, paths.len())
                    .into_iter()
                    .zip(paths)
                {
                    self.import(slot, ClipSource::file(path));
                }
            }
            Command::SetSlotSource(slot, source) => self.import(slot, source),
            Command::LoadDemo(case) => {
                let wake = self.wake.clone();
                let label = format!("demo case {case}");
                self.info(format!("Opening the {label}…"));
                self.demo_load = Some(Task::spawn("demo", label, wake, move || {
                    loading::load_demo(&case)
                }));
            }
            Command::Edit(label, f) => {
                let before = self.session.document.clone();
                let mut doc = before.clone();
                f(&mut doc);
                if doc != before {
                    self.record_edit(&label);
                    self.session.document = doc;
                    self.document_changed();
                }
            }
            Command::Undo => {
                if self.history.undo(&mut self.session.document) {
                    self.last_edit = None;
                    self.info("Undo");
                    self.document_changed();
                }
            }
            Command::Redo => {
                if self.history.redo(&mut self.session.document) {
                    self.last_edit = None;
                    self.info("Redo");
                    self.document_changed();
                }
            }
            Command::Solve => self.start_solve(),
            Command::Stop => {
                if let Some(w) = &self.worker {
                    w.cancel();
                    self.info("Stopping the solve…");
                }
            }
            Command::Reset => {
                if let Some(w) = self.worker.take() {
                    w.cancel();
                }
                self.clear_solution();
                self.info("Reset: B' cleared; the next solve starts from the initial guess");
                self.analysis_changed();
            }
            Command::Export(path) => self.export(path),
            Command::SaveSession(path) => {
                self.keep_layout();
                match self.session.save(&path) {
                    Ok(()) => self.info(format!("Saved the session to {}", path.display())),
                    Err(e) => self.error(format!("{e:#}")),
                }
            }
            Command::OpenSession(path) => match Session::load(&path) {
                Ok(s) => self.open_session(s),
                Err(e) => self.error(format!("Could not open the session: {e:#}")),
            },
            Command::SavePairs(path) => {
                let pairs = self.session.document.pairs.clone();
                match write_json(&path, &pairs) {
                    Ok(()) => {
                        self.info(format!("Saved {} pairs to {}", pairs.len(), path.display()))
                    }
                    Err(e) => self.error(format!("{e:#}")),
                }
            }
            Command::LoadPairs(path) => match read_json::<Vec<ManualPair>>(&path) {
                Ok(pairs) => self.apply(Command::edit("load pairs", move |d| d.pairs = pairs)),
                Err(e) => self.error(format!("Could not load pairs: {e:#}")),
            },
            Command::SaveConstraints(path) => {
                let c = self.session.document.constraints.clone();
                match write_json(&path, &c) {
                    Ok(()) => self.info(format!(
                        "Saved {} constraints to {}",
                        c.len(),
                        path.display()
                    )),
                    Err(e) => self.error(format!("{e:#}")),
                }
            }
            Command::LoadConstraints(path) => match read_json::<Vec<PoseConstraint>>(&path) {
                Ok(c) => self.apply(Command::edit("load constraints", move |d| {
                    d.constraints = c
                })),
                Err(e) => self.error(format!("Could not load constraints: {e:#}")),
            },
            Command::Seek(t) => {
                self.time_secs = t.clamp(0.0, self.duration_secs());
            }
            Command::TogglePlay => self.playing = !self.playing,
            Command::Select(pick) => self.selection = pick,
            Command::PairSource(marker) => self.pending_pair_source = marker,
            Command::RestoreRecovery => {
                if let Some(s) = self.recovery.take() {
                    self.info("Restored the autosaved session");
                    self.open_session(s);
                    self.schedule_autosave();
                }
                if let Some(f) = self.recovery_file.take() {
                    super::session::Autosave::forget(&f);
                }
            }
            Command::DiscardRecovery => {
                self.recovery = None;
                if let Some(f) = self.recovery_file.take() {
                    super::session::Autosave::forget(&f);
                }
            }
        }
    }

    /// The session is about to be written: it takes the panel layout as it stands.
    pub(crate) fn keep_layout(&mut self) {
        self.session.layout = Some(self.ui_state.layout.clone());
    }

    fn document_changed(&mut self) {
        if self.solution.is_some() {
            self.solution_stale = true;
        }
        self.analysis_changed();
    }

    fn import(&mut self, slot: Slot, source: ClipSource) {
        if let ClipOrigin::DemoCase { case } = &source.origin {
            self.apply(Command::LoadDemo(case.clone()));
            return;
        }
        let label = source.label();
        self.info(format!("Importing {label} into {}…", slot.short()));
        self.imports.retain(|(s, _)| *s != slot);
        let task = Task::spawn("import", label, self.wake.clone(), move || {
            loading::load_file(&source)
        });
        self.imports.push((slot, task));
    }

    fn open_session(&mut self, s: Session) {
        self.history.clear();
        let demo = s.slots.iter().flatten().find_map(|c| match &c.origin {
            ClipOrigin::DemoCase { case } => Some(case.clone()),
            ClipOrigin::File { .. } => None,
        });
        self.session = s.clone();
        if let Some(layout) = s.layout.clone() {
            self.ui_state.layout = layout.repaired();
        }
        self.slots = [None, None, None];
        self.prepared = None;
        self.eigen = None;
        self.clear_solution();
        if let Some(case) = demo {
            // The demo's clips come with the case; the session's document wins.
            let doc = s.document.clone();
            let wake = self.wake.clone();
            self.demo_load = Some(Task::spawn(
                "demo",
                format!("demo case {case}"),
                wake,
                move || {
                    loading::load_demo(&case).map(|mut c| {
                        c.document = doc;
                        c
                    })
                },
            ));
        }
        for slot in Slot::ALL {
            if let Some(src) = s.slots[slot.index()].clone() {
                if matches!(src.origin, ClipOrigin::File { .. }) {
                    self.import(slot, src);
                }
            }
        }
        self.keep_camera = true;
        self.schedule_autosave();
    }

    /// Export onto B's file, when asked for and B came from a glTF file: the options,
    /// and whether B was turned from Z-up (B' is turned back for the file).
    pub fn export_onto_options(
        &self,
    ) -> Option<(motion_engine::export::gltf::onto::OntoOptions, bool)> {
        use motion_engine::export::gltf::onto::{default_animation_name, OntoOptions};
        if !self.export_settings.onto_b {
            return None;
        }
        let b = self.slots[super::session::Slot::Target.index()].as_ref()?;
        let super::session::ClipOrigin::File { path } = &b.source.origin else {
            return None;
        };
        if !motion_engine::export::is_gltf(path) {
            return None;
        }
        let b_animation = b
            .source
            .animation
            .clone()
            .or_else(|| b.animations.first().cloned());
        let a2 = self.slots[super::session::Slot::SourceNew.index()]
            .as_ref()
            .map_or("B'".to_string(), |a| a.clip.name.clone());
        let name = self.export_settings.animation_name.trim();
        let animation_name = if name.is_empty() {
            default_animation_name(b_animation.as_deref(), &a2)
        } else {
            name.to_string()
        };
        Some((
            OntoOptions {
                original: path.clone(),
                original_animation: b.source.animation.clone(),
                animation_name,
                keep_other_animations: self.export_settings.keep_other_animations,
            },
            b.source.z_up,
        ))
    }

    /// The animations an export onto B's file will hold (for the menu), or `None`.
    pub fn export_animation_names(&self) -> Option<Vec<String>> {
        let (options, _) = self.export_onto_options()?;
        let b = self.slots[super::session::Slot::Target.index()].as_ref()?;
        Some(motion_engine::export::gltf::onto::output_animation_names(
            &b.animations,
            options.keep_other_animations,
            &options.animation_name,
        ))
    }

    /// Writes B' (the shown solution) on an export thread, to a temporary file then
    /// renamed; a .glb/.gltf onto B's own file when the export settings say so.
    pub fn export(&mut self, path: PathBuf) {
        let onto = self.export_onto_options();
        let Some(clip) = self.result_clip.clone() else {
            self.error("Nothing to export yet: solve first (Solver, Run).");
            return;
        };
        if self.is_solving() {
            self.info("Exporting the current iterate; the solve is still running.");
        }
        let wake = self.wake.clone();
        let label = format!("export {}", path.display());
        self.export_task = Some(Task::spawn("export", label, wake, move || {
            match onto {
                Some((options, z_up)) => {
                    // B was turned from Z-up on load: its file is not.
                    let clip = if z_up {
                        clip.turned_about_x(std::f64::consts::FRAC_PI_2)
                    } else {
                        (*clip).clone()
                    };
                    motion_engine::export::write_clip_onto(&path, &clip, Some(&options))
                }
                None => motion_engine::export::write_clip(&path, &clip),
            }
            .map(|()| path)
            .map_err(anyhow::Error::from)
        }));
    }
}
