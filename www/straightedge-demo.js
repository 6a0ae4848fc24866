// <straightedge-demo>: the whole interactive demo as one custom element. Embed it with
//
//   <script type="module" src="path/to/straightedge-demo.js"></script>
//   <straightedge-demo env="umaze" compare weights="path/to/weights/"></straightedge-demo>
//
// Attributes: `env` (wall | umaze | medium | teleport | pusht, default umaze), `compare` (start
// with both models side by side), `weights` (base URL of manifest.json and the weights files,
// resolved against the page; default: weights/ next to this script), `panels` (comma list of
// plan, heatmaps, plots; default all). Every URL is relative, so it works from any sub-path.
// All wasm work happens in a module Worker (worker.js); this file only draws and listens.
import { COLORS, LABELS, barChart, fitCanvas, fmt, gridCanvas, lineChart, pathPlot, star, viridis } from "./plots.js";

const ENVS = [
  ["wall", "Wall"],
  ["umaze", "UMaze"],
  ["medium", "Medium"],
  ["teleport", "Teleported-PointMaze"],
  ["pusht", "PushT"],
];
const ENV_LABEL = Object.fromEntries(ENVS);

/**
 * The world region each env's frame shows (square, x right, y down), from the Rust renderers:
 * Wall draws its 65 × 65 px arena, the mazes draw cell (r, c) over [r − ½, r + ½] × [c − ½, c + ½]
 * (5 cells for UMaze / Teleport, 8 for Medium), PushT its 512 × 512 px arena.
 */
const VIEW = {
  wall: { x0: 0, extent: 65, step: 1 },
  umaze: { x0: -0.5, extent: 5, step: 0.1 },
  teleport: { x0: -0.5, extent: 5, step: 0.1 },
  medium: { x0: -0.5, extent: 8, step: 0.1 },
  pusht: { x0: 0, extent: 512, step: 8 },
};
/** Wall: the wall band and the door's half height / range (crate/src/env/wall.rs). */
const WALL = { x0: 29, x1: 36, half: 4.5, lo: 16.5, hi: 48.5 };
/** PushT: the T's boxes in its own frame, (cx, cy, hx, hy) (crate/src/env/pusht.rs). */
const T_PARTS = [
  [0, -180 / 7, 60, 15],
  [0, 240 / 7, 15, 45],
];
/** PushT: where the rotation handle sits in the T's frame (below the stem). */
const HANDLE = [0, 240 / 7 + 45 + 22];

/**
 * The evaluation pair (sampleStartGoal seed) each env opens with: ones where open-loop GD with
 * the straightened model reaches the goal and its twin does not (UMaze: 1.2 units short;
 * Teleport: 0.55 short; the straightened plan takes the connecting arm, not the teleport), checked
 * through pkg-node with the shipped models. Chosen to show the effect; Random pair is unbiased.
 */
const OPENING_SEED = { umaze: 29, teleport: 4 };
const DEFAULTS = { horizon: 5, steps: 100, lr: 0.1, restarts: 1, samples: 200, elites: 30, iterations: 10 };
const EDIT = 512; // editor canvas backing size
/** Landscape grid: cells per action axis, and grid rows per worker call (progress between). */
const LAND_SIDE = 15;
const LAND_ROWS = 3;
const SPEEDS = [0.25, 0.5, 1, 2, 4];
const STEPS_PER_SECOND = 10;

const TEMPLATE = `
<link rel="stylesheet" href="${new URL("./demo.css", import.meta.url)}">
<div class="se">
  <div class="bar" role="toolbar" aria-label="Demo controls">
    <label>Environment <select name="env">${ENVS.map(([v, l]) => `<option value="${v}">${l}</option>`).join("")}</select></label>
    <span class="seg" role="group" aria-label="What a click places">
      <button type="button" name="mode-start" aria-pressed="false" title="Place the start (key S)">Start <kbd>S</kbd></button>
      <button type="button" name="mode-goal" aria-pressed="true" title="Place the goal (key G)">Goal <kbd>G</kbd></button>
    </span>
    <button type="button" name="random" title="A random reachable pair (key R)">Random pair <kbd>R</kbd></button>
    <label>Model <select name="models">
      <option value="straight">Straightened</option>
      <option value="plain">Unstraightened</option>
      <option value="both">Both, side by side</option>
    </select></label>
    <label>Planner <select name="planner"><option value="gd">Gradient descent</option><option value="cem">CEM</option></select></label>
    <label>Mode <select name="loop"><option value="open">Open loop</option><option value="mpc" title="Each replan starts from the previous plan without its executed chunk (the paper's code)">MPC</option><option value="mpc-cold" title="Each replan starts from the zero action">MPC, cold starts</option></select></label>
    <button type="button" name="plan" class="primary" title="Plan (key P)">Plan <kbd>P</kbd></button>
  </div>
  <details class="adv">
    <summary>Planner settings</summary>
    <div class="grid">
      <label>Horizon <input name="horizon" type="number" min="1" max="20" step="1" value="${DEFAULTS.horizon}"></label>
      <label>GD steps <input name="steps" type="number" min="1" max="1000" step="1" value="${DEFAULTS.steps}"></label>
      <label>GD learning rate <input name="lr" type="number" min="0.001" max="10" step="0.01" value="${DEFAULTS.lr}"></label>
      <label title="Descents per plan, batched: the zero plan and noisy starts; the cheapest result wins (1 = the paper's GD)">GD restarts <input name="restarts" type="number" min="1" max="16" step="1" value="${DEFAULTS.restarts}"></label>
      <label>Cost <select name="cost"><option value="">default (terminal; weighted for MPC)</option><option value="terminal">terminal</option><option value="weighted">weighted</option></select></label>
      <label>CEM samples <input name="samples" type="number" min="8" max="2000" step="1" value="${DEFAULTS.samples}"></label>
      <label>CEM elites <input name="elites" type="number" min="2" max="500" step="1" value="${DEFAULTS.elites}"></label>
      <label>CEM iterations <input name="iterations" type="number" min="1" max="100" step="1" value="${DEFAULTS.iterations}"></label>
    </div>
  </details>
  <div class="progress" hidden><progress max="1" value="0"></progress> <span class="ptext"></span></div>
  <p class="msg" role="status" aria-live="polite">Loading…</p>
  <div class="stage">
    <figure class="editor">
      <p class="err" role="alert" hidden></p>
      <canvas class="env" width="${EDIT}" height="${EDIT}" tabindex="0"
        aria-label="Environment: click to place the start or the goal; arrow keys move it"></canvas>
      <figcaption class="hint"></figcaption>
      <p class="legend" hidden></p>
      <div class="extra">
        <label class="door" hidden>Door height <input name="door" type="range" min="${WALL.lo}" max="${WALL.hi}" step="0.5"></label>
        <label class="angle" hidden><span>Block angle (<span class="which">goal</span>)</span> <input name="angle" type="range" min="-180" max="180" step="1"></label>
      </div>
    </figure>
    <div class="runs" data-panel="plan"></div>
  </div>
  <div class="playback" data-panel="plan" role="group" aria-label="Playback">
    <button type="button" name="replay" title="Replay from the start (key Home)">⟲ Replay</button>
    <button type="button" name="back" title="One step back (key ,)">◀ Step</button>
    <button type="button" name="play" title="Play / pause (space)">▶ Play</button>
    <button type="button" name="fwd" title="One step forward (key .)">Step ▶</button>
    <label>Speed <select name="speed">${SPEEDS.map((s) => `<option value="${s}" ${s === 1 ? "selected" : ""}>${s}×</option>`).join("")}</select></label>
    <input name="frame" type="range" min="0" max="0" value="0" aria-label="Playback position">
    <output class="ftext">–</output>
  </div>
  <section class="heat" data-panel="heatmaps">
    <h2>Distance to the goal, from every cell</h2>
    <div class="panels">
      <figure data-kind="straight"><canvas></canvas><figcaption><b>straightened</b> latent ‖z − z_goal‖² <span class="rho"></span></figcaption></figure>
      <figure data-kind="plain"><canvas></canvas><figcaption><b>unstraightened</b> latent ‖z − z_goal‖² <span class="rho"></span></figcaption></figure>
      <figure data-kind="geodesic"><canvas></canvas><figcaption><b>geodesic</b> (shortest path) distance <span class="rho">ground truth</span> <span class="ref" title="What a latent that is the agent's position (x, y) would score: squared straight-line distance to the goal against the geodesic. Walls, obstacles and Teleport's jump keep it below 1; a latent above it has learned some of the scene's shortest paths."></span></figcaption></figure>
    </div>
    <div class="colorbar"><span>near</span><canvas width="256" height="12"></canvas><span>far</span>
      <small>one colour scale: each map is divided by its own maximum; grey = wall. ρ = Spearman rank correlation with the geodesic distance.</small></div>
    <p class="hover" aria-live="polite">Hover a cell to read the three distances.</p>
  </section>
  <section class="plots" data-panel="plots">
    <figure class="loss"><figcaption>Planning cost per iteration</figcaption><canvas></canvas>
      <label>Iteration <input name="iter" type="range" min="0" max="0" value="0"> <output class="itext">–</output></label>
      <small>Scrub to see the planned trajectory evolve (dashed, on the environment).</small></figure>
    <figure class="times"><figcaption>Plan time</figcaption><canvas></canvas></figure>
    <figure class="pca"><figcaption>Executed trajectory in latent space (PCA)</figcaption><canvas></canvas><small class="pcatext"></small></figure>
    <figure class="cond" hidden><figcaption>Planning Hessian condition number</figcaption><canvas></canvas></figure>
    <figure class="land"><figcaption>Action-space loss landscape</figcaption>
      <p><button type="button" name="landscape" title="Compute the landscape for the current start and goal (key L)">Compute landscape <kbd>L</kbd></button>
        <progress class="lprog" max="1" value="0" hidden></progress> <output class="ltext"></output></p>
      <div class="lpanels"></div>
      <small>Each cell fixes the plan's first action (x → right, y ↓ down, as on the map; ${LAND_SIDE} × ${LAND_SIDE} over the
        action box) and lets GD optimise the rest; its colour is the lowest cost reached (dark = low, each model on its own
        scale). ☆ marks the first action of the model's last GD plan. A single smooth basin is what makes gradient planning work.</small></figure>
  </section>
</div>`;

