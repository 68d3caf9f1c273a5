//! The trained detector as files (`model/config.json`, `autoencoder.safetensors`,
//! `classifier.safetensors`) and the loader pipeline-run uses to classify live windows.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use super::FlError;
use super::nn::{Architecture, Autoencoder, Classifier, Params, init_autoencoder, init_classifier};

pub const MODEL_FORMAT: &str = "falltool-fl-model/1";

/// Per-channel min-max scaling fitted by sisfall-prep (the shared scikit-learn-style scaler).
pub use crate::scaling::MinMaxScaler;
use crate::scaling::StandardScaler;

/// `model/config.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelConfig {
    pub format: String,
    pub architecture: Architecture,
    /// How the weight tensors are laid out, for anyone loading them elsewhere.
    pub layout: String,
    /// `fl` or `cl`: how the autoencoder was trained.
    pub mode: String,
    pub seed: u64,
    pub classes: Vec<String>,
    /// Channel order of a window's rows.
    pub channels: Vec<String>,
    pub scaling: MinMaxScaler,
    /// sisfall-prep's preprocessing chain (`imu::Preprocessing`: accelerometer, rates,
    /// resampling, smoothing, window, step), copied from its manifest so that a live stream can
    /// be prepared the same way.
    pub preprocessing: serde_json::Value,
    /// sisfall-prep's scaler.json as written.
    pub scaler: serde_json::Value,
    /// Standardisation of the flattened latents before the classifier (fl-sim
    /// --standardize-latents), fitted on the classifier's training latents.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latent_standardization: Option<StandardScaler>,
}

pub const LAYOUT: &str = "time-major; lstm{l}.w_ih [4H, I], lstm{l}.w_hh [4H, H], lstm{l}.b [4H] \
with gate blocks i, f, o, g; dense.w [H, C]; classifier dense{l}.w [in, out]; classifier input \
= encoder output [T, latent] flattened row-major; logits [ADL, fall]";

pub fn channel_names() -> Vec<String> {
    crate::imu::CHANNEL_NAMES
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// Serialises parameters as safetensors bytes (candle writes only to a path, so through a
/// temporary file).
pub fn to_safetensors(params: &Params) -> Result<Vec<u8>, FlError> {
    let tensors: HashMap<String, Tensor> = params.to_tensors(&Device::Cpu)?.into_iter().collect();
    let tmp = tempfile::NamedTempFile::new().map_err(|e| FlError::Model(e.to_string()))?;
    candle_core::safetensors::save(&tensors, tmp.path())?;
    std::fs::read(tmp.path()).map_err(|e| FlError::Model(e.to_string()))
}

fn from_safetensors(template: &Params, bytes: &[u8], what: &str) -> Result<Params, FlError> {
    let map = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)
        .map_err(|e| FlError::Model(format!("{what}: {e}")))?;
    Params::from_named(template, |n| map.get(n).cloned())
        .map_err(|e| FlError::Model(format!("{what}: {e}")))
}

/// Autoencoder weights of `arch` from safetensors bytes, each tensor checked by name and shape
/// (`what` names the source in errors).
pub fn autoencoder_from_safetensors(
    arch: &Architecture,
    bytes: &[u8],
    what: &str,
) -> Result<Params, FlError> {
    from_safetensors(&autoencoder_template(arch), bytes, what)
}

/// The names and shapes `arch`'s autoencoder has (with throwaway values), to check weights
/// read from a file against.
fn autoencoder_template(arch: &Architecture) -> Params {
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    init_autoencoder(arch, &mut rng)
}

