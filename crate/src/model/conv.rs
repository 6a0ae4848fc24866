//! A 2-D convolution as a patch matrix and one matrix product, in training and inference.
//!
//! candle's CPU `conv2d` forward is a tiled im2col + gemm, but its backward runs the input
//! gradient through a direct `conv_transpose2d` kernel (one dot product per output element) and
//! the kernel gradient through a convolution with the batch as channels; on this machine those
//! two were the largest part of a training step (perf). [`Conv::forward`] instead lays the
//! patches out as a matrix (the [`Im2Col`] op, whose backward is one col2im scatter-add) and
//! multiplies them by the kernel matrix, so the gradients are two gemms and one scatter-add (one
//! UMaze epoch: 70 s → 50 s alone, on about one core, when the patches were gathered with
//! candle's `index_select`). The gather is one op, and the inference path uses it too:
//! candle's own `conv2d` spent much of a grid encode outside its matrix products, in its tiled
//! patch copy (the profiles and timings: docs/performance.md, *What makes encoding fast*).
//! Weights, names and initialisation are
//! candle_nn's `Conv2d`.

use candle_core::{CpuStorage, CustomOp1, Layout, Module, Result, Shape, Tensor};
use candle_nn::{conv2d, Conv2d, Conv2dConfig, VarBuilder};

/// A square-kernel convolution `[B, C_in, H, W]` → `[B, C_out, H', W']` with bias.
pub struct Conv {
    inner: Conv2d,
    k: usize,
    stride: usize,
    padding: usize,
}

impl Conv {
    /// A `k × k` convolution (weights `weight` `[c_out, c_in, k, k]` and `bias` `[c_out]` under `vb`).
    pub fn new(c_in: usize, c_out: usize, k: usize, stride: usize, padding: usize, vb: VarBuilder) -> Result<Self> {
        let cfg = Conv2dConfig { padding, stride, ..Default::default() };
        Ok(Conv { inner: conv2d(c_in, c_out, k, cfg, vb)?, k, stride, padding })
    }

    /// The gather-and-multiply convolution (differentiable with gemm-only gradients).
    fn forward_gemm(&self, x: &Tensor) -> Result<Tensor> {
        let (b, c, h, w) = x.dims4()?;
        let op = Im2Col { k: self.k, stride: self.stride, padding: self.padding };
        let (oh, ow) = op.out_side(h, w)?;
        let cols = x.contiguous()?.apply_op1(op)?; // [C · k · k, B · H' · W']
        let weight = self.inner.weight();
        let c_out = weight.dim(0)?;
        let mut y = weight.reshape((c_out, c * self.k * self.k))?.matmul(&cols)?;
        if let Some(bias) = self.inner.bias() {
            y = y.broadcast_add(&bias.reshape((c_out, 1))?)?;
        }
        y.reshape((c_out, b, oh, ow))?.transpose(0, 1)
    }
}

/// The patches of a `[B, C, H, W]` input as one `[C · k · k, B · H' · W']` matrix, rows in the
/// kernel's `(c_in, kh, kw)` order, columns `(batch, output row, output column)`, zero where a tap
/// falls into the padding; its backward ([`Col2Im`]) scatters the columns' gradient back onto the
/// input. One pass of plain loops each way: candle's `index_select` on the inner dimension
/// copies element by element (most of an encoder forward pass in training, perf) and its
/// `index_add` backward likewise.
#[derive(Clone, Copy)]
struct Im2Col {
    k: usize,
    stride: usize,
    padding: usize,
}

/// An input's channels and side and the output's side, fixed for one call.
#[derive(Clone, Copy)]
struct Geometry {
    c: usize,
    h: usize,
    w: usize,
    oh: usize,
    ow: usize,
}

impl Im2Col {
    /// The output's `(H', W')`; an error if the kernel is larger than the padded input.
    fn out_side(&self, h: usize, w: usize) -> candle_core::Result<(usize, usize)> {
        if h + 2 * self.padding < self.k || w + 2 * self.padding < self.k {
            candle_core::bail!("conv: a {h} × {w} input is smaller than the {0} × {0} kernel", self.k);
        }
        Ok(((h + 2 * self.padding - self.k) / self.stride + 1, (w + 2 * self.padding - self.k) / self.stride + 1))
    }

