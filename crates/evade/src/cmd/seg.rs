//! `evade seg train | eval | predict`: the DeepLab v3+ segmenter of evade-seg.
//!
//! `train` runs the seed's recipe by default (flags override each hyper-parameter) and prints
//! a JSON summary on stdout; `eval` prints the per-class table and the normalised confusion
//! matrix (or JSON with `--json`); `predict` writes a `labels.png` of class ids.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use evade_seg::eval::Confusion;
use evade_seg::model::ModelConfig;
use evade_seg::train::{self, ClassWeighting, Split, TrainOptions, TrainRun};
use evade_seg::{Segmenter, Upsampling};

/// The segmentation subcommands.
#[derive(Subcommand, Debug)]
pub enum SegCommand {
    /// Train the network on labelled frames (checkpoint + weights after every epoch).
    Train(TrainArgs),
    /// Per-class recall, IoU and the normalised confusion matrix on labelled frames.
    Eval(EvalArgs),
    /// Write the predicted class id of every pixel of a frame as an 8-bit PNG.
    Predict(PredictArgs),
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
    /// Train without colour jitter and flips.
    #[arg(long)]
    pub no_augment: bool,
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
    /// network: fine-tuning. The network's width is the checkpoint's.
    #[arg(long, conflicts_with = "resume")]
    pub init: Option<PathBuf>,
    /// Class weights of the loss: median (median-frequency, the seed's), sqrt (its square
    /// root) or uniform.
    #[arg(long, default_value = "median")]
    pub class_weights: String,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `evade seg eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Frame directories, or directories holding frame directories.
    #[arg(long, required = true, num_args = 1..)]
    pub data: Vec<PathBuf>,
    /// Weights (default: the shipped ones).
    #[arg(long)]
    pub weights: Option<PathBuf>,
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
    /// Weights (default: the shipped ones).
    #[arg(long)]
    pub weights: Option<PathBuf>,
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
    }
}

fn segmenter(weights: &Option<PathBuf>) -> Result<Segmenter> {
    match weights {
        Some(p) => Segmenter::load(p).with_context(|| format!("--weights {}", p.display())),
        None => Segmenter::embedded().context("the shipped weights"),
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
    let seg = segmenter(&a.weights)?.with_upsampling(up);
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
            None => {
                let depth = frame_depth(&seg, dir, img.rgb.width, img.rgb.height)?;
                seg.predict_rgbd(
                    img.rgb.width,
                    img.rgb.height,
                    &img.rgb.data,
                    depth.as_deref(),
                )?
            }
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
                "{} frames, median predict {:.1} ms\n",
                frames.len(),
                millis[millis.len() / 2]
            ),
        }
        print!("{}", report.to_table());
    }
    Ok(ExitCode::SUCCESS)
}

/// The frame's depth when the network reads it.
fn frame_depth(
    seg: &Segmenter,
    dir: &std::path::Path,
    width: usize,
    height: usize,
) -> Result<Option<Vec<f32>>> {
    if !seg.needs_depth() {
        return Ok(None);
    }
    Ok(Some(evade_seg::image::read_depth(dir, width, height)?))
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
    let seg = segmenter(&a.weights)?.with_upsampling(upsampling(&a.upsample)?);
    let rgb = evade_seg::image::read_color(&a.frame_dir)?;
    let depth = frame_depth(&seg, &a.frame_dir, rgb.width, rgb.height)?;
    let labels = seg.predict_rgbd(rgb.width, rgb.height, &rgb.data, depth.as_deref())?;
    evade_seg::image::write_labels(&a.out, rgb.width, rgb.height, &labels)?;
    Ok(ExitCode::SUCCESS)
}
