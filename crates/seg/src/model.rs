//! DeepLab v3+ (Chen et al., 2018, "Encoder-Decoder with Atrous Separable Convolution for
//! Semantic Image Segmentation") on a ResNet-18 encoder (He et al., 2016, "Deep Residual
//! Learning for Image Recognition"), read top to bottom: configuration, building blocks,
//! encoder, ASPP, decoder, the optional stride-2 refinement, the whole network.
//!
//! Every layer is a function taking a [`VarBuilder`] whose path is the weight key, e.g.
//! `encoder.layer2.0.conv1.conv.weight`. There is no I/O here: the caller hands in a
//! `VarBuilder` (a `VarMap` for training, a safetensors buffer for inference).
//!
//! Differences from the papers, all deliberate:
//! - **Width multiplier.** Every channel count of ResNet-18 (64-128-256-512), ASPP (256) and
//!   the decoder (256) is multiplied by [`ModelConfig::width`]; the low-level projection keeps
//!   the paper's 48 channels scaled by the same factor (rounded up to a multiple of 4).
//! - **Max pool 2×2/2** in the stem instead of 3×3/2: candle's max-pool backward needs
//!   kernel = stride. The receptive field loses two pixels; nothing else changes.
//! - **Atrous rates** default to (2, 4, 6) instead of (6, 12, 18): the paper's rates are for
//!   a 33×33 feature map (513² crops at output stride 16); ours is 16×28 (a 448×256 input), and
//!   rates of 12 and 18 would sample mostly padding. The rates are scaled by the same ratio.
//! - **BatchNorm** is trained with batch statistics (and running averages kept for
//!   inference); at export it is folded into the preceding convolution, so a shipped model is
//!   convolutions with bias only. [`conv_bn`] builds either form, chosen by whether the
//!   weights hold `…conv.bias` (folded) or `…bn.*` (unfolded).
//! - **Output stride 2**, optionally ([`ModelConfig::output_stride`]): a [`Refine`] stage
//!   after the decoder, the same idea one octave finer (the stem's features as the skip).
//! - **Bilinear resize** is two matrix products (`R_h · X · R_wᵀ`, half-pixel centres as
//!   `align_corners = false`), which candle can differentiate; its own bilinear op cannot be.

use candle_core::{DType, Device, Module, ModuleT, Result, Tensor};
use candle_nn::{BatchNorm, BatchNormConfig, VarBuilder};

use crate::conv::{ConvGeometry, conv2d};
use serde::{Deserialize, Serialize};

/// Shape of the network: what must be known to build it before loading its weights.
/// Stored as JSON in the safetensors metadata under the key [`ModelConfig::METADATA_KEY`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Number of output classes (label ids `0..classes`).
    pub classes: usize,
    /// Channel multiplier applied to ResNet-18, ASPP and decoder widths (1.0 = the paper).
    pub width: f64,
    /// Internal input width in pixels (frames are resized to this before the network).
    pub input_width: usize,
    /// Internal input height in pixels.
    pub input_height: usize,
    /// Dilation rates of the three atrous 3×3 ASPP branches.
    pub atrous_rates: [usize; 3],
    /// A fourth input channel: the depth registered to the colour image. The simulated
    /// robot's light-grey links in front of the light-grey wall differ in depth, not colour.
    #[serde(default)]
    pub depth: bool,
    /// Output stride of the class scores: 4 (DeepLab v3+'s decoder) or 2, where a refinement
    /// stage fuses the stem's stride-2 features with the decoder's (see [`Refine`]). The robot
    /// base and the links are only a few stride-4 cells across.
    #[serde(default = "ModelConfig::default_output_stride")]
    pub output_stride: usize,
}

impl ModelConfig {
    /// Metadata key under which the JSON of this config is stored in a safetensors file.
    pub const METADATA_KEY: &'static str = "evade_seg_config";

