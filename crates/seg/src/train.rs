//! Training: data set loading and splitting, median-frequency class weights, augmentation,
//! weighted cross-entropy, SGD with momentum and L2, a step learning-rate schedule,
//! per-epoch checkpoints and exact resume, and export of folded half-precision weights.
//!
//! The defaults are the seed's recipe (MATLAB `trainingOptions('sgdm')`): momentum 0.9,
//! initial learning rate 1e-3 multiplied by 0.3 every 10 epochs, L2 regularisation 5e-3,
//! mini-batch 8, 30 epochs, a seeded 60/20/20 train/validation/test split, and a
//! cross-entropy weighted by median-frequency balancing (Eigen & Fergus, 2015):
//! `w_c = median_k f_k / f_c`, `f_c` = pixels of class `c` / pixels of the images containing it.
//! With classes as rare as the robot base (0.1 % of the pixels) those weights make the network
//! paint the rare classes over their neighbours; [`ClassWeighting::SqrtMedianFrequency`]
//! (what the shipped weights were fine-tuned with) softens them, and
//! [`TrainOptions::class_boost`] scales single classes on top. [`Trainer::init_from`]
//! starts such a fine-tuning run from a checkpoint's network.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::VarMap;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::SegError;
use crate::eval::Confusion;
use crate::image::{
    read_depth, read_labelled, resize_depth_area, resize_labels_nearest, resize_rgb_area,
};
use crate::init::SeededVars;
use crate::model::{BN_EPS, BN_MOMENTUM, DeepLabV3Plus, ModelConfig, fold_batch_norms};
use crate::photometric::Photometric;
use crate::weights::{self, PROGRESS_KEY};

/// Hyper-parameters of a training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainOptions {
    /// Epochs to train (in total, counting epochs done before a resume).
    pub epochs: usize,
    /// Mini-batch size.
    pub batch: usize,
    /// Initial learning rate.
    pub lr: f64,
    /// Multiply the learning rate by `lr_drop_factor` every `lr_drop_every` epochs.
    pub lr_drop_every: usize,
    /// See `lr_drop_every`.
    pub lr_drop_factor: f64,
    /// SGD momentum.
    pub momentum: f64,
    /// L2 regularisation factor (added to every gradient as `l2 · w`).
    pub l2: f64,
    /// Seed of the split, the initial weights' order of use, shuffling and augmentation.
    pub seed: u64,
    /// Colour jitter and horizontal flips on training images.
    pub augment: bool,
    /// Blur, sensor noise and JPEG on top of `augment`'s jitter ([`crate::photometric`]);
    /// `None` (also what checkpoints written before it read as) leaves them out.
    #[serde(default)]
    pub photometric: Option<Photometric>,
    /// Train on random crops of this size (`width, height`, at the internal resolution)
    /// instead of whole images: the network is fully convolutional, and a quarter-size crop
    /// makes a step four times cheaper. `None` trains on whole images.
    #[serde(default)]
    pub crop: Option<(usize, usize)>,
    /// How the cross-entropy weights the classes.
    #[serde(default)]
    pub class_weights: ClassWeighting,
    /// Per-class factors on top of `class_weights` (`(class id, factor)`): a class the network
    /// confuses with a commoner one (the small red cylinder taken for the orange one) can be
    /// made to count more in the loss without re-weighting the rest.
    #[serde(default)]
    pub class_boost: Vec<(usize, f32)>,
}

/// Class weighting of the training loss.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClassWeighting {
    /// Median-frequency balancing, `w_c = median_k f_k / f_c` (the seed's recipe).
    #[default]
    MedianFrequency,
    /// The square root of median-frequency weights: rare classes still count more, but a
    /// class 90× rarer than the median no longer outweighs its neighbours 90 to 1, which makes
    /// the network paint rare classes over their boundaries (low precision).
    SqrtMedianFrequency,
    /// Every pixel counts the same.
    Uniform,
}

impl ClassWeighting {
    /// Parses `median`, `sqrt` or `uniform`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "median" => Some(Self::MedianFrequency),
            "sqrt" => Some(Self::SqrtMedianFrequency),
            "uniform" => Some(Self::Uniform),
            _ => None,
        }
    }

    /// The weights for a training set: classes absent from it get weight 0.
    pub fn weights(self, samples: &[Sample], classes: usize) -> Vec<f32> {
        let median = median_frequency_weights(samples, classes);
        match self {
            Self::MedianFrequency => median,
            Self::SqrtMedianFrequency => median.iter().map(|w| w.sqrt()).collect(),
            Self::Uniform => median
                .iter()
                .map(|&w| if w > 0.0 { 1.0 } else { 0.0 })
                .collect(),
        }
    }
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            epochs: 30,
            batch: 8,
            lr: 1e-3,
            lr_drop_every: 10,
            lr_drop_factor: 0.3,
            momentum: 0.9,
            l2: 5e-3,
            seed: 1,
            augment: true,
            photometric: Some(Photometric::default()),
            crop: None,
            class_weights: ClassWeighting::MedianFrequency,
            class_boost: Vec::new(),
        }
    }
}

impl TrainOptions {
    /// Learning rate of epoch `epoch` (0-based).
    pub fn lr_at(&self, epoch: usize) -> f64 {
        let drops = epoch.checked_div(self.lr_drop_every).unwrap_or(0);
        self.lr * self.lr_drop_factor.powi(drops as i32)
    }

    /// The loss's class weights for a training set: `class_weights`, each boosted class's
    /// weight multiplied by its factor.
    pub fn loss_weights(&self, samples: &[Sample], classes: usize) -> Vec<f32> {
        let mut weights = self.class_weights.weights(samples, classes);
        for &(class, factor) in &self.class_boost {
            if let Some(w) = weights.get_mut(class) {
                *w *= factor;
            }
        }
        weights
    }
}

/// One training image at the network's internal resolution.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Where it came from.
    pub frame_dir: PathBuf,
    /// `input_height × input_width × 3` RGB bytes.
    pub rgb: Vec<u8>,
    /// `input_height × input_width` depths in metres (0 = no reading); empty for an RGB
    /// network.
    pub depth: Vec<f32>,
    /// `input_height × input_width` class ids.
    pub labels: Vec<u8>,
}

/// One training input after cropping and augmentation (a [`Sample`]'s layout, crop size).
#[derive(Debug, Clone, PartialEq)]
pub struct Crop {
    /// Interleaved RGB bytes.
    pub rgb: Vec<u8>,
    /// Depths in metres; empty for an RGB network.
    pub depth: Vec<f32>,
    /// Class ids.
    pub labels: Vec<u8>,
}

/// Which part of the seeded 60/20/20 split.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Every frame.
    All,
    /// The first 60 % of the shuffled frames.
    Train,
    /// The next 20 %.
    Val,
    /// The last 20 %.
    Test,
}

/// The frame directories under each of `data`: a directory holding `color.png` is a frame; any
/// other directory contributes its sub-directories that hold one (sorted by name).
pub fn list_frames(data: &[PathBuf]) -> Result<Vec<PathBuf>, SegError> {
    let mut frames = Vec::new();
    for dir in data {
        if dir.join("color.png").is_file() {
            frames.push(dir.clone());
            continue;
        }
        let entries = std::fs::read_dir(dir).map_err(|source| SegError::Io {
            path: dir.clone(),
            source,
        })?;
        let mut found: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("color.png").is_file() && p.join("labels.png").is_file())
            .collect();
        if found.is_empty() {
            return Err(SegError::BadInput(format!(
                "{} is neither a frame directory (color.png) nor holds labelled frames",
                dir.display()
            )));
        }
        found.sort();
        frames.extend(found);
    }
    Ok(frames)
}

