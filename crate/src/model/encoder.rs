//! The image encoder: a small residual CNN trained from scratch, frame → global latent or a
//! grid of tokens (with the aggregation head that the `agg` curvature loss straightens).

use candle_core::{Module, Result, Tensor};
use candle_nn::{linear, Linear, VarBuilder};

use super::conv::Conv;
use super::relu::relu;

use super::norm::{layer_norm, LayerNorm};

use super::config::LatentKind;
use super::Config;

/// A 3×3 residual block: x + conv(relu(conv(x))), then ReLU.
struct ResBlock {
    a: Conv,
    b: Conv,
}

impl ResBlock {
    fn new(c: usize, vb: VarBuilder) -> Result<Self> {
        Ok(ResBlock { a: Conv::new(c, c, 3, 1, 1, vb.pp("a"))?, b: Conv::new(c, c, 3, 1, 1, vb.pp("b"))? })
    }
}

impl Module for ResBlock {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        relu(&(x + self.b.forward(&relu(&self.a.forward(x)?)?)?)?)
    }
}

/// One stage: a stride-2 4×4 convolution (halving the side), ReLU, optionally a residual block.
struct Stage {
    down: Conv,
    res: Option<ResBlock>,
}

impl Module for Stage {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let x = relu(&self.down.forward(x)?)?;
        match &self.res {
            Some(r) => r.forward(&x),
            None => Ok(x),
        }
    }
}

/// The aggregation head of spatial latents: the flattened token grid → `agg_dim` (Linear, ReLU,
/// Linear), trained only through the `agg` curvature loss.
#[derive(Clone, Debug)]
pub struct AggHead {
    l1: Linear,
    l2: Linear,
}

impl Module for AggHead {
    fn forward(&self, z: &Tensor) -> Result<Tensor> {
        self.l2.forward(&relu(&self.l1.forward(z)?)?)
    }
}

/// What follows the stages.
enum Head {
    /// Flatten, MLP, LayerNorm: one vector.
    Global { fc1: Linear, fc2: Linear, norm: LayerNorm },
    /// A 1×1 convolution to the token channels, LayerNorm per token, flattened token-major; and
    /// the aggregation head (tokens → `agg_dim`).
    Spatial { tokens: Conv, norm: LayerNorm, agg: AggHead },
}

/// Frames `[B, 3, S, S]` in `[0, 1]` → visual latents `[B, visual_dim]` (LayerNorm'd: the whole vector
/// for global latents, each token for spatial ones).
pub struct Encoder {
    stages: Vec<Stage>,
    head: Head,
}

impl Encoder {
    /// Builds (or loads, depending on `vb`) the encoder.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let first_res = cfg.channels.len() - cfg.res_stages;
        let mut c_in = 3;
        let stages = cfg
            .channels
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                let vb = vb.pp(format!("stage{i}"));
                let stage = Stage {
                    down: Conv::new(c_in, c, 4, 2, 1, vb.pp("down"))?,
                    res: if i >= first_res { Some(ResBlock::new(c, vb.pp("res"))?) } else { None },
                };
                c_in = c;
                Ok(stage)
            })
            .collect::<Result<Vec<_>>>()?;
        let flat = c_in * cfg.final_side() * cfg.final_side();
        let head = match cfg.latent {
            LatentKind::Global => Head::Global {
                fc1: linear(flat, cfg.head_hidden, vb.pp("fc1"))?,
                fc2: linear(cfg.head_hidden, cfg.visual_dim(), vb.pp("fc2"))?,
                norm: layer_norm(cfg.visual_dim(), 1e-5, vb.pp("norm"))?,
            },
            LatentKind::Spatial => Head::Spatial {
                tokens: Conv::new(c_in, cfg.token_channels, 1, 1, 0, vb.pp("tokens"))?,
                norm: layer_norm(cfg.token_channels, 1e-5, vb.pp("norm_tokens"))?,
                agg: AggHead {
                    l1: linear(cfg.latent_dim, cfg.head_hidden, vb.pp("agg1"))?,
                    l2: linear(cfg.head_hidden, cfg.agg_dim, vb.pp("agg2"))?,
                },
            },
        };
        Ok(Encoder { stages, head })
    }

    /// The aggregation head, if the latents are spatial.
    pub fn agg_head(&self) -> Option<&AggHead> {
        match &self.head {
            Head::Spatial { agg, .. } => Some(agg),
            Head::Global { .. } => None,
        }
    }
}

impl Module for Encoder {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = (x * 2.0)?.affine(1.0, -1.0)?; // [0, 1] → [-1, 1]
        for s in &self.stages {
            h = s.forward(&h)?;
        }
        match &self.head {
            Head::Global { fc1, fc2, norm } => norm.forward(&fc2.forward(&relu(&fc1.forward(&h.flatten_from(1)?)?)?)?),
            Head::Spatial { tokens, norm, .. } => {
                let t = tokens.forward(&h)?; // [B, C, H, W]
                let (b, c, hh, ww) = t.dims4()?;
                let t = t.permute((0, 2, 3, 1))?.reshape((b, hh * ww, c))?;
                norm.forward(&t)?.reshape((b, hh * ww * c))
            }
        }
    }
}
