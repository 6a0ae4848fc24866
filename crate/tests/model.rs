//! The world model and its training: losses fall and straightening straightens on a tiny run,
//! the stop-gradient and the detached decoder hold, resume is bit-for-bit, latents agree natively
//! and in wasm, and bad weight bytes are refused with a message instead of a panic.

// Most of these tests are native only (they train, or read files); under wasm the helpers and
// imports they share with the wasm ones go unused.
#![cfg_attr(target_arch = "wasm32", allow(unused))]

mod common;

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use straightedge::env::dataset::{self, Dataset, Frames, Policy};
use straightedge::env::EnvKind;
use straightedge::model::{weights, Config, Observation};
use straightedge::train::adamw::{AdamW, AdamWParams};
use straightedge::train::{LearningRates, LrSchedule, TrainOptions, Trainer, VarKind};
#[cfg(target_arch = "wasm32")]
use wasm_bindgen_test::wasm_bindgen_test;

/// A model small enough to train in seconds.
fn tiny(env: EnvKind) -> Config {
    Config {
        channels: vec![4, 8, 8, 8],
        res_stages: 1,
        head_hidden: 32,
        latent_dim: 16,
        pred_dim: 16,
        pred_layers: 1,
        pred_heads: 2,
        pred_mlp: 32,
        decoder_channels: 16,
        // Frames only but for PushT (whose proprio test is below), so the training tests keep
        // measuring the visual latent alone.
        ..if env == EnvKind::Pusht { Config::global(env) } else { Config::global(env).frames_only() }
    }
}

fn tiny_data() -> Dataset {
    dataset::generate(EnvKind::Wall, 44, 24, 1, 64, |_| {}).unwrap()
}

fn options(lambda: f32) -> TrainOptions {
    TrainOptions { lambda, epochs: 1, batch: 8, windows: 2, seed: 3, ..TrainOptions::default() }
}

#[cfg(not(target_arch = "wasm32"))]
#[test]
fn tiny_training_lowers_the_losses_and_straightening_lowers_the_curvature_it_trains_on() {
    // 80 Wall episodes (8 for validation), every group at lr 1e-3 and the variance hinge at weight
    // 1: at 0.1 the unstraightened latent collapses on Wall's one door layout (std 0.01; on UMaze
    // too). With the hinge spreading the latent as it trains, a tiny predictor's validation
    // L_pred does not fall in 12 epochs (0.48 → 0.56), so this test checks the losses it can: the
    // decoder's, the spread, and the curvature each twin trains on.
    // What this run cannot show is which twin ends straighter on *validation*: at this size
    // (216 steps of batch 8) the encoder barely tracks the agent, the latent's velocity is mostly
    // jitter, and the sign of the twins' val-cosine gap changes with the seed and the host's
    // float paths. On an AVX-512 host like CI's, in 48 paired runs over a dozen
    // settings (Wall and UMaze, λ 1–5, hinge 0.1–1, constant or cosine rates, seeds 3–10) the
    // straightened twin's val cosine minus its twin's ranged from −0.31 to +0.54, and 17 were
    // negative. That claim is checked on the shipped models instead (next test). The curvature
    // the optimiser sees is not noisy: here λ = 1 ends near 0.75 where its twin stays near 1.14.
    let data = dataset::generate(EnvKind::Wall, 80, 24, 1, 64, |_| {}).unwrap();
    let mut logs = Vec::new();
    for lambda in [0.0, 1.0] {
        let lr = LearningRates { encoder: 1e-3, action_encoder: 1e-3, predictor: 1e-3, decoder: 3e-4 };
        let mut t =
            Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { var_weight: 1.0, lr, ..options(lambda) }).unwrap();
        let first = t.validate().unwrap();
        for _ in 0..12 {
            t.run_epoch(|_, _, _| {}).unwrap();
        }
        let last = t.logs.last().unwrap().clone();
        eprintln!(
            "λ={lambda}: val L_pred {} → {} (stay-put {}), latent std {}",
            first.pred, last.val_pred, last.val_stay, last.latent_std
        );
        assert!(
            last.val_pred.is_finite() && last.val_pred < 10.0 * first.pred,
            "λ={lambda}: val L_pred {} diverged from {}",
            last.val_pred,
            first.pred
        );
        assert!(t.logs[11].train_dec < t.logs[0].train_dec, "λ={lambda}: decoder loss did not fall");
        // At this size the straightened twin's latent can fall to a small spread on Wall's one
        // door layout (std 0.026 with the hinge at 1); the shipped models' spread is guarded on
        // real runs (`latent_std` in each training log, 1.03–1.10).
        if lambda == 0.0 {
            assert!(last.latent_std > 0.05, "λ={lambda}: latents collapsed (std {})", last.latent_std);
        }
        logs.push(t.logs.clone());
    }
    // The last three epochs' mean training L_curv (each epoch's batches are fresh windows).
    let tail = |l: &[straightedge::train::EpochLog]| l[9..].iter().map(|e| e.train_curv).sum::<f32>() / 3.0;
    let (plain, straight) = (tail(&logs[0]), tail(&logs[1]));
    eprintln!("training L_curv over the last 3 epochs: {straight:.3} straightened, {plain:.3} unstraightened");
    assert!(
        straight < plain - 0.15,
        "straightened training L_curv {straight} is not clearly below the plain twin's {plain}"
    );
    assert!(
        logs[1][9..].iter().all(|e| e.train_curv < logs[1][0].train_curv),
        "the straightened twin's training L_curv did not fall from epoch 1's {}",
        logs[1][0].train_curv
    );
}

#[cfg(not(target_arch = "wasm32"))]
use common::shipped;

/// The claim at the scale where it holds: every shipped straightened model's latent
/// trajectories are straighter than its twin's on the same held-out random trajectories (the
/// `curvature` command's statistic and trajectories: the first 12 of `curvature --seed 1`).
#[cfg(not(target_arch = "wasm32"))]
#[test]
fn shipped_straightened_models_are_straighter_than_their_twins_on_held_out_trajectories() {
    let (dir, manifest) = shipped();
    for env in EnvKind::ALL {
        let mut sim = straightedge::env::make(env);
        let trajectories = straightedge::eval::curvature::held_out_trajectories(sim.as_mut(), 1, 12, 50).unwrap();
        let mut means = HashMap::new();
        for entry in manifest.models.iter().filter(|m| m.env == env && m.latent == "global") {
            let model = weights::load_listed(&std::fs::read(format!("{dir}/{}", entry.file)).unwrap(), entry).unwrap();
            let c =
                straightedge::eval::curvature::trajectory_cosines(&model, sim.as_ref(), &trajectories, model.cfg.curv)
                    .unwrap();
            assert!(c.len() > trajectories.len(), "{}: only {} cosines", entry.file, c.len());
            means.insert(entry.variant.clone(), c.iter().sum::<f32>() / c.len() as f32);
        }
        let (straight, plain) = (means["straight"], means["plain"]);
        eprintln!("{}: held-out cosine {straight:.3} straightened, {plain:.3} unstraightened", env.name());
        assert!(
            straight > plain,
            "{}: straightened held-out cosine {straight} is not above its twin's {plain}",
            env.name()
        );
    }
}

