//! Recorded streams on the loop's clock.
//!
//! The loop measures a frame's age and the camera's stalls on its own [`Clock`]; a recorded
//! source (a ROS 2 bag, frame directories with their capture stamps) stamps on the
//! recording's clock, hours or years away. [`OnLoopClock`] moves a source's stamps onto the
//! loop clock: at recorded speed the first frame is stamped when it is delivered and the
//! rest keep their recorded spacing (so a frame that arrives late shows its real age); as
//! fast as possible every frame is stamped when it is delivered (its age is the loop's own
//! processing time). Index and joints are left as the source gave them.

use std::time::Duration;

use evade_camera::{FrameSource, SourceError, TimedFrame};

use crate::Clock;

/// How [`OnLoopClock`] maps stamps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rebase {
    /// The first frame at its delivery time, the rest at their recorded offsets from it
    /// (for a source played at recorded speed).
    KeepSpacing,
    /// Every frame at its delivery time (for a source played as fast as possible).
    AtDelivery,
}

/// A source whose stamps are moved onto the loop's clock (see the module doc).
pub struct OnLoopClock<S> {
    inner: S,
    clock: Clock,
    mode: Rebase,
    offset: Option<f64>,
}

impl<S: FrameSource> OnLoopClock<S> {
    /// Wraps `inner`.
    pub fn new(inner: S, clock: Clock, mode: Rebase) -> OnLoopClock<S> {
        OnLoopClock {
            inner,
            clock,
            mode,
            offset: None,
        }
    }
}

impl<S: FrameSource> FrameSource for OnLoopClock<S> {
    fn name(&self) -> String {
        self.inner.name()
    }

    fn period(&self) -> Option<f64> {
        self.inner.period()
    }

    fn next_frame(&mut self, timeout: Duration) -> Result<Option<TimedFrame>, SourceError> {
        let Some(mut frame) = self.inner.next_frame(timeout)? else {
            return Ok(None);
        };
        let now = self.clock.now();
        frame.stamp = match self.mode {
            Rebase::AtDelivery => now,
            Rebase::KeepSpacing => {
                let offset = *self.offset.get_or_insert(now - frame.stamp);
                frame.stamp + offset
            }
        };
        Ok(Some(frame))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use evade_camera::{RenderOptions, scenario};

    /// Three frames recorded 1 000 s ago, 0.1 s apart.
    struct Recorded {
        next: u64,
        frame: evade_camera::Frame,
    }

    impl FrameSource for Recorded {
        fn name(&self) -> String {
            "recorded".into()
        }
        fn period(&self) -> Option<f64> {
            Some(0.1)
        }
        fn next_frame(&mut self, _: Duration) -> Result<Option<TimedFrame>, SourceError> {
            if self.next == 3 {
                return Ok(None);
            }
            self.next += 1;
            Ok(Some(TimedFrame {
                index: self.next - 1,
                stamp: -1000.0 + 0.1 * (self.next - 1) as f64,
                joints: Some([0.0; 6]),
                frame: self.frame.clone(),
            }))
        }
    }

    fn recorded() -> Recorded {
        let scene = scenario::validation_1();
        let camera = scenario::default_camera(true).half().half();
        let (frame, _) = scenario::render_scene(
            "v1",
            None,
            &scene,
            &[0.0; 6],
            &camera,
            &RenderOptions::exact(),
        );
        Recorded { next: 0, frame }
    }

    #[test]
    fn recorded_stamps_land_on_the_loop_clock() {
        let clock = Clock::start();
        let mut spaced = OnLoopClock::new(recorded(), clock, Rebase::KeepSpacing);
        let t = Duration::from_millis(10);
        let a = spaced.next_frame(t).unwrap().unwrap();
        let b = spaced.next_frame(t).unwrap().unwrap();
        let now = clock.now();
        assert!(
            a.stamp >= 0.0 && a.stamp <= now,
            "first frame stamped at delivery"
        );
        assert!(((b.stamp - a.stamp) - 0.1).abs() < 1e-9, "spacing kept");
        assert_eq!((a.index, b.index, b.joints), (0, 1, Some([0.0; 6])));

        let mut fast = OnLoopClock::new(recorded(), clock, Rebase::AtDelivery);
        let mut last = f64::NEG_INFINITY;
        let mut n = 0;
        while let Some(f) = fast.next_frame(t).unwrap() {
            assert!(f.stamp >= last && f.stamp <= clock.now());
            last = f.stamp;
            n += 1;
        }
        assert_eq!(n, 3, "the stream ends with its source");
    }
}
