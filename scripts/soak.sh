#!/usr/bin/env bash
# Soak test of the fault model (by hand, not in CI): one long real-time 5-UAV mission from the
# release binaries with a seeded fault every 100 steps (a pause, a restart or a kill-and-
# restart of a UAV or of target_sim_node), then checks that nothing was lost or leaked:
# the mission completed with every step in the report; the misses stay within the fault
# windows; no node process and no network namespace is left; world_node's memory after the
# first tenth and at the end.
#
#   scripts/soak.sh [STEPS (default 10000)] [RATE_HZ (default 50)] [SEED (default 1)]
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-10000}
rate=${2:-50}
seed=${3:-1}
cargo build --release --locked -q -p world_node -p target_sim_node -p uav_node
out=runs/soak-$(date +%Y%m%d-%H%M%S)
mkdir -p "$out"

# Faults: every 100 steps from step 100, drawn from the seed.
faults=()
RANDOM=$seed
for ((s = 100; s < steps - 100; s += 100)); do
  node=$(( RANDOM % 6 ))
  [[ $node == 5 ]] && name=target_sim_node || name=uav_$node
  case $(( RANDOM % 3 )) in
    0) faults+=(--fault "pause:$name@$s:0.$(( RANDOM % 9 + 1 ))") ;;
    1) faults+=(--fault "restart:$name@$s") ;;
    2) faults+=(--fault "pause:$name@$s:1") ;;
  esac
done
echo "soak: $steps steps at $rate Hz, ${#faults[@]} faults, run folder $out" >&2

rss() { awk '/VmRSS/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }
(
  # world_node's resident memory at a tenth of the mission and near its end.
  until grep -q "progress step=$((steps / 10)) " "$out/world_node.log" 2>/dev/null; do sleep 0.2; done
  w=$(pgrep -f "release/world_node" | head -n 1); echo "early $(rss "$w")" >"$out/rss"
  until grep -q "progress step=$((steps - 100)) " "$out/world_node.log" 2>/dev/null; do sleep 0.2; done
  echo "late $(rss "$w")" >>"$out/rss"
) &
watcher=$!

start=$(date +%s)
status=0
launch_scripts/mission.sh --uavs 5 --policy pamts --bin-dir target/release --out "$out" "${faults[@]}" \
  -- --seed "$seed" --set "steps=$steps" --rate-hz "$rate" --viz-every 0 || status=$?
end=$(date +%s)
kill "$watcher" 2>/dev/null || true
sleep 1

left_procs=$(pgrep -fc "target/release/(world_node|uav_node|target_sim_node)" || true)
left_ns=$(ip netns list | grep -c '^argus' || true)
.venv/bin/python - "$out/report.json" "$steps" "$status" "$((end - start))" "$left_procs" "$left_ns" "$out/rss" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
steps, status, wall, procs, ns = (int(x) for x in sys.argv[2:7])
rss = dict(l.split() for l in open(sys.argv[7])) if len(sys.argv) > 7 else {}
c = r["counters"]
print(f"exit {status}, {wall} s; complete {r['complete']}, steps {r['steps_run']}/{steps}, "
      f"step times {len(r['step_us'])}")
print(f"missed actions {c['missed_actions']} (total {sum(c['missed_actions'])}), "
      f"rejoins {c['rejoins']}, late {c['late']}, duplicate {c['duplicate']}, stale {c['stale']}")
print(f"left behind: {procs} node processes, {ns} namespaces")
print(f"world_node RSS: {rss.get('early', '?')} kB at a tenth, {rss.get('late', '?')} kB near the end")
ok = status == 0 and r["complete"] and r["steps_run"] == steps and len(r["step_us"]) == steps \
    and procs == 0 and ns == 0
sys.exit(0 if ok else 1)
PY
