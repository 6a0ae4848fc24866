// The module Worker that hosts the wasm package, the environments and the models. Every
// simulation, plan and heatmap runs here so the page stays responsive.
//
// The messages in and out, the commands and the error codes are defined in worker-protocol.js.
// Every message is checked before anything runs: its shape, the command (one of COMMANDS, then
// an entry of a table without a prototype), and each argument against the command's list, so a
// bad request is refused without touching the loaded models or the environments.
import init, * as se from "./pkg/straightedge.js";
import { CODE, COMMANDS, LABELS, LATENTS, MODES, canonicalMode, PLANNERS, VARIANTS, WorkerError, completeReply, errorReply, progressReply, requestId, resourceTimings } from "./worker-protocol.js";

const ready = init({ module_or_path: new URL("./pkg/straightedge_bg.wasm", import.meta.url) });
const envs = new Map(); // name → Env
const models = new Map(); // `${env}/${variant}` → { model, entry }
const manifests = new Map(); // weights base URL → manifest
const CACHE = "straightedge-weights-v1";
/** Side of the frames rendered for playback (the page scales them). */
const FRAME = 192;
/** Most frames sent back for one playback (longer runs are subsampled). */
const MAX_FRAMES = 240;
/** Most optimisation iterates turned into simulated paths for the iteration slider. */
const MAX_ITERATES = 60;
/** Background work comes in pieces of a few ms, between which a plan can run. */
const FRAMES_PER_PIECE = 4;
const ITERATES_PER_PIECE = 4;
/** States encoded per piece: the encoder's batch (WorldModel::encode_rgb runs 16 frames at a time). */
const ENCODE_PER_PIECE = 16;
/** The warm-up's limits: throwaway plans, and ms. */
const WARM_ROUNDS = 10;
const WARM_MS = 2500;
/** How long the worker waits, idle after the warm-up, before it warms up the pictures' and details' code. */
const WARM_EXTRAS_AFTER_MS = 1000;

const badArgument = (message) => new WorkerError(CODE.badArgument, message);

/** The phases of one request, timed on the worker's clock (sent back as the reply's `timing`). */
class Spans {
  constructor(received) {
    this.received = received;
    this.started = received;
    this.list = [];
  }
  /** Runs `fn`, recording how long it took as `phase` (of `variant`, where it is one model's). */
  time(phase, fn, variant) {
    const start = performance.now();
    try {
      return fn();
    } finally {
      this.list.push({ phase, ...(variant ? { variant } : {}), start, end: performance.now() });
    }
  }
  /** The Timing of worker-protocol.js, as of now. */
  timing() {
    return { origin: performance.timeOrigin, received: this.received, started: this.started, replied: performance.now(), spans: this.list };
  }
}

function env(name) {
  if (!envs.has(name)) envs.set(name, new se.Env(name));
  return envs.get(name);
}

function model(envName, variant) {
  const m = models.get(`${envName}/${variant}`);
  if (!m) throw new WorkerError(CODE.notLoaded, `the ${LABELS[variant]} ${envName} model is not loaded`);
  return m.model;
}

/** Throws unless every listed model of `envName` is loaded: checked before a request changes anything. */
function requireModels(envName, variants) {
  for (const v of variants) model(envName, v);
}

// ── Weights: manifest, streaming fetch with progress, Cache API (the digest is checked in Rust) ──

/** The manifest under a weights base URL, fetched once per worker (concurrent loads share it). */
function manifest(base) {
  if (!manifests.has(base)) {
    const url = new URL("manifest.json", base);
    const p = fetch(url, { cache: "no-cache" }).then((res) => {
      if (!res.ok) throw new WorkerError(CODE.downloadFailed, `cannot read ${url}: HTTP ${res.status}`);
      return res.json();
    });
    p.catch(() => manifests.delete(base)); // a failure is retried next time
    manifests.set(base, p);
  }
  return manifests.get(base);
}

async function openCache() {
  try {
    return globalThis.caches ? await caches.open(CACHE) : null;
  } catch {
    return null; // opaque origins and some private modes refuse the Cache API
  }
}

