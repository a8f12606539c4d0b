//! The solver panel: components L, correspondence mode, weights, orthogonality, foot
//! planting (Run / Stop / Reset are on the toolbar); the objective per iteration while
//! it streams.

use crate::state::{AppState, Command};
use crate::worker::SolveOutcome;
use eframe::egui::{self, Ui};
use egui_plot::{Line, Plot, PlotPoints};
use motion_engine::correspondence::CorrespondenceMode;
use motion_engine::locomotion::gait::Measure;
use motion_engine::locomotion::retime::Retiming;
use motion_engine::locomotion::RootMotion;

fn weight_ui(
    ui: &mut Ui,
    label: &str,
    tooltip: &str,
    value: f64,
    out: &mut Vec<Command>,
    set: fn(&mut motion_engine::pipeline::PipelineSettings, f64),
) {
    let name = ui.label(label).on_hover_text(tooltip);
    let mut v = value;
    let speed = value.abs().max(0.01) * 0.01;
    if ui
        .add(egui::DragValue::new(&mut v).range(0.0..=1e6).speed(speed))
        .labelled_by(name.id)
        .changed()
    {
        let label = label.to_owned();
        out.push(Command::edit(&label, move |d| set(&mut d.settings, v)));
    }
    ui.end_row();
}

pub fn solver_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    let s = &state.project().document().settings;
    let solve = state.solve();
    egui::Grid::new("solver settings")
        .num_columns(2)
        .show(ui, |ui| {
            let l_label = ui.label("Components L").on_hover_text(
                "How many movements of A' (its eigenmotions) B' is built from: more carries \
                 more of A''s detail, fewer gives a simpler, smoother motion. Auto keeps \
                 what explains most of A''s motion.",
            );
            ui.horizontal(|ui| {
                let mut auto = s.components.is_none();
                let shown = solve.prepared().map_or(4, |p| p.problem().components());
                if ui.checkbox(&mut auto, "auto").changed() {
                    let v = (!auto).then_some(shown);
                    out.push(Command::edit("components", move |d| {
                        d.settings.components = v
                    }));
                }
                let mut l = s.components.unwrap_or(shown);
                if ui
                    .add_enabled(!auto, egui::DragValue::new(&mut l).range(1..=40))
                    .labelled_by(l_label.id)
                    .changed()
                {
                    out.push(Command::edit("components", move |d| {
                        d.settings.components = Some(l)
                    }));
                }
            });
            ui.end_row();
            let mode_label = ui.label("Matching mode").on_hover_text(
                "How B's body parts find A's: structural (by the bodies' structure, the \
                 default), aligned or paper (by how the markers move, the paper's rule).",
            );
            let mode = s.correspondence.mode;
            egui::ComboBox::new("mode", "")
                .selected_text(mode.name())
                .show_ui(ui, |ui| {
                    for m in [
                        CorrespondenceMode::Structural,
                        CorrespondenceMode::Aligned,
                        CorrespondenceMode::Paper,
                    ] {
                        if ui.selectable_label(m == mode, m.name()).clicked() && m != mode {
                            out.push(Command::edit("mode", move |d| {
                                d.settings.correspondence.mode = m
                            }));
                        }
                    }
                })
                .response
                .labelled_by(mode_label.id);
            ui.end_row();
            weight_ui(ui, "w pose", "How hard B' holds the pose keys you set (Constraints): higher keeps them exactly, lower lets the motion flow through them.", s.transfer.w_pose, out, |s, v| {
                s.transfer.w_pose = v
            });
            weight_ui(ui, "w mean", "How close B's average pose stays to B's own: higher keeps B's posture (its stance, its head carriage), lower lets A''s posture come through.", s.transfer.w_mean, out, |s, v| {
                s.transfer.w_mean = v
            });
            weight_ui(ui, "w reg", "Smoothing of B's coordinations: higher gives a calmer, smaller motion, lower follows A' more closely, jitter included.", s.transfer.w_reg, out, |s, v| {
                s.transfer.w_reg = v
            });
            weight_ui(ui, "w mean shift", "How much of A''s change of posture (an old man's stoop, a proud chest) B' takes on, scaled to B: 0 ignores it, as the paper does.", s.transfer.w_mean_shift, out, |s, v| {
                s.transfer.w_mean_shift = v
            });
            let it_label = ui
                .label("Max iterations")
                .on_hover_text("The solver stops after this many steps, converged or not.");
            let mut it = s.transfer.max_iterations;
            if ui
                .add(egui::DragValue::new(&mut it).range(1..=5000))
                .labelled_by(it_label.id)
                .changed()
            {
                out.push(Command::edit("max iterations", move |d| {
                    d.settings.transfer.max_iterations = it
                }));
            }
            ui.end_row();
        });
    let mut orthogonal = s.transfer.orthogonal;
    if ui
        .checkbox(&mut orthogonal, "Orthogonal coordinations")
        .on_hover_text(
            "Keeps B''s movements independent of each other (the paper's choice): off, they \
             may blend, which can fit better but drifts from A''s style.",
        )
        .changed()
    {
        out.push(Command::edit("orthogonal", move |d| {
            d.settings.transfer.orthogonal = orthogonal
        }));
    }
    let mut planting = s.foot_planting;
    if ui
        .checkbox(&mut planting, "Foot planting")
        .on_hover_text(
            "Pins B''s feet to the floor while they are down, so they do not slide; off, \
             B''s legs move exactly as the solve gave.",
        )
        .changed()
    {
        out.push(Command::edit("foot planting", move |d| {
            d.settings.foot_planting = planting
        }));
    }
    let mut undriven = s.unseen_from_b;
    if ui
        .checkbox(&mut undriven, "Undriven joints move as B's")
        .on_hover_text(
            "Joints no marker of A drives (a tail, ears) play B's own motion at B''s              stride; off, they hold B's mean pose (the paper's).",
        )
        .changed()
    {
        out.push(Command::edit("undriven joints", move |d| {
            d.settings.unseen_from_b = undriven
        }));
    }
    ui.horizontal(|ui| {
        let timing_label = ui.label("Timing").on_hover_text(
            "When B' steps: at B's own cadence changed as A''s is (its strides stay B's), \
             or frame by frame as A' does (the paper's, which can make a dog step like a man).",
        );
        let retiming = s.retiming;
        egui::ComboBox::new("retiming", "")
            .selected_text(retiming_label(retiming))
            .show_ui(ui, |ui| {
                for r in Retiming::ALL {
                    if ui
                        .selectable_label(r == retiming, retiming_label(r))
                        .clicked()
                        && r != retiming
                    {
                        out.push(Command::edit("timing", move |d| d.settings.retiming = r));
                    }
                }
            })
            .response
            .labelled_by(timing_label.id);
    });
    ui.horizontal(|ui| {
        let root_label = ui.label("Root").on_hover_text(
            "Whether B' walks forward (root motion, for engines that move the character by \
             its animation) or stays in place (an in-place loop, for engines that move its \
             capsule). As B: in place when B's own walk is.",
        );
        let root_motion = s.root_motion;
        egui::ComboBox::new("root_motion", "")
            .selected_text(root_motion_label(root_motion))
            .show_ui(ui, |ui| {
                for r in [RootMotion::Auto, RootMotion::Travel, RootMotion::InPlace] {
                    if ui
                        .selectable_label(r == root_motion, root_motion_label(r))
                        .clicked()
                        && r != root_motion
                    {
                        out.push(Command::edit("root motion", move |d| {
                            d.settings.root_motion = r
                        }));
                    }
                }
            })
            .response
            .labelled_by(root_label.id);
    });
    ui.horizontal(|ui| {
        use motion_engine::pipeline::Gains;
        let gains_label = ui.label("Gains").on_hover_text(
            "How much more B's marker moves than the marker of A it follows. Per axis: \
             in each direction only as much more as B itself moves that way (a dog's head \
             bobs but does not sway, so a human's head sway is not tripled onto it). \
             Scalar: one gain in every direction (the paper's).",
        );
        let gains = s.gains;
        egui::ComboBox::new("gains", "")
            .selected_text(gains.name())
            .show_ui(ui, |ui| {
                for g in [Gains::PerAxis, Gains::Scalar] {
                    if ui.selectable_label(g == gains, g.name()).clicked() && g != gains {
                        out.push(Command::edit("gains", move |d| d.settings.gains = g));
                    }
                }
            })
            .response
            .labelled_by(gains_label.id);
    });
    let mut view = state.project().view().clone();
    if ui
        .checkbox(&mut view.live_resolve, "Live re-solve")
        .on_hover_text(
            "Each edit (a pair, a constraint, a weight, a gizmo drag) re-solves at once from \
             the shown B', which follows while you drag. Off: B' waits for Re-solve.",
        )
        .changed()
    {
        out.push(Command::SetView(view));
    }
    if solve.is_stale() && !state.is_solving() {
        ui.colored_label(ui.visuals().warn_fg_color, "Edited since the last solve.");
        if ui.button("Re-solve from the last solution").clicked() {
            out.push(Command::Solve);
        }
    }
    if let Some(e) = solve.solve_error() {
        ui.colored_label(ui.visuals().error_fg_color, e);
    } else if let Some(e) = solve.analysis_error() {
        ui.colored_label(ui.visuals().error_fg_color, e);
    }
    if let Some(p) = solve.prepared() {
        ui.small(format!(
            "{} DOFs × (L = {} + 1) unknowns: {} · {} tracked markers · {} constraints",
            p.problem().dofs(),
            p.problem().components(),
            p.problem().unknowns(),
            p.problem().tracked.len(),
            p.problem().constraints.len()
        ));
    }
    if let Some(r) = solve.last_solve() {
        ui.small(format!(
            "Last solve: {} iterations in {:.2} s (B' ready at {:.2} s){}, E {:.4} -> {:.4}, {:?}",
            r.result.iterations,
            r.solver_secs,
            r.final_clip_secs,
            if r.warm_started { " (warm start)" } else { "" },
            r.initial_objective(),
            r.final_objective(),
            r.stop_reason()
        ));
        ui.separator();
        quality_ui(ui, r);
    }
    objective_plot_ui(ui, solve.objective_history());
}

