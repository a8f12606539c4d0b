//! The viewport's WGSL parses and validates with naga (no GPU needed), and the entry
//! points the pipelines name exist.

use motion_app::render::viewport::{COMPOSITE_WGSL, SCENE_WGSL};

fn validate(name: &str, source: &str, entry_points: &[&str]) {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    for ep in entry_points {
        assert!(
            module.entry_points.iter().any(|e| e.name == *ep),
            "{name} lacks {ep}"
        );
    }
}

#[test]
fn the_viewport_shaders_validate() {
    validate(
        "scene.wgsl",
        SCENE_WGSL,
        &["vs_lit", "fs_lit", "vs_line", "fs_line"],
    );
    validate("composite.wgsl", COMPOSITE_WGSL, &["vs_main", "fs_main"]);
}
