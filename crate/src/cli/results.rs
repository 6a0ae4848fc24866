//! `eval --all`: every env with shipped weights × variant, planned by GD open loop and with MPC
//! (warm and cold starts), by GD from several starts and by CEM open loop, on the paper pairs and
//! the crossing pairs, with the heatmaps; written whole as Markdown (`--out`, RESULTS.md) and as
//! JSON beside it (RESULTS.json).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use straightedge::env::{self, EnvKind};
use straightedge::eval::evaluation::{evaluate, Evaluation, ModelResult, NamedModel, PairSet};
use straightedge::eval::{self, heatmap, Mode, PairProtocol, SeedRun, EVAL_SALT};
use straightedge::model::LatentKind;
use straightedge::plan::{CemOptions, GdOptions, Planner};
use web_time::Instant;

use super::heatmap::{Correlation, HeatmapScore};
use super::{default_models, load, report_seed};

/// GD starts per plan in the restarts column.
const ALL_RESTARTS: usize = 4;

/// The name of the heatmap table's reference row.
const REFERENCE: &str = "straight-line distance (reference)";

/// The paragraph under "Two pair protocols".
const PROTOCOLS: &str = "*Paper pairs* (every table but this one): a held-out episode of the data's policy \
    (random; PushT's scripted expert) and length (Wall 50 steps, the others 100) at a uniform offset, its 25 actions replayed; start = the segment's \
    first state, goal = its last; no filter, no redraw (the paper's `goal_source: dset`, `goal_H: 25`). *Crossing \
    pairs* (`eval --pairs crossing`): each env's own harder sampler — Wall's are 25-step walks that pass through \
    the door, the mazes' and PushT's 25-step walks from a fresh start — with pairs whose start already meets the \
    goal redrawn.\n";

/// The paragraph under "MPC: success within k replans".
const WITHIN: &str = "The paper's success over MPC steps: the episodes that reached the goal within k replans (k \
    model steps, 5k env steps), % (mean over seeds; `replans` per episode in the JSON).\n";

/// The paragraph under "Why open-loop GD fails".
const CAUSES: &str = "Every pair is cut from a trajectory, so the actions that really took the simulator \
    from start to goal are known. The model prices them with the planner's own cost (`reference_cost` in `eval \
    --json`). A failed episode is the model's error when GD returned a plan the model rates cheaper than those \
    actions (it found what the model asked for, and the model was wrong), and the optimiser's when it did not (a \
    plan at least as good by the model's reckoning existed). Summed over the seeds of the GD open-loop runs \
    above.\n";

/// The paragraph under "Heatmaps".
const HEATMAPS: &str = "Per model: Spearman ρ of the squared latent distance from the goal's embedding to every \
    free cell's (agent at rest there) against the 8-connected A* geodesic distance, as `straightedge heatmap --env \
    ENV --goal-seed S`; mean and range over the goals, and the mean Pearson r. Goals inside the scene's walls are \
    skipped (the `goals` column counts the rest). *Straight-line distance*: what a latent that is the agent's \
    position would score (the squared straight-line distance from each cell's centre to the goal, against the same \
    geodesic); walls, obstacles and Teleport's jump from the right wall to the left keep it below 1, and a latent \
    above it has learned some of the scene's shortest paths, not only where the agent is.\n";

/// One goal's heatmaps (`straightedge heatmap --json`'s shape, without the timings).
#[derive(Serialize)]
pub struct HeatmapGoal {
    env: EnvKind,
    goal: [f32; 2],
    goal_seed: u64,
    /// One per model.
    models: Vec<HeatmapScore>,
    /// The straight-line reference (the same for every model; none without models).
    position: Option<Correlation>,
}

/// A model of the table.
struct ModelRow {
    name: String,
    variant: String,
    spatial: bool,
}

/// One env's evaluations (each with the models in the order of `models`) and heatmaps.
struct EnvResults {
    env: EnvKind,
    models: Vec<ModelRow>,
    /// GD, paper pairs: open loop, MPC, MPC from cold starts.
    ol: Evaluation,
    mpc: Evaluation,
    mpc_cold: Evaluation,
    /// Open loop, paper pairs: CEM, and GD from [`ALL_RESTARTS`] starts.
    cem_ol: Evaluation,
    restart_ol: Evaluation,
    /// GD on the crossing pairs: open loop, MPC.
    x_ol: Evaluation,
    x_mpc: Evaluation,
    heat: Vec<HeatmapGoal>,
}

