// A case as text, for links and the element's `case` attribute: the env, the start and the goal
// (full states: Wall's door and PushT's T are part of them), the models shown, the planner, the
// mode, the planner settings and (optionally) the benchmark panel's settings, as `key=value` pairs joined by `&` (URL-encoded, like a query
// string), e.g.
//
//   v=1&env=umaze&start=0.7,2.7,0,0&goal=0.85,0.8,0,0&models=both&planner=gd&mode=open-loop&horizon=5&…&bench=umaze,50,0,open-loop,gd
//
// Numbers are written as the shortest decimals that read back as the same 32-bit floats (the
// worker's states are Float32Array), so a case restores bit for bit. Reading refuses anything it
// does not know (another version, an unknown key or value, a number out of its input's range)
// with a CaseError saying why; whether the states fit the env is the simulator's to say.

import { canonicalMode } from "../worker-protocol.js";

/** The case format's version: a link of another version is refused (it would not restore exactly). */
export const CASE_VERSION = "1";
/** The planner settings a case carries, in order: the element's inputs of those names. */
export const SETTINGS = Object.freeze(["horizon", "steps", "lr", "restarts", "cost", "samples", "elites", "iterations"]);

/** The benchmark panel's settings in a case's `bench` field, in order, and what each may be. */
export const BENCH_RULES = Object.freeze({
  env: null, // one of the case rules' envs
  pairs: { min: 10, max: 250 },
  seed: { min: 0, max: 1000000 },
  mode: ["open-loop", "mpc"],
  planner: ["gd", "cem"],
});

/**
 * Why `x` cannot be the benchmark's `key` ("pairs" or "seed": a whole number in its range), or
 * null if it can.
 */
export function benchRangeError(key, x) {
  const { min, max } = BENCH_RULES[key];
  return Number.isInteger(x) && x >= min && x <= max ? null : `${key} must be a whole number from ${min} to ${max}`;
}

/** A case that cannot be opened; the message says why, for people. */
export class CaseError extends Error {}

/** The shortest decimal text of `x` that reads back as the same 32-bit float (and keeps −0). */
export function float32Text(x) {
  if (Object.is(x, -0)) return "-0";
  const f = Math.fround(x);
  for (let p = 1; p < 10; p++) {
    const t = String(Number(f.toPrecision(p)));
    if (Math.fround(Number(t)) === f) return t;
  }
  return String(f);
}

/**
 * `c` ({ env, start, goal, models, planner, mode, settings: { name: value }, bench? }) as case
 * text; `bench` ({ env, pairs, seed, mode, planner }) is the benchmark panel's.
 * @returns {string}
 */
export function formatCase(c) {
  const p = new URLSearchParams();
  p.set("v", CASE_VERSION);
  p.set("env", c.env);
  p.set("start", Array.from(c.start, float32Text).join(","));
  p.set("goal", Array.from(c.goal, float32Text).join(","));
  p.set("models", c.models);
  p.set("planner", c.planner);
  p.set("mode", c.mode);
  for (const k of SETTINGS) p.set(k, String(c.settings[k]));
  if (c.bench) p.set("bench", Object.keys(BENCH_RULES).map((k) => String(c.bench[k])).join(","));
  // Commas stay readable: URLSearchParams would write them as %2C.
  return p.toString().replaceAll("%2C", ",");
}

/**
 * Reads case text (a link's fragment, with or without its `#`). `rules` says what may be in it:
 * `{ envs, models, planners, modes: string[], settings: { name: { min, max, step } | { values } },
 * defaults: { models, planner, mode, settings } }` (a number setting's min, max and step are its
 * input's; `step` 1 means a whole number). `v`, `env`, `start` and `goal` are required, the rest
 * take the defaults. Throws a CaseError naming the first problem.
 */
