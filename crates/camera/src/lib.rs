//! # evade-camera
//!
//! The camera side of evade: the on-disk **frame directory** every RGB-D frame uses (simulated,
//! recorded or live), and a **simulated RGB-D camera** of the robot cell that produces such
//! frames with per-pixel ground truth — the embedded default for users without a UR3 and a
//! Kinect v2, and the source of labelled training and test images for the segmenter.
//!
//! - [`frame`]: [`Frame`] (`color.png` 8-bit RGB, `depth.png` 16-bit depth along the optical
//!   axis in units of `depth_scale` m with 0 = no reading, optional `labels.png` 8-bit class
//!   ids, `camera.json` with pinhole intrinsics, `depth_scale`, `camera_to_base` as a row-major
//!   4×4 pose in the robot base frame with OpenCV axes — x right, y down, z forward — and
//!   optional Brown–Conrady distortion and unregistered-depth fields). [`read_frame`] rejects
//!   missing files, wrong bit depths, corrupt or truncated PNGs, size mismatches and invalid
//!   numbers with errors naming the file; [`write_frame`] writes atomically (temporary
//!   directory, then rename) and deterministically (a frame read and written again is
//!   byte-for-byte identical). The format is specified in `FORMAT.md`.
//! - [`colour`]: sRGB ↔ HSV and [`colour::HsvRange`], the hue/saturation/value boxes that
//!   known objects' colour models are made of (the dataset draws object colours from them,
//!   `evade-vision`'s recogniser tests pixels against them).
//! - [`labels`]: the fixed class ids of every `labels.png` (0 background, 1 obj1 orange
//!   cylinder, 2 obj2 red cylinder, 3 robot base, 4 rest of the robot, 5 table, 6 wall,
//!   7 unknown object) and the mapping from scene label strings.
//! - [`render`]: the CPU ray caster ([`render()`]): analytic ray–box/cylinder/sphere/capsule
//!   intersection, 16×16 tile culling with per-primitive screen bounds, rayon over bands of rows,
//!   Lambert shading, and a time-of-flight sensor model ([`Noise`]: colour noise, exposure
//!   variation, depth noise σ = 1.5 mm·z², dropouts, grazing-angle holes, flying pixels at depth
//!   edges, 0.5–4.5 m range) — seeded, deterministic, switchable off.
//! - [`scenario`]: a geometry `Scene` at a joint configuration as primitives (the robot drawn
//!   from exactly `evade_geometry::ur_housings`, so picture and collision model agree), the
//!   default Kinect-v2-like camera 1.75 m in front of the base, the seed's validation scenes 1–3,
//!   the seeded random scene generator, and [`scenario::Truth`] (`truth.json`).
//! - [`randomise`]: domain randomisation of the random scenes ([`randomise::Randomisation`]:
//!   known-object colours across their configured ranges, light, materials, textures, camera
//!   pose and intrinsics, depth-noise families, distractor clutter), each switch separate,
//!   seeded.
//! - [`dataset`]: parallel, resumable generation of labelled datasets (`frame_000000/`, …).
//! - [`sheet`]: contact sheets (colour | depth | labels) for people to look at.
//! - [`script`]: a scene file's `[[script]]` section (objects that appear, move and leave at
//!   given times, for the simulated camera), [`script::load_scene_with_script`]; errors name
//!   the file, the entry and the field.
//! - [`source`]: [`FrameSource`], the one trait every stream of frames implements (simulated
//!   camera, frame-directory sequences, bags, camera drivers), with [`TimedFrame`]'s capture
//!   stamp and optional capture joints; what a driver must provide is documented there.
//!
//! What it is not: no perception (point clouds, segmentation and obstacle fitting are
//! `evade-vision` and `evade-seg`), no camera drivers, no GPU. It knows nothing of sockets.
//!
//! ```
//! use evade_camera::{RenderOptions, scenario};
//! let scene = scenario::validation_2();
//! let camera = scenario::default_camera(true).half(); // 480 × 270 for a quick doc test
//! let q = scene.start.unwrap();
//! let (frame, truth) =
//!     scenario::render_scene("validation-2", None, &scene, &q, &camera, &RenderOptions::exact());
//! assert_eq!((frame.color.width, frame.color.height), (480, 270));
//! assert!(truth.class_pixels[evade_camera::labels::OBJ1 as usize] > 0);
//! ```
//!
//! ## Design decision
//!
//! The renderer is a hand-written ray caster rather than a rasteriser or a rendering crate:
//! the scene is a few dozen analytic primitives, and casting one ray per pixel against them
//! gives the exact depth along the optical axis (the ray `(x, y, 1)` has its parameter equal to
//! the depth), exact per-pixel labels, and surfaces to the last bit of the geometry the collision
//! checker uses — which is what the perception tests need — with no meshes, no GPU and no
//! dependencies beyond rayon and png. Tile culling keeps it within the 50 ms / 200 ms budgets.
//! The per-pixel noise comes from a counter-based hash of (seed, pixel) instead of a shared
//! generator so that frames do not depend on thread scheduling.

