//! The eframe app: a view over the core. `Session` is the persisted state (serde);
//! everything else here is runtime state (loaded clips, the prepared problem, worker
//! threads, GPU handles). Each frame the app drains its workers, lays out the panels
//! (which only emit `Command`s), applies the commands and autosaves.

pub mod commands;
pub mod loading;
pub mod scene;
pub mod session;

use crate::analysis::EigenView;
use crate::ui::{self, UiState};
use crate::worker::{Finished, SolveEvent, SolveJob, SolveWorker, Task, Wake};
pub use commands::Command;
use loading::{DemoCase, LoadedClip};
use motion_engine::clip::Clip;
use motion_engine::pipeline::{Prepared, TransferRequest};
use motion_engine::transfer::Coordinations;
use scene::Pick;
use session::{Autosave, History, Session, Slot};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How the app starts.
#[derive(Clone, Debug, Default)]
pub struct AppOptions {
    /// Open this session file.
    pub session: Option<PathBuf>,
    /// Open this demo case (`demo::CASES`); the app's default is dog-march.
    pub demo: Option<String>,
    /// Solve as soon as the clips are in.
    pub solve_on_start: bool,
    /// Where the autosave lives; `None` turns autosave off.
    pub autosave: Option<Autosave>,
    /// Print UI frame-time statistics on exit.
    pub frame_stats: bool,
}

impl AppOptions {
    /// `motion-analogies` with no arguments: the dog march, solved and playing.
    pub fn demo_default() -> AppOptions {
        AppOptions {
            demo: Some("dog-march".into()),
            solve_on_start: true,
            autosave: Some(Autosave::default_location()),
            ..AppOptions::default()
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    Info,
    Error,
}

#[derive(Clone, Debug)]
pub struct StatusMessage {
    pub level: Level,
    pub text: String,
}

/// The last solve, as the solver panel reports it.
#[derive(Clone, Debug)]
pub struct SolveSummary {
    pub iterations: usize,
    pub initial_objective: f64,
    pub final_objective: f64,
    pub stop_reason: String,
    pub warm_started: bool,
    pub solve_secs: f64,
    pub locomotion: motion_engine::report::LocomotionReport,
    /// Per pose constraint, the largest joint-angle error of B' at its frame (rad).
    pub pose_residuals_rad: Vec<f64>,
}

/// CPU time of each UI frame (layout + scene preparation), for `--frame-stats` and
/// `bench`.
#[derive(Default, Debug, Clone)]
pub struct FrameTimes {
    pub secs: Vec<f64>,
    /// Frames drawn while the solver was streaming.
    pub while_solving: Vec<f64>,
}

impl FrameTimes {
    pub fn summary(values: &[f64]) -> Option<(f64, f64, f64)> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let median = v[v.len() / 2];
        let p99 = v[((v.len() as f64 * 0.99) as usize).min(v.len() - 1)];
        Some((median, p99, *v.last().unwrap()))
    }
}

pub struct App {
    pub session: Session,
    pub history: History,
    pub autosave: Option<Autosave>,
    autosave_due: Option<Instant>,
    pub slots: [Option<LoadedClip>; 3],
    pub slot_errors: [Option<String>; 3],
    pub imports: Vec<(Slot, Task<anyhow::Result<LoadedClip>>)>,
    pub demo_load: Option<Task<anyhow::Result<DemoCase>>>,
    pub export_task: Option<Task<anyhow::Result<PathBuf>>>,
    /// How File → Export B' writes a glTF file.
    pub export_settings: commands::ExportSettings,
    pub worker: Option<SolveWorker>,
    pub prepared: Option<Arc<Prepared>>,
    pub eigen: Option<EigenView>,
    pub analysis_error: Option<String>,
    analysis_due: Option<Instant>,
    pub solution: Option<Coordinations>,
    pub result_clip: Option<Arc<Clip>>,
    pub objective_history: Vec<f64>,
    pub last_solve: Option<SolveSummary>,
    pub solve_error: Option<String>,
    /// The document changed since the shown solution was solved.
    pub solution_stale: bool,
    solve_when_ready: bool,
    pub time_secs: f64,
    pub playing: bool,
    pub selection: Option<Pick>,
    pub pending_pair_source: Option<usize>,
    pub status: Vec<StatusMessage>,
    /// An autosaved session from a run that did not exit cleanly, offered back.
    pub recovery: Option<Session>,
    /// The file the offered session was lost in, forgotten once restored or declined.
    pub recovery_file: Option<std::path::PathBuf>,
    pub ui_state: UiState,
    pub frame_times: FrameTimes,
    frame_stats: bool,
    last_edit: Option<(String, Instant)>,
    /// A session was opened: keep its camera until its clips are in and analysed.
    pub(crate) keep_camera: bool,
    pub(crate) wake: Wake,
}

impl App {
    /// The app in a window: installs the viewport's GPU pipelines.
    pub fn new(cc: &eframe::CreationContext<'_>, options: AppOptions) -> App {
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            crate::render::ViewportRenderer::install(rs);
        }
        App::with_context(cc.egui_ctx.clone(), options)
    }

