//! Read-outs of the true state from a latent (the `probe` command): whether an encoder's latent
//! holds what planning needs, scored on held-out episodes.
//!
//! Rows are frames, each tagged with its episode. Episodes, never frames, are split: a frame's
//! neighbours in time are nearly the same frame, so a split by frame would let k-NN copy the
//! answer. Of the distinct episode indices, in ascending order, every [`HOLD_OUT_EVERY`]-th is
//! held out and the rest are the fit split. Features are standardised by the fit split's mean
//! and standard deviation (a feature constant on it becomes 0). Two read-outs are fitted on the
//! fit split:
//!
//! - ridge regression with an intercept, minimising mean squared error + λ‖w‖² on the
//!   standardised features (the normal equations solved in f64 by Cholesky). λ is chosen per
//!   target from [`RIDGE_GRID`] by the squared error on every [`VALIDATE_EVERY`]-th fit episode
//!   after fitting the other fit episodes, then the read-out is refitted on the whole fit split;
//! - k-nearest-neighbour regression: the mean target of the [`KNN_K`] fit rows nearest in
//!   Euclidean distance on the standardised features (brute force; the fit rows are thinned to
//!   every s-th when `fit rows · held-out rows · dim` would pass [`KNN_BUDGET`]).
//!
//! Each is scored by R² = 1 − SS_res / SS_tot on the held-out rows, SS_tot taken about the
//! held-out targets' own mean: predicting the fit split's mean scores at most 0, and R² can be
//! negative. A target constant on the held-out rows has no R² (`None`).

use serde::Serialize;

use crate::env::dataset::Policy;
use crate::env::render::rgba_to_rgb;
use crate::env::{make, rng, EnvKind, Environment};
use crate::model::WorldModel;
use crate::{Error, Result};

/// Every this-many-th episode (in ascending order of index) is held out.
pub const HOLD_OUT_EVERY: usize = 5;
/// Every this-many-th fit episode validates the ridge penalty.
pub const VALIDATE_EVERY: usize = 4;
/// Fewest distinct episodes that leave a held-out, a validation and a fitting episode.
pub const MIN_EPISODES: usize = HOLD_OUT_EVERY;
/// Ridge penalties tried (per target), on standardised features and the mean squared error.
pub const RIDGE_GRID: [f64; 10] = [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1000.0];
/// Neighbours averaged by the k-NN read-out.
pub const KNN_K: usize = 5;
/// Most multiply-adds the k-NN read-out spends on distances (fit rows · held-out rows · dim).
pub const KNN_BUDGET: usize = 1_000_000_000;
/// Env steps between the frames taken from a probe episode (the shipped models' frameskip).
pub const FRAME_STRIDE: usize = 5;
/// Salt of the probe's episodes: disjoint from gen-data's unsalted seeds and from the other
/// held-out sets.
pub const PROBE_SALT: u64 = 0x7072_6f62_6521_2121;

// ── Targets ──

/// One probe target: a state component, or the sine or cosine of an angle in the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Target {
    State(usize),
    Sin(usize),
    Cos(usize),
}

/// The targets of `kind`, with their names.
fn target_spec(kind: EnvKind) -> &'static [(&'static str, Target)] {
    use Target::*;
    match kind {
        EnvKind::Pusht => &[
            ("block_x", State(2)),
            ("block_y", State(3)),
            ("sin_angle", Sin(4)),
            ("cos_angle", Cos(4)),
            ("agent_x", State(0)),
            ("agent_y", State(1)),
        ],
        // Wall's third component, door_y, is no target: every reset puts the door at
        // `wall::DOOR_Y`, so it never varies in the data.
        EnvKind::Wall => &[("x", State(0)), ("y", State(1))],
        EnvKind::Umaze | EnvKind::Medium | EnvKind::Teleport => {
            &[("x", State(0)), ("y", State(1)), ("vx", State(2)), ("vy", State(3))]
        }
    }
}

/// Names of the probe's targets for `kind`: PushT's block x, y, the sine and cosine of its angle
/// and the pusher's x, y; Wall's agent x, y; the mazes' x, y, vx, vy.
pub fn target_names(kind: EnvKind) -> Vec<&'static str> {
    target_spec(kind).iter().map(|(n, _)| *n).collect()
}

