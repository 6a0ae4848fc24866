// The demo page in headless Chromium, end to end: it loads without console errors, start and
// goal are placed by clicking the canvas, both models plan and the simulator executes the plan,
// the heatmaps are drawn with ρ, bad placements are refused visibly, PushT plans, tampered
// weights are refused naming the file, a dead worker is recovered from, the action-space loss
// landscape is computed with progress, the custom element works embedded under a sub-path, and a
// case shared by "Copy link" (or the element's `case` attribute) opens exactly and plans the same,
// while a bad or stale one is refused visibly and the default opens. Screenshots go to
// tests/artifacts/.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync, readdirSync, readFileSync, symlinkSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { ROOT, ARTIFACTS, MANIFEST, TIMEOUT, PLAN_TIMEOUT, serve, serveGzip, launchBrowser, openPage, writeTamperedWeights, demo, data, shadowText, waitReady, setSelect, plan, perfSummary } from "./helpers.mjs";

const WWW = join(ROOT, "www");
const manifest = MANIFEST;
const hasWeights = (env) => ["straight", "plain"].every((v) => manifest.models.some((m) => m.env === env && m.variant === v));
/** Views of the env frames (world x0 and extent of the square), as in www/demo/envs.js. */
const VIEW = { wall: [0, 65], umaze: [-0.5, 5], teleport: [-0.5, 5], medium: [-0.5, 8], pusht: [0, 512] };
/**
 * A UMaze pair (down the left arm) the straightened model solves with open-loop GD at the
 * page's defaults: found through pkg-node (near sampleStartGoal seed 8, goal at rest), and
 * still solved with start and goal moved by ±0.02, more than a click's rounding.
 */
const SOLVABLE = { start: [0.7, 2.7], goal: [0.85, 0.8] };
/** A case as the element's `case` attribute takes it: the SOLVABLE pair, the straightened model, 50 GD steps. */
const EMBEDDED_CASE = "v=1&env=umaze&start=0.7,2.7,0,0&goal=0.85,0.8,0,0&models=straight&planner=gd&mode=open&steps=50";

let server, site, browser;
before(async () => {
  server = await serveGzip(WWW); // like a production host
  site = await serve(makeSite()); // like scripts/demo.sh
  browser = await launchBrowser();
});
after(async () => {
  await browser?.close();
  server?.stop();
  site?.stop();
});

/**
 * A web site with the demo under /sub/dir/ (a mirror of www/), an embedding page at
 * /blog/post/, and /tampered/: the same weights with a manifest whose sha256 is wrong.
 */
function makeSite() {
  const dir = mkdtempSync(join(tmpdir(), "straightedge-site-"));
  const mirror = join(dir, "sub", "dir");
  mkdirSync(mirror, { recursive: true });
  for (const name of readdirSync(WWW)) if (name !== "index.html") symlinkSync(join(WWW, name), join(mirror, name));
  mkdirSync(join(dir, "blog", "post"), { recursive: true });
  writeFileSync(
    join(dir, "blog", "post", "index.html"),
    `<!doctype html><html lang="en"><head><meta charset="utf-8"><title>A post embedding the demo</title>
<link rel="icon" href="data:,">
<script type="module" src="../../sub/dir/straightedge-demo.js"></script></head>
<body><h1>Our blog post</h1><p>Some prose before the demo.</p>
<straightedge-demo env="umaze" weights="../../sub/dir/weights/" panels="plan"></straightedge-demo>
</body></html>`,
  );
  writeFileSync(
    join(dir, "blog", "post", "tampered.html"),
    `<!doctype html><html lang="en"><head><meta charset="utf-8"><title>Tampered weights</title>
<link rel="icon" href="data:,">
<script type="module" src="../../sub/dir/straightedge-demo.js"></script></head>
<body><straightedge-demo env="wall" weights="../../tampered/" panels="plan"></straightedge-demo></body></html>`,
  );
  writeTamperedWeights(dir, "wall", "straight");
  writeFileSync(
    join(dir, "blog", "post", "case.html"),
    `<!doctype html><html lang="en"><head><meta charset="utf-8"><title>A post showing one case</title>
<link rel="icon" href="data:,">
<script type="module" src="../../sub/dir/straightedge-demo.js"></script></head>
<body><straightedge-demo case="${EMBEDDED_CASE.replaceAll("&", "&amp;")}" weights="../../sub/dir/weights/" panels="plan"></straightedge-demo></body></html>`,
  );
  return dir;
}

