#!/usr/bin/env bash
# Every test: the style gates (cargo fmt --check; clippy and cargo doc -D warnings, native and wasm), native
# cargo test (core and CLI), the core tests in wasm under Node (wasm-pack test --node), the type gate (tsc --checkJs over www/, after the package build whose declarations it reads), and the
# end-to-end tests in tests/ (Node over the nodejs package, headless Chromium over the page). Installs whatever is missing first. Each stage
# reports its time, so a CI log shows where the 90 minutes go.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"
start=$(date +%s)
mark=$start
stage_done() {
  local now; now=$(date +%s)
  say "$1 took $(( now - mark )) s"
  mark=$now
}
setup_style
setup_wasm
setup_browser
stage_done "set-up"
cd "$ROOT"
say "style gates (cargo fmt --check, clippy -D warnings and cargo doc -D warnings, native and wasm; tsc --checkJs over www/)"
cargo fmt --all --check
cargo clippy --workspace --all-targets --features cli -- -D warnings
cargo clippy --workspace --target wasm32-unknown-unknown --lib --tests -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --features cli
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --target wasm32-unknown-unknown
stage_done "style gates"
say "native tests (cargo test)"
cargo test --workspace --features cli
stage_done "native tests"
say "wasm tests (wasm-pack test --node)"
wasm-pack test --node crate
stage_done "wasm tests"
build_packages
stage_done "package builds"
say "type gate (tsc --checkJs --noEmit over www/, against the package's declarations)"
tests/node_modules/.bin/tsc -p www/tsconfig.json
stage_done "type gate"
say "end-to-end tests (node --test tests/)"
node --test --test-concurrency=1 --test-timeout=600000 tests/
stage_done "end-to-end tests"
say "all tests passed in $(( $(date +%s) - start )) s"
