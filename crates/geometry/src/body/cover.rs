//! Tight sphere covers of cylinders ([`cover_cylinder`]): every point of the solid cylinder
//! lies in a sphere, and no sphere reaches more than `excess` beyond the cylinder.
//!
//! *The excess bound.* A sphere of radius `ρ` whose centre lies inside a convex solid at
//! depth `δ` (distance to the solid's boundary) reaches at most `ρ − δ` beyond it: the ball of
//! radius `δ` about the centre is inside the solid, and every point of the sphere is within
//! `ρ − δ` of that ball. Every sphere here has radius `depth(centre) + excess` (times
//! `1 + 1e-9`, against rounding), so the bound is exact, not sampled.
//!
//! *The layout.* The spheres stand on the cylinder's medial axis, seen in a meridian
//! half-plane `(ρ, u)` (distance from the axis, height from the lower cap): the two 45°
//! diagonals from the rims inwards, and the axis between them (a cylinder longer than its
//! diameter) or the mid-plane out to them (a shorter one). A centre off the axis stands for a
//! ring of `n` equal spheres around the axis. A point at angle `α ≤ π/n` from the nearest
//! sphere of a ring at `(ρ_c, u_c)` is inside it when `(ρ − ρ_c cos(π/n))² + (u − u_c)² ≤
//! R² − ρ_c² sin²(π/n)`: in every meridian plane the ring covers that disk. Along each chain
//! the next centre is the furthest one whose disk still overlaps the previous disk on the
//! cylinder's boundary lines by a margin; `n` is the fewest spheres that keep each ring's disk
//! within `loss` of the sphere radius. Several `(loss, margin)` pairs are tried and the
//! design with the fewest spheres whose meridian disks cover the whole rectangle
//! `[0, r] × [0, h]` — checked exactly by subdividing it into cells until each cell's four
//! corners lie in one disk — is kept. Results are cached per `(radius, height, excess)` and
//! open ends ([`cover_cylinder_open`]).

use std::collections::HashMap;
use std::f64::consts::PI;
use std::sync::{Mutex, OnceLock};

use glam::DVec3;

use super::LocalSphere;

/// A ring of `n` equal spheres of radius `radius` around the axis at distance `rho`, height
/// `u` above the lower cap (`n = 1`: one sphere at angle 0; on the axis when `rho = 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Ring {
    rho: f64,
    u: f64,
    radius: f64,
    n: usize,
}

impl Ring {
    /// The disk of the meridian half-plane that the ring covers at every angle:
    /// `(centre ρ, centre u, radius)`; radius 0 when it covers no disk.
    fn disk(&self) -> (f64, f64, f64) {
        if self.rho == 0.0 {
            return (0.0, self.u, self.radius);
        }
        let (s, c) = (PI / self.n as f64).sin_cos();
        let r2 = self.radius * self.radius - (self.rho * s).powi(2);
        (self.rho * c, self.u, r2.max(0.0).sqrt())
    }

    /// The radius of the disk about `(rho, u)` itself that the ring covers (at most
    /// [`Ring::disk`]'s, by the triangle inequality).
    fn inner_radius(&self) -> f64 {
        let (c, _, r) = self.disk();
        r - (self.rho - c)
    }
}

/// The fewest spheres in a ring at `rho` of radius `radius` whose covered disk about the
/// ring's centre has radius at least `radius − loss`.
fn ring_count(rho: f64, radius: f64, loss: f64) -> usize {
    let mut n = 1;
    while n < 4096 {
        let ring = Ring {
            rho,
            u: 0.0,
            radius,
            n,
        };
        if ring.inner_radius() >= radius - loss {
            break;
        }
        n += 1;
    }
    n
}