const open = (url, size) => openPage(browser, url, size);

/** Distinct colours in a canvas of the element's shadow root (sampled). */
function colours(page, sel) {
  return page.evaluate((s) => {
    const c = document.querySelector("straightedge-demo").shadowRoot.querySelector(s);
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    const seen = new Set();
    for (let i = 0; i < d.length; i += 4 * 37) seen.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
    return seen.size;
  }, sel);
}

/** Clicks the env canvas at world (x, y). */
async function clickWorld(page, env, x, y) {
  const box = await demo(page).locator("canvas.env").boundingBox();
  const [x0, extent] = VIEW[env];
  await page.mouse.click(box.x + ((x - x0) / extent) * box.width, box.y + ((y - x0) / extent) * box.height);
}

/** Taps the env canvas at world (x, y) with an emulated touchscreen (pointer events of type touch). */
async function tapWorld(page, env, x, y) {
  const cdp = await page.context().newCDPSession(page);
  await cdp.send("Emulation.setTouchEmulationEnabled", { enabled: true, maxTouchPoints: 1 });
  const box = await demo(page).locator("canvas.env").boundingBox();
  const [x0, extent] = VIEW[env];
  const point = { x: box.x + ((x - x0) / extent) * box.width, y: box.y + ((y - x0) / extent) * box.height };
  await cdp.send("Input.dispatchTouchEvent", { type: "touchStart", touchPoints: [point] });
  await cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });
  await cdp.detach();
}

/** On the UMaze page: models, GD, open loop, and the SOLVABLE pair placed by clicking the canvas. */
async function placeSolvable(page, models) {
  await waitReady(page, "umaze");
  await setSelect(page, "models", models);
  await setSelect(page, "planner", "gd");
  await setSelect(page, "loop", "open-loop");
  await demo(page).locator("button[name=mode-start]").click();
  await clickWorld(page, "umaze", ...SOLVABLE.start);
  await page.waitForFunction((s) => Math.abs(document.querySelector("straightedge-demo").start[0] - s[0]) < 0.05, SOLVABLE.start, { timeout: TIMEOUT });
  await demo(page).locator("button[name=mode-goal]").click();
  await clickWorld(page, "umaze", ...SOLVABLE.goal);
  await page.waitForFunction((g) => Math.abs(document.querySelector("straightedge-demo").goal[1] - g[1]) < 0.05, SOLVABLE.goal, { timeout: TIMEOUT });
}

test("cold load: no console errors, the default env renders, and the first plan is timed", async () => {
  const { page, errors } = await open(server.url);
  await waitReady(page, "umaze");
  assert.ok((await colours(page, "canvas.env")) >= 3, "the environment canvas is blank");
  assert.match(await shadowText(page, ".msg"), /models ready/);
  await page.screenshot({ path: join(ARTIFACTS, "1-load.png"), fullPage: true });
  const done = await plan(page);
  const perf = await perfSummary(page);
  const MB = (b) => (b / 1e6).toFixed(2);
  console.log(
    `# cold load → first plan: ${Math.round(done.at)} ms after navigation start (plan round trip ${Math.round(done.ms)} ms, ` +
      `the first of the two models shown after ${Math.round(done.firstMs)} ms); ` +
      `transferred ${MB(perf.bytes)} MB (${perf.resources.length} requests); wasm memory ${MB(perf.wasmMemoryBytes)} MB`,
  );
  for (const r of perf.resources.filter((r) => r.transferSize > 50e3)) console.log(`#   ${MB(r.transferSize)} MB ${r.name.replace(server.url, "")}`);
  const again = await plan(page);
  console.log(`# the same plan again (warm wasm): round trip ${Math.round(again.ms)} ms; ` + again.results.map((r) => `${r.variant} ${Math.round(r.planMs)} ms in wasm`).join(", "));
  assert.ok(!perf.resources.some((r) => !r.name.startsWith(server.url) && !r.name.startsWith("data:")), "a request left the origin");
  assert.equal(await data(page, "cached"), "", "a cold profile found weights in the cache");
  // The next visit takes the weights from the Cache API instead of the network.
  await page.reload();
  await waitReady(page, "umaze");
  assert.equal(await data(page, "cached"), "straight,plain");
  assert.deepEqual(errors, []);
  await page.close();
});

