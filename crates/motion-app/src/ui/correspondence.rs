//! The correspondence table: target marker, source marker, score, sign, gain,
//! automatic or manual; sortable, with the score threshold that recomputes it. Edits
//! of an automatic row become manual pairs (the CLI's pairs.json); deleting one leaves
//! its target marker out of the automatic matches.

use super::{PairSort, UiState};
use crate::state::{AppState, Command};
use eframe::egui::{self, Ui};
use motion_engine::correspondence::parts::{PartOverride, PartPairing};
use motion_engine::correspondence::{ManualPair, Match};

fn set_pair(pairs: &mut Vec<ManualPair>, pair: ManualPair) {
    pairs.retain(|p| p.target != pair.target);
    pairs.push(pair);
}

/// Sets B's chain `target` to follow A's chain `source` (`None`: unassigned) in the
/// part map's overrides (the CLI's `--part-map` JSON).
fn set_part(map: &mut Vec<PartOverride>, target: &str, source: Option<String>) {
    map.retain(|o| o.target != target);
    map.push(PartOverride {
        target: target.to_owned(),
        source,
    });
}

/// The other side of limb chain `id` (`limb0.R` → `limb0.L`), `None` for other chains.
fn other_side(id: &str) -> Option<String> {
    let (limb, side) = id.rsplit_once('.')?;
    let other = match side {
        "R" => "L",
        "L" => "R",
        _ => return None,
    };
    limb.starts_with("limb").then(|| format!("{limb}.{other}"))
}

/// Below this confidence a pairing is marked doubtful (as the CLI's `doubtful:`).
pub const DOUBTFUL_BELOW: f64 = 0.6;

/// The body-part map: each chain of B with the chain of A it follows and how sure the
/// map is. One click swaps a limb pair's sides, unassigns a chain (a tail), or gives it
/// back to the automatic map; each is an undoable edit of the part map (saved in the
/// session, the CLI's `--part-map`), which rewrites the marker pairs.
fn part_map_ui(
    ui: &mut Ui,
    p: &motion_engine::pipeline::Prepared,
    source_chains: &[(String, String)],
    overrides: &[PartOverride],
    out: &mut Vec<Command>,
) {
    let map: &[PartPairing] = p.part_map();
    egui::CollapsingHeader::new("Body-part map")
        .default_open(true)
        .show(ui, |ui| {
            if map.is_empty() {
                ui.weak("No body parts: the correspondence is by markers only.");
                return;
            }
            let source_of = |id: &str| {
                map.iter()
                    .find(|p| p.target == id)
                    .and_then(|p| p.source.clone())
            };
            // One block per chain, wrapped to the panel's width (the dock's side panels
            // are narrow): what it follows and how sure, then its buttons.
            for row in map {
                ui.horizontal_wrapped(|ui| {
                    swatch(ui, row);
                    ui.strong(&row.target).on_hover_text(&row.target_joints);
                    follows_ui(ui, p, source_chains, row, out);
                    if row.source.is_none() {
                        // A tail or a wing with no counterpart: nothing to be sure of.
                        if row.manual {
                            ui.label("(by hand)");
                        }
                        return;
                    }
                    let doubtful = row.confidence < DOUBTFUL_BELOW || !row.doubts.is_empty();
                    let sure = format!(
                        "sure {:.2}{}{}",
                        row.confidence,
                        if doubtful { ", doubtful" } else { "" },
                        if row.manual { " (by hand)" } else { "" }
                    );
                    let label = if doubtful {
                        ui.colored_label(ui.visuals().warn_fg_color, sure)
                    } else {
                        ui.label(sure)
                    };
                    if !row.doubts.is_empty() {
                        label.on_hover_text(row.doubts.join("; "));
                    }
                });
                ui.horizontal_wrapped(|ui| {
                    if let Some(other) = other_side(&row.target) {
                        // Once per pair, on its right limb's row.
                        if row.target.ends_with(".R") {
                            let (mine, theirs) = (source_of(&row.target), source_of(&other));
                            let name =
                                format!("Swap sides of {}", row.target.trim_end_matches(".R"));
                            if ui
                                .add_enabled(
                                    mine.is_some() && theirs.is_some(),
                                    egui::Button::new(name),
                                )
                                .on_hover_text("Each limb of this pair follows the other side of A")
                                .clicked()
                            {
                                let (t, o) = (row.target.clone(), other.clone());
                                out.push(Command::edit("swap sides", move |d| {
                                    let map = &mut d.settings.correspondence.part_map;
                                    set_part(map, &t, theirs);
                                    set_part(map, &o, mine);
                                }));
                            }
                        }
                    }
                    if row.source.is_some()
                        && ui
                            .button(format!("Unassign {}", row.target))
                            .on_hover_text(
                                "This chain follows nothing of A (it keeps B's own pose)",
                            )
                            .clicked()
                    {
                        let t = row.target.clone();
                        out.push(Command::edit("unassign part", move |d| {
                            set_part(&mut d.settings.correspondence.part_map, &t, None)
                        }));
                    }
                    if overrides.iter().any(|o| o.target == row.target)
                        && ui
                            .button(format!("Automatic {}", row.target))
                            .on_hover_text("Back to the automatic map for this chain")
                            .clicked()
                    {
                        let t = row.target.clone();
                        out.push(Command::edit("automatic part", move |d| {
                            d.settings.correspondence.part_map.retain(|o| o.target != t)
                        }));
                    }
                });
                ui.add_space(2.0);
            }
        });
}

