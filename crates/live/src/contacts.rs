//! Contacts of an arm with scripted (moving) objects, counted from outside the loop.
//!
//! A simulated controller checks the arm against a fixed ground truth; objects that move on
//! a script ([`evade_camera::sim_source::ScriptedObject`]) are checked here instead: a thread
//! samples the arm's joints every 2 ms, places the scripted objects at that time and counts
//! each new contact, apart by whether the arm was moving (any joint faster than 1 mrad/s) or
//! at rest (an object walking into an arm at rest).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use evade_camera::sim_source::ScriptedObject;
use evade_geometry::{CollisionWorld, RobotBody, Scene};
use evade_kinematics::Joints;
use glam::DVec3;

use crate::{Clock, LiveError};

/// An upright cylinder sliding on a straight horizontal line (a person's forearm crossing
/// the cell, as the moving-obstacle tests, `evade bench live` and demo scene 5 script it).
#[derive(Clone, Copy, Debug)]
pub struct Crossing {
    /// Where the cylinder's axis starts (its centre height is the cylinder's own).
    pub from: DVec3,
    /// Unit horizontal direction.
    pub dir: DVec3,
    /// Distance travelled, m.
    pub length: f64,
    /// Cylinder radius, m.
    pub radius: f64,
    /// Cylinder height, m (centred on `from.z`).
    pub height: f64,
}

impl Crossing {
    /// Whether the cylinder, anywhere along the line, stays more than `spare` from every
    /// collision sphere of the arm at each of `configs` — base and shoulder included: a line
    /// through the robot's pedestal is not a thing a person's arm can do.
    pub fn misses(&self, body: &RobotBody, configs: &[Joints], spare: f64) -> bool {
        let top = self.from.z + 0.5 * self.height;
        configs.iter().all(|q| {
            body.spheres_at(q).iter().all(|s| {
                let along = (s.center - self.from).dot(self.dir).clamp(0.0, self.length);
                let closest = self.from + self.dir * along;
                let horizontal = (s.center - closest).truncate().length();
                horizontal >= self.radius + s.radius + spare || s.center.z - s.radius >= top + spare
            })
        })
    }
}

/// What reads the arm's joints and joint speeds.
pub type ArmReader = Box<dyn FnMut() -> Option<(Joints, Joints)> + Send>;

/// Contact counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ContactCounts {
    /// New contacts while the arm moved.
    pub moving: u64,
    /// New contacts with the arm at rest.
    pub at_rest: u64,
}

/// The counting thread.
pub struct ScriptContacts {
    stop: Arc<AtomicBool>,
    counts: Arc<Mutex<ContactCounts>>,
    thread: Option<JoinHandle<()>>,
}

impl ScriptContacts {
    /// Starts counting contacts of the robot of `cell` (its objects are ignored) with
    /// `script`, on `clock`.
    pub fn start(
        cell: &Scene,
        script: Vec<ScriptedObject>,
        clock: Clock,
        mut arm: ArmReader,
    ) -> Result<ScriptContacts, LiveError> {
        let stop = Arc::new(AtomicBool::new(false));
        let counts = Arc::new(Mutex::new(ContactCounts::default()));
        let (st, c) = (stop.clone(), counts.clone());
        let mut base = cell.clone();
        base.objects.clear();
        let thread = std::thread::Builder::new()
            .name("script-contacts".into())
            .spawn(move || {
                let mut touching = false;
                while !st.load(Ordering::Acquire) {
                    let t = clock.now();
                    if let Some((q, qd)) = arm() {
                        let mut scene = base.clone();
                        scene.objects = script.iter().filter_map(|s| s.at(t)).collect();
                        let hit = !scene.objects.is_empty()
                            && CollisionWorld::new(&scene).is_ok_and(|w| w.check(&q).is_some());
                        if hit && !touching {
                            let mut c = c.lock().unwrap_or_else(PoisonError::into_inner);
                            if qd.iter().any(|v| v.abs() > 1e-3) {
                                c.moving += 1;
                            } else {
                                c.at_rest += 1;
                            }
                        }
                        touching = hit;
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
            })
            .map_err(|e| LiveError::Thread(format!("contact counter: {e}")))?;
        Ok(ScriptContacts {
            stop,
            counts,
            thread: Some(thread),
        })
    }

    /// Stops counting; the counts.
    pub fn finish(mut self) -> ContactCounts {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        *self.counts.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Drop for ScriptContacts {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