test("click a start and a goal, plan with GD: the straightened model reaches the goal, the unstraightened completes; heatmaps show ρ", async () => {
  const { page, errors } = await open(server.url);
  await placeSolvable(page, "straight");
  const straight = await plan(page);
  assert.equal(straight.results.length, 1);
  assert.equal(straight.results[0].success, true, "the straightened plan did not reach the goal");
  assert.match(await shadowText(page, ".run.straight .verdict"), /Reached the goal/);
  // Playback draws its first frames (a timeout falls through to the assertion below).
  await page
    .waitForFunction(
      () => {
        const c = document.querySelector("straightedge-demo").shadowRoot.querySelector(".run.straight canvas.sim");
        const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
        const seen = new Set();
        for (let i = 0; i < d.length; i += 4 * 37) seen.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
        return seen.size >= 3;
      },
      null,
      { timeout: TIMEOUT },
    )
    .catch(() => {});
  assert.ok((await colours(page, ".run.straight canvas.sim")) >= 3, "simulator playback is blank");
  // The imagined rollout is decoded after the plan is drawn (the worker's `media`): wait for it.
  await page.waitForFunction(() => Number(document.querySelector("straightedge-demo").dataset.media) >= 1, null, { timeout: TIMEOUT });
  assert.ok((await colours(page, ".run.straight canvas.imag")) >= 3, "imagined rollout is blank");
  await page.screenshot({ path: join(ARTIFACTS, "2-plan-straight.png"), fullPage: true });

  await setSelect(page, "models", "both");
  // The page stays responsive while the worker plans: the longest gap between animation frames.
  await page.evaluate(() => {
    window.__gaps = [];
    let last = performance.now();
    const tick = (t) => {
      window.__gaps.push(t - last);
      last = t;
      if (!window.__stopGaps) requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  });
  const both = await plan(page);
  const [worstGap, frames] = await page.evaluate(() => ((window.__stopGaps = true), [Math.max(...window.__gaps.slice(1)), window.__gaps.length]));
  console.log(`# longest main-thread frame gap while both models planned: ${Math.round(worstGap)} ms (${frames} frames in a ${Math.round(both.ms)} ms round trip)`);
  // A plan run on the main thread would freeze the page for most of its round trip; on a loaded
  // 2-core host the worker's plan still costs the page a frame or two (300 ms of a round trip
  // of seconds, measured), so the bar is half the round trip, and never below 250 ms.
  assert.ok(worstGap < Math.max(250, both.ms / 2), `the page froze for ${Math.round(worstGap)} ms of a ${Math.round(both.ms)} ms plan`);
  assert.ok(frames >= 3, `the page drew only ${frames} frames while planning`);
  assert.deepEqual(both.results.map((r) => r.variant), ["straight", "plain"]);
  assert.match(await shadowText(page, ".run.plain .verdict"), /(Reached|Missed) the goal/);
  // Scrub the GD iterations: the editor redraws with the plan at that iteration.
  await page.waitForFunction(() => document.querySelector("straightedge-demo").dataset.details === "2", null, { timeout: TIMEOUT });
  await demo(page).locator("input[name=iter]").fill("10");
  assert.match(await shadowText(page, ".itext"), /^10:/);
  await page.screenshot({ path: join(ARTIFACTS, "2-plan-both.png"), fullPage: true });

  // Heatmaps: three panels drawn, ρ under the two latent ones, hover reads all three.
  await page.waitForFunction(() => document.querySelector("straightedge-demo").shadowRoot.querySelectorAll(".heat figure[data-drawn]").length === 3, null, { timeout: TIMEOUT });
  for (const kind of ["straight", "plain", "geodesic"]) assert.ok((await colours(page, `.heat figure[data-kind=${kind}] canvas`)) >= 5, `${kind} heatmap is blank`);
  for (const kind of ["straight", "plain"]) assert.match(await shadowText(page, `.heat figure[data-kind=${kind}] .rho`), /ρ = -?\d/);
  assert.match(await shadowText(page, ".heat figure[data-kind=geodesic] .ref"), /straight line ρ = -?\d/);
  const heat = demo(page).locator(".heat figure[data-kind=geodesic] canvas");
  const hb = await heat.boundingBox();
  await page.mouse.move(hb.x + hb.width * 0.25, hb.y + hb.height * 0.5);
  assert.match(await shadowText(page, ".hover"), /straightened .* unstraightened .* geodesic/);
  const heatMs = await data(page, "heatmapMs");
  // The goal moves: the maps update from the cached grid embeddings.
  const drawn = await data(page, "heatmaps");
  await clickWorld(page, "umaze", 3, 1);
  await page.waitForFunction((prev) => document.querySelector("straightedge-demo").dataset.heatmaps !== prev, drawn, { timeout: TIMEOUT });
  console.log(`# heatmap after moving the goal: ${await data(page, "heatmapMs")} ms per model in wasm (first for this goal: ${heatMs} ms)`);
  await page.screenshot({ path: join(ARTIFACTS, "3-heatmaps.png"), fullPage: true });
  // MPC with cold starts (every replan from the zero action) plans and says so.
  await setSelect(page, "models", "straight");
  await setSelect(page, "loop", "mpc-cold");
  const cold = await plan(page);
  assert.equal(cold.results.length, 1);
  assert.match(await shadowText(page, ".run.straight"), /\d+ replans \(cold starts\)/);
  assert.deepEqual(errors, []);
  await page.close();
});

test("a goal inside a wall is refused with a visible message, and the page keeps working (touch, keyboard, worker restart)", async () => {
  const { page, errors } = await open(server.url);
  await waitReady(page, "umaze");
  const before = await demo(page).evaluate((el) => el.goal);
  await demo(page).locator("button[name=mode-goal]").click();
  await clickWorld(page, "umaze", 2, 1); // the middle of the U is wall
  const err = demo(page).locator(".err");
  await err.waitFor({ state: "visible", timeout: TIMEOUT });
  assert.match(await err.textContent(), /inside a wall/);
  assert.deepEqual(await demo(page).evaluate((el) => el.goal), before, "the goal changed");
  await page.screenshot({ path: join(ARTIFACTS, "4-wall-refused.png") });
  await tapWorld(page, "umaze", 3, 1); // by touch this time
  await page.waitForFunction(() => Math.abs(document.querySelector("straightedge-demo").goal[0] - 3) < 0.05, null, { timeout: TIMEOUT });
  assert.equal(await err.isVisible(), false, "the error stayed after a valid placement");
  await setSelect(page, "models", "straight");
  const done = await plan(page);
  assert.equal(done.results.length, 1);
  // Keyboard only: the arrow keys move the goal on the focused canvas, P plans.
  await demo(page).locator("canvas.env").focus();
  await page.keyboard.press("ArrowUp");
  await page.waitForFunction(() => Math.abs(document.querySelector("straightedge-demo").goal[1] - 0.9) < 0.02, null, { timeout: TIMEOUT });
  const keyed = await plan(page, () => page.keyboard.press("p"));
  assert.equal(keyed.results.length, 1);
  // A worker that dies is restarted; start and goal survive.
  const kept = await demo(page).evaluate((el) => [el.start, el.goal]);
  await demo(page).evaluate((el) => el.crashWorker().catch(() => {}));
  await page.waitForFunction(() => /Recovered/.test(document.querySelector("straightedge-demo").shadowRoot.querySelector(".msg").textContent), null, { timeout: TIMEOUT });
  assert.deepEqual(await demo(page).evaluate((el) => [el.start, el.goal]), kept);
  await plan(page);
  assert.deepEqual(errors.filter((e) => !/worker crashed on request/.test(e)), []);
  await page.close();
});

test("PushT: drag the block, rotate it, refuse an overlap, and plan once", async (t) => {
  const { page, errors } = await open(server.url);
  await waitReady(page, "umaze");
  await setSelect(page, "env", "pusht");
  await waitReady(page, "pusht");
  assert.ok((await colours(page, "canvas.env")) >= 3, "the PushT canvas is blank");
  const goal = () => demo(page).evaluate((el) => el.goal);
  const g = await goal();
  const box = await demo(page).locator("canvas.env").boundingBox();
  const px = (x) => box.x + (x / 512) * box.width;
  const py = (y) => box.y + (y / 512) * box.height;
  // Drag the goal's T by its centre of mass; the block moves, the pusher stays.
  await page.mouse.move(px(g[2]), py(g[3]));
  await page.mouse.down();
  await page.mouse.move(px(g[2] + 40), py(g[3] + 24), { steps: 4 });
  await page.mouse.up();
  await page.waitForFunction((bx) => document.querySelector("straightedge-demo").goal[2] !== bx, g[2], { timeout: TIMEOUT });
  const moved = await goal();
  assert.ok(Math.abs(moved[2] - (g[2] + 40)) < 2 && Math.abs(moved[3] - (g[3] + 24)) < 2, `block at ${moved[2]}, ${moved[3]}`);
  assert.deepEqual(moved.slice(0, 2), g.slice(0, 2));
  // The wheel rotates it.
  await page.mouse.wheel(0, 100);
  await page.waitForFunction((a) => Math.abs(document.querySelector("straightedge-demo").goal[4] - a) > 0.05, moved[4], { timeout: TIMEOUT });
  // The rotation is checked by the worker 150 ms after the last wheel step (rotBase clears when
  // the check starts, pendingEdit settles when it is done); then the drag below starts from it.
  await page.waitForFunction(() => document.querySelector("straightedge-demo").rotBase == null, null, { timeout: TIMEOUT });
  await demo(page).evaluate(
    (el, ms) => Promise.race([el.pendingEdit, new Promise((_, reject) => setTimeout(() => reject(new Error(`the rotation check took over ${ms} ms`)), ms))]),
    TIMEOUT,
  );
  // Dragging it into the wall is refused, visibly, and the block stays where it was.
  const before = await goal();
  await page.mouse.move(px(before[2]), py(before[3]));
  await page.mouse.down();
  await page.mouse.move(px(8), py(before[3]), { steps: 4 });
  await page.mouse.up();
  await demo(page).locator(".err").waitFor({ state: "visible", timeout: TIMEOUT });
  assert.match(await demo(page).locator(".err").textContent(), /Refused: .*(block|pusher)/);
  const after = await goal();
  assert.ok(after.every((v, i) => Math.abs(v - before[i]) < 1e-4), `the refused drag moved the goal: ${after} vs ${before}`);
  await page.screenshot({ path: join(ARTIFACTS, "5-pusht-edit.png") });
  if (!hasWeights("pusht")) {
    assert.deepEqual(errors, []);
    await page.close();
    t.skip("planning skipped: PushT weights are not in weights/manifest.json yet (pusht-global-{straight,plain}.safetensors)");
    return;
  }
  await setSelect(page, "models", "straight");
  const done = await plan(page);
  assert.equal(done.results.length, 1);
  assert.match(await shadowText(page, ".run.straight .verdict"), /(Reached|Missed) the goal/);
  await page.screenshot({ path: join(ARTIFACTS, "5-pusht.png"), fullPage: true });
  assert.deepEqual(errors, []);
  await page.close();
});

test("PushT: on the opening pair the straightened model's plan pushes the T toward the goal", async (t) => {
  if (!hasWeights("pusht")) return t.skip("PushT weights are not in weights/manifest.json");
  const { page, errors } = await open(server.url);
  await waitReady(page, "umaze");
  await setSelect(page, "env", "pusht");
  await waitReady(page, "pusht");
  await setSelect(page, "models", "straight");
  const [start, goal] = await demo(page).evaluate((el) => [el.start, el.goal]);
  const block = (s) => [s[2], s[3]];
  const dist = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1]);
  const done = await plan(page);
  const end = done.results[0].finalState;
  assert.equal(end.length, 7, "a PushT state has 7 numbers");
  const [moved, before, after] = [dist(block(start), block(end)), dist(block(start), block(goal)), dist(block(end), block(goal))];
  assert.ok(moved >= 30, `the block moved ${moved.toFixed(1)} px`);
  assert.ok(after <= before - 30, `the block is ${after.toFixed(1)} px from its goal, from ${before.toFixed(1)} px`);
  await page.screenshot({ path: join(ARTIFACTS, "5-pusht-push.png"), fullPage: true });
  assert.deepEqual(errors, []);
  await page.close();
});

