//! The paper's planner: gradient descent on the action chunks through the model's rollout.

use candle_core::{Device, Tensor, Var};
use candle_nn::optim::{AdamW, Optimizer, ParamsAdamW};
use serde::{Deserialize, Serialize};
use web_time::Instant;

use super::{base_plans, check_pair, finish, rows, Bounds, Cost, Dynamics, Objective, Plans};
use crate::env::rng;
use crate::{Error, Result};

/// Gradient-descent planner settings (defaults: the paper's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, rename_all = "camelCase")]
pub struct GdOptions {
    /// Model steps planned (each a frameskip chunk).
    pub horizon: usize,
    /// Adam steps.
    pub steps: usize,
    /// Initial learning rate, cosine-annealed to 0.
    pub lr: f64,
    /// Objective.
    pub cost: Cost,
    /// Keep the action sequence of every iteration (the UI scrubs through them).
    pub record_iterates: bool,
    /// Return the iterate of lowest cost seen (the initialisation included) instead of the last
    /// one: the first Adam steps at lr 0.1 can overshoot a goal that the zero plan nearly
    /// reaches, and cosine decay does not always bring the plan back.
    pub keep_best: bool,
    /// Weight w of the aggregated goal cost added to the latent one (spatial models only): the
    /// paper's combined cost L_spatial + w·L_agg (it uses w = 0.1); 0 = the latent cost alone.
    pub agg_weight: f32,
    /// Optimisations per plan, run in one batch: the first from the zero action (the paper's
    /// GD is `restarts = 1`), the others from the zero action plus Gaussian noise of
    /// `restart_std` (normalised units, clipped to the bounds); the plan is the one whose
    /// result costs least. Restarts escape the local minima a single descent stops in.
    pub restarts: usize,
    /// Standard deviation of the restarts' initial noise (normalised units).
    pub restart_std: f32,
    /// Seed of the restarts' initial noise.
    pub seed: u64,
}

impl Default for GdOptions {
    fn default() -> Self {
        GdOptions {
            horizon: 5,
            steps: 100,
            lr: 0.1,
            cost: Cost::Terminal,
            record_iterates: false,
            keep_best: false,
            agg_weight: 0.0,
            restarts: 1,
            restart_std: 1.0,
            seed: 0,
        }
    }
}

/// Plans by gradient descent: the action chunks `[B, H, C]` are the only variable, Adam with a
/// cosine-annealed learning rate from the normalised zero action, clipped to `bounds` after each
/// step. The plans are independent (the summed cost separates, and Adam is element-wise), so
/// batching changes nothing but speed. With `restarts` R > 1 every plan is optimised R times in
/// the same batch (see [`GdOptions::restarts`]) and keeps the cheapest result, its losses and
/// its iterates.
pub fn gd(dynamics: &dyn Dynamics, z0: &Tensor, goal: &Tensor, bounds: &Bounds, opts: &GdOptions) -> Result<Plans> {
    gd_from(dynamics, z0, goal, bounds, opts, None)
}

