//! [`Arm`]: a [`RobotModel`] with a tool centre point; forward kinematics (closed form for the
//! TCP, DH chain for every joint frame).

use glam::{DMat3, DVec3};

use crate::model::{Dh, Joints, RobotModel};
use crate::pose::Pose;
use crate::trig::sin_cos_lanes;
#[cfg(target_arch = "x86_64")]
use crate::trig::{madd_pd, sin_cos_pd};

/// A UR arm with its tool: the object FK and IK are asked of.
#[derive(Clone, Debug, PartialEq)]
pub struct Arm {
    /// Geometry and limits.
    pub model: RobotModel,
    flange_from_tcp: Pose,
    tcp_from_flange: Pose,
    /// Whether `flange_from_tcp` has a rotation (FK skips the product when not).
    tcp_rotated: bool,
    /// Whether `flange_from_tcp` has an x or y offset (FK folds a z offset into `d6`).
    tcp_lateral: bool,
}

/// Every DH frame of a configuration, in the robot base frame: `frames[0]` is the base
/// (identity), `frames[i]` the frame after joint `i` (`frames[6]` is the flange), plus the TCP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkFrames {
    /// `base_from_frame_i`, i = 0..=6.
    pub frames: [Pose; 7],
    /// `base_from_tcp`.
    pub tcp: Pose,
}

impl Arm {
    /// An arm whose TCP sits at `flange_from_tcp` in the flange frame.
    pub fn new(model: RobotModel, flange_from_tcp: Pose) -> Arm {
        Arm {
            model,
            flange_from_tcp,
            tcp_from_flange: flange_from_tcp.inverse(),
            tcp_rotated: flange_from_tcp.rotation != DMat3::IDENTITY,
            tcp_lateral: flange_from_tcp.translation.x != 0.0
                || flange_from_tcp.translation.y != 0.0,
        }
    }

    /// An arm with the TCP at the flange.
    pub fn without_tool(model: RobotModel) -> Arm {
        Arm::new(model, Pose::IDENTITY)
    }

    /// The TCP offset, `flange_from_tcp`.
    pub fn flange_from_tcp(&self) -> &Pose {
        &self.flange_from_tcp
    }

    /// `tcp_from_flange`, the inverse of the TCP offset.
    pub fn tcp_from_flange(&self) -> &Pose {
        &self.tcp_from_flange
    }

    /// Replaces the TCP offset.
    pub fn set_tcp(&mut self, flange_from_tcp: Pose) {
        self.flange_from_tcp = flange_from_tcp;
        self.tcp_from_flange = flange_from_tcp.inverse();
        self.tcp_rotated = flange_from_tcp.rotation != DMat3::IDENTITY;
        self.tcp_lateral =
            flange_from_tcp.translation.x != 0.0 || flange_from_tcp.translation.y != 0.0;
    }

    /// `base_from_flange` at `q` (closed form).
    #[inline]
    pub fn fk_flange(&self, q: &Joints) -> Pose {
        flange_at(&self.model.dh, q)
    }

    /// `base_from_tcp` at `q`.
    ///
    /// The TCP offset is fused into the closed form: its component along the flange's z axis
    /// (the usual tool) lengthens `d6`, so only a lateral offset or a tool rotation costs a
    /// product, and only when the tool has one.
    #[inline]
    pub fn fk(&self, q: &Joints) -> Pose {
        let mut dh = self.model.dh;
        let t = self.flange_from_tcp.translation;
        dh.d6 += t.z;
        let mut pose = flange_at(&dh, q);
        let r = pose.rotation;
        if self.tcp_lateral {
            pose.translation += r.x_axis * t.x + r.y_axis * t.y;
        }
        if self.tcp_rotated {
            pose.rotation = r * self.flange_from_tcp.rotation;
        }
        pose
    }

    /// `base_from_flange = base_from_tcp · tcp_from_flange`; for the usual tool (an offset
    /// along the flange z axis only) without the general product.
    #[inline(always)]
    pub(crate) fn flange_of(&self, base_from_tcp: &Pose) -> Pose {
        if self.tcp_rotated || self.tcp_lateral {
            return *base_from_tcp * self.tcp_from_flange;
        }
        let r = base_from_tcp.rotation;
        Pose {
            rotation: r,
            translation: base_from_tcp.translation - r.z_axis * self.flange_from_tcp.translation.z,
        }
    }