test("embedded under a sub-path, the element plans; tampered weights are refused naming the file", async () => {
  const { page, errors } = await open(`${site.url}blog/post/`, { width: 390, height: 1400 });
  await waitReady(page, "umaze");
  assert.ok((await colours(page, "canvas.env")) >= 3);
  assert.equal(await demo(page).locator(".heat").isVisible(), false, "panels= did not hide the heatmaps");
  await setSelect(page, "models", "straight");
  const done = await plan(page);
  assert.equal(done.results.length, 1);
  const width = await page.evaluate(() => document.documentElement.scrollWidth);
  assert.ok(width <= 390, `the phone layout overflows horizontally (${width} px)`);
  await page.screenshot({ path: join(ARTIFACTS, "6-embedded-phone.png"), fullPage: true });
  assert.deepEqual(errors, []);
  await page.close();

  const bad = await open(`${site.url}blog/post/tampered.html`);
  await bad.page.waitForFunction(() => document.querySelector("straightedge-demo")?.dataset.error, null, { timeout: TIMEOUT });
  const msg = await data(bad.page, "error");
  assert.match(msg, /wall-global-straight\.safetensors/);
  assert.match(msg, /sha256/);
  assert.ok(await demo(bad.page).locator(".err").isVisible());
  await bad.page.screenshot({ path: join(ARTIFACTS, "6-tampered.png") });
  await bad.page.close();
});

