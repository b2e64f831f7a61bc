//! Cross-module tests in real scenes: every path returned on ≥ 1000 seeded random problems is
//! re-checked by geometry's dense brute-force validator (different code from the fast
//! checker); determinism; clear errors; joint wrap; time parameterisation of planned paths.

use evade_geometry::validate::DenseValidator;
use evade_geometry::{CollisionWorld, RobotSpec, Scene};
use evade_kinematics::{Arm, Pose, RobotModel};
use evade_planner::problems::{Problem, seed_cell, tabletop};
use evade_planner::{
    Goal, JointSpace, PlanError, PlannerConfig, Termination, TimeParameterization, plan,
};

fn config(seed: u64) -> PlannerConfig {
    let mut c = PlannerConfig::seeded(seed);
    // Iterations, not seconds: results do not depend on machine load.
    c.termination = Termination::iterations(2_000);
    c
}

fn solve(p: &Problem, seed: u64) -> Result<evade_planner::Plan, PlanError> {
    let world = CollisionWorld::new(&p.scene).unwrap();
    let space = JointSpace::from_limits(&world.body().position_limits());
    plan(
        &world,
        &space,
        None,
        &p.start,
        &Goal::Joints(p.goal),
        &config(seed),
    )
}

#[test]
fn a_thousand_random_problems_give_only_valid_paths() {
    let mut problems = tabletop(960, 2024).unwrap();
    problems.extend(seed_cell(40));
    assert!(problems.len() >= 1000);
    let mut solved = 0;
    let mut failures = Vec::new();
    for (i, p) in problems.iter().enumerate() {
        match solve(p, i as u64) {
            Ok(result) => {
                solved += 1;
                let w = &result.path.waypoints;
                assert_eq!(w[0], p.start, "{}", p.name);
                // The goal, or its 2π-equivalent.
                let end = w[w.len() - 1];
                for j in 0..6 {
                    let k = (end[j] - p.goal[j]) / std::f64::consts::TAU;
                    assert!(
                        (k - k.round()).abs() < 1e-9,
                        "{}: end {end:?} goal {:?}",
                        p.name,
                        p.goal
                    );
                }
                let dense = DenseValidator::new(&p.scene).unwrap();
                if let Err((q, contact)) = dense.validate_path(w, 1e-2) {
                    panic!("{}: planned path collides at {q:?}: {contact}", p.name);
                }
            }
            Err(e) => failures.push(format!("{}: {e}", p.name)),
        }
    }
    let rate = solved as f64 / problems.len() as f64;
    // A few generated problems are unsolvable (a joint limit and an obstacle cut the start
    // off from every equivalent of the goal); everything else must be solved.
    assert!(
        rate >= 0.97,
        "solved {solved} of {}: {failures:?}",
        problems.len()
    );
}

#[test]
fn same_seed_same_path() {
    let problems = tabletop(30, 99).unwrap();
    let mut differing = 0;
    for p in &problems {
        let (Ok(a), Ok(b), Ok(c)) = (solve(p, 5), solve(p, 5), solve(p, 6)) else {
            continue;
        };
        assert_eq!(a.raw, b.raw, "{}", p.name);
        assert_eq!(a.path, b.path, "{}", p.name);
        if !a.stats.direct && a.raw != c.raw {
            differing += 1;
        }
    }
    // Problems that needed sampling differ between seeds (the seed is really used).
    assert!(differing > 0);
}

fn seed_world() -> (Scene, CollisionWorld, JointSpace, Arm) {
    let scene = Scene::seed_cell();
    let world = CollisionWorld::new(&scene).unwrap();
    let space = JointSpace::from_limits(&world.body().position_limits());
    let arm = Arm::new(scene.robot.model.clone(), scene.robot.tcp);
    (scene, world, space, arm)
}

/// Runs one request in the seed cell and compares the error message.
fn check(start: [f64; 6], goal: Goal, termination: Termination, expected: &str) {
    let (_, world, space, arm) = seed_world();
    let mut c = PlannerConfig::seeded(0);
    c.termination = termination;
    let e = plan(&world, &space, Some(&arm), &start, &goal, &c).unwrap_err();
    assert_eq!(e.to_string(), expected);
}

