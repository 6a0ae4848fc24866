//! Every environment's model sees the agent's proprio beside each frame (Wall x, y; the mazes x,
//! y, vx, vy; PushT the pusher's x, y, vx, vy), as the paper's code does: the preset sizes it, the
//! encoder takes it from the simulator's states, a missing, misshapen or non-finite proprio is
//! refused with a message naming it, and the planning cost weighs it by the env's α (0 for Wall
//! and the mazes, 1 for PushT), each part a mean over its own dimensions.
use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use straightedge::env::{make, EnvKind};
use straightedge::eval::sim;
use straightedge::model::{Config, WorldModel};
use straightedge::plan::{self, Cost, Dynamics};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

fn model(env: EnvKind) -> WorldModel {
    WorldModel::new(Config::global(env), |g| VarBuilder::zeros(DType::F32, &Device::Cpu).pp(g)).unwrap()
}

fn msg<T>(r: straightedge::Result<T>) -> String {
    r.err().map(|e| e.to_string()).unwrap_or_default()
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn every_env_preset_has_the_papers_proprio_inputs() {
    for (env, n) in
        [(EnvKind::Wall, 2), (EnvKind::Umaze, 4), (EnvKind::Medium, 4), (EnvKind::Teleport, 4), (EnvKind::Pusht, 4)]
    {
        let cfg = Config::global(env);
        assert_eq!((cfg.proprio_dim, cfg.proprio_emb, cfg.visual_dim(), cfg.latent_dim), (n, 10, 64, 74), "{env}");
        cfg.validate().unwrap();
        let sim = make(env);
        assert_eq!(env.proprio(&sim.state()).len(), n, "{env}");
    }
    // The maze proprio is the whole state, velocity included; Wall's leaves out the door.
    let s = [1.0, 2.0, 3.0, 4.0];
    assert_eq!(EnvKind::Umaze.proprio(&s), s.to_vec());
    assert_eq!(EnvKind::Wall.proprio(&[10.0, 20.0, 32.5]), vec![10.0, 20.0]);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn encoding_takes_the_proprio_from_states_and_refuses_bad_proprio() {
    let m = model(EnvKind::Umaze);
    let sim = make(EnvKind::Umaze);
    let state = sim.state();
    let z = sim::observe(&m, sim.as_ref(), &[&state, &state]).unwrap();
    assert_eq!(z.dims(), &[2, 74]);
    let rgb = vec![128u8; 64 * 64 * 3];
    assert!(msg(m.encode_rgb(&rgb, &[], 1)).contains("expected 1 × 4 proprio values (the agent's x, y, vx, vy)"));
    assert!(msg(m.encode_rgb(&rgb, &[0.0; 3], 1)).contains("proprio"));
    assert!(msg(m.encode_rgb(&rgb, &[0.0, f32::NAN, 0.0, 0.0], 1)).contains("proprio values must be finite"));
    assert_eq!(m.encode_rgb(&rgb, &[1.0, 1.0, 0.5, -0.5], 1).unwrap().dims(), &[1, 74]);
    let wall = model(EnvKind::Wall);
    assert!(msg(wall.encode_rgb(&rgb, &[0.0; 4], 1)).contains("expected 1 × 2 proprio values (the agent's x, y)"));
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_planning_cost_weighs_proprio_by_the_envs_alpha() {
    // A 2-frame "rollout" whose last latent differs from the goal by 1 in every visual dimension
    // and by 3 in every proprio dimension.
    let goal = Tensor::zeros((1, 74), DType::F32, &Device::Cpu).unwrap();
    let last: Vec<f32> = (0..74).map(|i| if i < 64 { 1.0 } else { 3.0 }).collect();
    let z = Tensor::cat(&[goal.clone(), Tensor::from_vec(last, (1, 74), &Device::Cpu).unwrap()], 0)
        .unwrap()
        .unsqueeze(0)
        .unwrap();
    let cost_of = |env: EnvKind| -> f32 {
        let w = model(env).cost_weights().unwrap();
        let w = Tensor::from_vec(w, 74, &Device::Cpu).unwrap();
        plan::cost_with(&z, &goal, Cost::Terminal, Some(&w)).unwrap().to_vec1::<f32>().unwrap()[0]
    };
    // Visual mean 1 + α · proprio mean 9.
    assert!((cost_of(EnvKind::Umaze) - 1.0).abs() < 1e-5);
    assert!((cost_of(EnvKind::Wall) - 1.0).abs() < 1e-5);
    assert!((cost_of(EnvKind::Pusht) - 10.0).abs() < 1e-4);
    // A frames-only model (files from before every env had proprio) keeps one mean over all of z.
    let frames_only = Config {
        latent_dim: 64,
        proprio_dim: 0,
        proprio_emb: 0,
        proprio_mean: vec![],
        proprio_std: vec![],
        ..Config::global(EnvKind::Umaze)
    };
    assert_eq!(frames_only.cost_weights(), None);
}
