//! # evade-kinematics
//!
//! Exact, fast kinematics of the Universal Robots family — the brick every other evade stage
//! stands on (collision model, planner, perception's self-filter, the simulated controller).
//!
//! - [`RobotModel`]: DH parameters, joint position limits, speeds and accelerations of the UR3
//!   (the default, the seed's robot), UR3e, UR5, UR5e, UR10, UR10e and UR16e, or a custom model
//!   from a TOML/JSON file.
//! - [`Arm`]: a model plus a tool centre point; [`Arm::fk`] (closed form, no matrix chain),
//!   [`Arm::link_frames`] (every DH frame, for collision geometry) and [`Arm::ik`] (all up to 8
//!   analytic solutions, each verified by FK, none lost at special configurations, singular
//!   ones flagged and never NaN), with joint-limit handling ([`Arm::ik_nearest`],
//!   [`Arm::ik_in_limits`]).
//! - [`Pose`]: rigid transforms and the formats a UR user meets: `[x, y, z, rx, ry, rz]`
//!   (rotation vector, as the controller reports), roll-pitch-yaw and 4×4 matrices.
//!
//! ```
//! use evade_kinematics::{Arm, Pose, RobotModel};
//! let arm = Arm::new(RobotModel::ur3(), Pose::from_ur([0.0, 0.0, 0.155, 0.0, 0.0, 0.0]));
//! let q = [1.0, -1.2, 0.8, -0.5, 1.3, 0.2];
//! let base_from_tcp = arm.fk(&q);
//! let back = arm.ik_nearest(&base_from_tcp, &q).expect("reachable");
//! assert!(back.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9));
//! ```
//!
//! What it is not: it knows nothing about files other than model files, sockets, scenes or
//! collision geometry. Units: metres, radians. Frames: the robot base frame unless named.
//!
//! Design decision: poses are a rotation matrix plus a translation (`glam` f64 types) rather
//! than quaternions, because FK and IK read rows and columns of the rotation directly.
//!
//! ## Speed
//!
//! FK and IK sit in the planner's and the collision checker's inner loops, so both are written
//! for speed without giving up accuracy:
//!
//! - Hand-written [`sin_cos`], [`atan2`] and [`acos`] (fdlibm's kernels; ≤ 2–3 ulp, tested
//!   against std): the standard library's are out-of-line libm calls (~18 ns each on the
//!   reference machine) that never vectorise, and the `libm` crate is the same fdlibm code,
//!   still one scalar call per value. The kernels are branch-free, so the `*_lanes` versions
//!   compile to SIMD.
//! - FK evaluates its six `sin_cos` (θ5, θ6 | θ2, θ2+θ3 | θ1, θ2+θ3+θ4) as three SSE2
//!   vectors, then the closed form (~70 flops) as pair operations on those vectors, written
//!   in SSE2 intrinsics because LLVM's own vectorisation of the portable code spilled the
//!   trig values and rebuilt the pairs with shuffles. Where the CPU has FMA (runtime
//!   detection, std's cached flag: one branch per call, no measurable cost) it runs an FMA
//!   build instead: the `sin_cos` reduction and polynomials and the closed form's sums of
//!   products as explicit `_mm_fmadd_pd` (Rust never contracts `a·b + c`), 3-operand VEX
//!   code; the two builds are one generic code whose multiply–adds a `FUSED` flag fuses or
//!   not (`trig::madd_pd` and its siblings). Its results differ from the other paths in the last bit (≤ 4.5·10⁻¹⁶ on the
//!   rotation entries and positions in metres; `sin_cos` still ≤ 2 ulp; tested); nothing
//!   relies on FK being bit-identical to the IK's internal FK check, which compares with
//!   tolerances. The SSE2 path (x86-64 without FMA) and the portable code (other targets,
//!   and lanes past the kernel's range on every path) give the same values bit for bit
//!   (tested). A TCP offset along the flange z axis is folded into `d6`.
//!   [`Arm::link_frames`] multiplies the DH chain out for the UR α column.
//! - IK computes each shared quantity once (θ1, θ5, θ6 and θ234 per shoulder branch — the
//!   second wrist branch's θ6 and θ234 are π on —, θ3 per wrist branch), the four wrist
//!   branches and the eight elbow candidates as lanes with their FK check (rotation per
//!   wrist branch, position per candidate), all angles in one batched `atan2` of 20 lanes
//!   (five AVX2 vectors), θ4 = θ234 − θ2 − θ3, and compares solutions for duplicates only
//!   where branches can merge. On x86-64 it runs an AVX2 build of the same code when the
//!   CPU has it (runtime detection; the same results bit for bit, tested). That, FK's FMA
//!   dispatch and the SSE2 intrinsics are the only `unsafe` in the crate.
//!
//! Per-call CPU time on the reference machine (2-core AMD EPYC 7001 "Naples" VM, Zen 1 with
//! FMA, thread CPU clock: `cargo build --release -p evade-kinematics --example cpu_time`,
//! then `taskset -c 1 $CARGO_TARGET_DIR/release/examples/cpu_time fk ik_all`, best of 5; the
//! first design → the one before the SSE2 FK and the 20-lane IK → SSE2 FK → FMA FK):
//! TCP FK 123 → 64 → 56 → 44 ns, all link frames 283 → 94 ns, IK with all solutions
//! 1.81 µs → 528 → 450 ns (FK's FMA step leaves both unchanged). The machine's speed drifts
//! by some 20 % with the load on the other core: compare builds in alternating runs (the FMA
//! step: three alternations of each build, SSE2 55.9–57.5 ns, FMA 42.9–44.0 ns with the
//! other core busy, 56.0–56.7 against 44.0–46.0 ns on the idle machine; a build that only
//! re-encodes the SSE2 path as 3-operand VEX code, no FMA, gave 54.3–55.3 ns, so the gain is
//! the fused multiply–adds; dropping the runtime test changed nothing measurable; IK, whose
//! code is unchanged, read 446–450 against 450–454 ns, a code-layout effect).
//! Both targets are met: IK ≤ 500 ns, FK ≤ 50 ns (on CPUs with FMA; the SSE2 fallback stays
//! at ~56 ns, some 10 % over, where six `sin_cos` are ~170 vector operations, about 2/3 of
//! FK). Tried and dropped: an AVX/AVX2 build of FK (slower on this CPU, which splits 256-bit
//! operations; a runtime-dispatched AVX build of just the SSE2 closed form gained 1–3 ns,
//! within the noise, for another `unsafe` dispatch), LLVM-vectorised pair formulations of
//! the closed form (no gain), other orders of the six lanes (±15 %: the order above is the
//! fastest of five). θ4 as θ234 − θ2 − θ3 costs ~10⁻¹⁵ rad more rounding than
//! `atan2(sin θ4, cos θ4)`, far below the FK check's tolerance.

