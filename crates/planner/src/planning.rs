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
use crate::validity::{CheckCounter, JointSpace, Screened, ValidityWorld};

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
    /// Screening: search and simplify against the world's sampled screen at this resolution
    /// (radians, joint-space Euclidean; [`MotionValidator::screen_motion`]), then certify
    /// the simplified path segment by segment with the certified check. A segment the
    /// certificate refuses (the screen stepped over a sliver of an obstacle) is re-planned
    /// between its ends with certified checks only; if that fails too, the whole problem is
    /// planned again certified. The returned [`Plan::path`] is certified either way. `None`,
    /// or a world without a screen: every check is certified as it is made. The default,
    /// [`PlannerConfig::SCREEN_RESOLUTION`].
    ///
    /// [`MotionValidator::screen_motion`]: crate::MotionValidator::screen_motion
    pub screen: Option<f64>,
    /// Race two searches on two cores: a search that has not found a path after 64
    /// iterations is given up for two fresh ones with other seeds, one on a second thread,
    /// and the first path found wins (the answer then depends on timing, not only on the
    /// seed). Off by default: the live loop's other threads need the second core.
    pub race: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            rrt: RrtConnect::default(),
            simplifier: Some(Simplifier::default()),
            termination: Termination::default(),
            screen: Some(PlannerConfig::SCREEN_RESOLUTION),
            race: false,
        }
    }
}

impl PlannerConfig {
    /// The default screening resolution, radians: on the MotionBenchMaker UR5 set the
    /// fastest of 0.02, 0.03 and 0.05 (a coarser screen lets more slivers through, and
    /// 15 % of the paths then need a certified repair of a segment, but it screens 2.4× fewer
    /// configurations than 0.02).
    pub const SCREEN_RESOLUTION: f64 = 0.05;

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
    /// Certifying a screened path (and repairing the segments the certificate refused),
    /// microseconds; 0 without screening ([`PlannerConfig::screen`]).
    pub certify_us: f64,
    /// Segments of the screened path the certificate refused and a certified search
    /// replaced.
    pub screen_repairs: u32,
    /// Whether the screened path could not be certified or repaired and the problem was
    /// planned again with certified checks only (`plan_us` and `simplify_us` are then the
    /// second planning's, and `certify_us` the whole screened attempt's).
    pub screen_fallback: bool,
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
    /// RRT-Connect's path. With screening ([`PlannerConfig::screen`]) its segments were
    /// screened, not certified: execute [`Plan::path`].
    pub raw: Path,
    /// The simplified path (equal to `raw` without a simplifier), every segment certified.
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
    let alternatives = alternative_goals(&goals, start, space);
    let problem = ProblemDefinition {
        start: *start,
        goals,
        alternative_goals: alternatives,
    };
    let counter = CheckCounter::default();
    let screen = config
        .screen
        .filter(|r| *r > 0.0 && r.is_finite())
        .filter(|&r| world.screen_motion(start, start, r).is_some());
    let Some(resolution) = screen else {
        return search(
            world,
            space,
            &problem,
            goal,
            config,
            config.termination,
            &counter,
            t0,
        );
    };
    let screened = Screened { world, resolution };
    let mut found = search(
        &screened,
        space,
        &problem,
        goal,
        config,
        config.termination,
        &counter,
        t0,
    )?;
    let t2 = Instant::now();
    let left = |t: Termination| Termination {
        time_limit: t.time_limit.map(|d| d.saturating_sub(t0.elapsed())),
        ..t
    };
    if let Some((path, repairs)) = certify(
        world,
        space,
        &found.path,
        config,
        left(config.termination),
        &counter,
    ) {
        found.stats.certify_us = t2.elapsed().as_secs_f64() * 1e6;
        found.stats.screen_repairs = repairs;
        found.stats.path_length_rad = path.length();
        found.stats.collision_checks = counter.total();
        found.path = path;
        return Ok(found);
    }
    tracing::debug!("screened path not certified: planning again with certified checks");
    // The whole screened attempt (goal set, search, simplification, certification).
    let certify_us = t0.elapsed().as_secs_f64() * 1e6;
    let mut again = search(
        world,
        space,
        &problem,
        goal,
        config,
        left(config.termination),
        &counter,
        Instant::now(),
    )?;
    again.stats.certify_us = certify_us;
    again.stats.screen_fallback = true;
    again.stats.collision_checks = counter.total();
    Ok(again)
}

