//! Self-describing weight files: safetensors with the model [`Config`] in the metadata
//! (`format = straightedge-model-v1`), stored in f16 or f32, and the manifest that ships with
//! them. Loading is from bytes (never paths) and refuses anything inconsistent with a message.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use candle_core::{DType, Device, Shape, Tensor};
use candle_nn::var_builder::SimpleBackend;
use candle_nn::{Init, VarBuilder};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{Config, WorldModel};
use crate::env::EnvKind;
use crate::{Error, Result};

/// The `format` metadata value of model files.
pub const FORMAT: &str = "straightedge-model-v1";

/// One shipped model, as listed in `weights/manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestEntry {
    /// File name inside `weights/`.
    pub file: String,
    /// Environment.
    pub env: EnvKind,
    /// `global` (or `spatial`).
    pub latent: String,
    /// `straight` (λ > 0) or `plain` (λ = 0).
    pub variant: String,
    /// Curvature weight λ.
    pub lambda: f32,
    /// The model config (equal to the one inside the file).
    pub config: Config,
    /// The dataset it was trained on.
    pub dataset: DatasetInfo,
    /// Wall-clock training time on the 2-core machine.
    pub train_seconds: f64,
    /// Epochs trained.
    pub epochs: usize,
    /// Final validation prediction loss.
    pub val_pred_loss: f32,
    /// Final validation mean cosine similarity of successive latent velocities.
    pub val_cosine: f32,
    /// Final validation latent standard deviation (collapse detector).
    pub latent_std: f32,
    /// Lowercase hex sha256 of the file.
    pub sha256: String,
    /// File size in bytes.
    pub bytes: usize,
}

/// Where a model's training data came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetInfo {
    /// `gen-data` seed.
    pub seed: u64,
    /// Episodes.
    pub episodes: usize,
    /// Steps per episode.
    pub steps: usize,
    /// Fraction of episodes drawn to cross Wall's door (`gen-data --cross-rate`); 0, and left out
    /// of the JSON, for plain random walks.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub cross_rate: f32,
}

fn is_zero(x: &f32) -> bool {
    *x == 0.0
}

/// The manifest file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// All shipped models.
    pub models: Vec<ManifestEntry>,
}

/// Lowercase hex sha256.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// Refuses bytes whose sha256 is not `expected`, naming the file.
pub fn verify_sha256(name: &str, bytes: &[u8], expected: &str) -> Result<()> {
    let got = sha256_hex(bytes);
    if got != expected.to_ascii_lowercase() {
        return Err(Error::InvalidFile(format!("{name}: sha256 {got} does not match the manifest's {expected}")));
    }
    Ok(())
}

/// Serialises named tensors and the config as a model file, in `dtype` (F16 or F32), with
/// extra metadata entries (e.g. the training summary).
pub fn to_safetensors(
    tensors: &HashMap<String, Tensor>,
    cfg: &Config,
    dtype: DType,
    extra: &[(&str, String)],
) -> Result<Vec<u8>> {
    let mut names: Vec<&String> = tensors.keys().collect();
    names.sort();
    let converted = names
        .iter()
        .map(|n| Ok(((*n).clone(), tensors[*n].to_dtype(dtype)?)))
        .collect::<Result<Vec<(String, Tensor)>>>()?;
    let mut meta = HashMap::from([
        ("format".to_string(), FORMAT.to_string()),
        ("config".to_string(), serde_json::to_string(cfg).map_err(|e| Error::InvalidArgument(e.to_string()))?),
    ]);
    meta.extend(extra.iter().map(|(k, v)| (k.to_string(), v.clone())));
    safetensors::serialize(converted.iter().map(|(n, t)| (n.as_str(), t)), Some(meta))
        .map_err(|e| Error::InvalidFile(e.to_string()))
}

/// Folds every BatchNorm of a BatchNorm'd encoder (`Config::batch_norm`) into the convolution
/// before it, in place: with s = γ / √(running var + ε), the kernel becomes W·s per output
/// channel and the bias (b − running mean)·s + β. The model then computes what the BatchNorm'd
/// one computes outside training (its running statistics), with the plain trunk's tensors and
/// cost, and the config says so (`batch_norm` false). A config without BatchNorm is left as it is.
pub fn fold_batch_norm(tensors: &mut HashMap<String, Tensor>, cfg: &mut Config) -> Result<()> {
    if !cfg.batch_norm {
        return Ok(());
    }
    let suffix = ".bn.running_mean";
    let mut convs: Vec<String> = tensors.keys().filter_map(|k| k.strip_suffix(suffix)).map(str::to_string).collect();
    convs.sort();
    if convs.is_empty() {
        return Err(Error::InvalidArgument("a BatchNorm'd config, but no BatchNorm tensors to fold".into()));
    }
    for conv in convs {
        let mut take = |leaf: &str| {
            tensors
                .remove(&format!("{conv}.{leaf}"))
                .ok_or_else(|| Error::InvalidArgument(format!("no tensor {conv}.{leaf}")))
        };
        let (gamma, beta, mean, var) =
            (take("bn.weight")?, take("bn.bias")?, take("bn.running_mean")?, take("bn.running_var")?);
        let (w, b) = (take("weight")?, take("bias")?);
        let scale = (gamma / (var + super::norm::BN_EPS)?.sqrt()?)?;
        let c = scale.dim(0)?;
        tensors.insert(format!("{conv}.weight"), w.broadcast_mul(&scale.reshape((c, 1, 1, 1))?)?);
        tensors.insert(format!("{conv}.bias"), ((b - mean)? * &scale)?.add(&beta)?);
    }
    cfg.batch_norm = false;
    Ok(())
}

