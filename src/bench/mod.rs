//! `bench`: wall time of each stage of the transfer (ALGORITHM.md §7) in this build,
//! the median of `--repeat` runs: the human-to-dog case on the real clips (Bandai
//! normal and old walks onto the MANN dog walk) and the six demo cases. Meant for a
//! release build; a debug build prints a warning. A headless shell over `core`.

use crate::evaluate;
use anyhow::{bail, Result};
use motion_engine::demo;
use motion_engine::export::write_clip;
use motion_engine::pipeline::{self, PipelineSettings, TransferRequest};
use motion_engine::transfer;
use serde::Serialize;
use std::ops::ControlFlow;
use std::path::Path;
use std::time::Instant;

pub mod live;
pub mod scaling;

/// The goals for the human-to-dog case; printed next to the figures, not asserted.
pub const GOAL_SOLVE_SECS: f64 = 0.3;
pub const GOAL_TOTAL_SECS: f64 = 0.5;

/// Seconds per stage of one transfer.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Stages {
    pub import: f64,
    /// Characters, analyses, PCA and correspondence (`Prepared::timings` pca +
    /// correspondence).
    pub prepare: f64,
    pub solve: f64,
    pub synthesize: f64,
    pub export: f64,
    pub total: f64,
}

/// What the solver did (the same in every repeat: the solve is deterministic).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct SolveFacts {
    pub iterations: usize,
    pub converged: bool,
    pub unknowns: usize,
    /// Unknowns the solver works on: those of the DOFs the objective sees
    /// (`transfer::held`), all of them with `hold_unseen_dofs` off.
    pub solved_unknowns: usize,
    pub residuals: usize,
    /// E at the solution, to check that a faster solve reaches the same minimum.
    pub objective: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct RealCase {
    pub name: &'static str,
    pub repeats: usize,
    pub median_secs: Stages,
    pub facts: SolveFacts,
    pub ms_per_iteration: f64,
    pub goal_solve_secs: f64,
    pub goal_total_secs: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct DemoCase {
    pub case: &'static str,
    /// Building the request (loading the assets, a pose constraint; spider-march also
    /// synthesises spider-walk).
    pub request_secs: f64,
    pub solve_secs: f64,
    /// The synthesis of B' from the solution (planted feet).
    pub synthesize_secs: f64,
    /// Request, prepare, solve and synthesis (no export).
    pub total_secs: f64,
    pub facts: SolveFacts,
}

#[derive(Clone, Debug, Serialize)]
pub struct Bench {
    pub release_build: bool,
    pub repeats: usize,
    /// `None` when the data set is absent.
    pub human_to_dog: Option<RealCase>,
    pub skipped: Option<String>,
    pub demo: Vec<DemoCase>,
    pub ui: Option<UiFrames>,
    /// VmHWM of this process at the end, kB (Linux).
    pub peak_memory_kb: Option<u64>,
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => values[n / 2],
        n => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
}

fn median_stages(runs: &[Stages]) -> Stages {
    let m = |f: fn(&Stages) -> f64| median(runs.iter().map(f).collect());
    Stages {
        import: m(|s| s.import),
        prepare: m(|s| s.prepare),
        solve: m(|s| s.solve),
        synthesize: m(|s| s.synthesize),
        export: m(|s| s.export),
        total: m(|s| s.total),
    }
}

/// Prepare, solve and synthesise `request`, timing each; exports to `export` if given.
fn time_transfer(request: &TransferRequest, export: Option<&Path>) -> Result<(Stages, SolveFacts)> {
    let started = Instant::now();
    let prepared = pipeline::prepare(request)?;
    let solve_start = Instant::now();
    let result = transfer::solve(prepared.problem(), |_| ControlFlow::Continue(()));
    let solve = solve_start.elapsed().as_secs_f64();
    let synthesis_start = Instant::now();
    let clip = pipeline::synthesize(&prepared, &result.solution);
    let synthesize = synthesis_start.elapsed().as_secs_f64();
    let export_start = Instant::now();
    if let Some(path) = export {
        write_clip(path, &clip)?;
    }
    let stages = Stages {
        import: 0.0,
        prepare: prepared.timings().pca + prepared.timings().correspondence,
        solve,
        synthesize,
        export: export_start.elapsed().as_secs_f64(),
        total: started.elapsed().as_secs_f64(),
    };
    let facts = SolveFacts {
        iterations: result.iterations,
        converged: result.converged,
        unknowns: prepared.problem().unknowns(),
        solved_unknowns: transfer::held::solved_unknowns(prepared.problem()),
        residuals: prepared.problem().residual_count(),
        objective: result.terms.total,
    };
    Ok((stages, facts))
}

/// One human-to-dog transfer from the files on, the glb written to the temp folder.
fn human_to_dog_once(dir: &Path) -> Result<(Stages, SolveFacts)> {
    let started = Instant::now();
    let source = evaluate::bandai(dir, "normal")?;
    let source_new = evaluate::bandai(dir, "old")?;
    let target = evaluate::dog_walk(dir)?;
    let import = started.elapsed().as_secs_f64();
    let request = TransferRequest {
        source,
        source_new,
        target,
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    let out =
        std::env::temp_dir().join(format!("motion-analogies-bench-{}.glb", std::process::id()));
    let timed = time_transfer(&request, Some(&out));
    // The file is only there to time the export; a failure to remove it is harmless.
    let _ = std::fs::remove_file(&out);
    let (mut stages, facts) = timed?;
    stages.import = import;
    stages.total = started.elapsed().as_secs_f64();
    Ok((stages, facts))
}

fn human_to_dog(dir: &Path, repeats: usize) -> Result<RealCase> {
    let mut runs = Vec::with_capacity(repeats);
    let mut facts = SolveFacts::default();
    for _ in 0..repeats {
        let (s, f) = human_to_dog_once(dir)?;
        runs.push(s);
        facts = f;
    }
    let median_secs = median_stages(&runs);
    Ok(RealCase {
        name: "Bandai normal -> old onto the MANN dog walk",
        repeats,
        median_secs,
        facts,
        ms_per_iteration: 1e3 * median_secs.solve / facts.iterations.max(1) as f64,
        goal_solve_secs: GOAL_SOLVE_SECS,
        goal_total_secs: GOAL_TOTAL_SECS,
    })
}

fn demo_case(case: &'static str, repeats: usize) -> Result<DemoCase> {
    let (mut request_secs, mut solve_secs, mut total_secs) = (Vec::new(), Vec::new(), Vec::new());
    let mut synthesize_secs = Vec::new();
    let mut facts = SolveFacts::default();
    for _ in 0..repeats {
        let started = Instant::now();
        let request = demo::case_request(case)?;
        request_secs.push(started.elapsed().as_secs_f64());
        let (stages, f) = time_transfer(&request, None)?;
        solve_secs.push(stages.solve);
        synthesize_secs.push(stages.synthesize);
        total_secs.push(started.elapsed().as_secs_f64());
        facts = f;
    }
    Ok(DemoCase {
        case,
        request_secs: median(request_secs),
        solve_secs: median(solve_secs),
        synthesize_secs: median(synthesize_secs),
        total_secs: median(total_secs),
        facts,
    })
}

/// VmHWM from /proc/self/status, kB; `None` off Linux.
fn peak_memory_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn goal_note(value: f64, goal: f64, converged: bool) -> &'static str {
    if value < goal && converged {
        "met"
    } else {
        "NOT met"
    }
}

fn print_real(r: &RealCase) {
    let s = &r.median_secs;
    let f = &r.facts;
    println!("{} (median of {})", r.name, r.repeats);
    println!("  {:<12} {:>9}", "stage", "secs");
    for (name, v) in [
        ("import", s.import),
        ("prepare", s.prepare),
        ("solve", s.solve),
        ("synthesize", s.synthesize),
        ("export", s.export),
    ] {
        println!("  {name:<12} {v:>9.4}");
    }
    println!("  {:<12} {:>9.4}", "total", s.total);
    println!(
        "  {} iterations, {}, {} unknowns ({} solved), {} residuals, {:.2} ms per iteration, E {:.8}",
        f.iterations,
        if f.converged {
            "converged"
        } else {
            "NOT converged"
        },
        f.unknowns,
        f.solved_unknowns,
        f.residuals,
        r.ms_per_iteration,
        f.objective
    );
    println!(
        "  goal: converged solve < {} s: {:.3} s, {}",
        r.goal_solve_secs,
        s.solve,
        goal_note(s.solve, r.goal_solve_secs, f.converged)
    );
    println!(
        "  goal: whole transfer < {} s: {:.3} s, {}",
        r.goal_total_secs,
        s.total,
        goal_note(s.total, r.goal_total_secs, f.converged)
    );
}

fn print_tables(b: &Bench) {
    if !b.release_build {
        println!("warning: a debug build; the timings mean little (cargo build --release)");
    }
    if let Some(u) = &b.ui {
        println!(
            "UI frame, demo scene (layout + scene preparation, CPU; {} frames, {} while the solver streamed):",
            u.frames, u.frames_while_solving
        );
        println!(
            "  all: median {:.2} ms, p99 {:.2} ms, max {:.2} ms; while solving: median {:.2} ms, max {:.2} ms",
            u.median_ms, u.p99_ms, u.max_ms, u.solving_median_ms, u.solving_max_ms
        );
    }
    let cli_dog_march = b.demo.iter().find(|d| d.case == "dog-march");
    if let Some(u) = &b.ui {
        let ratio = u.app_solver_secs / u.cli_solver_secs.max(1e-9);
        println!(
            "  dog-march solver in the app: {:.3} s (median of 5, streaming) against {:.3} s from the command line (median of 5, each right after an app solve): {:.2}× (goal ≤ 1.2×: {})",
            u.app_solver_secs,
            u.cli_solver_secs,
            ratio,
            if ratio <= 1.2 { "met" } else { "not met" }
        );
    }
    if let (Some(u), Some(d)) = (&b.ui, cli_dog_march) {
        println!(
            "  (against the demo table's command-line solve, {:.3} s, timed apart: {:.2}×)",
            d.solve_secs,
            u.app_solver_secs / d.solve_secs.max(1e-9)
        );
        let cli_clip = d.solve_secs + d.synthesize_secs;
        println!(
            "  dog-march to the final clip in the app: {:.3} s (solver, preview thread's end, synthesis, reports) against {:.3} s (solve + synthesis) from the command line: {:.2}×",
            u.app_final_clip_secs,
            cli_clip,
            u.app_final_clip_secs / cli_clip.max(1e-9)
        );
    }
    match (&b.human_to_dog, &b.skipped) {
        (Some(r), _) => print_real(r),
        (None, Some(why)) => println!("human-to-dog on the real clips: skipped ({why})"),
        (None, None) => {}
    }
    println!();
    println!("demo cases (median of {})", b.repeats);
    println!(
        "  {:<15} {:>9} {:>9} {:>9} {:>6} {:>9} {:>9} {:>7} {:>14}",
        "case", "request s", "solve s", "total s", "iters", "converged", "unknowns", "solved", "E"
    );
    for d in &b.demo {
        println!(
            "  {:<15} {:>9.3} {:>9.3} {:>9.3} {:>6} {:>9} {:>9} {:>7} {:>14.8}",
            d.case,
            d.request_secs,
            d.solve_secs,
            d.total_secs,
            d.facts.iterations,
            if d.facts.converged { "yes" } else { "NO" },
            d.facts.unknowns,
            d.facts.solved_unknowns,
            d.facts.objective
        );
    }
    println!();
    match b.peak_memory_kb {
        Some(kb) => println!("peak memory (VmHWM): {:.1} MiB", kb as f64 / 1024.0),
        None => println!("peak memory (VmHWM): n/a"),
    }
}

/// What `bench` runs: the stage timings (the human-to-dog case on `data`, the demo
/// cases, the UI frames), or the solver's scaling table. The command line
/// (`bench --help`) checks the flags before this is filled in.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// The data set: the folder holding mocap/ (`None`: ../shared/data).
    pub data: Option<String>,
    /// Print the results as JSON.
    pub json: bool,
    /// Repeats of each timed case (the median is reported), at least 1.
    pub repeats: usize,
    /// The scaling table instead of the stage timings, up to these sizes.
    pub scaling: Option<ScalingLimits>,
    /// The live-authoring latencies (`live`) instead of the stage timings.
    pub live: bool,
}

