//! Unit tests of the glTF importer on small documents built here.

use super::*;
use base64::Engine as _;
use glam::{DQuat, DVec3};
use serde_json::{json, Value};
use std::f64::consts::FRAC_PI_2;

/// A glTF document under construction, its buffer as a data URI.
#[derive(Default)]
struct Doc {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Doc {
    fn push(&mut self, bytes: &[u8], component_type: u32, count: usize, ty: &str) -> usize {
        self.bin.resize(self.bin.len().next_multiple_of(4), 0);
        self.views
            .push(json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() }));
        self.bin.extend_from_slice(bytes);
        self.accessors.push(json!({ "bufferView": self.views.len() - 1, "componentType": component_type, "count": count, "type": ty }));
        self.accessors.len() - 1
    }

    fn floats(&mut self, values: &[f32], ty: &str, dims: usize) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.push(&bytes, 5126, values.len() / dims, ty)
    }

    fn finish(self, mut doc: Value) -> Vec<u8> {
        let uri = format!(
            "data:application/octet-stream;base64,{}",
            base64::engine::general_purpose::STANDARD.encode(&self.bin)
        );
        doc["asset"] = json!({ "version": "2.0" });
        doc["buffers"] = json!([{ "byteLength": self.bin.len(), "uri": uri }]);
        doc["bufferViews"] = json!(self.views);
        doc["accessors"] = json!(self.accessors);
        serde_json::to_vec(&doc).unwrap()
    }
}

fn quat_values(qs: &[DQuat]) -> Vec<f32> {
    qs.iter().flat_map(|q| q.as_quat().to_array()).collect()
}

/// Two nodes, `root` and its child `arm`; `root` translates LINEARly, `arm` rotates by
/// STEP and translates along a CUBICSPLINE. Keys off any whole-rate grid, so 30 fps.
fn animated_pair() -> Vec<u8> {
    let mut d = Doc::default();
    let t3 = d.floats(&[0.0, 0.35, 1.0], "SCALAR", 1);
    let lin = d.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0], "VEC3", 3);
    let rz = |a: f64| DQuat::from_rotation_z(a);
    let step = d.floats(
        &quat_values(&[rz(0.0), rz(FRAC_PI_2), rz(2.0 * FRAC_PI_2)]),
        "VEC4",
        4,
    );
    let t2 = d.floats(&[0.0, 1.0], "SCALAR", 1);
    // in-tangent, value, out-tangent per key.
    let cubic = d.floats(
        &[
            0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0,
            0.0,
        ],
        "VEC3",
        3,
    );
    d.finish(json!({
        "nodes": [{ "name": "root", "children": [1] }, { "name": "arm", "translation": [1.0, 0.0, 0.0] }],
        "animations": [{
            "name": "wave",
            "samplers": [
                { "input": t3, "output": lin },
                { "input": t3, "output": step, "interpolation": "STEP" },
                { "input": t2, "output": cubic, "interpolation": "CUBICSPLINE" },
            ],
            "channels": [
                { "sampler": 0, "target": { "node": 0, "path": "translation" } },
                { "sampler": 1, "target": { "node": 1, "path": "rotation" } },
                { "sampler": 2, "target": { "node": 1, "path": "translation" } },
            ],
        }],
    }))
}

#[test]
fn samples_linear_step_and_cubic_channels() {
    let clip = parse(&animated_pair(), "pair.gltf", None, None).unwrap();
    assert_eq!(clip.name, "pair:wave");
    assert_eq!(clip.fps, 30.0);
    assert_eq!(clip.frame_count(), 31);
    let pose = &clip.poses[15]; // t = 0.5 s
    let linear = 1.0 + (0.5 - 0.35) / 0.65;
    assert!((pose.translations[0] - DVec3::new(linear, 0.0, 0.0)).length() < 1e-6);
    assert!(
        pose.rotations[1]
            .dot(DQuat::from_rotation_z(FRAC_PI_2))
            .abs()
            > 1.0 - 1e-9,
        "STEP holds key 1"
    );
    // Hermite at u = 0.5 with an out-tangent of 3 along Y: 0.125·3 + 0.5·2.
    assert!((pose.translations[1] - DVec3::new(1.0, 1.375, 0.0)).length() < 1e-6);
    let last = clip.poses.last().unwrap();
    assert!((last.translations[1] - DVec3::new(1.0, 2.0, 0.0)).length() < 1e-6);
    let sk = &clip.skeleton;
    assert_eq!(sk.joints[0].channels.len(), 3, "translation only");
    assert_eq!(sk.joints[1].channels.len(), 6);
    assert_eq!(sk.joints[1].rotation_order, Some(EulerOrder::ZXY));
    assert!(clip.mesh.is_none());
}

