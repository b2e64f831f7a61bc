//! The loop itself: threads, what crosses them, the give-up rules.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use evade_camera::{Frame, FrameSource, SourceError};
use evade_geometry::{RobotBody, Scene};
use evade_kinematics::{Arm, Joints};
use evade_planner::{Goal, Trajectory};
use evade_seg::Segmenter;
use evade_ur::execute::{Endpoints, ExecuteOptions, ExecutionReport, Method, RobotLink};
use evade_ur::primary::PrimaryClient;
use evade_ur::script::stop_program;
use evade_vision::memory::{TrackedObstacle, WorldConfig};
use evade_vision::{Obstacle, ObstacleLabel, PerceptionConfig};
use serde::Serialize;

use crate::history::{JointHistory, RtdeWatch};
use crate::latency::{Decision, FrameTiming};
use crate::record::{Observation, Observer};
use crate::stages::{self, MotionConfig};
use crate::watch::{Margin, RestOfPath, check_world, first_conflict};
use crate::{Clock, LiveError};

/// How long the loop waits for its first usable frame before it calls the camera stalled, s.
pub const STARTUP_S: f64 = 5.0;

/// Settings of the loop.
#[derive(Clone, Debug)]
pub struct LiveConfig {
    /// The separation margin and the stop's deceleration.
    pub margin: Margin,
    /// Plans keep this much more from every obstacle than the watcher demands, m: a frame's
    /// noise must not turn a fresh plan into a stop.
    pub plan_clearance: f64,
    /// No usable frame for this many frame periods is a camera stall (stop, give up).
    pub stall_periods: f64,
    /// Give up after this many plan attempts in a row without a path.
    pub max_failed_plans: usize,
    /// Give up when no path was found this long after a stop, s.
    pub replan_timeout_s: f64,
    /// Give up after this many stops (a bound on stop-replan cycles).
    pub max_stops: usize,
    /// A frame stamp up to this far after the newest RTDE sample takes that sample's joints, s.
    pub joints_max_ahead_s: f64,
    /// No RTDE sample for this long is RTDE lost.
    pub rtde_stale: Duration,
    /// The arm is at rest when every joint is slower than this, rad/s.
    pub rest_speed: f64,
    /// Frames fused before the first plan.
    pub frames_before_plan: u64,
    /// With the CNN: the first plan waits (at most 10 s) for its first known-object fits.
    pub cnn_before_first_plan: bool,
    /// Run the CNN (when a segmenter is given) on the newest frame whenever it is free.
    pub cnn: bool,
    /// Run the CNN at background priority ([`crate::priority`]), so that it never holds a
    /// core the frame thread wants; off, it competes at normal priority.
    pub cnn_background: bool,
    /// When remembered unknown space the arm hides from the camera blocks the way, move the
    /// arm to where the camera sees it, then replan ([`crate::uncover`]).
    pub look_around: bool,
    /// The world model's settings.
    pub world: WorldConfig,
    /// Keep the last fused frame in the outcome (for a report picture).
    pub keep_last_frame: bool,
}

impl Default for LiveConfig {
    fn default() -> LiveConfig {
        LiveConfig {
            margin: Margin::default(),
            plan_clearance: 0.02,
            stall_periods: 3.0,
            max_failed_plans: 150,
            replan_timeout_s: 8.0,
            max_stops: 8,
            joints_max_ahead_s: 0.05,
            rtde_stale: Duration::from_millis(250),
            rest_speed: 2e-3,
            frames_before_plan: 2,
            cnn_before_first_plan: false,
            cnn: true,
            cnn_background: true,
            look_around: true,
            world: WorldConfig::default(),
            keep_last_frame: true,
        }
    }
}

