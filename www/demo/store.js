// The demo's state, owned by one object: the env on show and its info, the start and goal, what a
// click places, the models loaded or missing, the plans on show and the iteration slider, and
// whether a plan runs. The element creates it; the panels (heatmaps, plots, landscape, playback,
// benchmark) get the store, their own root elements and the few services they ask for; the
// controllers (editor, planning, models, sharing) still take the element.

/**
 * @typedef {object} DemoState
 * @property {string | null} env
 * @property {object | null} info  the worker's envInfo
 * @property {number[] | null} start
 * @property {number[] | null} goal
 * @property {"start" | "goal"} mode  what a click places
 * @property {Record<string, object>} loaded  variant → model info
 * @property {string[]} missing  files the manifest lacks
 * @property {object[]} results  the plans on show, one per variant
 * @property {number | null} iter  the iteration slider's position (null: the final plan)
 * @property {boolean} busy  a plan is running
 */

export class Store extends EventTarget {
  constructor() {
    super();
    /** @type {DemoState} */
    this.state = { env: null, info: null, start: null, goal: null, mode: "goal", loaded: {}, missing: [], results: [], iter: null, busy: false };
  }

  /** Changes `patch`'s fields and tells the listeners which (`change`, detail: the keys). */
  set(patch) {
    Object.assign(this.state, patch);
    this.dispatchEvent(new CustomEvent("change", { detail: Object.keys(patch) }));
  }
}
