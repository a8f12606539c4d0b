//! Export onto B's own glTF file (crates/motion-engine/src/export/gltf/onto.rs): B' goes into a copy of
//! B's document. On the Fox (animation `Walk`), Cesium Man and the glTF rigs of
//! `../shared/data/rigs`, with B' = B's own clip re-timed and turned at every joint (so
//! that every joint moves) and, on the Fox, a real transfer of the Bandai old walk:
//! - every original accessor, bufferView, mesh, material, texture, image, sampler, skin,
//!   scene, camera, extension and extra is in the export as it was, and the original
//!   BIN chunk is the export's first bytes, byte for byte; the original animations are
//!   kept (JSON and key bytes equal) and the new one comes last, under the chosen name,
//!   with channels only for the joints that move; `drop` leaves only the new one;
//! - our importer reads the new animation back to B''s joints (within 1e-4 h);
//! - Khronos's validator reports no errors and no warnings (also for a .gltf export);
//! - three.js loads as many SkinnedMeshes and bones as from the original, with every
//!   clip and no unbound track or warning;
//! - Blender imports every one of them with the original's armatures, meshes (UVs,
//!   materials, skin), materials, textures and images and with the kept animations
//!   plus the new one (the Fox: its 1 728 vertices, its texture, Survey, Walk and Run).
//!
//! A missing validator, three.js or Blender fails with how to install it (see
//! tests/common `missing`).

mod common;

use motion_engine::clip::Clip;
use motion_engine::export::gltf::onto::{onto_glb, write_onto, OntoOptions};
use motion_engine::import::{load_clip, ImportOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Joints read back from the export are within this many body heights of B''s.
const TOLERANCE_H: f64 = 1e-4;

fn data(rel: &str) -> Option<PathBuf> {
    let dir = common::mocap_dir()?;
    let path = dir.join("..").join(rel);
    assert!(path.is_file(), "{} is missing", path.display());
    Some(path)
}

/// (file, the animation B is loaded with) for every glTF character of the data set.
fn characters() -> Option<Vec<(PathBuf, Option<&'static str>)>> {
    Some(vec![
        (data("mocap/quadruped/fox.glb")?, Some("Walk")),
        (data("mocap/human/cesiumman_walk.glb")?, None),
        (data("rigs/humanoid/quaternius_casual_male.glb")?, None),
        (data("rigs/quadruped/quaternius_farm_cow.glb")?, None),
        (data("rigs/quadruped/quaternius_rat.glb")?, None),
        (data("rigs/quadruped/quaternius_wolf.glb")?, None),
    ])
}

/// The JSON and BIN chunks of a GLB file.
fn glb_parts(glb: &[u8]) -> (Value, Vec<u8>) {
    assert_eq!(&glb[0..4], b"glTF");
    let word = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
    let json_len = word(12);
    let json = serde_json::from_slice(&glb[20..20 + json_len]).expect("the JSON chunk parses");
    let bin_at = 20 + json_len;
    let bin = if bin_at < glb.len() {
        let len = word(bin_at);
        glb[bin_at + 8..bin_at + 8 + len].to_vec()
    } else {
        Vec::new()
    };
    (json, bin)
}

/// The bytes of bufferView `v` (single-buffer documents).
fn view_bytes<'a>(doc: &Value, bin: &'a [u8], v: usize) -> &'a [u8] {
    let view = &doc["bufferViews"][v];
    assert_eq!(view["buffer"].as_u64().unwrap_or(0), 0, "one buffer");
    let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
    let len = view["byteLength"].as_u64().unwrap() as usize;
    &bin[offset..offset + len]
}

/// The bytes of accessor `a`: its bufferView's bytes from its offset on.
fn accessor_bytes<'a>(doc: &Value, bin: &'a [u8], a: usize) -> &'a [u8] {
    let acc = &doc["accessors"][a];
    let Some(v) = acc["bufferView"].as_u64() else {
        return &[];
    };
    let offset = acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    &view_bytes(doc, bin, v as usize)[offset..]
}

