//! `bench --live`: how long an edit takes to reach an updated B' in live authoring, on
//! the README's case (the app's demo, the human's march onto the dog).
//!
//! Two measures, each next to the cold solve of the same problem in the same run:
//! - **engine**: the worker's sequence for one edit (prepare the edited request, solve
//!   warm from the shown solution, synthesise with the feet planted, report), for a pair
//!   edit, a constraint edit and a weight edit, each a run of small steps as a drag or
//!   a slider makes them;
//! - **app**: the same edits given to the app (`App` on an egui context at 60 Hz, no
//!   GPU), from the command to the frame that shows the new B', and the UI frame times
//!   while a constraint is dragged (one edit per frame) with the live re-solve running.

use super::median;
use anyhow::{ensure, Context, Result};
use motion_engine::constraints::PoseConstraint;
use motion_engine::correspondence::ManualPair;
use motion_engine::job::Transfer;
use motion_engine::pipeline::TransferRequest;
use motion_engine::transfer::Coordinations;
use serde::Serialize;
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::time::Instant;

/// The goal of issue 22: an edit reaches an updated, synthesised B' in this (median).
pub const GOAL_EDIT_SECS: f64 = 0.2;
/// The goal for a UI frame while dragging with the live re-solve running.
pub const GOAL_FRAME_MS: f64 = 4.0;

/// The demo case the app opens on (`cargo run --release`).
const CASE: &str = "dog-march";
/// The frame and joint of B' the constraint edits hold (as the gizmo keys them).
const FRAME: usize = 20;
const JOINT: &str = "Head";

/// One kind of edit, repeated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum EditKind {
    /// Re-point one of B's markers to another marker of A (the Correspondence tab).
    Pair,
    /// Turn a pose constraint's joint by 1° (a gizmo drag, a constraint's angle).
    Constraint,
    /// Raise a weight by 2 % (a drag on the w mean field).
    Weight,
}

impl EditKind {
    pub const ALL: [EditKind; 3] = [EditKind::Pair, EditKind::Constraint, EditKind::Weight];

    fn name(self) -> &'static str {
        match self {
            EditKind::Pair => "pair",
            EditKind::Constraint => "constraint",
            EditKind::Weight => "weight",
        }
    }
}