/**
 * The bytes of one listed weights file, from the cache or the network (as the manifest's
 * digest keys it). The digest is checked in Rust as the model loads (`Model.fromManifest`):
 * `keep` stores fresh bytes in the cache once they have passed, `evict` drops cached bytes
 * that failed.
 */
async function weightBytes(base, entry, progress) {
  const url = new URL(entry.file, base).href;
  const key = `${url}?sha256=${entry.sha256}`;
  const cache = await openCache();
  let bytes = null;
  let cached = false;
  const hit = await cache?.match(key);
  if (hit) {
    bytes = new Uint8Array(await hit.arrayBuffer());
    cached = true;
    progress({ file: entry.file, loaded: bytes.length, total: bytes.length, cached });
  } else {
    const res = await fetch(url);
    if (!res.ok) throw new WorkerError(CODE.downloadFailed, `cannot download ${entry.file}: HTTP ${res.status}`);
    // The manifest's size, not Content-Length: that one counts compressed bytes under gzip.
    const total = entry.bytes || Number(res.headers.get("content-length")) || 0;
    const chunks = [];
    let loaded = 0;
    const reader = res.body.getReader();
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      chunks.push(value);
      loaded += value.length;
      progress({ file: entry.file, loaded, total, cached });
    }
    bytes = new Uint8Array(loaded);
    let at = 0;
    for (const c of chunks) {
      bytes.set(c, at);
      at += c.length;
    }
  }
  const keep = async () => {
    if (cached || !cache) return;
    try {
      await cache.put(key, new Response(bytes, { headers: { "content-type": "application/octet-stream" } }));
    } catch {
      /* quota: the next visit downloads again */
    }
  };
  const evict = async () => {
    if (cached) await cache.delete(key);
  };
  return { bytes, cached, keep, evict };
}

/** Loads `variants` of `envName`; the arguments were checked, so evicting other envs is wanted. */
async function loadModels({ env: envName, variants, weights, latent }, progress) {
  // Only the current env's models stay in wasm memory (switching back reloads from the cache).
  for (const [key, { model: m }] of models) {
    if (!key.startsWith(`${envName}/`)) {
      m.free();
      models.delete(key);
      lastPlans.delete(key);
    }
  }
  const list = await manifest(weights);
  const out = [];
  const missing = [];
  for (const variant of variants) {
    const entry = list.models.find((m) => m.env === envName && m.variant === variant && (m.latent ?? "global") === latent);
    if (!entry) {
      missing.push(`${envName}-${latent}-${variant}.safetensors`);
      continue;
    }
    const key = `${envName}/${variant}`;
    if (!models.has(key) || models.get(key).entry.sha256 !== entry.sha256) {
      const { bytes, cached, keep, evict } = await weightBytes(weights, entry, (p) => progress({ ...p, variant }));
      let fresh; // the old one stays if this throws
      try {
        fresh = se.Model.fromManifest(bytes, entry);
      } catch (err) {
        await evict();
        if (err.code !== "bad-file") throw err;
        throw new WorkerError(CODE.integrity, `${err.message} — refusing to load it`);
      }
      await keep();
      models.get(key)?.model.free();
      models.set(key, { model: fresh, entry, cached });
    }
    const { model: m, cached } = models.get(key);
    out.push({ variant, latentDim: m.latentDim, lambda: entry.lambda, file: entry.file, cached: !!cached });
  }
  return { loaded: out, missing };
}

// ── Planning ──

function xyPath(states, stride, n) {
  const xy = new Float32Array(n * 2);
  for (let t = 0; t < n; t++) {
    xy[2 * t] = states[t * stride];
    xy[2 * t + 1] = states[t * stride + 1];
  }
  return xy;
}

/** The steps of a run whose simulator frames are rendered for playback (at most MAX_FRAMES). */
function frameSteps(n) {
  const keep = [];
  const every = Math.max(1, Math.ceil(n / MAX_FRAMES));
  for (let t = 0; t < n; t += every) keep.push(t);
  if (keep[keep.length - 1] !== n - 1) keep.push(n - 1);
  return keep;
}

