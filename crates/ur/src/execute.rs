//! Executing a validated trajectory on a controller, with monitoring.
//!
//! Nothing moves unless it went through [`ValidatedTrajectory::validate`]: the only way to get
//! a `ValidatedTrajectory` is that function, which checks the sample invariants, the model's
//! joint position and speed limits, and hands every consecutive pair of samples to the caller's
//! [`MotionCheck`] (the collision checker). [`RobotLink::execute`] takes nothing else.
//!
//! During execution every RTDE sample is checked, in this order: connection alive and data
//! fresh; safety mode (protective stop → [`UrError::ProtectiveStop`], any other stop →
//! [`UrError::SafetyStop`]); robot mode still RUNNING; distance of `actual_q` from the validated
//! path within the tolerance (else [`UrError::Deviation`]). Any failure sends a stop program (and
//! the servo loop's finish command), then returns the typed error: no retry, ever.
//!
//! Three methods ([`Method`]): a `movej` program through the primary interface, a `servoj`
//! loop fed through RTDE input registers, or the seed's follower protocol.

use std::net::{SocketAddr, ToSocketAddrs};
use std::time::{Duration, Instant};

use evade_kinematics::{Joints, RobotModel};
use evade_planner::Trajectory;
use tracing::{info, warn};

use crate::dashboard::DashboardClient;
use crate::error::{Result, UrError};
use crate::follower::{FollowOptions, FollowerProgram, FollowerServer, follower_program};
use crate::primary::PrimaryClient;
use crate::rtde::wire::Value;
use crate::rtde::{InputRecipe, RtdeClient, RtdeOptions, RtdeStream, Sample, StreamOptions};
use crate::script::{
    MovejParams, ServojLayout, ServojParams, decimate, movej_program, servoj_command,
    servoj_program, servoj_status, stop_program,
};
use crate::state::{RobotMode, RuntimeState, SafetyMode};

/// The collision (or any other) check a trajectory must pass before it can be sent.
pub trait MotionCheck {
    /// `Err(reason)` if moving in a straight joint-space line from `from` to `to` is not
    /// allowed (e.g. in collision).
    fn check_segment(&mut self, from: &Joints, to: &Joints) -> std::result::Result<(), String>;
}

impl<F> MotionCheck for F
where
    F: FnMut(&Joints, &Joints) -> std::result::Result<(), String>,
{
    fn check_segment(&mut self, from: &Joints, to: &Joints) -> std::result::Result<(), String> {
        self(from, to)
    }
}

/// A trajectory that passed validation. Only [`ValidatedTrajectory::validate`] makes one.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidatedTrajectory {
    trajectory: Trajectory,
    model: String,
}

