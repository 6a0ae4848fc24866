// Plain-canvas drawing helpers for the demo: a perceptual colour map, line charts, bar charts,
// and 2-D paths. No libraries; every function draws into a 2-D context it is given.

/** Colours of the two models (and the geodesic), used everywhere (paths, lines, bars). */
export const COLORS = { straight: "#2563eb", plain: "#ea580c", geodesic: "#15803d" };

// Viridis, sampled at 9 points (matplotlib's table), interpolated linearly.
const VIRIDIS = [
  [68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141],
  [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37],
];

/** RGB of viridis at t ∈ [0, 1]. */
export function viridis(t) {
  const x = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(x));
  const f = x - i;
  return VIRIDIS[i].map((c, k) => Math.round(c + (VIRIDIS[i + 1][k] - c) * f));
}

/**
 * A `width × height` canvas with one pixel per grid cell (row-major `values`): viridis of
 * `unit(v)` where `v` is finite, `missing` (RGB) elsewhere. Draw it scaled, without smoothing.
 */
export function gridCanvas(values, width, height, unit, missing) {
  const img = new ImageData(width, height);
  for (let k = 0; k < width * height; k++) {
    const v = values[k];
    img.data.set([...(Number.isFinite(v) ? viridis(unit(v)) : missing), 255], 4 * k);
  }
  const c = document.createElement("canvas");
  c.width = width;
  c.height = height;
  c.getContext("2d").putImageData(img, 0, 0);
  return c;
}

/** A `size × size` canvas holding RGBA bytes (a rendered or decoded frame). */
export function rgbaCanvas(rgba, size) {
  const c = document.createElement("canvas");
  c.width = c.height = size;
  c.getContext("2d").putImageData(new ImageData(new Uint8ClampedArray(rgba.buffer, rgba.byteOffset, size * size * 4), size, size), 0, 0);
  return c;
}

/** A canvas holding `img` (an ImageData). */
export function imageCanvas(img) {
  const c = document.createElement("canvas");
  c.width = img.width;
  c.height = img.height;
  c.getContext("2d").putImageData(img, 0, 0);
  return c;
}

/** A canvas sized for its CSS box at the device pixel ratio; returns its 2-D context in CSS px. */
export function fitCanvas(canvas, cssWidth, cssHeight) {
  const dpr = Math.min(2, globalThis.devicePixelRatio || 1);
  const w = Math.round(cssWidth * dpr);
  const h = Math.round(cssHeight * dpr);
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  const ctx = canvas.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, cssWidth, cssHeight);
  return ctx;
}

function niceTicks(lo, hi, n = 4) {
  if (!(hi > lo)) return [lo];
  const step = 10 ** Math.floor(Math.log10((hi - lo) / n));
  const mult = [1, 2, 5, 10].find((m) => (hi - lo) / (step * m) <= n) ?? 10;
  const s = step * mult;
  const out = [];
  for (let v = Math.ceil(lo / s) * s; v <= hi + 1e-9 * s; v += s) out.push(v);
  return out;
}

export function fmt(v) {
  if (v == null || !Number.isFinite(v)) return "–";
  const a = Math.abs(v);
  if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(1);
  return a >= 100 ? v.toFixed(0) : a >= 10 ? v.toFixed(1) : v.toFixed(a >= 1 ? 2 : 3);
}

/**
 * Line chart of several series `{ label, color, values }` against their index, with an
 * optional vertical marker. Uses a log y axis when the values span more than a decade.
 */
