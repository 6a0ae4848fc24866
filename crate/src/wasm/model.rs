//! `Model`: a world model loaded from a weights file, bound to JS: loading, encoding, decoding,
//! heatmaps, the landscape and conditioning (its planning is `planning.rs`'s).

use candle_core::{Device, Tensor};
use serde::Serialize;
use wasm_bindgen::prelude::*;
use web_time::Instant;

use super::args::{byte_array, env_kind, floats, length_mismatch, optional_floats, whole};
use super::env::Env;
use super::error::{about, err, js, js_nan, named, ApiError};
use crate::env::check_state_shape;
use crate::eval::heatmap::{self, GridEmbedding};
use crate::eval::sim;
use crate::model::weights::{self, ManifestEntry};
use crate::model::WorldModel;
use crate::plan::fast::FastRollout;
use crate::plan::{self, conditioning, Bounds, Cost, PlanOptions, Planner};

/// A world model loaded from the bytes of a weights file, with the planner and heatmaps.
#[wasm_bindgen]
pub struct Model {
    pub(super) model: WorldModel,
    /// The planner's view of `model` (its rollout as one op with a hand-written backward pass).
    pub(super) dynamics: FastRollout,
    /// The grid embedding of the last heatmap's scene, keyed by that scene (agent removed).
    pub(super) grid: Option<(Vec<f32>, GridEmbedding)>,
}

/// Planner options from JS (every field optional; the defaults are [`planDefaults`]'s).
pub(super) fn plan_options(value: JsValue) -> Result<PlanOptions, ApiError> {
    if value.is_undefined() || value.is_null() {
        return Ok(PlanOptions::default());
    }
    // Through serde_json: serde-wasm-bindgen reads only the fields it knows, so a misspelt
    // option would be ignored silently instead of refused.
    let json: serde_json::Value = serde_wasm_bindgen::from_value(value)
        .map_err(|e| ApiError::coded("bad-option", &format!("plan options: {e}")))?;
    serde_json::from_value(json).map_err(|e| ApiError::coded("bad-option", &format!("plan options: {e}")))
}

/// The planner's default options (`{ planner: "gd", horizon: 5, steps: 100, lr: 0.1, … }`): the
/// paper's settings, as `plan`, `mpc` and the CLI apply them. The front end reads them here.
#[wasm_bindgen(js_name = planDefaults)]
pub fn plan_defaults() -> Result<JsValue, ApiError> {
    js(&PlanOptions::default())
}

/// What `heatmap` returns.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
pub(super) struct HeatmapOut {
    width: usize,
    height: usize,
    latent: Vec<f32>,
    geodesic: Vec<f32>,
    spearman: f64,
    pearson: f64,
    position_spearman: f64,
    position_pearson: f64,
    ms: f64,
    grid_ms: f64,
    cached: bool,
}

impl Model {
    pub(super) fn wrap(model: WorldModel) -> Result<Model, ApiError> {
        Ok(Model { dynamics: FastRollout::new(&model).map_err(err)?, model, grid: None })
    }

    pub(super) fn check_env(&self, env: &Env) -> Result<(), ApiError> {
        if env.0.kind() != self.model.cfg.env {
            return Err(ApiError::coded(
                "wrong-env",
                &format!("this model is for {}, not {}", self.model.cfg.env, env.0.kind()),
            ));
        }
        Ok(())
    }

    pub(super) fn latents(&self, env: &Env, states: &[&[f32]]) -> Result<Tensor, ApiError> {
        self.check_env(env)?;
        sim::observe(&self.model, env.0.as_ref(), states).map_err(err)
    }

    /// The latents of a start and a goal of `env` (a refusal names the state at fault).
    pub(super) fn pair_latents(&self, env: &Env, start: &[f32], goal: &[f32]) -> Result<Tensor, ApiError> {
        self.check_env(env)?;
        check_state_shape(env.0.state_names(), start).map_err(named("start"))?;
        check_state_shape(env.0.state_names(), goal).map_err(named("goal"))?;
        self.latents(env, &[start, goal])
    }
}

