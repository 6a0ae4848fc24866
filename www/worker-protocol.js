// The messages between the page and worker.js, defined once for both sides: the command names,
// the shapes of requests and replies, the error codes, and `errorKind`, which tells what went
// wrong from an error's code (or, until the wasm errors carry codes, its message).
//
// As in candle's workers: a request is `{ id, command, ...args }`; the worker answers it with
// any number of `{ id, status: "progress", ... }`, then one `{ id, status: "complete", output }`
// or one `{ id, error, code }`. A message without a usable id is answered with `id: null`. Big
// arrays in an output travel as transferables.

/**
 * The commands the worker answers, in the order its refusals list them.
 * @typedef {"init" | "envInfo" | "render" | "check" | "place" | "sample" | "manifest" | "load" | "plan" | "evalPairs" | "episode" | "paired" | "media" | "warmup" | "landscape" | "details" | "heatmap" | "geodesic" | "perf" | "crash"} Command
 */
/** @type {readonly Command[]} */
export const COMMANDS = Object.freeze(["init", "envInfo", "render", "check", "place", "sample", "manifest", "load", "plan", "evalPairs", "episode", "paired", "media", "warmup", "landscape", "details", "heatmap", "geodesic", "perf", "crash"]);

/** @typedef {"straight" | "plain"} Variant  a model: straightened, or its unstraightened twin */
/** @type {readonly Variant[]} the variants, in display order */
export const VARIANTS = Object.freeze(["straight", "plain"]);
/** @typedef {"open-loop" | "mpc" | "mpc-cold"} Mode  open loop, MPC warm-started from the previous plan, MPC from the zero action (the Rust API's, the CLI's and RESULTS.json's spellings) */
/** @type {readonly Mode[]} */
export const MODES = Object.freeze(["open-loop", "mpc", "mpc-cold"]);

/**
 * A mode as MODES spells it, from any spelling the page or its links ever used: "open" (links
 * shared before the spellings were unified) is "open-loop". The one place old spellings map.
 * @param {unknown} mode
 * @returns {unknown}
 */
export const canonicalMode = (mode) => (mode === "open" ? "open-loop" : mode);
/** @typedef {"gd" | "cem"} Planner  the wasm package's `planner` option */
/** @type {readonly Planner[]} */
export const PLANNERS = Object.freeze(["gd", "cem"]);
/** @typedef {"global" | "spatial"} Latent  a manifest entry's `latent` */
/** @type {readonly Latent[]} */
export const LATENTS = Object.freeze(["global", "spatial"]);

/**
 * The stable codes of error replies, for callers to match (the message is for people).
 * `workerStopped` is the page's own: it never comes from the worker.
 */
export const CODE = Object.freeze({
  /** not an object, no usable id (then `id` is null) or no command string */
  badMessage: "bad-message",
  /** not one of COMMANDS */
  unknownCommand: "unknown-command",
  /** a missing, mistyped, unknown or out-of-list argument (the message names it) */
  badArgument: "bad-argument",
  /** a model the request needs is not loaded */
  notLoaded: "not-loaded",
  /** `media` or `details` before a plan of that model */
  noPlan: "no-plan",
  /** the manifest or a weights file cannot be fetched */
  downloadFailed: "download-failed",
  /** a weights file's sha256 differs from the manifest's */
  integrity: "integrity",
  /** the wasm module trapped (the page restarts the worker) */
  trap: "trap",
  /** the wasm package refused the input (its message says why), unless its error has a code of its own, which is sent instead */
  refused: "refused",
  /** anything else: a bug in worker.js */
  internal: "internal",
  /** the page's: the worker died with the request in flight (it has been restarted) */
  workerStopped: "worker-stopped",
});
/**
 * The codes of the wasm package's errors (`Error.code`, crate/src/wasm/error.rs and crate/src/error.rs),
 * which the worker passes on unchanged.
 */
export const WASM_CODE = Object.freeze({
  /** a start or goal inside a wall or outside the arena */
  blocked: "blocked",
  /** a state the env cannot take (length, values) */
  badState: "bad-state",
  /** an action with a non-finite component or of the wrong length */
  badAction: "bad-action",
  /** plan options that do not parse (an unknown or mistyped field) */
  badOption: "bad-option",
  /** weights bytes or a manifest entry that cannot be read */
  badFile: "bad-file",
  /** a model used with another env's simulator */
  wrongEnv: "wrong-env",
  /** an env name that is not one of the five */
  unknownEnv: "unknown-env",
});
/** @typedef {string} ErrorCode  one of CODE's or WASM_CODE's values */

