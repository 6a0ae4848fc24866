//! Physics invariants under 10,000+ random actions per environment, including extreme and
//! non-finite ones: the agent never ends inside a wall or outside the arena, NaN/∞ actions are
//! rejected without changing the state, the teleport fires exactly when it should, and the T
//! does not drift when nothing touches it.

use straightedge::env::maze::{TELEPORT_LANDING_X, TELEPORT_X};
use straightedge::env::pusht::{self, t_boxes};
use straightedge::env::rng::{self, Rng};
use straightedge::env::{make, wall, EnvKind};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

const STEPS: usize = 10_000;

fn random_action(r: &mut Rng) -> [f32; 2] {
    let pick = |r: &mut Rng| match rng::index(r, 24) {
        0 | 1 => 1e9,
        2 | 3 => -1e9,
        4 | 5 => 3.0,
        6 | 7 => -3.0,
        8 => f32::NAN,
        9 => f32::INFINITY,
        _ => rng::uniform(r, -2.5, 2.5),
    };
    [pick(r), pick(r)]
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn agent_never_passes_through_a_wall_or_leaves_the_arena() {
    for kind in EnvKind::ALL {
        let mut env = make(kind);
        let mut r = rng::rng(99);
        env.reset(0);
        for t in 0..STEPS {
            if t % 500 == 0 {
                env.reset(t as u64);
            }
            let before = env.state();
            let action = random_action(&mut r);
            let s = match env.step(action) {
                Ok(step) => step.state,
                Err(e) => {
                    assert!(
                        action.iter().any(|v| !v.is_finite()),
                        "{kind} step {t}: finite action {action:?} refused: {e}"
                    );
                    assert_eq!(env.state(), before, "{kind} step {t}: a refused action changed the state");
                    continue;
                }
            };
            assert!(action.iter().all(|v| v.is_finite()), "{kind} step {t}: non-finite action {action:?} accepted");
            assert!(env.is_free(&s, s[0], s[1]), "{kind} step {t}: agent at ({}, {}) is in a wall: {s:?}", s[0], s[1]);
            if kind == EnvKind::Wall {
                // Crossing the wall's band is only possible through the door.
                let side = |x: f32| x < wall::WALL_X0;
                if side(before[0]) != side(s[0]) {
                    let door = (s[2] - wall::DOOR_HALF, s[2] + wall::DOOR_HALF);
                    assert!(
                        before[1] >= door.0 && before[1] <= door.1 || s[1] >= door.0 && s[1] <= door.1,
                        "{kind} step {t}: crossed outside the door"
                    );
                }
            }
            if kind == EnvKind::Pusht {
                let lo = pusht::WALL - 3.0;
                let hi = pusht::ARENA - pusht::WALL + 3.0;
                for b in t_boxes(s[2], s[3], s[4]) {
                    for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                        let x = b.cx + b.cos * sx * b.hx - b.sin * sy * b.hy;
                        let y = b.cy + b.sin * sx * b.hx + b.cos * sy * b.hy;
                        assert!(
                            x > lo && x < hi && y > lo && y < hi,
                            "pusht step {t}: block corner ({x}, {y}) left the arena"
                        );
                    }
                }
            }
        }
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn non_finite_actions_are_rejected_and_change_nothing() {
    for kind in EnvKind::ALL {
        let mut env = make(kind);
        env.reset(4);
        for bad in [[f32::NAN, 0.0], [0.0, f32::INFINITY], [f32::NEG_INFINITY, f32::NAN]] {
            let before = env.state();
            let e = env.step(bad).unwrap_err().to_string();
            assert!(e.contains("non-finite"), "{kind}: message '{e}'");
            assert_eq!(env.state(), before, "{kind}: a rejected action moved the state");
        }
        let s = env.state();
        let mut nan_state = s.clone();
        nan_state[0] = f32::NAN;
        assert!(env.set_state(&nan_state).is_err(), "{kind}: NaN state accepted");
        assert_eq!(env.state(), s);
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn teleport_fires_exactly_when_the_right_wall_is_reached() {
    let mut env = make(EnvKind::Teleport);
    let mut r = rng::rng(5);
    let mut fired = 0;
    for t in 0..STEPS {
        if t % 200 == 0 {
            env.reset(t as u64);
        }
        // Bias to the right so the rule is exercised often.
        let a = [rng::uniform(&mut r, -0.6, 1.0), rng::uniform(&mut r, -1.0, 1.0)];
        let before = env.state();
        let step = env.step(a).unwrap();
        let s = &step.state;
        assert!(s[0] <= TELEPORT_X, "step {t}: x = {} is past the trigger", s[0]);
        if step.teleported {
            fired += 1;
            assert!(s[0] < 2.0, "step {t}: teleport did not land on the left (x = {})", s[0]);
            // Only the right arm (x near 3) can reach the trigger within one step.
            assert!(before[0] > 2.5, "step {t}: teleported from x = {}", before[0]);
        } else {
            // Without a teleport, x moves continuously (about 5 units/s · 0.05 s at most; the
            // clip applies after each physics step, so a little more within one).
            assert!((s[0] - before[0]).abs() <= 0.3, "step {t}: x jumped by {} without a teleport", s[0] - before[0]);
        }
    }
    assert!(fired > 20, "the teleport fired only {fired} times");
    // At the moment it fires, vx becomes |vx|: coasting into the wall keeps moving right after.
    env.set_state(&[TELEPORT_X - 0.01, 2.0, 2.0, 0.0]).unwrap();
    let step = env.step([0.0, 0.0]).unwrap();
    assert!(step.teleported && step.state[2] > 0.0 && step.state[0] < 1.0, "{:?}", step);
    // Just short of the trigger and moving away, nothing happens.
    env.set_state(&[TELEPORT_X - 0.05, 2.0, -1.0, 0.0]).unwrap();
    assert!(!env.step([0.0, 0.0]).unwrap().teleported);
    // The same dynamics without the rule never jump.
    let mut umaze = make(EnvKind::Umaze);
    umaze.reset(0);
    for _ in 0..200 {
        let s = umaze.step([1.0, 0.3]).unwrap();
        assert!(!s.teleported);
    }
    const { assert!(TELEPORT_LANDING_X < 1.0) };
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn t_block_does_not_drift_when_untouched() {
    let mut env = make(EnvKind::Pusht);
    let mut r = rng::rng(8);
    let mut untouched = 0;
    let mut moved = 0;
    for t in 0..STEPS {
        if t % 300 == 0 {
            env.reset(t as u64 + 1);
        }
        let before = env.state();
        let s = env.step([rng::uniform(&mut r, -1.0, 1.0), rng::uniform(&mut r, -1.0, 1.0)]).unwrap().state;
        let dist = |st: &[f32]| {
            t_boxes(st[2], st[3], st[4]).iter().map(|b| b.signed_distance(st[0], st[1])).fold(f32::INFINITY, f32::min)
        };
        // Far from the block before and after the step (the pusher moves < 50 px a step).
        if dist(&before) > pusht::AGENT_RADIUS + 60.0 && dist(&s) > pusht::AGENT_RADIUS + 60.0 {
            untouched += 1;
            assert_eq!(&s[2..5], &before[2..5], "step {t}: the untouched block moved");
        }
        if s[2..5] != before[2..5] {
            moved += 1;
        }
    }
    assert!(untouched > 1000, "only {untouched} untouched steps");
    assert!(moved > 50, "the block moved in only {moved} steps: pushing does not work");
}
