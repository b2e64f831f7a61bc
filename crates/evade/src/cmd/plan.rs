//! `evade plan` (plan a collision-free, time-parameterised motion in a scene or a MoveIt
//! planning scene) and `evade check` (validate a given path in a scene).

use std::path::{Path as FsPath, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use evade_geometry::{CollisionWorld, RobotSpec, Scene, UrdfSource};
use evade_kinematics::{Arm, Joints, Pose, RobotModel};
use evade_planner::moveit::read_motion_plan_request;
use evade_planner::{
    Goal, JointSpace, Path, PlannerConfig, Termination, TimeParameterization, plan,
};
use serde_json::json;

/// `evade plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Scene file (TOML, or JSON by extension) or `seed-cell`. Not with `--moveit-scene`.
    #[arg(value_name = "SCENE", required_unless_present = "moveit_scene")]
    scene: Option<String>,
    /// Start joints `q1,..,q6` (radians); default: the scene's start.
    #[arg(long, value_name = "Q1,..,Q6", allow_hyphen_values = true)]
    start: Option<String>,
    /// Goal joints `q1,..,q6` (radians); default: the scene's goal.
    #[arg(
        long,
        value_name = "Q1,..,Q6",
        allow_hyphen_values = true,
        conflicts_with = "goal_pose"
    )]
    goal: Option<String>,
    /// Goal TCP pose `x,y,z,rx,ry,rz` (metres, rotation vector) in the base frame: any IK
    /// solution within the limits.
    #[arg(long, value_name = "X,Y,Z,RX,RY,RZ", allow_hyphen_values = true)]
    goal_pose: Option<String>,
    /// Planner seed: the same seed gives the same path.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Fraction of the joint speed and acceleration limits to use, in (0, 1].
    #[arg(long, default_value_t = 1.0)]
    speed_scale: f64,
    /// Trajectory sample rate, Hz.
    #[arg(long, default_value_t = 500.0)]
    rate: f64,
    /// Planning time limit, seconds.
    #[arg(long, default_value_t = 2.0)]
    time_limit: f64,
    /// RRT-Connect range (longest tree edge), radians.
    #[arg(long, default_value_t = evade_planner::RrtConnect::default().range)]
    range: f64,
    /// Skip simplification (output the raw RRT-Connect path).
    #[arg(long)]
    no_simplify: bool,
    /// Also insert waypoints so that no segment is longer than this many radians.
    #[arg(long, value_name = "RAD")]
    resolution: Option<f64>,
    /// Write the JSON here (atomically) instead of stdout.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// MoveIt: the robot model (with `--moveit-scene`), or the speed limits of a URDF robot.
    #[arg(long, value_name = "MODEL")]
    robot: Option<String>,
    /// MoveIt: a URDF robot instead of a built-in model: a file, or an embedded robot
    /// (`builtin:ur5_robotiq85`, which brings its SRDF).
    #[arg(long, value_name = "FILE", requires = "moveit_scene")]
    robot_urdf: Option<String>,
    /// MoveIt: the URDF robot's SRDF (`disable_collisions`).
    #[arg(long, value_name = "FILE", requires = "robot_urdf")]
    robot_srdf: Option<PathBuf>,
    /// MoveIt `PlanningScene` YAML (replaces SCENE).
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with = "scene",
        requires = "moveit_request"
    )]
    moveit_scene: Option<PathBuf>,
    /// MoveIt `MotionPlanRequest` YAML: start `joint_state` and `joint_constraints` goals.
    #[arg(long, value_name = "FILE", requires = "moveit_scene")]
    moveit_request: Option<PathBuf>,
}

/// `evade check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Scene file (TOML/JSON) or `seed-cell`.
    #[arg(value_name = "SCENE")]
    scene: String,
    /// Path file: `evade plan` output (`{"waypoints": …}`), `{"trajectory": {"q": …}}` or a
    /// plain JSON list of joint vectors.
    #[arg(long, value_name = "FILE")]
    path: PathBuf,
}

/// Reads a scene argument: a file or `seed-cell`.
pub fn load_scene(spec: &str) -> Result<Scene> {
    if spec == "seed-cell" {
        return Ok(Scene::seed_cell());
    }
    Scene::from_file(FsPath::new(spec)).with_context(|| format!("scene {spec}"))
}

fn parse_vector<const N: usize>(s: &str, flag: &str) -> Result<[f64; N]> {
    let values: Vec<f64> = s
        .split(',')
        .map(|p| {
            let p = p.trim();
            p.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .with_context(|| format!("{flag}: `{p}` is not a finite number"))
        })
        .collect::<Result<_>>()?;
    values.try_into().map_err(|v: Vec<f64>| {
        anyhow::anyhow!(
            "{flag}: expected {N} comma-separated numbers, got {}",
            v.len()
        )
    })
}

