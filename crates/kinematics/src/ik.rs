//! Complete analytic inverse kinematics of the UR family.
//!
//! The solver works on the flange pose `T = base_from_tcp · tcp_from_flange` and never inverts
//! a matrix: with `W = (Rz(θ1)·Rx(π/2))ᵀ·R` the wrist angles come out of single rows of `R`,
//! and θ2–θ4 from a planar 3R arm. Branches: 2 (shoulder, θ1) × 2 (wrist, θ5) × 2 (elbow, θ3).
//!
//! Every `acos` argument that rounding pushed past ±1 by less than [`CLAMP_TOLERANCE`] is
//! clamped instead of dropped: this is what keeps the solutions at θ3 = 0, θ5 = ±90° and the
//! other ordinary-but-special configurations where less careful solvers lose them. Every
//! candidate is then checked by the closed-form FK and dropped if it misses the pose by more
//! than [`CHECK_POSITION_TOLERANCE`] / [`CHECK_ROTATION_TOLERANCE`]; duplicates (merged
//! branches at singularities) are removed.
//!
//! Singularities: when `|sin θ5| < WRIST_SINGULAR_EPS` θ6 is undetermined (only θ234 ± θ6 is)
//! and is held at the reference value; when the wrist centre is on the base axis θ1 is held at
//! the reference value. Such solutions carry [`Singularity`] flags; none is ever NaN.

use std::f64::consts::{PI, TAU};

use glam::{DMat3, DVec3};

use crate::arm::{Arm, Trig, flange_rotation, flange_translation};
use crate::model::Joints;
use crate::pose::Pose;
use crate::trig::{PIO2_HI, PIO2_LO, SHIFTER, atan2, atan2_lanes_into, sin_cos};

/// How far past ±1 an `acos` argument may be and still count as ±1.
pub const CLAMP_TOLERANCE: f64 = 1e-10;
/// FK check: largest accepted position miss, metres.
pub const CHECK_POSITION_TOLERANCE: f64 = 1e-6;
/// FK check: largest accepted rotation-matrix entry miss.
pub const CHECK_ROTATION_TOLERANCE: f64 = 1e-6;
/// Below this `|sin θ5|` the wrist is singular and θ6 is held at the reference.
pub const WRIST_SINGULAR_EPS: f64 = 1e-9;
/// Two solutions closer than this in every joint (mod 2π) are one.
const DUPLICATE_EPS: f64 = 1e-9;

/// Which singularities a solution sits at.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Singularity {
    /// sin θ5 ≈ 0: θ6 was held at the reference value.
    pub wrist: bool,
    /// The two θ1 branches meet (or the wrist centre is on the base axis: θ1 held).
    pub shoulder: bool,
    /// θ3 ≈ 0 or π: the two elbow branches meet.
    pub elbow: bool,
}

impl Singularity {
    /// Whether any flag is set.
    pub fn any(&self) -> bool {
        self.wrist || self.shoulder || self.elbow
    }
}

/// One IK solution: joints in `(−π, π]`, with the branch it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkSolution {
    /// The joint angles, each in `(−π, π]`.
    pub joints: Joints,
    /// Branch signs: shoulder (θ1), wrist (θ5), elbow (θ3); each 0 or 1.
    pub branch: [u8; 3],
    /// Singularity flags.
    pub singular: Singularity,
}

/// Up to 8 solutions without allocation.
#[derive(Clone, Copy, Debug)]
pub struct IkSolutions {
    len: usize,
    items: [IkSolution; 8],
}

impl IkSolutions {
    const EMPTY_ITEM: IkSolution = IkSolution {
        joints: [0.0; 6],
        branch: [0; 3],
        singular: Singularity {
            wrist: false,
            shoulder: false,
            elbow: false,
        },
    };

    fn new() -> Self {
        IkSolutions {
            len: 0,
            items: [Self::EMPTY_ITEM; 8],
        }
    }

