// Where a plan's time goes, from the click to the drawn result. Every phase is a User Timing
// measure on the page's timeline, named `straightedge.plan.<phase>` (the whole round trip is
// `straightedge.plan`), with `detail: { plan, variant }`; the worker's phases are timed in the
// worker and moved onto the page's clock (worker-protocol.js, `onPageClock`). The element keeps
// a summary of its last plans for `perfSummary()`.

/** The name of a plan's whole round trip, click to drawn; its phases are `${PLAN}.<phase>`. */
export const PLAN = "straightedge.plan";
/**
 * The phases, in the order a plan goes through them (docs/performance.md has their times):
 * - `edit`: waiting for an edit in flight (a click on the canvas just before Plan)
 * - `to-worker`: the request posted → the worker reads it (waiting for what the worker runs)
 * - `wait`: the worker has it → it starts (requests queued before it)
 * - `check`: the worker checks the arguments
 * - `episode`: one episode in Rust, per model (`Model.episode`: the planner, the simulator
 *   executing the plan, open loop or MPC, and success as the simulator judges it); `plan`: the
 *   plan shown when an MPC episode needed none (its start already at the goal)
 * - `to-page`: a reply posted → the page has it (the copy, and the page's own queue); once per
 *   model, as each result comes on its own
 * - `draw`: the page draws the result, per model
 * The imagined rollout (`decode`) and the playback frames (`frames`) come after the plan is
 * drawn, from the worker's `media` request: they are not part of a plan's round trip.
 */
export const PHASES = Object.freeze(["edit", "to-worker", "wait", "check", "episode", "plan", "to-page", "draw"]);
/** Plans whose summaries the element keeps (and whose measures stay on the timeline). */
const KEEP = 50;

/** The phases of one plan as they happen; `finish` makes its summary. */
export class PlanTrace {
  /** `seq` numbers the element's plans; `at` is the click's time (page clock). */
  constructor(seq, at) {
    this.seq = seq;
    this.at = at;
    this.spans = [];
  }

  /** Records `phase` from `start` to `end` (page clock), of `variant` where it is one model's. */
  add(phase, start, end, variant) {
    end = Math.max(start, end); // two clocks: a few µs of rounding must not reverse a span
    this.spans.push({ phase, ...(variant ? { variant } : {}), start, end });
    performance.measure(`${PLAN}.${phase}`, { start, end, detail: { plan: this.seq, variant: variant ?? null } });
  }

  /**
   * Records the phases of a worker reply (a WorkerClient PageTiming): the way there, the wait,
   * the worker's own spans, the way back. `variant` marks spans that carry none. `after` is the
   * timing of an earlier reply to the same request (a result sent as progress), whose phases
   * are recorded already: only what came since is added.
   */
  worker(t, variant = null, after = null) {
    if (!t) return;
    if (!after) {
      this.add("to-worker", t.sent, t.received, variant);
      this.add("wait", t.received, t.started, variant);
    }
    for (const s of t.spans.slice(after?.spans.length ?? 0)) this.add(s.phase, s.start, s.end, s.variant ?? variant);
    this.add("to-page", t.replied, t.arrived, variant);
  }

  /**
   * The whole round trip, ending now: its measure, and the summary `{ plan, at, ms, firstMs,
   * phases: { phase: ms summed over models }, spans }` (times in ms, page clock).
   */
  finish(firstAt) {
    const end = performance.now();
    performance.measure(PLAN, { start: this.at, end, detail: { plan: this.seq } });
    const phases = {};
    for (const s of this.spans) phases[s.phase] = (phases[s.phase] ?? 0) + (s.end - s.start);
    return { plan: this.seq, at: this.at, ms: end - this.at, firstMs: firstAt - this.at, phases, spans: this.spans };
  }
}

/**
 * Keeps `summary` in `list` (the last KEEP plans). The measures go by name, so they are cleared
 * all at once every KEEP plans: the timeline holds the measures of at most the last KEEP plans.
 */
export function keep(list, summary) {
  list.push(summary);
  if (list.length > KEEP) list.shift();
  if (summary.plan % KEEP === 0) for (const name of [PLAN, ...PHASES.map((p) => `${PLAN}.${p}`)]) performance.clearMeasures(name);
}
