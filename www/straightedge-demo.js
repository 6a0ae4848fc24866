// <straightedge-demo>: the whole interactive demo as one custom element. Embed it with
//
//   <script type="module" src="path/to/straightedge-demo.js"></script>
//   <straightedge-demo env="umaze" compare weights="path/to/weights/"></straightedge-demo>
//
// Attributes: `env` (wall | umaze | medium | teleport | pusht, default umaze), `compare` (start
// with both models side by side), `weights` (base URL of manifest.json and the weights files,
// resolved against the page; default: weights/ next to this script), `panels` (comma list of
// plan, heatmaps, plots; default all), `case` (a case to open and plan: demo/case.js, as "Copy
// link" writes it). Every URL is relative, so it works from any sub-path. All wasm work happens
// in module Workers (worker.js: one for plans and edits, helpers for the heatmaps and the
// landscape); the element only draws and listens.
//
// This file wires the parts in demo/ together: the element's attributes, events and public API,
// and switching env; the parts do the rest (planning.js plans, models.js loads the models,
// sharing.js reads and opens cases). The parts share the element's state `s`.
import { runBenchmark } from "./benchmark.js";
import { CODE, VARIANTS, WorkerError, resourceTimings } from "./worker-protocol.js";
import { BenchmarkPanel } from "./demo/benchmark-panel.js";
import { Editor, ROTATE_STEP } from "./demo/editor.js";
import { ENV_LABEL, setGeometry } from "./demo/envs.js";
import { Heatmaps } from "./demo/heatmaps.js";
import { Landscape } from "./demo/landscape.js";
import { Models } from "./demo/models.js";
import { Planning } from "./demo/planning.js";
import { Playback } from "./demo/playback.js";
import { PlotsPanel } from "./demo/plots-panel.js";
import { Sharing } from "./demo/sharing.js";
import { Store } from "./demo/store.js";
import { TEMPLATE } from "./demo/template.js";
import { WorkerClient } from "./demo/worker-client.js";
import { HelperPool, SINGLE_CORE } from "./demo/worker-pool.js";

class StraightedgeDemo extends HTMLElement {
  static observedAttributes = ["env", "case"];

  constructor() {
    super();
    this.root = this.attachShadow({ mode: "open" });
    this.root.innerHTML = TEMPLATE;
    this.$ = (sel) => this.root.querySelector(sel);
    /** The demo's state (demo/store.js); `s` is its state, which the controlling parts share. */
    this.store = new Store();
    this.s = this.store.state;
    this.editor = new Editor(this);
    this.playback = new Playback({ runs: this.$(".runs"), legend: this.$(".legend"), controls: this.$(".playback") }, this.store);
    this.heatmaps = new Heatmaps(this.$(".heat"), this.store, {
      helpers: () => this.helpers,
      heldOutRho: (env) => this.heldOutRho(env),
      mark: (key, value) => (this.dataset[key] = value),
      count: (key) => (this.dataset[key] = String(Number(this.dataset[key] || 0) + 1)),
    });
    this.plots = new PlotsPanel(this.$(".plots"), this.store);
    this.landscape = new Landscape(this.$(".land"), this.store, {
      helpers: () => this.helpers,
      variants: () => this.variants(),
      loadedVariants: () => this.loadedVariants(),
      plannerOptions: () => this.plannerOptions(),
      error: (err) => this.error(err),
      clearError: () => this.clearError(),
      mark: (key, value) => (this.dataset[key] = value),
    });
    this.models = new Models(this);
    this.planning = new Planning(this);
    this.sharing = new Sharing(this);
    this.bench = new BenchmarkPanel(this.$(".bench"), this.benchHost());
    this.ready = new Promise((r) => (this._resolveReady = r));
    /** The benchmark's workers (one per twin), started by the first benchmark. */
    this.benchPool = null;
    /** Stops the benchmark running (null when none is). */
    this.benchStop = null;
    /** RESULTS.json's rows, fetched by the first benchmark that shows them. */
    this.resultsFile = null;
    /** The paper's Table 1 rows by env (the worker's `init`). */
    this.paperRows = null;
  }

