//! Inference time of the shipped segmenter on a 960×540 frame (the budget: ≤ 250 ms
//! on the project's 2-core machine), and of its two halves: the network at its internal
//! resolution and the full-resolution upsample + arg-max.

use criterion::{Criterion, criterion_group, criterion_main};
use evade_seg::Segmenter;

fn frame(width: usize, height: usize) -> Vec<u8> {
    // A deterministic picture with edges everywhere: the network's cost does not depend on
    // content, but the guided upsampling only works on pixels near a class boundary, so this
    // is its worst case (predict_960x540 about 225 ms here, 19:46 UTC, against a median of
    // 150 ms on simulated frames in `evade seg eval`).
    (0..width * height)
        .flat_map(|i| {
            let (x, y) = (i % width, i / width);
            [
                (x * 7 % 256) as u8,
                (y * 5 % 256) as u8,
                ((x ^ y) % 256) as u8,
            ]
        })
        .collect()
}

fn depth_ramp(width: usize, height: usize) -> Vec<f32> {
    (0..width * height)
        .map(|i| 1.0 + (i % width) as f32 / width as f32)
        .collect()
}

fn bench_inference(c: &mut Criterion) {
    let seg = match Segmenter::embedded() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cannot load the shipped weights: {e}");
            return;
        }
    };
    let (w, h) = (960, 540);
    let rgb = frame(w, h);
    let depth = depth_ramp(w, h);
    let mut group = c.benchmark_group("seg");
    group.sample_size(20);
    group.bench_function("predict_960x540", |b| {
        b.iter(|| {
            seg.predict_rgbd(w, h, &rgb, Some(&depth))
                .map(|l| l.len())
                .unwrap_or(0)
        })
    });
    let (iw, ih) = (seg.config().input_width, seg.config().input_height);
    let small = frame(iw, ih);
    let small_depth = depth_ramp(iw, ih);
    group.bench_function("predict_internal_resolution", |b| {
        b.iter(|| {
            seg.predict_rgbd(iw, ih, &small, Some(&small_depth))
                .map(|l| l.len())
                .unwrap_or(0)
        })
    });
    group.finish();
}

criterion_group!(benches, bench_inference);
criterion_main!(benches);
