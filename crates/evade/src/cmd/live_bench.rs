//! `evade bench live`: the live loop's latency, frame by frame, on a scripted scene.
//!
//! Episodes of the moving-obstacle scene (validation 1 and a forearm-sized cylinder crossing
//! the cell on a seeded line that misses the arm at its start and goal, as the loop's tests
//! draw them) run against the simulated controller until at least `--frames` frames have gone
//! through the loop; the simulated camera renders at the arm's actual joints at `--rate` Hz (its render thread
//! shares the cores with the loop, as a camera driver would). Printed: p50 / p99 of every
//! stage, of frame → decision and of frame → stop command, with the CNN running beside the
//! loop unless `--no-cnn`. `--scene FILE` plays a scene file's `[[script]]` instead (its
//! cell, start and goal; every episode the same script).

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use evade_camera::scenario::{default_camera, validation_1};
use evade_camera::sim_source::{ScriptedObject, SimCamera, SimCameraConfig};
use evade_geometry::{Object, RobotBody, Shape};
use evade_kinematics::{Arm, Pose};
use evade_planner::Goal;
use evade_ur::execute::{Endpoints, ExecuteOptions, Method, RobotLink};
use evade_ur::script::{ServojLayout, ServojParams};
use evade_vision::PerceptionConfig;
use glam::DVec3;
use rand::{Rng, SeedableRng};

use crate::pipeline::MotionConfig;

/// `evade bench live`.
#[derive(Args, Debug)]
pub struct BenchLiveArgs {
    /// Frames to put through the loop (over as many episodes as that takes).
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Simulated camera rate, Hz.
    #[arg(long, default_value_t = 30.0)]
    rate: f64,
    /// Camera at 960×540 (default 480×270).
    #[arg(long)]
    half_resolution: bool,
    /// Without the CNN beside the loop.
    #[arg(long)]
    no_cnn: bool,
    /// Do not move the arm to look at remembered space it hides (see `evade_live::uncover`).
    #[arg(long)]
    no_look: bool,
    /// The CNN at normal priority, competing with the frame thread (default: background).
    #[arg(long)]
    cnn_normal_priority: bool,
    /// Seed of the obstacle lines.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// A scene file whose `[[script]]` objects every episode plays (its cell is the simulated
    /// controller's ground truth, its start and goal the motion's), instead of validation 1
    /// with a forearm on a seeded line.
    #[arg(long, value_name = "FILE")]
    scene: Option<std::path::PathBuf>,
}

