//! `evade run` and `evade config --print-default`: the pipeline on real frames and a real
//! robot address (or the simulated camera/controller), configured by one TOML file.
//!
//! The live loop ([`evade_live::run_live`]): frames (the simulated camera at `camera.rate_hz`
//! with the scene file's `[[script]]` objects — and those of `[[camera.script]]`, the older
//! place, still read — or a directory of frame directories played at their
//! stamps) → label-free perception of every frame (the robot's joints from RTDE at the frame's
//! stamp for the self-filter), the CNN beside it → the world model → plan (joint or pose goal;
//! IK picks the solution nearest the current joints) → validate → execute, watching every
//! frame → stop, replan, resume → summary (JSON on stdout) and the latency budget (stderr).
//! `--dry-run` plans once on the first frame and sends nothing. `--record FILE.mcap` records
//! the run as a ROS 2 bag (`evade_live::record`; the path is checked before anything starts,
//! and the bag is completed however the run ends), which `--frames FILE.mcap` plays back.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use evade_geometry::{RobotBody, Scene};
use evade_kinematics::{Arm, Joints, Pose};
use evade_planner::Goal;
use evade_ur::execute::{Endpoints, ExecuteOptions, Method, RobotLink};
use evade_ur::follower::{FollowOptions, FollowerProgram, FollowerServer, follower_program};
use evade_ur::script::{MovejParams, ServojLayout, ServojParams};
use evade_vision::PerceptionConfig;

use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::pipeline::{self, MotionConfig, Recogniser};

/// The whole configuration of `evade run`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The cell.
    pub cell: CellConfig,
    /// Where frames come from.
    pub camera: CameraConfig,
    /// The robot and how to drive it.
    pub robot: RobotConfig,
    /// Perception.
    pub perception: PerceptionSettings,
    /// Planning and timing.
    pub motion: MotionConfig,
    /// Where to go.
    pub task: TaskConfig,
    /// The live loop: margins, stop, give-up rules.
    #[serde(default)]
    pub live: LiveSettings,
}

/// `[live]`: the watcher's margin `v·T + C`, the stop, the give-up rules (see
/// `evade_live::watch` and ARCHITECTURE.md).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveSettings {
    /// `C` of the margin, m.
    pub margin_constant: f64,
    /// Plans keep this much more from obstacles than the watcher demands, m.
    pub plan_clearance: f64,
    /// The controlled stop's joint deceleration (`stopj`), rad/s².
    pub stop_deceleration: f64,
    /// A camera stall is no usable frame for this many frame periods.
    pub stall_periods: f64,
    /// Give up after this many failed plan attempts in a row.
    pub max_failed_plans: usize,
    /// Give up when no path was found this long after a stop, s.
    pub replan_timeout_s: f64,
    /// Give up after this many stops.
    pub max_stops: usize,
    /// Run the CNN beside the label-free perception (with `perception.recogniser = "cnn"`).
    pub cnn: bool,
}

impl Default for LiveSettings {
    fn default() -> LiveSettings {
        let d = evade_live::LiveConfig::default();
        LiveSettings {
            margin_constant: d.margin.constant,
            plan_clearance: d.plan_clearance,
            stop_deceleration: d.margin.deceleration,
            stall_periods: d.stall_periods,
            max_failed_plans: d.max_failed_plans,
            replan_timeout_s: d.replan_timeout_s,
            max_stops: d.max_stops,
            cnn: true,
        }
    }
}

impl LiveSettings {
    /// The loop's configuration.
    pub fn to_config(&self, cnn: bool) -> evade_live::LiveConfig {
        evade_live::LiveConfig {
            margin: evade_live::watch::Margin {
                constant: self.margin_constant,
                deceleration: self.stop_deceleration,
            },
            plan_clearance: self.plan_clearance,
            stall_periods: self.stall_periods,
            max_failed_plans: self.max_failed_plans,
            replan_timeout_s: self.replan_timeout_s,
            max_stops: self.max_stops,
            cnn: cnn && self.cnn,
            ..evade_live::LiveConfig::default()
        }
    }
}

/// `[cell]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CellConfig {
    /// A built-in scene (`seed-cell`, `validation-1/2/3`) or a scene file. Its table and wall
    /// are the static cell; everything else must be perceived. With the simulated controller
    /// the whole scene is the ground truth it checks the arm against.
    pub scene: String,
}

