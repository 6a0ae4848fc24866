#!/usr/bin/env bash
# Trains a world model on the paper's two timescales (issue: a slow, normalised encoder and a
# fully trained predictor), in two runs, each resumable from its checkpoint (rerun to continue):
#   1. the joint phase: BatchNorm after every trunk convolution (`--batch-norm`, folded into the
#      convolutions in the file), the prediction LayerNorm'd (`--pred-out-norm`), the predictor's
#      dropout 0.1, the encoder at LR_ENCODER (default 3e-5), no variance hinge, batch 32,
#      EPOCHS epochs of 2 random windows per training episode → runs/NAME-joint.safetensors;
#   2. the predictor-only phase on the frozen encoder's cached latents: PRED_EPOCHS epochs of
#      every stride-1 window in batches of PRED_BATCH (default 32, the paper's), under a cosine
#      decay → runs/NAME.safetensors (skipped for PRED_EPOCHS 0).
# The env's paper data as scripts/train-paper.sh makes it.
#
# Usage: [LR_ENCODER=3e-5] [PRED_BATCH=32] [BATCH_NORM=1] [OUT_NORM=1] [DROPOUT=0.1] [VAR_WEIGHT=0] [FREEZE_TRUNK=0] \
#          scripts/train-timescales.sh ENV LAMBDA EPOCHS PRED_EPOCHS NAME
#   LAMBDA 0 trains the unstraightened twin. BATCH_NORM=0, OUT_NORM=0 and DROPOUT=0 take the
#   BatchNorm'd trunk, the output LayerNorm and the dropout out of the joint phase, one at a time
#   (docs/findings/two-timescales.md); VAR_WEIGHT puts the variance hinge back at that weight;
#   FREEZE_TRUNK=1 keeps the trunk at its random initialisation (only the encoder's head trains,
#   at LR_ENCODER).
#   STRAIGHTEDGE_BIN: a built binary to use as it is.
# One candle thread per run, nice'd, so two runs share the two cores and builds keep priority.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
env=$1 lambda=$2 epochs=$3 pred_epochs=$4 name=$5
if [ -n "${STRAIGHTEDGE_BIN:-}" ]; then
  BIN=$STRAIGHTEDGE_BIN
else
  BIN="$ROOT/target/release/straightedge"
  cargo build --release --features cli
fi
export CANDLE_NUM_THREADS="${CANDLE_NUM_THREADS:-1}"
mkdir -p data runs
data="data/$env-paper.safetensors"
exec 9>"$data.lock"
flock 9
if [ ! -f "$data" ]; then
  "$BIN" gen-data --env "$env" --paper --seed 0 --out "$data.part"
  mv "$data.part" "$data"
fi
flock -u 9
joint="runs/$name-joint"
if [ ! -f "$joint.safetensors" ]; then
  resume=(); [ -f "$joint.ckpt" ] && resume=(--resume "$joint.ckpt")
  parts=(--dropout "${DROPOUT:-0.1}")
  [ "${BATCH_NORM:-1}" = 1 ] && parts+=(--batch-norm)
  [ "${OUT_NORM:-1}" = 1 ] && parts+=(--pred-out-norm)
  [ "${FREEZE_TRUNK:-0}" = 1 ] && parts+=(--freeze-trunk)
  nice -n 10 "$BIN" train --env "$env" --lambda "$lambda" --epochs "$epochs" --windows 2 --seed 0 --residual \
    "${parts[@]}" --lr-encoder "${LR_ENCODER:-3e-5}" --var-weight "${VAR_WEIGHT:-0}" \
    --data "$data" --out "$joint.safetensors" --checkpoint "$joint.ckpt" "${resume[@]}"
fi
[ "$pred_epochs" -gt 0 ] || exit 0
if [ -f "runs/$name.ckpt" ]; then
  from=(--resume "runs/$name.ckpt")
else
  from=(--from-weights "$joint.safetensors" --predictor-epochs "$pred_epochs" --predictor-batch "${PRED_BATCH:-32}" --predictor-windows 0)
fi
exec nice -n 10 "$BIN" train --env "$env" --lambda "$lambda" --epochs "$epochs" --data "$data" \
  --out "runs/$name.safetensors" --checkpoint "runs/$name.ckpt" "${from[@]}"