    /// Appends `s` unless it duplicates a solution already held. Only singular solutions
    /// can duplicate: two branches give the same joints (mod 2π, within `DUPLICATE_EPS`)
    /// only where they merge, i.e. where the θ1 pair, θ5 pair or θ3 pair coincide — and
    /// then the corresponding flag is set on both (`|sin φ|`, `|sin θ5|`, `|sin θ3|` below
    /// `DUPLICATE_EPS`, far inside each flag's threshold). So a solution without flags is
    /// appended without the comparisons.
    #[inline(always)]
    fn push_unique(&mut self, s: IkSolution) {
        if !s.singular.any() {
            self.items[self.len] = s;
            self.len += 1;
            return;
        }
        let dup = self.items[..self.len].iter().any(|o| {
            o.joints
                .iter()
                .zip(&s.joints)
                .all(|(a, b)| wrap_angle(a - b).abs() < DUPLICATE_EPS)
        });
        if !dup && self.len < 8 {
            self.items[self.len] = s;
            self.len += 1;
        }
    }
}

impl std::ops::Deref for IkSolutions {
    type Target = [IkSolution];
    fn deref(&self) -> &[IkSolution] {
        &self.items[..self.len]
    }
}

/// Wraps an angle into `(−π, π]`.
#[inline]
pub fn wrap_angle(x: f64) -> f64 {
    // `%` is a libm call (fmod) and the identity below 2π: skip it there.
    let mut y = if x.abs() < TAU { x } else { x % TAU };
    if y > PI {
        y -= TAU;
    } else if y <= -PI {
        y += TAU;
    }
    y
}

#[inline]
fn clamp_unit(x: f64) -> Option<f64> {
    if x.abs() <= 1.0 {
        Some(x)
    } else if x.abs() <= 1.0 + CLAMP_TOLERANCE {
        Some(x.signum())
    } else {
        None
    }
}

impl Arm {
    /// All IK solutions for `base_from_tcp`, joints in `(−π, π]`; θ6 (wrist singularity) and
    /// θ1 (wrist centre on the base axis) are held at `reference` where undetermined.
    ///
    /// Small and inlinable on purpose: the 456-byte result is then built in the caller's
    /// frame instead of being copied out; the solver itself is out of line.
    #[inline]
    pub fn ik(&self, base_from_tcp: &Pose, reference: &Joints) -> IkSolutions {
        let target = self.flange_of(base_from_tcp);
        let mut sols = IkSolutions::new();
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { solve_flange_avx2(self, &target, reference, &mut sols) };
            return sols;
        }
        solve_flange_baseline(self, &target, reference, &mut sols);
        sols
    }

    /// All solutions and every 2π-equivalent of them inside the position limits.
    pub fn ik_in_limits(&self, base_from_tcp: &Pose, reference: &Joints) -> Vec<Joints> {
        let mut out = Vec::new();
        for s in self.ik(base_from_tcp, reference).iter() {
            equivalents_in_limits(&s.joints, &self.model.position_limits, &mut out);
        }
        out
    }

    /// Every solution mapped to its 2π-equivalent closest to `reference` inside the limits,
    /// sorted by Euclidean joint distance to `reference` (closest first).
    pub fn ik_sorted_near(&self, base_from_tcp: &Pose, reference: &Joints) -> Vec<Joints> {
        let mut out: Vec<(f64, Joints)> = self
            .ik(base_from_tcp, reference)
            .iter()
            .filter_map(|s| nearest_equivalent(&s.joints, reference, &self.model.position_limits))
            .map(|q| (joint_distance(&q, reference), q))
            .collect();
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out.into_iter().map(|(_, q)| q).collect()
    }

    /// The solution closest to `reference` within the limits (continuity along a path, goals).
    pub fn ik_nearest(&self, base_from_tcp: &Pose, reference: &Joints) -> Option<Joints> {
        self.ik_sorted_near(base_from_tcp, reference)
            .into_iter()
            .next()
    }
}

