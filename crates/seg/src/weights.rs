//! Weight files: safetensors with the [`ModelConfig`] as JSON in the header metadata.
//!
//! Two kinds share the format. A **checkpoint** holds the unfolded training state in `f32`
//! (convolutions, BatchNorm parameters and running statistics) plus the optimiser's momentum
//! buffers under `momentum.<key>` and the training progress in the metadata, so training can
//! resume exactly. **Shipped weights** hold BatchNorm folded into the convolutions, stored as
//! `f16` (half the size; inference computes in `f32`).

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor};

use crate::SegError;
use crate::model::ModelConfig;

/// Metadata key of the training progress JSON in a checkpoint.
pub const PROGRESS_KEY: &str = "evade_seg_progress";

/// Tensors and metadata read from a weight file.
#[derive(Debug)]
pub struct WeightFile {
    /// The network shape.
    pub config: ModelConfig,
    /// Every tensor, converted to `f32`, on the CPU.
    pub tensors: HashMap<String, Tensor>,
    /// All header metadata (including the config JSON).
    pub metadata: HashMap<String, String>,
}

/// The header metadata of safetensors bytes (`what` names them in errors). Never panics on
/// bad bytes.
pub fn metadata(bytes: &[u8], what: &str) -> Result<HashMap<String, String>, SegError> {
    let (_, header) =
        safetensors::SafeTensors::read_metadata(bytes).map_err(|e| SegError::BadWeights {
            what: what.to_string(),
            reason: format!("{e:?}"),
        })?;
    Ok(header.metadata().clone().unwrap_or_default())
}

/// Parses safetensors bytes (`what` names them in errors). Never panics on bad bytes.
pub fn parse(bytes: &[u8], what: &str) -> Result<WeightFile, SegError> {
    let bad = |reason: String| SegError::BadWeights {
        what: what.to_string(),
        reason,
    };
    let metadata = metadata(bytes, what)?;
    let config_json = metadata
        .get(ModelConfig::METADATA_KEY)
        .ok_or_else(|| bad(format!("no `{}` metadata", ModelConfig::METADATA_KEY)))?;
    let config: ModelConfig = serde_json::from_str(config_json)
        .map_err(|e| bad(format!("`{}` metadata: {e}", ModelConfig::METADATA_KEY)))?;
    if config.classes == 0
        || config.classes > 256
        || config.input_width < 16
        || config.input_height < 16
    {
        return Err(bad(format!("implausible model config {config:?}")));
    }
    let tensors = parse_tensors(bytes, what)?;
    Ok(WeightFile {
        config,
        tensors,
        metadata,
    })
}

/// Every tensor of safetensors bytes, converted to `f32`, on the CPU (`what` names them in
/// errors). Never panics on bad bytes.
pub fn parse_tensors(bytes: &[u8], what: &str) -> Result<HashMap<String, Tensor>, SegError> {
    let bad = |reason: String| SegError::BadWeights {
        what: what.to_string(),
        reason,
    };
    let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| bad(format!("{e:?}")))?;
    let mut tensors = HashMap::new();
    for (name, view) in st.tensors() {
        let shape: Vec<usize> = view.shape().to_vec();
        let data = view.data();
        let t = match view.dtype() {
            safetensors::Dtype::F32 => {
                let v: Vec<f32> = data
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect();
                Tensor::from_vec(v, shape, &Device::Cpu)
            }
            safetensors::Dtype::F16 => {
                let v: Vec<f32> = data
                    .chunks_exact(2)
                    .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
                    .collect();
                Tensor::from_vec(v, shape, &Device::Cpu)
            }
            other => {
                return Err(bad(format!(
                    "tensor `{name}` has unsupported dtype {other:?}"
                )));
            }
        }
        .map_err(|e| bad(format!("tensor `{name}`: {e}")))?;
        tensors.insert(name, t);
    }
    Ok(tensors)
}

/// Reads a weight file.
pub fn read(path: &Path) -> Result<WeightFile, SegError> {
    parse(&crate::image::read(path)?, &path.display().to_string())
}

/// Serialises `tensors` (stored as `dtype`, `F32` or `F16`) with `config` and `extra`
/// metadata into safetensors bytes.
pub fn serialize(
    tensors: &HashMap<String, Tensor>,
    config: &ModelConfig,
    extra: &HashMap<String, String>,
    dtype: DType,
) -> Result<Vec<u8>, SegError> {
    let mut metadata = extra.clone();
    metadata.insert(
        ModelConfig::METADATA_KEY.to_string(),
        serde_json::to_string(config).map_err(|e| SegError::Internal(e.to_string()))?,
    );
    serialize_tensors(tensors, &metadata, dtype)
}

/// Serialises `tensors` (stored as `dtype`, `F32` or `F16`) with `metadata` into safetensors
/// bytes, tensors sorted by name.
pub fn serialize_tensors(
    tensors: &HashMap<String, Tensor>,
    metadata: &HashMap<String, String>,
    dtype: DType,
) -> Result<Vec<u8>, SegError> {
    let mut names: Vec<&String> = tensors.keys().collect();
    names.sort();
    let mut buffers = Vec::with_capacity(names.len());
    for name in &names {
        let t = &tensors[*name];
        let flat: Vec<f32> = t.flatten_all()?.to_dtype(DType::F32)?.to_vec1()?;
        let (st_dtype, bytes) = match dtype {
            DType::F16 => (
                safetensors::Dtype::F16,
                flat.iter()
                    .flat_map(|v| half::f16::from_f32(*v).to_le_bytes())
                    .collect::<Vec<u8>>(),
            ),
            DType::F32 => (
                safetensors::Dtype::F32,
                flat.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ),
            other => {
                return Err(SegError::Internal(format!(
                    "weights can be stored as f32 or f16, not {other:?}"
                )));
            }
        };
        buffers.push((name.to_string(), st_dtype, t.dims().to_vec(), bytes));
    }
    let mut views = Vec::with_capacity(buffers.len());
    for (name, st_dtype, shape, bytes) in &buffers {
        let view = safetensors::tensor::TensorView::new(*st_dtype, shape.clone(), bytes)
            .map_err(|e| SegError::Internal(format!("{e:?}")))?;
        views.push((name.clone(), view));
    }
    safetensors::tensor::serialize(views, Some(metadata.clone()))
        .map_err(|e| SegError::Internal(format!("{e:?}")))
}

/// Serialises and writes a weight file atomically (temporary file, then rename).
pub fn write(
    path: &Path,
    tensors: &HashMap<String, Tensor>,
    config: &ModelConfig,
    extra: &HashMap<String, String>,
    dtype: DType,
) -> Result<(), SegError> {
    let bytes = serialize(tensors, config, extra, dtype)?;
    crate::image::write_atomically(path, &bytes)
}
