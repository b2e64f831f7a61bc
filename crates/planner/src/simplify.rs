//! Path simplification: a raw RRT-Connect path zig-zags; this shortens it and removes
//! corners, keeping every segment certified collision-free.
//!
//! Stages, each accepting a change only after [`MotionValidator`] checks of the new segments:
//!
//! 1. **Greedy reduction** ("connect to the farthest valid"): from each kept waypoint, jump to
//!    the last waypoint if one valid segment reaches it, else to one found by bisecting
//!    between the next waypoint and the farthest refused one.
//! 2. **Random shortcutting**: pick two random points on the path (anywhere along its
//!    segments), replace everything between them by a straight segment if it is valid. The
//!    pieces from a waypoint to a point on its own segment are sub-segments of segments
//!    already certified, so only the new segment needs a check.
//! 3. **Smoothing** by corner tightening: move each interior waypoint halfway towards the
//!    midpoint of its neighbours (the averaging step of OMPL's `smoothBSpline`, without
//!    subdivision so the waypoint count does not grow), when both new segments are valid.
//! 4. Greedy reduction again.
//!
//! Every segment of the result passed the world's motion check when it was introduced (or
//! is a piece of a segment that did), so with a certifying world the result needs no second
//! pass; the tests re-check every result with the dense brute-force validator of
//! `evade-geometry`. Under screening ([`crate::PlannerConfig::screen`]) the checks are the
//! world's sampled screen, and [`crate::plan`] certifies the result afterwards. With a finite
//! [`Simplifier::resolution`], candidates are first checked at states that far apart before
//! the certified check runs; by default the certified check alone decides (it rejects a
//! colliding candidate as fast as sampling would).

use evade_kinematics::Joints;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::trajectory::Path;
use crate::validity::{CheckCounter, ValidityWorld, distance, distance_squared, interpolate};

/// Simplifier parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Simplifier {
    /// Random shortcut attempts (stage 2). More attempts give shorter paths and cost time.
    pub shortcut_attempts: usize,
    /// Stop shortcutting after this many failed attempts in a row.
    pub max_failures_in_a_row: usize,
    /// Passes of corner tightening (stage 3).
    pub smoothing_passes: usize,
    /// Seed of the shortcut sampler (same seed, same result).
    pub seed: u64,
    /// A candidate segment is first checked at states this many radians apart (a cheap
    /// rejection when the certified check is dear), then certified; `f64::INFINITY` (the
    /// default) skips the sampled pre-check.
    pub resolution: f64,
    /// Work budget of one candidate's certified check, in state evaluations (see
    /// `MotionValidator::check_motion_within`): a candidate that grazes obstacles over a long
    /// stretch would cost more to certify than it saves, and is dropped instead.
    pub motion_budget: u64,
}

impl Default for Simplifier {
    fn default() -> Self {
        Simplifier {
            shortcut_attempts: 16,
            max_failures_in_a_row: 6,
            smoothing_passes: 2,
            seed: 0,
            resolution: f64::INFINITY,
            motion_budget: 24,
        }
    }
}

const SAME_POINT_SQ: f64 = 1e-18;

impl Simplifier {
    /// Simplifies `path` (whose segments must already be valid) in `world`.
    pub fn simplify<W: ValidityWorld + ?Sized>(
        &self,
        world: &W,
        path: &Path,
        counter: &CheckCounter,
    ) -> Path {
        let mut wp = dedup(&path.waypoints);
        if wp.len() <= 2 {
            return Path { waypoints: wp };
        }
        let res = self.resolution.max(1e-4);
        let budget = self.motion_budget.max(1);
        greedy_reduce(world, &mut wp, res, budget, counter);
        let mut rng = StdRng::seed_from_u64(self.seed ^ 0x5eed_51de);
        shortcut(world, &mut wp, self, &mut rng, counter);
        for _ in 0..self.smoothing_passes {
            if !tighten(world, &mut wp, res, budget, counter) {
                break;
            }
        }
        greedy_reduce(world, &mut wp, res, budget, counter);
        Path { waypoints: wp }
    }
}

