// Where do Wall models fail? GD (the paper's settings) and MPC (the API's defaults: warm start, 20 replans) on three kinds
// of hand-drawn Wall pairs, 30 each, judged by the simulator: "same" (start and goal in the left
// room, at least 10 px apart: no wall in the way), "door" (start just left of the door, goal just
// right of it: a straight line through it), "cross" (anywhere in the left room to anywhere in the
// right one, like the evaluation pairs). Pairs come from a fixed seed, so every model gets the same.
// It also counts the open-loop plans' actions longer than 1.8, the longest in the training data
// (the planner's box, [−2, 2]² per step, allows 2.8).
// --trace N prints, for the first N pairs of each kind, where the open-loop plan expects to be after
// each model step (the free cell whose embedding is nearest the predicted latent) beside where the
// simulator took it, with the plan's final cost.
// Usage: node scripts/research/wall-probe.mjs [--trace N] MODEL.safetensors ...   (needs pkg-node/, built by scripts/test.sh)
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { basename, dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const se = createRequire(import.meta.url)(join(ROOT, "pkg-node", "straightedge.js"));
const PAIRS = 30;
const env = new se.Env("wall");

function pairs(kind) {
  let seed = 7;
  const rnd = () => (seed = (seed * 16807) % 2147483647) / 2147483647;
  const free = (door, q) => {
    try {
      env.setState([q[0], q[1], door]);
      return true;
    } catch {
      return false;
    }
  };
  const out = [];
  while (out.length < PAIRS) {
    const door = 16.5 + 32 * rnd();
    let s, g;
    if (kind === "same") {
      [s, g] = [[6 + 21 * rnd(), 6 + 53 * rnd()], [6 + 21 * rnd(), 6 + 53 * rnd()]];
      if (Math.hypot(s[0] - g[0], s[1] - g[1]) < 10) continue;
    } else if (kind === "door") {
      [s, g] = [[18 + 9 * rnd(), door + (rnd() - 0.5) * 4], [38 + 9 * rnd(), door + (rnd() - 0.5) * 4]];
    } else {
      [s, g] = [[6 + 21 * rnd(), 6 + 53 * rnd()], [38 + 21 * rnd(), 6 + 53 * rnd()]];
    }
    if (free(door, s) && free(door, g)) out.push({ start: [s[0], s[1], door], goal: [g[0], g[1], door] });
  }
  return out;
}

const args = process.argv.slice(2);
let trace = 0;
if (args[0] === "--trace") {
  trace = Number(args[1]);
  args.splice(0, 2);
}
const files = args;
if (!files.length || !(Number.isInteger(trace) && trace >= 0)) {
  console.error("usage: node scripts/research/wall-probe.mjs [--trace N] MODEL.safetensors ...");
  process.exit(2);
}

// The model's idea of where a latent is: the free cell (1 px grid) whose embedding is nearest.
function decoder(model, door) {
  const cells = [];
  for (let x = 4.5; x < 61; x += 1) {
    for (let y = 4.5; y < 61; y += 1) {
      if (env.isFree(x, y)) cells.push([x, y, door]);
    }
  }
  const d = model.latentDim;
  const emb = model.encodeStates(env, cells.flat(), cells.length);
  return (z, at) => {
    let [best, bi] = [Infinity, 0];
    for (let i = 0; i < cells.length; i++) {
      let s = 0;
      for (let k = 0; k < d; k++) s += (emb[i * d + k] - z[at + k]) ** 2;
      if (s < best) [best, bi] = [s, i];
    }
    return cells[bi];
  };
}
const xy = (q) => `(${q[0].toFixed(1)}, ${q[1].toFixed(1)})`;
for (const file of files) {
  const model = new se.Model(new Uint8Array(readFileSync(file)), "wall");
  const row = [];
  let [long, steps] = [0, 0];
  for (const kind of ["same", "door", "cross"]) {
    let [ol, mpc] = [0, 0];
    for (const [i, p] of pairs(kind).entries()) {
      const plan = model.plan(env, p.start, p.goal, { planner: "gd" });
      for (let i = 0; i < plan.actions.length; i += 2, steps++) {
        if (Math.hypot(plan.actions[i], plan.actions[i + 1]) > 1.8) long++;
      }
      const states = env.rollout(p.start, plan.actions);
      if (env.isSuccess(Array.from(states.slice(states.length - 3)), p.goal)) ol++;
      if (i < trace) {
        env.setState(p.start);
        const near = decoder(model, p.start[2]);
        const steps = [...Array(plan.horizon).keys()].map((k) => k + 1);
        console.log(`${kind} ${i}: door y ${p.start[2].toFixed(1)}, start ${xy(p.start)}, goal ${xy(p.goal)}, final cost ${plan.finalLoss.toFixed(3)}`);
        console.log(`  planned ${steps.map((k) => xy(near(plan.predicted, k * model.latentDim))).join(" ")}`);
        console.log(`  went    ${steps.map((k) => xy(states.slice(k * 5 * 3))).join(" ")}`);
      }
      if (model.mpc(env, p.start, p.goal, {}).success) mpc++;
    }
    row.push(`${kind}: open loop ${ol}/${PAIRS}, MPC ${mpc}/${PAIRS}`);
  }
  model.free();
  console.log(`${basename(file)}  ${row.join(" · ")} · steps longer than the data's: ${long}/${steps}`);
}