impl ValidatedTrajectory {
    /// Validates `trajectory` for `model`: at least 2 samples, matching lengths, `t[0] = 0`,
    /// strictly increasing finite times, finite positions within the position limits, planned
    /// speeds and finite-difference speeds within the model's maximum (+5 % for the latter),
    /// and every consecutive segment accepted by `check`.
    pub fn validate(
        trajectory: Trajectory,
        model: &RobotModel,
        check: &mut dyn MotionCheck,
    ) -> Result<ValidatedTrajectory> {
        let bad = |index: usize, reason: String| UrError::Invalid { index, reason };
        let n = trajectory.t.len();
        if n < 2 {
            return Err(bad(0, format!("needs at least 2 samples, has {n}")));
        }
        if trajectory.q.len() != n || trajectory.qd.len() != n {
            return Err(bad(
                0,
                format!(
                    "t, q, qd lengths differ ({n}, {}, {})",
                    trajectory.q.len(),
                    trajectory.qd.len()
                ),
            ));
        }
        if trajectory.t[0] != 0.0 {
            return Err(bad(0, format!("t[0] must be 0, is {}", trajectory.t[0])));
        }
        for i in 0..n {
            let (t, q, qd) = (trajectory.t[i], &trajectory.q[i], &trajectory.qd[i]);
            if !t.is_finite() || q.iter().chain(qd).any(|v| !v.is_finite()) {
                return Err(bad(i, "non-finite value".into()));
            }
            if i > 0 && t <= trajectory.t[i - 1] {
                return Err(bad(
                    i,
                    format!("time {t} not after {}", trajectory.t[i - 1]),
                ));
            }
            if let Some((j, v)) = model.limit_violation(q) {
                let [lo, hi] = model.position_limits[j];
                return Err(bad(
                    i,
                    format!(
                        "joint {j} = {v:.4} rad outside [{lo:.4}, {hi:.4}] of {}",
                        model.name
                    ),
                ));
            }
            for (j, (v, max)) in qd.iter().zip(&model.max_speed).enumerate() {
                if v.abs() > max * (1.0 + 1e-9) {
                    return Err(bad(
                        i,
                        format!(
                            "joint {j} speed {v:.4} rad/s above the {} limit {max:.4}",
                            model.name
                        ),
                    ));
                }
            }
            if i > 0 {
                let dt = t - trajectory.t[i - 1];
                for (j, ((a, b), max)) in q
                    .iter()
                    .zip(&trajectory.q[i - 1])
                    .zip(&model.max_speed)
                    .enumerate()
                {
                    let v = (a - b).abs() / dt;
                    if v > max * 1.05 {
                        return Err(bad(
                            i,
                            format!(
                                "joint {j} moves {v:.4} rad/s between samples (limit {max:.4})"
                            ),
                        ));
                    }
                }
                check
                    .check_segment(&trajectory.q[i - 1], q)
                    .map_err(|reason| bad(i - 1, reason))?;
            }
        }
        Ok(ValidatedTrajectory {
            trajectory,
            model: model.name.clone(),
        })
    }

    /// The trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// The model it was validated for.
    pub fn model(&self) -> &str {
        &self.model
    }

    /// First sample.
    pub fn start(&self) -> Joints {
        self.trajectory.q[0]
    }

    /// Last sample.
    pub fn goal(&self) -> Joints {
        self.trajectory.q[self.trajectory.q.len() - 1]
    }
}

/// Distance of joint positions from a piecewise-linear joint path, tracked incrementally.
#[derive(Clone, Debug)]
pub struct PathTracker {
    q: Vec<Joints>,
    cursor: usize,
}

impl PathTracker {
    /// Search window ahead of the last closest segment.
    const WINDOW: usize = 256;

    /// Tracks the path through `q`.
    pub fn new(q: Vec<Joints>) -> PathTracker {
        PathTracker { q, cursor: 0 }
    }

    /// The largest per-joint deviation of `p` from the path and its joint. Searches a window
    /// around the previous closest segment, and the whole path if that window is far off.
    pub fn deviation(&mut self, p: &Joints, tolerance: f64) -> (f64, usize) {
        let lo = self.cursor.saturating_sub(4);
        let hi = (self.cursor + Self::WINDOW).min(self.q.len().saturating_sub(1));
        let mut best = self.search(p, lo, hi.max(lo));
        if best.0 > tolerance {
            best = self.search(p, 0, self.q.len().saturating_sub(1));
        }
        self.cursor = best.2;
        (best.0, best.1)
    }

