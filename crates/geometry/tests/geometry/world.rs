//! The fast checker against the dense validator: states agree, certified segments are never
//! contradicted, point/voxel grids agree with brute force, and the world API behaves.

use evade_geometry::validate::DenseValidator;
use evade_geometry::{CollisionWorld, ContactKind, Object, Scene, Shape};
use evade_kinematics::{Joints, Pose, RobotModel};
use glam::DVec3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn random_q(rng: &mut StdRng) -> Joints {
    std::array::from_fn(|_| rng.random_range(-3.2..3.2))
}

/// The seed cell plus a point cloud, a voxel set and a capsule and sphere, so that every
/// shape kind is exercised.
fn busy_cell() -> Scene {
    let mut s = Scene::seed_cell();
    let mut rng = StdRng::seed_from_u64(11);
    let points: Vec<DVec3> = (0..120)
        .map(|_| {
            DVec3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(0.0..0.15),
            )
        })
        .collect();
    s.objects.push(Object::new(
        "cloud",
        Shape::Points {
            points,
            radius: 0.005,
        },
        Pose::from_translation(DVec3::new(-0.25, 0.35, 0.0)),
    ));
    let centers: Vec<DVec3> = (0..4)
        .flat_map(|i| (0..4).map(move |j| DVec3::new(i as f64 * 0.02, j as f64 * 0.02, 0.0)))
        .collect();
    s.objects.push(Object::new(
        "voxels",
        Shape::Voxels {
            voxel_size: 0.02,
            centers,
        },
        Pose::from_ur([0.25, 0.45, 0.05, 0.0, 0.0, 0.4]),
    ));
    s.objects.push(Object::new(
        "bar",
        Shape::Capsule {
            radius: 0.03,
            length: 0.3,
        },
        Pose::from_ur([0.3, -0.05, 0.45, 1.2, 0.0, 0.0]),
    ));
    s.objects.push(Object::new(
        "ball",
        Shape::Sphere { radius: 0.06 },
        Pose::from_translation(DVec3::new(-0.3, -0.05, 0.4)),
    ));
    s
}

#[test]
fn states_agree_with_the_dense_validator() {
    let scene = busy_cell();
    let world = CollisionWorld::new(&scene).unwrap();
    let dense = DenseValidator::new(&scene).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let (mut free, mut hit) = (0, 0);
    for _ in 0..3000 {
        let q = random_q(&mut rng);
        let fast = world.is_free(&q);
        let slow = dense.check_state(&q);
        assert_eq!(fast, slow.is_none(), "{q:?}: fast {fast}, dense {slow:?}");
        assert_eq!(world.check(&q).is_none(), fast);
        let c = world.clearance(&q);
        assert_eq!(c > 0.0, fast, "{q:?}: clearance {c}");
        if fast { free += 1 } else { hit += 1 }
    }
    assert!(free > 300 && hit > 300, "free {free}, colliding {hit}");
}

#[test]
fn certified_motion_is_never_contradicted_by_the_dense_validator() {
    let scene = busy_cell();
    let world = CollisionWorld::new(&scene).unwrap();
    let dense = DenseValidator::new(&scene).unwrap();
    let mut rng = StdRng::seed_from_u64(6);
    let (mut certified, mut refused, mut dense_hits) = (0, 0, 0);
    while certified + refused < 300 {
        let a = random_q(&mut rng);
        if !world.is_free(&a) {
            continue;
        }
        let reach = [0.1, 0.4, 1.0][(certified + refused) % 3];
        let b: Joints = std::array::from_fn(|j| a[j] + rng.random_range(-reach..reach));
        let free = world.motion_free(&a, &b);
        let first = world.first_collision_on_motion(&a, &b);
        assert_eq!(free, first.is_none(), "{a:?} → {b:?}: {first:?}");
        let dense_result = dense.validate_path(&[a, b], 1e-3);
        if free {
            certified += 1;
            assert!(
                dense_result.is_ok(),
                "certified free {a:?} → {b:?} but dense finds {dense_result:?}"
            );
        } else {
            refused += 1;
            if dense_result.is_err() {
                dense_hits += 1;
            }
            let (t, _) = first.unwrap();
            assert!((0.0..=1.0).contains(&t));
        }
    }
    assert!(
        certified > 60 && refused > 60,
        "certified {certified}, refused {refused}"
    );
    // Refusals are overwhelmingly real collisions, not excess caution.
    assert!(
        dense_hits as f64 > 0.9 * refused as f64,
        "{dense_hits} of {refused}"
    );
}

