//! Seeded mutation fuzzing of everything that parses outside bytes: the weights loader (byte
//! flips, truncation, a header length that lies, shapes, offsets and config fields that lie),
//! the dataset reader, and the state JSON parser. Every case must return `Ok` or `Err`, never
//! panic, and never allocate more than the input justifies (configs are bounded before any
//! tensor is built). `FUZZ_CASES` sets the number of cases per target (default: a short CI run).

use straightedge::env::{self, dataset, rng, EnvKind};
use straightedge::model::{weights, Config};
use straightedge::train::{TrainOptions, Trainer};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

fn cases() -> usize {
    #[cfg(not(target_arch = "wasm32"))]
    if let Some(n) = std::env::var("FUZZ_CASES").ok().and_then(|v| v.parse().ok()) {
        return n;
    }
    if cfg!(target_arch = "wasm32") {
        150
    } else {
        1500
    }
}

fn tiny_model_file() -> Vec<u8> {
    let cfg = Config {
        channels: vec![2, 2, 2, 2],
        res_stages: 1,
        head_hidden: 4,
        latent_dim: 4,
        pred_dim: 4,
        pred_layers: 1,
        pred_heads: 1,
        pred_mlp: 4,
        action_emb: 2,
        decoder_channels: 4,
        ..Config::global(EnvKind::Umaze).frames_only()
    };
    let data = dataset::generate(EnvKind::Umaze, 4, 16, 1, 64, |_| {}).unwrap();
    let t =
        Trainer::new(cfg, &data, TrainOptions { epochs: 1, batch: 2, windows: 1, ..TrainOptions::default() }).unwrap();
    t.export(candle_core::DType::F16, &serde_json::json!({"variant": "plain"})).unwrap()
}

/// Splits a safetensors file into its JSON header and the data after it.
fn split(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    (serde_json::from_slice(&bytes[8..8 + n]).unwrap(), bytes[8 + n..].to_vec())
}

fn join(header: &serde_json::Value, data: &[u8]) -> Vec<u8> {
    let h = serde_json::to_vec(header).unwrap();
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend(h);
    out.extend(data);
    out
}

fn liar(r: &mut rng::Rng) -> u64 {
    match rng::index(r, 5) {
        0 => u64::MAX - rng::index(r, 4) as u64,
        1 => 1 << (rng::index(r, 63)),
        2 => rng::index(r, 1 << 20) as u64,
        3 => 0,
        _ => rng::index(r, 100) as u64,
    }
}

