//! `evade seg train | eval | predict | train-refine`: the DeepLab v3+ segmenter of evade-seg.
//!
//! `train` runs the seed's recipe by default (flags override each hyper-parameter) and prints
//! a JSON summary on stdout; `eval` prints the per-class table and the normalised confusion
//! matrix (or JSON with `--json`); `predict` writes a `labels.png` of class ids;
//! `train-refine` trains a network's boundary refiner and prints its JSON summary.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use evade_seg::eval::Confusion;
use evade_seg::model::ModelConfig;
use evade_seg::refine::{self, RefineTrainOptions, Refiner, RefinerConfig};
use evade_seg::size::SizeCheck;
use evade_seg::train::{self, ClassWeighting, Split, TrainOptions, TrainRun};
use evade_seg::{Engine, Segmenter, Upsampling};
use evade_vision::PerceptionConfig;

/// The segmentation subcommands.
#[derive(Subcommand, Debug)]
pub enum SegCommand {
    /// Train the network on labelled frames (checkpoint + weights after every epoch).
    Train(TrainArgs),
    /// Per-class recall, IoU and the normalised confusion matrix on labelled frames.
    Eval(EvalArgs),
    /// Write the predicted class id of every pixel of a frame as an 8-bit PNG.
    Predict(PredictArgs),
    /// Train the boundary refiner of a trained network on frames it was not trained on.
    TrainRefine(TrainRefineArgs),
    /// Choose a boundary refiner's score offset for one class: the smallest that gives the
    /// class a recall on labelled tuning frames.
    CalibrateRefiner(CalibrateRefinerArgs),
}

/// `evade seg train`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Frame directories, or directories holding frame directories.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Epochs in total (a resumed run continues up to this many).
    #[arg(long, default_value_t = 30)]
    pub epochs: usize,
    /// Mini-batch size.
    #[arg(long, default_value_t = 8)]
    pub batch: usize,
    /// Initial learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Multiply the learning rate by --lr-drop-factor every this many epochs.
    #[arg(long, default_value_t = 10)]
    pub lr_drop_every: usize,
    /// Learning-rate drop factor.
    #[arg(long, default_value_t = 0.3)]
    pub lr_drop_factor: f64,
    /// SGD momentum.
    #[arg(long, default_value_t = 0.9)]
    pub momentum: f64,
    /// L2 regularisation.
    #[arg(long, default_value_t = 5e-3)]
    pub l2: f64,
    /// Seed of the 60/20/20 split, shuffling and augmentation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Train without colour jitter and flips (and without the photometric effects).
    #[arg(long)]
    pub no_augment: bool,
    /// Train without the photometric effects (blur, sensor noise, JPEG) on top of the colour
    /// jitter; the shipped weights were trained without them.
    #[arg(long)]
    pub no_photometric: bool,
    /// Width multiplier of the network's channels.
    #[arg(long, default_value_t = ModelConfig::shipped().width)]
    pub width: f64,
    /// Train on random crops `WxH` of the internal image (omit: whole images).
    #[arg(long)]
    pub crop: Option<String>,
    /// A colour-only network (default: colour and depth, `depth.png` registered to the
    /// colour image).
    #[arg(long)]
    pub rgb_only: bool,
    /// Output stride of the class scores: 4 (the paper's) or 2 (a refinement stage after
    /// DeepLab v3+'s decoder). With --init, 2 adds the stage to a stride-4 network.
    #[arg(long, default_value_t = ModelConfig::shipped().output_stride)]
    pub output_stride: usize,
    /// Internal input size `WxH` (frames are resized to it).
    #[arg(long, default_value = "448x256")]
    pub input: String,
    /// Exported inference weights (BatchNorm folded, f16), rewritten after every epoch.
    #[arg(long, default_value = "weights.safetensors")]
    pub out: PathBuf,
    /// Checkpoint path (default: the --out path with `.ckpt` before the extension).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Resume from this checkpoint.
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Start a new run (these options and --input, a fresh schedule) from this checkpoint's
    /// network: fine-tuning. The network's width is the checkpoint's. Exported weights (e.g.
    /// the shipped `crates/seg/weights/deeplab_r18.safetensors`, BatchNorm folded) work too:
    /// their BatchNorm statistics are measured again on 16 training frames
    /// (`Trainer::init_from_exported`).
    #[arg(long, conflicts_with = "resume")]
    pub init: Option<PathBuf>,
    /// Class weights of the loss: median (median-frequency, the seed's), sqrt (its square
    /// root) or uniform.
    #[arg(long, default_value = "median")]
    pub class_weights: String,
    /// Multiply one class's loss weight by a factor, `CLASS=FACTOR` with a label name (e.g.
    /// `obj2=2`); repeatable.
    #[arg(long = "class-boost", value_name = "CLASS=FACTOR")]
    pub class_boost: Vec<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `evade seg train-refine`.
