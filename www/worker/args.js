// Arguments: each command lists its own, checked in order before it runs, so a bad request is
// refused naming the argument without touching the loaded models or the environments.
import { CODE, PLANNERS, VARIANTS, WorkerError } from "../worker-protocol.js";
import { env, se } from "./state.js";

const badArgument = (message) => new WorkerError(CODE.badArgument, message);

/** A value as it appears in an error message (short, never throwing). */
export function show(v) {
  if (typeof v === "string") return JSON.stringify(v.length > 40 ? `${v.slice(0, 40)}…` : v);
  if (ArrayBuffer.isView(v)) return `${v.constructor.name}(${/** @type {any} */ (v).length})`;
  if (Array.isArray(v)) return `an array of ${v.length}`;
  if (v === null || typeof v !== "object") return String(v);
  return "an object";
}
const quoted = (xs) => xs.map((x) => `"${x}"`).join(", ");
const isNumbers = (v) => Array.isArray(v) || (ArrayBuffer.isView(v) && !(v instanceof DataView));

/**
 * Argument checkers: `(value, name, args)` → the value to use, or a bad-argument error naming
 * `name`. `args` holds the arguments checked so far (a state's length depends on `env`).
 */
export const arg = {
  env(v, name) {
    const names = se.envNames();
    if (!names.includes(v)) throw badArgument(`${name} must be one of ${quoted(names)}, got ${show(v)}`);
    return v;
  },
  oneOf: (allowed, fallback) => (v, name) => {
    if (v === undefined && fallback !== undefined) return fallback;
    if (!allowed.includes(v)) throw badArgument(`${name} must be one of ${quoted(allowed)}, got ${show(v)}`);
    return v;
  },
  variants(v, name) {
    const what = `${name} must be a non-empty array of distinct ${quoted(VARIANTS)}`;
    if (!Array.isArray(v) || !v.length) throw badArgument(`${what}, got ${show(v)}`);
    const bad = v.findIndex((x, i) => !VARIANTS.includes(x) || v.indexOf(x) !== i);
    if (bad >= 0) throw badArgument(`${what}, got ${show(v[bad])} at ${name}[${bad}]`);
    return v;
  },
  /** A full state of the request's env: its length, every entry a finite number. */
  state(v, name, { env: envName }) {
    const names = env(envName).stateNames();
    const what = `${name} must be ${names.length} finite numbers (${names.join(", ")})`;
    if (!isNumbers(v) || v.length !== names.length) throw badArgument(`${what}, got ${show(v)}`);
    const bad = Array.prototype.findIndex.call(v, (x) => typeof x !== "number" || !Number.isFinite(x));
    if (bad >= 0) throw badArgument(`${what}, got ${show(v[bad])} at ${name}[${bad}]`);
    return Float32Array.from(v);
  },
  /** A finite number; its range, where it has one, is the wasm package's to check. */
  number: (fallback) => (v, name) => {
    if (v === undefined && fallback !== undefined) return fallback;
    if (typeof v !== "number" || !Number.isFinite(v)) throw badArgument(`${name} must be a finite number, got ${show(v)}`);
    return v;
  },
  /** A value the wasm package checks itself, naming the argument (`paired`'s arrays of booleans). */
  wasm: (v) => v,
  url(v, name) {
    if (typeof v !== "string" || !URL.canParse(v)) throw badArgument(`${name} must be an absolute URL, got ${show(v)}`);
    return v;
  },
  /** Planner options: an object whose fields the wasm package checks (unknown ones refused). */
  options(v, name) {
    if (v === undefined) return {};
    if (v === null || typeof v !== "object" || Array.isArray(v) || ArrayBuffer.isView(v)) {
      throw badArgument(`${name} must be an object of planner options, got ${show(v)}`);
    }
    const opts = { ...v };
    if (opts.planner !== undefined && !PLANNERS.includes(opts.planner)) {
      throw badArgument(`${name}.planner must be one of ${quoted(PLANNERS)}, got ${show(opts.planner)}`);
    }
    if (!opts.cost) delete opts.cost; // "" from the page: each planner / mode has its own default
    return opts;
  },
};

/** Checks `given` against a command's argument list; returns the checked arguments. */
export function checkArgs(command, spec, given) {
  for (const name of Object.keys(given)) {
    if (!Object.hasOwn(spec, name)) {
      const known = Object.keys(spec);
      throw badArgument(`${command} takes no argument "${name}" (${known.length ? `its arguments: ${known.join(", ")}` : "it takes none"})`);
    }
  }
  const out = {};
  // A missing argument reaches its checker as undefined: refused, or replaced by its default.
  for (const [name, check] of Object.entries(spec)) out[name] = check(given[name], name, out);
  return out;
}