/// Euclidean distance between two joint vectors, radians.
pub fn joint_distance(a: &Joints, b: &Joints) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// The 2π-equivalent of `q` closest to `reference`, joint by joint, inside `limits`.
pub fn nearest_equivalent(
    q: &Joints,
    reference: &Joints,
    limits: &[[f64; 2]; 6],
) -> Option<Joints> {
    let mut out = [0.0; 6];
    for i in 0..6 {
        let [lo, hi] = limits[i];
        let k = ((reference[i] - q[i]) / TAU).round();
        let mut best: Option<f64> = None;
        for dk in [0.0, -1.0, 1.0, -2.0, 2.0] {
            let v = q[i] + (k + dk) * TAU;
            if v >= lo && v <= hi {
                let better =
                    best.is_none_or(|b| (v - reference[i]).abs() < (b - reference[i]).abs());
                if better {
                    best = Some(v);
                }
            }
        }
        out[i] = best?;
    }
    Some(out)
}

/// Pushes every combination of 2π-equivalents of `q` that lies inside `limits`.
pub fn equivalents_in_limits(q: &Joints, limits: &[[f64; 2]; 6], out: &mut Vec<Joints>) {
    let mut options: [Vec<f64>; 6] = Default::default();
    for i in 0..6 {
        let [lo, hi] = limits[i];
        let base = wrap_angle(q[i]);
        let kmin = ((lo - base) / TAU).ceil() as i64;
        let kmax = ((hi - base) / TAU).floor() as i64;
        for k in kmin..=kmax {
            options[i].push(base + k as f64 * TAU);
        }
        if options[i].is_empty() {
            return;
        }
    }
    let mut idx = [0usize; 6];
    loop {
        out.push(std::array::from_fn(|i| options[i][idx[i]]));
        let mut j = 0;
        loop {
            idx[j] += 1;
            if idx[j] < options[j].len() {
                break;
            }
            idx[j] = 0;
            j += 1;
            if j == 6 {
                return;
            }
        }
    }
}

/// Lanes of the batched `atan2`: per shoulder branch θ1, |θ5|, and θ6 and θ234 of its first
/// wrist branch (the second one's are π further on: its (c6, s6) and (c234, s234) are the
/// first one's negated); per wrist branch |θ3|; per candidate θ2. θ4 = θ234 − θ2 − θ3 needs
/// no lane of its own. 20 lanes: five AVX2 vectors.
const ANGLE_Q1: usize = 0;
const ANGLE_Q5: usize = 2;
const ANGLE_Q6: usize = 4;
const ANGLE_Q234: usize = 6;
const ANGLE_Q3: usize = 8;
const ANGLE_Q2: usize = 12;
const ANGLE_LANES: usize = 20;

/// [`solve_flange`] for the baseline target (SSE2 on x86-64).
#[inline(never)]
fn solve_flange_baseline(arm: &Arm, t: &Pose, reference: &Joints, sols: &mut IkSolutions) {
    solve_flange(arm, t, reference, sols)
}

/// [`solve_flange`] compiled for AVX2 (wider lanes, three-operand instructions; the same
/// results bit for bit: no FMA contraction).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn solve_flange_avx2(arm: &Arm, t: &Pose, reference: &Joints, sols: &mut IkSolutions) {
    solve_flange(arm, t, reference, sols)
}

