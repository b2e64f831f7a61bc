//! The inference engine: [`crate::model::DeepLabV3Plus`]'s forward pass (BatchNorm folded,
//! evaluation mode) on plain `f32` buffers, without candle's tensors.
//!
//! Why a second forward pass: the candle one ([`crate::model`], differentiable, what
//! training runs) allocates a tensor per operation and goes through memory once per
//! operation: im2col, the matrix product, the bias, the ReLU, the residual sum, the
//! concatenations and the transposes back to `B×C×H×W` each read and write a whole feature
//! map. Here every convolution is one `im2col` (none at all for a 1×1 stride-1 kernel) and
//! one `gemm` call (the `gemm` crate that candle's own matmul uses, which picks AVX2/FMA or
//! AVX-512 kernels at run time) whose destination is pre-filled with the bias and, for a
//! residual block, the shortcut, so bias and residual cost nothing extra; the ReLU is one pass
//! over an output still in cache; a convolution whose result is concatenated writes straight
//! into its channels of the concatenation; bilinear resizes are two-tap separable loops
//! instead of two dense matrix products; the scratch buffer for the column matrix is reused
//! across layers. Weights are `f32`, converted from the file's `f16` once, at load.
//!
//! Layout: one image (batch 1), channel-major planes (`C×H×W`, as candle's), so a
//! convolution is `W (O × C·k·k) · cols (C·k·k × OH·OW)` with the kernel as stored.
//!
//! Exactness: the same arithmetic as the reference up to float reassociation; the tests
//! compare both on random networks, shapes and inputs, and [`conv_into`] against
//! [`crate::conv::conv2d`] on random geometries.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use candle_core::Tensor;
use gemm::{Parallelism, gemm};
use rayon::prelude::*;

use crate::SegError;
use crate::conv::ConvGeometry;
use crate::model::{ModelConfig, fold_batch_norms, interpolation_taps};

/// One convolution with its (folded) bias: `c_out × (c_in·k·k)` weights, row-major.
#[derive(Debug, Clone)]
pub struct FastConv {
    c_in: usize,
    c_out: usize,
    geometry: ConvGeometry,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

impl FastConv {
    /// A convolution from its weights (`c_out × c_in × k × k`, row-major) and bias
    /// (`c_out`; zeros if `None`).
    pub fn new(
        c_in: usize,
        c_out: usize,
        geometry: ConvGeometry,
        weight: Vec<f32>,
        bias: Option<Vec<f32>>,
    ) -> Result<Self, SegError> {
        let k = geometry.k;
        if weight.len() != c_out * c_in * k * k {
            return Err(SegError::BadWeights {
                what: "convolution".into(),
                reason: format!(
                    "{} weights for a {c_out}×{c_in}×{k}×{k} kernel",
                    weight.len()
                ),
            });
        }
        let bias = bias.unwrap_or_else(|| vec![0.0; c_out]);
        if bias.len() != c_out {
            return Err(SegError::BadWeights {
                what: "convolution".into(),
                reason: format!("{} biases for {c_out} outputs", bias.len()),
            });
        }
        Ok(Self {
            c_in,
            c_out,
            geometry,
            weight,
            bias,
        })
    }

    /// Output size of an `h × w` input.
    pub fn out_size(&self, h: usize, w: usize) -> (usize, usize) {
        (self.geometry.out_size(h), self.geometry.out_size(w))
    }

    /// Output channels.
    pub fn c_out(&self) -> usize {
        self.c_out
    }

    /// Input channels.
    pub fn c_in(&self) -> usize {
        self.c_in
    }

    /// Kernel size, stride, padding, dilation.
    pub fn geometry(&self) -> ConvGeometry {
        self.geometry
    }

    /// The weights, `c_out × c_in × k × k` row-major.
    pub fn weight(&self) -> &[f32] {
        &self.weight
    }

    /// The bias, `c_out`.
    pub fn bias(&self) -> &[f32] {
        &self.bias
    }
}

/// What follows a convolution's matrix product, fused into it.
#[derive(Debug, Clone, Copy)]
pub struct Epilogue<'a> {
    /// Added to the output before the activation (the residual shortcut), `c_out × OH × OW`.
    pub residual: Option<&'a [f32]>,
    /// `max(0, ·)` last.
    pub relu: bool,
}

impl Epilogue<'_> {
    /// A bare convolution (bias only).
    pub const LINEAR: Epilogue<'static> = Epilogue {
        residual: None,
        relu: false,
    };
    /// Convolution, bias, ReLU.
    pub const RELU: Epilogue<'static> = Epilogue {
        residual: None,
        relu: true,
    };
}

fn parallelism() -> Parallelism {
    match rayon::current_num_threads() {
        0 | 1 => Parallelism::None,
        n => Parallelism::Rayon(n),
    }
}

