//! evade-live: the loop that lets the arm move while the camera watches.
//!
//! ```text
//!  FrameSource ──frames──► frame thread ─────────────────────────────► stop command (stopj)
//!  (sim camera,            │ joints at the frame stamp (RTDE history)   (own primary-interface
//!   frame dirs, bag)       │ label-free perception, every frame          connection)
//!                          │ WorldModel::update (the one fuser)
//!                          │ watch: rest of the path certified free
//!                          │        with margin v·T + C?
//!                          ├─newest frame──► CNN worker ──known fits──┐ (channel, applied
//!                          │                                           │  before the next
//!                          ◄───────────────────────────────────────────┘  frame's update)
//!                          └─world snapshot──► executor (caller's thread): plan, validate,
//!  RTDE ──► rtde-watch thread ──► JointHistory        execute, on a stop: wait for rest,
//!                                                      replan, validate, resume
//! ```
//!
//! [`run_live`] drives a [`evade_ur::execute::RobotLink`] from where the arm is to a goal
//! until the goal is reached or a give-up rule ([`GiveUp`]) ends it with the arm stopped.
//! Nothing is sent that did not pass [`evade_ur::execute::ValidatedTrajectory::validate`]
//! against the world model of that moment.
//!
//! - **Frames** come from any [`evade_camera::FrameSource`] (the simulated camera
//!   [`evade_camera::sim_source::SimCamera`], a sequence of frame directories
//!   [`evade_camera::sequence::FrameSequence`], a bag). A frame is used when its stamp is
//!   newer than the last used one (an out-of-order frame is dropped and counted) and the arm's
//!   joints at its stamp are known — the frame's own, else interpolated from the RTDE history
//!   ([`history::JointHistory::at`]); a frame without joint state is dropped and counted (it
//!   cannot be self-filtered, so it cannot clear anything). Dropped frames (gaps in the index)
//!   are counted. No usable frame for [`LiveConfig::stall_periods`] frame periods while the arm
//!   may move is a camera stall: controlled stop, give up.
//! - **Two rates.** Geometric, label-free perception ([`stages::perceive_labelled`] without
//!   labels) runs on every frame in the frame thread. The CNN (optional) runs on its own
//!   thread, on the newest frame whenever it is free, in a one-thread pool at background
//!   priority ([`priority`]); its known-object
//!   fits reach the world model through a channel and never hold up a decision.
//! - **Watching** ([`watch`]): for every frame, the rest of the executing path (from the
//!   sample nearest the arm's newest joints, through the remaining waypoints) is checked with
//!   the certified segment check against the world model, each obstacle grown by the
//!   speed-and-separation margin `v·T + C` ([`watch::Margin`]), on top of the planning
//!   padding. A conflict sends `stopj(a)` at once from the frame thread.
//! - **Reacting**: the executor sees its motion end, waits for the arm to come to rest,
//!   replans from there against the newest world model (with the same margin), validates and
//!   resumes. When remembered unknown space that the arm itself hides from the camera keeps
//!   the goal out of reach, it first moves the arm to where the camera can see that space
//!   ([`uncover`]).
//!
//! What it is NOT: a planner, a perception pipeline or a robot driver — it wires those
//! ([`stages`] holds the per-pass stages shared with the one-shot commands). It is not a
//! safety system in the ISO 13849 sense: the controller's own protective stop stays the last
//! line.
//!
//! - **Recorded streams** (a bag, stamped frame directories) are put on the loop's clock by
//!   [`rebase::OnLoopClock`] so that frame ages and stalls mean the same as for a live camera.
//! - **Recording a run** ([`record`]): [`run_live_observed`] hands an
//!   [`record::Observer`] every frame used (with its joints and the RTDE samples since the
//!   frame before), the world model and decision after it, every path sent, every event and
//!   the ending; [`record::Recorder`] writes them on its own thread into an MCAP bag that
//!   `evade run --frames` plays back. The observer never holds up a decision (a bounded queue;
//!   when full, frames are dropped and counted); [`run_live`] has none and clones nothing.
//!
//! - **Replaying a recording's decisions** ([`replay`]): every recorded frame perceived and
//!   fused again ([`fuse::Fusion`], the frame thread's own step) at its recorded joints and
//!   decided again on the question the recorded watcher was asked ([`record::Watched`]), with
//!   no arm: every decision of the run, not only its first stop.
//! - **Scene 4 of `evade demo`** ([`scene4`]): where to put the box so that the loop must stop
//!   and can replan, checked in the loop's own world model ([`fuse::plan_worlds`],
//!   [`fuse::plan_in`]).
//!
//! Main types: [`run_live`], [`run_live_observed`], [`LiveConfig`], [`LiveOutcome`], [`Event`],
//! [`FrameTiming`], [`watch::Margin`], [`history::JointHistory`], [`record::Recorder`],
//! [`fuse::Fusion`], [`replay::DecisionReplay`], [`LiveError`].

#![deny(missing_docs)]

pub mod contacts;
pub mod fuse;
pub mod history;
pub mod latency;
pub mod priority;
pub mod rebase;
pub mod record;
pub mod replay;
mod run;
pub mod scene4;
pub mod stages;
pub mod uncover;
pub mod watch;

pub use latency::{FrameTiming, LatencySummary};
pub use rebase::{OnLoopClock, Rebase};
pub use run::{
    Ending, Event, EventKind, FrameCounters, GiveUp, LiveConfig, LiveInputs, LiveOutcome, run_live,
    run_live_observed,
};

use std::time::Instant;

/// Everything that can go wrong in the loop and its stages.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// A setting is out of range (names the setting).
    #[error("{0}")]
    Config(String),
    /// Perception failed on a frame.
    #[error("perception: {0}")]
    Perception(String),
    /// The planning scene or its collision world could not be built.
    #[error("scene: {0}")]
    Scene(String),
    /// No plan (or no time parameterisation).
    #[error("planning: {0}")]
    Plan(String),
    /// A trajectory failed validation and was not sent.
    #[error("trajectory rejected before sending: {0}")]
    Rejected(String),
    /// The robot connection or execution failed.
    #[error("robot: {0}")]
    Robot(String),
    /// The frame source failed.
    #[error("camera: {0}")]
    Source(#[from] evade_camera::SourceError),
    /// A thread of the loop could not be started or died.
    #[error("loop thread: {0}")]
    Thread(String),
    /// The run's recording could not be started or completed (names the file).
    #[error("recording: {0}")]
    Record(String),
    /// A recording to replay is not what a recorded run writes (names the file and message).
    #[error("replay: {0}")]
    Replay(String),
}

/// The loop's clock: seconds since an origin, monotonic. Sources that stamp on it (the
/// simulated camera, a paced frame sequence) make the latency figures end to end.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    origin: Instant,
}

impl Clock {
    /// A clock starting now.
    pub fn start() -> Clock {
        Clock {
            origin: Instant::now(),
        }
    }

    /// A clock with a given origin.
    pub fn at(origin: Instant) -> Clock {
        Clock { origin }
    }

    /// The origin.
    pub fn origin(&self) -> Instant {
        self.origin
    }

    /// Seconds since the origin.
    pub fn now(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }
}
