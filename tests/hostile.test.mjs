// Hostile input across the wasm boundary (issue 6): every exported function and method is called
// with NaN, ±∞, huge and negative numbers, empty and oversized arrays, wrong types and freed
// objects. Each call must either work or throw an Error with a message; none may trap
// (WebAssembly.RuntimeError, e.g. `unreachable` from a panic) or corrupt later calls: a normal
// plan after the barrage equals the one before it. Each refusal must also name the bad argument
// (its parameter name as the TypeScript declarations spell it, or for an options object one of
// the object's fields, in the message or the error's code).
import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { loadNodePackage, MANIFEST, ROOT } from "./helpers.mjs";

const se = loadNodePackage();
const manifest = MANIFEST;

const NUMBERS = [NaN, Infinity, -Infinity, -1, -1e300, 1e300, 2 ** 32 + 5, 2 ** 53, 0.5, 0];
const HUGE = 1e7;
const VALUES = [
  ...NUMBERS,
  undefined,
  null,
  "umaze",
  "",
  {},
  { planner: "cem", samples: 1e9 },
  { steps: 1e9 },
  { horizon: 1e6 },
  { budget: 1e9 },
  { aggWeight: NaN },
  { aggWeight: 1e300 },
  [],
  [NaN, NaN, NaN, NaN],
  [1e30, -1e30, 0, 0],
  new Float32Array(0),
  new Float32Array(7).fill(NaN),
  new Uint8Array(HUGE),
  new Float32Array(HUGE),
  () => 1,
  Symbol("s"),
];

let calls = 0;
let threw = 0;
/** Refusals that do not name the bad argument: "Class.method: parameter" → [probe, message]. */
const unnamed = new Map();

/** The parameter names of each declared method, "Class.method" → names, from straightedge.d.ts. */
function parameterNames() {
  const dts = readFileSync(join(ROOT, "pkg-node", "straightedge.d.ts"), "utf8");
  const out = {};
  for (const [, cls, body] of dts.matchAll(/^export class (\w+) \{([\s\S]*?)^\}/gm)) {
    for (const [, method, params] of body.matchAll(/^\s*(?:static )?(\w+)\(([^)]*)\)/gm)) {
      out[`${cls}.${method}`] = params.split(",").map((p) => p.trim().split(/[?:]/)[0]).filter(Boolean);
    }
  }
  return out;
}
const PARAMS = parameterNames();

/** Whether `text` has `name` as a word of its own (any case): "x" must not match "expected". */
const namesWord = (text, name) => new RegExp(`(^|[^A-Za-z0-9_])${name}($|[^A-Za-z0-9_])`, "i").test(text);

/**
 * Calls `fn`, requiring success or a JS Error with a non-empty message (never a trap). `method`
 * ("Class.method") and `pos` say which argument is the bad one (`pos` undefined: all missing); a
 * refusal that names none of the words it should is recorded in `unnamed`.
 */
function probe(what, fn, method, pos, value) {
  calls++;
  try {
    fn();
  } catch (e) {
    threw++;
    assert.ok(!(e instanceof WebAssembly.RuntimeError), `${what} trapped: ${e}`);
    assert.ok(e instanceof Error, `${what} threw a non-Error: ${String(e)}`);
    assert.ok(e.message && e.message.length > 3, `${what} threw an Error without a message`);
    const params = PARAMS[method];
    assert.ok(params, `${method} is not in straightedge.d.ts`);
    const names = pos === undefined ? params : [params[pos]];
    if (pos !== undefined && value && typeof value === "object" && value.constructor === Object) names.push(...Object.keys(value));
    const text = `${e.message} ${typeof e.code === "string" ? e.code : ""}`;
    if (!names.some((n) => n && namesWord(text, n))) {
      const key = `${method}: ${pos === undefined ? "(no arguments)" : params[pos]}`;
      if (!unnamed.has(key)) unnamed.set(key, []);
      unnamed.get(key).push(`${what} → ${e.message.slice(0, 100)}`);
    }
  }
}

function loadModel(env, variant = "straight") {
  const entry = manifest.models.find((m) => m.env === env && m.variant === variant);
  return { entry, model: se.Model.fromManifest(readFileSync(join(ROOT, "weights", entry.file)), entry) };
}

