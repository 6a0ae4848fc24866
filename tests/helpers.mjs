// Shared helpers for the end-to-end tests: a static server for www/ on a free loopback port,
// headless Debian Chromium through playwright-core, and the nodejs wasm package.
import { spawn } from "node:child_process";
import { createServer } from "node:net";
import { mkdtempSync, mkdirSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { createRequire } from "node:module";

export const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..");
export const ARTIFACTS = join(ROOT, "tests", "artifacts");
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
      await fetch(url);
      return { url, stop: () => proc.kill() };
    } catch {
      await new Promise((r) => setTimeout(r, 100));
    }
  }
  proc.kill();
  throw new Error(`static server on port ${port} did not start`);
}

/** Headless Chromium with a fresh profile; returns the persistent context. */
export async function launchBrowser() {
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
    ],
  });
}
