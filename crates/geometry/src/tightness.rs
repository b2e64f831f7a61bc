//! How tight a UR body's sphere model is around the link housings it encloses
//! ([`sphere_excess`]): per link, how far the outer surface of the link's spheres reaches
//! beyond the union of the link's housings ([`crate::ur_housings`]) — the space the checker
//! treats as occupied although the documented housings leave it free.
//!
//! Measured by sampling: each sphere's surface at a Fibonacci lattice of points; a point
//! strictly inside another sphere of the same link is not on the model's outer surface and is
//! skipped; each remaining point's outward distance is its distance to the nearest housing of
//! the link (0 inside one). The largest such distance and the mean over the sampled outer
//! surface are reported. Sampling finds the largest distance up to the lattice spacing
//! (about `radius·√(4π/n)`, a few millimetres at the default 400 points for these radii).
//!
//! Beside the sampled figures, [`LinkExcess::bound_m`] is an exact upper bound: per sphere its
//! radius less the depth of its centre inside the deepest housing of the link that holds it
//! (a ball of that depth about the centre lies inside the housings, and the sphere reaches at
//! most radius − depth beyond that ball; see [`crate::body::cover`]).

use evade_kinematics::RobotModel;
use glam::DVec3;
use serde::Serialize;

use crate::body::LocalSphere;
use crate::housing::{Housing, Link, ur_housings};
use crate::{RobotBody, ToolGeometry};

/// The excess of one link's spheres over its housings.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkExcess {
    /// Link name (`upper_arm_link`, …).
    pub link: String,
    /// Spheres of the link.
    pub spheres: usize,
    /// Housings of the link.
    pub housings: usize,
    /// Largest outward distance of the spheres' outer surface beyond the housings, metres.
    pub max_excess_m: f64,
    /// Mean outward distance over the sampled outer surface, metres.
    pub mean_excess_m: f64,
    /// Outer-surface points sampled.
    pub samples: usize,
    /// Exact upper bound on the excess, metres: the largest sphere radius less the depth of
    /// its centre inside the link's housings (radius plus distance for a centre outside them).
    pub bound_m: f64,
}

/// `n` points spread evenly on the unit sphere (Fibonacci lattice).
pub fn fibonacci_sphere(n: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let (s, c) = (golden * i as f64).sin_cos();
            DVec3::new(r * c, r * s, z)
        })
        .collect()
}

/// The excess of the built-in sphere model `cover` of `model` (with `tool`) over its
/// housings, per link with geometry, sampling `points_per_sphere` points on each sphere.
pub fn sphere_excess(
    model: &RobotModel,
    tool: Option<&ToolGeometry>,
    cover: crate::CollisionModel,
    points_per_sphere: usize,
) -> Vec<LinkExcess> {
    let body = RobotBody::ur_with(model, tool, cover);
    let housings = ur_housings(model, tool);
    let lattice = fibonacci_sphere(points_per_sphere.max(1));
    let mut out = Vec::new();
    for link in &body.sphere_model().links {
        let Some(kind) = Link::from_name(&link.name) else {
            continue;
        };
        let own: Vec<&Housing> = housings.iter().filter(|h| h.link == kind).collect();
        out.push(link_excess(&link.name, &link.spheres, &own, &lattice));
    }
    out
}