/**
 * Gives the page's requests a turn: long work calls this between its pieces, so a plan asked
 * for meanwhile waits for one piece at most. `priority` is the Prioritized Task Scheduling
 * API's: "user-visible" (the pictures of the plan on show) runs in turn with the messages that
 * came in, "background" (the plots' details) only when nothing else waits.
 */
function pause(priority) {
  const scheduler = /** @type {any} */ (globalThis).scheduler;
  if (scheduler?.postTask) return scheduler.postTask(() => {}, { priority });
  return new Promise((resolve) => setTimeout(resolve, 0));
}
/** What the media and details passes need from each variant's last plan. */
const lastPlans = new Map();
/** Numbers the plans, so the page can tell which plan media and details belong to. */
let planCount = 0;

/**
 * Phase 1 of a plan, all the page needs to draw the result: one episode run to its end in Rust
 * (`Model.episode`, the code `straightedge eval` runs: the plan, the simulator executing it,
 * open loop or MPC, and success as the simulator judges it). The loss curve, the iterates and
 * the imagined rollout are those of the episode's first plan, the one that ran from the start.
 * The imagined rollout's frames and the playback frames come from `media` afterwards, the
 * heavier extras from `details`. `keep: false` (the warm-up) leaves the last plan as it was.
 */
function planOne(envName, variant, s0, g0, opts, mode, spans, keep = true) {
  const e = env(envName);
  const m = model(envName, variant);
  const stride = e.stateNames().length;
  e.setState(s0);
  const t0 = performance.now();
  const run = spans.time("episode", () => m.episode(e, s0, g0, { ...opts, recordIterates: true }, mode), variant);
  // An MPC episode whose start already meets the goal makes no plan: the page still shows the
  // plan the model would make from there.
  const plan = run.plans[0] ?? spans.time("plan", () => m.plan(e, s0, g0, { ...opts, recordIterates: true }), variant);
  const wallMs = performance.now() - t0;
  const states = Float32Array.from(run.states);
  const n = states.length / stride;
  const final = states.subarray((n - 1) * stride);
  const planId = keep ? ++planCount : 0;
  const last = { planId, start: s0, states, n, stride, iterates: plan.iterates, predicted: Float32Array.from(plan.predicted), horizon: opts.horizon };
  if (keep) lastPlans.set(`${envName}/${variant}`, last);
  return {
    ...(keep ? {} : { warm: last }), // the warm-up's own media and details pass
    planId,
    variant,
    mode: mode === "mpc-cold" ? "mpc" : mode,
    cold: mode === "mpc-cold",
    planner: opts.planner,
    stateLen: stride,
    path: xyPath(states, stride, n),
    actions: Float32Array.from(run.actions),
    success: run.success,
    firstSuccess: run.firstSuccess,
    finalDistance: Math.hypot(final[0] - g0[0], final[1] - g0[1]),
    finalState: Float32Array.from(final),
    losses: Float32Array.from(plan.losses),
    finalLoss: plan.finalLoss,
    planMs: run.plans[0] ? run.planMs / run.plans.length : plan.ms,
    mpcMs: mode === "open-loop" ? null : run.ms,
    wallMs,
    replans: mode === "open-loop" ? 0 : run.replans,
    imaginedCount: plan.predicted.length / m.latentDim,
    imageSize: m.imageSize,
    frameskip: run.frameskip,
    frameIndex: Int32Array.from(frameSteps(n)),
    frameSize: FRAME,
  };
}

/** The last plans of `variants`, or a no-plan error naming the first without one. */
function lastOf(envName, variants, what) {
  return variants.map((v) => {
    const last = lastPlans.get(`${envName}/${v}`);
    if (!last) throw new WorkerError(CODE.noPlan, `no ${v} ${envName} plan to ${what}: plan first`);
    return { variant: v, ...last };
  });
}

/**
 * After phase 1: the imagined rollout decoded to frames and the simulator's playback frames
 * (`frameIndex`'s steps), one piece at a time so that a plan asked for meanwhile goes first
 * (`priority`: the pieces', as `pause` takes it).
 */