/// [`gd`] from a given initialisation instead of the zero action: `init` holds every plan's
/// chunks, normalised (`B × horizon × chunk_dim` values, clipped to `bounds`); restarts add
/// their noise around it. MPC warm-starts this way from the previous plan, shifted.
pub fn gd_from(
    dynamics: &dyn Dynamics,
    z0: &Tensor,
    goal: &Tensor,
    bounds: &Bounds,
    opts: &GdOptions,
    init: Option<&[f32]>,
) -> Result<Plans> {
    let start = Instant::now();
    let b = check_pair(dynamics, z0, goal, bounds, opts.horizon)?;
    let c = dynamics.chunk_dim();
    let base = base_plans(init, b, opts.horizon, bounds)?;
    if opts.steps > 10_000 || !(opts.lr.is_finite() && opts.lr > 0.0) {
        return Err(Error::InvalidArgument(format!(
            "steps must be ≤ 10000 and lr a positive number (got {}, {})",
            opts.steps, opts.lr
        )));
    }
    let r = opts.restarts;
    if r == 0 || r > 256 || !(opts.restart_std.is_finite() && opts.restart_std >= 0.0) {
        return Err(Error::InvalidArgument(format!(
            "restarts must be 1..=256 and restartStd a finite number ≥ 0 (got {r}, {})",
            opts.restart_std
        )));
    }
    let (lo, hi) = bounds.tensors()?;
    let (z0, goal) = (z0.detach(), goal.detach());
    let d = z0.dim(1)?;
    // Row p·R + k is plan p's k-th start; k = 0 is the zero plan (or the given initialisation).
    let repeat = |t: &Tensor| -> Result<Tensor> { Ok(t.unsqueeze(1)?.broadcast_as((b, r, d))?.reshape((b * r, d))?) };
    let (z0_rep, goal_rep) = if r == 1 { (z0.clone(), goal.clone()) } else { (repeat(&z0)?, repeat(&goal)?) };
    let objective = Objective::new(dynamics, &goal_rep, opts.cost, opts.agg_weight)?;
    // The chosen plans are scored against the goals once more; without restarts the batch's
    // objective is that one already.
    let per_plan = if r == 1 { None } else { Some(Objective::new(dynamics, &goal, opts.cost, opts.agg_weight)?) };
    let len = opts.horizon * c;
    let mut noise = rng::rng(opts.seed);
    let init: Vec<f32> = (0..b * r)
        .flat_map(|row| (0..len).map(move |i| (row, i)))
        .map(|(row, i)| {
            let centre = base[(row / r) * len + i];
            if row % r == 0 {
                centre
            } else {
                (centre + opts.restart_std * rng::normal(&mut noise) as f32)
                    .clamp(bounds.low[i % c], bounds.high[i % c])
            }
        })
        .collect();
    let var = Var::from_tensor(&Tensor::from_vec(init, (b * r, opts.horizon, c), &Device::Cpu)?)?;
    let params = ParamsAdamW { lr: opts.lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 };
    let mut adam = AdamW::new(vec![var.clone()], params)?;
    let (mut losses, mut iterates) = (Vec::with_capacity(opts.steps + 1), Vec::new());
    let mut best: Vec<(f32, Vec<f32>)> = vec![(f32::INFINITY, Vec::new()); b * r];
    for it in 0..=opts.steps {
        let z = dynamics.rollout(&z0_rep, var.as_tensor())?;
        let per = objective.of(&z)?;
        let values: Vec<f32> = per.to_vec1()?;
        // The iterate leaves the tensor only when something keeps it: the best-so-far, the
        // recording, or the last one (the default), not on every step of the plan.
        let last = it == opts.steps;
        if opts.keep_best || opts.record_iterates || last {
            let current = rows(var.as_tensor())?;
            for (p, &v) in values.iter().enumerate() {
                if (opts.keep_best && v < best[p].0) || (last && !opts.keep_best) {
                    best[p] = (v, current[p].clone());
                }
            }
            if opts.record_iterates {
                iterates.push(current);
            }
        }
        if it == opts.steps {
            break;
        }
        losses.push(values);
        adam.set_learning_rate(0.5 * opts.lr * (1.0 + (std::f64::consts::PI * it as f64 / opts.steps as f64).cos()));
        adam.backward_step(&per.sum_all()?)?;
        var.set(&var.as_tensor().broadcast_maximum(&lo)?.broadcast_minimum(&hi)?)?;
    }
    // Each plan keeps its cheapest start (ties: the earliest, so R = 1 is the plain descent).
    let chosen: Vec<usize> =
        (0..b).map(|p| (p * r..(p + 1) * r).fold(p * r, |m, k| if best[k].0 < best[m].0 { k } else { m })).collect();
    let pick = |v: &Vec<Vec<f32>>| chosen.iter().map(|&k| v[k].clone()).collect::<Vec<_>>();
    let losses = losses.iter().map(|l| chosen.iter().map(|&k| l[k]).collect()).collect();
    let iterates = iterates.iter().map(pick).collect();
    let flat: Vec<f32> = chosen.iter().flat_map(|&k| best[k].1.iter().copied()).collect();
    let chunks = Tensor::from_vec(flat, (b, opts.horizon, c), &Device::Cpu)?;
    finish(dynamics, &z0, &chunks, per_plan.as_ref().unwrap_or(&objective), losses, iterates, start)
}
