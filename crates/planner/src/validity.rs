//! The planner's view of the world, in OMPL's vocabulary: a [`StateValidityChecker`] answers
//! "is this configuration collision-free?", a [`MotionValidator`] answers "is every
//! configuration on this straight joint-space segment collision-free?". Both are `Sync`, so
//! one world can serve planners on several threads.
//!
//! [`JointSpace`] is the state space: joint position limits, the Euclidean joint-space metric,
//! straight-line interpolation and uniform sampling.

use evade_kinematics::Joints;
use rand::Rng;

/// Decides whether one configuration is valid (collision-free). Joint limits are the
/// planner's business ([`JointSpace`]), not the checker's.
pub trait StateValidityChecker: Sync {
    /// `true` when `q` is collision-free.
    fn is_valid(&self, q: &Joints) -> bool;

    /// A human-readable reason why `q` is invalid, e.g. "link wrist_2_link with object
    /// `red_cylinder`"; `None` when `q` is valid.
    fn invalid_reason(&self, q: &Joints) -> Option<String>;

    /// The closest obstacle at `q` and its signed distance (negative: the penetration
    /// depth), for failure reports; `None` when the checker cannot tell (the default) or
    /// there is nothing to hit. Never called on the planner's hot path.
    fn nearest_obstacle(&self, q: &Joints) -> Option<evade_geometry::Proximity> {
        let _ = q;
        None
    }
}

/// Decides whether a straight joint-space motion is valid.
///
/// Contract (as OMPL's `MotionValidator::checkMotion`): `a` is assumed valid; the answer is
/// `true` only if **every** configuration `a + s (b − a)`, `s ∈ (0, 1]`, is valid — a
/// certified answer, not a sampled one. The planner relies on this to return paths that are
/// collision-free between waypoints, not only at them.
pub trait MotionValidator: Sync {
    /// `true` when the whole segment `a → b` (including `b`) is valid.
    fn check_motion(&self, a: &Joints, b: &Joints) -> bool;

    /// [`MotionValidator::check_motion`] with a work budget: may also answer `false` when
    /// certifying the segment would cost more than about `budget` state evaluations
    /// (conservative: `true` is still a certified answer). The default ignores the budget.
    fn check_motion_within(&self, a: &Joints, b: &Joints, budget: u64) -> bool {
        let _ = budget;
        self.check_motion(a, b)
    }

    /// A *sampled* screen of `a → b`, cheaper than the certified check: whether every
    /// configuration at steps of at most `resolution` radians from `a` to `b` (`b` included)
    /// is valid. `Some(false)` proves a collision; `Some(true)` proves nothing between the
    /// samples. `None` (the default) when the world has no screen cheaper than its state
    /// checks one by one. A planner that screens must certify what it returns
    /// ([`crate::PlannerConfig::screen`]).
    fn screen_motion(&self, a: &Joints, b: &Joints, resolution: f64) -> Option<bool> {
        let _ = (a, b, resolution);
        None
    }
}

/// The world as a screening planner sees it: state checks are the world's, and every motion
/// check is the world's sampled screen at `resolution` ([`MotionValidator::screen_motion`]),
/// not its certified check. What a planner finds in it is certified afterwards
/// (`planning::certify`).
pub(crate) struct Screened<'a, W: ?Sized> {
    pub(crate) world: &'a W,
    pub(crate) resolution: f64,
}

impl<W: ValidityWorld + ?Sized> StateValidityChecker for Screened<'_, W> {
    #[inline]
    fn is_valid(&self, q: &Joints) -> bool {
        self.world.is_valid(q)
    }

    fn invalid_reason(&self, q: &Joints) -> Option<String> {
        self.world.invalid_reason(q)
    }

    fn nearest_obstacle(&self, q: &Joints) -> Option<evade_geometry::Proximity> {
        self.world.nearest_obstacle(q)
    }
}