/// B's clip at 30 fps, every joint turned a little more each frame about a fixed axis
/// and the root shifted, so every joint moves.
fn moved(b: &Clip) -> Clip {
    let mut clip = b.resampled(30.0);
    clip.name = "moved".into();
    let h = b
        .skeleton
        .joints
        .iter()
        .map(|j| j.offset.length())
        .sum::<f64>()
        / b.skeleton.len() as f64;
    for (f, pose) in clip.poses.iter_mut().enumerate() {
        let a = 0.02 * (f as f64 + 1.0);
        for (j, q) in pose.rotations.iter_mut().enumerate() {
            let axis = glam::DVec3::new(1.0, (j % 3) as f64, 0.5).normalize();
            *q = (*q * glam::DQuat::from_axis_angle(axis, a)).normalize();
        }
        pose.translations[0].x += 0.1 * h * a;
    }
    clip
}

/// Body height of a clip's first frame (its units).
fn height(clip: &Clip) -> f64 {
    let world = clip.world_transforms(0);
    let ys = world.iter().map(|w| w.position.y);
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), y| {
        (l.min(y), h.max(y))
    });
    (hi - lo).max(1e-9)
}

fn array<'a>(doc: &'a Value, key: &str) -> &'a [Value] {
    doc[key].as_array().map_or(&[], Vec::as_slice)
}

/// Every original object is in the export as it was; returns the new animation.
fn check_kept(
    name: &str,
    orig: &Value,
    orig_bin: &[u8],
    out: &Value,
    out_bin: &[u8],
    keep: bool,
) -> Value {
    assert!(
        out_bin.len() >= orig_bin.len() && out_bin[..orig_bin.len()] == *orig_bin,
        "{name}: the original BIN chunk is not the export's first bytes"
    );
    for key in [
        "asset",
        "scene",
        "scenes",
        "meshes",
        "materials",
        "textures",
        "images",
        "samplers",
        "skins",
        "cameras",
        "extensions",
        "extensionsUsed",
        "extensionsRequired",
        "extras",
    ] {
        assert_eq!(orig.get(key), out.get(key), "{name}: /{key} changed");
    }
    let (on, nn) = (array(orig, "nodes"), array(out, "nodes"));
    assert_eq!(on.len(), nn.len(), "{name}: node count");
    for (i, (a, b)) in on.iter().zip(nn).enumerate() {
        if a.get("matrix").is_none() {
            assert_eq!(a, b, "{name}: node {i} changed");
        }
    }
    let (ov, nv) = (array(orig, "bufferViews"), array(out, "bufferViews"));
    assert_eq!(
        &nv[..ov.len()],
        ov,
        "{name}: an original bufferView changed"
    );
    let (oa, na) = (array(orig, "accessors"), array(out, "accessors"));
    assert_eq!(&na[..oa.len()], oa, "{name}: an original accessor changed");
    for a in 0..oa.len() {
        assert_eq!(
            accessor_bytes(orig, orig_bin, a),
            accessor_bytes(out, out_bin, a),
            "{name}: the bytes of accessor {a} changed"
        );
    }
    // Every mesh attribute (UVs, tangents, colours, morph targets) names the same accessor.
    let mut attributes = 0;
    for mesh in array(orig, "meshes") {
        for prim in mesh["primitives"].as_array().unwrap() {
            attributes += prim["attributes"].as_object().unwrap().len();
        }
    }
    assert!(attributes > 0, "{name}: the original has mesh attributes");
    for (i, image) in array(orig, "images").iter().enumerate() {
        if let Some(v) = image["bufferView"].as_u64() {
            assert_eq!(
                view_bytes(orig, orig_bin, v as usize),
                view_bytes(out, out_bin, v as usize),
                "{name}: image {i}'s bytes changed"
            );
        }
    }
    let (oanims, nanims) = (array(orig, "animations"), array(out, "animations"));
    if keep {
        assert_eq!(
            nanims.len(),
            oanims.len() + 1,
            "{name}: B's animations and the new one"
        );
        assert_eq!(
            &nanims[..oanims.len()],
            oanims,
            "{name}: a kept animation changed"
        );
    } else {
        assert_eq!(nanims.len(), 1, "{name}: only the new animation");
    }
    nanims.last().unwrap().clone()
}

fn options(path: &Path, animation: Option<&str>, name: &str, keep: bool) -> OntoOptions {
    OntoOptions {
        original: path.to_path_buf(),
        original_animation: animation.map(str::to_owned),
        animation_name: name.into(),
        keep_other_animations: keep,
    }
}

