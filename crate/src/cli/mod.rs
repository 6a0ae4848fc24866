//! The planning and evaluation subcommands of the CLI: `eval`, `heatmap`, `bench`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use straightedge::env::{self, EnvKind};
use straightedge::eval::{self, figure, heatmap, Mode, EVAL_SALT};
use straightedge::model::{weights, WorldModel};
use straightedge::plan::{self, Bounds, CemOptions, GdOptions, Planner};
use web_time::Instant;

/// A weights file loaded for evaluation.
pub struct Loaded {
    /// File stem (the model's name in results).
    pub name: String,
    /// straight / plain (from the file's training summary).
    pub variant: String,
    /// The model.
    pub model: WorldModel,
}

/// Loads a weights file, checking it was trained on `env`.
pub fn load(path: &Path, env: EnvKind) -> Result<Loaded> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let model = weights::load(&bytes, Some(env)).with_context(|| path.display().to_string())?;
    let variant = weights::metadata_entry(&bytes, "training")?
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|t| t.get("variant").and_then(|v| v.as_str()).map(str::to_string))
        .unwrap_or_else(|| "unknown".into());
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    Ok(Loaded { name, variant, model })
}

fn parse_list<T: std::str::FromStr>(s: &str, what: &str) -> Result<Vec<T>> {
    s.split(',')
        .filter(|p| !p.trim().is_empty())
        .map(|p| p.trim().parse::<T>().map_err(|_| anyhow::anyhow!("'{p}' in {what} is not valid")))
        .collect()
}

/// `eval`: planning success of models on held-out pairs.
#[derive(Args)]
pub struct EvalArgs {
    /// wall, umaze, medium, teleport or pusht (not with --all).
    #[arg(long, required_unless_present = "all")]
    env: Option<EnvKind>,
    /// Comma-separated weights files (default with --env: weights/<env>-{global,spatial}-{straight,plain}, those that exist).
    #[arg(long)]
    models: Option<String>,
    /// gd or cem.
    #[arg(long, default_value = "gd")]
    planner: String,
    /// open-loop, mpc (each replan starts from the previous plan, shifted, as the paper's code
    /// does), or mpc-cold (each replan starts from the zero action).
    #[arg(long, default_value = "open-loop")]
    mode: String,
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
    /// GD returns the lowest-cost iterate instead of the last one (the paper's rule).
    #[arg(long)]
    keep_best: bool,
    /// GD learning rate (the paper's 0.1 by default).
    #[arg(long, default_value_t = 0.1)]
    lr: f64,
    /// GD optimisations per plan, batched: the zero plan and R − 1 noisy starts; the cheapest
    /// result is executed (1 = the paper's GD).
    #[arg(long, default_value_t = 1)]
    restarts: usize,
    /// Weight of the aggregated goal cost for spatial models (the paper's combined cost
    /// L_spatial + 0.1·L_agg is --agg-weight 0.1); 0 = the latent cost alone.
    #[arg(long, default_value_t = 0.0)]
    agg_weight: f32,
    /// Replans an MPC episode may make (model steps of 5 env steps each).
    #[arg(long, default_value_t = eval::MPC_BUDGET)]
    budget: usize,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Rerun the whole table (every env with shipped weights × variant × open-loop / MPC × GD, and
    /// CEM open loop) and write it as Markdown to --out.
    #[arg(long)]
    all: bool,
    /// Output of --all.
    #[arg(long, default_value = "RESULTS.md")]
    out: PathBuf,
    /// Folder of the shipped weights (for defaults and --all).
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
}

fn planner_named(name: &str, keep_best: bool, lr: f64, restarts: usize, agg_weight: f32) -> Result<Planner> {
    Ok(match name {
        "gd" => Planner::Gd(GdOptions { keep_best, lr, restarts, agg_weight, ..GdOptions::default() }),
        "cem" => Planner::Cem(CemOptions { agg_weight, ..CemOptions::default() }),
        other => bail!("--planner must be gd or cem, got '{other}'"),
    })
}

fn mode_named(name: &str) -> Result<Mode> {
    Ok(match name {
        "open-loop" => Mode::OpenLoop,
        "mpc" => Mode::Mpc,
        "mpc-cold" => Mode::MpcCold,
        other => bail!("--mode must be open-loop, mpc or mpc-cold, got '{other}'"),
    })
}

/// The shipped models of `env` in `dir`: global straight and plain, then spatial ones if any.
fn default_models(dir: &Path, env: EnvKind) -> Vec<PathBuf> {
    ["global", "spatial"]
        .iter()
        .flat_map(|l| ["straight", "plain"].map(|v| dir.join(format!("{}-{l}-{v}.safetensors", env.name()))))
        .filter(|p| p.exists())
        .collect()
}

/// `--models A,B` if given, else the shipped straight and plain models of `env` in `dir`.
fn model_paths(models: Option<&str>, dir: &Path, env: EnvKind) -> Result<Vec<PathBuf>> {
    let paths: Vec<PathBuf> = match models {
        Some(list) => list.split(',').map(PathBuf::from).collect(),
        None => default_models(dir, env),
    };
    if paths.is_empty() {
        bail!("no models given and none shipped for {env} in {}", dir.display());
    }
    Ok(paths)
}

/// The CLI spelling of [`eval::PairProtocol`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Pairs {
    /// [`eval::PairProtocol::Paper`].
    Paper,
    /// [`eval::PairProtocol::Crossing`].
    Crossing,
}

