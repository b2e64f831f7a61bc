//! The renderer against the geometry it draws: back-projected noise-free depth lies on the true
//! surfaces, every labelled pixel sees a primitive of its class, the validation scenes show what
//! the seed says they show, and the sensor model behaves as documented.

use evade_camera::labels;
use evade_camera::render::{NO_PRIMITIVE, Primitive, Solid, render_with_ids};
use evade_camera::scenario::{
    self, RandomSceneParams, default_camera, random_scene, render_scene, scene_primitives,
};
use evade_camera::{CameraInfo, RenderOptions, render};
use evade_geometry::{CollisionWorld, Scene};
use evade_kinematics::Pose;
use glam::DVec3;

fn distance_to(p: &Primitive, point_in_base: DVec3) -> f64 {
    p.solid
        .signed_distance(p.base_from_local.inverse().transform_point(point_in_base))
}

/// Renders `scene` at its start noise-free and checks, for every `step`-th pixel, that the
/// back-projected point is within `tolerance` of the primitive the pixel saw, and that the
/// label is that primitive's class.
fn check_scene(scene: &Scene, camera: &CameraInfo, step: usize, tolerance: f64) -> usize {
    let q = scene.start.unwrap_or([0.0; 6]);
    let primitives = scene_primitives(scene, &q);
    let rendered = render_with_ids(camera, &primitives, &RenderOptions::exact());
    let frame = &rendered.frame;
    let labels = frame.labels.as_ref().unwrap();
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for v in (0..camera.height).step_by(step) {
        for u in (0..camera.width).step_by(step) {
            let i = (v * camera.width + u) as usize;
            let id = rendered.primitive_ids[i];
            let label = labels.data[i];
            if id == NO_PRIMITIVE {
                assert_eq!(label, labels::BACKGROUND);
                assert_eq!(frame.depth.data[i], 0);
                continue;
            }
            let p = &primitives[id as usize];
            assert_eq!(label, p.class, "pixel {u},{v}");
            let Some(point) = frame.point_in_base(u, v) else {
                continue; // out of range
            };
            let d = distance_to(p, point).abs();
            worst = worst.max(d);
            assert!(
                d <= tolerance,
                "pixel {u},{v}: {d} m off the surface of {p:?}"
            );
            // Nothing is in front of it: no primitive contains the point half-way to it.
            let mid = (point + camera.base_from_camera.translation) * 0.5;
            assert!(primitives.iter().all(|q| distance_to(q, mid) > 0.0));
            checked += 1;
        }
    }
    assert!(worst <= tolerance);
    checked
}

#[test]
fn back_projected_depth_lies_on_the_surfaces() {
    let half = default_camera(true);
    for name in scenario::BUILTIN_SCENES {
        let scene = scenario::builtin_scene(name).unwrap();
        let n = check_scene(&scene, &half, 3, 0.002);
        assert!(n > 8_000, "{name}: only {n} pixels checked");
    }
    // Full resolution, a sparser sample.
    let n = check_scene(&scenario::validation_2(), &default_camera(false), 5, 0.002);
    assert!(n > 10_000);
}

#[test]
fn validation_scenes_show_what_the_seed_describes() {
    let camera = default_camera(true);
    let count = |name: &str| {
        let scene = scenario::builtin_scene(name).unwrap();
        let (_, truth) = render_scene(
            name,
            None,
            &scene,
            &scene.start.unwrap(),
            &camera,
            &RenderOptions::exact(),
        );
        truth
    };
    let v1 = count("validation-1");
    let v2 = count("validation-2");
    let v3 = count("validation-3");
    for t in [&v1, &v2, &v3] {
        assert!(
            t.class_pixels[labels::ROBOT as usize] > 2000,
            "{:?}",
            t.class_pixels
        );
        assert!(
            t.class_pixels[labels::TABLE as usize] > 2000,
            "{:?}",
            t.class_pixels
        );
        assert!(
            t.class_pixels[labels::WALL as usize] > 20_000,
            "{:?}",
            t.class_pixels
        );
    }
    assert_eq!(v1.class_pixels[labels::OBJ1 as usize], 0);
    assert_eq!(v1.class_pixels[labels::OBJ2 as usize], 0);
    assert!(v1.class_pixels[labels::ROBOT_BASE as usize] > 500);
    assert!(v2.class_pixels[labels::ROBOT_BASE as usize] > 500);
    assert!(v2.class_pixels[labels::OBJ1 as usize] > 2000);
    assert!(v2.class_pixels[labels::OBJ2 as usize] > 300);
    // Validation 3: the unknown object is seen, hides the base completely, and leaves the
    // cylinders in view.
    assert!(v3.class_pixels[labels::UNKNOWN as usize] > 2000);
    assert_eq!(v3.class_pixels[labels::ROBOT_BASE as usize], 0);
    assert!(v3.class_pixels[labels::OBJ1 as usize] > 1000);
    assert!(v3.class_pixels[labels::OBJ2 as usize] > 150);
}