async function mediaOne(envName, last, spans, priority = "user-visible") {
  const { variant, planId, states, n, stride, predicted } = last;
  const e = env(envName);
  const m = model(envName, variant);
  const d = m.latentDim;
  const imaginedCount = predicted.length / d;
  const imageBytes = m.imageSize * m.imageSize * 4;
  const imagined = new Uint8Array(imaginedCount * imageBytes);
  for (let k = 0; k < imaginedCount; k++) {
    await pause(priority);
    spans.time("decode", () => imagined.set(m.decodeRgba(predicted.subarray(k * d, (k + 1) * d), 1), k * imageBytes), variant);
  }
  const keep = frameSteps(n);
  const size = FRAME * FRAME * 4;
  const frames = new Uint8Array(keep.length * size);
  for (let k0 = 0; k0 < keep.length; k0 += FRAMES_PER_PIECE) {
    await pause(priority);
    spans.time("frames", () => {
      for (let k = k0; k < Math.min(keep.length, k0 + FRAMES_PER_PIECE); k++) {
        frames.set(e.renderState(states.subarray(keep[k] * stride, (keep[k] + 1) * stride), FRAME), k * size);
      }
    }, variant);
  }
  return { variant, planId, imagined, imaginedCount, imageSize: m.imageSize, frames, frameIndex: Int32Array.from(keep), frameSize: FRAME };
}

/**
 * Phase 2: each recorded iterate executed in the simulator (for the iteration slider), the PCA
 * of the executed trajectory's latents, and the planning problem's conditioning; in pieces, as
 * `mediaOne`.
 */
async function detailsOne(envName, last, spans) {
  const { variant, planId, start, states, n, stride, iterates } = last;
  const e = env(envName);
  const m = model(envName, variant);
  const every = Math.max(1, Math.ceil(iterates.length / MAX_ITERATES));
  const iteratePaths = [];
  const iterateIndex = [];
  for (let k0 = 0; k0 < iterates.length; k0 += every * ITERATES_PER_PIECE) {
    await pause("background");
    spans.time("iterates", () => {
      for (let k = k0; k < Math.min(iterates.length, k0 + every * ITERATES_PER_PIECE); k += every) {
        const s = e.rollout(start, iterates[k]);
        iteratePaths.push(xyPath(s, stride, s.length / stride));
        iterateIndex.push(k);
      }
    }, variant);
  }
  // The executed states' latents, ENCODE_PER_PIECE at a time (the encoder's own batch, so the
  // latents are the same bit for bit as in one call).
  const z = new Float32Array(n * m.latentDim);
  for (let t0 = 0; t0 < n; t0 += ENCODE_PER_PIECE) {
    const t1 = Math.min(n, t0 + ENCODE_PER_PIECE);
    await pause("background");
    spans.time("encode", () => z.set(m.encodeStates(e, states.subarray(t0 * stride, t1 * stride), t1 - t0), t0 * m.latentDim), variant);
  }
  await pause("background");
  const pca = spans.time("pca", () => { const p = se.latentPath(z, n, m.latentDim); return { ...p, points: Float32Array.from(p.points) }; }, variant);
  await pause("background");
  let conditioning;
  try {
    conditioning = spans.time("conditioning", () => m.conditioning(e, start, last.horizon), variant);
  } catch (err) {
    conditioning = { error: err.message }; // the page shows why instead of the number
  }
  return { variant, planId, iteratePaths, iterateIndex, pca, conditioning };
}

/**
 * Throwaway plans until the planner runs at full speed: the browser compiles the hot wasm
 * functions again, optimised, only after they have run for a while and on a background thread
 * (a first plan took 125–430 ms against 22–30 later), so the page runs this before it says it is
 * ready. The models take turns (they share the code), with a pause as long as each plan between
 * them (for the compiler's thread, which on a busy machine needs the core this one would take).
 * The plans stop once the speed has settled: three in a row within 25 % of each other and at
 * most a third of the first (the optimised code came: half-optimised, plans settled for a while
 * at a half), or four in a row within 25 % (it was there
 * already: another worker of the page warmed it up); or after WARM_ROUNDS, or once WARM_MS have
 * passed. Returns each plan's ms and the last plan's result (for the page to warm up its drawing
 * with; planId 0). The pictures' and the details' code runs later (`warmExtras`).
 */
