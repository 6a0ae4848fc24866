//! The fast rollout op is the world model's rollout: same latents (1e-5), same input gradients
//! as candle's autograd through `WorldModel::rollout` (1e-4), for every history length, on a
//! random model and a shipped one, and the GD planner returns the same plans through either.

mod common;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use straightedge::env::{self, EnvKind};
use straightedge::eval::sim;
use straightedge::model::{weights, Config, WorldModel};
use straightedge::plan::fast::FastRollout;
use straightedge::plan::{self, Bounds, Cost, Dynamics, GdOptions};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

use common::UMAZE_STRAIGHT as UMAZE;

/// Deterministic pseudo-random values in about [-1, 1].
fn noise(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        })
        .collect()
}

/// A small random model whose every tensor is drawn deterministically (the VarMap's own
/// initialisation is unseeded), with norms, biases and positions away from their usual
/// constants so every term of the backward pass matters.
fn random_model(layers: usize, history: usize, residual: bool) -> WorldModel {
    let cfg = Config {
        channels: vec![4, 8, 8, 8],
        res_stages: 1,
        head_hidden: 32,
        latent_dim: 16,
        pred_dim: 16,
        pred_layers: layers,
        pred_heads: 2,
        pred_mlp: 32,
        decoder_channels: 16,
        history,
        residual,
        ..Config::global(EnvKind::Umaze).frames_only()
    };
    randomised(cfg)
}

/// A model of `cfg` with every tensor drawn deterministically (see [`random_model`]).
fn randomised(cfg: Config) -> WorldModel {
    let vm = VarMap::new();
    let model = WorldModel::new(cfg, |g| VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu).pp(g)).unwrap();
    let data = vm.data().lock().unwrap();
    let mut names: Vec<&String> = data.keys().collect();
    names.sort();
    for (i, name) in names.into_iter().enumerate() {
        let var = &data[name];
        let t = var.as_tensor();
        let n = noise(t.elem_count(), 100 + i as u64);
        let v: Vec<f32> = if name.contains("norm") && name.ends_with("weight") {
            n.iter().map(|x| 1.0 + 0.3 * x).collect()
        } else if name.ends_with("bias") || name.ends_with("pos") {
            n.iter().map(|x| 0.3 * x).collect()
        } else {
            // Uniform with the variance of 1/fan_in.
            let fan_in = t.dims().iter().skip(1).product::<usize>().max(1) as f32;
            n.iter().map(|x| x * (3.0 / fan_in).sqrt()).collect()
        };
        var.set(&Tensor::from_vec(v, t.shape(), &Device::Cpu).unwrap()).unwrap();
    }
    drop(data);
    model
}

fn max_abs(v: &[f32]) -> f32 {
    v.iter().fold(0f32, |m, x| m.max(x.abs()))
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold(0f32, |m, (x, y)| m.max((x - y).abs()))
}

fn flat(t: &Tensor) -> Vec<f32> {
    t.flatten_all().unwrap().to_vec1().unwrap()
}

/// The start and goal latents of `n` UMaze validation pairs from `seed`, and the action box.
fn validation_latents(model: &WorldModel, seed: u64, n: usize) -> (Tensor, Tensor, Bounds) {
    let sim = env::make(EnvKind::Umaze);
    let pairs = straightedge::eval::pairs(EnvKind::Umaze, seed, n, straightedge::eval::VALIDATION_SALT).unwrap();
    let starts: Vec<&[f32]> = pairs.iter().map(|p| p.start.as_slice()).collect();
    let goals: Vec<&[f32]> = pairs.iter().map(|p| p.goal.as_slice()).collect();
    let z0 = sim::observe(model, sim.as_ref(), &starts).unwrap();
    let zg = sim::observe(model, sim.as_ref(), &goals).unwrap();
    (z0, zg, Bounds::for_model(model, &sim.action_space()))
}