#[wasm_bindgen]
impl Model {
    /// Loads a model file for the named environment (refuses other envs' models, truncated or
    /// corrupted bytes, and tensors that do not match the file's config).
    #[wasm_bindgen(constructor)]
    pub fn new(
        #[wasm_bindgen(unchecked_param_type = "Uint8Array | number[]")] bytes: JsValue,
        #[wasm_bindgen(js_name = "envName", unchecked_param_type = "string")] env_name: JsValue,
    ) -> Result<Model, ApiError> {
        console_error_panic_hook::set_once();
        let bytes = byte_array(&bytes, "bytes")?;
        let env = env_kind(&env_name, "envName")?;
        // The file's config first, so that a refusal names the argument at fault: a file that
        // cannot be read is `bytes`', a good file of another environment `envName`'s.
        weights::read_config(&bytes, None).map_err(named("bytes"))?;
        weights::read_config(&bytes, Some(env)).map_err(named("envName"))?;
        Model::wrap(weights::load(&bytes, Some(env)).map_err(named("bytes"))?)
    }

    /// Loads a model as `weights/manifest.json` lists it (`entry` is one element of its
    /// `models`): the sha256, size and config must match, or the error names the file.
    #[wasm_bindgen(js_name = fromManifest)]
    pub fn from_manifest(
        #[wasm_bindgen(unchecked_param_type = "Uint8Array | number[]")] bytes: JsValue,
        entry: JsValue,
    ) -> Result<Model, ApiError> {
        console_error_panic_hook::set_once();
        let bytes = byte_array(&bytes, "bytes")?;
        let entry: ManifestEntry = serde_wasm_bindgen::from_value(entry)
            .map_err(|e| ApiError::coded("bad-file", &format!("entry: not a manifest entry: {e}")))?;
        // Bytes that differ from what the entry lists are the bytes' fault.
        Model::wrap(weights::load_listed(&bytes, &entry).map_err(named("bytes"))?)
    }

    /// The model's config (as stored in the file).
    pub fn config(&self) -> Result<JsValue, ApiError> {
        js(&self.model.cfg)
    }

    /// Latent size.
    #[wasm_bindgen(getter, js_name = latentDim)]
    pub fn latent_dim(&self) -> usize {
        self.model.cfg.latent_dim
    }

    /// Proprio inputs per frame (0: the model sees frames only).
    #[wasm_bindgen(getter, js_name = proprioDim)]
    pub fn proprio_dim(&self) -> usize {
        self.model.cfg.proprio_dim
    }

    /// Side of the model's square input frames.
    #[wasm_bindgen(getter, js_name = imageSize)]
    pub fn image_size(&self) -> usize {
        self.model.cfg.image_size
    }

    /// Side of the decoded frames (`decodeRgba`'s): 64 px, whatever the input size.
    #[wasm_bindgen(getter, js_name = decodedSize)]
    pub fn decoded_size(&self) -> usize {
        crate::model::DECODED_SIZE
    }

    /// Encodes `n` RGB frames (n × S × S × 3 bytes, S = the config's image size; n ≤ 10000) to n
    /// latents (row-major). A model with a proprio encoder (`proprioDim` > 0) also needs each
    /// frame's proprio inputs (`n × proprioDim` numbers: Wall's x, y; the mazes' x, y, vx, vy;
    /// PushT's pusher x, y, vx, vy) in `proprio`; `encodeStates` takes them from the states
    /// instead.
    pub fn encode(
        &self,
        #[wasm_bindgen(unchecked_param_type = "Uint8Array | Uint8ClampedArray | number[]")] rgb: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] n: JsValue,
        #[wasm_bindgen(unchecked_optional_param_type = "Float32Array | Float64Array | number[] | null")]
        proprio: JsValue,
    ) -> Result<Vec<f32>, ApiError> {
        let rgb = byte_array(&rgb, "rgb")?;
        let n = whole(&n, "n", 0, 10_000)?;
        let proprio = optional_floats(&proprio, "proprio")?.unwrap_or_default();
        let frame = self.model.cfg.image_size * self.model.cfg.image_size * 3;
        let z = self.model.encode_rgb(&rgb, &proprio, n).map_err(|e| {
            // Frames of the right size: the proprio inputs are at fault.
            let param =
                if rgb.len() == n * frame { "proprio" } else { length_mismatch(rgb.len(), frame, "rgb", "rgb, n") };
            about(param, e)
        })?;
        z.flatten_all().and_then(|t| t.to_vec1()).map_err(ApiError::internal)
    }

