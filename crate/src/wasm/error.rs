//! The errors thrown to JS, and the adapters that name the argument at fault.

use serde::Serialize;
use wasm_bindgen::prelude::*;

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
    pub(super) fn new(message: &str) -> ApiError {
        ApiError { code: "bad-argument", message: message.to_string() }
    }

    /// An error of the given code.
    pub(super) fn coded(code: &'static str, message: &str) -> ApiError {
        ApiError { code, message: message.to_string() }
    }

    /// A failure inside candle or serialisation: a bug, not the caller's input (`internal`).
    pub(super) fn internal(e: impl std::fmt::Display) -> ApiError {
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

pub(super) fn js<T: Serialize + ?Sized>(value: &T) -> Result<JsValue, ApiError> {
    value.serialize(&serde_wasm_bindgen::Serializer::json_compatible()).map_err(ApiError::internal)
}

/// Like [`js`], but keeps NaN as NaN (JSON-compatible output would turn it into `null`).
pub(super) fn js_nan<T: Serialize + ?Sized>(value: &T) -> Result<JsValue, ApiError> {
    value.serialize(&serde_wasm_bindgen::Serializer::new()).map_err(ApiError::internal)
}

/// A core error that is not about any one argument (its code and message as they are).
pub(super) fn err(e: crate::Error) -> ApiError {
    e.into()
}

/// A core error about the argument `param`: `"{param}: {message}"`, the core's code kept. A
/// failure inside candle is not the caller's argument and keeps its message.
pub(super) fn about(param: &str, e: crate::Error) -> ApiError {
    match e {
        crate::Error::Candle(_) => e.into(),
        e => ApiError { code: e.code(), message: format!("{param}: {e}") },
    }
}

/// [`about`] as a `map_err` adapter.
pub(super) fn named(param: &'static str) -> impl Fn(crate::Error) -> ApiError {
    move |e| about(param, e)
}

/// Which of two numbers an error about both is about: the first non-finite one, else both
/// (`"x, y"`: e.g. a position inside a wall).
pub(super) fn pair_name(a: (&'static str, f32), b: (&'static str, f32), both: &'static str) -> &'static str {
    if !a.1.is_finite() {
        a.0
    } else if !b.1.is_finite() {
        b.0
    } else {
        both
    }
}
