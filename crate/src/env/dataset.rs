//! Random-trajectory datasets (`straightedge gen-data`), stored as safetensors.
//!
//! File format (`straightedge-dataset-v1`), one safetensors file with three tensors:
//!
//! | tensor | dtype | shape | meaning |
//! |---|---|---|---|
//! | `obs` | U8 | `[episodes, steps + 1, size, size, 3]` | RGB frames of states s_0 … s_T (absent with `frames` `rendered`) |
//! | `actions` | F32 | `[episodes, steps, 2]` | actions a_0 … a_{T−1} (clipped) |
//! | `states` | F32 | `[episodes, steps + 1, state_dim]` | true simulator states |
//!
//! and string metadata `format`, `env`, `seed`, `episodes`, `steps`, `image_size`,
//! `state_names` (comma-separated), `cross_rate`, `policy`, `frames` (`stored`, or `rendered`: the
//! file holds no pixels and each frame is rendered from its state when it is read; files without
//! `frames` store them). Episode `e` is
//! `random_trajectory(derive_seed(seed, e))`, or `crossing_trajectory` of the same seed if it is
//! among the `cross_rate` fraction drawn to cross (Wall only; files without `cross_rate` have
//! none), or, with `policy` `expert` (PushT only; files without `policy` are `random`),
//! [`expert_trajectory`](super::pusht_expert::expert_trajectory) of that seed, so any episode
//! can be regenerated on its own.

use std::borrow::Cow;
use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;

use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use super::render::rgba_to_rgb;
use super::{make, pusht_expert, rng, EnvKind, Environment, Trajectory};
use crate::{Error, Result};

/// The `format` metadata value of files this module writes.
pub const FORMAT: &str = "straightedge-dataset-v1";

/// Which policy drives a dataset's episodes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Policy {
    /// The env's random exploration (`random_trajectory`; Wall's `crossing_trajectory` too).
    #[default]
    Random,
    /// PushT's scripted noisy expert (`pusht_expert`): the block is pushed in most frames.
    Expert,
}

impl Policy {
    /// The policy of an env's paper data, and so of its paper evaluation pairs: PushT's data are
    /// expert pushes (DINO-WM's `pusht_noise`), every other env's random exploration.
    pub fn paper(env: EnvKind) -> Policy {
        match env {
            EnvKind::Pusht => Policy::Expert,
            _ => Policy::Random,
        }
    }

    /// One episode of `steps` actions from the episode seed `seed`, driven by this policy.
    pub fn trajectory(self, sim: &mut dyn Environment, seed: u64, steps: usize) -> Result<Trajectory> {
        match self {
            Policy::Expert => pusht_expert::expert_trajectory(sim, seed, steps),
            Policy::Random => sim.random_trajectory(seed, steps),
        }
    }

    /// The CLI / metadata spelling.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Random => "random",
            Policy::Expert => "expert",
        }
    }
}

impl fmt::Display for Policy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Policy {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        [Policy::Random, Policy::Expert]
            .into_iter()
            .find(|p| p.name() == s.trim().to_ascii_lowercase())
            .ok_or_else(|| Error::InvalidArgument(format!("unknown policy '{s}' (random or expert)")))
    }
}

/// How a dataset holds its frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Frames {
    /// Every frame rendered once and kept (`obs`): 1.2 MB an episode of 101 frames at 64 px.
    #[default]
    Stored,
    /// Only the states are kept; a frame is rendered from its state when it is read, the same
    /// bytes as a stored one. For data too large to hold as pixels (PushT's 18,500 episodes:
    /// 23 GB of frames, a 67 MB file of states and actions).
    Rendered,
}

impl Frames {
    /// The CLI / metadata spelling.
    pub fn name(self) -> &'static str {
        match self {
            Frames::Stored => "stored",
            Frames::Rendered => "rendered",
        }
    }
}

/// The training data of an env's shipped models: the paper's (Wall 1,920 episodes of 50 steps,
/// UMaze 2,000 and Medium 4,000 of 100, PushT 18,500 of 100 expert pushes, where the paper's run
/// 100–300; Teleport, not in the paper, UMaze's), driven by [`Policy::paper`] and of
/// [`EnvKind::episode_steps`] steps, so its held-out episodes are what the paper evaluation
/// pairs are cut from. PushT's are too many to keep as pixels: [`Frames::Rendered`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PaperData {
    /// Number of episodes.
    pub episodes: usize,
    /// Actions per episode.
    pub steps: usize,
    /// Who acts.
    pub policy: Policy,
    /// How the file holds its frames.
    pub frames: Frames,
}

