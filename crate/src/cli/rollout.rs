//! `rollout`: how far each model's open-loop rollout lands from the encodings of the simulator's
//! frames, per model step, on held-out trajectories (relative to "the latent stays put").

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use straightedge::env::{self, EnvKind};
use straightedge::eval;

use super::{load, model_paths};

/// `rollout`'s arguments.
#[derive(Args)]
pub struct RolloutArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Comma-separated weights files (default: the shipped straight and plain).
    #[arg(long)]
    models: Option<String>,
    /// Random trajectories (held out: their own salt), each started at rest.
    #[arg(long, default_value_t = 200)]
    trajectories: usize,
    /// Seed of the trajectories.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Model steps rolled out (a plan's horizon is 5).
    #[arg(long, default_value_t = 5)]
    horizon: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Folder of the shipped weights.
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
}

impl RolloutArgs {
    /// Rolls each model out on the held-out trajectories; prints the errors (JSON with --json).
    pub fn run(self) -> Result<()> {
        let paths = model_paths(self.models.as_deref(), &self.weights, self.env)?;
        let mut sim = env::make(self.env);
        let mut models = Vec::new();
        for p in &paths {
            let m = load(p, self.env)?;
            let r = eval::rollout::rollout_error(&m.model, sim.as_mut(), self.seed, self.trajectories, self.horizon)?;
            let ratios: Vec<String> = r.steps.iter().map(|s| format!("{:.2}", s.ratio)).collect();
            eprintln!(
                "{}: error / stay-put by step {} (other trajectories' actions: {:.2})",
                m.name,
                ratios.join(" "),
                r.shuffled_ratio
            );
            let mut v = serde_json::to_value(&r)?;
            v["model"] = m.name.into();
            v["variant"] = m.variant.into();
            models.push(v);
        }
        let out =
            serde_json::json!({"env": self.env.name(), "seed": self.seed, "horizon": self.horizon, "models": models});
        if self.json {
            println!("{out}");
        }
        Ok(())
    }
}
