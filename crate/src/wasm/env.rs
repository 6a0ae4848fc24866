//! `Env`: one simulator, bound to JS.

use wasm_bindgen::prelude::*;

use super::args::{env_kind, floats, frame_size, image_data, number, seed, show};
use super::error::{about, err, js, named, pair_name, ApiError};
use crate::env::geodesic::{distance_map, Neighbors};
use crate::env::{self, check_state_shape, Environment};
use crate::eval::sim;

/// One simulator: Wall, UMaze, Medium, Teleported-PointMaze or PushT.
#[wasm_bindgen]
pub struct Env(pub(super) Box<dyn Environment>);

#[wasm_bindgen]
impl Env {
    /// A new environment by name (`wall`, `umaze`, `medium`, `teleport`, `pusht`).
    #[wasm_bindgen(constructor)]
    pub fn new(#[wasm_bindgen(unchecked_param_type = "string")] name: JsValue) -> Result<Env, ApiError> {
        console_error_panic_hook::set_once();
        Ok(Env(env::make(env_kind(&name, "name")?)))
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
    pub fn reset(
        &mut self,
        #[wasm_bindgen(js_name = "seed", unchecked_param_type = "number")] seed_value: JsValue,
    ) -> Result<Vec<f32>, ApiError> {
        Ok(self.0.reset(seed(&seed_value)?))
    }

    /// One env step; returns `{ state, terminated, truncated, teleported }`.
    pub fn step(
        &mut self,
        #[wasm_bindgen(unchecked_param_type = "number")] ax: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] ay: JsValue,
    ) -> Result<JsValue, ApiError> {
        let (ax, ay) = (number(&ax, "ax")? as f32, number(&ay, "ay")? as f32);
        let step = self.0.step([ax, ay]).map_err(|e| about(pair_name(("ax", ax), ("ay", ay), "ax, ay"), e))?;
        js(&step)
    }

    /// The current state.
    pub fn state(&self) -> Vec<f32> {
        self.0.state()
    }

    /// Places the simulator in a state (refused inside walls, with the reason).
    #[wasm_bindgen(js_name = setState)]
    pub fn set_state(
        &mut self,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] state: JsValue,
    ) -> Result<(), ApiError> {
        self.0.set_state(&floats(&state, "state")?).map_err(named("state"))
    }

    /// The current state as `size × size` RGBA bytes.
    pub fn render(&self, #[wasm_bindgen(unchecked_param_type = "number")] size: JsValue) -> Result<Vec<u8>, ApiError> {
        Ok(self.0.render(frame_size(&size)?))
    }

