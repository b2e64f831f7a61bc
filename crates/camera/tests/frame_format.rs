//! The frame directory format: byte-for-byte round trips, every rejection the reader promises,
//! and a fuzz smoke over the parsers (what CI runs in place of cargo-fuzz).

use std::path::{Path, PathBuf};

use evade_camera::frame::{
    self, CAMERA_FILE, COLOR_FILE, DEPTH_FILE, LABELS_FILE, decode_color_png, decode_depth_png,
    decode_labels_png, encode_png, parse_camera_json,
};
use evade_camera::scenario::default_camera;
use evade_camera::{
    CameraError, CameraInfo, DepthImage, DepthSensor, Distortion, Frame, LabelImage, RgbImage,
    read_frame, write_frame,
};
use evade_kinematics::Pose;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-camera-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn small_frame(seed: u64, labels: bool) -> Frame {
    let mut camera = default_camera(true);
    camera.width = 40;
    camera.height = 30;
    camera.cx = 19.5;
    camera.cy = 14.5;
    let mut rng = StdRng::seed_from_u64(seed);
    let n = 40 * 30;
    Frame {
        color: RgbImage {
            width: 40,
            height: 30,
            data: (0..3 * n).map(|_| rng.random()).collect(),
        },
        depth: DepthImage {
            width: 40,
            height: 30,
            data: (0..n).map(|_| rng.random()).collect(),
            scale: camera.depth_scale,
        },
        labels: labels.then(|| LabelImage {
            width: 40,
            height: 30,
            data: (0..n).map(|_| rng.random_range(0..8)).collect(),
        }),
        camera,
    }
}

fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn round_trip_is_byte_for_byte() {
    let root = temp_dir("roundtrip");
    for (k, labels) in [(1, true), (2, false)] {
        let mut original = small_frame(k, labels);
        if k == 1 {
            original.camera.distortion = Some(Distortion {
                k1: 0.1,
                k2: -0.02,
                p1: 1e-4,
                p2: -3e-4,
                k3: 0.001,
            });
        }
        let a = root.join(format!("a{k}"));
        let b = root.join(format!("b{k}"));
        write_frame(&a, &original).unwrap();
        let read = read_frame(&a).unwrap();
        assert!(read == original, "pixels and camera survive");
        write_frame(&b, &read).unwrap();
        assert_eq!(files_of(&a), files_of(&b), "rewriting gives the same bytes");
        assert_eq!(files_of(&a).len(), if labels { 4 } else { 3 });
        // Overwriting an existing frame replaces it atomically (no stale labels.png).
        let mut without = read.clone();
        without.labels = None;
        write_frame(&a, &without).unwrap();
        assert!(!a.join(LABELS_FILE).exists());
        assert!(read_frame(&a).unwrap() == without);
    }
    // No temporary directories are left behind.
    let leftovers: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty());
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn unregistered_depth_round_trips() {
    let root = temp_dir("unregistered");
    let mut f = small_frame(3, true);
    f.camera.depth_sensor = Some(DepthSensor {
        width: 20,
        height: 15,
        fx: 18.0,
        fy: 18.0,
        cx: 9.5,
        cy: 7.0,
        color_from_depth: Pose::from_ur([0.05, 0.0, 0.0, 0.0, 0.01, 0.0]),
        distortion: None,
    });
    f.depth.width = 20;
    f.depth.height = 15;
    f.depth.data.truncate(300);
    write_frame(&root.join("f"), &f).unwrap();
    let back = read_frame(&root.join("f")).unwrap();
    assert_eq!(back.camera, f.camera);
    assert!(back.depth == f.depth, "depth differs");
    assert!(back == f, "frame differs");
    std::fs::remove_dir_all(&root).unwrap();
}

