// The env's models in the main worker: loading both (downloaded at once, with a progress bar),
// saying which are ready and which the manifest lacks, and loading them again, with the env,
// after the worker died and was restarted (the user's start and goal are kept).
import { VARIANTS } from "../worker-protocol.js";
import { LABELS } from "./labels.js";
import { ENV_LABEL } from "./envs.js";

export class Models {
  /** `demo` is the element: its state `s` (`env`, `loaded`, `missing`), `$`, `client`, `weights` and messages. */
  constructor(demo) {
    this.demo = demo;
    this.s = demo.s;
    /** What the message line says once the models are in (and again after the warm-up or a case). */
    this.readyText = "";
  }

  /** Loads env `name`'s models into the main worker; `s.loaded` and `s.missing` say what came. */
  async load(name) {
    const { demo, s } = this;
    s.loaded = {};
    s.missing = [];
    demo.setBusy(false);
    const bar = demo.$(".progress");
    const failures = [];
    const done = { straight: 0, plain: 0 };
    bar.hidden = false;
    demo.$("progress").value = 0;
    // Both files download at once; each is checked and loaded as soon as it is in.
    await Promise.all(
      VARIANTS.map(async (variant) => {
        try {
          const out = await demo.client.call("load", { env: name, variants: [variant], weights: demo.weights }, (p) => {
            done[variant] = p.total ? p.loaded / p.total : 0;
            demo.$("progress").value = (done.straight + done.plain) / 2;
            demo.$(".ptext").textContent = `${p.cached ? "From cache" : "Downloading"} ${p.file}: ${(p.loaded / 1e6).toFixed(2)} / ${((p.total || 0) / 1e6).toFixed(2)} MB`;
          });
          if (s.env !== name) return;
          for (const m of out.loaded) s.loaded[m.variant] = m;
          s.missing.push(...out.missing);
        } catch (err) {
          if (s.env === name) failures.push(err.message);
        }
      }),
    );
    if (s.env !== name) return;
    s.missing.sort().reverse(); // straight before plain
    bar.hidden = true;
    if (failures.length) demo.error(new Error(`Could not load a model: ${failures.join("; ")}`));
    const have = demo.loadedVariants();
    const names = have.map((v) => LABELS[v]);
    this.readyText =
      s.missing.length
        ? `${ENV_LABEL[name]}: weights not available yet (${s.missing.join(", ")} ${s.missing.length > 1 ? "are" : "is"} not in the manifest). ` +
            (names.length ? `Loaded: ${names.join(", ")}.` : "You can still place start and goal and see the geodesic map.")
        : names.length
          ? `${ENV_LABEL[name]}: ${names.join(" and ")} models ready. Place a start and a goal, then press Plan.`
          : `${ENV_LABEL[name]}: no models loaded.`;
    demo.message(this.readyText);
    demo.dataset.models = have.join(",");
    demo.dataset.cached = have.filter((v) => s.loaded[v].cached).join(",");
    demo.setBusy(false);
  }

  /** After a worker death: reload the env and its models, keep the user's start and goal. */
  async recover(err) {
    const { demo, s } = this;
    demo.error(err);
    demo.setBusy(false);
    const { start, goal, env } = s;
    try {
      await demo.client.call("init");
      await demo.client.call("envInfo", { env });
      s.loaded = {};
      await this.load(env);
      s.start = start;
      s.goal = goal;
      await demo.editor.refresh();
      demo.message(`Recovered: the worker was restarted; your start and goal are kept.`);
    } catch (e) {
      demo.error(e);
    }
  }
}
