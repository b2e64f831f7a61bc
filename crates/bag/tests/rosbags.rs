//! A bag written by a third-party writer — PyPI `rosbags`, driven by `rosbags_write.py` from
//! simulated frame directories — reads back to the same perception result as the frame
//! directories (obstacle JSON equal within float noise), with the camera pose chained through
//! `/tf` and `/tf_static` and the joints from `/joint_states`.
//!
//! And the other way: a bag of [`BagRecorder`] (evade's topics as `std_msgs/msg/String`) is read
//! by rosbags' reader, every message deserialised (`rosbags_read.py`).
//!
//! Needs `python3` with `rosbags` (and its `numpy`): `python3 -m pip install rosbags`. Without
//! them the test prints one line and passes, unless `EVADE_REQUIRE_EXTERNAL=1` (then it fails).

use std::path::{Path, PathBuf};
use std::process::Command;

use evade_bag::{
    Bag, BagOptions, BagRecorder, EvadeEncoding, RecorderOptions, RunEvent, RunEventKind,
};
use evade_camera::dataset::{DatasetParams, frame_dir, generate_dataset};
use evade_camera::scenario::{RandomSceneParams, Truth};
use evade_camera::{Frame, read_frame};
use evade_kinematics::Joints;
use evade_vision::{PerceptionConfig, PreparedFrame, perceive, robot_spheres, static_boxes};