/// The UR5 URDF with the Robotiq gripper (17 links, many close self pairs) above a table
/// with a box and a cylinder: certified segments must never be contradicted by the dense
/// validator either.
#[test]
fn certified_urdf_motion_is_never_contradicted_by_the_dense_validator() {
    let robot = evade_geometry::RobotSpec {
        urdf: Some(evade_geometry::UrdfSource::files(
            crate::robots("ur5_robotiq85_spherized.urdf"),
            Some(crate::robots("ur5_robotiq85.srdf")),
        )),
        ..evade_geometry::RobotSpec::ur(RobotModel::builtin("ur5").unwrap())
    };
    let mut scene = Scene::empty(robot);
    let base = scene.robot.body().unwrap().link_name(0).to_string();
    scene.objects = vec![
        Object::new(
            "table",
            Shape::Box {
                size: DVec3::new(2.0, 1.6, 0.05),
            },
            Pose::from_translation(DVec3::new(0.0, 0.5, -0.026)),
        ),
        Object::new(
            "box",
            Shape::Box {
                size: DVec3::new(0.1, 0.08, 0.3),
            },
            Pose::from_ur([0.35, 0.3, 0.15, 0.0, 0.0, 0.5]),
        ),
        Object::new(
            "cylinder",
            Shape::Cylinder {
                radius: 0.05,
                height: 0.4,
            },
            Pose::from_translation(DVec3::new(-0.3, 0.4, 0.2)),
        ),
    ];
    scene.allowed_contacts = vec![(base, "table".into())];
    let world = CollisionWorld::new(&scene).unwrap();
    let dense = DenseValidator::new(&scene).unwrap();
    let mut rng = StdRng::seed_from_u64(8);
    let (mut certified, mut refused) = (0, 0);
    let mut tries = 0;
    while certified + refused < 120 && tries < 100_000 {
        tries += 1;
        let a = random_q(&mut rng);
        if !world.is_free(&a) {
            continue;
        }
        let reach = [0.1, 0.5, 1.5][(certified + refused) % 3];
        let b: Joints = std::array::from_fn(|j| a[j] + rng.random_range(-reach..reach));
        let free = world.motion_free(&a, &b);
        assert_eq!(free, world.first_collision_on_motion(&a, &b).is_none());
        // A budget can only make the answer more cautious.
        if world.motion_free_within(&a, &b, 3) {
            assert!(free, "{a:?} → {b:?}");
        }
        assert_eq!(world.motion_free_within(&a, &b, u64::MAX), free);
        if free {
            certified += 1;
            let dense_result = dense.validate_path(&[a, b], 2e-3);
            assert!(
                dense_result.is_ok(),
                "certified free {a:?} → {b:?} but dense finds {dense_result:?}"
            );
        } else {
            refused += 1;
        }
    }
    assert!(
        certified > 25 && refused > 15,
        "certified {certified}, refused {refused}"
    );
}

#[test]
fn first_collision_fraction_is_where_the_collision_starts() {
    let scene = Scene::seed_cell();
    let world = CollisionWorld::new(&scene).unwrap();
    let (a, b) = (scene.start.unwrap(), scene.goal.unwrap());
    let (t, contact) = world.first_collision_on_motion(&a, &b).unwrap();
    let at = |t: f64| -> Joints { std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t) };
    assert!(
        !world.is_free(&at(t + 1e-3)) || !world.is_free(&at(t)),
        "{t}"
    );
    // Everything before is free (sampled finely).
    for k in 0..200 {
        assert!(world.is_free(&at(t * k as f64 / 200.0 * 0.999)), "{k}");
    }
    assert!(contact.to_string().starts_with("link "), "{contact}");
}

