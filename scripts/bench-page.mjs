// Benchmark of the in-page benchmark, in headless Chromium (the test command's set-up installs
// it): `el.benchmark` on PAIRS UMaze pairs of seed 0, both twins, open loop, with the twins in
// one worker and in a worker each, runs interleaved; prints each run's seconds and the medians
// as JSON. Run it on an idle machine (docs/performance.md has the figures).
// Usage: node scripts/bench-page.mjs [pairs] [runs]   (needs www/pkg and tests/node_modules)
import { dirname, join } from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..");
const { serveGzip, launchBrowser, waitReady } = await import(pathToFileURL(join(ROOT, "tests", "helpers.mjs")).href);
const pairs = Number(process.argv[2] ?? 50);
const runs = Number(process.argv[3] ?? 3);

const server = await serveGzip(join(ROOT, "www"));
const browser = await launchBrowser();
try {
  const page = await browser.newPage();
  await page.goto(server.url);
  await waitReady(page, "umaze");
  const seconds = { 1: [], 2: [] };
  for (let r = 0; r < runs; r++) {
    for (const workers of [1, 2]) {
      const s = await page.locator("straightedge-demo").evaluate(async (el, [n, w]) => {
        await el.benchmark({ env: "umaze", pairs: 2, seed: 1, workers: w }); // each pool's workers loaded and warm
        const t = performance.now();
        const res = await el.benchmark({ env: "umaze", pairs: n, seed: 0, workers: w });
        if (res.pairs.length !== n) throw new Error(`${res.pairs.length} of ${n} pairs`);
        return (performance.now() - t) / 1000;
      }, [pairs, workers]);
      seconds[workers].push(s);
      console.error(`run ${r + 1}, ${workers} worker${workers > 1 ? "s" : ""}: ${s.toFixed(2)} s`);
    }
  }
  const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)];
  console.log(JSON.stringify({ env: "umaze", pairs, mode: "open-loop", planner: "gd", seconds, median: { 1: median(seconds[1]), 2: median(seconds[2]) } }));
} finally {
  await browser.close();
  server.stop();
}