/// Everything RESULTS.md and RESULTS.json hold.
struct Table<'a> {
    /// The paper pairs (the crossing ones are the same but drawn by their own protocol).
    set: PairSet<'a>,
    /// Replans of an MPC episode.
    budget: usize,
    /// Goal seeds of the heatmaps.
    goal_seeds: Vec<u64>,
    /// How long the evaluations took.
    seconds: f64,
    envs: Vec<EnvResults>,
}

/// Runs `eval --all` on the shipped weights in `weights`, for the pairs of `set` (paper
/// protocol), and writes `out` and its `.json` twin.
pub fn run_all(weights: &Path, out: &Path, set: &PairSet, budget: usize) -> Result<()> {
    let started = Instant::now();
    let goal_seeds = heatmap_goal_seeds(set.salt);
    let mut envs = Vec::new();
    for env in EnvKind::ALL {
        let paths = default_models(weights, env);
        if paths.is_empty() {
            eprintln!("{env}: no shipped weights, skipped");
            continue;
        }
        let models = paths.iter().map(|p| load(p, env)).collect::<Result<Vec<_>>>()?;
        eprintln!("{env}:");
        envs.push(evaluate_env(env, &models, set, budget, &goal_seeds)?);
    }
    let table = Table { set: *set, budget, goal_seeds, seconds: started.elapsed().as_secs_f64(), envs };
    std::fs::write(out, markdown(&table)?).with_context(|| format!("cannot write {}", out.display()))?;
    let json_path = out.with_extension("json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&table.json()?)?)?;
    eprintln!("wrote {} and {}", out.display(), json_path.display());
    Ok(())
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

/// Every evaluation and the heatmaps of one env's models.
fn evaluate_env(
    env: EnvKind,
    models: &[NamedModel],
    set: &PairSet,
    budget: usize,
    goal_seeds: &[u64],
) -> Result<EnvResults> {
    let gd = Planner::Gd(GdOptions::default());
    let cem = Planner::Cem(CemOptions::default());
    let gd_restarts = Planner::Gd(GdOptions { restarts: ALL_RESTARTS, ..GdOptions::default() });
    let crossing = PairSet { protocol: PairProtocol::Crossing, ..*set };
    // The pairs are reproducible from the seeds (`eval --json` prints them); keep the file small.
    let run = |planner: &Planner, mode: Mode, set: &PairSet| {
        evaluate(env, models, planner, mode, budget, set, &mut report_seed(planner, mode))
            .map(|e| Evaluation { pairs: Vec::new(), ..e })
    };
    let ol = run(&gd, Mode::OpenLoop, set)?;
    let x_ol = run(&gd, Mode::OpenLoop, &crossing)?;
    let x_mpc = run(&gd, Mode::Mpc, &crossing)?;
    let mpc = run(&gd, Mode::Mpc, set)?;
    let mpc_cold = run(&gd, Mode::MpcCold, set)?;
    let cem_ol = run(&cem, Mode::OpenLoop, set)?;
    let restart_ol = run(&gd_restarts, Mode::OpenLoop, set)?;
    let heat = heatmaps(env, models, goal_seeds)?;
    let models = models
        .iter()
        .map(|m| ModelRow {
            name: m.name.clone(),
            variant: m.variant.clone(),
            spatial: m.model.cfg.latent == LatentKind::Spatial,
        })
        .collect();
    Ok(EnvResults { env, models, ol, mpc, mpc_cold, cem_ol, restart_ol, x_ol, x_mpc, heat })
}

/// The heatmaps of `models` for the goals of `goal_seeds`. Goals that fall inside the scene's
/// walls (another door) are skipped.
fn heatmaps(env: EnvKind, models: &[NamedModel], goal_seeds: &[u64]) -> Result<Vec<HeatmapGoal>> {
    let mut sim = env::make(env);
    let context = sim.reset(0);
    let mut goals = Vec::new();
    for &s in goal_seeds {
        let g = sim.sample_start_goal(s)?.goal;
        if let Ok(goal) = sim.place_agent(&context, g[0], g[1]) {
            goals.push((s, goal));
        }
    }
    let mut out: Vec<HeatmapGoal> = goals
        .iter()
        .map(|(s, g)| HeatmapGoal { env, goal: [g[0], g[1]], goal_seed: *s, models: Vec::new(), position: None })
        .collect();
    for m in models {
        let emb = heatmap::GridEmbedding::new(&m.model, sim.as_ref(), &context)?;
        for ((_, goal), o) in goals.iter().zip(&mut out) {
            let h = heatmap::heatmap(&m.model, sim.as_ref(), &emb, goal)?;
            o.models.push(HeatmapScore::of(m, &h, None));
            o.position = Some(Correlation::position(&h));
        }
    }
    Ok(out)
}

impl Table<'_> {
    /// RESULTS.json: per env its heatmaps, then its evaluations. Through `serde_json::Value`, as
    /// `eval --json`, so keys are sorted and f32 values print as their f64 expansion.
    fn json(&self) -> Result<Vec<serde_json::Value>> {
        let mut json = Vec::new();
        for e in &self.envs {
            for h in &e.heat {
                json.push(serde_json::to_value(h)?);
            }
            for b in [&e.ol, &e.mpc, &e.mpc_cold, &e.cem_ol, &e.restart_ol, &e.x_ol, &e.x_mpc] {
                json.push(serde_json::to_value(b)?);
            }
        }
        Ok(json)
    }
}

/// The rows of each table, every env's in turn.
#[derive(Default)]
struct Rows {
    success: String,
    protocols: String,
    within: String,
    planners: String,
    causes: String,
    heatmaps: String,
}

/// RESULTS.md.
fn markdown(t: &Table) -> Result<String> {
    // The replans after which MPC's success so far is reported.
    let mut steps: Vec<usize> = [1, 2, 3, 5, 10, t.budget].into_iter().filter(|&k| k <= t.budget).collect();
    steps.dedup();
    let mut rows = Rows::default();
    for e in &t.envs {
        env_rows(e, &steps, &mut rows)?;
    }
    let which = if t.set.salt == EVAL_SALT { "evaluation" } else { "validation" };
    let seeds = t.set.seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    let (episodes, seconds, budget, env_steps) = (t.set.episodes, t.seconds, t.budget, t.budget * 5);
    let (r, noisy) = (ALL_RESTARTS, ALL_RESTARTS - 1);
    let goals = t.goal_seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    let ks = steps.iter().map(|k| format!("k = {k}")).collect::<Vec<_>>().join(" | ");
    let mut text = String::new();
    writeln!(text, "# Results\n")?;
    writeln!(
        text,
        "Generated by `straightedge eval --all --out RESULTS.md` ({episodes} episodes × seeds {seeds} of the \
        {which} pairs; {seconds:.0} s on this machine). Success is the simulator's `is_success`: open loop on the \
        state after all 25 env steps; MPC replans every model step (5 env steps), each plan starting from the \
        previous one without the chunk executed (the zero action appended, as the paper's code does; *MPC, cold*: \
        every plan from the zero action), stops when the state at the end of an executed chunk is at the goal (the \
        paper's evaluator; a goal passed mid-chunk does not count), and has a budget of {budget} replans \
        ({env_steps} env steps). Success is mean ± std over seeds, in %. Plan time is per plan, with the episodes \
        of a seed batched into one optimisation (native, release build). Paper numbers: Table 1, ResNet from \
        scratch, GD, global (1 × 384) or spatial (14 × 14 × 8) latents as the model's (their environments at 224 \
        px; a reference, not an identity).\n"
    )?;
    writeln!(
        text,
        "## Planning success (GD: Adam, lr 0.1, 100 steps, cosine decay, zero init (MPC: warm-started), H = 5)\n"
    )?;
    table(
        &mut text,
        "| env | model | open loop % | MPC % | MPC, cold % | paper OL / MPC % | OL ms/plan | MPC ms/plan |",
        &rows.success,
    )?;
    writeln!(text, "## Two pair protocols (GD)\n")?;
    writeln!(text, "{PROTOCOLS}")?;
    table(&mut text, "| env | model | paper OL % | paper MPC % | crossing OL % | crossing MPC % |", &rows.protocols)?;
    writeln!(text, "## MPC: success within k replans (GD, the MPC column above)\n")?;
    writeln!(text, "{WITHIN}")?;
    table(&mut text, &format!("| env | model | {ks} |"), &rows.within)?;
    writeln!(text, "## GD versus CEM (open loop; CEM 200 samples, top 30, 10 iterations)\n")?;
    writeln!(
        text,
        "GD × {r}: the same GD run from {r} starts per plan in one batch (the zero plan and {noisy} noisy ones, std \
        1 in normalised units), keeping the result the model predicts cheapest (`eval --restarts {r}`; not the \
        paper's planner).\n"
    )?;
    table(
        &mut text,
        &format!("| env | model | GD % | GD ms/plan | GD × {r} % | GD × {r} ms/plan | CEM % | CEM ms/plan |"),
        &rows.planners,
    )?;
    writeln!(text, "## Why open-loop GD fails: the model or the optimiser\n")?;
    writeln!(text, "{CAUSES}")?;
    table(
        &mut text,
        "| env | model | failures | the model's | the optimiser's | mean cost: plan / the pair's actions |",
        &rows.causes,
    )?;
    writeln!(text, "## Heatmaps (latent vs geodesic distance; scene of reset seed 0, goal seeds {goals})\n")?;
    writeln!(text, "{HEATMAPS}")?;
    table(&mut text, "| env | model | Spearman ρ mean | ρ range | Pearson r mean | goals |", &rows.heatmaps)?;
    Ok(text)
}

/// A Markdown table: `header`, its separator line, then `rows` (each ending in a newline) and a
/// blank line.
fn table(text: &mut String, header: &str, rows: &str) -> std::fmt::Result {
    let columns = header.matches(" | ").count() + 1;
    writeln!(text, "{header}\n|{}\n{rows}", "---|".repeat(columns))
}

/// One env's rows of every table.
fn env_rows(e: &EnvResults, steps: &[usize], rows: &mut Rows) -> std::fmt::Result {
    let env = e.env;
    let pick = |i: usize| {
        e.heat.iter().map(move |h| h.models.get(i).map(|s| Correlation { spearman: s.spearman, pearson: s.pearson }))
    };
    let heat_rows = e
        .models
        .iter()
        .enumerate()
        .map(|(i, m)| (m.name.as_str(), pick(i).collect::<Vec<_>>()))
        .chain([(REFERENCE, e.heat.iter().map(|h| h.position).collect())]);
    for (name, corr) in heat_rows {
        // Undefined correlations (NaN: a constant series) count as no goal.
        let of =
            |f: fn(&Correlation) -> f64| corr.iter().flatten().map(f).filter(|x| x.is_finite()).collect::<Vec<_>>();
        let (rho, r) = (of(|c| c.spearman), of(|c| c.pearson));
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        let (lo, hi) = rho.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        let (rho_mean, r_mean, goals) = (mean(&rho), mean(&r), rho.len());
        writeln!(rows.heatmaps, "| {env} | {name} | {rho_mean:.2} | {lo:.2} – {hi:.2} | {r_mean:.2} | {goals} |")?;
    }
    for (i, m) in e.models.iter().enumerate() {
        let name = &m.name;
        let (o, p, c, r) = (&e.ol.results[i], &e.mpc.results[i], &e.cem_ol.results[i], &e.restart_ol.results[i]);
        let paper = paper_row(env, &m.variant, m.spatial);
        let (cold, o_ms, p_ms) = (pct(&e.mpc_cold.results[i]), o.plan_ms_mean, p.plan_ms_mean);
        writeln!(
            rows.success,
            "| {env} | {name} | {} | {} | {cold} | {paper} | {o_ms:.1} | {p_ms:.1} |",
            pct(o),
            pct(p)
        )?;
        writeln!(
            rows.planners,
            "| {env} | {name} | {} | {:.1} | {} | {:.1} | {} | {:.1} |",
            pct(o),
            o.plan_ms_mean,
            pct(r),
            r.plan_ms_mean,
            pct(c),
            c.plan_ms_mean
        )?;
        writeln!(rows.causes, "| {env} | {name} | {} |", causes(&o.per_seed))?;
        let (x_ol, x_mpc) = (pct(&e.x_ol.results[i]), pct(&e.x_mpc.results[i]));
        writeln!(rows.protocols, "| {env} | {name} | {} | {} | {x_ol} | {x_mpc} |", pct(o), pct(p))?;
        let within: Vec<String> = steps
            .iter()
            .map(|&k| {
                let rates: Option<Vec<f64>> = p.per_seed.iter().map(|r| r.success_within(k)).collect();
                rates.map_or("—".into(), |v| format!("{:.1}", 100.0 * eval::mean_std(&v).0))
            })
            .collect();
        writeln!(rows.within, "| {env} | {name} | {} |", within.join(" | "))?;
    }
    Ok(())
}

/// "mean ± std" of a model's success, in %.
fn pct(r: &ModelResult) -> String {
    format!("{:.1} ± {:.1}", 100.0 * r.success_mean, 100.0 * r.success_std)
}

/// The "failures | the model's | the optimiser's | mean costs" cells of one model's open-loop
/// runs (one per seed, summed), or dashes without reference costs.
fn causes(runs: &[SeedRun]) -> String {
    let split: Option<Vec<(usize, usize, usize)>> = runs.iter().map(SeedRun::failures_by_cause).collect();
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

/// The paper's Table 1 row (`eval::paper`) as the table prints it: "OL / MPC", or — where the
/// paper has none.
fn paper_row(env: EnvKind, variant: &str, spatial: bool) -> String {
    match straightedge::eval::paper::table1(env, variant != "plain", spatial) {
        Some(r) => format!("{:.1} / {:.1}", r.open_loop, r.mpc),
        None => "—".into(),
    }
}
