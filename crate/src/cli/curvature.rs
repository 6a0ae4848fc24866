//! `curvature`: cosine similarity of successive latent velocities on held-out trajectories
//! (the paper's Fig. 5), beside the same statistic on the true pose.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use straightedge::env::{make, EnvKind};
use straightedge::eval::curvature;
use straightedge::model::{weights, CurvKind};

/// `curvature`'s arguments.
#[derive(Args)]
pub struct CurvatureArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Weights file.
    #[arg(long)]
    model: PathBuf,
    /// Seed of the held-out trajectories (salted, so they never coincide with gen-data's).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of trajectories.
    #[arg(long, default_value_t = 100)]
    trajectories: usize,
    /// Env steps per trajectory.
    #[arg(long, default_value_t = 50)]
    steps: usize,
    /// Curvature variant measured (default: the one the model was trained with).
    #[arg(long)]
    curv: Option<CurvKind>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// The `q` quantile of sorted values, interpolated linearly (NaN for none).
fn quantile(sorted: &[f32], q: f64) -> f32 {
    if sorted.is_empty() {
        return f32::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    let w = (pos - lo as f64) as f32;
    sorted[lo] * (1.0 - w) + sorted[hi] * w
}

/// Mean, quartiles and count of a set of cosines.
fn summary(mut c: Vec<f32>) -> serde_json::Value {
    c.sort_by(f32::total_cmp);
    serde_json::json!({
        "mean": c.iter().sum::<f32>() / c.len().max(1) as f32,
        "q25": quantile(&c, 0.25),
        "median": quantile(&c, 0.5),
        "q75": quantile(&c, 0.75),
        "pairs": c.len(),
    })
}

impl CurvatureArgs {
    /// Measures the model's cosines and the pose's and prints them as JSON.
    pub fn run(self) -> Result<()> {
        let bytes = std::fs::read(&self.model).with_context(|| format!("cannot read {}", self.model.display()))?;
        let wm = weights::load(&bytes, Some(self.env))?;
        let mut sim = make(self.env);
        let states = curvature::held_out_trajectories(sim.as_mut(), self.seed, self.trajectories, self.steps)?;
        let curv = self.curv.unwrap_or(wm.cfg.curv);
        if curv == CurvKind::Agg && wm.cfg.agg_dim == 0 {
            bail!("--curv agg: {} has global latents and no aggregation head", self.model.display());
        }
        let mut out = summary(curvature::trajectory_cosines(&wm, sim.as_ref(), &states, curv)?);
        out["env"] = self.env.name().into();
        out["model"] = self.model.display().to_string().into();
        out["curv"] = curv.name().into();
        out["trajectories"] = self.trajectories.into();
        // The same statistic on the true pose of the same frames (EnvKind::pose): what an
        // isometric linear map of the pose would score.
        out["pose"] = summary(curvature::pose_cosines(self.env, &states, wm.cfg.frameskip)?);
        println!("{out}");
        Ok(())
    }
}
