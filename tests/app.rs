//! The app driven as a user would, with egui_kittest and the wgpu renderer (Mesa's
//! software Vulkan on CI): files arrive through the dropped-file event, buttons are
//! found by their accessibility labels, and what the viewport draws is compared with
//! committed PNG snapshots.

mod common;

use egui_kittest::kittest::Queryable;
use egui_kittest::{Harness, SnapshotOptions};
use motion_app::app::{App, AppOptions};
use motion_app::state::scene::{Figure, PickKind};
use motion_app::state::session::{ClipOrigin, Slot};
use motion_app::state::Command;
use motion_engine::constraints::from_body_dofs;
use motion_engine::transfer::StopReason;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug)]
struct DroppedPath(PathBuf);

impl eframe::egui::DroppedFile for DroppedPath {
    fn path(&self) -> &Path {
        &self.0
    }
    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name)
}

fn harness(options: AppOptions) -> Harness<'static, App> {
    // egui_dock 0.22 gives its panel separators no accessible name (and no way to set
    // one); `assert_named` checks every other widget instead.
    Harness::builder()
        .with_size([1400.0, 900.0])
        .with_accessibility_check(false)
        .wgpu()
        .build_eframe(move |cc| App::new(cc, options))
}

/// Every input widget has an accessible name, except the dock's separators.
fn assert_named(h: &Harness<'static, App>) {
    let unnamed: Vec<String> = h
        .unnamed_widgets()
        .into_iter()
        .filter(|w| !w.starts_with("Splitter"))
        .collect();
    assert!(unnamed.is_empty(), "widgets without a name: {unnamed:#?}");
}

/// Steps the app (real time passes: workers run on threads) until `done` holds.
fn step_until(h: &mut Harness<'static, App>, what: &str, done: impl Fn(&App) -> bool) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while !done(h.state()) {
        assert!(Instant::now() < deadline, "timed out waiting for: {what}");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    h.step();
}

fn idle(app: &App) -> bool {
    !app.is_busy()
}

/// The live re-solve has caught up with every edit: nothing runs and B' is not stale.
fn live_resolved(app: &App) -> bool {
    idle(app) && !app.state().solve().is_stale() && app.state().solve().last_solve().is_some()
}

/// The scene at 1 s, framed from the default camera, with no status message: the same
/// picture however many frames the load or the solve took.
fn frame_the_scene_at_one_second(h: &mut Harness<'static, App>) {
    h.state_mut().apply(Command::Seek(1.0));
    h.state_mut().apply(Command::ClearStatus);
    h.state_mut().apply(Command::SetCamera(Default::default()));
    h.state_mut().apply(Command::FrameAll);
    h.step();
}

/// A snapshot with the solve's timings ("Last solve", where shown) masked.
fn snapshot_without_timings(h: &mut Harness<'static, App>, name: &str) {
    if let Some(r) = h.query_by_label_contains("Last solve").map(|n| n.rect()) {
        h.mask(r);
    }
    let options = SnapshotOptions::new()
        .threshold(2.0)
        .max_failed_pixels(6000);
    h.snapshot_options(name, &options);
}

fn drop_files(h: &mut Harness<'static, App>, at: Option<eframe::egui::Pos2>, paths: &[PathBuf]) {
    if let Some(p) = at {
        h.hover_at(p);
        h.step();
    }
    h.input_mut().dropped_files = paths
        .iter()
        .map(|p| {
            Arc::new(DroppedPath(p.clone())) as Arc<dyn eframe::egui::DroppedFile + Send + Sync>
        })
        .collect();
    h.step();
}

fn demo(case: &str) -> Harness<'static, App> {
    let mut h = harness(AppOptions {
        demo: Some(case.into()),
        ..AppOptions::default()
    });
    step_until(&mut h, "the demo to load and be analysed", |a| {
        a.state().solve().prepared().is_some() && idle(a)
    });
    assert!(
        h.state().state().playback().is_playing(),
        "a demo plays once it is in"
    );
    h.state_mut().apply(Command::TogglePlay);
    assert!(!h.state().state().playback().is_playing());
    h
}

fn solve(h: &mut Harness<'static, App>, button: &str) {
    h.get_by_label(button).click();
    h.step();
    step_until(h, "the solve to finish", |a| {
        a.state().solve().last_solve().is_some() && idle(a)
    });
}

#[test]
fn the_app_opened_with_three_clip_paths_shows_them_in_their_slots_and_solves() {
    let mut h = harness(AppOptions {
        clips: vec![
            (Slot::Source, asset("human_walk.bvh")),
            (Slot::SourceNew, asset("human_sneaky.bvh")),
            (Slot::Target, asset("dog_walk.bvh")),
        ],
        solve_on_start: true,
        ..AppOptions::default()
    });
    step_until(&mut h, "the clips to load and the solve to finish", |a| {
        a.state().solve().last_solve().is_some() && idle(a)
    });
    for (slot, name) in [
        (Slot::Source, "human_walk"),
        (Slot::SourceNew, "human_sneaky"),
        (Slot::Target, "dog_walk"),
    ] {
        let loaded = h
            .state()
            .state()
            .project()
            .slot(slot)
            .expect("the slot is filled");
        assert!(
            loaded.clip.name.contains(name),
            "{slot:?} holds {}",
            loaded.clip.name
        );
        assert!(
            h.query_all_by_label_contains(name).count() >= 1,
            "the card names {name}"
        );
    }
    let s = h.state().state().solve().last_solve().unwrap();
    assert!(s.final_objective() < s.initial_objective());
}

#[test]
fn dropped_clips_load_and_a_solve_streams_and_lowers_the_objective() {
    let mut h = harness(AppOptions::default());
    h.step();
    // Two files dropped anywhere fill A and A' in order; the dog dropped on B's card.
    drop_files(
        &mut h,
        None,
        &[asset("human_walk.bvh"), asset("human_march.bvh")],
    );
    step_until(&mut h, "A and A' to load", |a| {
        a.state().project().slot(Slot::Source).is_some()
            && a.state().project().slot(Slot::SourceNew).is_some()
    });
    let b_card = h
        .state()
        .ui_state()
        .slot_rect(Slot::Target)
        .expect("B's card is laid out");
    drop_files(&mut h, Some(b_card.center()), &[asset("dog_walk.bvh")]);
    step_until(&mut h, "B to load and the analysis", |a| {
        a.state().project().slot(Slot::Target).is_some()
            && a.state().solve().prepared().is_some()
            && idle(a)
    });
    assert!(h
        .state()
        .state()
        .project()
        .slot(Slot::Target)
        .unwrap()
        .clip
        .name
        .contains("dog"));
    assert!(
        h.query_all_by_label_contains("dog_walk").count() >= 1,
        "the slot card names the clip"
    );
    h.get_by_label("Run").click();
    h.step();
    // The solver streams: B' appears before the solve ends.
    step_until(&mut h, "a streamed iterate", |a| {
        a.state().solve().result_clip().is_some()
    });
    step_until(&mut h, "the solve to finish", |a| {
        a.state().solve().last_solve().is_some() && idle(a)
    });
    let app = h.state();
    let e = app.state().solve().objective_history();
    assert!(e.len() > 3, "{e:?}");
    assert!(
        e.last().unwrap() < &(0.5 * e[0]),
        "the objective falls: {e:?}"
    );
    let s = app.state().solve().last_solve().unwrap();
    assert!(s.final_objective() < s.initial_objective());
    assert_eq!(
        app.state().solve().result_clip().unwrap().skeleton.len(),
        app.state()
            .project()
            .slot(Slot::Target)
            .unwrap()
            .clip
            .skeleton
            .len()
    );
    let (lit, lines) = app.ui_state().viewport().vertex_counts;
    assert!(
        lit > 1000 && lines > 50,
        "the viewport draws both characters: {lit} {lines}"
    );
}

