//! The predictor-only phase after the joint one (`TrainOptions::predictor_epochs`): the encoder
//! frozen, every training frame encoded once, the action encoder and predictor trained on its
//! windows under their own cosine decay.

use candle_core::{Device, Tensor};
use rand::seq::SliceRandom;

use super::losses::BatchLosses;
use super::options::LrSchedule;
use super::trainer::{span, EpochLog, Trainer};
use super::WINDOW;
use crate::Result;

impl Trainer<'_> {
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
                Ok(self.model.encode_rgb(&self.data.frames(e), &self.model.proprio_of(&states), t)?.detach())
            })
            .collect::<Result<Vec<_>>>()?;
        let z = Tensor::cat(&parts, 0)?;
        self.latents = Some(z.clone());
        Ok(z)
    }

    /// One epoch of the predictor-only phase, then validation.
    pub(super) fn run_predictor_epoch(
        &mut self,
        mut on_step: impl FnMut(usize, usize, &BatchLosses),
    ) -> Result<EpochLog> {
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
            let (pred, rollout) = self.prediction_losses(&z, &chunks, self.options.rollout > 0.0, true)?;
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
}
