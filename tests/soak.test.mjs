// Soak (issue 6): 500 plans in a row in one wasm instance, switching environments, models,
// planners and modes, in cycles of 100 (every env and model, 10 plans each, every object freed
// at the cycle's end). Nothing may leak: the heap's live bytes (counted by the allocator) are the
// same at the end of every cycle after the first (which may fill one-off caches). Linear memory
// never shrinks and is the allocator's high-water mark, so it can take a step when free space
// fragments; it must stay within a budget. Every plan must return finite numbers. The memory
// curve is printed for the README.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { loadNodePackage, MANIFEST, ROOT } from "./helpers.mjs";

const se = loadNodePackage();
const manifest = MANIFEST;
const PLANS = Number(process.env.SOAK_PLANS ?? 500);

test(`${PLANS} plans in a row: memory plateaus`, () => {
  const envs = [...new Set(manifest.models.map((m) => m.env))];
  const curve = [];
  const live = [];
  let done = 0;
  let seed = 0;
  while (done < PLANS) {
    for (const name of envs) {
      const env = new se.Env(name);
      for (const entry of manifest.models.filter((m) => m.env === name)) {
        const model = se.Model.fromManifest(readFileSync(join(ROOT, "weights", entry.file)), entry);
        for (let k = 0; k < 10 && done < PLANS; k++, done++) {
          const { start, goal } = env.sampleStartGoal(seed++);
          const kind = done % 10;
          let ok;
          if (kind === 9) ok = model.mpc(env, start, goal, { budget: 2 }).states.every(Number.isFinite);
          else if (kind === 8) ok = Number.isFinite(model.plan(env, start, goal, { planner: "cem", iterations: 3 }).finalLoss);
          else if (kind === 7) ok = Number.isFinite(model.heatmap(env, goal).spearman);
          else ok = Number.isFinite(model.plan(env, start, goal, { recordIterates: kind === 0 }).finalLoss);
          assert.ok(ok, `plan ${done} (${entry.file}) returned non-finite numbers`);
          if (done % 25 === 0) curve.push([done, se.memoryBytes()]);
        }
        model.free();
      }
      env.free();
    }
    if (done % 100 === 0) live.push(se.liveHeapBytes());
  }
  curve.push([done, se.memoryBytes()]);
  console.log(`soak memory (plans, MB): ${curve.map(([n, b]) => `${n}:${(b / 2 ** 20).toFixed(1)}`).join(" ")}`);
  console.log(`soak live heap at each cycle's end (MB): ${live.map((b) => (b / 2 ** 20).toFixed(3)).join(" ")}`);
  assert.ok(live.length >= 2 || PLANS < 200, "the soak must run at least two whole cycles");
  for (let k = 1; k < live.length; k++) {
    assert.equal(live[k], live[0], `live heap bytes after cycle ${k + 1} differ from cycle 1's: something leaks (${live.join(", ")})`);
  }
  const MB = 2 ** 20;
  const peak = Math.max(...curve.map(([, b]) => b));
  assert.ok(peak <= 64 * MB, `linear memory reached ${(peak / MB).toFixed(1)} MB (budget 64 MB)`);
});