/// The latencies of one kind of edit, seconds.
#[derive(Clone, Debug, Serialize)]
pub struct EditLatency {
    pub kind: EditKind,
    pub edits: usize,
    pub median_secs: f64,
    pub max_secs: f64,
    /// Of the median: the prepare (analysis and correspondence of the edited request).
    pub prepare_median_secs: f64,
    /// The warm solve alone.
    pub solve_median_secs: f64,
    pub median_iterations: f64,
    /// Every edit's solve started from the previous solution.
    pub all_warm: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct LiveBench {
    pub case: &'static str,
    /// Cold: prepare, solve from the initial guess, synthesise and report (s).
    pub cold_secs: f64,
    pub cold_iterations: usize,
    /// Through the engine, as the worker runs it.
    pub engine: Vec<EditLatency>,
    /// Through the app: the edit command to the frame showing its B'.
    pub app: Vec<EditLatency>,
    /// UI frames while a constraint is dragged, one edit per frame.
    pub drag: DragFrames,
    pub goal_edit_secs: f64,
    pub goal_frame_ms: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct DragFrames {
    pub frames: usize,
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    /// How many new B' reached the viewport during the drag (re-solved live).
    pub updates: usize,
    pub drag_secs: f64,
}

/// The `k`-th step of an edit of `kind` on `base` (the problem as the demo opens it,
/// with one constraint keyed on B''s head, as the gizmo leaves it).
fn edited(
    base: &TransferRequest,
    kind: EditKind,
    k: usize,
    pairs: &[ManualPair],
) -> TransferRequest {
    let mut r = base.clone();
    match kind {
        EditKind::Pair => r.pairs = vec![pairs[k % pairs.len()].clone()],
        EditKind::Constraint => {
            if let Some(c) = r.constraints.first_mut() {
                if let Some(angles) = c.joints.get_mut(JOINT) {
                    angles[0] += 1.0 + k as f64;
                }
            }
        }
        EditKind::Weight => r.settings.transfer.w_mean *= 1.02f64.powi(k as i32 + 1),
    }
    r
}

/// Candidate pair edits: B's matched markers, each re-pointed to the next marker of A.
fn pair_edits(t: &Transfer) -> Vec<ManualPair> {
    let p = t.prepared();
    let a = &p.source().markers.markers;
    let b = &p.target().markers.markers;
    p.correspondence()
        .matches
        .iter()
        .step_by(3)
        .map(|m| ManualPair {
            target: b[m.target_marker].name.clone(),
            source: a[(m.source_marker + 1) % a.len()].name.clone(),
            sign: None,
            gain: None,
        })
        .collect()
}

/// The demo's request with a constraint keyed on B''s head at `FRAME`, at the pose
/// `solution` gives it there.
fn with_head_key(
    base: &TransferRequest,
    t: &Transfer,
    solution: &Coordinations,
) -> Result<TransferRequest> {
    let p = t.prepared();
    let q: Vec<f64> = solution
        .pose(&p.problem().eigenmotion, FRAME)
        .iter()
        .copied()
        .collect();
    let pose = motion_engine::constraints::from_body_dofs(p.target(), &q, FRAME, 1.0, false);
    let angles = pose
        .joints
        .get(JOINT)
        .with_context(|| format!("the demo's B has no joint {JOINT}"))?
        .clone();
    let mut r = base.clone();
    r.constraints = vec![PoseConstraint {
        frame: FRAME,
        weight: 1.0,
        joints: BTreeMap::from([(JOINT.to_owned(), angles)]),
        root_height_h: None,
    }];
    Ok(r)
}

/// One edit through the engine: prepare, warm solve, synthesis, report.
fn one_edit(
    request: &TransferRequest,
    warm: &Coordinations,
) -> Result<(f64, f64, f64, usize, bool, Coordinations)> {
    let started = Instant::now();
    let t = Transfer::prepare(request)?;
    let prepare = started.elapsed().as_secs_f64();
    let solved = t.solve(Some(warm.clone()), |_| ControlFlow::Continue(()))?;
    let _report = t.report(&solved);
    Ok((
        started.elapsed().as_secs_f64(),
        prepare,
        solved.solver_secs,
        solved.result.iterations,
        solved.warm_started,
        solved.result.solution,
    ))
}

fn engine_latencies(
    keyed: &TransferRequest,
    pairs: &[ManualPair],
    start: &Coordinations,
    repeats: usize,
) -> Result<Vec<EditLatency>> {
    EditKind::ALL
        .iter()
        .map(|&kind| {
            let mut warm = start.clone();
            let (mut total, mut prepare, mut solve, mut its) = (vec![], vec![], vec![], vec![]);
            let mut all_warm = true;
            for k in 0..repeats {
                let (t, p, s, i, w, x) = one_edit(&edited(keyed, kind, k, pairs), &warm)?;
                total.push(t);
                prepare.push(p);
                solve.push(s);
                its.push(i as f64);
                all_warm &= w;
                // A drag goes on from where the last step left B'.
                warm = x;
            }
            Ok(EditLatency {
                kind,
                edits: repeats,
                max_secs: total.iter().copied().fold(0.0, f64::max),
                median_secs: median(total),
                prepare_median_secs: median(prepare),
                solve_median_secs: median(solve),
                median_iterations: median(its),
                all_warm,
            })
        })
        .collect()
}

/// The edits of `kind` as app commands.
fn app_edit(kind: EditKind, k: usize, pairs: &[ManualPair]) -> motion_app::state::Command {
    use motion_app::state::Command;
    match kind {
        EditKind::Pair => {
            let pair = pairs[k % pairs.len()].clone();
            Command::edit("pair", move |d| d.pairs = vec![pair])
        }
        EditKind::Constraint => Command::edit("constraint angle", move |d| {
            if let Some(a) = d
                .constraints
                .first_mut()
                .and_then(|c| c.joints.get_mut(JOINT))
            {
                a[0] += 1.0;
            }
        }),
        EditKind::Weight => Command::edit("w mean", |d| d.settings.transfer.w_mean *= 1.02),
    }
}

/// Runs the app at 60 Hz: its frame function on an egui context, no GPU.
struct Frames {
    ctx: eframe::egui::Context,
    app: motion_app::app::App,
    time: f64,
}

impl Frames {
    const FRAME: std::time::Duration = std::time::Duration::from_micros(16_667);

    fn new() -> Frames {
        use motion_app::app::{App, AppOptions};
        let ctx = eframe::egui::Context::default();
        let app = App::with_context(
            ctx.clone(),
            AppOptions {
                demo: Some(CASE.into()),
                solve_on_start: true,
                ..AppOptions::default()
            },
        );
        Frames {
            ctx,
            app,
            time: 0.0,
        }
    }

    /// One frame, then a rest to the next 60 Hz tick; returns the frame's own time.
    fn step(&mut self) -> f64 {
        use eframe::egui;
        let t0 = Instant::now();
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(1400.0, 900.0),
            )),
            time: Some(self.time),
            ..Default::default()
        };
        let app = &mut self.app;
        let _ = self.ctx.run_ui(input, |ui| app.frame_ui(ui));
        self.time += Self::FRAME.as_secs_f64();
        let spent = t0.elapsed();
        if let Some(rest) = Self::FRAME.checked_sub(spent) {
            std::thread::sleep(rest);
        }
        spent.as_secs_f64()
    }

    /// Steps until `done`, for at most a minute.
    fn until(&mut self, what: &str, done: impl Fn(&motion_app::app::App) -> bool) -> Result<()> {
        let started = Instant::now();
        while !done(&self.app) {
            ensure!(
                started.elapsed().as_secs() < 60,
                "bench --live: timed out waiting for {what}"
            );
            self.step();
        }
        Ok(())
    }

    /// The B' the viewport shows, by identity.
    fn shown(&self) -> Option<*const motion_engine::clip::Clip> {
        self.app
            .state()
            .solve()
            .result_clip()
            .map(std::sync::Arc::as_ptr)
    }
}