export function lineChart(ctx, w, h, series, { marker = null, xLabel = "", yLabel = "" } = {}) {
  const pad = { l: 48, r: 10, t: 10, b: 40 };
  const all = series.flatMap((s) => Array.from(s.values).filter(Number.isFinite));
  ctx.font = "11px system-ui, sans-serif";
  ctx.fillStyle = "#555";
  if (!all.length) {
    ctx.fillText("no data yet", pad.l, h / 2);
    return;
  }
  const n = Math.max(...series.map((s) => s.values.length));
  const pos = all.filter((v) => v > 0);
  const log = pos.length === all.length && Math.max(...pos) / Math.min(...pos) > 10;
  const tf = log ? Math.log10 : (v) => v;
  let lo = Math.min(...all.map(tf));
  let hi = Math.max(...all.map(tf));
  if (hi - lo < 1e-9) [lo, hi] = [lo - 0.5, hi + 0.5];
  const X = (i) => pad.l + (n > 1 ? (i / (n - 1)) * (w - pad.l - pad.r) : 0);
  const Y = (v) => pad.t + (1 - (tf(v) - lo) / (hi - lo)) * (h - pad.t - pad.b);
  ctx.strokeStyle = "#ddd";
  ctx.lineWidth = 1;
  const ticks = log ? niceTicks(lo, hi, 3).map((e) => 10 ** e) : niceTicks(lo, hi);
  for (const t of ticks) {
    const y = Y(t);
    ctx.beginPath();
    ctx.moveTo(pad.l, y);
    ctx.lineTo(w - pad.r, y);
    ctx.stroke();
    ctx.fillText(fmt(t), 4, y + 4);
  }
  for (const t of niceTicks(0, n - 1, 5)) {
    const label = String(Math.round(t));
    const tw = ctx.measureText(label).width;
    ctx.fillText(label, Math.min(X(t) - tw / 2, w - tw - 1), h - pad.b + 14);
  }
  ctx.fillText(xLabel, w - pad.r - ctx.measureText(xLabel).width, h - 8);
  if (yLabel) ctx.fillText(yLabel + (log ? " (log scale)" : ""), w - pad.r - 90, pad.t + 10);
  for (const s of series) {
    ctx.strokeStyle = s.color;
    ctx.lineWidth = 2;
    ctx.beginPath();
    let started = false;
    s.values.forEach((v, i) => {
      if (!Number.isFinite(v)) return;
      started ? ctx.lineTo(X(i), Y(v)) : ctx.moveTo(X(i), Y(v));
      started = true;
    });
    ctx.stroke();
  }
  let lx = pad.l + 6;
  for (const s of series) {
    ctx.fillStyle = s.color;
    ctx.fillRect(lx, h - 12, 12, 3);
    ctx.fillStyle = "#333";
    ctx.fillText(s.label, lx + 15, h - 8);
    lx += 26 + ctx.measureText(s.label).width;
  }
  if (marker != null) {
    ctx.strokeStyle = "#111";
    ctx.setLineDash([4, 3]);
    ctx.beginPath();
    ctx.moveTo(X(marker), pad.t);
    ctx.lineTo(X(marker), h - pad.b);
    ctx.stroke();
    ctx.setLineDash([]);
  }
}

/** Horizontal bars `{ label, color, value, text }`. */
export function barChart(ctx, w, h, bars, { unit = "" } = {}) {
  ctx.font = "12px system-ui, sans-serif";
  const max = Math.max(1e-9, ...bars.map((b) => b.value));
  const textW = Math.max(...bars.map((b) => ctx.measureText(b.text ?? `${fmt(b.value)} ${unit}`).width)) + 8;
  const rowH = Math.min(28, (h - 8) / Math.max(1, bars.length));
  bars.forEach((b, i) => {
    const y = 4 + i * rowH;
    const bw = (b.value / max) * Math.max(20, w - 114 - textW);
    ctx.fillStyle = b.color;
    ctx.fillRect(110, y + 4, Math.max(1, bw), rowH - 10);
    ctx.fillStyle = "#222";
    ctx.fillText(b.label, 4, y + rowH / 2 + 3);
    ctx.fillText(b.text ?? `${fmt(b.value)} ${unit}`, 114 + bw, y + rowH / 2 + 3);
  });
}

/** A 2-D polyline (n × 2 points) scaled into the box, with start and end dots. */
export function pathPlot(ctx, w, h, points, color, title) {
  const n = points.length / 2;
  ctx.font = "11px system-ui, sans-serif";
  ctx.fillStyle = "#333";
  const lines = Array.isArray(title) ? title : [title];
  lines.forEach((line, i) => ctx.fillText(line, 6, 14 + 13 * i));
  const top = 13 * lines.length;
  if (n < 2) return;
  let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
  for (let t = 0; t < n; t++) {
    x0 = Math.min(x0, points[2 * t]);
    x1 = Math.max(x1, points[2 * t]);
    y0 = Math.min(y0, points[2 * t + 1]);
    y1 = Math.max(y1, points[2 * t + 1]);
  }
  const span = Math.max(x1 - x0, y1 - y0, 1e-9);
  const s = (Math.min(w - 16, h - top - 16)) / span;
  const ox = w / 2 - ((x0 + x1) / 2) * s;
  const oy = (h + top) / 2 - ((y0 + y1) / 2) * s;
  ctx.strokeStyle = color;
  ctx.lineWidth = 2;
  ctx.beginPath();
  for (let t = 0; t < n; t++) {
    const px = ox + points[2 * t] * s;
    const py = oy + points[2 * t + 1] * s;
    t ? ctx.lineTo(px, py) : ctx.moveTo(px, py);
  }
  ctx.stroke();
  ctx.fillStyle = color;
  for (let t = 0; t < n; t++) {
    ctx.beginPath();
    ctx.arc(ox + points[2 * t] * s, oy + points[2 * t + 1] * s, t === 0 || t === n - 1 ? 4 : 1.5, 0, 7);
    ctx.fill();
  }
}

/** A five-pointed star centred at (x, y). */
export function star(ctx, x, y, r, fill = "#facc15", stroke = "#111") {
  ctx.beginPath();
  for (let k = 0; k < 10; k++) {
    const a = -Math.PI / 2 + (k * Math.PI) / 5;
    const rr = k % 2 ? r * 0.45 : r;
    ctx.lineTo(x + rr * Math.cos(a), y + rr * Math.sin(a));
  }
  ctx.closePath();
  ctx.fillStyle = fill;
  ctx.fill();
  ctx.lineWidth = 1.5;
  ctx.strokeStyle = stroke;
  ctx.stroke();
}
