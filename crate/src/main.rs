//! The `straightedge` command-line tool: render frames, generate datasets, compute geodesic maps.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use straightedge::env::geodesic::{distance_map, Neighbors};
use straightedge::env::{dataset, make, rng, state_from_json, EnvKind};

#[derive(Parser)]
#[command(name = "straightedge", version, about = "Temporal straightening for latent planning: environments, world models, planners")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render one frame of an environment as PNG.
    Render {
        /// wall, umaze, medium, teleport or pusht.
        #[arg(long)]
        env: EnvKind,
        /// Reset seed (the state drawn when no --state is given, and the base for a partial one).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// State as JSON: an object of named components (missing ones come from the seed's
        /// reset) or an array in state order.
        #[arg(long)]
        state: Option<String>,
        /// Output PNG path.
        #[arg(long)]
        out: PathBuf,
        /// Side of the square image in pixels.
        #[arg(long, default_value_t = 256)]
        size: usize,
    },
    /// Generate random trajectories (frames, actions, true states) as a safetensors dataset.
    GenData {
        /// wall, umaze, medium, teleport or pusht.
        #[arg(long)]
        env: EnvKind,
        /// Number of trajectories.
        #[arg(long)]
        episodes: usize,
        /// Actions per trajectory.
        #[arg(long)]
        steps: usize,
        /// Base seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Frame side in pixels.
        #[arg(long, default_value_t = 64)]
        image_size: usize,
        /// Output path (.safetensors).
        #[arg(long)]
        out: PathBuf,
    },
    /// Ground-truth shortest-path distance map from a goal, on the env's fine grid of free cells.
    Geodesic {
        /// wall, umaze, medium, teleport or pusht.
        #[arg(long)]
        env: EnvKind,
        /// Goal position "X,Y" in world units.
        #[arg(long, conflicts_with = "goal_seed", allow_hyphen_values = true)]
        goal: Option<String>,
        /// Draw a random free goal from this seed instead.
        #[arg(long)]
        goal_seed: Option<u64>,
        /// Seed of the reset that fixes the rest of the scene (door, block).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// 4 or 8.
        #[arg(long, default_value_t = 8)]
        neighbors: u32,
        /// Print JSON (the only output format; accepted for clarity in scripts).
        #[arg(long)]
        json: bool,
    },
}

fn parse_xy(s: &str) -> Result<[f32; 2]> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        bail!("--goal must be X,Y (two numbers), got '{s}'");
    }
    let n = |p: &str| p.trim().parse::<f32>().with_context(|| format!("'{p}' in --goal is not a number"));
    Ok([n(parts[0])?, n(parts[1])?])
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render { env, seed, state, out, size } => {
            if !(8..=4096).contains(&size) {
                bail!("--size {size} is outside 8..=4096");
            }
            let mut sim = make(env);
            let base = sim.reset(seed);
            if let Some(json) = state {
                let s = state_from_json(sim.as_ref(), &json, Some(&base))?;
                sim.set_state(&s)?;
            }
            let rgba = sim.render(size);
            let img = image::RgbaImage::from_raw(size as u32, size as u32, rgba).context("frame has the wrong size")?;
            img.save_with_format(&out, image::ImageFormat::Png).with_context(|| format!("cannot write {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        Command::GenData { env, episodes, steps, seed, image_size, out } => {
            let bar = ProgressBar::new(episodes as u64);
            bar.set_style(ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} episodes {elapsed_precise} eta {eta}")?.progress_chars("=> "));
            bar.set_prefix(format!("gen-data {env}"));
            let t0 = std::time::Instant::now();
            let data = dataset::generate(env, episodes, steps, seed, image_size, |n| bar.set_position(n as u64))?;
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
        }
        Command::Geodesic { env, goal, goal_seed, seed, neighbors, json: _ } => {
            let neighbors = Neighbors::from_count(neighbors)?;
            let mut sim = make(env);
            let context = sim.reset(seed);
            let goal = match (goal, goal_seed) {
                (Some(g), _) => parse_xy(&g)?,
                (None, Some(gs)) => {
                    let grid = sim.grid();
                    let mut r = rng::rng(gs);
                    loop {
                        let x = rng::uniform(&mut r, grid.x0, grid.x0 + grid.cell * grid.width as f32);
                        let y = rng::uniform(&mut r, grid.y0, grid.y0 + grid.cell * grid.height as f32);
                        let centre = grid.cell_of(x, y).map(|(i, j)| grid.center(i, j));
                        if let Some([cx, cy]) = centre.filter(|c| sim.is_free(&context, c[0], c[1])) {
                            break [cx, cy];
                        }
                    }
                }
                (None, None) => bail!("give --goal X,Y or --goal-seed S"),
            };
            let map = distance_map(sim.as_ref(), &context, goal, neighbors)?;
            let rows: Vec<&[Option<f32>]> = map.distances.chunks(map.grid.width).collect();
            let out = serde_json::json!({
                "env": env.name(),
                "goal": map.goal,
                "neighbors": map.neighbors,
                "grid": {"width": map.grid.width, "height": map.grid.height, "x0": map.grid.x0, "y0": map.grid.y0},
                "cell_size": map.grid.cell,
                "distances": rows,
            });
            println!("{}", serde_json::to_string(&out)?);
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