    /// The configuration of the shipped weights: 8 classes, width 0.25, 448×256 RGB-D input,
    /// output stride 4.
    pub fn shipped() -> Self {
        Self {
            classes: 8,
            width: 0.25,
            input_width: 448,
            input_height: 256,
            atrous_rates: [2, 4, 6],
            depth: true,
            output_stride: 4,
        }
    }

    /// DeepLab v3+'s own output stride (what configurations written before
    /// [`ModelConfig::output_stride`] existed mean).
    pub fn default_output_stride() -> usize {
        4
    }

    /// Checks what [`DeepLabV3Plus::new`] cannot build.
    pub fn validate(&self) -> std::result::Result<(), String> {
        if !matches!(self.output_stride, 2 | 4) {
            return Err(format!(
                "output stride {} is not supported (2 or 4)",
                self.output_stride
            ));
        }
        if self.classes == 0 || self.classes > 256 {
            return Err(format!("{} classes (1 to 256 supported)", self.classes));
        }
        Ok(())
    }

    /// Input channels: RGB, and depth when [`ModelConfig::depth`].
    pub fn input_channels(&self) -> usize {
        3 + usize::from(self.depth)
    }

    /// A channel count of the full-width network scaled by the width multiplier
    /// (rounded to a multiple of 4, at least 4).
    pub fn channels(&self, full: usize) -> usize {
        let scaled = (full as f64 * self.width / 4.0).round() as usize * 4;
        scaled.max(4)
    }
}

/// Per-channel mean and standard deviation used to normalise 0..1 RGB input (ImageNet's).
pub(crate) const RGB_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
pub(crate) const RGB_STD: [f32; 3] = [0.229, 0.224, 0.225];
/// Depth (metres) is normalised as `(d − DEPTH_MEAN) / DEPTH_STD`, a missing reading as 0
/// (the mean): about the range of a table-top cell seen from 1–2 m.
pub const DEPTH_MEAN: f32 = 1.6;
/// See [`DEPTH_MEAN`].
pub const DEPTH_STD: f32 = 0.5;
/// BatchNorm's ε.
pub(crate) const BN_EPS: f64 = 1e-5;
/// BatchNorm's running-average momentum: a training step moves the running statistics this
/// share of the way to the batch's.
pub(crate) const BN_MOMENTUM: f64 = 0.1;

/// One depth reading (metres) as the network reads it: `(d − DEPTH_MEAN) / DEPTH_STD`, a
/// missing one (`≤ 0`, non-finite) 0.
pub(crate) fn normalise_depth(d: f32) -> f32 {
    if d > 0.0 && d.is_finite() {
        (d - DEPTH_MEAN) / DEPTH_STD
    } else {
        0.0
    }
}

// ---------------------------------------------------------------------------------------------
// Building blocks
// ---------------------------------------------------------------------------------------------

/// A convolution followed by BatchNorm, or (after folding) a convolution with bias.
#[derive(Debug, Clone)]
pub struct ConvBn {
    conv: Conv,
    bn: Option<BatchNorm>,
}

/// A convolution's weights and geometry (computed by [`crate::conv::conv2d`]).
#[derive(Debug, Clone)]
pub struct Conv {
    weight: Tensor,
    bias: Option<Tensor>,
    geometry: ConvGeometry,
}

impl Module for Conv {
    fn forward(&self, xs: &Tensor) -> Result<Tensor> {
        conv2d(xs, &self.weight, self.bias.as_ref(), self.geometry)
    }
}

/// `k×k` convolution weights `vb.weight` (Kaiming-normal initialised) and, if `bias`,
/// `vb.bias` (zero initialised).
pub fn conv(
    c_in: usize,
    c_out: usize,
    geometry: ConvGeometry,
    bias: bool,
    vb: VarBuilder,
) -> Result<Conv> {
    conv_init(
        c_in,
        c_out,
        geometry,
        bias,
        candle_nn::init::DEFAULT_KAIMING_NORMAL,
        vb,
    )
}