/// Forward and the gradients of a random linear functional, through both rollouts.
fn check_against_reference(model: &WorldModel, label: &str, z_scale: f32) {
    let fast = FastRollout::new(model).unwrap();
    let (d, c, b) = (model.cfg.latent_dim, model.cfg.chunk_dim(), 3);
    for h in [1, 2, 3, 4, 5] {
        let seed = h as u64 * 7;
        let z0 = Var::from_tensor(
            &Tensor::from_vec(noise(b * d, seed).iter().map(|v| v * z_scale).collect::<Vec<_>>(), (b, d), &Device::Cpu)
                .unwrap(),
        )
        .unwrap();
        let ch =
            Var::from_tensor(&Tensor::from_vec(noise(b * h * c, seed + 1), (b, h, c), &Device::Cpu).unwrap()).unwrap();
        let r = Tensor::from_vec(noise(b * (h + 1) * d, seed + 2), (b, h + 1, d), &Device::Cpu).unwrap();
        let mut outs = Vec::new();
        for dynamics in [model as &dyn Dynamics, &fast as &dyn Dynamics] {
            let z = dynamics.rollout(z0.as_tensor(), ch.as_tensor()).unwrap();
            assert_eq!(z.dims(), &[b, h + 1, d]);
            let grads = (&z * &r).unwrap().sum_all().unwrap().backward().unwrap();
            outs.push((flat(&z), flat(grads.get(z0.as_tensor()).unwrap()), flat(grads.get(ch.as_tensor()).unwrap())));
        }
        let ((z_ref, gz_ref, gc_ref), (z_fast, gz_fast, gc_fast)) = (&outs[0], &outs[1]);
        let e = max_diff(z_ref, z_fast);
        assert!(e <= 1e-5, "{label} H={h}: forward differs by {e}");
        for (what, g_ref, g_fast) in [("z0", gz_ref, gz_fast), ("chunks", gc_ref, gc_fast)] {
            let (e, m) = (max_diff(g_ref, g_fast), max_abs(g_ref));
            eprintln!("{label} H={h} {what}: max diff {e:.2e}, max abs {m:.3}");
            assert!(m > 1e-3, "{label} H={h}: the {what} gradient is degenerate ({m})");
            // Within 1e-4 of the gradient's scale: gradients of size ≈ 20 (an early UMaze
            // model) summed in another order differ by ≈ 1e-4 absolute, 1e-5 relative, in f32.
            assert!(e <= 1e-4 * m.max(1.0), "{label} H={h}: {what} gradient differs by {e} (max |grad| {m})");
        }
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn fast_rollout_matches_the_reference_on_random_models() {
    check_against_reference(&random_model(2, 3, false), "2 blocks, K=3", 1.0);
    check_against_reference(&random_model(1, 2, false), "1 block, K=2", 1.0);
    check_against_reference(&random_model(3, 4, false), "3 blocks, K=4", 1.0);
    // A residual predictor (ẑ_{t+1} = z_t + f): the identity path's gradient too.
    check_against_reference(&random_model(2, 3, true), "2 blocks, K=3, residual", 1.0);
    check_against_reference(&random_model(1, 2, true), "1 block, K=2, residual", 1.0);
    // A prediction ending in LayerNorm (`Config::pred_out_norm`), with and without the residual.
    for residual in [true, false] {
        let cfg = Config { pred_out_norm: true, ..random_model(2, 3, residual).cfg };
        check_against_reference(
            &randomised(cfg),
            &format!("2 blocks, K=3, output LayerNorm, residual {residual}"),
            1.0,
        );
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn fast_rollout_matches_the_reference_on_a_random_spatial_model() {
    // The predictor sees the flattened token grid (128 values here) as one token per frame.
    let cfg = Config {
        channels: vec![4, 8, 8],
        head_hidden: 32,
        latent_dim: 8 * 8 * 2,
        token_channels: 2,
        agg_dim: 16,
        pred_dim: 16,
        pred_layers: 2,
        pred_heads: 2,
        pred_mlp: 32,
        decoder_channels: 16,
        residual: true,
        ..Config::spatial(EnvKind::Umaze)
    };
    check_against_reference(&randomised(cfg), "spatial 8×8×2, residual", 1.0);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn fast_rollout_matches_the_reference_on_a_shipped_model() {
    let model = weights::load(UMAZE, Some(EnvKind::Umaze)).unwrap();
    check_against_reference(&model, "umaze-global-straight", 1.0);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn gd_through_the_fast_rollout_returns_the_reference_plans() {
    let model = weights::load(UMAZE, Some(EnvKind::Umaze)).unwrap();
    let fast = FastRollout::new(&model).unwrap();
    let (z0, zg, bounds) = validation_latents(&model, 3, 3);
    for cost in [Cost::Terminal, Cost::Weighted] {
        let opts = GdOptions { cost, ..GdOptions::default() };
        let reference = plan::gd(&model, &z0, &zg, &bounds, &opts).unwrap();
        let quick = plan::gd(&fast, &z0, &zg, &bounds, &opts).unwrap();
        for (r, q) in reference.plans.iter().zip(&quick.plans) {
            let e = max_diff(&r.chunks, &q.chunks);
            assert!(e <= 1e-3, "{cost:?}: plans differ by {e}");
            assert!(
                (r.final_loss - q.final_loss).abs() <= 1e-4 * r.final_loss.abs().max(1.0),
                "{cost:?}: {} vs {}",
                r.final_loss,
                q.final_loss
            );
        }
    }
}

/// The fused rollout without its fixed-first-step path: the landscape then prepends the first
/// chunk to every rollout, as for any other dynamics.
struct Prepending<'a>(&'a FastRollout);

impl Dynamics for Prepending<'_> {
    fn latent_dim(&self) -> usize {
        self.0.latent_dim()
    }
    fn chunk_dim(&self) -> usize {
        self.0.chunk_dim()
    }
    fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> Result<Tensor, straightedge::Error> {
        self.0.rollout(z0, chunks)
    }
    fn cost_weights(&self) -> Option<Vec<f32>> {
        self.0.cost_weights()
    }
}

/// The landscape computes each cell's fixed first step once and skips it in the backward pass:
/// the same minimum costs as prepending the first chunk to every rollout, bit for bit, and the
/// rollouts of the fixed step refuse another start.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_landscape_with_its_first_step_computed_once_is_the_same() {
    use straightedge::plan::landscape::{landscape, Grid};
    let model = weights::load(UMAZE, Some(EnvKind::Umaze)).unwrap();
    let fast = FastRollout::new(&model).unwrap();
    let (z0, zg, bounds) = validation_latents(&model, 5, 1);
    let space = env::make(EnvKind::Umaze).action_space();
    let fs = model.cfg.frameskip;
    let opts = GdOptions { steps: 30, ..GdOptions::default() };
    let grid = Grid { side: 4, cells: 3..14, low: space.low, high: space.high };
    let run = |d: &dyn Dynamics| {
        landscape(d, &z0, &zg, &bounds, &grid, |ax, ay| model.normalize_actions(&[ax, ay].repeat(fs)), &opts).unwrap()
    };
    let (once, prepended) = (run(&fast), run(&Prepending(&fast)));
    assert_eq!(once.len(), 11);
    assert_eq!(once, prepended);
    assert!(once.iter().any(|&v| v != once[0]), "a flat landscape tests nothing: {once:?}");

    let first = Tensor::zeros((1, 1, model.cfg.chunk_dim()), DType::F32, &Device::Cpu).unwrap();
    let fixed = fast.fixing_first(&z0, &first).unwrap().expect("the fused rollout fixes its first step");
    let rest = Tensor::zeros((1, 2, model.cfg.chunk_dim()), DType::F32, &Device::Cpu).unwrap();
    assert_eq!(fixed.rollout(&z0, &rest).unwrap().dims(), &[1, 4, model.cfg.latent_dim]);
    let elsewhere = (&z0 + 1.0).unwrap();
    assert!(fixed.rollout(&elsewhere, &rest).unwrap_err().to_string().contains("must start where it does"));
}
