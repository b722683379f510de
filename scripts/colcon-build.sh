#!/usr/bin/env bash
# Build src/ with `colcon build --merge-install` in a new workspace, as a user of a ROS install would.
#
# Copies src/ (symlinked folders such as snake_bringup/config and launch resolved, no build
# artefacts) into WORKSPACE/src, runs the venv's colcon there (which runs setup.py with the
# venv's python and setuptools) with AMENT_PREFIX_PATH unset, so that the venv's own install of
# the suite is no underlay. First checks that colcon takes every package for ament_python:
# colcon silently builds a package as plain `python` when its package.xml fails catkin_pkg's
# checks, and then installs no AMENT_PREFIX_PATH hook (`source install/setup.bash` would not
# make the package visible to `ros2 run`).
#
# Usage: scripts/colcon-build.sh VENV_DIR WORKSPACE     (WORKSPACE must not exist or be empty)
set -euo pipefail

if [[ $# -ne 2 ]]; then
    echo "usage: $0 VENV_DIR WORKSPACE" >&2
    exit 2
fi
venv=$(cd "$1" && pwd)
ws=$2
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
colcon="$venv/bin/colcon"
if [[ ! -x $colcon ]]; then
    echo "colcon-build: $colcon not found: colcon-common-extensions is in requirements.txt;" \
         "run \`make venv\`" >&2
    exit 2
fi
if [[ -e $ws && -n $(ls -A "$ws") ]]; then
    echo "colcon-build: workspace $ws exists and is not empty" >&2
    exit 2
fi
mkdir -p "$ws/src"
ws=$(cd "$ws" && pwd)
# -L: copy what the symlinks point at (config/, launch/ of snake_bringup)
cp -RL "$repo/src/." "$ws/src/"
find "$ws/src" \( -name build -o -name '*.egg-info' -o -name __pycache__ \) -prune \
    -exec rm -rf {} +

cd "$ws"
# `colcon list` prints "NAME PATH (TYPE)": every package must be ament_python (checked before the
# build; catkin_pkg's complaint is in colcon's warning on stderr)
types=$(env -u AMENT_PREFIX_PATH "$colcon" list --base-paths src)
bad=$(grep -v '(ros.ament_python)$' <<<"$types" || true)
if [[ -n $bad ]]; then
    echo "colcon-build: colcon would not build these as ament_python (catkin_pkg rejected" \
         "their package.xml: see the warning above):" >&2
    echo "$bad" >&2
    exit 1
fi

env -u AMENT_PREFIX_PATH -u COLCON_PREFIX_PATH -u PYTHONPATH \
    "$colcon" build --merge-install --event-handlers console_cohesion- console_direct- \
    console_start_end+ summary+
echo "colcon-build: workspace $ws; use it with: source $ws/install/setup.bash"
