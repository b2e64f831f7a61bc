//! The benchmark problem sets behind `evade bench plan`, generated in code from a seed, or
//! read from MoveIt files:
//!
//! - [`seed_cell`]: the seed's cell ([`Scene::seed_cell`]) with its start and goal on either
//!   side of the two cylinders; run with different planner seeds.
//! - [`tabletop`]: UR3 with the seed's gripper on the seed's table, 1–6 random boxes and
//!   cylinders standing on it; start and goal are IK solutions (a random one of the
//!   collision-free ones) of random gripper-down poses 5–30 cm above the table and within
//!   reach. Only problems whose start and goal are collision-free are kept.
//! - [`urdf_tabletop`]: the same with a URDF robot (the project uses the embedded
//!   `builtin:ur5_robotiq85`, the repository's `robots/ur5_robotiq85_spherized.urdf` + `.srdf`). Its forward kinematics come from
//!   the URDF, for which the UR IK does not apply, so start and goal are random joint
//!   configurations whose flange lies 5–40 cm above the table, within reach, with the
//!   flange's z axis pointing downwards (within 45°), collision-free.
//! - [`moveit_dir`]: problems read from files — a directory of MoveIt `PlanningScene` +
//!   `MotionPlanRequest` YAML pairs in the MotionBenchMaker layout (`<set>/sceneNNNN.yaml` +
//!   `requestNNNN.yaml`, or a flat directory), sampled by [`Sampling`].
//!
//! [`run`] / [`run_with`] plan every problem on the calling thread and summarise timings
//! ([`BenchReport`], per set as well when there are several; problems whose start or goal is
//! invalid are counted apart, not as failures; every failure's reason is kept as data,
//! [`Failure`]); with `validate`, every returned path is re-checked with the dense
//! brute-force validator of `evade-geometry`. Success is reported two ways: over all
//! problems, and over the *solvable* ones — a problem counts as unsolvable only when a
//! reference search many times longer than the benchmark's budget
//! ([`RunOptions::reference_seconds`]) does not solve it either. Generated problems can be
//! unsolvable: in the URDF set a start with the shoulder at its +180° limit and the upper arm
//! just above the table can neither lift the arm (past the limit) nor lower it (into the
//! table).

use std::f64::consts::PI;

