//! The three clip slots (A, A', B) and the result B': what each is for and holds, a drop highlight while files
//! hover, the glTF animation chooser and the units / up-axis overrides.

use super::UiState;
use crate::state::loading::LoadedClip;
use crate::state::session::{ClipOrigin, ClipSource, Slot};
use crate::state::{AppState, Command};
use eframe::egui::{self, Color32, Ui};

/// The slot whose card is under `pos`.
pub fn slot_at(ui_state: &UiState, pos: egui::Pos2) -> Option<Slot> {
    Slot::ALL
        .into_iter()
        .find(|s| ui_state.slot_rects[s.index()].is_some_and(|r| r.contains(pos)))
}

pub fn slots_ui(ui: &mut Ui, state: &AppState, ui_state: &mut UiState, out: &mut Vec<Command>) {
    let (hovering, pointer) =
        ui.input(|i| (!i.raw.hovered_files.is_empty(), i.pointer.latest_pos()));
    ui.small(
        "Your own clips: drop each file on its card (A, A', B), or File, Open; \
         BVH, glTF/GLB or FBX. A saved session (.json) opens as it is dropped.",
    );
    for slot in Slot::ALL {
        let rect = ui_state.slot_rects[slot.index()];
        let under = hovering && pointer.zip(rect).is_some_and(|(p, r)| r.contains(p));
        let stroke = if under {
            egui::Stroke::new(2.0, Color32::from_rgb(90, 170, 255))
        } else if hovering {
            egui::Stroke::new(1.0, Color32::from_rgb(70, 110, 160))
        } else {
            ui.visuals().widgets.noninteractive.bg_stroke
        };
        let response = egui::Frame::group(ui.style())
            .stroke(stroke)
            .show(ui, |ui| {
                ui.set_width(ui.available_width());
                slot_ui(ui, state, slot, out);
            })
            .response;
        ui_state.slot_rects[slot.index()] = Some(response.rect);
    }
    result_card_ui(ui, state);
}

fn has_example_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    let mut has_example = state.project().document().target_has_example;
    if ui
        .checkbox(&mut has_example, "B has an example motion")
        .on_hover_text("Off for a target with only a rest pose (the spider): pair markers by hand")
        .changed()
    {
        out.push(Command::edit("target example", move |d| {
            d.target_has_example = has_example
        }));
    }
}

/// B', the fourth of the analogy's terms: not a slot to fill but what the solve makes.
pub const RESULT_PURPOSE: &str = "B': the result: B doing what A' does";

fn result_card_ui(ui: &mut Ui, state: &AppState) {
    egui::Frame::group(ui.style()).show(ui, |ui| {
        ui.set_width(ui.available_width());
        ui.strong("Result (B')");
        ui.label(RESULT_PURPOSE);
        let solve = state.solve();
        let text = if state.is_solving() {
            "Solving…".to_owned()
        } else if let Some(s) = solve.last_solve() {
            format!(
                "Solved: {} iterations{}",
                s.result.iterations,
                if solve.is_stale() {
                    ", edited since"
                } else {
                    ""
                }
            )
        } else if state.project().slots_full() {
            "Not solved yet: press Run".to_owned()
        } else {
            "Fill A, A' and B, then press Run".to_owned()
        };
        ui.weak(text);
    });
}

fn slot_ui(ui: &mut Ui, state: &AppState, slot: Slot, out: &mut Vec<Command>) {
    ui.strong(slot.title());
    ui.label(slot.purpose());
    if state.jobs().is_importing(slot) {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label("Importing…");
        });
    }
    match state.project().slot(slot) {
        None => {
            ui.weak("Empty: drop a BVH or glTF file here");
        }
        Some(l) => {
            let c = &l.clip;
            ui.label(c.name.as_str()).on_hover_text(l.source.label());
            ui.label(format!(
                "{} joints · {} DOFs · {} frames · {:.0} fps · {:.2} s · body {:.2} m",
                c.skeleton.len(),
                l.dofs,
                c.frame_count(),
                c.fps,
                c.duration_secs(),
                l.body_scale_m
            ))
            .on_hover_text(format!("Units: {}", l.units));
            if let Some(g) = &l.gait {
                let speed_m = g.speed_h_per_sec.value.map(|v| v * l.body_scale_m);
                ui.label(format!(
                    "{} · stride {}",
                    match (speed_m, g.in_place) {
                        (Some(v), false) => format!("walks {v:.2} m/s"),
                        (Some(v), true) => format!("in place, feet sweep {v:.2} m/s"),
                        (None, _) => "no walking speed".into(),
                    },
                    g.period_secs
                        .value
                        .map_or("not periodic".into(), |p| format!(
                            "{p:.2} s ({:.2} strides/s){}",
                            1.0 / p,
                            if g.looped {
                                ", taken as a loop"
                            } else if g.seam_share.is_some() {
                                ", taken as one cycle"
                            } else {
                                ""
                            }
                        ))
                ));
            }
            if l.take_segments.len() > 1 {
                part_ui(ui, slot, l, out);
            }
            if !(0.05..=5.0).contains(&l.body_scale_m) {
                ui.colored_label(
                    ui.visuals().warn_fg_color,
                    format!(
                        "Body scale {:.2} m is implausible: set Units (0.01 m/unit for centimetres, 1 for metres).",
                        l.body_scale_m
                    ),
                );
            }
            for note in &l.notes {
                ui.small(format!("Note: {note}"));
            }
            if l.is_static && slot != Slot::Target {
                ui.colored_label(
                    ui.visuals().warn_fg_color,
                    "This clip does not move: choose an animation that moves.",
                );
            }
            let file_source = matches!(l.source.origin, ClipOrigin::File { .. });
            if file_source {
                overrides_ui(ui, slot, &l.source, l, out);
            }
        }
    }
    if slot == Slot::Target {
        has_example_ui(ui, state, out);
    }
    if let Some(e) = state.project().slot_error(slot) {
        ui.colored_label(ui.visuals().error_fg_color, e);
        ui.small("The slot keeps its previous clip. Check the file and drop it again.");
    }
}

