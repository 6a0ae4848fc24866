//! The paper's linear latent model z_{t+1} = A z_t + B a_t: a toy where the planning optimum is
//! known, used to check the planners and the conditioning analysis.

use candle_core::{Device, Tensor};

use super::Dynamics;
use crate::{Error, Result};

/// z_{t+1} = A z_t + B a_t with `A` `[D, D]` and `B` `[D, C]` (row-major).
pub struct LinearDynamics {
    a_t: Tensor,
    b_t: Tensor,
    d: usize,
    c: usize,
}

impl LinearDynamics {
    /// From row-major `A` (`d × d`) and `B` (`d × c`).
    pub fn new(a: Vec<f32>, b: Vec<f32>, d: usize, c: usize) -> Result<Self> {
        if a.len() != d * d || b.len() != d * c || d == 0 || c == 0 {
            return Err(Error::InvalidArgument(format!("A must be {d}×{d} and B {d}×{c}")));
        }
        let a_t = Tensor::from_vec(a, (d, d), &Device::Cpu)?.t()?.contiguous()?;
        let b_t = Tensor::from_vec(b, (d, c), &Device::Cpu)?.t()?.contiguous()?;
        Ok(LinearDynamics { a_t, b_t, d, c })
    }
}

impl Dynamics for LinearDynamics {
    fn latent_dim(&self) -> usize {
        self.d
    }
    fn cost_weights(&self) -> Option<Vec<f32>> {
        None
    }
    fn chunk_dim(&self) -> usize {
        self.c
    }
    fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        let (_, h, _) = chunks.dims3()?;
        let mut z = z0.clone();
        let mut zs = vec![z.unsqueeze(1)?];
        for t in 0..h {
            let a = chunks.narrow(1, t, 1)?.squeeze(1)?;
            z = (z.matmul(&self.a_t)? + a.matmul(&self.b_t)?)?;
            zs.push(z.unsqueeze(1)?);
        }
        Ok(Tensor::cat(&zs, 1)?)
    }
}