/// `[camera]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// `sim` (render the simulated camera of the cell), a frame directory, a directory of
    /// frame directories (used in name order), or a ROS 2 bag (`*.mcap`).
    pub source: String,
    /// Simulated camera at 960×540 instead of 1920×1080.
    pub half_resolution: bool,
    /// Frames per second of the simulated camera, and of a frame sequence whose
    /// `camera.json` has no `stamp`.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Objects of the simulated camera's cell that appear, move and leave (see
    /// `evade_camera::sim_source::ScriptEntry`); the simulated controller's ground truth holds
    /// the cell without them. The older place: a scene file's `[[script]]` section
    /// (`evade_camera::script`) is where a scene's script belongs; both are read.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub script: Vec<evade_camera::sim_source::ScriptEntry>,
}

fn default_rate() -> f64 {
    30.0
}

/// `[robot]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// `sim` (start the simulated controller on loopback) or the controller's host name/IP.
    pub host: String,
    /// Robot model (built-in name or model file).
    pub model: String,
    /// TCP in the flange frame `[x, y, z]` or `[x, y, z, rx, ry, rz]`.
    pub tcp: Vec<f64>,
    /// `servoj` (RTDE registers), `movej` (URScript program) or `follower` (the seed's protocol).
    pub method: String,
    /// Largest allowed deviation from the path while executing, rad per joint.
    pub tolerance: f64,
    /// Where evade listens for the follower protocol and teach mode (robot connects here).
    pub listen: String,
    /// The address the robot uses to reach `listen` (evade's IP as the robot sees it).
    pub listen_host_for_robot: String,
    /// The controller's ports (the standard ones unless a simulator or a tunnel moves them).
    #[serde(default)]
    pub ports: PortsConfig,
}

/// `[robot.ports]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PortsConfig {
    /// RTDE (30004).
    pub rtde: u16,
    /// Primary interface, where URScript programs are sent (30001).
    pub primary: u16,
    /// Dashboard server (29999).
    pub dashboard: u16,
}

impl Default for PortsConfig {
    fn default() -> PortsConfig {
        PortsConfig {
            rtde: evade_ur::rtde::RTDE_PORT,
            primary: evade_ur::primary::PRIMARY_PORT,
            dashboard: evade_ur::dashboard::DASHBOARD_PORT,
        }
    }
}

/// `[perception]`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionSettings {
    /// `cnn` or `colour`.
    pub recogniser: Recogniser,
    /// Points within this of the robot's collision spheres are the robot itself, m.
    pub self_padding: f64,
    /// Voxel size, m.
    pub voxel_size: f64,
    /// The known objects (`[[perception.known]]`, each as in the `known` list of `evade
    /// perceive --config`: name, class id, shape, nominal size and tolerance, colour model),
    /// which the colour recogniser and the CNN's size check use. Absent: the seed's two
    /// cylinders (obj1 orange, obj2 from red to mahogany); an empty list knows no object.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub known: Option<Vec<evade_vision::known::KnownObject>>,
}

impl PerceptionSettings {
    /// The perception pipeline's configuration: these settings over the defaults.
    pub fn to_config(&self) -> PerceptionConfig {
        let defaults = PerceptionConfig::default();
        PerceptionConfig {
            self_padding: self.self_padding,
            voxel_size: self.voxel_size,
            known: self.known.clone().unwrap_or(defaults.known.clone()),
            ..defaults
        }
    }
}

/// `[task]`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// Goal joints, rad.
    pub goal: Option<Joints>,
    /// Goal TCP pose `[x, y, z, rx, ry, rz]` (IK: the solution nearest the current joints).
    pub goal_pose: Option<[f64; 6]>,
    /// Teach mode as in the seed: the robot program moves to its start and `teach_end` and
    /// reports both; the motion goes from the reported start to the reported end.
    pub teach: bool,
    /// The end position the teach program visits, rad.
    pub teach_end: Option<Joints>,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            cell: CellConfig {
                scene: "validation-2".into(),
            },
            camera: CameraConfig {
                source: "sim".into(),
                half_resolution: true,
                rate_hz: default_rate(),
                script: Vec::new(),
            },
            robot: RobotConfig {
                host: "sim".into(),
                model: "ur3".into(),
                tcp: vec![0.0, 0.0, 0.155],
                method: "servoj".into(),
                tolerance: 0.05,
                listen: "127.0.0.1:0".into(),
                listen_host_for_robot: "127.0.0.1".into(),
                ports: PortsConfig::default(),
            },
            perception: PerceptionSettings {
                recogniser: Recogniser::Cnn,
                self_padding: 0.02,
                voxel_size: 0.01,
                known: Some(evade_vision::seed_known_objects()),
            },
            motion: MotionConfig::default(),
            task: TaskConfig::default(),
            live: LiveSettings::default(),
        }
    }
}

