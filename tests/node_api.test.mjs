// The nodejs wasm package: every environment is usable from JS, and bad input throws an Error
// naming the problem instead of trapping.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { ROOT, MANIFEST, loadNodePackage, shippedEntry } from "./helpers.mjs";

const se = loadNodePackage();
/** A shipped model from weights/ by its manifest entry (checked against the manifest's sha256). */
const loadShipped = (entry) => se.Model.fromManifest(readFileSync(join(ROOT, "weights", entry.file)), entry);

test("every environment resets, steps and renders from JS", () => {
  assert.deepEqual(se.envNames(), ["wall", "umaze", "medium", "teleport", "pusht"]);
  for (const name of se.envNames()) {
    const env = new se.Env(name);
    const s0 = env.reset(3);
    assert.equal(s0.length, env.stateNames().length, name);
    const step = env.step(0.5, -0.25);
    assert.equal(step.terminated, false);
    assert.equal(step.state.length, s0.length);
    const rgba = env.render(64);
    assert.equal(rgba.length, 64 * 64 * 4);
    assert.ok(new Set(rgba).size > 2, `${name}: frame is blank`);
    env.free();
  }
});

test("bad input throws a named Error and the env keeps working", () => {
  assert.throws(() => new se.Env("nope"), /unknown environment 'nope'/);
  const env = new se.Env("umaze");
  const s = env.reset(1);
  assert.throws(() => env.step(NaN, 0), /non-finite/);
  assert.throws(() => env.reset(-1), /seed must be a non-negative integer/);
  assert.throws(() => env.render(0), /size must be an integer/);
  assert.throws(() => env.setState([2, 1, 0, 0]), /inside a wall/);
  assert.throws(() => env.setState([1, 1]), /expected 4 values/);
  assert.throws(() => env.geodesic(2, 1, 8), /inside a wall/);
  assert.deepEqual(Array.from(env.state()), Array.from(s));
  const map = env.geodesic(1, 1, 4);
  assert.equal(map.grid.width, 40);
  assert.equal(map.distances.length, 40 * 40);
  env.free();
});

test("a shipped model loads from bytes, encodes, and refuses bad bytes", async () => {
  const { readFileSync } = await import("node:fs");
  const { join } = await import("node:path");
  const entry = shippedEntry("wall", "straight");
  const bytes = readFileSync(join(ROOT, "weights", entry.file));
  const model = se.Model.fromManifest(bytes, entry);
  const env = new se.Env("wall");
  const z = model.encodeState(env, env.reset(0));
  assert.equal(z.length, model.latentDim);
  assert.ok(z.every(Number.isFinite));
  // The same state always encodes to the same latent; a different one to a different latent.
  assert.deepEqual(Array.from(model.encodeState(env, env.state())), Array.from(z));
  assert.notDeepEqual(Array.from(model.encodeState(env, env.reset(5))), Array.from(z));
  const tampered = Uint8Array.from(bytes);
  tampered[tampered.length - 1] ^= 1;
  assert.throws(() => se.Model.fromManifest(tampered, entry), new RegExp(`${entry.file}.*sha256`));
  assert.throws(() => new se.Model(bytes.subarray(0, 100), "wall"), /weights/);
  assert.throws(() => new se.Model(bytes, "umaze"), /this model is for wall, not umaze/);
  assert.throws(() => model.encodeState(new se.Env("umaze"), [1, 1, 0, 0]), /this model is for wall/);
  model.free();
  env.free();
});

