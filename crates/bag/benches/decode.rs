//! Decoding a 960×540 colour + depth pair from a bag: `cargo bench -p evade-bag --bench decode`.
//! `payloads`: the two CDR messages to evade's RGB and millimetre depth images (what playback
//! does per frame once the bytes are read); `bag_frame`: `Bag::frame` on a one-frame bag file
//! (open the file, stream to the messages, decode, camera pose and joints). And the other way,
//! what recording a run costs per frame: `record_frame` (`BagRecorder::record_frame` into a file:
//! what the `live-record` thread does per frame, apart from joint states and JSON), and
//! `frame clone` (all the frame thread itself does for a recording, besides a queue push).
//! Prints the CPU.

use criterion::{Criterion, criterion_group, criterion_main};
use evade_bag::convert::{color_from_msg, depth_from_msg};
use evade_bag::msgs::Image;
use evade_bag::{Bag, BagOptions, BagRecorder, RecorderOptions};
use evade_camera::{RenderOptions, TimedFrame, scenario};

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

fn bench(c: &mut Criterion) {
    eprintln!("CPU: {}", cpu_model());
    let scene = scenario::validation_2();
    let q = scene.start.unwrap_or([0.0; 6]);
    let camera = scenario::default_camera(true);
    let (frame, _) = scenario::render_scene(
        "validation-2",
        Some(1),
        &scene,
        &q,
        &camera,
        &RenderOptions::kinect_v2(1),
    );
    let dir = std::env::temp_dir().join(format!("evade-bag-bench-{}", std::process::id()));
    let path = dir.join("pair.mcap");
    let mut rec = BagRecorder::create(&path, RecorderOptions::default()).expect("create bag");
    rec.record_frame(&TimedFrame {
        index: 0,
        stamp: 1000.0,
        joints: Some(q),
        frame: frame.clone(),
    })
    .expect("record");
    rec.finish().expect("finish");
    let color = Image {
        header: evade_bag::msgs::Header {
            stamp: 1000.0,
            frame_id: "camera_color_optical_frame".into(),
        },
        height: frame.color.height,
        width: frame.color.width,
        encoding: "rgb8".into(),
        is_bigendian: false,
        step: 3 * frame.color.width,
        data: &frame.color.data,
    }
    .encode();
    let depth_bytes = evade_bag::convert::depth_mm_bytes(&frame.depth);
    let depth = Image {
        header: evade_bag::msgs::Header {
            stamp: 1000.0,
            frame_id: "camera_color_optical_frame".into(),
        },
        height: frame.depth.height,
        width: frame.depth.width,
        encoding: "16UC1".into(),
        is_bigendian: false,
        step: 2 * frame.depth.width,
        data: &depth_bytes,
    }
    .encode();
    c.bench_function("payloads 960x540 rgb8 + 16UC1", |b| {
        b.iter(|| {
            let c = Image::decode(&color).expect("colour");
            let d = Image::decode(&depth).expect("depth");
            let rgb = color_from_msg(&c).expect("rgb");
            let mm = depth_from_msg(&d).expect("mm");
            std::hint::black_box((rgb, mm));
        })
    });
    let bag = Bag::open(&path, &BagOptions::default()).expect("open");
    c.bench_function("bag_frame 960x540 from file", |b| {
        b.iter(|| std::hint::black_box(bag.frame(0).expect("frame")))
    });
    c.bench_function(
        "frame clone 960x540 (the frame thread's cost of a recording)",
        |b| b.iter(|| std::hint::black_box(frame.clone())),
    );
    let mut group = c.benchmark_group("record");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(3));
    let mut round = 0u64;
    group.bench_function("record_frame 960x540 to file", |b| {
        b.iter_custom(|iters| {
            round += 1;
            let path = dir.join(format!("record-{round}.mcap"));
            let mut rec =
                BagRecorder::create(&path, RecorderOptions::default()).expect("create bag");
            let mut timed = TimedFrame {
                index: 0,
                stamp: 1000.0,
                joints: Some(q),
                frame: frame.clone(),
            };
            let start = std::time::Instant::now();
            for k in 0..iters {
                timed.index = k;
                timed.stamp = 1000.0 + k as f64 / 30.0;
                rec.record_frame(&timed).expect("record");
            }
            rec.finish().expect("finish");
            let took = start.elapsed();
            let _ = std::fs::remove_file(&path);
            took
        })
    });
    group.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
