//! Known objects are configuration: the label-free recogniser reads their colour models and
//! sizes from the perception config. A red obj2 (the seed's CNN chapter and code call it the
//! red one) is obj2, a mahogany one still is, one painted an unrelated colour is an unknown
//! obstacle; configurations round-trip through JSON and TOML, and wrong ones are refused
//! naming the entry and the field.

use evade_camera::RenderOptions;
use evade_camera::scenario::{default_camera, render_scene, validation_2};
use evade_geometry::Scene;
use evade_vision::{
    ConfigFormat, HsvRange, KnownObject, ObstacleLabel, Perception, PerceptionConfig,
    PreparedFrame, perceive, robot_spheres, static_boxes,
};
use glam::DVec3;

/// Validation 2 (both seed cylinders on the table) with obj2 painted `rgb`, rendered with
/// noise and perceived label-free with `config`'s known objects.
fn perceive_with_obj2(rgb: [u8; 3], seed: u64, config: &PerceptionConfig) -> (Scene, Perception) {
    let mut scene = validation_2();
    let obj2 = scene
        .objects
        .iter_mut()
        .find(|o| o.label.as_deref() == Some("obj2"))
        .expect("validation 2 has obj2");
    obj2.color = Some(rgb);
    let q = scene.start.expect("validation 2 has a start");
    let camera = default_camera(true);
    let (frame, _) = render_scene(
        "test",
        Some(seed),
        &scene,
        &q,
        &camera,
        &RenderOptions::kinect_v2(seed),
    );
    let body = scene.robot.body().expect("robot body");
    let mut prepared = PreparedFrame::new(&frame, None).expect("frame");
    prepared.labels = None;
    let cfg = PerceptionConfig {
        static_boxes: static_boxes(&scene.objects),
        ..config.clone()
    };
    let p = perceive(&prepared.view(), &robot_spheres(&body, &q), &cfg).expect("perceive");
    (scene, p)
}

fn centre_of(scene: &Scene, label: &str) -> DVec3 {
    scene
        .objects
        .iter()
        .find(|o| o.label.as_deref() == Some(label))
        .expect("object")
        .pose
        .translation
}

/// The labels of the obstacles within 6 cm (horizontally) of obj2's true centre.
fn labels_at_obj2(scene: &Scene, p: &Perception) -> Vec<ObstacleLabel> {
    let c = centre_of(scene, "obj2");
    p.obstacles
        .obstacles
        .iter()
        .filter(|o| {
            let at = DVec3::from_array(o.center);
            match o.label {
                ObstacleLabel::Unknown => o.centers.as_ref().is_some_and(|cells| {
                    cells
                        .iter()
                        .any(|v| (DVec3::from_array(*v) - c).truncate().length() < 0.06)
                }),
                _ => (at - c).truncate().length() < 0.06,
            }
        })
        .map(|o| o.label)
        .collect()
}

#[test]
fn red_and_mahogany_obj2_are_obj2_and_other_colours_are_unknown() {
    let config = PerceptionConfig::default();
    for (name, rgb) in [
        ("mahogany (the seed's colour search)", [130, 70, 0]),
        ("red", [200, 20, 20]),
        ("dark red", [140, 10, 18]),
        ("crimson", [200, 15, 45]),
    ] {
        for seed in [1, 2] {
            let (scene, p) = perceive_with_obj2(rgb, seed, &config);
            let at = labels_at_obj2(&scene, &p);
            assert_eq!(
                at,
                vec![ObstacleLabel::Obj2],
                "{name} obj2 {rgb:?}, seed {seed}: {:#?}",
                p.obstacles
            );
            // obj1 is still found.
            assert!(
                p.obstacles
                    .obstacles
                    .iter()
                    .any(|o| o.label == ObstacleLabel::Obj1),
                "{name}: obj1 lost"
            );
        }
    }
    for (name, rgb) in [("green", [40, 160, 60]), ("blue", [40, 80, 190])] {
        let (scene, p) = perceive_with_obj2(rgb, 1, &config);
        let at = labels_at_obj2(&scene, &p);
        assert!(
            !at.is_empty() && at.iter().all(|l| *l == ObstacleLabel::Unknown),
            "{name} cylinder: {at:?} in {:#?}",
            p.obstacles
        );
    }
}

#[test]
fn the_colour_model_comes_from_the_configuration() {
    // A configuration whose obj2 is only mahogany-to-orange hues (15°–45°): a red obj2 is no
    // longer obj2 but an unknown obstacle; nothing is dropped.
    let mut config = PerceptionConfig::default();
    config.known[1].colour.ranges = vec![HsvRange {
        hue: [15.0, 45.0],
        ..config.known[1].colour.ranges[0]
    }];
    let (scene, p) = perceive_with_obj2([200, 20, 20], 1, &config);
    let at = labels_at_obj2(&scene, &p);
    assert!(
        !at.is_empty() && at.iter().all(|l| *l == ObstacleLabel::Unknown),
        "{at:?}"
    );
    // And a green obj2 is obj2 when the configuration says obj2 is green.
    let mut config = PerceptionConfig::default();
    config.known[1].colour.ranges.push(HsvRange {
        hue: [100.0, 150.0],
        saturation: [0.5, 1.0],
        value: [25.0, 255.0],
    });
    let (scene, p) = perceive_with_obj2([40, 160, 60], 1, &config);
    assert_eq!(labels_at_obj2(&scene, &p), vec![ObstacleLabel::Obj2]);
}

