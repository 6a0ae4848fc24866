#!/usr/bin/env python3
"""Compares Straightedge's PointMaze simulator with the MuJoCo point mass of the paper's code.

Not part of CI. It runs the same start states and action sequences through three simulators and
prints a table (or, with --json, everything as JSON):

  ours    crate/src/env/maze.rs (rapier2d), through the Node package pkg-node/ and
          scripts/research/maze-trace.mjs. pkg-node/ is loaded fresh on every run (nothing is cached), but
          it is only as new as its last build: rebuild it after changing maze.rs
          (source scripts/setup.sh && build_packages); the script warns when it is older.
  paper   the point mass of the paper's env/pointmaze/maze_model.py (D4RL's maze2d), rebuilt
          here as MJCF with the same attributes: Euler integrator, dt 0.01, 20 solver
          iterations, slide joints with damping 1, sphere r 0.1 of density 1000 (mass 4.19),
          motors with gear 100 and ctrlrange [-1, 1], geom margin 0.002, condim 1, walls as
          0.5 x 0.5 x 0.2 boxes at (row + 1, col + 1), the particle body at (1.2, 1.2). One env
          step = clip the velocity to +-5, then frame_skip = 5 physics steps (the velocity is
          clipped once per env step, not after each physics step).
  gym     gymnasium-robotics' PointMaze_UMaze-v3 / PointMaze_Medium-v3 (same point.xml physics),
          given our grid; its env step is ONE physics step (frame_skip 1, velocity clipped before
          each), so one of our steps is 5 of its steps. Skipped if gymnasium-robotics is missing
          or with --no-gym.

The reference needs only PyPI (once):
    python3 -m venv /tmp/mazeref && /tmp/mazeref/bin/pip install mujoco gymnasium-robotics
The paper's mujoco_py ran MuJoCo 2.1; 2.x wheels (2.3.7 checked) take the larger of the two geoms'
contact margins (0.002), the current ones add them (0.004), which changes the wall contact a little. For
the engine closest to the paper's, run the script once more from a venv with a 2.x wheel (no
gymnasium-robotics there, so its column is skipped):
    python3 -m venv /tmp/mazeref2 && /tmp/mazeref2/bin/pip install "mujoco==2.3.7"
Run (from anywhere; needs node on PATH and pkg-node/ built):
    /tmp/mazeref/bin/python scripts/research/compare-maze.py [--json] [--sequences K] [--seed S] [--no-gym]

Coordinates: all states are shown in ours (D4RL grid: row index = x, column = y, cell (r, c)
centred at (r, c)). The paper's qpos is ours - 0.2 (walls at index + 1, body at 1.2);
gymnasium-robotics centres the maze at the origin with y pointing up the rows:
X = y + 0.5 - W/2, Y = H/2 - 0.5 - x (velocities and actions rotate alike).

Measurements (all from the same starts, with the same actions, sampled once per env step):
  decay     free motion along the UMaze's x corridor (y = 3) from v0, no force; tau from a
            least-squares fit of log v(t) = log v0 - t / tau.
  top speed full force (+1, 0) from rest along the same corridor.
  rebound   head on into the wall face x = 3.5 from a 0.01 gap, no force; outgoing / incoming
            normal speed (the largest outward speed after the hit).
  pressed   full force (+1, 0) into that face from the same gap for 10 steps: the ball's overlap
            with the wall at the end (negative: it rests short of the face, held by the margin).
  random    uniform actions in [-1, 1]^2. Free space: the Medium maze's open 2 x 2 block from
            (1.5, 1.5) at rest, only sequences along which the paper's ball stays 0.02 clear of
            every wall (and ours too, else the sequence is dropped and counted). UMaze: uniform free
            starts at rest, and at a uniform velocity in [-5, 5]^2. Error = distance between the
            displacements from the start after N steps, against the paper's.
"""

