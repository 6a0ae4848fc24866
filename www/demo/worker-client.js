// The page's side of worker.js: each request a Promise, progress to a callback, and a fresh
// worker when the old one dies or its wasm traps (worker-protocol.js has the messages).
import { CODE, WorkerError, errorKind, isComplete, isError, onPageClock, request } from "../worker-protocol.js";

/** @typedef {import("../worker-protocol.js").Commands} Commands */

export class WorkerClient {
  /** `onDeath(err)` runs after a dead worker has been replaced (its requests failed with `err`). */
  constructor(onDeath) {
    this.onDeath = onDeath;
    this.pending = new Map();
    this.nextId = 1;
    this.start();
  }

  start() {
    this.worker = new Worker(new URL("../worker.js", import.meta.url), { type: "module" });
    this.worker.onmessage = ({ data }) => {
      const p = this.pending.get(data.id);
      if (!p) return;
      if (isError(data)) {
        this.pending.delete(data.id);
        p.reject(WorkerError.of(data));
      } else if (isComplete(data)) {
        this.pending.delete(data.id);
        p.resolve({ output: data.output, timing: timed(data.timing, p.sent) });
      } else p.progress?.(data, timed(data.timing, p.sent));
    };
    this.worker.onerror = (ev) => {
      ev.preventDefault();
      this.die(ev.message || "the worker stopped");
    };
  }

  /** Stops the worker for good: its requests in flight fail with `worker-stopped`. */
  close() {
    this.worker.terminate();
    const err = new WorkerError(CODE.workerStopped, "The worker was closed.");
    for (const p of this.pending.values()) p.reject(err);
    this.pending.clear();
  }

  die(reason) {
    this.worker.terminate();
    const err = new WorkerError(CODE.workerStopped, `The planning worker stopped (${reason}); it has been restarted.`);
    for (const p of this.pending.values()) p.reject(err);
    this.pending.clear();
    this.start();
    this.onDeath(err);
  }

  /**
   * Sends a request; resolves with its output, rejects with a WorkerError.
   * @template {keyof Commands} C
   * @param {C} command
   * @param {Commands[C]["args"]} [args]
   * @param {((status: object) => void) | null} [progress]  called with each progress reply
   * @returns {Promise<Commands[C]["output"]>}
   */
  call(command, args = {}, progress = null) {
    return this.timed(command, args, progress).then((r) => r.output);
  }

  /**
   * As `call`, resolving with `{ output, timing }`: where the request's time went (PageTiming).
   * `progress(status, timing)` gets the timing of each progress reply that carries one.
   * @template {keyof Commands} C
   * @param {C} command
   * @param {Commands[C]["args"]} [args]
   * @param {((status: object, timing: PageTiming | null) => void) | null} [progress]
   * @returns {Promise<{ output: Commands[C]["output"], timing: PageTiming | null }>}
   */
  timed(command, args = {}, progress = null) {
    const id = this.nextId++;
    return new Promise((resolve, reject) => {
      const sent = performance.now();
      this.pending.set(id, { resolve, reject, progress, sent });
      this.worker.postMessage(request(id, command, args));
    }).catch((err) => {
      // A wasm trap leaves the module in an unknown state: start afresh.
      if (errorKind(err) === CODE.trap) queueMicrotask(() => this.die(err.message));
      throw err;
    });
  }
}

/**
 * A reply's Timing on the page's clock, with when the request was posted (`sent`) and when the
 * reply arrived (`arrived`), or null for a reply without one.
 * @typedef {{ sent: number, arrived: number, received: number, started: number, replied: number, spans: import("../worker-protocol.js").Span[] }} PageTiming
 */
function timed(timing, sent) {
  const arrived = performance.now();
  return timing ? { sent, arrived, ...onPageClock(timing) } : null;
}
