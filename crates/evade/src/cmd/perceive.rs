//! `evade perceive`, `evade calibrate` and `evade bench perceive`: an RGB-D frame directory to
//! obstacles in the robot base frame, the camera's extrinsics from a frame of the robot, and
//! per-stage timings of the perception pipeline.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use evade_camera::Frame;
use evade_geometry::Scene;
use evade_kinematics::Joints;
use evade_vision::{
    CalibrationConfig, OrganisedCloud, PerceptionConfig, PreparedFrame, perceive, robot_spheres,
    robot_surfaces, static_boxes,
};
use serde_json::json;

/// Flags shared by the perception commands.
#[derive(Args, Debug, Clone)]
pub struct FrameArgs {
    /// Frame directory (`color.png`, `depth.png`, `camera.json`, optional `labels.png`), or
    /// a ROS 2 bag (`.mcap`: colour, registered depth, camera info, tf, joint states).
    pub frame_dir: PathBuf,
    /// Of a bag: the frame nearest this many seconds after its first frame (default: the
    /// first frame).
    #[arg(long, value_name = "S", conflicts_with = "index")]
    pub at: Option<f64>,
    /// Of a bag: the frame of this colour message index.
    #[arg(long, value_name = "N")]
    pub index: Option<u64>,
    /// How a bag is read.
    #[command(flatten)]
    pub bag: crate::cmd::bag::BagReadArgs,
    /// Robot joints at capture time, radians: `q1,q2,q3,q4,q5,q6` (for the self-filter).
    /// Default: the joints of the frame's `truth.json` if it has one.
    #[arg(long, value_name = "Q1,..,Q6", allow_hyphen_values = true)]
    pub joints: Option<String>,
    /// Per-pixel class ids (8-bit PNG, the camera's label ids), e.g. from `evade seg predict`:
    /// then no recogniser runs. Default: none — `evade perceive`'s `--recogniser` classifies
    /// the pixels (the other commands: the label-free one), even when the frame directory has
    /// a ground-truth `labels.png` (pass it here to use it).
    #[arg(long, value_name = "PNG")]
    pub labels: Option<PathBuf>,
    /// Scene giving the robot and the static cell (table, wall): a built-in name or a scene
    /// file.
    #[arg(long, default_value = "seed-cell")]
    pub scene: String,
    /// Perception configuration (JSON, or TOML for a `.toml` file; missing fields take their
    /// defaults), e.g. the known objects (`known`: name, class id, shape, size, colour).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// What classifies a frame's pixels in `evade perceive` before the geometric stages.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PerceiveRecogniser {
    /// The segmentation network with its boundary refiner and the size check, as `evade run`
    /// and `evade demo` (the shipped weights unless --weights).
    Cnn,
    /// The label-free recogniser: the known objects' colour models, then their sizes.
    Colour,
    /// None: nothing is a known object; everything seen is an unknown obstacle.
    None,
}

/// `evade perceive`.
#[derive(Args, Debug)]
pub struct PerceiveArgs {
    #[command(flatten)]
    frame: FrameArgs,
    /// What classifies the pixels (default `cnn`, as `evade run` and `evade demo`); not with
    /// --labels, which gives the classes.
    #[arg(long, value_enum, value_name = "cnn|colour|none")]
    recogniser: Option<PerceiveRecogniser>,
    /// The network of `--recogniser cnn`.
    #[command(flatten)]
    segmenter: crate::cmd::seg::SegmenterArgs,
    /// Output obstacle file.
    #[arg(long, value_name = "JSON")]
    out: PathBuf,
    /// Also write the overlay (segmentation and obstacle outlines over the colour image).
    #[arg(long, value_name = "PNG")]
    overlay: Option<PathBuf>,
    /// Also write the class the pipeline decided for every pixel (8-bit PNG, the camera's
    /// label ids, as `evade seg predict`): the input labels, with each fitted known object's
    /// pixels given the class decided for the whole object and unknown obstacles' pixels
    /// marked unknown.
    #[arg(long, value_name = "PNG")]
    classes: Option<PathBuf>,
}