impl PaperData {
    /// The paper data of `env`.
    pub fn of(env: EnvKind) -> PaperData {
        let episodes = match env {
            EnvKind::Wall => 1920,
            EnvKind::Umaze | EnvKind::Teleport => 2000,
            EnvKind::Medium => 4000,
            EnvKind::Pusht => 18_500,
        };
        let frames = if env == EnvKind::Pusht { Frames::Rendered } else { Frames::Stored };
        PaperData { episodes, steps: env.episode_steps(), policy: Policy::paper(env), frames }
    }
}

/// A dataset of trajectories, held in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// Environment the trajectories come from.
    pub env: EnvKind,
    /// Base seed.
    pub seed: u64,
    /// Number of episodes.
    pub episodes: usize,
    /// Actions per episode.
    pub steps: usize,
    /// Frame side in pixels.
    pub image_size: usize,
    /// Names of the state components.
    pub state_names: Vec<String>,
    /// Fraction of episodes drawn to be crossing trajectories (0: all random walks).
    pub cross_rate: f32,
    /// The policy that drove the episodes.
    pub policy: Policy,
    /// Whether `obs` holds the frames or they are rendered from `states` when read.
    pub frames: Frames,
    /// `[episodes, steps + 1, size, size, 3]` RGB bytes; empty for [`Frames::Rendered`].
    pub obs: Vec<u8>,
    /// `[episodes, steps, 2]`.
    pub actions: Vec<f32>,
    /// `[episodes, steps + 1, state_dim]`.
    pub states: Vec<f32>,
}

impl Dataset {
    /// Length of the state vector.
    pub fn state_dim(&self) -> usize {
        self.state_names.len()
    }

    /// Bytes of one frame.
    pub fn frame_len(&self) -> usize {
        self.image_size * self.image_size * 3
    }

