// Plans and their pictures: one episode per model (`planOne`), the warm-up before the page says
// it is ready, the media (imagined rollout, playback frames) and details (iterates executed,
// latent PCA, conditioning) passes that follow a plan in pieces, and the heatmaps.
import { env, lastPlans, model, se, Spans } from "./state.js";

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
/** Numbers the plans, so the page can tell which plan media and details belong to. */
let planCount = 0;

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

/**
 * Phase 1 of a plan, all the page needs to draw the result: one episode run to its end in Rust
 * (`Model.episode`, the code `straightedge eval` runs: the plan, the simulator executing it,
 * open loop or MPC, and success as the simulator judges it). The loss curve, the iterates and
 * the imagined rollout are those of the episode's first plan, the one that ran from the start.
 * The imagined rollout's frames and the playback frames come from `media` afterwards, the
 * heavier extras from `details`. `keep: false` (the warm-up) leaves the last plan as it was.
 */
export function planOne(envName, variant, s0, g0, opts, mode, spans, keep = true) {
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
    imageSize: m.decodedSize,
    frameskip: run.frameskip,
    frameIndex: Int32Array.from(frameSteps(n)),
    frameSize: FRAME,
  };
}


/**
 * After phase 1: the imagined rollout decoded to frames and the simulator's playback frames
 * (`frameIndex`'s steps), one piece at a time so that a plan asked for meanwhile goes first
 * (`priority`: the pieces', as `pause` takes it).
 */
export async function mediaOne(envName, last, spans, priority = "user-visible") {
  const { variant, planId, states, n, stride, predicted } = last;
  const e = env(envName);
  const m = model(envName, variant);
  const d = m.latentDim;
  const imaginedCount = predicted.length / d;
  const imageBytes = m.decodedSize * m.decodedSize * 4;
  const imagined = new Uint8Array(imaginedCount * imageBytes);
  for (let k = 0; k < imaginedCount; k++) {
    await pause(priority);
    spans.time("decode", () => imagined.set(m.decodeRgba(predicted.subarray(k * d, (k + 1) * d), 1), k * imageBytes), variant);
  }
  const keep = frameSteps(n);
  // The playback frames as the canvases take them: ImageData, made in Rust (web-sys), their
  // buffers transferred to the page.
  const frames = [];
  for (let k0 = 0; k0 < keep.length; k0 += FRAMES_PER_PIECE) {
    await pause(priority);
    spans.time("frames", () => {
      for (let k = k0; k < Math.min(keep.length, k0 + FRAMES_PER_PIECE); k++) {
        frames.push(e.renderStateImageData(states.subarray(keep[k] * stride, (keep[k] + 1) * stride), FRAME));
      }
    }, variant);
  }
  return { variant, planId, imagined, imaginedCount, imageSize: m.decodedSize, frames, frameIndex: Int32Array.from(keep), frameSize: FRAME };
}

/**
 * Phase 2: each recorded iterate executed in the simulator (for the iteration slider), the PCA
 * of the executed trajectory's latents, and the planning problem's conditioning; in pieces, as
 * `mediaOne`.
 */
export async function detailsOne(envName, last, spans) {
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
 * (a first plan takes several times as long as later ones: docs/performance.md), so the page runs this before it says it is
 * ready. The models take turns (they share the code), with a pause as long as each plan between
 * them (for the compiler's thread, which on a busy machine needs the core this one would take).
 * The plans stop once the speed has settled: three in a row within 25 % of each other and at
 * most a third of the first (the optimised code came: half-optimised, plans settled for a while
 * at a half), or four in a row within 25 % (it was there
 * already: another worker of the page warmed it up); or after WARM_ROUNDS, or once WARM_MS have
 * passed. Returns each plan's ms and the last plan's result (for the page to warm up its drawing
 * with; planId 0). The pictures' and the details' code runs later (`warmExtras`).
 */
export async function warmUp(envName, variants, s0, g0, opts, mode, spans) {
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

export function heatmapOne(envName, variant, goal) {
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