/// `evade calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    #[command(flatten)]
    frame: FrameArgs,
    /// Write a copy of `camera.json` with the estimated `camera_to_base` here.
    #[arg(long, value_name = "JSON")]
    out: Option<PathBuf>,
}

/// `evade bench perceive`.
#[derive(Args, Debug)]
pub struct BenchPerceiveArgs {
    #[command(flatten)]
    frame: FrameArgs,
    /// Repetitions (the median is reported).
    #[arg(long, default_value_t = 20)]
    iterations: usize,
}

fn parse_joints(text: &str) -> Result<Joints> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .with_context(|| format!("--joints: `{s}` is not a number"))
        })
        .collect::<Result<_>>()?;
    if v.len() != 6 || v.iter().any(|x| !x.is_finite()) {
        bail!("--joints needs 6 finite numbers (radians), got `{text}`");
    }
    Ok([v[0], v[1], v[2], v[3], v[4], v[5]])
}

struct Loaded {
    scene: Scene,
    frame: Frame,
    prepared: PreparedFrame,
    joints: Option<Joints>,
    config: PerceptionConfig,
}

/// The frame of `--frame-dir`: a frame directory, or the frame of a bag chosen by `--at` /
/// `--index`, with the joints the bag gives at its stamp.
fn read_input(a: &FrameArgs) -> Result<(Frame, Option<Joints>)> {
    if !crate::cmd::bag::is_bag(&a.frame_dir) {
        if a.at.is_some() || a.index.is_some() {
            bail!(
                "--at and --index choose a frame of a bag (.mcap); {} is a frame directory",
                a.frame_dir.display()
            );
        }
        let frame = evade_camera::read_frame(&a.frame_dir)
            .with_context(|| format!("reading frame {}", a.frame_dir.display()))?;
        return Ok((frame, None));
    }
    let bag = evade_bag::Bag::open(&a.frame_dir, &a.bag.options()?)?;
    let position = match (a.at, a.index) {
        (Some(t), _) => bag.frame_at(t)?,
        (None, Some(n)) => bag.frame_with_index(n)?,
        (None, None) => 0,
    };
    let timed = bag.frame(position)?;
    tracing::info!(index = timed.index, stamp = timed.stamp, "bag frame");
    Ok((timed.frame, timed.joints))
}

fn load(a: &FrameArgs) -> Result<Loaded> {
    // The configuration first: a wrong one is refused before any frame is read.
    let mut config = read_config(a.config.as_deref())?;
    let (frame, bag_joints) = read_input(a)?;
    let scene = evade_camera::scenario::load_scene(&a.scene)
        .with_context(|| format!("--scene {}", a.scene))?;
    let labels = match &a.labels {
        Some(p) => {
            let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
            let img = evade_camera::frame::decode_labels_png(&bytes)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            if (img.width, img.height) != (frame.camera.width, frame.camera.height) {
                bail!(
                    "{}: label image is {}×{} but camera.json says {}×{}",
                    p.display(),
                    img.width,
                    img.height,
                    frame.camera.width,
                    frame.camera.height
                );
            }
            Some(img.data)
        }
        None => None,
    };
    let mut prepared = PreparedFrame::new(&frame, labels)
        .with_context(|| format!("frame {}", a.frame_dir.display()))?;
    if a.labels.is_none() {
        prepared.labels = None;
    }
    let joints = match &a.joints {
        Some(t) => Some(parse_joints(t)?),
        None if bag_joints.is_some() => bag_joints,
        None if crate::cmd::bag::is_bag(&a.frame_dir) => None,
        None => truth_joints(&a.frame_dir)?,
    };
    if joints.is_none() {
        tracing::warn!(
            "no --joints, no truth.json and no joint states in the bag: the self-filter is off, the robot may show up as an obstacle"
        );
    }
    if a.config.is_none() {
        let boxes = static_boxes(&scene.objects);
        if !boxes.is_empty() {
            config.static_boxes = boxes;
        }
    }
    Ok(Loaded {
        scene,
        frame,
        prepared,
        joints,
        config,
    })
}

