//! Fuzz smoke: the parsers behind `fuzz/` fed seeded random, truncated and mutated inputs
//! never panic (stable Rust has no cargo-fuzz; this is what CI runs).

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn mutations(valid: &[u8], rng: &mut StdRng, count: usize) -> Vec<Vec<u8>> {
    let mut out = Vec::with_capacity(count);
    for i in 0..count {
        let mut v = valid.to_vec();
        match i % 3 {
            0 => v.truncate(rng.random_range(0..=valid.len())),
            1 => {
                for _ in 0..rng.random_range(1..8) {
                    let j = rng.random_range(0..v.len());
                    v[j] = rng.random();
                }
            }
            _ => {
                let n = rng.random_range(0..256);
                v = (0..n).map(|_| rng.random()).collect();
            }
        }
        out.push(v);
    }
    out
}

#[test]
fn png_decoders_never_panic() {
    let labels: Vec<u8> = (0..24 * 16).map(|i| (i % 8) as u8).collect();
    let valid = evade_seg::image::encode_labels_png(24, 16, &labels).expect("encode");
    let mut rng = StdRng::seed_from_u64(11);
    for input in mutations(&valid, &mut rng, 3000) {
        let _ = evade_seg::image::decode_rgb_png(&input);
        let _ = evade_seg::image::decode_labels_png(&input);
        let _ = evade_seg::image::decode_depth_png(&input);
    }
    // A valid 16-bit depth image, mutated.
    let mut depth = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut depth, 24, 16);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        let mut w = enc.write_header().expect("header");
        w.write_image_data(&[0x12; 24 * 16 * 2]).expect("data");
    }
    assert!(evade_seg::image::decode_depth_png(&depth).is_ok());
    for input in mutations(&depth, &mut rng, 2000) {
        let _ = evade_seg::image::decode_depth_png(&input);
    }
}

#[test]
fn weight_parser_never_panics() {
    let valid = evade_seg::segmenter::EMBEDDED_WEIGHTS;
    // Mutate only the header region and the start of the data: that is where parsing happens.
    let head = &valid[..valid.len().min(4096)];
    let mut rng = StdRng::seed_from_u64(12);
    for input in mutations(head, &mut rng, 1500) {
        let _ = evade_seg::weights::parse(&input, "smoke");
    }
    for _ in 0..200 {
        let mut v = valid.to_vec();
        for _ in 0..4 {
            let j = rng.random_range(0..v.len().min(2048));
            v[j] = rng.random();
        }
        let _ = evade_seg::weights::parse(&v, "smoke");
    }
}

#[test]
fn refiner_parser_never_panics() {
    let valid = evade_seg::segmenter::EMBEDDED_REFINER;
    assert!(evade_seg::refine::Refiner::from_bytes(valid, "shipped").is_ok());
    let mut rng = StdRng::seed_from_u64(13);
    for input in mutations(valid, &mut rng, 600) {
        let _ = evade_seg::refine::Refiner::from_bytes(&input, "smoke");
    }
    // Whole file, a few bytes of its header (shapes, config JSON) changed.
    let header = u64::from_le_bytes(valid[..8].try_into().expect("8 bytes")) as usize + 8;
    for _ in 0..300 {
        let mut v = valid.to_vec();
        for _ in 0..3 {
            let j = rng.random_range(8..header.min(v.len()));
            v[j] = rng.random();
        }
        let _ = evade_seg::refine::Refiner::from_bytes(&v, "smoke");
    }
}
