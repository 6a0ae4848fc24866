// The in-page benchmark's loop (www/benchmark.js) on the nodejs wasm package: both shipped UMaze
// twins on seed 0's first 25 evaluation pairs, open loop, agree episode by episode with
// `straightedge eval --json` on the same seed (the native CLI the test command's `cargo test`
// stage builds); the paired statistics are the CLI's (`paired` against its printed test); a
// stopped benchmark resolves with the pairs both twins finished.
import { test } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { existsSync, readFileSync } from "node:fs";
import { join } from "node:path";
import { ROOT, loadNodePackage, shippedEntry } from "./helpers.mjs";
import { runBenchmark } from "../www/benchmark.js";

const se = loadNodePackage();
const CLI = join(ROOT, "target", "debug", "straightedge");
const PAIRS = 25; // ≥ 96 % of 25 lets one pair end elsewhere by float rounding
const VARIANTS = ["straight", "plain"];

function twins(env) {
  return Object.fromEntries(VARIANTS.map((v) => {
    const entry = shippedEntry(env, v);
    return [v, { entry, model: se.Model.fromManifest(readFileSync(join(ROOT, "weights", entry.file)), entry) }];
  }));
}

/** What the page's benchmark runs for each model's episode, on the wasm package directly. */
const episodeOn = (env, models, mode, planner) => async (variant, pair) => {
  const ep = models[variant].model.episode(env, pair.start, pair.goal, { planner }, mode);
  return { success: ep.success, planMs: ep.planMs / Math.max(1, ep.plans.length) };
};

test("the benchmark's episodes are straightedge eval's, pair by pair, for both twins", { timeout: 600_000 }, async () => {
  assert.ok(existsSync(CLI), `${CLI} is missing: the test command builds it (cargo test --features cli)`);
  const models = twins("umaze");
  const env = new se.Env("umaze");
  const progress = [];
  const result = await runBenchmark({
    env: "umaze",
    seed: 0,
    mode: "open-loop",
    planner: "gd",
    pairs: se.evalPairs("umaze", 0, PAIRS),
    variants: VARIANTS,
    episode: episodeOn(env, models, "open-loop", "gd"),
    onProgress: (p) => progress.push(p),
  });
  assert.equal(result.pairs.length, PAIRS);
  assert.equal(result.stopped, false);
  assert.deepEqual(progress.map((p) => p.done), Array.from({ length: PAIRS }, (_, i) => i + 1), "one progress per pair, in order");
  assert.deepEqual(progress.at(-1).successes, Object.fromEntries(result.results.map((r) => [r.variant, r.successes.filter(Boolean).length])));

  const files = VARIANTS.map((v) => join(ROOT, "weights", models[v].entry.file));
  const cli = JSON.parse(execFileSync(CLI, ["eval", "--env", "umaze", "--models", files.join(","), "--mode", "open-loop", "--seeds", "0", "--episodes", String(PAIRS), "--json"], {
    env: { ...process.env, CANDLE_NUM_THREADS: "1" },
    stdio: ["ignore", "pipe", "ignore"],
  }).toString());
  cli.pairs[0].forEach((p, i) => assert.deepEqual(result.pairs[i].start.map(Math.fround), p.start.map(Math.fround), `pair ${i}: the CLI's start`));
  for (const [k, r] of result.results.entries()) {
    const native = cli.results[k].per_seed[0].success;
    const differ = r.successes.map((s, i) => (s === native[i] ? null : { pair: i, wasm: s, native: native[i] })).filter(Boolean);
    const agree = (PAIRS - differ.length) / PAIRS;
    // The same planner in wasm and natively differs only in float rounding.
    console.log(`# ${r.variant}: ${PAIRS - differ.length} of ${PAIRS} episodes as the CLI's${differ.length ? `; differing: ${JSON.stringify(differ)}` : ""}`);
    assert.ok(agree >= 0.96, `${r.variant}: ${JSON.stringify(differ)}`);
    assert.ok(r.planMs.every((ms) => ms > 0 && Number.isFinite(ms)));
  }

  // The page's test is the CLI's: on the CLI's own successes, `paired` gives its rates and p.
  const t = se.paired(cli.results[0].per_seed[0].success, cli.results[1].per_seed[0].success);
  const k = cli.results[0].per_seed[0].success.filter(Boolean).length;
  assert.equal(t.first.successes, k);
  assert.ok(t.first.ci95[0] <= t.first.rate && t.first.rate <= t.first.ci95[1]);
  assert.ok(t.pFirstBetter > 0 && t.pFirstBetter <= 1 && t.pSecondBetter > 0 && t.pSecondBetter <= 1);
  assert.equal(t.onlyFirst + t.onlySecond, cli.results[0].per_seed[0].success.filter((s, i) => s !== cli.results[1].per_seed[0].success[i]).length);
  assert.throws(() => se.paired([true], [true, false]), (e) => e.code === "bad-argument" && /same episodes/.test(e.message));
  assert.throws(() => se.paired([true, 1], [true, false]), (e) => e.code === "bad-argument" && /first\[1\]/.test(e.message));
  assert.throws(() => se.paired("no", []), (e) => e.code === "bad-argument" && /first must be an array/.test(e.message));
  for (const { model } of Object.values(models)) model.free();
  env.free();
});

test("a stopped benchmark resolves with the pairs both twins finished; a failing episode rejects", async () => {
  const models = twins("umaze");
  const env = new se.Env("umaze");
  const stop = new AbortController();
  const run = episodeOn(env, models, "open-loop", "gd");
  const result = await runBenchmark({
    env: "umaze",
    seed: 3,
    mode: "open-loop",
    planner: "gd",
    pairs: se.evalPairs("umaze", 3, 12),
    variants: VARIANTS,
    signal: stop.signal,
    // The plain twin is slower: the straightened one may have run ahead when the stop comes.
    episode: async (v, p, i) => {
      if (v === "plain") await new Promise((r) => setTimeout(r, 5));
      return run(v, p, i);
    },
    onProgress: (p) => p.done === 4 && stop.abort(),
  });
  assert.equal(result.stopped, true);
  assert.ok(result.pairs.length >= 4 && result.pairs.length < 12, `${result.pairs.length} pairs`);
  for (const r of result.results) assert.equal(r.successes.length, result.pairs.length, `${r.variant}: only the pairs both finished`);
  await assert.rejects(
    runBenchmark({ env: "umaze", seed: 0, mode: "open-loop", planner: "gd", pairs: se.evalPairs("umaze", 0, 3), variants: VARIANTS,
      episode: async (v, p, i) => { if (i === 1) throw Object.assign(new Error("boom"), { code: "refused" }); return run(v, p, i); } }),
    (e) => e.code === "refused",
  );
  for (const { model } of Object.values(models)) model.free();
  env.free();
});
