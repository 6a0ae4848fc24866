#!/usr/bin/env bash
# Trains world models with the paper's own regime (`train --recipe paper`: stop-gradient alone, no
# variance hinge, global encoder lr 1e-6, predictor / action / proprio encoders 5e-4, decoder 3e-4,
# batch 32; every env's model sees the agent's proprio) on the env's paper data (`gen-data --paper`:
# random-policy episodes, the mazes' starting with a random velocity; PushT's scripted noisy
# expert). Resumes from runs/<name>.ckpt; rerun to continue.
#
# Usage: [RECIPE=paper-hinge] scripts/train-paper.sh ENV LAMBDA EPOCHS WINDOWS OUT_NAME
#   LAMBDA 0 trains the unstraightened twin. An epoch draws WINDOWS random windows per training
#   episode (the paper visits all of them; see docs/model-and-training.md). The output goes to
#   runs/OUT_NAME.safetensors; copy it into weights/ to ship it.
# One candle thread per run, so two runs share the two cores; nice'd so builds keep priority.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
env=$1 lambda=$2 epochs=$3 windows=$4 name=$5 recipe=${RECIPE:-paper}
# STRAIGHTEDGE_BIN: a built binary to use as it is (e.g. a copy kept while the tree changes).
if [ -n "${STRAIGHTEDGE_BIN:-}" ]; then
  BIN=$STRAIGHTEDGE_BIN
else
  BIN="$ROOT/target/release/straightedge"
  cargo build --release --features cli # a no-op when the binary is current; never train with a stale one
fi
export CANDLE_NUM_THREADS="${CANDLE_NUM_THREADS:-1}"
mkdir -p data runs
# The env's paper data (`gen-data --paper`: the crate's dataset::PaperData holds its sizes; PushT's
# 18,500 expert episodes keep their states only, 67 MB against 23 GB of 64 px frames).
# EPISODES=N takes its first N episodes (the shipped PushT models: EPISODES=5000).
data="data/$env-paper${EPISODES:+-$EPISODES}.safetensors"
# Twins started side by side share the data: the first generates it, the other waits on the lock.
exec 9>"$data.lock"
flock 9
if [ ! -f "$data" ]; then
  "$BIN" gen-data --env "$env" --paper ${EPISODES:+--episodes "$EPISODES"} --seed 0 --out "$data.part"
  mv "$data.part" "$data"
fi
flock -u 9
resume=(); [ -f "runs/$name.ckpt" ] && resume=(--resume "runs/$name.ckpt")
exec nice -n 10 "$BIN" train --env "$env" --recipe "$recipe" --lambda "$lambda" --epochs "$epochs" --windows "$windows" --seed 0 \
  --residual --data "$data" --out "runs/$name.safetensors" --checkpoint "runs/$name.ckpt" "${resume[@]}"
