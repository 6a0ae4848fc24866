//! The planners on the paper's linear latent model (where the optimum is known), batching, bad
//! input, and one real plan through a shipped world model executed in the simulator.

// Most of these tests are native only (they train, or read files); under wasm the helpers and
// imports they share with the wasm ones go unused.
#![cfg_attr(target_arch = "wasm32", allow(unused))]

mod common;

use candle_core::{Device, Tensor};
use straightedge::env::{self, EnvKind};
use straightedge::eval::sim;
use straightedge::plan::fast::FastRollout;
use straightedge::plan::{self, conditioning, Bounds, CemOptions, Cost, Dynamics, GdOptions, LinearDynamics, Planner};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

const D: usize = 3;
const C: usize = 2;

/// The shipped straightened UMaze model.
fn shipped_umaze() -> straightedge::model::WorldModel {
    common::umaze(true)
}

/// z_{t+1} = A z_t + B a_t with B fixed and A = I (straight: every step moves the latent the
/// same way for the same action) or a rotation-and-shear (curved).
fn linear(straight: bool) -> LinearDynamics {
    let b = vec![1.0, 0.0, 0.0, 1.0, 0.5, -0.5];
    let a = if straight {
        vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    } else {
        // ‖A − I‖ = 0.8, κ(A) = 4.5: trajectories bend, the planning Hessian is ill-conditioned.
        vec![1.8, 0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 1.0]
    };
    LinearDynamics::new(a, b, D, C).unwrap()
}

fn t(v: &[f32], rows: usize) -> Tensor {
    Tensor::from_vec(v.to_vec(), (rows, v.len() / rows), &Device::Cpu).unwrap()
}

