//! Inference time of the shipped segmenter on a 960×540 frame (issue 20's target: ≤ 120 ms
//! on the project's 2-core machine): on the simulated test frame with and without the
//! boundary refiner (their difference is the refiner's cost), each by the inference engine
//! (`evade_seg::fast`) and by the candle reference forward pass (`…_reference`: the code
//! before the engine, measured in the same run), on a synthetic frame with edges everywhere
//! (the upsampling's and the refiner's worst case), and at the network's internal
//! resolution; and the size check on a frame of eight cylinders' worth of obj1/obj2 pixels.
//!
//! Before criterion's figures it prints the CPU (model, vector units), the load, and a
//! profile: the median time of every stage of `predict_rgbd` on the simulated frame for both
//! engines, and of every convolution of the network alone, by the engine and by the
//! reference (`conv::conv2d` + bias + ReLU through candle).

use std::time::{Duration, Instant};

use candle_core::{Device, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use evade_seg::fast::{Epilogue, conv_into};
use evade_seg::size::{Focal, SizeCheck};
use evade_seg::{Engine, Segmenter};

fn cpu_model() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = info
        .lines()
        .find_map(|l| {
            l.strip_prefix("model name")
                .map(|r| r.trim_start_matches([' ', '\t', ':']))
        })
        .unwrap_or("unknown CPU")
        .to_string();
    #[allow(unused_mut)]
    let mut units = Vec::<&str>::new();
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx2") {
            units.push("avx2");
        }
        if is_x86_feature_detected!("fma") {
            units.push("fma");
        }
        if is_x86_feature_detected!("avx512f") {
            units.push("avx512f");
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let load: Vec<&str> = load.split_whitespace().take(3).collect();
    format!(
        "{model}, {} threads, {} (load {})",
        rayon::current_num_threads(),
        units.join("+"),
        load.join(" ")
    )
}

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Median per-stage times of `runs` profiled predictions.
fn stage_medians(
    seg: &Segmenter,
    img: &evade_seg::image::Rgb,
    depth: &[f32],
    runs: usize,
) -> Vec<(String, String, Duration)> {
    let mut all: Vec<Vec<(String, String, Duration)>> = Vec::new();
    for _ in 0..runs {
        match seg.profile(img.width, img.height, &img.data, Some(depth)) {
            Ok((_, p)) => all.push(p.stages),
            Err(e) => {
                eprintln!("profile failed: {e}");
                return Vec::new();
            }
        }
    }
    let first = all[0].clone();
    first
        .iter()
        .enumerate()
        .map(|(i, (name, note, _))| {
            let times = all.iter().filter_map(|s| s.get(i).map(|x| x.2)).collect();
            (name.clone(), note.clone(), median(times))
        })
        .collect()
}

fn profile(_c: &mut Criterion) {
    println!("CPU: {}", cpu_model());
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/frame"));
    let (Ok((img, depth)), Ok(fast)) = (
        evade_seg::image::read_labelled_rgbd(dir).map(|(img, d)| (img.rgb, d)),
        Segmenter::embedded(),
    ) else {
        eprintln!("cannot read the test frame or the shipped weights: no profile");
        return;
    };
    let Ok(reference) = fast.clone().with_engine(Engine::Reference) else {
        return;
    };
    let runs = 15;
    for (name, seg) in [("engine", &fast), ("reference", &reference)] {
        let stages = stage_medians(seg, &img, &depth, runs);
        let total: Duration = stages.iter().map(|s| s.2).sum();
        println!(
            "\nprofile, {name}, simulated {}×{} frame (median of {runs}; sum {:.1} ms):",
            img.width,
            img.height,
            ms(total)
        );
        for (stage, note, d) in &stages {
            println!("  {:>8.2} ms  {stage:<40} {note}", ms(*d));
        }
    }
    // Every convolution alone, engine vs reference.
    let cfg = fast.config().clone();
    let (c, h, w) = (cfg.input_channels(), cfg.input_height, cfg.input_width);
    let Some(net) = fast.fast_net() else { return };
    let xs = vec![0.1f32; c * h * w];
    let Ok((_, p)) = net.cell_logits_profiled(&xs, h, w) else {
        return;
    };
    println!("\nconvolutions alone (median of 9; input c×h×w → output, MMAC):");
    println!(
        "  {:<22} {:>18} {:>7} {:>9} {:>9} {:>6}",
        "layer", "input", "MMAC", "engine", "ref", "ratio"
    );
    let mut scratch = Vec::new();
    let (mut sum_fast, mut sum_ref) = (0.0, 0.0);
    for (name, conv, (ih, iw)) in &p.convolutions {
        let g = conv.geometry();
        let (oh, ow) = (g.out_size(*ih), g.out_size(*iw));
        let x: Vec<f32> = (0..conv.c_in() * ih * iw)
            .map(|i| (i % 7) as f32 * 0.1)
            .collect();
        let mut out = vec![0f32; conv.c_out() * oh * ow];
        let t_fast = median(
            (0..9)
                .map(|_| {
                    let t = Instant::now();
                    conv_into(conv, &x, *ih, *iw, &mut out, Epilogue::RELU, &mut scratch);
                    t.elapsed()
                })
                .collect(),
        );
        let dev = Device::Cpu;
        let k = g.k;
        let (Ok(xt), Ok(wt), Ok(bt)) = (
            Tensor::from_vec(x.clone(), (1, conv.c_in(), *ih, *iw), &dev),
            Tensor::from_vec(
                conv.weight().to_vec(),
                (conv.c_out(), conv.c_in(), k, k),
                &dev,
            ),
            Tensor::from_vec(conv.bias().to_vec(), conv.c_out(), &dev),
        ) else {
            return;
        };
        let t_ref = median(
            (0..9)
                .map(|_| {
                    let t = Instant::now();
                    let _ = evade_seg::conv::conv2d(&xt, &wt, Some(&bt), g).and_then(|y| y.relu());
                    t.elapsed()
                })
                .collect(),
        );
        let mmac = (conv.c_out() * oh * ow * conv.c_in() * k * k) as f64 / 1e6;
        sum_fast += ms(t_fast);
        sum_ref += ms(t_ref);
        println!(
            "  {name:<22} {:>18} {mmac:>7.1} {:>6.2} ms {:>6.2} ms {:>5.1}×",
            format!(
                "{}×{ih}×{iw} k{k}/{} d{}",
                conv.c_in(),
                g.stride,
                g.dilation
            ),
            ms(t_fast),
            ms(t_ref),
            ms(t_ref) / ms(t_fast).max(1e-9)
        );
    }
    println!(
        "  {:<22} {:>18} {:>7} {sum_fast:>6.1} ms {sum_ref:>6.1} ms",
        "all", "", ""
    );
}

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
            let refs = [&seg, &plain].map(|s| s.clone().with_engine(Engine::Reference));
            let [Ok(seg_ref), Ok(plain_ref)] = refs else {
                return;
            };
            for (name, s) in [
                ("sim_frame_refined", &seg),
                ("sim_frame_refined_reference", &seg_ref),
                ("sim_frame_unrefined", &plain),
                ("sim_frame_unrefined_reference", &plain_ref),
            ] {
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
    if let Ok(reference) = seg.clone().with_engine(Engine::Reference) {
        group.bench_function("predict_960x540_reference", |b| {
            b.iter(|| {
                reference
                    .predict_rgbd(w, h, &rgb, Some(&depth))
                    .map(|l| l.len())
                    .unwrap_or(0)
            })
        });
    }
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

criterion_group!(benches, profile, bench_inference);
criterion_main!(benches);
