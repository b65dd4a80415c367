#!/usr/bin/env bash
# Builds the ROS 2 interface package argus_msgs (msgs/: package.xml, CMakeLists.txt, msg/*.msg)
# without a ROS 2 installation, from PyPI wheels only: the pip-packaged ROS 2 Kilted
# (ros-kilted-*: ament_cmake, the rosidl generators and typesupports, rclpy on Fast DDS) and
# cmake. It creates its own venv and installs the wheels there (skipped when they are already
# there), then configures, builds and installs msgs/ into a prefix (always rebuilt), and writes
# <prefix>/setup.sh, which exports AMENT_PREFIX_PATH, PYTHONPATH and LD_LIBRARY_PATH so that the
# venv's python imports the generated message types:
#
#   source <prefix>/setup.sh
#   <venv>/bin/python -c 'from argus_msgs.msg import MissionMetrics'
#   <venv>/bin/python tests/ros/argus_msgs_check.py
#
# Under a minute from scratch (measured: 42 s on 2 cores with an empty pip cache, of which
# ~15 s wheel downloads and ~25 s code generation and C/C++ compilation); about 25 s after.
# Needs Python 3.11 with its headers (the rclpy wheels are cp311; python3.11-dev), a C/C++
# compiler and make; nothing else, and no network but PyPI.
#
#   scripts/build_msgs.sh [--venv DIR] [--prefix DIR] [--build-dir DIR] [--python PY] [-j N]
#
#   --venv DIR       the venv (default <repo>/.venv-msgs, or $ARGUS_MSGS_VENV)
#   --prefix DIR     the install prefix (default <repo>/target/argus_msgs_install, or
#                    $ARGUS_MSGS_PREFIX)
#   --build-dir DIR  the CMake build folder (default <repo>/target/argus_msgs_build, or
#                    $ARGUS_MSGS_BUILD)
#   --python PY      the Python 3.11 that creates the venv (default python3.11, else python3)
#   -j N             parallel compile jobs (default: the number of CPUs)
set -euo pipefail
if [[ "${1:-}" == -h || "${1:-}" == --help ]]; then
  sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0
fi
root="$(cd "$(dirname "$0")/.." && pwd)"
msgs="$root/msgs"

# The wheels, all that is needed and nothing more. The ros-kilted-* meta wheels' dependencies
# leave out ament_package, ament_cmake_include_directories, ament_cmake_ros_core and
# rosidl_core_generators, which the build needs; catkin_pkg (ament_cmake reads package.xml
# with it) is a plain PyPI package; rclpy's [fastrtps] extra brings the RMW implementation that
# rclpy loads (and serialize_message uses).
wheels=(
  cmake
  catkin_pkg
  ros-kilted-ament-package
  ros-kilted-ament-cmake
  ros-kilted-ament-cmake-include-directories
  ros-kilted-ament-cmake-ros-core
  ros-kilted-rosidl-default-generators
  ros-kilted-rosidl-core-generators
  ros-kilted-rosidl-default-runtime
  'ros-kilted-rclpy[fastrtps]'
)

venv="${ARGUS_MSGS_VENV:-$root/.venv-msgs}"
prefix="${ARGUS_MSGS_PREFIX:-$root/target/argus_msgs_install}"
build="${ARGUS_MSGS_BUILD:-$root/target/argus_msgs_build}"
python=""
jobs="$(nproc 2>/dev/null || echo 2)"
while [ $# -gt 0 ]; do
  case "$1" in
    --venv) venv="${2:?--venv needs a folder}"; shift 2 ;;
    --prefix) prefix="${2:?--prefix needs a folder}"; shift 2 ;;
    --build-dir) build="${2:?--build-dir needs a folder}"; shift 2 ;;
    --python) python="${2:?--python needs an interpreter}"; shift 2 ;;
    -j) jobs="${2:?-j needs a number}"; shift 2 ;;
    -j*) jobs="${1#-j}"; shift ;;
    *) echo "build_msgs: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
abspath() { mkdir -p "$1" && (cd "$1" && pwd); }
log() { echo "build_msgs: $*" >&2; }
fail() { echo "build_msgs: $*" >&2; exit 1; }

for tool in cc c++ make; do
  command -v "$tool" >/dev/null || fail "'$tool' not found (install gcc, g++ and make)"
done

# The venv and its wheels.
if [ ! -x "$venv/bin/python" ]; then
  if [ -z "$python" ]; then
    python=python3.11; command -v "$python" >/dev/null || python=python3
  fi
  command -v "$python" >/dev/null || fail "'$python' not found (Python 3.11 is needed)"
  "$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' ||
    fail "$python is Python $("$python" -c 'import sys; print(*sys.version_info[:2], sep=".")'), but the ros-kilted rclpy wheels are for 3.11 only (--python)"
  log "creating the venv $venv"
  "$python" -m venv "$venv"