#[test]
fn padding_objects_and_allowed_contacts() {
    let scene = Scene::seed_cell();
    let mut world = CollisionWorld::new(&scene).unwrap();
    let q = scene.start.unwrap();
    let c = world.clearance(&q);
    assert!(c > 0.0);
    // Padding grows the spheres against objects (self-collision is not padded).
    assert!(world.clone().with_padding(c * 0.5).is_free(&q));
    let padded = world.clone().with_padding(0.2);
    assert!(!padded.is_free(&q) && padded.clearance(&q) < 0.0);
    assert!(world.clone().with_padding(0.01).clearance(&q) <= c);
    // A perception obstacle right at the TCP.
    let tcp = evade_kinematics::Arm::new(RobotModel::ur3(), scene.robot.tcp)
        .fk(&q)
        .translation;
    world
        .add_object(Object::new(
            "seen",
            Shape::Sphere { radius: 0.01 },
            Pose::from_translation(tcp),
        ))
        .unwrap();
    let contact = world.check(&q).unwrap();
    assert_eq!(contact.to_string(), "link tool0 with object `seen`");
    assert!(
        world
            .add_object(Object::new(
                "seen",
                Shape::Sphere { radius: 0.01 },
                Pose::IDENTITY
            ))
            .is_err()
    );
    world.allow_contact("tool0", "seen").unwrap();
    assert!(world.is_free(&q));
    assert!(world.remove_object("seen") && !world.remove_object("seen"));
    // Non-finite joints are never free.
    assert!(!world.is_free(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert_eq!(
        world.check(&[f64::INFINITY; 6]).unwrap().kind,
        ContactKind::InvalidJoints
    );
    assert!(!world.motion_free(&q, &[f64::NAN; 6]));
    // Without the base–table allowance the base touches the table everywhere (raised to the
    // base's bottom: in the seed cell it is 1 cm below, out of reach of the tight model).
    let mut strict = scene.clone();
    strict.allowed_contacts.clear();
    if let Some(table) = strict.objects.iter_mut().find(|o| o.name == "table") {
        table.pose.translation.z += 0.01;
    }
    let strict = CollisionWorld::new(&strict).unwrap();
    assert_eq!(
        strict.check(&q).unwrap().to_string(),
        "link base_link with object `table`"
    );
    // Unknown names in allowed contacts are errors.
    let mut bad = scene.clone();
    bad.allowed_contacts.push(("elbow".into(), "table".into()));
    assert!(
        CollisionWorld::new(&bad)
            .unwrap_err()
            .to_string()
            .contains("elbow")
    );
}

#[test]
fn world_is_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<CollisionWorld>();
}

/// `nearest` names the pair whose signed distance is the clearance: recomputed by brute
/// force from the posed spheres and the objects' exact distances, it is the smallest of
/// that pair's and equals `clearance` (negative, the penetration depth, when colliding).
#[test]
fn nearest_names_the_pair_of_least_distance() {
    let scene = busy_cell();
    let world = CollisionWorld::new(&scene).unwrap();
    let body = world.body().clone();
    let mut rng = StdRng::seed_from_u64(8);
    let (mut colliding, mut free) = (0, 0);
    for _ in 0..400 {
        let q = random_q(&mut rng);
        let near = world.nearest(&q).expect("the cell has objects");
        let c = world.clearance(&q);
        assert!((near.distance - c).abs() < 1e-12, "{q:?}: {near:?} vs {c}");
        let spheres = body.spheres_at(&q);
        let link = body.link_index(&near.contact.link).unwrap();
        let brute = match near.contact.kind {
            ContactKind::Object => {
                let o = scene
                    .objects
                    .iter()
                    .find(|o| o.name == near.contact.other)
                    .unwrap();
                spheres
                    .iter()
                    .filter(|s| s.link == link)
                    .map(|s| o.signed_distance(s.center) - s.radius)
                    .fold(f64::INFINITY, f64::min)
            }
            ContactKind::Link => {
                let other = body.link_index(&near.contact.other).unwrap();
                let mut d = f64::INFINITY;
                for a in spheres.iter().filter(|s| s.link == link) {
                    for b in spheres.iter().filter(|s| s.link == other) {
                        d = d.min(a.center.distance(b.center) - a.radius - b.radius);
                    }
                }
                d
            }
            ref k => panic!("{k:?}"),
        };
        assert!(
            (brute - near.distance).abs() < 1e-9,
            "{q:?}: {near} but brute force {brute}"
        );
        assert_eq!(near.distance > 0.0, world.is_free(&q), "{q:?}: {near}");
        if near.distance < 0.0 {
            colliding += 1;
            assert!(near.to_string().contains("penetration"), "{near}");
        } else {
            free += 1;
        }
    }
    assert!(
        colliding > 40 && free > 40,
        "colliding {colliding}, free {free}"
    );
    assert!(world.nearest(&[f64::NAN; 6]).is_none());
}

/// A MotionBenchMaker scene of the repository's sample (rotated boxes around the UR5 +
/// Robotiq) as a scene of the embedded robot.
fn motionbenchmaker_scene(set: &str) -> Scene {
    let ps = evade_geometry::moveit::read_planning_scene(&crate::data(&format!(
        "motionbenchmaker/{set}/scene0001.yaml"
    )))
    .unwrap();
    let robot = evade_geometry::RobotSpec {
        urdf: Some(evade_geometry::UrdfSource::Builtin(
            &evade_geometry::robots::UR5_ROBOTIQ85,
        )),
        ..evade_geometry::RobotSpec::ur(RobotModel::builtin("ur5").unwrap())
    };
    ps.to_scene(robot).unwrap()
}

/// The checker's verdicts pinned to the dense validator's exact primitives (which share no
/// code with the checker's bounding hierarchy) on random configurations and segments: the
/// same verdict for every state, and a certified segment never contradicted.
fn check_against_dense(scene: &Scene, seed: u64, states: usize, segments: usize) {
    let world = CollisionWorld::new(scene).unwrap();
    let dense = DenseValidator::new(scene).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut free, mut hit) = (0, 0);
    for _ in 0..states {
        let q = random_q(&mut rng);
        let fast = world.is_free(&q);
        let slow = dense.check_state(&q);
        assert_eq!(fast, slow.is_none(), "{q:?}: fast {fast}, dense {slow:?}");
        assert_eq!(world.clearance(&q) > 0.0, fast, "{q:?}");
        if fast { free += 1 } else { hit += 1 }
    }
    assert!(
        free > states / 40 && hit > states / 40,
        "free {free}, colliding {hit}"
    );
    let (mut certified, mut refused, mut tries) = (0, 0, 0);
    while certified + refused < segments && tries < 100_000 {
        tries += 1;
        let a = random_q(&mut rng);
        if !world.is_free(&a) {
            continue;
        }
        let reach = [0.1, 0.5, 1.5][(certified + refused) % 3];
        let b: Joints = std::array::from_fn(|j| a[j] + rng.random_range(-reach..reach));
        let free = world.motion_free(&a, &b);
        assert_eq!(free, world.first_collision_on_motion(&a, &b).is_none());
        if free {
            certified += 1;
            let d = dense.validate_path(&[a, b], 2e-3);
            assert!(
                d.is_ok(),
                "certified free {a:?} → {b:?} but dense finds {d:?}"
            );
        } else {
            refused += 1;
        }
    }
    assert!(
        certified > segments / 10 && refused > segments / 10,
        "certified {certified}, refused {refused}"
    );
}

