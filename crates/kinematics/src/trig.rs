//! Fast, accurate `sin_cos`, `atan2` and `acos` for the FK and IK hot paths.
//!
//! Written by hand because the standard library's versions are out-of-line libm calls
//! (neither inlined nor vectorised, ~18 ns each on the reference machine), and FK needs six
//! `sin_cos` within a 50 ns budget, IK some thirty inverse functions within 500 ns.
//!
//! - `sin_cos`: the classic fdlibm scheme: Cody–Waite reduction by π/2 with a two-part
//!   constant (exact for the quadrant counts joint angles produce), then fdlibm's
//!   degree-13/14 minimax kernels on `[-π/4, π/4]`. Error ≤ 2 ulp for |x| < 1.6·10⁶; larger or
//!   non-finite inputs fall back to the standard library.
//! - `atan2`: octant reduction to `t = min/max ∈ [0, 1]`, then to `|t| ≤ tan(π/8)` by
//!   `(t − 1)/(t + 1)` (one division in all), fdlibm's degree-23 `atan` kernel, and the octant's
//!   offset k·π/4 added as a two-part constant whose high part is exact for every k. Error ≤ 2 ulp; IEEE results for signed zeros;
//!   non-finite or huge (> 10³⁰⁰) inputs fall back to the standard library.
//! - `acos(x) = atan2(√((1 − x)(1 + x)), x)`: the factored form keeps full relative precision
//!   next to ±1, where `1 − x²` would lose half the digits; error ≤ 3 ulp. NaN outside `[-1, 1]`, like std.
//!
//! Every kernel is branch-free (quadrants and octants by bit masks and selects), so the
//! `*_lanes` versions, which run one kernel over an array, compile to SIMD: IK evaluates its
//! inverse functions in batches. FK uses `sin_cos_pd`, the same kernel written in SSE2
//! intrinsics, so that its three vectors of (θ, θ') pairs stay in registers for the closed
//! form. Results are bit-for-bit the same in the scalar, lane and SSE2 versions (tested);
//! `sin_cos_pd::<true>`, FK's kernel on CPUs with FMA, fuses the multiply–adds and so
//! differs in the last bit, with the same ≤ 2 ulp (tested).

const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
// π/2 = PIO2_HI + PIO2_LO, PIO2_HI with 33 significant bits so that k·PIO2_HI is exact.
#[allow(clippy::excessive_precision)]
pub(crate) const PIO2_HI: f64 = 1.570_796_326_734_125_614_17;
#[allow(clippy::excessive_precision)]
pub(crate) const PIO2_LO: f64 = 6.077_100_506_506_192_249_32e-11;

#[allow(clippy::excessive_precision)]
const S1: f64 = -1.666_666_666_666_663_243_48e-01;
#[allow(clippy::excessive_precision)]
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
#[allow(clippy::excessive_precision)]
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
#[allow(clippy::excessive_precision)]
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
#[allow(clippy::excessive_precision)]
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
#[allow(clippy::excessive_precision)]
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

#[allow(clippy::excessive_precision)]
const C1: f64 = 4.166_666_666_666_660_190_37e-02;
#[allow(clippy::excessive_precision)]
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
#[allow(clippy::excessive_precision)]
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
#[allow(clippy::excessive_precision)]
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
#[allow(clippy::excessive_precision)]
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
#[allow(clippy::excessive_precision)]
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// Inputs at or beyond this magnitude (and NaN) take the standard library's `sin_cos`.
const SIN_COS_RANGE: f64 = 1.6e6;
/// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits (`f64::round` is a
/// libm call on baseline x86-64).
pub(crate) const SHIFTER: f64 = 6_755_399_441_055_744.0;
const SIGN_BIT: u64 = 1 << 63;

/// Whether [`sin_cos_kernel`] serves `x` (false for NaN).
#[inline(always)]
fn sin_cos_in_range(x: f64) -> bool {
    x.abs() < SIN_COS_RANGE
}

