//! AdamW whose moments can be saved and restored. candle-nn's `AdamW` keeps its moments private,
//! so a resumed run could not continue bit for bit; this one has the same update rule
//! (decoupled weight decay, bias-corrected moments) and exposes its state.

use std::collections::HashMap;

use candle_core::backprop::GradStore;
use candle_core::{Tensor, Var};
use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Hyperparameters of one parameter group.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamWParams {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator epsilon.
    pub eps: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
}

impl AdamWParams {
    /// PyTorch's defaults with the given learning rate (weight decay 0.01).
    pub fn with_lr(lr: f64) -> Self {
        AdamWParams { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.01 }
    }
}

/// AdamW over a named set of variables.
pub struct AdamW {
    /// Hyperparameters.
    pub params: AdamWParams,
    vars: Vec<(String, Var)>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
    /// Steps taken.
    pub t: usize,
}

impl AdamW {
    /// An optimiser over `vars` with zero moments.
    pub fn new(mut vars: Vec<(String, Var)>, params: AdamWParams) -> Result<Self> {
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let m = vars.iter().map(|(_, v)| v.zeros_like()).collect::<candle_core::Result<Vec<_>>>()?;
        let v = vars.iter().map(|(_, v)| v.zeros_like()).collect::<candle_core::Result<Vec<_>>>()?;
        Ok(AdamW { params, vars, m, v, t: 0 })
    }

    /// One update from the gradients in `grads` (variables without a gradient are left alone).
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.t += 1;
        let p = self.params;
        let c1 = 1.0 - p.beta1.powi(self.t as i32);
        let c2 = 1.0 - p.beta2.powi(self.t as i32);
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let m = ((&self.m[i] * p.beta1)? + (g * (1.0 - p.beta1))?)?;
            let v = ((&self.v[i] * p.beta2)? + (g.sqr()? * (1.0 - p.beta2))?)?;
            let update = ((&m / c1)? / ((&v / c2)?.sqrt()? + p.eps)?)?;
            let next = ((var.as_tensor() * (1.0 - p.lr * p.weight_decay))? - (update * p.lr)?)?;
            var.set(&next)?;
            // Detached, or each moment would keep the whole step's autograd graph alive
            // (gradients carry their history), and memory would grow every step.
            self.m[i] = m.detach();
            self.v[i] = v.detach();
        }
        Ok(())
    }

    /// The moments as named tensors (`{prefix}.m.{var}`, `{prefix}.v.{var}`).
    pub fn state(&self, prefix: &str) -> HashMap<String, Tensor> {
        let mut out = HashMap::new();
        for (i, (name, _)) in self.vars.iter().enumerate() {
            out.insert(format!("{prefix}.m.{name}"), self.m[i].clone());
            out.insert(format!("{prefix}.v.{name}"), self.v[i].clone());
        }
        out
    }

    /// Restores moments saved by [`state`](Self::state) and the step count.
    pub fn load_state(&mut self, tensors: &HashMap<String, Tensor>, prefix: &str, t: usize) -> Result<()> {
        for (i, (name, var)) in self.vars.iter().enumerate() {
            for (slot, kind) in [(&mut self.m[i], "m"), (&mut self.v[i], "v")] {
                let key = format!("{prefix}.{kind}.{name}");
                let saved = tensors.get(&key).ok_or_else(|| Error::InvalidFile(format!("checkpoint has no {key}")))?;
                if saved.dims() != var.dims() {
                    return Err(Error::InvalidFile(format!(
                        "checkpoint {key} has shape {:?}, expected {:?}",
                        saved.dims(),
                        var.dims()
                    )));
                }
                *slot = saved.clone();
            }
        }
        self.t = t;
        Ok(())
    }
}