use evade_geometry::validate::DenseValidator;
use evade_geometry::{CollisionWorld, Object, RobotSpec, Scene, Shape, UrdfSource};
use evade_kinematics::{Arm, Joints, Pose, RobotModel};
use glam::{DMat3, DVec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use std::collections::BTreeMap;

use crate::PlanError;
use crate::diagnosis::{Obstruction, SearchDiagnosis};
use crate::moveit::read_motion_plan_request;
use crate::planning::{Goal, PlannerConfig, plan};
use crate::problem::Termination;
use crate::validity::JointSpace;

/// One planning problem: a scene and a start/goal pair.
#[derive(Clone, Debug)]
pub struct Problem {
    /// Name, e.g. `tabletop-017` or `cage_ur5/request0042`.
    pub name: String,
    /// The set it belongs to (`tabletop`, a MotionBenchMaker set such as `cage_ur5`): the
    /// benchmark reports each set apart.
    pub set: String,
    /// The scene (robot, objects, allowed contacts).
    pub scene: Scene,
    /// Start configuration.
    pub start: Joints,
    /// Goal configuration.
    pub goal: Joints,
    /// Further goals, any of which solves the problem as well (a MoveIt request's other
    /// `goal_constraints`); usually empty.
    pub other_goals: Vec<Joints>,
}

impl Problem {
    /// The goal the planner is given: `goal`, or any of `goal` and `other_goals`.
    pub fn planner_goal(&self) -> Goal {
        if self.other_goals.is_empty() {
            Goal::Joints(self.goal)
        } else {
            let mut all = vec![self.goal];
            all.extend_from_slice(&self.other_goals);
            Goal::AnyJoints(all)
        }
    }
}

/// The seed cell, `count` times (each run gets its own planner seed in [`run`]).
pub fn seed_cell(count: usize) -> Vec<Problem> {
    let scene = Scene::seed_cell();
    let (Some(start), Some(goal)) = (scene.start, scene.goal) else {
        return Vec::new();
    };
    (0..count)
        .map(|i| Problem {
            name: format!("seed-cell-{i:03}"),
            set: "seed".to_string(),
            scene: scene.clone(),
            start,
            goal,
            other_goals: Vec::new(),
        })
        .collect()
}

/// A random obstacle standing on a table whose top is at `table_top`, away from the base.
fn random_obstacle(
    rng: &mut StdRng,
    index: usize,
    table_top: f64,
    x_range: [f64; 2],
    y_range: [f64; 2],
    keep_out: f64,
) -> Object {
    loop {
        let x = rng.random_range(x_range[0]..x_range[1]);
        let y = rng.random_range(y_range[0]..y_range[1]);
        let height = rng.random_range(0.04..0.25);
        let (shape, radius_xy) = if rng.random_bool(0.5) {
            let size = DVec3::new(
                rng.random_range(0.03..0.12),
                rng.random_range(0.03..0.12),
                height,
            );
            (Shape::Box { size }, 0.5 * size.x.hypot(size.y))
        } else {
            let radius = rng.random_range(0.02..0.06);
            (Shape::Cylinder { radius, height }, radius)
        };
        if x.hypot(y) - radius_xy < keep_out {
            continue;
        }
        let yaw = rng.random_range(-PI..PI);
        let kind = shape.kind();
        return Object {
            name: format!("{kind}_{index}"),
            shape,
            pose: Pose::new(
                DMat3::from_rotation_z(yaw),
                DVec3::new(x, y, table_top + height / 2.0),
            ),
            label: Some("unknown".into()),
            color: None,
        };
    }
}

/// A random gripper-down TCP pose 5–30 cm above a table top at `table_top`, within the UR3's
/// reach.
pub(crate) fn random_pose_above(rng: &mut StdRng, table_top: f64) -> Pose {
    loop {
        let r = rng.random_range(0.18..0.42);
        let angle = rng.random_range(0.15..(PI - 0.15));
        let (x, y) = (r * angle.cos(), r * angle.sin());
        if !(-0.45..=0.45).contains(&x) || !(0.02..=0.72).contains(&y) {
            continue;
        }
        let z = table_top + rng.random_range(0.05..0.30);
        let yaw = rng.random_range(-PI..PI);
        // Gripper pointing down: tool z = −base z, then a yaw about base z.
        let rotation = DMat3::from_rotation_z(yaw) * DMat3::from_rotation_x(PI);
        return Pose::new(rotation, DVec3::new(x, y, z));
    }
}

/// An IK solution of `pose` that `is_free` accepts (not singular), chosen at random among
/// those.
pub(crate) fn free_ik(
    arm: &Arm,
    is_free: impl Fn(&Joints) -> bool,
    pose: &Pose,
    rng: &mut StdRng,
) -> Option<Joints> {
    let free: Vec<Joints> = arm
        .ik(pose, &[0.0; 6])
        .iter()
        .filter(|s| !s.singular.any())
        .map(|s| s.joints)
        .filter(|q| is_free(q))
        .collect();
    if free.is_empty() {
        None
    } else {
        Some(free[rng.random_range(0..free.len())])
    }
}

/// `count` UR3 tabletop problems generated from `seed`.
pub fn tabletop(count: usize, seed: u64) -> Result<Vec<Problem>, PlanError> {
    let cell = Scene::seed_cell();
    let robot = cell.robot.clone();
    let table = cell
        .objects
        .iter()
        .find(|o| o.name == "table")
        .cloned()
        .ok_or_else(|| PlanError::InvalidParameter("seed cell has no table".into()))?;
    let table_top = -0.01;
    let arm = Arm::new(robot.model.clone(), robot.tcp);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    let mut attempts = 0usize;
    while out.len() < count {
        attempts += 1;
        if attempts > 100 * count + 1000 {
            return Err(PlanError::InvalidParameter(format!(
                "could only generate {} of {count} tabletop problems",
                out.len()
            )));
        }
        let n = rng.random_range(1..=6);
        let mut objects = vec![table.clone()];
        for k in 0..n {
            objects.push(random_obstacle(
                &mut rng,
                k,
                table_top,
                [-0.45, 0.45],
                [0.05, 0.7],
                0.12,
            ));
        }
        let scene = Scene {
            robot: robot.clone(),
            objects,
            allowed_contacts: vec![("base_link".into(), "table".into())],
            start: None,
            goal: None,
        };
        let world = CollisionWorld::new(&scene)?;
        let start_pose = random_pose_above(&mut rng, table_top);
        let goal_pose = random_pose_above(&mut rng, table_top);
        if (start_pose.translation - goal_pose.translation).length() < 0.15 {
            continue;
        }
        let (Some(start), Some(goal)) = (
            free_ik(&arm, |q| world.is_free(q), &start_pose, &mut rng),
            free_ik(&arm, |q| world.is_free(q), &goal_pose, &mut rng),
        ) else {
            continue;
        };
        let name = format!("tabletop-{:03}", out.len());
        out.push(Problem {
            name,
            set: "tabletop".to_string(),
            other_goals: Vec::new(),
            scene: Scene {
                start: Some(start),
                goal: Some(goal),
                ..scene
            },
            start,
            goal,
        });
    }
    Ok(out)
}

/// `count` tabletop problems for a URDF robot (`model` supplies speeds), from `seed`.
pub fn urdf_tabletop(
    urdf: UrdfSource,
    model: RobotModel,
    count: usize,
    seed: u64,
) -> Result<Vec<Problem>, PlanError> {
    let robot = RobotSpec {
        urdf: Some(urdf),
        ..RobotSpec::ur(model)
    };
    let body = robot.body()?;
    let base_link = body.link_name(0).to_string();
    // The table top at the bottom of the base link's spheres at the zero configuration: the
    // base stands on it (contact allowed).
    let zero = [0.0; 6];
    let spheres = body.spheres_at(&zero);
    let base_bottom = spheres
        .iter()
        .filter(|s| s.link == 0)
        .map(|s| s.center.z - s.radius)
        .fold(f64::INFINITY, f64::min);
    let frames = body.frames(&zero);
    let origin = frames[1].translation;
    let table_top = if base_bottom.is_finite() {
        base_bottom
    } else {
        origin.z - 0.1
    };
    // Reach: the largest distance from the shoulder to the flange over a few configurations.
    let shoulder = frames[1].translation;
    let reach = [
        zero,
        [0.0, -PI / 2.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, -PI / 2.0, 0.0, 0.0],
    ]
    .iter()
    .map(|q| (body.frames(q)[6].translation - shoulder).length())
    .fold(0.0, f64::max);
    let table = Object {
        name: "table".into(),
        shape: Shape::Box {
            size: DVec3::new(2.2 * reach, 1.6 * reach, 0.05),
        },
        pose: Pose::from_translation(DVec3::new(
            origin.x,
            origin.y + 0.6 * reach,
            table_top - 0.025,
        )),
        label: Some("table".into()),
        color: None,
    };
    let limits = body.position_limits();
    // Sample joints in one turn (plus the table's half-space for the shoulder), as a user
    // would teach them.
    let sample_space = JointSpace::from_limits(&std::array::from_fn(|i| {
        let [lo, hi] = limits[i];
        [lo.max(-PI), hi.min(PI)]
    }));
    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    let mut attempts = 0usize;
    let x_range = [origin.x - 0.9 * reach, origin.x + 0.9 * reach];
    let y_range = [origin.y + 0.05, origin.y + 0.9 * reach];
    while out.len() < count {
        attempts += 1;
        if attempts > 200 * count + 1000 {
            return Err(PlanError::InvalidParameter(format!(
                "could only generate {} of {count} URDF tabletop problems",
                out.len()
            )));
        }
        let n = rng.random_range(1..=6);
        let mut objects = vec![table.clone()];
        for k in 0..n {
            let mut o = random_obstacle(&mut rng, k, table_top, x_range, y_range, 0.0);
            let p = o.pose.translation;
            if (p.x - origin.x).hypot(p.y - origin.y) < 0.18 {
                o.pose.translation.y += 0.25;
            }
            objects.push(o);
        }
        let scene = Scene {
            robot: robot.clone(),
            objects,
            allowed_contacts: vec![(base_link.clone(), "table".into())],
            start: None,
            goal: None,
        };
        let world = CollisionWorld::new(&scene)?;
        let pick = |rng: &mut StdRng| -> Option<Joints> {
            for _ in 0..2000 {
                let q = sample_space.sample(rng);
                let flange = body.frames(&q)[6];
                let p = flange.translation;
                let above = p.z - table_top;
                let horizontal = (p.x - origin.x).hypot(p.y - origin.y);
                let down = flange.rotation.z_axis.z < -(PI / 4.0).cos();
                if (0.05..=0.40).contains(&above)
                    && p.y > origin.y
                    && horizontal < 0.85 * reach
                    && down
                    && world.is_free(&q)
                {
                    return Some(q);
                }
            }
            None
        };
        let (Some(start), Some(goal)) = (pick(&mut rng), pick(&mut rng)) else {
            continue;
        };
        let name = format!("urdf-tabletop-{:03}", out.len());
        out.push(Problem {
            name,
            set: "ur5".to_string(),
            other_goals: Vec::new(),
            scene: Scene {
                start: Some(start),
                goal: Some(goal),
                ..scene
            },
            start,
            goal,
        });
    }
    Ok(out)
}

/// min / median / p95 / max of a sample, microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Smallest.
    pub min: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Largest.
    pub max: f64,
}

