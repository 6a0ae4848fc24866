//! How far a world model's open-loop rollout lands from where the simulator goes.
//!
//! A gradient planner trusts the latent its predictor reaches after `horizon` model steps. This
//! measures that trust on held-out random trajectories started at rest (as the evaluation pairs
//! are): encode the frames every `frameskip` env steps, roll the predictor out from the first
//! latent alone under the trajectory's own actions, and compare each predicted latent with the
//! encoding of the frame the simulator actually produced. The baseline is "the latent stays at
//! the start": a ratio of 1 means the rollout knows no more than that the agent stayed put; with
//! another trajectory's actions (`shuffled`) it shows how much of the prediction comes from the
//! actions at all.

use candle_core::{Device, Tensor};
use serde::Serialize;

use crate::env::{render, rng, Environment};
use crate::model::WorldModel;
use crate::{Error, Result};

/// Salt of the rollout trajectories: disjoint from gen-data, the curvature trajectories and the
/// evaluation and validation pairs.
pub const ROLLOUT_SALT: u64 = 0x726f_6c6c_6f75_7421;

/// The error at one rollout step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepError {
    /// Model steps from the start (1-based).
    pub step: usize,
    /// Mean squared error per latent dimension, predicted vs encoded.
    pub mse: f32,
    /// The same for "the latent stays at the start".
    pub stay: f32,
    /// `mse / stay`.
    pub ratio: f32,
}

/// A model's rollout error on a set of trajectories.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RolloutError {
    /// One entry per model step.
    pub steps: Vec<StepError>,
    /// The last step's error when each trajectory is rolled out under the next trajectory's
    /// actions.
    pub shuffled_mse: f32,
    /// `shuffled_mse` over the last step's `stay`.
    pub shuffled_ratio: f32,
    /// Trajectories measured.
    pub trajectories: usize,
}

fn mse(a: &Tensor, b: &Tensor) -> Result<f32> {
    Ok((a - b)?.sqr()?.mean_all()?.to_scalar::<f32>()?)
}

/// Rolls `model` out over `horizon` model steps on `n` random trajectories of `env` drawn from
/// `seed` (each starts at rest, as [`Environment::random_trajectory`] does).
pub fn rollout_error(
    model: &WorldModel,
    env: &mut dyn Environment,
    seed: u64,
    n: usize,
    horizon: usize,
) -> Result<RolloutError> {
    if n < 2 || horizon == 0 {
        return Err(Error::InvalidArgument(format!("need at least 2 trajectories and 1 step, got {n} and {horizon}")));
    }
    let (fs, d, size) = (model.cfg.frameskip, model.cfg.latent_dim, model.cfg.image_size);
    let mut rgb = Vec::with_capacity(n * (horizon + 1) * size * size * 3);
    let mut raw = Vec::with_capacity(n * horizon * fs * 2);
    let mut proprio = Vec::new();
    for i in 0..n {
        let tr = env.random_trajectory(rng::derive_seed(seed ^ ROLLOUT_SALT, i as u64), horizon * fs)?;
        for k in 0..=horizon {
            rgb.extend(render::rgba_to_rgb(&env.render_state(&tr.states[k * fs], size)));
            proprio.extend(model.proprio_of(&tr.states[k * fs..=k * fs]));
        }
        raw.extend(tr.actions.iter().flatten());
    }
    let z = model.encode_rgb(&rgb, &proprio, n * (horizon + 1))?.reshape((n, horizon + 1, d))?;
    let chunks = Tensor::from_vec(model.normalize_actions(&raw), (n, horizon, model.cfg.chunk_dim()), &Device::Cpu)?;
    let z0 = z.narrow(1, 0, 1)?;
    let rolled = model.rollout(&z0.squeeze(1)?, &chunks)?;
    let mut steps = Vec::with_capacity(horizon);
    for k in 1..=horizon {
        let zk = z.narrow(1, k, 1)?;
        let (m, s) = (mse(&rolled.narrow(1, k, 1)?, &zk)?, mse(&z0, &zk)?);
        steps.push(StepError { step: k, mse: m, stay: s, ratio: m / s.max(f32::MIN_POSITIVE) });
    }
    let next = Tensor::from_vec((0..n as u32).map(|i| (i + 1) % n as u32).collect::<Vec<_>>(), n, &Device::Cpu)?;
    let shuffled = model.rollout(&z0.squeeze(1)?, &chunks.index_select(&next, 0)?)?;
    let shuffled_mse = mse(&shuffled.narrow(1, horizon, 1)?, &z.narrow(1, horizon, 1)?)?;
    let last_stay = steps[horizon - 1].stay;
    Ok(RolloutError {
        steps,
        shuffled_mse,
        shuffled_ratio: shuffled_mse / last_stay.max(f32::MIN_POSITIVE),
        trajectories: n,
    })
}