/// Writes a valid frame, lets `spoil` damage it, and checks the reader's error mentions
/// `expected` (and the file).
fn check(name: &str, spoil: impl FnOnce(&Path), expected: &[&str]) {
    let root = temp_dir(name);
    let dir = root.join("frame");
    write_frame(&dir, &small_frame(9, true)).unwrap();
    spoil(&dir);
    let err = read_frame(&dir).expect_err(name);
    let text = err.to_string();
    for e in expected {
        assert!(text.contains(e), "{name}: `{text}` lacks `{e}`");
    }
    std::fs::remove_dir_all(&root).unwrap();
}

fn gray8(w: u32, h: u32) -> Vec<u8> {
    encode_png(
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &vec![0; (w * h) as usize],
    )
    .unwrap()
}

#[test]
fn reader_rejects_bad_frames_with_the_file_named() {
    check(
        "no-dir",
        |d| std::fs::remove_dir_all(d).unwrap(),
        &["frame", "missing"],
    );
    check(
        "no-color",
        |d| std::fs::remove_file(d.join(COLOR_FILE)).unwrap(),
        &["color.png", "missing"],
    );
    check(
        "no-depth",
        |d| std::fs::remove_file(d.join(DEPTH_FILE)).unwrap(),
        &["depth.png", "missing"],
    );
    check(
        "no-camera",
        |d| std::fs::remove_file(d.join(CAMERA_FILE)).unwrap(),
        &["camera.json", "missing"],
    );
    check(
        "depth-8bit",
        |d| std::fs::write(d.join(DEPTH_FILE), gray8(40, 30)).unwrap(),
        &["depth.png", "16-bit grey", "8-bit grey"],
    );
    check(
        "color-gray",
        |d| std::fs::write(d.join(COLOR_FILE), gray8(40, 30)).unwrap(),
        &["color.png", "8-bit RGB", "8-bit grey"],
    );
    check(
        "labels-rgb",
        |d| {
            std::fs::copy(d.join(COLOR_FILE), d.join(LABELS_FILE))
                .map(|_| ())
                .unwrap()
        },
        &["labels.png", "8-bit grey", "8-bit RGB"],
    );
    check(
        "labels-size",
        |d| std::fs::write(d.join(LABELS_FILE), gray8(41, 30)).unwrap(),
        &["labels.png", "41×30", "40×30"],
    );
    check(
        "truncated",
        |d| {
            let bytes = std::fs::read(d.join(COLOR_FILE)).unwrap();
            std::fs::write(d.join(COLOR_FILE), &bytes[..bytes.len() / 2]).unwrap()
        },
        &["color.png", "PNG"],
    );
    check(
        "corrupt",
        |d| {
            let mut bytes = std::fs::read(d.join(DEPTH_FILE)).unwrap();
            let n = bytes.len();
            bytes[n / 2] ^= 0x55;
            bytes[n / 2 + 1] ^= 0xaa;
            std::fs::write(d.join(DEPTH_FILE), bytes).unwrap()
        },
        &["depth.png"],
    );
    check(
        "not-png",
        |d| std::fs::write(d.join(COLOR_FILE), b"hello").unwrap(),
        &["color.png", "not a readable PNG"],
    );
    fn camera_text(f: impl Fn(String) -> String) -> impl FnOnce(&Path) {
        move |d: &Path| {
            let text = std::fs::read_to_string(d.join(CAMERA_FILE)).unwrap();
            std::fs::write(d.join(CAMERA_FILE), f(text)).unwrap()
        }
    }
    check(
        "nan",
        camera_text(|t: String| t.replacen("\"fx\": 540.685", "\"fx\": NaN", 1)),
        &["camera.json"],
    );
    check(
        "negative-fx",
        camera_text(|t: String| t.replacen("\"fx\": 540.685", "\"fx\": -1.0", 1)),
        &["camera.json", "fx"],
    );
    check(
        "huge",
        camera_text(|t: String| t.replacen("\"fy\": 540.685", "\"fy\": 1e999", 1)),
        &["camera.json"],
    );
    check(
        "unknown-key",
        camera_text(|t: String| t.replacen("\"fx\"", "\"focal\": 1, \"fx\"", 1)),
        &["camera.json", "focal"],
    );
    check(
        "not-rigid",
        camera_text(|t: String| t.replacen("-1.0", "-2.0", 1)),
        &["camera.json", "camera_to_base"],
    );
    check(
        "size",
        camera_text(|t: String| t.replacen("\"width\": 40", "\"width\": 41", 1)),
        &["color.png", "40×30", "41×30"],
    );
}

