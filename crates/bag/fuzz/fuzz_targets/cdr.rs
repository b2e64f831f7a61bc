//! Fuzzes the CDR decoders (Image, CameraInfo, TFMessage, JointState) and the image and camera
//! conversions: `cargo +nightly fuzz run cdr`.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| evade_bag::fuzz_cdr(data));
