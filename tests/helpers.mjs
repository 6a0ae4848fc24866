// Shared helpers for the end-to-end tests: a static server for www/ on a free loopback port,
// headless Debian Chromium through playwright-core, and the nodejs wasm package.
import { spawn } from "node:child_process";
import { before, after } from "node:test";
import { createServer } from "node:net";
import { mkdtempSync, mkdirSync, readFileSync, symlinkSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { createRequire } from "node:module";

export const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..");
export const ARTIFACTS = join(ROOT, "tests", "artifacts");
/** weights/manifest.json: the one place the tests read it (a copy to change: structuredClone). */
export const MANIFEST = Object.freeze(JSON.parse(readFileSync(join(ROOT, "weights", "manifest.json"), "utf8")));
/** The manifest entry of `env`'s shipped `variant` model (of `latent` latents, global unless said). */
export const shippedEntry = (env, variant, latent = "global") => MANIFEST.models.find((m) => m.env === env && m.variant === variant && (m.latent ?? "global") === latent);
mkdirSync(ARTIFACTS, { recursive: true });

/** The nodejs build of the wasm package (built by scripts/test.sh into pkg-node/). */
export function loadNodePackage() {
  return createRequire(import.meta.url)(join(ROOT, "pkg-node", "straightedge.js"));
}

function freePort() {
  return new Promise((resolve, reject) => {
    const srv = createServer();
    srv.once("error", reject);
    srv.listen(0, "127.0.0.1", () => {
      const { port } = srv.address();
      srv.close(() => resolve(port));
    });
  });
}

const MIME = {
  ".html": "text/html; charset=utf-8",
  ".js": "text/javascript; charset=utf-8",
  ".mjs": "text/javascript; charset=utf-8",
  ".css": "text/css; charset=utf-8",
  ".json": "application/json",
  ".svg": "image/svg+xml",
  ".png": "image/png",
  ".wasm": "application/wasm",
};

/**
 * Serves `dir` on 127.0.0.1 the way a production web host does: gzip `Content-Encoding` when
 * the browser accepts it (Python's http.server, which `scripts/demo.sh` uses, never compresses).
 * Returns { url, stop }.
 */
export async function serveGzip(dir) {
  const { createServer: createHttp } = await import("node:http");
  const { readFile, stat } = await import("node:fs/promises");
  const { gzipSync } = await import("node:zlib");
  const { extname, normalize, sep } = await import("node:path");
  const gzipped = new Map();
  const server = createHttp(async (req, res) => {
    try {
      const path = decodeURIComponent(new URL(req.url, "http://x").pathname);
      let file = normalize(join(dir, path));
      if (file !== dir && !file.startsWith(dir + sep)) throw Object.assign(new Error("outside"), { code: "ENOENT" });
      if ((await stat(file)).isDirectory()) file = join(file, "index.html");
      const body = await readFile(file);
      const headers = { "content-type": MIME[extname(file)] ?? "application/octet-stream", "cache-control": "no-cache" };
      let out = body;
      if (/\bgzip\b/.test(req.headers["accept-encoding"] ?? "")) {
        if (!gzipped.has(file)) gzipped.set(file, gzipSync(body, { level: 6 }));
        out = gzipped.get(file);
        headers["content-encoding"] = "gzip";
      }
      headers["content-length"] = out.length;
      res.writeHead(200, headers);
      res.end(req.method === "HEAD" ? undefined : out);
    } catch (e) {
      res.writeHead(e.code === "ENOENT" || e.code === "ENOTDIR" ? 404 : 500, { "content-type": "text/plain" });
      res.end(String(e.message));
    }
  });
  const port = await freePort();
  await new Promise((resolve) => server.listen(port, "127.0.0.1", resolve));
  return { url: `http://127.0.0.1:${port}/`, stop: () => server.close() };
}

/** Serves `dir` on 127.0.0.1 with Python's http.server (as scripts/demo.sh does); returns { url, stop }. */
export async function serve(dir) {
  const port = await freePort();
  const proc = spawn("python3", ["-m", "http.server", "--bind", "127.0.0.1", String(port), "--directory", dir], {
    stdio: "ignore",
  });
  const url = `http://127.0.0.1:${port}/`;
  for (let i = 0; i < 100; i++) {
    try {
      await fetch(url, { signal: AbortSignal.timeout(2000) });
      return { url, stop: () => proc.kill() };
    } catch {
      await new Promise((r) => setTimeout(r, 100));
    }
  }
  proc.kill();
  throw new Error(`static server on port ${port} did not start`);
}

/**
 * Headless Chromium with a fresh profile; returns the persistent context. `args` adds switches
 * (e.g. `--host-resolver-rules` to reach the loopback server under a non-local host name).
 */
export async function launchBrowser({ args = [] } = {}) {
  const { chromium } = await import("playwright-core");
  return chromium.launchPersistentContext(mkdtempSync(join(tmpdir(), "straightedge-chromium-")), {
    executablePath: "/usr/bin/chromium",
    headless: true,
    args: [
      "--headless",
      "--no-sandbox",
      "--disable-gpu",
      "--disable-quic",
      "--no-first-run",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      ...args,
    ],
  });
}

/**
 * For a test file driving the page: www/ served as a production host serves it (`serveGzip`) and
 * headless Chromium, started before the file's tests and stopped after them. Returns
 * `{ server, browser }`, filled in once they have started.
 */
export function servePageAndBrowser() {
  const ctx = { server: null, browser: null };
  before(async () => {
    ctx.server = await serveGzip(join(ROOT, "www"));
    ctx.browser = await launchBrowser();
  });
  after(async () => {
    await ctx.browser?.close();
    ctx.server?.stop();
  });
  return ctx;
}

/**
 * A new page of `browser` at `url`, `width` × `height`, collecting its console errors and
 * uncaught exceptions in `errors`: `{ page, errors }`.
 */
export async function openPage(browser, url, { width = 1280, height = 1800 } = {}) {
  const page = await browser.newPage();
  await page.setViewportSize({ width, height });
  const errors = [];
  page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
  page.on("pageerror", (e) => errors.push(e.message));
  await page.goto(url);
  return { page, errors };
}

/**
 * A new page showing an empty document at `base` + "blank.html" (answered by the test, not the
 * server), so a worker started from it has the site's origin without the demo running beside it.
 */
export async function openBlankPage(browser, base) {
  const page = await browser.newPage();
  const url = new URL("blank.html", base).href;
  await page.route(url, (route) => route.fulfill({ contentType: "text/html", body: "<!doctype html><title>worker host</title>" }));
  await page.goto(url);
  return page;
}

/**
 * Starts `workerUrl` (www/worker.js) in `page` as a module Worker and installs `window.__ask`,
 * which posts a message and settles with the worker's final reply (`error` or `complete`), or
 * rejects after a timeout. Replies with `id: null` answer messages without a usable id, in order.
 * Uncaught errors in the worker are collected in `window.__workerErrors`.
 */
export async function startWorker(page, workerUrl) {
  await page.evaluate((url) => {
    const worker = new Worker(url, { type: "module" });
    const byId = new Map();
    const anonymous = [];
    window.__workerErrors = [];
    worker.onerror = (e) => {
      e.preventDefault();
      window.__workerErrors.push(e.message || "error event");
    };
    worker.onmessageerror = () => window.__workerErrors.push("messageerror");
    worker.onmessage = ({ data }) => {
      if (data?.status === "progress") return;
      const waiter = data?.id === null ? anonymous.shift() : byId.get(data?.id);
      if (data?.id !== null) byId.delete(data?.id);
      waiter?.(data);
    };
    window.__ask = (msg, ms) =>
      new Promise((resolve, reject) => {
        const usable = msg !== null && typeof msg === "object" && !Array.isArray(msg) && (Number.isFinite(msg.id) || (typeof msg.id === "string" && msg.id !== ""));
        const timer = setTimeout(() => {
          if (usable) byId.delete(msg.id);
          else anonymous.splice(anonymous.indexOf(done), 1);
          reject(new Error(`the worker sent no reply within ${ms} ms`));
        }, ms);
        const done = (reply) => {
          clearTimeout(timer);
          resolve(reply);
        };
        if (usable) byId.set(msg.id, done);
        else anonymous.push(done);
        worker.postMessage(msg);
      });
  }, workerUrl);
}

/** Posts `msg` to the worker of `startWorker`; resolves with its reply, rejects after `ms`. */
export function ask(page, msg, ms = 60_000) {
  return page.evaluate(([m, t]) => window.__ask(m, t), [msg, ms]);
}

/**
 * Writes `dir/tampered/`: the shipped weights (symlinked) under a manifest whose sha256 for the
 * `env` / `variant` model is wrong, so loading that model must fail its integrity check.
 */
export function writeTamperedWeights(dir, env, variant) {
  const manifest = structuredClone(MANIFEST);
  const tampered = join(dir, "tampered");
  mkdirSync(tampered);
  for (const m of manifest.models) {
    if (m.env === env && m.variant === variant) m.sha256 = "0".repeat(64);
    symlinkSync(join(ROOT, "weights", m.file), join(tampered, m.file));
  }
  writeFileSync(join(tampered, "manifest.json"), JSON.stringify(manifest));
  return tampered;
}

// ── Driving the demo page (`<straightedge-demo>`) ──

/** Longest wait for anything but a plan. */
export const TIMEOUT = 60_000;
/** Longest wait for one plan (both models, MPC, on a loaded 2-core host). */
export const PLAN_TIMEOUT = 3 * TIMEOUT;

/** The page's demo element (a Playwright locator). */
export const demo = (page) => page.locator("straightedge-demo");
/** One of the element's `data-*` attributes. */
export const data = (page, key) => page.evaluate((k) => document.querySelector("straightedge-demo").dataset[k], key);
/** The text of a node in the element's shadow root ("" if there is none). */
export const shadowText = (page, sel) => page.evaluate((s) => document.querySelector("straightedge-demo").shadowRoot.querySelector(s)?.textContent ?? "", sel);

/** Waits until the element shows `env` with its models loaded (`data-state` ready). */
export async function waitReady(page, env) {
  await page.waitForFunction(
    (e) => {
      const el = document.querySelector("straightedge-demo");
      return el?.dataset.env === e && el.dataset.state === "ready" && el.dataset.models !== undefined;
    },
    env,
    { timeout: TIMEOUT },
  );
}

/** Chooses `value` in the element's `<select name=…>`. */
export async function setSelect(page, name, value) {
  await demo(page).locator(`select[name=${name}]`).selectOption(value);
}

/**
 * Presses Plan (or does `press`) and waits for the result; returns the `planned` event detail
 * (with `at`, when it came, page clock). Fails on an error shown by the element, or after
 * PLAN_TIMEOUT without a result.
 */
export async function plan(page, press = () => demo(page).locator("button[name=plan]").click()) {
  const planned = page.evaluate(
    (ms) =>
      new Promise((resolve, reject) => {
        const el = document.querySelector("straightedge-demo");
        const finish = (settle, value) => {
          clearTimeout(timer);
          obs.disconnect();
          el.removeEventListener("planned", onPlanned);
          settle(value);
        };
        const onPlanned = (e) => finish(resolve, { ...e.detail, at: performance.now() });
        const obs = new MutationObserver(() => el.dataset.state === "error" && finish(reject, new Error(el.dataset.error)));
        const timer = setTimeout(() => finish(reject, new Error(`no plan within ${ms} ms (data-state ${el.dataset.state})`)), ms);
        el.addEventListener("planned", onPlanned);
        obs.observe(el, { attributes: true });
      }),
    PLAN_TIMEOUT,
  );
  planned.catch(() => {}); // observed below; avoids an unhandled rejection while pressing
  await press();
  return await planned;
}

/** The element's `perfSummary()` (a worker round trip), failing after TIMEOUT. */
export function perfSummary(page) {
  return demo(page).evaluate(
    (el, ms) => Promise.race([el.perfSummary(), new Promise((_, reject) => setTimeout(() => reject(new Error(`perfSummary() took over ${ms} ms`)), ms))]),
    TIMEOUT,
  );
}