    fn search(&self, p: &Joints, lo: usize, hi: usize) -> (f64, usize, usize) {
        let mut best = (f64::INFINITY, 0, lo);
        if self.q.len() == 1 {
            let (d, j) = inf_norm(p, &self.q[0]);
            return (d, j, 0);
        }
        for i in lo..hi.max(lo + 1).min(self.q.len() - 1) {
            let (a, b) = (&self.q[i], &self.q[i + 1]);
            let mut num = 0.0;
            let mut den = 0.0;
            for j in 0..6 {
                num += (p[j] - a[j]) * (b[j] - a[j]);
                den += (b[j] - a[j]) * (b[j] - a[j]);
            }
            let s = if den > 0.0 {
                (num / den).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let on: Joints = std::array::from_fn(|j| a[j] + s * (b[j] - a[j]));
            let (d, j) = inf_norm(p, &on);
            if d < best.0 {
                best = (d, j, i);
            }
        }
        best
    }
}

fn inf_norm(a: &Joints, b: &Joints) -> (f64, usize) {
    (0..6)
        .map(|j| ((a[j] - b[j]).abs(), j))
        .fold((0.0, 0), |m, x| if x.0 > m.0 { x } else { m })
}

/// How to send the motion.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// A `movej` program through the primary interface: samples decimated so the controller's
    /// chords stay within `chord_tolerance` rad of the validated path; `blend` is the blend
    /// radius in metres (0 = exact stops; a blend cuts corners, keep it within the planner's
    /// clearance).
    Movej {
        /// `movej` acceleration and speed.
        params: MovejParams,
        /// Allowed chord error, rad.
        chord_tolerance: f64,
        /// Blend radius, m.
        blend: f64,
    },
    /// A `servoj` loop fed through RTDE input registers, one target per controller period.
    Servoj {
        /// `servoj` parameters (`dt` should be the controller period).
        params: ServojParams,
    },
    /// The seed's follower protocol: evade listens on `listen`, the robot program connects to
    /// `robot_host` (evade's address as the robot sees it) and the bound port.
    Follower {
        /// Where evade listens (127.0.0.1:0 on loopback).
        listen: SocketAddr,
        /// The host the robot program connects to.
        robot_host: String,
        /// Waypoint selection and deviation check.
        options: FollowOptions,
    },
}

impl Method {
    /// A short name for reports.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Movej { .. } => "movej",
            Method::Servoj { .. } => "servoj",
            Method::Follower { .. } => "follower",
        }
    }

    /// `movej` with exact stops and 1 mrad chords.
    pub fn movej() -> Method {
        Method::Movej {
            params: MovejParams::default(),
            chord_tolerance: 1e-3,
            blend: 0.0,
        }
    }
}

/// Monitoring limits.
#[derive(Clone, Debug, PartialEq)]
pub struct ExecuteOptions {
    /// Largest allowed deviation of `actual_q` from the validated path, rad per joint.
    pub tolerance: f64,
    /// The robot must start within this of the trajectory's start, rad per joint.
    pub start_tolerance: f64,
    /// Done when within this of the goal (and nearly still), rad per joint.
    pub goal_tolerance: f64,
    /// No RTDE sample for this long is a lost connection.
    pub stale_after: Duration,
    /// Allowed time = duration × `time_factor` + `time_margin`.
    pub time_factor: f64,
    /// See `time_factor`.
    pub time_margin: Duration,
    /// The program sent to the controller must be known to run (see the monitor's
    /// `program_seen`: token, connection or motion) within this, or the motion fails.
    pub start_timeout: Duration,
}

impl Default for ExecuteOptions {
    fn default() -> ExecuteOptions {
        ExecuteOptions {
            tolerance: 0.05,
            start_tolerance: 0.01,
            goal_tolerance: 2e-3,
            stale_after: Duration::from_millis(250),
            time_factor: 3.0,
            time_margin: Duration::from_secs(5),
            start_timeout: Duration::from_secs(2),
        }
    }
}

/// What an execution did.
#[derive(Clone, Debug, PartialEq)]
pub struct ExecutionReport {
    /// The method.
    pub method: &'static str,
    /// RTDE samples monitored.
    pub samples: u64,
    /// Wall time from sending to done, s.
    pub duration: f64,
    /// Largest deviation from the path, rad.
    pub max_deviation: f64,
    /// RMS deviation, rad.
    pub rms_deviation: f64,
    /// Final distance from the goal (max over joints), rad.
    pub final_error: f64,
    /// Packages the controller skipped meanwhile.
    pub skipped: u64,
    /// Waypoints / targets sent.
    pub commands: usize,
}

/// Addresses of a controller's interfaces.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoints {
    /// RTDE (30004).
    pub rtde: SocketAddr,
    /// Primary (30001) or secondary (30002) interface for scripts.
    pub script: SocketAddr,
    /// Dashboard (29999), optional: used to `stop` on failure as well.
    pub dashboard: Option<SocketAddr>,
}