/// The probe's targets of one simulator state of `kind` (see [`target_names`]).
pub fn targets(kind: EnvKind, state: &[f32]) -> Vec<f32> {
    target_spec(kind)
        .iter()
        .map(|&(_, t)| match t {
            Target::State(i) => state[i],
            Target::Sin(i) => libm::sinf(state[i]),
            Target::Cos(i) => libm::cosf(state[i]),
        })
        .collect()
}

// ── Held-out frames ──

/// The frames of a probe: simulator states and the episode each comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeSet {
    /// Which environment.
    pub kind: EnvKind,
    /// The states whose frames are encoded.
    pub states: Vec<Vec<f32>>,
    /// The episode of each state.
    pub episodes: Vec<usize>,
}

impl ProbeSet {
    /// `episodes` fresh episodes of `kind`'s paper data (its policy, [`Policy::paper`], and
    /// length, [`EnvKind::episode_steps`]), episode `e` drawn from `derive_seed(seed ^
    /// PROBE_SALT, e)`, every `stride`-th state of each kept (the first included).
    pub fn held_out(kind: EnvKind, seed: u64, episodes: usize, stride: usize) -> Result<ProbeSet> {
        if stride == 0 {
            return Err(Error::InvalidArgument("the frame stride must be at least 1".into()));
        }
        let mut sim = make(kind);
        let policy = Policy::paper(kind);
        let (mut states, mut index) = (Vec::new(), Vec::new());
        for e in 0..episodes {
            let t =
                policy.trajectory(sim.as_mut(), rng::derive_seed(seed ^ PROBE_SALT, e as u64), kind.episode_steps())?;
            for s in t.states.into_iter().step_by(stride) {
                states.push(s);
                index.push(e);
            }
        }
        Ok(ProbeSet { kind, states, episodes: index })
    }

    /// The targets of every state, row after row.
    pub fn targets(&self) -> Vec<f32> {
        self.states.iter().flat_map(|s| targets(self.kind, s)).collect()
    }
}

/// States encoded at a time (a multiple of [`crate::model::ENCODE_BATCH`], so the batches are
/// those of one `encode_rgb` call): bounds the frames held at once.
const ENCODE_CHUNK: usize = 512;

/// Encodes the frames of `states` (rendered by `sim` at the model's image size, with their
/// proprio) and returns the latents row after row and their width: the visual latent alone, or
/// with `full` the whole latent (visual, then the proprio embedding).
pub fn encode(model: &WorldModel, sim: &dyn Environment, states: &[Vec<f32>], full: bool) -> Result<(Vec<f32>, usize)> {
    let (size, dim) = (model.cfg.image_size, if full { model.cfg.latent_dim } else { model.cfg.visual_dim() });
    let mut out = Vec::with_capacity(states.len() * dim);
    for chunk in states.chunks(ENCODE_CHUNK) {
        let rgb: Vec<u8> = chunk.iter().flat_map(|s| rgba_to_rgb(&sim.render_state(s, size))).collect();
        let z = model.encode_rgb(&rgb, &model.proprio_of(chunk), chunk.len())?;
        out.extend(z.narrow(1, 0, dim)?.flatten_all()?.to_vec1::<f32>()?);
    }
    Ok((out, dim))
}

/// Probes `model`'s latent (visual alone, or with `full` the whole) on `set`.
pub fn probe_model(model: &WorldModel, set: &ProbeSet, full: bool) -> Result<Probe> {
    if model.cfg.env != set.kind {
        return Err(Error::InvalidArgument(format!("the model was trained on {}, not {}", model.cfg.env, set.kind)));
    }
    let (features, dim) = encode(model, make(set.kind).as_ref(), &set.states, full)?;
    probe(&features, dim, &set.targets(), &target_names(set.kind), &set.episodes)
}

// ── Read-outs ──

/// R² of each read-out on each target, on the held-out episodes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Probe {
    /// Target names, in the order of the scores.
    pub targets: Vec<String>,
    /// Ridge regression's R² per target (None: the target is constant on the held-out rows).
    pub ridge: Vec<Option<f64>>,
    /// k-NN regression's R² per target.
    pub knn: Vec<Option<f64>>,
    /// The ridge penalty chosen per target.
    pub ridge_lambda: Vec<f64>,
    /// Feature width.
    pub dim: usize,
    /// Rows in the fit split.
    pub fit_rows: usize,
    /// Rows in the held-out split.
    pub held_rows: usize,
    /// Episodes in the fit split.
    pub fit_episodes: usize,
    /// Episodes held out.
    pub held_episodes: usize,
    /// Fit rows the k-NN read-out searched (all, unless thinned to stay within [`KNN_BUDGET`]).
    pub knn_fit_rows: usize,
}

