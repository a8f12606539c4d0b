//! The command line as a user runs it: the built binary driven with
//! `std::process::Command` on the committed assets (`inspect`, `correspond`,
//! `transfer` with and without `--pairs`), and its errors (no manual pairs for a target
//! without example motion, a truncated file, an unknown option).

use motion_engine::character::Character;
use motion_engine::import::{load_clip, ImportOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name)
}

fn arg(p: &Path) -> String {
    p.to_str().expect("a UTF-8 path").to_string()
}

/// Runs the binary in `dir` with `args`.
fn cli(dir: &Path, args: &[String]) -> Output {
    let started = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_motion-analogies"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("the binary runs");
    eprintln!(
        "motion-analogies {} -> {:?} in {:.2} s",
        args.join(" "),
        out.status.code(),
        started.elapsed().as_secs_f64()
    );
    out
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| (*s).to_string()).collect()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_success(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        stdout(o),
        stderr(o)
    );
}

/// Fails with a non-zero exit and returns stderr.
fn assert_failure(o: &Output) -> String {
    assert!(
        !o.status.success(),
        "expected a failure, got exit 0\nstdout:\n{}",
        stdout(o)
    );
    assert_ne!(
        o.status.code(),
        None,
        "killed by a signal (a panic or crash), not an error exit"
    );
    let err = stderr(o);
    assert!(!err.contains("panicked"), "a panic, not an error:\n{err}");
    assert!(err.starts_with("error: "), "stderr: {err}");
    err
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn number(v: &Value, what: &str) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"));
    assert!(x.is_finite(), "{what} = {x}");
    x
}

/// Joints, frames and fps as the BVH text itself states them.
fn bvh_header(path: &Path) -> (usize, usize, f64) {
    let text = std::fs::read_to_string(path).unwrap();
    let joints = text
        .lines()
        .filter(|l| matches!(l.split_whitespace().next(), Some("ROOT" | "JOINT")))
        .count();
    let value = |key: &str| -> f64 {
        let line = text.lines().find(|l| l.starts_with(key)).unwrap();
        line[key.len()..].trim().parse().unwrap()
    };
    (
        joints,
        value("Frames:") as usize,
        (1.0 / value("Frame Time:")).round(),
    )
}

#[test]
fn inspect_prints_joints_frames_and_fps_as_json() {
    let dir = tempfile::tempdir().unwrap();
    let dog = asset("dog_walk.bvh");
    let o = cli(
        dir.path(),
        &[strings(&["inspect"]), vec![arg(&dog)], strings(&["--json"])].concat(),
    );
    assert_success(&o);
    let info: Value = serde_json::from_str(&stdout(&o))
        .unwrap_or_else(|e| panic!("not JSON ({e}):\n{}", stdout(&o)));
    let (joints, frames, fps) = bvh_header(&dog);
    assert_eq!(info["joints"], joints, "{info}");
    assert_eq!(info["frames"], frames, "{info}");
    assert_eq!(number(&info["fps"], "fps"), fps, "{info}");
    assert_eq!(info["name"], "dog_walk");
    let clip = load_clip(&dog, &ImportOptions::default()).unwrap();
    assert_eq!(
        info["body_dofs"],
        Character::new(clip.skeleton.clone(), Some(&clip)).dof_count()
    );
}

/// Writes pairs.json with `correspond` into `dir` and returns it parsed.
fn correspond(dir: &Path) -> Vec<Value> {
    let o = cli(
        dir,
        &[
            strings(&["correspond", "--source"]),
            vec![arg(&asset("human_walk.bvh"))],
            strings(&["--target"]),
            vec![arg(&asset("dog_walk.bvh"))],
            strings(&["--out", "pairs.json"]),
        ]
        .concat(),
    );
    assert_success(&o);
    assert!(stdout(&o).contains("wrote pairs.json"), "{}", stdout(&o));
    read_json(&dir.join("pairs.json"))
        .as_array()
        .expect("a list of pairs")
        .clone()
}

/// The joint a marker name refers to: `JOINT`, `JOINT.end` or `PARENT~CHILD`.
fn marker_joints(marker: &str) -> Vec<String> {
    marker
        .split('~')
        .map(|j| j.trim_end_matches(".end").to_string())
        .collect()
}

