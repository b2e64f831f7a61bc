//! Inference time of the shipped segmenter on a 960×540 frame (the budget: ≤ 250 ms
//! on the project's 2-core machine): on the simulated test frame with and without the
//! boundary refiner (their difference is the refiner's cost), on a synthetic frame with edges
//! everywhere (the upsampling's and the refiner's worst case), and at the network's internal
//! resolution.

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
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/frame"));
    let sim = evade_seg::image::read_labelled_rgbd(dir).map(|(img, d)| (img.rgb, d));
    match (sim, Segmenter::embedded_network()) {
        (Ok((img, d)), Ok(plain)) => {
            for (name, s) in [("sim_frame_refined", &seg), ("sim_frame_unrefined", &plain)] {
                group.bench_function(name, |b| {
                    b.iter(|| {
                        s.predict_rgbd(img.width, img.height, &img.data, Some(&d))
                            .map(|l| l.len())
                            .unwrap_or(0)
                    })
                });
            }
        }
        (Err(e), _) => eprintln!("cannot read the test frame: {e}"),
        (_, Err(e)) => eprintln!("cannot load the shipped network: {e}"),
    }
    group.bench_function("predict_960x540", |b| {
        b.iter(|| {
            seg.predict_rgbd(w, h, &rgb, Some(&depth))
                .map(|l| l.len())
                .unwrap_or(0)
        })
    });
    if let Ok(plain) = Segmenter::embedded_network() {
        group.bench_function("predict_960x540_unrefined", |b| {
            b.iter(|| {
                plain
                    .predict_rgbd(w, h, &rgb, Some(&depth))
                    .map(|l| l.len())
                    .unwrap_or(0)
            })
        });
    }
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
