//! Inference: a loaded network that turns an RGB frame of any size into a class id per pixel.

use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;

use crate::SegError;
use crate::fast::FastNet;
use crate::image::{Rgb, resize_depth_area, resize_rgb_area};
use crate::model::{DeepLabV3Plus, ModelConfig};
use crate::refine::{FrameView, Refiner};
use crate::upsample::{
    CellScores, Guide, Upsampling, bilinear_argmax, joint_bilateral, joint_bilateral_argmax,
};
use crate::weights::{self, WeightFile};

/// The shipped weights (BatchNorm folded, `f16`), compiled into the library.
pub const EMBEDDED_WEIGHTS: &[u8] = include_bytes!("../weights/deeplab_r18.safetensors");
/// The shipped boundary refiner, trained for [`EMBEDDED_WEIGHTS`] (`f16`).
pub const EMBEDDED_REFINER: &[u8] = include_bytes!("../weights/refine.safetensors");

/// Which forward pass computes the network's scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// [`crate::fast::FastNet`]: the inference engine (the default for loaded weights).
    Fast,
    /// [`DeepLabV3Plus::cell_logits`] in candle: the training code's forward pass, the
    /// reference the engine is tested against (and what a network in training uses).
    Reference,
}

/// Wall time of each stage of one [`Segmenter::predict_rgbd`] ([`Segmenter::profile`]).
#[derive(Debug, Clone, Default)]
pub struct PredictProfile {
    /// `(stage, shape or note, time)` in execution order; the network's own stages (fast
    /// engine only) are prefixed `net:`.
    pub stages: Vec<(String, String, std::time::Duration)>,
}

impl PredictProfile {
    fn mark(&mut self, t: &mut std::time::Instant, stage: &str, note: String) {
        let now = std::time::Instant::now();
        self.stages.push((stage.to_string(), note, now - *t));
        *t = now;
    }
}

/// A DeepLab v3+ network ready for inference on the CPU.
#[derive(Debug, Clone)]
pub struct Segmenter {
    model: DeepLabV3Plus,
    /// The same network for the inference engine (none for a network in training).
    fast: Option<FastNet>,
    engine: Engine,
    upsampling: Upsampling,
    /// Fingerprint of the weight file the network came from (none for a network in training).
    network: Option<String>,
    refiner: Option<Refiner>,
}

impl Segmenter {
    /// Loads a network (shipped weights or a training checkpoint) from a safetensors file,
    /// without a refiner ([`Segmenter::with_refiner`] adds one trained for it).
    pub fn load(path: &Path) -> Result<Self, SegError> {
        Self::from_bytes(&crate::image::read(path)?, &path.display().to_string())
    }

    /// Loads a network from safetensors bytes, without a refiner; `what` names them in
    /// errors.
    pub fn from_bytes(bytes: &[u8], what: &str) -> Result<Self, SegError> {
        let mut seg = Self::from_weight_file(weights::parse(bytes, what)?, what)?;
        seg.network = Some(crate::refine::fingerprint(bytes));
        Ok(seg)
    }

    /// The network shipped in `crates/seg/weights/deeplab_r18.safetensors` with its boundary
    /// refiner (`refine.safetensors`).
    pub fn embedded() -> Result<Self, SegError> {
        let seg = Self::embedded_network()?;
        let refiner = Refiner::from_bytes(EMBEDDED_REFINER, "embedded refine.safetensors")?;
        seg.with_refiner(Some(refiner))
    }

    /// The shipped network alone (what the shipped refiner was trained on).
    pub fn embedded_network() -> Result<Self, SegError> {
        Self::from_bytes(EMBEDDED_WEIGHTS, "embedded deeplab_r18.safetensors")
    }

    fn from_weight_file(file: WeightFile, what: &str) -> Result<Self, SegError> {
        let config = file.config.clone();
        let fast = FastNet::new(&config, &file.tensors, what)?;
        let vb = VarBuilder::from_tensors(file.tensors, DType::F32, &Device::Cpu);
        let model = DeepLabV3Plus::new(&config, vb).map_err(|e| SegError::BadWeights {
            what: what.to_string(),
            reason: e.to_string(),
        })?;
        let mut seg = Self::from_model(model);
        seg.fast = Some(fast);
        seg.engine = Engine::Fast;
        Ok(seg)
    }

