#!/usr/bin/env bash
# The test command: set-up, formatting, lints, then every test of the workspace (debug build).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# The system tests run the node binaries as processes; `cargo test` builds only test harnesses
# for packages without integration tests, so build the binaries first.
# The nodes' Zenoh build (ros2-client's Zenoh backend) goes to target/debug/zenoh for its system
# test; then the default (RustDDS) binaries are linked again.
cargo build --locked -p world_node -p target_sim_node -p uav_node \
  --features world_node/zenoh,target_sim_node/zenoh,uav_node/zenoh
mkdir -p target/debug/zenoh
cp target/debug/world_node target/debug/target_sim_node target/debug/uav_node target/debug/zenoh/
cargo build --workspace --locked
cargo test --workspace --locked