#[derive(Args, Debug)]
pub struct TrainRefineArgs {
    /// Frame directories, or directories holding frame directories: the network's training
    /// data. The refiner learns from the frames the network's seeded split did *not* train
    /// on (its validation and test 40 %), so that it sees the network's held-out errors.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// The network (default: the shipped one).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Seed of the network's 60/20/20 split (its training run's --seed).
    #[arg(long, default_value_t = 1)]
    pub split_seed: u64,
    /// Candidate pixels drawn per frame (the default over 630 frames holds 15 M samples,
    /// 5.3 GB as f16).
    #[arg(long, default_value_t = 24000)]
    pub samples_per_frame: usize,
    /// Use at most this many frames (0: all of them).
    #[arg(long, default_value_t = 0)]
    pub max_frames: usize,
    /// Passes over the samples.
    #[arg(long, default_value_t = RefineTrainOptions::default().epochs)]
    pub epochs: usize,
    /// Samples per step.
    #[arg(long, default_value_t = RefineTrainOptions::default().batch)]
    pub batch: usize,
    /// Peak learning rate (Adam, cosine decay).
    #[arg(long, default_value_t = RefineTrainOptions::default().lr)]
    pub lr: f64,
    /// Widths of the two hidden layers, `A,B`.
    #[arg(long, default_value = "32,32")]
    pub hidden: String,
    /// Spacing of the 5×5 patch points, pixels.
    #[arg(long, default_value_t = RefinerConfig::shipped(8).step)]
    pub step: usize,
    /// Re-label pixels within this many pixels of a label change.
    #[arg(long, default_value_t = RefinerConfig::shipped(8).radius)]
    pub radius: usize,
    /// Side of the centred square of patch points whose upsampled probabilities are
    /// features: 3 or 5.
    #[arg(long, default_value_t = RefinerConfig::shipped(8).probs_side)]
    pub probs_side: usize,
    /// Seed of the sampling, shuffling and initial weights.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output weights (f16 safetensors).
    #[arg(long, default_value = "refine.safetensors")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `evade seg calibrate-refiner`.
#[derive(Args, Debug)]
pub struct CalibrateRefinerArgs {
    /// Labelled tuning frames (directories, or directories holding them) that neither the
    /// network nor the refiner was trained on, nor the frames the result will be judged on.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// The refiner file to calibrate.
    #[arg(long)]
    pub refiner: PathBuf,
    /// Its network (default: the shipped one).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// The class whose score offset is chosen (a label name, e.g. `base`).
    #[arg(long)]
    pub class: String,
    /// The recall of the class to reach on the tuning frames.
    #[arg(long, default_value_t = 0.99)]
    pub min_recall: f64,
    /// The largest offset tried (from 0 in steps of 0.1).
    #[arg(long, default_value_t = 4.0)]
    pub max_offset: f32,
    /// Output refiner file (the input's weights and metadata, with the chosen offset).
    #[arg(long)]
    pub out: PathBuf,
}

/// The network and its boundary refiner, as `evade seg eval`, `seg predict` and
/// `perceive-eval` pick them.
#[derive(Args, Debug, Clone)]
pub struct SegmenterArgs {
    /// Weights (default: the shipped ones).
    #[arg(long)]
    pub weights: Option<PathBuf>,
    /// Boundary refiner: a file trained for --weights' network, or `none` (default: the
    /// shipped refiner with the shipped network, none with --weights).
    #[arg(long)]
    pub refiner: Option<String>,
    /// Leave out the size check (a region of obj1/obj2 pixels too small, seen whole, for its
    /// class takes the class its size allows; it reads the frame's depth and the focal
    /// length of its `camera.json`).
    #[arg(long)]
    pub no_size_check: bool,
    /// The network's forward pass: `fast`, the inference engine (evade_seg::fast), or
    /// `reference`, candle's (the training code's; slower, for comparing the two).
    #[arg(long, value_enum, default_value_t = EngineArg::Fast)]
    pub engine: EngineArg,
}

/// `--engine`.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum EngineArg {
    /// evade_seg::fast.
    Fast,
    /// candle's forward pass.
    Reference,
}

