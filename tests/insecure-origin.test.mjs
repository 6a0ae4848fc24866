// The weights' digests are checked in Rust (`Model.fromManifest`), so an origin without
// crypto.subtle (plain http on a host that is not localhost) checks them as any other: the
// UMaze models load, a file whose manifest digest is wrong is refused.
import { test } from "node:test";
import assert from "node:assert/strict";
import { mkdtempSync, readFileSync, readdirSync, symlinkSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { ROOT, MANIFEST, serveGzip, launchBrowser, startWorker, ask, writeTamperedWeights } from "./helpers.mjs";

test("on a plain-http origin without crypto.subtle the weights are checked in Rust", { timeout: 300_000 }, async () => {
  // A site with the demo and a copy of the weights whose manifest lists a wrong digest for one.
  const dir = mkdtempSync(join(tmpdir(), "straightedge-insecure-"));
  for (const name of readdirSync(join(ROOT, "www"))) symlinkSync(join(ROOT, "www", name), join(dir, name));
  const manifest = MANIFEST;
  writeTamperedWeights(dir, "umaze", "plain");
  // Served, not answered by the test: Chromium blocks an insecure page with no address of its
  // own from loading its worker from the loopback server.
  writeFileSync(join(dir, "blank.html"), "<!doctype html><title>worker host</title>");
  const server = await serveGzip(dir);
  // A host name that is not localhost: Chromium treats its plain-http pages as insecure.
  const port = new URL(server.url).port;
  const browser = await launchBrowser({ args: ["--host-resolver-rules=MAP straightedge.test 127.0.0.1"] });
  try {
    const base = `http://straightedge.test:${port}/`;
    const page = await browser.newPage();
    await page.goto(`${base}blank.html`);
    assert.deepEqual(await page.evaluate(() => [isSecureContext, typeof crypto.subtle]), [false, "undefined"]);
    await startWorker(page, `${base}worker.js`);
    const t0 = Date.now();
    const good = await ask(page, { id: 1, command: "load", env: "umaze", variants: ["straight", "plain"], weights: `${base}weights/` }, 120_000);
    assert.equal(good.error, undefined, `${good.code}: ${good.error}`);
    assert.deepEqual(good.output.loaded.map((m) => [m.variant, m.cached]), [["straight", false], ["plain", false]]);
    const mb = manifest.models.filter((m) => m.env === "umaze").reduce((sum, m) => sum + m.bytes, 0) / 1e6;
    console.log(`# the two UMaze weights files (${mb.toFixed(1)} MB) checked in Rust and loaded in ${Date.now() - t0} ms`);
    const refused = await ask(page, { id: 2, command: "load", env: "umaze", variants: ["plain"], weights: `${base}tampered/` }, 120_000);
    assert.equal(refused.code, "integrity", JSON.stringify(refused));
    assert.match(refused.error, /umaze-global-plain\.safetensors: sha256 [0-9a-f]{64} does not match the manifest's 0{64}/);
    assert.deepEqual(await page.evaluate(() => window.__workerErrors), []);
  } finally {
    await browser.close();
    server.stop();
  }
});