/// The take's parts where its motion changes (a start, a walk, a stop): the card
/// reads the whole take or the one part chosen (`ClipSource::range_secs`, the app's
/// `--source-range` / `--target-range`).
fn part_ui(ui: &mut Ui, slot: Slot, loaded: &LoadedClip, out: &mut Vec<Command>) {
    let source = &loaded.source;
    let describe = |r: Option<(f64, f64)>| match r {
        None => "Whole take".to_owned(),
        Some((a, b)) => loaded
            .take_segments
            .iter()
            .find(|s| (s.start_secs - a).abs() < 1e-6 && (s.end_secs - b).abs() < 1e-6)
            .map_or_else(|| format!("{a:.1}-{b:.1} s"), |s| s.describe()),
    };
    ui.small("The motion changes within the take: read one part, or the whole take.");
    let file_source = matches!(source.origin, ClipOrigin::File { .. });
    ui.add_enabled_ui(file_source, |ui| {
        egui::ComboBox::new(("part", slot.index()), "Part")
            .selected_text(describe(source.range_secs))
            .show_ui(ui, |ui| {
                let choices = std::iter::once(None).chain(
                    loaded
                        .take_segments
                        .iter()
                        .map(|s| Some((s.start_secs, s.end_secs))),
                );
                for range in choices {
                    let chosen = range == source.range_secs;
                    if ui.selectable_label(chosen, describe(range)).clicked() && !chosen {
                        out.push(Command::SetSlotSource(
                            slot,
                            ClipSource {
                                range_secs: range,
                                ..source.clone()
                            },
                        ));
                    }
                }
            });
    });
}

fn overrides_ui(
    ui: &mut Ui,
    slot: Slot,
    source: &ClipSource,
    loaded: &LoadedClip,
    out: &mut Vec<Command>,
) {
    let animations = &loaded.animations;
    if animations.len() > 1 {
        let current = source
            .animation
            .clone()
            .or_else(|| loaded.animation_name().map(str::to_string))
            .unwrap_or_else(|| animations[0].clone());
        egui::ComboBox::new(("animation", slot.index()), "Animation")
            .selected_text(&current)
            .show_ui(ui, |ui| {
                for name in animations {
                    if ui.selectable_label(*name == current, name).clicked() && *name != current {
                        let s = ClipSource {
                            animation: Some(name.clone()),
                            ..source.clone()
                        };
                        out.push(Command::SetSlotSource(slot, s));
                    }
                }
            });
    }
    ui.horizontal(|ui| {
        let mut units = source.metres_per_unit.is_some();
        let mut mpu = source.metres_per_unit.unwrap_or(0.01);
        let units_box = ui.checkbox(&mut units, "Units");
        let mut changed = units_box.changed();
        if units {
            changed |= ui
                .add(
                    egui::DragValue::new(&mut mpu)
                        .range(1e-4..=100.0)
                        .speed(0.001)
                        .suffix(" m/unit"),
                )
                .labelled_by(units_box.id)
                .lost_focus();
        }
        let mut z_up = source.z_up;
        changed |= ui.checkbox(&mut z_up, "Z up").changed();
        if changed {
            let s = ClipSource {
                metres_per_unit: units.then_some(mpu),
                z_up,
                ..source.clone()
            };
            out.push(Command::SetSlotSource(slot, s));
        }
    });
}
