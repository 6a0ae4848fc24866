// The editor: the environment canvas where the start and the goal are placed (click, touch,
// arrow keys), Wall's door dragged and PushT's T moved and rotated. Every edit is checked by the
// simulator in the worker before it is kept; a refused one is shown and undone.
import { COLORS, fmt, rgbaCanvas, star } from "../plots.js";
import { OPENING_RULE, drawPath, handlePos, insideT, toCanvas, toWorld, view, wallGeometry } from "./envs.js";

/** The editor canvas's backing size (px). */
export const EDITOR_SIZE = 512;
/** PushT: the T's turn per wheel step or `[` / `]` key (radians). */
export const ROTATE_STEP = 0.08;

export class Editor {
  /** `demo` is the element: its state `s`, `$`, `client`, messages and the other parts. */
  constructor(demo) {
    this.demo = demo;
    this.s = demo.s;
    this.canvas = demo.$("canvas.env");
    this.images = { start: null, goal: null };
    this.renderSeq = 0;
    /** While a burst of rotation steps waits for its check: the state before it. */
    this.rotBase = null;
    /** The edit in flight (a plan waits for it). */
    this.pendingEdit = null;
  }

  bind() {
    const $ = this.demo.$;
    $("[name=mode-start]").addEventListener("click", () => this.setMode("start"));
    $("[name=mode-goal]").addEventListener("click", () => this.setMode("goal"));
    $("[name=random]").addEventListener("click", () => this.randomPair());
    $("[name=door]").addEventListener("change", (e) => {
      const d = Number(e.target.value);
      this.commit({ start: [...this.s.start.slice(0, 2), d], goal: [...this.s.goal.slice(0, 2), d] });
    });
    $("[name=angle]").addEventListener("input", (e) => this.rotate((Number(e.target.value) * Math.PI) / 180 - this.s[this.s.mode][4]));
    this.canvas.addEventListener("pointerdown", (e) => this.pointerDown(e));
    this.canvas.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    this.canvas.addEventListener("keydown", (e) => this.keyOnCanvas(e));
  }

  /** The controls and the hint of a new env (its start and goal are in `s`). */
  showEnv(name) {
    const $ = this.demo.$;
    $(".door").hidden = name !== "wall";
    if (name === "wall") Object.assign($("[name=door]"), { min: wallGeometry().lo, max: wallGeometry().hi });
    $(".angle").hidden = name !== "pusht";
    $(".hint").textContent = {
      wall: "Click to place; drag the door in the wall up or down (or use the slider).",
      pusht: "Click to place the pusher; drag the T to move it, the round handle or the mouse wheel to rotate it (keys: Alt+arrows move it, [ and ] rotate).",
    }[name] ?? "Click to place the agent. Arrow keys move the selected marker.";
    $(".hint").append(" ", OPENING_RULE);
    this.syncSliders();
  }

  /** What a click places: "start" or "goal". */
  setMode(mode) {
    this.s.mode = mode;
    const $ = this.demo.$;
    $("[name=mode-start]").setAttribute("aria-pressed", String(mode === "start"));
    $("[name=mode-goal]").setAttribute("aria-pressed", String(mode === "goal"));
    $(".which").textContent = mode;
    this.syncSliders();
    this.draw();
  }

  syncSliders() {
    const s = this.s;
    if (!s.start) return;
    if (s.env === "wall") this.demo.$("[name=door]").value = s.start[2];
    if (s.env === "pusht") this.demo.$("[name=angle]").value = Math.round((s[s.mode][4] * 180) / Math.PI);
  }

  // ── Edits, each checked by the worker ──

  /** Accepts `states` ({ start?, goal? }) if the simulator accepts every one; else shows why. */
  async commit(states, opts = {}) {
    // Plan waits for an edit in flight (its checks are round trips to the worker), so a plan
    // pressed right after an edit plans for the edited pair instead of being overtaken by it.
    const edit = this.commitNow(states, opts);
    this.pendingEdit = edit.catch(() => {});
    return edit;
  }