// ── Worker client: request ids, progress, restart when the worker dies ──

class WorkerClient {
  constructor(onDeath) {
    this.onDeath = onDeath;
    this.pending = new Map();
    this.nextId = 1;
    this.start();
  }
  start() {
    this.worker = new Worker(new URL("./worker.js", import.meta.url), { type: "module" });
    this.worker.onmessage = ({ data }) => {
      const p = this.pending.get(data.id);
      if (!p) return;
      if (data.error !== undefined) {
        this.pending.delete(data.id);
        p.reject(new Error(data.error));
      } else if (data.status === "complete") {
        this.pending.delete(data.id);
        p.resolve(data.output);
      } else p.progress?.(data);
    };
    this.worker.onerror = (ev) => {
      ev.preventDefault();
      this.die(ev.message || "the worker stopped");
    };
  }
  die(reason) {
    this.worker.terminate();
    const err = new Error(`The planning worker stopped (${reason}); it has been restarted.`);
    for (const p of this.pending.values()) p.reject(err);
    this.pending.clear();
    this.start();
    this.onDeath(err);
  }
  call(command, args = {}, progress = null) {
    const id = this.nextId++;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject, progress });
      this.worker.postMessage({ id, command, ...args });
    }).catch((err) => {
      // A wasm trap leaves the module in an unknown state: start afresh.
      if (/unreachable|RuntimeError|out of bounds|recursive use/i.test(err.message) && !/restarted/.test(err.message)) {
        queueMicrotask(() => this.die(err.message));
      }
      throw err;
    });
  }
}

// ── Geometry helpers ──

function tParts(bx, by, angle) {
  const [c, s] = [Math.cos(angle), Math.sin(angle)];
  return T_PARTS.map(([lx, ly, hx, hy]) => ({ cx: bx + c * lx - s * ly, cy: by + s * lx + c * ly, hx, hy, c, s }));
}

function insideT(state, x, y, margin = 0) {
  return tParts(state[2], state[3], state[4]).some((b) => {
    const [dx, dy] = [x - b.cx, y - b.cy];
    return Math.abs(b.c * dx + b.s * dy) <= b.hx + margin && Math.abs(-b.s * dx + b.c * dy) <= b.hy + margin;
  });
}

function handlePos(state) {
  const [c, s] = [Math.cos(state[4]), Math.sin(state[4])];
  return [state[2] + c * HANDLE[0] - s * HANDLE[1], state[3] + s * HANDLE[0] + c * HANDLE[1]];
}

function rgbaImage(rgba, size) {
  return new ImageData(new Uint8ClampedArray(rgba.buffer, rgba.byteOffset, size * size * 4), size, size);
}

function bitmapOf(rgba, size) {
  const c = document.createElement("canvas");
  c.width = c.height = size;
  c.getContext("2d").putImageData(rgbaImage(rgba, size), 0, 0);
  return c;
}

/** The cells of a landscape as a picture, each model on its own scale (low → dark). */
function landscapePicture(values, side) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const x of values) if (Number.isFinite(x)) (lo = Math.min(lo, x)), (hi = Math.max(hi, x));
  return { canvas: gridCanvas(values, side, side, (x) => (hi > lo ? (x - lo) / (hi - lo) : 0), [235, 235, 235]), lo, hi };
}

// ── The element ──

class StraightedgeDemo extends HTMLElement {
  static observedAttributes = ["env"];

  constructor() {
    super();
    this.root = this.attachShadow({ mode: "open" });
    this.root.innerHTML = TEMPLATE;
    this.$ = (sel) => this.root.querySelector(sel);
    this.s = {
      env: null,
      info: null,
      start: null,
      goal: null,
      mode: "goal",
      loaded: {}, // variant → model info
      missing: [],
      results: [],
      t: 0,
      playing: false,
      iter: null,
      heat: null,
      land: null, // { env, start, goal, side, low, high, maps: { variant: Float32Array }, done }
      busy: false,
    };
    this.images = { start: null, goal: null };
    this.renderSeq = 0;
    this.heatSeq = 0;
    this.landSeq = 0;
    this.ready = new Promise((r) => (this._resolveReady = r));
  }

  connectedCallback() {
    if (this.client) return;
    const panels = (this.getAttribute("panels") || "plan,heatmaps,plots").split(",").map((p) => p.trim());
    for (const el of this.root.querySelectorAll("[data-panel]")) el.hidden = !panels.includes(el.dataset.panel);
    if (this.hasAttribute("compare")) this.$("[name=models]").value = "both";
    const base = this.getAttribute("weights");
    this.weights = base ? new URL(base, document.baseURI).href : new URL("./weights/", import.meta.url).href;
    this.client = new WorkerClient((err) => this.recover(err));
    this.bind();
    this.boot();
  }

  attributeChangedCallback(name, old, value) {
    if (name === "env" && this.s.info && value && value !== this.s.env) this.setEnv(value);
  }

