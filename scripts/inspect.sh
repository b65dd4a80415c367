#!/usr/bin/env bash
# A mission to look at: 5 UAVs with the shipped policy (greedy) in real time at 10 Hz for 10
# minutes, in the network namespace argus-inspect, and an interactive shell inside that
# namespace with the ROS 2 Python stack (rclpy from .venv) and the Argus binaries on PATH, so
# that commands such as `python tests/ros/rclpy_probe.py 5`, `ros2 topic echo /world/score` (on
# a ROS 2 installation) or `argus render ...` can be typed as written. Leaving the shell (exit)
# stops the mission and removes the namespace.
#
#   scripts/inspect.sh [-- world_node options]     e.g. scripts/inspect.sh -- --rate-hz 2
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" == -h || "${1:-}" == --help ]]; then
  sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0
fi
[[ "${1:-}" == -- ]] && shift
root=$(pwd)
ns=argus-inspect
scripts/setup.sh
echo "inspect: building the release binaries (a few minutes the first time)" >&2
cargo build --release --locked -p world_node -p target_sim_node -p uav_node -p argus
out=runs/inspect-$(date +%Y%m%d-%H%M%S)
launch_scripts/mission.sh --netns "$ns" --out "$out" --bin-dir target/release --exec greedy \
  -- --rate-hz 10 --set steps=6000 "$@" &
mission=$!
trap 'kill -TERM "$mission" 2>/dev/null || true; wait "$mission" 2>/dev/null || true' EXIT
until grep -q "the mission starts" "$out/world_node.log" 2>/dev/null; do
  kill -0 "$mission" 2>/dev/null || { echo "inspect: the mission did not start; see $out" >&2; exit 1; }
  sleep 0.2
done
cat >&2 <<MSG
inspect: the mission runs in network namespace $ns (logs and report in $out).
This shell is inside it, with rclpy and the Argus binaries on PATH. Try:
  python tests/ros/rclpy_probe.py 5        # the nodes, their typed topics, /world/score
  tail -f $out/world_node.log             # the world's progress
  ros2 topic echo /world/score             # on a machine with ROS 2 installed
Leave with exit; that stops the mission.
MSG
launch_scripts/netns.sh exec "$ns" env PATH="$root/.venv/bin:$root/target/release:$PATH" \
  PS1="(argus $ns) \w\$ " bash --norc -i || true