test("the planner, MPC, heatmap, decoder, conditioning and landscape work from JS and refuse bad input", () => {
  const model = loadShipped(shippedEntry("umaze", "straight"));
  const env = new se.Env("umaze");
  const { start, goal } = env.sampleStartGoal(4);
  const before = Array.from(env.state());

  const plan = model.plan(env, start, goal, { planner: "gd", recordIterates: true });
  assert.equal(plan.planner, "gd");
  assert.equal(plan.actions.length, plan.horizon * plan.frameskip * 2);
  assert.equal(plan.losses.length, 101);
  assert.equal(plan.iterates.length, 101);
  assert.equal(plan.predicted.length, (plan.horizon + 1) * model.latentDim);
  assert.ok(plan.finalLoss <= plan.losses[0] && Number.isFinite(plan.finalLoss), `GD ended at ${plan.finalLoss} from ${plan.losses[0]}`);
  assert.ok(plan.actions.every((a) => a >= -1 - 1e-4 && a <= 1 + 1e-4), "actions leave the action box");
  // The same request gives the same plan (deterministic).
  assert.deepEqual(model.plan(env, start, goal, { planner: "gd" }).actions, plan.actions);
  const states = env.rollout(start, Float32Array.from(plan.actions));
  assert.equal(states.length, 26 * 4);
  // The executed plan passes through and ends at the states recorded for the shipped weights
  // (simulator and planner are deterministic across targets; a retrained model records its
  // own). It ends pinned in a corner, so the steps on the way are checked too.
  const recorded = { 5: [2.3756, 2.9674, -2.1868, -0.3716], 10: [1.5248, 3.1006, -4.4906, 1.3438], 25: [0.6, 3.4, 0, 0] };
  for (const [t, want] of Object.entries(recorded)) {
    const got = Array.from(states.slice(4 * t, 4 * t + 4));
    want.forEach((v, k) => assert.ok(Math.abs(got[k] - v) < 1e-3, `executed state ${t} is ${got}, recorded ${want}`));
  }
  assert.deepEqual(Array.from(env.state()), before, "rollout must not move the caller's simulator");

  const two = model.planBatch(env, Float32Array.from([...start, ...start]), Float32Array.from([...goal, ...goal]), 2, {});
  assert.equal(two.plans.length, 2);
  for (const p of two.plans) {
    for (let i = 0; i < p.actions.length; i++) assert.ok(Math.abs(p.actions[i] - plan.actions[i]) < 1e-4, "batched ≠ single plan");
  }
  assert.throws(() => model.planBatch(env, start, goal, 2, {}), /expected 1..=4096 start and goal states/);
  const cem = model.plan(env, start, goal, { planner: "cem", seed: 1 });
  assert.equal(cem.losses.length, 11);
  const mpc = model.mpc(env, start, goal, { budget: 3 });
  assert.ok(mpc.replans >= 1 && mpc.replans <= 3);
  assert.equal(mpc.states.length, (mpc.actions.length / 2 + 1) * 4);
  // MPC from the zero action at every replan (the default warm-starts from the previous plan).
  const cold = model.mpc(env, start, goal, { budget: 3, warmStart: false });
  assert.ok(cold.replans >= 1 && cold.replans <= 3 && typeof cold.success === "boolean");
  assert.throws(() => model.mpc(env, start, goal, { warmStart: "yes" }), /warmStart|boolean/);
  // A single plan has no replans: MPC's options are refused, not ignored.
  assert.throws(() => model.plan(env, start, goal, { budget: 3 }), /plan: option budget applies to mpc only/);
  assert.throws(() => model.planBatch(env, start, goal, 1, { warmStart: false }), /planBatch: option warmStart applies to mpc only/);

  const frames = model.decodeRgba(Float32Array.from(plan.predicted), plan.horizon + 1);
  assert.equal(frames.length, (plan.horizon + 1) * 64 * 64 * 4);

  const first = model.heatmap(env, goal);
  assert.equal(first.cached, false);
  assert.equal(first.latent.length, first.width * first.height);
  assert.ok(first.latent.some(Number.isNaN) && first.latent.some(Number.isFinite));
  // ρ of the shipped weights on this goal, recorded (a retrained model records its own), and the
  // straight-line reference's: the maze's walls bend paths, so below 1.
  assert.ok(Math.abs(first.spearman - 0.9543) < 1e-3, `heatmap ρ ${first.spearman}, recorded 0.9543`);
  assert.ok(Math.abs(first.positionSpearman - 0.9914) < 1e-3, `straight-line ρ ${first.positionSpearman}, recorded 0.9914`);
  assert.ok(Number.isFinite(first.positionPearson));
  const again = model.heatmap(env, start);
  assert.equal(again.cached, true, "a new goal in the same scene reuses the grid");

  const cond = model.conditioning(env, start);
  assert.ok(cond.condition >= 1 && cond.singularValues.length > 0);

  // The loss landscape: blocks of cells (here starting and ending inside rows) compose to the
  // whole grid; bad grids are refused.
  const whole = model.landscape(env, start, goal, 4, 0, 16, { steps: 20 });
  assert.equal(whole.values.length, 16);
  assert.deepEqual([whole.low, whole.high], [[-1, -1], [1, 1]]);
  assert.ok(whole.values.every((v) => Number.isFinite(v) && v >= 0));
  const parts = [[0, 5], [5, 6], [6, 16]].flatMap(([a, b]) => [...model.landscape(env, start, goal, 4, a, b, { steps: 20 }).values]);
  assert.equal(parts.length, 16);
  parts.forEach((v, k) => assert.ok(Math.abs(v - whole.values[k]) <= 1e-4 * Math.max(1e-3, whole.values[k]), `cell blocks differ at ${k}: ${v} vs ${whole.values[k]}`));
  assert.throws(() => model.landscape(env, start, goal, 4, 12, 17, {}), /cellStart, cellEnd: .*cells 12..17/);
  assert.throws(() => model.landscape(env, start, goal, 4, 2, 2, {}), /cells 2..2/);
  assert.throws(() => model.landscape(env, start, goal, 2.5, 0, 1, {}), /side must be an integer/);
  assert.throws(() => model.landscape(env, start, goal, 4, 0, 4, { planner: "cem" }), /GD planner only/);

  assert.throws(() => model.plan(env, [NaN, 1, 0, 0], goal), /NaN|finite/);
  assert.throws(
    () => model.plan(env, start, goal, { planner: "magic" }),
    (e) => e.code === "bad-option" && /`magic`/.test(e.message) && /`gd` or `cem`/.test(e.message),
  );
  assert.throws(() => model.plan(env, start, goal, { stepz: 3 }), /plan options.*stepz/);
  assert.throws(() => model.plan(env, start, goal, { horizon: 0 }), /horizon/);
  // The combined cost needs a spatial model's aggregation head; the shipped models are global.
  assert.throws(() => model.plan(env, start, goal, { aggWeight: 0.1 }), /aggWeight needs a spatial-latent model/);
  assert.throws(() => model.plan(env, start, goal, { planner: "cem", aggWeight: -1 }), /aggWeight must be a finite number/);
  assert.throws(() => model.plan(new se.Env("wall"), [1, 1, 30], [2, 2, 30]), /this model is for umaze/);
  assert.throws(() => model.heatmap(env, [2, 1, 0, 0]), /inside a wall/);
  assert.throws(() => model.decodeRgba(new Float32Array(3), 1), /latents/);
  assert.throws(() => env.rollout(start, new Float32Array(3)), /flat \[ax, ay/);
  // After the errors, a normal plan is unchanged.
  assert.deepEqual(model.plan(env, start, goal, { planner: "gd" }).actions, plan.actions);
  model.free();
  env.free();
});

test("the TypeScript declarations name every parameter in camelCase, as the docs do", () => {
  const dts = readFileSync(join(ROOT, "pkg-node", "straightedge.d.ts"), "utf8");
  // Parameters of exported functions, constructors and methods (not the raw wasm exports).
  const params = [];
  for (const m of dts.matchAll(/^\s*(?:export function |constructor|static )?\w*\(([^)]*)\)\s*:?/gm)) {
    if (/^\s*readonly /.test(m[0])) continue;
    for (const p of m[1].split(",")) {
      const name = p.trim().split(/[?:]/)[0];
      if (name) params.push(name);
    }
  }
  assert.ok(params.includes("cellStart") && params.includes("envName") && params.includes("seed"), params.join(" "));
  assert.deepEqual(params.filter((p) => p.includes("_")), []);
});