    /// For the kernel tap `(kh, kw)` and batch `bi`: calls `f(col, row, lo, hi)` for every output
    /// row `oy` whose input row `y` lies inside, with `col` the first of its `W'` columns in a
    /// patch row, `row` the input row's start in the `[B, C, H, W]` buffer (channel `ci`), and
    /// `lo..hi` the output columns whose input column `ox · stride + kw − padding` is inside.
    fn for_rows(
        &self,
        geom: &Geometry,
        bi: usize,
        ci: usize,
        kh: usize,
        kw: usize,
        mut f: impl FnMut(usize, usize, usize, usize),
    ) {
        let Geometry { c, h, w, oh, ow } = *geom;
        let (s, p) = (self.stride, self.padding);
        let lo = if kw < p { (p - kw).div_ceil(s) } else { 0 };
        let hi = if w + p > kw { ow.min((w - 1 + p - kw) / s + 1) } else { 0 };
        if lo >= hi {
            return;
        }
        for oy in 0..oh {
            let y = (oy * s + kh) as isize - p as isize;
            if y >= 0 && (y as usize) < h {
                f((bi * oh + oy) * ow, ((bi * c + ci) * h + y as usize) * w, lo, hi);
            }
        }
    }

    /// The input column of output column `ox` for tap column `kw` (inside by construction).
    fn src_col(&self, ox: usize, kw: usize) -> usize {
        ox * self.stride + kw - self.padding
    }
}

/// Space-to-depth: every `h × w` plane of `x` as `s × s` phase planes of `⌈h/s⌉ × ⌈w/s⌉`, in
/// `(row phase, column phase)` order, where phase plane `(ry, rx)` holds `x[i·s + ry, j·s + rx]`
/// at `(i, j)` and zero where that lies outside the plane (sides that `s` does not divide).
fn space_to_depth(x: &[f32], h: usize, w: usize, s: usize) -> Vec<f32> {
    let (ph, pw) = (h.div_ceil(s), w.div_ceil(s));
    let mut out = Vec::with_capacity(x.len() / (h * w).max(1) * s * s * ph * pw);
    if h * w == 0 {
        return out;
    }
    for plane in x.chunks_exact(h * w) {
        for ry in 0..s {
            for rx in 0..s {
                for i in 0..ph {
                    let y = i * s + ry;
                    let at = out.len();
                    if y < h && rx < w {
                        out.extend(plane[y * w + rx..(y + 1) * w].iter().step_by(s));
                    }
                    out.resize(at + pw, 0.0);
                }
            }
        }
    }
    out
}

fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout) -> candle_core::Result<&'a [f32]> {
    match (s, l.contiguous_offsets()) {
        (CpuStorage::F32(v), Some((a, b))) => Ok(&v[a..b]),
        (CpuStorage::F32(_), None) => candle_core::bail!("im2col: the input must be contiguous"),
        _ => candle_core::bail!("im2col: the input must be f32"),
    }
}