#[test]
fn configurations_round_trip_through_json_and_toml() {
    let mut config = PerceptionConfig::default();
    config.known[1].size_tolerance = 0.2;
    config.known[0].radius = None;
    let json = serde_json::to_string_pretty(&config).expect("json");
    assert_eq!(
        PerceptionConfig::parse(&json, ConfigFormat::Json).expect("parse json"),
        config
    );
    let toml = config.to_toml().expect("toml");
    assert_eq!(
        PerceptionConfig::parse(&toml, ConfigFormat::Toml).expect("parse toml"),
        config,
        "{toml}"
    );
    // Missing fields take their defaults; `known` absent is the seed's two objects.
    assert_eq!(
        PerceptionConfig::parse("voxel_size = 0.02", ConfigFormat::Toml).expect("toml"),
        PerceptionConfig {
            voxel_size: 0.02,
            ..PerceptionConfig::default()
        }
    );
    // A hand-written known object with defaults for tolerance and fewest points.
    let text = r#"
        [[known]]
        name = "red can"
        class_id = 2
        shape = "cylinder"
        radius = 0.033
        height = 0.115
        colour = [{ hue = [350.0, 15.0], saturation = [0.6, 1.0], value = [30.0, 255.0] }]
    "#;
    let c = PerceptionConfig::parse(text, ConfigFormat::Toml).expect("toml");
    assert_eq!(c.known.len(), 1);
    assert_eq!(c.known[0].label(), ObstacleLabel::Obj2);
    assert_eq!(
        (c.known[0].size_tolerance, c.known[0].min_points),
        (0.25, 40)
    );
    let _: KnownObject = c.known[0].clone();
}

#[test]
fn wrong_configurations_name_the_entry_and_the_field() {
    let obj = |extra: &str| {
        format!(
            "[[known]]\nname = \"obj1\"\nclass_id = 1\nshape = \"cylinder\"\nradius = 0.08\n\
             height = 0.2\n{extra}"
        )
    };
    let colour =
        "colour = [{ hue = [5.0, 45.0], saturation = [0.7, 1.0], value = [25.0, 255.0] }]\n";
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            obj(colour).replace("\"cylinder\"", "\"sphere\""),
            vec![
                "known[0]",
                "`obj1`",
                "shape `sphere` is unknown",
                "cylinder",
            ],
        ),
        (obj("colour = []\n"), vec!["known[0]", "colour", "empty"]),
        (
            obj(
                "colour = [{ hue = [5.0, 45.0], saturation = [0.9, 0.2], value = [25.0, 255.0] }]\n",
            ),
            vec!["known[0]", "colour", "saturation", "empty"],
        ),
        (
            obj(
                "colour = [{ hue = [20.0, 20.0], saturation = [0.7, 1.0], value = [25.0, 255.0] }]\n",
            ),
            vec!["colour", "hue", "empty"],
        ),
        (
            format!("{}\n{}", obj(colour), obj(colour).replace("obj1", "other")),
            vec!["known[1]", "class_id", "already known[0]"],
        ),
        (
            obj(colour).replace("class_id = 1", "class_id = 3"),
            vec!["known[0]", "class_id", "3", "`base`"],
        ),
        (
            obj(colour).replace("class_id = 1", "class_id = 9"),
            vec!["class_id", "9", "no class of the segmenter"],
        ),
        (obj(""), vec!["known[0]", "missing field `colour`"]),
        (
            obj(colour).replace("radius", "raduis"),
            vec!["known[0]", "unknown field `raduis`"],
        ),
        (
            obj(colour).replace("height = 0.2", "height = -0.2"),
            vec!["known[0]", "height", "positive"],
        ),
        (
            "voxel_sise = 0.02\n".into(),
            vec!["unknown field `voxel_sise`"],
        ),
        ("known = 3\n".into(), vec!["known", "list"]),
        (
            "[recogniser]\nmin_colour_share = 0.0\n".into(),
            vec!["recogniser.min_colour_share"],
        ),
        (
            "[depth_noise]\nquantile = 1.5\n".into(),
            vec!["depth_noise.quantile", "1.5"],
        ),
        (
            "[depth_noise]\nmax_tolerance = -0.01\n".into(),
            vec!["depth_noise.max_tolerance"],
        ),
        (
            "[depth_noise]\nband = 0.25\n".into(),
            vec!["unknown field `band`"],
        ),
    ];
    for (text, words) in cases {
        let e = PerceptionConfig::parse(&text, ConfigFormat::Toml)
            .expect_err(&text)
            .to_string();
        for w in &words {
            assert!(e.contains(w), "`{e}` lacks `{w}` for\n{text}");
        }
    }
    let e = PerceptionConfig::parse("{\"known\": [{\"name\": 1}]", ConfigFormat::Json)
        .expect_err("bad JSON")
        .to_string();
    assert!(e.contains("not valid JSON"), "{e}");
}

#[test]
fn load_names_the_file() {
    let dir = std::env::temp_dir().join(format!("evade-known-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("perception.toml");
    std::fs::write(&path, "[[known]]\nname = \"x\"\n").expect("write");
    let e = PerceptionConfig::load(&path)
        .expect_err("incomplete")
        .to_string();
    assert!(
        e.contains("perception.toml") && e.contains("known[0]"),
        "{e}"
    );
    let missing = dir.join("nope.json");
    let e = PerceptionConfig::load(&missing)
        .expect_err("missing")
        .to_string();
    assert!(e.contains("nope.json"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