#[test]
fn keys_on_a_24_fps_grid_keep_that_rate() {
    let mut d = Doc::default();
    let times: Vec<f32> = (0..11).map(|k| k as f32 / 24.0).collect();
    let t = d.floats(&times, "SCALAR", 1);
    let q = d.floats(&quat_values(&vec![DQuat::IDENTITY; 11]), "VEC4", 4);
    let bytes = d.finish(json!({
        "nodes": [{ "name": "a" }],
        "animations": [{ "samplers": [{ "input": t, "output": q }], "channels": [{ "sampler": 0, "target": { "node": 0, "path": "rotation" } }] }],
    }));
    let clip = parse(&bytes, "grid.glb", None, None).unwrap();
    assert_eq!((clip.fps, clip.frame_count()), (24.0, 11));
    assert_eq!(
        clip.name, "grid",
        "an unnamed animation adds nothing to the name"
    );
}

#[test]
fn node_matrices_are_decomposed() {
    let m = glam::DMat4::from_scale_rotation_translation(
        DVec3::splat(2.0),
        DQuat::from_rotation_z(FRAC_PI_2),
        DVec3::new(1.0, 2.0, 3.0),
    );
    let mut d = Doc::default();
    let t = d.floats(&[0.0], "SCALAR", 1);
    let q = d.floats(&quat_values(&[DQuat::IDENTITY]), "VEC4", 4);
    let bytes = d.finish(json!({
        "nodes": [{ "name": "top", "matrix": m.to_cols_array(), "children": [1] }, { "name": "leaf" }],
        "animations": [{ "samplers": [{ "input": t, "output": q }], "channels": [{ "sampler": 0, "target": { "node": 1, "path": "rotation" } }] }],
    }));
    let clip = parse(&bytes, "m.gltf", None, None).unwrap();
    let top = &clip.skeleton.joints[0];
    assert_eq!(top.name, "top");
    assert!((top.offset - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-6);
    assert!(
        top.rest_rotation
            .dot(DQuat::from_rotation_z(FRAC_PI_2))
            .abs()
            > 1.0 - 1e-6
    );
    assert!((top.scale - 2.0).abs() < 1e-6);
    assert_eq!(
        clip.skeleton.joints[1].parent,
        Some(0),
        "the ancestor comes first"
    );
}

#[test]
fn skinned_triangle_gets_indices_normals_and_weights() {
    let mut d = Doc::default();
    let pos = d.floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], "VEC3", 3);
    let joints = d.push(&[0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0], 5121, 3, "VEC4");
    let weights = d.push(&[255, 0, 0, 0, 255, 0, 0, 0, 255, 0, 0, 0], 5121, 3, "VEC4");
    let doc = json!({
        "nodes": [{ "name": "hip", "children": [1] }, { "name": "bone", "translation": [0.0, 1.0, 0.0] }, { "mesh": 0, "skin": 0 }],
        "skins": [{ "joints": [1] }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": pos, "JOINTS_0": joints, "WEIGHTS_0": weights }, "material": 0 }] }],
        "materials": [{ "pbrMetallicRoughness": { "baseColorFactor": [0.5, 0.25, 1.0, 1.0] } }],
    });
    d.accessors[weights]["normalized"] = json!(true);
    d.accessors[pos]["min"] = json!([0.0, 0.0, 0.0]);
    d.accessors[pos]["max"] = json!([1.0, 1.0, 0.0]);
    let clip = parse(&d.finish(doc), "tri.glb", None, None).unwrap();
    assert_eq!(clip.skeleton.len(), 2, "the skin joint and its ancestor");
    assert_eq!(clip.frame_count(), 1, "no animation: the rest pose");
    let mesh = clip.mesh.unwrap();
    assert_eq!(mesh.skin_joints, vec![1]);
    let prim = &mesh.primitives[0];
    assert_eq!(prim.indices, vec![0, 1, 2]);
    assert_eq!(prim.normals[0], [0.0, 0.0, 1.0]);
    assert_eq!(prim.weights[2], [1.0, 0.0, 0.0, 0.0]);
    assert_eq!(prim.color, [0.5, 0.25, 1.0, 1.0]);
}

