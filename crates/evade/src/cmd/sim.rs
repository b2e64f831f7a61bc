//! `evade sim …`: the simulated cell. `render` and `dataset` drive the simulated RGB-D camera
//! of evade-camera (frame directories plus `truth.json`; JSON summary on stdout, progress on
//! stderr).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use evade_camera::RenderOptions;
use evade_camera::dataset::{self, DatasetParams, TRUTH_FILE};
use evade_camera::frame::{self, encode_color_png};
use evade_camera::randomise::{KnownColours, Randomisation};
use evade_camera::scenario::{self, RandomSceneParams};
use evade_camera::sheet::contact_sheet;
use evade_kinematics::Joints;

/// The simulation subcommands.
#[derive(Subcommand, Debug)]
pub enum SimCommand {
    /// Render one frame of a scene with the simulated RGB-D camera (frame directory + truth).
    Render(RenderArgs),
    /// Render a labelled dataset of random scenes (parallel, resumable).
    Dataset(DatasetArgs),
    /// Run a simulated UR controller (RTDE, dashboard, primary/secondary) until SIGINT/SIGTERM.
    /// Prints the bound ports as one JSON line on stdout at startup.
    Controller(ControllerArgs),
}

/// `evade sim render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A scene file (TOML/JSON) or a built-in scene: seed-cell, validation-1, validation-2,
    /// validation-3.
    pub scene: String,
    /// Robot joints `q1,…,q6` (radians unless --degrees); default the scene's start.
    #[arg(long, allow_hyphen_values = true)]
    pub joints: Option<String>,
    /// Read --joints in degrees.
    #[arg(long)]
    pub degrees: bool,
    /// Output frame directory (written atomically; replaced if it exists).
    #[arg(long)]
    pub out: PathBuf,
    /// Half resolution, 960 × 540 (intrinsics halved).
    #[arg(long)]
    pub half: bool,
    /// Exact images: no colour, exposure or depth noise, no missing or flying pixels.
    #[arg(long)]
    pub no_noise: bool,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also write a contact sheet PNG (colour | depth | labels).
    #[arg(long)]
    pub contact_sheet: Option<PathBuf>,
}

/// `evade sim dataset`.
#[derive(Args, Debug)]
pub struct DatasetArgs {
    /// Number of frames.
    #[arg(long)]
    pub count: usize,
    /// Dataset seed (the same seed gives the same frames).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory: frame_000000/, frame_000001/, … and dataset.json. Complete frames
    /// already there are kept. With `--format mcap`: the bag file.
    #[arg(long)]
    pub out: PathBuf,
    /// Half resolution, 960 × 540.
    #[arg(long)]
    pub half: bool,
    /// Exact images (no sensor noise).
    #[arg(long)]
    pub no_noise: bool,
    /// Most objects per scene.
    #[arg(long, default_value_t = 5)]
    pub max_objects: usize,
    /// `dirs`: frame directories under --out; `mcap`: one ROS 2 bag at --out with the same
    /// frames as a sequence at --frame-rate (colour, aligned depth, camera info, the camera
    /// pose on /tf per frame, /joint_states, and each frame's truth.json as JSON text in a std_msgs/String on
    /// /evade/truth).
    #[arg(long, value_enum, default_value = "dirs")]
    pub format: DatasetFormat,
    /// Frames per second of an `mcap` sequence.
    #[arg(long, default_value_t = 30.0)]
    pub frame_rate: f64,
    /// Domain randomisation, for training sets: `all` (default), `none` (the unrandomised
    /// frames: held-out sets, the README's figures), or a comma-separated list of `colours`
    /// (obj1/obj2 paint across the configured colour ranges), `light` (direction, intensity,
    /// ambient, a second light, background), `material` (diffuse, specular, shininess),
    /// `texture` (wood grain, noise, printed patterns on table and wall), `camera` (pose and
    /// intrinsics jitter), `depth` (time-of-flight errors with multipath in concave corners, or stereo quantisation and holes; needs noise on),
    /// `clutter` (distractor unknown objects). Seeded by --seed.
    #[arg(long, default_value = "all", value_name = "LIST", value_parser = parse_randomise)]
    pub randomise: Randomisation,
    /// Perception configuration (JSON or TOML) whose known objects' colour ranges the
    /// `colours` switch draws obj1's and obj2's paint from (default: the seed's, obj1 across
    /// the oranges, obj2 from red to mahogany).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

fn parse_randomise(text: &str) -> std::result::Result<Randomisation, String> {
    Randomisation::parse(text)
}

/// The colour ranges of the known objects of the perception configuration at `path` (the
/// seed's where it is `None`, and for a class it does not list).
fn known_colours(path: Option<&std::path::Path>) -> Result<KnownColours> {
    let mut colours = KnownColours::default();
    let Some(path) = path else {
        return Ok(colours);
    };
    let config = evade_vision::PerceptionConfig::load(path).context("--config")?;
    for k in &config.known {
        let slot = match k.class_id {
            evade_camera::labels::OBJ1 => &mut colours.obj1,
            evade_camera::labels::OBJ2 => &mut colours.obj2,
            _ => continue,
        };
        if let Some(ranges) = KnownColours::ranges(&k.colour.ranges) {
            *slot = ranges;
        }
    }
    Ok(colours)
}

/// What `evade sim dataset` writes.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum DatasetFormat {
    /// Frame directories (`frame_000000/`, …) and `dataset.json`.
    Dirs,
    /// One MCAP bag.
    Mcap,
}

