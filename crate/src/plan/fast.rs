//! The world model's rollout as one candle custom op, for gradient planning.
//!
//! [`FastRollout`] copies the action encoder and the predictor into plain `f32` buffers and runs
//! the whole autoregressive rollout in Rust loops that LLVM vectorises (SIMD128 in wasm). Its
//! backward pass is written by hand and returns only the gradients of the inputs (the start
//! latent and the action chunks): candle's autograd through [`WorldModel::rollout`] also
//! computes every weight gradient and spends most of a plan in op bookkeeping. The activations
//! the backward pass needs are cached by the forward pass inside the op.
//!
//! The rollout is organised in *segments* of tokens sharing one window layout: the first
//! `min(K, H)` steps form one causal sequence (window t is a prefix of window t + 1, so each step
//! adds one token and attends to the cached keys and values of the earlier ones), and every later
//! step is a fresh window of K tokens whose positions have shifted, of which only the last token's
//! output is used (so the last layer runs its attention and MLP for that token only).
//!
//! When every plan's first chunk is fixed (the action-space landscape), the first token's
//! activations and the latent it predicts are the same in every rollout: [`FastRollout::fixing_first`]
//! computes them once, and the rollouts copy them in and skip that token's backward pass.

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp2, DType, Layout, Shape, Tensor};
use candle_nn::Linear;

use super::Dynamics;
use crate::model::norm::LayerNorm;
use crate::model::{AggHead, WorldModel};
use crate::{Error, Result};

// ── Layers as plain buffers ──────────────────────────────────────────────────

/// A linear layer `y = x Wᵀ + b`, kept in both orientations: `[in][out]` for the forward pass and
/// candle's `[out][in]` for the input gradient, so both are row-times-matrix products over
/// contiguous rows.
struct Lin {
    i: usize,
    o: usize,
    wt: Vec<f32>,
    w: Vec<f32>,
    b: Vec<f32>,
}

impl Lin {
    fn from_parts(w: Vec<f32>, b: Vec<f32>, o: usize, i: usize) -> Lin {
        let mut wt = vec![0f32; i * o];
        for r in 0..o {
            for c in 0..i {
                wt[c * o + r] = w[r * i + c];
            }
        }
        Lin { i, o, wt, w, b }
    }

    fn new(l: &Linear) -> Result<Lin> {
        let (o, i) = l.weight().dims2()?;
        let w = flat(l.weight())?;
        let b = match l.bias() {
            Some(b) => flat(b)?,
            None => vec![0.0; o],
        };
        Ok(Lin::from_parts(w, b, o, i))
    }

    /// `y = x Wᵀ + b` for every row of `x`.
    fn fwd(&self, x: &[f32], y: &mut [f32]) {
        for row in y.chunks_exact_mut(self.o) {
            row.copy_from_slice(&self.b);
        }
        gemm_acc(x, self.i, &self.wt, self.o, y);
    }

    /// `y += x Wᵀ + b` (a residual branch).
    fn fwd_acc(&self, x: &[f32], y: &mut [f32]) {
        for row in y.chunks_exact_mut(self.o) {
            for (v, b) in row.iter_mut().zip(&self.b) {
                *v += b;
            }
        }
        gemm_acc(x, self.i, &self.wt, self.o, y);
    }

    /// `dx += dy W` (the input gradient).
    fn bwd_acc(&self, dy: &[f32], dx: &mut [f32]) {
        gemm_acc(dy, self.o, &self.w, self.i, dx);
    }

    /// `dy W` as a new buffer.
    fn bwd(&self, dy: &[f32]) -> Vec<f32> {
        let mut dx = vec![0f32; dy.len() / self.o * self.i];
        self.bwd_acc(dy, &mut dx);
        dx
    }
}

fn flat(t: &Tensor) -> Result<Vec<f32>> {
    Ok(t.to_dtype(DType::F32)?.flatten_all()?.to_vec1::<f32>()?)
}

/// `y[r] += x[r] · w` for every row `r` of `x` (`k` wide); `w` is row-major `[k][n]`. Tiles of
/// rows × columns keep their sums in registers; the fixed-size inner loops vectorise.
fn gemm_acc(x: &[f32], k: usize, w: &[f32], n: usize, y: &mut [f32]) {
    let rows = x.len() / k;
    debug_assert_eq!(x.len(), rows * k);
    debug_assert_eq!(y.len(), rows * n);
    debug_assert_eq!(w.len(), k * n);
    let mut r = 0;
    while r + 4 <= rows {
        row_block::<4>(&x[r * k..(r + 4) * k], k, w, n, &mut y[r * n..(r + 4) * n]);
        r += 4;
    }
    while r + 2 <= rows {
        row_block::<2>(&x[r * k..(r + 2) * k], k, w, n, &mut y[r * n..(r + 2) * n]);
        r += 2;
    }
    if r < rows {
        row_block::<1>(&x[r * k..(r + 1) * k], k, w, n, &mut y[r * n..(r + 1) * n]);
    }
}

