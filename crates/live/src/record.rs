//! Recording a run: the loop's observer hook and the thread that writes the bag.
//!
//! [`run_live_observed`](crate::run_live_observed) hands an [`Observer`] what the loop saw and
//! did: every frame it used (stamped on the loop clock, with the joints it was perceived at and
//! the RTDE samples since the frame before), the world model after each frame with the
//! watcher's decision on it, every trajectory it sent, every timeline [`Event`], and how it
//! ended. [`run_live`](crate::run_live) passes none, and then nothing is cloned or queued.
//!
//! The observer never holds up the loop: [`Observer::send`] appends to a queue under a mutex
//! and returns. The queue is bounded ([`RecordOptions::frame_capacity`] frames and
//! [`RecordOptions::capacity`] observations in all); when the writer falls behind, a frame is
//! dropped and counted rather than waited for ([`Observer::dropped`], and the counts in
//! [`RecordStats`]). Small observations (world, trajectories, events) are kept while there is
//! room for them, so a stop is recorded even when frames are being dropped.
//!
//! [`Recorder`] is the other end: one thread (`live-record`) that writes each observation with
//! [`evade_bag::BagRecorder`] into an MCAP file, in the ROS 2 types and topic names the bag
//! reader expects by default (so `evade run --frames run.mcap` plays it back with no flags)
//! plus evade's own topics ([`evade_bag::schema`]): `/evade/obstacles` once per frame (with
//! what the watcher checked, [`Watched`], so that [`crate::replay`] can decide again),
//! `/evade/trajectory` per path sent, `/evade/events` per event. Stamps in the bag are Unix
//! time: the loop clock's origin taken at [`Recorder::start`] plus the loop time. The file is
//! written to a hidden temporary sibling and renamed into place by [`Recorder::finish`], which
//! every way out of a run calls (an error of the run is recorded as a `failed` event first),
//! so a file under the asked name is always complete; a crash leaves only the temporary.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;

use evade_bag::{BagError, BagRecorder, RecorderOptions, RunEvent, RunEventKind};
use evade_camera::TimedFrame;
use evade_kinematics::Joints;
use evade_planner::Trajectory;
use evade_vision::Obstacle;
use evade_vision::memory::TrackedObstacle;
use serde::Serialize;

use crate::history::JointSample;
use crate::latency::Decision;
use crate::run::{Ending, Event, EventKind};
use crate::{Clock, LiveError};

/// What the loop hands its observer.
#[derive(Clone, Debug)]
pub enum Observation {
    /// A frame the loop used: its stamp on the loop clock, `joints` those it was perceived
    /// at; `joint_samples` the RTDE samples after the previous frame's stamp and before its
    /// own, oldest first.
    Frame {
        /// The frame.
        frame: Box<TimedFrame>,
        /// RTDE samples since the previous frame.
        joint_samples: Vec<JointSample>,
    },
    /// RTDE samples after the last frame (the end of a run).
    Joints(Vec<JointSample>),
    /// The world model after frame `index` and the watcher's decision on it.
    World {
        /// The frame's index.
        index: u64,
        /// The frame's stamp, loop clock, s.
        stamp: f64,
        /// The joints the frame was perceived at.
        joints: Joints,
        /// The watcher's decision.
        decision: Decision,
        /// What the watcher checked (none when no motion was being watched: `Idle`).
        watched: Option<Watched>,
        /// The tracked obstacles.
        obstacles: Vec<TrackedObstacle>,
    },
    /// A trajectory was validated and sent at `t` (loop clock, s).
    Sent {
        /// When.
        t: f64,
        /// The trajectory.
        trajectory: Trajectory,
        /// The path's waypoints.
        waypoints: Vec<Joints>,
    },
    /// A timeline event.
    Event(Event),
    /// The run ended at `t` (loop clock, s).
    Ended {
        /// When.
        t: f64,
        /// How.
        ending: Ending,
    },
}

/// What the watcher checked on a frame, so that a replay can decide again on the same
/// question ([`crate::replay`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Watched {
    /// The executing path: its position among the paths sent (`/evade/trajectory`), from 0.
    pub path: usize,
    /// The arm's newest joints (RTDE) when the decision was taken: the rest of the path is
    /// checked from the trajectory sample nearest to them.
    pub q: Joints,
    /// The margin's horizon `T`, s (the frame's age at the decision, one period, the arm's
    /// stopping time).
    pub horizon: f64,
}

impl Observation {
    fn is_frame(&self) -> bool {
        matches!(self, Observation::Frame { .. })
    }
}