/// Writes `text` to `path` through a temporary file in the same directory.
fn write_atomically(path: &FsPath, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp-evade");
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}

struct Setup {
    scene: Scene,
    start: Joints,
    goal: Goal,
    time_limit: f64,
    velocity_scale: f64,
    acceleration_scale: f64,
}

fn moveit_setup(a: &PlanArgs, scene_file: &FsPath) -> Result<Setup> {
    let Some(request_file) = &a.moveit_request else {
        bail!("--moveit-scene needs --moveit-request");
    };
    let model_name =
        a.robot
            .as_deref()
            .unwrap_or(if a.robot_urdf.is_some() { "ur5" } else { "ur3" });
    let model = RobotModel::from_name_or_file(model_name)
        .with_context(|| format!("--robot {model_name}"))?;
    let robot = RobotSpec {
        urdf: a
            .robot_urdf
            .as_deref()
            .map(|u| UrdfSource::from_flag(u, a.robot_srdf.clone()))
            .transpose()
            .context("--robot-urdf")?,
        ..RobotSpec::ur(model)
    };
    let body = robot.body().context("robot")?;
    let scene = evade_geometry::moveit::read_planning_scene(scene_file)
        .and_then(|ps| ps.to_scene(robot))
        .with_context(|| format!("--moveit-scene {}", scene_file.display()))?;
    let request = read_motion_plan_request(request_file, body.joint_names())
        .with_context(|| format!("--moveit-request {}", request_file.display()))?;
    let start = match (&a.start, request.start, scene.start) {
        (Some(s), _, _) => parse_vector::<6>(s, "--start")?,
        (None, Some(s), _) => s,
        (None, None, Some(s)) => s,
        (None, None, None) => bail!(
            "--moveit-request {} has no start_state.joint_state; give --start",
            request_file.display()
        ),
    };
    let scale = request
        .max_velocity_scaling_factor
        .filter(|v| *v > 0.0)
        .unwrap_or(1.0)
        * a.speed_scale;
    let acc_scale = request
        .max_acceleration_scaling_factor
        .filter(|v| *v > 0.0)
        .unwrap_or(1.0)
        * a.speed_scale;
    Ok(Setup {
        scene,
        start,
        goal: Goal::AnyJoints(request.goals),
        time_limit: request
            .allowed_planning_time
            .filter(|t| *t > 0.0)
            .unwrap_or(a.time_limit),
        velocity_scale: scale,
        acceleration_scale: acc_scale,
    })
}

fn scene_setup(a: &PlanArgs, spec: &str) -> Result<Setup> {
    let scene = load_scene(spec)?;
    let start = match (&a.start, scene.start) {
        (Some(s), _) => parse_vector::<6>(s, "--start")?,
        (None, Some(s)) => s,
        (None, None) => bail!("scene {spec} has no start; give --start"),
    };
    let goal = match (&a.goal, &a.goal_pose, scene.goal) {
        (Some(g), _, _) => Goal::Joints(parse_vector::<6>(g, "--goal")?),
        (None, Some(p), _) => Goal::Pose(Pose::from_ur(parse_vector::<6>(p, "--goal-pose")?)),
        (None, None, Some(g)) => Goal::Joints(g),
        (None, None, None) => bail!("scene {spec} has no goal; give --goal or --goal-pose"),
    };
    Ok(Setup {
        scene,
        start,
        goal,
        time_limit: a.time_limit,
        velocity_scale: a.speed_scale,
        acceleration_scale: a.speed_scale,
    })
}