impl Endpoints {
    /// The standard ports on `host`.
    pub fn standard(host: &str) -> Result<Endpoints> {
        Endpoints::on(
            host,
            crate::rtde::RTDE_PORT,
            crate::primary::PRIMARY_PORT,
            crate::dashboard::DASHBOARD_PORT,
        )
    }

    /// Given ports on `host` (RTDE, primary interface for scripts, dashboard).
    pub fn on(host: &str, rtde: u16, primary: u16, dashboard: u16) -> Result<Endpoints> {
        let resolve = |port: u16| -> Result<SocketAddr> {
            (host, port)
                .to_socket_addrs()
                .map_err(|e| UrError::io(format!("resolving {host}:{port}"), e))?
                .next()
                .ok_or_else(|| UrError::Usage(format!("{host} resolved to nothing")))
        };
        Ok(Endpoints {
            rtde: resolve(rtde)?,
            script: resolve(primary)?,
            dashboard: Some(resolve(dashboard)?),
        })
    }
}

/// The RTDE variables the monitor reads.
pub fn monitor_variables(layout: &ServojLayout) -> Vec<String> {
    vec![
        "timestamp".into(),
        "actual_q".into(),
        "actual_qd".into(),
        "robot_mode".into(),
        "safety_mode".into(),
        "runtime_state".into(),
        layout.status_register(),
        layout.token_register(),
    ]
}

/// Open connections to a controller, ready to execute motions.
#[derive(Debug)]
pub struct RobotLink {
    rtde: RtdeStream,
    primary: PrimaryClient,
    dashboard: Option<DashboardClient>,
    servo: InputRecipe,
    layout: ServojLayout,
    period: f64,
}

impl RobotLink {
    /// Connects RTDE (monitor recipe at the controller's full rate + the servo input recipe),
    /// the script interface and, if given, the dashboard.
    pub fn connect(
        endpoints: &Endpoints,
        layout: ServojLayout,
        timeout: Duration,
    ) -> Result<RobotLink> {
        let mut rtde = RtdeClient::connect(
            endpoints.rtde,
            &RtdeOptions {
                timeout,
                prefer_v2: true,
            },
        )?;
        let frequency = rtde.controller_version().max_frequency();
        let vars = monitor_variables(&layout);
        let names: Vec<&str> = vars.iter().map(String::as_str).collect();
        rtde.setup_outputs(&names, frequency)?;
        let inputs = layout.input_names();
        let input_names: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let servo = rtde.setup_inputs(&input_names)?;
        let mut hold = vec![Value::Int32(servoj_command::HOLD), Value::Int32(0)];
        hold.extend([Value::Double(0.0); 6]);
        rtde.send_inputs(&servo, &hold)?;
        let rtde = rtde.start_streaming(StreamOptions {
            stale_after: Duration::from_millis(250),
        })?;
        let primary = PrimaryClient::connect(endpoints.script, timeout)?;
        let dashboard = match endpoints.dashboard {
            Some(a) => Some(DashboardClient::connect(a, timeout)?),
            None => None,
        };
        Ok(RobotLink {
            rtde,
            primary,
            dashboard,
            servo,
            layout,
            period: 1.0 / frequency,
        })
    }

    /// The RTDE stream (for state reads).
    pub fn rtde(&self) -> &RtdeStream {
        &self.rtde
    }

    /// The dashboard client, if connected.
    pub fn dashboard(&mut self) -> Option<&mut DashboardClient> {
        self.dashboard.as_mut()
    }

    /// The primary-interface client.
    pub fn primary(&mut self) -> &mut PrimaryClient {
        &mut self.primary
    }

