//! Runs the benchmark problem sets without the CLI (the same code as `evade bench plan`):
//! `cargo run --release -p evade-planner --example bench_sets -- [seed|tabletop|ur5-urdf] [count]
//! [--validate] [--repeat N] [--reference SECONDS] [--range RAD]`, or
//! `… --example bench_sets -- moveit DIR [--every N] [--validate]` for a MotionBenchMaker
//! directory (embedded UR5 + Robotiq; `evade bench plan --moveit DIR` without the CLI), with a
//! line per set.
//!
//! `--repeat N` plans each solved problem N times and reports the fastest run (use it on a
//! loaded machine); `--reference SECONDS` runs a reference search of that many seconds on
//! each unsolved problem to decide whether it is solvable at all.

mod sweep;

use evade_kinematics::RobotModel;
use evade_planner::problems::{self, RunOptions, Summary};
use evade_planner::{PlannerConfig, Termination};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let set = args.get(1).map_or("tabletop", String::as_str);
    let count: usize = if set == "moveit" {
        0
    } else {
        args.get(2).map_or(Ok(200), |s| s.parse())?
    };
    let validate = args.iter().any(|a| a == "--validate");
    let value = |name: &str| -> Option<&str> {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .map(String::as_str)
    };
    let repeat: usize = value("--repeat").map_or(Ok(1), str::parse)?;
    let reference_seconds: Option<f64> = value("--reference").map(str::parse).transpose()?;
    let problems = match set {
        "seed" => problems::seed_cell(count),
        "tabletop" => problems::tabletop(count, 1)?,
        "ur5-urdf" => problems::urdf_tabletop(
            evade_geometry::UrdfSource::Builtin(&evade_geometry::robots::UR5_ROBOTIQ85),
            RobotModel::builtin("ur5")?,
            count,
            1,
        )?,
        "moveit" => {
            let dir = args.get(2).ok_or("moveit needs a directory")?;
            let robot = evade_geometry::RobotSpec {
                urdf: Some(evade_geometry::UrdfSource::Builtin(
                    &evade_geometry::robots::UR5_ROBOTIQ85,
                )),
                ..evade_geometry::RobotSpec::ur(RobotModel::builtin("ur5")?)
            };
            let sampling = problems::Sampling {
                every: value("--every").map_or(Ok(1), str::parse)?,
                limit: value("--limit").map(str::parse).transpose()?,
            };
            problems::moveit_dir(std::path::Path::new(dir), &robot, sampling)?
        }
        other => return Err(format!("unknown set {other}").into()),
    };
    let mut config = PlannerConfig::seeded(1);
    config.termination = Termination::seconds(2.0, u64::MAX);
    sweep::apply(&mut config, value)?;
    let options = RunOptions {
        validate,
        repeat,
        reference_seconds,
    };
    let r = problems::run_with(&problems, &config, &options)?;
    for (name, s) in &r.sets {
        println!(
            "{name:<22} {:>3}/{:<3} invalid {} total median {:>8.1} p95 {:>8.1} max {:>9.1} µs (plan median {:>8.1})",
            s.solved,
            s.valid,
            s.invalid_paths,
            s.total_us.median,
            s.total_us.p95,
            s.total_us.max,
            s.plan_us.median
        );
    }
    println!(
        "{set}: {}/{} solved ({:.1} %), of the solvable {}/{} ({:.1} %), direct {}, checks {:.0}, \
         invalid {}{}, best of {}",
        r.solved,
        r.problems,
        100.0 * r.success_rate,
        r.solved,
        r.solvable,
        100.0 * r.success_rate_solvable,
        r.direct,
        r.mean_collision_checks,
        r.invalid_paths,
        if validate { "" } else { " (not validated)" },
        r.repeat
    );
    let row = |n: &str, s: &Summary| {
        println!(
            "{n:<9} min {:>9.1} median {:>9.1} p95 {:>9.1} max {:>10.1} µs",
            s.min, s.median, s.p95, s.max
        )
    };
    row("plan", &r.plan_us);
    row("simplify", &r.simplify_us);
    row("total", &r.total_us);
    println!("mean path length {:.3} rad", r.mean_path_length_rad);
    for (n, e) in r.failures.iter().take(20) {
        let why = if r.unsolvable.contains(n) {
            " — the reference search does not solve it either"
        } else {
            ""
        };
        println!("unsolved {n}: {e}{why}");
    }
    Ok(())
}
