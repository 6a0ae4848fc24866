// Playback: one card per planned model, the simulator executing the plan beside the model's
// imagined (decoded) rollout, animated together with play / pause / step and a position slider.
import { COLORS, fmt, imageCanvas, rgbaCanvas, star } from "../plots.js";
import { LABELS } from "./labels.js";
import { drawPath, toCanvas } from "./envs.js";

/** The speed selector's choices (× real time). */
export const SPEEDS = [0.25, 0.5, 1, 2, 4];
/** Env steps shown per second at speed 1. */
const STEPS_PER_SECOND = 10;
/** Side of the run cards' canvases (px). */
const CARD = 256;

export class Playback {
  /**
   * `roots`: the run cards' box (`runs`), the legend under the environment (`legend`) and the
   * playback controls (`controls`); `store` the demo's (its `results`, `env`, `goal`).
   */
  constructor({ runs, legend, controls }, store) {
    this.runs = runs;
    this.legend = legend;
    this.$ = (sel) => controls.querySelector(sel);
    this.s = store.state;
    this.t = 0; // the step shown (fractional while playing)
    this.playing = false;
  }

  bind() {
    const $ = this.$;
    $("[name=replay]").addEventListener("click", () => this.replay());
    $("[name=play]").addEventListener("click", () => this.toggle());
    $("[name=back]").addEventListener("click", () => this.stepBy(-1));
    $("[name=fwd]").addEventListener("click", () => this.stepBy(1));
    $("[name=frame]").addEventListener("input", (e) => {
      this.stop();
      this.t = Number(e.target.value);
      this.drawFrame();
    });
  }

  /**
   * A plan result from the worker, ready to play. Its pictures come after it (`addMedia`);
   * until then the simulator shows `startImage` (the editor's picture of the start, a canvas)
   * and the imagined rollout a placeholder.
   */
  static prepare(r, startImage) {
    return { ...r, frames: null, frameBitmaps: [], imaginedBitmaps: [], startImage };
  }

  /** Adds a plan's pictures (the worker's PlanMedia): the imagined frames become canvases. */
  static addMedia(r, m) {
    const size = m.imageSize;
    r.imaginedBitmaps = Array.from({ length: m.imaginedCount }, (_, k) => rgbaCanvas(m.imagined.subarray(k * size * size * 4), size));
    Object.assign(r, { frames: m.frames, frameIndex: m.frameIndex, frameSize: m.frameSize, frameBitmaps: [] });
  }

  /** The longest run's number of steps. */
  length() {
    return Math.max(0, ...this.s.results.map((r) => r.path.length / 2 - 1));
  }

  /** Rebuilds the cards and the legend for `s.results`. */
  render() {
    const $ = this.$;
    const results = this.s.results;
    const box = this.runs;
    box.innerHTML = "";
    box.classList.toggle("two", results.length > 1);
    for (const r of results) {
      const card = document.createElement("article");
      card.className = `run ${r.variant}`;
      card.innerHTML = `
        <h3 style="color:${COLORS[r.variant]}">${LABELS[r.variant]}</h3>
        <div class="pair">
          <figure><canvas class="sim" width="${CARD}" height="${CARD}" aria-label="${LABELS[r.variant]}: true simulator"></canvas><figcaption>simulator</figcaption></figure>
          <figure><canvas class="imag" width="${CARD}" height="${CARD}" aria-label="${LABELS[r.variant]}: imagined rollout"></canvas><figcaption>imagined${r.mode === "mpc" ? " (first plan)" : ""}</figcaption></figure>
        </div>
        <canvas class="strip" width="${r.imaginedCount * 48}" height="48" aria-hidden="true"></canvas>
        <p class="verdict ${r.success ? "ok" : "bad"}">${r.success ? "✔ Reached the goal" : "✘ Missed the goal"}
          <small>final distance ${fmt(r.finalDistance)}${r.mode === "mpc" ? `, ${r.replans} replans${r.cold ? " (cold starts)" : ""}` : ""}, ${r.path.length / 2 - 1} steps</small></p>`;
      box.append(card);
      const strip = /** @type {HTMLCanvasElement} */ (card.querySelector(".strip")).getContext("2d");
      r.imaginedBitmaps.forEach((b, k) => strip.drawImage(b, k * 48, 0, 48, 48));
      r.card = card;
    }
    const legend = this.legend;
    legend.hidden = !results.length;
    legend.innerHTML =
      results.map((r) => `<span style="color:${COLORS[r.variant]}">━ ${LABELS[r.variant]}: executed</span>`).join(" ") +
      ` <span>╌ the plan at the slider's iteration</span> <span>★ goal</span> <span>◯ S start</span>`;
    const n = this.length();
    const f = $("[name=frame]");
    f.max = String(n);
    f.value = String(Math.min(this.t, n));
    for (const name of ["replay", "back", "play", "fwd", "frame", "speed"]) $(`[name=${name}]`).disabled = !results.length;
    this.drawFrame();
  }

