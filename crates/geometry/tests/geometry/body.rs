//! The sphere model: it encloses the housings, its bounds enclose its spheres, and the lever
//! arms bound how far spheres move along a segment (the certified motion check rests on it).

use evade_geometry::{RobotBody, Shape, ToolGeometry, ur_housings};
use evade_kinematics::{Arm, Joints, RobotModel};
use glam::DVec3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn random_q(rng: &mut StdRng) -> Joints {
    std::array::from_fn(|_| rng.random_range(-6.0..6.0))
}

/// A random point on the surface of a housing primitive, in the primitive's frame.
fn surface_point(shape: &Shape, rng: &mut StdRng) -> DVec3 {
    match shape {
        Shape::Cylinder { radius, height } => {
            let a = rng.random_range(0.0..std::f64::consts::TAU);
            let side = DVec3::new(radius * a.cos(), radius * a.sin(), 0.0);
            match rng.random_range(0..3) {
                0 => side + DVec3::Z * rng.random_range(-height / 2.0..=height / 2.0),
                k => {
                    let z = if k == 1 { height / 2.0 } else { -height / 2.0 };
                    side * rng.random_range(0.0f64..=1.0).sqrt() + DVec3::Z * z
                }
            }
        }
        Shape::Sphere { radius } => {
            let v = DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            v.normalize_or(DVec3::X) * *radius
        }
        other => panic!("unexpected housing shape {other:?}"),
    }
}

