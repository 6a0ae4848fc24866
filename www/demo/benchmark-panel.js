// The benchmark panel: both twins planned on the evaluation pairs `straightedge eval` plans
// (the element's `benchmark`), a live bar per twin with its success rate and 95 % interval, the
// paired McNemar p, and beside them the paper's row and RESULTS.md's figure for the same env and
// mode; each pair in a list, which opens as the current case when clicked. The panel gets its
// own root element and the few things it asks of the demo (`host`), not the element itself.
import { COLORS, fmt } from "../plots.js";
import { VARIANTS } from "../worker-protocol.js";
import { LABELS } from "./labels.js";
import { BENCH_RULES, benchRangeError } from "./case.js";
import { ENVS, ENV_LABEL } from "./envs.js";

/** The panel's controls (a link's `bench` field holds them, in this order: case.js). */
export const BENCH_FIELDS = Object.freeze(Object.keys(BENCH_RULES));
export const BENCH_DEFAULTS = Object.freeze({ env: "umaze", pairs: 50, seed: 0, mode: "open-loop", planner: "gd" });
/** The panel's range of pairs (the element's `benchmark` takes up to the wasm sampler's 1000). */
const BENCH_PAIRS = BENCH_RULES.pairs;

export const BENCH_TEMPLATE = `
<section class="bench" data-panel="benchmark">
  <h2>Benchmark: both twins on the evaluation pairs</h2>
  <p class="bnote">The pairs <code>straightedge eval --env ENV --seeds SEED --episodes PAIRS</code> plans, each planned by
    both models in this page (one worker each) and judged by the simulator. One case proves nothing; this is the claim
    measured.</p>
  <div class="bar" role="group" aria-label="Benchmark settings">
    <label>Environment <select name="bench-env">${ENVS.map(([v, l]) => `<option value="${v}">${l}</option>`).join("")}</select></label>
    <label>Pairs <input name="bench-pairs" type="number" min="${BENCH_PAIRS.min}" max="${BENCH_PAIRS.max}" step="1"></label>
    <label>Seed <input name="bench-seed" type="number" min="${BENCH_RULES.seed.min}" max="${BENCH_RULES.seed.max}" step="1"></label>
    <label>Mode <select name="bench-mode"><option value="open-loop">Open loop</option><option value="mpc">MPC</option></select></label>
    <label>Planner <select name="bench-planner"><option value="gd">Gradient descent</option><option value="cem">CEM</option></select></label>
    <button type="button" name="bench-run" class="primary">Run</button>
  </div>
  <p class="bprog" hidden><progress max="1" value="0"></progress> <output class="bcount"></output></p>
  <div class="bbars" role="img" aria-label="Success rate of each model"></div>
  <p class="bstat" aria-live="polite"></p>
  <ol class="bpairs" aria-label="The pairs: click one to open it as the current case"></ol>
</section>`;

/**
 * @typedef {{ env: string, pairs: number, seed: number, mode: string, planner: string }} BenchSettings
 * @typedef {object} BenchHost  what the panel asks of the demo
 * @property {(settings: BenchSettings, onProgress: (p: import("../benchmark.js").BenchmarkProgress) => void) => Promise<import("../benchmark.js").BenchmarkResult>} run
 * @property {() => void} stop
 * @property {(env: string, first: boolean[], second: boolean[]) => Promise<import("../worker-protocol.js").PairedTest>} paired  (asked of the benchmark's workers, which hold `env`)
 * @property {(env: string) => ({ straight: { openLoop: number, mpc: number }, plain: { openLoop: number, mpc: number } } | null)} paperRow
 * @property {(settings: BenchSettings) => Promise<Record<string, { all: number, seeds: string, perSeed: boolean[] | null }> | null>} reference
 *   RESULTS.md's success for the env, mode and planner, per variant (`all`, %, over `seeds`), and
 *   the CLI's per-episode successes on this seed's pairs where RESULTS.json has them
 * @property {(env: string, pair: { start: number[], goal: number[] }, settings: BenchSettings) => void} open
 * @property {(err: unknown) => void} error
 */

