//! The app's state in a few named types, each with private fields, read by the panels
//! through methods: the `Project` (session, undo history, loaded clips, autosave),
//! the `Jobs` (imports, demo case, export), the `SolveState` (worker, prepared
//! problem, B', the last solve), `Playback`, `Selection` and `Status`; and the
//! `Command`s the panels emit instead of changing any of it. `app::App` owns an
//! `AppState` and applies the commands in one place.
//!
//! Depends on `worker`, `analysis` and `render` (the camera, the scene's vertex lists);
//! never on `ui` or `app`, so the panels can depend on it.

pub mod batch;
pub mod commands;
pub mod jobs;
pub mod layout;
pub mod loading;
pub mod playback;
pub mod project;
pub mod recent;
pub mod scene;
pub mod selection;
pub mod session;
pub mod solve;
pub mod status;

use batch::{Batch, BatchOnto, BatchPlan};
pub use commands::{Command, ExportSettings};
use jobs::Jobs;
use motion_engine::clip::Clip;
use motion_engine::export::gltf::onto::OntoOptions;
use motion_engine::pipeline::TransferRequest;
use playback::Playback;
use project::Project;
use selection::Selection;
use session::{Autosave, ClipOrigin, Session, Slot};
use solve::SolveState;
use status::Status;
use std::path::{Path, PathBuf};

/// An autosaved session from a run that did not exit cleanly, offered back.
pub struct Recovery {
    pub session: Session,
    /// The file it was lost in, forgotten once restored or declined.
    pub file: PathBuf,
}

/// Everything the panels read.
pub struct AppState {
    project: Project,
    jobs: Jobs,
    solve: SolveState,
    playback: Playback,
    selection: Selection,
    status: Status,
    recovery: Option<Recovery>,
    export_settings: ExportSettings,
    recent: recent::Recent,
    batch: Batch,
}

impl AppState {
    pub(crate) fn new(
        wake: crate::worker::Wake,
        autosave: Option<Autosave>,
        solve_when_ready: bool,
    ) -> AppState {
        let recent_store = autosave
            .as_ref()
            .and_then(|a| a.dir.parent().map(|d| d.join("recent.json")));
        AppState {
            recent: recent::Recent::load(recent_store),
            project: Project::new(autosave),
            jobs: Jobs::new(wake.clone()),
            batch: Batch::new(wake.clone()),
            solve: SolveState::new(wake, solve_when_ready),
            playback: Playback::default(),
            selection: Selection::default(),
            status: Status::default(),
            recovery: None,
            export_settings: ExportSettings::default(),
        }
    }

    pub fn project(&self) -> &Project {
        &self.project
    }

    pub fn jobs(&self) -> &Jobs {
        &self.jobs
    }

    pub fn solve(&self) -> &SolveState {
        &self.solve
    }

    pub fn playback(&self) -> &Playback {
        &self.playback
    }

    pub fn selection(&self) -> &Selection {
        &self.selection
    }

    pub fn status(&self) -> &Status {
        &self.status
    }

    /// The session offered back after a run that did not exit cleanly.
    pub fn recovery(&self) -> Option<&Recovery> {
        self.recovery.as_ref()
    }

    pub fn export_settings(&self) -> &ExportSettings {
        &self.export_settings
    }

    /// File → Open Recent's list.
    pub fn recent(&self) -> &recent::Recent {
        &self.recent
    }

    /// File → Batch…: its clips, folder and run.
    pub fn batch(&self) -> &Batch {
        &self.batch
    }

    pub(crate) fn batch_mut(&mut self) -> &mut Batch {
        &mut self.batch
    }

    pub(crate) fn recent_mut(&mut self) -> &mut recent::Recent {
        &mut self.recent
    }

    pub(crate) fn project_mut(&mut self) -> &mut Project {
        &mut self.project
    }

    pub(crate) fn jobs_mut(&mut self) -> &mut Jobs {
        &mut self.jobs
    }

    pub(crate) fn solve_mut(&mut self) -> &mut SolveState {
        &mut self.solve
    }

    pub(crate) fn playback_mut(&mut self) -> &mut Playback {
        &mut self.playback
    }

    pub(crate) fn selection_mut(&mut self) -> &mut Selection {
        &mut self.selection
    }

    pub(crate) fn status_mut(&mut self) -> &mut Status {
        &mut self.status
    }

    pub(crate) fn set_recovery(&mut self, recovery: Option<Recovery>) {
        self.recovery = recovery;
    }

    pub(crate) fn take_recovery(&mut self) -> Option<Recovery> {
        self.recovery.take()
    }

    pub(crate) fn set_export_settings(&mut self, settings: ExportSettings) {
        self.export_settings = settings;
    }

    pub fn is_solving(&self) -> bool {
        self.solve.is_solving()
    }

    /// Work is under way off the UI thread (the UI keeps repainting).
    pub fn is_busy(&self) -> bool {
        self.jobs.is_busy() || self.solve.is_busy() || self.batch.is_running()
    }

    /// The common frame rate of the transfer (frames of A', B' and constraints).
    pub fn fps(&self) -> f64 {
        self.project.document().settings.fps
    }

    /// Seconds the timeline spans: B' when there is one, else A'.
    pub fn duration_secs(&self) -> f64 {
        self.solve
            .result_clip()
            .map(|c| &**c)
            .or(self.project.slot(Slot::SourceNew).map(|l| &*l.clip))
            .map_or(0.0, Clip::duration_secs)
    }

    pub fn current_frame(&self) -> usize {
        let last = (self.duration_secs() * self.fps()).round() as usize;
        ((self.playback.time_secs() * self.fps()).round() as usize).min(last)
    }

