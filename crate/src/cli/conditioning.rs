//! `conditioning`: the planning Jacobian's effective condition number at the start of GD, per
//! model, over the evaluation pairs' starts.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use straightedge::env::{self, EnvKind};
use straightedge::eval::{self, sim, EVAL_SALT};
use straightedge::plan::{self, Bounds};

use super::{load, model_paths};

/// `conditioning`'s arguments.
#[derive(Args)]
pub struct ConditioningArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Comma-separated weights files (default: the shipped straight and plain).
    #[arg(long)]
    models: Option<String>,
    /// Evaluation pairs to average over (their starts are the linearisation points).
    #[arg(long, default_value_t = 50)]
    episodes: usize,
    /// Seed of the evaluation pairs.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Folder of the shipped weights.
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
}

impl ConditioningArgs {
    /// Computes κ at every pair's start for each model; prints the summaries (JSON with --json).
    pub fn run(self) -> Result<()> {
        let paths = model_paths(self.models.as_deref(), &self.weights, self.env)?;
        let pairs = eval::pairs(self.env, self.seed, self.episodes, EVAL_SALT)?;
        let sim = env::make(self.env);
        let mut models = Vec::new();
        for p in &paths {
            let m = load(p, self.env)?;
            let bounds = Bounds::for_model(&m.model, &sim.action_space());
            let mut logs = Vec::new();
            let mut ranks = Vec::new();
            let mut reach_logs = Vec::new();
            for pair in &pairs {
                let z0 = sim::observe(&m.model, sim.as_ref(), &[&pair.start])?;
                let reach = self.env.pose(&pair.start).len();
                let c = plan::conditioning::at_start(&m.model, &z0, &bounds.zero, 5, reach)?;
                logs.push(c.condition.log10());
                reach_logs.push(c.reachable_condition.log10());
                ranks.push(c.rank as f64);
            }
            let (reach_mean, reach_std) = eval::mean_std(&reach_logs);
            let mut sorted_reach = reach_logs.clone();
            sorted_reach.sort_by(f64::total_cmp);
            let reach_median = 10f64.powf(sorted_reach[sorted_reach.len() / 2]);
            let (mean_log, std_log) = eval::mean_std(&logs);
            let mut sorted = logs.clone();
            sorted.sort_by(f64::total_cmp);
            let median = 10f64.powf(sorted[sorted.len() / 2]);
            let rank_mean = eval::mean_std(&ranks).0;
            eprintln!(
                "{}: median κ over the reachable directions {reach_median:.3e} (log10 mean {reach_mean:.2} ± \
                 {reach_std:.2}); over every resolved direction {median:.3e} (log10 mean {mean_log:.2} ± \
                 {std_log:.2}), mean rank {rank_mean:.1}",
                m.name,
            );
            models.push(serde_json::json!({
                "model": m.name,
                "variant": m.variant,
                "condition_median": median,
                "reachable_condition_median": reach_median,
                "log10_reachable_condition_mean": reach_mean,
                "log10_reachable_condition_std": reach_std,
                "log10_condition_mean": mean_log,
                "log10_condition_std": std_log,
                "rank_mean": rank_mean,
            }));
        }
        let out = serde_json::json!({
            "env": self.env.name(), "episodes": self.episodes, "seed": self.seed, "horizon": 5,
            "rank_tolerance": plan::conditioning::RANK_TOLERANCE, "models": models,
        });
        if self.json {
            println!("{out}");
        }
        Ok(())
    }
}
