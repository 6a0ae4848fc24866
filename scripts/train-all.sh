#!/usr/bin/env bash
# Regenerates the shipped weights: for each environment, generates the dataset (if missing) and
# trains the straightened model and its unstraightened twin (same data, seed, architecture and
# budget; only λ differs), resuming from runs/*.ckpt after an interruption, then rebuilds
# weights/manifest.json. Usage: scripts/train-all.sh [ENV ...]   (default: all five)
# The training regime is `train --recipe earlier` (`TrainOptions::earlier`: each env's recipe
# before the paper's, and why each addition is there: inverse dynamics for Wall, a cosine rate and
# a curvature warm-up for Medium, a variance-hinge target of 0.5 for Medium and Teleport); the
# SPEC table below holds what the recipe does not: each env's data, the joint phase's length and
# the predictor-only phase. docs/findings/previous-recipe.md has the models it made.
# λ = 1 for the straightened models: on the validation split of Wall it straightened within a few
# hundred steps where the paper's 0.1 barely moved. Residual predictors (ẑ_{t+1} =
# z_t + f): at this budget an absolute predictor's error was as large as the latent's motion
# (docs/findings/residual-predictor.md).
# UMaze and Teleport train 16 epochs (19.3–20.5 minutes each with the straight and plain runs side
# by side), Medium 14 (18 fit the budget with one candle thread each, but did not plan
# better on the validation pairs: docs/findings/training-length.md); Wall 20 (then 8
# predictor-only: docs/findings/wall-predictor-training.md) and PushT 36 (its
# models see the pusher's proprio beside the frame, `Config::global`; 16.5 minutes side by side,
# then one predictor-only epoch of 15 windows per episode: 19.0–19.5 minutes in all).
# VARIANTS=straight (or plain) trains one variant only, so the two can run at once on the two
# cores. LATENT=spatial trains the spatial pair (<env>-spatial-*: an 8 × 8 × 8 token grid, the agg
# curvature variant; same data, epochs and λ as the global pair). Run it in the background; rerun
# to resume. A retrain with FORCE=1 resumes whatever runs/<name>* holds: `train` refuses a
# checkpoint or joint-phase file made on other data (its action statistics differ), but one from
# the same data resumes, finished or not, so move runs/<name>* aside to start afresh.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
cargo build --release --features cli
BIN="$ROOT/target/release/straightedge"
# One candle thread per training (the CLI passes CANDLE_NUM_THREADS on to candle as
# RAYON_NUM_THREADS, the variable candle 0.11.1 reads; without that, candle splits every matmul
# over a thread per physical core). Two 3-epoch UMaze trainings
# side by side took 11.2–11.3 s each on one thread, 14.0–14.7 s on candle's default, with
# identical losses (docs/performance.md).
export CANDLE_NUM_THREADS="${CANDLE_NUM_THREADS:-1}"
mkdir -p data runs weights

# env: episodes steps data-seed cross epochs windows pred-epochs pred-windows
# cross: the fraction of trajectories steered through Wall's door (`gen-data --cross-rate`; in the
# data file's name when not 0). Random walks of 50 steps cross in about 1 of 10; the shipped Wall
# pair trains on 0.6, PLDM's Two-Rooms rate: on validation pairs cut from walks through the door it
# planned better than the pair trained on 0 (docs/findings/wall-crossing-pairs.md).
# epochs, windows: the joint phase's length (an epoch draws `windows` random windows per episode).
# pred-epochs: 0, or a predictor-only phase after the joint one
# (docs/findings/predictor-only-phase-and-rollout-loss.md): that many epochs of pred-windows
# random windows per episode (0: every window) on the frozen encoder's latents, with the rollout
# loss at weight 1, run as `train --from-weights` on the joint phase's file (as the shipped models
# were made). Medium's phase is two epochs of every window, affordable since the training
# convolutions' patch gather became one op (docs/performance.md). Wall trains 20 joint epochs
# instead of 30 and 8 predictor-only epochs instead of 2 (the joint phase's validation loss is
# flat after about 14 epochs; the predictor's was still falling): on 200 validation pairs the
# straightened model's open-loop GD rose from 18.0 to 26.5 % in about the same time
# (docs/findings/wall-predictor-training.md).
declare -A SPEC=(
  [wall]="1920 50 0 0.6 20 2 8 0"
  [umaze]="2000 100 0 0 16 2 0 0"
  [medium]="4000 100 0 0 14 1 2 0"
  [teleport]="2000 100 0 0 16 2 1 30"
  [pusht]="3000 100 0 0 36 1 1 15"
)

for env in "${@:-wall umaze medium teleport pusht}"; do
  for e in $env; do
    read -r episodes steps dseed cross epochs windows pepochs pwindows <<<"${SPEC[$e]}"
    data="data/$e-$episodes.safetensors"
    [ "$cross" != 0 ] && data="data/$e-$episodes-cross$(awk "BEGIN { print $cross * 100 }").safetensors"
    if [ ! -f "$data" ]; then
      "$BIN" gen-data --env "$e" --episodes "$episodes" --steps "$steps" --seed "$dseed" --cross-rate "$cross" --out "$data"
    fi
    for variant in ${VARIANTS:-straight plain}; do
      latent="${LATENT:-global}"
      name="$e-$latent-$variant"
      l=1; [ "$variant" = plain ] && l=0
      if [ -f "weights/$name.safetensors" ] && [ -z "${FORCE:-}" ]; then
        echo "weights/$name.safetensors exists (FORCE=1 to retrain)"; continue
      fi
      resume=(); [ -f "runs/$name.ckpt" ] && resume=(--resume "runs/$name.ckpt")
      joint="weights/$name.safetensors"; [ "$pepochs" != 0 ] && joint="runs/$name-joint.safetensors"
      if [ ! -f "$joint" ] || [ "$pepochs" = 0 ]; then
        "$BIN" train --env "$e" --latent "$latent" --recipe earlier --lambda "$l" --epochs "$epochs" --windows "$windows" \
          --seed 0 --residual --data "$data" --out "$joint" --checkpoint "runs/$name.ckpt" "${resume[@]}"
      fi
      if [ "$pepochs" != 0 ]; then
        from=(--from-weights "$joint"); [ -f "runs/$name-pred.ckpt" ] && from=(--resume "runs/$name-pred.ckpt")
        "$BIN" train --env "$e" --lambda "$l" --epochs "$epochs" --data "$data" "${from[@]}" --predictor-epochs "$pepochs" \
          --predictor-windows "$pwindows" --rollout-weight 1 --out "weights/$name.safetensors" --checkpoint "runs/$name-pred.ckpt"
      fi
      "$BIN" manifest --dir weights
    done
  done
done