    /// The same network computed by `engine`. [`Engine::Fast`] needs weights loaded from a
    /// file ([`Segmenter::load`], [`Segmenter::from_bytes`]); a network in training has only
    /// the reference.
    pub fn with_engine(mut self, engine: Engine) -> Result<Self, SegError> {
        if engine == Engine::Fast && self.fast.is_none() {
            return Err(SegError::BadInput(
                "the inference engine needs weights loaded from a file".into(),
            ));
        }
        self.engine = engine;
        Ok(self)
    }

    /// Which forward pass computes the scores.
    pub fn engine(&self) -> Engine {
        self.engine
    }

    /// The inference engine's network, if the weights came from a file.
    pub fn fast_net(&self) -> Option<&FastNet> {
        self.fast.as_ref()
    }

    /// Wraps an already built network (e.g. the one being trained), without a refiner.
    pub fn from_model(model: DeepLabV3Plus) -> Self {
        Self {
            model,
            fast: None,
            engine: Engine::Reference,
            upsampling: Upsampling::default(),
            network: None,
            refiner: None,
        }
    }

    /// The same network with `refiner` re-labelling the upsampled boundaries (`None`: none).
    /// A refiner only fits the network it was trained for: one trained for another weight
    /// file, or for another number of classes, is refused.
    pub fn with_refiner(mut self, refiner: Option<Refiner>) -> Result<Self, SegError> {
        if let Some(r) = &refiner {
            if self.network.as_deref() != Some(r.network()) {
                return Err(SegError::BadWeights {
                    what: "refiner".into(),
                    reason: format!(
                        "it was trained for the network {}, this network is {}",
                        r.network(),
                        self.network.as_deref().unwrap_or("one in training")
                    ),
                });
            }
            if r.config().classes != self.config().classes {
                return Err(SegError::BadWeights {
                    what: "refiner".into(),
                    reason: format!(
                        "it has {} classes, the network {}",
                        r.config().classes,
                        self.config().classes
                    ),
                });
            }
        }
        self.refiner = refiner;
        Ok(self)
    }

    /// The boundary refiner, if any.
    pub fn refiner(&self) -> Option<&Refiner> {
        self.refiner.as_ref()
    }

    /// The fingerprint of the weight file the network was loaded from
    /// ([`crate::refine::fingerprint`]).
    pub fn network_fingerprint(&self) -> Option<&str> {
        self.network.as_deref()
    }

    /// The same network with another way from cell scores to full-resolution labels.
    pub fn with_upsampling(mut self, upsampling: Upsampling) -> Self {
        self.upsampling = upsampling;
        self
    }

    /// How cell scores become full-resolution labels.
    pub fn upsampling(&self) -> Upsampling {
        self.upsampling
    }

    /// The network's configuration (classes, internal resolution, width).
    pub fn config(&self) -> &ModelConfig {
        self.model.config()
    }

    /// The class id of every pixel of an interleaved 8-bit RGB image (`3 * width * height`
    /// bytes), at full resolution, row-major. The image is area-resized to the internal
    /// resolution, and the network's cell scores (output stride 2 or 4) are brought straight to `width × height` by the
    /// segmenter's [`Upsampling`] (by default guided by the full-resolution colours).
    ///
    /// A depth network ([`ModelConfig::depth`]) needs [`Segmenter::predict_rgbd`].
    pub fn predict(&self, width: usize, height: usize, rgb: &[u8]) -> Result<Vec<u8>, SegError> {
        self.predict_rgbd(width, height, rgb, None)
    }

    /// Whether the network reads depth besides colour.
    pub fn needs_depth(&self) -> bool {
        self.config().depth
    }

    /// As [`Segmenter::predict`], with the depth registered to the colour image (`width ×
    /// height` metres, row-major, `≤ 0` or non-finite = no reading): the input of a depth
    /// network, and for any network part of the guide of the joint bilateral upsampling.
    pub fn predict_rgbd(
        &self,
        width: usize,
        height: usize,
        rgb: &[u8],
        depth: Option<&[f32]>,
    ) -> Result<Vec<u8>, SegError> {
        self.predict_inner(width, height, rgb, depth, None)
    }