#[test]
fn a_manual_pair_and_a_pose_constraint_are_honoured_by_the_re_solve() {
    let mut h = demo("dog-march");
    solve(&mut h, "Run");
    // Pair by clicking: a marker of A' (its right hand tip), then one of B' (tail tip).
    h.get_by_label("Pair markers").click();
    h.step();
    let (source, target) = {
        let app = h.state();
        let p = app.state().solve().prepared().unwrap();
        let s = p.source().markers.find("RightHand.end").unwrap();
        let names: Vec<&str> = p
            .target()
            .markers
            .markers
            .iter()
            .map(|m| m.name.as_str())
            .collect();
        let t = names
            .iter()
            .position(|n| n.starts_with("Tail") && n.ends_with(".end"))
            .expect("the dog has a tail tip");
        (s, t)
    };
    click_pickable(&mut h, Figure::SourceNew, PickKind::Marker(source));
    assert_eq!(
        h.state().state().selection().pending_pair_source(),
        Some(source)
    );
    click_pickable(&mut h, Figure::Result, PickKind::Marker(target));
    step_until(&mut h, "the re-analysis", |a| {
        !a.state().project().document().pairs.is_empty() && idle(a)
    });
    let tail = h
        .state()
        .state()
        .solve()
        .prepared()
        .unwrap()
        .target()
        .markers
        .markers[target]
        .name
        .clone();
    assert_eq!(h.state().state().project().document().pairs[0].target, tail);
    assert!(h
        .state()
        .state()
        .solve()
        .prepared()
        .unwrap()
        .correspondence()
        .matches
        .iter()
        .any(|m| m.target_marker == target && m.source_marker == source && m.manual));

    // A pose constraint on the dog's head at frame 20: select the joint in the viewport,
    // add it, turn it 25° and re-solve from the last solution.
    h.get_by_label("Pair markers").click();
    key_the_head_at_frame_20(&mut h);
    assert_eq!(h.state().state().project().document().constraints.len(), 1);
    assert_eq!(
        h.state().state().project().document().constraints[0].frame,
        20
    );
    let head_tip = |h: &mut Harness<'static, App>| {
        h.step();
        let app = h.state();
        let m = app
            .state()
            .solve()
            .prepared()
            .unwrap()
            .target()
            .markers
            .find("Head.end")
            .unwrap();
        app.ui_state()
            .viewport()
            .pickables
            .iter()
            .find(|p| p.pick.figure == Figure::Result && p.pick.kind == PickKind::Marker(m))
            .unwrap()
            .position
    };
    let before = head_tip(&mut h);
    h.state_mut().apply(Command::edit("rotate Head", |d| {
        let a = d.constraints[0].joints.get_mut("Head").unwrap();
        a[0] += 25.0;
    }));
    // The viewport previews the edited constraint before any solve.
    let previewed = head_tip(&mut h);
    assert!(previewed.distance(before) > 0.01, "{before} -> {previewed}");
    let wanted = h.state().state().project().document().constraints[0].joints["Head"].clone();
    // Live re-solve (on by default) takes the edit from the last solution.
    step_until(&mut h, "the live re-solve", live_resolved);
    let app = h.state();
    assert!(app.state().solve().last_solve().unwrap().warm_started);
    let p = app.state().solve().prepared().unwrap();
    let x = app.state().solve().solution().unwrap();
    let q: Vec<f64> = x
        .pose(&p.problem().eigenmotion, 20)
        .iter()
        .copied()
        .collect();
    let got = &from_body_dofs(p.target(), &q, 20, 1.0, false).joints["Head"];
    for (g, w) in got.iter().zip(&wanted) {
        assert!(
            (g - w).abs() < 3.0,
            "Head held at {wanted:?}, solved {got:?}"
        );
    }
}

/// Selects B''s head at frame 20 in the viewport and keys a pose constraint on it in
/// the Constraints tab; returns the head's joint.
fn key_the_head_at_frame_20(h: &mut Harness<'static, App>) -> usize {
    h.get_by_label("Constraints").click();
    let head = select_the_head_at_frame_20(h);
    h.get_by_label("Add for Head").click();
    h.step();
    head
}

/// Goes to frame 20 and selects B''s head in the viewport; returns its joint.
fn select_the_head_at_frame_20(h: &mut Harness<'static, App>) -> usize {
    h.state_mut().apply(Command::Seek(20.0 / 30.0));
    h.step();
    let head = h
        .state()
        .state()
        .solve()
        .prepared()
        .unwrap()
        .target()
        .skeleton
        .find("Head")
        .unwrap();
    click_pickable(h, Figure::Result, PickKind::Joint(head));
    head
}

fn click_pickable(h: &mut Harness<'static, App>, figure: Figure, kind: PickKind) {
    h.step();
    let app = h.state();
    let rect = app.ui_state().viewport().rect.unwrap();
    let pick = app
        .ui_state()
        .viewport()
        .pickables
        .iter()
        .find(|p| p.pick.figure == figure && p.pick.kind == kind)
        .expect("the pickable is drawn");
    let size = glam::Vec2::new(rect.width(), rect.height());
    let (screen, _) = app
        .state()
        .project()
        .camera()
        .project(pick.position, size)
        .expect("in front of the camera");
    let pos = rect.left_top() + eframe::egui::vec2(screen.x, screen.y);
    h.hover_at(pos);
    h.step();
    h.event(eframe::egui::Event::PointerButton {
        pos,
        button: eframe::egui::PointerButton::Primary,
        pressed: true,
        modifiers: Default::default(),
    });
    h.event(eframe::egui::Event::PointerButton {
        pos,
        button: eframe::egui::PointerButton::Primary,
        pressed: false,
        modifiers: Default::default(),
    });
    h.step();
    h.step();
}

#[test]
fn undo_and_redo_step_through_edits_with_the_keyboard() {
    let mut h = demo("dog-march");
    assert!(
        h.state()
            .state()
            .project()
            .document()
            .settings
            .foot_planting
    );
    h.get_by_label("Foot planting").click();
    h.step();
    assert!(
        !h.state()
            .state()
            .project()
            .document()
            .settings
            .foot_planting
    );
    h.get_by_label("Orthogonal coordinations").click();
    h.step();
    assert!(
        !h.state()
            .state()
            .project()
            .document()
            .settings
            .transfer
            .orthogonal
    );
    let cmd = eframe::egui::Modifiers::COMMAND;
    h.key_press_modifiers(cmd, eframe::egui::Key::Z);
    h.step();
    assert!(
        h.state()
            .state()
            .project()
            .document()
            .settings
            .transfer
            .orthogonal
    );
    assert!(
        !h.state()
            .state()
            .project()
            .document()
            .settings
            .foot_planting
    );
    h.key_press_modifiers(cmd, eframe::egui::Key::Z);
    h.step();
    assert!(
        h.state()
            .state()
            .project()
            .document()
            .settings
            .foot_planting
    );
    h.key_press_modifiers(cmd | eframe::egui::Modifiers::SHIFT, eframe::egui::Key::Z);
    h.step();
    assert!(
        !h.state()
            .state()
            .project()
            .document()
            .settings
            .foot_planting
    );
    assert!(
        h.state()
            .state()
            .project()
            .document()
            .settings
            .transfer
            .orthogonal
    );
}

#[test]
fn an_export_re_imports_and_a_broken_drop_keeps_the_session() {
    let mut h = demo("child-march");
    solve(&mut h, "Run");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("child.glb");
    // File → Export B'… ends here once the save dialog returns a path.
    h.state_mut().apply(Command::Export(out.clone()));
    step_until(&mut h, "the export", idle);
    let result = h.state().state().solve().result_clip().cloned().unwrap();
    let back = motion_engine::import::load_clip(&out, &Default::default()).unwrap();
    assert_eq!(back.frame_count(), result.frame_count());
    assert_eq!(back.skeleton.len(), result.skeleton.len());

    let before = h.state().state().project().session().clone();
    let b_card = h.state().ui_state().slot_rect(Slot::Target).unwrap();
    let broken = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus/bvh_channels_7.bvh");
    drop_files(&mut h, Some(b_card.center()), &[broken]);
    step_until(&mut h, "the failed import", idle);
    let app = h.state();
    let message = app
        .state()
        .project()
        .slot_error(Slot::Target)
        .map(str::to_owned)
        .expect("the error is shown on the slot");
    assert!(message.contains("bvh_channels_7.bvh"), "{message}");
    assert_eq!(
        *app.state().project().session(),
        before,
        "the session is as it was"
    );
    assert!(app.state().solve().result_clip().is_some(), "B' is kept");
    h.get_by_label_contains("Could not load");
    // The re-imported export drops into B like any clip.
    drop_files(&mut h, Some(b_card.center()), &[out]);
    step_until(&mut h, "the export to load into B", |a| {
        a.state().project().slot_error(Slot::Target).is_none() && idle(a)
    });
    assert_eq!(
        h.state()
            .state()
            .project()
            .slot(Slot::Target)
            .unwrap()
            .clip
            .frame_count(),
        result.frame_count()
    );
}

/// Snapshots of the demo scene and of each panel: no solve timings in them (the solver
/// line and status bar are masked), playback paused at frame 30.
#[test]
fn snapshots_of_the_demo_scene_and_panels() {
    let mut h = demo("dog-march");
    solve(&mut h, "Run");
    frame_the_scene_at_one_second(&mut h);
    // The solve's timings are on the solver tab, hidden while eigenmotion is in front.
    for tab in ["Correspondence", "Constraints", "Eigenmotion"] {
        h.get_by_label(tab).click();
        h.step();
        h.step();
        assert!(
            h.state().ui_state().layout().is_active(match tab {
                "Correspondence" => motion_app::state::layout::Tab::Correspondence,
                "Constraints" => motion_app::state::layout::Tab::Constraints,
                _ => motion_app::state::layout::Tab::Eigenmotion,
            }),
            "the {tab} tab is in front"
        );
        snapshot_without_timings(&mut h, &format!("demo_{}", tab.to_lowercase()));
    }
    let mut view = h.state().state().project().view().clone();
    view.show_examples = true;
    h.state_mut().apply(Command::SetView(view));
    h.state_mut().apply(Command::FrameAll);
    h.step();
    h.step();
    snapshot_without_timings(&mut h, "demo_with_examples");
}