    /// Stops any motion: servo finish command, a `stopj` program, dashboard `stop`. Errors are
    /// logged (this runs on the failure path).
    pub fn stop(&mut self) {
        let mut finish = vec![Value::Int32(servoj_command::FINISH), Value::Int32(0)];
        finish.extend([Value::Double(0.0); 6]);
        if let Err(e) = self.rtde.send_inputs(&self.servo, &finish) {
            warn!("stop: servo finish not sent: {e}");
        }
        if let Err(e) = self.primary.send_script(&stop_program(4.0)) {
            warn!("stop: stop program not sent: {e}");
        }
        if let Some(d) = self.dashboard.as_mut()
            && let Err(e) = d.stop()
        {
            warn!("stop: dashboard stop failed: {e}");
        }
    }

    /// Executes a validated trajectory by `method`, monitoring every RTDE sample.
    pub fn execute(
        &mut self,
        trajectory: &ValidatedTrajectory,
        method: &Method,
        options: &ExecuteOptions,
    ) -> Result<ExecutionReport> {
        let first = self.rtde.next(options.stale_after)?;
        ready(&first, trajectory, options)?;
        let traj = trajectory.trajectory();
        let allowed = traj.duration() * options.time_factor + options.time_margin.as_secs_f64();
        let mut mon = Monitor {
            tracker: PathTracker::new(traj.q.clone()),
            goal: trajectory.goal(),
            options: options.clone(),
            started: Instant::now(),
            allowed,
            samples: 0,
            sum_sq: 0.0,
            max_dev: 0.0,
            last_q: first.actual_q().unwrap_or(trajectory.start()),
            skipped_at_start: self.rtde.stats().skipped,
            program_seen: false,
        };
        info!(
            method = method.name(),
            duration = traj.duration(),
            "executing trajectory"
        );
        let result = match method {
            Method::Movej {
                params,
                chord_tolerance,
                blend,
            } => self.run_movej(traj, params, *chord_tolerance, *blend, &mut mon),
            Method::Servoj { params } => self.run_servoj(traj, params, &mut mon),
            Method::Follower {
                listen,
                robot_host,
                options: follow,
            } => self.run_follower(traj, *listen, robot_host, follow, &mut mon),
        };
        match result {
            Ok(commands) => Ok(ExecutionReport {
                method: method.name(),
                samples: mon.samples,
                duration: mon.started.elapsed().as_secs_f64(),
                max_deviation: mon.max_dev,
                rms_deviation: if mon.samples > 0 {
                    (mon.sum_sq / mon.samples as f64).sqrt()
                } else {
                    0.0
                },
                final_error: inf_norm(&mon.last_q, &mon.goal).0,
                skipped: self.rtde.stats().skipped - mon.skipped_at_start,
                commands,
            }),
            Err(e) => {
                warn!("motion failed, stopping the robot: {e}");
                self.stop();
                Err(e)
            }
        }
    }

    fn run_movej(
        &mut self,
        traj: &Trajectory,
        params: &MovejParams,
        chord_tolerance: f64,
        blend: f64,
        mon: &mut Monitor,
    ) -> Result<usize> {
        let waypoints = decimate(&traj.t, &traj.q, chord_tolerance, blend);
        let program = movej_program("evade_move", &waypoints, params);
        self.primary.send_script(&program)?;
        loop {
            let s = mon.observe(&self.rtde)?;
            if !mon.program_seen
                && s.runtime_state() == Some(RuntimeState::Playing)
                && s.actual_qd()
                    .is_some_and(|qd| qd.iter().any(|v| v.abs() > 0.01))
            {
                mon.program_seen = true;
            }
            if mon.at_goal(&s) {
                return Ok(waypoints.len());
            }
        }
    }

