//! Evaluation: planning success judged by the true simulator on held-out start/goal pairs
//! (`episode`: one episode to its end, open loop or MPC, which the CLI and the page both run;
//! `evaluation`: models over seeds of pairs, what `eval` prints and RESULTS.md holds; `paired`:
//! their intervals and McNemar test; `paper`: the paper's Table 1), latent-distance heatmaps against geodesic distance, the
//! world model's open-loop rollout error, the latent curvature of held-out trajectories, a
//! trajectory's latent path (`latent_path`), probes of what a latent holds (`probe`), and the
//! glue between a model and a simulator (`sim`).

pub mod curvature;
pub mod episode;
pub mod evaluation;
pub mod figure;
pub mod heatmap;
pub mod latent_path;
pub mod paired;
pub mod paper;
pub mod probe;
pub mod rollout;
pub mod sim;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::env::dataset::Policy;
use crate::env::{self, rng, EnvKind, StartGoal};
use crate::model::WorldModel;
use crate::plan::{self, Cost, Planner};
use crate::{Error, Result};

/// Salt of the evaluation pairs (reported numbers): disjoint from gen-data and from the
/// held-out curvature trajectories.
pub const EVAL_SALT: u64 = 0x6576_616c_7061_6972;
/// Salt of the validation pairs (used to choose hyperparameters; never reported as results).
pub const VALIDATION_SALT: u64 = 0x7661_6c69_6461_7465;

/// Open loop or receding horizon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Plan once, execute all `horizon · frameskip` env steps, judge the final state.
    OpenLoop,
    /// Replan every model step and execute the first chunk; stop when the simulator judges the
    /// goal reached; at most [`MPC_BUDGET`] replans. Each replan starts from the previous plan
    /// without the chunk executed, the zero action appended (the paper's code does this: its
    /// MPC hands the unexecuted actions to the next GD plan as its initialisation).
    Mpc,
    /// [`Mode::Mpc`] with every replan started from the zero action (kept to show what the warm
    /// start is worth).
    MpcCold,
}

impl Mode {
    /// Every mode.
    pub const ALL: [Mode; 3] = [Mode::OpenLoop, Mode::Mpc, Mode::MpcCold];

    /// The mode of a [`name`](Mode::name), if it is one.
    pub fn from_name(name: &str) -> Option<Mode> {
        Mode::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The one spelling (CLI, RESULTS.json, the JS API, the page and its links).
    pub fn name(self) -> &'static str {
        match self {
            Mode::OpenLoop => "open-loop",
            Mode::Mpc => "mpc",
            Mode::MpcCold => "mpc-cold",
        }
    }
}

/// Replans an MPC episode may make: 20 model steps = 100 env steps, the paper's code's
/// `max_iter` (`conf/plan_gd_mpc.yaml`).
pub const MPC_BUDGET: usize = 20;

/// How evaluation start/goal pairs are drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairProtocol {
    /// The paper's (`conf/plan_gd.yaml`: `goal_source: dset`, `goal_H: 25`;
    /// `plan.py` `sample_traj_segment_from_dset`): a held-out episode of the data's policy and
    /// length ([`EnvKind::episode_steps`]) at a uniform offset, its [`env::PAIR_STEPS`] actions
    /// replayed; start = the segment's first state, goal = its last. No filter on where the pair
    /// lies and no redraw of pairs whose start already meets the goal.
    #[default]
    Paper,
    /// A harder set: each env's own sampler (Wall's pairs are 25-step walks that pass through
    /// the door; the others' are 25-step walks from a fresh start), and pairs whose start already
    /// meets the goal redrawn.
    Crossing,
}

impl PairProtocol {
    /// CLI spelling.
    pub fn name(self) -> &'static str {
        match self {
            PairProtocol::Paper => "paper",
            PairProtocol::Crossing => "crossing",
        }
    }
}

/// The evaluation start/goal pairs of one seed under the paper's protocol (see
/// [`PairProtocol::Paper`]); `salt` keeps evaluation, validation and training episodes apart.
pub fn pairs(kind: EnvKind, seed: u64, episodes: usize, salt: u64) -> Result<Vec<StartGoal>> {
    pairs_of(PairProtocol::Paper, kind, seed, episodes, salt)
}

