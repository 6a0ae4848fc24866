//! The JEPA world model (candle): image encoder, action encoder, causal-transformer predictor,
//! and a picture-only decoder; plus loading and saving self-describing weights.

mod config;
mod conv;
mod decoder;
mod encoder;
pub(crate) mod norm;
mod predictor;
mod relu;
pub mod weights;

pub use config::{Config, CurvKind, LatentKind};
pub use decoder::{Decoder, DECODED_SIZE};
pub use encoder::{AggHead, Encoder};
pub use norm::BatchStats;
pub use predictor::{causal_mask, Dropout, Predictor};

use candle_core::{Device, Module, Result as CResult, Tensor, D};
use candle_nn::{linear, Linear, VarBuilder};

use norm::{layer_norm, LayerNorm};

use crate::Result;

/// Frames per batch when encoding for inference ([`WorldModel::encode_rgb`]): small enough that a
/// batch's convolution patch matrices stay in cache between the gather and the product, and the
/// memory a call needs does not grow with the number of frames beyond their bytes and latents.
/// PushT's heatmap grid in wasm, with the row-by-row patch gather: 1.91–1.94 s at 16, 2.08–2.21 s at
/// 128, 1.99–2.04 s at 4; with the one-copy patch gather: 1.76–1.90 s at 8 (all but one reading under
/// 1.80) against 1.84–2.13 s at 16 and 1.86–1.89 s at 4 (fresh models, interleaved runs). It stays 16: gemm's tiling over a
/// batch's columns changes a latent's last bits with its place in the batch, and a Wall frame
/// resting against a wall then no longer encodes bit for bit like its neighbour, so at 8 the
/// held-out curvature (velocities of norm ≤ 1e-6 masked) counted 1,070 pairs, not 1,014, and
/// read 0.481, not 0.507 (`curvature --env wall --seed 1 --trajectories 200`).
pub const ENCODE_BATCH: usize = 16;

/// The parameter groups, each with its own learning rate in training and its own prefix in
/// weight files.
pub const GROUPS: [&str; 4] = ["encoder", "action_encoder", "predictor", "decoder"];

/// The proprio encoder's group (only in models with one; trained at the action encoder's rate).
pub const PROPRIO_GROUP: &str = "proprio_encoder";

/// Action chunk (frameskip × action_dim normalised values) → embedding, then LayerNorm.
pub struct ActionEncoder {
    pub(crate) fc: Linear,
    pub(crate) norm: LayerNorm,
}

impl ActionEncoder {
    /// Builds (or loads) the action encoder.
    pub fn new(cfg: &Config, vb: VarBuilder) -> CResult<Self> {
        Ok(ActionEncoder {
            fc: linear(cfg.chunk_dim(), cfg.action_emb, vb.pp("fc"))?,
            norm: layer_norm(cfg.action_emb, 1e-5, vb.pp("norm"))?,
        })
    }
}

impl Module for ActionEncoder {
    fn forward(&self, x: &Tensor) -> CResult<Tensor> {
        self.norm.forward(&self.fc.forward(x)?)
    }
}

/// Normalised proprio inputs (`proprio_dim` values) → embedding, then LayerNorm (the paper's
/// PushT proprio encoder).
pub struct ProprioEncoder {
    pub(crate) fc: Linear,
    pub(crate) norm: LayerNorm,
}

impl ProprioEncoder {
    /// Builds (or loads) the proprio encoder.
    pub fn new(cfg: &Config, vb: VarBuilder) -> CResult<Self> {
        Ok(ProprioEncoder {
            fc: linear(cfg.proprio_dim, cfg.proprio_emb, vb.pp("fc"))?,
            norm: layer_norm(cfg.proprio_emb, 1e-5, vb.pp("norm"))?,
        })
    }
}

impl Module for ProprioEncoder {
    fn forward(&self, x: &Tensor) -> CResult<Tensor> {
        self.norm.forward(&self.fc.forward(x)?)
    }
}

/// What the encoder is given of `n` states: frames `[n, 3, S, S]` in [0, 1], and for a model with
/// a proprio encoder the normalised proprio inputs `[n, proprio_dim]`.
#[derive(Clone, Debug)]
pub struct Observation {
    /// The frames.
    pub frames: Tensor,
    /// The normalised proprio inputs (None for a frames-only model).
    pub proprio: Option<Tensor>,
}

impl From<Tensor> for Observation {
    /// Frames alone (for a frames-only model).
    fn from(frames: Tensor) -> Self {
        Observation { frames, proprio: None }
    }
}