impl Summary {
    /// The summary of `values` (all zero when empty).
    pub fn of(values: &[f64]) -> Summary {
        if values.is_empty() {
            return Summary::default();
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let rank = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        let median = if v.len() % 2 == 1 {
            v[v.len() / 2]
        } else {
            0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2])
        };
        Summary {
            min: v[0],
            median,
            p95: rank(0.95),
            max: v[v.len() - 1],
        }
    }
}

/// Why one problem was not solved (or not planned: an invalid start or goal), as data.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    /// The problem's name.
    pub name: String,
    /// Its set.
    pub set: String,
    /// `invalid_start`, `invalid_goal`, `goal_unreachable`, `timeout`, `iteration_limit` or
    /// `error`.
    pub status: &'static str,
    /// The planner's message.
    pub message: String,
    /// For an invalid start or goal: the deepest contact (link, obstacle, penetration).
    pub obstruction: Option<Obstruction>,
    /// For a timeout or the iteration limit: how close the search came and where it was
    /// narrowest.
    pub diagnosis: Option<SearchDiagnosis>,
}

impl Failure {
    fn of(p: &Problem, e: &PlanError) -> Failure {
        let (status, obstruction, diagnosis) = match e {
            PlanError::InvalidStart { obstruction, .. } => {
                ("invalid_start", obstruction.as_deref().cloned(), None)
            }
            PlanError::InvalidGoal { obstruction, .. } => {
                ("invalid_goal", obstruction.as_deref().cloned(), None)
            }
            PlanError::GoalUnreachable => ("goal_unreachable", None, None),
            PlanError::NoPathInTime { diagnosis, .. } => {
                ("timeout", None, diagnosis.as_deref().cloned())
            }
            PlanError::NoPathInIterations { diagnosis, .. } => {
                ("iteration_limit", None, diagnosis.as_deref().cloned())
            }
            _ => ("error", None, None),
        };
        Failure {
            name: p.name.clone(),
            set: p.set.clone(),
            status,
            message: e.to_string(),
            obstruction,
            diagnosis,
        }
    }

