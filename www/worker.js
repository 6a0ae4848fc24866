// The module Worker that hosts the wasm package, the environments and the models. Every
// simulation, plan and heatmap runs here so the page stays responsive. This file dispatches: a
// message is checked (its shape, the command: one of COMMANDS, then an entry of a table without
// a prototype; each argument against the command's list: worker/args.js), its command runs
// against the wasm API, and the result is posted. The state lives in worker/state.js, the
// weights' loading in worker/weights.js, the plans and their pictures in worker/plans.js.
//
// The messages in and out, the commands and the error codes are defined in worker-protocol.js.
import { CODE, COMMANDS, LATENTS, MODES, canonicalMode, PLANNERS, VARIANTS, WorkerError, completeReply, errorReply, progressReply, requestId, resourceTimings } from "./worker-protocol.js";
import { arg, checkArgs, show } from "./worker/args.js";
import { detailsOne, heatmapOne, mediaOne, planOne, warmUp } from "./worker/plans.js";
import { Spans, env, inState, lastOf, model, ready, requireModels, se } from "./worker/state.js";
import { loadModels, manifest } from "./worker/weights.js";

// ── Commands (COMMANDS in worker-protocol.js): a table without a prototype ──

const commands = Object.assign(Object.create(null), {
  init: {
    args: {},
    async run() {
      await ready;
      const envNames = se.envNames();
      return { envNames, planDefaults: se.planDefaults(), paperRows: Object.fromEntries(envNames.map((e) => [e, se.paperRow(e, "global")])) };
    },
  },
  envInfo: {
    args: { env: arg.env },
    run({ env: name }) {
      const e = env(name);
      return {
        name,
        stateNames: e.stateNames(),
        actionSpace: e.actionSpace(),
        grid: e.grid(),
        geometry: e.geometry(),
        state: Float32Array.from(e.state()),
      };
    },
  },
  render: {
    args: { env: arg.env, state: arg.state, size: arg.number() },
    run({ env: name, state, size }) {
      return { rgba: env(name).renderState(state, size), size };
    },
  },
  /** Validates a full state (refused inside walls, with the env's reason). */
  check: {
    args: { env: arg.env, state: arg.state },
    run({ env: name, state }) {
      const e = env(name);
      return inState(e, state, () => ({ state: e.state() }));
    },
  },
  /** The agent of `context` moved to (x, y) at rest. */
  place: {
    args: { env: arg.env, context: arg.state, x: arg.number(), y: arg.number() },
    run({ env: name, context, x, y }) {
      const e = env(name);
      return inState(e, context, () => ({ state: e.placeAgent(x, y) }));
    },
  },
  sample: {
    args: { env: arg.env, seed: arg.number() },
    run({ env: name, seed }) {
      const { start, goal } = env(name).sampleStartGoal(seed);
      return { start: Float32Array.from(start), goal: Float32Array.from(goal) };
    },
  },
  manifest: {
    args: { weights: arg.url },
    run: ({ weights }) => manifest(weights),
  },
  load: {
    args: { env: arg.env, variants: arg.variants, weights: arg.url, latent: arg.oneOf(LATENTS, "global") },
    run: (args, progress) => loadModels(args, progress),
  },
  plan: {
    args: { env: arg.env, variants: arg.variants, start: arg.state, goal: arg.state, options: arg.options, mode: (v, name) => arg.oneOf(MODES, "open-loop")(canonicalMode(v), name) },
    run({ env: name, variants, start, goal, options, mode }, progress, spans) {
      requireModels(name, variants);
      const results = [];
      for (const v of variants) {
        progress({ phase: "planning", variant: v });
        results.push(planOne(name, v, start, goal, options, mode, spans));
        // Each model's result goes to the page as soon as it is in (small: no frames in it).
        if (results.length < variants.length) progress({ phase: "result", result: results.at(-1) }, true);
      }
      return { results };
    },
  },
  /**
   * The evaluation pairs `straightedge eval --env ENV --seeds SEED --episodes N` plans
   * (`evalPairs`): the page's opening pair and a benchmark's pairs. A benchmark sends its mode and
   * planner too, so that a bad one is refused before it runs.
   */
  evalPairs: {
    args: { env: arg.env, seed: arg.number(), pairs: arg.number(), mode: arg.oneOf(MODES, "open-loop"), planner: arg.oneOf(PLANNERS, "gd") },
    run({ env: name, seed, pairs }) {
      return { pairs: se.evalPairs(name, seed, pairs, false).map((p) => ({ start: Float32Array.from(p.start), goal: Float32Array.from(p.goal) })) };
    },
  },
  /** One episode of one model to its end (`Model.episode`): what a benchmark counts. */
  episode: {
    args: { env: arg.env, variant: arg.oneOf(VARIANTS), start: arg.state, goal: arg.state, options: arg.options, mode: arg.oneOf(MODES) },
    run({ env: name, variant, start, goal, options, mode }, progress, spans) {
      const run = spans.time("episode", () => model(name, variant).episode(env(name), start, goal, options, mode), variant);
      const n = run.states.length / start.length;
      return { success: run.success, firstSuccess: run.firstSuccess, planMs: run.planMs / Math.max(1, run.plans.length), replans: run.replans ?? 0, finalState: Float32Array.from(run.states.slice((n - 1) * start.length)) };
    },
  },
  /** Two models' successes on the same episodes compared (`paired`: rates, Wilson intervals, McNemar). */
  paired: {
    args: { first: arg.wasm, second: arg.wasm },
    run: ({ first, second }) => se.paired(first, second),
  },
  /** The imagined rollout and the playback frames of each variant's last plan. */
  media: {
    args: { env: arg.env, variants: arg.variants },
    async run({ env: name, variants }, progress, spans) {
      requireModels(name, variants);
      const last = lastOf(name, variants, "show");
      const media = [];
      for (const l of last) media.push(await mediaOne(name, l, spans));
      return { media };
    },
  },
  /** Throwaway plans until planning runs at full speed (before the page says it is ready). */
  warmup: {
    args: { env: arg.env, variants: arg.variants, start: arg.state, goal: arg.state, options: arg.options },
    run({ env: name, variants, start, goal, options }, progress, spans) {
      requireModels(name, variants);
      return warmUp(name, variants, start, goal, options, "open-loop", spans);
    },
  },
  /** Cells `cellStart..cellEnd` (row by row) of the action-space loss landscape of one model (GD options). */
  landscape: {
    args: {
      env: arg.env,
      variant: arg.oneOf(VARIANTS),
      start: arg.state,
      goal: arg.state,
      side: arg.number(),
      cellStart: arg.number(),
      cellEnd: arg.number(),
      options: arg.options,
    },
    run({ env: name, variant, start, goal, side, cellStart, cellEnd, options }) {
      const out = model(name, variant).landscape(env(name), start, goal, side, cellStart, cellEnd, options);
      return { ...out, values: Float32Array.from(out.values) };
    },
  },
  details: {
    args: { env: arg.env, variants: arg.variants },
    async run({ env: name, variants }, progress, spans) {
      requireModels(name, variants);
      const last = lastOf(name, variants, "describe");
      const details = [];
      for (const l of last) details.push(await detailsOne(name, l, spans));
      return { details };
    },
  },
  heatmap: {
    args: { env: arg.env, variants: arg.variants, goal: arg.state },
    run({ env: name, variants, goal }) {
      requireModels(name, variants);
      return { heatmaps: variants.map((v) => heatmapOne(name, v, goal)) };
    },
  },
  geodesic: {
    args: { env: arg.env, goal: arg.state, neighbors: arg.number(8) },
    run({ env: name, goal, neighbors }) {
      const e = env(name);
      // The door (Wall) and the block (PushT) of the goal shape the free space.
      const g = inState(e, goal, () => e.geodesic(goal[0], goal[1], neighbors));
      return { grid: g.grid, distances: Float32Array.from(g.distances, (d) => (d == null ? NaN : d)) };
    },
  },
  /** Resource timings seen by the worker (the wasm and weights downloads happen here). */
  perf: {
    args: { timeOrigin: arg.number(performance.timeOrigin) },
    run({ timeOrigin }) {
      // On the page's clock, so the two lists line up.
      return { resources: resourceTimings(timeOrigin), timeOrigin: performance.timeOrigin, memoryBytes: se.memoryBytes() };
    },
  },
  crash: {
    args: {},
    run() {
      // For the recovery path: the page restarts a dead worker and keeps its start and goal.
      setTimeout(() => {
        throw new Error("worker crashed on request");
      });
      return {};
    },
  },
});
if (Object.keys(commands).join() !== COMMANDS.join()) throw new Error("worker.js: the command table differs from COMMANDS in worker-protocol.js");