    /// [`Segmenter::predict_rgbd`] with the wall time of each stage: resizing and
    /// normalising, the network (layer by layer with [`Engine::Fast`]), the upsampling, the
    /// refiner.
    pub fn profile(
        &self,
        width: usize,
        height: usize,
        rgb: &[u8],
        depth: Option<&[f32]>,
    ) -> Result<(Vec<u8>, PredictProfile), SegError> {
        let mut p = PredictProfile::default();
        let labels = self.predict_inner(width, height, rgb, depth, Some(&mut p))?;
        Ok((labels, p))
    }

    fn predict_inner(
        &self,
        width: usize,
        height: usize,
        rgb: &[u8],
        depth: Option<&[f32]>,
        mut prof: Option<&mut PredictProfile>,
    ) -> Result<Vec<u8>, SegError> {
        if width == 0 || height == 0 || rgb.len() != 3 * width * height {
            return Err(SegError::BadInput(format!(
                "an RGB image of {width}×{height} needs {} bytes, got {}",
                3 * width * height,
                rgb.len()
            )));
        }
        if let Some(d) = depth
            && d.len() != width * height
        {
            return Err(SegError::BadInput(format!(
                "a depth image of {width}×{height} needs {} values, got {}",
                width * height,
                d.len()
            )));
        }
        if self.needs_depth() && depth.is_none() {
            return Err(SegError::BadInput(
                "this segmentation network reads depth as well as colour; none was given".into(),
            ));
        }
        let mut t = std::time::Instant::now();
        let src = Rgb {
            width,
            height,
            data: rgb.to_vec(),
        };
        if let (Some(refiner), Some(depth), Upsampling::JointBilateral { .. }) =
            (&self.refiner, depth, self.upsampling)
        {
            let (mut labels, probs) =
                self.upsampled_probs_inner(&src, depth, prof.as_deref_mut(), &mut t)?;
            let view = FrameView {
                width,
                height,
                rgb: &src.data,
                depth,
                probs: &probs,
            };
            let n = refiner.refine(&view, &mut labels)?;
            if let Some(p) = prof {
                p.mark(&mut t, "refiner", format!("{n} pixels"));
            }
            return Ok(labels);
        }
        let (data, w, h, classes) = self.cell_scores(
            &src,
            depth.filter(|_| self.needs_depth()),
            prof.as_deref_mut(),
            &mut t,
        )?;
        let cells = CellScores {
            width: w,
            height: h,
            classes,
            data: &data,
        };
        let labels = match self.upsampling {
            Upsampling::Bilinear => bilinear_argmax(&cells, width, height),
            Upsampling::JointBilateral {
                sigma_cells,
                sigma_colour,
                sigma_depth,
            } => {
                let image_cells = resize_rgb_area(&src, w, h);
                let depth_cells = depth.map(|d| resize_depth_area(d, width, height, w, h));
                let guide = Guide {
                    image: &src,
                    image_cells: &image_cells,
                    depth: depth.zip(depth_cells.as_deref()),
                };
                joint_bilateral_argmax(&cells, &guide, sigma_cells, sigma_colour, sigma_depth)
            }
        };
        if let Some(p) = prof {
            p.mark(&mut t, "upsampling", format!("{width}×{height}"));
        }
        Ok(labels)
    }

    /// The guided upsampling's labels and per-pixel class probabilities (`classes` per pixel,
    /// 255 = 1; all zero where the upsampling found one class all around, i.e. one-hot of
    /// the label) of a frame with registered depth (metres, `src`'s size), before any
    /// refinement: what a [`Refiner`] reads, and learns from.
    pub fn upsampled_probs(
        &self,
        src: &Rgb,
        depth: &[f32],
    ) -> Result<(Vec<u8>, Vec<u8>), SegError> {
        self.upsampled_probs_inner(src, depth, None, &mut std::time::Instant::now())
    }

