// The served page in headless Chromium: it loads the wasm package, renders the default
// environment on a canvas, switches environments, and logs no console errors.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { join } from "node:path";
import { ROOT, ARTIFACTS, serve, launchBrowser } from "./helpers.mjs";

let server, browser;
before(async () => {
  server = await serve(join(ROOT, "www"));
  browser = await launchBrowser();
});
after(async () => {
  await browser?.close();
  server?.stop();
});

async function canvasColours(page) {
  return page.evaluate(() => {
    const c = document.getElementById("view");
    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    const seen = new Set();
    for (let i = 0; i < d.length; i += 4 * 97) seen.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
    return seen.size;
  });
}

test("the page loads, renders UMaze, and switches to PushT without errors", async () => {
  const page = await browser.newPage();
  const errors = [];
  page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
  page.on("pageerror", (e) => errors.push(e.message));
  await page.goto(server.url);
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("umaze"));
  assert.ok((await canvasColours(page)) >= 3, "canvas is blank");
  await page.screenshot({ path: join(ARTIFACTS, "page-umaze.png") });
  await page.selectOption("#env", "pusht");
  await page.waitForFunction(() => document.getElementById("status").textContent.startsWith("pusht"));
  assert.ok((await canvasColours(page)) >= 3, "PushT canvas is blank");
  await page.screenshot({ path: join(ARTIFACTS, "page-pusht.png") });
  assert.deepEqual(errors, []);
  await page.close();
});