#[test]
fn correspond_writes_signed_and_scaled_pairs() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = correspond(dir.path());
    let dog = load_clip(&asset("dog_walk.bvh"), &ImportOptions::default()).unwrap();
    let human = load_clip(&asset("human_walk.bvh"), &ImportOptions::default()).unwrap();
    assert!(pairs.len() >= 10, "only {} pairs", pairs.len());
    let mut targets = Vec::new();
    for p in &pairs {
        let obj = p
            .as_object()
            .unwrap_or_else(|| panic!("not an object: {p}"));
        let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["gain", "sign", "source", "target"], "{p}");
        let (t, s) = (p["target"].as_str().unwrap(), p["source"].as_str().unwrap());
        for j in marker_joints(t) {
            assert!(
                dog.skeleton.find(&j).is_some(),
                "target marker {t}: the dog has no joint {j}"
            );
        }
        for j in marker_joints(s) {
            assert!(
                human.skeleton.find(&j).is_some(),
                "source marker {s}: the human has no joint {j}"
            );
        }
        let sign = number(&p["sign"], "sign");
        assert!(sign == 1.0 || sign == -1.0, "{p}");
        let gain = number(&p["gain"], "gain");
        assert!(gain > 0.0 && gain <= 3.0, "{p}");
        targets.push(t.to_string());
    }
    let count = targets.len();
    targets.sort();
    targets.dedup();
    assert_eq!(targets.len(), count, "a target marker is matched twice");
}

fn transfer_args(out: &str, report: &str) -> Vec<String> {
    [
        strings(&["transfer", "--quiet", "--source"]),
        vec![arg(&asset("human_walk.bvh"))],
        strings(&["--source-new"]),
        vec![arg(&asset("human_march.bvh"))],
        strings(&["--target"]),
        vec![arg(&asset("dog_walk.bvh"))],
        strings(&["--out", out, "--report", report]),
    ]
    .concat()
}

fn keys(v: &Value) -> Vec<&str> {
    let mut k: Vec<&str> = v
        .as_object()
        .unwrap_or_else(|| panic!("not an object: {v}"))
        .keys()
        .map(String::as_str)
        .collect();
    k.sort_unstable();
    k
}

/// The report has every measure of ALGORITHM.md §7 with sane values.
fn check_report(r: &Value) {
    for key in [
        "objective",
        "iterations",
        "converged",
        "timings_secs",
        "components",
        "max_abs_cos_between_columns",
        "pose_constraint_residuals_rad",
        "foot_skate_h_per_sec",
        "frames",
        "fps",
        "target_dofs",
        "correspondence",
    ] {
        assert!(
            r.get(key).is_some(),
            "the report lacks '{key}': {:?}",
            keys(r)
        );
    }
    let total = number(&r["objective"]["total"], "objective.total");
    assert!(total >= 0.0);
    if let Some(initial) = r.get("initial_objective") {
        assert!(
            total < number(initial, "initial_objective"),
            "E did not fall"
        );
    }
    let iterations = r["iterations"].as_u64().expect("iterations is a count");
    assert!(iterations >= 1);
    assert_eq!(r["converged"], true);
    let t = &r["timings_secs"];
    for stage in [
        "import",
        "pca",
        "correspondence",
        "solve",
        "export",
        "total",
    ] {
        let secs = number(&t[stage], &format!("timings_secs.{stage}"));
        assert!(secs >= 0.0, "{stage}: {secs}");
    }
    assert!(
        number(&t["solve"], "solve") > 0.0,
        "the solve took no time: {t}"
    );
    assert!(
        number(&t["total"], "total") >= number(&t["solve"], "solve"),
        "{t}"
    );
    assert!(r["components"].as_u64().expect("components is a count") >= 1);
    assert!(number(&r["max_abs_cos_between_columns"], "max |cos|") < 1e-6);
    assert_eq!(
        r["pose_constraint_residuals_rad"],
        Value::Array(Vec::new()),
        "no constraints given"
    );
    let skate = &r["foot_skate_h_per_sec"];
    let per = skate["per_foot"]
        .as_object()
        .expect("per_foot is an object");
    assert!(!per.is_empty(), "no foot touches the ground: {skate}");
    assert_eq!(skate["feet_in_contact"], per.len());
    let mean = number(&skate["mean"], "foot skate mean");
    let values: Vec<f64> = per.values().map(|v| number(v, "per foot")).collect();
    assert!(
        (mean - values.iter().sum::<f64>() / values.len() as f64).abs() < 1e-9,
        "{skate}"
    );
    let (_, frames, _) = bvh_header(&asset("human_march.bvh"));
    assert_eq!(r["frames"], frames, "Q_B' has A''s frames");
    assert_eq!(number(&r["fps"], "fps"), 30.0);
    let dog = load_clip(&asset("dog_walk.bvh"), &ImportOptions::default()).unwrap();
    assert_eq!(
        r["target_dofs"],
        Character::new(dog.skeleton.clone(), Some(&dog)).dof_count()
    );
    let matches = r["correspondence"]
        .as_array()
        .expect("correspondence is a list");
    assert!(!matches.is_empty());
    for m in matches {
        assert_eq!(
            keys(m),
            [
                "gain",
                "manual",
                "score",
                "sign",
                "source_marker",
                "target_marker"
            ],
            "{m}"
        );
        assert!(
            m["target_marker"].is_string() && m["source_marker"].is_string(),
            "{m}"
        );
        number(&m["score"], "score");
        assert!(number(&m["sign"], "sign").abs() == 1.0, "{m}");
        assert!(number(&m["gain"], "gain") >= 0.0, "{m}");
        assert!(m["manual"].is_boolean(), "{m}");
    }
}

