//! ReLU as one custom op for the convolutional layers.
//!
//! candle's `relu` is `f32::max` per element, which wasm compiles to a call to libm's `fmaxf`,
//! and it walks a strided layout element by element (what that cost: docs/performance.md, *What
//! makes encoding fast*). The convolutions hand over `[B, C, H, W]` views of a `[C, B, H, W]`
//! product, whose `H × W` planes are contiguous, so this op reads plane by plane, writes a
//! contiguous output with a branch-free select (which vectorises) and saves the next
//! convolution its copy. Its gradient is candle's: `grad · (x ≥ 0)`.

use candle_core::{CpuStorage, CustomOp1, DType, Layout, Result, Shape, Tensor};

struct Relu;

impl CustomOp1 for Relu {
    fn name(&self) -> &'static str {
        "relu-planes"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let CpuStorage::F32(v) = s else { candle_core::bail!("relu: the input must be f32") };
        let plane = plane_len(l)
            .ok_or_else(|| candle_core::Error::Msg("relu: the input's planes must be contiguous".into()))?;
        let dims = l.dims();
        let (outer, stride) = (&dims[..dims.len().saturating_sub(2)], &l.stride()[..dims.len().saturating_sub(2)]);
        let mut out = Vec::with_capacity(l.shape().elem_count());
        let planes: usize = outer.iter().product();
        for p in 0..planes {
            // The plane's offset: its multi-index over the outer dims, times their strides.
            let (mut rest, mut at) = (p, l.start_offset());
            for (&d, &st) in outer.iter().zip(stride).rev() {
                at += (rest % d) * st;
                rest /= d;
            }
            out.extend(v[at..at + plane].iter().map(|&x| if x > 0.0 { x } else { 0.0 }));
        }
        Ok((CpuStorage::F32(out), l.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(grad_res.mul(&arg.ge(0f32)?.to_dtype(arg.dtype())?)?))
    }
}

/// The length of the contiguous trailing `H × W` plane (the whole tensor below 2-D), if the last
/// two dims are laid out row-major.
fn plane_len(l: &Layout) -> Option<usize> {
    let (dims, stride) = (l.dims(), l.stride());
    match dims.len() {
        0 => Some(1),
        1 => (stride[0] == 1 || dims[0] <= 1).then_some(dims[0]),
        n => ((stride[n - 1] == 1 || dims[n - 1] <= 1) && (stride[n - 2] == dims[n - 1] || dims[n - 2] <= 1))
            .then_some(dims[n - 2] * dims[n - 1]),
    }
}

/// `max(x, 0)`, contiguous out. f32 tensors whose last two dims are row-major take the op; any
/// other tensor takes candle's `relu`.
pub fn relu(x: &Tensor) -> Result<Tensor> {
    if x.dtype() == DType::F32 && plane_len(x.layout()).is_some() {
        x.apply_op1(Relu)
    } else {
        x.relu()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    /// Values and gradients equal candle's `relu`, on contiguous, transposed (contiguous planes)
    /// and fully strided inputs, with exact zeros in the input.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn matches_candle_relu_in_value_and_gradient() -> Result<()> {
        let dev = Device::Cpu;
        let base = Tensor::randn(0f32, 1.0, (3, 2, 4, 5), &dev)?;
        let mask = base.abs()?.ge(0.2f32)?.to_dtype(DType::F32)?;
        let x = Var::from_tensor(&(base * mask)?)?; // some exact zeros
        let views = [
            x.as_tensor().clone(),
            x.as_tensor().transpose(0, 1)?,
            x.as_tensor().transpose(2, 3)?,
            x.as_tensor().narrow(3, 1, 3)?,
        ];
        for (i, view) in views.iter().enumerate() {
            let w = Tensor::randn(0f32, 1.0, view.dims(), &dev)?;
            let ours = relu(view)?;
            let theirs = view.relu()?;
            assert!(ours.is_contiguous() || i >= 2, "view {i}: the op writes a contiguous output");
            let diff = (&ours - &theirs)?.abs()?.max_all()?.to_scalar::<f32>()?;
            assert_eq!(diff, 0.0, "view {i}: values");
            let g1 = (ours * &w)?.sum_all()?.backward()?.get(x.as_tensor()).cloned().expect("gradient");
            let g2 = (theirs * &w)?.sum_all()?.backward()?.get(x.as_tensor()).cloned().expect("gradient");
            assert_eq!((g1 - g2)?.abs()?.max_all()?.to_scalar::<f32>()?, 0.0, "view {i}: gradients");
        }
        Ok(())
    }
}
