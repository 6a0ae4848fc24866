//! The whole JavaScript-facing API: thin newtypes over the core, every method returning
//! `Result<_, JsError>` so bad input becomes a JS `Error` naming the problem, never a trap.
//! Bulk numbers cross as typed arrays (`Vec<f32>`, `Vec<u8>`), structured results through
//! `serde_wasm_bindgen`.

use serde::Serialize;
use wasm_bindgen::prelude::*;

use crate::env::geodesic::{distance_map, Neighbors};
use crate::env::render::rgba_to_rgb;
use crate::env::{self, check_state_shape, EnvKind, Environment};
use crate::model::weights::{self, ManifestEntry};
use crate::model::WorldModel;

fn js<T: Serialize + ?Sized>(value: &T) -> Result<JsValue, JsError> {
    value
        .serialize(&serde_wasm_bindgen::Serializer::json_compatible())
        .map_err(|e| JsError::new(&e.to_string()))
}

fn err(e: crate::Error) -> JsError {
    JsError::new(&e.to_string())
}

/// A JS number used as a seed: a non-negative integer below 2^53.
fn seed(value: f64) -> Result<u64, JsError> {
    if value.is_finite() && value >= 0.0 && value.fract() == 0.0 && value <= 9_007_199_254_740_991.0 {
        Ok(value as u64)
    } else {
        Err(JsError::new(&format!("seed must be a non-negative integer below 2^53, got {value}")))
    }
}

/// A frame size in pixels: an integer in 8..=2048.
fn frame_size(value: f64) -> Result<usize, JsError> {
    if value.is_finite() && value.fract() == 0.0 && (8.0..=2048.0).contains(&value) {
        Ok(value as usize)
    } else {
        Err(JsError::new(&format!("size must be an integer from 8 to 2048, got {value}")))
    }
}

/// Sets up readable panic messages in the console (once per page).
#[wasm_bindgen(start)]
pub fn start() {
    console_error_panic_hook::set_once();
}

/// The environment names, in display order.
#[wasm_bindgen(js_name = envNames)]
pub fn env_names() -> Vec<String> {
    EnvKind::ALL.iter().map(|k| k.name().to_string()).collect()
}

/// One simulator: Wall, UMaze, Medium, Teleported-PointMaze or PushT.
#[wasm_bindgen]
pub struct Env(Box<dyn Environment>);

#[wasm_bindgen]
impl Env {
    /// A new environment by name (`wall`, `umaze`, `medium`, `teleport`, `pusht`).
    #[wasm_bindgen(constructor)]
    pub fn new(name: &str) -> Result<Env, JsError> {
        console_error_panic_hook::set_once();
        Ok(Env(env::make(name.parse().map_err(err)?)))
    }

    /// The environment's name.
    #[wasm_bindgen(getter)]
    pub fn name(&self) -> String {
        self.0.kind().name().to_string()
    }

    /// Names of the state vector's components.
    #[wasm_bindgen(js_name = stateNames)]
    pub fn state_names(&self) -> Vec<String> {
        self.0.state_names().iter().map(|s| s.to_string()).collect()
    }

    /// Starts a new episode from a seed; returns the state.
    pub fn reset(&mut self, seed_value: f64) -> Result<Vec<f32>, JsError> {
        Ok(self.0.reset(seed(seed_value)?))
    }

    /// One env step; returns `{ state, terminated, truncated, teleported }`.
    pub fn step(&mut self, ax: f32, ay: f32) -> Result<JsValue, JsError> {
        js(&self.0.step([ax, ay]).map_err(err)?)
    }

    /// The current state.
    pub fn state(&self) -> Vec<f32> {
        self.0.state()
    }

    /// Places the simulator in a state (refused inside walls, with the reason).
    #[wasm_bindgen(js_name = setState)]
    pub fn set_state(&mut self, state: Vec<f32>) -> Result<(), JsError> {
        self.0.set_state(&state).map_err(err)
    }

    /// The current state as `size × size` RGBA bytes.
    pub fn render(&self, size: f64) -> Result<Vec<u8>, JsError> {
        Ok(self.0.render(frame_size(size)?))
    }

    /// Any state as `size × size` RGBA bytes, without changing the simulator.
    #[wasm_bindgen(js_name = renderState)]
    pub fn render_state(&self, state: Vec<f32>, size: f64) -> Result<Vec<u8>, JsError> {
        check_state_shape(self.0.state_names(), &state).map_err(err)?;
        Ok(self.0.render_state(&state, frame_size(size)?))
    }

    /// `{ low: [x, y], high: [x, y] }`.
    #[wasm_bindgen(js_name = actionSpace)]
    pub fn action_space(&self) -> Result<JsValue, JsError> {
        js(&self.0.action_space())
    }

