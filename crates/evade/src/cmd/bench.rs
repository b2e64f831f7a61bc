//! `evade bench`: benchmarks on one thread. `evade bench plan` runs a planning problem set
//! and prints the success rate and min/median/p95/max of planning, simplification and total
//! time.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand, ValueEnum};
use evade_geometry::UrdfSource;
use evade_kinematics::RobotModel;
use evade_planner::problems::{self, BenchReport, RunOptions, Summary};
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
    let set = match a.set {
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
    };
    let mut config = PlannerConfig::seeded(a.seed);
    config.termination = Termination::seconds(a.time_limit, u64::MAX);
    if a.repeat == 0 {
        bail!("--repeat must be at least 1");
    }
    if !(a.reference.is_finite() && a.reference >= 0.0) {
        bail!(
            "--reference {} must be a number of seconds ≥ 0",
            a.reference
        );
    }
    let options = RunOptions {
        validate: a.validate,
        repeat: a.repeat,
        reference_seconds: (a.reference > 0.0).then_some(a.reference),
    };
    let report: BenchReport = problems::run_with(&set, &config, &options)?;
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "set {}: {} problems, solved {} ({:.1} %), direct {}, mean collision checks {:.0}{}",
            a.set
                .to_possible_value()
                .map_or_else(|| format!("{:?}", a.set), |v| v.get_name().to_string()),
            report.problems,
            report.solved,
            100.0 * report.success_rate,
            report.direct,
            report.mean_collision_checks,
            if a.validate {
                format!(", invalid paths {}", report.invalid_paths)
            } else {
                String::new()
            }
        );
        if a.reference > 0.0 {
            println!(
                "solvable (the reference search solves them) {}: solved {:.1} % of them; unsolvable {:?}",
                report.solvable,
                100.0 * report.success_rate_solvable,
                report.unsolvable
            );
        }
        println!(
            "{:<14}{:>10}{:>10}{:>10}{:>12}",
            "µs", "min", "median", "p95", "max"
        );
        println!("{}", row("plan", &report.plan_us));
        println!("{}", row("simplify", &report.simplify_us));
        println!("{}", row("total", &report.total_us));
        for (name, e) in report.failures.iter().take(10) {
            println!("unsolved {name}: {e}");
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
