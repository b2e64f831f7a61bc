//! Shape fitting in the base frame: upright cylinders (the known objects stand on the
//! table), yaw-oriented boxes, and the seed's middle-40 %-pixel centroid as the baseline.
//!
//! A camera sees at most half of a cylinder, so the mean of its points lies in front of the
//! axis by about `2r/π`: the seed's pixel-average centroid is biased towards the camera by
//! several centimetres. Fitting the visible surface removes that bias: the horizontal
//! projection of the side points is a circular arc, fitted by geometric least squares (with
//! the known radius, or free when the arc is wide enough to fix it), with robust weights so
//! that stray labels do not pull the fit.

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// Quantile `q` ∈ [0, 1] of unsorted values (nearest rank); `None` when empty.
pub fn quantile(values: &mut [f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let k = ((values.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
    let (_, v, _) = values.select_nth_unstable_by(k, f64::total_cmp);
    Some(*v)
}

/// A fitted circle in the horizontal plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Centre (x, y).
    pub center: DVec2,
    /// Radius.
    pub radius: f64,
    /// Root-mean-square radial residual of the inliers.
    pub rms: f64,
}

/// Algebraic (Kåsa) circle fit: least squares on `x² + y² + D x + E y + F = 0`.
pub fn fit_circle_algebraic(pts: &[DVec2]) -> Option<Circle> {
    if pts.len() < 3 {
        return None;
    }
    let mean = pts.iter().copied().sum::<DVec2>() / pts.len() as f64;
    // Centred coordinates for conditioning.
    let (mut suu, mut suv, mut svv, mut suuu, mut svvv, mut suvv, mut svuu) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for p in pts {
        let (u, v) = (p.x - mean.x, p.y - mean.y);
        suu += u * u;
        suv += u * v;
        svv += v * v;
        suuu += u * u * u;
        svvv += v * v * v;
        suvv += u * v * v;
        svuu += v * u * u;
    }
    let det = suu * svv - suv * suv;
    if det.abs() < 1e-18 {
        return None;
    }
    let b1 = 0.5 * (suuu + suvv);
    let b2 = 0.5 * (svvv + svuu);
    let uc = (b1 * svv - b2 * suv) / det;
    let vc = (suu * b2 - suv * b1) / det;
    let n = pts.len() as f64;
    let r = (uc * uc + vc * vc + (suu + svv) / n).sqrt();
    let center = mean + DVec2::new(uc, vc);
    Some(Circle {
        center,
        radius: r,
        rms: radial_rms(pts, center, r),
    })
}

fn radial_rms(pts: &[DVec2], c: DVec2, r: f64) -> f64 {
    (pts.iter().map(|p| (p.distance(c) - r).powi(2)).sum::<f64>() / pts.len().max(1) as f64).sqrt()
}

/// Robust weights (Huber) for residuals, with the scale from the median absolute residual.
fn huber_weights(res: &[f64], floor: f64) -> Vec<f64> {
    let mut abs: Vec<f64> = res.iter().map(|r| r.abs()).collect();
    let mad = quantile(&mut abs, 0.5).unwrap_or(0.0);
    let k = (1.5 * 1.4826 * mad).max(floor);
    res.iter()
        .map(|r| if r.abs() <= k { 1.0 } else { k / r.abs() })
        .collect()
}

/// Geometric circle fit by robust Gauss–Newton from `init`. With `radius = Some(r)` only the
/// centre moves; otherwise centre and radius.
pub fn fit_circle_geometric(pts: &[DVec2], init: Circle, radius: Option<f64>) -> Circle {
    let mut c = init.center;
    let mut r = radius.unwrap_or(init.radius);
    for _ in 0..30 {
        let res: Vec<f64> = pts.iter().map(|p| p.distance(c) - r).collect();
        let w = huber_weights(&res, 0.002);
        // Normal equations J^T W J dx = -J^T W res.
        let mut a = [[0.0f64; 3]; 3];
        let mut b = [0.0f64; 3];
        for ((p, &ri), &wi) in pts.iter().zip(&res).zip(&w) {
            let j = radial_jacobian(*p, c);
            add_outer(&mut a, j, wi);
            for (bk, jk) in b.iter_mut().zip(j) {
                *bk -= wi * jk * ri;
            }
        }
        let step = if radius.is_some() {
            solve2([[a[0][0], a[0][1]], [a[1][0], a[1][1]]], [b[0], b[1]])
                .map(|s| [s[0], s[1], 0.0])
        } else {
            solve3(a, b)
        };
        let Some(s) = step else { break };
        c += DVec2::new(s[0], s[1]);
        r += s[2];
        if s[0].abs() + s[1].abs() + s[2].abs() < 1e-7 {
            break;
        }
    }
    Circle {
        center: c,
        radius: r,
        rms: radial_rms(pts, c, r),
    }
}

/// The standard deviation of a free circle fit's radius from its points: the radius entry
/// of `rms² (JᵀJ)⁻¹` at the solution (independent radial noise; `None` when singular).
pub fn radius_sigma(pts: &[DVec2], circle: &Circle) -> Option<f64> {
    let mut a = [[0.0f64; 3]; 3];
    for p in pts {
        add_outer(&mut a, radial_jacobian(*p, circle.center), 1.0);
    }
    let m = glam::DMat3::from_cols_array_2d(&a);
    if m.determinant().abs() < 1e-18 {
        return None;
    }
    let var = m.inverse().z_axis.z * circle.rms * circle.rms;
    (var.is_finite() && var >= 0.0).then(|| var.sqrt())
}

/// The row of the radial residual `|p − c| − r`'s Jacobian in `(cx, cy, r)`:
/// `[−(p − c)/|p − c|, −1]`.
#[inline]
fn radial_jacobian(p: DVec2, c: DVec2) -> [f64; 3] {
    let d = p.distance(c).max(1e-9);
    [-(p.x - c.x) / d, -(p.y - c.y) / d, -1.0]
}

/// Adds `w · j jᵀ` to `a`.
#[inline]
fn add_outer(a: &mut [[f64; 3]; 3], j: [f64; 3], w: f64) {
    for (row, jr) in a.iter_mut().zip(j) {
        for (cell, jc) in row.iter_mut().zip(j) {
            *cell += w * jr * jc;
        }
    }
}

fn solve2(a: [[f64; 2]; 2], b: [f64; 2]) -> Option<[f64; 2]> {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if det.abs() < 1e-18 {
        return None;
    }
    Some([
        (b[0] * a[1][1] - b[1] * a[0][1]) / det,
        (a[0][0] * b[1] - a[1][0] * b[0]) / det,
    ])
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let m = glam::DMat3::from_cols_array_2d(&a).transpose();
    if m.determinant().abs() < 1e-18 {
        return None;
    }
    Some((m.inverse() * DVec3::from_array(b)).to_array())
}

/// Angle (radians, 0..2π) of the arc the points cover around `center`: 2π minus the
/// largest angular gap.
pub fn arc_coverage(pts: &[DVec2], center: DVec2) -> f64 {
    if pts.len() < 2 {
        return 0.0;
    }
    let mut ang: Vec<f64> = pts
        .iter()
        .map(|p| (p.y - center.y).atan2(p.x - center.x))
        .collect();
    ang.sort_by(f64::total_cmp);
    let mut gap = ang[0] + std::f64::consts::TAU - ang[ang.len() - 1];
    for w in ang.windows(2) {
        gap = gap.max(w[1] - w[0]);
    }
    std::f64::consts::TAU - gap
}

/// An upright cylinder (axis along base z) fitted to points.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CylinderFit {
    /// Centre of the cylinder (mid-height on the axis).
    pub center: DVec3,
    /// Radius used (prior or fitted).
    pub radius: f64,
    /// Height.
    pub height: f64,
    /// RMS radial residual of the side points, metres.
    pub rms: f64,
    /// Arc of the side the points cover, radians.
    pub arc: f64,
    /// Radius of the free (three-parameter) fit, when it converged.
    pub free_radius: Option<f64>,
    /// Points used.
    pub points: usize,
}

/// Fits an upright cylinder to the surface points of one object.
///
/// `viewpoint` is the camera centre (base frame): the axis lies behind the visible surface,
/// and the fit starts there so that it cannot settle on the mirror solution in front.
/// `support_z` is the table top under the object: when the lowest points come within
/// `support_gap` of it the cylinder stands on it.
///
/// The radius comes from the data when the data fix it, in this order:
/// 1. the silhouette width across the view (`2r`, the most precise measure: it does not
///    depend on depth noise; corrected by one pixel, `pixel_angle` radians, for the sampling
///    of the edges) when the free three-parameter arc fit agrees with it within 4 mm;
/// 2. the free arc fit when its points cover at least 100° — something in front of one side
///    truncates the silhouette (the width's radius comes out short: on 200 random layouts
///    this rule took the known cylinders within 1 cm from 335 to 351 of 354), but the
///    visible arc keeps its curvature;
/// 3. the width when the arc fit agrees within 1.5 cm, then the arc fit over at least 60°.
///
/// A free arc fit's radius (2. and the arc fit of 3.) is weighed against `radius_prior` by
/// their spreads ([`radius_sigma`], scaled by [`FREE_SIGMA_SCALE`], against the prior's ±25 %
/// taken as uniform): over a 110° arc with a millimetre-scale spread the prior pulls a
/// small cylinder's radius most of the way back; over 160° the data stand.
///
/// `radius_prior` (the known radius) bounds the estimate to ±25 % (a wide-arc estimate up to
/// ±40 % off is held at the bound: the data say "smaller" or "larger", which the bound is
/// nearer to than the prior) and is used alone when the data cannot decide; without a prior
/// the data must decide.
pub fn fit_upright_cylinder(
    points: &[DVec3],
    viewpoint: DVec3,
    support_z: Option<f64>,
    support_gap: f64,
    radius_prior: Option<f64>,
    pixel_angle: f64,
) -> Option<CylinderFit> {
    if points.len() < 10 {
        return None;
    }
    let mut z: Vec<f64> = points.iter().map(|p| p.z).collect();
    let top = quantile(&mut z, 0.995)?;
    let low = quantile(&mut z, 0.01)?;
    let bottom = match support_z {
        Some(s) if low - s <= support_gap && low > s - support_gap => s,
        _ => low,
    };
    if top - bottom < 1e-3 {
        return None;
    }
    // Side points only: the top cap (seen from above) lies inside the circle.
    let band = |lo: f64, hi: f64| -> Vec<DVec2> {
        points
            .iter()
            .filter(|p| p.z >= lo && p.z <= hi)
            .map(|p| p.truncate())
            .collect()
    };
    let mut side = band(bottom + 0.01, top - 0.015);
    if side.len() < 10 {
        side = points.iter().map(|p| p.truncate()).collect();
    }
    let mean = side.iter().copied().sum::<DVec2>() / side.len() as f64;
    let away = (mean - viewpoint.truncate()).normalize_or_zero();
    let across = DVec2::new(-away.y, away.x);
    // Silhouette width across the view.
    let mut a: Vec<f64> = side.iter().map(|p| p.dot(across)).collect();
    let width = quantile(&mut a, 0.998)? - quantile(&mut a, 0.002)?;
    // The circle fits iterate over the points; an evenly strided subset of at most
    // `MAX_CIRCLE_POINTS` gives the same circle to well under a millimetre (the centre's
    // noise falls with the square root of the count) at a fraction of the cost.
    let stride = side.len().div_ceil(MAX_CIRCLE_POINTS);
    let side: Vec<DVec2> = side.into_iter().step_by(stride).collect();
    let distance = (mean - viewpoint.truncate()).length();
    let r_width = 0.5 * (width + distance * pixel_angle);
    let free = fit_circle_algebraic(&side).map(|c| {
        let init = if (c.center - mean).dot(away) < 0.0 || !c.radius.is_finite() {
            Circle {
                center: mean + away * c.radius.min(0.5),
                ..c
            }
        } else {
            c
        };
        fit_circle_geometric(&side, init, None)
    });
    let free = free.filter(|c| {
        c.radius.is_finite()
            && c.radius > 0.0
            && c.radius < 2.0
            && (c.center - mean).dot(away) > 0.0
    });
    let free_arc = free.map_or(0.0, |f| arc_coverage(&side, f.center));
    let plausible = |r: f64| radius_prior.is_none_or(|p| (r - p).abs() <= 0.25 * p);
    // Into the prior's ±25 %, from as far as ±40 %.
    let clamped = |r: f64| match radius_prior {
        None => Some(r),
        Some(p) if (r - p).abs() <= 0.4 * p => Some(r.clamp(0.75 * p, 1.25 * p)),
        Some(_) => None,
    };
    // The free fit's radius, weighed against the prior by their spreads.
    let measured = |f: &Circle| {
        let sigma = radius_sigma(&side, f).map(|s| FREE_SIGMA_SCALE * s);
        with_prior(f.radius, sigma, radius_prior)
    };
    // The rules in order, each tried only when the ones before did not decide (the spread
    // of a free fit costs a pass over its points).
    let width_within = |tol: f64| {
        free.filter(|f| (f.radius - r_width).abs() <= tol && plausible(r_width))
            .map(|_| r_width)
    };
    let radius = width_within(WIDTH_AGREES)
        .or_else(|| {
            free.filter(|f| free_arc >= WIDE_ARC.to_radians() && clamped(f.radius).is_some())
                .and_then(|f| clamped(measured(&f)))
        })
        .or_else(|| width_within(0.015))
        .or_else(|| {
            free.filter(|f| free_arc >= NARROW_ARC.to_radians() && plausible(f.radius))
                .map(|f| measured(&f))
        })
        .or(radius_prior)
        .or((r_width > 0.0).then_some(r_width))?;
    let init = Circle {
        center: mean + away * (radius * 2.0 / std::f64::consts::PI),
        radius,
        rms: 0.0,
    };
    tracing::debug!(
        radius,
        r_width,
        free_radius = free.map(|f| f.radius),
        free_sigma = free.and_then(|f| radius_sigma(&side, &f)),
        cx = free.map(|f| f.center.x),
        cy = free.map(|f| f.center.y),
        n = side.len(),
        free_arc_deg = free_arc.to_degrees(),
        prior = radius_prior,
        "cylinder radius"
    );
    let chosen = fit_circle_geometric(&side, init, Some(radius));
    Some(CylinderFit {
        center: DVec3::new(chosen.center.x, chosen.center.y, 0.5 * (top + bottom)),
        radius: chosen.radius,
        height: top - bottom,
        rms: chosen.rms,
        arc: arc_coverage(&side, chosen.center),
        free_radius: free.map(|f| f.radius),
        points: points.len(),
    })
}

/// [`fit_upright_cylinder`] takes the silhouette width's radius when the free arc fit agrees
/// with it within this, metres.
const WIDTH_AGREES: f64 = 0.004;
/// Else the free arc fit's radius when its points cover this arc, degrees (a side occluded
/// by something in front truncates the silhouette, never the arc's curvature).
const WIDE_ARC: f64 = 100.0;
/// Else the width's radius within 1.5 cm of the free fit's, else the free fit's over this
/// arc, degrees, else the prior.
const NARROW_ARC: f64 = 60.0;

/// How much wider a free arc fit's radius spreads about the truth than its formal
/// [`radius_sigma`] says (neighbouring pixels' depth errors are not independent, and an arc's
/// edge pixels pull inwards): the median of |error| / σ over the free fits of 100° or more on
/// 450 tuning layouts (seeds 4, 6 and 8, true labels) was 1.34, which a normal spread gives
/// at 2.0 σ.
const FREE_SIGMA_SCALE: f64 = 2.0;

/// A measured radius `r` of standard deviation `sigma` combined with a known radius `prior`
/// taken as uniform over its ±25 % (standard deviation 0.5 p / √12), by inverse variances:
/// a well-measured radius (a wide arc, σ under a millimetre) stays itself, a poorly measured
/// one moves towards the prior. Without a prior or a sigma, `r`.
fn with_prior(r: f64, sigma: Option<f64>, prior: Option<f64>) -> f64 {
    let (Some(s), Some(p)) = (sigma, prior) else {
        return r;
    };
    let sp = 0.5 * p / 12f64.sqrt();
    if s <= 0.0 {
        return r;
    }
    let (wr, wp) = (1.0 / (s * s), 1.0 / (sp * sp));
    (r * wr + p * wp) / (wr + wp)
}

/// Most side points the circle fits of [`fit_upright_cylinder`] use.
const MAX_CIRCLE_POINTS: usize = 1500;

/// A box standing upright, rotated about z by `yaw`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxFit {
    /// Centre.
    pub center: DVec3,
    /// Rotation about base z, radians.
    pub yaw: f64,
    /// Edge lengths along the box's own x, y, z.
    pub size: DVec3,
}

