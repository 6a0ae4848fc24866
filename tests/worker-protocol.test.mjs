// Hostile messages to www/worker.js in headless Chromium: the worker checks every message before
// acting on it. Junk of every kind (non-objects, missing ids, inherited or unknown command
// names, missing, mistyped, unknown and out-of-list arguments, out-of-range planner options, a
// `load` without env) is answered by `{ id, error, code }` naming the bad thing, never by an
// uncaught exception; and the UMaze models loaded before the junk still plan afterwards,
// exactly as before it.
import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { join } from "node:path";
import { ROOT, serveGzip, launchBrowser, openBlankPage, startWorker, ask } from "./helpers.mjs";

/** A UMaze pair (as in browser.test.mjs) and the state of the same length inside the U's wall. */
const START = [0.7, 2.7, 0, 0];
const GOAL = [0.85, 0.8, 0, 0];
const INSIDE_WALL = [2, 1, 0, 0];
const REPLY_MS = 60_000;

let server, browser, page, weights;
before(async () => {
  server = await serveGzip(join(ROOT, "www"));
  browser = await launchBrowser();
  weights = new URL("weights/", server.url).href;
});
after(async () => {
  await browser?.close();
  server?.stop();
});

let nextId = 1;
/** Sends `args` as a request with a fresh id; returns the reply. */
const request = (args) => ask(page, { id: nextId++, ...args }, REPLY_MS);
const plan = (variants) => request({ command: "plan", env: "umaze", variants, start: START, goal: GOAL, options: { planner: "gd" }, mode: "open-loop" });

/**
 * Junk with an id: [what it is, message without id, expected code, text the error must name];
 * "WEIGHTS" stands for the weights URL. `code: null` marks a refusal by the wasm package, whose
 * errors carry no code of their own yet: any code but "internal" and "trap" is accepted there,
 * the named field is not negotiable.
 */
