//! File → Batch…: the window that runs the current setup over chosen A' clips
//! (`state::batch`): the clips and the output folder, Run and Cancel, a progress bar
//! with an ETA, and the summary table, sorted by a click on any column's header, whose
//! rows open their clip as A' (the setup then solves it, with its curves and marks).

use crate::state::batch::{BatchRow, RowStatus};
use crate::state::session::Slot;
use crate::state::{AppState, Command};
use eframe::egui::{self, Ui};

/// The summary table's columns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BatchColumn {
    /// The clips' order.
    #[default]
    Order,
    Clip,
    Status,
    Iterations,
    Secs,
    Cadence,
    Speed,
    Skate,
    Warnings,
}

impl BatchColumn {
    const ALL: [BatchColumn; 9] = [
        BatchColumn::Order,
        BatchColumn::Clip,
        BatchColumn::Status,
        BatchColumn::Iterations,
        BatchColumn::Secs,
        BatchColumn::Cadence,
        BatchColumn::Speed,
        BatchColumn::Skate,
        BatchColumn::Warnings,
    ];

    fn title(self) -> &'static str {
        match self {
            BatchColumn::Order => "#",
            BatchColumn::Clip => "A' clip",
            BatchColumn::Status => "Status",
            BatchColumn::Iterations => "Iterations",
            BatchColumn::Secs => "Time s",
            BatchColumn::Cadence => "Cadence (analogy)",
            BatchColumn::Speed => "Speed (analogy)",
            BatchColumn::Skate => "Skate h/s",
            BatchColumn::Warnings => "Warnings",
        }
    }
}

/// How the summary table is sorted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BatchSort {
    pub column: BatchColumn,
    pub descending: bool,
}

fn clip_name(row: &BatchRow) -> String {
    row.clip.file_name().map_or_else(
        || row.clip.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// How far a ratio is from the analogy's, for sorting (unknown last).
fn off_by(ratio: Option<f64>, target: Option<f64>) -> f64 {
    match (ratio, target) {
        (Some(r), Some(t)) if t != 0.0 => (r / t - 1.0).abs(),
        _ => f64::INFINITY,
    }
}

/// The rows' order (indices into `rows`) for `sort`.
pub fn sorted_order(rows: &[BatchRow], sort: BatchSort) -> Vec<usize> {
    let key = |i: usize| -> (u8, f64, String) {
        let r = &rows[i];
        let s = r.summary.as_ref();
        let status = match r.status {
            RowStatus::Failed(_) => 0,
            RowStatus::Cancelled => 1,
            RowStatus::Done if s.is_some_and(|s| !s.warnings.is_empty()) => 2,
            RowStatus::Done => 3,
        };
        let number = |v: Option<f64>| v.unwrap_or(f64::INFINITY);
        match sort.column {
            BatchColumn::Order => (0, i as f64, String::new()),
            BatchColumn::Clip => (0, 0.0, clip_name(r)),
            BatchColumn::Status => (status, 0.0, clip_name(r)),
            BatchColumn::Iterations => (0, number(s.map(|s| s.iterations as f64)), String::new()),
            BatchColumn::Secs => (0, r.secs, String::new()),
            BatchColumn::Cadence => (
                0,
                off_by(
                    s.and_then(|s| s.cadence_ratio),
                    s.and_then(|s| s.cadence_target),
                ),
                String::new(),
            ),
            BatchColumn::Speed => (
                0,
                off_by(
                    s.and_then(|s| s.speed_ratio),
                    s.and_then(|s| s.speed_target),
                ),
                String::new(),
            ),
            BatchColumn::Skate => (0, number(s.and_then(|s| s.skate_h_per_sec)), String::new()),
            BatchColumn::Warnings => (
                0,
                s.map_or(f64::INFINITY, |s| s.warnings.len() as f64),
                String::new(),
            ),
        }
    };
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0)
            .then(ka.1.total_cmp(&kb.1))
            .then(ka.2.cmp(&kb.2))
            .then(a.cmp(&b))
    });
    if sort.descending {
        order.reverse();
    }
    order
}

fn ratio_text(ratio: Option<f64>, target: Option<f64>) -> String {
    match (ratio, target) {
        (Some(r), Some(t)) => format!("{r:.3} ({t:.3})"),
        (Some(r), None) => format!("{r:.3}"),
        _ => "–".into(),
    }
}