    /// Whether the problem itself is invalid (its start or every goal in collision or
    /// outside the limits): not a planning failure.
    pub fn is_invalid_problem(&self) -> bool {
        matches!(self.status, "invalid_start" | "invalid_goal")
    }
}

/// The result of running a problem set.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BenchReport {
    /// Problems run.
    pub problems: usize,
    /// Problems whose start and goal are valid (the others are counted in
    /// `invalid_problems`, not as failures).
    pub valid: usize,
    /// Problems whose start or every goal is in collision or outside the limits.
    pub invalid_problems: usize,
    /// Problems solved.
    pub solved: usize,
    /// `solved / valid`.
    pub success_rate: f64,
    /// Planning time, µs (solved problems).
    pub plan_us: Summary,
    /// Simplification time, µs (solved problems).
    pub simplify_us: Summary,
    /// Certifying a screened path ([`PlannerConfig::screen`]), µs (solved problems; 0 without
    /// screening).
    pub certify_us: Summary,
    /// Planning plus simplification plus certification, µs (solved problems).
    pub total_us: Summary,
    /// Screened paths the certificate refused in part (repaired by certified searches).
    pub screen_repaired: usize,
    /// Screened paths planned again with certified checks only.
    pub screen_fallbacks: usize,
    /// Mean collision checks per solved problem.
    pub mean_collision_checks: f64,
    /// Solved by the direct start–goal segment.
    pub direct: usize,
    /// Paths rejected by the dense validator (must be 0); only counted with `validate`.
    pub invalid_paths: usize,
    /// Names of those paths' problems.
    pub invalid_path_problems: Vec<String>,
    /// Name and error of each valid problem left unsolved.
    pub failures: Vec<(String, String)>,
    /// Every unsolved problem (invalid ones included) with its reason as data.
    pub failure_details: Vec<Failure>,
    /// Problems known or presumed solvable: all valid ones, less those that the reference
    /// search of [`RunOptions::reference_seconds`] could not solve either.
    pub solvable: usize,
    /// `solved / solvable`.
    pub success_rate_solvable: f64,
    /// Names of the problems the reference search could not solve (not counted as solvable).
    pub unsolvable: Vec<String>,
    /// How many times each solved problem was planned; the times are the fastest run's.
    pub repeat: usize,
    /// Mean joint-space length of the returned (simplified) paths, radians.
    pub mean_path_length_rad: f64,
    /// The same figures per set, when the problems come from more than one set (a
    /// MotionBenchMaker directory), by set name.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub sets: BTreeMap<String, BenchReport>,
}

