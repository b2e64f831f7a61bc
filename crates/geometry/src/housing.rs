//! The link housings of a UR arm as primitives attached to its DH frames: what the camera
//! renders and what the [`crate::SphereModel`] must enclose (the built-in one does, reaching
//! at most 5 mm beyond them: [`crate::body::cover`]).
//!
//! Layout (standard DH frames of `evade_kinematics::Arm::link_frames`; `s` is the offset
//! along the parallel joint axes z1 = z2 = z3, which the DH frames 1–3 do not show):
//!
//! | link | part | primitive |
//! | --- | --- | --- |
//! | `base_link` | Base | cylinder around z0, radius `base_radius`, z ∈ [0, `base_height`] |
//! | `shoulder_link` | JointCap | J1 housing: cylinder around z0, radius `shoulder_radius`, from the base top to d1 + radius |
//! | `shoulder_link` | JointCap | J2 housing: cylinder around z1 at the shoulder, s ∈ [0, `upper_arm_offset` + `upper_arm_tube_radius` + 5 mm] |
//! | `upper_arm_link` | Link | tube from shoulder to elbow at s = `upper_arm_offset`, radius `upper_arm_tube_radius` |
//! | `upper_arm_link` | JointCap | J3 (elbow) housing: cylinder around z2, radius `elbow_radius`, covering both tube offsets |
//! | `forearm_link` | Link | tube from elbow to wrist 1 at s = `forearm_offset`, radius `forearm_tube_radius` |
//! | `forearm_link` | JointCap | J4 housing: cylinder around z3, radius `wrist_radius`, s from the forearm tube to d4 + radius |
//! | `wrist_1_link` | JointCap | J5 housing: cylinder along z4 from −radius to d5 |
//! | `wrist_2_link` | JointCap | J6 housing: cylinder along z5 from −radius to d6 − `flange_length` |
//! | `wrist_3_link` | JointCap | the rotating flange: cylinder along z6, z ∈ [−`flange_length`, 0] |
//! | `tool0` | Tool | the tool cylinder along the flange z axis, z ∈ [0, length] (when there is a tool) |
//!
//! Dimensions per model ([`HousingDims::for_model`], metres):
//!
//! | model | base r | base h | shoulder r | elbow r | wrist r | upper-arm tube s / r | forearm tube s / r | flange |
//! | --- | --- | --- | --- | --- | --- | --- | --- | --- |
//! | UR3, UR3e | 0.064 | 0.065 | 0.045 | 0.0375 | 0.0315 | 0.1198 / 0.0375 | 0.0273 / 0.0315 | 0.02 |
//! | UR5, UR5e | 0.0745 | 0.080 | 0.060 | 0.050 | 0.0375 | 0.13585 / 0.0475 | 0.01615 / 0.0375 | 0.02 |
//! | UR10, UR10e, UR16e | 0.095 | 0.090 | 0.075 | 0.060 | 0.0475 | 0.220941 / 0.060 | 0.049041 / 0.0475 | 0.025 |
//!
//! Sources: the UR3 diameters are the seed's and Universal Robots' data sheets (base Ø128 mm,
//! shoulder/upper-arm joint housings Ø90 mm, elbow Ø75 mm, wrists Ø63 mm); the tube offsets
//! are the `shoulder_offset`/`elbow_offset` of Universal Robots' description files (UR3
//! 0.1198/0.0925, UR5 0.13585/0.1197 — the UR5 values are checked against the shipped UR5
//! URDF —, UR10 0.220941/0.1719). Tube radii are taken equal to the next joint housing's
//! radius, which over-covers the real (slimmer) tubes. The UR5/UR10 radii are the UR3 layout
//! scaled to their data-sheet base diameters (Ø149 mm, Ø190 mm) and rounded up; e-series arms
//! use their CB3 sibling's dimensions with their own DH lengths. A custom model file gets the
//! dimensions of the built-in class with the nearest reach and tube offsets scaled from d4 as
//! on the UR3. These are estimates from public drawings, not CAD: they err on the large side.

use evade_kinematics::{LinkFrames, Pose, RobotModel};
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

use crate::ToolGeometry;
use crate::shape::Shape;

/// The links of a UR arm, named as in Universal Robots' description files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Link {
    /// Fixed base (`base_link`), DH frame 0.
    Base,
    /// Turns with joint 1 (`shoulder_link`), DH frame 1.
    Shoulder,
    /// Turns with joint 2 (`upper_arm_link`), DH frame 2.
    UpperArm,
    /// Turns with joint 3 (`forearm_link`), DH frame 3.
    Forearm,
    /// Turns with joint 4 (`wrist_1_link`), DH frame 4.
    Wrist1,
    /// Turns with joint 5 (`wrist_2_link`), DH frame 5.
    Wrist2,
    /// Turns with joint 6 (`wrist_3_link`), DH frame 6 (the flange).
    Wrist3,
    /// The tool on the flange (`tool0`), DH frame 6.
    Tool0,
}

