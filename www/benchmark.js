// The in-page benchmark's loop, without the page: both twins planned on the same evaluation
// pairs (the pairs `straightedge eval --env ENV --seeds SEED --episodes N` plans), each model
// through its own `episode` function, so in the page the twins run in parallel (one worker
// each) and in Node the same loop runs on the wasm package directly (tests/benchmark.test.mjs).
// The statistics are the wasm package's (`paired`), not this file's.

/**
 * @typedef {import("./worker-protocol.js").Variant} Variant
 * @typedef {import("./worker-protocol.js").Mode} Mode
 * @typedef {import("./worker-protocol.js").Planner} Planner
 * @typedef {{ start: ArrayLike<number>, goal: ArrayLike<number> }} Pair
 * @typedef {{ success: boolean, planMs: number }} Outcome  how one model's episode on one pair ended
 * @typedef {{ variant: Variant, successes: boolean[], planMs: number[] }} VariantResult  in the pairs' order
 * @typedef {{ env: string, seed: number, mode: Mode, planner: Planner, pairs: { start: number[], goal: number[] }[], results: VariantResult[], stopped: boolean }} BenchmarkResult
 * @typedef {{ done: number, total: number, successes: Record<string, number>, pair: number, start: number[], goal: number[], outcomes: Record<string, Outcome> }} BenchmarkProgress
 *   after each pair that every model has finished: how many are done, each model's successes so
 *   far, and that pair's index, start, goal and outcomes
 */

/**
 * Plans `pairs` with every variant of `variants`: `episode(variant, pair, index)` resolves with
 * that model's outcome. Each model goes through the pairs in order, on its own (the models'
 * episodes run concurrently where `episode` allows it); `onProgress` hears of each pair once
 * every model has finished it, in the pairs' order. Once `signal` aborts, no new episode starts,
 * and the result holds the pairs every model finished (`stopped: true`). An episode that fails
 * stops the others and rejects with its error.
 * @param {{ env: string, seed: number, mode: Mode, planner: Planner, pairs: Pair[], variants: readonly Variant[],
 *   episode: (variant: Variant, pair: Pair, index: number) => Promise<Outcome>,
 *   signal?: AbortSignal, onProgress?: (p: BenchmarkProgress) => void }} spec
 * @returns {Promise<BenchmarkResult>}
 */
export async function runBenchmark({ env, seed, mode, planner, pairs, variants, episode, signal, onProgress }) {
  /** @type {Record<string, Outcome[]>} */
  const outcomes = Object.fromEntries(variants.map((v) => [v, []]));
  const failed = new AbortController();
  const stopped = () => !!signal?.aborted || failed.signal.aborted;
  let reported = 0;
  const successes = Object.fromEntries(variants.map((v) => [v, 0])); // over the pairs reported
  const report = () => {
    const done = Math.min(...variants.map((v) => outcomes[v].length));
    for (; reported < done; reported++) {
      const i = reported;
      for (const v of variants) successes[v] += outcomes[v][i].success ? 1 : 0;
      const pair = { start: Array.from(pairs[i].start), goal: Array.from(pairs[i].goal) };
      onProgress?.({ done: i + 1, total: pairs.length, successes: { ...successes }, pair: i, ...pair, outcomes: Object.fromEntries(variants.map((v) => [v, outcomes[v][i]])) });
    }
  };
  const one = async (/** @type {Variant} */ v) => {
    for (let i = 0; i < pairs.length && !stopped(); i++) {
      try {
        const o = await episode(v, pairs[i], i);
        outcomes[v].push({ success: !!o.success, planMs: o.planMs });
      } catch (err) {
        failed.abort();
        throw err;
      }
      report();
    }
  };
  await Promise.all(variants.map(one));
  const done = Math.min(...variants.map((v) => outcomes[v].length));
  return {
    env,
    seed,
    mode,
    planner,
    pairs: pairs.slice(0, done).map((p) => ({ start: Array.from(p.start), goal: Array.from(p.goal) })),
    results: variants.map((v) => ({
      variant: v,
      successes: outcomes[v].slice(0, done).map((o) => o.success),
      planMs: outcomes[v].slice(0, done).map((o) => o.planMs),
    })),
    stopped: done < pairs.length,
  };
}
