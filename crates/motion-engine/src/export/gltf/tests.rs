//! Unit tests of the glTF exporter; the validator and round trips are in
//! tests/gltf_roundtrip.rs.

use super::*;
use crate::import::bvh;

const BVH: &str = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT Leg\n {\n  OFFSET 0 -10 0\n  CHANNELS 3 Zrotation Yrotation Xrotation\n  End Site\n  {\n   OFFSET 0 -5 0\n  }\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.0333333\n0 90 0 10 20 30 40 50 60\n1 91 0 170 -80 179 -170 85 10\n2 92 0 -175 10 -179 100 -20 30\n";

fn clip() -> Clip {
    bvh::parse(BVH.as_bytes(), "walk.bvh").unwrap()
}

fn json_of(clip: &Clip) -> Value {
    let (text, _) = to_gltf(clip, "walk.bin").unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn document_has_one_scene_a_root_mesh_node_and_one_animation() {
    let c = clip();
    let doc = json_of(&c);
    assert_eq!(doc["asset"]["version"], "2.0");
    assert_eq!(doc["asset"]["generator"], "Motion Analogies");
    let nodes = doc["nodes"].as_array().unwrap();
    assert_eq!(
        nodes.len(),
        c.skeleton.len() + 1,
        "a node per joint and the mesh node"
    );
    let mesh_node = &nodes[c.skeleton.len()];
    assert_eq!(
        doc["scenes"][0]["nodes"],
        json!([0, c.skeleton.len()]),
        "the mesh node is a scene root"
    );
    assert!(
        mesh_node.get("translation").is_none()
            && mesh_node.get("rotation").is_none()
            && mesh_node.get("matrix").is_none()
    );
    assert_eq!(
        doc["skins"][0]["joints"].as_array().unwrap().len(),
        c.skeleton.len()
    );
    // Centimetres to metres: the Leg sits 0.1 m below the hips.
    assert_eq!(nodes[1]["translation"], json!([0.0, -0.1, 0.0]));
    let anim = &doc["animations"][0];
    assert_eq!(anim["name"], "walk");
    // Hips: translation + rotation; Leg: rotation; the end site: none.
    assert_eq!(anim["channels"].as_array().unwrap().len(), 3);
    let input = anim["samplers"][0]["input"].as_u64().unwrap() as usize;
    assert_eq!(
        doc["accessors"][input]["max"],
        json!([(2.0f64 / 30.0) as f32])
    );
    assert!(anim["samplers"]
        .as_array()
        .unwrap()
        .iter()
        .all(|s| s["interpolation"] == "LINEAR" && s["input"] == input));
    for view in doc["bufferViews"].as_array().unwrap() {
        assert_eq!(view["byteOffset"].as_u64().unwrap() % 4, 0);
    }
}

#[test]
fn glb_chunks_are_aligned_and_their_lengths_add_up() {
    let bytes = to_glb(&clip()).unwrap();
    let word = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(word(8), bytes.len());
    let json_len = word(12);
    assert_eq!(json_len % 4, 0);
    let bin_len = word(20 + json_len);
    assert_eq!(20 + json_len + 8 + bin_len, bytes.len());
    let doc: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    assert_eq!(
        doc["buffers"][0]["byteLength"].as_u64().unwrap() as usize,
        bin_len
    );
    assert!(doc["buffers"][0].get("uri").is_none());
}

#[test]
fn bad_clips_are_refused_naming_frame_and_joint() {
    let mut c = clip();
    c.poses[2].rotations[1] = glam::DQuat::from_xyzw(f64::NAN, 0.0, 0.0, 1.0);
    let err = to_glb(&c).unwrap_err().to_string();
    assert!(
        err.contains("frame 2") && err.contains("'Leg'") && err.contains("rotation"),
        "{err}"
    );
    let mut c = clip();
    c.poses[1].translations[0].x = f64::INFINITY;
    assert!(to_glb(&c)
        .unwrap_err()
        .to_string()
        .contains("frame 1, joint 'Hips'"));
    let mut c = clip();
    c.poses.clear();
    assert!(matches!(to_glb(&c), Err(ExportError::EmptyClip)));
    let mut c = clip();
    c.skeleton.joints[0].scale = 1e-40;
    assert!(
        matches!(to_glb(&c), Err(ExportError::OutOfRange(_))),
        "an IBM of 1e40 does not fit an f32"
    );
    let mut c = clip();
    c.fps = 0.0;
    assert!(matches!(to_glb(&c), Err(ExportError::BadFrameRate(_))));
    let err = write(Path::new("/tmp/x.fbx"), &clip())
        .unwrap_err()
        .to_string();
    assert!(err.contains("expected a .glb or .gltf"), "{err}");
}

#[test]
fn influences_are_merged_normalised_and_unused_slots_point_at_joint_0() {
    let skin_joints = [5, 7, 9];
    let (j, w) =
        mesh::clean_influences(&[1, 1, 2, 0], &[0.2, 0.2, 0.2, 0.0], &skin_joints).unwrap();
    assert_eq!(j, [7, 9, 0, 0]);
    assert!((w[0] - 2.0 / 3.0).abs() < 1e-6 && (w[1] - 1.0 / 3.0).abs() < 1e-6 && w[2] == 0.0);
    assert_eq!(w.iter().sum::<f32>(), 1.0);
    let (j, w) = mesh::clean_influences(&[2, 0, 0, 0], &[0.0; 4], &skin_joints).unwrap();
    assert_eq!(
        (j, w),
        ([9, 0, 0, 0], [1.0, 0.0, 0.0, 0.0]),
        "no weight: rigid on the first slot"
    );
    assert!(mesh::clean_influences(&[3, 0, 0, 0], &[1.0, 0.0, 0.0, 0.0], &skin_joints).is_none());
}

#[test]
fn several_roots_share_one_common_root_node() {
    let two = BVH.replace("MOTION", "ROOT Prop\n{\n OFFSET 50 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n End Site\n {\n  OFFSET 0 5 0\n }\n}\nMOTION")
        .replace(" 40 50 60\n", " 40 50 60 0 0 0\n")
        .replace(" 85 10\n", " 85 10 0 0 0\n")
        .replace(" -20 30\n", " -20 30 0 0 0\n");
    let c = bvh::parse(two.as_bytes(), "two.bvh").unwrap();
    let doc = json_of(&c);
    let top = c.skeleton.len();
    assert_eq!(doc["nodes"][top]["children"], json!([0, 3]));
    assert_eq!(doc["scenes"][0]["nodes"], json!([top, top + 1]));
    assert_eq!(doc["skins"][0]["skeleton"], json!(top));
}

#[test]
fn bin_file_names_are_percent_encoded() {
    assert_eq!(percent_encode("my walk#2.bin"), "my%20walk%232.bin");
}

#[test]
fn a_mesh_that_draws_nothing_becomes_bones() {
    let mut c = clip();
    c.mesh = Some(crate::mesh::SkinnedMesh {
        primitives: vec![crate::mesh::MeshPrimitive::default()],
        skin_joints: vec![0],
        inverse_bind_matrices: vec![[0.0; 16]],
    });
    let doc = json_of(&c);
    let prims = doc["meshes"][0]["primitives"].as_array().unwrap();
    assert_eq!(prims.len(), 1);
    let position = prims[0]["attributes"]["POSITION"].as_u64().unwrap() as usize;
    assert!(doc["accessors"][position]["count"].as_u64().unwrap() >= 24 * c.skeleton.len() as u64);
}
