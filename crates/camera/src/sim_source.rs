//! The simulated camera as a [`FrameSource`]: the ground-truth cell rendered at the arm's
//! **actual** joints, at a fixed rate, with objects that appear, move and leave on a script.
//!
//! A render thread of its own ticks at the rate (default 30 Hz, [`SimCameraConfig`]): at each
//! tick it reads the joints from the caller's joint reader (over RTDE, on a real or simulated
//! controller), takes the stamp, places the scripted objects at that time and renders. The
//! frame waits in a one-frame mailbox; a frame the consumer has not taken when the next is
//! ready is replaced (its index is skipped: a dropped frame, as a camera driver with a full
//! queue). A tick whose render is late is skipped the same way. A tick without joints (the
//! reader returned `None`) renders nothing and is skipped.
//!
//! The frame carries the render joints only when [`SimCameraConfig::joints_in_frame`] says so;
//! by default it carries none, like a real camera, and the consumer interpolates its own RTDE
//! history at the stamp.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use evade_geometry::{Object, Scene, Shape};
use evade_kinematics::{Joints, Pose};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::scenario::render_scene;
use crate::source::{FrameSource, SourceError, TimedFrame};
use crate::{CameraError, CameraInfo, RenderOptions};

/// One scripted object: what it is, when it enters the cell, where, how it moves, when it
/// leaves. The file form is [`ScriptEntry`].
#[derive(Clone, Debug, PartialEq)]
pub struct ScriptedObject {
    /// The object at `appear_s` (its pose then).
    pub object: Object,
    /// When it appears, s on the camera's clock.
    pub appear_s: f64,
    /// When it leaves (none: it stays).
    pub leave_s: Option<f64>,
    /// Its constant velocity from `appear_s`, m/s (base frame).
    pub velocity: DVec3,
}

impl ScriptedObject {
    /// The object at time `t`, if it is in the cell then.
    pub fn at(&self, t: f64) -> Option<Object> {
        if t < self.appear_s || self.leave_s.is_some_and(|l| t >= l) {
            return None;
        }
        let mut o = self.object.clone();
        o.pose.translation += self.velocity * (t - self.appear_s);
        Some(o)
    }
}

/// The cell at time `t`: `cell` plus the scripted objects present then.
pub fn scene_at(cell: &Scene, script: &[ScriptedObject], t: f64) -> Scene {
    let mut scene = cell.clone();
    scene.objects.extend(script.iter().filter_map(|s| s.at(t)));
    scene
}

/// A scripted object as written in a scene file (`[[script]]`, read by [`crate::script`]) or
/// in `evade run`'s configuration (`[[camera.script]]`, the older place):
///
/// ```toml
/// [[script]]
/// name = "forearm"
/// shape = "cylinder"      # cylinder | box | sphere
/// radius = 0.045          # cylinder, sphere
/// height = 0.3            # cylinder
/// # size = [0.1, 0.1, 0.2]  # box
/// position = [0.5, -0.6, 0.25]
/// rpy = [0.0, 0.0, 0.0]   # optional
/// velocity = [0.0, 0.5, 0.0]  # m/s, default at rest
/// appear_s = 1.0
/// leave_s = 5.0           # optional
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptEntry {
    /// Object name (unique in the cell).
    pub name: String,
    /// `cylinder`, `box` or `sphere`.
    pub shape: String,
    /// Radius of a cylinder or sphere, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Height of a cylinder (upright), m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f64>,
    /// Edge lengths of a box, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[f64; 3]>,
    /// Centre at `appear_s`, m (base frame).
    pub position: [f64; 3],
    /// Orientation, roll-pitch-yaw, rad (default upright, axes of the base frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rpy: Option<[f64; 3]>,
    /// Velocity, m/s.
    #[serde(default)]
    pub velocity: [f64; 3],
    /// When it appears, s.
    pub appear_s: f64,
    /// When it leaves, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub leave_s: Option<f64>,
}

impl ScriptEntry {
    /// The scripted object, or an error naming the entry and what is wrong.
    pub fn to_scripted(&self) -> Result<ScriptedObject, CameraError> {
        self.scripted().map_err(|(field, m)| {
            CameraError::InvalidArgument(format!("script `{}`.{field}: {m}", self.name))
        })
    }