impl LiveConfig {
    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), LiveError> {
        self.margin.validate()?;
        if !(self.stall_periods.is_finite() && self.stall_periods >= 1.0) {
            return Err(LiveError::Config(format!(
                "stall_periods = {}: expected >= 1",
                self.stall_periods
            )));
        }
        if !(self.replan_timeout_s.is_finite() && self.replan_timeout_s > 0.0) {
            return Err(LiveError::Config(format!(
                "replan_timeout_s = {}: expected > 0",
                self.replan_timeout_s
            )));
        }
        if self.max_failed_plans == 0 || self.max_stops == 0 {
            return Err(LiveError::Config(
                "max_failed_plans and max_stops must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// What the loop needs besides the robot and the frames.
pub struct LiveInputs<'a> {
    /// The cell: robot, static structure (table, wall; what is labelled so). Its other
    /// objects are not used: obstacles are what the camera sees.
    pub cell: &'a Scene,
    /// The arm (kinematics, limits).
    pub arm: &'a Arm,
    /// The arm's collision body.
    pub body: &'a RobotBody,
    /// Planning and timing.
    pub motion: &'a MotionConfig,
    /// Perception settings.
    pub perception: &'a PerceptionConfig,
    /// The CNN, if any.
    pub segmenter: Option<&'a Segmenter>,
    /// How to send motions.
    pub method: &'a Method,
    /// Execution monitoring.
    pub execute: &'a ExecuteOptions,
    /// The controller's addresses (the loop opens its own RTDE and script connections).
    pub endpoints: &'a Endpoints,
    /// The loop's clock (the frame source must stamp on it for end-to-end figures).
    pub clock: Clock,
    /// A first path to try (trajectory and the waypoints it stops at), e.g. one a caller
    /// planned on a one-shot frame: it is validated against the loop's world like any plan
    /// before it is sent, and planned anew when it does not pass.
    pub first: Option<(Trajectory, Vec<Joints>)>,
}

/// Why the loop gave up (the arm is stopped).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GiveUp {
    /// No path to the goal: `attempts` plans in a row failed, or `seconds` passed since the
    /// stop without one.
    NoPath {
        /// Failed attempts in a row.
        attempts: usize,
        /// Seconds since the stop.
        seconds: f64,
        /// The last attempt's error.
        last: String,
    },
    /// No usable frame for longer than the stall limit.
    CameraStalled {
        /// Seconds without a usable frame.
        seconds: f64,
        /// The limit, s.
        limit: f64,
    },
    /// The frame stream ended before the goal.
    CameraEnded,
    /// The frame source failed.
    CameraFailed(String),
    /// RTDE was lost.
    RtdeLost(String),
    /// Stopped too often.
    TooManyStops(usize),
}

impl std::fmt::Display for GiveUp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GiveUp::NoPath {
                attempts,
                seconds,
                last,
            } => write!(
                f,
                "no path to the goal ({attempts} attempts in a row, {seconds:.1} s after the stop; last: {last}); the arm is stopped"
            ),
            GiveUp::CameraStalled { seconds, limit } => write!(
                f,
                "camera stalled: no usable frame for {seconds:.3} s (limit {limit:.3} s, 3 frame periods); the arm is stopped"
            ),
            GiveUp::CameraEnded => write!(
                f,
                "the frame stream ended before the goal; the arm is stopped"
            ),
            GiveUp::CameraFailed(e) => write!(f, "camera failed: {e}; the arm is stopped"),
            GiveUp::RtdeLost(e) => write!(f, "{e}; a stop was sent over the script interface"),
            GiveUp::TooManyStops(n) => write!(
                f,
                "stopped {n} times without reaching the goal; the arm is stopped"
            ),
        }
    }
}

/// How the loop ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// The arm reached the goal.
    GoalReached,
    /// A give-up rule ended it safely.
    GaveUp(GiveUp),
    /// The motion failed in a way the loop does not recover from (protective stop, deviation,
    /// lost program); the message says which.
    Failed(String),
}

/// Something that happened, for the timeline.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Event {
    /// Loop-clock time, s.
    pub t: f64,
    /// What.
    pub kind: EventKind,
}

/// What happened.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// An obstacle was seen for the first time (at its frame's stamp).
    FirstSeen {
        /// World-model track id.
        id: u64,
        /// Its label.
        label: String,
        /// Its centre, m.
        center: [f64; 3],
    },
    /// A trajectory was planned, validated and sent.
    Sent {
        /// Planning time, µs (0 for the caller's first trajectory, planned before the loop
        /// and validated in its world).
        plan_us: f64,
        /// Joint-space path length, rad.
        path_length: f64,
        /// Trajectory duration, s.
        duration: f64,
        /// The path's waypoints.
        waypoints: Vec<Joints>,
    },
    /// A plan attempt failed.
    PlanFailed {
        /// Why.
        reason: String,
    },
    /// The watcher stopped the arm.
    Stop {
        /// The frame that decided it.
        frame: u64,
        /// Capture → stop command, s.
        latency: f64,
        /// The conflict.
        reason: String,
    },
    /// The arm came to rest after a stop.
    AtRest {
        /// Where.
        q: Joints,
    },
    /// Remembered unknown space the arm hides from the camera blocks the way: the arm moves
    /// to a viewpoint from which the camera sees it ([`crate::uncover`]), then replans.
    Look {
        /// Remembered cells hidden behind the arm.
        hidden: usize,
        /// How many of them the camera sees from the viewpoint.
        revealed: usize,
        /// The viewpoint.
        q: Joints,
    },
    /// The goal was reached.
    GoalReached,
    /// The loop gave up.
    GaveUp {
        /// Why.
        message: String,
    },
}

impl EventKind {
    /// The event's particulars for people (the report's timeline, the recording's reasons):
    /// what was seen, sent, stopped for, where the arm rests, why the loop gave up.
    pub fn detail(&self) -> String {
        let rounded = |q: &Joints| q.map(|v| (v * 1000.0).round() / 1000.0);
        match self {
            EventKind::FirstSeen { id, label, center } => format!(
                "obstacle {id} ({label}) at [{:.2}, {:.2}, {:.2}] m",
                center[0], center[1], center[2]
            ),
            EventKind::Sent {
                plan_us,
                path_length,
                duration,
                waypoints,
            } => format!(
                "{} waypoints, {path_length:.2} rad, {duration:.2} s; {}",
                waypoints.len(),
                if *plan_us > 0.0 {
                    format!("planned in {:.1} ms", plan_us * 1e-3)
                } else {
                    "planned before the loop, validated in its world".to_string()
                }
            ),
            EventKind::PlanFailed { reason } => reason.clone(),
            EventKind::Stop {
                frame,
                latency,
                reason,
            } => format!(
                "frame {frame}, stop command {:.1} ms after its capture: {reason}",
                latency * 1e3
            ),
            EventKind::AtRest { q } => format!("q = {:?} rad", rounded(q)),
            EventKind::Look {
                hidden,
                revealed,
                q,
            } => format!(
                "{hidden} remembered cells hidden behind the arm block the way; {revealed} \
                 visible from q = {:?} rad",
                rounded(q)
            ),
            EventKind::GoalReached => "the goal was reached".to_string(),
            EventKind::GaveUp { message } => message.clone(),
        }
    }
}