#[test]
fn validation_starts_and_goals_are_collision_free_and_objects_rest_on_the_table() {
    for name in scenario::BUILTIN_SCENES {
        let scene = scenario::builtin_scene(name).unwrap();
        let world = CollisionWorld::new(&scene).unwrap();
        for q in [scene.start.unwrap(), scene.goal.unwrap()] {
            assert!(
                world.is_free(&q),
                "{name}: {q:?} collides: {:?}",
                world.check(&q)
            );
        }
        for o in &scene.objects {
            if matches!(o.label.as_deref(), Some("table" | "wall")) {
                continue;
            }
            // The lowest point of the object touches the table top (z = −0.01).
            let below = o.pose.translation - DVec3::new(0.0, 0.0, 1.0);
            let lowest = (0..=1000)
                .map(|k| below + DVec3::new(0.0, 0.0, f64::from(k) * 0.002))
                .find(|p| o.signed_distance(*p) <= 1e-3)
                .unwrap();
            assert!(
                (lowest.z + 0.01).abs() < 2.5e-3,
                "{name}/{}: rests at {}",
                o.name,
                lowest.z
            );
        }
    }
}

#[test]
fn noise_is_seeded_switchable_and_kinect_like() {
    // A flat wall 1.5 m in front of the camera, facing it.
    let camera = CameraInfo {
        width: 200,
        height: 150,
        fx: 200.0,
        fy: 200.0,
        cx: 99.5,
        cy: 74.5,
        ..CameraInfo::kinect_v2(Pose::IDENTITY)
    };
    let wall = Primitive {
        solid: Solid::Box {
            half: DVec3::new(2.0, 2.0, 0.01),
        },
        base_from_local: Pose::from_translation(DVec3::new(0.0, 0.0, 1.51)),
        color: [128, 128, 128],
        class: labels::WALL,
    };
    let exact = render(&camera, &[wall], &RenderOptions::exact());
    assert!(exact.depth.data.iter().all(|&d| d == 1500));
    let a = render(&camera, &[wall], &RenderOptions::kinect_v2(7));
    let b = render(&camera, &[wall], &RenderOptions::kinect_v2(7));
    let c = render(&camera, &[wall], &RenderOptions::kinect_v2(8));
    assert_eq!(a, b, "same seed, same frame");
    assert_ne!(a.depth.data, c.depth.data, "another seed, another frame");
    let valid: Vec<f64> = a
        .depth
        .data
        .iter()
        .filter(|&&d| d != 0)
        .map(|&d| f64::from(d) * 0.001)
        .collect();
    let missing = a.depth.data.len() - valid.len();
    assert!(
        missing > 0 && missing < a.depth.data.len() / 50,
        "{missing} missing"
    );
    let mean = valid.iter().sum::<f64>() / valid.len() as f64;
    let sigma = (valid.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / valid.len() as f64).sqrt();
    // σ = 1.5 mm · 1.5² ≈ 3.4 mm (plus 1 mm quantisation).
    assert!((mean - 1.5).abs() < 0.001, "{mean}");
    assert!(sigma > 0.0028 && sigma < 0.0042, "{sigma}");
    // Out of range: a wall at 5 m reads nothing, one at 0.3 m neither.
    for z in [5.0, 0.3] {
        let mut far = wall;
        far.solid = Solid::Box {
            half: DVec3::new(10.0, 10.0, 0.01),
        };
        far.base_from_local = Pose::from_translation(DVec3::new(0.0, 0.0, z + 0.01));
        let f = render(&camera, &[far], &RenderOptions::exact());
        assert!(f.depth.data.iter().all(|&d| d == 0), "{z}");
        assert!(f.labels.unwrap().data.iter().all(|&l| l == labels::WALL));
    }
}