/// Feet sliding slower than this (h/s, 4 cm/s on a 40 cm dog) do not show.
const VISIBLE_SKATE_H_PER_SEC: f64 = 0.1;

fn retiming_label(r: Retiming) -> &'static str {
    match r {
        Retiming::FrameByFrame => "A''s timing (paper)",
        Retiming::KeepDuration => "B's cadence, A''s duration",
        Retiming::KeepSteps => "B's cadence, A''s strides",
    }
}

fn root_motion_label(r: RootMotion) -> &'static str {
    match r {
        RootMotion::Auto => "as B (in place if B is)",
        RootMotion::Travel => "travels (root motion)",
        RootMotion::InPlace => "in place",
    }
}

/// A ratio strays from its target by more than this share before it is flagged.
const RATIO_TOLERANCE: f64 = 0.1;
/// A pose constraint held to within this is met.
const POSE_TOLERANCE_DEG: f64 = 3.0;

/// One measure of B' against what it should be.
struct Quality {
    name: &'static str,
    value: String,
    target: String,
    off: bool,
    why: String,
}

fn number(m: &Measure) -> String {
    m.value.map_or("n/a".to_string(), |v| format!("{v:.2}"))
}

fn ratio_off(m: &Measure, target: &Measure) -> bool {
    match (m.value, target.value) {
        (Some(a), Some(b)) if b.abs() > 1e-9 => (a / b - 1.0).abs() > RATIO_TOLERANCE,
        _ => false,
    }
}