/// `evade plan`: JSON `{waypoints, trajectory, stats}`.
pub fn plan_cmd(a: &PlanArgs) -> Result<ExitCode> {
    if !(a.speed_scale > 0.0 && a.speed_scale <= 1.0) {
        bail!("--speed-scale {} must be in (0, 1]", a.speed_scale);
    }
    if !(a.time_limit.is_finite() && a.time_limit > 0.0) {
        bail!(
            "--time-limit {} must be a positive number of seconds",
            a.time_limit
        );
    }
    if !(a.range.is_finite() && a.range > 0.0) {
        bail!("--range {} must be a positive number of radians", a.range);
    }
    let setup = match (&a.moveit_scene, &a.scene) {
        (Some(file), _) => moveit_setup(a, file)?,
        (None, Some(spec)) => scene_setup(a, spec)?,
        (None, None) => bail!("give a SCENE or --moveit-scene"),
    };
    let world = CollisionWorld::new(&setup.scene).context("building the collision world")?;
    let space = JointSpace::from_limits(&world.body().position_limits());
    let arm = world
        .body()
        .arm()
        .map(|_| Arm::new(setup.scene.robot.model.clone(), setup.scene.robot.tcp));
    let mut config = PlannerConfig::seeded(a.seed);
    config.rrt.range = a.range;
    config.termination = Termination::seconds(setup.time_limit, u64::MAX);
    if a.no_simplify {
        config.simplifier = None;
    }
    let result = plan(
        &world,
        &space,
        arm.as_ref(),
        &setup.start,
        &setup.goal,
        &config,
    )?;
    let mut path = result.path.clone();
    if let Some(r) = a.resolution {
        if !(r.is_finite() && r > 0.0) {
            bail!("--resolution {r} must be a positive number of radians");
        }
        path = path.interpolate(r);
    }
    let model = &setup.scene.robot.model;
    let mut tp = TimeParameterization::new(model.max_speed, model.acceleration);
    tp.velocity_scale = setup.velocity_scale.clamp(f64::MIN_POSITIVE, 1.0);
    tp.acceleration_scale = setup.acceleration_scale.clamp(f64::MIN_POSITIVE, 1.0);
    tp.rate_hz = a.rate;
    let trajectory = tp.parameterize(&path).context("time parameterisation")?;
    tracing::info!(
        "planned in {:.0} µs + {:.0} µs simplification, {} checks, {} waypoints, {:.2} s",
        result.stats.plan_us,
        result.stats.simplify_us,
        result.stats.collision_checks,
        path.waypoints.len(),
        trajectory.duration()
    );
    let out = json!({
        "waypoints": path.waypoints,
        "trajectory": {"t": trajectory.t, "q": trajectory.q, "qd": trajectory.qd},
        "stats": {
            "plan_us": result.stats.plan_us,
            "simplify_us": result.stats.simplify_us,
            "collision_checks": result.stats.collision_checks,
            "path_length_rad": path.length(),
            "raw_length_rad": result.stats.raw_length_rad,
            "raw_waypoints": result.raw.waypoints.len(),
            "iterations": result.stats.iterations,
            "tree_nodes": result.stats.tree_nodes,
            "direct": result.stats.direct,
            "duration_s": trajectory.duration(),
        },
    });
    let text = serde_json::to_string(&out).context("serialising the plan")?;
    match &a.out {
        Some(file) => write_atomically(file, &text)?,
        None => println!("{text}"),
    }
    Ok(ExitCode::SUCCESS)
}

/// Reads a path file in one of the accepted forms.
fn read_path(file: &FsPath) -> Result<Path> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", file.display()))?;
    let list = if value.is_array() {
        value
    } else if let Some(w) = value.get("waypoints") {
        w.clone()
    } else if let Some(q) = value.get("trajectory").and_then(|t| t.get("q")) {
        q.clone()
    } else {
        bail!(
            "{}: expected a list of joint vectors, {{\"waypoints\": …}} or {{\"trajectory\": {{\"q\": …}}}}",
            file.display()
        );
    };
    let waypoints: Vec<Joints> = serde_json::from_value(list)
        .with_context(|| format!("{}: waypoints must be lists of 6 numbers", file.display()))?;
    if waypoints.is_empty() {
        bail!("{}: the path has no waypoints", file.display());
    }
    if let Some((i, _)) = waypoints
        .iter()
        .enumerate()
        .find(|(_, q)| q.iter().any(|v| !v.is_finite()))
    {
        bail!("{}: waypoint {i} has a non-finite value", file.display());
    }
    Ok(Path { waypoints })
}

/// `evade check`: exit 0 with `{"valid": true}` or exit 1 with the first colliding
/// configuration.
pub fn check_cmd(a: &CheckArgs) -> Result<ExitCode> {
    let scene = load_scene(&a.scene)?;
    let path = read_path(&a.path)?;
    let world = CollisionWorld::new(&scene).context("building the collision world")?;
    let space = JointSpace::from_limits(&world.body().position_limits());
    for (i, q) in path.waypoints.iter().enumerate() {
        if let Some((j, v, [lo, hi])) = space.violation(q) {
            println!(
                "{}",
                json!({"valid": false, "waypoint": i, "joints": q,
                       "reason": format!("joint {} = {v} rad outside its limits [{lo}, {hi}]", j + 1)})
            );
            return Ok(ExitCode::from(1));
        }
    }
    if let Some(c) = world.check(&path.waypoints[0]) {
        println!(
            "{}",
            json!({"valid": false, "waypoint": 0, "joints": path.waypoints[0], "reason": c.to_string()})
        );
        return Ok(ExitCode::from(1));
    }
    for (i, s) in path.waypoints.windows(2).enumerate() {
        if let Some((t, c)) = world.first_collision_on_motion(&s[0], &s[1]) {
            let q = evade_planner::interpolate(&s[0], &s[1], t);
            println!(
                "{}",
                json!({"valid": false, "segment": i, "fraction": t, "joints": q, "reason": c.to_string()})
            );
            return Ok(ExitCode::from(1));
        }
    }
    println!(
        "{}",
        json!({"valid": true, "waypoints": path.waypoints.len(), "path_length_rad": path.length()})
    );
    Ok(ExitCode::SUCCESS)
}
