//! `probe`: how well ridge and k-NN read-outs recover the true state from each model's latent on
//! held-out episodes (R² per target; [`straightedge::eval::probe`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use straightedge::env::EnvKind;
use straightedge::eval::probe::{self, ProbeSet, FRAME_STRIDE};

use super::{load, model_paths};

/// `probe`'s arguments.
#[derive(Args)]
pub struct ProbeArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Comma-separated weights files (default: the shipped straight and plain).
    #[arg(long, visible_alias = "model")]
    models: Option<String>,
    /// Fresh episodes of the env's paper data (its policy and length), every 5th frame taken; one
    /// in five is held out.
    #[arg(long, default_value_t = 200)]
    episodes: usize,
    /// Seed of the episodes (salted, so they never coincide with gen-data's).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Probe the whole latent, the proprio embedding included (default: the visual latent).
    #[arg(long)]
    full: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Folder of the shipped weights.
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
}

/// A score as the table shows it ("—" for a target constant on the held-out rows).
fn cell(r2: Option<f64>) -> String {
    r2.map_or_else(|| "—".into(), |v| format!("{v:.3}"))
}

impl ProbeArgs {
    /// Probes each model on the same held-out frames; prints a table of R² (JSON with --json).
    pub fn run(self) -> Result<()> {
        let paths = model_paths(self.models.as_deref(), &self.weights, self.env)?;
        let set = ProbeSet::held_out(self.env, self.seed, self.episodes, FRAME_STRIDE)?;
        let names = probe::target_names(self.env);
        let latent = if self.full { "full" } else { "visual" };
        let mut rows = Vec::new();
        let mut models = Vec::new();
        for p in &paths {
            let m = load(p, self.env)?;
            let t0 = Instant::now();
            let r = probe::probe_model(&m.model, &set, self.full)?;
            eprintln!(
                "{}: {latent} latent ({} dims), {} fit / {} held-out frames, {:.1} s",
                m.name,
                r.dim,
                r.fit_rows,
                r.held_rows,
                t0.elapsed().as_secs_f64()
            );
            for (readout, scores) in [("ridge", &r.ridge), ("k-NN", &r.knn)] {
                let cells: Vec<String> = scores.iter().map(|&s| cell(s)).collect();
                rows.push(format!("| {} | {readout} | {} |", m.name, cells.join(" | ")));
            }
            let mut v = serde_json::to_value(&r)?;
            v["model"] = m.name.into();
            v["variant"] = m.variant.into();
            models.push(v);
        }
        if self.json {
            let out = serde_json::json!({
                "env": self.env.name(),
                "seed": self.seed,
                "episodes": self.episodes,
                "frame_stride": FRAME_STRIDE,
                "latent": latent,
                "knn_k": probe::KNN_K,
                "models": models,
            });
            println!("{out}");
        } else {
            println!("| model | read-out | {} |", names.join(" | "));
            println!("|---|---|{}", "---|".repeat(names.len()));
            for row in rows {
                println!("{row}");
            }
        }
        Ok(())
    }
}
