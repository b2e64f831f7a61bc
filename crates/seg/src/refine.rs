//! Learned refinement of the upsampled labels near their boundaries, at full resolution.
//!
//! The network predicts one score vector per 4×4 internal pixels (about 8.5×8.5 pixels of a
//! 960×540 frame); the guided upsampling ([`crate::upsample`]) places the boundaries between
//! those cells by colour and depth. Both are blind to what only a few full-resolution pixels
//! show: on the held-out frames *perfect* cell scores through the same upsampling still reach
//! only 0.945 recall of the robot base, which is mostly boundary (see
//! [`crate::upsample::oracle_labels`]). The [`Refiner`] re-labels every pixel within
//! [`RefinerConfig::radius`] pixels of a change of the upsampled labels (7–8 % of a frame;
//! every wrong pixel of the robot base lies there) with a small perceptron that reads a 5×5
//! patch around the pixel (offsets `−2s, −s, 0, s, 2s` pixels, `s` =
//! [`RefinerConfig::step`]): at each patch point the colour and depth difference to the
//! pixel, at the inner 3×3 points (or all 25, [`RefinerConfig::probs_side`]) the upsampled
//! class probabilities, and the pixel's own colour and depth. Its output is added to the log
//! of the pixel's upsampled probabilities, so a refiner whose last layer is zero computes
//! exactly the upsampling's labels; training starts there.
//!
//! Training runs on candle (like the network's); inference runs on a hand-written kernel
//! (`Kernel`) that computes the same function four pixels at a time, because one candle
//! matrix product over all candidates cost twice the refiner's whole time budget.
//!
//! It is trained after the network, on the network's own upsampled probabilities of frames
//! the network was not trained on ([`collect`], [`train`]; `evade seg train-refine`), and it
//! records a fingerprint of the network it was trained for: a refiner only loads onto that
//! network ([`crate::Segmenter::with_refiner`]).
//!
//! Its scores may carry per-class offsets ([`Refiner::class_offsets`], stored in the weight
//! file): a positive one trades the class's precision for its recall. [`OffsetSweep`] counts a
//! class's full-frame recall, precision and IoU at a list of offsets over labelled tuning
//! frames, and [`calibrate_offset`] picks the smallest that reaches a recall
//! (`evade seg calibrate-refiner`; the shipped refiner's base offset was chosen so).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Module, Tensor};
use candle_nn::{Linear, Optimizer, VarBuilder, VarMap};
#[cfg(test)]
use rand::Rng;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::SegError;
use crate::eval::Confusion;
use crate::image::read_labelled_rgbd;
use crate::upsample::best_class;

/// Patch points per side (offsets `−2s..=2s` in steps of `s`).
const PATCH: usize = 5;
/// Added to a probability before its log, so that a class the upsampling ruled out can still
/// be chosen.
const PROB_FLOOR: f64 = 1e-3;
/// At most this share of a frame's pixels is refined (a simulated frame has 7–8 %).
const MAX_SHARE: f64 = 0.2;
/// Rows per matrix product in evaluation.
const CHUNK: usize = 8192;

/// The refiner's shape, stored as JSON in its weight file's metadata.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RefinerConfig {
    /// Classes (the network's).
    pub classes: usize,
    /// Widths of the two hidden layers.
    pub hidden: [usize; 2],
    /// Spacing of the 5×5 patch points, pixels.
    pub step: usize,
    /// Pixels within this many pixels (Chebyshev) of a change of the upsampled labels are
    /// re-labelled.
    pub radius: usize,
    /// Side of the centred square of patch points whose upsampled probabilities are
    /// features: 3 (the inner 3×3) or 5 (all 25).
    #[serde(default = "inner_side")]
    pub probs_side: usize,
}

fn inner_side() -> usize {
    3
}

impl RefinerConfig {
    /// Metadata key of the config JSON.
    pub const METADATA_KEY: &str = "evade_refine_config";
    /// Metadata key of the fingerprint of the network the refiner was trained for.
    pub const NETWORK_KEY: &str = "evade_refine_network";
    /// Metadata key of the training report.
    pub const REPORT_KEY: &str = "evade_refine_report";
    /// Metadata key of the per-class score offsets ([`Refiner::class_offsets`]; absent = 0).
    pub const OFFSETS_KEY: &str = "evade_refine_class_offsets";
    /// Metadata key of the reports of the calibrations that chose the offsets: a JSON
    /// object with one report per calibrated class, by label name.
    pub const CALIBRATION_KEY: &str = "evade_refine_calibration";

    /// The shipped refiner's shape.
    pub fn shipped(classes: usize) -> Self {
        Self {
            classes,
            hidden: [32, 32],
            step: 8,
            radius: 6,
            probs_side: 3,
        }
    }

    /// Features per pixel.
    pub fn features(&self) -> usize {
        PATCH * PATCH * 4 + self.probs_side * self.probs_side * self.classes + 4
    }

    /// Where the pixel's own upsampled probabilities start in its feature vector.
    fn centre_probs(&self) -> usize {
        PATCH * PATCH * 4 + (self.probs_side * self.probs_side / 2) * self.classes
    }

    /// Whether the shape is one this crate can build and run: what is wrong, if not.
    pub fn validate(&self) -> Result<(), String> {
        if self.classes == 0 || self.classes > 256 {
            return Err(format!("{} classes", self.classes));
        }
        if self.hidden.iter().any(|&h| h == 0 || h > 4096) {
            return Err(format!("hidden widths {:?}", self.hidden));
        }
        if self.probs_side != 3 && self.probs_side != 5 {
            return Err(format!(
                "probabilities over {0}×{0} points",
                self.probs_side
            ));
        }
        if self.step == 0 || self.step > 64 || self.radius > 64 {
            return Err(format!("step {} / radius {}", self.step, self.radius));
        }
        Ok(())
    }
}

/// A 64-bit FNV-1a fingerprint of a network's weight file, binding a refiner to it.
pub fn fingerprint(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}

/// The perceptron of one pixel's patch features to class scores (see the module doc).
#[derive(Debug, Clone)]
pub struct Refiner {
    config: RefinerConfig,
    network: String,
    /// Added to each class's score before the best class is taken (see
    /// [`Refiner::class_offsets`]).
    offsets: Vec<f32>,
    l1: Linear,
    l2: Linear,
    l3: Linear,
}

/// One frame as the refiner reads it: colour, registered depth (metres, `≤ 0` = none) and the
/// upsampled probabilities (`classes` per pixel, 255 = 1; all zero = one-hot of the upsampled label,
/// as [`crate::Segmenter::upsampled_probs`] leaves them), all `width × height`, row-major.
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Interleaved RGB, `3 · width · height` bytes.
    pub rgb: &'a [u8],
    /// Depth, metres.
    pub depth: &'a [f32],
    /// Upsampled class probabilities, 255 = 1.
    pub probs: &'a [u8],
}

impl Refiner {
    fn build(config: RefinerConfig, network: String, vb: &VarBuilder) -> Result<Self, SegError> {
        config.validate().map_err(SegError::BadInput)?;
        let [h1, h2] = config.hidden;
        let l1 = candle_nn::linear(config.features(), h1, vb.pp("l1"))?;
        let l2 = candle_nn::linear(h1, h2, vb.pp("l2"))?;
        // The last layer starts at zero: the untrained refiner is the upsampling.
        let l3 = Linear::new(
            vb.pp("l3").get_with_hints(
                (config.classes, h2),
                "weight",
                candle_nn::Init::Const(0.0),
            )?,
            Some(vb.pp("l3").get_with_hints(
                config.classes,
                "bias",
                candle_nn::Init::Const(0.0),
            )?),
        );
        Ok(Self {
            config,
            network,
            offsets: vec![0.0; config.classes],
            l1,
            l2,
            l3,
        })
    }

