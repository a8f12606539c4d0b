//! The eframe app: owns the `AppState` (the state types the panels read) and the
//! panels' own `UiState`, and is where the commands the panels emit are applied
//! (`commands.rs`). Each frame it drains its workers, lays out the panels, applies the
//! commands, advances playback and autosaves. Persisted state is `state::session`;
//! runtime state (loaded clips, threads, GPU handles) is kept apart from it.

pub mod commands;

use crate::state::jobs::JobDone;
use crate::state::session::{Autosave, Slot};
use crate::state::solve::SolveNews;
use crate::state::{AppState, Command, Recovery};
use crate::ui::{self, UiState};
use crate::worker::Wake;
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
    /// Open these clips in these slots (instead of a demo case).
    pub clips: Vec<(crate::state::session::Slot, PathBuf)>,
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

/// CPU time of each UI frame (layout + scene preparation), for `--frame-stats` and
/// `bench`.
#[derive(Default, Debug, Clone)]
pub struct FrameTimes {
    pub secs: Vec<f64>,
    /// Frames drawn while the solver was streaming.
    pub while_solving: Vec<f64>,
    /// In a window: each whole frame, the UI and its painting (eframe's `cpu_usage`:
    /// tessellation, the viewport's render and the submission, not the vsync wait),
    /// and those while the solver streamed.
    pub whole_secs: Vec<f64>,
    pub whole_while_solving: Vec<f64>,
    /// In a window: the time from one frame's start to the next's (the window's own
    /// pace: presentation, and the GPU's work when the GPU is the CPU, included), and
    /// those while the solver streamed.
    pub intervals: Vec<f64>,
    pub intervals_while_solving: Vec<f64>,
    last_frame_start: Option<Instant>,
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
    state: AppState,
    ui: UiState,
    frame_times: FrameTimes,
    frame_stats: bool,
    /// `--frame-stats` printed them (on the termination signal or at exit): once.
    frame_stats_printed: bool,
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
            state: AppState::new(wake, options.autosave.clone(), options.solve_on_start),
            ui: UiState::default(),
            frame_times: FrameTimes::default(),
            frame_stats: options.frame_stats,
            frame_stats_printed: false,
        };
        let lost = options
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
                    app.state.set_recovery(Some(Recovery {
                        session: s,
                        file: newest.path,
                    }));
                }
                Err(e) => app.error(format!(
                    "The autosaved session {} could not be read: {e:#}",
                    newest.path.display()
                )),
            }
        }
        if let Some(path) = &options.session {
            app.apply(Command::OpenSession(path.clone()));
        } else if !options.clips.is_empty() {
            for (slot, path) in &options.clips {
                app.apply(Command::LoadFiles {
                    slot: Some(*slot),
                    paths: vec![path.clone()],
                });
            }
        } else if let Some(case) = &options.demo {
            app.apply(Command::LoadDemo(case.clone()));
        }
        app
    }

    /// What the panels read.
    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// The panels' own state: the dock's layout, where the cards and the viewport were
    /// laid out last frame and what the viewport drew.
    pub fn ui_state(&self) -> &UiState {
        &self.ui
    }

    pub fn frame_times(&self) -> &FrameTimes {
        &self.frame_times
    }

    /// Forgets the frames timed so far (the first frames warm caches).
    pub fn reset_frame_times(&mut self) {
        self.frame_times = FrameTimes::default();
    }

    pub fn is_solving(&self) -> bool {
        self.state.is_solving()
    }

    pub fn is_busy(&self) -> bool {
        self.state.is_busy()
    }

    fn info(&mut self, text: impl Into<String>) {
        self.state.status_mut().info(text);
    }

    fn error(&mut self, text: impl Into<String>) {
        self.state.status_mut().error(text);
    }

    /// Re-runs the analysis (prepare only) a moment after the last change; with live
    /// re-solve, an edit of a solved document re-solves at once instead.
    fn analysis_changed(&mut self) {
        if self.state.project().slots_full() {
            let live = self.live_resolve_due();
            self.state.solve_mut().analysis_changed(live);
        }
        self.state.project_mut().schedule_autosave();
    }

    /// Whether the next worker re-solves live: the option is on, and a shown B' was
    /// edited since its solve (warm-started from it).
    fn live_resolve_due(&self) -> bool {
        let solve = self.state.solve();
        self.state.project().view().live_resolve && solve.solution().is_some() && solve.is_stale()
    }

    fn start_worker(&mut self, solve: bool) {
        self.start_worker_quietly(solve, false);
    }

    /// Starts the worker; `quiet` leaves the status line alone (a live re-solve starts
    /// on every step of a drag).
    fn start_worker_quietly(&mut self, solve: bool, quiet: bool) {
        let request = match self.state.request() {
            Ok(r) => r,
            Err(e) => {
                if solve {
                    self.state.solve_mut().set_solve_error(e.clone());
                    self.error(e);
                }
                return;
            }
        };
        if solve && !quiet {
            self.info("Solving…");
            eprintln!("solver: started");
        }
        self.state.solve_mut().start(request, solve);
    }

    fn start_solve(&mut self) {
        self.start_worker(true);
        self.state.project_mut().schedule_autosave();
    }

    /// Drains finished tasks and the worker.
    pub fn poll(&mut self) {
        for done in self.state.jobs_mut().poll() {
            match done {
                JobDone::Imported {
                    slot,
                    label,
                    result,
                } => self.finish_import(slot, &label, result),
                JobDone::DemoOpened(Ok(case)) => self.install_demo(*case),
                JobDone::DemoOpened(Err(e)) => self.error(e),
                JobDone::Exported(Ok(path)) => {
                    self.info(format!("Exported B' to {}", path.display()))
                }
                JobDone::Exported(Err(e)) => self.error(format!("Export failed: {e}")),
            }
        }
        if self.state.solve().analysis_is_due() && !self.is_solving() {
            let live = self.live_resolve_due();
            self.start_worker_quietly(live, live);
        }
        self.poll_worker();
        let batch_ended = self.state.batch_mut().poll();
        self.state.refresh_batch_replaces(batch_ended.is_some());
        if let Some(message) = batch_ended {
            self.info(message);
        }
        if self.state.solve().wants_solve_when_ready()
            && self.state.project().slots_full()
            && !self.state.jobs().is_loading()
        {
            self.state.solve_mut().take_solve_when_ready();
            self.start_solve();
        }
        if self.state.project_mut().take_due_autosave() {
            self.write_autosave();
        }
    }

    fn poll_worker(&mut self) {
        for news in self.state.solve_mut().poll() {
            match news {
                SolveNews::Prepared { first } => self.state.project_mut().prepared(first),
                SolveNews::Finished => {
                    if let Some(s) = self.state.solve().last_solve() {
                        let text = format!(
                            "Solved in {} iterations ({:.2} s): E {:.4} -> {:.4} ({:?})",
                            s.result.iterations,
                            s.solver_secs,
                            s.initial_objective(),
                            s.final_objective(),
                            s.stop_reason()
                        );
                        self.info(text);
                    }
                    self.state.project_mut().schedule_autosave();
                }
                SolveNews::Failed(message) => self.error(message),
            }
        }
    }

    fn finish_import(
        &mut self,
        slot: Slot,
        label: &str,
        result: Result<Box<crate::state::loading::LoadedClip>, String>,
    ) {
        match result {
            Ok(loaded) => {
                self.info(format!(
                    "Loaded {} into {} ({} frames)",
                    loaded.source.label(),
                    slot.short(),
                    loaded.clip.frame_count()
                ));
                self.state.project_mut().set_slot(slot, *loaded);
                self.state.solve_mut().clear_solution();
                self.state.project_mut().request_frame_all_unless_kept();
                self.analysis_changed();
            }
            Err(e) => {
                self.error(format!("Could not load {label} into {}: {e}", slot.short()));
                self.state.project_mut().set_slot_error(slot, e);
            }
        }
    }

    fn install_demo(&mut self, case: crate::state::loading::DemoCase) {
        let project = self.state.project_mut();
        project.replace_document(case.document);
        for (slot, clip) in Slot::ALL.into_iter().zip(case.clips) {
            project.set_slot(slot, clip);
        }
        self.state.solve_mut().clear_solution();
        self.state.playback_mut().rewind();
        self.info(format!("Opened the demo case {}", case.case));
        self.analysis_changed();
        self.state.project_mut().request_frame_all_unless_kept();
    }

    fn write_autosave(&mut self) {
        self.state.project_mut().keep_layout(self.ui.layout());
        let Some(a) = self.state.project().autosave() else {
            return;
        };
        if let Err(e) = a.write(self.state.project().session()) {
            self.error(format!("Autosave failed: {e:#}"));
        }
    }

    /// One UI frame: drain workers, lay out, apply commands. Timed (CPU side).
    pub fn frame_ui(&mut self, ui: &mut eframe::egui::Ui) {
        let started = Instant::now();
        self.poll();
        let mut commands = Vec::new();
        ui::app_ui(ui, &self.state, &mut self.ui, &mut commands);
        if !commands.is_empty() {
            // What the commands change shows on the next frame.
            ui.ctx().request_repaint();
        }
        for c in commands {
            self.apply(c);
        }
        let dt = ui.input(|i| i.stable_dt).min(0.1) as f64;
        let duration = self.state.duration_secs();
        let view = self.state.project().view().clone();
        if self.state.playback_mut().advance(dt, &view, duration) {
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
        self.state.solve_mut().cancel();
        self.state.project_mut().stop_autosave();
        if self.frame_stats && !std::mem::replace(&mut self.frame_stats_printed, true) {
            let t = &self.frame_times;
            for (label, v) in [
                ("UI frame (all frames", &t.secs),
                ("UI frame (while solving", &t.while_solving),
                ("whole frame with painting (all frames", &t.whole_secs),
                (
                    "whole frame with painting (while solving",
                    &t.whole_while_solving,
                ),
                ("frame interval, start to start (all frames", &t.intervals),
                (
                    "frame interval, start to start (while solving",
                    &t.intervals_while_solving,
                ),
            ] {
                if let Some((median, p99, max)) = FrameTimes::summary(v) {
                    println!(
                        "{label}, {} frames): median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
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
    fn ui(&mut self, ui: &mut eframe::egui::Ui, frame: &mut eframe::Frame) {
        // The previous frame's: counted with this frame's solving state, one frame late.
        if self.frame_stats {
            let solving = self.is_solving();
            let t = &mut self.frame_times;
            let now = Instant::now();
            let previous = t.last_frame_start.replace(now);
            if let Some(secs) = frame.info().cpu_usage {
                t.whole_secs.push(f64::from(secs));
                if solving {
                    t.whole_while_solving.push(f64::from(secs));
                }
            }
            if let Some(p) = previous {
                t.intervals.push((now - p).as_secs_f64());
                if solving {
                    t.intervals_while_solving.push((now - p).as_secs_f64());
                }
            }
        }
        if TERMINATE.load(std::sync::atomic::Ordering::SeqCst) {
            if !CLOSING.swap(true, std::sync::atomic::Ordering::SeqCst) {
                eprintln!("app: closing on a termination signal");
                // Ended here, not only in `on_exit`: no frame after this one may write
                // an autosave that would then be offered as lost.
                self.shutdown();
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

/// Whether a panic says the window system's connection is gone (winit unwraps its X11
/// or Wayland connection's error: the X server exited, an SSH tunnel closed).
pub fn is_display_lost(message: &str, file: &str) -> bool {
    let in_window_system =
        file.contains("winit") || file.contains("x11rb") || file.contains("wayland");
    let about_connection = ["Connection", "connection", "BrokenPipe", "Broken pipe"]
        .iter()
        .any(|w| message.contains(w));
    in_window_system && about_connection
}

/// The display went away under the window: a clean end, not a crash. The session is
/// kept (`Autosave::keep_as_session`) and the process exits with status 0.
fn on_display_lost(autosave: Option<&Autosave>) -> ! {
    TERMINATE.store(true, std::sync::atomic::Ordering::SeqCst);
    match autosave.and_then(Autosave::keep_as_session) {
        Some(kept) => eprintln!(
            "app: the display went away; the session is saved as {} (File > Open Recent)",
            kept.display()
        ),
        None => eprintln!("app: the display went away; nothing was changed, nothing to save"),
    }
    std::process::exit(0)
}

pub fn run_native(options: AppOptions) -> anyhow::Result<()> {
    let autosave = options.autosave.clone();
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        let file = info.location().map_or("", |l| l.file());
        if is_display_lost(message, file) {
            on_display_lost(autosave.as_ref());
        }
        default_hook(info);
    }));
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

#[cfg(test)]
mod tests {
    use super::is_display_lost;

    #[test]
    fn a_lost_display_is_told_from_other_panics() {
        // What winit 0.30 panics with when the X server exits under it.
        let winit = "/root/.cargo/registry/src/index.crates.io-1949cf8c6b5b557f/winit-0.30.13/src/platform_impl/linux/x11/window.rs";
        let message = "called `Result::unwrap()` on an `Err` value: Connection(IoError(Custom { kind: Other, error: UnknownError }))";
        assert!(is_display_lost(message, winit));
        // The app's own bugs stay panics.
        assert!(!is_display_lost(
            message,
            "crates/motion-app/src/ui/viewport.rs"
        ));
        assert!(!is_display_lost("index out of bounds", winit));
    }
}