    /// The app over an egui context, with or without a renderer (bench, tests).
    pub fn with_context(ctx: eframe::egui::Context, options: AppOptions) -> App {
        let wake_ctx = ctx.clone();
        let wake: Wake = Arc::new(move || wake_ctx.request_repaint());
        let mut app = App {
            session: Session::default(),
            history: History::default(),
            autosave: options.autosave.clone(),
            autosave_due: None,
            slots: [None, None, None],
            slot_errors: [None, None, None],
            imports: Vec::new(),
            demo_load: None,
            export_task: None,
            export_settings: commands::ExportSettings::default(),
            worker: None,
            prepared: None,
            eigen: None,
            analysis_error: None,
            analysis_due: None,
            solution: None,
            result_clip: None,
            objective_history: Vec::new(),
            last_solve: None,
            solve_error: None,
            solution_stale: false,
            solve_when_ready: options.solve_on_start,
            time_secs: 0.0,
            playing: true,
            selection: None,
            pending_pair_source: None,
            status: Vec::new(),
            recovery: None,
            recovery_file: None,
            ui_state: UiState::default(),
            frame_times: FrameTimes::default(),
            frame_stats: options.frame_stats,
            last_edit: None,
            keep_camera: false,
            wake,
        };
        let lost = app
            .autosave
            .as_ref()
            .map(Autosave::lost_sessions)
            .unwrap_or_default();
        if let Some(newest) = lost.into_iter().next() {
            match newest.session {
                Ok(s) => {
                    eprintln!(
                        "autosave: offering the session left by the last run ({} pairs, {} constraints)",
                        s.document.pairs.len(),
                        s.document.constraints.len()
                    );
                    app.recovery = Some(s);
                    app.recovery_file = Some(newest.path);
                }
                Err(e) => app.error(format!(
                    "The autosaved session {} could not be read: {e:#}",
                    newest.path.display()
                )),
            }
        }
        if let Some(path) = &options.session {
            app.apply(Command::OpenSession(path.clone()));
        } else if let Some(case) = &options.demo {
            app.apply(Command::LoadDemo(case.clone()));
        }
        app
    }

    pub fn info(&mut self, text: impl Into<String>) {
        self.status.push(StatusMessage {
            level: Level::Info,
            text: text.into(),
        });
    }

    pub fn error(&mut self, text: impl Into<String>) {
        let text = text.into();
        eprintln!("error: {text}");
        self.status.push(StatusMessage {
            level: Level::Error,
            text,
        });
    }

    pub fn is_solving(&self) -> bool {
        self.worker
            .as_ref()
            .is_some_and(|w| w.solving && !w.is_done())
    }

    pub fn is_busy(&self) -> bool {
        !self.imports.is_empty()
            || self.demo_load.is_some()
            || self.export_task.is_some()
            || self.worker.as_ref().is_some_and(|w| !w.is_done())
            || self.analysis_due.is_some()
    }

    /// The common frame rate of the transfer (frames of A', B' and constraints).
    pub fn fps(&self) -> f64 {
        self.session.document.settings.fps
    }