    /// Any state as `size × size` RGBA bytes, without changing the simulator.
    #[wasm_bindgen(js_name = renderState)]
    pub fn render_state(
        &self,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] state: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] size: JsValue,
    ) -> Result<Vec<u8>, ApiError> {
        let state = state_of(self, &state, "state")?;
        Ok(self.0.render_state(&state, frame_size(&size)?))
    }

    /// The scene's geometry for drawing and editing: `{ x0, extent (the world square the frame
    /// shows), wall? { x0, x1, half, lo, hi } (Wall's band and door), tParts? ([cx, cy, hx, hy]
    /// per box of PushT's T, in the block's frame) }`.
    pub fn geometry(&self) -> Result<JsValue, ApiError> {
        js(&self.0.kind().geometry())
    }

    /// The current state as a `size × size` `ImageData`, for a canvas's `putImageData`.
    #[wasm_bindgen(js_name = renderImageData)]
    pub fn render_image_data(
        &self,
        #[wasm_bindgen(unchecked_param_type = "number")] size: JsValue,
    ) -> Result<web_sys::ImageData, ApiError> {
        let size = frame_size(&size)?;
        image_data(&self.0.render(size), size)
    }

    /// Any state as a `size × size` `ImageData`, without changing the simulator.
    #[wasm_bindgen(js_name = renderStateImageData)]
    pub fn render_state_image_data(
        &self,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] state: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] size: JsValue,
    ) -> Result<web_sys::ImageData, ApiError> {
        let (state, size) = (state_of(self, &state, "state")?, frame_size(&size)?);
        image_data(&self.0.render_state(&state, size), size)
    }

    /// `{ low: [x, y], high: [x, y] }`.
    #[wasm_bindgen(js_name = actionSpace)]
    pub fn action_space(&self) -> Result<JsValue, ApiError> {
        js(&self.0.action_space())
    }

    /// Whether `state` reaches `goal` by the paper's threshold.
    #[wasm_bindgen(js_name = isSuccess)]
    pub fn is_success(
        &self,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] state: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goal: JsValue,
    ) -> Result<bool, ApiError> {
        let state = state_of(self, &state, "state")?;
        let goal = state_of(self, &goal, "goal")?;
        Ok(self.0.is_success(&state, &goal))
    }

    /// `{ start, goal }`: an evaluation pair, the goal reachable within 25 steps.
    #[wasm_bindgen(js_name = sampleStartGoal)]
    pub fn sample_start_goal(
        &mut self,
        #[wasm_bindgen(js_name = "seed", unchecked_param_type = "number")] seed_value: JsValue,
    ) -> Result<JsValue, ApiError> {
        js(&self.0.sample_start_goal(seed(&seed_value)?).map_err(err)?)
    }

    /// Whether the agent could stand at (x, y) with the rest of the current state kept.
    #[wasm_bindgen(js_name = isFree)]
    pub fn is_free(
        &self,
        #[wasm_bindgen(unchecked_param_type = "number")] x: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] y: JsValue,
    ) -> Result<bool, ApiError> {
        let (x, y) = (number(&x, "x")? as f32, number(&y, "y")? as f32);
        Ok(self.0.is_free(&self.0.state(), x, y))
    }

    /// The current state with the agent moved to (x, y) at rest (an error inside a wall).
    #[wasm_bindgen(js_name = placeAgent)]
    pub fn place_agent(
        &self,
        #[wasm_bindgen(unchecked_param_type = "number")] x: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] y: JsValue,
    ) -> Result<Vec<f32>, ApiError> {
        let (x, y) = (number(&x, "x")? as f32, number(&y, "y")? as f32);
        self.0.place_agent(&self.0.state(), x, y).map_err(|e| about(pair_name(("x", x), ("y", y), "x, y"), e))
    }

    /// The heatmap grid: `{ x0, y0, cell, width, height }`.
    pub fn grid(&self) -> Result<JsValue, ApiError> {
        js(&self.0.grid())
    }

    /// Executes a flat `[ax, ay, …]` action array from `start` in a copy of this simulator (this
    /// one is left as it was): the visited states, flat, `(n + 1) × stateLen`.
    pub fn rollout(
        &self,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] start: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] actions: JsValue,
    ) -> Result<Vec<f32>, ApiError> {
        let start = floats(&start, "start")?;
        let actions = floats(&actions, "actions")?;
        if !actions.len().is_multiple_of(2) || actions.len() > 2 * 100_000 {
            return Err(ApiError::new(&format!(
                "actions must be a flat [ax, ay, …] array of at most 100000 pairs, got {} numbers",
                actions.len()
            )));
        }
        let mut sim = env::make(self.0.kind());
        let acts: Vec<[f32; 2]> = actions.chunks_exact(2).map(|a| [a[0], a[1]]).collect();
        let states = sim::execute(sim.as_mut(), &start, &acts).map_err(|e| match e {
            crate::Error::InvalidAction(_) => about("actions", e),
            e => about("start", e), // the simulator refused the start state
        })?;
        Ok(states.concat())
    }

    /// Geodesic distances from a goal position: `{ env, goal, neighbors, grid, distances }`
    /// (distances row-major, `null` for blocked cells).
    pub fn geodesic(
        &self,
        #[wasm_bindgen(unchecked_param_type = "number")] gx: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] gy: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] neighbors: JsValue,
    ) -> Result<JsValue, ApiError> {
        let (gx, gy) = (number(&gx, "gx")? as f32, number(&gy, "gy")? as f32);
        let neighbors = match neighbors.as_f64() {
            Some(4.0) => Neighbors::Four,
            Some(8.0) => Neighbors::Eight,
            _ => return Err(ApiError::new(&format!("neighbors must be 4 or 8, got {}", show(&neighbors)))),
        };
        let map = distance_map(self.0.as_ref(), &self.0.state(), [gx, gy], neighbors)
            .map_err(|e| about(pair_name(("gx", gx), ("gy", gy), "gx, gy"), e))?;
        js(&map)
    }
}

/// A state of `env` from JS: numbers, as many as the env's state has, all finite.
fn state_of(env: &Env, value: &JsValue, param: &'static str) -> Result<Vec<f32>, ApiError> {
    let state = floats(value, param)?;
    check_state_shape(env.0.state_names(), &state).map_err(named(param))?;
    Ok(state)
}