/// The variance hinges and the stay-put baseline, recomputed by hand from the batch's latents:
/// per-dim averages each dimension's shortfall, total hinges the RMS std, temporal the RMS of
/// deviations from each window's own mean (zero for a latent that never changes in a window).
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn variance_hinges_and_the_stay_baseline_follow_their_definitions() {
    let data = tiny_data();
    let windows = [(0, 0), (1, 3), (2, 1), (3, 5)];
    for kind in [VarKind::PerDim, VarKind::Total, VarKind::Temporal] {
        let target = 2.0; // above any LayerNorm'd spread, so every hinge is active
        let t = Trainer::new(
            tiny(EnvKind::Wall),
            &data,
            TrainOptions { var_kind: kind, var_target: target, ..options(1.0) },
        )
        .unwrap();
        let (frames, chunks) = t.batch_for(&windows).unwrap();
        let terms = t.loss_terms(&frames, &chunks).unwrap();
        let z: Vec<Vec<f32>> = t.model.encode(&frames).unwrap().to_vec2().unwrap();
        let d = z[0].len();
        let n = z.len() as f32;
        let mean: Vec<f32> = (0..d).map(|k| z.iter().map(|r| r[k]).sum::<f32>() / n).collect();
        let var: Vec<f32> = (0..d).map(|k| z.iter().map(|r| (r[k] - mean[k]).powi(2)).sum::<f32>() / n).collect();
        let expected = match kind {
            VarKind::PerDim => var.iter().map(|v| (target - (v + 1e-4).sqrt()).max(0.0)).sum::<f32>() / d as f32,
            VarKind::Total => (target - (var.iter().sum::<f32>() / d as f32 + 1e-4).sqrt()).max(0.0),
            VarKind::Temporal => {
                let mut dev = 0f32;
                for w in z.chunks(4) {
                    for k in 0..d {
                        let m = w.iter().map(|r| r[k]).sum::<f32>() / 4.0;
                        dev += w.iter().map(|r| (r[k] - m).powi(2)).sum::<f32>();
                    }
                }
                (target - (dev / (n * d as f32) + 1e-4).sqrt()).max(0.0)
            }
        };
        let got: f32 = terms.var.to_scalar().unwrap();
        assert!((got - expected).abs() < 1e-4, "{kind:?}: hinge {got} vs {expected} by hand");
        let mut stay = 0f32;
        for w in z.chunks(4) {
            for t in 0..3 {
                stay += (0..d).map(|k| (w[t + 1][k] - w[t][k]).powi(2)).sum::<f32>();
            }
        }
        let stay = stay / (windows.len() * 3 * d) as f32;
        let got: f32 = terms.stay.to_scalar().unwrap();
        assert!((got - stay).abs() < 1e-5 * stay.max(1.0), "stay-put MSE {got} vs {stay} by hand");
    }
    assert!("sideways".parse::<VarKind>().unwrap_err().to_string().contains("per-dim, total or temporal"));
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn stop_gradient_target_sends_gradient_only_through_the_predicted_branch() {
    let data = tiny_data();
    let t = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { var_weight: 0.0, ..options(0.0) }).unwrap();
    let (obs, chunks) = t.batch_for(&[(0, 0), (1, 3)]).unwrap();
    let frames = Var::from_tensor(&obs.frames).unwrap();
    let obs = Observation::from(frames.as_tensor().clone());
    let terms = t.loss_terms(&obs, &chunks).unwrap();
    let grads = terms.pred.backward().unwrap();
    let g = grads.get(frames.as_tensor()).expect("frames get a gradient").clone();
    // Window layout: 4 frames per sample. Frame 3 is only ever a (stop-gradient) target.
    let per_frame: Vec<f32> = g.sqr().unwrap().flatten_from(1).unwrap().sum(1).unwrap().to_vec1().unwrap();
    for s in 0..2 {
        assert_eq!(per_frame[s * 4 + 3], 0.0, "target frame of sample {s} received gradient");
        assert!(per_frame[s * 4 + 1] > 0.0, "history frame of sample {s} received none");
    }
    // Without the stop-gradient the target frame would be reached: the test can fail.
    let z = t.model.encode(&obs).unwrap().reshape((2, 4, 16)).unwrap();
    let pred = t.model.predict(&z.narrow(1, 0, 3).unwrap(), &chunks).unwrap();
    let no_sg = (pred - z.narrow(1, 1, 3).unwrap()).unwrap().sqr().unwrap().mean_all().unwrap();
    let g2 = no_sg.backward().unwrap().get(frames.as_tensor()).unwrap().clone();
    let f3: f32 = g2.narrow(0, 3, 1).unwrap().sqr().unwrap().sum_all().unwrap().to_scalar().unwrap();
    assert!(f3 > 0.0);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn decoder_loss_sends_no_gradient_into_the_encoder() {
    let data = tiny_data();
    let t = Trainer::new(tiny(EnvKind::Wall), &data, options(0.1)).unwrap();
    let (frames, chunks) = t.batch_for(&[(2, 0), (3, 1), (4, 2)]).unwrap();
    let grads = t.loss_terms(&frames, &chunks).unwrap().dec.backward().unwrap();
    let vars = t.vars().unwrap();
    let mut decoder_grads = 0;
    for (name, v) in &vars {
        let g = grads.get(v).map(|g| g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap()).unwrap_or(0.0);
        if name.starts_with("encoder.") {
            assert_eq!(g, 0.0, "{name} got gradient from the decoder loss");
        }
        if name.starts_with("decoder.") && g > 0.0 {
            decoder_grads += 1;
        }
    }
    assert!(decoder_grads > 4, "the decoder itself is not trained by its loss");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn resume_continues_bit_for_bit() {
    let data = tiny_data();
    for schedule in [LrSchedule::Constant, LrSchedule::Cosine] {
        let opts = TrainOptions { epochs: 2, schedule, ..options(0.1) };
        let mut straight = Trainer::new(tiny(EnvKind::Wall), &data, opts.clone()).unwrap();
        straight.run_epoch(|_, _, _| {}).unwrap();
        straight.run_epoch(|_, _, _| {}).unwrap();
        let mut first = Trainer::new(tiny(EnvKind::Wall), &data, opts).unwrap();
        first.run_epoch(|_, _, _| {}).unwrap();
        let ckpt = first.checkpoint().unwrap();
        drop(first);
        let mut resumed = Trainer::resume(&ckpt, &data).unwrap();
        assert_eq!(resumed.epoch, 1);
        assert_eq!(resumed.options.schedule, schedule);
        resumed.run_epoch(|_, _, _| {}).unwrap();
        let (a, b) = (straight.vars().unwrap(), resumed.vars().unwrap());
        assert_eq!(a.len(), b.len());
        for (name, ta) in &a {
            let va: Vec<f32> = ta.flatten_all().unwrap().to_vec1().unwrap();
            let vb: Vec<f32> = b[name].flatten_all().unwrap().to_vec1().unwrap();
            assert!(va == vb, "{name} differs after resume ({schedule:?})");
        }
        assert_eq!(straight.logs.last().unwrap().val_pred, resumed.logs.last().unwrap().val_pred);
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
fn cosine_schedule_warms_up_then_decays_to_near_zero() {
    let total = 200;
    let f: Vec<f64> = (0..total).map(|s| LrSchedule::Cosine.factor(s, total)).collect();
    // 5 % linear warm-up (10 steps) to the peak, then a monotone cosine decay.
    assert!((f[0] - 0.1).abs() < 1e-12 && (f[9] - 1.0).abs() < 1e-12, "{:?}", &f[..10]);
    assert!(f[..10].windows(2).all(|w| w[1] > w[0]));
    assert!(f[10..].windows(2).all(|w| w[1] < w[0]));
    assert!((f[10] - 1.0).abs() < 1e-12);
    let mid = LrSchedule::Cosine.factor(10 + 95, total);
    assert!((mid - 0.5).abs() < 1e-12, "halfway through the decay: {mid}");
    assert!(f[total - 1] > 0.0 && f[total - 1] < 1e-3, "the last step still moves, barely: {}", f[total - 1]);
    assert!((0..total).all(|s| LrSchedule::Constant.factor(s, total) == 1.0));
    assert!(matches!("cosine".parse::<LrSchedule>(), Ok(LrSchedule::Cosine)));
    let err = "linear".parse::<LrSchedule>().unwrap_err().to_string();
    assert!(err.contains("constant or cosine") && err.contains("linear"), "{err}");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_schedule_scales_the_steps_actually_taken() {
    // One epoch (10 steps) under each schedule from the same start. The cosine run of 200 steps
    // spends this epoch warming up (rates 0.1, 0.2, …, 1.0 of the peak: 5.5 steps' worth of the
    // constant run's 10), so it moves the weights less; were the schedule ignored, the two runs
    // would be identical. Measured: 0.78 vs 0.51.
    let data = tiny_data();
    let init = Trainer::new(tiny(EnvKind::Wall), &data, options(0.1)).unwrap().vars().unwrap();
    let moved = |schedule| {
        let mut t =
            Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { epochs: 20, schedule, ..options(0.1) }).unwrap();
        t.run_epoch(|_, _, _| {}).unwrap();
        let v = t.vars().unwrap();
        let w = &v["predictor.out.weight"];
        (w - &init["predictor.out.weight"]).unwrap().abs().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap()
    };
    let (c, k) = (moved(LrSchedule::Constant), moved(LrSchedule::Cosine));
    assert!(k > 0.0 && c > 1.3 * k, "constant moved {c}, cosine (warming up) {k}");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn adamw_matches_candles_update_rule() {
    use candle_nn::Optimizer;
    let x = Tensor::new(&[[1.0f32, -2.0], [0.5, 3.0]], &Device::Cpu).unwrap();
    let ours = Var::from_tensor(&x).unwrap();
    let theirs = Var::from_tensor(&x).unwrap();
    let p = AdamWParams::with_lr(0.05);
    let mut a = AdamW::new(vec![("w".into(), ours.clone())], p).unwrap();
    let mut b = candle_nn::AdamW::new(
        vec![theirs.clone()],
        candle_nn::ParamsAdamW { lr: p.lr, beta1: p.beta1, beta2: p.beta2, eps: p.eps, weight_decay: p.weight_decay },
    )
    .unwrap();
    for _ in 0..20 {
        let la = ours.as_tensor().sqr().unwrap().sum_all().unwrap();
        a.step(&la.backward().unwrap()).unwrap();
        let lb = theirs.as_tensor().sqr().unwrap().sum_all().unwrap();
        b.backward_step(&lb).unwrap();
    }
    let (va, vb): (Vec<f32>, Vec<f32>) =
        (ours.flatten_all().unwrap().to_vec1().unwrap(), theirs.flatten_all().unwrap().to_vec1().unwrap());
    for (p, q) in va.iter().zip(&vb) {
        assert!((p - q).abs() < 1e-6, "{va:?} vs {vb:?}");
    }
}

/// A small model file from a seeded initialisation (identical on every target).
fn seeded_model_file() -> Vec<u8> {
    let data = dataset::generate(EnvKind::Umaze, 12, 16, 2, 64, |_| {}).unwrap();
    let t = Trainer::new(tiny(EnvKind::Umaze), &data, options(0.1)).unwrap();
    t.export(DType::F32, &serde_json::json!({})).unwrap()
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_same_weights_give_the_same_latents_natively_and_in_wasm() {
    let bytes = seeded_model_file();
    let model = weights::load(&bytes, Some(EnvKind::Umaze)).unwrap();
    let mut env = straightedge::env::make(EnvKind::Umaze);
    env.set_state(&[1.3, 2.9, 0.0, 0.0]).unwrap();
    let rgb = straightedge::env::render::rgba_to_rgb(&env.render(64));
    let z: Vec<f32> = model.encode_rgb(&rgb, &[], 1).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    // Recorded natively; the wasm build must reproduce them within 1e-5.
    const EXPECTED: [f32; 16] = [
        0.01685582,
        0.24918383,
        1.1012671,
        -0.13905106,
        -0.36211678,
        -0.613931,
        -0.094130665,
        -0.6449609,
        -0.188965,
        0.18984817,
        -0.27891466,
        -0.10138391,
        -0.08454992,
        1.3785375,
        -0.207922,
        -0.2197666,
    ];
    let worst = z.iter().zip(EXPECTED).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst <= 1e-5, "latents {z:?} differ from the recorded ones by {worst}");
}

/// Encoding many frames (in batches inside `encode_rgb`) gives each frame the latent it gets
/// alone, and a byte count that does not match the frame count is still an error.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn encoding_many_frames_matches_encoding_each_alone() {
    let model = weights::load(&seeded_model_file(), Some(EnvKind::Umaze)).unwrap();
    let mut env = straightedge::env::make(EnvKind::Umaze);
    let n = 37; // two full batches and a partial one
    let mut rgb = Vec::new();
    for i in 0..n {
        env.reset(i as u64); // a different start each frame
        rgb.extend(straightedge::env::render::rgba_to_rgb(&env.render(64)));
    }
    let all: Vec<f32> = model.encode_rgb(&rgb, &[], n).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    let per = rgb.len() / n;
    let d = all.len() / n;
    for i in 0..n {
        let one: Vec<f32> =
            model.encode_rgb(&rgb[i * per..(i + 1) * per], &[], 1).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        let worst = one.iter().zip(&all[i * d..(i + 1) * d]).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
        assert!(worst <= 1e-5, "frame {i}: batched latent differs by {worst}");
    }
    assert!(model.encode_rgb(&rgb[..rgb.len() - 1], &[], n).is_err());
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn bad_weight_bytes_are_refused_with_a_message() {
    let bytes = seeded_model_file();
    assert!(weights::load(&bytes, Some(EnvKind::Umaze)).is_ok());
    let msg = |b: &[u8], env| weights::load(b, env).err().map(|e| e.to_string()).unwrap_or_default();
    // Truncated anywhere.
    for cut in [0, 7, 100, bytes.len() / 2, bytes.len() - 1] {
        assert!(msg(&bytes[..cut], None).contains("weights"), "cut at {cut}: {}", msg(&bytes[..cut], None));
    }
    // Corrupted header.
    let mut bad = bytes.clone();
    bad[12] ^= 0xff;
    bad[20] = b'{';
    assert!(weights::load(&bad, None).is_err());
    // Wrong environment.
    assert!(msg(&bytes, Some(EnvKind::Wall)).contains("this model is for umaze, not wall"));
    // A config that does not match the tensors.
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let tensors: HashMap<String, Tensor> = st
        .tensors()
        .into_iter()
        .map(|(n, v)| (n, Tensor::from_raw_buffer(v.data(), DType::F32, v.shape(), &Device::Cpu).unwrap()))
        .collect();
    let wrong = Config { latent_dim: 24, ..weights::read_config(&bytes, None).unwrap() };
    let mismatched = weights::to_safetensors(&tensors, &wrong, DType::F32, &[]).unwrap();
    let m = msg(&mismatched, None);
    assert!(m.contains("do not match their config"), "{m}");
    // A tensor the config has no place for.
    let mut extra = tensors.clone();
    extra.insert("encoder.stray".into(), Tensor::zeros(3, DType::F32, &Device::Cpu).unwrap());
    let m = msg(
        &weights::to_safetensors(&extra, &weights::read_config(&bytes, None).unwrap(), DType::F32, &[]).unwrap(),
        None,
    );
    assert!(m.contains("unexpected tensor encoder.stray"), "{m}");
    // Not a model file at all.
    assert!(msg(b"hello world, not safetensors", None).contains("not a safetensors file"));
    // A sha256 that does not match names the file.
    let e = weights::verify_sha256("umaze-global-straight.safetensors", &bytes, "00").unwrap_err().to_string();
    assert!(e.contains("umaze-global-straight.safetensors") && e.contains("does not match"));
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn every_trainable_group_changes_in_one_step() {
    let data = tiny_data();
    let mut t = Trainer::new(tiny(EnvKind::Wall), &data, options(0.1)).unwrap();
    let before = t.vars().unwrap();
    let before: HashMap<String, Vec<f32>> =
        before.iter().map(|(k, v)| (k.clone(), v.flatten_all().unwrap().to_vec1().unwrap())).collect();
    t.run_epoch(|_, _, _| {}).unwrap();
    let after = t.vars().unwrap();
    for group in ["encoder.", "action_encoder.", "predictor.", "decoder."] {
        let changed = after
            .iter()
            .filter(|(k, _)| k.starts_with(group))
            .any(|(k, v)| v.flatten_all().unwrap().to_vec1::<f32>().unwrap() != before[k]);
        assert!(changed, "no {group}* parameter changed after an epoch");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn manifest_listed_loading_checks_hash_size_and_config() {
    let bytes = seeded_model_file();
    let cfg = weights::read_config(&bytes, None).unwrap();
    let entry = weights::ManifestEntry {
        file: "umaze-global-straight.safetensors".into(),
        env: EnvKind::Umaze,
        latent: "global".into(),
        variant: "straight".into(),
        lambda: 0.1,
        config: cfg.clone(),
        dataset: weights::DatasetInfo { seed: 2, episodes: 12, steps: 16, cross_rate: 0.0 },
        train_seconds: 0.0,
        epochs: 0,
        val_pred_loss: 0.0,
        val_cosine: 0.0,
        latent_std: 0.0,
        sha256: weights::sha256_hex(&bytes),
        bytes: bytes.len(),
    };
    assert!(weights::load_listed(&bytes, &entry).is_ok());
    let mut tampered = bytes.clone();
    let last = tampered.len() - 1;
    tampered[last] ^= 1;
    let e = weights::load_listed(&tampered, &entry).err().unwrap().to_string();
    assert!(e.contains("umaze-global-straight.safetensors") && e.contains("sha256"), "{e}");
    let wrong_env = weights::ManifestEntry { env: EnvKind::Medium, ..entry.clone() };
    assert!(weights::load_listed(&bytes, &wrong_env).err().unwrap().to_string().contains("not medium"));
    let wrong_cfg = weights::ManifestEntry { config: Config { pred_mlp: 64, ..cfg }, ..entry };
    assert!(weights::load_listed(&bytes, &wrong_cfg).err().unwrap().to_string().contains("differs from the manifest"));
}

#[cfg(not(target_arch = "wasm32"))]
#[test]
fn shipped_weights_match_the_manifest_and_load() {
    let (dir, manifest) = shipped();
    assert!(!manifest.models.is_empty());
    for entry in &manifest.models {
        let bytes = std::fs::read(format!("{dir}/{}", entry.file)).unwrap();
        let model = weights::load_listed(&bytes, entry).unwrap();
        assert!(bytes.len() <= 2_000_000, "{} is {} bytes (> 2 MB)", entry.file, bytes.len());
        assert_eq!(entry.variant == "straight", entry.lambda > 0.0, "{}", entry.file);
        assert!(entry.latent_std > 0.1, "{}: collapsed latents (std {})", entry.file, entry.latent_std);
        let expected = format!("{}-{}-{}.safetensors", entry.env, entry.latent, entry.variant);
        assert_eq!(entry.file, expected);
        drop(model);
    }
}

#[test]
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
fn pose_cosines_follow_their_definition() {
    use straightedge::eval::curvature::{pose_cosines, sequence_cosines};
    let p = |v: &[f32]| v.to_vec();
    // Straight on, a right angle, a reversal; a pause is masked (both pairs it touches).
    let c = sequence_cosines(&[p(&[0., 0.]), p(&[1., 0.]), p(&[2., 0.]), p(&[2., 3.]), p(&[2., 1.])]).unwrap();
    assert_eq!(c.len(), 3);
    assert!((c[0] - 1.0).abs() < 1e-6 && c[1].abs() < 1e-6 && (c[2] + 1.0).abs() < 1e-6, "{c:?}");
    assert!(sequence_cosines(&[p(&[0., 0.]), p(&[1., 0.]), p(&[1., 0.]), p(&[2., 0.])]).unwrap().is_empty());
    // Every frameskip-th state of each trajectory, Wall's door ignored: a zig-zag sampled at
    // the frameskip is a straight line, sampled at every step it is not.
    let zig: Vec<Vec<f32>> =
        (0..11).map(|k| vec![k as f32, if k % 2 == 1 { 1.0 } else { 0.0 }, 30.0 + k as f32]).collect();
    let every = pose_cosines(EnvKind::Wall, std::slice::from_ref(&zig), 1).unwrap();
    assert_eq!(every.len(), 9);
    assert!(every.iter().all(|c| (c - 0.0).abs() < 1e-6), "{every:?}");
    let skipped = pose_cosines(EnvKind::Wall, &[zig.clone(), zig], 2).unwrap();
    assert_eq!(skipped.len(), 8);
    assert!(skipped.iter().all(|c| (c - 1.0).abs() < 1e-6), "{skipped:?}");
    // PushT: a block turning across ±π moves its axis point by the arc, not by 2π · 60 px.
    let a = EnvKind::Pusht.pose(&[100., 100., 256., 256., 3.1, 0., 0.]);
    let b = EnvKind::Pusht.pose(&[100., 100., 256., 256., -3.1, 0., 0.]);
    assert_eq!(a.len(), 6);
    let d: f32 = a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f32>().sqrt();
    assert!((d - 60.0 * (2.0 * std::f32::consts::PI - 6.2)).abs() < 0.05, "{d}");
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn curvature_warm_up_holds_lambda_at_zero_then_ramps() {
    // 4 epochs of 10 steps, warm-up 0.5: λ = 0 for steps 0–9, a ramp over 10–19, full from 20.
    let data = tiny_data();
    let warm = TrainOptions { epochs: 4, curv_warmup: 0.5, ..options(1.0) };
    let mut t = Trainer::new(tiny(EnvKind::Wall), &data, warm.clone()).unwrap();
    assert_eq!(t.total_steps(), 40);
    assert!((0..=10).all(|s| t.lambda_at(s) == 0.0), "{:?}", (0..=10).map(|s| t.lambda_at(s)).collect::<Vec<_>>());
    assert!((t.lambda_at(15) - 0.5).abs() < 1e-12 && t.lambda_at(20) == 1.0 && t.lambda_at(39) == 1.0);
    for bad in [-0.1, 1.5, f32::NAN] {
        let e = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { curv_warmup: bad, ..options(1.0) })
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("curvature warm-up") && e.contains("from 0 to 1"), "{e}");
    }
    let none = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { epochs: 4, ..options(1.0) }).unwrap();
    assert!((0..40).all(|s| none.lambda_at(s) == 1.0));
    // The rollout loss's warm-up has the same shape and its own fraction.
    let roll = Trainer::new(
        tiny(EnvKind::Wall),
        &data,
        TrainOptions { epochs: 4, rollout: 2.0, rollout_warmup: 0.5, ..options(1.0) },
    )
    .unwrap();
    assert!(
        (0..=10).all(|s| roll.rollout_at(s) == 0.0)
            && (roll.rollout_at(15) - 1.0).abs() < 1e-12
            && roll.rollout_at(20) == 2.0
    );
    assert!((0..40).all(|s| roll.lambda_at(s) == 1.0));
    for bad in [-0.1, 1.5, f32::NAN] {
        let e = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { rollout_warmup: bad, ..options(1.0) })
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("rollout warm-up") && e.contains("from 0 to 1"), "{e}");
    }
    // Inside the zero phase the run is exactly the unstraightened one from the same seed.
    let mut plain = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { epochs: 4, ..options(0.0) }).unwrap();
    t.run_epoch(|_, _, _| {}).unwrap();
    plain.run_epoch(|_, _, _| {}).unwrap();
    let (a, b) = (t.vars().unwrap(), plain.vars().unwrap());
    for (name, ta) in &a {
        let va: Vec<f32> = ta.flatten_all().unwrap().to_vec1().unwrap();
        let vb: Vec<f32> = b[name].flatten_all().unwrap().to_vec1().unwrap();
        assert!(va == vb, "{name}: the warm-up's first epoch differs from the λ = 0 run");
    }
    // After it, straightening acts.
    t.run_epoch(|_, _, _| {}).unwrap();
    plain.run_epoch(|_, _, _| {}).unwrap();
    let (a, b) = (t.vars().unwrap(), plain.vars().unwrap());
    assert!(a.iter().any(|(name, ta)| {
        let va: Vec<f32> = ta.flatten_all().unwrap().to_vec1().unwrap();
        va != b[name].flatten_all().unwrap().to_vec1::<f32>().unwrap()
    }));
}

/// L_roll is the predictor rolled out from each window's first latent on its own predictions
/// (recomputed here step by step with `predict`), against the same stop-gradient targets; its
/// baseline is staying at the first latent; the total loss adds it with its weight.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_rollout_loss_is_the_autoregressive_rollout_from_the_first_latent() {
    let data = tiny_data();
    let windows = [(0, 0), (1, 3), (2, 1), (3, 5)];
    let t = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { rollout: 0.5, ..options(1.0) }).unwrap();
    let (frames, chunks) = t.batch_for(&windows).unwrap();
    let terms = t.loss_terms(&frames, &chunks).unwrap();
    let d = t.model.cfg.latent_dim;
    let z = t.model.encode(&frames).unwrap().reshape((windows.len(), 4, d)).unwrap();
    let mut hist = vec![z.narrow(1, 0, 1).unwrap()];
    for k in 0..3 {
        let p = t.model.predict(&Tensor::cat(&hist, 1).unwrap(), &chunks.narrow(1, 0, k + 1).unwrap()).unwrap();
        hist.push(p.narrow(1, k, 1).unwrap());
    }
    let rolled = Tensor::cat(&hist[1..], 1).unwrap();
    let target = z.narrow(1, 1, 3).unwrap();
    let by_hand: f32 = (&rolled - &target).unwrap().sqr().unwrap().mean_all().unwrap().to_scalar().unwrap();
    let got: f32 = terms.roll.to_scalar().unwrap();
    assert!((got - by_hand).abs() < 1e-5 * by_hand.max(1.0), "L_roll {got} vs {by_hand} by hand");
    // Its first step is teacher forcing's first prediction (both see z_0 alone); later ones differ.
    let tf: f32 = (t.model.predict(&z.narrow(1, 0, 3).unwrap(), &chunks).unwrap() - &target)
        .unwrap()
        .sqr()
        .unwrap()
        .mean_all()
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!((got - tf).abs() > 1e-7, "the rollout loss equals teacher forcing's");
    let stay: f32 = target
        .broadcast_sub(&z.narrow(1, 0, 1).unwrap())
        .unwrap()
        .sqr()
        .unwrap()
        .mean_all()
        .unwrap()
        .to_scalar()
        .unwrap();
    assert!((terms.roll_stay.to_scalar::<f32>().unwrap() - stay).abs() < 1e-5 * stay.max(1.0));
    let without = Trainer::new(tiny(EnvKind::Wall), &data, options(1.0)).unwrap();
    let (a, b): (f32, f32) = (
        t.loss_on(&frames, &chunks).unwrap().to_scalar().unwrap(),
        without.loss_on(&frames, &chunks).unwrap().to_scalar().unwrap(),
    );
    assert!((a - b - 0.5 * got).abs() < 1e-5, "total {a} − total without {b} is not 0.5 · L_roll ({got})");
}

/// Training on the rollout loss lowers the validation rollout error below the teacher-forced
/// run's from the same seed, and a negative or NaN weight is refused.
#[cfg(not(target_arch = "wasm32"))]
#[test]
fn rollout_training_lowers_the_rollout_error_and_bad_weights_are_refused() {
    let data = dataset::generate(EnvKind::Wall, 80, 24, 1, 64, |_| {}).unwrap();
    let mut last = Vec::new();
    for rollout in [0.0, 1.0] {
        let lr = LearningRates { encoder: 1e-3, action_encoder: 1e-3, predictor: 1e-3, decoder: 3e-4 };
        let mut t =
            Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { var_weight: 0.1, lr, rollout, ..options(0.0) })
                .unwrap();
        for _ in 0..8 {
            t.run_epoch(|_, _, _| {}).unwrap();
        }
        last.push(t.logs.last().unwrap().clone());
    }
    let ratio = |l: &straightedge::train::EpochLog| l.val_roll / l.val_roll_stay;
    assert!(
        ratio(&last[1]) < ratio(&last[0]),
        "rollout error / stay-put: {} with the loss, {} without",
        ratio(&last[1]),
        ratio(&last[0])
    );
    for bad in [-1.0, f32::NAN, f32::INFINITY] {
        let e = Trainer::new(tiny(EnvKind::Wall), &tiny_data(), TrainOptions { rollout: bad, ..options(0.0) })
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("rollout loss weight"), "{e}");
    }
}

