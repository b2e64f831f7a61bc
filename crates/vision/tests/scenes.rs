//! The pipeline on frames of the simulated camera (rendered here, noise on, never committed):
//! the seed's validation layouts and random layouts.

use evade_camera::scenario::{
    RandomSceneParams, default_camera, random_scene, render_scene, validation_1, validation_2,
    validation_3,
};
use evade_camera::{DepthFamily, Frame, RenderOptions};
use evade_geometry::Scene;
use evade_kinematics::Joints;
use evade_vision::score::{ScoreConfig, TruthItem, score_frame};
use evade_vision::{
    ObstacleLabel, Perception, PerceptionConfig, PreparedFrame, perceive, robot_spheres,
    static_boxes,
};
use glam::DVec3;

fn render(scene: &Scene, q: &Joints, seed: u64) -> Frame {
    let camera = default_camera(true);
    render_scene(
        "test",
        Some(seed),
        scene,
        q,
        &camera,
        &RenderOptions::kinect_v2(seed),
    )
    .0
}

fn run(scene: &Scene, q: &Joints, frame: &Frame, labels: bool) -> Perception {
    let body = scene.robot.body().expect("robot body");
    let spheres = robot_spheres(&body, q);
    let mut prepared = PreparedFrame::new(frame, None).expect("frame");
    if !labels {
        prepared.labels = None;
    }
    let cfg = PerceptionConfig {
        static_boxes: static_boxes(&scene.objects),
        ..PerceptionConfig::default()
    };
    perceive(&prepared.view(), &spheres, &cfg).expect("perceive")
}

/// Known cylinders within 1 cm (centre, diameter, height); every unknown object ≥ 95 %
/// covered; no obstacle near no object; as many obstacles as objects at most.
fn check(scene: &Scene, p: &Perception, what: &str) {
    let truth = truth_items(scene);
    check_items(&truth, DVec3::ZERO, 1.0, p, what)
}

/// Every object of `scene`, each scored however much of it is visible.
fn truth_items(scene: &Scene) -> Vec<TruthItem<'_>> {
    scene
        .objects
        .iter()
        .map(|object| TruthItem {
            object,
            visible_pixels: None,
        })
        .collect()
}

/// As [`check`], for objects whose visible pixel counts are known (the too hidden ones are
/// not measured), seen from `viewpoint` with focal length `fx`.
fn check_items(truth: &[TruthItem], viewpoint: DVec3, fx: f64, p: &Perception, what: &str) {
    check_items_pieces(truth, viewpoint, fx, p, what, 0)
}

/// As [`check_items`], allowing `extra_pieces` more obstacles than objects (an object seen in
/// pieces, none of them far from it).
fn check_items_pieces(
    truth: &[TruthItem],
    viewpoint: DVec3,
    fx: f64,
    p: &Perception,
    what: &str,
    extra_pieces: usize,
) {
    let cfg = ScoreConfig::default();
    let obstacles = &p.obstacles.obstacles;
    let s = score_frame(truth, obstacles, viewpoint, fx, &cfg);
    for k in &s.known {
        eprintln!(
            "{what}: {}: centre error {:?} m, diameter error {:?} m, height error {:?} m",
            k.name, k.centre_error, k.diameter_error, k.height_error
        );
        assert!(
            k.within(cfg.known_tolerance),
            "{what}: {} not within 1 cm: {k:?} in {obstacles:#?}",
            k.name
        );
    }
    for u in &s.unknown {
        eprintln!(
            "{what}: {}: {:.1} % of its volume inside obstacles",
            u.name,
            100.0 * u.coverage
        );
        assert!(
            u.coverage >= cfg.min_coverage,
            "{what}: unknown {} only {:.1} % covered",
            u.name,
            100.0 * u.coverage
        );
    }
    assert!(
        s.false_obstacles.is_empty(),
        "{what}: obstacles where there is none: {:?}",
        s.false_obstacles
            .iter()
            .map(|&i| &obstacles[i])
            .collect::<Vec<_>>()
    );
    assert!(
        s.obstacles <= s.objects + extra_pieces,
        "{what}: {} obstacles for {} objects: {obstacles:#?}",
        s.obstacles,
        s.objects
    );
}

