//! Latent-distance heatmaps of the shipped UMaze twins: the maps' shape, where the latent puts
//! the goal, and the straight-line reference (the score of a latent that is the agent's position).

mod common;

use straightedge::env::{self, EnvKind, Environment};
use straightedge::eval::{self, heatmap};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

use common::umaze as shipped;

/// The scene of reset seed 0 and the goal of goal seed `s`, placed at rest, as `heatmap --goal-seed`.
fn scene(sim: &mut dyn Environment, s: u64) -> (Vec<f32>, Vec<f32>) {
    let context = sim.reset(0);
    let g = sim.sample_start_goal(s).unwrap().goal;
    let goal = sim.place_agent(&context, g[0], g[1]).unwrap();
    (context, goal)
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_heatmap_ranks_cells_and_scores_the_straight_line_reference() {
    let model = shipped(true);
    let mut sim = env::make(EnvKind::Umaze);
    let (context, goal) = scene(sim.as_mut(), 1);
    let emb = heatmap::GridEmbedding::new(&model, sim.as_ref(), &context).unwrap();
    let h = heatmap::heatmap(&model, sim.as_ref(), &emb, &goal).unwrap();
    let grid = emb.grid;
    assert_eq!(h.latent.len(), grid.width * grid.height);
    assert_eq!(h.geodesic.distances.len(), h.latent.len());
    assert!(h.latent.iter().any(Option::is_none), "the U's walls are blocked cells");

    // The latent puts the goal near its own cell: the nearest cell in latent distance is within
    // two cells of the goal.
    let (k, _) =
        h.latent.iter().enumerate().filter_map(|(k, l)| l.map(|l| (k, l))).min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
    let [cx, cy] = grid.center(k % grid.width, k / grid.width);
    let off = ((cx - goal[0]).powi(2) + (cy - goal[1]).powi(2)).sqrt() / grid.cell;
    assert!(off <= 2.0, "the latent's nearest cell is {off} cells from the goal");

    // The reference, recomputed cell by cell from the grid's coordinates.
    let (mut straight, mut geo) = (Vec::new(), Vec::new());
    for j in 0..grid.height {
        for i in 0..grid.width {
            if let (Some(_), Some(g)) = (h.latent[j * grid.width + i], h.geodesic.distances[j * grid.width + i]) {
                let [x, y] = grid.center(i, j);
                straight.push(f64::from((x - goal[0]).powi(2) + (y - goal[1]).powi(2)));
                geo.push(f64::from(g));
            }
        }
    }
    assert!((h.position_spearman - eval::spearman(&straight, &geo)).abs() < 1e-12);
    assert!((h.position_pearson - eval::pearson(&straight, &geo)).abs() < 1e-12);
    // Paths around the U's inner wall are longer than the straight line, so the ranks disagree.
    assert!(h.position_spearman > 0.0 && h.position_spearman < 0.99, "straight-line ρ {}", h.position_spearman);
    assert!(h.spearman.is_finite() && h.spearman.abs() <= 1.0);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_straight_line_reference_is_the_same_for_every_model() {
    let mut sim = env::make(EnvKind::Umaze);
    let (context, goal) = scene(sim.as_mut(), 3);
    let scores: Vec<(f64, f64, f64)> = [true, false]
        .into_iter()
        .map(|straight| {
            let model = shipped(straight);
            let emb = heatmap::GridEmbedding::new(&model, sim.as_ref(), &context).unwrap();
            let h = heatmap::heatmap(&model, sim.as_ref(), &emb, &goal).unwrap();
            (h.spearman, h.position_spearman, h.position_pearson)
        })
        .collect();
    assert_ne!(scores[0].0, scores[1].0, "the twins' latents differ");
    assert_eq!(
        (scores[0].1, scores[0].2),
        (scores[1].1, scores[1].2),
        "the reference depends on the scene and goal only"
    );
}
