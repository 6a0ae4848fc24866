//! Rendering is deterministic and stays what it was: one fixed state per environment is
//! rendered and compared with the PNG committed under `tests/golden/` (regenerate natively with
//! `UPDATE_GOLDEN=1 cargo test --test golden`, then look at the images).

use straightedge::env::{make, EnvKind};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

const SIZE: usize = 96;

fn golden_state(kind: EnvKind) -> Vec<f32> {
    match kind {
        EnvKind::Wall => vec![15.3, 40.7, 26.0],
        EnvKind::Umaze | EnvKind::Teleport => vec![2.9, 2.6, 0.0, 0.0],
        EnvKind::Medium => vec![3.2, 4.1, 0.0, 0.0],
        // The T whose area centroid is at (260, 240): its body origin (the crossbar's outer
        // edge) is 285/7 px from the centroid along its axis.
        EnvKind::Pusht => vec![120.0, 380.0, 282.989, 206.397, 0.6, 0.0, 0.0],
    }
}

fn golden_png(kind: EnvKind) -> &'static [u8] {
    match kind {
        EnvKind::Wall => include_bytes!("../../tests/golden/wall.png"),
        EnvKind::Umaze => include_bytes!("../../tests/golden/umaze.png"),
        EnvKind::Medium => include_bytes!("../../tests/golden/medium.png"),
        EnvKind::Teleport => include_bytes!("../../tests/golden/teleport.png"),
        EnvKind::Pusht => include_bytes!("../../tests/golden/pusht.png"),
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn frames_match_the_committed_golden_images() {
    for kind in EnvKind::ALL {
        let mut env = make(kind);
        env.set_state(&golden_state(kind)).unwrap();
        let rgba = env.render(SIZE);
        #[cfg(not(target_arch = "wasm32"))]
        if std::env::var_os("UPDATE_GOLDEN").is_some() {
            let path = format!("{}/../tests/golden/{}.png", env!("CARGO_MANIFEST_DIR"), kind.name());
            image::RgbaImage::from_raw(SIZE as u32, SIZE as u32, rgba.clone()).unwrap().save(&path).unwrap();
            continue;
        }
        let golden = image::load_from_memory(golden_png(kind)).unwrap().to_rgba8();
        assert_eq!(golden.dimensions(), (SIZE as u32, SIZE as u32), "{kind}");
        let diff = golden.as_raw().iter().zip(&rgba).filter(|(a, b)| a != b).count();
        assert_eq!(diff, 0, "{kind}: {diff} bytes differ from tests/golden/{}.png", kind.name());
        // Not blank: the agent's colour is present.
        assert!(rgba.chunks_exact(4).any(|p| p[0] != p[1] || p[1] != p[2]), "{kind}: frame has no colour");
    }
}