/// Tiles hold at most 8 four-lane accumulators (R × W ≤ 32 floats): x86-64 has 16 vector
/// registers, and V8 compiles wasm SIMD onto them, so a 4 × 16 tile must spill (the batched
/// plans' timings before and after: docs/performance.md, *What makes planning fast*).
#[inline(always)]
fn row_block<const R: usize>(x: &[f32], k: usize, w: &[f32], n: usize, y: &mut [f32]) {
    let mut c = 0;
    if R == 1 {
        while c + 32 <= n {
            tile::<R, 32>(x, k, w, n, y, c);
            c += 32;
        }
    }
    if R <= 2 {
        while c + 16 <= n {
            tile::<R, 16>(x, k, w, n, y, c);
            c += 16;
        }
    }
    while c + 8 <= n {
        tile::<R, 8>(x, k, w, n, y, c);
        c += 8;
    }
    while c + 4 <= n {
        tile::<R, 4>(x, k, w, n, y, c);
        c += 4;
    }
    while c < n {
        tile::<R, 1>(x, k, w, n, y, c);
        c += 1;
    }
}

#[inline(always)]
fn tile<const R: usize, const W: usize>(x: &[f32], k: usize, w: &[f32], n: usize, y: &mut [f32], c: usize) {
    let mut acc = [[0f32; W]; R];
    assert!(c + W <= n && w.len() >= k * n, "tile inside the matrix");
    let xs: [&[f32]; R] = std::array::from_fn(|r| &x[r * k..(r + 1) * k]);
    // w's rows come from an iterator and each row of x is sliced once, so a step checks one
    // index (x's) instead of slicing w and indexing x.
    for (i, wrow) in w.chunks_exact(n).take(k).enumerate() {
        let wr: &[f32; W] = wrow[c..c + W].try_into().expect("tile inside the matrix");
        for r in 0..R {
            let xv = xs[r][i];
            for q in 0..W {
                acc[r][q] += xv * wr[q];
            }
        }
    }
    for r in 0..R {
        let yr = &mut y[r * n + c..r * n + c + W];
        for q in 0..W {
            yr[q] += acc[r][q];
        }
    }
}

/// LayerNorm's gain and bias.
struct Norm {
    g: Vec<f32>,
    b: Vec<f32>,
    eps: f32,
}

impl Norm {
    fn new(n: &LayerNorm) -> Result<Norm> {
        Ok(Norm { g: flat(&n.weight)?, b: flat(&n.bias)?, eps: n.eps as f32 })
    }

    /// Normalises every row of `x` into `y`, keeping x̂ and 1/σ for the backward pass.
    fn fwd(&self, x: &[f32], xhat: &mut [f32], rstd: &mut [f32], y: &mut [f32]) {
        let d = self.g.len();
        for (r, ((xr, hr), yr)) in
            x.chunks_exact(d).zip(xhat.chunks_exact_mut(d)).zip(y.chunks_exact_mut(d)).enumerate()
        {
            let mean = xr.iter().sum::<f32>() / d as f32;
            let var = xr.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / d as f32;
            let rs = 1.0 / (var + self.eps).sqrt();
            rstd[r] = rs;
            for c in 0..d {
                let h = (xr[c] - mean) * rs;
                hr[c] = h;
                yr[c] = h * self.g[c] + self.b[c];
            }
        }
    }

    /// `dx += ∂L/∂x` for every row, from `dy` and the cached x̂ and 1/σ.
    fn bwd_acc(&self, dy: &[f32], xhat: &[f32], rstd: &[f32], dx: &mut [f32]) {
        let d = self.g.len();
        let mut dh = vec![0f32; d];
        for (r, ((dyr, hr), dxr)) in
            dy.chunks_exact(d).zip(xhat.chunks_exact(d)).zip(dx.chunks_exact_mut(d)).enumerate()
        {
            let (mut m1, mut m2) = (0f32, 0f32);
            for c in 0..d {
                dh[c] = dyr[c] * self.g[c];
                m1 += dh[c];
                m2 += dh[c] * hr[c];
            }
            let (m1, m2) = (m1 / d as f32, m2 / d as f32);
            let rs = rstd[r];
            for c in 0..d {
                dxr[c] += rs * (dh[c] - m1 - hr[c] * m2);
            }
        }
    }
}

const GELU_C: f32 = 0.797_884_6; // √(2/π), as candle's SQRT_TWO_OVER_PI_F32
const GELU_A: f32 = 0.044715;

/// tanh as a rational function (Eigen's `generic_fast_tanh_float`: a few ulp on f32, and
/// branch-free, so GELU loops vectorise where libm's `tanhf` would be a call per element).
#[inline(always)]
fn fast_tanh(x: f32) -> f32 {
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let mut p = -2.760_768_5e-16f32;
    p = p * x2 + 2.000_188e-13;
    p = p * x2 + -8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619e-4;
    p = p * x2 + 4.893_524_6e-3;
    p *= x;
    let mut q = 1.198_258_4e-6f32;
    q = q * x2 + 1.185_347e-4;
    q = q * x2 + 2.268_434_7e-3;
    q = q * x2 + 4.893_525e-3;
    p / q
}

/// One pre-norm transformer block.
struct Block {
    n1: Norm,
    qkv: Lin,
    proj: Lin,
    n2: Norm,
    fc1: Lin,
    fc2: Lin,
}

