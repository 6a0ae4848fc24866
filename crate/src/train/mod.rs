//! Training a world model with (λ > 0) or without (λ = 0) temporal straightening.
//!
//! A sample is 4 frames spaced by the frameskip and the 3 action chunks between them. The
//! encoder embeds all 4; the predictor, given frames 0–2 and their chunks, predicts latents 1–3
//! against a **stop-gradient** target: L_pred = MSE(ẑ, sg(z)). L_curv = 1 − cos(v_t, v_{t+1})
//! over the sample's 3 latent velocities (pairs with a velocity norm ≤ 1e-6 masked). A VICReg
//! variance hinge (weight `var_weight`, per-dimension std ≥ 1) guards against collapse, which the
//! stop-gradient alone does not prevent. The decoder learns from detached latents only.
//!
//! Optionally (`rollout > 0`, not in the paper) an autoregressive rollout loss L_roll: from the
//! sample's first latent alone the predictor rolls out 3 steps feeding back its own predictions,
//! as a planner does, against the same stop-gradient targets. Teacher forcing trains each step on
//! true history only, so the errors a plan's 5-step rollout compounds are never trained away.
//!
//! Optionally (`idm > 0`, not in the paper; PLDM's inverse-dynamics term) an inverse-dynamics
//! loss L_idm: a small MLP head, used only in training and not shipped, predicts each normalised
//! action chunk from the latent before it and the latent's change over it, and its gradient
//! reaches the encoder through both. The prediction loss alone rewards a latent that ignores what the actions move
//! (it is then trivially predictable); L_idm rewards one that encodes it.
//!
//! Total = L_pred + λ·L_curv + var_weight·L_var + rollout·L_roll + idm·L_idm + L_dec, with one
//! AdamW per parameter group.
//! An epoch draws `windows` random windows from every training episode (90% of the episodes;
//! the last 10% are held out for validation, on fixed windows). The core does no I/O: the CLI
//! writes the checkpoints and logs this module returns.

pub mod adamw;

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use web_time::Instant;

use crate::env::dataset::Dataset;
use crate::env::rng::{self as erng};
use crate::model::{weights, Config, Observation, WorldModel, GROUPS, PROPRIO_GROUP};
use crate::{Error, Result};
use adamw::{AdamW, AdamWParams};

/// Frames per training sample (K = 3 history plus the last target).
pub const WINDOW: usize = 4;
/// Samples per batch whose first frame trains the decoder.
pub const DECODED: usize = 8;
/// The training-only parameter group of the inverse-dynamics head (in checkpoints, never in
/// weight files).
const IDM_GROUP: &str = "idm";
/// Hidden width of the inverse-dynamics head.
const IDM_HIDDEN: usize = 128;

/// Inverse dynamics (training only): the latent before a chunk and the latent's change over it
/// `[N, 2D]` → the chunk's normalised actions `[N, chunk]`, through one hidden ReLU layer. The
/// change is an input of its own: a latent that barely registers the agent moves by a few
/// hundredths per step, which a layer fed both whole latents would first have to learn to
/// subtract, while the gradient on the change pushes it along the actions from the first step.
struct IdmHead {
    fc1: candle_nn::Linear,
    fc2: candle_nn::Linear,
}

impl IdmHead {
    fn new(cfg: &Config, vb: VarBuilder) -> Result<Self> {
        Ok(IdmHead {
            fc1: candle_nn::linear(2 * cfg.latent_dim, IDM_HIDDEN, vb.pp("fc1"))?,
            fc2: candle_nn::linear(IDM_HIDDEN, cfg.chunk_dim(), vb.pp("fc2"))?,
        })
    }

    /// MSE of the chunks `[B, W − 1, chunk]` predicted from successive latents of `z` `[B, W, D]`.
    fn loss(&self, z: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        use candle_core::Module;
        let (b, w, d) = z.dims3()?;
        let (before, after) = (z.narrow(1, 0, w - 1)?, z.narrow(1, 1, w - 1)?);
        let pairs = Tensor::cat(&[&before, &(after - &before)?], 2)?.reshape((b * (w - 1), 2 * d))?;
        let out = self.fc2.forward(&self.fc1.forward(&pairs)?.relu()?)?;
        Ok((out - chunks.reshape((b * (w - 1), chunks.dim(2)?))?)?.sqr()?.mean_all()?)
    }
}

/// Learning rates per parameter group.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearningRates {
    /// Image encoder.
    pub encoder: f64,
    /// Action encoder.
    pub action_encoder: f64,
    /// Predictor.
    pub predictor: f64,
    /// Decoder.
    pub decoder: f64,
}

impl LearningRates {
    fn of(&self, group: &str) -> f64 {
        match group {
            "encoder" => self.encoder,
            "action_encoder" | PROPRIO_GROUP => self.action_encoder,
            "predictor" | IDM_GROUP => self.predictor,
            _ => self.decoder,
        }
    }
}

/// The spread the variance hinge keeps at or above `var_target`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VarKind {
    /// Each dimension's std over the batch (VICReg). With a LayerNorm'd latent it demands an
    /// isotropic spread over every dimension.
    #[default]
    PerDim,
    /// The root-mean-square std over all dimensions: collapse is still forbidden, but the latent
    /// may concentrate its spread in a few directions (a low-dimensional, straight manifold).
    Total,
    /// Like `Total`, on each latent's deviation from its own window's mean: the latent must
    /// change *within* a trajectory, so a static feature (Wall's door, which differs between
    /// trajectories but not along one) cannot satisfy the hinge on its own.
    Temporal,
}

impl std::str::FromStr for VarKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "per-dim" => Ok(VarKind::PerDim),
            "total" => Ok(VarKind::Total),
            "temporal" => Ok(VarKind::Temporal),
            other => {
                Err(Error::InvalidArgument(format!("variance hinge must be per-dim, total or temporal, got '{other}'")))
            }
        }
    }
}

