//! The obstacles perception reports, in the robot base frame, and their JSON form
//! (`{"obstacles":[{"label":…,"shape":…,…}]}`): only the fields a shape needs are written.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::VisionError;

/// What an obstacle is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleLabel {
    /// The seed's obj1 (orange cylinder).
    Obj1,
    /// The seed's obj2 (red cylinder).
    Obj2,
    /// Something no recogniser knows.
    Unknown,
}

impl ObstacleLabel {
    /// The name used in JSON and in scenes.
    pub fn name(self) -> &'static str {
        match self {
            ObstacleLabel::Obj1 => "obj1",
            ObstacleLabel::Obj2 => "obj2",
            ObstacleLabel::Unknown => "unknown",
        }
    }
}

/// Which shape an obstacle has.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeKind {
    /// `radius`, `height`, axis along the local z axis.
    Cylinder,
    /// `size` (edge lengths along local x, y, z).
    Box,
    /// `radius`.
    Sphere,
    /// Cubes of edge `voxel_size` at `centers` (base frame; `center`/`rpy` describe their
    /// bounding box centre and are informative).
    Voxels,
}

/// One obstacle in the robot base frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// What it is.
    pub label: ObstacleLabel,
    /// Its shape.
    pub shape: ShapeKind,
    /// Centre of the shape, metres.
    pub center: [f64; 3],
    /// Orientation, roll-pitch-yaw (x-y-z), radians.
    pub rpy: [f64; 3],
    /// Cylinder or sphere radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Cylinder height.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f64>,
    /// Box edge lengths.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[f64; 3]>,
    /// Voxel edge.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub voxel_size: Option<f64>,
    /// Voxel centres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centers: Option<Vec<[f64; 3]>>,
    /// Number of depth points that support the obstacle.
    pub points: usize,
    /// Confidence in 0..1.
    pub confidence: f64,
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn r3(v: DVec3) -> [f64; 3] {
    [round6(v.x), round6(v.y), round6(v.z)]
}

impl Obstacle {
    /// An upright or tilted cylinder.
    pub fn cylinder(
        label: ObstacleLabel,
        center: DVec3,
        rpy: [f64; 3],
        radius: f64,
        height: f64,
        points: usize,
        confidence: f64,
    ) -> Obstacle {
        Obstacle {
            label,
            shape: ShapeKind::Cylinder,
            center: r3(center),
            rpy: rpy.map(round6),
            radius: Some(round6(radius)),
            height: Some(round6(height)),
            size: None,
            voxel_size: None,
            centers: None,
            points,
            confidence: round6(confidence),
        }
    }

    /// A box.
    pub fn cuboid(
        label: ObstacleLabel,
        center: DVec3,
        rpy: [f64; 3],
        size: DVec3,
        points: usize,
        confidence: f64,
    ) -> Obstacle {
        Obstacle {
            label,
            shape: ShapeKind::Box,
            center: r3(center),
            rpy: rpy.map(round6),
            radius: None,
            height: None,
            size: Some(r3(size)),
            voxel_size: None,
            centers: None,
            points,
            confidence: round6(confidence),
        }
    }

    /// A set of voxels; `center` becomes the centre of their bounding box.
    pub fn voxels(
        label: ObstacleLabel,
        voxel_size: f64,
        centers: Vec<DVec3>,
        points: usize,
        confidence: f64,
    ) -> Obstacle {
        let (lo, hi) = centers.iter().fold(
            (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)),
            |(lo, hi), c| (lo.min(*c), hi.max(*c)),
        );
        let center = if centers.is_empty() {
            DVec3::ZERO
        } else {
            0.5 * (lo + hi)
        };
        Obstacle {
            label,
            shape: ShapeKind::Voxels,
            center: r3(center),
            rpy: [0.0; 3],
            radius: None,
            height: None,
            size: None,
            voxel_size: Some(round6(voxel_size)),
            centers: Some(centers.into_iter().map(r3).collect()),
            points,
            confidence: round6(confidence),
        }
    }

    /// Its volume, m³.
    pub fn volume(&self) -> f64 {
        match self.shape {
            ShapeKind::Cylinder => {
                std::f64::consts::PI
                    * self.radius.unwrap_or(0.0).powi(2)
                    * self.height.unwrap_or(0.0)
            }
            ShapeKind::Box => self.size.unwrap_or([0.0; 3]).iter().product(),
            ShapeKind::Sphere => {
                4.0 / 3.0 * std::f64::consts::PI * self.radius.unwrap_or(0.0).powi(3)
            }
            ShapeKind::Voxels => {
                self.centers.as_ref().map_or(0, Vec::len) as f64
                    * self.voxel_size.unwrap_or(0.0).powi(3)
            }
        }
    }

    /// Whether a base-frame point lies inside the obstacle (grown by `margin`).
    pub fn contains(&self, p: DVec3, margin: f64) -> bool {
        let c = DVec3::from_array(self.center);
        // Upright shapes (every fitted cylinder) need no rotation.
        let local = if self.rpy == [0.0; 3] {
            p - c
        } else {
            evade_kinematics::Pose::from_rpy(self.center, self.rpy)
                .inverse()
                .transform_point(p)
        };
        match self.shape {
            ShapeKind::Cylinder => {
                let (r, h) = (self.radius.unwrap_or(0.0), self.height.unwrap_or(0.0));
                local.truncate().length() <= r + margin && local.z.abs() <= h / 2.0 + margin
            }
            ShapeKind::Box => {
                let s =
                    DVec3::from_array(self.size.unwrap_or([0.0; 3])) * 0.5 + DVec3::splat(margin);
                local.abs().cmple(s).all()
            }
            ShapeKind::Sphere => (p - c).length() <= self.radius.unwrap_or(0.0) + margin,
            ShapeKind::Voxels => {
                let h = self.voxel_size.unwrap_or(0.0) * 0.5 + margin + 1e-9;
                self.centers.as_deref().unwrap_or(&[]).iter().any(|v| {
                    (p - DVec3::from_array(*v))
                        .abs()
                        .cmple(DVec3::splat(h))
                        .all()
                })
            }
        }
    }

    /// Checks that the fields the shape needs are present and sane.
    pub fn validate(&self) -> Result<(), VisionError> {
        let bad = |what: &str| {
            Err(VisionError::Input(format!(
                "{} obstacle: {what}",
                self.label.name()
            )))
        };
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&self.center) || !finite(&self.rpy) || !self.confidence.is_finite() {
            return bad("non-finite centre, orientation or confidence");
        }
        let pos = |v: Option<f64>| v.is_some_and(|x| x.is_finite() && x > 0.0);
        match self.shape {
            ShapeKind::Cylinder if !(pos(self.radius) && pos(self.height)) => {
                bad("cylinder needs a positive radius and height")
            }
            ShapeKind::Sphere if !pos(self.radius) => bad("sphere needs a positive radius"),
            ShapeKind::Box
                if !self
                    .size
                    .is_some_and(|s| s.iter().all(|x| x.is_finite() && *x > 0.0)) =>
            {
                bad("box needs a positive size")
            }
            ShapeKind::Voxels
                if !(pos(self.voxel_size)
                    && self
                        .centers
                        .as_ref()
                        .is_some_and(|c| c.iter().all(|v| finite(v)))) =>
            {
                bad("voxels need a positive voxel_size and finite centers")
            }
            _ => Ok(()),
        }
    }
}

