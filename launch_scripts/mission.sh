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
#                     baseline (random (also random-iid: a uniform move each step),
#                     random-waypoint, a-cmommt, p-cmommt, pamts)
#   --exec MODE       how an ONNX policy picks its move: sample (default, as the spec) or greedy
#   --out DIR         run folder (default runs/mission-<time>): report.json, <node>.log
#   --mission NAME    the mission's name, passed to every node (default argus-<pid>): a node
#                     joins only the mission it is started for
#   --keys DIR        the mission's key folder (world_node --write-keys DIR); default: a
#                     fresh one in the run folder, <out>/keys (see docs/security.md)
#   --bin-dir DIR     where the node binaries are (default target/release, or
#                     target/zenoh/release with --transport zenoh)
#   --transport T     dds (default: RustDDS) or zenoh: nodes built with their `zenoh` feature
#                     (cargo build --release --target-dir target/zenoh -p world_node -p
#                     target_sim_node -p uav_node --features world_node/zenoh,...); world_node is
#                     then the Zenoh router (tcp port 7447 on its address) and every other node
#                     its client (ZENOH_CONFIG_OVERRIDE); an evaluation for large swarms
#   --netns NAME      namespace name (default argus-<pid>); it is deleted at the end
#   --host-network    run on the host network instead (real multi-host missions); then name
#                     the interfaces with --interface IP (repeatable)
#   --hosts K         K simulated hosts (launch_scripts/hosts.sh: K namespaces on one bridge,
#                     each its own address): world_node and target_sim_node on host 0, the
#                     UAVs spread over hosts 1..K-1 (K >= 2), every node on its host's address
#   --partition H@STEP:SECONDS
#                     with --hosts: cut host H's link at the world's step STEP for SECONDS
#   --netfault NODE=SPEC
#                     UDP faults under NODE's DDS (world_node, target_sim_node, uav_N):
#                     SPEC as ARGUS_NETFAULT, e.g. loss=0.1,dup=0.1,delay_ms=20,jitter_ms=10,
#                     reorder=0.25,seed=7 (needs libargus_netfault.so in --bin-dir); the faults
#                     start when every node has joined (RustDDS discovery under heavy loss is
#                     slow: see the README), or at once with --netfault-during-join
#   --stagger-ms MS   start the uav_node processes MS milliseconds apart (default 0: at once;
#                     large swarms discover each other more smoothly staggered)
#   --join-timeout-s S
#                     how long target_sim_node and every uav_node wait for the mission, and
#                     then for the world to start it (defaults 60 and 30; world_node's own
#                     is its --join-timeout-s, after --)
#   --fault ACTION:NODE@STEP[:SECONDS]
#                     at the world's step STEP: kill NODE (SIGKILL), pause it for SECONDS
#                     (SIGSTOP, then SIGCONT; default 1), or restart it (SIGKILL, then a new
#                     process with the same options: a new incarnation that rejoins). Repeatable.
#   --cpu-quota PCT   run every node in a fresh cgroup limited to PCT% of one CPU per 100 ms
#                     (cgroup v2 cpu.max, or v1 cpu.cfs_quota_us): the nodes then run in bursts
#                     and stall in between, as on a host that steals the CPUs; needs a writable
#                     cgroup cpu controller (root)
#
# A target_sim_node or uav_node that exits with status 75 (its DDS threads ended, e.g. after
# a pause) is started again at once and rejoins the mission.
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
bin_dir=
transport=dds
netns=argus-$$
mission=argus-$$
keys=
host=0
hosts=0
partitions=()
interfaces=()
world_opts=()
netfaults=()
netfault_join=0
faults=()
stagger_ms=0
node_join=()
cpu_quota=
while [[ $# -gt 0 ]]; do
  case "$1" in
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
    --uavs) uavs=$2; shift 2 ;;
    --policy) policy=$2; shift 2 ;;
    --exec) exec_mode=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --bin-dir) bin_dir=$2; shift 2 ;;
    --transport) transport=$2; shift 2 ;;
    --netns) netns=$2; shift 2 ;;
    --mission) mission=$2; shift 2 ;;
    --keys) keys=$2; shift 2 ;;
    --host-network) host=1; shift ;;
    --hosts) hosts=$2; shift 2 ;;
    --partition) partitions+=("$2"); shift 2 ;;
    --interface) interfaces+=(--interface "$2"); shift 2 ;;
    --netfault) netfaults+=("$2"); shift 2 ;;
    --netfault-during-join) netfault_join=1; shift ;;
    --fault) faults+=("$2"); shift 2 ;;
    --cpu-quota) cpu_quota=$2; shift 2 ;;
    --stagger-ms) stagger_ms=$2; shift 2 ;;
    --join-timeout-s) node_join=(--join-timeout-s "$2" --idle-timeout-s "$2"); shift 2 ;;
    --) shift; world_opts=("$@"); break ;;
    *) echo "mission.sh: unknown option $1 (see the header of $0)" >&2; exit 2 ;;
  esac
