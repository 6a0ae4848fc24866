// What does a PushT model's visual latent know? A linear probe (ridge regression with a bias,
// penalty 1e-3 per training sample) from the visual part of z (the proprio embedding left out) to
// the block's x, y, its angle (sin θ, cos θ) and the pusher's x, y, fitted on 2,400 random reset
// states and scored by R² on 600 others; and a non-linear one, the mean of the 10 training
// states nearest in the latent (Euclidean), scored the same way. The success test needs the block's pose within 20 px and
// π/9: a latent without the angle cannot be planned to it.
// Usage: node scripts/research/pusht-probe.mjs MODEL.safetensors ...   (needs pkg-node/, built by scripts/test.sh)
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { basename, dirname, join } from "node:path";
import { fileURLToPath } from "node:url";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const se = createRequire(import.meta.url)(join(ROOT, "pkg-node", "straightedge.js"));
const [N, TRAIN, SEED0, RIDGE] = [3000, 2400, 50000, 1e-3];
const env = new se.Env("pusht");
// PushT's state: pusher x, y, block x, y, angle, pusher vx, vy.
const states = Array.from({ length: N }, (_, i) => Float32Array.from(env.reset(SEED0 + i)));
const TARGETS = {
  "block x": (s) => s[2],
  "block y": (s) => s[3],
  "sin θ": (s) => Math.sin(s[4]),
  "cos θ": (s) => Math.cos(s[4]),
  "pusher x": (s) => s[0],
  "pusher y": (s) => s[1],
};

/** Solves A x = b by Gaussian elimination with partial pivoting (A is n × n, copied). */
function solve(A, b) {
  const n = b.length;
  const m = A.map((row, i) => [...row, b[i]]);
  for (let c = 0; c < n; c++) {
    let p = c;
    for (let r = c + 1; r < n; r++) if (Math.abs(m[r][c]) > Math.abs(m[p][c])) p = r;
    [m[c], m[p]] = [m[p], m[c]];
    for (let r = 0; r < n; r++) {
      if (r === c) continue;
      const f = m[r][c] / m[c][c];
      for (let k = c; k <= n; k++) m[r][k] -= f * m[c][k];
    }
  }
  return m.map((row, i) => row[n] / row[i]);
}

for (const file of process.argv.slice(2)) {
  const model = new se.Model(readFileSync(file), "pusht");
  const cfg = model.config();
  const dim = cfg.latent_dim - cfg.proprio_emb;
  const rows = states.map((s) => Array.from(model.encodeState(env, s)));
  const X = rows.map((z) => [...z.slice(0, dim), 1]);
  const d = dim + 1;
  // The normal equations, shared by every target.
  const A = Array.from({ length: d }, () => new Float64Array(d));
  for (let i = 0; i < TRAIN; i++) for (let p = 0; p < d; p++) for (let q = 0; q < d; q++) A[p][q] += X[i][p] * X[i][q];
  for (let p = 0; p < dim; p++) A[p][p] += RIDGE * TRAIN;
  const scores = {};
  const knn = {};
  const K = 10;
  const nearest = [];
  for (let i = TRAIN; i < N; i++) {
    const dist = [];
    for (let j = 0; j < TRAIN; j++) {
      let s2 = 0;
      for (let p = 0; p < dim; p++) s2 += (X[i][p] - X[j][p]) ** 2;
      dist.push([s2, j]);
    }
    dist.sort((a, b) => a[0] - b[0]);
    nearest.push(dist.slice(0, K).map((e) => e[1]));
  }
  for (const [name, f] of Object.entries(TARGETS)) {
    const y = states.map(f);
    const b = new Array(d).fill(0);
    for (let i = 0; i < TRAIN; i++) for (let p = 0; p < d; p++) b[p] += X[i][p] * y[i];
    const w = solve(A.map((r) => Array.from(r)), b);
    const test = y.slice(TRAIN);
    const mean = test.reduce((a, v) => a + v, 0) / test.length;
    let ss = 0;
    let st = 0;
    for (let i = TRAIN; i < N; i++) {
      const pred = X[i].reduce((a, x, p) => a + x * w[p], 0);
      ss += (pred - y[i]) ** 2;
      st += (y[i] - mean) ** 2;
    }
    scores[name] = Number((1 - ss / st).toFixed(3));
    let sk = 0;
    nearest.forEach((idx, n) => {
      const pred = idx.reduce((a, j) => a + y[j], 0) / K;
      sk += (pred - y[TRAIN + n]) ** 2;
    });
    knn[name] = Number((1 - sk / st).toFixed(3));
  }
  console.log(JSON.stringify({ model: basename(file), visual_dim: dim, held_out_r2: scores, knn_r2: knn }));
}
