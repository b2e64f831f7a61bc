//! The controller core: robot state machine, motion integration on the controller clock,
//! collision checking, programs, registers — everything the servers and the URScript
//! interpreter share, behind one mutex and one tick condition variable.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use evade_kinematics::{Arm, Joints, Pose};
use evade_ur::state::{RobotMode, RuntimeState, SafetyMode};

use crate::motion::{JointState, Limits, Motion, MotionRequest, Progress, servo_gain};
use crate::registers::{RegisterId, RegisterValue, Registers};
use crate::script::{
    Host, HostError, Interpreter, Readout, ScriptError, ScriptErrorKind, WatchdogAction,
};
use crate::{Config, SimError};

/// Most log entries kept (older ones are dropped).
pub const MAX_LOG: usize = 1000;

/// One controller log line (`textmsg`, program errors, RTDE text messages, safety events).
#[derive(Clone, Debug, PartialEq)]
pub struct LogEntry {
    /// Controller time, s.
    pub time: f64,
    /// Who wrote it (`URScript`, `RTDE`, `safety`, `controller`…).
    pub source: String,
    /// The text.
    pub text: String,
}

/// Where a program came from (for messages).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ProgramOrigin {
    /// Primary (30001) or secondary (30002) interface.
    Interface(&'static str),
    /// Dashboard `load` + `play`.
    Dashboard(String),
    /// An in-process caller.
    Api,
}

/// How the last program ended.
#[derive(Clone, Debug, PartialEq)]
pub struct ProgramOutcome {
    /// The program's number (counts from 1).
    pub program_id: u64,
    /// `None` when it ran to its end.
    pub error: Option<ScriptError>,
}

/// The last contact found by the collision check.
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionEvent {
    /// Controller time, s.
    pub time: f64,
    /// Joints at contact.
    pub q: Joints,
    /// Human-readable description (link and object).
    pub description: String,
}

/// Tracking statistics: how far the actual joints were from the target joints while a
/// program was moving the arm.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tracking {
    /// Ticks sampled.
    pub samples: u64,
    /// Largest per-joint |target − actual|, rad.
    pub max_error: f64,
    /// Sum of squared max-joint errors (for the RMS).
    pub sum_sq_error: f64,
}

impl Tracking {
    /// Root-mean-square of the per-tick largest joint error, rad.
    pub fn rms_error(&self) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            (self.sum_sq_error / self.samples as f64).sqrt()
        }
    }
}

/// A copy of the controller state, taken once per tick (what RTDE streams).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Tick counter.
    pub tick: u64,
    /// Controller time since start, s.
    pub time: f64,
    /// Actual joints, velocities, accelerations.
    pub joints: JointState,
    /// Target joints.
    pub target_q: Joints,
    /// Target joint velocities.
    pub target_qd: Joints,
    /// Actual TCP pose `[x, y, z, rx, ry, rz]`.
    pub actual_tcp: [f64; 6],
    /// Actual TCP speed (linear m/s, angular rad/s).
    pub actual_tcp_speed: [f64; 6],
    /// Target TCP pose.
    pub target_tcp: [f64; 6],
    /// Elbow position, m.
    pub elbow: [f64; 3],
    /// Robot mode.
    pub robot_mode: RobotMode,
    /// Safety mode.
    pub safety_mode: SafetyMode,
    /// Program runtime state.
    pub runtime_state: RuntimeState,
    /// Registers.
    pub registers: Registers,
    /// Speed slider fraction (RTDE input `speed_slider_fraction`).
    pub speed_fraction: f64,
    /// Digital outputs: standard 0–7 in bits 0–7, configurable 0–7 in bits 8–15, tool 0–1 in
    /// bits 16–17 (RTDE `actual_digital_output_bits`).
    pub digital_outputs: u64,
    /// Standard analog outputs 0 and 1, as a ratio 0…1 of their range.
    pub analog_outputs: [f64; 2],
    /// Their domains: bit 0 output 0, bit 1 output 1; set: voltage, clear: current.
    pub analog_output_voltage: u8,
    /// Collisions counted so far.
    pub collisions: u64,
    /// TCP offset (flange → TCP) `[x, y, z, rx, ry, rz]`.
    pub tcp_offset: [f64; 6],
}

/// A summary for callers and tests.
#[derive(Clone, Debug, PartialEq)]
pub struct Status {
    /// The latest per-tick snapshot.
    pub snapshot: Snapshot,
    /// Program id of the running (or last) program.
    pub program_id: u64,
    /// How the last finished program ended.
    pub last_outcome: Option<ProgramOutcome>,
    /// Last collision.
    pub last_collision: Option<CollisionEvent>,
    /// Tracking statistics since start (or the last [`Controller::reset_tracking`]).
    pub tracking: Tracking,
    /// Open popup text, if any.
    pub popup: Option<String>,
}

struct Watchdog {
    variable: String,
    min_frequency: f64,
    action: WatchdogAction,
    armed_at: f64,
}

pub(crate) struct ProgramSlot {
    /// Incremented for every program; a running interpreter whose id differs must stop.
    pub id: u64,
    pub runtime: RuntimeState,
    pub stop_reason: Option<String>,
    pub thread: Option<JoinHandle<()>>,
    pub last_outcome: Option<ProgramOutcome>,
    pub outcomes: VecDeque<ProgramOutcome>,
    pub loaded: Option<(String, String)>,
}

pub(crate) struct State {
    pub tick: u64,
    pub time: f64,
    pub joints: JointState,
    pub motion: Motion,
    pub motion_id: u64,
    pub motion_done: bool,
    pub motion_error: Option<String>,
    pub speed_until: Option<f64>,
    pub last_servo_target: Option<Joints>,
    pub robot_mode: RobotMode,
    pub mode_change: Option<(RobotMode, f64)>,
    pub pending_release: bool,
    pub safety_mode: SafetyMode,
    pub protective_stop_at: Option<f64>,
    pub program: ProgramSlot,
    pub registers: Registers,
    pub input_owners: HashMap<String, u64>,
    pub input_updated: HashMap<String, f64>,
    watchdogs: Vec<Watchdog>,
    pub log: VecDeque<LogEntry>,
    pub collisions: u64,
    pub in_contact: bool,
    pub last_collision: Option<CollisionEvent>,
    pub tracking: Tracking,
    pub popup: Option<String>,
    pub arm: Arm,
    pub speed_fraction: f64,
    pub digital_outputs: u64,
    pub analog_outputs: [f64; 2],
    pub analog_output_voltage: u8,
    pub snapshot: Snapshot,
    /// The last [`HISTORY_TICKS`] snapshots, oldest first: an RTDE sender woken late (the
    /// clock caught up several ticks at once) still sends every tick, as a controller does.
    history: VecDeque<Snapshot>,
    prev_tcp: Pose,
}