/// The largest case of each axis of the scaling table.
#[derive(Clone, Copy, Debug)]
pub struct ScalingLimits {
    pub max_dofs: usize,
    pub max_frames: usize,
    /// The linear algebra every case's steps use.
    pub linear_solver: motion_engine::transfer::LinearSolver,
}

/// Runs `bench` and prints its tables (or JSON); returns the exit code.
pub fn run(options: &BenchOptions) -> Result<i32> {
    let repeats = options.repeats;
    if repeats == 0 {
        bail!("bench needs at least one repeat");
    }
    if options.live {
        let live = live::run(repeats)?;
        if options.json {
            println!("{}", serde_json::to_string_pretty(&live)?);
        } else {
            live::print(&live);
        }
        return Ok(0);
    }
    if let Some(limits) = options.scaling {
        let table = scaling::run(&evaluate::data_dir(options.data.clone())?, repeats, limits)?;
        if options.json {
            println!("{}", serde_json::to_string_pretty(&table)?);
        } else {
            scaling::print(&table);
        }
        return Ok(0);
    }
    let (human_to_dog, skipped) = match evaluate::data_dir(options.data.clone()) {
        Ok(dir) => (Some(human_to_dog(&dir, repeats)?), None),
        Err(e) => (None, Some(format!("{e:#}"))),
    };
    let demo = demo::CASES
        .iter()
        .map(|case| demo_case(case, repeats))
        .collect::<Result<Vec<_>>>()?;
    let bench = Bench {
        release_build: !cfg!(debug_assertions),
        repeats,
        human_to_dog,
        skipped,
        demo,
        ui: Some(ui_frames()?),
        peak_memory_kb: peak_memory_kb(),
    };
    if options.json {
        println!("{}", serde_json::to_string_pretty(&bench)?);
    } else {
        print_tables(&bench);
    }
    Ok(0)
}

