//! The rerun recording end to end (cargo feature `rerun`): `evade demo --record DIR` writes
//! `DIR/sceneN.rrd` beside each bag, and reading them back with rerun's own decoder
//! (`re_log_encoding`, the one the viewer uses) finds every entity evade logs, with plausible
//! counts. The viewer of PyPI `rerun-sdk` (the README's) checks them too (`rerun rrd verify`):
//! without `rerun` on PATH that part prints one line and is skipped, unless
//! `EVADE_REQUIRE_EXTERNAL=1`. Bad viewer flags fail before anything starts.
//!
//! Run with `cargo test -p evade --features rerun --test rerun_cli`.
#![cfg(feature = "rerun")]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use re_log_encoding::DecoderApp;
use re_sdk::external::arrow::array::Array;
use re_sdk::log::{Chunk, LogMsg};
use re_sdk_types::components::Text;

fn evade() -> Command {
    Command::new(env!("CARGO_BIN_EXE_evade"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-rerun-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// One entity of a recording: per component (`Archetype:field`), the rows that carry it and
/// the instances in all of them; and the texts of its `TextLog`s.
#[derive(Debug, Default)]
struct Entity {
    components: BTreeMap<String, (usize, usize)>,
    texts: Vec<String>,
}

impl Entity {
    fn rows(&self, component: &str) -> usize {
        self.components.get(component).map_or(0, |c| c.0)
    }
    fn instances(&self, component: &str) -> usize {
        self.components.get(component).map_or(0, |c| c.1)
    }
}

/// Every entity of an `.rrd` file, decoded by rerun's decoder.
fn read_rrd(path: &Path) -> BTreeMap<String, Entity> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let decoder = DecoderApp::decode_eager(std::io::BufReader::new(file))
        .unwrap_or_else(|e| panic!("{}: not an rrd file: {e}", path.display()));
    let mut entities: BTreeMap<String, Entity> = BTreeMap::new();
    let mut messages = 0;
    for msg in decoder {
        let msg = msg.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        messages += 1;
        let LogMsg::ArrowMsg(_, arrow) = msg else {
            continue;
        };
        let chunk = Chunk::from_arrow_msg(&arrow).expect("a chunk");
        let entity = entities.entry(chunk.entity_path().to_string()).or_default();
        for desc in chunk.component_descriptors() {
            let Some(array) = chunk.components().get_array(desc.component) else {
                continue;
            };
            let rows = (0..array.len()).filter(|&i| !array.is_null(i)).count();
            let offsets = array.value_offsets();
            let instances = (offsets[offsets.len() - 1] - offsets[0]) as usize;
            let c = entity
                .components
                .entry(desc.component.to_string())
                .or_default();
            c.0 += rows;
            c.1 += instances;
            if desc.component.as_str() == "TextLog:text" {
                for row in chunk.iter_component::<Text>(desc.component) {
                    entity
                        .texts
                        .extend(row.iter().map(|t| t.as_str().to_string()));
                }
            }
        }
    }
    assert!(messages > 0, "{}: no messages", path.display());
    entities
}

fn entity<'a>(entities: &'a BTreeMap<String, Entity>, path: &str) -> &'a Entity {
    entities.get(path).unwrap_or_else(|| {
        panic!(
            "no entity {path}; the recording has {:?}",
            entities.keys().collect::<Vec<_>>()
        )
    })
}

