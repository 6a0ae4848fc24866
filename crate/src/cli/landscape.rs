//! `landscape`: the action-space loss landscape of one evaluation pair: the first action fixed on
//! a grid, the rest optimised by GD.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use straightedge::env::{self, EnvKind};
use straightedge::eval::{self, figure, sim, EVAL_SALT};
use straightedge::plan::{self, Bounds, GdOptions, Planner};
use web_time::Instant;

use super::{load, model_paths};

/// `landscape`'s arguments.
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

impl LandscapeArgs {
    /// Computes each model's landscape; writes the panels (--out) and prints JSON (--json).
    pub fn run(self) -> Result<()> {
        let paths = model_paths(self.models.as_deref(), &self.weights, self.env)?;
        let pairs = eval::pairs(self.env, 0, self.pair + 1, EVAL_SALT)?;
        let pair = &pairs[self.pair];
        let sim = env::make(self.env);
        let space = sim.action_space();
        let grid = env::Grid {
            x0: space.low[0],
            y0: space.low[1],
            cell: (space.high[0] - space.low[0]) / self.side as f32,
            width: self.side,
            height: self.side,
        };
        let mut panels = Vec::new();
        let mut models = Vec::new();
        let mut star = [f32::NAN, f32::NAN];
        for p in &paths {
            let m = load(p, self.env)?;
            let fast = plan::fast::FastRollout::new(&m.model)?;
            let bounds = Bounds::for_model(&m.model, &space);
            let z0 = sim::observe(&m.model, sim.as_ref(), &[&pair.start])?;
            let zg = sim::observe(&m.model, sim.as_ref(), &[&pair.goal])?;
            let t = Instant::now();
            let fs = m.model.cfg.frameskip;
            let values = plan::landscape::landscape(
                &fast,
                &z0,
                &zg,
                &bounds,
                &plan::landscape::Grid {
                    side: self.side,
                    cells: 0..self.side * self.side,
                    low: space.low,
                    high: space.high,
                },
                |ax, ay| m.model.normalize_actions(&[ax, ay].repeat(fs)),
                &GdOptions::default(),
            )?;
            let ms = t.elapsed().as_secs_f64() * 1e3;
            let free = &GdOptions::default();
            let best = Planner::Gd(free.clone()).plan(&fast, &z0, &zg, &bounds)?;
            let raw = sim::raw_actions(&m.model, &best.plans[0].chunks);
            let mean_first = [0, 1].map(|k| raw[..fs].iter().map(|a| a[k]).sum::<f32>() / fs as f32);
            if star[0].is_nan() {
                star = mean_first;
            }
            let (lo, hi) = values.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
            eprintln!("{}: landscape {}×{} in {ms:.0} ms, min {lo:.4}, max {hi:.4}", m.name, self.side, self.side);
            models.push(serde_json::json!({
                "model": m.name,
                "variant": m.variant,
                "min": lo,
                "max": hi,
                "ms": ms,
                "values": values,
                "gd_first_action": mean_first,
            }));
            panels.push(values.into_iter().map(Some).collect::<Vec<_>>());
        }
        if let Some(out) = &self.out {
            std::fs::write(out, figure::heatmap_panels(&grid, &panels, star)?)
                .with_context(|| format!("cannot write {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        let out = serde_json::json!({
            "env": self.env.name(),
            "pair": pair,
            "side": self.side,
            "action_low": space.low,
            "action_high": space.high,
            "models": models,
        });
        if self.json {
            println!("{out}");
        }
        Ok(())
    }
}
