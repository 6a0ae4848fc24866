//! What a training run does: [`TrainOptions`] with its defaults, and the named regimes
//! ([`Recipe`]) that set every option but λ, the run's length and its seed.
//!
//! Behind the `cli` feature `train` flattens [`TrainOptions`] (`clap::Args`), so its flags and
//! their defaults are this file's. A flag marked `conflicts_with = "recipe"` is one a recipe
//! sets: `train --recipe R` refuses it rather than let one of the two silently win.

use serde::de::{value, DeserializeOwned, IntoDeserializer};
use serde::{Deserialize, Serialize};

use crate::env::EnvKind;
use crate::model::PROPRIO_GROUP;
use crate::{Error, Result};

/// The parameter group of the inverse-dynamics head: trained at the predictor's rate, checkpointed,
/// never in the shipped weights file.
pub(super) const IDM_GROUP: &str = "idm";

/// Learning rates per parameter group.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct LearningRates {
    /// Encoder learning rate.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "lr-encoder",
            value_name = "LR_ENCODER",
            default_value_t = TrainOptions::default().lr.encoder,
            conflicts_with = "recipe",
        )
    )]
    pub encoder: f64,
    /// Action-encoder (and proprio-encoder) learning rate; the CLI's `--lr-predictor` sets it
    /// with the predictor's.
    #[cfg_attr(feature = "cli", arg(skip = TrainOptions::default().lr.action_encoder))]
    pub action_encoder: f64,
    /// Predictor and action-encoder learning rate.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "lr-predictor",
            value_name = "LR_PREDICTOR",
            default_value_t = TrainOptions::default().lr.predictor,
            conflicts_with = "recipe",
        )
    )]
    pub predictor: f64,
    /// Decoder learning rate.
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "lr-decoder",
            value_name = "LR_DECODER",
            default_value_t = TrainOptions::default().lr.decoder,
            conflicts_with = "recipe",
        )
    )]
    pub decoder: f64,
}

impl LearningRates {
    /// The rate of a parameter group (the proprio encoder's is the action encoder's, the
    /// inverse-dynamics head's the predictor's).
    pub(super) fn of(&self, group: &str) -> f64 {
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
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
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

/// The variant of a unit-only enum spelled `name` as its serde name (one spelling for the
/// metadata, the CLI and `FromStr`).
fn by_name<T: DeserializeOwned>(name: &str) -> Option<T> {
    T::deserialize(IntoDeserializer::<value::Error>::into_deserializer(name)).ok()
}

impl std::str::FromStr for VarKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        by_name(s).ok_or_else(|| {
            Error::InvalidArgument(format!("variance hinge must be per-dim, total or temporal, got '{s}'"))
        })
    }
}