/// The branch-free `sin_cos` kernel; valid (≤ 2 ulp) for finite |x| < [`SIN_COS_RANGE`],
/// garbage (but no panic) elsewhere.
#[inline(always)]
fn sin_cos_kernel(x: f64) -> (f64, f64) {
    let shifted = x * FRAC_2_PI + SHIFTER;
    // The quadrant count k sits in the low mantissa bits, two's complement.
    let quadrant = shifted.to_bits();
    let k = shifted - SHIFTER;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let z = r * r;
    // Estrin's scheme (shorter dependency chains than Horner's; the polynomial tail is
    // ≤ 0.1 of the result, so its rounding order does not show in the result's ulp).
    let z2 = z * z;
    let z4 = z2 * z2;
    let ps = ((S1 + z * S2) + z2 * (S3 + z * S4)) + z4 * (S5 + z * S6);
    let pc = ((C1 + z * C2) + z2 * (C3 + z * C4)) + z4 * (C5 + z * C6);
    let s = r + r * z * ps;
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let c = w + (((1.0 - w) - hz) + z2 * pc);
    // sin(−0) = −0 (the sum above turns it into +0): r's sign bit, which s has anyway
    // for r ≠ 0 (|r·z·ps| < |r|), ORed in.
    let sb = s.to_bits() | (r.to_bits() & SIGN_BIT);
    let cb = c.to_bits();
    // Quadrant selection by bit masks (joint angles hit every quadrant at random, and a
    // mispredicted branch costs more than the polynomial): odd quadrants swap sin and cos
    // (an xor with their difference), sin is negated in quadrants 2 and 3, cos in 1 and 2.
    let swap = 0u64.wrapping_sub(quadrant & 1);
    let d = (sb ^ cb) & swap;
    let sin = sb ^ d ^ ((quadrant & 2) << 62);
    let cos = cb ^ d ^ ((quadrant.wrapping_add(1) & 2) << 62);
    (f64::from_bits(sin), f64::from_bits(cos))
}

/// `(sin x, cos x)`, fast; see the module documentation for accuracy.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !sin_cos_in_range(x) {
        return std_sin_cos(x);
    }
    sin_cos_kernel(x)
}

/// `(sin, cos)` of every lane of `x`, as one vectorisable computation; the same values as
/// [`sin_cos`] lane by lane.
#[inline(always)]
pub fn sin_cos_lanes<const N: usize>(x: &[f64; N]) -> ([f64; N], [f64; N]) {
    let mut sin = [0.0; N];
    let mut cos = [0.0; N];
    let mut wild = false;
    for i in 0..N {
        (sin[i], cos[i]) = sin_cos_kernel(x[i]);
        wild |= !sin_cos_in_range(x[i]);
    }
    if wild {
        cold_sin_cos_fixup(x, &mut sin, &mut cos);
    }
    (sin, cos)
}

/// The standard library's `sin_cos`, out of line: LLVM treats the libm call as pure and
/// would otherwise evaluate it speculatively ahead of the range test.
#[cold]
#[inline(never)]
fn std_sin_cos(x: f64) -> (f64, f64) {
    x.sin_cos()
}

#[cold]
#[inline(never)]
fn cold_sin_cos_fixup<const N: usize>(x: &[f64; N], sin: &mut [f64; N], cos: &mut [f64; N]) {
    for i in 0..N {
        if !sin_cos_in_range(x[i]) {
            (sin[i], cos[i]) = x[i].sin_cos();
        }
    }
}

/// `a·b + c` on SSE2 vectors: one fused multiply–add with `FUSED`, else a product and a sum
/// (rounded twice). `a·b − c` and `c − a·b` are this with `c` or `a` negated: negation is
/// exact, so the result is bit for bit a subtraction's (or `fmsub`'s, `fnmadd`'s).
///
/// # Safety
/// With `FUSED` the CPU must have FMA (the caller is compiled for it and runs only there).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn madd_pd<const FUSED: bool>(
    a: std::arch::x86_64::__m128d,
    b: std::arch::x86_64::__m128d,
    c: std::arch::x86_64::__m128d,
) -> std::arch::x86_64::__m128d {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is the x86-64 baseline; FMA is the caller's contract.
    unsafe {
        if FUSED {
            _mm_fmadd_pd(a, b, c)
        } else {
            _mm_add_pd(_mm_mul_pd(a, b), c)
        }
    }
}