/// Columns `n0..n1` of the `B = 1` im2col of `x` (`c × h × w`): `cols` is
/// `c·k·k × (n1 − n0)`, row `ci·k·k + ky·k + kx`, column `n − n0` for output pixel
/// `n = oy·ow + ox`; every entry written.
fn im2col_range(
    x: &[f32],
    c: usize,
    (h, w): (usize, usize),
    g: ConvGeometry,
    (n0, n1): (usize, usize),
    cols: &mut [f32],
) {
    let ow = g.out_size(w);
    let nt = n1 - n0;
    let kk = g.k * g.k;
    let s = g.stride as isize;
    for (row, dst) in cols[..c * kk * nt].chunks_exact_mut(nt).enumerate() {
        let (ci, t) = (row / kk, row % kk);
        let (ky, kx) = (t / g.k, t % g.k);
        let plane = &x[ci * h * w..][..h * w];
        // Output columns whose source column is inside: ix = ox·s + off, 0 ≤ ix < w.
        let off = (kx * g.dilation) as isize - g.padding as isize;
        let first = if off >= 0 { 0 } else { ((-off) + s - 1) / s } as usize;
        let last = if w as isize - 1 - off < 0 {
            0
        } else {
            (((w as isize - 1 - off) / s) + 1).min(ow as isize) as usize
        };
        let first = first.min(last);
        let mut n = n0;
        while n < n1 {
            let (oy, ox0) = (n / ow, n % ow);
            let ox1 = (ox0 + (n1 - n)).min(ow);
            let dst_row = &mut dst[n - n0..][..ox1 - ox0];
            n += ox1 - ox0;
            let iy = (oy * g.stride + ky * g.dilation) as isize - g.padding as isize;
            if iy < 0 || iy >= h as isize {
                dst_row.fill(0.0);
                continue;
            }
            let src = &plane[iy as usize * w..][..w];
            // The inside part of this piece of an output row: ox in [a, b).
            let a = first.clamp(ox0, ox1);
            let b = last.clamp(ox0, ox1).max(a);
            dst_row[..a - ox0].fill(0.0);
            dst_row[b - ox0..].fill(0.0);
            let inside = &mut dst_row[a - ox0..b - ox0];
            if b == a {
                continue;
            }
            if g.stride == 1 {
                let start = (a as isize + off) as usize;
                inside.copy_from_slice(&src[start..start + (b - a)]);
            } else {
                for (i, d) in inside.iter_mut().enumerate() {
                    *d = src[((a + i) as isize * s + off) as usize];
                }
            }
        }
    }
}

/// A raw output pointer shared by tasks that write disjoint parts of it.
#[derive(Clone, Copy)]
struct SharedOut(*mut f32);
// SAFETY: only used by `conv_into`, whose tasks write disjoint column ranges.
unsafe impl Send for SharedOut {}
unsafe impl Sync for SharedOut {}

/// Column-matrix entries per tile of [`conv_into`]: a tile's column matrix (about 384 kB)
/// stays in the core's L2 cache from im2col to the matrix product.
const TILE_ENTRIES: usize = 96 * 1024;

/// The output columns `n0..n1` of a convolution: im2col of the tile (unless 1×1/1), the
/// destination pre-filled with bias (+ shortcut), the product accumulated onto it, the
/// ReLU.
///
/// # Safety
/// `out` points to `c_out × n` floats of which this call alone writes columns `n0..n1`;
/// `x` holds `c_in × h × w` floats and a residual `c_out × n`.
#[allow(clippy::too_many_arguments)]
unsafe fn conv_tile(
    conv: &FastConv,
    x: &[f32],
    (h, w): (usize, usize),
    n: usize,
    (n0, n1): (usize, usize),
    out: SharedOut,
    epilogue: Epilogue,
    cols: &mut Vec<f32>,
    parallel: Parallelism,
) {
    let g = conv.geometry;
    let k = conv.c_in * g.k * g.k;
    let nt = n1 - n0;
    for (o, &b) in conv.bias.iter().enumerate() {
        // SAFETY: row o, columns n0..n1 of the caller's `c_out × n` output.
        let dst = unsafe { std::slice::from_raw_parts_mut(out.0.add(o * n + n0), nt) };
        match epilogue.residual {
            Some(r) => {
                for (d, &r) in dst.iter_mut().zip(&r[o * n + n0..o * n + n1]) {
                    *d = b + r;
                }
            }
            None => dst.fill(b),
        }
    }
    let (rhs, rhs_rs): (*const f32, usize) = if g.k == 1 && g.stride == 1 && g.padding == 0 {
        (x[n0..].as_ptr(), n)
    } else {
        if cols.len() < k * nt {
            cols.resize(k * nt, 0.0);
        }
        im2col_range(x, conv.c_in, (h, w), g, (n0, n1), cols);
        (cols.as_ptr(), nt)
    };
    // SAFETY: dst is `c_out × nt` at row stride n inside the caller's output, weight is
    // `c_out × k`, rhs is `k × nt` at row stride `rhs_rs`, all with unit column stride.
    unsafe {
        gemm(
            conv.c_out,
            nt,
            k,
            out.0.add(n0),
            1,
            n as isize,
            true,
            conv.weight.as_ptr(),
            1,
            k as isize,
            rhs,
            1,
            rhs_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallel,
        );
    }
    if epilogue.relu {
        for o in 0..conv.c_out {
            // SAFETY: as above.
            let dst = unsafe { std::slice::from_raw_parts_mut(out.0.add(o * n + n0), nt) };
            for v in dst {
                *v = v.max(0.0);
            }
        }
    }
}

