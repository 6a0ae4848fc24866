//! `eval`: planning success of models on held-out start/goal pairs, judged by the simulator;
//! `eval --all` reruns the whole results table ([`super::results`]).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use straightedge::env::EnvKind;
use straightedge::eval::evaluation::{evaluate, PairSet};
use straightedge::eval::paired::Rate;
use straightedge::eval::{self, Mode, PairProtocol, EVAL_SALT};
use straightedge::plan::{Cost, PlanOptions};

use super::{load, model_paths, parse_list, report_seed, results};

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
        let mut out = evaluate(env, &models, &planner, self.mode, budget, &set, &mut report_seed(&planner, self.mode))?;
        out.pair_first_two()?;
        if self.json {
            // Through a JSON value, as before: keys sorted, f32 values as their f64 expansion.
            println!("{}", serde_json::to_value(&out)?);
        } else {
            for r in &out.results {
                let all = Rate::of(&r.episodes());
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
