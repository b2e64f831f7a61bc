//! Photometric augmentation at training time: what a real camera does to a colour image that
//! no renderer does — defocus and motion blur, sensor noise, and the lossy compression of a
//! camera driver or a recorded stream (JPEG, as `image_transport`'s `compressed` topics and
//! most USB cameras deliver).
//!
//! [`Photometric::apply`] works on one interleaved RGB image in place, drawing every choice
//! from the caller's generator (training stays reproducible from its seed). Each effect fires
//! with its own probability:
//!
//! - **blur**: a separable Gaussian, σ drawn up to [`Photometric::max_blur_sigma`] pixels;
//! - **noise**: zero-mean Gaussian per pixel and channel, σ drawn up to
//!   [`Photometric::max_noise_sigma`] counts;
//! - **JPEG**: the lossy half of baseline JPEG — RGB to YCbCr, 4:2:0 chroma subsampling, 8×8
//!   DCT, quantisation with the standard tables (ITU T.81 Annex K) scaled to a quality drawn
//!   from [`Photometric::jpeg_quality`] as libjpeg scales them, and back. The entropy coding
//!   a real encoder adds is lossless, so the pixels are those of an encode–decode round trip
//!   up to rounding; doing only the lossy half keeps the crate free of a codec dependency and
//!   of encoding cost.
//!
//! Colour jitter and gain (brightness, contrast, saturation, per-channel gain) stay in
//! [`crate::train::augment_crop`], which calls this after them.

use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// The photometric augmentation's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Photometric {
    /// Probability of a blur.
    pub blur: f64,
    /// Largest blur σ, pixels (drawn uniformly from 0.3 to this).
    pub max_blur_sigma: f64,
    /// Probability of added sensor noise.
    pub noise: f64,
    /// Largest noise σ, 8-bit counts (drawn uniformly up to this).
    pub max_noise_sigma: f64,
    /// Probability of JPEG compression.
    pub jpeg: f64,
    /// JPEG quality range (1–100), drawn uniformly.
    pub jpeg_quality: (u8, u8),
}

impl Default for Photometric {
    fn default() -> Self {
        Photometric {
            blur: 0.3,
            max_blur_sigma: 1.2,
            noise: 0.3,
            max_noise_sigma: 6.0,
            jpeg: 0.3,
            jpeg_quality: (30, 90),
        }
    }
}

impl Photometric {
    /// Applies the drawn effects to `rgb` (`width × height`, interleaved RGB), in the order
    /// blur, noise, JPEG (as in a camera: optics, sensor, encoder).
    pub fn apply(&self, rgb: &mut [u8], width: usize, height: usize, rng: &mut StdRng) {
        if width == 0 || height == 0 || rgb.len() != 3 * width * height {
            return;
        }
        if rng.random_bool(self.blur.clamp(0.0, 1.0)) {
            let sigma = rng.random_range(0.3..self.max_blur_sigma.max(0.31));
            gaussian_blur(rgb, width, height, sigma as f32);
        }
        if rng.random_bool(self.noise.clamp(0.0, 1.0)) {
            let sigma = rng.random_range(0.0..self.max_noise_sigma.max(1e-3));
            if let Ok(normal) = Normal::new(0.0f32, sigma as f32) {
                for v in rgb.iter_mut() {
                    *v = (f32::from(*v) + normal.sample(rng))
                        .round()
                        .clamp(0.0, 255.0) as u8;
                }
            }
        }
        if rng.random_bool(self.jpeg.clamp(0.0, 1.0)) {
            let (lo, hi) = (
                self.jpeg_quality.0.clamp(1, 100),
                self.jpeg_quality.1.clamp(1, 100),
            );
            let quality = rng.random_range(lo.min(hi)..=hi.max(lo));
            jpeg_round_trip(rgb, width, height, quality);
        }
    }
}

/// A separable Gaussian blur of an interleaved RGB image (edges clamped), radius 3σ.
pub fn gaussian_blur(rgb: &mut [u8], width: usize, height: usize, sigma: f32) {
    let r = (3.0 * sigma).ceil().max(1.0) as isize;
    let mut kernel: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= sum);
    let (w, h) = (width as isize, height as isize);
    let mut tmp = vec![0f32; rgb.len()];
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut acc = 0.0;
                for (k, i) in kernel.iter().zip(-r..=r) {
                    let sx = (x + i).clamp(0, w - 1);
                    acc += k * f32::from(rgb[((y * w + sx) * 3 + c as isize) as usize]);
                }
                tmp[((y * w + x) * 3 + c as isize) as usize] = acc;
            }
        }
    }
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut acc = 0.0;
                for (k, i) in kernel.iter().zip(-r..=r) {
                    let sy = (y + i).clamp(0, h - 1);
                    acc += k * tmp[((sy * w + x) * 3 + c as isize) as usize];
                }
                rgb[((y * w + x) * 3 + c as isize) as usize] = acc.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// ITU T.81 Annex K.1: luminance quantisation table, natural order.