  connectedCallback() {
    if (this.client) return;
    const panels = (this.getAttribute("panels") || "plan,heatmaps,plots,benchmark").split(",").map((p) => p.trim());
    for (const el of /** @type {NodeListOf<HTMLElement>} */ (this.root.querySelectorAll("[data-panel]"))) el.hidden = !panels.includes(el.dataset.panel);
    if (this.hasAttribute("compare")) this.$("[name=models]").value = "both";
    const base = this.getAttribute("weights");
    this.weights = base ? new URL(base, document.baseURI).href : new URL("./weights/", import.meta.url).href;
    this.client = new WorkerClient((err) => this.models.recover(err));
    this.helpers = new HelperPool(this.weights); // heatmaps and the landscape
    this.bind();
    this.boot();
  }

  attributeChangedCallback(name, old, value) {
    if (!this.booted) return; // boot reads the attributes
    if (name === "env" && value && value !== this.s.env) this.setEnv(value);
    if (name === "case" && value && value !== old) this.sharing.open(value);
  }

  async boot() {
    try {
      const { planDefaults, paperRows } = await this.client.call("init");
      this.planning.showDefaults(planDefaults);
      this.paperRows = paperRows;
      this.booted = true;
      const text = this.getAttribute("case");
      if (text) await this.sharing.open(text);
      else await this.setEnv(this.defaultEnv());
    } catch (err) {
      this.error(err);
    }
    this._resolveReady();
  }

  /** The env the `env` attribute asks for (UMaze if it names none). */
  defaultEnv() {
    const want = this.getAttribute("env") || "umaze";
    return ENV_LABEL[want] ? want : "umaze";
  }

  // ── Messages and shared controls ──

  message(text) {
    this.$(".msg").textContent = text;
  }
  error(err) {
    const box = this.$(".err");
    box.textContent = err?.message ?? String(err);
    box.hidden = false;
    this.dataset.error = box.textContent;
    this.dataset.errors = String(Number(this.dataset.errors || 0) + 1);
  }
  clearError() {
    this.$(".err").hidden = true;
    delete this.dataset.error;
  }
  setBusy(busy, label) {
    const button = this.$("[name=plan]");
    this.s.busy = busy;
    button.disabled = busy; // when a model is missing, Plan says so
    button.textContent = busy ? label || "Planning…" : "Plan";
    if (!busy) button.insertAdjacentHTML("beforeend", " <kbd>P</kbd>");
    this.dataset.busy = String(busy);
  }
  /** The variants whose models are loaded. */
  loadedVariants() {
    return VARIANTS.filter((v) => this.s.loaded[v]);
  }
  /** The variants the Model selector asks for. */
  variants() {
    const m = this.$("[name=models]").value;
    return m === "both" ? [...VARIANTS] : [m];
  }
  /** The planner settings as the worker's `options`. */
  plannerOptions() {
    return this.planning.options();
  }
  /** Draws the plots panel and the landscape, unless the panel is hidden. */
  drawPlots() {
    if (this.plots.hidden) return;
    this.plots.draw();
    this.landscape.draw();
  }
  /** Shows what `s.results` holds now: runs, plots and the paths on the editor. */
  showResults() {
    this.playback.render();
    this.drawPlots();
  }
  /** An edit made the plans on show stale: drops them. */
  invalidateResults() {
    if (this.s.results.length) {
      this.s.results = [];
      this.s.iter = null;
      this.playback.stop();
      this.showResults();
    }
  }

  // ── Environment ──

