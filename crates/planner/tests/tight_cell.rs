//! The tight-cell UR3 set, small: a handful of problems whose obstacles stand 1–3 cm from the
//! arm's housings along a path the housings follow free. With the tight sphere model
//! (≤ 5 mm beyond the housings) every one must be solved, and every path must pass the dense
//! validator.

use evade_geometry::CollisionWorld;
use evade_geometry::validate::DenseValidator;
use evade_planner::tight::{NEAR_BAND, SAMPLE_SPACING, ur3_tight_detailed};
use evade_planner::{JointSpace, PlannerConfig, Termination, plan};

#[test]
fn a_small_tight_set_is_solved_whole() {
    let set = ur3_tight_detailed(6, 1).unwrap();
    assert_eq!(set.len(), 6);
    let mut failures = Vec::new();
    for (i, t) in set.iter().enumerate() {
        let p = &t.problem;
        assert!(t.near_clearances.len() >= 2, "{}", p.name);
        for c in &t.near_clearances {
            assert!(
                *c - SAMPLE_SPACING >= NEAR_BAND[0] && *c <= NEAR_BAND[1],
                "{}: {c}",
                p.name
            );
        }
        let world = CollisionWorld::new(&p.scene).unwrap();
        let space = JointSpace::from_limits(&world.body().position_limits());
        let mut config = PlannerConfig::seeded(i as u64);
        // Iterations, not seconds: the outcome does not depend on machine load.
        config.termination = Termination::iterations(20_000);
        match plan(&world, &space, None, &p.start, &p.planner_goal(), &config) {
            Ok(result) => {
                let dense = DenseValidator::new(&p.scene).unwrap();
                if let Err((q, contact)) = dense.validate_path(&result.path.waypoints, 2e-3) {
                    panic!("{}: path collides at {q:?}: {contact}", p.name);
                }
            }
            Err(e) => failures.push(format!("{}: {e}", p.name)),
        }
    }
    assert!(failures.is_empty(), "unsolved: {failures:#?}");
}
