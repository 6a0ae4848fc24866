//! The baseline planner: the cross-entropy method over the action chunks.

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};
use web_time::Instant;

use super::{base_plans, check_pair, finish, Bounds, Cost, Dynamics, Objective, Plans};
use crate::env::rng;
use crate::{Error, Result};

/// Cross-entropy-method settings (defaults: the paper's baseline).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, rename_all = "camelCase")]
pub struct CemOptions {
    /// Model steps planned.
    pub horizon: usize,
    /// Candidate sequences per iteration.
    pub samples: usize,
    /// Elites refitted per iteration.
    pub elites: usize,
    /// Iterations.
    pub iterations: usize,
    /// Initial standard deviation (normalised units).
    pub init_std: f32,
    /// Objective.
    pub cost: Cost,
    /// Sampling seed.
    pub seed: u64,
    /// Keep the mean sequence of every iteration.
    pub record_iterates: bool,
    /// Weight of the aggregated goal cost (see [`GdOptions::agg_weight`](super::GdOptions::agg_weight)).
    pub agg_weight: f32,
}

impl Default for CemOptions {
    fn default() -> Self {
        CemOptions {
            horizon: 5,
            samples: 200,
            elites: 30,
            iterations: 10,
            init_std: 1.0,
            cost: Cost::Terminal,
            seed: 0,
            record_iterates: false,
            agg_weight: 0.0,
        }
    }
}

/// Plans by the cross-entropy method: a diagonal Gaussian over the chunks, refitted to the best
/// `elites` of `samples` sequences for `iterations` rounds; all plans' samples are rolled out in
/// one batch. The result is the final mean.
pub fn cem(dynamics: &dyn Dynamics, z0: &Tensor, goal: &Tensor, bounds: &Bounds, opts: &CemOptions) -> Result<Plans> {
    cem_from(dynamics, z0, goal, bounds, opts, None)
}

/// [`cem`] with the Gaussian's starting mean given (`B × horizon × chunk_dim` normalised
/// values, clipped to `bounds`) instead of the zero action.
pub fn cem_from(
    dynamics: &dyn Dynamics,
    z0: &Tensor,
    goal: &Tensor,
    bounds: &Bounds,
    opts: &CemOptions,
    init: Option<&[f32]>,
) -> Result<Plans> {
    let start = Instant::now();
    let b = check_pair(dynamics, z0, goal, bounds, opts.horizon)?;
    let (c, h, n, k) = (dynamics.chunk_dim(), opts.horizon, opts.samples, opts.elites);
    if k == 0 || k > n || n > 100_000 || opts.iterations > 1000 || !(opts.init_std.is_finite() && opts.init_std > 0.0) {
        return Err(Error::InvalidArgument(format!(
            "need 0 < elites ≤ samples ≤ 100000, iterations ≤ 1000 and a positive init std (got {k}, {n}, {}, {})",
            opts.iterations, opts.init_std
        )));
    }
    let objective = Objective::new(dynamics, &goal.detach(), opts.cost, opts.agg_weight)?;
    let d = dynamics.latent_dim();
    let len = h * c;
    let mut mean: Vec<Vec<f32>> = base_plans(init, b, h, bounds)?.chunks(len).map(<[f32]>::to_vec).collect();
    let mut std: Vec<Vec<f32>> = vec![vec![opts.init_std; len]; b];
    let mut r = rng::rng(opts.seed);
    let z0_rep = z0.detach().unsqueeze(1)?.broadcast_as((b, n, d))?.reshape((b * n, d))?;
    let goal_rep = goal.detach().unsqueeze(1)?.broadcast_as((b, n, d))?.reshape((b * n, d))?;
    let objective_rep = Objective::new(dynamics, &goal_rep, opts.cost, opts.agg_weight)?;
    let (mut losses, mut iterates) = (Vec::with_capacity(opts.iterations + 1), Vec::new());
    for _ in 0..opts.iterations {
        if opts.record_iterates {
            iterates.push(mean.clone());
        }
        let mut samples = vec![0f32; b * n * len];
        for p in 0..b {
            for s in 0..n {
                for i in 0..len {
                    let x = mean[p][i] + std[p][i] * rng::normal(&mut r) as f32;
                    samples[(p * n + s) * len + i] = x.clamp(bounds.low[i % c], bounds.high[i % c]);
                }
            }
        }
        let chunks = Tensor::from_vec(samples.clone(), (b * n, h, c), &Device::Cpu)?;
        let costs: Vec<f32> = objective_rep.of(&dynamics.rollout(&z0_rep, &chunks)?)?.to_vec1()?;
        let mut best = vec![0f32; b];
        for p in 0..b {
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by(|&x, &y| costs[p * n + x].total_cmp(&costs[p * n + y]));
            best[p] = costs[p * n + order[0]];
            for i in 0..len {
                let vals = order[..k].iter().map(|&s| samples[(p * n + s) * len + i]);
                let m = vals.clone().sum::<f32>() / k as f32;
                let var = vals.map(|v| (v - m) * (v - m)).sum::<f32>() / k as f32;
                mean[p][i] = m;
                std[p][i] = var.sqrt().max(1e-3);
            }
        }
        losses.push(best);
    }
    if opts.record_iterates {
        iterates.push(mean.clone());
    }
    let chunks = Tensor::from_vec(mean.concat(), (b, h, c), &Device::Cpu)?;
    finish(dynamics, &z0.detach(), &chunks, &objective, losses, iterates, start)
}
