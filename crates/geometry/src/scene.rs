//! [`Scene`]: the robot and the objects around it, read from and written to TOML (JSON
//! accepted), and the built-in seed cell.
//!
//! File format (TOML; the same keys in JSON):
//!
//! ```toml
//! start = [1.1, -1.3, 1.6, -1.9, -1.57, 0.0]   # optional, radians
//! goal = [2.3, -1.3, 1.6, -1.9, -1.57, 0.0]    # optional, radians
//! allowed_contacts = [["base_link", "table"]]  # (link, object) pairs that may touch
//!
//! [robot]
//! model = "ur3"                                # built-in name or model file (default ur3)
//! # urdf = "robot.urdf"; srdf = "robot.srdf"   # collision body from a URDF (+ SRDF) instead
//! # urdf = "builtin:ur5_robotiq85"             # or an embedded one (`evade_geometry::robots`)
//! base_pose = { position = [0, 0, 0], rpy = [0, 0, 0] }   # world_from_base
//! tcp = { position = [0, 0, 0.155] }           # flange_from_tcp
//! tool = { radius = 0.04, length = 0.155 }     # cylinder along the flange z axis
//! collision = "tight"                          # sphere cover: "fast" (default) or "tight"
//!
//! [[objects]]
//! name = "table"
//! label = "table"                              # optional semantic class
//! color = [150, 110, 70]                       # optional sRGB
//! frame = "base"                               # or "world" (default "base")
//! pose = { position = [0, 0.375, -0.035] }     # plus one of rpy, rotvec, quaternion = [x,y,z,w]
//! shape = { type = "box", size = [1.0, 0.75, 0.05] }
//! ```
//!
//! Shapes: `{ type = "box", size = [x, y, z] }`, `{ type = "cylinder", radius, height }`,
//! `{ type = "sphere", radius }`, `{ type = "capsule", radius, length }`,
//! `{ type = "points", points = [[x, y, z], …], radius }`,
//! `{ type = "voxels", voxel_size, centers = [[x, y, z], …] }`. Unknown keys are errors;
//! so are negative or non-finite sizes, non-unit quaternions and duplicate object names —
//! each error names the file, the key and the value. Relative URDF/SRDF/model paths are
//! resolved against the scene file's folder.

use std::path::{Path, PathBuf};

use evade_kinematics::{Joints, Pose, RobotModel};
use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::robots::BuiltinRobot;
use crate::shape::{Object, Shape};
use crate::{CollisionModel, GeometryError, RobotBody};

/// A cylindrical tool on the flange: radius and length along the flange z axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolGeometry {
    /// Cylinder radius, metres.
    pub radius: f64,
    /// Length from the flange face along the flange z axis, metres.
    pub length: f64,
}

/// Where a URDF robot comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum UrdfSource {
    /// Files on disk.
    Files {
        /// The URDF file.
        urdf: PathBuf,
        /// The optional SRDF (`disable_collisions` pairs).
        srdf: Option<PathBuf>,
    },
    /// A description embedded in the binary ([`crate::robots`]); `urdf = "builtin:NAME"` in a
    /// scene file.
    Builtin(&'static BuiltinRobot),
}

impl UrdfSource {
    /// Files on disk.
    pub fn files(urdf: impl Into<PathBuf>, srdf: Option<PathBuf>) -> UrdfSource {
        UrdfSource::Files {
            urdf: urdf.into(),
            srdf,
        }
    }

