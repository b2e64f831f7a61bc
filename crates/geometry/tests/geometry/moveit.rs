//! MoveIt PlanningScene YAML → scene objects and allowed contacts.

use evade_geometry::moveit::{PlanningScene, read_planning_scene};
use evade_geometry::{CollisionWorld, RobotSpec, Shape};
use evade_kinematics::RobotModel;
use glam::DVec3;

#[test]
fn example_planning_scene_reads() {
    let ps = read_planning_scene(&crate::data("moveit_scene.yaml")).unwrap();
    assert_eq!(ps.name, "ur3_tabletop");
    let mut robot = RobotSpec::ur(RobotModel::ur3());
    robot.base_pose = evade_kinematics::Pose::from_translation(DVec3::new(0.0, 0.0, 0.5));
    let scene = ps.to_scene(robot).unwrap();
    let names: Vec<&str> = scene.objects.iter().map(|o| o.name.as_str()).collect();
    assert_eq!(names, ["table", "can", "shelf/0", "shelf/1", "ball"]);
    // Cylinder dimensions are [height, radius]; world-frame objects drop by the base height.
    let can = scene.object("can").unwrap();
    assert_eq!(
        can.shape,
        Shape::Cylinder {
            radius: 0.04,
            height: 0.12
        }
    );
    assert!(
        (can.pose.translation - DVec3::new(0.2, 0.3, 0.06)).length() < 1e-9,
        "{}",
        can.pose.translation
    );
    // Object pose × primitive pose: the shelf boards are rotated 90° about z with the object.
    let board = scene.object("shelf/1").unwrap();
    assert!(
        (board.pose.translation - DVec3::new(-0.3, 0.4, 0.3)).length() < 1e-9,
        "{}",
        board.pose.translation
    );
    // The ball is given in the base frame.
    assert!(
        (scene.object("ball").unwrap().pose.translation - DVec3::new(0.0, -0.3, 0.3)).length()
            < 1e-9
    );
    assert!(
        scene
            .allowed_contacts
            .contains(&("base_link".into(), "table".into()))
    );
    assert!(
        scene
            .allowed_contacts
            .contains(&("tool0".into(), "ball".into()))
            || !scene.allowed_contacts.iter().any(|(l, _)| l == "tool0")
    );
    let world = CollisionWorld::new(&scene).unwrap();
    assert!(world.is_free(&[0.0, -1.57, 0.0, -1.57, 0.0, 0.0]));
}

#[test]
fn bad_planning_scenes_name_the_key() {
    let check = |text: &str, expected: &[&str]| {
        let err = PlanningScene::parse(text, "ps.yaml")
            .unwrap_err()
            .to_string();
        for e in expected {
            assert!(err.contains(e), "`{err}` lacks `{e}`");
        }
    };
    let obj = |prim: &str, pose: &str| {
        format!(
            "world:\n  collision_objects:\n    - id: c\n      header: {{frame_id: world}}\n      primitives:\n        - {prim}\n      primitive_poses:\n        - {pose}\n"
        )
    };
    let pose = "{position: {x: 0, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 1}}";
    check(
        &obj("{type: cylinder, dimensions: [0.1]}", pose),
        &["ps.yaml", "primitives[0].dimensions", "2 dimensions"],
    );
    check(
        &obj("{type: 3, dimensions: [0.1, -0.2]}", pose),
        &["ps.yaml", "radius", "-0.2"],
    );
    check(
        &obj("{type: 4, dimensions: [0.1, 0.2]}", pose),
        &["ps.yaml", "cone"],
    );
    check(
        &obj(
            "{type: box, dimensions: [1, 1, 1]}",
            "{position: [0, 0, 0], orientation: [0, 0, 0.5, 0.5]}",
        ),
        &["ps.yaml", "orientation", "unit"],
    );
    check("world: [", &["ps.yaml"]);
}

