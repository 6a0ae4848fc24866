//! The decoder, for pictures only: latent → 64 × 64 RGB frame. It is trained on detached latents,
//! so it never shapes the representation.

use candle_core::{Module, Result, Tensor};
use candle_nn::{linear, Linear, VarBuilder};

use super::conv::Conv;
use super::relu::relu;

use super::Config;

/// Side of the decoder's frames, whatever the encoder's input size (a multiple of it: the decoder
/// learns from the input frame average-pooled to this side).
pub const DECODED_SIZE: usize = 64;

/// `[B, latent]` → `[B, 3, 64, 64]` in `[0, 1]`: a linear map to 4 × 4, then four
/// (nearest ×2 upsampling, 3×3 conv, ReLU) stages.
pub struct Decoder {
    fc: Linear,
    convs: Vec<Conv>,
    out: Conv,
    c0: usize,
}

impl Decoder {
    /// Builds (or loads) the decoder.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let c0 = cfg.decoder_channels;
        let mut c = c0;
        let convs = (0..4)
            .map(|i| {
                let next = (c / 2).max(8);
                let conv = Conv::new(c, next, 3, 1, 1, vb.pp(format!("up{i}")))?;
                c = next;
                Ok(conv)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Decoder {
            fc: linear(cfg.latent_dim, c0 * 16, vb.pp("fc"))?,
            convs,
            out: Conv::new(c, 3, 3, 1, 1, vb.pp("out"))?,
            c0,
        })
    }
}

impl Module for Decoder {
    fn forward(&self, z: &Tensor) -> Result<Tensor> {
        let b = z.dim(0)?;
        let mut h = relu(&self.fc.forward(z)?)?.reshape((b, self.c0, 4, 4))?;
        for conv in &self.convs {
            let (_, _, s, _) = h.dims4()?;
            h = relu(&conv.forward(&h.upsample_nearest2d(2 * s, 2 * s)?)?)?;
        }
        candle_nn::ops::sigmoid(&self.out.forward(&h)?)
    }
}
