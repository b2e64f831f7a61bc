//! `evade sim dataset --format mcap`, `evade bag info` and `evade perceive BAG` end to end: the
//! bag of a simulated sequence perceives exactly like the frame directories of the same seed;
//! bad choices of frame exit 2 with a message.

use std::path::PathBuf;
use std::process::Command;

fn evade() -> Command {
    Command::new(env!("CARGO_BIN_EXE_evade"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-bagcli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(cmd: &mut Command) -> std::process::Output {
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn a_simulated_bag_perceives_like_its_frame_directories() {
    let dir = temp("sim");
    let bag = dir.join("sim.mcap");
    let dirs = dir.join("dirs");
    let common = ["sim", "dataset", "--count", "2", "--seed", "3", "--half"];
    ok(evade()
        .args(common)
        .args(["--format", "mcap", "--out"])
        .arg(&bag));
    ok(evade().args(common).arg("--out").arg(&dirs));

    let info = ok(evade().args(["bag", "info", "--json"]).arg(&bag));
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let topic = |name: &str| {
        info["topics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["topic"] == name)
            .unwrap_or_else(|| panic!("{name} missing: {info}"))
            .clone()
    };
    assert_eq!(topic("/camera/color/image_raw")["count"], 2);
    assert_eq!(
        topic("/camera/color/image_raw")["message_type"],
        "sensor_msgs/msg/Image"
    );
    assert_eq!(topic("/joint_states")["count"], 2);
    assert_eq!(info["rgbd"]["frames"], 2);
    assert_eq!(info["rgbd"]["joints"], true);
    let table = ok(evade().args(["bag", "info"]).arg(&bag));
    let table = String::from_utf8_lossy(&table.stdout);
    assert!(
        table.contains("/camera/aligned_depth_to_color/image_raw") && table.contains("30.00"),
        "{table}"
    );

    for (i, at) in [(0, "0"), (1, "0.034")] {
        let from_bag = dir.join(format!("bag{i}.json"));
        let from_dir = dir.join(format!("dir{i}.json"));
        ok(evade()
            .arg("perceive")
            .arg(&bag)
            .args(["--at", at, "--out"])
            .arg(&from_bag));
        ok(evade()
            .arg("perceive")
            .arg(dirs.join(format!("frame_00000{i}")))
            .arg("--out")
            .arg(&from_dir));
        assert_eq!(
            std::fs::read_to_string(&from_bag).unwrap(),
            std::fs::read_to_string(&from_dir).unwrap(),
            "frame {i}"
        );
    }

    let o = evade()
        .arg("perceive")
        .arg(&bag)
        .args(["--index", "7", "--out"])
        .arg(dir.join("x.json"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no frame 7"));
    let o = evade()
        .arg("perceive")
        .arg(dirs.join("frame_000000"))
        .args(["--at", "1", "--out"])
        .arg(dir.join("x.json"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("frame directory"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `evade run --frames BAG`: a recorded bag of validation scene 2 (its two known cylinders,
/// the arm at the scene's start) is played through the live loop's source on the loop clock;
/// the dry run perceives its first frame, plans and validates. `--as-fast-as-possible` is for
/// bags only.
#[test]
fn run_plays_a_bag_through_the_loop_source() {
    use evade_bag::{BagRecorder, RecorderOptions};
    use evade_camera::{RenderOptions, TimedFrame, scenario};
    let dir = temp("run");
    let bag = dir.join("recorded.mcap");
    let scene = scenario::validation_2();
    let q = scene.start.expect("validation 2 has a start");
    let camera = scenario::default_camera(true);
    let mut rec = BagRecorder::create(&bag, RecorderOptions::default()).unwrap();
    for k in 0..2u32 {
        let (frame, _) = scenario::render_scene(
            "validation-2",
            Some(u64::from(k)),
            &scene,
            &q,
            &camera,
            &RenderOptions::kinect_v2(u64::from(k)),
        );
        rec.record_frame(&TimedFrame {
            index: u64::from(k),
            stamp: 1.7e9 + f64::from(k) / 30.0,
            joints: Some(q),
            frame,
        })
        .unwrap();
    }
    rec.finish().unwrap();

    for fast in [true, false] {
        let mut cmd = evade();
        cmd.args(["run", "--robot", "sim", "--dry-run", "--frames"])
            .arg(&bag);
        if fast {
            cmd.arg("--as-fast-as-possible");
        }
        let out = ok(&mut cmd);
        let stdout = String::from_utf8_lossy(&out.stdout);
        let line = stdout.lines().last().expect("a JSON line");
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["obstacles_known"], 2, "{v}");
        assert_eq!(v["executed"], false);
    }

    let o = evade()
        .args([
            "run",
            "--robot",
            "sim",
            "--dry-run",
            "--as-fast-as-possible",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--as-fast-as-possible is for a bag"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