impl<W: ValidityWorld + ?Sized> MotionValidator for Screened<'_, W> {
    #[inline]
    fn check_motion(&self, a: &Joints, b: &Joints) -> bool {
        self.world
            .screen_motion(a, b, self.resolution)
            .unwrap_or_else(|| self.world.check_motion(a, b))
    }

    /// The screen is cheap everywhere: the budget (which bounds the certified check's work)
    /// does not apply.
    #[inline]
    fn check_motion_within(&self, a: &Joints, b: &Joints, _budget: u64) -> bool {
        self.check_motion(a, b)
    }

    #[inline]
    fn screen_motion(&self, a: &Joints, b: &Joints, resolution: f64) -> Option<bool> {
        self.world.screen_motion(a, b, resolution)
    }
}

/// A world that answers both questions (the usual case: a collision world).
pub trait ValidityWorld: StateValidityChecker + MotionValidator {}

impl<T: StateValidityChecker + MotionValidator> ValidityWorld for T {}

/// The joint space the planner searches: a box of position limits with the Euclidean metric.
///
/// Coordinates are *unwrapped*: a UR joint with ±360° limits spans two turns, and `q` and
/// `q + 2π` are different states (same pose, different cable twist).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSpace {
    /// Lower position limits, radians.
    pub lower: Joints,
    /// Upper position limits, radians.
    pub upper: Joints,
}

impl JointSpace {
    /// The space of a model's `position_limits` (`[lower, upper]` per joint).
    pub fn from_limits(limits: &[[f64; 2]; 6]) -> JointSpace {
        JointSpace {
            lower: std::array::from_fn(|i| limits[i][0]),
            upper: std::array::from_fn(|i| limits[i][1]),
        }
    }

    /// Whether `q` lies inside the limits (inclusive).
    pub fn contains(&self, q: &Joints) -> bool {
        (0..6).all(|i| q[i] >= self.lower[i] && q[i] <= self.upper[i])
    }

    /// The first joint outside its limits: `(index, value, [lower, upper])`.
    pub fn violation(&self, q: &Joints) -> Option<(usize, f64, [f64; 2])> {
        (0..6)
            .find(|&i| !(q[i] >= self.lower[i] && q[i] <= self.upper[i]))
            .map(|i| (i, q[i], [self.lower[i], self.upper[i]]))
    }

    /// A uniformly random state inside the limits.
    #[inline]
    pub fn sample<R: Rng>(&self, rng: &mut R) -> Joints {
        std::array::from_fn(|i| {
            self.lower[i] + (self.upper[i] - self.lower[i]) * rng.random::<f64>()
        })
    }
}

/// Squared Euclidean joint-space distance.
#[inline(always)]
pub fn distance_squared(a: &Joints, b: &Joints) -> f64 {
    let mut s = 0.0;
    for i in 0..6 {
        let d = a[i] - b[i];
        s += d * d;
    }
    s
}

/// Euclidean joint-space distance, radians.
#[inline(always)]
pub fn distance(a: &Joints, b: &Joints) -> f64 {
    distance_squared(a, b).sqrt()
}

/// `a + s (b − a)`.
#[inline(always)]
pub fn interpolate(a: &Joints, b: &Joints, s: f64) -> Joints {
    std::array::from_fn(|i| a[i] + s * (b[i] - a[i]))
}

/// Counts the questions a planner asks of a world (the `collision_checks` statistic).
///
/// Plain counters (`Cell`): one counter per planning call, on the planner's own thread.
#[derive(Debug, Default)]
pub struct CheckCounter {
    states: std::cell::Cell<u64>,
    motions: std::cell::Cell<u64>,
}

impl CheckCounter {
    /// `world.is_valid(q)`, counted.
    #[inline]
    pub fn is_valid<W: StateValidityChecker + ?Sized>(&self, world: &W, q: &Joints) -> bool {
        self.states.set(self.states.get() + 1);
        world.is_valid(q)
    }

    /// `world.check_motion(a, b)`, counted.
    #[inline]
    pub fn check_motion<W: MotionValidator + ?Sized>(
        &self,
        world: &W,
        a: &Joints,
        b: &Joints,
    ) -> bool {
        self.motions.set(self.motions.get() + 1);
        world.check_motion(a, b)
    }

