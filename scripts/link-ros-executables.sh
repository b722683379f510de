#!/usr/bin/env bash
# Give pip-installed ament_python packages the layout `ros2 run PKG EXE` expects.
#
# pip puts console scripts into <venv>/bin; `ros2 run` looks for <prefix>/lib/PKG/EXE, where
# prefix comes from the ament index (AMENT_PREFIX_PATH). For every console script of each
# installed distribution PKG this creates <venv>/lib/PKG/EXE -> ../../bin/EXE (relative symlink)
# and removes links there that no longer match a console script.
#
# Usage: scripts/link-ros-executables.sh VENV_DIR PKG [PKG ...]
set -euo pipefail

if [[ $# -lt 2 ]]; then
    echo "usage: $0 VENV_DIR PKG [PKG ...]" >&2
    exit 2
fi
venv=$1
shift

# -c rather than a script on stdin: the ROS wheels' bootstrap .pth re-executes the interpreter.
code=$(cat <<'PY'
import os
import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

prefix = Path(sys.prefix)
bindir = Path(os.path.dirname(sys.executable))
status = 0
for pkg in sys.argv[1:]:
    try:
        dist = distribution(pkg)
    except PackageNotFoundError:
        print(f"link-ros-executables: {pkg} is not installed in {prefix}", file=sys.stderr)
        status = 1
        continue
    names = sorted({ep.name for ep in dist.entry_points if ep.group == "console_scripts"})
    libdir = prefix / "lib" / pkg
    libdir.mkdir(parents=True, exist_ok=True)
    # Drop stale links (a console script that was renamed or removed).
    for entry in libdir.iterdir():
        if entry.is_symlink() and entry.name not in names:
            entry.unlink()
    for name in names:
        target = bindir / name
        if not target.is_file():
            print(f"link-ros-executables: {target} missing (console script of {pkg})",
                  file=sys.stderr)
            status = 1
            continue
        link = libdir / name
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(os.path.relpath(target, libdir))
        print(f"link-ros-executables: {link.relative_to(prefix)} -> {os.readlink(link)}")
sys.exit(status)
PY
)
exec "$venv/bin/python" -c "$code" "$@"
