//! The watcher's question, for every frame: is the rest of the trajectory still certified
//! free against the world model, with a separation margin that grows with speed and latency?
//!
//! **The margin** ([`Margin`]), speed-and-separation style, per obstacle:
//!
//! `margin = v·T + C`
//!
//! - `v` — the obstacle's speed, m/s, as the world model tracks it frame to frame
//!   ([`evade_vision::memory::TrackedObstacle::speed`]; 0 for an obstacle at rest or seen
//!   once);
//! - `T` — how long the obstacle can move before the arm has stopped if this decision were
//!   "stop": the frame's age when the decision is taken (capture → decision, measured), plus
//!   one frame period (the next chance to see it), plus the arm's stopping time from its
//!   current joint speed at the stop's deceleration (`max |qd| / a`), s;
//! - `C` — a constant for what the camera and the model get wrong (depth noise, the fit's
//!   error, voxel quantisation), [`Margin::constant`], m; the planning padding
//!   (`MotionConfig::padding`) is applied to every object on top of it.
//!
//! Each perceived obstacle is grown by its margin (a cylinder's radius and height, a box's
//! edges, a voxel's edge: the grown cube contains every point within the margin of the
//! original), so an obstacle moving towards the path is a conflict before it reaches it. The
//! static cell (table, wall) is not grown.
//!
//! **The rest of the path** ([`RestOfPath`]): from the trajectory sample nearest the arm's
//! newest joints, through the plan's remaining waypoints (the trajectory stops at each, so
//! the straight joint segments between them are the motion), each segment checked with the
//! certified [`CollisionWorld::motion_free`].

use evade_geometry::{CollisionWorld, Object, RobotBody, Scene, Shape};
use evade_kinematics::Joints;
use evade_planner::Trajectory;
use evade_vision::memory::TrackedObstacle;

use crate::LiveError;
use crate::stages::{clear_robot_space, static_objects, world};

/// The separation margin `v·T + C` (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Margin {
    /// `C`, metres.
    pub constant: f64,
    /// The stop's joint deceleration `a` (the `stopj` argument), rad/s².
    pub deceleration: f64,
}

impl Default for Margin {
    fn default() -> Margin {
        Margin {
            constant: 0.0,
            deceleration: 3.0,
        }
    }
}

impl Margin {
    /// `T` for a decision on a frame `frame_age` seconds old, frames every `period` seconds,
    /// the arm moving at `qd`.
    pub fn horizon(&self, frame_age: f64, period: f64, qd: &Joints) -> f64 {
        let fastest = qd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        frame_age.max(0.0) + period + fastest / self.deceleration
    }

    /// `v·T + C` for an obstacle at speed `speed` and horizon `horizon`.
    pub fn distance(&self, speed: f64, horizon: f64) -> f64 {
        speed * horizon + self.constant
    }

    /// Checks the numbers.
    pub fn validate(&self) -> Result<(), LiveError> {
        if !(self.constant.is_finite() && (0.0..0.5).contains(&self.constant)) {
            return Err(LiveError::Config(format!(
                "margin constant C = {} m: expected [0, 0.5)",
                self.constant
            )));
        }
        if !(self.deceleration.is_finite() && self.deceleration > 0.1 && self.deceleration <= 40.0)
        {
            return Err(LiveError::Config(format!(
                "stop deceleration {} rad/s²: expected (0.1, 40]",
                self.deceleration
            )));
        }
        Ok(())
    }
}

/// `object` grown by `by` metres in every direction (a superset of its `by`-neighbourhood).
pub fn grow(object: &mut Object, by: f64) {
    if by <= 0.0 {
        return;
    }
    match &mut object.shape {
        Shape::Cylinder { radius, height } => {
            *radius += by;
            *height += 2.0 * by;
        }
        Shape::Box { size } => *size += glam::DVec3::splat(2.0 * by),
        Shape::Sphere { radius } => *radius += by,
        Shape::Capsule { radius, .. } => *radius += by,
        Shape::Points { radius, .. } => *radius += by,
        Shape::Voxels { voxel_size, .. } => *voxel_size += 2.0 * by,
    }
}

/// The collision world to check and plan against: the cell's static objects and every
/// tracked obstacle grown by its margin for `horizon`, less the space the robot's body held
/// at the frame's joints (`at`) — removed after growing by `C`, before growing by `v·T` —
/// the whole padded by `padding`.
pub fn check_world(
    cell: &Scene,
    obstacles: &[TrackedObstacle],
    body: &RobotBody,
    at: &Joints,
    padding: f64,
    margin: &Margin,
    horizon: f64,
) -> Result<CollisionWorld, LiveError> {
    let mut scene = cell.clone();
    scene.objects = static_objects(cell);
    let spheres = body.spheres_at(at);
    for (k, tracked) in obstacles.iter().enumerate() {
        let name = format!("{}_{}", tracked.obstacle.label.name(), k);
        let Some(mut object) =
            clear_static_space(tracked.obstacle.to_object(&name), &scene.objects)
        else {
            continue;
        };
        // `C` first, then the robot's own space out (with the grown cells: what remains
        // cannot touch the padded arm where the frame saw it), then `v·T`: an obstacle that
        // moves is a conflict even next to the arm.
        grow(&mut object, margin.constant);
        let Some(mut object) = clear_robot_space(object, &spheres, padding) else {
            continue;
        };
        grow(
            &mut object,
            margin.distance(tracked.speed, horizon) - margin.constant,
        );
        scene.objects.push(object);
    }
    world(&scene, padding)
}