/// The frames of `split` of a seeded shuffle of `frames` (60/20/20).
pub fn split_frames(frames: &[PathBuf], split: Split, seed: u64) -> Vec<PathBuf> {
    let mut order: Vec<usize> = (0..frames.len()).collect();
    order.shuffle(&mut StdRng::seed_from_u64(seed ^ 0x5eed_5911_u64));
    let n = frames.len();
    let (a, b) = ((n * 6).div_ceil(10), (n * 8).div_ceil(10));
    let range = match split {
        Split::All => 0..n,
        Split::Train => 0..a,
        Split::Val => a..b,
        Split::Test => b..n,
    };
    let mut out: Vec<PathBuf> = order[range].iter().map(|&i| frames[i].clone()).collect();
    out.sort();
    out
}

/// Reads labelled frames and resizes them to the network's internal resolution.
pub fn load_samples(frames: &[PathBuf], config: &ModelConfig) -> Result<Vec<Sample>, SegError> {
    use rayon::prelude::*;
    frames
        .par_iter()
        .map(|dir| {
            let img = read_labelled(dir)?;
            let (w, h) = (config.input_width, config.input_height);
            let rgb = resize_rgb_area(&img.rgb, w, h).data;
            let labels = resize_labels_nearest(&img.labels, img.rgb.width, img.rgb.height, w, h);
            let depth = if config.depth {
                let d = read_depth(dir, img.rgb.width, img.rgb.height)?;
                resize_depth_area(&d, img.rgb.width, img.rgb.height, w, h)
            } else {
                Vec::new()
            };
            if let Some(&bad) = labels.iter().find(|&&l| l as usize >= config.classes) {
                return Err(SegError::BadInput(format!(
                    "{}: label id {bad} outside 0..{}",
                    dir.display(),
                    config.classes
                )));
            }
            Ok(Sample {
                frame_dir: dir.clone(),
                rgb,
                depth,
                labels,
            })
        })
        .collect()
}

/// Median-frequency class weights; classes that never occur get weight 0.
pub fn median_frequency_weights(samples: &[Sample], classes: usize) -> Vec<f32> {
    let mut pixels = vec![0u64; classes];
    let mut image_pixels = vec![0u64; classes];
    for s in samples {
        let mut here = vec![0u64; classes];
        for &l in &s.labels {
            here[l as usize] += 1;
        }
        for ((count, total), &n) in pixels.iter_mut().zip(image_pixels.iter_mut()).zip(&here) {
            if n > 0 {
                *count += n;
                *total += s.labels.len() as u64;
            }
        }
    }
    let freq: Vec<Option<f64>> = (0..classes)
        .map(|c| (pixels[c] > 0).then(|| pixels[c] as f64 / image_pixels[c] as f64))
        .collect();
    let mut present: Vec<f64> = freq.iter().flatten().copied().collect();
    if present.is_empty() {
        return vec![0.0; classes];
    }
    present.sort_by(f64::total_cmp);
    let n = present.len();
    let median = if n % 2 == 1 {
        present[n / 2]
    } else {
        (present[n / 2 - 1] + present[n / 2]) / 2.0
    };
    freq.iter()
        .map(|f| f.map_or(0.0, |f| (median / f) as f32))
        .collect()
}

/// Colour jitter (brightness, contrast, saturation, per-channel gain, all within ±20 % or
/// less; no hue rotation, which would turn the orange cylinder red) and a horizontal flip
/// with probability ½, applied to a copy of `s`.
pub fn augment(s: &Sample, width: usize, height: usize, rng: &mut StdRng) -> Crop {
    augment_crop(s, width, height, (width, height), None, rng)
}

