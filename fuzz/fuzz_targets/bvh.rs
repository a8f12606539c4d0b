//! Fuzzes the BVH importer: any bytes must give a clip or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = motion_engine::import::bvh::parse(data, "fuzz.bvh");
});
