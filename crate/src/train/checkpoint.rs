//! What a run writes and continues from: the shipped weights file ([`Trainer::export`]), the
//! bit-for-bit checkpoint ([`Trainer::checkpoint`], [`Trainer::resume`]), and a finished model
//! file as the start of a predictor-only phase ([`Trainer::from_weights`]).

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::options::TrainOptions;
use super::options::IDM_GROUP;
use super::trainer::Trainer;
use crate::env::dataset::Dataset;
use crate::model::{weights, Config};
use crate::{Error, Result};

/// The `format` metadata value of checkpoints.
pub const CHECKPOINT_FORMAT: &str = "straightedge-checkpoint-v1";

impl<'a> Trainer<'a> {
    fn named_vars(&self) -> Result<HashMap<String, Tensor>> {
        let mut out = HashMap::new();
        for (_, m) in &self.maps {
            for (k, v) in m.data().lock().map_err(|_| Error::Candle("lock".into()))?.iter() {
                out.insert(k.clone(), v.as_tensor().clone());
            }
        }
        Ok(out)
    }

    /// The trained model as a shipped weights file (f16 or f32), with the run's summary in the
    /// metadata (`training`) so the manifest can be rebuilt from the files alone; a BatchNorm'd
    /// encoder's BatchNorms folded into its convolutions ([`weights::fold_batch_norm`]).
    /// The inverse-dynamics head is training-only and stays out of the file.
    pub fn export(&self, dtype: DType, summary: &serde_json::Value) -> Result<Vec<u8>> {
        let mut vars = self.named_vars()?;
        vars.retain(|k, _| !k.starts_with(&format!("{IDM_GROUP}.")));
        // A BatchNorm'd encoder ships folded: the same outputs outside training, today's cost.
        let mut cfg = self.model.cfg.clone();
        weights::fold_batch_norm(&mut vars, &mut cfg)?;
        weights::to_safetensors(&vars, &cfg, dtype, &[("training", summary.to_string())])
    }

    /// Everything needed to continue bit for bit: weights (f32), optimiser moments, the
    /// sampling RNG's position, counters and logs.
    pub fn checkpoint(&self) -> Result<Vec<u8>> {
        let mut tensors = self.named_vars()?;
        for ((g, _), opt) in self.maps.iter().zip(&self.opts) {
            tensors.extend(opt.state(&format!("adam.{g}")));
        }
        let meta = serde_json::json!({
            "config": self.model.cfg,
            "options": self.options,
            "epoch": self.epoch,
            "steps": self.steps,
            "opt_t": self.opts.iter().map(|o| o.t).collect::<Vec<_>>(),
            "rng_seed": self.rng.get_seed().to_vec(),
            "rng_stream": self.rng.get_stream(),
            "rng_word_pos": self.rng.get_word_pos().to_string(),
            "seconds": self.seconds(),
            "logs": self.logs,
        });
        let st: Vec<(String, Tensor)> = tensors.into_iter().collect();
        let m = HashMap::from([
            ("format".to_string(), CHECKPOINT_FORMAT.to_string()),
            ("state".to_string(), meta.to_string()),
        ]);
        safetensors::serialize(st.iter().map(|(n, t)| (n.as_str(), t)), Some(m))
            .map_err(|e| Error::InvalidFile(e.to_string()))
    }