/// How [`run_with`] runs a problem set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunOptions {
    /// Re-check every returned path with the dense brute-force validator of
    /// `evade-geometry` (2 mrad steps).
    pub validate: bool,
    /// Plan every solved problem this many times (same seed, so the same path) and keep
    /// the fastest run's times: on a loaded machine the minimum is the closest to the
    /// unloaded time. At least 1.
    pub repeat: usize,
    /// For each problem the benchmark configuration leaves unsolved, a reference search of
    /// this many seconds in all (RRT-Connect, four runs with other seeds and ranges) decides
    /// whether it is solvable: a problem that no run solves is reported in
    /// [`BenchReport::unsolvable`] and left out of [`BenchReport::success_rate_solvable`].
    /// `None` counts every problem as solvable.
    pub reference_seconds: Option<f64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            validate: false,
            repeat: 1,
            reference_seconds: None,
        }
    }
}

/// Whether a reference search of `seconds` in all solves problem `p`.
fn reference_solves(p: &Problem, seconds: f64) -> Result<bool, PlanError> {
    let world = CollisionWorld::new(&p.scene)?;
    let space = JointSpace::from_limits(&world.body().position_limits());
    for (k, range) in [1.0, 0.5, 2.0, 0.25].into_iter().enumerate() {
        let mut c = PlannerConfig::seeded(0x5eed_0000 + k as u64);
        c.rrt.range = range;
        c.simplifier = None;
        c.termination = Termination::seconds(seconds / 4.0, u64::MAX);
        if plan(&world, &space, None, &p.start, &p.planner_goal(), &c).is_ok() {
            return Ok(true);
        }
    }
    Ok(false)
}

/// Plans every problem (planner seed = the problem's index), on this thread, once, every
/// problem counted as solvable ([`run_with`] with default options and `validate`).
pub fn run(
    problems: &[Problem],
    config: &PlannerConfig,
    validate: bool,
) -> Result<BenchReport, PlanError> {
    run_with(
        problems,
        config,
        &RunOptions {
            validate,
            ..RunOptions::default()
        },
    )
}

/// What happened to one problem of a run.
struct Outcome {
    set: String,
    /// Planning, simplification and certification time of the fastest run, µs, when solved.
    times: Option<(f64, f64, f64)>,
    /// The screened path needed a certified repair, or a certified re-plan.
    repaired: bool,
    fallback: bool,
    checks: u64,
    length: f64,
    direct: bool,
    invalid_path: Option<String>,
    failure: Option<Failure>,
    unsolvable: Option<String>,
}