impl SegmenterArgs {
    /// The network of `--weights` with the refiner of `--refiner`, on `--engine`.
    pub fn segmenter(&self) -> Result<Segmenter> {
        let engine = match self.engine {
            EngineArg::Fast => Engine::Fast,
            EngineArg::Reference => Engine::Reference,
        };
        let seg = if self.weights.is_none() && self.refiner.is_none() {
            Segmenter::embedded().context("the shipped weights")?
        } else {
            let network = network(&self.weights)?;
            match self.refiner.as_deref() {
                None | Some("none") => network,
                Some(path) => {
                    let r = Refiner::load(std::path::Path::new(path))
                        .with_context(|| format!("--refiner {path}"))?;
                    network
                        .with_refiner(Some(r))
                        .with_context(|| format!("--refiner {path}"))?
                }
            }
        };
        seg.with_engine(engine).context("--engine")
    }

    /// The size check of the default known objects, unless `--no-size-check`.
    pub fn size_check(&self) -> Option<SizeCheck> {
        (!self.no_size_check).then(|| crate::pipeline::size_check(&PerceptionConfig::default()))
    }
}

/// The network of `--weights` (default: the shipped one), without a refiner.
fn network(weights: &Option<PathBuf>) -> Result<Segmenter> {
    match weights {
        Some(p) => Segmenter::load(p).with_context(|| format!("--weights {}", p.display())),
        None => Segmenter::embedded_network().context("the shipped weights"),
    }
}

/// `evade seg eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Frame directories, or directories holding frame directories.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    #[command(flatten)]
    pub segmenter: SegmenterArgs,
    /// Which part of the seeded 60/20/20 split to evaluate: all, train, val, test.
    #[arg(long, default_value = "all")]
    pub split: String,
    /// Seed of the split (the training run's --seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// From cell scores to pixels: guided (joint bilateral, colour- and depth-guided; or
    /// `guided:σcells,σcolour,σdepth`, e.g. `guided:3,8,0.1`) or bilinear.
    #[arg(long, default_value = "guided")]
    pub upsample: String,
    /// Instead of the network, perfect cell scores from `labels.png` on a WxH grid (e.g.
    /// 112x64, the shipped network's output): the ceiling of the upsampling at that output
    /// resolution.
    #[arg(long, value_name = "WxH")]
    pub oracle: Option<String>,
}

/// `evade seg predict`.
#[derive(Args, Debug)]
pub struct PredictArgs {
    /// The frame directory (its `color.png` is read, and `depth.png` for a depth network).
    pub frame_dir: PathBuf,
    /// Output PNG of class ids.
    #[arg(long, default_value = "labels.png")]
    pub out: PathBuf,
    #[command(flatten)]
    pub segmenter: SegmenterArgs,
    /// From cell scores to pixels: guided (joint bilateral, colour- and depth-guided; or
    /// `guided:σcells,σcolour,σdepth`, e.g. `guided:3,8,0.1`) or bilinear.
    #[arg(long, default_value = "guided")]
    pub upsample: String,
}

/// Runs one `evade seg` subcommand.
pub fn seg(command: &SegCommand) -> Result<ExitCode> {
    match command {
        SegCommand::Train(a) => train_cmd(a),
        SegCommand::Eval(a) => eval_cmd(a),
        SegCommand::Predict(a) => predict_cmd(a),
        SegCommand::TrainRefine(a) => train_refine_cmd(a),
        SegCommand::CalibrateRefiner(a) => calibrate_refiner_cmd(a),
    }
}

/// `WxH`, each at least 1.
fn parse_dims(s: &str, flag: &str) -> Result<(usize, usize)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("{flag} {s}: expected WxH, e.g. 320x176"))?;
    let w: usize = w
        .trim()
        .parse()
        .with_context(|| format!("{flag} {s}: width"))?;
    let h: usize = h
        .trim()
        .parse()
        .with_context(|| format!("{flag} {s}: height"))?;
    if w == 0 || h == 0 {
        bail!("{flag} {s}: width and height must be at least 1");
    }
    Ok((w, h))
}

