//! `train`: a world model, straightened (λ > 0) or its unstraightened twin (λ = 0). Every epoch
//! writes a checkpoint and the log so far; `--resume` continues a run bit for bit, and
//! `--from-weights` adds a predictor-only phase to a finished model file.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use straightedge::env::dataset::Dataset;
use straightedge::env::EnvKind;
use straightedge::model::weights::DatasetInfo;
use straightedge::model::{Config, CurvKind, LatentKind};
use straightedge::train::{LearningRates, LrSchedule, Recipe, TrainOptions, Trainer};

use super::write_atomic;

/// `train`'s arguments: what the model is and where its files go, and the run's
/// [`TrainOptions`] (flattened: their flags and defaults are the type's).
#[derive(Args)]
pub struct TrainArgs {
    /// wall, umaze, medium, teleport or pusht.
    #[arg(long)]
    env: EnvKind,
    /// Latent kind: global (one vector per frame) or spatial (an 8 × 8 × 8 token grid with
    /// an aggregation head; see `Config::spatial`).
    #[arg(long, default_value = "global")]
    latent: LatentKind,
    /// Curvature variant: agg, patch, mean or flatten (default: agg for spatial latents,
    /// flatten for global ones). With global latents (one token per frame) patch, mean and
    /// flatten are the same cosine; agg needs spatial latents.
    #[arg(long)]
    curv: Option<CurvKind>,
    /// Size of a global model's visual latent (default: the preset's 64; the paper's global
    /// latents are 384-d). The proprio embedding, if any, comes on top.
    #[arg(long)]
    visual_dim: Option<usize>,
    /// Residual predictor: it outputs the latent's change (see `Config::residual`).
    #[arg(long)]
    residual: bool,
    /// BatchNorm after every convolution of the encoder's trunk (see `Config::batch_norm`);
    /// the weights file holds them folded into the convolutions.
    #[arg(long)]
    batch_norm: bool,
    /// The prediction ends in a LayerNorm over the latent (see `Config::pred_out_norm`).
    #[arg(long)]
    pred_out_norm: bool,
    /// Dataset from gen-data.
    #[arg(long)]
    data: PathBuf,
    /// Output weights file.
    #[arg(long)]
    out: PathBuf,
    /// Store the weights in f32 instead of f16.
    #[arg(long)]
    f32: bool,
    /// Continue from this checkpoint (same dataset; the run's options are the checkpoint's).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Start from a finished weights file (trained on --data) and run only the
    /// predictor-only phase (--predictor-epochs); the file's own training options are kept.
    #[arg(long, conflicts_with = "resume")]
    from_weights: Option<PathBuf>,
    /// Where to write the per-epoch checkpoint (default: runs/<out stem>.ckpt).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// A named training regime (`train::Recipe`): it sets every training option but --lambda,
    /// --epochs, --windows and --seed, and giving one of the options it sets as well is an
    /// error. Without it, the flags apply.
    #[arg(long, value_enum)]
    recipe: Option<Recipe>,
    #[command(flatten)]
    options: TrainOptions,
}

impl TrainArgs {
    /// The options of a new run: the recipe's, or the flags'. `--lr-predictor` sets the action
    /// encoder's rate with the predictor's.
    fn new_run_options(&self) -> TrainOptions {
        match self.recipe {
            Some(recipe) => recipe.options(self.env, &self.options),
            None => {
                let lr = LearningRates { action_encoder: self.options.lr.predictor, ..self.options.lr };
                TrainOptions { lr, ..self.options.clone() }
            }
        }
    }

