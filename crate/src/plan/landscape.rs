//! The paper's action-space loss landscape: fix the first action chunk on a grid of constant
//! raw actions, optimise the rest of the sequence by GD (all grid cells in one batch), and map
//! the minimum cost reached from each cell. Blocks of cells can be computed separately (the
//! browser splits the grid between its helper workers and reports progress between blocks).

use std::ops::Range;

use candle_core::{Device, Tensor};

use super::{gd, Bounds, Dynamics, GdOptions};
use crate::{Error, Result};

/// A rollout whose first chunk is fixed per plan: the optimiser sees only the rest.
struct WithPrefix<'a> {
    inner: &'a dyn Dynamics,
    prefix: Tensor,
}

impl Dynamics for WithPrefix<'_> {
    fn latent_dim(&self) -> usize {
        self.inner.latent_dim()
    }
    fn chunk_dim(&self) -> usize {
        self.inner.chunk_dim()
    }
    fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        self.inner.rollout(z0, &Tensor::cat(&[&self.prefix, chunks], 1)?)
    }
    fn agg_head(&self) -> Option<&crate::model::AggHead> {
        self.inner.agg_head()
    }
    fn cost_weights(&self) -> Option<Vec<f32>> {
        self.inner.cost_weights()
    }
}

/// A `side × side` grid of first chunks, of which the cells `cells` are computed, numbered row by
/// row (cell `j · side + i`). Cell (i, j) holds the raw action `low + (i + ½)/side · (high − low)`
/// per axis (i along x, j along y).
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Cells per axis (2..=64).
    pub side: usize,
    /// The cells to compute (row-major numbers, `0..side²` for the whole grid).
    pub cells: Range<usize>,
    /// The raw action at the grid's low corner.
    pub low: [f32; 2],
    /// The raw action at the grid's high corner.
    pub high: [f32; 2],
}

/// The landscape on `grid`: `first(ax, ay)` gives the normalised chunk of a cell's raw action.
/// Returns the per-cell minimum cost of the computed cells, in their order.
pub fn landscape(
    dynamics: &dyn Dynamics,
    z0: &Tensor,
    goal: &Tensor,
    bounds: &Bounds,
    grid: &Grid,
    first: impl Fn(f32, f32) -> Vec<f32>,
    opts: &GdOptions,
) -> Result<Vec<f32>> {
    let Grid { side, ref cells, low, high } = *grid;
    if opts.restarts != 1 {
        return Err(Error::InvalidArgument(format!(
            "the landscape runs one descent per cell: restarts must be 1, got {}",
            opts.restarts
        )));
    }
    if !(2..=64).contains(&side) || opts.horizon < 2 {
        return Err(Error::InvalidArgument(format!(
            "landscape needs a grid side of 2..=64 and a horizon ≥ 2 (got {side}, {})",
            opts.horizon
        )));
    }
    if cells.start >= cells.end || cells.end > side * side {
        return Err(Error::InvalidArgument(format!(
            "landscape cells {}..{} are not a non-empty range within 0..{} (side {side} squared)",
            cells.start,
            cells.end,
            side * side
        )));
    }
    let (n, c, d) = (cells.len(), dynamics.chunk_dim(), dynamics.latent_dim());
    let mut prefix = Vec::with_capacity(n * c);
    for cell in cells.clone() {
        let (i, j) = (cell % side, cell / side);
        let ax = low[0] + (i as f32 + 0.5) / side as f32 * (high[0] - low[0]);
        let ay = low[1] + (j as f32 + 0.5) / side as f32 * (high[1] - low[1]);
        let chunk = first(ax, ay);
        if chunk.len() != c {
            return Err(Error::InvalidArgument(format!(
                "first chunk has {} values, the model's have {c}",
                chunk.len()
            )));
        }
        prefix.extend(chunk);
    }
    let prefix = Tensor::from_vec(prefix, (n, 1, c), &Device::Cpu)?;
    let z0 = z0.broadcast_as((n, d))?.contiguous()?;
    let goal = goal.broadcast_as((n, d))?.contiguous()?;
    // The fused rollout computes the fixed first step once for the whole descent.
    let wrapped = match dynamics.fixing_first(&z0, &prefix)? {
        Some(fixed) => fixed,
        None => Box::new(WithPrefix { inner: dynamics, prefix }),
    };
    let plans = gd(
        wrapped.as_ref(),
        &z0,
        &goal,
        bounds,
        &GdOptions { horizon: opts.horizon - 1, record_iterates: false, ..opts.clone() },
    )?;
    Ok(plans.plans.iter().map(|p| p.losses.iter().copied().fold(p.final_loss, f32::min)).collect())
}