// ── Messages ──

/** @typedef {number | string} RequestId  a finite number or a non-empty string, echoed in every reply */
/**
 * A request: the command's arguments (see Commands) are the message's other own properties.
 * @typedef {{ id: RequestId, command: Command } & Record<string, unknown>} Request
 */
/** @typedef {{ id: RequestId | null, status: "progress", timing?: Timing } & Record<string, unknown>} ProgressReply  any number of these before the last reply */
/** @typedef {{ id: RequestId, status: "complete", output: unknown, timing?: Timing }} CompleteReply  the last reply of a request that worked */
/** @typedef {{ id: RequestId | null, error: string, code: ErrorCode }} ErrorReply  the last reply of a request that failed */
/** @typedef {ProgressReply | CompleteReply | ErrorReply} Reply */

/** The id of a message if it has a usable one, else null (the id its refusal carries). */
export function requestId(data) {
  const id = data?.id;
  return Number.isFinite(id) || (typeof id === "string" && id !== "") ? id : null;
}

/** @returns {Request} */
export const request = (id, command, args) => ({ id, command, ...args });
/** @returns {ProgressReply} */
export const progressReply = (id, status, timing) => ({ id, status: "progress", ...status, ...(timing ? { timing } : {}) });
/** @returns {CompleteReply} */
export const completeReply = (id, output, timing) => ({ id, status: "complete", output, ...(timing ? { timing } : {}) });
/** @returns {ErrorReply} */
export const errorReply = (id, err, code) => ({ id, error: String(err?.message ?? err), code });

/** Whether a reply is a request's last: its error or its output. */
export const isError = (reply) => reply.error !== undefined;
export const isComplete = (reply) => reply.status === "complete";

/** An error with a stable machine-readable `code` (CODE) next to its message. */
export class WorkerError extends Error {
  constructor(code, message) {
    super(message);
    this.code = code;
  }
  /** The error an ErrorReply stands for. */
  static of(reply) {
    return new WorkerError(reply.code, reply.error);
  }
}

// ── What went wrong ──

/**
 * What a wasm trap's message says: a panic's `unreachable`, a bad memory access (V8's "memory
 * access out of bounds"; a JS RangeError's "offset is out of bounds" is a bug in JS, not a trap,
 * and restarting the worker would not mend it), wasm-bindgen's aliasing check.
 */
const TRAP_TEXT = /unreachable|RuntimeError|memory access out of bounds|recursive use/i;

/**
 * The kind of a failure (a CODE or WASM_CODE value): its `code` where that says what went wrong.
 * The wasm package's own errors carry codes; only what wasm-bindgen's glue throws by itself (its
 * aliasing check: a plain Error, sent as "refused") has none, and for those and errors without a
 * code the message is read. The one place in JS that recognises an error by its text.
 * @param {any} err  an Error, with or without `code`, or an ErrorReply
 * @returns {ErrorCode | null}
 */
export function errorKind(err) {
  const code = typeof err?.code === "string" && err.code ? err.code : null;
  if (code && code !== CODE.refused && code !== CODE.internal) return code;
  if (TRAP_TEXT.test(String(err?.error ?? err?.message ?? err))) return CODE.trap;
  return code;
}

// ── Request timings: where a request's time went, on the worker's clock ──

/**
 * One phase of a request in the worker (`plan`, `rollout`, `decode`, …), for one model where
 * `variant` says so; `start` and `end` in ms on the clock of the Timing it belongs to.
 * @typedef {{ phase: string, variant?: Variant, start: number, end: number }} Span
 */
/**
 * Where a request's time went in the worker: when its message arrived (`received`), when it
 * started running (`started`: after the requests before it), its phases, and when the reply was
 * posted (`replied`). Times in ms on the worker's clock, whose `performance.timeOrigin` is
 * `origin`; `onPageClock` moves them onto the page's.
 * @typedef {{ origin: number, received: number, started: number, replied: number, spans: Span[] }} Timing
 */
/** A Timing with its times moved onto the clock whose `performance.timeOrigin` is `timeOrigin`. */
export function onPageClock(timing, timeOrigin = performance.timeOrigin) {
  const shift = timing.origin - timeOrigin;
  return {
    received: timing.received + shift,
    started: timing.started + shift,
    replied: timing.replied + shift,
    spans: timing.spans.map((s) => ({ ...s, start: s.start + shift, end: s.end + shift })),
  };
}

// ── Resource timings (the `perf` command's and the page's) ──

/**
 * @typedef {{ name: string, transferSize: number, encodedBodySize: number, duration: number, start: number, end: number }} ResourceTiming
 * bytes and times of one download; `start` and `end` on the clock of the page whose
 * `performance.timeOrigin` is `timeOrigin`
 */
