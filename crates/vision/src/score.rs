//! Perceived obstacles scored against the objects really there (a simulated frame's ground
//! truth, [`evade_camera::scenario::Truth`]), in the terms of the perception targets:
//!
//! - each known cylinder (obj1, obj2): the nearest reported cylinder of its label, and its
//!   centre, diameter and height errors (target ≤ 1 cm each);
//! - each object, known or not: the share of its volume inside some reported obstacle (the
//!   safety figure; target ≥ 95 % for unknown objects);
//! - each reported obstacle: whether it lies near any object at all (no obstacle where there
//!   is none).
//!
//! An object the camera barely sees (hidden behind others) cannot be measured: objects with
//! fewer visible pixels than [`ScoreConfig::min_visible_fraction`] of their rough unoccluded
//! silhouette are listed as unmeasured and not scored.

use glam::DVec3;
use serde::Serialize;

use evade_geometry::{Object, Shape};

use crate::obstacle::{Obstacle, ObstacleLabel, ShapeKind};

/// Tolerances and thresholds of the scoring.
#[derive(Clone, Debug, PartialEq)]
pub struct ScoreConfig {
    /// Objects seen with fewer pixels than this share of their unoccluded silhouette are not
    /// scored.
    pub min_visible_fraction: f64,
    /// Largest centre, diameter and height error of a known cylinder, metres.
    pub known_tolerance: f64,
    /// A same-label cylinder farther than this from a known object's centre is not its fit.
    pub match_distance: f64,
    /// Smallest covered share of an unknown object's volume.
    pub min_coverage: f64,
    /// An obstacle whose centre is farther than this from every object is a false one.
    pub false_distance: f64,
}

impl Default for ScoreConfig {
    fn default() -> Self {
        ScoreConfig {
            min_visible_fraction: 1.0 / 3.0,
            known_tolerance: 0.01,
            match_distance: 0.05,
            min_coverage: 0.95,
            false_distance: 0.2,
        }
    }
}

/// One object of the scene to score against.
#[derive(Clone, Copy, Debug)]
pub struct TruthItem<'a> {
    /// The object (its label `obj1` / `obj2` makes it a known cylinder).
    pub object: &'a Object,
    /// Its visible pixels in the frame, if known (`None`: assumed fully visible).
    pub visible_pixels: Option<u64>,
}

/// A known cylinder's fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KnownScore {
    /// Object name.
    pub name: String,
    /// `obj1` or `obj2`.
    pub label: String,
    /// Centre error of the nearest same-label cylinder, metres (`None`: none within
    /// [`ScoreConfig::match_distance`]).
    pub centre_error: Option<f64>,
    /// Diameter error, metres.
    pub diameter_error: Option<f64>,
    /// Height error, metres.
    pub height_error: Option<f64>,
    /// Share of the object's volume inside some obstacle.
    pub coverage: f64,
}

impl KnownScore {
    /// Found, and every error within `tolerance`.
    pub fn within(&self, tolerance: f64) -> bool {
        [self.centre_error, self.diameter_error, self.height_error]
            .iter()
            .all(|e| e.is_some_and(|e| e <= tolerance))
    }
}

/// An unknown object's cover.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UnknownScore {
    /// Object name.
    pub name: String,
    /// Share of its volume inside some obstacle.
    pub coverage: f64,
}

/// The score of one frame's obstacles.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FrameScore {
    /// The known cylinders seen well enough to measure.
    pub known: Vec<KnownScore>,
    /// The other objects seen well enough to measure.
    pub unknown: Vec<UnknownScore>,
    /// Objects too hidden to measure.
    pub unmeasured: Vec<String>,
    /// Indices of obstacles near no object.
    pub false_obstacles: Vec<usize>,
    /// Obstacles reported.
    pub obstacles: usize,
    /// Their total volume, m³ (overlaps counted twice): what the planner may not enter.
    pub obstacle_volume: f64,
    /// Objects in the scene (table and wall excluded).
    pub objects: usize,
}