    /// Parses a refiner weight file (safetensors; `what` names it in errors). Never panics on
    /// bad bytes.
    pub fn from_bytes(bytes: &[u8], what: &str) -> Result<Self, SegError> {
        let bad = |reason: String| SegError::BadWeights {
            what: what.to_string(),
            reason,
        };
        let metadata = crate::weights::metadata(bytes, what)?;
        let config: RefinerConfig = serde_json::from_str(
            metadata
                .get(RefinerConfig::METADATA_KEY)
                .ok_or_else(|| bad(format!("no `{}` metadata", RefinerConfig::METADATA_KEY)))?,
        )
        .map_err(|e| bad(format!("`{}` metadata: {e}", RefinerConfig::METADATA_KEY)))?;
        config
            .validate()
            .map_err(|e| bad(format!("implausible config: {e}")))?;
        let network = metadata
            .get(RefinerConfig::NETWORK_KEY)
            .ok_or_else(|| bad(format!("no `{}` metadata", RefinerConfig::NETWORK_KEY)))?
            .clone();
        let offsets = match metadata.get(RefinerConfig::OFFSETS_KEY) {
            None => vec![0.0; config.classes],
            Some(text) => serde_json::from_str::<Vec<f32>>(text)
                .map_err(|e| bad(format!("`{}` metadata: {e}", RefinerConfig::OFFSETS_KEY)))?,
        };
        let file = crate::weights::parse_tensors(bytes, what)?;
        let vb = VarBuilder::from_tensors(file, DType::F32, &Device::Cpu);
        Self::build(config, network, &vb)
            .map_err(|e| bad(e.to_string()))?
            .with_class_offsets(offsets)
            .map_err(|e| bad(e.to_string()))
    }

    /// Reads a refiner weight file.
    pub fn load(path: &Path) -> Result<Self, SegError> {
        Self::from_bytes(&crate::image::read(path)?, &path.display().to_string())
    }

    /// Its shape.
    pub fn config(&self) -> &RefinerConfig {
        &self.config
    }

    /// The fingerprint of the network it was trained for ([`fingerprint`]).
    pub fn network(&self) -> &str {
        &self.network
    }

    /// The per-class offsets added to the scores before the best class is taken: 0 for a
    /// refiner as trained; a positive offset trades a class's precision for its recall
    /// ([`calibrate_offset`]).
    pub fn class_offsets(&self) -> &[f32] {
        &self.offsets
    }

    /// The same refiner with other class offsets (one finite value per class, within ±20).
    pub fn with_class_offsets(mut self, offsets: Vec<f32>) -> Result<Self, SegError> {
        if offsets.len() != self.config.classes
            || offsets.iter().any(|v| !v.is_finite() || v.abs() > 20.0)
        {
            return Err(SegError::BadInput(format!(
                "class offsets {offsets:?}: need {} finite values within ±20",
                self.config.classes
            )));
        }
        self.offsets = offsets;
        Ok(self)
    }

    /// Class scores of `n × features` rows (offsets included).
    pub fn logits(&self, features: &Tensor) -> Result<Tensor, SegError> {
        let k = self.config.classes;
        let prior = (features.narrow(1, self.config.centre_probs(), k)? + PROB_FLOOR)?.log()?;
        let h = self.l1.forward(features)?.relu()?;
        let h = self.l2.forward(&h)?.relu()?;
        let offsets = Tensor::new(self.offsets.as_slice(), features.device())?.unsqueeze(0)?;
        Ok((self.l3.forward(&h)? + prior)?.broadcast_add(&offsets)?)
    }

    /// Re-labels the pixels of `labels` (the upsampling's, `frame`'s size) near their
    /// boundaries; returns how many pixels it looked at. At most a fifth of the frame is
    /// looked at: where the band around the boundaries is wider, it is narrowed, and where
    /// the boundary pixels alone are more, nothing is refined.
    pub fn refine(&self, frame: &FrameView, labels: &mut [u8]) -> Result<usize, SegError> {
        let k = self.config.classes;
        let candidates = self.band(frame, labels)?;
        let mut best = vec![0u8; candidates.len()];
        self.score_band(frame, labels, &candidates, &mut best, 1, |best, scores| {
            best[0] = best_class(scores[..k].iter().copied()).0 as u8;
        })?;
        for (&i, &c) in candidates.iter().zip(&best) {
            labels[i as usize] = c;
        }
        Ok(candidates.len())
    }

    /// The pixels [`Refiner::refine`] would re-label (ascending) and their class scores,
    /// offsets included (`classes` per pixel).
    pub fn scores(
        &self,
        frame: &FrameView,
        labels: &[u8],
    ) -> Result<(Vec<u32>, Vec<f32>), SegError> {
        let k = self.config.classes;
        let candidates = self.band(frame, labels)?;
        let mut scores = vec![0f32; candidates.len() * k];
        self.score_band(frame, labels, &candidates, &mut scores, k, |dst, src| {
            dst.copy_from_slice(&src[..k]);
        })?;
        Ok((candidates, scores))
    }

    /// The candidate pixels of a frame, its buffers' sizes checked. A frame with boundaries
    /// everywhere (texture, noise) would make every pixel a candidate: the band is narrowed
    /// until it is at most `MAX_SHARE` of the frame, so the refinement's cost stays bounded
    /// (pixels nearest a boundary are kept); if even the boundary pixels alone are more,
    /// there are none.
    fn band(&self, frame: &FrameView, labels: &[u8]) -> Result<Vec<u32>, SegError> {
        let (w, h, k) = (frame.width, frame.height, self.config.classes);
        if labels.len() != w * h
            || frame.rgb.len() != 3 * w * h
            || frame.depth.len() != w * h
            || frame.probs.len() != k * w * h
        {
            return Err(SegError::BadInput(format!(
                "refining a {w}×{h} frame needs {} labels, {} RGB bytes, {} depths and {} \
                 probabilities; got {}, {}, {}, {}",
                w * h,
                3 * w * h,
                w * h,
                k * w * h,
                labels.len(),
                frame.rgb.len(),
                frame.depth.len(),
                frame.probs.len()
            )));
        }
        let too_many = |n: usize| n as f64 > MAX_SHARE * (w * h) as f64;
        let mut radius = self.config.radius;
        let mut candidates = candidates(labels, w, h, radius);
        while too_many(candidates.len()) {
            if radius == 0 {
                tracing::debug!(
                    "{} of {} pixels lie on a label boundary: not refined",
                    candidates.len(),
                    w * h
                );
                return Ok(Vec::new());
            }
            radius /= 2;
            candidates = self::candidates(labels, w, h, radius);
        }
        Ok(candidates)
    }

    /// Scores `candidates` in parallel on the inference kernel, handing each pixel's scores
    /// (offsets included; the first `classes` of the slice) with its `per_pixel` slots of
    /// `out` to `emit`.
    fn score_band<T: Send>(
        &self,
        frame: &FrameView,
        labels: &[u8],
        candidates: &[u32],
        out: &mut [T],
        per_pixel: usize,
        emit: impl Fn(&mut [T], &[f32]) + Sync,
    ) -> Result<(), SegError> {
        const GROUP: usize = 256;
        let kernel = Kernel::of(self)?;
        let (nf, width) = (self.config.features(), kernel.layers[2].outputs);
        out.par_chunks_mut(GROUP * per_pixel)
            .zip(candidates.par_chunks(GROUP))
            .for_each(|(out, chunk)| {
                let mut rows = vec![0f32; ROWS * nf];
                let mut scratch = kernel.scratch();
                for (out, group) in out.chunks_mut(ROWS * per_pixel).zip(chunk.chunks(ROWS)) {
                    for (row, &i) in rows.chunks_exact_mut(nf).zip(group) {
                        features(&self.config, frame, labels, i as usize, row);
                    }
                    let logits = kernel.logits(&rows, &mut scratch);
                    for (dst, src) in out.chunks_mut(per_pixel).zip(logits.chunks_exact(width)) {
                        emit(dst, src);
                    }
                }
            });
        Ok(())
    }
}

