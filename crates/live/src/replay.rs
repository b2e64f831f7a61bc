//! Decision replay: every recorded frame perceived again, fused again and decided again, on
//! the question the recorded watcher was asked, compared with what it answered.
//!
//! Replaying a recording through the loop against a fresh simulated arm
//! (`evade run --frames run.mcap`) reproduces the decisions only up to the first stop: the
//! replayed arm moves in real time and is elsewhere on its path at each frame, so it stops at
//! another pose and everything after differs. [`replay_decisions`] replays without an arm.
//! For each frame of the bag, in order, it does what the frame thread did
//! ([`crate::fuse::Fusion::fuse`] at the frame's recorded joints and stamp, then
//! [`check_world`] with the loop's margin over the recorded horizon), and, where the
//! recording says a path was being watched ([`crate::record::Watched`]: which of the sent
//! paths, from which joints), checks the rest of that path from those joints with
//! [`first_conflict`], keeping the path's cursor from frame to frame as the loop did
//! ([`RestOfPath`]). The decision it comes to is compared with the recorded one, frame by
//! frame, so **every** recorded stop is decided again, not only the first; so is every
//! frame that was clear.
//!
//! What the replay needs to be exact: the recording's frames and joints (bit for bit in the
//! bag), its paths (`/evade/trajectory`, JSON numbers that round-trip), the loop's settings of
//! the run (`LiveConfig`, padding, perception), and a run without the CNN — the CNN's
//! known-object fits reach the world model at times the bag does not record, so a run with it
//! replays its geometric part only and may differ where a fit was adopted. Tracked speeds come
//! from the bag's stamps (Unix time, nanoseconds) rather than the loop clock, so they agree to
//! about 1e-6 m/s, not bit for bit.

use std::path::Path;
use std::time::Duration;

use evade_bag::{BagOptions, BagSource, Playback, json_messages, schema};
use evade_camera::FrameSource;
use evade_geometry::{RobotBody, Scene};
use evade_kinematics::Joints;
use evade_planner::Trajectory;
use evade_vision::PerceptionConfig;
use evade_vision::memory::TrackedObstacle;
use serde::Deserialize;

use crate::latency::Decision;
use crate::record::Watched;
use crate::watch::{RestOfPath, check_world, first_conflict};
use crate::{LiveConfig, LiveError};

/// One frame of a decision replay.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayedFrame {
    /// The loop's frame index (as recorded).
    pub frame: u64,
    /// The recorded decision.
    pub recorded: Decision,
    /// The decision taken again.
    pub replayed: Decision,
    /// Why the replayed decision is a stop (the first conflict), if it is one.
    pub reason: Option<String>,
    /// The world model after the frame, taken again.
    pub obstacles: Vec<TrackedObstacle>,
}

/// A whole decision replay.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DecisionReplay {
    /// Every frame of the bag, in order.
    pub frames: Vec<ReplayedFrame>,
}

impl DecisionReplay {
    /// Frames whose replayed decision differs from the recorded one.
    pub fn differing(&self) -> Vec<&ReplayedFrame> {
        self.frames
            .iter()
            .filter(|f| f.recorded != f.replayed)
            .collect()
    }

    /// The frames (loop indices) decided `stop`, recorded and replayed.
    pub fn stops(&self) -> (Vec<u64>, Vec<u64>) {
        let of = |pick: fn(&ReplayedFrame) -> Decision| {
            self.frames
                .iter()
                .filter(|f| pick(f) == Decision::Stop)
                .map(|f| f.frame)
                .collect()
        };
        (of(|f| f.recorded), of(|f| f.replayed))
    }
}

/// What the replay reads of a recorded `/evade/obstacles` message.
#[derive(Deserialize)]
struct WorldRecord {
    frame: u64,
    joints: Joints,
    decision: String,
    #[serde(default)]
    watched: Option<Watched>,
}

/// What the replay reads of a recorded `/evade/trajectory` message.
#[derive(Deserialize)]
struct PathRecord {
    t: Vec<f64>,
    q: Vec<Joints>,
    qd: Vec<Joints>,
    waypoints: Vec<Joints>,
}

fn decision_of(s: &str) -> Option<Decision> {
    match s {
        "idle" => Some(Decision::Idle),
        "clear" => Some(Decision::Clear),
        "stop" => Some(Decision::Stop),
        _ => None,
    }
}

