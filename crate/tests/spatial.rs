//! Spatial latents: the encoder's token grid (LayerNorm per token, token-major layout), the four
//! curvature variants against their definitions, the aggregation head trained only through the
//! curvature loss, self-describing files, and the same latents natively and in wasm.

// Most of these tests are native only (they train, or read files); under wasm the helpers and
// imports they share with the wasm ones go unused.
#![cfg_attr(target_arch = "wasm32", allow(unused))]

use candle_core::{DType, Device, Tensor};
use straightedge::env::dataset;
use straightedge::env::EnvKind;
use straightedge::eval::sim;
use straightedge::model::{weights, Config, CurvKind, LatentKind};
use straightedge::train::{TrainOptions, Trainer};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

/// A spatial model small enough to train in seconds: 3 stages to an 8 × 8 grid of 2-channel
/// tokens (128 values), a 16-d aggregation head.
fn tiny_spatial(env: EnvKind) -> Config {
    Config {
        channels: vec![4, 8, 8],
        res_stages: 1,
        head_hidden: 32,
        latent_dim: 8 * 8 * 2,
        token_channels: 2,
        agg_dim: 16,
        pred_dim: 16,
        pred_layers: 1,
        pred_heads: 2,
        pred_mlp: 32,
        decoder_channels: 16,
        ..Config::spatial(env)
    }
}

fn options(lambda: f32) -> TrainOptions {
    TrainOptions { lambda, epochs: 1, batch: 8, windows: 2, seed: 3, ..TrainOptions::default() }
}

fn cos(a: &[f32], b: &[f32]) -> Option<f32> {
    let (na, nb) = (a.iter().map(|x| x * x).sum::<f32>().sqrt(), b.iter().map(|x| x * x).sum::<f32>().sqrt());
    (na > 1e-6 && nb > 1e-6).then(|| a.iter().zip(b).map(|(x, y)| x * y).sum::<f32>() / (na * nb))
}

/// Mean cosine of successive velocities of `traj` (T rows of `d` values), over unmasked pairs.
fn mean_cos(traj: &[Vec<f32>]) -> (f32, usize) {
    let v: Vec<Vec<f32>> = traj.windows(2).map(|w| w[1].iter().zip(&w[0]).map(|(a, b)| a - b).collect()).collect();
    let cs: Vec<f32> = v.windows(2).filter_map(|w| cos(&w[0], &w[1])).collect();
    (cs.iter().sum::<f32>(), cs.len())
}

fn masked_mean(cos: &Tensor, mask: &Tensor) -> f32 {
    let (c, m): (Vec<f32>, Vec<f32>) =
        (cos.flatten_all().unwrap().to_vec1().unwrap(), mask.flatten_all().unwrap().to_vec1().unwrap());
    let n: f32 = m.iter().sum();
    c.iter().zip(&m).map(|(a, b)| a * b).sum::<f32>() / n.max(1.0)
}