fn error_of(bytes: &[u8]) -> String {
    parse(bytes, "bad.gltf", None, None)
        .unwrap_err()
        .to_string()
}

/// `animated_pair` with its JSON edited by `edit`.
fn edited(edit: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut doc: Value = serde_json::from_slice(&animated_pair()).unwrap();
    edit(&mut doc);
    serde_json::to_vec(&doc).unwrap()
}

#[test]
fn short_buffers_and_ranges_name_their_json_path() {
    let err = error_of(&edited(|d| d["buffers"][0]["byteLength"] = json!(100_000)));
    assert!(
        err.contains("bad.gltf, /buffers/0") && err.contains("100000"),
        "{err}"
    );
    let err = error_of(&edited(|d| d["accessors"][1]["count"] = json!(1000)));
    assert!(
        err.contains("/accessors/1") && err.contains("do not fit in bufferView 1"),
        "{err}"
    );
    let err = error_of(&edited(|d| {
        d["bufferViews"][2]["byteOffset"] = json!(4_000_000_000u64)
    }));
    assert!(
        err.contains("/bufferViews/2") && err.contains("outside buffer 0"),
        "{err}"
    );
    let err = error_of(&edited(|d| {
        d["buffers"][0]["uri"] = json!("data:application/octet-stream;base64,@@@")
    }));
    assert!(
        err.contains("/buffers/0/uri") && err.contains("base64"),
        "{err}"
    );
    let err = error_of(&edited(|d| d["accessors"][0]["type"] = json!("VEC2")));
    assert!(
        err.contains("/accessors/0") && err.contains("expected type SCALAR"),
        "{err}"
    );
    let err = error_of(&edited(|d| {
        d["animations"][0]["channels"][0]["target"]["node"] = json!(9)
    }));
    assert!(err.contains("node 9 does not exist"), "{err}");
}

#[test]
fn bad_hierarchies_are_refused() {
    let err = error_of(&edited(|d| d["nodes"][1]["children"] = json!([0])));
    assert!(err.contains("cycle"), "{err}");
    let err = error_of(&edited(|d| {
        d["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!({ "children": [1] }));
    }));
    assert!(
        err.contains("/nodes/2/children/0") && err.contains("already a child of node 0"),
        "{err}"
    );
}

#[test]
fn animations_are_chosen_by_name_or_index() {
    let two = edited(|d| {
        let mut second = d["animations"][0].clone();
        second["name"] = json!("jump");
        d["animations"].as_array_mut().unwrap().push(second);
    });
    assert_eq!(
        parse(&two, "a.gltf", None, Some("jump")).unwrap().name,
        "a:jump"
    );
    assert_eq!(
        parse(&two, "a.gltf", None, Some("1")).unwrap().name,
        "a:jump"
    );
    assert_eq!(parse(&two, "a.gltf", None, None).unwrap().name, "a:wave");
    let err = parse(&two, "a.gltf", None, Some("run"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("no animation 'run'") && err.contains("'wave', 'jump'"),
        "{err}"
    );
}

#[test]
fn external_buffers_are_read_beside_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let doc: Value = serde_json::from_slice(&animated_pair()).unwrap();
    let uri = doc["buffers"][0]["uri"].as_str().unwrap();
    let bin = base64::engine::general_purpose::STANDARD
        .decode(uri.split_once(',').unwrap().1)
        .unwrap();
    std::fs::write(dir.path().join("my data.bin"), &bin).unwrap();
    let external = edited(|d| d["buffers"][0]["uri"] = json!("my%20data.bin"));
    let path = dir.path().join("pair.gltf");
    std::fs::write(&path, &external).unwrap();
    let clip = load(&path, None).unwrap();
    assert_eq!(clip.frame_count(), 31);
    let err = parse(&external, "pair.gltf", None, None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("/buffers/0/uri") && err.contains("no folder"),
        "{err}"
    );
    std::fs::remove_file(dir.path().join("my data.bin")).unwrap();
    let err = load(&path, None).unwrap_err().to_string();
    assert!(
        err.contains("/buffers/0/uri") && err.contains("my data.bin"),
        "{err}"
    );
}

#[test]
fn glb_headers_are_checked() {
    let err = error_of(b"glTF\x02\0\0\0\x05\0\0\0");
    assert!(
        err.contains("GLB header") && err.contains("declares 5 bytes"),
        "{err}"
    );
    let err = error_of(b"glTF\x01\0\0\0\x0c\0\0\0");
    assert!(err.contains("version 2"), "{err}");
    let err = error_of(b"glTF\x02\0\0\0\x18\0\0\0\xff\0\0\0JSON{}  ");
    assert!(
        err.contains("GLB chunk 0") && err.contains("255 bytes"),
        "{err}"
    );
    let err = error_of(b"not json at all");
    assert!(err.contains("bad.gltf, /: expected glTF JSON"), "{err}");
}

/// A small deterministic generator for the corruption test.
fn lcg(state: &mut u64) -> u64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    *state >> 33
}