/// Exports B' onto each character (kept and dropped animations) and checks the
/// documents; returns the exported files.
fn export_all(dir: &Path) -> Vec<(PathBuf, PathBuf)> {
    let Some(chars) = characters() else {
        return Vec::new();
    };
    let mut files = Vec::new();
    for (path, animation) in chars {
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let import = ImportOptions {
            animation: animation.map(str::to_owned),
            ..Default::default()
        };
        let b = load_clip(&path, &import).unwrap_or_else(|e| panic!("{e}"));
        let b2 = moved(&b);
        let orig_bytes = std::fs::read(&path).unwrap();
        let (orig, orig_bin) = glb_parts(&orig_bytes);
        for keep in [true, false] {
            let glb = onto_glb(&b2, &options(&path, animation, "Walk (moved)", keep))
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let (out, out_bin) = glb_parts(&glb);
            let anim = check_kept(&name, &orig, &orig_bin, &out, &out_bin, keep);
            assert_eq!(anim["name"], "Walk (moved)", "{name}");
            // Every joint turns, the root also moves: one rotation channel per joint and
            // a translation channel on the root, each on the joint's node.
            let channels = anim["channels"].as_array().unwrap();
            let rotations = channels
                .iter()
                .filter(|c| c["target"]["path"] == "rotation")
                .count();
            assert_eq!(
                rotations,
                b.skeleton.len(),
                "{name}: a rotation channel per joint"
            );
            assert!(channels.iter().all(|c| c["target"]["path"] != "scale"));
            let out_path = dir.join(format!(
                "{name}_{}.glb",
                if keep { "kept" } else { "dropped" }
            ));
            std::fs::write(&out_path, &glb).unwrap();
            // Our importer reads B' back from the new animation.
            let back = load_clip(
                &out_path,
                &ImportOptions {
                    animation: Some("Walk (moved)".into()),
                    ..Default::default()
                },
            )
            .unwrap_or_else(|e| panic!("{name}: reading the export back: {e}"));
            assert_eq!(back.frame_count(), b2.frame_count(), "{name}: frames");
            let worst = common::worst_joint_distance_m(&b2, &back, false) / height(&b2);
            println!("{name}: joints read back within {worst:.2e} h");
            assert!(
                worst < TOLERANCE_H,
                "{name}: joints read back {worst} h away"
            );
            assert_eq!(
                back.mesh.as_ref().map(|m| m.primitives.len()),
                b.mesh.as_ref().map(|m| m.primitives.len()),
                "{name}: the mesh"
            );
            files.push((path.clone(), out_path));
        }
    }
    files
}

#[test]
fn export_onto_b_keeps_every_original_object_and_validates() {
    let dir = tempfile::tempdir().unwrap();
    let files = export_all(dir.path());
    if files.is_empty() {
        return;
    }
    // A .gltf export too: JSON, one .bin, the images embedded.
    let fox = data("mocap/quadruped/fox.glb").unwrap();
    let b = load_clip(
        &fox,
        &ImportOptions {
            animation: Some("Walk".into()),
            ..Default::default()
        },
    )
    .unwrap();
    let gltf = dir.path().join("fox onto.gltf");
    write_onto(
        &gltf,
        &moved(&b),
        &options(&fox, Some("Walk"), "Walk (moved)", true),
    )
    .unwrap();
    assert!(dir.path().join("fox onto.bin").is_file());
    // Ours (the Fox, and the .gltf) validate clean.
    common::validate_gltf(&[files[0].1.clone(), files[1].1.clone(), gltf]);
    // The others: the export adds no error or warning to those the original has (Cesium
    // Man and the Quaternius rigs put a skinned mesh under a parent node; the rat's
    // normals are not of unit length: kept as they were).
    let mut paths = Vec::new();
    for (orig, out) in &files {
        paths.push(orig.clone());
        paths.push(out.clone());
    }
    let Some(reports) = validator_reports(&paths) else {
        return;
    };
    for pair in reports.chunks(2) {
        let name = pair[1]["file"].as_str().unwrap();
        println!(
            "{name}: {} errors, {} warnings (the original: {}, {})",
            pair[1]["errors"], pair[1]["warnings"], pair[0]["errors"], pair[0]["warnings"]
        );
        assert_eq!(
            (
                &pair[1]["errors"],
                &pair[1]["warnings"],
                &pair[1]["serious"]
            ),
            (
                &pair[0]["errors"],
                &pair[0]["warnings"],
                &pair[0]["serious"]
            ),
            "{name}: the export adds a validator error or warning"
        );
    }
}

