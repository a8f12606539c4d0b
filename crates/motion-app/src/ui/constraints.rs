//! Pose-constraint keyframes (paper §2.2): add one at the current frame from B's
//! current pose (the whole pose or the selected joint), then rotate its joints with
//! per-axis sliders, set its frame and weight; list, select, delete, load and save.

use crate::state::scene::{Figure, PickKind};
use crate::state::{AppState, Command};
use eframe::egui::{self, Ui};
use motion_engine::constraints::{from_body_dofs, PoseConstraint};

/// B's body DOFs at `frame`: the shown solution's, else B's mean pose.
fn current_body_dofs(state: &AppState, frame: usize) -> Option<Vec<f64>> {
    let p = state.solve().prepared()?;
    let q = match state.solve().solution() {
        Some(x)
            if x.mean_pose.len() == p.problem().dofs()
                && x.coordinations.ncols() == p.problem().components() =>
        {
            let f = frame.min(p.problem().frames().saturating_sub(1));
            x.pose(&p.problem().eigenmotion, f)
        }
        _ => p.problem().mean_pose_b.clone(),
    };
    Some(q.iter().copied().collect())
}

/// A constraint at `frame` from B's current pose: the whole pose (with the root
/// height), or only joint `only`. Built when a button is clicked, not every frame.
pub(super) fn current_constraint(
    state: &AppState,
    frame: usize,
    only: Option<&str>,
) -> Option<PoseConstraint> {
    let p = state.solve().prepared()?;
    let q = current_body_dofs(state, frame)?;
    let mut c = from_body_dofs(p.target(), &q, frame, 1.0, only.is_none());
    if let Some(j) = only {
        c.joints.retain(|name, _| name == j);
    }
    (!c.joints.is_empty()).then_some(c)
}

/// Whether B's joint `name` has rotation DOFs a constraint can hold.
fn has_dofs(state: &AppState, name: &str) -> bool {
    state.solve().prepared().is_some_and(|p| {
        p.target()
            .skeleton
            .find(name)
            .is_some_and(|j| p.target().rotation_dof(j).is_some())
    })
}

/// Adds `c` to the document and selects it.
pub(super) fn add_constraint(state: &AppState, out: &mut Vec<Command>, c: Option<PoseConstraint>) {
    if let Some(c) = c {
        out.push(Command::SelectConstraint(Some(
            state.project().document().constraints.len(),
        )));
        out.push(Command::edit("add constraint", move |d| {
            d.constraints.push(c)
        }));
    }
}

fn selected_joint(state: &AppState) -> Option<String> {
    let p = state.solve().prepared()?;
    match state.selection().pick() {
        Some(s) if s.figure == Figure::Result || s.figure == Figure::Target => match s.kind {
            PickKind::Joint(j) => p.target().skeleton.joints.get(j).map(|j| j.name.clone()),
            PickKind::Marker(m) => {
                let j = p.target().markers.markers.get(m)?.joint;
                p.target().skeleton.joints.get(j).map(|j| j.name.clone())
            }
        },
        _ => None,
    }
}

pub fn constraints_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    let frame = state.current_frame();
    let joint = selected_joint(state).filter(|j| has_dofs(state, j));
    // What a click selects shows at once, before the command is applied.
    let mut selected = state.selection().constraint();
    ui.horizontal(|ui| {
        if ui
            .add_enabled(
                state.solve().prepared().is_some(),
                egui::Button::new("Add pose constraint"),
            )
            .on_hover_text(format!("Hold B's whole current pose at frame {frame}"))
            .clicked()
        {
            let c = current_constraint(state, frame, None);
            add_constraint(state, out, c);
        }
        let text = match &joint {
            Some(j) => format!("Add for {j}"),
            None => "Add for the selected joint".to_owned(),
        };
        if ui
            .add_enabled(joint.is_some(), egui::Button::new(text))
            .on_hover_text("Select a joint of B' in the viewport first")
            .clicked()
        {
            let c = current_constraint(state, frame, joint.as_deref());
            add_constraint(state, out, c);
        }
    });
    let constraints = &state.project().document().constraints;
    if constraints.is_empty() {
        ui.weak("No pose constraints. Move to a frame and add one.");
        return;
    }
    for (i, c) in constraints.iter().enumerate() {
        ui.horizontal(|ui| {
            let is_selected = selected == Some(i);
            let text = format!(
                "#{i}: frame {} · {} joints · weight {:.2}",
                c.frame,
                c.joints.len(),
                c.weight
            );
            if ui.selectable_label(is_selected, text).clicked() {
                selected = Some(i);
                out.push(Command::SelectConstraint(selected));
                out.push(Command::Seek(c.frame as f64 / state.fps()));
            }
            if ui
                .button("Delete")
                .on_hover_text(format!("Delete constraint {i}"))
                .clicked()
            {
                selected = None;
                out.push(Command::SelectConstraint(None));
                out.push(Command::edit("delete constraint", move |d| {
                    if i < d.constraints.len() {
                        d.constraints.remove(i);
                    }
                }));
            }
        });
    }
    ui.separator();
    let Some(i) = selected.filter(|&i| i < constraints.len()) else {
        return;
    };
    let held =
        |j: &str| current_constraint(state, frame, Some(j)).and_then(|mut c| c.joints.remove(j));
    constraint_editor_ui(ui, i, &constraints[i], joint, held, out);
}

