//! The paper's Theorem made visible: the Jacobian of the predicted terminal latent with respect
//! to the action sequence (by autograd), and the effective condition number
//! σ_max / σ_min⁺ of the Gauss–Newton Hessian JᵀJ of the terminal planning cost.
//!
//! J's rows are scaled by the square roots of the planning cost's weights (so a latent part the
//! cost ignores, the mazes' proprio, does not count). Over every direction above a numerical
//! tolerance, σ_min⁺ is set by that tolerance: an action chunk moves the agent in 2 dimensions,
//! and the rest of J is the predictor's small cross-talk. So a second number restricts the
//! Gramian J Jᵀ to the latent directions the actions reach (the paper's Remark on low-dimensional
//! actions: κ on range(W_K)), taken as the `reach` leading singular directions, `reach` the
//! dimension of the env's visible pose (the agent's position: 2; PushT's pusher and block: 6).

use candle_core::{Device, Tensor, Var};
use serde::Serialize;

use super::Dynamics;
use crate::{Error, Result};

/// The Jacobian of a plan's terminal latent and its conditioning.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Conditioning {
    /// σ_max(JᵀJ) / σ_min⁺(JᵀJ) (= (σ_max(J) / σ_min⁺(J))²), over the singular values of J
    /// above [`RANK_TOLERANCE`] · σ_max (the numerical rank of an f32 Jacobian).
    pub condition: f64,
    /// Singular values of J, descending.
    pub singular_values: Vec<f64>,
    /// Rank used (singular values above the tolerance).
    pub rank: usize,
    /// (σ_1 / σ_reach)² of J: the Gramian's condition number over the `reach` leading directions.
    pub reachable_condition: f64,
    /// The number of leading directions `reachable_condition` keeps.
    pub reach: usize,
}

/// Singular values of J below this fraction of the largest count as zero: an f32 Jacobian from
/// autograd carries relative noise of order 1e-6, so smaller values are not resolved.
pub const RANK_TOLERANCE: f64 = 1e-4;

/// ∂ z_H / ∂ chunks at `chunks` (`[1, H, C]`) from `z0` (`[1, D]`): row-major `D × (H·C)`.
pub fn jacobian(dynamics: &dyn Dynamics, z0: &Tensor, chunks: &Tensor) -> Result<Vec<f32>> {
    let (b, h, c) = chunks.dims3()?;
    let d = dynamics.latent_dim();
    if b != 1 || z0.dims2()? != (1, d) || c != dynamics.chunk_dim() {
        return Err(Error::InvalidArgument(format!(
            "jacobian needs z0 [1, {d}] and chunks [1, H, {}]",
            dynamics.chunk_dim()
        )));
    }
    let var = Var::from_tensor(&chunks.detach())?;
    let z = dynamics.rollout(&z0.detach(), var.as_tensor())?;
    let last = z.narrow(1, h, 1)?.flatten_all()?;
    let mut jac = Vec::with_capacity(d * h * c);
    for k in 0..d {
        let grads = last.narrow(0, k, 1)?.sum_all()?.backward()?;
        let g = match grads.get(var.as_tensor()) {
            Some(g) => g.flatten_all()?.to_vec1::<f32>()?,
            None => vec![0.0; h * c],
        };
        jac.extend(g);
    }
    Ok(jac)
}

/// Conditioning of a `rows × cols` Jacobian, over every resolved direction (`reach` = its rank).
pub fn condition(jac: &[f32], rows: usize, cols: usize) -> Result<Conditioning> {
    condition_within(jac, rows, cols, usize::MAX)
}

/// Conditioning of a `rows × cols` Jacobian, with the reachable condition over its `reach` leading
/// directions (capped at its numerical rank).
pub fn condition_within(jac: &[f32], rows: usize, cols: usize, reach: usize) -> Result<Conditioning> {
    if jac.len() != rows * cols || rows == 0 || cols == 0 {
        return Err(Error::InvalidArgument(format!(
            "a {rows}×{cols} Jacobian needs {} values, got {}",
            rows * cols,
            jac.len()
        )));
    }
    if jac.iter().any(|v| !v.is_finite()) {
        return Err(Error::InvalidArgument("the Jacobian has non-finite entries".into()));
    }
    let m = nalgebra::DMatrix::from_row_iterator(rows, cols, jac.iter().map(|&v| f64::from(v)));
    let mut sv: Vec<f64> = m.singular_values().iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    let max = sv.first().copied().unwrap_or(0.0);
    let kept: Vec<f64> = sv.iter().copied().filter(|&s| s > RANK_TOLERANCE * max && s > 0.0).collect();
    let condition = match (kept.first(), kept.last()) {
        (Some(hi), Some(lo)) => (hi / lo).powi(2),
        _ => f64::INFINITY,
    };
    let reach = reach.min(kept.len()).max(1);
    let reachable_condition = match (kept.first(), kept.get(reach - 1)) {
        (Some(hi), Some(lo)) => (hi / lo).powi(2),
        _ => f64::INFINITY,
    };
    Ok(Conditioning { condition, rank: kept.len(), singular_values: sv, reachable_condition, reach })
}

/// Conditioning at the normalised zero plan of horizon `horizon` (the start of GD planning), J's
/// rows weighted as the planning cost weighs the latent, the reachable condition over `reach`
/// directions.
pub fn at_start(
    dynamics: &dyn Dynamics,
    z0: &Tensor,
    zero: &[f32],
    horizon: usize,
    reach: usize,
) -> Result<Conditioning> {
    let c = dynamics.chunk_dim();
    if zero.len() != c || horizon == 0 || horizon > 64 {
        return Err(Error::InvalidArgument(format!("need a zero chunk of {c} values and a horizon of 1..=64")));
    }
    let chunks = Tensor::from_vec(zero.repeat(horizon), (1, horizon, c), &Device::Cpu)?;
    let mut jac = jacobian(dynamics, z0, &chunks)?;
    let cols = horizon * c;
    if let Some(w) = dynamics.cost_weights() {
        for (row, w) in jac.chunks_mut(cols).zip(w) {
            let s = w.sqrt();
            row.iter_mut().for_each(|v| *v *= s);
        }
    }
    condition_within(&jac, dynamics.latent_dim(), cols, reach)
}