/// Khronos's validator's report on each file (any errors and warnings allowed).
fn validator_reports(files: &[PathBuf]) -> Option<Vec<Value>> {
    if !common::validator_dir().join("node_modules").is_dir() {
        common::missing(
            "Khronos's glTF validator (tests/validator/node_modules)",
            "run `npm ci` in tests/validator",
        );
        return None;
    }
    let output = Command::new("node")
        .current_dir(common::validator_dir())
        .arg("validate_summary.mjs")
        .args(files)
        .output()
        .expect("node runs (apt-get install nodejs npm)");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "the validator failed: {stdout}");
    let reports: Vec<Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(reports.len(), files.len(), "a report per file");
    Some(reports)
}

/// three.js's report on each file (tests/validator/three_onto.mjs, textures read).
fn three_reports(files: &[PathBuf]) -> Option<Vec<Value>> {
    if !common::validator_dir().join("node_modules/three").is_dir() {
        common::missing(
            "three.js (tests/validator/node_modules/three)",
            "run `npm ci` in tests/validator",
        );
        return None;
    }
    let output = Command::new("node")
        .current_dir(common::validator_dir())
        .arg("three_onto.mjs")
        .args(files)
        .output()
        .expect("node runs (apt-get install nodejs npm)");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "three.js could not load a file:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    Some(
        stdout
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect(),
    )
}

#[test]
fn three_js_loads_the_character_with_every_clip() {
    let dir = tempfile::tempdir().unwrap();
    let files = export_all(dir.path());
    if files.is_empty() {
        return;
    }
    let mut paths = Vec::new();
    for (orig, out) in &files {
        paths.push(orig.clone());
        paths.push(out.clone());
    }
    let Some(reports) = three_reports(&paths) else {
        return;
    };
    for pair in reports.chunks(2) {
        let (orig, out) = (&pair[0], &pair[1]);
        let name = out["file"].as_str().unwrap();
        for key in [
            "skinned_meshes",
            "bones",
            "skeleton_bones",
            "textured_materials",
            "uv_meshes",
            "image_bytes",
        ] {
            assert_eq!(orig[key], out[key], "{name}: {key}");
        }
        let kept = name.contains("_kept");
        let mut clips: Vec<Value> = if kept {
            orig["clips"].as_array().unwrap().clone()
        } else {
            Vec::new()
        };
        clips.push("Walk (moved)".into());
        assert_eq!(out["clips"], Value::Array(clips), "{name}: clips");
        assert_eq!(out["unbound_tracks"], 0, "{name}: {out}");
        assert_eq!(out["warnings"], orig["warnings"], "{name}: three.js warned");
        println!("{out}");
    }
}