/// One design: the rings of a cylinder (radius `r`, height `h`) with the given sphere
/// excess, ring loss and overlap margin.
fn design(r: f64, h: f64, excess: f64, loss: f64, margin: f64) -> Vec<Ring> {
    let depth = |rho: f64, u: f64| (r - rho).min(u).min(h - u).max(0.0);
    let ring_at = |rho: f64, u: f64| {
        let radius = depth(rho, u) + excess;
        let n = if rho <= 1e-12 {
            1
        } else {
            ring_count(rho, radius, loss)
        };
        Ring {
            rho: if rho <= 1e-12 { 0.0 } else { rho },
            u,
            radius,
            n,
        }
    };
    // Design disks on a diagonal: centre (r − t, t), radius t + e (e = the excess less the
    // ring loss) reach the boundary lines over t ± √(2te + e²); the furthest next centre
    // whose reach starts before `g` is t = g + e + √(2ge + 2e²).
    let e = (excess - loss).max(excess * 0.05);
    let next_t = |g: f64| g + e + (2.0 * g * e + 2.0 * e * e).max(0.0).sqrt();
    let reach = |t: f64| t + (2.0 * t * e + e * e).sqrt();
    let long = h >= 2.0 * r;
    let t_max = if long { r } else { h * 0.5 };
    // The junction's own reach back along the boundary lines.
    let junction = ring_at(r - t_max, t_max);
    let junction_back = {
        let ri = junction.inner_radius();
        t_max - (ri * ri - t_max * t_max).max(0.0).sqrt()
    };
    let mut diagonal = Vec::new();
    let mut g = -margin;
    while junction_back > g {
        let t = next_t(g);
        if t >= t_max {
            break;
        }
        diagonal.push(t);
        g = reach(t) - margin;
    }
    let mut rings = Vec::new();
    for &t in &diagonal {
        rings.push(ring_at(r - t, t));
        rings.push(ring_at(r - t, h - t));
    }
    if long {
        // The axis from u = r to u = h − r: spheres of radius r + excess cover the full
        // thickness within ±√((r + excess)² − r²) of their centre.
        let half = ((r + excess).powi(2) - r * r).sqrt();
        let span = h - 2.0 * r;
        let step = (2.0 * half - margin).max(half * 0.1);
        let k = (span / step - 1e-9).ceil().max(0.0) as usize;
        if k == 0 {
            rings.push(ring_at(0.0, r));
            if span > 1e-9 {
                rings.push(ring_at(0.0, h - r));
            }
        } else {
            for i in 0..=k {
                rings.push(ring_at(0.0, r + span * i as f64 / k as f64));
            }
        }
    } else {
        // The mid-plane from the axis out to the junction at ρ = r − h/2: rings of radius
        // h/2 + excess cover the full thickness within ±√(R_i² − (h/2)²) of their centre.
        let d = h * 0.5;
        let rho_j = r - d;
        let full = |ring: &Ring| {
            let ri = ring.inner_radius();
            (ri * ri - d * d).max(0.0).sqrt()
        };
        let centre = ring_at(0.0, d);
        let mut front = full(&centre);
        rings.push(centre);
        let junction_full = full(&junction);
        let ej = (d + e).powi(2) - d * d;
        let c_ring = ej.max(0.0).sqrt();
        while rho_j - junction_full > front - margin {
            // Next ring: its (design) half-width c_ring must overlap the front.
            let rho = front - margin + c_ring;
            if rho >= rho_j {
                break;
            }
            let ring = ring_at(rho, d);
            let f = full(&ring);
            if f <= 0.0 {
                break;
            }
            front = rho + f;
            rings.push(ring);
        }
        if rho_j > 1e-12 {
            rings.push(junction);
        }
    }
    rings.sort_by(|a, b| a.u.total_cmp(&b.u).then(a.rho.total_cmp(&b.rho)));
    rings.dedup_by(|a, b| (a.u - b.u).abs() < 1e-12 && (a.rho - b.rho).abs() < 1e-12);
    rings
}