fi
venv="$(abspath "$venv")"
py="$venv/bin/python"
"$py" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' ||
  fail "$py is not Python 3.11, which the ros-kilted rclpy wheels need"
"$py" -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' ||
  fail "no Python.h for $py (install the Python 3.11 headers, e.g. python3.11-dev)"

# Every wheel of the list installed (by distribution name), and rclpy with its RMW importable.
installed() {
  "$py" - "${wheels[@]}" <<'EOF' 2>/dev/null
import re, sys
from importlib.metadata import distribution
for w in sys.argv[1:]:
    distribution(re.sub(r"\[.*\]$", "", w))
distribution("ros-rmw-fastrtps-cpp")  # what [fastrtps] brings
import rclpy, rclpy.serialization, rosidl_adapter, catkin_pkg, ament_package
EOF
}
if installed; then
  log "the ${#wheels[@]} wheels are already in $venv"
else
  log "installing ${wheels[*]} into $venv"
  "$py" -m pip install -q --disable-pip-version-check "${wheels[@]}"
  installed || fail "the wheels are installed but do not import (see the error above)"
fi

# Configure, build and install msgs/ (from scratch every time). The prefix is removed first
# only when it is one this script made.
[ -f "$msgs/package.xml" ] || fail "no package at $msgs"
if [ -d "$prefix" ] && [ -n "$(ls -A "$prefix")" ]; then
  if [ -f "$prefix/setup.sh" ] && grep -q '^# Written by scripts/build_msgs.sh' "$prefix/setup.sh"; then
    rm -rf "$prefix"
  else
    fail "$prefix exists, is not empty and was not made by this script; choose another --prefix"
  fi
fi
if [ -d "$build" ] && [ -n "$(ls -A "$build")" ]; then
  [ -f "$build/CMakeCache.txt" ] || fail "$build exists, is not empty and is not a CMake build folder; choose another --build-dir"
  rm -rf "$build"
fi
prefix="$(abspath "$prefix")"
build="$(abspath "$build")"

# ament_cmake looks up the installed typesupports in the ament index of AMENT_PREFIX_PATH.
export AMENT_PREFIX_PATH="$venv"
export PATH="$venv/bin:$PATH"
run_logged() { # name, command...: runs the command into $build/<name>.log, shows its end on failure
  local name="$1"; shift
  if ! "$@" >"$build/$name.log" 2>&1; then
    tail -n 40 "$build/$name.log" >&2
    fail "$name failed (the whole log: $build/$name.log)"
  fi
}
log "configuring $msgs in $build"
run_logged configure "$venv/bin/cmake" -S "$msgs" -B "$build" -G "Unix Makefiles" \
  -DCMAKE_PREFIX_PATH="$venv" -DCMAKE_INSTALL_PREFIX="$prefix" \
  -DPython3_EXECUTABLE="$py" -DBUILD_TESTING=OFF -Wno-deprecated
log "building ($jobs jobs)"
run_logged build "$venv/bin/cmake" --build "$build" -j "$jobs"
log "installing into $prefix"
run_logged install "$venv/bin/cmake" --install "$build"

site="$(cd "$prefix" && find lib -mindepth 2 -maxdepth 2 -type d -path 'lib/python3*/site-packages' | head -n 1)"
[ -n "$site" ] && [ -d "$prefix/$site/argus_msgs" ] || fail "no argus_msgs Python package under $prefix/lib"

{
  cat <<EOF
# Written by scripts/build_msgs.sh: the environment in which $py
# imports argus_msgs (from argus_msgs.msg import MissionMetrics). Source it (sh, bash, zsh):
#   . $prefix/setup.sh
EOF
  cat <<'EOF'
_argus_msgs_prepend() { # VAR DIR: puts DIR first in the :-list VAR, once
  eval "_argus_msgs_cur=\${$1:-}"
  case ":$_argus_msgs_cur:" in
    *":$2:"*) ;;
    *) eval "export $1=\"\$2\${_argus_msgs_cur:+:\$_argus_msgs_cur}\"" ;;
  esac
  unset _argus_msgs_cur
}
EOF
  cat <<EOF
_argus_msgs_prepend AMENT_PREFIX_PATH "$venv"
_argus_msgs_prepend AMENT_PREFIX_PATH "$prefix"
_argus_msgs_prepend PYTHONPATH "$prefix/$site"
_argus_msgs_prepend LD_LIBRARY_PATH "$prefix/lib"
unset -f _argus_msgs_prepend
export ARGUS_MSGS_PYTHON="$py"
EOF
} >"$prefix/setup.sh"

# The result, checked with the venv's python.
(
  . "$prefix/setup.sh"
  "$py" -c 'from argus_msgs.msg import MissionMetrics; from rclpy.serialization import serialize_message as s; s(MissionMetrics())'
) || fail "the installed argus_msgs does not import with $py"
log "done: . $prefix/setup.sh; then $py imports argus_msgs (\$ARGUS_MSGS_PYTHON)"
