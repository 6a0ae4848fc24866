#!/usr/bin/env python3
"""Scripted PushT pushes through the reference (gym-pusht, pymunk) and through ours.

Each case places the T at a pose, the pusher a little outside a contact point on the T's edge,
and pushes along a direction (fixed in the T's frame at the start) for some env steps, then
releases (zero actions: the PD controller brings the pusher to rest). It prints, per case, the
block's displacement (of its state x, y: the body origin, the midpoint of the crossbar's outer
edge), its rotation and the pusher's travel, ours against the reference, and the ratio; and the
largest distance between our block and the reference's at any step of the case.

Actions are ours: target = pusher + 100 * action, fixed for the step (DINO-WM's relative
actions, action_scale 100); the reference is stepped with that absolute target.

Not part of CI. Needs gym-pusht in a Python environment and our example built:

    python3 -m venv /tmp/pushtref && /tmp/pushtref/bin/pip install gym-pusht
    cargo build --release --example pusht_rollout
    /tmp/pushtref/bin/python scripts/research/compare-pusht.py

Options: --ours PATH (the example binary; default target/release/examples/pusht_rollout, also
looked for under crate/target), --json (print the rows as JSON instead of a table).
"""

import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
AGENT_RADIUS = 15.0
GAP = 8.0  # px between the pusher and the contact point at the start

# (name, block pose (x, y, angle), contact point and push direction in the T's frame
# (origin: midpoint of the crossbar's outer edge; crossbar y in [0, 30], stem y in [30, 120];
# centre of gravity at (0, 45)), action magnitude, push steps, release steps)
CASES = [
    ("crossbar top, centre, push down", (256, 150, 0.0), (0, 0), (0, 1), 0.5, 8, 3),
    ("crossbar top, centre, fast", (256, 60, 0.0), (0, 0), (0, 1), 1.0, 6, 3),
    ("crossbar top, centre, slow", (256, 150, 0.0), (0, 0), (0, 1), 0.2, 12, 3),
    ("stem end, push up", (256, 300, 0.0), (0, 120), (0, -1), 0.5, 8, 3),
    ("stem side at the CoG, push right", (220, 200, 0.0), (-15, 45), (1, 0), 0.5, 8, 3),
    ("crossbar top, 40 px off centre", (256, 150, 0.0), (40, 0), (0, 1), 0.5, 8, 3),
    ("stem side low (y 100), push right", (220, 200, 0.0), (-15, 100), (1, 0), 0.5, 8, 3),
    ("crossbar end, push left", (300, 200, 0.0), (60, 15), (-1, 0), 0.5, 8, 3),
    ("under the left arm, push up", (256, 250, 0.0), (-40, 30), (0, -1), 0.5, 8, 3),
    ("rotated T (1 rad), crossbar top, 30 px off", (256, 220, 1.0), (-30, 0), (0, 1), 0.5, 8, 3),
    ("rotated T (-2 rad), stem end, push", (256, 256, -2.0), (5, 120), (0, -1), 0.5, 8, 3),
    ("crossbar top, diagonal push", (256, 150, 0.0), (20, 0), (0.6, 0.8), 0.5, 8, 3),
    ("crossbar corner, push down", (256, 150, 0.0), (57, 0), (0, 1), 0.5, 8, 3),
    ("rotated T (2.5 rad), crossbar end, push", (300, 300, 2.5), (-60, 20), (1, 0), 0.7, 6, 3),
]


def rot(a, v):
    c, s = math.cos(a), math.sin(a)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def case_setup(case):
    """Start state [ax, ay, bx, by, angle, 0, 0] and the action list of a case."""
    _, (bx, by, ang), c, d, mag, n_push, n_release = case
    n = math.hypot(*d)
    d = (d[0] / n, d[1] / n)
    cw = rot(ang, c)
    dw = rot(ang, d)
    ax = bx + cw[0] - dw[0] * (AGENT_RADIUS + GAP)
    ay = by + cw[1] - dw[1] * (AGENT_RADIUS + GAP)
    actions = [[mag * dw[0], mag * dw[1]]] * n_push + [[0.0, 0.0]] * n_release
    return [ax, ay, bx, by, ang, 0.0, 0.0], actions


