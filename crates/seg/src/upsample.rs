//! From the network's cell class scores to a class id per full-resolution pixel.
//!
//! The decoder predicts at a quarter of the internal resolution (output stride 4; 2 with the
//! optional refinement stage). The figures below are for the earlier 320×176 network: 80×44
//! cells for a 960×540 frame, one cell per 12×12 pixels (the shipped 448×256 one has 112×64
//! cells of about 8.5 pixels). Interpolating the scores bilinearly (DeepLab's own
//! upsampling) puts every boundary where the interpolated scores cross, which can be up to
//! half a cell (6 pixels) off the real edge; on the simulated camera's held-out frames even
//! *perfect* 80×44 labels upsampled that way reach only 0.81 mean IoU, because the small
//! classes (the robot base, the cylinders' rims) are mostly boundary.
//!
//! [`Upsampling::JointBilateral`] instead lets the full-resolution colour image decide where,
//! between the cells, a boundary runs (joint bilateral upsampling, Kopf et al., SIGGRAPH
//! 2007): each pixel's class probabilities are the average of its 6×6 neighbouring cells'
//! softmax probabilities, weighted by distance *and* by how close the cell's mean colour is to
//! the pixel's colour and, given depth, how close the cell's mean depth is to the pixel's.
//! A pixel on the cylinder's side of an edge follows the cylinder cells; a light-grey robot
//! link in front of the light-grey wall follows the link's cells by depth, where colour alone
//! would hand it to the wall (on 30 frames the network never saw, the depth term raises the
//! robot's IoU from 0.76 to 0.82).
//! With perfect 80×44 labels a 4×4 block reaches 0.965 mean IoU on the same frames; on the
//! that network's scores the 6×6 block gains 0.02 mean IoU over 4×4 (it also outvotes
//! isolated wrong cells of the pixel's colour), 8×8 another 0.004 at 1.3× the cost.
//!
//! Pixels whose 36 neighbouring cells all have the same arg-max class take that class without
//! evaluating any weight: a non-negative combination of probability vectors that all peak at
//! class `c` peaks at `c`, so the shortcut is exact, and only boundary pixels cost anything.

use rayon::prelude::*;

use crate::image::Rgb;
use crate::model::interpolation_taps;

/// How the network's cell scores become full-resolution labels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Upsampling {
    /// Bilinear interpolation of the logits, then arg-max (DeepLab's).
    Bilinear,
    /// Colour-guided joint bilateral upsampling of the softmax probabilities.
    JointBilateral {
        /// Spatial standard deviation, in cells (of the network's output stride).
        sigma_cells: f32,
        /// Colour standard deviation, in 8-bit RGB units (Euclidean distance).
        sigma_colour: f32,
        /// Depth standard deviation, metres, when depth is given (a pixel or cell without a
        /// reading is compared by colour only).
        sigma_depth: f32,
    },
}

impl Default for Upsampling {
    /// The joint bilateral upsampling with the parameters tuned on simulated frames the
    /// network was not trained on (σ 3 cells — nearly flat over the 6×6 block, so colour and
    /// depth decide —, 8 colour units, 0.1 m). Re-checked for the 448×256 network on the
    /// same 30 frames: σ 2–4 cells and 6–10 colour units are within 0.001 mean IoU of these,
    /// 0.05 m or 0.2 m lose 0.002–0.003.
    fn default() -> Self {
        Self::JointBilateral {
            sigma_cells: 3.0,
            sigma_colour: 8.0,
            sigma_depth: 0.1,
        }
    }
}

/// Channel-last class scores on a `width × height` grid (`classes` per cell).
pub(crate) struct CellScores<'a> {
    pub width: usize,
    pub height: usize,
    pub classes: usize,
    pub data: &'a [f32],
}