/// Convolution of `x` (`conv.c_in × h × w`) into `out` (`conv.c_out × OH × OW`), with the
/// epilogue fused. A large output is cut into column tiles (every row of the column matrix
/// for a range of output pixels) run in parallel, each tile's im2col consumed by its matrix
/// product while still in cache; a small one is one product, parallel inside `gemm`, its
/// column matrix in `scratch` (grown as needed, reused).
pub fn conv_into(
    conv: &FastConv,
    x: &[f32],
    h: usize,
    w: usize,
    out: &mut [f32],
    epilogue: Epilogue,
    scratch: &mut Vec<f32>,
) {
    let g = conv.geometry;
    let (oh, ow) = conv.out_size(h, w);
    let n = oh * ow;
    let k = conv.c_in * g.k * g.k;
    assert!(x.len() >= conv.c_in * h * w, "conv_into: input too short");
    assert!(out.len() >= conv.c_out * n, "conv_into: output too short");
    if let Some(r) = epilogue.residual {
        assert!(r.len() >= conv.c_out * n, "conv_into: residual too short");
    }
    let ptr = SharedOut(out.as_mut_ptr());
    let threads = rayon::current_num_threads().max(1);
    let per_tile = ((TILE_ENTRIES / k.max(1)).clamp(32, 2048) / 16) * 16;
    let tiles = n.div_ceil(per_tile);
    if threads > 1 && tiles >= 2 * threads {
        (0..tiles)
            .into_par_iter()
            .for_each_init(Vec::new, |cols, t| {
                let (n0, n1) = (t * per_tile, ((t + 1) * per_tile).min(n));
                // SAFETY: tiles are disjoint column ranges of `out` (`c_out × n`, checked).
                unsafe {
                    conv_tile(
                        conv,
                        x,
                        (h, w),
                        n,
                        (n0, n1),
                        ptr,
                        epilogue,
                        cols,
                        Parallelism::None,
                    )
                };
            });
    } else {
        // SAFETY: the whole of `out`, by this call alone.
        unsafe {
            conv_tile(
                conv,
                x,
                (h, w),
                n,
                (0, n),
                ptr,
                epilogue,
                scratch,
                parallelism(),
            )
        };
    }
}

/// 2×2 max pool, stride 2 (odd last row/column dropped, as candle's).
fn max_pool_2x2(x: &[f32], c: usize, h: usize, w: usize) -> Vec<f32> {
    let (oh, ow) = (h / 2, w / 2);
    let mut out = vec![0f32; c * oh * ow];
    out.par_chunks_mut(oh * ow)
        .zip(x.par_chunks(h * w))
        .for_each(|(o, p)| {
            for (y, orow) in o.chunks_exact_mut(ow).enumerate() {
                let (r0, r1) = (&p[2 * y * w..][..w], &p[(2 * y + 1) * w..][..w]);
                for (x, v) in orow.iter_mut().enumerate() {
                    *v = r0[2 * x]
                        .max(r0[2 * x + 1])
                        .max(r1[2 * x].max(r1[2 * x + 1]));
                }
            }
        });
    out
}

/// Bilinear resize (half-pixel centres, as [`crate::model::resize_bilinear`]) of `x`
/// (`c × h × w`) into `out` (`c × oh × ow`).
fn resize_bilinear_into(
    x: &[f32],
    c: usize,
    (h, w): (usize, usize),
    (oh, ow): (usize, usize),
    out: &mut [f32],
) {
    let out = &mut out[..c * oh * ow];
    if (h, w) == (oh, ow) {
        out.copy_from_slice(&x[..c * h * w]);
        return;
    }
    let taps = |n_out: usize, n_in: usize| -> Vec<(usize, usize, f32)> {
        (0..n_out)
            .map(|o| {
                let (a, b, t) = interpolation_taps(o, n_in as f64 / n_out as f64, n_in);
                (a, b, t as f32)
            })
            .collect()
    };
    let (xs, ys) = (taps(ow, w), taps(oh, h));
    out.par_chunks_mut(oh * ow)
        .zip(x.par_chunks(h * w))
        .for_each(|(o, p)| {
            // Horizontal pass of every source row, then vertical.
            let mut rows = vec![0f32; h * ow];
            for (src, dst) in p.chunks_exact(w).zip(rows.chunks_exact_mut(ow)) {
                for (d, &(a, b, t)) in dst.iter_mut().zip(&xs) {
                    *d = src[a] * (1.0 - t) + src[b] * t;
                }
            }
            for (dst, &(a, b, t)) in o.chunks_exact_mut(ow).zip(&ys) {
                let (ra, rb) = (&rows[a * ow..][..ow], &rows[b * ow..][..ow]);
                for ((d, &u), &v) in dst.iter_mut().zip(ra).zip(rb) {
                    *d = u * (1.0 - t) + v * t;
                }
            }
        });
}

/// ResNet basic block.
#[derive(Debug, Clone)]
struct Block {
    conv1: FastConv,
    conv2: FastConv,
    downsample: Option<FastConv>,
}