/// Fits ridge and k-NN read-outs of `targets` (`n` rows of `names.len()` values) from `features`
/// (`n` rows of `dim` values) on the fit episodes and scores them on the held-out ones (see the
/// module's doc); `episodes` gives each row's episode.
pub fn probe(features: &[f32], dim: usize, targets: &[f32], names: &[&str], episodes: &[usize]) -> Result<Probe> {
    let (n, k) = (episodes.len(), names.len());
    let bad = |m: String| Err(Error::InvalidArgument(m));
    if dim == 0 || k == 0 {
        return bad(format!("a probe needs at least one feature and one target, got {dim} and {k}"));
    }
    if features.len() != n * dim {
        return bad(format!("expected {n} rows of {dim} features = {} values, got {}", n * dim, features.len()));
    }
    if targets.len() != n * k {
        return bad(format!("expected {n} rows of {k} targets = {} values, got {}", n * k, targets.len()));
    }
    if features.iter().chain(targets).any(|v| !v.is_finite()) {
        return bad("features and targets must be finite".into());
    }
    let mut ids = episodes.to_vec();
    ids.sort_unstable();
    ids.dedup();
    if ids.len() < MIN_EPISODES {
        return bad(format!("a probe needs at least {MIN_EPISODES} episodes to split, got {}", ids.len()));
    }
    // The position of each row's episode among the distinct ones decides its split.
    let rank = |e: usize| ids.binary_search(&e).unwrap_or(0);
    let held_ep = |r: usize| r % HOLD_OUT_EVERY == HOLD_OUT_EVERY - 1;
    let (mut fit, mut held, mut train, mut val) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (i, &e) in episodes.iter().enumerate() {
        let r = rank(e);
        if held_ep(r) {
            held.push(i);
        } else {
            fit.push(i);
            // Position among the fit episodes: r minus the held-out episodes before it.
            let f = r - r / HOLD_OUT_EVERY;
            if f % VALIDATE_EVERY == VALIDATE_EVERY - 1 {
                val.push(i);
            } else {
                train.push(i);
            }
        }
    }
    let x = standardise(features, dim, &fit);
    let y: Vec<f64> = targets.iter().map(|&v| f64::from(v)).collect();

    // Ridge: λ per target by validation, then refitted on the whole fit split.
    let inner = Gram::new(&x, dim, &y, k, &train);
    let mut best = vec![(f64::INFINITY, RIDGE_GRID[0]); k];
    for &lambda in &RIDGE_GRID {
        let fitted = inner.solve(lambda)?;
        let sse = sse_rows(&y, k, &val, &fitted.predict(&x, &val));
        for (b, s) in best.iter_mut().zip(sse) {
            if s < b.0 {
                *b = (s, lambda);
            }
        }
    }
    let ridge_lambda: Vec<f64> = best.iter().map(|b| b.1).collect();
    let whole = Gram::new(&x, dim, &y, k, &fit);
    let mut ridge_pred = vec![0.0; held.len() * k];
    for &lambda in &RIDGE_GRID {
        if !ridge_lambda.contains(&lambda) {
            continue;
        }
        let p = whole.solve(lambda)?.predict(&x, &held);
        for (t, _) in ridge_lambda.iter().enumerate().filter(|&(_, &l)| l == lambda) {
            for h in 0..held.len() {
                ridge_pred[h * k + t] = p[h * k + t];
            }
        }
    }

    // k-NN, the fit rows thinned if the distances would pass the budget.
    let cost = fit.len() * held.len() * dim;
    let step = cost.div_ceil(KNN_BUDGET).max(1);
    let searched: Vec<usize> = fit.iter().step_by(step).copied().collect();
    let knn_pred = knn(&x, dim, &y, k, &searched, &held);

    Ok(Probe {
        targets: names.iter().map(|s| s.to_string()).collect(),
        ridge: r2(&y, k, &held, &ridge_pred),
        knn: r2(&y, k, &held, &knn_pred),
        ridge_lambda,
        dim,
        fit_rows: fit.len(),
        held_rows: held.len(),
        fit_episodes: ids.len() - ids.len() / HOLD_OUT_EVERY,
        held_episodes: ids.len() / HOLD_OUT_EVERY,
        knn_fit_rows: searched.len(),
    })
}