    /// The run this command continues or starts.
    fn trainer<'a>(&self, dataset: &'a Dataset, cfg: Config) -> Result<Trainer<'a>> {
        let read = |path: &Path| std::fs::read(path).with_context(|| format!("cannot read {}", path.display()));
        Ok(match (&self.resume, &self.from_weights) {
            (None, Some(path)) => {
                let o = &self.options;
                if o.predictor_epochs == 0 {
                    bail!("--from-weights runs only a predictor-only phase: give --predictor-epochs N");
                }
                let t = Trainer::from_weights(
                    &read(path)?,
                    dataset,
                    o.predictor_epochs,
                    o.predictor_batch,
                    o.predictor_windows,
                    o.rollout,
                )
                .with_context(|| path.display().to_string())?;
                eprintln!(
                    "{}: joint phase of {} epochs done; {} predictor-only epochs follow",
                    path.display(),
                    t.epoch,
                    o.predictor_epochs
                );
                t
            }
            (Some(path), _) => {
                let t = Trainer::resume(&read(path)?, dataset)?;
                if t.options.lambda != self.options.lambda {
                    bail!(
                        "{} trains with λ = {}; --lambda {} would be ignored (a resumed run keeps its \
                         checkpoint's options)",
                        path.display(),
                        t.options.lambda,
                        self.options.lambda
                    );
                }
                eprintln!("resumed {} at epoch {} (step {})", path.display(), t.epoch, t.steps);
                t
            }
            (None, None) => Trainer::new(cfg, dataset, self.new_run_options())?,
        })
    }

    /// Trains to the last epoch, writing the checkpoint and log after each, then the weights
    /// file; prints the run's summary (also stored in the file's metadata).
    pub fn run(self) -> Result<()> {
        let env = self.env;
        let mut base = match self.latent {
            LatentKind::Global => Config::global(env),
            LatentKind::Spatial => Config::spatial(env),
        };
        if let Some(v) = self.visual_dim {
            if self.latent != LatentKind::Global || v == 0 {
                bail!("--visual-dim sizes a global latent (a positive count); spatial latents are token grids");
            }
            base.latent_dim = v + base.proprio_emb;
        }
        let curv = self.curv.unwrap_or(base.curv);
        if curv == CurvKind::Agg && self.latent == LatentKind::Global {
            bail!("--curv agg needs spatial latents (a learned head over tokens); use flatten with global latents");
        }
        let lambda = self.options.lambda;
        if !(lambda.is_finite() && lambda >= 0.0) {
            bail!("--lambda must be a finite number >= 0, got {lambda}");
        }
        let data = &self.data;
        let bytes = std::fs::read(data).with_context(|| format!("cannot read {}", data.display()))?;
        let dataset = Dataset::from_safetensors(&bytes)?;
        drop(bytes);
        if dataset.env != env {
            bail!("{} holds {} data, not {env}", data.display(), dataset.env);
        }
        let out = &self.out;
        let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "model".into());
        let ckpt_path = self.checkpoint.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("{stem}.ckpt")));
        let log_path = ckpt_path.with_extension("jsonl");
        let mut trainer = self.trainer(
            &dataset,
            Config {
                residual: self.residual,
                curv,
                batch_norm: self.batch_norm,
                pred_out_norm: self.pred_out_norm,
                ..base
            },
        )?;
        let epochs = self.options.epochs;
        let from_weights = self.from_weights.is_some();
        let fixed_length = trainer.options.schedule != LrSchedule::Constant
            || trainer.options.curv_warmup > 0.0
            || trainer.options.rollout_warmup > 0.0
            || trainer.options.predictor_epochs > 0;
        if !from_weights && fixed_length && trainer.options.epochs != epochs {
            bail!(
                "this run's learning-rate schedule or warm-ups were laid out over {} epochs; resume it with \
                 --epochs {} (a constant-rate run without warm-ups can be extended)",
                trainer.options.epochs,
                trainer.options.epochs
            );
        }
        if !from_weights {
            trainer.options.epochs = epochs;
        }
        train_epochs(&mut trainer, &ckpt_path, &log_path)?;
        let summary = summary(&trainer, &dataset)?;
        let dtype = if self.f32 { candle_core::DType::F32 } else { candle_core::DType::F16 };
        let bytes = trainer.export(dtype, &summary)?;
        write_atomic(out, &bytes)?;
        eprintln!("wrote {} ({} bytes)", out.display(), bytes.len());
        println!("{summary}");
        Ok(())
    }
}

