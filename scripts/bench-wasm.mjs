// Benchmark of the wasm package in Node (one thread): the same cases as `straightedge bench`,
// medians after warm-up (at least `reps` runs, cheap cases for 1 s), printed as {"target": "wasm", "threads": 1, "cases": [{name, median_ms}]}.
// Usage: node scripts/bench-wasm.mjs [reps]   (needs pkg-node/, built by scripts/test.sh)
import { readFileSync, existsSync } from "node:fs";
import { createRequire } from "node:module";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..");
const pkg = createRequire(import.meta.url)(join(ROOT, "pkg-node", "straightedge.js"));
const reps = Number(process.argv[2] ?? 5);
const manifest = JSON.parse(readFileSync(join(ROOT, "weights", "manifest.json"), "utf8"));
// The same pair as the native bench: seed EVAL_SALT (crate/src/eval/mod.rs) mod 2^53 − 1.
const PAIR_SEED = Number(0x6576_616c_7061_6972n % 9007199254740991n);

// V8 tiers wasm up over the first calls (a fresh process's first plans are 10–30× slower), so
// each case is warmed up ten times before it is timed.
function median(fn, warmup = 10) {
  for (let i = 0; i < warmup; i++) fn();
  // At least `reps` runs, and cheap cases until they have been timed for 1 s (at most 200 runs),
  // as the native bench does: single readings swing by up to 2×.
  const times = [];
  let timed = 0;
  while (times.length < Math.max(1, reps) || (timed < 1000 && times.length < 200)) {
    const t = performance.now();
    fn();
    times.push(performance.now() - t);
    timed += times[times.length - 1];
  }
  times.sort((a, b) => a - b);
  return times[Math.floor(times.length / 2)];
}

const cases = [];
for (const entry of manifest.models) {
  const file = join(ROOT, "weights", entry.file);
  if (!existsSync(file)) continue;
  const model = pkg.Model.fromManifest(readFileSync(file), entry);
  const env = new pkg.Env(entry.env);
  const { start, goal } = env.sampleStartGoal(PAIR_SEED);
  const name = entry.file.replace(/\.safetensors$/, "");
  const push = (c, ms) => {
    cases.push({ name: `${name}/${c}`, median_ms: ms });
    console.error(`${`${name}/${c}`.padEnd(40)} ${ms.toFixed(2).padStart(10)} ms`);
  };
  push("encode_frame", median(() => model.encodeState(env, start)));
  push("gd_plan", median(() => model.plan(env, start, goal, { planner: "gd" })));
  {
    const n = 64;
    const starts = new Float32Array(n * start.length);
    const goals = new Float32Array(n * goal.length);
    for (let i = 0; i < n; i++) {
      starts.set(start, i * start.length);
      goals.set(goal, i * goal.length);
    }
    push("gd_plan_batched_64_per_plan", median(() => model.planBatch(env, starts, goals, n, { planner: "gd" }), 3) / n);
  }
  push("cem_plan", median(() => model.plan(env, start, goal, { planner: "cem" })));
  env.reset(0);
  const placed = env.placeAgent(goal[0], goal[1]);
  // The full grid encode is the first heatmap of a scene (the model caches it): fresh models,
  // the time the call itself reports for the grid.
  const bytes = readFileSync(file);
  const grid = [];
  for (let i = 0; i < Math.min(3, Math.max(1, reps)); i++) {
    const m = pkg.Model.fromManifest(bytes, entry);
    grid.push(m.heatmap(env, placed).gridMs);
    m.free();
  }
  grid.sort((a, b) => a - b);
  push("grid_encode", grid[Math.floor(grid.length / 2)]);
  push("heatmap_new_goal", median(() => model.heatmap(env, placed)));
  model.free();
  env.free();
}
// The wasm package is built without threads (wasm32-unknown-unknown, no atomics): always one.
console.log(JSON.stringify({ target: "wasm", threads: 1, cases }));