  async commitNow(states, { quiet = false } = {}) {
    const demo = this.demo;
    if (!this.editable()) {
      await this.refresh();
      return false;
    }
    const env = this.s.env;
    try {
      const checked = {};
      for (const [k, st] of Object.entries(states)) checked[k] = Array.from((await demo.client.call("check", { env, state: st })).state);
      if (this.s.env !== env || this.s.busy) return false;
      Object.assign(this.s, checked);
      if (!quiet) demo.clearError();
      demo.invalidateResults();
      this.syncSliders();
      await this.refresh();
      if ("goal" in checked || env === "wall" || env === "pusht") demo.heatmaps.update();
      return true;
    } catch (err) {
      demo.error(new Error(`Refused: ${err.message}`));
      await this.refresh();
      return false;
    }
  }

  /** Edits wait for a running plan (its start and goal must stay what it plans for). */
  editable() {
    if (this.s.busy) this.demo.message("Planning… start and goal can be changed when it finishes.");
    return !this.s.busy;
  }

  async placeAt(x, y) {
    if (!this.editable()) return;
    const run = this.placeNow(x, y);
    this.pendingEdit = run;
    return run;
  }

  async placeNow(x, y) {
    const demo = this.demo;
    const which = this.s.mode;
    try {
      const { state } = await demo.client.call("place", { env: this.s.env, context: this.s[which], x, y });
      demo.clearError();
      await this.commit({ [which]: Array.from(state) }, { quiet: true });
      demo.message(`${which === "start" ? "Start" : "Goal"} placed at (${fmt(x)}, ${fmt(y)}).`);
    } catch (err) {
      demo.error(new Error(`Cannot put the ${which} there: ${err.message}`));
    }
  }

  async randomPair() {
    if (!this.editable()) return;
    const demo = this.demo;
    const seed = Math.floor(Math.random() * 1e9);
    const run = (async () => {
      try {
        const { start, goal } = await demo.client.call("sample", { env: this.s.env, seed });
        if (await this.commit({ start: Array.from(start), goal: Array.from(goal) })) demo.message(`Random reachable pair (seed ${seed}).`);
      } catch (err) {
        demo.error(err);
      }
    })();
    this.pendingEdit = run;
    return run;
  }

  /** Rotates the current state's T; a burst of wheel steps is checked once, and undone if refused. */
  rotate(delta) {
    if (!this.editable()) return;
    const which = this.s.mode;
    this.rotBase ??= { which, state: [...this.s[which]] };
    const p = [...this.s[which]];
    p[4] = Math.atan2(Math.sin(p[4] + delta), Math.cos(p[4] + delta));
    this.s[which] = p; // shown at once, checked below
    this.refresh();
    clearTimeout(this.rotTimer);
    this.rotTimer = setTimeout(async () => {
      const base = this.rotBase;
      this.rotBase = null;
      if (!(await this.commit({ [which]: p }))) {
        this.s[base.which] = base.state;
        this.syncSliders();
        this.refresh();
      }
    }, 150);
  }

  // ── Drawing ──

  /** Renders the start and the goal (or `preview`'s states, while dragging) and redraws. */
  async refresh(preview = null) {
    const seq = ++this.renderSeq;
    const env = this.s.env;
    const start = preview?.start ?? this.s.start;
    const goal = preview?.goal ?? this.s.goal;
    const client = this.demo.client;
    const [a, b] = await Promise.all([
      client.call("render", { env, state: start, size: EDITOR_SIZE }),
      client.call("render", { env, state: goal, size: EDITOR_SIZE }),
    ]);
    if (seq !== this.renderSeq || env !== this.s.env) return;
    this.images = { start: rgbaCanvas(a.rgba, EDITOR_SIZE), goal: rgbaCanvas(b.rgba, EDITOR_SIZE), startState: start, goalState: goal };
    this.draw();
  }

  /** The editor's picture of `state` (a canvas of EDITOR_SIZE), if it shows that state now. */
  imageOf(state) {
    const { start, goal, startState, goalState } = this.images;
    const same = (a, b) => a && b && a.length === b.length && a.every((v, i) => v === b[i]);
    return same(startState, state) ? start : same(goalState, state) ? goal : null;
  }