pub fn batch_ui(ui: &mut Ui, state: &AppState, sort: &mut BatchSort, out: &mut Vec<Command>) {
    let batch = state.batch();
    if !batch.is_open() {
        return;
    }
    let mut open = true;
    egui::Window::new("Batch")
        .open(&mut open)
        .default_size([1000.0, 520.0])
        .show(ui.ctx(), |ui| {
            ui.label(
                "Runs the current setup (A, B, pairs, constraints and settings) over each clip \
                 as A', and writes each B' into the output folder.",
            );
            setup_ui(ui, state, out);
            ui.separator();
            progress_ui(ui, state, out);
            if let Some(run) = batch.run() {
                let rows = run.rows();
                if !rows.is_empty() {
                    ui.separator();
                    table_ui(ui, &rows, sort, out);
                }
            }
        });
    if !open {
        out.push(Command::ShowBatch(false));
    }
}

/// The clips and the output folder.
fn setup_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    let batch = state.batch();
    let running = batch.is_running();
    ui.horizontal(|ui| {
        ui.strong(format!("A' clips: {}", batch.clips().len()));
        ui.add_enabled_ui(!running, |ui| {
            if ui.button("Add clips…").clicked() {
                if let Some(paths) = rfd::FileDialog::new()
                    .add_filter("Motion clips", &motion_engine::job::CLIP_EXTENSIONS)
                    .pick_files()
                {
                    out.push(Command::BatchAdd(paths));
                }
            }
            if ui
                .button("Add folder…")
                .on_hover_text("Every BVH, glTF and FBX file in it and its subfolders")
                .clicked()
            {
                if let Some(dir) = rfd::FileDialog::new().pick_folder() {
                    out.push(Command::BatchAdd(vec![dir]));
                }
            }
            if ui
                .add_enabled(!batch.clips().is_empty(), egui::Button::new("Clear"))
                .clicked()
            {
                out.push(Command::BatchClear);
            }
        });
    });
    egui::ScrollArea::vertical()
        .id_salt("batch clips")
        .max_height(110.0)
        .show(ui, |ui| {
            for (i, clip) in batch.clips().iter().enumerate() {
                ui.horizontal(|ui| {
                    if ui
                        .add_enabled(!running, egui::Button::new("×").small())
                        .on_hover_text("Take this clip out of the batch")
                        .clicked()
                    {
                        out.push(Command::BatchRemove(i));
                    }
                    ui.label(clip.display().to_string());
                });
            }
        });
    ui.horizontal(|ui| {
        ui.label("Output folder:");
        match batch.out_dir() {
            Some(dir) => ui.monospace(dir.display().to_string()),
            None => ui.weak("none chosen"),
        };
        if ui
            .add_enabled(!running, egui::Button::new("Choose…"))
            .clicked()
        {
            if let Some(dir) = rfd::FileDialog::new()
                .set_title("Folder for B'")
                .pick_folder()
            {
                out.push(Command::BatchOutDir(dir));
            }
        }
    });
    if let Some((options, _)) = state.export_onto_options() {
        ui.weak(format!(
            "Each B' goes onto {} as File → Export writes it (Export options).",
            options.original.display()
        ));
    }
}

/// Run or Cancel, and the bar.
fn progress_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    let batch = state.batch();
    ui.horizontal(|ui| {
        let blocker = state.batch_blocker();
        let run = ui
            .add_enabled(blocker.is_none(), egui::Button::new("Run batch"))
            .on_disabled_hover_text(blocker.unwrap_or_default());
        if run.clicked() {
            out.push(Command::BatchRun);
        }
        let can_cancel = batch.is_running() && !batch.run().is_some_and(|r| r.is_cancelled());
        if ui
            .add_enabled(can_cancel, egui::Button::new("Cancel"))
            .clicked()
        {
            out.push(Command::BatchCancel);
        }
    });
    if !batch.is_running() {
        let replaced = batch.replaces();
        if replaced > 0 {
            ui.colored_label(
                egui::Color32::from_rgb(215, 160, 40),
                format!(
                    "{replaced} B' file(s) of these names are in the folder already: a run replaces them."
                ),
            );
        }
    }
    let Some(run) = batch.run() else {
        return;
    };
    let (done, failed) = run.counts();
    let total = run.total().max(1);
    let mut text = format!("{done} of {} done, {failed} failed", run.total());
    if let Some(eta) = run.eta_secs() {
        text += &format!(", about {eta:.0} s left");
    } else if !run.is_running() {
        text += &format!(" in {:.1} s", run.elapsed_secs());
    }
    if run.is_cancelled() {
        text += " (cancelled)";
    }
    ui.add(
        egui::ProgressBar::new(done as f32 / total as f32)
            .text(text)
            .animate(run.is_running()),
    );
}

