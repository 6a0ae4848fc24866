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
// loading an env and its models, and planning. The parts share the element's state `s`.
import { fmt } from "./plots.js";
import { LABELS, MODES, PLANNERS, VARIANTS, resourceTimings } from "./worker-protocol.js";
import { Editor, ROTATE_STEP } from "./demo/editor.js";
import { ENVS, ENV_LABEL, setGeometry } from "./demo/envs.js";
import { Heatmaps } from "./demo/heatmaps.js";
import { Landscape } from "./demo/landscape.js";
import { Playback } from "./demo/playback.js";
import { PlotsPanel } from "./demo/plots-panel.js";
import { TEMPLATE } from "./demo/template.js";
import { WorkerClient } from "./demo/worker-client.js";
import { HelperPool } from "./demo/worker-pool.js";
import { PlanTrace, keep } from "./demo/timing.js";
import { CaseError, SETTINGS, formatCase, parseCase } from "./demo/case.js";

/**
 * The evaluation pair (sampleStartGoal seed) each env opens with: ones where open-loop GD with
 * the straightened model reaches the goal and its twin does not (UMaze: 1.2 units short;
 * Teleport: 0.55 short; the straightened plan takes the connecting arm, not the teleport), checked
 * through pkg-node with the shipped models. Chosen to show the effect; Random pair is unbiased.
 */
const OPENING_SEED = { umaze: 29, teleport: 4 };
const MODE_TEXT = { open: "open loop", mpc: "MPC", "mpc-cold": "MPC, cold starts" };

class StraightedgeDemo extends HTMLElement {
  static observedAttributes = ["env", "case"];

  constructor() {
    super();
    this.root = this.attachShadow({ mode: "open" });
    this.root.innerHTML = TEMPLATE;
    this.$ = (sel) => this.root.querySelector(sel);
    /** The state the parts share; each part keeps its own besides. */
    this.s = {
      env: null,
      info: null, // the worker's envInfo
      start: null,
      goal: null,
      mode: "goal", // what a click places
      loaded: {}, // variant → model info
      missing: [],
      results: [], // the plans on show, one per variant
      iter: null, // the iteration slider's position (null: the final plan)
      busy: false, // a plan is running
    };
    this.editor = new Editor(this);
    this.playback = new Playback(this);
    this.heatmaps = new Heatmaps(this);
    this.plots = new PlotsPanel(this);
    this.landscape = new Landscape(this);
    this.ready = new Promise((r) => (this._resolveReady = r));
    this.planSeq = 0;
    /** Summaries of the last plans (demo/timing.js), for perfSummary(). */
    this.planTimings = [];
  }

  connectedCallback() {
    if (this.client) return;
    const panels = (this.getAttribute("panels") || "plan,heatmaps,plots").split(",").map((p) => p.trim());
    for (const el of this.root.querySelectorAll("[data-panel]")) el.hidden = !panels.includes(el.dataset.panel);
    if (this.hasAttribute("compare")) this.$("[name=models]").value = "both";
    const base = this.getAttribute("weights");
    this.weights = base ? new URL(base, document.baseURI).href : new URL("./weights/", import.meta.url).href;
    this.client = new WorkerClient((err) => this.recover(err));
    this.helpers = new HelperPool(this.weights); // heatmaps and the landscape
    this.bind();
    this.boot();
  }

  attributeChangedCallback(name, old, value) {
    if (!this.booted) return; // boot reads the attributes
    if (name === "env" && value && value !== this.s.env) this.setEnv(value);
    if (name === "case" && value && value !== old) this.openCase(value);
  }