/// The action encoder and predictor as plain buffers.
struct Weights {
    d: usize,
    a: usize,
    c: usize,
    p: usize,
    m: usize,
    heads: usize,
    k: usize,
    act_fc: Lin,
    act_norm: Norm,
    /// The latent columns of the predictor's input layer (no bias).
    in_z: Lin,
    /// The action-embedding columns of the input layer, with its bias.
    in_a: Lin,
    /// Positional embeddings `[K][P]`.
    pos: Vec<f32>,
    blocks: Vec<Block>,
    norm: Norm,
    out: Lin,
    /// The prediction is the previous latent plus the output head's (`Config::residual`).
    residual: bool,
    /// The LayerNorm the prediction ends in (`Config::pred_out_norm`).
    out_norm: Option<Norm>,
}

// ── The rollout's cache ──────────────────────────────────────────────────────

/// Activations of one block for the tokens of a segment; row `j·B + b` is token `j` of plan `b`.
struct BlockCache {
    xh1: Vec<f32>,
    r1: Vec<f32>,
    qkv: Vec<f32>,
    /// Attention weights, `[token][plan][head][key]` with `len` key slots.
    p: Vec<f32>,
    xh2: Vec<f32>,
    r2: Vec<f32>,
    u: Vec<f32>,
    th: Vec<f32>,
}

/// A run of tokens with positions `0..len` over latents `lo..lo + len`.
struct Segment {
    lo: usize,
    len: usize,
    /// Every token's output is a prediction (the first segment); otherwise only the last one's.
    all_out: bool,
    blocks: Vec<BlockCache>,
    xhf: Vec<f32>,
    rf: Vec<f32>,
}

impl Segment {
    /// The token blocks processed together: one token at a time when each output feeds the next
    /// token, else the whole window at once.
    fn token_blocks(&self) -> Vec<(usize, usize)> {
        if self.all_out {
            (0..self.len).map(|j| (j, j + 1)).collect()
        } else {
            vec![(0, self.len)]
        }
    }

    /// First token of the block `j0..j1` that runs the attention and MLP of layer `l` (the
    /// others only supply keys and values).
    fn first_full(&self, l: usize, layers: usize, j0: usize, j1: usize) -> usize {
        if l + 1 == layers && !self.all_out {
            j1 - 1
        } else {
            j0
        }
    }
}

/// Everything the backward pass reads.
struct Cache {
    b: usize,
    h: usize,
    a_xhat: Vec<f32>,
    a_rstd: Vec<f32>,
    segments: Vec<Segment>,
    /// With an output LayerNorm: x̂ `[B][D]` and 1/σ `[B]` of latent s's prediction, at s − 1
    /// (empty for a latent copied from a fixed first step).
    out_xhat: Vec<Vec<f32>>,
    out_rstd: Vec<Vec<f32>>,
}

/// The first model step of rollouts whose starts and first chunks are fixed: token 0's
/// activations (a one-token segment) and the latent it predicts, with its input projection.
struct FirstStep {
    b: usize,
    z0: Vec<f32>,
    /// The first chunk of every plan, `[B][C]`.
    chunk: Vec<f32>,
    seg: Segment,
    z1: Vec<f32>,
    zin1: Vec<f32>,
}

impl FirstStep {
    /// Token 0's rows into the first segment of a longer rollout (`seg`, of `seg.len` key slots).
    fn copy_into(&self, seg: &mut Segment, heads: usize) {
        let (b, len) = (self.b, seg.len);
        for (dst, src) in seg.blocks.iter_mut().zip(&self.seg.blocks) {
            for (d, s) in [
                (&mut dst.xh1, &src.xh1),
                (&mut dst.r1, &src.r1),
                (&mut dst.qkv, &src.qkv),
                (&mut dst.xh2, &src.xh2),
                (&mut dst.r2, &src.r2),
                (&mut dst.u, &src.u),
                (&mut dst.th, &src.th),
            ] {
                d[..s.len()].copy_from_slice(s);
            }
            // Attention weights: token 0 attends to itself only (key slot 0 of `len`).
            for rh in 0..b * heads {
                dst.p[rh * len] = src.p[rh];
            }
        }
        seg.xhf[..self.seg.xhf.len()].copy_from_slice(&self.seg.xhf);
        seg.rf[..b].copy_from_slice(&self.seg.rf);
    }
}

fn segments_for(h: usize, k: usize) -> Vec<(usize, usize, bool)> {
    let first = h.min(k);
    let mut s = vec![(0, first, true)];
    for t in k..h {
        s.push((t + 1 - k, k, false));
    }
    s
}