    /// Continues a run from [`checkpoint`](Self::checkpoint) bytes on the same dataset.
    pub fn resume(bytes: &[u8], data: &'a Dataset) -> Result<Self> {
        let bad = |m: String| Error::InvalidFile(format!("checkpoint: {m}"));
        let (_, meta) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| bad(e.to_string()))?;
        let meta = meta.metadata().clone().ok_or_else(|| bad("no metadata".into()))?;
        if meta.get("format").map(String::as_str) != Some(CHECKPOINT_FORMAT) {
            return Err(bad(format!("format is not {CHECKPOINT_FORMAT}")));
        }
        let state: serde_json::Value = serde_json::from_str(meta.get("state").ok_or_else(|| bad("no state".into()))?)
            .map_err(|e| bad(e.to_string()))?;
        let field = |k: &str| state.get(k).cloned().ok_or_else(|| bad(format!("state has no {k}")));
        let from = |k: &str| -> Result<serde_json::Value> { field(k) };
        let cfg: Config = serde_json::from_value(from("config")?).map_err(|e| bad(e.to_string()))?;
        let options: TrainOptions = serde_json::from_value(from("options")?).map_err(|e| bad(e.to_string()))?;
        let mut t = Trainer::new(cfg.clone(), data, options)?;
        if t.model.cfg != cfg {
            return Err(bad(
                "the dataset's action statistics differ from the checkpoint's: not the same dataset".into()
            ));
        }
        let tensors: HashMap<String, Tensor> = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)?;
        if !tensors.keys().any(|k| k.starts_with(&format!("{IDM_GROUP}."))) {
            // A predictor-only phase's checkpoint (its run began from a weights file).
            t.drop_idm();
        }
        t.set_vars(&tensors, bad)?;
        let opt_t: Vec<usize> = serde_json::from_value(from("opt_t")?).map_err(|e| bad(e.to_string()))?;
        for (i, (g, _)) in t.maps.iter().enumerate() {
            t.opts[i].load_state(
                &tensors,
                &format!("adam.{g}"),
                *opt_t.get(i).ok_or_else(|| bad("opt_t too short".into()))?,
            )?;
        }
        let seed: Vec<u8> = serde_json::from_value(from("rng_seed")?).map_err(|e| bad(e.to_string()))?;
        let seed: [u8; 32] = seed.try_into().map_err(|_| bad("rng seed is not 32 bytes".into()))?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(from("rng_stream")?.as_u64().ok_or_else(|| bad("rng_stream".into()))?);
        let pos: u128 =
            from("rng_word_pos")?.as_str().and_then(|s| s.parse().ok()).ok_or_else(|| bad("rng_word_pos".into()))?;
        rng.set_word_pos(pos);
        t.rng = rng;
        t.epoch = from("epoch")?.as_u64().ok_or_else(|| bad("epoch".into()))? as usize;
        t.steps = from("steps")?.as_u64().ok_or_else(|| bad("steps".into()))? as usize;
        t.elapsed_before = from("seconds")?.as_f64().unwrap_or(0.0);
        t.logs = serde_json::from_value(from("logs")?).map_err(|e| bad(e.to_string()))?;
        Ok(t)
    }

    /// Continues from a finished model file (its joint phase done) into a predictor-only phase
    /// of `predictor_epochs` epochs: the run's options are the file's own (`training.options`)
    /// with the predictor phase's settings replaced. Unlike a run that trains both phases, the
    /// optimiser starts with zero moments and the weights as stored (f16).
    pub fn from_weights(
        bytes: &[u8],
        data: &'a Dataset,
        predictor_epochs: usize,
        predictor_batch: usize,
        predictor_windows: usize,
        rollout: f32,
    ) -> Result<Self> {
        let bad = |m: String| Error::InvalidFile(format!("weights: {m}"));
        let model = weights::load(bytes, Some(data.env))?;
        let summary: serde_json::Value = weights::metadata_entry(bytes, "training")?
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| bad("no training summary (`training` metadata)".into()))?;
        let mut options: TrainOptions = serde_json::from_value(
            summary.get("options").cloned().ok_or_else(|| bad("the training summary has no options".into()))?,
        )
        .map_err(|e| bad(e.to_string()))?;
        if options.predictor_epochs > 0 {
            return Err(bad("this model already had a predictor-only phase".into()));
        }
        options.predictor_epochs = predictor_epochs;
        options.predictor_batch = predictor_batch;
        options.predictor_windows = predictor_windows;
        options.rollout = rollout;
        options.rollout_warmup = 0.0;
        let mut t = Trainer::new(model.cfg.clone(), data, options)?;
        if t.model.cfg != model.cfg {
            return Err(bad("the dataset's action statistics differ from the model's: not its training data".into()));
        }
        t.drop_idm();
        t.set_vars(&candle_core::safetensors::load_buffer(bytes, &Device::Cpu)?, bad)?;
        t.epoch = t.options.epochs;
        t.steps = t.total_steps();
        t.elapsed_before = summary.get("train_seconds").and_then(serde_json::Value::as_f64).unwrap_or(0.0);
        Ok(t)
    }

    /// Drops the inverse-dynamics head and its optimiser: the predictor-only phase has no use for
    /// it (the encoder is frozen), and the weight files it starts from do not hold it.
    fn drop_idm(&mut self) {
        self.idm = None;
        self.maps.retain(|(g, _)| g != IDM_GROUP);
        self.opts.truncate(self.maps.len()); // its group is the last one
    }

    /// Sets every variable from the tensor of its name (as f32); `bad` words a missing one.
    fn set_vars(&self, tensors: &HashMap<String, Tensor>, bad: impl Fn(String) -> Error) -> Result<()> {
        for (_, m) in &self.maps {
            for (k, v) in m.data().lock().map_err(|_| Error::Candle("lock".into()))?.iter() {
                v.set(&tensors.get(k).ok_or_else(|| bad(format!("no tensor {k}")))?.to_dtype(DType::F32)?)?;
            }
        }
        Ok(())
    }

    /// Every trainable tensor by name (as in checkpoints: weight files leave out the
    /// inverse-dynamics head).
    pub fn vars(&self) -> Result<HashMap<String, Tensor>> {
        self.named_vars()
    }
}
