//! Robot descriptions carried inside the library (and so inside every binary built on it).
//!
//! The files live in the repository's `robots/` folder with their licence and `NOTICE.md`;
//! [`include_str!`] embeds them at compile time, so that neither the tests nor a user's
//! binary depend on anything beside the repository. A scene file names one with
//! `urdf = "builtin:NAME"` (its SRDF comes with it); the command line takes the same names.

use crate::{GeometryError, RobotBody};

/// A URDF + SRDF pair embedded in the binary.
#[derive(Debug, PartialEq, Eq)]
pub struct BuiltinRobot {
    /// The name scene files and flags use (`builtin:NAME`).
    pub name: &'static str,
    /// What it is, for listings.
    pub description: &'static str,
    /// File name of the URDF in the repository's `robots/` folder.
    pub urdf_file: &'static str,
    /// The URDF text.
    pub urdf: &'static str,
    /// File name of the SRDF in the repository's `robots/` folder.
    pub srdf_file: &'static str,
    /// The SRDF text (`disable_collisions` pairs).
    pub srdf: &'static str,
}

/// The UR5 (CB3) with a Robotiq 2F-85 gripper as 40 collision spheres (VAMP's `resources/ur5`,
/// Apache-2.0; see `robots/NOTICE.md`), the robot of the MotionBenchMaker UR5 problems.
pub const UR5_ROBOTIQ85: BuiltinRobot = BuiltinRobot {
    name: "ur5_robotiq85",
    description: "UR5 + Robotiq 2F-85, 40-sphere collision model (VAMP / MotionBenchMaker)",
    urdf_file: "ur5_robotiq85_spherized.urdf",
    urdf: include_str!("../../../robots/ur5_robotiq85_spherized.urdf"),
    srdf_file: "ur5_robotiq85.srdf",
    srdf: include_str!("../../../robots/ur5_robotiq85.srdf"),
};

/// Every embedded robot.
pub const BUILTIN_ROBOTS: &[&BuiltinRobot] = &[&UR5_ROBOTIQ85];

/// The prefix that marks an embedded robot where a URDF path is expected.
pub const BUILTIN_PREFIX: &str = "builtin:";

/// The embedded robot called `name` (with or without the `builtin:` prefix).
pub fn builtin_robot(name: &str) -> Option<&'static BuiltinRobot> {
    let name = name.strip_prefix(BUILTIN_PREFIX).unwrap_or(name);
    BUILTIN_ROBOTS.iter().copied().find(|r| r.name == name)
}

impl BuiltinRobot {
    /// The collision body (parsed from the embedded text each call).
    pub fn body(&self) -> Result<RobotBody, GeometryError> {
        RobotBody::from_urdf(
            self.urdf,
            &format!("{BUILTIN_PREFIX}{}/{}", self.name, self.urdf_file),
            Some((
                self.srdf,
                &format!("{BUILTIN_PREFIX}{}/{}", self.name, self.srdf_file),
            )),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn every_builtin_robot_parses_and_is_found_by_name() {
        for robot in BUILTIN_ROBOTS {
            let body = robot.body().expect("embedded robot parses");
            assert!(body.sphere_model().links.len() >= 6, "{}", robot.name);
            assert_eq!(builtin_robot(robot.name), Some(*robot));
            assert_eq!(
                builtin_robot(&format!("builtin:{}", robot.name)),
                Some(*robot)
            );
        }
        assert_eq!(builtin_robot("ur5_nonexistent"), None);
    }

    #[test]
    fn embedded_text_is_the_repository_file() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        for robot in BUILTIN_ROBOTS {
            let dir = root.join("robots");
            let read = |file: &str| std::fs::read_to_string(dir.join(file)).unwrap();
            assert_eq!(read(robot.urdf_file), robot.urdf);
            assert_eq!(read(robot.srdf_file), robot.srdf);
        }
    }
}