/// Every trainable tensor's values now (`Trainer::vars` shares the variables' storage, so a
/// snapshot must copy).
fn snapshot(t: &Trainer) -> HashMap<String, Vec<f32>> {
    t.vars().unwrap().into_iter().map(|(k, v)| (k, v.flatten_all().unwrap().to_vec1::<f32>().unwrap())).collect()
}

/// The predictor-only phase trains the action encoder and the predictor on the frozen
/// encoder's latents: the encoder and decoder do not move, the predictor fits better, its
/// epochs are logged as such, a resume inside it continues bit for bit (the latent cache is
/// rebuilt), and the run refuses an epoch past its end.
#[cfg(not(target_arch = "wasm32"))]
#[test]
fn the_predictor_only_phase_fits_the_predictor_to_a_frozen_encoder() {
    let data = tiny_data();
    let opts = TrainOptions { epochs: 1, predictor_epochs: 2, predictor_batch: 16, rollout: 0.5, ..options(1.0) };
    let mut t = Trainer::new(tiny(EnvKind::Wall), &data, opts.clone()).unwrap();
    t.run_epoch(|_, _, _| {}).unwrap();
    let joint = snapshot(&t);
    let before = t.logs[0].clone();
    assert!(!before.predictor_only);
    // 40 training episodes × 10 windows each (24 steps, a window spans 15) / 16 per batch.
    assert_eq!(t.predictor_steps_per_epoch(), 25);
    let ckpt = t.checkpoint().unwrap();
    t.run_epoch(|_, _, _| {}).unwrap();
    t.run_epoch(|_, _, _| {}).unwrap();
    let after = snapshot(&t);
    for (name, v) in &after {
        let moved = *v != joint[name];
        let trainable = name.starts_with("predictor.") || name.starts_with("action_encoder.");
        assert_eq!(moved, trainable, "{name}: moved {moved}, should {}", if trainable { "move" } else { "stay" });
    }
    let last = t.logs.last().unwrap();
    assert!(last.predictor_only && t.logs.len() == 3);
    assert!(
        last.val_pred < before.val_pred && last.val_roll < before.val_roll,
        "val L_pred {} → {}, L_roll {} → {}",
        before.val_pred,
        last.val_pred,
        before.val_roll,
        last.val_roll
    );
    assert_eq!((last.val_cos, last.latent_std), (before.val_cos, before.latent_std), "the latent changed");
    assert!(t.run_epoch(|_, _, _| {}).unwrap_err().to_string().contains("epochs are done"));
    let mut resumed = Trainer::resume(&ckpt, &data).unwrap();
    resumed.run_epoch(|_, _, _| {}).unwrap();
    resumed.run_epoch(|_, _, _| {}).unwrap();
    let again = snapshot(&resumed);
    assert!(after == again, "the resumed predictor phase differs");
}