export function parseCase(text, rules) {
  const raw = String(text ?? "").replace(/^#/, "");
  if (!raw.trim()) throw new CaseError("the link holds no case");
  const params = new URLSearchParams(raw);
  const known = ["v", "env", "start", "goal", "models", "planner", "mode", ...SETTINGS, "bench"];
  const got = {};
  for (const [k, v] of params) {
    if (!known.includes(k)) throw new CaseError(`it has an unknown field "${short(k)}"`);
    if (k in got) throw new CaseError(`it gives "${k}" twice`);
    got[k] = k === "mode" ? canonicalMode(v) : v; // a link shared before "open" became "open-loop" still opens
  }
  if (!("v" in got)) throw new CaseError("it has no version (v=…): it is not a link of this demo");
  if (got.v !== CASE_VERSION) throw new CaseError(`it was made by another version of the demo (v=${short(got.v)}; this one reads v=${CASE_VERSION})`);
  for (const k of ["env", "start", "goal"]) if (!(k in got)) throw new CaseError(`it has no ${k}`);
  const oneOf = (k, allowed, fallback) => {
    const v = got[k] ?? fallback;
    if (!allowed.includes(v)) throw new CaseError(`its ${k} "${short(v)}" is not one of ${allowed.join(", ")}`);
    return v;
  };
  const state = (k) => {
    const parts = got[k].split(",");
    const xs = parts.map((t) => (t.trim() === "" ? NaN : Number(t)));
    if (!xs.length || xs.some((x) => !Number.isFinite(x))) throw new CaseError(`its ${k} "${short(got[k])}" is not a list of numbers`);
    return xs.map((x) => Math.fround(x));
  };
  const env = oneOf("env", rules.envs);
  const start = state("start");
  const goal = state("goal");
  const settings = {};
  for (const k of SETTINGS) {
    const rule = rules.settings[k];
    if (!(k in got)) {
      settings[k] = rules.defaults.settings[k];
    } else if (rule.values) {
      if (!rule.values.includes(got[k])) throw new CaseError(`its ${k} "${short(got[k])}" is not one of ${rule.values.map((v) => v || '""').join(", ")}`);
      settings[k] = got[k];
    } else {
      const x = got[k].trim() === "" ? NaN : Number(got[k]);
      const whole = rule.step === 1;
      if (!Number.isFinite(x) || x < rule.min || x > rule.max || (whole && !Number.isInteger(x))) {
        throw new CaseError(`its ${k} "${short(got[k])}" is not ${whole ? "a whole number" : "a number"} from ${rule.min} to ${rule.max}`);
      }
      settings[k] = x;
    }
  }
  return {
    env,
    start,
    goal,
    ...("bench" in got ? { bench: parseBench(got.bench, rules.envs) } : {}),
    models: oneOf("models", rules.models, rules.defaults.models),
    planner: oneOf("planner", rules.planners, rules.defaults.planner),
    mode: oneOf("mode", rules.modes, rules.defaults.mode),
    settings,
  };
}

/** A case's `bench` field: the benchmark panel's env, pairs, seed, mode and planner. */
function parseBench(text, envs) {
  const parts = text.split(",");
  const names = Object.keys(BENCH_RULES);
  if (parts.length !== names.length) throw new CaseError(`its bench "${short(text)}" is not ${names.join(",")}`);
  const out = {};
  names.forEach((k, i) => {
    const rule = BENCH_RULES[k] ?? envs;
    const t = parts[i];
    if (Array.isArray(rule)) {
      if (!rule.includes(t)) throw new CaseError(`its bench ${k} "${short(t)}" is not one of ${rule.join(", ")}`);
      out[k] = t;
    } else {
      const x = t.trim() === "" ? NaN : Number(t);
      if (benchRangeError(k, x)) throw new CaseError(`its bench ${k} "${short(t)}" is not a whole number from ${rule.min} to ${rule.max}`);
      out[k] = x;
    }
  });
  return out;
}

/** A value as it appears in a refusal (short). */
function short(v) {
  const s = String(v);
  return s.length > 40 ? `${s.slice(0, 40)}…` : s;
}
