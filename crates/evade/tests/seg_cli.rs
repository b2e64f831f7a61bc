//! `evade seg train | eval | predict` end to end on a tiny simulated dataset and a tiny
//! network: a run writes weights and a checkpoint, a fine-tuning run starts from that
//! checkpoint (adding depth to a colour-only network), eval and predict read them, bad
//! options exit 2 naming the option.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn evade() -> Command {
    Command::new(env!("CARGO_BIN_EXE_evade"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-seg-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn dataset(dir: &Path) -> PathBuf {
    let data = dir.join("data");
    let out = evade()
        .args([
            "sim", "dataset", "--count", "5", "--seed", "9", "--half", "--out",
        ])
        .arg(&data)
        .output()
        .unwrap();
    ok(&out);
    data
}

/// A tiny, fast network: width 1/16, 64×48 input, one epoch.
fn train(data: &Path, out: &Path, extra: &[&str]) -> Output {
    evade()
        .args(["seg", "train", "--data"])
        .arg(data)
        .args([
            "--epochs", "1", "--batch", "2", "--width", "0.0625", "--input", "64x48", "--quiet",
            "--out",
        ])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn train_fine_tune_eval_predict() {
    let dir = temp("cli");
    let data = dataset(&dir);
    let rgb = dir.join("rgb.safetensors");
    let out = train(&data, &rgb, &["--rgb-only", "--output-stride", "4"]);
    ok(&out);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["frames"], serde_json::json!([3, 1, 1]));
    assert!(dir.join("rgb.ckpt.safetensors").is_file());

    // Fine-tune with depth and the stride-2 refinement added, and uniform class weights.
    let rgbd = dir.join("rgbd.safetensors");
    let ckpt = dir.join("rgb.ckpt.safetensors");
    let out = train(
        &data,
        &rgbd,
        &[
            "--init",
            ckpt.to_str().unwrap(),
            "--class-weights",
            "uniform",
            "--class-boost",
            "obj1=3",
            "--output-stride",
            "2",
        ],
    );
    ok(&out);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let weights = summary["class_weights"].as_array().unwrap();
    assert!(
        weights
            .iter()
            .enumerate()
            .all(|(c, w)| w == 0.0 || w == if c == 1 { 3.0 } else { 1.0 }),
        "uniform weights, obj1's boosted: {weights:?}"
    );
    assert_eq!(weights[1], 3.0, "the frames hold obj1: {weights:?}");
    assert_eq!(summary["progress"]["epochs_done"], 1, "a fresh run");

    for (weights, upsample) in [
        (&rgb, "bilinear"),
        (&rgb, "guided"),
        (&rgbd, "guided:2.5,10,0.05"),
    ] {
        let out = evade()
            .args(["seg", "eval", "--json", "--upsample", upsample, "--data"])
            .arg(&data)
            .arg("--weights")
            .arg(weights)
            .output()
            .unwrap();
        ok(&out);
        let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(report["frames"], 5);
        let accuracy = report["report"]["global_accuracy"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&accuracy));
    }
    // The upsampling's ceiling from perfect cell scores: near-perfect at a quarter resolution.
    let out = evade()
        .args(["seg", "eval", "--json", "--oracle", "240x135", "--data"])
        .arg(&data)
        .output()
        .unwrap();
    ok(&out);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["oracle_cells"], serde_json::json!([240, 135]));
    let accuracy = report["report"]["global_accuracy"].as_f64().unwrap();
    assert!(accuracy > 0.99, "{report}");

    // A boundary refiner for the shipped network (a one-epoch toy network may paint one
    // class everywhere, leaving no boundary band to learn from), on the frames its split did
    // not train on; it loads onto that network, and is refused by another.
    let shipped =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../seg/weights/deeplab_r18.safetensors");
    let refiner = dir.join("refine.safetensors");
    let out = evade()
        .args(["seg", "train-refine", "--data"])
        .arg(&data)
        .arg("--weights")
        .arg(&shipped)
        .args([
            "--samples-per-frame",
            "400",
            "--epochs",
            "2",
            "--quiet",
            "--out",
        ])
        .arg(&refiner)
        .output()
        .unwrap();
    ok(&out);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["train_frames"], 1, "{summary}");
    assert_eq!(summary["val_frames"], 1, "{summary}");
    assert_eq!(summary["epochs"].as_array().map(Vec::len), Some(2));
    let eval_refined = |weights: &Path| {
        evade()
            .args(["seg", "eval", "--json", "--data"])
            .arg(&data)
            .arg("--weights")
            .arg(weights)
            .arg("--refiner")
            .arg(&refiner)
            .output()
            .unwrap()
    };
    let out = eval_refined(&shipped);
    ok(&out);
    // A class's offset, calibrated on the same frames (a test; real tuning frames are
    // separate). The class: one the briefly trained network gets partly right, per the
    // evaluation just run, or else one it misses entirely (which of the two a one-epoch
    // network gives depends on the CPU's floating-point paths); asking for the recall it has
    // at offset 0 chooses offset 0, and a recall of 1 is out of reach at offset 0.
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let below_one: Vec<(String, u64, f64)> = report["report"]["classes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|c| {
            let r = c["recall"].as_f64()?;
            let (name, id) = (c["name"].as_str()?.to_string(), c["id"].as_u64()?);
            (r < 1.0).then_some((name, id, r))
        })
        .collect();
    let (class, id, recall) = below_one
        .iter()
        .find(|(_, _, r)| *r > 0.0)
        .or(below_one.first())
        .cloned()
        .unwrap_or_else(|| panic!("a class present and not wholly found: {report}"));
    let calibrated = dir.join("refine_cal.safetensors");
    let calibrate = |class: &str, recall: f64, max_offset: &str, out: &std::path::Path| {
        evade()
            .args(["seg", "calibrate-refiner", "--class", class])
            .args([
                "--min-recall",
                &recall.to_string(),
                "--max-offset",
                max_offset,
            ])
            .arg("--data")
            .arg(&data)
            .arg("--weights")
            .arg(&shipped)
            .arg("--refiner")
            .arg(&refiner)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    if recall > 0.0 {
        let out = calibrate(&class, recall * (1.0 - 1e-9), "4", &calibrated);
        ok(&out);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["report"]["offset"], 0.0, "{v}");
        let chosen = v["report"]["chosen"]["recall"].as_f64().unwrap();
        assert!((chosen - recall).abs() < 1e-9, "{v}");
        let loaded = evade_seg::refine::Refiner::load(&calibrated).unwrap();
        assert_eq!(loaded.class_offsets()[id as usize], 0.0);
    } else {
        // A class missed at offset 0: the smallest positive recall needs a positive offset,
        // or is out of reach within 4 (then nothing is written).
        let out = calibrate(&class, 1e-6, "4", &calibrated);
        if out.status.success() {
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let offset = v["report"]["offset"].as_f64().unwrap();
            assert!(offset > 0.0 && offset <= 4.0, "{v}");
            assert!(
                v["report"]["chosen"]["recall"].as_f64().unwrap() >= 1e-6,
                "{v}"
            );
            let loaded = evade_seg::refine::Refiner::load(&calibrated).unwrap();
            assert_eq!(f64::from(loaded.class_offsets()[id as usize]), offset);
        } else {
            assert_eq!(out.status.code(), Some(2));
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains("no offset up to"), "{err}");
            assert!(!calibrated.exists());
        }
    }
    // An unknown class, and a recall no offset (here only 0) reaches: clear errors, nothing
    // written.
    let unwritten = dir.join("unwritten.safetensors");
    for (class, recall, needle) in [
        ("bogus", 0.5, "--class bogus"),
        (class.as_str(), 1.0, "no offset up to"),
    ] {
        let out = calibrate(class, recall, "0", &unwritten);
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{err}");
        assert!(!unwritten.exists());
    }
    let out = eval_refined(&rgb);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--refiner") && err.contains("trained for"),
        "{err}"
    );

    let labels = dir.join("labels.png");
    let out = evade()
        .args(["seg", "predict"])
        .arg(data.join("frame_000000"))
        .arg("--weights")
        .arg(&rgbd)
        .arg("--out")
        .arg(&labels)
        .output()
        .unwrap();
    ok(&out);
    let bytes = std::fs::read(&labels).unwrap();
    let (w, h, ids) = evade_seg::image::decode_labels_png(&bytes).unwrap();
    assert_eq!((w, h), (960, 540));
    assert!(ids.iter().all(|&l| l < 8));

    // The size check reads the focal length from `camera.json` (and the depth): without
    // one, predict says so and writes nothing; with `--no-size-check` a colour-only network
    // predicts from `color.png` alone.
    let bare = dir.join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    std::fs::copy(
        data.join("frame_000000").join("color.png"),
        bare.join("color.png"),
    )
    .unwrap();
    let predict_bare = |extra: &[&str], out: &Path| {
        evade()
            .args(["seg", "predict"])
            .arg(&bare)
            .arg("--weights")
            .arg(&rgb)
            .args(extra)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    let unwritten = dir.join("bare-labels.png");
    let out = predict_bare(&[], &unwritten);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("camera.json") && err.contains("--no-size-check"),
        "{err}"
    );
    assert!(!unwritten.exists());
    let unchecked = dir.join("unchecked.png");
    ok(&predict_bare(&["--no-size-check"], &unchecked));
    assert!(unchecked.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_options_exit_2_naming_the_option() {
    let dir = temp("bad");
    // Arguments after `seg`, split at spaces, and what the error must name.
    let cases = [
        ("train-refine --data x --hidden 32", "--hidden 32"),
        ("train --data x --class-weights bogus", "--class-weights"),
        ("train --data x --class-boost obj3=2", "--class-boost obj3"),
        (
            "train --data x --class-boost obj2=-1",
            "--class-boost obj2=-1",
        ),
        ("train --data x --class-boost obj2", "CLASS=FACTOR"),
        ("eval --data x --upsample nearest", "--upsample"),
        (
            "eval --data x --upsample guided:3,x,1",
            "--upsample guided:3,x,1",
        ),
        (
            "eval --data x --upsample guided:3,8",
            "three positive numbers",
        ),
        ("train --data x --output-stride 8", "--output-stride 8"),
        ("train --data x --init a --resume b", "--resume"),
    ];
    for (args, needle) in cases {
        let out = evade()
            .current_dir(std::env::temp_dir())
            .arg("seg")
            .args(args.split(' '))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
