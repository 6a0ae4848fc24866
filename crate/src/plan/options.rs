//! The planner's options as one type: the CLI flattens it (`clap::Args`, behind the `cli`
//! feature), the wasm API deserialises it from JS (camelCase, unknown fields refused), and the
//! front end reads its defaults from wasm. The defaults are the paper's GD and CEM settings.

use serde::{Deserialize, Serialize};

use super::{CemOptions, Cost, GdOptions, Planner};
use crate::{Error, Result};

/// Which planner.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum PlannerKind {
    /// Gradient descent through the predictor (the paper's planner).
    #[default]
    Gd,
    /// The cross-entropy method (the baseline).
    Cem,
}

/// Every planning setting a caller can give (see [`GdOptions`] and [`CemOptions`] for what each
/// does). Options of the other planner are ignored; the MPC ones (`budget`, `warm_start`) are
/// refused where no MPC runs ([`PlanOptions::refuse_mpc_options`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
#[serde(default, rename_all = "camelCase", deny_unknown_fields)]
pub struct PlanOptions {
    /// gd or cem.
    #[cfg_attr(feature = "cli", arg(long, value_enum, default_value_t = PlannerKind::Gd))]
    pub planner: PlannerKind,
    /// Model steps planned (each a frameskip chunk of actions).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = GdOptions::default().horizon))]
    pub horizon: usize,
    /// GD: Adam steps.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = GdOptions::default().steps))]
    pub steps: usize,
    /// GD: initial learning rate, cosine-annealed to 0 (the paper's 0.1).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = GdOptions::default().lr))]
    pub lr: f64,
    /// GD: return the lowest-cost iterate instead of the last one.
    #[cfg_attr(feature = "cli", arg(long))]
    pub keep_best: bool,
    /// GD: optimisations per plan, batched: the zero plan and R − 1 noisy starts; the cheapest
    /// result is executed (1 = the paper's GD).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = GdOptions::default().restarts))]
    pub restarts: usize,
    /// GD: standard deviation of the restarts' initial noise (normalised units).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = GdOptions::default().restart_std))]
    pub restart_std: f32,
    /// CEM: candidate sequences per iteration.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = CemOptions::default().samples))]
    pub samples: usize,
    /// CEM: elites refitted per iteration.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = CemOptions::default().elites))]
    pub elites: usize,
    /// CEM: iterations.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = CemOptions::default().iterations))]
    pub iterations: usize,
    /// CEM: initial standard deviation (normalised units).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = CemOptions::default().init_std))]
    pub init_std: f32,
    /// Weight of the aggregated goal cost for spatial models (the paper's L_spatial + 0.1·L_agg
    /// is 0.1); 0 = the latent cost alone.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = GdOptions::default().agg_weight))]
    pub agg_weight: f32,
    /// Seed of the restarts' noise (GD) or of the sampling (CEM).
    #[cfg_attr(feature = "cli", arg(long = "plan-seed", default_value_t = GdOptions::default().seed))]
    pub seed: u64,
    /// The objective (default: terminal for a plan; for MPC the paper's per env, see
    /// [`Cost::mpc_for`]).
    #[cfg_attr(feature = "cli", arg(long, value_enum))]
    pub cost: Option<Cost>,
    /// Keep every iteration's actions (the demo scrubs through them).
    #[cfg_attr(feature = "cli", arg(skip))]
    pub record_iterates: bool,
    /// MPC: replans an episode may make (default `eval::MPC_BUDGET`, the paper's 20).
    #[cfg_attr(feature = "cli", arg(long))]
    pub budget: Option<usize>,
    /// MPC: each replan starts from the previous plan without the chunk executed (default, the
    /// paper's code) or, with false, from the zero action. The CLI says it with `--mode`.
    #[cfg_attr(feature = "cli", arg(skip))]
    pub warm_start: Option<bool>,
}

impl Default for PlanOptions {
    fn default() -> Self {
        let (gd, cem) = (GdOptions::default(), CemOptions::default());
        PlanOptions {
            planner: PlannerKind::Gd,
            horizon: gd.horizon,
            steps: gd.steps,
            lr: gd.lr,
            keep_best: gd.keep_best,
            restarts: gd.restarts,
            restart_std: gd.restart_std,
            samples: cem.samples,
            elites: cem.elites,
            iterations: cem.iterations,
            init_std: cem.init_std,
            agg_weight: gd.agg_weight,
            seed: gd.seed,
            cost: None,
            record_iterates: false,
            budget: None,
            warm_start: None,
        }
    }
}

impl PlanOptions {
    /// The planner these options describe, with `default_cost` where no cost was given.
    pub fn planner(&self, default_cost: Cost) -> Planner {
        let cost = self.cost.unwrap_or(default_cost);
        match self.planner {
            PlannerKind::Gd => Planner::Gd(GdOptions {
                horizon: self.horizon,
                steps: self.steps,
                lr: self.lr,
                cost,
                record_iterates: self.record_iterates,
                keep_best: self.keep_best,
                agg_weight: self.agg_weight,
                restarts: self.restarts,
                restart_std: self.restart_std,
                seed: self.seed,
            }),
            PlannerKind::Cem => Planner::Cem(CemOptions {
                horizon: self.horizon,
                samples: self.samples,
                elites: self.elites,
                iterations: self.iterations,
                init_std: self.init_std,
                cost,
                seed: self.seed,
                record_iterates: self.record_iterates,
                agg_weight: self.agg_weight,
            }),
        }
    }

    /// `budget` and `warmStart` steer MPC's replanning; a single plan has neither, so `method`
    /// (a plan or a batch of plans) refuses them rather than ignore them.
    pub fn refuse_mpc_options(&self, method: &str) -> Result<()> {
        let name = if self.budget.is_some() {
            "budget"
        } else if self.warm_start.is_some() {
            "warmStart"
        } else {
            return Ok(());
        };
        Err(Error::InvalidArgument(format!("{method}: option {name} applies to mpc only")))
    }
}