/// Autoencoder weights of `arch` from a folder of `.npy` files, one per tensor named as in the
/// safetensors files (`lstm0.w_ih.npy`, …): `np.save` output, little-endian f32, C order — what
/// a Flower ClientApp writes out of the arrays it is handed.
pub fn autoencoder_from_npy_dir(arch: &Architecture, dir: &Path) -> Result<Params, FlError> {
    let template = autoencoder_template(arch);
    let mut out = Params::empty();
    for (name, shape) in template.names.iter().zip(&template.shapes) {
        let path = dir.join(format!("{name}.npy"));
        let bad = |why: String| FlError::Model(format!("{}: {why}", path.display()));
        let bytes = std::fs::read(&path).map_err(|e| bad(format!("tensor {name}: {e}")))?;
        let values = npy_f32(name, &bytes, shape).map_err(bad)?;
        out.push(name.clone(), shape.clone(), values);
    }
    Ok(out)
}

/// Autoencoder weights of `arch` from named `np.save` arrays (a Flower message's), in any
/// order; every tensor of `arch` must be there with its shape, and nothing else.
pub fn autoencoder_from_npy_bytes(
    arch: &Architecture,
    arrays: &[(&str, &[u8])],
    source: &str,
) -> Result<Params, FlError> {
    let template = autoencoder_template(arch);
    let bad = |why: String| {
        FlError::Model(format!(
            "{source}: {why} (the architecture: {} LSTM units, {} latent units)",
            arch.encoder_units[0],
            arch.latent_units()
        ))
    };
    if let Some((extra, _)) = arrays
        .iter()
        .find(|(n, _)| !template.names.iter().any(|t| t == n))
    {
        return Err(bad(format!(
            "tensor {extra} is not one of the autoencoder's"
        )));
    }
    let mut out = Params::empty();
    for (name, shape) in template.names.iter().zip(&template.shapes) {
        let (_, bytes) = (arrays.iter().find(|(n, _)| n == name))
            .ok_or_else(|| bad(format!("tensor {name} is missing")))?;
        let values = npy_f32(name, bytes, shape).map_err(bad)?;
        out.push(name.clone(), shape.clone(), values);
    }
    Ok(out)
}

/// One tensor's `.npy` bytes, checked to be `shape`, C order and float32.
fn npy_f32(name: &str, bytes: &[u8], shape: &[usize]) -> Result<Vec<f32>, String> {
    let npy = npyz::NpyFile::new(bytes).map_err(|e| format!("tensor {name}: {e}"))?;
    let dims: Vec<usize> = npy.shape().iter().map(|&d| d as usize).collect();
    if dims != shape {
        return Err(format!(
            "tensor {name} has shape {dims:?}, expected {shape:?}"
        ));
    }
    if npy.order() != npyz::Order::C {
        return Err(format!("tensor {name} is in Fortran order, expected C"));
    }
    npy.into_vec::<f32>()
        .map_err(|e| format!("tensor {name} is not float32: {e}"))
}

/// Autoencoder weights of `arch` from `path`: a safetensors file, or a folder of `NAME.npy`
/// files ([`autoencoder_from_npy_dir`]).
pub fn autoencoder_from_path(arch: &Architecture, path: &Path) -> Result<Params, FlError> {
    if path.is_dir() {
        return autoencoder_from_npy_dir(arch, path);
    }
    let bytes = std::fs::read(path)
        .map_err(|e| FlError::Model(format!("cannot read {}: {e}", path.display())))?;
    autoencoder_from_safetensors(arch, &bytes, &path.display().to_string())
}

/// The files [`autoencoder_from_path`] read `weights` from (for a run's manifest).
pub fn autoencoder_files(path: &Path, weights: &Params) -> Vec<std::path::PathBuf> {
    if !path.is_dir() {
        return vec![path.to_path_buf()];
    }
    (weights.names.iter())
        .map(|name| path.join(format!("{name}.npy")))
        .collect()
}

/// Each tensor of `params` as `.npy` bytes ([`npy_f32_bytes`]), by file name.
pub fn to_npy(params: &Params) -> Vec<(String, Vec<u8>)> {
    let tensors = params.names.iter().zip(&params.shapes).zip(&params.values);
    (tensors.map(|((name, shape), values)| (format!("{name}.npy"), npy_f32_bytes(shape, values))))
        .collect()
}