/// A finished weights file continues into the predictor-only phase with its own options; files
/// without a training summary, or that already had the phase, are refused.
#[cfg(not(target_arch = "wasm32"))]
#[test]
fn a_weights_file_continues_into_the_predictor_only_phase() {
    let data = tiny_data();
    let mut t = Trainer::new(tiny(EnvKind::Wall), &data, options(0.0)).unwrap();
    t.run_epoch(|_, _, _| {}).unwrap();
    let summary = |o: &TrainOptions| serde_json::json!({"options": o, "train_seconds": 12.5});
    let bytes = t.export(DType::F32, &summary(&t.options)).unwrap();
    let mut f = Trainer::from_weights(&bytes, &data, 1, 16, 0, 0.0).unwrap();
    assert_eq!((f.epoch, f.options.epochs, f.options.predictor_epochs, f.options.predictor_batch), (1, 1, 1, 16));
    assert!(f.seconds() >= 12.5);
    assert!(snapshot(&t) == snapshot(&f));
    f.run_epoch(|_, _, _| {}).unwrap();
    assert!(f.logs.last().unwrap().predictor_only);
    let bare = t.export(DType::F32, &serde_json::json!({})).unwrap();
    assert!(Trainer::from_weights(&bare, &data, 1, 16, 0, 0.0).err().unwrap().to_string().contains("no options"));
    let done = t.export(DType::F32, &summary(&TrainOptions { predictor_epochs: 1, ..t.options.clone() })).unwrap();
    assert!(Trainer::from_weights(&done, &data, 1, 16, 0, 0.0)
        .err()
        .unwrap()
        .to_string()
        .contains("already had a predictor-only phase"));
}

