//! Ground-truth shortest-path distances on a fine grid of free cells (Dijkstra from the goal over
//! reversed edges, i.e. A* with a zero heuristic for every cell at once), as the paper's heatmaps
//! use. One-way teleports are directed edges, so distances are "cost to reach the goal".

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use super::{EnvKind, Environment, Grid};
use crate::{Error, Result};

/// Which moves the grid allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Neighbors {
    /// Up, down, left, right (cost 1 cell).
    Four,
    /// Also diagonals (cost √2 cells), never cutting a blocked corner.
    Eight,
}

impl Neighbors {
    /// From the CLI's `4` / `8`.
    pub fn from_count(n: u32) -> Result<Self> {
        match n {
            4 => Ok(Neighbors::Four),
            8 => Ok(Neighbors::Eight),
            _ => Err(Error::InvalidArgument(format!("--neighbors must be 4 or 8, got {n}"))),
        }
    }

    /// 4 or 8.
    pub fn count(self) -> u32 {
        match self {
            Neighbors::Four => 4,
            Neighbors::Eight => 8,
        }
    }
}

/// A distance map from one goal: `distances[j * width + i]` for cell (i, j) (world units;
/// `None` for blocked cells and cells that cannot reach the goal).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GeodesicMap {
    /// Environment.
    pub env: EnvKind,
    /// Goal position (world units).
    pub goal: [f32; 2],
    /// 4 or 8.
    pub neighbors: u32,
    /// The grid the distances are on.
    pub grid: Grid,
    /// Row-major distances.
    pub distances: Vec<Option<f32>>,
}

impl GeodesicMap {
    /// Distance at cell (i, j).
    pub fn at(&self, i: usize, j: usize) -> Option<f32> {
        self.distances[j * self.grid.width + i]
    }
}

/// Which cells are free for the agent, given the rest of the state (`context`).
pub fn free_mask(env: &dyn Environment, context: &[f32], grid: &Grid) -> Vec<bool> {
    let mut mask = vec![false; grid.width * grid.height];
    for j in 0..grid.height {
        for i in 0..grid.width {
            let [x, y] = grid.center(i, j);
            mask[j * grid.width + i] = env.is_free(context, x, y);
        }
    }
    mask
}

#[derive(PartialEq)]
struct Item(f32, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// Shortest-path distances to `goal` from every free cell of the env's grid; `context` fixes
/// the non-agent parts of the state (door, block). A goal inside a wall is an error.
pub fn distance_map(
    env: &dyn Environment,
    context: &[f32],
    goal: [f32; 2],
    neighbors: Neighbors,
) -> Result<GeodesicMap> {
    distance_map_on(env, context, env.grid(), goal, neighbors)
}

/// [`distance_map`] on a grid of one's choosing.
pub fn distance_map_on(
    env: &dyn Environment,
    context: &[f32],
    grid: Grid,
    goal: [f32; 2],
    neighbors: Neighbors,
) -> Result<GeodesicMap> {
    if !goal.iter().all(|v| v.is_finite()) {
        return Err(Error::InvalidArgument(format!("goal ({}, {}) is not finite", goal[0], goal[1])));
    }
    let inside_wall =
        || Error::Blocked(format!("goal ({}, {}) is inside a wall or outside the arena", goal[0], goal[1]));
    if !env.is_free(context, goal[0], goal[1]) {
        return Err(inside_wall());
    }
    let (gi, gj) = grid.cell_of(goal[0], goal[1]).ok_or_else(inside_wall)?;
    let (w, h) = (grid.width, grid.height);
    let free = free_mask(env, context, &grid);
    // A free goal can sit in a cell whose centre is blocked (close to a wall): the geodesic
    // target is then the nearest cell with a free centre (within two cells).
    let goal_cell = if free[gj * w + gi] {
        gj * w + gi
    } else {
        let mut best: Option<(f32, usize)> = None;
        for j in gj.saturating_sub(2)..(gj + 3).min(h) {
            for i in gi.saturating_sub(2)..(gi + 3).min(w) {
                if free[j * w + i] {
                    let [cx, cy] = grid.center(i, j);
                    let d = (cx - goal[0]).powi(2) + (cy - goal[1]).powi(2);
                    if best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, j * w + i));
                    }
                }
            }
        }
        best.map(|(_, c)| c).ok_or_else(|| {
            Error::Blocked(format!("goal ({}, {}) has no free grid cell within two cells", goal[0], goal[1]))
        })?
    };
    // Reverse teleport edges: landing cell → cells whose rightward move triggers a teleport.
    let mut teleport_into: Vec<Vec<usize>> = vec![Vec::new(); w * h];
    for j in 0..h {
        for i in 0..w {
            if !free[j * w + i] {
                continue;
            }
            let [x, y] = grid.center(i, j);
            if let Some([lx, ly]) = env.teleport_from(x + grid.cell, y) {
                // The landing point can sit closer to the wall than a cell centre may: land
                // in the first free cell from there on along the row.
                if let Some((li, lj)) = grid.cell_of(lx, ly) {
                    if let Some(l) = (li..w.min(li + 4)).map(|k| lj * w + k).find(|&k| free[k]) {
                        teleport_into[l].push(j * w + i);
                    }
                }
            }
        }
    }
    let mut dist = vec![f32::INFINITY; w * h];
    let mut heap = BinaryHeap::new();
    dist[goal_cell] = 0.0;
    heap.push(Item(0.0, goal_cell));
    let diag = std::f32::consts::SQRT_2 * grid.cell;
    while let Some(Item(d, u)) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        let (ui, uj) = ((u % w) as i64, (u / w) as i64);
        let is_free = |i: i64, j: i64| {
            i >= 0 && j >= 0 && (i as usize) < w && (j as usize) < h && free[j as usize * w + i as usize]
        };
        let mut relax = |v: usize, cost: f32, heap: &mut BinaryHeap<Item>| {
            if d + cost < dist[v] {
                dist[v] = d + cost;
                heap.push(Item(dist[v], v));
            }
        };
        for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            if is_free(ui + di, uj + dj) {
                relax(((uj + dj) as usize) * w + (ui + di) as usize, grid.cell, &mut heap);
            }
        }
        if neighbors == Neighbors::Eight {
            for (di, dj) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
                if is_free(ui + di, uj + dj) && is_free(ui + di, uj) && is_free(ui, uj + dj) {
                    relax(((uj + dj) as usize) * w + (ui + di) as usize, diag, &mut heap);
                }
            }
        }
        for &v in &teleport_into[u] {
            relax(v, grid.cell, &mut heap);
        }
    }
    let distances = dist.into_iter().map(|d| d.is_finite().then_some(d)).collect();
    Ok(GeodesicMap { env: env.kind(), goal, neighbors: neighbors.count(), grid, distances })
}