impl CustomOp1 for Im2Col {
    fn name(&self) -> &'static str {
        "im2col"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (b, c, h, w) = l.shape().dims4()?;
        let (oh, ow) = self.out_side(h, w)?;
        let x = f32_slice(s, l)?;
        let n = b * oh * ow;
        let rows = c * self.k * self.k;
        let (s, p, k) = (self.stride, self.padding, self.k);
        // Each input plane is split into its s × s phase planes (space-to-depth; at stride 1 the
        // input itself), so that a tap (kh, kw) reads one phase plane at a fixed shift: output
        // (oy, ox) reads phase ((kh − p) mod s, (kw − p) mod s) at (oy + qy, ox + qx), with
        // (qy, qx) = (⌊(kh − p) / s⌋, ⌊(kw − p) / s⌋). When the phase planes are as wide as the
        // output (every layer of our encoder), a frame's block of a patch row is one copy at a
        // flat shift, then the |qx| columns that wrapped onto the neighbouring row are zeroed.
        // Copied output row by output row instead (4–32 values each), this gather dominated a
        // grid encode (docs/performance.md, *space-to-depth phase planes*).
        let (ph, pw) = (h.div_ceil(s), w.div_ceil(s));
        let phased;
        let src_buf = if s == 1 {
            x
        } else {
            phased = space_to_depth(x, h, w, s);
            &phased
        };
        let (sub, plane) = (ph * pw, s * s * ph * pw);
        let (block, whole) = (oh * ow, pw == ow);
        let mut out = Vec::with_capacity(rows * n);
        for row in 0..rows {
            let (ci, kh, kw) = (row / (k * k), row / k % k, row % k);
            let (dy, dx) = (kh as isize - p as isize, kw as isize - p as isize);
            let (ry, qy) = (dy.rem_euclid(s as isize) as usize, dy.div_euclid(s as isize));
            let (rx, qx) = (dx.rem_euclid(s as isize) as usize, dx.div_euclid(s as isize));
            for bi in 0..b {
                let src = &src_buf[(bi * c + ci) * plane + (ry * s + rx) * sub..][..sub];
                let at = out.len();
                if whole {
                    // Flat output j reads src[j + shift] wherever that is inside the phase plane.
                    let shift = qy * pw as isize + qx;
                    let lo = (-shift).clamp(0, block as isize) as usize;
                    let hi = (sub as isize - shift).clamp(lo as isize, block as isize) as usize;
                    out.resize(at + lo, 0.0);
                    out.extend_from_slice(&src[(lo as isize + shift) as usize..(hi as isize + shift) as usize]);
                    out.resize(at + block, 0.0);
                    // Column by column (a strided store): a `fill` per output row would be a
                    // `memory.fill` call per 1–2 values in wasm.
                    let wrap = qx.unsigned_abs().min(ow);
                    let edge = if qx > 0 { ow - wrap } else { 0 };
                    for col in edge..edge + wrap {
                        for v in out[at + col..].iter_mut().step_by(ow) {
                            *v = 0.0;
                        }
                    }
                } else {
                    // Output row by output row: columns ox with ox + qx inside [0, pw).
                    let lo = (-qx).clamp(0, ow as isize) as usize;
                    let hi = (pw as isize - qx).clamp(lo as isize, ow as isize) as usize;
                    for oy in 0..oh {
                        let r = oy as isize + qy;
                        let row_at = out.len();
                        if (0..ph as isize).contains(&r) && lo < hi {
                            let from = (r as usize * pw) as isize + qx;
                            out.resize(row_at + lo, 0.0);
                            out.extend_from_slice(&src[(from + lo as isize) as usize..(from + hi as isize) as usize]);
                        }
                        out.resize(row_at + ow, 0.0);
                    }
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((rows, n))))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> candle_core::Result<Option<Tensor>> {
        let dims = arg.dims4()?;
        Ok(Some(grad_res.contiguous()?.apply_op1_no_bwd(&Col2Im { im: *self, dims })?))
    }
}

/// The backward of [`Im2Col`]: a patch-matrix gradient `[C · k · k, B · H' · W']` scattered and
/// summed back onto the `[B, C, H, W]` input it was gathered from.
struct Col2Im {
    im: Im2Col,
    dims: (usize, usize, usize, usize),
}

impl CustomOp1 for Col2Im {
    fn name(&self) -> &'static str {
        "col2im"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (im, (b, c, h, w)) = (&self.im, self.dims);
        let (oh, ow) = im.out_side(h, w)?;
        let geom = Geometry { c, h, w, oh, ow };
        let (rows, n) = (c * im.k * im.k, b * oh * ow);
        if l.shape().dims2()? != (rows, n) {
            candle_core::bail!("col2im: a {:?} gradient for a {rows} × {n} patch matrix", l.shape());
        }
        let g = f32_slice(s, l)?;
        let mut dx = vec![0f32; b * c * h * w];
        if n > 0 {
            let kk = im.k * im.k;
            for bi in 0..b {
                for (row, g) in g.chunks_exact(n).enumerate() {
                    let (ci, kh, kw) = (row / kk, row / im.k % im.k, row % im.k);
                    im.for_rows(&geom, bi, ci, kh, kw, |col, dst, lo, hi| {
                        let (to, from) = (&mut dx[dst + im.src_col(lo, kw)..], &g[col + lo..col + hi]);
                        for (o, v) in to.iter_mut().step_by(im.stride).zip(from) {
                            *o += *v;
                        }
                    });
                }
            }
        }
        Ok((CpuStorage::F32(dx), Shape::from((b, c, h, w))))
    }
}

