//! The planning objective: the goal cost of a rollout's latents ([`Cost`]: terminal, weighted
//! over the horizon, or the paper's staged MPC cost), with the model's per-dimension weights and
//! the spatial models' aggregated term.

use candle_core::{Device, Tensor, D};
use serde::{Deserialize, Serialize};

use super::Dynamics;
use crate::env::EnvKind;
use crate::model::AggHead;
use crate::{Error, Result};

/// The planning objective.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Cost {
    /// MSE between the last predicted latent and the goal latent (open loop; PushT MPC).
    #[default]
    Terminal,
    /// Σᵢ wᵢ · MSE(ẑᵢ, z_goal) over the predicted frames, wᵢ ∝ 2^i normalised (MPC).
    Weighted,
    /// The paper's code's `staged` objective (PushT's MPC): [`Terminal`](Cost::Terminal) for an
    /// MPC episode's first `horizon` replans, [`Weighted`](Cost::Weighted) from then on (and
    /// outside MPC). See [`Cost::at_replan`].
    Staged,
}

impl Cost {
    /// The MPC objective of the paper's code for `env`: staged for PushT, weighted elsewhere.
    pub fn mpc_for(env: EnvKind) -> Cost {
        if env == EnvKind::Pusht {
            Cost::Staged
        } else {
            Cost::Weighted
        }
    }

    /// The objective of MPC replan `replan` (0-based) with a plan of `horizon` model steps:
    /// [`Staged`](Cost::Staged) resolves to Terminal while `replan < horizon` (the paper's
    /// `step < T − 1` over the rollout's T = horizon + 1 frames), Weighted after; the others
    /// are themselves.
    pub fn at_replan(self, replan: usize, horizon: usize) -> Cost {
        match self {
            Cost::Staged if replan < horizon => Cost::Terminal,
            Cost::Staged => Cost::Weighted,
            other => other,
        }
    }
}

/// Per-plan cost `[B]` of latents `[B, H + 1, D]` against goals `[B, D]`: the MSE over every
/// dimension.
pub fn cost(z: &Tensor, goal: &Tensor, cost: Cost) -> Result<Tensor> {
    cost_with(z, goal, cost, None)
}

/// [`cost`] with per-dimension weights `[D]` in place of the mean (a weighted sum of squares).
pub fn cost_with(z: &Tensor, goal: &Tensor, cost: Cost, dim_weights: Option<&Tensor>) -> Result<Tensor> {
    let h = z.dim(1)? - 1;
    let reduce = |sq: Tensor| -> Result<Tensor> {
        Ok(match dim_weights {
            None => sq.mean(D::Minus1)?,
            Some(w) => sq.broadcast_mul(w)?.sum(D::Minus1)?,
        })
    };
    Ok(match cost {
        Cost::Terminal => reduce(z.narrow(1, h, 1)?.squeeze(1)?.sub(goal)?.sqr()?)?,
        Cost::Weighted | Cost::Staged => {
            let per = reduce(z.narrow(1, 1, h)?.broadcast_sub(&goal.unsqueeze(1)?)?.sqr()?)?; // [B, H]
            let total: f32 = (0..h).map(|i| 2f32.powi(i as i32)).sum();
            let w: Vec<f32> = (0..h).map(|i| 2f32.powi(i as i32) / total).collect();
            per.broadcast_mul(&Tensor::from_vec(w, (1, h), &Device::Cpu)?)?.sum(1)?
        }
    })
}

/// The planning objective per plan `[B]`: [`cost`] on the latents, plus `agg_weight` times the
/// same cost after the aggregation head (the paper's L_spatial + 0.1·L_agg) when it is positive.
pub fn objective(dynamics: &dyn Dynamics, z: &Tensor, goal: &Tensor, kind: Cost, agg_weight: f32) -> Result<Tensor> {
    Objective::new(dynamics, goal, kind, agg_weight)?.of(z)
}