/// The summary: one row a job, sorted by the column clicked.
fn table_ui(ui: &mut Ui, rows: &[BatchRow], sort: &mut BatchSort, out: &mut Vec<Command>) {
    egui::ScrollArea::both()
        .id_salt("batch table")
        .show(ui, |ui| {
            egui::Grid::new("batch summary")
                .striped(true)
                .num_columns(BatchColumn::ALL.len() + 1)
                .show(ui, |ui| {
                    ui.label("");
                    for c in BatchColumn::ALL {
                        let arrow = match (sort.column == c, sort.descending) {
                            (true, false) => " ^",
                            (true, true) => " v",
                            _ => "",
                        };
                        let header = ui
                            .selectable_label(sort.column == c, format!("{}{arrow}", c.title()))
                            .on_hover_text("Sort by this column (again: reverse)");
                        if header.clicked() {
                            *sort = BatchSort {
                                column: c,
                                descending: sort.column == c && !sort.descending,
                            };
                        }
                    }
                    ui.end_row();
                    for i in sorted_order(rows, *sort) {
                        row_ui(ui, i, &rows[i], out);
                        ui.end_row();
                    }
                });
        });
}

fn row_ui(ui: &mut Ui, i: usize, row: &BatchRow, out: &mut Vec<Command>) {
    let s = row.summary.as_ref();
    let open = ui
        .add_enabled(
            row.status != RowStatus::Cancelled,
            egui::Button::new("Open"),
        )
        .on_hover_text("Open this clip as A': the setup solves it, with its curves and marks");
    if open.clicked() {
        out.push(Command::LoadFiles {
            slot: Some(Slot::SourceNew),
            paths: vec![row.clip.clone()],
        });
    }
    ui.label((i + 1).to_string());
    ui.label(clip_name(row))
        .on_hover_text(row.clip.display().to_string());
    match &row.status {
        RowStatus::Done => {
            let warnings = s.map_or(0, |s| s.warnings.len());
            if warnings == 0 {
                ui.colored_label(egui::Color32::from_rgb(90, 170, 90), "ok")
            } else {
                ui.colored_label(egui::Color32::from_rgb(215, 160, 40), "warnings")
            }
        }
        RowStatus::Failed(e) => ui
            .colored_label(ui.visuals().error_fg_color, "failed")
            .on_hover_text(e.as_str()),
        RowStatus::Cancelled => ui.weak("cancelled"),
    };
    ui.label(s.map_or("–".into(), |s| {
        format!(
            "{}{}",
            s.iterations,
            if s.converged { "" } else { " (not converged)" }
        )
    }));
    ui.label(format!("{:.2}", row.secs));
    ui.label(ratio_text(
        s.and_then(|s| s.cadence_ratio),
        s.and_then(|s| s.cadence_target),
    ));
    ui.label(ratio_text(
        s.and_then(|s| s.speed_ratio),
        s.and_then(|s| s.speed_target),
    ));
    ui.label(
        s.and_then(|s| s.skate_h_per_sec)
            .map_or("–".into(), |v| format!("{v:.3}")),
    );
    match (&row.status, s) {
        (RowStatus::Failed(e), _) => {
            // The cause in brief (a reader's message names the file first); all of it
            // on hover.
            let brief: String = e
                .lines()
                .next()
                .unwrap_or_default()
                .chars()
                .take(60)
                .collect();
            let brief = if brief.len() < e.len() {
                format!("{brief}…")
            } else {
                brief
            };
            ui.colored_label(ui.visuals().error_fg_color, brief)
                .on_hover_text(e.as_str());
        }
        (_, Some(s)) if !s.warnings.is_empty() => {
            ui.label(s.warnings.len().to_string())
                .on_hover_text(s.warnings.join("\n"));
        }
        _ => {
            ui.label("0");
        }
    }
}
