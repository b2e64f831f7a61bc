//! A scene file's `[[script]]` section through the commands that read it: `evade demo --scene`
//! runs it through the live loop; a bad entry is refused before anything starts, naming the
//! file, the entry and the field; `evade bench live --scene` refuses a scene without a script.

use std::path::PathBuf;
use std::process::Command;

fn evade() -> Command {
    Command::new(env!("CARGO_BIN_EXE_evade"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-script-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Validation 1 as a scene file, with `script` appended.
fn scene_file(dir: &std::path::Path, name: &str, script: &str) -> PathBuf {
    let text = evade_camera::scenario::validation_1().to_toml() + script;
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// A box that appears after a second on the table's far corner, away from the arm's path.
const BOX_AWAY: &str = r#"
[[script]]
name = "parcel"
shape = "box"
size = [0.08, 0.08, 0.10]
position = [0.40, 0.62, 0.04]
appear_s = 1.0
"#;

/// `evade demo --no-cnn --scene SCENE --out DIR/report`.
fn demo_scene(dir: &std::path::Path, scene: &std::path::Path) -> std::process::Output {
    evade()
        .args(["demo", "--no-cnn", "--scene"])
        .arg(scene)
        .arg("--out")
        .arg(dir.join("report"))
        .output()
        .unwrap()
}

#[test]
fn demo_runs_a_scene_files_script_through_the_live_loop() {
    let dir = temp("demo");
    let scene = scene_file(&dir, "parcel.toml", BOX_AWAY);
    let out = demo_scene(&dir, &scene);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.join("report/summary.json")).expect("summary.json"),
    )
    .unwrap();
    let scenes = summary["scenes"].as_array().unwrap();
    // Only the file's scene (no --scenes given with --scene).
    assert_eq!(scenes.len(), 1, "{summary}");
    assert_eq!(scenes[0]["name"], "parcel", "{summary}");
    assert_eq!(scenes[0]["collisions"], 0, "{summary}");
    // Through the live loop: its latency lines are printed for the scene.
    assert!(
        stdout.contains("parcel: live loop latency per frame"),
        "{stdout}\n{stderr}"
    );
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_script_entry_is_refused_naming_the_file_the_entry_and_the_field() {
    let dir = temp("bad");
    let scene = scene_file(
        &dir,
        "bad.toml",
        &BOX_AWAY.replace("size = [0.08, 0.08, 0.10]", "size = [0.08, -0.08, 0.10]"),
    );
    let out = demo_scene(&dir, &scene);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    for want in [
        scene.display().to_string().as_str(),
        "script[0] (`parcel`).size",
        "-0.08",
    ] {
        assert!(stderr.contains(want), "`{want}` not in: {stderr}");
    }
    assert!(
        !dir.join("report").exists(),
        "nothing is written for a bad scene"
    );

    let plain = scene_file(&dir, "plain.toml", "");
    let out = evade()
        .args(["bench", "live", "--no-cnn", "--scene"])
        .arg(&plain)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("no [[script]]"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}
