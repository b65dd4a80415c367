#!/usr/bin/env bash
# A 5-UAV mission at the paper's defaults, evaluated in-process over 50 seeds.
# Usage: scripts/evaluate.sh [policy] [extra `argus eval` flags]
# (default policy: the shipped learned policy, onnx:models/policy.onnx, executed greedily as
# chosen on validation seeds; a later `--exec sample` overrides)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
policy=${1:-onnx:models/policy.onnx}
shift || true
cargo run --release --locked -q -p argus -- eval --policy "$policy" --episodes 50 --exec greedy "$@"