impl From<Pairs> for eval::PairProtocol {
    fn from(p: Pairs) -> Self {
        match p {
            Pairs::Paper => eval::PairProtocol::Paper,
            Pairs::Crossing => eval::PairProtocol::Crossing,
        }
    }
}

/// An evaluation's pairs: how many per seed, the seeds, their salt (evaluation or validation)
/// and how they are drawn.
struct PairSet<'a> {
    episodes: usize,
    seeds: &'a [u64],
    salt: u64,
    protocol: eval::PairProtocol,
}

/// Evaluates models on one env; returns the JSON of the shape, and each model's runs
/// (one per seed).
fn evaluate(
    env: EnvKind,
    models: &[Loaded],
    planner: &Planner,
    mode: Mode,
    budget: usize,
    set: &PairSet,
) -> Result<(serde_json::Value, Vec<Vec<eval::SeedRun>>)> {
    let PairSet { episodes, seeds, salt, protocol } = *set;
    let mut runs = Vec::new();
    let mut results = Vec::new();
    let pairs: Vec<_> =
        seeds.iter().map(|&s| eval::pairs_of(protocol, env, s, episodes, salt)).collect::<straightedge::Result<_>>()?;
    for m in models {
        let mut rates = Vec::new();
        let mut ms = Vec::new();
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
                    "    model cost: plan {:.4}, the pair's own actions {:.4} (mean); of {failed} failures, {model} planned cheaper than the pair's own actions (the model's error), {optimiser} not (the optimiser's)",
                    mean(&run.plan_cost),
                    mean(&run.reference_cost),
                );
            }
            rates.push(run.rate());
            ms.push(run.plan_ms_mean);
            per_seed.push(run);
        }
        let (mean, std) = eval::mean_std(&rates);
        results.push(serde_json::json!({
            "model": m.name, "variant": m.variant, "success_mean": mean, "success_std": std,
            "plan_ms_mean": eval::mean_std(&ms).0, "per_seed": per_seed,
        }));
        runs.push(per_seed);
    }
    let out = serde_json::json!({
        "env": env.name(), "planner": planner.name(), "mode": mode.name(), "episodes": episodes, "seeds": seeds,
        "pairs_salt": format!("{salt:#x}"), "pairs_protocol": protocol.name(), "mpc_budget_replans": budget,
        "pairs": pairs, "results": results,
    });
    Ok((out, runs))
}

/// Runs `eval`.
pub fn run_eval(a: EvalArgs) -> Result<()> {
    let seeds: Vec<u64> = parse_list(&a.seeds, "--seeds")?;
    if seeds.is_empty() || a.episodes == 0 {
        bail!("need at least one seed and one episode");
    }
    let salt = if a.validation { eval::VALIDATION_SALT } else { EVAL_SALT };
    if a.all {
        return run_all(&a, &seeds, salt);
    }
    let env = a.env.context("--env is required")?;
    let paths = model_paths(a.models.as_deref(), &a.weights, env)?;
    let models = paths.iter().map(|p| load(p, env)).collect::<Result<Vec<_>>>()?;
    let set = PairSet { episodes: a.episodes, seeds: &seeds, salt, protocol: a.pairs.into() };
    let (out, _) = evaluate(
        env,
        &models,
        &planner_named(&a.planner, a.keep_best, a.lr, a.restarts, a.agg_weight)?,
        mode_named(&a.mode)?,
        a.budget,
        &set,
    )?;
    if a.json {
        println!("{out}");
    } else {
        for r in out["results"].as_array().into_iter().flatten() {
            println!(
                "{}: {:.1} ± {:.1} % success, {:.1} ms/plan",
                r["model"],
                100.0 * r["success_mean"].as_f64().unwrap_or(0.0),
                100.0 * r["success_std"].as_f64().unwrap_or(0.0),
                r["plan_ms_mean"].as_f64().unwrap_or(0.0)
            );
        }
    }
    Ok(())
}