    /// `builtin:NAME` for an embedded robot, else the file: the URDF flag's own syntax. An
    /// embedded robot brings its SRDF, so `srdf` must then be `None`.
    pub fn from_flag(urdf: &str, srdf: Option<PathBuf>) -> Result<UrdfSource, GeometryError> {
        let Some(name) = urdf.strip_prefix(crate::robots::BUILTIN_PREFIX) else {
            return Ok(UrdfSource::files(urdf, srdf));
        };
        let robot = crate::robots::builtin_robot(name).ok_or_else(|| GeometryError::Robot {
            path: urdf.to_string(),
            message: format!(
                "no embedded robot `{name}` (there are: {})",
                crate::robots::BUILTIN_ROBOTS
                    .iter()
                    .map(|r| format!("builtin:{}", r.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })?;
        if let Some(s) = srdf {
            return Err(GeometryError::Robot {
                path: s.display().to_string(),
                message: format!("{urdf} brings its own SRDF; give no SRDF with it"),
            });
        }
        Ok(UrdfSource::Builtin(robot))
    }

    /// The URDF as a scene file or flag names it (`builtin:NAME` or the path).
    pub fn urdf_name(&self) -> String {
        match self {
            UrdfSource::Files { urdf, .. } => urdf.display().to_string(),
            UrdfSource::Builtin(r) => format!("{}{}", crate::robots::BUILTIN_PREFIX, r.name),
        }
    }

    /// The SRDF file, for file sources that have one.
    pub fn srdf_file(&self) -> Option<&Path> {
        match self {
            UrdfSource::Files { srdf, .. } => srdf.as_deref(),
            UrdfSource::Builtin(_) => None,
        }
    }

    /// The collision body.
    pub fn body(&self) -> Result<RobotBody, GeometryError> {
        match self {
            UrdfSource::Files { urdf, srdf } => RobotBody::from_urdf_file(urdf, srdf.as_deref()),
            UrdfSource::Builtin(r) => r.body(),
        }
    }
}

/// The robot of a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotSpec {
    /// The UR model: kinematics, limits, speeds. For a URDF robot it still supplies speed and
    /// acceleration limits (set it to the matching model, e.g. `ur5`); the collision body and
    /// forward kinematics come from the URDF.
    pub model: RobotModel,
    /// A URDF (+ SRDF) collision body instead of the built-in UR housings.
    pub urdf: Option<UrdfSource>,
    /// `world_from_base`. evade works in the base frame; this only places the robot in the
    /// world for objects given in the world frame and for rendering.
    pub base_pose: Pose,
    /// `flange_from_tcp`.
    pub tcp: Pose,
    /// A cylindrical tool on the flange (built-in UR bodies only; a URDF carries its tool).
    pub tool: Option<ToolGeometry>,
    /// Which sphere cover of the housings a built-in body uses (a URDF brings its own).
    pub collision: CollisionModel,
}

impl RobotSpec {
    /// A built-in UR model, base at the world origin, TCP at the flange, no tool.
    pub fn ur(model: RobotModel) -> RobotSpec {
        RobotSpec {
            model,
            urdf: None,
            base_pose: Pose::IDENTITY,
            tcp: Pose::IDENTITY,
            tool: None,
            collision: CollisionModel::Fast,
        }
    }

    /// The collision body: UR housings spherised, or the URDF (+ SRDF) robot.
    pub fn body(&self) -> Result<RobotBody, GeometryError> {
        match &self.urdf {
            None => Ok(RobotBody::ur_with(
                &self.model,
                self.tool.as_ref(),
                self.collision,
            )),
            Some(src) => {
                if self.tool.is_some() {
                    return Err(GeometryError::Robot {
                        path: src.urdf_name(),
                        message: "robot.tool is only for built-in UR bodies; a URDF robot \
                                  carries its tool geometry in the URDF"
                            .into(),
                    });
                }
                src.body()
            }
        }
    }
}

/// A robot cell: the robot, the obstacles, the allowed contacts and optionally a task.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The robot.
    pub robot: RobotSpec,
    /// Obstacles, poses in the robot base frame.
    pub objects: Vec<Object>,
    /// `(link, object)` pairs that may touch (e.g. `("base_link", "table")`). An object name
    /// may also be a link name, which disables that self-collision pair.
    pub allowed_contacts: Vec<(String, String)>,
    /// Start configuration, radians.
    pub start: Option<Joints>,
    /// Goal configuration, radians.
    pub goal: Option<Joints>,
}

/// A pose as written in files: a position and at most one rotation form.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Metres; default origin.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<[f64; 3]>,
    /// Roll, pitch, yaw (x-y-z fixed axes), radians.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rpy: Option<[f64; 3]>,
    /// Rotation vector (axis × angle), radians, as UR controllers use.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotvec: Option<[f64; 3]>,
    /// Unit quaternion `[x, y, z, w]` (ROS order).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<[f64; 4]>,
}

