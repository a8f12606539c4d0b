//! Work off the UI thread. `SolveWorker` is the solver thread: a named thread owning a
//! copy of the request, which prepares the problem (analysis and correspondence),
//! then optionally solves it and streams every iterate. Lifecycle events go through a
//! bounded channel; iterates go through a one-slot mailbox in which the newest wins, so
//! a slow UI never holds the solver back. A cancel flag, also set in `Drop`, stops it
//! within one iteration. `Task` runs one short job (an import, an export) on a named
//! thread. The core knows nothing of threads: its solver reports through a callback.

use crate::analysis::EigenView;
use motion_engine::clip::Clip;
use motion_engine::job::Transfer;
use motion_engine::pipeline::{self, Prepared, TransferRequest};
use motion_engine::transfer::{self, Coordinations, ObjectiveTerms, SolveResult, StopReason};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, TryRecvError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Wakes the UI (egui's `request_repaint`) from a worker.
pub type Wake = Arc<dyn Fn() + Send + Sync>;

pub struct SolveJob {
    pub request: TransferRequest,
    /// Solve after preparing (otherwise only the analysis and correspondence).
    pub solve: bool,
    /// Start from this solution when its shape fits the new problem.
    pub warm_start: Option<Coordinations>,
}

/// The newest iterate, with the whole objective history so far.
#[derive(Clone)]
pub struct Progress {
    pub iteration: usize,
    pub terms: ObjectiveTerms,
    pub history: Vec<f64>,
    pub solution: Coordinations,
    /// Q_B' synthesised from this iterate.
    pub clip: Arc<Clip>,
}

/// A finished solve, from the worker to the panels: the core's `SolveResult` (the
/// solution, iterations, stop reason, objective terms and history) with what the worker
/// measured of B' off the UI thread.
#[derive(Clone, Debug)]
pub struct SolveOutcome {
    pub result: SolveResult,
    /// Started from the previous solution (its shape fitted the new problem).
    pub warm_started: bool,
    /// The solver's own time: the span of `transfer::solve` alone, as `bench` times it
    /// on the command line.
    pub solver_secs: f64,
    /// From the solve's start to the final clip: the solver, the preview thread's end,
    /// the synthesis with planted feet and the reports.
    pub final_clip_secs: f64,
    /// How B' steps and travels against the analogy.
    pub locomotion: motion_engine::report::LocomotionReport,
    /// Per pose constraint, the largest joint-angle error of B' at its frame (rad).
    pub pose_residuals_rad: Vec<f64>,
    /// The report's quality section: each measure of B' against B and the analogy.
    pub quality: motion_engine::quality::Quality,
    /// B''s curves beside B's and the frames where a measure is off (the timeline).
    pub curves: Arc<motion_engine::curves::Curves>,
}

impl SolveOutcome {
    /// E at the initial guess (or the warm start).
    pub fn initial_objective(&self) -> f64 {
        self.result.initial_terms.total
    }

    /// E at the solution.
    pub fn final_objective(&self) -> f64 {
        self.result.terms.total
    }

    pub fn stop_reason(&self) -> StopReason {
        self.result.stop_reason
    }
}

pub enum SolveEvent {
    /// The prepared problem and what the eigenmotion panel shows of it (computed here,
    /// off the UI thread).
    Prepared(Arc<Prepared>, Box<EigenView>),
    /// The solve's outcome and B' synthesised from its solution (planted feet).
    Finished {
        outcome: Box<SolveOutcome>,
        clip: Arc<Clip>,
    },
    Failed(String),
}

pub struct SolveWorker {
    cancel: Arc<AtomicBool>,
    events: Receiver<SolveEvent>,
    latest: Arc<Mutex<Option<Progress>>>,
    handle: Option<JoinHandle<()>>,
    solving: bool,
}

/// Iterates are synthesised into a clip for the viewport at most this often; the
/// objective history still gets every iterate.
const CLIP_INTERVAL: Duration = Duration::from_millis(100);
/// A warm-started solve's first preview waits this long.
const WARM_FIRST_PREVIEW: Duration = Duration::from_millis(400);

/// After each preview synthesis the preview thread rests this many times as long: at
/// most an eighth of one core. On two cores the solver's own two threads feel every
/// cycle taken from them (its per-frame sums are split in halves and joined).
const PREVIEW_IDLE_SHARE: u32 = 7;

/// The newest iterate waiting for the preview thread, and whether the solve is over.
#[derive(Default)]
struct PreviewQueue {
    state: Mutex<(Option<Pending>, bool)>,
    ready: std::sync::Condvar,
}

struct Pending {
    iteration: usize,
    terms: ObjectiveTerms,
    history: Vec<f64>,
    solution: Coordinations,
}

impl PreviewQueue {
    fn post(&self, p: Option<Pending>, done: bool) {
        if let Ok(mut s) = self.state.lock() {
            if p.is_some() {
                s.0 = p;
            }
            s.1 |= done;
        }
        self.ready.notify_one();
    }

    /// Waits up to `duration`, returning early once the solve is over, so that a
    /// resting preview thread never holds up the final result.
    fn rest(&self, duration: Duration) {
        if let Ok(s) = self.state.lock() {
            let _ = self.ready.wait_timeout_while(s, duration, |s| !s.1);
        }
    }

    /// The newest pending iterate, or `None` once the solve is over (the final clip
    /// supersedes any preview).
    fn take(&self) -> Option<Pending> {
        let mut s = self.state.lock().ok()?;
        loop {
            if s.1 {
                return None;
            }
            if let Some(p) = s.0.take() {
                return Some(p);
            }
            s = self.ready.wait(s).ok()?;
        }
    }

    fn is_done(&self) -> bool {
        self.state.lock().map_or(true, |s| s.1)
    }
}

/// Synthesises streamed iterates for the viewport on a thread of its own, so that the
/// solver never waits for it (a synthesis with planted feet costs more than an
/// iteration). Previews show v + F n on B''s path; the feet are planted in the final
/// clip. Nobody joins it: once the solve is over it publishes nothing more (checked
/// under the mailbox's lock, which `close_previews` takes after ending the queue) and
/// ends after the synthesis in hand.
fn spawn_preview(
    prepared: Arc<Prepared>,
    queue: Arc<PreviewQueue>,
    latest: Arc<Mutex<Option<Progress>>>,
    wake: Wake,
) {
    std::thread::Builder::new()
        .name("preview".into())
        .spawn(move || {
            while let Some(p) = queue.take() {
                let started = Instant::now();
                let clip = Arc::new(pipeline::synthesize_with(&prepared, &p.solution, false));
                queue.rest(started.elapsed() * PREVIEW_IDLE_SHARE);
                if let Ok(mut slot) = latest.lock() {
                    if queue.is_done() {
                        break;
                    }
                    *slot = Some(Progress {
                        iteration: p.iteration,
                        terms: p.terms,
                        history: p.history,
                        solution: p.solution,
                        clip,
                    });
                }
                wake();
            }
        })
        .expect("the OS can start a thread");
}

/// Ends the previews: none is published after this returns, and an unseen one is
/// dropped (the final clip follows).
fn close_previews(queue: &PreviewQueue, latest: &Mutex<Option<Progress>>) {
    queue.post(None, true);
    if let Ok(mut slot) = latest.lock() {
        *slot = None;
    }
}

impl SolveWorker {
    pub fn spawn(job: SolveJob, wake: Wake) -> SolveWorker {
        let cancel = Arc::new(AtomicBool::new(false));
        let latest = Arc::new(Mutex::new(None));
        // Three events at most per job: prepared, then finished or failed.
        let (tx, events) = sync_channel(4);
        let solving = job.solve;
        let handle = {
            let (cancel, latest) = (cancel.clone(), latest.clone());
            std::thread::Builder::new()
                .name("solver".into())
                .spawn(move || {
                    let outcome = run(job, &cancel, &latest, &tx, &wake);
                    if let Err(message) = outcome {
                        let _ = tx.send(SolveEvent::Failed(message));
                    }
                    wake();
                })
                .expect("the OS can start a thread")
        };
        SolveWorker {
            cancel,
            events,
            latest,
            handle: Some(handle),
            solving,
        }
    }

    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether this job solves (otherwise it only prepares the problem).
    pub fn is_solving(&self) -> bool {
        self.solving
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// Events since the last poll, and the newest iterate if there is a new one.
    pub fn poll(&mut self) -> (Vec<SolveEvent>, Option<Progress>) {
        let progress = self.latest.lock().map(|mut l| l.take()).unwrap_or(None);
        let mut events = Vec::new();
        loop {
            match self.events.try_recv() {
                Ok(e) => events.push(e),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    if let Some(h) = self.handle.take() {
                        if let Err(panic) = h.join() {
                            let why = panic
                                .downcast_ref::<String>()
                                .map(String::as_str)
                                .or_else(|| panic.downcast_ref::<&str>().copied())
                                .unwrap_or("unknown cause");
                            events.push(SolveEvent::Failed(format!(
                                "the solver stopped unexpectedly ({why}); the session is intact: \
                                 reset and solve again"
                            )));
                        }
                    }
                    break;
                }
            }
        }
        (events, progress)
    }

    pub fn is_done(&self) -> bool {
        self.handle.is_none()
    }

    /// Waits for the thread to end (tests and headless runs).
    pub fn join(&mut self) {
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for SolveWorker {
    fn drop(&mut self) {
        self.cancel();
    }
}

fn run(
    job: SolveJob,
    cancel: &AtomicBool,
    latest: &Arc<Mutex<Option<Progress>>>,
    tx: &std::sync::mpsc::SyncSender<SolveEvent>,
    wake: &Wake,
) -> Result<(), String> {
    let transfer = Transfer::prepare(&job.request).map_err(|e| e.to_string())?;
    let prepared = transfer.shared();
    let eigen = EigenView::new(&prepared, &job.request.settings.correspondence);
    let _ = tx.send(SolveEvent::Prepared(prepared.clone(), Box::new(eigen)));
    wake();
    if !job.solve || cancel.load(Ordering::Relaxed) {
        return Ok(());
    }
    let started = Instant::now();
    let mut history = Vec::new();
    // The first preview after one interval too: a short solve is done before it. A
    // warm start (a live re-solve after an edit) waits longer: it is usually done in a
    // tenth of a second, and a preview's synthesis beside it would only slow it on two
    // cores.
    let first_preview = if job.warm_start.is_some() {
        WARM_FIRST_PREVIEW
    } else {
        CLIP_INTERVAL
    };
    let mut last_clip = started + first_preview - CLIP_INTERVAL;
    let queue = Arc::new(PreviewQueue::default());
    spawn_preview(
        prepared.clone(),
        queue.clone(),
        latest.clone(),
        wake.clone(),
    );
    let on_iterate = |it: &transfer::Iterate| {
        history.push(it.terms.total);
        if cancel.load(Ordering::Relaxed) {
            return ControlFlow::Break(());
        }
        // While the previous preview is unseen (the UI is behind or hidden), none is
        // made: a synthesis nobody sees only slows the solver.
        let unseen = latest.try_lock().map_or(true, |l| l.is_some());
        if last_clip.elapsed() >= CLIP_INTERVAL && !unseen {
            last_clip = Instant::now();
            queue.post(
                Some(Pending {
                    iteration: it.iteration,
                    terms: it.terms,
                    history: history.clone(),
                    solution: it.solution.clone(),
                }),
                false,
            );
        }
        ControlFlow::Continue(())
    };
    // As the command line does, through the same engine sequence: the cold start's
    // initial guess is computed by the solve, on the DOFs it solves for.
    let solved = transfer.solve(job.warm_start, on_iterate);
    close_previews(&queue, latest);
    let solved = solved.map_err(|e| e.to_string())?;
    let report = transfer.report(&solved);
    let curves = Arc::new(motion_engine::curves::build(&prepared, &solved.clip));
    let outcome = SolveOutcome {
        curves,
        locomotion: report.locomotion,
        quality: report.quality,
        pose_residuals_rad: report.pose_constraint_residuals_rad,
        warm_started: solved.warm_started,
        solver_secs: solved.solver_secs,
        final_clip_secs: started.elapsed().as_secs_f64(),
        result: solved.result,
    };
    let clip = Arc::new(solved.clip);
    let _ = tx.send(SolveEvent::Finished {
        outcome: Box::new(outcome),
        clip,
    });
    Ok(())
}

/// One short job on a named thread; its result is polled by the UI.
pub struct Task<T> {
    pub label: String,
    rx: Receiver<T>,
    pub started: Instant,
}

impl<T: Send + 'static> Task<T> {
    pub fn spawn(
        thread_name: &str,
        label: String,
        wake: Wake,
        job: impl FnOnce() -> T + Send + 'static,
    ) -> Task<T> {
        let (tx, rx) = sync_channel(1);
        std::thread::Builder::new()
            .name(thread_name.into())
            .spawn(move || {
                let _ = tx.send(job());
                wake();
            })
            .expect("the OS can start a thread");
        Task {
            label,
            rx,
            started: Instant::now(),
        }
    }

    /// The result once the job is done. A job that panicked reports `Err`.
    pub fn poll(&self) -> Option<Result<T, String>> {
        match self.rx.try_recv() {
            Ok(v) => Some(Ok(v)),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                Some(Err(format!("{} stopped unexpectedly", self.label)))
            }
        }
    }

    /// Blocks until the job is done (tests and headless runs).
    pub fn wait(&self) -> Result<T, String> {
        self.rx
            .recv()
            .map_err(|_| format!("{} stopped unexpectedly", self.label))
    }
}
