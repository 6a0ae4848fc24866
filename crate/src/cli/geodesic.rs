//! `geodesic`: the ground-truth shortest-path distance map from a goal.

use anyhow::Result;
use clap::Args;
use straightedge::env::geodesic::{distance_map, Neighbors};
use straightedge::env::{make, EnvKind};

use super::GoalArgs;

/// `geodesic`'s arguments.
#[derive(Args)]
pub struct GeodesicArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    #[command(flatten)]
    goal: GoalArgs,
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
        let goal = self.goal.xy(sim.as_mut())?;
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
