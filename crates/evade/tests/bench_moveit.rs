//! `evade bench plan --moveit DIR` on the MotionBenchMaker sample the repository carries
//! (two problems of each of the seven UR5 sets, `crates/geometry/tests/data/motionbenchmaker`),
//! and the failure reasons of `evade plan`.

use std::process::{Command, Output};

fn evade(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_evade"))
        .args(args)
        .output()
        .expect("run evade")
}

fn sample() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../geometry/tests/data/motionbenchmaker"
    )
    .to_string()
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

const SETS: [&str; 7] = [
    "bookshelf_small_ur5",
    "bookshelf_tall_ur5",
    "bookshelf_thin_ur5",
    "box_ur5",
    "cage_ur5",
    "table_pick_ur5",
    "table_under_pick_ur5",
];

#[test]
fn bench_moveit_runs_every_set_and_no_path_is_invalid() {
    let out = evade(&[
        "bench",
        "plan",
        "--moveit",
        &sample(),
        "--time-limit",
        "20",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["problems"], 14, "{v}");
    assert_eq!(v["invalid_paths"], 0, "{v}");
    let sets = v["sets"].as_object().expect("per-set reports");
    assert_eq!(sets.keys().map(String::as_str).collect::<Vec<_>>(), SETS);
    let mut solved = 0;
    for (name, s) in sets {
        assert_eq!(s["problems"], 2, "{name}: {s}");
        let valid = s["valid"].as_u64().unwrap();
        assert_eq!(valid + s["invalid_problems"].as_u64().unwrap(), 2, "{name}");
        // Every valid problem of the sample is solved in 20 s (debug build included).
        assert_eq!(s["solved"].as_u64().unwrap(), valid, "{name}: {s}");
        solved += s["solved"].as_u64().unwrap();
        if valid > 0 {
            let t = &s["total_us"];
            assert!(t["min"].as_f64().unwrap() > 0.0, "{name}: {t}");
            assert!(t["min"].as_f64() <= t["median"].as_f64(), "{name}: {t}");
            assert!(t["p95"].as_f64() <= t["max"].as_f64(), "{name}: {t}");
        }
    }
    assert_eq!(v["solved"].as_u64().unwrap(), solved);
    // Invalid problems carry their reason as data.
    for f in v["failure_details"].as_array().unwrap() {
        let status = f["status"].as_str().unwrap();
        assert!(
            matches!(status, "invalid_start" | "invalid_goal"),
            "only invalid problems may fail: {f}"
        );
        assert!(
            f["obstruction"]["distance_m"].as_f64().unwrap() <= 0.0,
            "{f}"
        );
    }
}

#[test]
fn bench_moveit_samples_and_prints_a_table() {
    let out = evade(&[
        "bench",
        "plan",
        "--moveit",
        &sample(),
        "--every",
        "2",
        "--limit",
        "1",
        "--time-limit",
        "20",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for set in SETS {
        assert!(
            text.contains(&format!("set {set}: 1 problems")),
            "{set}:\n{text}"
        );
    }
    assert!(text.contains("set all of "), "{text}");
    assert!(
        text.contains("invalid paths (dense re-check at 0.002 rad) 0"),
        "{text}"
    );
    // A flat directory (one set) reads the same way.
    let out = evade(&[
        "bench",
        "plan",
        "--moveit",
        &format!("{}/box_ur5", sample()),
        "--json",
    ]);
    let v = json(&out);
    assert_eq!(v["problems"], 2, "{v}");
    assert!(v.get("sets").is_none(), "{v}");
}

#[test]
fn bench_moveit_refuses_bad_directories() {
    let dir = std::env::temp_dir().join(format!("evade-bench-moveit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = evade(&["bench", "plan", "--moveit", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no sceneNNNN.yaml + requestNNNN.yaml pairs"),
        "{err}"
    );
    std::fs::write(dir.join("scene0007.yaml"), "world: {}\n").unwrap();
    let out = evade(&["bench", "plan", "--moveit", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("has no request file") && err.contains("request0007.yaml"),
        "{err}"
    );
    let out = evade(&["bench", "plan", "--moveit", &sample(), "--every", "0"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--every must be at least 1"));
    std::fs::remove_dir_all(&dir).ok();
}