/// What a training run does (stored in checkpoints, so a resume continues the same run).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainOptions {
    /// Curvature weight λ (0 = unstraightened).
    pub lambda: f32,
    /// Weight of the variance hinge.
    pub var_weight: f32,
    /// The per-dimension std below which the hinge acts. With a LayerNorm'd latent a target
    /// of 1 demands an isotropic spread over every dimension, which fights straightening;
    /// a lower one only forbids collapse.
    #[serde(default = "one")]
    pub var_target: f32,
    /// What the hinge measures (see [`VarKind`]).
    #[serde(default)]
    pub var_kind: VarKind,
    /// Epochs to train in total.
    pub epochs: usize,
    /// Samples per batch.
    pub batch: usize,
    /// Random windows drawn per training episode per epoch.
    pub windows: usize,
    /// Seed of initialisation and sampling.
    pub seed: u64,
    /// Learning rates (the peak rates under a schedule).
    pub lr: LearningRates,
    /// How the learning rates change over the run (constant in runs made before it existed).
    #[serde(default)]
    pub schedule: LrSchedule,
    /// Curvature warm-up, a fraction F of the run's steps: λ is 0 for the first F/2 and ramps
    /// linearly to its full value at F (0: full λ from the first step). The cosine is scale-free,
    /// so while a fresh encoder's latents barely move its gradient is as large as ever and
    /// dominates the prediction loss's; the warm-up lets the latent spread first.
    #[serde(default)]
    pub curv_warmup: f32,
    /// Weight of the autoregressive rollout loss L_roll (0 in the paper and in runs made before
    /// it existed: teacher forcing only).
    #[serde(default)]
    pub rollout: f32,
    /// Warm-up of the rollout loss, a fraction of the run shaped like `curv_warmup`. From the
    /// first step, the rollout loss held a fresh encoder's barely-moving latent collapsed (Medium:
    /// std 0.01 after 6 epochs, where the teacher-forced run had spread to 1.00 by epoch 3).
    #[serde(default)]
    pub rollout_warmup: f32,
    /// Epochs of a second, predictor-only phase after the `epochs` joint ones (0 = none, as in
    /// the paper): the encoder is frozen, the latent of every training frame is encoded once, and
    /// only the action encoder and the predictor train — on every window of every training
    /// episode, with teacher forcing plus `rollout`·L_roll, in batches of `predictor_batch`,
    /// under their own cosine decay from the groups' peak rates. The joint phase shapes (and
    /// straightens) the latent; this one only fits the predictor to it, for both twins alike.
    #[serde(default)]
    pub predictor_epochs: usize,
    /// Windows per batch in the predictor-only phase.
    #[serde(default = "default_predictor_batch")]
    pub predictor_batch: usize,
    /// Random windows per training episode in each predictor-only epoch (0 = every window).
    #[serde(default)]
    pub predictor_windows: usize,
    /// Weight of the inverse-dynamics loss L_idm (0 in the paper and in runs made before it
    /// existed; see the module docs). The same for a straightened model and its twin.
    #[serde(default)]
    pub idm: f32,
}

fn default_predictor_batch() -> usize {
    256
}

/// The learning-rate schedule of a run, as a factor on every group's rate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LrSchedule {
    /// The same rates throughout.
    #[default]
    Constant,
    /// A linear warm-up over the first 5 % of the steps, then a cosine decay towards zero at
    /// the run's last step. The run's length (`epochs`) is then fixed when it starts.
    Cosine,
}

impl LrSchedule {
    /// The factor on the rates for optimiser step `step` (0-based) of a run of `total` steps.
    pub fn factor(self, step: usize, total: usize) -> f64 {
        match self {
            LrSchedule::Constant => 1.0,
            LrSchedule::Cosine => {
                let warm = (total / 20).max(1);
                if step < warm {
                    return (step + 1) as f64 / warm as f64;
                }
                let p = (step - warm) as f64 / total.saturating_sub(warm).max(1) as f64;
                0.5 * (1.0 + (std::f64::consts::PI * p.min(1.0)).cos())
            }
        }
    }
}

impl std::str::FromStr for LrSchedule {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "constant" => Ok(LrSchedule::Constant),
            "cosine" => Ok(LrSchedule::Cosine),
            other => {
                Err(Error::InvalidArgument(format!("learning-rate schedule must be constant or cosine, got '{other}'")))
            }
        }
    }
}

fn one() -> f32 {
    1.0
}

impl Default for TrainOptions {
    /// The settings the shipped straightened models use (recorded in each file): λ = 1 (the
    /// paper's 0.1 barely straightened in our ~1,000-step budget on Wall's validation split),
    /// batch 32; the paper's encoder lr (1e-5) is far too slow for so few steps, so the encoder
    /// trains at 3e-4 beside the predictor's 5e-4 (the same for both twins).
    fn default() -> Self {
        TrainOptions {
            lambda: 1.0,
            var_weight: 1.0,
            var_target: 1.0,
            var_kind: VarKind::PerDim,
            epochs: 10,
            batch: 32,
            windows: 2,
            seed: 0,
            lr: LearningRates { encoder: 3e-4, action_encoder: 5e-4, predictor: 5e-4, decoder: 3e-4 },
            schedule: LrSchedule::Constant,
            curv_warmup: 0.0,
            rollout: 0.0,
            rollout_warmup: 0.0,
            predictor_epochs: 0,
            predictor_batch: default_predictor_batch(),
            predictor_windows: 0,
            idm: 0.0,
        }
    }
}

impl TrainOptions {
    /// The paper's training regime (its code's `conf/train.yaml` and the appendix table): the
    /// stop-gradient alone against collapse (no variance hinge), no inverse-dynamics, rollout or
    /// predictor-only terms, a constant rate of 1e-6 for the global encoder, 5e-4 for the
    /// predictor and the action / proprio encoders, 3e-4 for the decoder, batch 32. The paper
    /// visits every stride-1 window of every episode each epoch; here an epoch draws `windows`
    /// random windows per episode, so that a run of a given length checkpoints more often.
    pub fn paper(lambda: f32, epochs: usize, windows: usize, seed: u64) -> Self {
        TrainOptions {
            lambda,
            var_weight: 0.0,
            epochs,
            batch: 32,
            windows,
            seed,
            lr: LearningRates { encoder: 1e-6, action_encoder: 5e-4, predictor: 5e-4, decoder: 3e-4 },
            ..TrainOptions::default()
        }
    }

    /// [`paper`](Self::paper) with the two changes it needs at our scale (a few thousand steps
    /// on one CPU core, not 20 epochs of every window on a GPU): at 1e-6 the encoder barely moves
    /// from its initialisation, so λ cannot straighten it (the twins' curvature stays equal), and
    /// at a rate that does move it the stop-gradient alone lets the latent collapse. So the
    /// encoder trains at 3e-4 and a VICReg variance hinge (weight 1, per-dimension std ≥ 1: the
    /// paper's code's `vcreg` std term) holds the latent's spread. The same for both twins.
    pub fn paper_hinge(lambda: f32, epochs: usize, windows: usize, seed: u64) -> Self {
        let mut o = Self::paper(lambda, epochs, windows, seed);
        o.lr.encoder = 3e-4;
        (o.var_weight, o.var_target, o.var_kind) = (1.0, 1.0, VarKind::PerDim);
        o
    }
}

