#!/usr/bin/env bash
# A private network namespace for a mission, so that DDS never leaves this machine's loopback:
# only `lo` exists in it, up, with multicast on and 224.0.0.0/4 routed to it (RustDDS then
# discovers any number of participants, not just ids 0..11 over unicast).
#
#   netns.sh create NAME        make the namespace (as root)
#   netns.sh exec NAME CMD...   run CMD inside it (the ros2 CLI, rclpy, a node, a shell)
#   netns.sh delete NAME        remove it
#   netns.sh list               the namespaces of Argus missions
set -euo pipefail

die() { echo "netns.sh: $*" >&2; exit 2; }
need_name() { [[ -n "${1:-}" ]] || die "missing namespace NAME"; [[ "$1" =~ ^[A-Za-z0-9_.-]+$ ]] || die "bad namespace name '$1'"; }

cmd=${1:-}; shift || true
case "$cmd" in
  -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
  create)
    need_name "${1:-}"
    command -v ip >/dev/null || die "needs iproute2 (ip)"
    ip netns add "$1"
    ip -n "$1" link set lo up
    ip -n "$1" link set lo multicast on
    ip -n "$1" route add 224.0.0.0/4 dev lo
    ;;
  exec)
    need_name "${1:-}"; ns=$1; shift
    [[ $# -gt 0 ]] || die "exec needs a command"
    exec ip netns exec "$ns" "$@"
    ;;
  delete)
    need_name "${1:-}"
    ip netns delete "$1"
    ;;
  list)
    ip netns list | grep -E '^argus' || true
    ;;
  *)
    die "usage: netns.sh create NAME | exec NAME CMD... | delete NAME | list"
    ;;
esac
