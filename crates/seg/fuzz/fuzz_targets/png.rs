#![no_main]
//! The three PNG decoders the segmenter reads frames with.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = evade_seg::image::decode_rgb_png(data);
    let _ = evade_seg::image::decode_labels_png(data);
    let _ = evade_seg::image::decode_depth_png(data);
});