/// Runs the remaining epochs of both phases with a progress bar; after each, prints its log
/// line and writes the checkpoint and the whole log (JSON lines).
fn train_epochs(trainer: &mut Trainer, ckpt_path: &Path, log_path: &Path) -> Result<()> {
    let bar = ProgressBar::new(0);
    bar.set_style(ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg}")?.progress_chars("=> "));
    let all_epochs = trainer.options.epochs + trainer.options.predictor_epochs;
    while trainer.epoch < all_epochs {
        bar.set_prefix(format!("epoch {}/{all_epochs}", trainer.epoch + 1));
        bar.set_position(0);
        let log = trainer.run_epoch(|i, n, l| {
            bar.set_length(n as u64);
            bar.set_position(i as u64);
            bar.set_message(format!(
                "pred {:.4} roll {:.4} curv {:.3} var {:.3} dec {:.4} std {:.3}",
                l.pred, l.roll, l.curv, l.var, l.dec, l.std
            ));
        })?;
        let line = serde_json::to_string(&log)?;
        bar.println(&line);
        write_atomic(ckpt_path, &trainer.checkpoint()?)?;
        let mut all = trainer.logs.iter().map(serde_json::to_string).collect::<Result<Vec<_>, _>>()?.join("\n");
        all.push('\n');
        write_atomic(log_path, all.as_bytes())?;
    }
    bar.finish_and_clear();
    Ok(())
}

/// The run's summary: what the weights file's `training` metadata holds and the manifest reads.
fn summary(trainer: &Trainer, dataset: &Dataset) -> Result<serde_json::Value> {
    let last = trainer.logs.last().context("no epoch was trained")?;
    let info = DatasetInfo {
        seed: dataset.seed,
        episodes: dataset.episodes,
        steps: dataset.steps,
        cross_rate: dataset.cross_rate,
    };
    Ok(serde_json::json!({
        "latent": trainer.model.cfg.latent.name(),
        "variant": if trainer.options.lambda > 0.0 { "straight" } else { "plain" },
        "lambda": trainer.options.lambda,
        "curv": trainer.model.cfg.curv.name(),
        // The file's config says false once the BatchNorms are folded; this says how it trained.
        "encoder_batch_norm": trainer.model.cfg.batch_norm,
        "dataset": info,
        "train_seconds": last.seconds,
        "epochs": trainer.epoch,
        "val_pred_loss": last.val_pred,
        "val_cosine": last.val_cos,
        "latent_std": last.latent_std,
        "val_stay_loss": last.val_stay,
        "val_roll_loss": last.val_roll,
        "val_roll_stay_loss": last.val_roll_stay,
        "options": trainer.options,
    }))
}

#[cfg(test)]
mod tests {
    use clap::Parser;
    use straightedge::train::VarKind;

    use super::*;

    #[derive(Parser)]
    struct Train {
        #[command(flatten)]
        args: TrainArgs,
    }

    fn parse(flags: &[&str]) -> Result<TrainArgs, clap::Error> {
        let base = ["train", "--env", "medium", "--data", "d.safetensors", "--out", "o.safetensors"];
        Train::try_parse_from(base.iter().chain(flags)).map(|t| t.args)
    }

    /// The four options a recipe takes from the run.
    const RUN: [&str; 4] = ["lambda", "epochs", "windows", "seed"];

    #[test]
    fn flags_set_the_options_they_name_and_default_to_train_options_default() {
        let a = parse(&["--lambda", "0.5"]).unwrap();
        assert_eq!(a.new_run_options(), TrainOptions { lambda: 0.5, ..TrainOptions::default() });
        let flags = [
            "--lambda",
            "2",
            "--var-weight",
            "0.3",
            "--var-target",
            "0.5",
            "--var-kind",
            "temporal",
            "--epochs",
            "7",
            "--batch",
            "16",
            "--windows",
            "3",
            "--seed",
            "9",
            "--lr-encoder",
            "1e-3",
            "--lr-predictor",
            "2e-3",
            "--lr-decoder",
            "4e-3",
            "--lr-schedule",
            "cosine",
            "--curv-warmup",
            "0.25",
            "--rollout-weight",
            "0.7",
            "--rollout-warmup",
            "0.1",
            "--predictor-epochs",
            "2",
            "--predictor-batch",
            "64",
            "--predictor-windows",
            "5",
            "--idm-weight",
            "10",
            "--dropout",
            "0.1",
            "--freeze-trunk",
        ];
        let want = TrainOptions {
            lambda: 2.0,
            var_weight: 0.3,
            var_target: 0.5,
            var_kind: VarKind::Temporal,
            epochs: 7,
            batch: 16,
            windows: 3,
            seed: 9,
            lr: LearningRates { encoder: 1e-3, action_encoder: 2e-3, predictor: 2e-3, decoder: 4e-3 },
            schedule: LrSchedule::Cosine,
            curv_warmup: 0.25,
            rollout: 0.7,
            rollout_warmup: 0.1,
            predictor_epochs: 2,
            predictor_batch: 64,
            predictor_windows: 5,
            idm: 10.0,
            dropout: 0.1,
            freeze_trunk: true,
        };
        assert_eq!(parse(&flags).unwrap().new_run_options(), want);
    }