/// Every row of `features` standardised by the mean and standard deviation of the `fit` rows
/// (a feature constant on them becomes 0), in f64.
fn standardise(features: &[f32], dim: usize, fit: &[usize]) -> Vec<f64> {
    let m = fit.len().max(1) as f64;
    let mut mean = vec![0.0f64; dim];
    for &i in fit {
        for (mu, &v) in mean.iter_mut().zip(&features[i * dim..(i + 1) * dim]) {
            *mu += f64::from(v) / m;
        }
    }
    let mut var = vec![0.0f64; dim];
    for &i in fit {
        for ((s, &v), mu) in var.iter_mut().zip(&features[i * dim..(i + 1) * dim]).zip(&mean) {
            *s += (f64::from(v) - mu).powi(2) / m;
        }
    }
    let scale: Vec<f64> = var
        .iter()
        .zip(&mean)
        .map(|(v, mu)| if v.sqrt() > 1e-9 * (1.0 + mu.abs()) { 1.0 / v.sqrt() } else { 0.0 })
        .collect();
    features.iter().enumerate().map(|(j, &v)| (f64::from(v) - mean[j % dim]) * scale[j % dim]).collect()
}

/// The centred normal equations of a set of rows: G = XᵀX / m and B = XᵀY / m about the rows'
/// means.
struct Gram {
    g: nalgebra::DMatrix<f64>,
    b: nalgebra::DMatrix<f64>,
    mean_x: Vec<f64>,
    mean_y: Vec<f64>,
}

/// A fitted linear read-out: `ŷ = mean_y + (x − mean_x) · w`.
struct Linear {
    w: nalgebra::DMatrix<f64>,
    mean_x: Vec<f64>,
    mean_y: Vec<f64>,
}

impl Gram {
    fn new(x: &[f64], d: usize, y: &[f64], k: usize, rows: &[usize]) -> Gram {
        let m = rows.len().max(1) as f64;
        let mut mean_x = vec![0.0; d];
        let mut mean_y = vec![0.0; k];
        for &i in rows {
            mean_x.iter_mut().zip(&x[i * d..(i + 1) * d]).for_each(|(a, v)| *a += v / m);
            mean_y.iter_mut().zip(&y[i * k..(i + 1) * k]).for_each(|(a, v)| *a += v / m);
        }
        let mut g = nalgebra::DMatrix::<f64>::zeros(d, d);
        let mut b = nalgebra::DMatrix::<f64>::zeros(d, k);
        let mut xc = vec![0.0; d];
        for &i in rows {
            xc.iter_mut().zip(&x[i * d..(i + 1) * d]).zip(&mean_x).for_each(|((c, v), mu)| *c = v - mu);
            for a in 0..d {
                for c in a..d {
                    g[(a, c)] += xc[a] * xc[c] / m;
                }
                for t in 0..k {
                    b[(a, t)] += xc[a] * (y[i * k + t] - mean_y[t]) / m;
                }
            }
        }
        for a in 0..d {
            for c in 0..a {
                g[(a, c)] = g[(c, a)];
            }
        }
        Gram { g, b, mean_x, mean_y }
    }

    /// The ridge read-out of penalty `lambda`: solves (G + λI) w = B.
    fn solve(&self, lambda: f64) -> Result<Linear> {
        let d = self.g.nrows();
        let a = &self.g + nalgebra::DMatrix::<f64>::identity(d, d) * lambda;
        let chol = a.cholesky().ok_or_else(|| {
            Error::InvalidArgument(format!("the ridge system with λ = {lambda} is not positive definite"))
        })?;
        Ok(Linear { w: chol.solve(&self.b), mean_x: self.mean_x.clone(), mean_y: self.mean_y.clone() })
    }
}