    /// Renders `state` of `env` at the model's input size and encodes it.
    #[wasm_bindgen(js_name = encodeState)]
    pub fn encode_state(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] state: JsValue,
    ) -> Result<Vec<f32>, ApiError> {
        let state = floats(&state, "state")?;
        self.check_env(env)?;
        check_state_shape(env.0.state_names(), &state).map_err(named("state"))?;
        let z = self.latents(env, &[&state])?;
        z.flatten_all().and_then(|t| t.to_vec1()).map_err(ApiError::internal)
    }

    /// Encodes `n` states given flat (`n × stateLen`, n ≤ 10000): `n × latentDim` latents.
    #[wasm_bindgen(js_name = encodeStates)]
    pub fn encode_states(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] states: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] n: JsValue,
    ) -> Result<Vec<f32>, ApiError> {
        let states = floats(&states, "states")?;
        let n = whole(&n, "n", 1, 10_000)?;
        self.check_env(env)?;
        let len = env.0.state_names().len();
        if states.len() != n * len {
            return Err(ApiError::new(&format!(
                "{}: expected 1..=10000 states of {len} numbers, got {} numbers for n = {n}",
                length_mismatch(states.len(), len, "states", "states, n"),
                states.len()
            )));
        }
        let refs: Vec<&[f32]> = states.chunks_exact(len).collect();
        for s in &refs {
            check_state_shape(env.0.state_names(), s).map_err(named("states"))?;
        }
        let z = self.latents(env, &refs)?;
        z.flatten_all().and_then(|t| t.to_vec1()).map_err(ApiError::internal)
    }

    /// Decodes `n` latents (flat; n ≤ 1000) into `n` RGBA frames of `decodedSize` (the imagined
    /// rollout).
    #[wasm_bindgen(js_name = decodeRgba)]
    pub fn decode_rgba(
        &self,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] latents: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] n: JsValue,
    ) -> Result<Vec<u8>, ApiError> {
        let latents = floats(&latents, "latents")?;
        let n = whole(&n, "n", 1, 1000)?;
        let d = self.model.cfg.latent_dim;
        if latents.len() != n * d || latents.iter().any(|v| !v.is_finite()) {
            let param = if latents.len() != n * d {
                length_mismatch(latents.len(), d, "latents", "latents, n")
            } else {
                "latents"
            };
            return Err(ApiError::new(&format!(
                "{param}: expected 1..=1000 latents of {d} finite numbers, got {} numbers for n = {n}",
                latents.len()
            )));
        }
        let z = Tensor::from_vec(latents, (n, d), &Device::Cpu).map_err(ApiError::internal)?;
        let rgb = self.model.decode_rgb(&z).map_err(err)?;
        Ok(rgb.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect())
    }

    /// The heatmap of `goal` (a state of `env`; its agent position is the goal, the rest — door,
    /// block — the scene): `{ width, height, latent (squared latent distance per cell, row-major,
    /// NaN where blocked), geodesic (NaN where blocked or unreachable), spearman, pearson,
    /// positionSpearman, positionPearson (what a latent that is the agent's position would score:
    /// the squared straight-line distance to the goal against the geodesic), ms, gridMs, cached }`.
    /// The grid's embeddings are kept for the scene, so a new goal in the same scene costs one
    /// encode and a Dijkstra.
    pub fn heatmap(
        &mut self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goal: JsValue,
    ) -> Result<JsValue, ApiError> {
        let goal = floats(&goal, "goal")?;
        self.check_env(env)?;
        check_state_shape(env.0.state_names(), &goal).map_err(named("goal"))?;
        let t = Instant::now();
        let sim = env.0.as_ref();
        let placed = sim.place_agent(&goal, goal[0], goal[1]).map_err(named("goal"))?;
        let mut key = placed.clone();
        key[0] = 0.0;
        key[1] = 0.0;
        let cached = matches!(&self.grid, Some((k, _)) if *k == key);
        let mut grid_ms = 0.0;
        if !cached {
            let g = Instant::now();
            let emb = GridEmbedding::new(&self.model, sim, &placed).map_err(named("goal"))?;
            grid_ms = g.elapsed().as_secs_f64() * 1e3;
            self.grid = Some((key, emb));
        }
        let emb = &self.grid.as_ref().ok_or_else(|| ApiError::internal("no grid"))?.1;
        let h = heatmap::heatmap(&self.model, sim, emb, &placed).map_err(named("goal"))?;
        js_nan(&HeatmapOut {
            width: emb.grid.width,
            height: emb.grid.height,
            latent: h.latent.iter().map(|v| v.unwrap_or(f32::NAN)).collect(),
            geodesic: h.geodesic.distances.iter().map(|v| v.unwrap_or(f32::NAN)).collect(),
            spearman: h.spearman,
            pearson: h.pearson,
            position_spearman: h.position_spearman,
            position_pearson: h.position_pearson,
            ms: t.elapsed().as_secs_f64() * 1e3,
            grid_ms,
            cached,
        })
    }

    /// The paper's action-space loss landscape from `start` to `goal`: the first action is fixed
    /// to each cell of a `side × side` grid over the action box (constant over its chunk), the
    /// rest of the plan is optimised by GD (all the cells asked for in one batch), and each cell
    /// gets the lowest cost reached. Only cells `cellStart..cellEnd` are computed, numbered row by
    /// row (cell (i, j) is `j · side + i`), so a caller can split the grid into blocks and report
    /// progress between them. Returns `{ side, cellStart, cellEnd, low, high (the action box: cell
    /// (i, j) has first action low + (i + ½, j + ½)/side · (high − low)), values (one per cell, in
    /// order), ms }`. Options as for `plan` (GD only; `horizon` ≥ 2).
    // The JS signature: positional arguments as the worker calls them.
    #[allow(clippy::too_many_arguments)]
    pub fn landscape(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] start: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goal: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] side: JsValue,
        #[wasm_bindgen(js_name = "cellStart", unchecked_param_type = "number")] cell_start: JsValue,
        #[wasm_bindgen(js_name = "cellEnd", unchecked_param_type = "number")] cell_end: JsValue,
        options: JsValue,
    ) -> Result<JsValue, ApiError> {
        let (start, goal) = (floats(&start, "start")?, floats(&goal, "goal")?);
        let side = whole(&side, "side", 0, 64)?;
        let (c0, c1) = (whole(&cell_start, "cellStart", 0, 64 * 64)?, whole(&cell_end, "cellEnd", 0, 64 * 64)?);
        let opts = plan_options(options)?;
        let Planner::Gd(gd) = opts.planner(Cost::Terminal) else {
            return Err(ApiError::new("planner: the landscape is defined for the GD planner only"));
        };
        let z = self.pair_latents(env, &start, &goal)?;
        let narrow = |lo| z.narrow(0, lo, 1).map_err(ApiError::internal);
        let space = env.0.action_space();
        let bounds = Bounds::for_model(&self.model, &space);
        let fs = self.model.cfg.frameskip;
        let t = Instant::now();
        let values = plan::landscape::landscape(
            &self.dynamics,
            &narrow(0)?,
            &narrow(1)?,
            &bounds,
            &plan::landscape::Grid { side, cells: c0..c1, low: space.low, high: space.high },
            |ax, ay| self.model.normalize_actions(&[ax, ay].repeat(fs)),
            &gd,
        )
        .map_err(|e| {
            // The grid the core refused: its side, the plan's horizon (an option) or the cells.
            if !(2..=64).contains(&side) {
                about("side", e)
            } else if gd.horizon < 2 {
                about("horizon", e)
            } else if c0 >= c1 || c1 > side * side {
                about("cellStart, cellEnd", e)
            } else {
                err(e)
            }
        })?;
        #[derive(Serialize)]
        #[serde(rename_all = "camelCase")]
        struct LandscapeOut {
            side: usize,
            cell_start: usize,
            cell_end: usize,
            low: [f32; 2],
            high: [f32; 2],
            values: Vec<f32>,
            ms: f64,
        }
        js(&LandscapeOut {
            side,
            cell_start: c0,
            cell_end: c1,
            low: space.low,
            high: space.high,
            values,
            ms: t.elapsed().as_secs_f64() * 1e3,
        })
    }

    /// The planning problem's conditioning at the start of GD from `start` (the paper's
    /// Theorem): `{ condition (σ_max/σ_min⁺ of JᵀJ, J = ∂ẑ_H/∂actions at the zero plan),
    /// singularValues (of J), rank, reachableCondition ((σ_1/σ_reach)² over the `reach` latent
    /// directions the actions reach: the env's pose dimension), reach }`. `horizon` defaults to 5.
    pub fn conditioning(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] start: JsValue,
        #[wasm_bindgen(unchecked_optional_param_type = "number | null")] horizon: JsValue,
    ) -> Result<JsValue, ApiError> {
        let start = floats(&start, "start")?;
        // The horizons `conditioning::at_start` takes.
        let horizon = if horizon.is_undefined() || horizon.is_null() { 5 } else { whole(&horizon, "horizon", 1, 64)? };
        self.check_env(env)?;
        check_state_shape(env.0.state_names(), &start).map_err(named("start"))?;
        let z0 = self.latents(env, &[&start])?;
        let bounds = Bounds::for_model(&self.model, &env.0.action_space());
        let reach = env.0.kind().pose(&start).len();
        let c = conditioning::at_start(&self.dynamics, &z0, &bounds.zero, horizon, reach).map_err(err)?;
        js(&c)
    }
}
