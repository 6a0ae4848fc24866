#!/usr/bin/env python3
"""Compares Straightedge's Wall step (crate/src/env/wall.rs) with DINO-WM's Wall.

Not part of CI. Three simulators take the same start states and the same actions:

  ref     DINO-WM's step, ported line for line from env/wall/envs/wall.py
          (DotWall._calculate_next_position: position + 2 * action, then check_wall_intersect)
          and env/wall/envs/utils.py (check_wall_intersect, check_vertical_wall_intersect,
          check_horizontal_wall_intersect), with its Wall config (wall_env_wrapper.py
          DEFAULT_CFG: fix_wall_location 32, fix_door_location 30, wall_width 6, door_space 4,
          border_wall_loc 5, img_size 65). It runs in the reference's own coordinates (pixel i's
          centre at i), in float64, with its slope-intercept formulas and its NaNs; it is shown
          in ours (+ 0.5).
  ours    wall.rs's step. By default a Python mirror of it (PYTHON, float32, the same operations
          in the same order), labelled "ours (py mirror)". With --ours-json FILE, the states of
          the real Rust step instead, read from FILE, labelled "ours (Rust)", and the mirror's
          largest distance from them is printed. The CLI has no command that steps an env with
          given actions; FILE is what scripts/maze-trace.mjs prints (it runs any env through
          pkg-node/):
              python3 scripts/compare-wall.py --write-jobs /tmp/wall-jobs.json
              node scripts/maze-trace.mjs < /tmp/wall-jobs.json > /tmp/wall-ours.json
              python3 scripts/compare-wall.py --ours-json /tmp/wall-ours.json
  old     the step wall.rs had before it ported the reference's (sub-steps of 0.25 px, stop at
          the last one at least 1 px from a wall; door at 30 +- 4), a Python mirror, for the
          record.

It prints:
  cases   from (20, door + dy) in the reference's coordinates ((20.5, door + dy) in ours, each
          simulator's own door), 12 steps of action (1, 0), for dy = 0, +4.5 and -4.5;
  walks   20 walks of 50 steps from uniform starts in the left room (the reference's
          generate_random_state range, x in [7.4, 25.6], y in [7.4, 56.6]), headings i.i.d. von
          Mises around +x (kappa 5), step lengths N(1, 0.4) truncated to [0.2, 1.8] (numpy seed
          --seed): per walk, the largest |ours - ref| and |old - ref| over all steps and both
          coordinates, and whether each reaches the right room (x past the right face);
  edges   the two exact-equality moves where ours departs from the reference on purpose (see
          wall.rs's module docs).

Run (numpy only):
    python3 -m venv /tmp/wallref && /tmp/wallref/bin/pip install numpy
    /tmp/wallref/bin/python scripts/compare-wall.py [--seed S] [--ours-json FILE] [--write-jobs FILE]
"""

import argparse
import json
import sys

import numpy as np

# ── The reference (DINO-WM), in its coordinates ──

REF_WALL_X = 32  # fix_wall_location
REF_HOLE_Y = 30  # fix_door_location
REF_WALL_WIDTH = 6
REF_DOOR_SPACE = 4
REF_BORDER_WALL_LOC = 5
REF_IMG_SIZE = 65
OFFSET = 0.5  # ours = reference + OFFSET


def ref_vertical(pos1, pos2, wall_x, hole_y, door_space):
    """check_vertical_wall_intersect."""
    if np.sign(pos1[0] - wall_x) * np.sign(pos2[0] - wall_x) <= 0.1:
        d = pos2 - pos1
        a = d[1] / d[0]
        b = pos1[1] - a * pos1[0]
        y = a * wall_x + b
        if hole_y is None or y < hole_y - door_space or y > hole_y + door_space:
            return np.array([wall_x, y], dtype=np.float64)
        return None
    return None


def ref_horizontal(pos1, pos2, wall_y, hole_x, door_space):
    """check_horizontal_wall_intersect."""
    if np.sign(pos1[1] - wall_y) * np.sign(pos2[1] - wall_y) <= 0.1:
        d = pos2 - pos1
        a = d[1] / d[0]
        b = pos1[1] - a * pos1[0]
        x = (wall_y - b) / a
        if hole_x is None or x < hole_x - door_space or x > hole_x + door_space:
            return np.array([x, wall_y], dtype=np.float64)
        return None
    return None