test("the action-space loss landscape is computed on request, with progress, for both models", async () => {
  const { page, errors } = await open(server.url);
  await placeSolvable(page, "both");
  await plan(page);
  // Record every progress value the bar shows while the rows come in.
  await page.evaluate(() => {
    const bar = document.querySelector("straightedge-demo").shadowRoot.querySelector(".lprog");
    window.__progress = [];
    new MutationObserver(() => window.__progress.push({ value: bar.value, hidden: bar.hidden })).observe(bar, { attributes: true });
  });
  const t0 = Date.now();
  await demo(page).locator("canvas.env").focus();
  await page.keyboard.press("l"); // the keyboard shortcut of the button
  await page.waitForFunction(() => document.querySelector("straightedge-demo").dataset.landscape === "done", null, { timeout: 3 * TIMEOUT });
  console.log(`# landscape (15 × 15, both models) in ${Date.now() - t0} ms: ${await shadowText(page, ".land .ltext")}`);
  const progress = await page.evaluate(() => window.__progress);
  const shown = progress.filter((p) => !p.hidden && p.value > 0 && p.value < 1);
  assert.ok(shown.length >= 3, `the progress bar showed too few intermediate values: ${JSON.stringify(progress)}`);
  assert.ok(shown.every((p, i) => i === 0 || p.value >= shown[i - 1].value), "progress went backwards");
  assert.equal(progress.at(-1).hidden, true, "the progress bar stays up after the landscape is done");
  for (const kind of ["straight", "plain"]) {
    assert.equal(await page.evaluate((k) => document.querySelector("straightedge-demo").shadowRoot.querySelector(`.land figure[data-kind=${k}]`)?.dataset.drawn, kind), "true", `${kind} landscape has missing cells`);
    assert.ok((await colours(page, `.land figure[data-kind=${kind}] canvas`)) >= 5, `${kind} landscape is blank`);
    assert.match(await shadowText(page, `.land figure[data-kind=${kind}] .lrange`), /^cost \d.* – \d/);
  }
  await page.screenshot({ path: join(ARTIFACTS, "7-landscape.png"), fullPage: true });
  // Moving the goal marks the landscape as belonging to the earlier pair; a new request works.
  await clickWorld(page, "umaze", 3, 1);
  await page.waitForFunction(() => /earlier/.test(document.querySelector("straightedge-demo").shadowRoot.querySelector(".land .lrange").textContent), null, { timeout: TIMEOUT });
  await setSelect(page, "models", "straight");
  await demo(page).locator("button[name=landscape]").click();
  await page.waitForFunction(() => document.querySelector("straightedge-demo").dataset.landscape === "done", null, { timeout: 3 * TIMEOUT });
  assert.equal(await demo(page).locator(".land figure").count(), 1);
  assert.deepEqual(errors, []);
  await page.close();
});