impl PoseSpec {
    /// The pose, or `(subkey, message)` naming what is wrong.
    pub fn to_pose(&self) -> Result<Pose, (String, String)> {
        let position = self.position.unwrap_or([0.0; 3]);
        if position.iter().any(|v| !v.is_finite()) {
            return Err(("position".into(), format!("{position:?} is not finite")));
        }
        let forms = [
            self.rpy.is_some(),
            self.rotvec.is_some(),
            self.quaternion.is_some(),
        ];
        if forms.iter().filter(|f| **f).count() > 1 {
            return Err((
                "rpy/rotvec/quaternion".into(),
                "give at most one rotation form".into(),
            ));
        }
        if let Some(rpy) = self.rpy {
            if rpy.iter().any(|v| !v.is_finite()) {
                return Err(("rpy".into(), format!("{rpy:?} is not finite")));
            }
            return Ok(Pose::from_rpy(position, rpy));
        }
        if let Some(r) = self.rotvec {
            if r.iter().any(|v| !v.is_finite()) {
                return Err(("rotvec".into(), format!("{r:?} is not finite")));
            }
            return Ok(Pose::from_ur([
                position[0],
                position[1],
                position[2],
                r[0],
                r[1],
                r[2],
            ]));
        }
        if let Some(q) = self.quaternion {
            return Pose::from_quaternion(position, q).map_err(|e| {
                (
                    "quaternion".into(),
                    format!(
                        "{q:?}: {}",
                        e.to_string().trim_start_matches("invalid pose: ")
                    ),
                )
            });
        }
        Ok(Pose::from_translation(DVec3::from_array(position)))
    }