def ref_check_wall_intersect(pos1, pos2, wall_x, hole_y, wall_width, door_space, border_wall_loc, img_size):
    """check_wall_intersect: (intersect, intersect_w_noise), or (None, None)."""
    left_wall_corner, right_wall_corner = wall_x - wall_width // 2, wall_x + wall_width // 2
    door_bot, door_top = hole_y - door_space, hole_y + door_space

    if pos2[1] - pos1[1] > 0 and pos2[1] > door_top and pos1[1] < door_top:
        intersect = ref_horizontal(pos1, pos2, door_top, None, door_space)
        if intersect is not None and left_wall_corner <= intersect[0] and intersect[0] <= right_wall_corner:
            noise = np.ones(2) * 0.5
            noise[1] = abs(noise[1]) * -1
            return intersect, intersect + noise

    if pos2[1] - pos1[1] < 0 and pos2[1] < door_bot and pos1[1] > door_bot:
        intersect = ref_horizontal(pos1, pos2, door_bot, None, door_space)
        if intersect is not None and left_wall_corner <= intersect[0] and intersect[0] <= right_wall_corner:
            noise = np.ones(2) * 0.5
            noise[1] = abs(noise[1])
            return intersect, intersect + noise

    left_wall, left_hole = border_wall_loc - 1, None
    right_wall, right_hole = img_size - border_wall_loc, None
    if wall_x > pos1[0]:
        right_wall, right_hole = wall_x - wall_width // 2, hole_y
    else:
        left_wall, left_hole = wall_x + wall_width // 2, hole_y
    top_wall, top_hole = border_wall_loc - 1, None
    bot_wall, bot_hole = img_size - border_wall_loc, None

    vertical = ref_vertical(pos1, pos2, left_wall, left_hole, door_space)
    if vertical is None:
        vertical = ref_vertical(pos1, pos2, right_wall, right_hole, door_space)
    horizontal = ref_horizontal(pos1, pos2, top_wall, top_hole, door_space)
    if horizontal is None:
        horizontal = ref_horizontal(pos1, pos2, bot_wall, bot_hole, door_space)

    if vertical is not None:
        vertical_noise = np.ones(2) * 0.5
        vertical_noise[0] = abs(vertical_noise[0]) * np.sign(pos1[0] - vertical[0])
    if horizontal is not None:
        horizontal_noise = np.ones(2) * 0.5
        horizontal_noise[1] = abs(horizontal_noise[1]) * np.sign(pos1[1] - horizontal[1])

    if vertical is not None and horizontal is not None:
        if np.linalg.norm(pos1 - vertical) < np.linalg.norm(pos1 - horizontal):
            intersect, noise = vertical, vertical_noise
        else:
            intersect, noise = horizontal, horizontal_noise
    elif vertical is not None:
        intersect, noise = vertical, vertical_noise
    elif horizontal is not None:
        intersect, noise = horizontal, horizontal_noise
    else:
        return None, None

    w = intersect + noise
    w[0] = np.clip(w[0], left_wall, right_wall)  # torch.clamp (NaN stays NaN)
    w[1] = np.clip(w[1], top_wall, bot_wall)
    if w[0] <= left_wall:
        w[0] = left_wall + 0.3
    if w[0] >= right_wall:
        w[0] = right_wall - 0.3
    if w[1] <= top_wall:
        w[1] = top_wall + 0.3
    if w[1] >= bot_wall:
        w[1] = bot_wall - 0.3
    return intersect, w


def ref_step(pos, action):
    """DotWall.step's position: _calculate_next_position."""
    nxt = pos + np.asarray(action, dtype=np.float64) * 2
    intersect, w = ref_check_wall_intersect(
        pos, nxt, REF_WALL_X, REF_HOLE_Y, REF_WALL_WIDTH, REF_DOOR_SPACE, REF_BORDER_WALL_LOC, REF_IMG_SIZE
    )
    return w if intersect is not None else nxt


def run_ref(start_ours, actions):
    """States in our coordinates."""
    pos = np.asarray(start_ours, dtype=np.float64) - OFFSET
    out = [pos + OFFSET]
    with np.errstate(all="ignore"):
        for a in actions:
            pos = ref_step(pos, a)
            out.append(pos + OFFSET)
    return np.array(out)


# ── Ours: a Python mirror of crate/src/env/wall.rs (float32) ──