    fn run_servoj(
        &mut self,
        traj: &Trajectory,
        params: &ServojParams,
        mon: &mut Monitor,
    ) -> Result<usize> {
        let token = program_token();
        let program = servoj_program("evade_servo", &self.layout, params, token);
        let token_reg = self.layout.token_register();
        // The HOLD carries the token: the program waits for it before it obeys any command,
        // so a FINISH an earlier stop left in the register cannot end the new loop (the HOLD
        // goes after it on the RTDE socket; the program goes on another socket).
        let hold = self.targets(servoj_command::HOLD, token, &traj.q[0]);
        self.rtde.send_inputs(&self.servo, &hold)?;
        self.primary.send_script(&program)?;
        let status_reg = self.layout.status_register();
        // Wait for the loop to report RUNNING.
        loop {
            let s = mon.observe(&self.rtde)?;
            if s.get(&status_reg).and_then(Value::as_i64) == Some(i64::from(servoj_status::RUNNING))
                && s.get(&token_reg).and_then(Value::as_i64) == Some(i64::from(token))
            {
                mon.program_seen = true;
                break;
            }
        }
        let mut sent = 0usize;
        let mut previous_ts: Option<f64> = None;
        // The trajectory's clock. It follows the controller's, but after a gap in the stream
        // (this PC stalled, samples were skipped) it advances by at most two periods: the
        // target never jumps ahead, which would make the servo rush joint by joint (each at
        // its own speed limit) off the validated path. A stall delays the motion instead.
        let mut t = 0.0;
        let mut finishing = false;
        loop {
            let s = mon.observe(&self.rtde)?;
            let ts = s.timestamp().unwrap_or(mon.started.elapsed().as_secs_f64());
            if let Some(p) = previous_ts {
                t += (ts - p).clamp(0.0, 2.0 * self.period);
            }
            previous_ts = Some(ts);
            // Target for the next period: the trajectory at t + dt, linearly interpolated.
            let target = sample_at(traj, t + self.period);
            if !finishing {
                sent += 1;
                let cmd = self.targets(servoj_command::SERVO, sent as i32, &target);
                self.rtde.send_inputs(&self.servo, &cmd)?;
                if t + self.period >= traj.duration() && mon.at_goal(&s) {
                    finishing = true;
                    let cmd = self.targets(servoj_command::FINISH, sent as i32, &target);
                    self.rtde.send_inputs(&self.servo, &cmd)?;
                }
            } else if s.get(&status_reg).and_then(Value::as_i64)
                == Some(i64::from(servoj_status::FINISHED))
            {
                return Ok(sent);
            }
        }
    }

    fn run_follower(
        &mut self,
        traj: &Trajectory,
        listen: SocketAddr,
        robot_host: &str,
        follow: &FollowOptions,
        mon: &mut Monitor,
    ) -> Result<usize> {
        let server = FollowerServer::bind(listen)?;
        let port = server.local_addr()?.port();
        let program = follower_program(&FollowerProgram {
            host: robot_host.to_string(),
            port,
            acceleration: evade_kinematics::MOVEJ_DEFAULT_ACCELERATION,
            speed: 1.05,
            teach_end: None,
        });
        self.primary.send_script(&program)?;
        let session = loop {
            // Keep monitoring while the robot program connects.
            mon.observe(&self.rtde)?;
            match server.accept(Duration::from_millis(1)) {
                Ok(s) => {
                    mon.program_seen = true;
                    break s;
                }
                Err(UrError::Timeout { .. }) => continue,
                Err(e) => return Err(e),
            }
        };
        let samples = traj.q.clone();
        let follow = *follow;
        let worker = std::thread::Builder::new()
            .name("follower".into())
            .spawn(move || session.follow(&samples, &follow))
            .map_err(|e| UrError::io("spawning the follower thread", e))?;
        loop {
            if worker.is_finished() {
                let report = worker
                    .join()
                    .map_err(|_| UrError::Follower("follower thread panicked".into()))??;
                // Let the last motion settle in the monitor.
                loop {
                    let s = mon.observe(&self.rtde)?;
                    if mon.at_goal(&s) {
                        return Ok(report.sent.len());
                    }
                }
            }
            if let Err(e) = mon.observe(&self.rtde) {
                // Stop first so the robot program ends and the worker's socket closes.
                self.stop();
                let _ = worker.join();
                return Err(e);
            }
        }
    }

    fn targets(&self, command: i32, seq: i32, q: &Joints) -> Vec<Value> {
        let mut v = vec![Value::Int32(command), Value::Int32(seq)];
        v.extend(q.iter().map(|x| Value::Double(*x)));
        v
    }
}

