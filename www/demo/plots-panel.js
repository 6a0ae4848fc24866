// The plots panel: planning cost per iteration (with the iteration slider), plan time, the
// executed trajectory in latent space (PCA) and the planning Hessian's condition number, for
// the plans in `s.results`. The charts themselves are plots.js's.
import { COLORS, barChart, fitCanvas, fmt, lineChart, pathPlot } from "../plots.js";
import { LABELS } from "./labels.js";

export class PlotsPanel {
  /** `root` is the panel's section; `store` the demo's (its `results` and `iter`). */
  constructor(root, store) {
    this.panel = root;
    this.s = store.state;
    this.$ = (sel) => root.querySelector(sel);
  }

  get hidden() {
    return this.panel.hidden;
  }

  draw() {
    const $ = this.$;
    const rs = this.s.results;
    const iter = this.s.iter;
    const widthOf = (sel) => Math.max(220, Math.min(560, ($(sel).clientWidth || 420) - 18));
    let w = widthOf(".loss");
    const ctx = fitCanvas($(".loss canvas"), w, 200);
    const maxIter = Math.max(0, ...rs.map((r) => r.losses.length));
    lineChart(ctx, w, 200, rs.map((r) => ({ label: LABELS[r.variant], color: COLORS[r.variant], values: r.losses })), {
      marker: iter,
      xLabel: "iteration",
      yLabel: "cost",
    });
    const it = $("[name=iter]");
    it.max = String(Math.max(0, maxIter - 1));
    it.disabled = !maxIter;
    $(".itext").textContent =
      iter == null ? "final" : `${iter}: ` + rs.map((r) => `${LABELS[r.variant]} ${fmt(r.losses[Math.min(iter, r.losses.length - 1)])}`).join(", ");
    w = widthOf(".times");
    const tctx = fitCanvas($(".times canvas"), w, 70);
    if (rs.length)
      barChart(tctx, w, 70, rs.map((r) => ({ label: LABELS[r.variant], color: COLORS[r.variant], value: r.planMs, text: `${fmt(r.planMs)} ms${r.mpcMs != null ? ` a plan (MPC episode ${fmt(r.mpcMs)} ms)` : ""}` })));
    else tctx.fillText("no plan yet", 8, 30);
    w = widthOf(".pca");
    const pctx = fitCanvas($(".pca canvas"), w, 180);
    const pw = rs.length ? w / rs.length : w;
    rs.forEach((r, i) => {
      if (!r.pca) return;
      pctx.save();
      pctx.translate(i * pw, 0);
      pathPlot(pctx, pw, 180, r.pca.points, COLORS[r.variant], [LABELS[r.variant], `PC1 ${Math.round(100 * r.pca.explained[0])}%, PC2 ${Math.round(100 * r.pca.explained[1])}% of variance`]);
      pctx.restore();
    });
    if (!rs.length) pctx.fillText("no plan yet", 8, 30);
    $(".pcatext").textContent = rs.length && rs.every((r) => r.pca)
      ? "Mean cosine of successive latent velocities: " + rs.map((r) => `${LABELS[r.variant]} ${fmt(r.pca.meanCosine)}`).join(", ") + " (1 = perfectly straight)."
      : "";
    const cond = rs.filter((r) => r.conditioning && Number.isFinite(r.conditioning.condition));
    $(".cond").hidden = !cond.length;
    if (cond.length) {
      w = widthOf(".cond");
      const cctx = fitCanvas($(".cond canvas"), w, 70);
      barChart(cctx, w, 70, cond.map((r) => ({ label: LABELS[r.variant], color: COLORS[r.variant], value: Math.log10(Math.max(1, r.conditioning.condition)), text: `κ = ${fmt(r.conditioning.condition)}` })));
    }
  }
}