/// The excess of `spheres` over `own` (a link's housings, in the spheres' frame), sampling
/// each sphere at `lattice` (unit vectors).
pub fn link_excess(
    name: &str,
    spheres: &[LocalSphere],
    own: &[&Housing],
    lattice: &[DVec3],
) -> LinkExcess {
    // Housings of a link live in the link's frame (as the sphere model does).
    let inverse: Vec<_> = own.iter().map(|h| h.frame_from_shape.inverse()).collect();
    let signed = |p: DVec3| {
        own.iter()
            .zip(&inverse)
            .map(|(h, inv)| h.shape.signed_distance(inv.transform_point(p)))
            .fold(f64::INFINITY, f64::min)
    };
    let (mut max, mut sum, mut samples) = (0.0f64, 0.0, 0usize);
    let mut bound = 0.0f64;
    for s in spheres {
        // Signed distance to the union: the deepest housing holding the centre, or the
        // nearest one.
        let sd = signed(s.center);
        if sd.is_finite() {
            bound = bound.max(s.radius + sd);
        }
    }
    for (i, s) in spheres.iter().enumerate() {
        for u in lattice {
            let p = s.center + *u * s.radius;
            let inside_other = spheres
                .iter()
                .enumerate()
                .any(|(k, o)| k != i && (p - o.center).length() < o.radius * (1.0 - 1e-9));
            if inside_other {
                continue;
            }
            let d = signed(p).max(0.0);
            if d.is_finite() {
                max = max.max(d);
                sum += d;
                samples += 1;
            }
        }
    }
    LinkExcess {
        link: name.to_string(),
        spheres: spheres.len(),
        housings: own.len(),
        max_excess_m: max,
        mean_excess_m: if samples > 0 {
            sum / samples as f64
        } else {
            0.0
        },
        samples,
        bound_m: bound,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_points_are_unit_and_spread() {
        let pts = fibonacci_sphere(500);
        assert!(pts.iter().all(|p| (p.length() - 1.0).abs() < 1e-12));
        let mean = pts.iter().copied().sum::<DVec3>() / 500.0;
        assert!(mean.length() < 1e-2, "{mean}");
    }

    /// Every built-in model, with and without the seed's tool: the spheres reach at most
    /// [`crate::body::UR_MODEL_EXCESS`] beyond the housings on every link, sampled and by the
    /// exact bound, and the bound is never below the sampled figure.
    #[test]
    fn every_builtin_model_is_within_the_excess() {
        let tool = ToolGeometry {
            radius: 0.04,
            length: 0.155,
        };
        let limit = crate::body::UR_MODEL_EXCESS + 1e-6;
        for name in ["ur3", "ur3e", "ur5", "ur5e", "ur10", "ur10e", "ur16e"] {
            let model = RobotModel::builtin(name).unwrap();
            for tool in [None, Some(&tool)] {
                let report = sphere_excess(&model, tool, crate::CollisionModel::Tight, 200);
                assert_eq!(report.len(), 7 + usize::from(tool.is_some()), "{name}");
                for l in &report {
                    assert!(l.samples > 0 && l.housings > 0, "{name}: {l:?}");
                    assert!(l.max_excess_m >= l.mean_excess_m && l.mean_excess_m >= 0.0);
                    assert!(l.max_excess_m <= limit, "{name}: {l:?}");
                    assert!(l.bound_m <= limit, "{name}: {l:?}");
                    assert!(l.bound_m >= l.max_excess_m - 1e-9, "{name}: {l:?}");
                }
            }
        }
    }

    /// The measurement sees excess where there is some: the coarse cover of a flange-sized
    /// disk (one circumscribed sphere) reaches `√(r² + (h/2)²) − h/2` beyond its caps, and
    /// both the sampled figure and the bound find it.
    #[test]
    fn a_circumscribed_sphere_shows_its_excess() {
        let (r, h) = (0.0315, 0.02);
        let housing = Housing {
            link: Link::Wrist3,
            part: crate::Part::JointCap,
            frame: 6,
            frame_from_shape: evade_kinematics::Pose::IDENTITY,
            shape: crate::Shape::Cylinder {
                radius: r,
                height: h,
            },
        };
        let coarse = crate::body::cover_shape(&housing.frame_from_shape, &housing.shape);
        assert_eq!(coarse.len(), 1);
        let expected = r.hypot(h / 2.0) - h / 2.0;
        let e = link_excess("flange", &coarse, &[&housing], &fibonacci_sphere(2000));
        assert!((e.bound_m - expected).abs() < 1e-6, "{e:?}");
        assert!(e.max_excess_m <= e.bound_m + 1e-9, "{e:?}");
        assert!(e.max_excess_m > expected - 0.001, "{e:?} vs {expected}");
        // The tight cover of the same disk stays within the excess.
        let tight = crate::body::cover_shape_tight(
            &housing.frame_from_shape,
            &housing.shape,
            crate::body::UR_MODEL_EXCESS,
        );
        let t = link_excess("flange", &tight, &[&housing], &fibonacci_sphere(400));
        assert!(t.bound_m <= crate::body::UR_MODEL_EXCESS + 1e-6, "{t:?}");
    }
}