impl Link {
    /// Every link, base first.
    pub const ALL: [Link; 8] = [
        Link::Base,
        Link::Shoulder,
        Link::UpperArm,
        Link::Forearm,
        Link::Wrist1,
        Link::Wrist2,
        Link::Wrist3,
        Link::Tool0,
    ];

    /// The description-file name, e.g. `"wrist_2_link"`.
    pub fn name(self) -> &'static str {
        match self {
            Link::Base => "base_link",
            Link::Shoulder => "shoulder_link",
            Link::UpperArm => "upper_arm_link",
            Link::Forearm => "forearm_link",
            Link::Wrist1 => "wrist_1_link",
            Link::Wrist2 => "wrist_2_link",
            Link::Wrist3 => "wrist_3_link",
            Link::Tool0 => "tool0",
        }
    }

    /// The link of a description-file name.
    pub fn from_name(name: &str) -> Option<Link> {
        Link::ALL.into_iter().find(|l| l.name() == name)
    }

    /// The DH frame (index into `LinkFrames::frames`) the link is attached to.
    pub fn frame(self) -> usize {
        match self {
            Link::Base => 0,
            Link::Shoulder => 1,
            Link::UpperArm => 2,
            Link::Forearm => 3,
            Link::Wrist1 => 4,
            Link::Wrist2 => 5,
            Link::Wrist3 | Link::Tool0 => 6,
        }
    }
}

impl std::fmt::Display for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What a housing is, for rendering.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    /// The fixed base.
    Base,
    /// A link tube.
    Link,
    /// A joint housing (motor, cap or flange).
    JointCap,
    /// The tool.
    Tool,
}

/// One primitive of the arm's body: `shape` placed at `frame_from_shape` in DH frame `frame`.
#[derive(Clone, Debug, PartialEq)]
pub struct Housing {
    /// The link it belongs to.
    pub link: Link,
    /// What it is.
    pub part: Part,
    /// DH frame index (0 = base … 6 = flange).
    pub frame: usize,
    /// Placement of the shape in that frame.
    pub frame_from_shape: Pose,
    /// A cylinder, capsule or sphere.
    pub shape: Shape,
}

impl Housing {
    /// `base_from_shape` for the given frames.
    pub fn pose(&self, frames: &LinkFrames) -> Pose {
        frames.frames[self.frame] * self.frame_from_shape
    }
}

/// The dimensions of a UR body (metres); see the module table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HousingDims {
    /// Base cylinder radius.
    pub base_radius: f64,
    /// Base cylinder height above the mounting plane.
    pub base_height: f64,
    /// Joint 1 and joint 2 housing radius.
    pub shoulder_radius: f64,
    /// Joint 3 (elbow) housing radius.
    pub elbow_radius: f64,
    /// Wrist housings (joints 4–6) and flange radius.
    pub wrist_radius: f64,
    /// Upper-arm tube centre line offset along z1 from the DH plane.
    pub upper_arm_offset: f64,
    /// Upper-arm tube radius.
    pub upper_arm_tube_radius: f64,
    /// Forearm tube centre line offset along z1 from the DH plane.
    pub forearm_offset: f64,
    /// Forearm tube radius.
    pub forearm_tube_radius: f64,
    /// Thickness of the rotating flange part (wrist 3) below the flange face.
    pub flange_length: f64,
}

impl HousingDims {
    /// The dimensions used for a model (see the module table).
    pub fn for_model(model: &RobotModel) -> HousingDims {
        let small = HousingDims {
            base_radius: 0.064,
            base_height: 0.065,
            shoulder_radius: 0.045,
            elbow_radius: 0.0375,
            wrist_radius: 0.0315,
            upper_arm_offset: 0.1198,
            upper_arm_tube_radius: 0.0375,
            forearm_offset: 0.1198 - 0.0925,
            forearm_tube_radius: 0.0315,
            flange_length: 0.02,
        };
        let medium = HousingDims {
            base_radius: 0.0745,
            base_height: 0.08,
            shoulder_radius: 0.06,
            elbow_radius: 0.05,
            wrist_radius: 0.0375,
            upper_arm_offset: 0.13585,
            upper_arm_tube_radius: 0.0475,
            forearm_offset: 0.13585 - 0.1197,
            forearm_tube_radius: 0.0375,
            flange_length: 0.02,
        };
        let large = HousingDims {
            base_radius: 0.095,
            base_height: 0.09,
            shoulder_radius: 0.075,
            elbow_radius: 0.06,
            wrist_radius: 0.0475,
            upper_arm_offset: 0.220941,
            upper_arm_tube_radius: 0.06,
            forearm_offset: 0.220941 - 0.1719,
            forearm_tube_radius: 0.0475,
            flange_length: 0.025,
        };
        match model.name.as_str() {
            "ur3" | "ur3e" => small,
            "ur5" | "ur5e" => medium,
            "ur10" | "ur10e" | "ur16e" => large,
            _ => {
                let reach = model.reach();
                let mut d = if reach < 0.65 {
                    small
                } else if reach < 1.05 {
                    medium
                } else {
                    large
                };
                let d4 = model.dh.d4.abs();
                d.upper_arm_offset = d4 * (0.1198 / 0.11235);
                d.forearm_offset = d4 * (0.0273 / 0.11235);
                d
            }
        }
    }
}