impl RunConfig {
    /// Reads and checks a configuration file.
    pub fn from_file(path: &Path) -> Result<RunConfig> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let config: RunConfig =
            toml::from_str(&text).with_context(|| format!("{}", path.display()))?;
        config
            .validate()
            .with_context(|| format!("{}", path.display()))?;
        Ok(config)
    }

    /// Checks values that the types do not.
    pub fn validate(&self) -> Result<()> {
        self.motion.validate()?;
        if !["servoj", "movej", "follower"].contains(&self.robot.method.as_str()) {
            bail!(
                "robot.method = `{}`: expected servoj, movej or follower",
                self.robot.method
            );
        }
        if !(self.robot.tolerance > 0.0 && self.robot.tolerance < 1.0) {
            bail!(
                "robot.tolerance = {} must be in (0, 1) rad",
                self.robot.tolerance
            );
        }
        if !(self.perception.self_padding >= 0.0 && self.perception.self_padding < 0.3) {
            bail!(
                "perception.self_padding = {} must be in [0, 0.3) m",
                self.perception.self_padding
            );
        }
        if !(self.perception.voxel_size > 0.001 && self.perception.voxel_size < 0.2) {
            bail!(
                "perception.voxel_size = {} must be in (0.001, 0.2) m",
                self.perception.voxel_size
            );
        }
        if ![3, 6].contains(&self.robot.tcp.len()) {
            bail!(
                "robot.tcp has {} numbers: expected 3 or 6",
                self.robot.tcp.len()
            );
        }
        if !(self.camera.rate_hz.is_finite()
            && self.camera.rate_hz > 0.0
            && self.camera.rate_hz <= 1000.0)
        {
            bail!(
                "camera.rate_hz = {}: expected (0, 1000]",
                self.camera.rate_hz
            );
        }
        self.perception
            .to_config()
            .validate()
            .context("[perception]")?;
        for entry in &self.camera.script {
            entry.to_scripted().context("camera.script")?;
        }
        self.live.to_config(true).validate().context("[live]")?;
        if self.task.goal.is_some() && self.task.goal_pose.is_some() {
            bail!("task.goal and task.goal_pose are exclusive");
        }
        Ok(())
    }
}

/// `evade config`.
#[derive(Args, Debug)]
pub struct ConfigArgs {
    /// Print the default configuration (TOML) on stdout.
    #[arg(long)]
    pub print_default: bool,
    /// Check a configuration file and print it back with every default filled in.
    #[arg(long, value_name = "FILE", conflicts_with = "print_default")]
    pub check: Option<PathBuf>,
}

/// Runs `evade config`.
pub fn config(args: &ConfigArgs) -> Result<ExitCode> {
    let config = match &args.check {
        Some(path) => RunConfig::from_file(path)?,
        None if args.print_default => RunConfig::default(),
        None => bail!("give --print-default or --check FILE"),
    };
    print!(
        "{}",
        toml::to_string_pretty(&config).context("formatting the configuration")?
    );
    Ok(ExitCode::SUCCESS)
}

