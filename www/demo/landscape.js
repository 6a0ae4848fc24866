// The action-space loss landscape, on request, for the current start and goal: a grid of fixed
// first actions, the rest of each plan optimised by GD with the plan's settings. Its cells go in
// shrinking blocks (one batched GD each) to the helper workers (demo/worker-pool.js), each helper
// taking the next block when it is free, so the progress bar moves, the main worker stays free
// for plans, and with two free cores a model's landscape takes half the time. Moving the start or
// goal stops it and marks the picture as belonging to the earlier pair.
import { COLORS, fmt, gridCanvas, star } from "../plots.js";
import { LABELS } from "./labels.js";

/** Landscape grid: cells per action axis. */
export const LAND_SIDE = 15;
/**
 * The smallest block of cells a helper is given. Blocks shrink as the grid is used up (each takes
 * 1 / (2 × helpers) of the cells left), so the helpers finish within a small block of each other
 * (with equal blocks, one waited up to a whole block at the end); whole rows could not be shared
 * evenly at all (15 rows between two helpers is 8 against 7). The last, small blocks cost more per
 * cell (3–4 cells: 14–18 ms a cell in wasm, against 12–13 ms for 14 or 57: docs/performance.md),
 * but they are 15 of the 225 cells.
 */
const LAND_MIN_BLOCK = 4;
/** Side of each model's picture (px). */
const PICTURE = 180;

/** The grid's cells `0..side²` in blocks for `helpers` helpers, shrinking: [start, end) each. */
function cellBlocks(side, helpers) {
  const cells = side * side;
  const blocks = [];
  for (let a = 0; a < cells; ) {
    const b = Math.min(cells, a + Math.max(LAND_MIN_BLOCK, Math.ceil((cells - a) / (2 * helpers))));
    blocks.push([a, b]);
    a = b;
  }
  return blocks;
}

export class Landscape {
  /**
   * `root` is the landscape's figure; `store` the demo's (its `env`, `start`, `goal`, `loaded`,
   * `results`); `services` what it asks of the page: `helpers()`, `variants()` (the models shown),
   * `loadedVariants()`, `plannerOptions()`, `error(err)`, `clearError()` and `mark(key, value)`
   * (the element's data attributes).
   */
  constructor(root, store, services) {
    this.services = services;
    this.s = store.state;
    this.$ = (sel) => root.querySelector(sel);
    this.box = this.$(".lpanels");
    this.bar = this.$(".lprog");
    this.button = this.$("[name=landscape]");
    this.land = null; // { env, start, goal, side, low, high, maps: { variant: Float32Array }, pictures, ms (wall), wasmMs (summed over helpers), done }
    this.seq = 0;
  }

  bind() {
    this.button.addEventListener("click", () => this.compute());
  }

  /** A new env: stops a landscape in progress and drops the one on show. */
  reset() {
    this.seq++;
    this.land = null;
    this.bar.hidden = true;
    this.$(".ltext").textContent = "";
    this.button.disabled = false;
  }

  /** Whether the landscape on show was computed for the current env, start and goal. */
  current() {
    const l = this.land;
    const { env, start, goal } = this.s;
    const same = (a, b) => a && b && a.length === b.length && a.every((v, i) => v === b[i]);
    return !!l && l.env === env && same(l.start, start) && same(l.goal, goal);
  }