import argparse
import contextlib
import io
import json
import math
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
UMAZE = ["#####", "#OOO#", "###O#", "#OOO#", "#####"]
MEDIUM = ["########", "#OO##OO#", "#OO#OOO#", "##OOO###", "#OO#OOO#", "#O#OO#O#", "#OOO#OO#", "########"]
LAYOUTS = {"umaze": UMAZE, "medium": MEDIUM}
RADIUS = 0.1
MAX_SPEED = 5.0
FRAME_SKIP = 5
ENV_DT = 0.05
# The paper's qpos = ours - PAPER_OFFSET (walls at grid index + 1, particle body at 1.2).
PAPER_OFFSET = 0.2

DECAY_V0 = [1.0, 2.0, 4.0]
REBOUND_V = [0.5, 1.0, 2.0, 3.0, 4.0, 5.0]
FREE_N = [1, 5, 10]
UMAZE_N = [10, 25, 50]


# ----------------------------------------------------------------------------------------------
# Geometry in our coordinates.


def is_wall(layout, r, c):
    return r < 0 or c < 0 or r >= len(layout) or c >= len(layout[0]) or layout[r][c] == "#"


def clearance(layout, x, y):
    """Distance from the ball's surface to the nearest wall cell (negative: overlap)."""
    r0, c0 = math.floor(x + 0.5), math.floor(y + 0.5)
    best = math.inf
    for r in range(r0 - 2, r0 + 3):
        for c in range(c0 - 2, c0 + 3):
            if is_wall(layout, r, c):
                dx = max(abs(x - r) - 0.5, 0.0)
                dy = max(abs(y - c) - 0.5, 0.0)
                best = min(best, math.hypot(dx, dy) - RADIUS)
    return best


def random_free(layout, rng, margin):
    free = [(r, c) for r, row in enumerate(layout) for c, ch in enumerate(row) if ch != "#"]
    while True:
        r, c = free[rng.integers(len(free))]
        x, y = r + rng.uniform(-0.5, 0.5), c + rng.uniform(-0.5, 0.5)
        if clearance(layout, x, y) >= margin:
            return x, y


# ----------------------------------------------------------------------------------------------
# The paper's point mass (maze_model.py's point_maze(), as D4RL's MJCModel writes it).


def paper_xml(layout):
    walls = "\n".join(
        f'    <geom name="wall_{w}_{h}" conaffinity="1" type="box" material="wall" pos="{w + 1.0} {h + 1.0} 0" size="0.5 0.5 0.2"/>'
        for w, row in enumerate(layout)
        for h, ch in enumerate(row)
        if ch == "#"
    )
    return f"""<mujoco model="point_maze">
  <compiler inertiafromgeom="true" angle="radian" coordinate="local"/>
  <option timestep="0.01" gravity="0 0 0" iterations="20" integrator="Euler"/>
  <default>
    <joint damping="1" limited="false"/>
    <geom friction=".5 .1 .1" density="1000" margin="0.002" condim="1" contype="2" conaffinity="1"/>
  </default>
  <asset>
    <material name="groundplane" rgba="0.2 0.3 0.4 1"/>
    <material name="wall" rgba=".7 .5 .3 1"/>
    <material name="target" rgba=".6 .3 .3 1"/>
  </asset>
  <worldbody>
    <geom name="ground" size="40 40 0.25" pos="0 0 -0.1" type="plane" contype="1" conaffinity="0" material="groundplane"/>
    <body name="particle" pos="1.2 1.2 0">
      <geom name="particle_geom" type="sphere" size="0.1" rgba="0.0 0.0 1.0 0.0" contype="1"/>
      <site name="particle_site" pos="0 0 0" size="0.2" rgba="0.3 0.6 0.3 1"/>
      <joint name="ball_x" type="slide" pos="0 0 0" axis="1 0 0"/>
      <joint name="ball_y" type="slide" pos="0 0 0" axis="0 1 0"/>
    </body>
    <site name="target_site" pos="0 0 0" size="0.2" material="target"/>
{walls}
  </worldbody>
  <actuator>
    <motor joint="ball_x" ctrlrange="-1.0 1.0" ctrllimited="true" gear="100"/>
    <motor joint="ball_y" ctrlrange="-1.0 1.0" ctrllimited="true" gear="100"/>
  </actuator>
</mujoco>
"""


