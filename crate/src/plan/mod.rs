//! Latent planners: gradient descent on the action sequence through the predictor (the paper's
//! planner) and the cross-entropy method (the baseline), both batched over independent plans,
//! plus the glue to observe and execute in a true simulator.
//!
//! Actions are planned in the model's normalised units as chunks of `frameskip × action_dim`
//! values (one chunk per model step); [`Bounds`] maps the env's action box into those units.

pub mod conditioning;
pub mod fast;
pub mod landscape;
mod linear;
mod options;

pub use linear::LinearDynamics;
pub use options::{PlanOptions, PlannerKind};

use candle_core::{DType, Device, Tensor, Var, D};
use candle_nn::optim::{AdamW, Optimizer, ParamsAdamW};
use serde::{Deserialize, Serialize};
use web_time::Instant;

use crate::env::{render, rng, ActionSpace, EnvKind, Environment};
use crate::model::{AggHead, WorldModel, ENCODE_BATCH};
use crate::{Error, Result};

/// What a planner needs of a world model: an autoregressive latent rollout.
pub trait Dynamics {
    /// Size of a latent.
    fn latent_dim(&self) -> usize;
    /// Size of one (normalised) action chunk.
    fn chunk_dim(&self) -> usize;
    /// From `z0` `[B, D]` under chunks `[B, H, C]` → latents `[B, H + 1, D]` (z0 first).
    fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> Result<Tensor>;
    /// The aggregation head of spatial latents (for the combined cost), if there is one.
    fn agg_head(&self) -> Option<&AggHead> {
        None
    }
    /// Per-dimension weights of the goal cost (see [`Config::cost_weights`]); `None`: one mean
    /// over every dimension.
    ///
    /// [`Config::cost_weights`]: crate::model::Config::cost_weights
    fn cost_weights(&self) -> Option<Vec<f32>>;
    /// Dynamics over the chunks after the first, for rollouts from `z0` `[B, D]` whose first
    /// chunks are fixed to `first` `[B, 1, C]` (the action-space landscape), or `None` where
    /// there is no quicker way than prepending `first` to every rollout. Their rollouts must
    /// start from `z0`, and give no gradient for it.
    fn fixing_first(&self, _z0: &Tensor, _first: &Tensor) -> Result<Option<Box<dyn Dynamics + '_>>> {
        Ok(None)
    }
}

impl Dynamics for WorldModel {
    fn latent_dim(&self) -> usize {
        self.cfg.latent_dim
    }
    fn chunk_dim(&self) -> usize {
        self.cfg.chunk_dim()
    }
    fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        WorldModel::rollout(self, z0, chunks)
    }
    fn agg_head(&self) -> Option<&AggHead> {
        self.encoder.agg_head()
    }
    fn cost_weights(&self) -> Option<Vec<f32>> {
        self.cfg.cost_weights()
    }
}

/// The box of one action chunk in normalised units, and the normalised zero action (the GD
/// initialisation and the CEM starting mean).
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    /// Lower bound per chunk component.
    pub low: Vec<f32>,
    /// Upper bound per chunk component.
    pub high: Vec<f32>,
    /// The raw zero action, normalised.
    pub zero: Vec<f32>,
}

impl Bounds {
    /// The env's action box in a model's normalised chunk units.
    pub fn for_model(model: &WorldModel, space: &ActionSpace) -> Self {
        let (fs, d) = (model.cfg.frameskip, model.cfg.action_dim);
        let norm = |v: &dyn Fn(usize) -> f32| -> Vec<f32> {
            let raw: Vec<f32> = (0..fs * d).map(|i| v(i % d)).collect();
            model.normalize_actions(&raw)
        };
        Bounds { low: norm(&|k| space.low[k]), high: norm(&|k| space.high[k]), zero: norm(&|_| 0.0) }
    }

    /// No bounds (a toy model): zero initialisation.
    pub fn unbounded(chunk_dim: usize) -> Self {
        Bounds {
            low: vec![f32::NEG_INFINITY; chunk_dim],
            high: vec![f32::INFINITY; chunk_dim],
            zero: vec![0.0; chunk_dim],
        }
    }

    fn tensors(&self) -> Result<(Tensor, Tensor)> {
        let c = self.low.len();
        let clamp = |v: &[f32]| v.iter().map(|x| x.clamp(-1e30, 1e30)).collect::<Vec<_>>();
        Ok((
            Tensor::from_vec(clamp(&self.low), (1, 1, c), &Device::Cpu)?,
            Tensor::from_vec(clamp(&self.high), (1, 1, c), &Device::Cpu)?,
        ))
    }
}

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
    /// Weight of the aggregated goal cost (see [`GdOptions::agg_weight`]).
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

