//! Joint motion integrated at the controller rate, never exceeding the joint speed and
//! acceleration limits.
//!
//! Every motion reduces, each tick, to a per-joint velocity wish that the integrator clamps to
//! the joint's speed limit and to a change of at most `a·dt` from the last tick's velocity:
//!
//! - `movej`: a synchronised trapezoidal profile (the leading joint runs the trapezoid with the
//!   requested `a`, `v` or duration `t`; the others run the same profile scaled by their distance,
//!   so the motion is a straight line in joint space). The wish is "as fast as allowed while still
//!   able to stop on the target" — the discrete-time form of `v = √(2·a·|e|)` — so the profile
//!   also works from a moving start, which is how blends (`r > 0`) are handled: the next move
//!   starts from the current velocity when the TCP comes within `r` of the previous target.
//! - `movel`: the TCP pose interpolated linearly (position) and by rotation vector (orientation)
//!   along a trapezoid in path length; each tick's pose goes through analytic IK (nearest branch)
//!   and the joints track that set-point within their limits.
//! - `servoj`: proportional tracking of the latest target with gain `gain / (300 · lookahead_time)`
//!   (1/s; gain 300 and lookahead 0.1 s: 10/s, a 0.1 s time constant; a longer lookahead or a
//!   lower gain smooths more) plus feed-forward of the target's velocity (from consecutive
//!   targets), the pull bounded by the speed from which the joint can still stop on the target;
//!   a UR controller's exact lookahead filter is not public, this reproduces its first-order
//!   behaviour (a ramp is followed with a lag of about `v / gain`, a step settles in a few
//!   time constants).
//! - `speedj`: the joints accelerate to the requested velocities; `stopj(a)`: every joint
//!   decelerates at `a` (rad/s², up to [`MAX_STOP_DECELERATION`]) until at rest, so a joint
//!   at speed `v` stops within `v²/2a` — the stop distance evade's live loop plans with.
//! - Speed slider (RTDE `speed_slider_fraction` `s`): the trajectory clock runs at `s` × real
//!   time for every motion (velocities scale by `s`, accelerations by `s²`), as the
//!   controller's speed scaling does; `s = 0` holds the arm where it is.

// per-joint loops index several arrays at once
#![allow(clippy::needless_range_loop)]

use evade_kinematics::{Arm, Joints, Pose, rotation_from_rotvec, rotvec_from_rotation};

/// The highest deceleration `stopj(a)` applies, rad/s² (a larger `a` is clamped to it).
pub const MAX_STOP_DECELERATION: f64 = 20.0;

/// A motion command as a URScript program (or an in-process caller) issues it.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionRequest {
    /// `movej(q, a, v, t, r)`.
    MoveJ {
        /// Target joints, rad.
        target: Joints,
        /// Leading-joint acceleration, rad/s².
        a: f64,
        /// Leading-joint speed, rad/s.
        v: f64,
        /// Duration, s (0: as fast as `a`, `v` allow).
        t: f64,
        /// Blend radius, m (0: stop at the target).
        r: f64,
    },
    /// `movel(pose, a, v, t, r)`.
    MoveL {
        /// Target TCP pose `[x, y, z, rx, ry, rz]` in the base frame.
        target: [f64; 6],
        /// Tool acceleration, m/s².
        a: f64,
        /// Tool speed, m/s.
        v: f64,
        /// Duration, s (0: as fast as `a`, `v` allow).
        t: f64,
        /// Blend radius, m.
        r: f64,
    },
    /// `servoj(q, a, v, t, lookahead_time, gain)` (`a`, `v` are ignored, as on the real robot).
    ServoJ {
        /// Target joints, rad.
        target: Joints,
        /// Time the command blocks, s.
        t: f64,
        /// Smoothing time, s (0.03–0.2).
        lookahead_time: f64,
        /// Proportional gain (100–2000).
        gain: f64,
    },
    /// `speedj(qd, a, t)`.
    SpeedJ {
        /// Joint velocities, rad/s.
        qd: Joints,
        /// Acceleration, rad/s².
        a: f64,
        /// Time before the call returns, s (0: return at once, the speed persists).
        t: f64,
    },
    /// `stopj(a)`.
    StopJ {
        /// Deceleration, rad/s².
        a: f64,
    },
}

