//! Latent-distance heatmaps: the squared latent distance from a goal's embedding to the embedding
//! of the agent placed (at rest) at every free grid cell, beside the geodesic distance, with
//! their rank and linear correlations. The grid embedding is computed once per context and
//! reused for every goal.

use serde::Serialize;

use super::sim;
use crate::env::geodesic::{self, GeodesicMap, Neighbors};
use crate::env::{Environment, Grid};
use crate::model::WorldModel;
use crate::{Error, Result};

/// Embeddings of the agent at every free cell of an env's grid, for one context (door, block).
#[derive(Clone, Debug)]
pub struct GridEmbedding {
    /// The grid.
    pub grid: Grid,
    /// The state the agent was placed into.
    pub context: Vec<f32>,
    /// `latents[k · D ..]` for the k-th free cell; `index[j · width + i]` = k or `None`.
    pub index: Vec<Option<usize>>,
    /// Row-major latents of the free cells.
    pub latents: Vec<f32>,
    /// Latent size.
    pub dim: usize,
    /// Per-dimension weights of the distance: the planning cost's ([`Config::cost_weights`];
    /// `None`: every dimension alike).
    ///
    /// [`Config::cost_weights`]: crate::model::Config::cost_weights
    pub weights: Option<Vec<f32>>,
}

impl GridEmbedding {
    /// Places the agent at each free cell centre of `env.grid()` and encodes the frames.
    pub fn new(model: &WorldModel, env: &dyn Environment, context: &[f32]) -> Result<Self> {
        let grid = env.grid();
        let free = geodesic::free_mask(env, context, &grid);
        let mut index = vec![None; free.len()];
        let mut states = Vec::new();
        for j in 0..grid.height {
            for i in 0..grid.width {
                if free[j * grid.width + i] {
                    let [x, y] = grid.center(i, j);
                    if let Ok(s) = env.place_agent(context, x, y) {
                        index[j * grid.width + i] = Some(states.len());
                        states.push(s);
                    }
                }
            }
        }
        let dim = model.cfg.latent_dim;
        let refs: Vec<&[f32]> = states.iter().map(Vec::as_slice).collect();
        let latents = sim::observe(model, env, &refs)?.flatten_all()?.to_vec1::<f32>()?;
        Ok(GridEmbedding { grid, context: context.to_vec(), index, latents, dim, weights: model.cfg.cost_weights() })
    }

    /// Squared latent distance from `goal` to every cell (`None` where blocked), weighted as the
    /// planning cost weighs the latent's parts.
    pub fn distances(&self, goal: &[f32]) -> Result<Vec<Option<f32>>> {
        if goal.len() != self.dim || goal.iter().any(|v| !v.is_finite()) {
            return Err(Error::InvalidArgument(format!("the goal latent must be {} finite numbers", self.dim)));
        }
        Ok(self
            .index
            .iter()
            .map(|k| {
                k.map(|k| {
                    let z = &self.latents[k * self.dim..][..self.dim];
                    match &self.weights {
                        None => z.iter().zip(goal).map(|(a, b)| (a - b) * (a - b)).sum(),
                        Some(w) => z.iter().zip(goal).zip(w).map(|((a, b), w)| w * (a - b) * (a - b)).sum(),
                    }
                })
            })
            .collect())
    }
}

/// One model's heatmap for one goal.
#[derive(Clone, Debug, Serialize)]
pub struct Heatmap {
    /// Squared latent distance per cell, row-major (`None`: blocked).
    pub latent: Vec<Option<f32>>,
    /// Geodesic distance per cell (`None`: blocked or unreachable).
    pub geodesic: GeodesicMap,
    /// Spearman ρ of latent vs geodesic distance over the cells where both exist.
    pub spearman: f64,
    /// Pearson r over the same cells.
    pub pearson: f64,
    /// The reference a latent that is the agent's position would score: Spearman ρ of the squared
    /// straight-line distance from each cell's centre to the goal against the geodesic, over the
    /// same cells. Walls, obstacles and Teleport's jump keep it below 1; a latent above it has
    /// learned some of the scene's shortest paths, not only where the agent is.
    pub position_spearman: f64,
    /// Pearson r of the same.
    pub position_pearson: f64,
}

/// The heatmap of `goal` (a full state; its agent position is the geodesic target) against a
/// cached grid embedding of the same context.
pub fn heatmap(model: &WorldModel, env: &dyn Environment, emb: &GridEmbedding, goal: &[f32]) -> Result<Heatmap> {
    crate::env::check_state_shape(env.state_names(), goal)?;
    let geo = geodesic::distance_map_on(env, &emb.context, emb.grid, [goal[0], goal[1]], Neighbors::Eight)?;
    let zg = sim::observe(model, env, &[goal])?.flatten_all()?.to_vec1::<f32>()?;
    let latent = emb.distances(&zg)?;
    let (mut a, mut b, mut p) = (Vec::new(), Vec::new(), Vec::new());
    for (k, (l, g)) in latent.iter().zip(&geo.distances).enumerate() {
        if let (Some(l), Some(g)) = (l, g) {
            let [x, y] = emb.grid.center(k % emb.grid.width, k / emb.grid.width);
            a.push(f64::from(*l));
            b.push(f64::from(*g));
            p.push(f64::from((x - goal[0]).powi(2) + (y - goal[1]).powi(2)));
        }
    }
    // Both Spearman ρ rank the same geodesic distances: rank them once (this runs per new goal).
    let geo_ranks = super::ranks(&b);
    Ok(Heatmap {
        spearman: super::pearson(&super::ranks(&a), &geo_ranks),
        pearson: super::pearson(&a, &b),
        position_spearman: super::pearson(&super::ranks(&p), &geo_ranks),
        position_pearson: super::pearson(&p, &b),
        latent,
        geodesic: geo,
    })
}
