//! One episode in the true simulator, planned by a world model, to its end: open loop (one plan,
//! executed whole, the final state judged) or receding horizon ([`mpc`]: the evaluation's closed
//! loop, which plans in the model and steps the env with the plan's first chunk). What the CLI's
//! `eval` counts and what the page shows are these episodes, from the same code.

use candle_core::{Device, Tensor};
use serde::Serialize;

use super::sim::{execute, observe, raw_actions};
use super::Mode;
use crate::env::{Environment, StartGoal};
use crate::model::WorldModel;
use crate::plan::{Bounds, Dynamics, Plan, Planner};
use crate::{Error, Result};

/// How an episode went.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Episode {
    /// States visited (start first).
    pub states: Vec<Vec<f32>>,
    /// Raw actions executed.
    pub actions: Vec<[f32; 2]>,
    /// The simulator's judgement, as the mode makes it: open loop, of the final state; MPC, of
    /// the state at the end of an executed chunk (the episode stops there) or of the start.
    pub success: bool,
    /// The first visited state the simulator judges at the goal (mid-chunk included), if any:
    /// where a picture of the episode can mark the goal reached.
    pub first_success: Option<usize>,
    /// The plans that ran: open loop, the one plan; MPC, one per replan, of which the first
    /// chunk was executed.
    pub plans: Vec<Plan>,
    /// Planning time, summed (ms; plans batched over episodes share a batch's time equally).
    pub plan_ms: f64,
}

impl Episode {
    /// An episode at `start`, with nothing executed yet.
    pub(super) fn at(start: Vec<f32>, success: bool) -> Episode {
        Episode {
            states: vec![start],
            actions: Vec::new(),
            success,
            first_success: None,
            plans: Vec::new(),
            plan_ms: 0.0,
        }
    }

    /// Replans made (MPC; 1 open loop).
    pub fn replans(&self) -> usize {
        self.plans.len()
    }

    /// Sets [`first_success`](Episode::first_success) from the states visited.
    fn judge_visits(&mut self, env: &dyn Environment, goal: &[f32]) {
        self.first_success = self.states.iter().position(|s| env.is_success(s, goal));
    }
}

/// Refuses a batch without one simulator per pair, or an empty one.
fn check_batch(envs: &[Box<dyn Environment>], pairs: &[StartGoal]) -> Result<()> {
    if envs.len() != pairs.len() || envs.is_empty() {
        return Err(Error::InvalidArgument("need one env per start/goal pair, and at least one".into()));
    }
    Ok(())
}

/// Runs one episode per start/goal pair, batched: `envs` holds a simulator per episode (of the
/// model's env), `dynamics` is the model's rollout as the planner runs it (the fused
/// [`FastRollout`](crate::plan::fast::FastRollout), built once by the caller), the planner's
/// objective as it is (the evaluation's MPC plans with each env's own,
/// [`Cost::mpc_for`](crate::plan::Cost::mpc_for)); MPC (warm-started) and MPC cold make at most
/// `budget` replans.
pub fn episodes(
    model: &WorldModel,
    dynamics: &dyn Dynamics,
    envs: &mut [Box<dyn Environment>],
    pairs: &[StartGoal],
    planner: &Planner,
    mode: Mode,
    budget: usize,
) -> Result<Vec<Episode>> {
    match mode {
        Mode::OpenLoop => {
            check_batch(envs, pairs)?;
            let (z0, zg) = pair_latents(model, envs[0].as_ref(), pairs)?;
            open_loop(model, dynamics, envs, pairs, (&z0, &zg), planner)
        }
        Mode::Mpc | Mode::MpcCold => mpc(model, dynamics, envs, pairs, planner, budget, mode == Mode::Mpc),
    }
}

/// The pairs' start and goal latents, `[n, D]` each ([`observe`] in `env`'s renderer).
pub(super) fn pair_latents(model: &WorldModel, env: &dyn Environment, pairs: &[StartGoal]) -> Result<(Tensor, Tensor)> {
    let of = |f: fn(&StartGoal) -> &[f32]| observe(model, env, &pairs.iter().map(f).collect::<Vec<_>>());
    Ok((of(|p| &p.start)?, of(|p| &p.goal)?))
}