/// Scores `obstacles` against `truth` (table and wall are skipped: the pipeline removes
/// them as structure). `viewpoint` and `fx` (pixels) estimate each object's unoccluded
/// silhouette for [`ScoreConfig::min_visible_fraction`].
pub fn score_frame(
    truth: &[TruthItem<'_>],
    obstacles: &[Obstacle],
    viewpoint: DVec3,
    fx: f64,
    cfg: &ScoreConfig,
) -> FrameScore {
    let movable: Vec<&TruthItem> = truth
        .iter()
        .filter(|t| !matches!(t.object.label.as_deref(), Some("table" | "wall")))
        .collect();
    let mut out = FrameScore {
        obstacles: obstacles.len(),
        obstacle_volume: obstacles.iter().map(Obstacle::volume).sum(),
        objects: movable.len(),
        ..FrameScore::default()
    };
    for t in &movable {
        let o = t.object;
        let full = expected_pixels(o, viewpoint, fx);
        if t.visible_pixels
            .is_some_and(|seen| (seen as f64) < cfg.min_visible_fraction * full)
        {
            out.unmeasured.push(o.name.clone());
            continue;
        }
        let coverage = coverage(o, obstacles);
        let known = match o.label.as_deref() {
            Some("obj1") => Some(ObstacleLabel::Obj1),
            Some("obj2") => Some(ObstacleLabel::Obj2),
            _ => None,
        };
        match (known, &o.shape) {
            (Some(label), Shape::Cylinder { radius, height }) => {
                let truth_c = o.pose.translation;
                let nearest = obstacles
                    .iter()
                    .filter(|b| b.label == label && b.shape == ShapeKind::Cylinder)
                    .map(|b| (b, (DVec3::from_array(b.center) - truth_c).length()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .filter(|(_, d)| *d <= cfg.match_distance);
                let (c, d, h) = match nearest {
                    Some((b, err)) => (
                        Some(err),
                        b.radius.map(|r| (2.0 * r - 2.0 * radius).abs()),
                        b.height.map(|bh| (bh - height).abs()),
                    ),
                    None => (None, None, None),
                };
                out.known.push(KnownScore {
                    name: o.name.clone(),
                    label: label.name().to_string(),
                    centre_error: c,
                    diameter_error: d,
                    height_error: h,
                    coverage,
                });
            }
            _ => out.unknown.push(UnknownScore {
                name: o.name.clone(),
                coverage,
            }),
        }
    }
    for (i, b) in obstacles.iter().enumerate() {
        let c = DVec3::from_array(b.center);
        let near = movable
            .iter()
            .any(|t| t.object.signed_distance(c) < cfg.false_distance);
        if !near {
            out.false_obstacles.push(i);
        }
    }
    out
}

/// Rough pixel count of an object's silhouette without occlusion, seen from `viewpoint`
/// with focal length `fx` pixels.
pub fn expected_pixels(o: &Object, viewpoint: DVec3, fx: f64) -> f64 {
    let d = (o.pose.translation - viewpoint).length().max(1e-3);
    let px = fx * o.shape.bounding_radius() / d;
    2.0 * px * px
}

/// Share of a 1 cm grid of points inside the object (2 mm in from its surface) that lies
/// inside some obstacle.
pub fn coverage(o: &Object, obstacles: &[Obstacle]) -> f64 {
    let r = o.shape.bounding_radius();
    let c = o.pose.translation;
    let step = 0.01;
    let n = (r / step).ceil() as i32;
    let (mut inside, mut covered) = (0usize, 0usize);
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let p = c + DVec3::new(i as f64, j as f64, k as f64) * step + DVec3::splat(0.0025);
                if o.signed_distance(p) < -0.002 {
                    inside += 1;
                    if obstacles.iter().any(|b| b.contains(p, 0.0)) {
                        covered += 1;
                    }
                }
            }
        }
    }
    covered as f64 / inside.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use evade_kinematics::Pose;

    fn cylinder(name: &str, label: &str, at: DVec3, radius: f64, height: f64) -> Object {
        Object {
            name: name.into(),
            shape: Shape::Cylinder { radius, height },
            pose: Pose::from_translation(at),
            label: Some(label.into()),
            color: None,
        }
    }

    #[test]
    fn scores_errors_coverage_and_false_obstacles() {
        let a = cylinder("a", "obj1", DVec3::new(0.2, 0.3, 0.1), 0.08, 0.2);
        let u = cylinder("u", "unknown", DVec3::new(-0.2, 0.3, 0.05), 0.04, 0.1);
        let truth = [
            TruthItem {
                object: &a,
                visible_pixels: None,
            },
            TruthItem {
                object: &u,
                visible_pixels: None,
            },
        ];
        let fit = Obstacle::cylinder(
            ObstacleLabel::Obj1,
            DVec3::new(0.203, 0.3, 0.1),
            [0.0; 3],
            0.082,
            0.195,
            100,
            1.0,
        );
        let far = Obstacle::cylinder(
            ObstacleLabel::Obj2,
            DVec3::new(2.0, 2.0, 0.1),
            [0.0; 3],
            0.04,
            0.08,
            100,
            1.0,
        );
        let s = score_frame(
            &truth,
            &[fit, far],
            DVec3::new(0.0, 1.7, 0.1),
            540.0,
            &ScoreConfig::default(),
        );
        assert_eq!(s.known.len(), 1);
        let k = &s.known[0];
        assert!((k.centre_error.unwrap() - 0.003).abs() < 1e-9);
        assert!((k.diameter_error.unwrap() - 0.004).abs() < 1e-9);
        assert!((k.height_error.unwrap() - 0.005).abs() < 1e-9);
        assert!(k.within(0.01) && !k.within(0.004));
        assert!(k.coverage > 0.9, "{}", k.coverage);
        // Nothing covers the unknown cylinder; the far cylinder is near no object.
        assert_eq!(s.unknown.len(), 1);
        assert_eq!(s.unknown[0].coverage, 0.0);
        assert_eq!(s.false_obstacles, vec![1]);
    }

    #[test]
    fn hidden_objects_are_not_scored() {
        let a = cylinder("a", "obj2", DVec3::new(0.2, 0.3, 0.04), 0.04, 0.08);
        let truth = [TruthItem {
            object: &a,
            visible_pixels: Some(3),
        }];
        let s = score_frame(
            &truth,
            &[],
            DVec3::new(0.0, 1.7, 0.1),
            540.0,
            &ScoreConfig::default(),
        );
        assert!(s.known.is_empty());
        assert_eq!(s.unmeasured, vec!["a".to_string()]);
    }
}