/// The paper's Table 1 (ResNet from scratch, GD): OL / MPC success %, global (1 × 384) or
/// spatial (14 × 14 × 8) latents.
fn paper_row(env: EnvKind, variant: &str, spatial: bool) -> &'static str {
    if spatial {
        return match (env, variant) {
            (EnvKind::Wall, "plain") => "1.3 / 6.7",
            (EnvKind::Wall, _) => "84.7 / 100.0",
            (EnvKind::Umaze, "plain") => "14.7 / 66.0",
            (EnvKind::Umaze, _) => "64.7 / 98.7",
            (EnvKind::Medium, "plain") => "18.7 / 57.3",
            (EnvKind::Medium, _) => "80.7 / 99.3",
            (EnvKind::Pusht, "plain") => "71.3 / 70.7",
            (EnvKind::Pusht, _) => "70.7 / 91.3",
            (EnvKind::Teleport, _) => "—",
        };
    }
    match (env, variant) {
        (EnvKind::Wall, "plain") => "58.7 / 68.0",
        (EnvKind::Wall, _) => "86.7 / 97.3",
        (EnvKind::Umaze, "plain") => "58.0 / 88.7",
        (EnvKind::Umaze, _) => "63.3 / 97.3",
        (EnvKind::Medium, "plain") => "73.3 / 89.3",
        (EnvKind::Medium, _) => "79.3 / 93.3",
        (EnvKind::Pusht, "plain") => "40.0 / 70.0",
        (EnvKind::Pusht, _) => "58.7 / 83.3",
        (EnvKind::Teleport, _) => "—",
    }
}

fn pct(r: &serde_json::Value) -> String {
    format!(
        "{:.1} ± {:.1}",
        100.0 * r["success_mean"].as_f64().unwrap_or(f64::NAN),
        100.0 * r["success_std"].as_f64().unwrap_or(f64::NAN)
    )
}

/// Goal seeds of the heatmap table (scene: reset seed 0): 1–8 with the evaluation pairs, 101–106
/// with the validation pairs (so a choice made on validation goals is never made on 1–8).
fn heatmap_goal_seeds(salt: u64) -> Vec<u64> {
    if salt == EVAL_SALT {
        (1..=8).collect()
    } else {
        (101..=106).collect()
    }
}

/// The heatmaps of `models` for the goals of `goal_seeds`, one JSON object per goal in
/// `straightedge heatmap --json`'s shape. Goals that fall inside the scene's walls (another door)
/// are skipped.
fn heatmaps(env: EnvKind, models: &[Loaded], goal_seeds: &[u64]) -> Result<Vec<serde_json::Value>> {
    let mut sim = env::make(env);
    let context = sim.reset(0);
    let mut goals = Vec::new();
    for &s in goal_seeds {
        let g = sim.sample_start_goal(s)?.goal;
        if let Ok(goal) = sim.place_agent(&context, g[0], g[1]) {
            goals.push((s, goal));
        }
    }
    let mut per_goal = vec![Vec::new(); goals.len()];
    let mut position = vec![serde_json::Value::Null; goals.len()];
    for m in models {
        let emb = heatmap::GridEmbedding::new(&m.model, sim.as_ref(), &context)?;
        for (((_, goal), out), pos) in goals.iter().zip(&mut per_goal).zip(&mut position) {
            let h = heatmap::heatmap(&m.model, sim.as_ref(), &emb, goal)?;
            out.push(serde_json::json!({"model": m.name, "variant": m.variant, "spearman": h.spearman, "pearson": h.pearson}));
            *pos = serde_json::json!({"spearman": h.position_spearman, "pearson": h.position_pearson});
        }
    }
    Ok(goals
        .iter()
        .zip(per_goal)
        .zip(position)
        .map(|(((s, g), models), position)| serde_json::json!({"env": env.name(), "goal": [g[0], g[1]], "goal_seed": s, "models": models, "position": position}))
        .collect())
}

/// GD starts per plan in `eval --all`'s restarts column.
const ALL_RESTARTS: usize = 4;