    /// `base_from_tcp = base_from_flange · flange_from_tcp`, skipping the rotation product
    /// for the usual tool without rotation.
    #[inline(always)]
    fn tcp_from(&self, base_from_flange: &Pose) -> Pose {
        let r = base_from_flange.rotation;
        Pose {
            rotation: if self.tcp_rotated {
                r * self.flange_from_tcp.rotation
            } else {
                r
            },
            translation: r * self.flange_from_tcp.translation + base_from_flange.translation,
        }
    }

    /// Every DH frame and the TCP at `q`.
    ///
    /// The chain `frames[i] · Rz(θ)·Tz(d)·Tx(a)·Rx(α)` is multiplied out for the UR family's
    /// α column (`[π/2, 0, 0, π/2, −π/2, 0]`) and zero `a`/`d` entries, so each step costs 30
    /// flops instead of a general 81, and the six `sin_cos` run as one vector computation.
    pub fn link_frames(&self, q: &Joints) -> LinkFrames {
        let dh = &self.model.dh;
        let (s, c) = sin_cos_lanes(q);
        let f1 = Pose {
            rotation: DMat3::from_cols(
                DVec3::new(c[0], s[0], 0.0),
                DVec3::Z,
                DVec3::new(s[0], -c[0], 0.0),
            ),
            translation: DVec3::new(0.0, 0.0, dh.d1),
        };
        let f2 = step_alpha_zero(&f1, s[1], c[1], dh.a2, 0.0);
        let f3 = step_alpha_zero(&f2, s[2], c[2], dh.a3, 0.0);
        let f4 = step_alpha_quarter(&f3, s[3], c[3], 1.0, dh.d4);
        let f5 = step_alpha_quarter(&f4, s[4], c[4], -1.0, dh.d5);
        let f6 = step_alpha_zero(&f5, s[5], c[5], 0.0, dh.d6);
        LinkFrames {
            frames: [Pose::IDENTITY, f1, f2, f3, f4, f5, f6],
            tcp: self.tcp_from(&f6),
        }
    }
}

/// `prev · Rz(θ)·Tz(d)·Tx(a)` (α = 0).
#[inline(always)]
fn step_alpha_zero(prev: &Pose, st: f64, ct: f64, a: f64, d: f64) -> Pose {
    let r = prev.rotation;
    let x = r.x_axis * ct + r.y_axis * st;
    Pose {
        rotation: DMat3::from_cols(x, r.y_axis * ct - r.x_axis * st, r.z_axis),
        translation: prev.translation + x * a + r.z_axis * d,
    }
}

/// `prev · Rz(θ)·Tz(d)·Rx(α)` with α = ±π/2 (`sin_alpha` = ±1, a = 0).
#[inline(always)]
fn step_alpha_quarter(prev: &Pose, st: f64, ct: f64, sin_alpha: f64, d: f64) -> Pose {
    let r = prev.rotation;
    Pose {
        rotation: DMat3::from_cols(
            r.x_axis * ct + r.y_axis * st,
            r.z_axis * sin_alpha,
            (r.x_axis * st - r.y_axis * ct) * sin_alpha,
        ),
        translation: prev.translation + r.z_axis * d,
    }
}

/// One standard DH step: `Rz(θ)·Tz(d)·Tx(a)·Rx(α)`.
pub fn dh_transform(theta: f64, d: f64, a: f64, alpha: f64) -> Pose {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Pose {
        rotation: DMat3::from_cols(
            DVec3::new(ct, st, 0.0),
            DVec3::new(-st * ca, ct * ca, sa),
            DVec3::new(st * sa, -ct * sa, ca),
        ),
        translation: DVec3::new(a * ct, a * st, d),
    }
}

/// Sines and cosines of the angle sums the UR closed form needs.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Trig {
    pub s1: f64,
    pub c1: f64,
    pub s2: f64,
    pub c2: f64,
    pub s23: f64,
    pub c23: f64,
    pub s234: f64,
    pub c234: f64,
    pub s5: f64,
    pub c5: f64,
    pub s6: f64,
    pub c6: f64,
}

