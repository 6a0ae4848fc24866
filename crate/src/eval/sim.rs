//! The glue between a world model and a true simulator: what the model sees of a state, and a
//! plan's actions executed.

use candle_core::{DType, Tensor};

use crate::env::{render, Environment};
use crate::model::{WorldModel, ENCODE_BATCH};
use crate::{Error, Result};

/// Encodes simulator states as the model sees them (rendered at its image size): `[n, D]`.
pub fn observe(model: &WorldModel, env: &dyn Environment, states: &[&[f32]]) -> Result<Tensor> {
    let s = model.cfg.image_size;
    if states.is_empty() {
        return Err(Error::InvalidArgument("no states to encode".into()));
    }
    // Rendered and encoded a batch at a time, so a heatmap grid's frames are never all in memory.
    let mut parts = Vec::with_capacity(states.len().div_ceil(ENCODE_BATCH));
    for batch in states.chunks(ENCODE_BATCH) {
        let mut rgb = Vec::with_capacity(batch.len() * s * s * 3);
        for st in batch {
            crate::env::check_state_shape(env.state_names(), st)?;
            rgb.extend(render::rgba_to_rgb(&env.render_state(st, s)));
        }
        parts.push(model.encode_rgb(&rgb, &model.proprio_of(batch), batch.len())?);
    }
    Ok(Tensor::cat(&parts, 0)?.to_dtype(DType::F32)?)
}

/// A plan's chunks as raw env actions (`horizon · frameskip` actions).
pub fn raw_actions(model: &WorldModel, chunks: &[f32]) -> Vec<[f32; 2]> {
    model.denormalize_actions(chunks).chunks_exact(2).map(|a| [a[0], a[1]]).collect()
}

/// Executes raw actions in the simulator from `start`: the `n + 1` states visited.
pub fn execute(env: &mut dyn Environment, start: &[f32], actions: &[[f32; 2]]) -> Result<Vec<Vec<f32>>> {
    env.set_state(start)?;
    let mut states = vec![env.state()];
    for &a in actions {
        states.push(env.step(a)?.state);
    }
    Ok(states)
}
