// The in-page benchmark in headless Chromium: `el.benchmark` on 50 UMaze pairs, both twins,
// open loop, agrees episode by episode with `straightedge eval --json` on the same seed (the
// native CLI the test command's `cargo test` stage builds); bad arguments are refused with the
// API's codes; stopping resolves with the finished pairs and leaves the page usable; a case
// planned while a benchmark runs comes out as it does alone, and so does the benchmark; the
// panel runs, draws a bar per twin with its interval and McNemar p, and opens a pair as the case.
import { test } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { existsSync } from "node:fs";
import { join } from "node:path";
import { ROOT, ARTIFACTS, TIMEOUT, PLAN_TIMEOUT, servePageAndBrowser, openPage, demo, waitReady, plan, shippedEntry } from "./helpers.mjs";

const CLI = join(ROOT, "target", "debug", "straightedge");
const PAIRS = 50;
const VARIANTS = ["straight", "plain"];

const ctx = servePageAndBrowser();

async function open() {
  const opened = await openPage(ctx.browser, ctx.server.url, { height: 2400 });
  await waitReady(opened.page, "umaze");
  return opened;
}

/** `el.benchmark(spec)` in the page: its result, or `{ error, code }` if it rejected; with its ms and progress count. */
function benchmark(page, spec, { stopAfter = 0 } = {}) {
  return demo(page).evaluate(
    async (el, [spec, stopAfter, ms]) => {
      let events = 0;
      const count = () => ++events === stopAfter && el.stopBenchmark();
      el.addEventListener("benchmark-progress", count);
      const t0 = performance.now();
      try {
        const timer = new Promise((_, reject) => setTimeout(() => reject(new Error(`no benchmark result in ${ms} ms`)), ms));
        const result = await Promise.race([el.benchmark(spec), timer]);
        return { ...result, ms: performance.now() - t0, events };
      } catch (err) {
        return { error: err.message, code: err.code };
      } finally {
        el.removeEventListener("benchmark-progress", count);
      }
    },
    [spec, stopAfter, PLAN_TIMEOUT],
  );
}

function cliEval(pairs) {
  assert.ok(existsSync(CLI), `${CLI} is missing: the test command builds it (cargo test --features cli)`);
  const files = VARIANTS.map((v) => join(ROOT, "weights", shippedEntry("umaze", v).file));
  const out = execFileSync(CLI, ["eval", "--env", "umaze", "--models", files.join(","), "--mode", "open-loop", "--seeds", "0", "--episodes", String(pairs), "--json"], {
    env: { ...process.env, CANDLE_NUM_THREADS: "1" },
    stdio: ["ignore", "pipe", "ignore"],
  });
  return JSON.parse(out.toString());
}

test("el.benchmark on 50 UMaze pairs agrees with straightedge eval, episode by episode, for both twins", { timeout: 900_000 }, async () => {
  const { page, errors } = await open();
  const bad = [
    [{ env: "umaze", pairs: 0 }, "bad-argument", /pairs/],
    [{ env: "umaze", pairs: 10_000 }, "bad-argument", /pairs/],
    [{ env: "nowhere", pairs: 5 }, "bad-argument", /env must be one of/],
    [{ env: "umaze", pairs: 5, mode: "sideways" }, "bad-argument", /mode must be one of/],
    [{ env: "umaze", pairs: 5, planner: "random" }, "bad-argument", /planner must be one of/],
    [{ env: "umaze", pairs: 5, seed: NaN }, "bad-argument", /seed/],
  ];
  for (const [spec, code, text] of bad) {
    const r = await benchmark(page, spec);
    assert.equal(r.code, code, `${JSON.stringify(spec)}: ${JSON.stringify(r)}`);
    assert.match(r.error, text);
  }

  // The page opened on the benchmark's pair 0 of seed 0, by its stated rule.
  const opening = await demo(page).evaluate((el) => ({ start: el.start, goal: el.goal }));
  assert.match(await demo(page).locator(".hint").textContent(), /first evaluation pair of seed 0/);

  const r = await benchmark(page, { env: "umaze", pairs: PAIRS, seed: 0, mode: "open-loop", planner: "gd" });
  assert.deepEqual(opening.start.map(Math.fround), r.pairs[0].start.map(Math.fround), "the opening case is pair 0");
  assert.deepEqual(opening.goal.map(Math.fround), r.pairs[0].goal.map(Math.fround));
  assert.ok(!r.error, r.error);
  assert.equal(r.pairs.length, PAIRS);
  assert.equal(r.events, PAIRS, "one benchmark-progress per pair");
  assert.deepEqual(r.results.map((x) => x.variant), VARIANTS);
  const cli = cliEval(PAIRS);
  cli.pairs[0].forEach((p, i) => assert.deepEqual(r.pairs[i].start.map(Math.fround), p.start.map(Math.fround), `pair ${i}: the CLI's start`));
  for (const [k, x] of r.results.entries()) {
    const native = cli.results[k].per_seed[0].success;
    const differ = x.successes.map((s, i) => (s === native[i] ? null : { pair: i, page: s, cli: native[i] })).filter(Boolean);
    console.log(`# ${x.variant}: ${PAIRS - differ.length} of ${PAIRS} as the CLI's, ${x.successes.filter(Boolean).length} successes${differ.length ? `; differing: ${JSON.stringify(differ)}` : ""}`);
    assert.ok((PAIRS - differ.length) / PAIRS >= 0.96, JSON.stringify(differ));
  }
  // A figure, not a target this test holds (docs/performance.md has the benchmark's).
  console.log(`# ${PAIRS} pairs, both twins, open loop: ${(r.ms / 1000).toFixed(1)} s in the page`);

  // Stopped after 3 pairs: it resolves with what both twins finished, and the page still plans.
  const stopped = await benchmark(page, { env: "umaze", pairs: 40, seed: 0 }, { stopAfter: 3 });
  assert.ok(!stopped.error, stopped.error);
  assert.equal(stopped.stopped, true);
  assert.ok(stopped.pairs.length >= 3 && stopped.pairs.length < 40, `${stopped.pairs.length} pairs`);
  for (const x of stopped.results) {
    assert.equal(x.successes.length, stopped.pairs.length);
    assert.deepEqual(x.successes, r.results.find((y) => y.variant === x.variant).successes.slice(0, stopped.pairs.length), "the same pairs, the same outcomes");
  }

  // A case planned while a benchmark runs: the same plan as alone, and the benchmark's outcomes unchanged.
  await demo(page).locator("select[name=models]").selectOption("both");
  const alone = await plan(page);
  const during = benchmark(page, { env: "umaze", pairs: 12, seed: 0 });
  const busy = await plan(page);
  const after = await during;
  assert.ok(!after.error, after.error);
  assert.deepEqual(busy.results.map((x) => Array.from(x.finalState)), alone.results.map((x) => Array.from(x.finalState)), "the case planned during a benchmark");
  for (const x of after.results) assert.deepEqual(x.successes, r.results.find((y) => y.variant === x.variant).successes.slice(0, 12), `${x.variant}: the benchmark beside a plan`);
  assert.deepEqual(errors, []);
  await page.close();
});

