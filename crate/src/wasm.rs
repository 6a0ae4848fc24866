//! The whole JavaScript-facing API: thin newtypes over the core, every method returning
//! `Result<_, ApiError>` so bad input becomes a JS `Error` naming the problem, never a trap.
//! A refusal starts with the name of the parameter it is about, as the TypeScript declarations
//! spell it (`goal: invalid state: …`), or names the offending field of an options object.
//! Bulk numbers arrive as typed arrays or arrays of numbers, copied into `Vec<f32>` / `Vec<u8>`
//! here (see "Arguments from JS"), and leave as typed arrays; structured results go through
//! `serde_wasm_bindgen`.

use candle_core::{Device, Tensor};
use serde::Serialize;
use wasm_bindgen::prelude::*;
use web_time::Instant;

use crate::env::geodesic::{distance_map, Neighbors};
use crate::env::{self, check_state_shape, EnvKind, Environment};
use crate::eval::heatmap::{self, GridEmbedding};
use crate::model::weights::{self, ManifestEntry};
use crate::model::WorldModel;
use crate::plan::fast::FastRollout;
use crate::plan::{self, conditioning, Bounds, Cost, PlanOptions, Planner};

/// An error thrown to JS: an `Error` whose message names the problem and whose `code` is a
/// stable name of its kind, which callers match instead of the message: the core's
/// ([`crate::Error::code`]), `bad-option` (plan options that do not parse) and `wrong-env` (a
/// model used with another env's simulator).
pub struct ApiError {
    code: &'static str,
    message: String,
}

impl ApiError {
    /// A bad argument (`bad-argument`).
    fn new(message: &str) -> ApiError {
        ApiError { code: "bad-argument", message: message.to_string() }
    }

    /// An error of the given code.
    fn coded(code: &'static str, message: &str) -> ApiError {
        ApiError { code, message: message.to_string() }
    }

    /// A failure inside candle or serialisation: a bug, not the caller's input (`internal`).
    fn internal(e: impl std::fmt::Display) -> ApiError {
        ApiError::coded("internal", &e.to_string())
    }
}

impl From<crate::Error> for ApiError {
    fn from(e: crate::Error) -> ApiError {
        ApiError { code: e.code(), message: e.to_string() }
    }
}

impl From<ApiError> for JsValue {
    fn from(e: ApiError) -> JsValue {
        let error = js_sys::Error::new(&e.message);
        // Setting a property on a fresh Error object cannot fail.
        let _ = js_sys::Reflect::set(&error, &JsValue::from_str("code"), &JsValue::from_str(e.code));
        error.into()
    }
}

fn js<T: Serialize + ?Sized>(value: &T) -> Result<JsValue, ApiError> {
    value.serialize(&serde_wasm_bindgen::Serializer::json_compatible()).map_err(ApiError::internal)
}

/// Like [`js`], but keeps NaN as NaN (JSON-compatible output would turn it into `null`).
fn js_nan<T: Serialize + ?Sized>(value: &T) -> Result<JsValue, ApiError> {
    value.serialize(&serde_wasm_bindgen::Serializer::new()).map_err(ApiError::internal)
}

/// A core error that is not about any one argument (its code and message as they are).
fn err(e: crate::Error) -> ApiError {
    e.into()
}

/// A core error about the argument `param`: `"{param}: {message}"`, the core's code kept. A
/// failure inside candle is not the caller's argument and keeps its message.
fn about(param: &str, e: crate::Error) -> ApiError {
    match e {
        crate::Error::Candle(_) => e.into(),
        e => ApiError { code: e.code(), message: format!("{param}: {e}") },
    }
}

/// [`about`] as a `map_err` adapter.
fn named(param: &'static str) -> impl Fn(crate::Error) -> ApiError {
    move |e| about(param, e)
}