/// `evade run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Configuration file (see `evade config --print-default`); defaults apply without it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Robot controller host (overrides robot.host; `sim` = simulated controller).
    #[arg(long, value_name = "HOST")]
    pub robot: Option<String>,
    /// Frame directory, directory of frame directories, or a ROS 2 bag (`*.mcap`; the bag
    /// reader's defaults: RealSense topics, camera pose from /tf_static and /tf, joints from
    /// /joint_states) (overrides camera.source).
    #[arg(long, value_name = "DIR|BAG")]
    pub frames: Option<String>,
    /// Play a bag as fast as the loop takes its frames instead of at recorded speed.
    #[arg(long)]
    pub as_fast_as_possible: bool,
    /// Goal joints `q1,..,q6` in radians (overrides the task).
    #[arg(long, value_name = "Q1,..,Q6", allow_hyphen_values = true)]
    pub goal: Option<String>,
    /// Goal TCP pose `x,y,z,rx,ry,rz` (overrides the task).
    #[arg(
        long,
        value_name = "X,Y,Z,RX,RY,RZ",
        allow_hyphen_values = true,
        conflicts_with = "goal"
    )]
    pub goal_pose: Option<String>,
    /// Teach mode: start and end positions read from the robot.
    #[arg(long)]
    pub teach: bool,
    /// Plan and validate, but send nothing to the robot.
    #[arg(long)]
    pub dry_run: bool,
    /// Record the run. `FILE.mcap`: a ROS 2 bag (MCAP): every frame the loop used (colour,
    /// depth, camera info, /tf_static), /joint_states, and evade's /evade/obstacles,
    /// /evade/trajectory and /evade/events; `evade run --frames FILE.mcap` plays it back.
    /// `FILE.rrd` (built with `--features rerun`): a rerun recording (`rerun FILE.rrd`). The
    /// directory must exist.
    #[arg(long, value_name = "FILE.mcap|FILE.rrd")]
    pub record: Option<PathBuf>,
    /// With `--frames FILE.mcap` (a run recorded with --record): no robot; perceive, fuse and
    /// decide every recorded frame again on the path and from the joints the recorded watcher
    /// checked, and compare with the recorded decisions (`evade_live::replay`). Prints JSON;
    /// exit status 1 when a decision differs. Give the run's configuration (cell, [live],
    /// perception).
    #[arg(long, conflicts_with_all = ["record", "dry_run", "teach"])]
    pub replay_decisions: bool,
    /// Stream the run to a rerun viewer started now (`rerun` on PATH: `pip install
    /// rerun-sdk`); built with `--features rerun`.
    #[arg(long)]
    pub spawn: bool,
    /// Stream the run to the rerun viewer at `HOST:PORT` on this machine (`rerun` listens on
    /// 127.0.0.1:9876); built with `--features rerun`.
    #[arg(long, value_name = "ADDR")]
    pub connect: Option<String>,
}