#[test]
fn spatial_configs_are_checked_and_old_files_read_as_global() {
    let s = Config::preset("pusht-spatial").unwrap();
    assert_eq!(
        (s.latent, s.tokens(), s.token_dim(), s.latent_dim, s.curv),
        (LatentKind::Spatial, 64, 8, 512, CurvKind::Agg)
    );
    assert!(s.validate().is_ok());
    let err = |c: Config| c.validate().unwrap_err().to_string();
    assert!(err(Config { latent_dim: 500, ..s.clone() }).contains("grid times token_channels"));
    assert!(err(Config { agg_dim: 0, ..s.clone() }).contains("aggregation head"));
    assert!(
        err(Config { curv: CurvKind::Agg, ..Config::global(EnvKind::Wall) }).contains("agg curvature needs spatial")
    );
    assert!(err(Config { token_channels: 8, ..Config::global(EnvKind::Wall) }).contains("global latents have neither"));
    // A config written before spatial latents existed (no latent, token_channels, agg_dim, curv).
    let mut v = serde_json::to_value(Config::global(EnvKind::Wall)).unwrap();
    for k in ["latent", "token_channels", "agg_dim", "curv"] {
        v.as_object_mut().unwrap().remove(k);
    }
    let old: Config = serde_json::from_value(v).unwrap();
    assert_eq!(old, Config::global(EnvKind::Wall));
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn spatial_latents_are_a_grid_of_layer_normed_tokens_and_agree_across_targets() {
    let data = dataset::generate(EnvKind::Umaze, 12, 16, 2, 64, |_| {}).unwrap();
    let t = Trainer::new(tiny_spatial(EnvKind::Umaze), &data, options(0.1)).unwrap();
    let bytes = t.export(DType::F32, &serde_json::json!({})).unwrap();
    let model = weights::load(&bytes, Some(EnvKind::Umaze)).unwrap();
    assert_eq!(model.cfg, t.model.cfg, "the file describes itself");
    let mut env = straightedge::env::make(EnvKind::Umaze);
    env.set_state(&[1.3, 2.9, 0.0, 0.0]).unwrap();
    let rgb = straightedge::env::render::rgba_to_rgb(&env.render(64));
    let z: Vec<f32> = model.encode_rgb(&rgb, &[], 1).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    assert_eq!(z.len(), 128);
    // Each token (2 consecutive values: token-major) is LayerNorm'd with gain 1 and bias 0 at
    // initialisation: mean 0, variance var/(var + 1e-5) ≤ 1 (near 1 unless the token's two
    // channels nearly agree). A channel-major layout would pair values of different tokens.
    let mut near_one = 0;
    for (i, tok) in z.chunks(2).enumerate() {
        let m = (tok[0] + tok[1]) / 2.0;
        assert!(m.abs() < 1e-5, "token {i} has mean {m}");
        let var = ((tok[0] - m).powi(2) + (tok[1] - m).powi(2)) / 2.0;
        assert!(var <= 1.0 + 1e-5, "token {i} has variance {var}");
        near_one += usize::from(var > 0.9);
    }
    assert!(near_one >= 8, "only {near_one} of 64 tokens have unit variance (not normalised?)");
    // The aggregation head maps the grid to agg_dim values.
    let agg = model.aggregate(&Tensor::from_vec(z.clone(), (1, 128), &Device::Cpu).unwrap()).unwrap();
    assert_eq!(agg.dims(), &[1, 16]);
    // Recorded natively; the wasm build must reproduce them within 1e-5.
    const FIRST: [f32; 8] =
        [0.45250052, -0.45250052, 0.8885841, -0.8885841, -0.6738246, 0.6738246, -0.301062, 0.30106226];
    let worst = z.iter().zip(FIRST).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst <= 1e-5, "latents {:?} differ from the recorded ones by {worst}", &z[..8]);
    let tail: f32 = z.iter().enumerate().map(|(i, v)| v * (i as f32 + 1.0)).sum();
    assert!((tail - TAIL).abs() <= 1e-3, "weighted sum of the latent {tail} differs from the recorded {TAIL}");
}

