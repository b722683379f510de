"""Where the suite's packages are installed: prefix, share folder, ``lib/<pkg>`` executables.

The ament layout of an installed package ``PKG`` under a prefix ``P`` (a venv, a colcon
``install/`` folder, ``/opt/ros/jazzy``)::

    P/share/ament_index/resource_index/packages/PKG    marker file (the ament index)
    P/share/PKG/                                       package.xml, config/, launch/
    P/lib/PKG/EXE                                      what ``ros2 run PKG EXE`` starts

The prefix of ``PKG`` is the first of these candidates that holds its marker:

1. every entry of ``AMENT_PREFIX_PATH``, in order (what ``ament_index_python`` and ``ros2 run``
   use; set by ``source install/setup.bash`` or ``/opt/ros/jazzy/setup.bash``);
2. the folders above the installed Python package ``PKG`` itself (``P/lib/python3.X/
   site-packages/PKG`` lies under ``P`` for a pip install into a venv and for colcon, merged or
   isolated), so a command run from a venv finds its share without any export;
3. ``sys.prefix`` (the running Python's environment).

No ROS package is imported: this module only looks at files.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Mapping
from pathlib import Path

__all__ = [
    "ShareNotFoundError",
    "INDEX_DIR",
    "candidate_prefixes",
    "package_prefix",
    "package_share",
    "share_file",
    "executable",
    "ros_environment",
]

#: Folder of the ament index's package markers, relative to a prefix.
INDEX_DIR = Path("share") / "ament_index" / "resource_index" / "packages"

#: What the user can do when a package or one of its files is not found.
FIX_HINT = (
    "install the suite into this Python's environment (`make venv` in the repository), or "
    "source the setup script of a colcon workspace that built it (`source install/setup.bash`), "
    "or set AMENT_PREFIX_PATH to the prefix it is installed in"
)


class ShareNotFoundError(FileNotFoundError):
    """A package of the suite, or a file of its share folder, is not installed where looked."""


def _ament_prefix_path(env: Mapping[str, str]) -> list[Path]:
    return [Path(p) for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]


def _module_parents(pkg: str) -> list[Path]:
    """Folders above the importable package ``pkg`` (nearest first); [] if it is not importable."""
    try:
        spec = importlib.util.find_spec(pkg)
    except (ImportError, ValueError):
        return []
    if spec is None:
        return []
    locations = list(spec.submodule_search_locations or [])
    if not locations and spec.origin:
        locations = [os.path.dirname(spec.origin)]
    parents: list[Path] = []
    for location in locations:
        parents.extend(Path(location).resolve().parents)
    return parents


def candidate_prefixes(pkg: str, env: Mapping[str, str] | None = None) -> list[Path]:
    """The prefixes searched for ``pkg``, in order, without duplicates (see the module doc).

    Args:
        pkg: package name, e.g. ``"snake_bringup"``.
        env: environment to read ``AMENT_PREFIX_PATH`` from (default: ``os.environ``).
    """
    env = os.environ if env is None else env
    found: list[Path] = []
    for prefix in [*_ament_prefix_path(env), *_module_parents(pkg), Path(sys.prefix)]:
        if prefix not in found:
            found.append(prefix)
    return found


def _searched(pkg: str, env: Mapping[str, str]) -> str:
    value = env.get("AMENT_PREFIX_PATH", "")
    ament = f"AMENT_PREFIX_PATH={value!r}" if value else "AMENT_PREFIX_PATH unset"
    own = [str(p) for p in candidate_prefixes(pkg, env) if p not in _ament_prefix_path(env)]
    where = ", ".join(own) if own else "none"
    return f"{ament}; folders above the installed package and sys.prefix: {where}"


def package_prefix(pkg: str, env: Mapping[str, str] | None = None) -> Path:
    """The install prefix of ``pkg``: the first candidate prefix holding its ament index marker.

    Raises:
        ShareNotFoundError: no candidate holds ``share/ament_index/resource_index/packages/pkg``;
            the message lists what was searched and what to do.
    """
    env = os.environ if env is None else env
    for prefix in candidate_prefixes(pkg, env):
        if (prefix / INDEX_DIR / pkg).is_file():
            return prefix
    raise ShareNotFoundError(
        f"package {pkg!r} is not in the ament index of any install prefix "
        f"(looked for {INDEX_DIR / pkg} under: {_searched(pkg, env)}); {FIX_HINT}"
    )


def package_share(pkg: str, env: Mapping[str, str] | None = None) -> Path:
    """``<prefix>/share/<pkg>``, the share folder of ``pkg`` (config, launch, package.xml).

    Raises:
        ShareNotFoundError: as :func:`package_prefix`, or the folder itself is missing.
    """
    share = package_prefix(pkg, env) / "share" / pkg
    if not share.is_dir():
        raise ShareNotFoundError(
            f"package {pkg!r} is in the ament index but its share folder {share} is missing "
            f"(a broken install); reinstall it: {FIX_HINT}"
        )
    return share


def share_file(pkg: str, relative: str | Path, env: Mapping[str, str] | None = None) -> Path:
    """The installed file ``<prefix>/share/<pkg>/<relative>``, e.g. ``config/snake.yaml``.

    Raises:
        ShareNotFoundError: the package is not found (see :func:`package_prefix`), or it is but
            the file is not in its share folder (an install older than the file).
    """
    path = package_share(pkg, env) / relative
    if not path.is_file():
        raise ShareNotFoundError(
            f"{relative} is not installed with {pkg!r} (no file {path}); the install is older "
            f"than the file or incomplete: reinstall the package ({FIX_HINT})"
        )
    return path


def executable(pkg: str, name: str, env: Mapping[str, str] | None = None) -> Path:
    """The executable ``<prefix>/lib/<pkg>/<name>`` that ``ros2 run <pkg> <name>`` would start.

    Raises:
        ShareNotFoundError: the package is not found, or it has no executable file of that name.
    """
    path = package_prefix(pkg, env) / "lib" / pkg / name
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise ShareNotFoundError(
            f"package {pkg!r} has no executable {name!r} (no executable file {path}); "
            f"reinstall it ({FIX_HINT})"
        )
    return path


def ros_environment(packages: list[str] | tuple[str, ...],
                    env: Mapping[str, str] | None = None) -> dict[str, str]:
    """A copy of ``env`` whose ``AMENT_PREFIX_PATH`` also holds the prefixes of ``packages``.

    For child processes: with it, ament index look-ups in a child (``ros2 run``,
    ``get_package_share_directory``) find the suite even when the parent was started without
    the variable. Entries already there keep their order and precedence; missing prefixes are
    appended. Packages that are not found are left out (the child reports them itself).
    """
    out = dict(os.environ if env is None else env)
    entries = _ament_prefix_path(out)
    for pkg in packages:
        try:
            prefix = package_prefix(pkg, out)
        except ShareNotFoundError:
            continue
        if prefix not in entries:
            entries.append(prefix)
    if entries:
        out["AMENT_PREFIX_PATH"] = os.pathsep.join(str(p) for p in entries)
    return out
