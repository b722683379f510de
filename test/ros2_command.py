"""The real ROS 2 Jazzy command line (``ros2 launch / run / topic / param / service``) in tests.

ros2cli, launch and launch_ros are not on the package registries, but a checkout of their
jazzy sources with an installer sits beside the repository in ``../shared/ros2cli`` on the
machines that have it (CI does). :func:`ros2` gives the ``ros2`` executable of this venv:

* installed already (``make test`` runs the installer when the folder exists): that one;
* not installed, installer present: it is installed once (a lock file serialises concurrent
  test processes), then used;
* neither: the calling test is skipped, naming the folder it looked for.

``SNAKE_ROS2CLI_DIR`` names another installer folder (the one holding ``install.sh``).

:func:`ros2_process` starts a ``ros2 ...`` command as a :class:`rosproc.RosProcess` of a
:class:`rosproc.Suite` (its domain, its token, its log folder, its own process group, so that
:meth:`RosProcess.signal` reaches every process it starts, as a terminal's Ctrl-C does);
:func:`run_ros2` runs one to completion.

Only test code imports this module (it is not installed).
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from rosproc import RosProcess, Suite

__all__ = ["INSTALLER_DIR", "ros2", "ros2_process", "run_ros2"]

#: Where the installer of the command line is looked for.
INSTALLER_DIR = Path(os.environ.get(
    "SNAKE_ROS2CLI_DIR", Path(__file__).resolve().parents[1].parent / "shared" / "ros2cli"))


def _installed() -> Path | None:
    exe = Path(sys.executable).parent / "ros2"
    return exe if exe.is_file() and _has_launch() else None


def _has_launch() -> bool:
    import importlib.util

    return importlib.util.find_spec("ros2launch") is not None \
        and importlib.util.find_spec("launch_ros") is not None


def ros2() -> Path:
    """The ``ros2`` executable of this venv; installs it or skips the test (module doc)."""
    import pytest

    found = _installed()
    if found is not None:
        return found
    installer = INSTALLER_DIR / "install.sh"
    if not installer.is_file():
        pytest.skip(f"the ROS 2 Jazzy command line is not installed in this venv and there is "
                    f"no installer at {installer} (see the README: the ros2 command line)")
    lock = Path(tempfile.gettempdir()) / "snake-ros2cli-install.lock"
    with open(lock, "w") as fd:
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            if _installed() is None:
                done = subprocess.run(["bash", str(installer), sys.prefix], capture_output=True,
                                      text=True, timeout=600)
                if done.returncode != 0 or not done.stdout.strip().endswith("ok"):
                    raise AssertionError(f"{installer} failed:\n{done.stdout}\n{done.stderr}")
                import importlib

                importlib.invalidate_caches()
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    found = _installed()
    assert found is not None, f"{installer} ran, but no ros2 with the launch verb is installed"
    return found


def ros2_process(suite: Suite, *args: str, name: str | None = None,
                 **extra_env: str) -> RosProcess:
    """A not yet started ``ros2 ARGS...`` in ``suite`` (its domain, token and log folder)."""
    name = name or "ros2-" + "-".join(a for a in args[:2] if not a.startswith("-"))
    index = sum(1 for p in suite.procs if p.name == name)
    log = suite.log_dir / (f"{name}.log" if index == 0 else f"{name}-{index}.log")
    p = RosProcess([ros2(), *args], log, suite.env(**extra_env), name)
    suite.procs.append(p)
    return p


def run_ros2(suite: Suite, *args: str, timeout_s: float = 30.0,
             name: str | None = None) -> tuple[int, str]:
    """Run ``ros2 ARGS...`` to completion in ``suite``: (exit code, output)."""
    p = ros2_process(suite, *args, name=name).start()
    try:
        rc = p.wait(timeout_s)
    finally:
        p.stop()
    return rc, p.output()