/// Whether the rings' meridian disks cover `[0, r] × [0, h]` (exactly: cells are split until
/// each lies in one disk; `false` if a cell smaller than `min_cell` does not, or after
/// `budget` cells).
fn covers(rings: &[Ring], r: f64, h: f64, min_cell: f64) -> bool {
    let disks: Vec<(f64, f64, f64)> = rings.iter().map(Ring::disk).collect();
    let inside =
        |d: &(f64, f64, f64), p: (f64, f64)| (p.0 - d.0).powi(2) + (p.1 - d.1).powi(2) <= d.2 * d.2;
    let mut stack = vec![(0.0, 0.0, r, h)];
    let mut budget = 2_000_000usize;
    while let Some((a0, b0, a1, b1)) = stack.pop() {
        budget -= 1;
        if budget == 0 {
            return false;
        }
        let corners = [(a0, b0), (a1, b0), (a0, b1), (a1, b1)];
        if disks.iter().any(|d| corners.iter().all(|&p| inside(d, p))) {
            continue;
        }
        let (w, hh) = (a1 - a0, b1 - b0);
        if w.hypot(hh) < min_cell {
            return false;
        }
        if w >= hh {
            let m = (a0 + a1) * 0.5;
            stack.push((a0, b0, m, b1));
            stack.push((m, b0, a1, b1));
        } else {
            let m = (b0 + b1) * 0.5;
            stack.push((a0, b0, a1, m));
            stack.push((a0, m, a1, b1));
        }
    }
    true
}

/// The spheres of rings, in the cylinder's frame (axis z, centred on the origin).
fn spheres_of(rings: &[Ring], h: f64) -> Vec<LocalSphere> {
    let grow = |r: f64| r * (1.0 + 1e-9) + 1e-9;
    let mut out = Vec::new();
    for ring in rings {
        let z = ring.u - h * 0.5;
        if ring.rho == 0.0 {
            out.push(LocalSphere {
                center: DVec3::new(0.0, 0.0, z),
                radius: grow(ring.radius),
            });
            continue;
        }
        for k in 0..ring.n {
            let (s, c) = (std::f64::consts::TAU * k as f64 / ring.n as f64).sin_cos();
            out.push(LocalSphere {
                center: DVec3::new(ring.rho * c, ring.rho * s, z),
                radius: grow(ring.radius),
            });
        }
    }
    out
}

type CacheKey = (u64, u64, u64, u8);