fn mocap(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/mocap")
        .join(rel);
    if p.is_file() {
        Some(p)
    } else {
        common::missing(
            &format!("the shared clip {}", p.display()),
            "check out the project beside its shared/ folder",
        );
        None
    }
}

/// The Khronos Fox: a skinned mesh with three animations. It lands in B with a chooser,
/// the viewport skins its mesh, and choosing another animation reloads the slot.
#[test]
fn a_gltf_with_several_animations_offers_a_chooser_and_draws_its_skinned_mesh() {
    let Some(fox) = mocap("quadruped/fox.glb") else {
        return;
    };
    let mut h = demo("dog-march");
    let b_card = h.state().ui_state().slot_rect(Slot::Target).unwrap();
    drop_files(&mut h, Some(b_card.center()), &[fox]);
    step_until(&mut h, "the Fox to load", |a| {
        a.state()
            .project()
            .slot(Slot::Target)
            .is_some_and(|l| l.clip.mesh.is_some())
            && idle(a)
    });
    let animations = h
        .state()
        .state()
        .project()
        .slot(Slot::Target)
        .unwrap()
        .animations
        .clone();
    assert!(animations.len() >= 3, "{animations:?}");
    h.get_by_label("Animation");
    h.step();
    let (lit, _) = h.state().ui_state().viewport().vertex_counts;
    let mesh_triangles: usize = h
        .state()
        .state()
        .project()
        .slot(Slot::Target)
        .unwrap()
        .clip
        .mesh
        .as_ref()
        .unwrap()
        .primitives
        .iter()
        .map(|p| p.indices.len())
        .sum();
    assert!(
        lit >= mesh_triangles,
        "the Fox's mesh is drawn: {lit} vertices, {mesh_triangles} indices"
    );
    if let Ok(dir) = std::env::var("MA_DEBUG_RENDER_DIR") {
        h.render()
            .unwrap()
            .save(Path::new(&dir).join("fox.png"))
            .unwrap();
    }
    // Choosing another animation reloads the slot with it.
    // The Fox is modelled in centimetres though glTF means metres: the slot says so,
    // and the units override fixes it.
    assert!(h.query_all_by_label_contains("implausible").count() == 1);
    let other = animations[1].clone();
    let mut source = h
        .state()
        .state()
        .project()
        .slot(Slot::Target)
        .unwrap()
        .source
        .clone();
    source.animation = Some(other.clone());
    source.metres_per_unit = Some(0.01);
    h.state_mut()
        .apply(Command::SetSlotSource(Slot::Target, source));
    step_until(&mut h, "the reload", idle);
    let l = h.state().state().project().slot(Slot::Target).unwrap();
    assert_eq!(l.source.animation.as_deref(), Some(other.as_str()));
    assert!(l.clip.name.contains(&other), "{}", l.clip.name);
    assert!((0.2..2.0).contains(&l.body_scale_m), "{}", l.body_scale_m);
    h.step();
    h.step();
    if let Ok(dir) = std::env::var("MA_DEBUG_RENDER_DIR") {
        h.render()
            .unwrap()
            .save(Path::new(&dir).join("fox_units.png"))
            .unwrap();
    }
}

/// A take whose motion changes (CMU 131_01: a start, a walk, a stop) offers its parts
/// on the slot card (a Part chooser); choosing the walk reloads the slot with that part only, the
/// chooser still offering the whole take, and the session keeps the choice.
#[test]
fn a_take_with_several_parts_offers_them_and_reads_the_one_chosen() {
    let Some(take) = mocap("human/cmu_131_01_mj_style_start_walk_stop.bvh") else {
        return;
    };
    let mut h = demo("dog-march");
    let card = h.state().ui_state().slot_rect(Slot::SourceNew).unwrap();
    drop_files(&mut h, Some(card.center()), &[take]);
    step_until(&mut h, "the take to load", |a| {
        a.state()
            .project()
            .slot(Slot::SourceNew)
            .is_some_and(|l| l.clip.name.contains("131"))
            && idle(a)
    });
    let l = h.state().state().project().slot(Slot::SourceNew).unwrap();
    let whole_secs = l.clip.duration_secs();
    let parts = l.take_segments.clone();
    assert!(parts.len() >= 2, "{parts:?}");
    // The walk: the part that travels fastest.
    let walk = parts
        .iter()
        .max_by(|a, b| a.speed_h_per_sec.total_cmp(&b.speed_h_per_sec))
        .unwrap()
        .clone();
    // The card offers the parts: open its chooser and click the walk.
    h.get_by_label("Part").scroll_to_me();
    for _ in 0..30 {
        h.step(); // the scroll is animated
    }
    h.get_by_label("Part").click();
    h.step();
    h.step();
    h.get_by_role_and_label(eframe::egui::accesskit::Role::Button, &walk.describe())
        .click();
    h.step();
    step_until(&mut h, "the part to load", |a| {
        a.state()
            .project()
            .slot(Slot::SourceNew)
            .is_some_and(|l| l.source.range_secs.is_some())
            && idle(a)
    });
    let l = h.state().state().project().slot(Slot::SourceNew).unwrap();
    assert_eq!(l.source.range_secs, Some((walk.start_secs, walk.end_secs)));
    let secs = l.clip.duration_secs();
    assert!(
        (secs - (walk.end_secs - walk.start_secs)).abs() < 0.1 && secs < whole_secs - 1.0,
        "{secs:.2} s read of a {whole_secs:.2} s take for {walk:?}"
    );
    assert_eq!(
        l.take_segments.len(),
        parts.len(),
        "the whole take's parts stay on offer"
    );
    let saved = h.state().state().project().session().clone();
    assert_eq!(
        saved.slots[1].as_ref().and_then(|s| s.range_secs),
        Some((walk.start_secs, walk.end_secs))
    );
}

/// The body-part map on the Correspondence tab: one click swaps a limb pair's sides (B's
/// right hind leg then follows A's left leg, and its markers are paired with that
/// leg's), the map says it was given by hand, and Undo brings the automatic map back.
/// The document sets some chain of the part map by hand.
fn has_part_map(app: &App) -> bool {
    !app.state()
        .project()
        .document()
        .settings
        .correspondence
        .part_map
        .is_empty()
}

/// The solved swing of the first joint of B's chain `chain`: per frame of B', its body
/// DOF that moves most over the clip. With `like`, that joint's DOF index from another
/// solve is kept, so two solves compare on the same channel.
fn chain_swing(app: &App, chain: &str, like: Option<usize>) -> (usize, Vec<f64>) {
    use motion_engine::character::DofKind;
    let solve = app.state().solve();
    let p = solve.prepared().unwrap();
    let row = p.part_map().iter().find(|r| r.target == chain).unwrap();
    let first = row.target_joints.split(" … ").next().unwrap();
    let joint = p.target().skeleton.find(first).unwrap();
    let motion = solve.solution().unwrap().motion(&p.problem().eigenmotion);
    let spread = |d: usize| {
        let r = motion.row(d);
        let mean = r.mean();
        r.iter().map(|v| (v - mean).powi(2)).sum::<f64>()
    };
    let d = like.unwrap_or_else(|| {
        (0..motion.nrows())
            .filter(
                |&d| matches!(p.target().dofs[d], DofKind::Rotation { joint: j, .. } if j == joint),
            )
            .max_by(|&a, &b| spread(a).total_cmp(&spread(b)))
            .unwrap()
    });
    (d, motion.row(d).iter().copied().collect())
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        ab += (x - ma) * (y - mb);
        aa += (x - ma).powi(2);
        bb += (y - mb).powi(2);
    }
    ab / (aa * bb).sqrt().max(1e-12)
}

