//! `probe`: how well ridge and k-NN read-outs recover the true state from each model's latent on
//! held-out episodes (R² per target; [`straightedge::eval::probe`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use candle_core::DType;
use clap::Args;
use straightedge::env::{dataset, make, EnvKind};
use straightedge::eval::evaluation::NamedModel;
use straightedge::eval::probe::{self, ProbeSet, FRAME_STRIDE};
use straightedge::model::{weights, Config, WorldModel};
use straightedge::train::{LearningRates, TrainOptions, Trainer};

use super::{load, model_paths};

/// `probe`'s arguments.
#[derive(Args)]
pub struct ProbeArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Comma-separated weights files (default: the shipped straight and plain).
    #[arg(long, visible_alias = "model")]
    models: Option<String>,
    /// Fresh episodes of the env's paper data (its policy and length), every 5th frame taken; one
    /// in five is held out.
    #[arg(long, default_value_t = 200)]
    episodes: usize,
    /// Seed of the episodes (salted, so they never coincide with gen-data's).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Probe the whole latent, the proprio embedding included (default: the visual latent).
    #[arg(long)]
    full: bool,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Folder of the shipped weights.
    #[arg(long, default_value = "weights")]
    weights: PathBuf,
    /// Probe untrained candidate encoders instead: one per `;`-separated list of `key=value`
    /// changes to the env's global preset (`image_size`, `channels` as 8-16-32-64, `res_stages`,
    /// `head_hidden`, `visual`: the visual latent's width, `coords`: coordinate channels on the
    /// input, `batch_norm`: its BatchNorm statistics
    /// taken from `--calibrate` episodes of the env's data, the weights left at their random
    /// initialisation), changes within a candidate separated by `,`, e.g.
    /// `"image_size=64;image_size=128,visual=256;batch_norm=true"` (three candidates).
    #[arg(long, conflicts_with = "models")]
    random: Option<String>,
    /// Seed of the candidates' random initialisation.
    #[arg(long, default_value_t = 0)]
    init_seed: u64,
    /// Episodes of the env's data a BatchNorm'd candidate's statistics are taken from.
    #[arg(long, default_value_t = 100)]
    calibrate: usize,
}

/// A candidate's config: the env's global preset with `spec`'s `key=value` changes.
fn candidate_config(env: EnvKind, spec: &str) -> Result<Config> {
    let mut cfg = Config::global(env);
    let mut visual = cfg.visual_dim();
    for change in spec.split(',').map(str::trim).filter(|c| !c.is_empty()) {
        let (key, value) = change
            .split_once('=')
            .with_context(|| format!("a candidate's change must be key=value, got {change:?}"))?;
        let whole = || value.parse::<usize>().with_context(|| format!("{key} must be a whole number, got {value:?}"));
        match key {
            "image_size" => cfg.image_size = whole()?,
            "res_stages" => cfg.res_stages = whole()?,
            "head_hidden" => cfg.head_hidden = whole()?,
            "visual" => visual = whole()?,
            "batch_norm" => {
                cfg.batch_norm =
                    value.parse().with_context(|| format!("batch_norm must be true or false, got {value:?}"))?
            }
            "coords" => {
                cfg.coord_channels =
                    value.parse().with_context(|| format!("coords must be true or false, got {value:?}"))?
            }
            "channels" => {
                cfg.channels = value
                    .split('-')
                    .map(|c| c.parse::<usize>())
                    .collect::<std::result::Result<_, _>>()
                    .with_context(|| format!("channels must be like 8-16-32-64, got {value:?}"))?
            }
            _ => bail!(
                "unknown candidate key {key:?} (image_size, channels, res_stages, head_hidden, visual, batch_norm, coords)"
            ),
        }
    }
    cfg.latent_dim = visual + cfg.proprio_emb;
    cfg.validate()?;
    Ok(cfg)
}

/// An untrained model of `cfg` (seeded), its BatchNorm statistics, if it has any, taken from
/// `calibrate` episodes of the env's data (one epoch at learning rate 0: the weights stay random),
/// folded into the convolutions as a shipped file's are.
fn candidate(cfg: Config, seed: u64, calibrate: usize) -> Result<WorldModel> {
    let env = cfg.env;
    let episodes = if cfg.batch_norm { calibrate.max(2) } else { 2 };
    let data = dataset::generate(env, episodes, env.episode_steps(), seed, cfg.image_size, |_| {})?;
    let zero = LearningRates { encoder: 0.0, action_encoder: 0.0, predictor: 0.0, decoder: 0.0 };
    // Nothing learns (rate 0); the frozen trunk spares the backward pass through it.
    let opts = TrainOptions {
        lambda: 0.0,
        var_weight: 0.0,
        epochs: 1,
        windows: 10,
        seed,
        lr: zero,
        freeze_trunk: true,
        ..TrainOptions::default()
    };
    let mut t = Trainer::new(cfg, &data, opts)?;
    if t.model.cfg.batch_norm {
        t.run_epoch(|_, _, _| {})?;
    }
    let bytes = t.export(DType::F32, &serde_json::json!({}))?;
    Ok(weights::load(&bytes, Some(env))?)
}