/// The refiner's weights packed for [`ROWS`] pixels at a time: inference runs on groups of
/// candidate pixels, fused with their feature extraction. (Through candle's matrix product
/// the perceptron cost 29 ms on a 960×540 frame; this way the whole refinement takes about
/// 15 ms on 2 cores.)
struct Kernel {
    layers: [Packed; 3],
    /// `ln(v / 255 + PROB_FLOOR)` for the 256 probability steps: the prior added to the last
    /// layer's output.
    prior: [f32; 256],
    /// [`Refiner::class_offsets`].
    offsets: Vec<f32>,
    centre: usize,
    classes: usize,
    /// Whether [`layer_avx2_fma`] may run.
    #[cfg(target_arch = "x86_64")]
    avx2_fma: bool,
}

/// One dense layer's weights, outputs padded to a multiple of [`BLOCK`] (padding weights and
/// biases 0, so padded outputs are 0 after the activation and add nothing to the next layer)
/// and stored block by block: `w[(block · inputs + j) · BLOCK + t]` is input `j`'s weight
/// to output `block · BLOCK + t`, so each block's weights stream contiguously.
struct Packed {
    inputs: usize,
    outputs: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

impl Packed {
    /// From candle's `outputs × real_inputs` weight, for `inputs ≥ real_inputs` inputs (the
    /// previous layer's padded width).
    fn of(l: &Linear, inputs: usize) -> Result<Self, SegError> {
        let (n_out, n_in) = l.weight().dims2()?;
        let weight: Vec<f32> = l.weight().flatten_all()?.to_vec1()?;
        let bias: Vec<f32> = match l.bias() {
            Some(b) => b.to_vec1()?,
            None => return Err(SegError::Internal("refiner layer without bias".into())),
        };
        let outputs = n_out.div_ceil(BLOCK) * BLOCK;
        let mut w = vec![0f32; outputs * inputs];
        for o in 0..n_out {
            let (block, t) = (o / BLOCK, o % BLOCK);
            for j in 0..n_in {
                w[(block * inputs + j) * BLOCK + t] = weight[o * n_in + j];
            }
        }
        let mut b = vec![0f32; outputs];
        b[..n_out].copy_from_slice(&bias);
        Ok(Self {
            inputs,
            outputs,
            w,
            b,
        })
    }
}

/// Feature rows that go through each layer together: each weight loaded serves all of them
/// (the first layer's weights do not fit the L1 cache; one row at a time was bound by
/// streaming them from L2, and the small layers by the multiply–add latency).
const ROWS: usize = 4;
/// Outputs accumulated at once per row: 2 AVX vectors × [`ROWS`] rows = eight independent
/// sums in registers.
const BLOCK: usize = 16;

/// A packed dense layer without activation for `R` rows: `out[r · outputs + o] = b[o] + Σ_j
/// x[r · inputs + j] · W[j, o]`, one block of [`BLOCK`] outputs at a time, its sums in
/// registers while the inputs stream by. `FUSED` uses fused multiply–adds.
#[inline(always)]
fn rows_layer<const FUSED: bool, const R: usize>(x: &[f32], layer: &Packed, out: &mut [f32]) {
    let (n_in, n_out) = (layer.inputs, layer.outputs);
    let xs: [&[f32]; R] = std::array::from_fn(|r| &x[r * n_in..][..n_in]);
    for (block, (wb, bb)) in layer
        .w
        .chunks_exact(n_in * BLOCK)
        .zip(layer.b.chunks_exact(BLOCK))
        .enumerate()
    {
        let mut acc = [[0f32; BLOCK]; R];
        for a in &mut acc {
            a.copy_from_slice(bb);
        }
        for (j, wj) in wb.chunks_exact(BLOCK).enumerate() {
            let Ok(wj) = <&[f32; BLOCK]>::try_from(wj) else {
                continue;
            };
            for (a, x) in acc.iter_mut().zip(&xs) {
                let v = x[j];
                for (a, &wv) in a.iter_mut().zip(wj) {
                    *a = if FUSED {
                        v.mul_add(wv, *a)
                    } else {
                        *a + v * wv
                    };
                }
            }
        }
        for (r, a) in acc.iter().enumerate() {
            out[r * n_out + block * BLOCK..][..BLOCK].copy_from_slice(a);
        }
    }
}

/// [`rows_layer`] for [`ROWS`] rows, compiled for AVX2 with FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn layer_avx2_fma(x: &[f32], layer: &Packed, out: &mut [f32]) {
    rows_layer::<true, ROWS>(x, layer, out);
}

/// [`rows_layer`] for [`ROWS`] rows, for any CPU.
fn layer_portable(x: &[f32], layer: &Packed, out: &mut [f32]) {
    rows_layer::<false, ROWS>(x, layer, out);
}

impl Kernel {
    fn of(refiner: &Refiner) -> Result<Self, SegError> {
        let l1 = Packed::of(&refiner.l1, refiner.config.features())?;
        let l2 = Packed::of(&refiner.l2, l1.outputs)?;
        let l3 = Packed::of(&refiner.l3, l2.outputs)?;
        Ok(Self {
            layers: [l1, l2, l3],
            prior: std::array::from_fn(|v| (v as f32 / 255.0 + PROB_FLOOR as f32).ln()),
            offsets: refiner.offsets.clone(),
            centre: refiner.config.centre_probs(),
            classes: refiner.config.classes,
            #[cfg(target_arch = "x86_64")]
            avx2_fma: std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma"),
        })
    }

    fn scratch(&self) -> [Vec<f32>; 3] {
        self.layers.each_ref().map(|l| vec![0.0; ROWS * l.outputs])
    }

    /// Class scores of [`ROWS`] feature rows (`ROWS × features`, row-major) into
    /// `scratch[2]` (`ROWS` rows of the last layer's padded width; the first `classes` of
    /// each are the scores).
    fn logits<'s>(&self, rows: &[f32], scratch: &'s mut [Vec<f32>; 3]) -> &'s [f32] {
        let [h1, h2, out] = scratch;
        let [l1, l2, l3] = &self.layers;
        self.layer(rows, l1, h1);
        h1.iter_mut().for_each(|v| *v = v.max(0.0));
        self.layer(h1, l2, h2);
        h2.iter_mut().for_each(|v| *v = v.max(0.0));
        self.layer(h2, l3, out);
        let (nf, k) = (l1.inputs, self.classes);
        for (o, row) in out.chunks_exact_mut(l3.outputs).zip(rows.chunks_exact(nf)) {
            for ((o, &p), &off) in o
                .iter_mut()
                .zip(&row[self.centre..][..k])
                .zip(&self.offsets)
            {
                // `p` is a 1/255 step (or exactly 1): back to its step.
                *o += self.prior[((p * 255.0).round() as usize).min(255)] + off;
            }
        }
        out
    }

    /// A packed layer for [`ROWS`] rows on the fastest path the CPU has.
    fn layer(&self, x: &[f32], layer: &Packed, out: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2_fma {
            // SAFETY: `avx2_fma` is set only where the CPU reports both features.
            unsafe { layer_avx2_fma(x, layer, out) };
            return;
        }
        layer_portable(x, layer, out);
    }
}