#![deny(missing_docs)]

mod arm;
mod ik;
mod model;
mod pose;
mod trig;

pub use arm::{Arm, LinkFrames, dh_transform};
pub use ik::{
    CHECK_POSITION_TOLERANCE, CHECK_ROTATION_TOLERANCE, CLAMP_TOLERANCE, IkSolution, IkSolutions,
    Singularity, WRIST_SINGULAR_EPS, equivalents_in_limits, joint_distance, nearest_equivalent,
    wrap_angle,
};
pub use model::{
    BUILTIN_MODELS, DH_ALPHA, Dh, Joints, MOVEJ_DEFAULT_ACCELERATION, RobotModel, UR_JOINT_NAMES,
};
pub use pose::{
    Pose, check_rotation, rotation_angle, rotation_from_rotvec, rotation_from_rpy,
    rotvec_from_rotation, rpy_from_rotation,
};
pub use trig::{acos, atan2, atan2_lanes, sin_cos, sin_cos_lanes};

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum KinematicsError {
    /// A robot name that is neither built in nor a readable file.
    #[error(
        "unknown robot `{0}`: expected one of ur3, ur3e, ur5, ur5e, ur10, ur10e, ur16e or a model file path"
    )]
    UnknownRobot(String),
    /// A model with an impossible value.
    #[error("invalid robot model: {0}")]
    InvalidModel(String),
    /// A model file that is not valid TOML/JSON for a model.
    #[error("cannot parse robot model {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// What the parser said.
        message: String,
    },
    /// A model file that cannot be read.
    #[error("cannot read {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        message: String,
    },
    /// A pose that is not a rigid transform.
    #[error("invalid pose: {0}")]
    InvalidPose(String),
}
