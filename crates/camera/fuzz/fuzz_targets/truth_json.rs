//! Fuzzes the `truth.json` parser: `cargo +nightly fuzz run truth_json`.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| evade_camera::fuzz_truth_json(data));
