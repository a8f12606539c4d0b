//! `batch` on the project's own clips: every A' onto every B with a summary, failures
//! recorded with their cause while the rest is done, a re-run that skips what is
//! complete, shards whose outputs equal the unsharded batch's byte for byte, the
//! README's job-runner recipes run as written, and manifest output names that cannot
//! leave the output folder.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name)
}

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_motion-analogies")
}

fn batch(dir: &Path, args: &[&str]) -> Output {
    let out = Command::new(bin())
        .current_dir(dir)
        .arg("batch")
        .args(args)
        .output()
        .expect("the binary runs");
    eprintln!(
        "batch {} -> {:?}\n{}",
        args.join(" "),
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn records(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn status(r: &Value) -> &str {
    r["status"].as_str().unwrap()
}

/// A folder of A' clips: two walks that transfer, a broken file, a clip with no
/// frames and one that never moves.
fn library(dir: &Path) -> PathBuf {
    let clips = dir.join("clips");
    std::fs::create_dir_all(clips.join("more")).unwrap();
    std::fs::copy(asset("human_march.bvh"), clips.join("march.bvh")).unwrap();
    std::fs::copy(asset("human_sneaky.bvh"), clips.join("more/sneaky.bvh")).unwrap();
    std::fs::write(clips.join("broken.bvh"), "HIERARCHY\nROOT Hips\n{\n").unwrap();
    let walk = std::fs::read_to_string(asset("human_walk.bvh")).unwrap();
    let (head, motion) = walk.split_once("MOTION").unwrap();
    let mut lines = motion.lines().filter(|l| !l.trim().is_empty());
    let frames_line = lines.next().unwrap();
    let time_line = lines.next().unwrap();
    let first = lines.next().unwrap();
    assert!(frames_line.starts_with("Frames"), "{frames_line}");
    std::fs::write(
        clips.join("empty.bvh"),
        format!("{head}MOTION\nFrames: 0\n{time_line}\n"),
    )
    .unwrap();
    let still: String = std::iter::repeat_n(format!("{first}\n"), 40).collect();
    std::fs::write(
        clips.join("still.bvh"),
        format!("{head}MOTION\nFrames: 40\n{time_line}\n{still}"),
    )
    .unwrap();
    clips
}

fn setup<'a>(a: &'a str, b: &'a str) -> Vec<&'a str> {
    vec!["--source", a, "--target", b, "--quiet"]
}

#[test]
fn a_library_is_done_around_its_broken_files_and_a_rerun_skips_what_is_complete() {
    let dir = tempfile::tempdir().unwrap();
    let clips = library(dir.path());
    let (a, b) = (asset("human_walk.bvh"), asset("dog_walk.bvh"));
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let mut args = setup(a, b);
    args.extend(["--out-dir", "out", "--jobs", "2", clips.to_str().unwrap()]);
    let o = batch(dir.path(), &args);
    assert_eq!(
        o.status.code(),
        Some(1),
        "some jobs fail: the exit status says so"
    );
    let out = dir.path().join("out");
    let rs = records(&out.join("summary.jsonl"));
    assert_eq!(rs.len(), 5, "{rs:?}");
    for r in &rs {
        let file = r["source_new"].as_str().unwrap();
        let output = out.join(r["output"].as_str().unwrap());
        if file.ends_with("march.bvh") || file.ends_with("sneaky.bvh") {
            assert_eq!(status(r), "ok", "{r}");
            assert!(output.is_file(), "{}", output.display());
            assert!(r["iterations"].as_u64().unwrap() > 0);
            assert!(r["cadence_ratio"].as_f64().is_some(), "{r}");
            assert!(r["warnings"].is_array());
        } else {
            assert_eq!(status(r), "failed", "{r}");
            assert!(!output.exists(), "a failed job writes nothing");
            let cause = r["error"].as_str().unwrap();
            let expected = if file.ends_with("still.bvh") {
                "does not move"
            } else if file.ends_with("empty.bvh") {
                "frame"
            } else {
                "broken.bvh"
            };
            assert!(cause.contains(expected), "{file}: {cause}");
        }
    }
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        6,
        "a header and one line per job:\n{csv}"
    );
    assert!(csv.starts_with("job,source_new,animation,range,target,output,status,error"));

    // A re-run: every complete job is skipped, its output untouched.
    let written: Vec<(PathBuf, std::time::SystemTime)> = rs
        .iter()
        .filter(|r| status(r) == "ok")
        .map(|r| {
            let p = out.join(r["output"].as_str().unwrap());
            let t = std::fs::metadata(&p).unwrap().modified().unwrap();
            (p, t)
        })
        .collect();
    let o = batch(dir.path(), &args);
    assert_eq!(o.status.code(), Some(1));
    let again = records(&out.join("summary.jsonl"));
    let skipped = again.iter().filter(|r| status(r) == "skipped").count();
    assert_eq!(skipped, 2, "{again:?}");
    for (p, t) in written {
        assert_eq!(std::fs::metadata(&p).unwrap().modified().unwrap(), t);
    }
    // A changed setting is a new job: nothing is skipped.
    let mut changed = args.clone();
    changed.extend(["--components", "3"]);
    batch(dir.path(), &changed);
    let rerun = records(&out.join("summary.jsonl"));
    assert!(rerun.iter().all(|r| status(r) != "skipped"), "{rerun:?}");
}

#[test]
fn shards_from_the_readme_recipes_equal_the_unsharded_batch_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let clips = dir.path().join("clips");
    std::fs::create_dir_all(&clips).unwrap();
    for name in ["human_march.bvh", "human_sneaky.bvh", "human_walk.bvh"] {
        std::fs::copy(asset(name), clips.join(name)).unwrap();
    }
    std::fs::copy(asset("human_walk.bvh"), dir.path().join("A.bvh")).unwrap();
    // B is the dog, under the recipes' name for it.
    std::fs::copy(asset("dog_walk.bvh"), dir.path().join("B.bvh")).unwrap();
    let whole = batch(
        dir.path(),
        &[
            "--source",
            "A.bvh",
            "--target",
            "B.bvh",
            "--quiet",
            "--out-dir",
            "whole",
            "--jobs",
            "2",
            "clips/",
        ],
    );
    assert_eq!(whole.status.code(), Some(0));

    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let recipe = |marker: &str| -> String {
        readme
            .lines()
            .map(str::trim)
            .find(|l| l.contains("motion-analogies batch") && l.contains(marker))
            .unwrap_or_else(|| panic!("the README has no batch recipe with '{marker}'"))
            .replace("motion-analogies", bin())
            .replace("B.glb", "B.bvh")
    };
    let merge_line = recipe("--merge --out-dir out out/shard");
    let run = |line: &str, env: &[(&str, String)]| {
        let o = Command::new("bash")
            .current_dir(dir.path())
            .arg("-c")
            .arg(format!("{line} --quiet"))
            .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
            .output()
            .expect("bash runs");
        assert!(
            o.status.success(),
            "{line}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    // GNU parallel's line: run by parallel where it is installed, else as parallel
    // would run it, once per argument.
    let parallel = recipe("parallel");
    let (command, args) = parallel.split_once(" ::: ").unwrap();
    let command = command.trim_start_matches("parallel ").to_string();
    for k in args.split_whitespace() {
        run(&command.replace("{}", k), &[]);
    }
    // The Slurm array and the Kubernetes Indexed Job, with their index variables.
    for (marker, var, out) in [
        ("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_ID", "slurm"),
        ("JOB_COMPLETION_INDEX", "JOB_COMPLETION_INDEX", "k8s"),
    ] {
        let line = recipe(marker).replace("out/", &format!("{out}/"));
        for index in 0..4 {
            run(&line, &[(var, index.to_string())]);
        }
    }
    for out in ["out", "slurm", "k8s"] {
        run(&merge_line.replace(" out", &format!(" {out}")), &[]);
        let merged = records(&dir.path().join(out).join("summary.jsonl"));
        let unsharded = records(&dir.path().join("whole/summary.jsonl"));
        assert_eq!(merged.len(), unsharded.len());
        for (m, u) in merged.iter().zip(&unsharded) {
            assert_eq!(m["job"], u["job"]);
            assert_eq!(m["hash"], u["hash"]);
            assert_eq!(status(m), "ok");
            let name = m["output"].as_str().unwrap();
            let shard = (0..4)
                .map(|i| {
                    dir.path()
                        .join(out)
                        .join(if out == "out" {
                            format!("shard{}", i + 1)
                        } else {
                            format!("shard{i}")
                        })
                        .join(name)
                })
                .find(|p| p.is_file())
                .unwrap_or_else(|| panic!("{name} is in no shard of {out}"));
            assert_eq!(
                std::fs::read(&shard).unwrap(),
                std::fs::read(dir.path().join("whole").join(name)).unwrap(),
                "{} differs from the unsharded batch's",
                shard.display()
            );
        }
    }
}

#[test]
fn a_manifest_names_its_outputs_and_cannot_write_outside_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let march = asset("human_march.bvh");
    let manifest = dir.path().join("jobs.csv");
    std::fs::write(
        &manifest,
        format!(
            "file,animation,range,output\n{m},,0.2:2.5,marching.glb\n{m},,,../escaped.glb\n{m},,,/tmp/abs.glb\n",
            m = march.display()
        ),
    )
    .unwrap();
    let (a, b) = (asset("human_walk.bvh"), asset("dog_walk.bvh"));
    let mut args = setup(a.to_str().unwrap(), b.to_str().unwrap());
    args.extend(["--out-dir", "out", "--manifest", manifest.to_str().unwrap()]);
    let o = batch(dir.path(), &args);
    assert_eq!(o.status.code(), Some(1));
    let rs = records(&dir.path().join("out/summary.jsonl"));
    assert_eq!(rs.len(), 3);
    assert_eq!(status(&rs[0]), "ok", "{}", rs[0]);
    assert_eq!(rs[0]["output"], "marching.glb");
    assert_eq!(rs[0]["range"], "0.2:2.5");
    assert!(dir.path().join("out/marching.glb").is_file());
    for r in &rs[1..] {
        assert_eq!(status(r), "failed");
        assert!(
            r["error"].as_str().unwrap().contains("plain file name"),
            "{r}"
        );
    }
    assert!(!dir.path().join("escaped.glb").exists());
    let leaked: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leaked.len(), 2, "only the manifest and out/: {leaked:?}");
}

#[test]
fn a_session_saved_by_the_app_is_the_setup() {
    use motion_app::state::session::{ClipSource, Session};
    let dir = tempfile::tempdir().unwrap();
    let clips = dir.path().join("clips");
    std::fs::create_dir_all(&clips).unwrap();
    std::fs::copy(asset("human_march.bvh"), clips.join("march.bvh")).unwrap();
    let mut session = Session::default();
    session.slots[0] = Some(ClipSource::file(asset("human_walk.bvh")));
    session.slots[1] = Some(ClipSource::file(asset("human_sneaky.bvh")));
    session.slots[2] = Some(ClipSource::file(asset("dog_walk.bvh")));
    session.document.settings.components = Some(3);
    session
        .document
        .pairs
        .push(motion_engine::correspondence::ManualPair {
            target: "Head.end".into(),
            source: "Head.end".into(),
            sign: None,
            gain: Some(0.5),
        });
    let path = dir.path().join("work.session.json");
    session.save(&path).unwrap();
    let o = batch(
        dir.path(),
        &[
            "--session",
            "work.session.json",
            "--out-dir",
            "out",
            "--quiet",
            "clips",
        ],
    );
    assert_eq!(o.status.code(), Some(0));
    let rs = records(&dir.path().join("out/summary.jsonl"));
    assert_eq!(rs.len(), 1);
    assert_eq!(status(&rs[0]), "ok", "{}", rs[0]);
    assert!(rs[0]["target"].as_str().unwrap().ends_with("dog_walk.bvh"));
    // The same setup from flags gives the same bytes.
    std::fs::write(
        dir.path().join("pairs.json"),
        serde_json::to_string(&session.document.pairs).unwrap(),
    )
    .unwrap();
    let (a, b) = (asset("human_walk.bvh"), asset("dog_walk.bvh"));
    let o = batch(
        dir.path(),
        &[
            "--source",
            a.to_str().unwrap(),
            "--target",
            b.to_str().unwrap(),
            "--components",
            "3",
            "--pairs",
            "pairs.json",
            "--out-dir",
            "flags",
            "--quiet",
            "clips",
        ],
    );
    assert_eq!(o.status.code(), Some(0));
    let name = rs[0]["output"].as_str().unwrap();
    assert_eq!(
        std::fs::read(dir.path().join("out").join(name)).unwrap(),
        std::fs::read(dir.path().join("flags").join(name)).unwrap()
    );
    // A setting flag beside a session would be lost: it is refused.
    let o = batch(
        dir.path(),
        &[
            "--session",
            "work.session.json",
            "--components",
            "5",
            "--out-dir",
            "x",
            "clips",
        ],
    );
    assert_ne!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stderr).contains("settings come from the session"));
}

