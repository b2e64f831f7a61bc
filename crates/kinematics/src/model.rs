//! Robot models of the UR family: Denavit–Hartenberg parameters, joint position limits, joint
//! speed and acceleration limits; built-in models by name and custom models from TOML/JSON.

use std::f64::consts::{PI, TAU};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::KinematicsError;

/// Six joint angles in radians, base first.
pub type Joints = [f64; 6];

/// The six standard-DH lengths of a UR arm, metres (the α column is fixed for the UR family:
/// `[π/2, 0, 0, π/2, −π/2, 0]`, all other `a`/`d` are zero).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dh {
    /// Base to shoulder height.
    pub d1: f64,
    /// Upper-arm length (negative in UR's convention).
    pub a2: f64,
    /// Forearm length (negative in UR's convention).
    pub a3: f64,
    /// Shoulder offset along the parallel joint axes, to wrist 1.
    pub d4: f64,
    /// Wrist 1 to wrist 2.
    pub d5: f64,
    /// Wrist 2 to the flange.
    pub d6: f64,
}

/// The α column of the UR family's standard DH table.
pub const DH_ALPHA: [f64; 6] = [PI / 2.0, 0.0, 0.0, PI / 2.0, -PI / 2.0, 0.0];

/// A UR-family arm: geometry and limits. Cheap to copy; shared by every stage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotModel {
    /// Model name, e.g. `"ur3"`.
    pub name: String,
    /// Standard DH lengths.
    pub dh: Dh,
    /// Joint position limits `[lower, upper]`, radians.
    pub position_limits: [[f64; 2]; 6],
    /// Maximum joint speeds, rad/s.
    pub max_speed: Joints,
    /// Typical (default) joint accelerations, rad/s² (URScript `movej` default 1.4).
    pub acceleration: Joints,
}

/// Names accepted by [`RobotModel::builtin`].
pub const BUILTIN_MODELS: [&str; 7] = ["ur3", "ur3e", "ur5", "ur5e", "ur10", "ur10e", "ur16e"];

const LIMITS_360: [[f64; 2]; 6] = [[-TAU, TAU]; 6];
const DEG180: f64 = PI;
const DEG360: f64 = TAU;
const DEG120: f64 = 2.0 * PI / 3.0;
/// The UR joint names, base first, as Universal Robots' description files (ur_description,
/// ur_robot_driver, MoveIt configurations) name them.
pub const UR_JOINT_NAMES: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];

/// URScript `movej`'s default joint acceleration, rad/s².
pub const MOVEJ_DEFAULT_ACCELERATION: f64 = 1.4;

impl RobotModel {
    /// A built-in model by (case-insensitive) name: see [`BUILTIN_MODELS`].
    ///
    /// DH values are Universal Robots' published ones. Speeds are the data-sheet maxima.
    /// Position limits are ±360° for every joint (the CB3 UR3's unlimited wrist 3 is held to
    /// ±360° too, which is conservative).
    pub fn builtin(name: &str) -> Result<RobotModel, KinematicsError> {
        let lower = name.to_ascii_lowercase();
        let (dh, max_speed) = match lower.as_str() {
            "ur3" => (
                Dh {
                    d1: 0.1519,
                    a2: -0.24365,
                    a3: -0.21325,
                    d4: 0.11235,
                    d5: 0.08535,
                    d6: 0.0819,
                },
                [DEG180, DEG180, DEG180, DEG360, DEG360, DEG360],
            ),
            "ur3e" => (
                Dh {
                    d1: 0.15185,
                    a2: -0.24355,
                    a3: -0.2132,
                    d4: 0.13105,
                    d5: 0.08535,
                    d6: 0.0921,
                },
                [DEG180, DEG180, DEG180, DEG360, DEG360, DEG360],
            ),
            "ur5" => (
                Dh {
                    d1: 0.089159,
                    a2: -0.425,
                    a3: -0.39225,
                    d4: 0.10915,
                    d5: 0.09465,
                    d6: 0.0823,
                },
                [DEG180; 6],
            ),
            "ur5e" => (
                Dh {
                    d1: 0.1625,
                    a2: -0.425,
                    a3: -0.3922,
                    d4: 0.1333,
                    d5: 0.0997,
                    d6: 0.0996,
                },
                [DEG180; 6],
            ),
            "ur10" => (
                Dh {
                    d1: 0.1273,
                    a2: -0.612,
                    a3: -0.5723,
                    d4: 0.163941,
                    d5: 0.1157,
                    d6: 0.0922,
                },
                [DEG120, DEG120, DEG180, DEG180, DEG180, DEG180],
            ),
            "ur10e" => (
                Dh {
                    d1: 0.1807,
                    a2: -0.6127,
                    a3: -0.57155,
                    d4: 0.17415,
                    d5: 0.11985,
                    d6: 0.11655,
                },
                [DEG120, DEG120, DEG180, DEG180, DEG180, DEG180],
            ),
            "ur16e" => (
                Dh {
                    d1: 0.1807,
                    a2: -0.4784,
                    a3: -0.36,
                    d4: 0.17415,
                    d5: 0.11985,
                    d6: 0.11655,
                },
                [DEG120, DEG120, DEG180, DEG180, DEG180, DEG180],
            ),
            _ => return Err(KinematicsError::UnknownRobot(name.to_string())),
        };
        Ok(RobotModel {
            name: lower,
            dh,
            position_limits: LIMITS_360,
            max_speed,
            acceleration: [MOVEJ_DEFAULT_ACCELERATION; 6],
        })
    }