/// The measures of the transfer (the report's foot skate, speed and cadence ratios
/// against the analogy's, pose-constraint residuals), each flagged when it is off.
fn qualities(s: &SolveOutcome) -> Vec<Quality> {
    let l = &s.locomotion;
    let mut q = vec![
        Quality {
            name: "Speed vs B",
            value: format!("{}×", number(&l.speed_ratio)),
            target: format!("{}×", number(&l.speed_ratio_target)),
            off: ratio_off(&l.speed_ratio, &l.speed_ratio_target),
            why: format!(
                "B' travels {} h/s{}; the analogy asks speed(A')/speed(A) times B's",
                number(&l.result.speed_h_per_sec),
                if l.in_place { " (in place)" } else { "" }
            ),
        },
        Quality {
            name: "Cadence vs B",
            value: format!("{}×", number(&l.cadence_ratio)),
            target: format!("{}×", number(&l.cadence_ratio_target)),
            off: ratio_off(&l.cadence_ratio, &l.cadence_ratio_target),
            why: format!(
                "{} strides/s (stride {} s); the analogy asks cadence(A')/cadence(A) times B's",
                number(&l.result.cadence_hz),
                number(&l.result.period_secs)
            ),
        },
    ];
    let own = l.target.as_ref().map(|b| &b.foot_skate_h_per_sec);
    // Off when above B's own by a fifth and above what shows at all (a synthetic B's
    // own skate can be nil).
    let skate_off = match (
        l.result.foot_skate_h_per_sec.value,
        own.and_then(|o| o.value),
    ) {
        (Some(s), Some(o)) => s > (1.2 * o).max(VISIBLE_SKATE_H_PER_SEC),
        _ => false,
    };
    q.push(Quality {
        name: "Foot skate",
        value: format!("{} h/s", number(&l.result.foot_skate_h_per_sec)),
        target: format!("≤ B's {}", own.map_or("n/a".into(), number)),
        off: skate_off,
        why: format!(
            "mean sliding speed of {} feet in contact{}",
            l.result.feet.len(),
            l.result
                .foot_skate_h_per_sec
                .reason
                .as_ref()
                .map_or(String::new(), |r| format!(": {r}"))
        ),
    });
    if !s.pose_residuals_rad.is_empty() {
        let worst = s
            .pose_residuals_rad
            .iter()
            .copied()
            .fold(0.0, f64::max)
            .to_degrees();
        q.push(Quality {
            name: "Pose constraints",
            value: format!("{worst:.1}°"),
            target: format!("≤ {POSE_TOLERANCE_DEG:.0}°"),
            off: worst > POSE_TOLERANCE_DEG,
            why: format!(
                "largest joint-angle error over {} constraint(s)",
                s.pose_residuals_rad.len()
            ),
        });
    }
    q
}