/// A token for one streaming program: differs between programs of one run and, with high
/// probability, between runs (it mixes in the clock).
fn program_token() -> i32 {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let clock = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    ((clock ^ n.wrapping_mul(0x9e37_79b9)) & 0x3fff_ffff) as i32 + 1
}

fn ready(s: &Sample, trajectory: &ValidatedTrajectory, options: &ExecuteOptions) -> Result<()> {
    if let Some(m) = s.safety_mode()
        && m.stops_motion()
    {
        return Err(UrError::Usage(format!(
            "robot not ready to move: safety mode {m}"
        )));
    }
    if let Some(m) = s.robot_mode()
        && m != RobotMode::Running
    {
        return Err(UrError::Usage(format!(
            "robot not ready to move: robot mode {m} (power on and release the brakes)"
        )));
    }
    let q = s
        .actual_q()
        .ok_or_else(|| UrError::Usage("RTDE recipe lacks actual_q".into()))?;
    let (d, j) = inf_norm(&q, &trajectory.start());
    if d > options.start_tolerance {
        return Err(UrError::Usage(format!(
            "robot is not at the trajectory start: joint {j} is {d:.4} rad away (limit {:.4})",
            options.start_tolerance
        )));
    }
    Ok(())
}

/// The trajectory's joints at time `t` (clamped), linearly interpolated.
pub fn sample_at(traj: &Trajectory, t: f64) -> Joints {
    let n = traj.t.len();
    if t <= 0.0 || n == 1 {
        return traj.q[0];
    }
    if t >= traj.t[n - 1] {
        return traj.q[n - 1];
    }
    let i = traj.t.partition_point(|&x| x <= t).clamp(1, n - 1);
    let (t0, t1) = (traj.t[i - 1], traj.t[i]);
    let s = (t - t0) / (t1 - t0);
    std::array::from_fn(|j| traj.q[i - 1][j] + s * (traj.q[i][j] - traj.q[i - 1][j]))
}

struct Monitor {
    tracker: PathTracker,
    goal: Joints,
    options: ExecuteOptions,
    started: Instant,
    allowed: f64,
    samples: u64,
    sum_sq: f64,
    max_dev: f64,
    last_q: Joints,
    skipped_at_start: u64,
    /// Whether the program running on the controller is known to be ours: the servo loop's
    /// status register says RUNNING, the follower program connected, or (movej) a program
    /// PLAYING while the arm moves. A bare PLAYING is not enough: a stop program of an earlier
    /// failure may start late and end just after ours was sent.
    program_seen: bool,
}

impl Monitor {
    /// Waits for the next sample and checks it; any failure is the error to report.
    fn observe(&mut self, rtde: &RtdeStream) -> Result<Sample> {
        let at = self.started.elapsed().as_secs_f64();
        if at > self.allowed {
            return Err(UrError::MotionTimeout {
                seconds: self.allowed,
            });
        }
        let s = match rtde.next(self.options.stale_after) {
            Ok(s) => s,
            Err(UrError::Stale { .. }) | Err(UrError::ConnectionLost(_)) => {
                return Err(UrError::ConnectionLost(format!(
                    "RTDE monitor (no data for {:.0} ms)",
                    self.options.stale_after.as_secs_f64() * 1e3
                )));
            }
            Err(e) => return Err(e),
        };
        let q = s
            .actual_q()
            .ok_or_else(|| UrError::Usage("RTDE recipe lacks actual_q".into()))?;
        self.last_q = q;
        match s.safety_mode() {
            Some(SafetyMode::ProtectiveStop) => return Err(UrError::ProtectiveStop { at, q }),
            Some(m) if m.stops_motion() => return Err(UrError::SafetyStop { mode: m, at }),
            _ => {}
        }
        if let Some(m) = s.robot_mode()
            && m != RobotMode::Running
        {
            return Err(UrError::RobotModeChanged { mode: m, at });
        }
        // Once our program is known to run (see `program_seen`), STOPPED short of the goal is
        // a dashboard or pendant stop, or the program ended (or failed) early: waiting longer
        // would only end in the timeout.
        if self.program_seen
            && s.runtime_state() == Some(RuntimeState::Stopped)
            && !self.near_goal()
        {
            return Err(UrError::ProgramStopped { at, q });
        }
        if !self.program_seen && at > self.options.start_timeout.as_secs_f64() {
            return Err(UrError::ProgramNotStarted {
                seconds: self.options.start_timeout.as_secs_f64(),
            });
        }
        let (d, joint) = self.tracker.deviation(&q, self.options.tolerance);
        self.samples += 1;
        self.sum_sq += d * d;
        self.max_dev = self.max_dev.max(d);
        if d > self.options.tolerance {
            return Err(UrError::Deviation {
                joint,
                deviation: d,
                tolerance: self.options.tolerance,
                at,
            });
        }
        Ok(s)
    }

