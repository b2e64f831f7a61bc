#![no_main]
//! The boundary refiner's weight-file parser (safetensors, config metadata, layer shapes).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = evade_seg::refine::Refiner::from_bytes(data, "fuzz");
});