/// Frame counts by what happened to them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct FrameCounters {
    /// Used (perceived, fused, checked).
    pub used: u64,
    /// Missing from the stream (gaps in the index).
    pub dropped: u64,
    /// Not newer than the last used frame: dropped.
    pub out_of_order: u64,
    /// No joint state at the stamp: dropped.
    pub without_joints: u64,
    /// Source timeouts (shorter than a stall).
    pub timeouts: u64,
    /// CNN results adopted by the world model.
    pub cnn_results: u64,
}

/// What the loop did.
#[derive(Debug)]
pub struct LiveOutcome {
    /// How it ended.
    pub ending: Ending,
    /// The timeline.
    pub events: Vec<Event>,
    /// Every used frame's timing.
    pub timings: Vec<FrameTiming>,
    /// Capture → CNN fits available, s, per CNN result.
    pub cnn_ages: Vec<f64>,
    /// Frame counts.
    pub counters: FrameCounters,
    /// Every trajectory sent, in order.
    pub sent: Vec<Trajectory>,
    /// Execution reports of the motions that completed.
    pub reports: Vec<ExecutionReport>,
    /// Stops the watcher sent.
    pub stops: usize,
    /// The world model's obstacles at the end.
    pub obstacles: Vec<Obstacle>,
    /// The last fused frame (with `keep_last_frame`).
    pub last_frame: Option<Frame>,
    /// The arm's joints at the end (newest RTDE sample).
    pub final_q: Option<Joints>,
}

impl LiveOutcome {
    /// Whether the goal was reached.
    pub fn reached(&self) -> bool {
        self.ending == Ending::GoalReached
    }
}

/// The newest world, as the frame thread publishes it.
struct Snapshot {
    version: u64,
    tracked: Vec<TrackedObstacle>,
    /// The frame's joints (its robot space is not an obstacle).
    at: Joints,
    /// The frame's age when it was fused, s.
    age: f64,
    /// The camera's position, base frame.
    camera: glam::DVec3,
}

/// The motion being executed, as the watcher checks it.
struct Active {
    rest: RestOfPath,
    stopped: bool,
    /// Its position among the paths sent.
    index: usize,
}

