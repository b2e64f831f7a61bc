//! # evade-planner
//!
//! Collision-free motion planning for a 6-axis arm in joint space: the seed thesis' §4.3
//! (MATLAB `manipulatorRRT` + `interpolate` + the 10° joint-wrap fix) done as a fast planner
//! whose paths can be trusted.
//!
//! - [`StateValidityChecker`] / [`MotionValidator`] (OMPL's vocabulary): what the planner
//!   asks of the world. `evade_geometry::CollisionWorld` implements both (see `world`); the
//!   motion check is *certified* — every configuration on a segment is collision-free, not
//!   only sampled ones.
//! - [`RrtConnect`] (Kuffner & LaValle, 2000): bidirectional RRT with a seeded sampler
//!   (same seed, same path), range, time and iteration limits; `solve(termination)` returns a
//!   [`PlanStatus`] (`InvalidStart`, `InvalidGoal`, `Timeout`, `IterationLimit`, `Exact`).
//!   Every tree edge is certified as it is added.
//! - Failure reasons: a start or goal in collision names the link, the obstacle and the
//!   penetration depth ([`Obstruction`]); a search that runs out of time or iterations says
//!   how close its trees came, what blocks the straight segment between their closest nodes
//!   and the narrowest clearance it reached ([`SearchDiagnosis`]), in [`PlanError`]'s
//!   message and as data.
//! - [`Simplifier`]: greedy and random shortcutting and corner tightening, each change
//!   re-validated with the world's motion check.
//! - **Screening** ([`PlannerConfig::screen`], on by default): [`plan`] searches and
//!   simplifies against the world's sampled screen ([`MotionValidator::screen_motion`]; for a
//!   collision world eight configurations at a time in vector lanes, every 0.05 rad), then
//!   certifies the simplified path segment by segment with the certified check. A segment the
//!   certificate refuses (the screen stepped over a sliver) is replaced by a certified search
//!   between its ends; if that fails, the problem is planned again certified. The path
//!   returned is certified either way; [`PlanStats`] says what it cost (`certify_us`,
//!   `screen_repairs`, `screen_fallback`). [`PlannerConfig::race`] races two seeds on two
//!   cores once a search needs more than 64 iterations.
//! - [`TimeParameterization`]: joint velocity/acceleration limits → a [`Trajectory`] sampled
//!   at a fixed rate (500 Hz by default) that follows the path exactly.
//! - [`plan`]: the pipeline (goal set from a joint vector or a TCP pose, joint unwrapping,
//!   planning, simplification, statistics); [`problems`]: the seeded benchmark problem sets
//!   behind `evade bench plan`, with [`tight`]'s tight-cell UR3 set (obstacles 1–3 cm from
//!   the housings); [`moveit`]: MoveIt `MotionPlanRequest` YAML.
//!
//! ```
//! use evade_planner::{JointSpace, MotionValidator, PlannerConfig, StateValidityChecker, Goal, plan};
//! // An empty world: everything is valid.
//! struct Free;
//! impl StateValidityChecker for Free {
//!     fn is_valid(&self, _: &[f64; 6]) -> bool { true }
//!     fn invalid_reason(&self, _: &[f64; 6]) -> Option<String> { None }
//! }
//! impl MotionValidator for Free {
//!     fn check_motion(&self, _: &[f64; 6], _: &[f64; 6]) -> bool { true }
//! }
//! let space = JointSpace::from_limits(&[[-6.28, 6.28]; 6]);
//! let start = [3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
//! // −3.0 rad is reached through +π, not by turning the base back 6 rad.
//! let goal = Goal::Joints([-3.0, 0.5, 0.0, 0.0, 0.0, 0.0]);
//! let result = plan(&Free, &space, None, &start, &goal, &PlannerConfig::seeded(7)).unwrap();
//! let end = result.path.waypoints.last().unwrap();
//! assert!((end[0] - (-3.0 + std::f64::consts::TAU)).abs() < 1e-12);
//! ```
//!
//! What it is not: no scene files, no collision geometry (that is `evade-geometry`), no robot
//! I/O (`evade-ur` consumes [`Path`] and [`Trajectory`]), no optimal planning (RRT-Connect is
//! feasibility-first; the simplifier makes paths short, not optimal).
//!
//! Key design decision: the planner is hand-written rather than bound to OMPL (C++, no Rust
//! crate) because its hot loop — nearest neighbour over the tree's nodes by coordinate
//! (eight at a time in vector lanes), one screened (or, without screening, certified)
//! segment check per tree edge (a search still unsolved after 100 samples — a narrow
//! passage, where most edges end in dead branches — switches to short lazy edges checked at
//! a few states and checked in full on candidate paths), no allocation per iteration — *is*
//! the product: the planner's own overhead is a few microseconds per problem, so the time
//! goes to collision checks, which a generic framework's virtual calls and allocations would
//! add to. Screening first and certifying once is where the time goes down: a certified
//! segment check costs one clearance evaluation per interval it proves free (many next to
//! the obstacles a grasp pose touches), and the search and the simplifier ask about hundreds
//! of segments they then throw away; the returned path has a handful. Time parameterisation stops at
//! waypoints (rest-to-rest synchronised trapezoids per segment) rather than blending,
//! because a blend would leave the certified segments.
//!
//! Joint wrap: a goal's closest 2π-equivalent can be unreachable (a UR elbow cannot fold
//! through ±π); the other equivalents are fallback goals (see [`alternative_goals`]).

