//! What the loss terms of a batch are (L_pred, L_curv, the variance hinge, the decoder's, and the
//! optional rollout and inverse-dynamics terms) and the inverse-dynamics head; `forward.rs`
//! computes them.

use candle_core::Tensor;
use candle_nn::VarBuilder;

use crate::model::Config;
use crate::Result;

/// Hidden width of the inverse-dynamics head.
const IDM_HIDDEN: usize = 128;

/// Inverse dynamics (training only): the latent before a chunk and the latent's change over it
/// `[N, 2D]` → the chunk's normalised actions `[N, chunk]`, through one hidden ReLU layer. The
/// change is an input of its own: a latent that barely registers the agent moves by a few
/// hundredths per step, which a layer fed both whole latents would first have to learn to
/// subtract, while the gradient on the change pushes it along the actions from the first step.
pub(super) struct IdmHead {
    fc1: candle_nn::Linear,
    fc2: candle_nn::Linear,
}

impl IdmHead {
    pub(super) fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        Ok(IdmHead {
            fc1: candle_nn::linear(2 * cfg.latent_dim, IDM_HIDDEN, vb.pp("fc1"))?,
            fc2: candle_nn::linear(IDM_HIDDEN, cfg.chunk_dim(), vb.pp("fc2"))?,
        })
    }

    /// MSE of the chunks `[B, W − 1, chunk]` predicted from successive latents of `z` `[B, W, D]`.
    pub(super) fn loss(&self, z: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        use candle_core::Module;
        let (b, w, d) = z.dims3()?;
        let (before, after) = (z.narrow(1, 0, w - 1)?, z.narrow(1, 1, w - 1)?);
        let pairs = Tensor::cat(&[&before, &(after - &before)?], 2)?.reshape((b * (w - 1), 2 * d))?;
        let out = self.fc2.forward(&self.fc1.forward(&pairs)?.relu()?)?;
        Ok((out - chunks.reshape((b * (w - 1), chunks.dim(2)?))?)?.sqr()?.mean_all()?)
    }
}

/// Losses of one batch.
#[derive(Clone, Copy, Debug, Default)]
pub struct BatchLosses {
    /// L_pred.
    pub pred: f32,
    /// L_curv.
    pub curv: f32,
    /// Variance hinge.
    pub var: f32,
    /// Decoder MSE.
    pub dec: f32,
    /// Mean masked cosine.
    pub cos: f32,
    /// Latent std.
    pub std: f32,
    /// MSE of the stay-put prediction.
    pub stay: f32,
    /// L_roll.
    pub roll: f32,
    /// MSE of staying at the first latent over the rollout's steps.
    pub roll_stay: f32,
    /// L_idm (0 without the head).
    pub idm: f32,
}

/// The loss terms of one batch, as scalar tensors.
pub struct LossTerms {
    /// MSE of predicted vs stop-gradient target latents.
    pub pred: Tensor,
    /// 1 − mean masked cosine of successive velocities.
    pub curv: Tensor,
    /// Variance hinge.
    pub var: Tensor,
    /// Decoder MSE on detached latents.
    pub dec: Tensor,
    /// Mean masked cosine.
    pub mean_cos: Tensor,
    /// Mean per-dimension latent std.
    pub std: Tensor,
    /// MSE of predicting z_{t+1} by z_t (a baseline for `pred`).
    pub stay: Tensor,
    /// MSE of the autoregressive rollout from the first latent vs the stop-gradient targets.
    pub roll: Tensor,
    /// MSE of predicting z_1..z_3 by z_0 (a baseline for `roll`).
    pub roll_stay: Tensor,
    /// Inverse-dynamics MSE (0 without the head).
    pub idm: Tensor,
}