/// Certifies a screened path segment by segment; a refused segment is replaced by a
/// certified search (and certified simplification) between its ends, which are valid states.
/// The certified path and the number of segments replaced, or `None` when a replacement
/// search fails.
fn certify<W: ValidityWorld + ?Sized>(
    world: &W,
    space: &JointSpace,
    path: &Path,
    config: &PlannerConfig,
    termination: Termination,
    counter: &CheckCounter,
) -> Option<(Path, u32)> {
    let wp = &path.waypoints;
    let mut out: Vec<Joints> = Vec::with_capacity(wp.len());
    out.extend(wp.first());
    let mut repairs = 0;
    for seg in wp.windows(2) {
        if counter.check_motion(world, &seg[0], &seg[1]) {
            out.push(seg[1]);
            continue;
        }
        repairs += 1;
        let sub = ProblemDefinition {
            start: seg[0],
            goals: vec![seg[1]],
            alternative_goals: Vec::new(),
        };
        let mut stats = RrtStats::default();
        let PlanStatus::Exact(piece) =
            config
                .rrt
                .solve(world, space, &sub, termination, counter, &mut stats)
        else {
            return None;
        };
        let piece = match &config.simplifier {
            Some(s) => {
                let mut s = *s;
                s.seed ^= config.rrt.seed ^ u64::from(repairs);
                s.simplify(world, &piece, counter)
            }
            None => piece,
        };
        out.extend_from_slice(piece.waypoints.get(1..).unwrap_or_default());
    }
    Some((Path { waypoints: out }, repairs))
}

/// Iterations one search gets before [`PlannerConfig::race`] starts a second.
const RACE_AFTER: u64 = 64;

/// RRT-Connect on two cores: the configured search alone for [`RACE_AFTER`] iterations (most
/// problems end there, with no thread started); then two fresh searches with other seeds, one
/// on a second thread, and the first to find a path stops the other.
fn race<W: ValidityWorld + ?Sized>(
    world: &W,
    space: &JointSpace,
    problem: &ProblemDefinition,
    config: &PlannerConfig,
    termination: Termination,
    counter: &CheckCounter,
    stats: &mut RrtStats,
) -> PlanStatus {
    use std::sync::atomic::{AtomicBool, Ordering};
    let t0 = Instant::now();
    let first = Termination {
        max_iterations: termination.max_iterations.min(RACE_AFTER),
        ..termination
    };
    let status = config
        .rrt
        .solve(world, space, problem, first, counter, stats);
    if !matches!(status, PlanStatus::IterationLimit) || termination.max_iterations <= RACE_AFTER {
        return status;
    }
    let left = Termination {
        time_limit: termination
            .time_limit
            .map(|d| d.saturating_sub(t0.elapsed())),
        ..termination
    };
    let cancel = AtomicBool::new(false);
    let seeded = |k: u64| RrtConnect {
        seed: config.rrt.seed ^ (0x9e37_79b9_7f4a_7c15u64.wrapping_mul(k)),
        ..config.rrt
    };
    let run = |rrt: RrtConnect, counter: &CheckCounter, stats: &mut RrtStats| {
        let s = rrt.solve_until(world, space, problem, left, counter, stats, Some(&cancel));
        if matches!(s, PlanStatus::Exact(_)) {
            cancel.store(true, Ordering::Relaxed);
        }
        s
    };
    let (mine, theirs) = std::thread::scope(|scope| {
        let helper = scope.spawn(|| {
            let counter = CheckCounter::default();
            let mut stats = RrtStats::default();
            let s = run(seeded(2), &counter, &mut stats);
            (s, stats)
        });
        let mut my_stats = RrtStats::default();
        let mine = run(seeded(1), counter, &mut my_stats);
        (
            (mine, my_stats),
            helper
                .join()
                .unwrap_or((PlanStatus::Timeout, RrtStats::default())),
        )
    });
    // The winner's path; otherwise this thread's answer (a timeout or the iteration limit).
    let (status, s) =
        if matches!(theirs.0, PlanStatus::Exact(_)) && !matches!(mine.0, PlanStatus::Exact(_)) {
            theirs
        } else {
            mine
        };
    *stats = RrtStats {
        iterations: RACE_AFTER + s.iterations,
        ..s
    };
    status
}