    /// Every frame of episode `e`, in order (`steps + 1` frames).
    pub fn frames(&self, e: usize) -> Cow<'_, [u8]> {
        match self.frames {
            Frames::Stored => {
                let n = (self.steps + 1) * self.frame_len();
                Cow::Borrowed(&self.obs[e * n..][..n])
            }
            Frames::Rendered => {
                let sim = make(self.env);
                let mut out = Vec::with_capacity((self.steps + 1) * self.frame_len());
                (0..=self.steps).for_each(|t| self.push_frame(sim.as_ref(), e, t, &mut out));
                Cow::Owned(out)
            }
        }
    }

    /// Frame `t` of episode `e` (a rendered dataset renders it with a simulator of its own:
    /// [`push_frame`](Self::push_frame) reuses one).
    pub fn frame(&self, e: usize, t: usize) -> Cow<'_, [u8]> {
        match self.frames {
            Frames::Stored => {
                let n = self.frame_len();
                Cow::Borrowed(&self.obs[(e * (self.steps + 1) + t) * n..][..n])
            }
            Frames::Rendered => Cow::Owned(rgb_frame(make(self.env).as_ref(), self.state(e, t), self.image_size)),
        }
    }

    /// Appends frame `t` of episode `e` to `out`: the stored bytes, or `sim`'s rendering of the
    /// state (`sim` an environment of this dataset's kind).
    pub fn push_frame(&self, sim: &dyn Environment, e: usize, t: usize, out: &mut Vec<u8>) {
        match self.frames {
            Frames::Stored => out.extend_from_slice(&self.frame(e, t)),
            Frames::Rendered => out.extend(rgb_frame(sim, self.state(e, t), self.image_size)),
        }
    }

    /// State `t` of episode `e`.
    pub fn state(&self, e: usize, t: usize) -> &[f32] {
        let d = self.state_dim();
        &self.states[(e * (self.steps + 1) + t) * d..][..d]
    }

    /// Action `t` of episode `e`.
    pub fn action(&self, e: usize, t: usize) -> [f32; 2] {
        let a = &self.actions[(e * self.steps + t) * 2..][..2];
        [a[0], a[1]]
    }

    /// PushT only: the fraction of env steps in which the block moves (its origin by more than
    /// 0.5 px or its angle by more than 0.01 rad); `None` for the other environments.
    pub fn block_moving_fraction(&self) -> Option<f32> {
        (self.env == EnvKind::Pusht).then(|| {
            let moved: usize = (0..self.episodes)
                .map(|e| {
                    (0..self.steps)
                        .filter(|&t| pusht_expert::block_moved(self.state(e, t), self.state(e, t + 1)))
                        .count()
                })
                .sum();
            moved as f32 / (self.episodes * self.steps) as f32
        })
    }

    /// Serialises to safetensors bytes.
    pub fn to_safetensors(&self) -> Result<Vec<u8>> {
        let (n, t, s, d) = (self.episodes, self.steps, self.image_size, self.state_dim());
        let bytes_f32 = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let (actions, states) = (bytes_f32(&self.actions), bytes_f32(&self.states));
        fn view(dtype: Dtype, shape: Vec<usize>, data: &[u8]) -> Result<TensorView<'_>> {
            TensorView::new(dtype, shape, data).map_err(|e| Error::InvalidFile(e.to_string()))
        }
        let mut tensors = vec![
            ("actions", view(Dtype::F32, vec![n, t, 2], &actions)?),
            ("states", view(Dtype::F32, vec![n, t + 1, d], &states)?),
        ];
        if self.frames == Frames::Stored {
            tensors.push(("obs", view(Dtype::U8, vec![n, t + 1, s, s, 3], &self.obs)?));
        }
        safetensors::serialize(tensors, Some(self.metadata())).map_err(|e| Error::InvalidFile(e.to_string()))
    }

    /// The safetensors metadata of this dataset.
    pub fn metadata(&self) -> HashMap<String, String> {
        HashMap::from([
            ("format".into(), FORMAT.into()),
            ("env".into(), self.env.name().into()),
            ("seed".into(), self.seed.to_string()),
            ("episodes".into(), self.episodes.to_string()),
            ("steps".into(), self.steps.to_string()),
            ("image_size".into(), self.image_size.to_string()),
            ("state_names".into(), self.state_names.join(",")),
            ("cross_rate".into(), self.cross_rate.to_string()),
            ("policy".into(), self.policy.name().into()),
            ("frames".into(), self.frames.name().into()),
        ])
    }

    /// Reads a dataset back, checking every shape against the metadata.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self> {
        let bad = |m: String| Error::InvalidFile(format!("dataset: {m}"));
        let (_, meta) = SafeTensors::read_metadata(bytes).map_err(|e| bad(e.to_string()))?;
        let st = SafeTensors::deserialize(bytes).map_err(|e| bad(e.to_string()))?;
        let meta = meta.metadata().clone().ok_or_else(|| bad("no metadata".into()))?;
        let get = |k: &str| meta.get(k).cloned().ok_or_else(|| bad(format!("metadata has no '{k}'")));
        if get("format")? != FORMAT {
            return Err(bad(format!("format is not {FORMAT}")));
        }
        let num = |k: &str| get(k)?.parse::<usize>().map_err(|_| bad(format!("metadata '{k}' is not a number")));
        let env: EnvKind = get("env")?.parse()?;
        let (episodes, steps, image_size) = (num("episodes")?, num("steps")?, num("image_size")?);
        let seed = get("seed")?.parse::<u64>().map_err(|_| bad("seed is not a number".into()))?;
        let state_names: Vec<String> = get("state_names")?.split(',').map(str::to_string).collect();
        let cross_rate = match meta.get("cross_rate") {
            None => 0.0,
            Some(v) => v
                .parse::<f32>()
                .ok()
                .filter(|r| (0.0..=1.0).contains(r))
                .ok_or_else(|| bad(format!("cross_rate '{v}' is not a fraction")))?,
        };
        let policy = match meta.get("policy") {
            None => Policy::Random,
            Some(v) => v.parse().map_err(|_| bad(format!("policy '{v}' is not random or expert")))?,
        };
        let frames = match meta.get("frames").map(String::as_str) {
            None | Some("stored") => Frames::Stored,
            Some("rendered") => Frames::Rendered,
            Some(v) => return Err(bad(format!("frames '{v}' is not stored or rendered"))),
        };
        let tensor = |name: &str, dtype: Dtype, shape: Vec<usize>| {
            let t = st.tensor(name).map_err(|e| bad(format!("{name}: {e}")))?;
            if t.dtype() != dtype || t.shape() != shape.as_slice() {
                return Err(bad(format!("{name} is {:?} {:?}, expected {dtype:?} {shape:?}", t.dtype(), t.shape())));
            }
            Ok(t.data().to_vec())
        };
        let f32s = |b: Vec<u8>| b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let d = state_names.len();
        Ok(Dataset {
            obs: match frames {
                Frames::Stored => tensor("obs", Dtype::U8, vec![episodes, steps + 1, image_size, image_size, 3])?,
                Frames::Rendered => Vec::new(),
            },
            actions: f32s(tensor("actions", Dtype::F32, vec![episodes, steps, 2])?),
            states: f32s(tensor("states", Dtype::F32, vec![episodes, steps + 1, d])?),
            env,
            seed,
            episodes,
            steps,
            image_size,
            state_names,
            cross_rate,
            policy,
            frames,
        })
    }
}

