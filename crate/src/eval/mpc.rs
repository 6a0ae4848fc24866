//! Receding-horizon control (MPC) in the true simulator: the evaluation's closed loop, which
//! plans with a [`Planner`] in the model and steps the env with the plan's first chunk.

use candle_core::{Device, Tensor};

use super::episode::Episode;
use super::sim::{observe, raw_actions};
use crate::env::Environment;
use crate::model::WorldModel;
use crate::plan::{fast, Bounds, Planner};
use crate::{Error, Result};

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
