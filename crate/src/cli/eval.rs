//! `eval`: planning success of models on held-out start/goal pairs, judged by the simulator;
//! `eval --all` reruns the whole results table ([`super::results`]).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use straightedge::env::{EnvKind, StartGoal};
use straightedge::eval::paired::{Paired, Rate};
use straightedge::eval::{self, Mode, PairProtocol, SeedRun, EVAL_SALT};
use straightedge::plan::{Cost, PlanOptions, Planner};

use super::{load, model_paths, parse_list, results, Loaded};

/// `eval`'s arguments.
#[derive(Args)]
pub struct EvalArgs {
    /// wall, umaze, medium, teleport or pusht (not with --all).
    #[arg(long, required_unless_present = "all")]
    env: Option<EnvKind>,
    /// Comma-separated weights files (default with --env:
    /// weights/<env>-{global,spatial}-{straight,plain}, those that exist).
    #[arg(long)]
    models: Option<String>,
    /// open-loop, mpc (each replan starts from the previous plan, shifted, as the paper's code
    /// does), or mpc-cold (each replan starts from the zero action).
    #[arg(long, value_enum, hide_possible_values = true, default_value_t = Mode::OpenLoop)]
    mode: Mode,
    /// Episodes per seed.
    #[arg(long, default_value_t = 50)]
    episodes: usize,
    /// Comma-separated seeds of the evaluation pairs.
    #[arg(long, default_value = "0,1,2")]
    seeds: String,
    /// Use the validation pairs instead of the evaluation pairs (for choosing hyperparameters).
    #[arg(long)]
    validation: bool,
    /// How pairs are drawn: paper (segments of held-out episodes, the paper's protocol) or
    /// crossing (each env's own harder sampler: Wall's pairs pass the door; trivial pairs
    /// redrawn).
    #[arg(long, value_enum, default_value = "paper")]
    pairs: Pairs,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Rerun the whole table (every env with shipped weights × variant × open-loop / MPC × GD, and
    /// CEM open loop) and write it as Markdown to --out (of the planner options, only --budget
    /// applies).
    #[arg(long)]
    all: bool,
    /// Output of --all.
    #[arg(long, default_value = "RESULTS.md")]
    out: PathBuf,
    /// Folder of the shipped weights (for defaults and --all).
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
    /// The planner and its settings (`--budget`: replans an MPC episode may make, model steps of
    /// 5 env steps each; default `eval::MPC_BUDGET`).
    #[command(flatten)]
    plan: PlanOptions,
}

/// The CLI spelling of [`eval::PairProtocol`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Pairs {
    /// [`eval::PairProtocol::Paper`].
    Paper,
    /// [`eval::PairProtocol::Crossing`].
    Crossing,
}