    /// The request for the slots and document, or why there is none.
    pub fn request(&self) -> Result<TransferRequest, String> {
        let clip = |s: Slot| {
            self.project
                .slot(s)
                .map(|l| (*l.clip).clone())
                .ok_or_else(|| format!("Load a clip into the slot '{}' first.", s.title()))
        };
        let d = self.project.document();
        Ok(TransferRequest {
            source: clip(Slot::Source)?,
            source_new: clip(Slot::SourceNew)?,
            target: clip(Slot::Target)?,
            target_has_example: d.target_has_example,
            pairs: d.pairs.clone(),
            constraints: d.constraints.clone(),
            settings: d.settings.clone(),
        })
    }

    /// Why File → Batch… cannot run now, or `None` when it can (cheap: the window asks
    /// every frame).
    pub fn batch_blocker(&self) -> Option<String> {
        if self.batch.is_running() {
            Some("A batch is running.".into())
        } else if !self.project.slots_full() {
            Some("Load A, A' and B first: the batch runs their setup.".into())
        } else if self.batch.clips().is_empty() {
            Some("Add the A' clips to run.".into())
        } else if self.batch.out_dir().is_none() {
            Some("Choose the folder B' goes to.".into())
        } else {
            None
        }
    }

    /// What File → Batch… runs: the current setup (A, B, pairs, constraints,
    /// settings) over its clips, each B' into its folder, onto B's file as File →
    /// Export would write it.
    pub fn batch_plan(&self) -> Result<BatchPlan, String> {
        if let Some(why) = self.batch_blocker() {
            return Err(why);
        }
        let request = self.request()?;
        let target_stem = self
            .batch_target_stem()
            .ok_or("Load B first.".to_string())?;
        let onto = self.export_onto_options().map(|(options, z_up)| BatchOnto {
            options,
            z_up,
            b_animation: self.target_animation(),
        });
        Ok(BatchPlan {
            request,
            clips: self.batch.clips().to_vec(),
            out_dir: self
                .batch
                .out_dir()
                .map(Path::to_path_buf)
                .unwrap_or_default(),
            target_stem,
            onto,
        })
    }

    /// B's file stem as the batch's output names end (`<clip>__<B>.glb`).
    fn batch_target_stem(&self) -> Option<String> {
        let b = self.project.slot(Slot::Target)?;
        let stem = match &b.source.origin {
            ClipOrigin::File { path } => path
                .file_stem()
                .map_or(b.clip.name.clone(), |s| s.to_string_lossy().into_owned()),
            _ => b.clip.name.clone(),
        };
        Some(motion_engine::job::safe_stem(&stem))
    }

    /// Counts how many of the files File → Batch… would write are in its folder already
    /// (a run replaces them; the window says so before it starts). The disk is read
    /// only when the clips, the folder or B change, or with `recount` (a batch just
    /// wrote), never on every frame.
    pub(crate) fn refresh_batch_replaces(&mut self, recount: bool) {
        if !self.batch.is_open() || self.batch.is_running() {
            return;
        }
        let outputs = match (self.batch.out_dir(), self.batch_target_stem()) {
            (Some(dir), Some(stem)) => batch::output_paths(self.batch.clips(), &stem, dir),
            _ => Vec::new(),
        };
        self.batch.count_replaced(outputs, recount);
    }

    /// The animation of B's file the transfer reads (chosen, or the first that moves).
    fn target_animation(&self) -> Option<String> {
        let b = self.project.slot(Slot::Target)?;
        b.source
            .animation
            .clone()
            .or_else(|| b.animation_name().map(str::to_string))
            .or_else(|| b.animations.first().cloned())
    }

    /// B's file, when B came from a glTF file (an export can go onto it).
    pub fn target_gltf(&self) -> Option<&Path> {
        let b = self.project.slot(Slot::Target)?;
        match &b.source.origin {
            ClipOrigin::File { path } if motion_engine::export::is_gltf(path) => Some(path),
            _ => None,
        }
    }

    /// Export onto B's file, when asked for and B came from a glTF file: the options,
    /// and whether B was turned from Z-up (B' is turned back for the file).
    pub fn export_onto_options(&self) -> Option<(OntoOptions, bool)> {
        use motion_engine::export::gltf::onto::default_animation_name;
        if !self.export_settings.onto_b {
            return None;
        }
        let path = self.target_gltf()?;
        let b = self.project.slot(Slot::Target)?;
        let b_animation = self.target_animation();
        let a2 = self
            .project
            .slot(Slot::SourceNew)
            .map_or("B'".to_string(), |a| a.clip.name.clone());
        let name = self.export_settings.animation_name.trim();
        let animation_name = if name.is_empty() {
            default_animation_name(b_animation.as_deref(), &a2)
        } else {
            name.to_string()
        };
        Some((
            OntoOptions {
                original: path.to_path_buf(),
                original_animation: b
                    .source
                    .animation
                    .clone()
                    .or_else(|| b.animation.map(|i| i.to_string())),
                animation_name,
                keep_other_animations: self.export_settings.keep_other_animations,
            },
            b.source.z_up,
        ))
    }

    /// The animations an export onto B's file will hold (for the menu), or `None`.
    pub fn export_animation_names(&self) -> Option<Vec<String>> {
        let (options, _) = self.export_onto_options()?;
        let b = self.project.slot(Slot::Target)?;
        Some(motion_engine::export::gltf::onto::output_animation_names(
            &b.animations,
            options.keep_other_animations,
            &options.animation_name,
        ))
    }
}