/// Losses and metrics of one epoch (one JSON line of the training log).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochLog {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Optimiser steps so far.
    pub steps: usize,
    /// Mean training L_pred.
    pub train_pred: f32,
    /// Mean training L_curv.
    pub train_curv: f32,
    /// Mean training variance hinge.
    pub train_var: f32,
    /// Mean training decoder loss.
    pub train_dec: f32,
    /// Validation L_pred.
    pub val_pred: f32,
    /// Validation L_curv.
    pub val_curv: f32,
    /// Validation mean cosine similarity of successive latent velocities.
    pub val_cos: f32,
    /// Validation latent std (mean over dims of the per-dim std): near 0 means collapse.
    pub latent_std: f32,
    /// Validation MSE of predicting "the latent stays put" (z_{t+1} ≈ z_t): the baseline
    /// `val_pred` must beat for the predictor to have learned the actions' effect.
    #[serde(default)]
    pub val_stay: f32,
    /// Validation L_roll: MSE of the 3-step autoregressive rollout from each window's first latent
    /// (logged whatever the loss weight; absent in older logs).
    #[serde(default)]
    pub val_roll: f32,
    /// Validation MSE of "the latent stays at the window's first one" over the same 3 steps: the
    /// baseline `val_roll` must beat.
    #[serde(default)]
    pub val_roll_stay: f32,
    /// Mean training and validation L_idm (0 without the head; absent in older logs). The MSE of
    /// predicting every normalised action as its mean is about 1.
    #[serde(default)]
    pub train_idm: f32,
    /// See `train_idm`.
    #[serde(default)]
    pub val_idm: f32,
    /// An epoch of the predictor-only phase (encoder, decoder frozen; `train_curv`, `train_var`
    /// and `train_dec` are then 0).
    #[serde(default)]
    pub predictor_only: bool,
    /// Wall-clock seconds of training so far.
    pub seconds: f64,
}

/// Losses of one batch.
#[derive(Clone, Copy, Debug, Default)]
pub struct BatchLosses {
    /// L_pred.
    pub pred: f32,
    /// L_curv.
    pub curv: f32,
    /// Variance hinge.
    pub var: f32,
    /// Decoder MSE.
    pub dec: f32,
    /// Mean masked cosine.
    pub cos: f32,
    /// Latent std.
    pub std: f32,
    /// MSE of the stay-put prediction.
    pub stay: f32,
    /// L_roll.
    pub roll: f32,
    /// MSE of staying at the first latent over the rollout's steps.
    pub roll_stay: f32,
    /// L_idm (0 without the head).
    pub idm: f32,
}

/// The loss terms of one batch, as scalar tensors.
pub struct LossTerms {
    /// MSE of predicted vs stop-gradient target latents.
    pub pred: Tensor,
    /// 1 − mean masked cosine of successive velocities.
    pub curv: Tensor,
    /// Variance hinge.
    pub var: Tensor,
    /// Decoder MSE on detached latents.
    pub dec: Tensor,
    /// Mean masked cosine.
    pub mean_cos: Tensor,
    /// Mean per-dimension latent std.
    pub std: Tensor,
    /// MSE of predicting z_{t+1} by z_t (a baseline for `pred`).
    pub stay: Tensor,
    /// MSE of the autoregressive rollout from the first latent vs the stop-gradient targets.
    pub roll: Tensor,
    /// MSE of predicting z_1..z_3 by z_0 (a baseline for `roll`).
    pub roll_stay: Tensor,
    /// Inverse-dynamics MSE (0 without the head).
    pub idm: Tensor,
}

/// A training run in memory.
pub struct Trainer<'a> {
    data: &'a Dataset,
    /// Run settings.
    pub options: TrainOptions,
    /// The model being trained.
    pub model: WorldModel,
    maps: Vec<(String, VarMap)>,
    opts: Vec<AdamW>,
    rng: ChaCha8Rng,
    /// Epochs completed.
    pub epoch: usize,
    /// Optimiser steps taken.
    pub steps: usize,
    /// Training seconds before this process (from a checkpoint) plus this process's.
    elapsed_before: f64,
    started: Instant,
    /// Logs of completed epochs.
    pub logs: Vec<EpochLog>,
    train_eps: Vec<usize>,
    val_windows: Vec<(usize, usize)>,
    /// The frozen encoder's latents of every training frame, `[train episodes · (steps + 1), D]`
    /// (built at the first predictor-only epoch, rebuilt after a resume).
    latents: Option<Tensor>,
    /// The inverse-dynamics head, when `options.idm > 0`.
    idm: Option<IdmHead>,
}

fn span(cfg: &Config) -> usize {
    (WINDOW - 1) * cfg.frameskip
}

/// Deterministic initialisation from the run seed (candle's CPU RNG cannot be seeded):
/// LayerNorm gains 1, biases 0, positional embeddings N(0, 0.02²), other weights
/// U(±1/√fan_in).
fn init_vars(maps: &[(String, VarMap)], seed: u64) -> Result<()> {
    let mut rng = erng::rng(erng::derive_seed(seed, 0x1417));
    for (_, map) in maps {
        let data = map.data().lock().map_err(|_| Error::Candle("var map lock poisoned".into()))?;
        let mut names: Vec<&String> = data.keys().collect();
        names.sort();
        for name in names {
            let var = &data[name];
            let dims = var.dims().to_vec();
            let n: usize = dims.iter().product();
            let leaf = name.rsplit('.').next().unwrap_or("");
            let parent = name.rsplit('.').nth(1).unwrap_or("");
            let values: Vec<f32> = if leaf == "pos" {
                (0..n).map(|_| 0.02 * erng::normal(&mut rng) as f32).collect()
            } else if dims.len() == 1 && parent.starts_with("norm") && leaf == "weight" {
                vec![1.0; n]
            } else if dims.len() == 1 {
                vec![0.0; n]
            } else {
                let fan_in: usize = dims[1..].iter().product();
                let bound = 1.0 / (fan_in as f32).sqrt();
                (0..n).map(|_| erng::uniform(&mut rng, -bound, bound)).collect()
            };
            var.set(&Tensor::from_vec(values, dims, &Device::Cpu)?)?;
        }
    }
    Ok(())
}

