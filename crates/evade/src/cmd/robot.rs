//! `evade robot`: the robot's collision model for people and scripts, JSON on stdout.

use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use evade_geometry::{RobotBody, Scene, ToolGeometry};
use evade_kinematics::{Joints, RobotModel};
use serde::Deserialize;
use serde_json::{Value, json};

use super::kin::{parse_numbers, parse_tcp, six};

/// `evade robot …`.
#[derive(Subcommand, Debug)]
pub enum RobotCommand {
    /// The collision spheres (centre in the base frame, radius, link) at joint angles.
    Spheres(SpheresArgs),
    /// How far each link's sphere model reaches beyond its documented housings (largest and
    /// mean outward distance of the spheres' outer surface, sampled, and the exact bound
    /// radius − depth of the centre), per UR model.
    Tightness(TightnessArgs),
}

/// `evade robot tightness`.
#[derive(Args, Debug)]
pub struct TightnessArgs {
    /// UR models to report, comma-separated (built-in names or model files).
    #[arg(long, default_value = "ur3,ur3e,ur5,ur5e,ur10,ur10e,ur16e")]
    robot: String,
    /// Points sampled on each sphere's surface.
    #[arg(long, default_value_t = 400)]
    points: usize,
    /// Which sphere cover: `tight` (≤ 5 mm beyond the housings) or `fast` (the default
    /// collision model of scenes: fewer, larger spheres).
    #[arg(long, default_value = "tight")]
    collision: String,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn tightness(a: &TightnessArgs) -> Result<ExitCode> {
    if a.points < 20 {
        bail!("--points {} must be at least 20", a.points);
    }
    let cover = evade_geometry::CollisionModel::parse(&a.collision)
        .with_context(|| format!("--collision {}: expected fast or tight", a.collision))?;
    let mut all = Vec::new();
    for name in a.robot.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let model =
            RobotModel::from_name_or_file(name).with_context(|| format!("--robot {name}"))?;
        let links = evade_geometry::tightness::sphere_excess(&model, None, cover, a.points);
        all.push((model.name.clone(), links));
    }
    if a.json {
        let out: Vec<Value> = all
            .iter()
            .map(|(m, links)| json!({"robot": m, "links": links}))
            .collect();
        println!("{}", serde_json::to_string(&out)?);
        return Ok(ExitCode::SUCCESS);
    }
    for (m, links) in &all {
        println!(
            "{m}: sphere model beyond the housings (outer surface, {} points a sphere)",
            a.points
        );
        println!(
            "  {:<16}{:>8}{:>10}{:>12}{:>12}{:>12}",
            "link", "spheres", "housings", "max mm", "mean mm", "bound mm"
        );
        for l in links {
            println!(
                "  {:<16}{:>8}{:>10}{:>12.2}{:>12.2}{:>12.2}",
                l.link,
                l.spheres,
                l.housings,
                1e3 * l.max_excess_m,
                1e3 * l.mean_excess_m,
                1e3 * l.bound_m
            );
        }
        let total: usize = links.iter().map(|l| l.spheres).sum();
        println!("  {:<16}{:>8}", "all links", total);
    }
    Ok(ExitCode::SUCCESS)
}

/// `evade robot spheres`.
#[derive(Args, Debug)]
pub struct SpheresArgs {
    /// Robot model: ur3 (default), ur3e, ur5, ur5e, ur10, ur10e, ur16e, or a model file.
    #[arg(long, default_value = "ur3")]
    robot: String,
    /// A URDF robot instead of a UR model (spheres from its collision elements).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["scene", "tool"])]
    robot_urdf: Option<PathBuf>,
    /// SRDF for `--robot-urdf`.
    #[arg(long, value_name = "FILE", requires = "robot_urdf")]
    robot_srdf: Option<PathBuf>,
    /// Take the robot (model or URDF, tool, TCP) from a scene file.
    #[arg(long, value_name = "FILE", conflicts_with = "tool")]
    scene: Option<PathBuf>,
    /// A cylindrical tool on the flange: `radius,length` (metres).
    #[arg(long, value_name = "R,L")]
    tool: Option<String>,
    /// Tool centre point in the flange frame (`x,y,z` or `x,y,z,rx,ry,rz`); its position in
    /// the base frame is printed as `tcp` (UR models only).
    #[arg(long, value_name = "X,Y,Z[,RX,RY,RZ]", allow_hyphen_values = true)]
    tcp: Option<String>,
    /// Joint angles `q1,..,q6` in radians (degrees with `--deg`).
    #[arg(
        long,
        value_name = "Q1,..,Q6",
        allow_hyphen_values = true,
        required_unless_present = "input"
    )]
    joints: Option<String>,
    /// Joint angles in degrees.
    #[arg(long)]
    deg: bool,
    /// JSON Lines batch: `{"joints":[6 rad]}` per line (`-` = stdin); one output line each.
    #[arg(long, value_name = "FILE", conflicts_with = "joints")]
    input: Option<String>,
}