impl Weights {
    fn new(model: &WorldModel) -> Result<Weights> {
        let cfg = &model.cfg;
        let pr = &model.predictor;
        let (d, a, p) = (cfg.latent_dim, cfg.action_emb, cfg.pred_dim);
        let input = Lin::new(&pr.input)?;
        if input.i != d + a || input.o != p {
            return Err(Error::InvalidArgument("predictor input layer does not match the config".into()));
        }
        let cols = |lo: usize, n: usize| -> Vec<f32> {
            (0..p).flat_map(|r| input.w[r * (d + a) + lo..r * (d + a) + lo + n].to_vec()).collect()
        };
        let heads = pr.blocks.first().map(|b| b.heads).unwrap_or(cfg.pred_heads);
        let w = Weights {
            d,
            a,
            c: cfg.chunk_dim(),
            p,
            m: cfg.pred_mlp,
            heads,
            k: cfg.history,
            act_fc: Lin::new(&model.action_encoder.fc)?,
            act_norm: Norm::new(&model.action_encoder.norm)?,
            in_z: Lin::from_parts(cols(0, d), vec![0.0; p], p, d),
            in_a: Lin::from_parts(cols(d, a), input.b.clone(), p, a),
            pos: flat(&pr.pos)?,
            blocks: pr
                .blocks
                .iter()
                .map(|b| {
                    Ok(Block {
                        n1: Norm::new(&b.norm1)?,
                        qkv: Lin::new(&b.qkv)?,
                        proj: Lin::new(&b.proj)?,
                        n2: Norm::new(&b.norm2)?,
                        fc1: Lin::new(&b.fc1)?,
                        fc2: Lin::new(&b.fc2)?,
                    })
                })
                .collect::<Result<Vec<_>>>()?,
            norm: Norm::new(&pr.norm)?,
            out: Lin::new(&pr.out)?,
            residual: cfg.residual,
            out_norm: pr.out_norm.as_ref().map(Norm::new).transpose()?,
        };
        if w.pos.len() != w.k * p || p % heads != 0 || w.act_fc.i != w.c || w.act_fc.o != a || w.out.o != d {
            return Err(Error::InvalidArgument("world model weights do not match its config".into()));
        }
        Ok(w)
    }

    // ── Forward ──

    /// The rollout of `chunks` `[B, H, C]` from `z0` `[B, D]`; with `first`, its token 0 is
    /// copied in instead of computed (`z0` and the first chunks are then `first`'s).
    fn forward(&self, z0: &[f32], chunks: &[f32], b: usize, h: usize, first: Option<&FirstStep>) -> (Vec<f32>, Cache) {
        let (d, a, p) = (self.d, self.a, self.p);
        // Action encoder, and its share of the predictor's input (with the input bias).
        let mut fc = vec![0f32; b * h * a];
        self.act_fc.fwd(chunks, &mut fc);
        let (mut a_xhat, mut a_rstd, mut emb) = (vec![0f32; b * h * a], vec![0f32; b * h], vec![0f32; b * h * a]);
        self.act_norm.fwd(&fc, &mut a_xhat, &mut a_rstd, &mut emb);
        let mut ea = vec![0f32; b * h * p]; // row b·H + s
        self.in_a.fwd(&emb, &mut ea);

        let mut zs: Vec<Vec<f32>> = vec![z0.to_vec()];
        let mut zin: Vec<Vec<f32>> = vec![vec![0f32; b * p]];
        self.in_z.fwd(z0, &mut zin[0]);

        let mut segments = Vec::new();
        let (mut out_xhat, mut out_rstd) = (Vec::new(), Vec::new());
        for (lo, len, all_out) in segments_for(h, self.k) {
            let mut seg = self.new_segment(lo, len, all_out, b);
            for (j0, j1) in seg.token_blocks() {
                if let (Some(f), 0, 0) = (first, lo, j0) {
                    f.copy_into(&mut seg, self.heads);
                    zs.push(f.z1.clone());
                    zin.push(f.zin1.clone());
                    out_xhat.push(Vec::new());
                    out_rstd.push(Vec::new());
                    continue;
                }
                let mut x = vec![0f32; (j1 - j0) * b * p];
                for j in j0..j1 {
                    let s = lo + j;
                    for bi in 0..b {
                        let row = &mut x[((j - j0) * b + bi) * p..][..p];
                        let (zr, er, pr) =
                            (&zin[s][bi * p..][..p], &ea[(bi * h + s) * p..][..p], &self.pos[j * p..][..p]);
                        for c in 0..p {
                            row[c] = zr[c] + er[c] + pr[c];
                        }
                    }
                }
                let (o0, preds) = self.block_forward(&mut seg, j0, j1, x, b);
                for (n, j) in (o0..j1).enumerate() {
                    let mut pred = preds[n * b * d..(n + 1) * b * d].to_vec();
                    debug_assert_eq!(zs.len(), lo + j + 1);
                    if self.residual {
                        for (o, z) in pred.iter_mut().zip(&zs[lo + j]) {
                            *o += z;
                        }
                    }
                    if let Some(norm) = &self.out_norm {
                        let (mut xh, mut rs, mut y) = (vec![0f32; b * d], vec![0f32; b], vec![0f32; b * d]);
                        norm.fwd(&pred, &mut xh, &mut rs, &mut y);
                        pred = y;
                        out_xhat.push(xh);
                        out_rstd.push(rs);
                    }
                    let mut zi = vec![0f32; b * p];
                    if lo + j + 1 < h {
                        self.in_z.fwd(&pred, &mut zi);
                    }
                    zs.push(pred);
                    zin.push(zi);
                }
            }
            segments.push(seg);
        }
        let mut out = vec![0f32; b * (h + 1) * d];
        for (s, z) in zs.iter().enumerate() {
            for bi in 0..b {
                out[(bi * (h + 1) + s) * d..][..d].copy_from_slice(&z[bi * d..][..d]);
            }
        }
        (out, Cache { b, h, a_xhat, a_rstd, segments, out_xhat, out_rstd })
    }