impl From<Pairs> for PairProtocol {
    fn from(p: Pairs) -> Self {
        match p {
            Pairs::Paper => PairProtocol::Paper,
            Pairs::Crossing => PairProtocol::Crossing,
        }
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
    /// [`EVAL_SALT`] or [`eval::VALIDATION_SALT`].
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

/// Evaluates `models` on `env`'s pairs of `set`, printing each seed's rate (and, open loop,
/// whose fault the failures are) to stderr.
pub fn evaluate(
    env: EnvKind,
    models: &[Loaded],
    planner: &Planner,
    mode: Mode,
    budget: usize,
    set: &PairSet,
) -> Result<Evaluation> {
    let PairSet { episodes, seeds, salt, protocol } = *set;
    let pairs: Vec<_> =
        seeds.iter().map(|&s| eval::pairs_of(protocol, env, s, episodes, salt)).collect::<straightedge::Result<_>>()?;
    let mut results = Vec::new();
    for m in models {
        let mut per_seed = Vec::new();
        for (seed, p) in seeds.iter().zip(&pairs) {
            let run = eval::run_pairs(&m.model, env, p, planner, mode, budget, *seed)?;
            eprintln!(
                "  {} {} {} seed {seed}: {:.1}% ({:.1} ms/plan)",
                m.name,
                planner.name(),
                mode.name(),
                100.0 * run.rate(),
                run.plan_ms_mean
            );
            if let Some((failed, model, optimiser)) = run.failures_by_cause() {
                let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len().max(1) as f32;
                eprintln!(
                    "    model cost: plan {:.4}, the pair's own actions {:.4} (mean); of {failed} failures, {model} \
                     planned cheaper than the pair's own actions (the model's error), {optimiser} not (the \
                     optimiser's)",
                    mean(&run.plan_cost),
                    mean(&run.reference_cost),
                );
            }
            per_seed.push(run);
        }
        let rates: Vec<f64> = per_seed.iter().map(SeedRun::rate).collect();
        let ms: Vec<f64> = per_seed.iter().map(|r| r.plan_ms_mean).collect();
        let (success_mean, success_std) = eval::mean_std(&rates);
        results.push(ModelResult {
            model: m.name.clone(),
            variant: m.variant.clone(),
            success_mean,
            success_std,
            plan_ms_mean: eval::mean_std(&ms).0,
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

/// Every episode's success of one model, seed after seed.
fn episodes_of(r: &ModelResult) -> Vec<bool> {
    r.per_seed.iter().flat_map(|s| s.success.iter().copied()).collect()
}

impl EvalArgs {
    /// Evaluates the models of `--env` (or, with `--all`, writes the results table).
    pub fn run(self) -> Result<()> {
        let seeds: Vec<u64> = parse_list(&self.seeds, "--seeds")?;
        if seeds.is_empty() || self.episodes == 0 {
            bail!("need at least one seed and one episode");
        }
        let salt = if self.validation { eval::VALIDATION_SALT } else { EVAL_SALT };
        let budget = self.plan.budget.unwrap_or(eval::MPC_BUDGET);
        if self.all {
            let set = PairSet { episodes: self.episodes, seeds: &seeds, salt, protocol: PairProtocol::Paper };
            return results::run_all(&self.weights, &self.out, &set, budget);
        }
        if self.mode != Mode::OpenLoop && self.plan.cost.is_some() {
            bail!("--cost applies to open loop: MPC plans with each env's own objective (Cost::mpc_for)");
        }
        let env = self.env.context("--env is required")?;
        let paths = model_paths(self.models.as_deref(), &self.weights, env)?;
        let models = paths.iter().map(|p| load(p, env)).collect::<Result<Vec<_>>>()?;
        let set = PairSet { episodes: self.episodes, seeds: &seeds, salt, protocol: self.pairs.into() };
        let planner = self.plan.planner(Cost::Terminal);
        let mut out = evaluate(env, &models, &planner, self.mode, budget, &set)?;
        if let [a, b] = &out.results[..] {
            out.paired = Some(Paired::of(&episodes_of(a), &episodes_of(b))?);
        }
        if self.json {
            // Through a JSON value, as before: keys sorted, f32 values as their f64 expansion.
            println!("{}", serde_json::to_value(&out)?);
        } else {
            for r in &out.results {
                let all = Rate::of(&episodes_of(r));
                println!(
                    "{:?}: {:.1} ± {:.1} % success (over seeds; {} of {}, 95 % interval {:.1}–{:.1} %), {:.1} ms/plan",
                    r.model,
                    100.0 * r.success_mean,
                    100.0 * r.success_std,
                    all.successes,
                    all.episodes,
                    100.0 * all.ci95.0,
                    100.0 * all.ci95.1,
                    r.plan_ms_mean
                );
            }
            if let (Some(p), [a, b]) = (&out.paired, &out.results[..]) {
                println!(
                    "paired, same {} episodes: only {:?} {}, only {:?} {}; one-sided McNemar p = {:.2e} ({:?} better), {:.2e} ({:?} better)",
                    p.first.episodes, a.model, p.only_first, b.model, p.only_second, p.p_first_better, a.model, p.p_second_better, b.model
                );
            }
        }
        Ok(())
    }
}