#[test]
fn swapping_a_pairs_sides_in_the_part_map_rewrites_the_marker_pairs() {
    let mut h = demo("dog-march");
    solve(&mut h, "Run");
    let (right_dof, right_before) = chain_swing(h.state(), "limb0.R", None);
    let (left_dof, left_before) = chain_swing(h.state(), "limb0.L", None);
    assert!(
        correlation(&right_before, &left_before) < 0.0,
        "the two sides swing out of phase before the swap"
    );
    let source_of = |h: &Harness<'static, App>, id: &str| {
        let p = h.state().state().solve().prepared().unwrap();
        p.part_map()
            .iter()
            .find(|r| r.target == id)
            .and_then(|r| r.source.clone())
    };
    let pairs = |h: &Harness<'static, App>| {
        let p = h.state().state().solve().prepared().unwrap();
        p.correspondence()
            .matches
            .iter()
            .map(|m| {
                (
                    p.target().markers.markers[m.target_marker].name.clone(),
                    p.source().markers.markers[m.source_marker].name.clone(),
                )
            })
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let (right, left) = (source_of(&h, "limb0.R"), source_of(&h, "limb0.L"));
    assert!(
        right.is_some() && left.is_some() && right != left,
        "{right:?} {left:?}"
    );
    let before = pairs(&h);
    // The map heads the Correspondence tab; scroll to the button as a user would.
    h.get_by_label("Swap sides of limb0").scroll_to_me();
    for _ in 0..30 {
        h.step(); // the scroll is animated
    }
    h.get_by_label("Swap sides of limb0").click();
    h.step();
    step_until(&mut h, "the re-analysis and the live re-solve", |a| {
        live_resolved(a) && has_part_map(a)
    });
    assert_eq!(source_of(&h, "limb0.R"), left);
    assert_eq!(source_of(&h, "limb0.L"), right);
    let p = h.state().state().solve().prepared().unwrap();
    assert!(p
        .part_map()
        .iter()
        .any(|r| r.target == "limb0.R" && r.manual));
    let after = pairs(&h);
    let changed = before
        .iter()
        .filter(|(t, s)| after.get(*t) != Some(*s))
        .count();
    assert!(changed > 0, "the marker pairs are rewritten");
    // The viewport colours B's limb as the limb of A it now follows.
    let coloured_as = |h: &Harness<'static, App>, chain: &str| {
        use motion_engine::correspondence::structure::Chain;
        let solve = h.state().state().solve();
        let p = solve.prepared().unwrap();
        let row = p.part_map().iter().find(|r| r.target == chain).unwrap();
        let joint = p
            .target()
            .skeleton
            .find(row.target_joints.split(" … ").next().unwrap())
            .unwrap();
        solve.eigen().unwrap().body_parts.target[joint].map(Chain::of)
    };
    assert_eq!(
        coloured_as(&h, "limb0.R"),
        left.as_deref()
            .and_then(motion_engine::correspondence::structure::Chain::parse)
    );
    // B''s limbs are swapped too: after the live re-solve, each side of the front legs
    // swings as the other side swung before.
    let (_, right_after) = chain_swing(h.state(), "limb0.R", Some(right_dof));
    let (_, left_after) = chain_swing(h.state(), "limb0.L", Some(left_dof));
    let (rr, rl) = (
        correlation(&right_after, &right_before),
        correlation(&right_after, &left_before),
    );
    let (ll, lr) = (
        correlation(&left_after, &left_before),
        correlation(&left_after, &right_before),
    );
    assert!(
        rr < 0.0 && ll < 0.0 && rl > 0.5 && lr > 0.5,
        "after the swap R~R {rr:.2} R~L {rl:.2}, L~L {ll:.2} L~R {lr:.2}"
    );
    assert!(h.state().state().solve().last_solve().unwrap().warm_started);
    // The map saves as the CLI's --part-map JSON, and loads back (after the undo below).
    let dir = tempfile::tempdir().unwrap();
    let parts = dir.path().join("parts.json");
    h.state_mut().apply(Command::SavePartMap(parts.clone()));
    let saved: Vec<motion_engine::correspondence::parts::PartOverride> =
        serde_json::from_str(&std::fs::read_to_string(&parts).unwrap()).unwrap();
    assert_eq!(saved.len(), 2, "{saved:?}");
    assert!(saved
        .iter()
        .any(|o| o.target == "limb0.R" && o.source == left));
    h.state_mut().apply(Command::Undo);
    step_until(&mut h, "the undo's re-analysis and live re-solve", |a| {
        live_resolved(a) && !has_part_map(a)
    });
    assert_eq!(source_of(&h, "limb0.R"), right);
    assert_eq!(pairs(&h), before);
    h.state_mut().apply(Command::LoadPartMap(parts));
    step_until(&mut h, "the loaded map's re-analysis", |a| {
        idle(a) && has_part_map(a)
    });
    assert_eq!(source_of(&h, "limb0.R"), left);
    assert_eq!(pairs(&h), after);
}

/// A chain's "follows" chooser in the part map: the dog's tail, which the automatic map
/// leaves unmatched, is set to follow the human's spine with two clicks (the chooser,
/// then the chain); its markers are then matched, and Undo unmatches them. Then two
/// limbs are exchanged with one choice.
#[test]
fn the_follows_chooser_assigns_the_unmatched_tail_and_exchanges_two_limbs() {
    use eframe::egui::accesskit::Role;
    let mut h = demo("dog-march");
    let tail_matches = |h: &Harness<'static, App>| {
        let p = h.state().state().solve().prepared().unwrap();
        p.correspondence()
            .matches
            .iter()
            .filter(|m| {
                p.target().markers.markers[m.target_marker]
                    .name
                    .starts_with("Tail")
            })
            .count()
    };
    let follows = |h: &Harness<'static, App>| {
        let p = h.state().state().solve().prepared().unwrap();
        let row = p
            .part_map()
            .iter()
            .find(|r| r.target == "appendage0")
            .unwrap();
        row.source.clone()
    };
    assert_eq!(
        follows(&h),
        None,
        "the automatic map leaves the tail unmatched"
    );
    assert_eq!(tail_matches(&h), 0);
    // The map heads the Correspondence tab; the tail's chooser is the last of its rows.
    let choosers = h
        .get_all_by_role_and_label(Role::ComboBox, "follows")
        .count();
    let map = h
        .state()
        .state()
        .solve()
        .prepared()
        .unwrap()
        .part_map()
        .len();
    assert_eq!(choosers, map, "one chooser per chain");
    h.get_all_by_role_and_label(Role::ComboBox, "follows")
        .last()
        .unwrap()
        .click();
    h.step();
    h.step();
    h.get_by_role_and_label(Role::Button, "spine").click();
    h.step();
    step_until(&mut h, "the re-analysis", |a| idle(a) && has_part_map(a));
    assert_eq!(follows(&h).as_deref(), Some("spine"));
    assert!(
        tail_matches(&h) > 0,
        "the tail's markers follow the spine's"
    );
    h.state_mut().apply(Command::Undo);
    step_until(&mut h, "the undo's re-analysis", |a| {
        idle(a) && !has_part_map(a)
    });
    assert_eq!(follows(&h), None);
    assert_eq!(tail_matches(&h), 0);
    // Two limbs exchanged in one click: the dog's right hind leg takes what its right
    // front leg followed, and the front leg what the hind leg followed.
    let source_of = |h: &Harness<'static, App>, id: &str| {
        let p = h.state().state().solve().prepared().unwrap();
        p.part_map()
            .iter()
            .find(|r| r.target == id)
            .unwrap()
            .source
            .clone()
    };
    let (hind, front) = (source_of(&h, "limb0.R"), source_of(&h, "limb1.R"));
    assert!(hind.is_some() && front.is_some() && hind != front);
    // The rows run spine, limb0.R, …: the second chooser is the hind leg's.
    h.get_all_by_role_and_label(Role::ComboBox, "follows")
        .nth(1)
        .unwrap()
        .click();
    h.step();
    h.step();
    let item = format!("{}, swapped with limb1.R", front.as_deref().unwrap());
    h.get_by_role_and_label(Role::Button, &item).click();
    h.step();
    step_until(&mut h, "the swap's re-analysis", |a| {
        idle(a) && has_part_map(a)
    });
    assert_eq!(source_of(&h, "limb0.R"), front);
    assert_eq!(source_of(&h, "limb1.R"), hind);
    // And "nothing of A" unassigns: the left front leg (the fifth row, scrolled into
    // view: the overrides' "Automatic" buttons made the map taller).
    h.get_all_by_role_and_label(Role::ComboBox, "follows")
        .nth(4)
        .unwrap()
        .scroll_to_me();
    for _ in 0..30 {
        h.step(); // the scroll is animated
    }
    h.get_all_by_role_and_label(Role::ComboBox, "follows")
        .nth(4)
        .unwrap()
        .click();
    h.step();
    h.step();
    // The popup scrolls: its last item is below its fold.
    h.get_by_role_and_label(Role::Button, "nothing of A")
        .scroll_to_me();
    for _ in 0..30 {
        h.step();
    }
    h.get_by_role_and_label(Role::Button, "nothing of A")
        .click();
    h.step();
    step_until(&mut h, "the unassign's re-analysis", |a| {
        idle(a) && source_of_app(a, "limb1.L").is_none()
    });
}

fn source_of_app(app: &App, id: &str) -> Option<String> {
    let p = app.state().solve().prepared()?;
    p.part_map().iter().find(|r| r.target == id)?.source.clone()
}

