//! `bench`: medians of the planning and encoding cases of every shipped model, after warm-up
//! (native; `scripts/bench-wasm.mjs` times the same cases in wasm).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use straightedge::env::{self, EnvKind};
use straightedge::eval::{heatmap, sim, EVAL_SALT};
use straightedge::plan::{self, Bounds, CemOptions, GdOptions, Planner};
use web_time::Instant;

use super::{default_models, load};

/// `bench`'s arguments.
#[derive(Args)]
pub struct BenchArgs {
    /// Folder of the shipped weights.
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
    /// Repetitions per case at least (after one warm-up); cheap cases repeat until they have
    /// been timed for 1 s (at most 200 times), since single readings swing by up to 2×.
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// A case's timed runs go on until they add up to this much (unless `MAX_REPS` come first).
const MIN_TIMED_MS: f64 = 1000.0;
const MAX_REPS: usize = 200;

fn median_ms(reps: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    f()?;
    let mut v = Vec::with_capacity(reps);
    let mut timed = 0.0;
    while v.len() < reps.max(1) || (timed < MIN_TIMED_MS && v.len() < MAX_REPS) {
        let t = Instant::now();
        f()?;
        v.push(t.elapsed().as_secs_f64() * 1e3);
        timed += v[v.len() - 1];
    }
    v.sort_by(f64::total_cmp);
    Ok(v[v.len() / 2])
}

impl BenchArgs {
    /// Times every case of every shipped model and prints the medians.
    pub fn run(self) -> Result<()> {
        let mut cases = Vec::new();
        for env in EnvKind::ALL {
            for path in default_models(&self.weights, env) {
                let m = load(&path, env)?;
                let mut sim = env::make(env);
                // The same pair as scripts/bench-wasm.mjs (a JS seed must be below 2^53).
                let pair = sim.sample_start_goal(EVAL_SALT % ((1 << 53) - 1))?;
                let bounds = Bounds::for_model(&m.model, &sim.action_space());
                let z0 = sim::observe(&m.model, sim.as_ref(), &[&pair.start])?;
                let zg = sim::observe(&m.model, sim.as_ref(), &[&pair.goal])?;
                let gd = Planner::Gd(GdOptions::default());
                let cem = Planner::Cem(CemOptions::default());
                let mut push = |case: &str, ms: f64| {
                    eprintln!("{:<40} {ms:>10.2} ms", format!("{}/{case}", m.name));
                    cases.push(serde_json::json!({"name": format!("{}/{case}", m.name), "median_ms": ms}));
                };
                push(
                    "encode_frame",
                    median_ms(self.reps, || Ok(sim::observe(&m.model, sim.as_ref(), &[&pair.start]).map(|_| ())?))?,
                );
                let fast = plan::fast::FastRollout::new(&m.model)?;
                push("gd_plan", median_ms(self.reps, || Ok(gd.plan(&fast, &z0, &zg, &bounds).map(|_| ())?))?);
                push(
                    "gd_plan_reference",
                    median_ms(self.reps, || Ok(gd.plan(&m.model, &z0, &zg, &bounds).map(|_| ())?))?,
                );
                let (z64, g64) = (z0.repeat((64, 1))?, zg.repeat((64, 1))?);
                push(
                    "gd_plan_batched_64_per_plan",
                    median_ms(self.reps, || Ok(gd.plan(&fast, &z64, &g64, &bounds).map(|_| ())?))? / 64.0,
                );
                push("cem_plan", median_ms(self.reps, || Ok(cem.plan(&fast, &z0, &zg, &bounds).map(|_| ())?))?);
                push(
                    "cem_plan_reference",
                    median_ms(self.reps, || Ok(cem.plan(&m.model, &z0, &zg, &bounds).map(|_| ())?))?,
                );
                let context = sim.reset(0);
                let mut emb = None;
                push(
                    "grid_encode",
                    median_ms(self.reps.min(3), || {
                        emb = Some(heatmap::GridEmbedding::new(&m.model, sim.as_ref(), &context)?);
                        Ok(())
                    })?,
                );
                let emb = emb.context("grid")?;
                let goal = sim.place_agent(&context, pair.goal[0], pair.goal[1]).unwrap_or_else(|_| pair.goal.clone());
                push(
                    "heatmap_new_goal",
                    median_ms(self.reps, || Ok(heatmap::heatmap(&m.model, sim.as_ref(), &emb, &goal).map(|_| ())?))?,
                );
            }
        }
        // The thread count candle's matmuls use (main.rs's `set_threads`).
        let out =
            serde_json::json!({"target": "native", "threads": candle_core::utils::get_num_threads(), "cases": cases});
        if self.json {
            println!("{out}");
        }
        Ok(())
    }
}
