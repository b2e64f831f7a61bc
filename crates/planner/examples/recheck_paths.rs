//! Re-checks another planner's paths on the MotionBenchMaker problems with evade's dense
//! validator (every segment at 0.002 rad, exact primitives, the embedded UR5 + Robotiq
//! sphere model), as `evade bench plan --moveit` re-checks its own.
//!
//! `cargo run --release -p evade-planner --example recheck_paths -- DIR PATHS.json`
//!
//! `DIR` is the MotionBenchMaker layout (`<set>/sceneNNNN.yaml` + `requestNNNN.yaml`);
//! `PATHS.json` holds `{"records": [{"set": "cage", "index": 42, "start": [..],
//! "simplified_path": [[..6 joints..], ..]}, ..]}` — what the VAMP benchmark script of the
//! README's planning section writes (`set` with or without the `_ur5` suffix, `index` the
//! request's number, joints in the request's order). A record whose start differs from the
//! request's is reported (a joint-order mismatch) and not counted.

use std::collections::BTreeMap;

use evade_geometry::validate::DenseValidator;
use evade_geometry::{RobotSpec, UrdfSource, robots};
use evade_kinematics::{Joints, RobotModel};
use evade_planner::problems::{self, Sampling};

fn joints(v: &serde_json::Value) -> Option<Joints> {
    let a = v.as_array()?;
    if a.len() != 6 {
        return None;
    }
    let mut q = [0.0; 6];
    for (qi, x) in q.iter_mut().zip(a) {
        *qi = x.as_f64()?;
    }
    Some(q)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(dir), Some(file)) = (args.get(1), args.get(2)) else {
        return Err("usage: recheck_paths DIR PATHS.json".into());
    };
    let robot = RobotSpec {
        urdf: Some(UrdfSource::Builtin(&robots::UR5_ROBOTIQ85)),
        ..RobotSpec::ur(RobotModel::builtin("ur5")?)
    };
    let set = problems::moveit_dir(std::path::Path::new(dir), &robot, Sampling::default())?;
    let by_name: BTreeMap<&str, &problems::Problem> =
        set.iter().map(|p| (p.name.as_str(), p)).collect();
    let text = std::fs::read_to_string(file).map_err(|e| format!("{file}: {e}"))?;
    let doc: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{file}: {e}"))?;
    let records = doc["records"]
        .as_array()
        .ok_or_else(|| format!("{file}: no `records` array"))?;
    // Per set: paths checked, invalid, skipped.
    let mut rows: BTreeMap<String, [u32; 3]> = BTreeMap::new();
    for r in records {
        let (Some(set_name), Some(index)) = (r["set"].as_str(), r["index"].as_u64()) else {
            continue;
        };
        let Some(path) = r["simplified_path"].as_array() else {
            continue;
        };
        let set_name = set_name.trim_end_matches("_ur5");
        let name = format!("{set_name}_ur5/request{index:04}");
        let row = rows.entry(set_name.to_string()).or_default();
        let Some(p) = by_name.get(name.as_str()) else {
            eprintln!("{name}: no such problem in {dir}");
            row[2] += 1;
            continue;
        };
        let waypoints: Option<Vec<Joints>> = path.iter().map(joints).collect();
        let Some(waypoints) = waypoints.filter(|w| !w.is_empty()) else {
            eprintln!("{name}: the path is not a list of 6-joint waypoints");
            row[2] += 1;
            continue;
        };
        let start_ok = joints(&r["start"])
            .map(|s| (0..6).all(|j| (s[j] - p.start[j]).abs() < 1e-6))
            .unwrap_or(true)
            && (0..6).all(|j| (waypoints[0][j] - p.start[j]).abs() < 1e-6);
        if !start_ok {
            eprintln!("{name}: the path does not start at the request's start (joint order?)");
            row[2] += 1;
            continue;
        }
        row[0] += 1;
        let dense = DenseValidator::new(&p.scene)?;
        if let Err((q, contact)) = dense.validate_path(&waypoints, 2e-3) {
            row[1] += 1;
            println!("{name}: collides at {q:?}: {contact}");
        }
    }
    let mut total = [0u32; 3];
    for (s, row) in &rows {
        println!(
            "{s:<18} checked {:>4}  invalid {:>3}  skipped {}",
            row[0], row[1], row[2]
        );
        for k in 0..3 {
            total[k] += row[k];
        }
    }
    println!(
        "{:<18} checked {:>4}  invalid {:>3}  skipped {}",
        "all", total[0], total[1], total[2]
    );
    Ok(())
}
