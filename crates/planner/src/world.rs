//! [`evade_geometry::CollisionWorld`] as the planner's world: its exact configuration check
//! is the [`StateValidityChecker`], its certified segment check
//! ([`CollisionWorld::motion_free`]) the [`MotionValidator`], and its batched sampled check
//! ([`CollisionWorld::motion_free_sampled`]) the screen a screening planner searches with.

use evade_geometry::CollisionWorld;
use evade_kinematics::Joints;

use crate::validity::{MotionValidator, StateValidityChecker};

impl StateValidityChecker for CollisionWorld {
    #[inline]
    fn is_valid(&self, q: &Joints) -> bool {
        self.is_free(q)
    }

    fn invalid_reason(&self, q: &Joints) -> Option<String> {
        self.check(q).map(|c| c.to_string())
    }

    fn nearest_obstacle(&self, q: &Joints) -> Option<evade_geometry::Proximity> {
        self.nearest(q)
    }
}

impl MotionValidator for CollisionWorld {
    #[inline]
    fn check_motion(&self, a: &Joints, b: &Joints) -> bool {
        self.motion_free(a, b)
    }

    #[inline]
    fn check_motion_within(&self, a: &Joints, b: &Joints, budget: u64) -> bool {
        self.motion_free_within(a, b, budget)
    }

    #[inline]
    fn screen_motion(&self, a: &Joints, b: &Joints, resolution: f64) -> Option<bool> {
        Some(self.motion_free_sampled(a, b, resolution))
    }
}
