//! Inference: a loaded network that turns an RGB frame of any size into a class id per pixel.

use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;

use crate::SegError;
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

/// A DeepLab v3+ network ready for inference on the CPU.
#[derive(Debug, Clone)]
pub struct Segmenter {
    model: DeepLabV3Plus,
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
        let vb = VarBuilder::from_tensors(file.tensors, DType::F32, &Device::Cpu);
        let model = DeepLabV3Plus::new(&config, vb).map_err(|e| SegError::BadWeights {
            what: what.to_string(),
            reason: e.to_string(),
        })?;
        Ok(Self::from_model(model))
    }

    /// Wraps an already built network (e.g. the one being trained), without a refiner.
    pub fn from_model(model: DeepLabV3Plus) -> Self {
        Self {
            model,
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
        let src = Rgb {
            width,
            height,
            data: rgb.to_vec(),
        };
        if let (Some(refiner), Some(depth), Upsampling::JointBilateral { .. }) =
            (&self.refiner, depth, self.upsampling)
        {
            let (mut labels, probs) = self.upsampled_probs(&src, depth)?;
            let view = FrameView {
                width,
                height,
                rgb: &src.data,
                depth,
                probs: &probs,
            };
            refiner.refine(&view, &mut labels)?;
            return Ok(labels);
        }
        let (data, w, h, classes) = self.cell_scores(&src, depth.filter(|_| self.needs_depth()))?;
        let cells = CellScores {
            width: w,
            height: h,
            classes,
            data: &data,
        };
        Ok(match self.upsampling {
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
        })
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
        let (data, w, h, classes) =
            self.cell_scores(src, Some(depth).filter(|_| self.needs_depth()))?;
        let cells = CellScores {
            width: w,
            height: h,
            classes,
            data: &data,
        };
        let image_cells = resize_rgb_area(src, w, h);
        let depth_cells = resize_depth_area(depth, width, height, w, h);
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
        Ok((labels, probs))
    }

    /// The cell logits channel-last (one cell's class scores contiguous), with the grid's
    /// width, height and the classes.
    fn cell_scores(
        &self,
        src: &Rgb,
        depth: Option<&[f32]>,
    ) -> Result<(Vec<f32>, usize, usize, usize), SegError> {
        let logits = self.cell_logits(src, depth)?;
        let (classes, h, w) = logits.dims3()?;
        let data: Vec<f32> = logits.permute((1, 2, 0))?.flatten_all()?.to_vec1()?;
        Ok((data, w, h, classes))
    }

    /// Cell logits (`classes × h × w` at the output stride) of an RGB image, computed at the
    /// internal size.
    fn cell_logits(&self, src: &Rgb, depth: Option<&[f32]>) -> Result<Tensor, SegError> {
        let cfg = self.config();
        let (iw, ih) = (cfg.input_width, cfg.input_height);
        let small = if (src.width, src.height) == (iw, ih) {
            src.clone()
        } else {
            resize_rgb_area(src, iw, ih)
        };
        let xs = Tensor::from_vec(small.data, (1, ih, iw, 3), &Device::Cpu)?;
        let xs = match depth {
            None => DeepLabV3Plus::normalise(&xs)?,
            Some(d) => {
                let d = resize_depth_area(d, src.width, src.height, iw, ih);
                DeepLabV3Plus::normalise_rgbd(&xs, &d)?
            }
        };
        let logits = self.model.cell_logits(&xs, false)?;
        Ok(logits.squeeze(0)?)
    }
}