/// Indices (row-major, ascending) of the pixels within `radius` pixels (Chebyshev) of a pixel
/// whose right or lower neighbour has another label.
pub fn candidates(labels: &[u8], width: usize, height: usize, radius: usize) -> Vec<u32> {
    let n = width * height;
    // Horizontal pass: distance to the nearest edge pixel of the same row, ≤ radius.
    let mut near_row = vec![false; n];
    near_row
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, out)| {
            let row = &labels[y * width..][..width];
            let below = (y + 1 < height).then(|| &labels[(y + 1) * width..][..width]);
            let is_edge = |x: usize| {
                (x + 1 < width && row[x + 1] != row[x]) || below.is_some_and(|b| b[x] != row[x])
            };
            // edges[x]: edge pixels left of x; x is marked when [x − radius, x + radius]
            // holds one.
            let mut edges = vec![0u32; width + 1];
            for x in 0..width {
                edges[x + 1] = edges[x] + u32::from(is_edge(x));
            }
            for (x, o) in out.iter_mut().enumerate() {
                *o = edges[(x + radius + 1).min(width)] > edges[x.saturating_sub(radius)];
            }
        });
    // Vertical pass over the row marks.
    let mut out = Vec::new();
    let mut count = vec![0u32; width];
    // count[x]: marked rows in the window [y − radius, y + radius] for column x.
    for y in 0..radius.min(height) {
        for (c, &m) in count.iter_mut().zip(&near_row[y * width..][..width]) {
            *c += u32::from(m);
        }
    }
    for y in 0..height {
        if y + radius < height {
            for (c, &m) in count
                .iter_mut()
                .zip(&near_row[(y + radius) * width..][..width])
            {
                *c += u32::from(m);
            }
        }
        if y > radius {
            for (c, &m) in count
                .iter_mut()
                .zip(&near_row[(y - radius - 1) * width..][..width])
            {
                *c -= u32::from(m);
            }
        }
        for (x, &c) in count.iter().enumerate() {
            if c > 0 {
                out.push((y * width + x) as u32);
            }
        }
    }
    out
}

/// The features of pixel `i` of `frame` into `out` (`config.features()` values): per point
/// of the 5×5 patch its colour difference to the pixel (/64) and depth difference (×8,
/// clamped to ±2, 0 without a reading); per point of the centred
/// [`RefinerConfig::probs_side`]² square its upsampled probabilities (one-hot of `upsampled`,
/// the upsampling's labels, where `frame.probs` holds zeros); then the pixel's colour (/255)
/// and depth ((d − 1.6)/0.5, 0 without a reading). Patch points outside the frame take the
/// nearest border pixel.
pub fn features(
    config: &RefinerConfig,
    frame: &FrameView,
    upsampled: &[u8],
    i: usize,
    out: &mut [f32],
) {
    let (w, h, k) = (frame.width, frame.height, config.classes);
    let (x, y) = ((i % w) as isize, (i / w) as isize);
    let step = config.step as isize;
    let pc = &frame.rgb[i * 3..][..3];
    let pd = frame.depth[i];
    let mut o = 0;
    let reach_px = 2 * step;
    let interior =
        x >= reach_px && y >= reach_px && x + reach_px < w as isize && y + reach_px < h as isize;
    let at = |dx: isize, dy: isize| {
        if interior {
            // No clamping needed: the whole patch lies inside the frame.
            ((y + dy * step) * w as isize + x + dx * step) as usize
        } else {
            let yy = (y + dy * step).clamp(0, h as isize - 1) as usize;
            let xx = (x + dx * step).clamp(0, w as isize - 1) as usize;
            yy * w + xx
        }
    };
    let (pr, pg, pb) = (f32::from(pc[0]), f32::from(pc[1]), f32::from(pc[2]));
    for dy in -2..=2 {
        for dx in -2..=2 {
            let q = at(dx, dy);
            let (out, qc) = (&mut out[o..o + 4], &frame.rgb[q * 3..q * 3 + 3]);
            out[0] = (f32::from(qc[0]) - pr) * (1.0 / 64.0);
            out[1] = (f32::from(qc[1]) - pg) * (1.0 / 64.0);
            out[2] = (f32::from(qc[2]) - pb) * (1.0 / 64.0);
            let qd = frame.depth[q];
            out[3] = if pd > 0.0 && qd > 0.0 {
                ((qd - pd) * 8.0).clamp(-2.0, 2.0)
            } else {
                0.0
            };
            o += 4;
        }
    }
    let reach = (config.probs_side / 2) as isize;
    for dy in -reach..=reach {
        for dx in -reach..=reach {
            let q = at(dx, dy);
            let p = &frame.probs[q * k..][..k];
            let dst = &mut out[o..o + k];
            if p.iter().all(|&v| v == 0) {
                dst.fill(0.0);
                dst[usize::from(upsampled[q]).min(k - 1)] = 1.0;
            } else {
                for (d, &v) in dst.iter_mut().zip(p) {
                    *d = f32::from(v) * (1.0 / 255.0);
                }
            }
            o += k;
        }
    }
    for t in 0..3 {
        out[o + t] = f32::from(pc[t]) / 255.0;
    }
    out[o + 3] = if pd > 0.0 { (pd - 1.6) / 0.5 } else { 0.0 };
}

/// Training samples: candidate pixels' features (stored as `f16`) and their true classes.
#[derive(Debug, Clone)]
pub struct SampleSet {
    /// Features per sample.
    pub features: usize,
    /// `features` values per sample.
    pub data: Vec<half::f16>,
    /// True class per sample.
    pub labels: Vec<u8>,
    /// Frames the samples come from.
    pub frames: usize,
}

impl SampleSet {
    /// Samples held.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    fn batch(&self, idx: &[usize]) -> Result<(Tensor, Tensor), SegError> {
        let nf = self.features;
        let mut xs = Vec::with_capacity(idx.len() * nf);
        for &i in idx {
            xs.extend(self.data[i * nf..][..nf].iter().map(|v| v.to_f32()));
        }
        let ys: Vec<u32> = idx.iter().map(|&i| u32::from(self.labels[i])).collect();
        Ok((
            Tensor::from_vec(xs, (idx.len(), nf), &Device::Cpu)?,
            Tensor::from_vec(ys, idx.len(), &Device::Cpu)?,
        ))
    }
}

/// Runs `segmenter` (without refinement) over labelled frames and keeps, per frame, up to
/// `per_frame` candidate pixels drawn at random (all of them when `per_frame` is 0).
pub fn collect(
    segmenter: &crate::Segmenter,
    config: &RefinerConfig,
    frames: &[PathBuf],
    per_frame: usize,
    seed: u64,
    progress: &indicatif::ProgressBar,
) -> Result<SampleSet, SegError> {
    let nf = config.features();
    let mut set = SampleSet {
        features: nf,
        data: Vec::new(),
        labels: Vec::new(),
        frames: 0,
    };
    let mut rng = StdRng::seed_from_u64(seed);
    let mut row = vec![0f32; nf];
    for dir in frames {
        let (img, depth) = read_labelled_rgbd(dir)?;
        let (w, h) = (img.rgb.width, img.rgb.height);
        let (labels, probs) = segmenter.upsampled_probs(&img.rgb, &depth)?;
        if let Some(&bad) = img.labels.iter().find(|&&l| l as usize >= config.classes) {
            return Err(SegError::BadInput(format!(
                "{}: label id {bad} outside 0..{}",
                dir.display(),
                config.classes
            )));
        }
        let mut cand = candidates(&labels, w, h, config.radius);
        if per_frame > 0 && cand.len() > per_frame {
            cand.shuffle(&mut rng);
            cand.truncate(per_frame);
        }
        let view = FrameView {
            width: w,
            height: h,
            rgb: &img.rgb.data,
            depth: &depth,
            probs: &probs,
        };
        for &i in &cand {
            features(config, &view, &labels, i as usize, &mut row);
            set.data.extend(row.iter().map(|&v| half::f16::from_f32(v)));
            set.labels.push(img.labels[i as usize]);
        }
        set.frames += 1;
        progress.inc(1);
    }
    Ok(set)
}

