#!/usr/bin/env bash
# The ROS developer's workspace flow, checked from a clean copy of this repository:
#   <tmp>/ws/src/salt_ros = the repository (its tracked and untracked-but-not-ignored files)
#   colcon build                           (a workspace colcon_defaults.yaml names both paths)
#   colcon build --packages-up-to salt_ros (salt_msgs must be built first)
#   source install/setup.bash; then every node executable is started the way `ros2 run` does.
# colcon comes from PyPI, pinned below, installed with --no-deps into build/colcon-pypi/ (next to
# the project's other build outputs; `make clean` removes it) and put on PYTHONPATH for the
# colcon command only. It runs with the venv's own interpreter, so the installed executables'
# first line is the venv's python, which has rclpy (docs/ros_build.md).
# Usage: tools/workspace_check.sh [VENV]   (default .venv; KEEP_WS=1 keeps the temp workspace)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
venv="$(cd "${1:-$here/.venv}" && pwd)"
py="$venv/bin/python"
t_start=$SECONDS

# colcon from PyPI: the core, ROS package types (ament_cmake, ament_python), crawling, package
# selection (--packages-up-to), `colcon list`, workspace defaults, bash setup files, the
# library-path hooks, and distlib (colcon-core needs it; the venv lacks it). EmPy, PyYAML,
# packaging, setuptools and catkin_pkg come from the venv.
pins=(
  colcon-core==0.21.3
  colcon-ros==0.5.0
  colcon-cmake==0.2.30
  colcon-python-setup-py==0.2.9
  colcon-recursive-crawl==0.2.3
  colcon-package-selection==0.2.10
  colcon-package-information==0.4.1
  colcon-parallel-executor==0.4.0
  colcon-defaults==0.2.9
  colcon-bash==0.5.0
  colcon-library-path==0.2.1
  colcon-pkg-config==0.1.0
  colcon-test-result==0.3.8
  distlib==0.4.5
)
colcon_dir="$here/build/colcon-pypi"
if [ "$(cat "$colcon_dir/.pins" 2>/dev/null)" != "${pins[*]}" ]; then
  rm -rf "$colcon_dir"
  mkdir -p "$here/build"
  "$py" -m pip install -q --disable-pip-version-check --no-deps --target "$colcon_dir" \
    "${pins[@]}" > "$here/build/colcon-pypi.log" 2>&1 \
    || { cat "$here/build/colcon-pypi.log"; echo "FAIL: pip install of colcon" >&2; exit 1; }
  echo "${pins[*]}" > "$colcon_dir/.pins"
fi
colcon() { PYTHONPATH="$colcon_dir${PYTHONPATH:+:$PYTHONPATH}" "$py" -m colcon "$@"; }

tmp="$(mktemp -d -t salt_ws.XXXXXX)"
if [ -z "${KEEP_WS:-}" ]; then trap 'rm -rf "$tmp"' EXIT; else echo "workspace: $tmp"; fi
ws="$tmp/ws"
src="$ws/src/salt_ros"
mkdir -p "$src"
if git -C "$here" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  # What a clone holds (plus new files not yet committed), never .venv, build/ or other outputs.
  (cd "$here" && git ls-files -co --exclude-standard -z \
    | tar --null --ignore-failed-read -T - -cf - 2>/dev/null) | tar -xf - -C "$src"
else
  tar -C "$here" --exclude=./.venv --exclude=./build --exclude=./install --exclude=./log \
    --exclude=./mutants --exclude=./artifacts --exclude='*.egg-info' --exclude=__pycache__ \
    -cf - . | tar -xf - -C "$src"
fi

cd "$ws"
export COLCON_HOME="$tmp/colcon_home"  # no user-wide defaults or metadata
export CMAKE_PREFIX_PATH="$venv" AMENT_PREFIX_PATH="$venv"

# 1. Discovery. colcon stops crawling at a folder that holds a package, so a bare `colcon list`
# finds salt_ros only; the workspace's colcon_defaults.yaml adds the nested msg_defs/.
plain="$(colcon list --names-only | sort | tr '\n' ' ')"
echo "colcon list, no defaults file: $plain"
cat > colcon_defaults.yaml <<'YAML'
# Both packages of src/salt_ros: the crawl does not descend into the salt_ros package folder.
list: {base-paths: [src, src/salt_ros/msg_defs]}
build: {base-paths: [src, src/salt_ros/msg_defs]}
test: {base-paths: [src, src/salt_ros/msg_defs]}
YAML
found="$(colcon list --names-only | sort | tr '\n' ' ')"
echo "colcon list, with colcon_defaults.yaml: $found"
[ "$found" = "salt_msgs salt_ros " ] || { echo "FAIL: colcon finds '$found'" >&2; exit 1; }

# 2. Build salt_ros and what it depends on; salt_msgs must finish before salt_ros starts.
t_build=$SECONDS
colcon build --packages-up-to salt_ros --event-handlers console_direct- console_start_end+ \
  > "$tmp/build.log" 2>&1 || { cat "$tmp/build.log"; echo "FAIL: colcon build" >&2; exit 1; }
build_s=$((SECONDS - t_build))
cat "$tmp/build.log"
order="$(grep -oE '^(Starting >>>|Finished <<<) salt_(msgs|ros)' "$tmp/build.log" | tr '\n' ',')"
want="Starting >>> salt_msgs,Finished <<< salt_msgs,Starting >>> salt_ros,Finished <<< salt_ros,"
[ "$order" = "$want" ] || { echo "FAIL: build order was '$order'" >&2; exit 1; }

# 3. Use the install space as a ROS user does: source it, find the package by the ament index,
# run <prefix>/lib/salt_ros/<node>. The PyPI wheels' bootstrapper re-executes python with
# LD_LIBRARY_PATH built from a set (random order), so <venv>/lib, which holds the venv's own
# salt_msgs build, may come before the workspace's libraries. Order it as a ROS overlay would
# (workspace first) and tell the bootstrapper it is done.
set +u
# shellcheck disable=SC1091
source install/setup.bash
set -u
site="$venv/lib/python3.11/site-packages"
wheel_libs="$(find "$site" -maxdepth 1 -type d -name 'ros_*.libs' | sort | tr '\n' ':')"
export LD_LIBRARY_PATH="${LD_LIBRARY_PATH:+$LD_LIBRARY_PATH:}$venv/lib:${wheel_libs%:}"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$((RANDOM % 100 + 1))}"
"$py" "$src/tools/workspace_probe.py" --install "$ws/install" --src "$src"
echo "workspace check: OK (colcon build ${build_s} s, total $((SECONDS - t_start)) s)"