#[test]
fn deeply_nested_yaml_does_not_overflow() {
    // A valid document nested far deeper than any scene: refused by the YAML parser's nesting
    // limit (a few hundred levels) with the file named, never a stack overflow.
    for depth in [1_000, 100_000] {
        let text = format!("world: {}{}", "[".repeat(depth), "]".repeat(depth));
        let err = PlanningScene::parse(&text, "deep.yaml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("deep.yaml"), "{err}");
        assert!(err.contains("recursion limit"), "{err}");
    }
}

/// The MotionBenchMaker UR5 `box` scene 1 (robowflex's layout: ACM rows as plain boolean
/// lists, objects without headers, list positions), read unchanged.
#[test]
fn motionbenchmaker_scene_reads() {
    let ps = read_planning_scene(&crate::data("motionbenchmaker/box_ur5/scene0001.yaml")).unwrap();
    let ids: Vec<&str> = ps.objects.iter().map(|o| o.id.as_str()).collect();
    assert_eq!(
        ids,
        [
            "Can1",
            "base",
            "side_back",
            "side_cap",
            "side_front",
            "side_left",
            "side_right"
        ]
    );
    assert!(ps.objects.iter().all(|o| o.frame_id.is_empty()));
    assert_eq!(
        ps.objects[0].object.shape,
        Shape::Cylinder {
            height: 0.14,
            radius: 0.03
        }
    );
    // 20 entry names; the file's matrix is symmetric with 180 true entries off the diagonal.
    assert_eq!(ps.allowed_pairs.len(), 90);
    for pair in [
        ("base_link", "shoulder_link"),
        ("upper_arm_link", "forearm_link"),
        ("forearm_link", "wrist_1_link"),
        ("ee_link", "wrist_3_link"),
    ] {
        let (a, b) = (pair.0.to_string(), pair.1.to_string());
        assert!(
            ps.allowed_pairs.contains(&(a.clone(), b.clone()))
                || ps.allowed_pairs.contains(&(b, a)),
            "{pair:?} not allowed"
        );
    }
    assert!(
        !ps.allowed_pairs
            .iter()
            .any(|(a, b)| (a == "base_link" && b == "upper_arm_link")
                || (a == "upper_arm_link" && b == "base_link"))
    );
    assert!(ps.allowed_always.is_empty());
    // On a plain UR5 (no gripper links): the objects come into the base frame and the scene
    // builds; the gripper entries of the matrix name no link and are dropped.
    let scene = ps
        .to_scene(RobotSpec::ur(RobotModel::builtin("ur5").unwrap()))
        .unwrap();
    assert_eq!(scene.objects.len(), 7);
    CollisionWorld::new(&scene).unwrap();
}

/// Both forms of `entry_values` rows mean the same matrix; defaults allow a name everywhere.
#[test]
fn acm_row_forms_and_defaults() {
    let objects = "world:\n  collision_objects:\n    - id: box\n      primitives: [{type: box, dimensions: [0.1, 0.1, 0.1]}]\n      primitive_poses: [{position: [1, 0, 0]}]\n";
    let rows = format!(
        "{objects}allowed_collision_matrix:\n  entry_names: [base_link, box, wrist_3_link]\n  entry_values:\n    - [false, true, false]\n    - [true, false, false]\n    - [false, false, false]\n  default_entry_names: [box, wrist_3_link]\n  default_entry_values: [false, true]\n"
    );
    let enabled = format!(
        "{objects}allowed_collision_matrix:\n  entry_names: [base_link, box, wrist_3_link]\n  entry_values:\n    - enabled: [false, true, false]\n    - {{enabled: [true, false, false]}}\n    - enabled: [false, false, false]\n  default_entry_names: [box, wrist_3_link]\n  default_entry_values: [false, true]\n"
    );
    let a = PlanningScene::parse(&rows, "rows.yaml").unwrap();
    let b = PlanningScene::parse(&enabled, "enabled.yaml").unwrap();
    assert_eq!(a, b);
    assert_eq!(
        a.allowed_pairs,
        [("base_link".to_string(), "box".to_string())]
    );
    assert_eq!(a.allowed_always, ["wrist_3_link"]);
    let scene = a.to_scene(RobotSpec::ur(RobotModel::ur3())).unwrap();
    assert!(
        scene
            .allowed_contacts
            .contains(&("base_link".into(), "box".into()))
    );
    assert!(
        scene
            .allowed_contacts
            .contains(&("wrist_3_link".into(), "box".into()))
    );

    let check = |text: String, expected: &[&str]| {
        let err = PlanningScene::parse(&text, "acm.yaml")
            .unwrap_err()
            .to_string();
        for e in expected {
            assert!(err.contains(e), "`{err}` lacks `{e}`");
        }
    };
    check(
        rows.replace("- [true, false, false]", "- [true, false]"),
        &["acm.yaml", "entry_values[1]", "2 values for 3 entry names"],
    );
    check(
        rows.replace("- [true, false, false]", "- [true, maybe, false]"),
        &["entry_values[1][1]", "\"maybe\" is not a boolean"],
    );
    check(
        rows.replace("- [true, false, false]", "- true"),
        &[
            "entry_values[1]",
            "neither a list of booleans nor a mapping",
        ],
    );
    check(
        enabled.replace(
            "- {enabled: [true, false, false]}",
            "- {allowed: [true, false, false]}",
        ),
        &["entry_values[1].enabled", "missing"],
    );
    check(
        rows.replace("    - [false, false, false]\n", ""),
        &[
            "allowed_collision_matrix.entry_values",
            "2 rows for 3 entry names",
        ],
    );
    check(
        rows.replace(
            "default_entry_values: [false, true]",
            "default_entry_values: [false]",
        ),
        &["default_entry_values", "1 values for 2 default entry names"],
    );
    check(
        rows.replace(
            "default_entry_values: [false, true]",
            "default_entry_values: [false, 1]",
        ),
        &["default_entry_values[1]", "1 is not a boolean"],
    );
    check(
        rows.replace(
            "entry_names: [base_link, box, wrist_3_link]",
            "entry_names: [base_link, 7, wrist_3_link]",
        ),
        &["entry_names[1]", "7 is not a link or object name"],
    );
}