impl Linear {
    /// Predictions for `rows` of `x`, row after row.
    fn predict(&self, x: &[f64], rows: &[usize]) -> Vec<f64> {
        let (d, k) = (self.w.nrows(), self.w.ncols());
        let mut out = Vec::with_capacity(rows.len() * k);
        for &i in rows {
            let xi = &x[i * d..(i + 1) * d];
            for t in 0..k {
                let dot: f64 =
                    xi.iter().zip(&self.mean_x).enumerate().map(|(a, (v, mu))| (v - mu) * self.w[(a, t)]).sum();
                out.push(self.mean_y[t] + dot);
            }
        }
        out
    }
}

/// Squared error per target of predictions for the rows whose targets `y` are scored; `pred`
/// and `rows` in the same order.
fn sse_rows(y: &[f64], k: usize, rows: &[usize], pred: &[f64]) -> Vec<f64> {
    let mut s = vec![0.0; k];
    for (h, &i) in rows.iter().enumerate() {
        for t in 0..k {
            s[t] += (y[i * k + t] - pred[h * k + t]).powi(2);
        }
    }
    s
}

/// The k-NN read-out: for each of `query`'s rows, the mean target of the [`KNN_K`] rows of
/// `pool` nearest to it (ties broken by row order).
fn knn(x: &[f64], d: usize, y: &[f64], k: usize, pool: &[usize], query: &[usize]) -> Vec<f64> {
    let nn = KNN_K.min(pool.len());
    let mut out = Vec::with_capacity(query.len() * k);
    let mut dist: Vec<(f64, usize)> = Vec::with_capacity(pool.len());
    for &q in query {
        let xq = &x[q * d..(q + 1) * d];
        dist.clear();
        dist.extend(pool.iter().map(|&p| {
            let s: f64 = x[p * d..(p + 1) * d].iter().zip(xq).map(|(a, b)| (a - b) * (a - b)).sum();
            (s, p)
        }));
        let cmp = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        if nn < dist.len() {
            dist.select_nth_unstable_by(nn - 1, cmp);
        }
        for t in 0..k {
            out.push(dist[..nn].iter().map(|&(_, p)| y[p * k + t]).sum::<f64>() / nn as f64);
        }
    }
    out
}