/// Plans every problem (planner seed = the problem's index), on this thread.
pub fn run_with(
    problems: &[Problem],
    config: &PlannerConfig,
    options: &RunOptions,
) -> Result<BenchReport, PlanError> {
    let repeat = options.repeat.max(1);
    let mut outcomes = Vec::with_capacity(problems.len());
    for (i, p) in problems.iter().enumerate() {
        let world = CollisionWorld::new(&p.scene)?;
        let space = JointSpace::from_limits(&world.body().position_limits());
        let mut c = *config;
        c.rrt.seed = config.rrt.seed.wrapping_add(i as u64);
        let goal = p.planner_goal();
        let mut outcome = Outcome {
            set: p.set.clone(),
            times: None,
            repaired: false,
            fallback: false,
            checks: 0,
            length: 0.0,
            direct: false,
            invalid_path: None,
            failure: None,
            unsolvable: None,
        };
        match plan(&world, &space, None, &p.start, &goal, &c) {
            Ok(result) => {
                let times = |s: &crate::PlanStats| (s.plan_us, s.simplify_us, s.certify_us);
                let sum = |t: (f64, f64, f64)| t.0 + t.1 + t.2;
                let mut best = times(&result.stats);
                for _ in 1..repeat {
                    if let Ok(again) = plan(&world, &space, None, &p.start, &goal, &c)
                        && sum(times(&again.stats)) < sum(best)
                    {
                        best = times(&again.stats);
                    }
                }
                outcome.times = Some(best);
                outcome.repaired = result.stats.screen_repairs > 0;
                outcome.fallback = result.stats.screen_fallback;
                outcome.checks = result.stats.collision_checks;
                outcome.length = result.stats.path_length_rad;
                outcome.direct = result.stats.direct;
                if options.validate {
                    let dense = DenseValidator::new(&p.scene)?;
                    if let Err((q, contact)) = dense.validate_path(&result.path.waypoints, 2e-3) {
                        tracing::error!("{}: path invalid at {q:?}: {contact}", p.name);
                        outcome.invalid_path = Some(p.name.clone());
                    }
                }
            }
            Err(e) => {
                let failure = Failure::of(p, &e);
                if !failure.is_invalid_problem()
                    && let Some(seconds) = options.reference_seconds
                    && !reference_solves(p, seconds)?
                {
                    outcome.unsolvable = Some(p.name.clone());
                }
                outcome.failure = Some(failure);
            }
        }
        outcomes.push(outcome);
    }
    let all: Vec<&Outcome> = outcomes.iter().collect();
    let mut report = summarise(&all, repeat);
    let names: std::collections::BTreeSet<&str> = outcomes.iter().map(|o| o.set.as_str()).collect();
    if names.len() > 1 {
        for name in names {
            let of_set: Vec<&Outcome> = outcomes.iter().filter(|o| o.set == name).collect();
            report
                .sets
                .insert(name.to_string(), summarise(&of_set, repeat));
        }
    }
    Ok(report)
}

/// The report of some outcomes (no per-set breakdown).
fn summarise(outcomes: &[&Outcome], repeat: usize) -> BenchReport {
    let mut report = BenchReport {
        problems: outcomes.len(),
        repeat,
        ..BenchReport::default()
    };
    let (mut plan_us, mut simplify_us, mut total_us) = (Vec::new(), Vec::new(), Vec::new());
    let mut certify_us = Vec::new();
    let (mut checks, mut length) = (0u64, 0.0);
    for o in outcomes {
        if let Some((p, s, c)) = o.times {
            report.solved += 1;
            plan_us.push(p);
            simplify_us.push(s);
            certify_us.push(c);
            total_us.push(p + s + c);
            report.screen_repaired += usize::from(o.repaired);
            report.screen_fallbacks += usize::from(o.fallback);
            checks += o.checks;
            length += o.length;
            report.direct += usize::from(o.direct);
        }
        if let Some(name) = &o.invalid_path {
            report.invalid_paths += 1;
            report.invalid_path_problems.push(name.clone());
        }
        if let Some(f) = &o.failure {
            if f.is_invalid_problem() {
                report.invalid_problems += 1;
            } else {
                report.failures.push((f.name.clone(), f.message.clone()));
            }
            report.failure_details.push(f.clone());
        }
        if let Some(name) = &o.unsolvable {
            report.unsolvable.push(name.clone());
        }
    }
    report.valid = report.problems - report.invalid_problems;
    report.solvable = report.valid - report.unsolvable.len();
    let rate = |n: usize, d: usize| if d == 0 { 0.0 } else { n as f64 / d as f64 };
    report.success_rate = rate(report.solved, report.valid);
    report.success_rate_solvable = rate(report.solved, report.solvable);
    report.plan_us = Summary::of(&plan_us);
    report.simplify_us = Summary::of(&simplify_us);
    report.certify_us = Summary::of(&certify_us);
    report.total_us = Summary::of(&total_us);
    report.mean_collision_checks = if report.solved > 0 {
        checks as f64 / report.solved as f64
    } else {
        0.0
    };
    report.mean_path_length_rad = if report.solved > 0 {
        length / report.solved as f64
    } else {
        0.0
    };
    report
}

/// Which problems of a MoveIt directory [`moveit_dir`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sampling {
    /// Every `every`-th problem of each set (in file order), starting with the first.
    pub every: usize,
    /// At most this many problems per set.
    pub limit: Option<usize>,
}

