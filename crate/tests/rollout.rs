//! The rollout-error diagnostic: its numbers follow their definition (recomputed here from the
//! model's own encoder and rollout), bad arguments are refused, and a shipped model predicts
//! better than "the latent stays put" and better with its trajectories' own actions than with
//! another's.

use candle_core::{Device, Tensor};
use straightedge::env::{self, render, rng, EnvKind};
use straightedge::eval::rollout::{rollout_error, ROLLOUT_SALT};
use straightedge::model::weights;
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

fn umaze_straight() -> straightedge::model::WorldModel {
    weights::load(include_bytes!("../../weights/umaze-global-straight.safetensors"), Some(EnvKind::Umaze)).unwrap()
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn rollout_error_follows_its_definition() {
    let model = umaze_straight();
    let mut sim = env::make(EnvKind::Umaze);
    let (n, h, fs, d) = (3usize, 2usize, model.cfg.frameskip, model.cfg.latent_dim);
    let r = rollout_error(&model, sim.as_mut(), 7, n, h).unwrap();
    assert_eq!((r.trajectories, r.steps.len()), (n, h));
    // By hand: the same trajectories, encoded one frame at a time, rolled out one trajectory at
    // a time.
    let (mut err, mut stay) = (vec![0f32; h], vec![0f32; h]);
    for i in 0..n {
        let tr = sim.random_trajectory(rng::derive_seed(7 ^ ROLLOUT_SALT, i as u64), h * fs).unwrap();
        assert!(
            tr.states[0][2..].iter().all(|v| v.abs() <= 5.23) && tr.states[0][2..] != [0.0, 0.0],
            "trajectories start with a random velocity"
        );
        let z: Vec<Vec<f32>> = (0..=h)
            .map(|k| {
                let rgb = render::rgba_to_rgb(&sim.render_state(&tr.states[k * fs], 64));
                model
                    .encode_rgb(&rgb, &model.proprio_of(&[&tr.states[k * fs]]), 1)
                    .unwrap()
                    .flatten_all()
                    .unwrap()
                    .to_vec1()
                    .unwrap()
            })
            .collect();
        let raw: Vec<f32> = tr.actions.iter().flatten().copied().collect();
        let chunks = Tensor::from_vec(model.normalize_actions(&raw), (1, h, fs * 2), &Device::Cpu).unwrap();
        let rolled: Vec<Vec<f32>> = model
            .rollout(&Tensor::from_vec(z[0].clone(), (1, d), &Device::Cpu).unwrap(), &chunks)
            .unwrap()
            .squeeze(0)
            .unwrap()
            .to_vec2()
            .unwrap();
        for k in 1..=h {
            err[k - 1] += rolled[k].iter().zip(&z[k]).map(|(a, b)| (a - b).powi(2)).sum::<f32>() / (n * d) as f32;
            stay[k - 1] += z[0].iter().zip(&z[k]).map(|(a, b)| (a - b).powi(2)).sum::<f32>() / (n * d) as f32;
        }
    }
    for (k, s) in r.steps.iter().enumerate() {
        assert_eq!(s.step, k + 1);
        assert!((s.mse - err[k]).abs() <= 1e-4 * err[k].max(1e-3), "step {}: {} vs {} by hand", k + 1, s.mse, err[k]);
        assert!(
            (s.stay - stay[k]).abs() <= 1e-4 * stay[k].max(1e-3),
            "step {}: stay {} vs {} by hand",
            k + 1,
            s.stay,
            stay[k]
        );
        assert!((s.ratio - s.mse / s.stay).abs() < 1e-6);
    }
    assert!((r.shuffled_ratio - r.shuffled_mse / r.steps[h - 1].stay).abs() < 1e-6);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn rollout_error_refuses_too_few_trajectories_or_steps() {
    let model = umaze_straight();
    let mut sim = env::make(EnvKind::Umaze);
    for (n, h) in [(1, 5), (0, 5), (10, 0)] {
        let e = rollout_error(&model, sim.as_mut(), 0, n, h).unwrap_err().to_string();
        assert!(e.contains("at least 2 trajectories and 1 step"), "{e}");
    }
}

/// The shipped straightened UMaze model knows something about where its actions lead: at every
/// step of a plan's horizon it lands nearer the simulator's frame than staying put would, and
/// nearer with the trajectories' own actions than with another trajectory's.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_shipped_model_predicts_better_than_staying_put_and_uses_its_actions() {
    let model = umaze_straight();
    let mut sim = env::make(EnvKind::Umaze);
    let r = rollout_error(&model, sim.as_mut(), 1, 100, 5).unwrap();
    for s in &r.steps {
        assert!(s.ratio < 1.0, "step {}: error {} is not below staying put ({})", s.step, s.mse, s.stay);
    }
    assert!(
        r.shuffled_mse > 1.5 * r.steps[4].mse,
        "other trajectories' actions ({}) predict about as well as the own ({})",
        r.shuffled_mse,
        r.steps[4].mse
    );
}