/// [`sin_cos_kernel`] on the two lanes of an SSE2 vector, written with the intrinsics so
/// that FK can keep its trig values in registers; with whether both lanes are in the
/// kernel's range.
///
/// Without `FUSED`: the same operations in the same order as the scalar kernel (IEEE sums
/// commute, so the operand order inside a sum does not change a bit), so the same values bit
/// for bit. With `FUSED`: the reduction's low step, the polynomials and the final sums each
/// as one `vfmadd` (Rust never contracts `a·b + c` by itself); the values differ in the last
/// bit (the fused steps round once instead of twice), the accuracy is the same, ≤ 2 ulp
/// (tested).
///
/// # Safety
/// With `FUSED` the CPU must have FMA.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) unsafe fn sin_cos_pd<const FUSED: bool>(
    x: std::arch::x86_64::__m128d,
) -> (std::arch::x86_64::__m128d, std::arch::x86_64::__m128d, bool) {
    use std::arch::x86_64::*;
    // SAFETY (the closure's): FMA only with `FUSED`, this function's contract.
    let madd = |a, b, c| unsafe { madd_pd::<FUSED>(a, b, c) };
    // SAFETY: SSE2 is the x86-64 baseline, FMA (only with `FUSED`) the caller's contract;
    // the intrinsics only compute on registers (no memory access).
    unsafe {
        let k2 = |v: f64| _mm_set1_pd(v);
        // A fused x·(2/π) + 1.5·2⁵² may round to the other neighbour of x·(2/π) at a
        // quadrant boundary; the reduced argument then lies a rounding error outside
        // [−π/4, π/4], where the kernels are still accurate.
        let shifted = madd(x, k2(FRAC_2_PI), k2(SHIFTER));
        let quadrant = _mm_castpd_si128(shifted);
        let k = _mm_sub_pd(shifted, k2(SHIFTER));
        // k·PIO2_HI is exact, so the first step is the same value fused or not.
        let r = madd(k, k2(-PIO2_LO), madd(k, k2(-PIO2_HI), x));
        let z = _mm_mul_pd(r, r);
        let z2 = _mm_mul_pd(z, z);
        let z4 = _mm_mul_pd(z2, z2);
        let poly = |c: [f64; 6]| {
            let p01 = madd(z, k2(c[1]), k2(c[0]));
            let p23 = madd(z, k2(c[3]), k2(c[2]));
            let p45 = madd(z, k2(c[5]), k2(c[4]));
            madd(z4, p45, madd(z2, p23, p01))
        };
        let ps = poly([S1, S2, S3, S4, S5, S6]);
        let pc = poly([C1, C2, C3, C4, C5, C6]);
        let s = madd(_mm_mul_pd(r, z), ps, r);
        let hz = _mm_mul_pd(k2(0.5), z);
        let w = _mm_sub_pd(k2(1.0), hz);
        let c = _mm_add_pd(w, madd(z2, pc, _mm_sub_pd(_mm_sub_pd(k2(1.0), w), hz)));
        let (sin, cos) = select_quadrant(s, c, r, quadrant);
        (sin, cos, sin_cos_pd_in_range(x))
    }
}