/// Runs a `sim` subcommand.
pub fn sim(command: &SimCommand) -> Result<ExitCode> {
    match command {
        SimCommand::Render(a) => render(a),
        SimCommand::Dataset(a) => dataset_cmd(a),
        SimCommand::Controller(a) => controller(a),
    }
}

/// `evade sim controller`.
#[derive(Args, Debug)]
pub struct ControllerArgs {
    /// Robot model (ur3, ur3e, ur5, …) or a model file; a --scene's robot takes precedence.
    #[arg(long, default_value = "ur3")]
    pub model: String,
    /// Scene to check the arm against every tick (file or built-in, e.g. seed-cell): a
    /// contact is a protective stop and counts as a collision.
    #[arg(long)]
    pub scene: Option<String>,
    /// Controller rate, Hz (500 e-Series, 125 CB3; RTDE streams at most this fast and the
    /// reported controller version follows: ≤ 125 Hz reports CB3 3.15, else e-Series 5.11).
    #[arg(long, default_value_t = 500.0)]
    pub rate: f64,
    /// Interface to bind.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// RTDE port (0: ephemeral).
    #[arg(long, default_value_t = 30004)]
    pub rtde_port: u16,
    /// Dashboard port (0: ephemeral).
    #[arg(long, default_value_t = 29999)]
    pub dashboard_port: u16,
    /// Primary interface port (0: ephemeral).
    #[arg(long, default_value_t = 30001)]
    pub primary_port: u16,
    /// Secondary interface port (0: ephemeral).
    #[arg(long, default_value_t = 30002)]
    pub secondary_port: u16,
    /// Real-time interface port, URScript in like the secondary (0: ephemeral); ur_rtde's
    /// control interface uploads its script there. Default: 30003 beside the default
    /// secondary port, ephemeral when --secondary-port is given another value.
    #[arg(long)]
    pub realtime_port: Option<u16>,
    /// Start powered on with brakes released (RUNNING); `--start-running false` starts in
    /// POWER_OFF like a freshly booted robot (then: dashboard `power on`, `brake release`).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    pub start_running: bool,
    /// Start joints `q1,…,q6`, radians (default: the scene's start, else [0,-π/2,0,-π/2,0,0]).
    #[arg(long, allow_hyphen_values = true)]
    pub joints: Option<String>,
    /// Seconds after a protective stop before `unlock protective stop` is accepted.
    #[arg(long, default_value_t = 5.0)]
    pub unlock_delay: f64,
    /// Directory dashboard `load` reads URScript programs from.
    #[arg(long)]
    pub program_dir: Option<PathBuf>,
}