#![deny(missing_docs)]

pub mod colour;
pub mod dataset;
pub mod frame;
pub mod labels;
pub mod randomise;
pub mod render;
pub mod scenario;
pub mod script;
pub mod sequence;
pub mod sheet;
pub mod sim_source;
pub mod source;

use std::path::PathBuf;

pub use frame::{
    CameraInfo, DEFAULT_DEPTH_SCALE, DepthImage, DepthSensor, Distortion, Frame, LabelImage,
    RgbImage, read_frame, write_frame,
};
pub use render::{
    DepthFamily, Light, Materials, Noise, Primitive, RenderOptions, Solid, Textures, render,
};
pub use source::{FrameSource, SourceError, TimedFrame};

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A file or directory could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A required file of a frame directory is absent.
    #[error("{}: missing (a frame directory needs camera.json, color.png and depth.png)", path.display())]
    MissingFile {
        /// The missing file.
        path: PathBuf,
    },
    /// A PNG that is corrupt, truncated or of the wrong colour type or bit depth.
    #[error("{}: {message}", path.display())]
    Png {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A `camera.json` that does not parse or holds an invalid value.
    #[error("{}: {message}", path.display())]
    CameraJson {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An image whose size disagrees with `camera.json`.
    #[error("{}: image is {}×{} pixels but camera.json says {}×{}", file.display(), found.0, found.1, expected.0, expected.1)]
    SizeMismatch {
        /// The image file.
        file: PathBuf,
        /// Size from `camera.json`.
        expected: (u32, u32),
        /// Size of the image.
        found: (u32, u32),
    },
    /// Camera values that make no sense.
    #[error("invalid camera: {0}")]
    InvalidCamera(String),
    /// A bad argument (scene name, joints, count).
    #[error("{0}")]
    InvalidArgument(String),
    /// A `truth.json` that does not parse or holds an invalid value.
    #[error("{}: {message}", path.display())]
    TruthJson {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Fuzz entry point: parses arbitrary bytes as `camera.json`; never panics.
pub fn fuzz_camera_json(data: &[u8]) {
    let _ = frame::parse_camera_json(data);
}

/// Fuzz entry point: parses arbitrary bytes as `truth.json`; never panics.
pub fn fuzz_truth_json(data: &[u8]) {
    let _ = scenario::Truth::parse(data, std::path::Path::new("truth.json"));
}

/// Fuzz entry point: decodes arbitrary bytes as each of the frame's PNG kinds; never panics.
pub fn fuzz_png(data: &[u8]) {
    let _ = frame::decode_color_png(data);
    let _ = frame::decode_depth_png(data, DEFAULT_DEPTH_SCALE);
    let _ = frame::decode_labels_png(data);
}