/// The quadrant selection of [`sin_cos_pd`]: sign of zero, swap and negations by masks.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn select_quadrant(
    s: std::arch::x86_64::__m128d,
    c: std::arch::x86_64::__m128d,
    r: std::arch::x86_64::__m128d,
    quadrant: std::arch::x86_64::__m128i,
) -> (std::arch::x86_64::__m128d, std::arch::x86_64::__m128d) {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is part of the x86-64 baseline, so every CPU this code runs on has it;
    // the intrinsics only compute on registers (no memory access).
    unsafe {
        let sign = _mm_castpd_si128(_mm_set1_pd(-0.0));
        let sb = _mm_or_si128(
            _mm_castpd_si128(s),
            _mm_and_si128(_mm_castpd_si128(r), sign),
        );
        let cb = _mm_castpd_si128(c);
        let one = _mm_set1_epi64x(1);
        let two = _mm_set1_epi64x(2);
        let swap = _mm_sub_epi64(_mm_setzero_si128(), _mm_and_si128(quadrant, one));
        let d = _mm_and_si128(_mm_xor_si128(sb, cb), swap);
        let sin = _mm_xor_si128(
            _mm_xor_si128(sb, d),
            _mm_slli_epi64::<62>(_mm_and_si128(quadrant, two)),
        );
        let cos = _mm_xor_si128(
            _mm_xor_si128(cb, d),
            _mm_slli_epi64::<62>(_mm_and_si128(_mm_add_epi64(quadrant, one), two)),
        );
        (_mm_castsi128_pd(sin), _mm_castsi128_pd(cos))
    }
}

/// Whether both lanes of `x` are in the `sin_cos` kernel's range (false for NaN).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn sin_cos_pd_in_range(x: std::arch::x86_64::__m128d) -> bool {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is part of the x86-64 baseline, so every CPU this code runs on has it;
    // the intrinsics only compute on registers (no memory access).
    unsafe {
        let abs = _mm_andnot_pd(_mm_set1_pd(-0.0), x);
        _mm_movemask_pd(_mm_cmplt_pd(abs, _mm_set1_pd(SIN_COS_RANGE))) == 3
    }
}

// fdlibm s_atan.c: atan(t) = t − t·(t²·P(t²)) on |t| ≤ 7/16, error < 2⁻⁵⁸ relative.
#[allow(clippy::excessive_precision)]
const AT: [f64; 11] = [
    3.333_333_333_333_293_180_27e-01,
    -1.999_999_999_987_648_324_76e-01,
    1.428_571_427_250_346_637_11e-01,
    -1.111_111_040_546_235_578_80e-01,
    9.090_887_133_436_506_561_96e-02,
    -7.691_876_205_044_829_994_95e-02,
    6.661_073_137_387_531_206_69e-02,
    -5.833_570_133_790_573_486_45e-02,
    4.976_877_994_615_932_360_17e-02,
    -3.653_157_274_421_691_552_70e-02,
    1.628_582_011_536_578_236_23e-02,
];
// π/4 = PIO4_HI + PIO4_LO, PIO4_HI with 33 significant bits so that k·PIO4_HI is exact for
// the octant counts k = 0..=4: the result's offset k·π/4 carries no rounding error.
const PIO4_HI: f64 = PIO2_HI * 0.5;
const PIO4_LO: f64 = PIO2_LO * 0.5;
/// tan(π/8): above this ratio the argument is reduced by π/4.
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;
/// Beyond this magnitude (and for non-finite inputs) `atan2` takes the standard library
/// (the reduction's `min + max` could overflow).
const ATAN2_RANGE: f64 = 1e300;

#[inline(always)]
fn select(condition: bool, a: f64, b: f64) -> f64 {
    // A bit-mask select: LLVM keeps it branch-free, so lane loops vectorise.
    let mask = 0u64.wrapping_sub(condition as u64);
    f64::from_bits((a.to_bits() & mask) | (b.to_bits() & !mask))
}