/// [`objective`] for fixed goals, built once per batch of plans: the goals' aggregated latents
/// are computed here, not at every iteration of the optimiser.
pub(super) struct Objective<'a> {
    kind: Cost,
    goal: Tensor,
    /// The model's per-dimension cost weights, if it has any.
    weights: Option<Tensor>,
    /// The head, the aggregated goals and the weight, when the weight is positive.
    agg: Option<(&'a AggHead, Tensor, f64)>,
}

impl<'a> Objective<'a> {
    pub(super) fn new(dynamics: &'a dyn Dynamics, goal: &Tensor, kind: Cost, agg_weight: f32) -> Result<Self> {
        use candle_core::Module;
        if !(agg_weight.is_finite() && agg_weight >= 0.0) {
            return Err(Error::InvalidArgument(format!("aggWeight must be a finite number ≥ 0, got {agg_weight}")));
        }
        let agg = if agg_weight == 0.0 {
            None
        } else {
            let head = dynamics.agg_head().ok_or_else(|| {
                Error::InvalidArgument(
                    "aggWeight needs a spatial-latent model (this one has no aggregation head)".into(),
                )
            })?;
            Some((head, head.forward(goal)?, f64::from(agg_weight)))
        };
        let d = goal.dim(D::Minus1)?;
        let weights = match dynamics.cost_weights() {
            Some(w) if w.len() == d => Some(Tensor::from_vec(w, d, &Device::Cpu)?),
            Some(w) => return Err(Error::InvalidArgument(format!("{} cost weights for a {d}-d latent", w.len()))),
            None => None,
        };
        Ok(Objective { kind, goal: goal.clone(), weights, agg })
    }

    /// The objective of latents `[B, H + 1, D]`.
    pub(super) fn of(&self, z: &Tensor) -> Result<Tensor> {
        use candle_core::Module;
        let base = cost_with(z, &self.goal, self.kind, self.weights.as_ref())?;
        match &self.agg {
            None => Ok(base),
            Some((head, goal, w)) => Ok((base + (cost(&head.forward(z)?, goal, self.kind)? * *w)?)?),
        }
    }
}

#[cfg(test)]
mod tests {
    use candle_core::DType;

    use super::*;

    #[test]
    fn the_staged_cost_is_terminal_for_the_first_horizon_replans_then_weighted() {
        let at: Vec<Cost> = (0..7).map(|r| Cost::Staged.at_replan(r, 5)).collect();
        assert_eq!(at[..5], [Cost::Terminal; 5]);
        assert_eq!(at[5..], [Cost::Weighted; 2]);
        assert_eq!(Cost::Weighted.at_replan(0, 5), Cost::Weighted);
        assert_eq!(Cost::Terminal.at_replan(9, 5), Cost::Terminal);
        // Outside MPC the staged cost is the weighted one.
        let z = Tensor::from_vec(vec![0f32, 1.0, 3.0], (1, 3, 1), &Device::Cpu).unwrap();
        let g = Tensor::zeros((1, 1), DType::F32, &Device::Cpu).unwrap();
        let staged: Vec<f32> = cost(&z, &g, Cost::Staged).unwrap().to_vec1().unwrap();
        let weighted: Vec<f32> = cost(&z, &g, Cost::Weighted).unwrap().to_vec1().unwrap();
        assert_eq!(staged, weighted);
        assert!((weighted[0] - (1.0 / 3.0 + 9.0 * 2.0 / 3.0)).abs() < 1e-5, "{weighted:?}");
    }

    #[test]
    fn weighted_cost_weights_sum_to_one() {
        let z = Tensor::ones((1, 4, 2), DType::F32, &Device::Cpu).unwrap();
        let g = Tensor::zeros((1, 2), DType::F32, &Device::Cpu).unwrap();
        let c: Vec<f32> = cost(&z, &g, Cost::Weighted).unwrap().to_vec1().unwrap();
        assert!((c[0] - 1.0).abs() < 1e-6, "{c:?}");
    }
}