#[test]
fn transfer_writes_the_clip_and_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let o = cli(dir.path(), &transfer_args("out.glb", "report.json"));
    assert_success(&o);
    let glb = std::fs::read(dir.path().join("out.glb")).expect("out.glb is written");
    assert_eq!(&glb[..4], b"glTF", "a binary glTF");
    let back = load_clip(&dir.path().join("out.glb"), &ImportOptions::default()).unwrap();
    let r = read_json(&dir.path().join("report.json"));
    check_report(&r);
    assert_eq!(
        r["frames"],
        back.frame_count(),
        "the report counts the written clip's frames"
    );
    let matches = r["correspondence"].as_array().unwrap();
    assert!(
        matches.iter().all(|m| m["manual"] == false),
        "no pairs given, yet manual matches"
    );
}

#[test]
fn transfer_takes_the_pairs_correspond_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let pairs = correspond(dir.path());
    let args = [
        transfer_args("out.bvh", "report.json"),
        strings(&["--pairs", "pairs.json"]),
    ]
    .concat();
    let o = cli(dir.path(), &args);
    assert_success(&o);
    assert!(dir.path().join("out.bvh").is_file());
    let r = read_json(&dir.path().join("report.json"));
    check_report(&r);
    let matches = r["correspondence"].as_array().unwrap();
    assert_eq!(matches.len(), pairs.len(), "one match per pair");
    for (m, p) in matches.iter().zip(&pairs) {
        assert_eq!(m["manual"], true, "{m}");
        assert_eq!(m["target_marker"], p["target"], "{m} vs {p}");
        assert_eq!(m["source_marker"], p["source"], "{m} vs {p}");
        assert_eq!(m["sign"], p["sign"], "{m} vs {p}");
        assert!(
            (number(&m["gain"], "gain") - number(&p["gain"], "gain")).abs() < 1e-12,
            "{m} vs {p}"
        );
    }
}

#[test]
fn target_skeleton_without_pairs_asks_for_manual_pairs() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        strings(&["transfer", "--quiet", "--source"]),
        vec![arg(&asset("human_walk.bvh"))],
        strings(&["--source-new"]),
        vec![arg(&asset("human_march.bvh"))],
        strings(&["--target-skeleton"]),
        vec![arg(&asset("spider.bvh"))],
        strings(&["--out", "spider.glb"]),
    ]
    .concat();
    let o = cli(dir.path(), &args);
    let err = assert_failure(&o);
    assert!(err.contains("manual pairs"), "{err}");
    assert!(
        !dir.path().join("spider.glb").exists(),
        "nothing is written on failure"
    );
}

/// "error: FILE, line N: ..." names `file` and a line of it.
fn assert_names_file_and_line(err: &str, file: &Path) {
    let name = arg(file);
    assert!(err.contains(&name), "stderr does not name {name}: {err}");
    let after = &err[err
        .find(", line ")
        .unwrap_or_else(|| panic!("no line number: {err}"))
        + 7..];
    let line: usize = after[..after.find(':').unwrap()]
        .parse()
        .unwrap_or_else(|_| panic!("no line number: {err}"));
    let lines = std::fs::read_to_string(file).unwrap().lines().count();
    assert!(
        (1..=lines).contains(&line),
        "line {line} of a {lines}-line file: {err}"
    );
}