struct Shared {
    snapshot: Mutex<Option<Snapshot>>,
    snapshot_cv: Condvar,
    active: Mutex<Option<Active>>,
    /// The watcher's stop, once sent for the active motion.
    stop_sent: AtomicBool,
    fatal: Mutex<Option<GiveUp>>,
    done: AtomicBool,
    events: Mutex<Vec<Event>>,
    timings: Mutex<Vec<FrameTiming>>,
    counters: Mutex<FrameCounters>,
    cnn_ages: Mutex<Vec<f64>>,
    last_frame: Mutex<Option<Frame>>,
    /// The newest frame for the CNN worker: (frame, joints, stamp).
    cnn_slot: Mutex<Option<(Frame, Joints, f64)>>,
    cnn_cv: Condvar,
    /// The recorder's end, if the run is recorded.
    observer: Option<Observer>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Shared {
    fn event(&self, t: f64, kind: EventKind) {
        tracing::info!(t, ?kind, "live");
        let event = Event { t, kind };
        self.observe(|| Observation::Event(event.clone()));
        lock(&self.events).push(event);
    }

    /// Hands the observer what `what` builds (built only when there is one).
    fn observe(&self, what: impl FnOnce() -> Observation) {
        if let Some(o) = &self.observer {
            o.send(what());
        }
    }

    fn give_up(&self, why: GiveUp) {
        lock(&self.fatal).get_or_insert(why);
        self.snapshot_cv.notify_all();
    }

    fn fatal(&self) -> Option<GiveUp> {
        lock(&self.fatal).clone()
    }
}

/// Sends the controlled stop: a `stopj(a)` program on the loop's own script connection.
struct Stopper {
    primary: PrimaryClient,
    deceleration: f64,
}

impl Stopper {
    fn send(&mut self) -> Result<(), LiveError> {
        self.primary
            .send_script(&stop_program(self.deceleration))
            .map_err(|e| LiveError::Robot(format!("sending the stop: {e}")))
    }
}

/// Runs the loop: drives the arm from where it is to `goal`, watching every frame of
/// `source`, until the goal is reached or a give-up rule ends it with the arm stopped.
pub fn run_live(
    link: &mut RobotLink,
    source: &mut dyn FrameSource,
    goal: &Goal,
    inputs: &LiveInputs,
    config: &LiveConfig,
) -> Result<LiveOutcome, LiveError> {
    run_live_observed(link, source, goal, inputs, config, None)
}

/// [`run_live`], handing `observer` every frame used (with its joints and the RTDE samples
/// since the frame before), the world model and decision after each, every trajectory sent,
/// every event and the ending (see [`crate::record`]; the observer never holds up the loop).
pub fn run_live_observed(
    link: &mut RobotLink,
    source: &mut dyn FrameSource,
    goal: &Goal,
    inputs: &LiveInputs,
    config: &LiveConfig,
    observer: Option<&Observer>,
) -> Result<LiveOutcome, LiveError> {
    config.validate()?;
    inputs.motion.validate()?;
    let clock = inputs.clock;
    let period = source.period().unwrap_or(1.0 / 30.0);
    let history = Arc::new(JointHistory::new(5.0));
    let _rtde = RtdeWatch::start(
        inputs.endpoints.rtde,
        history.clone(),
        clock,
        config.rtde_stale,
    )?;
    let mut stopper = Stopper {
        primary: PrimaryClient::connect(inputs.endpoints.script, Duration::from_secs(2))
            .map_err(|e| LiveError::Robot(format!("script connection for the stop: {e}")))?,
        deceleration: config.margin.deceleration,
    };
    let shared = Shared {
        snapshot: Mutex::new(None),
        snapshot_cv: Condvar::new(),
        active: Mutex::new(None),
        stop_sent: AtomicBool::new(false),
        fatal: Mutex::new(None),
        done: AtomicBool::new(false),
        events: Mutex::new(Vec::new()),
        timings: Mutex::new(Vec::new()),
        counters: Mutex::new(FrameCounters::default()),
        cnn_ages: Mutex::new(Vec::new()),
        last_frame: Mutex::new(None),
        cnn_slot: Mutex::new(None),
        cnn_cv: Condvar::new(),
        observer: observer.cloned(),
    };
    let segmenter = inputs.segmenter.filter(|_| config.cnn);
    let (cnn_tx, cnn_rx) = mpsc::channel::<(Vec<Obstacle>, f64)>();
    let result = std::thread::scope(|scope| {
        let frames = std::thread::Builder::new()
            .name("live-frames".into())
            .spawn_scoped(scope, || {
                let result = frame_loop(
                    source,
                    &shared,
                    &history,
                    &mut stopper,
                    inputs,
                    config,
                    cnn_rx,
                    segmenter.is_some(),
                );
                if let Err(e) = &result {
                    stop_after_failure(e, &mut stopper, &shared);
                }
                Ok::<(), LiveError>(())
            })
            .map_err(|e| LiveError::Thread(format!("frame thread: {e}")))?;
        let cnn = match segmenter {
            Some(seg) => Some(
                std::thread::Builder::new()
                    .name("live-cnn".into())
                    .spawn_scoped(scope, || {
                        cnn_thread(seg, &shared, inputs, clock, config.cnn_background, cnn_tx)
                    })
                    .map_err(|e| LiveError::Thread(format!("CNN thread: {e}")))?,
            ),
            None => {
                drop(cnn_tx);
                None
            }
        };
        let ending = executor(link, goal, period, &shared, &history, inputs, config);
        shared.done.store(true, Ordering::Release);
        shared.cnn_cv.notify_all();
        let frame_result = frames
            .join()
            .map_err(|_| LiveError::Thread("the frame thread panicked".into()))?;
        if let Some(c) = cnn {
            c.join()
                .map_err(|_| LiveError::Thread("the CNN thread panicked".into()))?;
        }
        let ending = ending?;
        frame_result?;
        Ok::<_, LiveError>(ending)
    });
    let Executed {
        ending,
        sent,
        reports,
    } = result?;
    if let Ending::GaveUp(why) = &ending {
        shared.event(
            clock.now(),
            EventKind::GaveUp {
                message: why.to_string(),
            },
        );
    }
    // The joint states after the last frame, and the ending.
    let last_frame_stamp = lock(&shared.timings)
        .last()
        .map_or(f64::NEG_INFINITY, |t| t.stamp);
    shared.observe(|| Observation::Joints(history.between(last_frame_stamp, f64::INFINITY)));
    shared.observe(|| Observation::Ended {
        t: clock.now(),
        ending: ending.clone(),
    });
    let obstacles = lock(&shared.snapshot)
        .as_ref()
        .map(|s| s.tracked.iter().map(|t| t.obstacle.clone()).collect())
        .unwrap_or_default();
    let events = std::mem::take(&mut *lock(&shared.events));
    let stops = events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Stop { .. }))
        .count();
    Ok(LiveOutcome {
        ending,
        events,
        timings: std::mem::take(&mut *lock(&shared.timings)),
        cnn_ages: std::mem::take(&mut *lock(&shared.cnn_ages)),
        counters: *lock(&shared.counters),
        sent,
        reports,
        stops,
        obstacles,
        last_frame: lock(&shared.last_frame).take(),
        final_q: history.latest().map(|s| s.q),
    })
}

/// What the executor did.
struct Executed {
    ending: Ending,
    sent: Vec<Trajectory>,
    reports: Vec<ExecutionReport>,
}

/// The world plans are made and validated in: the watcher's, with every obstacle a
/// [`LiveConfig::plan_clearance`] further, and the horizon of an arm moving at the fastest
/// joint speed the motion settings allow.
struct PlanWorld<'a> {
    inputs: &'a LiveInputs<'a>,
    margin: Margin,
    clearance: f64,
    period: f64,
}

/// The worlds of one snapshot to plan in: with the plan clearance, and without it (when the
/// arm or its goal stands closer than the clearance to something).
struct Worlds {
    plan: crate::fuse::PlanWorlds,
    /// The snapshot's obstacles and the camera's position (base frame), for
    /// [`crate::uncover`].
    tracked: Vec<TrackedObstacle>,
    camera: glam::DVec3,
}