  async compute() {
    const { services: page, s, bar } = this;
    const text = this.$(".ltext");
    const variants = page.variants().filter((v) => s.loaded[v]);
    if (!variants.length || !s.start || !s.goal) {
      page.error(new Error("Cannot compute the landscape: load a model and place a start and a goal first."));
      return;
    }
    const seq = ++this.seq;
    const { env, start, goal } = s;
    const { horizon, steps, lr } = page.plannerOptions();
    const options = { horizon, steps, lr };
    const land = { env, start: Array.from(start), goal: Array.from(goal), side: LAND_SIDE, low: null, high: null, maps: {}, pictures: {}, ms: {}, wasmMs: {}, done: false };
    this.land = land;
    const cells = LAND_SIDE * LAND_SIDE;
    const blocks = cellBlocks(LAND_SIDE, page.helpers().size);
    let done = 0;
    bar.hidden = false;
    bar.value = 0;
    this.button.disabled = true;
    page.mark("landscape", "computing");
    page.clearError();
    const loaded = page.loadedVariants();
    const gone = () => seq !== this.seq || !this.current();
    try {
      for (const variant of variants) {
        const values = new Float32Array(LAND_SIDE * LAND_SIDE).fill(NaN);
        land.maps[variant] = values;
        land.ms[variant] = 0;
        land.wasmMs[variant] = 0;
        const t0 = performance.now();
        // The helpers take the blocks in turn, each the next one left as soon as it is free (one
        // that is busy with a heatmap takes fewer); all run at once.
        let next = 0;
        await Promise.all(
          Array.from({ length: page.helpers().size }, async (_, i) => {
            while (next < blocks.length && !gone()) {
              const [cellStart, cellEnd] = blocks[next++];
              const out = await page.helpers().call(i, env, loaded, "landscape", { env, variant, start, goal, side: LAND_SIDE, cellStart, cellEnd, options });
              if (gone()) return; // superseded, an env switch, or the start or goal moved
              values.set(out.values, cellStart);
              land.pictures[variant] = picture(values, LAND_SIDE);
              land.low = out.low;
              land.high = out.high;
              land.wasmMs[variant] += out.ms;
              done += cellEnd - cellStart;
              bar.value = done / (variants.length * cells);
              text.textContent = `${LABELS[variant]}: ${done % cells || cells} / ${cells} cells`;
              this.draw();
            }
          }),
        );
        if (seq !== this.seq) return;
        if (!this.current()) {
          text.textContent = "Stopped: the start or goal moved (press again for the new pair).";
          page.mark("landscape", "stale");
          return;
        }
        land.ms[variant] = performance.now() - t0;
        // The whole landscape of one model, request to last cell (docs/performance.md).
        performance.measure("straightedge.landscape", { start: t0, end: performance.now(), detail: { variant, side: LAND_SIDE, helpers: page.helpers().size, wasmMs: land.wasmMs[variant] } });
      }
      land.done = true;
      text.textContent = "Computed in " + variants.map((v) => `${LABELS[v]} ${fmt(land.ms[v] / 1000)} s`).join(", ") + ".";
      page.mark("landscape", "done");
    } catch (err) {
      if (seq !== this.seq) return;
      page.mark("landscape", "error");
      text.textContent = "";
      page.error(new Error(`Landscape failed: ${err.message}`));
    } finally {
      if (seq === this.seq) {
        bar.hidden = true;
        this.button.disabled = false;
      }
      this.draw();
    }
  }

  draw() {
    const { box, s } = this;
    const l = this.land;
    if (!l || l.env !== s.env) {
      box.innerHTML = "";
      return;
    }
    const variants = Object.keys(l.maps);
    if (box.dataset.key !== variants.join()) {
      box.dataset.key = variants.join();
      box.innerHTML = variants
        .map((v) => `<figure data-kind="${v}"><canvas width="${PICTURE}" height="${PICTURE}" aria-label="${LABELS[v]} model: loss landscape"></canvas><figcaption><b style="color:${COLORS[v]}">${LABELS[v]}</b> <span class="lrange"></span></figcaption></figure>`)
        .join("");
    }
    const current = this.current();
    for (const v of variants) {
      const fig = box.querySelector(`[data-kind=${v}]`);
      if (!l.pictures[v]) continue; // its first cells are still on their way
      const values = l.maps[v];
      const { canvas, lo, hi } = l.pictures[v];
      const ctx = fig.querySelector("canvas").getContext("2d");
      ctx.imageSmoothingEnabled = false;
      ctx.clearRect(0, 0, PICTURE, PICTURE);
      ctx.globalAlpha = current ? 1 : 0.4;
      ctx.drawImage(canvas, 0, 0, PICTURE, PICTURE);
      ctx.globalAlpha = 1;
      // ☆: the mean first action (over its chunk) of the model's last GD plan.
      const r = s.results.find((x) => x.variant === v && x.planner === "gd");
      if (current && r && l.low && r.actions.length >= 2 * r.frameskip) {
        const mean = [0, 1].map((k) => {
          let sum = 0;
          for (let t = 0; t < r.frameskip; t++) sum += r.actions[2 * t + k];
          return sum / r.frameskip;
        });
        star(ctx, ((mean[0] - l.low[0]) / (l.high[0] - l.low[0])) * PICTURE, ((mean[1] - l.low[1]) / (l.high[1] - l.low[1])) * PICTURE, 8);
      }
      fig.querySelector(".lrange").textContent = Number.isFinite(lo) ? `cost ${fmt(lo)} – ${fmt(hi)}${current ? "" : " (for an earlier start/goal)"}` : "";
      fig.dataset.drawn = String(values.every(Number.isFinite));
    }
  }
}

/** The cells of a landscape as a picture, each model on its own scale (low → dark). */
function picture(values, side) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const x of values) if (Number.isFinite(x)) (lo = Math.min(lo, x)), (hi = Math.max(hi, x));
  return { canvas: gridCanvas(values, side, side, (x) => (hi > lo ? (x - lo) / (hi - lo) : 0), [235, 235, 235]), lo, hi };
}