fn constraint_editor_ui(
    ui: &mut Ui,
    i: usize,
    c: &PoseConstraint,
    selected_joint: Option<String>,
    // The joint's angles in B's current pose, computed when "Hold … too" is clicked.
    joint_angles: impl Fn(&str) -> Option<Vec<f64>>,
    out: &mut Vec<Command>,
) {
    ui.strong(format!("Constraint #{i}"));
    egui::Grid::new("constraint head")
        .num_columns(2)
        .show(ui, |ui| {
            let f_label = ui.label("Frame");
            let mut f = c.frame;
            if ui
                .add(egui::DragValue::new(&mut f).range(0..=100_000))
                .labelled_by(f_label.id)
                .changed()
            {
                out.push(Command::edit("constraint frame", move |d| {
                    if let Some(c) = d.constraints.get_mut(i) {
                        c.frame = f;
                    }
                }));
            }
            ui.end_row();
            let w_label = ui.label("Weight");
            let mut w = c.weight;
            if ui
                .add(egui::DragValue::new(&mut w).range(0.0..=100.0).speed(0.01))
                .labelled_by(w_label.id)
                .changed()
            {
                out.push(Command::edit("constraint weight", move |d| {
                    if let Some(c) = d.constraints.get_mut(i) {
                        c.weight = w;
                    }
                }));
            }
            ui.end_row();
        });
    if let Some(j) = selected_joint.filter(|j| !c.joints.contains_key(j)) {
        if ui.button(format!("Hold {j} too")).clicked() {
            if let Some(angles) = joint_angles(&j) {
                out.push(Command::edit("constraint joint", move |d| {
                    if let Some(c) = d.constraints.get_mut(i) {
                        c.joints.insert(j, angles);
                    }
                }));
            }
        }
    }
    ui.label("Joint angles (degrees, in each joint's channel order):");
    egui::ScrollArea::vertical()
        .id_salt("constraint joints")
        .show(ui, |ui| {
            egui::Grid::new("constraint joints")
                .striped(true)
                .show(ui, |ui| {
                    for (name, angles) in &c.joints {
                        let name_label = ui.label(name);
                        for (k, a) in angles.iter().enumerate() {
                            let mut v = *a;
                            if ui
                                .add(egui::DragValue::new(&mut v).speed(0.5).suffix("°"))
                                .labelled_by(name_label.id)
                                .on_hover_text(format!("{name} channel {k}"))
                                .changed()
                            {
                                let name = name.clone();
                                out.push(Command::edit(&format!("rotate {name}"), move |d| {
                                    if let Some(slot) = d
                                        .constraints
                                        .get_mut(i)
                                        .and_then(|c| c.joints.get_mut(&name))
                                        .and_then(|a| a.get_mut(k))
                                    {
                                        *slot = v;
                                    }
                                }));
                            }
                        }
                        if ui
                            .small_button("x")
                            .on_hover_text(format!("Release {name}"))
                            .clicked()
                        {
                            let name = name.clone();
                            out.push(Command::edit("release joint", move |d| {
                                if let Some(c) = d.constraints.get_mut(i) {
                                    c.joints.remove(&name);
                                }
                            }));
                        }
                        ui.end_row();
                    }
                });
        });
}