/// Fits an upright, yaw-oriented box to points: yaw from the principal axis of the
/// horizontal projection, extents between the 0.5th and 99.5th percentiles, and the bottom
/// on `support_z` when the points reach within `support_gap` of it.
pub fn fit_upright_box(
    points: &[DVec3],
    support_z: Option<f64>,
    support_gap: f64,
) -> Option<BoxFit> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().copied().sum::<DVec3>() / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let d = *p - mean;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    let yaw = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    box_with_yaw(points, yaw, support_z, support_gap)
}

/// The upright box of yaw `yaw` that holds the points (robust extents, see
/// [`fit_upright_box`]).
pub fn box_with_yaw(
    points: &[DVec3],
    yaw: f64,
    support_z: Option<f64>,
    support_gap: f64,
) -> Option<BoxFit> {
    if points.is_empty() {
        return None;
    }
    let (s, c) = yaw.sin_cos();
    let mut u: Vec<f64> = points.iter().map(|p| c * p.x + s * p.y).collect();
    let mut v: Vec<f64> = points.iter().map(|p| -s * p.x + c * p.y).collect();
    let mut z: Vec<f64> = points.iter().map(|p| p.z).collect();
    let (q0, q1) = if points.len() >= 200 {
        (0.005, 0.995)
    } else {
        (0.0, 1.0)
    };
    let (u0, u1) = (quantile(&mut u, q0)?, quantile(&mut u, q1)?);
    let (v0, v1) = (quantile(&mut v, q0)?, quantile(&mut v, q1)?);
    let (mut z0, z1) = (quantile(&mut z, q0)?, quantile(&mut z, q1)?);
    if let Some(sz) = support_z
        && z0 - sz <= support_gap
        && z0 > sz - support_gap
    {
        z0 = sz;
    }
    let (uc, vc) = (0.5 * (u0 + u1), 0.5 * (v0 + v1));
    Some(BoxFit {
        center: DVec3::new(c * uc - s * vc, s * uc + c * vc, 0.5 * (z0 + z1)),
        yaw,
        size: DVec3::new(u1 - u0, v1 - v0, z1 - z0),
    })
}