test("errors carry a stable code next to the message, which callers match", () => {
  const code = (fn) => {
    try {
      fn();
    } catch (e) {
      assert.ok(e instanceof Error, `${e} is an Error`);
      return e.code;
    }
    assert.fail("expected a throw");
  };
  assert.equal(code(() => new se.Env("nope")), "unknown-env");
  const env = new se.Env("umaze");
  assert.equal(code(() => env.setState([2, 1, 0, 0])), "blocked");
  assert.equal(code(() => env.setState([1, 1])), "bad-state");
  assert.equal(code(() => env.step(NaN, 0)), "bad-action");
  assert.equal(code(() => env.render(3)), "bad-argument");
  const bytes = readFileSync(join(ROOT, "weights", "umaze-global-straight.safetensors"));
  assert.equal(code(() => new se.Model(bytes.subarray(0, 100), "umaze")), "bad-file");
  const model = new se.Model(bytes, "umaze");
  const [start, goal] = [env.reset(1), env.reset(2)];
  assert.equal(code(() => model.plan(env, start, goal, { stepz: 3 })), "bad-option");
  const wall = new se.Env("wall");
  assert.equal(code(() => model.plan(wall, [1, 1, 30], [2, 2, 30])), "wrong-env");
  // After the errors the env and the model still work.
  assert.ok(model.plan(env, start, goal, { steps: 5 }).actions.length > 0);
  [model, env, wall].forEach((o) => o.free());
});