/// What a training run does (stored in checkpoints, so a resume continues the same run). The
/// defaults are `train`'s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct TrainOptions {
    /// Curvature weight λ (0 = unstraightened).
    #[cfg_attr(feature = "cli", arg(long))]
    pub lambda: f32,
    /// Weight of the variance (anti-collapse) hinge.
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().var_weight, conflicts_with = "recipe")
    )]
    pub var_weight: f32,
    /// The per-dimension std below which the hinge acts. With a LayerNorm'd latent a target
    /// of 1 demands an isotropic spread over every dimension, which fights straightening;
    /// a lower one only forbids collapse.
    #[serde(default = "one")]
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().var_target, conflicts_with = "recipe")
    )]
    pub var_target: f32,
    /// What the variance hinge measures: per-dim (each dimension's std), total (their root mean
    /// square) or temporal (the same, of deviations from each window's mean).
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(
            long,
            value_enum,
            hide_possible_values = true,
            default_value_t = TrainOptions::default().var_kind,
            conflicts_with = "recipe",
        )
    )]
    pub var_kind: VarKind,
    /// Epochs to train in total (an epoch draws `windows` random windows from every training
    /// episode).
    #[cfg_attr(feature = "cli", arg(long, default_value_t = TrainOptions::default().epochs))]
    pub epochs: usize,
    /// Samples per batch.
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().batch, conflicts_with = "recipe")
    )]
    pub batch: usize,
    /// Random windows drawn per training episode per epoch.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = TrainOptions::default().windows))]
    pub windows: usize,
    /// Seed of initialisation and sampling.
    #[cfg_attr(feature = "cli", arg(long, default_value_t = TrainOptions::default().seed))]
    pub seed: u64,
    /// Learning rates (the peak rates under a schedule).
    #[cfg_attr(feature = "cli", command(flatten))]
    pub lr: LearningRates,
    /// How the learning rates change over the run (constant in runs made before it existed):
    /// constant, or cosine (5 % linear warm-up, then a cosine decay to zero over the run; the
    /// run's length is then fixed).
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "lr-schedule",
            value_name = "LR_SCHEDULE",
            value_enum,
            hide_possible_values = true,
            default_value_t = TrainOptions::default().schedule,
            conflicts_with = "recipe",
        )
    )]
    pub schedule: LrSchedule,
    /// Curvature warm-up, a fraction F of the run's steps: λ is 0 for the first F/2 and ramps
    /// linearly to its full value at F (0: full λ from the first step; otherwise the run's length
    /// is fixed). The cosine is scale-free, so while a fresh encoder's latents barely move its
    /// gradient is as large as ever and dominates the prediction loss's; the warm-up lets the
    /// latent spread first.
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().curv_warmup, conflicts_with = "recipe")
    )]
    pub curv_warmup: f32,
    /// Weight of the autoregressive rollout loss L_roll (0 in the paper and in runs made before
    /// it existed: teacher forcing only): from each window's first latent the predictor rolls
    /// out 3 steps on its own predictions, as a planner does, against the stop-gradient targets.
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "rollout-weight",
            value_name = "ROLLOUT_WEIGHT",
            default_value_t = TrainOptions::default().rollout,
            conflicts_with = "recipe",
        )
    )]
    pub rollout: f32,
    /// Warm-up of the rollout loss, a fraction of the run shaped like the curvature warm-up.
    /// From the first step, the rollout loss held a fresh encoder's barely-moving latent
    /// collapsed (Medium: std 0.01 after 6 epochs, where the teacher-forced run had spread to
    /// 1.00 by epoch 3).
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().rollout_warmup, conflicts_with = "recipe")
    )]
    pub rollout_warmup: f32,
    /// Epochs of a second, predictor-only phase after the joint ones (0 = none, as in the
    /// paper): the encoder is frozen, the latent of every training frame is encoded once, and
    /// only the action encoder and the predictor train — on every window of every training
    /// episode, with teacher forcing plus the rollout loss at its weight, in batches of the
    /// phase's own, under their own cosine decay from the groups' peak rates. The joint phase
    /// shapes (and straightens) the latent; this one only fits the predictor to it, for both
    /// twins alike.
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().predictor_epochs, conflicts_with = "recipe")
    )]
    pub predictor_epochs: usize,
    /// Windows per batch in the predictor-only phase.
    #[serde(default = "default_predictor_batch")]
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().predictor_batch, conflicts_with = "recipe")
    )]
    pub predictor_batch: usize,
    /// Random windows per training episode in each predictor-only epoch (0 = every window).
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().predictor_windows, conflicts_with = "recipe")
    )]
    pub predictor_windows: usize,
    /// Weight of the inverse-dynamics loss L_idm (0 in the paper and in runs made before it
    /// existed): a training-only head predicts each action chunk from the latents before and
    /// after it, so the encoder must encode what the actions move. The same for a straightened
    /// model and its twin.
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(
            long = "idm-weight",
            value_name = "IDM_WEIGHT",
            default_value_t = TrainOptions::default().idm,
            conflicts_with = "recipe",
        )
    )]
    pub idm: f32,
    /// Dropout rate of the predictor in training (DINO-WM's predictor: 0.1; 0 in runs made
    /// before it existed): on its attention weights, attention output, MLP hidden layer and MLP
    /// output, in both phases.
    #[serde(default)]
    #[cfg_attr(
        feature = "cli",
        arg(long, default_value_t = TrainOptions::default().dropout, conflicts_with = "recipe")
    )]
    pub dropout: f32,
    /// Keep the encoder's convolutional trunk at its random initialisation: only its head (the
    /// projector: Linear → ReLU → Linear → LayerNorm) trains, at the encoder's rate. With
    /// `--batch-norm` the trunk's BatchNorm statistics still follow the data (the cheapest form
    /// of a slow encoder: docs/findings/two-timescales.md).
    #[serde(default)]
    #[cfg_attr(feature = "cli", arg(long, conflicts_with = "recipe"))]
    pub freeze_trunk: bool,
}

