//! Where the commands are applied: the one place that changes the app's state on the
//! panels' behalf (`state::Command`). Document edits go through the undo history;
//! changes of what the session keeps schedule the autosave.

use super::App;
use crate::state::loading::assign_slots;
use crate::state::session::{Autosave, ClipOrigin, ClipSource, Session, Slot};
use crate::state::Command;
use motion_engine::constraints::PoseConstraint;
use motion_engine::correspondence::parts::PartOverride;
use motion_engine::correspondence::ManualPair;
use std::path::{Path, PathBuf};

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
                // A dropped session opens it (alone; with clips, the clips load).
                if let [one] = paths.as_slice() {
                    if one
                        .extension()
                        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
                    {
                        self.apply(Command::OpenSession(one.clone()));
                        return;
                    }
                }
                for p in &paths {
                    self.state.recent_mut().add(p);
                }
                let empty = Slot::ALL.map(|s| self.state.project().slot(s).is_none());
                for (slot, path) in assign_slots(slot, empty, paths.len())
                    .into_iter()
                    .zip(paths)
                {
                    self.import(slot, ClipSource::file(path));
                }
            }
            Command::SetSlotSource(slot, source) => self.import(slot, source),
            Command::LoadDemo(case) => {
                self.info(format!("Opening the demo case {case}…"));
                self.state.jobs_mut().open_demo(case, None);
            }
            Command::Edit(label, f) => {
                if self.state.project_mut().edit(&label, f) {
                    self.document_changed();
                }
            }
            Command::Undo => {
                if self.state.project_mut().undo() {
                    self.info("Undo");
                    self.document_changed();
                }
            }
            Command::Redo => {
                if self.state.project_mut().redo() {
                    self.info("Redo");
                    self.document_changed();
                }
            }
            Command::ShowBatch(open) => self.state.batch_mut().set_open(open),
            Command::BatchAdd(paths) => match self.state.batch_mut().add(&paths) {
                Ok(n) => self.info(format!("Batch: {n} clip(s) added")),
                Err(e) => self.error(format!("Batch: {e}")),
            },
            Command::BatchRemove(i) => self.state.batch_mut().remove(i),
            Command::BatchClear => self.state.batch_mut().clear(),
            Command::BatchOutDir(dir) => self.state.batch_mut().set_out_dir(dir),
            Command::BatchRun => match self.state.batch_plan() {
                Ok(plan) => {
                    let n = plan.clips.len();
                    self.state.batch_mut().start(plan);
                    self.info(format!("Batch: running the setup over {n} clip(s)…"));
                }
                Err(e) => self.error(format!("Batch: {e}")),
            },
            Command::BatchCancel => {
                self.state.batch().cancel();
                self.info("Batch: cancelling; the job under way stops within an iteration");
            }
            Command::Solve => self.start_solve(),
            Command::Stop => {
                if self.state.solve_mut().stop() {
                    self.info("Stopping the solve…");
                }
            }
            Command::Reset => {
                let solve = self.state.solve_mut();
                solve.cancel();
                solve.clear_solution();
                self.info("Reset: B' cleared; the next solve starts from the initial guess");
                self.analysis_changed();
            }
            Command::Export(path) => self.export(path),
            Command::SetExportSettings(s) => self.state.set_export_settings(s),
            Command::SaveSession(path) => {
                self.state.project_mut().keep_layout(self.ui.layout());
                match self.state.project().session().save(&path) {
                    Ok(()) => {
                        self.state.recent_mut().add(&path);
                        self.info(format!("Saved the session to {}", path.display()))
                    }
                    Err(e) => self.error(format!("{e:#}")),
                }
            }
            Command::OpenSession(path) => match Session::load(&path) {
                Ok(s) => {
                    self.state.recent_mut().add(&path);
                    self.open_session(s)
                }
                Err(e) => self.error(format!("Could not open the session: {e:#}")),
            },
            Command::SavePairs(path) => {
                let pairs = &self.state.project().document().pairs;
                let n = pairs.len();
                match write_json(&path, pairs) {
                    Ok(()) => self.info(format!("Saved {n} pairs to {}", path.display())),
                    Err(e) => self.error(format!("{e:#}")),
                }
            }
            Command::LoadPairs(path) => match read_json::<Vec<ManualPair>>(&path) {
                Ok(pairs) => self.apply(Command::edit("load pairs", move |d| d.pairs = pairs)),
                Err(e) => self.error(format!("Could not load pairs: {e:#}")),
            },
            Command::SaveConstraints(path) => {
                let c = &self.state.project().document().constraints;
                let n = c.len();
                match write_json(&path, c) {
                    Ok(()) => self.info(format!("Saved {n} constraints to {}", path.display())),
                    Err(e) => self.error(format!("{e:#}")),
                }
            }
            Command::LoadConstraints(path) => match read_json::<Vec<PoseConstraint>>(&path) {
                Ok(c) => self.apply(Command::edit("load constraints", move |d| {
                    d.constraints = c
                })),
                Err(e) => self.error(format!("Could not load constraints: {e:#}")),
            },
            Command::SavePartMap(path) => {
                let map = &self
                    .state
                    .project()
                    .document()
                    .settings
                    .correspondence
                    .part_map;
                let n = map.len();
                match write_json(&path, map) {
                    Ok(()) => self.info(format!(
                        "Saved the part map ({n} chains set by hand) to {}",
                        path.display()
                    )),
                    Err(e) => self.error(format!("{e:#}")),
                }
            }
            Command::LoadPartMap(path) => match read_json::<Vec<PartOverride>>(&path) {
                Ok(map) => self.apply(Command::edit("load part map", move |d| {
                    d.settings.correspondence.part_map = map
                })),
                Err(e) => self.error(format!("Could not load the part map: {e:#}")),
            },
            Command::Seek(t) => {
                let duration = self.state.duration_secs();
                self.state.playback_mut().seek(t, duration);
            }
            Command::TogglePlay => self.state.playback_mut().toggle(),
            Command::SetView(view) => {
                if self.state.project_mut().set_view(view) {
                    self.state.project_mut().schedule_autosave();
                }
            }
            Command::SetCamera(camera) => {
                if self.state.project_mut().set_camera(camera) {
                    self.state.project_mut().schedule_autosave();
                }
            }
            Command::FrameAll => self.state.project_mut().request_frame_all(true),
            Command::Framed(camera) => {
                let project = self.state.project_mut();
                project.request_frame_all(false);
                if project.set_camera(camera) {
                    project.schedule_autosave();
                }
            }
            Command::SetLayout(layout) => {
                self.ui.set_layout(*layout);
                self.state.project_mut().schedule_autosave();
            }
            Command::Select(pick) => self.state.selection_mut().set_pick(pick),
            Command::SelectConstraint(i) => self.state.selection_mut().set_constraint(i),
            Command::SetPairing(on) => self.state.selection_mut().set_pairing(on),
            Command::PairSource(marker) => {
                self.state.selection_mut().set_pending_pair_source(marker)
            }
            Command::ClearStatus => self.state.status_mut().clear(),
            Command::RestoreRecovery => {
                if let Some(r) = self.state.take_recovery() {
                    self.info("Restored the autosaved session");
                    self.open_session(r.session);
                    self.state.project_mut().schedule_autosave();
                    Autosave::forget(&r.file);
                }
            }
            Command::DiscardRecovery => {
                if let Some(r) = self.state.take_recovery() {
                    Autosave::forget(&r.file);
                }
            }
        }
    }

    fn document_changed(&mut self) {
        self.state.solve_mut().document_changed();
        self.analysis_changed();
    }

    fn import(&mut self, slot: Slot, source: ClipSource) {
        if let ClipOrigin::DemoCase { case } = &source.origin {
            self.apply(Command::LoadDemo(case.clone()));
            return;
        }
        self.info(format!(
            "Importing {} into {}…",
            source.label(),
            slot.short()
        ));
        self.state.jobs_mut().import(slot, source);
    }

    fn open_session(&mut self, s: Session) {
        let demo = s.slots.iter().flatten().find_map(|c| match &c.origin {
            ClipOrigin::DemoCase { case } => Some(case.clone()),
            ClipOrigin::File { .. } => None,
        });
        if let Some(layout) = s.layout.clone() {
            self.ui.set_layout(layout.repaired());
        }
        let document = s.document.clone();
        let sources = s.slots.clone();
        self.state.project_mut().open(s);
        let solve = self.state.solve_mut();
        solve.forget_problem();
        solve.clear_solution();
        if let Some(case) = demo {
            // The demo's clips come with the case; the session's document wins.
            self.state.jobs_mut().open_demo(case, Some(document));
        }
        for slot in Slot::ALL {
            if let Some(src) = sources[slot.index()].clone() {
                if matches!(src.origin, ClipOrigin::File { .. }) {
                    self.import(slot, src);
                }
            }
        }
        self.state.project_mut().schedule_autosave();
    }

    /// Writes B' (the shown solution) on an export thread, to a temporary file then
    /// renamed; a .glb/.gltf onto B's own file when the export settings say so.
    fn export(&mut self, path: PathBuf) {
        let onto = self.state.export_onto_options();
        let Some(clip) = self.state.solve().result_clip().cloned() else {
            self.error("Nothing to export yet: solve first (Solver, Run).");
            return;
        };
        if self.is_solving() {
            self.info("Exporting the current iterate; the solve is still running.");
        }
        self.state.jobs_mut().export(path, clip, onto);
    }
}
