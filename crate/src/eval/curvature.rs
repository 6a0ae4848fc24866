//! The latent curvature of held-out trajectories (the paper's Fig. 5, the `curvature`
//! command): the cosine similarity of successive latent velocities on fresh random trajectories
//! of the data's policy, beside the same statistic on the true pose.

use candle_core::{Device, Tensor};

use crate::env::render::rgba_to_rgb;
use crate::env::rng as erng;
use crate::env::{EnvKind, Environment};
use crate::model::{CurvKind, WorldModel};
use crate::Result;

/// Cosine similarity of successive velocities `v_k = p_{k+1} − p_k` of a sequence of points, with
/// the latent's definition and masking ([`crate::model::velocity_cosines`]: a pair where either
/// velocity's norm is at most 1e-6 is left out).
pub fn sequence_cosines(points: &[Vec<f32>]) -> Result<Vec<f32>> {
    let (t, d) = (points.len(), points.first().map_or(0, Vec::len));
    if t < 3 || d == 0 {
        return Ok(Vec::new());
    }
    let z = Tensor::from_vec(points.concat(), (1, t, d), &Device::Cpu)?;
    let (cos, mask) = crate::model::velocity_cosines(&z)?;
    kept(&cos, &mask)
}

/// The cosines whose mask is set, flattened.
fn kept(cos: &Tensor, mask: &Tensor) -> Result<Vec<f32>> {
    let (cos, mask): (Vec<f32>, Vec<f32>) = (cos.flatten_all()?.to_vec1()?, mask.flatten_all()?.to_vec1()?);
    Ok(cos.into_iter().zip(mask).filter(|&(_, k)| k > 0.0).map(|(c, _)| c).collect())
}

/// The reference for [`trajectory_cosines`]: the same statistic on the true pose
/// ([`EnvKind::pose`]) of the same frames (every `frameskip`-th state of each trajectory). A
/// latent that is an isometric linear map of the pose has exactly these cosines; a latent much
/// straighter than the pose on random trajectories must distort the pose's geometry.
pub fn pose_cosines(kind: EnvKind, trajectories: &[Vec<Vec<f32>>], frameskip: usize) -> Result<Vec<f32>> {
    let mut out = Vec::new();
    for states in trajectories {
        let poses: Vec<Vec<f32>> = states.iter().step_by(frameskip.max(1)).map(|s| kind.pose(s)).collect();
        out.extend(sequence_cosines(&poses)?);
    }
    Ok(out)
}

/// Salt that keeps held-out trajectories apart from any `gen-data` seed.
pub const HELD_OUT_SALT: u64 = 0x6865_6c64_6f75_7421;

/// The held-out set of the `curvature` command: `n` fresh random trajectories of `steps` env
/// steps of the data's policy, the i-th drawn from `derive_seed(seed ^ HELD_OUT_SALT, i)`, so no
/// training set (whose seeds are unsalted) contains them and the first `m` of a larger set are
/// the set of `m`.
pub fn held_out_trajectories(
    sim: &mut dyn Environment,
    seed: u64,
    n: usize,
    steps: usize,
) -> Result<Vec<Vec<Vec<f32>>>> {
    (0..n)
        .map(|i| Ok(sim.random_trajectory(erng::derive_seed(seed ^ HELD_OUT_SALT, i as u64), steps)?.states))
        .collect()
}

/// Cosine similarity of successive latent velocities along trajectories of states (the paper's
/// Fig. 5), under the curvature variant `kind`: every frameskip-th state of each trajectory is
/// rendered at the model's image size and encoded with its proprio (only those frames are
/// drawn), and each consecutive velocity pair (per token, for `patch`) with both norms above
/// 1e-6 contributes one cosine. Trajectories with fewer than 3 encoded frames add none.
pub fn trajectory_cosines(
    model: &WorldModel,
    sim: &dyn Environment,
    trajectories: &[Vec<Vec<f32>>],
    kind: CurvKind,
) -> Result<Vec<f32>> {
    let (size, fs) = (model.cfg.image_size, model.cfg.frameskip.max(1));
    let mut out = Vec::new();
    for states in trajectories {
        let picked: Vec<&Vec<f32>> = states.iter().step_by(fs).collect();
        if picked.len() < 3 {
            continue;
        }
        let rgb: Vec<u8> = picked.iter().flat_map(|st| rgba_to_rgb(&sim.render_state(st, size))).collect();
        let z = model.encode_rgb(&rgb, &model.proprio_of(&picked), picked.len())?.unsqueeze(0)?;
        let (cos, mask) = model.curvature_cosines(&z, kind)?;
        out.extend(kept(&cos, &mask)?);
    }
    Ok(out)
}