    fn upsampled_probs_inner(
        &self,
        src: &Rgb,
        depth: &[f32],
        mut prof: Option<&mut PredictProfile>,
        t: &mut std::time::Instant,
    ) -> Result<(Vec<u8>, Vec<u8>), SegError> {
        let (width, height) = (src.width, src.height);
        if depth.len() != width * height || src.data.len() != 3 * width * height {
            return Err(SegError::BadInput(format!(
                "a {width}×{height} frame needs {} RGB bytes and {} depths, got {} and {}",
                3 * width * height,
                width * height,
                src.data.len(),
                depth.len()
            )));
        }
        let Upsampling::JointBilateral {
            sigma_cells,
            sigma_colour,
            sigma_depth,
        } = self.upsampling
        else {
            return Err(SegError::BadInput(
                "upsampled probabilities need the guided upsampling".into(),
            ));
        };
        let (data, w, h, classes) = self.cell_scores(
            src,
            Some(depth).filter(|_| self.needs_depth()),
            prof.as_deref_mut(),
            t,
        )?;
        let cells = CellScores {
            width: w,
            height: h,
            classes,
            data: &data,
        };
        let image_cells = resize_rgb_area(src, w, h);
        let depth_cells = resize_depth_area(depth, width, height, w, h);
        if let Some(p) = prof.as_deref_mut() {
            p.mark(t, "guide: colour and depth to cells", format!("{w}×{h}"));
        }
        let guide = Guide {
            image: src,
            image_cells: &image_cells,
            depth: Some((depth, &depth_cells)),
        };
        let mut probs = vec![0u8; width * height * classes];
        let labels = joint_bilateral(
            &cells,
            &guide,
            sigma_cells,
            sigma_colour,
            sigma_depth,
            Some(&mut probs),
        );
        if let Some(p) = prof {
            p.mark(t, "joint bilateral upsampling", format!("{width}×{height}"));
        }
        Ok((labels, probs))
    }

    /// The cell logits channel-last (one cell's class scores contiguous), with the grid's
    /// width, height and the classes.
    fn cell_scores(
        &self,
        src: &Rgb,
        depth: Option<&[f32]>,
        mut prof: Option<&mut PredictProfile>,
        t: &mut std::time::Instant,
    ) -> Result<(Vec<f32>, usize, usize, usize), SegError> {
        let cfg = self.config();
        let (iw, ih) = (cfg.input_width, cfg.input_height);
        let small = if (src.width, src.height) == (iw, ih) {
            src.clone()
        } else {
            resize_rgb_area(src, iw, ih)
        };
        let small_depth = depth.map(|d| resize_depth_area(d, src.width, src.height, iw, ih));
        if let Some(p) = prof.as_deref_mut() {
            p.mark(t, "resize to the network's input", format!("{iw}×{ih}"));
        }
        if let (Engine::Fast, Some(fast)) = (self.engine, &self.fast) {
            let xs = normalised_input(&small, small_depth.as_deref());
            if let Some(p) = prof.as_deref_mut() {
                p.mark(
                    t,
                    "normalise",
                    format!("{}×{ih}×{iw}", cfg.input_channels()),
                );
                let ((logits, h, w), net) = fast.cell_logits_profiled(&xs, ih, iw)?;
                for (stage, shape, d) in net.stages {
                    p.stages.push((format!("net: {stage}"), shape, d));
                }
                *t = std::time::Instant::now();
                let data = channel_last(&logits, cfg.classes, h * w);
                p.mark(t, "scores channel-last", format!("{w}×{h}"));
                return Ok((data, w, h, cfg.classes));
            }
            let (logits, h, w) = fast.cell_logits(&xs, ih, iw)?;
            return Ok((channel_last(&logits, cfg.classes, h * w), w, h, cfg.classes));
        }
        let xs = Tensor::from_vec(small.data, (1, ih, iw, 3), &Device::Cpu)?;
        let xs = match &small_depth {
            None => DeepLabV3Plus::normalise(&xs)?,
            Some(d) => DeepLabV3Plus::normalise_rgbd(&xs, d)?,
        };
        let logits = self.model.cell_logits(&xs, false)?.squeeze(0)?;
        let (classes, h, w) = logits.dims3()?;
        let data: Vec<f32> = logits.permute((1, 2, 0))?.flatten_all()?.to_vec1()?;
        if let Some(p) = prof {
            p.mark(
                t,
                "network (candle reference)",
                format!("{classes}×{h}×{w}"),
            );
        }
        Ok((data, w, h, classes))
    }
}