/// As [`conv`], with the weights initialised by `init`.
fn conv_init(
    c_in: usize,
    c_out: usize,
    geometry: ConvGeometry,
    bias: bool,
    init: candle_nn::Init,
    vb: VarBuilder,
) -> Result<Conv> {
    let k = geometry.k;
    let weight = vb.get_with_hints((c_out, c_in, k, k), "weight", init)?;
    let bias = if bias {
        Some(vb.get_with_hints(c_out, "bias", candle_nn::Init::Const(0.))?)
    } else {
        None
    };
    Ok(Conv {
        weight,
        bias,
        geometry,
    })
}

impl ConvBn {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Result<Tensor> {
        let ys = self.conv.forward(xs)?;
        match &self.bn {
            Some(bn) => bn.forward_t(&ys, train),
            None => Ok(ys),
        }
    }
}

/// `k×k` convolution (`stride`, `dilation`, "same" padding) + BatchNorm under `vb`
/// (`vb.conv.weight`, `vb.bn.{weight,bias,running_mean,running_var}`), or a folded
/// convolution with bias (`vb.conv.{weight,bias}`) when the weights hold one.
pub fn conv_bn(
    c_in: usize,
    c_out: usize,
    k: usize,
    stride: usize,
    dilation: usize,
    vb: VarBuilder,
) -> Result<ConvBn> {
    let geometry = ConvGeometry {
        k,
        stride,
        padding: dilation * (k - 1) / 2,
        dilation,
    };
    if vb.contains_tensor("conv.bias") {
        let conv = conv(c_in, c_out, geometry, true, vb.pp("conv"))?;
        Ok(ConvBn { conv, bn: None })
    } else {
        let conv = conv(c_in, c_out, geometry, false, vb.pp("conv"))?;
        let bn_cfg = BatchNormConfig {
            eps: BN_EPS,
            remove_mean: true,
            affine: true,
            momentum: BN_MOMENTUM,
        };
        let bn = candle_nn::batch_norm(c_out, bn_cfg, vb.pp("bn"))?;
        Ok(ConvBn { conv, bn: Some(bn) })
    }
}

/// Bilinear resize of `xs` (`B×C×H×W`) to `height×width`, as two matrix products.
pub fn resize_bilinear(xs: &Tensor, height: usize, width: usize) -> Result<Tensor> {
    let (_, _, h, w) = xs.dims4()?;
    if (h, w) == (height, width) {
        return Ok(xs.clone());
    }
    let dev = xs.device();
    let r_w = Tensor::from_vec(interpolation_matrix(width, w), (width, w), dev)?
        .to_dtype(xs.dtype())?
        .t()?;
    let r_h = Tensor::from_vec(interpolation_matrix(height, h), (height, h), dev)?
        .to_dtype(xs.dtype())?;
    let xs = xs.broadcast_matmul(&r_w.contiguous()?)?;
    r_h.broadcast_matmul(&xs)
}

/// Row-major `n_out × n_in` matrix of 1-D linear interpolation weights (half-pixel centres,
/// edge-clamped), the `align_corners = false` convention.
pub fn interpolation_matrix(n_out: usize, n_in: usize) -> Vec<f32> {
    let mut m = vec![0f32; n_out * n_in];
    let scale = n_in as f64 / n_out as f64;
    for o in 0..n_out {
        let (i0, i1, t) = interpolation_taps(o, scale, n_in);
        m[o * n_in + i0] += (1.0 - t) as f32;
        m[o * n_in + i1] += t as f32;
    }
    m
}

/// The two source indices and the weight of the second for output index `o` when resampling
/// by `scale = n_in / n_out` (half-pixel centres, clamped at the edges).
pub fn interpolation_taps(o: usize, scale: f64, n_in: usize) -> (usize, usize, f64) {
    let src = ((o as f64 + 0.5) * scale - 0.5).max(0.0);
    let i0 = (src.floor() as usize).min(n_in - 1);
    let i1 = (i0 + 1).min(n_in - 1);
    (i0, i1, src - i0 as f64)
}