def run_reference(state, actions):
    import gymnasium as gym
    import gym_pusht  # noqa: F401  (registers the env)

    env = gym.make("gym_pusht/PushT-v0", obs_type="state").unwrapped
    env.reset(seed=0)
    env.agent.position = tuple(state[:2])
    env.agent.velocity = (0.0, 0.0)
    # Angle first, then position: the body's position is then exactly the one given (DINO-WM's
    # non-legacy _set_state order; setting the angle turns the body about its centre of gravity).
    env.block.angle = state[4]
    env.block.position = tuple(state[2:4])
    env.block.velocity = (0.0, 0.0)
    env.block.angular_velocity = 0.0
    states = [ref_state(env)]
    for a in actions:
        p = env.agent.position
        env.step(np.array([p[0] + 100.0 * a[0], p[1] + 100.0 * a[1]]))
        states.append(ref_state(env))
    return states


def ref_state(env):
    a, b, v = env.agent.position, env.block.position, env.agent.velocity
    return [a[0], a[1], b[0], b[1], env.block.angle, v[0], v[1]]


def find_ours(path):
    if path:
        return path
    for p in ["target/release/examples/pusht_rollout", "crate/target/release/examples/pusht_rollout"]:
        full = os.path.join(HERE, "..", "..", p)
        if os.path.exists(full):
            return full
    sys.exit("build the example first: cargo build --release --example pusht_rollout (or pass --ours)")


def run_ours(binary, setups):
    payload = json.dumps([{"state": s, "actions": a} for s, a in setups])
    out = subprocess.run([binary], input=payload, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def motion(states):
    s0, s1 = states[0], states[-1]
    disp = math.hypot(s1[2] - s0[2], s1[3] - s0[3])
    turn = wrap(s1[4] - s0[4])
    travel = math.hypot(s1[0] - s0[0], s1[1] - s0[1])
    return disp, turn, travel


def ratio(ours, ref, floor):
    return f"{ours / ref:.2f}" if abs(ref) > floor else "-"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ours", help="path of the pusht_rollout example binary")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    setups = [case_setup(c) for c in CASES]
    ours = run_ours(find_ours(args.ours), setups)
    rows = []
    for case, (state, actions), o in zip(CASES, setups, ours):
        r = run_reference(state, actions)
        (od, ot, oa), (rd, rt, ra) = motion(o), motion(r)
        gap = max(math.hypot(a[2] - b[2], a[3] - b[3]) for a, b in zip(o, r))
        rows.append(dict(case=case[0], ours_disp=od, ref_disp=rd, ours_rot=ot, ref_rot=rt, ours_travel=oa, ref_travel=ra, gap=gap))
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print("| case | block disp. ours / ref (px) | ratio | rotation ours / ref (rad) | ratio | pusher travel ours / ref (px) | ratio | largest gap on the way (px) |")
    print("|---|---|---|---|---|---|---|---|")
    for w in rows:
        print(
            f"| {w['case']} | {w['ours_disp']:.1f} / {w['ref_disp']:.1f} | {ratio(w['ours_disp'], w['ref_disp'], 0.5)} "
            f"| {w['ours_rot']:+.3f} / {w['ref_rot']:+.3f} | {ratio(w['ours_rot'], w['ref_rot'], 0.02)} "
            f"| {w['ours_travel']:.1f} / {w['ref_travel']:.1f} | {ratio(w['ours_travel'], w['ref_travel'], 0.5)} | {w['gap']:.1f} |"
        )
    worst = []
    for w in rows:
        if w["ref_disp"] > 0.5:
            worst.append(abs(w["ours_disp"] / w["ref_disp"] - 1))
        if abs(w["ref_rot"]) > 0.02:
            worst.append(abs(w["ours_rot"] / w["ref_rot"] - 1))
    print(f"\nlargest relative difference (displacement and rotation): {100 * max(worst):.1f} %")


if __name__ == "__main__":
    main()