/// The frame of `state` as a dataset holds it: `sim`'s `size × size` rendering, RGB.
fn rgb_frame(sim: &dyn Environment, state: &[f32], size: usize) -> Vec<u8> {
    rgba_to_rgb(&sim.render_state(state, size))
}

/// Generates `episodes` random trajectories of `steps` actions, rendering every state at
/// `image_size`. `progress` is called after each episode with the number done.
pub fn generate(
    env: EnvKind,
    episodes: usize,
    steps: usize,
    seed: u64,
    image_size: usize,
    progress: impl FnMut(usize),
) -> Result<Dataset> {
    generate_with_crossings(env, episodes, steps, seed, image_size, 0.0, progress)
}

/// [`generate`], with each episode drawn (by its own seed) to be a
/// [`crossing_trajectory`](super::Environment::crossing_trajectory) with probability
/// `cross_rate`.
pub fn generate_with_crossings(
    env: EnvKind,
    episodes: usize,
    steps: usize,
    seed: u64,
    image_size: usize,
    cross_rate: f32,
    progress: impl FnMut(usize),
) -> Result<Dataset> {
    generate_with_policy(env, Policy::Random, Frames::Stored, episodes, steps, seed, image_size, cross_rate, progress)
}

/// [`generate_with_crossings`] with a choice of policy and of frame storage: [`Policy::Expert`] is
/// PushT's only (other environments refuse it) and draws no crossings; [`Frames::Rendered`] keeps
/// the states only.
#[allow(clippy::too_many_arguments)]
pub fn generate_with_policy(
    env: EnvKind,
    policy: Policy,
    frames: Frames,
    episodes: usize,
    steps: usize,
    seed: u64,
    image_size: usize,
    cross_rate: f32,
    mut progress: impl FnMut(usize),
) -> Result<Dataset> {
    if policy == Policy::Expert && env != EnvKind::Pusht {
        return Err(Error::InvalidArgument(format!(
            "the expert policy exists only for pusht, not {env} (use the random policy)"
        )));
    }
    if policy == Policy::Expert && cross_rate > 0.0 {
        return Err(Error::InvalidArgument(
            "crossing trajectories are random walks: a cross rate needs the random policy".into(),
        ));
    }
    if episodes == 0 || steps == 0 {
        return Err(Error::InvalidArgument("episodes and steps must be at least 1".into()));
    }
    if !(0.0..=1.0).contains(&cross_rate) {
        return Err(Error::InvalidArgument(format!("cross rate {cross_rate} is not a fraction in [0, 1]")));
    }
    if !(8..=512).contains(&image_size) {
        return Err(Error::InvalidArgument(format!("image size {image_size} is outside 8..=512")));
    }
    let mut sim = make(env);
    if cross_rate > 0.0 {
        sim.crossing_trajectory(seed, 1)?;
    }
    let state_names: Vec<String> = sim.state_names().iter().map(|s| s.to_string()).collect();
    let frame = image_size * image_size * 3;
    let stored = frames == Frames::Stored;
    let mut obs = Vec::with_capacity(if stored { episodes * (steps + 1) * frame } else { 0 });
    let mut actions = Vec::with_capacity(episodes * steps * 2);
    let mut states = Vec::with_capacity(episodes * (steps + 1) * state_names.len());
    for e in 0..episodes {
        let episode_seed = rng::derive_seed(seed, e as u64);
        let crosses =
            cross_rate > 0.0 && rng::uniform(&mut rng::rng(rng::derive_seed(episode_seed, 2)), 0.0, 1.0) < cross_rate;
        let traj = if crosses {
            sim.crossing_trajectory(episode_seed, steps)?
        } else {
            policy.trajectory(sim.as_mut(), episode_seed, steps)?
        };
        for s in &traj.states {
            if stored {
                obs.extend(rgb_frame(sim.as_ref(), s, image_size));
            }
            states.extend_from_slice(s);
        }
        actions.extend(traj.actions.iter().flatten());
        progress(e + 1);
    }
    Ok(Dataset {
        env,
        seed,
        episodes,
        steps,
        image_size,
        state_names,
        cross_rate,
        policy,
        frames,
        obs,
        actions,
        states,
    })
}
