//! Hostile inputs: a corpus of broken BVH, glTF, GLB and FBX files (FBX cases in
//! tests/hostile/fbx_cases.rs), each written to a temporary
//! folder and fed through `load_clip`, and fed as bytes through `bvh::parse` /
//! `gltf::parse`. Every case must end as expected (Err with a message that names the file
//! and the problem, or Ok where the input is valid), within `TIME_LIMIT`, without
//! panicking. Large or dangerous inputs (deep nesting, memory bombs, /dev/zero) run in a
//! child process of this test binary under an address-space limit, where the peak memory
//! (VmHWM) is measured as well, so a stack overflow, an abort or a hang there is reported
//! instead of taking the whole suite down. A fixed-seed byte-mutation sweep over a valid
//! BVH and a valid GLB closes the file, and every file kept in tests/corpus/ is loaded too.
//!
//! `HOSTILE_WRITE_CORPUS=1 cargo test --release --test hostile_inputs` rewrites the small
//! cases into tests/corpus/ (names: `ok_*` must load, `either_*` may load or fail, anything
//! else must fail with a message naming the file).
// Watchdog and pipe-reader threads of a test need no names.
#![allow(clippy::disallowed_methods)]

use base64::Engine as _;
use motion_engine::clip::Clip;
use motion_engine::import::{bvh, fbx, gltf, load_clip, ImportError, ImportOptions};

#[path = "hostile/fbx_cases.rs"]
mod fbx_cases;
#[path = "hostile/fbx_text.rs"]
mod fbx_text;
use serde_json::{json, Value};
use std::cell::{Cell, RefCell};
use std::fmt::Write as _;
use std::io::Read as _;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::Once;
use std::time::{Duration, Instant};

/// Every single call must finish within this (release build).
const TIME_LIMIT: Duration = Duration::from_secs(5);
/// A call still running after this is reported as a hang (a child process is killed).
const HANG_LIMIT: Duration = Duration::from_secs(10);
/// Address-space limit of the child processes, KiB (an allocation beyond it aborts the
/// child instead of exhausting the machine).
const CHILD_VLIMIT_KB: u64 = 3 * 1024 * 1024;
/// Only cases at most this large are written into tests/corpus/.
const CORPUS_FILE_LIMIT: usize = 16 * 1024;
const MIB: u64 = 1024 * 1024;

// ---------------------------------------------------------------------------------------
// Panic capture
// ---------------------------------------------------------------------------------------

thread_local! {
    static GUARDED: Cell<bool> = const { Cell::new(false) };
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

fn payload_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".into()
    }
}

/// The backtrace frames inside this crate's src/ (where the panic came from).
fn crate_frames(backtrace: &str) -> String {
    let frames: Vec<&str> = backtrace
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("at ") && l.contains("src/") && !l.contains("/rustc/"))
        .filter(|l| !l.contains("/.cargo/") && !l.contains("hostile_inputs.rs"))
        .map(|l| l.trim_start_matches("at "))
        .take(4)
        .collect();
    if frames.is_empty() {
        String::new()
    } else {
        format!(" (via {})", frames.join(" <- "))
    }
}

fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if GUARDED.with(Cell::get) {
                let msg = payload_text(info.payload());
                let loc = info.location().map_or("an unknown location".into(), |l| {
                    format!("{}:{}:{}", l.file(), l.line(), l.column())
                });
                let bt = std::backtrace::Backtrace::force_capture().to_string();
                let text = format!("'{msg}' at {loc}{}", crate_frames(&bt));
                LAST_PANIC.with(|p| *p.borrow_mut() = Some(text));
            } else {
                default(info);
            }
        }));
    });
}

/// Runs `f`, turning a panic into `Err(message at location)`.
fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    install_panic_hook();
    GUARDED.with(|g| g.set(true));
    LAST_PANIC.with(|p| p.borrow_mut().take());
    let r = panic::catch_unwind(AssertUnwindSafe(f));
    GUARDED.with(|g| g.set(false));
    r.map_err(|payload| {
        LAST_PANIC
            .with(|p| p.borrow_mut().take())
            .unwrap_or_else(|| payload_text(&*payload))
    })
}

// ---------------------------------------------------------------------------------------
// Outcomes and judging
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
enum Outcome {
    /// A clip: its summary, and what is wrong with it (non-finite values, a failed check).
    Ok(String, Option<String>),
    Err(String),
    Panic(String),
    Hang,
    Crash(String),
}

type Check = fn(&Clip) -> Result<(), String>;

/// `Err`/`Either` word lists: every entry must occur in the message (case-insensitively);
/// an entry `a|b` is satisfied by either alternative.
#[derive(Clone, Copy, Debug)]
enum Expect {
    Ok,
    Err(&'static [&'static str]),
    Either(&'static [&'static str]),
}

fn summarize(clip: &Clip) -> (String, Option<String>) {
    let summary = format!(
        "{} frames, {} joints, {} fps{}",
        clip.poses.len(),
        clip.skeleton.joints.len(),
        clip.fps,
        if clip.mesh.is_some() { ", mesh" } else { "" }
    );
    (summary, clip_problem(clip))
}

/// What makes a loaded clip unusable: no frames, a bad rate, non-finite values.
fn clip_problem(clip: &Clip) -> Option<String> {
    if !(clip.fps.is_finite() && clip.fps > 0.0) {
        return Some(format!("the rate is {}", clip.fps));
    }
    if clip.poses.is_empty() || clip.skeleton.joints.is_empty() {
        return Some("no frames or no joints".into());
    }
    let n = clip.skeleton.joints.len();
    for (j, joint) in clip.skeleton.joints.iter().enumerate() {
        if !joint.offset.is_finite() || !joint.rest_rotation.is_finite() || !joint.scale.is_finite()
        {
            return Some(format!("joint {j} has a non-finite rest transform"));
        }
        if joint.parent.is_some_and(|p| p >= j) {
            return Some(format!("joint {j} comes before its parent"));
        }
    }
    for (f, pose) in clip.poses.iter().enumerate() {
        if pose.translations.len() != n || pose.rotations.len() != n {
            return Some(format!("frame {f} has the wrong number of joints"));
        }
        if pose.translations.iter().any(|t| !t.is_finite())
            || pose.rotations.iter().any(|r| !r.is_finite())
        {
            return Some(format!("frame {f} has non-finite values"));
        }
    }
    None
}

/// Ok(status) when `outcome` is what `expect` asks for within the time limit, else
/// Err(why not).
fn judge(
    expect: Expect,
    file_name: &str,
    outcome: &Outcome,
    elapsed: Duration,
) -> Result<String, String> {
    let status = match outcome {
        Outcome::Panic(p) => return Err(format!("PANIC: {p}")),
        Outcome::Hang => return Err(format!("HANG: still running after {HANG_LIMIT:?}")),
        Outcome::Crash(c) => return Err(format!("CRASH: {c}")),
        Outcome::Ok(summary, problem) => {
            if let Expect::Err(_) = expect {
                return Err(format!("expected an error, got Ok: {summary}"));
            }
            if let Some(p) = problem {
                return Err(format!("Ok, but {p} ({summary})"));
            }
            format!("Ok: {summary}")
        }
        Outcome::Err(msg) => {
            let words = match expect {
                Expect::Ok => return Err(format!("expected Ok, got: {msg}")),
                Expect::Err(w) | Expect::Either(w) => w,
            };
            if !msg.contains(file_name) {
                return Err(format!("the message does not name '{file_name}': {msg}"));
            }
            // Words are looked for in the message less the file name (which often
            // carries the same words).
            let lower = msg.replace(file_name, "").to_lowercase();
            let missing: Vec<&str> = words
                .iter()
                .copied()
                .filter(|w| !w.split('|').any(|alt| lower.contains(&alt.to_lowercase())))
                .collect();
            if !missing.is_empty() {
                return Err(format!("the message lacks {missing:?}: {msg}"));
            }
            format!("Err: {msg}")
        }
    };
    if elapsed > TIME_LIMIT {
        return Err(format!(
            "took {elapsed:.2?}, more than {TIME_LIMIT:?} ({status})"
        ));
    }
    Ok(status)
}

/// Runs one import on a fresh thread; a panic becomes `Outcome::Panic`, a call running
/// past `HANG_LIMIT` `Outcome::Hang` (the thread is left behind).
fn run_in_thread(
    f: impl FnOnce() -> Result<Clip, ImportError> + Send + 'static,
    check: Option<Check>,
) -> (Outcome, Duration) {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let start = Instant::now();
        let r = guarded(f);
        let elapsed = start.elapsed();
        let outcome = match r {
            Ok(Ok(clip)) => {
                let (summary, mut problem) = summarize(&clip);
                if let (None, Some(check)) = (&problem, check) {
                    problem = check(&clip).err();
                }
                Outcome::Ok(summary, problem)
            }
            Ok(Err(e)) => Outcome::Err(e.to_string()),
            Err(p) => Outcome::Panic(p),
        };
        let _ = tx.send((outcome, elapsed));
    });
    match rx.recv_timeout(HANG_LIMIT) {
        Ok(r) => r,
        Err(RecvTimeoutError::Timeout) => (Outcome::Hang, HANG_LIMIT),
        Err(RecvTimeoutError::Disconnected) => (
            Outcome::Crash("the worker thread died".into()),
            Duration::ZERO,
        ),
    }
}

fn parse_bytes(bytes: &[u8], label: &str, ext: &str, base_dir: &Path) -> Result<Clip, ImportError> {
    if ext == "bvh" {
        bvh::parse(bytes, label)
    } else if ext == "fbx" {
        fbx::parse(bytes, label, None)
    } else {
        gltf::parse(bytes, label, Some(base_dir), None)
    }
}

// ---------------------------------------------------------------------------------------
// Cases
// ---------------------------------------------------------------------------------------

#[derive(Clone, Copy, PartialEq, Debug)]
enum Where {
    /// In this process only.
    InProcess,
    /// In this process and in a child process (peak memory measured there).
    Both,
    /// Only in a child process: the input may overflow the stack, hang or eat memory.
    Child,
}

struct Case {
    name: &'static str,
    ext: &'static str,
    gen: Box<dyn Fn() -> Vec<u8>>,
    /// Files written beside the case (external glTF buffers).
    side: Vec<(&'static str, Vec<u8>)>,
    expect: Expect,
    run: Where,
    /// Child runs: peak-memory growth must stay within factor × input bytes + slack MiB.
    mem: (u64, u64),
    check: Option<Check>,
}

impl Case {
    fn new(name: &'static str, ext: &'static str, expect: Expect, bytes: Vec<u8>) -> Case {
        Case::lazy(name, ext, expect, move || bytes.clone())
    }

    fn lazy(
        name: &'static str,
        ext: &'static str,
        expect: Expect,
        gen: impl Fn() -> Vec<u8> + 'static,
    ) -> Case {
        let prefix_ok = match expect {
            Expect::Ok => name.starts_with("ok_"),
            Expect::Either(_) => name.starts_with("either_"),
            Expect::Err(_) => !name.starts_with("ok_") && !name.starts_with("either_"),
        };
        assert!(
            prefix_ok,
            "case {name}: ok_ / either_ prefixes must match the expectation"
        );
        Case {
            name,
            ext,
            gen: Box::new(gen),
            side: Vec::new(),
            expect,
            run: Where::InProcess,
            mem: (20, 16),
            check: None,
        }
    }