    fn new_segment(&self, lo: usize, len: usize, all_out: bool, b: usize) -> Segment {
        let (p, m, n) = (self.p, self.m, len * b);
        let blocks = self
            .blocks
            .iter()
            .map(|_| BlockCache {
                xh1: vec![0.0; n * p],
                r1: vec![0.0; n],
                qkv: vec![0.0; n * 3 * p],
                p: vec![0.0; n * self.heads * len],
                xh2: vec![0.0; n * p],
                r2: vec![0.0; n],
                u: vec![0.0; n * m],
                th: vec![0.0; n * m],
            })
            .collect();
        Segment { lo, len, all_out, blocks, xhf: vec![0.0; n * p], rf: vec![0.0; n] }
    }

    /// Runs tokens `j0..j1` of a segment (their inputs `x`, rows `(j − j0)·B + b`) through the
    /// blocks and the output head; returns the first output token and the predictions of the
    /// output tokens `o0..j1`.
    fn block_forward(&self, seg: &mut Segment, j0: usize, j1: usize, mut x: Vec<f32>, b: usize) -> (usize, Vec<f32>) {
        let (p, m, heads, len) = (self.p, self.m, self.heads, seg.len);
        let hd = p / heads;
        let scale = 1.0 / (hd as f32).sqrt();
        let layers = self.blocks.len();
        let mut base = j0; // first token whose residual is still in `x`
        let mut scores = vec![0f32; len];
        for (l, blk) in self.blocks.iter().enumerate() {
            let f0 = seg.first_full(l, layers, j0, j1);
            let lc = &mut seg.blocks[l];
            let rows = j0 * b..j1 * b;
            let mut n1 = vec![0f32; rows.len() * p];
            blk.n1.fwd(
                &x[(j0 - base) * b * p..],
                &mut lc.xh1[rows.start * p..rows.end * p],
                &mut lc.r1[rows.clone()],
                &mut n1,
            );
            blk.qkv.fwd(&n1, &mut lc.qkv[rows.start * 3 * p..rows.end * 3 * p]);
            // Attention of the queries f0..j1 over keys ≤ each query.
            let nf = (j1 - f0) * b;
            let mut y = vec![0f32; nf * p];
            for j in f0..j1 {
                for bi in 0..b {
                    let row = j * b + bi;
                    let q = &lc.qkv[row * 3 * p..][..p];
                    for hh in 0..heads {
                        let qh = &q[hh * hd..][..hd];
                        let mut mx = f32::NEG_INFINITY;
                        for (i, score) in scores[..=j].iter_mut().enumerate() {
                            let kh = &lc.qkv[(i * b + bi) * 3 * p + p + hh * hd..][..hd];
                            let s = qh.iter().zip(kh).map(|(u, v)| u * v).sum::<f32>() * scale;
                            *score = s;
                            mx = mx.max(s);
                        }
                        let mut tot = 0f32;
                        for s in &mut scores[..=j] {
                            *s = (*s - mx).exp();
                            tot += *s;
                        }
                        let pr = &mut lc.p[(row * heads + hh) * len..][..len];
                        let yh = &mut y[((j - f0) * b + bi) * p + hh * hd..][..hd];
                        for i in 0..=j {
                            let w = scores[i] / tot;
                            pr[i] = w;
                            let vh = &lc.qkv[(i * b + bi) * 3 * p + 2 * p + hh * hd..][..hd];
                            for c in 0..hd {
                                yh[c] += w * vh[c];
                            }
                        }
                    }
                }
            }
            // Keep only the residual rows that go on.
            if f0 > base {
                x.drain(..(f0 - base) * b * p);
                base = f0;
            }
            blk.proj.fwd_acc(&y, &mut x);
            let fr = f0 * b..j1 * b;
            let mut n2 = vec![0f32; nf * p];
            blk.n2.fwd(&x, &mut lc.xh2[fr.start * p..fr.end * p], &mut lc.r2[fr.clone()], &mut n2);
            let u = &mut lc.u[fr.start * m..fr.end * m];
            blk.fc1.fwd(&n2, u);
            let th = &mut lc.th[fr.start * m..fr.end * m];
            let mut g = vec![0f32; nf * m];
            for ((gv, tv), &uv) in g.iter_mut().zip(th.iter_mut()).zip(u.iter()) {
                let t = fast_tanh(GELU_C * uv * (1.0 + GELU_A * uv * uv));
                *tv = t;
                *gv = 0.5 * uv * (1.0 + t);
            }
            blk.fc2.fwd_acc(&g, &mut x);
        }
        // Output head for the output tokens (all of the block, or its last).
        let o0 = if seg.all_out { j0 } else { j1 - 1 };
        let x = &x[(o0 - base) * b * p..];
        let orows = o0 * b..j1 * b;
        let mut nf = vec![0f32; orows.len() * p];
        self.norm.fwd(x, &mut seg.xhf[orows.start * p..orows.end * p], &mut seg.rf[orows.clone()], &mut nf);
        let mut pred = vec![0f32; orows.len() * self.d];
        self.out.fwd(&nf, &mut pred);
        (o0, pred)
    }

    // ── Backward ──

