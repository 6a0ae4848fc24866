#!/usr/bin/env bash
# Two models (a straightened run and its twin) on the same 250 validation pairs (paper pairs of
# validation seeds 0–4, 50 each: never the reported evaluation seeds), GD at the paper's
# settings, open loop then MPC: each one's success with its 95 % (Wilson) interval, and the
# paired one-sided McNemar p either way. On one candle thread, nice'd.
#
# Usage: scripts/val-paired.sh ENV A.safetensors B.safetensors [MODE ...]   (default: open-loop mpc)
#   STRAIGHTEDGE_BIN: the binary (default target/release/straightedge).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${STRAIGHTEDGE_BIN:-$ROOT/target/release/straightedge}"
env=$1 a=$2 b=$3
shift 3
modes=("$@")
[ ${#modes[@]} -gt 0 ] || modes=(open-loop mpc)
for mode in "${modes[@]}"; do
  echo "== $env $mode"
  CANDLE_NUM_THREADS=1 nice -n 5 "$BIN" eval --env "$env" --models "$a,$b" --mode "$mode" --validation \
    --seeds 0,1,2,3,4 --episodes 50 2>/dev/null
done