    fn near_goal(&self) -> bool {
        inf_norm(&self.last_q, &self.goal).0 <= self.options.goal_tolerance
    }

    fn at_goal(&self, s: &Sample) -> bool {
        let near = self.near_goal();
        let still = s
            .actual_qd()
            .map(|qd| qd.iter().all(|v| v.abs() < 0.01))
            .unwrap_or(true);
        near && still
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: usize) -> Trajectory {
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.1).collect();
        let q: Vec<Joints> = (0..n)
            .map(|i| [i as f64 * 0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect();
        let qd = vec![[0.1, 0.0, 0.0, 0.0, 0.0, 0.0]; n];
        Trajectory { t, q, qd }
    }

    fn ok(_: &Joints, _: &Joints) -> std::result::Result<(), String> {
        Ok(())
    }

    #[test]
    fn validation_accepts_good_and_names_bad_samples() {
        let model = RobotModel::ur3();
        assert!(ValidatedTrajectory::validate(line(5), &model, &mut ok).is_ok());
        let mut bad = line(5);
        bad.q[3][0] = 100.0;
        match ValidatedTrajectory::validate(bad, &model, &mut ok) {
            Err(UrError::Invalid { index, .. }) => assert_eq!(index, 3),
            other => panic!("expected Invalid, got {other:?}"),
        }
        let mut collide = |a: &Joints, _: &Joints| {
            if a[0] > 0.015 {
                Err("hits the table".to_string())
            } else {
                Ok(())
            }
        };
        match ValidatedTrajectory::validate(line(5), &model, &mut collide) {
            Err(UrError::Invalid { index, reason }) => {
                assert_eq!(index, 2);
                assert!(reason.contains("table"));
            }
            other => panic!("expected Invalid, got {other:?}"),
        }
        let mut t = line(5);
        t.t[2] = t.t[1];
        assert!(ValidatedTrajectory::validate(t, &model, &mut ok).is_err());
        assert!(ValidatedTrajectory::validate(line(1), &model, &mut ok).is_err());
    }

    #[test]
    fn tracker_measures_distance_to_path() {
        let mut tr = PathTracker::new(line(11).q);
        let (d, _) = tr.deviation(&[0.05, 0.0, 0.0, 0.0, 0.0, 0.0], 0.1);
        assert!(d < 1e-12);
        let (d, j) = tr.deviation(&[0.06, 0.02, 0.0, 0.0, 0.0, 0.0], 0.1);
        assert!((d - 0.02).abs() < 1e-12);
        assert_eq!(j, 1);
        let (d, _) = tr.deviation(&[0.5, 0.0, 0.0, 0.0, 0.0, 0.0], 0.1);
        assert!((d - 0.4).abs() < 1e-9);
    }

    #[test]
    fn sampling_interpolates_and_clamps() {
        let t = line(3);
        assert_eq!(sample_at(&t, -1.0), t.q[0]);
        assert_eq!(sample_at(&t, 5.0), t.q[2]);
        assert!((sample_at(&t, 0.05)[0] - 0.005).abs() < 1e-12);
    }
}