/// Bilinear upsampling of the logits to `width × height` fused with the arg-max over
/// classes, so the full-resolution logits are never materialised.
pub(crate) fn bilinear_argmax(cells: &CellScores, width: usize, height: usize) -> Vec<u8> {
    let (w, h, classes, data) = (cells.width, cells.height, cells.classes, cells.data);
    let xs: Vec<(usize, usize, f32)> = (0..width)
        .map(|x| {
            let (a, b, t) = interpolation_taps(x, w as f64 / width as f64, w);
            (a, b, t as f32)
        })
        .collect();
    let mut out = vec![0u8; width * height];
    out.par_chunks_exact_mut(width).enumerate().for_each_init(
        || vec![0f32; w * classes],
        |row_a, (y, out_row)| {
            let (y0, y1, ty) = interpolation_taps(y, h as f64 / height as f64, h);
            let ty = ty as f32;
            // Vertically interpolated source row, all classes.
            for (i, v) in row_a.iter_mut().enumerate() {
                *v = data[y0 * w * classes + i] * (1.0 - ty) + data[y1 * w * classes + i] * ty;
            }
            for (o, &(x0, x1, tx)) in out_row.iter_mut().zip(&xs) {
                let (p0, p1) = (
                    &row_a[x0 * classes..][..classes],
                    &row_a[x1 * classes..][..classes],
                );
                // [`best_class`] written out, fused with the interpolation: through the
                // helper this loop took 4–7 ms more per 960×540 frame.
                let mut best = (0usize, f32::NEG_INFINITY);
                for (c, (&a, &b)) in p0.iter().zip(p1).enumerate() {
                    let v = a * (1.0 - tx) + b * tx;
                    if v > best.1 {
                        best = (c, v);
                    }
                }
                *o = best.0 as u8;
            }
        },
    );
    out
}

/// The upsampling's own ceiling: the labels it gives from *perfect* cell scores — each cell's
/// class shares of the true `labels` (`rgb`'s size) on a `cells.0 × cells.1` grid, as
/// log-probabilities — guided by the frame's own colour and depth. No network whose output
/// has that resolution can do better with this upsampling (`evade seg eval --oracle WxH`).
pub fn oracle_labels(
    upsampling: Upsampling,
    rgb: &Rgb,
    depth: Option<&[f32]>,
    labels: &[u8],
    classes: usize,
    cells: (usize, usize),
) -> Vec<u8> {
    let (w, h) = (rgb.width, rgb.height);
    let (cw, ch) = (cells.0.clamp(1, w.max(1)), cells.1.clamp(1, h.max(1)));
    let mut share = vec![0f32; cw * ch * classes];
    for (i, &l) in labels.iter().enumerate().take(w * h) {
        let (x, y) = (i % w, i / w);
        let c = (y * ch / h) * cw + x * cw / w;
        if (l as usize) < classes {
            share[c * classes + l as usize] += 1.0;
        }
    }
    for cell in share.chunks_exact_mut(classes) {
        let total: f32 = cell.iter().sum::<f32>().max(1.0);
        for v in cell.iter_mut() {
            *v = (*v / total + 1e-3).ln();
        }
    }
    let scores = CellScores {
        width: cw,
        height: ch,
        classes,
        data: &share,
    };
    match upsampling {
        Upsampling::Bilinear => bilinear_argmax(&scores, w, h),
        Upsampling::JointBilateral {
            sigma_cells,
            sigma_colour,
            sigma_depth,
        } => {
            let image_cells = crate::image::resize_rgb_area(rgb, cw, ch);
            let depth_cells = depth.map(|d| crate::image::resize_depth_area(d, w, h, cw, ch));
            let guide = Guide {
                image: rgb,
                image_cells: &image_cells,
                depth: depth.zip(depth_cells.as_deref()),
            };
            joint_bilateral_argmax(&scores, &guide, sigma_cells, sigma_colour, sigma_depth)
        }
    }
}

/// Cells per side of the block a pixel draws on (`TAPS × TAPS`, centred on the pixel).
const TAPS: usize = 6;
/// The block starts this many cells before the cell left of / above the pixel.
const BEFORE: isize = TAPS as isize / 2 - 1;