/** A new page of the same browser that records every `planned` event from the start (a shared case plans by itself). */
async function openRecording(url, { width = 1280, height = 1800 } = {}) {
  const page = await browser.newPage();
  await page.setViewportSize({ width, height });
  const errors = [];
  page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
  page.on("pageerror", (e) => errors.push(e.message));
  await page.addInitScript(() => {
    window.__planned = [];
    document.addEventListener("planned", (e) => window.__planned.push(e.detail), true);
  });
  await page.goto(url);
  return { page, errors };
}

/** Waits for the first `planned` event of a page opened by openRecording; returns its detail. */
async function firstPlanned(page) {
  await page.waitForFunction(
    () => window.__planned.length > 0 || document.querySelector("straightedge-demo")?.dataset.state === "error",
    null,
    { timeout: PLAN_TIMEOUT },
  );
  assert.notEqual(await data(page, "state"), "error", `the shared case failed: ${await data(page, "error")}`);
  return page.evaluate(() => window.__planned[0]);
}

/** The case on show: env, states and controls, as a visitor would compare them. */
const caseOnShow = (page) =>
  demo(page).evaluate((el) => {
    const v = (n) => el.shadowRoot.querySelector(`[name=${n}]`).value;
    return { env: el.dataset.env, start: el.start, goal: el.goal, models: v("models"), planner: v("planner"), mode: v("loop"), steps: v("steps"), lr: v("lr"), horizon: v("horizon") };
  });

