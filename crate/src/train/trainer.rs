//! A training run in memory: set-up (initialisation, action and proprio statistics, the
//! validation windows), batches, and the joint phase's epochs.

use std::cell::RefCell;
use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use web_time::Instant;

use super::adamw::{AdamW, AdamWParams};
use super::losses::{BatchLosses, IdmHead};
use super::options::TrainOptions;
use super::options::IDM_GROUP;
use super::WINDOW;
use crate::env::dataset::Dataset;
use crate::env::rng::{self as erng};
use crate::env::{make, Environment};
use crate::model::{BatchStats, Config, Observation, WorldModel, GROUPS, PROPRIO_GROUP};
use crate::{Error, Result};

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

/// A training run in memory.
pub struct Trainer<'a> {
    pub(super) data: &'a Dataset,
    /// Run settings.
    pub options: TrainOptions,
    /// The model being trained.
    pub model: WorldModel,
    pub(super) maps: Vec<(String, VarMap)>,
    pub(super) opts: Vec<AdamW>,
    pub(super) rng: ChaCha8Rng,
    /// Epochs completed.
    pub epoch: usize,
    /// Optimiser steps taken.
    pub steps: usize,
    /// Training seconds before this process (from a checkpoint) plus this process's.
    pub(super) elapsed_before: f64,
    started: Instant,
    /// Logs of completed epochs.
    pub logs: Vec<EpochLog>,
    pub(super) train_eps: Vec<usize>,
    pub(super) val_windows: Vec<(usize, usize)>,
    /// The frozen encoder's latents of every training frame, `[train episodes · (steps + 1), D]`
    /// (built at the first predictor-only epoch, rebuilt after a resume).
    pub(super) latents: Option<Tensor>,
    /// The inverse-dynamics head, when `options.idm > 0`.
    pub(super) idm: Option<IdmHead>,
    /// Renders the frames of a dataset that keeps its states only.
    renderer: Box<dyn Environment>,
    /// The BatchNorm statistics of the last training batch, folded into the running ones after
    /// its optimiser step.
    pub(super) pending_stats: RefCell<Vec<BatchStats>>,
}

pub(super) fn span(cfg: &Config) -> usize {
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
            } else if dims.len() == 1 && (parent.starts_with("norm") || parent == "bn") && leaf == "weight"
                || leaf == "running_var"
            {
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
        if !(options.lambda >= 0.0 && options.lambda.is_finite()) {
            return Err(Error::InvalidArgument(format!(
                "the curvature weight λ must be a finite number ≥ 0, got {}",
                options.lambda
            )));
        }
        if !(0.0..1.0).contains(&options.dropout) {
            return Err(Error::InvalidArgument(format!(
                "the predictor's dropout rate must be in [0, 1), got {}",
                options.dropout
            )));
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
            renderer: make(data.env),
            pending_stats: RefCell::new(Vec::new()),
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
    pub(super) fn batch(&self, windows: &[(usize, usize)]) -> Result<(Observation, Tensor)> {
        let cfg = &self.model.cfg;
        let fs = cfg.frameskip;
        let mut rgb = Vec::with_capacity(windows.len() * WINDOW * self.data.frame_len());
        let mut proprio = Vec::with_capacity(windows.len() * WINDOW * cfg.proprio_dim);
        let mut raw = Vec::with_capacity(windows.len() * (WINDOW - 1) * cfg.chunk_dim());
        for &(e, t0) in windows {
            for k in 0..WINDOW {
                self.data.push_frame(self.renderer.as_ref(), e, t0 + k * fs, &mut rgb);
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
            self.update_running_stats()?;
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

    /// Moves every BatchNorm's running statistics toward the last batch's (momentum
    /// [`BN_MOMENTUM`](crate::model::norm::BN_MOMENTUM)).
    fn update_running_stats(&self) -> Result<()> {
        let stats = std::mem::take(&mut *self.pending_stats.borrow_mut());
        if stats.is_empty() {
            return Ok(());
        }
        let map =
            &self.maps.iter().find(|(g, _)| g == "encoder").ok_or_else(|| Error::Candle("no encoder group".into()))?.1;
        let data = map.data().lock().map_err(|_| Error::Candle("var map lock poisoned".into()))?;
        let m = crate::model::norm::BN_MOMENTUM;
        for s in stats {
            for (leaf, batch) in [("running_mean", &s.mean), ("running_var", &s.var)] {
                let name = format!("{}.{leaf}", s.path);
                let var = data.get(&name).ok_or_else(|| Error::Candle(format!("no variable {name}")))?;
                var.set(&((var.as_tensor() * (1.0 - m))? + (batch * m)?)?)?;
            }
        }
        Ok(())
    }

    /// Validates, counts the epoch and logs it with the training means of its batches.
    pub(super) fn finish_epoch(&mut self, train: &BatchLosses, predictor_only: bool) -> Result<EpochLog> {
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

    /// The observation of `B·4` frames (frames `[B·4, 3, S, S]`, and proprio inputs for a model
    /// with a proprio encoder) and normalised chunks `[B, 3, chunk]` of some windows (episode,
    /// first env step).
    pub fn batch_for(&self, windows: &[(usize, usize)]) -> Result<(Observation, Tensor)> {
        self.batch(windows)
    }
}
