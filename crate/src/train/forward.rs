//! The trainer's forward pass: a batch's loss terms ([`LossTerms`]), their weighted total, the
//! predictor's dropout, and validation on the held-out windows.

use candle_core::{Device, Tensor};

use super::losses::{BatchLosses, LossTerms};
use super::options::VarKind;
use super::trainer::Trainer;
use super::{DECODED, WINDOW};
use crate::env::rng as erng;
use crate::model::{Dropout, Observation, DECODED_SIZE};
use crate::Result;

impl Trainer<'_> {
    /// The four loss terms on one batch, as tensors (so each can be differentiated alone).
    pub fn loss_terms(&self, frames: &Observation, chunks: &Tensor) -> Result<LossTerms> {
        self.loss_terms_with(frames, chunks, true, true)
    }

    /// The predictor's dropout for the current optimiser step (none at rate 0 or outside
    /// training): its masks are drawn from a generator seeded by the run's seed and the step, so
    /// a resumed run draws the same ones without storing a generator's position.
    fn dropout(&self, train: bool) -> Option<Dropout> {
        (train && self.options.dropout > 0.0).then(|| Dropout {
            p: self.options.dropout,
            rng: erng::rng(erng::derive_seed(self.options.seed ^ 0xd40f, self.steps as u64)),
        })
    }

    /// Teacher-forced L_pred of windows of latents `z` `[B, 4, D]` against their own
    /// stop-gradient next latents and, with `with_roll`, L_roll and its stay-put baseline (the
    /// rollout sees only z_0, so its gradient reaches the encoder through z_0 alone). With
    /// `train`, the teacher-forced prediction has the predictor's dropout.
    pub(super) fn prediction_losses(
        &self,
        z: &Tensor,
        chunks: &Tensor,
        with_roll: bool,
        train: bool,
    ) -> Result<(Tensor, Option<(Tensor, Tensor)>)> {
        let next = z.narrow(1, 1, WINDOW - 1)?.detach();
        let mut drop = self.dropout(train);
        let predicted = self.model.predict_with(&z.narrow(1, 0, WINDOW - 1)?, chunks, drop.as_mut())?;
        let pred = (predicted - &next)?.sqr()?.mean_all()?;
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
    /// With `train`, a BatchNorm'd encoder normalises by the batch's statistics (left in
    /// `pending_stats` for the step to fold into the running ones) and the predictor drops out.
    fn loss_terms_with(&self, obs: &Observation, chunks: &Tensor, with_roll: bool, train: bool) -> Result<LossTerms> {
        let cfg = &self.model.cfg;
        let b = chunks.dim(0)?;
        // A frozen trunk (`--freeze-trunk`) gets no gradient: only the encoder's head trains.
        let frozen = self.options.freeze_trunk;
        let z = if train && cfg.batch_norm {
            let mut stats = Vec::new();
            let z = self.model.encode_with(obs, Some(&mut stats), frozen)?;
            *self.pending_stats.borrow_mut() = stats;
            z
        } else {
            self.model.encode_with(obs, None, frozen)?
        };
        let z = z.reshape((b, WINDOW, cfg.latent_dim))?;
        let (pred_loss, rollout) = self.prediction_losses(&z, chunks, with_roll, train)?;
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
        // Its frames are DECODED_SIZE px: a larger input is average-pooled to that side.
        let seen = obs.frames.index_select(&idx, 0)?.detach();
        let pool = self.model.cfg.image_size / DECODED_SIZE;
        let seen = if pool > 1 { seen.avg_pool2d(pool)? } else { seen };
        let dec = (recon - seen)?.sqr()?.mean_all()?;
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
    pub(super) fn losses(&self, frames: &Observation, chunks: &Tensor, train: bool) -> Result<(Tensor, BatchLosses)> {
        let rollout = self.rollout_at(self.steps);
        let t = self.loss_terms_with(frames, chunks, !train || rollout > 0.0, train)?;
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

    /// The total training loss on a batch (what `run_epoch` differentiates).
    pub fn loss_on(&self, frames: &Observation, chunks: &Tensor) -> Result<Tensor> {
        Ok(self.losses(frames, chunks, true)?.0)
    }
}