/// The inverse-dynamics loss: its head learns, on training and held-out windows alike, its
/// gradient reaches the encoder but not the predictor, it is in checkpoints (resume stays bit
/// for bit) and not in weight files, and a bad weight is refused.
#[cfg(not(target_arch = "wasm32"))]
#[test]
fn the_inverse_dynamics_loss_trains_the_encoder_and_stays_out_of_weight_files() {
    let data = tiny_data();
    let lr = LearningRates { encoder: 1e-3, action_encoder: 1e-3, predictor: 1e-3, decoder: 3e-4 };
    let opts = TrainOptions { idm: 10.0, epochs: 6, windows: 8, lr, ..options(0.0) };
    let mut t = Trainer::new(tiny(EnvKind::Wall), &data, opts.clone()).unwrap();
    let vars = t.vars().unwrap();
    assert!(vars.keys().any(|k| k.starts_with("idm.")), "{:?}", vars.keys().collect::<Vec<_>>());
    let (frames, chunks) = t.batch_for(&[(0, 0), (1, 3), (2, 5)]).unwrap();
    let grads = t.loss_terms(&frames, &chunks).unwrap().idm.backward().unwrap();
    let norm = |prefix: &str| -> f32 {
        vars.iter()
            .filter(|(k, _)| k.starts_with(prefix))
            .filter_map(|(_, v)| grads.get(v))
            .map(|g| g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap())
            .sum()
    };
    assert!(norm("encoder.") > 0.0 && norm("idm.") > 0.0);
    assert_eq!((norm("predictor."), norm("action_encoder."), norm("decoder.")), (0.0, 0.0, 0.0));
    let mut without = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { idm: 0.0, ..opts.clone() }).unwrap();
    assert!(!without.vars().unwrap().keys().any(|k| k.starts_with("idm.")));
    for _ in 0..6 {
        t.run_epoch(|_, _, _| {}).unwrap();
        without.run_epoch(|_, _, _| {}).unwrap();
    }
    let (first, last, other) = (&t.logs[0], t.logs.last().unwrap(), without.logs.last().unwrap());
    assert!(last.train_idm < 0.85 * first.train_idm, "train L_idm {} → {}", first.train_idm, last.train_idm);
    assert!(last.val_idm < first.val_idm, "val L_idm {} → {}", first.val_idm, last.val_idm);
    assert_eq!((other.train_idm, other.val_idm), (0.0, 0.0));
    // Weight files leave the head out (the loader refuses unknown tensors), and a predictor-only
    // phase continues from them without it.
    let summary = serde_json::json!({"options": t.options, "train_seconds": 1.0});
    let bytes = t.export(DType::F32, &summary).unwrap();
    weights::load(&bytes, Some(EnvKind::Wall)).unwrap();
    let mut f = Trainer::from_weights(&bytes, &data, 2, 16, 0, 0.0).unwrap();
    f.run_epoch(|_, _, _| {}).unwrap();
    assert!(!f.vars().unwrap().keys().any(|k| k.starts_with("idm.")));
    // ... and that phase, interrupted, resumes bit for bit (its checkpoint has no head either).
    let ckpt = f.checkpoint().unwrap();
    f.run_epoch(|_, _, _| {}).unwrap();
    let mut g = Trainer::resume(&ckpt, &data).unwrap();
    g.run_epoch(|_, _, _| {}).unwrap();
    assert!(snapshot(&f) == snapshot(&g), "the resumed predictor-only phase differs");
    // Checkpoints hold it: a resumed run continues bit for bit.
    let mut first = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { epochs: 2, ..opts.clone() }).unwrap();
    first.run_epoch(|_, _, _| {}).unwrap();
    let ckpt = first.checkpoint().unwrap();
    first.run_epoch(|_, _, _| {}).unwrap();
    let mut resumed = Trainer::resume(&ckpt, &data).unwrap();
    resumed.run_epoch(|_, _, _| {}).unwrap();
    assert!(snapshot(&first) == snapshot(&resumed), "the resumed run differs");
    let e = Trainer::new(tiny(EnvKind::Wall), &data, TrainOptions { idm: f32::NAN, ..opts }).err().unwrap().to_string();
    assert!(e.contains("inverse-dynamics"), "{e}");
}