#[test]
fn spheres_cover_the_housings_at_random_configurations() {
    let mut rng = StdRng::seed_from_u64(1);
    let tool = ToolGeometry {
        radius: 0.04,
        length: 0.155,
    };
    for name in ["ur3", "ur5", "ur10e"] {
        let model = RobotModel::builtin(name).unwrap();
        let body = RobotBody::ur(&model, Some(&tool));
        let housings = ur_housings(&model, Some(&tool));
        assert_eq!(housings.len(), 11);
        let arm = Arm::without_tool(model.clone());
        let mut checked = 0;
        for _ in 0..40 {
            let q = random_q(&mut rng);
            let frames = arm.link_frames(&q);
            let spheres = body.spheres_at(&q);
            for h in &housings {
                let base_from_shape = h.pose(&frames);
                let link = body
                    .link_index(h.link.name())
                    .expect("housing link has spheres");
                for _ in 0..50 {
                    let p = base_from_shape.transform_point(surface_point(&h.shape, &mut rng));
                    let inside = spheres
                        .iter()
                        .filter(|s| s.link == link)
                        .any(|s| (p - s.center).length() <= s.radius);
                    assert!(
                        inside,
                        "{name}: point {p} of {:?} {:?} not covered at {q:?}",
                        h.link, h.part
                    );
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 40 * 11 * 50);
        // Bounding spheres contain their link's spheres.
        for l in &body.sphere_model().links {
            for s in &l.spheres {
                assert!(
                    (s.center - l.bound.center).length() + s.radius <= l.bound.radius,
                    "{}",
                    l.name
                );
            }
        }
    }
}

#[test]
fn ur3_dimensions_are_the_documented_ones() {
    let hs = ur_housings(&RobotModel::ur3(), None);
    let radius = |link: &str| {
        hs.iter()
            .filter(|h| h.link.name() == link)
            .map(|h| match h.shape {
                Shape::Cylinder { radius, .. } => radius,
                _ => 0.0,
            })
            .fold(0.0, f64::max)
    };
    assert_eq!(radius("base_link"), 0.064);
    assert_eq!(radius("shoulder_link"), 0.045);
    assert_eq!(radius("upper_arm_link"), 0.0375);
    assert_eq!(radius("wrist_1_link"), 0.0315);
    // The upper-arm tube is 0.1198 m out along z2 (frame 2), the forearm tube 0.0273 m.
    let tube_offset = |link: &str| {
        hs.iter()
            .find(|h| h.link.name() == link && h.part == evade_geometry::Part::Link)
            .unwrap()
            .frame_from_shape
            .translation
            .z
    };
    assert!((tube_offset("upper_arm_link") - 0.1198).abs() < 1e-12);
    assert!((tube_offset("forearm_link") - 0.0273).abs() < 1e-12);
    assert!(!hs.iter().any(|h| h.link.name() == "tool0"));
}

fn check_lever_bound(body: &RobotBody, rng: &mut StdRng) {
    for _ in 0..200 {
        let a = random_q(rng);
        let b: Joints = std::array::from_fn(|j| a[j] + rng.random_range(-1.5..1.5));
        let rate: Vec<f64> = body
            .lever_arms()
            .iter()
            .map(|lever| (0..6).map(|j| (b[j] - a[j]).abs() * lever[j]).sum())
            .collect();
        let at = |t: f64| body.spheres_at(&std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t));
        let s0 = at(0.0);
        for k in 1..=20 {
            let t = k as f64 / 20.0;
            for (p0, p) in s0.iter().zip(at(t)) {
                let moved = (p.center - p0.center).length();
                assert!(
                    moved <= t * rate[p.link] + 1e-9,
                    "{}: link {} moved {moved} > bound {}",
                    body.name(),
                    body.link_name(p.link),
                    t * rate[p.link]
                );
            }
        }
    }
}

#[test]
fn lever_arms_bound_sphere_motion() {
    let mut rng = StdRng::seed_from_u64(2);
    let tool = ToolGeometry {
        radius: 0.04,
        length: 0.155,
    };
    check_lever_bound(&RobotBody::ur(&RobotModel::ur3(), Some(&tool)), &mut rng);
    check_lever_bound(
        &RobotBody::ur(&RobotModel::builtin("ur10").unwrap(), None),
        &mut rng,
    );
    let urdf = RobotBody::from_urdf_file(
        &crate::robots("ur5_robotiq85_spherized.urdf"),
        Some(&crate::robots("ur5_robotiq85.srdf")),
    )
    .unwrap();
    check_lever_bound(&urdf, &mut rng);
}

#[test]
fn self_collision_pairs_follow_the_rules() {
    let tool = ToolGeometry {
        radius: 0.04,
        length: 0.155,
    };
    let body = RobotBody::ur(&RobotModel::ur3(), Some(&tool));
    let names: Vec<(&str, &str)> = body
        .sphere_model()
        .self_pairs
        .iter()
        .map(|&(a, b)| (body.link_name(a), body.link_name(b)))
        .collect();
    // Adjacent links and links on one frame are never checked.
    for (a, b) in [
        ("base_link", "shoulder_link"),
        ("upper_arm_link", "forearm_link"),
        ("wrist_3_link", "tool0"),
    ] {
        assert!(!names.contains(&(a, b)), "{a}-{b}");
    }
    // The folding pairs that matter are.
    for (a, b) in [
        ("shoulder_link", "forearm_link"),
        ("upper_arm_link", "wrist_1_link"),
        ("base_link", "tool0"),
        ("forearm_link", "tool0"),
    ] {
        assert!(names.contains(&(a, b)), "{a}-{b} missing from {names:?}");
    }
    // Folded onto itself, the arm collides with itself.
    let world = evade_geometry::CollisionWorld::from_body(body, &[], &[]).unwrap();
    let folded = [0.0, -1.0, 3.1, 0.0, 0.0, 0.0];
    let c = world.check(&folded).expect("folded arm collides");
    assert_eq!(c.kind, evade_geometry::ContactKind::Link, "{c}");
    assert!(world.is_free(&[0.0, -1.57, 0.0, -1.57, 0.0, 0.0]));
}

/// Dense surface samples of every housing of every built-in model (with and without the
/// seed's tool), rims included, lie inside the spheres of the housing's link — checked in the
/// link's own frame, so the check holds at every configuration.
#[test]
fn spheres_cover_dense_housing_surfaces_of_every_builtin_model() {
    let tool = ToolGeometry {
        radius: 0.04,
        length: 0.155,
    };
    for name in ["ur3", "ur3e", "ur5", "ur5e", "ur10", "ur10e", "ur16e"] {
        let model = RobotModel::builtin(name).unwrap();
        for (tool, cover) in [None, Some(&tool)].into_iter().flat_map(|t| {
            [
                (t, evade_geometry::CollisionModel::Fast),
                (t, evade_geometry::CollisionModel::Tight),
            ]
        }) {
            let body = RobotBody::ur_with(&model, tool, cover);
            let total: usize = body
                .sphere_model()
                .links
                .iter()
                .map(|l| l.spheres.len())
                .sum();
            assert!(
                total <= evade_geometry::body::MAX_SPHERES,
                "{name}: {total}"
            );
            for h in ur_housings(&model, tool) {
                let link = &body.sphere_model().links[body.link_index(h.link.name()).unwrap()];
                let Shape::Cylinder { radius, height } = h.shape else {
                    panic!("unexpected housing shape {:?}", h.shape);
                };
                let mut points = Vec::new();
                let around = 64;
                for k in 0..around {
                    let a = std::f64::consts::TAU * (k as f64 + 0.37) / around as f64;
                    let (s, c) = a.sin_cos();
                    for i in 0..=48 {
                        let z = -height / 2.0 + height * i as f64 / 48.0;
                        points.push(DVec3::new(radius * c, radius * s, z));
                    }
                    for i in 0..=16 {
                        let rho = radius * i as f64 / 16.0;
                        for z in [-height / 2.0, height / 2.0] {
                            points.push(DVec3::new(rho * c, rho * s, z));
                        }
                    }
                }
                for p in points {
                    let p = h.frame_from_shape.transform_point(p);
                    assert!(
                        link.spheres
                            .iter()
                            .any(|s| (p - s.center).length() <= s.radius),
                        "{name}: point {p} of {:?} {:?} not covered",
                        h.link,
                        h.part
                    );
                }
            }
        }
    }
}