/// `base_from_flange` at `q`: on x86-64 the FMA build ([`flange_at_fma`]) when the CPU
/// has FMA (one cached-flag test per call), else [`flange_at_sse2`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn flange_at(dh: &Dh, q: &Joints) -> Pose {
    if std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has FMA (just tested).
        unsafe { flange_at_fma(dh, q) }
    } else {
        flange_at_sse2(dh, q)
    }
}

/// `base_from_flange` at `q`: [`flange_at_portable`] in SSE2 intrinsics (x86-64's
/// baseline, no runtime detection): the three `sin_cos` vectors stay in registers and each
/// pair below is one vector operation (LLVM's own vectorisation of the portable version
/// spills them and reassembles pairs with shuffles). The same operations in the same order
/// as the portable version, so the same values bit for bit (tested).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn flange_at_sse2(dh: &Dh, q: &Joints) -> Pose {
    flange_at_pd::<false>(dh, q)
}

/// [`flange_at_sse2`] with the FMA `sin_cos` kernel (`sin_cos_pd::<true>`) and fused
/// multiply–adds in the closed form: the trig values, and so the pose, differ from the
/// other paths in the last bits (within 1e-15, tested); lanes past the kernel's range take
/// [`flange_at_portable`] as there.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
#[inline(never)]
fn flange_at_fma(dh: &Dh, q: &Joints) -> Pose {
    flange_at_pd::<true>(dh, q)
}

/// The SSE2 FK, with the FMA kernel and closed form when `FUSED` (only an FMA caller,
/// [`flange_at_fma`], may pass `true`).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn flange_at_pd<const FUSED: bool>(dh: &Dh, q: &Joints) -> Pose {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is part of the x86-64 baseline; the FMA kernel runs only with `FUSED`,
    // i.e. inside `flange_at_fma`, which is called only on CPUs with FMA.
    let kernel = |x| unsafe { sin_cos_pd::<FUSED>(x) };
    let q23 = q[1] + q[2];
    // SAFETY: as above; `_mm_setr_pd` only builds a register.
    let (s56, c56, ok56) = kernel(unsafe { _mm_setr_pd(q[4], q[5]) });
    let (s2, c2, ok2) = kernel(unsafe { _mm_setr_pd(q[1], q23) });
    let (s1, c1, ok1) = kernel(unsafe { _mm_setr_pd(q[0], q23 + q[3]) });
    if !(ok56 & ok2 & ok1) {
        return flange_at_portable(dh, q);
    }
    closed_form_pd::<FUSED>(dh, [s56, c56, s2, c2, s1, c1])
}

