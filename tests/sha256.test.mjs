// The JS SHA-256 of www/worker.js, used where crypto.subtle is missing (plain http on a host that
// is not localhost), gives the standard digests; and on such an origin the worker checks the
// weights with it: the UMaze models load, a file whose manifest digest is wrong is refused.
import { test } from "node:test";
import assert from "node:assert/strict";
import { createHash } from "node:crypto";
import { mkdtempSync, readFileSync, readdirSync, symlinkSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { ROOT, serveGzip, launchBrowser, startWorker, ask, writeTamperedWeights } from "./helpers.mjs";

/** `sha256Fallback` taken from the worker's source (the worker itself only runs in a browser). */
function fallbackFromWorker() {
  const src = readFileSync(join(ROOT, "www", "worker.js"), "utf8");
  const at = src.indexOf("function sha256Fallback(");
  assert.ok(at >= 0, "www/worker.js has no function sha256Fallback");
  let depth = 0;
  let end = src.indexOf("{", at);
  for (; end < src.length; end++) {
    if (src[end] === "{") depth++;
    else if (src[end] === "}" && --depth === 0) break;
  }
  return new Function(`${src.slice(at, end + 1)}\nreturn sha256Fallback;`)();
}

/** 2^20 bytes of a pattern that is not periodic in 64-byte blocks. */
function megabyte() {
  const b = new Uint8Array(1 << 20);
  for (let i = 0; i < b.length; i++) b[i] = (i * 31 + (i >>> 11)) & 255;
  return b;
}

test("the fallback SHA-256 gives the standard digests", () => {
  const sha256 = fallbackFromWorker();
  const text = (s) => new TextEncoder().encode(s);
  // FIPS 180-2 examples and `sha256sum` of megabyte().
  assert.equal(sha256(new Uint8Array(0)), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  assert.equal(sha256(text("abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  assert.equal(sha256(text("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")), "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  assert.equal(sha256(new Uint8Array(1_000_000).fill(0x61)), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  assert.equal(sha256(megabyte()), "fe4abab428e3f5a9c88e3682c2c21c1857b089d71f09086585e4cdf2ec5b625b");
  // Every length around the padding boundaries (55/56 bytes: the length field spills into a
  // second block), against Node's crypto.
  const bytes = megabyte();
  for (const n of [1, 54, 55, 56, 57, 63, 64, 65, 119, 120, 127, 128, 129, 1000, 4095, 4096, 65537]) {
    const part = bytes.subarray(n, 2 * n); // an offset view, as a fetched chunk can be
    assert.equal(sha256(part), createHash("sha256").update(part).digest("hex"), `${n} bytes`);
  }
});

test("on a plain-http origin without crypto.subtle the worker checks the weights with the fallback", { timeout: 300_000 }, async () => {
  // A site with the demo and a copy of the weights whose manifest lists a wrong digest for one.
  const dir = mkdtempSync(join(tmpdir(), "straightedge-insecure-"));
  for (const name of readdirSync(join(ROOT, "www"))) symlinkSync(join(ROOT, "www", name), join(dir, name));
  const manifest = JSON.parse(readFileSync(join(ROOT, "weights", "manifest.json"), "utf8"));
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
    console.log(`# the two UMaze weights files (${mb.toFixed(1)} MB) checked by the JS SHA-256 and loaded in ${Date.now() - t0} ms`);
    const refused = await ask(page, { id: 2, command: "load", env: "umaze", variants: ["plain"], weights: `${base}tampered/` }, 120_000);
    assert.equal(refused.code, "integrity", JSON.stringify(refused));
    assert.match(refused.error, /umaze-global-plain\.safetensors: sha256 [0-9a-f]{12}… does not match the manifest's 000000000000…/);
    assert.deepEqual(await page.evaluate(() => window.__workerErrors), []);
  } finally {
    await browser.close();
    server.stop();
  }
});