/// UI frame times on the demo scene (dog-march solved from scratch five times while
/// streaming, then playing):
/// the app's own frame function run on an egui context at 60 Hz, without a GPU. This is
/// the CPU side of a frame (layout + scene preparation); the GPU draw is not in it.
#[derive(Clone, Debug, Serialize)]
pub struct UiFrames {
    pub frames: usize,
    pub frames_while_solving: usize,
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    pub solving_median_ms: f64,
    pub solving_max_ms: f64,
    /// The app's dog-march solve (worker thread, iterates streaming, the UI running):
    /// median over the solves of the solver's own time (`SolveOutcome::solver_secs`,
    /// the span `solve_secs` covers on the command line), seconds.
    pub app_solver_secs: f64,
    /// The same solves' time to the final clip (`SolveOutcome::final_clip_secs`).
    pub app_final_clip_secs: f64,
    /// The command line's solve of the same problem (`transfer::solve`, no UI), run
    /// after each app solve so that both see the same load: median, seconds.
    pub cli_solver_secs: f64,
}

fn ui_frames() -> Result<UiFrames> {
    use eframe::egui;
    use motion_app::app::{App, AppOptions, FrameTimes};
    use motion_app::state::Command;
    let ctx = egui::Context::default();
    let mut app = App::with_context(
        ctx.clone(),
        AppOptions {
            demo: Some("dog-march".into()),
            solve_on_start: true,
            ..AppOptions::default()
        },
    );
    // The command line's solve of the same problem, interleaved with the app's.
    let cli_problem =
        motion_engine::pipeline::prepare(&motion_engine::demo::case_request("dog-march")?)?
            .problem()
            .clone();
    let mut cli_solves: Vec<f64> = Vec::new();
    let frame = std::time::Duration::from_secs_f64(1.0 / 60.0);
    let mut time = 0.0;
    let mut after_solve = 0;
    let mut solves = 1;
    let mut app_solves: Vec<(f64, f64)> = Vec::new();
    let started = Instant::now();
    // The first frames (fonts, layout caches) and the load are not what we measure.
    let mut warm = 0;
    while after_solve < 240 {
        anyhow::ensure!(
            started.elapsed().as_secs() < 120,
            "the demo solve did not finish in 2 minutes"
        );
        let t0 = Instant::now();
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(1400.0, 900.0),
            )),
            time: Some(time),
            ..Default::default()
        };
        let _ = ctx.run_ui(input, |ui| app.frame_ui(ui));
        time += frame.as_secs_f64();
        let last_solve = app
            .state()
            .solve()
            .last_solve()
            .map(|r| (r.solver_secs, r.final_clip_secs));
        if let (Some(secs), false) = (last_solve, app.is_busy()) {
            if app_solves.len() < solves {
                app_solves.push(secs);
                let t0 = Instant::now();
                let _ = motion_engine::transfer::solve(&cli_problem, |_| {
                    std::ops::ControlFlow::Continue(())
                });
                cli_solves.push(t0.elapsed().as_secs_f64());
            }
            if solves < 5 {
                solves += 1;
                app.apply(Command::Reset);
                app.apply(Command::Solve);
            } else {
                after_solve += 1;
            }
        }
        if warm < 10 {
            warm += 1;
            app.reset_frame_times();
        }
        if let Some(rest) = frame.checked_sub(t0.elapsed()) {
            std::thread::sleep(rest);
        }
    }
    let t = app.frame_times();
    let (median, p99, max) = FrameTimes::summary(&t.secs).unwrap_or_default();
    let (s_median, _, s_max) = FrameTimes::summary(&t.while_solving).unwrap_or_default();
    Ok(UiFrames {
        frames: t.secs.len(),
        frames_while_solving: t.while_solving.len(),
        median_ms: median * 1e3,
        p99_ms: p99 * 1e3,
        max_ms: max * 1e3,
        solving_median_ms: s_median * 1e3,
        solving_max_ms: s_max * 1e3,
        app_solver_secs: self::median(app_solves.iter().map(|s| s.0).collect()),
        app_final_clip_secs: self::median(app_solves.iter().map(|s| s.1).collect()),
        cli_solver_secs: self::median(cli_solves),
    })
}