#[test]
fn truncated_bvh_is_an_error_naming_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(asset("dog_walk.bvh")).unwrap();
    let motion = text.find("MOTION").unwrap();
    // Cut inside the motion data (a few frames and half a row) and inside the hierarchy.
    let cuts = [
        ("cut_motion.bvh", motion + (text.len() - motion) / 20),
        ("cut_hierarchy.bvh", motion / 3),
    ];
    for (name, at) in cuts {
        let path = dir.path().join(name);
        std::fs::write(&path, &text[..at]).unwrap();
        let o = cli(
            dir.path(),
            &[strings(&["inspect"]), vec![arg(&path)]].concat(),
        );
        assert_names_file_and_line(&assert_failure(&o), &path);
    }
    // The same through transfer, as A'.
    let path = dir.path().join("cut_motion.bvh");
    let args = [
        strings(&["transfer", "--quiet", "--source"]),
        vec![arg(&asset("human_walk.bvh"))],
        strings(&["--source-new"]),
        vec![arg(&path)],
        strings(&["--target"]),
        vec![arg(&asset("dog_walk.bvh"))],
        strings(&["--out", "out.glb"]),
    ]
    .concat();
    let o = cli(dir.path(), &args);
    let err = assert_failure(&o);
    assert_names_file_and_line(&err, &path);
    assert!(err.contains("declared frames"), "{err}");
    assert!(!dir.path().join("out.glb").exists());
}

#[test]
fn unknown_option_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let o = cli(
        dir.path(),
        &[
            strings(&["inspect"]),
            vec![arg(&asset("dog_walk.bvh"))],
            strings(&["--frobnicate", "3"]),
        ]
        .concat(),
    );
    let err = assert_failure(&o);
    assert!(err.contains("unexpected argument '--frobnicate'"), "{err}");
    assert!(stdout(&o).is_empty(), "nothing inspected: {}", stdout(&o));

    let args = [
        transfer_args("out.glb", "report.json"),
        strings(&["--frobnicate", "3"]),
    ]
    .concat();
    let o = cli(dir.path(), &args);
    let err = assert_failure(&o);
    assert!(err.contains("unexpected argument '--frobnicate'"), "{err}");
    assert!(
        !dir.path().join("out.glb").exists(),
        "a typo must stop the run before it writes"
    );

    let o = cli(dir.path(), &strings(&["frobnicate"]));
    let err = assert_failure(&o);
    assert!(
        err.contains("unrecognized subcommand 'frobnicate'") && err.contains("Usage:"),
        "{err}"
    );
}

#[test]
fn an_output_that_cannot_be_written_is_refused_before_the_solve() {
    let dir = tempfile::tempdir().unwrap();
    // /sys refuses new files even to root, so the check holds under CI's root too.
    for (out, report, expected) in [
        (
            "b.fbx",
            "r.json",
            "--out b.fbx: the output must end in .glb, .gltf, .bvh",
        ),
        (
            "missing/b.glb",
            "r.json",
            "--out missing/b.glb: cannot be written",
        ),
        (
            "/sys/b.glb",
            "r.json",
            "--out /sys/b.glb: cannot be written",
        ),
        (
            "b.glb",
            "nowhere/r.json",
            "--report nowhere/r.json: cannot be written",
        ),
        (
            "b.glb",
            "r.txt",
            "--report r.txt: the output must end in .json",
        ),
    ] {
        let started = Instant::now();
        let err = assert_failure(&cli(dir.path(), &transfer_args(out, report)));
        let secs = started.elapsed().as_secs_f64();
        assert!(err.contains(expected), "{out}, {report}: {err}");
        assert_eq!(err.lines().count(), 1, "one line: {err}");
        assert!(secs < 1.0, "{out}, {report}: refused after {secs:.2} s");
        // Nothing was solved: a solve would have written its report.
        assert!(
            !dir.path().join("r.json").exists(),
            "{out}: a report was written"
        );
        assert!(!dir.path().join("b.glb").exists());
    }
    let err = assert_failure(&cli(dir.path(), &transfer_args("missing/b.glb", "r.json")));
    assert!(
        err.contains("does not exist") && err.contains("create it first"),
        "{err}"
    );
}

