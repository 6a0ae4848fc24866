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
/// (states as arrays, the 25 actions that made the pair as [ax, ay] pairs). `pairs` is 1..=1000.
#[wasm_bindgen(js_name = evalPairs)]
pub fn eval_pairs(
    #[wasm_bindgen(js_name = "envName", unchecked_param_type = "string")] env_name: JsValue,
    #[wasm_bindgen(unchecked_param_type = "number")] seed: JsValue,
    #[wasm_bindgen(unchecked_param_type = "number")] pairs: JsValue,
    #[wasm_bindgen(unchecked_param_type = "boolean | undefined")] validation: JsValue,
) -> Result<JsValue, ApiError> {
    let kind = args::env_kind(&env_name, "envName")?;
    let seed = args::seed(&seed)?;
    let n = args::whole(&pairs, "pairs", 1, 1000)?;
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

/// The paper's Table 1 rows for `envName` (`eval::paper`: ResNet from scratch, GD), global
/// latents unless `latent` is "spatial": `{ straight: { openLoop, mpc }, plain: { … } }` in %, or
/// `null` where the paper has no row (Teleported-PointMaze).
#[wasm_bindgen(js_name = paperRow)]
pub fn paper_row(
    #[wasm_bindgen(js_name = "envName", unchecked_param_type = "string")] env_name: JsValue,
    #[wasm_bindgen(unchecked_param_type = "\"global\" | \"spatial\" | undefined")] latent: JsValue,
) -> Result<JsValue, ApiError> {
    let kind = args::env_kind(&env_name, "envName")?;
    let spatial = match latent.as_string().as_deref() {
        _ if latent.is_undefined() => false,
        Some("global") => false,
        Some("spatial") => true,
        _ => {
            return Err(ApiError::new(&format!(
                "latent must be \"global\" or \"spatial\", got {}",
                args::show(&latent)
            )))
        }
    };
    let row = |straightened| crate::eval::paper::table1(kind, straightened, spatial);
    match (row(true), row(false)) {
        (Some(straight), Some(plain)) => error::js(&PaperRows { straight, plain }),
        _ => Ok(JsValue::NULL),
    }
}

#[derive(serde::Serialize)]
struct PaperRows {
    straight: crate::eval::paper::PaperRow,
    plain: crate::eval::paper::PaperRow,
}

/// Two models' per-episode successes on the same episodes, compared as `straightedge eval`
/// compares them (`eval::paired`): each one's successes, rate and Wilson 95 % interval, the
/// episodes only one of them solved, and the one-sided exact McNemar p either way:
/// `{ first: { successes, episodes, rate, ci95: [lo, hi] }, second, onlyFirst, onlySecond,
/// pFirstBetter, pSecondBetter }`. Both arrays of booleans, of the same length (at most 100,000).
#[wasm_bindgen]
pub fn paired(
    #[wasm_bindgen(unchecked_param_type = "boolean[]")] first: JsValue,
    #[wasm_bindgen(unchecked_param_type = "boolean[]")] second: JsValue,
) -> Result<JsValue, ApiError> {
    let first = args::bools(&first, "first", 100_000)?;
    let second = args::bools(&second, "second", 100_000)?;
    let p = crate::eval::paired::Paired::of(&first, &second).map_err(error::named("second"))?;
    error::js(&PairedView {
        first: p.first,
        second: p.second,
        only_first: p.only_first,
        only_second: p.only_second,
        p_first_better: p.p_first_better,
        p_second_better: p.p_second_better,
    })
}

/// [`crate::eval::paired::Paired`] in the API's camelCase.
#[derive(serde::Serialize)]
#[serde(rename_all = "camelCase")]
struct PairedView {
    first: crate::eval::paired::Rate,
    second: crate::eval::paired::Rate,
    only_first: usize,
    only_second: usize,
    p_first_better: f64,
    p_second_better: f64,
}