    /// The scripted object, or the field that is wrong and what is wrong with it.
    pub fn scripted(&self) -> Result<ScriptedObject, (&'static str, String)> {
        let positive = |v: Option<f64>, what: &'static str| match v {
            Some(x) if x.is_finite() && x > 0.0 => Ok(x),
            Some(x) => Err((what, format!("{x} must be a positive number of metres"))),
            None => Err((what, format!("a {} needs `{what}`", self.shape))),
        };
        let shape = match self.shape.as_str() {
            "cylinder" => Shape::Cylinder {
                radius: positive(self.radius, "radius")?,
                height: positive(self.height, "height")?,
            },
            "sphere" => Shape::Sphere {
                radius: positive(self.radius, "radius")?,
            },
            "box" => {
                let s = self
                    .size
                    .ok_or_else(|| ("size", "a box needs `size`".to_string()))?;
                for v in s {
                    positive(Some(v), "size")?;
                }
                Shape::Box {
                    size: DVec3::from_array(s),
                }
            }
            other => {
                return Err((
                    "shape",
                    format!("`{other}`: expected cylinder, box or sphere"),
                ));
            }
        };
        let finite = |v: &[f64; 3], what: &'static str| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err((what, format!("{v:?} must be finite")))
            }
        };
        finite(&self.position, "position")?;
        finite(&self.velocity, "velocity")?;
        if let Some(rpy) = &self.rpy {
            finite(rpy, "rpy")?;
        }
        if !(self.appear_s.is_finite() && self.appear_s >= 0.0) {
            return Err(("appear_s", format!("{} must be >= 0 s", self.appear_s)));
        }
        if let Some(l) = self.leave_s
            && !(l.is_finite() && l > self.appear_s)
        {
            return Err((
                "leave_s",
                format!("{l} must be after appear_s = {}", self.appear_s),
            ));
        }
        let pose = match self.rpy {
            Some(rpy) => Pose::from_rpy(self.position, rpy),
            None => Pose::from_translation(DVec3::from_array(self.position)),
        };
        Ok(ScriptedObject {
            object: Object {
                name: self.name.clone(),
                shape,
                pose,
                label: Some("unknown".into()),
                color: Some([70, 110, 200]),
            },
            appear_s: self.appear_s,
            leave_s: self.leave_s,
            velocity: DVec3::from_array(self.velocity),
        })
    }
}

/// Settings of a [`SimCamera`].
#[derive(Clone, Debug)]
pub struct SimCameraConfig {
    /// Frames per second (default 30).
    pub rate_hz: f64,
    /// The camera (intrinsics, pose).
    pub camera: CameraInfo,
    /// Sensor noise seed (each frame's noise is seeded by `seed + index`); `None`: no noise.
    pub noise_seed: Option<u64>,
    /// Whether each frame carries its render joints (a consumer then needs no joint history).
    pub joints_in_frame: bool,
    /// Stop after this many ticks (the stream then ends).
    pub max_frames: Option<u64>,
}

impl SimCameraConfig {
    /// 30 Hz with Kinect-v2-like noise, no joints in the frame.
    pub fn new(camera: CameraInfo) -> SimCameraConfig {
        SimCameraConfig {
            rate_hz: 30.0,
            camera,
            noise_seed: Some(1),
            joints_in_frame: false,
            max_frames: None,
        }
    }
}

/// What reads the arm's actual joints for the renderer (`None`: not known now).
pub type JointReader = Box<dyn FnMut() -> Option<Joints> + Send>;

#[derive(Default)]
struct Mailbox {
    frame: Option<TimedFrame>,
    ended: bool,
}

/// The simulated camera (see the module doc).
pub struct SimCamera {
    mailbox: Arc<(Mutex<Mailbox>, Condvar)>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    rate_hz: f64,
}