fn run_all(a: &EvalArgs, seeds: &[u64], salt: u64) -> Result<()> {
    let started = Instant::now();
    let mut md = String::new();
    let mut cem_md = String::new();
    let mut heat_md = String::new();
    let mut cause_md = String::new();
    let mut steps_md = String::new();
    let mut cross_md = String::new();
    // The replans after which `eval --all` reports MPC's success so far.
    let mut steps: Vec<usize> = [1, 2, 3, 5, 10, a.budget].into_iter().filter(|&k| k <= a.budget).collect();
    steps.dedup();
    let goal_seeds = heatmap_goal_seeds(salt);
    let mut json = Vec::new();
    let gd = Planner::Gd(GdOptions::default());
    let cem = Planner::Cem(CemOptions::default());
    let gd_restarts = Planner::Gd(GdOptions { restarts: ALL_RESTARTS, ..GdOptions::default() });
    for env in EnvKind::ALL {
        let paths = default_models(&a.weights, env);
        if paths.is_empty() {
            eprintln!("{env}: no shipped weights, skipped");
            continue;
        }
        let models = paths.iter().map(|p| load(p, env)).collect::<Result<Vec<_>>>()?;
        eprintln!("{env}:");
        let set = PairSet { episodes: a.episodes, seeds, salt, protocol: eval::PairProtocol::Paper };
        let crossing = PairSet { protocol: eval::PairProtocol::Crossing, ..set };
        let (ol, ol_runs) = evaluate(env, &models, &gd, Mode::OpenLoop, a.budget, &set)?;
        let (x_ol, _) = evaluate(env, &models, &gd, Mode::OpenLoop, a.budget, &crossing)?;
        let (x_mpc, _) = evaluate(env, &models, &gd, Mode::Mpc, a.budget, &crossing)?;
        let (mpc, mpc_runs) = evaluate(env, &models, &gd, Mode::Mpc, a.budget, &set)?;
        let (mpc_cold, _) = evaluate(env, &models, &gd, Mode::MpcCold, a.budget, &set)?;
        let (cem_ol, _) = evaluate(env, &models, &cem, Mode::OpenLoop, a.budget, &set)?;
        let (restart_ol, _) = evaluate(env, &models, &gd_restarts, Mode::OpenLoop, a.budget, &set)?;
        let heat = heatmaps(env, &models, &goal_seeds)?;
        let rows = models
            .iter()
            .enumerate()
            .map(|(i, m)| (m.name.clone(), format!("/models/{i}")))
            .chain([("straight-line distance (reference)".to_string(), "/position".to_string())]);
        for (name, at) in rows {
            let of = |key: &str| {
                heat.iter()
                    .filter_map(|h| h.pointer(&format!("{at}/{key}")).and_then(serde_json::Value::as_f64))
                    .collect::<Vec<_>>()
            };
            let (rho, r) = (of("spearman"), of("pearson"));
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
            let (lo, hi) = rho.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)));
            writeln!(
                heat_md,
                "| {env} | {name} | {:.2} | {lo:.2} – {hi:.2} | {:.2} | {} |",
                mean(&rho),
                mean(&r),
                rho.len()
            )?;
        }
        json.extend(heat);
        for (i, m) in models.iter().enumerate() {
            let (o, p, c, r) =
                (&ol["results"][i], &mpc["results"][i], &cem_ol["results"][i], &restart_ol["results"][i]);
            writeln!(
                md,
                "| {env} | {} | {} | {} | {} | {} | {:.1} | {:.1} |",
                m.name,
                pct(o),
                pct(p),
                pct(&mpc_cold["results"][i]),
                paper_row(env, &m.variant, m.model.cfg.latent == straightedge::model::LatentKind::Spatial),
                o["plan_ms_mean"].as_f64().unwrap_or(0.0),
                p["plan_ms_mean"].as_f64().unwrap_or(0.0)
            )?;
            let ms = |v: &serde_json::Value| v["plan_ms_mean"].as_f64().unwrap_or(0.0);
            writeln!(
                cem_md,
                "| {env} | {} | {} | {:.1} | {} | {:.1} | {} | {:.1} |",
                m.name,
                pct(o),
                ms(o),
                pct(r),
                ms(r),
                pct(c),
                ms(c)
            )?;
            writeln!(cause_md, "| {env} | {} | {} |", m.name, causes(&ol_runs[i]))?;
            writeln!(
                cross_md,
                "| {env} | {} | {} | {} | {} | {} |",
                m.name,
                pct(o),
                pct(p),
                pct(&x_ol["results"][i]),
                pct(&x_mpc["results"][i])
            )?;
            let within: Vec<String> = steps
                .iter()
                .map(|&k| {
                    let rates: Option<Vec<f64>> = mpc_runs[i].iter().map(|r| r.success_within(k)).collect();
                    rates.map_or("—".into(), |v| format!("{:.1}", 100.0 * eval::mean_std(&v).0))
                })
                .collect();
            writeln!(steps_md, "| {env} | {} | {} |", m.name, within.join(" | "))?;
        }
        // The pairs are reproducible from the seeds (`eval --json` prints them); keep the file small.
        let mut blocks = [ol, mpc, mpc_cold, cem_ol, restart_ol, x_ol, x_mpc];
        for b in &mut blocks {
            if let Some(o) = b.as_object_mut() {
                o.remove("pairs");
            }
        }
        json.extend(blocks);
    }
    let which = if salt == EVAL_SALT { "evaluation" } else { "validation" };
    let seeds_s = seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    let mut text = String::new();
    writeln!(text, "# Results\n")?;
    writeln!(text, "Generated by `straightedge eval --all --out RESULTS.md` ({} episodes × seeds {seeds_s} of the {which} pairs; {:.0} s on this machine). Success is the simulator's `is_success`: open loop on the state after all 25 env steps; MPC replans every model step (5 env steps), each plan starting from the previous one without the chunk executed (the zero action appended, as the paper's code does; *MPC, cold*: every plan from the zero action), stops when the state at the end of an executed chunk is at the goal (the paper's evaluator; a goal passed mid-chunk does not count), and has a budget of {} replans ({} env steps). Success is mean ± std over seeds, in %. Plan time is per plan, with the episodes of a seed batched into one optimisation (native, release build). Paper numbers: Table 1, ResNet from scratch, GD, global (1 × 384) or spatial (14 × 14 × 8) latents as the model's (their environments at 224 px; a reference, not an identity).\n", a.episodes, started.elapsed().as_secs_f64(), a.budget, a.budget * 5)?;
    writeln!(
        text,
        "## Planning success (GD: Adam, lr 0.1, 100 steps, cosine decay, zero init (MPC: warm-started), H = 5)\n"
    )?;
    writeln!(text, "| env | model | open loop % | MPC % | MPC, cold % | paper OL / MPC % | OL ms/plan | MPC ms/plan |\n|---|---|---|---|---|---|---|---|\n{md}")?;
    writeln!(text, "## Two pair protocols (GD)\n")?;
    writeln!(text, "*Paper pairs* (every table but this one): a held-out episode of the data's random policy and length (Wall 50 steps, the others 100) at a uniform offset, its 25 actions replayed; start = the segment's first state, goal = its last; no filter, no redraw (the paper's `goal_source: dset`, `goal_H: 25`). *Crossing pairs* (`eval --pairs crossing`): each env's own harder sampler — Wall's are 25-step walks that pass through the door, the mazes' and PushT's 25-step walks from a fresh start — with pairs whose start already meets the goal redrawn.\n")?;
    writeln!(text, "| env | model | paper OL % | paper MPC % | crossing OL % | crossing MPC % |\n|---|---|---|---|---|---|\n{cross_md}")?;
    writeln!(text, "## MPC: success within k replans (GD, the MPC column above)\n")?;
    writeln!(text, "The paper's success over MPC steps: the episodes that reached the goal within k replans (k model steps, 5k env steps), % (mean over seeds; `replans` per episode in the JSON).\n")?;
    let ks = steps.iter().map(|k| format!("k = {k}")).collect::<Vec<_>>().join(" | ");
    writeln!(text, "| env | model | {ks} |\n|---|---|{}\n{steps_md}", "---|".repeat(steps.len()))?;
    writeln!(text, "## GD versus CEM (open loop; CEM 200 samples, top 30, 10 iterations)\n")?;
    writeln!(text, "GD × {ALL_RESTARTS}: the same GD run from {ALL_RESTARTS} starts per plan in one batch (the zero plan and {} noisy ones, std 1 in normalised units), keeping the result the model predicts cheapest (`eval --restarts {ALL_RESTARTS}`; not the paper's planner).\n", ALL_RESTARTS - 1)?;
    writeln!(text, "| env | model | GD % | GD ms/plan | GD × {ALL_RESTARTS} % | GD × {ALL_RESTARTS} ms/plan | CEM % | CEM ms/plan |\n|---|---|---|---|---|---|---|---|\n{cem_md}")?;
    let goals_s = goal_seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    writeln!(text, "## Why open-loop GD fails: the model or the optimiser\n")?;
    writeln!(text, "Every pair is cut from a random trajectory, so the actions that really took the simulator from start to goal are known. The model prices them with the planner's own cost (`reference_cost` in `eval --json`). A failed episode is the model's error when GD returned a plan the model rates cheaper than those actions (it found what the model asked for, and the model was wrong), and the optimiser's when it did not (a plan at least as good by the model's reckoning existed). Summed over the seeds of the GD open-loop runs above.\n")?;
    writeln!(text, "| env | model | failures | the model's | the optimiser's | mean cost: plan / the pair's actions |\n|---|---|---|---|---|---|\n{cause_md}")?;
    writeln!(text, "## Heatmaps (latent vs geodesic distance; scene of reset seed 0, goal seeds {goals_s})\n")?;
    writeln!(text, "Per model: Spearman ρ of the squared latent distance from the goal's embedding to every free cell's (agent at rest there) against the 8-connected A* geodesic distance, as `straightedge heatmap --env ENV --goal-seed S`; mean and range over the goals, and the mean Pearson r. Goals inside the scene's walls are skipped (the `goals` column counts the rest). *Straight-line distance*: what a latent that is the agent's position would score (the squared straight-line distance from each cell's centre to the goal, against the same geodesic); walls, obstacles and Teleport's jump from the right wall to the left keep it below 1, and a latent above it has learned some of the scene's shortest paths, not only where the agent is.\n")?;
    writeln!(
        text,
        "| env | model | Spearman ρ mean | ρ range | Pearson r mean | goals |\n|---|---|---|---|---|---|\n{heat_md}"
    )?;
    std::fs::write(&a.out, text).with_context(|| format!("cannot write {}", a.out.display()))?;
    let json_path = a.out.with_extension("json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&json)?)?;
    eprintln!("wrote {} and {}", a.out.display(), json_path.display());
    Ok(())
}