fn default_predictor_batch() -> usize {
    256
}

/// The learning-rate schedule of a run, as a factor on every group's rate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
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
        by_name(s).ok_or_else(|| {
            Error::InvalidArgument(format!("learning-rate schedule must be constant or cosine, got '{s}'"))
        })
    }
}

fn one() -> f32 {
    1.0
}

impl Default for TrainOptions {
    /// `train`'s defaults: λ = 1 (the paper's 0.1 barely straightened in our ~1,000-step budget
    /// on Wall's validation split), 20 epochs of 4 windows per episode, batch 32; the paper's
    /// encoder lr (1e-5) is far too slow for so few steps, so the encoder trains at 3e-4 beside
    /// the predictor's 5e-4 (the same for both twins); the variance hinge at weight 1, target 1.
    fn default() -> Self {
        TrainOptions {
            lambda: 1.0,
            var_weight: 1.0,
            var_target: 1.0,
            var_kind: VarKind::PerDim,
            epochs: 20,
            batch: 32,
            windows: 4,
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
            dropout: 0.0,
            freeze_trunk: false,
        }
    }
}

/// A named training regime (`train --recipe`): it sets every option of [`TrainOptions`] but λ,
/// `epochs`, `windows` and `seed`, which the run gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Recipe {
    /// The paper's regime (`TrainOptions::paper`).
    Paper,
    /// The paper's regime with a trainable encoder and the variance hinge, the shipped models'
    /// (`TrainOptions::paper_hinge`).
    PaperHinge,
    /// Each env's joint phase before the paper's regime, as `scripts/train-all.sh` trains it
    /// (`TrainOptions::earlier`).
    Earlier,
}

impl Recipe {
    /// The options of this recipe for a run on `env` with the λ, length and seed of `run`.
    pub fn options(self, env: EnvKind, run: &TrainOptions) -> TrainOptions {
        let (lambda, epochs, windows, seed) = (run.lambda, run.epochs, run.windows, run.seed);
        match self {
            Recipe::Paper => TrainOptions::paper(lambda, epochs, windows, seed),
            Recipe::PaperHinge => TrainOptions::paper_hinge(lambda, epochs, windows, seed),
            Recipe::Earlier => TrainOptions::earlier(env, lambda, epochs, windows, seed),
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

    /// Each env's joint phase before the paper's regime (the shipped PushT models'; the others'
    /// until they were retrained; docs/findings/previous-recipe.md): the defaults (encoder 3e-4,
    /// the variance hinge at target 1) with, per env,
    ///
    /// - Wall: the inverse-dynamics loss at weight 10 (without it the latent barely registers
    ///   the agent; findings/inverse-dynamics-wall.md);
    /// - Medium: the cosine rate schedule and a curvature warm-up of 0.5 (without them
    ///   straightening reshaped the fresh encoder's barely-moving latent into one that jumps
    ///   between frames; findings/curvature-warmup-and-cosine-lr.md), and a variance target of
    ///   0.5 (target 1 spreads a LayerNorm'd latent over the whole sphere, where latent distance
    ///   saturates; findings/variance-hinge-target.md);
    /// - Teleport: the variance target of 0.5;
    /// - UMaze and PushT: nothing more.
    ///
    /// The warm-up is the straightened model's only (λ > 0): on its twin it would scale a zero
    /// weight. The predictor-only phase that followed for Wall, Medium, Teleport and PushT is a
    /// run of its own (`train --from-weights`), so it is not part of this recipe.
    pub fn earlier(env: EnvKind, lambda: f32, epochs: usize, windows: usize, seed: u64) -> Self {
        let o = TrainOptions { lambda, epochs, windows, seed, ..TrainOptions::default() };
        match env {
            EnvKind::Wall => TrainOptions { idm: 10.0, ..o },
            EnvKind::Medium => TrainOptions {
                schedule: LrSchedule::Cosine,
                curv_warmup: if lambda > 0.0 { 0.5 } else { 0.0 },
                var_target: 0.5,
                ..o
            },
            EnvKind::Teleport => TrainOptions { var_target: 0.5, ..o },
            EnvKind::Umaze | EnvKind::Pusht => o,
        }
    }
}