/// `rerun rrd verify`: the pip viewer loads every archetype of the file.
fn viewer_verifies(path: &Path) {
    let version = Command::new("rerun")
        .arg("--version")
        .output()
        .ok()
        .filter(|o| o.status.success());
    let Some(version) = version else {
        let msg = "no `rerun` on PATH (pip install rerun-sdk==0.36.3)";
        assert!(
            std::env::var("EVADE_REQUIRE_EXTERNAL").as_deref() != Ok("1"),
            "EVADE_REQUIRE_EXTERNAL=1: {msg}"
        );
        println!("skipping the viewer's check of {}: {msg}", path.display());
        return;
    };
    let version = String::from_utf8_lossy(&version.stdout);
    assert!(version.contains("0.36.3"), "the viewer is {version}");
    let out = Command::new("rerun")
        .args(["rrd", "verify"])
        .arg(path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rerun rrd verify {}: {}{}",
        path.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Scene 3 (both cylinders and an unknown object, one frame) and scene 5 (the live loop: an
/// object crosses the path, the arm stops and replans) recorded as rerun recordings.
#[test]
fn demo_records_a_rerun_recording_per_scene() {
    let dir = temp("demo");
    let rec = dir.join("rec");
    let out = evade()
        .args(["demo", "--no-cnn", "--scenes", "scene3,scene5", "--out"])
        .arg(dir.join("report"))
        .arg("--record")
        .arg(&rec)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Scene 5 may end in a safe stop; the recording is there either way.
    assert!(out.status.code().is_some(), "{stderr}");
    let mut names: Vec<String> = std::fs::read_dir(&rec)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["scene3.mcap", "scene3.rrd", "scene5.mcap", "scene5.rrd"],
        "no temporaries left, a bag and a recording per scene\n{stderr}"
    );

    // Scene 3: its one frame, what perception made of it, the path.
    let s3 = read_rrd(&rec.join("scene3.rrd"));
    assert_eq!(
        entity(&s3, "/world/camera").rows("Transform3D:translation"),
        1
    );
    let pinhole = entity(&s3, "/world/camera/image");
    assert_eq!(pinhole.rows("Pinhole:image_from_camera"), 1);
    assert_eq!(pinhole.rows("Pinhole:resolution"), 1);
    assert_eq!(
        entity(&s3, "/world/camera/image/rgb").rows("Image:buffer"),
        1
    );
    assert_eq!(
        entity(&s3, "/world/camera/image/depth").rows("DepthImage:buffer"),
        1
    );
    let cloud = entity(&s3, "/world/cloud").instances("Points3D:positions");
    assert!(cloud > 1000, "{cloud} points");
    let cylinders = entity(&s3, "/world/obstacles/cylinders");
    assert_eq!(
        cylinders.instances("Cylinders3D:lengths"),
        2,
        "obj1 and obj2"
    );
    assert_eq!(cylinders.instances("Cylinders3D:labels"), 2);
    let seen = entity(&s3, "/world/obstacles/voxels/seen").instances("Boxes3D:half_sizes");
    let unseen = entity(&s3, "/world/obstacles/voxels/unseen").instances("Boxes3D:half_sizes");
    assert!(
        seen > 0 && unseen > 0,
        "the unknown object's visible cells and its shadow: {seen} seen, {unseen} unseen"
    );
    let robot = entity(&s3, "/world/robot").instances("Ellipsoids3D:half_sizes");
    assert!(robot >= 20, "{robot} spheres");
    assert_eq!(
        entity(&s3, "/world/tcp/planned/0").instances("LineStrips3D:strips"),
        1
    );
    let planned = entity(&s3, "/joints/planned/0/shoulder_pan_joint").rows("Scalars:scalars");
    assert!(planned > 10, "{planned} planned samples");
    let events = &entity(&s3, "/events").texts;
    assert_eq!(events.len(), 2, "{events:?}");
    assert!(events[0].starts_with("plan: "), "{events:?}");
    assert!(
        events[1].starts_with("goal reached") || events[1].starts_with("failed"),
        "{events:?}"
    );

    // Scene 5: the live loop's frames, the arm moving, its events with their reasons.
    let s5 = read_rrd(&rec.join("scene5.rrd"));
    let frames = entity(&s5, "/world/camera/image/rgb").rows("Image:buffer");
    assert!(frames >= 5, "{frames} frames");
    assert_eq!(
        entity(&s5, "/world/camera/image/depth").rows("DepthImage:buffer"),
        frames
    );
    assert_eq!(
        entity(&s5, "/world/robot").rows("Ellipsoids3D:half_sizes"),
        frames,
        "the arm at every frame's joints"
    );
    let worlds = entity(&s5, "/world/obstacles/voxels/unseen").rows("Boxes3D:half_sizes");
    assert!(
        worlds >= frames,
        "the world model after every frame: {worlds}"
    );
    let actual = entity(&s5, "/joints/actual/elbow_joint").rows("Scalars:scalars");
    assert!(actual > 20, "{actual} RTDE samples logged");
    assert!(entity(&s5, "/world/tcp/actual").rows("LineStrips3D:strips") >= 1);
    let events = &entity(&s5, "/events").texts;
    assert!(
        events.first().is_some_and(|e| e.starts_with("plan: ")),
        "{events:?}"
    );
    assert!(
        events.iter().any(|e| e.starts_with("goal reached")
            || e.starts_with("gave up")
            || e.starts_with("failed")),
        "{events:?}"
    );
    if let Some(stop) = events.iter().find(|e| e.starts_with("stop: ")) {
        assert!(stop.contains("frame "), "a stop names its frame: {stop}");
    }
    viewer_verifies(&rec.join("scene3.rrd"));
    viewer_verifies(&rec.join("scene5.rrd"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--spawn` without the viewer, a non-loopback `--connect`, and both at once fail before
/// the run starts, each saying what is wrong.
#[test]
fn bad_viewer_flags_fail_before_the_run() {
    let empty = temp("path");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--spawn"], "no `rerun` viewer on PATH"),
        (vec!["--connect", "192.0.2.7:9876"], "loopback"),
        (vec!["--connect", "127.0.0.1"], "HOST:PORT"),
        (vec!["--spawn", "--connect", "127.0.0.1:9876"], "give one"),
    ];
    for (args, want) in cases {
        for command in ["run", "demo"] {
            let mut c = evade();
            c.arg(command);
            if command == "run" {
                c.args(["--robot", "sim"]);
            }
            let o = c.args(&args).env("PATH", &empty).output().unwrap();
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{command} {args:?} succeeded");
            assert!(stderr.contains(want), "{command} {args:?}: {stderr}");
        }
    }
    let _ = std::fs::remove_dir_all(&empty);
}
