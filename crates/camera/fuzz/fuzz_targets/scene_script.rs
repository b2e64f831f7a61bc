//! Fuzzes a scene file's `[[script]]` section (TOML and JSON): `cargo +nightly fuzz run scene_script`.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| evade_camera::script::fuzz_scene_script(data));