// ---------------------------------------------------------------------------------------------
// Encoder: ResNet-18, output stride 16 (stage 4 dilated instead of strided)
// ---------------------------------------------------------------------------------------------

/// ResNet basic block: two 3×3 conv-bn, identity or 1×1 projection shortcut.
#[derive(Debug, Clone)]
pub struct BasicBlock {
    conv1: ConvBn,
    conv2: ConvBn,
    downsample: Option<ConvBn>,
}

impl BasicBlock {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Result<Tensor> {
        let ys = self.conv1.forward_t(xs, train)?.relu()?;
        let ys = self.conv2.forward_t(&ys, train)?;
        let shortcut = match &self.downsample {
            Some(d) => d.forward_t(xs, train)?,
            None => xs.clone(),
        };
        (ys + shortcut)?.relu()
    }
}

fn basic_block(
    c_in: usize,
    c_out: usize,
    stride: usize,
    dilation: usize,
    vb: VarBuilder,
) -> Result<BasicBlock> {
    let conv1 = conv_bn(c_in, c_out, 3, stride, dilation, vb.pp("conv1"))?;
    let conv2 = conv_bn(c_out, c_out, 3, 1, dilation, vb.pp("conv2"))?;
    let downsample = if stride != 1 || c_in != c_out {
        Some(conv_bn(c_in, c_out, 1, stride, 1, vb.pp("downsample"))?)
    } else {
        None
    };
    Ok(BasicBlock {
        conv1,
        conv2,
        downsample,
    })
}

/// A ResNet stage: two basic blocks, the first one changing width/stride.
fn stage(
    c_in: usize,
    c_out: usize,
    stride: usize,
    dilation: usize,
    vb: VarBuilder,
) -> Result<Vec<BasicBlock>> {
    Ok(vec![
        basic_block(c_in, c_out, stride, dilation, vb.pp("0"))?,
        basic_block(c_out, c_out, 1, dilation, vb.pp("1"))?,
    ])
}

/// ResNet-18 without its classification head. Returns the stem's features (output stride 2,
/// the refinement's skip), the stage-1 features (output stride 4, the decoder's low-level
/// skip) and the stage-4 features (output stride 16).
#[derive(Debug, Clone)]
pub struct Encoder {
    stem: ConvBn,
    layers: [Vec<BasicBlock>; 4],
}

impl Encoder {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Result<[Tensor; 3]> {
        let stem = self.stem.forward_t(xs, train)?.relu()?;
        let xs = stem.max_pool2d_with_stride(2, 2)?;
        let run = |blocks: &[BasicBlock], xs: Tensor| -> Result<Tensor> {
            blocks.iter().try_fold(xs, |xs, b| b.forward_t(&xs, train))
        };
        let low = run(&self.layers[0], xs)?;
        let xs = run(&self.layers[1], low.clone())?;
        let xs = run(&self.layers[2], xs)?;
        let high = run(&self.layers[3], xs)?;
        Ok([stem, low, high])
    }
}

fn encoder(cfg: &ModelConfig, vb: VarBuilder) -> Result<Encoder> {
    let c = [64, 128, 256, 512].map(|n| cfg.channels(n));
    let stem = conv_bn(cfg.input_channels(), c[0], 7, 2, 1, vb.pp("stem"))?;
    let layers = [
        stage(c[0], c[0], 1, 1, vb.pp("layer1"))?,
        stage(c[0], c[1], 2, 1, vb.pp("layer2"))?,
        stage(c[1], c[2], 2, 1, vb.pp("layer3"))?,
        // Output stride 16: the last stage keeps the resolution and dilates by 2 instead.
        stage(c[2], c[3], 1, 2, vb.pp("layer4"))?,
    ];
    Ok(Encoder { stem, layers })
}