/// The seed's localisation (annex 1, `Centroides`): list the object's pixels in MATLAB's
/// column-major `find` order, keep the middle 40 % of the list, average their row and
/// column, and read the 3-D point of that pixel. Kept as the baseline the surface fits are
/// measured against.
pub fn seed_middle40_centroid(
    mask: &[bool],
    width: usize,
    height: usize,
    points: &[glam::Vec3],
) -> Option<DVec3> {
    let mut idx: Vec<(usize, usize)> = Vec::new();
    for u in 0..width {
        for v in 0..height {
            if mask[v * width + u] {
                idx.push((u, v));
            }
        }
    }
    if idx.is_empty() {
        return None;
    }
    let (a, b) = (
        (idx.len() as f64 * 0.3) as usize,
        (idx.len() as f64 * 0.7).ceil() as usize,
    );
    let mid = &idx[a..b.max(a + 1).min(idx.len())];
    let (su, sv) = mid.iter().fold((0.0, 0.0), |(su, sv), (u, v)| {
        (su + *u as f64, sv + *v as f64)
    });
    let u = (su / mid.len() as f64).round() as usize;
    let v = (sv / mid.len() as f64).round() as usize;
    let p = points[v.min(height - 1) * width + u.min(width - 1)];
    (!p.x.is_nan()).then(|| p.as_dvec3())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};
    use rand_distr::{Distribution, Normal};

    /// Points on the camera-facing half of an upright cylinder, with noise.
    fn visible_cylinder(
        c: DVec3,
        r: f64,
        h: f64,
        eye: DVec3,
        noise: f64,
        n: usize,
        seed: u64,
    ) -> Vec<DVec3> {
        let mut rng = StdRng::seed_from_u64(seed);
        let nd = Normal::new(0.0, noise).unwrap();
        let mut out = Vec::new();
        while out.len() < n {
            let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let normal = DVec3::new(a.cos(), a.sin(), 0.0);
            let p = c + normal * r + DVec3::Z * rng.random_range(-h / 2.0..h / 2.0);
            if (eye - p).dot(normal) > 0.05 {
                let d = (p - eye).normalize();
                out.push(p + d * nd.sample(&mut rng));
            }
        }
        out
    }

    fn check(radius: Option<f64>, r: f64, noise: f64, tol: f64) {
        let c = DVec3::new(0.25, 0.35, 0.09);
        let eye = DVec3::new(0.0, 1.75, 0.3);
        let pts = visible_cylinder(c, r, 0.2, eye, noise, 3000, 7);
        let fit = fit_upright_cylinder(&pts, eye, Some(-0.01), 0.03, radius, 0.0).unwrap();
        assert!(
            (fit.center.truncate() - c.truncate()).length() < tol,
            "{fit:?}"
        );
        assert!((fit.radius - r).abs() < tol, "{fit:?}");
        assert!((fit.height - 0.2).abs() < 0.01, "{fit:?}");
        // The pixel-average baseline is biased towards the camera by about 2r/π.
        let mean = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
        assert!((mean.truncate() - c.truncate()).length() > 0.5 * r);
    }

    /// A free fit's radius spread grows with the noise and shrinks with the arc's points.
    #[test]
    fn radius_sigma_follows_the_noise() {
        let arc = |noise: f64, n: usize| {
            let mut rng = StdRng::seed_from_u64(3);
            let nd = Normal::new(0.0, noise).unwrap();
            let pts: Vec<DVec2> = (0..n)
                .map(|i| {
                    let a = 2.0 * (i as f64 / n as f64) - 1.0; // ±1 rad: a 115° arc
                    DVec2::new(a.cos(), a.sin()) * (0.04 + nd.sample(&mut rng))
                })
                .collect();
            let init = Circle {
                center: DVec2::ZERO,
                radius: 0.04,
                rms: 0.0,
            };
            let fit = fit_circle_geometric(&pts, init, None);
            radius_sigma(&pts, &fit).unwrap()
        };
        let (quiet, noisy, fewer) = (arc(0.0005, 400), arc(0.002, 400), arc(0.002, 100));
        assert!(quiet < 0.25 * noisy, "{quiet} {noisy}");
        assert!(fewer > 1.3 * noisy, "{noisy} {fewer}");
        // A few times the noise over √n on this arc, well under a centimetre.
        assert!(noisy > 0.002 / 20.0 && noisy < 0.003, "{noisy}");
    }

    /// A radius measured well keeps itself, a radius measured poorly falls back towards the
    /// prior; with the prior's own spread (0.5 p / √12) they meet half way.
    #[test]
    fn a_measured_radius_is_weighed_against_the_prior_by_its_spread() {
        let p = 0.04;
        let sp = 0.5 * p / 12f64.sqrt();
        assert!((with_prior(0.046, Some(0.0002), Some(p)) - 0.046).abs() < 0.0001);
        assert!((with_prior(0.046, Some(0.1), Some(p)) - p).abs() < 0.0001);
        assert!((with_prior(0.046, Some(sp), Some(p)) - 0.043).abs() < 1e-9);
        assert_eq!(with_prior(0.046, None, Some(p)), 0.046);
        assert_eq!(with_prior(0.046, Some(0.001), None), 0.046);
        assert_eq!(with_prior(0.046, Some(0.0), Some(p)), 0.046);
    }

    /// Something in front hides one side: the visible silhouette is narrower than the
    /// cylinder, so the width's radius is short; the arc's curvature still gives the radius,
    /// here 9 cm where the prior says 8.
    #[test]
    fn one_side_occluded_takes_the_radius_from_the_arc() {
        let (c, r) = (DVec3::new(0.25, 0.35, 0.09), 0.09);
        let eye = DVec3::new(0.0, 1.75, 0.3);
        let view = (c - eye).truncate().normalize();
        let across = DVec2::new(-view.y, view.x);
        let pts: Vec<DVec3> = visible_cylinder(c, r, 0.2, eye, 0.002, 4000, 9)
            .into_iter()
            .filter(|p| (p.truncate() - c.truncate()).dot(across) > -0.75 * r)
            .collect();
        let fit = fit_upright_cylinder(&pts, eye, Some(-0.01), 0.03, Some(0.08), 0.0).unwrap();
        assert!((fit.radius - r).abs() < 0.003, "{fit:?}");
        assert!(
            (fit.center.truncate() - c.truncate()).length() < 0.004,
            "{fit:?}"
        );
    }

    /// The data put the radius below the prior's ±25 % (a 2.8 cm cylinder, prior 4 cm): the
    /// estimate is held at the range's edge (3 cm), not replaced by the prior.
    #[test]
    fn a_radius_just_outside_the_prior_range_is_clamped_not_dropped() {
        let (c, r) = (DVec3::new(0.25, 0.35, 0.04), 0.028);
        let eye = DVec3::new(0.0, 1.75, 0.1);
        let pts = visible_cylinder(c, r, 0.08, eye, 0.001, 2000, 5);
        let fit = fit_upright_cylinder(&pts, eye, Some(-0.01), 0.03, Some(0.04), 0.0).unwrap();
        assert!((fit.radius - 0.03).abs() < 1e-6, "{fit:?}");
        // Far outside (half the prior): the prior.
        let pts = visible_cylinder(c, 0.02, 0.08, eye, 0.001, 2000, 5);
        let fit = fit_upright_cylinder(&pts, eye, Some(-0.01), 0.03, Some(0.04), 0.0).unwrap();
        assert!((fit.radius - 0.04).abs() < 1e-6, "{fit:?}");
    }

    #[test]
    fn cylinder_with_known_radius() {
        check(Some(0.08), 0.08, 0.003, 0.005);
        check(Some(0.04), 0.04, 0.003, 0.005);
    }

    #[test]
    fn cylinder_with_free_radius() {
        check(None, 0.08, 0.001, 0.01);
        // A prior 20 % off: the data win.
        check(Some(0.096), 0.08, 0.003, 0.006);
    }

    #[test]
    fn algebraic_fit_is_exact_on_a_circle() {
        let pts: Vec<DVec2> = (0..20)
            .map(|i| DVec2::new(1.0, 2.0) + DVec2::from_angle(i as f64 * 0.1) * 0.3)
            .collect();
        let c = fit_circle_algebraic(&pts).unwrap();
        assert!((c.center - DVec2::new(1.0, 2.0)).length() < 1e-9 && (c.radius - 0.3).abs() < 1e-9);
        assert!((arc_coverage(&pts, c.center) - 1.9).abs() < 1e-9);
    }

    #[test]
    fn box_fit_recovers_yaw_and_size() {
        let mut rng = StdRng::seed_from_u64(3);
        let yaw: f64 = 0.4;
        let (s, c) = yaw.sin_cos();
        let pts: Vec<DVec3> = (0..5000)
            .map(|_| {
                let (u, v, z) = (
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.05..0.05),
                    rng.random_range(0.0..0.3),
                );
                DVec3::new(0.1 + c * u - s * v, 0.3 + s * u + c * v, z)
            })
            .collect();
        let b = fit_upright_box(&pts, Some(0.0), 0.02).unwrap();
        assert!((b.yaw - yaw).abs() < 0.02, "{b:?}");
        assert!(
            (b.size - DVec3::new(0.4, 0.1, 0.3)).abs().max_element() < 0.01,
            "{b:?}"
        );
        assert!(
            (b.center - DVec3::new(0.1, 0.3, 0.15)).length() < 0.01,
            "{b:?}"
        );
    }

    #[test]
    fn seed_baseline_reads_the_middle_pixel() {
        let (w, h) = (5, 4);
        let mut mask = vec![false; w * h];
        let mut pts = vec![glam::Vec3::NAN; w * h];
        for v in 1..3 {
            for u in 1..4 {
                mask[v * w + u] = true;
                pts[v * w + u] = glam::Vec3::new(u as f32, v as f32, 1.0);
            }
        }
        let p = seed_middle40_centroid(&mask, w, h, &pts).unwrap();
        assert_eq!(p.x, 2.0);
        assert!(seed_middle40_centroid(&vec![false; w * h], w, h, &pts).is_none());
    }
}
