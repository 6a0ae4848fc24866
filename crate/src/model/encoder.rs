//! The image encoder: a small residual CNN trained from scratch, frame → global latent or a
//! grid of tokens (with the aggregation head that the `agg` curvature loss straightens).

use candle_core::{Module, Result, Tensor};
use candle_nn::{linear, Linear, VarBuilder};

use super::conv::Conv;
use super::relu::relu;

use super::norm::{batch_norm, layer_norm, BatchNorm, BatchStats, LayerNorm};

use super::config::LatentKind;
use super::Config;

/// A convolution, then (in a BatchNorm'd trunk, `Config::batch_norm`) its BatchNorm.
struct ConvBn {
    conv: Conv,
    bn: Option<BatchNorm>,
}

impl ConvBn {
    fn new(
        c_in: usize,
        c_out: usize,
        k: usize,
        stride: usize,
        padding: usize,
        bn: bool,
        vb: VarBuilder,
    ) -> Result<Self> {
        Ok(ConvBn {
            conv: Conv::new(c_in, c_out, k, stride, padding, vb.clone())?,
            bn: if bn { Some(batch_norm(c_out, vb.pp("bn"))?) } else { None },
        })
    }

    /// With `stats`, BatchNorm normalises by the batch's statistics and appends them there
    /// (training); without, by its running statistics.
    fn forward(&self, x: &Tensor, stats: &mut Option<&mut Vec<BatchStats>>) -> Result<Tensor> {
        let y = self.conv.forward(x)?;
        match (&self.bn, stats) {
            (None, _) => Ok(y),
            (Some(bn), Some(out)) => {
                let (y, s) = bn.forward_train(&y)?;
                out.push(s);
                Ok(y)
            }
            (Some(bn), None) => bn.forward(&y),
        }
    }
}

/// A 3×3 residual block: x + conv(relu(conv(x))), then ReLU (BatchNorm after each convolution
/// in a BatchNorm'd trunk, as the paper's `resblock`).
struct ResBlock {
    a: ConvBn,
    b: ConvBn,
}

impl ResBlock {
    fn new(c: usize, bn: bool, vb: VarBuilder) -> Result<Self> {
        Ok(ResBlock { a: ConvBn::new(c, c, 3, 1, 1, bn, vb.pp("a"))?, b: ConvBn::new(c, c, 3, 1, 1, bn, vb.pp("b"))? })
    }

    fn forward(&self, x: &Tensor, stats: &mut Option<&mut Vec<BatchStats>>) -> Result<Tensor> {
        let h = relu(&self.a.forward(x, stats)?)?;
        relu(&(x + self.b.forward(&h, stats)?)?)
    }
}

/// One stage: a stride-2 4×4 convolution (halving the side), ReLU, optionally a residual block.
struct Stage {
    down: ConvBn,
    res: Option<ResBlock>,
}

impl Stage {
    fn forward(&self, x: &Tensor, stats: &mut Option<&mut Vec<BatchStats>>) -> Result<Tensor> {
        let x = relu(&self.down.forward(x, stats)?)?;
        match &self.res {
            Some(r) => r.forward(&x, stats),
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
    /// The coordinate channels put beside the RGB input, `[1, 2, S, S]`, made once
    /// ([`Config::coord_channels`]).
    coords: Option<Tensor>,
}

impl Encoder {
    /// Builds (or loads, depending on `vb`) the encoder.
    pub fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        let first_res = cfg.channels.len() - cfg.res_stages;
        let mut c_in = if cfg.coord_channels { 5 } else { 3 };
        let stages = cfg
            .channels
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                let vb = vb.pp(format!("stage{i}"));
                let stage = Stage {
                    down: ConvBn::new(c_in, c, 4, 2, 1, cfg.batch_norm, vb.pp("down"))?,
                    res: if i >= first_res { Some(ResBlock::new(c, cfg.batch_norm, vb.pp("res"))?) } else { None },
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
        let coords = cfg.coord_channels.then(|| coordinates(cfg.image_size, vb.device())).transpose()?;
        Ok(Encoder { stages, head, coords })
    }

    /// The aggregation head, if the latents are spatial.
    pub fn agg_head(&self) -> Option<&AggHead> {
        match &self.head {
            Head::Spatial { agg, .. } => Some(agg),
            Head::Global { .. } => None,
        }
    }
}

impl Encoder {
    /// Frames → latents; with `stats`, a BatchNorm'd trunk normalises by each batch's own
    /// statistics and appends them there (training), otherwise by its running statistics. With
    /// `frozen_trunk` the trunk's features are detached: no gradient reaches the trunk, and its
    /// backward pass is not computed (a frozen trunk trains only its head).
    pub fn forward_with(
        &self,
        x: &Tensor,
        mut stats: Option<&mut Vec<BatchStats>>,
        frozen_trunk: bool,
    ) -> Result<Tensor> {
        let mut h = (x * 2.0)?.affine(1.0, -1.0)?; // [0, 1] → [-1, 1]
        if let Some(c) = &self.coords {
            let (b, _, hh, ww) = h.dims4()?;
            h = Tensor::cat(&[&h, &c.broadcast_as((b, 2, hh, ww))?], 1)?;
        }
        for s in &self.stages {
            h = s.forward(&h, &mut stats)?;
        }
        if frozen_trunk {
            h = h.detach();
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

impl Module for Encoder {
    /// Frames → latents (a BatchNorm'd trunk by its running statistics).
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_with(x, None, false)
    }
}

/// The coordinate channels of a `side × side` frame: x and y from −1 to 1 across it (pixel
/// centres), `[1, 2, side, side]`.
fn coordinates(side: usize, device: &candle_core::Device) -> Result<Tensor> {
    let at = |i: usize| (2 * i + 1) as f32 / side as f32 - 1.0;
    let mut v = Vec::with_capacity(2 * side * side);
    v.extend((0..side).flat_map(|_| (0..side).map(at)));
    v.extend((0..side).flat_map(|j| (0..side).map(move |_| at(j))));
    Tensor::from_vec(v, (1, 2, side, side), device)
}