/// A dataset that keeps its states only (`gen-data --frames rendered`) renders every frame
/// exactly as the stored dataset holds it, is a fraction of its size, survives its file, and
/// trains exactly as the stored one: the same batches, the same epoch, bit for bit. Bad `frames`
/// metadata is refused.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_dataset_of_states_only_renders_and_trains_as_the_stored_one() {
    let gen =
        |frames| dataset::generate_with_policy(EnvKind::Pusht, Policy::Expert, frames, 12, 16, 2, 64, 0.0, |_| {});
    let (stored, rendered) = (gen(Frames::Stored).unwrap(), gen(Frames::Rendered).unwrap());
    assert!(rendered.obs.is_empty() && stored.obs.len() == 12 * 17 * 64 * 64 * 3);
    assert_eq!((&rendered.states, &rendered.actions), (&stored.states, &stored.actions));
    for (e, t) in [(0, 0), (3, 7), (11, 16)] {
        assert_eq!(rendered.frame(e, t), stored.frame(e, t), "frame {t} of episode {e}");
    }
    assert_eq!(rendered.frames(5), stored.frames(5));
    let bytes = rendered.to_safetensors().unwrap();
    assert!(bytes.len() * 20 < stored.to_safetensors().unwrap().len(), "{} bytes", bytes.len());
    let back = Dataset::from_safetensors(&bytes).unwrap();
    assert_eq!(back, rendered);
    assert_eq!(back.metadata()["frames"], "rendered");
    let opts = TrainOptions { epochs: 1, ..options(0.1) };
    let mut a = Trainer::new(tiny(EnvKind::Pusht), &stored, opts.clone()).unwrap();
    let mut b = Trainer::new(tiny(EnvKind::Pusht), &back, opts).unwrap();
    let windows = [(0, 0), (4, 1), (10, 2)];
    let (oa, ob) = (a.batch_for(&windows).unwrap().0, b.batch_for(&windows).unwrap().0);
    let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert_eq!(flat(&oa.frames), flat(&ob.frames));
    let (la, lb) = (a.run_epoch(|_, _, _| {}).unwrap(), b.run_epoch(|_, _, _| {}).unwrap());
    assert_eq!((la.train_pred, la.val_pred, la.val_cos), (lb.train_pred, lb.val_pred, lb.val_cos));
    assert!(snapshot(&a) == snapshot(&b), "the runs differ");
    let tensors = safetensors::SafeTensors::deserialize(&bytes).unwrap().tensors();
    let mut meta = rendered.metadata();
    meta.insert("frames".into(), "painted".into());
    let bad = safetensors::serialize(tensors.iter().map(|(n, v)| (n.clone(), v.clone())), Some(meta)).unwrap();
    assert!(Dataset::from_safetensors(&bad).unwrap_err().to_string().contains("frames 'painted'"));
    // A file that says it stores its frames but has none is refused, not read as empty.
    let mut meta = rendered.metadata();
    meta.insert("frames".into(), "stored".into());
    let bad = safetensors::serialize(tensors.iter().map(|(n, v)| (n.clone(), v.clone())), Some(meta)).unwrap();
    assert!(Dataset::from_safetensors(&bad).unwrap_err().to_string().contains("obs"));
}