// ---------------------------------------------------------------------------------------------
// ASPP: 1×1, three atrous 3×3, image pooling; concatenated and projected
// ---------------------------------------------------------------------------------------------

/// Atrous spatial pyramid pooling.
#[derive(Debug, Clone)]
pub struct Aspp {
    branches: Vec<ConvBn>,
    pool: ConvBn,
    project: ConvBn,
}

impl Aspp {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Result<Tensor> {
        let (_, _, h, w) = xs.dims4()?;
        let mut outs = Vec::with_capacity(self.branches.len() + 1);
        for b in &self.branches {
            outs.push(b.forward_t(xs, train)?.relu()?);
        }
        let pooled = xs.mean_keepdim(3)?.mean_keepdim(2)?;
        let pooled = self.pool.forward_t(&pooled, train)?.relu()?;
        let (b, c, _, _) = pooled.dims4()?;
        outs.push(pooled.broadcast_as((b, c, h, w))?.contiguous()?);
        let cat = Tensor::cat(&outs, 1)?;
        self.project.forward_t(&cat, train)?.relu()
    }
}

fn aspp(cfg: &ModelConfig, c_in: usize, vb: VarBuilder) -> Result<Aspp> {
    let c = cfg.channels(256);
    let mut branches = vec![conv_bn(c_in, c, 1, 1, 1, vb.pp("b0"))?];
    for (i, &rate) in cfg.atrous_rates.iter().enumerate() {
        branches.push(conv_bn(c_in, c, 3, 1, rate, vb.pp(format!("b{}", i + 1)))?);
    }
    let pool = conv_bn(c_in, c, 1, 1, 1, vb.pp("pool"))?;
    let project = conv_bn(5 * c, c, 1, 1, 1, vb.pp("project"))?;
    Ok(Aspp {
        branches,
        pool,
        project,
    })
}

// ---------------------------------------------------------------------------------------------
// Decoder: low-level skip, two 3×3 convs, classifier
// ---------------------------------------------------------------------------------------------

/// DeepLab v3+ decoder.
#[derive(Debug, Clone)]
pub struct Decoder {
    low: ConvBn,
    conv1: ConvBn,
    conv2: ConvBn,
    classifier: Conv,
}

impl Decoder {
    /// The last features (stride 4) and the class logits computed from them.
    fn forward_t(&self, low: &Tensor, high: &Tensor, train: bool) -> Result<(Tensor, Tensor)> {
        let (_, _, h, w) = low.dims4()?;
        let low = self.low.forward_t(low, train)?.relu()?;
        let high = resize_bilinear(high, h, w)?;
        let xs = Tensor::cat(&[high, low], 1)?;
        let xs = self.conv1.forward_t(&xs, train)?.relu()?;
        let xs = self.conv2.forward_t(&xs, train)?.relu()?;
        let logits = self.classifier.forward(&xs)?;
        Ok((xs, logits))
    }
}

fn decoder(cfg: &ModelConfig, c_low: usize, vb: VarBuilder) -> Result<Decoder> {
    let c_aspp = cfg.channels(256);
    let c_proj = cfg.channels(48);
    let c = cfg.channels(256);
    let low = conv_bn(c_low, c_proj, 1, 1, 1, vb.pp("low"))?;
    let conv1 = conv_bn(c_aspp + c_proj, c, 3, 1, 1, vb.pp("conv1"))?;
    let conv2 = conv_bn(c, c, 3, 1, 1, vb.pp("conv2"))?;
    let one = ConvGeometry {
        k: 1,
        stride: 1,
        padding: 0,
        dilation: 1,
    };
    let classifier = conv(c, cfg.classes, one, true, vb.pp("classifier"))?;
    Ok(Decoder {
        low,
        conv1,
        conv2,
        classifier,
    })
}

// ---------------------------------------------------------------------------------------------
// Refinement to output stride 2 (not in the paper)
// ---------------------------------------------------------------------------------------------

