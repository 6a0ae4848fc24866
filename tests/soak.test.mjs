// Soak (issue 6): 500 plans in a row in one wasm instance, switching environments, models,
// planners and modes. The module's memory must stop growing after warm-up (wasm memory never
// shrinks, so a leak shows as growth that goes on), and every plan must still return finite
// numbers. The memory curve is printed for the README.
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { loadNodePackage, ROOT } from "./helpers.mjs";

const se = loadNodePackage();
const manifest = JSON.parse(readFileSync(join(ROOT, "weights", "manifest.json"), "utf8"));
const PLANS = Number(process.env.SOAK_PLANS ?? 500);

test(`${PLANS} plans in a row: memory plateaus`, () => {
  const envs = [...new Set(manifest.models.map((m) => m.env))];
  const curve = [];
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
  }
  curve.push([done, se.memoryBytes()]);
  console.log(`soak memory (plans, MB): ${curve.map(([n, b]) => `${n}:${(b / 2 ** 20).toFixed(1)}`).join(" ")}`);
  // After the first fifth (every env and model seen), memory stays flat: allow one 64 KiB page
  // of slack per 100 plans for allocator fragmentation.
  const warm = curve.find(([n]) => n >= PLANS / 5)[1];
  const last = curve[curve.length - 1][1];
  assert.ok(last - warm <= (PLANS / 100) * 65536, `memory grew from ${warm} to ${last} bytes after warm-up`);
});
