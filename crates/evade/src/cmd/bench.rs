//! `evade bench`: benchmarks on one thread. `evade bench plan` runs a planning problem set
//! (generated, or a directory of MoveIt scene/request pairs with `--moveit`) and prints the
//! success rate and min/median/p95/max of planning, simplification and total time, per set
//! and overall.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use evade_geometry::{RobotSpec, UrdfSource};
use evade_kinematics::RobotModel;
use evade_planner::problems::{self, BenchReport, RunOptions, Sampling, Summary};
use evade_planner::{PlannerConfig, Termination};

/// `evade bench …`.
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Planning benchmark: a generated problem set, one thread.
    Plan(BenchPlanArgs),
    /// Perception pipeline: median time of each stage on one frame directory (all cores).
    Perceive(Box<crate::cmd::perceive::BenchPerceiveArgs>),
    /// RTDE client benchmark: streaming with 0 missed packages, register write→read latency.
    Rtde(BenchRtdeArgs),
    /// The live loop: p50/p99 of frame → decision and frame → stop on a scripted scene.
    Live(crate::cmd::live_bench::BenchLiveArgs),
}

/// Planning problem sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ProblemSet {
    /// The seed cell, start and goal on either side of the cylinders (one run per seed).
    Seed,
    /// UR3 tabletop problems: 1–6 random boxes/cylinders, starts/goals from IK.
    Tabletop,
    /// The same with the UR5 + Robotiq 85 URDF (`ur5`, also accepted as `ur5-urdf`).
    #[value(name = "ur5", alias = "ur5-urdf")]
    Ur5Urdf,
    /// Tight-cell UR3 problems: the seed cell's table and wall plus obstacles 1–3 cm from the
    /// arm's housings along a path the housings themselves follow free
    /// (`evade_planner::tight`).
    #[value(name = "ur3-tight")]
    Ur3Tight,
}

/// `evade bench plan`.
#[derive(Args, Debug)]
pub struct BenchPlanArgs {
    /// Problem set.
    #[arg(long, value_enum, default_value = "tabletop")]
    set: ProblemSet,
    /// Number of problems (runs for `seed`).
    #[arg(long, default_value_t = 200)]
    count: usize,
    /// Seed of the generator (and base seed of the planner).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Per-problem planning time limit, seconds.
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// Re-check every path with the dense brute-force validator (slow, not timed).
    #[arg(long)]
    validate: bool,
    /// Plan each solved problem this many times and keep the fastest (on a loaded machine
    /// the minimum is closest to the unloaded time).
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Seconds of reference search (other seeds and ranges) that decide whether a problem the
    /// benchmark leaves unsolved is solvable at all; 0: count every problem as solvable.
    #[arg(long, default_value_t = 0.0)]
    reference: f64,
    /// Print the report as JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// URDF of the `ur5` set: a file, or an embedded robot (`builtin:NAME`, which brings its
    /// SRDF).
    #[arg(long, default_value = "builtin:ur5_robotiq85")]
    urdf: String,
    /// SRDF of the `ur5` set when `--urdf` is a file.
    #[arg(long)]
    srdf: Option<PathBuf>,
    /// A directory of MoveIt `PlanningScene` + `MotionPlanRequest` YAML pairs instead of a
    /// generated set: the MotionBenchMaker layout (`DIR/<set>/sceneNNNN.yaml` +
    /// `requestNNNN.yaml`) or the files directly in DIR; robot from `--urdf`/`--srdf`.
    /// Every returned path is re-checked densely (as `--validate`).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["set", "count"])]
    moveit: Option<PathBuf>,
    /// With `--moveit`: every N-th problem of each set, starting with the first.
    #[arg(long, value_name = "N", default_value_t = 1, requires = "moveit")]
    every: usize,
    /// RRT-Connect range (longest tree edge), radians.
    #[arg(long, default_value_t = evade_planner::RrtConnect::default().range)]
    range: f64,
    /// Grow tree edges lazily, checked at states this many radians apart, and certify only
    /// the candidate path's edges (RRT-Connect's `resolution`); default: certify every edge
    /// as it is added. Returned paths are certified either way.
    #[arg(long, value_name = "RAD")]
    lazy: Option<f64>,
    /// With `--moveit`: at most N problems of each set.
    #[arg(long, value_name = "N", requires = "moveit")]
    limit: Option<usize>,
    /// Search and simplify with the batched sampled screen at this resolution (radians), then
    /// certify the path (the planner's default); `none`: every check certified as it is made.
    #[arg(long, value_name = "RAD|none")]
    screen: Option<String>,
    /// Race two searches on two cores once one has not found a path in 64 iterations (the
    /// timings are then wall-clock time of both cores' work).
    #[arg(long)]
    race: bool,
}