#[test]
fn flying_pixels_appear_at_depth_edges_only() {
    let camera = CameraInfo {
        width: 160,
        height: 120,
        fx: 160.0,
        fy: 160.0,
        cx: 79.5,
        cy: 59.5,
        ..CameraInfo::kinect_v2(Pose::IDENTITY)
    };
    let back = Primitive {
        solid: Solid::Box {
            half: DVec3::new(3.0, 3.0, 0.01),
        },
        base_from_local: Pose::from_translation(DVec3::new(0.0, 0.0, 2.01)),
        color: [200, 200, 200],
        class: labels::WALL,
    };
    let front = Primitive {
        solid: Solid::Box {
            half: DVec3::new(0.2, 0.2, 0.2),
        },
        base_from_local: Pose::from_translation(DVec3::new(0.0, 0.0, 1.2)),
        color: [200, 0, 0],
        class: labels::UNKNOWN,
    };
    let mut options = RenderOptions::kinect_v2(3);
    if let Some(n) = options.noise.as_mut() {
        n.depth_sigma_at_1m = 0.0;
        n.dropout = 0.0;
    }
    let f = render(&camera, &[back, front], &options);
    let mut flying = 0;
    for (i, &d) in f.depth.data.iter().enumerate() {
        let z = f64::from(d) * 0.001;
        if d != 0 && (z - 1.0).abs() > 0.002 && (z - 2.0).abs() > 0.002 {
            flying += 1;
            assert!(z > 1.0 && z < 2.0, "flying pixel at {z}");
            // It borders the silhouette: its label differs from a neighbour's.
            let (u, v) = (i % 160, i / 160);
            let l = f.labels.as_ref().unwrap();
            let here = l.data[i];
            let edge = [
                (u.wrapping_sub(1), v),
                (u + 1, v),
                (u, v.wrapping_sub(1)),
                (u, v + 1),
            ]
            .into_iter()
            .filter(|&(x, y)| x < 160 && y < 120)
            .any(|(x, y)| l.data[y * 160 + x] != here);
            assert!(edge, "flying pixel away from an edge at {u},{v}");
        }
    }
    assert!(flying > 20, "{flying} flying pixels");
}

#[test]
fn random_scenes_are_seeded_and_valid() {
    let params = RandomSceneParams {
        half: true,
        ..RandomSceneParams::default()
    };
    let a = random_scene(11, &params);
    let b = random_scene(11, &params);
    assert_eq!(a.scene, b.scene);
    assert_eq!(a.joints, b.joints);
    let mut kinds = std::collections::BTreeSet::new();
    for seed in 0..40 {
        let s = random_scene(seed, &params);
        let world = CollisionWorld::new(&s.scene).unwrap();
        assert!(world.is_free(&s.joints), "seed {seed}");
        assert!(s.scene.objects.len() >= 2 && s.scene.objects.len() <= 2 + params.max_objects);
        for o in &s.scene.objects[2..] {
            kinds.insert(o.label.clone().unwrap());
            let p = o.pose.translation;
            assert!(
                p.x.abs() < 0.5 && p.y > 0.0 && p.y < 0.75,
                "{} at {p}",
                o.name
            );
        }
        assert_eq!((s.camera.width, s.camera.height), (960, 540));
    }
    assert_eq!(kinds.len(), 3, "{kinds:?}");
}

/// `truth.json` written by the renderer reads back; corrupt or invalid ones are errors that
/// name the file.
#[test]
fn truth_json_round_trips_and_bad_files_are_errors() {
    use evade_camera::scenario::{Truth, default_camera, render_scene, validation_3};
    let scene = validation_3();
    let q = scene.start.expect("start");
    let (_, truth) = render_scene(
        "validation-3",
        Some(1),
        &scene,
        &q,
        &default_camera(true),
        &evade_camera::RenderOptions::exact(),
    );
    let path = std::path::Path::new("frame/truth.json");
    let back = Truth::parse(truth.to_json().as_bytes(), path).expect("round trip");
    // Poses travel as rotation vectors: equal up to rounding.
    assert_eq!(back.joints, truth.joints);
    assert_eq!(back.class_pixels, truth.class_pixels);
    assert_eq!(back.objects.len(), truth.objects.len());
    for (b, t) in back.objects.iter().zip(&truth.objects) {
        assert_eq!(
            (&b.name, &b.shape, b.class_id),
            (&t.name, &t.shape, t.class_id)
        );
        assert!(b.pose.translation.distance(t.pose.translation) < 1e-12);
    }
    let text = truth.to_json();
    for (bad, want) in [
        (text[..text.len() / 2].to_string(), "EOF"),
        (
            text.replacen("\"radius\": 0.08", "\"radius\": -0.08", 1),
            "radius",
        ),
        ("{}".to_string(), "missing field"),
    ] {
        let err = Truth::parse(bad.as_bytes(), path).expect_err("invalid truth.json");
        let msg = err.to_string();
        assert!(
            msg.contains("frame/truth.json") && msg.contains(want),
            "{msg}"
        );
    }
}