/// [`augment`] of a random `crop` (`width, height`) of `s` (`width × height`), then the
/// `photometric` effects if given (its draws come after all of the jitter's, so leaving it
/// out reproduces the crops of a run without it).
pub fn augment_crop(
    s: &Sample,
    width: usize,
    height: usize,
    crop: (usize, usize),
    photometric: Option<&Photometric>,
    rng: &mut StdRng,
) -> Crop {
    let (cw, ch) = (crop.0.min(width), crop.1.min(height));
    let x0 = rng.random_range(0..=width - cw);
    let y0 = rng.random_range(0..=height - ch);
    let brightness = rng.random_range(0.75..1.25f32);
    let contrast = rng.random_range(0.8..1.2f32);
    let saturation = rng.random_range(0.8..1.2f32);
    let gain = [0; 3].map(|_| rng.random_range(0.94..1.06f32));
    let flip = rng.random_bool(0.5);
    let mean: f32 = s.rgb.iter().map(|&v| f32::from(v)).sum::<f32>() / s.rgb.len().max(1) as f32;
    let n = cw * ch;
    let mut rgb = vec![0u8; 3 * n];
    let mut labels = vec![0u8; n];
    let mut depth = vec![0f32; if s.depth.is_empty() { 0 } else { n }];
    for y in 0..ch {
        for x in 0..cw {
            let sx = x0 + if flip { cw - 1 - x } else { x };
            let src = (y0 + y) * width + sx;
            let dst = y * cw + x;
            labels[dst] = s.labels[src];
            if let Some(d) = depth.get_mut(dst) {
                *d = s.depth[src];
            }
            let p = &s.rgb[3 * src..3 * src + 3];
            let grey = 0.299 * f32::from(p[0]) + 0.587 * f32::from(p[1]) + 0.114 * f32::from(p[2]);
            for ((out, &v), g) in rgb[3 * dst..3 * dst + 3].iter_mut().zip(p).zip(gain) {
                let v = grey + (f32::from(v) - grey) * saturation;
                let v = mean + (v - mean) * contrast;
                let v = v * brightness * g;
                *out = v.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    if let Some(p) = photometric {
        p.apply(&mut rgb, cw, ch, rng);
    }
    Crop { rgb, depth, labels }
}

/// The `size` window at `(x0, y0)` of `s` (`width` wide), unaltered.
fn crop_plain(
    s: &Sample,
    width: usize,
    (x0, y0): (usize, usize),
    (cw, ch): (usize, usize),
) -> Crop {
    let mut rgb = Vec::with_capacity(3 * cw * ch);
    let mut depth = Vec::with_capacity(if s.depth.is_empty() { 0 } else { cw * ch });
    let mut labels = Vec::with_capacity(cw * ch);
    for y in y0..y0 + ch {
        rgb.extend_from_slice(&s.rgb[3 * (y * width + x0)..3 * (y * width + x0 + cw)]);
        if !s.depth.is_empty() {
            depth.extend_from_slice(&s.depth[y * width + x0..y * width + x0 + cw]);
        }
        labels.extend_from_slice(&s.labels[y * width + x0..y * width + x0 + cw]);
    }
    Crop { rgb, depth, labels }
}

/// Progress of a run, stored in each checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Epochs completed.
    pub epochs_done: usize,
    /// Options of the run.
    pub options: TrainOptions,
    /// Mean training loss of each completed epoch.
    pub train_loss: Vec<f64>,
    /// Validation mean IoU (internal resolution) after each completed epoch.
    pub val_miou: Vec<f64>,
    /// Seconds spent training so far.
    pub seconds: f64,
}

/// A training run in progress: the network, its variables, the optimiser state.
pub struct Trainer {
    config: ModelConfig,
    options: TrainOptions,
    varmap: VarMap,
    model: DeepLabV3Plus,
    momentum: HashMap<String, Tensor>,
    progress: Progress,
}

impl Trainer {
    /// A fresh network (Kaiming-normal convolutions, BatchNorm γ = 1, β = 0).
    pub fn new(config: &ModelConfig, options: &TrainOptions) -> Result<Self, SegError> {
        for &(class, factor) in &options.class_boost {
            if class >= config.classes || !(factor.is_finite() && factor > 0.0) {
                return Err(SegError::BadInput(format!(
                    "class boost {class}={factor}: expected a class id below {} and a \
                     positive factor",
                    config.classes
                )));
            }
        }
        // Initial weights from the run's seed (candle's own initialisation is unseeded).
        let (varmap, vb) = SeededVars::new(options.seed ^ 0x1417_1a11).builder();
        let model = DeepLabV3Plus::new(config, vb)?;
        Ok(Self {
            config: config.clone(),
            options: options.clone(),
            varmap,
            model,
            momentum: HashMap::new(),
            progress: Progress {
                epochs_done: 0,
                options: options.clone(),
                train_loss: Vec::new(),
                val_miou: Vec::new(),
                seconds: 0.0,
            },
        })
    }

    /// Resumes from a checkpoint written by [`Trainer::save_checkpoint`]; `options.epochs`
    /// may extend the run, the rest of the options come from the checkpoint.
    pub fn resume(path: &Path, epochs: Option<usize>) -> Result<Self, SegError> {
        let file = weights::read(path)?;
        let progress = checkpoint_progress(path, &file)?;
        let mut options = progress.options.clone();
        if let Some(e) = epochs {
            options.epochs = e;
        }
        let mut trainer = Self::new(&file.config, &options)?;
        trainer.load_vars(path, &file)?;
        for (name, t) in &file.tensors {
            if let Some(var_name) = name.strip_prefix("momentum.") {
                trainer.momentum.insert(var_name.to_string(), t.clone());
            }
        }
        trainer.progress = Progress {
            options,
            ..progress
        };
        Ok(trainer)
    }

    /// Starts a new run (fresh schedule, momentum and progress, these `options`) from the
    /// network of a checkpoint: fine-tuning, e.g. with other class weights, a lower rate or
    /// with the changes `shape` allows:
    /// - another internal input size (the network is fully convolutional);
    /// - a depth channel added to an RGB network (its stem weights for depth start at zero,
    ///   so the widened network starts out computing exactly what the RGB one did);
    /// - output stride 2 for a stride-4 network: the [`crate::model::Refine`] stage is added,
    ///   freshly initialised (its correction starts at zero).
    ///
    /// The network's shape otherwise (width, classes, atrous rates) is the checkpoint's.
    pub fn init_from(
        path: &Path,
        shape: InitShape,
        options: &TrainOptions,
    ) -> Result<Self, SegError> {
        let file = weights::read(path)?;
        checkpoint_progress(path, &file)?;
        let config = fine_tuned_config(path, &file, shape)?;
        let mut trainer = Self::new(&config, options)?;
        trainer.load_vars(path, &file)?;
        Ok(trainer)
    }

    /// Starts a new run, as [`Trainer::init_from`] does, from *exported* weights (BatchNorm
    /// folded into the convolutions and stored as f16, as the shipped
    /// `deeplab_r18.safetensors` is), for when the run's checkpoint is gone. In inference the
    /// trainer's network computes what the file does; in training it starts from there too.
    ///
    /// Folding dropped the BatchNorm statistics, which training's batch statistics replace:
    /// each folded convolution `w·x + b` becomes the convolution `w·x` and a BatchNorm with the
    /// mean `μ` and variance `σ²` of `w·x` over `calibration` (training frames, un-augmented),
    /// `γ = √(σ² + ε)` and `β = b + μ`. That is `w·x + b` in inference whatever `μ` and `σ²`
    /// are, and in training on a batch whose statistics are `μ` and `σ²`; folding it gives
    /// back `w` and `b`. A layer's statistics depend on the layers before it, so they are
    /// measured in rounds of one training-mode pass over `calibration` each (a round's batch
    /// statistics are read back from the running averages, zeroed before the pass; the
    /// running variance's n/(n−1) is measured once with the batch taken twice), until no
    /// mean moves by more than 1e-4 of its channel's spread, at most one round per BatchNorm
    /// (enough for the deepest chain). A stride-2 stage added by `shape` keeps its
    /// initialisation, as with [`Trainer::init_from`].
    pub fn init_from_exported(
        path: &Path,
        shape: InitShape,
        options: &TrainOptions,
        calibration: &[Sample],
    ) -> Result<Self, SegError> {
        let file = weights::read(path)?;
        let bad = |reason: String| SegError::BadWeights {
            what: path.display().to_string(),
            reason,
        };
        if !is_exported(&file) {
            return Err(bad(
                "not exported weights (no folded `….conv.bias`, or BatchNorm tensors present); \
                 a training checkpoint is fine-tuned with `init_from`"
                    .into(),
            ));
        }
        if calibration.is_empty() {
            return Err(SegError::BadInput(
                "unfolding exported weights needs at least one calibration frame".into(),
            ));
        }
        let config = fine_tuned_config(path, &file, shape)?;
        let mut trainer = Self::new(&config, options)?;
        // The unfolded tensors: BatchNorm as the identity plus the folded bias (exact in
        // inference), calibrated below for training.
        let mut unfolded = file.tensors.clone();
        let mut norms = Vec::new();
        for (name, var) in trainer.vars()? {
            let Some(prefix) = name.strip_suffix(".bn.weight") else {
                continue;
            };
            let Some(bias) = file.tensors.get(&format!("{prefix}.conv.bias")) else {
                continue; // load_vars names it missing, or it is a new stride-2 stage's
            };
            let dims = var.dims().to_vec();
            let ones = Tensor::ones(dims.as_slice(), DType::F32, &Device::Cpu)?;
            unfolded.insert(format!("{prefix}.bn.weight"), ones.clone());
            unfolded.insert(format!("{prefix}.bn.bias"), bias.clone());
            unfolded.insert(format!("{prefix}.bn.running_mean"), ones.zeros_like()?);
            unfolded.insert(format!("{prefix}.bn.running_var"), (ones * (1.0 - BN_EPS))?);
            norms.push((prefix.to_string(), bias.clone()));
        }
        let file = weights::WeightFile {
            config: file.config,
            tensors: unfolded,
            metadata: HashMap::new(),
        };
        trainer.load_vars(path, &file)?;
        let (rounds, change) = trainer.calibrate_batch_norms(&norms, calibration)?;
        tracing::info!(
            weights = %path.display(),
            batch_norms = norms.len(),
            frames = calibration.len(),
            rounds,
            change,
            "exported weights unfolded"
        );
        Ok(trainer)
    }

    /// The calibration of [`Trainer::init_from_exported`]: `norms` are the BatchNorms
    /// (`prefix`, folded bias). Returns the rounds run and the last round's largest change of
    /// a mean, in units of its channel's spread.
    fn calibrate_batch_norms(
        &self,
        norms: &[(String, Tensor)],
        calibration: &[Sample],
    ) -> Result<(usize, f64), SegError> {
        let (w, h) = (self.config.input_width, self.config.input_height);
        let rgb: Vec<u8> = calibration
            .iter()
            .flat_map(|c| c.rgb.iter().copied())
            .collect();
        let depth: Vec<f32> = calibration
            .iter()
            .flat_map(|c| c.depth.iter().copied())
            .collect();
        let xs = self.input(rgb, &depth, (calibration.len(), h, w))?;
        let vars: HashMap<String, Var> = self.vars()?.into_iter().collect();
        let var = |prefix: &str, what: &str| -> Result<Var, SegError> {
            vars.get(&format!("{prefix}.bn.{what}"))
                .cloned()
                .ok_or_else(|| SegError::Internal(format!("no variable `{prefix}.bn.{what}`")))
        };
        // One training-mode pass: every BatchNorm's batch mean and (candle's) unbiased batch
        // variance, read back from running averages zeroed before it.
        let measure = |xs: &Tensor| -> Result<Vec<(Tensor, Tensor)>, SegError> {
            for (prefix, _) in norms {
                for what in ["running_mean", "running_var"] {
                    let v = var(prefix, what)?;
                    v.set(&v.as_tensor().zeros_like()?)?;
                }
            }
            drop(self.model.forward_t(xs, true)?);
            norms
                .iter()
                .map(|(prefix, _)| {
                    let mean = (var(prefix, "running_mean")?.as_tensor() / BN_MOMENTUM)?;
                    let variance = (var(prefix, "running_var")?.as_tensor() / BN_MOMENTUM)?;
                    Ok((mean, variance))
                })
                .collect()
        };
        let sum = |t: &Tensor| -> Result<f64, SegError> {
            Ok(f64::from(t.sum_all()?.to_scalar::<f32>()?))
        };
        // Training normalises by the biased variance v, the running average gets v·n/(n−1)
        // (n values per channel: the batch times the layer's height and width). n is a
        // layer's shape, so it is measured once: the batch twice over has the same
        // statistics at every layer and twice the values, and r₁ = v·n/(n−1),
        // r₂ = v·2n/(2n−1) give v = r₁·r₂/(2r₁ − r₂).
        let mut measured = measure(&xs)?;
        let doubled = measure(&Tensor::cat(&[&xs, &xs], 0)?)?;
        let biased: Vec<f64> = measured
            .iter()
            .zip(&doubled)
            .map(|((_, r1), (_, r2))| {
                let (s1, s2) = (sum(r1)?, sum(r2)?);
                Ok(if s1 > 0.0 && 2.0 * s1 > s2 {
                    s2 / (2.0 * s1 - s2)
                } else {
                    1.0
                })
            })
            .collect::<Result<_, SegError>>()?;
        let mut previous: Vec<Option<Tensor>> = vec![None; norms.len()];
        let mut change = f64::INFINITY;
        for round in 1..=norms.len() + 1 {
            if round > 1 {
                measured = measure(&xs)?;
            }
            change = 0.0;
            for (i, ((prefix, bias), (mean, unbiased))) in norms.iter().zip(&measured).enumerate() {
                let variance = (unbiased * biased[i])?;
                let spread = (&variance + BN_EPS)?.sqrt()?;
                var(prefix, "running_mean")?.set(mean)?;
                var(prefix, "running_var")?.set(&variance)?;
                var(prefix, "weight")?.set(&spread)?;
                var(prefix, "bias")?.set(&(bias + mean)?)?;
                let moved = match &previous[i] {
                    Some(p) => f64::from(
                        ((mean - p)?.abs()? / &spread)?
                            .max_all()?
                            .to_scalar::<f32>()?,
                    ),
                    None => f64::INFINITY,
                };
                change = change.max(moved);
                previous[i] = Some(mean.clone());
            }
            if change < 1e-4 {
                return Ok((round, change));
            }
        }
        Ok((norms.len() + 1, change))
    }

    /// Sets every variable from a checkpoint's tensors (same names and shapes).
    fn load_vars(&mut self, path: &Path, file: &weights::WeightFile) -> Result<(), SegError> {
        let bad = |reason: String| SegError::BadWeights {
            what: path.display().to_string(),
            reason,
        };
        let vars = self
            .varmap
            .data()
            .lock()
            .map_err(|_| bad("poisoned".into()))?;
        let adds_refine = self.config.output_stride < file.config.output_stride;
        for (name, var) in vars.iter() {
            let Some(t) = file.tensors.get(name) else {
                if adds_refine && name.starts_with(REFINE_PREFIX) {
                    continue; // the new stage keeps its initialisation
                }
                return Err(bad(format!("missing tensor `{name}`")));
            };
            let mut t = t.clone();
            if name == STEM_WEIGHT && self.config.depth && !file.config.depth {
                // RGB stem → RGB-D stem: the depth input's weights start at zero.
                let (o, _, kh, kw) = t.dims4()?;
                let zeros = Tensor::zeros((o, 1, kh, kw), t.dtype(), t.device())?;
                t = Tensor::cat(&[&t, &zeros], 1)?;
            }
            if t.dims() != var.dims() {
                return Err(bad(format!(
                    "tensor `{name}` is {:?}, the model needs {:?}",
                    t.dims(),
                    var.dims()
                )));
            }
            var.set(&t)?;
        }
        Ok(())
    }

    /// The network being trained.
    pub fn model(&self) -> &DeepLabV3Plus {
        &self.model
    }

    /// The run's progress so far.
    pub fn progress(&self) -> &Progress {
        &self.progress
    }

    /// The options in force.
    pub fn options(&self) -> &TrainOptions {
        &self.progress.options
    }

    fn vars(&self) -> Result<Vec<(String, Var)>, SegError> {
        let vars = self
            .varmap
            .data()
            .lock()
            .map_err(|_| SegError::Internal("variable map lock poisoned".into()))?;
        let mut v: Vec<(String, Var)> = vars.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(v)
    }

    /// Builds a batch tensor pair (normalised input, weighted one-hot target).
    fn batch_tensors(
        &self,
        batch: &[Crop],
        (w, h): (usize, usize),
        class_weights: &[f32],
    ) -> Result<(Tensor, Tensor), SegError> {
        let k = self.config.classes;
        let b = batch.len();
        let rgb: Vec<u8> = batch.iter().flat_map(|c| c.rgb.iter().copied()).collect();
        let depth: Vec<f32> = batch.iter().flat_map(|c| c.depth.iter().copied()).collect();
        let xs = self.input(rgb, &depth, (b, h, w))?;
        let mut target = vec![0f32; b * k * h * w];
        for (i, c) in batch.iter().enumerate() {
            for (p, &l) in c.labels.iter().enumerate() {
                target[(i * k + l as usize) * h * w + p] = class_weights[l as usize];
            }
        }
        let target = Tensor::from_vec(target, (b, k, h, w), &Device::Cpu)?;
        Ok((xs, target))
    }

    /// Normalised network input of `b` images of `h × w` (RGB bytes, depths for a depth
    /// network).
    fn input(
        &self,
        rgb: Vec<u8>,
        depth: &[f32],
        (b, h, w): (usize, usize, usize),
    ) -> Result<Tensor, SegError> {
        let xs = Tensor::from_vec(rgb, (b, h, w, 3), &Device::Cpu)?;
        if !self.config.depth {
            return Ok(DeepLabV3Plus::normalise(&xs)?);
        }
        if depth.len() != b * h * w {
            return Err(SegError::Internal(format!(
                "{} depths for {b} images of {w}×{h}",
                depth.len()
            )));
        }
        Ok(DeepLabV3Plus::normalise_rgbd(&xs, depth)?)
    }

    /// Weighted cross-entropy `−Σ wᵧ log pᵧ / Σ wᵧ` of logits against a weighted one-hot target.
    fn loss(logits: &Tensor, target: &Tensor) -> candle_core::Result<Tensor> {
        let log_p = candle_nn::ops::log_softmax(logits, 1)?;
        let total = target.sum_all()?;
        (log_p * target)?
            .sum_all()?
            .neg()?
            .broadcast_div(&(total + 1e-12)?)
    }

    /// One SGD-with-momentum step: `v ← μv + (g + λw)`, `w ← w − ηv`.
    fn sgd_step(
        &mut self,
        grads: &candle_core::backprop::GradStore,
        lr: f64,
    ) -> Result<(), SegError> {
        let (mu, l2) = (self.options.momentum, self.options.l2);
        for (name, var) in self.vars()? {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let g = (g + (var.as_tensor() * l2)?)?;
            let v = match self.momentum.get(&name) {
                Some(v) => ((v * mu)? + g)?,
                None => g,
            };
            var.set(&(var.as_tensor() - (&v * lr)?)?)?;
            self.momentum.insert(name, v);
        }
        Ok(())
    }

    /// Trains one epoch over `train` (shuffled, augmented); returns the mean loss.
    /// `on_batch(done, total, loss)` is called after every mini-batch.
    pub fn train_epoch(
        &mut self,
        train: &[Sample],
        class_weights: &[f32],
        mut on_batch: impl FnMut(usize, usize, f64),
    ) -> Result<f64, SegError> {
        let epoch = self.progress.epochs_done;
        let lr = self.options.lr_at(epoch);
        let mut rng =
            StdRng::seed_from_u64(self.options.seed.wrapping_mul(1_000_003) ^ epoch as u64);
        let mut order: Vec<usize> = (0..train.len()).collect();
        order.shuffle(&mut rng);
        let (w, h) = (self.config.input_width, self.config.input_height);
        let bs = self.options.batch.max(2);
        let batches: Vec<&[usize]> = order.chunks(bs).filter(|c| c.len() >= 2).collect();
        let started = std::time::Instant::now();
        let mut sum = 0.0;
        for (i, idx) in batches.iter().enumerate() {
            let size = match self.options.crop {
                Some((cw, ch)) => (cw.min(w), ch.min(h)),
                None => (w, h),
            };
            let batch: Vec<Crop> = idx
                .iter()
                .map(|&j| {
                    if self.options.augment {
                        augment_crop(
                            &train[j],
                            w,
                            h,
                            size,
                            self.options.photometric.as_ref(),
                            &mut rng,
                        )
                    } else {
                        let x0 = rng.random_range(0..=w - size.0);
                        let y0 = rng.random_range(0..=h - size.1);
                        crop_plain(&train[j], w, (x0, y0), size)
                    }
                })
                .collect();
            let (xs, target) = self.batch_tensors(&batch, size, class_weights)?;
            let logits = self.model.forward_t(&xs, true)?;
            let loss = Self::loss(&logits, &target)?;
            let loss_value = f64::from(loss.to_scalar::<f32>()?);
            if !loss_value.is_finite() {
                return Err(SegError::Diverged { epoch: epoch + 1 });
            }
            let grads = loss.backward()?;
            self.sgd_step(&grads, lr)?;
            sum += loss_value;
            on_batch(i + 1, batches.len(), loss_value);
        }
        let mean = sum / batches.len().max(1) as f64;
        self.progress.epochs_done += 1;
        self.progress.train_loss.push(mean);
        self.progress.seconds += started.elapsed().as_secs_f64();
        Ok(mean)
    }

    /// Confusion matrix of the network (inference mode) on samples at internal resolution.
    pub fn evaluate_internal(&self, samples: &[Sample]) -> Result<Confusion, SegError> {
        let (w, h) = (self.config.input_width, self.config.input_height);
        let mut m = Confusion::new(self.config.classes);
        for chunk in samples.chunks(8) {
            let rgb: Vec<u8> = chunk.iter().flat_map(|s| s.rgb.iter().copied()).collect();
            let depth: Vec<f32> = chunk.iter().flat_map(|s| s.depth.iter().copied()).collect();
            let xs = self.input(rgb, &depth, (chunk.len(), h, w))?;
            let pred = self
                .model
                .forward_t(&xs, false)?
                .argmax(1)?
                .to_dtype(DType::U8)?;
            let pred: Vec<u8> = pred.flatten_all()?.to_vec1()?;
            let truth: Vec<u8> = chunk
                .iter()
                .flat_map(|s| s.labels.iter().copied())
                .collect();
            m.add(&truth, &pred)?;
        }
        Ok(m)
    }

    /// Records the validation mean IoU of the epoch just trained.
    pub fn record_validation(&mut self, miou: f64) {
        self.progress.val_miou.push(miou);
    }

    fn tensors(&self) -> Result<HashMap<String, Tensor>, SegError> {
        Ok(self
            .vars()?
            .into_iter()
            .map(|(k, v)| (k, v.as_tensor().clone()))
            .collect())
    }

    /// Writes the full training state (f32 weights, BatchNorm statistics, momentum buffers,
    /// progress) so that [`Trainer::resume`] continues exactly.
    pub fn save_checkpoint(&self, path: &Path) -> Result<(), SegError> {
        let mut tensors = self.tensors()?;
        for (k, v) in &self.momentum {
            tensors.insert(format!("momentum.{k}"), v.clone());
        }
        let mut meta = HashMap::new();
        meta.insert(
            PROGRESS_KEY.to_string(),
            serde_json::to_string(&self.progress).map_err(|e| SegError::Internal(e.to_string()))?,
        );
        weights::write(path, &tensors, &self.config, &meta, DType::F32)
    }

    /// Writes inference weights: BatchNorm folded into the convolutions, stored as f16.
    pub fn export(&self, path: &Path, extra: &HashMap<String, String>) -> Result<(), SegError> {
        let folded = fold_batch_norms(&self.tensors()?)?;
        weights::write(path, &folded, &self.config, extra, DType::F16)
    }
}

/// The first convolution's weights, the only tensor whose shape depends on the input channels.
const STEM_WEIGHT: &str = "encoder.stem.conv.weight";
/// Key prefix of the [`crate::model::Refine`] stage's tensors.
const REFINE_PREFIX: &str = "refine.";

/// The network a fine-tuning run builds from `file`'s (see [`InitShape`]).
fn fine_tuned_config(
    path: &Path,
    file: &weights::WeightFile,
    shape: InitShape,
) -> Result<ModelConfig, SegError> {
    let bad = |reason: &str| SegError::BadWeights {
        what: path.display().to_string(),
        reason: reason.into(),
    };
    if file.config.depth && !shape.depth {
        return Err(bad("a depth network cannot be fine-tuned without depth"));
    }
    if shape.output_stride > file.config.output_stride {
        return Err(bad(&format!(
            "a network of output stride {} cannot be fine-tuned to output stride {}",
            file.config.output_stride, shape.output_stride
        )));
    }
    let config = ModelConfig {
        input_width: shape.input.0,
        input_height: shape.input.1,
        depth: shape.depth,
        output_stride: shape.output_stride,
        ..file.config.clone()
    };
    config.validate().map_err(|e| bad(&e))?;
    Ok(config)
}

/// Whether a weight file holds exported weights (BatchNorm folded into the convolutions, as
/// [`Trainer::export`] writes) rather than a training checkpoint's.
pub fn is_exported(file: &weights::WeightFile) -> bool {
    file.tensors.keys().any(|k| k.ends_with(".conv.bias"))
        && !file.tensors.keys().any(|k| k.contains(".bn."))
}

/// Frames of the training split that calibrate exported weights' BatchNorm statistics
/// ([`Trainer::init_from_exported`]).
pub const CALIBRATION_FRAMES: usize = 16;

/// The training progress stored in a checkpoint's metadata.
fn checkpoint_progress(path: &Path, file: &weights::WeightFile) -> Result<Progress, SegError> {
    let bad = |reason: String| SegError::BadWeights {
        what: path.display().to_string(),
        reason,
    };
    file.metadata
        .get(PROGRESS_KEY)
        .ok_or_else(|| bad("not a training checkpoint (no progress metadata)".into()))
        .and_then(|j| serde_json::from_str(j).map_err(|e| bad(e.to_string())))
}

/// What [`Trainer::init_from`] may change in a checkpoint's network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InitShape {
    /// Internal input size (width, height).
    pub input: (usize, usize),
    /// Whether the network reads depth.
    pub depth: bool,
    /// Output stride (2 or 4, at most the checkpoint's).
    pub output_stride: usize,
}

impl InitShape {
    /// The fine-tunable part of `config`.
    pub fn of(config: &ModelConfig) -> Self {
        Self {
            input: (config.input_width, config.input_height),
            depth: config.depth,
            output_stride: config.output_stride,
        }
    }
}

/// Everything a complete training run needs (what `evade seg train` parses).
#[derive(Debug, Clone)]
pub struct TrainRun {
    /// Frame directories or directories of frame directories.
    pub data: Vec<PathBuf>,
    /// Network shape (ignored when resuming: the checkpoint's is used; with `init`, only its
    /// [`InitShape`] is used).
    pub config: ModelConfig,
    /// Hyper-parameters (when resuming, only `epochs` is taken from here).
    pub options: TrainOptions,
    /// Where the exported (folded, f16) weights go after every epoch.
    pub out: PathBuf,
    /// Where the checkpoint goes after every epoch.
    pub checkpoint: PathBuf,
    /// Checkpoint to resume from.
    pub resume: Option<PathBuf>,
    /// Checkpoint whose network starts a new run (ignored when resuming).
    pub init: Option<PathBuf>,
    /// Draw an indicatif progress bar on stderr.
    pub progress_bar: bool,
}

/// Summary of a finished run.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    /// Frames in each part of the split.
    pub frames: [usize; 3],
    /// Class weights used.
    pub class_weights: Vec<f32>,
    /// Progress at the end (losses, validation mIoU per epoch, seconds).
    pub progress: Progress,
    /// Test-split metrics at internal resolution.
    pub test: crate::eval::EvalReport,
}