/// The evaluation start/goal pairs of one seed (reproducible; the goal is reachable within
/// [`env::PAIR_STEPS`] env steps) under `protocol`.
pub fn pairs_of(
    protocol: PairProtocol,
    kind: EnvKind,
    seed: u64,
    episodes: usize,
    salt: u64,
) -> Result<Vec<StartGoal>> {
    let mut sim = env::make(kind);
    let mut out = Vec::with_capacity(episodes);
    let mut k = 0u64;
    while out.len() < episodes {
        let s = rng::derive_seed(seed ^ salt, k);
        k += 1;
        match protocol {
            PairProtocol::Paper => {
                let len = kind.episode_steps();
                let t = Policy::paper(kind).trajectory(sim.as_mut(), s, len)?;
                let off = rng::index(&mut rng::rng(rng::derive_seed(s, 3)), len - env::PAIR_STEPS + 1);
                let actions = t.actions[off..off + env::PAIR_STEPS].to_vec();
                out.push(StartGoal {
                    start: t.states[off].clone(),
                    goal: t.states[off + env::PAIR_STEPS].clone(),
                    actions,
                });
            }
            PairProtocol::Crossing => {
                let p = sim.sample_start_goal(s)?;
                if !sim.is_success(&p.start, &p.goal) {
                    out.push(p);
                } else if k > 100 * episodes as u64 + 100 {
                    return Err(Error::InvalidArgument(format!("{kind}: cannot draw non-trivial start/goal pairs")));
                }
            }
        }
    }
    Ok(out)
}

/// One model on one seed's pairs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SeedRun {
    /// Seed of the pairs.
    pub seed: u64,
    /// Per-episode success (the simulator's judgement).
    pub success: Vec<bool>,
    /// Per-episode distance of the final agent position to the goal's (world units).
    pub final_distance: Vec<f32>,
    /// Per-episode state the episode ended in (with the pair's goal, what the success test
    /// judged: e.g. PushT's block pose beside its pusher's position).
    pub final_states: Vec<Vec<f32>>,
    /// Per-episode cost the model predicts for the plan it returned (open loop only: an MPC
    /// episode makes many plans). Comparing planners on it separates how well each optimises
    /// the model's objective from how well the model's optimum does in the simulator.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub plan_cost: Vec<f32>,
    /// Per-episode cost the model predicts, under the same objective, for the actions that made
    /// the pair (open loop, for envs whose pairs are cut from a trajectory: the mazes and PushT).
    /// A plan cheaper than this that misses the goal is the model's error, not the optimiser's.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub reference_cost: Vec<f32>,
    /// Per-episode replans made (MPC only; an episode that reached its goal counts the replan
    /// whose chunk got it there, one that did not the whole budget).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub replans: Vec<usize>,
    /// Mean planning time per plan (ms; plans are batched over the episodes, so this is the
    /// batch's time divided by its plans).
    pub plan_ms_mean: f64,
}

impl SeedRun {
    /// Fraction of episodes that succeeded.
    pub fn rate(&self) -> f64 {
        self.success.iter().filter(|&&s| s).count() as f64 / self.success.len().max(1) as f64
    }

    /// Fraction of episodes that reached the goal within `k` replans (MPC; the paper's success
    /// over MPC steps). None without per-episode replans.
    pub fn success_within(&self, k: usize) -> Option<f64> {
        if self.replans.len() != self.success.len() || self.replans.is_empty() {
            return None;
        }
        let n = self.success.iter().zip(&self.replans).filter(|&(&ok, &r)| ok && r <= k).count();
        Some(n as f64 / self.success.len() as f64)
    }