  drawFrame() {
    const { env, goal, results } = this.s;
    const t = Math.max(0, Math.min(this.t, this.length()));
    this.$("[name=frame]").value = String(Math.floor(t));
    this.$(".ftext").textContent = results.length ? `step ${Math.floor(t)} / ${this.length()}` : "no plan yet";
    for (const r of results) {
      const steps = r.path.length / 2 - 1;
      const tt = Math.min(Math.floor(t), steps);
      const k = Math.max(0, r.frameIndex.findLastIndex((i) => i <= tt));
      const sim = r.card.querySelector(".sim").getContext("2d");
      if (r.frames) r.frameBitmaps[k] ??= imageCanvas(r.frames[k]);
      // Before the frames come: the start, which is the first of them.
      const frame = r.frames ? r.frameBitmaps[k] : r.startImage;
      sim.imageSmoothingEnabled = true;
      if (frame) sim.drawImage(frame, 0, 0, CARD, CARD);
      else sim.clearRect(0, 0, CARD, CARD);
      const [gx, gy] = toCanvas(env, goal[0], goal[1], CARD);
      star(sim, gx, gy, 8);
      drawPath(sim, env, CARD, r.path, COLORS[r.variant], 2.5, [], tt);
      // Which predicted frame belongs to step tt: MPC's first plan has one per model step.
      const fsk = Math.max(1, Math.round(steps / Math.max(1, r.imaginedCount - 1)));
      const j = Math.min(r.imaginedCount - 1, Math.floor(tt / (r.mode === "mpc" ? r.frameskip : fsk)));
      const im = r.card.querySelector(".imag").getContext("2d");
      im.imageSmoothingEnabled = true;
      if (r.imaginedBitmaps[j]) im.drawImage(r.imaginedBitmaps[j], 0, 0, CARD, CARD);
      else {
        im.fillStyle = "#e5e7eb";
        im.fillRect(0, 0, CARD, CARD);
      }
      im.fillStyle = "rgba(0,0,0,.55)";
      im.fillRect(0, 232, CARD, 24);
      im.fillStyle = "#fff";
      im.font = "12px system-ui, sans-serif";
      im.fillText(r.imaginedBitmaps.length ? `predicted frame ${j} / ${r.imaginedCount - 1}` : "decoding the predicted frames…", 8, 249);
    }
  }

  /** Plays from the start. */
  replay() {
    this.t = 0;
    this.play();
  }

  toggle() {
    this.playing ? this.stop() : this.play();
  }

  play() {
    if (!this.s.results.length) return;
    if (this.t >= this.length()) this.t = 0;
    this.playing = true;
    this.$("[name=play]").textContent = "❚❚ Pause";
    let last = null;
    const tick = (now) => {
      if (!this.playing) return;
      const speed = Number(this.$("[name=speed]").value);
      const dt = last == null ? 0 : Math.max(0, now - last); // rAF times can precede performance.now()
      const shown = last == null ? -1 : Math.floor(this.t);
      this.t = Math.min(this.length(), this.t + (dt / 1000) * STEPS_PER_SECOND * speed);
      last = now;
      // The cards change once per env step: redrawing them on every animation frame (60 a
      // second against 10 steps) only took the cores from a plan asked for meanwhile.
      if (Math.floor(this.t) !== shown) this.drawFrame();
      if (this.t >= this.length()) this.stop();
      else this.raf = requestAnimationFrame(tick);
    };
    this.raf = requestAnimationFrame(tick);
  }

  stop() {
    this.playing = false;
    cancelAnimationFrame(this.raf);
    this.$("[name=play]").textContent = "▶ Play";
  }

  stepBy(d) {
    this.stop();
    this.t = Math.max(0, Math.min(this.length(), Math.round(this.t) + d));
    this.drawFrame();
  }
}
