//! What several test files load: the shipped UMaze twins (compiled in, so the same bytes natively
//! and in wasm) and the shipped weights' folder with its manifest. One definition each; a test
//! file takes what it needs (`mod common;`).
#![allow(dead_code)]

use straightedge::env::EnvKind;
use straightedge::model::{weights, WorldModel};

/// The shipped straightened UMaze model's file.
pub const UMAZE_STRAIGHT: &[u8] = include_bytes!("../../../weights/umaze-global-straight.safetensors");
/// Its unstraightened twin's.
pub const UMAZE_PLAIN: &[u8] = include_bytes!("../../../weights/umaze-global-plain.safetensors");

/// The shipped UMaze model: straightened, or (`straight` false) its twin.
pub fn umaze(straight: bool) -> WorldModel {
    weights::load(if straight { UMAZE_STRAIGHT } else { UMAZE_PLAIN }, Some(EnvKind::Umaze)).unwrap()
}

/// The shipped weights' folder and its manifest (native only: the wasm tests have no files).
#[cfg(not(target_arch = "wasm32"))]
pub fn shipped() -> (&'static str, weights::Manifest) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../weights");
    (dir, serde_json::from_str(&std::fs::read_to_string(format!("{dir}/manifest.json")).unwrap()).unwrap())
}
