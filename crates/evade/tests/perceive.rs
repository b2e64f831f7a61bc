//! `evade perceive`, `evade calibrate` and `evade bench perceive` on a rendered frame.

use std::path::{Path, PathBuf};
use std::process::Command;

use evade_camera::RenderOptions;
use evade_camera::scenario::{default_camera, render_scene, validation_3};

fn frame_dir(name: &str) -> (PathBuf, String) {
    let dir =
        std::env::temp_dir().join(format!("evade-cli-perceive-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let scene = validation_3();
    let q = scene.start.expect("start");
    let (frame, _) = render_scene(
        "validation-3",
        Some(3),
        &scene,
        &q,
        &default_camera(true),
        &RenderOptions::kinect_v2(3),
    );
    evade_camera::write_frame(&dir, &frame).expect("write frame");
    let joints = q.map(|x| format!("{x}")).join(",");
    (dir, joints)
}

fn evade(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_evade"))
        .args(args)
        .output()
        .expect("run evade")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn perceive_calibrate_and_bench() {
    let (dir, joints) = frame_dir("ok");
    let out = dir.join("obstacles.json");
    let overlay = dir.join("overlay.png");
    let o = evade(&[
        "perceive",
        s(&dir),
        "--joints",
        &joints,
        "--out",
        s(&out),
        "--overlay",
        s(&overlay),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // By default the recogniser of `evade run` and `evade demo`: the shipped CNN with its
    // refiner and the size check.
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("perceive JSON");
    assert_eq!(v["recogniser"]["kind"], "cnn", "{v}");
    assert_eq!(v["recogniser"]["weights"], "shipped", "{v}");
    assert!(
        v["recogniser"]["network"]
            .as_str()
            .is_some_and(|f| f.starts_with("fnv1a64:")),
        "{v}"
    );
    assert_eq!(
        v["recogniser"]["refiner"]["trained_for"], v["recogniser"]["network"],
        "{v}"
    );
    assert_eq!(v["recogniser"]["size_check"], true, "{v}");
    let labels_of = |out: &Path| {
        let text = std::fs::read_to_string(out).expect("obstacles.json");
        let set = evade_vision::ObstacleSet::from_json(&text).expect("valid obstacles");
        set.obstacles
            .iter()
            .map(|o| o.label.name())
            .collect::<Vec<&str>>()
    };
    let labels = labels_of(&out);
    for want in ["obj1", "obj2", "unknown"] {
        assert!(labels.contains(&want), "cnn: {want} missing in {labels:?}");
    }
    assert!(
        std::fs::read(&overlay)
            .expect("overlay")
            .starts_with(b"\x89PNG")
    );
    // The colour path (the known objects' colour models and sizes) finds the same kinds.
    let o = evade(&[
        "perceive",
        s(&dir),
        "--joints",
        &joints,
        "--recogniser",
        "colour",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("perceive JSON");
    assert_eq!(v["recogniser"]["kind"], "colour", "{v}");
    assert_eq!(
        v["recogniser"]["known"],
        serde_json::json!(["obj1", "obj2"]),
        "{v}"
    );
    let labels = labels_of(&out);
    for want in ["obj1", "obj2", "unknown"] {
        assert!(
            labels.contains(&want),
            "colour: {want} missing in {labels:?}"
        );
    }
    // No recogniser: nothing is known, everything seen is an unknown obstacle.
    let o = evade(&[
        "perceive",
        s(&dir),
        "--joints",
        &joints,
        "--recogniser",
        "none",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let labels = labels_of(&out);
    assert!(
        !labels.is_empty() && labels.iter().all(|l| *l == "unknown"),
        "none: {labels:?}"
    );
    // Labels and a recogniser contradict each other; CNN flags need the CNN.
    for extra in [
        &[
            "--labels",
            s(&dir.join("labels.png")),
            "--recogniser",
            "colour",
        ][..],
        &["--recogniser", "colour", "--no-size-check"][..],
    ] {
        let mut args = vec!["perceive", s(&dir), "--joints", &joints, "--out", s(&out)];
        args.extend_from_slice(extra);
        let o = evade(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("--recogniser") || err.contains("--labels"),
            "{err}"
        );
    }

    // The same with the ground-truth labels as the label image; the pipeline's pixel classes
    // are those labels where it did not decide otherwise.
    let classes = dir.join("classes.png");
    let o = evade(&[
        "perceive",
        s(&dir),
        "--joints",
        &joints,
        "--labels",
        s(&dir.join("labels.png")),
        "--out",
        s(&out),
        "--classes",
        s(&classes),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("perceive JSON");
    assert_eq!(v["recogniser"]["kind"], "none", "{v}");
    assert_eq!(v["labels"], "given", "{v}");
    let read = |p: &Path| {
        let bytes = std::fs::read(p).expect("label PNG");
        evade_seg::image::decode_labels_png(&bytes).expect("8-bit labels")
    };
    let (truth, decided) = (read(&dir.join("labels.png")), read(&classes));
    assert_eq!((truth.0, truth.1), (decided.0, decided.1));
    let same = truth
        .2
        .iter()
        .zip(&decided.2)
        .filter(|(a, b)| a == b)
        .count();
    assert!(
        same * 100 >= truth.2.len() * 99,
        "{same} of {} pixels keep their true class",
        truth.2.len()
    );

    let o = evade(&["calibrate", s(&dir), "--joints", &joints]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("calibrate JSON");
    assert!(v["rms_after_m"].as_f64().expect("rms") < 0.01, "{v}");

    let o = evade(&[
        "bench",
        "perceive",
        s(&dir),
        "--joints",
        &joints,
        "--iterations",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("bench JSON");
    for stage in [
        "decode",
        "back_project",
        "segmentation",
        "voxel_downsample",
        "self_filter",
        "clustering",
        "fitting",
    ] {
        assert!(
            v["median_ms"][stage].as_f64().is_some(),
            "{stage} missing: {v}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_frames_exit_2_with_a_message() {
    let (dir, joints) = frame_dir("bad");
    std::fs::write(dir.join("depth.png"), b"\x89PNG\r\n\x1a\n truncated").expect("write");
    let out = dir.join("o.json");
    let o = evade(&["perceive", s(&dir), "--joints", &joints, "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("error:") && err.contains("depth.png"), "{err}");
    assert!(!out.exists());
    let o = evade(&["perceive", s(&dir), "--joints", "1,2,3", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2));
    // A perception configuration with a wrong known object: the file, entry and field named.
    let config = dir.join("perception.toml");
    std::fs::write(
        &config,
        "[[known]]\nname = \"crate\"\nclass_id = 1\nshape = \"box\"\n\
         colour = [{ hue = [5.0, 45.0], saturation = [0.7, 1.0], value = [25.0, 255.0] }]\n",
    )
    .expect("write config");
    let o = evade(&[
        "perceive",
        s(&dir),
        "--config",
        s(&config),
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    for want in ["perception.toml", "known[0]", "shape `box`"] {
        assert!(err.contains(want), "`{want}` missing: {err}");
    }
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `evade perceive-eval` on a small simulated dataset: every recogniser is scored, the
/// summary counts what it should, and a directory without frames is a clear error.
#[test]
fn perceive_eval_scores_a_dataset() {
    let dir = std::env::temp_dir().join(format!("evade-cli-perceive-eval-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let data = dir.join("data");
    let o = evade(&[
        "sim",
        "dataset",
        "--count",
        "3",
        "--seed",
        "9",
        "--half",
        "--out",
        s(&data),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for recogniser in ["colour", "truth-labels"] {
        let o = evade(&[
            "perceive-eval",
            "--data",
            s(&data),
            "--recogniser",
            recogniser,
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
        let summary = &v["summary"];
        assert_eq!(summary["frames"], 3, "{v}");
        let frames = v["frames"].as_array().expect("frames");
        let objects: u64 = frames
            .iter()
            .map(|f| f["score"]["objects"].as_u64().expect("objects"))
            .sum();
        let measured = summary["known"]["measured"].as_u64().expect("known")
            + summary["unknown"]["measured"].as_u64().expect("unknown")
            + summary["unmeasured_objects"].as_u64().expect("unmeasured");
        assert_eq!(measured, objects, "{v}");
        assert!(summary["known"]["within_1cm"].as_u64() <= summary["known"]["measured"].as_u64());
        let recall = &summary["pixel_classes"]["recall"];
        for class in ["background", "table", "wall"] {
            let r = recall[class].as_f64().expect("pixel recall");
            assert!((0.0..=1.0).contains(&r), "{class}: {v}");
        }
        if recogniser == "truth-labels" {
            let iou = summary["pixel_classes"]["mean_iou"]
                .as_f64()
                .expect("mean IoU");
            assert!(iou > 0.95, "{v}");
        }
    }
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("dir");
    let o = evade(&["perceive-eval", "--data", s(&empty)]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("empty") && err.contains("truth.json"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
