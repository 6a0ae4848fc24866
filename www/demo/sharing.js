// Sharing a case (demo/case.js has its text format): the case on show, read off the element as
// text (`el.caseText`) and as a link to this page ("Copy link", `el.caseLink()`), and a shared
// case opened (the `case` attribute): read, its start and goal checked by the simulator, its
// controls set, and planned; or refused with a visible message, the page opening on its default.
import { MODES, PLANNERS } from "../worker-protocol.js";
import { CaseError, SETTINGS, formatCase, parseCase } from "./case.js";
import { ENVS, ENV_LABEL } from "./envs.js";

export class Sharing {
  /** `demo` is the element: its state `s`, `$`, `client`, `setEnv`, messages and the other parts. */
  constructor(demo) {
    this.demo = demo;
    this.s = demo.s;
  }

  bind() {
    this.demo.$("[name=copy-link]").addEventListener("click", () => this.copyLink());
  }

  /** What a case may hold: the envs, models, planners, modes and the settings' inputs' ranges. */
  rules() {
    const $ = this.demo.$;
    const settings = {};
    for (const k of SETTINGS) {
      const input = $(`[name=${k}]`);
      settings[k] = input.tagName === "SELECT" ? { values: [...input.options].map((o) => o.value) } : { min: Number(input.min), max: Number(input.max), step: Number(input.step) };
    }
    const d = this.demo.planning.defaults ?? {};
    return {
      envs: ENVS.map(([name]) => name),
      models: [...$("[name=models]").options].map((o) => o.value),
      planners: [...PLANNERS],
      modes: [...MODES],
      settings,
      defaults: {
        models: this.demo.hasAttribute("compare") ? "both" : "straight",
        planner: "gd",
        mode: "open-loop",
        settings: Object.fromEntries(SETTINGS.map((k) => [k, k === "cost" ? "" : d[k]])),
      },
    };
  }

  /** The case on show: env, start, goal, models, planner, mode and settings. */
  current() {
    const { $, planning } = this.demo;
    const s = this.s;
    return {
      env: s.env,
      start: s.start,
      goal: s.goal,
      models: $("[name=models]").value,
      planner: $("[name=planner]").value,
      mode: $("[name=loop]").value,
      settings: planning.settings(),
      bench: this.demo.bench.settings(),
    };
  }

  /** The case on show as text (the `case` attribute's and a link's fragment's format), or null before a pair is placed. */
  get text() {
    return this.s.start && this.s.goal ? formatCase(this.current()) : null;
  }

  /** A link to this page that opens the case on show (the page passes its fragment to `case`, as index.html does). */
  link() {
    const text = this.text;
    if (!text) return null;
    const url = new URL(document.URL);
    url.hash = text;
    return url.href;
  }

  /**
   * Opens the case `text` (a link's fragment or the `case` attribute) and plans it once the page
   * is ready. A case that cannot be read, or whose start or goal the simulator refuses, is
   * refused with a visible message, and the page opens on its default instead.
   */
  async open(text) {
    const demo = this.demo;
    let refusal = null;
    try {
      const c = parseCase(text, this.rules());
      await demo.setEnv(c.env, { restore: c });
      if (this.s.env !== c.env) return; // switched away meanwhile
      demo.dataset.case = "opened";
      demo.message(`Opened a shared case. ${demo.models.readyText}`);
      await demo.plan();
      return;
    } catch (err) {
      if (!(err instanceof CaseError)) throw err;
      refusal = err;
    }
    demo.dataset.case = "refused";
    demo.error(new Error(`This link's case was not opened: ${refusal.message}. Showing the default instead.`));
    await demo.setEnv(demo.defaultEnv(), { keepError: true });
  }

  /**
   * Env `name` (loading) takes the start, goal and controls of case `c`: its states as the
   * simulator takes them, refused (a CaseError) inside a wall or of the wrong length. False if
   * the env changed meanwhile.
   */
  async restore(name, c) {
    const check = (which) =>
      this.demo.client.call("check", { env: name, state: c[which] }).then(
        (r) => Array.from(r.state),
        (err) => {
          throw new CaseError(`its ${which} does not fit ${ENV_LABEL[name]} (${err.message})`);
        },
      );
    const [start, goal] = [await check("start"), await check("goal")];
    if (this.s.env !== name) return false;
    this.s.start = start;
    this.s.goal = goal;
    this.applyControls(c);
    return true;
  }

  /** The controls of a restored case: models, planner, mode and the planner settings. */
  applyControls(c) {
    const $ = this.demo.$;
    $("[name=models]").value = c.models;
    $("[name=planner]").value = c.planner;
    $("[name=loop]").value = c.mode;
    for (const k of SETTINGS) $(`[name=${k}]`).value = String(c.settings[k]);
    if (c.bench) this.demo.bench.set(c.bench);
    this.demo.setBusy(this.s.busy);
  }

  /** Copy link: the link in a field under the toolbar (selected), and on the clipboard where the browser allows. */
  async copyLink() {
    const $ = this.demo.$;
    const link = this.link();
    if (!link) return;
    const field = $("[name=link]");
    const note = $(".share-note");
    field.value = link;
    $(".share").hidden = false;
    this.demo.dataset.link = link;
    field.focus();
    field.select();
    try {
      await navigator.clipboard.writeText(link);
      note.textContent = "Copied to the clipboard.";
    } catch {
      note.textContent = "Copy it from the field (the browser did not allow the clipboard).";
    }
  }
}