/// A refinement stage to output stride 2 ([`crate::model::Refine`]).
#[derive(Debug, Clone)]
struct Refine {
    skip: FastConv,
    reduce: FastConv,
    conv: FastConv,
    classifier: FastConv,
}

/// Time spent per stage of one forward pass ([`FastNet::cell_logits_profiled`]).
#[derive(Debug, Clone, Default)]
pub struct Profile {
    /// `(stage, output shape c×h×w, time)` in execution order.
    pub stages: Vec<(String, String, Duration)>,
    /// Every convolution the pass ran, with its input's height and width, in order (what a
    /// benchmark needs to time each one alone, by this engine and by the reference).
    pub convolutions: Vec<(String, FastConv, (usize, usize))>,
}

impl Profile {
    fn conv(&mut self, on: bool, name: impl Into<String>, conv: &FastConv, hw: (usize, usize)) {
        if on {
            self.convolutions.push((name.into(), conv.clone(), hw));
        }
    }

    fn mark(&mut self, on: bool, t: &mut Instant, stage: impl Into<String>, shape: [usize; 3]) {
        if on {
            let now = Instant::now();
            self.stages.push((
                stage.into(),
                format!("{}×{}×{}", shape[0], shape[1], shape[2]),
                now - *t,
            ));
            *t = now;
        }
    }
}

/// Class logits `classes × h × w` (planes) with `h` and `w`.
pub type CellLogits = (Vec<f32>, usize, usize);

/// [`crate::model::DeepLabV3Plus`] for inference (see the module documentation).
#[derive(Debug, Clone)]
pub struct FastNet {
    config: ModelConfig,
    stem: FastConv,
    layers: Vec<[Block; 2]>,
    aspp_branches: Vec<FastConv>,
    aspp_pool: FastConv,
    aspp_project: FastConv,
    dec_low: FastConv,
    dec_conv1: FastConv,
    dec_conv2: FastConv,
    classifier: FastConv,
    refine: Option<Refine>,
}

/// Reads convolutions out of a (folded) tensor map, checking their shapes.
struct Loader<'a> {
    tensors: &'a HashMap<String, Tensor>,
    what: &'a str,
}

impl Loader<'_> {
    fn vec(&self, key: &str, dims: &[usize]) -> Result<Vec<f32>, SegError> {
        let bad = |reason: String| SegError::BadWeights {
            what: self.what.to_string(),
            reason,
        };
        let t = self
            .tensors
            .get(key)
            .ok_or_else(|| bad(format!("no tensor `{key}`")))?;
        if t.dims() != dims {
            return Err(bad(format!(
                "tensor `{key}` is {:?}, the network needs {dims:?}",
                t.dims()
            )));
        }
        Ok(t.flatten_all()?
            .to_dtype(candle_core::DType::F32)?
            .to_vec1()?)
    }

    /// A convolution stored as `{prefix}.weight` / `{prefix}.bias`.
    fn conv(
        &self,
        prefix: &str,
        c_in: usize,
        c_out: usize,
        geometry: ConvGeometry,
    ) -> Result<FastConv, SegError> {
        let k = geometry.k;
        let weight = self.vec(&format!("{prefix}.weight"), &[c_out, c_in, k, k])?;
        let bias = self.vec(&format!("{prefix}.bias"), &[c_out])?;
        FastConv::new(c_in, c_out, geometry, weight, Some(bias))
    }

    /// A folded conv-bn (`{prefix}.conv.*`), "same" padding.
    fn conv_bn(
        &self,
        prefix: &str,
        c_in: usize,
        c_out: usize,
        k: usize,
        stride: usize,
        dilation: usize,
    ) -> Result<FastConv, SegError> {
        let g = ConvGeometry {
            k,
            stride,
            padding: dilation * (k - 1) / 2,
            dilation,
        };
        self.conv(&format!("{prefix}.conv"), c_in, c_out, g)
    }

    fn block(
        &self,
        prefix: &str,
        c_in: usize,
        c_out: usize,
        stride: usize,
        dilation: usize,
    ) -> Result<Block, SegError> {
        Ok(Block {
            conv1: self.conv_bn(&format!("{prefix}.conv1"), c_in, c_out, 3, stride, dilation)?,
            conv2: self.conv_bn(&format!("{prefix}.conv2"), c_out, c_out, 3, 1, dilation)?,
            downsample: if stride != 1 || c_in != c_out {
                Some(self.conv_bn(&format!("{prefix}.downsample"), c_in, c_out, 1, stride, 1)?)
            } else {
                None
            },
        })
    }
}

const ONE: ConvGeometry = ConvGeometry {
    k: 1,
    stride: 1,
    padding: 0,
    dilation: 1,
};