    #[test]
    fn a_recipe_takes_lambda_length_and_seed_from_the_run_and_sets_the_rest() {
        let a = parse(&["--recipe", "paper-hinge", "--lambda", "1", "--epochs", "4", "--windows", "2", "--seed", "3"]);
        assert_eq!(a.unwrap().new_run_options(), TrainOptions::paper_hinge(1.0, 4, 2, 3));
        let a = parse(&["--recipe", "paper", "--lambda", "0"]).unwrap();
        let d = TrainOptions::default();
        assert_eq!(a.new_run_options(), TrainOptions::paper(0.0, d.epochs, d.windows, d.seed));
        let a = parse(&["--recipe", "earlier", "--lambda", "1", "--epochs", "14", "--windows", "1"]).unwrap();
        assert_eq!(a.new_run_options(), TrainOptions::earlier(EnvKind::Medium, 1.0, 14, 1, 0));
    }

    /// `--recipe earlier` is what `scripts/train-all.sh` spelt out per env before it had a name:
    /// its rows' schedule, curvature warm-up (the straightened model's only), variance target
    /// and inverse-dynamics weight.
    #[test]
    fn the_earlier_recipe_is_train_all_flags_of_each_env() {
        let rows = [
            ("wall", "constant", "0", "1", "10"),
            ("umaze", "constant", "0", "1", "0"),
            ("medium", "cosine", "0.5", "0.5", "0"),
            ("teleport", "constant", "0", "0.5", "0"),
            ("pusht", "constant", "0", "1", "0"),
        ];
        for (env, schedule, warmup, target, idm) in rows {
            for lambda in ["1", "0"] {
                let warmup = if lambda == "0" { "0" } else { warmup };
                let run = ["--env", env, "--lambda", lambda, "--epochs", "16", "--windows", "2", "--seed", "0"];
                let flags =
                    ["--lr-schedule", schedule, "--curv-warmup", warmup, "--var-target", target, "--idm-weight", idm];
                let from_flags =
                    Train::try_parse_from(["train", "--data", "d", "--out", "o"].iter().chain(&run).chain(&flags));
                let named = Train::try_parse_from(
                    ["train", "--data", "d", "--out", "o", "--recipe", "earlier"].iter().chain(&run),
                );
                let (from_flags, named) = (from_flags.unwrap().args, named.unwrap().args);
                assert_eq!(named.new_run_options(), from_flags.new_run_options(), "{env}, λ {lambda}");
            }
        }
    }

    #[test]
    fn every_option_a_recipe_sets_is_refused_beside_it() {
        let options = <TrainOptions as clap::Args>::augment_args(clap::Command::new("options"));
        let set: Vec<String> = options
            .get_arguments()
            .filter(|a| !RUN.contains(&a.get_id().as_str()))
            .filter_map(|a| a.get_long().map(|l| format!("--{l}")))
            .collect();
        assert_eq!(set.len(), 17, "{set:?}");
        for long in set {
            let value = match long.as_str() {
                "--var-kind" => Some("total"),
                "--lr-schedule" => Some("cosine"),
                "--freeze-trunk" => None, // a switch
                _ => Some("1"),
            };
            let mut flags = vec!["--recipe", "paper", "--lambda", "1", &long];
            flags.extend(value);
            let err = parse(&flags).err();
            let err = err.unwrap_or_else(|| panic!("--recipe with {long} was accepted"));
            assert_eq!(err.kind(), clap::error::ErrorKind::ArgumentConflict, "{long}: {err}");
            let text = err.to_string();
            assert!(text.contains("--recipe") && text.contains(&long), "{long}: {text}");
        }
        // Whatever else the run gives, a recipe's values are its own.
        let run = TrainOptions { var_weight: 7.0, batch: 3, idm: 2.0, predictor_epochs: 5, ..TrainOptions::default() };
        for r in [Recipe::Paper, Recipe::PaperHinge, Recipe::Earlier] {
            assert_eq!(r.options(EnvKind::Wall, &run), r.options(EnvKind::Wall, &TrainOptions::default()));
        }
    }
}