/// Per-component mean and (population) std of rows of `d` values, accumulated in f64 (std at
/// least 1e-4).
fn component_stats<R: AsRef<[f32]>>(rows: impl IntoIterator<Item = R>, d: usize) -> (Vec<f32>, Vec<f32>) {
    let (mut s, mut s2, mut n) = (vec![0f64; d], vec![0f64; d], 0f64);
    for row in rows {
        for (k, &v) in row.as_ref().iter().enumerate() {
            s[k] += f64::from(v);
            s2[k] += f64::from(v).powi(2);
        }
        n += 1.0;
    }
    let mean: Vec<f32> = s.iter().map(|v| (v / n) as f32).collect();
    let std: Vec<f32> = (0..d).map(|k| ((s2[k] / n - (s[k] / n).powi(2)).max(1e-8).sqrt()) as f32).collect();
    (mean, std)
}

/// Mean and std of the dataset's actions per component (from the training episodes only).
fn action_stats(data: &Dataset, eps: &[usize]) -> (Vec<f32>, Vec<f32>) {
    component_stats(eps.iter().flat_map(|&e| (0..data.steps).map(move |t| data.action(e, t))), 2)
}

/// Mean and std of the proprio inputs ([`EnvKind::proprio`]) over every frame of the training
/// episodes (empty for an env without them).
fn proprio_stats(data: &Dataset, eps: &[usize]) -> (Vec<f32>, Vec<f32>) {
    component_stats(
        eps.iter().flat_map(|&e| (0..=data.steps).map(move |t| data.env.proprio(data.state(e, t)))),
        data.env.proprio_dim(),
    )
}