fn rosbags_available() -> bool {
    Command::new("python3")
        .args(["-c", "import rosbags, numpy"])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn obstacles(frame: &Frame, joints: &Joints) -> serde_json::Value {
    let scene = evade_camera::scenario::load_scene("seed-cell").unwrap();
    let mut prepared = PreparedFrame::new(frame, None).unwrap();
    prepared.labels = None;
    let config = PerceptionConfig {
        static_boxes: static_boxes(&scene.objects),
        ..PerceptionConfig::default()
    };
    let body = scene.robot.body().unwrap();
    let spheres = robot_spheres(&body, joints);
    let p = perceive(&prepared.view(), &spheres, &config).unwrap();
    serde_json::from_str(&p.obstacles.to_json()).unwrap()
}

/// JSON values equal, numbers within `tol`.
fn assert_close(a: &serde_json::Value, b: &serde_json::Value, tol: f64, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= tol, "{at}: {x} vs {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}: lengths differ");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                assert_close(p, q, tol, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            let kx: Vec<_> = x.keys().collect();
            let ky: Vec<_> = y.keys().collect();
            assert_eq!(kx, ky, "{at}: keys differ");
            for (k, p) in x {
                assert_close(p, &y[k], tol, &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join(name)
}

/// Whether the test can run (prints one line and says no when rosbags is missing, unless
/// `EVADE_REQUIRE_EXTERNAL=1`, then it fails).
fn require_rosbags(test: &str) -> bool {
    if rosbags_available() {
        return true;
    }
    let msg = "python3 with the PyPI package rosbags not found (python3 -m pip install rosbags)";
    if std::env::var("EVADE_REQUIRE_EXTERNAL").as_deref() == Ok("1") {
        panic!("{msg}; EVADE_REQUIRE_EXTERNAL=1 requires it");
    }
    println!("skipping the rosbags {test} test: {msg}");
    false
}

#[test]
fn rosbags_reads_every_message_of_a_recorded_bag() {
    if !require_rosbags("reader") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("evade-bag-rosbags-read-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let path = dir.join("run.mcap");
    let scene = evade_camera::scenario::validation_2();
    let q = scene.start.unwrap();
    let camera = evade_camera::scenario::default_camera(true).half();
    let (frame, _) = evade_camera::scenario::render_scene(
        "validation-2",
        None,
        &scene,
        &q,
        &camera,
        &evade_camera::RenderOptions::exact(),
    );
    let mut rec = BagRecorder::create(
        &path,
        RecorderOptions {
            evade_topics: EvadeEncoding::RosString,
            ..RecorderOptions::default()
        },
    )
    .unwrap();
    for k in 0..2u64 {
        let stamp = 100.0 + 0.1 * k as f64;
        rec.record_frame(&evade_camera::TimedFrame {
            index: k,
            stamp,
            joints: Some(q),
            frame: frame.clone(),
        })
        .unwrap();
        rec.record_obstacles(stamp, &serde_json::json!({"obstacles": []}))
            .unwrap();
    }
    rec.record_trajectory(
        100.1,
        &serde_json::json!({"t": [0.0], "q": [q], "qd": [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]}),
    )
    .unwrap();
    rec.record_event(
        100.2,
        &RunEvent {
            kind: RunEventKind::Replan,
            reason: "new obstacle".into(),
            joints: Some(q),
            frame: None,
        },
    )
    .unwrap();
    rec.finish().unwrap();
    let run = Command::new("python3")
        .arg(script("rosbags_read.py"))
        .arg(&path)
        .output()
        .expect("run python3");
    assert!(
        run.status.success(),
        "rosbags_read.py failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(v["/camera/color/image_raw"]["count"], 2);
    assert_eq!(
        v["/camera/color/image_raw"]["first"],
        serde_json::json!(["rgb8", 480, 270, 480 * 270 * 3])
    );
    assert_eq!(
        v["/camera/aligned_depth_to_color/image_raw"]["first"],
        serde_json::json!(["16UC1", 480, 270, 480 * 270 * 2])
    );
    assert_eq!(v["/camera/color/camera_info"]["first"][0], "plumb_bob");
    assert_eq!(
        v["/tf_static"]["first"],
        serde_json::json!(["camera_color_optical_frame"])
    );
    assert_eq!(v["/joint_states"]["first"][0], "shoulder_pan_joint");
    assert_eq!(v["/evade/obstacles"]["type"], "std_msgs/msg/String");
    assert_eq!(v["/evade/events"]["first"]["kind"], "replan");
    assert_eq!(v["/evade/trajectory"]["count"], 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rosbags_bag_perceives_like_its_frame_directories() {
    if !require_rosbags("writer") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("evade-bag-rosbags-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let frames = dir.join("frames");
    let count = 3;
    let params = DatasetParams {
        count,
        seed: 19,
        scenes: RandomSceneParams {
            half: true,
            ..RandomSceneParams::default()
        },
    };
    generate_dataset(&frames, &params, &|| {}).unwrap();
    let out = dir.join("bag");
    let run = Command::new("python3")
        .arg(script("rosbags_write.py"))
        .arg(&frames)
        .arg(&out)
        .output()
        .expect("run python3");
    assert!(
        run.status.success(),
        "rosbags_write.py failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let mcap = PathBuf::from(String::from_utf8_lossy(&run.stdout).trim());
    assert!(mcap.is_file(), "no bag at {}", mcap.display());

    let bag = Bag::open(&mcap, &BagOptions::default()).unwrap();
    assert_eq!(bag.frames().len(), count);
    assert!(bag.has_joints());
    let mut seen_obstacles = 0;
    for i in 0..count {
        let fdir = frame_dir(&frames, i);
        let want = read_frame(&fdir).unwrap();
        let truth = Truth::read(&fdir.join("truth.json")).unwrap();
        let got = bag.frame(i).unwrap();
        // The images are the same pixels (bgr8 → RGB, 16UC1 mm), the camera the same.
        assert_eq!(got.frame.color, want.color, "frame {i} colour");
        assert_eq!(got.frame.depth, want.depth, "frame {i} depth");
        let (dt, dr) = got
            .frame
            .camera
            .base_from_camera
            .distance(&want.camera.base_from_camera);
        assert!(
            dt < 1e-9 && dr < 1e-9,
            "frame {i}: camera pose off by {dt} m, {dr} rad"
        );
        let q = got.joints.expect("joints from /joint_states");
        for (a, b) in q.iter().zip(truth.joints) {
            assert!(
                (a - b).abs() < 1e-12,
                "frame {i}: joints {q:?} vs {:?}",
                truth.joints
            );
        }
        let from_bag = obstacles(&got.frame, &q);
        let from_dir = obstacles(&want, &truth.joints);
        assert_close(&from_bag, &from_dir, 1e-6, &format!("frame {i} obstacles"));
        seen_obstacles += from_dir["obstacles"].as_array().map_or(0, Vec::len);
    }
    assert!(seen_obstacles > 0, "the frames should show some obstacles");
    let _ = std::fs::remove_dir_all(&dir);
}