/// The closed form of [`flange_at_portable`] on the SSE2 vectors of sines and cosines of
/// (θ5, θ6), (θ2, θ2+θ3) and (θ1, θ2+θ3+θ4). With `FUSED` its products summed in pairs are
/// fused multiply–adds (the rounding differs in the last bits, see [`flange_at_fma`]; only
/// an FMA caller may pass `true`), without it the same operations in the same order as the
/// portable version.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn closed_form_pd<const FUSED: bool>(dh: &Dh, trig: [std::arch::x86_64::__m128d; 6]) -> Pose {
    use std::arch::x86_64::*;
    let [s56, c56, s2, c2, s1, c1] = trig;
    // SAFETY: SSE2 is part of the x86-64 baseline; the FMA intrinsics run only with
    // `FUSED`, which only `flange_at_fma` (compiled for and called on FMA CPUs) passes. The
    // intrinsics only compute on registers (no memory access).
    unsafe {
        // a·b + c; a·b − c as a·b + (−c) (negation is exact: the same bits as a subtraction).
        let madd = |a, b, c| madd_pd::<FUSED>(a, b, c);
        let neg = |v| _mm_xor_pd(v, _mm_set1_pd(-0.0));
        let neg_hi = _mm_setr_pd(0.0, -0.0);
        let lo = |v: __m128d| _mm_unpacklo_pd(v, v);
        let hi = |v: __m128d| _mm_unpackhi_pd(v, v);
        let k2 = |v: f64| _mm_set1_pd(v);
        let (c5, s5) = (lo(c56), lo(s56));
        let (c234, s234) = (hi(c1), hi(s1));
        let (c1b, s1b) = (lo(c1), lo(s1));
        let n = _mm_xor_pd(_mm_unpackhi_pd(c56, s56), neg_hi);
        let v = _mm_unpackhi_pd(s56, c56);
        let c5n = _mm_mul_pd(c5, n);
        let a0 = madd(c234, c5n, neg(_mm_mul_pd(s234, v)));
        let a1 = madd(s234, c5n, _mm_mul_pd(c234, v));
        let n2 = _mm_mul_pd(s5, n);
        let r0 = madd(c1b, a0, _mm_mul_pd(s1b, n2));
        let r1 = madd(s1b, a0, neg(_mm_mul_pd(c1b, n2)));
        let cs1 = _mm_unpacklo_pd(c1, s1);
        let sc1 = _mm_xor_pd(_mm_unpacklo_pd(s1, c1), neg_hi);
        let p234 = _mm_unpackhi_pd(c1, s1);
        let az = _mm_mul_pd(_mm_xor_pd(s5, k2(-0.0)), p234);
        let rz = madd(lo(az), cs1, _mm_mul_pd(c5, sc1));
        let xy = madd(
            k2(-(dh.d6 * _mm_cvtsd_f64(s56))),
            p234,
            madd(
                k2(dh.d5),
                _mm_xor_pd(_mm_unpackhi_pd(s1, c1), neg_hi),
                madd(
                    k2(dh.a2),
                    _mm_unpacklo_pd(c2, s2),
                    _mm_mul_pd(k2(dh.a3), _mm_unpackhi_pd(c2, s2)),
                ),
            ),
        );
        let z = if FUSED {
            dh.d6.mul_add(_mm_cvtsd_f64(c56), dh.d4)
        } else {
            dh.d4 + dh.d6 * _mm_cvtsd_f64(c56)
        };
        let t = madd(lo(xy), cs1, _mm_mul_pd(k2(z), sc1));
        let l0 = |v: __m128d| _mm_cvtsd_f64(v);
        let l1 = |v: __m128d| _mm_cvtsd_f64(hi(v));
        Pose {
            rotation: DMat3::from_cols(
                DVec3::new(l0(r0), l0(r1), l0(a1)),
                DVec3::new(l1(r0), l1(r1), l1(a1)),
                DVec3::new(l0(rz), l1(rz), l1(az)),
            ),
            translation: DVec3::new(l0(t), l1(t), dh.d1 + l1(xy)),
        }
    }
}

/// `base_from_flange` at `q` on other targets.
#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
fn flange_at(dh: &Dh, q: &Joints) -> Pose {
    flange_at_portable(dh, q)
}

/// `base_from_flange` at `q`: the closed form of [`flange_rotation`] and
/// [`flange_translation`] with the same operations in the same order (so the same values,
/// bit for bit, as the IK's FK check), written as pairs: the six `sin_cos` (θ5, θ6 | θ2,
/// θ2+θ3 | θ1, θ2+θ3+θ4) as one lane computation.
#[cfg_attr(target_arch = "x86_64", cold, inline(never))]
#[cfg_attr(not(target_arch = "x86_64"), inline(always))]
fn flange_at_portable(dh: &Dh, q: &Joints) -> Pose {
    let q23 = q[1] + q[2];
    let (s, c) = sin_cos_lanes(&[q[4], q[5], q[1], q23, q[0], q23 + q[3]]);
    let (s5, s6, s1, s234) = (s[0], s[1], s[4], s[5]);
    let (c5, c6, c1, c234) = (c[0], c[1], c[4], c[5]);
    // Rotation: n = (c6, −s6) and v = (s6, c6) give the x, y entries of N's first two
    // columns; A = Rz(θ234)·N, R = Rz(θ1)·Rx(π/2)·A (see `flange_rotation`).
    let n = [c6, -s6];
    let v = [s6, c6];
    let c5n = scale(c5, n);
    let a0 = sub(scale(c234, c5n), scale(s234, v));
    let a1 = add(scale(s234, c5n), scale(c234, v));
    let n2 = scale(s5, n);
    let r0 = add(scale(c1, a0), scale(s1, n2));
    let r1 = sub(scale(s1, a0), scale(c1, n2));
    // z entries: (a0.z, a1.z) = −s5·(c234, s234); (r0.z, r1.z) = a0.z·(c1, s1) + c5·(s1, −c1).
    let cs1 = [c1, s1];
    let sc1 = [s1, -c1];
    let az = scale(-s5, [c234, s234]);
    let rz = add(scale(az[0], cs1), scale(c5, sc1));
    // Translation: the planar 3R chain (x, y) in the shoulder frame, then into the base.
    let xy = sub(
        add(
            add(scale(dh.a2, [c[2], s[2]]), scale(dh.a3, [c[3], s[3]])),
            scale(dh.d5, [s234, -c234]),
        ),
        scale(dh.d6 * s5, [c234, s234]),
    );
    let z = dh.d4 + dh.d6 * c5;
    let t = add(scale(xy[0], cs1), scale(z, sc1));
    Pose {
        rotation: DMat3::from_cols(
            DVec3::new(r0[0], r1[0], a1[0]),
            DVec3::new(r0[1], r1[1], a1[1]),
            DVec3::new(rz[0], rz[1], az[1]),
        ),
        translation: DVec3::new(t[0], t[1], dh.d1 + xy[1]),
    }
}

