//! `gen-data`: trajectories (frames, actions, true states) as a safetensors dataset.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use straightedge::env::dataset::{self, Frames, PaperData, Policy};
use straightedge::env::EnvKind;

/// `gen-data`'s arguments.
#[derive(Args)]
pub struct GenDataArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// The env's paper data (`dataset::PaperData`: its episodes, steps, policy and frame
    /// storage), in place of --steps, --policy and --frames; --episodes N takes the first N
    /// of its episodes instead of all.
    #[arg(long, conflicts_with_all = ["steps", "policy", "frames"])]
    paper: bool,
    /// Number of trajectories.
    #[arg(long, required_unless_present = "paper")]
    episodes: Option<usize>,
    /// Actions per trajectory.
    #[arg(long, required_unless_present = "paper")]
    steps: Option<usize>,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Frame side in pixels.
    #[arg(long, default_value_t = 64)]
    image_size: usize,
    /// Fraction of trajectories steered through Wall's door (wall only; 0: all random walks).
    #[arg(long, default_value_t = 0.0)]
    cross_rate: f32,
    /// Who acts: random (every env's exploration) or expert (pusht only: a scripted, noisy
    /// pusher that keeps the block moving).
    #[arg(long, value_enum, default_value_t = Policy::Random)]
    policy: Policy,
    /// stored (every frame in the file) or rendered (states only, each frame rendered from its
    /// state when training reads it: for data too large to hold as pixels).
    #[arg(long, value_enum, default_value_t = Frames::Stored)]
    frames: Frames,
    /// Output path (.safetensors).
    #[arg(long)]
    out: PathBuf,
}

impl GenDataArgs {
    /// Generates the episodes (with a progress bar) and writes the dataset.
    pub fn run(self) -> Result<()> {
        let GenDataArgs { env, paper, episodes, steps, seed, image_size, cross_rate, mut policy, mut frames, out } =
            self;
        let (episodes, steps) = if paper {
            let d = PaperData::of(env);
            (policy, frames) = (d.policy, d.frames);
            (episodes.unwrap_or(d.episodes), d.steps)
        } else {
            // clap requires both without --paper.
            (episodes.context("--episodes is required")?, steps.context("--steps is required")?)
        };
        if policy == Policy::Expert && env != EnvKind::Pusht {
            bail!("--policy expert is for --env pusht only (a scripted pusher); {env} has the random policy only");
        }
        let bar = ProgressBar::new(episodes as u64);
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} episodes {elapsed_precise} eta {eta}")?
                .progress_chars("=> "),
        );
        bar.set_prefix(format!("gen-data {env}"));
        let t0 = std::time::Instant::now();
        let data =
            dataset::generate_with_policy(env, policy, frames, episodes, steps, seed, image_size, cross_rate, |n| {
                bar.set_position(n as u64)
            })?;
        bar.finish();
        let gen_s = t0.elapsed().as_secs_f64();
        let bytes = data.to_safetensors()?;
        std::fs::write(&out, &bytes).with_context(|| format!("cannot write {}", out.display()))?;
        eprintln!(
            "wrote {} ({} episodes x {} steps, {:.1} MB) in {:.1} s generation + {:.1} s writing",
            out.display(),
            episodes,
            steps,
            bytes.len() as f64 / 1e6,
            gen_s,
            t0.elapsed().as_secs_f64() - gen_s
        );
        eprintln!(
            "{policy} policy: {:.1} episodes/s at {image_size} px, frames {}",
            episodes as f64 / gen_s,
            frames.name()
        );
        if let Some(f) = data.block_moving_fraction() {
            eprintln!(
                "the block moves in {:.1} % of the {} env steps (origin > 0.5 px or angle > 0.01 rad)",
                100.0 * f,
                episodes * steps
            );
        }
        Ok(())
    }
}