/// The solver in stages, none with a transcendental call: the shoulder branches (scalar),
/// the four wrist branches as lanes (θ6, θ234, cos θ3; a failed test marks a lane dead
/// rather than branching), the FK check's rotation per wrist branch (the elbow does not
/// move it), the eight elbow candidates as lanes with the position check, then the angles
/// from one batched `atan2` of 20 lanes (see [`ANGLE_LANES`]) and θ4 = θ234 − θ2 − θ3.
/// Nothing is computed twice: θ1, θ5, θ6 and θ234 per shoulder branch (the second wrist
/// branch's θ6 and θ234 are π on), θ3 per wrist branch.
#[inline(always)]
fn solve_flange(arm: &Arm, t: &Pose, reference: &Joints, sols: &mut IkSolutions) {
    let dh = &arm.model.dh;
    let r = t.rotation;
    // Rows of R.
    let row0 = DVec3::new(r.x_axis.x, r.y_axis.x, r.z_axis.x);
    let row1 = DVec3::new(r.x_axis.y, r.y_axis.y, r.z_axis.y);
    let row2 = DVec3::new(r.x_axis.z, r.y_axis.z, r.z_axis.z);
    let p = t.translation;
    let z6 = r.z_axis;
    let p05 = p - z6 * dh.d6;

    // θ1: p05x·s1 − p05y·c1 = d4.
    let rxy = (p05.x * p05.x + p05.y * p05.y).sqrt();
    let mut shoulder_options: [(f64, f64, bool); 2] = [(0.0, 0.0, false); 2];
    let n_shoulder;
    if rxy < 1e-12 {
        if dh.d4.abs() > 1e-12 {
            return;
        }
        let (s, c) = sin_cos(reference[0]);
        shoulder_options[0] = (s, c, true);
        n_shoulder = 1;
    } else {
        let Some(cphi) = clamp_unit(dh.d4 / rxy) else {
            return;
        };
        let sphi = ((1.0 - cphi) * (1.0 + cphi)).max(0.0).sqrt();
        let inv_rxy = 1.0 / rxy;
        let cpsi = p05.x * inv_rxy;
        let spsi = p05.y * inv_rxy;
        let merged = cphi.abs() > 1.0 - 1e-9;
        for (k, sigma) in [1.0, -1.0].into_iter().enumerate() {
            // θ1 = ψ + π/2 + σφ
            let s1 = cpsi * cphi - sigma * spsi * sphi;
            let c1 = -(spsi * cphi + sigma * cpsi * sphi);
            shoulder_options[k] = (s1, c1, merged);
        }
        n_shoulder = 2;
    }

    // atan2 inputs; unused lanes stay atan2(0, 1).
    let mut angle_y = [0.0; ANGLE_LANES];
    let mut angle_x = [1.0; ANGLE_LANES];
    let yt = p.z - dh.d1;
    // Law of cosines constants (off the dependency chains: a multiplication, not a division).
    let a2a3_sq = dh.a2 * dh.a2 + dh.a3 * dh.a3;
    let inv_2a2a3 = 1.0 / (2.0 * dh.a2 * dh.a3);

    // Per shoulder branch: W = (Rz(θ1)·Rx(π/2))ᵀ·R, rows w0, w1 = row2, w2.
    let mut w0 = [DVec3::X; 2];
    let mut w2 = [DVec3::Z; 2];
    let mut s5_abs = [0.0; 2];
    let mut c5 = [1.0; 2];
    let mut xt = [0.0; 2];
    for (i1, &(s1, c1, _)) in shoulder_options[..n_shoulder].iter().enumerate() {
        w0[i1] = row0 * c1 + row1 * s1;
        w2[i1] = row0 * s1 - row1 * c1;
        // θ5 from W's last row [s5·c6, −s5·s6, c5]: |s5| from the hypotenuse keeps full
        // precision next to the wrist singularity (acos of c5 would lose half the digits).
        // The position condition px·s1 − py·c1 = d4 + d6·c5 holds by construction of θ1.
        s5_abs[i1] = (w2[i1].x * w2[i1].x + w2[i1].y * w2[i1].y).sqrt();
        c5[i1] = w2[i1].z;
        angle_y[ANGLE_Q1 + i1] = s1;
        angle_x[ANGLE_Q1 + i1] = c1;
        angle_y[ANGLE_Q5 + i1] = s5_abs[i1];
        angle_x[ANGLE_Q5 + i1] = c5[i1];
        xt[i1] = c1 * p.x + s1 * p.y;
    }
    let wrist_singular: [bool; 4] = std::array::from_fn(|b| s5_abs[b / 2] < WRIST_SINGULAR_EPS);
    let (s6_ref, c6_ref) = if wrist_singular.iter().any(|&w| w) {
        sin_cos(reference[5])
    } else {
        (0.0, 1.0)
    };

    // Per wrist branch (lane b = 2·i1 + i5), the four as lanes, branch-free: θ6, θ234, the
    // planar 3R's target and cos θ3. A branch that fails a test is marked dead instead.
    let mut live = [false; 4];
    let mut s5 = [0.0; 4];
    let mut s6 = [0.0; 4];
    let mut c6 = [1.0; 4];
    let mut s234 = [0.0; 4];
    let mut c234 = [1.0; 4];
    let mut xp = [1.0; 4];
    let mut yp = [0.0; 4];
    let mut c3 = [1.0; 4];
    let mut s3_abs = [0.0; 4];
    let mut s234_raw = [0.0; 4];
    let mut c234_raw = [1.0; 4];
    for b in 0..4 {
        let i1 = b / 2;
        let sigma5 = if b % 2 == 0 { 1.0 } else { -1.0 };
        let (w0, w2, s5_abs, c5) = (w0[i1], w2[i1], s5_abs[i1], c5[i1]);
        // θ5 = 0 or π exactly: both wrist branches are the same, keep one.
        let mut ok = (i1 < n_shoulder) & ((b % 2 == 0) | (s5_abs != 0.0));
        let singular = wrist_singular[b];
        s5[b] = sigma5 * s5_abs;
        // (c6, s6) = (w2.x, −w2.y)/s5, a unit vector as it stands (|w2.xy| = |s5|); θ6
        // from the unscaled (exact) pair. At the wrist singularity θ6 is the reference.
        let inv = sigma5 / s5_abs;
        s6[b] = if singular { s6_ref } else { -w2.y * inv };
        c6[b] = if singular { c6_ref } else { w2.x * inv };
        // θ234 from W = Rz(θ234)·N.
        let n0 = DVec3::new(c5 * c6[b], -c5 * s6[b], -s5[b]);
        let c234r = w0.dot(n0);
        let s234r = row2.dot(n0);
        let n234 = (c234r * c234r + s234r * s234r).sqrt();
        ok &= n234 >= 1e-12;
        let inv234 = 1.0 / n234;
        s234[b] = s234r * inv234;
        c234[b] = c234r * inv234;
        // θ234 from the unscaled pair (dead branches get finite inputs below); at the wrist
        // singularity θ6 is held, so the second branch's pair is not the first's negated.
        s234_raw[b] = s234r;
        c234_raw[b] = c234r;
        // Planar 3R.
        xp[b] = xt[i1] - dh.d5 * s234[b] + dh.d6 * s5[b] * c234[b];
        yp[b] = yt + dh.d5 * c234[b] + dh.d6 * s5[b] * s234[b];
        // cos θ3, clamped to ±1 when rounding pushed it past by less than CLAMP_TOLERANCE.
        let c = (xp[b] * xp[b] + yp[b] * yp[b] - a2a3_sq) * inv_2a2a3;
        ok &= c.abs() <= 1.0 + CLAMP_TOLERANCE;
        let c = if c > 1.0 { 1.0 } else { c };
        c3[b] = if c < -1.0 { -1.0 } else { c };
        // (1 − c)(1 + c) rather than 1 − c²: full relative precision next to c = ±1.
        s3_abs[b] = ((1.0 - c3[b]) * (1.0 + c3[b])).max(0.0).sqrt();
        live[b] = ok;
    }
    let mut elbow_singular = [false; 4];
    for b in 0..4 {
        // Dead branches: finite atan2 inputs (the defaults), no candidates.
        if live[b] {
            angle_y[ANGLE_Q3 + b] = s3_abs[b];
            angle_x[ANGLE_Q3 + b] = c3[b];
        }
        elbow_singular[b] = s3_abs[b] < 1e-7;
    }
    for i1 in 0..2 {
        // θ6 and θ234 of the first wrist branch; finite inputs where both branches are dead.
        let b = 2 * i1;
        let any_live = live[b] | live[b + 1];
        let six = any_live & !wrist_singular[b];
        angle_y[ANGLE_Q6 + i1] = if six { -w2[i1].y } else { 0.0 };
        angle_x[ANGLE_Q6 + i1] = if six { w2[i1].x } else { 1.0 };
        angle_y[ANGLE_Q234 + i1] = if any_live { s234_raw[b] } else { 0.0 };
        angle_x[ANGLE_Q234 + i1] = if any_live { c234_raw[b] } else { 1.0 };
    }
    // The FK check, rotation part: per wrist branch (the elbow does not move it).
    let mut rotation_ok = [false; 4];
    for b in 0..4 {
        let (s1, c1, _) = shoulder_options[b / 2];
        let trig = Trig {
            s1,
            c1,
            s234: s234[b],
            c234: c234[b],
            s5: s5[b],
            c5: c5[b / 2],
            s6: s6[b],
            c6: c6[b],
            ..Trig::default()
        };
        rotation_ok[b] = live[b] & rotation_matches(&flange_rotation(&trig), &t.rotation);
    }

    // The elbow branches (lane = 2·b + i3) and the position check, as lanes (branch-free:
    // SIMD).
    let mut accepted = [false; 8];
    for lane in 0..8 {
        let (b, i1) = (lane / 2, lane / 4);
        let (s1, c1, _) = shoulder_options[i1];
        let s3 = if lane % 2 == 0 { s3_abs[b] } else { -s3_abs[b] };
        let (c3, xp, yp) = (c3[b], xp[b], yp[b]);
        let k1 = dh.a2 + dh.a3 * c3;
        let k2 = dh.a3 * s3;
        let c2r = xp * k1 + yp * k2;
        let s2r = yp * k1 - xp * k2;
        let n2 = (c2r * c2r + s2r * s2r).sqrt();
        let inv2 = 1.0 / n2;
        let (s2, c2) = (s2r * inv2, c2r * inv2);
        let s23 = s2 * c3 + c2 * s3;
        let c23 = c2 * c3 - s2 * s3;
        let (s234, c234) = (s234[b], c234[b]);
        let trig = Trig {
            s1,
            c1,
            s2,
            c2,
            s23,
            c23,
            s234,
            c234,
            s5: s5[b],
            c5: c5[i1],
            ..Trig::default()
        };
        let miss = flange_translation(dh, &trig) - t.translation;
        let ok = rotation_ok[b]
            & (n2 >= 1e-15)
            & (miss.length_squared() <= CHECK_POSITION_TOLERANCE * CHECK_POSITION_TOLERANCE);
        accepted[lane] = ok;
        // Rejected lanes get finite atan2 inputs (no slow fallback for them).
        angle_y[ANGLE_Q2 + lane] = if ok { s2r } else { 0.0 };
        angle_x[ANGLE_Q2 + lane] = if ok { c2r } else { 1.0 };
    }
    if !accepted.iter().any(|&a| a) {
        return;
    }

    let mut angle = [0.0; ANGLE_LANES];
    atan2_lanes_into(&angle_y, &angle_x, &mut angle);
    // θ6 and θ234 per wrist branch: the second one's π on from the first's, except at the
    // wrist singularity (θ6 held at the reference; θ234 then needs its own atan2, off the
    // hot path).
    let mut q6 = [0.0; 4];
    let mut q234 = [0.0; 4];
    for i1 in 0..2 {
        let (b, b2) = (2 * i1, 2 * i1 + 1);
        let (first6, first234) = (angle[ANGLE_Q6 + i1], angle[ANGLE_Q234 + i1]);
        q234[b] = first234;
        if wrist_singular[b] {
            q6[b] = wrap_angle(reference[5]);
            q6[b2] = q6[b];
            q234[b2] = atan2(s234_raw[b2], c234_raw[b2]);
        } else {
            // atan2 gives [−π, π]: only −π needs wrapping.
            q6[b] = if first6 <= -PI { first6 + TAU } else { first6 };
            q6[b2] = if first6 > 0.0 {
                first6 - PI
            } else {
                first6 + PI
            };
            q234[b2] = first234 + PI;
        }
    }
    // θ4 = θ234 − θ2 − θ3, wrapped into (−π, π], as lanes.
    let mut q4 = [0.0; 8];
    for (lane, q4) in q4.iter_mut().enumerate() {
        let b = lane / 2;
        let q3 = angle[ANGLE_Q3 + b];
        let q3 = if lane % 2 == 0 { q3 } else { -q3 };
        *q4 = wrap_angle_lane(q234[b] - angle[ANGLE_Q2 + lane] - q3);
    }
    for lane in (0..8).filter(|&lane| accepted[lane]) {
        let (i1, i5, i3) = (lane / 4, (lane / 2) % 2, lane % 2);
        let branch = lane / 2;
        let q3 = angle[ANGLE_Q3 + branch];
        let q5 = angle[ANGLE_Q5 + i1];
        sols.push_unique(IkSolution {
            joints: [
                angle[ANGLE_Q1 + i1],
                angle[ANGLE_Q2 + lane],
                if i3 == 0 { q3 } else { -q3 },
                q4[lane],
                if i5 == 0 { q5 } else { -q5 },
                q6[branch],
            ],
            branch: [i1 as u8, i5 as u8, i3 as u8],
            singular: Singularity {
                wrist: wrist_singular[branch],
                shoulder: shoulder_options[i1].2,
                elbow: elbow_singular[branch],
            },
        });
    }
}

