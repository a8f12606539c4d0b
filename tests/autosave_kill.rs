//! Killing the real app (SIGKILL) during a solve and starting it again offers the
//! autosaved session with nothing lost; the display going away under it is a clean
//! end that keeps the session. Runs the binary in a real window under Xvfb;
//! fails (or skips, with MOTION_ANALOGIES_ALLOW_SKIP=1) where Xvfb is not installed.

mod common;

use motion_app::state::session::{Autosave, ClipSource, Session};
use motion_engine::constraints::PoseConstraint;
use motion_engine::correspondence::ManualPair;
use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Each test of this file gets a display of its own (they run in parallel).
static DISPLAYS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

fn xvfb() -> Option<(Killed, String)> {
    let n = DISPLAYS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let display = format!(":{}", 40 + (std::process::id() % 20) * 2 + n);
    let child = Command::new("Xvfb")
        .args([display.as_str(), "-screen", "0", "1400x900x24"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    std::thread::sleep(Duration::from_millis(800));
    Some((Killed(child), display))
}

fn start_app(
    display: &str,
    state: &std::path::Path,
    args: &[&str],
    log: &std::path::Path,
) -> Killed {
    let log_file = std::fs::File::create(log).unwrap();
    Killed(
        Command::new(env!("CARGO_BIN_EXE_motion-analogies"))
            .arg("app")
            .args(args)
            .env("DISPLAY", display)
            .env("MOTION_ANALOGIES_STATE_DIR", state)
            .stdout(Stdio::null())
            .stderr(log_file)
            .spawn()
            .expect("the binary starts"),
    )
}

fn wait_for_log(log: &std::path::Path, text: &str, secs: u64) -> bool {
    let deadline = Instant::now() + Duration::from_secs(secs);
    while Instant::now() < deadline {
        let mut s = String::new();
        if let Ok(mut f) = std::fs::File::open(log) {
            let _ = f.read_to_string(&mut s);
        }
        if s.contains(text) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    false
}

/// The session files in a state folder.
fn autosaves(state: &std::path::Path) -> Vec<std::path::PathBuf> {
    std::fs::read_dir(state.join("autosaves"))
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| p.to_string_lossy().ends_with(".session.json"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn sigterm_ends_cleanly_and_the_next_start_offers_nothing() {
    let Some((_x, display)) = xvfb() else {
        common::missing("Xvfb", "apt-get install xvfb");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let log = dir.path().join("first.log");
    let mut first = start_app(
        &display,
        &state,
        &["--demo", "child-march", "--solve"],
        &log,
    );
    // The offer, if any, is made before the first solve starts.
    assert!(wait_for_log(&log, "solver: started", 60), "the app starts");
    assert!(
        !std::fs::read_to_string(&log)
            .unwrap()
            .contains("autosave: offering"),
        "a clean state folder offers nothing"
    );
    let deadline = Instant::now() + Duration::from_secs(30);
    while autosaves(&state).is_empty() {
        assert!(Instant::now() < deadline, "the autosave is written");
        std::thread::sleep(Duration::from_millis(50));
    }
    let pid = first.0.id().to_string();
    let status = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(status.success());
    let deadline = Instant::now() + Duration::from_secs(20);
    while first.0.try_wait().unwrap().is_none() {
        assert!(Instant::now() < deadline, "SIGTERM ends the app");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(wait_for_log(&log, "closing on a termination signal", 1));
    assert!(
        autosaves(&state).is_empty(),
        "a clean end leaves no autosave: {:?}",
        autosaves(&state)
    );
    let log2 = dir.path().join("second.log");
    let _second = start_app(
        &display,
        &state,
        &["--demo", "child-march", "--solve"],
        &log2,
    );
    assert!(
        wait_for_log(&log2, "solver: started", 60),
        "the app starts again"
    );
    let text = std::fs::read_to_string(&log2).unwrap_or_default();
    assert!(
        !text.contains("autosave: offering"),
        "nothing was lost, so nothing is offered: {text}"
    );
}

/// The X server exits under the window (winit panics on its lost connection): the app
/// ends with status 0 and no panic, keeps the session it was editing as a session file
/// first in File > Open Recent, and leaves no autosave for the next start to offer as a
/// crash.
#[test]
fn the_display_going_away_ends_cleanly_and_keeps_the_session() {
    let Some((mut x, display)) = xvfb() else {
        common::missing("Xvfb", "apt-get install xvfb");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let log = dir.path().join("app.log");
    let mut app = start_app(&display, &state, &["--demo", "dog-sneaky"], &log);
    // Loading the demo case's clips is a change: the autosave keeps it.
    let deadline = Instant::now() + Duration::from_secs(60);
    while autosaves(&state).is_empty() {
        assert!(Instant::now() < deadline, "the autosave is written");
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = x.0.kill();
    let _ = x.0.wait();
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(status) = app.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            Instant::now() < deadline,
            "the app ends when its display goes"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(
        status.success() && !text.contains("panicked"),
        "{status}: {text}"
    );
    assert!(
        text.contains("the display went away; the session is saved as"),
        "{text}"
    );
    assert!(
        autosaves(&state).is_empty(),
        "an autosave is left to offer as lost"
    );
    let kept: Vec<_> = std::fs::read_dir(state.join("sessions"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(kept.len(), 1, "{kept:?}");
    assert!(Session::load(&kept[0]).is_ok());
    let recent = std::fs::read_to_string(state.join("recent.json")).unwrap();
    assert!(recent.contains(kept[0].file_name().unwrap().to_str().unwrap()));
}

#[test]
fn sigkill_during_a_solve_then_restart_offers_the_autosaved_session() {
    let Some((_x, display)) = xvfb() else {
        common::missing("Xvfb", "apt-get install xvfb");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let mut session = Session {
        slots: [
            Some(ClipSource::demo("dog-march")),
            Some(ClipSource::demo("dog-march")),
            Some(ClipSource::demo("dog-march")),
        ],
        ..Session::default()
    };
    session.document.pairs.push(ManualPair {
        target: "Tail2.end".into(),
        source: "RightHand.end".into(),
        sign: Some(-1.0),
        gain: Some(0.5),
    });
    session.document.constraints.push(PoseConstraint {
        frame: 10,
        weight: 2.0,
        joints: [("Head".to_owned(), vec![0.0, 20.0, 0.0])]
            .into_iter()
            .collect(),
        root_height_h: None,
    });
    // The reference regulariser and the iterative solver make the solve take seconds
    // (the direct one converges this in a fraction of one): time to kill it mid-way.
    session.document.settings.transfer.w_reg = 1e-3;
    session.document.settings.transfer.linear_solver =
        motion_engine::transfer::LinearSolver::Iterative;
    session.camera.yaw = 1.1;
    let file = dir.path().join("work.session.json");
    session.save(&file).unwrap();

    let log = dir.path().join("first.log");
    let mut first = start_app(
        &display,
        &state,
        &["--session", file.to_str().unwrap(), "--solve"],
        &log,
    );
    assert!(
        wait_for_log(&log, "solver: started", 60),
        "the solve starts: {}",
        std::fs::read_to_string(&log).unwrap_or_default()
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    while autosaves(&state).is_empty() {
        assert!(Instant::now() < deadline, "the autosave is written");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(700));
    assert!(
        first.0.try_wait().unwrap().is_none(),
        "still solving when killed"
    );
    first.0.kill().unwrap(); // SIGKILL
    first.0.wait().unwrap();

    let lost = Autosave::new_in(&state).lost_sessions();
    assert_eq!(lost.len(), 1, "one session is lost: {lost:?}");
    let saved = lost.into_iter().next().unwrap().session.unwrap();
    assert_eq!(
        saved.document, session.document,
        "nothing of the document is lost"
    );
    assert_eq!(saved.slots, session.slots);
    assert_eq!(saved.camera.yaw, session.camera.yaw);

    let log2 = dir.path().join("second.log");
    let _second = start_app(&display, &state, &["--demo", "child-march"], &log2);
    assert!(
        wait_for_log(
            &log2,
            "autosave: offering the session left by the last run (1 pairs, 1 constraints)",
            60
        ),
        "the restart offers the autosave: {}",
        std::fs::read_to_string(&log2).unwrap_or_default()
    );
}