#[inline(always)]
fn scale(k: f64, v: [f64; 2]) -> [f64; 2] {
    [k * v[0], k * v[1]]
}

#[inline(always)]
fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}

#[inline(always)]
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

/// Closed-form UR flange pose from the trig values (no transcendental functions): the
/// reference the FK paths are tested against.
#[cfg(test)]
fn flange_from_trig(dh: &Dh, t: &Trig) -> Pose {
    Pose {
        rotation: flange_rotation(t),
        translation: flange_translation(dh, t),
    }
}

/// The closed-form UR flange rotation from the trig values; it reads θ1, θ234, θ5 and θ6
/// only. With `W = (Rz(θ1)·Rx(π/2))ᵀ·R = Rz(θ234)·N` and
/// `N = Rx(π/2)·Rz(θ5)·Rx(−π/2)·Rz(θ6)`.
#[inline(always)]
pub(crate) fn flange_rotation(t: &Trig) -> DMat3 {
    // Columns of N = Rx(π/2)·Rz(θ5)·Rx(−π/2)·Rz(θ6) as rows n0, n1 = (s6, c6, 0), n2; then
    // A = Rz(θ234)·N and R = Rz(θ1)·Rx(π/2)·A, written out without the zero terms.
    let (c5c6, c5s6) = (t.c5 * t.c6, t.c5 * t.s6);
    let n2 = DVec3::new(t.s5 * t.c6, -t.s5 * t.s6, t.c5);
    let a0 = DVec3::new(
        c5c6 * t.c234 - t.s6 * t.s234,
        -c5s6 * t.c234 - t.c6 * t.s234,
        -t.s5 * t.c234,
    );
    let a1 = DVec3::new(
        c5c6 * t.s234 + t.s6 * t.c234,
        -c5s6 * t.s234 + t.c6 * t.c234,
        -t.s5 * t.s234,
    );
    let r0 = a0 * t.c1 + n2 * t.s1;
    let r1 = a0 * t.s1 - n2 * t.c1;
    DMat3::from_cols(
        DVec3::new(r0.x, r1.x, a1.x),
        DVec3::new(r0.y, r1.y, a1.y),
        DVec3::new(r0.z, r1.z, a1.z),
    )
}

