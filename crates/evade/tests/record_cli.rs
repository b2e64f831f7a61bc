//! `evade run --record FILE.mcap` end to end: a live run against the simulated controller is
//! recorded; `evade bag info` lists its topics, `evade run --frames FILE.mcap` reads it back
//! with no flags, and a third-party reader (PyPI `rosbags`, `crates/bag/tests/rosbags_read.py`)
//! deserialises every message of it. Bad `--record` paths fail before anything starts.
//!
//! The rosbags part needs `python3` with `rosbags` (`python3 -m pip install rosbags`); without
//! it that part prints one line and is skipped, unless `EVADE_REQUIRE_EXTERNAL=1`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn evade() -> Command {
    Command::new(env!("CARGO_BIN_EXE_evade"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-record-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn last_json(stdout: &[u8]) -> serde_json::Value {
    let text = String::from_utf8_lossy(stdout);
    let line = text.lines().last().expect("a JSON line");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"))
}

/// A quick live run: validation scene 1 (no obstacles), the simulated camera at 10 Hz,
/// colour search instead of the CNN, a lenient stall rule for a loaded machine.
fn config(dir: &Path) -> PathBuf {
    let out = evade()
        .args(["config", "--print-default"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let mut text = String::from_utf8(out.stdout).unwrap();
    for (from, to) in [
        ("scene = \"validation-2\"", "scene = \"validation-1\""),
        ("rate_hz = 30.0", "rate_hz = 10.0"),
        ("recogniser = \"cnn\"", "recogniser = \"colour\""),
        ("stall_periods = 3.0", "stall_periods = 20.0"),
        ("cnn = true", "cnn = false"),
    ] {
        assert!(
            text.contains(from),
            "the default configuration has no `{from}`"
        );
        text = text.replacen(from, to, 1);
    }
    let path = dir.join("run.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn rosbags_available() -> bool {
    let ok = Command::new("python3")
        .args(["-c", "import rosbags, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        let msg =
            "python3 with the PyPI package rosbags not found (python3 -m pip install rosbags)";
        if std::env::var("EVADE_REQUIRE_EXTERNAL").as_deref() == Ok("1") {
            panic!("{msg}; EVADE_REQUIRE_EXTERNAL=1 requires it");
        }
        println!("skipping the rosbags reading of a recorded run: {msg}");
    }
    ok
}

#[test]
fn a_recorded_run_reads_back_with_evade_and_with_rosbags() {
    let dir = temp("run");
    let cfg = config(&dir);
    let bag = dir.join("run.mcap");
    let out = evade()
        .arg("run")
        .arg("--config")
        .arg(&cfg)
        .arg("--record")
        .arg(&bag)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("recorded "), "{stderr}");
    let summary = last_json(&out.stdout);
    let recording = &summary["recording"];
    let frames = recording["frames"].as_u64().unwrap();
    assert!(frames >= 3, "{summary}");
    assert_eq!(recording["frames"], summary["frames"]["used"], "{summary}");
    assert_eq!(recording["write_errors"], 0, "{summary}");
    assert!(bag.is_file());
    // Nothing but the bag is left in the directory (no temporary).
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");

    // The decision replay of the recording: every frame decided again, the same decisions.
    let replay = evade()
        .arg("run")
        .arg("--config")
        .arg(&cfg)
        .arg("--frames")
        .arg(&bag)
        .arg("--replay-decisions")
        .output()
        .unwrap();
    let replay_err = String::from_utf8_lossy(&replay.stderr);
    assert!(replay.status.success(), "{replay_err}");
    let replayed: serde_json::Value = serde_json::from_slice(&replay.stdout).unwrap();
    assert_eq!(replayed["frames"], frames, "{replayed}");
    assert_eq!(replayed["same_decisions"], true, "{replayed}");
    assert!(replayed["watched"].as_u64().unwrap() > 0, "{replayed}");

    // evade reads it: topics and counts, and the loop's source with no flags.
    let info = evade()
        .args(["bag", "info", "--json"])
        .arg(&bag)
        .output()
        .unwrap();
    assert!(info.status.success());
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let count = |topic: &str| {
        info["topics"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["topic"] == topic)
            .map_or(0, |t| t["count"].as_u64().unwrap())
    };
    assert_eq!(count("/camera/color/image_raw"), frames);
    assert_eq!(count("/camera/aligned_depth_to_color/image_raw"), frames);
    assert_eq!(count("/camera/color/camera_info"), frames);
    assert_eq!(count("/tf_static"), 1);
    assert!(
        count("/joint_states") > frames,
        "RTDE samples and one per frame"
    );
    assert_eq!(count("/evade/obstacles"), frames);
    assert_eq!(count("/evade/trajectory"), 1);
    assert!(count("/evade/events") >= 2, "{info}");
    assert_eq!(info["rgbd"]["frames"], frames);
    assert_eq!(info["rgbd"]["joints"], true);
    let replay = evade()
        .arg("run")
        .arg("--config")
        .arg(&cfg)
        .arg("--frames")
        .arg(&bag)
        .args(["--as-fast-as-possible", "--dry-run"])
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    assert_eq!(last_json(&replay.stdout)["executed"], false);

    // A third-party reader: every message deserialised.
    if rosbags_available() {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../bag/tests/rosbags_read.py");
        let run = Command::new("python3")
            .arg(script)
            .arg(&bag)
            .output()
            .unwrap();
        assert!(
            run.status.success(),
            "rosbags_read.py: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
        assert_eq!(v["/camera/color/image_raw"]["count"].as_u64(), Some(frames));
        assert_eq!(
            v["/camera/color/image_raw"]["type"],
            "sensor_msgs/msg/Image"
        );
        assert_eq!(
            v["/camera/color/image_raw"]["first"],
            serde_json::json!(["rgb8", 960, 540, 960 * 540 * 3])
        );
        assert_eq!(
            v["/camera/aligned_depth_to_color/image_raw"]["first"][0],
            "16UC1"
        );
        assert_eq!(
            v["/joint_states"]["count"].as_u64(),
            Some(count("/joint_states"))
        );
        assert_eq!(v["/joint_states"]["first"][0], "shoulder_pan_joint");
        assert_eq!(v["/evade/events"]["type"], "std_msgs/msg/String");
        assert_eq!(v["/evade/events"]["first"]["kind"], "plan");
        assert_eq!(
            v["/evade/obstacles"]["first"]["decision"], "idle",
            "the first frame comes before the first plan"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_record_paths_fail_before_the_run() {
    let dir = temp("bad");
    let input = dir.join("in.mcap");
    std::fs::write(&input, b"not read: the check comes first").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "--record".into(),
                dir.join("missing/run.mcap").display().to_string(),
            ],
            "does not exist",
        ),
        (
            vec!["--record".into(), dir.display().to_string()],
            "must end in .mcap",
        ),
        (
            vec!["--record".into(), dir.join("run.bag").display().to_string()],
            "must end in .mcap",
        ),
        (
            vec![
                "--frames".into(),
                input.display().to_string(),
                "--record".into(),
                dir.join(".").join("in.mcap").display().to_string(),
            ],
            "is the run's input",
        ),
        (
            vec![
                "--dry-run".into(),
                "--record".into(),
                dir.join("run.mcap").display().to_string(),
            ],
            "--dry-run sends nothing",
        ),
    ];
    for (args, want) in cases {
        let o = evade()
            .args(["run", "--robot", "sim"])
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
    }
    let mcap_dir = dir.join("dir.mcap");
    std::fs::create_dir_all(&mcap_dir).unwrap();
    let o = evade()
        .args(["run", "--robot", "sim", "--record"])
        .arg(&mcap_dir)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("is a directory"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `evade demo --record DIR`: one bag per scene, named by scene; scene 5's is the live loop's
/// recording (many frames, its events), scene 1's its one frame and path.
#[test]
fn demo_records_one_bag_per_scene() {
    let dir = temp("demo");
    let bags = dir.join("bags");
    let out = evade()
        .args(["demo", "--no-cnn", "--scenes", "scene1,scene5", "--out"])
        .arg(dir.join("report"))
        .arg("--record")
        .arg(&bags)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Scene 5 may end in a safe stop; the recording is there either way.
    assert!(out.status.code().is_some(), "{stderr}");
    let scene1 = evade_bag::Bag::open(&bags.join("scene1.mcap"), &Default::default())
        .unwrap_or_else(|e| panic!("scene1.mcap: {e}\n{stderr}"));
    assert_eq!(scene1.frames().len(), 1);
    assert!(scene1.has_joints());
    let kinds = |path: &Path| -> Vec<String> {
        evade_bag::json_messages(path, evade_bag::schema::EVENTS_TOPIC)
            .unwrap()
            .iter()
            .map(|e| e.value["kind"].as_str().unwrap_or("").to_string())
            .collect()
    };
    let k1 = kinds(&bags.join("scene1.mcap"));
    assert_eq!(k1, ["plan", "goal_reached"], "{stderr}");
    let scene5 = evade_bag::Bag::open(&bags.join("scene5.mcap"), &Default::default())
        .unwrap_or_else(|e| panic!("scene5.mcap: {e}\n{stderr}"));
    assert!(scene5.frames().len() >= 5, "{}", scene5.frames().len());
    let k5 = kinds(&bags.join("scene5.mcap"));
    assert_eq!(k5.first().map(String::as_str), Some("plan"), "{k5:?}");
    assert!(
        k5.iter()
            .any(|k| k == "goal_reached" || k == "gave_up" || k == "failed"),
        "{k5:?}"
    );
    // Two bags and nothing else of theirs (no temporaries; built with rerun, its recordings
    // lie beside them: crates/evade/tests/rerun_cli.rs).
    let names: Vec<String> = std::fs::read_dir(&bags)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.ends_with(".rrd"))
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Built without the feature `rerun`, a `.rrd` recording and the viewer flags are refused
/// before anything starts, each saying how to build evade with it.
#[cfg(not(feature = "rerun"))]
#[test]
fn rerun_flags_need_the_feature() {
    let dir = temp("no-rerun");
    let rrd = dir.join("run.rrd").display().to_string();
    let cases: Vec<Vec<&str>> = vec![
        vec!["run", "--robot", "sim", "--record", &rrd],
        vec!["run", "--robot", "sim", "--spawn"],
        vec!["run", "--robot", "sim", "--connect", "127.0.0.1:9876"],
        vec!["demo", "--spawn"],
        vec!["demo", "--connect", "127.0.0.1:9876"],
    ];
    for args in cases {
        let o = evade().args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(stderr.contains("--features rerun"), "{args:?}: {stderr}");
    }
    assert!(!dir.join("run.rrd").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