/// The perception configuration of `--config` (JSON, or TOML for `.toml`; missing fields take
/// their defaults; validated, errors naming the file and the field), or the defaults.
fn read_config(path: Option<&Path>) -> Result<PerceptionConfig> {
    let Some(p) = path else {
        return Ok(PerceptionConfig::default());
    };
    PerceptionConfig::load(p).context("--config")
}

/// The joints of the frame's `truth.json`, if it has one (a present but invalid one is an
/// error, not silently no self-filter).
fn truth_joints(dir: &Path) -> Result<Option<Joints>> {
    let path = dir.join("truth.json");
    if !path.is_file() {
        return Ok(None);
    }
    Ok(Some(evade_camera::scenario::Truth::read(&path)?.joints))
}

fn spheres(l: &Loaded) -> Result<Vec<evade_vision::Sphere>> {
    match l.joints {
        Some(q) => {
            let body = l.scene.robot.body().context("robot body of the scene")?;
            Ok(robot_spheres(&body, &q))
        }
        None => Ok(Vec::new()),
    }
}

/// The recogniser `evade perceive` runs, chosen from its flags before any frame is read.
enum Chosen {
    /// `--labels` gave the classes.
    Labels,
    Cnn(Box<evade_seg::Segmenter>),
    Colour,
    None,
}

impl Chosen {
    fn of(a: &PerceiveArgs) -> Result<Chosen> {
        let seg = &a.segmenter;
        let cnn_flags = seg.weights.is_some() || seg.refiner.is_some() || seg.no_size_check;
        if a.frame.labels.is_some() {
            if a.recogniser.is_some() || cnn_flags {
                bail!(
                    "--labels gives the pixel classes, so no recogniser runs: drop --recogniser \
                     (and --weights, --refiner, --no-size-check), or drop --labels"
                );
            }
            return Ok(Chosen::Labels);
        }
        let recogniser = a.recogniser.unwrap_or(PerceiveRecogniser::Cnn);
        if recogniser != PerceiveRecogniser::Cnn && cnn_flags {
            bail!(
                "--weights, --refiner and --no-size-check choose the network of --recogniser cnn"
            );
        }
        Ok(match recogniser {
            PerceiveRecogniser::Cnn => Chosen::Cnn(Box::new(seg.segmenter()?)),
            PerceiveRecogniser::Colour => Chosen::Colour,
            PerceiveRecogniser::None => Chosen::None,
        })
    }
}

/// The CNN's labels of a loaded frame (with the size check of the configuration's known
/// objects unless `--no-size-check`), and the seconds they took.
fn cnn_labels(
    seg: &evade_seg::Segmenter,
    size_check: bool,
    l: &Loaded,
) -> Result<(Vec<u8>, usize)> {
    if l.frame.camera.depth_sensor.is_some() && seg.needs_depth() {
        bail!(
            "the segmentation network reads depth registered to the colour image; this \
             frame's depth is on a separate sensor's grid (use --recogniser colour, or register \
             the depth)"
        );
    }
    let check = size_check.then(|| crate::pipeline::size_check(&l.config));
    let (labels, decisions) = crate::pipeline::segment_frame(seg, &l.frame, check.as_ref())?;
    Ok((labels, decisions.len()))
}