    fn child(mut self, factor: u64, slack_mib: u64) -> Case {
        self.run = Where::Child;
        self.mem = (factor, slack_mib);
        self
    }

    fn both(mut self, factor: u64, slack_mib: u64) -> Case {
        self.run = Where::Both;
        self.mem = (factor, slack_mib);
        self
    }

    fn check(mut self, check: Check) -> Case {
        self.check = Some(check);
        self
    }

    fn side(mut self, name: &'static str, bytes: Vec<u8>) -> Case {
        self.side.push((name, bytes));
        self
    }
}

// ----- BVH -----

const BVH_BASE: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
  JOINT Leg
  {
    OFFSET 5 -10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -5 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0 10 0 0 -10 0 0
1 90 0 5 0 0 20 0 0 -20 0 0
2 90 0 10 0 0 30 0 0 -30 0 0
";

/// The base with the first `from` replaced by `to`.
fn bvh_rep(from: &str, to: &str) -> Vec<u8> {
    assert!(BVH_BASE.contains(from), "'{from}' is not in the BVH base");
    BVH_BASE.replacen(from, to, 1).into_bytes()
}

/// The base cut just after the first occurrence of `marker`.
fn bvh_cut_after(marker: &str) -> Vec<u8> {
    let at = BVH_BASE.find(marker).expect("marker in the BVH base") + marker.len();
    BVH_BASE.as_bytes()[..at].to_vec()
}

fn check_bvh_base(clip: &Clip) -> Result<(), String> {
    let names: Vec<&str> = clip
        .skeleton
        .joints
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    if clip.poses.len() != 3
        || names != ["Hips", "Chest", "Chest.end", "Leg", "Leg.end"]
        || clip.fps != 30.0
    {
        return Err(format!(
            "expected 3 frames of Hips, Chest, Chest.end, Leg, Leg.end at 30 fps, found {names:?}"
        ));
    }
    Ok(())
}

fn check_one_frame(clip: &Clip) -> Result<(), String> {
    if clip.poses.len() == 1 {
        Ok(())
    } else {
        Err(format!("expected 1 frame, found {}", clip.poses.len()))
    }
}

fn bvh_million_frames() -> Vec<u8> {
    let mut s = String::with_capacity(17 << 20);
    s.push_str(
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n}\n",
    );
    s.push_str("MOTION\nFrames: 1000000\nFrame Time: 0.0083333\n");
    for k in 0..1_000_000u32 {
        let _ = writeln!(s, "{}.{} -{}.5 {}.25", k % 90, k % 10, k % 45, k % 7);
    }
    s.into_bytes()
}

fn bvh_many_joints(n: usize) -> Vec<u8> {
    let mut s = String::from(
        "HIERARCHY\nROOT j0\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n",
    );
    for i in 1..n {
        let _ = writeln!(s, "  JOINT j{i}\n  {{\n    OFFSET 0 1 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n  }}");
    }
    s.push_str("}\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n");
    s.push_str(&"0 ".repeat(3 * n));
    s.push('\n');
    s.into_bytes()
}

fn bvh_deep(n: usize) -> Vec<u8> {
    let mut s = String::from(
        "HIERARCHY\nROOT j0\n{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n",
    );
    for i in 1..n {
        let _ = write!(
            s,
            "JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
        );
    }
    s.push_str(&"}\n".repeat(n));
    s.push_str("MOTION\nFrames: 1\nFrame Time: 0.0333333\n");
    s.push_str(&"0 ".repeat(3 * n));
    s.push('\n');
    s.into_bytes()
}

/// A skeleton of `n` joints without a single channel, declaring a million frames: the
/// file holds no motion values, so nothing in it pays for the poses.
fn bvh_zero_channel_frames(n: usize) -> Vec<u8> {
    let mut s = String::from("HIERARCHY\nROOT j0\n{\n  OFFSET 0 0 0\n  CHANNELS 0\n");
    for i in 1..n {
        let _ = writeln!(s, "  JOINT j{i}\n  {{\n    OFFSET 0 1 0\n  }}");
    }
    s.push_str("}\nMOTION\nFrames: 1000000\nFrame Time: 0.0333333\n");
    s.into_bytes()
}

fn bvh_cases() -> Vec<Case> {
    use Expect::{Either, Err, Ok};
    let b = |s: &str| s.as_bytes().to_vec();
    let base_frames_1 = {
        let mut s = BVH_BASE.replace("Frames: 3", "Frames: 1");
        let keep = s.find("1 90 0 5").unwrap();
        s.truncate(keep);
        s
    };
    // A billion frames declared, two rows given.
    let billion_two_rows = {
        let mut s = BVH_BASE.replace("Frames: 3", "Frames: 1000000000");
        let keep = s.find("2 90 0 10").unwrap();
        s.truncate(keep);
        s.into_bytes()
    };
    let mut non_utf8 = bvh_rep("JOINT Chest", "JOINT Ch\u{1}\u{2}est");
    for byte in non_utf8.iter_mut() {
        match *byte {
            1 => *byte = 0xFF,
            2 => *byte = 0xFE,
            _ => {}
        }
    }
    let mut non_utf8_motion = BVH_BASE.as_bytes().to_vec();
    let at = BVH_BASE.find("2 90 0 10").unwrap() + 2;
    non_utf8_motion[at] = 0xC3; // a lone lead byte in place of the '9'
    vec![
        Case::new("ok_bvh_base", "bvh", Ok, b(BVH_BASE)).check(check_bvh_base),
        Case::new("bvh_empty", "bvh", Err(&["HIERARCHY", "ends"]), Vec::new()),
        Case::new("bvh_only_whitespace", "bvh", Err(&["HIERARCHY"]), b(" \n\t\r\n  \n")),
        Case::new("bvh_only_hierarchy", "bvh", Err(&["ends", "HIERARCHY|MOTION"]), b("HIERARCHY")),
        Case::new("bvh_only_hierarchy_line", "bvh", Err(&["ends", "HIERARCHY|MOTION"]), b("HIERARCHY\n")),
        Case::new("bvh_not_bvh", "bvh", Err(&["HIERARCHY"]), b("{\"asset\": {\"version\": \"2.0\"}}")),
        Case::new("bvh_truncated_in_offset", "bvh", Err(&["ends", "OFFSET"]), bvh_cut_after("OFFSET 5 -10")),
        Case::new("bvh_truncated_in_channels", "bvh", Err(&["ends", "channel"]), bvh_cut_after("JOINT Leg\n  {\n    OFFSET 5 -10 0\n    CHANNELS 3 Zrotation")),
        Case::new("bvh_truncated_in_hierarchy", "bvh", Err(&["ends", "HIERARCHY|MOTION"]), bvh_cut_after("JOINT Leg\n  {\n    OFFSET 5 -10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n")),
        Case::new("bvh_truncated_motion_header", "bvh", Err(&["ends", "Frame Time"]), bvh_cut_after("Frames: 3\n")),
        Case::new("bvh_truncated_motion", "bvh", Err(&["ends", "frames"]), BVH_BASE.as_bytes()[..BVH_BASE.len() - 8].to_vec()),
        Case::new("bvh_truncated_after_motion", "bvh", Err(&["ends", "Frames"]), bvh_cut_after("MOTION\n")),
        Case::new("bvh_channels_7", "bvh", Err(&["channel count", "7"]), bvh_rep("CHANNELS 3", "CHANNELS 7")),
        Case::new("bvh_channels_negative", "bvh", Err(&["channel count", "-1"]), bvh_rep("CHANNELS 3", "CHANNELS -1")),
        Case::new("bvh_channels_fraction", "bvh", Err(&["channel count", "2.5"]), bvh_rep("CHANNELS 3", "CHANNELS 2.5")),
        Case::new("bvh_channels_word", "bvh", Err(&["channel count", "three"]), bvh_rep("CHANNELS 3", "CHANNELS three")),
        Case::new("bvh_channels_3_two_names", "bvh", Err(&["channel", "End"]), bvh_rep("CHANNELS 3 Zrotation Xrotation Yrotation\n    End", "CHANNELS 3 Zrotation Xrotation\n    End")),
        Case::new("bvh_channels_2_three_names", "bvh", Err(&["Yrotation"]), bvh_rep("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 2 Zrotation Xrotation Yrotation")),
        Case::new("bvh_channel_typo", "bvh", Err(&["channel", "Xrotaton"]), bvh_rep("Zrotation Xrotation Yrotation", "Zrotation Xrotaton Yrotation")),
        Case::new("bvh_channel_twice", "bvh", Err(&["channel", "twice"]), bvh_rep("Zrotation Xrotation Yrotation", "Zrotation Zrotation Yrotation")),
        Case::new("bvh_channel_wrong_axis", "bvh", Err(&["channel", "Wrotation"]), bvh_rep("Zrotation Xrotation Yrotation", "Zrotation Wrotation Yrotation")),
        Case::new("bvh_motion_nan", "bvh", Err(&["finite", "nan", "line"]), bvh_rep("1 90 0 5", "1 NaN 0 5")),
        Case::new("bvh_motion_inf", "bvh", Err(&["finite", "inf"]), bvh_rep("1 90 0 5", "1 inf 0 5")),
        Case::new("bvh_motion_neg_infinity", "bvh", Err(&["finite", "-infinity"]), bvh_rep("1 90 0 5", "1 -infinity 0 5")),
        Case::new("bvh_motion_1e400", "bvh", Err(&["finite", "1e400"]), bvh_rep("1 90 0 5", "1 1e400 0 5")),
        Case::new("bvh_motion_hex", "bvh", Err(&["finite", "0x1F"]), bvh_rep("1 90 0 5", "1 0x1F 0 5")),
        Case::new("bvh_motion_comma_decimal", "bvh", Err(&["finite", "0,5"]), bvh_rep("1 90 0 5", "1 0,5 0 5")),
        Case::new("bvh_offset_nan", "bvh", Err(&["finite", "OFFSET"]), bvh_rep("OFFSET 0 10 0", "OFFSET 0 nan 0")),
        Case::new("bvh_offset_1e400", "bvh", Err(&["finite", "OFFSET"]), bvh_rep("OFFSET 0 10 0", "OFFSET 0 1e400 0")),
        Case::new("bvh_frames_0", "bvh", Err(&["frame count", "0"]), bvh_rep("Frames: 3", "Frames: 0")),
        Case::new("bvh_frames_negative", "bvh", Err(&["frame count", "-3"]), bvh_rep("Frames: 3", "Frames: -3")),
        Case::new("bvh_frames_fraction", "bvh", Err(&["frame count", "2.5"]), bvh_rep("Frames: 3", "Frames: 2.5")),
        Case::new("bvh_frames_word", "bvh", Err(&["frame count", "many"]), bvh_rep("Frames: 3", "Frames: many")),
        Case::new("bvh_frames_nan", "bvh", Err(&["frame count", "finite"]), bvh_rep("Frames: 3", "Frames: nan")),
        Case::new("bvh_frames_missing_colon", "bvh", Err(&["Frames:"]), bvh_rep("Frames: 3", "Frames 3")),
        Case::new("ok_bvh_frames_1", "bvh", Ok, base_frames_1.into_bytes()).check(check_one_frame),
        Case::new("bvh_frames_billion", "bvh", Err(&["frame", "limit"]), billion_two_rows).both(20, 16),
        Case::new("bvh_frames_1e300", "bvh", Err(&["frame", "limit"]), bvh_rep("Frames: 3", "Frames: 1e300")),
        Case::new("bvh_frames_2_pow_64", "bvh", Err(&["frame", "limit"]), bvh_rep("Frames: 3", "Frames: 18446744073709551616")),
        Case::new("bvh_frames_more_than_rows", "bvh", Err(&["2 of 5|of 5 declared", "frames"]), bvh_rep("Frames: 3", "Frames: 5")),
        Case::new("bvh_frames_fewer_than_rows", "bvh", Err(&["more motion values"]), bvh_rep("Frames: 3", "Frames: 2")),
        Case::new("bvh_extra_values_after_last_frame", "bvh", Err(&["more motion values", "'9'"]), format!("{BVH_BASE}9 9 9\n").into_bytes()),
        Case::new("bvh_extra_word_after_last_frame", "bvh", Err(&["more motion values", "'END'"]), format!("{BVH_BASE}END\n").into_bytes()),
        Case::new("bvh_frame_time_0", "bvh", Err(&["frame time"]), bvh_rep("Frame Time: 0.0333333", "Frame Time: 0")),
        Case::new("bvh_frame_time_negative", "bvh", Err(&["frame time", "-0.0333333"]), bvh_rep("Frame Time: 0.0333333", "Frame Time: -0.0333333")),
        Case::new("bvh_frame_time_nan", "bvh", Err(&["frame time", "finite"]), bvh_rep("Frame Time: 0.0333333", "Frame Time: NaN")),
        Case::new("bvh_frame_time_inf", "bvh", Err(&["frame time", "finite"]), bvh_rep("Frame Time: 0.0333333", "Frame Time: inf")),
        Case::new("bvh_frame_time_tiny", "bvh", Err(&["frame time"]), bvh_rep("Frame Time: 0.0333333", "Frame Time: 1e-300")),
        Case::new("bvh_frame_time_missing", "bvh", Err(&["Frame Time"]), bvh_rep("Frame Time: 0.0333333\n", "")),
        Case::new("bvh_unbalanced_extra_close", "bvh", Err(&["'}'", "matching"]), bvh_rep("}\nMOTION", "}\n}\nMOTION")),
        Case::new("bvh_unbalanced_missing_close", "bvh", Err(&["MOTION", "'}'"]), bvh_rep("  }\n}\nMOTION", "  }\nMOTION")),
        Case::new("bvh_unbalanced_missing_open", "bvh", Err(&["'{'", "OFFSET"]), bvh_rep("JOINT Leg\n  {", "JOINT Leg\n")),
        Case::new("bvh_close_before_root", "bvh", Err(&["'}'", "matching"]), bvh_rep("HIERARCHY\n", "HIERARCHY\n}\n")),
        Case::new("bvh_duplicate_joint_names", "bvh", Err(&["Chest", "unique"]), bvh_rep("JOINT Leg", "JOINT Chest")),
        Case::new("bvh_root_inside_joint", "bvh", Err(&["ROOT"]), bvh_rep("JOINT Leg", "ROOT Leg")),
        Case::new("bvh_joint_outside_root", "bvh", Err(&["JOINT", "ROOT"]), bvh_rep("ROOT Hips", "JOINT Hips")),
        Case::new("bvh_end_site_with_child", "bvh", Err(&["End Site"]), bvh_rep("OFFSET 0 5 0\n", "OFFSET 0 5 0\n JOINT Toe { OFFSET 0 1 0 }\n")),
        Case::new("bvh_end_without_site", "bvh", Err(&["Site"]), bvh_rep("End Site", "End Sight")),
        Case::new("bvh_no_root", "bvh", Err(&["ROOT"]), b("HIERARCHY\nMOTION\nFrames: 1\nFrame Time: 0.0333333\n")),
        Case::new("bvh_unknown_keyword", "bvh", Err(&["SCALE"]), bvh_rep("  JOINT Leg", "  SCALE 2\n  JOINT Leg")),
        Case::new("bvh_non_utf8_name", "bvh", Err(&["UTF-8", "line 6"]), non_utf8),
        Case::new("bvh_non_utf8_motion", "bvh", Err(&["UTF-8", "line 30"]), non_utf8_motion),
        Case::new("bvh_utf16le", "bvh", Err(&["UTF-8|HIERARCHY"]), {
            let mut v = vec![0xFF, 0xFE];
            v.extend(BVH_BASE.encode_utf16().flat_map(u16::to_le_bytes));
            v
        }),
        Case::new("ok_bvh_windows_line_endings", "bvh", Ok, BVH_BASE.replace('\n', "\r\n").into_bytes()).check(check_bvh_base),
        Case::new("ok_bvh_tabs_everywhere", "bvh", Ok, BVH_BASE.replace(' ', "\t").replace('\n', "\t\n\t").into_bytes()).check(check_bvh_base),
        Case::new("ok_bvh_old_mac_line_endings", "bvh", Ok, BVH_BASE.replace('\n', "\r").into_bytes()).check(check_bvh_base),
        Case::new("ok_bvh_lowercase_keywords", "bvh", Ok, BVH_BASE.replace("HIERARCHY", "hierarchy").replace("ROOT", "root").replace("JOINT", "joint").replace("OFFSET", "offset").replace("CHANNELS", "channels").replace("End Site", "end site").replace("MOTION", "motion").replace("Frame", "frame").replace("rotation", "ROTATION").into_bytes()).check(check_bvh_base),
        Case::new("either_bvh_utf8_bom", "bvh", Either(&["HIERARCHY"]), format!("\u{FEFF}{BVH_BASE}").into_bytes()),
        Case::new("ok_bvh_no_trailing_newline", "bvh", Ok, BVH_BASE.trim_end().as_bytes().to_vec()).check(check_bvh_base),
        Case::lazy("bvh_10000_joints", "bvh", Err(&["joints", "limit|more than"]), || bvh_many_joints(10_000)),
        Case::lazy("bvh_nesting_100000_deep", "bvh", Err(&["deeper|depth|nested"]), || bvh_deep(100_000)).child(20, 128),
        Case::lazy("either_bvh_million_frames", "bvh", Either(&["frame", "limit"]), bvh_million_frames).child(20, 8),
        Case::lazy("either_bvh_zero_channels_million_frames", "bvh", Either(&["frame|channel|motion", "limit|allowance|memory"]), || bvh_zero_channel_frames(1)).child(20, 128),
        Case::lazy("either_bvh_zero_channels_4096_joints_million_frames", "bvh", Either(&["frame|channel|motion", "limit|allowance|memory"]), || bvh_zero_channel_frames(4096)).child(20, 128),
    ]
}

// ----- glTF / GLB -----

const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// A minimal skinned triangle: nodes hip (0) → knee (1), body (2) drawing mesh 0 with skin
/// [hip, knee]; animation "kick" rotates the knee over 3 keys at 30 fps. Accessors:
/// 0 POSITION, 1 JOINTS_0 (u8), 2 WEIGHTS_0, 3 indices (u16), 4 inverse binds, 5 key
/// times, 6 key rotations; accessor i uses bufferView i.
struct GltfBase {
    json: Value,
    bin: Vec<u8>,
    /// Byte offset of each bufferView in `bin`.
    offsets: Vec<usize>,
}

const V_POS: usize = 0;
const V_JOINTS: usize = 1;
const V_INDICES: usize = 3;
const V_TIMES: usize = 5;
const V_ROT: usize = 6;

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn put_f32(bin: &mut [u8], at: usize, v: f32) {
    bin[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn gltf_base() -> GltfBase {
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let (s1, c1) = (0.2f32.sin(), 0.2f32.cos());
    let data: Vec<Vec<u8>> = vec![
        f32_bytes(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        vec![0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0],
        f32_bytes(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
        [0u16, 1, 2].iter().flat_map(|v| v.to_le_bytes()).collect(),
        f32_bytes(&[
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, //
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0,
        ]),
        f32_bytes(&[0.0, 1.0 / 30.0, 2.0 / 30.0]),
        f32_bytes(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, s1, c1, 0.0, 0.0, s, s]),
    ];
    let mut bin = Vec::new();
    let mut offsets = Vec::new();
    let mut views = Vec::new();
    for d in &data {
        bin.resize(bin.len().next_multiple_of(4), 0);
        offsets.push(bin.len());
        views.push(json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": d.len() }));
        bin.extend_from_slice(d);
    }
    let json = json!({
        "asset": { "version": "2.0", "generator": "hostile_inputs.rs" },
        "scene": 0,
        "scenes": [{ "nodes": [0, 2] }],
        "nodes": [
            { "name": "hip", "children": [1] },
            { "name": "knee", "translation": [0.0, -1.0, 0.0] },
            { "name": "body", "mesh": 0, "skin": 0 },
        ],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2 }, "indices": 3 }] }],
        "skins": [{ "joints": [0, 1], "inverseBindMatrices": 4 }],
        "animations": [{
            "name": "kick",
            "samplers": [{ "input": 5, "output": 6, "interpolation": "LINEAR" }],
            "channels": [{ "sampler": 0, "target": { "node": 1, "path": "rotation" } }],
        }],
        "buffers": [{ "byteLength": bin.len(), "uri": "@BIN@" }],
        "bufferViews": views,
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] },
            { "bufferView": 1, "componentType": 5121, "count": 3, "type": "VEC4" },
            { "bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4" },
            { "bufferView": 3, "componentType": 5123, "count": 3, "type": "SCALAR" },
            { "bufferView": 4, "componentType": 5126, "count": 2, "type": "MAT4" },
            { "bufferView": 5, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [0.0], "max": [2.0 / 30.0] },
            { "bufferView": 6, "componentType": 5126, "count": 3, "type": "VEC4" },
        ],
    });
    GltfBase { json, bin, offsets }
}