/// How a refiner is trained.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineTrainOptions {
    /// Passes over the samples.
    pub epochs: usize,
    /// Samples per step.
    pub batch: usize,
    /// Peak learning rate of Adam (cosine decay to 0 over the run).
    pub lr: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
    /// Seed of the shuffles and the initial weights' draw order.
    pub seed: u64,
}

impl Default for RefineTrainOptions {
    fn default() -> Self {
        Self {
            epochs: 10,
            batch: 4096,
            lr: 2e-3,
            weight_decay: 1e-4,
            seed: 1,
        }
    }
}

/// A trained refiner with the variables behind it.
pub struct Trained {
    /// The refiner.
    pub refiner: Refiner,
    /// Its variables (for saving).
    pub vars: VarMap,
    /// Per epoch: mean training loss, validation accuracy on the candidate pixels.
    pub epochs: Vec<(f64, f64)>,
    /// The confusion on the validation candidates after the last epoch.
    pub validation: Confusion,
}

/// Trains a refiner for the network with fingerprint `network` on `train`, reporting the
/// accuracy on `val`'s candidate pixels after every epoch through `on_epoch`.
pub fn train(
    config: RefinerConfig,
    network: &str,
    train: &SampleSet,
    val: &SampleSet,
    options: &RefineTrainOptions,
    mut on_epoch: impl FnMut(usize, f64, &Confusion),
) -> Result<Trained, SegError> {
    if train.is_empty() || options.batch == 0 || options.epochs == 0 {
        return Err(SegError::BadInput(format!(
            "refiner training needs samples ({}), a batch ({}) and epochs ({})",
            train.len(),
            options.batch,
            options.epochs
        )));
    }
    let (vars, vb) = crate::init::SeededVars::new(options.seed ^ 0x1417_1a11).builder();
    let refiner = Refiner::build(config, network.to_string(), &vb)?;
    let mut opt = candle_nn::AdamW::new(
        vars.all_vars(),
        candle_nn::ParamsAdamW {
            lr: options.lr,
            weight_decay: options.weight_decay,
            ..Default::default()
        },
    )?;
    let mut rng = StdRng::seed_from_u64(options.seed);
    let steps_per_epoch = train.len().div_ceil(options.batch);
    let total = (steps_per_epoch * options.epochs) as f64;
    let mut step = 0usize;
    let mut epochs = Vec::new();
    let mut validation = Confusion::new(config.classes);
    for epoch in 1..=options.epochs {
        let mut order: Vec<usize> = (0..train.len()).collect();
        order.shuffle(&mut rng);
        let mut loss_sum = 0.0;
        for idx in order.chunks(options.batch) {
            let (xs, ys) = train.batch(idx)?;
            let loss = candle_nn::loss::cross_entropy(&refiner.logits(&xs)?, &ys)?;
            let l = f64::from(loss.to_scalar::<f32>()?);
            if !l.is_finite() {
                return Err(SegError::Diverged { epoch });
            }
            loss_sum += l;
            opt.set_learning_rate(
                options.lr * 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / total).cos()),
            );
            opt.backward_step(&loss)?;
            step += 1;
        }
        validation = evaluate(&refiner, val)?;
        let loss = loss_sum / steps_per_epoch as f64;
        on_epoch(epoch, loss, &validation);
        epochs.push((loss, validation.report().global_accuracy));
    }
    Ok(Trained {
        refiner,
        vars,
        epochs,
        validation,
    })
}

/// The refiner's confusion on a sample set's candidate pixels.
pub fn evaluate(refiner: &Refiner, set: &SampleSet) -> Result<Confusion, SegError> {
    let mut confusion = Confusion::new(refiner.config.classes);
    let idx: Vec<usize> = (0..set.len()).collect();
    for chunk in idx.chunks(CHUNK) {
        let (xs, ys) = set.batch(chunk)?;
        let pred: Vec<u8> = refiner
            .logits(&xs)?
            .argmax(1)?
            .to_vec1::<u32>()?
            .into_iter()
            .map(|c| c as u8)
            .collect();
        let truth: Vec<u8> = ys.to_vec1::<u32>()?.into_iter().map(|c| c as u8).collect();
        confusion.add(&truth, &pred)?;
    }
    Ok(confusion)
}

/// The upsampling's own confusion on a sample set's candidate pixels (the refiner's baseline).
pub fn baseline(config: &RefinerConfig, set: &SampleSet) -> Result<Confusion, SegError> {
    let (k, c0, nf) = (config.classes, config.centre_probs(), set.features);
    let mut confusion = Confusion::new(k);
    let pred: Vec<u8> = (0..set.len())
        .map(|i| best_class(set.data[i * nf + c0..][..k].iter().map(|v| v.to_f32())).0 as u8)
        .collect();
    confusion.add(&set.labels, &pred)?;
    Ok(confusion)
}

/// One class's counts over frames at a list of candidate offsets of that class's score: what
/// [`calibrate_offset`] chooses from. A larger offset makes the refiner give the class to
/// more of its candidate pixels: recall up, precision down; pixels outside the candidate band
/// keep the upsampling's label whatever the offset.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetSweep {
    /// The class.
    pub class: usize,
    /// The offsets tried, ascending.
    pub offsets: Vec<f32>,
    /// Per offset: pixels of the class labelled it.
    pub true_positive: Vec<u64>,
    /// Per offset: pixels of the class labelled otherwise.
    pub false_negative: Vec<u64>,
    /// Per offset: pixels of other classes labelled it.
    pub false_positive: Vec<u64>,
}

impl OffsetSweep {
    /// An empty sweep of `class` over `offsets` (sorted here).
    pub fn new(class: usize, mut offsets: Vec<f32>) -> Self {
        offsets.sort_by(f32::total_cmp);
        let n = offsets.len();
        Self {
            class,
            offsets,
            true_positive: vec![0; n],
            false_negative: vec![0; n],
            false_positive: vec![0; n],
        }
    }

    /// Adds one frame: its true labels, the upsampled labels (before refinement), and the
    /// refiner's candidate pixels with their scores (`classes` each, as [`Refiner::scores`]
    /// gives them with this class's offset at 0).
    pub fn add(
        &mut self,
        truth: &[u8],
        upsampled: &[u8],
        candidates: &[u32],
        scores: &[f32],
    ) -> Result<(), SegError> {
        let k = scores.len().checked_div(candidates.len()).unwrap_or(0);
        if truth.len() != upsampled.len()
            || scores.len() != k * candidates.len()
            || (k > 0 && self.class >= k)
            || candidates.iter().any(|&i| i as usize >= truth.len())
        {
            return Err(SegError::BadInput(format!(
                "offset sweep: {} true labels, {} upsampled labels, {} candidates with {} \
                 scores, class {}",
                truth.len(),
                upsampled.len(),
                candidates.len(),
                scores.len(),
                self.class
            )));
        }
        let c = self.class as u8;
        let mut is_candidate = vec![false; truth.len()];
        for &i in candidates {
            is_candidate[i as usize] = true;
        }
        // Outside the band: the upsampling's label at every offset.
        let (mut tp, mut fneg, mut fp) = (0u64, 0u64, 0u64);
        for ((&t, &u), &cand) in truth.iter().zip(upsampled).zip(&is_candidate) {
            if cand {
                continue;
            }
            match (t == c, u == c) {
                (true, true) => tp += 1,
                (true, false) => fneg += 1,
                (false, true) => fp += 1,
                _ => {}
            }
        }
        for j in 0..self.offsets.len() {
            self.true_positive[j] += tp;
            self.false_negative[j] += fneg;
            self.false_positive[j] += fp;
        }
        // In the band: the class wins where its score plus the offset beats the other
        // classes' scores as [`Refiner::refine`] takes the best (the first of equal scores):
        // above those of lower classes, at least those of higher ones.
        let best_of = |s: &[f32]| s.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        for (&i, s) in candidates.iter().zip(scores.chunks_exact(k.max(1))) {
            let below = best_of(&s[..self.class]) - s[self.class];
            let above = best_of(&s[self.class + 1..]) - s[self.class];
            let truly = truth[i as usize] == c;
            for (j, &offset) in self.offsets.iter().enumerate() {
                match (truly, offset > below && offset >= above) {
                    (true, true) => self.true_positive[j] += 1,
                    (true, false) => self.false_negative[j] += 1,
                    (false, true) => self.false_positive[j] += 1,
                    _ => {}
                }
            }
        }
        Ok(())
    }