/// A network input size: `WxH`, multiples of 16, at least 32.
fn parse_size(s: &str, flag: &str) -> Result<(usize, usize)> {
    let (w, h) = parse_dims(s, flag)?;
    if w < 32 || h < 32 || !w.is_multiple_of(16) || !h.is_multiple_of(16) {
        bail!("{flag} {s}: width and height must be multiples of 16, at least 32");
    }
    Ok((w, h))
}

fn train_cmd(a: &TrainArgs) -> Result<ExitCode> {
    let (input_width, input_height) = parse_size(&a.input, "--input")?;
    if !(a.width > 0.0 && a.width <= 2.0) {
        bail!("--width {}: expected a multiplier in (0, 2]", a.width);
    }
    if a.batch < 2 {
        bail!(
            "--batch {}: BatchNorm needs at least 2 images per batch",
            a.batch
        );
    }
    if !(a.lr > 0.0 && a.lr.is_finite()) {
        bail!("--lr {}: expected a positive number", a.lr);
    }
    let config = ModelConfig {
        width: a.width,
        input_width,
        input_height,
        depth: !a.rgb_only,
        output_stride: a.output_stride,
        ..ModelConfig::shipped()
    };
    if let Err(e) = config.validate() {
        bail!("--output-stride {}: {e}", a.output_stride);
    }
    let options = TrainOptions {
        epochs: a.epochs,
        batch: a.batch,
        lr: a.lr,
        lr_drop_every: a.lr_drop_every,
        lr_drop_factor: a.lr_drop_factor,
        momentum: a.momentum,
        l2: a.l2,
        seed: a.seed,
        augment: !a.no_augment,
        photometric: (!a.no_augment && !a.no_photometric)
            .then(evade_seg::photometric::Photometric::default),
        crop: a
            .crop
            .as_deref()
            .map(|c| parse_size(c, "--crop"))
            .transpose()?,
        class_weights: ClassWeighting::parse(&a.class_weights).with_context(|| {
            format!(
                "--class-weights {}: expected median, sqrt or uniform",
                a.class_weights
            )
        })?,
        class_boost: a
            .class_boost
            .iter()
            .map(|b| parse_class_boost(b))
            .collect::<Result<_>>()?,
    };
    let checkpoint = a.checkpoint.clone().unwrap_or_else(|| {
        let stem = a.out.file_stem().map(|s| s.to_string_lossy().into_owned());
        a.out.with_file_name(format!(
            "{}.ckpt.safetensors",
            stem.unwrap_or_else(|| "seg".into())
        ))
    });
    let job = TrainRun {
        data: a.data.clone(),
        config,
        options,
        out: a.out.clone(),
        checkpoint,
        resume: a.resume.clone(),
        init: a.init.clone(),
        progress_bar: !a.quiet,
    };
    let summary = train::run(&job).context("seg train")?;
    eprintln!("{}", summary.test.to_table());
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(ExitCode::SUCCESS)
}