/// One plan per pair from the pairs' latents `(starts, goals)` (`[n, D]` each, as
/// [`observe`] gives them), all in one batch, each executed whole in its simulator.
pub(super) fn open_loop(
    model: &WorldModel,
    dynamics: &dyn Dynamics,
    envs: &mut [Box<dyn Environment>],
    pairs: &[StartGoal],
    (z0, zg): (&Tensor, &Tensor),
    planner: &Planner,
) -> Result<Vec<Episode>> {
    check_batch(envs, pairs)?;
    let bounds = Bounds::for_model(model, &envs[0].action_space());
    let plans = planner.plan(dynamics, z0, zg, &bounds)?;
    let share = plans.ms / pairs.len() as f64;
    let mut eps = Vec::with_capacity(pairs.len());
    for ((p, env), pair) in plans.plans.into_iter().zip(envs.iter_mut()).zip(pairs) {
        let actions = raw_actions(model, &p.chunks);
        let states = execute(env.as_mut(), &pair.start, &actions)?;
        let success = states.last().is_some_and(|s| env.is_success(s, &pair.goal));
        let mut e = Episode { states, actions, success, first_success: None, plans: vec![p], plan_ms: share };
        e.judge_visits(env.as_ref(), &pair.goal);
        eps.push(e);
    }
    Ok(eps)
}

/// Receding-horizon control, batched over episodes: every model step, each unfinished episode
/// replans from its current observation, executes the first chunk, and stops once the simulator
/// judges the state at the end of that chunk to be at the goal (as the paper's evaluator does: a
/// goal passed through mid-chunk does not count); at most `budget` replans (`budget · frameskip`
/// env steps). An episode whose start already meets the goal makes no plan.
/// With `warm_start` (the paper's code's MPC) every replan starts from the episode's previous
/// plan without the chunk just executed, the zero action appended; without it, from the zero
/// action. Iterates, if the planner records them, are kept for the first replan's plan only
/// (the plan from the start). The planner's [`Cost`](crate::plan::Cost) is resolved per replan
/// ([`Cost::at_replan`](crate::plan::Cost::at_replan): PushT's staged objective). A budget
/// outside 1..=200 is an error.
pub fn mpc(
    model: &WorldModel,
    dynamics: &dyn Dynamics,
    envs: &mut [Box<dyn Environment>],
    pairs: &[StartGoal],
    planner: &Planner,
    budget: usize,
    warm_start: bool,
) -> Result<Vec<Episode>> {
    check_batch(envs, pairs)?;
    if !(1..=200).contains(&budget) {
        return Err(Error::InvalidArgument(format!("the MPC budget must be 1..=200 replans, got {budget}")));
    }
    let bounds = Bounds::for_model(model, &envs[0].action_space());
    let goal_refs: Vec<&[f32]> = pairs.iter().map(|p| p.goal.as_slice()).collect();
    let zg_all = observe(model, envs[0].as_ref(), &goal_refs)?;
    let mut eps: Vec<Episode> = Vec::with_capacity(pairs.len());
    for (env, pair) in envs.iter_mut().zip(pairs) {
        env.set_state(&pair.start)?;
        let start = env.state();
        let success = env.is_success(&start, &pair.goal);
        eps.push(Episode::at(start, success));
    }
    // One chunk: frameskip actions. With `warm_start`, each episode's next initial plan (an
    // episode still live at a replan was live at the one before, so after the first replan every
    // live episode has one).
    let c = bounds.zero.len();
    let mut next: Vec<Vec<f32>> = vec![Vec::new(); eps.len()];
    for replan in 0..budget {
        let live: Vec<usize> = (0..eps.len()).filter(|&i| !eps[i].success).collect();
        if live.is_empty() {
            break;
        }
        let cur: Vec<&[f32]> = live.iter().map(|&i| eps[i].states.last().map(Vec::as_slice).unwrap_or(&[])).collect();
        let z0 = observe(model, envs[0].as_ref(), &cur)?;
        let idx = Tensor::from_vec(live.iter().map(|&i| i as u32).collect::<Vec<_>>(), live.len(), &Device::Cpu)?;
        let zg = zg_all.index_select(&idx, 0)?;
        let init: Option<Vec<f32>> =
            (warm_start && replan > 0).then(|| live.iter().flat_map(|&i| next[i].iter().copied()).collect());
        // Iterates, when recorded, of the first replan only: the plan from the start.
        let planner = if replan == 0 { planner.clone() } else { planner.unrecorded() };
        let planner = planner.with_cost(planner.objective().0.at_replan(replan, planner.horizon()));
        let plans = planner.plan_from(dynamics, &z0, &zg, &bounds, init.as_deref())?;
        let share = plans.ms / live.len() as f64;
        for (p, &i) in plans.plans.into_iter().zip(&live) {
            if warm_start {
                next[i] = p.chunks[c..].iter().chain(&bounds.zero).copied().collect();
            }
            let e = &mut eps[i];
            e.plan_ms += share;
            for a in raw_actions(model, &p.chunks[..c]) {
                e.states.push(envs[i].step(a)?.state);
                e.actions.push(a);
            }
            e.plans.push(p);
            e.success = e.states.last().is_some_and(|st| envs[i].is_success(st, &pairs[i].goal));
        }
    }
    for ((e, env), pair) in eps.iter_mut().zip(envs.iter()).zip(pairs) {
        e.judge_visits(env.as_ref(), &pair.goal);
    }
    Ok(eps)
}