impl FastNet {
    /// The network of `config` from its weights (key → tensor, as in a weight file; folded
    /// or not: BatchNorm is folded here if it is not yet). `what` names them in errors.
    pub fn new(
        config: &ModelConfig,
        tensors: &HashMap<String, Tensor>,
        what: &str,
    ) -> Result<Self, SegError> {
        config.validate().map_err(|reason| SegError::BadWeights {
            what: what.to_string(),
            reason,
        })?;
        let folded = fold_batch_norms(tensors)?;
        let l = Loader {
            tensors: &folded,
            what,
        };
        let c = [64, 128, 256, 512].map(|n| config.channels(n));
        let stem = l.conv_bn("encoder.stem", config.input_channels(), c[0], 7, 2, 1)?;
        let stage = |i: usize, c_in: usize, c_out: usize, stride: usize, dilation: usize| {
            let p = format!("encoder.layer{i}");
            Ok::<_, SegError>([
                l.block(&format!("{p}.0"), c_in, c_out, stride, dilation)?,
                l.block(&format!("{p}.1"), c_out, c_out, 1, dilation)?,
            ])
        };
        let layers = vec![
            stage(1, c[0], c[0], 1, 1)?,
            stage(2, c[0], c[1], 2, 1)?,
            stage(3, c[1], c[2], 2, 1)?,
            stage(4, c[2], c[3], 1, 2)?,
        ];
        let ca = config.channels(256);
        let mut aspp_branches = vec![l.conv_bn("aspp.b0", c[3], ca, 1, 1, 1)?];
        for (i, &rate) in config.atrous_rates.iter().enumerate() {
            aspp_branches.push(l.conv_bn(&format!("aspp.b{}", i + 1), c[3], ca, 3, 1, rate)?);
        }
        let aspp_pool = l.conv_bn("aspp.pool", c[3], ca, 1, 1, 1)?;
        let aspp_project = l.conv_bn("aspp.project", 5 * ca, ca, 1, 1, 1)?;
        let c_proj = config.channels(48);
        let cd = config.channels(256);
        let dec_low = l.conv_bn("decoder.low", c[0], c_proj, 1, 1, 1)?;
        let dec_conv1 = l.conv_bn("decoder.conv1", ca + c_proj, cd, 3, 1, 1)?;
        let dec_conv2 = l.conv_bn("decoder.conv2", cd, cd, 3, 1, 1)?;
        let classifier = l.conv("decoder.classifier", cd, config.classes, ONE)?;
        let refine = if config.output_stride == 2 {
            let (c_skip, cr) = (config.channels(32), config.channels(64));
            Some(Refine {
                skip: l.conv_bn("refine.skip", c[0], c_skip, 1, 1, 1)?,
                reduce: l.conv_bn("refine.reduce", cd, cr, 1, 1, 1)?,
                conv: l.conv_bn("refine.conv", cr + c_skip, cr, 3, 1, 1)?,
                classifier: l.conv("refine.classifier", cr, config.classes, ONE)?,
            })
        } else {
            None
        };
        Ok(Self {
            config: config.clone(),
            stem,
            layers,
            aspp_branches,
            aspp_pool,
            aspp_project,
            dec_low,
            dec_conv1,
            dec_conv2,
            classifier,
            refine,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Class logits at the output stride (`classes × h × w`, with `h`, `w`) of a normalised
    /// input (`C × H × W`, as [`crate::model::DeepLabV3Plus::normalise_rgbd`] makes it).
    pub fn cell_logits(&self, xs: &[f32], h: usize, w: usize) -> Result<CellLogits, SegError> {
        self.forward(xs, h, w, &mut Profile::default(), false)
    }

    /// [`FastNet::cell_logits`] with the time of every stage.
    pub fn cell_logits_profiled(
        &self,
        xs: &[f32],
        h: usize,
        w: usize,
    ) -> Result<(CellLogits, Profile), SegError> {
        let mut p = Profile::default();
        let out = self.forward(xs, h, w, &mut p, true)?;
        Ok((out, p))
    }

    fn forward(
        &self,
        xs: &[f32],
        h: usize,
        w: usize,
        prof: &mut Profile,
        on: bool,
    ) -> Result<CellLogits, SegError> {
        let c_in = self.config.input_channels();
        if xs.len() != c_in * h * w || h < 2 || w < 2 {
            return Err(SegError::BadInput(format!(
                "the network reads {c_in}×{h}×{w} = {} values, got {}",
                c_in * h * w,
                xs.len()
            )));
        }
        let mut t = Instant::now();
        let mut scratch = Vec::new();
        let run = |conv: &FastConv,
                   x: &[f32],
                   (h, w): (usize, usize),
                   e: Epilogue,
                   scratch: &mut Vec<f32>|
         -> (Vec<f32>, (usize, usize)) {
            let (oh, ow) = conv.out_size(h, w);
            let mut out = vec![0f32; conv.c_out * oh * ow];
            conv_into(conv, x, h, w, &mut out, e, scratch);
            (out, (oh, ow))
        };
        // Encoder.
        prof.conv(on, "stem", &self.stem, (h, w));
        let (stem, stem_hw) = run(&self.stem, xs, (h, w), Epilogue::RELU, &mut scratch);
        let c_stem = self.stem.c_out;
        prof.mark(
            on,
            &mut t,
            "stem 7×7/2 + relu",
            [c_stem, stem_hw.0, stem_hw.1],
        );
        let mut x = max_pool_2x2(&stem, c_stem, stem_hw.0, stem_hw.1);
        let mut hw = (stem_hw.0 / 2, stem_hw.1 / 2);
        prof.mark(on, &mut t, "max pool 2×2", [c_stem, hw.0, hw.1]);
        let mut low = None;
        for (i, stage) in self.layers.iter().enumerate() {
            for (j, b) in stage.iter().enumerate() {
                let name = format!("layer{}.{j}", i + 1);
                prof.conv(on, format!("{name}.conv1"), &b.conv1, hw);
                prof.conv(
                    on,
                    format!("{name}.conv2"),
                    &b.conv2,
                    b.conv1.out_size(hw.0, hw.1),
                );
                if let Some(d) = &b.downsample {
                    prof.conv(on, format!("{name}.downsample"), d, hw);
                }
                let (y, yhw) = run(&b.conv1, &x, hw, Epilogue::RELU, &mut scratch);
                let shortcut = b
                    .downsample
                    .as_ref()
                    .map(|d| run(d, &x, hw, Epilogue::LINEAR, &mut scratch).0);
                let residual = shortcut.as_deref().unwrap_or(&x);
                let e = Epilogue {
                    residual: Some(residual),
                    relu: true,
                };
                let (z, zhw) = run(&b.conv2, &y, yhw, e, &mut scratch);
                x = z;
                hw = zhw;
                prof.mark(
                    on,
                    &mut t,
                    format!(
                        "layer{}.{j} {}→{} 3×3/{} d{}",
                        i + 1,
                        b.conv1.c_in,
                        b.conv1.c_out,
                        b.conv1.geometry.stride,
                        b.conv1.geometry.dilation
                    ),
                    [b.conv2.c_out, hw.0, hw.1],
                );
            }
            if i == 0 {
                low = Some((x.clone(), hw));
            }
        }
        let (low, low_hw) = low.ok_or_else(|| SegError::Internal("no stage 1".into()))?;
        // ASPP: branches and the pooled branch write into their channels of the concatenation.
        let (c_high, n) = (self.layers[3][1].conv2.c_out, hw.0 * hw.1);
        let ca = self.aspp_project.c_out;
        let mut cat = vec![0f32; 5 * ca * n];
        for (i, b) in self.aspp_branches.iter().enumerate() {
            prof.conv(on, format!("aspp.b{i}"), b, hw);
            conv_into(
                b,
                &x,
                hw.0,
                hw.1,
                &mut cat[i * ca * n..],
                Epilogue::RELU,
                &mut scratch,
            );
        }
        let pooled: Vec<f32> = x
            .chunks_exact(n)
            .map(|p| p.iter().sum::<f32>() / n as f32)
            .collect();
        debug_assert_eq!(pooled.len(), c_high);
        let mut pooled_out = vec![0f32; ca];
        conv_into(
            &self.aspp_pool,
            &pooled,
            1,
            1,
            &mut pooled_out,
            Epilogue::RELU,
            &mut scratch,
        );
        for (plane, &v) in cat[4 * ca * n..].chunks_exact_mut(n).zip(&pooled_out) {
            plane.fill(v);
        }
        prof.conv(on, "aspp.pool", &self.aspp_pool, (1, 1));
        prof.conv(on, "aspp.project", &self.aspp_project, hw);
        let (high, _) = run(&self.aspp_project, &cat, hw, Epilogue::RELU, &mut scratch);
        prof.mark(on, &mut t, "aspp", [ca, hw.0, hw.1]);
        // Decoder: [resized high, projected low] concatenated in place.
        let nl = low_hw.0 * low_hw.1;
        let c_proj = self.dec_low.c_out;
        let mut cat = vec![0f32; (ca + c_proj) * nl];
        prof.conv(on, "decoder.low", &self.dec_low, low_hw);
        prof.conv(on, "decoder.conv1", &self.dec_conv1, low_hw);
        prof.conv(on, "decoder.conv2", &self.dec_conv2, low_hw);
        prof.conv(on, "decoder.classifier", &self.classifier, low_hw);
        resize_bilinear_into(&high, ca, hw, low_hw, &mut cat);
        conv_into(
            &self.dec_low,
            &low,
            low_hw.0,
            low_hw.1,
            &mut cat[ca * nl..],
            Epilogue::RELU,
            &mut scratch,
        );
        prof.mark(
            on,
            &mut t,
            "decoder: resize + low 1×1",
            [ca + c_proj, low_hw.0, low_hw.1],
        );
        let (f1, _) = run(&self.dec_conv1, &cat, low_hw, Epilogue::RELU, &mut scratch);
        prof.mark(
            on,
            &mut t,
            format!("decoder.conv1 {}→{} 3×3", ca + c_proj, self.dec_conv1.c_out),
            [self.dec_conv1.c_out, low_hw.0, low_hw.1],
        );
        let (features, _) = run(&self.dec_conv2, &f1, low_hw, Epilogue::RELU, &mut scratch);
        prof.mark(
            on,
            &mut t,
            format!(
                "decoder.conv2 {}→{} 3×3",
                self.dec_conv2.c_in, self.dec_conv2.c_out
            ),
            [self.dec_conv2.c_out, low_hw.0, low_hw.1],
        );
        let k = self.config.classes;
        let (logits, _) = run(
            &self.classifier,
            &features,
            low_hw,
            Epilogue::LINEAR,
            &mut scratch,
        );
        prof.mark(on, &mut t, "classifier 1×1", [k, low_hw.0, low_hw.1]);
        let Some(r) = &self.refine else {
            return Ok((logits, low_hw.0, low_hw.1));
        };
        let ns = stem_hw.0 * stem_hw.1;
        prof.conv(on, "refine.reduce", &r.reduce, low_hw);
        prof.conv(on, "refine.skip", &r.skip, stem_hw);
        prof.conv(on, "refine.conv", &r.conv, stem_hw);
        prof.conv(on, "refine.classifier", &r.classifier, stem_hw);
        let (cr, c_skip) = (r.reduce.c_out, r.skip.c_out);
        let (coarse, _) = run(&r.reduce, &features, low_hw, Epilogue::RELU, &mut scratch);
        let mut cat = vec![0f32; (cr + c_skip) * ns];
        resize_bilinear_into(&coarse, cr, low_hw, stem_hw, &mut cat);
        conv_into(
            &r.skip,
            &stem,
            stem_hw.0,
            stem_hw.1,
            &mut cat[cr * ns..],
            Epilogue::RELU,
            &mut scratch,
        );
        let (y, _) = run(&r.conv, &cat, stem_hw, Epilogue::RELU, &mut scratch);
        let mut up = vec![0f32; k * ns];
        resize_bilinear_into(&logits, k, low_hw, stem_hw, &mut up);
        let e = Epilogue {
            residual: Some(&up),
            relu: false,
        };
        let (out, _) = run(&r.classifier, &y, stem_hw, e, &mut scratch);
        prof.mark(on, &mut t, "refine (stride 2)", [k, stem_hw.0, stem_hw.1]);
        Ok((out, stem_hw.0, stem_hw.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::DeepLabV3Plus;
    use candle_core::{DType, Device};
    use candle_nn::VarBuilder;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn randn(rng: &mut StdRng, n: usize, scale: f32) -> Vec<f32> {
        use rand_distr::{Distribution, Normal};
        let d = Normal::new(0.0f32, scale).unwrap();
        (0..n).map(|_| d.sample(rng)).collect()
    }

    /// The law: `conv_into` equals the reference convolution ([`crate::conv::conv2d`], itself
    /// tested against candle's) with bias, residual and ReLU applied after it, on random
    /// channels, sizes, kernels, strides, paddings and dilations.
    #[test]
    fn conv_matches_reference_on_random_geometries() {
        let mut rng = StdRng::seed_from_u64(20);
        let dev = Device::Cpu;
        let mut scratch = Vec::new();
        for case in 0..200 {
            let k = [1, 3, 5, 7][rng.random_range(0..4)];
            let stride = rng.random_range(1..=3);
            let dilation = rng.random_range(1..=3);
            let padding = rng.random_range(0..=dilation * (k - 1) / 2 + 1);
            let g = ConvGeometry {
                k,
                stride,
                padding,
                dilation,
            };
            let span = dilation * (k - 1) + 1;
            // Every fourth case large enough for the tiled path (tiles end mid-row).
            let extra = if case % 4 == 0 { 150 } else { 12 };
            let h = rng.random_range(span.saturating_sub(2 * padding).max(1)..span + extra);
            let w = rng.random_range(span.saturating_sub(2 * padding).max(1)..span + extra);
            let (c_in, c_out) = (rng.random_range(1..9), rng.random_range(1..9));
            let x = randn(&mut rng, c_in * h * w, 1.0);
            let wt = randn(&mut rng, c_out * c_in * k * k, 0.5);
            let b = randn(&mut rng, c_out, 0.5);
            let (oh, ow) = (g.out_size(h), g.out_size(w));
            let res = randn(&mut rng, c_out * oh * ow, 1.0);
            let relu = rng.random_bool(0.5);
            let with_res = rng.random_bool(0.5);
            let conv = FastConv::new(c_in, c_out, g, wt.clone(), Some(b.clone())).unwrap();
            let mut out = vec![f32::NAN; c_out * oh * ow];
            let e = Epilogue {
                residual: with_res.then_some(&res[..]),
                relu,
            };
            conv_into(&conv, &x, h, w, &mut out, e, &mut scratch);
            let xt = Tensor::from_vec(x, (1, c_in, h, w), &dev).unwrap();
            let wt = Tensor::from_vec(wt, (c_out, c_in, k, k), &dev).unwrap();
            let bt = Tensor::from_vec(b, c_out, &dev).unwrap();
            let mut reference = crate::conv::conv2d(&xt, &wt, Some(&bt), g).unwrap();
            if with_res {
                reference =
                    (reference + Tensor::from_vec(res, (1, c_out, oh, ow), &dev).unwrap()).unwrap();
            }
            if relu {
                reference = reference.relu().unwrap();
            }
            let reference: Vec<f32> = reference.flatten_all().unwrap().to_vec1().unwrap();
            for (i, (a, r)) in out.iter().zip(&reference).enumerate() {
                assert!(
                    (a - r).abs() <= 1e-4 * (1.0 + r.abs()),
                    "case {case} {g:?} {c_in}→{c_out} {h}×{w}: [{i}] {a} vs {r}"
                );
            }
        }
    }

    #[test]
    fn resize_matches_reference() {
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..30 {
            let (c, h, w) = (
                rng.random_range(1..4),
                rng.random_range(1..12),
                rng.random_range(1..12),
            );
            let (oh, ow) = (rng.random_range(1..30), rng.random_range(1..30));
            let x = randn(&mut rng, c * h * w, 1.0);
            let mut out = vec![0f32; c * oh * ow];
            resize_bilinear_into(&x, c, (h, w), (oh, ow), &mut out);
            let t = Tensor::from_vec(x, (1, c, h, w), &Device::Cpu).unwrap();
            let r: Vec<f32> = crate::model::resize_bilinear(&t, oh, ow)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap();
            for (a, b) in out.iter().zip(&r) {
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            }
        }
    }

    /// Random unfolded weights (BatchNorm statistics and affine terms random too) for
    /// `config`.
    pub(crate) fn random_weights(config: &ModelConfig, seed: u64) -> HashMap<String, Tensor> {
        let (vars, vb) = crate::init::SeededVars::new(seed).builder();
        DeepLabV3Plus::new(config, vb).unwrap();
        let mut rng = StdRng::seed_from_u64(seed);
        let data = vars.data().lock().unwrap();
        data.iter()
            .map(|(k, v)| {
                let t = v.as_tensor();
                let n = t.elem_count();
                let vals: Vec<f32> = if k.ends_with("running_var") {
                    (0..n).map(|_| rng.random_range(0.5f32..2.0)).collect()
                } else if k.ends_with("bn.weight") {
                    (0..n).map(|_| rng.random_range(0.5f32..1.5)).collect()
                } else if k.ends_with(".weight") {
                    let flat: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
                    flat
                } else {
                    randn(&mut rng, n, 0.2)
                };
                (
                    k.clone(),
                    Tensor::from_vec(vals, t.dims(), &Device::Cpu).unwrap(),
                )
            })
            .collect()
    }

    /// The law: the engine's cell logits equal the candle model's (folded weights,
    /// evaluation mode) on random networks — widths, input sizes (odd ones too), depth or
    /// not, output stride 2 and 4, atrous rates — and random inputs.
    #[test]
    fn network_matches_reference_on_random_configs() {
        let mut rng = StdRng::seed_from_u64(5);
        for case in 0..6 {
            let config = ModelConfig {
                classes: rng.random_range(2..9),
                width: [0.125, 0.25][case % 2],
                input_width: rng.random_range(32..80),
                input_height: rng.random_range(32..64),
                atrous_rates: [1, rng.random_range(2..4), rng.random_range(3..7)],
                depth: rng.random_bool(0.5),
                output_stride: [4, 2][(case / 2) % 2],
            };
            let raw = random_weights(&config, case as u64);
            let folded = fold_batch_norms(&raw).unwrap();
            let vb = VarBuilder::from_tensors(folded, DType::F32, &Device::Cpu);
            let reference = DeepLabV3Plus::new(&config, vb).unwrap();
            let fast = FastNet::new(&config, &raw, "random").unwrap();
            let (c, h, w) = (
                config.input_channels(),
                config.input_height,
                config.input_width,
            );
            let x = randn(&mut rng, c * h * w, 1.0);
            let xt = Tensor::from_vec(x.clone(), (1, c, h, w), &Device::Cpu).unwrap();
            let r = reference.cell_logits(&xt, false).unwrap();
            let (_, _, rh, rw) = r.dims4().unwrap();
            let r: Vec<f32> = r.flatten_all().unwrap().to_vec1().unwrap();
            let (ours, oh, ow) = fast.cell_logits(&x, h, w).unwrap();
            assert_eq!((oh, ow), (rh, rw), "case {case} {config:?}");
            let scale = r.iter().fold(0f32, |m, v| m.max(v.abs()));
            for (i, (a, b)) in ours.iter().zip(&r).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-4 * (1.0 + scale),
                    "case {case} {config:?}: logit {i} {a} vs {b} (scale {scale})"
                );
            }
        }
    }

    #[test]
    fn wrong_weights_are_refused() {
        let config = ModelConfig {
            input_width: 32,
            input_height: 32,
            ..ModelConfig::shipped()
        };
        let mut raw = random_weights(&config, 1);
        raw.remove("decoder.conv1.conv.weight");
        assert!(matches!(
            FastNet::new(&config, &raw, "t"),
            Err(SegError::BadWeights { .. })
        ));
        let other = ModelConfig {
            width: 0.5,
            ..config.clone()
        };
        let raw = random_weights(&other, 1);
        assert!(FastNet::new(&config, &raw, "t").is_err());
        let net = FastNet::new(&other, &raw, "t").unwrap();
        assert!(matches!(
            net.cell_logits(&[0.0; 10], 32, 32),
            Err(SegError::BadInput(_))
        ));
    }
}
