//! `heatmap`: the latent distance to a goal over every free cell, against the geodesic distance
//! (and the straight-line reference).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use straightedge::env::{self, EnvKind};
use straightedge::eval::{figure, heatmap};
use web_time::Instant;

use straightedge::eval::evaluation::NamedModel;

use super::{load, model_paths, GoalArgs};

/// `heatmap`'s arguments.
#[derive(Args)]
pub struct HeatmapArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    #[command(flatten)]
    goal: GoalArgs,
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

/// How well distances to the goal follow the geodesic: Spearman ρ and Pearson r.
#[derive(Clone, Copy, Serialize)]
pub struct Correlation {
    /// Spearman ρ.
    pub spearman: f64,
    /// Pearson r.
    pub pearson: f64,
}

impl Correlation {
    /// The straight-line reference of a heatmap (a latent that is the agent's position).
    pub fn position(h: &heatmap::Heatmap) -> Self {
        Correlation { spearman: h.position_spearman, pearson: h.position_pearson }
    }
}

/// One model's heatmap scores.
#[derive(Serialize)]
pub struct HeatmapScore {
    /// File stem.
    pub model: String,
    /// straight / plain.
    pub variant: String,
    /// Spearman ρ of latent vs geodesic distance.
    pub spearman: f64,
    /// Pearson r of the same.
    pub pearson: f64,
    /// Time to encode the grid of cells (ms; `heatmap` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid_encode_ms: Option<f64>,
}

impl HeatmapScore {
    /// The scores of `m`'s heatmap `h`.
    pub fn of(m: &NamedModel, h: &heatmap::Heatmap, grid_encode_ms: Option<f64>) -> Self {
        HeatmapScore {
            model: m.name.clone(),
            variant: m.variant.clone(),
            spearman: h.spearman,
            pearson: h.pearson,
            grid_encode_ms,
        }
    }
}

/// `heatmap --json`.
#[derive(Serialize)]
struct HeatmapReport {
    env: EnvKind,
    goal: [f32; 2],
    models: Vec<HeatmapScore>,
    /// The straight-line reference (none without models).
    position: Option<Correlation>,
}

impl HeatmapArgs {
    /// Computes each model's heatmap for the goal; writes the panels (--out) and prints the
    /// correlations (JSON with --json).
    pub fn run(self) -> Result<()> {
        let mut sim = env::make(self.env);
        let context = sim.reset(self.seed);
        let [gx, gy] = self.goal.xy(sim.as_mut())?;
        let goal = sim.place_agent(&context, gx, gy)?;
        let paths = model_paths(self.models.as_deref(), &self.weights, self.env)?;
        let mut panels = Vec::new();
        let mut models = Vec::new();
        let mut geo = None;
        let mut position = None;
        for p in &paths {
            let m = load(p, self.env)?;
            let t = Instant::now();
            let emb = heatmap::GridEmbedding::new(&m.model, sim.as_ref(), &context)?;
            let encode_ms = t.elapsed().as_secs_f64() * 1e3;
            let h = heatmap::heatmap(&m.model, sim.as_ref(), &emb, &goal)?;
            models.push(HeatmapScore::of(&m, &h, Some(encode_ms)));
            position = Some(Correlation::position(&h));
            panels.push(h.latent);
            geo = Some(h.geodesic);
        }
        let geo = geo.context("no model")?;
        panels.push(geo.distances.clone());
        if let Some(out) = &self.out {
            std::fs::write(out, figure::heatmap_panels(&geo.grid, &panels, [gx, gy])?)
                .with_context(|| format!("cannot write {}", out.display()))?;
            eprintln!(
                "wrote {} (panels: {}, geodesic)",
                out.display(),
                paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
            );
        }
        if self.json {
            let report = HeatmapReport { env: self.env, goal: [gx, gy], models, position };
            // Through a JSON value, as before: keys sorted, f32 values as their f64 expansion.
            println!("{}", serde_json::to_value(&report)?);
        } else {
            let line = |name: &str, spearman: f64, pearson: f64| {
                println!("{name}: Spearman ρ {spearman:.3}, Pearson r {pearson:.3}")
            };
            for m in &models {
                line(&m.model, m.spearman, m.pearson);
            }
            let p = position.context("no model")?;
            line("straight-line distance (reference)", p.spearman, p.pearson);
        }
        Ok(())
    }
}
