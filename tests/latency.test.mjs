// How long a visitor waits, in headless Chromium on UMaze with both models side by side: eight
// clicks on Plan in a row, each click → `planned` and its phases (the element's
// `straightedge.plan.*` measures, demo/timing.js), and the action-space landscape of one model.
// The figures are printed, not asserted (the host is shared and its speed varies: see
// docs/performance.md); what is asserted is behaviour: every plan is drawn for both models, the
// same case plans the same every time, and every phase of the round trip is on the timeline.
import { test } from "node:test";
import assert from "node:assert/strict";
import { TIMEOUT, servePageAndBrowser, openPage, demo, waitReady, setSelect, plan, perfSummary } from "./helpers.mjs";

/** Clicks on Plan in a row (the first is the first plan after the page is ready). */
const PLANS = 8;
/** Phases every open-loop plan goes through (demo/timing.js's PHASES has them all). */
const PHASES = ["to-worker", "episode", "to-page", "draw"];

const ctx = servePageAndBrowser();

const open = () => openPage(ctx.browser, ctx.server.url);

const median = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2;
};
const ms = (x) => (x == null ? "–" : x < 10 ? x.toFixed(1) : String(Math.round(x)));

test("eight plans in a row on UMaze with both models: click → planned, and where the time goes", async () => {
  const { page, errors } = await open();
  await waitReady(page, "umaze");
  const readyAt = await page.evaluate(() => performance.getEntriesByName("straightedge.ready")[0]?.startTime ?? null);
  assert.equal(await demo(page).locator("select[name=models]").inputValue(), "both", "the page opens with both models");
  await setSelect(page, "planner", "gd");
  await setSelect(page, "loop", "open-loop");
  const case0 = await demo(page).evaluate((el) => [el.start, el.goal]);
  const planned = [];
  for (let i = 0; i < PLANS; i++) planned.push(await plan(page));
  const { plans, warmup } = await perfSummary(page);
  const mine = plans.slice(-PLANS);

  // Behaviour: both models drawn every time, the same case planned the same, every phase timed.
  for (const [i, p] of planned.entries()) {
    assert.deepEqual(p.results.map((r) => r.variant), ["straight", "plain"], `plan ${i + 1}`);
    assert.deepEqual(p.results.map((r) => r.success), planned[0].results.map((r) => r.success), `plan ${i + 1} differs from the first`);
    assert.ok(p.ms > 0 && p.firstMs > 0 && p.firstMs <= p.ms, `plan ${i + 1}: ${p.firstMs} / ${p.ms} ms`);
  }
  assert.deepEqual(await demo(page).evaluate((el) => [el.start, el.goal]), case0, "planning moved the start or the goal");
  assert.equal(mine.length, PLANS);
  for (const p of mine) for (const phase of PHASES) assert.ok(p.phases[phase] >= 0, `plan ${p.plan} has no ${phase} phase: ${JSON.stringify(p.phases)}`);
  const measures = await page.evaluate(() => performance.getEntriesByType("measure").map((m) => m.name).filter((n) => n.startsWith("straightedge.plan")));
  assert.equal(measures.filter((n) => n === "straightedge.plan").length, PLANS, "one straightedge.plan measure per plan");
  for (const phase of PHASES) assert.ok(measures.includes(`straightedge.plan.${phase}`), `no straightedge.plan.${phase} measure on the timeline`);

  // The figures.
  const names = [...new Set(mine.flatMap((p) => Object.keys(p.phases)))];
  const warm = await page.evaluate(() => performance.getEntriesByName("straightedge.warmup")[0]?.duration ?? null);
  console.log(`# page ready ${ms(readyAt)} ms after navigation, of which the warm-up ${ms(warm)} ms (rounds of both models' plans: ${warmup?.rounds?.map(ms).join(", ") ?? warmup?.error} ms)`);
  console.log(`# plan | click → planned | first model drawn | ${names.join(" | ")}   (ms; per-model phases summed over both)`);
  for (const p of mine) console.log(`# ${p.plan} | ${ms(p.ms)} | ${ms(p.firstMs)} | ${names.map((n) => ms(p.phases[n])).join(" | ")}`);
  const rest = mine.slice(1).map((p) => p.ms);
  const m = median(rest);
  console.log(`# click → planned: first ${ms(mine[0].ms)} ms; plans 2–${PLANS}: median ${ms(m)} ms (${rest.map(ms).join(", ")}); first / median ${(mine[0].ms / m).toFixed(2)}`);
  console.log(`# median phases of plans 2–${PLANS}: ${names.map((n) => `${n} ${ms(median(mine.slice(1).map((p) => p.phases[n] ?? 0)))}`).join(", ")}`);
  const media = mine.map((p) => p.mediaMs).filter((x) => x != null);
  if (media.length) console.log(`# the pictures (imagined rollout, playback frames) drawn after the click: median ${ms(median(media))} ms (${media.map(ms).join(", ")})`);
  console.log(`# planner in wasm: ${planned.map((p) => p.results.map((r) => ms(r.planMs)).join("/")).join(", ")} ms (straight/plain)`);
  assert.deepEqual(errors, []);
  await page.close();
});

test("the action-space landscape of one model on UMaze", async () => {
  const { page, errors } = await open();
  await waitReady(page, "umaze");
  await setSelect(page, "models", "straight");
  await setSelect(page, "planner", "gd");
  await plan(page);
  // On an idle page: the scene's first heatmaps (which share a helper worker) are drawn.
  await page.waitForFunction(() => Number(document.querySelector("straightedge-demo").dataset.heatmaps) >= 1, null, { timeout: 3 * TIMEOUT });
  const helpers = await demo(page).evaluate((el) => el.helpers.size);
  await demo(page).locator("button[name=landscape]").click();
  await page.waitForFunction(() => ["done", "error"].includes(document.querySelector("straightedge-demo").dataset.landscape), null, { timeout: 3 * TIMEOUT });
  assert.equal(await page.evaluate(() => document.querySelector("straightedge-demo").dataset.landscape), "done");
  const [m] = await page.evaluate(() => performance.getEntriesByName("straightedge.landscape").map((e) => ({ ms: e.duration, ...e.detail })));
  assert.equal(m.variant, "straight");
  console.log(`# landscape (${m.side} × ${m.side}, the straightened model): ${ms(m.ms)} ms from the request to the last cell, in ${helpers} helper workers (wasm ${ms(m.wasmMs)} ms, summed over them)`);
  assert.equal(await page.evaluate(() => document.querySelector("straightedge-demo").shadowRoot.querySelector(".land figure[data-kind=straight]")?.dataset.drawn), "true");
  assert.deepEqual(errors, []);
  await page.close();
});