#[derive(Default)]
struct Queue {
    items: VecDeque<Observation>,
    frames: usize,
    closed: bool,
}

struct Inner {
    queue: Mutex<Queue>,
    ready: Condvar,
    frame_capacity: usize,
    capacity: usize,
    dropped_frames: AtomicU64,
    dropped_other: AtomicU64,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The loop's end of a recording: cheap to clone, never blocks (see the module doc). One
/// observer may feed several recordings ([`Observer::tee`]): each has its own queue, bounds
/// and drop counts, and gets its own copy of what is sent.
#[derive(Clone)]
pub struct Observer {
    sinks: Arc<[Arc<Inner>]>,
}

/// The consumer's end of an [`Observer::queue`]: what a sink of one's own (another file
/// format, a viewer) reads, on its own thread, as the MCAP [`Recorder`] does.
pub struct Observations {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Observations {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Observations").finish_non_exhaustive()
    }
}

impl Observations {
    /// The next observation, waiting for one; `None` once the observer is closed
    /// ([`Observer::close`]) and the queue drained.
    pub fn next(&self) -> Option<Observation> {
        self.inner.next()
    }
}

impl std::fmt::Debug for Observer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Observer")
            .field("dropped", &self.dropped())
            .finish()
    }
}

impl Inner {
    fn new(frame_capacity: usize, capacity: usize) -> Inner {
        Inner {
            queue: Mutex::new(Queue::default()),
            ready: Condvar::new(),
            frame_capacity: frame_capacity.max(1),
            capacity: capacity.max(2),
            dropped_frames: AtomicU64::new(0),
            dropped_other: AtomicU64::new(0),
        }
    }

    fn send(&self, observation: Observation) {
        let frame = observation.is_frame();
        let mut q = lock(&self.queue);
        let full = q.closed
            || q.items.len() >= self.capacity
            || (frame && q.frames >= self.frame_capacity);
        if full {
            drop(q);
            let counter = if frame {
                &self.dropped_frames
            } else {
                &self.dropped_other
            };
            counter.fetch_add(1, Ordering::Relaxed);
            return;
        }
        q.frames += usize::from(frame);
        q.items.push_back(observation);
        drop(q);
        self.ready.notify_one();
    }

    fn close(&self) {
        lock(&self.queue).closed = true;
        self.ready.notify_all();
    }

    /// The next observation, waiting; `None` once closed and drained.
    fn next(&self) -> Option<Observation> {
        let mut q = lock(&self.queue);
        loop {
            if let Some(o) = q.items.pop_front() {
                q.frames -= usize::from(o.is_frame());
                return Some(o);
            }
            if q.closed {
                return None;
            }
            q = self.ready.wait(q).unwrap_or_else(PoisonError::into_inner);
        }
    }
}

impl Observer {
    /// A queue of at most `frame_capacity` frames and `capacity` observations in all: the
    /// observer to give the loop, and the end a sink reads ([`Observations::next`]). Close
    /// the observer ([`Observer::close`]) when the run is over; the reader then drains the
    /// queue and gets `None`.
    pub fn queue(frame_capacity: usize, capacity: usize) -> (Observer, Observations) {
        let inner = Arc::new(Inner::new(frame_capacity, capacity));
        (
            Observer {
                sinks: Arc::new([Arc::clone(&inner)]),
            },
            Observations { inner },
        )
    }

    /// One observer feeding every queue of `observers` (each gets its own copy; a full
    /// queue drops and counts for itself alone). `None` when `observers` is empty.
    pub fn tee(observers: &[&Observer]) -> Option<Observer> {
        let sinks: Vec<Arc<Inner>> = observers
            .iter()
            .flat_map(|o| o.sinks.iter().cloned())
            .collect();
        (!sinks.is_empty()).then(|| Observer {
            sinks: sinks.into(),
        })
    }

    /// Queues an observation for the writer; drops it (and counts it) when the queue is full
    /// or the recording is closed. Never waits for the writer.
    pub fn send(&self, observation: Observation) {
        if let Some((last, rest)) = self.sinks.split_last() {
            for sink in rest {
                sink.send(observation.clone());
            }
            last.send(observation);
        }
    }

    /// Records that the run failed at `t` (loop clock) with `message` (for errors of the run
    /// outside the loop's own endings).
    pub fn failed(&self, t: f64, message: &str) {
        self.send(Observation::Ended {
            t,
            ending: Ending::Failed(message.to_string()),
        });
    }