    /// `world.check_motion_within(a, b, budget)`, counted as a motion check.
    #[inline]
    pub fn check_motion_within<W: MotionValidator + ?Sized>(
        &self,
        world: &W,
        a: &Joints,
        b: &Joints,
        budget: u64,
    ) -> bool {
        self.motions.set(self.motions.get() + 1);
        world.check_motion_within(a, b, budget)
    }

    /// State checks so far.
    pub fn state_checks(&self) -> u64 {
        self.states.get()
    }

    /// Motion (segment) checks so far.
    pub fn motion_checks(&self) -> u64 {
        self.motions.get()
    }

    /// State plus motion checks.
    pub fn total(&self) -> u64 {
        self.states.get() + self.motions.get()
    }
}

impl CheckCounter {
    /// A cheap *uncertified* filter for segment a→b: the states at steps of at most
    /// `resolution` radians, each counted as a state check. `false` proves a collision;
    /// `true` proves nothing between the samples.
    ///
    /// The order is coarse to fine (`b`, then the midpoint, the quarter points, …: the
    /// van der Corput order of the steps), so an obstacle across the middle of the segment is
    /// found after a few states rather than after walking half of it.
    ///
    /// A world with a batched screen ([`MotionValidator::screen_motion`]) answers it in one
    /// call (counted as one motion check).
    pub fn sampled_motion<W: ValidityWorld + ?Sized>(
        &self,
        world: &W,
        a: &Joints,
        b: &Joints,
        resolution: f64,
    ) -> bool {
        if let Some(free) = world.screen_motion(a, b, resolution) {
            self.motions.set(self.motions.get() + 1);
            return free;
        }
        if !self.is_valid(world, b) {
            return false;
        }
        let n = (distance(a, b) / resolution).ceil() as usize;
        if n < 2 {
            return true;
        }
        // Each k in 1..n once: the top stride's multiples, then at every halved stride the
        // odd multiples of it.
        let mut stride = 1usize << (usize::BITS - 1 - n.leading_zeros());
        let mut first = true;
        while stride >= 1 {
            let (start, step) = if first {
                (stride, stride)
            } else {
                (stride, 2 * stride)
            };
            let mut k = start;
            while k < n {
                let q = interpolate(a, b, k as f64 / n as f64);
                if !self.is_valid(world, &q) {
                    return false;
                }
                k += step;
            }
            first = false;
            stride /= 2;
        }
        true
    }

    /// The certified motion check behind the sampled filter: `sampled_motion` first (cheap
    /// rejection of most colliding segments), then `check_motion`; with an infinite
    /// `resolution`, `check_motion` alone.
    pub fn filtered_motion<W: ValidityWorld + ?Sized>(
        &self,
        world: &W,
        a: &Joints,
        b: &Joints,
        resolution: f64,
    ) -> bool {
        self.filtered_motion_within(world, a, b, resolution, u64::MAX)
    }