/// Replays the decisions of the run recorded in `bag` (see the module doc): `cell`, `body`,
/// `padding`, `perception` and `config` are the run's.
pub fn replay_decisions(
    bag: &Path,
    cell: &Scene,
    body: &RobotBody,
    padding: f64,
    perception: &PerceptionConfig,
    config: &LiveConfig,
) -> Result<DecisionReplay, LiveError> {
    let shown = bag.display();
    let bad = |m: String| LiveError::Replay(format!("{shown}: {m}"));
    let worlds = json_messages(bag, schema::OBSTACLES_TOPIC).map_err(|e| bad(e.to_string()))?;
    let worlds: Vec<WorldRecord> = worlds
        .into_iter()
        .enumerate()
        .map(|(i, m)| {
            serde_json::from_value(m.value)
                .map_err(|e| bad(format!("{} message {i}: {e}", schema::OBSTACLES_TOPIC)))
        })
        .collect::<Result<_, _>>()?;
    let mut rests: Vec<RestOfPath> = json_messages(bag, schema::TRAJECTORY_TOPIC)
        .map_err(|e| bad(e.to_string()))?
        .into_iter()
        .enumerate()
        .map(|(i, m)| {
            let p: PathRecord = serde_json::from_value(m.value)
                .map_err(|e| bad(format!("{} message {i}: {e}", schema::TRAJECTORY_TOPIC)))?;
            if p.q.is_empty() || p.t.len() != p.q.len() || p.qd.len() != p.q.len() {
                return Err(bad(format!(
                    "{} message {i}: {} times, {} positions, {} velocities",
                    schema::TRAJECTORY_TOPIC,
                    p.t.len(),
                    p.q.len(),
                    p.qd.len()
                )));
            }
            let trajectory = Trajectory {
                t: p.t,
                q: p.q,
                qd: p.qd,
            };
            Ok(RestOfPath::new(&trajectory, &p.waypoints))
        })
        .collect::<Result<_, _>>()?;
    let n_paths = rests.len();
    let mut source = BagSource::open(bag, &BagOptions::default(), Playback::AsFastAsPossible)
        .map_err(|e| bad(e.to_string()))?;
    let mut fusion = crate::fuse::Fusion::new(cell, config.world);
    let mut out = DecisionReplay::default();
    for (k, world) in worlds.iter().enumerate() {
        let Some(tf) = source
            .next_frame(Duration::from_secs(30))
            .map_err(LiveError::Source)?
        else {
            return Err(bad(format!(
                "{} world messages but only {k} frames",
                worlds.len()
            )));
        };
        let joints = tf
            .joints
            .ok_or_else(|| bad(format!("frame {k} has no joint state (/joint_states)")))?;
        if joints != world.joints {
            return Err(bad(format!(
                "frame {k}: the joints of /joint_states at its stamp, {joints:?}, are not those its world message was perceived at, {:?}",
                world.joints
            )));
        }
        let recorded = decision_of(&world.decision).ok_or_else(|| {
            bad(format!(
                "{} message {k}: decision `{}`",
                schema::OBSTACLES_TOPIC,
                world.decision
            ))
        })?;
        let (_, update) = fusion.fuse(&tf.frame, tf.stamp, &joints, body, perception)?;
        let (replayed, reason) = match &world.watched {
            None => (Decision::Idle, None),
            Some(w) => {
                let rest = rests
                    .get_mut(w.path)
                    .ok_or_else(|| {
                        bad(format!(
                            "frame {k} watched path {}, but {} paths were recorded",
                            w.path, n_paths
                        ))
                    })?
                    .from(&w.q);
                let checked = check_world(
                    cell,
                    &update.obstacles,
                    body,
                    &joints,
                    padding,
                    &config.margin,
                    w.horizon,
                )?;
                match first_conflict(&checked, &rest) {
                    Some((_, why)) => (Decision::Stop, Some(why)),
                    None => (Decision::Clear, None),
                }
            }
        };
        out.frames.push(ReplayedFrame {
            frame: world.frame,
            recorded,
            replayed,
            reason,
            obstacles: update.obstacles,
        });
    }
    Ok(out)
}