impl MotionRequest {
    /// The URScript function name, for messages.
    pub fn function(&self) -> &'static str {
        match self {
            MotionRequest::MoveJ { .. } => "movej",
            MotionRequest::MoveL { .. } => "movel",
            MotionRequest::ServoJ { .. } => "servoj",
            MotionRequest::SpeedJ { .. } => "speedj",
            MotionRequest::StopJ { .. } => "stopj",
        }
    }
}

/// Joint speed and acceleration limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Maximum joint speeds, rad/s.
    pub max_speed: Joints,
    /// Maximum joint accelerations, rad/s².
    pub max_acceleration: Joints,
}

/// Joint positions, velocities and last accelerations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointState {
    /// Positions, rad.
    pub q: Joints,
    /// Velocities, rad/s.
    pub qd: Joints,
    /// Accelerations of the last tick, rad/s².
    pub qdd: Joints,
}

impl JointState {
    /// At rest at `q`.
    pub fn at_rest(q: Joints) -> JointState {
        JointState {
            q,
            qd: [0.0; 6],
            qdd: [0.0; 6],
        }
    }

    /// Whether every joint speed is below `eps`.
    pub fn is_still(&self, eps: f64) -> bool {
        self.qd.iter().all(|v| v.abs() <= eps)
    }
}

/// A 1-D trapezoidal (or triangular) profile from 0 to `distance`, at rest at both ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trapezoid {
    /// Distance covered.
    pub distance: f64,
    /// Cruise speed reached.
    pub speed: f64,
    /// Acceleration used.
    pub acceleration: f64,
    /// Time spent accelerating (and decelerating).
    pub ramp_time: f64,
    /// Total duration.
    pub duration: f64,
}

impl Trapezoid {
    /// The fastest profile with speed ≤ `v`, acceleration `a`, lasting at least `min_duration`.
    pub fn new(distance: f64, v: f64, a: f64, min_duration: f64) -> Trapezoid {
        let distance = distance.abs();
        let a = a.max(1e-9);
        let mut v = v.max(1e-9);
        if distance <= 0.0 {
            return Trapezoid {
                distance: 0.0,
                speed: 0.0,
                acceleration: a,
                ramp_time: 0.0,
                duration: 0.0,
            };
        }
        let fastest = Self::duration_of(distance, v, a);
        if min_duration > fastest {
            // slower cruise speed so the profile lasts `min_duration`: d = v (T − v/a)
            let disc = a * a * min_duration * min_duration - 4.0 * a * distance;
            if disc >= 0.0 {
                v = (a * min_duration - disc.sqrt()) / 2.0;
            }
        }
        let v_peak = v.min((distance * a).sqrt());
        let ramp_time = v_peak / a;
        let cruise = (distance - v_peak * ramp_time) / v_peak;
        let mut duration = 2.0 * ramp_time + cruise.max(0.0);
        if min_duration > duration {
            duration = min_duration;
        }
        Trapezoid {
            distance,
            speed: v_peak,
            acceleration: a,
            ramp_time,
            duration,
        }
    }

    fn duration_of(d: f64, v: f64, a: f64) -> f64 {
        if d <= v * v / a {
            2.0 * (d / a).sqrt()
        } else {
            d / v + v / a
        }
    }

    /// Position at time `t` (clamped to the profile).
    pub fn position(&self, t: f64) -> f64 {
        if self.distance <= 0.0 {
            return 0.0;
        }
        let t = t.clamp(0.0, self.duration);
        let (a, v, tr) = (self.acceleration, self.speed, self.ramp_time);
        let t_decel = self.duration - tr;
        if t < tr {
            0.5 * a * t * t
        } else if t < t_decel {
            0.5 * a * tr * tr + v * (t - tr)
        } else {
            let rem = self.duration - t;
            (self.distance - 0.5 * a * rem * rem).min(self.distance)
        }
    }
}