/// Weighted sum Σ (i + 1)·z_i of the latent above (recorded natively).
const TAIL: f32 = 4.3132324;

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_four_curvature_variants_follow_their_definitions() {
    let data = dataset::generate(EnvKind::Wall, 12, 24, 1, 64, |_| {}).unwrap();
    let t = Trainer::new(tiny_spatial(EnvKind::Wall), &data, options(1.0)).unwrap();
    let (b, tt, n, c) = (2, 4, 64, 2);
    // Smooth random trajectories; some tokens frozen (zero velocity) so the masking matters.
    let mut vals = vec![0f32; b * tt * n * c];
    for (i, v) in vals.iter_mut().enumerate() {
        let (s, tok) = ((i / (n * c)) % tt, (i / c) % n);
        *v = if tok % 5 == 0 {
            0.7
        } else {
            ((i * 7919 % 1000) as f32 / 500.0 - 1.0) * (1.0 + s as f32) + (s * s) as f32 * 0.1
        };
    }
    let z = Tensor::from_vec(vals.clone(), (b, tt, n * c), &Device::Cpu).unwrap();
    let frame = |bi: usize, s: usize| vals[(bi * tt + s) * n * c..][..n * c].to_vec();
    let (mut want_flat, mut want_patch, mut want_mean, mut want_agg) = ((0.0, 0), (0.0, 0), (0.0, 0), (0.0, 0));
    let add = |acc: &mut (f32, usize), (s, k): (f32, usize)| {
        acc.0 += s;
        acc.1 += k;
    };
    for bi in 0..b {
        let traj: Vec<Vec<f32>> = (0..tt).map(|s| frame(bi, s)).collect();
        add(&mut want_flat, mean_cos(&traj));
        for tok in 0..n {
            add(&mut want_patch, mean_cos(&traj.iter().map(|f| f[tok * c..][..c].to_vec()).collect::<Vec<_>>()));
        }
        let means: Vec<Vec<f32>> = traj
            .iter()
            .map(|f| (0..c).map(|k| (0..n).map(|tok| f[tok * c + k]).sum::<f32>() / n as f32).collect())
            .collect();
        add(&mut want_mean, mean_cos(&means));
        let aggs: Vec<Vec<f32>> = traj
            .iter()
            .map(|f| {
                t.model
                    .aggregate(&Tensor::from_vec(f.clone(), (1, n * c), &Device::Cpu).unwrap())
                    .unwrap()
                    .flatten_all()
                    .unwrap()
                    .to_vec1()
                    .unwrap()
            })
            .collect();
        add(&mut want_agg, mean_cos(&aggs));
    }
    assert!(want_patch.1 < b * n * 2, "some tokens must be masked ({} pairs)", want_patch.1);
    for (kind, (sum, k)) in [
        (CurvKind::Flatten, want_flat),
        (CurvKind::Patch, want_patch),
        (CurvKind::Mean, want_mean),
        (CurvKind::Agg, want_agg),
    ] {
        let (cs, mask) = t.model.curvature_cosines(&z, kind).unwrap();
        let got = masked_mean(&cs, &mask);
        let want = sum / k as f32;
        assert!((got - want).abs() < 1e-5, "{kind:?}: {got} vs {want} by hand");
        assert_eq!(mask.sum_all().unwrap().to_scalar::<f32>().unwrap() as usize, k, "{kind:?}: unmasked pairs");
    }
    // The variants differ on this grid (the test would notice one computed as another).
    let m = |k| {
        let (cs, mask) = t.model.curvature_cosines(&z, k).unwrap();
        masked_mean(&cs, &mask)
    };
    let all = [m(CurvKind::Flatten), m(CurvKind::Patch), m(CurvKind::Mean), m(CurvKind::Agg)];
    for i in 0..4 {
        for j in i + 1..4 {
            assert!((all[i] - all[j]).abs() > 1e-3, "variants {i} and {j} agree: {all:?}");
        }
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_aggregation_head_learns_only_from_the_curvature_loss() {
    let data = dataset::generate(EnvKind::Wall, 12, 24, 1, 64, |_| {}).unwrap();
    let t = Trainer::new(tiny_spatial(EnvKind::Wall), &data, options(1.0)).unwrap();
    let (frames, chunks) = t.batch_for(&[(0, 0), (1, 3), (2, 1)]).unwrap();
    let terms = t.loss_terms(&frames, &chunks).unwrap();
    let vars = t.vars().unwrap();
    let norm_of = |grads: &candle_core::backprop::GradStore, pre: &str| -> f32 {
        vars.iter()
            .filter(|(k, _)| k.starts_with(pre))
            .map(|(_, v)| {
                grads.get(v).map(|g| g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap()).unwrap_or(0.0)
            })
            .sum()
    };
    let head = "encoder.agg";
    assert!(
        vars.keys().any(|k| k.starts_with(head)),
        "no aggregation head among {:?}",
        vars.keys().collect::<Vec<_>>()
    );
    let g_curv = terms.curv.backward().unwrap();
    assert!(norm_of(&g_curv, head) > 0.0, "the agg curvature loss does not train the head");
    assert!(norm_of(&g_curv, "encoder.stage0") > 0.0, "the agg curvature loss does not reach the encoder");
    for (name, term) in [("prediction", &terms.pred), ("variance", &terms.var), ("decoder", &terms.dec)] {
        let g = term.backward().unwrap();
        assert_eq!(norm_of(&g, head), 0.0, "the {name} loss reaches the aggregation head");
    }
    // Trained with λ = 0 the head never moves; with λ > 0 it does.
    for (lambda, moves) in [(0.0, false), (1.0, true)] {
        let mut t = Trainer::new(tiny_spatial(EnvKind::Wall), &data, options(lambda)).unwrap();
        let before: Vec<Vec<f32>> = head_values(&t, head);
        t.run_epoch(|_, _, _| {}).unwrap();
        assert_eq!(head_values(&t, head) != before, moves, "λ = {lambda}: head moved = {}", !moves);
        let log = t.logs.last().unwrap();
        assert!(log.val_pred.is_finite() && log.val_cos.is_finite() && log.latent_std > 0.0, "λ = {lambda}: {log:?}");
    }
}

fn head_values(t: &Trainer, head: &str) -> Vec<Vec<f32>> {
    let vars = t.vars().unwrap();
    let mut names: Vec<&String> = vars.keys().filter(|k| k.starts_with(head)).collect();
    names.sort();
    names.into_iter().map(|k| vars[k].flatten_all().unwrap().to_vec1().unwrap()).collect()
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_combined_cost_adds_the_aggregated_goal_distance() {
    use straightedge::plan::{self, fast::FastRollout, Bounds, Cost, Dynamics, GdOptions};
    let data = dataset::generate(EnvKind::Umaze, 12, 16, 2, 64, |_| {}).unwrap();
    let model = Trainer::new(tiny_spatial(EnvKind::Umaze), &data, options(0.1)).unwrap().model;
    let sim = straightedge::env::make(EnvKind::Umaze);
    let (s0, sg): (&[f32], &[f32]) = (&[1.2, 1.1, 0.0, 0.0], &[3.0, 2.9, 0.0, 0.0]);
    let z0 = sim::observe(&model, sim.as_ref(), &[s0]).unwrap();
    let zg = sim::observe(&model, sim.as_ref(), &[sg]).unwrap();
    let chunks = Tensor::zeros((1, 5, 10), DType::F32, &Device::Cpu).unwrap();
    let fast = FastRollout::new(&model).unwrap();
    let z = fast.rollout(&z0, &chunks).unwrap();
    for kind in [Cost::Terminal, Cost::Weighted] {
        let base: f32 = plan::cost(&z, &zg, kind).unwrap().to_vec1::<f32>().unwrap()[0];
        let agg: f32 = plan::cost(&model.aggregate(&z).unwrap(), &model.aggregate(&zg).unwrap(), kind)
            .unwrap()
            .to_vec1::<f32>()
            .unwrap()[0];
        assert!(agg > 0.0 && base > 0.0);
        for dynamics in [&model as &dyn Dynamics, &fast as &dyn Dynamics] {
            let got: f32 = plan::objective(dynamics, &z, &zg, kind, 0.1).unwrap().to_vec1::<f32>().unwrap()[0];
            assert!(
                (got - (base + 0.1 * agg)).abs() <= 1e-5 * got.abs().max(1.0),
                "{kind:?}: {got} vs {base} + 0.1 · {agg}"
            );
            let alone: f32 = plan::objective(dynamics, &z, &zg, kind, 0.0).unwrap().to_vec1::<f32>().unwrap()[0];
            assert_eq!(alone, base);
        }
    }
    // GD on the combined cost lowers it, through the fused rollout as through autograd.
    let bounds = Bounds::for_model(&model, &sim.action_space());
    let opts = GdOptions { agg_weight: 0.1, steps: 30, ..GdOptions::default() };
    let quick = plan::gd(&fast, &z0, &zg, &bounds, &opts).unwrap().plans.remove(0);
    let reference = plan::gd(&model, &z0, &zg, &bounds, &opts).unwrap().plans.remove(0);
    assert!(quick.final_loss < quick.losses[0], "GD did not lower the combined cost: {:?}", quick.losses);
    let e = quick.chunks.iter().zip(&reference.chunks).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(e <= 1e-3, "fused and autograd plans differ by {e}");
    // A global model has no head; a negative or NaN weight is refused.
    let global = Trainer::new(
        Config {
            channels: vec![4, 8, 8, 8],
            latent_dim: 16,
            head_hidden: 32,
            pred_dim: 16,
            pred_heads: 2,
            pred_mlp: 32,
            pred_layers: 1,
            decoder_channels: 16,
            ..Config::global(EnvKind::Umaze).frames_only()
        },
        &data,
        options(0.1),
    )
    .unwrap()
    .model;
    let zg16 = sim::observe(&global, sim.as_ref(), &[sg]).unwrap();
    let z016 = sim::observe(&global, sim.as_ref(), &[s0]).unwrap();
    let gb = Bounds::for_model(&global, &sim.action_space());
    let e = plan::gd(&global, &z016, &zg16, &gb, &opts).unwrap_err().to_string();
    assert!(e.contains("spatial-latent model"), "{e}");
    for w in [-0.1, f32::NAN] {
        let e =
            plan::gd(&fast, &z0, &zg, &bounds, &GdOptions { agg_weight: w, ..opts.clone() }).unwrap_err().to_string();
        assert!(e.contains("aggWeight"), "{e}");
    }
}
