#!/usr/bin/env bash
# Fault benchmark of the distributed mission (run by hand, not in CI): a 5-UAV PAMTS mission
# from the release binaries under UDP loss, RUNS times per setting, lockstep and real time.
# For each run: the steps' wall time (sum of the report's step times), steps/s, p50/p99 step
# time, whether the metrics equal the clean run's, and the misses; the ratio to the clean
# lockstep run of the same batch.
#
#   bench/faults.sh [RUNS (default 3)] [STEPS (default 200)] [PACES (default "lockstep rt50")]
# Loss is injected under every node ("all") or under one UAV ("uav_1"), from the start of the
# mission (discovery runs clean; see the README's fault model).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-3}
steps=${2:-200}
paces=${3:-lockstep rt50}
cargo build --release --locked -q -p world_node -p target_sim_node -p uav_node -p argus_netfault
nodes_all=(world_node target_sim_node uav_0 uav_1 uav_2 uav_3 uav_4)
printf '%-9s %-6s %-6s %4s %9s %9s %9s %9s %8s %7s\n' pace loss under run wall_ms steps/s p50_ms p99_ms same misses
clean_eta=
for pace in $paces; do
  for setting in "0 none" "0.1 uav_1" "0.1 all" "0.3 uav_1" "0.3 all"; do
    read -r loss under <<<"$setting"
    for ((k = 1; k <= runs; k++)); do
      out=$(mktemp -d /tmp/argus-faults-XXXX)
      nf=()
      case "$under" in
        none) ;;
        all) for n in "${nodes_all[@]}"; do nf+=(--netfault "$n=loss=$loss,seed=$k"); done ;;
        *) nf+=(--netfault "$under=loss=$loss,seed=$k") ;;
      esac
      opts=(--seed 11 --set "steps=$steps" --join-timeout-s 120)
      [[ $pace == rt50 ]] && opts+=(--rate-hz 50)
      launch_scripts/mission.sh --uavs 5 --policy pamts --bin-dir target/release --out "$out" \
        "${nf[@]}" -- "${opts[@]}" >/dev/null 2>&1 || { echo "$pace $loss $under run $k: failed ($out)"; continue; }
      line=$(.venv/bin/python - "$out/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
us = sorted(r["step_us"]); n = len(us)
q = lambda p: us[min(n - 1, int(p * n))] / 1000
print(f'{sum(us) / 1000:9.1f} {n / (sum(us) / 1e6):9.0f} {q(0.5):9.2f} {q(0.99):9.2f} {r["metrics"]["eta"]!r} {len(r["misses"])}')
PY
)
      read -r wall sps p50 p99 eta misses <<<"$line"
      [[ $pace == lockstep && $under == none && -z $clean_eta ]] && clean_eta=$eta
      same=-
      [[ -n $clean_eta ]] && same=$([[ $eta == "$clean_eta" ]] && echo yes || echo no)
      printf '%-9s %-6s %-6s %4s %9s %9s %9s %9s %8s %7s\n' "$pace" "$loss" "$under" "$k" "$wall" "$sps" "$p50" "$p99" "$same" "$misses"
      rm -rf "$out"
    done
  done
done
