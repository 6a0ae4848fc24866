//! `geodesic`: the ground-truth shortest-path distance map from a goal.

use anyhow::{bail, Result};
use clap::Args;
use straightedge::env::geodesic::{distance_map, Neighbors};
use straightedge::env::{make, rng, EnvKind};

use super::parse_xy;

/// `geodesic`'s arguments.
#[derive(Args)]
pub struct GeodesicArgs {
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
}

impl GeodesicArgs {
    /// Computes the map on the env's fine grid of free cells and prints it as JSON.
    pub fn run(self) -> Result<()> {
        let neighbors = Neighbors::from_count(self.neighbors)?;
        let mut sim = make(self.env);
        let context = sim.reset(self.seed);
        let goal = match (&self.goal, self.goal_seed) {
            (Some(g), _) => parse_xy(g)?,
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
            "env": self.env.name(),
            "goal": map.goal,
            "neighbors": map.neighbors,
            "grid": {"width": map.grid.width, "height": map.grid.height, "x0": map.grid.x0, "y0": map.grid.y0},
            "cell_size": map.grid.cell,
            "distances": rows,
        });
        println!("{}", serde_json::to_string(&out)?);
        Ok(())
    }
}