/// `--target-range` once per `--target` reads each B's own part: each job's B' is the
/// one a batch onto that B alone, with that part, writes. Another count is an error.
#[test]
fn a_target_range_per_target_reads_each_bs_own_part() {
    let dir = tempfile::tempdir().unwrap();
    let a = asset("human_walk.bvh");
    let a_new = asset("human_march.bvh");
    // One B under two names, so that only the part read tells the jobs apart.
    let (b1, b2) = (dir.path().join("dog_a.bvh"), dir.path().join("dog_b.bvh"));
    for b in [&b1, &b2] {
        std::fs::copy(asset("dog_walk.bvh"), b).unwrap();
    }
    let [a, a_new, b1, b2] = [&a, &a_new, &b1, &b2].map(|p| p.to_str().unwrap());
    let both = batch(
        dir.path(),
        &[
            "--source",
            a,
            "--target",
            b1,
            "--target",
            b2,
            "--target-range",
            "0:3",
            "--target-range",
            "0.5:4",
            "--out-dir",
            "both",
            "--quiet",
            a_new,
        ],
    );
    assert_eq!(both.status.code(), Some(0));
    // A batch onto one B with one part, into `out`.
    let alone = |b: &str, range: &str, out: &str| {
        let mut args = setup(a, b);
        args.extend(["--target-range", range, "--out-dir", out, a_new]);
        let o = batch(dir.path(), &args);
        assert_eq!(o.status.code(), Some(0));
    };
    let read = |out: &str, file: &str| std::fs::read(dir.path().join(out).join(file)).unwrap();
    for (b, range, name) in [(b1, "0:3", "dog_a"), (b2, "0.5:4", "dog_b")] {
        let out = format!("alone_{name}");
        alone(b, range, &out);
        let file = format!("human_march__{name}.glb");
        assert!(
            read("both", &file) == read(&out, &file),
            "{file}: the per-target range applies to its B"
        );
    }
    // B under the second name with the first part is another B': each range reached
    // its own B.
    alone(b2, "0:3", "b03");
    let file = "human_march__dog_b.glb";
    assert!(read("both", file) != read("b03", file));
    let o = batch(
        dir.path(),
        &[
            "--source",
            a,
            "--target",
            b1,
            "--target",
            b2,
            "--target",
            b1,
            "--target-range",
            "0:3",
            "--target-range",
            "0:4",
            "--out-dir",
            "bad",
            a_new,
        ],
    );
    assert_ne!(o.status.code(), Some(0));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--target-range is given 2 times for 3 --target"),
        "{err}"
    );
}
