//! The whole pipeline behind `evade plan`: goal set → RRT-Connect → simplification, with
//! timings and counts ([`PlanStats`]).
//!
//! Joint wrap: coordinates are unwrapped and bounded by the model's limits (±360° on a UR).
//! A joint goal is replaced by its 2π-equivalent (joint by joint) closest to the start inside
//! the limits, and a pose goal by the closest equivalent of each IK branch, so no joint turns
//! by more than 180° when it need not, and there are no 359° spins. The other equivalents
//! are kept as fallback goals ([`alternative_goals`]): the closest one can be cut off from
//! the start (a UR elbow cannot fold through ±π, so an elbow goal 3.1 rad away across π is
//! unreachable while the same pose 3.2 rad away the other way round is not); RRT-Connect
//! adds them to the goal set when the preferred goals have not been reached after a few
//! iterations.

use std::time::Instant;

use evade_kinematics::{Arm, Joints, Pose, nearest_equivalent};
use serde::Serialize;

use crate::PlanError;
use crate::problem::{PlanStatus, ProblemDefinition, Termination};
use crate::rrt_connect::{RrtConnect, RrtStats};
use crate::simplify::Simplifier;
use crate::trajectory::Path;
use crate::validity::{CheckCounter, JointSpace, ValidityWorld};

/// Where to go.
#[derive(Clone, Debug, PartialEq)]
pub enum Goal {
    /// A joint configuration (any 2π-equivalent of it).
    Joints(Joints),
    /// Any of several joint configurations (a MoveIt request's alternative goals).
    AnyJoints(Vec<Joints>),
    /// A TCP pose in the robot base frame: any of its IK solutions.
    Pose(Pose),
}

/// Planner, simplifier and stopping rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerConfig {
    /// RRT-Connect parameters (its seed also seeds the simplifier).
    pub rrt: RrtConnect,
    /// Simplifier parameters; `None` returns the raw RRT-Connect path.
    pub simplifier: Option<Simplifier>,
    /// When to give up.
    pub termination: Termination,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            rrt: RrtConnect::default(),
            simplifier: Some(Simplifier::default()),
            termination: Termination::default(),
        }
    }
}

impl PlannerConfig {
    /// The default configuration with `seed` for the planner and the simplifier.
    pub fn seeded(seed: u64) -> PlannerConfig {
        let mut c = PlannerConfig::default();
        c.rrt.seed = seed;
        c
    }
}

/// What planning cost and produced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PlanStats {
    /// Goal set, validity checks and RRT-Connect, microseconds.
    pub plan_us: f64,
    /// Simplification, microseconds.
    pub simplify_us: f64,
    /// State plus motion checks asked of the world (planning and simplification).
    pub collision_checks: u64,
    /// Length of the final path, radians (joint-space Euclidean).
    pub path_length_rad: f64,
    /// Length of the raw RRT-Connect path, radians.
    pub raw_length_rad: f64,
    /// RRT-Connect samples drawn (0 when the direct segment solved it).
    pub iterations: u64,
    /// Tree nodes when the search stopped.
    pub tree_nodes: usize,
    /// Whether the straight start–goal segment was valid.
    pub direct: bool,
    /// Number of goal configurations in the goal set.
    pub goal_count: usize,
}

/// A planned path.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// RRT-Connect's path.
    pub raw: Path,
    /// The simplified path (equal to `raw` without a simplifier).
    pub path: Path,
    /// Timings and counts.
    pub stats: PlanStats,
}

/// The goal set of `goal` seen from `start`, unwrapped closest to `start` inside `space`.
///
/// Pose goals need `arm` (a UR kinematic model).
pub fn goal_set(
    goal: &Goal,
    start: &Joints,
    space: &JointSpace,
    arm: Option<&Arm>,
) -> Result<Vec<Joints>, PlanError> {
    let limits: [[f64; 2]; 6] = std::array::from_fn(|i| [space.lower[i], space.upper[i]]);
    match goal {
        Goal::Joints(q) => {
            if q.iter().any(|v| !v.is_finite()) {
                return Err(PlanError::InvalidParameter(format!(
                    "goal joints {q:?} are not finite"
                )));
            }
            match nearest_equivalent(q, start, &limits) {
                Some(g) => Ok(vec![g]),
                None => Err(PlanError::InvalidGoal {
                    reason: format!("outside the joint limits: {q:?}"),
                    obstruction: None,
                }),
            }
        }
        Goal::AnyJoints(qs) => {
            let mut goals = Vec::with_capacity(qs.len());
            for q in qs {
                goals.extend(goal_set(&Goal::Joints(*q), start, space, arm)?);
            }
            if goals.is_empty() {
                return Err(PlanError::InvalidParameter("empty goal set".to_string()));
            }
            Ok(goals)
        }
        Goal::Pose(pose) => {
            let Some(arm) = arm else {
                return Err(PlanError::InvalidParameter(
                    "a TCP-pose goal needs a UR kinematic model (use a joint goal with this robot)"
                        .to_string(),
                ));
            };
            let mut goals: Vec<Joints> = Vec::new();
            for s in arm.ik(pose, start).iter() {
                if let Some(g) = nearest_equivalent(&s.joints, start, &limits)
                    && !goals
                        .iter()
                        .any(|h| crate::validity::distance_squared(h, &g) < 1e-16)
                {
                    goals.push(g);
                }
            }
            if goals.is_empty() {
                return Err(PlanError::GoalUnreachable);
            }
            Ok(goals)
        }
    }
}