/// Runs `evade bench live`.
pub fn bench_live(a: &BenchLiveArgs) -> Result<ExitCode> {
    let (cell, scene_script) = match &a.scene {
        Some(path) => {
            let loaded = evade_camera::script::load_scene_with_script(&path.display().to_string())
                .map_err(|e| anyhow!("--scene: {e}"))?;
            if loaded.script.is_empty() {
                bail!(
                    "--scene {}: the scene has no [[script]] objects (nothing would move or appear)",
                    path.display()
                );
            }
            (loaded.scene, Some(loaded.script))
        }
        None => (validation_1(), None),
    };
    let goal = cell.goal.ok_or_else(|| anyhow!("the scene has no goal"))?;
    let arm = Arm::new(cell.robot.model.clone(), cell.robot.tcp);
    let body = RobotBody::from_spec(&cell.robot).context("robot body")?;
    let segmenter = if a.no_cnn {
        None
    } else {
        Some(evade_seg::Segmenter::embedded().context("loading the segmentation weights")?)
    };
    let camera = if a.half_resolution {
        default_camera(true)
    } else {
        default_camera(true).half()
    };
    let mut timings = Vec::new();
    let mut cnn_ages = Vec::new();
    let mut episodes = 0u64;
    let (mut reached, mut safe) = (0, 0);
    while timings.len() < a.frames {
        let mut rng = rand::rngs::StdRng::seed_from_u64(a.seed.wrapping_add(episodes));
        episodes += 1;
        // A line through the arm's working area that misses the arm at its start and goal
        // (pedestal included) with 5 cm to spare, as the moving-obstacle test draws them.
        let start = cell
            .start
            .ok_or_else(|| anyhow!("the scene has no start"))?;
        let (script, what) = match &scene_script {
            Some(script) => (script.clone(), "the scene's script".to_string()),
            None => {
                let (script, speed) = forearm_line(&mut rng, &body, start, goal);
                (script, format!("forearm at {speed:.2} m/s"))
            }
        };
        let config = evade_ursim::Config {
            rtde_port: 0,
            dashboard_port: 0,
            primary_port: 0,
            secondary_port: 0,
            ..evade_ursim::Config::default()
        }
        .with_scene(cell.clone());
        let handle = evade_ursim::run(config, evade_ursim::Shutdown::new())
            .context("starting the simulated controller")?;
        let p = handle.ports();
        let endpoints = Endpoints {
            rtde: p.rtde,
            script: p.primary,
            dashboard: Some(p.dashboard),
        };
        let mut link =
            RobotLink::connect(&endpoints, ServojLayout::default(), Duration::from_secs(5))
                .map_err(|e| anyhow!("connecting: {e}"))?;
        let clock = evade_live::Clock::start();
        let mut camera_config = SimCameraConfig::new(camera.clone());
        camera_config.rate_hz = a.rate;
        let reader = evade_live::history::rtde_joint_reader(endpoints.rtde)?;
        let mut source =
            SimCamera::start(cell.clone(), script, camera_config, clock.origin(), reader)
                .map_err(|e| anyhow!("camera: {e}"))?;
        let motion = MotionConfig::default();
        let perception = PerceptionConfig::default();
        let method = Method::Servoj {
            params: ServojParams::default(),
        };
        let execute = ExecuteOptions::default();
        let inputs = evade_live::LiveInputs {
            cell: &cell,
            arm: &arm,
            body: &body,
            motion: &motion,
            perception: &perception,
            segmenter: segmenter.as_ref(),
            method: &method,
            execute: &execute,
            endpoints: &endpoints,
            clock,
            first: None,
        };
        let live = evade_live::LiveConfig {
            cnn: segmenter.is_some(),
            cnn_background: !a.cnn_normal_priority,
            look_around: !a.no_look,
            keep_last_frame: false,
            ..evade_live::LiveConfig::default()
        };
        let outcome =
            evade_live::run_live(&mut link, &mut source, &Goal::Joints(goal), &inputs, &live)?;
        drop(source);
        match outcome.ending {
            evade_live::Ending::GoalReached => reached += 1,
            _ => safe += 1,
        }
        let looks = outcome
            .events
            .iter()
            .filter(|e| matches!(e.kind, evade_live::EventKind::Look { .. }))
            .count();
        eprintln!(
            "episode {episodes}: {what}, {:?}, {} frames, {} stops, {looks} moves to look",
            outcome.ending,
            outcome.timings.len(),
            outcome.stops
        );
        timings.extend(outcome.timings);
        cnn_ages.extend(outcome.cnn_ages);
        handle.stop();
    }
    let summary = evade_live::LatencySummary::of(&timings, &cnn_ages);
    println!(
        "evade bench live: {} frames over {episodes} episodes ({reached} reached the goal, {safe} ended in a safe stop), {}×{} camera at {} Hz, CNN {}",
        timings.len(),
        camera.width,
        camera.height,
        a.rate,
        match (&segmenter, a.cnn_normal_priority) {
            (None, _) => "off".to_string(),
            (Some(_), normal) => format!(
                "running concurrently at {} priority ({} results)",
                if normal { "normal" } else { "background" },
                cnn_ages.len()
            ),
        }
    );
    println!(
        "CPU: {} (shared with other work when measured)",
        evade_live::latency::cpu_model()
    );
    for line in summary.lines() {
        println!("  {line}");
    }
    println!(
        "targets: frame → decision p99 ≤ 33 ms: {:.1} ms; frame → stop command p99 ≤ 50 ms: {:.1} ms (n = {})",
        summary.frame_to_decision.p99 * 1e3,
        summary.frame_to_stop.p99 * 1e3,
        summary.frame_to_stop.n
    );
    Ok(ExitCode::SUCCESS)
}

/// A forearm-sized cylinder (r 4.5 cm, 30 cm) crossing the cell on a seeded line through the
/// arm's working area that misses the arm at `start` and `goal` (pedestal included) with 5 cm
/// to spare, as the moving-obstacle test draws them; its speed.
fn forearm_line(
    rng: &mut rand::rngs::StdRng,
    body: &RobotBody,
    start: evade_kinematics::Joints,
    goal: evade_kinematics::Joints,
) -> (Vec<ScriptedObject>, f64) {
    let (dir, through, speed) = loop {
        let angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let dir = DVec3::new(angle.cos(), angle.sin(), 0.0);
        let through = DVec3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(0.1..0.4),
            0.14,
        );
        let speed = rng.random_range(0.25..1.0);
        let crossing = evade_live::contacts::Crossing {
            from: through - dir * 0.8,
            dir,
            length: 1.6,
            radius: 0.045,
            height: 0.30,
        };
        if crossing.misses(body, &[start, goal], 0.05) {
            break (dir, through, speed);
        }
    };
    let script = vec![ScriptedObject {
        object: Object {
            name: "forearm".into(),
            shape: Shape::Cylinder {
                radius: 0.045,
                height: 0.30,
            },
            pose: Pose::from_translation(through - dir * 0.8),
            label: Some("unknown".into()),
            color: Some([70, 110, 200]),
        },
        appear_s: 0.5,
        leave_s: Some(0.5 + 1.6 / speed),
        velocity: dir * speed,
    }];
    (script, speed)
}