fn dedup(wp: &[Joints]) -> Vec<Joints> {
    let mut out: Vec<Joints> = Vec::with_capacity(wp.len());
    for q in wp {
        if out
            .last()
            .is_none_or(|last| distance_squared(last, q) > SAME_POINT_SQ)
        {
            out.push(*q);
        }
    }
    if out.len() == 1 && wp.len() > 1 {
        // Start equals goal: keep both ends so the path is still a segment.
        out.push(out[0]);
    }
    out
}

/// Stage 1: keep a waypoint, jump to the last one or (bisecting) a far one with a valid segment.
pub(crate) fn greedy_reduce<W: ValidityWorld + ?Sized>(
    world: &W,
    wp: &mut Vec<Joints>,
    res: f64,
    budget: u64,
    counter: &CheckCounter,
) {
    if wp.len() <= 2 {
        return;
    }
    let mut out = Vec::with_capacity(wp.len());
    let mut i = 0;
    out.push(wp[0]);
    while i + 1 < wp.len() {
        // The last waypoint first; else bisect between the next waypoint (always reachable:
        // an existing segment) and the farthest refused one — O(log n) checks per kept
        // waypoint instead of O(n), at the price of sometimes keeping a nearer one.
        let (mut lo, mut hi) = (i + 1, wp.len() - 1);
        while lo < hi {
            let j = if hi == wp.len() - 1 && lo == i + 1 {
                hi
            } else {
                (lo + hi).div_ceil(2)
            };
            if counter.filtered_motion_within(world, &wp[i], &wp[j], res, budget) {
                lo = j;
            } else {
                hi = j - 1;
            }
        }
        out.push(wp[lo]);
        i = lo;
    }
    *wp = out;
}

fn path_length(wp: &[Joints]) -> f64 {
    wp.windows(2).map(|s| distance(&s[0], &s[1])).sum()
}