/// One joint, one tick: velocity toward `target`, as fast as `v_max` allows while still able
/// to stop on `target` with deceleration `a_max`, changed by at most `a_max·dt`.
pub fn step_toward(q: f64, v: f64, target: f64, v_max: f64, a_max: f64, dt: f64) -> (f64, f64) {
    let e = target - q;
    let a = a_max.max(1e-9);
    if e.abs() < 1e-12 && v.abs() <= a * dt {
        return (target, 0.0);
    }
    let v_stop = a * (-dt / 2.0 + (dt * dt / 4.0 + 2.0 * e.abs() / a).sqrt());
    let v_wish = e.signum() * v_max.min(v_stop).min(e.abs() / dt);
    let v_new = v_wish.clamp(v - a * dt, v + a * dt);
    let q_new = q + v_new * dt;
    // land exactly when the step reaches the target and the joint may stop
    if (target - q_new).abs() < 1e-12 && v_new.abs() <= a * dt {
        return (target, 0.0);
    }
    (q_new, v_new)
}

/// A velocity wish clamped to the speed limit and to an `a·dt` change.
fn step_velocity(q: f64, v: f64, v_wish: f64, v_max: f64, a_max: f64, dt: f64) -> (f64, f64) {
    let v_wish = v_wish.clamp(-v_max, v_max);
    let v_new = v_wish.clamp(v - a_max * dt, v + a_max * dt);
    (q + v_new * dt, v_new)
}

/// What one tick of a motion produced.
#[derive(Clone, Debug, PartialEq)]
pub enum Progress {
    /// Still moving.
    Moving,
    /// Finished (at rest on the target, or — with a blend radius — inside the blend zone; the
    /// motion itself keeps running until replaced).
    Done,
    /// The motion cannot continue (e.g. a `movel` pose out of reach).
    Failed(String),
}

/// The motion the controller is executing.
#[derive(Clone, Debug)]
pub enum Motion {
    /// Hold position (decelerating first if moving).
    Hold,
    /// Joint-space move to `target` with per-joint limits.
    Joint {
        /// Target joints.
        target: Joints,
        /// Per-joint speed limits for this move.
        speed: Joints,
        /// Per-joint accelerations for this move.
        acceleration: Joints,
        /// Blend radius, m.
        blend: f64,
        /// TCP position of the target (for the blend zone).
        target_tcp: [f64; 3],
    },
    /// Cartesian linear move.
    Linear {
        /// Start pose.
        start: Pose,
        /// End pose.
        end: Pose,
        /// Profile along the path.
        profile: Trapezoid,
        /// Profile time since the start, s.
        elapsed: f64,
        /// Wall time per profile time (≥ 1: the profile slowed to respect joint limits).
        time_scale: f64,
        /// Blend radius, m.
        blend: f64,
        /// Latest joint set-point.
        setpoint: Joints,
    },
    /// Servo tracking.
    Servo {
        /// Latest target.
        target: Joints,
        /// Feed-forward velocity estimated from consecutive targets.
        feedforward: Joints,
        /// Seconds of controller time the feed-forward still applies: the `servoj` call's
        /// period and two ticks of grace. A target that no new call replaces is then held,
        /// not run past: the feed-forward alone would carry the arm `feedforward / gain`
        /// beyond it (5 cm-scale at full speed) whenever the program is late — which a real
        /// controller's interpreter, ticking in lock-step with it, never is, and this one,
        /// on a loaded machine, can be.
        feedforward_left: f64,
        /// Proportional gain, 1/s.
        gain: f64,
    },
    /// Velocity control.
    Speed {
        /// Wished velocities.
        qd: Joints,
        /// Acceleration.
        acceleration: f64,
    },
    /// Deceleration to rest.
    Stop {
        /// Deceleration.
        acceleration: f64,
    },
}