fn app_latencies(
    keyed_constraint: PoseConstraint,
    pairs: &[ManualPair],
    repeats: usize,
) -> Result<(Vec<EditLatency>, DragFrames)> {
    use motion_app::state::Command;
    let mut f = Frames::new();
    f.until("the demo's first solve", |a| {
        a.state().solve().last_solve().is_some() && !a.is_busy()
    })?;
    f.app.apply(Command::edit("key", move |d| {
        d.constraints = vec![keyed_constraint]
    }));
    f.until("the keyed constraint's solve", |a| {
        !a.is_busy() && !a.state().solve().is_stale()
    })?;
    let mut latencies = Vec::new();
    for kind in EditKind::ALL {
        let (mut total, mut its) = (Vec::new(), Vec::new());
        let mut all_warm = true;
        for k in 0..repeats {
            let before = f.shown();
            let started = Instant::now();
            f.app.apply(app_edit(kind, k, pairs));
            f.until("a live re-solve", |a| {
                !a.is_busy()
                    && !a.state().solve().is_stale()
                    && a.state().solve().result_clip().map(std::sync::Arc::as_ptr) != before
            })?;
            total.push(started.elapsed().as_secs_f64());
            let last = f
                .app
                .state()
                .solve()
                .last_solve()
                .context("a live solve's outcome")?;
            its.push(last.result.iterations as f64);
            all_warm &= last.warm_started;
        }
        latencies.push(EditLatency {
            kind,
            edits: repeats,
            max_secs: total.iter().copied().fold(0.0, f64::max),
            median_secs: median(total),
            prepare_median_secs: f64::NAN,
            solve_median_secs: f64::NAN,
            median_iterations: median(its),
            all_warm,
        });
    }
    // A two-second drag of the constraint's angle, one edit per frame.
    let mut secs = Vec::new();
    let mut updates = 0;
    let mut shown = f.shown();
    let started = Instant::now();
    for _ in 0..120 {
        f.app.apply(app_edit(EditKind::Constraint, 0, pairs));
        secs.push(f.step());
        if f.shown() != shown {
            updates += 1;
            shown = f.shown();
        }
    }
    let drag_secs = started.elapsed().as_secs_f64();
    let (median_ms, p99_ms, max_ms) =
        motion_app::app::FrameTimes::summary(&secs).unwrap_or_default();
    Ok((
        latencies,
        DragFrames {
            frames: secs.len(),
            median_ms: median_ms * 1e3,
            p99_ms: p99_ms * 1e3,
            max_ms: max_ms * 1e3,
            updates,
            drag_secs,
        },
    ))
}