/// Snapshots kept for late RTDE senders (0.128 s at 500 Hz).
const HISTORY_TICKS: usize = 64;

/// Collision checking of the simulated arm against a scene.
pub trait CollisionCheck: Send + Sync {
    /// `Some(description)` when the arm at `q` touches something.
    fn contact(&self, q: &Joints) -> Option<String>;
}

pub(crate) struct Shared {
    pub config: Config,
    pub limits: Limits,
    pub dt: f64,
    pub state: Mutex<State>,
    pub tick_cv: Condvar,
    pub shutdown: Arc<AtomicBool>,
    pub collision: Option<Box<dyn CollisionCheck>>,
    next_conn_id: Mutex<u64>,
}

/// A cheap, clonable view of the running controller: state, programs, safety, registers.
#[derive(Clone)]
pub struct Controller {
    pub(crate) shared: Arc<Shared>,
}

fn lock(shared: &Shared) -> MutexGuard<'_, State> {
    // a panicking holder cannot leave the state half-updated in a way that matters more than
    // stopping the simulator would: keep serving
    shared.state.lock().unwrap_or_else(|p| p.into_inner())
}

impl State {
    fn push_log(&mut self, source: &str, text: String) {
        if self.log.len() >= MAX_LOG {
            self.log.pop_front();
        }
        tracing::info!(source, "{text}");
        self.log.push_back(LogEntry {
            time: self.time,
            source: source.to_string(),
            text,
        });
    }

    fn stop_program(&mut self, reason: &str) {
        if matches!(
            self.program.runtime,
            RuntimeState::Playing
                | RuntimeState::Paused
                | RuntimeState::Pausing
                | RuntimeState::Resuming
        ) {
            self.program.stop_reason = Some(reason.to_string());
            self.program.runtime = RuntimeState::Stopping;
        }
    }

    fn freeze(&mut self) {
        self.joints.qd = [0.0; 6];
        self.joints.qdd = [0.0; 6];
        self.motion = Motion::Hold;
        self.motion_done = true;
    }

    fn can_move(&self) -> bool {
        self.robot_mode == RobotMode::Running && !self.safety_mode.stops_motion()
    }
}

impl Controller {
    pub(crate) fn new(
        config: Config,
        shutdown: Arc<AtomicBool>,
        collision: Option<Box<dyn CollisionCheck>>,
    ) -> Controller {
        let arm = Arm::new(config.model.clone(), config.flange_from_tcp);
        let limits = Limits {
            max_speed: config.model.max_speed,
            max_acceleration: config.max_acceleration.unwrap_or(config.model.acceleration),
        };
        let dt = 1.0 / config.rate_hz;
        let joints = JointState::at_rest(config.initial_q);
        let (robot_mode, safety_mode) = if config.start_running {
            (RobotMode::Running, SafetyMode::Normal)
        } else {
            (RobotMode::PowerOff, SafetyMode::Normal)
        };
        let tcp = arm.fk(&joints.q);
        let snapshot = Snapshot {
            tick: 0,
            time: 0.0,
            joints,
            target_q: joints.q,
            target_qd: [0.0; 6],
            actual_tcp: tcp.to_ur(),
            actual_tcp_speed: [0.0; 6],
            target_tcp: tcp.to_ur(),
            elbow: [0.0; 3],
            robot_mode,
            safety_mode,
            runtime_state: RuntimeState::Stopped,
            registers: Registers::default(),
            speed_fraction: 1.0,
            digital_outputs: 0,
            analog_outputs: [0.0; 2],
            analog_output_voltage: 0,
            collisions: 0,
            tcp_offset: config.flange_from_tcp.to_ur(),
        };
        let state = State {
            tick: 0,
            time: 0.0,
            joints,
            motion: Motion::Hold,
            motion_id: 0,
            motion_done: true,
            motion_error: None,
            speed_until: None,
            last_servo_target: None,
            robot_mode,
            mode_change: None,
            pending_release: false,
            safety_mode,
            protective_stop_at: None,
            program: ProgramSlot {
                id: 0,
                runtime: RuntimeState::Stopped,
                stop_reason: None,
                thread: None,
                last_outcome: None,
                outcomes: VecDeque::new(),
                loaded: None,
            },
            registers: Registers::default(),
            input_owners: HashMap::new(),
            input_updated: HashMap::new(),
            watchdogs: Vec::new(),
            log: VecDeque::new(),
            collisions: 0,
            in_contact: false,
            last_collision: None,
            tracking: Tracking::default(),
            popup: None,
            arm,
            speed_fraction: 1.0,
            digital_outputs: 0,
            analog_outputs: [0.0; 2],
            analog_output_voltage: 0,
            snapshot,
            history: VecDeque::with_capacity(HISTORY_TICKS),
            prev_tcp: tcp,
        };
        let shared = Shared {
            config,
            limits,
            dt,
            state: Mutex::new(state),
            tick_cv: Condvar::new(),
            shutdown,
            collision,
            next_conn_id: Mutex::new(0),
        };
        let c = Controller {
            shared: Arc::new(shared),
        };
        {
            let mut st = c.lock();
            c.update_snapshot(&mut st);
            if let Some(check) = &c.shared.collision
                && let Some(what) = check.contact(&st.joints.q)
            {
                st.in_contact = true;
                st.push_log(
                    "safety",
                    format!("warning: the start configuration already touches the scene ({what})"),
                );
            }
        }
        c
    }