function transferables(value, out = new Set()) {
  if (ArrayBuffer.isView(value)) out.add(value.buffer);
  else if (globalThis.ImageData && value instanceof ImageData) out.add(value.data.buffer);
  else if (Array.isArray(value)) value.forEach((v) => transferables(v, out));
  else if (value && typeof value === "object") Object.values(value).forEach((v) => transferables(v, out));
  return [...out];
}

/** The stable code of an error thrown while a command ran (CODE in worker-protocol.js). */
function codeOf(err) {
  if (err instanceof WorkerError) return err.code;
  if (err instanceof WebAssembly.RuntimeError) return CODE.trap;
  if (typeof err?.code === "string" && err.code) return err.code;
  // wasm-bindgen turns a JsError into a plain Error; TypeError and the like are this file's bugs.
  return err?.constructor === Error ? CODE.refused : CODE.internal;
}

/** The request a message carries, or a WorkerError saying why there is none. */
function parse(data) {
  if (data === null || typeof data !== "object" || Array.isArray(data) || ArrayBuffer.isView(data)) {
    throw new WorkerError(CODE.badMessage, `a message must be an object { id, command, ...args }, got ${show(data)}`);
  }
  const { id, command, ...given } = data;
  if (requestId(data) === null) {
    throw new WorkerError(CODE.badMessage, `a message needs an id (a number or a non-empty string), got ${show(id)}`);
  }
  if (typeof command !== "string") throw new WorkerError(CODE.badMessage, `a message needs a command name (a string), got ${show(command)}`);
  if (!COMMANDS.includes(/** @type {any} */ (command))) {
    throw new WorkerError(CODE.unknownCommand, `unknown worker command ${show(command)}: expected one of ${COMMANDS.join(", ")}`);
  }
  return { id, command, given };
}

self.onmessage = async ({ data }) => {
  const spans = new Spans(performance.now());
  const id = requestId(data);
  try {
    const request = parse(data);
    await ready;
    spans.started = performance.now();
    const { args, run } = commands[request.command];
    const checked = spans.time("check", () => checkArgs(request.command, args, request.given));
    // A progress reply may carry a result: then it is timed too (`timed`).
    const progress = (status, timed = false) => self.postMessage(progressReply(id, status, timed ? spans.timing() : undefined));
    const output = await run(checked, progress, spans);
    /** @type {any} */ (self).postMessage(completeReply(id, output, spans.timing()), transferables(output));
  } catch (err) {
    self.postMessage(errorReply(id, err, codeOf(err)));
  }
};
