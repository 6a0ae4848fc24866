// What the page knows of each environment: its label, its scene geometry (served by the wasm
// package), and world ↔ canvas coordinates.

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
 * The case every env opens with, as the page states it: the first evaluation pair of seed 0,
 * the first pair `straightedge eval --seeds 0` plans and the benchmark's pair 0, whichever model
 * it favours.
 */
export const OPENING_RULE = "Each environment opens on its first evaluation pair of seed 0 (the first pair straightedge eval --seeds 0 plans; the benchmark's pair 0), whichever model it favours.";

/**
 * Each env's scene geometry as the wasm package serves it (`Env.geometry()`, through the worker's
 * `envInfo`): the world square its frame shows (`x0`, `extent`; x right, y down), Wall's band and
 * door (`wall`), PushT's T boxes in the block's frame (`tParts`). Set by `setGeometry` when the
 * env loads, before anything is drawn.
 */
const GEOMETRY = Object.create(null);
/** An arrow key's move, in world units (a page matter, not the simulator's). */
const ARROW_STEP = { wall: 1, umaze: 0.1, teleport: 0.1, medium: 0.1, pusht: 8 };
/**
 * Keeps `geometry` for `env`, with what the drawing code reads per point and per frame worked out
 * once: the view (`x0`, `extent`, the arrow step) and PushT's handle offset.
 */
export function setGeometry(env, geometry) {
  const view = Object.freeze({ x0: geometry.x0, extent: geometry.extent, step: ARROW_STEP[env] });
  // PushT: the rotation handle sits 22 px below the stem's end, in the T's frame.
  const handle = geometry.tParts?.length ? [0, Math.max(...geometry.tParts.map(([, cy, , hy]) => cy + hy)) + 22] : null;
  GEOMETRY[env] = { ...geometry, view, handle };
}
function geometry(env) {
  const g = GEOMETRY[env];
  if (!g) throw new Error(`no geometry for ${env} yet: load the env first`);
  return g;
}
/** `{ x0, extent, step }`: the world square `env`'s frame shows and an arrow key's move. */
export const view = (env) => geometry(env).view;
/** Wall: the wall band and the door's half height and range, `{ x0, x1, half, lo, hi }`. */
export const wallGeometry = () => geometry("wall").wall;

/** World (x, y) of a pointer event over `canvas`, which shows `env`'s frame. */
export function toWorld(env, canvas, ev) {
  const r = canvas.getBoundingClientRect();
  const v = view(env);
  return [v.x0 + ((ev.clientX - r.left) / r.width) * v.extent, v.x0 + ((ev.clientY - r.top) / r.height) * v.extent];
}

/** Canvas (x, y) of world (x, y) on a `size` px canvas showing `env`'s frame. */
export function toCanvas(env, x, y, size) {
  const v = view(env);
  return [((x - v.x0) / v.extent) * size, ((y - v.x0) / v.extent) * size];
}

/** PushT: whether (x, y) is on the T of `state` (within `margin`). */
export function insideT(state, x, y, margin = 0) {
  const [bx, by, angle] = [state[2], state[3], state[4]];
  const [c, s] = [Math.cos(angle), Math.sin(angle)];
  return geometry("pusht").tParts.some(([lx, ly, hx, hy]) => {
    const [dx, dy] = [x - (bx + c * lx - s * ly), y - (by + s * lx + c * ly)];
    return Math.abs(c * dx + s * dy) <= hx + margin && Math.abs(-s * dx + c * dy) <= hy + margin;
  });
}

/** PushT: world position of the T's rotation handle in `state`. */
export function handlePos(state) {
  const [c, s] = [Math.cos(state[4]), Math.sin(state[4])];
  const [hx, hy] = geometry("pusht").handle;
  return [state[2] + c * hx - s * hy, state[3] + s * hx + c * hy];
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
  const jump = 0.3 * view(env).extent;
  for (let t = 0; t < n; t++) {
    const [x, y] = toCanvas(env, xy[2 * t], xy[2 * t + 1], size);
    const far = t > 0 && Math.hypot(xy[2 * t] - xy[2 * t - 2], xy[2 * t + 1] - xy[2 * t - 1]) > jump;
    t && !far ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
  }
  ctx.stroke();
  ctx.setLineDash([]);
}
