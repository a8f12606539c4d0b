//! Q_B' of a transfer exported as .glb, .gltf and .bvh, read back with `load_clip`: the
//! joints are where the solved clip put them at every frame, Khronos's validator finds
//! nothing to report in the glTF files, and the BVH holds only finite numbers. On the
//! demo assets (always) and on the Bandai → MANN dog transfer (when ../shared/data is
//! present). The validator runs when tests/validator/node_modules exists (`npm ci`
//! there), as in tests/gltf_roundtrip.rs.
mod common;

use motion_analogies::evaluate;
use motion_engine::clip::Clip;
use motion_engine::demo_assets;
use motion_engine::export::write_clip;
use motion_engine::import::{load_clip, ImportOptions};
use motion_engine::pipeline::{self, PipelineSettings, TransferOutcome, TransferRequest};
use std::ops::ControlFlow;

use std::time::Instant;

/// glTF stores f32: joints within this many body heights.
const GLTF_TOLERANCE_H: f64 = 1e-4;
/// BVH stores 6 decimals of centimetres and degrees. The rounding of the offsets and
/// root translations alone is up to 5e-7 cm (~1e-8 h on a 40 cm dog), and 5e-7° per
/// angle swings a joint 1 m down a chain by under 1e-8 m per angle, so 1e-6 h is
/// achievable; measured: 4e-8 h (demo dog), 5e-8 h (MANN dog). glTF measured 8e-7 h and
/// 2e-6 h. A wrong rotation order,
/// a lost channel or a unit error moves joints by whole centimetres.
const BVH_TOLERANCE_H: f64 = 1e-6;

fn transfer(request: &TransferRequest) -> TransferOutcome {
    let started = Instant::now();
    let outcome = pipeline::run(request, |_| ControlFlow::Continue(())).expect("the transfer runs");
    eprintln!(
        "{}: {} iterations, {:.2} s",
        outcome.clip.name,
        outcome.result.iterations,
        started.elapsed().as_secs_f64()
    );
    assert!(outcome.result.terms.total < outcome.result.initial_terms.total);
    outcome
}

/// Worst distance over every joint of `solved` (matched by name) and every frame between
/// it and `back`, in metres.
fn worst_joint_distance_m(solved: &Clip, back: &Clip) -> f64 {
    assert_eq!(back.frame_count(), solved.frame_count(), "frame count");
    assert!(
        (back.fps - solved.fps).abs() < 1e-6,
        "fps {} vs {}",
        back.fps,
        solved.fps
    );
    common::worst_joint_distance_m(solved, back, false)
}

/// Every number in the BVH text is finite (Rust's parser, like most BVH readers, takes
/// "NaN" and "inf" as numbers, so a non-finite value would otherwise slip through), and
/// the MOTION rows have one value per channel of the HIERARCHY.
fn assert_bvh_text_is_finite(text: &str, frames: usize) {
    let number = |n: usize, token: &str| {
        let v: f64 = token
            .parse()
            .unwrap_or_else(|_| panic!("line {n}: '{token}' is not a number"));
        assert!(v.is_finite(), "line {n}: '{token}' in the BVH");
    };
    let lines: Vec<&str> = text.lines().collect();
    let motion = lines
        .iter()
        .position(|l| l.starts_with("Frame Time"))
        .expect("a Frame Time line");
    let mut channels = 0;
    for (n, line) in lines[..motion].iter().enumerate() {
        let mut tokens = line.split_whitespace();
        match tokens.next() {
            Some("OFFSET") => {
                let values: Vec<&str> = tokens.collect();
                assert_eq!(values.len(), 3, "line {}: {line}", n + 1);
                values.iter().for_each(|t| number(n + 1, t));
            }
            Some("CHANNELS") => channels += tokens.next().unwrap().parse::<usize>().unwrap(),
            _ => {}
        }
    }
    number(motion + 1, lines[motion].split_whitespace().last().unwrap());
    let rows: Vec<(usize, &str)> = lines
        .iter()
        .enumerate()
        .skip(motion + 1)
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, l)| (n + 1, *l))
        .collect();
    assert_eq!(rows.len(), frames, "one MOTION row per frame");
    for (n, row) in rows {
        let tokens: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(tokens.len(), channels, "line {n}: one value per channel");
        tokens.iter().for_each(|t| number(n, t));
    }
    assert!(
        !text.contains("NaN") && !text.to_ascii_lowercase().contains(" inf"),
        "a non-finite value in the BVH"
    );
}