class PaperSim:
    """maze_model.MazeEnv: step = clip action, clip qvel to +-5 (set_state), 5 x mj_step."""

    def __init__(self, layout):
        self.model = mujoco.MjModel.from_xml_string(paper_xml(layout))
        self.data = mujoco.MjData(self.model)

    def set_state(self, s):
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = [s[0] - PAPER_OFFSET, s[1] - PAPER_OFFSET]
        self.data.qvel[:] = s[2:4]
        mujoco.mj_forward(self.model, self.data)

    def state(self):
        q, v = self.data.qpos, self.data.qvel
        return [q[0] + PAPER_OFFSET, q[1] + PAPER_OFFSET, v[0], v[1]]

    def step(self, a):
        self.data.qvel[:] = np.clip(self.data.qvel, -MAX_SPEED, MAX_SPEED)
        mujoco.mj_forward(self.model, self.data)
        self.data.ctrl[:] = np.clip(a, -1.0, 1.0)
        for _ in range(FRAME_SKIP):
            mujoco.mj_step(self.model, self.data)
        return self.state()


class GymSim:
    """gymnasium-robotics PointMaze_*-v3 (our grid as its maze_map): 5 point_env steps per step."""

    IDS = {"umaze": "PointMaze_UMaze-v3", "medium": "PointMaze_Medium-v3"}

    def __init__(self, name):
        import gymnasium as gym
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
        layout = LAYOUTS[name]
        grid = [[1 if ch == "#" else 0 for ch in row] for row in layout]
        self.env = gym.make(self.IDS[name], maze_map=grid).unwrapped
        self.env.reset(seed=0)
        self.point = self.env.point_env
        self.h, self.w = len(layout), len(layout[0])
        self.frame_skip = self.point.frame_skip

    def set_state(self, s):
        x, y, vx, vy = s
        mujoco.mj_resetData(self.point.model, self.point.data)
        self.point.set_state(
            np.array([y + 0.5 - self.w / 2, self.h / 2 - 0.5 - x]), np.array([vy, -vx])
        )

    def state(self):
        q, v = self.point.data.qpos, self.point.data.qvel
        return [self.h / 2 - 0.5 - q[1], q[0] - 0.5 + self.w / 2, -v[1], v[0]]

    def step(self, a):
        act = np.array([a[1], -a[0]], dtype=np.float64)
        for _ in range(round(FRAME_SKIP / self.frame_skip)):
            self.point.step(act)
        return self.state()


def run_python(sims, jobs):
    out = []
    for job in jobs:
        sim = sims[job["env"]]
        sim.set_state(job["state"])
        states = [sim.state()]
        for a in job["actions"]:
            states.append(sim.step(a))
        out.append(np.array(states, dtype=np.float64))
    return out


# ----------------------------------------------------------------------------------------------
# Ours, through Node.


def ours_staleness():
    wasm = ROOT / "pkg-node" / "straightedge_bg.wasm"
    if not wasm.exists():
        sys.exit(f"{wasm} is missing: build it with `source scripts/setup.sh && build_packages`")
    built = wasm.stat().st_mtime
    newer = sorted(
        str(p.relative_to(ROOT)) for p in (ROOT / "crate" / "src").rglob("*.rs") if p.stat().st_mtime > built
    )
    return {"package": str(wasm.relative_to(ROOT)), "built_mtime": built, "sources_newer_than_package": newer}


def run_ours(jobs, node):
    with tempfile.TemporaryFile("w+") as f:
        json.dump(jobs, f)
        f.seek(0)
        res = subprocess.run(
            [node, str(ROOT / "scripts" / "research" / "maze-trace.mjs")], stdin=f, capture_output=True, text=True
        )
    if res.returncode != 0:
        sys.exit(f"maze-trace.mjs failed ({res.returncode}):\n{res.stderr}")
    out = []
    for job, r in zip(jobs, json.loads(res.stdout)):
        if "error" in r:
            sys.exit(f"ours refused a job ({job['env']}, start {job['state']}): {r['error']}")
        out.append(np.array(r["states"], dtype=np.float64))
    return out


