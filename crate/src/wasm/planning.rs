//! `Model`'s planning, bound to JS: one plan, a batch of plans, and an MPC episode.

use serde::Serialize;
use wasm_bindgen::prelude::*;
use web_time::Instant;

use super::args::{floats, length_mismatch, show, whole};
use super::env::Env;
use super::error::{about, err, js, named, ApiError};
use super::model::{plan_options, Model};
use crate::env::{self, check_state_shape, StartGoal};
use crate::eval::episode::{episodes, Episode};
use crate::eval::{Mode, MPC_BUDGET};
use crate::plan::{Bounds, Cost, Plan, PlanOptions};

/// A plan as JS reads it: its raw actions beside the normalised chunks (`plan` and `episode`).
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PlanView {
    actions: Vec<f32>,
    chunks: Vec<f32>,
    losses: Vec<f32>,
    iterates: Vec<Vec<f32>>,
    predicted: Vec<f32>,
    final_loss: f32,
}

/// What `plan` returns: the plan, with its planner's settings and time.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PlanOut {
    planner: &'static str,
    horizon: usize,
    frameskip: usize,
    #[serde(flatten)]
    plan: PlanView,
    ms: f64,
}

/// What `episode` returns.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct EpisodeOut {
    mode: &'static str,
    frameskip: usize,
    states: Vec<f32>,
    actions: Vec<f32>,
    success: bool,
    first_success: i64,
    replans: usize,
    budget: usize,
    plans: Vec<PlanView>,
    plan_ms: f64,
    ms: f64,
}

/// What `mpc` returns.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct MpcOut {
    states: Vec<f32>,
    actions: Vec<f32>,
    success: bool,
    replans: usize,
    budget: usize,
    ms: f64,
}