    /// Gradients of `Σ grad · output` with respect to z0 `[B, D]` and the chunks `[B, H, C]`.
    /// With `first_fixed` token 0 is skipped: the gradients of z0 and the first chunks are then
    /// not computed (their values are meaningless), every other chunk's is.
    fn backward(&self, cache: &Cache, grad: &[f32], first_fixed: bool) -> (Vec<f32>, Vec<f32>) {
        let (b, h, d, p) = (cache.b, cache.h, self.d, self.p);
        // dz[s]: gradient of latent s (rows per plan); dxin[s]: of the predictor inputs of the
        // tokens carrying latent s, summed over the windows they appear in.
        let mut dz: Vec<Vec<f32>> = (0..=h)
            .map(|s| {
                let mut v = vec![0f32; b * d];
                for bi in 0..b {
                    v[bi * d..][..d].copy_from_slice(&grad[(bi * (h + 1) + s) * d..][..d]);
                }
                v
            })
            .collect();
        let mut dxin: Vec<Vec<f32>> = vec![vec![0f32; b * p]; h + 1];
        for seg in cache.segments.iter().rev() {
            let mut dkv: Vec<Vec<f32>> = vec![vec![0f32; seg.len * b * 2 * p]; self.blocks.len()];
            for (j0, j1) in seg.token_blocks().into_iter().rev() {
                if first_fixed && seg.lo == 0 && j0 == 0 {
                    continue; // constant: nothing before it is optimised
                }
                let o0 = if seg.all_out { j0 } else { j1 - 1 };
                let mut dx = vec![0f32; (j1 - j0) * b * p];
                for j in o0..j1 {
                    let s = seg.lo + j + 1;
                    // Latent s is complete now: every window that reads it came later.
                    if s < h {
                        let (zs, xs) = (&mut dz[..], &dxin[s]);
                        self.in_z.bwd_acc(xs, &mut zs[s]);
                    }
                    // The gradient of the prediction before the output LayerNorm, if any (without
                    // one, latent s's own gradient, borrowed).
                    let (lower, upper) = dz.split_at_mut(s);
                    let normed;
                    let dpre: &[f32] = match &self.out_norm {
                        Some(norm) => {
                            let mut g = vec![0f32; b * d];
                            norm.bwd_acc(&upper[0], &cache.out_xhat[s - 1], &cache.out_rstd[s - 1], &mut g);
                            normed = g;
                            &normed
                        }
                        None => &upper[0],
                    };
                    let dnf = self.out.bwd(dpre);
                    if self.residual {
                        // Latent s − 1 feeds latent s directly too (its producer comes later here).
                        for (o, v) in lower[s - 1].iter_mut().zip(dpre) {
                            *o += v;
                        }
                    }
                    let rows = j * b..(j + 1) * b;
                    self.norm.bwd_acc(
                        &dnf,
                        &seg.xhf[rows.start * p..rows.end * p],
                        &seg.rf[rows.clone()],
                        &mut dx[(j - j0) * b * p..(j + 1 - j0) * b * p],
                    );
                }
                self.block_backward(seg, j0, j1, &mut dx, &mut dkv, b);
                for j in j0..j1 {
                    let dst = &mut dxin[seg.lo + j];
                    for (o, v) in dst.iter_mut().zip(&dx[(j - j0) * b * p..(j + 1 - j0) * b * p]) {
                        *o += v;
                    }
                }
            }
        }
        let (dz0, xs) = (&mut dz[0], &dxin[0]);
        self.in_z.bwd_acc(xs, dz0);
        // Back through the action encoder.
        let a = self.a;
        let mut dxa = vec![0f32; b * h * p];
        for bi in 0..b {
            for s in 0..h {
                dxa[(bi * h + s) * p..][..p].copy_from_slice(&dxin[s][bi * p..][..p]);
            }
        }
        let demb = self.in_a.bwd(&dxa);
        let mut dfc = vec![0f32; b * h * a];
        self.act_norm.bwd_acc(&demb, &cache.a_xhat, &cache.a_rstd, &mut dfc);
        let dchunks = self.act_fc.bwd(&dfc);
        (dz.swap_remove(0), dchunks)
    }

