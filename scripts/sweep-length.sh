#!/usr/bin/env bash
# Trains a straightened model and its twin on from their checkpoints to longer runs, keeping a
# snapshot at each epoch count, and ranks the snapshots by success on the validation pairs (paper
# pairs of validation seeds 0 and 1, 50 each: never the reported evaluation seeds), MPC and open
# loop, with the run's validation prediction loss and cosine beside. The shipped recipe
# (`train --recipe paper-hinge`, as scripts/sweep-lambda.sh trains); a run resumes bit for bit, so
# a snapshot at N epochs is the model a run of N epochs writes.
#
# Usage: scripts/sweep-length.sh ENV LAMBDA FROM_STRAIGHT FROM_PLAIN EPOCHS [EPOCHS ...]
#   e.g. scripts/sweep-length.sh umaze 1 umaze-global-straight umaze-global-plain 30 60
#   FROM_*: runs/<name>.ckpt to start from (the shipped runs' checkpoints); the runs go to
#   runs/ENV-long-straight (NAME=... names it otherwise) and runs/ENV-long-plain, the snapshots to
#   runs/<run>-e<EPOCHS>.safetensors. FROM_PLAIN "-" trains only the straightened model (e.g.
#   NAME=umaze-long-l0.1 scripts/sweep-length.sh umaze 0.1 sweep-umaze-l0.1 - 30).
#   TRAIN_ONLY=1 skips the evaluation.
# The table goes to stdout and to runs/sweep-length-ENV.md.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
env=$1 lambda=$2 from_straight=$3 from_plain=$4
shift 4
runs=()
train() { # NAME LAMBDA FROM EPOCHS...
  local name=$1 lam=$2 from=$3
  shift 3
  [ -f "runs/$name.ckpt" ] || cp "runs/$from.ckpt" "runs/$name.ckpt"
  for e in "$@"; do
    if [ ! -f "runs/$name-e$e.safetensors" ]; then
      RECIPE=paper-hinge "$ROOT/scripts/train-paper.sh" "$env" "$lam" "$e" 2 "$name" >>"runs/$name.log" 2>&1
      cp "runs/$name.safetensors" "runs/$name-e$e.safetensors"
    fi
    runs+=("$name-e$e")
  done
}
train "${NAME:-$env-long-straight}" "$lambda" "$from_straight" "$@"
[ "$from_plain" != "-" ] && train "$env-long-plain" 0 "$from_plain" "$@"
[ -n "${TRAIN_ONLY:-}" ] && exit 0
table="runs/sweep-length-$env.md"
{
  echo "| run | epochs | val MPC % | val open-loop % | val L_pred | val cosine |"
  echo "|---|---|---|---|---|---|"
  for run in "${runs[@]}"; do
    rate() { "$ROOT/scripts/val-success.sh" "$env" "runs/$run.safetensors" "$1"; }
    name=${run%-e*} e=${run##*-e}
    stats=$(python3 -c 'import json,sys
for l in open(sys.argv[1]):
    d = json.loads(l)
    if d["epoch"] == int(sys.argv[2]): print("%.4f | %.3f" % (d["val_pred"], d["val_cos"]))' "runs/$name.jsonl" "$e")
    echo "| $name | $e | $(rate mpc) | $(rate open-loop) | $stats |"
  done
} | tee "$table"
