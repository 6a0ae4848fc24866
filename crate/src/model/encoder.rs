//! The image encoder: a small residual CNN trained from scratch, frame → global latent.

use candle_core::{Module, Result, Tensor};
use candle_nn::{linear, Linear, VarBuilder};

use super::conv::Conv;

use super::norm::{layer_norm, LayerNorm};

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
        (x + self.b.forward(&self.a.forward(x)?.relu()?)?)?.relu()
    }
}

/// One stage: a stride-2 4×4 convolution (halving the side), ReLU, optionally a residual block.
struct Stage {
    down: Conv,
    res: Option<ResBlock>,
}

impl Module for Stage {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let x = self.down.forward(x)?.relu()?;
        match &self.res {
            Some(r) => r.forward(&x),
            None => Ok(x),
        }
    }
}

/// Frames `[B, 3, S, S]` in `[0, 1]` → latents `[B, latent_dim]` (LayerNorm'd).
pub struct Encoder {
    stages: Vec<Stage>,
    fc1: Linear,
    fc2: Linear,
    norm: LayerNorm,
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
        Ok(Encoder {
            stages,
            fc1: linear(flat, cfg.head_hidden, vb.pp("fc1"))?,
            fc2: linear(cfg.head_hidden, cfg.latent_dim, vb.pp("fc2"))?,
            norm: layer_norm(cfg.latent_dim, 1e-5, vb.pp("norm"))?,
        })
    }
}

impl Module for Encoder {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = (x * 2.0)?.affine(1.0, -1.0)?; // [0, 1] → [-1, 1]
        for s in &self.stages {
            h = s.forward(&h)?;
        }
        let h = h.flatten_from(1)?;
        self.norm.forward(&self.fc2.forward(&self.fc1.forward(&h)?.relu()?)?)
    }
}