const LUMA_Q: [u16; 64] = [
    16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55, 14, 13, 16, 24, 40, 57, 69, 56,
    14, 17, 22, 29, 51, 87, 80, 62, 18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64, 81, 104, 113,
    92, 49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99,
];

/// ITU T.81 Annex K.2: chrominance quantisation table, natural order.
const CHROMA_Q: [u16; 64] = [
    17, 18, 24, 47, 99, 99, 99, 99, 18, 21, 26, 66, 99, 99, 99, 99, 24, 26, 56, 99, 99, 99, 99, 99,
    47, 66, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99,
    99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99, 99,
];

/// A standard table scaled to `quality` the way libjpeg's `jpeg_quality_scaling` does.
fn scaled_table(base: &[u16; 64], quality: u8) -> [f32; 64] {
    let q = u32::from(quality.clamp(1, 100));
    let scale = if q < 50 { 5000 / q } else { 200 - 2 * q };
    base.map(|b| ((u32::from(b) * scale + 50) / 100).clamp(1, 255) as f32)
}

/// The 8-point DCT-II basis, `c[u][x] = α(u) cos((2x + 1) u π / 16)` with JPEG's scaling.
fn dct_basis() -> [[f32; 8]; 8] {
    let mut c = [[0f32; 8]; 8];
    for (u, row) in c.iter_mut().enumerate() {
        let a = if u == 0 { (0.125f32).sqrt() } else { 0.5 };
        for (x, v) in row.iter_mut().enumerate() {
            *v = a * (((2 * x + 1) as f32 * u as f32 * std::f32::consts::PI) / 16.0).cos();
        }
    }
    c
}

/// Quantises one 8×8 block (level-shifted samples) through the DCT with table `q`, in place.
// Matrix products written with indices read as the formulas they implement.
#[allow(clippy::needless_range_loop)]
fn quantise_block(block: &mut [f32; 64], q: &[f32; 64], c: &[[f32; 8]; 8]) {
    let mut tmp = [0f32; 64];
    // Forward: F = C · B · Cᵀ.
    for u in 0..8 {
        for x in 0..8 {
            tmp[u * 8 + x] = (0..8).map(|y| c[u][y] * block[y * 8 + x]).sum();
        }
    }
    let mut coef = [0f32; 64];
    for u in 0..8 {
        for v in 0..8 {
            let f: f32 = (0..8).map(|x| tmp[u * 8 + x] * c[v][x]).sum();
            let k = u * 8 + v;
            coef[k] = (f / q[k]).round() * q[k];
        }
    }
    // Inverse: B = Cᵀ · F · C.
    for y in 0..8 {
        for v in 0..8 {
            tmp[y * 8 + v] = (0..8).map(|u| c[u][y] * coef[u * 8 + v]).sum();
        }
    }
    for y in 0..8 {
        for x in 0..8 {
            block[y * 8 + x] = (0..8).map(|v| tmp[y * 8 + v] * c[v][x]).sum();
        }
    }
}

/// One plane through 8×8 DCT quantisation (edge blocks padded by repeating the last sample).
fn quantise_plane(plane: &mut [f32], w: usize, h: usize, q: &[f32; 64], c: &[[f32; 8]; 8]) {
    for by in (0..h).step_by(8) {
        for bx in (0..w).step_by(8) {
            let mut block = [0f32; 64];
            for y in 0..8 {
                for x in 0..8 {
                    let (sx, sy) = ((bx + x).min(w - 1), (by + y).min(h - 1));
                    block[y * 8 + x] = plane[sy * w + sx] - 128.0;
                }
            }
            quantise_block(&mut block, q, c);
            for y in 0..8.min(h - by) {
                for x in 0..8.min(w - bx) {
                    plane[(by + y) * w + bx + x] = block[y * 8 + x] + 128.0;
                }
            }
        }
    }
}