/// `object` less the voxel cells whose centres lie inside the static cell's boxes (the table
/// holds no other obstacle; hidden space behind an object may reach into it). `None` when
/// nothing is left.
fn clear_static_space(mut object: Object, statics: &[Object]) -> Option<Object> {
    if let Shape::Voxels { centers, .. } = &mut object.shape {
        let pose = object.pose;
        centers.retain(|c| {
            let p = pose.transform_point(*c);
            !statics.iter().any(|s| match &s.shape {
                Shape::Box { size } => {
                    let local = s.pose.inverse().transform_point(p);
                    local.abs().cmplt(*size * 0.5).all()
                }
                _ => false,
            })
        });
        if centers.is_empty() {
            return None;
        }
    }
    Some(object)
}

/// The part of an executing trajectory still ahead of the arm.
#[derive(Clone, Debug)]
pub struct RestOfPath {
    samples: Vec<Joints>,
    waypoints: Vec<Joints>,
    waypoint_at: Vec<usize>,
    cursor: usize,
}

impl RestOfPath {
    /// The trajectory and the path waypoints it passes through (at rest).
    pub fn new(trajectory: &Trajectory, waypoints: &[Joints]) -> RestOfPath {
        let samples = trajectory.q.clone();
        let waypoint_at = waypoints.iter().map(|w| nearest(&samples, w, 0)).collect();
        RestOfPath {
            samples,
            waypoints: waypoints.to_vec(),
            waypoint_at,
            cursor: 0,
        }
    }

    /// The rest of the path from the arm at `q`: the nearest sample (not behind the last one
    /// found), then the waypoints after it.
    pub fn from(&mut self, q: &Joints) -> Vec<Joints> {
        self.cursor = nearest(&self.samples, q, self.cursor);
        let mut rest = vec![self.samples[self.cursor]];
        rest.extend(
            self.waypoints
                .iter()
                .zip(&self.waypoint_at)
                .filter(|(_, at)| **at > self.cursor)
                .map(|(w, _)| *w),
        );
        if rest.len() == 1 {
            rest.push(self.samples[self.samples.len() - 1]);
        }
        rest
    }

    /// The trajectory's last sample.
    pub fn goal(&self) -> Joints {
        self.samples[self.samples.len() - 1]
    }
}

/// Index of the sample nearest `q` (joint distance), from `from` on.
fn nearest(samples: &[Joints], q: &Joints, from: usize) -> usize {
    samples
        .iter()
        .enumerate()
        .skip(from.min(samples.len().saturating_sub(1)))
        .min_by(|a, b| {
            evade_kinematics::joint_distance(a.1, q)
                .total_cmp(&evade_kinematics::joint_distance(b.1, q))
        })
        .map_or(0, |(i, _)| i)
}

/// The first segment of `rest` that is not certified free in `world`, with why.
pub fn first_conflict(world: &CollisionWorld, rest: &[Joints]) -> Option<(usize, String)> {
    rest.windows(2).enumerate().find_map(|(i, w)| {
        if world.motion_free(&w[0], &w[1]) {
            None
        } else {
            let why = world
                .first_collision_on_motion(&w[0], &w[1])
                .map_or_else(|| "not certified free".to_string(), |(_, c)| c.to_string());
            Some((i, why))
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_horizon_adds_age_period_and_stopping_time() {
        let m = Margin {
            constant: 0.01,
            deceleration: 2.0,
        };
        let t = m.horizon(0.02, 0.033, &[0.0, -1.0, 0.5, 0.0, 0.0, 0.0]);
        assert!((t - (0.02 + 0.033 + 0.5)).abs() < 1e-12);
        assert!((m.distance(1.0, t) - (t + 0.01)).abs() < 1e-12);
        assert!((m.distance(0.0, t) - 0.01).abs() < 1e-12);
        assert!(
            Margin {
                deceleration: 0.0,
                ..m
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn growing_contains_the_neighbourhood() {
        let mut o = Object {
            name: "v".into(),
            shape: Shape::Voxels {
                voxel_size: 0.01,
                centers: vec![glam::DVec3::ZERO],
            },
            pose: evade_kinematics::Pose::IDENTITY,
            label: None,
            color: None,
        };
        grow(&mut o, 0.05);
        match o.shape {
            Shape::Voxels { voxel_size, .. } => assert!((voxel_size - 0.11).abs() < 1e-12),
            _ => unreachable!(),
        }
    }

    #[test]
    fn the_rest_of_the_path_starts_at_the_arm() {
        let q = |x: f64| [x, 0.0, 0.0, 0.0, 0.0, 0.0];
        let traj = Trajectory {
            t: (0..11).map(|i| i as f64 * 0.1).collect(),
            q: (0..11).map(|i| q(i as f64 * 0.1)).collect(),
            qd: vec![[0.0; 6]; 11],
        };
        let mut rest = RestOfPath::new(&traj, &[q(0.0), q(0.5), q(1.0)]);
        assert_eq!(rest.from(&q(0.21)), vec![traj.q[2], q(0.5), q(1.0)]);
        assert_eq!(rest.from(&q(0.71)), vec![traj.q[7], q(1.0)]);
        // Never behind what was found.
        assert_eq!(rest.from(&q(0.0))[0], traj.q[7]);
        assert_eq!(rest.goal(), q(1.0));
    }
}
