//! PushT behaves as the reference (gym-pusht's pymunk physics): the kinematic pusher keeps its
//! commanded speed on contact, a push moves and turns the T about the reference's centre of
//! gravity, the T stays put once released; and the scripted expert's episodes keep the block
//! moving, stay in bounds, regenerate from their seed, and exist for PushT only.

use straightedge::env::dataset::{self, Dataset, Frames, Policy};
use straightedge::env::pusht::{self, block_in_arena, t_distance, BLOCK_COG};
use straightedge::env::pusht_expert::{self, block_moving_fraction, expert_trajectory};
use straightedge::env::{make, rng, EnvKind, Environment};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

fn pusht() -> Box<dyn Environment> {
    make(EnvKind::Pusht)
}

/// Steps `actions` from `state`, returning every state (the start included).
fn roll(env: &mut dyn Environment, state: &[f32], actions: &[[f32; 2]]) -> Vec<Vec<f32>> {
    env.set_state(state).unwrap();
    let mut out = vec![env.state()];
    out.extend(actions.iter().map(|&a| env.step(a).unwrap().state));
    out
}

fn wrap(a: f32) -> f32 {
    rng::wrap_angle(a as f64) as f32
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_pusher_keeps_its_commanded_speed_on_contact() {
    let mut env = pusht();
    // The pusher 8 px above the crossbar's middle, pushing down; the same pushes with the T far
    // away give the same pusher path, to the bit.
    let actions = [[0.0, 0.5]; 8];
    let pushing = roll(env.as_mut(), &[256.0, 127.0, 256.0, 150.0, 0.0, 0.0, 0.0], &actions);
    let alone = roll(env.as_mut(), &[256.0, 127.0, 100.0, 380.0, 0.0, 0.0, 0.0], &actions);
    assert!(pushing[8][3] - pushing[0][3] > 100.0, "the block was not pushed: {:?}", pushing[8]);
    for (t, (p, a)) in pushing.iter().zip(&alone).enumerate() {
        assert_eq!((p[0], p[1], p[5], p[6]), (a[0], a[1], a[5], a[6]), "step {t}: contact changed the pusher");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_push_moves_and_turns_the_block() {
    let mut env = pusht();
    // Through the centre of gravity: the T travels with the pusher (as far as it, less the
    // 8 px gap; the reference: 154.9 px) and does not turn.
    let s = roll(env.as_mut(), &[256.0, 127.0, 256.0, 150.0, 0.0, 0.0, 0.0], &[[0.0, 0.5]; 8]);
    let (travel, moved) = (s[8][1] - s[0][1], s[8][3] - s[0][3]);
    assert!((moved - (travel - 8.0)).abs() < 2.0, "pusher {travel} px, block {moved} px");
    assert!(s[8][4].abs() < 1e-3 && (s[8][2] - 256.0).abs() < 0.1, "{:?}", s[8]);
    // 40 px right of the middle: the T turns clockwise on screen (angle grows; the reference
    // turns it by 1.01 rad and moves its origin by 100 px).
    let s = roll(env.as_mut(), &[296.0, 127.0, 256.0, 150.0, 0.0, 0.0, 0.0], &[[0.0, 0.5]; 8]);
    let turn = wrap(s[8][4] - s[0][4]);
    assert!((0.9..1.1).contains(&turn), "turned by {turn}");
    let moved = (s[8][2] - s[0][2]).hypot(s[8][3] - s[0][3]);
    assert!((90.0..110.0).contains(&moved), "moved {moved} px");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_block_turns_about_the_references_centre_of_gravity() {
    let mut env = pusht();
    // A sideways push on the stem at the height of the centre of gravity (45 px below the
    // crossbar's outer edge, not the area centroid's 40.7) translates the T; 5 px lower it
    // turns it one way, on the crossbar's end (above) the other.
    let push = |env: &mut dyn Environment, x: f32, y: f32| {
        let s = roll(env, &[220.0 + x - 15.0 - 8.0, 200.0 + y, 220.0, 200.0, 0.0, 0.0, 0.0], &[[0.5, 0.0]; 6]);
        (s[6][2] - s[0][2], wrap(s[6][4] - s[0][4]))
    };
    let (dx, turn) = push(env.as_mut(), -15.0, BLOCK_COG[1]);
    assert!(dx > 80.0 && turn.abs() < 2e-3, "at the centre of gravity: moved {dx}, turned {turn}");
    let (_, turn) = push(env.as_mut(), -15.0, BLOCK_COG[1] + 5.0);
    assert!(turn < -0.02, "5 px below it: turned {turn}");
    let (_, turn) = push(env.as_mut(), -15.0, 90.0);
    assert!(turn < -0.3, "low on the stem: turned {turn}");
    let (_, turn) = push(env.as_mut(), -60.0, 15.0);
    assert!(turn > 0.2, "on the crossbar's end: turned {turn}");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_block_does_not_slide_once_released() {
    let mut env = pusht();
    // A fast off-centre push, then the pusher pulls back: from the first step without contact
    // on, the T stays exactly where it is (the reference's damping 0: no velocity is kept).
    let mut actions = vec![[0.2, 1.0]; 5];
    actions.extend([[0.0, -1.0]; 3]);
    actions.extend([[0.0, 0.0]; 20]);
    let s = roll(env.as_mut(), &[276.0, 127.0, 256.0, 150.0, 0.0, 0.0, 0.0], &actions);
    assert!(s[5][3] - s[0][3] > 60.0, "the push did not move the block: {:?}", s[5]);
    let apart =
        (5..s.len()).find(|&t| t_distance(s[t][2], s[t][3], s[t][4], s[t][0], s[t][1]) > pusht::AGENT_RADIUS + 10.0);
    let t0 = apart.expect("the pusher never left the block");
    for t in t0..s.len() {
        assert_eq!(&s[t][2..5], &s[t0][2..5], "step {t}: the released block moved");
    }
    // Stopping while touching: the pusher comes to rest and so does the block.
    let mut actions = vec![[0.0, 0.5]; 4];
    actions.extend([[0.0, 0.0]; 30]);
    let s = roll(env.as_mut(), &[256.0, 127.0, 256.0, 150.0, 0.0, 0.0, 0.0], &actions);
    let last = &s[s.len() - 1];
    assert!(last[5].abs() < 1e-2 && last[6].abs() < 1e-2, "pusher still moving: {last:?}");
    let before = &s[s.len() - 6];
    assert!((last[3] - before[3]).abs() < 1e-3, "block still creeping: {} → {}", before[3], last[3]);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_block_pinned_against_a_wall_stops_the_pusher_inside_the_arena() {
    let mut env = pusht();
    // Straight down into the bottom wall (the reference's pusher would squeeze through it).
    let s = roll(env.as_mut(), &[256.0, 307.0, 256.0, 330.0, 0.0, 0.0, 0.0], &[[0.0, 1.0]; 25]);
    for (t, st) in s.iter().enumerate() {
        assert!(env.is_free(st, st[0], st[1]), "step {t}: the pusher is in the block or a wall: {st:?}");
        assert!(block_in_arena(st[2], st[3], st[4]), "step {t}: the block left the arena: {st:?}");
    }
    assert!(s[25][3] > 370.0, "the block did not reach the wall: {:?}", s[25]);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn success_compares_the_pusher_and_the_body_origin_within_20_px_and_pi_over_9() {
    let env = pusht();
    let goal = [200.0, 300.0, 256.0, 256.0, 3.0, 0.0, 0.0];
    let with = |i: usize, d: f32| {
        let mut s = goal;
        s[i] += d;
        s
    };
    assert!(env.is_success(&with(2, 19.9), &goal));
    assert!(!env.is_success(&with(2, 20.1), &goal));
    assert!(!env.is_success(&with(0, 20.1), &goal), "the pusher's position counts");
    assert!(env.is_success(&with(5, 500.0), &goal), "velocities do not count");
    assert!(env.is_success(&with(4, 0.34), &goal));
    assert!(!env.is_success(&with(4, -0.36), &goal));
    // Wrapped: 3.0 and 3.0 + 0.3 − 2π are 0.3 apart.
    assert!(env.is_success(&with(4, 0.3 - std::f32::consts::TAU), &goal));
}

const EPISODES: usize = 12;
const STEPS: usize = 100;

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn expert_episodes_move_the_block_in_most_frames_and_stay_in_bounds() {
    let mut env = pusht();
    let (mut expert, mut random) = (0.0, 0.0);
    for e in 0..EPISODES as u64 {
        let t = expert_trajectory(env.as_mut(), 100 + e, STEPS).unwrap();
        assert_eq!((t.states.len(), t.actions.len()), (STEPS + 1, STEPS));
        for (i, s) in t.states.iter().enumerate() {
            assert!(env.is_free(s, s[0], s[1]), "episode {e} step {i}: pusher in the block or a wall: {s:?}");
            assert!(block_in_arena(s[2], s[3], s[4]), "episode {e} step {i}: block out of the arena: {s:?}");
        }
        assert!(t.actions.iter().flatten().all(|a| (-1.0..=1.0).contains(a)));
        expert += block_moving_fraction(&t.states) / EPISODES as f32;
        random += block_moving_fraction(&env.random_trajectory(100 + e, STEPS).unwrap().states) / EPISODES as f32;
    }
    eprintln!("block moving: expert {expert:.3}, random {random:.3}");
    assert!(expert > 0.6, "the expert moved the block in only {:.0} % of the frames", 100.0 * expert);
    assert!(expert > random + 0.2, "expert {expert} vs random {random}");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn expert_actions_have_the_documented_spread() {
    // NOISE_STD is 0.2 of the actions' std, the units the models see.
    let mut env = pusht();
    let actions: Vec<[f32; 2]> =
        (0..EPISODES as u64).flat_map(|e| expert_trajectory(env.as_mut(), 200 + e, STEPS).unwrap().actions).collect();
    for i in 0..2 {
        let n = actions.len() as f32;
        let mean = actions.iter().map(|a| a[i]).sum::<f32>() / n;
        let std = (actions.iter().map(|a| (a[i] - mean) * (a[i] - mean)).sum::<f32>() / n).sqrt();
        eprintln!("action {i}: mean {mean:.3}, std {std:.3}");
        assert!(
            (std / pusht_expert::ACTION_STD - 1.0).abs() < 0.2,
            "component {i}: std {std} vs ACTION_STD {}",
            pusht_expert::ACTION_STD
        );
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn expert_episodes_are_reproducible_from_their_seed() {
    let mut env = pusht();
    let a = expert_trajectory(env.as_mut(), 7, 60).unwrap();
    env.reset(3);
    let b = expert_trajectory(env.as_mut(), 7, 60).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, expert_trajectory(env.as_mut(), 8, 60).unwrap());
    // Replaying the actions from the first state gives the states back.
    assert_eq!(roll(env.as_mut(), &a.states[0], &a.actions), a.states);
    // A dataset's episode e is the expert's episode of derive_seed(seed, e), and the file says
    // which policy made it.
    let (seed, steps) = (11, 20);
    let d =
        dataset::generate_with_policy(EnvKind::Pusht, Policy::Expert, Frames::Stored, 3, steps, seed, 16, 0.0, |_| {})
            .unwrap();
    assert_eq!(d.policy, Policy::Expert);
    for e in 0..3 {
        let t = expert_trajectory(env.as_mut(), rng::derive_seed(seed, e as u64), steps).unwrap();
        for (i, s) in t.states.iter().enumerate() {
            assert_eq!(d.state(e, i), s.as_slice(), "episode {e} state {i}");
        }
    }
    let back = Dataset::from_safetensors(&d.to_safetensors().unwrap()).unwrap();
    assert_eq!(back, d);
    assert!(back.block_moving_fraction().is_some());
}

/// sha256 of an expert episode's states and actions (f32 bits), recorded natively: the same in
/// wasm.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn expert_episodes_are_the_same_natively_and_in_wasm() {
    use sha2::{Digest, Sha256};
    let t = expert_trajectory(pusht().as_mut(), 5, 60).unwrap();
    let mut h = Sha256::new();
    t.states.iter().flatten().chain(t.actions.iter().flatten()).for_each(|v| h.update(v.to_bits().to_le_bytes()));
    let got = format!("{:x}", h.finalize());
    assert_eq!(got, "b29400c6ca927016436d8ba403928968b937888d08739f8c805eeb9e25aad071", "expert episode fingerprint");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn datasets_without_a_policy_read_as_random() {
    let d = dataset::generate(EnvKind::Pusht, 2, 4, 0, 16, |_| {}).unwrap();
    assert_eq!(d.policy, Policy::Random);
    assert_eq!(d.metadata()["policy"], "random");
    // An older file: the same tensors, no `policy` key; and a file with an unknown policy.
    let bytes = d.to_safetensors().unwrap();
    let tensors = safetensors::SafeTensors::deserialize(&bytes).unwrap().tensors();
    let with_meta =
        |meta| safetensors::serialize(tensors.iter().map(|(n, v)| (n.clone(), v.clone())), Some(meta)).unwrap();
    let mut meta = d.metadata();
    meta.remove("policy");
    assert_eq!(Dataset::from_safetensors(&with_meta(meta)).unwrap(), d);
    let mut meta = d.metadata();
    meta.insert("policy".into(), "greedy".into());
    let bad = with_meta(meta);
    assert!(Dataset::from_safetensors(&bad).unwrap_err().to_string().contains("policy 'greedy'"));
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_expert_policy_is_refused_for_other_envs() {
    for kind in [EnvKind::Wall, EnvKind::Umaze, EnvKind::Medium, EnvKind::Teleport] {
        let err = dataset::generate_with_policy(kind, Policy::Expert, Frames::Stored, 2, 4, 0, 16, 0.0, |_| {})
            .unwrap_err()
            .to_string();
        assert!(err.contains("only for pusht") && err.contains(kind.name()), "{kind}: {err}");
        let err = expert_trajectory(make(kind).as_mut(), 0, 4).unwrap_err().to_string();
        assert!(err.contains("only for pusht"), "{kind}: {err}");
    }
    let err = dataset::generate_with_policy(EnvKind::Pusht, Policy::Expert, Frames::Stored, 2, 4, 0, 16, 0.5, |_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("random policy"), "{err}");
    assert_eq!("Expert".parse::<Policy>().unwrap(), Policy::Expert);
    assert!("greedy".parse::<Policy>().is_err());
}

/// `gen-data --policy expert` for another env fails with one clear line; for pusht it writes an
/// expert dataset and reports the moving-block fraction.
#[cfg(all(not(target_arch = "wasm32"), feature = "cli"))]
#[test]
fn gen_data_takes_a_policy_and_refuses_expert_outside_pusht() {
    use std::process::Command;
    use straightedge::env::dataset::PaperData;
    let dir = std::env::temp_dir().join(format!("straightedge-pusht-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out_path = dir.join("expert.safetensors");
    let out = out_path.to_str().unwrap();
    let run = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_straightedge")).args(args).output().unwrap();
    let bad =
        run(&["gen-data", "--env", "wall", "--policy", "expert", "--episodes", "2", "--steps", "3", "--out", out]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("--policy expert is for --env pusht only"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let bad =
        run(&["gen-data", "--env", "pusht", "--policy", "greedy", "--episodes", "2", "--steps", "3", "--out", out]);
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("random"));
    let ok = run(&[
        "gen-data",
        "--env",
        "pusht",
        "--policy",
        "expert",
        "--episodes",
        "3",
        "--steps",
        "30",
        "--image-size",
        "16",
        "--out",
        out,
    ]);
    let err = String::from_utf8_lossy(&ok.stderr);
    assert!(ok.status.success(), "{err}");
    assert!(err.contains("the block moves in") && err.contains("episodes/s"), "{err}");
    let d = Dataset::from_safetensors(&std::fs::read(out).unwrap()).unwrap();
    assert_eq!((d.policy, d.episodes, d.steps, d.frames), (Policy::Expert, 3, 30, Frames::Stored));
    // --frames rendered keeps the states only; the frames read back as the stored file's.
    let rendered_path = dir.join("rendered.safetensors");
    let args = ["gen-data", "--env", "pusht", "--policy", "expert", "--episodes", "3", "--steps", "30"];
    let ok =
        run(&[&args[..], &["--image-size", "16", "--frames", "rendered", "--out", rendered_path.to_str().unwrap()]]
            .concat());
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let r = Dataset::from_safetensors(&std::fs::read(&rendered_path).unwrap()).unwrap();
    assert_eq!((r.frames, r.obs.len(), &r.states), (Frames::Rendered, 0, &d.states));
    assert_eq!(r.frame(2, 30), d.frame(2, 30));
    // --paper takes the data's make-up from the crate and refuses it beside it (--episodes N
    // keeps its first N episodes); without it the sizes are needed.
    let bad = run(&["gen-data", "--env", "pusht", "--paper", "--steps", "30", "--out", out]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("--paper") && err.contains("--steps"), "{err}");
    let ok = run(&["gen-data", "--env", "pusht", "--paper", "--episodes", "3", "--image-size", "16", "--out", out]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let p = Dataset::from_safetensors(&std::fs::read(out).unwrap()).unwrap();
    let paper = PaperData::of(EnvKind::Pusht);
    assert_eq!((p.episodes, p.steps, p.policy, p.frames), (3, paper.steps, paper.policy, paper.frames));
    let bad = run(&["gen-data", "--env", "wall", "--steps", "3", "--out", out]);
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && err.contains("--episodes"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
