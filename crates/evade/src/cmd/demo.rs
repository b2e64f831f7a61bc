//! `evade demo`: the whole system on the embedded default.
//!
//! For each of the seed's validation scenes (1: no obstacles, 2: the two known cylinders,
//! 3: both plus an unknown object hiding the base) and a fourth where an object appears
//! mid-motion, it starts the simulated controller on loopback **with the ground-truth scene
//! loaded** (any contact raises a protective stop and counts as a collision), renders the
//! camera frame at the robot's actual joints (read over RTDE), perceives, plans in the
//! perceived scene, validates, executes over RTDE/URScript with monitoring, and writes
//! `report/index.html` + `report/summary.json`. Scenes 4 and 5 (a box put down on the path,
//! an object crossing it) and every `--scene FILE` with a `[[script]]` run through the live
//! loop (`evade_live::run_live`), whose timeline (first sightings, stops, replans) goes into
//! the report. Scene 4's box is placed where the loop's own world model leaves a replan
//! (`evade_live::scene4::Placement`).
//!
//! `--record DIR` writes one ROS 2 bag per scene, `DIR/NAME.mcap`: a live-loop scene's is the
//! loop's recording (every frame, joint states, obstacles per frame, paths, events; see
//! `evade_live::record`); scenes 1–3 hold their one perceived frame, its obstacles, the path
//! sent and how the scene ended. Built with the feature `rerun`, the same goes to a rerun
//! recording beside each bag, `DIR/sceneN.rrd`, and `--spawn`/`--connect ADDR` stream every
//! scene to a rerun viewer (`crate::rerun`).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use evade_camera::scenario::{
    default_camera, render_scene, validation_1, validation_2, validation_3,
};
use evade_camera::sim_source::{ScriptedObject, SimCamera, SimCameraConfig};
use evade_camera::{CameraInfo, Frame, RenderOptions};
use evade_geometry::{Object, RobotBody, Scene, Shape};
use evade_kinematics::{Arm, Joints, Pose};
use evade_live::scene4::{APPEAR_FRACTION, Eyes, Placement};
use evade_planner::Goal;
use evade_report::{
    Figure, JointLimits, LatencyBudget, LatencyStage, ReportPage, SceneSection, SceneSummary,
    StageKind, TimelineEntry, TimingStage, TrajectoryData,
};
use evade_seg::Segmenter;
use evade_ur::execute::{Endpoints, ExecuteOptions, ExecutionReport, Method, RobotLink};
use evade_ur::script::{ServojLayout, ServojParams};
use evade_vision::PerceptionConfig;
use glam::{DMat3, DVec3};

use crate::pipeline::{self, MotionConfig, Perceived};

/// `evade demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Directory for index.html, summary.json and the pictures.
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
    /// Skip the CNN: classify pixels by the seed's colour search (geometry does the rest).
    #[arg(long)]
    pub no_cnn: bool,
    /// Perception configuration (JSON, or TOML for a `.toml` file; missing fields take their
    /// defaults), as `evade perceive --config` reads it: e.g. the known objects (`known`:
    /// name, class id, shape, size, colour model), which the colour recogniser and the CNN's
    /// size check of every scene then use.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Render 1920×1080 frames instead of 960×540.
    #[arg(long)]
    pub full_resolution: bool,
    /// Fraction of the joint speed and acceleration limits to use.
    #[arg(long, default_value_t = 0.5)]
    pub speed_scale: f64,
    /// Seed of the camera noise and the planner.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run only these scenes (comma separated: scene1,…,scene5). Default: all five (scene4:
    /// an object appears mid-motion; scene5: an object crosses the path; evade stops and
    /// replans).
    #[arg(long, value_delimiter = ',')]
    pub scenes: Option<Vec<String>>,
    /// Also run this scene file (its start and goal; the objects of its `[[script]]` section
    /// appear, move and leave while the live loop drives the arm; see `evade_camera::script`).
    /// Its objects are the simulator's ground truth; the scripted ones are counted apart.
    /// Repeatable; the scene is named after the file.
    #[arg(long, value_name = "FILE")]
    pub scene: Vec<PathBuf>,
    /// Record each scene as a ROS 2 bag, DIR/sceneN.mcap (created if missing; its parent
    /// must exist), and, built with `--features rerun`, as a rerun recording DIR/sceneN.rrd.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Stream every scene to a rerun viewer started now (`rerun` on PATH: `pip install
    /// rerun-sdk`); built with `--features rerun`.
    #[arg(long)]
    pub spawn: bool,
    /// Stream every scene to the rerun viewer at `HOST:PORT` on this machine; built with
    /// `--features rerun`.
    #[arg(long, value_name = "ADDR")]
    pub connect: Option<String>,
}

/// Everything one scene produced.
struct SceneOutcome {
    section: SceneSection,
    latency: Vec<LatencyStage>,
    passed: bool,
}

