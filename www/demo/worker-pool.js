// Helper workers for the background work that must not hold up a plan: the heatmaps (a scene's
// first map encodes every free cell) and the action-space landscape (225 batched plans per
// model, split between the helpers). Each helper is a worker.js of its own, holding the current
// env's models, loaded from the Cache API where the main worker put them. The browser compiles
// the wasm module once for all of them, and a helper's first plan runs at the speed the main
// worker's warm-up reached, not a fresh module's (docs/performance.md has the figures).
import { WorkerClient } from "./worker-client.js";

/** How many helpers: one per core, two at least (the landscape is split in two), three at most. */
/** Whether the machine says it has one core (then the benchmark's twins share one worker). */
export const SINGLE_CORE = (globalThis.navigator?.hardwareConcurrency || 2) <= 1;
export const HELPERS = Math.min(3, Math.max(2, globalThis.navigator?.hardwareConcurrency || 2));

export class HelperPool {
  /** `weights` is the base URL the models load from. */
  constructor(weights, size = HELPERS) {
    this.weights = weights;
    this.size = size;
    this.helpers = [];
  }

  /** Helper `i`, started on first use, with `variants` of `env` loaded (a promise of its WorkerClient). */
  async ready(i, env, variants) {
    const h = (this.helpers[i] ??= this.start());
    if (h.env !== env) {
      h.env = env;
      h.have = new Map(); // variant → the promise of its load
    }
    if (!h.init) h.init = h.client.call("init");
    await h.init;
    for (const v of variants) {
      if (!h.have.has(v)) {
        const load = h.client.call("load", { env, variants: [v], weights: this.weights });
        h.have.set(v, load);
        load.catch(() => h.have.get(v) === load && h.have.delete(v)); // tried again next time
      }
    }
    await Promise.all(variants.map((v) => h.have.get(v)));
    return h.client;
  }

  /** Sends `command` to helper `i` once it holds `variants` of `env`; resolves with the output. */
  async call(i, env, variants, command, args) {
    const client = await this.ready(i, env, variants);
    return client.call(command, args);
  }

  /** Starts every helper and loads `variants` of `env` in each, one helper after the other (for when the page is idle). */
  async prepare(env, variants) {
    for (let i = 0; i < this.size; i++) await this.ready(i, env, variants).catch(() => {});
  }

  /** Stops every helper (their requests in flight are dropped). */
  close() {
    for (const h of this.helpers) h?.client.close();
    this.helpers = [];
  }

  start() {
    // A helper that dies is replaced by its WorkerClient; the fresh one loads everything again.
    const h = { env: null, have: new Map(), init: null };
    h.client = new WorkerClient(() => Object.assign(h, { env: null, have: new Map(), init: null }));
    return h;
  }
}