test("Copy link: the link opens the same case in a fresh page (env, start, goal with Wall's door, models, settings) and plans the same", async () => {
  const { page, errors } = await open(server.url);
  await waitReady(page, "umaze");
  await setSelect(page, "env", "wall");
  await waitReady(page, "wall");
  // Move the door (part of both states) with its slider, away from where the env put it.
  const door = await demo(page).evaluate((el) => {
    const input = el.shadowRoot.querySelector("[name=door]");
    const d = Number(input.min) + 0.3 * (Number(input.max) - Number(input.min));
    input.value = String(d);
    input.dispatchEvent(new Event("change"));
    return Number(input.value);
  });
  await page.waitForFunction((d) => Math.abs(document.querySelector("straightedge-demo").start[2] - d) < 1e-3, door, { timeout: TIMEOUT });
  await setSelect(page, "models", "both");
  await setSelect(page, "planner", "gd");
  await setSelect(page, "loop", "open-loop");
  await demo(page).locator("details.adv summary").click(); // the planner settings
  await demo(page).locator("input[name=steps]").fill("60");
  const planned = await plan(page);
  const shared = await caseOnShow(page);
  assert.equal(shared.start[2], shared.goal[2], "the door differs between start and goal");
  await demo(page).locator("button[name=copy-link]").click();
  const field = demo(page).locator("input[name=link]");
  await field.waitFor({ state: "visible", timeout: TIMEOUT });
  const link = await field.inputValue();
  assert.ok(link.startsWith(server.url) && link.includes("#v=1&env=wall&"), `not a link to this case: ${link}`);
  assert.match(await shadowText(page, ".share-note"), /Copied|Copy it from the field/);
  console.log(`# a shared case: ${link.slice(server.url.length)}`);
  await page.screenshot({ path: join(ARTIFACTS, "8-copy-link.png") });
  assert.deepEqual(errors, []);
  await page.close();

  const fresh = await openRecording(link);
  const again = await firstPlanned(fresh.page);
  assert.deepEqual(await caseOnShow(fresh.page), shared, "the link did not restore the case");
  assert.equal(await data(fresh.page, "case"), "opened");
  assert.deepEqual(
    again.results.map(({ variant, success, finalLoss, finalDistance }) => ({ variant, success, finalLoss, finalDistance })),
    planned.results.map(({ variant, success, finalLoss, finalDistance }) => ({ variant, success, finalLoss, finalDistance })),
    "the same case planned differently",
  );
  assert.match(await shadowText(fresh.page, ".run.straight .verdict"), /(Reached|Missed) the goal/);
  assert.deepEqual(fresh.errors, []);
  await fresh.page.close();
});