done
case "$transport" in
  dds) bin_dir=${bin_dir:-target/release} ;;
  zenoh) bin_dir=${bin_dir:-target/zenoh/release} ;;
  *) echo "mission.sh: --transport = $transport: must be dds or zenoh" >&2; exit 2 ;;
esac
[[ "$uavs" =~ ^[0-9]+$ && "$uavs" -ge 1 ]] || { echo "mission.sh: --uavs = $uavs: must be an integer >= 1" >&2; exit 2; }
[[ "$stagger_ms" =~ ^[0-9]+$ && "$stagger_ms" -le 60000 ]] || { echo "mission.sh: --stagger-ms = $stagger_ms: must be an integer in 0..=60000" >&2; exit 2; }
if [[ $hosts != 0 ]]; then
  [[ "$hosts" =~ ^[0-9]+$ && $hosts -ge 2 && $hosts -le 64 ]] || { echo "mission.sh: --hosts = $hosts: must be an integer in 2..=64" >&2; exit 2; }
  [[ $host == 0 ]] || { echo "mission.sh: --hosts and --host-network exclude each other" >&2; exit 2; }
fi
for p in "${partitions[@]}"; do
  [[ $hosts != 0 && "$p" =~ ^[0-9]+@[0-9]+:[0-9.]+$ && ${p%%@*} -lt $hosts ]] ||
    { echo "mission.sh: --partition $p: expected H@STEP:SECONDS with --hosts, H below the number of hosts" >&2; exit 2; }
done
if [[ -n $cpu_quota ]]; then
  max_quota=$(( 100 * $(nproc) ))
  [[ "$cpu_quota" =~ ^[0-9]+$ && $cpu_quota -ge 1 && $cpu_quota -le $max_quota ]] ||
    { echo "mission.sh: --cpu-quota = $cpu_quota: must be an integer in 1..=$max_quota (percent of one CPU)" >&2; exit 2; }