/// `--replay-decisions`: the recorded run's decisions taken again (see `evade_live::replay`).
fn replay_decisions(config: &RunConfig, cell: &Scene, body: &RobotBody) -> Result<ExitCode> {
    let source = &config.camera.source;
    if !source.ends_with(".mcap") {
        bail!(
            "--replay-decisions replays a recorded run: give --frames FILE.mcap (got `{source}`)"
        );
    }
    let perception = config.perception.to_config();
    let live = config.live.to_config(false);
    let replay = evade_live::replay::replay_decisions(
        Path::new(source),
        cell,
        body,
        config.motion.padding,
        &perception,
        &live,
    )?;
    let (recorded, replayed) = replay.stops();
    let differing: Vec<_> = replay
        .differing()
        .iter()
        .map(|f| {
            json!({
                "frame": f.frame,
                "recorded": f.recorded,
                "replayed": f.replayed,
                "reason": f.reason,
            })
        })
        .collect();
    let same = differing.is_empty();
    println!(
        "{}",
        serde_json::to_string_pretty(&json!({
            "bag": source,
            "frames": replay.frames.len(),
            "watched": replay.frames.iter().filter(|f| f.recorded != evade_live::latency::Decision::Idle).count(),
            "recorded_stops": recorded,
            "replayed_stops": replayed,
            "differing": differing,
            "same_decisions": same,
        }))?
    );
    Ok(if same {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The simulated camera's object script: the scene file's `[[script]]` section, then the
/// configuration's `[[camera.script]]` (the older place, still read); a name in both is an
/// error.
fn run_script(
    from_scene: Vec<evade_camera::sim_source::ScriptedObject>,
    from_config: &[evade_camera::sim_source::ScriptEntry],
) -> Result<Vec<evade_camera::sim_source::ScriptedObject>> {
    let mut script = from_scene;
    for entry in from_config {
        if script.iter().any(|s| s.object.name == entry.name) {
            bail!(
                "camera.script `{}`: the scene file's [[script]] has an object of that name too",
                entry.name
            );
        }
        script.push(entry.to_scripted().context("camera.script")?);
    }
    Ok(script)
}

/// Checks a `--record` path before anything starts: a `.mcap` name (what `--frames` reads as
/// a bag) or `.rrd` (a rerun recording), in an existing, writable directory, not a directory
/// itself, not the input.
pub fn check_record_path(record: &Path, input: Option<&Path>) -> Result<()> {
    let shown = record.display();
    if !matches!(
        record.extension().and_then(|e| e.to_str()),
        Some("mcap" | "rrd")
    ) {
        bail!(
            "--record {shown}: the file name must end in .mcap (a ROS 2 bag, what --frames reads) or .rrd (a rerun recording)"
        );
    }
    if record.is_dir() {
        bail!("--record {shown} is a directory; give a file name ending in .mcap or .rrd");
    }
    let name = record
        .file_name()
        .ok_or_else(|| anyhow!("--record {shown}: no file name"))?;
    let parent = match record.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !parent.is_dir() {
        bail!(
            "--record {shown}: the directory {} does not exist",
            parent.display()
        );
    }
    if let Some(input) = input {
        let target = parent
            .canonicalize()
            .with_context(|| format!("--record {shown}"))?
            .join(name);
        if input.canonicalize().is_ok_and(|i| i == target) {
            bail!("--record {shown} is the run's input (--frames); record to another file");
        }
    }
    // Writable: the recorder writes a hidden temporary beside the file and renames it.
    let probe = parent.join(format!(
        ".{}.probe-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    std::fs::File::create(&probe)
        .with_context(|| format!("--record {shown}: cannot write in {}", parent.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Runs `evade run`.
pub fn run(args: &RunArgs) -> Result<ExitCode> {
    let mut config = match &args.config {
        Some(p) => RunConfig::from_file(p)?,
        None => RunConfig::default(),
    };
    if let Some(h) = &args.robot {
        config.robot.host = h.clone();
    }
    if let Some(f) = &args.frames {
        config.camera.source = f.clone();
    }
    if let Some(g) = &args.goal {
        config.task.goal = Some(crate::cmd::kin::six(
            &crate::cmd::kin::parse_numbers(g, "--goal")?,
            "--goal",
        )?);
        config.task.goal_pose = None;
    }
    if let Some(g) = &args.goal_pose {
        config.task.goal_pose = Some(crate::cmd::kin::six(
            &crate::cmd::kin::parse_numbers(g, "--goal-pose")?,
            "--goal-pose",
        )?);
        config.task.goal = None;
    }
    config.task.teach |= args.teach;
    config.validate()?;
    let mut targets =
        crate::recording::Targets::default().with_viewer(args.spawn, args.connect.as_deref())?;
    if let Some(record) = &args.record {
        if args.dry_run {
            bail!("--record records a live run; --dry-run sends nothing (leave one out)");
        }
        let input = (config.camera.source != "sim").then(|| Path::new(&config.camera.source));
        check_record_path(record, input)?;
        targets = targets.with_file(record)?;
    }
    if targets.viewer.is_some() && args.dry_run {
        bail!("--spawn/--connect show a live run; --dry-run sends nothing (leave one out)");
    }

    let evade_camera::script::ScriptedScene {
        scene: mut cell,
        script: scene_script,
    } = evade_camera::script::load_scene_with_script(&config.cell.scene)
        .map_err(|e| anyhow!("cell.scene: {e}"))?;
    cell.robot.model = evade_kinematics::RobotModel::from_name_or_file(&config.robot.model)
        .with_context(|| format!("robot.model = {}", config.robot.model))?;
    cell.robot.tcp = crate::cmd::kin::parse_tcp(&config.robot.tcp).context("robot.tcp")?;
    let arm = Arm::new(cell.robot.model.clone(), cell.robot.tcp);
    let body = RobotBody::from_spec(&cell.robot).context("robot body")?;
    if args.replay_decisions {
        return replay_decisions(&config, &cell, &body);
    }

    // Connect (the simulated controller starts at the cell's start with the cell as ground truth).
    let start_q = cell.start.unwrap_or([
        0.0,
        -std::f64::consts::FRAC_PI_2,
        0.0,
        -std::f64::consts::FRAC_PI_2,
        0.0,
        0.0,
    ]);
    let (sim, endpoints) = if config.robot.host == "sim" {
        let sim_config = evade_ursim::Config {
            model: cell.robot.model.clone(),
            flange_from_tcp: cell.robot.tcp,
            rtde_port: 0,
            dashboard_port: 0,
            primary_port: 0,
            secondary_port: 0,
            initial_q: start_q,
            scene: Some(cell.clone()),
            ..evade_ursim::Config::default()
        };
        let handle = evade_ursim::run(sim_config, evade_ursim::Shutdown::new())
            .context("starting the simulated controller")?;
        let p = handle.ports();
        (
            Some(handle),
            Endpoints {
                rtde: p.rtde,
                script: p.primary,
                dashboard: Some(p.dashboard),
            },
        )
    } else {
        let ports = config.robot.ports;
        let e = Endpoints::on(
            &config.robot.host,
            ports.rtde,
            ports.primary,
            ports.dashboard,
        )
        .map_err(|e| anyhow!("robot {}: {e}", config.robot.host))?;
        (None, e)
    };
    let mut link = RobotLink::connect(&endpoints, ServojLayout::default(), Duration::from_secs(5))
        .map_err(|e| anyhow!("connecting to the robot at {}: {e}", config.robot.host))?;

    // Start and goal.
    let (q_now, goal) = if config.task.teach {
        let taught = teach(&mut link, &config)?;
        (taught.start, Goal::Joints(taught.end))
    } else {
        let q = pipeline::read_joints(&link)?;
        let goal = match (&config.task.goal, &config.task.goal_pose, cell.goal) {
            (Some(g), _, _) => Goal::Joints(*g),
            (None, Some(p), _) => Goal::Pose(Pose::from_ur(*p)),
            (None, None, Some(g)) => Goal::Joints(g),
            (None, None, None) => {
                bail!("no goal: give --goal, --goal-pose, task.goal or a cell with a goal")
            }
        };
        (q, goal)
    };

    let segmenter = match config.perception.recogniser {
        Recogniser::Cnn => {
            Some(evade_seg::Segmenter::embedded().context("loading the segmentation weights")?)
        }
        Recogniser::Colour => None,
    };
    let perception_config = config.perception.to_config();
    let clock = evade_live::Clock::start();
    let script = run_script(scene_script, &config.camera.script)?;
    let mut source = frame_source(
        &config,
        &cell,
        script,
        &endpoints,
        clock,
        args.as_fast_as_possible,
    )?;

    if args.dry_run {
        return dry_run(
            &mut *source,
            &cell,
            &arm,
            &body,
            &q_now,
            &goal,
            segmenter.as_ref(),
            &perception_config,
            &config,
        );
    }
    let method = match config.robot.method.as_str() {
        "movej" => Method::Movej {
            params: MovejParams::default(),
            chord_tolerance: 1e-3,
            blend: 0.0,
        },
        "follower" => Method::Follower {
            listen: config
                .robot
                .listen
                .parse()
                .with_context(|| format!("robot.listen = {}", config.robot.listen))?,
            robot_host: config.robot.listen_host_for_robot.clone(),
            options: FollowOptions::default(),
        },
        _ => Method::Servoj {
            params: ServojParams::default(),
        },
    };
    let options = ExecuteOptions {
        tolerance: config.robot.tolerance,
        ..ExecuteOptions::default()
    };
    let live = config.live.to_config(segmenter.is_some());
    let inputs = evade_live::LiveInputs {
        cell: &cell,
        arm: &arm,
        body: &body,
        motion: &config.motion,
        perception: &perception_config,
        segmenter: segmenter.as_ref(),
        method: &method,
        execute: &options,
        endpoints: &endpoints,
        clock,
        first: None,
    };
    eprintln!(
        "evade run: {} → live loop (recogniser {}, CNN {}), margin v·T + {:.3} m, stop at {} rad/s²",
        source.name(),
        match config.perception.recogniser {
            Recogniser::Cnn => "cnn",
            Recogniser::Colour => "colour",
        },
        if live.cnn { "concurrent" } else { "off" },
        live.margin.constant,
        live.margin.deceleration
    );
    let sinks = if targets.is_empty() {
        None
    } else {
        Some(crate::recording::Sinks::start(
            &targets,
            clock,
            "evade run",
            &arm,
            &body,
        )?)
    };
    let outcome = evade_live::run_live_observed(
        &mut link,
        &mut *source,
        &goal,
        &inputs,
        &live,
        sinks.as_ref().and_then(|s| s.observer()),
    );
    drop(source);
    // The recordings are completed whatever the run's end (an error is their `failed` event).
    let finished = sinks.map(|s| {
        if let Err(e) = &outcome {
            s.fail(&format!("{e:#}"));
        }
        s.finish()
    });
    let recording = finished.as_ref().and_then(finish_recording);
    let rerun = finished.as_ref().filter(|f| !f.rerun.is_empty()).map(|f| {
        f.rerun
            .iter()
            .map(|r| r.clone().unwrap_or_else(|e| json!({ "error": e })))
            .collect::<Vec<_>>()
    });
    let collisions = sim.as_ref().map(|s| s.controller().collisions());
    let outcome = match outcome {
        Ok(o) => o,
        Err(e) => {
            let summary = json!({ "executed": false, "error": format!("{e:#}"), "collisions": collisions, "recording": recording, "rerun": rerun });
            println!("{summary}");
            if let Some(s) = sim {
                s.stop();
            }
            return Err(anyhow!(e));
        }
    };
    let mut summary = live_summary(&outcome, &q_now, collisions);
    if let Some(r) = &recording {
        summary["recording"] = json!(r);
    }
    if let Some(r) = &rerun {
        summary["rerun"] = json!(r);
    }
    print_latency(&outcome);
    println!("{summary}");
    if let Some(s) = sim {
        s.stop();
    }
    if let Some(e) = finished.as_ref().and_then(|f| f.error()) {
        bail!(
            "the run ended ({:?}) but its recording failed: {e}",
            outcome.ending
        );
    }
    match &outcome.ending {
        evade_live::Ending::GoalReached => Ok(ExitCode::SUCCESS),
        evade_live::Ending::GaveUp(why) => {
            eprintln!("error: {why}");
            Ok(ExitCode::from(2))
        }
        evade_live::Ending::Failed(e) => Err(anyhow!("{e}")),
    }
}

/// Says what the recordings wrote (stderr); the summary's `recording` value: the bag's, else
/// the `.rrd` file's.
fn finish_recording(finished: &crate::recording::Finished) -> Option<serde_json::Value> {
    for line in finished.lines() {
        eprintln!("{line}");
    }
    match &finished.mcap {
        Some(Ok(stats)) => Some(json!(stats)),
        Some(Err(e)) => Some(json!({ "error": e })),
        None => finished
            .rerun
            .first()
            .map(|r| r.clone().unwrap_or_else(|e| json!({ "error": e }))),
    }
}

/// The JSON summary of a live run.
fn live_summary(
    outcome: &evade_live::LiveOutcome,
    start: &Joints,
    collisions: Option<u64>,
) -> serde_json::Value {
    let known = outcome
        .obstacles
        .iter()
        .filter(|o| o.label != evade_vision::ObstacleLabel::Unknown)
        .count();
    let first_plan = outcome.events.iter().find_map(|e| match &e.kind {
        evade_live::EventKind::Sent {
            plan_us,
            path_length,
            ..
        } => Some((*plan_us, *path_length)),
        _ => None,
    });
    let latency = evade_live::LatencySummary::of(&outcome.timings, &outcome.cnn_ages);
    let mut summary = json!({
        "ending": outcome.ending,
        "executed": outcome.reached(),
        "start": start,
        "final_q": outcome.final_q,
        "obstacles_known": known,
        "obstacles_unknown": outcome.obstacles.len() - known,
        "plan_us": first_plan.map(|p| p.0),
        "path_length_rad": first_plan.map(|p| p.1),
        "stops": outcome.stops,
        "trajectories_sent": outcome.sent.len(),
        "frames": outcome.counters,
        "latency": latency,
        "events": outcome.events,
    });
    if let Some(r) = outcome.reports.last() {
        summary["execution_s"] = json!(r.duration);
        summary["max_tracking_error_rad"] = json!(r.max_deviation);
        summary["final_error_rad"] = json!(r.final_error);
    }
    if let Some(c) = collisions {
        summary["collisions"] = json!(c);
    }
    if let evade_live::Ending::Failed(e) = &outcome.ending {
        summary["error"] = json!(e);
    }
    summary
}

/// The latency budget, stage by stage, with the CPU (stderr).
pub fn print_latency(outcome: &evade_live::LiveOutcome) {
    let latency = evade_live::LatencySummary::of(&outcome.timings, &outcome.cnn_ages);
    eprintln!(
        "latency per frame ({}; {} frames used, {} dropped, {} out of order, {} without joints):",
        evade_live::latency::cpu_model(),
        outcome.counters.used,
        outcome.counters.dropped,
        outcome.counters.out_of_order,
        outcome.counters.without_joints
    );
    for line in latency.lines() {
        eprintln!("  {line}");
    }
}

/// The frame source of the configuration: the simulated camera (joints over RTDE) or a frame
/// sequence played at its stamps on the loop's clock.
fn frame_source(
    config: &RunConfig,
    cell: &Scene,
    script: Vec<evade_camera::sim_source::ScriptedObject>,
    endpoints: &Endpoints,
    clock: evade_live::Clock,
    as_fast_as_possible: bool,
) -> Result<Box<dyn evade_camera::FrameSource>> {
    if !script.is_empty() && config.camera.source != "sim" {
        tracing::warn!(
            "the object script ({} objects) is for the simulated camera: camera.source = {} ignores it",
            script.len(),
            config.camera.source
        );
    }
    if config.camera.source.ends_with(".mcap") {
        let (playback, rebase) = if as_fast_as_possible {
            (
                evade_bag::Playback::AsFastAsPossible,
                evade_live::Rebase::AtDelivery,
            )
        } else {
            (
                evade_bag::Playback::RecordedSpeed,
                evade_live::Rebase::KeepSpacing,
            )
        };
        let path = PathBuf::from(&config.camera.source);
        let bag = evade_bag::BagSource::open(&path, &evade_bag::BagOptions::default(), playback)
            .map_err(|e| anyhow!("camera.source: {e}"))?;
        return Ok(Box::new(evade_live::OnLoopClock::new(bag, clock, rebase)));
    }
    if as_fast_as_possible {
        bail!("--as-fast-as-possible is for a bag (`--frames FILE.mcap`)");
    }
    if config.camera.source == "sim" {
        let mut camera = evade_camera::sim_source::SimCameraConfig::new(
            evade_camera::scenario::default_camera(config.camera.half_resolution),
        );
        camera.rate_hz = config.camera.rate_hz;
        camera.noise_seed = Some(config.motion.seed);
        let reader = evade_live::history::rtde_joint_reader(endpoints.rtde)?;
        let source = evade_camera::sim_source::SimCamera::start(
            cell.clone(),
            script,
            camera,
            clock.origin(),
            reader,
        )
        .map_err(|e| anyhow!("camera: {e}"))?;
        return Ok(Box::new(source));
    }
    let dir = PathBuf::from(&config.camera.source);
    let sequence = evade_camera::sequence::FrameSequence::open(
        &dir,
        config.camera.rate_hz,
        evade_camera::sequence::Playback::Paced {
            origin: clock.origin(),
        },
    )
    .map_err(|e| anyhow!("camera.source: {e}"))?;
    Ok(Box::new(sequence))
}

/// `--dry-run`: perceive the first frame (with the joints read now), plan, validate, print.
#[allow(clippy::too_many_arguments)]
fn dry_run(
    source: &mut dyn evade_camera::FrameSource,
    cell: &Scene,
    arm: &Arm,
    body: &RobotBody,
    q_now: &Joints,
    goal: &Goal,
    segmenter: Option<&evade_seg::Segmenter>,
    perception_config: &PerceptionConfig,
    config: &RunConfig,
) -> Result<ExitCode> {
    let frame = source
        .next_frame(Duration::from_secs(10))
        .map_err(|e| anyhow!("{e}"))?
        .ok_or_else(|| anyhow!("camera: no frame"))?;
    let joints = frame.joints.unwrap_or(*q_now);
    let static_cell = pipeline::static_objects(cell);
    let perceived = pipeline::perceive(
        &frame.frame,
        &joints,
        body,
        &static_cell,
        segmenter,
        perception_config,
    )?;
    let scene = pipeline::planning_scene(
        cell,
        &perceived.obstacles,
        body,
        &joints,
        config.motion.padding,
    );
    let world = pipeline::world(&scene, config.motion.padding)?;
    let planned = pipeline::plan_motion(&world, arm, q_now, goal, &config.motion)?;
    let validated = pipeline::validate(planned.trajectory.clone(), arm, &world)?;
    let summary = json!({
        "obstacles_known": perceived.known(),
        "obstacles_unknown": perceived.unknown(),
        "obstacles": serde_json::from_str::<serde_json::Value>(&perceived.obstacles.to_json()).unwrap_or_default(),
        "perception_s": perceived.total_s,
        "plan_us": planned.plan.stats.plan_us,
        "simplify_us": planned.plan.stats.simplify_us,
        "path_length_rad": pipeline::path_length(&planned.plan.path.waypoints),
        "trajectory_s": planned.trajectory.duration(),
        "start": q_now,
        "goal": validated.goal(),
        "executed": false,
    });
    println!("{summary}");
    Ok(ExitCode::SUCCESS)
}

/// The seed's teach mode: push the follower program, send mode 2, read start and end.
fn teach(link: &mut RobotLink, config: &RunConfig) -> Result<evade_ur::follower::TeachResult> {
    let listen = config
        .robot
        .listen
        .parse()
        .with_context(|| format!("robot.listen = {}", config.robot.listen))?;
    let server = FollowerServer::bind(listen).map_err(|e| anyhow!("listening on {listen}: {e}"))?;
    let port = server.local_addr().map_err(|e| anyhow!("{e}"))?.port();
    let program = follower_program(&FollowerProgram {
        host: config.robot.listen_host_for_robot.clone(),
        port,
        acceleration: 1.0,
        speed: 0.5,
        teach_end: config.task.teach_end,
    });
    link.primary()
        .send_script(&program)
        .map_err(|e| anyhow!("sending the teach program: {e}"))?;
    let session = server
        .accept(Duration::from_secs(10))
        .map_err(|e| anyhow!("waiting for the robot program: {e}"))?;
    session
        .teach(Duration::from_secs(60))
        .map_err(|e| anyhow!("teach mode: {e}"))
}