/// The subcommands, each with `--help`.
const SUBCOMMANDS: [&str; 7] = [
    "app",
    "inspect",
    "correspond",
    "transfer",
    "demo",
    "evaluate",
    "bench",
];

#[test]
fn every_subcommand_has_help() {
    let dir = tempfile::tempdir().unwrap();
    let o = cli(dir.path(), &strings(&["--help"]));
    assert_success(&o);
    for cmd in SUBCOMMANDS {
        assert!(
            stdout(&o).contains(cmd),
            "the top help lists {cmd}:\n{}",
            stdout(&o)
        );
    }
    for cmd in SUBCOMMANDS {
        for help in ["--help", "-h"] {
            let o = cli(dir.path(), &strings(&[cmd, help]));
            assert_success(&o);
            let text = stdout(&o);
            assert!(
                text.contains(&format!("Usage: motion-analogies {cmd}")),
                "{cmd} {help}:\n{text}"
            );
        }
    }
    // The flags the README lists, with their meaning.
    let o = cli(dir.path(), &strings(&["transfer", "-h"]));
    for flag in [
        "--source <A>",
        "--source-new <A2>",
        "--target <B>",
        "--target-skeleton <B>",
        "--source-range <S:E>",
        "--pairs <pairs.json>",
        "--constraints <constraints.json>",
        "--mode <MODE>",
        "--threshold <S>",
        "--components <L>",
        "--no-orthogonal",
        "--no-foot-planting",
        "--mean-shift <W>",
        "--reference",
        "--retiming <TIMING>",
        "--travel <RULE>",
        "--joint-limits",
        "--linear-solver <SOLVER>",
        "--hessian-frames <N>",
        "--out <OUT>",
        "--report <report.json>",
        "--quiet",
        "--json",
        "--animation-name <NAME>",
        "--drop-other-animations",
        "--bare-export",
        "--units-m <M>",
    ] {
        assert!(
            stdout(&o).contains(flag),
            "transfer -h lacks {flag}:\n{}",
            stdout(&o)
        );
    }
    let o = cli(dir.path(), &strings(&["help", "transfer"]));
    assert_success(&o);
    assert!(stdout(&o).contains("--source-new"), "{}", stdout(&o));
}

#[test]
fn a_misspelt_flag_gets_a_suggestion() {
    let dir = tempfile::tempdir().unwrap();
    for (typo, meant) in [
        ("--src", "--source"),
        ("--output", "--out"),
        ("--jsn", "--json"),
    ] {
        let args = [
            strings(&["transfer", typo, "x.bvh"]),
            strings(&[
                "--source-new",
                "a2.bvh",
                "--target",
                "b.bvh",
                "--out",
                "b.glb",
            ]),
        ]
        .concat();
        let err = assert_failure(&cli(dir.path(), &args));
        assert!(
            err.contains(&format!("unexpected argument '{typo}'"))
                && err.contains(&format!("a similar argument exists: '{meant}'")),
            "{typo}: {err}"
        );
    }
}

/// The settings `transfer ARGS --print-settings` resolves, as JSON.
fn printed_settings(dir: &Path, extra: &[&str]) -> Value {
    let args = [
        transfer_args("b.glb", "r.json"),
        strings(extra),
        strings(&["--print-settings"]),
    ]
    .concat();
    let o = cli(dir, &args);
    assert_success(&o);
    assert!(
        !dir.join("r.json").exists(),
        "--print-settings solves nothing"
    );
    serde_json::from_str(&stdout(&o)).unwrap_or_else(|e| panic!("{e}: {}", stdout(&o)))
}

#[test]
fn reference_is_a_preset_that_flags_override_in_any_order() {
    let dir = tempfile::tempdir().unwrap();
    let flags = [
        "--mode",
        "structural",
        "--threshold",
        "0.3",
        "--no-orthogonal",
    ];
    let after = printed_settings(dir.path(), &[&["--reference"][..], &flags].concat());
    let before = printed_settings(dir.path(), &[&flags[..], &["--reference"]].concat());
    assert_eq!(
        after, before,
        "the order of --reference and the flags matters"
    );
    assert_eq!(after["correspondence"]["mode"], "structural", "{after}");
    assert_eq!(after["correspondence"]["threshold"], 0.3, "{after}");
    assert_eq!(after["transfer"]["orthogonal"], false, "{after}");
    // The rest of the preset holds: no foot planting, no mean-shift term.
    assert_eq!(after["foot_planting"], false, "{after}");
    assert_eq!(after["transfer"]["w_mean_shift"], 0.0, "{after}");
    let reference = printed_settings(dir.path(), &["--reference"]);
    assert_eq!(reference["correspondence"]["mode"], "paper", "{reference}");
    let default = printed_settings(dir.path(), &[]);
    assert_eq!(default["foot_planting"], true, "{default}");
}