  async boot() {
    try {
      const { planDefaults } = await this.client.call("init");
      this.planDefaults = planDefaults;
      this.showPlanDefaults(planDefaults);
      this.booted = true;
      const text = this.getAttribute("case");
      if (text) await this.openCase(text);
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

  // ── Cases: what a link shares (demo/case.js) ──

  /** What a case may hold: the envs, models, planners, modes and the settings' inputs' ranges. */
  caseRules() {
    const settings = {};
    for (const k of SETTINGS) {
      const input = this.$(`[name=${k}]`);
      settings[k] = input.tagName === "SELECT" ? { values: [...input.options].map((o) => o.value) } : { min: Number(input.min), max: Number(input.max), step: Number(input.step) };
    }
    const d = this.planDefaults ?? {};
    return {
      envs: ENVS.map(([name]) => name),
      models: [...this.$("[name=models]").options].map((o) => o.value),
      planners: [...PLANNERS],
      modes: [...MODES],
      settings,
      defaults: {
        models: this.hasAttribute("compare") ? "both" : "straight",
        planner: "gd",
        mode: "open",
        settings: Object.fromEntries(SETTINGS.map((k) => [k, k === "cost" ? "" : d[k]])),
      },
    };
  }

  /** The case on show: env, start, goal, models, planner, mode and settings. */
  currentCase() {
    const s = this.s;
    return {
      env: s.env,
      start: s.start,
      goal: s.goal,
      models: this.$("[name=models]").value,
      planner: this.$("[name=planner]").value,
      mode: this.$("[name=loop]").value,
      settings: Object.fromEntries(SETTINGS.map((k) => [k, k === "cost" ? this.$("[name=cost]").value : Number(this.$(`[name=${k}]`).value)])),
    };
  }

  /** The case on show as text (the `case` attribute's and a link's fragment's format). */
  get caseText() {
    return this.s.start && this.s.goal ? formatCase(this.currentCase()) : null;
  }

  /** A link to this page that opens the case on show (the page passes its fragment to `case`, as index.html does). */
  caseLink() {
    const text = this.caseText;
    if (!text) return null;
    const url = new URL(document.URL);
    url.hash = text;
    return url.href;
  }

  /** The controls of a restored case: models, planner, mode and the planner settings. */
  applyControls(c) {
    this.$("[name=models]").value = c.models;
    this.$("[name=planner]").value = c.planner;
    this.$("[name=loop]").value = c.mode;
    for (const k of SETTINGS) this.$(`[name=${k}]`).value = String(c.settings[k]);
    this.setBusy(this.s.busy);
  }

  /**
   * Opens the case `text` (a link's fragment or the `case` attribute) and plans it once the page
   * is ready. A case that cannot be read, or whose start or goal the simulator refuses, is
   * refused with a visible message, and the page opens on its default instead.
   */
  async openCase(text) {
    let refusal = null;
    try {
      const c = parseCase(text, this.caseRules());
      await this.setEnv(c.env, { restore: c });
      if (this.s.env !== c.env) return; // switched away meanwhile
      this.dataset.case = "opened";
      this.message(`Opened a shared case. ${this.readyText}`);
      await this.plan();
      return;
    } catch (err) {
      if (!(err instanceof CaseError)) throw err;
      refusal = err;
    }
    this.dataset.case = "refused";
    this.error(new Error(`This link's case was not opened: ${refusal.message}. Showing the default instead.`));
    await this.setEnv(this.defaultEnv(), { keepError: true });
  }

  /** Copy link: the link in a field under the toolbar (selected), and on the clipboard where the browser allows. */
  async copyLink() {
    const link = this.caseLink();
    if (!link) return;
    const field = this.$("[name=link]");
    const note = this.$(".share-note");
    field.value = link;
    this.$(".share").hidden = false;
    this.dataset.link = link;
    field.focus();
    field.select();
    try {
      await navigator.clipboard.writeText(link);
      note.textContent = "Copied to the clipboard.";
    } catch {
      note.textContent = "Copy it from the field (the browser did not allow the clipboard).";
    }
  }

  /** After a worker death: reload the env and its models, keep the user's start and goal. */
  async recover(err) {
    this.error(err);
    this.setBusy(false);
    const { start, goal, env } = this.s;
    try {
      await this.client.call("init");
      await this.client.call("envInfo", { env });
      this.s.loaded = {};
      await this.loadModels(env);
      this.s.start = start;
      this.s.goal = goal;
      await this.editor.refresh();
      this.message(`Recovered: the worker was restarted; your start and goal are kept.`);
    } catch (e) {
      this.error(e);
    }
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
  /** The planner inputs start at the wasm package's defaults (the paper's settings). */
  showPlanDefaults(defaults) {
    for (const k of ["horizon", "steps", "lr", "restarts", "samples", "elites", "iterations"]) this.$(`[name=${k}]`).value = defaults[k];
  }
  plannerOptions() {
    const num = (n) => Number(this.$(`[name=${n}]`).value);
    const [planner, cost] = [this.$("[name=planner]").value, this.$("[name=cost]").value];
    return { planner, horizon: num("horizon"), steps: num("steps"), lr: num("lr"), restarts: num("restarts"), cost, samples: num("samples"), elites: num("elites"), iterations: num("iterations"), seed: 0 };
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

  // ── Environment and weights ──

  /**
   * Switches to env `name` with its opening pair, or with the start, goal and controls of
   * `restore` (a case: its states are checked by the simulator first, a CaseError if refused).
   * `keepError` keeps an error on show (a refused case's).
   */
  async setEnv(name, { restore = null, keepError = false } = {}) {
    this.playback.stop();
    if (!keepError) this.clearError();
    this.$("[name=env]").value = name;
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
      // The states as the simulator takes them: refused inside a wall, or of the wrong length.
      const check = (which) =>
        this.client.call("check", { env: name, state: restore[which] }).then(
          (r) => Array.from(r.state),
          (err) => {
            throw new CaseError(`its ${which} does not fit ${ENV_LABEL[name]} (${err.message})`);
          },
        );
      const [start, goal] = [await check("start"), await check("goal")];
      if (this.s.env !== name) return;
      this.s.start = start;
      this.s.goal = goal;
      this.applyControls(restore);
    } else {
      const pair = await this.client.call("sample", { env: name, seed: OPENING_SEED[name] ?? 1 });
      this.s.start = Array.from(pair.start);
      this.s.goal = Array.from(pair.goal);
    }
    this.editor.showEnv(name);
    // The weights download while the worker renders the opening pair.
    const models = this.loadModels(name);
    await this.editor.refresh();
    await models;
    if (this.s.env !== name) return;
    await this.warmUp(name);
    if (this.s.env !== name) return;
    performance.mark("straightedge.ready", { detail: { env: name } });
    this.dataset.state = "ready";
    this.heatmaps.schedule(Object.keys(this.s.loaded).length > 0);
  }

  /**
   * Throwaway plans in the worker before the page says it is ready, so that the first plan a
   * visitor asks for runs as fast as the rest (the browser optimises wasm code only once it has
   * run for a while). A failure here is not the visitor's problem: the page opens anyway.
   */
  async warmUp(name) {
    const variants = VARIANTS.filter((v) => this.s.loaded[v]);
    if (!variants.length) return;
    const t0 = performance.now();
    this.message(`${this.$(".msg").textContent} Warming up the planner…`);
    try {
      const { planner, horizon, steps, lr, restarts, samples, elites, iterations, seed } = this.plannerOptions();
      const options = { planner, horizon, steps, lr, restarts, samples, elites, iterations, seed };
      const { rounds, ms, sample } = await this.client.call("warmup", { env: name, variants, start: this.s.start, goal: this.s.goal, options });
      if (this.s.env !== name) return;
      this.warm = { rounds, ms };
      // The page's drawing too: the first result drawn took 40–100 ms more than the next ones
      // (fonts, canvases, layout). Drawn and taken away in one task, so nothing shows.
      const startImage = this.editor.imageOf(this.s.start);
      this.s.results = variants.map((variant) => Playback.prepare({ ...sample, variant }, startImage));
      this.showResults();
      this.editor.draw();
      this.s.results = [];
      this.showResults();
      this.editor.draw();
      performance.measure("straightedge.warmup", { start: t0, end: performance.now(), detail: { env: name, rounds } });
    } catch (err) {
      this.warm = { error: err.message };
    }
    this.message(this.readyText);
  }

  async loadModels(name) {
    const s = this.s;
    s.loaded = {};
    s.missing = [];
    this.setBusy(false);
    const bar = this.$(".progress");
    const failures = [];
    const done = { straight: 0, plain: 0 };
    bar.hidden = false;
    this.$("progress").value = 0;
    // Both files download at once; each is checked and loaded as soon as it is in.
    await Promise.all(
      VARIANTS.map(async (variant) => {
        try {
          const out = await this.client.call("load", { env: name, variants: [variant], weights: this.weights }, (p) => {
            done[variant] = p.total ? p.loaded / p.total : 0;
            this.$("progress").value = (done.straight + done.plain) / 2;
            this.$(".ptext").textContent = `${p.cached ? "From cache" : "Downloading"} ${p.file}: ${(p.loaded / 1e6).toFixed(2)} / ${((p.total || 0) / 1e6).toFixed(2)} MB`;
          });
          if (s.env !== name) return;
          for (const m of out.loaded) s.loaded[m.variant] = m;
          s.missing.push(...out.missing);
        } catch (err) {
          if (s.env === name) failures.push(err.message);
        }
      }),
    );
    if (s.env !== name) return;
    s.missing.sort().reverse(); // straight before plain
    bar.hidden = true;
    if (failures.length) this.error(new Error(`Could not load a model: ${failures.join("; ")}`));
    const have = VARIANTS.filter((v) => s.loaded[v]);
    const names = have.map((v) => LABELS[v]);
    this.readyText =
      s.missing.length
        ? `${ENV_LABEL[name]}: weights not available yet (${s.missing.join(", ")} ${s.missing.length > 1 ? "are" : "is"} not in the manifest). ` +
            (names.length ? `Loaded: ${names.join(", ")}.` : "You can still place start and goal and see the geodesic map.")
        : names.length
          ? `${ENV_LABEL[name]}: ${names.join(" and ")} models ready. Place a start and a goal, then press Plan.`
          : `${ENV_LABEL[name]}: no models loaded.`;
    this.message(this.readyText);
    this.dataset.models = have.join(",");
    this.dataset.cached = have.filter((v) => s.loaded[v].cached).join(",");
    this.setBusy(false);
  }

  // ── Planning: the plan and playback first, then the details (iterates, PCA, conditioning) ──

  /** Plans the current case; `at` is when it was asked for (the click's time, page clock). */
  async plan(at = performance.now()) {
    const s = this.s;
    if (s.busy) return;
    const trace = new PlanTrace(++this.planSeq, at);
    const edit = this.editor.pendingEdit;
    if (edit) {
      await edit;
      trace.add("edit", at, performance.now());
    }
    if (s.busy) return;
    const variants = this.variants();
    const missing = variants.filter((v) => !s.loaded[v]);
    if (missing.length) {
      this.dataset.state = "error";
      this.error(new Error(`Cannot plan: the ${missing.map((v) => LABELS[v]).join(" and ")} ${ENV_LABEL[s.env]} ${missing.length > 1 ? "models are" : "model is"} not available${s.missing.length ? ` (${s.missing.join(", ")} missing from the manifest)` : " yet"}.`));
      return;
    }
    this.clearError();
    this.playback.stop();
    const mode = this.$("[name=loop]").value;
    const opts = this.plannerOptions();
    this.setBusy(true, "Planning…");
    this.dataset.state = "planning";
    this.message(`Planning with ${variants.map((v) => LABELS[v]).join(" and ")} (${opts.planner.toUpperCase()}, ${MODE_TEXT[mode] ?? MODE_TEXT.open})…`);
    let results, timing;
    try {
      // Both models in one request; the first result comes as progress and is drawn while the
      // worker plans the second (side by side, the second joins).
      results = [];
      s.results = results;
      s.iter = null;
      const startImage = this.editor.imageOf(s.start);
      let firstAt = null;
      // A result as it comes: its card and its path; the plots once every model is in.
      const show = (r, last) => {
        const t = performance.now();
        results.push(Playback.prepare(r, startImage));
        this.playback.t = 0;
        this.playback.render();
        if (last) this.drawPlots();
        this.editor.draw();
        trace.add("draw", t, performance.now(), r.variant);
        firstAt ??= performance.now();
      };
      let streamed = null; // the timing of the result that came as progress
      const { output, timing: done } = await this.client.timed("plan", { env: s.env, variants, start: s.start, goal: s.goal, options: opts, mode }, (status, t) => {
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
      this.playback.replay();
      timing = trace.finish(firstAt);
      keep(this.planTimings, timing);
      const { ms, firstMs } = timing;
      this.lastPlanMs = ms;
      this.message(
        results.map((r) => `${LABELS[r.variant]}: ${r.success ? "reached the goal" : "missed the goal"} (${fmt(r.planMs)} ms)`).join(" · ") +
          ` — round trip ${fmt(ms)} ms.`,
      );
      this.dataset.state = "done";
      const summary = (r) => ({
        variant: r.variant,
        success: r.success,
        planMs: r.planMs,
        finalLoss: r.finalLoss,
        finalDistance: r.finalDistance,
        finalState: Array.from(r.finalState),
      });
      this.dispatchEvent(new CustomEvent("planned", { detail: { ms, firstMs, phases: timing.phases, results: results.map(summary) } }));
    } catch (err) {
      this.error(new Error(`Planning failed: ${err.message}`));
      this.dataset.state = "error";
      return;
    } finally {
      this.setBusy(false);
      this.heatmaps.resume();
    }
    // The pictures first, then the plots' extras; a plan asked for meanwhile goes before both
    // (and takes their place: what comes for an older plan is dropped).
    try {
      await Promise.all([this.media(variants, timing), this.details(variants)]);
    } catch (err) {
      if (results === s.results) this.error(new Error(`The plan's pictures or details failed: ${err.message}`));
    }
  }

  /**
   * After a plan is drawn: its imagined rollouts and playback frames; `timing` (the plan's
   * summary) gets `mediaMs`, click to pictures drawn (the `straightedge.media` measure).
   */
  async media(variants, timing) {
    const results = this.s.results;
    const { media } = await this.client.call("media", { env: this.s.env, variants });
    if (results !== this.s.results) return; // a newer plan or an edit replaced them
    for (const m of media) {
      const r = results.find((x) => x.variant === m.variant && x.planId === m.planId);
      if (r) Playback.addMedia(r, m);
    }
    this.playback.render();
    const end = performance.now();
    performance.measure("straightedge.media", { start: timing.at, end, detail: { plan: timing.plan } });
    timing.mediaMs = end - timing.at;
    this.dataset.media = String(Number(this.dataset.media || 0) + 1);
  }

  /** Phase 2 of a plan: iterate paths, latent PCA, conditioning (the plots). */
  async details(variants) {
    const results = this.s.results;
    const { details } = await this.client.call("details", { env: this.s.env, variants });
    if (results !== this.s.results) return; // a newer plan or an edit replaced them
    for (const d of details) {
      const r = results.find((x) => x.variant === d.variant && x.planId === d.planId);
      if (r) Object.assign(r, d);
    }
    this.drawPlots();
    this.editor.draw();
    this.dataset.details = String(Number(this.dataset.details || 0) + 1);
  }

  // ── Events and keyboard ──

  bind() {
    for (const part of [this.editor, this.playback, this.heatmaps, this.landscape]) part.bind();
    const on = (sel, ev, fn) => this.$(sel).addEventListener(ev, fn);
    on("[name=env]", "change", (e) => this.setEnv(e.target.value));
    on(".err", "click", () => this.clearError());
    on("[name=plan]", "click", (e) => this.plan(e.timeStamp));
    on("[name=copy-link]", "click", () => this.copyLink());
    on("[name=models]", "change", () => this.setBusy(this.s.busy));
    on("[name=iter]", "input", (e) => {
      this.s.iter = Number(e.target.value);
      this.drawPlots();
      this.editor.draw();
    });
    this.addEventListener("keydown", (e) => {
      const tag = e.composedPath()[0]?.tagName;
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

  // ── For tests and embedders ──

  /**
   * Resource timings of the page and the worker (bytes and durations), wasm memory, and where
   * the last plans' time went (`plans`: demo/timing.js's summaries, the latest last).
   */
  async perfSummary() {
    const page = resourceTimings();
    const nav = performance.getEntriesByType("navigation")[0];
    const w = await this.client.call("perf", { timeOrigin: performance.timeOrigin });
    const all = [...(nav ? [{ name: nav.name, transferSize: nav.transferSize, encodedBodySize: nav.encodedBodySize }] : []), ...page, ...w.resources];
    return {
      bytes: all.reduce((s, r) => s + (r.transferSize || 0), 0),
      bodyBytes: all.reduce((s, r) => s + (r.encodedBodySize || 0), 0),
      resources: all,
      wasmMemoryBytes: w.memoryBytes,
      warmup: this.warm ? { ...this.warm } : null,
      plans: this.planTimings.map((p) => ({ ...p, phases: { ...p.phases }, spans: p.spans.map((x) => ({ ...x })) })),
    };
  }
  /** Kills the worker from inside (to exercise recovery). */
  crashWorker() {
    return this.client.call("crash");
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