/// Loads the data, splits it, trains epoch by epoch (checkpoint + export after each), and
/// evaluates the test split at the network's internal resolution.
pub fn run(job: &TrainRun) -> Result<TrainSummary, SegError> {
    let mut trainer = match (&job.resume, &job.init) {
        (Some(path), _) => Trainer::resume(path, Some(job.options.epochs))?,
        (None, Some(path)) if is_exported(&weights::read(path)?) => {
            // Exported weights: their BatchNorm statistics come from training frames.
            let shape = InitShape::of(&job.config);
            let config = fine_tuned_config(path, &weights::read(path)?, shape)?;
            let frames = list_frames(&job.data)?;
            let train = split_frames(&frames, Split::Train, job.options.seed);
            let n = train.len().min(CALIBRATION_FRAMES);
            let calibration = load_samples(&train[..n], &config)?;
            Trainer::init_from_exported(path, shape, &job.options, &calibration)?
        }
        (None, Some(path)) => Trainer::init_from(path, InitShape::of(&job.config), &job.options)?,
        (None, None) => Trainer::new(&job.config, &job.options)?,
    };
    let config = trainer.config.clone();
    let seed = trainer.options().seed;
    let frames = list_frames(&job.data)?;
    if frames.len() < 5 {
        return Err(SegError::BadInput(format!(
            "{} labelled frame(s) found; a 60/20/20 split needs at least 5",
            frames.len()
        )));
    }
    let parts = [Split::Train, Split::Val, Split::Test].map(|s| split_frames(&frames, s, seed));
    tracing::info!(
        train = parts[0].len(),
        val = parts[1].len(),
        test = parts[2].len(),
        "split"
    );
    let train = load_samples(&parts[0], &config)?;
    let val = load_samples(&parts[1], &config)?;
    let class_weights = trainer.options().loss_weights(&train, config.classes);
    tracing::info!(
        weighting = ?trainer.options().class_weights,
        boost = ?trainer.options().class_boost,
        ?class_weights,
        "class weights"
    );
    let total = trainer.options().epochs;
    let bar = if job.progress_bar {
        let per_epoch = train.len().div_ceil(trainer.options().batch.max(2));
        let bar = indicatif::ProgressBar::new(
            ((total - trainer.progress.epochs_done.min(total)) * per_epoch) as u64,
        );
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} batches, eta {eta} {msg}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    while trainer.progress.epochs_done < total {
        let epoch = trainer.progress.epochs_done + 1;
        let lr = trainer.options().lr_at(epoch - 1);
        let loss = trainer.train_epoch(&train, &class_weights, |_, _, loss| {
            bar.inc(1);
            bar.set_message(format!("epoch {epoch}/{total} lr {lr:.2e} loss {loss:.4}"));
        })?;
        let miou = trainer.evaluate_internal(&val)?.report().mean_iou;
        trainer.record_validation(miou);
        let line = format!(
            "epoch {epoch}/{total}: lr {lr:.2e}, mean loss {loss:.4}, validation mIoU {miou:.4}"
        );
        // A bar on a non-terminal is hidden and swallows println: log the line to stderr then.
        if bar.is_hidden() {
            eprintln!("{line}");
        } else {
            bar.println(line);
        }
        trainer.save_checkpoint(&job.checkpoint)?;
        let mut meta = HashMap::new();
        meta.insert(
            PROGRESS_KEY.to_string(),
            serde_json::to_string(&trainer.progress)
                .map_err(|e| SegError::Internal(e.to_string()))?,
        );
        trainer.export(&job.out, &meta)?;
    }
    bar.finish_and_clear();
    let test = load_samples(&parts[2], &config)?;
    let report = trainer.evaluate_internal(&test)?.report();
    Ok(TrainSummary {
        frames: [parts[0].len(), parts[1].len(), parts[2].len()],
        class_weights,
        progress: trainer.progress.clone(),
        test: report,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(labels: Vec<u8>) -> Sample {
        Sample {
            frame_dir: PathBuf::new(),
            rgb: vec![0; labels.len() * 3],
            depth: Vec::new(),
            labels,
        }
    }

    /// A three-class network small enough to build in a unit test.
    fn tiny_config() -> ModelConfig {
        ModelConfig {
            classes: 3,
            width: 0.0625,
            input_width: 32,
            input_height: 32,
            atrous_rates: [1, 2, 3],
            depth: false,
            output_stride: 4,
        }
    }

    #[test]
    fn median_frequency_weights_balance_classes() {
        // Class 0: 6 of 8 pixels in both images; class 1: 2 of 8 in image a; class 2: 2 of 8 in b.
        let a = sample(vec![0, 0, 0, 0, 0, 0, 1, 1]);
        let b = sample(vec![0, 0, 0, 0, 0, 0, 2, 2]);
        let w = median_frequency_weights(&[a, b], 4);
        // f0 = 12/16, f1 = 2/8, f2 = 2/8; median 0.25.
        assert!((w[0] - 1.0 / 3.0).abs() < 1e-6, "{w:?}");
        assert!(
            (w[1] - 1.0).abs() < 1e-6 && (w[2] - 1.0).abs() < 1e-6,
            "{w:?}"
        );
        assert_eq!(w[3], 0.0);
    }

    #[test]
    fn softer_class_weightings_keep_absent_classes_at_zero() {
        let a = sample(vec![0, 0, 0, 0, 0, 0, 0, 1]);
        let median = median_frequency_weights(std::slice::from_ref(&a), 3);
        let sqrt = ClassWeighting::SqrtMedianFrequency.weights(std::slice::from_ref(&a), 3);
        let uniform = ClassWeighting::Uniform.weights(std::slice::from_ref(&a), 3);
        assert_eq!(
            ClassWeighting::MedianFrequency.weights(std::slice::from_ref(&a), 3),
            median
        );
        for c in 0..2 {
            assert!((sqrt[c] - median[c].sqrt()).abs() < 1e-6, "{sqrt:?}");
        }
        // The rare class still counts more than the common one, by less.
        assert!(median[1] / median[0] > sqrt[1] / sqrt[0] && sqrt[1] > sqrt[0]);
        assert_eq!(uniform, vec![1.0, 1.0, 0.0]);
        assert_eq!(sqrt[2], 0.0);
        assert_eq!(
            ClassWeighting::parse("sqrt"),
            Some(ClassWeighting::SqrtMedianFrequency)
        );
        assert_eq!(
            ClassWeighting::parse("median"),
            Some(ClassWeighting::MedianFrequency)
        );
        assert_eq!(
            ClassWeighting::parse("uniform"),
            Some(ClassWeighting::Uniform)
        );
        assert_eq!(ClassWeighting::parse("none"), None);
    }

    #[test]
    fn a_class_boost_multiplies_one_class_weight() {
        let a = sample(vec![0, 0, 0, 0, 0, 0, 1, 2]);
        let plain = TrainOptions {
            class_weights: ClassWeighting::SqrtMedianFrequency,
            ..TrainOptions::default()
        };
        let boosted = TrainOptions {
            class_boost: vec![(2, 2.5)],
            ..plain.clone()
        };
        let w = plain.loss_weights(std::slice::from_ref(&a), 3);
        let b = boosted.loss_weights(std::slice::from_ref(&a), 3);
        assert_eq!((b[0], b[1]), (w[0], w[1]));
        assert!((b[2] - 2.5 * w[2]).abs() < 1e-6, "{w:?} {b:?}");
        let config = tiny_config();
        for bad in [vec![(3, 2.0)], vec![(1, 0.0)], vec![(1, f32::NAN)]] {
            let options = TrainOptions {
                class_boost: bad,
                ..TrainOptions::default()
            };
            let err = Trainer::new(&config, &options).err().map(|e| e.to_string());
            assert!(
                err.is_some_and(|e| e.contains("class boost")),
                "{options:?}"
            );
        }
    }

    #[test]
    fn init_from_takes_the_network_but_not_the_run() {
        let config = tiny_config();
        let shape = |input: (usize, usize), depth: bool, output_stride: usize| InitShape {
            input,
            depth,
            output_stride,
        };
        let options = TrainOptions {
            epochs: 1,
            batch: 2,
            lr: 0.01,
            augment: false,
            ..TrainOptions::default()
        };
        let samples: Vec<Sample> = (0..2)
            .map(|i| Sample {
                frame_dir: PathBuf::new(),
                depth: Vec::new(),
                rgb: (0..32 * 32 * 3)
                    .map(|v| ((v * (i + 3)) % 251) as u8)
                    .collect(),
                labels: (0..32 * 32).map(|v| ((v / 32 + i) % 3) as u8).collect(),
            })
            .collect();
        let mut trainer = Trainer::new(&config, &options).unwrap();
        let w = median_frequency_weights(&samples, 3);
        trainer.train_epoch(&samples, &w, |_, _, _| {}).unwrap();
        let dir = std::env::temp_dir().join(format!("evade-seg-init-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ckpt = dir.join("c.ckpt.safetensors");
        trainer.save_checkpoint(&ckpt).unwrap();

        let fine = TrainOptions {
            lr: 0.001,
            class_weights: ClassWeighting::Uniform,
            ..options.clone()
        };
        let tuned = Trainer::init_from(&ckpt, shape((48, 32), false, 4), &fine).unwrap();
        assert_eq!(tuned.progress().epochs_done, 0, "a fresh run");
        assert_eq!(tuned.options(), &fine);
        assert_eq!(
            (tuned.config.input_width, tuned.config.input_height),
            (48, 32)
        );
        assert!(tuned.momentum.is_empty());
        let resumed = Trainer::resume(&ckpt, None).unwrap();
        assert_eq!(resumed.progress().epochs_done, 1);
        assert_eq!(
            resumed.options().class_weights,
            ClassWeighting::MedianFrequency
        );
        // Same network in both.
        let a = tuned.tensors().unwrap();
        let b = resumed.tensors().unwrap();
        assert_eq!(a.len(), b.len());
        for (name, t) in &a {
            let d = (t - &b[name]).unwrap().abs().unwrap().max_all().unwrap();
            assert_eq!(d.to_scalar::<f32>().unwrap(), 0.0, "{name}");
        }
        // Adding depth widens the stem with zero weights for the new channel.
        let rgbd = Trainer::init_from(&ckpt, shape((32, 32), true, 4), &fine).unwrap();
        let stem = &rgbd.tensors().unwrap()[STEM_WEIGHT];
        assert_eq!(stem.dim(1).unwrap(), 4);
        let rgb_part = stem.narrow(1, 0, 3).unwrap();
        let d = (&rgb_part - &a[STEM_WEIGHT])
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap();
        assert_eq!(d.to_scalar::<f32>().unwrap(), 0.0);
        let depth_part = stem
            .narrow(1, 3, 1)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap();
        assert_eq!(depth_part.to_scalar::<f32>().unwrap(), 0.0);
        // So the widened network computes what the RGB one did, whatever the depth.
        let rgb: Vec<u8> = samples[0].rgb.clone();
        let x3 = tuned.input(rgb.clone(), &[], (1, 32, 32)).unwrap();
        let x4 = rgbd.input(rgb, &[1.3; 32 * 32], (1, 32, 32)).unwrap();
        let y3 = tuned.model.forward_t(&x3, false).unwrap();
        let y4 = rgbd.model.forward_t(&x4, false).unwrap();
        let d = (y3 - y4).unwrap().abs().unwrap().max_all().unwrap();
        assert!(d.to_scalar::<f32>().unwrap() < 1e-4);
        // Output stride 2 adds the refinement stage, whose correction starts at zero: the
        // network's cells are the stride-4 network's bilinearly upsampled.
        let fine2 = Trainer::init_from(&ckpt, shape((32, 32), false, 2), &fine).unwrap();
        let x = tuned
            .input(samples[1].rgb.clone(), &[], (1, 32, 32))
            .unwrap();
        let c4 = tuned.model.cell_logits(&x, false).unwrap();
        let c2 = fine2.model.cell_logits(&x, false).unwrap();
        assert_eq!(c4.dims(), &[1, 3, 8, 8]);
        assert_eq!(c2.dims(), &[1, 3, 16, 16]);
        let up = crate::model::resize_bilinear(&c4, 16, 16).unwrap();
        let d = (up - c2).unwrap().abs().unwrap().max_all().unwrap();
        assert!(d.to_scalar::<f32>().unwrap() < 1e-5);
        let fine2_ckpt = dir.join("c2.ckpt.safetensors");
        fine2.save_checkpoint(&fine2_ckpt).unwrap();
        assert!(Trainer::init_from(&fine2_ckpt, shape((32, 32), false, 2), &fine).is_ok());
        match Trainer::init_from(&fine2_ckpt, shape((32, 32), false, 4), &fine) {
            Err(e) => assert!(e.to_string().contains("output stride"), "{e}"),
            Ok(_) => panic!("a stride-2 network fine-tuned to stride 4"),
        }
        assert!(Trainer::init_from(&ckpt, shape((32, 32), false, 3), &fine).is_err());
        assert!(Trainer::init_from(&dir.join("absent"), shape((32, 32), true, 4), &fine).is_err());
        // An exported (inference) file is no checkpoint.
        let exported = dir.join("w.safetensors");
        trainer.export(&exported, &HashMap::new()).unwrap();
        assert!(Trainer::init_from(&exported, shape((32, 32), false, 4), &fine).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn exported_weights_unfold_to_the_network_they_hold() {
        let config = tiny_config();
        let options = TrainOptions {
            epochs: 2,
            batch: 2,
            lr: 0.05,
            augment: false,
            ..TrainOptions::default()
        };
        let samples: Vec<Sample> = (0..4)
            .map(|i| Sample {
                frame_dir: PathBuf::new(),
                depth: Vec::new(),
                rgb: (0..32 * 32 * 3)
                    .map(|v| ((v * (i + 3) + 17 * i) % 251) as u8)
                    .collect(),
                labels: (0..32 * 32)
                    .map(|v| ((v / 32 + v % 7 + i) % 3) as u8)
                    .collect(),
            })
            .collect();
        // Trained for two epochs, so that its BatchNorms hold statistics and affine terms far
        // from their initial ones.
        let mut trainer = Trainer::new(&config, &options).unwrap();
        let w = median_frequency_weights(&samples, 3);
        for _ in 0..2 {
            trainer.train_epoch(&samples, &w, |_, _, _| {}).unwrap();
        }
        let dir = std::env::temp_dir().join(format!("evade-seg-unfold-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let exported = dir.join("w.safetensors");
        trainer.export(&exported, &HashMap::new()).unwrap();
        let ckpt = dir.join("c.ckpt.safetensors");
        trainer.save_checkpoint(&ckpt).unwrap();
        let file = weights::read(&exported).unwrap();
        assert!(is_exported(&file));
        assert!(!is_exported(&weights::read(&ckpt).unwrap()));
        let folded = DeepLabV3Plus::new(
            &config,
            candle_nn::VarBuilder::from_tensors(file.tensors.clone(), DType::F32, &Device::Cpu),
        )
        .unwrap();

        let shape = InitShape::of(&config);
        let fine = TrainOptions {
            lr: 0.001,
            ..options.clone()
        };
        let tuned = Trainer::init_from_exported(&exported, shape, &fine, &samples).unwrap();
        assert_eq!(tuned.progress().epochs_done, 0);
        let rgb: Vec<u8> = samples.iter().flat_map(|s| s.rgb.iter().copied()).collect();
        let xs = tuned.input(rgb, &[], (4, 32, 32)).unwrap();
        let max_abs = |t: &Tensor| -> f32 {
            t.abs()
                .unwrap()
                .max_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap()
        };
        let max_diff = |a: &Tensor, b: &Tensor| max_abs(&(a - b).unwrap());
        let reference = folded.forward_t(&xs, false).unwrap();
        let scale = max_abs(&reference);
        assert!(scale > 0.1, "{scale}");
        // Inference: the file's network.
        let eval = tuned.model.forward_t(&xs, false).unwrap();
        let d = max_diff(&eval, &reference);
        assert!(d < 1e-4 * scale, "inference differs by {d} (scale {scale})");
        // Exported again, the same weights (up to f16 rounding). (Before any training-mode
        // pass: that moves the running averages.)
        let again = dir.join("again.safetensors");
        tuned.export(&again, &HashMap::new()).unwrap();
        let again = weights::read(&again).unwrap();
        assert_eq!(again.tensors.len(), file.tensors.len());
        for (name, t) in &file.tensors {
            let m = max_abs(t);
            let d = max_diff(t, &again.tensors[name]);
            assert!(d <= 2e-3 * m.max(1e-3), "{name}: {d} of {m}");
        }
        // Training mode on the calibration frames: the same network too (the statistics
        // are what the batch has). With BatchNorm left at γ = 1 it is not.
        let train = tuned.model.forward_t(&xs, true).unwrap();
        let d = max_diff(&train, &reference);
        assert!(
            d < 2e-3 * scale,
            "training mode differs by {d} (scale {scale})"
        );
        let mut uncalibrated = file.tensors.clone();
        for (name, var) in tuned.vars().unwrap() {
            if let Some(prefix) = name.strip_suffix(".bn.weight") {
                let ones = var.as_tensor().ones_like().unwrap();
                uncalibrated.insert(name.clone(), ones.clone());
                let bias = file.tensors[&format!("{prefix}.conv.bias")].clone();
                uncalibrated.insert(format!("{prefix}.bn.bias"), bias);
                uncalibrated.insert(
                    format!("{prefix}.bn.running_mean"),
                    ones.zeros_like().unwrap(),
                );
                uncalibrated.insert(format!("{prefix}.bn.running_var"), ones);
            }
        }
        let mut plain = Trainer::new(&config, &fine).unwrap();
        let plain_file = weights::WeightFile {
            config: config.clone(),
            tensors: uncalibrated,
            metadata: HashMap::new(),
        };
        plain.load_vars(&exported, &plain_file).unwrap();
        let d = max_diff(&plain.model.forward_t(&xs, true).unwrap(), &reference);
        assert!(
            d > 1e-2 * scale,
            "uncalibrated training mode differs by only {d}"
        );
        // A checkpoint is no exported file, an exported file no checkpoint, and no frames
        // calibrate nothing.
        assert!(Trainer::init_from_exported(&ckpt, shape, &fine, &samples).is_err());
        assert!(Trainer::init_from(&exported, shape, &fine).is_err());
        assert!(Trainer::init_from_exported(&exported, shape, &fine, &[]).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn split_is_a_seeded_partition() {
        let frames: Vec<PathBuf> = (0..23).map(|i| PathBuf::from(format!("f{i:02}"))).collect();
        let parts: Vec<Vec<PathBuf>> = [Split::Train, Split::Val, Split::Test]
            .iter()
            .map(|&s| split_frames(&frames, s, 7))
            .collect();
        assert_eq!(
            parts.iter().map(Vec::len).collect::<Vec<_>>(),
            vec![14, 5, 4]
        );
        let mut all: Vec<PathBuf> = parts.concat();
        all.sort();
        assert_eq!(all, frames);
        assert_eq!(split_frames(&frames, Split::Test, 7), parts[2]);
        assert_ne!(split_frames(&frames, Split::Test, 8), parts[2]);
    }

    #[test]
    fn lr_schedule_steps() {
        let o = TrainOptions::default();
        assert_eq!(o.lr_at(0), 1e-3);
        assert!((o.lr_at(10) - 3e-4).abs() < 1e-12);
        assert!((o.lr_at(29) - 9e-5).abs() < 1e-12);
    }

    #[test]
    fn augmentation_flips_labels_with_the_image_and_keeps_label_ids() {
        let s = Sample {
            frame_dir: PathBuf::new(),
            rgb: (0..12).map(|v| v as u8 * 20).collect(),
            depth: vec![1.0, 2.0, 3.0, 4.0],
            labels: vec![1, 2, 3, 4],
        };
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..20 {
            let Crop { rgb, depth, labels } = augment(&s, 4, 1, &mut rng);
            assert_eq!(rgb.len(), 12);
            assert!(
                labels == [1, 2, 3, 4] || labels == [4, 3, 2, 1],
                "{labels:?}"
            );
            // Depth moves with the labels (label l sits at depth l) and is not jittered.
            let as_depth: Vec<f32> = labels.iter().map(|&l| f32::from(l)).collect();
            assert_eq!(depth, as_depth);
        }
        let plain = crop_plain(&s, 4, (1, 0), (2, 1));
        assert_eq!((plain.depth, plain.labels), (vec![2.0, 3.0], vec![2, 3]));
    }
}