# ----------------------------------------------------------------------------------------------
# The reference's settings, read back from the compiled models.


def model_settings(model, data, wall_geom):
    ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "particle_geom")
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "particle")
    geom = lambda g: {
        "margin": float(model.geom_margin[g]),
        "gap": float(model.geom_gap[g]),
        "solref": [float(v) for v in model.geom_solref[g]],
        "solimp": [float(v) for v in model.geom_solimp[g]],
        "condim": int(model.geom_condim[g]),
        "friction": [float(v) for v in model.geom_friction[g]],
        "contype": int(model.geom_contype[g]),
        "conaffinity": int(model.geom_conaffinity[g]),
    }
    return {
        "mujoco": mujoco.__version__,
        "timestep": float(model.opt.timestep),
        "integrator": mujoco.mjtIntegrator(model.opt.integrator).name,
        "solver": mujoco.mjtSolver(model.opt.solver).name,
        "iterations": int(model.opt.iterations),
        "cone": mujoco.mjtCone(model.opt.cone).name,
        "joint_damping": [float(v) for v in model.dof_damping],
        "joint_armature": [float(v) for v in model.dof_armature],
        "mass": float(model.body_mass[body]),
        "gear": [float(v) for v in model.actuator_gear[:, 0]],
        "ctrlrange": [[float(v) for v in r] for r in model.actuator_ctrlrange],
        "ball_radius": float(model.geom_size[ball][0]),
        "ball_geom": geom(ball),
        "wall_geom": geom(wall_geom),
    }


def contact_settings(sim, layout):
    """The margin of an actual ball-wall contact, as MuJoCo combines the two geoms' margins (the
    larger of the two in MuJoCo 2.x, their sum in the current wheels). Its solref / solimp are the
    geoms' (equal on both geoms, so any combination gives them); they are read from the model, as
    MjContact's array fields read wrong in some older bindings."""
    sim.set_state([3.5 - RADIUS - 0.001, 3.0, 0.0, 0.0])
    m, d = sim_model(sim)
    ground = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    for i in range(d.ncon):
        c = d.contact[i]
        if ground not in (c.geom1, c.geom2):
            return {
                "includemargin": float(c.includemargin),
                "dist": float(c.dist),
                "dim": int(c.dim),
                "solref": [float(v) for v in m.geom_solref[c.geom1]],
                "solimp": [float(v) for v in m.geom_solimp[c.geom1]],
            }
    return None


def sim_model(sim):
    if isinstance(sim, PaperSim):
        return sim.model, sim.data
    return sim.point.model, sim.point.data


# ----------------------------------------------------------------------------------------------
# Experiments.


def build_jobs(args, paper_medium):
    rng = np.random.default_rng(args.seed)
    jobs = {}
    jobs["decay"] = [
        {"env": "umaze", "state": [0.7, 3.0, v0, 0.0], "actions": [[0.0, 0.0]] * min(20, int(2.4 / v0 / ENV_DT))}
        for v0 in DECAY_V0
    ]
    jobs["top_speed"] = [{"env": "umaze", "state": [0.62, 3.0, 0.0, 0.0], "actions": [[1.0, 0.0]] * 10}]
    jobs["pressed"] = [{"env": "umaze", "state": [3.5 - RADIUS - 0.01, 3.0, 0.0, 0.0], "actions": [[1.0, 0.0]] * 10}]
    jobs["rebound"] = [
        {"env": "umaze", "state": [3.5 - RADIUS - 0.01, 3.0, v, 0.0], "actions": [[0.0, 0.0]] * 10}
        for v in REBOUND_V
    ]
    # Free space: rejection-sample sequences the paper's ball completes without nearing a wall.
    free, tried = [], 0
    n = max(FREE_N)
    while len(free) < args.sequences and tried < 200 * args.sequences:
        tried += 1
        job = {"env": "medium", "state": [1.5, 1.5, 0.0, 0.0], "actions": rng.uniform(-1, 1, (n, 2)).tolist()}
        (traj,) = run_python({"medium": paper_medium}, [job])
        if min(clearance(MEDIUM, s[0], s[1]) for s in traj) >= 0.02:
            free.append(job)
    jobs["free"] = free
    jobs["free_tried"] = tried
    n = max(UMAZE_N)
    for key, speed in (("umaze_rest", 0.0), ("umaze_moving", MAX_SPEED)):
        jobs[key] = []
        for _ in range(args.sequences):
            x, y = random_free(UMAZE, rng, 0.02)
            v = rng.uniform(-speed, speed, 2) if speed else np.zeros(2)
            jobs[key].append(
                {"env": "umaze", "state": [x, y, float(v[0]), float(v[1])], "actions": rng.uniform(-1, 1, (n, 2)).tolist()}
            )
    return jobs


