#!/usr/bin/env bash
# Build robust_traj_interfaces with colcon from PyPI into the project venv, which is the
# ROS prefix of the PyPI wheels (docs/ros.md). Usage: tools/build_interfaces.sh VENV
# On a real ROS 2 install use colcon directly instead (README, "On a ROS 2 Jazzy install").
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="$(cd "${1:-.venv}" && pwd)"
PY="$VENV/bin/python"
# The wheels' exported CMake files name the wheel builder's Python and numpy include
# folders; point them at this venv's.
PY_INC="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
NP_INC="$("$PY" -c 'import numpy; print(numpy.get_include())')"
{ grep -rl '/opt/python/cp311-cp311' "$VENV"/share/*/cmake/ 2>/dev/null || true; } | while read -r f; do
  sed -i -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$NP_INC#g" \
         -e "s#/opt/python/cp311-cp311/include/python3.11#$PY_INC#g" "$f"
done
export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH"
# Build out of the source tree; install merged into the venv, so the generated Python
# module and its typesupport libraries sit on the venv's own paths.
"$VENV/bin/colcon" --log-base "$VENV/ros_build/log" build \
  --base-paths robust_traj_interfaces --build-base "$VENV/ros_build/build" \
  --install-base "$VENV" --merge-install \
  --cmake-args -DPython3_EXECUTABLE="$PY" -DBUILD_TESTING=OFF \
  --event-handlers console_cohesion- summary+ status- 
