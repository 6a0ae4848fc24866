//! Arguments from JS: numbers, arrays, typed arrays and names, checked and converted, every
//! refusal naming its parameter.

use wasm_bindgen::prelude::*;

use super::error::{about, ApiError};
use crate::env::EnvKind;

// ── Arguments from JS ──
// Numbers and arrays arrive as `JsValue` and are converted here: wasm-bindgen's own conversion
// runs in its JS glue before Rust, where a wrong type fails without naming the parameter
// ("Cannot convert a Symbol value to a number", "Cannot read properties of undefined"). Every
// refusal below starts with the parameter's name as the TypeScript declarations spell it.

/// A number for an error message, in JS's words for the special ones (`NaN`, `Infinity`) and
/// in exponent form when huge or tiny (`1e300`).
pub(super) fn num(v: f64) -> String {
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
pub(super) struct Builtins {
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
pub(super) fn with_builtins<T>(f: impl FnOnce(&Builtins) -> Option<T>) -> Option<T> {
    BUILTINS.with(|b| b.as_ref().and_then(f))
}

/// Whether `value` is a JS array (`Array.isArray`, which throws only for a revoked Proxy).
pub(super) fn is_array(value: &JsValue) -> bool {
    with_builtins(|b| js_sys::Reflect::apply(&b.is_array, &JsValue::UNDEFINED, &js_sys::Array::of1(value)).ok())
        .and_then(|r| r.as_bool())
        == Some(true)
}

/// A property of `value`, or `None` if reading it throws.
pub(super) fn property(value: &JsValue, key: &str) -> Option<JsValue> {
    js_sys::Reflect::get(value, &JsValue::from_str(key)).ok()
}

/// What a JS value is, in a few words, for error messages (never throws).
pub(super) fn show(value: &JsValue) -> String {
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
pub(super) fn number(value: &JsValue, param: &str) -> Result<f64, ApiError> {
    value.as_f64().ok_or_else(|| ApiError::new(&format!("{param} must be a number, got {}", show(value))))
}

/// A JS number that must be a whole number in `lo..=hi`.
pub(super) fn whole(value: &JsValue, param: &str, lo: usize, hi: usize) -> Result<usize, ApiError> {
    match value.as_f64() {
        Some(v) if v.is_finite() && v.fract() == 0.0 && (lo as f64..=hi as f64).contains(&v) => Ok(v as usize),
        _ => Err(ApiError::new(&format!("{param} must be an integer from {lo} to {hi}, got {}", show(value)))),
    }
}

/// A JS number used as a seed: a non-negative integer below 2^53.
pub(super) fn seed(value: &JsValue) -> Result<u64, ApiError> {
    match value.as_f64() {
        Some(v) if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v <= 9_007_199_254_740_991.0 => Ok(v as u64),
        _ => Err(ApiError::new(&format!("seed must be a non-negative integer below 2^53, got {}", show(value)))),
    }
}

/// A copy of a JS array or typed array as a new typed array (`ctor`: `Float32Array` or
/// `Float64Array`), each element converted as JS converts it (as `Float32Array.from` does, and as
/// wasm-bindgen's glue did); `None` if an element cannot be converted (a symbol, a bigint, a
/// getter that throws).
pub(super) fn typed_copy<T: JsCast>(value: &JsValue, ctor: impl FnOnce(&Builtins) -> &js_sys::Function) -> Option<T> {
    with_builtins(|b| js_sys::Reflect::construct(ctor(b), &js_sys::Array::of1(value)).ok()?.dyn_into().ok())
}

/// Refuses the first of the elements `indices` of a JS array that is not a number.
pub(super) fn check_numbers(
    array: &JsValue,
    indices: impl Iterator<Item = usize>,
    param: &str,
) -> Result<(), ApiError> {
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
pub(super) fn array_length(array: &JsValue) -> usize {
    property(array, "length").and_then(|n| n.as_f64()).unwrap_or(0.0) as usize
}

/// The numbers of a JS array (`is_array` said it is one) as a typed array `T`, in one copy. An
/// element that converts to NaN without being NaN (`undefined`, a word, an object) or that
/// cannot be converted is refused, naming it.
pub(super) fn array_numbers<T: JsCast, E: Copy>(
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
pub(super) fn floats(value: &JsValue, param: &str) -> Result<Vec<f32>, ApiError> {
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

/// Flags from JS: an array of booleans (each element read through `Reflect`, so a getter that
/// throws is refused, not unwound through Rust), at most `max` of them.
pub(super) fn bools(value: &JsValue, param: &str, max: usize) -> Result<Vec<bool>, ApiError> {
    let what = || format!("{param} must be an array of at most {max} booleans");
    if !is_array(value) {
        return Err(ApiError::new(&format!("{}, got {}", what(), show(value))));
    }
    let n = array_length(value);
    if n > max {
        return Err(ApiError::new(&format!("{}, got an array of {n} elements", what())));
    }
    (0..n)
        .map(|i| {
            let v = js_sys::Reflect::get_u32(value, i as u32).ok();
            v.as_ref().and_then(JsValue::as_bool).ok_or_else(|| {
                let got = v.as_ref().map_or_else(|| "an element that throws when read".into(), show);
                ApiError::new(&format!("{}, got {got} at {param}[{i}]", what()))
            })
        })
        .collect()
}

/// Like [`floats`], but `undefined` or `null` is `None`.
pub(super) fn optional_floats(value: &JsValue, param: &str) -> Result<Option<Vec<f32>>, ApiError> {
    if value.is_undefined() || value.is_null() {
        Ok(None)
    } else {
        floats(value, param).map(Some)
    }
}

/// Bytes from JS: a `Uint8Array` (a Node `Buffer` is one), a `Uint8ClampedArray` (an
/// `ImageData`'s pixels) or an array of integers from 0 to 255.
pub(super) fn byte_array(value: &JsValue, param: &str) -> Result<Vec<u8>, ApiError> {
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
pub(super) fn env_kind(name: &JsValue, param: &str) -> Result<EnvKind, ApiError> {
    let s = name
        .as_string()
        .ok_or_else(|| ApiError::new(&format!("{param} must be a string (an environment name), got {}", show(name))))?;
    s.parse().map_err(|e| about(param, e))
}

/// The arguments at fault when a flat array of `len` numbers is not `n` items of `item` numbers
/// each: the array alone if it does not hold whole items (`array`), else the array or the count
/// (`with_n`, e.g. `"states, n"`).
pub(super) fn length_mismatch(len: usize, item: usize, array: &'static str, with_n: &'static str) -> &'static str {
    if len > 0 && item > 0 && len.is_multiple_of(item) {
        with_n
    } else {
        array
    }
}

/// `side × side` RGBA bytes as an `ImageData`.
pub(super) fn image_data(rgba: &[u8], side: usize) -> Result<web_sys::ImageData, ApiError> {
    // A copy in JS memory: an ImageData made on a view of wasm memory (`Clamped(&[u8])`) would
    // show whatever the allocator later puts there, could not be transferred to another thread
    // (wasm memory is not detachable), and would break when the memory grows.
    let pixels = js_sys::Uint8ClampedArray::new_with_length(rgba.len() as u32);
    pixels.copy_from(rgba);
    let side = side as u32;
    web_sys::ImageData::new_with_js_u8_clamped_array_and_sh(&pixels, side, side)
        .map_err(|e| ApiError::internal(format!("ImageData: {e:?}")))
}

/// A frame size in pixels: an integer in 8..=2048.
pub(super) fn frame_size(value: &JsValue) -> Result<usize, ApiError> {
    whole(value, "size", 8, 2048)
}
