//! One frame into the world model, and the worlds a plan is made in: the frame thread's steps,
//! shared with what must reproduce them exactly (scene 4's placement check, [`crate::replay`]).
//!
//! [`Fusion::fuse`] is label-free perception ([`stages::perceive_labelled`] without labels) of
//! a frame at the joints it was taken at, then [`WorldModel::update`] with the robot's
//! spheres at those joints. [`plan_worlds`] is the executor's view of a snapshot: the
//! watcher's check world ([`check_world`]) with every obstacle a plan clearance further
//! (`clear`), and without it (`tight`, for when the arm or its goal stands closer than the
//! clearance to something). [`plan_in`] is the executor's plan attempt in them.

use evade_camera::Frame;
use evade_geometry::{CollisionWorld, Object, RobotBody, Scene};
use evade_kinematics::{Arm, Joints};
use evade_planner::{Goal, Trajectory};
use evade_ur::execute::ValidatedTrajectory;
use evade_vision::PerceptionConfig;
use evade_vision::memory::{TrackedObstacle, WorldConfig, WorldModel, WorldUpdate};

use crate::LiveError;
use crate::stages::{self, MotionConfig, Perceived};
use crate::watch::{Margin, check_world};

/// The world model and what perceiving into it needs.
#[derive(Clone, Debug)]
pub struct Fusion {
    static_cell: Vec<Object>,
    /// The world model.
    pub model: WorldModel,
}

impl Fusion {
    /// An empty world model of `cell` (its static structure is not an obstacle).
    pub fn new(cell: &Scene, world: WorldConfig) -> Fusion {
        Fusion {
            static_cell: stages::static_objects(cell),
            model: WorldModel::new(world),
        }
    }

    /// Perceives `frame` (label-free) at `joints` and fuses it, taken at `stamp` (s).
    pub fn fuse(
        &mut self,
        frame: &Frame,
        stamp: f64,
        joints: &Joints,
        body: &RobotBody,
        perception: &PerceptionConfig,
    ) -> Result<(Perceived, WorldUpdate), LiveError> {
        let perceived =
            stages::perceive_labelled(frame, joints, body, &self.static_cell, None, perception)?;
        let spheres = evade_vision::robot_spheres(body, joints);
        let update = self
            .model
            .update(frame, stamp, &perceived.obstacles, &spheres);
        Ok((perceived, update))
    }
}

/// The worlds of one snapshot to plan in (see the module doc).
pub struct PlanWorlds {
    /// With the plan clearance.
    pub clear: CollisionWorld,
    /// Without it.
    pub tight: CollisionWorld,
}

/// The worlds to plan in for `tracked` seen with the arm at `at`: the check world with the
/// margin `margin` for `horizon` s, with `clearance` more (`clear`) and without (`tight`).
#[allow(clippy::too_many_arguments)]
pub fn plan_worlds(
    cell: &Scene,
    tracked: &[TrackedObstacle],
    body: &RobotBody,
    at: &Joints,
    padding: f64,
    margin: &Margin,
    clearance: f64,
    horizon: f64,
) -> Result<PlanWorlds, LiveError> {
    let build = |m: &Margin| check_world(cell, tracked, body, at, padding, m, horizon);
    Ok(PlanWorlds {
        clear: build(&Margin {
            constant: margin.constant + clearance,
            ..*margin
        })?,
        tight: build(margin)?,
    })
}

/// A planned and validated motion: trajectory, the waypoints it stops at, planning time (µs),
/// and the validated trajectory to send.
pub type Planned = (Trajectory, Vec<Joints>, f64, ValidatedTrajectory);

/// The executor's plan attempt from `q` to `target`: in the clear world, else in the tight
/// one; each refuses a start within an obstacle's margin, and validates what it plans.
pub fn plan_in(
    worlds: &PlanWorlds,
    arm: &Arm,
    q: &Joints,
    target: &Goal,
    motion: &MotionConfig,
) -> Result<Planned, LiveError> {
    let attempt_in = |w: &CollisionWorld| {
        if !w.is_free(q) {
            return Err(LiveError::Plan(
                "the arm's own configuration is within an obstacle's margin".into(),
            ));
        }
        stages::plan_motion(w, arm, q, target, motion).and_then(|p| {
            let v = stages::validate(p.trajectory.clone(), arm, w)?;
            Ok((p.trajectory, p.plan.path.waypoints, p.plan.stats.plan_us, v))
        })
    };
    attempt_in(&worlds.clear).or_else(|_| attempt_in(&worlds.tight))
}