#[test]
fn validation_1_has_no_obstacles() {
    let scene = validation_1();
    let q = scene.start.expect("start");
    let frame = render(&scene, &q, 11);
    for labels in [true, false] {
        let p = run(&scene, &q, &frame, labels);
        assert!(
            p.obstacles.obstacles.is_empty(),
            "labels {labels}: {:#?}",
            p.obstacles
        );
    }
}

#[test]
fn validation_2_with_labels_and_without() {
    let scene = validation_2();
    let q = scene.start.expect("start");
    let frame = render(&scene, &q, 12);
    check(
        &scene,
        &run(&scene, &q, &frame, true),
        "validation-2 labels",
    );
    check(
        &scene,
        &run(&scene, &q, &frame, false),
        "validation-2 label-free",
    );
}

#[test]
fn validation_3_unknown_object_is_an_obstacle() {
    let scene = validation_3();
    let q = scene.start.expect("start");
    let frame = render(&scene, &q, 13);
    for (labels, what) in [
        (true, "validation-3 labels"),
        (false, "validation-3 label-free"),
    ] {
        let p = run(&scene, &q, &frame, labels);
        check(&scene, &p, what);
        assert!(
            p.obstacles
                .obstacles
                .iter()
                .any(|o| o.label == ObstacleLabel::Unknown),
            "{what}: the unknown box is not an obstacle"
        );
    }
}

#[test]
fn random_layouts_with_labels() {
    for seed in 1..=6u64 {
        check_random_layout(seed, true);
    }
}

/// The pipeline on the random layout of scene seed `seed` (half resolution), with the true
/// labels or label-free: the checks of [`check_items`] on the objects it can measure.
fn check_random_layout(seed: u64, labels: bool) {
    check_random_layout_relabelled(seed, labels, |_| {});
}

/// As [`check_random_layout`], with `relabel` editing the true label image
/// first (a segmenter's mistakes).
fn check_random_layout_relabelled(
    seed: u64,
    labels: bool,
    relabel: impl Fn(&mut evade_camera::LabelImage),
) {
    check_random_layout_sensed(seed, labels, relabel, |_| {}, 0);
}

/// As [`check_random_layout_relabelled`], with `sense` editing the sensor model first.
fn check_random_layout_sensed(
    seed: u64,
    labels: bool,
    relabel: impl Fn(&mut evade_camera::LabelImage),
    sense: impl Fn(&mut RenderOptions),
    extra_pieces: usize,
) {
    let params = RandomSceneParams {
        half: true,
        ..RandomSceneParams::default()
    };
    let mut s = random_scene(seed, &params);
    sense(&mut s.options);
    let (mut frame, truth) = render_scene(
        "random",
        Some(seed),
        &s.scene,
        &s.joints,
        &s.camera,
        &s.options,
    );
    if let Some(l) = frame.labels.as_mut() {
        relabel(l);
    }
    // Objects the camera barely sees (hidden behind others) cannot be measured: the score
    // leaves out those under a third of their unoccluded pixel count.
    let items: Vec<TruthItem> = s
        .scene
        .objects
        .iter()
        .map(|object| TruthItem {
            object,
            visible_pixels: truth
                .objects
                .iter()
                .find(|t| t.name == object.name)
                .map(|t| t.visible_pixels),
        })
        .collect();
    let p = run(&s.scene, &s.joints, &frame, labels);
    check_items_pieces(
        &items,
        s.camera.base_from_camera.translation,
        s.camera.fx,
        &p,
        &format!("random {seed}, labels {labels}"),
        extra_pieces,
    );
}

/// An active-stereo depth sensor (RealSense-like: 5 cm baseline, disparity quantised to a
/// fifth of a pixel) errs by centimetres at the wall, 1.9 m away: patches of the wall
/// measured in front of it were phantom obstacles (36 in 24 randomised frames) until each
/// frame measured its own depth noise behind the static cell. The stereo holes beside
/// foreground edges may cut an object in two (one extra piece per frame allowed); every
/// obstacle must still lie at an object.
#[test]
fn stereo_depth_makes_no_phantom_obstacles_at_the_wall() {
    for seed in 1..=4u64 {
        check_random_layout_sensed(
            seed,
            true,
            |_| {},
            |o| {
                if let Some(n) = o.noise.as_mut() {
                    n.depth_sigma_at_1m = 0.001;
                    n.family = DepthFamily::Stereo {
                        baseline: 0.05,
                        subpixel: 0.2,
                    };
                }
            },
            1,
        );
    }
}