async function warmUp(envName, variants, s0, g0, opts, mode, spans) {
  const t0 = performance.now();
  const rounds = [];
  let first;
  let sample;
  for (let round = 0; round < WARM_ROUNDS; round++) {
    const r0 = performance.now();
    const variant = variants[round % variants.length];
    sample = planOne(envName, variant, s0, g0, opts, mode, spans, false);
    first ??= { variant, planId: 0, ...sample.warm };
    const ms = performance.now() - r0;
    rounds.push(ms);
    const settled = (k) => rounds.length >= k && Math.max(...rounds.slice(-k)) <= 1.25 * Math.min(...rounds.slice(-k));
    if ((settled(3) && ms <= rounds[0] / 3) || settled(4) || performance.now() - t0 > WARM_MS) break;
    await new Promise((resolve) => setTimeout(resolve, ms));
  }
  delete sample.warm;
  const plans = planCount;
  setTimeout(() => planCount === plans && warmExtras(envName, first), WARM_EXTRAS_AFTER_MS);
  return { rounds, ms: performance.now() - t0, sample };
}

/**
 * The warm-up's second part, once the page has been idle for WARM_EXTRAS_AFTER_MS after it (a
 * plan asked for before does it instead): the first throwaway plan's pictures and details, made
 * and dropped. Run at once, their first, slow run and the optimising compiler's work on them
 * took the cores from a plan asked for right after the page was ready.
 */
async function warmExtras(envName, last) {
  try {
    const spans = new Spans(performance.now());
    await pause("background");
    await mediaOne(envName, last, spans, "background");
    await detailsOne(envName, last, spans);
  } catch {
    /* the env or its models changed meanwhile: nothing to warm */
  }
}

function heatmapOne(envName, variant, goal) {
  const e = env(envName);
  const h = model(envName, variant).heatmap(e, goal);
  return {
    variant,
    width: h.width,
    height: h.height,
    latent: Float32Array.from(h.latent),
    geodesic: Float32Array.from(h.geodesic),
    spearman: h.spearman,
    pearson: h.pearson,
    positionSpearman: h.positionSpearman,
    ms: h.ms,
  };
}

// ── Arguments: each command lists its own, checked in order before it runs ──

/** A value as it appears in an error message (short, never throwing). */
function show(v) {
  if (typeof v === "string") return JSON.stringify(v.length > 40 ? `${v.slice(0, 40)}…` : v);
  if (ArrayBuffer.isView(v)) return `${v.constructor.name}(${/** @type {any} */ (v).length})`;
  if (Array.isArray(v)) return `an array of ${v.length}`;
  if (v === null || typeof v !== "object") return String(v);
  return "an object";
}
const quoted = (xs) => xs.map((x) => `"${x}"`).join(", ");
const isNumbers = (v) => Array.isArray(v) || (ArrayBuffer.isView(v) && !(v instanceof DataView));

/**
 * Argument checkers: `(value, name, args)` → the value to use, or a bad-argument error naming
 * `name`. `args` holds the arguments checked so far (a state's length depends on `env`).
 */
