//! A 2-D convolution with a training path whose backward is a gather and a matrix product.
//!
//! candle's CPU `conv2d` forward is a tiled im2col + gemm, but its backward runs the input
//! gradient through a direct `conv_transpose2d` kernel (one dot product per output element) and
//! the kernel gradient through a convolution with the batch as channels; on this machine those
//! two were the largest part of a training step (perf). When the weights are being trained, [`Conv::forward`]
//! instead gathers the patches with one `index_select` (whose backward is one `index_add`) and
//! multiplies them by the kernel matrix, so the gradients are two gemms and one scatter-add (one
//! UMaze epoch: 70 s → 50 s alone, on about one core). Inference (weights not
//! tracked) keeps candle's `conv2d`. Weights, names and initialisation are candle_nn's `Conv2d`.

use std::sync::Mutex;

use candle_core::{Device, Module, Result, Tensor};
use candle_nn::{conv2d, Conv2d, Conv2dConfig, VarBuilder};

/// A square-kernel convolution `[B, C_in, H, W]` → `[B, C_out, H', W']` with bias.
pub struct Conv {
    inner: Conv2d,
    k: usize,
    stride: usize,
    padding: usize,
    indices: Mutex<Option<((usize, usize, usize), Tensor)>>,
}

impl Conv {
    /// A `k × k` convolution (weights `weight` `[c_out, c_in, k, k]` and `bias` `[c_out]` under `vb`).
    pub fn new(c_in: usize, c_out: usize, k: usize, stride: usize, padding: usize, vb: VarBuilder) -> Result<Self> {
        let cfg = Conv2dConfig { padding, stride, ..Default::default() };
        Ok(Conv { inner: conv2d(c_in, c_out, k, cfg, vb)?, k, stride, padding, indices: Mutex::new(None) })
    }

    /// The gather indices of the patches of a `[B, C, H, W]` input laid out as one `[C, B·H·W + 1]`
    /// matrix (the last column a zero, read wherever a tap falls into the padding), ordered
    /// `[tap][batch][output pixel]` so the gathered patches reshape to `[C · k · k, B · H' · W']`
    /// in the kernel's `(c_in, kh, kw)` order. Cached for the last input shape.
    fn patch_indices(&self, b: usize, h: usize, w: usize, device: &Device) -> Result<(Tensor, usize, usize)> {
        let (k, s, p) = (self.k, self.stride, self.padding);
        let oh = (h + 2 * p - k) / s + 1;
        let ow = (w + 2 * p - k) / s + 1;
        let mut cache = self.indices.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((shape, idx)) = cache.as_ref() {
            if *shape == (b, h, w) {
                return Ok((idx.clone(), oh, ow));
            }
        }
        let pad = (b * h * w) as u32;
        let mut idx = Vec::with_capacity(k * k * b * oh * ow);
        for kh in 0..k {
            for kw in 0..k {
                for bi in 0..b {
                    for oy in 0..oh {
                        let y = (oy * s + kh) as isize - p as isize;
                        for ox in 0..ow {
                            let x = (ox * s + kw) as isize - p as isize;
                            let inside = y >= 0 && (y as usize) < h && x >= 0 && (x as usize) < w;
                            idx.push(if inside { ((bi * h + y as usize) * w + x as usize) as u32 } else { pad });
                        }
                    }
                }
            }
        }
        let n = idx.len();
        let idx = Tensor::from_vec(idx, n, device)?;
        *cache = Some(((b, h, w), idx.clone()));
        Ok((idx, oh, ow))
    }