#[wasm_bindgen]
impl Model {
    /// Plans from `start` to `goal` (states of `env`): `{ planner, horizon, frameskip, actions
    /// (raw env actions, flat [ax, ay, …]), chunks (normalised), losses (per iteration, then the
    /// result's), iterates (raw actions per iteration, if `recordIterates`), predicted (latents,
    /// (horizon + 1) × latentDim), finalLoss, ms }`. Options (all optional): `planner` "gd" |
    /// "cem", `horizon`, `steps`, `lr`, `cost` "terminal" | "weighted" | "staged", `recordIterates`,
    /// `keepBest`, `samples`, `elites`, `iterations`, `initStd`, `seed`.
    pub fn plan(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] start: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goal: JsValue,
        options: JsValue,
    ) -> Result<JsValue, ApiError> {
        let (start, goal) = (floats(&start, "start")?, floats(&goal, "goal")?);
        let opts = plan_options(options)?;
        opts.refuse_mpc_options("plan").map_err(err)?;
        let planner = opts.planner(Cost::Terminal);
        let z = self.pair_latents(env, &start, &goal)?;
        let (z0, zg) = (z.narrow(0, 0, 1).map_err(ApiError::internal)?, z.narrow(0, 1, 1).map_err(ApiError::internal)?);
        let bounds = Bounds::for_model(&self.model, &env.0.action_space());
        let plans = planner.plan(&self.dynamics, &z0, &zg, &bounds).map_err(err)?;
        let p = plans.plans.into_iter().next().ok_or_else(|| ApiError::internal("no plan"))?;
        js(&PlanOut {
            planner: planner.name(),
            horizon: planner.horizon(),
            frameskip: self.model.cfg.frameskip,
            plan: self.view(p),
            ms: plans.ms,
        })
    }

    /// Many independent plans optimised in one batch (episodes, grid cells of a landscape):
    /// `starts` and `goals` are `n` states each, flat (n ≤ 4096). Returns `{ plans: [{ actions,
    /// finalLoss, losses }], ms }` (ms for the whole batch). Options as for `plan` (no
    /// `recordIterates`).
    #[wasm_bindgen(js_name = planBatch)]
    pub fn plan_batch(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] starts: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goals: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] n: JsValue,
        options: JsValue,
    ) -> Result<JsValue, ApiError> {
        let (starts, goals) = (floats(&starts, "starts")?, floats(&goals, "goals")?);
        let n = whole(&n, "n", 1, 4096)?;
        self.check_env(env)?;
        let len = env.0.state_names().len();
        let (bad_starts, bad_goals) = (starts.len() != n * len, goals.len() != n * len);
        if bad_starts || bad_goals {
            let param = match (bad_starts, bad_goals) {
                (true, false) => "starts",
                (false, true) => "goals",
                _ if starts.len() == goals.len() => {
                    length_mismatch(starts.len(), len, "starts, goals", "starts, goals, n")
                }
                _ => "starts, goals",
            };
            return Err(ApiError::new(&format!(
                "{param}: expected 1..=4096 start and goal states of {len} numbers each, got {} and {} numbers for n = {n}",
                starts.len(),
                goals.len()
            )));
        }
        let opts = plan_options(options)?;
        if opts.record_iterates {
            return Err(ApiError::new("recordIterates: planBatch does not record iterates; use plan for one"));
        }
        opts.refuse_mpc_options("planBatch").map_err(err)?;
        let planner = opts.planner(Cost::Terminal);
        for (param, flat) in [("starts", &starts), ("goals", &goals)] {
            for s in flat.chunks_exact(len) {
                check_state_shape(env.0.state_names(), s).map_err(|e| about(param, e))?;
            }
        }
        let refs: Vec<&[f32]> = starts.chunks_exact(len).chain(goals.chunks_exact(len)).collect();
        let z = self.latents(env, &refs)?;
        let narrow = |lo| z.narrow(0, lo, n).map_err(ApiError::internal);
        let bounds = Bounds::for_model(&self.model, &env.0.action_space());
        let plans = planner.plan(&self.dynamics, &narrow(0)?, &narrow(n)?, &bounds).map_err(err)?;
        #[derive(Serialize)]
        #[serde(rename_all = "camelCase")]
        struct One {
            actions: Vec<f32>,
            final_loss: f32,
            losses: Vec<f32>,
        }
        #[derive(Serialize)]
        struct Batch {
            plans: Vec<One>,
            ms: f64,
        }
        js(&Batch {
            plans: plans
                .plans
                .into_iter()
                .map(|p| One {
                    actions: self.model.denormalize_actions(&p.chunks),
                    final_loss: p.final_loss,
                    losses: p.losses,
                })
                .collect(),
            ms: plans.ms,
        })
    }

    /// One episode from `start` to `goal` in a copy of `env`'s simulator, to its end, as
    /// `straightedge eval` runs it (`eval::episode`): `mode` "open-loop" (one plan, executed
    /// whole, the final state judged), "mpc" (replans every model step and executes the first
    /// chunk until the simulator judges the state at the end of a chunk to be at the goal, or
    /// `budget` replans, default 20, are spent; each replan starts from the previous plan
    /// shifted) or "mpc-cold" (each replan from the zero action). MPC plans with each env's own
    /// objective ("weighted", "staged" on PushT: `Cost::mpc_for`). Returns `{ mode, states
    /// (flat), actions (flat), success, firstSuccess (the first state judged at the goal,
    /// mid-chunk included, or -1), replans, budget, frameskip, plans: [{ actions, chunks, losses, iterates
    /// (raw actions per iteration, if `recordIterates`: the first plan's only), predicted,
    /// finalLoss }] (the plans that ran, the first from the start), planMs, ms }`. Options as for
    /// `plan`, plus `budget`.
    pub fn episode(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] start: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goal: JsValue,
        options: JsValue,
        #[wasm_bindgen(unchecked_param_type = "\"open-loop\" | \"mpc\" | \"mpc-cold\"")] mode: JsValue,
    ) -> Result<JsValue, ApiError> {
        let mode = mode_of(&mode)?;
        let opts = plan_options(options)?;
        if mode == Mode::OpenLoop {
            opts.refuse_mpc_options("an open-loop episode").map_err(err)?;
        } else if opts.warm_start.is_some() {
            return Err(ApiError::coded(
                "bad-option",
                "warmStart: an episode's mode says it (\"mpc\" or \"mpc-cold\")",
            ));
        }
        let (ep, budget, ms) = self.run_episode(env, &start, &goal, &opts, mode)?;
        js(&EpisodeOut {
            mode: mode.name(),
            frameskip: self.model.cfg.frameskip,
            states: ep.states.concat(),
            actions: ep.actions.concat(),
            success: ep.success,
            first_success: ep.first_success.map_or(-1, |t| t as i64),
            replans: ep.replans(),
            budget,
            plans: ep.plans.into_iter().map(|p| self.view(p)).collect(),
            plan_ms: ep.plan_ms,
            ms,
        })
    }

    /// Receding-horizon control from `start` to `goal`: [`episode`](Model::episode) in mode
    /// "mpc" (or "mpc-cold" with `warmStart: false`). Returns `{ states (flat), actions (flat),
    /// success, replans, budget, ms }`. Options as for `plan`, plus `budget` and `warmStart`
    /// (default true).
    pub fn mpc(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] start: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goal: JsValue,
        options: JsValue,
    ) -> Result<JsValue, ApiError> {
        let opts = plan_options(options)?;
        let mode = if opts.warm_start.unwrap_or(true) { Mode::Mpc } else { Mode::MpcCold };
        let (ep, budget, ms) = self.run_episode(env, &start, &goal, &opts, mode)?;
        js(&MpcOut {
            states: ep.states.concat(),
            actions: ep.actions.concat(),
            success: ep.success,
            replans: ep.replans(),
            budget,
            ms,
        })
    }
}