    /// Whether `state` reaches `goal` by the paper's threshold.
    #[wasm_bindgen(js_name = isSuccess)]
    pub fn is_success(&self, state: Vec<f32>, goal: Vec<f32>) -> Result<bool, JsError> {
        check_state_shape(self.0.state_names(), &state).map_err(err)?;
        check_state_shape(self.0.state_names(), &goal).map_err(err)?;
        Ok(self.0.is_success(&state, &goal))
    }

    /// `{ start, goal }`: an evaluation pair, the goal reachable within 25 steps.
    #[wasm_bindgen(js_name = sampleStartGoal)]
    pub fn sample_start_goal(&mut self, seed_value: f64) -> Result<JsValue, JsError> {
        js(&self.0.sample_start_goal(seed(seed_value)?).map_err(err)?)
    }

    /// Whether the agent could stand at (x, y) with the rest of the current state kept.
    #[wasm_bindgen(js_name = isFree)]
    pub fn is_free(&self, x: f32, y: f32) -> bool {
        self.0.is_free(&self.0.state(), x, y)
    }

    /// The current state with the agent moved to (x, y) at rest (an error inside a wall).
    #[wasm_bindgen(js_name = placeAgent)]
    pub fn place_agent(&self, x: f32, y: f32) -> Result<Vec<f32>, JsError> {
        self.0.place_agent(&self.0.state(), x, y).map_err(err)
    }

    /// The heatmap grid: `{ x0, y0, cell, width, height }`.
    pub fn grid(&self) -> Result<JsValue, JsError> {
        js(&self.0.grid())
    }

    /// Geodesic distances from a goal position: `{ env, goal, neighbors, grid, distances }`
    /// (distances row-major, `null` for blocked cells).
    pub fn geodesic(&self, gx: f32, gy: f32, neighbors: u32) -> Result<JsValue, JsError> {
        let map = distance_map(self.0.as_ref(), &self.0.state(), [gx, gy], Neighbors::from_count(neighbors).map_err(err)?)
            .map_err(err)?;
        js(&map)
    }
}

/// A world model loaded from the bytes of a weights file.
#[wasm_bindgen]
pub struct Model(WorldModel);

#[wasm_bindgen]
impl Model {
    /// Loads a model file for the named environment (refuses other envs' models, truncated or
    /// corrupted bytes, and tensors that do not match the file's config).
    #[wasm_bindgen(constructor)]
    pub fn new(bytes: Vec<u8>, env_name: &str) -> Result<Model, JsError> {
        console_error_panic_hook::set_once();
        let env: EnvKind = env_name.parse().map_err(err)?;
        Ok(Model(weights::load(&bytes, Some(env)).map_err(err)?))
    }

    /// Loads a model as `weights/manifest.json` lists it (`entry` is one element of its
    /// `models`): the sha256, size and config must match, or the error names the file.
    #[wasm_bindgen(js_name = fromManifest)]
    pub fn from_manifest(bytes: Vec<u8>, entry: JsValue) -> Result<Model, JsError> {
        console_error_panic_hook::set_once();
        let entry: ManifestEntry =
            serde_wasm_bindgen::from_value(entry).map_err(|e| JsError::new(&format!("manifest entry: {e}")))?;
        Ok(Model(weights::load_listed(&bytes, &entry).map_err(err)?))
    }

    /// The model's config (as stored in the file).
    pub fn config(&self) -> Result<JsValue, JsError> {
        js(&self.0.cfg)
    }

    /// Latent size.
    #[wasm_bindgen(getter, js_name = latentDim)]
    pub fn latent_dim(&self) -> usize {
        self.0.cfg.latent_dim
    }

    /// Encodes `n` RGB frames (n × S × S × 3 bytes, S = the config's image size) to n latents
    /// (row-major).
    pub fn encode(&self, rgb: Vec<u8>, n: usize) -> Result<Vec<f32>, JsError> {
        let z = self.0.encode_rgb(&rgb, n).map_err(err)?;
        z.flatten_all().and_then(|t| t.to_vec1()).map_err(|e| JsError::new(&e.to_string()))
    }

    /// Renders `state` of `env` at the model's input size and encodes it.
    #[wasm_bindgen(js_name = encodeState)]
    pub fn encode_state(&self, env: &Env, state: Vec<f32>) -> Result<Vec<f32>, JsError> {
        if env.0.kind() != self.0.cfg.env {
            return Err(JsError::new(&format!("this model is for {}, not {}", self.0.cfg.env, env.0.kind())));
        }
        check_state_shape(env.0.state_names(), &state).map_err(err)?;
        let rgb = rgba_to_rgb(&env.0.render_state(&state, self.0.cfg.image_size));
        self.encode(rgb, 1)
    }
}