/// Runs `evade demo`.
pub fn demo(args: &DemoArgs) -> Result<ExitCode> {
    let motion = MotionConfig {
        speed_scale: args.speed_scale,
        seed: args.seed,
        ..MotionConfig::default()
    };
    motion.validate()?;
    // A wrong configuration is refused before anything starts.
    let perception = match &args.config {
        Some(path) => PerceptionConfig::load(path).context("--config")?,
        None => PerceptionConfig::default(),
    };
    let viewer = crate::recording::Targets::default()
        .with_viewer(args.spawn, args.connect.as_deref())?
        .viewer;
    if let Some(dir) = &args.record {
        if dir.exists() && !dir.is_dir() {
            bail!("--record {}: not a directory", dir.display());
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--record {}: cannot create the directory", dir.display()))?;
        super::run::check_record_path(&dir.join("scene1.mcap"), None)?;
    }
    let segmenter = if args.no_cnn {
        None
    } else {
        Some(Segmenter::embedded().context("loading the shipped segmentation weights")?)
    };
    let scenes: Vec<(String, String, Scene, Vec<ScriptedObject>)> = vec![
        (
            "scene1".to_string(),
            "Validation 1: no obstacles — the path is mostly a base rotation.".to_string(),
            validation_1(),
            Vec::new(),
        ),
        (
            "scene2".to_string(),
            "Validation 2: the orange (obj1) and red (obj2) cylinders stand between start and goal.".to_string(),
            validation_2(),
            Vec::new(),
        ),
        (
            "scene3".to_string(),
            "Validation 3: both cylinders plus an object the segmenter was never taught, which also hides the robot base from the camera (the seed system hit it).".to_string(),
            validation_3(),
            Vec::new(),
        ),
        (
            "scene4".to_string(),
            "Reacting to change: validation 2, and a box is put down on the remaining path while the robot moves; evade stops and replans from where it stopped.".to_string(),
            validation_2(),
            Vec::new(),
        ),
        (
            "scene5".to_string(),
            "A moving obstacle: validation 1, and a forearm-sized cylinder crosses the path at 0.5 m/s while the robot moves; the live loop stops before it reaches the path, waits, replans and resumes.".to_string(),
            validation_1(),
            Vec::new(),
        ),
    ];
    if let Some(only) = &args.scenes
        && let Some(unknown) = only
            .iter()
            .find(|n| !scenes.iter().any(|(s, _, _, _)| s == *n))
    {
        bail!("--scenes: unknown scene `{unknown}` (scene1, scene2, scene3, scene4, scene5)");
    }
    let mut scenes: Vec<(String, String, Scene, Vec<ScriptedObject>)> = scenes
        .into_iter()
        .filter(|(name, _, _, _)| match &args.scenes {
            Some(only) => only.iter().any(|s| s == name),
            None => args.scene.is_empty(),
        })
        .collect();
    for path in &args.scene {
        let loaded = evade_camera::script::load_scene_with_script(&path.display().to_string())
            .map_err(|e| anyhow!("--scene: {e}"))?;
        let name = path
            .file_stem()
            .map_or_else(|| "scene".to_string(), |s| s.to_string_lossy().into_owned());
        if scenes.iter().any(|(n, ..)| *n == name)
            || ["scene1", "scene2", "scene3", "scene4", "scene5"].contains(&name.as_str())
        {
            bail!(
                "--scene {}: the name `{name}` is taken (a built-in scene or another file); rename the file",
                path.display()
            );
        }
        let description = format!(
            "{}: {} objects in the cell, {} on the script{}",
            path.display(),
            loaded.scene.objects.len(),
            loaded.script.len(),
            if loaded.script.is_empty() {
                " (perceived once, planned, executed)"
            } else {
                " (the live loop drives the arm)"
            }
        );
        scenes.push((name, description, loaded.scene, loaded.script));
    }
    let camera = default_camera(!args.full_resolution);
    let mut sections = Vec::new();
    let mut latency_rows = Vec::new();
    let mut all_passed = true;
    eprintln!(
        "evade demo: {} scenes, {}×{} camera, recogniser {}",
        scenes.len(),
        camera.width,
        camera.height,
        if segmenter.is_some() {
            "DeepLab v3+ (CNN)"
        } else {
            "colour search"
        }
    );
    for (name, description, truth, script) in scenes {
        let dynamic = match name.as_str() {
            "scene4" => Dynamic::AppearingBox,
            "scene5" => Dynamic::MovingForearm,
            _ if !script.is_empty() => Dynamic::Scripted(script),
            _ => Dynamic::Static,
        };
        let mut live_latency = Vec::new();
        let record = crate::recording::Targets {
            viewer: viewer.clone(),
            ..match &args.record {
                Some(dir) => crate::recording::Targets::in_dir(dir, &name),
                None => crate::recording::Targets::default(),
            }
        };
        let record = (!record.is_empty()).then_some(record);
        let result = run_scene(
            &name,
            &description,
            &truth,
            dynamic,
            &camera,
            segmenter.as_ref(),
            &perception,
            &motion,
            args.seed,
            &mut live_latency,
            record.as_ref(),
        );
        if !live_latency.is_empty() {
            println!(
                "{name}: live loop latency per frame ({}; machine shared with other work):",
                evade_live::latency::cpu_model()
            );
            for line in &live_latency {
                println!("  {line}");
            }
        }
        let outcome = match result {
            Ok(o) => o,
            Err(e) => {
                eprintln!("{name}: FAILED: {e:#}");
                let mut section = SceneSection::new(SceneSummary {
                    name: name.clone(),
                    obstacles_known: 0,
                    obstacles_unknown: 0,
                    plan_us: 0,
                    path_length_rad: 0.0,
                    execution_s: 0.0,
                    max_tracking_error_rad: 0.0,
                    collisions: 0,
                    executed: false,
                    replanned: false,
                    safe_stop: false,
                });
                section.description = description.to_string();
                section.notes.push(format!("the scene failed: {e:#}"));
                SceneOutcome {
                    section,
                    latency: Vec::new(),
                    passed: false,
                }
            }
        };
        all_passed &= outcome.passed;
        if !outcome.latency.is_empty() {
            latency_rows.push(outcome.latency.clone());
        }
        sections.push(outcome.section);
    }
    print_table(&sections);
    let model = validation_2().robot.model;
    let latency = latency_budget(&latency_rows, segmenter.is_some());
    for budget in &latency {
        let stages: Vec<String> = budget
            .stages
            .iter()
            .map(|s| format!("{} {:.1} ms", s.name, s.seconds * 1e3))
            .collect();
        println!(
            "latency, {} ({}): {}; total {:.1} ms (target {:.0} ms)",
            budget.name,
            budget.note,
            stages.join(", "),
            budget.total_s() * 1e3,
            budget.target_s * 1e3
        );
    }
    let page = ReportPage {
        title: "evade demo".into(),
        subtitle: format!(
            "UR3 (simulated controller on loopback), {}×{} simulated RGB-D camera, {}",
            camera.width,
            camera.height,
            if segmenter.is_some() {
                "CNN segmentation"
            } else {
                "colour search"
            }
        ),
        scenes: sections,
        latency,
        limits: Some(JointLimits {
            position: model.position_limits,
            speed: model.max_speed,
        }),
    };
    let written = evade_report::write_report(&args.out, &page).context("writing the report")?;
    println!("report: {}", written.index.display());
    println!("summary: {}", written.summary.display());
    if !all_passed {
        eprintln!("error: at least one scene did not pass (see the table)");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn latency_budget(rows: &[Vec<LatencyStage>], cnn: bool) -> Vec<LatencyBudget> {
    if rows.is_empty() {
        return Vec::new();
    }
    let stages = rows[0]
        .iter()
        .enumerate()
        .map(|(i, s)| LatencyStage {
            name: s.name.clone(),
            seconds: median(
                rows.iter()
                    .filter_map(|r| r.get(i).map(|x| x.seconds))
                    .collect(),
            ),
        })
        .collect();
    vec![LatencyBudget {
        name: if cnn {
            "with the CNN".into()
        } else {
            "colour search (no CNN)".into()
        },
        stages,
        target_s: 0.200,
        note: format!("median over {} scenes of this run", rows.len()),
    }]
}

fn print_table(sections: &[SceneSection]) {
    println!(
        "{:<8} {:>7} {:>8} {:>10} {:>9} {:>10} {:>12} {:>10} {:>8} {:>8}",
        "scene",
        "known",
        "unknown",
        "plan_us",
        "path_rad",
        "exec_s",
        "max_track",
        "collisions",
        "executed",
        "replan"
    );
    for s in sections {
        let m = &s.summary;
        println!(
            "{:<8} {:>7} {:>8} {:>10} {:>9.3} {:>10.2} {:>12.5} {:>10} {:>8} {:>8}",
            m.name,
            m.obstacles_known,
            m.obstacles_unknown,
            m.plan_us,
            m.path_length_rad,
            m.execution_s,
            m.max_tracking_error_rad,
            m.collisions,
            m.executed,
            m.replanned
        );
    }
}

/// A camera pose looking from `eye` at `target` (OpenCV axes: x right, y down, z forward).
fn look_at(eye: DVec3, target: DVec3) -> Pose {
    let z = (target - eye).normalize();
    let x = z.cross(DVec3::Z).normalize();
    let y = z.cross(x);
    Pose::new(DMat3::from_cols(x, y, z), eye)
}

fn to_report_image(image: &evade_camera::RgbImage) -> Result<evade_report::RgbImage> {
    evade_report::RgbImage::from_rgb(
        image.width as usize,
        image.height as usize,
        image.data.clone(),
    )
    .map_err(|e| anyhow!("{e}"))
}

struct Sim {
    handle: evade_ursim::Handle,
    link: RobotLink,
}

fn start_sim(truth: &Scene, start: &Joints) -> Result<Sim> {
    let config = evade_ursim::Config {
        model: truth.robot.model.clone(),
        flange_from_tcp: truth.robot.tcp,
        rtde_port: 0,
        dashboard_port: 0,
        primary_port: 0,
        secondary_port: 0,
        initial_q: *start,
        scene: Some(truth.clone()),
        ..evade_ursim::Config::default()
    };
    let handle = evade_ursim::run(config, evade_ursim::Shutdown::new())
        .context("starting the simulated controller")?;
    let ports = handle.ports();
    let endpoints = Endpoints {
        rtde: ports.rtde,
        script: ports.primary,
        dashboard: Some(ports.dashboard),
    };
    let link = RobotLink::connect(&endpoints, ServojLayout::default(), Duration::from_secs(5))
        .map_err(|e| anyhow!("connecting to the simulated controller: {e}"))?;
    Ok(Sim { handle, link })
}

fn servoj_method() -> Method {
    Method::Servoj {
        params: ServojParams::default(),
    }
}

#[allow(clippy::too_many_arguments)]
fn run_scene(
    name: &str,
    description: &str,
    truth: &Scene,
    dynamic: Dynamic,
    camera: &CameraInfo,
    segmenter: Option<&Segmenter>,
    perception: &PerceptionConfig,
    motion: &MotionConfig,
    seed: u64,
    live_latency: &mut Vec<String>,
    record: Option<&crate::recording::Targets>,
) -> Result<SceneOutcome> {
    let start = truth.start.ok_or_else(|| anyhow!("scene has no start"))?;
    let goal = truth.goal.ok_or_else(|| anyhow!("scene has no goal"))?;
    let arm = Arm::new(truth.robot.model.clone(), truth.robot.tcp);
    let body = RobotBody::from_spec(&truth.robot).context("robot body")?;
    let mut notes = Vec::new();

    // The object of scene 4 is physically there from the start (the simulator checks it all
    // along) but the camera only sees it once the robot has moved: place it where the first
    // plan passes late.
    let mut physical = truth.clone();

    // 1. Capture at the robot's actual joints.
    let mut sim = start_sim(truth, &start)?;
    let q_now = pipeline::read_joints(&sim.link)?;
    let t_frame = Instant::now();
    let (frame, _) = render_scene(
        name,
        Some(seed),
        truth,
        &q_now,
        camera,
        &RenderOptions::kinect_v2(seed),
    );
    let render_s = t_frame.elapsed().as_secs_f64();

    // 2. Perceive → 3. scene → 4. plan → 5. validate.
    let static_cell = pipeline::static_objects(truth);
    let perceived = pipeline::perceive(&frame, &q_now, &body, &static_cell, segmenter, perception)?;
    let t_plan = Instant::now();
    let scene =
        pipeline::planning_scene(truth, &perceived.obstacles, &body, &q_now, motion.padding);
    let world = pipeline::world(&scene, motion.padding)?;
    let mut planned = pipeline::plan_motion(&world, &arm, &q_now, &Goal::Joints(goal), motion)?;
    let plan_s = t_plan.elapsed().as_secs_f64();
    let t_validate = Instant::now();
    let mut validated = pipeline::validate(planned.trajectory.clone(), &arm, &world)?;
    let validate_s = t_validate.elapsed().as_secs_f64();
    let mut latency = Vec::new();
    if segmenter.is_some() {
        latency.push(LatencyStage {
            name: "CNN segmentation".into(),
            seconds: perceived.segmentation_s,
        });
    }
    latency.extend([
        LatencyStage {
            name: "frame → obstacles (geometry)".into(),
            seconds: perceived.total_s - perceived.segmentation_s,
        },
        LatencyStage {
            name: "obstacles → plan (scene, world, RRT-Connect, simplify, timing)".into(),
            seconds: plan_s,
        },
        LatencyStage {
            name: "plan → first motion command (validation)".into(),
            seconds: validate_s,
        },
    ]);
    let found = check_found(truth, &perceived);
    for miss in &found {
        notes.push(format!("not found by perception: {miss}"));
    }

    let mut figures = Vec::new();
    let mut script: Vec<ScriptedObject> = Vec::new();
    let live_config = live_config(segmenter, &dynamic);
    match &dynamic {
        Dynamic::Static => {}
        Dynamic::AppearingBox => {
            let watching = live_camera(camera);
            let eyes = Eyes::new(truth, &watching, &body, segmenter, motion.padding);
            let placement = Placement {
                eyes: &eyes,
                arm: &arm,
                motion,
                seed,
                live: &live_config,
            };
            // The scene is built for the path: when this path leaves no place where the box
            // blocks it late and the loop's world still allows a replan (see
            // `Placement::place`), the scene takes the path of the next planner seeds.
            let mut placed = placement.place(&planned.trajectory.q);
            for attempt in 1..=4u64 {
                if placed.is_ok() {
                    break;
                }
                let other = MotionConfig {
                    seed: motion.seed.wrapping_add(attempt),
                    ..motion.clone()
                };
                planned = pipeline::plan_motion(&world, &arm, &q_now, &Goal::Joints(goal), &other)?;
                validated = pipeline::validate(planned.trajectory.clone(), &arm, &world)?;
                placed = placement.place(&planned.trajectory.q);
                if placed.is_ok() {
                    notes.push(format!(
                        "scene built on the path of planner seed {} (the first seeds' paths left no place for the box)",
                        other.seed
                    ));
                }
            }
            let object = placed?;
            physical.objects.push(object.clone());
            // The box is physically there from the start (the simulator checks the arm
            // against it all along); the camera shows it from shortly after the motion starts.
            script.push(ScriptedObject {
                object,
                appear_s: BOX_APPEARS_AFTER_S + planned.trajectory.duration() * APPEAR_FRACTION,
                leave_s: None,
                velocity: DVec3::ZERO,
            });
            drop(sim);
            sim = start_sim(&physical, &q_now)?;
        }
        Dynamic::MovingForearm => {
            script.push(crossing_forearm(&arm, &planned.trajectory));
        }
        Dynamic::Scripted(from_file) => script.clone_from(from_file),
    }

    // 6. Execute (scenes 4 and 5 and scene files with a script: the live loop watches every
    // frame, stops and replans).
    let exec = if script.is_empty() {
        let report = pipeline::execute(
            &mut sim.link,
            &validated,
            &servoj_method(),
            &ExecuteOptions::default(),
        );
        Executed::new(
            report.map_err(anyhow::Error::from),
            false,
            planned.trajectory.clone(),
        )
    } else {
        live_execute(
            &mut sim,
            truth,
            script,
            &live_config,
            &arm,
            &body,
            motion,
            segmenter,
            perception,
            camera,
            (&planned.trajectory, &planned.plan.path.waypoints),
            &mut notes,
            &mut figures,
            live_latency,
            record.map(|r| (name, r)),
        )?
    };
    if let Some(targets) = record
        && dynamic == Dynamic::Static
    {
        let lines = record_one_shot(
            (name, targets),
            (&arm, &body),
            &frame,
            &q_now,
            &perceived,
            (&planned.trajectory, &planned.plan.path.waypoints),
            &exec,
        )?;
        notes.extend(lines);
    }
    let collisions = sim.handle.controller().collisions();
    if let Some(e) = &exec.error {
        notes.push(format!("execution: {e}"));
    }
    let executed = exec.report.is_some();
    let collisions = collisions + exec.script_contacts_moving;
    // Scene 5 passes with a safe stop too: a person's forearm may keep the path blocked, and
    // then a stopped arm with a clear message is the right end (no contact while moving).
    let finished = executed || (dynamic.may_stop_safely() && exec.safe_stop);
    if exec.safe_stop {
        notes.push("ended in a safe stop (a give-up rule), not at the goal".into());
    }
    let passed = finished && collisions == 0 && found.is_empty();
    let summary = SceneSummary {
        name: name.into(),
        obstacles_known: perceived.known(),
        obstacles_unknown: perceived.unknown(),
        plan_us: planned.plan.stats.plan_us.round() as u64,
        path_length_rad: pipeline::path_length(&planned.plan.path.waypoints),
        execution_s: exec.report.as_ref().map_or(0.0, |r| r.duration),
        max_tracking_error_rad: exec.report.as_ref().map_or(0.0, |r| r.max_deviation),
        collisions: collisions as usize,
        executed,
        replanned: exec.replanned,
        safe_stop: !executed && dynamic.may_stop_safely() && exec.safe_stop,
    };

    // Pictures.
    let mut section = SceneSection::new(summary);
    section.description = description.to_string();
    section.camera = Some(to_report_image(&frame.color)?);
    section.overlay = overlay(&frame, &perceived).ok();
    section.extra_figures = figures;
    section.ghosts = ghosts(&physical, &exec.trajectory.q).ok();
    section.trajectory = Some(TrajectoryData {
        t: exec.trajectory.t.clone(),
        q: exec.trajectory.q.clone(),
        qd: exec.trajectory.qd.clone(),
    });
    let t = &perceived.timings;
    section.timings = vec![
        stage("render (simulated camera)", render_s, StageKind::Other),
        stage(
            "segmentation (CNN)",
            perceived.segmentation_s,
            StageKind::Perception,
        ),
        stage(
            "back-project (into the base frame)",
            t.back_project,
            StageKind::Perception,
        ),
        stage(
            "voxel downsample",
            t.voxel_downsample,
            StageKind::Perception,
        ),
        stage("self-filter", t.self_filter, StageKind::Perception),
        stage("fitting", t.fitting, StageKind::Perception),
        stage("clustering", t.clustering, StageKind::Perception),
        stage("shadow volumes", t.shadow, StageKind::Perception),
        stage(
            "planning",
            planned.plan.stats.plan_us * 1e-6,
            StageKind::Planning,
        ),
        stage(
            "simplification",
            planned.plan.stats.simplify_us * 1e-6,
            StageKind::Planning,
        ),
        stage("validation", validate_s, StageKind::Planning),
        stage(
            "execution",
            exec.report.as_ref().map_or(0.0, |r| r.duration),
            StageKind::Execution,
        ),
    ];
    section.notes = notes;
    section.timeline = exec.timeline;
    eprintln!(
        "{name}: {} known + {} unknown obstacles, plan {:.0} µs, collisions {collisions}, {}",
        section.summary.obstacles_known,
        section.summary.obstacles_unknown,
        planned.plan.stats.plan_us,
        if passed { "ok" } else { "FAILED" }
    );
    sim.handle.stop();
    Ok(SceneOutcome {
        section,
        latency,
        passed,
    })
}

fn stage(name: &str, seconds: f64, kind: StageKind) -> TimingStage {
    TimingStage {
        name: name.into(),
        seconds: seconds.max(0.0),
        kind,
    }
}

/// Truth objects (not table/wall) that no perceived obstacle covers.
fn check_found(truth: &Scene, perceived: &Perceived) -> Vec<String> {
    truth
        .objects
        .iter()
        .filter(|o| {
            !o.label
                .as_deref()
                .is_some_and(|l| pipeline::STATIC_LABELS.contains(&l))
        })
        .filter(|o| {
            !perceived
                .obstacles
                .obstacles
                .iter()
                .any(|ob| ob.contains(o.pose.translation, 0.03))
        })
        .map(|o| o.name.clone())
        .collect()
}

fn overlay(frame: &Frame, perceived: &Perceived) -> Result<evade_report::RgbImage> {
    let cam = &frame.camera;
    let pinhole = evade_vision::colour_pinhole(cam);
    let img = evade_vision::overlay::render_overlay(
        &pinhole,
        &cam.base_from_camera,
        &frame.color.data,
        &perceived.pixel_classes,
        &perceived.obstacles.obstacles,
    )?;
    evade_report::RgbImage::from_rgb(img.width, img.height, img.data).map_err(|e| anyhow!("{e}"))
}

/// The path as ghosted arm poses, seen from above the front-right of the cell.
fn ghosts(scene: &Scene, q: &[Joints]) -> Result<evade_report::RgbImage> {
    let view = CameraInfo::kinect_v2(look_at(
        DVec3::new(0.9, 1.1, 0.9),
        DVec3::new(0.0, 0.15, 0.1),
    ))
    .half();
    let style = evade_report::GhostStyle::default();
    evade_report::render_ghosted_path(
        q,
        7,
        &style,
        |qi: &Joints| -> Result<evade_report::PoseView> {
            let (f, _) = render_scene("ghost", None, scene, qi, &view, &RenderOptions::exact());
            let labels = f
                .labels
                .as_ref()
                .ok_or_else(|| anyhow!("render without labels"))?;
            let mask = labels
                .data
                .iter()
                .map(|&c| c == evade_camera::labels::ROBOT_BASE || c == evade_camera::labels::ROBOT)
                .collect();
            evade_report::PoseView::new(to_report_image(&f.color)?, mask)
                .map_err(|e| anyhow!("{e}"))
        },
    )
    .map_err(|e| anyhow!("{e}"))
}

impl Executed {
    /// What an execution attempt of `trajectory` came to.
    fn new(
        result: Result<ExecutionReport>,
        replanned: bool,
        trajectory: evade_planner::Trajectory,
    ) -> Executed {
        match result {
            Ok(report) => Executed {
                report: Some(report),
                replanned,
                trajectory,
                error: None,
                script_contacts_moving: 0,
                safe_stop: false,
                timeline: Vec::new(),
            },
            Err(e) => Executed {
                report: None,
                replanned,
                trajectory,
                error: Some(format!("{e:#}")),
                script_contacts_moving: 0,
                safe_stop: false,
                timeline: Vec::new(),
            },
        }
    }
}

struct Executed {
    report: Option<ExecutionReport>,
    replanned: bool,
    trajectory: evade_planner::Trajectory,
    error: Option<String>,
    /// Contacts with scripted objects while the arm moved (scene 5).
    script_contacts_moving: u64,
    /// The live loop ended in a give-up rule with the arm stopped.
    safe_stop: bool,
    /// The live loop's stop–replan timeline (scene 5).
    timeline: Vec<TimelineEntry>,
}

/// Which kind of scene.
#[derive(Clone, Debug, PartialEq)]
enum Dynamic {
    /// Perceive once, plan, execute.
    Static,
    /// Scene 4: a box is put on the remaining path.
    AppearingBox,
    /// Scene 5: a forearm-sized cylinder crosses the path.
    MovingForearm,
    /// A scene file's `[[script]]` (`--scene FILE`).
    Scripted(Vec<ScriptedObject>),
}

impl Dynamic {
    /// Whether the scene passes with a safe stop (a give-up rule, no contact while moving): an
    /// object that moves may keep the path blocked, as a person's forearm may. A box put down
    /// (scene 4) leaves a way round it: that scene must reach its goal.
    fn may_stop_safely(&self) -> bool {
        match self {
            Dynamic::Static | Dynamic::AppearingBox => false,
            Dynamic::MovingForearm => true,
            Dynamic::Scripted(script) => script.iter().any(|s| s.velocity != DVec3::ZERO),
        }
    }
}

/// The live loop's settings in the demo: the documented defaults, the CNN beside the loop
/// when there is one. Scene 4 does not wait for the CNN's first fits before its first plan
/// (its box appears at a time counted from the loop's start, [`BOX_APPEARS_AFTER_S`]: the
/// motion must have started by then; the colour recogniser of the label-free perception finds
/// the known cylinders meanwhile).
fn live_config(segmenter: Option<&Segmenter>, dynamic: &Dynamic) -> evade_live::LiveConfig {
    evade_live::LiveConfig {
        cnn: segmenter.is_some(),
        cnn_before_first_plan: segmenter.is_some() && *dynamic != Dynamic::AppearingBox,
        ..evade_live::LiveConfig::default()
    }
}

/// Scene 4's box appears this long after the loop starts plus [`APPEAR_FRACTION`] of the first
/// motion's duration, s: the loop's first frames and the first path's validation come first.
const BOX_APPEARS_AFTER_S: f64 = 0.3;

/// Scene 5's forearm: an upright cylinder (r 4.5 cm, 30 cm) standing on the table that
/// crosses the first plan's TCP path at its middle, at 0.5 m/s, perpendicular to the TCP's
/// horizontal direction there, arriving when the arm would be there.
fn crossing_forearm(arm: &Arm, trajectory: &evade_planner::Trajectory) -> ScriptedObject {
    let n = trajectory.q.len();
    let mid = arm.fk(&trajectory.q[n / 2]).translation;
    let ahead = arm
        .fk(&trajectory.q[(n / 2 + n / 20).min(n - 1)])
        .translation;
    let along = (ahead - mid).truncate().normalize_or(glam::DVec2::X);
    let across = DVec3::new(-along.y, along.x, 0.0);
    let (radius, height, speed, run_up) = (0.045, 0.30, 0.5, 0.6);
    let table_top = -0.01;
    let crossing = DVec3::new(mid.x, mid.y, table_top + height / 2.0);
    let at_mid = 0.3 + trajectory.t[n / 2];
    let appear_s = (at_mid - run_up / speed).max(0.2);
    let start = crossing - across * speed * (at_mid - appear_s);
    ScriptedObject {
        object: Object {
            name: "forearm".into(),
            shape: Shape::Cylinder { radius, height },
            pose: Pose::from_translation(start),
            label: Some("unknown".into()),
            color: Some([70, 110, 200]),
        },
        appear_s,
        leave_s: Some(appear_s + 2.0 * run_up / speed + 1.0),
        velocity: across * speed,
    }
}

/// Scenes 4 and 5: the live loop drives the arm (simulated camera at the arm's actual joints,
/// label-free perception every frame, the CNN beside it), first trying `first` (re-validated
/// against the loop's world), until the goal or a give-up; notes the timeline.
#[allow(clippy::too_many_arguments)]
fn live_execute(
    sim: &mut Sim,
    cell: &Scene,
    script: Vec<ScriptedObject>,
    config: &evade_live::LiveConfig,
    arm: &Arm,
    body: &RobotBody,
    motion: &MotionConfig,
    segmenter: Option<&Segmenter>,
    perception: &PerceptionConfig,
    camera: &CameraInfo,
    first: (&evade_planner::Trajectory, &[Joints]),
    notes: &mut Vec<String>,
    figures: &mut Vec<Figure>,
    live_latency: &mut Vec<String>,
    record: Option<(&str, &crate::recording::Targets)>,
) -> Result<Executed> {
    let clock = evade_live::Clock::start();
    let ports = sim.handle.ports();
    let endpoints = Endpoints {
        rtde: ports.rtde,
        script: ports.primary,
        dashboard: Some(ports.dashboard),
    };
    let controller = sim.handle.controller().clone();
    let contacts = evade_live::contacts::ScriptContacts::start(
        cell,
        script.clone(),
        clock,
        Box::new(move || {
            let j = controller.status().snapshot.joints;
            Some((j.q, j.qd))
        }),
    )?;
    // The loop watches at half the report camera's resolution, to keep up at its rate on two
    // cores (scene 4's box placement is checked with the same camera: `live_camera`).
    let mut camera_config = SimCameraConfig::new(live_camera(camera));
    camera_config.rate_hz = LIVE_RATE_HZ;
    let reader = evade_live::history::rtde_joint_reader(endpoints.rtde)?;
    let mut source = SimCamera::start(cell.clone(), script, camera_config, clock.origin(), reader)
        .map_err(|e| anyhow!("sim camera: {e}"))?;
    let method = servoj_method();
    let execute = ExecuteOptions::default();
    let inputs = evade_live::LiveInputs {
        cell,
        arm,
        body,
        motion,
        perception,
        segmenter,
        method: &method,
        execute: &execute,
        endpoints: &endpoints,
        clock,
        first: Some((first.0.clone(), first.1.to_vec())),
    };
    let sinks = record
        .map(|(name, targets)| crate::recording::Sinks::start(targets, clock, name, arm, body))
        .transpose()?;
    let outcome = evade_live::run_live_observed(
        &mut sim.link,
        &mut source,
        &Goal::Joints(first.0.q[first.0.q.len() - 1]),
        &inputs,
        config,
        sinks.as_ref().and_then(|s| s.observer()),
    );
    drop(source);
    if let Some(s) = sinks {
        if let Err(e) = &outcome {
            s.fail(&e.to_string());
        }
        let finished = s.finish();
        if let Some(e) = finished.error() {
            bail!("recording: {e}");
        }
        notes.extend(recorded_notes(&finished));
    }
    let outcome = outcome?;
    let counts = contacts.finish();
    let mut timeline = Vec::new();
    for e in &outcome.events {
        let event = match &e.kind {
            evade_live::EventKind::FirstSeen { .. } => "first seen",
            evade_live::EventKind::Sent { .. }
                if timeline.iter().any(|t: &TimelineEntry| t.event == "stop") =>
            {
                "replanned path sent"
            }
            evade_live::EventKind::Sent { .. } => "path sent",
            evade_live::EventKind::Stop { .. } => "stop",
            evade_live::EventKind::AtRest { .. } => "at rest",
            evade_live::EventKind::Look { .. } => "moving to see",
            evade_live::EventKind::PlanFailed { .. } => continue,
            evade_live::EventKind::GoalReached => "goal reached",
            evade_live::EventKind::GaveUp { .. } => "gave up",
        };
        let detail = match &e.kind {
            evade_live::EventKind::GoalReached => String::new(),
            kind => kind.detail(),
        };
        timeline.push(TimelineEntry {
            t: e.t,
            event: event.to_string(),
            detail,
        });
    }
    let failed_plans = outcome
        .events
        .iter()
        .filter(|e| matches!(e.kind, evade_live::EventKind::PlanFailed { .. }))
        .count();
    if failed_plans > 0 {
        notes.push(format!(
            "{failed_plans} plan attempts found no path (the arm waited at rest)"
        ));
    }
    notes.push(format!(
        "contacts with the moving/appearing objects: {} while the arm moved, {} with the arm at rest",
        counts.moving, counts.at_rest
    ));
    if let Some(f) = &outcome.last_frame {
        figures.push(Figure {
            caption: "The live loop's last frame".into(),
            image: to_report_image(&f.color)?,
        });
    }
    let latency = evade_live::LatencySummary::of(&outcome.timings, &outcome.cnn_ages);
    live_latency.extend(latency.lines());
    let replanned = outcome.sent.len() > 1;
    let trajectory = outcome
        .sent
        .last()
        .cloned()
        .unwrap_or_else(|| first.0.clone());
    let mut executed = match (&outcome.ending, outcome.reports.last()) {
        (evade_live::Ending::GoalReached, Some(r)) => {
            Executed::new(Ok(r.clone()), replanned, trajectory)
        }
        (ending, _) => Executed::new(Err(anyhow!("{ending:?}")), replanned, trajectory),
    };
    executed.script_contacts_moving = counts.moving;
    executed.safe_stop = matches!(outcome.ending, evade_live::Ending::GaveUp(_));
    executed.timeline = timeline;
    Ok(executed)
}

/// The report's notes on what a scene recorded.
fn recorded_notes(finished: &crate::recording::Finished) -> Vec<String> {
    let mut notes = Vec::new();
    if let Some(Ok(stats)) = &finished.mcap {
        notes.push(format!(
            "recorded: {} ({} frames, {} dropped)",
            stats.path.display(),
            stats.frames,
            stats.dropped_frames
        ));
    }
    for v in finished.rerun.iter().flatten() {
        notes.push(format!(
            "recorded: {} ({} frames, {} dropped)",
            v["target"].as_str().unwrap_or("rerun"),
            v["frames"],
            v["dropped_frames"]
        ));
    }
    notes
}

/// `--record` of a scene without the live loop: its one frame (at the capture joints), the
/// obstacles perceived in it, the path sent and how it ended. Returns the report's notes on
/// what was written.
fn record_one_shot(
    (name, targets): (&str, &crate::recording::Targets),
    (arm, body): (&Arm, &RobotBody),
    frame: &Frame,
    q: &Joints,
    perceived: &Perceived,
    first: (&evade_planner::Trajectory, &[Joints]),
    exec: &Executed,
) -> Result<Vec<String>> {
    use evade_live::record::Observation;
    use evade_live::{Event, EventKind};
    let clock = evade_live::Clock::start();
    let sinks = crate::recording::Sinks::start(targets, clock, name, arm, body)?;
    let obs = sinks
        .observer()
        .ok_or_else(|| anyhow!("--record: nothing to record to"))?;
    let stamp = clock.now();
    obs.send(Observation::Frame {
        frame: Box::new(evade_camera::TimedFrame {
            index: 0,
            stamp,
            joints: Some(*q),
            frame: frame.clone(),
        }),
        joint_samples: Vec::new(),
    });
    obs.send(Observation::World {
        index: 0,
        stamp,
        joints: *q,
        decision: evade_live::latency::Decision::Idle,
        watched: None,
        obstacles: perceived
            .obstacles
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| evade_vision::memory::TrackedObstacle {
                obstacle: o.clone(),
                id: i as u64 + 1,
                speed: 0.0,
                first_seen: stamp,
            })
            .collect(),
    });
    let send = |trajectory: &evade_planner::Trajectory, waypoints: &[Joints]| {
        let t = clock.now();
        obs.send(Observation::Sent {
            t,
            trajectory: trajectory.clone(),
            waypoints: waypoints.to_vec(),
        });
        obs.send(Observation::Event(Event {
            t,
            kind: EventKind::Sent {
                plan_us: 0.0,
                path_length: pipeline::path_length(waypoints),
                duration: trajectory.duration(),
                waypoints: waypoints.to_vec(),
            },
        }));
    };
    send(first.0, first.1);
    if exec.replanned {
        // Scene 4's replanned path (its watcher's frames and stop are not recorded).
        obs.send(Observation::Sent {
            t: clock.now(),
            trajectory: exec.trajectory.clone(),
            waypoints: Vec::new(),
        });
    }
    let t = clock.now();
    match &exec.error {
        None => obs.send(Observation::Event(Event {
            t,
            kind: EventKind::GoalReached,
        })),
        Some(e) => obs.failed(t, e),
    }
    let finished = sinks.finish();
    if let Some(e) = finished.error() {
        bail!("recording: {e}");
    }
    Ok(recorded_notes(&finished))
}

/// The live loop's camera in the demo: the report camera at half its resolution.
fn live_camera(camera: &CameraInfo) -> CameraInfo {
    camera.half()
}

/// The live loop's simulated camera rate in the demo, Hz.
const LIVE_RATE_HZ: f64 = 10.0;
