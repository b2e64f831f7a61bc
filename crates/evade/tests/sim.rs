//! `evade sim render` and `evade sim dataset` end to end: the frame directories they write
//! read back, the contact sheet exists, a dataset resumes without re-rendering, bad input exits 2.

use std::path::PathBuf;
use std::process::Command;

fn evade() -> Command {
    Command::new(env!("CARGO_BIN_EXE_evade"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-sim-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn render_writes_a_readable_frame_and_a_contact_sheet() {
    let dir = temp("render");
    let out = dir.join("frame");
    let sheet = dir.join("sheet.png");
    let status = evade()
        .args([
            "sim",
            "render",
            "validation-3",
            "--half",
            "--no-noise",
            "--out",
        ])
        .arg(&out)
        .arg("--contact-sheet")
        .arg(&sheet)
        .args(["--joints", "2.6,-2.1,-1.6,-1.0,1.5708,0"])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&status.stdout).unwrap();
    assert_eq!(summary["width"], 960);
    let frame = evade_camera::read_frame(&out).unwrap();
    assert_eq!((frame.camera.width, frame.camera.height), (960, 540));
    assert!(frame.labels.is_some());
    assert!(out.join("truth.json").is_file());
    assert!(sheet.is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dataset_is_resumable() {
    let dir = temp("dataset");
    let run = || {
        let o = evade()
            .args([
                "sim", "dataset", "--count", "2", "--seed", "5", "--half", "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let first = run();
    assert_eq!(first["written"], 2);
    let before = std::fs::read(dir.join("frame_000000/color.png")).unwrap();
    std::fs::remove_dir_all(dir.join("frame_000000")).unwrap();
    let second = run();
    assert_eq!(
        (second["written"].clone(), second["kept"].clone()),
        (1.into(), 1.into())
    );
    // Re-rendered frames are identical to the first run's (seeded).
    assert_eq!(
        std::fs::read(dir.join("frame_000000/color.png")).unwrap(),
        before
    );
    evade_camera::read_frame(&dir.join("frame_000000")).unwrap();
    // Training sets are domain-randomised by default, and dataset.json says how.
    let described: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("dataset.json")).unwrap()).unwrap();
    assert_eq!(
        described["randomise"],
        serde_json::json!([
            "colours", "light", "material", "texture", "camera", "depth", "clutter"
        ])
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--randomise none` renders the unrandomised frames (those of `evade_camera`'s generator
/// without randomisation), a list turns on the switches it names, and the known objects'
/// colour ranges come from `--config`.
#[test]
fn dataset_randomisation_switches() {
    let dir = temp("randomise");
    let render = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let o = evade()
            .args([
                "sim", "dataset", "--count", "1", "--seed", "5", "--half", "--out",
            ])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        evade_camera::read_frame(&out.join("frame_000000")).unwrap()
    };
    let plain = render("plain", &["--randomise", "none"]);
    let (expected, _) = evade_camera::dataset::render_frame(
        &evade_camera::dataset::DatasetParams {
            count: 1,
            seed: 5,
            scenes: evade_camera::scenario::RandomSceneParams {
                half: true,
                ..Default::default()
            },
        },
        0,
    );
    assert_eq!(plain.color.data, expected.color.data);
    assert_eq!(plain.depth.data, expected.depth.data);
    let lit = render("lit", &["--randomise", "light,texture"]);
    assert_ne!(lit.color.data, plain.color.data);
    assert_eq!(lit.depth.data, plain.depth.data);
    assert_eq!(lit.labels, plain.labels);
    let config = dir.join("perception.toml");
    std::fs::write(
        &config,
        "[[known]]\nname = \"x\"\nclass_id = 2\nshape = \"cone\"\n",
    )
    .unwrap();
    for (extra, want) in [
        (vec!["--randomise", "light,fog"], "`fog`"),
        (vec!["--config", config.to_str().unwrap()], "shape `cone`"),
    ] {
        let o = evade()
            .args(["sim", "dataset", "--count", "1", "--out"])
            .arg(dir.join("bad"))
            .args(&extra)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_exits_2_with_a_message() {
    let out = temp("bad");
    for args in [
        vec!["sim", "render", "no-such-scene"],
        vec!["sim", "render", "seed-cell", "--joints", "1,2,3"],
    ] {
        let o = evade().args(&args).arg("--out").arg(&out).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("error:"));
    }
}