/// [`wrap_angle`] for |x| < 10⁶, branch-free (so lane loops vectorise): x − k·2π with the
/// nearest integer k and 2π in two parts (k·2π's high part exact), then the ends of the
/// interval made (−π, π].
#[inline(always)]
fn wrap_angle_lane(x: f64) -> f64 {
    const TAU_HI: f64 = 4.0 * PIO2_HI;
    const TAU_LO: f64 = 4.0 * PIO2_LO;
    let k = (x * (1.0 / TAU) + SHIFTER) - SHIFTER;
    let y = (x - k * TAU_HI) - k * TAU_LO;
    let y = if y <= -PI { y + TAU } else { y };
    if y > PI { y - TAU } else { y }
}

/// Whether the FK rotation `a` is the target's `b` within [`CHECK_ROTATION_TOLERANCE`] in
/// every entry (branch-free).
#[inline(always)]
fn rotation_matches(a: &DMat3, b: &DMat3) -> bool {
    let mut ok = true;
    for v in (*a - *b).to_cols_array() {
        ok &= v.abs() <= CHECK_ROTATION_TOLERANCE;
    }
    ok
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RobotModel;
    use std::f64::consts::FRAC_PI_2;

    fn arm() -> Arm {
        Arm::new(
            RobotModel::ur3(),
            Pose::from_translation(DVec3::new(0.0, 0.0, 0.155)),
        )
    }

    fn contains(sols: &[IkSolution], q: &Joints) -> bool {
        sols.iter().any(|s| {
            s.joints
                .iter()
                .zip(q)
                .all(|(a, b)| wrap_angle(a - b).abs() < 1e-6)
        })
    }

    #[test]
    fn generic_configuration_has_eight_solutions() {
        let a = arm();
        let q = [0.3, -1.2, 0.7, 2.0, -0.4, 1.1];
        let sols = a.ik(&a.fk(&q), &[0.0; 6]);
        assert_eq!(sols.len(), 8);
        assert!(contains(&sols, &q));
        for s in sols.iter() {
            let (dp, da) = a.fk(&s.joints).distance(&a.fk(&q));
            assert!(dp < 1e-9 && da < 1e-9);
            assert!(!s.singular.any());
        }
    }

    #[test]
    fn wrist_singularity_holds_theta6() {
        let a = arm();
        let q = [0.3, -1.2, 0.7, 2.0, 0.0, 1.1];
        let reference = [0.0, 0.0, 0.0, 0.0, 0.0, 0.5];
        let sols = a.ik(&a.fk(&q), &reference);
        assert!(!sols.is_empty());
        for s in sols.iter() {
            assert!(s.joints.iter().all(|v| v.is_finite()));
            let (dp, da) = a.fk(&s.joints).distance(&a.fk(&q));
            assert!(dp < 1e-9 && da < 1e-7, "{dp} {da}");
            if s.singular.wrist {
                assert!((s.joints[5] - 0.5).abs() < 1e-12);
            }
        }
        assert!(sols.iter().any(|s| s.singular.wrist));
    }

    #[test]
    fn elbow_straight_keeps_original() {
        let a = arm();
        let q = [FRAC_PI_2, -0.5, 0.0, 0.3, FRAC_PI_2, 0.0];
        let sols = a.ik(&a.fk(&q), &[0.0; 6]);
        assert!(
            contains(&sols, &q),
            "{:?}",
            sols.iter().map(|s| s.joints).collect::<Vec<_>>()
        );
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_and_baseline_solvers_agree_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let a = arm();
        let mut state = 1u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * TAU
        };
        for k in 0..2000 {
            let mut q: Joints = std::array::from_fn(|_| next());
            if k % 4 == 0 {
                q[4] = 0.0; // wrist singular
            }
            if k % 5 == 0 {
                q[2] = 0.0; // elbow straight
            }
            let target = a.fk(&q) * *a.tcp_from_flange();
            let mut base = IkSolutions::new();
            let mut wide = IkSolutions::new();
            solve_flange_baseline(&a, &target, &q, &mut base);
            // SAFETY: AVX2 is present (checked above).
            unsafe { solve_flange_avx2(&a, &target, &q, &mut wide) };
            assert_eq!(base.len(), wide.len(), "{q:?}");
            for (x, y) in base.iter().zip(wide.iter()) {
                assert_eq!(x.branch, y.branch);
                assert_eq!(x.singular, y.singular);
                assert!(
                    x.joints
                        .iter()
                        .zip(&y.joints)
                        .all(|(u, v)| u.to_bits() == v.to_bits())
                );
            }
        }
    }

    #[test]
    fn non_finite_poses_give_no_solutions() {
        let a = arm();
        let good = a.fk(&[0.3, -1.2, 0.7, 2.0, -0.4, 1.1]);
        let mut nan_translation = good;
        nan_translation.translation.y = f64::NAN;
        let mut nan_rotation = good;
        nan_rotation.rotation.y_axis.x = f64::NAN;
        let mut infinite = good;
        infinite.translation.x = f64::INFINITY;
        for p in [nan_translation, nan_rotation, infinite] {
            assert!(a.ik(&p, &[0.0; 6]).is_empty(), "{p:?}");
        }
    }

    #[test]
    fn unreachable_is_empty() {
        let a = arm();
        let p = Pose::from_translation(DVec3::new(2.0, 0.0, 0.0));
        assert!(a.ik(&p, &[0.0; 6]).is_empty());
    }

    #[test]
    fn equivalents_and_nearest() {
        let limits = [[-TAU, TAU]; 6];
        let mut out = Vec::new();
        equivalents_in_limits(&[0.5, -0.5, 3.0, 0.1, 1.0, -1.0], &limits, &mut out);
        assert_eq!(out.len(), 64);
        let q = nearest_equivalent(
            &[-0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
            &[5.0, 0.0, 0.0, 0.0, 0.0, -6.0],
            &limits,
        )
        .unwrap();
        assert!((q[0] - (-0.5 + TAU)).abs() < 1e-12);
        assert!((q[5] - (-TAU)).abs() < 1e-12);
        // 0.5 + 2π would be closer to 7.0 but lies outside ±2π.
        let q = nearest_equivalent(
            &[0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
            &[7.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            &limits,
        )
        .unwrap();
        assert!((q[0] - 0.5).abs() < 1e-12);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
    }
}