    /// Seconds the timeline spans: B' when there is one, else A'.
    pub fn duration_secs(&self) -> f64 {
        self.result_clip
            .as_deref()
            .or(self.slots[Slot::SourceNew.index()]
                .as_ref()
                .map(|l| &*l.clip))
            .map_or(0.0, Clip::duration_secs)
    }

    pub fn current_frame(&self) -> usize {
        let last = (self.duration_secs() * self.fps()).round() as usize;
        ((self.time_secs * self.fps()).round() as usize).min(last)
    }

    /// The request for the slots and document, or why there is none.
    pub fn request(&self) -> Result<TransferRequest, String> {
        let clip = |s: Slot| {
            self.slots[s.index()]
                .as_ref()
                .map(|l| (*l.clip).clone())
                .ok_or_else(|| format!("Load a clip into the slot '{}' first.", s.title()))
        };
        let d = &self.session.document;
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

    fn slots_full(&self) -> bool {
        self.slots.iter().all(Option::is_some)
    }

    /// Re-runs the analysis (prepare only) a moment after the last change.
    pub(crate) fn analysis_changed(&mut self) {
        if self.slots_full() {
            self.analysis_due = Some(Instant::now() + Duration::from_millis(120));
        }
        self.schedule_autosave();
    }

    pub(crate) fn schedule_autosave(&mut self) {
        if self.autosave.is_some() {
            self.autosave_due = Some(Instant::now() + Duration::from_millis(300));
        }
    }

    fn start_worker(&mut self, solve: bool) {
        let request = match self.request() {
            Ok(r) => r,
            Err(e) => {
                if solve {
                    self.solve_error = Some(e.clone());
                    self.error(e);
                }
                return;
            }
        };
        if let Some(old) = self.worker.take() {
            old.cancel();
        }
        self.analysis_due = None;
        self.solve_error = None;
        let warm_start = if solve { self.solution.clone() } else { None };
        if solve {
            self.objective_history.clear();
            self.info("Solving…");
            eprintln!("solver: started");
        }
        self.worker = Some(SolveWorker::spawn(
            SolveJob {
                request,
                solve,
                warm_start,
            },
            self.wake.clone(),
        ));
    }

    pub(crate) fn start_solve(&mut self) {
        self.start_worker(true);
        self.schedule_autosave();
    }

    /// Drains finished tasks and the worker.
    pub fn poll(&mut self) {
        let mut i = 0;
        while i < self.imports.len() {
            match self.imports[i].1.poll() {
                None => i += 1,
                Some(result) => {
                    let (slot, task) = self.imports.remove(i);
                    self.finish_import(
                        slot,
                        &task.label,
                        result.and_then(|r| r.map_err(|e| format!("{e:#}"))),
                    );
                }
            }
        }
        if let Some(result) = self.demo_load.as_ref().and_then(Task::poll) {
            self.demo_load = None;
            match result.and_then(|r| r.map_err(|e| format!("{e:#}"))) {
                Ok(case) => self.install_demo(case),
                Err(e) => self.error(e),
            }
        }
        if let Some(result) = self.export_task.as_ref().and_then(Task::poll) {
            self.export_task = None;
            match result.and_then(|r| r.map_err(|e| format!("{e:#}"))) {
                Ok(path) => self.info(format!("Exported B' to {}", path.display())),
                Err(e) => self.error(format!("Export failed: {e}")),
            }
        }
        if self.analysis_due.is_some_and(|t| Instant::now() >= t) && !self.is_solving() {
            self.start_worker(false);
        }
        self.poll_worker();
        if self.solve_when_ready
            && self.slots_full()
            && self.imports.is_empty()
            && self.demo_load.is_none()
        {
            self.solve_when_ready = false;
            self.start_solve();
        }
        if self.autosave_due.is_some_and(|t| Instant::now() >= t) {
            self.autosave_due = None;
            self.write_autosave();
        }
    }

    fn poll_worker(&mut self) {
        let Some(worker) = self.worker.as_mut() else {
            return;
        };
        let (events, progress) = worker.poll();
        let cancelled = worker.is_cancelled();
        if let Some(p) = progress.filter(|_| !cancelled || self.is_solving()) {
            self.result_clip = Some(p.clip);
            self.objective_history = p.history;
            self.solution = Some(p.solution);
        }
        for e in events {
            match e {
                SolveEvent::Prepared(p, eigen) => {
                    if self.keep_camera {
                        self.keep_camera = false;
                        self.ui_state.frame_all_requested = false;
                    } else if self.prepared.is_none() {
                        self.ui_state.frame_all_requested = true;
                    }
                    self.eigen = Some(*eigen);
                    self.prepared = Some(p);
                    self.analysis_error = None;
                }
                SolveEvent::Finished(f) => self.finish_solve(*f),
                SolveEvent::Failed(message) => {
                    let was_solving = self.worker.as_ref().is_some_and(|w| w.solving);
                    if was_solving {
                        self.solve_error = Some(message.clone());
                    }
                    self.analysis_error = Some(message.clone());
                    self.error(message);
                }
            }
        }
        if self.worker.as_ref().is_some_and(SolveWorker::is_done) {
            self.worker = None;
        }
    }

    fn finish_solve(&mut self, f: Finished) {
        let summary = SolveSummary {
            iterations: f.iterations,
            initial_objective: f.initial_objective,
            final_objective: f.final_objective,
            stop_reason: format!("{:?}", f.stop_reason),
            warm_started: f.warm_started,
            solve_secs: f.solve_secs,
            locomotion: f.locomotion.clone(),
            pose_residuals_rad: f.pose_residuals_rad.clone(),
        };
        self.info(format!(
            "Solved in {} iterations ({:.2} s): E {:.4} -> {:.4} ({})",
            summary.iterations,
            summary.solve_secs,
            summary.initial_objective,
            summary.final_objective,
            summary.stop_reason
        ));
        self.result_clip = Some(f.clip);
        self.objective_history = f.history;
        self.solution = Some(f.solution);
        self.last_solve = Some(summary);
        self.solution_stale = false;
        self.schedule_autosave();
    }

    fn finish_import(&mut self, slot: Slot, label: &str, result: Result<LoadedClip, String>) {
        match result {
            Ok(loaded) => {
                self.info(format!(
                    "Loaded {} into {} ({} frames)",
                    loaded.source.label(),
                    slot.short(),
                    loaded.clip.frame_count()
                ));
                self.session.slots[slot.index()] = Some(loaded.source.clone());
                self.slots[slot.index()] = Some(loaded);
                self.slot_errors[slot.index()] = None;
                self.clear_solution();
                self.ui_state.frame_all_requested = !self.keep_camera;
                self.analysis_changed();
            }
            Err(e) => {
                self.error(format!("Could not load {label} into {}: {e}", slot.short()));
                self.slot_errors[slot.index()] = Some(e);
            }
        }
    }

    fn install_demo(&mut self, case: DemoCase) {
        self.history.record(self.session.document.clone());
        self.session.document = case.document;
        for (slot, clip) in Slot::ALL.into_iter().zip(case.clips) {
            self.session.slots[slot.index()] = Some(clip.source.clone());
            self.slots[slot.index()] = Some(clip);
            self.slot_errors[slot.index()] = None;
        }
        self.clear_solution();
        self.time_secs = 0.0;
        self.info(format!("Opened the demo case {}", case.case));
        self.analysis_changed();
        self.ui_state.frame_all_requested = !self.keep_camera;
    }

    /// Forgets B' and its solve (new clips, a reset): the next solve starts afresh.
    pub(crate) fn clear_solution(&mut self) {
        self.solution = None;
        self.result_clip = None;
        self.objective_history.clear();
        self.last_solve = None;
        self.solution_stale = false;
    }

    fn write_autosave(&mut self) {
        let Some(a) = self.autosave.clone() else {
            return;
        };
        self.keep_layout();
        if let Err(e) = a.write(&self.session) {
            self.error(format!("Autosave failed: {e:#}"));
        }
    }

    /// Records the document before an edit; edits with the same label in quick
    /// succession (a slider drag) are one undo step.
    pub(crate) fn record_edit(&mut self, label: &str) {
        let now = Instant::now();
        let coalesce = self.last_edit.as_ref().is_some_and(|(l, t)| {
            l == label && now.duration_since(*t) < Duration::from_millis(700)
        });
        if !coalesce {
            self.history.record(self.session.document.clone());
        }
        self.last_edit = Some((label.to_owned(), now));
    }

    /// One UI frame: drain workers, lay out, apply commands. Timed (CPU side).
    pub fn frame_ui(&mut self, ui: &mut eframe::egui::Ui) {
        let started = Instant::now();
        self.poll();
        let mut commands = Vec::new();
        ui::app_ui(ui, self, &mut commands);
        for c in commands {
            self.apply(c);
        }
        if self.playing && self.duration_secs() > 0.0 {
            let dt = ui.input(|i| i.stable_dt).min(0.1) as f64;
            self.time_secs += dt * self.session.view.speed as f64;
            let d = self.duration_secs();
            if self.time_secs > d {
                if self.session.view.looping {
                    self.time_secs = self.time_secs.rem_euclid(d.max(1e-6));
                } else {
                    self.time_secs = d;
                    self.playing = false;
                }
            }
            ui.ctx().request_repaint();
        }
        if self.is_busy() {
            ui.ctx().request_repaint_after(Duration::from_millis(50));
        }
        let secs = started.elapsed().as_secs_f64();
        self.frame_times.secs.push(secs);
        if self.is_solving() {
            self.frame_times.while_solving.push(secs);
        }
    }

    /// On a clean exit the autosave is not needed.
    pub fn shutdown(&mut self) {
        if let Some(w) = &self.worker {
            w.cancel();
        }
        if let Some(a) = &self.autosave {
            a.clear();
        }
        if self.frame_stats {
            for (label, v) in [
                ("all frames", &self.frame_times.secs),
                ("while solving", &self.frame_times.while_solving),
            ] {
                if let Some((median, p99, max)) = FrameTimes::summary(v) {
                    println!(
                        "UI frame ({label}, {} frames): median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
                        v.len(),
                        median * 1e3,
                        p99 * 1e3,
                        max * 1e3
                    );
                }
            }
        }
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut eframe::egui::Ui, _frame: &mut eframe::Frame) {
        if TERMINATE.load(std::sync::atomic::Ordering::SeqCst) {
            if !CLOSING.swap(true, std::sync::atomic::Ordering::SeqCst) {
                eprintln!("app: closing on a termination signal");
                // Ended here, not only in `on_exit`: no frame after this one may write
                // an autosave that would then be offered as lost.
                self.shutdown();
                self.autosave = None;
            }
            ui.ctx()
                .send_viewport_cmd(eframe::egui::ViewportCommand::Close);
        }
        self.frame_ui(ui);
    }

    fn on_exit(&mut self) {
        self.shutdown();
    }
}

/// Opens the app window.
/// Set by SIGTERM or SIGINT: the window closes as if the user closed it, so the run
/// ends cleanly and leaves no autosave to be offered as lost.
static TERMINATE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static CLOSING: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static REPAINT: std::sync::OnceLock<eframe::egui::Context> = std::sync::OnceLock::new();

pub fn run_native(options: AppOptions) -> anyhow::Result<()> {
    ctrlc::set_handler(|| {
        TERMINATE.store(true, std::sync::atomic::Ordering::SeqCst);
        if let Some(ctx) = REPAINT.get() {
            ctx.request_repaint();
        }
    })
    .map_err(|e| anyhow::anyhow!("could not handle SIGTERM/SIGINT: {e}"))?;
    let native = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_title("Motion Analogies")
            .with_inner_size([1400.0, 900.0])
            .with_drag_and_drop(true),
        renderer: eframe::Renderer::Wgpu,
        multisampling: 0,
        depth_buffer: 0,
        ..eframe::NativeOptions::default()
    };
    eframe::run_native(
        "Motion Analogies",
        native,
        Box::new(move |cc| {
            let _ = REPAINT.set(cc.egui_ctx.clone());
            Ok(Box::new(App::new(cc, options)))
        }),
    )
    .map_err(|e| anyhow::anyhow!("could not open the window: {e}"))
}