/// The lossy half of a baseline JPEG encode–decode at `quality` (see the module docs).
pub fn jpeg_round_trip(rgb: &mut [u8], width: usize, height: usize, quality: u8) {
    let n = width * height;
    if n == 0 || rgb.len() != 3 * n {
        return;
    }
    let c = dct_basis();
    let (lq, cq) = (
        scaled_table(&LUMA_Q, quality),
        scaled_table(&CHROMA_Q, quality),
    );
    // JFIF YCbCr.
    let mut luma = vec![0f32; n];
    let (cw, ch) = (width.div_ceil(2), height.div_ceil(2));
    let mut cb = vec![0f32; cw * ch];
    let mut cr = vec![0f32; cw * ch];
    let mut count = vec![0f32; cw * ch];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let (r, g, b) = (
                f32::from(rgb[3 * i]),
                f32::from(rgb[3 * i + 1]),
                f32::from(rgb[3 * i + 2]),
            );
            luma[i] = 0.299 * r + 0.587 * g + 0.114 * b;
            let j = (y / 2) * cw + x / 2;
            cb[j] += 128.0 - 0.168_736 * r - 0.331_264 * g + 0.5 * b;
            cr[j] += 128.0 + 0.5 * r - 0.418_688 * g - 0.081_312 * b;
            count[j] += 1.0;
        }
    }
    for ((b, r), k) in cb.iter_mut().zip(cr.iter_mut()).zip(&count) {
        *b /= k;
        *r /= k;
    }
    quantise_plane(&mut luma, width, height, &lq, &c);
    quantise_plane(&mut cb, cw, ch, &cq, &c);
    quantise_plane(&mut cr, cw, ch, &cq, &c);
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let j = (y / 2) * cw + x / 2;
            let (l, b, r) = (luma[i], cb[j] - 128.0, cr[j] - 128.0);
            let px = [
                l + 1.402 * r,
                l - 0.344_136 * b - 0.714_136 * r,
                l + 1.772 * b,
            ];
            for (out, v) in rgb[3 * i..3 * i + 3].iter_mut().zip(px) {
                *out = v.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A test picture: a smooth gradient with a sharp-edged square in it.
    fn picture(w: usize, h: usize) -> Vec<u8> {
        let mut rgb = vec![0u8; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let i = 3 * (y * w + x);
                let inside = (8..24).contains(&x) && (8..24).contains(&y);
                rgb[i] = if inside { 230 } else { (4 * x) as u8 };
                rgb[i + 1] = if inside { 120 } else { (3 * y) as u8 };
                rgb[i + 2] = if inside { 20 } else { 90 };
            }
        }
        rgb
    }

    fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| f64::from(x.abs_diff(y)))
            .sum::<f64>()
            / a.len() as f64
    }

    #[test]
    fn jpeg_error_shrinks_with_quality_and_keeps_flat_colour() {
        let (w, h) = (40, 36);
        let orig = picture(w, h);
        let err = |q| {
            let mut p = orig.clone();
            jpeg_round_trip(&mut p, w, h, q);
            mean_abs_diff(&orig, &p)
        };
        let (e10, e50, e95) = (err(10), err(50), err(95));
        assert!(e10 > e50 && e50 > e95, "{e10} {e50} {e95}");
        assert!(e95 < 2.0, "{e95}");
        assert!(e10 > 3.0, "{e10}");
        // A flat image survives any quality within rounding.
        let mut flat = vec![0u8; 3 * 16 * 16];
        flat.chunks_mut(3)
            .for_each(|p| p.copy_from_slice(&[200, 100, 50]));
        let before = flat.clone();
        jpeg_round_trip(&mut flat, 16, 16, 20);
        assert!(mean_abs_diff(&before, &flat) < 2.5);
    }

    #[test]
    fn blur_preserves_the_mean_and_softens_edges() {
        let (w, h) = (32, 32);
        let orig = picture(w, h);
        let mut p = orig.clone();
        gaussian_blur(&mut p, w, h, 1.0);
        let mean = |v: &[u8]| v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
        assert!((mean(&orig) - mean(&p)).abs() < 1.0);
        // The square's edge at x = 8 on row 16, red channel: a step becomes a ramp.
        let red = |v: &[u8], x: usize| v[3 * (16 * w + x)];
        assert!(red(&p, 8) < red(&orig, 8) && red(&p, 7) > red(&orig, 7));
    }

    #[test]
    fn apply_is_deterministic_by_seed_and_off_changes_nothing() {
        let (w, h) = (24, 20);
        let orig = picture(w, h);
        let p = Photometric {
            blur: 1.0,
            noise: 1.0,
            jpeg: 1.0,
            ..Photometric::default()
        };
        let run = |seed| {
            let mut img = orig.clone();
            p.apply(&mut img, w, h, &mut StdRng::seed_from_u64(seed));
            img
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
        assert_ne!(run(3), orig);
        let off = Photometric {
            blur: 0.0,
            noise: 0.0,
            jpeg: 0.0,
            ..Photometric::default()
        };
        let mut img = orig.clone();
        off.apply(&mut img, w, h, &mut StdRng::seed_from_u64(1));
        assert_eq!(img, orig);
        // A buffer of the wrong size is left alone.
        let mut short = vec![7u8; 10];
        p.apply(&mut short, w, h, &mut StdRng::seed_from_u64(1));
        assert_eq!(short, vec![7u8; 10]);
    }
}