/// `evade perceive FRAME_DIR --out obstacles.json [--overlay PNG]`.
pub fn perceive_cmd(a: &PerceiveArgs) -> Result<ExitCode> {
    let chosen = Chosen::of(a)?;
    let mut l = load(&a.frame)?;
    let spheres = spheres(&l)?;
    let t = Instant::now();
    let recogniser = match &chosen {
        Chosen::Labels => json!({
            "kind": "none",
            "why": "--labels gave the pixel classes",
            "labels": a.frame.labels,
        }),
        Chosen::Cnn(seg) => {
            let size_check = !a.segmenter.no_size_check;
            let (labels, relabelled) = cnn_labels(seg, size_check, &l)?;
            l.prepared.labels = Some(labels);
            json!({
                "kind": "cnn",
                "weights": a.segmenter.weights.as_ref().map_or("shipped".into(), |p| p.display().to_string()),
                "network": seg.network_fingerprint(),
                "refiner": seg.refiner().map(|r| json!({
                    "file": a.segmenter.refiner.clone().unwrap_or_else(|| "shipped".into()),
                    "trained_for": r.network(),
                })),
                "size_check": size_check,
                "size_check_regions_relabelled": relabelled,
                "seconds": t.elapsed().as_secs_f64(),
            })
        }
        Chosen::Colour => json!({
            "kind": "colour",
            "known": l.config.known.iter().map(|k| &k.name).collect::<Vec<_>>(),
        }),
        Chosen::None => {
            l.config.known.clear();
            json!({"kind": "none", "why": "--recogniser none: every obstacle is unknown"})
        }
    };
    let p = perceive(&l.prepared.view(), &spheres, &l.config).context("perception")?;
    let json = p.obstacles.to_json();
    evade_vision::overlay::write_atomic(&a.out, format!("{json}\n").as_bytes())
        .with_context(|| format!("writing {}", a.out.display()))?;
    if let Some(path) = &a.overlay {
        let img = evade_vision::overlay::render_overlay(
            &l.prepared.camera,
            &l.prepared.base_from_camera,
            &l.prepared.rgb,
            &p.pixel_classes,
            &p.obstacles.obstacles,
        )?;
        img.write_png(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &a.classes {
        let camera = &l.prepared.camera;
        evade_seg::image::write_labels(path, camera.width, camera.height, &p.pixel_classes)?;
    }
    let summary: Vec<_> = p
        .obstacles
        .obstacles
        .iter()
        .map(|o| json!({"label": o.label.name(), "shape": o.shape, "center": o.center, "points": o.points}))
        .collect();
    println!(
        "{}",
        serde_json::to_string_pretty(&json!({
            "out": a.out,
            "obstacles": summary,
            "recogniser": recogniser,
            "labels": if a.frame.labels.is_some() { "given" } else { "none" },
            "self_filter": l.joints.is_some(),
            "timings_s": p.timings,
        }))?
    );
    Ok(ExitCode::SUCCESS)
}

/// `evade calibrate FRAME_DIR --joints Q`.
pub fn calibrate_cmd(a: &CalibrateArgs) -> Result<ExitCode> {
    let l = load(&a.frame)?;
    let Some(q) = l.joints else {
        bail!("calibrate needs the robot's joints at capture time: --joints q1,..,q6");
    };
    let cloud = match &l.prepared.rays {
        Some(r) => OrganisedCloud::from_depth_rays(
            &l.prepared.camera,
            r,
            &l.prepared.depth,
            l.prepared.depth_scale,
            l.config.max_range,
        ),
        None => OrganisedCloud::from_depth(
            &l.prepared.camera,
            &l.prepared.depth,
            l.prepared.depth_scale,
            l.config.max_range,
        ),
    }?;
    let mask: Option<Vec<bool>> = l.prepared.labels.as_ref().map(|lab| {
        lab.iter()
            .map(|&c| evade_vision::Class::from_id(c).is_robot())
            .collect()
    });
    let model = robot_surfaces(&l.scene.robot, &q);
    let cal = evade_vision::calibrate(
        &cloud,
        mask.as_deref(),
        &model,
        l.prepared.base_from_camera,
        &CalibrationConfig::default(),
    )
    .context("calibration")?;
    if let Some(out) = &a.out {
        let mut camera = l.frame.camera.clone();
        camera.base_from_camera = match &camera.depth_sensor {
            Some(ds) => cal.base_from_camera * ds.color_from_depth.inverse(),
            None => cal.base_from_camera,
        };
        evade_vision::overlay::write_atomic(out, camera.to_json().as_bytes())
            .with_context(|| format!("writing {}", out.display()))?;
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&json!({
            "camera_to_base": cal.base_from_camera.to_matrix(),
            "camera_to_base_ur": cal.base_from_camera.to_ur(),
            "initial_ur": cal.initial.to_ur(),
            "rms_before_m": cal.rms_before,
            "rms_after_m": cal.rms_after,
            "inliers": cal.inliers,
            "iterations": cal.iterations,
            "converged": cal.converged,
            "correction_m": cal.correction.0,
            "correction_rad": cal.correction.1,
        }))?
    );
    Ok(ExitCode::SUCCESS)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { 0.0 } else { v[v.len() / 2] }
}

/// `evade bench perceive FRAME_DIR`: median seconds per stage.
pub fn bench_perceive(a: &BenchPerceiveArgs) -> Result<ExitCode> {
    if a.iterations == 0 {
        bail!("--iterations must be at least 1");
    }
    let l = load(&a.frame)?;
    let spheres = spheres(&l)?;
    let mut decode = Vec::new();
    let mut stages: Vec<evade_vision::StageTimings> = Vec::new();
    let mut obstacles = 0;
    for _ in 0..a.iterations {
        let t = Instant::now();
        let frame = read_input(&a.frame)?;
        std::hint::black_box(&frame);
        decode.push(t.elapsed().as_secs_f64());
        let p = perceive(&l.prepared.view(), &spheres, &l.config)?;
        obstacles = p.obstacles.obstacles.len();
        stages.push(p.timings);
    }
    let m = |f: fn(&evade_vision::StageTimings) -> f64| {
        let mut v: Vec<f64> = stages.iter().map(f).collect();
        median(&mut v) * 1e3
    };
    println!(
        "{}",
        serde_json::to_string_pretty(&json!({
            "frame": a.frame.frame_dir,
            "pixels": l.prepared.camera.pixels(),
            "labels": l.prepared.labels.is_some(),
            "iterations": a.iterations,
            "threads": rayon_threads(),
            "obstacles": obstacles,
            "median_ms": {
                "decode": median(&mut decode) * 1e3,
                "back_project": m(|t| t.back_project),
                "segmentation": m(|t| t.segmentation),
                "voxel_downsample": m(|t| t.voxel_downsample),
                "self_filter": m(|t| t.self_filter),
                "fitting": m(|t| t.fitting),
                "clustering": m(|t| t.clustering),
                "shadow": m(|t| t.shadow),
                "total_without_decode": m(|t| t.total),
            }
        }))?
    );
    Ok(ExitCode::SUCCESS)
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Which recogniser `evade perceive-eval` runs before the geometric stages.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EvalRecogniser {
    /// The label-free recogniser (hue band and size), as `evade perceive` without --labels.
    Colour,
    /// The shipped segmentation network (or --weights), as `evade demo`.
    Cnn,
    /// The frame's ground-truth `labels.png`: the geometric stages with perfect segmentation.
    TruthLabels,
}

/// `evade perceive-eval`.
#[derive(Args, Debug)]
pub struct PerceiveEvalArgs {
    /// Simulated frame directories (with `truth.json`), or directories holding them.
    #[arg(long, num_args = 1.., required = true)]
    data: Vec<PathBuf>,
    /// What classifies the pixels.
    #[arg(long, value_enum, default_value = "colour")]
    recogniser: EvalRecogniser,
    /// The network for `--recogniser cnn`.
    #[command(flatten)]
    segmenter: crate::cmd::seg::SegmenterArgs,
    /// Scene giving the robot and the static cell (table, wall): a built-in name or a scene
    /// file.
    #[arg(long, default_value = "seed-cell")]
    scene: String,
    /// Perception configuration (JSON, or TOML for a `.toml` file; missing fields take their
    /// defaults).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print JSON (every frame's score) instead of the summary.
    #[arg(long)]
    json: bool,
}

/// The frame directories under each of `data` that carry a ground truth.
fn truth_frames(data: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let is_frame = |p: &Path| p.join("color.png").is_file() && p.join("truth.json").is_file();
    let mut frames = Vec::new();
    for dir in data {
        if is_frame(dir) {
            frames.push(dir.clone());
            continue;
        }
        let entries =
            std::fs::read_dir(dir).with_context(|| format!("--data {}", dir.display()))?;
        let mut found: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| is_frame(p))
            .collect();
        if found.is_empty() {
            bail!(
                "--data {}: neither a frame directory with truth.json nor a directory of them",
                dir.display()
            );
        }
        found.sort();
        frames.extend(found);
    }
    Ok(frames)
}

/// `evade perceive-eval --data DIR…`: the perception targets measured on simulated frames.
pub fn perceive_eval_cmd(a: &PerceiveEvalArgs) -> Result<ExitCode> {
    use evade_vision::score::{ScoreConfig, TruthItem, score_frame};
    let frames = truth_frames(&a.data)?;
    let cell = evade_camera::scenario::load_scene(&a.scene)
        .with_context(|| format!("--scene {}", a.scene))?;
    let body = cell.robot.body().context("robot body of the scene")?;
    let static_cell = crate::pipeline::static_objects(&cell);
    let segmenter = match a.recogniser {
        EvalRecogniser::Cnn => Some(a.segmenter.segmenter()?),
        _ => None,
    };
    let config = read_config(a.config.as_deref())?;
    let cfg = ScoreConfig::default();
    let mut scores = Vec::with_capacity(frames.len());
    // The pipeline's final class of every pixel (the recogniser's labels, with each fitted
    // known object's pixels given the class decided for the object and unknown obstacles'
    // pixels marked unknown) against the frame's true labels.
    let mut pixels = evade_seg::eval::Confusion::new(evade_camera::labels::CLASS_COUNT);
    for dir in &frames {
        let frame = evade_camera::read_frame(dir)
            .with_context(|| format!("reading frame {}", dir.display()))?;
        let truth = evade_camera::scenario::Truth::read(&dir.join("truth.json"))?;
        let perceived = match a.recogniser {
            EvalRecogniser::Cnn | EvalRecogniser::Colour => crate::pipeline::perceive_with(
                &frame,
                &truth.joints,
                &body,
                &static_cell,
                segmenter.as_ref(),
                !a.segmenter.no_size_check,
                &config,
            ),
            EvalRecogniser::TruthLabels => {
                let Some(labels) = &frame.labels else {
                    bail!("{}: no labels.png", dir.display());
                };
                crate::pipeline::perceive_labelled(
                    &frame,
                    &truth.joints,
                    &body,
                    &static_cell,
                    Some(labels.data.clone()),
                    &config,
                )
            }
        };
        let perceived = perceived.with_context(|| format!("perceiving {}", dir.display()))?;
        if let Some(labels) = &frame.labels {
            pixels
                .add(&labels.data, &perceived.pixel_classes)
                .with_context(|| format!("{}: scoring pixel classes", dir.display()))?;
        }
        let obstacles = perceived.obstacles;
        let objects: Vec<evade_geometry::Object> =
            truth.objects.iter().map(|t| t.object()).collect();
        let items: Vec<TruthItem> = objects
            .iter()
            .zip(&truth.objects)
            .map(|(object, t)| TruthItem {
                object,
                visible_pixels: Some(t.visible_pixels),
            })
            .collect();
        let s = score_frame(
            &items,
            &obstacles.obstacles,
            frame.camera.base_from_camera.translation,
            frame.camera.fx,
            &cfg,
        );
        scores.push((dir.clone(), s, obstacles));
    }
    let known: Vec<(&PathBuf, &evade_vision::score::KnownScore)> = scores
        .iter()
        .flat_map(|(d, s, _)| s.known.iter().map(move |k| (d, k)))
        .collect();
    let unknown: Vec<(&PathBuf, &evade_vision::score::UnknownScore)> = scores
        .iter()
        .flat_map(|(d, s, _)| s.unknown.iter().map(move |u| (d, u)))
        .collect();
    let centre: Vec<f64> = known.iter().filter_map(|(_, k)| k.centre_error).collect();
    let max_of = |f: fn(&evade_vision::score::KnownScore) -> Option<f64>| {
        known
            .iter()
            .filter_map(|(_, k)| f(k))
            .fold(0.0f64, f64::max)
    };
    let quantile = |q: f64| evade_vision::fit::quantile(&mut centre.clone(), q).unwrap_or(0.0);
    let within = known
        .iter()
        .filter(|(_, k)| k.within(cfg.known_tolerance))
        .count();
    let missing = known
        .iter()
        .filter(|(_, k)| k.centre_error.is_none())
        .count();
    let covered = unknown
        .iter()
        .filter(|(_, u)| u.coverage >= cfg.min_coverage)
        .count();
    let min_cover = |it: &mut dyn Iterator<Item = f64>| it.fold(1.0f64, f64::min);
    let false_obstacles: usize = scores.iter().map(|(_, s, _)| s.false_obstacles.len()).sum();
    let unmeasured: usize = scores.iter().map(|(_, s, _)| s.unmeasured.len()).sum();
    let pixel_report = pixels.report();
    let summary = json!({
        "frames": scores.len(),
        "recogniser": format!("{:?}", a.recogniser).to_lowercase(),
        "known": {
            "measured": known.len(),
            "within_1cm": within,
            "missing": missing,
            "centre_error_m": {
                "median": quantile(0.5),
                "p95": quantile(0.95),
                "max": quantile(1.0),
            },
            "diameter_error_max_m": max_of(|k| k.diameter_error),
            "height_error_max_m": max_of(|k| k.height_error),
            "coverage_min": min_cover(&mut known.iter().map(|(_, k)| k.coverage)),
        },
        "unknown": {
            "measured": unknown.len(),
            "covered_95": covered,
            "coverage_min": min_cover(&mut unknown.iter().map(|(_, u)| u.coverage)),
        },
        "false_obstacles": false_obstacles,
        "unmeasured_objects": unmeasured,
        "obstacle_volume_m3_mean": scores.iter().map(|(_, s, _)| s.obstacle_volume).sum::<f64>()
            / scores.len().max(1) as f64,
        "pixel_classes": {
            "mean_iou": pixel_report.mean_iou,
            "recall": pixel_report
                .classes
                .iter()
                .filter(|c| c.pixels > 0)
                .map(|c| (c.name.clone(), json!(c.recall)))
                .collect::<serde_json::Map<_, _>>(),
        },
    });
    if a.json {
        let frames: Vec<_> = scores
            .iter()
            .map(|(d, s, _)| json!({"frame": d, "score": s}))
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({"summary": summary, "frames": frames}))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    println!("{}", serde_json::to_string_pretty(&summary)?);
    if pixel_report.pixels > 0 {
        println!(
            "\npixel classes after perception (truth labels.png):\n{}",
            pixel_report.to_table()
        );
    }
    let mut failures = Vec::new();
    for (d, k) in &known {
        if !k.within(cfg.known_tolerance) {
            failures.push(format!(
                "{}: {} ({}): centre {} diameter {} height {}, {:.0} % covered",
                d.display(),
                k.name,
                k.label,
                mm(k.centre_error),
                mm(k.diameter_error),
                mm(k.height_error),
                100.0 * k.coverage
            ));
        }
    }
    for (d, u) in &unknown {
        if u.coverage < cfg.min_coverage {
            failures.push(format!(
                "{}: {}: {:.1} % covered",
                d.display(),
                u.name,
                100.0 * u.coverage
            ));
        }
    }
    for (d, s, o) in &scores {
        for &i in &s.false_obstacles {
            let b = &o.obstacles[i];
            failures.push(format!(
                "{}: obstacle {} ({}) at {:?} near no object",
                d.display(),
                i,
                b.label.name(),
                b.center
            ));
        }
    }
    if !failures.is_empty() {
        println!("\noff target:");
        for f in failures {
            println!("  {f}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn mm(e: Option<f64>) -> String {
    e.map_or("not found".to_string(), |e| format!("{:.1} mm", e * 1e3))
}