fn controller(args: &ControllerArgs) -> Result<ExitCode> {
    use evade_ursim::{Config, Shutdown};
    let mut config = Config {
        host: args.host.clone(),
        rtde_port: args.rtde_port,
        dashboard_port: args.dashboard_port,
        primary_port: args.primary_port,
        secondary_port: args.secondary_port,
        realtime_port: Some(
            args.realtime_port
                .unwrap_or(if args.secondary_port == 30002 {
                    30003
                } else {
                    0
                }),
        ),
        start_running: args.start_running,
        program_dir: args.program_dir.clone(),
        ..Config::default()
    }
    .with_rate(args.rate);
    config.model =
        evade_kinematics::RobotModel::from_name_or_file(&args.model).context("--model")?;
    if let Some(spec) = &args.scene {
        let scene = scenario::load_scene(spec).context("loading the scene")?;
        if scene.robot.model.name != config.model.name && args.model != "ur3" {
            tracing::warn!(scene = %scene.robot.model.name, model = %config.model.name, "--scene's robot model is used, not --model");
        }
        config = config.with_scene(scene);
    }
    if let Some(text) = &args.joints {
        config.initial_q = parse_joints(text, false)?;
    }
    if !(args.unlock_delay.is_finite() && args.unlock_delay >= 0.0) {
        bail!("--unlock-delay {}: expected seconds ≥ 0", args.unlock_delay);
    }
    config.unlock_delay = std::time::Duration::from_secs_f64(args.unlock_delay);
    let shutdown = Shutdown::new();
    let signal = shutdown.clone();
    ctrlc::set_handler(move || signal.trigger())
        .context("installing the SIGINT/SIGTERM handler")?;
    let handle = evade_ursim::run(config, shutdown).context("starting the simulated controller")?;
    let ports = handle.ports();
    let line = serde_json::json!({
        "host": args.host,
        "rtde_port": ports.rtde.port(),
        "dashboard_port": ports.dashboard.port(),
        "primary_port": ports.primary.port(),
        "secondary_port": ports.secondary.port(),
        "realtime_port": ports.realtime.map(|a| a.port()),
        "rate_hz": handle.controller().config().rate_hz,
        "model": handle.controller().config().model.name,
    });
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "{line}").context("writing to stdout")?;
        out.flush().context("writing to stdout")?;
    }
    eprintln!("simulated controller running; stop with Ctrl-C or SIGTERM");
    let controller = handle.controller().clone();
    handle.wait();
    let status = controller.status();
    let summary = serde_json::json!({
        "stopped": true,
        "controller_time_s": status.snapshot.time,
        "collisions": status.snapshot.collisions,
        "programs_run": status.program_id,
        "max_tracking_error_rad": status.tracking.max_error,
    });
    println!("{summary}");
    Ok(ExitCode::SUCCESS)
}

/// Parses `q1,…,q6` (optionally in brackets, spaces allowed).
fn parse_joints(text: &str, degrees: bool) -> Result<Joints> {
    let trimmed = text.trim().trim_start_matches('[').trim_end_matches(']');
    let values: Vec<f64> = trimmed
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<f64>()
                .with_context(|| format!("--joints: `{s}` is not a number"))
        })
        .collect::<Result<_>>()?;
    let Ok(mut q) = <Joints>::try_from(values.as_slice()) else {
        bail!(
            "--joints: expected 6 values, got {} in `{text}`",
            values.len()
        );
    };
    if q.iter().any(|v| !v.is_finite()) {
        bail!("--joints: `{text}` has a non-finite value");
    }
    if degrees {
        q = q.map(f64::to_radians);
    }
    Ok(q)
}