/// `classes × n` planes → `n × classes`.
fn channel_last(planes: &[f32], classes: usize, n: usize) -> Vec<f32> {
    let mut out = vec![0f32; classes * n];
    for (c, plane) in planes.chunks_exact(n).enumerate() {
        for (i, &v) in plane.iter().enumerate() {
            out[i * classes + c] = v;
        }
    }
    out
}

/// The network's input (`C × H × W`) from the resized colour image and depth, normalised as
/// [`DeepLabV3Plus::normalise_rgbd`] does.
fn normalised_input(small: &Rgb, depth: Option<&[f32]>) -> Vec<f32> {
    let n = small.width * small.height;
    let mut out = vec![0f32; (3 + usize::from(depth.is_some())) * n];
    let (rgb, rest) = out.split_at_mut(3 * n);
    for (c, plane) in rgb.chunks_exact_mut(n).enumerate() {
        let (mean, std) = (crate::model::RGB_MEAN[c], crate::model::RGB_STD[c]);
        for (v, px) in plane.iter_mut().zip(small.data.chunks_exact(3)) {
            *v = (f32::from(px[c]) / 255.0 - mean) / std;
        }
    }
    if let Some(d) = depth {
        for (v, &d) in rest.iter_mut().zip(d) {
            *v = crate::model::normalise_depth(d);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped network on the simulated test frame: the engine's cell scores are the
    /// reference's within float tolerance, and the labels of the whole predict (upsampling,
    /// refiner) the same but for pixels where two classes tie to rounding.
    #[test]
    fn engine_and_reference_agree_on_the_shipped_weights() {
        let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/frame"));
        let (img, depth) = crate::image::read_labelled_rgbd(dir).unwrap();
        let fast = Segmenter::embedded().unwrap();
        assert_eq!(fast.engine(), Engine::Fast);
        let reference = fast.clone().with_engine(Engine::Reference).unwrap();
        let mut t = std::time::Instant::now();
        let (a, w, h, k) = fast
            .cell_scores(&img.rgb, Some(&depth), None, &mut t)
            .unwrap();
        let (b, w2, h2, k2) = reference
            .cell_scores(&img.rgb, Some(&depth), None, &mut t)
            .unwrap();
        assert_eq!((w, h, k), (w2, h2, k2));
        let scale = b.iter().fold(0f32, |m, v| m.max(v.abs()));
        let worst = a
            .iter()
            .zip(&b)
            .fold(0f32, |m, (x, y)| m.max((x - y).abs()));
        assert!(
            worst <= 1e-4 * (1.0 + scale),
            "logits differ by {worst} (scale {scale})"
        );
        let (rgb, (width, height)) = (&img.rgb.data, (img.rgb.width, img.rgb.height));
        let la = fast.predict_rgbd(width, height, rgb, Some(&depth)).unwrap();
        let lb = reference
            .predict_rgbd(width, height, rgb, Some(&depth))
            .unwrap();
        let differ = la.iter().zip(&lb).filter(|(x, y)| x != y).count();
        assert!(
            differ * 10_000 <= la.len(),
            "{differ} of {} labels differ",
            la.len()
        );
    }

    #[test]
    fn a_network_in_training_has_only_the_reference() {
        let (_, vb) = crate::init::SeededVars::new(1).builder();
        let cfg = ModelConfig {
            input_width: 32,
            input_height: 32,
            ..ModelConfig::shipped()
        };
        let seg = Segmenter::from_model(DeepLabV3Plus::new(&cfg, vb).unwrap());
        assert_eq!(seg.engine(), Engine::Reference);
        assert!(matches!(
            seg.with_engine(Engine::Fast),
            Err(SegError::BadInput(_))
        ));
    }
}