/// As [`check`], for messages that go on with a diagnosis after `expected`.
fn check_start(start: [f64; 6], goal: Goal, termination: Termination, expected: &str) {
    let (_, world, space, arm) = seed_world();
    let mut c = PlannerConfig::seeded(0);
    c.termination = termination;
    let e = plan(&world, &space, Some(&arm), &start, &goal, &c).unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with(expected),
        "`{text}` does not start with `{expected}`"
    );
    assert!(
        text.contains("narrowest clearance reached: link "),
        "{text}"
    );
}

#[test]
fn bad_requests_give_clear_errors() {
    let (scene, world, _, _) = seed_world();
    let start = scene.start.unwrap();
    let goal = scene.goal.unwrap();
    // A configuration in collision with an object, and its contact.
    let colliding = (0..200)
        .map(|k| {
            let t = k as f64 * 0.05;
            [start[0] + t, -0.3 - 0.01 * k as f64, 1.5, -1.0, 1.6, 0.0]
        })
        .find_map(|q| {
            let c = world.check(&q)?;
            (c.kind == evade_geometry::world::ContactKind::Object).then_some((q, c))
        })
        .expect("some configuration hits an object");
    let (q, _) = colliding;
    // The deepest contact is named, with its penetration.
    let deepest = world.nearest(&q).expect("the cell has objects");
    assert!(deepest.distance < 0.0);
    let iters = Termination::iterations(1000);
    check(
        q,
        Goal::Joints(goal),
        iters,
        &format!(
            "start in collision: link {} with object `{}`, penetration {:.1} mm",
            deepest.contact.link,
            deepest.contact.other,
            -1e3 * deepest.distance
        ),
    );
    check(
        start,
        Goal::Joints(q),
        iters,
        &format!(
            "goal in collision: link {} with object `{}`, penetration {:.1} mm",
            deepest.contact.link,
            deepest.contact.other,
            -1e3 * deepest.distance
        ),
    );
    check(
        start,
        Goal::Pose(Pose::from_ur([2.0, 0.0, 0.3, 3.0, 0.0, 0.0])),
        iters,
        "goal pose unreachable",
    );
    check_start(
        start,
        Goal::Joints(goal),
        Termination::seconds(1e-9, u64::MAX),
        "no path within 0.000000001 s: after 0 samples (1 + 1 tree nodes) the trees came within ",
    );
    check_start(
        start,
        Goal::Joints(goal),
        Termination::iterations(0),
        "no path within 0 iterations: after 0 samples (1 + 1 tree nodes) the trees came within ",
    );
    check(
        [7.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        Goal::Joints(goal),
        iters,
        "start outside the joint limits: joint 1 = 7.0000 rad, limits [-6.2832, 6.2832]",
    );
    check(
        [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0],
        Goal::Joints(goal),
        iters,
        "invalid planning input: start joints [NaN, 0.0, 0.0, 0.0, 0.0, 0.0] are not finite",
    );
}

#[test]
fn pose_goal_reaches_the_pose() {
    let (scene, world, space, arm) = seed_world();
    let start = scene.start.unwrap();
    let goal_pose = arm.fk(&scene.goal.unwrap());
    let result = plan(
        &world,
        &space,
        Some(&arm),
        &start,
        &Goal::Pose(goal_pose),
        &config(3),
    )
    .unwrap();
    let end = arm.fk(result.path.waypoints.last().unwrap());
    let (dp, dr) = end.distance(&goal_pose);
    assert!(dp < 1e-9 && dr < 1e-9, "{dp} {dr}");
    assert!(result.stats.goal_count >= 2);
}

#[test]
fn joint_wrap_takes_the_short_way() {
    let scene = Scene::empty(RobotSpec::ur(RobotModel::ur3()));
    let world = CollisionWorld::new(&scene).unwrap();
    let space = JointSpace::from_limits(&world.body().position_limits());
    // 3.0 → −3.0 rad on the base and 6.0 → −0.2 on wrist 3: the short ways are +0.28 and +0.08.
    let start = [3.0, -1.57, 0.0, -1.57, 0.0, 6.0];
    let goal = [-3.0, -1.57, 0.0, -1.57, 0.0, -0.2];
    let result = plan(
        &world,
        &space,
        None,
        &start,
        &Goal::Joints(goal),
        &config(1),
    )
    .unwrap();
    let path = &result.path;
    let end = path.waypoints.last().unwrap();
    assert!(
        (end[0] - (-3.0 + std::f64::consts::TAU)).abs() < 1e-12,
        "{end:?}"
    );
    assert!(
        (end[5] - (-0.2 + std::f64::consts::TAU)).abs() < 1e-12,
        "{end:?}"
    );
    assert!(path.max_joint_step() < 0.3, "{}", path.max_joint_step());
    // Near a limit the equivalent must stay inside: wrist 3 at 6.2 → 0.1 goes to 6.383? No:
    // that is beyond +2π, so it turns back to 0.1.
    let start = [0.0, -1.57, 0.0, -1.57, 0.0, 6.2];
    let goal = [0.0, -1.57, 0.0, -1.57, 0.0, 0.1];
    let result = plan(
        &world,
        &space,
        None,
        &start,
        &Goal::Joints(goal),
        &config(1),
    )
    .unwrap();
    assert!((result.path.waypoints.last().unwrap()[5] - 0.1).abs() < 1e-12);
}

/// The closest 2π-equivalent of a goal can be cut off from the start: a UR elbow cannot
/// fold through ±π. Start elbow +1.72 rad, goal elbow −1.48 rad: the closest equivalent,
/// +4.80 rad, lies across the fold; the planner must fall back on −1.48 rad and still keep
/// the short way round for the other joints.
#[test]
fn unreachable_closest_equivalent_falls_back_on_another() {
    let problems = tabletop(200, 1).unwrap();
    let p = problems.iter().find(|p| p.name == "tabletop-024").unwrap();
    assert!((p.start[2] - 1.7165).abs() < 1e-3 && (p.goal[2] + 1.4792).abs() < 1e-3);
    let world = CollisionWorld::new(&p.scene).unwrap();
    let space = JointSpace::from_limits(&world.body().position_limits());
    let closest = evade_planner::goal_set(&Goal::Joints(p.goal), &p.start, &space, None).unwrap();
    assert!((closest[0][2] - (p.goal[2] + std::f64::consts::TAU)).abs() < 1e-9);
    let alternatives = evade_planner::alternative_goals(&closest, &p.start, &space);
    assert_eq!(alternatives.len(), 63);
    let d = |q: &[f64; 6]| evade_planner::distance(q, &p.start);
    assert!(alternatives.windows(2).all(|w| d(&w[0]) <= d(&w[1])));
    let result = solve(p, 3).unwrap();
    let end = *result.path.waypoints.last().unwrap();
    // The elbow went the long way, through 0, not through the fold at π.
    assert!((end[2] - p.goal[2]).abs() < 1e-9, "{end:?}");
    assert!(
        result
            .path
            .waypoints
            .iter()
            .all(|q| q[2].abs() < std::f64::consts::PI)
    );
    let dense = DenseValidator::new(&p.scene).unwrap();
    assert!(dense.validate_path(&result.path.waypoints, 1e-2).is_ok());
}

#[test]
fn planned_trajectories_respect_the_limits() {
    let problems = tabletop(10, 5).unwrap();
    let model = RobotModel::ur3();
    let tp = TimeParameterization::new(model.max_speed, model.acceleration).with_speed_scale(0.5);
    for p in &problems {
        let Ok(result) = solve(p, 0) else { continue };
        let tr = tp.parameterize(&result.path).unwrap();
        assert_eq!(tr.q.first(), result.path.waypoints.first());
        assert_eq!(tr.q.last(), result.path.waypoints.last());
        for k in 1..tr.len() {
            let h = tr.t[k] - tr.t[k - 1];
            assert!(h > 0.0 && h <= 1.0 / 500.0 + 1e-12);
            for j in 0..6 {
                let v = (tr.q[k][j] - tr.q[k - 1][j]) / h;
                assert!(
                    v.abs() <= 0.5 * model.max_speed[j] + 1e-6,
                    "{}: joint {j} at {k}: {v}",
                    p.name
                );
                assert!(tr.qd[k][j].abs() <= 0.5 * model.max_speed[j] + 1e-9);
            }
        }
        // Every sample lies on a certified segment: the trajectory is collision-free too.
        let world = CollisionWorld::new(&p.scene).unwrap();
        for q in tr.q.iter().step_by(25) {
            assert!(world.is_free(q), "{}", p.name);
        }
    }
}