impl SimCamera {
    /// Starts rendering `cell` (+ `script`) at the joints `joints` reads, stamped on the clock
    /// whose zero is `origin` (the script's times are on it too).
    pub fn start(
        cell: Scene,
        script: Vec<ScriptedObject>,
        config: SimCameraConfig,
        origin: Instant,
        mut joints: JointReader,
    ) -> Result<SimCamera, CameraError> {
        if !(config.rate_hz.is_finite() && config.rate_hz > 0.0 && config.rate_hz <= 1000.0) {
            return Err(CameraError::InvalidArgument(format!(
                "sim camera rate {} Hz: expected (0, 1000]",
                config.rate_hz
            )));
        }
        let mailbox = Arc::new((Mutex::new(Mailbox::default()), Condvar::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (mb, st) = (mailbox.clone(), stop.clone());
        let rate_hz = config.rate_hz;
        let thread = std::thread::Builder::new()
            .name("sim-camera".into())
            .spawn(move || {
                let period = 1.0 / config.rate_hz;
                let start = origin.elapsed().as_secs_f64();
                let mut tick: u64 = 0;
                while !st.load(Ordering::Acquire) {
                    if config.max_frames.is_some_and(|m| tick >= m) {
                        break;
                    }
                    let due = start + tick as f64 * period;
                    let now = origin.elapsed().as_secs_f64();
                    if due > now {
                        std::thread::sleep(Duration::from_secs_f64(due - now));
                    } else if now - due > period {
                        // Late by more than a period: this tick is lost.
                        tick += 1;
                        continue;
                    }
                    let index = tick;
                    tick += 1;
                    let Some(q) = joints() else { continue };
                    let stamp = origin.elapsed().as_secs_f64();
                    let scene = scene_at(&cell, &script, stamp);
                    let options = match config.noise_seed {
                        Some(s) => RenderOptions::kinect_v2(s.wrapping_add(index)),
                        None => RenderOptions::exact(),
                    };
                    let (frame, _) = render_scene(
                        "sim-camera",
                        config.noise_seed.map(|s| s.wrapping_add(index)),
                        &scene,
                        &q,
                        &config.camera,
                        &options,
                    );
                    let (lock, cv) = &*mb;
                    let mut m = lock
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner);
                    m.frame = Some(TimedFrame {
                        index,
                        stamp,
                        joints: config.joints_in_frame.then_some(q),
                        frame,
                    });
                    cv.notify_all();
                }
                let (lock, cv) = &*mb;
                lock.lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner)
                    .ended = true;
                cv.notify_all();
            })
            .map_err(|e| CameraError::InvalidArgument(format!("starting the sim camera: {e}")))?;
        Ok(SimCamera {
            mailbox,
            stop,
            thread: Some(thread),
            rate_hz,
        })
    }
}

impl FrameSource for SimCamera {
    fn name(&self) -> String {
        format!("sim camera {} Hz", self.rate_hz)
    }

    fn period(&self) -> Option<f64> {
        Some(1.0 / self.rate_hz)
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Option<TimedFrame>, SourceError> {
        let (lock, cv) = &*self.mailbox;
        let deadline = Instant::now() + timeout;
        let mut m = lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        loop {
            if let Some(f) = m.frame.take() {
                return Ok(Some(f));
            }
            if m.ended {
                return Ok(None);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(SourceError::Timeout {
                    source_name: format!("sim camera {} Hz", self.rate_hz),
                    waited: timeout,
                });
            }
            m = cv
                .wait_timeout(m, deadline - now)
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .0;
        }
    }
}

impl Drop for SimCamera {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{default_camera, validation_1};

    #[test]
    fn scripted_objects_appear_move_and_leave() {
        let entry = ScriptEntry {
            name: "arm".into(),
            shape: "cylinder".into(),
            radius: Some(0.04),
            height: Some(0.3),
            size: None,
            position: [0.5, 0.0, 0.2],
            rpy: None,
            velocity: [0.0, 1.0, 0.0],
            appear_s: 1.0,
            leave_s: Some(2.0),
        };
        let s = entry.to_scripted().unwrap();
        assert!(s.at(0.5).is_none());
        let o = s.at(1.5).unwrap();
        assert!((o.pose.translation.y - 0.5).abs() < 1e-12);
        assert!(s.at(2.0).is_none());
        let bad = ScriptEntry {
            shape: "cone".into(),
            ..entry.clone()
        };
        assert!(bad.to_scripted().unwrap_err().to_string().contains("cone"));
        let bad = ScriptEntry {
            radius: None,
            ..entry
        };
        assert!(
            bad.to_scripted()
                .unwrap_err()
                .to_string()
                .contains("radius")
        );
    }

    #[test]
    fn renders_at_the_rate_at_the_joints_read() {
        let cell = validation_1();
        let q = cell.start.unwrap_or_default();
        let mut config = SimCameraConfig::new(default_camera(true).half().half());
        config.rate_hz = 20.0;
        config.joints_in_frame = true;
        config.max_frames = Some(3);
        let mut cam = SimCamera::start(
            cell,
            vec![],
            config,
            Instant::now(),
            Box::new(move || Some(q)),
        )
        .unwrap();
        let mut stamps = Vec::new();
        while let Some(f) = cam.next_frame(Duration::from_secs(5)).unwrap() {
            assert_eq!(f.joints, Some(q));
            stamps.push(f.stamp);
        }
        assert!(!stamps.is_empty());
        assert!(stamps.windows(2).all(|w| w[1] > w[0]));
    }
}