/// A second decoder step, one octave finer: the stem's stride-2 features (projected to a few
/// channels, like the decoder's low-level skip) meet the decoder's last features (reduced,
/// upsampled ×2); a 3×3 convolution and a classifier add a **correction** to the decoder's
/// logits upsampled ×2. The correction's classifier starts at zero, so a network given this
/// stage computes at first exactly what it did without it (bilinearly upsampled), and
/// fine-tuning only learns what the finer features add: where, inside a stride-4 cell, the
/// base ends and the link or the wall begins.
///
/// At width 0.25 and a 320×176 input it adds about 56 M multiply-adds to the network's ~590 M
/// (the stride-2 map has 24 channels in and 16 out).
#[derive(Debug, Clone)]
pub struct Refine {
    skip: ConvBn,
    reduce: ConvBn,
    conv: ConvBn,
    classifier: Conv,
}

impl Refine {
    fn forward_t(
        &self,
        stem: &Tensor,
        features: &Tensor,
        logits: &Tensor,
        train: bool,
    ) -> Result<Tensor> {
        let (_, _, h, w) = stem.dims4()?;
        let skip = self.skip.forward_t(stem, train)?.relu()?;
        let coarse = self.reduce.forward_t(features, train)?.relu()?;
        let coarse = resize_bilinear(&coarse, h, w)?;
        let xs = Tensor::cat(&[coarse, skip], 1)?;
        let xs = self.conv.forward_t(&xs, train)?.relu()?;
        resize_bilinear(logits, h, w)? + self.classifier.forward(&xs)?
    }
}

fn refine(cfg: &ModelConfig, c_stem: usize, vb: VarBuilder) -> Result<Refine> {
    let c_skip = cfg.channels(32);
    let c = cfg.channels(64);
    let skip = conv_bn(c_stem, c_skip, 1, 1, 1, vb.pp("skip"))?;
    let reduce = conv_bn(cfg.channels(256), c, 1, 1, 1, vb.pp("reduce"))?;
    let conv = conv_bn(c + c_skip, c, 3, 1, 1, vb.pp("conv"))?;
    let one = ConvGeometry {
        k: 1,
        stride: 1,
        padding: 0,
        dilation: 1,
    };
    let zero = candle_nn::Init::Const(0.0);
    let classifier = conv_init(c, cfg.classes, one, true, zero, vb.pp("classifier"))?;
    Ok(Refine {
        skip,
        reduce,
        conv,
        classifier,
    })
}

// ---------------------------------------------------------------------------------------------
// The network
// ---------------------------------------------------------------------------------------------

/// DeepLab v3+ with a ResNet-18 encoder.
#[derive(Debug, Clone)]
pub struct DeepLabV3Plus {
    config: ModelConfig,
    encoder: Encoder,
    aspp: Aspp,
    decoder: Decoder,
    refine: Option<Refine>,
}

impl DeepLabV3Plus {
    /// Builds the network; weights are looked up (or created) under `vb`.
    pub fn new(config: &ModelConfig, vb: VarBuilder) -> Result<Self> {
        config.validate().map_err(candle_core::Error::msg)?;
        let encoder = encoder(config, vb.pp("encoder"))?;
        let aspp = aspp(config, config.channels(512), vb.pp("aspp"))?;
        let decoder = decoder(config, config.channels(64), vb.pp("decoder"))?;
        let refine = if config.output_stride == 2 {
            Some(refine(config, config.channels(64), vb.pp("refine"))?)
        } else {
            None
        };
        Ok(Self {
            config: config.clone(),
            encoder,
            aspp,
            decoder,
            refine,
        })
    }