pub fn run(repeats: usize) -> Result<LiveBench> {
    let base = motion_engine::demo::case_request(CASE)?;
    let started = Instant::now();
    let t = Transfer::prepare(&base)?;
    let cold = t.solve(None, |_| ControlFlow::Continue(()))?;
    let _report = t.report(&cold);
    let cold_secs = started.elapsed().as_secs_f64();
    let keyed = with_head_key(&base, &t, &cold.result.solution)?;
    let pairs = pair_edits(&t);
    ensure!(
        !pairs.is_empty(),
        "the demo's correspondence has no match to re-point"
    );
    // The shown solution once the head is keyed: where every edit starts from.
    let start = Transfer::prepare(&keyed)?
        .solve(Some(cold.result.solution.clone()), |_| {
            ControlFlow::Continue(())
        })?
        .result
        .solution;
    let edits = repeats.max(5);
    let engine = engine_latencies(&keyed, &pairs, &start, edits)?;
    let constraint = keyed.constraints[0].clone();
    let (app, drag) = app_latencies(constraint, &pairs, edits)?;
    Ok(LiveBench {
        case: CASE,
        cold_secs,
        cold_iterations: cold.result.iterations,
        engine,
        app,
        drag,
        goal_edit_secs: GOAL_EDIT_SECS,
        goal_frame_ms: GOAL_FRAME_MS,
    })
}

pub fn print(b: &LiveBench) {
    println!(
        "Live re-solve on the demo case {} (cold: prepare, solve, synthesis and report in {:.3} s, {} iterations)",
        b.case, b.cold_secs, b.cold_iterations
    );
    println!(
        "  {:<8} {:<11} {:>6} {:>10} {:>9} {:>9} {:>9} {:>6} {:>5}  goal {:.1} s",
        "through",
        "edit",
        "edits",
        "median s",
        "max s",
        "prepare",
        "solve",
        "iters",
        "warm",
        b.goal_edit_secs
    );
    for (through, rows) in [("engine", &b.engine), ("app", &b.app)] {
        for r in rows {
            let opt = |v: f64| {
                if v.is_nan() {
                    "-".to_owned()
                } else {
                    format!("{v:.4}")
                }
            };
            println!(
                "  {:<8} {:<11} {:>6} {:>10.4} {:>9.4} {:>9} {:>9} {:>6.1} {:>5}  {}",
                through,
                r.kind.name(),
                r.edits,
                r.median_secs,
                r.max_secs,
                opt(r.prepare_median_secs),
                opt(r.solve_median_secs),
                r.median_iterations,
                if r.all_warm { "yes" } else { "no" },
                if r.median_secs <= b.goal_edit_secs {
                    "met"
                } else {
                    "NOT met"
                }
            );
        }
    }
    let d = &b.drag;
    println!(
        "  dragging a constraint, one edit per frame for {:.1} s: {} frames, median {:.2} ms, p99 {:.2} ms, max {:.2} ms (goal {:.0} ms: {}); B' updated {} times",
        d.drag_secs,
        d.frames,
        d.median_ms,
        d.p99_ms,
        d.max_ms,
        b.goal_frame_ms,
        if d.median_ms <= b.goal_frame_ms { "met" } else { "NOT met" },
        d.updates
    );
}
