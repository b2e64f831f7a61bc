//! Failure reasons in real scenes: a start or goal in collision names the link, the object
//! and the penetration depth; a search that runs out of iterations says how close its trees
//! came, what blocks the segment between them and the narrowest clearance it reached.

use evade_geometry::{CollisionWorld, Scene};
use evade_planner::{Goal, JointSpace, PlanError, PlannerConfig, Termination, plan};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn colliding(world: &CollisionWorld, rng: &mut StdRng) -> [f64; 6] {
    loop {
        let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        if !world.is_free(&q) {
            return q;
        }
    }
}

#[test]
fn start_or_goal_in_collision_names_the_pair_and_the_penetration() {
    let scene = Scene::seed_cell();
    let world = CollisionWorld::new(&scene).unwrap();
    let space = JointSpace::from_limits(&world.body().position_limits());
    let (start, goal) = (scene.start.unwrap(), scene.goal.unwrap());
    let mut rng = StdRng::seed_from_u64(4);
    for _ in 0..20 {
        let bad = colliding(&world, &mut rng);
        let near = world.nearest(&bad).unwrap();
        let config = PlannerConfig::seeded(1);
        match plan(&world, &space, None, &bad, &Goal::Joints(goal), &config) {
            Err(PlanError::InvalidStart {
                reason,
                obstruction,
            }) => {
                let o = obstruction.expect("a collision world names the contact");
                assert_eq!(o.joints, bad);
                assert!(o.distance_m <= 0.0 && (o.distance_m - near.distance).abs() < 1e-12);
                assert_eq!(
                    (o.link.as_str(), o.other.as_str()),
                    (near.contact.link.as_str(), near.contact.other.as_str())
                );
                assert!(
                    reason.contains(&o.link) && reason.contains(&o.other),
                    "{reason}"
                );
                assert!(reason.contains("penetration"), "{reason}");
            }
            other => panic!("{bad:?}: {other:?}"),
        }
        match plan(&world, &space, None, &start, &Goal::Joints(bad), &config) {
            Err(e @ PlanError::InvalidGoal { .. }) => {
                let text = e.to_string();
                let PlanError::InvalidGoal { obstruction, .. } = e else {
                    unreachable!()
                };
                let o = obstruction.expect("a collision world names the contact");
                assert!(o.distance_m <= 0.0, "{o}");
                assert!(text.starts_with("goal in collision: link "), "{text}");
                assert!(text.contains("mm"), "{text}");
            }
            // A colliding goal's 2π-equivalent closest to the start can lie outside the
            // limits only when the goal does; random ones in ±3 rad never do.
            other => panic!("{bad:?}: {other:?}"),
        }
    }
}

#[test]
fn a_search_cut_short_reports_where_it_stopped() {
    let scene = Scene::seed_cell();
    let world = CollisionWorld::new(&scene).unwrap();
    let space = JointSpace::from_limits(&world.body().position_limits());
    let (start, goal) = (scene.start.unwrap(), scene.goal.unwrap());
    // The straight segment is blocked (the cylinders): 5 steps of 0.05 rad from the start
    // cannot get round them (the goal tree's CONNECT walks straight at the new node).
    assert!(!world.motion_free(&start, &goal));
    let mut config = PlannerConfig::seeded(2);
    config.rrt.range = 0.05;
    config.termination = Termination::iterations(5);
    let e = plan(&world, &space, None, &start, &Goal::Joints(goal), &config).unwrap_err();
    let text = e.to_string();
    let PlanError::NoPathInIterations {
        iterations,
        diagnosis,
    } = e
    else {
        panic!("{text}")
    };
    assert_eq!(iterations, 5);
    let d = diagnosis.expect("a diagnosis");
    assert_eq!(d.iterations, 5);
    assert!(d.start_tree_nodes >= 1 && d.goal_tree_nodes >= 1);
    // Small trees: every node examined, the roots among them.
    assert_eq!(d.nodes_examined, d.start_tree_nodes + d.goal_tree_nodes);
    let gap = evade_planner::distance(&d.start_side, &d.goal_side);
    assert!((gap - d.gap_rad).abs() < 1e-12);
    assert!(d.gap_rad <= evade_planner::distance(&start, &goal) + 1e-12);
    let n = d.narrowest.as_ref().expect("the narrowest node");
    assert!((n.distance_m - world.clearance(&n.joints)).abs() < 1e-12);
    assert!(n.distance_m > 0.0, "tree nodes are free: {n}");
    assert!(n.distance_m <= world.clearance(&start) && n.distance_m <= world.clearance(&goal));
    if let Some(b) = &d.blocked_by {
        assert!(!world.is_free(&b.joints) && b.distance_m <= 0.0, "{b}");
    }
    assert!(
        text.starts_with("no path within 5 iterations: after 5 samples"),
        "{text}"
    );
    assert!(
        text.contains("narrowest clearance reached: link "),
        "{text}"
    );
}