/// Under the timeline: B''s feet, body speed and worst joint beside B's, and a mark
/// where a measure is off. A head keyed 120° off its pose turns faster than the dog's
/// own head ever does; its mark, clicked, goes to the frame where it turns most.
#[test]
fn a_joint_turning_too_fast_is_marked_under_the_timeline_and_the_mark_seeks_to_it() {
    let mut h = demo("dog-march");
    solve(&mut h, "Run");
    {
        let app = h.state();
        let curves = &app.state().solve().last_solve().unwrap().curves;
        let p = app.state().solve().prepared().unwrap();
        assert_eq!(curves.feet.len(), p.locomotion().feet.len());
        assert!(curves.feet.iter().all(|f| f.contact.iter().any(|&c| c)));
        assert!(curves.worst_joint.is_some());
    }
    let head = key_the_head_at_frame_20(&mut h);
    h.state_mut().apply(Command::edit("rotate Head", |d| {
        d.constraints[0].joints.get_mut("Head").unwrap()[0] += 120.0;
    }));
    step_until(&mut h, "the live re-solve", live_resolved);
    let (mark, fps) = {
        let app = h.state();
        let curves = &app.state().solve().last_solve().unwrap().curves;
        let mark = curves
            .marks
            .iter()
            .find(|m| m.kind == motion_engine::curves::MarkKind::FastTurn && m.joint == head)
            .unwrap_or_else(|| panic!("the head is marked: {:#?}", curves.marks))
            .clone();
        (mark, curves.fps)
    };
    h.state_mut().apply(Command::Seek(0.0));
    h.step();
    assert_eq!(h.state().state().current_frame(), 0);
    // A click on the lane of fast turns, at the head's worst frame: the timeline goes
    // to the worst frame of the most severe fast turn there.
    let lane = h
        .get_by_label_contains("Marks: joints turning too fast")
        .rect();
    let last_frame = (h.state().state().duration_secs() * fps).round();
    let (left, width) = (lane.left() + 6.0, lane.width() - 12.0);
    let x = left + ((mark.worst_frame as f64 + 0.5) / last_frame) as f32 * width;
    let at = eframe::egui::pos2(x, lane.center().y);
    let expected = {
        let app = h.state();
        let curves = &app.state().solve().last_solve().unwrap().curves;
        let worst = curves
            .worst_at(mark.worst_frame, usize::MAX)
            .into_iter()
            .find(|m| m.kind == motion_engine::curves::MarkKind::FastTurn)
            .unwrap()
            .worst_frame;
        worst
    };
    h.hover_at(at);
    h.step();
    for pressed in [true, false] {
        h.event(eframe::egui::Event::PointerButton {
            pos: at,
            button: eframe::egui::PointerButton::Primary,
            pressed,
            modifiers: Default::default(),
        });
        h.step();
    }
    let frame = h.state().state().current_frame();
    assert_eq!(frame, expected, "the click went to frame {frame}");
}

/// dog-sneaky on the iterative solver, with its stiff pose constraint: a solve of many
/// seconds (the direct one converges dog-march in a fifth of a second, even with the
/// reference regulariser, which is faster than a test can press Stop or Cancel).
fn slow_solving_demo() -> Harness<'static, App> {
    let mut h = demo("dog-sneaky");
    h.state_mut().apply(Command::edit("linear solver", |d| {
        d.settings.transfer.linear_solver = motion_engine::transfer::LinearSolver::Iterative
    }));
    step_until(&mut h, "the re-analysis", idle);
    h
}

/// Stop cancels a running solve within an iteration and keeps the last iterate.
#[test]
fn stop_cancels_a_running_solve() {
    let mut h = slow_solving_demo();
    h.get_by_label("Run").click();
    h.step();
    step_until(&mut h, "a few iterates", |a| {
        a.state().solve().objective_history().len() >= 3
    });
    let pressed = Instant::now();
    h.get_by_label("Stop").click();
    h.step();
    step_until(&mut h, "the solve to stop", |a| {
        a.state().solve().last_solve().is_some() && idle(a)
    });
    let s = h.state().state().solve().last_solve().cloned().unwrap();
    assert_eq!(s.stop_reason(), StopReason::Cancelled);
    assert!(
        pressed.elapsed() < Duration::from_secs(2),
        "stopped in {:?}",
        pressed.elapsed()
    );
    assert!(
        h.state().state().solve().result_clip().is_some(),
        "the last iterate is kept"
    );
}

/// The spider has no example motion: the transfer runs on its manual pairs alone.
#[test]
fn a_target_without_example_motion_solves_on_manual_pairs_alone() {
    let mut h = demo("spider-walk");
    assert!(!h.state().state().project().document().target_has_example);
    let pairs = h.state().state().project().document().pairs.len();
    assert!(pairs >= 8, "{pairs}");
    let matches = &h
        .state()
        .state()
        .solve()
        .prepared()
        .unwrap()
        .correspondence()
        .matches;
    assert_eq!(matches.len(), pairs);
    assert!(matches.iter().all(|m| m.manual));
    solve(&mut h, "Run");
    let s = h.state().state().solve().last_solve().cloned().unwrap();
    assert!(s.final_objective() < s.initial_objective(), "{s:?}");
    // Its legs are coloured by body part although it has no example motion (the
    // parts come from its standing pose).
    let target_parts = h
        .state()
        .state()
        .solve()
        .eigen()
        .map(|e| e.body_parts.target.iter().filter(|p| p.is_some()).count());
    assert!(target_parts.unwrap_or(0) > 8, "{target_parts:?}");
    frame_the_scene_at_one_second(&mut h);
    snapshot_without_timings(&mut h, "demo_spider");
    // Unticking "B has an example motion" is undoable like any edit (the box is on
    // B's card, below the fold of the clips panel: scroll to it as a user would).
    h.get_by_label("B has an example motion").scroll_to_me();
    for _ in 0..30 {
        h.step(); // the scroll is animated
    }
    h.get_by_label("B has an example motion").click();
    h.step();
    assert!(h.state().state().project().document().target_has_example);
    h.state_mut().apply(Command::Undo);
    assert!(!h.state().state().project().document().target_has_example);
}

/// Save session, change things, open it again: the document and camera come back.
#[test]
fn a_saved_session_opens_to_the_same_work() {
    let mut h = demo("dog-march");
    h.state_mut().apply(Command::edit("pairs", |d| {
        d.pairs.push(motion_engine::correspondence::ManualPair {
            target: "Head.end".into(),
            source: "Head.end".into(),
            sign: Some(-1.0),
            gain: Some(0.7),
        })
    }));
    let mut camera = *h.state().state().project().camera();
    camera.yaw = 2.0;
    h.state_mut().apply(Command::SetCamera(camera));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("work.session.json");
    h.state_mut()
        .apply(Command::SavePairs(dir.path().join("pairs.json")));
    h.state_mut().apply(Command::SaveSession(path.clone()));
    assert_eq!(
        h.state().state().recent().files.first(),
        Some(&path),
        "File > Open Recent offers the saved session first"
    );
    let saved = h.state().state().project().session().clone();
    h.state_mut()
        .apply(Command::edit("clear", |d| d.pairs.clear()));
    h.state_mut().apply(Command::OpenSession(path));
    step_until(&mut h, "the session's clips", |a| {
        a.state().project().slots_full() && a.state().solve().prepared().is_some() && idle(a)
    });
    assert_eq!(*h.state().state().project().document(), saved.document);
    assert_eq!(
        *h.state().state().project().camera(),
        saved.camera,
        "the session's camera, not a re-frame"
    );
    let pairs: Vec<motion_engine::correspondence::ManualPair> =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("pairs.json")).unwrap())
            .unwrap();
    assert_eq!(
        pairs, saved.document.pairs,
        "pairs.json in the CLI's format"
    );
    // A session file dropped on the window opens it.
    h.state_mut()
        .apply(Command::edit("clear", |d| d.pairs.clear()));
    drop_files(&mut h, None, &[dir.path().join("work.session.json")]);
    step_until(&mut h, "the dropped session's clips", |a| {
        a.state().project().slots_full() && a.state().solve().prepared().is_some() && idle(a)
    });
    assert_eq!(*h.state().state().project().document(), saved.document);
}