/// A square in the colour the viewport gives B's chain: that of the chain of A it
/// follows (sand when it follows nothing); none for the spine, drawn in each figure's
/// own colour.
fn swatch(ui: &mut Ui, row: &PartPairing) {
    use motion_engine::correspondence::structure::Chain;
    let part = match row.source.as_deref().map(Chain::parse) {
        Some(Some(Chain::Spine)) => return,
        Some(Some(chain)) => crate::analysis::chain_part(chain),
        _ => motion_engine::correspondence::structure::Part::Appendage { index: 0, s: 0.0 },
    };
    let [r, g, b, _] = crate::state::scene::part_color(Some(part), [1.0; 4]);
    let color = egui::Color32::from_rgb((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8);
    let (rect, _) = ui.allocate_exact_size(egui::vec2(10.0, 10.0), egui::Sense::hover());
    ui.painter().rect_filled(rect, 2.0, color);
}

/// A choice in a chain's "follows" chooser.
enum Choice {
    /// The chain follows this chain of A (`None`: nothing of A).
    Follow(Option<String>),
    /// The chain follows `source`, and `other` (which followed it) takes what this
    /// chain followed.
    Exchange { source: String, other: String },
}

/// "follows" and a chooser of A's chains (or nothing) for B's chain of `row`: assigns
/// an unmatched chain, moves a limb to another of A's limbs, exchanges two limbs in
/// one click ("limb1.R, swapped with limb1.R"), or unassigns it.
fn follows_ui(
    ui: &mut Ui,
    p: &motion_engine::pipeline::Prepared,
    source_chains: &[(String, String)],
    row: &PartPairing,
    out: &mut Vec<Command>,
) {
    let label = ui.label("follows");
    let current = row.source.clone().unwrap_or_else(|| "nothing of A".into());
    let chooser = egui::ComboBox::from_id_salt(("follows", &row.target))
        .selected_text(current)
        .show_ui(ui, |ui| {
            let mut chosen: Option<Choice> = None;
            for (id, joints) in source_chains {
                let selected = row.source.as_deref() == Some(id.as_str());
                if ui
                    .selectable_label(selected, id.as_str())
                    .on_hover_text(joints.as_str())
                    .clicked()
                    && !selected
                {
                    chosen = Some(Choice::Follow(Some(id.clone())));
                }
                // Two limbs exchanged in one click: the chain that follows `id` now
                // takes what this one followed.
                let others = p
                    .part_map()
                    .iter()
                    .filter(|r| r.target != row.target && r.source.as_deref() == Some(id.as_str()));
                for other in others.filter(|_| !selected) {
                    if ui
                        .selectable_label(false, format!("{id}, swapped with {}", other.target))
                        .on_hover_text(format!(
                            "{} follows {id} and {} follows {}",
                            row.target,
                            other.target,
                            row.source.as_deref().unwrap_or("nothing of A")
                        ))
                        .clicked()
                    {
                        chosen = Some(Choice::Exchange {
                            source: id.clone(),
                            other: other.target.clone(),
                        });
                    }
                }
            }
            if ui
                .selectable_label(row.source.is_none(), "nothing of A")
                .clicked()
                && row.source.is_some()
            {
                chosen = Some(Choice::Follow(None));
            }
            chosen
        });
    let response = chooser.response.labelled_by(label.id);
    response.on_hover_text(match &row.source_joints {
        Some(j) => format!(
            "{j}. Choose another chain of A for {} to follow.",
            row.target
        ),
        None => format!("Choose a chain of A for {} to follow.", row.target),
    });
    let t = row.target.clone();
    match chooser.inner.flatten() {
        Some(Choice::Follow(source)) => out.push(Command::edit("assign part", move |d| {
            set_part(&mut d.settings.correspondence.part_map, &t, source)
        })),
        Some(Choice::Exchange { source, other }) => {
            let mine = row.source.clone();
            out.push(Command::edit("swap parts", move |d| {
                let map = &mut d.settings.correspondence.part_map;
                set_part(map, &t, Some(source));
                set_part(map, &other, mine);
            }))
        }
        None => {}
    }
}

pub fn correspondence_ui(
    ui: &mut Ui,
    state: &AppState,
    ui_state: &mut UiState,
    out: &mut Vec<Command>,
) {
    let settings = &state.project().document().settings.correspondence;
    ui.horizontal(|ui| {
        ui.label("Score threshold");
        let mut tau = settings.threshold();
        if ui
            .add(egui::Slider::new(&mut tau, 0.0..=1.0).step_by(0.01))
            .on_hover_text("Automatic matches scoring below this are dropped")
            .changed()
        {
            out.push(Command::edit("threshold", move |d| {
                d.settings.correspondence.threshold = Some(tau)
            }));
        }
    });
    ui.horizontal(|ui| {
        let mut pairing = state.selection().is_pairing();
        if ui
            .toggle_value(&mut pairing, "Pair markers")
            .on_hover_text("Click a marker of A', then one of B', to pair them by hand")
            .changed()
        {
            out.push(Command::SetPairing(pairing));
        }
        if pairing {
            match state.selection().pending_pair_source() {
                None => ui.label("Click a marker of A'…"),
                Some(_) => ui.label("…now a marker of B'"),
            };
        }
    });
    ui.horizontal(|ui| {
        if ui.button("Clear manual pairs").clicked() {
            out.push(Command::edit("clear pairs", |d| d.pairs.clear()));
        }
        if !settings.excluded_targets.is_empty()
            && ui
                .button(format!(
                    "Restore {} deleted",
                    settings.excluded_targets.len()
                ))
                .clicked()
        {
            out.push(Command::edit("restore matches", |d| {
                d.settings.correspondence.excluded_targets.clear()
            }));
        }
    });
    let Some(p) = state.solve().prepared() else {
        if let Some(e) = state.solve().analysis_error() {
            ui.colored_label(ui.visuals().error_fg_color, e);
        } else {
            ui.weak("Load A, A' and B (or pair markers by hand for a target without an example).");
        }
        return;
    };
    // A's chains, found with its body parts off the UI thread (the eigenmotion view).
    let source_chains = state
        .solve()
        .eigen()
        .map_or(&[][..], |e| e.body_parts.source_chains.as_slice());
    part_map_ui(ui, p, source_chains, &settings.part_map, out);
    ui.separator();
    let name_t = |m: &Match| p.target().markers.markers[m.target_marker].name.clone();
    let name_s = |m: &Match| p.source().markers.markers[m.source_marker].name.clone();
    let mut rows: Vec<&Match> = p.correspondence().matches.iter().collect();
    match ui_state.pair_sort {
        PairSort::Target => rows.sort_by_key(|m| name_t(m)),
        PairSort::Source => rows.sort_by_key(|m| name_s(m)),
        PairSort::ScoreDescending => rows.sort_by(|a, b| b.score.total_cmp(&a.score)),
    }
    ui.label(format!("{} matched markers", rows.len()));
    egui::ScrollArea::vertical().show(ui, |ui| {
        egui::Grid::new("pairs")
            .striped(true)
            .num_columns(7)
            .show(ui, |ui| {
                let sort = &mut ui_state.pair_sort;
                if ui
                    .selectable_label(*sort == PairSort::Target, "Target")
                    .clicked()
                {
                    *sort = PairSort::Target;
                }
                if ui
                    .selectable_label(*sort == PairSort::Source, "Source")
                    .clicked()
                {
                    *sort = PairSort::Source;
                }
                if ui
                    .selectable_label(*sort == PairSort::ScoreDescending, "Score")
                    .clicked()
                {
                    *sort = PairSort::ScoreDescending;
                }
                ui.strong("Sign");
                ui.strong("Gain");
                ui.strong("Kind");
                ui.label("");
                ui.end_row();
                for m in rows {
                    let (t, s) = (name_t(m), name_s(m));
                    let t_label = ui.label(&t);
                    ui.label(&s);
                    ui.label(format!("{:.2}", m.score));
                    let sign_text = if m.sign > 0.0 { "+1" } else { "-1" };
                    let flip = ManualPair {
                        target: t.clone(),
                        source: s.clone(),
                        sign: Some(-m.sign),
                        gain: Some(m.gain),
                    };
                    if ui
                        .button(sign_text)
                        .on_hover_text(format!("Flip the sign of {t}"))
                        .clicked()
                    {
                        out.push(Command::edit("flip sign", move |d| {
                            set_pair(&mut d.pairs, flip)
                        }));
                    }
                    let mut gain = m.gain;
                    if ui
                        .add(egui::DragValue::new(&mut gain).range(0.0..=3.0).speed(0.01))
                        .labelled_by(t_label.id)
                        .changed()
                    {
                        let pair = ManualPair {
                            target: t.clone(),
                            source: s.clone(),
                            sign: Some(m.sign),
                            gain: Some(gain),
                        };
                        out.push(Command::edit(&format!("gain {t}"), move |d| {
                            set_pair(&mut d.pairs, pair)
                        }));
                    }
                    ui.label(if m.manual { "manual" } else { "auto" });
                    if ui
                        .button("Delete")
                        .on_hover_text(format!("Delete the pair of {t}"))
                        .clicked()
                    {
                        out.push(Command::edit("delete pair", move |d| {
                            d.pairs.retain(|p| p.target != t);
                            let ex = &mut d.settings.correspondence.excluded_targets;
                            if !ex.contains(&t) {
                                ex.push(t);
                            }
                        }));
                    }
                    ui.end_row();
                }
            });
    });
}
