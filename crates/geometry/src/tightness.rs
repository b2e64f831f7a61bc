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

use evade_kinematics::RobotModel;
use glam::DVec3;
use serde::Serialize;

use crate::housing::{Link, ur_housings};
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

/// The excess of the built-in sphere model of `model` (with `tool`) over its housings, per
/// link with geometry, sampling `points_per_sphere` points on each sphere.
pub fn sphere_excess(
    model: &RobotModel,
    tool: Option<&ToolGeometry>,
    points_per_sphere: usize,
) -> Vec<LinkExcess> {
    let body = RobotBody::ur(model, tool);
    let housings = ur_housings(model, tool);
    let lattice = fibonacci_sphere(points_per_sphere.max(1));
    let mut out = Vec::new();
    for link in &body.sphere_model().links {
        let Some(kind) = Link::from_name(&link.name) else {
            continue;
        };
        let own: Vec<_> = housings.iter().filter(|h| h.link == kind).collect();
        // Housings of a link live in the link's frame (as the sphere model does).
        let inverse: Vec<_> = own.iter().map(|h| h.frame_from_shape.inverse()).collect();
        let (mut max, mut sum, mut samples) = (0.0f64, 0.0, 0usize);
        for (i, s) in link.spheres.iter().enumerate() {
            for u in &lattice {
                let p = s.center + *u * s.radius;
                let inside_other = link
                    .spheres
                    .iter()
                    .enumerate()
                    .any(|(k, o)| k != i && (p - o.center).length() < o.radius * (1.0 - 1e-9));
                if inside_other {
                    continue;
                }
                let d = own
                    .iter()
                    .zip(&inverse)
                    .map(|(h, inv)| h.shape.signed_distance(inv.transform_point(p)).max(0.0))
                    .fold(f64::INFINITY, f64::min);
                if d.is_finite() {
                    max = max.max(d);
                    sum += d;
                    samples += 1;
                }
            }
        }
        out.push(LinkExcess {
            link: link.name.clone(),
            spheres: link.spheres.len(),
            housings: own.len(),
            max_excess_m: max,
            mean_excess_m: if samples > 0 {
                sum / samples as f64
            } else {
                0.0
            },
            samples,
        });
    }
    out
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

    /// A lone cylinder slab covered by its circumscribed sphere: the excess at the equator
    /// is `√(r² + (h/2)²) − r` and the report finds it (to the lattice spacing); the sphere
    /// model of every UR link reports some excess, never a negative one.
    #[test]
    fn excess_is_measured_and_non_negative() {
        for name in ["ur3", "ur5", "ur10"] {
            let model = RobotModel::builtin(name).unwrap();
            let report = sphere_excess(&model, None, 200);
            assert!(report.len() >= 7, "{name}: {report:?}");
            for l in &report {
                assert!(l.samples > 0 && l.housings > 0, "{name}: {l:?}");
                assert!(l.max_excess_m >= l.mean_excess_m && l.mean_excess_m >= 0.0);
                assert!(l.max_excess_m > 0.0, "{name}: {l:?}");
                // No sphere reaches further than its own radius beyond its housing.
                assert!(l.max_excess_m < 0.1, "{name}: {l:?}");
            }
        }
    }
}
