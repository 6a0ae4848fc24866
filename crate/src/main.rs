//! The `straightedge` command-line tool: render frames, generate datasets, compute geodesic maps,
//! train world models, plan, evaluate and benchmark.

mod cli;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use straightedge::env::dataset::{self, Policy};
use straightedge::env::geodesic::{distance_map, Neighbors};
use straightedge::env::{make, rng, state_from_json, EnvKind};
use straightedge::eval::curvature;
use straightedge::model::weights::{self, DatasetInfo, Manifest, ManifestEntry};
use straightedge::model::{CurvKind, LatentKind};
use straightedge::train::{LearningRates, TrainOptions, Trainer};

#[derive(Parser)]
#[command(
    name = "straightedge",
    version,
    about = "Temporal straightening for latent planning: environments, world models, planners"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Named training regimes (`train --recipe`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Recipe {
    /// The paper's regime: `TrainOptions::paper`.
    Paper,
    /// The paper's regime with a trainable encoder and the variance hinge:
    /// `TrainOptions::paper_hinge`.
    PaperHinge,
}

impl Recipe {
    /// The training options the recipe names.
    fn options(self, lambda: f32, epochs: usize, windows: usize, seed: u64) -> TrainOptions {
        match self {
            Recipe::Paper => TrainOptions::paper(lambda, epochs, windows, seed),
            Recipe::PaperHinge => TrainOptions::paper_hinge(lambda, epochs, windows, seed),
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Render one frame of an environment as PNG.
    Render {
        /// wall, umaze, medium, teleport or pusht.
        #[arg(long)]
        env: EnvKind,
        /// Reset seed (the state drawn when no --state is given, and the base for a partial one).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// State as JSON: an object of named components (missing ones come from the seed's
        /// reset) or an array in state order.
        #[arg(long)]
        state: Option<String>,
        /// Output PNG path.
        #[arg(long)]
        out: PathBuf,
        /// Side of the square image in pixels.
        #[arg(long, default_value_t = 256)]
        size: usize,
    },
    /// Generate trajectories (frames, actions, true states) as a safetensors dataset.
    GenData {
        /// wall, umaze, medium, teleport or pusht.
        #[arg(long)]
        env: EnvKind,
        /// Number of trajectories.
        #[arg(long)]
        episodes: usize,
        /// Actions per trajectory.
        #[arg(long)]
        steps: usize,
        /// Base seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Frame side in pixels.
        #[arg(long, default_value_t = 64)]
        image_size: usize,
        /// Fraction of trajectories steered through Wall's door (wall only; 0: all random walks).
        #[arg(long, default_value_t = 0.0)]
        cross_rate: f32,
        /// Who acts: random (every env's exploration) or expert (pusht only: a scripted, noisy
        /// pusher that keeps the block moving).
        #[arg(long, value_enum, default_value_t = Policy::Random)]
        policy: Policy,
        /// Output path (.safetensors).
        #[arg(long)]
        out: PathBuf,
    },
    /// Ground-truth shortest-path distance map from a goal, on the env's fine grid of free cells.
    Geodesic {
        /// wall, umaze, medium, teleport or pusht.
        #[arg(long)]
        env: EnvKind,
        /// Goal position "X,Y" in world units.
        #[arg(long, conflicts_with = "goal_seed", allow_hyphen_values = true)]
        goal: Option<String>,
        /// Draw a random free goal from this seed instead.
        #[arg(long)]
        goal_seed: Option<u64>,
        /// Seed of the reset that fixes the rest of the scene (door, block).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// 4 or 8.
        #[arg(long, default_value_t = 8)]
        neighbors: u32,
        /// Print JSON (the only output format; accepted for clarity in scripts).
        #[arg(long)]
        json: bool,
    },
    /// Train a world model (λ > 0: straightened; λ = 0: its unstraightened twin).
    Train {
        /// wall, umaze, medium, teleport or pusht.
        #[arg(long)]
        env: EnvKind,
        /// Latent kind: global (one vector per frame) or spatial (an 8 × 8 × 8 token grid with
        /// an aggregation head; see `Config::spatial`).
        #[arg(long, default_value = "global")]
        latent: LatentKind,
        /// Curvature weight λ.
        #[arg(long)]
        lambda: f32,
        /// Curvature variant: agg, patch, mean or flatten (default: agg for spatial latents,
        /// flatten for global ones). With global latents (one token per frame) patch, mean and
        /// flatten are the same cosine; agg needs spatial latents.
        #[arg(long)]
        curv: Option<CurvKind>,
        /// Total epochs (an epoch draws --windows random windows from every training episode).
        #[arg(long, default_value_t = 20)]
        epochs: usize,
        /// Seed of initialisation and sampling.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Dataset from gen-data.
        #[arg(long)]
        data: PathBuf,
        /// Output weights file.
        #[arg(long)]
        out: PathBuf,
        /// Continue from this checkpoint (same dataset).
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Start from a finished weights file (trained on --data) and run only the
        /// predictor-only phase (--predictor-epochs); the file's own training options are kept.
        #[arg(long, conflicts_with = "resume")]
        from_weights: Option<PathBuf>,
        /// Where to write the per-epoch checkpoint (default: runs/<out stem>.ckpt).
        #[arg(long)]
        checkpoint: Option<PathBuf>,
        /// Samples per batch.
        #[arg(long, default_value_t = 32)]
        batch: usize,
        /// Random windows per training episode per epoch.
        #[arg(long, default_value_t = 4)]
        windows: usize,
        /// Weight of the variance (anti-collapse) hinge.
        #[arg(long, default_value_t = 1.0)]
        var_weight: f32,
        /// Per-dimension latent std below which the hinge acts.
        #[arg(long, default_value_t = 1.0)]
        var_target: f32,
        /// What the variance hinge measures: per-dim (each dimension's std), total (their
        /// root mean square) or temporal (the same, of deviations from each window's mean).
        #[arg(long, default_value = "per-dim")]
        var_kind: straightedge::train::VarKind,
        /// Residual predictor: it outputs the latent's change (see `Config::residual`).
        #[arg(long)]
        residual: bool,
        /// Learning-rate schedule: constant, or cosine (5 % linear warm-up, then a cosine decay
        /// to zero over the run; the run's --epochs is then fixed).
        #[arg(long, default_value = "constant")]
        lr_schedule: straightedge::train::LrSchedule,
        /// Curvature warm-up as a fraction F of the run: λ = 0 for the first F/2 of the steps,
        /// then a linear ramp to --lambda at F (0 = none; the run's --epochs is then fixed).
        #[arg(long, default_value_t = 0.0)]
        curv_warmup: f32,
        /// Weight of the autoregressive rollout loss (not in the paper; 0 = teacher forcing
        /// only): from each window's first latent the predictor rolls out 3 steps on its own
        /// predictions, as a planner does, against the stop-gradient targets.
        #[arg(long, default_value_t = 0.0)]
        rollout_weight: f32,
        /// Weight of the inverse-dynamics loss (not in the paper; 0 = none): a training-only head
        /// predicts each action chunk from the latents before and after it, so the encoder must
        /// encode what the actions move.
        #[arg(long, default_value_t = 0.0)]
        idm_weight: f32,
        /// Rollout-loss warm-up, a fraction of the run shaped like --curv-warmup (0 = none).
        #[arg(long, default_value_t = 0.0)]
        rollout_warmup: f32,
        /// Epochs of a predictor-only phase after the joint ones (0 = none, as the paper): the
        /// encoder frozen, every training frame encoded once, the action encoder and predictor
        /// trained on every window (teacher forcing plus the rollout loss at its full weight),
        /// with their own cosine decay.
        #[arg(long, default_value_t = 0)]
        predictor_epochs: usize,
        /// Windows per batch in the predictor-only phase.
        #[arg(long, default_value_t = 256)]
        predictor_batch: usize,
        /// Random windows per training episode in each predictor-only epoch (0 = every one).
        #[arg(long, default_value_t = 0)]
        predictor_windows: usize,
        /// Encoder learning rate.
        #[arg(long, default_value_t = 3e-4)]
        lr_encoder: f64,
        /// Predictor and action-encoder learning rate.
        #[arg(long, default_value_t = 5e-4)]
        lr_predictor: f64,
        /// Decoder learning rate.
        #[arg(long, default_value_t = 3e-4)]
        lr_decoder: f64,
        /// Store the weights in f32 instead of f16.
        #[arg(long)]
        f32: bool,
        /// A named training regime that sets the loss weights and learning rates (its values
        /// replace --var-weight, --var-target, --lr-*, --lr-schedule, the warm-ups, the rollout,
        /// inverse-dynamics and predictor-only options): `paper`, the paper's own (see
        /// `TrainOptions::paper`), or `paper-hinge`, the same with a trainable encoder and the
        /// variance hinge (`TrainOptions::paper_hinge`). Without it, the flags apply.
        #[arg(long)]
        recipe: Option<Recipe>,
    },
    /// Cosine similarity of successive latent velocities on held-out trajectories (Fig. 5).
    Curvature {
        /// wall, umaze, medium, teleport or pusht.
        #[arg(long)]
        env: EnvKind,
        /// Weights file.
        #[arg(long)]
        model: PathBuf,
        /// Seed of the held-out trajectories (salted, so they never coincide with gen-data's).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Number of trajectories.
        #[arg(long, default_value_t = 100)]
        trajectories: usize,
        /// Env steps per trajectory.
        #[arg(long, default_value_t = 50)]
        steps: usize,
        /// Curvature variant measured (default: the one the model was trained with).
        #[arg(long)]
        curv: Option<CurvKind>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Planning success on held-out start/goal pairs (judged by the simulator).
    Eval(cli::EvalArgs),
    /// Latent distance to a goal over every free cell, beside the geodesic distance.
    Heatmap(cli::HeatmapArgs),
    /// Benchmark medians: encode, GD and CEM plans, grid encode, new-goal heatmap.
    Bench(cli::BenchArgs),
    /// Effective condition number of the planning Jacobian at the start of GD, per model.
    Conditioning(cli::ConditioningArgs),
    /// Action-space loss landscape: the first action fixed on a grid, the rest optimised by GD.
    Landscape(cli::LandscapeArgs),
    /// Open-loop rollout error against the simulator's frames, per model step, on held-out
    /// trajectories (relative to "the latent stays put").
    Rollout(cli::RolloutArgs),
    /// Rebuild weights/manifest.json from the weight files in a folder.
    Manifest {
        /// Folder of .safetensors model files.
        #[arg(long, default_value = "weights")]
        dir: PathBuf,
    },
}

fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn quantile(sorted: &[f32], q: f64) -> f32 {
    if sorted.is_empty() {
        return f32::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    let w = (pos - lo as f64) as f32;
    sorted[lo] * (1.0 - w) + sorted[hi] * w
}

fn parse_xy(s: &str) -> Result<[f32; 2]> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        bail!("--goal must be X,Y (two numbers), got '{s}'");
    }
    let n = |p: &str| p.trim().parse::<f32>().with_context(|| format!("'{p}' in --goal is not a number"));
    Ok([n(parts[0])?, n(parts[1])?])
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render { env, seed, state, out, size } => {
            if !(8..=4096).contains(&size) {
                bail!("--size {size} is outside 8..=4096");
            }
            let mut sim = make(env);
            let base = sim.reset(seed);
            if let Some(json) = state {
                let s = state_from_json(sim.as_ref(), &json, Some(&base))?;
                sim.set_state(&s)?;
            }
            let rgba = sim.render(size);
            let img = image::RgbaImage::from_raw(size as u32, size as u32, rgba).context("frame has the wrong size")?;
            img.save_with_format(&out, image::ImageFormat::Png)
                .with_context(|| format!("cannot write {}", out.display()))?;
            eprintln!("wrote {}", out.display());
        }
        Command::GenData { env, episodes, steps, seed, image_size, cross_rate, policy, out } => {
            if policy == Policy::Expert && env != EnvKind::Pusht {
                bail!("--policy expert is for --env pusht only (a scripted pusher); {env} has the random policy only");
            }
            let bar = ProgressBar::new(episodes as u64);
            bar.set_style(
                ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} episodes {elapsed_precise} eta {eta}")?
                    .progress_chars("=> "),
            );
            bar.set_prefix(format!("gen-data {env}"));
            let t0 = std::time::Instant::now();
            let data =
                dataset::generate_with_policy(env, policy, episodes, steps, seed, image_size, cross_rate, |n| {
                    bar.set_position(n as u64)
                })?;
            bar.finish();
            let gen_s = t0.elapsed().as_secs_f64();
            let bytes = data.to_safetensors()?;
            std::fs::write(&out, &bytes).with_context(|| format!("cannot write {}", out.display()))?;
            eprintln!(
                "wrote {} ({} episodes x {} steps, {:.1} MB) in {:.1} s generation + {:.1} s writing",
                out.display(),
                episodes,
                steps,
                bytes.len() as f64 / 1e6,
                gen_s,
                t0.elapsed().as_secs_f64() - gen_s
            );
            eprintln!("{policy} policy: {:.1} episodes/s at {image_size} px", episodes as f64 / gen_s);
            if let Some(f) = data.block_moving_fraction() {
                eprintln!(
                    "the block moves in {:.1} % of the {} env steps (origin > 0.5 px or angle > 0.01 rad)",
                    100.0 * f,
                    episodes * steps
                );
            }
        }
        Command::Geodesic { env, goal, goal_seed, seed, neighbors, json: _ } => {
            let neighbors = Neighbors::from_count(neighbors)?;
            let mut sim = make(env);
            let context = sim.reset(seed);
            let goal = match (goal, goal_seed) {
                (Some(g), _) => parse_xy(&g)?,
                (None, Some(gs)) => {
                    let grid = sim.grid();
                    let mut r = rng::rng(gs);
                    loop {
                        let x = rng::uniform(&mut r, grid.x0, grid.x0 + grid.cell * grid.width as f32);
                        let y = rng::uniform(&mut r, grid.y0, grid.y0 + grid.cell * grid.height as f32);
                        let centre = grid.cell_of(x, y).map(|(i, j)| grid.center(i, j));
                        if let Some([cx, cy]) = centre.filter(|c| sim.is_free(&context, c[0], c[1])) {
                            break [cx, cy];
                        }
                    }
                }
                (None, None) => bail!("give --goal X,Y or --goal-seed S"),
            };
            let map = distance_map(sim.as_ref(), &context, goal, neighbors)?;
            let rows: Vec<&[Option<f32>]> = map.distances.chunks(map.grid.width).collect();
            let out = serde_json::json!({
                "env": env.name(),
                "goal": map.goal,
                "neighbors": map.neighbors,
                "grid": {"width": map.grid.width, "height": map.grid.height, "x0": map.grid.x0, "y0": map.grid.y0},
                "cell_size": map.grid.cell,
                "distances": rows,
            });
            println!("{}", serde_json::to_string(&out)?);
        }
        Command::Train {
            env,
            latent,
            lambda,
            curv,
            epochs,
            seed,
            data,
            out,
            resume,
            from_weights,
            checkpoint,
            batch,
            windows,
            var_weight,
            var_target,
            var_kind,
            residual,
            lr_schedule,
            curv_warmup,
            rollout_weight,
            idm_weight,
            rollout_warmup,
            predictor_epochs,
            predictor_batch,
            predictor_windows,
            lr_encoder,
            lr_predictor,
            lr_decoder,
            f32,
            recipe,
        } => {
            let base = match latent {
                LatentKind::Global => straightedge::model::Config::global(env),
                LatentKind::Spatial => straightedge::model::Config::spatial(env),
            };
            let curv = curv.unwrap_or(base.curv);
            if curv == CurvKind::Agg && latent == LatentKind::Global {
                bail!("--curv agg needs spatial latents (a learned head over tokens); use flatten with global latents");
            }
            if !(lambda.is_finite() && lambda >= 0.0) {
                bail!("--lambda must be a finite number >= 0, got {lambda}");
            }
            let bytes = std::fs::read(&data).with_context(|| format!("cannot read {}", data.display()))?;
            let dataset = dataset::Dataset::from_safetensors(&bytes)?;
            drop(bytes);
            if dataset.env != env {
                bail!("{} holds {} data, not {env}", data.display(), dataset.env);
            }
            let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "model".into());
            let ckpt_path = checkpoint.unwrap_or_else(|| PathBuf::from("runs").join(format!("{stem}.ckpt")));
            let log_path = ckpt_path.with_extension("jsonl");
            let mut trainer = match (&resume, &from_weights) {
                (None, Some(path)) => {
                    if predictor_epochs == 0 {
                        bail!("--from-weights runs only a predictor-only phase: give --predictor-epochs N");
                    }
                    let b = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
                    let t = Trainer::from_weights(
                        &b,
                        &dataset,
                        predictor_epochs,
                        predictor_batch,
                        predictor_windows,
                        rollout_weight,
                    )
                    .with_context(|| path.display().to_string())?;
                    eprintln!(
                        "{}: joint phase of {} epochs done; {predictor_epochs} predictor-only epochs follow",
                        path.display(),
                        t.epoch
                    );
                    t
                }
                (Some(path), _) => {
                    let b = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
                    let t = Trainer::resume(&b, &dataset)?;
                    eprintln!("resumed {} at epoch {} (step {})", path.display(), t.epoch, t.steps);
                    t
                }
                (None, None) if let Some(recipe) = recipe => {
                    let cfg = straightedge::model::Config { residual, curv, ..base };
                    Trainer::new(cfg, &dataset, recipe.options(lambda, epochs, windows, seed))?
                }
                (None, None) => {
                    let options = TrainOptions {
                        lambda,
                        var_weight,
                        var_target,
                        var_kind,
                        epochs,
                        batch,
                        windows,
                        seed,
                        lr: LearningRates {
                            encoder: lr_encoder,
                            action_encoder: lr_predictor,
                            predictor: lr_predictor,
                            decoder: lr_decoder,
                        },
                        schedule: lr_schedule,
                        curv_warmup,
                        rollout: rollout_weight,
                        rollout_warmup,
                        predictor_epochs,
                        predictor_batch,
                        predictor_windows,
                        idm: idm_weight,
                    };
                    let cfg = straightedge::model::Config { residual, curv, ..base };
                    Trainer::new(cfg, &dataset, options)?
                }
            };
            let fixed_length = trainer.options.schedule != straightedge::train::LrSchedule::Constant
                || trainer.options.curv_warmup > 0.0
                || trainer.options.rollout_warmup > 0.0
                || trainer.options.predictor_epochs > 0;
            if from_weights.is_none() && fixed_length && trainer.options.epochs != epochs {
                bail!(
                    "this run's learning-rate schedule or warm-ups were laid out over {} epochs; resume it with --epochs {} (a constant-rate run without warm-ups can be extended)",
                    trainer.options.epochs,
                    trainer.options.epochs
                );
            }
            if from_weights.is_none() {
                trainer.options.epochs = epochs;
            }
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
                write_atomic(&ckpt_path, &trainer.checkpoint()?)?;
                let mut all = trainer.logs.iter().map(serde_json::to_string).collect::<Result<Vec<_>, _>>()?.join("\n");
                all.push('\n');
                write_atomic(&log_path, all.as_bytes())?;
            }
            bar.finish_and_clear();
            let last = trainer.logs.last().context("no epoch was trained")?.clone();
            let summary = serde_json::json!({
                "latent": trainer.model.cfg.latent.name(),
                "variant": if trainer.options.lambda > 0.0 { "straight" } else { "plain" },
                "lambda": trainer.options.lambda,
                "curv": trainer.model.cfg.curv.name(),
                "dataset": DatasetInfo { seed: dataset.seed, episodes: dataset.episodes, steps: dataset.steps, cross_rate: dataset.cross_rate },
                "train_seconds": last.seconds,
                "epochs": trainer.epoch,
                "val_pred_loss": last.val_pred,
                "val_cosine": last.val_cos,
                "latent_std": last.latent_std,
                "val_stay_loss": last.val_stay,
                "val_roll_loss": last.val_roll,
                "val_roll_stay_loss": last.val_roll_stay,
                "options": trainer.options,
            });
            let dtype = if f32 { candle_core::DType::F32 } else { candle_core::DType::F16 };
            let bytes = trainer.export(dtype, &summary)?;
            write_atomic(&out, &bytes)?;
            eprintln!("wrote {} ({} bytes)", out.display(), bytes.len());
            println!("{summary}");
        }
        Command::Curvature { env, model, seed, trajectories, steps, curv, json: _ } => {
            let bytes = std::fs::read(&model).with_context(|| format!("cannot read {}", model.display()))?;
            let wm = weights::load(&bytes, Some(env))?;
            let mut sim = make(env);
            let states = curvature::held_out_trajectories(sim.as_mut(), seed, trajectories, steps)?;
            let curv = curv.unwrap_or(wm.cfg.curv);
            if curv == CurvKind::Agg && wm.cfg.agg_dim == 0 {
                bail!("--curv agg: {} has global latents and no aggregation head", model.display());
            }
            // Mean, quartiles and count of a set of cosines.
            let summary = |mut c: Vec<f32>| {
                c.sort_by(f32::total_cmp);
                serde_json::json!({
                    "mean": c.iter().sum::<f32>() / c.len().max(1) as f32,
                    "q25": quantile(&c, 0.25),
                    "median": quantile(&c, 0.5),
                    "q75": quantile(&c, 0.75),
                    "pairs": c.len(),
                })
            };
            let mut out = summary(curvature::trajectory_cosines(&wm, sim.as_ref(), &states, curv)?);
            out["env"] = env.name().into();
            out["model"] = model.display().to_string().into();
            out["curv"] = curv.name().into();
            out["trajectories"] = trajectories.into();
            // The same statistic on the true pose of the same frames (EnvKind::pose): what an
            // isometric linear map of the pose would score.
            out["pose"] = summary(curvature::pose_cosines(env, &states, wm.cfg.frameskip)?);
            println!("{out}");
        }
        Command::Eval(a) => cli::run_eval(a)?,
        Command::Heatmap(a) => cli::run_heatmap(a, parse_xy)?,
        Command::Bench(a) => cli::run_bench(a)?,
        Command::Conditioning(a) => cli::run_conditioning(a)?,
        Command::Landscape(a) => cli::run_landscape(a)?,
        Command::Rollout(a) => cli::run_rollout(a)?,
        Command::Manifest { dir } => {
            let mut models = Vec::new();
            let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
                .with_context(|| format!("cannot read {}", dir.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
                .collect();
            files.sort();
            for path in files {
                let bytes = std::fs::read(&path)?;
                let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                let cfg = weights::read_config(&bytes, None).with_context(|| name.clone())?;
                let training: serde_json::Value = serde_json::from_str(
                    &weights::metadata_entry(&bytes, "training")?
                        .with_context(|| format!("{name} has no training summary"))?,
                )?;
                let get =
                    |k: &str| training.get(k).cloned().with_context(|| format!("{name}: training summary has no {k}"));
                models.push(ManifestEntry {
                    file: name.clone(),
                    env: cfg.env,
                    latent: serde_json::from_value(get("latent")?)?,
                    variant: serde_json::from_value(get("variant")?)?,
                    lambda: serde_json::from_value(get("lambda")?)?,
                    config: cfg,
                    dataset: serde_json::from_value(get("dataset")?)?,
                    train_seconds: serde_json::from_value(get("train_seconds")?)?,
                    epochs: serde_json::from_value(get("epochs")?)?,
                    val_pred_loss: serde_json::from_value(get("val_pred_loss")?)?,
                    val_cosine: serde_json::from_value(get("val_cosine")?)?,
                    latent_std: serde_json::from_value(get("latent_std")?)?,
                    sha256: weights::sha256_hex(&bytes),
                    bytes: bytes.len(),
                });
            }
            let path = dir.join("manifest.json");
            let mut text = serde_json::to_string_pretty(&Manifest { models })?;
            text.push('\n');
            write_atomic(&path, text.as_bytes())?;
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// Sizes candle's CPU thread pool. candle 0.11.1 splits its matmuls over `RAYON_NUM_THREADS`
/// threads, or else one per physical core; `CANDLE_NUM_THREADS` sizes only the pool of its
/// quantized ARM kernels. `CANDLE_NUM_THREADS`, which our scripts and README set, is passed on as
/// `RAYON_NUM_THREADS` unless that is set; `bench` measures on one thread unless either is set
/// (its targets are one-thread figures). With `CANDLE_NUM_THREADS=1` alone, perf showed gemm
/// still running on two pool threads beside the main one, and encoding PushT's grid took
/// 1.4–1.8 s against 1.1 s on one thread.
///
/// A value that is not a whole number of threads ≥ 1 is an error: rayon and candle would ignore
/// it and silently use a thread per core.
fn set_threads(cli: &Cli) -> anyhow::Result<()> {
    for var in ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"] {
        if let Some(v) = std::env::var_os(var) {
            let ok = v.to_str().and_then(|s| s.trim().parse::<usize>().ok()).is_some_and(|n| n >= 1);
            anyhow::ensure!(ok, "{var} must be a whole number of threads, at least 1 (got {v:?})");
        }
    }
    if std::env::var_os("RAYON_NUM_THREADS").is_some() {
        return Ok(());
    }
    let n = match std::env::var("CANDLE_NUM_THREADS") {
        Ok(n) => n.trim().to_string(),
        Err(_) if matches!(cli.command, Command::Bench(_)) => "1".into(),
        Err(_) => return Ok(()),
    };
    // Before any thread exists: nothing else reads the environment concurrently.
    std::env::set_var("RAYON_NUM_THREADS", n);
    Ok(())
}

/// Keeps freed memory in the process (glibc only). candle allocates a fresh buffer for every
/// op's output; glibc hands blocks above its mmap threshold back to the kernel when they are
/// freed and trims the heap's top, so the next step faults the same pages in and zeroes them
/// again. perf on a Wall training put a fifth of the samples in the kernel, mostly
/// page faults, page clearing and unmapping; one epoch alone took 36–40 s, 10.9–11.8 s of it
/// system time. With the thresholds set through `GLIBC_TUNABLES` instead (top pad 256 MiB) it took
/// 28–30 s (2.4–2.7 s system), and with this call 32.7 s (3.4 s system, one run), with the same
/// losses and the same peak memory (2.36 GB). A `GLIBC_TUNABLES` that sets malloc tunables is
/// left to decide.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        if std::env::var("GLIBC_TUNABLES").is_ok_and(|t| t.contains("glibc.malloc.")) {
            return;
        }
        // SAFETY: mallopt only sets allocator parameters; it is called before any other thread
        // exists. Blocks above 32 MiB still come from mmap.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX);
            libc::mallopt(libc::M_TOP_PAD, 64 << 20);
        }
    }
}

fn main() -> ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    match set_threads(&cli).and_then(|()| run(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