/// RRT-Connect and simplification of `problem` in `world`, timed from `t0`.
#[allow(clippy::too_many_arguments)]
fn search<W: ValidityWorld + ?Sized>(
    world: &W,
    space: &JointSpace,
    problem: &ProblemDefinition,
    goal: &Goal,
    config: &PlannerConfig,
    termination: Termination,
    counter: &CheckCounter,
    t0: Instant,
) -> Result<Plan, PlanError> {
    let goal_count = problem.goals.len();
    let mut rrt_stats = RrtStats::default();
    let status = if config.race {
        race(
            world,
            space,
            problem,
            config,
            termination,
            counter,
            &mut rrt_stats,
        )
    } else {
        config
            .rrt
            .solve(world, space, problem, termination, counter, &mut rrt_stats)
    };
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
                seconds: termination.time_limit.map_or(0.0, |d| d.as_secs_f64()),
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
            s.simplify(world, &raw, counter)
        }
        None => raw.clone(),
    };
    let simplify_us = t1.elapsed().as_secs_f64() * 1e6;
    let stats = PlanStats {
        plan_us,
        simplify_us,
        certify_us: 0.0,
        screen_repairs: 0,
        screen_fallback: false,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::validity::fixtures::BoxWorld;
    use crate::validity::{MotionValidator, StateValidityChecker};

    /// A box world whose screen samples states (as a collision world's does) and so steps
    /// over slivers thinner than its resolution, while its certified check does not.
    struct Sliver(BoxWorld);

    impl StateValidityChecker for Sliver {
        fn is_valid(&self, q: &Joints) -> bool {
            self.0.is_valid(q)
        }
        fn invalid_reason(&self, q: &Joints) -> Option<String> {
            self.0.invalid_reason(q)
        }
    }

    impl MotionValidator for Sliver {
        fn check_motion(&self, a: &Joints, b: &Joints) -> bool {
            self.0.check_motion(a, b)
        }
        fn screen_motion(&self, a: &Joints, b: &Joints, resolution: f64) -> Option<bool> {
            let n = ((crate::distance(a, b) / resolution).ceil() as usize).max(1);
            Some((1..=n).all(|k| {
                self.0
                    .is_valid(&crate::interpolate(a, b, k as f64 / n as f64))
            }))
        }
    }

    /// A wall 2 mrad thick across joint 1 between start and goal, with a way round it in
    /// joint 2: the screen (at 0.05 rad) sees through it, the certificate does not.
    fn sliver() -> Sliver {
        Sliver(BoxWorld {
            boxes: vec![(
                [0.5115, -1.0, -7.0, -7.0, -7.0, -7.0],
                [0.5135, 1.0, 7.0, 7.0, 7.0, 7.0],
            )],
        })
    }

    fn space() -> JointSpace {
        JointSpace::from_limits(&[[-3.0, 3.0]; 6])
    }

    /// A screened plan whose path the certificate refuses is repaired (or planned again) with
    /// certified checks: what comes back is certified, and says so in its statistics.
    #[test]
    fn a_path_the_screen_let_through_is_certified_or_replaced() {
        let world = sliver();
        let start = [0.0; 6];
        let goal = Goal::Joints([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        // The straight segment: screened free, certified not.
        assert_eq!(
            world.screen_motion(&start, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.05),
            Some(true)
        );
        assert!(!world.check_motion(&start, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        for seed in 0..8 {
            let mut config = PlannerConfig::seeded(seed);
            config.termination = Termination::iterations(20_000);
            config.screen = Some(0.05);
            let plan = plan(&world, &space(), None, &start, &goal, &config).expect("solved");
            assert!(
                validate_path(&world, &space(), &plan.path).is_ok(),
                "seed {seed}"
            );
            assert!(
                plan.stats.screen_repairs > 0 || plan.stats.screen_fallback,
                "seed {seed}: {:?}",
                plan.stats
            );
            // Without screening the same problem needs no repair.
            config.screen = None;
            let certified = super::plan(&world, &space(), None, &start, &goal, &config)
                .expect("solved certified");
            assert_eq!(certified.stats.screen_repairs, 0);
            assert!(validate_path(&world, &space(), &certified.path).is_ok());
        }
    }

    /// Racing two searches returns a certified path, and a problem the first 64 iterations
    /// solve starts no second search (its answer is the single search's).
    #[test]
    fn racing_searches_return_certified_paths() {
        let world = crate::validity::fixtures::wall_world();
        let start = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let goal = Goal::Joints([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let mut solved_in_race = 0;
        for seed in 0..12 {
            let mut config = PlannerConfig::seeded(seed);
            config.termination = Termination::seconds(10.0, 200_000);
            config.race = true;
            let raced = plan(&world, &space(), None, &start, &goal, &config).expect("solved");
            assert!(
                validate_path(&world, &space(), &raced.path).is_ok(),
                "seed {seed}"
            );
            config.race = false;
            let single = plan(&world, &space(), None, &start, &goal, &config).expect("solved");
            if single.stats.iterations <= RACE_AFTER {
                assert_eq!(raced.path, single.path, "seed {seed}");
            } else {
                solved_in_race += 1;
            }
        }
        assert!(solved_in_race > 0, "no problem needed the race");
    }
}
