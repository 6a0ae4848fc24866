//! Gymnasium-style contract of every environment: seeded resets and stepping are reproducible,
//! and native and wasm builds produce bit-identical trajectories and pixels for a fixed seed
//! (the fingerprints below were computed natively; the same test runs under wasm-pack).

use sha2::{Digest, Sha256};
use straightedge::env::{make, state_from_json, state_to_json, EnvKind};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

/// sha256 of the states (f32 bits) and 64 px frames of `random_trajectory(seed 7, 40 steps)`,
/// followed by 30 fixed rightward actions from the end state (so the teleport fires).
fn fingerprint(kind: EnvKind) -> String {
    let mut env = make(kind);
    let traj = env.random_trajectory(7, 40).unwrap();
    let mut h = Sha256::new();
    for s in &traj.states {
        s.iter().for_each(|v| h.update(v.to_bits().to_le_bytes()));
        h.update(env.render_state(s, 64));
    }
    if matches!(kind, EnvKind::Umaze | EnvKind::Teleport) {
        env.set_state(&[3.0, 2.0, 0.0, 0.0]).unwrap(); // the right arm
    }
    for k in 0..30 {
        let t = k as f32 * 0.7;
        let step = env.step([1.0, 0.5 * libm::sinf(t)]).unwrap();
        h.update([step.teleported as u8]);
        step.state.iter().for_each(|v| h.update(v.to_bits().to_le_bytes()));
    }
    h.update(env.render(64));
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

const FINGERPRINTS: [(EnvKind, &str); 5] = [
    (EnvKind::Wall, "4f07c40625f8c9b12a8b7d4140d81318a6d6f259265412dfe9adacb6279c84f6"),
    (EnvKind::Umaze, "ba77eed4063da9b5d15efab99d6841aa5a6c4012b0e6d1994571b30ed6ea6b5d"),
    (EnvKind::Medium, "1b4383945345a1a73168698040bf83d05b20dfc70baa5b3b99d6ada82aed830e"),
    (EnvKind::Teleport, "10d2a9ffaa1a39b36ef51e38b3f2422ca8b902b51edcc69564ba9865958ba72e"),
    (EnvKind::Pusht, "cde94ae086ed2e2c0ea1b2fbcd51b4866b251d4ca9c96b1a76d393a9d76e8a2a"),
];

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn native_and_wasm_trajectories_match_the_recorded_fingerprints() {
    let got: Vec<(EnvKind, String)> = FINGERPRINTS.iter().map(|(k, _)| (*k, fingerprint(*k))).collect();
    eprintln!("fingerprints: {got:?}");
    for ((kind, want), (_, got)) in FINGERPRINTS.iter().zip(&got) {
        assert_eq!(got, want, "{kind}: trajectory fingerprint differs (see 'fingerprints:' above)");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn reset_with_the_same_seed_gives_the_same_state_and_pixels() {
    for kind in EnvKind::ALL {
        let mut a = make(kind);
        let mut b = make(kind);
        let (sa, sb) = (a.reset(42), b.reset(42));
        assert_eq!(sa, sb, "{kind}");
        assert_eq!(a.render(64), b.render(64), "{kind}");
        let sc = a.reset(43);
        assert_ne!(sa, sc, "{kind}: different seeds should give different states");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_same_actions_give_the_same_trajectory() {
    for kind in EnvKind::ALL {
        let mut a = make(kind);
        let mut b = make(kind);
        let ta = a.random_trajectory(5, 60).unwrap();
        let tb = b.random_trajectory(5, 60).unwrap();
        assert_eq!(ta, tb, "{kind}");
        // Replaying the recorded actions from the recorded start reproduces the states.
        a.set_state(&ta.states[0]).unwrap();
        for (t, act) in ta.actions.iter().enumerate() {
            assert_eq!(a.step(*act).unwrap().state, ta.states[t + 1], "{kind} step {t}");
        }
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn state_round_trips_through_set_state_and_json() {
    for kind in EnvKind::ALL {
        let mut env = make(kind);
        let traj = env.random_trajectory(11, 30).unwrap();
        let s = traj.states.last().unwrap().clone();
        env.set_state(&s).unwrap();
        assert_eq!(env.state(), s, "{kind}");
        let json = state_to_json(env.as_ref(), &s).to_string();
        assert_eq!(state_from_json(env.as_ref(), &json, None).unwrap(), s, "{kind}");
        assert!(state_from_json(env.as_ref(), "{\"nonsense\": 1}", Some(&s)).is_err(), "{kind}");
        assert!(state_from_json(env.as_ref(), "[1, 2]", None).is_err(), "{kind}");
        assert!(env.set_state(&s[..s.len() - 1]).is_err(), "{kind}: short state accepted");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn evaluation_pairs_are_reproducible_and_reachable() {
    for kind in EnvKind::ALL {
        let mut env = make(kind);
        let p = env.sample_start_goal(3).unwrap();
        assert_eq!(p, env.sample_start_goal(3).unwrap(), "{kind}");
        env.set_state(&p.start).unwrap();
        env.set_state(&p.goal).unwrap();
        if kind == EnvKind::Wall {
            let left = |s: &[f32]| s[0] < 32.5;
            assert_ne!(left(&p.start), left(&p.goal), "wall pairs lie in different rooms");
        }
        // Cut from a trajectory: its 25 actions take the simulator from start to goal.
        assert_eq!(p.actions.len(), 25, "{kind}");
        env.set_state(&p.start).unwrap();
        let mut last = env.state();
        for &a in &p.actions {
            last = env.step(a).unwrap().state;
        }
        let gap = last.iter().zip(&p.goal).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(gap < 1e-3, "{kind}: the pair's actions end {gap} from its goal");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn steps_are_neither_terminated_nor_truncated() {
    for kind in EnvKind::ALL {
        let mut env = make(kind);
        env.reset(1);
        let step = env.step([0.5, -0.5]).unwrap();
        assert!(!step.terminated && !step.truncated, "{kind}");
        assert_eq!(env.state(), step.state, "{kind}");
    }
}

/// Datasets are the same natively and in wasm: the sha256 of the frames, states and actions of a
/// small `gen-data` dataset of every env (recorded natively; the file's header is a map whose
/// order is not fixed, so the content is hashed, not the file).
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn native_and_wasm_datasets_are_identical() {
    const DATASETS: [(EnvKind, &str); 5] = [
        (EnvKind::Wall, "06166234808f129d19377dddb5f48f7ab5305ff924595112b01d7e8f0a7831fb"),
        (EnvKind::Umaze, "ff2cfc5f805a820633a5b9ef37c8f67fccd0af3a0efaa8eb3cac2d74e42d1177"),
        (EnvKind::Medium, "bc80fda34a3b8ba6a510a1b36d8aeed82d81ebf72def264c0570f2ec714fb210"),
        // The episodes start moving, and one reaches the right wall: Teleport's data differs
        // from UMaze's.
        (EnvKind::Teleport, "7b1052c598dfec208f4bbaf4ad3d1b6131fd2d230ee4025f1f56bc4d6cf6d264"),
        (EnvKind::Pusht, "82a9a159aec70a860bab0c01eb42156a6930b0e7b3132e2f4fbf2ab6a8523602"),
    ];
    let got: Vec<(EnvKind, String)> = EnvKind::ALL
        .iter()
        .map(|&k| {
            let d = straightedge::env::dataset::generate(k, 3, 12, 5, 64, |_| {}).unwrap();
            let mut h = Sha256::new();
            for e in 0..3 {
                for t in 0..=12 {
                    h.update(d.frame(e, t));
                    d.state(e, t).iter().for_each(|v| h.update(v.to_bits().to_le_bytes()));
                    if t < 12 {
                        d.action(e, t).iter().for_each(|v| h.update(v.to_bits().to_le_bytes()));
                    }
                }
            }
            (k, format!("{:x}", h.finalize()))
        })
        .collect();
    eprintln!("datasets: {got:?}");
    assert_eq!(got, DATASETS.iter().map(|(k, h)| (*k, h.to_string())).collect::<Vec<_>>());
}

/// Wall's crossing trajectories (the door-heavy share of a `gen-data --cross-rate` dataset) pass
/// the door, take the random walk's steps, and are reproducible; other environments refuse them,
/// and a dataset draws its crossing episodes by their own seeds and records the rate.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn crossing_trajectories_pass_the_door_and_only_wall_has_them() {
    use straightedge::env::{dataset, rng, wall, Trajectory};
    let mut env = make(EnvKind::Wall);
    let mid = (wall::WALL_X0 + wall::WALL_X1) / 2.0;
    let crosses = |t: &Trajectory| t.states.iter().any(|s| (s[0] < mid) != (t.states[0][0] < mid));
    let mut crossed = 0;
    for seed in 0..40 {
        let t = env.crossing_trajectory(seed, 50).unwrap();
        assert_eq!((t.states.len(), t.actions.len()), (51, 50));
        assert_eq!(t, env.crossing_trajectory(seed, 50).unwrap(), "seed {seed} is not reproducible");
        for a in &t.actions {
            let len = a[0].hypot(a[1]);
            assert!((0.2 - 1e-4..=1.8 + 1e-4).contains(&len), "seed {seed}: step of length {len}");
        }
        crossed += crosses(&t) as usize;
    }
    let random = (0..40).filter(|&seed| crosses(&env.random_trajectory(seed, 50).unwrap())).count();
    assert!(crossed >= 38, "only {crossed} of 40 crossing trajectories crossed");
    assert!(random <= 10, "{random} of 40 random walks crossed");

    for k in [EnvKind::Umaze, EnvKind::Medium, EnvKind::Teleport, EnvKind::Pusht] {
        let err = make(k).crossing_trajectory(0, 10).unwrap_err().to_string();
        assert!(err.contains("no crossing trajectories"), "{k:?}: {err}");
        assert!(dataset::generate_with_crossings(k, 2, 4, 0, 16, 0.5, |_| {}).is_err(), "{k:?}");
    }
    assert!(dataset::generate_with_crossings(EnvKind::Wall, 2, 4, 0, 16, 1.5, |_| {}).is_err());

    let (seed, steps) = (3, 20);
    let d = dataset::generate_with_crossings(EnvKind::Wall, 40, steps, seed, 16, 0.5, |_| {}).unwrap();
    assert_eq!(d.cross_rate, 0.5);
    assert_eq!(dataset::Dataset::from_safetensors(&d.to_safetensors().unwrap()).unwrap(), d);
    let mut drawn = 0;
    for e in 0..40 {
        let episode_seed = rng::derive_seed(seed, e as u64);
        let (c, r) = (
            env.crossing_trajectory(episode_seed, steps).unwrap(),
            env.random_trajectory(episode_seed, steps).unwrap(),
        );
        let states: Vec<Vec<f32>> = (0..=steps).map(|t| d.state(e, t).to_vec()).collect();
        assert!(states == c.states || states == r.states, "episode {e} is neither of its seed's trajectories");
        drawn += (states == c.states && c.states != r.states) as usize;
    }
    assert!((10..=30).contains(&drawn), "{drawn} of 40 episodes were crossing trajectories at rate 0.5");
}
