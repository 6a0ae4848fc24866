#!/usr/bin/env bash
# Every test: native cargo test (core and CLI), the same core tests in wasm under Node
# (wasm-pack test --node), and the end-to-end tests in tests/ (Node over the nodejs package,
# headless Chromium over the served page). Installs whatever is missing first.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
setup_wasm
setup_browser
cd "$ROOT"
start=$(date +%s)
say "native tests (cargo test)"
cargo test --workspace --features cli
say "wasm tests (wasm-pack test --node)"
wasm-pack test --node crate
build_packages
say "end-to-end tests (node --test tests/)"
node --test --test-concurrency=1 tests/
say "all tests passed in $(( $(date +%s) - start )) s"