#[test]
fn calibrate_recovers_the_camera_pose() {
    let scene = validation_1();
    let q = scene.start.expect("start");
    let frame = render(&scene, &q, 21);
    let truth = frame.camera.base_from_camera;
    let prepared = PreparedFrame::new(&frame, None).expect("frame");
    let cloud = evade_vision::OrganisedCloud::from_depth(
        &prepared.camera,
        &prepared.depth,
        prepared.depth_scale,
        6.0,
    )
    .expect("cloud");
    let model = evade_vision::robot_surfaces(&scene.robot, &q);
    let nudge = evade_kinematics::Pose::new(
        evade_kinematics::rotation_from_rotvec(DVec3::new(0.005, -0.01, 0.008)),
        DVec3::new(0.02, -0.015, 0.01),
    );
    let initial = nudge * truth;
    let cal = evade_vision::calibrate(
        &cloud,
        None,
        &model,
        initial,
        &evade_vision::CalibrationConfig::default(),
    )
    .expect("calibrate");
    let (dt, dr) = cal.base_from_camera.distance(&truth);
    let (t0, r0) = initial.distance(&truth);
    eprintln!(
        "calibration: start off {t0:.4} m {r0:.4} rad → {dt:.4} m {dr:.4} rad, rms {:.4} → {:.4} m, {} inliers, {} iterations",
        cal.rms_before, cal.rms_after, cal.inliers, cal.iterations
    );
    assert!(dt < 0.005 && dr < 0.005, "{cal:?}");
    assert!(cal.rms_after < cal.rms_before);
}

#[test]
fn unregistered_depth_is_resampled_onto_the_depth_grid() {
    let scene = validation_2();
    let q = scene.start.expect("start");
    let frame = render(&scene, &q, 31);
    let mut unregistered = frame.clone();
    let c = &frame.camera;
    unregistered.camera.depth_sensor = Some(evade_camera::DepthSensor {
        width: c.width,
        height: c.height,
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        color_from_depth: evade_kinematics::Pose::IDENTITY,
        distortion: None,
    });
    let a = PreparedFrame::new(&frame, None).expect("registered");
    let b = PreparedFrame::new(&unregistered, None).expect("unregistered");
    let mut same = 0;
    let mut valid = 0;
    for (i, &d) in frame.depth.data.iter().enumerate() {
        if d != 0 {
            valid += 1;
            if a.rgb[3 * i..3 * i + 3] == b.rgb[3 * i..3 * i + 3]
                && a.labels.as_ref().unwrap()[i] == b.labels.as_ref().unwrap()[i]
            {
                same += 1;
            }
        }
    }
    assert_eq!(same, valid);
    check(
        &scene,
        &run_prepared(&scene, &q, &b),
        "validation-2 unregistered",
    );
}

fn run_prepared(scene: &Scene, q: &Joints, prepared: &PreparedFrame) -> Perception {
    let body = scene.robot.body().expect("robot body");
    let cfg = PerceptionConfig {
        static_boxes: static_boxes(&scene.objects),
        ..PerceptionConfig::default()
    };
    perceive(&prepared.view(), &robot_spheres(&body, q), &cfg).expect("perceive")
}

/// Validation 2 with a second orange cylinder 1 cm beside the first: one instance of one
/// class holds two objects, and one cylinder fitted across both would cover neither.
#[test]
fn touching_cylinders_of_one_class_are_two_obstacles() {
    let mut scene = validation_2();
    let first = scene
        .objects
        .iter()
        .find(|o| o.label.as_deref() == Some("obj1"))
        .expect("obj1")
        .clone();
    let mut second = first.clone();
    second.name = "second_orange_cylinder".into();
    second.pose.translation.x += 0.17;
    scene.objects.push(second);
    let q = scene.start.expect("start");
    let frame = render(&scene, &q, 14);
    for (labels, what) in [(true, "touching labels"), (false, "touching label-free")] {
        let p = run(&scene, &q, &frame, labels);
        check(&scene, &p, what);
        let orange = p
            .obstacles
            .obstacles
            .iter()
            .filter(|o| o.label == ObstacleLabel::Obj1)
            .count();
        assert_eq!(orange, 2, "{what}: {:#?}", p.obstacles);
    }
}