/// A GLB of `json` and `bin` (chunk lengths recomputed).
fn glb_of(json: &[u8], bin: &[u8]) -> Vec<u8> {
    let (jl, bl) = (
        json.len().next_multiple_of(4),
        bin.len().next_multiple_of(4),
    );
    let mut out = Vec::new();
    for word in [
        0x4654_6C67u32,
        2,
        (28 + jl + bl) as u32,
        jl as u32,
        0x4E4F_534A,
    ] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(json);
    out.resize(20 + jl, b' ');
    out.extend_from_slice(&(bl as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(bin);
    out.resize(28 + jl + bl, 0);
    out
}

#[test]
fn truncated_or_corrupted_files_never_panic() {
    let src = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Leg\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 -5 0\n  }\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.0333333\n0 90 0 10 20 30 40 50 60\n1 91 0 170 -80 179 -170 85 10\n2 92 0 -175 10 -179 100 -20 30\n";
    let clip = crate::import::bvh::parse(src.as_bytes(), "a.bvh").unwrap();
    let glb = crate::export::gltf::to_glb(&clip).unwrap();
    assert!(parse(&glb, "ok.glb", None, None).is_ok());
    for len in (0..glb.len()).step_by(7) {
        let _ = parse(&glb[..len], "cut.glb", None, None);
    }
    let mut state = 7;
    for _ in 0..2000 {
        let mut bytes = glb.clone();
        for _ in 0..1 + lcg(&mut state) % 3 {
            let at = lcg(&mut state) as usize % bytes.len();
            bytes[at] = lcg(&mut state) as u8;
        }
        let _ = parse(&bytes, "flip.glb", None, None);
    }
    // Numbers in the JSON replaced by extreme ones, inside a well-formed GLB: still an
    // error or a clip, never a panic.
    let parts = container::split(&glb, &Ctx::new("x")).unwrap();
    let (text, bin) = (
        std::str::from_utf8(parts.json).unwrap().trim_end(),
        parts.bin.unwrap(),
    );
    let numbers: Vec<usize> = text
        .match_indices(|c: char| c.is_ascii_digit())
        .map(|(i, _)| i)
        .collect();
    let mut accepted = 0;
    for k in 0..3000 {
        let at = numbers[lcg(&mut state) as usize % numbers.len()];
        let extreme = [
            "4294967295",
            "99999999999999999999",
            "1e39",
            "-1",
            "0",
            "3.5",
            "2",
            "7",
        ][k % 8];
        let json = format!("{}{extreme}{}", &text[..at], &text[at + 1..]);
        accepted +=
            usize::from(parse(&glb_of(json.as_bytes(), bin), "num.glb", None, None).is_ok());
    }
    assert!(accepted > 0, "some edits leave a loadable file");
}