#[test]
fn camera_json_of_the_default_camera_reads_back() {
    let camera = default_camera(false);
    let back = parse_camera_json(camera.to_json().as_bytes()).unwrap();
    assert_eq!(back, camera);
    assert_eq!((camera.width, camera.height), (1920, 1080));
    let half = camera.half();
    assert_eq!((half.width, half.height), (960, 540));
    assert_eq!((half.cx, half.cy), (479.5, 269.5));
    assert!((half.fx - camera.fx / 2.0).abs() < 1e-12);
    // The same ray passes through corresponding pixels.
    let full_ray = camera.pixel_ray(1000.5, 600.5);
    let half_ray = half.pixel_ray(500.0, 300.0);
    assert!((full_ray - half_ray).length() < 1e-12);
}

#[test]
fn distortion_inverts() {
    let d = Distortion {
        k1: -0.1,
        k2: 0.03,
        p1: 0.001,
        p2: -0.0005,
        k3: 0.0,
    };
    let mut camera = CameraInfo::kinect_v2(Pose::IDENTITY);
    camera.distortion = Some(d);
    for (u, v) in [(0.0, 0.0), (959.5, 539.5), (1900.0, 20.0), (300.0, 1000.0)] {
        let ray = camera.pixel_ray(u, v);
        let [pu, pv] = camera.project(ray * 2.0).unwrap();
        assert!(
            (pu - u).abs() < 1e-6 && (pv - v).abs() < 1e-6,
            "{u},{v} -> {pu},{pv}"
        );
    }
}

#[test]
fn fuzz_smoke() {
    let frame = small_frame(5, true);
    let files = frame::encode_frame(&frame).unwrap();
    let seeds: Vec<Vec<u8>> = files.iter().map(|(_, b)| b.clone()).collect();
    let mut rng = StdRng::seed_from_u64(2024);
    let mut inputs: Vec<Vec<u8>> = Vec::new();
    for s in &seeds {
        for cut in (0..s.len()).step_by((s.len() / 60).max(1)) {
            inputs.push(s[..cut].to_vec());
        }
        for _ in 0..600 {
            let mut m = s.clone();
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..m.len());
                match rng.random_range(0..3) {
                    0 => m[i] = rng.random(),
                    1 => {
                        m.remove(i);
                    }
                    _ => m.insert(i, rng.random()),
                }
            }
            inputs.push(m);
        }
    }
    for _ in 0..500 {
        let n = rng.random_range(0..200);
        inputs.push((0..n).map(|_| rng.random()).collect());
    }
    let mut accepted = 0;
    for input in &inputs {
        evade_camera::fuzz_camera_json(input);
        evade_camera::fuzz_png(input);
        accepted += usize::from(parse_camera_json(input).is_ok())
            + usize::from(decode_color_png(input).is_ok())
            + usize::from(decode_depth_png(input, 0.001).is_ok())
            + usize::from(decode_labels_png(input).is_ok());
    }
    assert!(inputs.len() > 2000);
    assert!(
        accepted > 0,
        "some untouched prefixes or benign mutations still parse"
    );
    let _ = CameraError::InvalidArgument(String::new());
}

#[test]
fn depth_in_metres_has_zero_for_no_reading() {
    let depth = DepthImage {
        width: 3,
        height: 1,
        data: vec![0, 1000, 1537],
        scale: 0.001,
    };
    assert_eq!(depth.to_metres(), vec![0.0, 1.0, 1.537]);
    assert_eq!(depth.metres(0, 0), None);
    assert_eq!(depth.metres(2, 0), Some(1537.0 * 0.001));
}
