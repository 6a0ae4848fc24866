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

/// BatchNorm over the channels of `[B, C, H, W]` (the paper's encoder trunk: conv → BN → act):
/// batch statistics in training, running statistics otherwise. The running statistics are
/// weights of their own (`running_mean`, `running_var`), saved with the model but never given a
/// gradient; the trainer moves them after each step ([`BatchStats`]). Shipped files hold none:
/// [`fold_batch_norm`](super::weights::fold_batch_norm) folds each into the convolution before it.
#[derive(Clone, Debug)]
pub struct BatchNorm {
    pub(crate) weight: Tensor,
    pub(crate) bias: Tensor,
    pub(crate) running_mean: Tensor,
    pub(crate) running_var: Tensor,
    pub(crate) eps: f64,
    /// The variables' path (`encoder.stage0.norm_down`), naming its running statistics.
    pub(crate) path: String,
}

/// Momentum of the running statistics (PyTorch's default): `r ← (1 − m) r + m · batch`.
pub const BN_MOMENTUM: f64 = 0.1;

/// Epsilon of every BatchNorm (PyTorch's default).
pub const BN_EPS: f64 = 1e-5;

/// One BatchNorm's statistics over a training batch: the per-channel mean and the unbiased
/// variance (what the running variance tracks, as PyTorch's does), detached.
#[derive(Clone, Debug)]
pub struct BatchStats {
    /// The BatchNorm's variable path.
    pub path: String,
    /// `[C]` means.
    pub mean: Tensor,
    /// `[C]` unbiased variances.
    pub var: Tensor,
}

/// Builds (or loads) a BatchNorm of `c` channels (tensors `weight`, `bias`, `running_mean`,
/// `running_var`).
pub fn batch_norm(c: usize, vb: VarBuilder) -> Result<BatchNorm> {
    Ok(BatchNorm {
        weight: vb.get_with_hints(c, "weight", Init::Const(1.0))?,
        bias: vb.get_with_hints(c, "bias", Init::Const(0.0))?,
        running_mean: vb.get_with_hints(c, "running_mean", Init::Const(0.0))?,
        running_var: vb.get_with_hints(c, "running_var", Init::Const(1.0))?,
        eps: BN_EPS,
        path: vb.prefix(),
    })
}

impl BatchNorm {
    /// γ · centred / √(var + ε) + β, `centred` `[B, C, H, W]` and `var` `[C]`.
    fn scale_shift(&self, centred: &Tensor, var: &Tensor) -> Result<Tensor> {
        let shape = (1, self.weight.dim(0)?, 1, 1);
        let scale = (self.weight.reshape(shape)? / (var.reshape(shape)? + self.eps)?.sqrt()?)?;
        centred.broadcast_mul(&scale)?.broadcast_add(&self.bias.reshape(shape)?)
    }

    /// Normalises by the batch's own statistics (differentiably), returning them too.
    pub fn forward_train(&self, x: &Tensor) -> Result<(Tensor, BatchStats)> {
        let (b, c, h, w) = x.dims4()?;
        let mean = x.mean_keepdim((0, 2, 3))?;
        let centred = x.broadcast_sub(&mean)?;
        let var = centred.sqr()?.mean_keepdim((0, 2, 3))?.reshape(c)?;
        let y = self.scale_shift(&centred, &var)?;
        let n = (b * h * w) as f64;
        let unbiased = (var.detach() * (n / (n - 1.0).max(1.0)))?;
        Ok((y, BatchStats { path: self.path.clone(), mean: mean.reshape(c)?.detach(), var: unbiased }))
    }
}

impl Module for BatchNorm {
    /// Normalises by the running statistics.
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let shape = (1, self.weight.dim(0)?, 1, 1);
        self.scale_shift(&x.broadcast_sub(&self.running_mean.reshape(shape)?)?, &self.running_var)
    }
}