impl Motion {
    /// Start a `movej` from `state`; errors name the joint outside its position limits.
    #[allow(clippy::too_many_arguments)] // URScript's own signature plus state, limits, arm
    pub fn movej(
        state: &JointState,
        target: Joints,
        a: f64,
        v: f64,
        t: f64,
        blend: f64,
        limits: &Limits,
        arm: &Arm,
    ) -> Motion {
        let d: Vec<f64> = (0..6).map(|j| (target[j] - state.q[j]).abs()).collect();
        // time each joint needs alone; the slowest leads
        let mut lead_time = 0.0f64;
        let mut lead = 0usize;
        for j in 0..6 {
            let vj = v.min(limits.max_speed[j]);
            let aj = a.min(limits.max_acceleration[j]);
            let tj = Trapezoid::new(d[j], vj, aj, 0.0).duration;
            if tj > lead_time {
                lead_time = tj;
                lead = j;
            }
        }
        let lead_v = v.min(limits.max_speed[lead]);
        let lead_a = a.min(limits.max_acceleration[lead]);
        let profile = Trapezoid::new(d[lead], lead_v, lead_a, t.max(0.0));
        let moving = !state.is_still(1e-9);
        let mut speed = [0.0; 6];
        let mut acceleration = [0.0; 6];
        for j in 0..6 {
            let ratio = if d[lead] > 0.0 { d[j] / d[lead] } else { 0.0 };
            speed[j] = (profile.speed * ratio).min(limits.max_speed[j]).max(1e-6);
            acceleration[j] = if moving {
                a.min(limits.max_acceleration[j])
            } else {
                (profile.acceleration * ratio)
                    .min(limits.max_acceleration[j])
                    .max(1e-6)
            };
        }
        let p = arm.fk(&target).translation;
        Motion::Joint {
            target,
            speed,
            acceleration,
            blend,
            target_tcp: [p.x, p.y, p.z],
        }
    }

    /// Start a `movel` from `state`. The path is sampled through IK first; when following the
    /// requested tool profile would need more joint speed or acceleration than the limits
    /// allow (near singularities, long rotations) the whole profile is slowed down uniformly,
    /// as the real controller does. `Err` names the first unreachable point.
    #[allow(clippy::too_many_arguments)] // URScript's own signature plus state, limits, arm
    pub fn movel(
        state: &JointState,
        target: [f64; 6],
        a: f64,
        v: f64,
        t: f64,
        blend: f64,
        limits: &Limits,
        arm: &Arm,
    ) -> Result<Motion, String> {
        let start = arm.fk(&state.q);
        let end = Pose::from_ur(target);
        let dp = (end.translation - start.translation).length();
        let rot = rotvec_from_rotation(start.rotation.transpose() * end.rotation).length();
        let length = if dp > 1e-6 { dp } else { rot };
        let profile = Trapezoid::new(length, v, a, t.max(0.0));
        // sample the path in joint space
        const SAMPLES: usize = 200;
        let mut qs = Vec::with_capacity(SAMPLES + 1);
        let mut near = state.q;
        for i in 0..=SAMPLES {
            let s = i as f64 / SAMPLES as f64;
            let pose = interpolate(&start, &end, s);
            let q = arm.ik_nearest(&pose, &near).ok_or_else(|| {
                format!(
                    "movel: no inverse kinematics solution for p{:?} ({:.0} % along the line)",
                    pose.to_ur(),
                    s * 100.0
                )
            })?;
            qs.push(q);
            near = q;
        }
        let mut time_scale = 1.0f64;
        if profile.distance > 0.0 {
            let ds = 1.0 / SAMPLES as f64;
            let s_dot = profile.speed / profile.distance;
            let s_ddot = profile.acceleration / profile.distance;
            for i in 1..SAMPLES {
                for j in 0..6 {
                    let d1 = (qs[i + 1][j] - qs[i - 1][j]) / (2.0 * ds);
                    let d2 = (qs[i + 1][j] - 2.0 * qs[i][j] + qs[i - 1][j]) / (ds * ds);
                    let vel = d1.abs() * s_dot / limits.max_speed[j];
                    let acc =
                        (d2.abs() * s_dot * s_dot + d1.abs() * s_ddot) / limits.max_acceleration[j];
                    time_scale = time_scale.max(vel).max(acc.sqrt());
                }
            }
            if time_scale > 1.0 {
                time_scale *= 1.05;
            }
        }
        Ok(Motion::Linear {
            start,
            end,
            profile,
            elapsed: 0.0,
            time_scale,
            blend,
            setpoint: state.q,
        })
    }