const JUNK = [
  ["no command", {}, "bad-message", "command"],
  ["a numeric command", { command: 5 }, "bad-message", "command"],
  ["an array as command", { command: ["plan"] }, "bad-message", "command"],
  ["an inherited name: toString", { command: "toString" }, "unknown-command", "toString"],
  ["an inherited name: constructor", { command: "constructor" }, "unknown-command", "constructor"],
  ["an inherited name: __proto__", { command: "__proto__" }, "unknown-command", "__proto__"],
  ["an inherited name: hasOwnProperty", { command: "hasOwnProperty" }, "unknown-command", "hasOwnProperty"],
  ["an inherited name: valueOf", { command: "valueOf" }, "unknown-command", "valueOf"],
  ["an unknown command", { command: "launchMissiles" }, "unknown-command", "launchMissiles"],
  ["an empty command name", { command: "" }, "unknown-command", '""'],
  ["envInfo without env", { command: "envInfo" }, "bad-argument", "env"],
  ["envInfo with a numeric env", { command: "envInfo", env: 3 }, "bad-argument", "env"],
  ["envInfo with an unknown env", { command: "envInfo", env: "bogus" }, "bad-argument", "env"],
  ["envInfo with an inherited env name", { command: "envInfo", env: "toString" }, "bad-argument", "env"],
  ["an argument the command does not take", { command: "envInfo", env: "umaze", colour: "red" }, "bad-argument", "colour"],
  ["init with an argument", { command: "init", verbose: true }, "bad-argument", "verbose"],
  ["load without env", { command: "load", variants: ["straight"] }, "bad-argument", "env"],
  ["load with nothing", { command: "load" }, "bad-argument", "env"],
  ["load with variants a string", { command: "load", env: "umaze", variants: "straight", weights: "WEIGHTS" }, "bad-argument", "variants"],
  ["load with an unknown variant", { command: "load", env: "umaze", variants: ["bendy"], weights: "WEIGHTS" }, "bad-argument", "variants"],
  ["load with no variants", { command: "load", env: "umaze", variants: [], weights: "WEIGHTS" }, "bad-argument", "variants"],
  ["load without weights", { command: "load", env: "umaze", variants: ["straight"] }, "bad-argument", "weights"],
  ["load with a relative weights URL", { command: "load", env: "umaze", variants: ["straight"], weights: "weights/" }, "bad-argument", "weights"],
  ["load with an unknown latent", { command: "load", env: "umaze", variants: ["straight"], weights: "WEIGHTS", latent: "fancy" }, "bad-argument", "latent"],
  ["load of another env with a bad variant", { command: "load", env: "wall", variants: ["straight", 7], weights: "WEIGHTS" }, "bad-argument", "variants"],
  ["plan with an unknown mode", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, mode: "bogus" }, "bad-argument", "mode"],
  ["plan with a numeric mode", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, mode: 1 }, "bad-argument", "mode"],
  ["plan with variants a string", { command: "plan", env: "umaze", variants: "straight", start: START, goal: GOAL }, "bad-argument", "variants"],
  ["plan with a repeated variant", { command: "plan", env: "umaze", variants: ["straight", "straight"], start: START, goal: GOAL }, "bad-argument", "variants"],
  ["plan with variants an object", { command: "plan", env: "umaze", variants: { 0: "straight", length: 1 }, start: START, goal: GOAL }, "bad-argument", "variants"],
  ["plan with an unknown planner", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, options: { planner: "magic" } }, "bad-argument", "planner"],
  ["plan with options a string", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, options: "fast" }, "bad-argument", "options"],
  ["plan with options an array", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, options: [1, 2] }, "bad-argument", "options"],
  ["plan without start", { command: "plan", env: "umaze", variants: ["straight"], goal: GOAL }, "bad-argument", "start"],
  ["plan with start a string", { command: "plan", env: "umaze", variants: ["straight"], start: "0.7,2.7,0,0", goal: GOAL }, "bad-argument", "start"],
  ["plan with a short start", { command: "plan", env: "umaze", variants: ["straight"], start: [0.7, 2.7], goal: GOAL }, "bad-argument", "start"],
  ["plan with a NaN in start", { command: "plan", env: "umaze", variants: ["straight"], start: [NaN, 2.7, 0, 0], goal: GOAL }, "bad-argument", "start"],
  ["plan with a string in goal", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: [0.85, "0.8", 0, 0] }, "bad-argument", "goal"],
  ["plan with an infinite goal", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: [Infinity, 0.8, 0, 0] }, "bad-argument", "goal"],
  ["plan with horizon 0", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, options: { horizon: 0 } }, null, "horizon"],
  ["plan with a misspelt option", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, options: { stepz: 3 } }, null, "stepz"],
  ["plan with an MPC option in open loop", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, options: { budget: 3 } }, null, "budget"],
  ["plan with a negative aggWeight", { command: "plan", env: "umaze", variants: ["straight"], start: START, goal: GOAL, options: { planner: "cem", aggWeight: -1 } }, null, "aggWeight"],
  ["plan with a start inside a wall", { command: "plan", env: "umaze", variants: ["straight"], start: INSIDE_WALL, goal: GOAL }, null, "wall"],
  ["render with a string size", { command: "render", env: "umaze", state: START, size: "big" }, "bad-argument", "size"],
  ["render with a huge size", { command: "render", env: "umaze", state: START, size: 1e9 }, null, "size"],
  ["check with state an object", { command: "check", env: "umaze", state: { x: 1 } }, "bad-argument", "state"],
  ["place with a string x", { command: "place", env: "umaze", context: START, x: "left", y: 1 }, "bad-argument", "x"],
  ["place without context", { command: "place", env: "umaze", x: 1, y: 1 }, "bad-argument", "context"],
  ["sample with a string seed", { command: "sample", env: "umaze", seed: "7" }, "bad-argument", "seed"],
  ["sample with a negative seed", { command: "sample", env: "umaze", seed: -1 }, null, "seed"],
  ["landscape of both variants at once", { command: "landscape", env: "umaze", variant: "both", start: START, goal: GOAL, side: 3, cellStart: 0, cellEnd: 1 }, "bad-argument", "variant"],
  ["landscape past its last cell", { command: "landscape", env: "umaze", variant: "straight", start: START, goal: GOAL, side: 3, cellStart: 0, cellEnd: 100 }, null, "cellEnd"],
  ["details of a model that never planned", { command: "details", env: "umaze", variants: ["plain"] }, "no-plan", "plain"],
  ["details with variants a string", { command: "details", env: "umaze", variants: "plain" }, "bad-argument", "variants"],
  ["heatmap without goal", { command: "heatmap", env: "umaze", variants: ["straight"] }, "bad-argument", "goal"],
  ["heatmap of a model that is not loaded", { command: "heatmap", env: "medium", variants: ["straight"], goal: [1, 1, 0, 0] }, "not-loaded", "medium"],
  ["geodesic with 5 neighbours", { command: "geodesic", env: "umaze", goal: GOAL, neighbors: 5 }, null, "neighbors"],
  ["manifest with a numeric URL", { command: "manifest", weights: 42 }, "bad-argument", "weights"],
  ["perf with a string clock", { command: "perf", timeOrigin: "now" }, "bad-argument", "timeOrigin"],
];