/// `heatmap`: latent distance to a goal over the free cells, against the geodesic.
#[derive(Args)]
pub struct HeatmapArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Goal "X,Y" in world units.
    #[arg(long, conflicts_with = "goal_seed", allow_hyphen_values = true)]
    goal: Option<String>,
    /// Draw a random free goal from this seed instead.
    #[arg(long)]
    goal_seed: Option<u64>,
    /// Seed of the reset that fixes the rest of the scene (door, block).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Comma-separated weights files (default: the shipped straight and plain).
    #[arg(long)]
    models: Option<String>,
    /// PNG output: one panel per model, then the geodesic map, then the colour bar.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Folder of the shipped weights.
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
}

/// The "failures | the model's | the optimiser's | mean costs" cells of one model's open-loop
/// runs (one per seed, summed), or dashes without reference costs.
fn causes(runs: &[eval::SeedRun]) -> String {
    let split: Option<Vec<(usize, usize, usize)>> = runs.iter().map(eval::SeedRun::failures_by_cause).collect();
    match split {
        Some(s) if !s.is_empty() => {
            let (f, m, o) = s.iter().fold((0, 0, 0), |(a, b, c), x| (a + x.0, b + x.1, c + x.2));
            let mean = |v: Vec<f32>| v.iter().sum::<f32>() / v.len().max(1) as f32;
            let plan = mean(runs.iter().flat_map(|r| r.plan_cost.iter().copied()).collect());
            let reference = mean(runs.iter().flat_map(|r| r.reference_cost.iter().copied()).collect());
            format!("{f} | {m} | {o} | {plan:.3} / {reference:.3}")
        }
        _ => "— | — | — | —".into(),
    }
}