/** @returns {ResourceTiming[]} this global's downloads so far */
export function resourceTimings(timeOrigin = performance.timeOrigin) {
  const shift = performance.timeOrigin - timeOrigin;
  return /** @type {PerformanceResourceTiming[]} */ (performance.getEntriesByType("resource")).map((r) => ({
    name: r.name,
    transferSize: r.transferSize,
    encodedBodySize: r.encodedBodySize,
    duration: r.duration,
    start: r.startTime + shift,
    end: r.responseEnd + shift,
  }));
}

// ── The commands: arguments and outputs ──

/** @typedef {string} EnvName  one of the wasm package's `envNames()` */
/** @typedef {Float32Array | number[]} State  a full state of the env: its `stateNames()`, in order */
/** @typedef {{ x0: number, y0: number, cell: number, width: number, height: number }} Grid  the heatmap grid */
/**
 * Planner options, checked by the wasm package (docs/js-api.md); `cost: ""` means each planner's default.
 * @typedef {{ planner?: Planner } & Record<string, unknown>} PlanOptions
 */
/** @typedef {{ file: string, loaded: number, total: number, cached: boolean, variant: Variant }} LoadProgress */
/** @typedef {{ variant: Variant, latentDim: number, lambda: number, file: string, cached: boolean }} LoadedModel */
/**
 * Phase 1 of a plan of one model: the plan, the simulator executing it, success. Small (no
 * frames): its imagined rollout and playback frames come from `media`.
 * @typedef {object} PlanResult
 * @property {number} planId  numbers the worker's plans; `media` and `details` say which they describe
 * @property {Variant} variant
 * @property {"open-loop" | "mpc"} mode  `cold` says which MPC
 * @property {boolean} cold  MPC with every replan from the zero action
 * @property {Planner} planner
 * @property {number} stateLen
 * @property {Float32Array} path  the executed agent positions, flat [x, y, …]
 * @property {Float32Array} actions  the executed actions, flat [ax, ay, …]
 * @property {boolean} success  as the simulator judges it
 * @property {number} firstSuccess  the first step at the goal, or -1
 * @property {number} finalDistance
 * @property {Float32Array} losses  the plan's cost per iteration
 * @property {number} finalLoss
 * @property {number} planMs  in wasm
 * @property {number | null} mpcMs
 * @property {number} wallMs
 * @property {number} replans
 * @property {number} imaginedCount  predicted frames (`media` decodes them)
 * @property {number} imageSize  their side
 * @property {number} frameskip  env steps per model step
 * @property {Int32Array} frameIndex  the steps `media` renders playback frames of
 * @property {number} frameSize  their side
 */
/**
 * The pictures of one model's last plan, after its result: the imagined rollout and the
 * simulator's playback frames.
 * @typedef {object} PlanMedia
 * @property {Variant} variant
 * @property {number} planId  the plan they belong to
 * @property {Uint8Array} imagined  the decoded predicted frames, RGBA, `imaginedCount` of `imageSize`²
 * @property {number} imaginedCount
 * @property {number} imageSize
 * @property {ImageData[]} frames  simulator frames of `frameSize`², at steps `frameIndex` (made in Rust: `Env.renderStateImageData`)
 * @property {Int32Array} frameIndex
 * @property {number} frameSize
 */
/**
 * Phase 2: iterates executed (for the iteration slider), latent PCA, conditioning.
 * @typedef {object} PlanDetails
 * @property {Variant} variant
 * @property {number} planId  the plan they belong to
 * @property {Float32Array[]} iteratePaths  agent positions of each kept iterate, executed
 * @property {number[]} iterateIndex  the iteration of each
 * @property {{ points: Float32Array, explained: number[], meanCosine: number | null }} pca  of the executed trajectory's latents
 * @property {{ condition?: number, error?: string } & Record<string, unknown>} conditioning  Model.conditioning, or why not
 */
/**
 * @typedef {object} Heatmap
 * @property {Variant} variant
 * @property {number} width
 * @property {number} height
 * @property {Float32Array} latent  squared latent distance to the goal per cell, NaN where blocked
 * @property {Float32Array} geodesic  NaN where blocked or unreachable
 * @property {number} spearman
 * @property {number} pearson
 * @property {number} positionSpearman  what the agent's position as the latent would score
 * @property {number} ms
 */

/**
 * How one benchmark episode ended.
 * @typedef {{ success: boolean, firstSuccess: number, planMs: number, replans: number, finalState: Float32Array }} EpisodeOutcome
 */
