#!/usr/bin/env bash
# K simulated hosts on one machine: K network namespaces NAME-h0 .. NAME-h{K-1}, each with its
# own address 10.77.0.(k+1)/24 on a veth link to one bridge (in a namespace NAME-sw of its
# own, so nothing reaches this machine's real network), multicast routed over the link, as
# hosts on one switched LAN. Setting a host's link down is a partition of that host.
#
#   hosts.sh create NAME K          make the hosts and the switch (as root)
#   hosts.sh exec NAME K CMD...     run CMD on host K (0-based)
#   hosts.sh ip K                   host K's address
#   hosts.sh link NAME K up|down    connect or cut host K (a partition)
#   hosts.sh delete NAME            remove the hosts and the switch
set -euo pipefail

die() { echo "hosts.sh: $*" >&2; exit 2; }
need_name() { [[ "${1:-}" =~ ^[A-Za-z0-9_.-]{1,20}$ ]] || die "bad or missing NAME '${1:-}' (1-20 of A-Za-z0-9_.-)"; }
need_k() { [[ "${1:-}" =~ ^[0-9]+$ && "$1" -lt 250 ]] || die "bad host number '${1:-}' (0..249)"; }

cmd=${1:-}; shift || true
case "$cmd" in
  -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
  create)
    need_name "${1:-}"; name=$1; need_k "${2:-}"; k=$2
    [[ $k -ge 1 ]] || die "create needs at least one host"
    command -v ip >/dev/null || die "needs iproute2 (ip)"
    sw=$name-sw
    ip netns add "$sw"
    ip -n "$sw" link set lo up
    ip -n "$sw" link add br0 type bridge
    # Forward multicast to every port (no IGMP querier on this LAN).
    ip -n "$sw" link set br0 type bridge mcast_snooping 0
    ip -n "$sw" link set br0 up
    for ((h = 0; h < k; h++)); do
      ns=$name-h$h
      ip netns add "$ns"
      ip link add "eth0" netns "$ns" type veth peer name "p$h" netns "$sw"
      ip -n "$sw" link set "p$h" master br0
      ip -n "$sw" link set "p$h" up
      ip -n "$ns" link set lo up
      ip -n "$ns" addr add "10.77.0.$((h + 1))/24" dev eth0
      ip -n "$ns" link set eth0 up
      ip -n "$ns" link set eth0 multicast on
      ip -n "$ns" route add 224.0.0.0/4 dev eth0
    done
    ;;
  exec)
    need_name "${1:-}"; name=$1; need_k "${2:-}"; h=$2; shift 2
    [[ $# -gt 0 ]] || die "exec needs a command"
    exec ip netns exec "$name-h$h" "$@"
    ;;
  ip)
    need_k "${1:-}"; echo "10.77.0.$(( $1 + 1 ))"
    ;;
  link)
    need_name "${1:-}"; name=$1; need_k "${2:-}"; h=$2
    case "${3:-}" in up|down) ;; *) die "link needs up or down" ;; esac
    ip -n "$name-sw" link set "p$h" "$3"
    ;;
  delete)
    need_name "${1:-}"; name=$1
    for ns in $(ip netns list | awk '{print $1}' | grep -E "^$name-(h[0-9]+|sw)$" || true); do
      ip netns delete "$ns"
    done
    ;;
  *)
    die "usage: hosts.sh create NAME K | exec NAME K CMD... | ip K | link NAME K up|down | delete NAME"
    ;;
esac