    /// The gather-and-multiply convolution (differentiable with gemm-only gradients).
    fn forward_gemm(&self, x: &Tensor) -> Result<Tensor> {
        let (b, c, h, w) = x.dims4()?;
        let (idx, oh, ow) = self.patch_indices(b, h, w, x.device())?;
        let planes = x.transpose(0, 1)?.reshape((c, b * h * w))?;
        let planes = Tensor::cat(&[&planes, &Tensor::zeros((c, 1), x.dtype(), x.device())?], 1)?;
        let cols = planes.index_select(&idx, 1)?.reshape((c * self.k * self.k, b * oh * ow))?;
        let weight = self.inner.weight();
        let c_out = weight.dim(0)?;
        let mut y = weight.reshape((c_out, c * self.k * self.k))?.matmul(&cols)?;
        if let Some(bias) = self.inner.bias() {
            y = y.broadcast_add(&bias.reshape((c_out, 1))?)?;
        }
        y.reshape((c_out, b, oh, ow))?.transpose(0, 1)
    }
}

impl Module for Conv {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        if self.inner.weight().track_op() {
            self.forward_gemm(x)
        } else {
            self.inner.forward(x)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Var};
    use candle_nn::VarMap;

    /// The gemm path equals candle's conv2d in value and in every gradient (input, weight, bias),
    /// for the encoder's stride-2 4×4 and the residual/decoder 3×3 shapes.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn gemm_path_matches_candle_conv2d_and_its_gradients() -> Result<()> {
        let dev = Device::Cpu;
        for (c_in, c_out, k, stride, padding, side) in [(3, 5, 4, 2, 1, 12), (4, 6, 3, 1, 1, 7), (2, 3, 3, 1, 0, 6)] {
            let map = VarMap::new();
            let conv = Conv::new(c_in, c_out, k, stride, padding, VarBuilder::from_varmap(&map, DType::F32, &dev))?;
            let x = Var::from_tensor(&Tensor::randn(0f32, 1.0, (2, c_in, side, side), &dev)?)?;
            let ours = conv.forward(x.as_tensor())?;
            let theirs = conv.inner.forward(x.as_tensor())?;
            assert_eq!(ours.dims(), theirs.dims());
            let diff = (&ours - &theirs)?.abs()?.max_all()?.to_scalar::<f32>()?;
            assert!(diff < 1e-5, "forward differs by {diff}");
            // A weighted sum, so every output element carries its own gradient.
            let probe = Tensor::randn(0f32, 1.0, ours.dims(), &dev)?;
            let g_ours = (&ours * &probe)?.sum_all()?.backward()?;
            let g_theirs = (&theirs * &probe)?.sum_all()?.backward()?;
            let mut checked = 0;
            for t in [x.as_tensor(), conv.inner.weight(), conv.inner.bias().unwrap()] {
                let (a, b) = (g_ours.get(t).unwrap(), g_theirs.get(t).unwrap());
                let diff = (a - b)?.abs()?.max_all()?.to_scalar::<f32>()?;
                let scale = b.abs()?.max_all()?.to_scalar::<f32>()?;
                assert!(scale > 0.0 && diff <= 1e-4 * scale.max(1.0), "gradient differs by {diff} (scale {scale})");
                checked += 1;
            }
            assert_eq!(checked, 3);
        }
        Ok(())
    }

    /// Untracked weights (inference, planning, wasm) take candle's conv2d itself.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn inference_uses_candle_conv2d_exactly() -> Result<()> {
        let dev = Device::Cpu;
        let w = Tensor::randn(0f32, 1.0, (4, 3, 4, 4), &dev)?;
        let b = Tensor::randn(0f32, 1.0, 4, &dev)?;
        let vb = VarBuilder::from_tensors([("weight".to_string(), w), ("bias".to_string(), b)].into(), DType::F32, &dev);
        let conv = Conv::new(3, 4, 4, 2, 1, vb)?;
        let x = Tensor::randn(0f32, 1.0, (1, 3, 8, 8), &dev)?;
        let ours: Vec<f32> = conv.forward(&x)?.flatten_all()?.to_vec1()?;
        let theirs: Vec<f32> = conv.inner.forward(&x)?.flatten_all()?.to_vec1()?;
        assert_eq!(ours, theirs);
        Ok(())
    }
}