/// One plan's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Plan {
    /// The planned chunks, normalised (`horizon × chunk_dim`).
    pub chunks: Vec<f32>,
    /// Cost of the iterate before each update, then of the result (`steps + 1` values; for CEM
    /// the best sample's cost per iteration, then the result's).
    pub losses: Vec<f32>,
    /// Normalised chunks of every iterate (the initialisation first), when recorded.
    pub iterates: Vec<Vec<f32>>,
    /// Latents predicted under the result (`(horizon + 1) × latent_dim`, z0 first).
    pub predicted: Vec<f32>,
    /// Cost of the result.
    pub final_loss: f32,
}

/// Several independent plans optimised together, and the wall time they took.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plans {
    /// One per start/goal pair.
    pub plans: Vec<Plan>,
    /// Wall time of the whole batch (ms).
    pub ms: f64,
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
struct Objective<'a> {
    kind: Cost,
    goal: Tensor,
    /// The model's per-dimension cost weights, if it has any.
    weights: Option<Tensor>,
    /// The head, the aggregated goals and the weight, when the weight is positive.
    agg: Option<(&'a AggHead, Tensor, f64)>,
}

impl<'a> Objective<'a> {
    fn new(dynamics: &'a dyn Dynamics, goal: &Tensor, kind: Cost, agg_weight: f32) -> Result<Self> {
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
    fn of(&self, z: &Tensor) -> Result<Tensor> {
        use candle_core::Module;
        let base = cost_with(z, &self.goal, self.kind, self.weights.as_ref())?;
        match &self.agg {
            None => Ok(base),
            Some((head, goal, w)) => Ok((base + (cost(&head.forward(z)?, goal, self.kind)? * *w)?)?),
        }
    }
}

fn check_pair(dynamics: &dyn Dynamics, z0: &Tensor, goal: &Tensor, horizon: usize) -> Result<usize> {
    let (b, d) = z0.dims2()?;
    if goal.dims2()? != (b, d) || d != dynamics.latent_dim() {
        return Err(Error::InvalidArgument(format!(
            "start latents {:?} and goal latents {:?} must both be [plans, {}]",
            z0.dims(),
            goal.dims(),
            dynamics.latent_dim()
        )));
    }
    if b == 0 {
        return Err(Error::InvalidArgument("no plans requested".into()));
    }
    if horizon == 0 || horizon > 64 {
        return Err(Error::InvalidArgument(format!("horizon must be 1..=64 model steps, got {horizon}")));
    }
    for (what, t) in [("start", z0), ("goal", goal)] {
        if t.flatten_all()?.to_vec1::<f32>()?.iter().any(|v| !v.is_finite()) {
            return Err(Error::InvalidArgument(format!("the {what} latent has a NaN or infinite value")));
        }
    }
    Ok(b)
}

fn rows(t: &Tensor) -> Result<Vec<Vec<f32>>> {
    let b = t.dim(0)?;
    let flat: Vec<f32> = t.flatten_all()?.to_vec1()?;
    let n = flat.len() / b.max(1);
    Ok(flat.chunks(n.max(1)).map(<[f32]>::to_vec).collect())
}

fn finish(
    dynamics: &dyn Dynamics,
    z0: &Tensor,
    chunks: &Tensor,
    objective: &Objective,
    mut losses: Vec<Vec<f32>>,
    iterates: Vec<Vec<Vec<f32>>>,
    start: Instant,
) -> Result<Plans> {
    let z = dynamics.rollout(z0, chunks)?;
    let last: Vec<f32> = objective.of(&z)?.to_vec1()?;
    losses.push(last.clone());
    let (chunk_rows, z_rows) = (rows(chunks)?, rows(&z)?);
    let plans = (0..chunk_rows.len())
        .map(|p| Plan {
            chunks: chunk_rows[p].clone(),
            losses: losses.iter().map(|l| l[p]).collect(),
            iterates: iterates.iter().map(|it| it[p].clone()).collect(),
            predicted: z_rows[p].clone(),
            final_loss: last[p],
        })
        .collect();
    Ok(Plans { plans, ms: start.elapsed().as_secs_f64() * 1e3 })
}

/// The plans' starting chunks, flat (`B × horizon × chunk_dim`): `init` clipped to the bounds,
/// or the normalised zero action.
fn base_plans(init: Option<&[f32]>, b: usize, horizon: usize, bounds: &Bounds) -> Result<Vec<f32>> {
    let c = bounds.zero.len();
    match init {
        None => Ok((0..b * horizon * c).map(|i| bounds.zero[i % c]).collect()),
        Some(v) if v.len() != b * horizon * c => {
            Err(Error::InvalidArgument(format!("an initial plan needs {b} × {horizon} × {c} values, got {}", v.len())))
        }
        Some(v) if v.iter().any(|x| !x.is_finite()) => {
            Err(Error::InvalidArgument("the initial plan has a NaN or infinite value".into()))
        }
        Some(v) => Ok(v.iter().enumerate().map(|(i, x)| x.clamp(bounds.low[i % c], bounds.high[i % c])).collect()),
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
    let b = check_pair(dynamics, z0, goal, opts.horizon)?;
    let c = dynamics.chunk_dim();
    if bounds.zero.len() != c {
        return Err(Error::InvalidArgument(format!(
            "bounds are for chunks of {}, the model's are {c}",
            bounds.zero.len()
        )));
    }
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
    let b = check_pair(dynamics, z0, goal, opts.horizon)?;
    let (c, h, n, k) = (dynamics.chunk_dim(), opts.horizon, opts.samples, opts.elites);
    if bounds.zero.len() != c {
        return Err(Error::InvalidArgument(format!(
            "bounds are for chunks of {}, the model's are {c}",
            bounds.zero.len()
        )));
    }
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

/// Which planner, with its settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "planner", rename_all = "lowercase")]
pub enum Planner {
    /// Gradient descent.
    Gd(GdOptions),
    /// Cross-entropy method.
    Cem(CemOptions),
}

impl Planner {
    /// Runs this planner.
    pub fn plan(&self, dynamics: &dyn Dynamics, z0: &Tensor, goal: &Tensor, bounds: &Bounds) -> Result<Plans> {
        self.plan_from(dynamics, z0, goal, bounds, None)
    }

    /// Runs this planner from given initial chunks (see [`gd_from`], [`cem_from`]).
    pub fn plan_from(
        &self,
        dynamics: &dyn Dynamics,
        z0: &Tensor,
        goal: &Tensor,
        bounds: &Bounds,
        init: Option<&[f32]>,
    ) -> Result<Plans> {
        match self {
            Planner::Gd(o) => gd_from(dynamics, z0, goal, bounds, o, init),
            Planner::Cem(o) => cem_from(dynamics, z0, goal, bounds, o, init),
        }
    }

    /// The planning horizon (model steps).
    pub fn horizon(&self) -> usize {
        match self {
            Planner::Gd(o) => o.horizon,
            Planner::Cem(o) => o.horizon,
        }
    }

    /// This planner with another objective.
    pub fn with_cost(&self, cost: Cost) -> Planner {
        match self {
            Planner::Gd(o) => Planner::Gd(GdOptions { cost, ..o.clone() }),
            Planner::Cem(o) => Planner::Cem(CemOptions { cost, ..o.clone() }),
        }
    }

    /// The objective's cost kind and aggregation weight.
    pub fn objective(&self) -> (Cost, f32) {
        match self {
            Planner::Gd(o) => (o.cost, o.agg_weight),
            Planner::Cem(o) => (o.cost, o.agg_weight),
        }
    }

    /// The short name (`gd` / `cem`).
    pub fn name(&self) -> &'static str {
        match self {
            Planner::Gd(_) => "gd",
            Planner::Cem(_) => "cem",
        }
    }
}

/// Encodes simulator states as the model sees them (rendered at its image size): `[n, D]`.
pub fn observe(model: &WorldModel, env: &dyn Environment, states: &[&[f32]]) -> Result<Tensor> {
    let s = model.cfg.image_size;
    if states.is_empty() {
        return Err(Error::InvalidArgument("no states to encode".into()));
    }
    // Rendered and encoded a batch at a time, so a heatmap grid's frames are never all in memory.
    let mut parts = Vec::with_capacity(states.len().div_ceil(ENCODE_BATCH));
    for batch in states.chunks(ENCODE_BATCH) {
        let mut rgb = Vec::with_capacity(batch.len() * s * s * 3);
        for st in batch {
            crate::env::check_state_shape(env.state_names(), st)?;
            rgb.extend(render::rgba_to_rgb(&env.render_state(st, s)));
        }
        parts.push(model.encode_rgb(&rgb, &model.proprio_of(batch), batch.len())?);
    }
    Ok(Tensor::cat(&parts, 0)?.to_dtype(DType::F32)?)
}

/// A plan's chunks as raw env actions (`horizon · frameskip` actions).
pub fn raw_actions(model: &WorldModel, chunks: &[f32]) -> Vec<[f32; 2]> {
    model.denormalize_actions(chunks).chunks_exact(2).map(|a| [a[0], a[1]]).collect()
}

/// Executes raw actions in the simulator from `start`: the `n + 1` states visited.
pub fn execute(env: &mut dyn Environment, start: &[f32], actions: &[[f32; 2]]) -> Result<Vec<Vec<f32>>> {
    env.set_state(start)?;
    let mut states = vec![env.state()];
    for &a in actions {
        states.push(env.step(a)?.state);
    }
    Ok(states)
}

#[cfg(test)]
mod tests {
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