  /**
   * Switches to env `name` with its opening pair, or with the start, goal and controls of
   * `restore` (a case: its states are checked by the simulator first, a CaseError if refused).
   * `keepError` keeps an error on show (a refused case's).
   */
  async setEnv(name, { restore = null, keepError = false } = {}) {
    this.playback.stop();
    if (!keepError) this.clearError();
    this.$("[name=env]").value = name;
    if (!this.benchStop) this.bench.set({ env: name }); // the panel follows the env on show (a link's bench comes after)
    this.s.env = name;
    this.s.results = [];
    this.s.iter = null;
    this.heatmaps.reset(); // drops maps still on their way for the previous env
    this.landscape.reset(); // and stops a landscape in progress
    this.dataset.env = name;
    this.dataset.state = "loading";
    this.showResults();
    const info = await this.client.call("envInfo", { env: name });
    if (this.s.env !== name) return;
    setGeometry(name, info.geometry);
    this.s.info = info;
    if (restore) {
      if (!(await this.sharing.restore(name, restore))) return;
    } else {
      // The opening case, by a rule (OPENING_RULE), not by how it looks.
      const { pairs: [pair] } = await this.client.call("evalPairs", { env: name, seed: 0, pairs: 1 });
      this.s.start = Array.from(pair.start);
      this.s.goal = Array.from(pair.goal);
    }
    this.editor.showEnv(name);
    // The weights download while the worker renders the opening pair.
    const models = this.models.load(name);
    await this.editor.refresh();
    await models;
    if (this.s.env !== name) return;
    await this.planning.warmUp(name);
    if (this.s.env !== name) return;
    performance.mark("straightedge.ready", { detail: { env: name } });
    this.dataset.state = "ready";
    this.heatmaps.schedule(Object.keys(this.s.loaded).length > 0);
  }

  /** Plans the current case; `at` is when it was asked for (the click's time, page clock). */
  plan(at = performance.now()) {
    return this.planning.plan(at);
  }

  // ── Events and keyboard ──

  bind() {
    for (const part of [this.editor, this.playback, this.heatmaps, this.landscape, this.planning, this.sharing, this.bench]) part.bind();
    const on = (sel, ev, fn) => this.$(sel).addEventListener(ev, fn);
    on("[name=env]", "change", (e) => this.setEnv(e.target.value));
    on(".err", "click", () => this.clearError());
    on("[name=models]", "change", () => this.setBusy(this.s.busy));
    on("[name=iter]", "input", (e) => {
      this.s.iter = Number(e.target.value);
      this.drawPlots();
      this.editor.draw();
    });
    this.addEventListener("keydown", (e) => {
      const tag = /** @type {HTMLElement} */ (e.composedPath()[0])?.tagName;
      if (["INPUT", "SELECT", "TEXTAREA"].includes(tag) || e.ctrlKey || e.metaKey || e.altKey) return;
      const key = e.key.toLowerCase();
      const act = {
        s: () => this.editor.setMode("start"),
        g: () => this.editor.setMode("goal"),
        r: () => this.editor.randomPair(),
        p: () => this.plan(e.timeStamp),
        l: () => this.landscape.compute(),
        ",": () => this.playback.stepBy(-1),
        ".": () => this.playback.stepBy(1),
        home: () => this.playback.replay(),
        "[": () => this.s.env === "pusht" && this.editor.rotate(-ROTATE_STEP),
        "]": () => this.s.env === "pusht" && this.editor.rotate(ROTATE_STEP),
      }[key];
      if (key === " " && tag !== "BUTTON" && tag !== "CANVAS") {
        e.preventDefault();
        this.playback.toggle();
      } else if (act) {
        e.preventDefault();
        act();
      }
    });
    new ResizeObserver(() => this.drawPlots()).observe(this.$(".plots"));
  }

  // ── The benchmark ──