    /// Whose fault the failed episodes are (open loop, with reference costs): `(failures, the
    /// model's, the optimiser's)`. A failure is the model's when the plan it returned is, by the
    /// model's own cost, cheaper than the actions that really made the pair (the optimiser found
    /// what the model asked for; the model was wrong), and the optimiser's when it is not (a
    /// better plan by the model's reckoning existed and was not found). None without reference
    /// costs.
    pub fn failures_by_cause(&self) -> Option<(usize, usize, usize)> {
        if self.reference_cost.is_empty() || self.reference_cost.len() != self.plan_cost.len() {
            return None;
        }
        let (mut failed, mut model) = (0, 0);
        for ((&ok, p), r) in self.success.iter().zip(&self.plan_cost).zip(&self.reference_cost) {
            if !ok {
                failed += 1;
                model += usize::from(p < r);
            }
        }
        Some((failed, model, failed - model))
    }
}

/// Runs one model on `pairs` with a planner and mode, all episodes batched; an MPC episode
/// makes at most `budget` replans ([`MPC_BUDGET`] in reported results).
pub fn run_pairs(
    model: &WorldModel,
    kind: EnvKind,
    pairs: &[StartGoal],
    planner: &Planner,
    mode: Mode,
    budget: usize,
    seed: u64,
) -> Result<SeedRun> {
    if model.cfg.env != kind {
        return Err(Error::InvalidArgument(format!("the model was trained on {}, not {kind}", model.cfg.env)));
    }
    let mut envs: Vec<Box<dyn env::Environment>> = pairs.iter().map(|_| env::make(kind)).collect();
    let fast = plan::fast::FastRollout::new(model)?;
    let (eps, plan_cost, reference_cost, replans) = match mode {
        Mode::OpenLoop => {
            // The pairs' latents once, for the plans and for pricing the pairs' own actions.
            let (z0, zg) = episode::pair_latents(model, envs[0].as_ref(), pairs)?;
            let eps = episode::open_loop(model, &fast, &mut envs, pairs, (&z0, &zg), planner)?;
            let reference_cost = reference_costs(&fast, model, pairs, &z0, &zg, planner)?;
            let plan_cost = eps.iter().flat_map(|e| e.plans.iter().map(|p| p.final_loss)).collect();
            (eps, plan_cost, reference_cost, Vec::new())
        }
        Mode::Mpc | Mode::MpcCold => {
            let planner = planner.with_cost(Cost::mpc_for(kind));
            let eps = episode::episodes(model, &fast, &mut envs, pairs, &planner, mode, budget)?;
            let replans = eps.iter().map(episode::Episode::replans).collect();
            (eps, Vec::new(), Vec::new(), replans)
        }
    };
    // Per plan: open loop one per episode, MPC one per replan.
    let plan_ms = eps.iter().map(|e| e.plan_ms).sum::<f64>()
        / eps.iter().map(episode::Episode::replans).sum::<usize>().max(1) as f64;
    let finals: Vec<Vec<f32>> = eps.iter().map(|e| e.states.last().cloned().unwrap_or_default()).collect();
    let success = eps.iter().map(|e| e.success).collect();
    let goals: Vec<&[f32]> = pairs.iter().map(|p| p.goal.as_slice()).collect();
    let final_distance =
        finals.iter().zip(&goals).map(|(s, g)| ((s[0] - g[0]).powi(2) + (s[1] - g[1]).powi(2)).sqrt()).collect();
    Ok(SeedRun {
        seed,
        success,
        final_distance,
        final_states: finals,
        plan_cost,
        reference_cost,
        replans,
        plan_ms_mean: plan_ms,
    })
}

/// The model's cost, under `planner`'s objective, of the actions that made each pair (empty
/// unless every pair carries exactly the plan's `horizon · frameskip` actions).
pub fn reference_costs(
    dynamics: &dyn plan::Dynamics,
    model: &WorldModel,
    pairs: &[StartGoal],
    z0: &Tensor,
    zg: &Tensor,
    planner: &Planner,
) -> Result<Vec<f32>> {
    let (h, fs) = (planner.horizon(), model.cfg.frameskip);
    if pairs.is_empty() || pairs.iter().any(|p| p.actions.len() != h * fs) {
        return Ok(Vec::new());
    }
    let raw: Vec<f32> = pairs.iter().flat_map(|p| p.actions.iter().flatten().copied()).collect();
    let chunks =
        Tensor::from_vec(model.normalize_actions(&raw), (pairs.len(), h, model.cfg.chunk_dim()), &Device::Cpu)?;
    let (cost, agg_weight) = planner.objective();
    Ok(plan::objective(dynamics, &dynamics.rollout(z0, &chunks)?, zg, cost, agg_weight)?.to_vec1()?)
}

