#!/usr/bin/env bash
# Build and install the salt_msgs interface package (msg_defs/) into a virtual environment,
# with the ROS 2 Jazzy wheels from PyPI (no ROS install needed). The venv's prefix is laid out
# like a ROS prefix by those wheels, so the messages' Python package lands in site-packages and
# their typesupport libraries in <venv>/lib, which the wheels' bootstrapper already puts on the
# library path. On a ROS 2 install use colcon instead (see the README).
set -euo pipefail
venv="$(cd "${1:-.venv}" && pwd)"
here="$(cd "$(dirname "$0")/.." && pwd)"
build="$here/build/salt_msgs"
mkdir -p "$build"
export CMAKE_PREFIX_PATH="$venv" AMENT_PREFIX_PATH="$venv"
cmake -S "$here/msg_defs" -B "$build" -DCMAKE_INSTALL_PREFIX="$venv" \
  -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release \
  > "$build.configure.log" 2>&1 || { mkdir -p "$build"; cat "$build.configure.log"; exit 1; }
cmake --build "$build" -j 2 > "$build.build.log" 2>&1 || { cat "$build.build.log"; exit 1; }
cmake --install "$build" > "$build.install.log" 2>&1 || { cat "$build.install.log"; exit 1; }
"$venv/bin/python" -c "import salt_msgs.msg, salt_msgs.srv, salt_msgs.action" \
  || { echo "salt_msgs built but does not import" >&2; exit 1; }
echo "salt_msgs installed into $venv"