    /// Back through the blocks for tokens `j0..j1`: `dx` holds the gradient of their final
    /// residuals on entry and of their inputs on return; `dkv` accumulates key/value gradients
    /// per block (`[token][plan][k ‖ v]`), from later queries first.
    fn block_backward(&self, seg: &Segment, j0: usize, j1: usize, dx: &mut [f32], dkv: &mut [Vec<f32>], b: usize) {
        let (p, m, heads, len) = (self.p, self.m, self.heads, seg.len);
        let hd = p / heads;
        let scale = 1.0 / (hd as f32).sqrt();
        let layers = self.blocks.len();
        let mut dp = vec![0f32; len];
        for (l, blk) in self.blocks.iter().enumerate().rev() {
            let f0 = seg.first_full(l, layers, j0, j1);
            let lc = &seg.blocks[l];
            let nf = (j1 - f0) * b;
            let fr = f0 * b..j1 * b;
            let dxf = &mut dx[(f0 - j0) * b * p..];
            // MLP branch.
            let dg = blk.fc2.bwd(dxf);
            let mut du = vec![0f32; nf * m];
            for (((o, &g), &u), &t) in
                du.iter_mut().zip(&dg).zip(&lc.u[fr.start * m..fr.end * m]).zip(&lc.th[fr.start * m..fr.end * m])
            {
                let dt = GELU_C * (1.0 + 3.0 * GELU_A * u * u);
                *o = g * (0.5 * (1.0 + t) + 0.5 * u * (1.0 - t * t) * dt);
            }
            let dn2 = blk.fc1.bwd(&du);
            blk.n2.bwd_acc(&dn2, &lc.xh2[fr.start * p..fr.end * p], &lc.r2[fr.clone()], dxf);
            // Attention branch.
            let dy = blk.proj.bwd(dxf);
            let rows = j0 * b..j1 * b;
            let mut dqkv = vec![0f32; rows.len() * 3 * p];
            let dkvl = &mut dkv[l];
            for j in f0..j1 {
                for bi in 0..b {
                    let row = j * b + bi;
                    let q = &lc.qkv[row * 3 * p..][..p];
                    for hh in 0..heads {
                        let pr = &lc.p[(row * heads + hh) * len..][..len];
                        let dyh = &dy[((j - f0) * b + bi) * p + hh * hd..][..hd];
                        let mut sum = 0f32;
                        for i in 0..=j {
                            let vh = &lc.qkv[(i * b + bi) * 3 * p + 2 * p + hh * hd..][..hd];
                            dp[i] = dyh.iter().zip(vh).map(|(u, v)| u * v).sum::<f32>();
                            sum += pr[i] * dp[i];
                        }
                        let qh = &q[hh * hd..][..hd];
                        let dq = &mut dqkv[(row - rows.start) * 3 * p + hh * hd..][..hd];
                        for i in 0..=j {
                            let ds = pr[i] * (dp[i] - sum) * scale;
                            let kh = &lc.qkv[(i * b + bi) * 3 * p + p + hh * hd..][..hd];
                            for c in 0..hd {
                                dq[c] += ds * kh[c];
                            }
                            let dk = &mut dkvl[(i * b + bi) * 2 * p..][..2 * p];
                            for c in 0..hd {
                                dk[hh * hd + c] += ds * qh[c];
                                dk[p + hh * hd + c] += pr[i] * dyh[c];
                            }
                        }
                    }
                }
            }
            for r in rows.clone() {
                dqkv[(r - rows.start) * 3 * p + p..][..2 * p].copy_from_slice(&dkvl[r * 2 * p..][..2 * p]);
            }
            let dn1 = blk.qkv.bwd(&dqkv);
            blk.n1.bwd_acc(&dn1, &lc.xh1[rows.start * p..rows.end * p], &lc.r1[rows.clone()], dx);
        }
    }
}

// ── The op and the Dynamics ──────────────────────────────────────────────────

/// One rollout: the forward pass fills the cache its backward pass reads. With `first`, the
/// chunks are those after the fixed first ones and z0 must be `first`'s.
struct RolloutOp {
    w: Arc<Weights>,
    cache: Mutex<Option<Cache>>,
    first: Option<Arc<FirstStep>>,
}

fn contiguous<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> candle_core::Result<&'a [f32]> {
    let v = match s {
        CpuStorage::F32(v) => v,
        _ => candle_core::bail!("fast rollout: {what} must be f32"),
    };
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&v[a..b]),
        None => candle_core::bail!("fast rollout: {what} must be contiguous"),
    }
}

impl CustomOp2 for RolloutOp {
    fn name(&self) -> &'static str {
        "fast-rollout"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (b, d) = l1.shape().dims2()?;
        let (b2, given, c) = l2.shape().dims3()?;
        if b != b2 || d != self.w.d || c != self.w.c || (given == 0 && self.first.is_none()) {
            candle_core::bail!("fast rollout: z0 {:?} and chunks {:?} do not fit the model", l1.shape(), l2.shape());
        }
        let (z0, chunks) = (contiguous(s1, l1, "z0")?, contiguous(s2, l2, "chunks")?);
        let (out, cache) = match self.first.as_deref() {
            None => self.w.forward(z0, chunks, b, given, None),
            Some(f) => {
                if f.b != b || f.z0 != z0 {
                    candle_core::bail!("fast rollout: the rollouts of a fixed first step must start where it does");
                }
                // Every plan's chunks: its fixed first one, then the given ones.
                let h = given + 1;
                let mut all = Vec::with_capacity(b * h * c);
                for bi in 0..b {
                    all.extend_from_slice(&f.chunk[bi * c..(bi + 1) * c]);
                    all.extend_from_slice(&chunks[bi * given * c..(bi + 1) * given * c]);
                }
                self.w.forward(z0, &all, b, h, Some(f))
            }
        };
        let h = cache.h;
        *self.cache.lock().map_err(|_| candle_core::Error::Msg("fast rollout: cache poisoned".into()))? = Some(cache);
        Ok((CpuStorage::F32(out), Shape::from((b, h + 1, d))))
    }

    fn bwd(
        &self,
        z0: &Tensor,
        chunks: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let g: Vec<f32> = grad_res.to_dtype(DType::F32)?.flatten_all()?.to_vec1()?;
        let guard = self.cache.lock().map_err(|_| candle_core::Error::Msg("fast rollout: cache poisoned".into()))?;
        let cache =
            guard.as_ref().ok_or_else(|| candle_core::Error::Msg("fast rollout: backward before forward".into()))?;
        let (dz0, dchunks) = self.w.backward(cache, &g, self.first.is_some());
        if self.first.is_none() {
            return Ok((
                Some(Tensor::from_vec(dz0, z0.shape(), z0.device())?),
                Some(Tensor::from_vec(dchunks, chunks.shape(), chunks.device())?),
            ));
        }
        // The fixed start and first chunks are constants: only the later chunks get gradients.
        let (h, c) = (cache.h, self.w.c);
        let rest: Vec<f32> =
            (0..cache.b).flat_map(|bi| dchunks[(bi * h + 1) * c..(bi + 1) * h * c].iter().copied()).collect();
        Ok((None, Some(Tensor::from_vec(rest, chunks.shape(), chunks.device())?)))
    }
}