/** @typedef {{ successes: number, episodes: number, rate: number, ci95: [number, number] }} Rate  a success rate and its Wilson 95 % interval */
/**
 * Two models on the same episodes: each one's rate, the episodes only one solved, and the
 * one-sided exact McNemar p either way.
 * @typedef {{ first: Rate, second: Rate, onlyFirst: number, onlySecond: number, pFirstBetter: number, pSecondBetter: number }} PairedTest
 */

/**
 * Each command's arguments and output.
 * @typedef {object} Commands
 * @property {{ args: {}, output: { envNames: EnvName[], planDefaults: object, paperRows: Record<EnvName, { straight: { openLoop: number, mpc: number }, plain: { openLoop: number, mpc: number } } | null> } }} init  waits for the wasm module; the paper's Table 1 rows by env (`paperRow`)
 * @property {{ args: { env: EnvName }, output: { name: EnvName, stateNames: string[], actionSpace: { low: number[], high: number[] }, grid: Grid, geometry: object, state: Float32Array } }} envInfo
 * @property {{ args: { env: EnvName, state: State, size: number }, output: { rgba: Uint8Array, size: number } }} render  `size`² RGBA
 * @property {{ args: { env: EnvName, state: State }, output: { state: Float32Array } }} check  the state as the simulator takes it (refused inside walls, saying why)
 * @property {{ args: { env: EnvName, context: State, x: number, y: number }, output: { state: Float32Array } }} place  the agent of `context` moved to (x, y) at rest
 * @property {{ args: { env: EnvName, seed: number }, output: { start: Float32Array, goal: Float32Array } }} sample  a reachable pair
 * @property {{ args: { weights: string }, output: { models: object[] } }} manifest  the manifest.json under the weights URL
 * @property {{ args: { env: EnvName, variants: Variant[], weights: string, latent?: Latent }, progress: LoadProgress, output: { loaded: LoadedModel[], missing: string[] } }} load  fetches, checks and loads; frees other envs' models
 * @property {{ args: { env: EnvName, variants: Variant[], start: State, goal: State, options?: PlanOptions, mode?: Mode }, progress: { phase: "planning", variant: Variant } | { phase: "result", result: PlanResult, timing: Timing }, output: { results: PlanResult[] } }} plan  every model in one request; each result but the last also comes as progress as soon as it is in
 * @property {{ args: { env: EnvName, seed: number, pairs: number, mode?: Mode, planner?: Planner }, output: { pairs: { start: Float32Array, goal: Float32Array }[] } }} evalPairs  the evaluation pairs `straightedge eval --seeds SEED --episodes PAIRS` plans (a benchmark's mode and planner checked with them)
 * @property {{ args: { env: EnvName, variant: Variant, start: State, goal: State, options?: PlanOptions, mode: Mode }, output: EpisodeOutcome }} episode  one episode to its end, as `straightedge eval` runs it
 * @property {{ args: { first: boolean[], second: boolean[] }, output: PairedTest }} paired  the wasm package's `paired`
 * @property {{ args: { env: EnvName, variants: Variant[] }, output: { media: PlanMedia[] } }} media  of each variant's last plan (background work: a plan asked for meanwhile goes first)
 * @property {{ args: { env: EnvName, variants: Variant[], start: State, goal: State, options?: PlanOptions }, output: { rounds: number[], ms: number, sample: PlanResult } }} warmup  throwaway open-loop plans until planning runs at full speed: each one's ms, the last one's result
 * @property {{ args: { env: EnvName, variant: Variant, start: State, goal: State, side: number, cellStart: number, cellEnd: number, options?: PlanOptions }, output: { side: number, cellStart: number, cellEnd: number, low: number[], high: number[], values: Float32Array, ms: number } }} landscape  a block of cells of Model.landscape
 * @property {{ args: { env: EnvName, variants: Variant[] }, output: { details: PlanDetails[] } }} details  of each variant's last plan (background work, as `media`)
 * @property {{ args: { env: EnvName, variants: Variant[], goal: State }, output: { heatmaps: Heatmap[] } }} heatmap
 * @property {{ args: { env: EnvName, goal: State, neighbors?: number }, output: { grid: Grid, distances: Float32Array } }} geodesic  NaN where blocked
 * @property {{ args: { timeOrigin?: number }, output: { resources: ResourceTiming[], timeOrigin: number, memoryBytes: number } }} perf  the worker's downloads, on the clock of `timeOrigin`
 * @property {{ args: {}, output: {} }} crash  kills the worker from inside (to exercise recovery)
 */