/// Blender's report (tests/blender/check_onto.py) on each file, in order.
fn blender_reports(python: &Path, files: &[PathBuf], dir: &Path) -> Vec<Value> {
    let spec = dir.join("spec.json");
    std::fs::write(&spec, serde_json::to_vec(files).unwrap()).unwrap();
    let output = Command::new(python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/blender/check_onto.py"))
        .arg(&spec)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "check_onto.py failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let reports: Vec<Value> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("ONTO "))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(reports.len(), files.len(), "a Blender report per file");
    reports
}

/// Blender imports B' written onto each character (the other animations kept) with the
/// armatures, meshes (vertices, UV layers, materials, skin), materials with their
/// images, and images of the original, and with the original's actions plus the new one.
#[test]
fn blender_imports_every_character_with_its_textures_and_every_animation() {
    let Some(python) = common::blender_python() else {
        return;
    };
    let Some(chars) = characters() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for (path, animation) in &chars {
        let b = load_clip(
            path,
            &ImportOptions {
                animation: animation.map(str::to_owned),
                ..Default::default()
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let out = dir.path().join(format!("{stem}_onto.glb"));
        write_onto(
            &out,
            &moved(&b),
            &options(path, *animation, "Walk (moved)", true),
        )
        .unwrap_or_else(|e| panic!("{stem}: {e}"));
        files.push(path.clone());
        files.push(out);
    }
    let reports = blender_reports(&python, &files, dir.path());
    let strings = |v: &Value| -> Vec<String> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap().to_string())
            .collect()
    };
    let textured = |r: &Value| {
        r["materials"]
            .as_object()
            .unwrap()
            .values()
            .filter(|imgs| !imgs.as_array().unwrap().is_empty())
            .count()
    };
    for pair in reports.chunks(2) {
        let (orig, ours) = (&pair[0], &pair[1]);
        let name = ours["path"].as_str().unwrap();
        for key in ["armatures", "meshes", "materials", "images"] {
            assert_eq!(orig[key], ours[key], "{name}: Blender's {key}");
        }
        let (orig_actions, actions) = (strings(&orig["actions"]), strings(&ours["actions"]));
        assert_eq!(
            actions.len(),
            orig_actions.len() + 1,
            "{name}: Blender's actions {actions:?}, the original's {orig_actions:?}"
        );
        for a in &orig_actions {
            assert!(actions.contains(a), "{name}: {actions:?} lacks {a}");
        }
        assert!(
            actions.iter().any(|a| a.starts_with("Walk (moved)")),
            "{name}: {actions:?} lacks the new animation"
        );
        let meshes = ours["meshes"].as_array().unwrap();
        assert!(!meshes.is_empty(), "{name}: no mesh");
        assert!(
            meshes.iter().any(|m| m["skinned"].as_bool().unwrap()),
            "{name}: no skinned mesh: {meshes:?}"
        );
        println!(
            "{name}: {} armature(s), {} mesh(es) ({} vertices), {} material(s) ({} textured), {} image(s), actions {actions:?}",
            ours["armatures"].as_array().unwrap().len(),
            meshes.len(),
            meshes.iter().map(|m| m["vertices"].as_u64().unwrap()).sum::<u64>(),
            ours["materials"].as_object().unwrap().len(),
            textured(ours),
            ours["images"].as_object().unwrap().len(),
        );
    }
    // The Fox: its 1 728 vertices with UVs, its texture, and its three animations.
    let fox = &reports[1];
    let mesh = &fox["meshes"][0];
    assert_eq!(mesh["vertices"], 1728, "the Fox's vertices: {mesh}");
    assert!(mesh["uv_layers"].as_u64().unwrap() >= 1, "UVs: {mesh}");
    assert!(textured(fox) >= 1, "a material with the texture: {fox}");
    let actions = strings(&fox["actions"]);
    for want in ["Survey", "Walk", "Run", "Walk (moved)"] {
        assert!(
            actions.iter().any(|a| a.starts_with(want)),
            "Blender's actions {actions:?} lack {want}"
        );
    }
}

/// A real transfer onto the Fox through the command line: the Bandai old walk (A') of
/// the normal walk (A) onto the Fox's `Walk`, written onto fox.glb with the default name.
#[test]
fn the_command_line_exports_a_transfer_onto_the_fox() {
    let (Some(fox), Some(a), Some(a2)) = (
        data("mocap/quadruped/fox.glb"),
        data("mocap/human/bandai1_walk_normal_001.bvh"),
        data("mocap/human/bandai1_walk_old_001.bvh"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fox_old.glb");
    let arg = |p: &Path| p.to_string_lossy().to_string();
    let output = Command::new(env!("CARGO_BIN_EXE_motion-analogies"))
        .args([
            "transfer",
            "--quiet",
            "--source",
            &arg(&a),
            "--source-new",
            &arg(&a2),
        ])
        .args([
            "--target",
            &arg(&fox),
            "--target-animation",
            "Walk",
            "--out",
            &arg(&out),
        ])
        .output()
        .unwrap();
    assert!(
        output.status.code().is_some_and(|c| c <= 1),
        "transfer failed:\n{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    let (doc, _) = glb_parts(&std::fs::read(&out).unwrap());
    let names: Vec<&str> = array(&doc, "animations")
        .iter()
        .map(|a| a["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["Survey", "Walk", "Run", "Walk (bandai1_walk_old_001)"]
    );
    let anim = array(&doc, "animations").last().unwrap();
    let fox_clip = load_clip(
        &fox,
        &ImportOptions {
            animation: Some("Walk".into()),
            ..Default::default()
        },
    )
    .unwrap();
    let channels = anim["channels"].as_array().unwrap().len();
    println!("{channels} channels for {} joints", fox_clip.skeleton.len());
    assert!(channels > 0);
    common::validate_gltf(&[out]);
}
