// The element's shadow DOM: the toolbar, the planner settings, the editor canvas, the runs and
// playback, the heatmaps and the plots (styled by demo.css). The parts find their nodes in it by
// name and class.
import { ENVS } from "./envs.js";
import { EDITOR_SIZE } from "./editor.js";
import { LAND_SIDE } from "./landscape.js";
import { SPEEDS } from "./playback.js";
import { BENCH_TEMPLATE } from "./benchmark-panel.js";

/** The planner settings' initial values (the paper's defaults). */

export const TEMPLATE = `
<link rel="stylesheet" href="${new URL("../demo.css", import.meta.url)}">
<div class="se">
  <div class="bar" role="toolbar" aria-label="Demo controls">
    <label>Environment <select name="env">${ENVS.map(([v, l]) => `<option value="${v}">${l}</option>`).join("")}</select></label>
    <span class="seg" role="group" aria-label="What a click places">
      <button type="button" name="mode-start" aria-pressed="false" title="Place the start (key S)">Start <kbd>S</kbd></button>
      <button type="button" name="mode-goal" aria-pressed="true" title="Place the goal (key G)">Goal <kbd>G</kbd></button>
    </span>
    <button type="button" name="random" title="A random reachable pair (key R)">Random pair <kbd>R</kbd></button>
    <label>Model <select name="models">
      <option value="straight">Straightened</option>
      <option value="plain">Unstraightened</option>
      <option value="both">Both, side by side</option>
    </select></label>
    <label>Planner <select name="planner"><option value="gd">Gradient descent</option><option value="cem">CEM</option></select></label>
    <label>Mode <select name="loop"><option value="open-loop">Open loop</option><option value="mpc" title="Each replan starts from the previous plan without its executed chunk (the paper's code)">MPC</option><option value="mpc-cold" title="Each replan starts from the zero action">MPC, cold starts</option></select></label>
    <button type="button" name="plan" class="primary" title="Plan (key P)">Plan <kbd>P</kbd></button>
    <button type="button" name="copy-link" title="Copy a link that opens this case: the environment, start and goal, the models, the planner and its settings">Copy link</button>
  </div>
  <p class="share" hidden><label>Link to this case <input name="link" type="text" readonly spellcheck="false"></label> <output class="share-note" aria-live="polite"></output></p>
  <details class="adv">
    <summary>Planner settings</summary>
    <div class="grid">
      <label>Horizon <input name="horizon" type="number" min="1" max="20" step="1"></label>
      <label>GD steps <input name="steps" type="number" min="1" max="1000" step="1"></label>
      <label>GD learning rate <input name="lr" type="number" min="0.001" max="10" step="0.01"></label>
      <label title="Descents per plan, batched: the zero plan and noisy starts; the cheapest result wins (1 = the paper's GD)">GD restarts <input name="restarts" type="number" min="1" max="16" step="1"></label>
      <label>Cost <select name="cost"><option value="">default (terminal; for MPC weighted, PushT staged)</option><option value="terminal">terminal</option><option value="weighted">weighted</option><option value="staged">staged</option></select></label>
      <label>CEM samples <input name="samples" type="number" min="8" max="2000" step="1"></label>
      <label>CEM elites <input name="elites" type="number" min="2" max="500" step="1"></label>
      <label>CEM iterations <input name="iterations" type="number" min="1" max="100" step="1"></label>
    </div>
  </details>
  <div class="progress" hidden><progress max="1" value="0"></progress> <span class="ptext"></span></div>
  <p class="msg" role="status" aria-live="polite">Loading…</p>
  <div class="stage">
    <figure class="editor">
      <p class="err" role="alert" hidden></p>
      <canvas class="env" width="${EDITOR_SIZE}" height="${EDITOR_SIZE}" tabindex="0"
        aria-label="Environment: click to place the start or the goal; arrow keys move it"></canvas>
      <figcaption class="hint"></figcaption>
      <p class="legend" hidden></p>
      <div class="extra">
        <label class="door" hidden>Door height <input name="door" type="range" step="0.5"></label>
        <label class="angle" hidden><span>Block angle (<span class="which">goal</span>)</span> <input name="angle" type="range" min="-180" max="180" step="1"></label>
      </div>
    </figure>
    <div class="runs" data-panel="plan"></div>
  </div>
  <div class="playback" data-panel="plan" role="group" aria-label="Playback">
    <button type="button" name="replay" title="Replay from the start (key Home)">⟲ Replay</button>
    <button type="button" name="back" title="One step back (key ,)">◀ Step</button>
    <button type="button" name="play" title="Play / pause (space)">▶ Play</button>
    <button type="button" name="fwd" title="One step forward (key .)">Step ▶</button>
    <label>Speed <select name="speed">${SPEEDS.map((s) => `<option value="${s}" ${s === 1 ? "selected" : ""}>${s}×</option>`).join("")}</select></label>
    <input name="frame" type="range" min="0" max="0" value="0" aria-label="Playback position">
    <output class="ftext">–</output>
  </div>
  <section class="heat" data-panel="heatmaps">
    <h2>Distance to the goal, from every cell</h2>
    <div class="panels">
      <figure data-kind="straight"><canvas></canvas><figcaption><b>straightened</b> latent ‖z − z_goal‖² <span class="rho"></span></figcaption></figure>
      <figure data-kind="plain"><canvas></canvas><figcaption><b>unstraightened</b> latent ‖z − z_goal‖² <span class="rho"></span></figcaption></figure>
      <figure data-kind="geodesic"><canvas></canvas><figcaption><b>geodesic</b> (shortest path) distance <span class="rho">ground truth</span> <span class="ref" title="What a latent that is the agent's position (x, y) would score: squared straight-line distance to the goal against the geodesic. Walls, obstacles and Teleport's jump keep it below 1; a latent above it has learned some of the scene's shortest paths."></span></figcaption></figure>
    </div>
    <div class="colorbar"><span>near</span><canvas width="256" height="12"></canvas><span>far</span>
      <small>one colour scale: each map is divided by its own maximum; grey = wall. ρ = Spearman rank correlation with the geodesic distance.</small></div>
    <p class="hover" aria-live="polite">Hover a cell to read the three distances.</p>
  </section>
  <section class="plots" data-panel="plots">
    <figure class="loss"><figcaption>Planning cost per iteration</figcaption><canvas></canvas>
      <label>Iteration <input name="iter" type="range" min="0" max="0" value="0"> <output class="itext">–</output></label>
      <small>Scrub to see the planned trajectory evolve (dashed, on the environment).</small></figure>
    <figure class="times"><figcaption>Plan time</figcaption><canvas></canvas></figure>
    <figure class="pca"><figcaption>Executed trajectory in latent space (PCA)</figcaption><canvas></canvas><small class="pcatext"></small></figure>
    <figure class="cond" hidden><figcaption>Planning Hessian condition number</figcaption><canvas></canvas></figure>
    <figure class="land"><figcaption>Action-space loss landscape</figcaption>
      <p><button type="button" name="landscape" title="Compute the landscape for the current start and goal (key L)">Compute landscape <kbd>L</kbd></button>
        <progress class="lprog" max="1" value="0" hidden></progress> <output class="ltext"></output></p>
      <div class="lpanels"></div>
      <small>Each cell fixes the plan's first action (x → right, y ↓ down, as on the map; ${LAND_SIDE} × ${LAND_SIDE} over the
        action box) and lets GD optimise the rest; its colour is the lowest cost reached (dark = low, each model on its own
        scale). ☆ marks the first action of the model's last GD plan. A single smooth basin is what makes gradient planning work.</small></figure>
  </section>
  ${BENCH_TEMPLATE}
</div>`;
