//! The arm's joints over time, read over RTDE on a connection of the loop's own.
//!
//! [`JointHistory`] keeps the last few seconds of `(stamp, actual_q, actual_qd)` on the loop's
//! clock (seconds since [`crate::Clock`]'s origin, stamped when the sample arrives on this
//! PC). [`JointHistory::at`] interpolates the joints at a frame's capture stamp for the
//! self-filter; a stamp outside what the history holds has no joint state (the frame is not
//! used, see the crate doc). [`RtdeWatch`] is the thread that fills it and notices when RTDE is
//! lost.

use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use evade_kinematics::Joints;
use evade_ur::rtde::{RtdeClient, RtdeOptions, RtdeStream, StreamOptions};
use evade_ur::state::SafetyMode;

use crate::{Clock, LiveError};

/// One joint sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSample {
    /// Loop-clock time the sample arrived, s.
    pub stamp: f64,
    /// Joint positions, rad.
    pub q: Joints,
    /// Joint velocities, rad/s.
    pub qd: Joints,
}

#[derive(Debug, Default)]
struct Inner {
    samples: VecDeque<JointSample>,
    safety: Option<SafetyMode>,
    lost: Option<String>,
}

/// The last `keep_s` seconds of joint samples (shared between threads).
#[derive(Debug)]
pub struct JointHistory {
    inner: Mutex<Inner>,
    keep_s: f64,
}