#[test]
fn progress_off_a_terminal_is_plain_lines_and_json_goes_to_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        strings(&["transfer", "--json", "--source"]),
        vec![arg(&asset("human_walk.bvh"))],
        strings(&["--source-new"]),
        vec![arg(&asset("human_march.bvh"))],
        strings(&["--source-new-range", "0:1.5", "--target"]),
        vec![arg(&asset("dog_walk.bvh"))],
        strings(&["--out", "b.bvh"]),
    ]
    .concat();
    let o = cli(dir.path(), &args);
    assert!(o.status.code().is_some_and(|c| c <= 1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        !err.contains('\r'),
        "a carriage return in the progress: {err:?}"
    );
    let iterations: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("iteration "))
        .collect();
    assert!(iterations.len() >= 2, "one line per iteration: {err}");
    assert!(iterations.iter().all(|l| l.contains(": E = ")), "{err}");
    let out: Value = serde_json::from_str(&stdout(&o))
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", stdout(&o)));
    assert_eq!(out["outputs"][0], "b.bvh", "{out}");
    assert_eq!(out["settings"]["foot_planting"], true);
    assert!(
        out["report"]["iterations"].as_u64().is_some_and(|n| n >= 1),
        "{out}"
    );
    assert!(dir.path().join("b.bvh").is_file());
}

#[test]
fn a_new_users_slips_are_named() {
    let dir = tempfile::tempdir().unwrap();
    // A mistyped flag gets the nearest one.
    let mut args = transfer_args("out.glb", "report.json");
    let out_flag = args.iter().position(|a| a == "--out").unwrap();
    args[out_flag] = "--ouput".into();
    let o = cli(dir.path(), &args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("did you mean '--out'"), "{stderr}");
    // A missing input names the flag it came from.
    let mut args = transfer_args("out.glb", "report.json");
    let source_new = args.iter().position(|a| a == "--source-new").unwrap();
    args[source_new + 1] = "no_such_walk.bvh".into();
    let o = cli(dir.path(), &args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_ne!(o.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("--source-new no_such_walk.bvh: no such file"),
        "{stderr}"
    );
    assert!(!dir.path().join("out.glb").exists());
}

#[test]
fn correspond_prints_the_body_part_map_and_takes_one_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let base = [
        strings(&["correspond", "--source"]),
        vec![arg(&asset("human_walk.bvh"))],
        strings(&["--target"]),
        vec![arg(&asset("dog_walk.bvh"))],
    ]
    .concat();
    let o = cli(dir.path(), &base);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("body-part map"), "{stdout}");
    for chain in ["spine", "limb0.R", "limb0.L", "limb1.R", "limb1.L"] {
        assert!(
            stdout.lines().any(|l| l.starts_with(chain)),
            "no line for {chain}:\n{stdout}"
        );
    }
    std::fs::write(
        dir.path().join("parts.json"),
        r#"[{"target": "limb0.R", "source": "limb0.L"}]"#,
    )
    .unwrap();
    let o = cli(
        dir.path(),
        &[base.clone(), strings(&["--part-map", "parts.json"])].concat(),
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{stdout}");
    let line = stdout
        .lines()
        .find(|l| l.starts_with("limb0.R"))
        .expect("limb0.R's line");
    assert!(
        line.contains("limb0.L") && line.contains("(by hand)"),
        "{line}"
    );
    // A wrong name is one line naming the entry and the chains the rig has.
    std::fs::write(
        dir.path().join("bad.json"),
        r#"[{"target": "wing0", "source": "limb0.L"}]"#,
    )
    .unwrap();
    let o = cli(
        dir.path(),
        &[base, strings(&["--part-map", "bad.json"])].concat(),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_ne!(o.status.code(), Some(0));
    assert!(
        stderr.contains("part map entry 0") && stderr.contains("limb1.L"),
        "{stderr}"
    );
}
