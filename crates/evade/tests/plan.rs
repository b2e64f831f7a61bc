//! `evade plan`, `evade check` and `evade bench plan` end to end.

use std::process::{Command, Output};

fn evade(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_evade"))
        .args(args)
        .output()
        .expect("run evade")
}

fn data(name: &str) -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../planner/tests/data/").to_string() + name
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("evade-plan-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not JSON ({e}): {}\nstderr: {}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

#[test]
fn plan_then_check_the_seed_cell() {
    let file = tmp("seed.json");
    let out = evade(&[
        "plan",
        "seed-cell",
        "--seed",
        "3",
        "--speed-scale",
        "0.5",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let waypoints = plan["waypoints"].as_array().unwrap();
    assert!(waypoints.len() >= 3, "the cylinders force a detour");
    let t = plan["trajectory"]["t"].as_array().unwrap();
    assert_eq!(t.len(), plan["trajectory"]["q"].as_array().unwrap().len());
    assert!(plan["stats"]["plan_us"].as_f64().unwrap() > 0.0);
    assert!(plan["stats"]["collision_checks"].as_u64().unwrap() > 0);
    assert!(plan["stats"]["path_length_rad"].as_f64().unwrap() > 0.0);
    // Same seed, same waypoints.
    let again = json(&evade(&[
        "plan",
        "seed-cell",
        "--seed",
        "3",
        "--speed-scale",
        "0.5",
    ]));
    assert_eq!(again["waypoints"], plan["waypoints"]);

    let out = evade(&["check", "seed-cell", "--path", file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(json(&out)["valid"], true);

    // The straight start → goal motion sweeps through the cylinders.
    let straight = tmp("straight.json");
    std::fs::write(
        &straight,
        "[[2.6, -2.1, -1.6, -1.0, 1.5708, 0.0], [-2.928, -1.329, 1.825, -2.067, -1.571, -1.357]]",
    )
    .unwrap();
    let out = evade(&["check", "seed-cell", "--path", straight.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let v = json(&out);
    assert_eq!(v["valid"], false);
    assert_eq!(v["joints"].as_array().unwrap().len(), 6);
    assert!(v["reason"].as_str().unwrap().starts_with("link "), "{v}");
}

#[test]
fn impossible_requests_fail_clearly() {
    let out = evade(&["plan", "seed-cell", "--goal-pose", "2,0,0.3,3.14,0,0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("goal pose unreachable"));
    let out = evade(&["plan", "seed-cell", "--goal", "1,2,3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("--goal: expected 6 comma-separated numbers, got 3")
    );
    let out = evade(&["plan", "seed-cell", "--speed-scale", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--speed-scale"));
}

#[test]
fn moveit_request_in_a_moveit_scene() {
    let out = evade(&[
        "plan",
        "--robot",
        "ur3",
        "--moveit-scene",
        &data("moveit_scene.yaml"),
        "--moveit-request",
        &data("moveit_request.yaml"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    let w = v["waypoints"].as_array().unwrap();
    let last: Vec<f64> = serde_json::from_value(w[w.len() - 1].clone()).unwrap();
    // As written in tests/data/moveit_request.yaml (1.5708, not π/2).
    #[allow(clippy::approx_constant)]
    let goal = [0.55, -2.1, -1.6, -1.0, 1.5708, 0.0];
    for j in 0..6 {
        let k = (last[j] - goal[j]) / std::f64::consts::TAU;
        assert!((k - k.round()).abs() < 1e-9, "{last:?}");
    }
}

/// A MotionBenchMaker problem as robowflex wrote it (ACM rows as plain boolean lists), on the
/// built-in UR5: read and solved, ending at the request's goal.
#[test]
fn motionbenchmaker_pair_plans() {
    let mbm = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../geometry/tests/data/motionbenchmaker/box_ur5/"
    );
    let out = evade(&[
        "plan",
        "--robot",
        "ur5",
        "--moveit-scene",
        &format!("{mbm}scene0001.yaml"),
        "--moveit-request",
        &format!("{mbm}request0001.yaml"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    let w = v["waypoints"].as_array().unwrap();
    let last: Vec<f64> = serde_json::from_value(w[w.len() - 1].clone()).unwrap();
    let goal = [
        -0.5967475061264721,
        -0.7665678720674942,
        1.373208815745217,
        -2.184912337240673,
        -1.563569777871108,
        0.1145459363691259,
    ];
    for j in 0..6 {
        let k = (last[j] - goal[j]) / std::f64::consts::TAU;
        assert!((k - k.round()).abs() < 1e-9, "{last:?}");
    }
}

#[test]
fn bench_plan_runs_a_set() {
    let out = evade(&["bench", "plan", "--set", "seed", "--count", "3", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["problems"], 3);
    assert_eq!(v["solved"], 3);
    assert!(v["total_us"]["median"].as_f64().unwrap() > 0.0);
}