/// A goal reachable by a known action sequence.
fn reachable(dynamics: &dyn Dynamics, z0: &[f32], seed: f32) -> Vec<f32> {
    let acts: Vec<f32> = (0..5 * C).map(|i| ((i as f32 + 1.0) * seed).sin()).collect();
    let z = dynamics.rollout(&t(z0, 1), &Tensor::from_vec(acts, (1, 5, C), &Device::Cpu).unwrap()).unwrap();
    z.narrow(1, 5, 1).unwrap().flatten_all().unwrap().to_vec1().unwrap()
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn gd_reaches_a_reachable_goal_of_a_linear_model() {
    let m = linear(true);
    let z0 = [0.2, -0.1, 0.4];
    let goal = reachable(&m, &z0, 0.7);
    let plans = plan::gd(&m, &t(&z0, 1), &t(&goal, 1), &Bounds::unbounded(C), &GdOptions::default()).unwrap();
    let p = &plans.plans[0];
    assert_eq!(p.losses.len(), 101);
    assert_eq!(p.chunks.len(), 5 * C);
    assert_eq!(p.predicted.len(), 6 * D);
    assert!(p.losses[0] > 0.05, "the zero plan should be far: {}", p.losses[0]);
    assert!(p.final_loss < 1e-3 * p.losses[0], "GD did not converge: {} → {}", p.losses[0], p.final_loss);
    // The reported predicted latents are the rollout of the reported plan.
    let z = m.rollout(&t(&z0, 1), &Tensor::from_vec(p.chunks.clone(), (1, 5, C), &Device::Cpu).unwrap()).unwrap();
    assert_eq!(z.flatten_all().unwrap().to_vec1::<f32>().unwrap(), p.predicted);
}

/// The paper's linear analysis (Theorem 1): with A = I the planning Hessian's effective condition
/// number is κ(B)², a curved A makes it worse, and gradient descent with the step 1/σ_max
/// converges faster on the straight model. Adam (the planner) converges on both.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_straighter_linear_model_is_better_conditioned_and_converges_faster() {
    let z0 = t(&[0.2, -0.1, 0.4], 1);
    let cond = |straight: bool| conditioning::at_start(&linear(straight), &z0, &[0.0; C], 5, usize::MAX).unwrap();
    let (s, c) = (cond(true), cond(false));
    let kb = conditioning::condition(&[1.0, 0.0, 0.0, 1.0, 0.5, -0.5], D, C).unwrap().condition;
    assert!((s.condition - kb).abs() < 1e-3 * kb, "A = I: κ_eff {} but κ(B)² = {kb}", s.condition);
    assert!(c.condition > 3.0 * s.condition, "curved κ_eff {} vs straight {}", c.condition, s.condition);
    // Plain gradient descent on ‖J a − r‖² from a = 0, step 1/σ_max(JᵀJ), 50 steps.
    let residual = |straight: bool| {
        let m = linear(straight);
        let zero = Tensor::zeros((1, 5, C), candle_core::DType::F32, &Device::Cpu).unwrap();
        let j = conditioning::jacobian(&m, &z0, &zero).unwrap();
        let smax = conditioning::condition(&j, D, 5 * C).unwrap().singular_values[0];
        let r = [0.7f32, -0.4, 0.9];
        let mut a = [0f32; 5 * C];
        for _ in 0..50 {
            let e: Vec<f32> = (0..D).map(|i| (0..5 * C).map(|k| j[i * 5 * C + k] * a[k]).sum::<f32>() - r[i]).collect();
            for k in 0..5 * C {
                a[k] -= (0..D).map(|i| j[i * 5 * C + k] * e[i]).sum::<f32>() / (smax * smax) as f32;
            }
        }
        let e: f32 = (0..D).map(|i| ((0..5 * C).map(|k| j[i * 5 * C + k] * a[k]).sum::<f32>() - r[i]).powi(2)).sum();
        e / r.iter().map(|v| v * v).sum::<f32>()
    };
    let (rs, rc) = (residual(true), residual(false));
    assert!(rs < 0.5 * rc, "relative residual after 50 GD steps: straight {rs:e}, curved {rc:e}");
    for straight in [true, false] {
        let m = linear(straight);
        let goal = reachable(&m, &[0.2, -0.1, 0.4], 0.9);
        let p = &plan::gd(&m, &z0, &t(&goal, 1), &Bounds::unbounded(C), &GdOptions::default()).unwrap().plans[0];
        assert!(p.final_loss < 1e-2 * p.losses[0], "straight {straight}: {} → {}", p.losses[0], p.final_loss);
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn cem_and_gd_agree_on_a_convex_toy() {
    let m = linear(true);
    let z0 = [0.0, 0.0, 0.0];
    let goal = reachable(&m, &z0, 0.4);
    let bounds = Bounds { low: vec![-2.0; C], high: vec![2.0; C], zero: vec![0.0; C] };
    let g = &plan::gd(&m, &t(&z0, 1), &t(&goal, 1), &bounds, &GdOptions::default()).unwrap().plans[0];
    let opts = CemOptions { iterations: 30, ..CemOptions::default() };
    let c = &plan::cem(&m, &t(&z0, 1), &t(&goal, 1), &bounds, &opts).unwrap().plans[0];
    assert!(g.final_loss < 1e-3 && c.final_loss < 1e-2, "gd {} cem {}", g.final_loss, c.final_loss);
    let end = |p: &plan::Plan| p.predicted[5 * D..].to_vec();
    for (a, b) in end(g).iter().zip(end(c)) {
        assert!((a - b).abs() < 0.15, "terminal latents differ: {:?} vs {:?}", end(g), end(c));
    }
    assert!(c.chunks.iter().all(|v| (-2.0..=2.0).contains(v)));
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn batched_plans_equal_independent_ones_and_respect_bounds() {
    let m = linear(false);
    let starts = [[0.1, 0.2, 0.3], [-0.3, 0.0, 0.5]];
    let goals: Vec<Vec<f32>> = starts.iter().enumerate().map(|(i, z)| reachable(&m, z, 0.5 + i as f32)).collect();
    let bounds = Bounds { low: vec![-0.5; C], high: vec![0.5; C], zero: vec![0.0; C] };
    let opts = GdOptions { cost: Cost::Weighted, record_iterates: true, ..GdOptions::default() };
    let batch = plan::gd(&m, &t(&starts.concat(), 2), &t(&goals.concat(), 2), &bounds, &opts).unwrap();
    for i in 0..2 {
        let one = plan::gd(&m, &t(&starts[i], 1), &t(&goals[i], 1), &bounds, &opts).unwrap();
        let (a, b) = (&batch.plans[i], &one.plans[0]);
        for (x, y) in a.chunks.iter().zip(&b.chunks) {
            assert!((x - y).abs() < 1e-5, "plan {i}: batched {x} vs alone {y}");
        }
        assert_eq!(a.iterates.len(), 101);
        assert!(a.iterates.iter().flatten().all(|v| (-0.5..=0.5).contains(v)));
        assert!(a.final_loss <= a.losses[0]);
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn nan_goals_and_bad_shapes_are_errors() {
    let m = linear(true);
    let z0 = t(&[0.0, 0.0, 0.0], 1);
    let bad = t(&[0.0, f32::NAN, 0.0], 1);
    let b = Bounds::unbounded(C);
    let e = plan::gd(&m, &z0, &bad, &b, &GdOptions::default()).unwrap_err().to_string();
    assert!(e.contains("goal") && e.contains("NaN"), "{e}");
    let e = plan::cem(&m, &bad, &z0, &b, &CemOptions::default()).unwrap_err().to_string();
    assert!(e.contains("start"), "{e}");
    assert!(plan::gd(&m, &z0, &t(&[0.0, 0.0], 1), &b, &GdOptions::default()).is_err());
    assert!(plan::gd(&m, &z0, &z0, &b, &GdOptions { horizon: 0, ..GdOptions::default() }).is_err());
    assert!(plan::cem(&m, &z0, &z0, &b, &CemOptions { elites: 500, ..CemOptions::default() }).is_err());
}

/// A warm start is where the optimisation begins: from a converged plan GD and CEM stay at its
/// cost (the zero plan starts far), the start is clipped to the bounds, and a start of the wrong
/// size or with a NaN is an error naming the problem.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_warm_start_begins_where_it_is_given_and_bad_starts_are_errors() {
    let m = linear(false);
    let z0 = [0.1, 0.2, 0.3];
    let goal = reachable(&m, &z0, 0.6);
    let (z0, goal) = (t(&z0, 1), t(&goal, 1));
    let b = Bounds::unbounded(C);
    let opts = GdOptions::default();
    let cold = &plan::gd(&m, &z0, &goal, &b, &opts).unwrap().plans[0];
    let warm = &plan::gd_from(&m, &z0, &goal, &b, &opts, Some(&cold.chunks)).unwrap().plans[0];
    assert!(
        cold.losses[0] > 100.0 * cold.final_loss,
        "the zero plan should be far: {} → {}",
        cold.losses[0],
        cold.final_loss
    );
    assert!(
        (warm.losses[0] - cold.final_loss).abs() < 1e-6,
        "a warm start costs {} where its plan cost {}",
        warm.losses[0],
        cold.final_loss
    );
    assert!(warm.final_loss <= 10.0 * cold.final_loss + 1e-6, "{} from {}", warm.final_loss, cold.final_loss);
    let planner = Planner::Cem(CemOptions { init_std: 1e-3, iterations: 2, ..CemOptions::default() });
    let c = &planner.plan_from(&m, &z0, &goal, &b, Some(&cold.chunks)).unwrap().plans[0];
    assert!(
        c.final_loss < 1e-2 * cold.losses[0],
        "CEM around a converged plan: {} (zero plan {})",
        c.final_loss,
        cold.losses[0]
    );
    let boxed = Bounds { low: vec![-0.25; C], high: vec![0.25; C], zero: vec![0.0; C] };
    let far = vec![3.0; 5 * C];
    let p =
        &plan::gd_from(&m, &z0, &goal, &boxed, &GdOptions { steps: 0, ..opts.clone() }, Some(&far)).unwrap().plans[0];
    assert!(p.chunks.iter().all(|&v| v == 0.25), "{:?}", p.chunks);
    let e = plan::gd_from(&m, &z0, &goal, &b, &opts, Some(&far[1..])).unwrap_err().to_string();
    assert!(e.contains("initial plan") && e.contains("got 9"), "{e}");
    let mut nan = far.clone();
    nan[3] = f32::NAN;
    let e = plan::cem_from(&m, &z0, &goal, &b, &CemOptions::default(), Some(&nan)).unwrap_err().to_string();
    assert!(e.contains("initial plan") && e.contains("NaN"), "{e}");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_shipped_model_plans_and_the_simulator_executes_the_plans() {
    let model = shipped_umaze();
    let mut sim = env::make(EnvKind::Umaze);
    let pairs = straightedge::eval::pairs(EnvKind::Umaze, 7, 8, straightedge::eval::VALIDATION_SALT).unwrap();
    let starts: Vec<&[f32]> = pairs.iter().map(|p| p.start.as_slice()).collect();
    let goals: Vec<&[f32]> = pairs.iter().map(|p| p.goal.as_slice()).collect();
    let z0 = sim::observe(&model, sim.as_ref(), &starts).unwrap();
    let zg = sim::observe(&model, sim.as_ref(), &goals).unwrap();
    let bounds = Bounds::for_model(&model, &sim.action_space());
    let plans = Planner::Gd(GdOptions::default()).plan(&model, &z0, &zg, &bounds).unwrap();
    let before: f32 = plans.plans.iter().map(|p| p.losses[0]).sum();
    let after: f32 = plans.plans.iter().map(|p| p.final_loss).sum();
    assert!(after < 0.5 * before, "GD left {after} of {before}");
    for (p, pair) in plans.plans.iter().zip(&pairs) {
        let actions = sim::raw_actions(&model, &p.chunks);
        assert_eq!(actions.len(), 25);
        assert!(actions.iter().flatten().all(|v| (-1.0 - 1e-4..=1.0 + 1e-4).contains(v)), "{actions:?}");
        let states = sim::execute(sim.as_mut(), &pair.start, &actions).unwrap();
        assert_eq!(states.len(), 26);
        assert_eq!(states[0], pair.start);
    }
    // Evaluation prices the actions that made each pair with the planner's objective.
    let planner = Planner::Gd(GdOptions { steps: 5, ..GdOptions::default() });
    let run = straightedge::eval::run_pairs(
        &model,
        EnvKind::Umaze,
        &pairs,
        &planner,
        straightedge::eval::Mode::OpenLoop,
        0,
        7,
    )
    .unwrap();
    assert_eq!((run.reference_cost.len(), run.plan_cost.len()), (8, 8));
    let raw: Vec<f32> = pairs[2].actions.iter().flatten().copied().collect();
    let chunks = Tensor::from_vec(model.normalize_actions(&raw), (1, 5, 10), &Device::Cpu).unwrap();
    let z = model.rollout(&z0.narrow(0, 2, 1).unwrap(), &chunks).unwrap();
    // The model's planning cost: the visual latent's mean squared distance (α = 0 on UMaze).
    let w = Tensor::from_vec(model.cfg.cost_weights().unwrap(), model.cfg.latent_dim, &Device::Cpu).unwrap();
    let by_hand: f32 =
        plan::cost_with(&z, &zg.narrow(0, 2, 1).unwrap(), Cost::Terminal, Some(&w)).unwrap().to_vec1::<f32>().unwrap()
            [0];
    assert!(
        (run.reference_cost[2] - by_hand).abs() < 1e-4 * by_hand.max(1.0),
        "{} vs {by_hand}",
        run.reference_cost[2]
    );
    // MPC makes many plans per episode, so it has neither.
    for mode in [straightedge::eval::Mode::Mpc, straightedge::eval::Mode::MpcCold] {
        let mpc = straightedge::eval::run_pairs(&model, EnvKind::Umaze, &pairs[..2], &planner, mode, 2, 7).unwrap();
        assert!(mpc.reference_cost.is_empty() && mpc.plan_cost.is_empty());
        // Every episode replans at most the budget, none only if its start is already at the
        // goal (the paper's pairs are not redrawn); a failed one spends it all.
        assert_eq!(mpc.replans.len(), 2);
        for (&r, &ok) in mpc.replans.iter().zip(&mpc.success) {
            assert!(r <= 2 && (ok || r == 2) && (r > 0 || ok), "{:?} {:?}", mpc.replans, mpc.success);
        }
        assert_eq!(mpc.success_within(2), Some(mpc.rate()));
    }
}

/// Warm-started MPC (the paper's code's) starts each replan from the previous plan without the
/// chunk just executed, the zero action appended; cold MPC starts every replan from the zero
/// action. With one Adam step per plan (which moves every value by the learning rate, its sign
/// the gradient's), a warm replan lies within lr of the shifted previous plan, and a cold one
/// within lr of the zero action, while the warm one strays up to 2·lr from it.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn warm_started_mpc_replans_from_the_shifted_previous_plan_and_cold_mpc_from_zero() {
    let model = shipped_umaze();
    let pairs = straightedge::eval::pairs(EnvKind::Umaze, 4, 3, straightedge::eval::VALIDATION_SALT).unwrap();
    let lr = 0.1;
    let planner = Planner::Gd(GdOptions { steps: 1, lr, ..GdOptions::default() });
    let zero = Bounds::for_model(&model, &env::make(EnvKind::Umaze).action_space()).zero;
    let c = zero.len();
    let run = |warm: bool| {
        let mut envs: Vec<_> = (0..pairs.len()).map(|_| env::make(EnvKind::Umaze)).collect();
        straightedge::eval::episode::mpc(
            &model,
            &FastRollout::new(&model).unwrap(),
            &mut envs,
            &pairs,
            &planner,
            3,
            warm,
        )
        .unwrap()
    };
    let (warm, cold) = (run(true), run(false));
    let tol = lr as f32 + 1e-4;
    let mut strayed = 0f32;
    let mut checked = 0;
    for (w, k) in warm.iter().zip(&cold) {
        for pair in w.plans.windows(2) {
            let (before, after) = (&pair[0].chunks, &pair[1].chunks);
            let h = before.len() / c;
            for i in 0..(h - 1) * c {
                assert!(
                    (after[i] - before[i + c]).abs() <= tol,
                    "warm replan {i}: {} from {}",
                    after[i],
                    before[i + c]
                );
            }
            for i in 0..c {
                assert!((after[(h - 1) * c + i] - zero[i]).abs() <= tol, "the appended chunk starts at zero");
            }
            strayed = after.iter().enumerate().fold(strayed, |m, (i, v)| m.max((v - zero[i % c]).abs()));
            checked += 1;
        }
        for plan in &k.plans {
            for (i, v) in plan.chunks.iter().enumerate() {
                assert!((v - zero[i % c]).abs() <= tol, "a cold replan starts at zero: {v} vs {}", zero[i % c]);
            }
        }
    }
    assert!(checked > 0, "no episode replanned twice");
    assert!(strayed > 1.5 * lr as f32, "warm replans never left the cold plans' range (max {strayed})");
}

/// MPC judges success as the paper's evaluator does: on the state at the end of each executed
/// chunk. So an episode executes whole chunks, stops at the first chunk end at the goal, and
/// never had an earlier chunk end there; a start already at the goal makes no plan.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn mpc_judges_the_goal_at_the_end_of_each_executed_chunk() {
    let model = shipped_umaze();
    let mut pairs = straightedge::eval::pairs(EnvKind::Umaze, 3, 6, straightedge::eval::VALIDATION_SALT).unwrap();
    pairs[5].start = pairs[5].goal.clone();
    let goals: Vec<Vec<f32>> = pairs.iter().map(|p| p.goal.clone()).collect();
    let mut envs: Vec<_> = (0..pairs.len()).map(|_| env::make(EnvKind::Umaze)).collect();
    let judge = env::make(EnvKind::Umaze);
    let eps = straightedge::eval::episode::mpc(
        &model,
        &FastRollout::new(&model).unwrap(),
        &mut envs,
        &pairs,
        &Planner::Gd(GdOptions::default()),
        6,
        true,
    )
    .unwrap();
    let fs = model.cfg.frameskip;
    assert_eq!((eps[5].replans(), eps[5].actions.len(), eps[5].success), (0, 0, true));
    let mut reached = 0;
    for (e, g) in eps.iter().zip(&goals) {
        assert_eq!(e.actions.len(), e.replans() * fs, "whole chunks only");
        assert_eq!(e.states.len(), e.actions.len() + 1);
        assert_eq!(e.success, judge.is_success(e.states.last().unwrap(), g));
        let ends_at_goal = (1..e.replans()).filter(|k| judge.is_success(&e.states[k * fs], g)).count();
        assert_eq!(ends_at_goal, 0, "the episode should have stopped at an earlier chunk end");
        assert!(e.success || e.replans() == 6);
        reached += usize::from(e.success && e.replans() > 0);
    }
    assert!(reached >= 1, "no episode reached its goal: {:?}", eps.iter().map(|e| e.replans()).collect::<Vec<_>>());
}

/// Determinism across targets: the same shipped model, pair and options give the same plan
/// natively and in wasm (recorded natively; within 1e-5).
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn plans_are_identical_natively_and_in_wasm() {
    let model = shipped_umaze();
    let fast = straightedge::plan::fast::FastRollout::new(&model).unwrap();
    let sim = env::make(EnvKind::Umaze);
    let (start, goal) = ([0.7f32, 2.7, 0.0, 0.0], [0.85f32, 0.8, 0.0, 0.0]);
    let z0 = sim::observe(&model, sim.as_ref(), &[&start]).unwrap();
    let zg = sim::observe(&model, sim.as_ref(), &[&goal]).unwrap();
    let bounds = Bounds::for_model(&model, &sim.action_space());
    let p = &plan::gd(&fast, &z0, &zg, &bounds, &GdOptions::default()).unwrap().plans[0];
    let raw = sim::raw_actions(&model, &p.chunks);
    let got: Vec<f32> = raw.iter().flatten().copied().collect();
    const EXPECTED: [f32; 50] = [
        -0.50939214,
        -0.14092712,
        -0.47713464,
        -0.3768578,
        -0.50098145,
        -0.46228784,
        -0.5371728,
        -0.4291246,
        -0.49914396,
        -0.66228956,
        -0.5540439,
        -0.013860835,
        -0.5832588,
        -0.17810962,
        -0.5635484,
        -0.22217159,
        -0.65673864,
        -0.2539134,
        -0.63359624,
        -0.39777777,
        -0.606394,
        -0.049555056,
        -0.6980186,
        -0.19408768,
        -0.64812654,
        -0.14794713,
        -0.76377016,
        -0.18305479,
        -0.83175474,
        -0.23552644,
        -0.4970113,
        -0.11533108,
        -0.59410226,
        -0.3491646,
        -0.5209032,
        -0.2659979,
        -0.52376825,
        -0.5899423,
        -0.5552627,
        -0.8493707,
        -0.425358,
        -0.4964103,
        -0.56131196,
        -0.5846067,
        -0.5413451,
        -0.50070405,
        -0.6850084,
        -0.09676387,
        -0.7670533,
        0.35318613,
    ];
    const FINAL: f32 = 0.036290623;
    let worst = got.iter().zip(EXPECTED).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst <= 1e-5, "plan differs from the native recording by {worst}: {got:?}");
    assert!((p.final_loss - FINAL).abs() <= 1e-5, "final loss {} vs {FINAL}", p.final_loss);
}

/// The action-space landscape on the straight linear toy, whose goal needs every action at +1
/// along x: fixing the first action's x lower leaves a deficit no later action can make up, so
/// the minimum cost falls monotonically towards the right column, to the analytic residual,
/// while the first action's y can be undone later. Computed in blocks of cells it equals the whole
/// grid.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_landscape_is_lowest_where_the_first_action_must_be_and_cell_blocks_compose() {
    use straightedge::plan::landscape::{landscape, Grid};
    let m = linear(true);
    let z0 = [0.2, -0.1, 0.4];
    let all_right = [1.0f32, 0.0].repeat(5);
    let z = m.rollout(&t(&z0, 1), &Tensor::from_vec(all_right, (1, 5, C), &Device::Cpu).unwrap()).unwrap();
    let goal: Vec<f32> = z.narrow(1, 5, 1).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    let bounds = Bounds { low: vec![-1.0; C], high: vec![1.0; C], zero: vec![0.0; C] };
    let side = 5;
    let run = |cells: std::ops::Range<usize>| {
        landscape(
            &m,
            &t(&z0, 1),
            &t(&goal, 1),
            &bounds,
            &Grid { side, cells, low: [-1.0; 2], high: [1.0; 2] },
            |ax, ay| vec![ax, ay],
            &GdOptions::default(),
        )
        .unwrap()
    };
    let whole = run(0..side * side);
    assert_eq!(whole.len(), side * side);
    for j in 0..side {
        let row = &whole[j * side..(j + 1) * side];
        for i in 1..side {
            assert!(row[i] < row[i - 1], "row {j}: cost should fall towards ax = +1: {row:?}");
        }
        // ax = 0.8 leaves 0.2 of B's first column b₁ unreached; the y actions cancel what of it
        // lies along b₂: MSE = 0.2² · (‖b₁‖² − (b₁·b₂)²/‖b₂‖²) / 3 = 0.04 · 1.2 / 3.
        let deficit = 0.04 * 1.2 / 3.0;
        assert!(
            (row[side - 1] - deficit).abs() < 0.2 * deficit,
            "row {j}: best cell {} vs the analytic {deficit}",
            row[side - 1]
        );
    }
    // Blocks that start and end inside rows, as the browser's helpers take them.
    let pieces: Vec<f32> = [0..7, 7..8, 8..19, 19..25].into_iter().flat_map(run).collect();
    assert_eq!(pieces.len(), whole.len());
    for (a, b) in whole.iter().zip(&pieces) {
        assert!((a - b).abs() <= 1e-5 * a.abs().max(1e-3), "block by block {b} differs from the whole grid's {a}");
    }
    let bad = landscape(
        &m,
        &t(&z0, 1),
        &t(&goal, 1),
        &bounds,
        &Grid { side, cells: 20..26, low: [-1.0; 2], high: [1.0; 2] },
        |ax, ay| vec![ax, ay],
        &GdOptions::default(),
    );
    assert!(bad.unwrap_err().to_string().contains("cells 20..26"));
}

/// z_{t+1} = z_t + cos(3a) − 1: the zero plan is a stationary point of every goal's cost (the
/// gradient through cos vanishes there), so a descent from it cannot move, while a goal of
/// z0 − 5 is reachable (a = ±π/6 at every step, among others).
struct Flat;

impl Dynamics for Flat {
    fn latent_dim(&self) -> usize {
        1
    }
    fn cost_weights(&self) -> Option<Vec<f32>> {
        None
    }
    fn chunk_dim(&self) -> usize {
        1
    }
    fn rollout(&self, z0: &Tensor, chunks: &Tensor) -> straightedge::Result<Tensor> {
        let h = chunks.dim(1)?;
        let mut z = z0.clone();
        let mut zs = vec![z.unsqueeze(1)?];
        for t in 0..h {
            z = (z + ((chunks.narrow(1, t, 1)?.squeeze(1)? * 3.0)?.cos()? - 1.0)?)?;
            zs.push(z.unsqueeze(1)?);
        }
        Ok(Tensor::cat(&zs, 1)?)
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn restarts_leave_a_stationary_zero_plan_and_keep_each_plans_cheapest_result() {
    let bounds = Bounds { low: vec![-1.0], high: vec![1.0], zero: vec![0.0] };
    // Plan 0 needs z0 − 5 (the zero plan is stuck at cost 25); plan 1's goal is z0 itself, which
    // the zero plan reaches exactly.
    let (z0, goal) = (t(&[0.3, 0.3], 2), t(&[-4.7, 0.3], 2));
    let one = plan::gd(&Flat, &z0, &goal, &bounds, &GdOptions::default()).unwrap();
    let stuck = &one.plans[0];
    assert!((stuck.final_loss - 25.0).abs() < 1e-4 && stuck.chunks.iter().all(|&a| a == 0.0), "{stuck:?}");
    let opts = GdOptions { restarts: 8, record_iterates: true, ..GdOptions::default() };
    let many = plan::gd(&Flat, &z0, &goal, &bounds, &opts).unwrap();
    assert_eq!(many.plans.len(), 2);
    let (p, q) = (&many.plans[0], &many.plans[1]);
    assert!(p.final_loss < 1e-3, "a noisy start should reach the goal: {}", p.final_loss);
    let end: f32 = 0.3 + p.chunks.iter().map(|a| (3.0 * a).cos() - 1.0).sum::<f32>();
    assert!((end + 4.7).abs() < 0.05 && (p.predicted[5] - end).abs() < 1e-5, "{end} {:?}", p.predicted);
    // The losses and iterates returned are those of the start that won, not of the zero plan.
    assert_eq!((p.losses.len(), p.iterates.len()), (101, 101));
    assert!(p.iterates[0].iter().any(|&a| a != 0.0) && p.losses[0] < 25.0);
    assert_eq!(p.iterates.last().unwrap(), &p.chunks);
    assert!(p.iterates.iter().flatten().all(|v| (-1.0..=1.0).contains(v)));
    // Plan 1 keeps its exact zero plan: a tie goes to the earliest start, the zero plan.
    assert_eq!((q.final_loss, q.chunks.clone()), (0.0, vec![0.0; 5]));
    // Same seed, same plans; the batch never returns a costlier plan than the zero start alone.
    assert_eq!(plan::gd(&Flat, &z0, &goal, &bounds, &opts).unwrap().plans, many.plans);
    for (a, b) in many.plans.iter().zip(&one.plans) {
        assert!(a.final_loss <= b.final_loss + 1e-6);
    }
    for bad in [
        GdOptions { restarts: 0, ..GdOptions::default() },
        GdOptions { restarts: 2, restart_std: f32::NAN, ..GdOptions::default() },
    ] {
        let e = plan::gd(&Flat, &z0, &goal, &bounds, &bad).unwrap_err().to_string();
        assert!(e.contains("restarts"), "{e}");
    }
}
