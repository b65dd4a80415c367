#!/usr/bin/env bash
# Runtime benchmark of the distributed mission (run by hand, not in CI): for each swarm size,
# one lockstep mission of world_node + target_sim_node + N uav_node processes in a private
# network namespace, from the release binaries. Prints steps/s, per-step latency (p50, p99,
# max), and map bytes per UAV per step (published by each UAV; relayed to each UAV), then the
# mean time of each phase of a step (sensing and tiles, relay and inboxes, actions, advance),
# the time from the world's start to the mission's first step, and each process's CPU time and
# peak memory (world_node, target_sim_node, the mean and largest of the uav_nodes).
#
#   bench/runtime.sh [SIZES (default "5 20 50")] [POLICY (default random)] [WORLD_NODE_OPTIONS...]
#   e.g. bench/runtime.sh 5 pamts --viz-every 0
#   ARGUS_TRANSPORT=zenoh bench/runtime.sh 100   (the nodes' Zenoh build, in target/zenoh)
#   ARGUS_HOSTS=4 bench/runtime.sh 100           (over 4 namespace-hosts, launch_scripts/hosts.sh)
#   ARGUS_STAGGER_MS=250 bench/runtime.sh 100    (the uav_nodes started 250 ms apart)
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-5 20 50}
policy=${2:-random}
shift 2 2>/dev/null || shift $#
world_opts=("$@")
transport=${ARGUS_TRANSPORT:-dds}
launch=(--transport "$transport")
[[ -n ${ARGUS_HOSTS:-} ]] && launch+=(--hosts "$ARGUS_HOSTS")
[[ -n ${ARGUS_STAGGER_MS:-} ]] && launch+=(--stagger-ms "$ARGUS_STAGGER_MS")
launch+=(--join-timeout-s 600)
if [[ $transport == zenoh ]]; then
  cargo build --release --locked -q --target-dir target/zenoh -p world_node -p target_sim_node -p uav_node \
    --features world_node/zenoh,target_sim_node/zenoh,uav_node/zenoh
else
  cargo build --release --locked -q -p world_node -p target_sim_node -p uav_node
fi
echo "transport: $transport; mission.sh ${launch[*]}; world_node options: ${world_opts[*]:-(defaults)}"
printf '%-6s %-28s %9s %9s %9s %9s %12s %12s\n' uavs policy steps/s p50_ms p99_ms max_ms pub_B/uav/st relay_B/uav/st
for n in $sizes; do
  out=$(mktemp -d /tmp/argus-bench-XXXX)
  launch_scripts/mission.sh --uavs "$n" --policy "$policy" "${launch[@]}" --out "$out" \
    -- --join-timeout-s 600 "${world_opts[@]}" >/dev/null
  .venv/bin/python - "$out/report.json" "$n" "$policy" "$out" <<'PY'
import glob, json, os, re, statistics, sys
r = json.load(open(sys.argv[1])); n = int(sys.argv[2]); out = sys.argv[4]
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

def resources(log):
    """CPU seconds (user + system) and peak MiB from a node's `resources` line."""
    m = re.findall(r"cpu_user_s=([0-9.]+) cpu_sys_s=([0-9.]+) max_rss_kib=([0-9]+)",
                   open(log, errors="replace").read())
    return (float(m[-1][0]) + float(m[-1][1]), int(m[-1][2]) / 1024) if m else None

logs = {os.path.basename(p)[:-4]: resources(p) for p in glob.glob(os.path.join(out, "*.log"))}
join = re.findall(r"join_s=([0-9.]+)", open(os.path.join(out, "world_node.log"), errors="replace").read())
line = f"       world start -> first step {join[0] if join else '?'} s"
for name in ("world_node", "target_sim_node"):
    if logs.get(name):
        line += f"; {name} {logs[name][0]:.1f} CPU s, {logs[name][1]:.0f} MiB"
uav = [v for k, v in logs.items() if k.startswith("uav_") and v]
if uav:
    line += (f"; uav_node CPU s mean {statistics.mean(c for c, _ in uav):.1f} max {max(c for c, _ in uav):.1f},"
             f" MiB mean {statistics.mean(m for _, m in uav):.0f} max {max(m for _, m in uav):.0f} ({len(uav)} nodes)")
print(line)
PY
  rm -rf "$out"
done