/// One mutated variant of `base`.
fn mutate(base: &[u8], r: &mut rng::Rng) -> Vec<u8> {
    let mut b = base.to_vec();
    match rng::index(r, 7) {
        0 => {
            for _ in 0..1 + rng::index(r, 8) {
                let i = rng::index(r, b.len());
                b[i] ^= 1 << rng::index(r, 8);
            }
        }
        1 => b.truncate(rng::index(r, b.len())),
        2 => b[..8].copy_from_slice(&liar(r).to_le_bytes()),
        3 | 4 => {
            let (mut h, data) = split(base);
            let names: Vec<String> = h.as_object().unwrap().keys().filter(|k| *k != "__metadata__").cloned().collect();
            let name = &names[rng::index(r, names.len())];
            let t = h.get_mut(name).unwrap();
            if rng::index(r, 2) == 0 {
                let shape = t["shape"].as_array_mut().unwrap();
                if !shape.is_empty() {
                    let k = rng::index(r, shape.len());
                    shape[k] = serde_json::json!(liar(r));
                }
            } else {
                let k = rng::index(r, 2);
                t["data_offsets"][k] = serde_json::json!(liar(r));
            }
            b = join(&h, &data);
        }
        5 => {
            let (mut h, data) = split(base);
            let meta = h["__metadata__"].as_object_mut().unwrap();
            let mut cfg: serde_json::Value = serde_json::from_str(meta["config"].as_str().unwrap()).unwrap();
            let fields: Vec<String> = cfg.as_object().unwrap().keys().cloned().collect();
            let f = &fields[rng::index(r, fields.len())];
            cfg[f] = match rng::index(r, 4) {
                0 => serde_json::json!(liar(r)),
                1 => serde_json::json!(vec![liar(r); 1 + rng::index(r, 70)]),
                2 => serde_json::json!(-1),
                _ => serde_json::json!("x"),
            };
            meta.insert("config".into(), serde_json::json!(cfg.to_string()));
            b = join(&h, &data);
        }
        _ => {
            let n = rng::index(r, 256);
            b = (0..n).map(|_| rng::index(r, 256) as u8).collect();
        }
    }
    b
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_weights_loader_survives_mutated_files() {
    let base = tiny_model_file();
    assert!(weights::load(&base, Some(EnvKind::Umaze)).is_ok());
    let mut r = rng::rng(0xf022);
    let mut refused = 0;
    for case in 0..cases() {
        let b = mutate(&base, &mut r);
        let outcome = std::panic::catch_unwind(|| weights::load(&b, None).map(|_| ()));
        match outcome {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                refused += 1;
                assert!(!e.to_string().is_empty());
            }
            Err(_) => panic!("case {case}: the loader panicked on {} bytes", b.len()),
        }
    }
    assert!(refused > cases() / 2, "only {refused} of {} mutations were refused", cases());
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_dataset_reader_survives_mutated_files() {
    let base = dataset::generate(EnvKind::Wall, 2, 3, 1, 64, |_| {}).unwrap().to_safetensors().unwrap();
    let mut r = rng::rng(0xda7a);
    for case in 0..cases() {
        let mut b = base.clone();
        match rng::index(&mut r, 3) {
            0 => {
                let i = rng::index(&mut r, b.len());
                b[i] ^= 1 << rng::index(&mut r, 8);
            }
            1 => b.truncate(rng::index(&mut r, b.len())),
            _ => {
                let (mut h, data) = split(&base);
                let names: Vec<String> = h.as_object().unwrap().keys().cloned().collect();
                let n = &names[rng::index(&mut r, names.len())];
                if n == "__metadata__" {
                    let meta = h[n].as_object_mut().unwrap();
                    let keys: Vec<String> = meta.keys().cloned().collect();
                    let k = &keys[rng::index(&mut r, keys.len())];
                    meta.insert(k.clone(), serde_json::json!(liar(&mut r).to_string()));
                } else {
                    h[n]["shape"][0] = serde_json::json!(liar(&mut r));
                }
                b = join(&h, &data);
            }
        }
        let outcome = std::panic::catch_unwind(|| dataset::Dataset::from_safetensors(&b).map(|_| ()));
        assert!(outcome.is_ok(), "case {case}: the dataset reader panicked");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_state_parser_survives_mutated_json() {
    let sims: Vec<_> = EnvKind::ALL.iter().map(|&k| env::make(k)).collect();
    let seeds =
        ["{\"x\": 1.5, \"y\": 2.0}", "[1, 2, 0, 0]", "{\"block_angle\": 0.8}", "[1e308, -1e308, 1, 2, 3, 4, 5]", "{}"];
    let alphabet: Vec<char> = "{}[]\":,.-+eE0123456789 xyabn_".chars().collect();
    let mut r = rng::rng(0x15);
    for case in 0..cases() {
        let mut s: Vec<char> = seeds[rng::index(&mut r, seeds.len())].chars().collect();
        for _ in 0..1 + rng::index(&mut r, 4) {
            let i = rng::index(&mut r, s.len() + 1);
            match rng::index(&mut r, 3) {
                0 if i < s.len() => {
                    s.remove(i);
                }
                1 => s.insert(i, alphabet[rng::index(&mut r, alphabet.len())]),
                _ if i < s.len() => s[i] = alphabet[rng::index(&mut r, alphabet.len())],
                _ => {}
            }
        }
        let text: String = s.into_iter().collect();
        let sim = &sims[rng::index(&mut r, sims.len())];
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            if let Ok(state) = env::state_from_json(sim.as_ref(), &text, Some(&sim.state())) {
                assert!(state.iter().all(|v| v.is_finite()), "non-finite state from {text}");
            }
        }));
        assert!(outcome.is_ok(), "case {case}: the state parser panicked on {text}");
    }
}
