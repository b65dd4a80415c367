#!/usr/bin/env bash
# The test command: set-up, formatting, lints, then every test of the workspace (debug build).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# The system tests run the node binaries as processes; `cargo test` builds only test harnesses
# for packages without integration tests, so build the binaries first.
cargo build --workspace --locked
cargo test --workspace --locked
