// Browser soak (issue 6), run by hand (not part of `node --test tests/`: it takes minutes):
//   node tests/soak-browser.mjs [plans]
// One page of the demo in headless Chromium makes `plans` plans in a row (default 500),
// switching environment every 50 plans and model / planner / mode every few plans, a random
// pair each time. Prints the worker's wasm memory every 25 plans, the longest main-thread frame
// gap seen while planning, and console errors; exits non-zero on an error or if memory keeps
// growing after warm-up.
import { join } from "node:path";
import { readFileSync } from "node:fs";
import { ROOT, MANIFEST, serveGzip, launchBrowser } from "./helpers.mjs";

const PLANS = Number(process.argv[2] ?? 500);
const manifest = MANIFEST;
const envs = ["umaze", "wall", "medium", "teleport", "pusht"].filter((e) =>
  ["straight", "plain"].every((v) => manifest.models.some((m) => m.env === e && m.variant === v)),
);

const server = await serveGzip(join(ROOT, "www"));
const browser = await launchBrowser();
const page = await browser.newPage();
const errors = [];
page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
page.on("pageerror", (e) => errors.push(e.message));
await page.goto(server.url);
const el = page.locator("straightedge-demo");
const ready = (env) =>
  page.waitForFunction((e) => {
    const d = document.querySelector("straightedge-demo");
    return d?.dataset.env === e && d.dataset.state === "ready" && d.dataset.models !== undefined;
  }, env, { timeout: 120_000 });
const select = (name, value) => el.locator(`select[name=${name}]`).selectOption(value);
await ready("umaze");

const curve = [];
let worstGap = 0;
const t0 = Date.now();
for (let i = 0; i < PLANS; i++) {
  if (i % 50 === 0) {
    const env = envs[(i / 50) % envs.length];
    await select("env", env);
    await ready(env);
  }
  await select("models", ["straight", "plain", "both"][i % 3]);
  await select("planner", i % 7 === 3 ? "cem" : "gd");
  await select("loop", i % 5 === 4 ? "mpc" : "open-loop");
  await el.locator("button[name=random]").click();
  const gap = await page.evaluate(
    (ms) =>
      new Promise((resolve, reject) => {
        setTimeout(() => reject(new Error(`no plan within ${ms} ms`)), ms);
        const d = document.querySelector("straightedge-demo");
        let last = performance.now();
        let worst = 0;
        let on = true;
        const tick = () => {
          const now = performance.now();
          worst = Math.max(worst, now - last);
          last = now;
          if (on) requestAnimationFrame(tick);
        };
        requestAnimationFrame(tick);
        d.addEventListener("planned", () => ((on = false), resolve(worst)), { once: true });
        const obs = new MutationObserver(() => d.dataset.state === "error" && reject(new Error(d.dataset.error)));
        obs.observe(d, { attributes: true });
        d.shadowRoot.querySelector("button[name=plan]").click();
      }),
    180_000,
  );
  worstGap = Math.max(worstGap, gap);
  if (process.env.SOAK_VERBOSE) console.log(`plan ${i + 1} done (gap ${gap.toFixed(0)} ms)`);
  if ((i + 1) % 25 === 0) {
    const perf = await el.evaluate((d) => d.perfSummary());
    curve.push([i + 1, perf.wasmMemoryBytes]);
    console.log(`plan ${i + 1}: wasm memory ${(perf.wasmMemoryBytes / 2 ** 20).toFixed(1)} MB, ${((Date.now() - t0) / 1000).toFixed(0)} s`);
  }
}
await browser.close();
server.stop();
console.log(`browser soak: ${PLANS} plans in ${((Date.now() - t0) / 1000).toFixed(0)} s; memory (plans:MB) ${curve.map(([n, b]) => `${n}:${(b / 2 ** 20).toFixed(1)}`).join(" ")}; longest frame gap while planning ${worstGap.toFixed(0)} ms; console errors: ${errors.length}`);
for (const e of errors) console.log(`  error: ${e}`);
const warm = curve.find(([n]) => n >= PLANS / 5)?.[1] ?? 0;
const last = curve[curve.length - 1]?.[1] ?? 0;
if (errors.length || last - warm > (PLANS / 100) * 65536 * 16) process.exit(1);
