// How hard are the evaluation pairs? A model-free reference: on the true state, every env step
// heads straight for the goal (Wall: the position step that would land on it, clipped to the
// action box; mazes: a PD force on the position error), for the 25 env steps a plan gets, and
// the simulator judges success as in `straightedge eval`. It knows nothing of walls or doors,
// so it solves roughly the pairs a straight line solves.
// Usage: node scripts/research/greedy-baseline.mjs [PAIRS]   (needs pkg-node/, built by scripts/test.sh)
import { createRequire } from "node:module";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const se = createRequire(import.meta.url)(join(ROOT, "pkg-node", "straightedge.js"));
const pairs = Number(process.argv[2] ?? 200);
const clip = (v, lim) => Math.max(-lim, Math.min(lim, v));

for (const name of ["wall", "umaze", "medium", "teleport"]) {
  const env = new se.Env(name);
  let solved = 0;
  for (let seed = 0, drawn = 0; drawn < pairs; seed++) {
    // Drawn as the evaluation's pairs are (other seeds), trivial ones skipped as eval does.
    const { start, goal } = env.sampleStartGoal(seed);
    if (env.isSuccess(start, goal)) continue;
    drawn++;
    env.setState(start);
    for (let t = 0; t < 25; t++) {
      const s = env.state();
      const [dx, dy] = [goal[0] - s[0], goal[1] - s[1]];
      if (name === "wall") {
        // position += 2·a, a ∈ [−2, 2]²: aim to land on the goal, keeping the heading.
        const m = Math.max(Math.abs(dx / 2), Math.abs(dy / 2), 1e-9);
        const k = Math.min(1, 2 / m);
        env.step((dx / 2) * k, (dy / 2) * k);
      } else {
        env.step(clip(2 * dx - 0.3 * s[2], 1), clip(2 * dy - 0.3 * s[3], 1));
      }
    }
    if (env.isSuccess(env.state(), goal)) solved++;
  }
  env.free();
  console.log(`${name}: straight-line greedy on the true state solves ${((100 * solved) / pairs).toFixed(1)} % of ${pairs} pairs`);
}
