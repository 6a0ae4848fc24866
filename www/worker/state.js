// The worker's state: the wasm package (usable once `ready` resolves), the environments, the
// loaded models and each model's last plan, and where a request's time went (`Spans`).
import init, * as se from "../pkg/straightedge.js";
import { CODE, WorkerError } from "../worker-protocol.js";

export { se };
export const ready = init({ module_or_path: new URL("../pkg/straightedge_bg.wasm", import.meta.url) });
export const envs = new Map(); // name → Env
export const models = new Map(); // `${env}/${variant}` → { model, entry, cached }
/** What the media and details passes need from each variant's last plan. */
export const lastPlans = new Map();

/** The phases of one request, timed on the worker's clock (sent back as the reply's `timing`). */
export class Spans {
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

export function env(name) {
  if (!envs.has(name)) envs.set(name, new se.Env(name));
  return envs.get(name);
}

export function model(envName, variant) {
  const m = models.get(`${envName}/${variant}`);
  if (!m) throw new WorkerError(CODE.notLoaded, `the ${variant} ${envName} model is not loaded`);
  return m.model;
}

/** Throws unless every listed model of `envName` is loaded: checked before a request changes anything. */
export function requireModels(envName, variants) {
  for (const v of variants) model(envName, v);
}

/** The last plans of `variants`, or a no-plan error naming the first without one. */
export function lastOf(envName, variants, what) {
  return variants.map((v) => {
    const last = lastPlans.get(`${envName}/${v}`);
    if (!last) throw new WorkerError(CODE.noPlan, `no ${v} ${envName} plan to ${what}: plan first`);
    return { variant: v, ...last };
  });
}

/** Runs `fn` with `e` in `state`, then puts `e` back as it was. */
export function inState(e, state, fn) {
  const before = e.state();
  try {
    e.setState(state);
    return fn();
  } finally {
    e.setState(before);
  }
}
