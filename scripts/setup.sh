#!/usr/bin/env bash
# Installs what Argus needs beyond the Rust toolchain. Idempotent; safe to run every time.
set -euo pipefail

need_apt=()
# Plots (argus sweep) render text with DejaVu Sans.
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need_apt+=(fonts-dejavu-core)
# ONNX policies (argus_onnx) load ONNX Runtime from a PyPI wheel in <repo>/.venv.
root="$(cd "$(dirname "$0")/.." && pwd)"
venv="$root/.venv"
if [ ! -x "$venv/bin/python" ]; then
  command -v python3 >/dev/null || need_apt+=(python3)
  python3 -c 'import ensurepip, venv' 2>/dev/null || need_apt+=(python3-venv)
fi

# The distributed runtime runs every DDS process in a private network namespace (iproute2).
command -v ip >/dev/null || need_apt+=(iproute2)
# launch_scripts/mission.sh finds and signals node processes (pgrep, pkill) for --fault.
command -v pgrep >/dev/null || need_apt+=(procps)

if [ ${#need_apt[@]} -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: missing Debian packages: ${need_apt[*]} (run as root, or install them)" >&2
    exit 1
  fi
  echo "setup: installing ${need_apt[*]}" >&2
  DEBIAN_FRONTEND=noninteractive apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need_apt[@]}" >/dev/null
fi

command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust (rustup) first" >&2; exit 1; }

# onnxruntime 1.31 (its libonnxruntime.so.1.31.* is what ort loads) and onnx (the checker the
# tests run). Nothing happens when both are already there.
if ! "$venv/bin/python" -c 'import onnx, onnxruntime as o, sys; sys.exit(not o.__version__.startswith("1.31."))' 2>/dev/null; then
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  echo "setup: installing onnxruntime==1.31.* and onnx into $venv" >&2
  "$venv/bin/python" -m pip install -q --disable-pip-version-check 'onnxruntime==1.31.*' onnx
fi

# A real ROS 2 stack for the system tests (rclpy on Fast DDS, ROS 2 Kilted from PyPI), and
# the MCAP reader and rosbags that read the recordings back.
if ! "$venv/bin/python" -c 'import rclpy, std_msgs.msg, mcap, rosbags' 2>/dev/null; then
  echo "setup: installing the ROS 2 Kilted rclpy wheels, mcap and rosbags into $venv" >&2
  "$venv/bin/python" -m pip install -q --disable-pip-version-check \
    'ros-kilted-rclpy[fastrtps]' ros-kilted-std-msgs ros-kilted-rmw-fastrtps-cpp 'mcap==1.*' 'rosbags==0.11.*'
fi