test("every export survives hostile arguments, and a plan afterwards is unchanged", async (t) => {
  const env = new se.Env("umaze");
  const { entry, model } = loadModel("umaze");
  const { start, goal } = env.sampleStartGoal(5);
  const reference = model.plan(env, start, goal, { planner: "gd" });

  const envMethods = {
    reset: 1, step: 2, state: 0, setState: 1, render: 1, renderState: 2, actionSpace: 0, isSuccess: 2,
    sampleStartGoal: 1, isFree: 2, placeAgent: 2, grid: 0, geodesic: 3, rollout: 2, stateNames: 0,
  };
  const modelMethods = {
    config: 0, encode: 3, encodeState: 2, encodeStates: 3, decodeRgba: 2, plan: 4, planBatch: 5, mpc: 4, heatmap: 2, conditioning: 3, landscape: 7,
  };
  const other = new se.Env("wall");
  const objects = [env, other, start, goal];
  // Single-argument sweeps for each position, the others left at sensible values.
  const sensible = {
    reset: [1], step: [0.1, 0.1], setState: [start], render: [32], renderState: [start, 32], isSuccess: [start, goal],
    sampleStartGoal: [2], isFree: [1, 1], placeAgent: [1, 1], geodesic: [1, 1, 8], rollout: [start, new Float32Array(4)],
    encode: [new Uint8Array(64 * 64 * 3), 1, undefined], encodeState: [env, start], encodeStates: [env, Float32Array.from(start), 1],
    decodeRgba: [new Float32Array(model.latentDim), 1], plan: [env, start, goal, { steps: 3 }],
    planBatch: [env, Float32Array.from(start), Float32Array.from(goal), 1, { steps: 3 }],
    mpc: [env, start, goal, { steps: 3, budget: 1 }], heatmap: [env, goal], conditioning: [env, start, 2],
    landscape: [env, start, goal, 3, 0, 1, { steps: 2 }],
  };
  const sweep = (target, methods, label, cls) => {
    for (const [name, arity] of Object.entries(methods)) {
      for (let pos = 0; pos < arity; pos++) {
        for (const v of [...VALUES, ...objects]) {
          if (name === "mpc" || name === "conditioning" || name === "heatmap" || name === "landscape") {
            // Slow calls: skip the array-size sweep of values that would merely be refused anyway.
            if (v instanceof Float32Array && v.length === HUGE && pos !== 1) continue;
          }
          const args = [...(sensible[name] ?? [])];
          args[pos] = v;
          probe(`${label}.${name}(arg ${pos} = ${describe(v)})`, () => target[name](...args), `${cls}.${name}`, pos, v);
        }
      }
      probe(`${label}.${name}()`, () => target[name](), `${cls}.${name}`);
    }
  };
  sweep(env, envMethods, "env", "Env");
  sweep(model, modelMethods, "model", "Model");
  // Constructors and free functions.
  for (const v of VALUES) {
    probe(`new Env(${describe(v)})`, () => new se.Env(v), "Env.constructor", 0, v);
    probe(`new Model(${describe(v)})`, () => new se.Model(v, "umaze"), "Model.constructor", 0, v);
    probe(`Model.fromManifest(bytes, ${describe(v)})`, () => se.Model.fromManifest(new Uint8Array(10), v), "Model.fromManifest", 1, v);
    probe(`Model.fromManifest(${describe(v)}, entry)`, () => se.Model.fromManifest(v, entry), "Model.fromManifest", 0, v);
  }
  // Free functions without parameters: they must not throw at all.
  for (const name of ["envNames", "memoryBytes", "liveHeapBytes"]) assert.doesNotThrow(() => se[name](), name);

  // Objects used after free() throw instead of touching freed memory.
  const doomed = new se.Env("pusht");
  doomed.free();
  for (const name of Object.keys(envMethods)) {
    assert.throws(() => doomed[name](...(sensible[name] ?? [])), Error, `freed env.${name}`);
  }
  const { model: doomedModel } = loadModel("umaze", "plain");
  doomedModel.free();
  assert.throws(() => doomedModel.plan(env, start, goal, {}), Error);
  assert.throws(() => model.encodeState(doomed, start), Error);

  // After everything, the same plan comes out.
  const after = model.plan(env, start, goal, { planner: "gd" });
  assert.deepEqual(after.actions, reference.actions);
  assert.equal(after.finalLoss, reference.finalLoss);
  console.log(`hostile: ${calls} calls, ${threw} refused with an Error, 0 traps; ${[...unnamed.values()].flat().length} refusals do not name the bad argument`);
  model.free();
  env.free();
  other.free();

  await t.test("every refusal names the bad argument", () => {
    const report = [...unnamed].map(([key, cases]) => `${key}: ${cases.length} refusals, e.g. ${cases[0]}`);
    assert.equal(report.length, 0, `${report.length} parameters are refused without being named:\n  ${report.join("\n  ")}`);
  });
});

function describe(v) {
  if (typeof v === "symbol") return "Symbol";
  if (typeof v === "function") return "function";
  if (ArrayBuffer.isView(v)) return `${v.constructor.name}(${v.length})`;
  if (Array.isArray(v)) return `[${v.slice(0, 4).join(",")}]`;
  if (v && typeof v === "object") return v.constructor?.name === "Object" ? JSON.stringify(v) : v.constructor?.name;
  return String(v);
}