    /// Observations dropped so far because the writer was behind: (frames, others), summed
    /// over the queues this observer feeds.
    pub fn dropped(&self) -> (u64, u64) {
        self.sinks.iter().fold((0, 0), |(f, o), s| {
            (
                f + s.dropped_frames.load(Ordering::Relaxed),
                o + s.dropped_other.load(Ordering::Relaxed),
            )
        })
    }

    /// Closes every queue this observer feeds: later observations are dropped (and counted),
    /// the readers drain what is queued and then get `None`.
    pub fn close(&self) {
        for sink in self.sinks.iter() {
            sink.close();
        }
    }
}

/// Settings of a [`Recorder`].
#[derive(Clone, Debug)]
pub struct RecordOptions {
    /// Topic names, frames and encodings of the bag (evade's topics default to
    /// `std_msgs/msg/String` JSON here, which every ROS 2 tool reads; see
    /// [`evade_bag::EvadeEncoding`]).
    pub bag: RecorderOptions,
    /// Frames queued for the writer at most (more are dropped and counted).
    pub frame_capacity: usize,
    /// Observations queued at most, frames included.
    pub capacity: usize,
}

impl Default for RecordOptions {
    fn default() -> Self {
        RecordOptions {
            bag: RecorderOptions {
                evade_topics: evade_bag::EvadeEncoding::RosString,
                ..RecorderOptions::default()
            },
            frame_capacity: 16,
            capacity: 4096,
        }
    }
}

/// What a recording wrote.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RecordStats {
    /// The bag.
    pub path: PathBuf,
    /// Frames written (colour, depth, camera info).
    pub frames: u64,
    /// Joint states written (RTDE samples and one at every frame stamp).
    pub joint_states: u64,
    /// `/evade/obstacles` messages.
    pub worlds: u64,
    /// `/evade/trajectory` messages.
    pub trajectories: u64,
    /// `/evade/events` messages.
    pub events: u64,
    /// Frames dropped because the writer was behind.
    pub dropped_frames: u64,
    /// Other observations dropped because the queue was full.
    pub dropped_other: u64,
    /// Observations that could not be written (the first error is in the log).
    pub write_errors: u64,
}

/// A run being recorded: the writer thread and the [`Observer`] that feeds it.
pub struct Recorder {
    observer: Observer,
    thread: Option<JoinHandle<Result<RecordStats, BagError>>>,
    path: PathBuf,
    clock: Clock,
}

impl Recorder {
    /// Starts recording to `path` (the file is created now, as a hidden temporary beside it,
    /// so a path that cannot be written fails here, before the run) with stamps on `clock`.
    pub fn start(path: &Path, clock: Clock, options: RecordOptions) -> Result<Recorder, LiveError> {
        let bag = BagRecorder::create(path, options.bag)
            .map_err(|e| LiveError::Record(format!("{}: {e}", path.display())))?;
        let unix_now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let epoch = unix_now - clock.now();
        let (observer, rx) = Observer::queue(options.frame_capacity, options.capacity);
        let out = path.to_path_buf();
        let thread = std::thread::Builder::new()
            .name("live-record".into())
            .spawn(move || write_loop(bag, &rx, epoch, out))
            .map_err(|e| LiveError::Thread(format!("recorder thread: {e}")))?;
        Ok(Recorder {
            observer,
            thread: Some(thread),
            path: path.to_path_buf(),
            clock,
        })
    }

    /// The observer to give the loop.
    pub fn observer(&self) -> &Observer {
        &self.observer
    }

    /// Records `error` as the run's `failed` ending (now, on the recorder's clock).
    pub fn fail(&self, error: &str) {
        self.observer.failed(self.clock.now(), error);
    }

    /// Writes what is queued, completes the bag and moves it to its path.
    pub fn finish(mut self) -> Result<RecordStats, LiveError> {
        self.observer.close();
        let thread = self
            .thread
            .take()
            .ok_or_else(|| LiveError::Record("the recorder was already finished".into()))?;
        let mut stats = thread
            .join()
            .map_err(|_| LiveError::Thread("the recorder thread panicked".into()))?
            .map_err(|e| LiveError::Record(format!("{}: {e}", self.path.display())))?;
        let (frames, other) = self.observer.dropped();
        stats.dropped_frames = frames;
        stats.dropped_other = other;
        Ok(stats)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if let Some(thread) = self.thread.take() {
            // Not finished (an early return, a panic unwinding): the writer completes the bag
            // with what was recorded, so it is a valid file.
            self.observer.close();
            let _ = thread.join();
        }
    }
}