/// Exports `solved` three ways, validates the glTF files, reads each back and compares
/// joint positions with tolerances relative to the body height `h_m` (metres).
fn round_trip(solved: &Clip, h_m: f64) {
    let dir = tempfile::tempdir().unwrap();
    let glb = dir.path().join("q_b2.glb");
    let gltf = dir.path().join("q_b2.gltf");
    let bvh = dir.path().join("q_b2.bvh");
    for path in [&glb, &gltf, &bvh] {
        write_clip(path, solved).unwrap_or_else(|e| panic!("writing {}: {e:#}", path.display()));
    }
    assert!(
        dir.path().join("q_b2.bin").is_file(),
        "the .gltf gets a sibling .bin"
    );
    common::validate_gltf(&[glb.clone(), gltf.clone()]);
    let text = std::fs::read_to_string(&bvh).unwrap();
    assert_bvh_text_is_finite(&text, solved.frame_count());

    for (path, tolerance_h) in [
        (&glb, GLTF_TOLERANCE_H),
        (&gltf, GLTF_TOLERANCE_H),
        (&bvh, BVH_TOLERANCE_H),
    ] {
        let back = load_clip(path, &ImportOptions::default()).unwrap_or_else(|e| panic!("{e}"));
        let worst = worst_joint_distance_m(solved, &back);
        let name = path.file_name().unwrap().to_string_lossy();
        eprintln!(
            "{}: {name} worst joint distance {:.3e} h ({worst:.3e} m)",
            solved.name,
            worst / h_m
        );
        assert!(
            worst <= tolerance_h * h_m,
            "{name}: joints up to {worst:e} m from the solved clip's (tolerance {:e} m = {tolerance_h:e} h)",
            tolerance_h * h_m
        );
    }
    // The comparison can fail: the same check against a clip one frame later does.
    if solved.frame_count() > 1 {
        let back = load_clip(&glb, &ImportOptions::default()).unwrap();
        let shifted = Clip {
            poses: back.poses[1..].to_vec(),
            ..back.clone()
        };
        let original = Clip {
            poses: solved.poses[..solved.poses.len() - 1].to_vec(),
            ..solved.clone()
        };
        assert!(worst_joint_distance_m(&original, &shifted) > GLTF_TOLERANCE_H * h_m * 10.0);
    }
}

/// Body height in metres: the prepared target scale in file units times the unit.
fn body_height_m(outcome: &TransferOutcome) -> f64 {
    let h = outcome.prepared.target_scale() * outcome.clip.skeleton.metres_per_unit;
    assert!(h > 0.05 && h < 5.0, "body height {h} m");
    h
}

#[test]
fn demo_dog_march_exports_and_reads_back() {
    let request = TransferRequest {
        source: demo_assets::human_walk(),
        source_new: demo_assets::human_march(),
        target: demo_assets::dog_walk(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    let outcome = transfer(&request);
    round_trip(&outcome.clip, body_height_m(&outcome));
}

#[test]
fn bandai_old_onto_the_dog_exports_and_reads_back() {
    let Some(dir) = common::mocap_dir() else {
        return;
    };
    let request = TransferRequest {
        source: evaluate::bandai(&dir, "normal").unwrap(),
        source_new: evaluate::bandai(&dir, "old").unwrap(),
        target: evaluate::dog_walk(&dir).unwrap(),
        target_has_example: true,
        pairs: Vec::new(),
        constraints: Vec::new(),
        settings: PipelineSettings::default(),
    };
    let outcome = transfer(&request);
    round_trip(&outcome.clip, body_height_m(&outcome));
}