/// The indices of the pixels of `class` in `labels`, and their extent `(x0, x1, y0, y1)`
/// (inclusive); there must be more than `at_least` of them (the object is visible).
fn pixels_of(
    labels: &evade_camera::LabelImage,
    class: u8,
    at_least: usize,
) -> (Vec<usize>, (usize, usize, usize, usize)) {
    let w = labels.width as usize;
    let pixels: Vec<usize> = (0..labels.data.len())
        .filter(|&i| labels.data[i] == class)
        .collect();
    assert!(
        pixels.len() > at_least,
        "class {class} barely visible: {} pixels",
        pixels.len()
    );
    let extent = pixels
        .iter()
        .fold((usize::MAX, 0, usize::MAX, 0), |(x0, x1, y0, y1), &i| {
            (x0.min(i % w), x1.max(i % w), y0.min(i / w), y1.max(i / w))
        });
    (pixels, extent)
}

/// An unknown box standing on the table (its bottom at the table top, z = −0.01).
fn unknown_box(name: &str, size: DVec3, x: f64, y: f64, color: [u8; 3]) -> evade_geometry::Object {
    evade_geometry::Object {
        name: name.into(),
        shape: evade_geometry::Shape::Box { size },
        pose: evade_kinematics::Pose::from_translation(DVec3::new(x, y, -0.01 + size.z / 2.0)),
        label: Some("unknown".into()),
        color: Some(color),
    }
}

/// Validation 2 with the left half of the mahogany cylinder's pixels labelled as the orange
/// one (a segmenter's mistake): the two fits interpenetrate, so they are one object, and its
/// size says which.
#[test]
fn one_cylinder_labelled_with_two_classes_is_one_obstacle() {
    let (scene, q, frame, _) = validation_2_relabelling_obj2(|u, (lo, hi)| u < (lo + hi) / 2);
    let p = run(&scene, &q, &frame, true);
    check(&scene, &p, "split labels");
}

/// Validation 2 (seed 15) with the mahogany cylinder's pixels in columns `u` where
/// `relabel(u, (first column, last column))` labelled as the orange one; also its true pixels.
fn validation_2_relabelling_obj2(
    relabel: impl Fn(usize, (usize, usize)) -> bool,
) -> (Scene, Joints, Frame, Vec<usize>) {
    let scene = validation_2();
    let q = scene.start.expect("start");
    let mut frame = render(&scene, &q, 15);
    let labels = frame.labels.as_mut().expect("labels");
    let w = labels.width as usize;
    let (obj2, (lo, hi, _, _)) = pixels_of(labels, 2, 200);
    for &i in &obj2 {
        if relabel(i % w, (lo, hi)) {
            labels.data[i] = 1;
        }
    }
    (scene, q, frame, obj2)
}

/// A flat box (4 cm high, 15 cm deep) seen almost edge-on: frame 141 of the 200 random
/// layouts (`evade sim dataset --seed 11`). Its top edge, not its cells' averages, casts the
/// shadow over its hidden back, so the back's top layer is covered too (87 % covered
/// without).
#[test]
fn a_flat_box_seen_edge_on_is_covered() {
    let seed = evade_camera::dataset::frame_seed(11, 141);
    check_random_layout(seed, true);
    check_random_layout(seed, false);
}

/// An unknown box next to the arm whose pixels near the robot's are labelled robot (what the
/// shipped segmenter did on frame 196 of the 200 random layouts: a fifth of the box). Only
/// robot-labelled points close to the robot's own model are dropped, so the box stays
/// covered.
#[test]
fn an_unknown_object_next_to_the_arm_partly_labelled_robot_is_covered() {
    let seed = evade_camera::dataset::frame_seed(11, 196);
    check_random_layout_relabelled(seed, true, |labels| {
        let (w, h) = (labels.width as usize, labels.height as usize);
        let (robot, unknown) = (4u8, 7u8);
        let near_robot = |i: usize| {
            let (u, v) = ((i % w) as isize, (i / w) as isize);
            (-20..=20isize).any(|dv| {
                (-20..=20isize).any(|du| {
                    let (uu, vv) = (u + du, v + dv);
                    uu >= 0
                        && vv >= 0
                        && (uu as usize) < w
                        && (vv as usize) < h
                        && labels.data[vv as usize * w + uu as usize] == robot
                })
            })
        };
        let bled: Vec<usize> = (0..w * h)
            .filter(|&i| labels.data[i] == unknown && near_robot(i))
            .collect();
        assert!(bled.len() > 300, "{} pixels relabelled", bled.len());
        for i in bled {
            labels.data[i] = robot;
        }
    });
}