/// Borrows each state as a slice.
pub fn refs(v: &[Vec<f32>]) -> Vec<&[f32]> {
    v.iter().map(Vec::as_slice).collect()
}

/// Mean and (population) standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt())
}

/// Ranks with ties averaged (1-based).
pub(crate) fn ranks(v: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && v[order[j + 1]] == v[order[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = avg;
        }
        i = j + 1;
    }
    r
}

/// Pearson correlation (NaN for fewer than two points or a constant series).
pub fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n < 2 {
        return f64::NAN;
    }
    let (ma, mb) = (a[..n].iter().sum::<f64>() / n as f64, b[..n].iter().sum::<f64>() / n as f64);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (x, y) = (a[i] - ma, b[i] - mb);
        sab += x * y;
        saa += x * x;
        sbb += y * y;
    }
    sab / (saa * sbb).sqrt()
}

/// Spearman rank correlation (Pearson of tie-averaged ranks).
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    pearson(&ranks(a), &ranks(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlations_of_known_series() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((pearson(&a, &[2.0, 4.0, 6.0, 8.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[1.0, 8.0, 27.0, 64.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&a, &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert_eq!(ranks(&[3.0, 1.0, 3.0]), vec![2.5, 1.0, 2.5]);
        assert!(pearson(&[1.0], &[1.0]).is_nan());
    }

    #[test]
    fn failures_are_split_by_whether_the_plan_undercut_the_pairs_own_actions() {
        let run = |plan_cost: Vec<f32>, reference_cost: Vec<f32>| SeedRun {
            seed: 0,
            success: vec![true, false, false, false],
            final_distance: vec![0.0; 4],
            final_states: vec![],
            plan_cost,
            reference_cost,
            replans: vec![],
            plan_ms_mean: 1.0,
        };
        // Episode 0 succeeded (not counted); 1 planned below its reference (the model's error);
        // 2 and 3 did not (ties count as the optimiser's).
        assert_eq!(run(vec![0.5, 0.1, 0.4, 0.2], vec![0.1, 0.3, 0.2, 0.2]).failures_by_cause(), Some((3, 1, 2)));
        assert_eq!(run(vec![0.5, 0.1, 0.4, 0.2], vec![]).failures_by_cause(), None);
        assert_eq!(run(vec![], vec![]).failures_by_cause(), None);
    }

    #[test]
    fn success_within_k_replans_counts_the_episodes_that_got_there_by_then() {
        let run = SeedRun {
            seed: 0,
            success: vec![true, true, false, true],
            final_distance: vec![0.0; 4],
            final_states: vec![],
            plan_cost: vec![],
            reference_cost: vec![],
            replans: vec![1, 3, 20, 20],
            plan_ms_mean: 1.0,
        };
        let within: Vec<Option<f64>> = [0, 1, 2, 3, 19, 20].iter().map(|&k| run.success_within(k)).collect();
        assert_eq!(within, [Some(0.0), Some(0.25), Some(0.25), Some(0.5), Some(0.5), Some(0.75)]);
        assert_eq!(run.success_within(20), Some(run.rate()));
        assert_eq!(SeedRun { replans: vec![], ..run }.success_within(5), None);
    }

    #[test]
    fn pairs_are_reproducible_and_seed_dependent() {
        let a = pairs(EnvKind::Umaze, 0, 3, EVAL_SALT).unwrap();
        assert_eq!(a, pairs(EnvKind::Umaze, 0, 3, EVAL_SALT).unwrap());
        assert_ne!(a, pairs(EnvKind::Umaze, 1, 3, EVAL_SALT).unwrap());
        assert_ne!(a, pairs(EnvKind::Umaze, 0, 3, VALIDATION_SALT).unwrap());
    }
}
