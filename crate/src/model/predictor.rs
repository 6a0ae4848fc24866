//! The predictor: a small pre-norm causal transformer over the last K frames (one token per
//! frame: latent ⊕ action embedding), predicting every next latent in parallel (block-causal
//! frame mask: frame t attends to frames ≤ t).

use candle_core::{Device, Module, Result, Tensor, D};
use candle_nn::{linear, ops::softmax, Linear, VarBuilder};

use super::norm::{layer_norm, LayerNorm};

use super::Config;
use crate::env::rng as erng;

/// Dropout in training (DINO-WM's predictor: on the attention weights, the attention's output
/// projection, the MLP's hidden activation and its output, each at rate `p`): each value is kept
/// with probability 1 − p and scaled by 1 / (1 − p). The masks come from the seeded `rng`, so a
/// run is reproducible and resumes bit for bit (candle's own CPU RNG cannot be seeded).
pub struct Dropout {
    /// Rate.
    pub p: f32,
    /// Source of the masks.
    pub rng: rand_chacha::ChaCha8Rng,
}

impl Dropout {
    fn apply(&mut self, x: &Tensor) -> Result<Tensor> {
        if self.p <= 0.0 {
            return Ok(x.clone());
        }
        let keep = 1.0 - self.p;
        let n = x.elem_count();
        let mask: Vec<f32> =
            (0..n).map(|_| if erng::uniform(&mut self.rng, 0.0, 1.0) < keep { 1.0 / keep } else { 0.0 }).collect();
        x * Tensor::from_vec(mask, x.shape(), x.device())?
    }
}

fn maybe_drop(drop: &mut Option<&mut Dropout>, x: Tensor) -> Result<Tensor> {
    match drop {
        Some(d) => d.apply(&x),
        None => Ok(x),
    }
}

pub(crate) struct Block {
    pub(crate) norm1: LayerNorm,
    pub(crate) qkv: Linear,
    pub(crate) proj: Linear,
    pub(crate) norm2: LayerNorm,
    pub(crate) fc1: Linear,
    pub(crate) fc2: Linear,
    pub(crate) heads: usize,
}

impl Block {
    fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let d = cfg.pred_dim;
        Ok(Block {
            norm1: layer_norm(d, 1e-5, vb.pp("norm1"))?,
            qkv: linear(d, 3 * d, vb.pp("qkv"))?,
            proj: linear(d, d, vb.pp("proj"))?,
            norm2: layer_norm(d, 1e-5, vb.pp("norm2"))?,
            fc1: linear(d, cfg.pred_mlp, vb.pp("fc1"))?,
            fc2: linear(cfg.pred_mlp, d, vb.pp("fc2"))?,
            heads: cfg.pred_heads,
        })
    }

    /// `x`: [B, T, d]; `mask`: [T, T] additive (0 or −∞); `drop`: dropout in training.
    fn forward(&self, x: &Tensor, mask: &Tensor, drop: &mut Option<&mut Dropout>) -> Result<Tensor> {
        let (b, t, d) = x.dims3()?;
        let hd = d / self.heads;
        let qkv = self.qkv.forward(&self.norm1.forward(x)?)?.reshape((b, t, 3, self.heads, hd))?;
        let q = qkv.narrow(2, 0, 1)?.squeeze(2)?.transpose(1, 2)?.contiguous()?; // [B, H, T, hd]
        let k = qkv.narrow(2, 1, 1)?.squeeze(2)?.transpose(1, 2)?.contiguous()?;
        let v = qkv.narrow(2, 2, 1)?.squeeze(2)?.transpose(1, 2)?.contiguous()?;
        let att = (q.matmul(&k.t()?)? / (hd as f64).sqrt())?.broadcast_add(mask)?;
        let att = maybe_drop(drop, softmax(&att, D::Minus1)?)?;
        let y = att.matmul(&v)?.transpose(1, 2)?.reshape((b, t, d))?;
        let x = (x + maybe_drop(drop, self.proj.forward(&y)?)?)?;
        let g = maybe_drop(drop, self.fc1.forward(&self.norm2.forward(&x)?)?.gelu()?)?;
        let h = maybe_drop(drop, self.fc2.forward(&g)?)?;
        x + h
    }
}

/// `[B, T, latent]` latents and `[B, T, action_emb]` action embeddings (T ≤ K) → `[B, T, latent]`
/// predictions of the next latent at every position.
pub struct Predictor {
    pub(crate) input: Linear,
    pub(crate) pos: Tensor,
    pub(crate) blocks: Vec<Block>,
    pub(crate) norm: LayerNorm,
    pub(crate) out: Linear,
    /// Adds the input latent to each output (see `Config::residual`).
    pub(crate) residual: bool,
    /// The LayerNorm the prediction ends in (see `Config::pred_out_norm`).
    pub(crate) out_norm: Option<LayerNorm>,
}

/// The additive block-causal mask for `t` frames of one token each.
pub fn causal_mask(t: usize, device: &Device) -> Result<Tensor> {
    let m: Vec<f32> = (0..t * t).map(|i| if i % t > i / t { f32::NEG_INFINITY } else { 0.0 }).collect();
    Tensor::from_vec(m, (t, t), device)
}

impl Predictor {
    /// Builds (or loads) the predictor.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let d = cfg.pred_dim;
        let pos = vb.get_with_hints((cfg.history, d), "pos", candle_nn::Init::Randn { mean: 0.0, stdev: 0.02 })?;
        Ok(Predictor {
            input: linear(cfg.latent_dim + cfg.action_emb, d, vb.pp("input"))?,
            pos,
            blocks: (0..cfg.pred_layers)
                .map(|i| Block::new(cfg, vb.pp(format!("block{i}"))))
                .collect::<Result<Vec<_>>>()?,
            norm: layer_norm(d, 1e-5, vb.pp("norm"))?,
            out: linear(d, cfg.latent_dim, vb.pp("out"))?,
            residual: cfg.residual,
            out_norm: if cfg.pred_out_norm { Some(layer_norm(cfg.latent_dim, 1e-5, vb.pp("norm_out"))?) } else { None },
        })
    }

    /// Predicts the next latent after each of the given frames.
    pub fn forward(&self, z: &Tensor, a: &Tensor) -> Result<Tensor> {
        self.forward_with(z, a, None)
    }

    /// [`forward`](Self::forward), with dropout when training.
    pub fn forward_with(&self, z: &Tensor, a: &Tensor, mut drop: Option<&mut Dropout>) -> Result<Tensor> {
        let t = z.dim(1)?;
        let x = self.input.forward(&Tensor::cat(&[z, a], D::Minus1)?)?;
        let mut x = x.broadcast_add(&self.pos.narrow(0, 0, t)?)?;
        let mask = causal_mask(t, z.device())?;
        for b in &self.blocks {
            x = b.forward(&x, &mask, &mut drop)?;
        }
        let delta = self.out.forward(&self.norm.forward(&x)?)?;
        let pred = if self.residual { (z + delta)? } else { delta };
        match &self.out_norm {
            Some(n) => n.forward(&pred),
            None => Ok(pred),
        }
    }
}
