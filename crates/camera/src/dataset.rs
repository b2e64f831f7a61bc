//! Labelled datasets of simulated frames for training and testing the segmenter: `N` random
//! scenes ([`crate::scenario::random_scene`]) rendered in parallel into `frame_000000/`,
//! `frame_000001/`, … (each a frame directory plus `truth.json`), resumable.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::Serialize;

use crate::CameraError;
use crate::frame::{self, CAMERA_FILE, COLOR_FILE, DEPTH_FILE, LABELS_FILE};
use crate::labels;
use crate::render::mix64;
use crate::scenario::{RandomSceneParams, random_scene, render_scene};

/// File name of the ground truth beside each simulated frame.
pub const TRUTH_FILE: &str = "truth.json";
/// File name of the dataset description at the dataset root.
pub const DATASET_FILE: &str = "dataset.json";

/// What to generate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DatasetParams {
    /// Number of frames.
    pub count: usize,
    /// Dataset seed; frame `i` uses the scene seed [`frame_seed`]`(seed, i)`.
    pub seed: u64,
    /// Scene generator settings (resolution, noise, jitter…).
    pub scenes: RandomSceneParams,
}

/// What [`generate_dataset`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct DatasetSummary {
    /// Frames rendered and written by this run.
    pub written: usize,
    /// Complete frames found on disk and kept.
    pub kept: usize,
}

/// The scene seed of frame `index` of a dataset with seed `seed`.
pub fn frame_seed(seed: u64, index: usize) -> u64 {
    mix64(seed ^ mix64(index as u64 ^ 0x5eed_f4a3_e000_0000))
}

/// Frame `index` of the dataset `params` describes, with its ground truth (what
/// [`generate_dataset`] writes as `frame_NNNNNN/`).
pub fn render_frame(
    params: &DatasetParams,
    index: usize,
) -> (crate::Frame, crate::scenario::Truth) {
    let seed = frame_seed(params.seed, index);
    let mut sampled = random_scene(seed, &params.scenes);
    if params.scenes.randomise.camera {
        // One dataset, one camera: its intrinsics are drawn from the dataset's seed.
        crate::randomise::jitter_intrinsics(&mut sampled.camera, params.seed);
    }
    render_scene(
        "random",
        Some(seed),
        &sampled.scene,
        &sampled.joints,
        &sampled.camera,
        &sampled.options,
    )
}

/// Directory of frame `index` under `root`: `frame_000042`.
pub fn frame_dir(root: &Path, index: usize) -> PathBuf {
    root.join(format!("frame_{index:06}"))
}

/// Whether a frame directory is complete (every file of a simulated frame is there and not
/// empty). Frames are written atomically, so a present directory is a finished one; the check
/// also catches directories a person emptied by hand.
pub fn is_complete(dir: &Path) -> bool {
    [CAMERA_FILE, COLOR_FILE, DEPTH_FILE, LABELS_FILE, TRUTH_FILE]
        .iter()
        .all(|f| {
            dir.join(f)
                .metadata()
                .is_ok_and(|m| m.is_file() && m.len() > 0)
        })
}

#[derive(Serialize)]
struct DatasetJson<'a> {
    count: usize,
    seed: u64,
    width: u32,
    height: u32,
    noise: bool,
    randomise: Vec<&'static str>,
    classes: &'a [&'a str],
}

/// Renders the frames of a dataset that are not on disk yet, in parallel, calling `on_frame`
/// after each frame (written or kept). Writes `dataset.json` at the root.
pub fn generate_dataset(
    root: &Path,
    params: &DatasetParams,
    on_frame: &(dyn Fn() + Sync),
) -> Result<DatasetSummary, CameraError> {
    std::fs::create_dir_all(root).map_err(|source| CameraError::Io {
        path: root.to_path_buf(),
        source,
    })?;
    let results: Vec<Result<bool, CameraError>> = (0..params.count)
        .into_par_iter()
        .map(|index| {
            let dir = frame_dir(root, index);
            if is_complete(&dir) {
                on_frame();
                return Ok(false);
            }
            let (frame, truth) = render_frame(params, index);
            let mut files: Vec<(&str, Vec<u8>)> = frame::encode_frame(&frame)?;
            files.push((TRUTH_FILE, truth.to_json().into_bytes()));
            frame::write_files_atomically(&dir, &files)?;
            on_frame();
            Ok(true)
        })
        .collect();
    let mut summary = DatasetSummary {
        written: 0,
        kept: 0,
    };
    for r in results {
        if r? {
            summary.written += 1;
        } else {
            summary.kept += 1;
        }
    }
    let camera = crate::scenario::default_camera(params.scenes.half);
    let json = DatasetJson {
        count: params.count,
        seed: params.seed,
        width: camera.width,
        height: camera.height,
        noise: params.scenes.noise,
        randomise: params.scenes.randomise.names(),
        classes: &labels::CLASS_NAMES,
    };
    let text = serde_json::to_string_pretty(&json).unwrap_or_default() + "\n";
    let path = root.join(DATASET_FILE);
    let temp = root.join(format!(".{DATASET_FILE}.tmp-{}", std::process::id()));
    std::fs::write(&temp, text)
        .and_then(|()| std::fs::rename(&temp, &path))
        .map_err(|source| CameraError::Io { path, source })?;
    Ok(summary)
}
