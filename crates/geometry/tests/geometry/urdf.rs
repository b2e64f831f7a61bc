//! URDF + SRDF loading: the shipped UR5 with a Robotiq gripper.

use evade_geometry::{CollisionWorld, RobotBody};
use evade_kinematics::{Arm, Pose, RobotModel};
use glam::{DMat3, DVec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn ur5_urdf() -> RobotBody {
    RobotBody::from_urdf_file(
        &crate::robots("ur5_robotiq85_spherized.urdf"),
        Some(&crate::robots("ur5_robotiq85.srdf")),
    )
    .unwrap()
}

#[test]
fn ur5_urdf_and_srdf_load() {
    let body = ur5_urdf();
    assert_eq!(body.base_frame_name(), "offset_link");
    assert_eq!(body.joint_names()[0], "shoulder_pan_joint");
    assert_eq!(body.joint_names()[5], "wrist_3_joint");
    let names: Vec<&str> = body.link_names().collect();
    for l in [
        "base_link",
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
        "robotiq_85_base_link",
    ] {
        assert!(names.contains(&l), "{l} missing from {names:?}");
    }
    let spheres: usize = body
        .sphere_model()
        .links
        .iter()
        .map(|l| l.spheres.len())
        .sum();
    assert!(spheres >= 35, "{spheres}");
    // The URDF's ±3.14159265 (as written in the file) for the base joint.
    let [lo, hi] = body.position_limits()[0];
    assert!(
        (hi - std::f64::consts::PI).abs() < 1e-8 && lo == -hi,
        "{lo} {hi}"
    );
    // The SRDF disables base–shoulder-type pairs; what is left is a real subset.
    let pairs = &body.sphere_model().self_pairs;
    assert!(!pairs.is_empty() && pairs.len() < names.len() * (names.len() - 1) / 2);
    // The home pose of the SRDF is free in an empty world.
    let world = CollisionWorld::from_body(body, &[], &[]).unwrap();
    assert!(
        world.is_free(&[0.0, -1.57, 0.0, -1.57, 0.0, 0.0]),
        "{:?}",
        world.check(&[0.0, -1.57, 0.0, -1.57, 0.0, 0.0])
    );
}

#[test]
fn urdf_chain_matches_the_ur5_dh_model() {
    // The URDF's base_link is the DH base turned by π about z; offset_joint lifts it 0.9144 m
    // and turns it 1.57 rad. tool0 sits 0.0823 m along wrist_3_link's y axis.
    let body = ur5_urdf();
    let arm = Arm::without_tool(RobotModel::builtin("ur5").unwrap());
    let root_from_dh_base = Pose::new(DMat3::from_rotation_z(1.57), DVec3::new(0.0, 0.0, 0.9144))
        * Pose::new(DMat3::from_rotation_z(std::f64::consts::PI), DVec3::ZERO);
    let mut rng = StdRng::seed_from_u64(3);
    for _ in 0..100 {
        let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        let tool0 = body.frames(&q)[6].transform_point(DVec3::new(0.0, 0.0823, 0.0));
        let dh = (root_from_dh_base * arm.fk(&q)).translation;
        assert!((tool0 - dh).length() < 1e-3, "{q:?}: {tool0} vs {dh}");
    }
}

#[test]
fn bad_urdfs_are_refused_with_reasons() {
    let check = |text: &str, expected: &str| {
        let err = RobotBody::from_urdf(text, "bad.urdf", None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("bad.urdf") && err.contains(expected), "{err}");
    };
    check("<robot name='r'><link name='a'/></robot>", "0 revolute");
    check(
        "<robot name='r'><link name='a'/><link name='b'/><joint name='j' type='prismatic'><parent link='a'/><child link='b'/></joint></robot>",
        "prismatic",
    );
    check(
        "<robot name='r'><link name='a'><collision><geometry><mesh filename='x.stl'/></geometry></collision></link></robot>",
        "mesh",
    );
    check(
        "<robot name='r'><link name='a'><collision><geometry><sphere radius='-1'/></geometry></collision></link></robot>",
        "radius",
    );
    check("<robot", "bad.urdf");
    let srdf_err = RobotBody::from_urdf(
        &std::fs::read_to_string(crate::robots("ur5_robotiq85_spherized.urdf")).unwrap(),
        "ur5.urdf",
        Some((
            "<robot><disable_collisions link1='nope' link2='base_link'/></robot>",
            "bad.srdf",
        )),
    )
    .unwrap_err()
    .to_string();
    assert!(
        srdf_err.contains("bad.srdf") && srdf_err.contains("nope"),
        "{srdf_err}"
    );
}