/// The closed-form UR flange position: the planar 3R chain in the shoulder frame, then
/// into the base frame.
#[inline(always)]
pub(crate) fn flange_translation(dh: &Dh, t: &Trig) -> DVec3 {
    let x = dh.a2 * t.c2 + dh.a3 * t.c23 + dh.d5 * t.s234 - dh.d6 * t.s5 * t.c234;
    let y = dh.a2 * t.s2 + dh.a3 * t.s23 - dh.d5 * t.c234 - dh.d6 * t.s5 * t.s234;
    let z = dh.d4 + dh.d6 * t.c5;
    DVec3::new(t.c1 * x + t.s1 * z, t.s1 * x - t.c1 * z, dh.d1 + y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_matches_dh_chain() {
        let arm = Arm::new(
            RobotModel::ur3(),
            Pose::from_translation(DVec3::new(0.0, 0.0, 0.155)),
        );
        for q in [
            [0.0; 6],
            [0.3, -1.2, 0.7, 2.0, -0.4, 1.1],
            [-3.0, 2.0, -2.5, -1.0, 3.0, -6.0],
        ] {
            let a = arm.fk(&q);
            let b = arm.link_frames(&q).tcp;
            let (dp, da) = a.distance(&b);
            assert!(dp < 1e-12 && da < 1e-9, "{q:?}: {dp} {da}");
        }
    }

    #[test]
    fn link_frames_match_the_generic_dh_chain() {
        let arm = Arm::without_tool(RobotModel::builtin("ur10e").unwrap());
        let dh = arm.model.dh;
        let a = [0.0, dh.a2, dh.a3, 0.0, 0.0, 0.0];
        let d = [dh.d1, 0.0, 0.0, dh.d4, dh.d5, dh.d6];
        let q = [0.3, -1.2, 0.7, 2.0, -0.4, 1.1];
        let frames = arm.link_frames(&q).frames;
        let mut chain = Pose::IDENTITY;
        for i in 0..6 {
            chain = chain * dh_transform(q[i], d[i], a[i], crate::model::DH_ALPHA[i]);
            let (dp, da) = chain.distance(&frames[i + 1]);
            assert!(dp < 1e-12 && da < 1e-9, "frame {}", i + 1);
        }
    }

    #[test]
    fn fused_tool_offset_matches_the_pose_product() {
        // Tools along z (folded into d6), lateral, rotated, and set after construction.
        let tools = [
            Pose::from_translation(DVec3::new(0.0, 0.0, 0.155)),
            Pose::from_translation(DVec3::new(0.03, -0.02, 0.1)),
            Pose::from_ur([0.01, 0.0, 0.2, 0.3, -1.2, 0.4]),
            Pose::IDENTITY,
        ];
        let mut arm = Arm::without_tool(RobotModel::builtin("ur5e").unwrap());
        for tool in tools {
            arm.set_tcp(tool);
            for q in [
                [0.3, -1.2, 0.7, 2.0, -0.4, 1.1],
                [-3.0, 2.0, -2.5, -1.0, 3.0, -6.0],
            ] {
                let (dp, da) = arm.fk(&q).distance(&(arm.fk_flange(&q) * tool));
                assert!(dp < 1e-15 && da < 1e-14, "{tool:?} {q:?}: {dp} {da}");
                let (dp, da) = arm.fk(&q).distance(&arm.link_frames(&q).tcp);
                assert!(dp < 1e-12 && da < 1e-9, "{tool:?} {q:?}: {dp} {da}");
            }
        }
    }

    #[test]
    fn flange_of_inverts_the_tool() {
        for tool in [
            Pose::from_translation(DVec3::new(0.0, 0.0, 0.155)),
            Pose::from_translation(DVec3::new(0.03, -0.02, 0.1)),
            Pose::from_ur([0.01, 0.0, 0.2, 0.3, -1.2, 0.4]),
        ] {
            let arm = Arm::new(RobotModel::ur3(), tool);
            let base_from_tcp = Pose::from_ur([0.2, -0.3, 0.4, 1.0, -0.5, 2.0]);
            let (dp, da) = arm
                .flange_of(&base_from_tcp)
                .distance(&(base_from_tcp * *arm.tcp_from_flange()));
            assert!(dp < 1e-15 && da < 1e-14, "{tool:?}: {dp} {da}");
        }
    }

    #[test]
    fn fk_paths_agree_bit_for_bit() {
        // The SSE2 closed form, the portable one and the IK's FK check (on scalar sin_cos)
        // give the same bits, also where a lane takes the standard library's sin_cos.
        use crate::trig::sin_cos;
        let dh = RobotModel::builtin("ur5e").unwrap().dh;
        let mut state = 7u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 8.0 * std::f64::consts::PI
        };
        let wild = [1e7, -3e6, f64::NAN, 0.0, -0.0, f64::INFINITY];
        let bits = |p: &Pose| {
            let mut v = p.rotation.to_cols_array().to_vec();
            v.extend(p.translation.to_array());
            v.into_iter()
                .map(|x| if x.is_nan() { u64::MAX } else { x.to_bits() })
                .collect::<Vec<_>>()
        };
        for k in 0..5000 {
            let mut q: Joints = std::array::from_fn(|_| next());
            if k % 7 == 0 {
                q[k % 6] = wild[(k / 7) % wild.len()];
            }
            let q23 = q[1] + q[2];
            let ((s1, c1), (s2, c2), (s23, c23)) = (sin_cos(q[0]), sin_cos(q[1]), sin_cos(q23));
            let ((s234, c234), (s5, c5), (s6, c6)) =
                (sin_cos(q23 + q[3]), sin_cos(q[4]), sin_cos(q[5]));
            let trig = Trig {
                s1,
                c1,
                s2,
                c2,
                s23,
                c23,
                s234,
                c234,
                s5,
                c5,
                s6,
                c6,
            };
            let reference = bits(&flange_from_trig(&dh, &trig));
            #[cfg(target_arch = "x86_64")]
            assert_eq!(bits(&flange_at_sse2(&dh, &q)), reference, "{q:?}");
            #[cfg(not(target_arch = "x86_64"))]
            assert_eq!(bits(&flange_at(&dh, &q)), reference, "{q:?}");
            assert_eq!(bits(&flange_at_portable(&dh, &q)), reference, "{q:?}");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fma_fk_agrees_with_the_portable_path() {
        // The FMA path rounds differently: within 1e-15 of the portable one (positions in
        // metres, rotation entries), bit for bit where a lane takes the portable path.
        if !std::arch::is_x86_feature_detected!("fma") {
            return;
        }
        let mut state = 11u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let special = [
            0.0,
            -0.0,
            std::f64::consts::FRAC_PI_2,
            -std::f64::consts::PI,
            std::f64::consts::PI,
            2.0 * std::f64::consts::PI,
            -std::f64::consts::TAU,
            1e-300,
        ];
        let wild = [1e7, -3e6, f64::NAN, f64::INFINITY];
        let entries = |p: &Pose| {
            let mut v = p.rotation.to_cols_array().to_vec();
            v.extend(p.translation.to_array());
            v
        };
        let mut worst: f64 = 0.0;
        for name in ["ur3", "ur5e", "ur10e"] {
            let dh = RobotModel::builtin(name).unwrap().dh;
            for k in 0..6000 {
                let scale = if k % 3 == 0 {
                    40.0
                } else {
                    4.0 * std::f64::consts::PI
                };
                let mut q: Joints = std::array::from_fn(|_| next() * scale);
                if k % 5 == 0 {
                    q[k % 6] = special[(k / 5) % special.len()];
                    q[(k + 3) % 6] = special[(k / 7) % special.len()];
                }
                let portable = flange_at_portable(&dh, &q);
                // SAFETY: the CPU has FMA (tested above).
                let fused = unsafe { flange_at_fma(&dh, &q) };
                let (a, b) = (entries(&fused), entries(&portable));
                for i in 0..12 {
                    worst = worst.max((a[i] - b[i]).abs());
                }
                assert_eq!(flange_at(&dh, &q), fused, "{q:?}");
                if k % 11 == 0 {
                    q[k % 6] = wild[(k / 11) % wild.len()];
                    let bits = |p: &Pose| {
                        entries(p)
                            .into_iter()
                            .map(|x| if x.is_nan() { u64::MAX } else { x.to_bits() })
                            .collect::<Vec<_>>()
                    };
                    let portable = flange_at_portable(&dh, &q);
                    // SAFETY: as above.
                    let fused = unsafe { flange_at_fma(&dh, &q) };
                    assert_eq!(bits(&fused), bits(&portable), "{q:?}");
                }
            }
        }
        assert!(worst <= 1e-15, "worst difference {worst:e}");
    }

    #[test]
    fn ur3_zero_pose() {
        let arm = Arm::without_tool(RobotModel::ur3());
        let p = arm.fk(&[0.0; 6]);
        let t = p.translation;
        assert!(
            (t - DVec3::new(-0.4569, -0.19425, 0.067)).length() < 1e-3,
            "{t}"
        );
        let ur = p.to_ur();
        assert!((ur[3] - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{ur:?}");
    }
}
