//! Fuzzes the glTF/GLB importer (no external files): a clip or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = motion_engine::import::gltf::parse(data, "fuzz.glb", None, None);
});