/// A world model: the four parts (five with a proprio encoder) and their config.
pub struct WorldModel {
    /// Hyperparameters (and the training data's action statistics).
    pub cfg: Config,
    /// Frame → latent.
    pub encoder: Encoder,
    /// Action chunk → embedding.
    pub action_encoder: ActionEncoder,
    /// Latent history + action embeddings → next latents.
    pub predictor: Predictor,
    /// Latent → frame (pictures only).
    pub decoder: Decoder,
    /// Agent state → the last `proprio_emb` entries of z (PushT).
    pub proprio_encoder: Option<ProprioEncoder>,
}

impl WorldModel {
    /// Builds the model, taking each group's `VarBuilder` from `vb_for(group)`.
    pub fn new(cfg: Config, vb_for: impl Fn(&str) -> VarBuilder<'static>) -> Result<Self> {
        cfg.validate()?;
        Ok(WorldModel {
            encoder: Encoder::new(&cfg, vb_for("encoder"))?,
            action_encoder: ActionEncoder::new(&cfg, vb_for("action_encoder"))?,
            predictor: Predictor::new(&cfg, vb_for("predictor"))?,
            decoder: Decoder::new(&cfg, vb_for("decoder"))?,
            proprio_encoder: if cfg.proprio_dim > 0 {
                Some(ProprioEncoder::new(&cfg, vb_for(PROPRIO_GROUP))?)
            } else {
                None
            },
            cfg,
        })
    }

    /// RGB frames (`n` × S × S × 3 bytes, row-major) → `[n, 3, S, S]` floats in [0, 1].
    pub fn frames_tensor(&self, rgb: &[u8], n: usize) -> Result<Tensor> {
        let s = self.cfg.image_size;
        if rgb.len() != n * s * s * 3 {
            return Err(crate::Error::InvalidArgument(format!(
                "expected {n} frames of {s}×{s}×3 = {} bytes, got {}",
                n * s * s * 3,
                rgb.len()
            )));
        }
        // v / 255 for every byte, looked up: the same floats without a division per value.
        let scaled: [f32; 256] = std::array::from_fn(|v| v as f32 / 255.0);
        let mut chw = vec![0f32; rgb.len()];
        for (src, dst) in rgb.chunks_exact(s * s * 3).zip(chw.chunks_exact_mut(s * s * 3)) {
            for (c, plane) in dst.chunks_exact_mut(s * s).enumerate() {
                for (d, px) in plane.iter_mut().zip(src.chunks_exact(3)) {
                    *d = scaled[usize::from(px[c])];
                }
            }
        }
        Ok(Tensor::from_vec(chw, (n, 3, s, s), &Device::Cpu)?)
    }

    /// Frames and raw proprio inputs (`n × proprio_dim` values, as [`EnvKind::proprio`] gives
    /// them; empty for a frames-only model) → what the encoder takes, the proprio normalised by
    /// the training data's statistics.
    ///
    /// [`EnvKind::proprio`]: crate::env::EnvKind::proprio
    pub fn observation(&self, rgb: &[u8], proprio: &[f32], n: usize) -> Result<Observation> {
        let frames = self.frames_tensor(rgb, n)?;
        let p = self.cfg.proprio_dim;
        if proprio.len() != n * p {
            return Err(crate::Error::InvalidArgument(if p == 0 {
                format!("this {} model sees frames only, but {} proprio values were given", self.cfg.env, proprio.len())
            } else {
                format!(
                    "expected {n} × {p} proprio values (the agent's {}), got {}",
                    self.cfg.env.proprio_names(),
                    proprio.len()
                )
            }));
        }
        if proprio.iter().any(|v| !v.is_finite()) {
            return Err(crate::Error::InvalidArgument("proprio values must be finite".into()));
        }
        if p == 0 {
            return Ok(frames.into());
        }
        let norm = standardize(proprio, &self.cfg.proprio_mean, &self.cfg.proprio_std);
        Ok(Observation { frames, proprio: Some(Tensor::from_vec(norm, (n, p), &Device::Cpu)?) })
    }

    /// The proprio inputs of simulator states of the model's env, concatenated (empty for a
    /// frames-only model).
    pub fn proprio_of<S: AsRef<[f32]>>(&self, states: &[S]) -> Vec<f32> {
        if self.cfg.proprio_dim == 0 {
            return Vec::new();
        }
        states.iter().flat_map(|s| self.cfg.env.proprio(s.as_ref())).collect()
    }