/// Which of two numbers an error about both is about: the first non-finite one, else both
/// (`"x, y"`: e.g. a position inside a wall).
fn pair_name(a: (&'static str, f32), b: (&'static str, f32), both: &'static str) -> &'static str {
    if !a.1.is_finite() {
        a.0
    } else if !b.1.is_finite() {
        b.0
    } else {
        both
    }
}

// ── Arguments from JS ──
// Numbers and arrays arrive as `JsValue` and are converted here: wasm-bindgen's own conversion
// runs in its JS glue before Rust, where a wrong type fails without naming the parameter
// ("Cannot convert a Symbol value to a number", "Cannot read properties of undefined"). Every
// refusal below starts with the parameter's name as the TypeScript declarations spell it.

/// A number for an error message, in JS's words for the special ones (`NaN`, `Infinity`) and
/// in exponent form when huge or tiny (`1e300`).
fn num(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v.is_infinite() {
        (if v > 0.0 { "Infinity" } else { "-Infinity" }).into()
    } else if v != 0.0 && !(1e-6..1e21).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The JS builtins the argument checks call, looked up once. Through `Reflect` (which catches),
/// so that an argument that throws when read (a getter, a Proxy) is refused with an error instead
/// of unwinding through Rust (which would leave the object borrowed and leak the call's memory).
struct Builtins {
    /// `Array.isArray`.
    is_array: js_sys::Function,
    /// The `Float32Array` constructor.
    float32: js_sys::Function,
    /// The `Float64Array` constructor.
    float64: js_sys::Function,
}

thread_local! {
    static BUILTINS: Option<Builtins> = Builtins::find();
}

impl Builtins {
    fn find() -> Option<Builtins> {
        let get = |path: &[&str]| {
            let mut v: JsValue = js_sys::global().into();
            for key in path {
                v = js_sys::Reflect::get(&v, &JsValue::from_str(key)).ok()?;
            }
            v.dyn_into::<js_sys::Function>().ok()
        };
        Some(Builtins {
            is_array: get(&["Array", "isArray"])?,
            float32: get(&["Float32Array"])?,
            float64: get(&["Float64Array"])?,
        })
    }
}

/// Calls `f` with the builtins (`None` if JS lacks one, or `f` says so).
fn with_builtins<T>(f: impl FnOnce(&Builtins) -> Option<T>) -> Option<T> {
    BUILTINS.with(|b| b.as_ref().and_then(f))
}

/// Whether `value` is a JS array (`Array.isArray`, which throws only for a revoked Proxy).
fn is_array(value: &JsValue) -> bool {
    with_builtins(|b| js_sys::Reflect::apply(&b.is_array, &JsValue::UNDEFINED, &js_sys::Array::of1(value)).ok())
        .and_then(|r| r.as_bool())
        == Some(true)
}

/// A property of `value`, or `None` if reading it throws.
fn property(value: &JsValue, key: &str) -> Option<JsValue> {
    js_sys::Reflect::get(value, &JsValue::from_str(key)).ok()
}

/// What a JS value is, in a few words, for error messages (never throws).
fn show(value: &JsValue) -> String {
    if let Some(v) = value.as_f64() {
        return num(v);
    }
    if let Some(s) = value.as_string() {
        let short: String = s.chars().take(40).collect();
        return if short.len() < s.len() { format!("the string {short:?}…") } else { format!("the string {s:?}") };
    }
    let kind = if value.is_undefined() {
        "undefined"
    } else if value.is_null() {
        "null"
    } else if value.as_bool() == Some(true) {
        "true"
    } else if value.as_bool() == Some(false) {
        "false"
    } else if value.is_symbol() {
        "a symbol"
    } else if value.is_bigint() {
        "a bigint"
    } else if value.is_function() {
        "a function"
    } else if is_array(value) {
        return match property(value, "length").and_then(|n| n.as_f64()) {
            Some(n) => format!("an array of {} elements", num(n)),
            None => "an array".into(),
        };
    } else {
        let class = property(value, "constructor").and_then(|c| property(&c, "name")).and_then(|n| n.as_string());
        let class = class.filter(|c| !c.is_empty() && c.len() <= 40 && c != "Object");
        let length = js_sys::ArrayBuffer::is_view(value).then(|| property(value, "length")?.as_f64()).flatten();
        return match (class, length) {
            (Some(c), Some(n)) => format!("a {c} of {}", num(n)),
            (Some(c), None) => format!("an object ({c})"),
            _ => "an object".into(),
        };
    };
    kind.into()
}

/// A JS number (any, NaN included: the callee judges its range).
fn number(value: &JsValue, param: &str) -> Result<f64, ApiError> {
    value.as_f64().ok_or_else(|| ApiError::new(&format!("{param} must be a number, got {}", show(value))))
}

/// A JS number that must be a whole number in `lo..=hi`.
fn whole(value: &JsValue, param: &str, lo: usize, hi: usize) -> Result<usize, ApiError> {
    match value.as_f64() {
        Some(v) if v.is_finite() && v.fract() == 0.0 && (lo as f64..=hi as f64).contains(&v) => Ok(v as usize),
        _ => Err(ApiError::new(&format!("{param} must be an integer from {lo} to {hi}, got {}", show(value)))),
    }
}

/// A JS number used as a seed: a non-negative integer below 2^53.
fn seed(value: &JsValue) -> Result<u64, ApiError> {
    match value.as_f64() {
        Some(v) if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= 9_007_199_254_740_991.0 => Ok(v as u64),
        _ => Err(ApiError::new(&format!("seed must be a non-negative integer below 2^53, got {}", show(value)))),
    }
}

/// A copy of a JS array or typed array as a new typed array (`ctor`: `Float32Array` or
/// `Float64Array`), each element converted as JS converts it (as `Float32Array.from` does, and as
/// wasm-bindgen's glue did); `None` if an element cannot be converted (a symbol, a bigint, a
/// getter that throws).
fn typed_copy<T: JsCast>(value: &JsValue, ctor: impl FnOnce(&Builtins) -> &js_sys::Function) -> Option<T> {
    with_builtins(|b| js_sys::Reflect::construct(ctor(b), &js_sys::Array::of1(value)).ok()?.dyn_into().ok())
}

/// Refuses the first of the elements `indices` of a JS array that is not a number.
fn check_numbers(array: &JsValue, indices: impl Iterator<Item = usize>, param: &str) -> Result<(), ApiError> {
    for i in indices {
        let v = js_sys::Reflect::get_u32(array, i as u32)
            .map_err(|_| ApiError::new(&format!("{param}: element {i} of the array could not be read")))?;
        if v.as_f64().is_none() {
            return Err(ApiError::new(&format!(
                "{param} must be an array of numbers, but element {i} is {}",
                show(&v)
            )));
        }
    }
    Ok(())
}

/// The length of a JS array (0 if it cannot be read).
fn array_length(array: &JsValue) -> usize {
    property(array, "length").and_then(|n| n.as_f64()).unwrap_or(0.0) as usize
}

/// The numbers of a JS array (`is_array` said it is one) as a typed array `T`, in one copy. An
/// element that converts to NaN without being NaN (`undefined`, a word, an object) or that
/// cannot be converted is refused, naming it.
fn array_numbers<T: JsCast, E: Copy>(
    array: &JsValue,
    param: &str,
    ctor: impl FnOnce(&Builtins) -> &js_sys::Function,
    to_vec: impl FnOnce(&T) -> Vec<E>,
    is_nan: impl Fn(E) -> bool,
) -> Result<Vec<E>, ApiError> {
    let Some(copy) = typed_copy::<T>(array, ctor) else {
        check_numbers(array, 0..array_length(array), param)?;
        return Err(ApiError::new(&format!("{param}: the array could not be read")));
    };
    let values = to_vec(&copy);
    // NaN comes only from NaN itself or from something that is not a number.
    check_numbers(array, values.iter().enumerate().filter(|(_, &v)| is_nan(v)).map(|(i, _)| i), param)?;
    Ok(values)
}

/// Numbers from JS as f32: a `Float32Array` (copied as it is), an array of numbers or another
/// typed array of numbers (a `Float64Array`), rounded to f32 as `Float32Array.from` rounds.
fn floats(value: &JsValue, param: &str) -> Result<Vec<f32>, ApiError> {
    if js_sys::ArrayBuffer::is_view(value) {
        if let Some(a) = value.dyn_ref::<js_sys::Float32Array>() {
            return Ok(a.to_vec());
        }
        // Typed arrays of BigInts are refused by the constructor.
        if !value.is_instance_of::<js_sys::DataView>() {
            if let Some(a) = typed_copy::<js_sys::Float32Array>(value, |b| &b.float32) {
                return Ok(a.to_vec());
            }
        }
    } else if is_array(value) {
        return array_numbers(value, param, |b| &b.float32, js_sys::Float32Array::to_vec, f32::is_nan);
    }
    Err(ApiError::new(&format!(
        "{param} must be a Float32Array, a Float64Array or an array of numbers, got {}",
        show(value)
    )))
}

/// Like [`floats`], but `undefined` or `null` is `None`.
fn optional_floats(value: &JsValue, param: &str) -> Result<Option<Vec<f32>>, ApiError> {
    if value.is_undefined() || value.is_null() {
        Ok(None)
    } else {
        floats(value, param).map(Some)
    }
}

/// Bytes from JS: a `Uint8Array` (a Node `Buffer` is one), a `Uint8ClampedArray` (an
/// `ImageData`'s pixels) or an array of integers from 0 to 255.
fn byte_array(value: &JsValue, param: &str) -> Result<Vec<u8>, ApiError> {
    if js_sys::ArrayBuffer::is_view(value) {
        if let Some(a) = value.dyn_ref::<js_sys::Uint8Array>() {
            return Ok(a.to_vec());
        }
        if let Some(a) = value.dyn_ref::<js_sys::Uint8ClampedArray>() {
            return Ok(a.to_vec());
        }
    } else if is_array(value) {
        let numbers = array_numbers(value, param, |b| &b.float64, js_sys::Float64Array::to_vec, f64::is_nan)?;
        return numbers
            .iter()
            .enumerate()
            .map(|(i, &b)| {
                if b.fract() == 0.0 && (0.0..=255.0).contains(&b) {
                    Ok(b as u8)
                } else {
                    Err(ApiError::new(&format!(
                        "{param} must be an array of integers from 0 to 255, but element {i} is {}",
                        num(b)
                    )))
                }
            })
            .collect();
    }
    Err(ApiError::new(&format!("{param} must be a Uint8Array or an array of bytes, got {}", show(value))))
}

/// An environment name from JS, type-checked here: the release glue of a `&str` parameter does
/// not check that JS passed a string, and a non-string corrupts the argument.
fn env_kind(name: &JsValue, param: &str) -> Result<EnvKind, ApiError> {
    let s = name
        .as_string()
        .ok_or_else(|| ApiError::new(&format!("{param} must be a string (an environment name), got {}", show(name))))?;
    s.parse().map_err(|e| about(param, e))
}

/// The arguments at fault when a flat array of `len` numbers is not `n` items of `item` numbers
/// each: the array alone if it does not hold whole items (`array`), else the array or the count
/// (`with_n`, e.g. `"states, n"`).
fn length_mismatch(len: usize, item: usize, array: &'static str, with_n: &'static str) -> &'static str {
    if len > 0 && item > 0 && len.is_multiple_of(item) {
        with_n
    } else {
        array
    }
}

/// A state of `env` from JS: numbers, as many as the env's state has, all finite.
fn state_of(env: &Env, value: &JsValue, param: &'static str) -> Result<Vec<f32>, ApiError> {
    let state = floats(value, param)?;
    check_state_shape(env.0.state_names(), &state).map_err(named(param))?;
    Ok(state)
}

/// `side × side` RGBA bytes as an `ImageData`.
fn image_data(rgba: &[u8], side: usize) -> Result<web_sys::ImageData, ApiError> {
    let side = side as u32;
    web_sys::ImageData::new_with_u8_clamped_array_and_sh(wasm_bindgen::Clamped(rgba), side, side)
        .map_err(|e| ApiError::internal(format!("ImageData: {e:?}")))
}

/// A frame size in pixels: an integer in 8..=2048.
fn frame_size(value: &JsValue) -> Result<usize, ApiError> {
    whole(value, "size", 8, 2048)
}

/// Sets up readable panic messages in the console (once per page).
#[wasm_bindgen(start)]
pub fn start() {
    console_error_panic_hook::set_once();
}

/// Size of this module's linear memory in bytes (it only grows; for leak checks and soak tests).
#[wasm_bindgen(js_name = memoryBytes)]
pub fn memory_bytes() -> f64 {
    (core::arch::wasm32::memory_size(0) * 65536) as f64
}

/// Bytes still allocated on this module's heap (exact, unlike [`memory_bytes`]: memory that was
/// freed counts no more). Equal before and after any sequence of calls whose objects were all
/// freed, unless something leaks.
#[wasm_bindgen(js_name = liveHeapBytes)]
pub fn live_heap_bytes() -> f64 {
    crate::heap::live_bytes() as f64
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
        let states = plan::execute(sim.as_mut(), &start, &acts).map_err(|e| match e {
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

/// A world model loaded from the bytes of a weights file, with the planner and heatmaps.
#[wasm_bindgen]
pub struct Model {
    model: WorldModel,
    /// The planner's view of `model` (its rollout as one op with a hand-written backward pass).
    dynamics: FastRollout,
    /// The grid embedding of the last heatmap's scene, keyed by that scene (agent removed).
    grid: Option<(Vec<f32>, GridEmbedding)>,
}

/// Planner options from JS (every field optional; the defaults are [`planDefaults`]'s).
fn plan_options(value: JsValue) -> Result<PlanOptions, ApiError> {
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

/// What `plan` returns.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct PlanOut {
    planner: &'static str,
    horizon: usize,
    frameskip: usize,
    actions: Vec<f32>,
    chunks: Vec<f32>,
    losses: Vec<f32>,
    iterates: Vec<Vec<f32>>,
    predicted: Vec<f32>,
    final_loss: f32,
    ms: f64,
}

/// What `mpc` returns.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct MpcOut {
    states: Vec<f32>,
    actions: Vec<f32>,
    success: bool,
    replans: usize,
    budget: usize,
    ms: f64,
}

/// What `heatmap` returns.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct HeatmapOut {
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
    fn wrap(model: WorldModel) -> Result<Model, ApiError> {
        Ok(Model { dynamics: FastRollout::new(&model).map_err(err)?, model, grid: None })
    }

    fn check_env(&self, env: &Env) -> Result<(), ApiError> {
        if env.0.kind() != self.model.cfg.env {
            return Err(ApiError::coded(
                "wrong-env",
                &format!("this model is for {}, not {}", self.model.cfg.env, env.0.kind()),
            ));
        }
        Ok(())
    }

    fn latents(&self, env: &Env, states: &[&[f32]]) -> Result<Tensor, ApiError> {
        self.check_env(env)?;
        plan::observe(&self.model, env.0.as_ref(), states).map_err(err)
    }

    /// The latents of a start and a goal of `env` (a refusal names the state at fault).
    fn pair_latents(&self, env: &Env, start: &[f32], goal: &[f32]) -> Result<Tensor, ApiError> {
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

    /// Side of the model's square input (and decoded) frames.
    #[wasm_bindgen(getter, js_name = imageSize)]
    pub fn image_size(&self) -> usize {
        self.model.cfg.image_size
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

    /// Decodes `n` latents (flat; n ≤ 1000) into `n` RGBA frames of the image size (the imagined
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

    /// Plans from `start` to `goal` (states of `env`): `{ planner, horizon, frameskip, actions
    /// (raw env actions, flat [ax, ay, …]), chunks (normalised), losses (per iteration, then the
    /// result's), iterates (raw actions per iteration, if `recordIterates`), predicted (latents,
    /// (horizon + 1) × latentDim), finalLoss, ms }`. Options (all optional): `planner` "gd" |
    /// "cem", `horizon`, `steps`, `lr`, `cost` "terminal" | "weighted" | "staged", `recordIterates`,
    /// `keepBest`, `samples`, `elites`, `iterations`, `initStd`, `seed`.
    pub fn plan(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] start: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goal: JsValue,
        options: JsValue,
    ) -> Result<JsValue, ApiError> {
        let (start, goal) = (floats(&start, "start")?, floats(&goal, "goal")?);
        let opts = plan_options(options)?;
        opts.refuse_mpc_options("plan").map_err(err)?;
        let planner = opts.planner(Cost::Terminal);
        let z = self.pair_latents(env, &start, &goal)?;
        let (z0, zg) = (z.narrow(0, 0, 1).map_err(ApiError::internal)?, z.narrow(0, 1, 1).map_err(ApiError::internal)?);
        let bounds = Bounds::for_model(&self.model, &env.0.action_space());
        let plans = planner.plan(&self.dynamics, &z0, &zg, &bounds).map_err(err)?;
        let p = plans.plans.into_iter().next().ok_or_else(|| ApiError::internal("no plan"))?;
        js(&PlanOut {
            planner: planner.name(),
            horizon: planner.horizon(),
            frameskip: self.model.cfg.frameskip,
            actions: self.model.denormalize_actions(&p.chunks),
            iterates: p.iterates.iter().map(|c| self.model.denormalize_actions(c)).collect(),
            chunks: p.chunks,
            losses: p.losses,
            predicted: p.predicted,
            final_loss: p.final_loss,
            ms: plans.ms,
        })
    }

    /// Many independent plans optimised in one batch (episodes, grid cells of a landscape):
    /// `starts` and `goals` are `n` states each, flat (n ≤ 4096). Returns `{ plans: [{ actions,
    /// finalLoss, losses }], ms }` (ms for the whole batch). Options as for `plan` (no
    /// `recordIterates`).
    #[wasm_bindgen(js_name = planBatch)]
    pub fn plan_batch(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] starts: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goals: JsValue,
        #[wasm_bindgen(unchecked_param_type = "number")] n: JsValue,
        options: JsValue,
    ) -> Result<JsValue, ApiError> {
        let (starts, goals) = (floats(&starts, "starts")?, floats(&goals, "goals")?);
        let n = whole(&n, "n", 1, 4096)?;
        self.check_env(env)?;
        let len = env.0.state_names().len();
        let (bad_starts, bad_goals) = (starts.len() != n * len, goals.len() != n * len);
        if bad_starts || bad_goals {
            let param = match (bad_starts, bad_goals) {
                (true, false) => "starts",
                (false, true) => "goals",
                _ if starts.len() == goals.len() => {
                    length_mismatch(starts.len(), len, "starts, goals", "starts, goals, n")
                }
                _ => "starts, goals",
            };
            return Err(ApiError::new(&format!(
                "{param}: expected 1..=4096 start and goal states of {len} numbers each, got {} and {} numbers for n = {n}",
                starts.len(),
                goals.len()
            )));
        }
        let opts = plan_options(options)?;
        if opts.record_iterates {
            return Err(ApiError::new("recordIterates: planBatch does not record iterates; use plan for one"));
        }
        opts.refuse_mpc_options("planBatch").map_err(err)?;
        let planner = opts.planner(Cost::Terminal);
        for (param, flat) in [("starts", &starts), ("goals", &goals)] {
            for s in flat.chunks_exact(len) {
                check_state_shape(env.0.state_names(), s).map_err(|e| about(param, e))?;
            }
        }
        let refs: Vec<&[f32]> = starts.chunks_exact(len).chain(goals.chunks_exact(len)).collect();
        let z = self.latents(env, &refs)?;
        let narrow = |lo| z.narrow(0, lo, n).map_err(ApiError::internal);
        let bounds = Bounds::for_model(&self.model, &env.0.action_space());
        let plans = planner.plan(&self.dynamics, &narrow(0)?, &narrow(n)?, &bounds).map_err(err)?;
        #[derive(Serialize)]
        #[serde(rename_all = "camelCase")]
        struct One {
            actions: Vec<f32>,
            final_loss: f32,
            losses: Vec<f32>,
        }
        #[derive(Serialize)]
        struct Batch {
            plans: Vec<One>,
            ms: f64,
        }
        js(&Batch {
            plans: plans
                .plans
                .into_iter()
                .map(|p| One {
                    actions: self.model.denormalize_actions(&p.chunks),
                    final_loss: p.final_loss,
                    losses: p.losses,
                })
                .collect(),
            ms: plans.ms,
        })
    }

    /// Receding-horizon control from `start` to `goal` in a copy of `env`'s simulator: replans
    /// every model step and executes the first chunk until the simulator judges the state at the
    /// end of a chunk to be at the goal (as the paper's evaluator) or `budget` replans (default
    /// 20, the paper's) are spent. Returns `{ states (flat), actions (flat),
    /// success, replans, budget, ms }`. Options as for `plan` (the cost defaults to "weighted",
    /// "staged" on PushT: `Cost::mpc_for`), plus `budget` and `warmStart` (default true: each replan starts from the
    /// previous plan without the chunk executed, as the paper's code does; false: from the zero
    /// action).
    pub fn mpc(
        &self,
        env: &Env,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] start: JsValue,
        #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] goal: JsValue,
        options: JsValue,
    ) -> Result<JsValue, ApiError> {
        let (start, goal) = (floats(&start, "start")?, floats(&goal, "goal")?);
        self.check_env(env)?;
        let opts = plan_options(options)?;
        let kind = env.0.kind();
        let planner = opts.planner(Cost::mpc_for(kind));
        let budget = opts.budget.unwrap_or(crate::eval::MPC_BUDGET); // eval::mpc::mpc checks its range
        check_state_shape(env.0.state_names(), &goal).map_err(named("goal"))?;
        // A start the simulator refuses (inside a wall), in a simulator of its own: MPC's is set
        // to the start from scratch.
        env::make(kind).set_state(&start).map_err(named("start"))?;
        let t = Instant::now();
        let mut sims = vec![env::make(kind)];
        let ep = crate::eval::mpc::mpc(
            &self.model,
            &mut sims,
            &[start],
            &[goal],
            &planner,
            budget,
            opts.warm_start.unwrap_or(true),
        )
        .map_err(err)?;
        let ep = ep.into_iter().next().ok_or_else(|| ApiError::internal("no episode"))?;
        js(&MpcOut {
            states: ep.states.concat(),
            actions: ep.actions.concat(),
            success: ep.success,
            replans: ep.replans,
            budget,
            ms: t.elapsed().as_secs_f64() * 1e3,
        })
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
