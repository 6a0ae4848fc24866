//! The whole JavaScript-facing API: thin newtypes over the core, every method returning
//! `Result<_, ApiError>` so bad input becomes a JS `Error` naming the problem, never a trap.
//! A refusal starts with the name of the parameter it is about, as the TypeScript declarations
//! spell it (`goal: invalid state: …`), or names the offending field of an options object.
//! Bulk numbers arrive as typed arrays or arrays of numbers, copied into `Vec<f32>` / `Vec<u8>`
//! here (`args.rs`), and leave as typed arrays; structured results go through
//! `serde_wasm_bindgen`.

mod args;
mod env;
mod error;
mod model;
mod planning;

pub use env::Env;
pub use error::ApiError;
pub use model::Model;

use wasm_bindgen::prelude::*;

use crate::env::EnvKind;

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

/// A trajectory's `n` latents of size `d` (flat) on their first two principal components:
/// `{ points (n × 2, flat), explained (the two components' fractions of the variance),
/// meanCosine (of successive latent velocities; null without two moves) }`.
#[wasm_bindgen(js_name = latentPath)]
pub fn latent_path(
    #[wasm_bindgen(unchecked_param_type = "Float32Array | Float64Array | number[]")] z: JsValue,
    #[wasm_bindgen(unchecked_param_type = "number")] n: JsValue,
    #[wasm_bindgen(unchecked_param_type = "number")] d: JsValue,
) -> Result<JsValue, ApiError> {
    let z = args::floats(&z, "z")?;
    let (n, d) = (args::whole(&n, "n", 1, 1 << 16)?, args::whole(&d, "d", 1, 4096)?);
    let path = crate::eval::latent_path::latent_path(&z, n, d).map_err(error::named("z"))?;
    error::js(&path)
}

/// The evaluation pairs `straightedge eval --env ENV --seeds SEED --episodes N` plans (the same
/// sampler, `eval::pairs`; with `validation`, `eval --validation`'s): `[{ start, goal, actions }]`
/// (states as arrays, the 25 actions that made the pair as [ax, ay] pairs). `n` is 1..=1000.
#[wasm_bindgen(js_name = evalPairs)]
pub fn eval_pairs(
    #[wasm_bindgen(js_name = "envName", unchecked_param_type = "string")] env_name: JsValue,
    #[wasm_bindgen(unchecked_param_type = "number")] seed: JsValue,
    #[wasm_bindgen(unchecked_param_type = "number")] n: JsValue,
    #[wasm_bindgen(unchecked_param_type = "boolean | undefined")] validation: JsValue,
) -> Result<JsValue, ApiError> {
    let kind = args::env_kind(&env_name, "envName")?;
    let seed = args::seed(&seed)?;
    let n = args::whole(&n, "n", 1, 1000)?;
    let salt = match (validation.is_undefined(), validation.as_bool()) {
        (true, _) | (false, Some(false)) => crate::eval::EVAL_SALT,
        (false, Some(true)) => crate::eval::VALIDATION_SALT,
        (false, None) => {
            return Err(ApiError::new(&format!("validation must be a boolean, got {}", args::show(&validation))))
        }
    };
    let pairs = crate::eval::pairs(kind, seed, n, salt).map_err(error::err)?;
    error::js(&pairs)
}
