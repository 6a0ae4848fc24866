// Weights: the manifest, each file from the Cache API or the network (streamed, with progress),
// and the models loaded from them. The digest is checked in Rust (`Model.fromManifest`); this
// file only moves bytes. The fetch and the Cache API stay in JS: they are the same browser calls
// from Rust through web-sys, behind an async bridge, with nothing gained (docs/js-api.md).
import { CODE, WorkerError } from "../worker-protocol.js";
import { lastPlans, models, se } from "./state.js";

/** The Cache API cache the weights files are kept in, keyed by URL and digest. */
const CACHE = "straightedge-weights-v1";
const manifests = new Map(); // weights base URL → manifest

/** The manifest under a weights base URL, fetched once per worker (concurrent loads share it). */
export function manifest(base) {
  if (!manifests.has(base)) {
    const url = new URL("manifest.json", base);
    const p = fetch(url, { cache: "no-cache" }).then((res) => {
      if (!res.ok) throw new WorkerError(CODE.downloadFailed, `cannot read ${url}: HTTP ${res.status}`);
      return res.json();
    });
    p.catch(() => manifests.delete(base)); // a failure is retried next time
    manifests.set(base, p);
  }
  return manifests.get(base);
}

export async function openCache() {
  try {
    return globalThis.caches ? await caches.open(CACHE) : null;
  } catch {
    return null; // opaque origins and some private modes refuse the Cache API
  }
}

/**
 * The bytes of one listed weights file, from the cache or the network (as the manifest's
 * digest keys it). The digest is checked in Rust as the model loads (`Model.fromManifest`):
 * `keep` stores fresh bytes in the cache once they have passed, `evict` drops cached bytes
 * that failed.
 */
export async function weightBytes(base, entry, progress) {
  const url = new URL(entry.file, base).href;
  const key = `${url}?sha256=${entry.sha256}`;
  const cache = await openCache();
  let bytes = null;
  let cached = false;
  const hit = await cache?.match(key);
  if (hit) {
    bytes = new Uint8Array(await hit.arrayBuffer());
    cached = true;
    progress({ file: entry.file, loaded: bytes.length, total: bytes.length, cached });
  } else {
    const res = await fetch(url);
    if (!res.ok) throw new WorkerError(CODE.downloadFailed, `cannot download ${entry.file}: HTTP ${res.status}`);
    // The manifest's size, not Content-Length: that one counts compressed bytes under gzip.
    const total = entry.bytes || Number(res.headers.get("content-length")) || 0;
    const chunks = [];
    let loaded = 0;
    const reader = res.body.getReader();
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      chunks.push(value);
      loaded += value.length;
      progress({ file: entry.file, loaded, total, cached });
    }
    bytes = new Uint8Array(loaded);
    let at = 0;
    for (const c of chunks) {
      bytes.set(c, at);
      at += c.length;
    }
  }
  const keep = async () => {
    if (cached || !cache) return;
    try {
      await cache.put(key, new Response(bytes, { headers: { "content-type": "application/octet-stream" } }));
    } catch {
      /* quota: the next visit downloads again */
    }
  };
  const evict = async () => {
    if (cached) await cache.delete(key);
  };
  return { bytes, cached, keep, evict };
}

/** Loads `variants` of `envName`; the arguments were checked, so evicting other envs is wanted. */
export async function loadModels({ env: envName, variants, weights, latent }, progress) {
  // Only the current env's models stay in wasm memory (switching back reloads from the cache).
  for (const [key, { model: m }] of models) {
    if (!key.startsWith(`${envName}/`)) {
      m.free();
      models.delete(key);
      lastPlans.delete(key);
    }
  }
  const list = await manifest(weights);
  const out = [];
  const missing = [];
  for (const variant of variants) {
    const entry = list.models.find((m) => m.env === envName && m.variant === variant && (m.latent ?? "global") === latent);
    if (!entry) {
      missing.push(`${envName}-${latent}-${variant}.safetensors`);
      continue;
    }
    const key = `${envName}/${variant}`;
    if (!models.has(key) || models.get(key).entry.sha256 !== entry.sha256) {
      const { bytes, cached, keep, evict } = await weightBytes(weights, entry, (p) => progress({ ...p, variant }));
      let fresh; // the old one stays if this throws
      try {
        fresh = se.Model.fromManifest(bytes, entry);
      } catch (err) {
        await evict();
        if (err.code !== "bad-file") throw err;
        throw new WorkerError(CODE.integrity, `${err.message} — refusing to load it`);
      }
      await keep();
      models.get(key)?.model.free();
      models.set(key, { model: fresh, entry, cached });
    }
    const { model: m, cached } = models.get(key);
    out.push({ variant, latentDim: m.latentDim, lambda: entry.lambda, file: entry.file, cached: !!cached });
  }
  return { loaded: out, missing };
}