F = np.float32
BORDER_LO, BORDER_HI = F(4.5), F(60.5)
WALL_CENTRE, FACE_X0, FACE_X1 = F(32.5), F(29.5), F(35.5)
DOOR_PASSAGE, PUSH, INSET = F(4.0), F(0.5), F(0.3)
DOOR_Y = F(30.5)


def in_door(door_y, y):
    return door_y - DOOR_PASSAGE <= y <= door_y + DOOR_PASSAGE


def sign(v):
    return F(1) if v > 0 else F(-1) if v < 0 else F(0)


def meets(a, b):
    return not ((a > 0 and b > 0) or (a < 0 and b < 0))


def meet_vertical(p, q, line, door):
    dx = q[0] - p[0]
    if not meets(p[0] - line, q[0] - line) or dx == 0:
        return None
    y = p[1] + (q[1] - p[1]) * ((line - p[0]) / dx)
    if door is not None and in_door(door, y):
        return None
    return (line, y)


def meet_horizontal(p, q, line):
    dy = q[1] - p[1]
    if not meets(p[1] - line, q[1] - line) or dy == 0:
        return None
    return (p[0] + (q[0] - p[0]) * ((line - p[1]) / dy), line)


def next_position(door_y, p, q):
    door_lo, door_hi = door_y - DOOR_PASSAGE, door_y + DOOR_PASSAGE
    if q[1] > p[1] and q[1] > door_hi and p[1] <= door_hi:
        c = meet_horizontal(p, q, door_hi)
        if c is not None and FACE_X0 <= c[0] <= FACE_X1:
            return (c[0] + PUSH, c[1] - PUSH)
    if q[1] < p[1] and q[1] < door_lo and p[1] >= door_lo:
        c = meet_horizontal(p, q, door_lo)
        if c is not None and FACE_X0 <= c[0] <= FACE_X1:
            return (c[0] + PUSH, c[1] + PUSH)
    if WALL_CENTRE > p[0]:
        (left, left_door), (right, right_door) = (BORDER_LO, None), (FACE_X0, door_y)
    else:
        (left, left_door), (right, right_door) = (FACE_X1, door_y), (BORDER_HI, None)
    v = meet_vertical(p, q, left, left_door) or meet_vertical(p, q, right, right_door)
    h = meet_horizontal(p, q, BORDER_LO) or meet_horizontal(p, q, BORDER_HI)
    d2 = lambda c: (p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1])
    if v is not None and h is not None:
        (c, push) = (v, (sign(p[0] - v[0]) * PUSH, PUSH)) if d2(v) < d2(h) else (h, (PUSH, sign(p[1] - h[1]) * PUSH))
    elif v is not None:
        c, push = v, (sign(p[0] - v[0]) * PUSH, PUSH)
    elif h is not None:
        c, push = h, (PUSH, sign(p[1] - h[1]) * PUSH)
    else:
        return q

    def inset(x, lo, hi):
        x = min(max(x, lo), hi)
        return lo + INSET if x <= lo else hi - INSET if x >= hi else x

    return (inset(c[0] + push[0], left, right), inset(c[1] + push[1], BORDER_LO, BORDER_HI))


def free(door_y, x, y):
    """wall.rs's WallEnv::free."""
    inside = lambda v: BORDER_LO < v < BORDER_HI
    return inside(x) and inside(y) and not (FACE_X0 <= x <= FACE_X1 and not in_door(door_y, y))


def clip_action(a):
    return tuple(min(max(F(v), F(-2)), F(2)) for v in a)


def run_ours(start, actions, door_y=DOOR_Y):
    p = (F(start[0]), F(start[1]))
    out = [p]
    for a in actions:
        ax, ay = clip_action(a)
        p = next_position(door_y, p, (p[0] + F(2) * ax, p[1] + F(2) * ay))
        out.append(p)
    return np.array(out, dtype=np.float64)


# ── The old wall.rs step (sub-steps, 1 px margin), a Python mirror (float32) ──

OLD_LO, OLD_HI, OLD_X0, OLD_X1, OLD_MARGIN = F(4), F(61), F(29), F(36), F(1)
OLD_DOOR_Y = F(30.0)


def old_free(door_y, x, y):
    lo, hi = OLD_LO + OLD_MARGIN, OLD_HI - OLD_MARGIN
    inside = lo <= x <= hi and lo <= y <= hi
    band = OLD_X0 - OLD_MARGIN <= x <= OLD_X1 + OLD_MARGIN
    return inside and (not band or abs(y - door_y) <= DOOR_PASSAGE)