fn eval_cmd(a: &EvalArgs) -> Result<ExitCode> {
    let split = match a.split.as_str() {
        "all" => Split::All,
        "train" => Split::Train,
        "val" => Split::Val,
        "test" => Split::Test,
        other => bail!("--split {other}: expected all, train, val or test"),
    };
    let up = upsampling(&a.upsample)?;
    let oracle = a
        .oracle
        .as_deref()
        .map(|s| parse_dims(s, "--oracle"))
        .transpose()?;
    let seg = a.segmenter.segmenter()?.with_upsampling(up);
    let check = a.segmenter.size_check().filter(|_| oracle.is_none());
    let mut decisions = SizeCheckTally::default();
    let frames = train::list_frames(&a.data)?;
    let frames = train::split_frames(&frames, split, a.seed);
    if frames.is_empty() {
        bail!("no frames in the {} split", a.split);
    }
    let mut confusion = Confusion::new(seg.config().classes);
    let mut millis = Vec::with_capacity(frames.len());
    for dir in &frames {
        let img = evade_seg::image::read_labelled(dir)?;
        let started = std::time::Instant::now();
        let pred = match oracle {
            Some(cells) => {
                let depth = evade_seg::image::read_depth(dir, img.rgb.width, img.rgb.height)?;
                evade_seg::upsample::oracle_labels(
                    up,
                    &img.rgb,
                    Some(&depth),
                    &img.labels,
                    seg.config().classes,
                    cells,
                )
            }
            None => segment_frame(&seg, check.as_ref(), dir, &img.rgb, &mut decisions)?,
        };
        millis.push(started.elapsed().as_secs_f64() * 1e3);
        confusion
            .add(&img.labels, &pred)
            .with_context(|| dir.display().to_string())?;
    }
    millis.sort_by(f64::total_cmp);
    let report = confusion.report();
    if a.json {
        let out = serde_json::json!({
            "frames": frames.len(),
            "oracle_cells": oracle,
            "median_predict_ms": millis[millis.len() / 2],
            "size_check": check.as_ref().map(|_| &decisions),
            "report": report,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        match oracle {
            Some((w, h)) => println!(
                "{} frames, oracle: perfect {w}×{h} cell scores through the upsampling\n",
                frames.len()
            ),
            None => println!(
                "{} frames, median predict {:.1} ms (size check: {})\n",
                frames.len(),
                millis[millis.len() / 2],
                match check {
                    Some(_) => format!(
                        "{} regions, {} pixels re-labelled",
                        decisions.regions, decisions.pixels
                    ),
                    None => "off".into(),
                }
            ),
        }
        print!("{}", report.to_table());
    }
    Ok(ExitCode::SUCCESS)
}

/// Regions and pixels the size check re-labelled over an evaluation.
#[derive(Debug, Default, serde::Serialize)]
struct SizeCheckTally {
    regions: usize,
    pixels: usize,
}

/// The segmenter's labels of a frame directory's colour image `rgb`: the network (reading the
/// frame's depth if it is a depth network) and, with `check`, the size check (reading the
/// depth and `camera.json`).
fn segment_frame(
    seg: &Segmenter,
    check: Option<&SizeCheck>,
    dir: &Path,
    rgb: &evade_seg::image::Rgb,
    tally: &mut SizeCheckTally,
) -> Result<Vec<u8>> {
    let hint = "the size check needs the focal length and depth; or pass --no-size-check";
    let camera = if seg.needs_depth() || check.is_some() {
        let camera = evade_seg::image::read_camera(dir);
        Some(if check.is_some() {
            camera.context(hint)?
        } else {
            camera?
        })
    } else {
        None
    };
    let check = match (check, camera.and_then(|c| c.focal)) {
        (Some(c), Some(focal)) => Some((c, focal)),
        (Some(_), None) => bail!(
            "{}: no fx/fy ({hint})",
            dir.join(evade_camera::frame::CAMERA_FILE).display()
        ),
        (None, _) => None,
    };
    let depth = camera
        .map(|c| evade_seg::image::read_depth_with(dir, &c, rgb.width, rgb.height))
        .transpose()?;
    let (labels, decisions) = crate::pipeline::segment(
        seg,
        check,
        (rgb.width, rgb.height),
        &rgb.data,
        depth.as_deref(),
    )
    .with_context(|| dir.display().to_string())?;
    tally.regions += decisions.len();
    tally.pixels += decisions.iter().map(|d| d.relabelled).sum::<usize>();
    Ok(labels)
}

/// `guided`, `guided:σcells,σcolour,σdepth` (the joint bilateral filter's parameters) or
/// `bilinear`.
fn upsampling(name: &str) -> Result<Upsampling> {
    let expected = "expected guided, guided:SIGMA_CELLS,SIGMA_COLOUR,SIGMA_DEPTH or bilinear";
    match name.split_once(':') {
        None if name == "guided" => Ok(Upsampling::default()),
        None if name == "bilinear" => Ok(Upsampling::Bilinear),
        Some(("guided", params)) => {
            let values: Vec<f32> = params
                .split(',')
                .map(|v| v.trim().parse::<f32>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("--upsample {name}: {expected}"))?;
            match values[..] {
                [sigma_cells, sigma_colour, sigma_depth]
                    if values.iter().all(|v| v.is_finite() && *v > 0.0) =>
                {
                    Ok(Upsampling::JointBilateral {
                        sigma_cells,
                        sigma_colour,
                        sigma_depth,
                    })
                }
                _ => bail!("--upsample {name}: three positive numbers after `guided:`"),
            }
        }
        _ => bail!("--upsample {name}: {expected}"),
    }
}

fn predict_cmd(a: &PredictArgs) -> Result<ExitCode> {
    let seg = a
        .segmenter
        .segmenter()?
        .with_upsampling(upsampling(&a.upsample)?);
    let rgb = evade_seg::image::read_color(&a.frame_dir)?;
    let check = a.segmenter.size_check();
    let labels = segment_frame(
        &seg,
        check.as_ref(),
        &a.frame_dir,
        &rgb,
        &mut SizeCheckTally::default(),
    )?;
    evade_seg::image::write_labels(&a.out, rgb.width, rgb.height, &labels)?;
    Ok(ExitCode::SUCCESS)
}

/// `CLASS=FACTOR` of `--class-boost`.
fn parse_class_boost(s: &str) -> Result<(usize, f32)> {
    let (name, factor) = s
        .split_once('=')
        .with_context(|| format!("--class-boost {s}: expected CLASS=FACTOR, e.g. obj2=2"))?;
    let class = class_by_name(name, "--class-boost")?;
    let factor: f32 = factor
        .parse()
        .ok()
        .filter(|f: &f32| f.is_finite() && *f > 0.0)
        .with_context(|| format!("--class-boost {s}: the factor must be a positive number"))?;
    Ok((class, factor))
}

/// The class id of a label name (`base`, `obj2`, …) given to `flag`.
fn class_by_name(name: &str, flag: &str) -> Result<usize> {
    evade_camera::labels::CLASS_NAMES
        .iter()
        .position(|n| *n == name)
        .with_context(|| {
            format!(
                "{flag} {name}: expected one of {}",
                evade_camera::labels::CLASS_NAMES.join(", ")
            )
        })
}

fn calibrate_refiner_cmd(a: &CalibrateRefinerArgs) -> Result<ExitCode> {
    let class = class_by_name(&a.class, "--class")?;
    if !(a.min_recall > 0.0 && a.min_recall <= 1.0) {
        bail!("--min-recall {}: expected a number in (0, 1]", a.min_recall);
    }
    if !(a.max_offset >= 0.0 && a.max_offset <= 20.0) {
        bail!(
            "--max-offset {}: expected a number in [0, 20]",
            a.max_offset
        );
    }
    let what = format!("--refiner {}", a.refiner.display());
    let bytes = std::fs::read(&a.refiner).with_context(|| what.clone())?;
    let refiner = Refiner::from_bytes(&bytes, &what)?;
    let mut offsets = refiner.class_offsets().to_vec();
    let seg = network(&a.weights)?
        .with_refiner(Some(refiner))
        .with_context(|| what.clone())?;
    let steps = (a.max_offset * 10.0).round() as usize;
    let frames = train::list_frames(&a.data)?;
    let bar = indicatif::ProgressBar::new(frames.len() as u64);
    let sweep = refine::sweep_offsets(
        &seg,
        class,
        (0..=steps).map(|i| i as f32 * 0.1).collect(),
        &frames,
        &bar,
    )?;
    bar.finish_and_clear();
    let rows: Vec<serde_json::Value> = (0..sweep.offsets.len())
        .map(|j| {
            let (recall, precision, iou) = sweep.metrics(j);
            serde_json::json!({
                "offset": sweep.offsets[j],
                "recall": recall,
                "precision": precision,
                "iou": iou,
            })
        })
        .collect();
    let Some((j, offset)) = refine::calibrate_offset(&sweep, a.min_recall) else {
        bail!(
            "{}: no offset up to {} gives {} a recall of {} on the {} frames (at {}: {:?})",
            what,
            a.max_offset,
            a.class,
            a.min_recall,
            frames.len(),
            a.max_offset,
            sweep.metrics(sweep.offsets.len() - 1).0
        );
    };
    offsets[class] = offset;
    let report = serde_json::json!({
        "class": a.class,
        "min_recall": a.min_recall,
        "frames": frames.len(),
        "offset": offset,
        "chosen": rows[j],
        "at_zero": rows[0],
    });
    refine::save_with_offsets(&bytes, &what, &offsets, &a.class, report.clone(), &a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "{}",
        serde_json::to_string_pretty(&serde_json::json!({
            "out": a.out,
            "class_offsets": offsets,
            "report": report,
            "sweep": rows,
        }))?
    );
    Ok(ExitCode::SUCCESS)
}

fn train_refine_cmd(a: &TrainRefineArgs) -> Result<ExitCode> {
    let hidden: Vec<usize> = a
        .hidden
        .split(',')
        .map(|v| v.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .ok()
        .filter(|v: &Vec<usize>| v.len() == 2 && v.iter().all(|&h| h > 0))
        .with_context(|| {
            format!(
                "--hidden {}: expected two positive widths, e.g. 32,32",
                a.hidden
            )
        })?;
    if !(a.lr > 0.0 && a.lr.is_finite()) {
        bail!("--lr {}: expected a positive number", a.lr);
    }
    if a.batch == 0 || a.epochs == 0 || a.samples_per_frame == 0 {
        bail!("--batch, --epochs and --samples-per-frame must be at least 1");
    }
    let network = network(&a.weights)?;
    if !network.needs_depth() {
        bail!("the boundary refiner reads depth; this network is colour-only");
    }
    let fingerprint = network
        .network_fingerprint()
        .context("the network has no weight file")?
        .to_string();
    let config = RefinerConfig {
        classes: network.config().classes,
        hidden: [hidden[0], hidden[1]],
        step: a.step,
        radius: a.radius,
        probs_side: a.probs_side,
    };
    if let Err(e) = config.validate() {
        bail!("--hidden / --step / --radius / --probs-side: {e}");
    }
    let all = train::list_frames(&a.data)?;
    let mut frames = train::split_frames(&all, Split::Val, a.split_seed);
    frames.extend(train::split_frames(&all, Split::Test, a.split_seed));
    frames.sort();
    if a.max_frames > 0 {
        // An even spread over the sorted frames (every data directory contributes).
        let n = frames.len();
        frames = (0..a.max_frames.min(n))
            .map(|i| frames[i * n / a.max_frames.min(n)].clone())
            .collect();
    }
    // Every eighth frame validates (the last one, of fewer than eight).
    let n = frames.len();
    let (val_frames, train_frames): (Vec<_>, Vec<_>) = frames
        .iter()
        .cloned()
        .enumerate()
        .partition(|(i, _)| i % 8 == 7 || (n < 8 && i + 1 == n));
    let strip = |v: Vec<(usize, PathBuf)>| v.into_iter().map(|(_, p)| p).collect::<Vec<_>>();
    let (train_frames, val_frames) = (strip(train_frames), strip(val_frames));
    if train_frames.is_empty() || val_frames.is_empty() {
        bail!(
            "{} frames outside the network's training split: too few to train and validate on",
            frames.len()
        );
    }
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(frames.len() as u64)
    };
    bar.set_message("network over the frames");
    let train_set = refine::collect(
        &network,
        &config,
        &train_frames,
        a.samples_per_frame,
        a.seed,
        &bar,
    )?;
    let val_set = refine::collect(
        &network,
        &config,
        &val_frames,
        a.samples_per_frame,
        a.seed ^ 1,
        &bar,
    )?;
    bar.finish_and_clear();
    let before = refine::baseline(&config, &val_set)?.report();
    eprintln!(
        "{} training samples from {} frames, {} validation samples from {} frames; upsampling \
         alone: {:.4} of the validation candidates right",
        train_set.len(),
        train_set.frames,
        val_set.len(),
        val_set.frames,
        before.global_accuracy
    );
    let options = RefineTrainOptions {
        epochs: a.epochs,
        batch: a.batch,
        lr: a.lr,
        seed: a.seed,
        ..RefineTrainOptions::default()
    };
    let started = std::time::Instant::now();
    let trained = refine::train(
        config,
        &fingerprint,
        &train_set,
        &val_set,
        &options,
        |e, loss, c| {
            eprintln!(
                "epoch {e}: loss {loss:.5}, validation candidates right {:.4} ({:.0} s)",
                c.report().global_accuracy,
                started.elapsed().as_secs_f64()
            );
        },
    )?;
    let after = trained.validation.report();
    let summary = serde_json::json!({
        "config": config,
        "network": fingerprint,
        "train_frames": train_set.frames,
        "train_samples": train_set.len(),
        "val_frames": val_set.frames,
        "val_samples": val_set.len(),
        "epochs": trained.epochs.iter().map(|(l, acc)| serde_json::json!({"loss": l, "val_accuracy": acc})).collect::<Vec<_>>(),
        "val_candidates_before": before,
        "val_candidates_after": after,
    });
    refine::save(&trained, &a.out, &serde_json::to_string(&summary)?)
        .with_context(|| format!("--out {}", a.out.display()))?;
    eprintln!("{}", after.to_table());
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(ExitCode::SUCCESS)
}