def fit_tau(traj):
    v = traj[:, 2]
    t = np.arange(len(v)) * ENV_DT
    keep = v > 1e-4
    slope, _ = np.polyfit(t[keep], np.log(v[keep]), 1)
    return -1.0 / slope if slope < 0 else math.inf


def decay_metrics(trajs):
    return {f"{v0:g}": {"tau": fit_tau(t), "min_clearance": min(clearance(UMAZE, *s[:2]) for s in t)} for v0, t in zip(DECAY_V0, trajs)}


def top_speed_metrics(traj):
    vx = traj[:, 2]
    reach = next((k for k, v in enumerate(vx) if v >= MAX_SPEED - 0.01), None)
    return {
        "max_vx": float(vx.max()),
        "last_step_speed": float((traj[-1, 0] - traj[-2, 0]) / ENV_DT),
        "first_step_dx": float(traj[1, 0] - traj[0, 0]),
        "steps_to_5": reach,
        "vx": [float(v) for v in vx],
        "min_clearance": float(min(clearance(UMAZE, *s[:2]) for s in traj)),
    }


def rebound_metrics(trajs):
    out = {}
    for v, t in zip(REBOUND_V, trajs):
        outward = max(0.0, float(-t[1:, 2].min()))
        out[f"{v:g}"] = {
            "fraction": outward / v,
            "outgoing": outward,
            "max_overlap_at_steps": float((t[:, 0] + RADIUS - 3.5).max()),
            "vx": [float(a) for a in t[:, 2]],
        }
    return out


def pressed_metrics(traj):
    overlap = traj[:, 0] + RADIUS - 3.5
    return {"overlap": float(overlap[-1]), "max_overlap": float(overlap.max()), "final_vx": float(traj[-1, 2])}


def error_stats(ref, other, steps):
    out = {}
    for n in steps:
        d_ref = np.array([t[n, :2] - t[0, :2] for t in ref])
        d_other = np.array([t[n, :2] - t[0, :2] for t in other])
        err = np.linalg.norm(d_other - d_ref, axis=1)
        out[str(n)] = {
            "mean": float(err.mean()),
            "median": float(np.median(err)),
            "max": float(err.max()),
            "ref_mean_displacement": float(np.linalg.norm(d_ref, axis=1).mean()),
        }
    return out


def touches(layout, traj, margin=0.02):
    return min(clearance(layout, *s[:2]) for s in traj) < margin


# ----------------------------------------------------------------------------------------------
# Output.