/// A metadata entry of a model file (e.g. `training`), if present.
pub fn metadata_entry(bytes: &[u8], key: &str) -> Result<Option<String>> {
    let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| Error::InvalidFile(format!("weights: {e}")))?;
    Ok(meta.metadata().as_ref().and_then(|m| m.get(key).cloned()))
}

/// Reads the config from a model file's metadata, checking the format (and the env, if given).
pub fn read_config(bytes: &[u8], expect_env: Option<EnvKind>) -> Result<Config> {
    let bad = |m: String| Error::InvalidFile(format!("weights: {m}"));
    let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| bad(format!("not a safetensors file ({e})")))?;
    let meta = meta.metadata().as_ref().ok_or_else(|| bad("no metadata (not a Straightedge model file)".into()))?;
    if meta.get("format").map(String::as_str) != Some(FORMAT) {
        return Err(bad(format!("format is not {FORMAT}")));
    }
    let cfg: Config = serde_json::from_str(meta.get("config").ok_or_else(|| bad("metadata has no config".into()))?)
        .map_err(|e| bad(format!("config: {e}")))?;
    cfg.validate().map_err(|e| bad(e.to_string()))?;
    if let Some(env) = expect_env {
        if cfg.env != env {
            return Err(bad(format!("this model is for {}, not {env}", cfg.env)));
        }
    }
    Ok(cfg)
}

/// Loads a world model from the bytes of a model file: the config comes from the metadata,
/// every tensor must be present with the shape the config implies, and nothing extra may be
/// there.
pub fn load(bytes: &[u8], expect_env: Option<EnvKind>) -> Result<WorldModel> {
    let cfg = read_config(bytes, expect_env)?;
    let st = SafeTensors::deserialize(bytes).map_err(|e| Error::InvalidFile(format!("weights: {e}")))?;
    let mut tensors = HashMap::new();
    for (name, view) in st.tensors() {
        let dtype = match view.dtype() {
            safetensors::Dtype::F16 => DType::F16,
            safetensors::Dtype::F32 => DType::F32,
            other => return Err(Error::InvalidFile(format!("weights: tensor {name} has unsupported dtype {other:?}"))),
        };
        let t = Tensor::from_raw_buffer(view.data(), dtype, view.shape(), &Device::Cpu)?.to_dtype(DType::F32)?;
        tensors.insert(name, t);
    }
    let expected = expected_names(&cfg)?;
    if let Some(extra) = tensors.keys().find(|k| !expected.contains(k)) {
        return Err(Error::InvalidFile(format!("weights: unexpected tensor {extra} for this config")));
    }
    let vb = VarBuilder::from_tensors(tensors, DType::F32, &Device::Cpu);
    WorldModel::new(cfg, |g| vb.pp(g))
        .map_err(|e| Error::InvalidFile(format!("weights do not match their config: {e}")))
}

/// Loads a shipped model as the manifest lists it: the bytes must have the listed sha256 and
/// size, and the file's own config must equal the listed one (env included).
pub fn load_listed(bytes: &[u8], entry: &ManifestEntry) -> Result<WorldModel> {
    verify_sha256(&entry.file, bytes, &entry.sha256)?;
    if bytes.len() != entry.bytes {
        return Err(Error::InvalidFile(format!(
            "{}: {} bytes, the manifest says {}",
            entry.file,
            bytes.len(),
            entry.bytes
        )));
    }
    let model = load(bytes, Some(entry.env)).map_err(|e| Error::InvalidFile(format!("{}: {e}", entry.file)))?;
    if model.cfg != entry.config {
        return Err(Error::InvalidFile(format!("{}: the file's config differs from the manifest's", entry.file)));
    }
    Ok(model)
}

/// The tensor names a config's model has (built once on zeros): built from a `VarMap`, a model
/// would draw every weight's random initialisation first, for nothing (the load times:
/// docs/performance.md).
fn expected_names(cfg: &Config) -> Result<Vec<String>> {
    let names = Arc::new(Mutex::new(Vec::new()));
    let vb = VarBuilder::from_backend(Box::new(Names(names.clone())), DType::F32, Device::Cpu);
    WorldModel::new(cfg.clone(), |g| vb.pp(g))?;
    let names = names.lock().map_err(|_| Error::Candle("name list lock poisoned".into()))?.clone();
    Ok(names)
}

/// A weight source that hands out zeros and writes down the name of everything asked for.
struct Names(Arc<Mutex<Vec<String>>>);

impl SimpleBackend for Names {
    fn get(&self, shape: Shape, name: &str, _: Init, dtype: DType, dev: &Device) -> candle_core::Result<Tensor> {
        self.0.lock().map_err(|_| candle_core::Error::Msg("name list lock poisoned".into()))?.push(name.to_string());
        Tensor::zeros(shape, dtype, dev)
    }

    fn get_unchecked(&self, name: &str, _: DType, _: &Device) -> candle_core::Result<Tensor> {
        candle_core::bail!("the weight {name} was asked for without a shape")
    }

    fn contains_tensor(&self, _: &str) -> bool {
        true
    }
}
