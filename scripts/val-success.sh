#!/usr/bin/env bash
# Success % of one model on the validation pairs that choose λ and run lengths (paper pairs of
# validation seeds 0 and 1, 50 each: never the reported evaluation seeds), GD at the paper's
# settings, on one candle thread, nice'd. Used by scripts/sweep-lambda.sh and sweep-length.sh.
#
# Usage: scripts/val-success.sh ENV MODEL.safetensors MODE   (MODE: mpc or open-loop)
#   STRAIGHTEDGE_BIN: the binary (default target/release/straightedge).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="${STRAIGHTEDGE_BIN:-$ROOT/target/release/straightedge}"
CANDLE_NUM_THREADS=1 nice -n 10 "$BIN" eval --env "$1" --models "$2" --mode "$3" --validation --seeds 0,1 --episodes 50 --json |
  python3 -c 'import json,sys; print("%.1f" % (100 * json.load(sys.stdin)["results"][0]["success_mean"]))'
