//! The menu bar: files, session, export, undo, view options and the demo cases.

use crate::state::session::PaneLayout;
use crate::state::{AppState, Command};
use eframe::egui::{self, Ui};
use motion_engine::locomotion::RootMotion;

const CLIP_FILTER: &[&str] = &["bvh", "glb", "gltf", "fbx"];

fn pick_files() -> Option<Vec<std::path::PathBuf>> {
    rfd::FileDialog::new()
        .add_filter("Motion clips", CLIP_FILTER)
        .pick_files()
}

fn json_dialog(title: &str) -> rfd::FileDialog {
    rfd::FileDialog::new()
        .set_title(title)
        .add_filter("JSON", &["json"])
}

pub fn menu_ui(ui: &mut Ui, state: &AppState, out: &mut Vec<Command>) {
    egui::MenuBar::new().ui(ui, |ui| {
        ui.menu_button("File", |ui| {
            if ui.button("Open clips…").clicked() {
                if let Some(paths) = pick_files() {
                    out.push(Command::LoadFiles { slot: None, paths });
                }
            }
            ui.menu_button("Open Recent", |ui| {
                let files = &state.recent().files;
                if files.is_empty() {
                    ui.weak("Nothing opened yet");
                }
                for path in files {
                    let name = path
                        .file_name()
                        .map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
                    let exists = path.is_file();
                    let label = if exists { name } else { format!("{name} (missing)") };
                    let button = ui
                        .add_enabled(exists, egui::Button::new(label))
                        .on_hover_text(path.display().to_string());
                    if button.clicked() {
                        let is_session = path
                            .extension()
                            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
                        out.push(if is_session {
                            Command::OpenSession(path.clone())
                        } else {
                            Command::LoadFiles {
                                slot: None,
                                paths: vec![path.clone()],
                            }
                        });
                    }
                }
            });
            ui.separator();
            if ui.button("Open session…").clicked() {
                if let Some(p) = json_dialog("Open session").pick_file() {
                    out.push(Command::OpenSession(p));
                }
            }
            if ui.button("Save session…").clicked() {
                if let Some(p) = json_dialog("Save session")
                    .set_file_name("motion.session.json")
                    .save_file()
                {
                    out.push(Command::SaveSession(p));
                }
            }
            ui.separator();
            let can_export = state.solve().result_clip().is_some();
            if ui
                .add_enabled(can_export, egui::Button::new("Export B'…"))
                .clicked()
            {
                if let Some(p) = rfd::FileDialog::new()
                    .set_title("Export B'")
                    .add_filter("glTF binary", &["glb"])
                    .add_filter("glTF", &["gltf"])
                    .add_filter("BVH", &["bvh"])
                    .set_file_name("result.glb")
                    .save_file()
                {
                    out.push(Command::Export(p));
                }
            }
            export_options(ui, state, out);
            if ui
                .button("Batch…")
                .on_hover_text("Run the current setup over many A' clips, each B' into a folder")
                .clicked()
            {
                out.push(Command::ShowBatch(true));
            }
            ui.separator();
            if ui.button("Load pairs…").clicked() {
                if let Some(p) = json_dialog("Load pairs").pick_file() {
                    out.push(Command::LoadPairs(p));
                }
            }
            if ui.button("Save pairs…").clicked() {
                if let Some(p) = json_dialog("Save pairs")
                    .set_file_name("pairs.json")
                    .save_file()
                {
                    out.push(Command::SavePairs(p));
                }
            }
            if ui
                .button("Load part map…")
                .on_hover_text("Which chain of A each chain of B follows, as the CLI's --part-map JSON")
                .clicked()
            {
                if let Some(p) = json_dialog("Load part map").pick_file() {
                    out.push(Command::LoadPartMap(p));
                }
            }
            if ui.button("Save part map…").clicked() {
                if let Some(p) = json_dialog("Save part map")
                    .set_file_name("parts.json")
                    .save_file()
                {
                    out.push(Command::SavePartMap(p));
                }
            }
            if ui.button("Load constraints…").clicked() {
                if let Some(p) = json_dialog("Load constraints").pick_file() {
                    out.push(Command::LoadConstraints(p));
                }
            }
            if ui.button("Save constraints…").clicked() {
                if let Some(p) = json_dialog("Save constraints")
                    .set_file_name("constraints.json")
                    .save_file()
                {
                    out.push(Command::SaveConstraints(p));
                }
            }
        });
        ui.menu_button("Edit", |ui| {
            if ui
                .add_enabled(
                    state.project().can_undo(),
                    egui::Button::new("Undo").shortcut_text("Ctrl+Z"),
                )
                .clicked()
            {
                out.push(Command::Undo);
            }
            if ui
                .add_enabled(
                    state.project().can_redo(),
                    egui::Button::new("Redo").shortcut_text("Ctrl+Shift+Z"),
                )
                .clicked()
            {
                out.push(Command::Redo);
            }
        });
        ui.menu_button("View", |ui| {
            let mut v = state.project().view().clone();
            ui.checkbox(&mut v.show_examples, "Show examples A and B");
            ui.checkbox(&mut v.show_markers, "Show markers");
            ui.checkbox(&mut v.show_bones, "Show bones");
            ui.checkbox(&mut v.show_pair_lines, "Show pair lines")
                .on_hover_text("The lines of the hovered or selected marker or joint");
            ui.add_enabled(
                v.show_pair_lines,
                egui::Checkbox::new(&mut v.all_pair_lines, "All pair lines"),
            );
            ui.checkbox(&mut v.follow, "Walk in place");
            ui.separator();
            let mut split = v.panes.is_split();
            if ui
                .checkbox(&mut split, "Split view: A' and B' apart")
                .on_hover_text(
                    "A' and B' each in a pane framed on its own character, on the one \
                     timeline; a drag or scroll in either pane turns and zooms both",
                )
                .changed()
            {
                v.panes = if split {
                    PaneLayout::SideBySide
                } else {
                    PaneLayout::Single
                };
            }
            ui.add_enabled_ui(split, |ui| {
                ui.radio_value(&mut v.panes, PaneLayout::SideBySide, "Side by side");
                ui.radio_value(
                    &mut v.panes,
                    PaneLayout::PictureInPicture,
                    "Picture in picture (A' inset)",
                );
            });
            if v != *state.project().view() {
                out.push(Command::SetView(v));
            }
            if ui.button("Frame all (F)").clicked() {
                out.push(Command::FrameAll);
            }
            ui.separator();
            if ui
                .button("Reset panel layout")
                .on_hover_text("Panels dock around the viewport: drag a tab to move it, drag a separator to resize, the arrow collapses a panel")
                .clicked()
            {
                out.push(Command::SetLayout(Box::default()));
            }
        });
        ui.menu_button("Help", |ui| {
            ui.menu_button("Examples", |ui| {
                for case in motion_engine::demo::CASES {
                    if ui.button(case).clicked() {
                        out.push(Command::LoadDemo(case.to_owned()));
                    }
                }
            });
            ui.label("Drop BVH / glTF files on a slot to load them.");
        });
        ui.separator();
        // The demo cases, one click away.
        for case in motion_engine::demo::CASES {
            if ui
                .small_button(case)
                .on_hover_text("Open this demo case")
                .clicked()
            {
                out.push(Command::LoadDemo(case.to_owned()));
            }
        }
    });
}