    /// Advance `state` by one tick of `dt` seconds.
    pub fn step(
        &mut self,
        state: &mut JointState,
        limits: &Limits,
        dt: f64,
        arm: &Arm,
    ) -> Progress {
        let before = state.qd;
        let progress = match self {
            Motion::Hold => {
                for j in 0..6 {
                    (state.q[j], state.qd[j]) = step_velocity(
                        state.q[j],
                        state.qd[j],
                        0.0,
                        limits.max_speed[j],
                        limits.max_acceleration[j],
                        dt,
                    );
                }
                Progress::Done
            }
            Motion::Stop { acceleration } => {
                for j in 0..6 {
                    // `stopj(a)` decelerates at `a` (up to what a joint can brake); a stop
                    // without a deceleration (program end) at the joint's limit
                    let a = if acceleration.is_finite() {
                        acceleration.min(MAX_STOP_DECELERATION)
                    } else {
                        limits.max_acceleration[j]
                    }
                    .max(1e-6);
                    (state.q[j], state.qd[j]) =
                        step_velocity(state.q[j], state.qd[j], 0.0, limits.max_speed[j], a, dt);
                }
                if state.is_still(1e-12) {
                    Progress::Done
                } else {
                    Progress::Moving
                }
            }
            Motion::Speed { qd, acceleration } => {
                for j in 0..6 {
                    let a = acceleration.min(limits.max_acceleration[j]).max(1e-6);
                    (state.q[j], state.qd[j]) =
                        step_velocity(state.q[j], state.qd[j], qd[j], limits.max_speed[j], a, dt);
                }
                Progress::Moving
            }
            Motion::Joint {
                target,
                speed,
                acceleration,
                blend,
                target_tcp,
            } => {
                for j in 0..6 {
                    (state.q[j], state.qd[j]) = step_toward(
                        state.q[j],
                        state.qd[j],
                        target[j],
                        speed[j],
                        acceleration[j],
                        dt,
                    );
                }
                if state.q == *target && state.is_still(0.0) {
                    Progress::Done
                } else if *blend > 0.0 {
                    let p = arm.fk(&state.q).translation;
                    let dist = ((p.x - target_tcp[0]).powi(2)
                        + (p.y - target_tcp[1]).powi(2)
                        + (p.z - target_tcp[2]).powi(2))
                    .sqrt();
                    if dist < *blend {
                        Progress::Done
                    } else {
                        Progress::Moving
                    }
                } else {
                    Progress::Moving
                }
            }
            Motion::Linear {
                start,
                end,
                profile,
                elapsed,
                time_scale,
                blend,
                setpoint,
            } => {
                *elapsed += dt / *time_scale;
                let s = if profile.distance > 0.0 {
                    profile.position(*elapsed) / profile.distance
                } else {
                    1.0
                };
                let pose = interpolate(start, end, s);
                let previous = *setpoint;
                match arm.ik_nearest(&pose, setpoint) {
                    Some(q) => *setpoint = q,
                    None => {
                        return Progress::Failed(format!(
                            "movel: no inverse kinematics solution for p{:?} ({:.0} % along the line)",
                            pose.to_ur(),
                            s * 100.0
                        ));
                    }
                }
                let k = 0.25 / dt;
                if *elapsed < profile.duration {
                    for j in 0..6 {
                        let wish =
                            (setpoint[j] - previous[j]) / dt + k * (setpoint[j] - state.q[j]);
                        (state.q[j], state.qd[j]) = step_velocity(
                            state.q[j],
                            state.qd[j],
                            wish,
                            limits.max_speed[j],
                            limits.max_acceleration[j],
                            dt,
                        );
                    }
                } else {
                    for j in 0..6 {
                        (state.q[j], state.qd[j]) = step_toward(
                            state.q[j],
                            state.qd[j],
                            setpoint[j],
                            limits.max_speed[j],
                            limits.max_acceleration[j],
                            dt,
                        );
                    }
                }
                let done_path = *elapsed >= profile.duration;
                let at_end = done_path && state.q == *setpoint && state.is_still(0.0);
                let in_blend = *blend > 0.0
                    && (arm.fk(&state.q).translation - end.translation).length() < *blend;
                if at_end || in_blend {
                    Progress::Done
                } else {
                    Progress::Moving
                }
            }
            Motion::Servo {
                target,
                feedforward,
                feedforward_left,
                gain,
            } => {
                let feedforward = if *feedforward_left > 0.0 {
                    *feedforward_left -= dt;
                    *feedforward
                } else {
                    [0.0; 6]
                };
                for j in 0..6 {
                    // proportional pull, never faster than the joint can still stop on the
                    // target (so a large step converges instead of oscillating on the
                    // acceleration limit), plus the target's own velocity
                    let e = target[j] - state.q[j];
                    let a = limits.max_acceleration[j].max(1e-9);
                    let v_stop = a * (-dt / 2.0 + (dt * dt / 4.0 + 2.0 * e.abs() / a).sqrt());
                    let wish = feedforward[j] + e.signum() * (*gain * e.abs()).min(v_stop);
                    (state.q[j], state.qd[j]) = step_velocity(
                        state.q[j],
                        state.qd[j],
                        wish,
                        limits.max_speed[j],
                        limits.max_acceleration[j],
                        dt,
                    );
                }
                Progress::Moving
            }
        };
        for j in 0..6 {
            state.qdd[j] = (state.qd[j] - before[j]) / dt;
        }
        progress
    }