/// The 3D viewport is the main area at 1400 × 900 (issue 12: at least 60 % of the
/// width); the panels dock around it, and their arrangement comes back with a session.
#[test]
fn the_viewport_is_the_main_area_and_the_panel_layout_is_saved_with_the_session() {
    let mut h = demo("dog-march");
    h.step();
    let rect = h
        .state()
        .ui_state()
        .viewport()
        .rect
        .expect("the viewport is laid out");
    let width_share = rect.width() / 1400.0;
    let area_share = rect.area() / (1400.0 * 900.0);
    eprintln!("viewport {rect:?}: {width_share:.3} of the width, {area_share:.3} of the area");
    assert!(width_share >= 0.6, "{width_share}");
    assert!(area_share >= 0.45, "{area_share}");
    assert_named(&h);
    for tab in [
        "Clips",
        "Solver",
        "Correspondence",
        "Constraints",
        "Eigenmotion",
    ] {
        h.get_by_label(tab);
    }
    // Stack the solver with the clips, save, reset the layout, reopen: it comes back.
    let mut moved = motion_app::state::layout::PanelLayout(egui_dock::DockState::new(vec![
        motion_app::state::layout::Tab::Viewport,
    ]));
    moved.0.main_surface_mut().split_left(
        egui_dock::NodeIndex::root(),
        0.7,
        vec![
            motion_app::state::layout::Tab::Solver,
            motion_app::state::layout::Tab::Clips,
        ],
    );
    let moved = moved.repaired();
    h.state_mut()
        .apply(Command::SetLayout(Box::new(moved.clone())));
    h.step();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("layout.session.json");
    h.state_mut().apply(Command::SaveSession(path.clone()));
    h.state_mut().apply(Command::SetLayout(Box::default()));
    h.state_mut().apply(Command::OpenSession(path));
    step_until(&mut h, "the session's clips", |a| {
        a.state().project().slots_full() && a.state().solve().prepared().is_some() && idle(a)
    });
    let tabs = |l: &motion_app::state::layout::PanelLayout| {
        l.0.iter_all_tabs()
            .map(|(p, t)| (p.node.0, *t))
            .collect::<Vec<_>>()
    };
    assert_eq!(tabs(h.state().ui_state().layout()), tabs(&moved));
}

/// A first run (a clean state directory, no demo asked for): no restore dialog, an
/// empty viewport that says how to begin, and a demo one click away.
#[test]
fn a_clean_state_directory_opens_to_the_first_run_hint_and_no_restore_dialog() {
    let state = tempfile::tempdir().unwrap();
    let mut h = harness(AppOptions {
        autosave: Some(motion_app::state::session::Autosave::new_in(state.path())),
        ..AppOptions::default()
    });
    h.step();
    h.step();
    assert!(h.state().state().recovery().is_none());
    assert!(h
        .query_by_label_contains("Restore the autosaved session")
        .is_none());
    h.get_by_label_contains("Drag three clips into the window");
    assert_named(&h);
    // The four terms of the analogy, each said in one line.
    for line in [
        "A: the source character doing an example motion",
        "A': the source character doing the new motion",
        "B: the target character (with its own example motion)",
        "B': the result: B doing what A' does",
    ] {
        h.get_by_label(line);
    }
    h.get_by_label("Open demo dog-march").click();
    h.step();
    step_until(&mut h, "the demo", |a| {
        a.state().solve().prepared().is_some() && idle(a)
    });
    assert!(h
        .query_by_label_contains("Drag three clips into the window")
        .is_none());
}

/// Correspondence lines: none until a marker is pointed at, then only that marker's
/// matches; all of them when asked for.
#[test]
fn a_hover_shows_only_the_hovered_markers_pair_lines() {
    let mut h = demo("dog-march");
    h.step();
    assert_eq!(
        h.state().ui_state().viewport().pair_lines,
        0,
        "no lines at rest"
    );
    let (pick, pos) = {
        let app = h.state();
        let matches = &app
            .state()
            .solve()
            .prepared()
            .unwrap()
            .correspondence()
            .matches;
        let target_marker = matches[matches.len() / 2].target_marker;
        let rect = app.ui_state().viewport().rect.unwrap();
        let p = app
            .ui_state()
            .viewport()
            .pickables
            .iter()
            .find(|p| {
                p.pick.figure == Figure::Result && p.pick.kind == PickKind::Marker(target_marker)
            })
            .unwrap();
        let size = glam::Vec2::new(rect.width(), rect.height());
        let (screen, _) = app
            .state()
            .project()
            .camera()
            .project(p.position, size)
            .unwrap();
        (
            p.pick,
            rect.left_top() + eframe::egui::vec2(screen.x, screen.y),
        )
    };
    h.hover_at(pos);
    h.step();
    h.step();
    let app = h.state();
    let hovered = app
        .ui_state()
        .viewport()
        .hovered
        .expect("the pointer is over a marker");
    let PickKind::Marker(m) = hovered.kind else {
        panic!("{hovered:?} is not a marker");
    };
    assert_eq!(hovered.figure, pick.figure);
    let matches = &app
        .state()
        .solve()
        .prepared()
        .unwrap()
        .correspondence()
        .matches;
    let own = matches.iter().filter(|x| x.target_marker == m).count();
    assert!(own >= 1);
    assert_eq!(app.ui_state().viewport().pair_lines, own);
    assert!(own < matches.len());
    let mut view = h.state().state().project().view().clone();
    view.all_pair_lines = true;
    h.state_mut().apply(Command::SetView(view));
    h.step();
    let app = h.state();
    assert_eq!(
        app.ui_state().viewport().pair_lines,
        app.state()
            .solve()
            .prepared()
            .unwrap()
            .correspondence()
            .matches
            .len()
    );
}

/// The rotation gizmo: a drag around a ring of the selected joint of B' turns that
/// channel by the swept angle, keyed as a pose constraint at the current frame, and
/// the re-solve holds it.
#[test]
fn a_gizmo_drag_turns_the_joint_by_the_dragged_angle_and_the_re_solve_holds_it() {
    use eframe::egui::{Event, PointerButton, Pos2};
    let mut h = demo("dog-march");
    solve(&mut h, "Run");
    let head = select_the_head_at_frame_20(&mut h);
    h.step();
    let g = h
        .state()
        .ui_state()
        .viewport()
        .gizmo
        .clone()
        .expect("the gizmo is drawn for the selected joint");
    assert_eq!(g.joint, head);
    // The point of a ring farthest from the other rings.
    let (channel, start) = g
        .rings
        .iter()
        .flat_map(|r| r.points.iter().map(move |p| (r.channel, *p)))
        .max_by(|a, b| {
            let clear = |(c, p): &(usize, Pos2)| {
                g.rings
                    .iter()
                    .filter(|r| r.channel != *c)
                    .flat_map(|r| r.points.iter())
                    .map(|q| q.distance(*p))
                    .fold(f32::MAX, f32::min)
            };
            clear(a).total_cmp(&clear(b))
        })
        .unwrap();
    assert_eq!(g.ring_at(start).unwrap().channel, channel);
    let facing = g
        .rings
        .iter()
        .find(|r| r.channel == channel)
        .unwrap()
        .facing;
    let baseline = {
        let app = h.state();
        let p = app.state().solve().prepared().unwrap();
        let q: Vec<f64> = app
            .state()
            .solve()
            .solution()
            .unwrap()
            .pose(&p.problem().eigenmotion, 20)
            .iter()
            .copied()
            .collect();
        from_body_dofs(p.target(), &q, 20, 1.0, false).joints["Head"].clone()
    };
    // Sweep 30° counter-clockwise around the joint on the screen.
    let swept_deg = 30.0f32;
    let at = |deg: f32| {
        let (s, c) = deg.to_radians().sin_cos();
        let d = start - g.centre;
        g.centre + eframe::egui::vec2(d.x * c + d.y * s, -d.x * s + d.y * c)
    };
    h.event(Event::PointerMoved(start));
    h.step();
    h.event(Event::PointerButton {
        pos: start,
        button: PointerButton::Primary,
        pressed: true,
        modifiers: Default::default(),
    });
    h.step();
    let head_of = |h: &Harness<'static, App>| {
        h.state().state().solve().result_clip().unwrap().poses[20].rotations[head]
    };
    let before_drag = head_of(&h);
    for k in 1..=15 {
        h.event(Event::PointerMoved(at(swept_deg * k as f32 / 15.0)));
        h.step();
    }
    // B' follows before the mouse is released: with the button still held, the live
    // re-solve of the drag so far reaches the viewport, and the edit in progress stays.
    step_until(&mut h, "B' to move while the button is held", |a| {
        let clip = a.state().solve().result_clip().unwrap();
        clip.poses[20].rotations[head]
            .angle_between(before_drag)
            .to_degrees()
            > 5.0
            && !a.state().is_solving()
    });
    assert!(
        h.state().ui_state().gizmo_dragging(),
        "the drag is still in progress"
    );
    assert_eq!(h.state().state().project().document().constraints.len(), 1);
    let end = at(swept_deg);
    h.event(Event::PointerButton {
        pos: end,
        button: PointerButton::Primary,
        pressed: false,
        modifiers: Default::default(),
    });
    h.step();
    let c = &h.state().state().project().document().constraints;
    assert_eq!(c.len(), 1, "the drag keyed one constraint");
    assert_eq!(c[0].frame, 20);
    let held = c[0].joints["Head"].clone();
    let turned = held[channel] - baseline[channel];
    let wanted = f64::from(swept_deg * facing);
    assert!(
        (turned - wanted).abs() < 0.5,
        "channel {channel} turned {turned:.2}°, the drag swept {wanted}°"
    );
    for k in (0..held.len()).filter(|&k| k != channel) {
        assert!(
            (held[k] - baseline[k]).abs() < 1e-9,
            "only the dragged channel turns"
        );
    }
    step_until(&mut h, "the live re-solve of the whole drag", live_resolved);
    let app = h.state();
    assert!(app.state().solve().last_solve().unwrap().warm_started);
    let p = app.state().solve().prepared().unwrap();
    let q: Vec<f64> = app
        .state()
        .solve()
        .solution()
        .unwrap()
        .pose(&p.problem().eigenmotion, 20)
        .iter()
        .copied()
        .collect();
    let got = &from_body_dofs(p.target(), &q, 20, 1.0, false).joints["Head"];
    assert!(
        (got[channel] - held[channel]).abs() < 3.0,
        "Head held at {held:?}, solved {got:?}"
    );
}