fn data_uri(bin: &[u8]) -> String {
    format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bin)
    )
}

/// The .gltf base after `f`; a buffer uri left as "@BIN@" becomes the (possibly mutated)
/// bin as a data: URI.
fn gltf_with(f: impl FnOnce(&mut Value, &mut Vec<u8>, &[usize])) -> Vec<u8> {
    let GltfBase {
        mut json,
        mut bin,
        offsets,
    } = gltf_base();
    f(&mut json, &mut bin, &offsets);
    if json["buffers"][0]["uri"] == "@BIN@" {
        json["buffers"][0]["uri"] = Value::String(data_uri(&bin));
    }
    serde_json::to_vec(&json).unwrap()
}

fn gltf_json(f: impl FnOnce(&mut Value)) -> Vec<u8> {
    gltf_with(|j, _, _| f(j))
}

/// A GLB: header, JSON chunk (space padded), optional BIN chunk (zero padded).
fn glb_frame(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
    let mut j = json.to_vec();
    j.resize(j.len().next_multiple_of(4), b' ');
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&0u32.to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&j);
    if let Some(bin) = bin {
        let mut b = bin.to_vec();
        b.resize(b.len().next_multiple_of(4), 0);
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(&b);
    }
    let total = out.len() as u32;
    out[8..12].copy_from_slice(&total.to_le_bytes());
    out
}

