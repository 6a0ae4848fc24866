// The heatmaps: distance to the goal from every cell, in each model's latent space and along
// the shortest path (the geodesic), with Spearman ρ, a colour bar and a readout on hover. They
// are background work, computed by a helper worker (demo/worker-pool.js), so a plan never waits
// behind one; they do not start while a plan runs (the two would share the cores), one model per
// request.
import { fmt, gridCanvas, star, viridis } from "../plots.js";
import { VARIANTS } from "../worker-protocol.js";
import { LABELS } from "./labels.js";

/** Side of each map's canvas (px). */
const MAP = 240;
const HOVER_HINT = "Hover a cell to read the three distances.";
/** How long the maps wait after a plan before they start (a new plan would share the cores with them). */
const AFTER_PLAN_MS = 300;

export class Heatmaps {
  /**
   * `root` is the panel's section; `store` the demo's (its `env`, `goal`, `loaded`, `busy`,
   * `info`); `services` what the panel asks of the page: `helpers()` (the helper workers),
   * `heldOutRho(env)`, `mark(key, value)` and `count(key)` (the element's data attributes).
   */
  constructor(root, store, services) {
    this.services = services;
    this.s = store.state;
    this.panel = root;
    this.$ = (sel) => root.querySelector(sel);
    this.figures = [...this.panel.querySelectorAll("figure")];
    this.heat = null; // the maps on show: { grid, width, height, maps: { kind: values }, rho, ms }
    /** The env's mean ρ over its held-out goals (RESULTS.md's: `services.heldOutRho`), once known. */
    this.means = null;
    this.seq = 0;
    this.pending = false; // a goal changed while a plan ran: update after it
  }

  bind() {
    // Every canvas of the panel, the colour bar's too (as the page always had it).
    for (const c of this.panel.querySelectorAll("canvas")) c.addEventListener("pointermove", (e) => this.hover(e));
    const img = new ImageData(256, 12);
    for (let i = 0; i < 256; i++) for (let j = 0; j < 12; j++) img.data.set([...viridis(i / 255), 255], 4 * (j * 256 + i));
    this.$(".colorbar canvas").getContext("2d").putImageData(img, 0, 0);
  }

  /** A new env: drops maps still on their way and blanks the panels. */
  reset() {
    this.seq++;
    this.clear("The maps appear once the models are loaded.", "computing…");
  }

  /**
   * After the models loaded: the first maps of a scene encode the whole grid (about a second per
   * model), so a Plan pressed right after loading goes first.
   */
  schedule(haveModels) {
    clearTimeout(this.timer);
    this.pending = true;
    if (haveModels) this.$(".hover").textContent = "Computing the distance maps (the first map of a scene encodes every cell)…";
    this.timer = setTimeout(() => this.pending && this.update(), 500);
  }

