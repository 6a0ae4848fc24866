//! One evaluation: models planning the same pairs of one env with one planner and mode, seed
//! after seed: what `straightedge eval` prints and RESULTS.md is made of.

use serde::Serialize;

use super::paired::Paired;
use super::{mean_std, pairs_of, run_pairs, Mode, PairProtocol, SeedRun};
use crate::env::{EnvKind, StartGoal};
use crate::model::{weights, WorldModel};
use crate::plan::Planner;
use crate::Result;

/// A world model with the names an evaluation reports it under.
pub struct NamedModel {
    /// The model's name in results (a weights file's stem).
    pub name: String,
    /// straight / plain (from the file's training summary; `unknown` without one).
    pub variant: String,
    /// The model.
    pub model: WorldModel,
}

impl NamedModel {
    /// Loads the bytes of a weights file trained on `env`, named `name`.
    pub fn from_bytes(name: &str, bytes: &[u8], env: EnvKind) -> Result<NamedModel> {
        let model = weights::load(bytes, Some(env))?;
        let variant = weights::metadata_entry(bytes, "training")?
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|t| t.get("variant").and_then(|v| v.as_str()).map(str::to_string))
            .unwrap_or_else(|| "unknown".into());
        Ok(NamedModel { name: name.to_string(), variant, model })
    }
}

/// An evaluation's pairs: how many per seed, the seeds, their salt (evaluation or validation)
/// and how they are drawn.
#[derive(Clone, Copy)]
pub struct PairSet<'a> {
    /// Pairs per seed.
    pub episodes: usize,
    /// Seeds of the pairs.
    pub seeds: &'a [u64],
    /// [`EVAL_SALT`](super::EVAL_SALT) or [`VALIDATION_SALT`](super::VALIDATION_SALT).
    pub salt: u64,
    /// How they are drawn.
    pub protocol: PairProtocol,
}

/// One evaluation of models on one env with one planner and mode (`eval --json`).
#[derive(Serialize)]
pub struct Evaluation {
    /// The env.
    pub env: EnvKind,
    /// `gd` or `cem`.
    pub planner: &'static str,
    /// Open loop or MPC.
    pub mode: Mode,
    /// Pairs per seed.
    pub episodes: usize,
    /// Seeds of the pairs.
    pub seeds: Vec<u64>,
    /// The pairs' salt, in hex.
    pub pairs_salt: String,
    /// How the pairs were drawn.
    pub pairs_protocol: PairProtocol,
    /// Replans an MPC episode may make.
    pub mpc_budget_replans: usize,
    /// The pairs of each seed (left out of RESULTS.json: the seeds reproduce them).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub pairs: Vec<Vec<StartGoal>>,
    /// One entry per model.
    pub results: Vec<ModelResult>,
    /// With two models, the first against the second on the same episodes (`eval` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paired: Option<Paired>,
}

impl Evaluation {
    /// With two models, sets [`paired`](Evaluation::paired): the first against the second.
    pub fn pair_first_two(&mut self) -> Result<()> {
        if let [a, b] = &self.results[..] {
            self.paired = Some(Paired::of(&a.episodes(), &b.episodes())?);
        }
        Ok(())
    }
}

/// One model's success over the seeds of an [`Evaluation`].
#[derive(Serialize)]
pub struct ModelResult {
    /// File stem.
    pub model: String,
    /// straight / plain.
    pub variant: String,
    /// Mean success rate over the seeds.
    pub success_mean: f64,
    /// Its (population) standard deviation.
    pub success_std: f64,
    /// Mean over the seeds of the mean planning time per plan (ms).
    pub plan_ms_mean: f64,
    /// Each seed's run.
    pub per_seed: Vec<SeedRun>,
}

impl ModelResult {
    /// Every episode's success, seed after seed.
    pub fn episodes(&self) -> Vec<bool> {
        self.per_seed.iter().flat_map(|s| s.success.iter().copied()).collect()
    }
}

/// Evaluates `models` on `env`'s pairs of `set`; `on_seed` hears of each model's seed as it
/// finishes (the model's name, the seed, its run). `paired` is left for the caller
/// ([`Evaluation::pair_first_two`]).
pub fn evaluate(
    env: EnvKind,
    models: &[NamedModel],
    planner: &Planner,
    mode: Mode,
    budget: usize,
    set: &PairSet,
    on_seed: &mut dyn FnMut(&str, u64, &SeedRun),
) -> Result<Evaluation> {
    let PairSet { episodes, seeds, salt, protocol } = *set;
    let pairs: Vec<_> = seeds.iter().map(|&s| pairs_of(protocol, env, s, episodes, salt)).collect::<Result<_>>()?;
    let mut results = Vec::new();
    for m in models {
        let mut per_seed = Vec::new();
        for (seed, p) in seeds.iter().zip(&pairs) {
            let run = run_pairs(&m.model, env, p, planner, mode, budget, *seed)?;
            on_seed(&m.name, *seed, &run);
            per_seed.push(run);
        }
        let rates: Vec<f64> = per_seed.iter().map(SeedRun::rate).collect();
        let ms: Vec<f64> = per_seed.iter().map(|r| r.plan_ms_mean).collect();
        let (success_mean, success_std) = mean_std(&rates);
        results.push(ModelResult {
            model: m.name.clone(),
            variant: m.variant.clone(),
            success_mean,
            success_std,
            plan_ms_mean: mean_std(&ms).0,
            per_seed,
        });
    }
    Ok(Evaluation {
        env,
        planner: planner.name(),
        mode,
        episodes,
        seeds: seeds.to_vec(),
        pairs_salt: format!("{salt:#x}"),
        pairs_protocol: protocol,
        mpc_budget_replans: budget,
        pairs,
        results,
        paired: None,
    })
}