impl PlanWorld<'_> {
    /// The horizon of plans: the arm moving at the fastest joint speed the motion settings
    /// allow, on a frame `age` s old.
    fn horizon(&self, age: f64) -> f64 {
        let model = &self.inputs.arm.model;
        let fastest = model.max_speed.map(|v| v * self.inputs.motion.speed_scale);
        self.margin.horizon(age, self.period, &fastest)
    }

    /// The worlds of a snapshot: its tracked obstacles, the frame's joints and age, and the
    /// camera's position (kept for [`crate::uncover`]).
    fn world(
        &self,
        tracked: Vec<TrackedObstacle>,
        at: &Joints,
        age: f64,
        camera: glam::DVec3,
    ) -> Result<Worlds, LiveError> {
        let worlds = crate::fuse::plan_worlds(
            self.inputs.cell,
            &tracked,
            self.inputs.body,
            at,
            self.inputs.motion.padding,
            &self.margin,
            self.clearance,
            self.horizon(age),
        )?;
        Ok(Worlds {
            plan: worlds,
            tracked,
            camera,
        })
    }
}

/// Waits for a snapshot newer than `after` (or a fatal condition), at most `timeout`.
fn wait_snapshot(
    shared: &Shared,
    after: u64,
    timeout: Duration,
    plan: &PlanWorld,
) -> Option<(u64, Arc<Worlds>)> {
    let deadline = std::time::Instant::now() + timeout;
    let mut guard = lock(&shared.snapshot);
    loop {
        if let Some(s) = guard.as_ref()
            && s.version > after
        {
            let (version, tracked, at, age, camera) =
                (s.version, s.tracked.clone(), s.at, s.age, s.camera);
            drop(guard);
            return match plan.world(tracked, &at, age, camera) {
                Ok(w) => Some((version, Arc::new(w))),
                Err(e) => {
                    tracing::error!("the planning world: {e}");
                    None
                }
            };
        }
        if lock(&shared.fatal).is_some() {
            return None;
        }
        let now = std::time::Instant::now();
        if now >= deadline {
            return None;
        }
        guard = shared
            .snapshot_cv
            .wait_timeout(guard, deadline - now)
            .unwrap_or_else(PoisonError::into_inner)
            .0;
    }
}