#[test]
fn motionbenchmaker_scenes_agree_with_the_dense_validator() {
    for (k, set) in ["cage_ur5", "bookshelf_thin_ur5", "table_pick_ur5"]
        .iter()
        .enumerate()
    {
        check_against_dense(&motionbenchmaker_scene(set), 40 + k as u64, 600, 60);
    }
}

/// A cell cluttered with 150 small rotated boxes and spheres (in a shell around the arm)
/// besides the busy cell's shapes.
#[test]
fn scenes_of_more_than_64_objects_agree_with_the_dense_validator() {
    let mut scene = busy_cell();
    let mut rng = StdRng::seed_from_u64(12);
    for i in 0..150 {
        // A shell 0.35–0.9 m from the base: the arm reaches into it in some configurations.
        let direction = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(0.0..1.0),
        )
        .normalize_or(DVec3::Z);
        let centre = direction * rng.random_range(0.35..0.9);
        let shape = if i % 2 == 0 {
            Shape::Sphere {
                radius: rng.random_range(0.005..0.015),
            }
        } else {
            Shape::Box {
                size: DVec3::new(0.015, 0.02, 0.025),
            }
        };
        let pose = Pose::from_ur([centre.x, centre.y, centre.z, 0.3, -0.2, 0.1]);
        scene
            .objects
            .push(Object::new(format!("clutter{i}"), shape, pose));
    }
    check_against_dense(&scene, 13, 1000, 45);
}

/// Removing objects and allowing contacts keep the checker's per-object data in step: the
/// verdicts still match a world built afresh from the remaining objects and allowances.
#[test]
fn removing_objects_and_allowing_contacts_keep_the_checker_consistent() {
    let scene = motionbenchmaker_scene("bookshelf_thin_ur5");
    let mut world = CollisionWorld::new(&scene).unwrap();
    let names: Vec<String> = scene.objects.iter().map(|o| o.name.clone()).collect();
    let mut kept = scene.clone();
    for name in names.iter().step_by(3) {
        assert!(world.remove_object(name));
        kept.objects.retain(|o| &o.name != name);
    }
    let link = world.body().link_name(3).to_string();
    let other = kept.objects[1].name.clone();
    world.allow_contact(&link, &other).unwrap();
    kept.allowed_contacts.push((link, other));
    let fresh = CollisionWorld::new(&kept).unwrap();
    let mut rng = StdRng::seed_from_u64(14);
    for _ in 0..1500 {
        let q = random_q(&mut rng);
        assert_eq!(world.is_free(&q), fresh.is_free(&q), "{q:?}");
    }
}