/// The quality of B' at a glance: a badge, then each measure beside its target.
fn quality_ui(ui: &mut Ui, s: &SolveOutcome) {
    let q = qualities(s);
    let off = q.iter().filter(|m| m.off).count();
    ui.horizontal(|ui| {
        ui.strong("Quality of B'");
        let (text, color) = if off == 0 {
            (
                "all measures on target".to_owned(),
                egui::Color32::from_rgb(90, 190, 110),
            )
        } else {
            (
                // Not "⚠": egui's bundled fonts have no glyph for it, and a missing
                // glyph panics (epaint's `MissingGlyphPolicy` default).
                format!("{off} measure(s) off target"),
                ui.visuals().warn_fg_color,
            )
        };
        egui::Frame::new()
            .fill(color.gamma_multiply(0.25))
            .stroke(egui::Stroke::new(1.0, color))
            .corner_radius(4.0)
            .inner_margin(egui::Margin::symmetric(6, 1))
            .show(ui, |ui| ui.colored_label(color, text));
    });
    egui::Grid::new("quality")
        .num_columns(3)
        .striped(true)
        .show(ui, |ui| {
            ui.weak("measure");
            ui.weak("B'");
            ui.weak("target");
            ui.end_row();
            for m in &q {
                let name = if m.off {
                    ui.colored_label(ui.visuals().warn_fg_color, format!("{} (off)", m.name))
                } else {
                    ui.label(m.name)
                };
                name.on_hover_text(&m.why);
                ui.label(&m.value);
                ui.label(&m.target);
                ui.end_row();
            }
        });
    for warning in &s.quality.warnings {
        ui.colored_label(ui.visuals().warn_fg_color, warning.as_str());
    }
    for note in &s.locomotion.notes {
        ui.small(note.as_str());
    }
}

fn objective_plot_ui(ui: &mut Ui, history: &[f64]) {
    ui.label("Objective per iteration (log10 E)");
    let points: PlotPoints = history
        .iter()
        .enumerate()
        .filter(|(_, e)| **e > 0.0 && e.is_finite())
        .map(|(i, e)| [i as f64, e.log10()])
        .collect();
    Plot::new("objective")
        .height(140.0)
        .allow_scroll(false)
        .allow_zoom(false)
        .allow_drag(false)
        .x_axis_label("iteration")
        .show(ui, |plot| plot.line(Line::new("E", points)));
}
