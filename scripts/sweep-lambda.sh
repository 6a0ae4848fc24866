#!/usr/bin/env bash
# Chooses λ as the paper did: trains one straightened model per λ (the shipped recipe,
# `train --recipe paper-hinge`, at the given budget) and ranks them by MPC success on the
# validation pairs (paper pairs of validation seeds 0 and 1, 50 each: never the reported
# evaluation seeds). Open-loop validation success and the validation cosine are printed beside.
# Each run resumes from its checkpoint (runs/sweep-ENV-lLAMBDA.ckpt), so a rerun continues.
#
# Usage: scripts/sweep-lambda.sh ENV EPOCHS WINDOWS LAMBDA [LAMBDA ...]
#   e.g. scripts/sweep-lambda.sh umaze 8 2 0.01 0.1 1
#   TRAIN_ONLY=1 trains without evaluating (to queue trainings on one core and evaluate later).
# The table goes to stdout and to runs/sweep-ENV.md.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
env=$1 epochs=$2 windows=$3
shift 3
# STRAIGHTEDGE_BIN: a built binary to train and evaluate with (passed on to train-paper.sh).
BIN="${STRAIGHTEDGE_BIN:-$ROOT/target/release/straightedge}"
for lambda in "$@"; do
  RECIPE=paper-hinge "$ROOT/scripts/train-paper.sh" "$env" "$lambda" "$epochs" "$windows" "sweep-$env-l$lambda" \
    > "runs/sweep-$env-l$lambda.log" 2>&1
done
[ -n "${TRAIN_ONLY:-}" ] && exit 0
table="runs/sweep-$env.md"
{
  echo "| λ | val MPC % | val open-loop % | val cosine |"
  echo "|---|---|---|---|"
  for lambda in "$@"; do
    model="runs/sweep-$env-l$lambda.safetensors"
    rate() { STRAIGHTEDGE_BIN="$BIN" "$ROOT/scripts/val-success.sh" "$env" "$model" "$1"; }
    cos=$(python3 -c 'import json,sys; print("%.3f" % json.loads(open(sys.argv[1]).read().splitlines()[-1])["val_cos"])' "runs/sweep-$env-l$lambda.jsonl")
    echo "| $lambda | $(rate mpc) | $(rate open-loop) | $cos |"
  done
} | tee "$table"