    /// The configuration this network was built with.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Class logits at the output stride `s` ([`ModelConfig::output_stride`]:
    /// `B×classes×⌈H/s⌉×⌈W/s⌉`) of normalised input (`B×C×H×W`, see
    /// [`DeepLabV3Plus::normalise`]). `train` selects batch statistics.
    pub fn cell_logits(&self, xs: &Tensor, train: bool) -> Result<Tensor> {
        let [stem, low, high] = self.encoder.forward_t(xs, train)?;
        let high = self.aspp.forward_t(&high, train)?;
        let (features, logits) = self.decoder.forward_t(&low, &high, train)?;
        match &self.refine {
            Some(r) => r.forward_t(&stem, &features, &logits, train),
            None => Ok(logits),
        }
    }

    /// Class logits at the input resolution (`B×classes×H×W`): the cell logits upsampled
    /// bilinearly, as in the paper.
    pub fn forward_t(&self, xs: &Tensor, train: bool) -> Result<Tensor> {
        let (_, _, h, w) = xs.dims4()?;
        let logits = self.cell_logits(xs, train)?;
        resize_bilinear(&logits, h, w)
    }

    /// Converts interleaved 8-bit RGB images (`B×H×W×3` as `u8`) into normalised `f32` input
    /// (`B×3×H×W`).
    pub fn normalise(rgb: &Tensor) -> Result<Tensor> {
        let dev = rgb.device();
        let xs = rgb.to_dtype(DType::F32)?.permute((0, 3, 1, 2))?;
        let mean = Tensor::new(&RGB_MEAN, dev)?.reshape((1, 3, 1, 1))?;
        let std = Tensor::new(&RGB_STD, dev)?.reshape((1, 3, 1, 1))?;
        ((xs / 255.0)?.broadcast_sub(&mean)?).broadcast_div(&std)
    }

    /// RGB as [`DeepLabV3Plus::normalise`] plus, for a depth network, the depth channel
    /// (`depth`: `B·H·W` metres, row-major, `≤ 0` or non-finite = no reading) → `B×4×H×W`.
    pub fn normalise_rgbd(rgb: &Tensor, depth: &[f32]) -> Result<Tensor> {
        let (b, h, w, _) = rgb.dims4()?;
        let rgb = Self::normalise(rgb)?;
        let d: Vec<f32> = depth.iter().map(|&d| normalise_depth(d)).collect();
        let d = Tensor::from_vec(d, (b, 1, h, w), rgb.device())?;
        Tensor::cat(&[&rgb, &d], 1)
    }
}

/// Folds every BatchNorm of a trained (unfolded) set of weights into its convolution:
/// `w' = w·γ/√(σ²+ε)`, `b' = β − μ·γ/√(σ²+ε)`. Keys `….bn.*` disappear and `….conv.bias`
/// appears; every other tensor is passed through. Input and output map key → tensor.
pub fn fold_batch_norms(
    weights: &std::collections::HashMap<String, Tensor>,
) -> Result<std::collections::HashMap<String, Tensor>> {
    let mut out = std::collections::HashMap::new();
    for (key, value) in weights {
        if key.contains(".bn.") {
            continue;
        }
        if let Some(prefix) = key.strip_suffix(".conv.weight") {
            let bn = |name: &str| -> Result<Option<Tensor>> {
                Ok(weights.get(&format!("{prefix}.bn.{name}")).cloned())
            };
            match (
                bn("weight")?,
                bn("bias")?,
                bn("running_mean")?,
                bn("running_var")?,
            ) {
                (Some(gamma), Some(beta), Some(mean), Some(var)) => {
                    let scale = (gamma / (var + BN_EPS)?.sqrt()?)?;
                    let c_out = scale.dim(0)?;
                    let w = value.broadcast_mul(&scale.reshape((c_out, 1, 1, 1))?)?;
                    let b = (beta - (mean * &scale)?)?;
                    out.insert(key.clone(), w);
                    out.insert(format!("{prefix}.conv.bias"), b);
                }
                _ => {
                    out.insert(key.clone(), value.clone());
                }
            }
        } else {
            out.insert(key.clone(), value.clone());
        }
    }
    Ok(out)
}

/// The CPU device (this crate never uses another).
pub fn cpu() -> Device {
    Device::Cpu
}