    pub(crate) fn lock(&self) -> MutexGuard<'_, State> {
        lock(&self.shared)
    }

    pub(crate) fn next_connection_id(&self) -> u64 {
        let mut id = self
            .shared
            .next_conn_id
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        *id += 1;
        *id
    }

    /// The configuration it runs with.
    pub fn config(&self) -> &Config {
        &self.shared.config
    }

    /// Controller period, s.
    pub fn step_time(&self) -> f64 {
        self.shared.dt
    }

    /// Whether shutdown was requested.
    pub fn is_shutting_down(&self) -> bool {
        self.shared.shutdown.load(Ordering::SeqCst)
    }

    // ------------------------------------------------------------------ clock

    /// The tick loop: absolute deadlines `start + n·dt`, so timing never drifts; after a stall
    /// of more than 50 ticks the schedule restarts from now instead of bursting.
    pub(crate) fn run_clock(&self) {
        let dt = Duration::from_secs_f64(self.shared.dt);
        let mut start = Instant::now();
        let mut n: u32 = 0;
        while !self.is_shutting_down() {
            n = n.wrapping_add(1);
            let deadline = start + dt * n;
            let now = Instant::now();
            if deadline > now {
                std::thread::sleep(deadline - now);
            } else if now - deadline > dt * 50 {
                start = now;
                n = 0;
            }
            self.tick();
        }
        // stop any program and wake everyone
        let mut st = self.lock();
        st.stop_program("controller shutting down");
        drop(st);
        self.shared.tick_cv.notify_all();
    }

    /// Advance the controller by one tick (used by the clock thread).
    pub(crate) fn tick(&self) {
        let dt = self.shared.dt;
        let mut st = self.lock();
        st.tick += 1;
        st.time = st.tick as f64 * dt;
        let time = st.time;
        // robot mode transitions (power on → idle, brake release → running)
        if let Some((mode, at)) = st.mode_change
            && time >= at
        {
            st.mode_change = None;
            st.robot_mode = mode;
            if mode == RobotMode::Running {
                st.push_log("controller", "brakes released, robot running".into());
            }
            if mode == RobotMode::Idle && st.pending_release {
                st.pending_release = false;
                let t = self.shared.config.brake_release_time.as_secs_f64();
                st.mode_change = Some((RobotMode::Running, time + t));
            }
        }
        // motion
        let arm = st.arm.clone();
        if st.can_move() {
            let paused = matches!(
                st.program.runtime,
                RuntimeState::Paused | RuntimeState::Pausing
            );
            if paused {
                let mut hold = Motion::Stop {
                    acceleration: f64::INFINITY,
                };
                let mut j = st.joints;
                hold.step(&mut j, &self.shared.limits, dt, &arm);
                st.joints = j;
                if st.program.runtime == RuntimeState::Pausing && st.joints.is_still(0.0) {
                    st.program.runtime = RuntimeState::Paused;
                }
            } else {
                if let Some(until) = st.speed_until
                    && time >= until
                {
                    st.speed_until = None;
                }
                // speed slider: the trajectory clock runs at `speed_fraction` × real time (all
                // motions, as the controller's speed scaling does); the state keeps the
                // trajectory-time velocities, the snapshot reports the real ones
                let scale = st.speed_fraction;
                let mut motion = std::mem::replace(&mut st.motion, Motion::Hold);
                let mut j = st.joints;
                let progress = if scale > 1e-6 {
                    motion.step(&mut j, &self.shared.limits, dt * scale, &arm)
                } else {
                    Progress::Moving
                };
                st.joints = j;
                st.motion = motion;
                match progress {
                    Progress::Done => st.motion_done = true,
                    Progress::Moving => {}
                    Progress::Failed(msg) => {
                        st.motion_error = Some(msg);
                        st.motion = Motion::Stop {
                            acceleration: f64::INFINITY,
                        };
                    }
                }
            }
            // joint position limits
            if let Some((joint, value)) = self.shared.config.model.limit_violation(&st.joints.q) {
                self.protective_stop_locked(
                    &mut st,
                    format!(
                        "joint {} position {value:.4} rad outside its limits",
                        joint + 1
                    ),
                );
            }
            // tracking statistics while a program runs
            if st.program.runtime == RuntimeState::Playing && !matches!(st.motion, Motion::Hold) {
                let target = st.motion.target(&st.joints);
                let err = (0..6)
                    .map(|k| (target[k] - st.joints.q[k]).abs())
                    .fold(0.0, f64::max);
                st.tracking.samples += 1;
                st.tracking.max_error = st.tracking.max_error.max(err);
                st.tracking.sum_sq_error += err * err;
            }
        } else {
            st.joints.qd = [0.0; 6];
            st.joints.qdd = [0.0; 6];
        }
        // collision check
        if let Some(check) = &self.shared.collision {
            let contact = check.contact(&st.joints.q);
            match contact {
                Some(what) if !st.in_contact => {
                    st.in_contact = true;
                    st.collisions += 1;
                    let q = st.joints.q;
                    st.last_collision = Some(CollisionEvent {
                        time,
                        q,
                        description: what.clone(),
                    });
                    self.protective_stop_locked(&mut st, format!("collision detected: {what}"));
                }
                Some(_) => {}
                None => st.in_contact = false,
            }
        }
        // watchdogs
        let mut fired = None;
        for w in &st.watchdogs {
            let last = st
                .input_updated
                .get(&w.variable)
                .copied()
                .unwrap_or(w.armed_at)
                .max(w.armed_at);
            if w.min_frequency > 0.0 && time - last > 1.0 / w.min_frequency {
                fired = Some((w.variable.clone(), w.action, w.min_frequency));
                break;
            }
        }
        if let Some((var, action, freq)) = fired {
            st.watchdogs.clear();
            let text = format!("RTDE watchdog: input `{var}` not updated at {freq} Hz");
            st.push_log("RTDE", text.clone());
            match action {
                WatchdogAction::Ignore => {}
                WatchdogAction::Pause => {
                    if st.program.runtime == RuntimeState::Playing {
                        st.program.runtime = RuntimeState::Pausing;
                    }
                }
                WatchdogAction::Stop => {
                    st.stop_program(&text);
                    st.motion = Motion::Stop {
                        acceleration: f64::INFINITY,
                    };
                }
            }
        }
        self.update_snapshot(&mut st);
        drop(st);
        self.shared.tick_cv.notify_all();
    }

    fn update_snapshot(&self, st: &mut State) {
        let dt = self.shared.dt;
        let tcp = st.arm.fk(&st.joints.q);
        let target_q = st.motion.target(&st.joints);
        let target_tcp = st.arm.fk(&target_q);
        let dp = (tcp.translation - st.prev_tcp.translation) / dt;
        let dr =
            evade_kinematics::rotvec_from_rotation(tcp.rotation * st.prev_tcp.rotation.transpose())
                / dt;
        st.prev_tcp = tcp;
        let frames = st.arm.link_frames(&st.joints.q);
        let elbow = frames.frames[2].translation;
        let target_qd = match &st.motion {
            Motion::Hold | Motion::Stop { .. } => [0.0; 6],
            _ => st.joints.qd,
        };
        let scale = st.speed_fraction;
        let mut joints = st.joints;
        joints.qd = joints.qd.map(|v| v * scale);
        joints.qdd = joints.qdd.map(|a| a * scale * scale);
        let target_qd = target_qd.map(|v| v * scale);
        st.snapshot = Snapshot {
            tick: st.tick,
            time: st.time,
            joints,
            target_q,
            target_qd,
            actual_tcp: tcp.to_ur(),
            actual_tcp_speed: [dp.x, dp.y, dp.z, dr.x, dr.y, dr.z],
            target_tcp: target_tcp.to_ur(),
            elbow: [elbow.x, elbow.y, elbow.z],
            robot_mode: st.robot_mode,
            safety_mode: st.safety_mode,
            runtime_state: st.program.runtime,
            registers: st.registers.clone(),
            speed_fraction: st.speed_fraction,
            digital_outputs: st.digital_outputs,
            analog_outputs: st.analog_outputs,
            analog_output_voltage: st.analog_output_voltage,
            collisions: st.collisions,
            tcp_offset: st.arm.flange_from_tcp().to_ur(),
        };
        if st.history.len() == HISTORY_TICKS {
            st.history.pop_front();
        }
        let snapshot = st.snapshot.clone();
        st.history.push_back(snapshot);
    }

    fn protective_stop_locked(&self, st: &mut State, reason: String) {
        if st.safety_mode != SafetyMode::ProtectiveStop {
            st.safety_mode = SafetyMode::ProtectiveStop;
            st.protective_stop_at = Some(st.time);
            st.push_log("safety", format!("protective stop: {reason}"));
        }
        st.freeze();
        st.stop_program(&format!("protective stop: {reason}"));
    }

    // ------------------------------------------------------------------ queries

    /// The latest per-tick snapshot, with robot mode, safety mode and program state as of now.
    pub fn snapshot(&self) -> Snapshot {
        let st = self.lock();
        let mut snapshot = st.snapshot.clone();
        snapshot.robot_mode = st.robot_mode;
        snapshot.safety_mode = st.safety_mode;
        snapshot.runtime_state = st.program.runtime;
        snapshot
    }

    /// A full status summary (modes and program state as of now, motion as of the last tick).
    pub fn status(&self) -> Status {
        let st = self.lock();
        let mut snapshot = st.snapshot.clone();
        snapshot.robot_mode = st.robot_mode;
        snapshot.safety_mode = st.safety_mode;
        snapshot.runtime_state = st.program.runtime;
        Status {
            snapshot,
            program_id: st.program.id,
            last_outcome: st.program.last_outcome.clone(),
            last_collision: st.last_collision.clone(),
            tracking: st.tracking,
            popup: st.popup.clone(),
        }
    }

    /// Collisions counted since start (each new contact with the scene counts once).
    pub fn collisions(&self) -> u64 {
        self.lock().collisions
    }

    /// Tracking statistics.
    pub fn tracking(&self) -> Tracking {
        self.lock().tracking
    }

    /// Reset the tracking statistics.
    pub fn reset_tracking(&self) {
        self.lock().tracking = Tracking::default();
    }

    /// The controller log (oldest first).
    pub fn log(&self) -> Vec<LogEntry> {
        self.lock().log.iter().cloned().collect()
    }

    /// Append a line to the controller log.
    pub fn add_log(&self, source: &str, text: &str) {
        self.lock().push_log(source, text.to_string());
    }

    /// Wait (≤ `timeout`) until `pred` holds for the status; returns whether it did.
    pub fn wait_until(&self, timeout: Duration, mut pred: impl FnMut(&Status) -> bool) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            if pred(&self.status()) {
                return true;
            }
            let now = Instant::now();
            if now >= deadline || self.is_shutting_down() {
                return false;
            }
            let st = self.lock();
            let _ = self
                .shared
                .tick_cv
                .wait_timeout(st, (deadline - now).min(Duration::from_millis(20)));
        }
    }

    /// Block until the controller clock has advanced past `tick` (≤ `timeout`); returns the
    /// snapshot of the first tick after `tick` (from the history, so a late caller walking tick
    /// by tick misses none), or the oldest kept.
    pub(crate) fn wait_tick_after(&self, tick: u64, timeout: Duration) -> Option<Snapshot> {
        let deadline = Instant::now() + timeout;
        let mut st = self.lock();
        loop {
            if st.snapshot.tick > tick {
                // The first tick after `tick` (the oldest kept when it is older still).
                let next = st.history.iter().find(|s| s.tick > tick);
                return Some(next.unwrap_or(&st.snapshot).clone());
            }
            let now = Instant::now();
            if now >= deadline || self.is_shutting_down() {
                return None;
            }
            st = self
                .shared
                .tick_cv
                .wait_timeout(st, deadline - now)
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    // ------------------------------------------------------------------ state machine

    /// `power on`: POWER_OFF → POWER_ON → (after `power_on_time`) IDLE. Refused during an
    /// emergency stop.
    pub fn power_on(&self) -> Result<(), SimError> {
        let mut st = self.lock();
        if st.safety_mode.is_emergency_stop() {
            return Err(SimError::Refused(format!(
                "cannot power on: safety mode {}",
                st.safety_mode
            )));
        }
        if matches!(
            st.robot_mode,
            RobotMode::PowerOff | RobotMode::Booting | RobotMode::ConfirmSafety
        ) {
            st.robot_mode = RobotMode::PowerOn;
            let boot = self.shared.config.power_on_time.as_secs_f64();
            st.mode_change = Some((RobotMode::Idle, st.time + boot));
            st.push_log("controller", "powering on".into());
        }
        Ok(())
    }

    /// `brake release`: IDLE → RUNNING after `brake_release_time` (from POWER_OFF it powers
    /// on first, as the real controller does).
    pub fn brake_release(&self) -> Result<(), SimError> {
        let mut st = self.lock();
        if st.safety_mode.is_emergency_stop() {
            return Err(SimError::Refused(format!(
                "cannot release brakes: safety mode {}",
                st.safety_mode
            )));
        }
        match st.robot_mode {
            RobotMode::Idle => {
                let t = self.shared.config.brake_release_time.as_secs_f64();
                st.mode_change = Some((RobotMode::Running, st.time + t));
            }
            RobotMode::PowerOff
            | RobotMode::PowerOn
            | RobotMode::Booting
            | RobotMode::ConfirmSafety => {
                if st.robot_mode != RobotMode::PowerOn {
                    st.robot_mode = RobotMode::PowerOn;
                    let boot = self.shared.config.power_on_time.as_secs_f64();
                    st.mode_change = Some((RobotMode::Idle, st.time + boot));
                }
                st.pending_release = true;
            }
            _ => {}
        }
        Ok(())
    }

    /// `power off`: stops any program, brakes engage.
    pub fn power_off(&self) {
        let mut st = self.lock();
        st.stop_program("power off");
        st.freeze();
        st.robot_mode = RobotMode::PowerOff;
        st.mode_change = None;
        st.pending_release = false;
        st.push_log("controller", "powering off".into());
        drop(st);
        self.shared.tick_cv.notify_all();
    }

    /// Trigger a protective stop (as a collision does).
    pub fn protective_stop(&self, reason: &str) {
        let mut st = self.lock();
        self.protective_stop_locked(&mut st, reason.to_string());
        drop(st);
        self.shared.tick_cv.notify_all();
    }

    /// `unlock protective stop`: accepted `unlock_delay` after the stop (5 s on real robots).
    /// `Ok(false)` when not in a protective stop.
    pub fn unlock_protective_stop(&self) -> Result<bool, SimError> {
        let mut st = self.lock();
        if st.safety_mode != SafetyMode::ProtectiveStop {
            return Ok(false);
        }
        let since = st.time - st.protective_stop_at.unwrap_or(st.time);
        let delay = self.shared.config.unlock_delay.as_secs_f64();
        if since < delay {
            return Err(SimError::Refused(format!(
                "protective stop {since:.1} s ago: unlocking is accepted {delay:.1} s after occurrence"
            )));
        }
        st.safety_mode = SafetyMode::Normal;
        st.protective_stop_at = None;
        st.push_log("safety", "protective stop released".into());
        Ok(true)
    }

    /// Inject an emergency stop (`SYSTEM_EMERGENCY_STOP` or `ROBOT_EMERGENCY_STOP`): the
    /// program stops, the arm stops and powers off.
    pub fn emergency_stop(&self, mode: SafetyMode) {
        let mode = if mode.is_emergency_stop() {
            mode
        } else {
            SafetyMode::RobotEmergencyStop
        };
        let mut st = self.lock();
        st.safety_mode = mode;
        st.stop_program(&format!("emergency stop ({mode})"));
        st.freeze();
        st.robot_mode = RobotMode::PowerOff;
        st.mode_change = None;
        st.pending_release = false;
        st.push_log("safety", format!("emergency stop: {mode}"));
        drop(st);
        self.shared.tick_cv.notify_all();
    }

    /// Release an emergency stop: safety back to NORMAL, the robot stays powered off.
    pub fn release_emergency_stop(&self) {
        let mut st = self.lock();
        if st.safety_mode.is_emergency_stop() {
            st.safety_mode = SafetyMode::Normal;
            st.push_log("safety", "emergency stop released".into());
        }
    }

    /// `restart safety`: from a violation or fault back to NORMAL, powered off.
    pub fn restart_safety(&self) {
        let mut st = self.lock();
        if matches!(
            st.safety_mode,
            SafetyMode::Violation | SafetyMode::Fault | SafetyMode::ProtectiveStop
        ) {
            st.safety_mode = SafetyMode::Normal;
            st.protective_stop_at = None;
            st.stop_program("restart safety");
            st.freeze();
            st.robot_mode = RobotMode::PowerOff;
        }
    }

    /// Put the arm at `q`, at rest (only while no program runs and the arm is still).
    pub fn set_joint_positions(&self, q: Joints) -> Result<(), SimError> {
        let mut st = self.lock();
        if st.program.runtime != RuntimeState::Stopped || !st.joints.is_still(0.0) {
            return Err(SimError::Refused(
                "cannot move the arm by hand while a program runs".into(),
            ));
        }
        if let Some((j, v)) = self.shared.config.model.limit_violation(&q) {
            return Err(SimError::Refused(format!(
                "joint {} = {v} rad is outside its limits",
                j + 1
            )));
        }
        st.joints = JointState::at_rest(q);
        st.motion = Motion::Hold;
        st.in_contact = self
            .shared
            .collision
            .as_ref()
            .is_some_and(|c| c.contact(&q).is_some());
        self.update_snapshot(&mut st);
        Ok(())
    }

    /// Close the popup (unblocks a blocking `popup`).
    pub fn close_popup(&self) {
        self.lock().popup = None;
        self.shared.tick_cv.notify_all();
    }

    /// Show a popup (dashboard `popup`).
    pub fn show_popup(&self, text: &str) {
        self.lock().popup = Some(text.to_string());
    }

    // ------------------------------------------------------------------ registers

    /// Read a register.
    pub fn register(&self, id: RegisterId) -> Option<RegisterValue> {
        self.lock().registers.get(id)
    }

    /// Set the speed slider (what RTDE input `speed_slider_fraction` does), clamped to 0…1:
    /// every motion's trajectory clock runs at this fraction of real time.
    pub fn set_speed_fraction(&self, fraction: f64) {
        let f = if fraction.is_finite() { fraction } else { 1.0 };
        self.lock().speed_fraction = f.clamp(0.0, 1.0);
    }

    /// Write a register (any direction: tests and in-process callers may set inputs).
    pub fn set_register(&self, id: RegisterId, value: RegisterValue) -> bool {
        self.lock().registers.set(id, value)
    }

    // ------------------------------------------------------------------ programs

    /// Run a URScript program, replacing any running one. Refused unless the robot is RUNNING
    /// with safety NORMAL/REDUCED; returns the program id.
    pub fn run_program(&self, source: &str, origin: ProgramOrigin) -> Result<u64, SimError> {
        let mut st = self.lock();
        if !st.can_move() {
            let msg = format!(
                "cannot start a program: robot mode {}, safety mode {} (needs RUNNING and NORMAL)",
                st.robot_mode, st.safety_mode
            );
            st.push_log("controller", msg.clone());
            return Err(SimError::Refused(msg));
        }
        st.stop_program("replaced by a new program");
        st.program.id += 1;
        let id = st.program.id;
        st.program.runtime = RuntimeState::Playing;
        st.program.stop_reason = None;
        st.watchdogs.clear();
        let old = st.program.thread.take();
        drop(st);
        self.shared.tick_cv.notify_all();
        if let Some(old) = old {
            let _ = old.join();
        }
        let controller = self.clone();
        let source = source.to_string();
        let spawn = std::thread::Builder::new()
            .name(format!("urscript-{id}"))
            .stack_size(32 << 20)
            .spawn(move || controller.program_thread(id, &source, origin));
        match spawn {
            Ok(handle) => {
                let mut st = self.lock();
                // A program started from another connection in the meantime owns the slot;
                // this one sees the id change and ends by itself.
                if st.program.id == id {
                    st.program.thread = Some(handle);
                }
                Ok(id)
            }
            Err(e) => {
                let mut st = self.lock();
                st.program.runtime = RuntimeState::Stopped;
                Err(SimError::Io(format!(
                    "cannot start the interpreter thread: {e}"
                )))
            }
        }
    }

    fn program_thread(&self, id: u64, source: &str, origin: ProgramOrigin) {
        tracing::debug!(program_id = id, ?origin, "program started");
        let mut host = ControllerHost {
            controller: self.clone(),
            program_id: Some(id),
            kill: None,
        };
        let result = Interpreter::new(&mut host).run_source(source);
        let mut st = self.lock();
        let error = result.err();
        if let Some(e) = &error {
            let text = e.to_string();
            tracing::info!(program_id = id, "program ended: {text}");
            match e.kind {
                ScriptErrorKind::Stopped => st.push_log("controller", text),
                _ => st.push_log("URScript", text),
            }
        }
        if st.program.id == id {
            st.program.runtime = RuntimeState::Stopped;
            st.program.stop_reason = None;
            st.watchdogs.clear();
            if !matches!(st.motion, Motion::Hold) || !st.joints.is_still(0.0) {
                st.motion = Motion::Stop {
                    acceleration: f64::INFINITY,
                };
            }
            st.speed_until = None;
        }
        let outcome = ProgramOutcome {
            program_id: id,
            error,
        };
        if st.program.outcomes.len() >= 16 {
            st.program.outcomes.pop_front();
        }
        st.program.outcomes.push_back(outcome.clone());
        st.program.last_outcome = Some(outcome);
        drop(st);
        self.shared.tick_cv.notify_all();
    }

    /// Run a secondary program (`sec name(): … end`) to its end on the calling thread, beside
    /// the main program, which keeps running; it may read and write registers, log and use
    /// sockets, but not move the arm, `sleep` or `sync` (as on a real controller).
    pub fn run_secondary(&self, source: &str) -> Result<(), ScriptError> {
        let mut host = ControllerHost {
            controller: self.clone(),
            program_id: None,
            kill: None,
        };
        let result = Interpreter::new(&mut host).run_source(source);
        if let Err(e) = &result {
            self.lock()
                .push_log("URScript", format!("secondary program: {e}"));
        }
        result
    }

    /// Stop the running program (the arm decelerates at its acceleration limit).
    pub fn stop_program(&self, reason: &str) -> bool {
        let mut st = self.lock();
        let running = st.program.runtime != RuntimeState::Stopped;
        st.stop_program(reason);
        if running {
            st.motion = Motion::Stop {
                acceleration: f64::INFINITY,
            };
        }
        drop(st);
        self.shared.tick_cv.notify_all();
        running
    }

    /// Pause the running program (the arm decelerates and waits). `false` if none runs.
    pub fn pause_program(&self) -> bool {
        let mut st = self.lock();
        if st.program.runtime == RuntimeState::Playing {
            st.program.runtime = RuntimeState::Pausing;
            true
        } else {
            matches!(
                st.program.runtime,
                RuntimeState::Paused | RuntimeState::Pausing
            )
        }
    }

    /// Resume a paused program. `false` if none is paused.
    pub fn resume_program(&self) -> bool {
        let mut st = self.lock();
        if matches!(
            st.program.runtime,
            RuntimeState::Paused | RuntimeState::Pausing
        ) && st.can_move()
        {
            st.program.runtime = RuntimeState::Playing;
            drop(st);
            self.shared.tick_cv.notify_all();
            true
        } else {
            false
        }
    }

    /// Wait (≤ `timeout`) for program `id` to end; its outcome.
    pub fn wait_program(&self, id: u64, timeout: Duration) -> Option<ProgramOutcome> {
        let deadline = Instant::now() + timeout;
        let mut st = self.lock();
        loop {
            if let Some(o) = st.program.outcomes.iter().find(|o| o.program_id == id) {
                return Some(o.clone());
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            st = self
                .shared
                .tick_cv
                .wait_timeout(st, (deadline - now).min(Duration::from_millis(50)))
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    /// Load a program text under a name (dashboard `load`).
    pub fn load_program(&self, name: &str, source: String) {
        self.lock().program.loaded = Some((name.to_string(), source));
    }

    /// Name of the loaded program.
    pub fn loaded_program(&self) -> Option<String> {
        self.lock().program.loaded.as_ref().map(|(n, _)| n.clone())
    }

    /// Run the loaded program (dashboard `play`); resumes a paused program instead.
    pub fn play(&self) -> Result<(), SimError> {
        if self.resume_program() {
            return Ok(());
        }
        let loaded = self.lock().program.loaded.clone();
        let Some((name, source)) = loaded else {
            return Err(SimError::Refused("no program loaded".into()));
        };
        self.run_program(&source, ProgramOrigin::Dashboard(name))
            .map(|_| ())
    }

    /// Join the program thread at shutdown.
    pub(crate) fn join_program(&self) {
        let t = {
            let mut st = self.lock();
            st.stop_program("controller shutting down");
            st.program.thread.take()
        };
        self.shared.tick_cv.notify_all();
        if let Some(t) = t {
            let _ = t.join();
        }
    }

    // ------------------------------------------------------------------ RTDE inputs

    /// Claim input variables for connection `conn`; returns the names owned by others.
    pub(crate) fn claim_inputs(&self, conn: u64, names: &[String]) -> Vec<bool> {
        let mut st = self.lock();
        let in_use: Vec<bool> = names
            .iter()
            .map(|n| st.input_owners.get(n).is_some_and(|o| *o != conn))
            .collect();
        if !in_use.iter().any(|b| *b) {
            for n in names {
                st.input_owners.insert(n.clone(), conn);
            }
        }
        in_use
    }

    /// Release everything connection `conn` owned; `true` if it owned any input.
    pub(crate) fn release_inputs(&self, conn: u64) -> bool {
        let mut st = self.lock();
        let before = st.input_owners.len();
        st.input_owners.retain(|_, o| *o != conn);
        let owned = st.input_owners.len() != before;
        if owned
            && self.shared.config.stop_on_input_client_loss
            && st.program.runtime != RuntimeState::Stopped
        {
            let reason = "the RTDE client writing this program's inputs disconnected";
            st.push_log("controller", format!("stopping the program: {reason}"));
            st.stop_program(reason);
            st.motion = Motion::Stop {
                acceleration: f64::INFINITY,
            };
        }
        drop(st);
        self.shared.tick_cv.notify_all();
        owned
    }

    /// Apply one input value by variable name.
    pub(crate) fn apply_inputs(&self, values: &[(String, evade_ur::rtde::wire::Value)]) {
        use evade_ur::rtde::wire::Value as W;
        let mut st = self.lock();
        let time = st.time;
        // (mask, value) per output group: standard (bit 0), configurable (8), tool (16)
        let mut groups = [(0u8, 0u8); 3];
        let (mut analog_mask, mut analog_type, mut analog) = (0u8, 0u8, [None; 2]);
        for (name, v) in values {
            match (name.as_str(), v) {
                ("standard_analog_output_mask", W::Uint8(x)) => analog_mask = *x,
                ("standard_analog_output_type", W::Uint8(x)) => analog_type = *x,
                ("standard_analog_output_0", W::Double(x)) => analog[0] = Some(*x),
                ("standard_analog_output_1", W::Double(x)) => analog[1] = Some(*x),
                _ => {}
            }
            if let W::Uint8(x) = v {
                let slot = match name.as_str() {
                    "standard_digital_output_mask" => Some((0, true)),
                    "standard_digital_output" => Some((0, false)),
                    "configurable_digital_output_mask" => Some((1, true)),
                    "configurable_digital_output" => Some((1, false)),
                    "tool_digital_output_mask" => Some((2, true)),
                    "tool_digital_output" => Some((2, false)),
                    _ => None,
                };
                if let Some((g, is_mask)) = slot {
                    if is_mask {
                        groups[g].0 = *x;
                    } else {
                        groups[g].1 = *x;
                    }
                }
            }
        }
        for (k, value) in analog.into_iter().enumerate() {
            if analog_mask >> k & 1 == 1 {
                if let Some(x) = value {
                    st.analog_outputs[k] = x.clamp(0.0, 1.0);
                }
                let bit = 1u8 << k;
                st.analog_output_voltage = (st.analog_output_voltage & !bit) | (analog_type & bit);
            }
        }
        for (g, (mask, value)) in groups.into_iter().enumerate() {
            let mask = if g == 2 { mask & 0b11 } else { mask };
            let shift = 8 * g as u32;
            let m = u64::from(mask) << shift;
            st.digital_outputs = (st.digital_outputs & !m) | ((u64::from(value) << shift) & m);
        }
        for (name, v) in values {
            st.input_updated.insert(name.clone(), time);
            let reg = &mut st.registers;
            if let Some(n) = name
                .strip_prefix("input_int_register_")
                .and_then(|s| s.parse::<usize>().ok())
            {
                if let W::Int32(x) = v {
                    reg.set(RegisterId::InputInt(n), RegisterValue::Int(*x));
                }
            } else if let Some(n) = name
                .strip_prefix("input_double_register_")
                .and_then(|s| s.parse::<usize>().ok())
            {
                if let W::Double(x) = v {
                    reg.set(RegisterId::InputDouble(n), RegisterValue::Double(*x));
                }
            } else if let Some(n) = name
                .strip_prefix("input_bit_register_")
                .and_then(|s| s.parse::<usize>().ok())
            {
                if let W::Bool(x) = v {
                    reg.set(RegisterId::InputBit(n), RegisterValue::Bit(*x));
                }
            } else if name == "input_bit_registers0_to_31" {
                if let W::Uint32(x) = v {
                    Registers::unpack_bits(&mut reg.input_bit, 0, *x);
                }
            } else if name == "input_bit_registers32_to_63" {
                if let W::Uint32(x) = v {
                    Registers::unpack_bits(&mut reg.input_bit, 32, *x);
                }
            } else if name == "speed_slider_fraction"
                && let W::Double(x) = v
            {
                st.speed_fraction = x.clamp(0.0, 1.0);
            }
        }
    }
}

/// The interpreter's view of the controller for program `program_id`.
struct ControllerHost {
    controller: Controller,
    /// `None`: a secondary (`sec`) program, which runs beside the main one and may neither
    /// move the arm nor wait.
    program_id: Option<u64>,
    /// Set when this host's URScript thread is killed (`kill h`, or its program ended).
    kill: Option<Arc<AtomicBool>>,
}

impl ControllerHost {
    fn check(&self, st: &State) -> Result<(), HostError> {
        if self.kill.as_ref().is_some_and(|k| k.load(Ordering::SeqCst)) {
            return Err(HostError::Stopped("thread killed".into()));
        }
        let Some(program_id) = self.program_id else {
            if self.controller.is_shutting_down() {
                return Err(HostError::Stopped("controller shutting down".into()));
            }
            return Ok(());
        };
        if st.program.id != program_id {
            return Err(HostError::Stopped("replaced by a new program".into()));
        }
        if st.program.runtime == RuntimeState::Stopping
            || st.program.runtime == RuntimeState::Stopped
        {
            return Err(HostError::Stopped(
                st.program
                    .stop_reason
                    .clone()
                    .unwrap_or_else(|| "stopped".into()),
            ));
        }
        if self.controller.is_shutting_down() {
            return Err(HostError::Stopped("controller shutting down".into()));
        }
        Ok(())
    }

    /// Wait on the tick condition until `done(state)` (checking for stops).
    fn wait_for(
        &self,
        mut done: impl FnMut(&mut State) -> Result<bool, HostError>,
    ) -> Result<(), HostError> {
        let shared = &self.controller.shared;
        let mut st = lock(shared);
        loop {
            self.check(&st)?;
            if done(&mut st)? {
                return Ok(());
            }
            st = shared
                .tick_cv
                .wait_timeout(st, Duration::from_millis(50))
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    fn secondary_refuses(&self, what: &str) -> Result<(), HostError> {
        if self.program_id.is_none() {
            return Err(HostError::Failed(format!(
                "{what}: a secondary program (`sec`) may not move the arm or take physical time"
            )));
        }
        Ok(())
    }

    fn validate_joints(&self, what: &str, q: &Joints) -> Result<(), HostError> {
        if let Some((j, v)) = self.controller.shared.config.model.limit_violation(q) {
            let [lo, hi] = self.controller.shared.config.model.position_limits[j];
            return Err(HostError::Failed(format!(
                "{what}: joint {} target {v:.4} rad is outside its limits [{lo:.4}, {hi:.4}]",
                j + 1
            )));
        }
        Ok(())
    }
}

impl Host for ControllerHost {
    fn set_digital_out(&mut self, bit: u32, value: bool) {
        let mut st = self.controller.lock();
        if value {
            st.digital_outputs |= 1 << bit;
        } else {
            st.digital_outputs &= !(1 << bit);
        }
    }

    fn digital_outputs(&self) -> u64 {
        self.controller.lock().digital_outputs
    }

    fn thread_host(&self, kill: Arc<AtomicBool>) -> Self {
        ControllerHost {
            controller: self.controller.clone(),
            program_id: self.program_id,
            kill: Some(kill),
        }
    }

    fn poll(&mut self) -> Result<(), HostError> {
        if self.program_id.is_none() {
            return self.check(&self.controller.lock());
        }
        let shared = &self.controller.shared;
        let mut st = lock(shared);
        loop {
            self.check(&st)?;
            if !matches!(
                st.program.runtime,
                RuntimeState::Paused | RuntimeState::Pausing
            ) {
                return Ok(());
            }
            st = shared
                .tick_cv
                .wait_timeout(st, Duration::from_millis(50))
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    fn motion(&mut self, request: MotionRequest) -> Result<(), HostError> {
        self.secondary_refuses(request.function())?;
        self.poll()?;
        let shared = self.controller.shared.clone();
        let dt = shared.dt;
        let mut st = lock(&shared);
        self.check(&st)?;
        if !st.can_move() {
            return Err(HostError::Stopped(format!(
                "robot mode {}, safety mode {}",
                st.robot_mode, st.safety_mode
            )));
        }
        let arm = st.arm.clone();
        let name = request.function();
        st.motion_error = None;
        st.speed_until = None;
        let start_time = st.time;
        let mut block_for: Option<f64> = None;
        match request {
            MotionRequest::MoveJ { target, a, v, t, r } => {
                self.validate_joints(name, &target)?;
                if !(a > 0.0 && v > 0.0) {
                    return Err(HostError::Failed(format!(
                        "movej: a = {a} and v = {v} must be > 0"
                    )));
                }
                st.motion = Motion::movej(
                    &st.joints,
                    target,
                    a,
                    v,
                    t,
                    r.max(0.0),
                    &shared.limits,
                    &arm,
                );
                st.last_servo_target = None;
            }
            MotionRequest::MoveL { target, a, v, t, r } => {
                if !(a > 0.0 && v > 0.0) {
                    return Err(HostError::Failed(format!(
                        "movel: a = {a} and v = {v} must be > 0"
                    )));
                }
                st.motion = Motion::movel(
                    &st.joints,
                    target,
                    a,
                    v,
                    t,
                    r.max(0.0),
                    &shared.limits,
                    &arm,
                )
                .map_err(HostError::Failed)?;
                st.last_servo_target = None;
            }
            MotionRequest::ServoJ {
                target,
                t,
                lookahead_time,
                gain,
            } => {
                self.validate_joints(name, &target)?;
                let t = if t > 0.0 { t } else { dt };
                let feedforward = match st.last_servo_target {
                    Some(prev) if matches!(st.motion, Motion::Servo { .. }) => {
                        std::array::from_fn(|j| (target[j] - prev[j]) / t)
                    }
                    _ => [0.0; 6],
                };
                st.last_servo_target = Some(target);
                st.motion = Motion::Servo {
                    target,
                    feedforward,
                    feedforward_left: t + 2.0 * dt,
                    gain: servo_gain(gain, lookahead_time, dt),
                };
                block_for = Some(t);
            }
            MotionRequest::SpeedJ { qd, a, t } => {
                if !(a.is_finite() && a > 0.0) {
                    return Err(HostError::Failed(format!("speedj: a = {a} must be > 0")));
                }
                st.motion = Motion::Speed {
                    qd,
                    acceleration: a,
                };
                st.last_servo_target = None;
                if t > 0.0 {
                    block_for = Some(t);
                } else {
                    block_for = Some(0.0);
                }
            }
            MotionRequest::StopJ { a } => {
                if !(a.is_finite() && a > 0.0) {
                    return Err(HostError::Failed(format!("stopj: a = {a} must be > 0")));
                }
                st.motion = Motion::Stop { acceleration: a };
                st.last_servo_target = None;
            }
        }
        st.motion_id += 1;
        st.motion_done = false;
        let my_motion = st.motion_id;
        drop(st);
        match block_for {
            Some(t) => {
                // servoj / speedj: block for `t` of controller time (at least one tick)
                let until = start_time + t.max(dt) - 1e-9;
                self.wait_for(|st| {
                    if let Some(e) = st.motion_error.take() {
                        return Err(HostError::Failed(e));
                    }
                    Ok(st.time >= until)
                })
            }
            None => self.wait_for(|st| {
                if st.motion_id != my_motion {
                    return Ok(true);
                }
                if let Some(e) = st.motion_error.take() {
                    return Err(HostError::Failed(e));
                }
                if !st.can_move() {
                    return Err(HostError::Stopped(format!(
                        "safety mode {}",
                        st.safety_mode
                    )));
                }
                Ok(st.motion_done)
            }),
        }
    }

    fn sleep(&mut self, seconds: f64) -> Result<(), HostError> {
        self.secondary_refuses("sleep")?;
        let start = lock(&self.controller.shared).time;
        let until = start + seconds - 1e-9;
        self.wait_for(|st| Ok(st.time >= until))
    }

    fn sync(&mut self) -> Result<(), HostError> {
        self.secondary_refuses("sync")?;
        let tick = lock(&self.controller.shared).tick;
        self.wait_for(|st| Ok(st.tick > tick))
    }

    fn readout(&self) -> Readout {
        let st = self.controller.lock();
        Readout {
            actual_q: st.snapshot.joints.q,
            actual_qd: st.snapshot.joints.qd,
            target_q: st.snapshot.target_q,
            actual_tcp: st.snapshot.actual_tcp,
            target_tcp: st.snapshot.target_tcp,
        }
    }

    fn arm(&self) -> Arm {
        self.controller.lock().arm.clone()
    }

    fn set_tcp(&mut self, flange_from_tcp: [f64; 6]) {
        self.controller
            .lock()
            .arm
            .set_tcp(Pose::from_ur(flange_from_tcp));
    }

    fn register(&self, id: RegisterId) -> Option<RegisterValue> {
        self.controller.lock().registers.get(id)
    }

    fn set_register(&mut self, id: RegisterId, value: RegisterValue) -> Result<(), HostError> {
        if self.controller.lock().registers.set(id, value) {
            Ok(())
        } else {
            Err(HostError::Failed(format!(
                "register {id:?} cannot hold {value:?}"
            )))
        }
    }

    fn textmsg(&mut self, text: &str) {
        self.controller
            .lock()
            .push_log("URScript", text.to_string());
    }

    fn popup(&mut self, text: &str, title: &str, blocking: bool) -> Result<(), HostError> {
        {
            let mut st = self.controller.lock();
            st.popup = Some(text.to_string());
            st.push_log("URScript", format!("popup {title}: {text}"));
        }
        if blocking {
            self.secondary_refuses("a blocking popup")?;
            self.wait_for(|st| Ok(st.popup.is_none()))?;
        }
        Ok(())
    }

    fn set_watchdog(
        &mut self,
        variable: &str,
        min_frequency: f64,
        action: WatchdogAction,
    ) -> Result<(), HostError> {
        if evade_ur::rtde::vars::variable(variable).is_none_or(|v| !v.writable) {
            return Err(HostError::Failed(format!(
                "rtde_set_watchdog: `{variable}` is not an RTDE input variable"
            )));
        }
        if !(min_frequency.is_finite() && min_frequency > 0.0) {
            return Err(HostError::Failed(format!(
                "rtde_set_watchdog: min_frequency {min_frequency} must be > 0"
            )));
        }
        let mut st = self.controller.lock();
        let armed_at = st.time;
        st.watchdogs.retain(|w| w.variable != variable);
        st.watchdogs.push(Watchdog {
            variable: variable.to_string(),
            min_frequency,
            action,
            armed_at,
        });
        Ok(())
    }

    fn step_time(&self) -> f64 {
        self.controller.shared.dt
    }
}