impl Module for Conv {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.forward_gemm(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device, Var};
    use candle_nn::VarMap;

    /// The gemm path equals candle's conv2d in value and in every gradient (input, weight, bias),
    /// for the encoder's stride-2 4×4 (even and odd sides), the residual/decoder 3×3 and the
    /// spatial tokens' 1×1 shapes, a stride-3 kernel on a side that is not a multiple of 3
    /// (uneven phases) and a 5×5 kernel padded by 2 (taps shifted by two columns). The odd-sided
    /// stride-2 and the unpadded 3×3 shapes, whose phase planes are wider than the output, take the
    /// gather's row-by-row path; the others its one copy per frame.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn gemm_path_matches_candle_conv2d_and_its_gradients() -> Result<()> {
        let dev = Device::Cpu;
        for (c_in, c_out, k, stride, padding, side) in [
            (3, 5, 4, 2, 1, 12),
            (3, 4, 4, 2, 1, 9),
            (4, 6, 3, 1, 1, 7),
            (2, 3, 3, 1, 0, 6),
            (5, 2, 1, 1, 0, 4),
            (2, 3, 3, 3, 1, 10),
            (2, 3, 5, 1, 2, 7),
        ] {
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

    /// Untracked weights (inference, planning, wasm) give candle's conv2d values too, for a
    /// batch of several frames.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn inference_matches_candle_conv2d() -> Result<()> {
        let dev = Device::Cpu;
        let w = Tensor::randn(0f32, 1.0, (4, 3, 4, 4), &dev)?;
        let b = Tensor::randn(0f32, 1.0, 4, &dev)?;
        let vb =
            VarBuilder::from_tensors([("weight".to_string(), w), ("bias".to_string(), b)].into(), DType::F32, &dev);
        let conv = Conv::new(3, 4, 4, 2, 1, vb)?;
        let x = Tensor::randn(0f32, 1.0, (3, 3, 9, 9), &dev)?;
        let ours = conv.forward(&x)?;
        let theirs = conv.inner.forward(&x)?;
        assert_eq!(ours.dims(), theirs.dims());
        let diff = (&ours - &theirs)?.abs()?.max_all()?.to_scalar::<f32>()?;
        assert!(diff < 1e-5, "inference differs from conv2d by {diff}");
        Ok(())
    }

    /// An empty batch gives an empty output (and gradient), not a panic.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn an_empty_batch_is_empty() -> Result<()> {
        let dev = Device::Cpu;
        let map = VarMap::new();
        let conv = Conv::new(3, 4, 4, 2, 1, VarBuilder::from_varmap(&map, DType::F32, &dev))?;
        let x = Var::from_tensor(&Tensor::zeros((0, 3, 8, 8), DType::F32, &dev)?)?;
        let y = conv.forward(x.as_tensor())?;
        assert_eq!(y.dims(), &[0, 4, 4, 4]);
        let grads = y.sum_all()?.backward()?;
        assert_eq!(grads.get(x.as_tensor()).map(|g| g.dims().to_vec()), Some(vec![0, 3, 8, 8]));
        Ok(())
    }

    /// A kernel larger than the padded input is an error, not a panic.
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn too_small_an_input_is_refused() -> Result<()> {
        let dev = Device::Cpu;
        let vb = VarBuilder::from_tensors(
            [
                ("weight".to_string(), Tensor::zeros((2, 1, 4, 4), DType::F32, &dev)?),
                ("bias".to_string(), Tensor::zeros(2, DType::F32, &dev)?),
            ]
            .into(),
            DType::F32,
            &dev,
        );
        let conv = Conv::new(1, 2, 4, 2, 0, vb)?;
        let err = conv.forward(&Tensor::zeros((1, 1, 3, 3), DType::F32, &dev)?).unwrap_err().to_string();
        assert!(err.contains("smaller than the 4 × 4 kernel"), "{err}");
        Ok(())
    }
}
