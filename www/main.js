// Minimal live view: loads the wasm package, renders an environment on the canvas and drives it
// with random actions. The full demo (planner, heatmaps) builds on this.
import init, { Env } from "./pkg/straightedge.js";

const canvas = document.getElementById("view");
const ctx = canvas.getContext("2d");
const status = document.getElementById("status");
const select = document.getElementById("env");
let env = null;
let running = true;
let seed = 0;

function draw() {
  const size = canvas.width;
  const rgba = env.render(size);
  ctx.putImageData(new ImageData(new Uint8ClampedArray(rgba.buffer, rgba.byteOffset, rgba.length), size, size), 0, 0);
}

function choose(name) {
  env?.free();
  env = new Env(name);
  env.reset(seed++);
  draw();
  status.textContent = `${name}: state ${env.stateNames().join(", ")}`;
  status.classList.remove("error");
}

function tick() {
  if (running && env) {
    const { low, high } = env.actionSpace();
    const a = [0, 1].map((i) => low[i] + Math.random() * (high[i] - low[i]));
    try {
      env.step(a[0], a[1]);
      draw();
    } catch (e) {
      status.textContent = e.message;
      status.classList.add("error");
    }
  }
  setTimeout(tick, 50);
}

await init();
choose(select.value);
select.addEventListener("change", () => choose(select.value));
document.getElementById("reset").addEventListener("click", () => { env.reset(seed++); draw(); });
document.getElementById("run").addEventListener("click", (ev) => {
  running = !running;
  ev.target.textContent = running ? "Pause random walk" : "Resume random walk";
  ev.target.setAttribute("aria-pressed", String(running));
});
tick();