/// The file `evade perceive` writes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObstacleSet {
    /// The obstacles, known objects first.
    pub obstacles: Vec<Obstacle>,
}

impl ObstacleSet {
    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|_| "{\"obstacles\":[]}".into())
    }

    /// Parses and validates an obstacle file.
    pub fn from_json(text: &str) -> Result<ObstacleSet, VisionError> {
        let set: ObstacleSet = serde_json::from_str(text)
            .map_err(|e| VisionError::Input(format!("obstacle JSON: {e}")))?;
        for o in &set.obstacles {
            o.validate()?;
        }
        Ok(set)
    }
}

/// Fuzz entry: parse obstacle JSON from raw bytes; never panics.
pub fn parse_obstacles(bytes: &[u8]) -> Result<ObstacleSet, VisionError> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| VisionError::Input(format!("obstacle JSON is not UTF-8: {e}")))?;
    ObstacleSet::from_json(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_has_only_the_fields_the_shape_needs() {
        let set = ObstacleSet {
            obstacles: vec![
                Obstacle::cylinder(
                    ObstacleLabel::Obj1,
                    DVec3::new(0.1, 0.3, 0.09),
                    [0.0; 3],
                    0.08,
                    0.2,
                    1234,
                    0.9,
                ),
                Obstacle::voxels(
                    ObstacleLabel::Unknown,
                    0.02,
                    vec![DVec3::new(0.0, 0.2, 0.05), DVec3::new(0.02, 0.2, 0.05)],
                    50,
                    0.5,
                ),
            ],
        };
        let json = set.to_json();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let o = &v["obstacles"][0];
        assert_eq!(o["label"], "obj1");
        assert_eq!(o["shape"], "cylinder");
        assert_eq!(o["radius"], 0.08);
        assert!(o.get("size").is_none() && o.get("centers").is_none());
        let u = &v["obstacles"][1];
        assert_eq!(u["shape"], "voxels");
        assert_eq!(u["centers"].as_array().unwrap().len(), 2);
        assert_eq!(ObstacleSet::from_json(&json).unwrap(), set);
    }

    #[test]
    fn containment() {
        let c = Obstacle::cylinder(
            ObstacleLabel::Obj2,
            DVec3::new(0.0, 0.0, 0.04),
            [0.0; 3],
            0.04,
            0.08,
            1,
            1.0,
        );
        assert!(c.contains(DVec3::new(0.03, 0.0, 0.07), 0.0));
        assert!(!c.contains(DVec3::new(0.05, 0.0, 0.04), 0.0));
        let b = Obstacle::cuboid(
            ObstacleLabel::Unknown,
            DVec3::ZERO,
            [0.0, 0.0, 0.5],
            DVec3::new(0.2, 0.1, 0.1),
            1,
            1.0,
        );
        assert!(b.contains(DVec3::new(0.08, 0.04, 0.0), 0.0));
        let v = Obstacle::voxels(ObstacleLabel::Unknown, 0.02, vec![DVec3::ZERO], 1, 1.0);
        assert!(v.contains(DVec3::splat(0.009), 0.0) && !v.contains(DVec3::splat(0.011), 0.0));
    }

    #[test]
    fn invalid_files_are_errors() {
        for bad in [
            "",
            "{",
            r#"{"obstacles":[{"label":"obj3","shape":"box","center":[0,0,0],"rpy":[0,0,0],"points":1,"confidence":1}]}"#,
            r#"{"obstacles":[{"label":"obj1","shape":"cylinder","center":[0,0,0],"rpy":[0,0,0],"points":1,"confidence":1}]}"#,
        ] {
            assert!(parse_obstacles(bad.as_bytes()).is_err(), "{bad}");
        }
        assert!(parse_obstacles(&[0xff, 0xfe]).is_err());
    }
}