/// Squared colour distances are looked up in steps of this many units².
const RANGE_STEP: u32 = 16;

/// The guide of [`joint_bilateral_argmax`]: the full-resolution image and, optionally, its
/// depth (metres, `≤ 0` = none), each also averaged to the cell grid.
pub(crate) struct Guide<'a> {
    pub image: &'a Rgb,
    pub image_cells: &'a Rgb,
    pub depth: Option<(&'a [f32], &'a [f32])>,
}

/// Joint bilateral upsampling of the cells' logits to the resolution of the guide image.
pub(crate) fn joint_bilateral_argmax(
    cells: &CellScores,
    guide_in: &Guide,
    sigma_cells: f32,
    sigma_colour: f32,
    sigma_depth: f32,
) -> Vec<u8> {
    joint_bilateral(
        cells,
        guide_in,
        sigma_cells,
        sigma_colour,
        sigma_depth,
        None,
    )
}

/// [`joint_bilateral_argmax`], also writing the upsampled class probabilities (`classes` per
/// pixel, in 1/255 steps: 255 = 1) of every pixel whose block has more than one arg-max class
/// into `probs` when given. The other pixels' entries are left as they are: zero in a zeroed
/// buffer, read as one-hot of the returned label. (One byte per probability: a dense `f32`
/// buffer of a 960×540 frame is 16.6 MB, and allocating and writing it cost 8 ms.)
pub(crate) fn joint_bilateral(
    cells: &CellScores,
    guide_in: &Guide,
    sigma_cells: f32,
    sigma_colour: f32,
    sigma_depth: f32,
    probs_out: Option<&mut [u8]>,
) -> Vec<u8> {
    let sigmas = (sigma_cells, sigma_colour, sigma_depth);
    joint_bilateral_on(cells, guide_in, sigmas, probs_out, false)
}

