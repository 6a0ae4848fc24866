// Planning: the planner settings' inputs, and a plan's round trip, from the click to the
// `planned` event: one `plan` request for every model shown, each result drawn as it comes, then
// its pictures (`media`) and the plots' extras (`details`), every phase timed (demo/timing.js).
// Also the warm-up: throwaway plans before the page says it is ready, so that the first plan a
// visitor asks for runs as fast as the next ones.
import { fmt } from "../plots.js";
import { LABELS } from "./labels.js";
import { SETTINGS } from "./case.js";
import { ENV_LABEL } from "./envs.js";
import { Playback } from "./playback.js";
import { PlanTrace, keep } from "./timing.js";

const MODE_TEXT = { open: "open loop", mpc: "MPC", "mpc-cold": "MPC, cold starts" };

export class Planning {
  /** `demo` is the element: its state `s`, `$`, `client`, messages, `variants()` and the other parts. */
  constructor(demo) {
    this.demo = demo;
    this.s = demo.s;
    /** The planner settings' defaults, the wasm package's (set by `showDefaults`). */
    this.defaults = null;
    this.seq = 0;
    /** Summaries of the last plans (demo/timing.js), for perfSummary(). */
    this.timings = [];
    /** The warm-up's plans ({ rounds, ms }) or its error ({ error }), for perfSummary(). */
    this.warm = null;
  }

  bind() {
    this.demo.$("[name=plan]").addEventListener("click", (e) => this.plan(e.timeStamp));
  }

  // ── The planner settings ──

  /** The planner inputs start at the wasm package's defaults (the paper's settings). */
  showDefaults(defaults) {
    this.defaults = defaults;
    for (const k of SETTINGS) if (k !== "cost") this.demo.$(`[name=${k}]`).value = defaults[k];
  }

  /** The planner settings' inputs, in SETTINGS order: numbers, and `cost` as its option's text. */
  settings() {
    const $ = this.demo.$;
    return Object.fromEntries(SETTINGS.map((k) => [k, k === "cost" ? $("[name=cost]").value : Number($(`[name=${k}]`).value)]));
  }

  /**
   * The planner and its settings as the worker's `options`.
   * @returns {import("../worker-protocol.js").PlanOptions}
   */
  options() {
    return { planner: this.demo.$("[name=planner]").value, ...this.settings(), seed: 0 };
  }

  // ── A plan: the plan and playback first, then the pictures and the details ──

  /** Plans the current case; `at` is when it was asked for (the click's time, page clock). */
  async plan(at = performance.now()) {
    const { demo, s } = this;
    if (s.busy) return;
    const trace = new PlanTrace(++this.seq, at);
    const edit = demo.editor.pendingEdit;
    if (edit) {
      await edit;
      trace.add("edit", at, performance.now());
    }
    if (s.busy) return;
    const variants = demo.variants();
    const missing = variants.filter((v) => !s.loaded[v]);
    if (missing.length) {
      demo.dataset.state = "error";
      demo.error(new Error(`Cannot plan: the ${missing.map((v) => LABELS[v]).join(" and ")} ${ENV_LABEL[s.env]} ${missing.length > 1 ? "models are" : "model is"} not available${s.missing.length ? ` (${s.missing.join(", ")} missing from the manifest)` : " yet"}.`));
      return;
    }
    demo.clearError();
    demo.playback.stop();
    const mode = demo.$("[name=loop]").value;
    const opts = this.options();
    demo.setBusy(true, "Planning…");
    demo.dataset.state = "planning";
    demo.message(`Planning with ${variants.map((v) => LABELS[v]).join(" and ")} (${opts.planner.toUpperCase()}, ${MODE_TEXT[mode] ?? MODE_TEXT.open})…`);
    let results, timing;
    try {
      // Both models in one request; the first result comes as progress and is drawn while the
      // worker plans the second (side by side, the second joins).
      results = [];
      s.results = results;
      s.iter = null;
      const startImage = demo.editor.imageOf(s.start);
      let firstAt = null;
      // A result as it comes: its card and its path; the plots once every model is in.
      const show = (r, last) => {
        const t = performance.now();
        results.push(Playback.prepare(r, startImage));
        demo.playback.t = 0;
        demo.playback.render();
        if (last) demo.drawPlots();
        demo.editor.draw();
        trace.add("draw", t, performance.now(), r.variant);
        firstAt ??= performance.now();
      };
      let streamed = null; // the timing of the result that came as progress
      const { output, timing: done } = await demo.client.timed("plan", { env: s.env, variants, start: s.start, goal: s.goal, options: opts, mode }, (status, t) => {
        if (status.phase !== "result" || s.results !== results) return;
        trace.worker(t);
        streamed = t;
        show(status.result, false);
      });
      if (s.results !== results) return; // the env changed meanwhile
      trace.worker(done, null, streamed);
      const rest = output.results.slice(results.length);
      rest.forEach((r, i) => show(r, i === rest.length - 1));
      // Playback starts once every model is in: its animation would compete for the cores
      // with the worker planning the second model.
      demo.playback.replay();
      timing = trace.finish(firstAt);
      keep(this.timings, timing);
      const { ms, firstMs } = timing;
      demo.message(
        results.map((r) => `${LABELS[r.variant]}: ${r.success ? "reached the goal" : "missed the goal"} (${fmt(r.planMs)} ms)`).join(" · ") +
          ` — round trip ${fmt(ms)} ms.`,
      );
      demo.dataset.state = "done";
      const summary = (r) => ({
        variant: r.variant,
        success: r.success,
        planMs: r.planMs,
        finalLoss: r.finalLoss,
        finalDistance: r.finalDistance,
        finalState: Array.from(r.finalState),
      });
      demo.dispatchEvent(new CustomEvent("planned", { detail: { ms, firstMs, phases: timing.phases, results: results.map(summary) } }));
    } catch (err) {
      demo.error(new Error(`Planning failed: ${err.message}`));
      demo.dataset.state = "error";
      return;
    } finally {
      demo.setBusy(false);
      demo.heatmaps.resume();
    }
    // The pictures first, then the plots' extras; a plan asked for meanwhile goes before both
    // (and takes their place: what comes for an older plan is dropped).
    try {
      await Promise.all([this.media(variants, timing), this.details(variants)]);
    } catch (err) {
      if (results === s.results) demo.error(new Error(`The plan's pictures or details failed: ${err.message}`));
    }
  }