/// One obstacle of `/evade/obstacles` in a recorded run.
#[derive(Serialize)]
struct TrackedMsg<'a> {
    #[serde(flatten)]
    obstacle: &'a Obstacle,
    track_id: u64,
    speed: f64,
}

/// `/evade/obstacles` in a recorded run.
#[derive(Serialize)]
struct WorldMsg<'a> {
    frame: u64,
    joints: Joints,
    decision: Decision,
    #[serde(skip_serializing_if = "Option::is_none")]
    watched: Option<Watched>,
    obstacles: Vec<TrackedMsg<'a>>,
}

/// `/evade/trajectory` in a recorded run.
#[derive(Serialize)]
struct TrajectoryMsg<'a> {
    t: &'a [f64],
    q: &'a [Joints],
    qd: &'a [Joints],
    waypoints: &'a [Joints],
}

/// The bag's event for a timeline event: its kind (a path sent after a stop is a replan),
/// the particulars as its reason ([`EventKind::detail`]), the joints and the frame it
/// concerns where it has them.
fn run_event(kind: &EventKind, stopped_before: bool) -> RunEvent {
    let (kind_of_bag, joints, frame) = match kind {
        EventKind::FirstSeen { .. } => (RunEventKind::FirstSeen, None, None),
        EventKind::Sent { waypoints, .. } => (
            if stopped_before {
                RunEventKind::Replan
            } else {
                RunEventKind::Plan
            },
            waypoints.first().copied(),
            None,
        ),
        EventKind::PlanFailed { .. } => (RunEventKind::PlanFailed, None, None),
        EventKind::Stop { frame, .. } => (RunEventKind::Stop, None, Some(*frame)),
        EventKind::AtRest { q } => (RunEventKind::AtRest, Some(*q), None),
        EventKind::Look { q, .. } => (RunEventKind::Look, Some(*q), None),
        EventKind::GoalReached => (RunEventKind::GoalReached, None, None),
        EventKind::GaveUp { .. } => (RunEventKind::GaveUp, None, None),
    };
    RunEvent {
        kind: kind_of_bag,
        reason: kind.detail(),
        joints,
        frame,
    }
}

/// The writer thread: observations → bag, until closed; then the bag is finished.
fn write_loop(
    mut bag: BagRecorder,
    rx: &Observations,
    epoch: f64,
    path: PathBuf,
) -> Result<RecordStats, BagError> {
    let mut stats = RecordStats {
        path,
        ..RecordStats::default()
    };
    let mut stopped_before = false;
    while let Some(observation) = rx.next() {
        let result = write_one(
            &mut bag,
            observation,
            epoch,
            &mut stats,
            &mut stopped_before,
        );
        if let Err(e) = result {
            if stats.write_errors == 0 {
                tracing::error!("recording: {e}");
            }
            stats.write_errors += 1;
        }
    }
    bag.finish()?;
    Ok(stats)
}

fn write_joints(
    bag: &mut BagRecorder,
    samples: &[JointSample],
    epoch: f64,
    stats: &mut RecordStats,
) -> Result<(), BagError> {
    for s in samples {
        bag.record_joint_state(epoch + s.stamp, &s.q, Some(&s.qd))?;
        stats.joint_states += 1;
    }
    Ok(())
}

