//! What a planner is asked ([`ProblemDefinition`]: one start, a goal set), when it must stop
//! ([`Termination`]) and what it answers ([`PlanStatus`]).

use std::time::{Duration, Instant};

use evade_kinematics::Joints;

use crate::diagnosis::Obstruction;
use crate::trajectory::Path;

/// One start state and a set of goal states, all in unwrapped joint coordinates. Reaching any
/// goal solves the problem (a TCP-pose goal becomes the set of its IK solutions).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProblemDefinition {
    /// Start configuration.
    pub start: Joints,
    /// Goal configurations (at least one), preferred: for a joint or pose goal, the
    /// 2π-equivalent closest to the start of each.
    pub goals: Vec<Joints>,
    /// Fallback goals, closest to the start first: the other 2π-equivalents of `goals` inside
    /// the limits. A closest equivalent can lie across a barrier the arm cannot pass (a UR
    /// elbow cannot fold through ±π: the forearm would pass through the upper arm), so
    /// RRT-Connect adds these to the goal set after
    /// [`crate::RrtConnect::ALTERNATIVE_GOAL_DELAY`] iterations without a path.
    pub alternative_goals: Vec<Joints>,
}

/// When a planner must give up: a wall-clock limit, an iteration limit, or both (whichever
/// comes first).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Termination {
    /// Wall-clock budget from the call to `solve`; `None` for no time limit.
    pub time_limit: Option<Duration>,
    /// Maximum number of planner iterations (RRT-Connect: samples drawn).
    pub max_iterations: u64,
}

impl Termination {
    /// Stop after `seconds` of wall-clock time (and at most `max_iterations` iterations).
    pub fn seconds(seconds: f64, max_iterations: u64) -> Termination {
        Termination {
            time_limit: Some(Duration::from_secs_f64(seconds.max(0.0))),
            max_iterations,
        }
    }

    /// Stop after `max_iterations` iterations, with no clock: fully deterministic.
    pub fn iterations(max_iterations: u64) -> Termination {
        Termination {
            time_limit: None,
            max_iterations,
        }
    }

    /// The deadline of a `solve` that starts at `start`.
    pub(crate) fn deadline(&self, start: Instant) -> Option<Instant> {
        self.time_limit.map(|d| start + d)
    }
}

impl Default for Termination {
    /// 2 s and one million iterations.
    fn default() -> Self {
        Termination::seconds(2.0, 1_000_000)
    }
}

/// The outcome of `solve`, as OMPL's `PlannerStatus`, with the path when there is one.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanStatus {
    /// The start state is outside the joint limits or in collision.
    InvalidStart {
        /// Why, e.g. "link wrist_2_link with object `red_cylinder`, penetration 3.0 mm".
        reason: String,
        /// The deepest contact, when the world can name it.
        obstruction: Option<Obstruction>,
    },
    /// No goal state is valid.
    InvalidGoal {
        /// Why (of the first goal).
        reason: String,
        /// The first goal's deepest contact, when the world can name it.
        obstruction: Option<Obstruction>,
    },
    /// The time limit passed before a path was found.
    Timeout,
    /// The iteration limit was reached before a path was found.
    IterationLimit,
    /// A path from the start to one of the goals, every segment certified collision-free.
    Exact(Path),
}

impl PlanStatus {
    /// The path, if solved.
    pub fn path(&self) -> Option<&Path> {
        match self {
            PlanStatus::Exact(p) => Some(p),
            _ => None,
        }
    }
}
