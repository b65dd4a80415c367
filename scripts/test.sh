#!/usr/bin/env bash
# The test command: set-up, formatting, lints, then every test of the workspace (debug build).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