/// The segment index and point at arc length `t` along `wp` (`cumulative[k]` = length up to
/// waypoint `k`).
fn point_at(wp: &[Joints], cumulative: &[f64], t: f64) -> (usize, Joints) {
    let k = match cumulative.binary_search_by(|c| c.total_cmp(&t)) {
        Ok(k) => k.min(wp.len() - 2),
        Err(k) => k.saturating_sub(1).min(wp.len() - 2),
    };
    let seg = cumulative[k + 1] - cumulative[k];
    let s = if seg > 0.0 {
        ((t - cumulative[k]) / seg).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (k, interpolate(&wp[k], &wp[k + 1], s))
}

/// Stage 2: random shortcuts between points anywhere on the path.
fn shortcut<W: ValidityWorld + ?Sized>(
    world: &W,
    wp: &mut Vec<Joints>,
    params: &Simplifier,
    rng: &mut StdRng,
    counter: &CheckCounter,
) {
    let mut cumulative = Vec::with_capacity(wp.len());
    let mut failures = 0;
    for _ in 0..params.shortcut_attempts {
        if wp.len() <= 2 || failures >= params.max_failures_in_a_row {
            return;
        }
        cumulative.clear();
        cumulative.push(0.0);
        for s in wp.windows(2) {
            let last = cumulative[cumulative.len() - 1];
            cumulative.push(last + distance(&s[0], &s[1]));
        }
        let total = cumulative[cumulative.len() - 1];
        let mut t1 = rng.random::<f64>() * total;
        let mut t2 = rng.random::<f64>() * total;
        if t1 > t2 {
            std::mem::swap(&mut t1, &mut t2);
        }
        let (ia, pa) = point_at(wp, &cumulative, t1);
        let (ib, pb) = point_at(wp, &cumulative, t2);
        if ia == ib {
            failures += 1;
            continue;
        }
        if !counter.filtered_motion_within(
            world,
            &pa,
            &pb,
            params.resolution.max(1e-4),
            params.motion_budget.max(1),
        ) {
            failures += 1;
            continue;
        }
        let mut candidate: Vec<Joints> = Vec::with_capacity(wp.len() + 2);
        candidate.extend_from_slice(&wp[..=ia]);
        if distance_squared(&pa, &wp[ia]) > SAME_POINT_SQ {
            candidate.push(pa);
        }
        if distance_squared(&pb, &wp[ib + 1]) > SAME_POINT_SQ {
            candidate.push(pb);
        }
        candidate.extend_from_slice(&wp[ib + 1..]);
        if path_length(&candidate) < total - 1e-9 {
            *wp = candidate;
            failures = 0;
        } else {
            failures += 1;
        }
    }
}

/// Stage 3: one pass of corner tightening; returns whether anything moved.
fn tighten<W: ValidityWorld + ?Sized>(
    world: &W,
    wp: &mut [Joints],
    res: f64,
    budget: u64,
    counter: &CheckCounter,
) -> bool {
    let mut moved = false;
    for i in 1..wp.len().saturating_sub(1) {
        let mid = interpolate(&wp[i - 1], &wp[i + 1], 0.5);
        let candidate = interpolate(&wp[i], &mid, 0.5);
        if distance_squared(&candidate, &wp[i]) < 1e-12 {
            continue;
        }
        if counter.filtered_motion_within(world, &wp[i - 1], &candidate, res, budget)
            && counter.filtered_motion_within(world, &candidate, &wp[i + 1], res, budget)
        {
            wp[i] = candidate;
            moved = true;
        }
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::validity::MotionValidator;
    use crate::validity::fixtures::{BoxWorld, wall_world};

    #[test]
    fn shortens_and_stays_valid() {
        let w = wall_world();
        // A valid zig-zag over the wall's gap at joint 2 ∈ (1.5, 2.5).
        let raw = Path {
            waypoints: vec![
                [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                [-1.0, 0.5, 0.3, 0.0, 0.0, 0.0],
                [-0.6, 1.0, -0.3, 0.2, 0.0, 0.0],
                [-0.4, 2.0, 0.3, 0.0, 0.0, 0.0],
                [0.0, 2.0, 0.0, 0.0, 0.1, 0.0],
                [0.5, 2.0, 0.0, -0.2, 0.0, 0.0],
                [0.7, 1.0, 0.4, 0.0, 0.0, 0.3],
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ],
        };
        for e in raw.waypoints.windows(2) {
            assert!(w.check_motion(&e[0], &e[1]));
        }
        let counter = CheckCounter::default();
        for seed in 0..10 {
            let s = Simplifier {
                seed,
                ..Simplifier::default()
            }
            .simplify(&w, &raw, &counter);
            assert_eq!(s.waypoints[0], raw.waypoints[0]);
            assert_eq!(s.waypoints.last(), raw.waypoints.last());
            assert!(
                s.length() < raw.length() * 0.9,
                "{} vs {}",
                s.length(),
                raw.length()
            );
            assert!(s.waypoints.len() < raw.waypoints.len());
            for e in s.waypoints.windows(2) {
                assert!(w.check_motion(&e[0], &e[1]));
            }
        }
        assert!(counter.motion_checks() > 0);
    }

    #[test]
    fn free_space_collapses_to_one_segment() {
        let w = BoxWorld { boxes: vec![] };
        let raw = Path {
            waypoints: vec![
                [0.0; 6],
                [1.0; 6],
                [1.0; 6],
                [0.5, 2.0, 0.0, 0.0, 0.0, 0.0],
                [3.0; 6],
            ],
        };
        let s = Simplifier::default().simplify(&w, &raw, &CheckCounter::default());
        assert_eq!(s.waypoints, vec![[0.0; 6], [3.0; 6]]);
    }

    #[test]
    fn interpolate_to_resolution() {
        let p = Path {
            waypoints: vec![
                [0.0; 6],
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                [1.0, 0.25, 0.0, 0.0, 0.0, 0.0],
            ],
        };
        let q = p.interpolate(0.1);
        assert_eq!(q.waypoints.len(), 1 + 10 + 3);
        assert!((q.length() - p.length()).abs() < 1e-12);
        assert!(
            q.waypoints
                .windows(2)
                .all(|s| distance(&s[0], &s[1]) <= 0.1 + 1e-12)
        );
        assert_eq!(q.waypoints[10], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    }
}