/// [`joint_bilateral`]; `portable` keeps to the general loop (no AVX2, no eight-class
/// accumulator): what the specialised ones must equal bit for bit.
fn joint_bilateral_on(
    cells: &CellScores,
    guide_in: &Guide,
    (sigma_cells, sigma_colour, sigma_depth): (f32, f32, f32),
    probs_out: Option<&mut [u8]>,
    portable: bool,
) -> Vec<u8> {
    let (guide, guide_cells) = (guide_in.image, guide_in.image_cells);
    // Depth weights by |Δd| in millimetres, 0 beyond the table.
    let depth_weight: Vec<f32> = {
        let inv_d = 1.0 / (2.0 * sigma_depth * sigma_depth);
        let n = ((5.0 * sigma_depth * 1000.0).ceil() as usize).clamp(1, 100_000);
        (0..=n)
            .map(|mm| {
                let dd = mm as f32 / 1000.0;
                (-dd * dd * inv_d).exp()
            })
            .collect()
    };
    let (w, h, k) = (cells.width, cells.height, cells.classes);
    let (width, height) = (guide.width, guide.height);
    // Softmax per cell and its arg-max.
    let mut probs = cells.data.to_vec();
    let mut best = vec![0u8; w * h];
    for (p, b) in probs.chunks_exact_mut(k).zip(best.iter_mut()) {
        let m = p.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0.0;
        for v in p.iter_mut() {
            *v = (*v - m).exp();
            sum += *v;
        }
        for v in p.iter_mut() {
            *v /= sum;
        }
        *b = best_class(p.iter().copied()).0 as u8;
    }
    // The TAPS×TAPS block of cells a pixel draws on starts at (floor(u) − BEFORE,
    // floor(v) − BEFORE).
    let taps = |n_out: usize, n_in: usize| -> Vec<(isize, [f32; TAPS])> {
        let inv = 1.0 / (2.0 * sigma_cells * sigma_cells);
        (0..n_out)
            .map(|o| {
                let u = (o as f32 + 0.5) * n_in as f32 / n_out as f32 - 0.5;
                let first = u.floor() as isize - BEFORE;
                let g = std::array::from_fn(|t| {
                    let i = first + t as isize;
                    if i < 0 || i >= n_in as isize {
                        0.0
                    } else {
                        let d = i as f32 - u;
                        (-d * d * inv).exp()
                    }
                });
                (first, g)
            })
            .collect()
    };
    let xs = taps(width, w);
    let ys = taps(height, h);
    // uniform[j·w + i]: the block starting at cell (i − BEFORE, j − BEFORE) has one arg-max
    // class.
    let uniform: Vec<Option<u8>> = (0..h as isize)
        .flat_map(|j| (0..w as isize).map(move |i| (i, j)))
        .map(|(i, j)| {
            let mut class = None;
            for jj in (j - BEFORE).max(0)..=(j + TAPS as isize - 1 - BEFORE).min(h as isize - 1) {
                for ii in (i - BEFORE).max(0)..=(i + TAPS as isize - 1 - BEFORE).min(w as isize - 1)
                {
                    let b = best[jj as usize * w + ii as usize];
                    match class {
                        None => class = Some(b),
                        Some(c) if c != b => return None,
                        Some(_) => {}
                    }
                }
            }
            class
        })
        .collect();
    let inv_r = 1.0 / (2.0 * sigma_colour * sigma_colour);
    let range: Vec<f32> = (0..=3 * 255 * 255 / RANGE_STEP + 1)
        .map(|i| (-((i * RANGE_STEP) as f32) * inv_r).exp())
        .collect();
    let mut out = vec![0u8; width * height];
    let prob_rows: Vec<Option<&mut [u8]>> = match probs_out {
        Some(p) => p.chunks_mut(width * k).map(Some).collect(),
        None => (0..height).map(|_| None).collect(),
    };
    let pass = Pass {
        guide,
        guide_cells,
        depth: guide_in.depth,
        w,
        h,
        k,
        probs: &probs,
        best: &best,
        uniform: &uniform,
        xs: &xs,
        ys: &ys,
        range: &range,
        depth_weight: &depth_weight,
    };
    #[cfg(target_arch = "x86_64")]
    let avx2 = !portable && std::arch::is_x86_feature_detected!("avx2");
    out.par_chunks_exact_mut(width)
        .zip(prob_rows)
        .enumerate()
        .for_each_init(
            || vec![0f32; k],
            |acc, (y, (out_row, prob_row))| {
                // The seed's eight classes get a fixed-size accumulator (one vector register
                // per tap instead of a loop of unknown length); the arithmetic, and so the
                // result, is the same as the general case.
                #[cfg(target_arch = "x86_64")]
                if avx2 {
                    // SAFETY: the CPU has AVX2 (checked above).
                    unsafe { pass.row_avx2(y, out_row, prob_row, acc) };
                    return;
                }
                if k == 8 && !portable {
                    pass.row::<8>(y, out_row, prob_row, acc);
                } else {
                    pass.row::<0>(y, out_row, prob_row, acc);
                }
            },
        );
    out
}

/// What every row of [`joint_bilateral`] reads.
struct Pass<'a> {
    guide: &'a Rgb,
    guide_cells: &'a Rgb,
    depth: Option<(&'a [f32], &'a [f32])>,
    w: usize,
    h: usize,
    k: usize,
    probs: &'a [f32],
    best: &'a [u8],
    uniform: &'a [Option<u8>],
    xs: &'a [(isize, [f32; TAPS])],
    ys: &'a [(isize, [f32; TAPS])],
    range: &'a [f32],
    depth_weight: &'a [f32],
}