/// Dispatches `evade bench …`.
pub fn bench(command: &BenchCommand) -> Result<ExitCode> {
    match command {
        BenchCommand::Plan(a) => bench_plan(a),
        BenchCommand::Rtde(a) => bench_rtde(a),
        BenchCommand::Perceive(a) => crate::cmd::perceive::bench_perceive(a),
        BenchCommand::Live(a) => crate::cmd::live_bench::bench_live(a),
    }
}

fn row(name: &str, s: &Summary) -> String {
    format!(
        "{name:<14}{:>10.1}{:>10.1}{:>10.1}{:>12.1}",
        s.min, s.median, s.p95, s.max
    )
}

/// One set's (or the whole run's) lines: counts, then min/median/p95/max of each time;
/// with `reasons`, the first unsolved and invalid problems with their reasons.
fn print_report(name: &str, r: &BenchReport, validate: bool, reasons: bool) {
    println!(
        "set {name}: {} problems, {} valid ({} invalid start or goal), solved {} ({:.1} % of the valid), direct {}, mean collision checks {:.0}{}",
        r.problems,
        r.valid,
        r.invalid_problems,
        r.solved,
        100.0 * r.success_rate,
        r.direct,
        r.mean_collision_checks,
        if validate {
            format!(
                ", invalid paths (dense re-check at 0.002 rad) {}",
                r.invalid_paths
            )
        } else {
            String::new()
        }
    );
    println!(
        "{:<14}{:>10}{:>10}{:>10}{:>12}",
        "µs", "min", "median", "p95", "max"
    );
    println!("{}", row("plan", &r.plan_us));
    println!("{}", row("simplify", &r.simplify_us));
    println!("{}", row("certify", &r.certify_us));
    println!("{}", row("total", &r.total_us));
    if r.screen_repaired + r.screen_fallbacks > 0 {
        println!(
            "screened paths repaired by a certified search {}, planned again certified {}",
            r.screen_repaired, r.screen_fallbacks
        );
    }
    if !reasons {
        return;
    }
    for name in &r.invalid_path_problems {
        println!("INVALID PATH {name}");
    }
    for f in r
        .failure_details
        .iter()
        .filter(|f| !f.is_invalid_problem())
        .take(10)
    {
        println!("unsolved {}: {}", f.name, f.message);
    }
    for f in r
        .failure_details
        .iter()
        .filter(|f| f.is_invalid_problem())
        .take(10)
    {
        println!("invalid problem {}: {}", f.name, f.message);
    }
}