/// A score as the table shows it ("—" for a target constant on the held-out rows).
fn cell(r2: Option<f64>) -> String {
    r2.map_or_else(|| "—".into(), |v| format!("{v:.3}"))
}

impl ProbeArgs {
    /// Probes each model on the same held-out frames; prints a table of R² (JSON with --json).
    pub fn run(self) -> Result<()> {
        let set = ProbeSet::held_out(self.env, self.seed, self.episodes, FRAME_STRIDE)?;
        let names = probe::target_names(self.env);
        let latent = if self.full { "full" } else { "visual" };
        let mut rows = Vec::new();
        let mut models = Vec::new();
        let candidates: Vec<NamedModel> = match &self.random {
            Some(specs) => specs
                .split(';')
                .map(|spec| {
                    let cfg = candidate_config(self.env, spec)?;
                    let model = candidate(cfg, self.init_seed, self.calibrate)?;
                    Ok(NamedModel { name: format!("random[{}]", spec.trim()), variant: "random".into(), model })
                })
                .collect::<Result<_>>()?,
            None => model_paths(self.models.as_deref(), &self.weights, self.env)?
                .iter()
                .map(|p| load(p, self.env))
                .collect::<Result<_>>()?,
        };
        for m in candidates {
            let t0 = Instant::now();
            let r = probe::probe_model(&m.model, &set, self.full)?;
            let probe_s = t0.elapsed().as_secs_f64();
            // An encoder's cost per frame: 64 held-out frames encoded as one batch, natively.
            let frames = &set.states[..set.states.len().min(64)];
            let t1 = Instant::now();
            probe::encode(&m.model, make(self.env).as_ref(), frames, self.full)?;
            let ms_per_frame = 1e3 * t1.elapsed().as_secs_f64() / frames.len() as f64;
            eprintln!(
                "{}: {latent} latent ({} dims), {} fit / {} held-out frames, {probe_s:.1} s; \
                 {ms_per_frame:.2} ms a frame (rendering included, native, batch of {})",
                m.name,
                r.dim,
                r.fit_rows,
                r.held_rows,
                frames.len()
            );
            for (readout, scores) in [("ridge", &r.ridge), ("k-NN", &r.knn)] {
                let cells: Vec<String> = scores.iter().map(|&s| cell(s)).collect();
                rows.push(format!("| {} | {readout} | {} |", m.name, cells.join(" | ")));
            }
            let mut v = serde_json::to_value(&r)?;
            v["model"] = m.name.into();
            v["variant"] = m.variant.into();
            v["ms_per_frame"] = ms_per_frame.into();
            v["image_size"] = m.model.cfg.image_size.into();
            models.push(v);
        }
        if self.json {
            let out = serde_json::json!({
                "env": self.env.name(),
                "seed": self.seed,
                "episodes": self.episodes,
                "frame_stride": FRAME_STRIDE,
                "latent": latent,
                "knn_k": probe::KNN_K,
                "models": models,
            });
            println!("{out}");
        } else {
            println!("| model | read-out | {} |", names.join(" | "));
            println!("|---|---|{}", "---|".repeat(names.len()));
            for row in rows {
                println!("{row}");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_candidate_is_the_preset_with_its_changes_and_bad_changes_are_named() {
        let base = Config::global(EnvKind::Pusht);
        let c =
            candidate_config(EnvKind::Pusht, "image_size=128, visual=256,batch_norm=true,channels=8-16-32-64").unwrap();
        assert_eq!((c.image_size, c.visual_dim(), c.latent_dim), (128, 256, 256 + base.proprio_emb));
        assert!(c.batch_norm && c.channels == vec![8, 16, 32, 64]);
        assert_eq!(candidate_config(EnvKind::Pusht, "").unwrap(), base);
        for (spec, says) in [
            ("width=3", "unknown candidate key"),
            ("image_size", "key=value"),
            ("image_size=96", "multiple of the decoder"),
            ("channels=8-x", "channels must be like"),
            ("visual=-1", "whole number"),
        ] {
            let e = format!("{:#}", candidate_config(EnvKind::Pusht, spec).unwrap_err());
            assert!(e.contains(says), "{spec}: {e}");
        }
    }

    #[test]
    fn an_untrained_candidate_keeps_its_random_weights_and_encodes_at_its_size() {
        let cfg = candidate_config(EnvKind::Umaze, "image_size=128,batch_norm=true,coords=true").unwrap();
        let m = candidate(cfg, 3, 4).unwrap();
        assert_eq!(m.cfg.image_size, 128);
        assert!(m.cfg.coord_channels, "the coordinate channels survive the weights file");
        assert!(!m.cfg.batch_norm, "the BatchNorm is folded in, as in a shipped file");
        let set = ProbeSet::held_out(EnvKind::Umaze, 0, 5, FRAME_STRIDE).unwrap();
        let (z, d) = probe::encode(&m, make(EnvKind::Umaze).as_ref(), &set.states[..3], false).unwrap();
        assert_eq!((z.len(), d), (3 * m.cfg.visual_dim(), m.cfg.visual_dim()));
        assert!(z.iter().all(|v| v.is_finite()));
    }
}