    /// [`CheckCounter::filtered_motion`] with the certified check's work budget (see
    /// [`MotionValidator::check_motion_within`]).
    pub fn filtered_motion_within<W: ValidityWorld + ?Sized>(
        &self,
        world: &W,
        a: &Joints,
        b: &Joints,
        resolution: f64,
        budget: u64,
    ) -> bool {
        if resolution.is_infinite() {
            return self.check_motion_within(world, a, b, budget);
        }
        self.sampled_motion(world, a, b, resolution)
            && self.check_motion_within(world, a, b, budget)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// Records the joint-1 value of every state asked about; invalid where joint 1 equals
    /// `wall` (to the rounding of the interpolation).
    struct Recorder {
        asked: Mutex<Vec<f64>>,
        wall: Option<f64>,
    }

    impl StateValidityChecker for Recorder {
        fn is_valid(&self, q: &Joints) -> bool {
            self.asked.lock().expect("not poisoned").push(q[0]);
            self.wall.is_none_or(|w| (q[0] - w).abs() > 1e-9)
        }
        fn invalid_reason(&self, _: &Joints) -> Option<String> {
            None
        }
    }

    /// No screen: `sampled_motion` asks the states one by one.
    impl MotionValidator for Recorder {
        fn check_motion(&self, _: &Joints, _: &Joints) -> bool {
            panic!("sampled_motion asks states only")
        }
    }

    /// The coarse-to-fine order asks about `b` and each interior step `k/n` exactly once,
    /// and any invalid one of them makes the answer `false`.
    #[test]
    fn sampled_motion_visits_every_step_once_coarse_to_fine() {
        let a = [0.0; 6];
        for n in 1..70usize {
            let b = [n as f64, 0.0, 0.0, 0.0, 0.0, 0.0];
            let world = Recorder {
                asked: Mutex::new(Vec::new()),
                wall: None,
            };
            let counter = CheckCounter::default();
            assert!(counter.sampled_motion(&world, &a, &b, 1.0));
            let asked = world.asked.lock().expect("not poisoned").clone();
            assert_eq!(asked[0], n as f64, "n = {n}: b first");
            let mut steps: Vec<i64> = asked[1..].iter().map(|v| v.round() as i64).collect();
            if n >= 4 {
                // The first interior state is a coarse one, not the neighbour of a.
                assert!(steps[0] as usize >= n / 4, "n = {n}: {steps:?}");
            }
            steps.sort_unstable();
            assert_eq!(steps, (1..n as i64).collect::<Vec<_>>(), "n = {n}");
            assert_eq!(counter.state_checks(), n as u64);
            for wall in 1..=n {
                let blocked = Recorder {
                    asked: Mutex::new(Vec::new()),
                    wall: Some(wall as f64),
                };
                assert!(
                    !counter.sampled_motion(&blocked, &a, &b, 1.0),
                    "n = {n}, {wall}"
                );
            }
        }
    }
}

/// Test fixture: a joint space with axis-aligned box obstacles, checked exactly (segment–box
/// slab test), so planner tests do not depend on the collision model.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::*;

    /// Axis-aligned boxes in joint space, `(lower, upper)` corners.
    pub(crate) struct BoxWorld {
        pub(crate) boxes: Vec<(Joints, Joints)>,
    }

    fn inside(q: &Joints, b: &(Joints, Joints)) -> bool {
        (0..6).all(|i| q[i] >= b.0[i] && q[i] <= b.1[i])
    }

    /// Whether the segment a→b meets the closed box (Liang–Barsky / slab test).
    fn segment_hits(a: &Joints, b: &Joints, bx: &(Joints, Joints)) -> bool {
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for i in 0..6 {
            let d = b[i] - a[i];
            if d.abs() < 1e-300 {
                if a[i] < bx.0[i] || a[i] > bx.1[i] {
                    return false;
                }
            } else {
                let mut ta = (bx.0[i] - a[i]) / d;
                let mut tb = (bx.1[i] - a[i]) / d;
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
                if t0 > t1 {
                    return false;
                }
            }
        }
        true
    }

    impl StateValidityChecker for BoxWorld {
        fn is_valid(&self, q: &Joints) -> bool {
            !self.boxes.iter().any(|b| inside(q, b))
        }
        fn invalid_reason(&self, q: &Joints) -> Option<String> {
            self.boxes
                .iter()
                .position(|b| inside(q, b))
                .map(|i| format!("box {i}"))
        }
    }

    impl MotionValidator for BoxWorld {
        fn check_motion(&self, a: &Joints, b: &Joints) -> bool {
            !self.boxes.iter().any(|bx| segment_hits(a, b, bx))
        }
    }

    /// A wall across joint 1 at 0 with a gap far away in joint 2: start and goal on either
    /// side need a detour.
    pub(crate) fn wall_world() -> BoxWorld {
        BoxWorld {
            boxes: vec![
                (
                    [-0.2, -7.0, -7.0, -7.0, -7.0, -7.0],
                    [0.2, 1.5, 7.0, 7.0, 7.0, 7.0],
                ),
                (
                    [-0.2, 2.5, -7.0, -7.0, -7.0, -7.0],
                    [0.2, 7.0, 7.0, 7.0, 7.0, 7.0],
                ),
            ],
        }
    }
}
