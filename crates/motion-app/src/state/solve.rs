//! The solve: the worker thread, the prepared problem and what the panels show of it,
//! the shown solution B' (streamed iterates, then the final one), the last solve's
//! outcome and the errors. Analysis (prepare only) re-runs a moment after each change.

use crate::analysis::EigenView;
use crate::worker::{SolveEvent, SolveJob, SolveOutcome, SolveWorker, Wake};
use motion_engine::clip::Clip;
use motion_engine::pipeline::{Prepared, TransferRequest};
use motion_engine::transfer::Coordinations;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// What a poll of the worker brought, for the app to act on.
pub enum SolveNews {
    /// A problem was prepared; `first` when there was none before.
    Prepared {
        first: bool,
    },
    /// A solve ended: its outcome is `SolveState::last_solve`.
    Finished,
    Failed(String),
}

pub struct SolveState {
    worker: Option<SolveWorker>,
    prepared: Option<Arc<Prepared>>,
    eigen: Option<EigenView>,
    analysis_error: Option<String>,
    analysis_due: Option<Instant>,
    solution: Option<Coordinations>,
    result_clip: Option<Arc<Clip>>,
    objective_history: Vec<f64>,
    last_solve: Option<SolveOutcome>,
    solve_error: Option<String>,
    /// The document changed since the shown solution was solved.
    stale: bool,
    /// Counts the document's changes; the running solve works on the document as it
    /// was at `solving_generation`, so a change during a live re-solve keeps B' stale
    /// (and is solved next).
    generation: u64,
    solving_generation: u64,
    /// Solve as soon as the three slots are filled.
    when_ready: bool,
    wake: Wake,
}

impl SolveState {
    pub(crate) fn new(wake: Wake, solve_when_ready: bool) -> SolveState {
        SolveState {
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
            stale: false,
            generation: 0,
            solving_generation: 0,
            when_ready: solve_when_ready,
            wake,
        }
    }

    pub fn is_solving(&self) -> bool {
        self.worker
            .as_ref()
            .is_some_and(|w| w.is_solving() && !w.is_done())
    }

    /// The worker runs or an analysis is due.
    pub fn is_busy(&self) -> bool {
        self.worker.as_ref().is_some_and(|w| !w.is_done()) || self.analysis_due.is_some()
    }

    pub fn prepared(&self) -> Option<&Arc<Prepared>> {
        self.prepared.as_ref()
    }

    pub fn eigen(&self) -> Option<&EigenView> {
        self.eigen.as_ref()
    }

    pub fn analysis_error(&self) -> Option<&str> {
        self.analysis_error.as_deref()
    }

    /// The shown solution: the newest iterate while solving, else the last solve's.
    pub fn solution(&self) -> Option<&Coordinations> {
        self.solution.as_ref()
    }

    /// B' synthesised from the shown solution.
    pub fn result_clip(&self) -> Option<&Arc<Clip>> {
        self.result_clip.as_ref()
    }

    /// E per iteration of the current (or last) solve.
    pub fn objective_history(&self) -> &[f64] {
        &self.objective_history
    }

    pub fn last_solve(&self) -> Option<&SolveOutcome> {
        self.last_solve.as_ref()
    }

    pub fn solve_error(&self) -> Option<&str> {
        self.solve_error.as_deref()
    }

    /// The document changed since the shown solution was solved.
    pub fn is_stale(&self) -> bool {
        self.stale
    }

    /// Re-runs the analysis (or, live, the solve) a moment after the last change: at
    /// once when `now`, else after a pause that gathers a burst of changes.
    pub(crate) fn analysis_changed(&mut self, now: bool) {
        let pause = if now { 0 } else { 120 };
        self.analysis_due = Some(Instant::now() + Duration::from_millis(pause));
    }

    pub(crate) fn analysis_is_due(&self) -> bool {
        self.analysis_due.is_some_and(|t| Instant::now() >= t)
    }

    pub(crate) fn document_changed(&mut self) {
        self.generation += 1;
        if self.solution.is_some() {
            self.stale = true;
        }
    }

    /// Takes the "solve when ready" wish, once.
    pub(crate) fn take_solve_when_ready(&mut self) -> bool {
        std::mem::take(&mut self.when_ready)
    }

    pub(crate) fn wants_solve_when_ready(&self) -> bool {
        self.when_ready
    }

    /// Why a solve cannot start (no request): shown on the solver panel.
    pub(crate) fn set_solve_error(&mut self, message: String) {
        self.solve_error = Some(message);
    }

    /// Starts the worker on `request`: preparing only, or also solving (warm-started
    /// from the shown solution). A worker already running is cancelled.
    pub(crate) fn start(&mut self, request: TransferRequest, solve: bool) {
        self.cancel();
        self.analysis_due = None;
        self.solve_error = None;
        let warm_start = if solve { self.solution.clone() } else { None };
        if solve {
            self.objective_history.clear();
            self.solving_generation = self.generation;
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

    /// Asks the worker to stop; it keeps the last iterate. Returns whether one ran.
    pub(crate) fn stop(&mut self) -> bool {
        self.worker.as_ref().inspect(|w| w.cancel()).is_some()
    }

    /// Cancels and forgets the worker.
    pub(crate) fn cancel(&mut self) {
        if let Some(w) = self.worker.take() {
            w.cancel();
        }
    }

    /// Forgets the prepared problem (new clips are coming).
    pub(crate) fn forget_problem(&mut self) {
        self.prepared = None;
        self.eigen = None;
    }

    /// Forgets B' and its solve (new clips, a reset): the next solve starts afresh.
    pub(crate) fn clear_solution(&mut self) {
        self.solution = None;
        self.result_clip = None;
        self.objective_history.clear();
        self.last_solve = None;
        self.stale = false;
    }

    /// Drains the worker: the newest iterate becomes the shown B', and its events are
    /// returned.
    pub(crate) fn poll(&mut self) -> Vec<SolveNews> {
        let Some(worker) = self.worker.as_mut() else {
            return Vec::new();
        };
        let (events, progress) = worker.poll();
        let cancelled = worker.is_cancelled();
        let was_solving = worker.is_solving();
        if let Some(p) = progress.filter(|_| !cancelled || self.is_solving()) {
            self.result_clip = Some(p.clip);
            self.objective_history = p.history;
            self.solution = Some(p.solution);
        }
        let mut news = Vec::new();
        for e in events {
            match e {
                SolveEvent::Prepared(p, eigen) => {
                    news.push(SolveNews::Prepared {
                        first: self.prepared.is_none(),
                    });
                    self.eigen = Some(*eigen);
                    self.prepared = Some(p);
                    self.analysis_error = None;
                }
                SolveEvent::Finished { outcome, clip } => {
                    self.result_clip = Some(clip);
                    self.objective_history = outcome.result.history.clone();
                    self.solution = Some(outcome.result.solution.clone());
                    self.last_solve = Some(*outcome);
                    self.stale = self.generation != self.solving_generation;
                    news.push(SolveNews::Finished);
                }
                SolveEvent::Failed(message) => {
                    if was_solving {
                        self.solve_error = Some(message.clone());
                    }
                    self.analysis_error = Some(message.clone());
                    news.push(SolveNews::Failed(message));
                }
            }
        }
        if self.worker.as_ref().is_some_and(SolveWorker::is_done) {
            self.worker = None;
        }
        news
    }
}
