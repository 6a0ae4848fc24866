//! One episode in the true simulator, planned by a world model, to its end: open loop (one plan,
//! executed whole, the final state judged) or receding horizon ([`mpc`]: the evaluation's closed
//! loop, which plans in the model and steps the env with the plan's first chunk). What the CLI's
//! `eval` counts and what the page shows are these episodes, from the same code.

use candle_core::{Device, Tensor};
use serde::Serialize;

use super::sim::{execute, observe, raw_actions};
use super::Mode;
use crate::env::Environment;
use crate::model::WorldModel;
use crate::plan::{fast, Bounds, Plan, Planner};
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

/// Runs one episode per start/goal pair, batched: `envs` holds a simulator per episode (of the
/// model's env), the planner's objective as it is (the evaluation's MPC plans with each env's
/// own, [`Cost::mpc_for`](crate::plan::Cost::mpc_for)); MPC (warm-started) and MPC cold make at
/// most `budget` replans.
pub fn episodes(
    model: &WorldModel,
    envs: &mut [Box<dyn Environment>],
    starts: &[Vec<f32>],
    goals: &[Vec<f32>],
    planner: &Planner,
    mode: Mode,
    budget: usize,
) -> Result<Vec<Episode>> {
    if envs.len() != starts.len() || starts.len() != goals.len() || envs.is_empty() {
        return Err(Error::InvalidArgument("need one env, start and goal per episode".into()));
    }
    let mut eps = match mode {
        Mode::OpenLoop => open_loop(model, envs, starts, goals, planner)?,
        Mode::Mpc | Mode::MpcCold => mpc(model, envs, starts, goals, planner, budget, mode == Mode::Mpc)?,
    };
    for ((e, env), goal) in eps.iter_mut().zip(envs.iter()).zip(goals) {
        e.judge_visits(env.as_ref(), goal);
    }
    Ok(eps)
}

/// One plan per pair, all in one batch, each executed whole in its simulator.
fn open_loop(
    model: &WorldModel,
    envs: &mut [Box<dyn Environment>],
    starts: &[Vec<f32>],
    goals: &[Vec<f32>],
    planner: &Planner,
) -> Result<Vec<Episode>> {
    let z0 = observe(model, envs[0].as_ref(), &super::refs(starts))?;
    let zg = observe(model, envs[0].as_ref(), &super::refs(goals))?;
    let bounds = Bounds::for_model(model, &envs[0].action_space());
    let dynamics = fast::FastRollout::new(model)?;
    let plans = planner.plan(&dynamics, &z0, &zg, &bounds)?;
    let share = plans.ms / starts.len() as f64;
    let mut eps = Vec::with_capacity(starts.len());
    for (i, p) in plans.plans.into_iter().enumerate() {
        let actions = raw_actions(model, &p.chunks);
        let states = execute(envs[i].as_mut(), &starts[i], &actions)?;
        let success = states.last().is_some_and(|s| envs[i].is_success(s, &goals[i]));
        eps.push(Episode { states, actions, success, first_success: None, plans: vec![p], plan_ms: share });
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
/// action. The planner's [`Cost`](crate::plan::Cost) is resolved per replan ([`Cost::at_replan`](crate::plan::Cost::at_replan): PushT's staged
/// objective). A budget outside 1..=200 is an error.
pub fn mpc(
    model: &WorldModel,
    envs: &mut [Box<dyn Environment>],
    starts: &[Vec<f32>],
    goals: &[Vec<f32>],
    planner: &Planner,
    budget: usize,
    warm_start: bool,
) -> Result<Vec<Episode>> {
    if envs.len() != starts.len() || starts.len() != goals.len() || envs.is_empty() {
        return Err(Error::InvalidArgument("need one env, start and goal per episode".into()));
    }
    if !(1..=200).contains(&budget) {
        return Err(Error::InvalidArgument(format!("the MPC budget must be 1..=200 replans, got {budget}")));
    }
    let bounds = Bounds::for_model(model, &envs[0].action_space());
    let dynamics = fast::FastRollout::new(model)?;
    let goal_refs: Vec<&[f32]> = goals.iter().map(Vec::as_slice).collect();
    let zg_all = observe(model, envs[0].as_ref(), &goal_refs)?;
    let mut eps: Vec<Episode> = Vec::with_capacity(starts.len());
    for ((env, s), g) in envs.iter_mut().zip(starts).zip(goals) {
        env.set_state(s)?;
        let start = env.state();
        let success = env.is_success(&start, g);
        eps.push(Episode::at(start, success));
    }
    let c = bounds.zero.len(); // one chunk: frameskip actions
                               // With `warm_start`, each episode's next initial plan (an episode still live at a replan was
                               // live at the one before, so after the first replan every live episode has one).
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
        let planner = planner.with_cost(planner.objective().0.at_replan(replan, planner.horizon()));
        let plans = planner.plan_from(&dynamics, &z0, &zg, &bounds, init.as_deref())?;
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
            e.success = e.states.last().is_some_and(|st| envs[i].is_success(st, &goals[i]));
        }
    }
    Ok(eps)
}