fn bench_plan(a: &BenchPlanArgs) -> Result<ExitCode> {
    if a.count == 0 {
        bail!("--count must be at least 1");
    }
    if !(a.time_limit.is_finite() && a.time_limit > 0.0) {
        bail!(
            "--time-limit {} must be a positive number of seconds",
            a.time_limit
        );
    }
    if a.every == 0 {
        bail!("--every must be at least 1");
    }
    if a.limit == Some(0) {
        bail!("--limit must be at least 1");
    }
    let set = if let Some(dir) = &a.moveit {
        let robot = RobotSpec {
            urdf: Some(UrdfSource::from_flag(&a.urdf, a.srdf.clone()).context("--urdf/--srdf")?),
            ..RobotSpec::ur(RobotModel::builtin("ur5")?)
        };
        let sampling = Sampling {
            every: a.every,
            limit: a.limit,
        };
        problems::moveit_dir(dir, &robot, sampling)
            .with_context(|| format!("--moveit {}", dir.display()))?
    } else {
        match a.set {
            ProblemSet::Seed => problems::seed_cell(a.count),
            ProblemSet::Tabletop => {
                problems::tabletop(a.count, a.seed).context("generating the tabletop set")?
            }
            ProblemSet::Ur5Urdf => problems::urdf_tabletop(
                UrdfSource::from_flag(&a.urdf, a.srdf.clone()).context("--urdf/--srdf")?,
                RobotModel::builtin("ur5")?,
                a.count,
                a.seed,
            )
            .with_context(|| format!("generating the ur5 set from {}", a.urdf))?,
            ProblemSet::Ur3Tight => evade_planner::tight::ur3_tight(a.count, a.seed)
                .context("generating the ur3-tight set")?,
        }
    };
    let mut config = PlannerConfig::seeded(a.seed);
    config.termination = Termination::seconds(a.time_limit, u64::MAX);
    if !(a.range.is_finite() && a.range > 0.0) {
        bail!("--range {} must be a positive number of radians", a.range);
    }
    config.rrt.range = a.range;
    match a.screen.as_deref() {
        None => {}
        Some("none") => config.screen = None,
        Some(v) => match v.parse::<f64>() {
            Ok(r) if r.is_finite() && r > 0.0 => config.screen = Some(r),
            _ => bail!("--screen {v}: expected a positive number of radians or `none`"),
        },
    }
    config.race = a.race;
    if let Some(r) = a.lazy {
        if !(r.is_finite() && r > 0.0) {
            bail!("--lazy {r} must be a positive number of radians");
        }
        config.rrt.resolution = r;
    }
    if a.repeat == 0 {
        bail!("--repeat must be at least 1");
    }
    if !(a.reference.is_finite() && a.reference >= 0.0) {
        bail!(
            "--reference {} must be a number of seconds ≥ 0",
            a.reference
        );
    }
    let validate = a.validate || a.moveit.is_some();
    let options = RunOptions {
        validate,
        repeat: a.repeat,
        reference_seconds: (a.reference > 0.0).then_some(a.reference),
    };
    let report: BenchReport = problems::run_with(&set, &config, &options)?;
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let name = match &a.moveit {
            Some(dir) => dir.display().to_string(),
            None => a
                .set
                .to_possible_value()
                .map_or_else(|| format!("{:?}", a.set), |v| v.get_name().to_string()),
        };
        for (set, r) in &report.sets {
            print_report(set, r, validate, false);
            println!();
        }
        print_report(
            &if report.sets.is_empty() {
                name
            } else {
                format!("all of {name}")
            },
            &report,
            validate,
            true,
        );
        if a.reference > 0.0 {
            println!(
                "solvable (the reference search solves them) {}: solved {:.1} % of them; unsolvable {:?}",
                report.solvable,
                100.0 * report.success_rate_solvable,
                report.unsolvable
            );
        }
    }
    Ok(if report.invalid_paths > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

/// `evade bench rtde`.
#[derive(Args, Debug)]
pub struct BenchRtdeArgs {
    /// Controller RTDE address; without it an in-process simulated controller is started.
    #[arg(long)]
    rtde: Option<String>,
    /// Output frequency, Hz.
    #[arg(long, default_value_t = 500.0)]
    frequency: f64,
    /// Streaming duration, seconds.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Register write→read round trips.
    #[arg(long, default_value_t = 1000)]
    round_trips: usize,
    /// Input integer register used for the round trips.
    #[arg(long, default_value_t = 20)]
    register: u32,
}

fn bench_rtde(a: &BenchRtdeArgs) -> Result<ExitCode> {
    if !(a.frequency.is_finite() && a.frequency > 0.0) {
        bail!("--frequency {} must be positive", a.frequency);
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        bail!("--seconds {} must be positive", a.seconds);
    }
    let mut sim = None;
    let addr = match &a.rtde {
        Some(addr) => addr.clone(),
        None => {
            let config = evade_ursim::Config::for_tests().with_rate(a.frequency);
            let handle = evade_ursim::run(config, evade_ursim::Shutdown::new())
                .context("starting the simulated controller")?;
            let addr = handle.ports().rtde.to_string();
            sim = Some(handle);
            addr
        }
    };
    eprintln!(
        "RTDE receive at {} Hz for {} s against {addr}",
        a.frequency, a.seconds
    );
    let recv = evade_ur::bench::receive(addr.as_str(), a.frequency, a.seconds)
        .with_context(|| format!("RTDE receive benchmark against {addr}"))?;
    eprintln!("register round trips: {}", a.round_trips);
    let lat =
        evade_ur::bench::register_round_trip(addr.as_str(), a.frequency, a.register, a.round_trips)
            .with_context(|| format!("register round trip benchmark against {addr}"))?;
    drop(sim);
    let out = serde_json::json!({
        "controller": addr,
        "simulated": a.rtde.is_none(),
        "receive": {
            "frequency_hz": recv.frequency,
            "seconds": recv.seconds,
            "received": recv.received,
            "expected": recv.expected,
            "skipped": recv.skipped,
            "unread": recv.unread,
            "max_gap_ms": recv.max_gap_ms,
            "rate_hz": recv.rate,
        },
        "register_round_trip": {
            "count": lat.count,
            "median_ms": lat.median_ms,
            "p99_ms": lat.p99_ms,
            "min_ms": lat.min_ms,
            "max_ms": lat.max_ms,
        },
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(if recv.skipped == 0 && recv.unread == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