const arg = {
  env(v, name) {
    const names = se.envNames();
    if (!names.includes(v)) throw badArgument(`${name} must be one of ${quoted(names)}, got ${show(v)}`);
    return v;
  },
  oneOf: (allowed, fallback) => (v, name) => {
    if (v === undefined && fallback !== undefined) return fallback;
    if (!allowed.includes(v)) throw badArgument(`${name} must be one of ${quoted(allowed)}, got ${show(v)}`);
    return v;
  },
  variants(v, name) {
    const what = `${name} must be a non-empty array of distinct ${quoted(VARIANTS)}`;
    if (!Array.isArray(v) || !v.length) throw badArgument(`${what}, got ${show(v)}`);
    const bad = v.findIndex((x, i) => !VARIANTS.includes(x) || v.indexOf(x) !== i);
    if (bad >= 0) throw badArgument(`${what}, got ${show(v[bad])} at ${name}[${bad}]`);
    return v;
  },
  /** A full state of the request's env: its length, every entry a finite number. */
  state(v, name, { env: envName }) {
    const names = env(envName).stateNames();
    const what = `${name} must be ${names.length} finite numbers (${names.join(", ")})`;
    if (!isNumbers(v) || v.length !== names.length) throw badArgument(`${what}, got ${show(v)}`);
    const bad = Array.prototype.findIndex.call(v, (x) => typeof x !== "number" || !Number.isFinite(x));
    if (bad >= 0) throw badArgument(`${what}, got ${show(v[bad])} at ${name}[${bad}]`);
    return Float32Array.from(v);
  },
  /** A finite number; its range, where it has one, is the wasm package's to check. */
  number: (fallback) => (v, name) => {
    if (v === undefined && fallback !== undefined) return fallback;
    if (typeof v !== "number" || !Number.isFinite(v)) throw badArgument(`${name} must be a finite number, got ${show(v)}`);
    return v;
  },
  /** Booleans, one per episode (their count is the wasm package's to check). */
  flags(v, name) {
    if (!Array.isArray(v) || v.some((x) => typeof x !== "boolean")) throw badArgument(`${name} must be an array of booleans, got ${show(v)}`);
    return v;
  },
  url(v, name) {
    if (typeof v !== "string" || !URL.canParse(v)) throw badArgument(`${name} must be an absolute URL, got ${show(v)}`);
    return v;
  },
  /** Planner options: an object whose fields the wasm package checks (unknown ones refused). */
  options(v, name) {
    if (v === undefined) return {};
    if (v === null || typeof v !== "object" || Array.isArray(v) || ArrayBuffer.isView(v)) {
      throw badArgument(`${name} must be an object of planner options, got ${show(v)}`);
    }
    const opts = { ...v };
    if (opts.planner !== undefined && !PLANNERS.includes(opts.planner)) {
      throw badArgument(`${name}.planner must be one of ${quoted(PLANNERS)}, got ${show(opts.planner)}`);
    }
    if (!opts.cost) delete opts.cost; // "" from the page: each planner / mode has its own default
    return opts;
  },
};

/** Checks `given` against a command's argument list; returns the checked arguments. */
function checkArgs(command, spec, given) {
  for (const name of Object.keys(given)) {
    if (!Object.hasOwn(spec, name)) {
      const known = Object.keys(spec);
      throw badArgument(`${command} takes no argument "${name}" (${known.length ? `its arguments: ${known.join(", ")}` : "it takes none"})`);
    }
  }
  const out = {};
  // A missing argument reaches its checker as undefined: refused, or replaced by its default.
  for (const [name, check] of Object.entries(spec)) out[name] = check(given[name], name, out);
  return out;
}

/** Runs `fn` with `e` in `state`, then puts `e` back as it was. */
function inState(e, state, fn) {
  const before = e.state();
  try {
    e.setState(state);
    return fn();
  } finally {
    e.setState(before);
  }
}

// ── Commands (COMMANDS in worker-protocol.js): a table without a prototype ──

const commands = Object.assign(Object.create(null), {
  init: {
    args: {},
    async run() {
      await ready;
      const envNames = se.envNames();
      return { envNames, planDefaults: se.planDefaults(), paperRows: Object.fromEntries(envNames.map((e) => [e, se.paperRow(e)])) };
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
   * A benchmark's pairs: `straightedge eval --env ENV --seeds SEED --episodes N`'s (`evalPairs`),
   * once the mode and the planner are checked too, so a bad benchmark is refused before it runs.
   */
  benchmarkPairs: {
    args: { env: arg.env, seed: arg.number(), pairs: arg.number(), mode: arg.oneOf(MODES), planner: arg.oneOf(PLANNERS) },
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
    args: { first: arg.flags, second: arg.flags },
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