/// The branch-free `atan2` kernel; valid (≤ 2 ulp) when both inputs are finite, at most
/// [`ATAN2_RANGE`] in magnitude and not both zero (see [`atan2_in_range`]).
#[inline(always)]
fn atan2_kernel(y: f64, x: f64) -> f64 {
    let ax = x.abs();
    let ay = y.abs();
    let swap = ay > ax;
    // Plain comparisons (not bit masks): LLVM emits min/max for these.
    let lo = if ay > ax { ax } else { ay };
    let hi = if ay > ax { ay } else { ax };
    // atan(lo/hi) with lo/hi ∈ [0, 1]; above tan(π/8) use π/4 + atan((lo − hi)/(lo + hi)).
    let big = lo > TAN_PI_8 * hi;
    let big_one = select(big, 1.0, 0.0);
    // Multiplying by exactly 0 or 1 selects without rounding (the inputs are finite).
    let t = (lo - big_one * hi) / (hi + big_one * lo);
    let z = t * t;
    let w = z * z;
    let w2 = w * w;
    // fdlibm's odd/even split, each half by Estrin's scheme.
    let s1 = z * ((AT[0] + w * AT[2]) + w2 * ((AT[4] + w * AT[6]) + w2 * (AT[8] + w * AT[10])));
    let s2 = w * ((AT[1] + w * AT[3]) + w2 * ((AT[5] + w * AT[7]) + w2 * AT[9]));
    let atan_t = t - t * (s1 + s2);
    // Undo the reductions: |atan2| = k·π/4 ± atan(t), with the octant count k ∈ 0..=4 and
    // the sign from whether the ratio was inverted (`swap`) and x's sign:
    //   x ≥ 0: atan(t), π/4 + atan(t), π/2 − atan(t), π/4 − atan(t)     (swap, big)
    //   x < 0: π − atan(t), 3π/4 − atan(t), π/2 + atan(t), 3π/4 + atan(t)
    // (x = −0 counts as x ≥ 0: it only differs for y = ±0, which takes the fallback.)
    let negative_x = x < 0.0;
    let plus = swap == negative_x;
    let base = select(swap, 2.0, select(negative_x, 4.0, 0.0));
    let sign = select(plus, 0.0, -0.0);
    // ±atan_t and ±big_one by the sign bit.
    let flip = |v: f64| f64::from_bits(v.to_bits() ^ sign.to_bits());
    let k = base + flip(big_one);
    (k * PIO4_HI + (flip(atan_t) + k * PIO4_LO)).copysign(y)
}

/// Whether [`atan2_kernel`] serves `(y, x)`: the larger magnitude is positive and at most
/// [`ATAN2_RANGE`], i.e. not both zero and none infinite or huge. A NaN input may pass: the
/// kernel's ratio then is NaN, so it returns NaN as the standard library does.
#[inline(always)]
fn atan2_in_range(y: f64, x: f64) -> bool {
    let (ax, ay) = (x.abs(), y.abs());
    let hi = if ay > ax { ay } else { ax };
    (hi > 0.0) & (hi <= ATAN2_RANGE)
}

/// `y.atan2(x)`, fast; see the module documentation for accuracy.
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    if !atan2_in_range(y, x) {
        return y.atan2(x);
    }
    atan2_kernel(y, x)
}

/// [`atan2`] of every lane, as one vectorisable computation; the same values lane by lane.
#[inline(always)]
pub fn atan2_lanes<const N: usize>(y: &[f64; N], x: &[f64; N]) -> [f64; N] {
    let mut out = [0.0; N];
    atan2_lanes_into(y, x, &mut out);
    out
}

/// [`atan2_lanes`] writing into `out` (saves the hot paths an array copy).
#[inline(always)]
pub(crate) fn atan2_lanes_into<const N: usize>(y: &[f64; N], x: &[f64; N], out: &mut [f64; N]) {
    let mut wild = false;
    for i in 0..N {
        wild |= !atan2_in_range(y[i], x[i]);
        out[i] = atan2_kernel(y[i], x[i]);
    }
    if wild {
        cold_atan2_fixup(y, x, out);
    }
}

#[cold]
#[inline(never)]
fn cold_atan2_fixup<const N: usize>(y: &[f64; N], x: &[f64; N], out: &mut [f64; N]) {
    for i in 0..N {
        out[i] = atan2(y[i], x[i]);
    }
}