    /// The seed's robot, the default everywhere.
    pub fn ur3() -> RobotModel {
        // The name is one of BUILTIN_MODELS, so this cannot fail.
        Self::builtin("ur3").unwrap_or_else(|_| unreachable!("ur3 is built in"))
    }

    /// A built-in name, or a path to a TOML (`.toml`) or JSON file with a custom model.
    pub fn from_name_or_file(spec: &str) -> Result<RobotModel, KinematicsError> {
        if BUILTIN_MODELS.contains(&spec.to_ascii_lowercase().as_str()) {
            return Self::builtin(spec);
        }
        let path = Path::new(spec);
        if path.exists() {
            return Self::from_file(path);
        }
        Err(KinematicsError::UnknownRobot(spec.to_string()))
    }

    /// Reads a custom model. TOML unless the extension is `.json`. The file may name a
    /// built-in model in `base` and override any field of it; unknown keys are errors.
    ///
    /// ```toml
    /// base = "ur3"
    /// name = "ur3-calibrated"
    /// dh = { d1 = 0.1519, a2 = -0.24365, a3 = -0.21325, d4 = 0.11235, d5 = 0.08535, d6 = 0.0819 }
    /// max_speed = [3.14, 3.14, 3.14, 6.28, 6.28, 6.28]
    /// ```
    pub fn from_file(path: &Path) -> Result<RobotModel, KinematicsError> {
        let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        let file: ModelFile = if is_json {
            serde_json::from_str(&text).map_err(|e| KinematicsError::Parse {
                path: path.display().to_string(),
                message: e.to_string(),
            })?
        } else {
            toml::from_str(&text).map_err(|e| KinematicsError::Parse {
                path: path.display().to_string(),
                message: e.to_string(),
            })?
        };
        let model = file.into_model().map_err(|e| match e {
            KinematicsError::InvalidModel(m) => {
                KinematicsError::InvalidModel(format!("{}: {m}", path.display()))
            }
            other => other,
        })?;
        Ok(model)
    }

    /// Checks that every value is finite and physically meaningful.
    pub fn validate(&self) -> Result<(), KinematicsError> {
        let dh = [
            ("dh.d1", self.dh.d1),
            ("dh.a2", self.dh.a2),
            ("dh.a3", self.dh.a3),
            ("dh.d4", self.dh.d4),
            ("dh.d5", self.dh.d5),
            ("dh.d6", self.dh.d6),
        ];
        for (key, v) in dh {
            if !v.is_finite() || v.abs() > 10.0 {
                return Err(KinematicsError::InvalidModel(format!(
                    "{key} = {v} is not a length in metres"
                )));
            }
        }
        if self.dh.a2.abs() < 1e-6 || self.dh.a3.abs() < 1e-6 {
            return Err(KinematicsError::InvalidModel(format!(
                "dh.a2 = {} and dh.a3 = {} must be non-zero (upper arm and forearm lengths)",
                self.dh.a2, self.dh.a3
            )));
        }
        if self.dh.d6.abs() < 1e-6 {
            return Err(KinematicsError::InvalidModel(format!(
                "dh.d6 = {} must be non-zero",
                self.dh.d6
            )));
        }
        for (i, [lo, hi]) in self.position_limits.iter().enumerate() {
            if !lo.is_finite() || !hi.is_finite() || lo >= hi {
                return Err(KinematicsError::InvalidModel(format!(
                    "position_limits[{i}] = [{lo}, {hi}] is not an interval"
                )));
            }
        }
        for (i, v) in self.max_speed.iter().enumerate() {
            if !v.is_finite() || *v <= 0.0 {
                return Err(KinematicsError::InvalidModel(format!(
                    "max_speed[{i}] = {v} must be positive"
                )));
            }
        }
        for (i, v) in self.acceleration.iter().enumerate() {
            if !v.is_finite() || *v <= 0.0 {
                return Err(KinematicsError::InvalidModel(format!(
                    "acceleration[{i}] = {v} must be positive"
                )));
            }
        }
        Ok(())
    }