/// A float32 tensor as `.npy` bytes (little-endian, C order): byte for byte what `np.save`
/// writes, so a reply built from them equals one a Python ClientApp builds.
pub fn npy_f32_bytes(shape: &[usize], values: &[f32]) -> Vec<u8> {
    let mut bytes = npy_header_f32(shape);
    bytes.reserve(values.len() * 4);
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    bytes
}

/// numpy's `.npy` header (format 1.0) for a C-order little-endian float32 array of `shape`:
/// its dict in key order, the shape as Python's tuple repr, numpy's growth padding for the
/// first axis (`GROWTH_AXIS_MAX_DIGITS` 21), then spaces and a newline to a 64-byte boundary.
fn npy_header_f32(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
    let tuple = match dims.as_slice() {
        [] => "()".to_string(),
        [one] => format!("({one},)"),
        many => format!("({})", many.join(", ")),
    };
    let mut dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {tuple}, }}");
    if let Some(first) = dims.first() {
        dict.push_str(&" ".repeat(21usize.saturating_sub(first.len())));
    }
    // magic (6) + version (2) + header length (2) + dict + padding + newline ≡ 0 (mod 64),
    // with 1 to 64 spaces (numpy pads a whole 64 when already aligned).
    let unpadded = 10 + dict.len() + 1;
    dict.push_str(&" ".repeat(64 - unpadded % 64));
    dict.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    bytes.extend_from_slice(dict.as_bytes());
    bytes
}

/// An earlier run's detector: its config and weights.
#[derive(Debug, Clone)]
pub struct SavedModel {
    pub config: ModelConfig,
    pub autoencoder: Params,
    pub classifier: Params,
}

impl ModelConfig {
    /// Parses a model folder's `config.json`, which must be of [`MODEL_FORMAT`].
    pub fn from_json(bytes: &[u8]) -> Result<Self, FlError> {
        let config: Self =
            serde_json::from_slice(bytes).map_err(|e| FlError::Model(e.to_string()))?;
        if config.format != MODEL_FORMAT {
            return Err(FlError::Model(format!(
                "format {:?}, expected {MODEL_FORMAT:?}",
                config.format
            )));
        }
        Ok(config)
    }
}

impl SavedModel {
    /// A model from its config and the bytes of its two safetensors files.
    pub fn from_parts(
        config: ModelConfig,
        autoencoder: &[u8],
        classifier: &[u8],
    ) -> Result<Self, FlError> {
        let arch = &config.architecture;
        arch.validate()
            .map_err(|why| FlError::Model(format!("config.json architecture: {why}")))?;
        config
            .scaling
            .check(arch.channels)
            .map_err(|why| FlError::Model(format!("config.json scaling: {why}")))?;
        if let Some(s) = &config.latent_standardization {
            s.check(arch.window * arch.latent_units()).map_err(|why| {
                FlError::Model(format!("config.json latent_standardization: {why}"))
            })?;
        }
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
        let autoencoder = from_safetensors(
            &init_autoencoder(arch, &mut rng),
            autoencoder,
            "autoencoder.safetensors",
        )?;
        let classifier = from_safetensors(
            &init_classifier(arch, &mut rng),
            classifier,
            "classifier.safetensors",
        )?;
        Ok(Self {
            config,
            autoencoder,
            classifier,
        })
    }

    /// Reads `dir/config.json` and its two weight files; `dir` is a model folder or an fl-sim
    /// output folder holding one (`dir/model`).
    /// The model folder at `path`: `path` itself or, for an fl-sim output folder, `path/model`;
    /// None when neither holds a config.json.
    pub fn folder(path: &Path) -> Option<std::path::PathBuf> {
        [path.join("model"), path.to_path_buf()]
            .into_iter()
            .find(|dir| dir.join("config.json").is_file())
    }