/// Most fallback goals [`alternative_goals`] returns.
const MAX_ALTERNATIVE_GOALS: usize = 63;

/// The other 2π-equivalents inside `space` of the goals in `goals` (as [`goal_set`] returns
/// them), closest to `start` first and at most 63: the fallback goals of
/// [`ProblemDefinition::alternative_goals`].
pub fn alternative_goals(goals: &[Joints], start: &Joints, space: &JointSpace) -> Vec<Joints> {
    let limits: [[f64; 2]; 6] = std::array::from_fn(|i| [space.lower[i], space.upper[i]]);
    let mut equivalents = Vec::new();
    let mut out: Vec<Joints> = Vec::new();
    for g in goals {
        equivalents.clear();
        evade_kinematics::equivalents_in_limits(g, &limits, &mut equivalents);
        for e in &equivalents {
            // Same point up to the rounding of the 2π shifts.
            let known = |h: &Joints| crate::validity::distance_squared(h, e) < 1e-16;
            if !goals.iter().any(known) && !out.iter().any(known) {
                out.push(*e);
            }
        }
    }
    out.sort_by(|a, b| {
        crate::validity::distance_squared(a, start)
            .total_cmp(&crate::validity::distance_squared(b, start))
    });
    out.truncate(MAX_ALTERNATIVE_GOALS);
    out
}

/// Plans from `start` to `goal` in `world` and simplifies the result.
pub fn plan<W: ValidityWorld + ?Sized>(
    world: &W,
    space: &JointSpace,
    arm: Option<&Arm>,
    start: &Joints,
    goal: &Goal,
    config: &PlannerConfig,
) -> Result<Plan, PlanError> {
    let t0 = Instant::now();
    if start.iter().any(|v| !v.is_finite()) {
        return Err(PlanError::InvalidParameter(format!(
            "start joints {start:?} are not finite"
        )));
    }
    let goals = goal_set(goal, start, space, arm)?;
    let goal_count = goals.len();
    let alternatives = alternative_goals(&goals, start, space);
    let problem = ProblemDefinition {
        start: *start,
        goals,
        alternative_goals: alternatives,
    };
    let counter = CheckCounter::default();
    let mut rrt_stats = RrtStats::default();
    let status = config.rrt.solve(
        world,
        space,
        &problem,
        config.termination,
        &counter,
        &mut rrt_stats,
    );
    let plan_us = t0.elapsed().as_secs_f64() * 1e6;
    let raw = match status {
        PlanStatus::Exact(p) => p,
        PlanStatus::InvalidStart {
            reason,
            obstruction,
        } => {
            return Err(PlanError::InvalidStart {
                reason,
                obstruction: obstruction.map(Box::new),
            });
        }
        PlanStatus::InvalidGoal {
            reason,
            obstruction,
        } => {
            let obstruction = obstruction.map(Box::new);
            return Err(match goal {
                Goal::Joints(_) => PlanError::InvalidGoal {
                    reason,
                    obstruction,
                },
                Goal::Pose(_) | Goal::AnyJoints(_) => PlanError::InvalidGoal {
                    reason: format!(
                        "{reason} (every one of the {goal_count} goal configurations is invalid; first shown)"
                    ),
                    obstruction,
                },
            });
        }
        PlanStatus::Timeout => {
            return Err(PlanError::NoPathInTime {
                seconds: config
                    .termination
                    .time_limit
                    .map_or(0.0, |d| d.as_secs_f64()),
                diagnosis: rrt_stats.diagnosis,
            });
        }
        PlanStatus::IterationLimit => {
            return Err(PlanError::NoPathInIterations {
                iterations: config.termination.max_iterations,
                diagnosis: rrt_stats.diagnosis,
            });
        }
    };
    let t1 = Instant::now();
    let path = match &config.simplifier {
        Some(s) => {
            let mut s = *s;
            s.seed ^= config.rrt.seed;
            s.simplify(world, &raw, &counter)
        }
        None => raw.clone(),
    };
    let simplify_us = t1.elapsed().as_secs_f64() * 1e6;
    let stats = PlanStats {
        plan_us,
        simplify_us,
        collision_checks: counter.total(),
        path_length_rad: path.length(),
        raw_length_rad: raw.length(),
        iterations: rrt_stats.iterations,
        tree_nodes: rrt_stats.tree_nodes,
        direct: rrt_stats.direct,
        goal_count,
    };
    Ok(Plan { raw, path, stats })
}

/// Checks every segment of `path` with the world's certified motion check (and its first
/// waypoint with the state check); returns the index of the first bad segment's start (or
/// of waypoint 0) and a reason.
pub fn validate_path<W: ValidityWorld + ?Sized>(
    world: &W,
    space: &JointSpace,
    path: &Path,
) -> Result<(), (usize, String)> {
    for (i, q) in path.waypoints.iter().enumerate() {
        if let Some((j, v, [lo, hi])) = space.violation(q) {
            return Err((
                i,
                format!(
                    "waypoint {i}: joint {} = {v:.4} rad outside its limits [{lo:.4}, {hi:.4}]",
                    j + 1
                ),
            ));
        }
    }
    let Some(first) = path.waypoints.first() else {
        return Ok(());
    };
    if let Some(r) = world.invalid_reason(first) {
        return Err((0, format!("waypoint 0 in collision: {r}")));
    }
    for (i, s) in path.waypoints.windows(2).enumerate() {
        if !world.check_motion(&s[0], &s[1]) {
            return Err((i, format!("segment {i} → {} is not collision-free", i + 1)));
        }
    }
    Ok(())
}