/// Export onto B's file (a glTF B only): the switch, the new animation's name, whether
/// B's own animations stay, and the animations the file will hold.
fn export_options(ui: &mut egui::Ui, state: &AppState, out: &mut Vec<Command>) {
    let b_is_gltf = state.target_gltf().is_some();
    let mut s = state.export_settings().clone();
    ui.add_enabled_ui(b_is_gltf, |ui| {
        let s = &mut s;
        ui.checkbox(&mut s.onto_b, "onto B's file (.glb/.gltf)")
            .on_hover_text("B's own file with B' added as one more animation: its meshes, materials, textures and animations kept");
        if s.onto_b {
            ui.horizontal(|ui| {
                ui.label("Animation name");
                ui.add(egui::TextEdit::singleline(&mut s.animation_name).hint_text("default").desired_width(120.0));
            });
            ui.checkbox(&mut s.keep_other_animations, "keep B's animations");
        }
    });
    if s != *state.export_settings() {
        out.push(Command::SetExportSettings(s));
    }
    // Root motion is a setting of the transfer (the planted feet depend on it): a
    // change here is the solver panel's, an undoable edit that re-solves.
    let root_motion = state.project().document().settings.root_motion;
    let mut in_place = state
        .solve()
        .last_solve()
        .map_or(root_motion == RootMotion::InPlace, |r| {
            r.locomotion.in_place
        });
    if ui
        .checkbox(&mut in_place, "in place (no root motion)")
        .on_hover_text(
            "B' stays in place, its feet sweeping at the analogy's speed (for engines that \
             move the capsule); off, its root carries the travel. Changing it re-solves.",
        )
        .changed()
    {
        let r = if in_place {
            RootMotion::InPlace
        } else {
            RootMotion::Travel
        };
        out.push(Command::edit("root motion", move |d| {
            d.settings.root_motion = r
        }));
    }
    if let Some(names) = state.export_animation_names() {
        ui.label(format!("The file will hold: {}", names.join(", ")));
    }
}
