//! The benchmark problem sets behind `evade bench plan`, generated in code from a seed (no
//! data files):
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
//!
//! [`run`] / [`run_with`] plan every problem on the calling thread and summarise timings
//! ([`BenchReport`]); with `validate`, every returned path is re-checked with the dense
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

use crate::PlanError;
use crate::planning::{Goal, PlannerConfig, plan};
use crate::problem::Termination;
use crate::validity::JointSpace;

/// One planning problem: a scene and a start/goal pair.
#[derive(Clone, Debug)]
pub struct Problem {
    /// Name, e.g. `tabletop-017`.
    pub name: String,
    /// The scene (robot, objects, allowed contacts).
    pub scene: Scene,
    /// Start configuration.
    pub start: Joints,
    /// Goal configuration.
    pub goal: Joints,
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
            scene: scene.clone(),
            start,
            goal,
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

/// A random gripper-down TCP pose above the seed table, within the UR3's reach.
fn random_pose_above(rng: &mut StdRng, table_top: f64) -> Pose {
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

/// A collision-free IK solution of `pose`, chosen at random among the free ones.
fn free_ik(arm: &Arm, world: &CollisionWorld, pose: &Pose, rng: &mut StdRng) -> Option<Joints> {
    let free: Vec<Joints> = arm
        .ik(pose, &[0.0; 6])
        .iter()
        .filter(|s| !s.singular.any())
        .map(|s| s.joints)
        .filter(|q| world.is_free(q))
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
            free_ik(&arm, &world, &start_pose, &mut rng),
            free_ik(&arm, &world, &goal_pose, &mut rng),
        ) else {
            continue;
        };
        let name = format!("tabletop-{:03}", out.len());
        out.push(Problem {
            name,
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

/// The result of running a problem set.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BenchReport {
    /// Problems run.
    pub problems: usize,
    /// Problems solved.
    pub solved: usize,
    /// `solved / problems`.
    pub success_rate: f64,
    /// Planning time, µs (solved problems).
    pub plan_us: Summary,
    /// Simplification time, µs (solved problems).
    pub simplify_us: Summary,
    /// Planning plus simplification, µs (solved problems).
    pub total_us: Summary,
    /// Mean collision checks per solved problem.
    pub mean_collision_checks: f64,
    /// Solved by the direct start–goal segment.
    pub direct: usize,
    /// Paths rejected by the dense validator (must be 0); only counted with `validate`.
    pub invalid_paths: usize,
    /// Name and error of each unsolved problem.
    pub failures: Vec<(String, String)>,
    /// Problems known or presumed solvable: all of them, less those that the reference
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
        if plan(&world, &space, None, &p.start, &Goal::Joints(p.goal), &c).is_ok() {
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

/// Plans every problem (planner seed = the problem's index), on this thread.
pub fn run_with(
    problems: &[Problem],
    config: &PlannerConfig,
    options: &RunOptions,
) -> Result<BenchReport, PlanError> {
    let validate = options.validate;
    let repeat = options.repeat.max(1);
    let mut plan_us = Vec::with_capacity(problems.len());
    let mut simplify_us = Vec::with_capacity(problems.len());
    let mut total_us = Vec::with_capacity(problems.len());
    let mut report = BenchReport {
        problems: problems.len(),
        ..BenchReport::default()
    };
    let mut checks = 0u64;
    let mut length = 0.0;
    for (i, p) in problems.iter().enumerate() {
        let world = CollisionWorld::new(&p.scene)?;
        let space = JointSpace::from_limits(&world.body().position_limits());
        let mut c = *config;
        c.rrt.seed = config.rrt.seed.wrapping_add(i as u64);
        match plan(&world, &space, None, &p.start, &Goal::Joints(p.goal), &c) {
            Ok(result) => {
                report.solved += 1;
                let (mut best_plan, mut best_simplify) =
                    (result.stats.plan_us, result.stats.simplify_us);
                for _ in 1..repeat {
                    if let Ok(again) =
                        plan(&world, &space, None, &p.start, &Goal::Joints(p.goal), &c)
                        && again.stats.plan_us + again.stats.simplify_us < best_plan + best_simplify
                    {
                        best_plan = again.stats.plan_us;
                        best_simplify = again.stats.simplify_us;
                    }
                }
                plan_us.push(best_plan);
                simplify_us.push(best_simplify);
                total_us.push(best_plan + best_simplify);
                checks += result.stats.collision_checks;
                length += result.stats.path_length_rad;
                report.direct += usize::from(result.stats.direct);
                if validate {
                    let dense = DenseValidator::new(&p.scene)?;
                    if let Err((q, contact)) = dense.validate_path(&result.path.waypoints, 2e-3) {
                        tracing::error!("{}: path invalid at {q:?}: {contact}", p.name);
                        report.invalid_paths += 1;
                    }
                }
            }
            Err(e) => {
                report.failures.push((p.name.clone(), e.to_string()));
                if let Some(seconds) = options.reference_seconds
                    && !reference_solves(p, seconds)?
                {
                    report.unsolvable.push(p.name.clone());
                }
            }
        }
    }
    report.repeat = repeat;
    report.solvable = problems.len() - report.unsolvable.len();
    report.success_rate_solvable = if report.solvable == 0 {
        0.0
    } else {
        report.solved as f64 / report.solvable as f64
    };
    report.success_rate = if problems.is_empty() {
        0.0
    } else {
        report.solved as f64 / problems.len() as f64
    };
    report.plan_us = Summary::of(&plan_us);
    report.simplify_us = Summary::of(&simplify_us);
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
    Ok(report)
}