    /// Recall, precision and IoU of the class at offset number `j` (`None` where undefined).
    pub fn metrics(&self, j: usize) -> (Option<f64>, Option<f64>, Option<f64>) {
        let (tp, fneg, fp) = (
            self.true_positive[j] as f64,
            self.false_negative[j] as f64,
            self.false_positive[j] as f64,
        );
        let ratio = |a: f64, b: f64| (b > 0.0).then(|| a / b);
        (
            ratio(tp, tp + fneg),
            ratio(tp, tp + fp),
            ratio(tp, tp + fneg + fp),
        )
    }
}

/// The smallest offset of `sweep` at which the class's recall reaches `min_recall`, with its
/// index; `None` if none does.
pub fn calibrate_offset(sweep: &OffsetSweep, min_recall: f64) -> Option<(usize, f32)> {
    (0..sweep.offsets.len())
        .find(|&j| sweep.metrics(j).0.is_some_and(|r| r >= min_recall))
        .map(|j| (j, sweep.offsets[j]))
}

/// Sweeps `offsets` of `class`'s score of `segmenter`'s refiner (its other classes' offsets
/// kept) over labelled frames: the network and upsampling run once per frame, the band is
/// scored once with this class's offset at 0, and [`OffsetSweep::add`] counts each offset.
pub fn sweep_offsets(
    segmenter: &crate::Segmenter,
    class: usize,
    offsets: Vec<f32>,
    frames: &[PathBuf],
    progress: &indicatif::ProgressBar,
) -> Result<OffsetSweep, SegError> {
    let refiner = segmenter
        .refiner()
        .ok_or_else(|| SegError::BadInput("an offset sweep needs a refiner".into()))?;
    let mut zeroed = refiner.offsets.clone();
    if class >= zeroed.len() {
        return Err(SegError::BadInput(format!(
            "class {class}: the refiner has {} classes",
            zeroed.len()
        )));
    }
    zeroed[class] = 0.0;
    let zeroed = refiner.clone().with_class_offsets(zeroed)?;
    let mut sweep = OffsetSweep::new(class, offsets);
    for dir in frames {
        let (img, depth) = read_labelled_rgbd(dir)?;
        let (upsampled, probs) = segmenter.upsampled_probs(&img.rgb, &depth)?;
        let view = FrameView {
            width: img.rgb.width,
            height: img.rgb.height,
            rgb: &img.rgb.data,
            depth: &depth,
            probs: &probs,
        };
        let (candidates, scores) = zeroed.scores(&view, &upsampled)?;
        sweep.add(&img.labels, &upsampled, &candidates, &scores)?;
        progress.inc(1);
    }
    Ok(sweep)
}

/// Writes a copy of the refiner file `bytes` (`what` names it in errors) with `offsets` as
/// its class offsets (weights and other metadata unchanged), through a temporary file.
/// `report` (the calibration that chose `class`'s offset) joins the file's calibration
/// reports under `class`, replacing an earlier one for that class and keeping the others'.
pub fn save_with_offsets(
    bytes: &[u8],
    what: &str,
    offsets: &[f32],
    class: &str,
    report: serde_json::Value,
    path: &Path,
) -> Result<(), SegError> {
    // Checks the file and the offsets together.
    Refiner::from_bytes(bytes, what)?.with_class_offsets(offsets.to_vec())?;
    let mut metadata = crate::weights::metadata(bytes, what)?;
    let mut reports = metadata
        .get(RefinerConfig::CALIBRATION_KEY)
        .map(|old| calibration_reports(old))
        .unwrap_or_default();
    reports.insert(class.to_string(), report);
    metadata.insert(
        RefinerConfig::OFFSETS_KEY.to_string(),
        serde_json::to_string(offsets).map_err(|e| SegError::Internal(e.to_string()))?,
    );
    metadata.insert(
        RefinerConfig::CALIBRATION_KEY.to_string(),
        serde_json::to_string(&reports).map_err(|e| SegError::Internal(e.to_string()))?,
    );
    let tensors = crate::weights::parse_tensors(bytes, what)?;
    let out = crate::weights::serialize_tensors(&tensors, &metadata, DType::F16)?;
    crate::image::write_atomically(path, &out)
}

/// The calibration reports of a file's metadata by class: an object of reports, or (as the
/// first calibrated files wrote) one report naming its `class`; anything else holds none.
fn calibration_reports(text: &str) -> serde_json::Map<String, serde_json::Value> {
    match serde_json::from_str::<serde_json::Value>(text) {
        Ok(serde_json::Value::Object(map)) => match map.get("class") {
            Some(serde_json::Value::String(class)) => {
                let class = class.clone();
                std::iter::once((class, serde_json::Value::Object(map))).collect()
            }
            _ => map,
        },
        _ => serde_json::Map::new(),
    }
}

