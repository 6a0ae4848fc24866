#!/usr/bin/env bash
# Installs what the demo and the tests need, idempotently: rustfmt and clippy (the test
# command's style gates), the wasm32 target, wasm-pack, the wasm-bindgen CLI matching
# Cargo.lock, and (with --browser) Debian's Chromium and the pinned playwright-core. A second run takes seconds. Sourced by demo.sh and test.sh.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="$HOME/.cargo/bin:$PATH"

WASM_PACK_VERSION=0.15.1

say() { printf '\033[1m[setup]\033[0m %s\n' "$*" >&2; }

setup_style() {
  local have
  have=$(rustup component list --installed)
  for c in rustfmt clippy; do
    if ! grep -q "^$c" <<<"$have"; then
      say "adding the $c component"
      rustup component add "$c"
    fi
  done
}

setup_wasm() {
  if ! rustup target list --installed | grep -qx wasm32-unknown-unknown; then
    say "adding the wasm32-unknown-unknown target"
    rustup target add wasm32-unknown-unknown
  fi
  if ! wasm-pack --version 2>/dev/null | grep -q "$WASM_PACK_VERSION"; then
    say "installing wasm-pack $WASM_PACK_VERSION (about 2 minutes)"
    cargo install wasm-pack --locked --version "$WASM_PACK_VERSION"
  fi
  local wb
  wb=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' "$ROOT/Cargo.lock")
  if [ -z "$wb" ]; then echo "cannot find wasm-bindgen's version in Cargo.lock" >&2; exit 1; fi
  if ! wasm-bindgen --version 2>/dev/null | grep -q " $wb\$"; then
    say "installing wasm-bindgen-cli $wb (about 3 minutes)"
    # Not --locked: one of its locked dependencies is missing from the registry.
    cargo install wasm-bindgen-cli --version "$wb"
  fi
}

setup_browser() {
  if [ ! -x /usr/bin/chromium ]; then
    say "installing Debian's chromium"
    local sudo=""; [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium chromium-driver >/dev/null
  fi
  if [ ! -d "$ROOT/tests/node_modules/playwright-core" ] || [ ! -d "$ROOT/tests/node_modules/typescript" ]; then
    say "installing playwright-core and typescript (npm ci)"
    (cd "$ROOT/tests" && npm ci --no-audit --no-fund --loglevel=error)
  fi
}

# Builds the browser package into www/pkg and the Node package into pkg-node.
build_packages() {
  say "building the web package (www/pkg)"
  wasm-pack build "$ROOT/crate" --release --target web --out-dir "$ROOT/www/pkg" --out-name straightedge --no-pack
  say "building the Node package (pkg-node)"
  wasm-pack build "$ROOT/crate" --release --target nodejs --out-dir "$ROOT/pkg-node" --out-name straightedge
}