/// View and camera changes are commands like any other: an orbit in the viewport and a
/// View menu toggle reach the autosave, which is written a moment later.
#[test]
fn an_orbit_and_a_view_toggle_reach_the_autosave() {
    use eframe::egui::{Event, PointerButton};
    let state = tempfile::tempdir().unwrap();
    let autosave = motion_app::state::session::Autosave::new_in(state.path());
    let path = autosave.path();
    let mut h = harness(AppOptions {
        demo: Some("dog-march".into()),
        autosave: Some(autosave),
        ..AppOptions::default()
    });
    step_until(&mut h, "the demo to load and be analysed", |a| {
        a.state().solve().prepared().is_some() && idle(a)
    });
    h.step();
    let before = *h.state().state().project().camera();
    let rect = h.state().ui_state().viewport().rect.unwrap();
    // Orbit: a primary drag across the empty ground below the figures.
    let start = rect.center_bottom() - eframe::egui::vec2(0.0, 30.0);
    h.event(Event::PointerMoved(start));
    h.step();
    h.event(Event::PointerButton {
        pos: start,
        button: PointerButton::Primary,
        pressed: true,
        modifiers: Default::default(),
    });
    h.step();
    for k in 1..=10 {
        h.event(Event::PointerMoved(
            start + eframe::egui::vec2(12.0 * k as f32, 0.0),
        ));
        h.step();
    }
    h.event(Event::PointerButton {
        pos: start + eframe::egui::vec2(120.0, 0.0),
        button: PointerButton::Primary,
        pressed: false,
        modifiers: Default::default(),
    });
    h.step();
    let camera = *h.state().state().project().camera();
    assert!(
        (camera.yaw - before.yaw).abs() > 0.1,
        "the drag orbits the camera: yaw {} -> {}",
        before.yaw,
        camera.yaw
    );
    assert!(!h.state().state().project().view().show_bones);
    h.get_by_label("View").click();
    h.step();
    h.step(); // the menu opens
    h.get_by_label("Show bones").click();
    h.step();
    h.step();
    assert!(h.state().state().project().view().show_bones);
    step_until(&mut h, "the autosave to hold the camera and view", |_| {
        motion_app::state::session::Session::load(&path)
            .is_ok_and(|s| s.camera == camera && s.view.show_bones)
    });
}

/// The JSON chunk of a .glb file.
fn glb_json(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[0..4], b"glTF", "{}: a glb", path.display());
    let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&bytes[20..20 + len]).unwrap()
}

fn names_of(doc: &serde_json::Value, key: &str) -> Vec<String> {
    doc[key]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|v| v["name"].as_str().unwrap_or("").to_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// File → Export B' onto B's own file, from the app: the Fox, solved from the demo
/// human, comes back with its materials, textures, images and every animation, plus
/// B' under the default name; and an FBX dropped on A' loads like any clip.
#[test]
fn the_app_exports_onto_the_fox_and_takes_an_fbx() {
    let Some(fox) = mocap("quadruped/fox.glb") else {
        return;
    };
    let mut h = demo("dog-march");
    let b_card = h.state().ui_state().slot_rect(Slot::Target).unwrap();
    drop_files(&mut h, Some(b_card.center()), std::slice::from_ref(&fox));
    step_until(&mut h, "the Fox to load", |a| {
        a.state()
            .project()
            .slot(Slot::Target)
            .is_some_and(|l| l.clip.mesh.is_some())
            && idle(a)
    });
    assert!(
        h.state().state().export_settings().onto_b,
        "onto B's file is the default when B is a glTF file"
    );
    solve(&mut h, "Run");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox onto.glb");
    h.state_mut().apply(Command::Export(out.clone()));
    step_until(&mut h, "the export", |a| out.is_file() && idle(a));
    let (original, exported) = (glb_json(&fox), glb_json(&out));
    let (before, after) = (
        names_of(&original, "animations"),
        names_of(&exported, "animations"),
    );
    assert_eq!(after.len(), before.len() + 1, "{before:?} → {after:?}");
    for name in &before {
        assert!(after.contains(name), "{name} kept: {after:?}");
    }
    for key in ["materials", "textures", "images", "meshes", "skins"] {
        assert_eq!(
            original[key].as_array().map(Vec::len),
            exported[key].as_array().map(Vec::len),
            "{key} kept"
        );
    }
    let back = motion_engine::import::load_clip(&out, &Default::default()).unwrap();
    assert!(back.mesh.is_some(), "the export carries the Fox's mesh");

    let fbx = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus/ok_fbx_ascii_translation_and_rotation_keys.fbx");
    let a2_card = h.state().ui_state().slot_rect(Slot::SourceNew).unwrap();
    drop_files(&mut h, Some(a2_card.center()), std::slice::from_ref(&fbx));
    step_until(&mut h, "the FBX to load", |a| {
        let loaded =
            a.state().project().slot(Slot::SourceNew).is_some_and(
                |l| matches!(&l.source.origin, ClipOrigin::File { path } if *path == fbx),
            );
        (loaded || a.state().project().slot_error(Slot::SourceNew).is_some()) && idle(a)
    });
    assert_eq!(
        h.state().state().project().slot_error(Slot::SourceNew),
        None,
        "the FBX loads into A'"
    );
    let clip = &h
        .state()
        .state()
        .project()
        .slot(Slot::SourceNew)
        .unwrap()
        .clip;
    assert!(clip.frame_count() > 1 && clip.skeleton.len() >= 2);
}

/// Pixels of `rect` (points; the harness draws one pixel per point) in the colour of
/// the source (blue) and of the target (orange) characters' bodies and labels.
fn blue_and_orange_pixels(
    pixel: impl Fn(u32, u32) -> [u8; 4],
    (width, height): (u32, u32),
    rect: eframe::egui::Rect,
) -> (usize, usize) {
    let (mut blue, mut orange) = (0, 0);
    let x0 = rect.left().max(0.0) as u32;
    let y0 = rect.top().max(0.0) as u32;
    let x1 = (rect.right() as u32).min(width);
    let y1 = (rect.bottom() as u32).min(height);
    for y in y0..y1 {
        for x in x0..x1 {
            let [r, g, b, _] = pixel(x, y).map(i32::from);
            if b > 90 && b > r + 40 && b > g {
                blue += 1;
            }
            if r > 120 && r > b + 60 && r > g + 20 {
                orange += 1;
            }
        }
    }
    (blue, orange)
}

#[test]
fn the_split_view_shows_a_prime_and_b_prime_each_in_its_own_pane() {
    use motion_app::state::session::{PaneLayout, Session};
    let mut h = demo("dog-march");
    solve(&mut h, "Run");
    frame_the_scene_at_one_second(&mut h);
    h.step();
    let viewport = h.state().ui_state().viewport();
    assert_eq!(viewport.panes.len(), 1, "a single view to begin with");
    assert_eq!(
        viewport.panes[0].figures,
        [Figure::SourceNew, Figure::Result]
    );
    let rect = viewport.rect.unwrap();
    let single = h.render().expect("the single view renders");

    h.get_by_label("View").click();
    h.step();
    h.step(); // the menu opens
    h.get_by_label("Split view: A' and B' apart").click();
    h.step();
    h.key_press(eframe::egui::Key::Escape);
    h.step();
    h.step();
    h.step();
    assert_eq!(
        h.state().state().project().view().panes,
        PaneLayout::SideBySide
    );
    let viewport = h.state().ui_state().viewport();
    let panes = viewport.panes.clone();
    assert_eq!(panes.len(), 2, "A' and B' in two panes");
    assert_eq!(panes[0].figures, [Figure::SourceNew], "A' on the left");
    assert_eq!(panes[1].figures, [Figure::Result], "B' on the right");
    assert!((panes[0].rect.right() - panes[1].rect.left()).abs() < 1.0);
    assert!((panes[0].rect.width() - rect.width() / 2.0).abs() < 1.0);
    for p in &panes {
        assert!(
            p.vertex_counts.0 > 1000,
            "a body is drawn in {:?}",
            p.figures
        );
    }
    // Each pane is framed on its own character: its joints project inside the pane,
    // around its middle; the dog is seen from nearer (one camera, scaled to each).
    for p in &panes {
        let size = glam::Vec2::new(p.rect.width(), p.rect.height());
        let joints: Vec<glam::Vec2> = viewport
            .pickables
            .iter()
            .filter(|q| q.pick.figure == p.figures[0])
            .map(|q| p.camera.project(q.position, size).unwrap().0)
            .collect();
        assert!(!joints.is_empty());
        let mean = joints.iter().copied().sum::<glam::Vec2>() / joints.len() as f32;
        assert!(
            (mean.x - size.x / 2.0).abs() < 0.2 * size.x,
            "{:?} is off the middle of its pane: {mean} in {size}",
            p.figures
        );
        for j in &joints {
            assert!(j.x >= 0.0 && j.x <= size.x && j.y >= 0.0 && j.y <= size.y);
        }
    }
    assert!(
        panes[1].camera.distance < 0.8 * panes[0].camera.distance,
        "the dog's pane is seen from nearer: {} vs {}",
        panes[1].camera.distance,
        panes[0].camera.distance
    );
    assert_eq!(
        panes[0].camera.yaw, panes[1].camera.yaw,
        "the orbit is shared"
    );
    let split = h.render().expect("the split view renders");
    let pixel = |x, y| split.get_pixel(x, y).0;
    let dims = split.dimensions();
    let (left_blue, left_orange) = blue_and_orange_pixels(pixel, dims, panes[0].rect);
    let (right_blue, right_orange) = blue_and_orange_pixels(pixel, dims, panes[1].rect);
    assert!(
        left_blue > 1500 && left_orange < 100,
        "the left pane shows A' (blue): {left_blue} blue, {left_orange} orange pixels"
    );
    assert!(
        right_orange > 1500 && right_blue < 100,
        "the right pane shows B' (orange): {right_blue} blue, {right_orange} orange pixels"
    );
    let changed = (rect.top() as u32..rect.bottom() as u32)
        .flat_map(|y| (rect.left() as u32..rect.right() as u32).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let (a, b) = (single.get_pixel(x, y).0, split.get_pixel(x, y).0);
            a.iter().zip(b).any(|(p, q)| p.abs_diff(q) > 24)
        })
        .count();
    assert!(
        changed as f32 > 0.05 * rect.area(),
        "the split view differs from the single view: {changed} pixels changed"
    );
    snapshot_without_timings(&mut h, "demo_split_view");
    // The split is kept with the session.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("split.session.json");
    h.state_mut().apply(Command::SaveSession(path.clone()));
    h.step();
    step_until(&mut h, "the session to be saved", |_| path.exists());
    assert_eq!(
        Session::load(&path).unwrap().view.panes,
        PaneLayout::SideBySide
    );
}