/// Writes a trained refiner (`f16`) with its config, network fingerprint and `report`.
pub fn save(trained: &Trained, path: &Path, report: &str) -> Result<(), SegError> {
    let mut tensors = HashMap::new();
    for (name, var) in trained
        .vars
        .data()
        .lock()
        .map_err(|e| SegError::Internal(e.to_string()))?
        .iter()
    {
        tensors.insert(name.clone(), var.as_tensor().clone());
    }
    let mut metadata = HashMap::new();
    metadata.insert(
        RefinerConfig::METADATA_KEY.to_string(),
        serde_json::to_string(&trained.refiner.config)
            .map_err(|e| SegError::Internal(e.to_string()))?,
    );
    metadata.insert(
        RefinerConfig::NETWORK_KEY.to_string(),
        trained.refiner.network.clone(),
    );
    metadata.insert(RefinerConfig::REPORT_KEY.to_string(), report.to_string());
    let bytes = crate::weights::serialize_tensors(&tensors, &metadata, DType::F16)?;
    crate::image::write_atomically(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: every pixel within `radius` of an edge pixel.
    fn candidates_by_brute_force(labels: &[u8], w: usize, h: usize, radius: usize) -> Vec<u32> {
        let edge = |x: usize, y: usize| {
            let l = labels[y * w + x];
            (x + 1 < w && labels[y * w + x + 1] != l) || (y + 1 < h && labels[(y + 1) * w + x] != l)
        };
        let r = radius as isize;
        (0..w * h)
            .filter(|&i| {
                let (x, y) = ((i % w) as isize, (i / w) as isize);
                (-r..=r).any(|dy| {
                    (-r..=r).any(|dx| {
                        let (xx, yy) = (x + dx, y + dy);
                        xx >= 0
                            && yy >= 0
                            && xx < w as isize
                            && yy < h as isize
                            && edge(xx as usize, yy as usize)
                    })
                })
            })
            .map(|i| i as u32)
            .collect()
    }

    #[test]
    fn candidates_are_the_pixels_near_a_label_change() {
        let mut rng = StdRng::seed_from_u64(3);
        for (w, h, radius) in [(17, 9, 2), (40, 23, 6), (5, 31, 0), (1, 1, 3), (64, 2, 4)] {
            // Blobs: a few rectangles of other classes on class 0, plus lone pixels.
            let mut labels = vec![0u8; w * h];
            for _ in 0..3 {
                let (x0, y0) = (rng.random_range(0..w), rng.random_range(0..h));
                let (x1, y1) = (
                    (x0 + rng.random_range(1..8)).min(w),
                    (y0 + rng.random_range(1..8)).min(h),
                );
                let c = rng.random_range(1..4);
                for y in y0..y1 {
                    labels[y * w + x0..y * w + x1].fill(c);
                }
            }
            labels[rng.random_range(0..w * h)] = 5;
            assert_eq!(
                candidates(&labels, w, h, radius),
                candidates_by_brute_force(&labels, w, h, radius),
                "{w}×{h}, radius {radius}"
            );
        }
        assert!(
            candidates(&[2u8; 48], 8, 6, 3).is_empty(),
            "one class, no boundary"
        );
    }

    /// A 3-class refiner small enough for hand-made frames: step 2, radius 3.
    fn small_config() -> RefinerConfig {
        RefinerConfig {
            classes: 3,
            hidden: [8, 4],
            step: 2,
            radius: 3,
            probs_side: 3,
        }
    }

    fn untrained(config: RefinerConfig) -> (Refiner, VarMap) {
        let vars = VarMap::new();
        let vb = VarBuilder::from_varmap(&vars, DType::F32, &Device::Cpu);
        (Refiner::build(config, "test".into(), &vb).unwrap(), vars)
    }

    /// A frame's buffers: colour, depth, upsampled probabilities and labels.
    struct Buffers {
        w: usize,
        h: usize,
        rgb: Vec<u8>,
        depth: Vec<f32>,
        probs: Vec<u8>,
        labels: Vec<u8>,
    }

    impl Buffers {
        fn view(&self) -> FrameView<'_> {
            FrameView {
                width: self.w,
                height: self.h,
                rgb: &self.rgb,
                depth: &self.depth,
                probs: &self.probs,
            }
        }
    }

    /// A frame whose left half is class 1 and right half class 2 (colour follows the class),
    /// with upsampled probabilities that put the edge `shift` pixels too far right.
    fn split_frame(w: usize, h: usize, shift: usize) -> Buffers {
        let k = 3;
        let edge = w / 2;
        let rgb: Vec<u8> = (0..w * h)
            .flat_map(|i| {
                if i % w < edge {
                    [200, 40, 40]
                } else {
                    [40, 40, 200]
                }
            })
            .collect();
        let depth = vec![1.5f32; w * h];
        let mut probs = vec![0u8; w * h * k];
        let mut labels = vec![0u8; w * h];
        for i in 0..w * h {
            let c = if i % w < edge + shift { 1 } else { 2 };
            probs[i * k + c] = 204;
            probs[i * k] = 51;
            labels[i] = c as u8;
        }
        Buffers {
            w,
            h,
            rgb,
            depth,
            probs,
            labels,
        }
    }

    #[test]
    fn an_untrained_refiner_keeps_the_upsampled_labels() {
        let config = small_config();
        let (refiner, _) = untrained(config);
        let h = 10;
        let frame = split_frame(48, h, 2);
        let (view, upsampled) = (frame.view(), &frame.labels);
        let mut labels = upsampled.clone();
        let looked_at = refiner.refine(&view, &mut labels).unwrap();
        assert_eq!(looked_at, (2 * 3 + 1) * h, "a 7-pixel band on every row");
        assert_eq!(&labels, upsampled);
        let mut short = upsampled[1..].to_vec();
        assert!(refiner.refine(&view, &mut short).is_err());
        // Boundaries everywhere (a checkerboard of labels): the band is narrowed to at most a
        // fifth of the frame, here down to nothing.
        let mut checker: Vec<u8> = (0..48 * h)
            .map(|i| ((i % 48 + i / 48) % 2) as u8 + 1)
            .collect();
        assert_eq!(refiner.refine(&view, &mut checker).unwrap(), 0);
        // Vertical stripes 8 pixels wide: radius 3 covers 7/8 of the frame, radius 1 3/8,
        // radius 0 (the boundary pixels alone: x = 7, 15, …, 39) 1/8, which is refined.
        let mut stripes: Vec<u8> = (0..48 * h).map(|i| ((i % 48) / 8 % 2) as u8 + 1).collect();
        assert_eq!(refiner.refine(&view, &mut stripes).unwrap(), 5 * h);
    }

    /// Trained on frames whose upsampled edge is 2 pixels off, the refiner moves it onto the
    /// colour edge of a frame it did not see; saved and loaded, it does the same.
    #[test]
    fn training_learns_to_move_the_edge_onto_the_colour_edge() {
        let config = RefinerConfig {
            classes: 3,
            hidden: [16, 8],
            step: 1,
            radius: 3,
            probs_side: 3,
        };
        let (w, h) = (24, 12);
        let mut set = SampleSet {
            features: config.features(),
            data: Vec::new(),
            labels: Vec::new(),
            frames: 0,
        };
        let mut row = vec![0f32; config.features()];
        for shift in [1, 2, 3] {
            let frame = split_frame(w, h, shift);
            let (view, upsampled) = (frame.view(), &frame.labels);
            for i in candidates(upsampled, w, h, config.radius) {
                features(&config, &view, upsampled, i as usize, &mut row);
                set.data.extend(row.iter().map(|&v| half::f16::from_f32(v)));
                set.labels
                    .push(if (i as usize) % w < w / 2 { 1 } else { 2 });
            }
            set.frames += 1;
        }
        let options = RefineTrainOptions {
            epochs: 60,
            batch: 64,
            lr: 1e-2,
            ..RefineTrainOptions::default()
        };
        let before = baseline(&config, &set).unwrap().report().global_accuracy;
        let trained = train(config, "net", &set, &set, &options, |_, _, _| {}).unwrap();
        let after = evaluate(&trained.refiner, &set)
            .unwrap()
            .report()
            .global_accuracy;
        assert!(
            before < 0.8 && after > 0.99,
            "before {before}, after {after}"
        );

        let dir = std::env::temp_dir().join(format!("evade-refine-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.safetensors");
        save(&trained, &path, "{}").unwrap();
        let loaded = Refiner::load(&path).unwrap();
        assert_eq!(loaded.config(), &config);
        assert_eq!(loaded.network(), "net");
        let frame = split_frame(w, h, 2);
        let mut labels = frame.labels.clone();
        loaded.refine(&frame.view(), &mut labels).unwrap();
        let truth: Vec<u8> = (0..w * h)
            .map(|i| if i % w < w / 2 { 1 } else { 2 })
            .collect();
        assert_eq!(labels, truth);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn bad_refiner_files_are_refused() {
        assert!(Refiner::from_bytes(b"", "empty").is_err());
        assert!(Refiner::from_bytes(&[0x5a; 64], "noise").is_err());
        let (_, vars) = untrained(RefinerConfig::shipped(8));
        let trained = Trained {
            refiner: untrained(RefinerConfig::shipped(8)).0,
            vars,
            epochs: vec![],
            validation: Confusion::new(8),
        };
        let dir = std::env::temp_dir().join(format!("evade-refine-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.safetensors");
        save(&trained, &path, "{}").unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert!(Refiner::from_bytes(&bytes, "whole").is_ok());
        let err = Refiner::from_bytes(&bytes[..bytes.len() - 10], "truncated").unwrap_err();
        assert!(err.to_string().contains("truncated"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// The per-pixel kernel computes what candle's layers compute (training's forward).
    #[test]
    fn the_inference_kernel_matches_the_training_forward() {
        let config = RefinerConfig::shipped(8);
        let vars = VarMap::new();
        let vb = VarBuilder::from_varmap(&vars, DType::F32, &Device::Cpu);
        let refiner = Refiner::build(config, "t".into(), &vb)
            .unwrap()
            .with_class_offsets(vec![0.0, 0.0, 0.0, 1.5, -0.5, 0.0, 0.0, 0.25])
            .unwrap();
        // Give the zero-initialised last layer weights, so every layer matters.
        for (name, var) in vars.data().lock().unwrap().iter() {
            if name.starts_with("l3") {
                let t = Tensor::randn(0f32, 0.5, var.shape(), &Device::Cpu).unwrap();
                var.set(&t).unwrap();
            }
        }
        let mut rng = StdRng::seed_from_u64(9);
        let nf = config.features();
        let rows: Vec<f32> = (0..50 * nf)
            .map(|i| {
                // Steps of 1/255 in [0, 1] (what probabilities are), a third exactly zero.
                let v: f32 = rng.random_range(0.0..1.0);
                if i % 3 == 0 {
                    0.0
                } else {
                    (v * 255.0).round() / 255.0
                }
            })
            .collect();
        let xs = Tensor::from_slice(&rows, (50, nf), &Device::Cpu).unwrap();
        let expected: Vec<Vec<f32>> = refiner.logits(&xs).unwrap().to_vec2().unwrap();
        let kernel = Kernel::of(&refiner).unwrap();
        let mut scratch = kernel.scratch();
        let mut padded = rows.clone();
        padded.resize(52 * nf, 0.0);
        let width = kernel.layers[2].outputs;
        for (group, want) in padded.chunks(ROWS * nf).zip(expected.chunks(ROWS)) {
            let got = kernel.logits(group, &mut scratch);
            for (got, want) in got.chunks(width).zip(want) {
                for (g, w) in got.iter().zip(want) {
                    assert!((g - w).abs() < 1e-4 * (1.0 + w.abs()), "{g} vs {w}");
                }
            }
        }
    }

    /// The sweep's counts equal those of refining with each offset and comparing labels.
    #[test]
    fn an_offset_sweep_counts_what_refining_with_each_offset_gives() {
        let config = small_config();
        let (refiner, vars) = untrained(config);
        let mut rng = StdRng::seed_from_u64(4);
        for var in vars.data().lock().unwrap().values() {
            let t = Tensor::randn(0f32, 0.3, var.shape(), &Device::Cpu).unwrap();
            var.set(&t).unwrap();
        }
        let frame = split_frame(40, 8, 2);
        let truth: Vec<u8> = (0..40 * 8)
            .map(|i| match i % 40 {
                x if x < 18 => 1,
                x if x < 21 => rng.random_range(0..3),
                _ => 2,
            })
            .collect();
        let class = 1;
        let offsets = vec![0.0, 0.5, 1.0, 3.0];
        let mut sweep = OffsetSweep::new(class, offsets.clone());
        let (cand, scores) = refiner.scores(&frame.view(), &frame.labels).unwrap();
        assert!(!cand.is_empty());
        sweep.add(&truth, &frame.labels, &cand, &scores).unwrap();
        for (j, &t) in offsets.iter().enumerate() {
            let mut o = vec![0.0; 3];
            o[class] = t;
            let shifted = refiner.clone().with_class_offsets(o).unwrap();
            let mut labels = frame.labels.clone();
            shifted.refine(&frame.view(), &mut labels).unwrap();
            let c = class as u8;
            let count = |f: &dyn Fn(u8, u8) -> bool| {
                truth
                    .iter()
                    .zip(&labels)
                    .filter(|&(&t, &p)| f(t, p))
                    .count() as u64
            };
            assert_eq!(sweep.true_positive[j], count(&|t, p| t == c && p == c));
            assert_eq!(sweep.false_negative[j], count(&|t, p| t == c && p != c));
            assert_eq!(sweep.false_positive[j], count(&|t, p| t != c && p == c));
        }
        // Recall never falls as the offset grows; the smallest offset reaching a recall is
        // the first one listed that does.
        let recalls: Vec<f64> = (0..offsets.len())
            .map(|j| sweep.metrics(j).0.unwrap())
            .collect();
        assert!(recalls.windows(2).all(|w| w[0] <= w[1]), "{recalls:?}");
        let (j, t) = calibrate_offset(&sweep, recalls[2]).unwrap();
        assert!(j <= 2 && recalls[j] >= recalls[2] && t == offsets[j]);
        assert!(calibrate_offset(&sweep, 1.0 + 1e-9).is_none());
        assert!(
            sweep
                .add(&truth[1..], &frame.labels, &cand, &scores)
                .is_err()
        );
    }

    /// Offsets written into a refiner file load back; wrong ones are refused.
    #[test]
    fn class_offsets_survive_a_save_and_bad_ones_are_refused() {
        let (refiner, vars) = untrained(RefinerConfig::shipped(8));
        let trained = Trained {
            refiner,
            vars,
            epochs: vec![],
            validation: Confusion::new(8),
        };
        let dir = std::env::temp_dir().join(format!("evade-refine-off-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (plain, shifted) = (dir.join("r.safetensors"), dir.join("r2.safetensors"));
        save(&trained, &plain, "{}").unwrap();
        let bytes = std::fs::read(&plain).unwrap();
        assert_eq!(
            Refiner::from_bytes(&bytes, "plain")
                .unwrap()
                .class_offsets(),
            &[0.0; 8]
        );
        let offsets = [0.0, 0.0, 0.0, 1.6, 0.0, 0.0, 0.0, 0.0];
        let report = |offset: f64| serde_json::json!({"offset": offset});
        save_with_offsets(&bytes, "plain", &offsets, "base", report(1.6), &shifted).unwrap();
        let loaded = Refiner::load(&shifted).unwrap();
        assert_eq!(loaded.class_offsets(), &offsets);
        assert_eq!(loaded.network(), "test");
        for bad in [&[1.0; 3][..], &[f32::NAN; 8]] {
            let err = save_with_offsets(&bytes, "plain", bad, "base", report(1.0), &shifted);
            assert!(err.is_err(), "{bad:?}");
        }
        assert_eq!(Refiner::load(&shifted).unwrap().class_offsets(), &offsets);

        // A second class's calibration keeps the first one's report; a class calibrated
        // again replaces its own.
        let twice = dir.join("r3.safetensors");
        let shifted_bytes = std::fs::read(&shifted).unwrap();
        let both = [0.0, 0.0, 0.9, 1.6, 0.0, 0.0, 0.0, 0.0];
        save_with_offsets(
            &shifted_bytes,
            "shifted",
            &both,
            "obj2",
            report(0.9),
            &twice,
        )
        .unwrap();
        let reports = |path: &Path| {
            let bytes = std::fs::read(path).unwrap();
            let meta = crate::weights::metadata(&bytes, "reports").unwrap();
            calibration_reports(&meta[RefinerConfig::CALIBRATION_KEY])
        };
        let got = reports(&twice);
        assert_eq!(got.len(), 2, "{got:?}");
        assert_eq!(got["base"], report(1.6));
        assert_eq!(got["obj2"], report(0.9));
        assert_eq!(Refiner::load(&twice).unwrap().class_offsets(), &both);
        let again = std::fs::read(&twice).unwrap();
        save_with_offsets(&again, "twice", &both, "base", report(1.5), &shifted).unwrap();
        let got = reports(&shifted);
        assert_eq!((got.len(), &got["base"]), (2, &report(1.5)));
        // The first calibrated files' single report is read as that class's.
        let single = calibration_reports(r#"{"class":"base","offset":1.6}"#);
        assert_eq!(single.keys().collect::<Vec<_>>(), ["base"]);
        assert!(calibration_reports("not json").is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn fingerprints_tell_files_apart() {
        assert_eq!(fingerprint(b"abc"), fingerprint(b"abc"));
        assert_ne!(fingerprint(b"abc"), fingerprint(b"abd"));
        assert!(fingerprint(b"").starts_with("fnv1a64:"));
    }
}