    pub fn load(dir: &Path) -> anyhow::Result<Self> {
        use anyhow::Context;
        let dir = Self::folder(dir).unwrap_or_else(|| dir.to_path_buf());
        let read = |name: &str| {
            let p = dir.join(name);
            std::fs::read(&p).with_context(|| format!("cannot read {}", p.display()))
        };
        let cfg_path = dir.join("config.json");
        let config = ModelConfig::from_json(&read("config.json")?)
            .with_context(|| format!("invalid model config {}", cfg_path.display()))?;
        Self::from_parts(
            config,
            &read("autoencoder.safetensors")?,
            &read("classifier.safetensors")?,
        )
        .with_context(|| format!("invalid model in {}", dir.display()))
    }
}

/// One window's classification.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Prediction {
    /// Softmax probability of a fall.
    pub fall_probability: f32,
    pub is_fall: bool,
}

/// The trained detector: frozen encoder + classifier.
pub struct FallDetector {
    pub config: ModelConfig,
    encoder: Autoencoder,
    classifier: Classifier,
}

impl FallDetector {
    pub fn from_parts(
        config: ModelConfig,
        autoencoder: &[u8],
        classifier: &[u8],
    ) -> Result<Self, FlError> {
        Self::from_saved(SavedModel::from_parts(config, autoencoder, classifier)?)
    }

    fn from_saved(saved: SavedModel) -> Result<Self, FlError> {
        let arch = &saved.config.architecture;
        Ok(Self {
            encoder: Autoencoder::new(arch, &saved.autoencoder, &Device::Cpu)?,
            classifier: Classifier::new(arch, &saved.classifier, &Device::Cpu)?,
            config: saved.config,
        })
    }

    /// Loads `dir/config.json`, `dir/autoencoder.safetensors`, `dir/classifier.safetensors`
    /// (the `model/` folder fl-sim writes).
    pub fn load(dir: &Path) -> anyhow::Result<Self> {
        Ok(Self::from_saved(SavedModel::load(dir)?)?)
    }

    /// Values per window (`window × channels`).
    pub fn window_len(&self) -> usize {
        self.config.architecture.window * self.config.architecture.channels
    }

    /// Classifies windows already prepared and min-max scaled like sisfall-prep's output
    /// (`n × window × channels` floats, time-major).
    pub fn classify_scaled(&self, windows: &[f32]) -> Result<Vec<Prediction>, FlError> {
        let (t, c) = (
            self.config.architecture.window,
            self.config.architecture.channels,
        );
        let w = self.window_len();
        if !windows.len().is_multiple_of(w) {
            return Err(FlError::WindowSize {
                expected: w,
                got: windows.len(),
            });
        }
        let n = windows.len() / w;
        let dev = Device::Cpu;
        let mut out = Vec::with_capacity(n);
        for start in (0..n).step_by(1024) {
            let end = (start + 1024).min(n);
            let x = Tensor::from_slice(&windows[start * w..end * w], (end - start, t, c), &dev)?
                .transpose(0, 1)?
                .contiguous()?;
            let mut z = self
                .encoder
                .encode(&x, None)?
                .transpose(0, 1)?
                .contiguous()?
                .flatten_from(1)?;
            if let Some(s) = &self.config.latent_standardization {
                let shape = z.shape().clone();
                let values = s.transform_f32(&z.flatten_all()?.to_vec1::<f32>()?);
                z = Tensor::from_vec(values, shape, &dev)?;
            }
            let probs = candle_nn::ops::softmax_last_dim(&self.classifier.forward(&z, None)?)?;
            for row in probs.to_vec2::<f32>()? {
                out.push(Prediction {
                    fall_probability: row[1],
                    is_fall: row[1] > row[0],
                });
            }
        }
        Ok(out)
    }

    /// Classifies windows of resampled, filtered but unscaled samples (g and °/s): applies
    /// the stored min-max scaling first. Resampling and filtering follow `config.preprocessing`.
    pub fn classify_raw(&self, windows: &[f32]) -> Result<Vec<Prediction>, FlError> {
        self.classify_scaled(&self.config.scaling.transform_f32(windows))
    }
}