  /**
   * Plans the evaluation pairs `straightedge eval --env ENV --seeds SEED --episodes PAIRS`
   * plans (the same sampler, in Rust) with both twins, one worker each (one for both where the
   * machine has one core), each episode to its end as the CLI runs it. Resolves with `{ env,
   * seed, mode, planner, pairs, results: [{ variant, successes, planMs }], stopped }`, in the
   * pairs' order; emits `benchmark-progress` after each pair (BenchmarkProgress of benchmark.js).
   * `el.stopBenchmark()` or `signal` stops it: it resolves with the pairs both twins finished. A
   * new benchmark stops the one running. Bad arguments reject with the worker's codes
   * (`bad-argument`, `unknown-env` …) before anything runs; the case on show is not touched.
   * `workers` (1 or 2) overrides how many workers the twins share.
   * @param {{ env?: string, pairs?: number, seed?: number, mode?: import("./worker-protocol.js").Mode, planner?: import("./worker-protocol.js").Planner, signal?: AbortSignal, workers?: number }} [spec]
   */
  async benchmark({ env = this.s.env ?? "umaze", pairs = 50, seed = 0, mode = "open-loop", planner = "gd", signal, workers = SINGLE_CORE ? 1 : VARIANTS.length } = {}) {
    if (workers !== 1 && workers !== VARIANTS.length) throw new WorkerError(CODE.badArgument, `workers must be 1 or ${VARIANTS.length}, got ${workers}`);
    this.stopBenchmark();
    const stop = new AbortController();
    this.benchStop = stop;
    if (signal?.aborted) stop.abort();
    signal?.addEventListener("abort", () => stop.abort(), { once: true });
    // One worker per twin (two cores at least), or one for both.
    if (this.benchPool?.size !== workers) {
      this.benchPool?.close();
      this.benchPool = new HelperPool(this.weights, workers);
    }
    const pool = this.benchPool;
    const workerOf = (v) => (pool.size === 1 ? 0 : VARIANTS.indexOf(v));
    const holds = (i) => (pool.size === 1 ? [...VARIANTS] : [VARIANTS[i]]);
    try {
      const { pairs: list } = await pool.call(0, env, [], "evalPairs", { env, seed, pairs, mode, planner });
      // Both twins loaded before the first episode (a missing model fails here, naming it).
      await Promise.all(VARIANTS.map((v) => pool.ready(workerOf(v), env, holds(workerOf(v)))));
      return await runBenchmark({
        env,
        seed,
        mode,
        planner,
        pairs: list,
        variants: VARIANTS,
        signal: stop.signal,
        episode: (variant, p) => pool.call(workerOf(variant), env, holds(workerOf(variant)), "episode", { env, variant, start: p.start, goal: p.goal, options: { planner }, mode }),
        onProgress: (detail) => this.dispatchEvent(new CustomEvent("benchmark-progress", { detail })),
      });
    } finally {
      if (this.benchStop === stop) this.benchStop = null;
    }
  }

  /** Stops the benchmark running, if any: it resolves with the pairs both twins finished. */
  stopBenchmark() {
    this.benchStop?.abort();
  }

  /** What the benchmark panel asks of the element. */
  benchHost() {
    return {
      run: (settings, onProgress) => {
        const listen = (/** @type {CustomEvent} */ e) => onProgress(e.detail);
        this.addEventListener("benchmark-progress", listen);
        return this.benchmark(settings).finally(() => this.removeEventListener("benchmark-progress", listen));
      },
      stop: () => this.stopBenchmark(),
      paired: (env, first, second) => this.benchPool.call(0, env, [], "paired", { first, second }),
      paperRow: (env) => this.paperRows?.[env] ?? null,
      reference: (settings) => this.resultsReference(settings),
      open: (env, pair, settings) => this.openPair(env, pair, settings),
      error: (err) => this.error(err),
    };
  }

  /**
   * RESULTS.md's figures for a benchmark's env, mode and planner (RESULTS.json, next to this
   * script unless the `results` attribute says where; fetched once): per variant, the success
   * over its seeds, %, and the CLI's per-episode successes on the benchmark's seed, if it is one
   * of them. Null where the file or the row is missing.
   */
  async resultsReference({ env, seed, mode, planner }) {
    const rows = await this.resultsRows();
    const row = rows?.find?.((x) => x.env === env && x.mode === mode && x.planner === planner && x.pairs_protocol === "paper");
    if (!row) return null;
    const out = {};
    for (const r of row.results) {
      if (out[r.variant]) continue; // the global model comes first
      const per = r.per_seed.find((p) => p.seed === seed);
      out[r.variant] = { all: 100 * r.success_mean, seeds: `${row.episodes} × seeds ${row.seeds.join(", ")}`, perSeed: per ? per.success : null };
    }
    return out;
  }