impl Default for Sampling {
    fn default() -> Self {
        Sampling {
            every: 1,
            limit: None,
        }
    }
}

fn dir_error(path: &std::path::Path, message: impl std::fmt::Display) -> PlanError {
    PlanError::InvalidParameter(format!("{}: {message}", path.display()))
}

/// The scene files `sceneNNNN.yaml` of `dir`, sorted, each with its `requestNNNN.yaml`.
fn scene_request_pairs(
    dir: &std::path::Path,
) -> Result<Vec<(std::path::PathBuf, std::path::PathBuf)>, PlanError> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| dir_error(dir, format!("cannot read: {e}")))?;
    let mut scenes = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| dir_error(dir, format!("cannot list: {e}")))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if let Some(rest) = name.strip_prefix("scene")
            && let Some(number) = rest.strip_suffix(".yaml")
            && entry.path().is_file()
        {
            scenes.push((number.to_string(), entry.path()));
        }
    }
    scenes.sort();
    scenes
        .into_iter()
        .map(|(number, scene)| {
            let request = dir.join(format!("request{number}.yaml"));
            if request.is_file() {
                Ok((scene, request))
            } else {
                Err(dir_error(
                    &scene,
                    format!("has no request file {}", request.display()),
                ))
            }
        })
        .collect()
}

/// The problems of a directory of MoveIt `PlanningScene` / `MotionPlanRequest` YAML pairs in
/// the MotionBenchMaker layout: `DIR/<set>/sceneNNNN.yaml` + `requestNNNN.yaml` (one set
/// per subdirectory, sets in name order), or those files directly in `DIR` (one set, named
/// after `DIR`). Each pair becomes a problem for `robot` (objects from the scene, start and
/// goals from the request; the request's `goal_constraints` are alternative goals), named
/// `<set>/requestNNNN`. A file that cannot be read or used is an error naming it; a
/// directory with no scene file is an error.
pub fn moveit_dir(
    dir: &std::path::Path,
    robot: &RobotSpec,
    sampling: Sampling,
) -> Result<Vec<Problem>, PlanError> {
    let every = sampling.every.max(1);
    let mut sets: Vec<(String, std::path::PathBuf)> = Vec::new();
    if scene_request_pairs(dir)?.is_empty() {
        let entries =
            std::fs::read_dir(dir).map_err(|e| dir_error(dir, format!("cannot read: {e}")))?;
        for entry in entries {
            let entry = entry.map_err(|e| dir_error(dir, format!("cannot list: {e}")))?;
            if entry.path().is_dir()
                && let Some(name) = entry.file_name().to_str()
            {
                sets.push((name.to_string(), entry.path()));
            }
        }
        sets.sort();
    } else {
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|d| d.file_name().and_then(|n| n.to_str()).map(str::to_string))
            .unwrap_or_else(|| "moveit".to_string());
        sets.push((name, dir.to_path_buf()));
    }
    let body = robot.body()?;
    let mut out = Vec::new();
    for (set, path) in &sets {
        let pairs = scene_request_pairs(path)?;
        let picked = pairs
            .iter()
            .step_by(every)
            .take(sampling.limit.unwrap_or(usize::MAX));
        for (scene_file, request_file) in picked {
            let scene = evade_geometry::moveit::read_planning_scene(scene_file)
                .and_then(|ps| ps.to_scene(robot.clone()))?;
            let request = read_motion_plan_request(request_file, body.joint_names())?;
            let start = request.start.or(scene.start).ok_or_else(|| {
                dir_error(request_file, "has no start_state.joint_state".to_string())
            })?;
            let (goal, other_goals) = match request.goals.split_first() {
                Some((g, rest)) => (*g, rest.to_vec()),
                None => return Err(dir_error(request_file, "has no goal")),
            };
            let stem = request_file
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("request");
            out.push(Problem {
                name: format!("{set}/{stem}"),
                set: set.clone(),
                scene: Scene {
                    start: Some(start),
                    goal: Some(goal),
                    ..scene
                },
                start,
                goal,
                other_goals,
            });
        }
    }
    if out.is_empty() {
        return Err(dir_error(
            dir,
            "no sceneNNNN.yaml + requestNNNN.yaml pairs (in it or in its subdirectories)",
        ));
    }
    Ok(out)
}