impl<'a> Trainer<'a> {
    /// A new run on `data` with the given architecture (action statistics are measured here).
    pub fn new(mut cfg: Config, data: &'a Dataset, options: TrainOptions) -> Result<Self> {
        if data.env != cfg.env {
            return Err(Error::InvalidArgument(format!("dataset is for {}, the model for {}", data.env, cfg.env)));
        }
        if data.image_size != cfg.image_size {
            return Err(Error::InvalidArgument(format!(
                "dataset frames are {} px, the model takes {}",
                data.image_size, cfg.image_size
            )));
        }
        if data.steps < span(&cfg) {
            return Err(Error::InvalidArgument(format!(
                "episodes of {} steps are shorter than a window ({})",
                data.steps,
                span(&cfg)
            )));
        }
        if options.batch == 0 || options.windows == 0 || options.predictor_batch == 0 {
            return Err(Error::InvalidArgument(
                "batch, windows and the predictor phase's batch must be at least 1".into(),
            ));
        }
        if !(options.idm >= 0.0 && options.idm.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "the inverse-dynamics loss weight must be a finite number ≥ 0, got {}",
                options.idm
            )));
        }
        if !(options.rollout >= 0.0 && options.rollout.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "the rollout loss weight must be a finite number ≥ 0, got {}",
                options.rollout
            )));
        }
        if !(0.0..=1.0).contains(&options.curv_warmup) {
            return Err(Error::InvalidArgument(format!(
                "the curvature warm-up must be a fraction from 0 to 1, got {}",
                options.curv_warmup
            )));
        }
        if !(0.0..=1.0).contains(&options.rollout_warmup) {
            return Err(Error::InvalidArgument(format!(
                "the rollout warm-up must be a fraction from 0 to 1, got {}",
                options.rollout_warmup
            )));
        }
        let n_val = (data.episodes / 10).max(1);
        if data.episodes < n_val + 1 {
            return Err(Error::InvalidArgument("need at least 2 episodes (one held out)".into()));
        }
        let train_eps: Vec<usize> = (0..data.episodes - n_val).collect();
        let (mean, std) = action_stats(data, &train_eps);
        cfg.action_mean = mean;
        cfg.action_std = std;
        if cfg.proprio_dim > 0 {
            (cfg.proprio_mean, cfg.proprio_std) = proprio_stats(data, &train_eps);
        }
        // The proprio encoder's group (if any) follows the four, and the head's comes last, so
        // the other groups' initialisation depends on neither.
        let groups = GROUPS
            .iter()
            .copied()
            .chain((cfg.proprio_dim > 0).then_some(PROPRIO_GROUP))
            .chain((options.idm > 0.0).then_some(IDM_GROUP));
        let maps: Vec<(String, VarMap)> = groups.map(|g| (g.to_string(), VarMap::new())).collect();
        let vbs: HashMap<String, VarBuilder<'static>> =
            maps.iter().map(|(g, m)| (g.clone(), VarBuilder::from_varmap(m, DType::F32, &Device::Cpu).pp(g))).collect();
        let model = WorldModel::new(cfg, |g| vbs[g].clone())?;
        let idm = vbs.get(IDM_GROUP).map(|vb| IdmHead::new(&model.cfg, vb.clone())).transpose()?;
        init_vars(&maps, options.seed)?;
        let opts = maps
            .iter()
            .map(|(g, m)| {
                let vars: Vec<(String, Var)> = m
                    .data()
                    .lock()
                    .map_err(|_| Error::Candle("lock".into()))?
                    .iter()
                    .map(|(k, v)| (k.clone(), v.clone()))
                    .collect();
                AdamW::new(vars, AdamWParams::with_lr(options.lr.of(g)))
            })
            .collect::<Result<Vec<_>>>()?;
        let cfg = &model.cfg;
        let last = data.steps - span(cfg);
        let val_windows =
            (data.episodes - n_val..data.episodes).flat_map(|e| (0..4).map(move |k| (e, k * last / 3))).collect();
        Ok(Trainer {
            data,
            rng: ChaCha8Rng::seed_from_u64(erng::derive_seed(options.seed, 0x5a3)),
            options,
            model,
            maps,
            opts,
            epoch: 0,
            steps: 0,
            elapsed_before: 0.0,
            started: Instant::now(),
            logs: Vec::new(),
            train_eps,
            val_windows,
            latents: None,
            idm,
        })
    }

    /// Optimiser steps in one epoch (only full batches are drawn).
    pub fn steps_per_epoch(&self) -> usize {
        self.train_eps.len() * self.options.windows / self.options.batch
    }

    /// Optimiser steps of the whole run (`epochs` epochs).
    pub fn total_steps(&self) -> usize {
        self.steps_per_epoch() * self.options.epochs
    }

    /// The curvature weight at optimiser step `step` (0-based), after the warm-up.
    pub fn lambda_at(&self, step: usize) -> f64 {
        f64::from(self.options.lambda) * self.warmup_factor(step, self.options.curv_warmup)
    }

    /// The rollout loss's weight at optimiser step `step` (0-based), after its warm-up.
    pub fn rollout_at(&self, step: usize) -> f64 {
        f64::from(self.options.rollout) * self.warmup_factor(step, self.options.rollout_warmup)
    }

    /// 0 for the first `f / 2` of the run's steps, then a linear ramp to 1 at `f` (1 throughout
    /// for `f = 0`).
    fn warmup_factor(&self, step: usize, f: f32) -> f64 {
        let f = f64::from(f);
        if f <= 0.0 {
            return 1.0;
        }
        let p = step as f64 / self.total_steps().max(1) as f64;
        ((p - f / 2.0) / (f / 2.0)).clamp(0.0, 1.0)
    }

    /// Training seconds so far, across resumes.
    pub fn seconds(&self) -> f64 {
        self.elapsed_before + self.started.elapsed().as_secs_f64()
    }

    /// The observation of `B·4` frames (with their proprio inputs, for a model with a proprio
    /// encoder) and normalised chunks `[B, 3, chunk]` for windows (episode, t0).
    fn batch(&self, windows: &[(usize, usize)]) -> Result<(Observation, Tensor)> {
        let cfg = &self.model.cfg;
        let fs = cfg.frameskip;
        let mut rgb = Vec::with_capacity(windows.len() * WINDOW * self.data.frame_len());
        let mut proprio = Vec::with_capacity(windows.len() * WINDOW * cfg.proprio_dim);
        let mut raw = Vec::with_capacity(windows.len() * (WINDOW - 1) * cfg.chunk_dim());
        for &(e, t0) in windows {
            for k in 0..WINDOW {
                rgb.extend_from_slice(self.data.frame(e, t0 + k * fs));
                if cfg.proprio_dim > 0 {
                    proprio.extend(cfg.env.proprio(self.data.state(e, t0 + k * fs)));
                }
            }
            for t in t0..t0 + (WINDOW - 1) * fs {
                raw.extend(self.data.action(e, t));
            }
        }
        let frames = self.model.observation(&rgb, &proprio, windows.len() * WINDOW)?;
        let chunks = Tensor::from_vec(
            self.model.normalize_actions(&raw),
            (windows.len(), WINDOW - 1, cfg.chunk_dim()),
            &Device::Cpu,
        )?;
        Ok((frames, chunks))
    }

    /// The four loss terms on one batch, as tensors (so each can be differentiated alone).
    pub fn loss_terms(&self, frames: &Observation, chunks: &Tensor) -> Result<LossTerms> {
        self.loss_terms_with(frames, chunks, true)
    }

    /// Teacher-forced L_pred of windows of latents `z` `[B, 4, D]` against their own
    /// stop-gradient next latents and, with `with_roll`, L_roll and its stay-put baseline (the
    /// rollout sees only z_0, so its gradient reaches the encoder through z_0 alone).
    fn prediction_losses(
        &self,
        z: &Tensor,
        chunks: &Tensor,
        with_roll: bool,
    ) -> Result<(Tensor, Option<(Tensor, Tensor)>)> {
        let next = z.narrow(1, 1, WINDOW - 1)?.detach();
        let pred = (self.model.predict(&z.narrow(1, 0, WINDOW - 1)?, chunks)? - &next)?.sqr()?.mean_all()?;
        if !with_roll {
            return Ok((pred, None));
        }
        let z0 = z.narrow(1, 0, 1)?.squeeze(1)?;
        let rolled = self.model.rollout(&z0, chunks)?.narrow(1, 1, WINDOW - 1)?;
        let roll = (rolled - &next)?.sqr()?.mean_all()?;
        let roll_stay = next.broadcast_sub(&z0.unsqueeze(1)?.detach())?.sqr()?.mean_all()?;
        Ok((pred, Some((roll, roll_stay))))
    }

    /// [`loss_terms`](Self::loss_terms), rolling the predictor out only if `with_roll` (a training
    /// step whose rollout weight is 0 has no use for it; `roll` and `roll_stay` are then 0).
    fn loss_terms_with(&self, obs: &Observation, chunks: &Tensor, with_roll: bool) -> Result<LossTerms> {
        let cfg = &self.model.cfg;
        let b = chunks.dim(0)?;
        let z = self.model.encode(obs)?.reshape((b, WINDOW, cfg.latent_dim))?;
        let (pred_loss, rollout) = self.prediction_losses(&z, chunks, with_roll)?;
        let (cos, mask) = self.model.curvature_cosines(&z, cfg.curv)?;
        let n_pairs = mask.sum_all()?.to_scalar::<f32>()?;
        let mean_cos = ((&cos * &mask)?.sum_all()? / f64::from(n_pairs.max(1.0)))?;
        let curv = mean_cos.affine(-1.0, 1.0)?;
        let flat = z.reshape((b * WINDOW, cfg.latent_dim))?;
        let centred = flat.broadcast_sub(&flat.mean_keepdim(0)?)?;
        let std = (centred.sqr()?.mean(0)? + 1e-4)?.sqrt()?;
        let target = f64::from(self.options.var_target);
        let var = match self.options.var_kind {
            VarKind::PerDim => std.affine(-1.0, target)?.relu()?.mean_all()?,
            VarKind::Total => (centred.sqr()?.mean_all()? + 1e-4)?.sqrt()?.affine(-1.0, target)?.relu()?,
            VarKind::Temporal => {
                let dev = z.broadcast_sub(&z.mean_keepdim(1)?)?;
                (dev.sqr()?.mean_all()? + 1e-4)?.sqrt()?.affine(-1.0, target)?.relu()?
            }
        };
        // The decoder learns from the first frame of (at most) DECODED samples per batch: it is
        // for pictures only, and at 64 × 64 it would otherwise cost half as much as the encoder.
        let nd = b.min(DECODED);
        let first: Vec<u32> = (0..nd as u32).map(|i| i * WINDOW as u32).collect();
        let idx = Tensor::from_vec(first, nd, &Device::Cpu)?;
        let recon = self.model.decoder_forward(&flat.index_select(&idx, 0)?.detach())?;
        let dec = (recon - obs.frames.index_select(&idx, 0)?.detach())?.sqr()?.mean_all()?;
        let stay = (z.narrow(1, 1, WINDOW - 1)? - z.narrow(1, 0, WINDOW - 1)?)?.detach().sqr()?.mean_all()?;
        let (roll, roll_stay) = match rollout {
            Some(r) => r,
            None => (Tensor::new(0f32, &Device::Cpu)?, Tensor::new(0f32, &Device::Cpu)?),
        };
        let idm = match &self.idm {
            Some(head) => head.loss(&z, chunks)?,
            None => Tensor::new(0f32, &Device::Cpu)?,
        };
        Ok(LossTerms { pred: pred_loss, curv, var, dec, mean_cos, std: std.mean_all()?, stay, roll, roll_stay, idm })
    }

    /// Forward pass and losses on one batch; returns the total loss tensor and the numbers.
    fn losses(&self, frames: &Observation, chunks: &Tensor, train: bool) -> Result<(Tensor, BatchLosses)> {
        let rollout = self.rollout_at(self.steps);
        let t = self.loss_terms_with(frames, chunks, !train || rollout > 0.0)?;
        let numbers = BatchLosses {
            pred: t.pred.to_scalar()?,
            curv: t.curv.to_scalar()?,
            var: t.var.to_scalar()?,
            dec: t.dec.to_scalar()?,
            cos: t.mean_cos.to_scalar()?,
            std: t.std.to_scalar()?,
            stay: t.stay.to_scalar()?,
            roll: t.roll.to_scalar()?,
            roll_stay: t.roll_stay.to_scalar()?,
            idm: t.idm.to_scalar()?,
        };
        let mut total = (&t.pred + &t.dec)?;
        let lambda = self.lambda_at(self.steps);
        if train && lambda > 0.0 {
            total = (total + (t.curv * lambda)?)?;
        }
        if train && self.options.var_weight > 0.0 {
            total = (total + (t.var * f64::from(self.options.var_weight))?)?;
        }
        if train && rollout > 0.0 {
            total = (total + (t.roll * rollout)?)?;
        }
        if train && self.idm.is_some() {
            total = (total + (t.idm * f64::from(self.options.idm))?)?;
        }
        Ok((total, numbers))
    }

    /// Trains one epoch, calling `on_step(step_in_epoch, steps_in_epoch, losses)` after each
    /// batch, then validates; returns the epoch's log line.
    pub fn run_epoch(&mut self, mut on_step: impl FnMut(usize, usize, &BatchLosses)) -> Result<EpochLog> {
        if self.options.predictor_epochs > 0 && self.epoch >= self.options.epochs {
            if self.epoch >= self.options.epochs + self.options.predictor_epochs {
                return Err(Error::InvalidArgument(format!("the run's {} epochs are done", self.epoch)));
            }
            return self.run_predictor_epoch(on_step);
        }
        let last = self.data.steps - span(&self.model.cfg);
        let mut windows: Vec<(usize, usize)> = Vec::new();
        for &e in &self.train_eps {
            for _ in 0..self.options.windows {
                windows.push((e, rand::Rng::random_range(&mut self.rng, 0..=last)));
            }
        }
        windows.shuffle(&mut self.rng);
        let batches: Vec<&[(usize, usize)]> =
            windows.chunks(self.options.batch).filter(|c| c.len() == self.options.batch).collect();
        let mut sum = BatchLosses::default();
        for (i, w) in batches.iter().enumerate() {
            let (frames, chunks) = self.batch(w)?;
            let (total, l) = self.losses(&frames, &chunks, true)?;
            let grads = total.backward()?;
            let factor = self.options.schedule.factor(self.steps, self.total_steps());
            for ((g, _), opt) in self.maps.iter().zip(&mut self.opts) {
                opt.params.lr = self.options.lr.of(g) * factor;
                opt.step(&grads)?;
            }
            self.steps += 1;
            sum.pred += l.pred;
            sum.curv += l.curv;
            sum.var += l.var;
            sum.dec += l.dec;
            sum.idm += l.idm;
            on_step(i + 1, batches.len(), &l);
        }
        let n = batches.len().max(1) as f32;
        let means = BatchLosses {
            pred: sum.pred / n,
            curv: sum.curv / n,
            var: sum.var / n,
            dec: sum.dec / n,
            idm: sum.idm / n,
            ..BatchLosses::default()
        };
        self.finish_epoch(&means, false)
    }

    /// Validates, counts the epoch and logs it with the training means of its batches.
    fn finish_epoch(&mut self, train: &BatchLosses, predictor_only: bool) -> Result<EpochLog> {
        let val = self.validate()?;
        self.epoch += 1;
        let log = EpochLog {
            epoch: self.epoch,
            steps: self.steps,
            train_pred: train.pred,
            train_curv: train.curv,
            train_var: train.var,
            train_dec: train.dec,
            val_pred: val.pred,
            val_curv: val.curv,
            val_cos: val.cos,
            latent_std: val.std,
            val_stay: val.stay,
            val_roll: val.roll,
            val_roll_stay: val.roll_stay,
            train_idm: train.idm,
            val_idm: val.idm,
            predictor_only,
            seconds: self.seconds(),
        };
        self.logs.push(log.clone());
        Ok(log)
    }

    /// Optimiser steps in one predictor-only epoch (`predictor_windows` windows of every training
    /// episode, in batches of `predictor_batch`).
    pub fn predictor_steps_per_epoch(&self) -> usize {
        self.train_eps.len() * self.predictor_windows() / self.options.predictor_batch
    }

    /// Windows per training episode in a predictor-only epoch.
    fn predictor_windows(&self) -> usize {
        let all = self.data.steps - span(&self.model.cfg) + 1;
        match self.options.predictor_windows {
            0 => all,
            n => n.min(all),
        }
    }

    /// The (frozen) encoder's latents of every training frame, encoded at the first call, an
    /// episode (51–101 frames) a batch.
    fn cached_latents(&mut self) -> Result<Tensor> {
        if let Some(z) = &self.latents {
            return Ok(z.clone());
        }
        let t = self.data.steps + 1;
        let parts = self
            .train_eps
            .iter()
            .map(|&e| {
                let states: Vec<&[f32]> = (0..t).map(|k| self.data.state(e, k)).collect();
                Ok(self.model.encode_rgb(self.data.frames(e), &self.model.proprio_of(&states), t)?.detach())
            })
            .collect::<Result<Vec<_>>>()?;
        let z = Tensor::cat(&parts, 0)?;
        self.latents = Some(z.clone());
        Ok(z)
    }

    /// One epoch of the predictor-only phase, then validation.
    fn run_predictor_epoch(&mut self, mut on_step: impl FnMut(usize, usize, &BatchLosses)) -> Result<EpochLog> {
        let latents = self.cached_latents()?;
        let cfg = self.model.cfg.clone();
        let (fs, t_len) = (cfg.frameskip, self.data.steps + 1);
        let (all, n) = (self.data.steps - span(&cfg) + 1, self.predictor_windows());
        let mut windows: Vec<(usize, usize)> = Vec::with_capacity(self.train_eps.len() * n);
        for i in 0..self.train_eps.len() {
            let mut t0s: Vec<usize> = (0..all).collect();
            if n < all {
                t0s.shuffle(&mut self.rng);
                t0s.truncate(n);
            }
            windows.extend(t0s.into_iter().map(|t0| (i, t0)));
        }
        windows.shuffle(&mut self.rng);
        let per = self.predictor_steps_per_epoch();
        let total = per * self.options.predictor_epochs;
        let done_before = (self.epoch - self.options.epochs) * per;
        let mut sum = 0f32;
        for (i, w) in windows.chunks_exact(self.options.predictor_batch).enumerate() {
            let idx: Vec<u32> =
                w.iter().flat_map(|&(e, t0)| (0..WINDOW).map(move |k| (e * t_len + t0 + k * fs) as u32)).collect();
            let z = latents.index_select(&Tensor::from_vec(idx, w.len() * WINDOW, &Device::Cpu)?, 0)?.reshape((
                w.len(),
                WINDOW,
                cfg.latent_dim,
            ))?;
            let mut raw = Vec::with_capacity(w.len() * (WINDOW - 1) * cfg.chunk_dim());
            for &(e, t0) in w {
                for t in t0..t0 + (WINDOW - 1) * fs {
                    raw.extend(self.data.action(self.train_eps[e], t));
                }
            }
            let chunks = Tensor::from_vec(
                self.model.normalize_actions(&raw),
                (w.len(), WINDOW - 1, cfg.chunk_dim()),
                &Device::Cpu,
            )?;
            let (pred, rollout) = self.prediction_losses(&z, &chunks, self.options.rollout > 0.0)?;
            let mut total_loss = pred.clone();
            let mut roll_v = 0f32;
            if let Some((roll, _)) = rollout {
                roll_v = roll.to_scalar()?;
                total_loss = (total_loss + (roll * f64::from(self.options.rollout))?)?;
            }
            let grads = total_loss.backward()?;
            let factor = LrSchedule::Cosine.factor(done_before + i, total);
            for ((g, _), opt) in self.maps.iter().zip(&mut self.opts) {
                if g == "action_encoder" || g == "predictor" {
                    opt.params.lr = self.options.lr.of(g) * factor;
                    opt.step(&grads)?;
                }
            }
            self.steps += 1;
            let p: f32 = pred.to_scalar()?;
            sum += p;
            on_step(i + 1, per, &BatchLosses { pred: p, roll: roll_v, ..BatchLosses::default() });
        }
        self.finish_epoch(&BatchLosses { pred: sum / per.max(1) as f32, ..BatchLosses::default() }, true)
    }

    /// Losses on the held-out episodes' fixed windows (batches of 64, averaged by size).
    pub fn validate(&self) -> Result<BatchLosses> {
        let mut acc = BatchLosses::default();
        let mut n = 0f32;
        for w in self.val_windows.chunks(64) {
            let (frames, chunks) = self.batch(w)?;
            let (_, l) = self.losses(&frames, &chunks, false)?;
            let k = w.len() as f32;
            acc.pred += l.pred * k;
            acc.curv += l.curv * k;
            acc.var += l.var * k;
            acc.dec += l.dec * k;
            acc.cos += l.cos * k;
            acc.std += l.std * k;
            acc.stay += l.stay * k;
            acc.roll += l.roll * k;
            acc.roll_stay += l.roll_stay * k;
            acc.idm += l.idm * k;
            n += k;
        }
        Ok(BatchLosses {
            pred: acc.pred / n,
            curv: acc.curv / n,
            var: acc.var / n,
            dec: acc.dec / n,
            cos: acc.cos / n,
            std: acc.std / n,
            stay: acc.stay / n,
            roll: acc.roll / n,
            roll_stay: acc.roll_stay / n,
            idm: acc.idm / n,
        })
    }

    fn named_vars(&self) -> Result<HashMap<String, Tensor>> {
        let mut out = HashMap::new();
        for (_, m) in &self.maps {
            for (k, v) in m.data().lock().map_err(|_| Error::Candle("lock".into()))?.iter() {
                out.insert(k.clone(), v.as_tensor().clone());
            }
        }
        Ok(out)
    }

    /// The trained model as a shipped weights file (f16 or f32), with the run's summary in the
    /// metadata (`training`) so the manifest can be rebuilt from the files alone.
    /// The inverse-dynamics head is training-only and stays out of the file.
    pub fn export(&self, dtype: DType, summary: &serde_json::Value) -> Result<Vec<u8>> {
        let mut vars = self.named_vars()?;
        vars.retain(|k, _| !k.starts_with(&format!("{IDM_GROUP}.")));
        weights::to_safetensors(&vars, &self.model.cfg, dtype, &[("training", summary.to_string())])
    }

    /// Everything needed to continue bit for bit: weights (f32), optimiser moments, the
    /// sampling RNG's position, counters and logs.
    pub fn checkpoint(&self) -> Result<Vec<u8>> {
        let mut tensors = self.named_vars()?;
        for ((g, _), opt) in self.maps.iter().zip(&self.opts) {
            tensors.extend(opt.state(&format!("adam.{g}")));
        }
        let meta = serde_json::json!({
            "config": self.model.cfg,
            "options": self.options,
            "epoch": self.epoch,
            "steps": self.steps,
            "opt_t": self.opts.iter().map(|o| o.t).collect::<Vec<_>>(),
            "rng_seed": self.rng.get_seed().to_vec(),
            "rng_stream": self.rng.get_stream(),
            "rng_word_pos": self.rng.get_word_pos().to_string(),
            "seconds": self.seconds(),
            "logs": self.logs,
        });
        let st: Vec<(String, Tensor)> = tensors.into_iter().collect();
        let m = HashMap::from([
            ("format".to_string(), CHECKPOINT_FORMAT.to_string()),
            ("state".to_string(), meta.to_string()),
        ]);
        safetensors::serialize(st.iter().map(|(n, t)| (n.as_str(), t)), Some(m))
            .map_err(|e| Error::InvalidFile(e.to_string()))
    }

    /// Continues a run from [`checkpoint`](Self::checkpoint) bytes on the same dataset.
    pub fn resume(bytes: &[u8], data: &'a Dataset) -> Result<Self> {
        let bad = |m: String| Error::InvalidFile(format!("checkpoint: {m}"));
        let (_, meta) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| bad(e.to_string()))?;
        let meta = meta.metadata().clone().ok_or_else(|| bad("no metadata".into()))?;
        if meta.get("format").map(String::as_str) != Some(CHECKPOINT_FORMAT) {
            return Err(bad(format!("format is not {CHECKPOINT_FORMAT}")));
        }
        let state: serde_json::Value = serde_json::from_str(meta.get("state").ok_or_else(|| bad("no state".into()))?)
            .map_err(|e| bad(e.to_string()))?;
        let field = |k: &str| state.get(k).cloned().ok_or_else(|| bad(format!("state has no {k}")));
        let from = |k: &str| -> Result<serde_json::Value> { field(k) };
        let cfg: Config = serde_json::from_value(from("config")?).map_err(|e| bad(e.to_string()))?;
        let options: TrainOptions = serde_json::from_value(from("options")?).map_err(|e| bad(e.to_string()))?;
        let mut t = Trainer::new(cfg.clone(), data, options)?;
        if t.model.cfg != cfg {
            return Err(bad(
                "the dataset's action statistics differ from the checkpoint's: not the same dataset".into()
            ));
        }
        let tensors: HashMap<String, Tensor> = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)?;
        if !tensors.keys().any(|k| k.starts_with(&format!("{IDM_GROUP}."))) {
            // A predictor-only phase's checkpoint (its run began from a weights file).
            t.drop_idm();
        }
        t.set_vars(&tensors, bad)?;
        let opt_t: Vec<usize> = serde_json::from_value(from("opt_t")?).map_err(|e| bad(e.to_string()))?;
        for (i, (g, _)) in t.maps.iter().enumerate() {
            t.opts[i].load_state(
                &tensors,
                &format!("adam.{g}"),
                *opt_t.get(i).ok_or_else(|| bad("opt_t too short".into()))?,
            )?;
        }
        let seed: Vec<u8> = serde_json::from_value(from("rng_seed")?).map_err(|e| bad(e.to_string()))?;
        let seed: [u8; 32] = seed.try_into().map_err(|_| bad("rng seed is not 32 bytes".into()))?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(from("rng_stream")?.as_u64().ok_or_else(|| bad("rng_stream".into()))?);
        let pos: u128 =
            from("rng_word_pos")?.as_str().and_then(|s| s.parse().ok()).ok_or_else(|| bad("rng_word_pos".into()))?;
        rng.set_word_pos(pos);
        t.rng = rng;
        t.epoch = from("epoch")?.as_u64().ok_or_else(|| bad("epoch".into()))? as usize;
        t.steps = from("steps")?.as_u64().ok_or_else(|| bad("steps".into()))? as usize;
        t.elapsed_before = from("seconds")?.as_f64().unwrap_or(0.0);
        t.logs = serde_json::from_value(from("logs")?).map_err(|e| bad(e.to_string()))?;
        Ok(t)
    }

    /// Continues from a finished model file (its joint phase done) into a predictor-only phase
    /// of `predictor_epochs` epochs: the run's options are the file's own (`training.options`)
    /// with the predictor phase's settings replaced. Unlike a run that trains both phases, the
    /// optimiser starts with zero moments and the weights as stored (f16).
    pub fn from_weights(
        bytes: &[u8],
        data: &'a Dataset,
        predictor_epochs: usize,
        predictor_batch: usize,
        predictor_windows: usize,
        rollout: f32,
    ) -> Result<Self> {
        let bad = |m: String| Error::InvalidFile(format!("weights: {m}"));
        let model = weights::load(bytes, Some(data.env))?;
        let summary: serde_json::Value = weights::metadata_entry(bytes, "training")?
            .and_then(|t| serde_json::from_str(&t).ok())
            .ok_or_else(|| bad("no training summary (`training` metadata)".into()))?;
        let mut options: TrainOptions = serde_json::from_value(
            summary.get("options").cloned().ok_or_else(|| bad("the training summary has no options".into()))?,
        )
        .map_err(|e| bad(e.to_string()))?;
        if options.predictor_epochs > 0 {
            return Err(bad("this model already had a predictor-only phase".into()));
        }
        options.predictor_epochs = predictor_epochs;
        options.predictor_batch = predictor_batch;
        options.predictor_windows = predictor_windows;
        options.rollout = rollout;
        options.rollout_warmup = 0.0;
        let mut t = Trainer::new(model.cfg.clone(), data, options)?;
        if t.model.cfg != model.cfg {
            return Err(bad("the dataset's action statistics differ from the model's: not its training data".into()));
        }
        t.drop_idm();
        t.set_vars(&candle_core::safetensors::load_buffer(bytes, &Device::Cpu)?, bad)?;
        t.epoch = t.options.epochs;
        t.steps = t.total_steps();
        t.elapsed_before = summary.get("train_seconds").and_then(serde_json::Value::as_f64).unwrap_or(0.0);
        Ok(t)
    }

    /// Drops the inverse-dynamics head and its optimiser: the predictor-only phase has no use for
    /// it (the encoder is frozen), and the weight files it starts from do not hold it.
    fn drop_idm(&mut self) {
        self.idm = None;
        self.maps.retain(|(g, _)| g != IDM_GROUP);
        self.opts.truncate(self.maps.len()); // its group is the last one
    }

    /// Sets every variable from the tensor of its name (as f32); `bad` words a missing one.
    fn set_vars(&self, tensors: &HashMap<String, Tensor>, bad: impl Fn(String) -> Error) -> Result<()> {
        for (_, m) in &self.maps {
            for (k, v) in m.data().lock().map_err(|_| Error::Candle("lock".into()))?.iter() {
                v.set(&tensors.get(k).ok_or_else(|| bad(format!("no tensor {k}")))?.to_dtype(DType::F32)?)?;
            }
        }
        Ok(())
    }

    /// Every trainable tensor by name (as in checkpoints: weight files leave out the
    /// inverse-dynamics head).
    pub fn vars(&self) -> Result<HashMap<String, Tensor>> {
        self.named_vars()
    }

    /// The observation of `B·4` frames (frames `[B·4, 3, S, S]`, and proprio inputs for a model
    /// with a proprio encoder) and normalised chunks `[B, 3, chunk]` of some windows (episode,
    /// first env step).
    pub fn batch_for(&self, windows: &[(usize, usize)]) -> Result<(Observation, Tensor)> {
        self.batch(windows)
    }

    /// The total training loss on a batch (what `run_epoch` differentiates).
    pub fn loss_on(&self, frames: &Observation, chunks: &Tensor) -> Result<Tensor> {
        Ok(self.losses(frames, chunks, true)?.0)
    }
}

/// The `format` metadata value of checkpoints.
pub const CHECKPOINT_FORMAT: &str = "straightedge-checkpoint-v1";