    /// Position plus roll-pitch-yaw (the form [`Scene::to_toml`] writes; rotation omitted if
    /// it is the identity).
    pub fn from_pose(pose: &Pose) -> PoseSpec {
        let identity = (pose.rotation - glam::DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .all(|v| v.abs() < 1e-15);
        PoseSpec {
            position: Some(pose.translation.to_array()),
            rpy: if identity { None } else { Some(pose.rpy()) },
            rotvec: None,
            quaternion: None,
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    start: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    goal: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    allowed_contacts: Vec<(String, String)>,
    #[serde(default)]
    robot: RobotFile,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    objects: Vec<ObjectFile>,
    /// `[[script]]`: objects that appear, move and leave (the simulated camera's; parsed and
    /// checked by `evade_camera::script`, skipped here so that every scene reader accepts a
    /// scene file that has one).
    #[serde(default, skip_serializing, rename = "script")]
    _script: Option<serde::de::IgnoredAny>,
}

#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    model: Option<ModelField>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    urdf: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    srdf: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    base_pose: Option<PoseSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    tcp: Option<PoseSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    tool: Option<ToolGeometry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    collision: Option<CollisionModel>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(untagged)]
enum ModelField {
    Name(String),
    Full(Box<RobotModel>),
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectFile {
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    label: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    color: Option<[u8; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frame: Option<String>,
    #[serde(default)]
    pose: PoseSpec,
    shape: Shape,
}

fn invalid(path: &str, key: impl Into<String>, message: impl Into<String>) -> GeometryError {
    GeometryError::Invalid {
        path: path.to_string(),
        key: key.into(),
        message: message.into(),
    }
}

fn joints_of(path: &str, key: &str, v: &[f64]) -> Result<Joints, GeometryError> {
    if v.len() != 6 {
        return Err(invalid(
            path,
            key,
            format!("{v:?} has {} values, expected 6 joint angles", v.len()),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(invalid(
            path,
            format!("{key}[{i}]"),
            format!("{} is not finite", v[i]),
        ));
    }
    Ok([v[0], v[1], v[2], v[3], v[4], v[5]])
}

fn resolve(base_dir: Option<&Path>, p: &str) -> PathBuf {
    let path = PathBuf::from(p);
    match base_dir {
        Some(dir) if path.is_relative() => dir.join(path),
        _ => path,
    }
}

impl SceneFile {
    fn into_scene(self, path: &str, base_dir: Option<&Path>) -> Result<Scene, GeometryError> {
        let robot = &self.robot;
        let model = match &robot.model {
            None => RobotModel::ur3(),
            Some(ModelField::Name(n)) => {
                let resolved = if evade_kinematics::BUILTIN_MODELS
                    .contains(&n.to_ascii_lowercase().as_str())
                {
                    n.clone()
                } else {
                    resolve(base_dir, n).display().to_string()
                };
                RobotModel::from_name_or_file(&resolved)
                    .map_err(|e| invalid(path, "robot.model", format!("`{n}`: {e}")))?
            }
            Some(ModelField::Full(m)) => {
                m.validate()
                    .map_err(|e| invalid(path, "robot.model", e.to_string()))?;
                (**m).clone()
            }
        };
        let urdf = match (&robot.urdf, &robot.srdf) {
            (Some(u), s) if u.starts_with(crate::robots::BUILTIN_PREFIX) => Some(
                UrdfSource::from_flag(u, s.as_deref().map(PathBuf::from))
                    .map_err(|e| invalid(path, "robot.urdf", e.to_string()))?,
            ),
            (Some(u), s) => Some(UrdfSource::files(
                resolve(base_dir, u),
                s.as_deref().map(|s| resolve(base_dir, s)),
            )),
            (None, Some(_)) => {
                return Err(invalid(
                    path,
                    "robot.srdf",
                    "an SRDF needs a URDF (robot.urdf)",
                ));
            }
            (None, None) => None,
        };
        let pose_of = |key: &str, spec: &Option<PoseSpec>| -> Result<Pose, GeometryError> {
            match spec {
                None => Ok(Pose::IDENTITY),
                Some(s) => s
                    .to_pose()
                    .map_err(|(k, m)| invalid(path, format!("{key}.{k}"), m)),
            }
        };
        let base_pose = pose_of("robot.base_pose", &robot.base_pose)?;
        let tcp = pose_of("robot.tcp", &robot.tcp)?;
        if let Some(t) = &robot.tool {
            for (k, v) in [("radius", t.radius), ("length", t.length)] {
                if !(v.is_finite() && v > 0.0) {
                    return Err(invalid(
                        path,
                        format!("robot.tool.{k}"),
                        format!("{v} must be a positive length in metres"),
                    ));
                }
            }
        }
        let base_from_world = base_pose.inverse();
        let mut objects = Vec::with_capacity(self.objects.len());
        for (i, o) in self.objects.into_iter().enumerate() {
            let key = format!("objects[{i}]");
            if o.name.trim().is_empty() {
                return Err(invalid(path, format!("{key}.name"), "name is empty"));
            }
            let key = format!("objects[{i}] (`{}`)", o.name);
            o.shape
                .validate()
                .map_err(|(k, m)| invalid(path, format!("{key}.shape.{k}"), m))?;
            let pose = o
                .pose
                .to_pose()
                .map_err(|(k, m)| invalid(path, format!("{key}.pose.{k}"), m))?;
            let pose = match o.frame.as_deref() {
                None | Some("base") => pose,
                Some("world") => base_from_world * pose,
                Some(other) => {
                    return Err(invalid(
                        path,
                        format!("{key}.frame"),
                        format!("`{other}`: expected \"base\" or \"world\""),
                    ));
                }
            };
            if objects.iter().any(|x: &Object| x.name == o.name) {
                return Err(invalid(
                    path,
                    format!("{key}.name"),
                    format!("`{}` is used twice; object names must be unique", o.name),
                ));
            }
            objects.push(Object {
                name: o.name,
                shape: o.shape,
                pose,
                label: o.label,
                color: o.color,
            });
        }
        for (i, (link, object)) in self.allowed_contacts.iter().enumerate() {
            if link.is_empty() || object.is_empty() {
                return Err(invalid(
                    path,
                    format!("allowed_contacts[{i}]"),
                    "link and object names must not be empty",
                ));
            }
        }
        Ok(Scene {
            robot: RobotSpec {
                model,
                urdf,
                base_pose,
                tcp,
                tool: robot.tool,
                collision: robot.collision.unwrap_or_default(),
            },
            objects,
            allowed_contacts: self.allowed_contacts,
            start: self
                .start
                .as_deref()
                .map(|v| joints_of(path, "start", v))
                .transpose()?,
            goal: self
                .goal
                .as_deref()
                .map(|v| joints_of(path, "goal", v))
                .transpose()?,
        })
    }
}

/// Seed-cell colours (sRGB): the seed's colour-search targets.
const ORANGE: [u8; 3] = [250, 120, 20];
const MAHOGANY: [u8; 3] = [130, 70, 0];

impl Scene {
    /// A scene with only a robot.
    pub fn empty(robot: RobotSpec) -> Scene {
        Scene {
            robot,
            objects: Vec::new(),
            allowed_contacts: Vec::new(),
            start: None,
            goal: None,
        }
    }

    /// The seed's cell (thesis annex 1), in the UR3 base frame:
    ///
    /// - `table`: box 1 × 0.75 × 0.05 m centred at [0, 0.375, −0.035] (top at z = −0.01; the
    ///   base stands on it, so `base_link`–`table` contact is allowed),
    /// - `wall`: box 1 × 0.05 × 1 m centred at [0, −0.2, 0.1],
    /// - `orange_cylinder` (label `obj1`): r 0.08 m, h 0.20 m, standing on the table at
    ///   [0.0, 0.30],
    /// - `red_cylinder` (label `obj2`): r 0.04 m, h 0.08 m, standing on the table at
    ///   [0.17, 0.24],
    /// - a gripper tool: cylinder r 0.04 m, 0.155 m along the flange z axis, TCP at its tip,
    /// - start and goal with the TCP 6 cm above the table top on either side of the cylinders,
    ///   gripper pointing down: the straight joint-space motion between them (mostly a base
    ///   rotation) sweeps through both cylinders, so a plan must go over or around them.
    pub fn seed_cell() -> Scene {
        let table_top = -0.01;
        let cylinder = |name: &str, label: &str, color, x: f64, y: f64, r: f64, h: f64| Object {
            name: name.into(),
            shape: Shape::Cylinder {
                radius: r,
                height: h,
            },
            pose: Pose::from_translation(DVec3::new(x, y, table_top + h / 2.0)),
            label: Some(label.into()),
            color: Some(color),
        };
        Scene {
            robot: RobotSpec {
                model: RobotModel::ur3(),
                urdf: None,
                base_pose: Pose::IDENTITY,
                tcp: Pose::from_translation(DVec3::new(0.0, 0.0, 0.155)),
                tool: Some(ToolGeometry {
                    radius: 0.04,
                    length: 0.155,
                }),
                collision: CollisionModel::Fast,
            },
            objects: vec![
                Object {
                    name: "table".into(),
                    shape: Shape::Box {
                        size: DVec3::new(1.0, 0.75, 0.05),
                    },
                    pose: Pose::from_translation(DVec3::new(0.0, 0.375, -0.035)),
                    label: Some("table".into()),
                    color: Some([150, 110, 70]),
                },
                Object {
                    name: "wall".into(),
                    shape: Shape::Box {
                        size: DVec3::new(1.0, 0.05, 1.0),
                    },
                    pose: Pose::from_translation(DVec3::new(0.0, -0.2, 0.1)),
                    label: Some("wall".into()),
                    color: Some([200, 200, 200]),
                },
                cylinder("orange_cylinder", "obj1", ORANGE, 0.0, 0.30, 0.08, 0.20),
                cylinder("red_cylinder", "obj2", MAHOGANY, 0.17, 0.24, 0.04, 0.08),
            ],
            allowed_contacts: vec![("base_link".into(), "table".into())],
            start: Some(SEED_START),
            goal: Some(SEED_GOAL),
        }
    }

    /// An object by name.
    pub fn object(&self, name: &str) -> Option<&Object> {
        self.objects.iter().find(|o| o.name == name)
    }

    /// Reads a scene file: JSON if the extension is `.json`, TOML otherwise.
    pub fn from_file(path: &Path) -> Result<Scene, GeometryError> {
        let text = std::fs::read_to_string(path).map_err(|e| GeometryError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let name = path.display().to_string();
        let dir = path.parent();
        if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            Scene::from_json_str(&text, &name, dir)
        } else {
            Scene::from_toml_str(&text, &name, dir)
        }
    }

    /// Parses TOML text; `name` is used in errors, `base_dir` resolves relative paths.
    pub fn from_toml_str(
        text: &str,
        name: &str,
        base_dir: Option<&Path>,
    ) -> Result<Scene, GeometryError> {
        let file: SceneFile = toml::from_str(text).map_err(|e| GeometryError::Parse {
            path: name.to_string(),
            message: e.to_string(),
        })?;
        file.into_scene(name, base_dir)
    }

    /// Parses JSON text (same keys as TOML).
    pub fn from_json_str(
        text: &str,
        name: &str,
        base_dir: Option<&Path>,
    ) -> Result<Scene, GeometryError> {
        let file: SceneFile = serde_json::from_str(text).map_err(|e| GeometryError::Parse {
            path: name.to_string(),
            message: e.to_string(),
        })?;
        file.into_scene(name, base_dir)
    }

    fn to_file(&self) -> SceneFile {
        let model =
            if RobotModel::builtin(&self.robot.model.name).is_ok_and(|m| m == self.robot.model) {
                ModelField::Name(self.robot.model.name.clone())
            } else {
                ModelField::Full(Box::new(self.robot.model.clone()))
            };
        let pose_opt = |p: &Pose| (*p != Pose::IDENTITY).then(|| PoseSpec::from_pose(p));
        SceneFile {
            start: self.start.map(|q| q.to_vec()),
            goal: self.goal.map(|q| q.to_vec()),
            allowed_contacts: self.allowed_contacts.clone(),
            robot: RobotFile {
                model: Some(model),
                urdf: self.robot.urdf.as_ref().map(UrdfSource::urdf_name),
                srdf: self
                    .robot
                    .urdf
                    .as_ref()
                    .and_then(UrdfSource::srdf_file)
                    .map(|s| s.display().to_string()),
                base_pose: pose_opt(&self.robot.base_pose),
                tcp: pose_opt(&self.robot.tcp),
                tool: self.robot.tool,
                collision: (self.robot.collision != CollisionModel::Fast)
                    .then_some(self.robot.collision),
            },
            objects: self
                .objects
                .iter()
                .map(|o| ObjectFile {
                    name: o.name.clone(),
                    label: o.label.clone(),
                    color: o.color,
                    frame: None,
                    pose: PoseSpec::from_pose(&o.pose),
                    shape: o.shape.clone(),
                })
                .collect(),
            _script: None,
        }
    }

    /// The scene as TOML (objects in the base frame, poses as position + rpy).
    pub fn to_toml(&self) -> String {
        // Serialising plain structs of numbers and strings to TOML cannot fail.
        toml::to_string(&self.to_file()).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }

    /// The scene as pretty JSON (same keys as TOML).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.to_file())
            .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Writes the scene (JSON if the extension is `.json`, else TOML) through a temporary
    /// file renamed into place, so a reader never sees half a file.
    pub fn write(&self, path: &Path) -> Result<(), GeometryError> {
        let text = if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        {
            self.to_json()
        } else {
            self.to_toml()
        };
        let io = |e: std::io::Error| GeometryError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }
}

/// Seed-cell start: TCP at about [−0.27, 0.20, 0.05] m, gripper pointing down (elbow up).
const SEED_START: Joints = [-0.978, -1.384, 1.895, -2.082, -1.571, 0.592];
/// Seed-cell goal: TCP at about [0.30, 0.18, 0.05] m, gripper pointing down (elbow up).
const SEED_GOAL: Joints = [-2.928, -1.329, 1.825, -2.067, -1.571, -1.357];

/// Fuzz entry point: parses arbitrary bytes as a TOML scene; never panics.
pub fn fuzz_scene_toml(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(scene) = Scene::from_toml_str(text, "<fuzz>", None)
    {
        let _ = scene.to_toml();
    }
}

/// Fuzz entry point: parses arbitrary bytes as a JSON scene; never panics.
pub fn fuzz_scene_json(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = Scene::from_json_str(text, "<fuzz>", None);
    }
}