/// Runs `heatmap`.
pub fn run_heatmap(a: HeatmapArgs, goal_xy: impl Fn(&str) -> Result<[f32; 2]>) -> Result<()> {
    let mut sim = env::make(a.env);
    let context = sim.reset(a.seed);
    let [gx, gy] = match (&a.goal, a.goal_seed) {
        (Some(g), _) => goal_xy(g)?,
        (None, Some(s)) => {
            let g = sim.sample_start_goal(s)?.goal;
            [g[0], g[1]]
        }
        (None, None) => bail!("give --goal X,Y or --goal-seed S"),
    };
    let goal = sim.place_agent(&context, gx, gy)?;
    let paths = model_paths(a.models.as_deref(), &a.weights, a.env)?;
    let mut panels = Vec::new();
    let mut models = Vec::new();
    let mut geo = None;
    let mut position = serde_json::Value::Null;
    for p in &paths {
        let m = load(p, a.env)?;
        let t = Instant::now();
        let emb = heatmap::GridEmbedding::new(&m.model, sim.as_ref(), &context)?;
        let encode_ms = t.elapsed().as_secs_f64() * 1e3;
        let h = heatmap::heatmap(&m.model, sim.as_ref(), &emb, &goal)?;
        models.push(serde_json::json!({"model": m.name, "variant": m.variant, "spearman": h.spearman, "pearson": h.pearson, "grid_encode_ms": encode_ms}));
        position = serde_json::json!({"spearman": h.position_spearman, "pearson": h.position_pearson});
        panels.push(h.latent);
        geo = Some(h.geodesic);
    }
    let geo = geo.context("no model")?;
    panels.push(geo.distances.clone());
    if let Some(out) = &a.out {
        std::fs::write(out, figure::heatmap_panels(&geo.grid, &panels, [gx, gy])?)
            .with_context(|| format!("cannot write {}", out.display()))?;
        eprintln!(
            "wrote {} (panels: {}, geodesic)",
            out.display(),
            paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        );
    }
    if a.json {
        let out = serde_json::json!({"env": a.env.name(), "goal": [gx, gy], "models": models, "position": position});
        println!("{out}");
    } else {
        let line = |name: &str, m: &serde_json::Value| {
            println!(
                "{name}: Spearman ρ {:.3}, Pearson r {:.3}",
                m["spearman"].as_f64().unwrap_or(f64::NAN),
                m["pearson"].as_f64().unwrap_or(f64::NAN)
            )
        };
        for m in &models {
            line(m["model"].as_str().unwrap_or_default(), m);
        }
        line("straight-line distance (reference)", &position);
    }
    Ok(())
}

