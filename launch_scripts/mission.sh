#!/usr/bin/env bash
# Runs one distributed mission: world_node, target_sim_node and N uav_node processes (one each),
# by default inside a private network namespace so that DDS stays on this machine's loopback.
# Waits for the mission to end, prints its metrics, stops everything and exits 0; exits
# non-zero, naming the failing node, if the mission fails. Per-process logs and the report go
# to the run folder.
#
#   launch_scripts/mission.sh [--uavs N] [--policy P] [--out DIR] [--bin-dir DIR]
#                             [--host-network --interface IP ...] [-- WORLD_NODE_OPTIONS...]
#
#   --uavs N          number of UAV processes (default 5; also sets the mission's `uavs`)
#   --policy P        every UAV's policy: onnx:PATH (default onnx:models/policy.onnx) or a
#                     baseline (random, random-waypoint, a-cmommt, p-cmommt, pamts)
#   --exec MODE       how an ONNX policy picks its move: sample (default, as the spec) or greedy
#   --out DIR         run folder (default runs/mission-<time>): report.json, <node>.log
#   --bin-dir DIR     where the node binaries are (default target/release)
#   --netns NAME      namespace name (default argus-<pid>); it is deleted at the end
#   --host-network    run on the host network instead (real multi-host missions); then name
#                     the interfaces with --interface IP (repeatable)
#   after --           options for world_node: --scenario FILE, --set key=value, --seed S,
#                     --deadline-ms MS, --rate-hz R, ...
#
# Enter the mission's namespace from another shell (e.g. for `ros2 topic echo /world/metrics`
# or a rclpy script): launch_scripts/netns.sh exec NAME COMMAND.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
uavs=5
policy=onnx:models/policy.onnx
exec_mode=sample
out=
bin_dir=target/release
netns=argus-$$
host=0
interfaces=()
world_opts=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --uavs) uavs=$2; shift 2 ;;
    --policy) policy=$2; shift 2 ;;
    --exec) exec_mode=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --bin-dir) bin_dir=$2; shift 2 ;;
    --netns) netns=$2; shift 2 ;;
    --host-network) host=1; shift ;;
    --interface) interfaces+=(--interface "$2"); shift 2 ;;
    --) shift; world_opts=("$@"); break ;;
    *) echo "mission.sh: unknown option $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
[[ "$uavs" =~ ^[0-9]+$ && "$uavs" -ge 1 ]] || { echo "mission.sh: --uavs = $uavs: must be an integer >= 1" >&2; exit 2; }
if [[ $host == 1 && ${#interfaces[@]} -eq 0 ]]; then
  echo "mission.sh: --host-network needs the interfaces named with --interface IP" >&2; exit 2
fi
for b in world_node target_sim_node uav_node; do
  [[ -x "$bin_dir/$b" ]] || { echo "mission.sh: $bin_dir/$b not found (cargo build --release -p world_node -p target_sim_node -p uav_node)" >&2; exit 2; }
done
out=${out:-runs/mission-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$out"

pids=()
names=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  if [[ $host == 0 ]]; then "$here/netns.sh" delete "$netns" 2>/dev/null || true; fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM

if [[ $host == 0 ]]; then
  "$here/netns.sh" create "$netns"
  run_in() { "$here/netns.sh" exec "$netns" "$@"; }
else
  run_in() { "$@"; }
fi

start() { # name, command...
  local name=$1; shift
  run_in "$@" >"$out/$name.log" 2>&1 &
  pids+=($!)
  names+=("$name")
}

start world_node "$bin_dir/world_node" --set "uavs=$uavs" --report "$out/report.json" "${interfaces[@]}" "${world_opts[@]}"
world_pid=${pids[0]}
start target_sim_node "$bin_dir/target_sim_node" "${interfaces[@]}"
for ((i = 0; i < uavs; i++)); do
  start "uav_$i" "$bin_dir/uav_node" --id "$i" --policy "$policy" --exec "$exec_mode" "${interfaces[@]}"
done
where=$([[ $host == 0 ]] && echo "network namespace $netns" || echo "the host network")
echo "mission.sh: $uavs UAVs, policy $policy ($exec_mode), in $where, logs in $out" >&2

status=0
wait "$world_pid" || status=$?
if [[ $status -ne 0 ]]; then
  echo "mission.sh: world_node failed (exit $status):" >&2
  tail -n 5 "$out/world_node.log" >&2
  # Name every other node that already failed.
  for k in "${!pids[@]}"; do
    [[ $k -eq 0 ]] && continue
    if ! kill -0 "${pids[$k]}" 2>/dev/null; then
      if ! wait "${pids[$k]}"; then
        echo "mission.sh: ${names[$k]} failed: $(grep -v '^\s*$' "$out/${names[$k]}.log" | tail -n 1)" >&2
      fi
    fi
  done
  exit "$status"
fi
grep -E "^(mission|missed)" "$out/world_node.log"
echo "report: $out/report.json"