  /**
   * RESULTS.json's rows (next to this script unless the `results` attribute says where),
   * fetched once; null if it cannot be read.
   */
  resultsRows() {
    const url = new URL(this.getAttribute("results") || new URL("./RESULTS.json", import.meta.url).href, document.baseURI);
    this.resultsFile ??= fetch(url).then((r) => (r.ok ? r.json() : null)).then((rows) => (Array.isArray(rows) ? rows : null), () => null);
    return this.resultsFile;
  }

  /**
   * The mean heatmap ρ of `env`'s shipped models over RESULTS.md's held-out goals (goal seeds
   * 1–8 of the evaluation set), per variant and for the straight-line reference (`position`),
   * with how many goals: `{ straight, plain, position, goals }`, or null without RESULTS.json.
   */
  async heldOutRho(env) {
    const rows = (await this.resultsRows())?.filter((x) => x.env === env && x.goal_seed !== undefined && x.goal_seed < 100);
    if (!rows?.length) return null;
    const mean = (xs) => {
      const ok = xs.filter(Number.isFinite);
      return ok.length ? ok.reduce((a, b) => a + b, 0) / ok.length : NaN;
    };
    const of = (variant) => mean(rows.map((r) => r.models.find((m) => m.variant === variant && !/-spatial-/.test(m.model))?.spearman));
    return { straight: of("straight"), plain: of("plain"), position: mean(rows.map((r) => r.position?.spearman)), goals: rows.length };
  }

  /** A benchmark pair opened as the case on show, planned with the benchmark's mode and planner. */
  async openPair(env, pair, { mode, planner }) {
    try {
      if (this.s.env !== env) await this.setEnv(env);
      this.$("[name=loop]").value = mode;
      this.$("[name=planner]").value = planner;
      if (await this.editor.commit({ start: [...pair.start], goal: [...pair.goal] })) {
        this.message(`Opened a benchmark pair of ${ENV_LABEL[env]}.`);
        await this.plan();
      }
    } catch (err) {
      this.error(err);
    }
  }

  // ── For tests and embedders ──

  /**
   * Resource timings of the page and the worker (bytes and durations), wasm memory, and where
   * the last plans' time went (`plans`: demo/timing.js's summaries, the latest last).
   */
  async perfSummary() {
    const page = resourceTimings();
    const nav = /** @type {PerformanceNavigationTiming | undefined} */ (performance.getEntriesByType("navigation")[0]);
    const w = await this.client.call("perf", { timeOrigin: performance.timeOrigin });
    const all = [...(nav ? [{ name: nav.name, transferSize: nav.transferSize, encodedBodySize: nav.encodedBodySize }] : []), ...page, ...w.resources];
    return {
      bytes: all.reduce((s, r) => s + (r.transferSize || 0), 0),
      bodyBytes: all.reduce((s, r) => s + (r.encodedBodySize || 0), 0),
      resources: all,
      wasmMemoryBytes: w.memoryBytes,
      warmup: this.planning.warm ? { ...this.planning.warm } : null,
      plans: this.planning.timings.map((p) => ({ ...p, phases: { ...p.phases }, spans: p.spans.map((x) => ({ ...x })) })),
    };
  }
  /** Kills the worker from inside (to exercise recovery). */
  crashWorker() {
    return this.client.call("crash");
  }
  /** The case on show as text (the `case` attribute's and a link's fragment's format; demo/sharing.js). */
  get caseText() {
    return this.sharing.text;
  }
  /** A link to this page that opens the case on show (the page passes its fragment to `case`, as index.html does). */
  caseLink() {
    return this.sharing.link();
  }
  get start() {
    return this.s.start;
  }
  get goal() {
    return this.s.goal;
  }
  /** The edit in flight, if any (a plan waits for it). */
  get pendingEdit() {
    return this.editor.pendingEdit;
  }
  /** While a PushT rotation waits for its check: the state before it (else null). */
  get rotBase() {
    return this.editor.rotBase;
  }
}

if (!customElements.get("straightedge-demo")) customElements.define("straightedge-demo", StraightedgeDemo);