#![deny(missing_docs)]

mod diagnosis;
pub mod moveit;
mod planning;
mod problem;
pub mod problems;
mod rrt_connect;
mod simplify;
pub mod tight;
mod time_param;
mod trajectory;
mod validity;
mod world;

pub use diagnosis::{Obstruction, SearchDiagnosis};
pub use planning::{
    Goal, Plan, PlanStats, PlannerConfig, alternative_goals, goal_set, plan, validate_path,
};
pub use problem::{PlanStatus, ProblemDefinition, Termination};
pub use rrt_connect::{RrtConnect, RrtStats};
pub use simplify::Simplifier;
pub use time_param::TimeParameterization;
pub use trajectory::{Path, Trajectory};
pub use validity::{
    CheckCounter, JointSpace, MotionValidator, StateValidityChecker, ValidityWorld, distance,
    interpolate,
};

/// Errors of planning and of reading planning requests.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The start state is outside the limits or in collision.
    #[error("start {reason}")]
    InvalidStart {
        /// E.g. "in collision: link wrist_2_link with object `red_cylinder`, penetration
        /// 3.0 mm".
        reason: String,
        /// The deepest contact (link, object, penetration, configuration), when known.
        obstruction: Option<Box<Obstruction>>,
    },
    /// No goal state is valid.
    #[error("goal {reason}")]
    InvalidGoal {
        /// E.g. "in collision: link tool0 with object `table`, penetration 1.2 mm".
        reason: String,
        /// The first goal's deepest contact, when known.
        obstruction: Option<Box<Obstruction>>,
    },
    /// A TCP-pose goal without any IK solution inside the joint limits.
    #[error("goal pose unreachable")]
    GoalUnreachable,
    /// The time limit passed.
    #[error("no path within {seconds} s{}", diagnosis::suffix(.diagnosis))]
    NoPathInTime {
        /// The limit.
        seconds: f64,
        /// How close the search came, and where it was narrowest.
        diagnosis: Option<Box<SearchDiagnosis>>,
    },
    /// The iteration limit was reached.
    #[error("no path within {iterations} iterations{}", diagnosis::suffix(.diagnosis))]
    NoPathInIterations {
        /// The limit.
        iterations: u64,
        /// How close the search came, and where it was narrowest.
        diagnosis: Option<Box<SearchDiagnosis>>,
    },
    /// A parameter or input value that cannot be used.
    #[error("invalid planning input: {0}")]
    InvalidParameter(String),
    /// A MoveIt request that cannot be read or used.
    #[error("MoveIt request {source_name}: {message}")]
    MoveitRequest {
        /// File name (or `<bytes>`).
        source_name: String,
        /// What is wrong.
        message: String,
    },
    /// The collision world could not be built from the scene.
    #[error(transparent)]
    Geometry(#[from] evade_geometry::GeometryError),
}
