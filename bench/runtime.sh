#!/usr/bin/env bash
# Runtime benchmark of the distributed mission (run by hand, not in CI): for each swarm size,
# one lockstep mission of world_node + target_sim_node + N uav_node processes in a private
# network namespace, from the release binaries. Prints steps/s, per-step latency (p50, p99,
# max), and map bytes per UAV per step (published by each UAV; relayed to each UAV), then the
# mean time of each phase of a step (sensing and tiles, relay and inboxes, actions, advance).
#
#   bench/runtime.sh [SIZES (default "5 20 50")] [POLICY (default random)] [WORLD_NODE_OPTIONS...]
#   e.g. bench/runtime.sh 5 pamts --viz-every 0
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-5 20 50}
policy=${2:-random}
shift 2 2>/dev/null || shift $#
world_opts=("$@")
cargo build --release --locked -q -p world_node -p target_sim_node -p uav_node
echo "world_node options: ${world_opts[*]:-(defaults)}"
printf '%-6s %-28s %9s %9s %9s %9s %12s %12s\n' uavs policy steps/s p50_ms p99_ms max_ms pub_B/uav/st relay_B/uav/st
for n in $sizes; do
  out=$(mktemp -d /tmp/argus-bench-XXXX)
  launch_scripts/mission.sh --uavs "$n" --policy "$policy" --bin-dir target/release --out "$out" \
    -- --join-timeout-s 120 "${world_opts[@]}" >/dev/null
  .venv/bin/python - "$out/report.json" "$n" "$policy" <<'PY'
import json, statistics, sys
r = json.load(open(sys.argv[1])); n = int(sys.argv[2])
us = sorted(r["step_us"]); steps = len(us)
q = lambda p: us[min(steps - 1, int(p * steps))] / 1000
relayed = sum(d["bytes"] for d in r["deliveries"])
missed = sum(r["counters"]["missed_actions"])
print(f'{n:<6} {sys.argv[3][:28]:<28} {steps / (sum(us) / 1e6):9.0f} {q(0.5):9.3f} {q(0.99):9.3f} '
      f'{us[-1] / 1000:9.3f} {r["published_bytes"] / (n * steps):12.0f} {relayed / (n * steps):12.0f}'
      + (f'   ({missed} missed actions)' if missed else ''))
ph = r.get("phase_us", [])
if ph:
    mean = {k: sum(p[k] for p in ph) / len(ph) / 1000 for k in ("tiles", "relay", "actions", "advance")}
    print("       mean ms per phase: " + ", ".join(f"{k} {v:.3f}" for k, v in mean.items()))
PY
  rm -rf "$out"
done