/// PushT's models see the pusher's own state beside each frame (the paper's proprio encoder: x,
/// y, vx, vy → a 10-d embedding, LayerNorm'd): the embedding is the last entries of z and follows
/// the proprio while the visual part follows the frame; training measures the proprio statistics
/// and its loss reaches the proprio encoder; checkpoints resume bit for bit and weight files
/// carry it; and a missing, misshapen or non-finite proprio is refused with a message.
#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn pusht_models_encode_the_pushers_proprio_beside_each_frame() {
    let data = dataset::generate(EnvKind::Pusht, 12, 16, 2, 64, |_| {}).unwrap();
    let cfg = Config { latent_dim: 26, ..tiny(EnvKind::Pusht) };
    assert_eq!((cfg.proprio_dim, cfg.proprio_emb, cfg.visual_dim()), (4, 10, 16));
    assert_eq!((Config::global(EnvKind::Pusht).latent_dim, Config::global(EnvKind::Umaze).proprio_dim), (74, 4));
    assert_eq!((Config::global(EnvKind::Wall).proprio_dim, Config::global(EnvKind::Wall).latent_dim), (2, 74));
    let mut t = Trainer::new(cfg, &data, TrainOptions { epochs: 2, ..options(0.1) }).unwrap();
    // The statistics are the training episodes' (the last one is held out).
    let xs: Vec<f32> = (0..11).flat_map(|e| (0..=16).map(move |k| (e, k))).map(|(e, k)| data.state(e, k)[0]).collect();
    let mean = xs.iter().sum::<f32>() / xs.len() as f32;
    assert!(
        (t.model.cfg.proprio_mean[0] - mean).abs() < 1e-3 * mean.abs().max(1.0),
        "{} vs {mean}",
        t.model.cfg.proprio_mean[0]
    );
    assert!(t.model.cfg.proprio_std.iter().all(|s| *s > 0.0), "{:?}", t.model.cfg.proprio_std);
    let vars = t.vars().unwrap();
    assert!(vars.contains_key("proprio_encoder.fc.weight"), "{:?}", vars.keys().collect::<Vec<_>>());
    let (obs, chunks) = t.batch_for(&[(0, 0), (1, 3), (2, 1)]).unwrap();
    assert_eq!(obs.proprio.as_ref().unwrap().dims(), &[12, 4]);
    let grads = t.loss_terms(&obs, &chunks).unwrap().pred.backward().unwrap();
    let g = grads.get(&vars["proprio_encoder.fc.weight"]).expect("L_pred reaches the proprio encoder");
    assert!(g.sqr().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap() > 0.0);
    // Resume is bit for bit with the extra group.
    t.run_epoch(|_, _, _| {}).unwrap();
    let ckpt = t.checkpoint().unwrap();
    t.run_epoch(|_, _, _| {}).unwrap();
    let mut r = Trainer::resume(&ckpt, &data).unwrap();
    r.run_epoch(|_, _, _| {}).unwrap();
    assert!(snapshot(&t) == snapshot(&r), "the resumed run differs");
    // The file is self-describing: it loads, and the encoder splits z as documented.
    let bytes = t.export(DType::F32, &serde_json::json!({})).unwrap();
    let model = weights::load(&bytes, Some(EnvKind::Pusht)).unwrap();
    let rgb = data.frame(0, 0).to_vec();
    let p = EnvKind::Pusht.proprio(data.state(0, 0));
    let moved = [p[0] + 40.0, p[1], p[2] + 30.0, p[3]];
    let z: Vec<f32> = model
        .encode_rgb(&[rgb.clone(), rgb.clone()].concat(), &[p.clone(), moved.to_vec()].concat(), 2)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    let (a, b) = z.split_at(26);
    assert_eq!(&a[..16], &b[..16], "the visual part depends on the frame only");
    assert!(
        a[16..].iter().zip(&b[16..]).any(|(x, y)| (x - y).abs() > 1e-3),
        "the proprio embedding ignores the proprio"
    );
    let norm: f32 = a[16..].iter().map(|v| v * v).sum::<f32>() / 10.0;
    assert!((norm - 1.0).abs() < 0.05, "the proprio embedding is LayerNorm'd (mean square {norm})");
    // Refusals.
    let msg = |r: straightedge::Result<candle_core::Tensor>| r.unwrap_err().to_string();
    assert!(msg(model.encode_rgb(&rgb, &[], 1)).contains("expected 1 × 4 proprio values"));
    assert!(msg(model.encode_rgb(&rgb, &p[..3], 1)).contains("proprio"));
    assert!(msg(model.encode_rgb(&rgb, &[f32::NAN, 0.0, 0.0, 0.0], 1)).contains("finite"));
    assert!(msg(model.encode(&model.frames_tensor(&rgb, 1).unwrap().into())).contains("needs the agent's proprio"));
    let frames_only = weights::load(&seeded_model_file(), Some(EnvKind::Umaze)).unwrap();
    assert!(msg(frames_only.encode_rgb(&rgb, &p, 1)).contains("sees frames only"));
    let bad = |c: Config| c.validate().unwrap_err().to_string();
    let pusht = Config::global(EnvKind::Pusht);
    assert!(bad(Config { proprio_dim: 3, proprio_mean: vec![0.0; 3], proprio_std: vec![1.0; 3], ..pusht.clone() })
        .contains("has 4 proprio inputs"));
    assert!(bad(Config { proprio_emb: 0, ..pusht.clone() }).contains("both be 0 or both positive"));
    assert!(bad(Config { proprio_std: vec![1.0, 0.0, 1.0, 1.0], ..pusht.clone() }).contains("std > 0"));
    assert!(bad(Config { env: EnvKind::Wall, ..pusht.clone() }).contains("wall has 2 proprio inputs"));
    // Files from before the proprio encoder (no proprio fields) still load as frames-only models.
    let mut old = serde_json::to_value(Config {
        latent_dim: 64,
        proprio_dim: 0,
        proprio_emb: 0,
        proprio_mean: vec![],
        proprio_std: vec![],
        ..pusht
    })
    .unwrap();
    for k in ["proprio_dim", "proprio_emb", "proprio_mean", "proprio_std"] {
        old.as_object_mut().unwrap().remove(k);
    }
    let old: Config = serde_json::from_value(old).unwrap();
    old.validate().unwrap();
    assert_eq!((old.proprio_dim, old.visual_dim()), (0, 64));
}

