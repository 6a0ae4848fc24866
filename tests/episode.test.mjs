// The episode the page runs (`Model.episode`, wasm) is the episode `straightedge eval` runs
// (native), pair by pair: the same pairs (`evalPairs` against `eval --json`'s), the same
// outcome in open loop and with MPC. The native CLI is the one the test command's `cargo test`
// stage builds (target/debug/straightedge).
import { test } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { existsSync, readFileSync } from "node:fs";
import { join } from "node:path";
import { ROOT, loadNodePackage, shippedEntry } from "./helpers.mjs";

const se = loadNodePackage();
const CLI = join(ROOT, "target", "debug", "straightedge");
const ENTRY = shippedEntry("umaze", "straight");
const PAIRS = 8;

/** `straightedge eval --json` of the shipped straightened UMaze model on seed 0's first PAIRS pairs. */
function cliEval(mode) {
  assert.ok(existsSync(CLI), `${CLI} is missing: the test command builds it (cargo test --features cli)`);
  const out = execFileSync(CLI, ["eval", "--env", "umaze", "--models", join(ROOT, "weights", ENTRY.file), "--mode", mode, "--seeds", "0", "--episodes", String(PAIRS), "--json"], {
    env: { ...process.env, CANDLE_NUM_THREADS: "1" },
    stdio: ["ignore", "pipe", "ignore"],
  });
  return JSON.parse(out.toString());
}

test("the page's episodes are straightedge eval's, pair by pair, open loop and MPC", { timeout: 600_000 }, () => {
  const model = se.Model.fromManifest(readFileSync(join(ROOT, "weights", ENTRY.file)), ENTRY);
  const env = new se.Env("umaze");
  const pairs = se.evalPairs("umaze", 0, PAIRS);
  for (const mode of ["open-loop", "mpc"]) {
    const cli = cliEval(mode);
    // The same pairs: the wasm sampler is the CLI's (both print f32 values through serde).
    assert.equal(cli.pairs[0].length, PAIRS);
    cli.pairs[0].forEach((p, i) => {
      assert.deepEqual(pairs[i].start.map(Math.fround), p.start.map(Math.fround), `${mode} pair ${i}: start`);
      assert.deepEqual(pairs[i].goal.map(Math.fround), p.goal.map(Math.fround), `${mode} pair ${i}: goal`);
    });
    const run = cli.results[0].per_seed[0];
    const differ = [];
    pairs.forEach((p, i) => {
      const ep = model.episode(env, p.start, p.goal, {}, mode);
      const n = env.stateNames().length;
      const final = ep.states.slice(ep.states.length - n);
      const far = Math.hypot(final[0] - run.final_states[i][0], final[1] - run.final_states[i][1]);
      if (ep.success !== run.success[i] || far > 1e-3) differ.push({ pair: i, wasm: [ep.success, Array.from(final)], native: [run.success[i], run.final_states[i]] });
      if (mode === "mpc") assert.equal(ep.replans, run.replans[i] ?? ep.replans, `pair ${i}: replans`);
    });
    // The same planner in wasm and natively differs only in float rounding: at most one of the
    // pairs may end elsewhere.
    console.log(`# ${mode}: ${PAIRS - differ.length} of ${PAIRS} episodes as the CLI's${differ.length ? `; differing: ${JSON.stringify(differ)}` : ""}`);
    assert.ok(differ.length <= 1, JSON.stringify(differ));
  }
  // Junk is refused with the API's codes, and the model keeps working.
  assert.throws(() => model.episode(env, pairs[0].start, pairs[0].goal, {}, "open"), (e) => e.code === "bad-argument" && /mode must be/.test(e.message));
  assert.throws(() => model.episode(env, pairs[0].start, pairs[0].goal, { budget: 3 }, "open-loop"), /open-loop episode: option budget applies to mpc only/);
  assert.throws(() => se.evalPairs("umaze", NaN, 3), (e) => e.code === "bad-argument" && /seed/.test(e.message));
  assert.throws(() => se.evalPairs("nowhere", 0, 3), (e) => e.code === "unknown-env");
  assert.throws(() => se.evalPairs("umaze", 0, 0), (e) => e.code === "bad-argument");
  assert.equal(typeof model.episode(env, pairs[0].start, pairs[0].goal, {}, "open-loop").success, "boolean");
  model.free();
  env.free();
});