fn cache() -> &'static Mutex<HashMap<CacheKey, Option<Vec<LocalSphere>>>> {
    static CACHE: OnceLock<Mutex<HashMap<CacheKey, Option<Vec<LocalSphere>>>>> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Spheres covering the solid cylinder of `radius` and `height` (axis z, centred on the
/// origin), each reaching at most `excess` beyond it (see the module documentation), or
/// `None` when no design covers it (a degenerate cylinder; the caller falls back to a coarser
/// cover).
pub fn cover_cylinder(radius: f64, height: f64, excess: f64) -> Option<Vec<LocalSphere>> {
    cover_cylinder_open(radius, height, excess, [false, false])
}

/// [`cover_cylinder`] for a cylinder whose lower (`open[0]`, at z = −height/2) or upper
/// (`open[1]`) end lies inside another housing: the layout is that of the cylinder extended by
/// its radius beyond each open end, keeping the spheres whose centres lie within the real
/// one. The spheres still cover the real cylinder (checked as for [`cover_cylinder`]), but
/// near an open end their radius is `radius + excess` whatever the cylinder's own depth
/// there: the caller must check that the other housing holds a ball of `radius` about each
/// such centre (the built-in body does, sphere by sphere, and falls back to closed ends).
pub fn cover_cylinder_open(
    radius: f64,
    height: f64,
    excess: f64,
    open: [bool; 2],
) -> Option<Vec<LocalSphere>> {
    let usable = |v: f64| v.is_finite() && v > 0.0;
    if !(usable(radius) && usable(height) && usable(excess)) {
        return None;
    }
    let key = (
        radius.to_bits(),
        height.to_bits(),
        excess.to_bits(),
        u8::from(open[0]) | (u8::from(open[1]) << 1),
    );
    if let Ok(map) = cache().lock()
        && let Some(hit) = map.get(&key)
    {
        return hit.clone();
    }
    let lo = if open[0] { radius } else { 0.0 };
    let hi = if open[1] { radius } else { 0.0 };
    let extended = height + lo + hi;
    let mut best: Option<Vec<Ring>> = None;
    let count = |rings: &[Ring]| rings.iter().map(|r| r.n).sum::<usize>();
    for loss_frac in [0.15, 0.25, 0.35, 0.45, 0.55, 0.65] {
        for margin_frac in [0.02, 0.06] {
            let margin = excess * margin_frac;
            let rings: Vec<Ring> = design(radius, extended, excess, excess * loss_frac, margin)
                .into_iter()
                .map(|r| Ring { u: r.u - lo, ..r })
                .filter(|r| r.u >= -1e-12 && r.u <= height + 1e-12)
                .collect();
            if best.as_ref().is_some_and(|b| count(b) <= count(&rings)) {
                continue;
            }
            if covers(&rings, radius, height, margin * 0.25) {
                best = Some(rings);
            }
        }
    }
    let out = best.map(|rings| spheres_of(&rings, height));
    if let Ok(mut map) = cache().lock() {
        map.insert(key, out.clone());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Depth of a point inside the cylinder (axis z, centred), negative outside.
    fn depth(p: DVec3, r: f64, h: f64) -> f64 {
        (r - p.truncate().length()).min(h * 0.5 - p.z.abs())
    }

    #[test]
    fn covers_the_solid_and_bounds_the_excess() {
        let excess = 0.005;
        for (r, h) in [
            (0.0375, 0.244),
            (0.064, 0.065),
            (0.0315, 0.02),
            (0.045, 0.13),
            (0.095, 0.09),
            (0.01, 0.3),
            (0.06, 0.12),
        ] {
            let spheres = cover_cylinder(r, h, excess).expect("a design covers it");
            // Exact bound: radius − depth of the centre.
            for s in &spheres {
                let d = depth(s.center, r, h);
                assert!(d >= -1e-12, "centre outside: {s:?}");
                assert!(s.radius - d <= excess + 1e-8, "r {r} h {h}: {s:?}");
            }
            // Dense samples of the solid (surface included) are covered.
            let n = 24;
            for i in 0..=n {
                for j in 0..=n {
                    for k in 0..=n {
                        let rho = r * i as f64 / n as f64;
                        let phi = std::f64::consts::TAU * j as f64 / n as f64 + 0.013;
                        let z = -h * 0.5 + h * k as f64 / n as f64;
                        let p = DVec3::new(rho * phi.cos(), rho * phi.sin(), z);
                        assert!(
                            spheres.iter().any(|s| (p - s.center).length() <= s.radius),
                            "r {r} h {h}: {p} not covered"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn a_ring_covers_its_disk_at_every_angle() {
        let ring = Ring {
            rho: 0.03,
            u: 0.01,
            radius: 0.012,
            n: 17,
        };
        let (c, u, rad) = ring.disk();
        let spheres = spheres_of(&[ring], 0.0);
        for i in 0..200 {
            let a = std::f64::consts::TAU * i as f64 / 200.0;
            // On the disk's boundary, at every angle about the axis.
            let (rho, uu) = (c + rad * a.cos(), u + rad * a.sin());
            if rho < 0.0 {
                continue;
            }
            for j in 0..100 {
                let phi = std::f64::consts::TAU * j as f64 / 100.0;
                let p = DVec3::new(rho * phi.cos(), rho * phi.sin(), uu);
                assert!(
                    spheres
                        .iter()
                        .any(|s| (p - s.center).length() <= s.radius * (1.0 + 1e-9) + 1e-12),
                    "{p}"
                );
            }
        }
    }
}