impl JointHistory {
    /// An empty history that keeps `keep_s` seconds.
    pub fn new(keep_s: f64) -> JointHistory {
        JointHistory {
            inner: Mutex::new(Inner::default()),
            keep_s,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Adds a sample (samples older than the newest are ignored: the history is ordered).
    pub fn push(&self, sample: JointSample) {
        let mut inner = self.lock();
        if inner
            .samples
            .back()
            .is_some_and(|b| b.stamp >= sample.stamp)
        {
            return;
        }
        inner.samples.push_back(sample);
        while inner
            .samples
            .front()
            .is_some_and(|f| f.stamp < sample.stamp - self.keep_s)
        {
            inner.samples.pop_front();
        }
    }

    /// The newest sample.
    pub fn latest(&self) -> Option<JointSample> {
        self.lock().samples.back().copied()
    }

    /// The newest sample, waiting up to `timeout` for a first one (the RTDE client may still be
    /// starting when frames already arrive: a bag played as fast as possible); `None` when
    /// none came, or RTDE was lost.
    pub fn wait_latest(&self, timeout: std::time::Duration) -> Option<JointSample> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            if let Some(s) = self.latest() {
                return Some(s);
            }
            if self.lost().is_some() || std::time::Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// The joints at `stamp`, linearly interpolated between the samples around it; `None`
    /// when `stamp` is before the oldest sample or more than `max_ahead` seconds after the
    /// newest (no joint state for that time).
    pub fn at(&self, stamp: f64, max_ahead: f64) -> Option<Joints> {
        let inner = self.lock();
        let s = &inner.samples;
        let (first, last) = (s.front()?, s.back()?);
        if stamp < first.stamp {
            return None;
        }
        if stamp >= last.stamp {
            return (stamp - last.stamp <= max_ahead).then_some(last.q);
        }
        let i = s
            .partition_point(|x| x.stamp <= stamp)
            .clamp(1, s.len() - 1);
        let (a, b) = (&s[i - 1], &s[i]);
        let f = (stamp - a.stamp) / (b.stamp - a.stamp);
        Some(std::array::from_fn(|j| a.q[j] + f * (b.q[j] - a.q[j])))
    }

    /// The samples kept with `after < stamp < before`, oldest first (what a recorder writes
    /// between two frames).
    pub fn between(&self, after: f64, before: f64) -> Vec<JointSample> {
        let inner = self.lock();
        let s = &inner.samples;
        let from = s.partition_point(|x| x.stamp <= after);
        let to = s.partition_point(|x| x.stamp < before);
        s.range(from..to.max(from)).copied().collect()
    }

    /// The controller's last safety mode.
    pub fn safety(&self) -> Option<SafetyMode> {
        self.lock().safety
    }

    /// Why RTDE was lost, once it was.
    pub fn lost(&self) -> Option<String> {
        self.lock().lost.clone()
    }

    /// Marks RTDE lost.
    pub fn set_lost(&self, why: String) {
        self.lock().lost.get_or_insert(why);
    }

    fn set_safety(&self, mode: Option<SafetyMode>) {
        self.lock().safety = mode;
    }
}

/// The thread that reads RTDE into a [`JointHistory`] until told to stop or the connection
/// goes stale (`stale_after` without a sample: RTDE lost).
pub struct RtdeWatch {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl RtdeWatch {
    /// Connects to the controller's RTDE port and starts the reader.
    pub fn start(
        rtde: SocketAddr,
        history: Arc<JointHistory>,
        clock: Clock,
        stale_after: Duration,
    ) -> Result<RtdeWatch, LiveError> {
        let stream = rtde_stream(
            rtde,
            &["timestamp", "actual_q", "actual_qd", "safety_mode"],
            stale_after,
            "RTDE watch",
        )?;
        let stop = Arc::new(AtomicBool::new(false));
        let stop_flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("rtde-watch".into())
            .spawn(move || {
                while !stop_flag.load(Ordering::Acquire) {
                    match stream.next(stale_after) {
                        Ok(s) => {
                            let (Some(q), Some(qd)) = (s.actual_q(), s.actual_qd()) else {
                                history.set_lost("RTDE sample without actual_q/actual_qd".into());
                                return;
                            };
                            history.set_safety(s.safety_mode());
                            history.push(JointSample {
                                stamp: clock.now(),
                                q,
                                qd,
                            });
                        }
                        Err(e) => {
                            history.set_lost(format!("RTDE lost: {e}"));
                            return;
                        }
                    }
                }
            })
            .map_err(|e| LiveError::Robot(format!("spawning the RTDE watch: {e}")))?;
        Ok(RtdeWatch {
            stop,
            thread: Some(thread),
        })
    }
}

impl Drop for RtdeWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// An RTDE connection of its own to `rtde` streaming `variables` at the controller's full
/// rate (`what` names it in errors).
fn rtde_stream(
    rtde: SocketAddr,
    variables: &[&str],
    stale_after: Duration,
    what: &str,
) -> Result<RtdeStream, LiveError> {
    let robot = |e: evade_ur::UrError| LiveError::Robot(format!("{what} at {rtde}: {e}"));
    let mut client = RtdeClient::connect(
        rtde,
        &RtdeOptions {
            timeout: Duration::from_secs(2),
            prefer_v2: true,
        },
    )
    .map_err(robot)?;
    let frequency = client.controller_version().max_frequency();
    client.setup_outputs(variables, frequency).map_err(robot)?;
    client
        .start_streaming(StreamOptions { stale_after })
        .map_err(robot)
}

/// A joint reader for the simulated camera: the newest `actual_q` of an RTDE connection of
/// its own (`None` while there is none or it is older than 100 ms).
pub fn rtde_joint_reader(
    rtde: SocketAddr,
) -> Result<Box<dyn FnMut() -> Option<Joints> + Send>, LiveError> {
    let stream = rtde_stream(
        rtde,
        &["actual_q"],
        Duration::from_millis(100),
        "RTDE for the camera",
    )?;
    Ok(Box::new(move || {
        stream
            .latest()
            .filter(|s| s.age() < Duration::from_millis(100))
            .and_then(|s| s.actual_q())
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, q0: f64) -> JointSample {
        JointSample {
            stamp: t,
            q: [q0, 0.0, 0.0, 0.0, 0.0, 0.0],
            qd: [0.0; 6],
        }
    }

    #[test]
    fn interpolates_inside_and_refuses_outside() {
        let h = JointHistory::new(1.0);
        h.push(sample(1.0, 0.0));
        h.push(sample(1.1, 1.0));
        h.push(sample(1.05, 9.0)); // out of order: ignored
        assert!((h.at(1.025, 0.01).unwrap()[0] - 0.25).abs() < 1e-12);
        assert_eq!(h.at(0.9, 0.01), None);
        assert_eq!(h.at(1.105, 0.01).unwrap()[0], 1.0);
        assert_eq!(h.at(1.2, 0.01), None);
        h.push(sample(3.0, 2.0));
        assert_eq!(h.at(1.05, 0.01), None, "older than keep_s is forgotten");
    }

    #[test]
    fn wait_latest_waits_for_a_first_sample_and_not_past_a_loss() {
        use std::sync::Arc;
        use std::time::{Duration, Instant};
        let h = Arc::new(JointHistory::new(1.0));
        let late = {
            let h = h.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(50));
                h.push(sample(1.0, 0.5));
            })
        };
        let s = h
            .wait_latest(Duration::from_secs(5))
            .expect("the late sample");
        assert_eq!(s.q[0], 0.5);
        late.join().unwrap();
        // Nothing comes: None after the timeout; lost: None at once.
        let empty = JointHistory::new(1.0);
        let t = Instant::now();
        assert!(empty.wait_latest(Duration::from_millis(30)).is_none());
        assert!(t.elapsed() >= Duration::from_millis(30));
        empty.set_lost("gone".into());
        let t = Instant::now();
        assert!(empty.wait_latest(Duration::from_secs(5)).is_none());
        assert!(t.elapsed() < Duration::from_secs(1));
    }

    #[test]
    fn between_is_open_on_both_ends() {
        let h = JointHistory::new(10.0);
        for k in 0..5 {
            h.push(sample(f64::from(k), f64::from(k)));
        }
        let stamps = |v: Vec<JointSample>| v.iter().map(|s| s.stamp).collect::<Vec<_>>();
        assert_eq!(stamps(h.between(1.0, 3.0)), vec![2.0]);
        assert_eq!(stamps(h.between(0.5, 3.5)), vec![1.0, 2.0, 3.0]);
        assert_eq!(stamps(h.between(f64::NEG_INFINITY, 1.0)), vec![0.0]);
        assert_eq!(stamps(h.between(3.0, f64::INFINITY)), vec![4.0]);
        assert!(h.between(3.0, 1.0).is_empty());
    }
}