/// The executor: plan, validate, execute; after the watcher's stop, wait for rest, replan
/// from there, validate, resume. Runs on the caller's thread (it owns the robot link).
fn executor(
    link: &mut RobotLink,
    goal: &Goal,
    period: f64,
    shared: &Shared,
    history: &JointHistory,
    inputs: &LiveInputs,
    config: &LiveConfig,
) -> Result<Executed, LiveError> {
    let clock = inputs.clock;
    let mut sent = Vec::new();
    let mut reports = Vec::new();
    let period_guess = Duration::from_secs(5);
    let plan_world = PlanWorld {
        inputs,
        margin: config.margin,
        clearance: config.plan_clearance,
        period,
    };
    // The first world: `frames_before_plan` frames fused.
    let mut version = 0;
    let mut world = None;
    while version < config.frames_before_plan {
        match wait_snapshot(shared, version, period_guess, &plan_world) {
            Some((v, w)) => {
                version = v;
                world = Some(w);
            }
            None => {
                let why = shared.fatal().unwrap_or(GiveUp::CameraStalled {
                    seconds: period_guess.as_secs_f64(),
                    limit: period_guess.as_secs_f64(),
                });
                return Ok(Executed {
                    ending: Ending::GaveUp(why),
                    sent,
                    reports,
                });
            }
        }
    }
    if config.cnn_before_first_plan && config.cnn && inputs.segmenter.is_some() {
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        while lock(&shared.counters).cnn_results == 0
            && shared.fatal().is_none()
            && std::time::Instant::now() < deadline
        {
            if let Some((v, w)) = wait_snapshot(shared, version, period_guess, &plan_world) {
                version = v;
                world = Some(w);
            }
        }
    }
    let Some(mut world) = world else {
        return Err(LiveError::Thread("no world after the first frames".into()));
    };
    let mut goal = goal.clone();
    let mut failed_in_a_row = 0usize;
    let mut stops = 0usize;
    let mut stopped_at: Option<f64> = None;
    let mut attempt: u64 = 0;
    // A viewpoint being gone to (moving to see remembered space the arm hides), and how many
    // were tried since the last plan to the goal.
    let mut detour: Option<Joints> = None;
    let mut looks = 0usize;
    loop {
        if let Some(why) = shared.fatal() {
            return Ok(Executed {
                ending: Ending::GaveUp(why),
                sent,
                reports,
            });
        }
        let wait = config.rtde_stale.max(Duration::from_secs(2));
        let Some(q) = history.wait_latest(wait).map(|s| s.q) else {
            return Ok(Executed {
                ending: Ending::GaveUp(GiveUp::RtdeLost(format!(
                    "no RTDE sample within {:.1} s",
                    wait.as_secs_f64()
                ))),
                sent,
                reports,
            });
        };
        // Plan from where the arm is, in the newest world (with the margins), validate.
        let motion = MotionConfig {
            seed: inputs.motion.seed.wrapping_add(attempt),
            ..inputs.motion.clone()
        };
        let target = detour.map_or_else(|| goal.clone(), Goal::Joints);
        let given = if attempt == 0 && detour.is_none() {
            inputs.first.as_ref().and_then(|(t, w)| {
                let v = stages::validate(t.clone(), inputs.arm, &world.plan.clear)
                    .or_else(|_| stages::validate(t.clone(), inputs.arm, &world.plan.tight))
                    .ok()?;
                Some((t.clone(), w.clone(), v))
            })
        } else {
            None
        };
        attempt += 1;
        let planned = if let Some((trajectory, waypoints, v)) = given {
            Ok((trajectory, waypoints, 0.0, v))
        } else {
            crate::fuse::plan_in(&world.plan, inputs.arm, &q, &target, &motion)
        };
        let (trajectory, waypoints, plan_us, validated) = match planned {
            Ok(p) => p,
            Err(e) if detour.is_some() => {
                // No way to the viewpoint: plan to the goal again.
                tracing::info!("no path to the viewpoint: {e}");
                detour = None;
                continue;
            }
            Err(e) => {
                failed_in_a_row += 1;
                let since = stopped_at.map_or(0.0, |t| clock.now() - t);
                shared.event(
                    clock.now(),
                    EventKind::PlanFailed {
                        reason: e.to_string(),
                    },
                );
                if failed_in_a_row >= config.max_failed_plans || since > config.replan_timeout_s {
                    return Ok(Executed {
                        ending: Ending::GaveUp(GiveUp::NoPath {
                            attempts: failed_in_a_row,
                            seconds: since,
                            last: e.to_string(),
                        }),
                        sent,
                        reports,
                    });
                }
                if config.look_around
                    && failed_in_a_row >= 2
                    && looks < MAX_LOOKS
                    && let Some(v) = look_from(&world, inputs, &q, motion.seed)
                {
                    looks += 1;
                    shared.event(
                        clock.now(),
                        EventKind::Look {
                            hidden: v.hidden,
                            revealed: v.revealed,
                            q: v.q,
                        },
                    );
                    detour = Some(v.q);
                    continue;
                }
                match wait_snapshot(shared, version, Duration::from_secs(2), &plan_world) {
                    Some((v, w)) => {
                        version = v;
                        world = w;
                    }
                    None => continue,
                }
                continue;
            }
        };
        if detour.is_none() {
            failed_in_a_row = 0;
            looks = 0;
            goal = Goal::Joints(validated.goal());
        }
        *lock(&shared.active) = Some(Active {
            rest: RestOfPath::new(&trajectory, &waypoints),
            stopped: false,
            index: sent.len(),
        });
        shared.stop_sent.store(false, Ordering::Release);
        shared.observe(|| Observation::Sent {
            t: clock.now(),
            trajectory: trajectory.clone(),
            waypoints: waypoints.clone(),
        });
        shared.event(
            clock.now(),
            EventKind::Sent {
                plan_us,
                path_length: stages::path_length(&waypoints),
                duration: trajectory.duration(),
                waypoints,
            },
        );
        sent.push(trajectory);
        let result = link.execute(&validated, inputs.method, inputs.execute);
        *lock(&shared.active) = None;
        let ours = shared.stop_sent.swap(false, Ordering::AcqRel);
        let looking = detour.take().is_some();
        match result {
            Ok(report) if looking => {
                // At the viewpoint: plan again on frames taken from here (a new rest, so
                // the replan time restarts).
                reports.push(report);
                stopped_at = Some(clock.now());
                for _ in 0..2 {
                    if let Some((v, w)) =
                        wait_snapshot(shared, version, Duration::from_secs(2), &plan_world)
                    {
                        version = v;
                        world = w;
                    }
                }
            }
            Ok(report) => {
                reports.push(report);
                shared.event(clock.now(), EventKind::GoalReached);
                return Ok(Executed {
                    ending: Ending::GoalReached,
                    sent,
                    reports,
                });
            }
            Err(e) if ours || shared.fatal().is_some() => {
                tracing::info!("motion ended by the watcher: {e}");
                if let Some(why) = shared.fatal() {
                    wait_for_rest(history, config, Duration::from_secs(5));
                    return Ok(Executed {
                        ending: Ending::GaveUp(why),
                        sent,
                        reports,
                    });
                }
                stops += 1;
                let Some(q) = wait_for_rest(history, config, Duration::from_secs(5)) else {
                    return Ok(Executed {
                        ending: Ending::Failed(
                            "the arm did not come to rest within 5 s of the stop".into(),
                        ),
                        sent,
                        reports,
                    });
                };
                shared.event(clock.now(), EventKind::AtRest { q });
                stopped_at = Some(clock.now());
                if stops >= config.max_stops {
                    return Ok(Executed {
                        ending: Ending::GaveUp(GiveUp::TooManyStops(stops)),
                        sent,
                        reports,
                    });
                }
                // Replan on a frame taken with the arm at rest.
                if let Some((v, w)) =
                    wait_snapshot(shared, version, Duration::from_secs(2), &plan_world)
                {
                    version = v;
                    world = w;
                }
            }
            Err(e) => {
                return Ok(Executed {
                    ending: Ending::Failed(format!("execution stopped: {e}")),
                    sent,
                    reports,
                });
            }
        }
    }
}

/// Viewpoints tried in a row without a plan to the goal.
const MAX_LOOKS: usize = 3;

/// A viewpoint from which the camera sees the remembered space the arm at `q` hides, if
/// there is such space and such a viewpoint ([`crate::uncover`]).
fn look_from(
    world: &Worlds,
    inputs: &LiveInputs,
    q: &Joints,
    seed: u64,
) -> Option<crate::uncover::Viewpoint> {
    let search = crate::uncover::ViewSearch {
        seed,
        ..crate::uncover::ViewSearch::default()
    };
    let spheres = inputs.body.spheres_at(q);
    let hidden =
        crate::uncover::hidden_cells(&world.tracked, &spheres, world.camera, search.ray_margin);
    if hidden.is_empty() {
        return None;
    }
    let found = crate::uncover::viewpoint(
        inputs.body,
        &inputs.arm.model,
        &world.plan.tight,
        q,
        &hidden,
        world.camera,
        &search,
    );
    tracing::info!(
        hidden = hidden.len(),
        revealed = found.as_ref().map_or(0, |v| v.revealed),
        "remembered space behind the arm blocks the way"
    );
    found
}