/// R² per target of predictions for `rows` (SS_tot about the rows' own mean; None for a target
/// constant on them).
fn r2(y: &[f64], k: usize, rows: &[usize], pred: &[f64]) -> Vec<Option<f64>> {
    let m = rows.len() as f64;
    let res = sse_rows(y, k, rows, pred);
    (0..k)
        .map(|t| {
            let mean = rows.iter().map(|&i| y[i * k + t]).sum::<f64>() / m;
            let tot: f64 = rows.iter().map(|&i| (y[i * k + t] - mean).powi(2)).sum();
            (tot > 1e-12 * m * (1.0 + mean * mean)).then(|| 1.0 - res[t] / tot)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fixed, well-conditioned mixing of `k` values into `d ≥ k` features.
    fn mix(rows: &[f32], k: usize, d: usize) -> Vec<f32> {
        rows.chunks_exact(k)
            .flat_map(|r| {
                (0..d).map(move |j| {
                    r.iter().enumerate().map(|(i, v)| v * if i == j % k { 3.0 } else { 0.1 * (i + j) as f32 }).sum()
                })
            })
            .collect()
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_latent_that_is_the_state_itself_scores_near_one() -> Result<()> {
        for (kind, episodes) in [(EnvKind::Pusht, 40), (EnvKind::Umaze, 40), (EnvKind::Wall, 60)] {
            let set = ProbeSet::held_out(kind, 0, episodes, FRAME_STRIDE)?;
            let (y, names) = (set.targets(), target_names(kind));
            let k = names.len();
            // Ridge is blind to an invertible linear map of the features; k-NN is not (mixed,
            // PushT's pixel coordinates drown its angle's sine and cosine), so it is held to the
            // targets themselves.
            for (what, x, d) in [("targets", y.clone(), k), ("mixed targets", mix(&y, k, 2 * k), 2 * k)] {
                let p = probe(&x, d, &y, &names, &set.episodes)?;
                for (t, name) in names.iter().enumerate() {
                    let (ridge, knn) = (p.ridge[t].expect("varies"), p.knn[t].expect("varies"));
                    assert!(ridge >= 0.99, "{kind} {what}: ridge R² of {name} is {ridge}");
                    assert!(what != "targets" || knn >= 0.8, "{kind} {what}: k-NN R² of {name} is {knn}");
                }
                assert_eq!((p.held_episodes, p.fit_episodes), (episodes / 5, episodes - episodes / 5));
                assert_eq!(p.fit_rows + p.held_rows, set.states.len());
            }
        }
        Ok(())
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_constant_latent_scores_nothing() -> Result<()> {
        let set = ProbeSet::held_out(EnvKind::Pusht, 1, 30, FRAME_STRIDE)?;
        let names = target_names(EnvKind::Pusht);
        let x = vec![0.7f32; set.states.len() * 8];
        let p = probe(&x, 8, &set.targets(), &names, &set.episodes)?;
        for (t, name) in names.iter().enumerate() {
            let (ridge, knn) = (p.ridge[t].expect("varies"), p.knn[t].expect("varies"));
            assert!(ridge <= 0.05, "ridge R² of {name} is {ridge}");
            assert!(knn <= 0.05, "k-NN R² of {name} is {knn}");
        }
        Ok(())
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn a_target_the_latent_lacks_scores_nothing_and_a_constant_one_has_no_score() -> Result<()> {
        // Features: x alone. Targets: x, a value independent of it, and a constant.
        let episodes: Vec<usize> = (0..400).map(|i| i / 10).collect();
        let mut r = rng::rng(7);
        let x: Vec<f32> = (0..400).map(|_| rng::uniform(&mut r, -1.0, 1.0)).collect();
        let y: Vec<f32> = x.iter().flat_map(|&v| [v, rng::uniform(&mut r, -1.0, 1.0), 2.0]).collect();
        let p = probe(&x, 1, &y, &["x", "noise", "constant"], &episodes)?;
        assert!(p.ridge[0].unwrap() > 0.999 && p.knn[0].unwrap() > 0.99, "{p:?}");
        assert!(p.ridge[1].unwrap() < 0.05 && p.knn[1].unwrap() < 0.05, "{p:?}");
        assert_eq!((p.ridge[2], p.knn[2]), (None, None));
        Ok(())
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn bad_input_is_an_error_not_a_panic() {
        let eps: Vec<usize> = (0..20).map(|i| i / 2).collect();
        let (x, y) = (vec![0.5f32; 40], vec![1.0f32; 20]);
        let refused = |x: &[f32], d: usize, y: &[f32], eps: &[usize]| match probe(x, d, y, &["t"], eps) {
            Err(Error::InvalidArgument(m)) => m,
            other => panic!("expected an invalid argument, got {other:?}"),
        };
        assert!(refused(&x[..39], 2, &y, &eps).contains("features"));
        assert!(refused(&x, 2, &y[..19], &eps).contains("targets"));
        assert!(refused(&x, 0, &y, &eps).contains("at least one feature"));
        assert!(refused(&x[..8], 2, &y[..4], &[0, 1, 2, 3]).contains("at least 5 episodes"));
        let mut nan = x.clone();
        nan[3] = f32::NAN;
        assert!(refused(&nan, 2, &y, &eps).contains("finite"));
        assert!(probe(&x, 2, &y, &[], &eps).is_err());
        assert!(ProbeSet::held_out(EnvKind::Wall, 0, 1, 0).is_err());
    }

    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
    #[cfg_attr(not(target_arch = "wasm32"), test)]
    fn targets_are_named_after_the_state_components_they_read() {
        for kind in EnvKind::ALL {
            let names = make(kind).state_names();
            for &(name, t) in target_spec(kind) {
                match t {
                    Target::State(i) => assert_eq!(name, names[i], "{kind}"),
                    Target::Sin(i) | Target::Cos(i) => assert!(names[i].ends_with("angle"), "{kind}: {name}"),
                }
            }
        }
        let t = targets(EnvKind::Pusht, &[1.0, 2.0, 3.0, 4.0, std::f32::consts::FRAC_PI_2, 6.0, 7.0]);
        assert_eq!(t.len(), 6);
        assert_eq!((t[0], t[1], t[4], t[5]), (3.0, 4.0, 1.0, 2.0));
        assert!((t[2] - 1.0).abs() < 1e-6 && t[3].abs() < 1e-6);
    }
}