  /**
   * After a plan: updates the maps if a request for them waited for it, once the page has been
   * idle for AFTER_PLAN_MS (a visitor clicking Plan again meanwhile goes first again).
   */
  resume() {
    if (!this.pending) return;
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.pending && this.update(), AFTER_PLAN_MS);
  }

  async update() {
    const { s, services } = this;
    if (this.panel.hidden || !s.goal) return;
    if (s.busy) {
      this.pending = true;
      return;
    }
    this.pending = false;
    const seq = ++this.seq;
    const { env, goal } = s;
    const variants = VARIANTS.filter((v) => s.loaded[v]);
    const helper = (command, args) => services.helpers().call(0, env, variants, command, args);
    try {
      const heat = { grid: s.info.grid, maps: {}, rho: {}, ms: {} };
      if (variants.length) {
        const heatmaps = [];
        for (const v of variants) {
          if (s.busy) {
            this.pending = true; // a plan jumped the queue; start over after it
            return;
          }
          const out = await helper("heatmap", { env, variants: [v], goal });
          if (seq !== this.seq) return;
          heatmaps.push(...out.heatmaps);
        }
        for (const h of heatmaps) {
          heat.maps[h.variant] = h.latent;
          heat.rho[h.variant] = h.spearman;
          heat.rho.position = h.positionSpearman;
          heat.ms[h.variant] = h.ms;
          heat.maps.geodesic = h.geodesic;
          heat.width = h.width;
          heat.height = h.height;
        }
      } else {
        const g = await helper("geodesic", { env, goal });
        heat.maps.geodesic = g.distances;
        heat.width = g.grid.width;
        heat.height = g.grid.height;
      }
      if (seq !== this.seq || env !== s.env) return;
      this.heat = heat;
      this.draw();
      this.$(".hover").textContent = HOVER_HINT;
      const ms = Object.values(heat.ms);
      services.mark("heatmapMs", ms.length ? String(Math.max(...ms)) : "");
      services.count("heatmaps"); // maps drawn so far
      // The page is idle now: the landscape's helpers get the scene's models too.
      services.helpers().prepare(env, variants);
    } catch (err) {
      if (seq !== this.seq || env !== s.env) return;
      this.clear(`No heatmap for this goal: ${err.message}`);
    }
  }

  /** Blanks the three maps (a new scene, or a goal without a map) with a note under them. */
  clear(note, label = "") {
    this.heat = null;
    for (const fig of this.figures) {
      const ctx = blank(fig.querySelector("canvas"));
      if (label) ctx.fillText(label, MAP / 2 - ctx.measureText(label).width / 2, 124);
      delete fig.dataset.drawn;
      if (fig.dataset.kind !== "geodesic") fig.querySelector(".rho").textContent = "";
      else fig.querySelector(".ref").textContent = "";
    }
    this.$(".hover").textContent = note;
  }

  draw() {
    const h = this.heat;
    if (!h) return;
    const env = this.s.env;
    if (this.means?.env !== env) {
      this.means = { env, rho: null };
      this.services.heldOutRho(env).then((rho) => {
        if (this.means?.env === env && rho) {
          this.means.rho = rho;
          this.draw();
        }
      });
    }
    const goal = this.s.goal;
    for (const fig of this.figures) {
      const kind = fig.dataset.kind;
      const data = h.maps[kind];
      const canvas = fig.querySelector("canvas");
      const rho = fig.querySelector(".rho");
      if (!data) {
        blank(canvas).fillText("model not available", 50, 120);
        if (kind !== "geodesic") rho.textContent = "";
        continue;
      }
      canvas.width = canvas.height = MAP;
      const ctx = canvas.getContext("2d");
      let max = 0;
      for (const v of data) if (Number.isFinite(v) && v > max) max = v;
      ctx.imageSmoothingEnabled = false;
      ctx.drawImage(gridCanvas(data, h.width, h.height, (v) => (max > 0 ? v / max : 0), [150, 150, 150]), 0, 0, MAP, MAP);
      const g = h.grid;
      star(ctx, ((goal[0] - g.x0) / (g.cell * h.width)) * MAP, ((goal[1] - g.y0) / (g.cell * h.height)) * MAP, 9);
      // Beside this goal's ρ, the mean over the env's held-out goals: where this case sits.
      const mean = this.means?.env === this.s.env ? this.means.rho : null;
      const over = (k) => (mean && Number.isFinite(mean[k]) ? ` · mean ${fmt(mean[k])} over ${mean.goals} held-out goals` : "");
      if (kind !== "geodesic") rho.textContent = `ρ = ${fmt(h.rho[kind])}${over(kind)}`;
      else fig.querySelector(".ref").textContent = Number.isFinite(h.rho.position) ? `· straight line ρ = ${fmt(h.rho.position)}${over("position")}` : "";
      fig.dataset.drawn = "true";
    }
  }

  hover(ev) {
    const h = this.heat;
    if (!h) return;
    const r = ev.target.getBoundingClientRect();
    const i = Math.floor(((ev.clientX - r.left) / r.width) * h.width);
    const j = Math.floor(((ev.clientY - r.top) / r.height) * h.height);
    if (i < 0 || j < 0 || i >= h.width || j >= h.height) return;
    const k = j * h.width + i;
    const g = h.grid;
    const [x, y] = [g.x0 + (i + 0.5) * g.cell, g.y0 + (j + 0.5) * g.cell];
    const val = (kind) => (h.maps[kind] ? (Number.isFinite(h.maps[kind][k]) ? fmt(h.maps[kind][k]) : "wall") : "–");
    this.$(".hover").textContent = `cell (${fmt(x)}, ${fmt(y)}): ${LABELS.straight} ${val("straight")} · ${LABELS.plain} ${val("plain")} · geodesic ${val("geodesic")}`;
  }
}

/** A map's canvas cleared to grey, its context set for a caption. */
function blank(canvas) {
  canvas.width = canvas.height = MAP;
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#eee";
  ctx.fillRect(0, 0, MAP, MAP);
  ctx.fillStyle = "#666";
  ctx.font = "13px system-ui, sans-serif";
  return ctx;
}