export class BenchmarkPanel {
  /** `root` is the panel's section; `host` the demo's side (BenchHost). */
  constructor(root, host) {
    this.root = root;
    this.host = host;
    this.$ = (sel) => root.querySelector(sel);
    this.running = null;
    /** The last run's result (or the one in progress, as far as it got). */
    this.result = null;
    this.set(BENCH_DEFAULTS);
  }

  bind() {
    this.$("[name=bench-run]").addEventListener("click", () => (this.running ? this.host.stop() : this.run()));
    this.$(".bpairs").addEventListener("click", (e) => {
      const li = /** @type {HTMLElement | null} */ (/** @type {HTMLElement} */ (e.target).closest("li[data-pair]"));
      if (!li || !this.result) return;
      this.host.open(this.result.env, this.result.pairs[Number(li.dataset.pair)], this.resultSettings());
    });
    this.$(".bpairs").addEventListener("keydown", (e) => {
      if (e.key === "Enter" || e.key === " ") {
        e.preventDefault();
        /** @type {HTMLElement} */ (e.target).click();
      }
    });
  }

  /** The controls' values, checked against their inputs' ranges (a bad value is the element's to refuse). */
  settings() {
    const v = (name) => /** @type {HTMLInputElement} */ (this.$(`[name=bench-${name}]`)).value;
    return { env: v("env"), pairs: Number(v("pairs")), seed: Number(v("seed")), mode: v("mode"), planner: v("planner") };
  }

  /** Sets the controls (from a link or the env on show). */
  set(settings) {
    for (const k of BENCH_FIELDS) if (settings[k] !== undefined) /** @type {HTMLInputElement} */ (this.$(`[name=bench-${k}]`)).value = String(settings[k]);
  }

  resultSettings() {
    const r = this.result;
    return { env: r.env, pairs: r.pairs.length, seed: r.seed, mode: r.mode, planner: r.planner };
  }

  /** Why the controls' values cannot run (their ranges: BENCH_RULES), or null. */
  refusal(settings) {
    return benchRangeError("pairs", settings.pairs) ?? benchRangeError("seed", settings.seed);
  }

  async run() {
    const settings = this.settings();
    const refused = this.refusal(settings);
    if (refused) {
      this.root.dataset.state = "refused";
      this.$(".bprog").hidden = false;
      this.$(".bcount").textContent = `Not run: ${refused}.`;
      return;
    }
    const button = this.$("[name=bench-run]");
    const list = this.$(".bpairs");
    const bar = /** @type {HTMLProgressElement} */ (this.$(".bprog progress"));
    list.replaceChildren();
    this.$(".bprog").hidden = false;
    bar.value = 0;
    this.$(".bcount").textContent = "Preparing the pairs and both models…";
    button.textContent = "Stop";
    this.root.dataset.state = "running";
    const pending = { env: settings.env, seed: settings.seed, mode: settings.mode, planner: settings.planner, pairs: [], results: VARIANTS.map((v) => ({ variant: v, successes: [], planMs: [] })), stopped: false };
    this.result = pending;
    this.reference = this.host.reference(settings).catch(() => null);
    const started = performance.now();
    this.running = this.host.run(settings, (p) => {
      bar.value = p.done / p.total;
      this.$(".bcount").textContent = `${p.done} of ${p.total} pairs · ${((performance.now() - started) / 1000).toFixed(1)} s`;
      for (const r of pending.results) {
        r.successes.push(p.outcomes[r.variant].success);
        r.planMs.push(p.outcomes[r.variant].planMs);
      }
      pending.pairs.push({ start: p.start, goal: p.goal });
      list.insertAdjacentHTML("beforeend", this.pairItem(p.pair, pending));
      this.drawBars(pending);
    });
    try {
      const result = await this.running;
      this.result = result;
      this.$(".bcount").textContent = `${result.pairs.length} of ${settings.pairs} pairs${result.stopped ? " (stopped)" : ""} in ${((performance.now() - started) / 1000).toFixed(1)} s`;
      await this.drawBars(result, true);
      this.root.dataset.state = result.stopped ? "stopped" : "done";
    } catch (err) {
      this.root.dataset.state = "failed";
      this.$(".bcount").textContent = `Not run: ${err.message}`;
      this.host.error(err);
    } finally {
      this.running = null;
      button.textContent = "Run";
    }
  }