impl Model {
    /// One episode of `mode` in a simulator of its own (`eval::episode`), with the MPC budget
    /// used and the wall time (ms).
    fn run_episode(
        &self,
        env: &Env,
        start: &JsValue,
        goal: &JsValue,
        opts: &PlanOptions,
        mode: Mode,
    ) -> Result<(Episode, usize, f64), ApiError> {
        let (start, goal) = (floats(start, "start")?, floats(goal, "goal")?);
        self.check_env(env)?;
        let kind = env.0.kind();
        let budget = opts.budget.unwrap_or(MPC_BUDGET); // eval::episode::mpc checks its range
        check_state_shape(env.0.state_names(), &goal).map_err(named("goal"))?;
        // The episode runs in a simulator of its own (`env` is left as it was); a start that
        // simulator refuses (inside a wall) is the start's fault.
        let mut sim = env::make(kind);
        sim.set_state(&start).map_err(named("start"))?;
        let t = Instant::now();
        let planner = opts.planner(if mode == Mode::OpenLoop { Cost::Terminal } else { Cost::mpc_for(kind) });
        let pair = StartGoal { start, goal, actions: Vec::new() };
        let ep = episodes(&self.model, &self.dynamics, std::slice::from_mut(&mut sim), &[pair], &planner, mode, budget)
            .map_err(err)?;
        let ep = ep.into_iter().next().ok_or_else(|| ApiError::internal("no episode"))?;
        Ok((ep, budget, t.elapsed().as_secs_f64() * 1e3))
    }

    /// A plan as JS reads it.
    fn view(&self, p: Plan) -> PlanView {
        PlanView {
            actions: self.model.denormalize_actions(&p.chunks),
            iterates: p.iterates.iter().map(|it| self.model.denormalize_actions(it)).collect(),
            chunks: p.chunks,
            losses: p.losses,
            predicted: p.predicted,
            final_loss: p.final_loss,
        }
    }
}

/// A mode's name from JS ([`Mode::name`]'s spellings).
fn mode_of(value: &JsValue) -> Result<Mode, ApiError> {
    value.as_string().as_deref().and_then(Mode::from_name).ok_or_else(|| {
        let [a, b, c] = Mode::ALL.map(Mode::name);
        ApiError::new(&format!("mode must be \"{a}\", \"{b}\" or \"{c}\", got {}", show(value)))
    })
}
