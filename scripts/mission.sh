#!/usr/bin/env bash
# The main job: a 5-UAV distributed mission at the paper's defaults with the shipped policy,
# executed greedily (its decision rule chosen on validation seeds; `--exec sample` overrides).
# world_node, target_sim_node and 5 uav_node processes talk DDS inside a private network
# namespace (needs root for `ip netns`); prints the metrics and where the logs and report are.
# Usage: scripts/mission.sh [launch_scripts/mission.sh options] [-- world_node options]
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" == -h || "${1:-}" == --help ]]; then
  sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'
  echo; echo "launch_scripts/mission.sh options:"; exec launch_scripts/mission.sh --help
fi
scripts/setup.sh
echo "mission: building the release node binaries (about 5 minutes the first time, seconds after)" >&2
cargo build --release --locked -p world_node -p target_sim_node -p uav_node
exec launch_scripts/mission.sh --bin-dir target/release --exec greedy "$@"
