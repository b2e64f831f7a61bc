//! Bad frames fail with clear errors: corrupt or truncated PNGs, all-zero depth, NaN
//! depth, a frame whose size does not match camera.json; and a fuzz smoke of the parsers.

use std::path::Path;

use evade_camera::scenario::{default_camera, render_scene, validation_2};
use evade_camera::{RenderOptions, read_frame, write_frame};
use evade_vision::{OrganisedCloud, PreparedFrame, parse_obstacles};
use rand::{Rng, SeedableRng, rngs::StdRng};

fn tiny_frame(dir: &Path) {
    let scene = validation_2();
    let camera = default_camera(true).half().half();
    let q = scene.start.unwrap_or([0.0; 6]);
    let frame = render_scene(
        "t",
        Some(1),
        &scene,
        &q,
        &camera,
        &RenderOptions::kinect_v2(1),
    )
    .0;
    write_frame(dir, &frame).expect("write frame");
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("evade-vision-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Reading the frame and preparing it must fail with a message containing `want`.
fn check(dir: &Path, want: &str) {
    let err = match read_frame(dir) {
        Err(e) => e.to_string(),
        Ok(f) => match PreparedFrame::new(&f, None) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{}: accepted, wanted an error with `{want}`", dir.display()),
        },
    };
    assert!(
        err.contains(want),
        "error `{err}` does not mention `{want}`"
    );
}

#[test]
fn corrupt_truncated_zero_and_mismatched_frames_are_errors() {
    let dir = tmp("bad");
    tiny_frame(&dir);
    assert!(PreparedFrame::new(&read_frame(&dir).unwrap(), None).is_ok());
    let depth = std::fs::read(dir.join("depth.png")).unwrap();
    let color = std::fs::read(dir.join("color.png")).unwrap();

    std::fs::write(dir.join("depth.png"), &depth[..depth.len() / 2]).unwrap();
    check(&dir, "depth.png");
    std::fs::write(dir.join("depth.png"), &depth).unwrap();

    let mut bad = color.clone();
    for b in bad.iter_mut().skip(60).take(40) {
        *b ^= 0x5a;
    }
    std::fs::write(dir.join("color.png"), &bad).unwrap();
    check(&dir, "color.png");
    std::fs::write(dir.join("color.png"), b"not a png").unwrap();
    check(&dir, "color.png");
    std::fs::write(dir.join("color.png"), &color).unwrap();

    // All-zero depth.
    let mut f = read_frame(&dir).unwrap();
    f.depth.data.iter_mut().for_each(|d| *d = 0);
    let err = PreparedFrame::new(&f, None).unwrap_err().to_string();
    assert!(err.contains("every pixel is 0"), "{err}");

    // Size mismatch against camera.json.
    let cam = std::fs::read_to_string(dir.join("camera.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&cam).unwrap();
    let mut v2 = v.clone();
    v2["width"] = serde_json::json!(v["width"].as_u64().unwrap() + 1);
    std::fs::write(dir.join("camera.json"), serde_json::to_string(&v2).unwrap()).unwrap();
    check(&dir, "camera.json");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nan_depth_is_an_error() {
    let cam = evade_vision::Pinhole {
        width: 4,
        height: 2,
        fx: 500.0,
        fy: 500.0,
        cx: 2.0,
        cy: 1.0,
    };
    let err = OrganisedCloud::from_depth_f32(&cam, &[f32::NAN; 8], 5.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no valid pixel"), "{err}");
}

#[test]
fn fuzz_smoke_obstacle_parser() {
    let good = br#"{"obstacles":[{"label":"obj1","shape":"cylinder","center":[0,0.3,0.09],"rpy":[0,0,0],"radius":0.08,"height":0.2,"points":10,"confidence":0.9},{"label":"unknown","shape":"voxels","center":[0,0,0],"rpy":[0,0,0],"voxel_size":0.02,"centers":[[0,0.5,0.05]],"points":3,"confidence":0.1}]}"#;
    assert!(parse_obstacles(good).is_ok());
    let mut rng = StdRng::seed_from_u64(5);
    for i in 0..3000 {
        let mut input = good.to_vec();
        match i % 3 {
            0 => input.truncate(rng.random_range(0..good.len())),
            1 => {
                for _ in 0..rng.random_range(1..8) {
                    let k = rng.random_range(0..input.len());
                    input[k] = rng.random();
                }
            }
            _ => {
                input = (0..rng.random_range(0..200))
                    .map(|_| rng.random())
                    .collect()
            }
        }
        let _ = parse_obstacles(&input);
    }
}

#[test]
fn fuzz_smoke_perception_config_parser() {
    use evade_vision::{ConfigFormat, PerceptionConfig};
    let good = PerceptionConfig::default().to_toml().expect("toml");
    let json = serde_json::to_string(&PerceptionConfig::default()).expect("json");
    assert!(PerceptionConfig::parse(&good, ConfigFormat::Toml).is_ok());
    assert!(PerceptionConfig::parse(&json, ConfigFormat::Json).is_ok());
    let mut rng = StdRng::seed_from_u64(6);
    for i in 0..1500 {
        for (text, format) in [(&good, ConfigFormat::Toml), (&json, ConfigFormat::Json)] {
            let mut input = text.as_bytes().to_vec();
            match i % 3 {
                0 => input.truncate(rng.random_range(0..input.len())),
                1 => {
                    for _ in 0..rng.random_range(1..8) {
                        let k = rng.random_range(0..input.len());
                        input[k] = b"0123456789.-[]{}=,\"x\n "[rng.random_range(0..20)];
                    }
                }
                _ => {
                    input = (0..rng.random_range(0..200))
                        .map(|_| rng.random_range(32..127))
                        .collect()
                }
            }
            let _ = PerceptionConfig::parse(&String::from_utf8_lossy(&input), format);
        }
    }
}