    /// Encodes an observation of `n` states to `[n, latent_dim]`: the visual latent, then (with a
    /// proprio encoder) the proprio embedding.
    pub fn encode(&self, obs: &Observation) -> Result<Tensor> {
        self.encode_with(obs, None, false)
    }

    /// [`encode`](Self::encode); with `stats`, a BatchNorm'd encoder normalises by the batch's
    /// own statistics and appends them there (training); with `frozen_trunk`, no gradient
    /// reaches the encoder's trunk ([`Encoder::forward_with`]).
    pub fn encode_with(
        &self,
        obs: &Observation,
        stats: Option<&mut Vec<BatchStats>>,
        frozen_trunk: bool,
    ) -> Result<Tensor> {
        let visual = self.encoder.forward_with(&obs.frames, stats, frozen_trunk)?;
        match (&self.proprio_encoder, &obs.proprio) {
            (None, None) => Ok(visual),
            (Some(enc), Some(p)) => Ok(Tensor::cat(&[visual, enc.forward(p)?], D::Minus1)?),
            (Some(_), None) => Err(crate::Error::InvalidArgument(format!(
                "this {} model also needs the agent's proprio ({}) beside each frame",
                self.cfg.env,
                self.cfg.env.proprio_names()
            ))),
            (None, Some(_)) => Err(crate::Error::InvalidArgument(format!(
                "this {} model sees frames only, but proprio inputs were given",
                self.cfg.env
            ))),
        }
    }

    /// Encodes RGB bytes of `n` frames with their raw proprio inputs (see
    /// [`observation`](Self::observation)), [`ENCODE_BATCH`] at a time; the batches change only
    /// speed and peak memory (`cat` carries any gradient back to each batch).
    pub fn encode_rgb(&self, rgb: &[u8], proprio: &[f32], n: usize) -> Result<Tensor> {
        let (frame, p) = (self.cfg.image_size * self.cfg.image_size * 3, self.cfg.proprio_dim);
        if n <= ENCODE_BATCH || rgb.len() != n * frame || proprio.len() != n * p {
            return self.encode(&self.observation(rgb, proprio, n)?); // one batch, or the size error
        }
        let parts = (0..n)
            .step_by(ENCODE_BATCH)
            .map(|i| {
                let m = ENCODE_BATCH.min(n - i);
                self.encode(&self.observation(&rgb[i * frame..(i + m) * frame], &proprio[i * p..(i + m) * p], m)?)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Tensor::cat(&parts, 0)?)
    }

    /// Normalises raw env actions `[.., frameskip, action_dim]` flattened into chunks
    /// `[.., frameskip · action_dim]` by the training data's statistics.
    pub fn normalize_actions(&self, raw: &[f32]) -> Vec<f32> {
        standardize(raw, &self.cfg.action_mean, &self.cfg.action_std)
    }

    /// The inverse of [`normalize_actions`](Self::normalize_actions).
    pub fn denormalize_actions(&self, norm: &[f32]) -> Vec<f32> {
        let d = self.cfg.action_dim;
        norm.iter().enumerate().map(|(i, a)| a * self.cfg.action_std[i % d] + self.cfg.action_mean[i % d]).collect()
    }

    /// One-step predictions: latents `[B, T, D]` and normalised chunks `[B, T, chunk]` →
    /// predicted next latents `[B, T, D]` (teacher forcing, causal).
    pub fn predict(&self, z: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        self.predict_with(z, chunks, None)
    }

    /// [`predict`](Self::predict), with the predictor's dropout when training.
    pub fn predict_with(&self, z: &Tensor, chunks: &Tensor, drop: Option<&mut Dropout>) -> Result<Tensor> {
        let a = self.action_encoder.forward(chunks)?;
        Ok(self.predictor.forward_with(z, &a, drop)?)
    }

    /// Autoregressive rollout from `z0` `[B, D]` under normalised chunks `[B, H, chunk]`:
    /// returns `[B, H + 1, D]` (z0 first), each step predicted from the last K latents.
    pub fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        let (_, h, _) = chunks.dims3()?;
        let k = self.cfg.history;
        let a = self.action_encoder.forward(chunks)?;
        let mut zs = vec![z0.unsqueeze(1)?];
        for t in 0..h {
            let lo = (t + 1).saturating_sub(k);
            let hist = Tensor::cat(&zs[lo..=t], 1)?;
            let act = a.narrow(1, lo, t + 1 - lo)?;
            let pred = self.predictor.forward(&hist, &act)?;
            zs.push(pred.narrow(1, t - lo, 1)?);
        }
        Ok(Tensor::cat(&zs, 1)?)
    }

