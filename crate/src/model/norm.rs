//! LayerNorm written with differentiable tensor ops. candle-nn's `LayerNorm` dispatches
//! contiguous inputs to a fused kernel that has no backward pass, which silently stops every
//! gradient below it (an encoder ending in it would never train).

use candle_core::{Module, Result, Tensor, D};
use candle_nn::{Init, VarBuilder};

/// LayerNorm over the last dimension, with learned gain and bias.
#[derive(Clone, Debug)]
pub struct LayerNorm {
    pub(crate) weight: Tensor,
    pub(crate) bias: Tensor,
    pub(crate) eps: f64,
}

/// Builds (or loads) a LayerNorm of width `dim` (tensors `weight`, `bias`).
pub fn layer_norm(dim: usize, eps: f64, vb: VarBuilder) -> Result<LayerNorm> {
    Ok(LayerNorm {
        weight: vb.get_with_hints(dim, "weight", Init::Const(1.0))?,
        bias: vb.get_with_hints(dim, "bias", Init::Const(0.0))?,
        eps,
    })
}

impl Module for LayerNorm {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let x = x.broadcast_sub(&x.mean_keepdim(D::Minus1)?)?;
        let var = x.sqr()?.mean_keepdim(D::Minus1)?;
        x.broadcast_div(&(var + self.eps)?.sqrt()?)?.broadcast_mul(&self.weight)?.broadcast_add(&self.bias)
    }
}