/// The batched screens (eight configurations in vector lanes, single precision) agree with
/// the exact checker for every configuration they sample — a screened-free configuration is
/// free, and one with more clearance than the screen's margin (a few ulps of single precision
/// by a wide factor) is screened free —, singly, in batches of every length, and along
/// segments: on every object kind (the busy cell's points, voxels, capsule and sphere),
/// rotated boxes (MotionBenchMaker, URDF robot), both UR sphere covers, with padding and
/// allowed contacts.
#[test]
fn batched_screens_agree_with_the_exact_checker() {
    let mut tight = busy_cell();
    tight.robot.collision = evade_geometry::CollisionModel::Tight;
    let mut padded = busy_cell();
    padded
        .allowed_contacts
        .push(("wrist_3_link".into(), "cloud".into()));
    let scenes = [
        (busy_cell(), 0.0),
        (padded, 0.02),
        (tight, 0.0),
        (motionbenchmaker_scene("cage_ur5"), 0.0),
        (motionbenchmaker_scene("bookshelf_thin_ur5"), 0.01),
    ];
    let margin = 10.0 * evade_geometry::world::SCREEN_MARGIN;
    for (k, (scene, padding)) in scenes.iter().enumerate() {
        let world = CollisionWorld::new(scene).unwrap().with_padding(*padding);
        // Exact verdict, and whether it is clear of the screen's margin.
        let exact = |q: &Joints| (world.is_free(q), world.clearance(q).abs() > margin);
        let agrees = |screened: bool, (free, clear): (bool, bool)| {
            if screened { free } else { !free || !clear }
        };
        let mut rng = StdRng::seed_from_u64(70 + k as u64);
        let qs: Vec<Joints> = (0..800).map(|_| random_q(&mut rng)).collect();
        let verdicts: Vec<(bool, bool)> = qs.iter().map(exact).collect();
        let free = verdicts.iter().filter(|v| v.0).count();
        assert!(free > 40 && free < 760, "scene {k}: {free} of 800 free");
        let mut screened_free = 0;
        for (q, &v) in qs.iter().zip(&verdicts) {
            let s = world.all_free(&[*q]);
            assert!(agrees(s, v), "scene {k}: {q:?} screened {s}, exact {v:?}");
            screened_free += usize::from(s);
        }
        assert!(
            screened_free + 5 >= free,
            "scene {k}: {screened_free} of {free} free screened free"
        );
        // Batches of 1–13 configurations: free only if every one is.
        let mut i = 0;
        while i < qs.len() {
            let n = 1 + (i % 13);
            let end = (i + n).min(qs.len());
            let part = &verdicts[i..end];
            let v = (part.iter().all(|v| v.0), part.iter().all(|v| v.1));
            let s = world.all_free(&qs[i..end]);
            assert!(
                agrees(s, v),
                "scene {k}: batch at {i}: screened {s}, exact {v:?}"
            );
            i = end;
        }
        // Segments from free configurations: the screen is the conjunction of the exact
        // checks at its sample points.
        let (mut passed, mut refused) = (0, 0);
        for (a, _) in qs.iter().zip(&verdicts).filter(|(_, v)| v.0).take(60) {
            let reach = [0.05, 0.4, 1.5][(passed + refused) % 3];
            let b: Joints = std::array::from_fn(|j| a[j] + rng.random_range(-reach..reach));
            let resolution = [0.01, 0.05, 0.2][(passed + refused) % 3];
            let d = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f64>()
                .sqrt();
            let n = ((d / resolution).ceil() as usize).max(1);
            let samples: Vec<(bool, bool)> = (1..=n)
                .map(|s| {
                    let t = s as f64 / n as f64;
                    exact(&std::array::from_fn(|j| a[j] + (b[j] - a[j]) * t))
                })
                .collect();
            let v = (samples.iter().all(|v| v.0), samples.iter().all(|v| v.1));
            let got = world.motion_free_sampled(a, &b, resolution);
            assert!(
                agrees(got, v),
                "scene {k}: {a:?} → {b:?} at {resolution}: {got}, {v:?}"
            );
            if got { passed += 1 } else { refused += 1 }
        }
        assert!(
            passed > 5 && refused > 5,
            "scene {k}: {passed} passed, {refused} refused"
        );
    }
}