/// Rotation taking the shape's local z axis onto `axis` (a unit vector in the frame).
fn z_onto(axis: DVec3) -> DMat3 {
    if axis.z > 1.0 - 1e-12 {
        DMat3::IDENTITY
    } else if axis.z < -1.0 + 1e-12 {
        DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0))
    } else {
        let z = DVec3::Z;
        let k = z.cross(axis).normalize();
        let angle = z.dot(axis).clamp(-1.0, 1.0).acos();
        DMat3::from_axis_angle(k, angle)
    }
}

/// A cylinder between two points of a frame.
fn cylinder_between(a: DVec3, b: DVec3, radius: f64) -> (Pose, Shape) {
    let axis = b - a;
    let height = axis.length();
    (
        Pose::new(z_onto(axis / height), (a + b) * 0.5),
        Shape::Cylinder { radius, height },
    )
}

/// The housings of a UR arm (see the module documentation for the layout and dimensions),
/// with an optional cylindrical tool on the flange.
pub fn ur_housings(model: &RobotModel, tool: Option<&ToolGeometry>) -> Vec<Housing> {
    let d = HousingDims::for_model(model);
    let dh = &model.dh;
    let mut out = Vec::with_capacity(11);
    let mut push = |link: Link, part: Part, frame: usize, (pose, shape): (Pose, Shape)| {
        out.push(Housing {
            link,
            part,
            frame,
            frame_from_shape: pose,
            shape,
        })
    };
    let z = DVec3::Z;
    // Base: frame 0.
    push(
        Link::Base,
        Part::Base,
        0,
        cylinder_between(DVec3::ZERO, z * d.base_height, d.base_radius),
    );
    // Joint 1 housing, in frame 1 (y1 = z0, origin at height d1).
    push(
        Link::Shoulder,
        Part::JointCap,
        1,
        cylinder_between(
            DVec3::new(0.0, d.base_height - dh.d1, 0.0),
            DVec3::new(0.0, d.shoulder_radius, 0.0),
            d.shoulder_radius,
        ),
    );
    // Joint 2 housing around z1.
    push(
        Link::Shoulder,
        Part::JointCap,
        1,
        cylinder_between(
            DVec3::ZERO,
            z * (d.upper_arm_offset + d.upper_arm_tube_radius + 0.005),
            d.shoulder_radius,
        ),
    );
    // Upper-arm tube in frame 2 (origin at the elbow; the shoulder is at −a2 along x2).
    push(
        Link::UpperArm,
        Part::Link,
        2,
        cylinder_between(
            DVec3::new(-dh.a2, 0.0, d.upper_arm_offset),
            DVec3::new(0.0, 0.0, d.upper_arm_offset),
            d.upper_arm_tube_radius,
        ),
    );
    // Elbow housing around z2.
    push(
        Link::UpperArm,
        Part::JointCap,
        2,
        cylinder_between(
            z * (d.forearm_offset - d.forearm_tube_radius - 0.005),
            z * (d.upper_arm_offset + d.upper_arm_tube_radius + 0.005),
            d.elbow_radius,
        ),
    );
    // Forearm tube in frame 3 (origin at wrist 1; the elbow is at −a3 along x3).
    push(
        Link::Forearm,
        Part::Link,
        3,
        cylinder_between(
            DVec3::new(-dh.a3, 0.0, d.forearm_offset),
            DVec3::new(0.0, 0.0, d.forearm_offset),
            d.forearm_tube_radius,
        ),
    );
    // Joint 4 housing around z3.
    push(
        Link::Forearm,
        Part::JointCap,
        3,
        cylinder_between(
            z * (d.forearm_offset - d.forearm_tube_radius - 0.005),
            z * (dh.d4 + d.wrist_radius),
            d.wrist_radius,
        ),
    );
    // Joint 5 housing along z4.
    push(
        Link::Wrist1,
        Part::JointCap,
        4,
        cylinder_between(-z * d.wrist_radius, z * dh.d5, d.wrist_radius),
    );
    // Joint 6 housing along z5.
    push(
        Link::Wrist2,
        Part::JointCap,
        5,
        cylinder_between(
            -z * d.wrist_radius,
            z * (dh.d6 - d.flange_length),
            d.wrist_radius,
        ),
    );
    // Rotating flange, frame 6.
    push(
        Link::Wrist3,
        Part::JointCap,
        6,
        cylinder_between(-z * d.flange_length, DVec3::ZERO, d.wrist_radius),
    );
    if let Some(t) = tool {
        push(
            Link::Tool0,
            Part::Tool,
            6,
            cylinder_between(DVec3::ZERO, z * t.length, t.radius),
        );
    }
    out
}