/// Validation 2 with every pixel of the mahogany cylinder labelled as the orange one (a
/// segmenter fooled by dim light): its size rules obj1 out, so it is reported, and its pixels
/// classed, as obj2.
#[test]
fn a_known_object_labelled_as_the_other_is_classed_by_its_size() {
    let (scene, q, frame, obj2) = validation_2_relabelling_obj2(|_, _| true);
    let p = run(&scene, &q, &frame, true);
    check(&scene, &p, "obj2 labelled obj1");
    let classed = obj2.iter().filter(|&&i| p.pixel_classes[i] == 2).count();
    assert!(
        classed * 100 >= obj2.len() * 99,
        "{classed} of the {} obj2 pixels classed obj2",
        obj2.len()
    );
}

/// Validation 2 with an unknown box standing mostly behind the orange cylinder: its visible
/// part ends at the cylinder's edge, so it may go on behind the cylinder, and the hidden rest
/// of it must be inside its obstacle too.
#[test]
fn an_unknown_object_partly_behind_another_is_covered() {
    let mut scene = validation_2();
    scene.objects.push(unknown_box(
        "hidden_box",
        DVec3::new(0.12, 0.08, 0.15),
        -0.10,
        0.16,
        [40, 160, 90],
    ));
    let q = scene.start.expect("start");
    let frame = render(&scene, &q, 16);
    for (labels, what) in [(true, "behind labels"), (false, "behind label-free")] {
        let p = run(&scene, &q, &frame, labels);
        check(&scene, &p, what);
    }
}

/// Validation 2 with an unknown box in the open, a thin strip of whose pixels is labelled as
/// the mahogany class (a segmenter's mistake seen on a random layout): the strip is fitted as
/// an obj2 cylinder of the class's prior radius inside the box, and the box must still be
/// covered as a whole, not with a hole (and no shadow) where that cylinder is (69 % covered
/// when the cylinder absorbed the box's cells).
#[test]
fn a_known_speck_inside_an_unknown_object_does_not_cut_it() {
    let mut scene = validation_2();
    scene.objects.push(unknown_box(
        "speckled_box",
        DVec3::splat(0.12),
        0.20,
        0.45,
        [150, 60, 150],
    ));
    let q = scene.start.expect("start");
    let mut frame = render(&scene, &q, 17);
    let labels = frame.labels.as_mut().expect("labels");
    let w = labels.width as usize;
    let (_, (x0, x1, y0, y1)) = pixels_of(labels, 7, 1000);
    // A strip 6 pixels wide over the box's whole height, a third of the way into its
    // silhouette, labelled obj2.
    let cx = x0 + (x1 - x0) / 3;
    let mut speck = 0;
    for y in y0..=y1 {
        for x in cx - 3..cx + 3 {
            if labels.data[y * w + x] == 7 {
                labels.data[y * w + x] = 2;
                speck += 1;
            }
        }
    }
    assert!(speck >= 60, "strip of {speck} pixels");
    let p = run(&scene, &q, &frame, true);
    assert!(
        p.obstacles
            .obstacles
            .iter()
            .any(|o| o.label == ObstacleLabel::Obj2 && o.points < 1000),
        "the strip is fitted as a small obj2 cylinder: {:#?}",
        p.obstacles
    );
    // The strip adds obstacles (its cylinder, its own few unknown cells), so not `check`'s
    // one obstacle per object: coverage and no false obstacles.
    let truth = truth_items(&scene);
    let s = score_frame(
        &truth,
        &p.obstacles.obstacles,
        DVec3::ZERO,
        1.0,
        &ScoreConfig::default(),
    );
    let boxed = s
        .unknown
        .iter()
        .find(|u| u.name == "speckled_box")
        .expect("the box is scored");
    assert!(
        boxed.coverage >= 0.95,
        "speckled box only {:.1} % covered: {:#?}",
        100.0 * boxed.coverage,
        p.obstacles
    );
    assert!(s.false_obstacles.is_empty(), "{:?}", s.false_obstacles);
}
