//! Bags written by this crate read back to the same frames, played at recorded speed or as
//! fast as possible; bad bags give errors naming the topic and the message index.

use std::path::{Path, PathBuf};
use std::time::Duration;

use evade_bag::msgs::{
    self, CAMERA_INFO_TYPE, Header, IMAGE_TYPE, Image, TF_TYPE, TransformStamped,
};
use evade_bag::{
    Bag, BagOptions, BagRecorder, BagSource, BagWriter, CameraTf, ChunkCompression, Playback,
    RecorderOptions, RunEvent, RunEventKind, bag_info,
};
use evade_camera::{Frame, FrameSource, RenderOptions, SourceError, TimedFrame, scenario};
use evade_kinematics::Pose;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("evade-bag-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small rendered frame (240 × 135) with the robot at `q`.
fn frame(q: [f64; 6], seed: u64) -> Frame {
    let scene = scenario::validation_2();
    let camera = scenario::default_camera(true).half().half();
    scenario::render_scene(
        "validation-2",
        Some(seed),
        &scene,
        &q,
        &camera,
        &RenderOptions::kinect_v2(seed),
    )
    .0
}

fn q_at(k: f64) -> [f64; 6] {
    [0.1 * k, -1.5 + 0.05 * k, 1.0, -1.2, -1.57, 0.2 * k]
}

#[test]
fn recorder_output_reads_back_frame_for_frame() {
    let dir = temp_dir("roundtrip");
    let mut frames = Vec::new();
    for (mode, name) in [(CameraTf::Static, "static"), (CameraTf::PerFrame, "moving")] {
        let path = dir.join(format!("{name}.mcap"));
        let mut rec = BagRecorder::create(
            &path,
            RecorderOptions {
                camera_tf: mode,
                ..RecorderOptions::default()
            },
        )
        .unwrap();
        frames.clear();
        for k in 0..3 {
            let stamp = 1_700_000_000.0 + 0.1 * k as f64;
            let mut f = frame(q_at(k as f64), k);
            if mode == CameraTf::PerFrame {
                // A camera that moves between frames.
                f.camera.base_from_camera = f.camera.base_from_camera
                    * Pose::from_translation(glam::DVec3::new(0.01 * k as f64, 0.0, 0.0));
            }
            let tf = TimedFrame {
                index: k,
                stamp,
                joints: Some(q_at(k as f64)),
                frame: f,
            };
            rec.record_frame(&tf).unwrap();
            // Joint states between the frames (as a 500 Hz driver would, coarsely).
            rec.record_joints(stamp + 0.05, &q_at(k as f64 + 0.5))
                .unwrap();
            frames.push(tf);
        }
        rec.record_obstacles(1_700_000_000.0, &serde_json::json!({"obstacles": []}))
            .unwrap();
        rec.record_event(
            1_700_000_000.2,
            &RunEvent {
                kind: RunEventKind::Stop,
                reason: "obstacle on the path".into(),
                joints: Some(q_at(2.0)),
                frame: None,
            },
        )
        .unwrap();
        rec.finish().unwrap();

        let bag = Bag::open(&path, &BagOptions::default()).unwrap();
        assert_eq!(bag.frames().len(), 3);
        assert_eq!(bag.color_topic, "/camera/color/image_raw");
        assert_eq!(bag.depth_topic, "/camera/aligned_depth_to_color/image_raw");
        assert!((bag.period().unwrap() - 0.1).abs() < 1e-6);
        for (i, want) in frames.iter().enumerate() {
            let got = bag.frame(i).unwrap();
            assert_eq!(got.index, want.index);
            assert!((got.stamp - want.stamp).abs() < 1e-6);
            assert_eq!(got.frame.color, want.frame.color);
            assert_eq!(got.frame.depth, want.frame.depth);
            let (dt, dr) = got
                .frame
                .camera
                .base_from_camera
                .distance(&want.frame.camera.base_from_camera);
            assert!(
                dt < 1e-9 && dr < 1e-9,
                "{name} frame {i}: pose off by {dt} m {dr} rad"
            );
            let (a, b) = (&got.frame.camera, &want.frame.camera);
            assert_eq!(
                (a.width, a.height, a.fx, a.fy, a.cx, a.cy),
                (b.width, b.height, b.fx, b.fy, b.cx, b.cy)
            );
            let q = got.joints.unwrap();
            for (x, y) in q.iter().zip(want.joints.unwrap()) {
                assert!((x - y).abs() < 1e-9);
            }
        }
        // Interpolated between the frame's and the mid-way joint states.
        let mid = bag.joints_at(1_700_000_000.025).unwrap();
        assert!((mid[0] - 0.025).abs() < 1e-6, "{mid:?}");

        let info = bag_info(&path).unwrap();
        let topic = |t: &str| info.topics.iter().find(|x| x.topic == t).unwrap().clone();
        assert_eq!(topic("/camera/color/image_raw").count, 3);
        assert_eq!(
            topic("/camera/color/image_raw").message_type,
            "sensor_msgs/msg/Image"
        );
        assert!((topic("/camera/color/image_raw").rate_hz.unwrap() - 10.0).abs() < 1e-3);
        assert_eq!(topic("/joint_states").count, 6);
        assert_eq!(topic("/evade/events").encoding, "json");
        let tf_topic = if mode == CameraTf::Static {
            "/tf_static"
        } else {
            "/tf"
        };
        assert_eq!(
            topic(tf_topic).count,
            if mode == CameraTf::Static { 1 } else { 3 }
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn playback_as_fast_as_possible_and_at_recorded_speed() {
    let dir = temp_dir("playback");
    let path = dir.join("p.mcap");
    let mut rec = BagRecorder::create(&path, RecorderOptions::default()).unwrap();
    for k in 0..3u64 {
        rec.record_frame(&TimedFrame {
            index: k,
            stamp: 10.0 + 0.03 * k as f64,
            joints: None,
            frame: frame(q_at(0.0), k),
        })
        .unwrap();
    }
    rec.finish().unwrap();
    let mut fast =
        BagSource::open(&path, &BagOptions::default(), Playback::AsFastAsPossible).unwrap();
    assert!((fast.period().unwrap() - 0.03).abs() < 1e-6);
    let mut n = 0;
    while let Some(f) = fast.next_frame(Duration::from_millis(1)).unwrap() {
        assert_eq!(f.index, n);
        assert_eq!(f.joints, None);
        n += 1;
    }
    assert_eq!(n, 3);

    let mut timed =
        BagSource::open(&path, &BagOptions::default(), Playback::RecordedSpeed).unwrap();
    let first = timed.next_frame(Duration::from_secs(1)).unwrap().unwrap();
    assert_eq!(first.index, 0);
    // The next frame is due 30 ms later: a 1 ms wait is a timeout, then it comes.
    match timed.next_frame(Duration::from_millis(1)) {
        Err(SourceError::Timeout { .. }) => {}
        other => panic!("expected a timeout, got {other:?}"),
    }
    let second = timed.next_frame(Duration::from_secs(1)).unwrap().unwrap();
    assert_eq!(second.index, 1);
    assert!(timed.next_frame(Duration::from_secs(1)).unwrap().is_some());
    assert!(timed.next_frame(Duration::from_secs(1)).unwrap().is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------------
// Bad bags, written message by message.

const W: u32 = 4;
const H: u32 = 3;

struct Img {
    topic: &'static str,
    stamp: f64,
    frame_id: &'static str,
    encoding: &'static str,
    size: (u32, u32),
}

fn color(stamp: f64) -> Img {
    Img {
        topic: "/camera/color/image_raw",
        stamp,
        frame_id: "camera_color_optical_frame",
        encoding: "rgb8",
        size: (W, H),
    }
}

fn depth(stamp: f64) -> Img {
    Img {
        topic: "/camera/aligned_depth_to_color/image_raw",
        stamp,
        frame_id: "camera_color_optical_frame",
        encoding: "16UC1",
        size: (W, H),
    }
}

fn image_payload(img: &Img) -> Vec<u8> {
    let bpp = match img.encoding {
        "rgb8" | "bgr8" => 3,
        "16UC1" => 2,
        _ => 2,
    };
    let data = vec![7u8; (img.size.0 * img.size.1) as usize * bpp];
    Image {
        header: Header {
            stamp: img.stamp,
            frame_id: img.frame_id.into(),
        },
        height: img.size.1,
        width: img.size.0,
        encoding: img.encoding.into(),
        is_bigendian: false,
        step: img.size.0 * bpp as u32,
        data: &data,
    }
    .encode()
}

fn write_info(w: &mut BagWriter, model: &str, d: Vec<f64>) {
    let camera = evade_camera::CameraInfo {
        width: W,
        height: H,
        ..scenario::default_camera(true)
    };
    let mut info = evade_bag::convert::msg_from_camera(
        &camera,
        Header {
            stamp: 0.0,
            frame_id: "camera_color_optical_frame".into(),
        },
    );
    info.distortion_model = model.into();
    info.d = d;
    w.write_cdr(
        "/camera/color/camera_info",
        CAMERA_INFO_TYPE,
        0.0,
        &info.encode(),
    )
    .unwrap();
}

fn write_tf(w: &mut BagWriter) {
    let tf = [TransformStamped {
        header: Header {
            stamp: 0.0,
            frame_id: "base".into(),
        },
        child_frame_id: "camera_color_optical_frame".into(),
        translation: [0.0, 1.7, 0.1],
        rotation: [0.0, 0.0, 0.0, 1.0],
    }];
    w.write_cdr("/tf_static", TF_TYPE, 0.0, &msgs::encode_tf_message(&tf))
        .unwrap();
}

/// A bag of the given images (plus camera info and tf unless told otherwise).
fn bag(dir: &Path, name: &str, images: &[Img], info: bool, tf: bool) -> PathBuf {
    bag_with(dir, name, images, info, tf, ChunkCompression::None)
}

fn bag_with(
    dir: &Path,
    name: &str,
    images: &[Img],
    info: bool,
    tf: bool,
    compression: ChunkCompression,
) -> PathBuf {
    let path = dir.join(format!("{name}.mcap"));
    let mut w = BagWriter::create_with(&path, compression).unwrap();
    if info {
        write_info(&mut w, "plumb_bob", vec![0.0; 5]);
    }
    if tf {
        write_tf(&mut w);
    }
    for img in images {
        w.write_cdr(img.topic, IMAGE_TYPE, img.stamp, &image_payload(img))
            .unwrap();
    }
    w.finish().unwrap();
    path
}

fn open_err(path: &Path) -> String {
    let e = Bag::open(path, &BagOptions::default()).expect_err("a bad bag must not open");
    e.to_string()
}

#[test]
fn a_good_small_bag_opens() {
    let dir = temp_dir("good");
    let p = bag(
        &dir,
        "ok",
        &[color(1.0), depth(1.001), color(2.0), depth(2.0)],
        true,
        true,
    );
    let b = Bag::open(&p, &BagOptions::default()).unwrap();
    assert_eq!(b.frames().len(), 2);
    let f = b.frame(1).unwrap();
    assert_eq!(f.frame.color.data, vec![7; 36]);
    assert_eq!(f.frame.depth.data, vec![0x0707; 12]);
    assert!((f.frame.camera.base_from_camera.translation.y - 1.7).abs() < 1e-12);
    let _ = std::fs::remove_dir_all(&dir);
}

/// zstd chunks (`ros2 bag record -s mcap`'s default) read back to the same frames.
#[test]
fn zstd_compressed_chunks_read_back() {
    let dir = temp_dir("zstd");
    let images = [color(1.0), depth(1.001), color(2.0), depth(2.0)];
    let plain = bag(&dir, "plain", &images, true, true);
    let packed = bag_with(&dir, "zstd", &images, true, true, ChunkCompression::Zstd);
    let raw = std::fs::read(&packed).unwrap();
    assert!(
        raw.windows(4).any(|w| w == b"zstd"),
        "the chunks are zstd-compressed"
    );
    let (a, b) = (
        Bag::open(&plain, &BagOptions::default()).unwrap(),
        Bag::open(&packed, &BagOptions::default()).unwrap(),
    );
    assert_eq!(b.frames().len(), 2);
    for i in 0..2 {
        assert_eq!(a.frame(i).unwrap(), b.frame(i).unwrap());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn truncated_file() {
    let dir = temp_dir("truncated");
    let p = bag(
        &dir,
        "full",
        &[color(1.0), depth(1.0), color(2.0), depth(2.0)],
        true,
        true,
    );
    let bytes = std::fs::read(&p).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let e = open_err(&cut);
    assert!(e.contains("cut.mcap") && e.contains("truncated"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wrong_image_encoding() {
    let dir = temp_dir("encoding");
    let mut c = color(2.0);
    c.encoding = "yuv422";
    let p = bag(
        &dir,
        "enc",
        &[color(1.0), depth(1.0), c, depth(2.0)],
        true,
        true,
    );
    let e = open_err(&p);
    assert!(
        e.contains("topic /camera/color/image_raw message 1") && e.contains("yuv422"),
        "{e}"
    );
    // A message encoding that is not CDR.
    let path = dir.join("json.mcap");
    let mut w = BagWriter::create(&path).unwrap();
    w.write_json(
        "/camera/color/image_raw",
        "x",
        "{}",
        1.0,
        &serde_json::json!({}),
    )
    .unwrap();
    w.finish().unwrap();
    let e = open_err(&path);
    assert!(
        e.contains("message 0") && e.contains("encoding `json`"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unregistered_depth() {
    let dir = temp_dir("unregistered");
    let mut d = depth(1.0);
    d.topic = "/camera/depth/image_rect_raw";
    d.frame_id = "camera_depth_optical_frame";
    d.size = (6, 5);
    let p = bag(&dir, "raw", &[color(1.0), d], true, true);
    let e = open_err(&p);
    assert!(
        e.contains("topic /camera/depth/image_rect_raw message 0") && e.contains("not registered"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_topics() {
    let dir = temp_dir("missing");
    let p = bag(&dir, "nodepth", &[color(1.0)], true, true);
    let e = open_err(&p);
    assert!(
        e.contains("no depth images")
            && e.contains("/camera/aligned_depth_to_color/image_raw")
            && e.contains("--depth-topic"),
        "{e}"
    );
    let p = bag(&dir, "noinfo", &[color(1.0), depth(1.0)], false, true);
    let e = open_err(&p);
    assert!(
        e.contains("no camera info") && e.contains("/camera/color/camera_info"),
        "{e}"
    );
    // No transform to the camera: an error unless a configured pose is given.
    let p = bag(&dir, "notf", &[color(1.0), depth(1.0)], true, false);
    let e = open_err(&p);
    assert!(
        e.contains("camera pose") && e.contains("camera_color_optical_frame"),
        "{e}"
    );
    let pose = scenario::default_base_from_camera();
    let opts = BagOptions {
        camera_to_base: Some(pose),
        ..BagOptions::default()
    };
    let b = Bag::open(&p, &opts).unwrap();
    assert_eq!(b.frame(0).unwrap().frame.camera.base_from_camera, pose);
    // An explicitly named topic that is not there.
    let opts = BagOptions {
        topics: evade_bag::TopicSelection {
            color: Some("/cam/rgb".into()),
            ..Default::default()
        },
        ..BagOptions::default()
    };
    let e = Bag::open(&p, &opts).unwrap_err().to_string();
    assert!(
        e.contains("/cam/rgb not in the bag") && e.contains("/camera/color/image_raw"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stamps_out_of_order() {
    let dir = temp_dir("order");
    let p = bag(
        &dir,
        "order",
        &[
            color(1.0),
            depth(1.0),
            color(3.0),
            depth(3.0),
            color(2.0),
            depth(2.0),
        ],
        true,
        true,
    );
    let e = open_err(&p);
    assert!(
        e.contains("message 2") && e.contains("out of order") && e.contains("/camera/"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cdr_payload_cut_short() {
    let dir = temp_dir("cut");
    let path = dir.join("cut.mcap");
    let mut w = BagWriter::create(&path).unwrap();
    write_info(&mut w, "plumb_bob", vec![0.0; 5]);
    write_tf(&mut w);
    for img in [color(1.0), depth(1.0)] {
        w.write_cdr(img.topic, IMAGE_TYPE, 1.0, &image_payload(&img))
            .unwrap();
    }
    let full = image_payload(&depth(2.0));
    w.write_cdr(
        "/camera/aligned_depth_to_color/image_raw",
        IMAGE_TYPE,
        2.0,
        &full[..full.len() - 5],
    )
    .unwrap();
    w.finish().unwrap();
    let e = open_err(&path);
    assert!(
        e.contains("topic /camera/aligned_depth_to_color/image_raw message 1")
            && e.contains("cut short"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn other_distortion_models_are_refused() {
    let dir = temp_dir("model");
    let path = dir.join("m.mcap");
    let mut w = BagWriter::create(&path).unwrap();
    write_info(&mut w, "equidistant", vec![0.1, 0.01, 0.0, 0.0]);
    write_tf(&mut w);
    for img in [color(1.0), depth(1.0)] {
        w.write_cdr(img.topic, IMAGE_TYPE, 1.0, &image_payload(&img))
            .unwrap();
    }
    w.finish().unwrap();
    let e = open_err(&path);
    assert!(
        e.contains("topic /camera/color/camera_info message 0") && e.contains("equidistant"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unfinished_writer_leaves_nothing() {
    let dir = temp_dir("unfinished");
    let path = dir.join("x.mcap");
    {
        let mut w = BagWriter::create(&path).unwrap();
        write_tf(&mut w);
    }
    assert!(!path.exists());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    let _ = std::fs::remove_dir_all(&dir);
}