  /**
   * After a plan is drawn: its imagined rollouts and playback frames; `timing` (the plan's
   * summary) gets `mediaMs`, click to pictures drawn (the `straightedge.media` measure).
   */
  async media(variants, timing) {
    const { demo, s } = this;
    const results = s.results;
    const { media } = await demo.client.call("media", { env: s.env, variants });
    if (results !== s.results) return; // a newer plan or an edit replaced them
    for (const m of media) {
      const r = results.find((x) => x.variant === m.variant && x.planId === m.planId);
      if (r) Playback.addMedia(r, m);
    }
    demo.playback.render();
    const end = performance.now();
    performance.measure("straightedge.media", { start: timing.at, end, detail: { plan: timing.plan } });
    timing.mediaMs = end - timing.at;
    demo.dataset.media = String(Number(demo.dataset.media || 0) + 1);
  }

  /** After a plan is drawn: iterate paths, latent PCA, conditioning (the plots). */
  async details(variants) {
    const { demo, s } = this;
    const results = s.results;
    const { details } = await demo.client.call("details", { env: s.env, variants });
    if (results !== s.results) return; // a newer plan or an edit replaced them
    for (const d of details) {
      const r = results.find((x) => x.variant === d.variant && x.planId === d.planId);
      if (r) Object.assign(r, d);
    }
    demo.drawPlots();
    demo.editor.draw();
    demo.dataset.details = String(Number(demo.dataset.details || 0) + 1);
  }

  // ── Warm-up ──

  /**
   * Throwaway plans in the worker before the page says it is ready, so that the first plan a
   * visitor asks for runs as fast as the rest (the browser optimises wasm code only once it has
   * run for a while). A failure here is not the visitor's problem: the page opens anyway.
   */
  async warmUp(name) {
    const { demo, s } = this;
    const variants = demo.loadedVariants();
    if (!variants.length) return;
    const t0 = performance.now();
    demo.message(`${demo.$(".msg").textContent} Warming up the planner…`);
    try {
      const { cost, ...options } = this.options(); // open-loop plans at the planner's default cost
      const { rounds, ms, sample } = await demo.client.call("warmup", { env: name, variants, start: s.start, goal: s.goal, options });
      if (s.env !== name) return;
      this.warm = { rounds, ms };
      // The page's drawing too: the first result drawn is slower than the next ones (fonts,
      // canvases, layout; docs/performance.md). Drawn and taken away in one task, so nothing shows.
      const startImage = demo.editor.imageOf(s.start);
      s.results = variants.map((variant) => Playback.prepare({ ...sample, variant }, startImage));
      demo.showResults();
      demo.editor.draw();
      s.results = [];
      demo.showResults();
      demo.editor.draw();
      performance.measure("straightedge.warmup", { start: t0, end: performance.now(), detail: { env: name, rounds } });
    } catch (err) {
      this.warm = { error: err.message };
    }
    demo.message(demo.models.readyText);
  }
}