  draw() {
    const s = this.s;
    const ctx = this.canvas.getContext("2d");
    const { start, goal, startState, goalState } = this.images;
    if (!start) return;
    ctx.globalAlpha = 1;
    ctx.drawImage(start, 0, 0);
    ctx.globalAlpha = 0.38;
    ctx.drawImage(goal, 0, 0);
    ctx.globalAlpha = 1;
    const path = (xy, color, width, dash) => drawPath(ctx, s.env, EDITOR_SIZE, xy, color, width, dash);
    // Executed paths (full) and, while scrubbing, the plan at that iteration (dashed).
    for (const r of s.results) {
      path(r.path, COLORS[r.variant], 3, []);
      if (s.iter != null && r.iteratePaths?.length) {
        const k = r.iterateIndex.findLastIndex((i) => i <= s.iter);
        if (k >= 0) path(r.iteratePaths[k], COLORS[r.variant], 2, [6, 4]);
      }
    }
    const at = (x, y) => toCanvas(s.env, x, y, EDITOR_SIZE);
    const [sx, sy] = at(startState[0], startState[1]);
    const [gx, gy] = at(goalState[0], goalState[1]);
    ctx.lineWidth = 2.5;
    ctx.strokeStyle = s.mode === "start" ? "#111" : "#666";
    ctx.beginPath();
    ctx.arc(sx, sy, 14, 0, 7);
    ctx.stroke();
    ctx.font = "bold 15px system-ui, sans-serif";
    ctx.lineWidth = 3;
    ctx.strokeStyle = "#fff";
    ctx.strokeText("S", sx + 13, sy - 10);
    ctx.fillStyle = "#111";
    ctx.fillText("S", sx + 13, sy - 10);
    star(ctx, gx, gy, s.mode === "goal" ? 13 : 10);
    if (s.env === "pusht") {
      const st = s.mode === "start" ? startState : goalState;
      const [hx, hy] = at(...handlePos(st));
      const [bx, by] = at(st[2], st[3]);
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

  // ── Pointer, wheel and keys on the canvas ──

  pointerDown(ev) {
    const s = this.s;
    if (!s.start || s.busy) return;
    const canvas = this.canvas;
    canvas.focus();
    const [x, y] = toWorld(s.env, canvas, ev);
    const which = s.mode;
    const st = s[which];
    let drag = null;
    const wall = s.env === "wall" && wallGeometry();
    if (wall && x >= wall.x0 - 1.5 && x <= wall.x1 + 1.5 && Math.abs(y - st[2]) <= wall.half + 3) {
      drag = { kind: "door", dy: y - st[2] };
    } else if (s.env === "pusht") {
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
      const [mx, my] = toWorld(s.env, canvas, e);
      if (drag.kind === "door") {
        const { lo, hi } = wallGeometry();
        const d = Math.min(hi, Math.max(lo, my - drag.dy));
        preview = { start: [...s.start.slice(0, 2), d], goal: [...s.goal.slice(0, 2), d] };
      } else {
        const p = [...st];
        if (drag.kind === "block") [p[2], p[3]] = [mx - drag.dx, my - drag.dy];
        else p[4] = Math.atan2(-(mx - st[2]), my - st[3]); // the handle sits on the T's local +y axis
        preview = { [which]: p };
      }
      this.refresh(preview);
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
    this.rotate(ev.deltaY > 0 ? ROTATE_STEP : -ROTATE_STEP);
  }

  keyOnCanvas(ev) {
    const s = this.s;
    if (!s.start) return;
    const step = view(s.env).step * (ev.shiftKey ? 4 : 1);
    const d = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] }[ev.key];
    const which = s.mode;
    const st = s[which];
    if (d) {
      ev.preventDefault();
      ev.stopPropagation();
      if (s.env === "pusht" && ev.altKey) {
        const p = [...st];
        p[2] += d[0];
        p[3] += d[1];
        this.commit({ [which]: p });
      } else this.placeAt(st[0] + d[0], st[1] + d[1]);
    } else if (ev.key === "Enter" || ev.key === " ") {
      ev.preventDefault();
      ev.stopPropagation();
      this.setMode(which === "start" ? "goal" : "start");
    }
  }
}