/// The paper's two timescales' parts, on one tiny run: a BatchNorm'd encoder, the predictor's
/// output LayerNorm and its dropout.
fn two_timescales_options() -> TrainOptions {
    TrainOptions {
        var_weight: 0.0,
        dropout: 0.1,
        lr: LearningRates { encoder: 3e-5, ..options(0.1).lr },
        ..options(0.1)
    }
}

fn two_timescales_config() -> Config {
    Config { batch_norm: true, pred_out_norm: true, residual: true, ..tiny(EnvKind::Umaze) }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_batch_normed_encoder_ships_folded_into_its_convolutions() {
    let data = dataset::generate(EnvKind::Umaze, 12, 16, 2, 64, |_| {}).unwrap();
    let mut t = Trainer::new(two_timescales_config(), &data, two_timescales_options()).unwrap();
    // Copied out: a variable's tensor shares its storage, which the running update overwrites.
    let flat = |t: &Tensor| -> Vec<f32> { t.flatten_all().unwrap().to_vec1().unwrap() };
    let before: HashMap<String, Vec<f32>> = t.vars().unwrap().iter().map(|(k, v)| (k.clone(), flat(v))).collect();
    t.run_epoch(|_, _, _| {}).unwrap();
    let after = t.vars().unwrap();
    // The running statistics moved toward the batches' (they get no gradient: the step did it).
    let names: Vec<&String> = after.keys().filter(|k| k.ends_with(".bn.running_mean")).collect();
    let convs = after
        .keys()
        .filter(|k| k.starts_with("encoder.stage") && k.ends_with(".weight") && !k.contains(".bn."))
        .count();
    assert!(convs >= 4, "the tiny trunk has its stages' convolutions: {convs}");
    assert_eq!(names.len(), convs, "one BatchNorm per trunk convolution: {names:?}");
    for name in names {
        let (a, b) = (&before[name], flat(&after[name]));
        assert!(a.iter().zip(&b).any(|(x, y)| x != y), "{name} did not move");
    }
    let bytes = t.export(DType::F32, &serde_json::json!({})).unwrap();
    let folded = weights::load(&bytes, Some(EnvKind::Umaze)).unwrap();
    assert!(!folded.cfg.batch_norm && folded.cfg.pred_out_norm, "{:?}", folded.cfg);
    let raw: HashMap<String, Tensor> = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu).unwrap();
    assert!(raw.keys().all(|k| !k.contains(".bn.")), "BatchNorm tensors left in the file");
    // Folded against unfolded (running statistics): the same latents within 1e-5.
    let mut env = straightedge::env::make(EnvKind::Umaze);
    let n = 6;
    let mut rgb = Vec::new();
    for i in 0..n {
        env.reset(i as u64);
        rgb.extend(straightedge::env::render::rgba_to_rgb(&env.render(64)));
    }
    let unfolded: Vec<f32> = t.model.encode_rgb(&rgb, &[], n).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    let shipped: Vec<f32> = folded.encode_rgb(&rgb, &[], n).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    let worst = unfolded.iter().zip(&shipped).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst <= 1e-5, "folded latents differ from the BatchNorm'd encoder's by {worst}");
    // The output LayerNorm: every predicted latent is normalised (mean 0, variance 1 before its
    // gain and bias, here still 1 and 0 up to one small step).
    let z = folded.encode_rgb(&rgb, &[], n).unwrap().reshape((n, 1, 16)).unwrap();
    let chunks = Tensor::zeros((n, 1, 10), DType::F32, &Device::Cpu).unwrap();
    let pred: Vec<f32> = folded.predict(&z, &chunks).unwrap().flatten_all().unwrap().to_vec1().unwrap();
    for row in pred.chunks(16) {
        let mean = row.iter().sum::<f32>() / 16.0;
        assert!(mean.abs() < 0.05, "prediction mean {mean}");
    }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_run_with_batch_norm_and_dropout_resumes_bit_for_bit() {
    let data = tiny_data();
    let cfg = cfg_wall_tt();
    let opts = TrainOptions { epochs: 2, ..two_timescales_options() };
    let mut whole = Trainer::new(cfg.clone(), &data, opts.clone()).unwrap();
    whole.run_epoch(|_, _, _| {}).unwrap();
    whole.run_epoch(|_, _, _| {}).unwrap();
    let mut first = Trainer::new(cfg, &data, opts.clone()).unwrap();
    first.run_epoch(|_, _, _| {}).unwrap();
    let mut resumed = Trainer::resume(&first.checkpoint().unwrap(), &data).unwrap();
    resumed.run_epoch(|_, _, _| {}).unwrap();
    let (a, b) = (whole.vars().unwrap(), resumed.vars().unwrap());
    for (name, ta) in &a {
        let va: Vec<f32> = ta.flatten_all().unwrap().to_vec1().unwrap();
        let vb: Vec<f32> = b[name].flatten_all().unwrap().to_vec1().unwrap();
        assert!(va == vb, "{name} differs after resume");
    }
    // Dropout is on in training: the same run without it ends elsewhere.
    let mut undropped = Trainer::new(cfg_wall_tt(), &data, TrainOptions { dropout: 0.0, ..opts }).unwrap();
    undropped.run_epoch(|_, _, _| {}).unwrap();
    undropped.run_epoch(|_, _, _| {}).unwrap();
    assert_ne!(whole.logs.last().unwrap().train_pred, undropped.logs.last().unwrap().train_pred);
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn a_frozen_trunk_keeps_its_random_weights_while_its_head_and_batch_statistics_train() {
    let data = tiny_data();
    let opts = TrainOptions { freeze_trunk: true, ..two_timescales_options() };
    let mut t = Trainer::new(cfg_wall_tt(), &data, opts).unwrap();
    let flat = |t: &Tensor| -> Vec<f32> { t.flatten_all().unwrap().to_vec1().unwrap() };
    let before: HashMap<String, Vec<f32>> = t.vars().unwrap().iter().map(|(k, v)| (k.clone(), flat(v))).collect();
    t.run_epoch(|_, _, _| {}).unwrap();
    let after = t.vars().unwrap();
    let moved = |k: &str| before[k] != flat(&after[k]);
    let trunk: Vec<&String> =
        after.keys().filter(|k| k.starts_with("encoder.stage") && !k.contains("running_")).collect();
    assert!(trunk.len() >= 8, "the trunk's weights and BatchNorm gains: {trunk:?}");
    for k in trunk {
        assert!(!moved(k), "{k} moved in a frozen trunk");
    }
    assert!(after.keys().any(|k| k.contains("running_mean") && moved(k)), "the BatchNorm statistics follow the data");
    for k in after.keys().filter(|k| k.starts_with("encoder.") && !k.starts_with("encoder.stage")) {
        assert!(moved(k), "the head's {k} did not train");
    }
    assert!(after.keys().any(|k| k.starts_with("predictor.") && moved(k)));
}

fn cfg_wall_tt() -> Config {
    Config { batch_norm: true, pred_out_norm: true, residual: true, ..tiny(EnvKind::Wall) }
}

#[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
#[cfg_attr(not(target_arch = "wasm32"), test)]
fn the_trainer_refuses_a_non_finite_lambda_and_a_dropout_rate_outside_0_to_1() {
    let data = tiny_data();
    let refused = |o: TrainOptions| match Trainer::new(tiny(EnvKind::Wall), &data, o) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    for lambda in [f32::NAN, f32::INFINITY, -1.0] {
        assert!(refused(options(lambda)).contains("λ"), "λ = {lambda}");
    }
    for dropout in [1.0, -0.1, f32::NAN] {
        assert!(refused(TrainOptions { dropout, ..options(0.1) }).contains("dropout"), "dropout {dropout}");
    }
}