def run_old(start, actions, door_y=OLD_DOOR_Y):
    x, y = F(start[0]), F(start[1])
    out = [(x, y)]
    for a in actions:
        ax, ay = clip_action(a)
        dx, dy = F(2) * ax, F(2) * ay
        n = int(min(max(np.ceil(np.sqrt(dx * dx + dy * dy) / F(0.25)), F(1)), F(32)))
        sx, sy = dx / F(n), dy / F(n)
        for _ in range(n):
            nx, ny = x + sx, y + sy
            if not old_free(door_y, nx, ny):
                break
            x, y = nx, ny
        out.append((x, y))
    return np.array(out, dtype=np.float64)


# ── Jobs ──


def truncated_normal(rng, mean, std, lo, hi):
    while True:
        v = rng.normal(mean, std)
        if lo <= v <= hi:
            return v


def make_jobs(seed):
    jobs = []
    start_x = 20 + OFFSET
    for dy in (0.0, 4.5, -4.5):
        jobs.append(
            {"name": f"case dy={dy:+.1f}", "dy": dy, "start_x": start_x, "actions": [[1.0, 0.0]] * 12, "kind": "case"}
        )
    rng = np.random.default_rng(seed)
    pad = 2 * 1.7  # the reference's padding (2 dot_std)
    border_padding = REF_BORDER_WALL_LOC - 1 + pad
    for k in range(20):
        x = rng.uniform(border_padding, REF_WALL_X - REF_WALL_WIDTH // 2 - pad) + OFFSET
        y = rng.uniform(border_padding, REF_IMG_SIZE - 1 - border_padding) + OFFSET
        actions = []
        for _ in range(50):
            heading = rng.vonmises(0.0, 5.0)
            length = truncated_normal(rng, 1.0, 0.4, 0.2, 1.8)
            actions.append([float(F(length * np.cos(heading))), float(F(length * np.sin(heading)))])
        jobs.append({"name": f"walk {k:2d}", "start": [float(F(x)), float(F(y))], "actions": actions, "kind": "walk"})
    # Edge cases: a start on the door's bottom line between the faces, heading down (reached by
    # case dy=-4.5 after 6 steps); exactly vertical moves through the door's top line and into
    # the bottom border.
    six = run_ref([start_x, float(DOOR_Y) - 4.5], [[1.0, 0.0]] * 6)[-1]
    jobs.append({"name": "edge: on door line, down", "start": [float(six[0]), float(six[1])], "actions": [[0.25, -1.0]] * 2, "kind": "edge"})
    jobs.append({"name": "edge: vertical, door top", "start": [31.0, 33.0], "actions": [[0.0, 1.0]] * 2, "kind": "edge"})
    jobs.append({"name": "edge: vertical, border", "start": [10.5, 5.5], "actions": [[0.0, -1.0]] * 2, "kind": "edge"})
    return jobs


def start_of(job, door_y):
    if job["kind"] == "case":
        return [job["start_x"], float(door_y) + job["dy"]]
    return job["start"]


def fmt(p):
    return f"({p[0]:7.3f}, {p[1]:7.3f})"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="numpy seed of the walks")
    ap.add_argument("--ours-json", help="states of the Rust step (scripts/maze-trace.mjs output for --write-jobs)")
    ap.add_argument("--write-jobs", help="write the jobs for scripts/maze-trace.mjs here and exit")
    args = ap.parse_args()
    jobs = make_jobs(args.seed)

    if args.write_jobs:
        out = [{"env": "wall", "state": [*start_of(j, DOOR_Y), float(DOOR_Y)], "actions": j["actions"]} for j in jobs]
        with open(args.write_jobs, "w") as f:
            json.dump(out, f)
        print(f"wrote {len(out)} jobs to {args.write_jobs}", file=sys.stderr)
        return

    rust = None
    if args.ours_json:
        with open(args.ours_json) as f:
            rust = json.load(f)
        if len(rust) != len(jobs):
            sys.exit(f"{args.ours_json} has {len(rust)} results for {len(jobs)} jobs: write the jobs again")

    ours_label = "ours (Rust)" if rust else "ours (py mirror)"
    mirror_vs_rust = 0.0

    def ours_states(i, job):
        nonlocal mirror_vs_rust
        mirror = run_ours(start_of(job, DOOR_Y), job["actions"])
        if rust is None:
            return mirror
        if "error" in rust[i]:
            sys.exit(f"job {i} ({job['name']}): {rust[i]['error']}")
        r = np.array([s[:2] for s in rust[i]["states"]], dtype=np.float64)
        mirror_vs_rust = max(mirror_vs_rust, float(np.max(np.abs(r - mirror))))
        return r

    print(f"Coordinates: ours (reference + {OFFSET}). Door centre: ref {REF_HOLE_Y} (ours {REF_HOLE_Y + OFFSET}), ours {float(DOOR_Y)}, old {float(OLD_DOOR_Y)}.")
    print(f"Faces for the dot's centre: ours {float(FACE_X0)}, {float(FACE_X1)}; border lines {float(BORDER_LO)}, {float(BORDER_HI)}.\n")

    for i, job in enumerate(jobs):
        if job["kind"] != "case":
            continue
        ref = run_ref(start_of(job, REF_HOLE_Y + OFFSET), job["actions"])
        ours = ours_states(i, job)
        old = run_old(start_of(job, OLD_DOOR_Y), job["actions"])
        print(f"{job['name']}: start x {job['start_x']} (ref 20), y = door + {job['dy']}, action (1, 0) x 12")
        print(f"  step  {'ref':>18}  {ours_label:>18}  {'old':>18}")
        for t in range(len(ref)):
            print(f"  {t:4d}  {fmt(ref[t])}  {fmt(ours[t])}  {fmt(old[t])}")
        print(f"  max |ours - ref| = {np.max(np.abs(ours - ref)):.3g}\n")

    print(f"Walks (numpy seed {args.seed}): max |state - ref| over 50 steps; 'right' = reached x > {float(FACE_X1)}")
    print(f"  walk      start               {'|ours-ref|':>10} {'|old-ref|':>10}  right: ref ours old  blocked steps (ref)")
    right = {"ref": 0, "ours": 0, "old": 0}
    worst = 0.0
    reachable_not_free = 0
    for i, job in enumerate(jobs):
        if job["kind"] != "walk":
            continue
        ref = run_ref(job["start"], job["actions"])
        ours = ours_states(i, job)
        old = run_old(job["start"], job["actions"])
        d_ours = float(np.max(np.abs(ours - ref)))
        d_old = float(np.max(np.abs(old - ref)))
        worst = max(worst, d_ours)
        r = [bool(np.any(s[:, 0] > float(FACE_X1))) for s in (ref, ours, old)]
        for k, v in zip(("ref", "ours", "old"), r):
            right[k] += v
        reachable_not_free += sum(not free(DOOR_Y, F(s[0]), F(s[1])) for s in ours)
        steps = np.diff(ref, axis=0)
        intended = 2 * np.array(job["actions"])
        blocked = int(np.sum(np.any(np.abs(steps - intended) > 1e-6, axis=1)))
        yn = lambda b: "yes" if b else " no"
        print(f"  {job['name']}  {fmt(job['start'])}  {d_ours:10.3g} {d_old:10.3g}        {yn(r[0])}  {yn(r[1])} {yn(r[2])}  {blocked}")
    print(f"  reached the right room: ref {right['ref']}/20, {ours_label} {right['ours']}/20, old {right['old']}/20")
    print(f"  largest |ours - ref| over all walks: {worst:.3g}; {ours_label} states refused by free(): {reachable_not_free}")

    print("\nEdges (ours departs from the reference on purpose):")
    for i, job in enumerate(jobs):
        if job["kind"] != "edge":
            continue
        ref = run_ref(job["start"], job["actions"])
        ours = ours_states(i, job)
        a = job["actions"][0]
        print(f"  {job['name']}: from {fmt(job['start'])}, action ({a[0]}, {a[1]}) x {len(job['actions'])}")
        print(f"    ref  {'  '.join(fmt(s) + ('' if free(DOOR_Y, F(s[0]), F(s[1])) else ' (not free)') for s in ref[1:])}")
        print(f"    ours {'  '.join(fmt(s) for s in ours[1:])}")
    if rust is not None:
        print(f"\nlargest |py mirror - Rust| over all jobs: {mirror_vs_rust:.3g}")


if __name__ == "__main__":
    main()