    /// The joint set-point this motion aims at now (for RTDE `target_q`).
    pub fn target(&self, state: &JointState) -> Joints {
        match self {
            Motion::Joint { target, .. } | Motion::Servo { target, .. } => *target,
            Motion::Linear { setpoint, .. } => *setpoint,
            _ => state.q,
        }
    }
}

/// Servo gain (1/s) of `servoj`'s `gain` and `lookahead_time`, kept stable at the tick `dt`.
pub fn servo_gain(gain: f64, lookahead_time: f64, dt: f64) -> f64 {
    let lookahead = lookahead_time.clamp(0.03, 0.2);
    let gain = gain.clamp(100.0, 2000.0);
    (gain / (300.0 * lookahead)).min(0.5 / dt)
}

/// Pose a fraction `s` of the way from `a` to `b` (linear position, rotation-vector slerp).
pub fn interpolate(a: &Pose, b: &Pose, s: f64) -> Pose {
    let s = s.clamp(0.0, 1.0);
    let delta = rotvec_from_rotation(a.rotation.transpose() * b.rotation);
    Pose {
        rotation: a.rotation * rotation_from_rotvec(delta * s),
        translation: a.translation + (b.translation - a.translation) * s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use evade_kinematics::RobotModel;

    fn limits() -> Limits {
        let m = RobotModel::ur3();
        Limits {
            max_speed: m.max_speed,
            max_acceleration: m.acceleration,
        }
    }

    /// Run a motion to completion, checking limits each tick; returns (ticks, final state).
    fn run(
        motion: &mut Motion,
        state: &mut JointState,
        speed: &Joints,
        accel: &Joints,
        max_ticks: usize,
    ) -> usize {
        let arm = Arm::without_tool(RobotModel::ur3());
        let lim = limits();
        let dt = 0.002;
        for tick in 0..max_ticks {
            let before = *state;
            let p = motion.step(state, &lim, dt, &arm);
            for j in 0..6 {
                assert!(
                    state.qd[j].abs() <= speed[j] + 1e-9,
                    "tick {tick} joint {j} speed {}",
                    state.qd[j]
                );
                let acc = (state.qd[j] - before.qd[j]) / dt;
                assert!(
                    acc.abs() <= accel[j] + 1e-6,
                    "tick {tick} joint {j} accel {acc}"
                );
            }
            if p == Progress::Done {
                return tick + 1;
            }
        }
        max_ticks
    }

    #[test]
    fn trapezoid_shapes() {
        let t = Trapezoid::new(1.0, 1.0, 1.0, 0.0);
        assert!((t.duration - 2.0).abs() < 1e-12, "triangular: {t:?}");
        let t = Trapezoid::new(2.0, 1.0, 1.0, 0.0);
        assert!((t.duration - 3.0).abs() < 1e-12);
        assert!((t.position(1.5) - 1.0).abs() < 1e-12);
        assert!((t.position(3.0) - 2.0).abs() < 1e-12);
        let t = Trapezoid::new(2.0, 1.0, 1.0, 5.0);
        assert!((t.duration - 5.0).abs() < 1e-9, "{t:?}");
        assert!((t.position(5.0) - 2.0).abs() < 1e-9);
    }

    #[test]
    fn movej_reaches_target_within_limits_and_in_sync() {
        let arm = Arm::without_tool(RobotModel::ur3());
        let lim = limits();
        let mut state = JointState::at_rest([0.0, -1.57, 0.0, -1.57, 0.0, 0.0]);
        let target = [1.0, -1.2, 0.5, -1.57, 0.3, 2.0];
        let mut m = Motion::movej(&state, target, 1.4, 1.05, 0.0, 0.0, &lim, &arm);
        let ticks = run(
            &mut m,
            &mut state,
            &lim.max_speed,
            &lim.max_acceleration,
            20_000,
        );
        assert_eq!(state.q, target);
        // leading joint 6 (2 rad at v 1.05, a 1.4): 2/1.05 + 1.05/1.4 = 2.655 s
        let t = ticks as f64 * 0.002;
        assert!((t - 2.655).abs() < 0.05, "took {t}");
    }

    #[test]
    fn blended_start_and_stop_stay_within_limits() {
        let arm = Arm::without_tool(RobotModel::ur3());
        let lim = limits();
        let mut state = JointState::at_rest([0.0; 6]);
        let mut m = Motion::Speed {
            qd: [1.0, -1.0, 0.5, 0.0, 2.0, -2.0],
            acceleration: 1.4,
        };
        for _ in 0..1000 {
            m.step(&mut state, &lim, 0.002, &arm);
        }
        let mut m = Motion::movej(&state, [-0.5; 6], 1.4, 1.05, 0.0, 0.0, &lim, &arm);
        run(
            &mut m,
            &mut state,
            &lim.max_speed,
            &lim.max_acceleration,
            50_000,
        );
        assert_eq!(state.q, [-0.5; 6]);
        let mut m = Motion::Speed {
            qd: [1.0; 6],
            acceleration: 1.4,
        };
        for _ in 0..500 {
            m.step(&mut state, &lim, 0.002, &arm);
        }
        let mut m = Motion::Stop { acceleration: 1.0 };
        run(&mut m, &mut state, &lim.max_speed, &[1.0; 6], 50_000);
        assert!(state.is_still(0.0));
    }

    #[test]
    fn stopj_decelerates_at_the_requested_rate() {
        let arm = Arm::without_tool(RobotModel::ur3());
        let lim = limits();
        let dt = 0.002;
        for a in [0.5, 2.0, 8.0] {
            let v0 = 1.0;
            let mut state = JointState {
                q: [0.0; 6],
                qd: [v0, 0.0, 0.0, 0.0, 0.0, 0.0],
                qdd: [0.0; 6],
            };
            let mut m = Motion::Stop { acceleration: a };
            let mut ticks = 0;
            while !state.is_still(0.0) {
                m.step(&mut state, &lim, dt, &arm);
                ticks += 1;
                assert!(ticks < 100_000);
            }
            let t = ticks as f64 * dt;
            assert!((t - v0 / a).abs() <= dt, "a = {a}: stopped after {t} s");
            let d = v0 * v0 / (2.0 * a);
            assert!(
                (state.q[0] - d).abs() < v0 * dt,
                "a = {a}: {} vs {d}",
                state.q[0]
            );
        }
    }

    #[test]
    fn servo_tracks_a_moving_target() {
        let arm = Arm::without_tool(RobotModel::ur3());
        let lim = limits();
        let mut state = JointState::at_rest([0.0; 6]);
        let dt = 0.002;
        let mut prev = [0.0; 6];
        for k in 1..=1500 {
            let t = k as f64 * dt;
            let target = [0.3 * (1.0 - (t).cos()); 6];
            let ff: Joints = std::array::from_fn(|j| (target[j] - prev[j]) / dt);
            prev = target;
            let mut m = Motion::Servo {
                target,
                feedforward: ff,
                feedforward_left: 3.0 * dt,
                gain: servo_gain(300.0, 0.1, dt),
            };
            m.step(&mut state, &lim, dt, &arm);
            if k > 500 {
                assert!(
                    (state.q[0] - target[0]).abs() < 0.01,
                    "k {k}: {} vs {}",
                    state.q[0],
                    target[0]
                );
            }
        }
    }

    /// A program that falls behind (no new `servoj` for many ticks) leaves the arm braking to
    /// its last target, not settling `feedforward / gain` beyond it.
    #[test]
    fn a_late_servo_target_is_held_not_run_past() {
        let arm = Arm::without_tool(RobotModel::ur3());
        let lim = limits();
        let dt = 0.002;
        let run = |feedforward_left: f64| {
            let mut state = JointState::at_rest([0.0; 6]);
            let servo = |target: Joints| Motion::Servo {
                target,
                feedforward: [0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
                feedforward_left,
                gain: servo_gain(300.0, 0.1, dt),
            };
            // Moving at 0.5 rad/s along joint 1 with the target keeping up...
            let mut target = [0.0; 6];
            for _ in 0..400 {
                target[0] += 0.5 * dt;
                servo(target).step(&mut state, &lim, dt, &arm);
            }
            // ...then the program stalls for 1 s on its last target.
            let mut m = servo(target);
            let mut beyond = f64::MIN;
            for _ in 0..500 {
                m.step(&mut state, &lim, dt, &arm);
                beyond = beyond.max(state.q[0] - target[0]);
            }
            (beyond, state.q[0] - target[0])
        };
        let (beyond, rest) = run(3.0 * dt);
        assert!(rest.abs() < 0.002, "at rest {rest} from the target");
        // A feed-forward that never expires keeps the arm far beyond it (the braking
        // overshoot on the way is the same: the joint's acceleration limit).
        let (beyond_old, rest_old) = run(f64::INFINITY);
        assert!(rest_old > 0.04, "{rest_old}");
        assert!(beyond <= beyond_old + 1e-9, "{beyond} vs {beyond_old}");
    }

    #[test]
    fn movel_moves_the_tcp_in_a_straight_line() {
        let arm = Arm::without_tool(RobotModel::ur3());
        let lim = limits();
        let q0 = [0.0, -1.2, 1.2, -1.57, -1.57, 0.0];
        let mut state = JointState::at_rest(q0);
        let start = arm.fk(&q0);
        let mut goal = start;
        goal.translation.z -= 0.05;
        let mut m = Motion::movel(&state, goal.to_ur(), 1.2, 0.1, 0.0, 0.0, &lim, &arm).unwrap();
        let mut done = false;
        for _ in 0..5000 {
            let p = m.step(&mut state, &lim, 0.002, &arm);
            let tcp = arm.fk(&state.q).translation;
            assert!(
                (tcp.x - start.translation.x).abs() < 2e-3
                    && (tcp.y - start.translation.y).abs() < 2e-3
            );
            if p == Progress::Done {
                done = true;
                break;
            }
        }
        assert!(done);
        assert!((arm.fk(&state.q).translation - goal.translation).length() < 1e-6);
    }
}
