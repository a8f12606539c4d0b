//! Fuzzes the FBX importer (binary and ASCII, through ufbx): a clip or an error, never a
//! panic. Seed it with tests/corpus/*.fbx.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = motion_engine::import::fbx::parse(data, "fuzz.fbx", None);
});
