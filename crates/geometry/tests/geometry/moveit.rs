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