/// `x.acos()`, fast; NaN outside `[-1, 1]`. See the module documentation for accuracy.
#[inline(always)]
pub fn acos(x: f64) -> f64 {
    atan2(((1.0 - x) * (1.0 + x)).sqrt(), x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    /// Distance in units in the last place of `expected` (at least the ulp of the smallest
    /// normal, so that results next to zero are judged absolutely).
    fn ulps(got: f64, expected: f64) -> f64 {
        let ulp = f64::from_bits(expected.abs().max(f64::MIN_POSITIVE).to_bits() + 1)
            - expected.abs().max(f64::MIN_POSITIVE);
        (got - expected).abs() / ulp
    }

    /// A deterministic pseudo-random stream in [0, 1) (SplitMix64), no RNG dependency.
    fn uniform(seed: u64) -> impl Iterator<Item = f64> {
        let mut state = seed;
        std::iter::repeat_with(move || {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as f64 / 2f64.powi(64)
        })
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn sin_cos_matches_std_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for i in -200_000..=200_000 {
            let x = i as f64 * 1.37e-4 + (i as f64 * 0.618).fract() * 1e-5;
            let (s, c) = sin_cos(x);
            let (es, ec) = x.sin_cos();
            worst = worst.max((s - es).abs()).max((c - ec).abs());
        }
        assert!(worst < 4.0 * f64::EPSILON, "worst error {worst:e}");
        for x in [0.0, -0.0, PI, -PI, FRAC_PI_2, 1.0, -1.0, 1e7, -1e9] {
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 1e-15 && (c - x.cos()).abs() < 1e-15,
                "{x}"
            );
        }
        assert!(same(sin_cos(0.0).0, 0.0) && same(sin_cos(-0.0).0, -0.0));
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::NAN).1.is_nan());
        assert!(sin_cos(f64::INFINITY).1.is_nan());
    }

    #[test]
    fn sin_cos_relative_error_over_the_joint_range() {
        // Relative to the result (near the zeros of sin and cos too), |x| ≤ 4π.
        let mut worst: f64 = 0.0;
        for u in uniform(1).take(200_000) {
            let x = (u - 0.5) * 8.0 * PI;
            let (s, c) = sin_cos(x);
            let (es, ec) = x.sin_cos();
            worst = worst.max(ulps(s, es)).max(ulps(c, ec));
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
    }

    /// An SSE2 `sin_cos` kernel: sines, cosines, whether both lanes are in range.
    #[cfg(target_arch = "x86_64")]
    type PdKernel = fn(
        std::arch::x86_64::__m128d,
    ) -> (std::arch::x86_64::__m128d, std::arch::x86_64::__m128d, bool);

    /// `f` (one of the SSE2 kernels) on the lanes `(a, b)`: sines, cosines, in range.
    #[cfg(target_arch = "x86_64")]
    fn pd_lanes(f: PdKernel, a: f64, b: f64) -> ([f64; 2], [f64; 2], bool) {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of the x86-64 baseline; the stores write to local arrays.
        unsafe {
            let (s, c, ok) = f(_mm_setr_pd(a, b));
            let (mut sv, mut cv) = ([0.0; 2], [0.0; 2]);
            _mm_storeu_pd(sv.as_mut_ptr(), s);
            _mm_storeu_pd(cv.as_mut_ptr(), c);
            (sv, cv, ok)
        }
    }

    /// The FMA kernel when the CPU has FMA (the tests of it are skipped where it does not).
    #[cfg(target_arch = "x86_64")]
    fn fma_kernel() -> Option<PdKernel> {
        if !std::arch::is_x86_feature_detected!("fma") {
            return None;
        }
        // SAFETY: the CPU has FMA (just tested).
        Some(|x| unsafe { sin_cos_pd::<true>(x) })
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sse2_kernel_is_the_scalar_function() {
        let xs: Vec<f64> = uniform(5).take(20_000).map(|u| (u - 0.5) * 40.0).collect();
        for pair in xs.chunks_exact(2) {
            // SAFETY: not fused: SSE2 only.
            let (s, c, ok) = pd_lanes(|x| unsafe { sin_cos_pd::<false>(x) }, pair[0], pair[1]);
            assert!(ok);
            for i in 0..2 {
                let (es, ec) = sin_cos(pair[i]);
                assert!(same(s[i], es) && same(c[i], ec), "{}", pair[i]);
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fma_kernel_is_accurate_to_2_ulp() {
        let Some(kernel) = fma_kernel() else {
            return;
        };
        // Relative to std's result over the joint range (|x| ≤ 4π), then out to 1e5.
        let mut worst: f64 = 0.0;
        let mut stream = uniform(6);
        for i in 0..200_000 {
            let scale = if i % 4 == 0 { 2e5 } else { 8.0 * PI };
            let a = (stream.next().unwrap() - 0.5) * scale;
            let b = (stream.next().unwrap() - 0.5) * scale;
            let (s, c, ok) = pd_lanes(kernel, a, b);
            assert!(ok, "{a} {b}");
            for (i, x) in [a, b].into_iter().enumerate() {
                let (es, ec) = x.sin_cos();
                worst = worst.max(ulps(s[i], es)).max(ulps(c[i], ec));
            }
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        // Quadrant boundaries, where the fused reduction may pick the other quadrant. At the
        // multiples of π/2 one result is next to zero, where the two-part π/2 (86 bits)
        // limits the accuracy of both kernels to ~|x|·2⁻⁸⁰ absolute: judged so there.
        let close = |got: f64, expected: f64, x: f64| {
            ulps(got, expected) <= 2.0
                || (expected.abs() < 1e-9 && (got - expected).abs() <= x.abs() * 2f64.powi(-80))
        };
        for k in -64..=64 {
            let x = k as f64 * FRAC_PI_4;
            for x in [x, x.next_up(), x.next_down()] {
                let (s, c, _) = pd_lanes(kernel, x, -x);
                for (i, x) in [x, -x].into_iter().enumerate() {
                    let (es, ec) = x.sin_cos();
                    assert!(
                        close(s[i], es, x) && close(c[i], ec, x),
                        "{x}: ({}, {}), std ({es}, {ec})",
                        s[i],
                        c[i]
                    );
                }
            }
        }
        // Signed zeros; out-of-range lanes are flagged.
        let (s, c, ok) = pd_lanes(kernel, 0.0, -0.0);
        assert!(ok && same(s[0], 0.0) && same(s[1], -0.0) && c == [1.0, 1.0]);
        for wild in [f64::NAN, f64::INFINITY, -f64::INFINITY, 1.6e6, -1e9] {
            assert!(!pd_lanes(kernel, 1.0, wild).2 && !pd_lanes(kernel, wild, 1.0).2);
        }
    }

    #[test]
    fn lanes_are_the_scalar_functions() {
        let xs: Vec<f64> = uniform(2).take(4096).map(|u| (u - 0.5) * 40.0).collect();
        for chunk in xs.chunks_exact(16) {
            let x: [f64; 8] = chunk[..8].try_into().unwrap();
            let y: [f64; 8] = chunk[8..].try_into().unwrap();
            let (s, c) = sin_cos_lanes(&x);
            let a = atan2_lanes(&y, &x);
            for i in 0..8 {
                let (es, ec) = sin_cos(x[i]);
                assert!(same(s[i], es) && same(c[i], ec), "{}", x[i]);
                assert!(same(a[i], atan2(y[i], x[i])), "{} {}", y[i], x[i]);
            }
        }
        // Lanes that need the fallback, mixed with ordinary ones.
        let x = [1.0, f64::NAN, 2e6, -0.0, f64::INFINITY, -3.0];
        let (s, c) = sin_cos_lanes(&x);
        for i in 0..6 {
            let (es, ec) = x[i].sin_cos();
            assert!(same(s[i], es) || (s[i] - es).abs() < 1e-15, "{}", x[i]);
            assert!(same(c[i], ec) || (c[i] - ec).abs() < 1e-15, "{}", x[i]);
        }
        let y = [1.0, 2.0, f64::NAN, 1e301, f64::NEG_INFINITY, -0.0];
        let a = atan2_lanes(&y, &x);
        for i in 0..6 {
            let e = y[i].atan2(x[i]);
            assert!(same(a[i], e) || ulps(a[i], e) <= 2.0, "{} {}", y[i], x[i]);
        }
    }

    #[test]
    fn atan2_matches_std_to_2_ulp_everywhere() {
        let mut worst: f64 = 0.0;
        let mut stream = uniform(3);
        // Directions all round the circle at many scales, and ratios spanning 2^±60.
        for _ in 0..200_000 {
            let angle = (stream.next().unwrap() - 0.5) * 2.0 * PI;
            let scale = 2f64.powf((stream.next().unwrap() - 0.5) * 40.0);
            let (y, x) = (angle.sin() * scale, angle.cos() * scale);
            worst = worst.max(ulps(atan2(y, x), y.atan2(x)));
            let ratio = 2f64.powf((stream.next().unwrap() - 0.5) * 120.0);
            let sx = if stream.next().unwrap() < 0.5 {
                -1.0
            } else {
                1.0
            };
            let sy = if stream.next().unwrap() < 0.5 {
                -1.0
            } else {
                1.0
            };
            let (y, x) = (sy * ratio, sx * 1.0);
            worst = worst.max(ulps(atan2(y, x), y.atan2(x)));
            worst = worst.max(ulps(atan2(x, y), x.atan2(y)));
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
    }

    #[test]
    fn atan2_special_values_are_ieee() {
        let specials = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            PI,
            -PI,
            1e-310,
            -1e-310,
            1e300,
            -1e300,
            1e305,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for y in specials {
            for x in specials {
                let (got, expected) = (atan2(y, x), y.atan2(x));
                assert!(
                    same(got, expected) || ulps(got, expected) <= 2.0,
                    "atan2({y}, {x}) = {got}, std {expected}"
                );
                // Signed zeros and the exact quadrant values.
                if expected == 0.0 || expected.abs() == PI || expected.abs() == FRAC_PI_2 {
                    assert!(
                        same(got, expected),
                        "atan2({y}, {x}) = {got}, std {expected}"
                    );
                }
            }
        }
        assert_eq!(atan2(1.0, 1.0), FRAC_PI_4);
        assert!(ulps(atan2(-1.0, -1.0), -3.0 * FRAC_PI_4) <= 1.0);
    }

    #[test]
    fn acos_matches_std_over_the_whole_domain() {
        let mut worst: f64 = 0.0;
        let mut stream = uniform(4);
        for _ in 0..200_000 {
            let x = stream.next().unwrap() * 2.0 - 1.0;
            // Next to ±1, where acos is steep: 1 − 2^−k.
            let near = 1.0 - 2f64.powf(-stream.next().unwrap() * 52.0);
            for x in [x, near, -near] {
                let e = ulps(acos(x), x.acos());
                assert!(
                    e <= 3.0,
                    "acos({x:e}) = {:e}, std {:e}: {e} ulp",
                    acos(x),
                    x.acos()
                );
                worst = worst.max(e);
            }
        }
        assert!(worst <= 3.0, "worst {worst} ulp");
        assert!(same(acos(1.0), 0.0));
        assert!(same(acos(-1.0), PI));
        assert!(same(acos(0.0), FRAC_PI_2) && same(acos(-0.0), FRAC_PI_2));
        let just_above = f64::from_bits(1f64.to_bits() + 1);
        for x in [just_above, -just_above, 2.0, -7.0, f64::INFINITY, f64::NAN] {
            assert!(acos(x).is_nan(), "acos({x}) = {}", acos(x));
        }
    }
}