/// A world model's latent dynamics for planning: the rollout of [`WorldModel::rollout`] as one
/// custom op with a hand-written input-gradient backward pass. Build it once per model.
#[derive(Clone)]
pub struct FastRollout {
    w: Arc<Weights>,
    agg: Option<AggHead>,
    cost_weights: Option<Vec<f32>>,
}

impl FastRollout {
    /// Copies the action encoder and predictor weights of `model` (and shares its aggregation
    /// head, for the combined cost).
    pub fn new(model: &WorldModel) -> Result<FastRollout> {
        Ok(FastRollout {
            w: Arc::new(Weights::new(model)?),
            agg: model.encoder.agg_head().cloned(),
            cost_weights: model.cfg.cost_weights(),
        })
    }

    /// The rollout op on `z0` and `chunks` (after `first`'s fixed chunks, if given).
    fn run(&self, z0: &Tensor, chunks: &Tensor, first: Option<Arc<FirstStep>>) -> Result<Tensor> {
        let (z0, chunks) = (z0.to_dtype(DType::F32)?.contiguous()?, chunks.to_dtype(DType::F32)?.contiguous()?);
        Ok(z0.apply_op2(&chunks, RolloutOp { w: self.w.clone(), cache: Mutex::new(None), first })?)
    }
}

impl Dynamics for FastRollout {
    fn latent_dim(&self) -> usize {
        self.w.d
    }
    fn chunk_dim(&self) -> usize {
        self.w.c
    }
    fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        self.run(z0, chunks, None)
    }
    fn agg_head(&self) -> Option<&AggHead> {
        self.agg.as_ref()
    }
    fn cost_weights(&self) -> Option<Vec<f32>> {
        self.cost_weights.clone()
    }
    fn fixing_first(&self, z0: &Tensor, first: &Tensor) -> Result<Option<Box<dyn Dynamics + '_>>> {
        let ((b, d), (b2, one, c)) = (z0.dims2()?, first.dims3()?);
        if b2 != b || one != 1 || c != self.w.c || d != self.w.d {
            return Err(Error::InvalidArgument(format!(
                "a fixed first step needs starts [B, {}] and first chunks [B, 1, {}], got {:?} and {:?}",
                self.w.d,
                self.w.c,
                z0.dims(),
                first.dims()
            )));
        }
        let (z0, chunk) = (flat(z0)?, flat(first)?);
        let (out, mut cache) = self.w.forward(&z0, &chunk, b, 1, None);
        let z1: Vec<f32> = (0..b).flat_map(|bi| out[(2 * bi + 1) * d..(2 * bi + 2) * d].iter().copied()).collect();
        let mut zin1 = vec![0f32; b * self.w.p];
        self.w.in_z.fwd(&z1, &mut zin1);
        let seg = cache.segments.swap_remove(0);
        let step = Arc::new(FirstStep { b, z0, chunk, seg, z1, zin1 });
        Ok(Some(Box::new(FirstFixed { inner: self, step })))
    }
}

/// [`FastRollout`] over the chunks after fixed first ones (see [`Dynamics::fixing_first`]).
struct FirstFixed<'a> {
    inner: &'a FastRollout,
    step: Arc<FirstStep>,
}

impl Dynamics for FirstFixed<'_> {
    fn latent_dim(&self) -> usize {
        self.inner.latent_dim()
    }
    fn chunk_dim(&self) -> usize {
        self.inner.chunk_dim()
    }
    fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> Result<Tensor> {
        self.inner.run(z0, chunks, Some(self.step.clone()))
    }
    fn agg_head(&self) -> Option<&AggHead> {
        self.inner.agg_head()
    }
    fn cost_weights(&self) -> Option<Vec<f32>> {
        self.inner.cost_weights()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_matches_tanh() {
        let mut worst = 0f64;
        for i in -20000..=20000 {
            let x = i as f32 * 1e-3;
            worst = worst.max((fast_tanh(x) as f64 - (x as f64).tanh()).abs());
        }
        assert!(worst < 1e-6, "max error {worst}");
    }

    #[test]
    fn gemm_matches_a_naive_product() {
        for (rows, k, n) in [(1, 7, 74), (3, 64, 192), (5, 10, 10), (9, 128, 64), (4, 3, 76)] {
            let x: Vec<f32> = (0..rows * k).map(|i| (i as f32 * 0.37).sin()).collect();
            let w: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
            let mut y = vec![1f32; rows * n];
            gemm_acc(&x, k, &w, n, &mut y);
            for r in 0..rows {
                for c in 0..n {
                    let e: f32 = 1.0 + (0..k).map(|i| x[r * k + i] * w[i * n + c]).sum::<f32>();
                    assert!((y[r * n + c] - e).abs() < 1e-4, "{rows}×{k}×{n} at {r},{c}");
                }
            }
        }
    }
}
