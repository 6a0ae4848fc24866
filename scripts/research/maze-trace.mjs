// Runs action sequences through Straightedge's maze simulators (pkg-node/, loaded fresh on every
// run) and prints every state, for scripts/research/compare-maze.py.
// Input on stdin, JSON: [{ "env": "umaze", "state": [x, y, vx, vy], "actions": [[ax, ay], ...] }, ...]
// Output on stdout, JSON: [{ "states": [[x, y, vx, vy], ...] } or { "error": "..." }, ...], where
// states[0] is the state after setState and states[k] the state after k env steps.
// Usage: node scripts/research/maze-trace.mjs < jobs.json   (needs pkg-node/: source scripts/setup.sh && build_packages)
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const se = createRequire(import.meta.url)(join(ROOT, "pkg-node", "straightedge.js"));

const jobs = JSON.parse(readFileSync(0, "utf8"));
const envs = new Map();
const out = jobs.map((job) => {
  try {
    if (!envs.has(job.env)) envs.set(job.env, new se.Env(job.env));
    const env = envs.get(job.env);
    env.setState(job.state);
    const states = [Array.from(env.state())];
    for (const [ax, ay] of job.actions) states.push(Array.from(env.step(ax, ay).state));
    return { states };
  } catch (e) {
    return { error: String(e && e.message ? e.message : e) };
  }
});
for (const env of envs.values()) env.free();
process.stdout.write(JSON.stringify(out));