/// `bench`: medians of the planning and encoding cases after warm-up.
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

/// Runs `bench`.
pub fn run_bench(a: BenchArgs) -> Result<()> {
    let mut cases = Vec::new();
    for env in EnvKind::ALL {
        for path in default_models(&a.weights, env) {
            let m = load(&path, env)?;
            let mut sim = env::make(env);
            // The same pair as scripts/bench-wasm.mjs (a JS seed must be below 2^53).
            let pair = sim.sample_start_goal(EVAL_SALT % ((1 << 53) - 1))?;
            let bounds = Bounds::for_model(&m.model, &sim.action_space());
            let z0 = plan::observe(&m.model, sim.as_ref(), &[&pair.start])?;
            let zg = plan::observe(&m.model, sim.as_ref(), &[&pair.goal])?;
            let gd = Planner::Gd(GdOptions::default());
            let cem = Planner::Cem(CemOptions::default());
            let mut push = |case: &str, ms: f64| {
                eprintln!("{:<40} {ms:>10.2} ms", format!("{}/{case}", m.name));
                cases.push(serde_json::json!({"name": format!("{}/{case}", m.name), "median_ms": ms}));
            };
            push(
                "encode_frame",
                median_ms(a.reps, || Ok(plan::observe(&m.model, sim.as_ref(), &[&pair.start]).map(|_| ())?))?,
            );
            let fast = plan::fast::FastRollout::new(&m.model)?;
            push("gd_plan", median_ms(a.reps, || Ok(gd.plan(&fast, &z0, &zg, &bounds).map(|_| ())?))?);
            push("gd_plan_reference", median_ms(a.reps, || Ok(gd.plan(&m.model, &z0, &zg, &bounds).map(|_| ())?))?);
            let (z64, g64) = (z0.repeat((64, 1))?, zg.repeat((64, 1))?);
            push(
                "gd_plan_batched_64_per_plan",
                median_ms(a.reps, || Ok(gd.plan(&fast, &z64, &g64, &bounds).map(|_| ())?))? / 64.0,
            );
            push("cem_plan", median_ms(a.reps, || Ok(cem.plan(&fast, &z0, &zg, &bounds).map(|_| ())?))?);
            push("cem_plan_reference", median_ms(a.reps, || Ok(cem.plan(&m.model, &z0, &zg, &bounds).map(|_| ())?))?);
            let context = sim.reset(0);
            let mut emb = None;
            push(
                "grid_encode",
                median_ms(a.reps.min(3), || {
                    emb = Some(heatmap::GridEmbedding::new(&m.model, sim.as_ref(), &context)?);
                    Ok(())
                })?,
            );
            let emb = emb.context("grid")?;
            let goal = sim.place_agent(&context, pair.goal[0], pair.goal[1]).unwrap_or_else(|_| pair.goal.clone());
            push(
                "heatmap_new_goal",
                median_ms(a.reps, || Ok(heatmap::heatmap(&m.model, sim.as_ref(), &emb, &goal).map(|_| ())?))?,
            );
        }
    }
    // The thread count candle's matmuls use (main.rs's `set_threads`).
    let out = serde_json::json!({"target": "native", "threads": candle_core::utils::get_num_threads(), "cases": cases});
    if a.json {
        println!("{out}");
    }
    Ok(())
}

/// `conditioning`: the planning Jacobian's effective condition number at the start of GD.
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