    /// The aggregation head's output `[.., agg_dim]` for spatial latents `[.., D]` (an error for a
    /// global-latent model, which has none).
    pub fn aggregate(&self, z: &Tensor) -> Result<Tensor> {
        let head = self
            .encoder
            .agg_head()
            .ok_or_else(|| crate::Error::InvalidArgument("a global-latent model has no aggregation head".into()))?;
        Ok(head.forward(z)?)
    }

    /// The cosines of successive velocities of latent trajectories `z` `[B, T, D]` under the
    /// curvature variant `kind`, and their 0/1 mask (as [`velocity_cosines`]); one row per
    /// trajectory, or per trajectory and token for `patch`.
    pub fn curvature_cosines(&self, z: &Tensor, kind: CurvKind) -> Result<(Tensor, Tensor)> {
        let (b, t, d) = z.dims3()?;
        let (n, c) = (self.cfg.tokens(), self.cfg.token_dim());
        debug_assert_eq!(n * c, d);
        if self.cfg.proprio_emb > 0 {
            // The curvature is the visual latent's (the paper straightens the image encoder's
            // trajectories); the proprio embedding is left out.
            return velocity_cosines(&z.narrow(2, 0, self.cfg.visual_dim())?);
        }
        match kind {
            CurvKind::Flatten => velocity_cosines(z),
            CurvKind::Patch => {
                velocity_cosines(&z.reshape((b, t, n, c))?.transpose(1, 2)?.contiguous()?.reshape((b * n, t, c))?)
            }
            CurvKind::Mean => velocity_cosines(&z.reshape((b, t, n, c))?.mean(2)?),
            CurvKind::Agg => velocity_cosines(&self.aggregate(z)?),
        }
    }

    /// The decoder's output `[n, 3, S, S]` in [0, 1] for latents `[n, D]`.
    pub fn decoder_forward(&self, z: &Tensor) -> Result<Tensor> {
        Ok(self.decoder.forward(z)?)
    }

    /// Decodes latents `[n, D]` to RGB bytes (`n` × S × S × 3).
    pub fn decode_rgb(&self, z: &Tensor) -> Result<Vec<u8>> {
        let img = self.decoder_forward(z)?; // [n, 3, S, S]
        let (n, _, s, _) = img.dims4()?;
        let v: Vec<f32> = img.flatten_all()?.to_vec1()?;
        let mut out = vec![0u8; n * s * s * 3];
        for f in 0..n {
            for c in 0..3 {
                for p in 0..s * s {
                    out[(f * s * s + p) * 3 + c] = (v[(f * 3 + c) * s * s + p] * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
                }
            }
        }
        Ok(out)
    }
}

/// Rows of `mean.len()` components, flattened, each component standardised by its mean and std.
fn standardize(raw: &[f32], mean: &[f32], std: &[f32]) -> Vec<f32> {
    let d = mean.len();
    raw.iter().enumerate().map(|(i, v)| (v - mean[i % d]) / std[i % d]).collect()
}

/// Cosine similarity of successive velocities along dim 1 of `z` `[B, T, D]` (T ≥ 3): returns
/// the per-pair cosines `[B, T − 2]` and a 0/1 mask of pairs whose velocities both have norm
/// above `1e-6` (the paper's masking of near-zero velocities).
pub fn velocity_cosines(z: &Tensor) -> Result<(Tensor, Tensor)> {
    let t = z.dim(1)?;
    let v = (z.narrow(1, 1, t - 1)? - z.narrow(1, 0, t - 1)?)?;
    let (v0, v1) = (v.narrow(1, 0, t - 2)?, v.narrow(1, 1, t - 2)?);
    // The epsilon keeps sqrt's gradient finite for a zero velocity (an agent resting against a
    // wall gives identical frames); such pairs are masked anyway.
    let n0 = (v0.sqr()?.sum(D::Minus1)? + 1e-12)?.sqrt()?;
    let n1 = (v1.sqr()?.sum(D::Minus1)? + 1e-12)?.sqrt()?;
    let dot = (&v0 * &v1)?.sum(D::Minus1)?;
    let mask = n0.gt(1e-6)?.to_dtype(candle_core::DType::F32)?.mul(&n1.gt(1e-6)?.to_dtype(candle_core::DType::F32)?)?;
    let cos = (dot / (n0 * n1)?)?;
    Ok((cos, mask))
}
