//! Latent planners: gradient descent on the action sequence through the predictor (the paper's
//! planner, [`gd`]) and the cross-entropy method (the baseline, [`cem`]), both batched over
//! independent plans, on the objective of [`cost`]. What a plan does in a true simulator is
//! [`crate::eval::sim`]'s.
//!
//! Actions are planned in the model's normalised units as chunks of `frameskip × action_dim`
//! values (one chunk per model step); [`Bounds`] maps the env's action box into those units.

mod cem;
pub mod conditioning;
mod cost;
pub mod fast;
mod gd;
pub mod landscape;
mod linear;
mod options;

pub use cem::{cem, cem_from, CemOptions};
use cost::Objective;
pub use cost::{cost, cost_with, objective, Cost};
pub use gd::{gd, gd_from, GdOptions};
pub use linear::LinearDynamics;
pub use options::{PlanOptions, PlannerKind};

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};
use web_time::Instant;

use crate::env::ActionSpace;
use crate::model::{AggHead, WorldModel};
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

/// Checks a batch of plans' inputs (latents of the model's size, finite, bounds of its chunk, a
/// horizon in 1..=64): the number of plans.
fn check_pair(dynamics: &dyn Dynamics, z0: &Tensor, goal: &Tensor, bounds: &Bounds, horizon: usize) -> Result<usize> {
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
    let c = dynamics.chunk_dim();
    if bounds.zero.len() != c {
        return Err(Error::InvalidArgument(format!(
            "bounds are for chunks of {}, the model's are {c}",
            bounds.zero.len()
        )));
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

    /// This planner without recording its iterates.
    pub fn unrecorded(&self) -> Planner {
        match self {
            Planner::Gd(o) => Planner::Gd(GdOptions { record_iterates: false, ..o.clone() }),
            Planner::Cem(o) => Planner::Cem(CemOptions { record_iterates: false, ..o.clone() }),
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
