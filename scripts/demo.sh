#!/usr/bin/env bash
# The demo: installs what is missing, builds the wasm package into www/pkg, and serves www/ on
# 127.0.0.1 (PORT, default 8080). Ctrl-C stops the server.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
setup_wasm
say "building the web package (www/pkg)"
wasm-pack build "$ROOT/crate" --release --target web --out-dir "$ROOT/www/pkg" --out-name straightedge --no-pack
PORT="${PORT:-8080}"
say "serving www/ at http://127.0.0.1:$PORT/"
echo "Straightedge demo: http://127.0.0.1:$PORT/"
exec python3 "$ROOT/scripts/serve.py" "$PORT" "$ROOT/www"
