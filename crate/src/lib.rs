//! Straightedge: 2D environments, JEPA world models trained with and without temporal
//! straightening, and a gradient-descent planner, as one core that runs natively and in
//! WebAssembly. The core does no I/O: bytes and numbers in, bytes and numbers out.

pub mod env;
pub mod error;
pub mod eval;
pub mod model;
pub mod plan;
pub mod train;

#[cfg(target_arch = "wasm32")]
pub mod heap;
#[cfg(target_arch = "wasm32")]
pub mod wasm;

pub use error::{Error, Result};
