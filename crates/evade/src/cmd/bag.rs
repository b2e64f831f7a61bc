//! `evade bag …`: ROS 2 bags (MCAP). `info` lists a bag's topics; the flags that say how to
//! read one ([`BagReadArgs`]) are shared by every command that takes a bag (`perceive`,
//! `calibrate`, `bench perceive`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use evade_bag::{BagOptions, TopicSelection};
use evade_kinematics::Pose;

/// The bag subcommands.
#[derive(Subcommand, Debug)]
pub enum BagCommand {
    /// Topics of a bag: message types, counts, rates, and the frames evade would read.
    Info(InfoArgs),
}

/// `evade bag info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The bag (`.mcap`).
    pub file: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// How the frames are read (for the frame summary).
    #[command(flatten)]
    pub read: BagReadArgs,
}

/// How to read the frames of a bag (defaults: the RealSense ROS 2 wrapper's topics).
#[derive(Args, Debug, Clone, Default)]
pub struct BagReadArgs {
    /// Colour image topic (default: /camera/color/image_raw or /camera/camera/color/image_raw).
    #[arg(long, value_name = "TOPIC")]
    pub color_topic: Option<String>,
    /// Depth image topic, registered to the colour image (default: the aligned depth,
    /// /camera/aligned_depth_to_color/image_raw, else /camera/depth/image_rect_raw).
    #[arg(long, value_name = "TOPIC")]
    pub depth_topic: Option<String>,
    /// Camera info topic (default: camera_info beside the colour topic).
    #[arg(long, value_name = "TOPIC")]
    pub camera_info_topic: Option<String>,
    /// Joint state topic.
    #[arg(long, value_name = "TOPIC", default_value = "/joint_states")]
    pub joint_topic: String,
    /// The robot base frame in the bag's tf tree (ur_description: `base`; `base_link` is
    /// turned by π about z).
    #[arg(long, value_name = "FRAME", default_value = evade_bag::DEFAULT_BASE_FRAME)]
    pub base_frame: String,
    /// Camera pose `x,y,z,rx,ry,rz` in the base frame, used when the bag's tf does not reach
    /// the camera.
    #[arg(long, value_name = "X,..,RZ", allow_hyphen_values = true)]
    pub camera_to_base: Option<String>,
    /// Largest colour–depth stamp difference of a pair, seconds (default half a frame
    /// period).
    #[arg(long, value_name = "S")]
    pub pair_tolerance: Option<f64>,
}

impl BagReadArgs {
    /// The reader options of these flags.
    pub fn options(&self) -> Result<BagOptions> {
        let camera_to_base = match &self.camera_to_base {
            None => None,
            Some(text) => {
                let v: Vec<f64> = text
                    .split(',')
                    .map(|s| {
                        s.trim()
                            .parse::<f64>()
                            .with_context(|| format!("--camera-to-base: `{s}` is not a number"))
                    })
                    .collect::<Result<_>>()?;
                let Ok(p) = <[f64; 6]>::try_from(v.as_slice()) else {
                    bail!("--camera-to-base needs 6 numbers x,y,z,rx,ry,rz, got `{text}`");
                };
                if p.iter().any(|x| !x.is_finite()) {
                    bail!("--camera-to-base: `{text}` has a non-finite value");
                }
                Some(Pose::from_ur(p))
            }
        };
        Ok(BagOptions {
            topics: TopicSelection {
                color: self.color_topic.clone(),
                depth: self.depth_topic.clone(),
                camera_info: self.camera_info_topic.clone(),
                joint_states: Some(self.joint_topic.clone()),
            },
            base_frame: self.base_frame.clone(),
            camera_to_base,
            pair_tolerance: self.pair_tolerance,
            ..BagOptions::default()
        })
    }
}

/// Whether a path names a bag rather than a frame directory (an `.mcap` file).
pub fn is_bag(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
        && !path.is_dir()
}

/// Runs a `bag` subcommand.
pub fn bag(command: &BagCommand) -> Result<ExitCode> {
    match command {
        BagCommand::Info(a) => info(a),
    }
}

fn info(a: &InfoArgs) -> Result<ExitCode> {
    let info = evade_bag::bag_info(&a.file)?;
    // The frames as `perceive` and `run` would read them; a bag without them is still listed.
    let frames = evade_bag::Bag::open(&a.file, &a.read.options()?);
    if a.json {
        let frames_json = match &frames {
            Ok(b) => serde_json::json!({
                "color_topic": b.color_topic,
                "depth_topic": b.depth_topic,
                "camera_info_topic": b.camera_info_topic,
                "camera_frame": b.camera_frame,
                "frames": b.frames().len(),
                "unpaired_color": b.unpaired,
                "period_s": b.period(),
                "joints": b.has_joints(),
            }),
            Err(e) => serde_json::json!({"error": e.to_string()}),
        };
        let mut v = serde_json::to_value(&info)?;
        v["rgbd"] = frames_json;
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("file:      {}", info.path.display());
    println!(
        "size:      {:.1} MiB",
        info.bytes as f64 / (1024.0 * 1024.0)
    );
    println!("messages:  {}", info.messages);
    println!(
        "duration:  {:.3} s (from {:.3} s)",
        info.duration_s, info.start_s
    );
    let w_topic = info
        .topics
        .iter()
        .map(|t| t.topic.len())
        .max()
        .unwrap_or(5)
        .max(5);
    let w_type = info
        .topics
        .iter()
        .map(|t| t.message_type.len())
        .max()
        .unwrap_or(4)
        .max(4);
    println!(
        "{:<w_topic$}  {:<w_type$}  {:>8}  {:>9}  encoding",
        "topic", "type", "count", "rate Hz"
    );
    for t in &info.topics {
        let rate = t
            .rate_hz
            .map_or_else(|| "-".to_string(), |r| format!("{r:.2}"));
        println!(
            "{:<w_topic$}  {:<w_type$}  {:>8}  {:>9}  {}",
            t.topic, t.message_type, t.count, rate, t.encoding
        );
    }
    match frames {
        Ok(b) => println!(
            "rgb-d:     {} frames ({} + {}, {}), {} colour images without depth, period {}, joints {}",
            b.frames().len(),
            b.color_topic,
            b.depth_topic,
            b.camera_info_topic,
            b.unpaired,
            b.period()
                .map_or_else(|| "-".into(), |p| format!("{p:.4} s")),
            if b.has_joints() { "yes" } else { "no" },
        ),
        Err(e) => println!("rgb-d:     not readable as frames: {e}"),
    }
    Ok(ExitCode::SUCCESS)
}
