//! Frame streams: the one trait every source of RGB-D frames implements — the simulated camera,
//! a sequence of frame directories, a recorded ROS 2 bag, and later a camera driver.
//!
//! A source hands out [`TimedFrame`]s in capture order. Each carries its **capture stamp** in
//! seconds on the source's own clock (a monotonic clock for a live source, the recording's
//! clock for a bag), and, where the source knows them, the arm's joints at that stamp (a bag's
//! `/joint_states` interpolated at the image stamp; the simulated camera's render joints). A
//! consumer that reads the arm itself (RTDE) uses its own joint history at the stamp instead.
//!
//! What a driver must provide, so that adding one is one file implementing [`FrameSource`]:
//!
//! - **intrinsics** of the colour camera (`CameraInfo`: focal lengths, principal point,
//!   distortion where there is any) and its pose in the robot base frame (`camera_to_base`);
//! - **depth registered to the colour grid** (one depth per colour pixel, in `depth_scale`
//!   metres, 0 = no reading), or an unregistered depth image with the depth sensor's own
//!   intrinsics and extrinsics in `CameraInfo::depth_sensor`;
//! - **a capture stamp** per frame, taken as close to the exposure as the hardware allows,
//!   strictly increasing; a source that can drop frames says so by its stamps (a gap), never by
//!   re-stamping.
//!
//! Blocking: [`FrameSource::next_frame`] waits at most the given timeout. `Ok(None)` is the end
//! of the stream; [`SourceError::Timeout`] is a stall (the consumer decides what a stall means,
//! e.g. stop the arm after three frame periods).

use std::time::Duration;

use evade_kinematics::Joints;

use crate::Frame;

/// One frame of a stream with when it was captured.
#[derive(Clone, Debug, PartialEq)]
pub struct TimedFrame {
    /// Position in the stream (0, 1, 2, … as the source produced it; a gap means dropped).
    pub index: u64,
    /// Capture time in seconds on the source's clock.
    pub stamp: f64,
    /// The arm's joints at `stamp`, where the source knows them.
    pub joints: Option<Joints>,
    /// The images and the camera.
    pub frame: Frame,
}

/// Why a source gave no frame.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// No frame arrived within the timeout (the stream may go on).
    #[error("{source_name}: no frame within {waited:?}")]
    Timeout {
        /// [`FrameSource::name`] of the source.
        source_name: String,
        /// How long the call waited.
        waited: Duration,
    },
    /// The source is broken (unreadable file, bad message, lost device); the stream is over.
    #[error("{source_name}: {message}")]
    Failed {
        /// [`FrameSource::name`] of the source.
        source_name: String,
        /// What went wrong, naming the file, topic or message.
        message: String,
    },
}

/// A stream of RGB-D frames in capture order.
pub trait FrameSource: Send {
    /// A short name for messages (`sim camera 30 Hz`, a directory, a bag file).
    fn name(&self) -> String;

    /// The nominal time between frames in seconds, where the source has one (a camera's rate,
    /// a bag's median image period).
    fn period(&self) -> Option<f64>;

    /// The next frame, waiting at most `timeout`. `Ok(None)`: the stream has ended.
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<TimedFrame>, SourceError>;
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn name(&self) -> String {
        (**self).name()
    }
    fn period(&self) -> Option<f64> {
        (**self).period()
    }
    fn next_frame(&mut self, timeout: Duration) -> Result<Option<TimedFrame>, SourceError> {
        (**self).next_frame(timeout)
    }
}