impl Pass<'_> {
    /// [`Pass::row`] compiled for AVX2 (an eight-class accumulator is one register; the
    /// rounding of the probabilities an instruction instead of a call). No fused
    /// multiply-add is enabled, so the arithmetic is the portable path's, operation for
    /// operation.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn row_avx2(
        &self,
        y: usize,
        out_row: &mut [u8],
        prob_row: Option<&mut [u8]>,
        acc: &mut [f32],
    ) {
        if self.k == 8 {
            self.row::<8>(y, out_row, prob_row, acc);
        } else {
            self.row::<0>(y, out_row, prob_row, acc);
        }
    }

    /// One output row; `K` is the number of classes when it is known at compile time, 0
    /// otherwise.
    #[inline(always)]
    fn row<const K: usize>(
        &self,
        y: usize,
        out_row: &mut [u8],
        mut prob_row: Option<&mut [u8]>,
        acc: &mut [f32],
    ) {
        let (w, h) = (self.w, self.h);
        let k = if K > 0 { K } else { self.k };
        let acc = &mut acc[..k];
        let probs = self.probs;
        let width = self.guide.width;
        let (y_first, gy) = self.ys[y];
        let row_in = &self.guide.data[y * width * 3..][..width * 3];
        let depth_row = self.depth.map(|(d, dc)| (&d[y * width..][..width], dc));
        for (x, o) in out_row.iter_mut().enumerate() {
            let (x_first, gx) = self.xs[x];
            let centre = (y_first + BEFORE).clamp(0, h as isize - 1) as usize * w
                + (x_first + BEFORE).clamp(0, w as isize - 1) as usize;
            if let Some(c) = self.uniform[centre] {
                *o = c;
                continue;
            }
            let px = &row_in[x * 3..][..3];
            let pd = depth_row.map_or(0.0, |(d, _)| d[x]);
            acc.iter_mut().for_each(|a| *a = 0.0);
            for (tj, &wy) in gy.iter().enumerate() {
                if wy == 0.0 {
                    continue;
                }
                let j = (y_first + tj as isize) as usize;
                for (ti, &wx) in gx.iter().enumerate() {
                    if wx == 0.0 {
                        continue;
                    }
                    let q = j * w + (x_first + ti as isize) as usize;
                    let cq = &self.guide_cells.data[q * 3..][..3];
                    let d2: u32 = (0..3)
                        .map(|t| {
                            let d = i32::from(px[t]) - i32::from(cq[t]);
                            (d * d) as u32
                        })
                        .sum();
                    let mut wgt = wy * wx * self.range[(d2 / RANGE_STEP) as usize];
                    if let Some((_, dc)) = depth_row {
                        let qd = dc[q];
                        if pd > 0.0 && qd > 0.0 {
                            let mm = ((pd - qd).abs() * 1000.0) as usize;
                            wgt *= self.depth_weight.get(mm).copied().unwrap_or(0.0);
                        }
                    }
                    // A zero weight adds exactly nothing (the probabilities are finite).
                    if wgt == 0.0 {
                        continue;
                    }
                    for (a, &p) in acc.iter_mut().zip(&probs[q * k..][..k]) {
                        *a += wgt * p;
                    }
                }
            }
            // [`best_class`] written out: this runs once per pixel, and through the
            // helper it measured 1–3 ms slower per frame.
            let mut arg = (0usize, f32::NEG_INFINITY);
            for (c, &a) in acc.iter().enumerate() {
                if a > arg.1 {
                    arg = (c, a);
                }
            }
            // All weights can underflow for a colour unlike every neighbour:
            // fall back to the centre cell's class.
            *o = if arg.1 > 0.0 {
                arg.0 as u8
            } else {
                self.best[centre]
            };
            if let Some(prob_row) = prob_row.as_deref_mut() {
                let p = &mut prob_row[x * k..][..k];
                let total: f32 = acc.iter().sum();
                let (from, scale) = if total > 0.0 {
                    (&acc[..], 255.0 / total)
                } else {
                    (&probs[centre * k..][..k], 255.0)
                };
                for (v, &a) in p.iter_mut().zip(from) {
                    *v = (a * scale).round() as u8;
                }
            }
        }
    }
}

