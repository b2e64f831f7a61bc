//! `evade`: the command-line front end. Glue only: it parses and validates flags, calls the
//! library crates and prints JSON (for scripts) or tables (for people). See ARCHITECTURE.md.

mod cmd;
mod pipeline;
mod recording;
#[cfg(feature = "rerun")]
mod rerun;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Vision-based obstacle avoidance for Universal Robots arms.
#[derive(Parser)]
#[command(name = "evade", version, about, long_about = None)]
struct Cli {
    /// Log filter for stderr (`error`, `warn`, `info`, `debug`, `trace`, or a tracing filter).
    #[arg(long, global = true, default_value = "warn")]
    log: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Forward kinematics: TCP pose of joint angles (JSON on stdout).
    Fk(cmd::kin::FkArgs),
    /// Inverse kinematics: every joint solution of a TCP pose (JSON on stdout).
    Ik(cmd::kin::IkArgs),
    /// Plan a collision-free, time-parameterised motion (JSON on stdout or --out).
    Plan(cmd::plan::PlanArgs),
    /// Check a joint path against a scene (exit 1 and the first collision if invalid).
    Check(cmd::plan::CheckArgs),
    /// Benchmarks (one thread).
    #[command(subcommand)]
    Bench(cmd::bench::BenchCommand),
    /// Semantic segmentation (DeepLab v3+): train, eval, predict.
    #[command(subcommand)]
    Seg(cmd::seg::SegCommand),
    /// The simulated cell: RGB-D camera renders and datasets (`render`, `dataset`).
    #[command(subcommand)]
    Sim(cmd::sim::SimCommand),
    /// Scene files: print the built-in seed cell, check a scene.
    #[command(subcommand)]
    Scene(cmd::scene::SceneCommand),
    /// The robot's collision model: spheres at joint angles (JSON on stdout).
    #[command(subcommand)]
    Robot(cmd::robot::RobotCommand),
    /// Perception: an RGB-D frame directory to obstacles in the robot base frame.
    Perceive(cmd::perceive::PerceiveArgs),
    /// Estimate the camera's `camera_to_base` from a frame of the robot at known joints.
    Calibrate(cmd::perceive::CalibrateArgs),
    /// Perception against the ground truth of simulated frames: known cylinders' centre and
    /// size errors, unknown objects' covered volume, obstacles where there is none.
    PerceiveEval(cmd::perceive::PerceiveEvalArgs),
    /// The whole system on the embedded default: simulated cell, camera and controller; the
    /// seed's three validation scenes plus one where an object appears mid-motion.
    Demo(cmd::demo::DemoArgs),
    /// The pipeline against real frames and a real robot (or the simulators), from one TOML
    /// configuration.
    Run(cmd::run::RunArgs),
    /// Print or check the configuration of `evade run`.
    Config(cmd::run::ConfigArgs),
    /// ROS 2 bags (MCAP): `info` lists topics, types, counts and rates.
    #[command(subcommand)]
    Bag(cmd::bag::BagCommand),
    // Further subcommands are added below, one variant each (keep this comment last).
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let filter = tracing_subscriber::EnvFilter::try_new(&cli.log)
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    let result = match &cli.command {
        Command::Fk(a) => cmd::kin::fk(a),
        Command::Demo(a) => cmd::demo::demo(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Config(a) => cmd::run::config(a),
        Command::Ik(a) => cmd::kin::ik(a),
        Command::Plan(a) => cmd::plan::plan_cmd(a),
        Command::Check(a) => cmd::plan::check_cmd(a),
        Command::Bench(c) => cmd::bench::bench(c),
        Command::Seg(c) => cmd::seg::seg(c),
        Command::Sim(c) => cmd::sim::sim(c),
        Command::Scene(c) => cmd::scene::scene(c),
        Command::Robot(c) => cmd::robot::robot(c),
        Command::Perceive(a) => cmd::perceive::perceive_cmd(a),
        Command::Calibrate(a) => cmd::perceive::calibrate_cmd(a),
        Command::PerceiveEval(a) => cmd::perceive::perceive_eval_cmd(a),
        Command::Bag(c) => cmd::bag::bag(c),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