    /// Whether `q` lies within the position limits (inclusive).
    pub fn within_limits(&self, q: &Joints) -> bool {
        q.iter()
            .zip(&self.position_limits)
            .all(|(v, [lo, hi])| *v >= *lo && *v <= *hi)
    }

    /// The first joint outside its limits, as `(index, value)`.
    pub fn limit_violation(&self, q: &Joints) -> Option<(usize, f64)> {
        q.iter()
            .zip(&self.position_limits)
            .enumerate()
            .find(|(_, (v, [lo, hi]))| !(**v >= *lo && **v <= *hi))
            .map(|(i, (v, _))| (i, *v))
    }

    /// Reach: the largest distance from the shoulder axis the flange can have (metres).
    pub fn reach(&self) -> f64 {
        self.dh.a2.abs() + self.dh.a3.abs() + self.dh.d5.abs() + self.dh.d6.abs()
    }
}

/// On-disk form of a custom model: every field optional when `base` names a built-in model.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    base: Option<String>,
    name: Option<String>,
    dh: Option<Dh>,
    position_limits: Option<[[f64; 2]; 6]>,
    max_speed: Option<Joints>,
    acceleration: Option<Joints>,
}

impl ModelFile {
    fn into_model(self) -> Result<RobotModel, KinematicsError> {
        let mut model = match &self.base {
            Some(b) => RobotModel::builtin(b)?,
            None => {
                let missing: Vec<&str> = [
                    ("name", self.name.is_none()),
                    ("dh", self.dh.is_none()),
                    ("max_speed", self.max_speed.is_none()),
                ]
                .iter()
                .filter(|(_, m)| *m)
                .map(|(k, _)| *k)
                .collect();
                if !missing.is_empty() {
                    return Err(KinematicsError::InvalidModel(format!(
                        "without `base`, the keys {missing:?} are required"
                    )));
                }
                RobotModel {
                    name: String::new(),
                    dh: Dh {
                        d1: 0.0,
                        a2: 0.0,
                        a3: 0.0,
                        d4: 0.0,
                        d5: 0.0,
                        d6: 0.0,
                    },
                    position_limits: LIMITS_360,
                    max_speed: [0.0; 6],
                    acceleration: [MOVEJ_DEFAULT_ACCELERATION; 6],
                }
            }
        };
        if let Some(n) = self.name {
            model.name = n;
        }
        if let Some(d) = self.dh {
            model.dh = d;
        }
        if let Some(l) = self.position_limits {
            model.position_limits = l;
        }
        if let Some(s) = self.max_speed {
            model.max_speed = s;
        }
        if let Some(a) = self.acceleration {
            model.acceleration = a;
        }
        model.validate()?;
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_is_valid() {
        for name in BUILTIN_MODELS {
            let m = RobotModel::builtin(name).unwrap();
            m.validate().unwrap();
            assert_eq!(m.name, name);
        }
        assert!(RobotModel::builtin("UR5E").is_ok());
        let err = RobotModel::builtin("ur42").unwrap_err().to_string();
        assert!(err.contains("ur42") && err.contains("ur16e"), "{err}");
    }

    #[test]
    fn custom_model_files() {
        let dir = std::env::temp_dir().join(format!("evade-kin-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let toml_path = dir.join("m.toml");
        std::fs::write(
            &toml_path,
            "base = \"ur3\"\nname = \"mine\"\nmax_speed = [1, 1, 1, 2, 2, 2]\n",
        )
        .unwrap();
        let m = RobotModel::from_file(&toml_path).unwrap();
        assert_eq!(m.name, "mine");
        assert_eq!(m.max_speed[3], 2.0);
        assert_eq!(m.dh, RobotModel::ur3().dh);

        let json_path = dir.join("m.json");
        std::fs::write(&json_path, r#"{"name":"x","dh":{"d1":0.1,"a2":-0.3,"a3":-0.2,"d4":0.1,"d5":0.08,"d6":0.08},"max_speed":[1,1,1,1,1,1]}"#).unwrap();
        assert_eq!(RobotModel::from_file(&json_path).unwrap().dh.a2, -0.3);

        std::fs::write(&toml_path, "base = \"ur3\"\nspeeds = [1]\n").unwrap();
        let err = RobotModel::from_file(&toml_path).unwrap_err().to_string();
        assert!(err.contains("speeds") && err.contains("m.toml"), "{err}");

        std::fs::write(
            &toml_path,
            "base = \"ur3\"\nmax_speed = [1, 1, 1, -2, 2, 2]\n",
        )
        .unwrap();
        let err = RobotModel::from_file(&toml_path).unwrap_err().to_string();
        assert!(
            err.contains("max_speed[3]") && err.contains("m.toml"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
