//! The known objects are configuration in the live system too: `evade run` reads
//! `[[perception.known]]` from its TOML and `evade demo` a perception configuration
//! (`--config`, as `evade perceive --config`), and the colour recogniser uses what they say.
//! The seed's cell holds the orange obj1 and the red obj2; a configuration that paints obj1
//! blue must leave the orange cylinder unknown (still an obstacle), and a wrong entry is
//! refused before anything starts, naming it. The goal is a short base rotation from the
//! start: the seed's goal lies so near the cylinders that an unknown one's shadow (hidden
//! space behind it) covers it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn evade() -> Command {
    Command::new(env!("CARGO_BIN_EXE_evade"))
}

/// The seed cell's start, the base turned by 0.1 rad.
const NEAR_GOAL: [f64; 6] = [-0.878, -1.384, 1.895, -2.082, -1.571, 0.592];

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-known-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The default run configuration on the seed cell with the near goal, the colour recogniser,
/// and its known-object list with `edit` applied.
fn run_config(dir: &Path, name: &str, edit: impl FnOnce(&mut [toml::Value])) -> PathBuf {
    let out = evade()
        .args(["config", "--print-default"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let mut config: toml::Table = toml::from_str(&String::from_utf8(out.stdout).unwrap())
        .expect("the default configuration is TOML");
    config["cell"]
        .as_table_mut()
        .unwrap()
        .insert("scene".into(), "seed-cell".into());
    config["task"].as_table_mut().unwrap().insert(
        "goal".into(),
        toml::Value::Array(NEAR_GOAL.iter().map(|&q| q.into()).collect()),
    );
    let perception = config["perception"].as_table_mut().unwrap();
    perception.insert("recogniser".into(), "colour".into());
    let known = perception
        .get_mut("known")
        .and_then(|k| k.as_array_mut())
        .expect("the default configuration lists the known objects");
    let names: Vec<&str> = known.iter().filter_map(|k| k["name"].as_str()).collect();
    assert_eq!(names, ["obj1", "obj2"], "the seed's two objects by default");
    edit(known);
    let path = dir.join(name);
    std::fs::write(&path, toml::to_string(&config).unwrap()).unwrap();
    path
}

/// obj1 painted blue (hue 200–250°) and renamed.
fn blue_obj1(known: &mut [toml::Value]) {
    let obj1 = known[0].as_table_mut().unwrap();
    obj1.insert("name".into(), "blue tin".into());
    let colour: toml::Value = toml::from_str::<toml::Table>(
        "c = [{ hue = [200.0, 250.0], saturation = [0.5, 1.0], value = [30.0, 255.0] }]",
    )
    .unwrap()["c"]
        .clone();
    obj1.insert("colour".into(), colour);
}

fn dry_run(config: &Path) -> Output {
    evade()
        .args(["run", "--robot", "sim", "--dry-run", "--config"])
        .arg(config)
        .output()
        .unwrap()
}

fn labels(summary: &Value) -> Vec<String> {
    let mut l: Vec<String> = summary["obstacles"]["obstacles"]
        .as_array()
        .unwrap_or_else(|| panic!("no obstacle list: {summary}"))
        .iter()
        .map(|o| o["label"].as_str().unwrap_or("?").to_string())
        .collect();
    l.sort();
    l
}

fn last_json(out: &Output) -> Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout.lines().last().expect("a JSON line");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"))
}

#[test]
fn run_uses_the_configured_known_objects() {
    let dir = temp("run");
    let seed = last_json(&dry_run(&run_config(&dir, "seed.toml", |_| {})));
    assert_eq!(seed["obstacles_known"], 2, "{seed}");
    let seed_labels = labels(&seed);
    assert!(
        seed_labels.contains(&"obj1".to_string()) && seed_labels.contains(&"obj2".to_string()),
        "{seed_labels:?}"
    );

    let blue = last_json(&dry_run(&run_config(&dir, "blue.toml", blue_obj1)));
    assert_eq!(blue["obstacles_known"], 1, "{blue}");
    let blue_labels = labels(&blue);
    assert!(
        !blue_labels.contains(&"obj1".to_string()) && blue_labels.contains(&"obj2".to_string()),
        "the orange cylinder is no blue obj1: {blue_labels:?}"
    );
    assert!(
        blue["obstacles_unknown"].as_u64().unwrap() >= 1,
        "but still an obstacle: {blue}"
    );

    // A wrong entry is refused, naming the section, the entry and the field.
    let bad = run_config(&dir, "bad.toml", |known| {
        known[1]
            .as_table_mut()
            .unwrap()
            .insert("class_id".into(), toml::Value::Integer(1));
    });
    let out = dry_run(&bad);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("[perception]") && stderr.contains("known[1] (`obj2`).class_id"),
        "{stderr}"
    );
    let check = evade()
        .args(["config", "--check"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!check.status.success());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn demo_uses_the_configured_known_objects() {
    let dir = temp("demo");
    let config = dir.join("perception.toml");
    std::fs::write(
        &config,
        r#"
[[known]]
name = "blue tin"
class_id = 1
shape = "cylinder"
radius = 0.08
height = 0.20
colour = [{ hue = [200.0, 250.0], saturation = [0.5, 1.0], value = [30.0, 255.0] }]

[[known]]
name = "obj2"
class_id = 2
shape = "cylinder"
radius = 0.04
height = 0.08
colour = [{ hue = [345.0, 45.0], saturation = [0.7, 1.0], value = [25.0, 255.0] }]
"#,
    )
    .unwrap();
    // The seed cell with the near goal, as a demo scene file.
    let cell = dir.join("cell.toml");
    let out = evade()
        .args(["scene", "seed-cell", "--out"])
        .arg(&cell)
        .output()
        .unwrap();
    assert!(out.status.success());
    let mut scene: toml::Table = toml::from_str(&std::fs::read_to_string(&cell).unwrap()).unwrap();
    scene.insert(
        "goal".into(),
        toml::Value::Array(NEAR_GOAL.iter().map(|&q| q.into()).collect()),
    );
    std::fs::write(&cell, toml::to_string(&scene).unwrap()).unwrap();
    let demo = |config: Option<&Path>, out_dir: &Path| -> Value {
        let mut cmd = evade();
        cmd.args(["demo", "--no-cnn", "--scene"]).arg(&cell);
        if let Some(c) = config {
            cmd.arg("--config").arg(c);
        }
        let out = cmd.arg("--out").arg(out_dir).output().unwrap();
        assert!(
            out.status.success(),
            "{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let summary: Value =
            serde_json::from_slice(&std::fs::read(out_dir.join("summary.json")).unwrap()).unwrap();
        let scene = summary["scenes"][0].clone();
        assert_eq!(scene["name"], "cell", "{summary}");
        assert_eq!(scene["collisions"], 0, "{scene}");
        assert_eq!(scene["executed"], true, "{scene}");
        scene
    };
    let seed = demo(None, &dir.join("seed"));
    assert_eq!(seed["obstacles_known"], 2, "the seed's two objects: {seed}");
    let blue = demo(Some(&config), &dir.join("blue"));
    assert_eq!(blue["obstacles_known"], 1, "only obj2 is known: {blue}");
    assert!(blue["obstacles_unknown"].as_u64().unwrap() >= 1, "{blue}");

    // A wrong configuration is refused before any scene runs.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "[[known]]\nname = \"x\"\nclass_id = 1\nshape = \"box\"\n",
    )
    .unwrap();
    let out = evade()
        .args(["demo", "--no-cnn", "--scene"])
        .arg(&cell)
        .arg("--config")
        .arg(&bad)
        .arg("--out")
        .arg(dir.join("never"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("--config") && stderr.contains("known[0]") && stderr.contains("box"),
        "{stderr}"
    );
    assert!(!dir.join("never").join("summary.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}