fn batch_rows(app: &App) -> Vec<motion_app::state::batch::BatchRow> {
    app.state()
        .batch()
        .run()
        .map(|r| r.rows())
        .unwrap_or_default()
}

fn batch_done(app: &App) -> bool {
    !app.state().batch().is_running() && app.state().batch().run().is_some()
}

/// File → Batch… runs the demo's setup over two clips and a broken file: both B' are
/// written, the broken file is a failed row with its cause, a click on a header sorts
/// the table, and Open takes a row's clip as A'.
#[test]
fn file_batch_runs_the_setup_over_clips_sorts_its_table_and_opens_a_row() {
    use egui_kittest::kittest::NodeT as _;
    use motion_app::state::batch::RowStatus;
    let mut h = demo("dog-march");
    h.get_by_label("File").click();
    h.run();
    h.get_by_label("Batch…").click();
    h.run();
    assert!(h.state().state().batch().is_open(), "the window opens");
    let dir = tempfile::tempdir().unwrap();
    let clips = dir.path().join("clips");
    std::fs::create_dir_all(clips.join("more")).unwrap();
    std::fs::copy(asset("human_sneaky.bvh"), clips.join("sneaky.bvh")).unwrap();
    std::fs::copy(asset("human_walk.bvh"), clips.join("more/walk.bvh")).unwrap();
    std::fs::write(clips.join("broken.bvh"), b"HIERARCHY\nROOT oops {").unwrap();
    std::fs::write(clips.join("notes.txt"), b"not a clip").unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    // The file dialogs are the desktop's: the commands they send.
    h.state_mut().apply(Command::BatchAdd(vec![clips.clone()]));
    h.state_mut().apply(Command::BatchOutDir(out.clone()));
    h.step();
    assert_eq!(
        h.state().state().batch().clips().len(),
        3,
        "the folder's clips, searched recursively, and nothing else"
    );
    h.get_by_label("Run batch").click();
    h.step();
    step_until(&mut h, "the batch to finish", batch_done);
    let rows = batch_rows(h.state());
    assert_eq!(rows.len(), 3);
    let mut written: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    written.sort();
    assert_eq!(written, ["sneaky__dog_walk.glb", "walk__dog_walk.glb"]);
    assert!(
        h.query_by_label_contains("2 B' file(s) of these names are in the folder already")
            .is_some(),
        "the window says what a second run would replace"
    );
    for r in &rows {
        let name = r.clip.file_name().unwrap().to_string_lossy().into_owned();
        if name == "broken.bvh" {
            let RowStatus::Failed(cause) = &r.status else {
                panic!("the broken file fails: {:?}", r.status);
            };
            assert!(
                cause.contains("broken.bvh"),
                "the cause names the file: {cause}"
            );
            assert!(r.output.is_none());
        } else {
            assert_eq!(r.status, RowStatus::Done, "{name}");
            let s = r.summary.as_ref().expect("a summary");
            assert!(s.converged && s.iterations > 0, "{name}: {s:?}");
            assert!(
                s.cadence_ratio.is_some() && s.speed_ratio.is_some(),
                "{name}"
            );
            assert!(r.output.as_ref().is_some_and(|o| o.is_file()));
        }
    }
    // Sorted by status, the failure comes first; clicked again, last.
    let failed_above_ok = |h: &Harness<'static, App>| {
        let failed = h.get_by_label("failed").rect().top();
        let others = h
            .query_all_by_label("ok")
            .chain(h.query_all_by_label("warnings"))
            .map(|n| n.rect().top())
            .collect::<Vec<_>>();
        assert_eq!(others.len(), 2);
        others.iter().all(|&y| failed < y)
    };
    h.get_by_label("Status").click();
    h.step();
    assert!(
        failed_above_ok(&h),
        "status ascending puts the failure first"
    );
    h.get_by_label_contains("Status").click();
    h.step();
    assert!(!failed_above_ok(&h), "again: reversed");
    // Open the top row that has a result: it becomes A'.
    fn top_open<'h>(h: &'h Harness<'static, App>) -> egui_kittest::Node<'h> {
        h.query_all_by_label("Open")
            .filter(|n| !n.accesskit_node().is_disabled())
            .min_by(|a, b| a.rect().top().total_cmp(&b.rect().top()))
            .expect("an Open button")
    }
    top_open(&h).scroll_to_me();
    h.run();
    top_open(&h).click();
    h.step();
    step_until(&mut h, "the clip to load as A'", |a| {
        idle(a)
            && a.state().project().slot(Slot::SourceNew).is_some_and(|l| {
                matches!(&l.source.origin, ClipOrigin::File { path } if path.starts_with(&clips))
            })
    });
    assert_named(&h);
}

/// Cancel in File → Batch… stops the job under way and starts no more: every row after
/// says cancelled, and the folder holds only complete B'.
#[test]
fn cancelling_a_batch_leaves_only_complete_outputs() {
    use motion_app::state::batch::RowStatus;
    let mut h = slow_solving_demo();
    let dir = tempfile::tempdir().unwrap();
    let clips: Vec<PathBuf> = ["human_sneaky.bvh", "human_walk.bvh", "human_march.bvh"]
        .iter()
        .map(|n| asset(n))
        .collect();
    h.state_mut().apply(Command::ShowBatch(true));
    h.state_mut().apply(Command::BatchAdd(clips));
    h.state_mut()
        .apply(Command::BatchOutDir(dir.path().to_path_buf()));
    h.run();
    h.get_by_label("Run batch").click();
    h.step();
    assert!(h.state().state().batch().is_running());
    h.get_by_label("Cancel").click();
    let pressed = Instant::now();
    h.step();
    step_until(&mut h, "the batch to stop", batch_done);
    assert!(
        pressed.elapsed() < Duration::from_secs(10),
        "stopped in {:?}",
        pressed.elapsed()
    );
    let rows = batch_rows(h.state());
    assert_eq!(rows.len(), 3, "a row for every clip");
    assert_eq!(
        rows[2].status,
        RowStatus::Cancelled,
        "none started after the cancel"
    );
    let listed: Vec<PathBuf> = rows.iter().filter_map(|r| r.output.clone()).collect();
    for entry in std::fs::read_dir(dir.path()).unwrap() {
        let path = entry.unwrap().path();
        assert!(
            listed.contains(&path),
            "only complete outputs: {}",
            path.display()
        );
    }
    assert!(
        h.query_all_by_label_contains("cancelled").count() >= 2,
        "the bar and the rows say so"
    );
}