def fmt(v, digits=3):
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, int):
        return str(v)
    if math.isinf(v):
        return "inf"
    return f"{v:.{digits}f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print everything as JSON instead of the table")
    ap.add_argument("--sequences", type=int, default=50, help="random action sequences per case (50)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the starts and actions (0)")
    ap.add_argument("--no-gym", action="store_true", help="skip gymnasium-robotics")
    ap.add_argument("--node", default="node", help="the node binary (node)")
    args = ap.parse_args()

    package = ours_staleness()
    if package["sources_newer_than_package"]:
        print(
            f"warning: pkg-node/ is older than {', '.join(package['sources_newer_than_package'])}: "
            "rebuild it (source scripts/setup.sh && build_packages) to measure the current code",
            file=sys.stderr,
        )
    paper = {name: PaperSim(layout) for name, layout in LAYOUTS.items()}
    gym = None
    gym_note = None
    if not args.no_gym:
        try:
            # gymnasium-robotics warns about unrelated (Adroit) environments when it registers.
            with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
                warnings.simplefilter("ignore")
                gym = {name: GymSim(name) for name in LAYOUTS}
        except ImportError as e:
            gym_note = f"gymnasium-robotics not importable ({e}); skipped"
    jobs = build_jobs(args, paper["medium"])
    order = ["decay", "top_speed", "pressed", "rebound", "free", "umaze_rest", "umaze_moving"]
    flat = [j for k in order for j in jobs[k]]
    spans, i = {}, 0
    for k in order:
        spans[k] = slice(i, i + len(jobs[k]))
        i += len(jobs[k])

    results = {"ours": run_ours(flat, args.node), "paper": run_python(paper, flat)}
    if gym:
        results["gym"] = run_python(gym, flat)
    sims = list(results)

    metrics = {}
    for s in sims:
        r = results[s]
        metrics[s] = {
            "decay": decay_metrics(r[spans["decay"]]),
            "top_speed": top_speed_metrics(r[spans["top_speed"]][0]),
            "rebound": rebound_metrics(r[spans["rebound"]]),
            "pressed": pressed_metrics(r[spans["pressed"]][0]),
        }
    # Free space: drop sequences along which any simulator's ball comes near a wall.
    free_ok = [
        k for k in range(len(jobs["free"]))
        if not any(touches(MEDIUM, results[s][spans["free"]][k]) for s in sims)
    ]
    for s in sims:
        if s == "paper":
            continue
        pick = lambda name: [results[name][spans["free"]][k] for k in free_ok]
        metrics[s]["free_error"] = error_stats(pick("paper"), pick(s), FREE_N) if free_ok else None
        for key in ("umaze_rest", "umaze_moving"):
            metrics[s][f"{key}_error"] = error_stats(results["paper"][spans[key]], results[s][spans[key]], UMAZE_N)
    ref_disp = {
        "free": error_stats([results["paper"][spans["free"]][k] for k in free_ok], [results["paper"][spans["free"]][k] for k in free_ok], FREE_N) if free_ok else None,
        "umaze_rest": error_stats(results["paper"][spans["umaze_rest"]], results["paper"][spans["umaze_rest"]], UMAZE_N),
        "umaze_moving": error_stats(results["paper"][spans["umaze_moving"]], results["paper"][spans["umaze_moving"]], UMAZE_N),
    }

    settings = {
        "paper": model_settings(paper["umaze"].model, paper["umaze"].data, mujoco.mj_name2id(paper["umaze"].model, mujoco.mjtObj.mjOBJ_GEOM, "wall_0_0")),
        "paper_contact": contact_settings(paper["umaze"], UMAZE),
        "paper_env_step": {"frame_skip": FRAME_SKIP, "velocity_clip": MAX_SPEED, "clip": "once per env step, before the physics steps", "qpos_offset_from_ours": -PAPER_OFFSET},
    }
    if gym:
        g = gym["umaze"]
        settings["gym"] = model_settings(g.point.model, g.point.data, mujoco.mj_name2id(g.point.model, mujoco.mjtObj.mjOBJ_GEOM, "block_0_0"))
        settings["gym_contact"] = contact_settings(g, UMAZE)
        settings["gym_env_step"] = {"frame_skip": g.frame_skip, "velocity_clip": MAX_SPEED, "clip": "before every physics step", "steps_per_ours": round(FRAME_SKIP / g.frame_skip)}
        import gymnasium_robotics

        settings["gym"]["gymnasium_robotics"] = gymnasium_robotics.__version__

    # The table.
    rows = []

    def row(name, get, ref_blank=False):
        vals = []
        for s in sims:
            if ref_blank and s == "paper":
                vals.append("-")
                continue
            try:
                vals.append(get(metrics[s]))
            except (KeyError, TypeError):
                vals.append(None)
        rows.append([name] + vals)

    for v0 in DECAY_V0:
        row(f"decay tau (s), v0 = {v0:g}", lambda m, v0=v0: m["decay"][f"{v0:g}"]["tau"])
    row("top speed: max vx after a step", lambda m: m["top_speed"]["max_vx"])
    row("top speed: dx/dt over the last step", lambda m: m["top_speed"]["last_step_speed"])
    row("full force from rest: dx over the first step", lambda m: m["top_speed"]["first_step_dx"])
    row("top speed: steps from rest to vx >= 4.99", lambda m: m["top_speed"]["steps_to_5"])
    for v in REBOUND_V:
        row(f"rebound out/in, v_in = {v:g}", lambda m, v=v: m["rebound"][f"{v:g}"]["fraction"])
    row("pressed into a wall at full force: overlap (mm)", lambda m: 1000 * m["pressed"]["overlap"])
    cases = [
        ("free", FREE_N, f"free space ({len(free_ok)} seqs)"),
        ("umaze_rest", UMAZE_N, f"UMaze from rest ({args.sequences} seqs)"),
        ("umaze_moving", UMAZE_N, f"UMaze, v0 in [-5,5]^2 ({args.sequences} seqs)"),
    ]
    for key, steps, label in cases:
        for n in steps:
            row(
                f"{label}: pos err after {n} (mean / max)",
                lambda m, key=key, n=n: f"{fmt(m[f'{key}_error'][str(n)]['mean'])} / {fmt(m[f'{key}_error'][str(n)]['max'])}",
                ref_blank=True,
            )
            rows[-1][1 + sims.index("paper")] = (
                f"disp {fmt(ref_disp[key][str(n)]['ref_mean_displacement'])}" if ref_disp[key] else "-"
            )

    if args.json:
        out = {
            "ours_package": package,
            "settings": settings,
            "metrics": metrics,
            "reference_mean_displacement": {k: v for k, v in ref_disp.items()},
            "free_space": {"tried": jobs["free_tried"], "accepted_by_paper": len(jobs["free"]), "used": len(free_ok)},
            "columns": ["metric"] + sims,
            "rows": [[r[0]] + [fmt(v, 4) if not isinstance(v, str) else v for v in r[1:]] for r in rows],
            "note": gym_note,
        }
        print(json.dumps(out, indent=1, default=float))
        return

    heads = {"ours": "ours", "paper": f"paper (MuJoCo {mujoco.__version__})", "gym": "gym-robotics"}
    table = [["metric"] + [heads[s] for s in sims]] + [[r[0]] + [fmt(v) for v in r[1:]] for r in rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
    for k, r in enumerate(table):
        print("  ".join(c.ljust(widths[i]) if i == 0 else c.rjust(widths[i]) for i, c in enumerate(r)))
        if k == 0:
            print("  ".join("-" * w for w in widths))
    p, c = settings["paper"], settings["paper_contact"]
    print()
    print(
        f"paper reference: MuJoCo {p['mujoco']}, {p['integrator']} dt {p['timestep']}, {p['solver']} {p['iterations']} it, "
        f"damping {p['joint_damping']}, mass {p['mass']:.4f}, gear {p['gear']}, radius {p['ball_radius']}, "
        f"frame_skip {FRAME_SKIP}, velocity clip +-{MAX_SPEED:g} once per env step"
    )
    if c:
        print(f"  ball-wall contact: solref {c['solref']}, solimp {c['solimp']}, margin {c['includemargin']}, condim {c['dim']}")
    if gym:
        diff = [k for k in ("timestep", "integrator", "iterations", "joint_damping", "mass", "gear", "ball_radius") if settings["gym"][k] != p[k]]
        print(
            f"gym-robotics {settings['gym']['gymnasium_robotics']}: frame_skip {settings['gym_env_step']['frame_skip']} "
            f"(x{settings['gym_env_step']['steps_per_ours']} per step here, velocity clipped before each); "
            + (f"differs from the paper's model in {diff}" if diff else "point model as the paper's")
        )
    if gym_note:
        print(gym_note)
    print(
        f"free space: {len(jobs['free'])} of {jobs['free_tried']} sampled sequences kept the paper's ball clear, "
        f"{len(free_ok)} kept every simulator's; 'disp' = the paper's mean displacement from the start"
    )


if __name__ == "__main__":
    main()