  async boot() {
    try {
      const { envNames } = await this.client.call("init");
      this.envNames = envNames;
      const want = this.getAttribute("env") || "umaze";
      await this.setEnv(ENV_LABEL[want] ? want : "umaze");
    } catch (err) {
      this.error(err);
    }
    this._resolveReady();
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
      await this.refreshImages();
      this.message(`Recovered: the worker was restarted; your start and goal are kept.`);
    } catch (e) {
      this.error(e);
    }
  }

  // ── Messages ──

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
    this.s.busy = busy;
    this.$("[name=plan]").disabled = busy; // when a model is missing, Plan says so
    this.$("[name=plan]").textContent = busy ? label || "Planning…" : "Plan";
    if (!busy) this.$("[name=plan]").insertAdjacentHTML("beforeend", " <kbd>P</kbd>");
    this.dataset.busy = String(busy);
  }
  variants() {
    const m = this.$("[name=models]").value;
    return m === "both" ? ["straight", "plain"] : [m];
  }
  plannable() {
    return this.variants().every((v) => this.s.loaded[v]);
  }

  // ── Environment and weights ──

  async setEnv(name) {
    this.stop();
    this.clearError();
    this.$("[name=env]").value = name;
    this.s.env = name;
    this.s.results = [];
    this.s.iter = null;
    this.heatSeq++; // drop maps still on their way for the previous env
    this.landSeq++; // and stop a landscape in progress
    this.s.land = null;
    this.$(".lprog").hidden = true;
    this.$(".ltext").textContent = "";
    this.$("[name=landscape]").disabled = false;
    this.clearHeatmaps("The maps appear once the models are loaded.", "computing…");
    this.dataset.env = name;
    this.dataset.state = "loading";
    this.renderRuns();
    this.drawPlots();
    const info = await this.client.call("envInfo", { env: name });
    if (this.s.env !== name) return;
    this.s.info = info;
    const pair = await this.client.call("sample", { env: name, seed: OPENING_SEED[name] ?? 1 });
    this.s.start = Array.from(pair.start);
    this.s.goal = Array.from(pair.goal);
    this.$(".door").hidden = name !== "wall";
    this.$(".angle").hidden = name !== "pusht";
    this.$(".hint").textContent = {
      wall: "Click to place; drag the door in the wall up or down (or use the slider).",
      pusht: "Click to place the pusher; drag the T to move it, the round handle or the mouse wheel to rotate it (keys: Alt+arrows move it, [ and ] rotate).",
    }[name] ?? "Click to place the agent. Arrow keys move the selected marker.";
    this.syncSliders();
    // The weights download while the worker renders the opening pair.
    const models = this.loadModels(name);
    await this.refreshImages();
    await models;
    if (this.s.env === name) this.dataset.state = "ready";
  }

  async loadModels(name) {
    this.s.loaded = {};
    this.s.missing = [];
    this.setBusy(false);
    const bar = this.$(".progress");
    const failures = [];
    const done = { straight: 0, plain: 0 };
    bar.hidden = false;
    this.$("progress").value = 0;
    // Both files download at once; each is checked and loaded as soon as it is in.
    await Promise.all(
      ["straight", "plain"].map(async (variant) => {
        try {
          const out = await this.client.call("load", { env: name, variants: [variant], weights: this.weights }, (p) => {
            done[variant] = p.total ? p.loaded / p.total : 0;
            this.$("progress").value = (done.straight + done.plain) / 2;
            this.$(".ptext").textContent = `${p.cached ? "From cache" : "Downloading"} ${p.file}: ${(p.loaded / 1e6).toFixed(2)} / ${((p.total || 0) / 1e6).toFixed(2)} MB`;
          });
          if (this.s.env !== name) return;
          for (const m of out.loaded) this.s.loaded[m.variant] = m;
          this.s.missing.push(...out.missing);
        } catch (err) {
          if (this.s.env === name) failures.push(err.message);
        }
      }),
    );
    if (this.s.env !== name) return;
    this.s.missing.sort().reverse(); // straight before plain
    bar.hidden = true;
    if (failures.length) this.error(new Error(`Could not load a model: ${failures.join("; ")}`));
    const names = ["straight", "plain"].filter((v) => this.s.loaded[v]).map((v) => LABELS[v]);
    this.message(
      this.s.missing.length
        ? `${ENV_LABEL[name]}: weights not available yet (${this.s.missing.join(", ")} ${this.s.missing.length > 1 ? "are" : "is"} not in the manifest). ` +
            (names.length ? `Loaded: ${names.join(", ")}.` : "You can still place start and goal and see the geodesic map.")
        : names.length
          ? `${ENV_LABEL[name]}: ${names.join(" and ")} models ready. Place a start and a goal, then press Plan.`
          : `${ENV_LABEL[name]}: no models loaded.`,
    );
    const have = ["straight", "plain"].filter((v) => this.s.loaded[v]);
    this.dataset.models = have.join(",");
    this.dataset.cached = have.filter((v) => this.s.loaded[v].cached).join(",");
    this.setBusy(false);
    // The first maps of a scene encode the whole grid (about a second per model): let a Plan
    // pressed right after loading go first.
    clearTimeout(this.heatTimer);
    this.heatPending = true;
    if (names.length) this.$(".hover").textContent = "Computing the distance maps (the first map of a scene encodes every cell)…";
    this.heatTimer = setTimeout(() => this.heatPending && this.updateHeatmaps(), 500);
  }

  // ── Editing start and goal ──

  view() {
    return VIEW[this.s.env];
  }
  toWorld(ev) {
    const r = this.$("canvas.env").getBoundingClientRect();
    const v = this.view();
    return [v.x0 + ((ev.clientX - r.left) / r.width) * v.extent, v.x0 + ((ev.clientY - r.top) / r.height) * v.extent];
  }
  toCanvas(x, y, size = EDIT) {
    const v = this.view();
    return [((x - v.x0) / v.extent) * size, ((y - v.x0) / v.extent) * size];
  }

  setMode(mode) {
    this.s.mode = mode;
    this.$("[name=mode-start]").setAttribute("aria-pressed", String(mode === "start"));
    this.$("[name=mode-goal]").setAttribute("aria-pressed", String(mode === "goal"));
    this.$(".which").textContent = mode;
    this.syncSliders();
  }

  syncSliders() {
    if (!this.s.start) return;
    if (this.s.env === "wall") this.$("[name=door]").value = this.s.start[2];
    if (this.s.env === "pusht") this.$("[name=angle]").value = Math.round((this.s[this.s.mode][4] * 180) / Math.PI);
  }

  /** Accepts `states` ({ start?, goal? }) if the simulator accepts every one; else shows why. */
  async commit(states, opts = {}) {
    // Plan waits for an edit in flight (its checks are round trips to the worker), so a plan
    // pressed right after an edit plans for the edited pair instead of being overtaken by it.
    const edit = this.commitNow(states, opts);
    this.pendingEdit = edit.catch(() => {});
    return edit;
  }

  async commitNow(states, { quiet = false } = {}) {
    if (!this.editable()) {
      await this.refreshImages();
      return false;
    }
    const env = this.s.env;
    try {
      const checked = {};
      for (const [k, st] of Object.entries(states)) checked[k] = Array.from((await this.client.call("check", { env, state: st })).state);
      if (this.s.env !== env || this.s.busy) return false;
      Object.assign(this.s, checked);
      if (!quiet) this.clearError();
      this.invalidateResults();
      this.syncSliders();
      await this.refreshImages();
      if ("goal" in checked || env === "wall" || env === "pusht") this.updateHeatmaps();
      return true;
    } catch (err) {
      this.error(new Error(`Refused: ${err.message}`));
      await this.refreshImages();
      return false;
    }
  }

  /** Edits wait for a running plan (its start and goal must stay what it plans for). */
  editable() {
    if (this.s.busy) this.message("Planning… start and goal can be changed when it finishes.");
    return !this.s.busy;
  }

  async placeAt(x, y) {
    if (!this.editable()) return;
    const run = this.placeNow(x, y);
    this.pendingEdit = run;
    return run;
  }

  async placeNow(x, y) {
    const which = this.s.mode;
    try {
      const { state } = await this.client.call("place", { env: this.s.env, context: this.s[which], x, y });
      this.clearError();
      await this.commit({ [which]: Array.from(state) }, { quiet: true });
      this.message(`${which === "start" ? "Start" : "Goal"} placed at (${fmt(x)}, ${fmt(y)}).`);
    } catch (err) {
      this.error(new Error(`Cannot put the ${which} there: ${err.message}`));
    }
  }

  invalidateResults() {
    if (this.s.results.length) {
      this.s.results = [];
      this.s.iter = null;
      this.stop();
      this.renderRuns();
      this.drawPlots();
    }
  }

  async randomPair() {
    if (!this.editable()) return;
    const seed = Math.floor(Math.random() * 1e9);
    const run = (async () => {
      try {
        const { start, goal } = await this.client.call("sample", { env: this.s.env, seed });
        if (await this.commit({ start: Array.from(start), goal: Array.from(goal) })) this.message(`Random reachable pair (seed ${seed}).`);
      } catch (err) {
        this.error(err);
      }
    })();
    this.pendingEdit = run;
    return run;
  }

  async refreshImages(preview = null) {
    const seq = ++this.renderSeq;
    const env = this.s.env;
    const start = preview?.start ?? this.s.start;
    const goal = preview?.goal ?? this.s.goal;
    const [a, b] = await Promise.all([
      this.client.call("render", { env, state: start, size: EDIT }),
      this.client.call("render", { env, state: goal, size: EDIT }),
    ]);
    if (seq !== this.renderSeq || env !== this.s.env) return;
    this.images = { start: bitmapOf(a.rgba, EDIT), goal: bitmapOf(b.rgba, EDIT), startState: start, goalState: goal };
    this.drawEditor();
  }

  drawEditor() {
    const c = this.$("canvas.env");
    const ctx = c.getContext("2d");
    const { start, goal, startState, goalState } = this.images;
    if (!start) return;
    ctx.globalAlpha = 1;
    ctx.drawImage(start, 0, 0);
    ctx.globalAlpha = 0.38;
    ctx.drawImage(goal, 0, 0);
    ctx.globalAlpha = 1;
    // Executed paths (full) and, while scrubbing, the plan at that iteration (dashed).
    for (const r of this.s.results) {
      this.polyline(ctx, r.path, COLORS[r.variant], 3, []);
      if (this.s.iter != null && r.iteratePaths?.length) {
        const k = r.iterateIndex.findLastIndex((i) => i <= this.s.iter);
        if (k >= 0) this.polyline(ctx, r.iteratePaths[k], COLORS[r.variant], 2, [6, 4]);
      }
    }
    const [sx, sy] = this.toCanvas(startState[0], startState[1]);
    const [gx, gy] = this.toCanvas(goalState[0], goalState[1]);
    ctx.lineWidth = 2.5;
    ctx.strokeStyle = this.s.mode === "start" ? "#111" : "#666";
    ctx.beginPath();
    ctx.arc(sx, sy, 14, 0, 7);
    ctx.stroke();
    ctx.font = "bold 15px system-ui, sans-serif";
    ctx.lineWidth = 3;
    ctx.strokeStyle = "#fff";
    ctx.strokeText("S", sx + 13, sy - 10);
    ctx.fillStyle = "#111";
    ctx.fillText("S", sx + 13, sy - 10);
    star(ctx, gx, gy, this.s.mode === "goal" ? 13 : 10);
    if (this.s.env === "pusht") {
      const st = this.s.mode === "start" ? startState : goalState;
      const [hx, hy] = this.toCanvas(...handlePos(st));
      const [bx, by] = this.toCanvas(st[2], st[3]);
      ctx.strokeStyle = "#334";
      ctx.setLineDash([3, 3]);
      ctx.beginPath();
      ctx.moveTo(bx, by);
      ctx.lineTo(hx, hy);
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = "#fff";
      ctx.beginPath();
      ctx.arc(hx, hy, 9, 0, 7);
      ctx.fill();
      ctx.stroke();
      ctx.fillStyle = "#334";
      ctx.fillText("↻", hx - 5, hy + 5);
    }
  }

  polyline(ctx, xy, color, width, dash, upto = Infinity, size = EDIT) {
    const n = Math.min(xy.length / 2, upto + 1);
    if (n < 1) return;
    ctx.strokeStyle = color;
    ctx.lineWidth = width;
    ctx.setLineDash(dash);
    ctx.lineJoin = "round";
    ctx.beginPath();
    // A jump of more than 30% of the arena in one step is a teleport: lift the pen.
    const jump = 0.3 * this.view().extent;
    for (let t = 0; t < n; t++) {
      const [x, y] = this.toCanvas(xy[2 * t], xy[2 * t + 1], size);
      const far = t > 0 && Math.hypot(xy[2 * t] - xy[2 * t - 2], xy[2 * t + 1] - xy[2 * t - 1]) > jump;
      t && !far ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
    }
    ctx.stroke();
    ctx.setLineDash([]);
  }

  pointerDown(ev) {
    if (!this.s.start || this.s.busy) return;
    const canvas = this.$("canvas.env");
    canvas.focus();
    const [x, y] = this.toWorld(ev);
    const which = this.s.mode;
    const st = this.s[which];
    let drag = null;
    if (this.s.env === "wall" && x >= WALL.x0 - 1.5 && x <= WALL.x1 + 1.5 && Math.abs(y - st[2]) <= WALL.half + 3) {
      drag = { kind: "door", dy: y - st[2] };
    } else if (this.s.env === "pusht") {
      const [hx, hy] = handlePos(st);
      if (Math.hypot(x - hx, y - hy) < 18) drag = { kind: "rotate" };
      else if (insideT(st, x, y, 4)) drag = { kind: "block", dx: x - st[2], dy: y - st[3] };
    }
    if (!drag) {
      this.placeAt(x, y);
      return;
    }
    ev.preventDefault();
    canvas.setPointerCapture(ev.pointerId);
    let preview = null;
    const move = (e) => {
      const [mx, my] = this.toWorld(e);
      if (drag.kind === "door") {
        const d = Math.min(WALL.hi, Math.max(WALL.lo, my - drag.dy));
        preview = { start: [...this.s.start.slice(0, 2), d], goal: [...this.s.goal.slice(0, 2), d] };
      } else {
        const p = [...st];
        if (drag.kind === "block") [p[2], p[3]] = [mx - drag.dx, my - drag.dy];
        else p[4] = Math.atan2(-(mx - st[2]), my - st[3]); // the handle sits on the T's local +y axis
        preview = { [which]: p };
      }
      this.refreshImages(preview);
    };
    const up = () => {
      canvas.removeEventListener("pointermove", move);
      canvas.removeEventListener("pointerup", up);
      canvas.removeEventListener("pointercancel", up);
      if (preview) this.commit(preview);
    };
    canvas.addEventListener("pointermove", move);
    canvas.addEventListener("pointerup", up);
    canvas.addEventListener("pointercancel", up);
  }

  wheel(ev) {
    if (this.s.env !== "pusht" || !this.s.start) return;
    ev.preventDefault();
    this.rotate(ev.deltaY > 0 ? 0.08 : -0.08);
  }
  /** Rotates the current state's T; a burst of wheel steps is checked once, and undone if refused. */
  rotate(delta) {
    if (!this.editable()) return;
    const which = this.s.mode;
    this.rotBase ??= { which, state: [...this.s[which]] };
    const p = [...this.s[which]];
    p[4] = Math.atan2(Math.sin(p[4] + delta), Math.cos(p[4] + delta));
    this.s[which] = p; // shown at once, checked below
    this.refreshImages();
    clearTimeout(this.rotTimer);
    this.rotTimer = setTimeout(async () => {
      const base = this.rotBase;
      this.rotBase = null;
      if (!(await this.commit({ [which]: p }))) {
        this.s[base.which] = base.state;
        this.syncSliders();
        this.refreshImages();
      }
    }, 150);
  }

  keyOnCanvas(ev) {
    if (!this.s.start) return;
    const v = this.view();
    const step = v.step * (ev.shiftKey ? 4 : 1);
    const d = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] }[ev.key];
    const which = this.s.mode;
    const st = this.s[which];
    if (d) {
      ev.preventDefault();
      ev.stopPropagation();
      if (this.s.env === "pusht" && ev.altKey) {
        const p = [...st];
        p[2] += d[0];
        p[3] += d[1];
        this.commit({ [which]: p });
      } else this.placeAt(st[0] + d[0], st[1] + d[1]);
    } else if (ev.key === "Enter" || ev.key === " ") {
      ev.preventDefault();
      ev.stopPropagation();
      this.setMode(which === "start" ? "goal" : "start");
      this.drawEditor();
    }
  }

  // ── Planning ──

  options() {
    const num = (n) => Number(this.$(`[name=${n}]`).value);
    return {
      planner: this.$("[name=planner]").value,
      horizon: num("horizon"),
      steps: num("steps"),
      lr: num("lr"),
      restarts: num("restarts"),
      cost: this.$("[name=cost]").value,
      samples: num("samples"),
      elites: num("elites"),
      iterations: num("iterations"),
      seed: 0,
    };
  }

  async plan() {
    if (this.s.busy) return;
    await this.pendingEdit;
    if (this.s.busy) return;
    const variants = this.variants();
    const missing = variants.filter((v) => !this.s.loaded[v]);
    if (missing.length) {
      this.dataset.state = "error";
      this.error(new Error(`Cannot plan: the ${missing.map((v) => LABELS[v]).join(" and ")} ${ENV_LABEL[this.s.env]} ${missing.length > 1 ? "models are" : "model is"} not available${this.s.missing.length ? ` (${this.s.missing.join(", ")} missing from the manifest)` : " yet"}.`));
      return;
    }
    this.clearError();
    this.stop();
    const mode = this.$("[name=loop]").value;
    const opts = this.options();
    this.setBusy(true, "Planning…");
    this.dataset.state = "planning";
    this.message(`Planning with ${variants.map((v) => LABELS[v]).join(" and ")} (${opts.planner.toUpperCase()}, ${{ mpc: "MPC", "mpc-cold": "MPC, cold starts" }[mode] ?? "open loop"})…`);
    const t0 = performance.now();
    try {
      // One model at a time, each shown as soon as it is done (side by side, the second joins).
      const results = [];
      this.s.results = results;
      this.s.iter = null;
      let firstMs = null;
      for (const v of variants) {
        this.message(`Planning with the ${LABELS[v]} model…`);
        const out = await this.client.call("plan", { env: this.s.env, variants: [v], start: this.s.start, goal: this.s.goal, options: opts, mode });
        if (this.s.results !== results) return; // the env changed meanwhile
        const r = out.results[0];
        results.push({
          ...r,
          frameBitmaps: null,
          imaginedBitmaps: Array.from({ length: r.imaginedCount }, (_, k) => bitmapOf(r.imagined.subarray(k * r.imageSize * r.imageSize * 4), r.imageSize)),
        });
        firstMs ??= performance.now() - t0;
        this.renderRuns();
        this.drawPlots();
        this.drawEditor();
        this.s.t = 0;
        this.play();
      }
      const ms = performance.now() - t0;
      this.lastPlanMs = ms;
      this.message(
        results.map((r) => `${LABELS[r.variant]}: ${r.success ? "reached the goal" : "missed the goal"} (${fmt(r.planMs)} ms)`).join(" · ") +
          ` — round trip ${fmt(ms)} ms.`,
      );
      this.dataset.state = "done";
      this.dispatchEvent(
        new CustomEvent("planned", { detail: { ms, firstMs, results: results.map((r) => ({ variant: r.variant, success: r.success, planMs: r.planMs })) } }),
      );
      this.setBusy(false);
      await this.details(variants);
    } catch (err) {
      this.error(new Error(`Planning failed: ${err.message}`));
      this.dataset.state = "error";
    } finally {
      this.setBusy(false);
      if (this.heatPending) this.updateHeatmaps();
    }
  }

  /** Phase 2 of a plan: iterate paths, latent PCA, conditioning (the plots). */
  async details(variants) {
    const results = this.s.results;
    const { details } = await this.client.call("details", { env: this.s.env, variants });
    if (results !== this.s.results) return; // a newer plan or an edit replaced them
    for (const d of details) Object.assign(results.find((r) => r.variant === d.variant), d);
    this.drawPlots();
    this.drawEditor();
    this.dataset.details = String(Number(this.dataset.details || 0) + 1);
  }

  // ── Playback ──

  length() {
    return Math.max(0, ...this.s.results.map((r) => r.path.length / 2 - 1));
  }

  renderRuns() {
    const box = this.$(".runs");
    box.innerHTML = "";
    box.classList.toggle("two", this.s.results.length > 1);
    for (const r of this.s.results) {
      const card = document.createElement("article");
      card.className = `run ${r.variant}`;
      card.innerHTML = `
        <h3 style="color:${COLORS[r.variant]}">${LABELS[r.variant]}</h3>
        <div class="pair">
          <figure><canvas class="sim" width="256" height="256" aria-label="${LABELS[r.variant]}: true simulator"></canvas><figcaption>simulator</figcaption></figure>
          <figure><canvas class="imag" width="256" height="256" aria-label="${LABELS[r.variant]}: imagined rollout"></canvas><figcaption>imagined${r.mode === "mpc" ? " (first plan)" : ""}</figcaption></figure>
        </div>
        <canvas class="strip" width="${r.imaginedCount * 48}" height="48" aria-hidden="true"></canvas>
        <p class="verdict ${r.success ? "ok" : "bad"}">${r.success ? "✔ Reached the goal" : "✘ Missed the goal"}
          <small>final distance ${fmt(r.finalDistance)}${r.mode === "mpc" ? `, ${r.replans} replans${r.cold ? " (cold starts)" : ""}` : ""}, ${r.stateLen ? (r.path.length / 2 - 1) : 0} steps</small></p>`;
      box.append(card);
      const strip = card.querySelector(".strip").getContext("2d");
      r.imaginedBitmaps.forEach((b, k) => strip.drawImage(b, k * 48, 0, 48, 48));
      r.card = card;
    }
    const legend = this.$(".legend");
    legend.hidden = !this.s.results.length;
    legend.innerHTML =
      this.s.results.map((r) => `<span style="color:${COLORS[r.variant]}">━ ${LABELS[r.variant]}: executed</span>`).join(" ") +
      ` <span>╌ the plan at the slider's iteration</span> <span>★ goal</span> <span>◯ S start</span>`;
    const n = this.length();
    const f = this.$("[name=frame]");
    f.max = String(n);
    f.value = String(Math.min(this.s.t, n));
    for (const name of ["replay", "back", "play", "fwd", "frame", "speed"]) this.$(`[name=${name}]`).disabled = !this.s.results.length;
    this.drawFrame();
  }

  drawFrame() {
    const t = Math.max(0, Math.min(this.s.t, this.length()));
    this.$("[name=frame]").value = String(t);
    this.$(".ftext").textContent = this.s.results.length ? `step ${Math.round(t)} / ${this.length()}` : "no plan yet";
    for (const r of this.s.results) {
      const steps = r.path.length / 2 - 1;
      const tt = Math.min(Math.floor(t), steps);
      const k = Math.max(0, r.frameIndex.findLastIndex((i) => i <= tt));
      const sim = r.card.querySelector(".sim").getContext("2d");
      const fs = r.frameSize;
      if (!r.frameBitmaps) r.frameBitmaps = [];
      if (!r.frameBitmaps[k]) r.frameBitmaps[k] = bitmapOf(r.frames.subarray(k * fs * fs * 4), fs);
      sim.imageSmoothingEnabled = true;
      sim.drawImage(r.frameBitmaps[k], 0, 0, 256, 256);
      const [gx, gy] = this.toCanvas(this.s.goal[0], this.s.goal[1], 256);
      star(sim, gx, gy, 8);
      this.polyline(sim, r.path, COLORS[r.variant], 2.5, [], tt, 256);
      const fsk = Math.max(1, Math.round(steps / Math.max(1, r.imaginedCount - 1)));
      const j = Math.min(r.imaginedCount - 1, Math.floor(tt / (r.mode === "mpc" ? (r.frameskip || 5) : fsk)));
      const im = r.card.querySelector(".imag").getContext("2d");
      im.imageSmoothingEnabled = true;
      im.drawImage(r.imaginedBitmaps[j], 0, 0, 256, 256);
      im.fillStyle = "rgba(0,0,0,.55)";
      im.fillRect(0, 232, 256, 24);
      im.fillStyle = "#fff";
      im.font = "12px system-ui, sans-serif";
      im.fillText(`predicted frame ${j} / ${r.imaginedCount - 1}`, 8, 249);
    }
  }

  play() {
    if (!this.s.results.length) return;
    if (this.s.t >= this.length()) this.s.t = 0;
    this.s.playing = true;
    this.$("[name=play]").textContent = "❚❚ Pause";
    let last = null;
    const tick = (now) => {
      if (!this.s.playing) return;
      const speed = Number(this.$("[name=speed]").value);
      const dt = last == null ? 0 : Math.max(0, now - last); // rAF times can precede performance.now()
      this.s.t = Math.min(this.length(), this.s.t + (dt / 1000) * STEPS_PER_SECOND * speed);
      last = now;
      this.drawFrame();
      if (this.s.t >= this.length()) this.stop();
      else this.raf = requestAnimationFrame(tick);
    };
    this.raf = requestAnimationFrame(tick);
  }
  stop() {
    this.s.playing = false;
    cancelAnimationFrame(this.raf);
    this.$("[name=play]").textContent = "▶ Play";
  }
  stepBy(d) {
    this.stop();
    this.s.t = Math.max(0, Math.min(this.length(), Math.round(this.s.t) + d));
    this.drawFrame();
  }

  // ── Heatmaps ──

  /**
   * Heatmaps are background work: they wait while a plan runs, and go one model per worker
   * request so a Plan pressed meanwhile waits for one map at most.
   */
  async updateHeatmaps() {
    if (this.$(".heat").hidden || !this.s.goal) return;
    if (this.s.busy) {
      this.heatPending = true;
      return;
    }
    this.heatPending = false;
    const seq = ++this.heatSeq;
    const env = this.s.env;
    const goal = this.s.goal;
    const variants = ["straight", "plain"].filter((v) => this.s.loaded[v]);
    try {
      const heat = { grid: this.s.info.grid, maps: {}, rho: {}, ms: {} };
      if (variants.length) {
        const heatmaps = [];
        let unavailable, distances, grid;
        for (const v of variants) {
          if (this.s.busy) {
            this.heatPending = true; // a plan jumped the queue; start over after it
            return;
          }
          const out = await this.client.call("heatmap", { env, variants: [v], goal });
          if (seq !== this.heatSeq) return;
          heatmaps.push(...out.heatmaps);
          ({ unavailable, distances, grid } = out);
          if (unavailable) break;
        }
        if (unavailable) {
          heat.maps.geodesic = distances;
          heat.width = grid.width;
          heat.height = grid.height;
          heat.note = `Latent maps unavailable: ${unavailable}.`;
        }
        for (const h of heatmaps) {
          heat.maps[h.variant] = h.latent;
          heat.rho[h.variant] = h.spearman;
          heat.rho.position = h.positionSpearman;
          heat.ms[h.variant] = h.ms;
          heat.maps.geodesic = h.geodesic;
          heat.width = h.width;
          heat.height = h.height;
          if (h.snapped) heat.note = `The goal's own cell touches a wall: the maps use the nearest free cell, (${fmt(h.snapped[0])}, ${fmt(h.snapped[1])}).`;
        }
      } else {
        const g = await this.client.call("geodesic", { env, goal });
        heat.maps.geodesic = g.distances;
        heat.width = g.grid.width;
        heat.height = g.grid.height;
      }
      if (seq !== this.heatSeq || env !== this.s.env) return;
      this.s.heat = heat;
      this.drawHeatmaps();
      this.$(".hover").textContent = heat.note ?? "Hover a cell to read the three distances.";
      const ms = Object.values(heat.ms);
      this.dataset.heatmapMs = ms.length ? String(Math.max(...ms)) : "";
      this.dataset.heatmaps = String(Number(this.dataset.heatmaps || 0) + 1); // maps drawn so far
    } catch (err) {
      if (seq !== this.heatSeq || env !== this.s.env) return;
      this.clearHeatmaps(`No heatmap for this goal: ${err.message}`);
    }
  }

  /** Blanks the three maps (a new scene, or a goal without a map) with a note under them. */
  clearHeatmaps(note, label = "") {
    this.s.heat = null;
    for (const fig of this.root.querySelectorAll(".heat figure")) {
      const canvas = fig.querySelector("canvas");
      canvas.width = canvas.height = 240;
      const ctx = canvas.getContext("2d");
      ctx.fillStyle = "#eee";
      ctx.fillRect(0, 0, 240, 240);
      ctx.fillStyle = "#666";
      ctx.font = "13px system-ui, sans-serif";
      if (label) ctx.fillText(label, 120 - ctx.measureText(label).width / 2, 124);
      delete fig.dataset.drawn;
      if (fig.dataset.kind !== "geodesic") fig.querySelector(".rho").textContent = "";
      else fig.querySelector(".ref").textContent = "";
    }
    this.$(".hover").textContent = note;
  }

  drawHeatmaps() {
    const h = this.s.heat;
    if (!h) return;
    for (const fig of this.root.querySelectorAll(".heat figure")) {
      const kind = fig.dataset.kind;
      const data = h.maps[kind];
      const canvas = fig.querySelector("canvas");
      const ctx = canvas.getContext("2d");
      canvas.width = canvas.height = 240;
      const rho = fig.querySelector(".rho");
      if (!data) {
        ctx.fillStyle = "#eee";
        ctx.fillRect(0, 0, 240, 240);
        ctx.fillStyle = "#666";
        ctx.font = "13px system-ui, sans-serif";
        ctx.fillText(h.note ? "latent map unavailable" : "model not available", 50, 120);
        if (kind !== "geodesic") rho.textContent = "";
        continue;
      }
      let max = 0;
      for (const v of data) if (Number.isFinite(v) && v > max) max = v;
      ctx.imageSmoothingEnabled = false;
      ctx.drawImage(gridCanvas(data, h.width, h.height, (v) => (max > 0 ? v / max : 0), [150, 150, 150]), 0, 0, 240, 240);
      const g = h.grid;
      const gx = ((this.s.goal[0] - g.x0) / (g.cell * h.width)) * 240;
      const gy = ((this.s.goal[1] - g.y0) / (g.cell * h.height)) * 240;
      star(ctx, gx, gy, 9);
      if (kind !== "geodesic") rho.textContent = `ρ = ${fmt(h.rho[kind])}`;
      else fig.querySelector(".ref").textContent = Number.isFinite(h.rho.position) ? `· straight line ρ = ${fmt(h.rho.position)}` : "";
      fig.dataset.drawn = "true";
    }
  }

  hoverHeat(ev) {
    const h = this.s.heat;
    if (!h) return;
    const r = ev.target.getBoundingClientRect();
    const i = Math.floor(((ev.clientX - r.left) / r.width) * h.width);
    const j = Math.floor(((ev.clientY - r.top) / r.height) * h.height);
    if (i < 0 || j < 0 || i >= h.width || j >= h.height) return;
    const k = j * h.width + i;
    const g = h.grid;
    const [x, y] = [g.x0 + (i + 0.5) * g.cell, g.y0 + (j + 0.5) * g.cell];
    const val = (kind) => (h.maps[kind] ? (Number.isFinite(h.maps[kind][k]) ? fmt(h.maps[kind][k]) : "wall") : "–");
    this.$(".hover").textContent = `cell (${fmt(x)}, ${fmt(y)}): straightened ${val("straight")} · unstraightened ${val("plain")} · geodesic ${val("geodesic")}`;
  }

  // ── Plots ──

  drawPlots() {
    if (this.$(".plots").hidden) return;
    const rs = this.s.results;
    const lossC = this.$(".loss canvas");
    const widthOf = (sel) => Math.max(220, Math.min(560, (this.$(sel).clientWidth || 420) - 18));
    let w = widthOf(".loss");
    const ctx = fitCanvas(lossC, w, 200);
    const maxIter = Math.max(0, ...rs.map((r) => r.losses.length));
    lineChart(ctx, w, 200, rs.map((r) => ({ label: LABELS[r.variant], color: COLORS[r.variant], values: r.losses })), {
      marker: this.s.iter,
      xLabel: "iteration",
      yLabel: "cost",
    });
    const it = this.$("[name=iter]");
    it.max = String(Math.max(0, maxIter - 1));
    it.disabled = !maxIter;
    this.$(".itext").textContent =
      this.s.iter == null ? "final" : `${this.s.iter}: ` + rs.map((r) => `${LABELS[r.variant]} ${fmt(r.losses[Math.min(this.s.iter, r.losses.length - 1)])}`).join(", ");
    w = widthOf(".times");
    const tc = this.$(".times canvas");
    const tctx = fitCanvas(tc, w, 70);
    if (rs.length)
      barChart(tctx, w, 70, rs.map((r) => ({ label: LABELS[r.variant], color: COLORS[r.variant], value: r.planMs, text: `${fmt(r.planMs)} ms${r.mpcMs != null ? ` (+ MPC ${fmt(r.mpcMs)} ms)` : ""}` })));
    else tctx.fillText("no plan yet", 8, 30);
    w = widthOf(".pca");
    const pc = this.$(".pca canvas");
    const pctx = fitCanvas(pc, w, 180);
    const pw = rs.length ? w / rs.length : w;
    rs.forEach((r, i) => {
      if (!r.pca) return;
      pctx.save();
      pctx.translate(i * pw, 0);
      pathPlot(pctx, pw, 180, r.pca.points, COLORS[r.variant], [LABELS[r.variant], `PC1 ${Math.round(100 * r.pca.explained[0])}%, PC2 ${Math.round(100 * r.pca.explained[1])}% of variance`]);
      pctx.restore();
    });
    if (!rs.length) pctx.fillText("no plan yet", 8, 30);
    this.$(".pcatext").textContent = rs.length && rs.every((r) => r.pca)
      ? "Mean cosine of successive latent velocities: " + rs.map((r) => `${LABELS[r.variant]} ${fmt(r.pca.meanCosine)}`).join(", ") + " (1 = perfectly straight)."
      : "";
    const cond = rs.filter((r) => r.conditioning && Number.isFinite(r.conditioning.condition));
    this.$(".cond").hidden = !cond.length;
    if (cond.length) {
      w = widthOf(".cond");
      const cctx = fitCanvas(this.$(".cond canvas"), w, 70);
      barChart(cctx, w, 70, cond.map((r) => ({ label: LABELS[r.variant], color: COLORS[r.variant], value: Math.log10(Math.max(1, r.conditioning.condition)), text: `κ = ${fmt(r.conditioning.condition)}` })));
    }
    this.drawLandscape();
  }

  // ── Action-space loss landscape (on request; rows computed a few at a time) ──

  /** Whether the landscape on show was computed for the current env, start and goal. */
  landscapeCurrent() {
    const l = this.s.land;
    const same = (a, b) => a && b && a.length === b.length && a.every((v, i) => v === b[i]);
    return !!l && l.env === this.s.env && same(l.start, this.s.start) && same(l.goal, this.s.goal);
  }

  async computeLandscape() {
    const variants = this.variants().filter((v) => this.s.loaded[v]);
    if (!variants.length || !this.s.start || !this.s.goal) {
      this.error(new Error("Cannot compute the landscape: load a model and place a start and a goal first."));
      return;
    }
    const seq = ++this.landSeq;
    const { env, start, goal } = this.s;
    const num = (n) => Number(this.$(`[name=${n}]`).value);
    const options = { horizon: num("horizon"), steps: num("steps"), lr: num("lr") };
    const land = { env, start: Array.from(start), goal: Array.from(goal), side: LAND_SIDE, low: null, high: null, maps: {}, pictures: {}, ms: {}, done: false };
    this.s.land = land;
    const bar = this.$(".lprog");
    const total = variants.length * LAND_SIDE;
    let rows = 0;
    bar.hidden = false;
    bar.value = 0;
    this.$("[name=landscape]").disabled = true;
    this.dataset.landscape = "computing";
    this.clearError();
    try {
      for (const variant of variants) {
        const values = new Float32Array(LAND_SIDE * LAND_SIDE).fill(NaN);
        land.maps[variant] = values;
        land.ms[variant] = 0;
        for (let r0 = 0; r0 < LAND_SIDE; r0 += LAND_ROWS) {
          const rowEnd = Math.min(LAND_SIDE, r0 + LAND_ROWS);
          const out = await this.client.call("landscape", { env, variant, start, goal, side: LAND_SIDE, rowStart: r0, rowEnd, options });
          if (seq !== this.landSeq) return; // superseded by a newer request or an env switch
          if (!this.landscapeCurrent()) {
            this.$(".ltext").textContent = "Stopped: the start or goal moved (press again for the new pair).";
            this.dataset.landscape = "stale";
            return;
          }
          values.set(out.values, r0 * LAND_SIDE);
          land.pictures[variant] = landscapePicture(values, LAND_SIDE);
          land.low = out.low;
          land.high = out.high;
          land.ms[variant] += out.ms;
          rows += rowEnd - r0;
          bar.value = rows / total;
          this.$(".ltext").textContent = `${LABELS[variant]}: ${rows % LAND_SIDE || LAND_SIDE} / ${LAND_SIDE} rows`;
          this.drawLandscape();
        }
      }
      land.done = true;
      this.$(".ltext").textContent = "Computed in " + variants.map((v) => `${LABELS[v]} ${fmt(land.ms[v] / 1000)} s`).join(", ") + ".";
      this.dataset.landscape = "done";
    } catch (err) {
      if (seq !== this.landSeq) return;
      this.dataset.landscape = "error";
      this.$(".ltext").textContent = "";
      this.error(new Error(`Landscape failed: ${err.message}`));
    } finally {
      if (seq === this.landSeq) {
        bar.hidden = true;
        this.$("[name=landscape]").disabled = false;
      }
      this.drawLandscape();
    }
  }

  drawLandscape() {
    const box = this.$(".lpanels");
    const l = this.s.land;
    if (!l || l.env !== this.s.env) {
      box.innerHTML = "";
      return;
    }
    const variants = Object.keys(l.maps);
    if (box.dataset.key !== variants.join()) {
      box.dataset.key = variants.join();
      box.innerHTML = variants
        .map((v) => `<figure data-kind="${v}"><canvas width="180" height="180" aria-label="${LABELS[v]} model: loss landscape"></canvas><figcaption><b style="color:${COLORS[v]}">${LABELS[v]}</b> <span class="lrange"></span></figcaption></figure>`)
        .join("");
    }
    const current = this.landscapeCurrent();
    for (const v of variants) {
      const fig = box.querySelector(`[data-kind=${v}]`);
      if (!l.pictures[v]) continue; // its first rows are still on their way
      const values = l.maps[v];
      const { canvas, lo, hi } = l.pictures[v];
      const ctx = fig.querySelector("canvas").getContext("2d");
      ctx.imageSmoothingEnabled = false;
      ctx.clearRect(0, 0, 180, 180);
      ctx.globalAlpha = current ? 1 : 0.4;
      ctx.drawImage(canvas, 0, 0, 180, 180);
      ctx.globalAlpha = 1;
      const r = this.s.results.find((x) => x.variant === v && x.planner === "gd");
      if (current && r && l.low && r.actions.length >= 2 * r.frameskip) {
        const mean = [0, 1].map((k) => {
          let sum = 0;
          for (let t = 0; t < r.frameskip; t++) sum += r.actions[2 * t + k];
          return sum / r.frameskip;
        });
        star(ctx, ((mean[0] - l.low[0]) / (l.high[0] - l.low[0])) * 180, ((mean[1] - l.low[1]) / (l.high[1] - l.low[1])) * 180, 8);
      }
      fig.querySelector(".lrange").textContent = Number.isFinite(lo) ? `cost ${fmt(lo)} – ${fmt(hi)}${current ? "" : " (for an earlier start/goal)"}` : "";
      fig.dataset.drawn = String(values.every(Number.isFinite));
    }
  }

  // ── Events and keyboard ──

  bind() {
    const on = (sel, ev, fn) => this.$(sel).addEventListener(ev, fn);
    on("[name=env]", "change", (e) => this.setEnv(e.target.value));
    on("[name=mode-start]", "click", () => (this.setMode("start"), this.drawEditor()));
    on("[name=mode-goal]", "click", () => (this.setMode("goal"), this.drawEditor()));
    on("[name=random]", "click", () => this.randomPair());
    on(".err", "click", () => this.clearError());
    on("[name=plan]", "click", () => this.plan());
    on("[name=landscape]", "click", () => this.computeLandscape());
    on("[name=models]", "change", () => this.setBusy(this.s.busy));
    on("[name=replay]", "click", () => ((this.s.t = 0), this.play()));
    on("[name=play]", "click", () => (this.s.playing ? this.stop() : this.play()));
    on("[name=back]", "click", () => this.stepBy(-1));
    on("[name=fwd]", "click", () => this.stepBy(1));
    on("[name=frame]", "input", (e) => (this.stop(), (this.s.t = Number(e.target.value)), this.drawFrame()));
    on("[name=iter]", "input", (e) => ((this.s.iter = Number(e.target.value)), this.drawPlots(), this.drawEditor()));
    on("[name=door]", "change", (e) => {
      const d = Number(e.target.value);
      this.commit({ start: [...this.s.start.slice(0, 2), d], goal: [...this.s.goal.slice(0, 2), d] });
    });
    on("[name=angle]", "input", (e) => {
      const which = this.s.mode;
      this.rotate(((Number(e.target.value) * Math.PI) / 180) - this.s[which][4]);
    });
    const canvas = this.$("canvas.env");
    canvas.addEventListener("pointerdown", (e) => this.pointerDown(e));
    canvas.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    canvas.addEventListener("keydown", (e) => this.keyOnCanvas(e));
    for (const c of this.root.querySelectorAll(".heat canvas")) c.addEventListener("pointermove", (e) => this.hoverHeat(e));
    this.$(".colorbar canvas").getContext("2d").putImageData(
      (() => {
        const img = new ImageData(256, 12);
        for (let i = 0; i < 256; i++) for (let j = 0; j < 12; j++) img.data.set([...viridis(i / 255), 255], 4 * (j * 256 + i));
        return img;
      })(),
      0,
      0,
    );
    this.addEventListener("keydown", (e) => {
      const tag = e.composedPath()[0]?.tagName;
      if (["INPUT", "SELECT", "TEXTAREA"].includes(tag) || e.ctrlKey || e.metaKey || e.altKey) return;
      const key = e.key.toLowerCase();
      const act = {
        s: () => (this.setMode("start"), this.drawEditor()),
        g: () => (this.setMode("goal"), this.drawEditor()),
        r: () => this.randomPair(),
        p: () => this.plan(),
        l: () => this.computeLandscape(),
        ",": () => this.stepBy(-1),
        ".": () => this.stepBy(1),
        home: () => ((this.s.t = 0), this.play()),
        "[": () => this.s.env === "pusht" && this.rotate(-0.08),
        "]": () => this.s.env === "pusht" && this.rotate(0.08),
      }[key];
      if (key === " " && tag !== "BUTTON" && tag !== "CANVAS") {
        e.preventDefault();
        this.s.playing ? this.stop() : this.play();
      } else if (act) {
        e.preventDefault();
        act();
      }
    });
    new ResizeObserver(() => this.drawPlots()).observe(this.$(".plots"));
  }

  // ── For tests and embedders ──

  /** Resource timings of the page and the worker (bytes and durations), and wasm memory. */
  async perfSummary() {
    const page = performance.getEntriesByType("resource").map((r) => ({
      name: r.name,
      transferSize: r.transferSize,
      encodedBodySize: r.encodedBodySize,
      start: r.startTime,
      end: r.responseEnd,
    }));
    const nav = performance.getEntriesByType("navigation")[0];
    const w = await this.client.call("perf", { timeOrigin: performance.timeOrigin });
    const all = [...(nav ? [{ name: nav.name, transferSize: nav.transferSize, encodedBodySize: nav.encodedBodySize }] : []), ...page, ...w.resources];
    return {
      bytes: all.reduce((s, r) => s + (r.transferSize || 0), 0),
      bodyBytes: all.reduce((s, r) => s + (r.encodedBodySize || 0), 0),
      resources: all,
      wasmMemoryBytes: w.memoryBytes,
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
}

if (!customElements.get("straightedge-demo")) customElements.define("straightedge-demo", StraightedgeDemo);
