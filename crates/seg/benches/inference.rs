//! Inference time of the shipped segmenter on a 960×540 frame (the budget: ≤ 250 ms
//! on the project's 2-core machine): on the simulated test frame with and without the
//! boundary refiner (their difference is the refiner's cost), on a synthetic frame with edges
//! everywhere (the upsampling's and the refiner's worst case), and at the network's internal
//! resolution; and the size check on a frame of eight cylinders' worth of obj1/obj2 pixels.

use criterion::{Criterion, criterion_group, criterion_main};
use evade_seg::Segmenter;
use evade_seg::size::{Focal, SizeCheck};

/// A 960×540 frame (wall at 3 m, table below row 400) with eight upright "cylinders" of the
/// seed's two sizes at 1–1.7 m, half of each labelled as the other class: every region is
/// flooded, measured and re-labelled.
fn cylinders(width: usize, height: usize, fx: f64) -> (Vec<f32>, Vec<u8>) {
    let mut depth = vec![3.0f32; width * height];
    let mut labels = vec![6u8; width * height];
    for i in 400 * width..width * height {
        depth[i] = 0.9;
        labels[i] = 5;
    }
    for k in 0..8 {
        let z = 1.0 + 0.1 * k as f64;
        let (w, h, class) = if k % 2 == 0 {
            (0.16, 0.20, 1)
        } else {
            (0.08, 0.08, 2)
        };
        let (pw, ph) = ((w * fx / z) as usize, (h * fx / z) as usize);
        let x0 = 20 + k * 115;
        for y in (400 - ph)..400 {
            for x in x0..(x0 + pw).min(width) {
                depth[y * width + x] = z as f32;
                labels[y * width + x] = if x < x0 + pw / 2 { class } else { 3 - class };
            }
        }
    }
    (depth, labels)
}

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
    let fx = 540.685;
    let (cyl_depth, cyl_labels) = cylinders(w, h, fx);
    let check = SizeCheck::seed();
    group.bench_function("size_check_960x540", |b| {
        b.iter(|| {
            let mut labels = cyl_labels.clone();
            check
                .apply(w, h, &cyl_depth, Focal { fx, fy: fx }, &mut labels)
                .map(|d| d.len())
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