/// Runs `conditioning`.
pub fn run_conditioning(a: ConditioningArgs) -> Result<()> {
    let paths = model_paths(a.models.as_deref(), &a.weights, a.env)?;
    let pairs = eval::pairs(a.env, a.seed, a.episodes, EVAL_SALT)?;
    let sim = env::make(a.env);
    let mut models = Vec::new();
    for p in &paths {
        let m = load(p, a.env)?;
        let bounds = Bounds::for_model(&m.model, &sim.action_space());
        let mut logs = Vec::new();
        let mut ranks = Vec::new();
        let mut reach_logs = Vec::new();
        for pair in &pairs {
            let z0 = plan::observe(&m.model, sim.as_ref(), &[&pair.start])?;
            let reach = a.env.pose(&pair.start).len();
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
        eprintln!(
            "{}: median κ over the reachable directions {reach_median:.3e} (log10 mean {reach_mean:.2} ± {reach_std:.2}); over every resolved direction {median:.3e} (log10 mean {mean_log:.2} ± {std_log:.2}), mean rank {:.1}",
            m.name,
            eval::mean_std(&ranks).0
        );
        models.push(serde_json::json!({
            "model": m.name, "variant": m.variant, "condition_median": median,
            "reachable_condition_median": reach_median, "log10_reachable_condition_mean": reach_mean, "log10_reachable_condition_std": reach_std,
            "log10_condition_mean": mean_log, "log10_condition_std": std_log, "rank_mean": eval::mean_std(&ranks).0,
        }));
    }
    let out = serde_json::json!({
        "env": a.env.name(), "episodes": a.episodes, "seed": a.seed, "horizon": 5,
        "rank_tolerance": plan::conditioning::RANK_TOLERANCE, "models": models,
    });
    if a.json {
        println!("{out}");
    }
    Ok(())
}

/// `rollout`: how far each model's open-loop rollout lands from the simulator's frames.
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

/// Runs `rollout`.
pub fn run_rollout(a: RolloutArgs) -> Result<()> {
    let paths = model_paths(a.models.as_deref(), &a.weights, a.env)?;
    let mut sim = env::make(a.env);
    let mut models = Vec::new();
    for p in &paths {
        let m = load(p, a.env)?;
        let r = eval::rollout::rollout_error(&m.model, sim.as_mut(), a.seed, a.trajectories, a.horizon)?;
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
    let out = serde_json::json!({"env": a.env.name(), "seed": a.seed, "horizon": a.horizon, "models": models});
    if a.json {
        println!("{out}");
    }
    Ok(())
}

/// `landscape`: the action-space loss landscape (first action fixed on a grid, rest optimised).
#[derive(Args)]
pub struct LandscapeArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Comma-separated weights files (default: the shipped straight and plain).
    #[arg(long)]
    models: Option<String>,
    /// Which evaluation pair (seed 0 of the evaluation pairs, this index).
    #[arg(long, default_value_t = 0)]
    pair: usize,
    /// Grid side (cells per action axis).
    #[arg(long, default_value_t = 21)]
    side: usize,
    /// PNG output: one panel per model (x: first action's x, y: its y; each normalised to its
    /// own maximum; the star marks the first action of the model's own unconstrained GD plan).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print JSON (the grids included).
    #[arg(long)]
    json: bool,
    /// Folder of the shipped weights.
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
}

/// Runs `landscape`.
pub fn run_landscape(a: LandscapeArgs) -> Result<()> {
    let paths = model_paths(a.models.as_deref(), &a.weights, a.env)?;
    let pairs = eval::pairs(a.env, 0, a.pair + 1, EVAL_SALT)?;
    let pair = &pairs[a.pair];
    let sim = env::make(a.env);
    let space = sim.action_space();
    let grid = env::Grid {
        x0: space.low[0],
        y0: space.low[1],
        cell: (space.high[0] - space.low[0]) / a.side as f32,
        width: a.side,
        height: a.side,
    };
    let mut panels = Vec::new();
    let mut models = Vec::new();
    let mut star = [f32::NAN, f32::NAN];
    for p in &paths {
        let m = load(p, a.env)?;
        let fast = plan::fast::FastRollout::new(&m.model)?;
        let bounds = Bounds::for_model(&m.model, &space);
        let z0 = plan::observe(&m.model, sim.as_ref(), &[&pair.start])?;
        let zg = plan::observe(&m.model, sim.as_ref(), &[&pair.goal])?;
        let t = Instant::now();
        let fs = m.model.cfg.frameskip;
        let values = plan::landscape::landscape(
            &fast,
            &z0,
            &zg,
            &bounds,
            &plan::landscape::Grid { side: a.side, rows: 0..a.side, low: space.low, high: space.high },
            |ax, ay| m.model.normalize_actions(&[ax, ay].repeat(fs)),
            &GdOptions::default(),
        )?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let free = &GdOptions::default();
        let best = Planner::Gd(free.clone()).plan(&fast, &z0, &zg, &bounds)?;
        let raw = plan::raw_actions(&m.model, &best.plans[0].chunks);
        let mean_first = [0, 1].map(|k| raw[..fs].iter().map(|a| a[k]).sum::<f32>() / fs as f32);
        if star[0].is_nan() {
            star = mean_first;
        }
        let (lo, hi) = values.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
        eprintln!("{}: landscape {}×{} in {ms:.0} ms, min {lo:.4}, max {hi:.4}", m.name, a.side, a.side);
        models.push(serde_json::json!({"model": m.name, "variant": m.variant, "min": lo, "max": hi, "ms": ms, "values": values, "gd_first_action": mean_first}));
        panels.push(values.into_iter().map(Some).collect::<Vec<_>>());
    }
    if let Some(out) = &a.out {
        std::fs::write(out, figure::heatmap_panels(&grid, &panels, star)?)
            .with_context(|| format!("cannot write {}", out.display()))?;
        eprintln!("wrote {}", out.display());
    }
    let out = serde_json::json!({"env": a.env.name(), "pair": pair, "side": a.side, "action_low": space.low, "action_high": space.high, "models": models});
    if a.json {
        println!("{out}");
    }
    Ok(())
}