fn write_png_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    let temp = path.with_extension(format!("png.tmp-{}", std::process::id()));
    std::fs::write(&temp, bytes).with_context(|| format!("writing {}", temp.display()))?;
    std::fs::rename(&temp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn render(args: &RenderArgs) -> Result<ExitCode> {
    let scene = scenario::load_scene(&args.scene).context("loading the scene")?;
    let q = match &args.joints {
        Some(text) => parse_joints(text, args.degrees)?,
        None => scene.start.unwrap_or([0.0; 6]),
    };
    let camera = scenario::default_camera(args.half);
    let options = if args.no_noise {
        RenderOptions::exact()
    } else {
        RenderOptions::kinect_v2(args.seed)
    };
    let started = Instant::now();
    let (frame, truth) = scenario::render_scene(
        &args.scene,
        (!args.no_noise).then_some(args.seed),
        &scene,
        &q,
        &camera,
        &options,
    );
    let render_ms = started.elapsed().as_secs_f64() * 1e3;
    let mut files = frame::encode_frame(&frame).context("encoding the frame")?;
    files.push((TRUTH_FILE, truth.to_json().into_bytes()));
    frame::write_files_atomically(&args.out, &files)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(path) = &args.contact_sheet {
        let sheet = contact_sheet(&frame, 960);
        let bytes = encode_color_png(&sheet)
            .map_err(anyhow::Error::msg)
            .context("encoding the contact sheet")?;
        write_png_atomically(path, &bytes)?;
    }
    let summary = serde_json::json!({
        "out": args.out,
        "scene": args.scene,
        "joints": q,
        "width": frame.camera.width,
        "height": frame.camera.height,
        "render_ms": render_ms,
        "class_pixels": truth.class_pixels,
        "contact_sheet": args.contact_sheet,
    });
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(ExitCode::SUCCESS)
}

fn dataset_cmd(args: &DatasetArgs) -> Result<ExitCode> {
    if args.count == 0 {
        bail!("--count must be at least 1");
    }
    let params = DatasetParams {
        count: args.count,
        seed: args.seed,
        scenes: RandomSceneParams {
            max_objects: args.max_objects,
            half: args.half,
            noise: !args.no_noise,
            randomise: args.randomise,
            known_colours: known_colours(args.config.as_deref())?,
            ..RandomSceneParams::default()
        },
    };
    if args.format == DatasetFormat::Mcap {
        return dataset_mcap(args, &params);
    }
    let bar = indicatif::ProgressBar::new(args.count as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:40}] {pos}/{len} frames ({per_sec}, eta {eta})",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let started = Instant::now();
    let summary = dataset::generate_dataset(&args.out, &params, &|| bar.inc(1))
        .with_context(|| format!("writing the dataset to {}", args.out.display()))?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let out = serde_json::json!({
        "out": args.out,
        "count": args.count,
        "seed": args.seed,
        "written": summary.written,
        "kept": summary.kept,
        "seconds": seconds,
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}

/// Stamp of the first frame of a simulated bag (a fixed epoch, so the same seed gives the
/// same bag).
const BAG_EPOCH_S: f64 = 1_700_000_000.0;

/// `evade sim dataset --format mcap`: the frames `--format dirs` would write, as one bag.
fn dataset_mcap(args: &DatasetArgs, params: &DatasetParams) -> Result<ExitCode> {
    if !(args.frame_rate.is_finite() && args.frame_rate > 0.0) {
        bail!(
            "--frame-rate {}: expected frames per second > 0",
            args.frame_rate
        );
    }
    let started = Instant::now();
    let mut recorder = evade_bag::BagRecorder::create(
        &args.out,
        evade_bag::RecorderOptions {
            camera_tf: evade_bag::CameraTf::PerFrame,
            ..evade_bag::RecorderOptions::default()
        },
    )?;
    let bar = indicatif::ProgressBar::new(args.count as u64);
    for index in 0..args.count {
        let (frame, truth) = dataset::render_frame(params, index);
        let stamp = BAG_EPOCH_S + index as f64 / args.frame_rate;
        recorder.record_frame(&evade_camera::TimedFrame {
            index: index as u64,
            stamp,
            joints: Some(truth.joints),
            frame,
        })?;
        recorder
            .writer()
            .write_json_string("/evade/truth", stamp, &truth)?;
        bar.inc(1);
    }
    recorder.finish()?;
    bar.finish_and_clear();
    let out = serde_json::json!({
        "out": args.out,
        "format": "mcap",
        "count": args.count,
        "seed": args.seed,
        "frame_rate": args.frame_rate,
        "seconds": started.elapsed().as_secs_f64(),
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_parse_with_or_without_brackets() {
        let q = parse_joints("[0, -1.5, 1, 0.5, 0, 3]", false).unwrap();
        assert_eq!(q, [0.0, -1.5, 1.0, 0.5, 0.0, 3.0]);
        let q = parse_joints("90,0,0,0,0,-90", true).unwrap();
        assert!((q[0] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(parse_joints("1,2,3", false).is_err());
        assert!(parse_joints("1,2,3,4,5,x", false).is_err());
    }
}