/// The index and value of the first largest of `scores` (`(0, −∞)` for none): the class a
/// score vector picks, a tie going to the lower class.
#[inline]
pub(crate) fn best_class(scores: impl IntoIterator<Item = f32>) -> (usize, f32) {
    let mut best = (0usize, f32::NEG_INFINITY);
    for (c, v) in scores.into_iter().enumerate() {
        if v > best.1 {
            best = (c, v);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The law: the specialised pixel loops (AVX2, eight classes) give the portable loop's
    /// labels and probabilities exactly, on random cells, colours and depths (holes too).
    #[test]
    fn specialised_loops_equal_the_portable_one() {
        let mut seed = 0x2545_f491u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for k in [8usize, 5] {
            let (w, h, width, height) = (17, 11, 131, 83);
            let data: Vec<f32> = (0..w * h * k)
                .map(|_| (next() % 1000) as f32 / 100.0 - 5.0)
                .collect();
            let cells = CellScores {
                width: w,
                height: h,
                classes: k,
                data: &data,
            };
            let img = rgb(width, height, |x, y| {
                let base = if (x / 9 + y / 7) % 3 == 0 { 40 } else { 200 };
                let n = ((x * 7919 + y * 104_729 + k) % 24) as u8;
                [base + n, base / 2 + n, 255 - base - n]
            });
            let depth: Vec<f32> = (0..width * height)
                .map(|i| {
                    let r = next() % 50;
                    if r == 0 {
                        0.0
                    } else {
                        1.0 + (i % width) as f32 / 100.0 + r as f32 / 500.0
                    }
                })
                .collect();
            let img_cells = crate::image::resize_rgb_area(&img, w, h);
            let depth_cells = crate::image::resize_depth_area(&depth, width, height, w, h);
            let guide = Guide {
                image: &img,
                image_cells: &img_cells,
                depth: Some((&depth, &depth_cells)),
            };
            let sigmas = (3.0, 8.0, 0.1);
            let mut pa = vec![0u8; width * height * k];
            let mut pb = vec![0u8; width * height * k];
            let a = joint_bilateral_on(&cells, &guide, sigmas, Some(&mut pa), false);
            let b = joint_bilateral_on(&cells, &guide, sigmas, Some(&mut pb), true);
            assert_eq!(a, b, "{k} classes: labels");
            assert_eq!(pa, pb, "{k} classes: probabilities");
            assert!(
                pa.iter().any(|&p| p > 0 && p < 255),
                "no boundary pixel exercised"
            );
        }
    }

    fn rgb(width: usize, height: usize, f: impl Fn(usize, usize) -> [u8; 3]) -> Rgb {
        Rgb {
            width,
            height,
            data: (0..height * width)
                .flat_map(|i| f(i % width, i / width))
                .collect(),
        }
    }

    /// The oracle at one cell per pixel through bilinear upsampling is the truth itself; at
    /// 4×4 pixels per cell, guided by an image whose colour edge is the class edge (inside a
    /// cell), it still finds every pixel.
    #[test]
    fn oracle_of_perfect_cells() {
        let (w, h) = (32, 16);
        let labels: Vec<u8> = (0..w * h).map(|i| u8::from(i % w >= 13)).collect();
        let image = rgb(w, h, |x, _| {
            if x >= 13 {
                [200, 40, 40]
            } else {
                [40, 40, 200]
            }
        });
        let exact = oracle_labels(Upsampling::Bilinear, &image, None, &labels, 2, (w, h));
        assert_eq!(exact, labels);
        let guided = oracle_labels(Upsampling::default(), &image, None, &labels, 2, (8, 4));
        assert_eq!(guided, labels);
    }

    #[test]
    fn bilinear_follows_the_larger_logit() {
        // Two classes on a 1×2 grid: class 0 wins on the left, class 1 on the right.
        let data = [1f32, -1., -1., 1.];
        let cells = CellScores {
            width: 2,
            height: 1,
            classes: 2,
            data: &data,
        };
        let out = bilinear_argmax(&cells, 8, 3);
        for row in out.chunks(8) {
            assert_eq!(row, &[0, 0, 0, 0, 1, 1, 1, 1]);
        }
    }

    /// 8×2 cells of 4×4 pixels saying class 0 for cells 0..3 and class 1 from cell 3 on
    /// (bilinear puts that edge at x = 12), upsampled by the default joint bilateral filter
    /// guided by `guide` (32×8) and `depth`; also the bilinear result.
    fn step_edge(guide: &Rgb, depth: Option<&[f32]>) -> (Vec<u8>, Vec<u8>) {
        let (cw, ch) = (8, 2);
        let guide_cells = crate::image::resize_rgb_area(guide, cw, ch);
        let depth_cells =
            depth.map(|d| crate::image::resize_depth_area(d, guide.width, guide.height, cw, ch));
        let data: Vec<f32> = (0..ch)
            .flat_map(|_| (0..cw).flat_map(|i| if i < 3 { [4.0, -4.0] } else { [-4.0, 4.0] }))
            .collect();
        let cells = CellScores {
            width: cw,
            height: ch,
            classes: 2,
            data: &data,
        };
        let g = Guide {
            image: guide,
            image_cells: &guide_cells,
            depth: depth.zip(depth_cells.as_deref()),
        };
        let Upsampling::JointBilateral {
            sigma_cells,
            sigma_colour,
            sigma_depth,
        } = Upsampling::default()
        else {
            unreachable!("the default is the joint bilateral filter")
        };
        let out = joint_bilateral_argmax(&cells, &g, sigma_cells, sigma_colour, sigma_depth);
        (out, bilinear_argmax(&cells, guide.width, guide.height))
    }

    fn first_of_class_1(labels: &[u8], width: usize) -> Vec<Option<usize>> {
        labels
            .chunks(width)
            .map(|row| row.iter().position(|&l| l == 1))
            .collect()
    }

    #[test]
    fn joint_bilateral_puts_the_boundary_on_the_colour_edge() {
        // Dark left of x = 13, bright from there: cell 3 (pixels 12..16) is mostly bright.
        let edge = 13;
        let guide = rgb(32, 8, |x, _| {
            if x < edge {
                [20, 30, 40]
            } else {
                [220, 200, 180]
            }
        });
        let (out, plain) = step_edge(&guide, None);
        assert_eq!(first_of_class_1(&out, 32), vec![Some(edge); 8]);
        assert_eq!(first_of_class_1(&plain, 32), vec![Some(12); 8]);
    }

    #[test]
    fn depth_separates_what_colour_cannot() {
        // One colour everywhere; the near object (depth 0.5 m) starts at x = 13 in front of
        // the far wall (2 m). Colour alone cannot place the edge; depth puts it on the step.
        let edge = 13;
        let guide = rgb(32, 8, |_, _| [128, 128, 128]);
        let depth: Vec<f32> = (0..32 * 8)
            .map(|i| if i % 32 < edge { 2.0 } else { 0.5 })
            .collect();
        let (out, _) = step_edge(&guide, Some(&depth));
        assert_eq!(first_of_class_1(&out, 32), vec![Some(edge); 8]);
    }

    #[test]
    fn joint_bilateral_keeps_uniform_regions_and_handles_borders() {
        let guide = rgb(24, 12, |x, y| [(x * 10) as u8, (y * 20) as u8, 7]);
        let guide_cells = crate::image::resize_rgb_area(&guide, 6, 3);
        let data: Vec<f32> = (0..18).flat_map(|_| [0.0f32, 2.0, -1.0]).collect();
        let cells = CellScores {
            width: 6,
            height: 3,
            classes: 3,
            data: &data,
        };
        let g = Guide {
            image: &guide,
            image_cells: &guide_cells,
            depth: None,
        };
        let out = joint_bilateral_argmax(&cells, &g, 0.7, 15.0, 0.03);
        assert!(out.iter().all(|&l| l == 1));
    }
}