fn write_one(
    bag: &mut BagRecorder,
    observation: Observation,
    epoch: f64,
    stats: &mut RecordStats,
    stopped_before: &mut bool,
) -> Result<(), BagError> {
    match observation {
        Observation::Frame {
            mut frame,
            joint_samples,
        } => {
            write_joints(bag, &joint_samples, epoch, stats)?;
            frame.stamp += epoch;
            bag.record_frame(&frame)?;
            stats.frames += 1;
            stats.joint_states += u64::from(frame.joints.is_some());
        }
        Observation::Joints(samples) => write_joints(bag, &samples, epoch, stats)?,
        Observation::World {
            index,
            stamp,
            joints,
            decision,
            watched,
            obstacles,
        } => {
            let msg = WorldMsg {
                frame: index,
                joints,
                decision,
                watched,
                obstacles: obstacles
                    .iter()
                    .map(|t| TrackedMsg {
                        obstacle: &t.obstacle,
                        track_id: t.id,
                        speed: t.speed,
                    })
                    .collect(),
            };
            bag.record_obstacles(epoch + stamp, &msg)?;
            stats.worlds += 1;
        }
        Observation::Sent {
            t,
            trajectory,
            waypoints,
        } => {
            let msg = TrajectoryMsg {
                t: &trajectory.t,
                q: &trajectory.q,
                qd: &trajectory.qd,
                waypoints: &waypoints,
            };
            bag.record_trajectory(epoch + t, &msg)?;
            stats.trajectories += 1;
        }
        Observation::Event(e) => {
            let event = run_event(&e.kind, *stopped_before);
            *stopped_before |= event.kind == RunEventKind::Stop;
            bag.record_event(epoch + e.t, &event)?;
            stats.events += 1;
        }
        Observation::Ended { t, ending } => {
            // Reaching the goal and giving up are events of the timeline already.
            if let Ending::Failed(message) = ending {
                let event = RunEvent {
                    kind: RunEventKind::Failed,
                    reason: message,
                    joints: None,
                    frame: None,
                };
                bag.record_event(epoch + t, &event)?;
                stats.events += 1;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(t: f64) -> Observation {
        Observation::Event(Event {
            t,
            kind: EventKind::GoalReached,
        })
    }

    fn frame() -> Observation {
        let camera = evade_camera::scenario::default_camera(true).half().half();
        let frame = evade_camera::Frame {
            color: evade_camera::RgbImage::new(camera.width, camera.height),
            depth: evade_camera::DepthImage {
                width: camera.width,
                height: camera.height,
                data: vec![0; (camera.width * camera.height) as usize],
                scale: evade_camera::DEFAULT_DEPTH_SCALE,
            },
            camera,
            labels: None,
        };
        Observation::Frame {
            frame: Box::new(TimedFrame {
                index: 0,
                stamp: 1.0,
                joints: Some([0.0; 6]),
                frame,
            }),
            joint_samples: Vec::new(),
        }
    }

    /// A full queue drops and counts instead of waiting; the order of what is kept holds.
    #[test]
    fn a_full_queue_drops_and_counts() {
        let (obs, rx) = Observer::queue(1, 3);
        obs.send(frame());
        obs.send(frame()); // a second frame: over the frame capacity
        obs.send(event(1.0));
        obs.send(event(2.0));
        obs.send(event(3.0)); // over the capacity
        assert_eq!(obs.dropped(), (1, 1));
        assert!(matches!(rx.next(), Some(Observation::Frame { .. })));
        obs.send(frame()); // room again
        assert_eq!(obs.dropped(), (1, 1));
        assert!(matches!(
            rx.next(),
            Some(Observation::Event(Event { t: 1.0, .. }))
        ));
        assert!(matches!(
            rx.next(),
            Some(Observation::Event(Event { t: 2.0, .. }))
        ));
        assert!(matches!(rx.next(), Some(Observation::Frame { .. })));
        obs.close();
        assert!(rx.next().is_none());
        obs.send(event(4.0));
        assert_eq!(obs.dropped(), (1, 2), "a closed recording drops");
    }

    /// A tee gives every queue its own copy; a full queue drops for itself alone, and
    /// closing the tee closes them all.
    #[test]
    fn a_tee_feeds_each_queue_and_each_drops_alone() {
        let (small, small_rx) = Observer::queue(1, 2);
        let (large, large_rx) = Observer::queue(4, 8);
        assert!(Observer::tee(&[]).is_none());
        let tee = Observer::tee(&[&small, &large]).expect("two queues");
        tee.send(frame());
        tee.send(frame()); // over the small queue's frame capacity only
        tee.send(event(1.0));
        assert_eq!(small.dropped(), (1, 0));
        assert_eq!(large.dropped(), (0, 0));
        assert_eq!(tee.dropped(), (1, 0), "the tee sums its queues");
        tee.close();
        let drain = |rx: &Observations| std::iter::from_fn(|| rx.next()).count();
        assert_eq!(drain(&small_rx), 2);
        assert_eq!(drain(&large_rx), 3);
    }

    /// A stop is a `stop` with its frame; a path sent after it is a `replan`.
    #[test]
    fn timeline_events_map_to_bag_events() {
        let sent = EventKind::Sent {
            plan_us: 1.0,
            path_length: 1.0,
            duration: 1.0,
            waypoints: vec![[0.0; 6]],
        };
        assert_eq!(run_event(&sent, false).kind, RunEventKind::Plan);
        assert_eq!(run_event(&sent, true).kind, RunEventKind::Replan);
        let stop = run_event(
            &EventKind::Stop {
                frame: 7,
                latency: 0.01,
                reason: "obstacle 2 on the path".into(),
            },
            false,
        );
        assert_eq!(stop.kind, RunEventKind::Stop);
        assert_eq!(stop.frame, Some(7));
        assert!(stop.reason.contains("obstacle 2"), "{}", stop.reason);
    }
}