/// The GLB base (buffer 0 is the BIN chunk) after `f` on its JSON and bin.
fn glb_with(f: impl FnOnce(&mut Value, &mut Vec<u8>)) -> Vec<u8> {
    let GltfBase {
        mut json, mut bin, ..
    } = gltf_base();
    json["buffers"][0].as_object_mut().unwrap().remove("uri");
    f(&mut json, &mut bin);
    glb_frame(&serde_json::to_vec(&json).unwrap(), Some(&bin))
}

fn glb_base() -> Vec<u8> {
    glb_with(|_, _| {})
}

fn set_u32(mut bytes: Vec<u8>, at: usize, v: u32) -> Vec<u8> {
    bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
    bytes
}

fn check_gltf_base(clip: &Clip) -> Result<(), String> {
    let names: Vec<&str> = clip
        .skeleton
        .joints
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    let vertices = clip.mesh.as_ref().map(|m| {
        m.primitives
            .iter()
            .map(|p| p.positions.len())
            .sum::<usize>()
    });
    if names != ["hip", "knee"] || clip.poses.len() != 3 || clip.fps != 30.0 || vertices != Some(3)
    {
        return Err(format!(
            "expected joints hip, knee, 3 frames at 30 fps and a 3-vertex mesh; found {names:?}, {} frames at {} fps, mesh vertices {vertices:?}",
            clip.poses.len(),
            clip.fps
        ));
    }
    let knee = clip.poses[2].rotations[1];
    let expected = glam::DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
    if knee.dot(expected).abs() < 1.0 - 1e-6 {
        return Err(format!(
            "the knee's last key should be 90° about Z, found {knee:?}"
        ));
    }
    Ok(())
}

fn gltf_chain(n: usize) -> Vec<u8> {
    let nodes: Vec<Value> = (0..n)
        .map(|i| {
            if i + 1 < n {
                json!({ "children": [i + 1] })
            } else {
                json!({})
            }
        })
        .collect();
    serde_json::to_vec(
        &json!({ "asset": { "version": "2.0" }, "nodes": nodes, "skins": [{ "joints": [n - 1] }] }),
    )
    .unwrap()
}

fn gltf_flat_joints(n: usize) -> Vec<u8> {
    let mut nodes = vec![json!({ "children": (1..n).collect::<Vec<_>>() })];
    nodes.extend((1..n).map(|_| json!({})));
    serde_json::to_vec(&json!({ "asset": { "version": "2.0" }, "nodes": nodes, "skins": [{ "joints": (0..n).collect::<Vec<_>>() }] })).unwrap()
}

/// One node, one two-key rotation sampler spanning 33 333 s (a million frames at the
/// 30 fps default), and `channels` channels all driving that node's rotation with it
/// (the spec forbids a target twice; nothing in the file pays for the channels × frames).
fn gltf_many_tracks(channels: usize) -> Vec<u8> {
    let bin = f32_bytes(&[0.0, 33_333.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    let chans: Vec<Value> = (0..channels)
        .map(|_| json!({ "sampler": 0, "target": { "node": 0, "path": "rotation" } }))
        .collect();
    serde_json::to_vec(&json!({
        "asset": { "version": "2.0" },
        "nodes": [{ "name": "only" }],
        "animations": [{ "samplers": [{ "input": 0, "output": 1 }], "channels": chans }],
        "buffers": [{ "byteLength": bin.len(), "uri": data_uri(&bin) }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 8 },
            { "buffer": 0, "byteOffset": 8, "byteLength": 32 },
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [33333.0] },
            { "bufferView": 1, "componentType": 5126, "count": 2, "type": "VEC4" },
        ],
    }))
    .unwrap()
}

/// A skin listing one untargeted node `joints` times, and an animation targeting
/// `targets` other nodes: choosing the skin compares every joint with every target.
fn gltf_skin_vs_targets(joints: usize, targets: usize) -> Vec<u8> {
    let bin = f32_bytes(&[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    let nodes: Vec<Value> = (0..=targets).map(|_| json!({})).collect();
    let chans: Vec<Value> = (1..=targets)
        .map(|n| json!({ "sampler": 0, "target": { "node": n, "path": "rotation" } }))
        .collect();
    serde_json::to_vec(&json!({
        "asset": { "version": "2.0" },
        "nodes": nodes,
        "skins": [{ "joints": vec![0; joints] }],
        "animations": [{ "samplers": [{ "input": 0, "output": 1 }], "channels": chans }],
        "buffers": [{ "byteLength": bin.len(), "uri": data_uri(&bin) }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 8 },
            { "buffer": 0, "byteOffset": 8, "byteLength": 32 },
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0] },
            { "bufferView": 1, "componentType": 5126, "count": 2, "type": "VEC4" },
        ],
    }))
    .unwrap()
}