test("the planner defaults and each env's geometry are served from Rust", () => {
  const d = se.planDefaults();
  assert.deepEqual(
    [d.planner, d.horizon, d.steps, d.lr, d.restarts, d.samples, d.elites, d.iterations],
    ["gd", 5, 100, 0.1, 1, 200, 30, 10],
  );
  // The defaults are a valid options object: planning with them equals planning with none.
  const env = new se.Env("umaze");
  const model = new se.Model(readFileSync(join(ROOT, "weights", "umaze-global-straight.safetensors")), "umaze");
  const [start, goal] = [env.reset(1), env.reset(2)];
  assert.deepEqual(model.plan(env, start, goal, d).actions, model.plan(env, start, goal).actions);
  const g = {};
  for (const name of se.envNames()) {
    const e = new se.Env(name);
    g[name] = e.geometry();
    e.free();
  }
  assert.deepEqual([g.umaze.x0, g.umaze.extent, g.medium.extent, g.wall.extent, g.pusht.extent], [-0.5, 5, 8, 65, 512]);
  assert.deepEqual(g.wall.wall, { x0: 29, x1: 36, half: 4.5, lo: 16.5, hi: 48.5 });
  assert.deepEqual(g.pusht.tParts, [[0, 15, 60, 15], [0, 75, 15, 45]]);
  assert.equal(g.umaze.wall, undefined);
  [model, env].forEach((o) => o.free());
});

test("GD lowers the cost on every shipped model: final at most first on 7 of 8 pairs, the median to under 0.9 of it", () => {
  // The paper's GD returns its last iterate, which can overshoot (Adam at lr 0.1): a Wall model
  // once ended one of these eight pairs at 2.9 times its first cost. How far GD gets differs by
  // model (the shipped Wall twin's median is 0.65, every other's 0.20 or less), but a GD that did not
  // descend (a flipped gradient, a step that never applies or one 100× too small) fails.
  const medians = [];
  for (const entry of MANIFEST.models) {
    const env = new se.Env(entry.env);
    const model = loadShipped(entry);
    const ratios = [];
    for (let k = 0; k < 8; k++) {
      const { start, goal } = env.sampleStartGoal(100 + k);
      const p = model.plan(env, start, goal, {});
      ratios.push(p.finalLoss / p.losses[0]);
    }
    const shown = ratios.map((r) => r.toFixed(3)).join(" ");
    assert.ok(ratios.filter((r) => r <= 1).length >= 7, `${entry.file}: final / first cost ${shown}`);
    const median = [...ratios].sort((a, b) => a - b)[3];
    assert.ok(median < 0.9, `${entry.file}: median final / first cost over 0.9: ${shown}`);
    medians.push(`${entry.file.replace(".safetensors", "")} ${median.toFixed(3)}`);
    model.free();
    env.free();
  }
  // The figures (docs/evaluation.md): how far GD gets, per model.
  console.log(`# median final / first cost over the 8 pairs: ${medians.join(", ")}`);
});