test("a bad or stale link is refused with a visible message and the default case opens; the element's case attribute opens a case", async () => {
  const { page, errors } = await open(server.url);
  await waitReady(page, "umaze");
  const defaults = await caseOnShow(page);
  await page.close();
  const BAD = [
    ["a start inside the U's wall", "v=1&env=umaze&start=2,1,0,0&goal=0.85,0.8,0,0", /start does not fit UMaze.*wall/],
    ["another version", "v=0&env=umaze&start=0.7,2.7,0,0&goal=0.85,0.8,0,0", /another version/],
    ["no version", "env=mars", /no version/],
    ["an unknown env", "v=1&env=mars&start=1,1&goal=2,2", /env "mars"/],
    ["a state of the wrong length", "v=1&env=umaze&start=0.7,2.7&goal=0.85,0.8,0,0", /start does not fit UMaze/],
    ["steps out of range", "v=1&env=umaze&start=0.7,2.7,0,0&goal=0.85,0.8,0,0&steps=1e6", /steps/],
    ["an unknown field", "v=1&env=umaze&start=0.7,2.7,0,0&goal=0.85,0.8,0,0&speed=11", /unknown field "speed"/],
  ];
  for (const [what, fragment, says] of BAD) {
    const bad = await openRecording(`${server.url}#${fragment}`);
    await bad.page.waitForFunction(() => document.querySelector("straightedge-demo")?.dataset.case === "refused", null, { timeout: TIMEOUT });
    await waitReady(bad.page, "umaze");
    const err = demo(bad.page).locator(".err");
    assert.ok(await err.isVisible(), `${what}: no visible message`);
    const text = await err.textContent();
    assert.match(text, /case was not opened/, what);
    assert.match(text, says, `${what}: ${text}`);
    assert.deepEqual(await caseOnShow(bad.page), defaults, `${what}: the default case did not open`);
    assert.deepEqual(await bad.page.evaluate(() => window.__planned), [], `${what}: a refused case planned`);
    if (what === "a start inside the U's wall") await bad.page.screenshot({ path: join(ARTIFACTS, "8-bad-link.png") });
    assert.deepEqual(bad.errors, [], what);
    await bad.page.close();
  }

  // Embedded: the element's case attribute opens that case and plans it.
  const embedded = await openRecording(`${site.url}blog/post/case.html`, { width: 390, height: 1400 });
  const done = await firstPlanned(embedded.page);
  const c = await caseOnShow(embedded.page);
  assert.deepEqual([c.env, c.start, c.goal, c.models, c.steps], ["umaze", [0.7, 2.7, 0, 0].map(Math.fround), [0.85, 0.8, 0, 0].map(Math.fround), "straight", "50"]);
  assert.deepEqual(done.results.map((r) => r.variant), ["straight"]);
  assert.deepEqual(embedded.errors, []);
  await embedded.page.close();
  assert.deepEqual(errors, []);
});
