// What the page knows of each environment: its label, the world region its frame shows, Wall's
// door and PushT's T (as the Rust renderers draw them), and world ↔ canvas coordinates.

/** The environments, in the selector's order: [name, label]. */
export const ENVS = [
  ["wall", "Wall"],
  ["umaze", "UMaze"],
  ["medium", "Medium"],
  ["teleport", "Teleported-PointMaze"],
  ["pusht", "PushT"],
];
export const ENV_LABEL = Object.fromEntries(ENVS);

/**
 * The world region each env's frame shows (square, x right, y down), from the Rust renderers:
 * Wall draws its 65 × 65 px arena, the mazes draw cell (r, c) over [r − ½, r + ½] × [c − ½, c + ½]
 * (5 cells for UMaze / Teleport, 8 for Medium), PushT its 512 × 512 px arena. `step` is an
 * arrow key's move.
 */
const VIEW = {
  wall: { x0: 0, extent: 65, step: 1 },
  umaze: { x0: -0.5, extent: 5, step: 0.1 },
  teleport: { x0: -0.5, extent: 5, step: 0.1 },
  medium: { x0: -0.5, extent: 8, step: 0.1 },
  pusht: { x0: 0, extent: 512, step: 8 },
};
export const view = (env) => VIEW[env];

/** Wall: the wall band and the door's half height / range (crate/src/env/wall.rs). */
export const WALL = { x0: 29, x1: 36, half: 4.5, lo: 16.5, hi: 48.5 };
/** PushT: the T's boxes in its own frame, (cx, cy, hx, hy) (crate/src/env/pusht.rs). */
const T_PARTS = [
  [0, -180 / 7, 60, 15],
  [0, 240 / 7, 15, 45],
];
/** PushT: where the rotation handle sits in the T's frame (below the stem). */
const HANDLE = [0, 240 / 7 + 45 + 22];

/** World (x, y) of a pointer event over `canvas`, which shows `env`'s frame. */
export function toWorld(env, canvas, ev) {
  const r = canvas.getBoundingClientRect();
  const v = VIEW[env];
  return [v.x0 + ((ev.clientX - r.left) / r.width) * v.extent, v.x0 + ((ev.clientY - r.top) / r.height) * v.extent];
}

/** Canvas (x, y) of world (x, y) on a `size` px canvas showing `env`'s frame. */
export function toCanvas(env, x, y, size) {
  const v = VIEW[env];
  return [((x - v.x0) / v.extent) * size, ((y - v.x0) / v.extent) * size];
}

/** PushT: whether (x, y) is on the T of `state` (within `margin`). */
export function insideT(state, x, y, margin = 0) {
  const [bx, by, angle] = [state[2], state[3], state[4]];
  const [c, s] = [Math.cos(angle), Math.sin(angle)];
  return T_PARTS.some(([lx, ly, hx, hy]) => {
    const [dx, dy] = [x - (bx + c * lx - s * ly), y - (by + s * lx + c * ly)];
    return Math.abs(c * dx + s * dy) <= hx + margin && Math.abs(-s * dx + c * dy) <= hy + margin;
  });
}

/** PushT: world position of the T's rotation handle in `state`. */
export function handlePos(state) {
  const [c, s] = [Math.cos(state[4]), Math.sin(state[4])];
  return [state[2] + c * HANDLE[0] - s * HANDLE[1], state[3] + s * HANDLE[0] + c * HANDLE[1]];
}

/** Draws the agent positions `xy` (flat [x, y, …]) up to step `upto` on a `size` px canvas of `env`. */
export function drawPath(ctx, env, size, xy, color, width, dash, upto = Infinity) {
  const n = Math.min(xy.length / 2, upto + 1);
  if (n < 1) return;
  ctx.strokeStyle = color;
  ctx.lineWidth = width;
  ctx.setLineDash(dash);
  ctx.lineJoin = "round";
  ctx.beginPath();
  // A jump of more than 30% of the arena in one step is a teleport: lift the pen.
  const jump = 0.3 * VIEW[env].extent;
  for (let t = 0; t < n; t++) {
    const [x, y] = toCanvas(env, xy[2 * t], xy[2 * t + 1], size);
    const far = t > 0 && Math.hypot(xy[2 * t] - xy[2 * t - 2], xy[2 * t + 1] - xy[2 * t - 1]) > jump;
    t && !far ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
  }
  ctx.stroke();
  ctx.setLineDash([]);
}