test("the benchmark panel: Run draws both twins' bars with intervals and McNemar p; a pair opens as the case; its settings are in the link", { timeout: 600_000 }, async () => {
  const { page, errors } = await open();
  const panel = demo(page).locator("section.bench");
  // Out of the panel's range: refused, saying why, nothing run.
  await panel.locator("input[name=bench-pairs]").fill("5");
  await panel.locator("button[name=bench-run]").click();
  assert.equal(await panel.getAttribute("data-state"), "refused");
  assert.match(await panel.locator(".bcount").textContent(), /pairs must be a whole number from 10 to 250/);
  await panel.locator("input[name=bench-pairs]").fill("20");
  await panel.locator("input[name=bench-seed]").fill("0");
  await panel.locator("button[name=bench-run]").click();
  await page.waitForFunction(() => ["done", "failed"].includes(document.querySelector("straightedge-demo").shadowRoot.querySelector("section.bench").dataset.state), null, { timeout: PLAN_TIMEOUT });
  assert.equal(await panel.getAttribute("data-state"), "done", await panel.locator(".bcount").textContent());
  // The references come with the final draw.
  await page.waitForFunction(() => /RESULTS\.md/.test(document.querySelector("straightedge-demo").shadowRoot.querySelector(".bbars").textContent), null, { timeout: TIMEOUT });
  const rows = panel.locator(".brow");
  assert.equal(await rows.count(), 2);
  for (const v of VARIANTS) {
    const text = await panel.locator(`.brow[data-variant=${v}]`).textContent();
    assert.match(text, /\d+ \/ 20 = [\d.]+ %/);
    assert.match(text, /95 % [\d.]+ %–[\d.]+ %/);
    assert.match(text, /paper [\d.]+ %/);
    assert.match(text, /the CLI on these 20 pairs: \d+ of 20/);
  }
  assert.match(await panel.locator(".bstat").textContent(), /McNemar p = /);
  assert.equal(await panel.locator(".bpairs li").count(), 20);
  await panel.screenshot({ path: join(ARTIFACTS, "benchmark-panel.png") });

  // Pair 7 opens as the case on show and is planned.
  const pair = await demo(page).evaluate(async (el) => (await el.benchmark({ env: "umaze", pairs: 8, seed: 0 })).pairs[7]);
  const planned = await plan(page, () => panel.locator("li[data-pair='7']").click());
  assert.equal(planned.results.length >= 1, true);
  const start = await demo(page).evaluate((el) => el.start);
  assert.deepEqual(start.map(Math.fround), pair.start.map(Math.fround));
  // The panel's settings travel in the link.
  const text = await demo(page).evaluate((el) => el.caseText);
  assert.match(text, /bench=umaze,20,0,open-loop,gd/);
  assert.deepEqual(errors, []);
  await page.close();
});
