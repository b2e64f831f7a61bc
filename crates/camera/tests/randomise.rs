//! Domain randomisation: each switch changes the frames (and only what it owns), the same seed
//! and switches give the same frame, the switches off give the unrandomised frame, and the
//! labels always agree with the geometry `truth.json` and `camera.json` describe.

use evade_camera::Frame;
use evade_camera::RenderOptions;
use evade_camera::labels;
use evade_camera::randomise::Randomisation;
use evade_camera::scenario::{RandomSceneParams, Truth, random_scene, render_scene};

/// Frame `seed` of the generator with `randomise`, at a quarter of the Kinect's resolution.
fn frame(seed: u64, randomise: Randomisation) -> (Frame, Truth) {
    let params = RandomSceneParams {
        half: true,
        max_objects: 4,
        unknown_probability: 0.2,
        randomise,
        ..RandomSceneParams::default()
    };
    let s = random_scene(seed, &params);
    let camera = s.camera.half();
    render_scene(
        "random",
        Some(seed),
        &s.scene,
        &s.joints,
        &camera,
        &s.options,
    )
}

fn only(name: &str) -> Randomisation {
    Randomisation::parse(name).expect("a switch")
}

/// The geometry of a frame re-rendered exactly from its truth (objects, joints) and camera:
/// the labels it must have.
fn labels_from_truth(frame: &Frame, truth: &Truth) -> Vec<u8> {
    let mut scene = evade_camera::scenario::validation_1();
    scene.objects = truth.objects.iter().map(|o| o.object()).collect();
    let (exact, _) = render_scene(
        "check",
        None,
        &scene,
        &truth.joints,
        &frame.camera,
        &RenderOptions::exact(),
    );
    exact.labels.expect("labels").data
}

fn labels(f: &Frame) -> &[u8] {
    &f.labels.as_ref().expect("labels").data
}

#[test]
fn each_switch_changes_what_it_owns_and_labels_follow_the_geometry() {
    // Seeds whose scenes hold a known object (for the colours switch).
    for seed in [3u64, 8] {
        let (plain, plain_truth) = frame(seed, Randomisation::NONE);
        assert!(
            plain_truth
                .objects
                .iter()
                .any(|o| o.class_id == labels::OBJ1 || o.class_id == labels::OBJ2),
            "seed {seed} should hold a known object"
        );
        for name in Randomisation::NAMES {
            let (f, truth) = frame(seed, only(name));
            let colour_changed = f.color.data != plain.color.data;
            let depth_changed = f.depth.data != plain.depth.data;
            let labels_same = labels(&f) == labels(&plain);
            match name {
                // Paint, light, materials, textures: the picture, not the geometry.
                "colours" | "light" | "material" | "texture" => {
                    assert!(colour_changed, "{name}, seed {seed}: colour unchanged");
                    assert!(!depth_changed && labels_same, "{name}: geometry changed");
                    assert_eq!(f.camera, plain.camera, "{name}");
                }
                // The depth sensor: depth only.
                "depth" => {
                    assert!(depth_changed, "depth, seed {seed}: depth unchanged");
                    assert!(!colour_changed && labels_same, "depth: picture changed");
                }
                // The camera: where it looks from and its intrinsics.
                "camera" => {
                    assert_ne!(f.camera, plain.camera, "camera unchanged");
                    assert!(colour_changed && depth_changed, "camera: frame unchanged");
                }
                // Clutter: more unknown objects in the truth and in the labels.
                "clutter" => {
                    let distractors = truth
                        .objects
                        .iter()
                        .filter(|o| o.name.starts_with("distractor_"))
                        .count();
                    assert!(distractors >= 1, "clutter, seed {seed}: no distractor");
                    assert!(
                        distractors <= 5 && truth.objects.len() > plain_truth.objects.len(),
                        "{truth:?}"
                    );
                    assert!(
                        truth.class_pixels[labels::UNKNOWN as usize]
                            > plain_truth.class_pixels[labels::UNKNOWN as usize],
                        "clutter, seed {seed}: no more unknown pixels"
                    );
                }
                other => panic!("a switch without a check: {other}"),
            }
            assert_eq!(
                labels(&f),
                labels_from_truth(&f, &truth).as_slice(),
                "{name}, seed {seed}: labels disagree with truth.json and camera.json"
            );
        }
        // Everything at once: labels still the geometry's.
        let (f, truth) = frame(seed, Randomisation::ALL);
        assert_eq!(labels(&f), labels_from_truth(&f, &truth).as_slice());
    }
}

#[test]
fn randomised_frames_are_reproducible() {
    let (a, ta) = frame(5, Randomisation::ALL);
    let (b, tb) = frame(5, Randomisation::ALL);
    assert_eq!(a, b);
    assert_eq!(ta.to_json(), tb.to_json());
    let (c, _) = frame(6, Randomisation::ALL);
    assert_ne!(a.color.data, c.color.data);
}

#[test]
fn colours_are_drawn_from_the_ranges_and_reach_red() {
    // Over many scenes, obj2 is painted both red (hue below 5° or above 345°) and mahogany
    // to orange, and always within its range; obj1 across the oranges.
    use evade_camera::colour::{SEED_ORANGE_RANGE, SEED_RED_TO_MAHOGANY_RANGE, rgb_to_hsv};
    let params = RandomSceneParams {
        randomise: only("colours"),
        unknown_probability: 0.0,
        ..RandomSceneParams::default()
    };
    let (mut red, mut mahogany) = (0, 0);
    for seed in 0..40 {
        for o in &random_scene(seed, &params).scene.objects {
            let Some(c) = o.color else { continue };
            let hsv = rgb_to_hsv(c);
            match o.label.as_deref() {
                Some("obj1") => assert!(SEED_ORANGE_RANGE.contains(hsv), "{c:?}"),
                Some("obj2") => {
                    assert!(SEED_RED_TO_MAHOGANY_RANGE.contains(hsv), "{c:?}");
                    if hsv.hue < 5.0 || hsv.hue > 345.0 {
                        red += 1;
                    } else {
                        mahogany += 1;
                    }
                }
                _ => {}
            }
        }
    }
    assert!(red > 0 && mahogany > 0, "red {red}, mahogany {mahogany}");
}

#[test]
fn one_dataset_is_one_camera() {
    use evade_camera::dataset::{DatasetParams, render_frame};
    let params = |seed, randomise| DatasetParams {
        count: 3,
        seed,
        scenes: RandomSceneParams {
            half: true,
            max_objects: 1,
            randomise,
            ..RandomSceneParams::default()
        },
    };
    let intrinsics = |f: &Frame| [f.camera.fx, f.camera.fy, f.camera.cx, f.camera.cy];
    let jittered = params(4, only("camera"));
    let plain = params(4, Randomisation::NONE);
    let (a, _) = render_frame(&jittered, 0);
    let (b, _) = render_frame(&jittered, 2);
    let (p, _) = render_frame(&plain, 0);
    assert_eq!(
        intrinsics(&a),
        intrinsics(&b),
        "frames of one dataset share intrinsics"
    );
    assert_ne!(
        intrinsics(&a),
        intrinsics(&p),
        "the camera switch moves the intrinsics"
    );
    assert_ne!(a.camera.base_from_camera, b.camera.base_from_camera);
    let (c, _) = render_frame(&params(5, only("camera")), 0);
    assert_ne!(
        intrinsics(&a),
        intrinsics(&c),
        "another dataset, another camera"
    );
    let rel = a.camera.fx / p.camera.fx;
    assert!((0.96..=1.04).contains(&rel), "{rel}");
}
