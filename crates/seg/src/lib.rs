//! # evade-seg: semantic segmentation of the camera's colour image
//!
//! The seed's final recogniser: DeepLab v3+ (Chen et al., 2018) on a ResNet-18 encoder
//! (He et al., 2016), in pure Rust on candle, CPU only — inference **and** training. It labels
//! every pixel of an RGB frame with the simulated camera's class ids (0 background, 1 obj1,
//! 2 obj2, 3 robot base, 4 robot, 5 table, 6 wall, 7 unknown object); the vision crate turns
//! those labels plus depth into obstacles.
//!
//! The shipped network reads depth as a fourth input channel (RGB-D; the seed's network read
//! colour only): in the simulated cell the robot's light-grey links stand in front of a
//! light-grey wall, and only depth tells them apart. [`model::ModelConfig::depth`] selects
//! it; an RGB-only network is still supported (`evade seg train --rgb-only`).
//!
//! What it is not: it knows nothing of point clouds, camera poses or the robot (the size
//! check takes the focal lengths, nothing else of a camera); it reads only a
//! frame directory's `color.png`, `depth.png` (registered to the colour image) and
//! `labels.png` (the format belongs to evade-camera) and writes a `labels.png`. It is the
//! only crate of the workspace that depends on candle.
//!
//! Main types: [`Segmenter`] (load weights, `predict_rgbd(width, height, rgb, depth) ->
//! labels`), [`Upsampling`] (from the cell scores to pixels), [`refine::Refiner`] (a small
//! perceptron that re-labels the pixels near the upsampled boundaries at full resolution, with
//! per-class score offsets calibrated for a recall by [`refine::OffsetSweep`]),
//! [`size::SizeCheck`] (a region of the size-told classes seen whole and too small for its
//! class takes the class its size allows: the mahogany cylinder is the orange one's colour at
//! half the brightness, so under random light only size tells them apart),
//! [`model::DeepLabV3Plus`] (the network, one file read top to bottom),
//! [`train::Trainer`] / [`train::run`] (the seed's SGD recipe with checkpoints and resume;
//! colour jitter, flips and [`photometric::Photometric`] blur, sensor noise and JPEG;
//! fine-tuning from a checkpoint, or from exported weights, whose folded BatchNorms
//! [`train::Trainer::init_from_exported`] unfolds with statistics measured on training frames),
//! [`eval::Confusion`] (recall, IoU and the row-normalised confusion matrix of the seed's
//! table 7).
//!
//! The key design decision is size: a full-width DeepLab v3+ at 960×540 costs tens of GFLOPs
//! per frame, far beyond a 250 ms budget on two cores (issue 20's target is 120 ms). The
//! network runs at a width multiplier of 0.25 on a 448×256 internal image (height a multiple of 16; frames are area-resized down),
//! and the stride-4 scores are brought straight to the frame's size by colour- and
//! depth-guided joint bilateral upsampling ([`upsample`]: the full-resolution image decides
//! where a boundary runs between two cells, which a quarter-resolution network cannot), and
//! BatchNorm is folded into the convolutions at export, so the shipped weights are 2 MB of f16
//! and inference is a handful of convolutions. What a quarter-resolution network cannot see
//! even so (perfect cell scores through the upsampling reach only 0.945 recall of the robot
//! base), the [`refine`] stage recovers: the pixels within a few pixels of an upsampled
//! boundary are re-labelled from a 5×5 full-resolution patch of colour, depth and upsampled
//! probabilities by a 20 kB perceptron trained on the network's own held-out errors.
//!
//! Why hand-written rather than a crate: there is no DeepLab in candle-transformers, and the
//! network is ~300 lines. In training, convolutions go through
//! [`conv`] (im2col + one matrix product, hand-written col2im backward) because candle's own
//! CPU convolution backward made a training step 2.7× slower and mis-sizes gradients when
//! height and width differ in parity.
//!
//! Inference does not go through candle at all: [`fast::FastNet`] is the same network
//! (weights converted to `f32` and BatchNorm folded once, at load) run on plain buffers, each
//! convolution cut into column tiles whose im2col feeds one `gemm` call (the `gemm` crate
//! candle uses, AVX2/FMA kernels chosen at run time) with bias, residual and ReLU fused and
//! concatenations written in place — 2.5–3× faster than candle's forward pass on two cores.
//! [`Segmenter`] uses it for every network loaded from a file; [`Engine::Reference`] keeps
//! candle's pass, which the engine is tested against (random networks, shapes and
//! geometries) and which a network in training uses. [`Segmenter::profile`] times every
//! stage; `cargo bench -p evade-seg` prints that profile for both engines.
//!
//! Training runs from scratch (no ImageNet weights can be downloaded). BatchNorm uses batch
//! statistics while training, running averages in evaluation, and is folded into the
//! convolutions at export ([`model::fold_batch_norms`]). Training may use random crops of the
//! internal image ([`train::TrainOptions::crop`]) to make steps cheaper.

#![deny(missing_docs)]

pub mod conv;
pub mod eval;
pub mod fast;
pub mod image;
pub mod init;
pub mod model;
pub mod photometric;
pub mod refine;
pub mod segmenter;
pub mod size;
pub mod train;
pub mod upsample;
pub mod weights;

pub use segmenter::{Engine, Segmenter};
pub use upsample::Upsampling;

use std::path::PathBuf;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum SegError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// An image file is not a valid PNG of the expected kind.
    #[error("{path}: {reason}")]
    BadImage {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A weight file is malformed or does not fit the network.
    #[error("weights {what}: {reason}")]
    BadWeights {
        /// The file (or "embedded").
        what: String,
        /// What is wrong.
        reason: String,
    },
    /// Input of the wrong size or content.
    #[error("bad input: {0}")]
    BadInput(String),
    /// Training produced a non-finite loss.
    #[error("training diverged (non-finite loss) in epoch {epoch}; lower the learning rate")]
    Diverged {
        /// 1-based epoch.
        epoch: usize,
    },
    /// A tensor operation failed.
    #[error("tensor operation: {0}")]
    Tensor(#[from] candle_core::Error),
    /// An internal inconsistency (a bug).
    #[error("internal: {0}")]
    Internal(String),
}
