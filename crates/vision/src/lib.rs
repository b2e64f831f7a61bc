//! evade-vision: from an RGB-D frame to the obstacles around the robot, in the robot base
//! frame.
//!
//! This crate is the seed thesis's perception (§3.3–3.8, annex 1) rebuilt so that what the
//! seed's own validation 3 exposed cannot happen again: a thing no recogniser knows still
//! becomes an obstacle, and the robot base is never "found" in the image — its pose is the
//! camera's extrinsic calibration (`base_from_camera`), estimated once by [`calibrate`].
//!
//! What it is:
//! - [`cloud`]: organised clouds (one point per pixel) back-projected from depth, moved into
//!   the base frame, cropped to a [`Workspace`].
//! - [`voxel`]: grid-average downsampling (MATLAB `pcdownsample gridAverage`), hand-written
//!   for speed: packed cell keys without libm, runs of consecutive pixels summed in
//!   registers, a direct-mapped cache in front of an open-addressing map, rayon over one
//!   contiguous slice per thread (a 1920 × 1080 frame in about 16 ms on one core).
//! - [`colour`]: the seed's first recogniser, per-channel colour thresholds (kept as the
//!   seed's algorithm; the pipeline does not use it).
//! - [`known`]: the known objects as configuration ([`KnownObject`]: name, class id, shape,
//!   nominal size with tolerance, a colour model of HSV ranges), their checks, and the
//!   per-pixel colour-model masks the label-free recogniser starts from.
//! - [`structure`]: removal of the static cell (table, wall boxes, with the depth noise each
//!   frame measures behind them, [`DepthNoise`]) and of the robot itself (its collision
//!   spheres at the capture joints, padded).
//! - [`cluster`]: Euclidean clustering as connected components on the voxel grid.
//! - [`fit`]: upright-cylinder fits to the visible surface (the known objects), yaw boxes,
//!   and the seed's middle-40 %-pixel centroid as the baseline.
//! - [`shadow`]: the hidden space behind an unknown object, which is not free, and behind
//!   whatever hides part of it.
//! - [`pipeline`]: all of it in order, with per-stage timings ([`perceive`]).
//! - [`obstacle`]: the output ([`Obstacle`], [`ObstacleSet`], the `obstacles.json` format).
//! - [`overlay`]: the seed-style segmentation overlay with projected obstacle outlines.
//! - [`calibrate`]: `base_from_camera` from a frame of the robot at known joints, by fitting
//!   the robot's sphere model to its depth points.
//! - [`score`]: reported obstacles scored against the objects really there (centre and size
//!   errors of the known cylinders, covered volume, false obstacles), for tests and
//!   `evade perceive-eval`.
//!
//! What it is NOT: a segmenter (the CNN lives in `evade-seg` and hands this crate a label
//! image), a frame reader (that is `evade-camera`), or a collision checker (obstacles become
//! `evade-geometry` objects). It takes plain slices and glam types so that it does not care
//! where a frame came from.
//!
//! Key design decision: every step that can be done geometrically is, so the pipeline runs
//! without any label image (colour search + geometry), and a label image only refines which
//! points are the known objects. Structure is removed by geometry, not by labels; a pixel the
//! segmenter calls "robot" but that lies away from the robot model is kept as a possible
//! obstacle.
#![deny(missing_docs)]

pub mod calibrate;
pub mod cloud;
pub mod cluster;
pub mod colour;
pub mod fit;
pub mod frame;
pub mod known;
pub mod label;
pub mod memory;
pub mod obstacle;
pub mod overlay;
pub mod pipeline;
pub mod score;
pub mod shadow;
pub mod structure;
pub mod voxel;

pub use calibrate::{Calibration, CalibrationConfig, ModelSurface, calibrate};
pub use cloud::{OrganisedCloud, Pinhole, Workspace};
pub use colour::{ColourObject, ColourTarget, colour_search};
pub use evade_camera::colour::{Hsv, HsvRange};
pub use frame::{PreparedFrame, colour_pinhole, robot_spheres, robot_surfaces, static_boxes};
pub use known::{ColourModel, KnownShape, seed_known_objects};
pub use label::Class;
pub use obstacle::{Obstacle, ObstacleLabel, ObstacleSet, ShapeKind, parse_obstacles};
pub use pipeline::{
    ConfigFormat, FrameView, KnownObject, Perception, PerceptionConfig, Recogniser, StageTimings,
    UnknownShape, perceive,
};
pub use structure::{DepthNoise, DepthNoiseParams, Sphere, StaticBox, StructureFilter};
pub use voxel::{VoxelCloud, downsample};

/// Everything that can go wrong in perception.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// A frame, label image or file is unusable; the message names it and what is wrong.
    #[error("{0}")]
    Input(String),
    /// A configuration value is out of range.
    #[error("configuration: {0}")]
    Config(String),
    /// Writing an output failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Calibration could not converge.
    #[error("calibration: {0}")]
    Calibration(String),
}