/** Junk without a usable id: answered with `id: null`. [what, message, text the error must name]. */
const ANONYMOUS = [
  ["null", null, "object"],
  ["a number", 42, "object"],
  ["a string", "plan", "object"],
  ["a boolean", true, "object"],
  ["an array", [1, "plan"], "object"],
  ["an object without id", { command: "init" }, "id"],
  ["an object id", { id: { n: 1 }, command: "init" }, "id"],
  ["a NaN id", { id: NaN, command: "init" }, "id"],
  ["an empty-string id", { id: "", command: "init" }, "id"],
  ["an empty object", {}, "id"],
];

test("junk sent straight to the worker is refused naming the bad thing; the models loaded before still plan the same", { timeout: 600_000 }, async () => {
  page = await openBlankPage(browser, server.url);
  await startWorker(page, new URL("worker.js", server.url).href);
  const init = await request({ command: "init" });
  assert.ok(init.output?.envNames.includes("umaze"), JSON.stringify(init));
  for (const variant of ["straight", "plain"]) {
    const load = await request({ command: "load", env: "umaze", variants: [variant], weights });
    assert.equal(load.error, undefined, `loading the ${variant} UMaze model failed: ${load.error}`);
    assert.deepEqual(load.output.loaded.map((m) => m.variant), [variant]);
  }
  const reference = await plan(["straight"]);
  assert.equal(reference.error, undefined, reference.error);

  for (const [what, msg, mention] of ANONYMOUS) {
    const reply = await ask(page, msg, REPLY_MS);
    assert.equal(reply.id, null, `${what}: ${JSON.stringify(reply)}`);
    assert.equal(reply.code, "bad-message", `${what}: ${JSON.stringify(reply)}`);
    assert.ok(reply.error.includes(mention), `${what}: the error does not name "${mention}": ${reply.error}`);
  }
  for (const [what, junk, code, mention] of JUNK) {
    const reply = await request(junk.weights === "WEIGHTS" ? { ...junk, weights } : junk);
    const said = JSON.stringify({ code: reply.code, error: reply.error });
    assert.equal(reply.status, undefined, `${what} was not refused: ${JSON.stringify(reply).slice(0, 200)}`);
    assert.equal(typeof reply.error, "string", `${what}: ${said}`);
    if (code) assert.equal(reply.code, code, `${what}: ${said}`);
    else assert.ok(typeof reply.code === "string" && reply.code && !["internal", "trap"].includes(reply.code), `${what}: ${said}`);
    assert.ok(reply.error.includes(mention), `${what}: the error does not name "${mention}": ${reply.error}`);
  }
  assert.deepEqual(await page.evaluate(() => window.__workerErrors), [], "the worker threw an uncaught exception");

  // The models loaded before the junk are still there and plan exactly as before.
  const afterwards = await plan(["straight", "plain"]);
  assert.equal(afterwards.error, undefined, `a valid plan after the junk failed: ${afterwards.code}: ${afterwards.error}`);
  const [straight, plain] = afterwards.output.results;
  assert.deepEqual([straight.variant, plain.variant], ["straight", "plain"]);
  assert.deepEqual(Array.from(straight.actions), Array.from(reference.output.results[0].actions), "the plan after the junk differs");
  assert.equal(straight.success, reference.output.results[0].success);
  const details = await request({ command: "details", env: "umaze", variants: ["straight", "plain"] });
  assert.equal(details.error, undefined, details.error);
  assert.equal(details.output.details.length, 2);
  await page.close();
});

test("errorKind: a wasm trap's text means a trap, a JS RangeError's does not", async () => {
  const { CODE, errorKind } = await import("../www/worker-protocol.js");
  assert.equal(errorKind(new Error("RuntimeError: memory access out of bounds")), CODE.trap);
  assert.equal(errorKind({ error: "unreachable executed", code: CODE.refused }), CODE.trap);
  assert.equal(errorKind({ error: "recursive use of an object detected", code: CODE.refused }), CODE.trap);
  // A stale package (a getter the JS expects is missing) gives NaN offsets: a bug, not a trap to restart on.
  assert.equal(errorKind({ error: "offset is out of bounds", code: CODE.internal }), CODE.internal);
  assert.equal(errorKind({ code: "blocked", error: "goal: inside a wall" }), "blocked");
});