/// Waits until every joint is slower than the rest speed on three samples in a row.
fn wait_for_rest(history: &JointHistory, config: &LiveConfig, timeout: Duration) -> Option<Joints> {
    let deadline = std::time::Instant::now() + timeout;
    let mut still = 0;
    let mut last_stamp = f64::NEG_INFINITY;
    while std::time::Instant::now() < deadline {
        if let Some(s) = history.latest()
            && s.stamp > last_stamp
        {
            last_stamp = s.stamp;
            if s.qd.iter().all(|v| v.abs() < config.rest_speed) {
                still += 1;
                if still >= 3 {
                    return Some(s.q);
                }
            } else {
                still = 0;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

/// The frame thread failed: stop and give up, so that the arm never moves unwatched.
fn stop_after_failure(e: &LiveError, stopper: &mut Stopper, shared: &Shared) {
    if let Err(stop) = stopper.send() {
        tracing::error!("{stop}");
    }
    shared.stop_sent.store(true, Ordering::Release);
    shared.give_up(GiveUp::CameraFailed(format!(
        "the frame thread failed: {e}"
    )));
}

/// The frame thread: every frame → joints at its stamp → label-free perception → world model
/// → check world → the watcher's decision → (stop). Publishes the world for the executor,
/// hands the newest frame to the CNN, adopts the CNN's fits.
#[allow(clippy::too_many_arguments)]
fn frame_loop(
    source: &mut dyn FrameSource,
    shared: &Shared,
    history: &JointHistory,
    stopper: &mut Stopper,
    inputs: &LiveInputs,
    config: &LiveConfig,
    cnn_rx: mpsc::Receiver<(Vec<Obstacle>, f64)>,
    cnn: bool,
) -> Result<(), LiveError> {
    let clock = inputs.clock;
    let period = source.period().unwrap_or(1.0 / 30.0);
    let stall_limit = config.stall_periods * period;
    let mut fusion = crate::fuse::Fusion::new(inputs.cell, config.world);
    // Until the first usable frame the stall limit is the startup allowance (the arm does not
    // move before a plan, and a plan needs frames).
    let mut last_used = clock.now();
    let mut first_used = false;
    let mut last_stamp = f64::NEG_INFINITY;
    let mut last_index: Option<u64> = None;
    let mut version = 0u64;
    let stop_now = |stopper: &mut Stopper, why: GiveUp| {
        if let Err(e) = stopper.send() {
            tracing::error!("{e}");
        }
        shared.stop_sent.store(true, Ordering::Release);
        shared.give_up(why);
    };
    while !shared.done.load(Ordering::Acquire) {
        if let Some(lost) = history.lost() {
            stop_now(stopper, GiveUp::RtdeLost(lost));
            return Ok(());
        }
        let waited = clock.now() - last_used;
        let stall_limit = if first_used { stall_limit } else { STARTUP_S };
        if waited > stall_limit {
            stop_now(
                stopper,
                GiveUp::CameraStalled {
                    seconds: waited,
                    limit: stall_limit,
                },
            );
            return Ok(());
        }
        let timeout = Duration::from_secs_f64((stall_limit - waited).clamp(1e-3, period));
        let tf = match source.next_frame(timeout) {
            Ok(Some(tf)) => tf,
            Ok(None) => {
                stop_now(stopper, GiveUp::CameraEnded);
                return Ok(());
            }
            Err(SourceError::Timeout { .. }) => {
                lock(&shared.counters).timeouts += 1;
                continue;
            }
            Err(e @ SourceError::Failed { .. }) => {
                stop_now(stopper, GiveUp::CameraFailed(e.to_string()));
                return Ok(());
            }
        };
        let received = clock.now();
        if let Some(prev) = last_index
            && tf.index > prev + 1
        {
            lock(&shared.counters).dropped += tf.index - prev - 1;
        }
        if tf.stamp <= last_stamp {
            lock(&shared.counters).out_of_order += 1;
            continue;
        }
        let Some(joints) = tf
            .joints
            .or_else(|| history.at(tf.stamp, config.joints_max_ahead_s))
        else {
            lock(&shared.counters).without_joints += 1;
            tracing::debug!(
                index = tf.index,
                stamp = tf.stamp,
                "frame without joint state: dropped"
            );
            continue;
        };
        last_index = Some(tf.index);
        let previous_stamp = last_stamp;
        last_stamp = tf.stamp;
        // The CNN's fits that arrived meanwhile.
        while let Ok((fits, age)) = cnn_rx.try_recv() {
            fusion.model.adopt_known(&fits);
            lock(&shared.counters).cnn_results += 1;
            lock(&shared.cnn_ages).push(age);
        }
        let t_start = clock.now();
        let (perceived, update) =
            fusion.fuse(&tf.frame, tf.stamp, &joints, inputs.body, inputs.perception)?;
        // Perception's own clock; the world model's update is the rest, up to `t_fused`.
        let t_perceived = t_start + perceived.total_s;
        let qd = history.latest().map_or([0.0; 6], |s| s.qd);
        let horizon = config.margin.horizon(clock.now() - tf.stamp, period, &qd);
        let world = check_world(
            inputs.cell,
            &update.obstacles,
            inputs.body,
            &joints,
            inputs.motion.padding,
            &config.margin,
            horizon,
        )?;
        let t_fused = clock.now();
        for o in update
            .obstacles
            .iter()
            .filter(|o| update.new_ids.contains(&o.id))
        {
            shared.event(
                tf.stamp,
                EventKind::FirstSeen {
                    id: o.id,
                    label: o.obstacle.label.name().to_string(),
                    center: o.obstacle.center,
                },
            );
        }
        // The watcher's decision on the newest joints.
        let mut decision = Decision::Idle;
        let mut watched = None;
        let mut stop_at = None;
        if let Some(active) = lock(&shared.active).as_mut()
            && !active.stopped
        {
            let q_now = history.latest().map_or(joints, |s| s.q);
            watched = Some(crate::record::Watched {
                path: active.index,
                q: q_now,
                horizon,
            });
            let rest = active.rest.from(&q_now);
            decision = Decision::Clear;
            if let Some((_, why)) = first_conflict(&world, &rest) {
                decision = Decision::Stop;
                active.stopped = true;
                shared.stop_sent.store(true, Ordering::Release);
                stopper.send()?;
                let sent_at = clock.now() - tf.stamp;
                stop_at = Some(sent_at);
                shared.event(
                    clock.now(),
                    EventKind::Stop {
                        frame: tf.index,
                        latency: sent_at,
                        reason: why,
                    },
                );
            }
        }
        let decided = clock.now();
        version += 1;
        {
            let mut snap = lock(&shared.snapshot);
            *snap = Some(Snapshot {
                version,
                tracked: update.obstacles.clone(),
                at: joints,
                age: t_fused - tf.stamp,
                camera: tf.frame.camera.base_from_depth().translation,
            });
        }
        shared.snapshot_cv.notify_all();
        // The recording: the frame as used (its joints, the RTDE samples since the frame
        // before), the world after it and the decision; cloned only when recorded.
        shared.observe(|| Observation::Frame {
            frame: Box::new(evade_camera::TimedFrame {
                index: tf.index,
                stamp: tf.stamp,
                joints: Some(joints),
                frame: tf.frame.clone(),
            }),
            joint_samples: history.between(previous_stamp, tf.stamp),
        });
        shared.observe(|| Observation::World {
            index: tf.index,
            stamp: tf.stamp,
            joints,
            decision,
            watched,
            obstacles: update.obstacles.clone(),
        });
        lock(&shared.counters).used += 1;
        lock(&shared.timings).push(FrameTiming {
            index: tf.index,
            stamp: tf.stamp,
            received: received - tf.stamp,
            perceived: t_perceived - tf.stamp,
            fused: t_fused - tf.stamp,
            decided: decided - tf.stamp,
            stop_sent: stop_at,
            decision,
            obstacles: update.obstacles.len(),
            horizon,
        });
        // The stall clock runs while the loop waits for the camera, not while it works on a
        // frame (a slow frame shows in the frames' ages and so in the margin's `T`).
        last_used = clock.now();
        first_used = true;
        if cnn {
            *lock(&shared.cnn_slot) = Some((tf.frame.clone(), joints, tf.stamp));
            shared.cnn_cv.notify_one();
        }
        if config.keep_last_frame {
            *lock(&shared.last_frame) = Some(tf.frame);
        }
    }
    Ok(())
}

/// The CNN worker: the newest frame whenever free, in a one-thread pool at background
/// priority ([`crate::priority`]: the frame thread's perception gets the cores whenever it
/// wants them); its known-object fits go to the frame thread's inbox.
fn cnn_thread(
    segmenter: &Segmenter,
    shared: &Shared,
    inputs: &LiveInputs,
    clock: Clock,
    background: bool,
    out: mpsc::Sender<(Vec<Obstacle>, f64)>,
) {
    let pool = match rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|_| "live-cnn-pool".into())
        .start_handler(move |_| {
            if background {
                crate::priority::background();
            }
        })
        .build()
    {
        Ok(p) => p,
        Err(e) => {
            tracing::error!("CNN pool: {e}; the CNN does not run");
            return;
        }
    };
    let static_cell = stages::static_objects(inputs.cell);
    loop {
        let job = {
            let mut slot = lock(&shared.cnn_slot);
            loop {
                if shared.done.load(Ordering::Acquire) {
                    return;
                }
                if let Some(job) = slot.take() {
                    break job;
                }
                slot = shared
                    .cnn_cv
                    .wait_timeout(slot, Duration::from_millis(50))
                    .unwrap_or_else(PoisonError::into_inner)
                    .0;
            }
        };
        let (frame, joints, stamp) = job;
        let perceived = pool.install(|| {
            stages::perceive(
                &frame,
                &joints,
                inputs.body,
                &static_cell,
                Some(segmenter),
                inputs.perception,
            )
        });
        match perceived {
            Ok(p) => {
                let fits: Vec<Obstacle> = p
                    .obstacles
                    .obstacles
                    .into_iter()
                    .filter(|o| o.label != ObstacleLabel::Unknown)
                    .collect();
                if out.send((fits, clock.now() - stamp)).is_err() {
                    return;
                }
            }
            Err(e) => tracing::warn!("CNN perception: {e}"),
        }
    }
}