fi
if [[ $host == 1 && ${#interfaces[@]} -eq 0 ]]; then
  echo "mission.sh: --host-network needs the interfaces named with --interface IP" >&2; exit 2
fi
for b in world_node target_sim_node uav_node; do
  [[ -x "$bin_dir/$b" ]] || { echo "mission.sh: $bin_dir/$b not found (cargo build --release -p world_node -p target_sim_node -p uav_node$([[ $transport == zenoh ]] && echo ' --target-dir target/zenoh --features world_node/zenoh,target_sim_node/zenoh,uav_node/zenoh'))" >&2; exit 2; }
done
out=${out:-runs/mission-$(date +%Y%m%d-%H%M%S)}
mkdir -p "$out"
rm -f "$out/.pids" "$out/.netfault-on" "$out/.killed"

# The mission's credentials: a fresh key folder unless --keys names one.
if [[ -z $keys ]]; then
  keys=$out/keys
  rm -rf "$keys"
  "$bin_dir/world_node" --write-keys "$keys" --mission "$mission" --set "uavs=$uavs" "${world_opts[@]}" \
    >"$out/check.log" 2>&1 || { echo "mission.sh: world_node refuses its options:" >&2; grep -v '^\s*$' "$out/check.log" >&2; exit 2; }
fi
[[ "$keys" != *[[:space:]]* ]] || { echo "mission.sh: the key folder's path may not contain white space: $keys" >&2; exit 2; }
creds() { echo --mission "$mission" --key-file "$keys/$1.key"; }
# Check the options before any node starts, so that a typo fails in a second with its cause.
"$bin_dir/world_node" --check $(creds world) --set "uavs=$uavs" --report "$out/report.json" "${world_opts[@]}" \
  >"$out/check.log" 2>&1 || { echo "mission.sh: world_node refuses its options:" >&2; grep -v '^\s*$' "$out/check.log" >&2; exit 2; }
"$bin_dir/uav_node" --check $(creds uav_0) --id 0 --policy "$policy" --exec "$exec_mode" \
  >"$out/check.log" 2>&1 || { echo "mission.sh: uav_node refuses its options:" >&2; grep -v '^\s*$' "$out/check.log" >&2; exit 2; }
rm -f "$out/check.log"

for f in "${faults[@]}"; do
  [[ "$f" =~ ^(kill|pause|restart):[a-z_0-9]+@[0-9]+(:[0-9.]+)?$ ]] ||
    { echo "mission.sh: --fault $f: expected ACTION:NODE@STEP[:SECONDS], ACTION kill, pause or restart" >&2; exit 2; }
done
for nf in "${netfaults[@]}"; do
  [[ "$nf" == *=* ]] || { echo "mission.sh: --netfault $nf: expected NODE=SPEC" >&2; exit 2; }
  [[ -f "$bin_dir/libargus_netfault.so" ]] ||
    { echo "mission.sh: --netfault needs $bin_dir/libargus_netfault.so (cargo build -p argus_netfault)" >&2; exit 2; }
done

pids=()
names=()
cleanup() {
  # Processes started by a --fault restart are recorded in $out/.pids.
  [[ -f "$out/.pids" ]] && while read -r p; do pids+=("$p"); done <"$out/.pids"
  for p in "${pids[@]}"; do pkill -TERM -P "$p" 2>/dev/null || true; kill -TERM "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${pids[@]}"; do pkill -KILL -P "$p" 2>/dev/null || true; kill -KILL "$p" 2>/dev/null || true; done
  if [[ $hosts != 0 ]]; then "$here/hosts.sh" delete "$netns" 2>/dev/null || true
  elif [[ $host == 0 ]]; then "$here/netns.sh" delete "$netns" 2>/dev/null || true; fi
  if [[ -n $cgroup ]]; then
    echo $$ >"$(dirname "$cgroup")/cgroup.procs" 2>/dev/null || true
    for _ in 1 2 3 4 5 6 7 8 9 10; do rmdir "$cgroup" 2>/dev/null && break; sleep 0.2; done
  fi
}
cgroup=
trap cleanup EXIT
trap 'exit 130' INT TERM

# --cpu-quota: this shell joins a fresh cgroup, and every node it starts with it.
if [[ -n $cpu_quota ]]; then
  if grep -qw cpu /sys/fs/cgroup/cgroup.controllers 2>/dev/null; then
    cgroup=/sys/fs/cgroup/argus-$$
    mkdir "$cgroup" && echo "$(( cpu_quota * 1000 )) 100000" >"$cgroup/cpu.max" ||
      { echo "mission.sh: --cpu-quota: cannot make the cgroup $cgroup (cgroup v2, needs root)" >&2; exit 2; }
  else
    v1=$(awk '$3 == "cgroup" && $4 ~ /(^|,)cpu(,|$)/ { print $2; exit }' /proc/mounts)
    [[ -n $v1 ]] || { echo "mission.sh: --cpu-quota: no cgroup cpu controller is mounted" >&2; exit 2; }
    cgroup=$v1/argus-$$
    mkdir "$cgroup" && echo 100000 >"$cgroup/cpu.cfs_period_us" && echo $(( cpu_quota * 1000 )) >"$cgroup/cpu.cfs_quota_us" ||
      { echo "mission.sh: --cpu-quota: cannot make the cgroup $cgroup (cgroup v1, needs root)" >&2; exit 2; }
  fi
  echo $$ >"$cgroup/cgroup.procs"
fi

# The host (0-based, with --hosts) each node runs on.
host_of() {
  case "$1" in
    world_node|target_sim_node) echo 0 ;;
    *) local i=${1#uav_}; i=${i%%_*}; echo $(( 1 + i % (hosts - 1) )) ;;
  esac
}
if [[ $hosts != 0 ]]; then
  [[ ${#netns} -le 20 ]] || netns=argus-$(( $$ % 100000 ))
  "$here/hosts.sh" create "$netns" "$hosts"
  run_in() { local name=$1; shift; "$here/hosts.sh" exec "$netns" "$(host_of "$name")" "$@" --interface "$("$here/hosts.sh" ip "$(host_of "$name")")"; }
elif [[ $host == 0 ]]; then
  "$here/netns.sh" create "$netns"
  run_in() { shift; "$here/netns.sh" exec "$netns" "$@"; }
else
  run_in() { shift; "$@"; }
fi

# The address of the world's host (the Zenoh router's).
world_ip() {
  if [[ $hosts != 0 ]]; then "$here/hosts.sh" ip 0
  elif [[ ${#interfaces[@]} -gt 0 ]]; then echo "${interfaces[1]}"
  else echo 127.0.0.1; fi
}

# The environment of NODE, one VAR=VALUE per line: its Zenoh role with --transport zenoh, and
# the UDP fault library when --netfault names it.
node_env() {
  local name=$1 nf
  if [[ $transport == zenoh ]]; then
    local router="tcp/$(world_ip):7447"
    # At start-up every node's liveliness tokens reach every other node through the router, a
    # burst; Zenoh closes a session whose queue stays full for 5 s. The largest queues help.
    local queues="transport/link/tx/queue/size={control:16,real_time:16,interactive_high:16,interactive_low:16,data_high:16,data:16,data_low:16,background:16}"
    if [[ $name == world_node ]]; then
      echo "ZENOH_CONFIG_OVERRIDE=mode=\"router\";listen/endpoints=[\"$router\"];scouting/multicast/enabled=false;$queues"
    else
      # A client started before the router is up waits for it (retrying every 0.1-1 s).
      echo "ZENOH_CONFIG_OVERRIDE=mode=\"client\";connect/endpoints=[\"$router\"];scouting/multicast/enabled=false;connect/timeout_ms=-1;connect/retry={period_init_ms:100,period_max_ms:1000,period_increase_factor:2};$queues"
    fi
  fi
  for nf in "${netfaults[@]}"; do
    if [[ "${nf%%=*}" == "$name" ]]; then
      local gate=""
      [[ $netfault_join == 1 ]] || gate=",gate=$(cd "$out" && pwd)/.netfault-on"
      printf '%s\n' "LD_PRELOAD=$(cd "$bin_dir" && pwd)/libargus_netfault.so" "ARGUS_NETFAULT=${nf#*=}$gate" ARGUS_NETFAULT_REPORT=1
    fi
  done
}

declare -A commands
start() { # name, command... (the world runs once; the others are restarted on status 75)
  local name=$1; shift
  commands[$name]=$(printf '%q ' "$@")
  local envs; mapfile -t envs < <(node_env "$name")
  if [[ $name == world_node ]]; then
    run_in "$name" env "${envs[@]}" "$@" >>"$out/$name.log" 2>&1 &
  else
    (
      while :; do
        rc=0; run_in "$name" env "${envs[@]}" "$@" || rc=$?
        [[ $rc == 75 ]] || exit $rc
        echo "mission.sh: $name lost its DDS threads; starting it again" >&2
      done
    ) >>"$out/$name.log" 2>&1 &
  fi
  pids+=($!)
  names+=("$name")
  echo $! >>"$out/.pids"
}

# The running process of NODE (the supervised child, or the node itself).
node_pid() {
  local k p
  for k in "${!names[@]}"; do
    # The node, or its latest restart (NODE_rSTEP).
    if [[ "${names[$k]}" == "$1" || "${names[$k]}" == "$1"_r* ]]; then
      p=${pids[$k]}
      # supervisor subshell -> run_in (exec'd into the node)
      local child; child=$(pgrep -P "$p" | tail -n 1)
      echo "${child:-$p}"
    fi
  done | tail -n 1
}

# The world's latest step, from its progress lines.
world_step() { tail -c 8192 "$out/world_node.log" 2>/dev/null | grep -oE 'progress step=[0-9]+' | tail -n 1 | cut -d= -f2; }

# Waits until the world has reached STEP; fails if the world ended first.
wait_step() {
  local s
  while :; do
    s=$(world_step)
    [[ -n $s && $s -ge $1 ]] && return 0
    kill -0 "$world_pid" 2>/dev/null || return 1
    sleep 0.02
  done
}

inject() { # ACTION:NODE@STEP[:SECONDS], now
  local spec=$1 action node step secs
  action=${spec%%:*}; spec=${spec#*:}
  node=${spec%%@*}; spec=${spec#*@}
  step=${spec%%:*}; secs=1
  [[ "$spec" == *:* ]] && secs=${spec#*:}
  local pid; pid=$(node_pid "$node")
  echo "mission.sh: fault at step $step: $action $node (pid $pid)" >&2
  [[ $action == pause ]] || echo "$node" >>"$out/.killed"
  case "$action" in
    kill) kill -KILL "$pid" ;;
    pause) ( kill -STOP "$pid"; sleep "$secs"; kill -CONT "$pid" ) & ;;
    restart)
      kill -KILL "$pid"
      eval "start ${node}_r$step ${commands[$node]}"
      ;;
  esac
}

partition() { # H@STEP:SECONDS, now
  local h=${1%%@*} rest=${1#*@}; local step=${rest%%:*} secs=${rest#*:}
  echo "mission.sh: partition at step $step: host $h cut off for $secs s" >&2
  "$here/hosts.sh" link "$netns" "$h" down; sleep "$secs"; "$here/hosts.sh" link "$netns" "$h" up
  echo "mission.sh: host $h connected again" >&2
}

# Every fault and partition in the order of their steps, from one process.
schedule() {
  local f p s
  {
    for f in "${faults[@]}"; do s=${f#*@}; echo "${s%%:*} fault $f"; done
    for p in "${partitions[@]}"; do s=${p#*@}; echo "${s%%:*} partition $p"; done
  } | sort -n | while read -r step kind spec; do
    wait_step "$step" || return 0
    if [[ $kind == fault ]]; then inject "$spec"; else partition "$spec" & fi
  done
}

progress=()
[[ ${#faults[@]} -gt 0 || ${#partitions[@]} -gt 0 ]] && progress=(--progress-every 1)
start world_node "$bin_dir/world_node" $(creds world) --set "uavs=$uavs" --report "$out/report.json" "${progress[@]}" "${interfaces[@]}" "${world_opts[@]}"
world_pid=${pids[0]}
start target_sim_node "$bin_dir/target_sim_node" $(creds target_sim) "${node_join[@]}" "${interfaces[@]}"
for ((i = 0; i < uavs; i++)); do
  [[ $i -gt 0 && $stagger_ms -gt 0 ]] && sleep "$(printf '%d.%03d' $((stagger_ms / 1000)) $((stagger_ms % 1000)))"
  start "uav_$i" "$bin_dir/uav_node" $(creds "uav_$i") "${node_join[@]}" --id "$i" --policy "$policy" --exec "$exec_mode" "${interfaces[@]}"
done
where=$([[ $host == 0 ]] && echo "network namespace $netns" || echo "the host network")
[[ $hosts != 0 ]] && where="$hosts simulated hosts $netns-h0..$((hosts - 1)) on one bridge"
how=$policy
[[ $policy == onnx:* ]] && how="$policy ($exec_mode)"
echo "mission.sh: mission $mission: $uavs UAVs, policy $how, in $where, logs in $out" >&2
[[ ${#faults[@]} -gt 0 || ${#partitions[@]} -gt 0 ]] && { schedule 2>>"$out/faults.log" & }
if [[ ${#netfaults[@]} -gt 0 && $netfault_join == 0 ]]; then
  ( until grep -q "the mission starts" "$out/world_node.log" 2>/dev/null; do
      kill -0 "$world_pid" 2>/dev/null || exit 0; sleep 0.01; done
    touch "$out/.netfault-on" ) &
fi

# A node's own error: its last line that the node printed itself, else its last line.
own_error() {
  local log=$out/$1.log line
  line=$(grep -E '^(world_node|target_sim_node|uav_node): ' "$log" | tail -n 1)
  [[ -n $line ]] || line=$(grep -v '^\s*$' "$log" | tail -n 1)
  echo "$line"
}

# While the world runs, stop at once when another node fails (not one a --fault killed).
status=0
declare -A ended
while kill -0 "$world_pid" 2>/dev/null; do
  for k in "${!pids[@]}"; do
    [[ $k -eq 0 || -n ${ended[$k]:-} ]] && continue
    kill -0 "${pids[$k]}" 2>/dev/null && continue
    ended[$k]=1
    rc=0; wait "${pids[$k]}" || rc=$?
    [[ $rc -eq 0 ]] && continue
    grep -qx "${names[$k]}" "$out/.killed" 2>/dev/null && continue
    echo "mission.sh: ${names[$k]} failed (exit $rc): $(own_error "${names[$k]}")" >&2
    echo "mission.sh: stopping the mission; logs in $out" >&2
    exit 1
  done
  sleep 0.1
done
wait "$world_pid" || status=$?
if [[ $status -ne 0 ]]; then
  echo "mission.sh: world_node failed (exit $status): $(own_error world_node)" >&2
  # Name every other node that already failed.
  for k in "${!pids[@]}"; do
    [[ $k -eq 0 ]] && continue
    if [[ -z ${ended[$k]:-} ]] && ! kill -0 "${pids[$k]}" 2>/dev/null; then
      if ! wait "${pids[$k]}"; then
        echo "mission.sh: ${names[$k]} failed: $(own_error "${names[$k]}")" >&2
      fi
    fi
  done
  exit "$status"
fi
# Let the other nodes finish on their own (a UAV answers repeats of the last inbox for a
# moment before it leaves).
for _ in $(seq 50); do
  alive=0
  while read -r p; do kill -0 "$p" 2>/dev/null && alive=1; done <"$out/.pids"
  [[ $alive == 0 ]] && break
  sleep 0.1
done
grep -E "^(mission|missed)" "$out/world_node.log"
echo "(one mission of one seed; the README's tables are means over seeds 0..49. eta: the targets'"
echo " mean observation rate; sigma: the spread of their rates, lower is fairer; beta: the share"
echo " of the grid explored, recency-weighted)"
echo "report: $out/report.json"