  /** One pair of the list: its index and each twin's outcome. */
  pairItem(i, r) {
    const marks = r.results.map((x) => `<span style="color:${COLORS[x.variant]}" title="${LABELS[x.variant]}">${x.successes[i] ? "✓" : "✗"}</span>`).join("");
    return `<li data-pair="${i}" tabindex="0" title="Open pair ${i} as the current case">${i}${marks}</li>`;
  }

  /** The bars, the test and (`final`) the references, for what `r` holds so far. */
  async drawBars(r, final = false) {
    const [a, b] = r.results;
    const n = a.successes.length;
    if (!n) return;
    const token = (this.drawToken = (this.drawToken ?? 0) + 1);
    let test;
    try {
      test = await this.host.paired(r.env, a.successes, b.successes);
    } catch {
      return; // the helper died meanwhile: the next pair draws again
    }
    const ref = final ? await this.reference : null;
    if (token !== this.drawToken) return; // a later pair drew meanwhile
    const paper = this.host.paperRow(r.env);
    const modeKey = r.mode === "open-loop" ? "openLoop" : "mpc";
    const pct = (x) => `${(100 * x).toFixed(1)} %`;
    this.$(".bbars").innerHTML = [[a, test.first], [b, test.second]]
      .map(([x, rate]) => {
        const [lo, hi] = rate.ci95;
        const refs = [
          paper && r.planner === "gd" ? `paper ${paper[x.variant][modeKey].toFixed(1)} %` : null,
          ref?.[x.variant] ? `RESULTS.md ${ref[x.variant].all.toFixed(1)} % (${ref[x.variant].seeds})` : null,
          ref?.[x.variant]?.perSeed && n <= ref[x.variant].perSeed.length
            ? `the CLI on these ${n} pairs: ${ref[x.variant].perSeed.slice(0, n).filter(Boolean).length} of ${n}`
            : null,
        ].filter(Boolean);
        return `<div class="brow" data-variant="${x.variant}"><b>${LABELS[x.variant]}</b>
          <span class="btrack"><span class="bfill" style="width:${100 * rate.rate}%;background:${COLORS[x.variant]}"></span><span class="bci" style="left:${100 * lo}%;width:${100 * (hi - lo)}%"></span></span>
          <span class="bval">${rate.successes} / ${n} = ${pct(rate.rate)} <small>(95 % ${pct(lo)}–${pct(hi)})</small></span>
          <small class="bref">${refs.join(" · ")}</small></div>`;
      })
      .join("");
    const better = test.pFirstBetter <= test.pSecondBetter ? [a, test.pFirstBetter, test.onlyFirst, test.onlySecond] : [b, test.pSecondBetter, test.onlySecond, test.onlyFirst];
    this.$(".bstat").textContent = `Paired over the same ${n} pairs: only ${LABELS[a.variant]} ${test.onlyFirst}, only ${LABELS[b.variant]} ${test.onlySecond}; one-sided exact McNemar p = ${fmt(better[1])} that the ${LABELS[better[0].variant]} model is the better${better[1] < 0.05 ? " (significant at 5 %)" : " (not significant at 5 %)"}. ${ENV_LABEL[r.env]}, ${r.mode}, ${r.planner.toUpperCase()}, seed ${r.seed}.`;
  }
}