fn gltf_cases() -> Vec<Case> {
    use Expect::{Either, Err, Ok};
    let b = |s: &str| s.as_bytes().to_vec();
    let glb = glb_base();
    let glb_len = glb.len();
    let json_chunk_len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let bin_header = 20 + json_chunk_len;
    let base = gltf_base();
    let external_bin = base.bin.clone();
    let base_text = String::from_utf8(gltf_with(|_, _, _| {})).unwrap();
    let non_utf8_name = {
        let mut v = gltf_json(|j| j["nodes"][0]["name"] = json!("h\u{1}p"));
        let at = v
            .windows(3)
            .position(|w| w == b"\\u0")
            .expect("escaped control character");
        // "h\u0001p" → "h\xFF p" (the six-byte escape becomes one invalid byte + padding).
        v.splice(at..at + 6, [0xFF]);
        v
    };
    let non_utf8_glb = {
        let json = String::from_utf8(glb[20..20 + json_chunk_len].to_vec()).unwrap();
        let mut j = json.into_bytes();
        let at = j.windows(5).position(|w| w == b"\"hip\"").unwrap();
        j[at + 2] = 0xC0; // an overlong lead byte in "hip"
        let mut out = glb.clone();
        out[20..20 + json_chunk_len].copy_from_slice(&j);
        out
    };
    let swapped_chunks = {
        let bin_chunk = glb[bin_header..].to_vec();
        let json_chunk = glb[12..bin_header].to_vec();
        let mut out = glb[..12].to_vec();
        out.extend(bin_chunk);
        out.extend(json_chunk);
        out
    };
    let truncated_glb = {
        let mut v = glb[..glb_len - 40].to_vec();
        let n = v.len() as u32;
        v[8..12].copy_from_slice(&n.to_le_bytes());
        v
    };
    vec![
        Case::new("ok_gltf_base", "gltf", Ok, gltf_with(|_, _, _| {})).check(check_gltf_base),
        Case::new("ok_glb_base", "glb", Ok, glb.clone()).check(check_gltf_base),
        Case::new("ok_gltf_external_bin", "gltf", Ok, gltf_json(|j| j["buffers"][0]["uri"] = json!("ok_gltf_external_bin.bin")))
            .side("ok_gltf_external_bin.bin", external_bin.clone())
            .check(check_gltf_base),
        Case::new("ok_gltf_external_bin_percent_encoded", "gltf", Ok, gltf_json(|j| j["buffers"][0]["uri"] = json!("ok%2Dgltf%2Dext.bin")))
            .side("ok-gltf-ext.bin", external_bin.clone())
            .check(check_gltf_base),
        Case::new("ok_gltf_animation_without_skin", "gltf", Ok, gltf_json(|j| {
            j.as_object_mut().unwrap().remove("skins");
            j["nodes"][2].as_object_mut().unwrap().remove("skin");
        })),
        Case::new("gltf_empty", "gltf", Err(&["JSON"]), Vec::new()),
        Case::new("glb_empty", "glb", Err(&["JSON|GLB"]), Vec::new()),
        Case::new("gltf_not_json", "gltf", Err(&["JSON"]), b("this is not JSON at all\n")),
        Case::new("gltf_json_array", "gltf", Err(&["JSON"]), b("[1, 2, 3]")),
        Case::new("gltf_json_null", "gltf", Err(&["JSON"]), b("null")),
        Case::new("gltf_json_wrong_types", "gltf", Err(&["JSON", "invalid type"]), b(r#"{"asset":{"version":"2.0"},"nodes":"many"}"#)),
        Case::new("gltf_json_missing_asset", "gltf", Err(&["asset"]), b(r#"{"nodes":[{}]}"#)),
        Case::new("gltf_json_nothing_to_load", "gltf", Err(&["skin", "animation"]), b(r#"{"asset":{"version":"2.0"}}"#)),
        Case::new("gltf_json_truncated", "gltf", Err(&["JSON"]), base_text.as_bytes()[..base_text.len() / 2].to_vec()),
        Case::new("gltf_json_trailing_garbage", "gltf", Err(&["JSON", "trailing"]), format!("{base_text}}}").into_bytes()),
        Case::new("either_gltf_json_nested_200_deep", "gltf", Either(&["JSON", "recursion"]), {
            let nested = format!("{{\"extras\":{}1{},", "[".repeat(200), "]".repeat(200));
            base_text.replacen('{', &nested, 1).into_bytes()
        }),
        Case::new("either_gltf_json_unknown_key_nested_200_deep", "gltf", Either(&["JSON", "recursion"]), {
            let nested = format!("{{\"x-unknown\":{}1{},", "{\"a\":".repeat(200), "}".repeat(200));
            base_text.replacen('{', &nested, 1).into_bytes()
        }),
        Case::new("glb_bad_magic", "glb", Err(&["JSON|magic|GLB"]), { let mut v = glb.clone(); v[3] = b'X'; v }),
        Case::new("glb_version_1", "glb", Err(&["GLB", "version"]), set_u32(glb.clone(), 4, 1)),
        Case::new("glb_length_beyond_file", "glb", Err(&["GLB header", "declares"]), set_u32(glb.clone(), 8, glb_len as u32 + 100)),
        Case::new("glb_length_u32_max", "glb", Err(&["GLB header", "declares"]), set_u32(glb.clone(), 8, u32::MAX)),
        Case::new("glb_length_below_12", "glb", Err(&["GLB header", "declares"]), set_u32(glb.clone(), 8, 8)),
        Case::new("glb_shorter_than_header", "glb", Err(&["GLB header", "12"]), b"glTF\x02\0\0\0".to_vec()),
        Case::new("glb_header_only", "glb", Err(&["GLB chunk|JSON chunk"]), set_u32(glb[..12].to_vec(), 8, 12)),
        Case::new("glb_json_chunk_length_overflow", "glb", Err(&["chunk", "declares"]), set_u32(glb.clone(), 12, 0xFFFF_FFF0)),
        Case::new("glb_bin_chunk_length_overflow", "glb", Err(&["chunk", "declares"]), set_u32(glb.clone(), bin_header, u32::MAX)),
        Case::new("glb_truncated_in_bin_chunk", "glb", Err(&["chunk", "declares"]), truncated_glb),
        Case::new("glb_chunk_header_cut", "glb", Err(&["chunk"]), { let v = glb[..bin_header + 4].to_vec(); let n = v.len() as u32; set_u32(v, 8, n) }),
        Case::new("glb_missing_bin_chunk", "glb", Err(&["buffer", "BIN"]), { let v = glb[..bin_header].to_vec(); let n = v.len() as u32; set_u32(v, 8, n) }),
        Case::new("glb_bin_chunk_first", "glb", Err(&["JSON chunk"]), swapped_chunks),
        Case::new("glb_json_chunk_empty", "glb", Err(&["JSON"]), glb_frame(b"", Some(&base.bin))),
        Case::new("glb_non_utf8_json", "glb", Err(&["JSON", "UTF-8|unicode"]), non_utf8_glb),
        Case::new("gltf_bufferview_beyond_buffer", "gltf", Err(&["bufferViews/6", "outside", "buffer"]), gltf_with(|j, bin, _| j["bufferViews"][6]["byteOffset"] = json!(bin.len()))),
        Case::new("gltf_bufferview_huge_length", "gltf", Err(&["bufferViews/0", "outside"]), gltf_json(|j| j["bufferViews"][0]["byteLength"] = json!(4_000_000_000u64))),
        Case::new("gltf_bufferview_offset_u64_max", "gltf", Err(&["bufferViews/0", "outside"]), gltf_json(|j| j["bufferViews"][0]["byteOffset"] = json!(u64::MAX))),
        Case::new("gltf_buffer_data_shorter_than_declared", "gltf", Err(&["buffers/0", "declares"]), gltf_with(|_, bin, _| bin.truncate(bin.len() - 16))),
        Case::new("gltf_huge_declared_byte_length", "gltf", Err(&["buffers/0", "4000000000"]), gltf_json(|j| j["buffers"][0]["byteLength"] = json!(4_000_000_000u64))).both(20, 16),
        Case::new("glb_huge_declared_byte_length", "glb", Err(&["buffers/0", "4000000000"]), glb_with(|j, _| j["buffers"][0]["byteLength"] = json!(4_000_000_000u64))).both(20, 16),
        Case::new("gltf_accessor_count_beyond_view", "gltf", Err(&["accessors/0", "fit", "bufferView"]), gltf_json(|j| j["accessors"][0]["count"] = json!(100))),
        Case::new("gltf_accessor_stride_beyond_view", "gltf", Err(&["accessors/0", "fit"]), gltf_json(|j| j["bufferViews"][0]["byteStride"] = json!(16))),
        Case::new("gltf_accessor_offset_beyond_view", "gltf", Err(&["accessors/5", "fit"]), gltf_json(|j| j["accessors"][5]["byteOffset"] = json!(8))),
        Case::new("gltf_accessor_huge_count", "gltf", Err(&["accessors/6", "fit"]), gltf_json(|j| j["accessors"][6]["count"] = json!(4_000_000_000u64))).both(20, 16),
        Case::new("gltf_accessor_count_u64_max", "gltf", Err(&["accessors/6"]), gltf_json(|j| j["accessors"][6]["count"] = json!(u64::MAX))),
        Case::new("gltf_accessor_zero_count_times", "gltf", Err(&["accessors/5", "keyframe"]), gltf_json(|j| j["accessors"][5]["count"] = json!(0))),
        Case::new("gltf_skin_ibm_out_of_range", "gltf", Err(&["skins/0", "range|exist|bounds"]), gltf_json(|j| j["skins"][0]["inverseBindMatrices"] = json!(99))),
        Case::new("gltf_sampler_input_out_of_range", "gltf", Err(&["animations/0", "range|exist|bounds"]), gltf_json(|j| j["animations"][0]["samplers"][0]["input"] = json!(99))),
        Case::new("gltf_sampler_output_out_of_range", "gltf", Err(&["animations/0", "range|exist|bounds"]), gltf_json(|j| j["animations"][0]["samplers"][0]["output"] = json!(99))),
        Case::new("gltf_channel_sampler_out_of_range", "gltf", Err(&["animations/0", "range|exist|bounds"]), gltf_json(|j| j["animations"][0]["channels"][0]["sampler"] = json!(5))),
        Case::new("gltf_channel_node_out_of_range", "gltf", Err(&["animations/0", "range|exist|bounds"]), gltf_json(|j| j["animations"][0]["channels"][0]["target"]["node"] = json!(99))),
        Case::new("gltf_mesh_position_out_of_range", "gltf", Err(&["POSITION", "range|exist|bounds"]), gltf_json(|j| j["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99))),
        Case::new("gltf_mesh_joints_out_of_range", "gltf", Err(&["meshes/0", "range|exist|bounds"]), gltf_json(|j| j["meshes"][0]["primitives"][0]["attributes"]["JOINTS_0"] = json!(99))),
        Case::new("gltf_mesh_indices_out_of_range", "gltf", Err(&["meshes/0", "range|exist|bounds"]), gltf_json(|j| j["meshes"][0]["primitives"][0]["indices"] = json!(99))),
        Case::new("gltf_mesh_without_position", "gltf", Err(&["POSITION"]), gltf_json(|j| { j["meshes"][0]["primitives"][0]["attributes"].as_object_mut().unwrap().remove("POSITION"); })),
        Case::new("gltf_node_mesh_out_of_range", "gltf", Err(&["nodes/2", "range|exist|bounds"]), gltf_json(|j| j["nodes"][2]["mesh"] = json!(99))),
        Case::new("gltf_node_skin_out_of_range", "gltf", Err(&["nodes/2", "range|exist|bounds"]), gltf_json(|j| j["nodes"][2]["skin"] = json!(99))),
        Case::new("gltf_view_buffer_out_of_range", "gltf", Err(&["bufferViews/0", "range|exist|bounds"]), gltf_json(|j| j["bufferViews"][0]["buffer"] = json!(3))),
        Case::new("gltf_accessor_view_out_of_range", "gltf", Err(&["accessors/0", "range|exist|bounds"]), gltf_json(|j| j["accessors"][0]["bufferView"] = json!(99))),
        Case::new("gltf_index_negative", "gltf", Err(&["JSON"]), gltf_json(|j| j["skins"][0]["joints"] = json!([0, -1]))),
        Case::new("gltf_children_cycle", "gltf", Err(&["cycle"]), gltf_json(|j| j["nodes"][1]["children"] = json!([0]))),
        Case::new("gltf_children_cycle_of_three", "gltf", Err(&["cycle"]), gltf_json(|j| {
            j["nodes"][1]["children"] = json!([2]);
            j["nodes"][2]["children"] = json!([0]);
        })),
        Case::new("gltf_node_own_child", "gltf", Err(&["nodes/0/children", "own child"]), gltf_json(|j| j["nodes"][0]["children"] = json!([0, 1]))),
        Case::new("gltf_node_two_parents", "gltf", Err(&["parent"]), gltf_json(|j| j["nodes"][2]["children"] = json!([1]))),
        Case::new("gltf_node_child_listed_twice", "gltf", Err(&["parent"]), gltf_json(|j| j["nodes"][0]["children"] = json!([1, 1]))),
        Case::new("gltf_child_out_of_range", "gltf", Err(&["nodes/0", "range|exist|bounds"]), gltf_json(|j| j["nodes"][0]["children"] = json!([1, 99]))),
        Case::new("gltf_skin_dangling_joint", "gltf", Err(&["skins/0", "range|exist|bounds"]), gltf_json(|j| j["skins"][0]["joints"] = json!([0, 99]))),
        Case::new("gltf_skin_no_joints", "gltf", Err(&["skin|joint"]), gltf_json(|j| j["skins"][0]["joints"] = json!([]))),
        Case::new("gltf_bad_base64", "gltf", Err(&["buffers/0", "base64"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("data:application/octet-stream;base64,@@@not*base64@@@"))),
        Case::new("gltf_base64_truncated", "gltf", Err(&["buffers/0", "base64|declares"]), gltf_with(|j, bin, _| {
            let uri = data_uri(bin);
            j["buffers"][0]["uri"] = json!(&uri[..uri.len() - 5]);
        })),
        Case::new("gltf_data_uri_not_base64", "gltf", Err(&["buffers/0", "base64"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("data:application/octet-stream,AAAAAAAA"))),
        Case::new("gltf_data_uri_without_comma", "gltf", Err(&["buffers/0", "data URI"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("data:application/octet-stream;base64"))),
        Case::new("either_gltf_data_uri_wrong_mime", "gltf", Either(&["mime|media type|octet-stream|text/plain"]), gltf_with(|j, bin, _| {
            let payload = base64::engine::general_purpose::STANDARD.encode(bin);
            j["buffers"][0]["uri"] = json!(format!("data:text/plain;base64,{payload}"));
        })),
        Case::new("gltf_external_bin_missing", "gltf", Err(&["buffers/0", "gltf_external_bin_missing.bin"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("gltf_external_bin_missing.bin"))),
        Case::new("gltf_external_bin_short", "gltf", Err(&["buffers/0", "declares"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("gltf_external_bin_short.bin")))
            .side("gltf_external_bin_short.bin", external_bin[..external_bin.len() / 2].to_vec()),
        Case::new("gltf_external_uri_is_a_folder", "gltf", Err(&["buffers/0", "read|directory|folder"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("."))),
        Case::new("gltf_external_uri_absolute", "gltf", Err(&["buffers/0", "relative"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("/etc/hostname"))),
        Case::new("gltf_external_uri_http", "gltf", Err(&["buffers/0", "relative"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("https://example.com/hostile.bin"))),
        Case::new("gltf_external_uri_bad_percent", "gltf", Err(&["buffers/0", "percent"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("x%zz.bin"))),
        Case::new("gltf_external_uri_dev_zero", "gltf", Err(&["buffers/0"]), gltf_json(|j| j["buffers"][0]["uri"] = json!("../../../../../../../../../../../../dev/zero"))).child(20, 128),
        Case::new("gltf_times_nan", "gltf", Err(&["accessors/5", "finite"]), gltf_with(|_, bin, o| put_f32(bin, o[V_TIMES] + 4, f32::NAN))),
        Case::new("gltf_times_infinite", "gltf", Err(&["accessors/5", "finite"]), gltf_with(|_, bin, o| put_f32(bin, o[V_TIMES] + 8, f32::INFINITY))),
        Case::new("gltf_times_decreasing", "gltf", Err(&["accessors/5", "increase"]), gltf_with(|_, bin, o| {
            put_f32(bin, o[V_TIMES] + 4, 2.0 / 30.0);
            put_f32(bin, o[V_TIMES] + 8, 1.0 / 30.0);
        })),
        Case::new("gltf_times_huge_span", "gltf", Err(&["animations", "frames"]), gltf_with(|_, bin, o| {
            put_f32(bin, o[V_TIMES] + 4, 1e6);
            put_f32(bin, o[V_TIMES] + 8, 3e38);
        })),
        Case::new("gltf_times_negative_start", "gltf", Err(&["animations", "frames"]), gltf_with(|_, bin, o| put_f32(bin, o[V_TIMES], -3e38))),
        Case::new("gltf_output_count_mismatch", "gltf", Err(&["accessors/6", "output"]), gltf_json(|j| j["accessors"][6]["count"] = json!(2))),
        Case::new("gltf_cubicspline_count_mismatch", "gltf", Err(&["accessors/6", "output"]), gltf_json(|j| j["animations"][0]["samplers"][0]["interpolation"] = json!("CUBICSPLINE"))),
        Case::new("gltf_bad_interpolation", "gltf", Err(&["interpolation"]), gltf_json(|j| j["animations"][0]["samplers"][0]["interpolation"] = json!("SMOOTH"))),
        Case::new("gltf_bad_target_path", "gltf", Err(&["path"]), gltf_json(|j| j["animations"][0]["channels"][0]["target"]["path"] = json!("wobble"))),
        Case::new("gltf_keyframe_zero_quaternion", "gltf", Err(&["accessors/6", "quaternion"]), gltf_with(|_, bin, o| {
            for k in 0..12 {
                put_f32(bin, o[V_ROT] + 4 * k, 0.0);
            }
        })),
        Case::new("gltf_keyframe_nan_quaternion", "gltf", Err(&["accessors/6", "finite"]), gltf_with(|_, bin, o| put_f32(bin, o[V_ROT] + 20, f32::NAN))),
        Case::new("gltf_node_zero_quaternion", "gltf", Err(&["nodes/1", "quaternion|rotation"]), gltf_json(|j| j["nodes"][1]["rotation"] = json!([0.0, 0.0, 0.0, 0.0]))),
        Case::new("gltf_node_matrix_zero", "gltf", Err(&["nodes/1", "matrix"]), gltf_json(|j| j["nodes"][1]["matrix"] = json!(vec![0.0; 16]))),
        Case::new("gltf_node_matrix_singular", "gltf", Err(&["nodes/1", "singular"]), gltf_json(|j| j["nodes"][1]["matrix"] = json!([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]))),
        Case::new("gltf_node_zero_scale", "gltf", Err(&["nodes/1", "scale"]), gltf_json(|j| j["nodes"][1]["scale"] = json!([0.0, 0.0, 0.0]))),
        Case::new("gltf_node_translation_1e39", "gltf", Err(&["nodes/1|out of range", "finite|JSON"]), gltf_json(|j| j["nodes"][1]["translation"] = json!([0.0, 1e39, 0.0]))),
        Case::new("gltf_positions_nan", "gltf", Err(&["accessors/0", "finite"]), gltf_with(|_, bin, o| put_f32(bin, o[V_POS] + 16, f32::NAN))),
        Case::new("gltf_joint_slot_out_of_range", "gltf", Err(&["accessors/1", "slot"]), gltf_with(|_, bin, o| bin[o[V_JOINTS] + 8] = 7)),
        Case::new("gltf_vertex_index_out_of_range", "gltf", Err(&["accessors/3", "vertices"]), gltf_with(|_, bin, o| bin[o[V_INDICES] + 4] = 9)),
        Case::new("gltf_too_few_inverse_binds", "gltf", Err(&["accessors/4", "inverse bind"]), gltf_json(|j| j["accessors"][4]["count"] = json!(1))),
        Case::new("gltf_times_wrong_type", "gltf", Err(&["accessors/5", "SCALAR"]), gltf_json(|j| j["accessors"][5]["type"] = json!("VEC2"))),
        Case::new("gltf_times_wrong_component_type", "gltf", Err(&["accessors/5", "FLOAT"]), gltf_json(|j| j["accessors"][5]["componentType"] = json!(5121))),
        Case::new("gltf_invalid_component_type", "gltf", Err(&["accessors/5", "componentType"]), gltf_json(|j| j["accessors"][5]["componentType"] = json!(1234))),
        Case::new("gltf_sparse_huge_without_view", "gltf", Err(&["accessors/5", "allowance"]), gltf_json(|j| {
            j["accessors"][5] = json!({ "componentType": 5126, "count": 4_000_000_000u64, "type": "SCALAR",
                "sparse": { "count": 1, "indices": { "bufferView": 3, "componentType": 5123 }, "values": { "bufferView": 5 } } });
        })).both(20, 16),
        Case::new("gltf_sparse_index_beyond_count", "gltf", Err(&["accessors/5/sparse", "beyond"]), gltf_json(|j| {
            j["accessors"][5]["sparse"] = json!({ "count": 3, "indices": { "bufferView": 4, "componentType": 5125 }, "values": { "bufferView": 5 } });
        })),
        Case::new("gltf_sparse_count_beyond_count", "gltf", Err(&["accessors/5/sparse"]), gltf_json(|j| {
            j["accessors"][5]["sparse"] = json!({ "count": 9, "indices": { "bufferView": 4, "componentType": 5125 }, "values": { "bufferView": 4 } });
        })),
        Case::new("gltf_non_utf8_name", "gltf", Err(&["JSON", "UTF-8|unicode"]), non_utf8_name),
        Case::new("gltf_non_utf8_before_json", "gltf", Err(&["JSON"]), { let mut v = vec![0xFF, 0xFE]; v.extend(gltf_with(|_, _, _| {})); v }),
        Case::new("either_gltf_utf8_bom", "gltf", Either(&["JSON"]), { let mut v = "\u{FEFF}".as_bytes().to_vec(); v.extend(gltf_with(|_, _, _| {})); v }),
        Case::lazy("gltf_chain_10000_nodes", "gltf", Err(&["deeper|depth|nested"]), || gltf_chain(10_000)).both(20, 128),
        Case::lazy("either_gltf_extras_nested_1000000_deep", "gltf", Either(&["JSON", "recursion|depth|nest"]), || {
            let base = String::from_utf8(gltf_with(|_, _, _| {})).unwrap();
            let nested = format!("{{\"extras\":{}1{},", "[".repeat(1_000_000), "]".repeat(1_000_000));
            base.replacen('{', &nested, 1).into_bytes()
        })
        .child(20, 128),
        Case::lazy("either_gltf_unknown_key_nested_1000000_deep", "gltf", Either(&["JSON", "recursion|depth|nest"]), || {
            let base = String::from_utf8(gltf_with(|_, _, _| {})).unwrap();
            let nested = format!("{{\"x-unknown\":{}1{},", "[".repeat(1_000_000), "]".repeat(1_000_000));
            base.replacen('{', &nested, 1).into_bytes()
        })
        .child(20, 128),
        Case::lazy("either_gltf_node_extras_nested_1000000_deep", "gltf", Either(&["JSON", "recursion|depth|nest"]), || {
            gltf_json(|j| j["nodes"][0]["extras"] = json!("@DEEP@")).iter().map(|&c| c as char).collect::<String>()
                .replace("\"@DEEP@\"", &format!("{}1{}", "{\"a\":".repeat(1_000_000), "}".repeat(1_000_000)))
                .into_bytes()
        })
        .child(20, 128),
        Case::lazy("gltf_flat_5000_joints", "gltf", Err(&["joint", "limit"]), || gltf_flat_joints(5000)),
        Case::lazy("either_gltf_1000_channels_on_one_node", "gltf", Either(&["channel|target|frame|allowance|limit"]), || gltf_many_tracks(1000)).child(20, 128),
        Case::lazy("either_gltf_skin_joints_vs_targets", "gltf", Either(&["joint|target|channel"]), || gltf_skin_vs_targets(2_000_000, 50_000)).child(20, 128),
    ]
}

// ---------------------------------------------------------------------------------------
// In-process corpus runs
// ---------------------------------------------------------------------------------------

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("corpus")
}

fn write_files(dir: &Path, case: &Case, bytes: &[u8]) -> PathBuf {
    let path = dir.join(format!("{}.{}", case.name, case.ext));
    std::fs::write(&path, bytes).unwrap();
    for (name, data) in &case.side {
        std::fs::write(dir.join(name), data).unwrap();
    }
    path
}

fn run_corpus(title: &str, cases: Vec<Case>) {
    let dir = tempfile::tempdir().unwrap();
    let write_corpus = std::env::var_os("HOSTILE_WRITE_CORPUS").is_some();
    if write_corpus {
        std::fs::create_dir_all(corpus_dir()).unwrap();
    }
    let mut report = Vec::new();
    let mut failures = Vec::new();
    let mut names = std::collections::HashSet::new();
    let started = Instant::now();
    for case in &cases {
        assert!(names.insert(case.name), "duplicate case name {}", case.name);
        if case.run == Where::Child {
            continue;
        }
        let bytes = (case.gen)();
        let file_name = format!("{}.{}", case.name, case.ext);
        let path = write_files(dir.path(), case, &bytes);
        if write_corpus && bytes.len() <= CORPUS_FILE_LIMIT {
            write_files(&corpus_dir(), case, &bytes);
        }
        let load_path = path.clone();
        let load = run_in_thread(
            move || load_clip(&load_path, &ImportOptions::default()),
            case.check,
        );
        let (label, base, ext) = (file_name.clone(), dir.path().to_path_buf(), case.ext);
        let parse = run_in_thread(move || parse_bytes(&bytes, &label, ext, &base), case.check);
        for (via, (outcome, elapsed)) in [("load_clip", load), ("parse", parse)] {
            match judge(case.expect, &file_name, &outcome, elapsed) {
                Ok(status) => report.push(format!(
                    "  pass  {:<48} {via:<9} {elapsed:>9.2?}  {status}",
                    case.name
                )),
                Err(why) => {
                    report.push(format!(
                        "  FAIL  {:<48} {via:<9} {elapsed:>9.2?}  {why}",
                        case.name
                    ));
                    failures.push(format!("{} via {via}: {why}", case.name));
                }
            }
        }
    }
    let ran = cases.iter().filter(|c| c.run != Where::Child).count();
    eprintln!(
        "{title} hostile inputs: {ran} cases × 2 entry points in {:.2?}, {} failed\n{}",
        started.elapsed(),
        failures.len(),
        report.join("\n")
    );
    assert!(
        failures.is_empty(),
        "{title}: {} of {} calls failed:\n{}",
        failures.len(),
        2 * ran,
        failures.join("\n")
    );
}

#[test]
fn bvh_hostile_inputs() {
    run_corpus("BVH", bvh_cases());
}

#[test]
fn gltf_hostile_inputs() {
    run_corpus("glTF/GLB", gltf_cases());
}

#[test]
fn fbx_hostile_inputs() {
    let cases = fbx_cases::fbx_cases();
    let refused = cases
        .iter()
        .filter(|c| matches!(c.expect, Expect::Err(_)))
        .count();
    assert!(
        refused >= 40,
        "{refused} FBX cases that must fail, fewer than 40"
    );
    eprintln!(
        "FBX: {} cases, {refused} of them must fail with a clear error",
        cases.len()
    );
    run_corpus("FBX", cases);
}

// ---------------------------------------------------------------------------------------
// Child processes: memory, stack overflows, aborts, hangs
// ---------------------------------------------------------------------------------------

fn vm_hwm_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

/// The entry point of the child processes `isolated_hostile_inputs` starts: loads one
/// file (`HOSTILE_CHILD_FILE`) by `load_clip` or by `parse` (`HOSTILE_CHILD_MODE`) and
/// prints one result line with the peak memory before and after.
#[test]
#[ignore = "run by isolated_hostile_inputs in a child process"]
fn isolated_child() {
    let Some(file) = std::env::var_os("HOSTILE_CHILD_FILE") else {
        return;
    };
    let path = PathBuf::from(file);
    let mode = std::env::var("HOSTILE_CHILD_MODE").unwrap_or_default();
    let label = std::env::var("HOSTILE_CHILD_LABEL").unwrap_or_default();
    let before = vm_hwm_kb();
    let start = Instant::now();
    let r = guarded(|| {
        let clip = if mode == "load" {
            load_clip(&path, &ImportOptions::default())
        } else {
            let bytes = std::fs::read(&path).unwrap();
            let ext = path
                .extension()
                .and_then(|e| e.to_str())
                .unwrap_or_default()
                .to_string();
            parse_bytes(&bytes, &label, &ext, path.parent().unwrap())
        };
        clip.map(|c| summarize(&c))
    });
    let elapsed = start.elapsed();
    let after = vm_hwm_kb();
    let (kind, text, problem) = match r {
        Ok(Ok((summary, problem))) => ("ok", summary, problem.unwrap_or_else(|| "-".into())),
        Ok(Err(e)) => ("err", e.to_string(), "-".into()),
        Err(p) => ("panic", p, "-".into()),
    };
    let clean = |s: &str| s.replace(['\n', '\t'], " ");
    println!(
        "\nHOSTILE-RESULT\t{kind}\t{}\t{before}\t{after}\t{}\t{}",
        elapsed.as_micros(),
        clean(&text),
        clean(&problem)
    );
}

struct ChildRun {
    outcome: Outcome,
    elapsed: Duration,
    growth_bytes: Option<u64>,
}

fn run_child(path: &Path, mode: &str, label: &str) -> ChildRun {
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {CHILD_VLIMIT_KB} 2>/dev/null; exec \"$0\" \"$@\""
        ))
        .arg(&exe)
        .args([
            "isolated_child",
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("HOSTILE_CHILD_FILE", path)
        .env("HOSTILE_CHILD_MODE", mode)
        .env("HOSTILE_CHILD_LABEL", label)
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start a child test process");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let out_reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if start.elapsed() > HANG_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stdout = out_reader.join().unwrap_or_default();
    let stderr = err_reader.join().unwrap_or_default();
    let Some(status) = status else {
        return ChildRun {
            outcome: Outcome::Hang,
            elapsed: HANG_LIMIT,
            growth_bytes: None,
        };
    };
    // libtest prints "test isolated_child ... " on the same line first.
    let line = stdout
        .find("HOSTILE-RESULT\t")
        .and_then(|at| stdout[at..].lines().next());
    let Some(fields) = line
        .map(|l| l.split('\t').collect::<Vec<_>>())
        .filter(|f| f.len() == 7)
    else {
        let tail: String = stderr
            .lines()
            .filter(|l| !l.trim().is_empty())
            .take(6)
            .collect::<Vec<_>>()
            .join(" | ");
        return ChildRun {
            outcome: Outcome::Crash(format!(
                "the child process died ({status}) after {:.2?}: {tail}",
                start.elapsed()
            )),
            elapsed: start.elapsed(),
            growth_bytes: None,
        };
    };
    let elapsed = Duration::from_micros(fields[2].parse().unwrap_or(0));
    let before: u64 = fields[3].parse().unwrap_or(0);
    let after: u64 = fields[4].parse().unwrap_or(0);
    let outcome = match fields[1] {
        "ok" => Outcome::Ok(
            fields[5].to_string(),
            (fields[6] != "-").then(|| fields[6].to_string()),
        ),
        "err" => Outcome::Err(fields[5].to_string()),
        _ => Outcome::Panic(fields[5].to_string()),
    };
    ChildRun {
        outcome,
        elapsed,
        growth_bytes: Some(after.saturating_sub(before) * 1024),
    }
}

#[test]
fn isolated_hostile_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let mut report = Vec::new();
    let mut failures = Vec::new();
    let started = Instant::now();
    let cases: Vec<Case> = bvh_cases()
        .into_iter()
        .chain(gltf_cases())
        .chain(fbx_cases::fbx_cases())
        .filter(|c| c.run != Where::InProcess)
        .collect();
    for case in &cases {
        let bytes = (case.gen)();
        let input = (bytes.len() + case.side.iter().map(|s| s.1.len()).sum::<usize>()) as u64;
        let file_name = format!("{}.{}", case.name, case.ext);
        let path = write_files(dir.path(), case, &bytes);
        drop(bytes);
        for mode in ["load", "parse"] {
            let via = if mode == "load" { "load_clip" } else { "parse" };
            let run = run_child(&path, mode, &file_name);
            let (factor, slack) = case.mem;
            let allowed = factor * input + slack * MIB;
            let verdict = judge(case.expect, &file_name, &run.outcome, run.elapsed).and_then(|status| match run.growth_bytes {
                Some(g) if g > allowed => Err(format!(
                    "peak memory grew {:.1} MiB, more than {factor}× the {:.1} MiB input + {slack} MiB ({status})",
                    g as f64 / MIB as f64,
                    input as f64 / MIB as f64
                )),
                Some(g) => Ok(format!("{status} [peak +{:.1} MiB for {:.2} MiB in]", g as f64 / MIB as f64, input as f64 / MIB as f64)),
                None => Ok(status),
            });
            match verdict {
                Ok(status) => report.push(format!(
                    "  pass  {:<52} {via:<9} {:>9.2?}  {status}",
                    case.name, run.elapsed
                )),
                Err(why) => {
                    report.push(format!(
                        "  FAIL  {:<52} {via:<9} {:>9.2?}  {why}",
                        case.name, run.elapsed
                    ));
                    failures.push(format!("{} via {via}: {why}", case.name));
                }
            }
        }
    }
    eprintln!(
        "isolated hostile inputs: {} cases × 2 entry points in child processes in {:.2?}, {} failed\n{}",
        cases.len(),
        started.elapsed(),
        failures.len(),
        report.join("\n")
    );
    assert!(
        failures.is_empty(),
        "{} of {} isolated calls failed:\n{}",
        failures.len(),
        2 * cases.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------
// Files kept in tests/corpus/
// ---------------------------------------------------------------------------------------

#[test]
fn corpus_folder_files() {
    let Ok(entries) = std::fs::read_dir(corpus_dir()) else {
        eprintln!("no tests/corpus folder");
        return;
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| ["bvh", "gltf", "glb", "fbx"].contains(&e))
        })
        .collect();
    paths.sort();
    let mut failures = Vec::new();
    let mut total = 0u64;
    for path in &paths {
        total += std::fs::metadata(path).map_or(0, |m| m.len());
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let expect = if name.starts_with("ok_") {
            Expect::Ok
        } else if name.starts_with("either_") {
            Expect::Either(&[])
        } else {
            Expect::Err(&[])
        };
        let p = path.clone();
        let (outcome, elapsed) =
            run_in_thread(move || load_clip(&p, &ImportOptions::default()), None);
        if let Err(why) = judge(expect, &name, &outcome, elapsed) {
            failures.push(format!("{name}: {why}"));
        }
    }
    eprintln!(
        "tests/corpus: {} files, {total} bytes, {} failed",
        paths.len(),
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "corpus files failed:\n{}",
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------
// Byte-mutation sweep
// ---------------------------------------------------------------------------------------

struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }

    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "2",
    "3",
    "7",
    "255",
    "256",
    "4096",
    "65535",
    "65536",
    "1000000",
    "2147483648",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "1e400",
    "-1e400",
    "1e-400",
    "1e38",
    "3.5e38",
    "nan",
    "inf",
    "-inf",
    "0.0000001",
    "1.5",
    "-2.5",
];

const TOKENS: &[&[u8]] = &[
    b"{",
    b"}",
    b"[",
    b"]",
    b"\"",
    b",",
    b":",
    b"\n",
    b"\r\n",
    b"\t",
    b" ",
    b"\0",
    b"\xFF",
    b"\xC3",
    b"\xEF\xBB\xBF",
    b"\\u0000",
    b"\\ud800",
    b"null",
    b"true",
    b"[]",
    b"{}",
    b"JOINT X {",
    b"End Site {",
    b"ROOT R {",
    b"MOTION",
    b"CHANNELS 6",
    b"CHANNELS 0",
    b"OFFSET 0 0 0",
    b"}\n",
    b"Frames: 1000000",
    b"\"children\":[0]",
    b"\"byteStride\":252,",
    b"\"sparse\":{},",
];

const WORDS: &[u32] = &[
    0,
    1,
    4,
    8,
    12,
    0x7FFF_FFFF,
    0x8000_0000,
    0xFFFF_FFFF,
    0xFFFF_FFF8,
    CHUNK_JSON,
    CHUNK_BIN,
    2,
];

/// 1 to 3 random edits: flip a bit, set a byte, truncate, duplicate a range, insert
/// digits, delete a range, swap a number for an extreme one, insert a structural token,
/// (binary) overwrite an aligned 32-bit word.
fn mutate(rng: &mut XorShift, input: &[u8], binary: bool) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..1 + rng.below(3) {
        let len = v.len();
        match rng.below(if binary { 9 } else { 8 }) {
            0 if len > 0 => {
                let i = rng.below(len);
                v[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                v[i] = rng.next() as u8;
            }
            2 => {
                let n = rng.below(len + 1);
                v.truncate(n);
            }
            3 if len > 0 => {
                let a = rng.below(len);
                let b = (a + 1 + rng.below(64)).min(len);
                let chunk = v[a..b].to_vec();
                let at = rng.below(len + 1);
                for _ in 0..1 + rng.below(4) {
                    v.splice(at..at, chunk.iter().copied());
                }
            }
            4 => {
                let digits: Vec<u8> = (0..1 + rng.below(12))
                    .map(|_| b'0' + rng.below(10) as u8)
                    .collect();
                let at = rng.below(len + 1);
                v.splice(at..at, digits);
            }
            5 if len > 0 => {
                let a = rng.below(len);
                let b = (a + 1 + rng.below(32)).min(len);
                v.drain(a..b);
            }
            6 if len > 0 => {
                let start = rng.below(len);
                if let Some(a) = (start..len)
                    .chain(0..start)
                    .find(|&i| v[i].is_ascii_digit())
                {
                    let b = (a..len)
                        .find(|&i| !(v[i].is_ascii_digit() || b".eE-+".contains(&v[i])))
                        .unwrap_or(len);
                    let number = NUMBERS[rng.below(NUMBERS.len())].as_bytes().to_vec();
                    v.splice(a..b, number);
                }
            }
            7 => {
                let token = TOKENS[rng.below(TOKENS.len())].to_vec();
                let at = rng.below(len + 1);
                v.splice(at..at, token);
            }
            8 if len >= 4 => {
                // Half the time one of the header and chunk-header words.
                let slot = if rng.below(2) == 0 {
                    rng.below(6.min(len / 4))
                } else {
                    rng.below(len / 4)
                };
                let word = match rng.below(4) {
                    0 => len as u32 + rng.below(9) as u32 - 4,
                    _ => WORDS[rng.below(WORDS.len())],
                };
                v[slot * 4..slot * 4 + 4].copy_from_slice(&word.to_le_bytes());
            }
            _ => {}
        }
    }
    v
}

/// Parses `count` inputs from `make` on a worker thread, each guarded and timed; a
/// mutation that panics, overruns the time limit, errs without naming the file or loads
/// a non-finite clip is a failure. Returns the number of Ok results.
fn sweep(
    name: &str,
    ext: &'static str,
    count: usize,
    make: impl Fn(usize) -> Vec<u8> + Send + 'static,
) -> usize {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let base = std::env::temp_dir();
        for i in 0..count {
            let bytes = make(i);
            let label = format!("mutant_{i:04}.{ext}");
            let start = Instant::now();
            let r = guarded(|| parse_bytes(&bytes, &label, ext, &base).map(|c| summarize(&c)));
            let elapsed = start.elapsed();
            let outcome = match r {
                Ok(Ok((s, p))) => Outcome::Ok(s, p),
                Ok(Err(e)) => Outcome::Err(e.to_string()),
                Err(p) => Outcome::Panic(p),
            };
            if tx.send((i, bytes, label, outcome, elapsed)).is_err() {
                return;
            }
        }
    });
    let mut failures = Vec::new();
    let mut oks = 0;
    let write_corpus = std::env::var_os("HOSTILE_WRITE_CORPUS").is_some();
    let started = Instant::now();
    for expected in 0..count {
        let (i, bytes, label, outcome, elapsed) = match rx.recv_timeout(HANG_LIMIT) {
            Ok(r) => r,
            Err(_) => {
                failures.push(format!(
                    "mutation {expected}: HANG or crash (no result after {HANG_LIMIT:?})"
                ));
                break;
            }
        };
        if let Outcome::Ok(..) = outcome {
            oks += 1;
        }
        if let Err(why) = judge(Expect::Either(&[]), &label, &outcome, elapsed) {
            let head: String = String::from_utf8_lossy(&bytes[..bytes.len().min(60)])
                .escape_debug()
                .collect();
            failures.push(format!(
                "mutation {i} ({} bytes, starts \"{head}\"): {why}",
                bytes.len()
            ));
            if write_corpus && failures.len() <= 8 && bytes.len() <= CORPUS_FILE_LIMIT {
                let _ = std::fs::write(
                    corpus_dir().join(format!("either_sweep_{name}_{i:04}.{ext}")),
                    &bytes,
                );
            }
        }
    }
    eprintln!(
        "{name} mutation sweep: {count} mutations in {:.2?}, {oks} loaded, {} failed",
        started.elapsed(),
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{name} sweep: {} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
    oks
}

#[test]
fn bvh_mutation_sweep() {
    sweep("bvh", "bvh", 2000, |i| {
        let mut rng =
            XorShift(0x9E37_79B9_7F4A_7C15 ^ (i as u64 + 1).wrapping_mul(0xBF58_476D_1CE4_E5B9));
        mutate(&mut rng, BVH_BASE.as_bytes(), false)
    });
}

#[test]
fn glb_mutation_sweep() {
    let glb = glb_base();
    sweep("glb", "glb", 2000, move |i| {
        let mut rng =
            XorShift(0xD1B5_4A32_D192_ED03 ^ (i as u64 + 1).wrapping_mul(0x94D0_49BB_1331_11EB));
        mutate(&mut rng, &glb, true)
    });
}

/// The JSON and BIN of the GLB mutated separately and framed again with correct chunk
/// lengths, so the edits reach the glTF semantics rather than the container.
#[test]
fn glb_reframed_mutation_sweep() {
    let GltfBase { mut json, bin, .. } = gltf_base();
    json["buffers"][0].as_object_mut().unwrap().remove("uri");
    let text = serde_json::to_vec_pretty(&json).unwrap();
    sweep("glb-reframed", "glb", 2000, move |i| {
        let mut rng =
            XorShift(0x2545_F491_4F6C_DD1D ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let j = mutate(&mut rng, &text, false);
        let b = if rng.below(4) == 0 {
            mutate(&mut rng, &bin, true)
        } else {
            bin.clone()
        };
        glb_frame(&j, Some(&b))
    });
}

/// Every JSON pointer in `v` below the root.
fn pointers(v: &Value, path: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                let p = format!("{path}/{k}");
                out.push(p.clone());
                pointers(c, &p, out);
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                let p = format!("{path}/{i}");
                out.push(p.clone());
                pointers(c, &p, out);
            }
        }
        _ => {}
    }
}

/// 1 to 4 edits that keep the JSON well-formed: a value becomes a small or extreme
/// number, another type, a copy of another value, or is removed; an array element is
/// duplicated.
fn mutate_value(rng: &mut XorShift, doc: &mut Value) {
    let extremes = [
        json!(0),
        json!(-1),
        json!(1),
        json!(2),
        json!(3),
        json!(255),
        json!(4096),
        json!(65535),
        json!(4_294_967_295u64),
        json!(4_294_967_296u64),
        json!(u64::MAX),
        json!(1e38),
        json!(-1e38),
        json!(0.5),
        json!(-0.0),
        json!(1e-45),
    ];
    for _ in 0..1 + rng.below(4) {
        let mut all = Vec::new();
        pointers(doc, "", &mut all);
        if all.is_empty() {
            return;
        }
        let p = all[rng.below(all.len())].clone();
        let op = rng.below(7);
        if op == 5 {
            let (parent, last) = p.rsplit_once('/').unwrap();
            match doc.pointer_mut(parent) {
                Some(Value::Object(m)) => {
                    m.remove(last);
                }
                Some(Value::Array(a)) => {
                    if let Ok(i) = last.parse::<usize>() {
                        if i < a.len() {
                            a.remove(i);
                        }
                    }
                }
                _ => {}
            }
            continue;
        }
        let other = doc
            .pointer(&all[rng.below(all.len())])
            .cloned()
            .unwrap_or(Value::Null);
        let Some(v) = doc.pointer_mut(&p) else {
            continue;
        };
        match op {
            0 | 1 => *v = json!(rng.below(8)),
            2 => *v = extremes[rng.below(extremes.len())].clone(),
            3 => {
                *v = match rng.below(5) {
                    0 => Value::Null,
                    1 => json!("x"),
                    2 => json!([]),
                    3 => json!({}),
                    _ => json!(true),
                }
            }
            4 => *v = other,
            _ => {
                if let Value::Array(a) = v {
                    if !a.is_empty() {
                        let e = a[rng.below(a.len())].clone();
                        for _ in 0..1 + rng.below(3) {
                            a.push(e.clone());
                        }
                    }
                }
            }
        }
    }
}

/// Well-formed glTF JSON, edited structurally (indices, counts, offsets, types, removed
/// keys), framed as a GLB with the base bin (sometimes bit-flipped): reaches the
/// semantic checks that byte edits mostly stop short of.
#[test]
fn glb_structural_mutation_sweep() {
    let GltfBase { mut json, bin, .. } = gltf_base();
    json["buffers"][0].as_object_mut().unwrap().remove("uri");
    sweep("glb-structural", "glb", 5000, move |i| {
        let mut rng =
            XorShift(0x6A09_E667_F3BC_C908 ^ (i as u64 + 1).wrapping_mul(0xBF58_476D_1CE4_E5B9));
        let mut doc = json.clone();
        mutate_value(&mut rng, &mut doc);
        let b = if rng.below(4) == 0 {
            mutate(&mut rng, &bin, true)
        } else {
            bin.clone()
        };
        glb_frame(&serde_json::to_vec(&doc).unwrap(), Some(&b))
    });
}

/// Fixed-seed byte mutations of the valid binary and ASCII FBX bases (a short, repeatable
/// stand-in for `cargo fuzz run fbx`).
#[test]
fn fbx_mutation_sweep() {
    let binary = fbx_cases::binary_base();
    sweep("fbx-binary", "fbx", 2000, move |i| {
        let mut rng =
            XorShift(0x8C2B_6E1F_03A9_D457 ^ (i as u64 + 1).wrapping_mul(0x94D0_49BB_1331_11EB));
        mutate(&mut rng, &binary, true)
    });
    let ascii = fbx_cases::ascii_base();
    sweep("fbx-ascii", "fbx", 2000, move |i| {
        let mut rng =
            XorShift(0x5F3A_91C7_2B6D_E048 ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        mutate(&mut rng, &ascii, false)
    });
}

/// A skin weight outside 0 to 1, or not finite, is repaired rather than refused (the
/// character is kept), and the reader says so: how many, the worst, what was done. Each
/// vertex's weights then sum to 1.
#[test]
fn bad_skin_weights_are_repaired_and_said() {
    let dir = tempfile::tempdir().unwrap();
    for (name, weights) in [
        ("above_one", "1,1.5,0.25"),
        ("huge", "1,1e30,0.25"),
        ("negative", "1,-2,0.25"),
        ("nan", "1,nan,0.25"),
        ("inf", "1,1e999,0.25"),
    ] {
        let path = dir.path().join(format!("{name}.fbx"));
        std::fs::write(&path, fbx_cases::skinned_with(|v| v[2] = weights)).unwrap();
        let imported = motion_engine::import::import_clip(&path, &ImportOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            imported
                .notes
                .iter()
                .any(|n| n.contains("skin weights outside 0 to 1") && n.contains("repaired")),
            "{name}: {:?}",
            imported.notes
        );
        let mesh = imported.clip.mesh.expect("the mesh is kept");
        for w in mesh.primitives.iter().flat_map(|p| &p.weights) {
            let sum: f32 = w.iter().sum();
            assert!(
                w.iter().all(|x| x.is_finite() && *x >= 0.0) && (sum - 1.0).abs() < 1e-5,
                "{name}: {w:?}"
            );
        }
    }
    // In range: nothing to say.
    let path = dir.path().join("good.fbx");
    std::fs::write(&path, fbx_cases::skinned_with(|_| {})).unwrap();
    let imported = motion_engine::import::import_clip(&path, &ImportOptions::default()).unwrap();
    assert!(imported.notes.is_empty(), "{:?}", imported.notes);
}
