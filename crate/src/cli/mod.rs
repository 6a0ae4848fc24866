//! The subcommands of the `straightedge` CLI, one file each (an `XArgs` struct with
//! `fn run(self)`), and what they share: loading weights files, the shipped models of an env,
//! comma-separated lists, goals (`--goal X,Y` or `--goal-seed S`) and atomic writes.

pub mod bench;
pub mod conditioning;
pub mod curvature;
pub mod eval;
pub mod gen_data;
pub mod geodesic;
pub mod heatmap;
pub mod landscape;
pub mod manifest;
pub mod probe;
pub mod render;
mod results;
pub mod rollout;
pub mod train;

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use straightedge::env::{EnvKind, Environment};
use straightedge::eval::evaluation::NamedModel;
use straightedge::eval::{Mode, SeedRun};
use straightedge::plan::Planner;

/// Loads a weights file, checking it was trained on `env`; named by its file stem.
pub fn load(path: &Path, env: EnvKind) -> Result<NamedModel> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    NamedModel::from_bytes(&name, &bytes, env).with_context(|| path.display().to_string())
}

/// Prints a model's seed as it finishes to stderr (and, open loop, whose fault the failures
/// are): the progress of
/// [`evaluate`](straightedge::eval::evaluation::evaluate).
pub fn report_seed(planner: &Planner, mode: Mode) -> impl FnMut(&str, u64, &SeedRun) + '_ {
    move |name, seed, run| {
        eprintln!(
            "  {name} {} {} seed {seed}: {:.1}% ({:.1} ms/plan)",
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
    }
}

/// The items of a comma-separated list (`what` names the flag in errors).
pub fn parse_list<T: std::str::FromStr>(s: &str, what: &str) -> Result<Vec<T>> {
    s.split(',')
        .filter(|p| !p.trim().is_empty())
        .map(|p| p.trim().parse::<T>().map_err(|_| anyhow::anyhow!("'{p}' in {what} is not valid")))
        .collect()
}

/// Where a command's goal is: `--goal X,Y`, or `--goal-seed S`, the goal of evaluation pair S
/// (the agent's position in `sample_start_goal(S).goal`), so `geodesic` and `heatmap` of one
/// seed share a goal.
#[derive(clap::Args)]
pub struct GoalArgs {
    /// Goal position "X,Y" in world units.
    #[arg(long, conflicts_with = "goal_seed", allow_hyphen_values = true)]
    goal: Option<String>,
    /// The goal of evaluation pair S instead (the agent's position in it).
    #[arg(long)]
    goal_seed: Option<u64>,
}

impl GoalArgs {
    /// The goal's position in `sim`'s world units.
    pub fn xy(&self, sim: &mut dyn Environment) -> Result<[f32; 2]> {
        match (&self.goal, self.goal_seed) {
            (Some(g), _) => parse_xy(g),
            (None, Some(s)) => {
                let g = sim.sample_start_goal(s)?.goal;
                Ok([g[0], g[1]])
            }
            (None, None) => bail!("give --goal X,Y or --goal-seed S"),
        }
    }
}

/// A `--goal X,Y` in world units.
fn parse_xy(s: &str) -> Result<[f32; 2]> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        bail!("--goal must be X,Y (two numbers), got '{s}'");
    }
    let n = |p: &str| p.trim().parse::<f32>().with_context(|| format!("'{p}' in --goal is not a number"));
    Ok([n(parts[0])?, n(parts[1])?])
}

/// The shipped models of `env` in `dir`: global straight and plain, then spatial ones if any.
pub fn default_models(dir: &Path, env: EnvKind) -> Vec<PathBuf> {
    ["global", "spatial"]
        .iter()
        .flat_map(|l| ["straight", "plain"].map(|v| dir.join(format!("{}-{l}-{v}.safetensors", env.name()))))
        .filter(|p| p.exists())
        .collect()
}

/// `--models A,B` if given, else the shipped straight and plain models of `env` in `dir`.
pub fn model_paths(models: Option<&str>, dir: &Path, env: EnvKind) -> Result<Vec<PathBuf>> {
    let paths: Vec<PathBuf> = match models {
        Some(list) => list.split(',').map(PathBuf::from).collect(),
        None => default_models(dir, env),
    };
    if paths.is_empty() {
        bail!("no models given and none shipped for {env} in {}", dir.display());
    }
    Ok(paths)
}

/// Writes `bytes` to `path` through a temporary file beside it, so a reader never sees half a
/// file (creating the folder if needed).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