/// Runs an `evade robot` subcommand.
pub fn robot(cmd: &RobotCommand) -> Result<ExitCode> {
    match cmd {
        RobotCommand::Spheres(a) => spheres(a),
        RobotCommand::Tightness(a) => tightness(a),
    }
}

struct Setup {
    body: RobotBody,
    tcp: Option<evade_kinematics::Pose>,
}

fn setup(args: &SpheresArgs) -> Result<Setup> {
    if let Some(path) = &args.scene {
        let scene = Scene::from_file(path)?;
        let body = scene.robot.body()?;
        let tcp = body.arm().map(|_| scene.robot.tcp);
        return Ok(Setup { body, tcp });
    }
    if let Some(urdf) = &args.robot_urdf {
        let body = RobotBody::from_urdf_file(urdf, args.robot_srdf.as_deref())?;
        if args.tcp.is_some() {
            bail!("--tcp is for UR models; a URDF robot has no flange convention here");
        }
        return Ok(Setup { body, tcp: None });
    }
    let model = RobotModel::from_name_or_file(&args.robot)
        .with_context(|| format!("--robot {}", args.robot))?;
    let tool = match &args.tool {
        None => None,
        Some(t) => {
            let v = parse_numbers(t, "--tool")?;
            if v.len() != 2 || v.iter().any(|x| *x <= 0.0) {
                bail!("--tool: expected `radius,length` (two positive lengths), got {t}");
            }
            Some(ToolGeometry {
                radius: v[0],
                length: v[1],
            })
        }
    };
    let tcp = match &args.tcp {
        None => None,
        Some(s) => Some(parse_tcp(&parse_numbers(s, "--tcp")?).context("--tcp")?),
    };
    Ok(Setup {
        body: RobotBody::ur(&model, tool.as_ref()),
        tcp,
    })
}

fn spheres_json(setup: &Setup, q: &Joints) -> Value {
    let spheres: Vec<Value> = setup
        .body
        .spheres_at(q)
        .iter()
        .map(|s| {
            json!({
                "link": setup.body.link_name(s.link),
                "center": s.center.to_array(),
                "radius": s.radius,
            })
        })
        .collect();
    let mut out = json!({ "spheres": spheres });
    if let (Some(tcp), Some(_)) = (&setup.tcp, setup.body.arm()) {
        let flange = setup.body.frames(q)[6];
        out["tcp"] = json!((flange * *tcp).translation.to_array());
    }
    out
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Line {
    joints: Vec<f64>,
}

fn spheres(args: &SpheresArgs) -> Result<ExitCode> {
    let setup = setup(args)?;
    let Some(input) = &args.input else {
        let text = args.joints.as_deref().unwrap_or_default();
        let mut q = six(&parse_numbers(text, "--joints")?, "--joints")?;
        if args.deg {
            q = q.map(f64::to_radians);
        }
        println!("{}", spheres_json(&setup, &q));
        return Ok(ExitCode::SUCCESS);
    };
    let reader: Box<dyn BufRead> = if input == "-" {
        Box::new(std::io::stdin().lock())
    } else {
        let file = std::fs::File::open(input).with_context(|| format!("--input {input}"))?;
        Box::new(std::io::BufReader::new(file))
    };
    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    for (i, line) in reader.lines().enumerate() {
        let line = line.with_context(|| format!("{input}: reading line {}", i + 1))?;
        if line.trim().is_empty() {
            continue;
        }
        let value = serde_json::from_str::<Line>(&line)
            .map_err(anyhow::Error::from)
            .and_then(|l| six(&l.joints, "joints"))
            .map(|q| if args.deg { q.map(f64::to_radians) } else { q })
            .map(|q| spheres_json(&setup, &q))
            .unwrap_or_else(|e| json!({ "error": format!("line {}: {e:#}", i + 1) }));
        writeln!(out, "{value}")?;
    }
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}
