"""colcon builds src/ as a ROS user's workspace, and the shipped launch file is well formed.

One ``colcon build --merge-install`` of a copy of src/ into a temporary workspace
(scripts/colcon-build.sh, the same as ``make colcon``; about 20-60 s on the 2-core machine,
depending on its load), then, from its ``install/`` after ``source install/setup.bash``:

* every package was built as ament_python (colcon falls back to plain ``python``, silently,
  when catkin_pkg rejects a package.xml; then no AMENT_PREFIX_PATH hook is installed);
* the ament index lists the suite's packages under ``install/``;
* ``lib/snake_study/snake-experiment`` (where setup.cfg installs the scripts) runs
  (``--help``: a real run would first compile the numba kernels of the new copy, minutes) from
  the workspace's copy of the code;
* config/ and launch/ are installed into ``share/snake_bringup``, and the share lookup finds
  them from the install without AMENT_PREFIX_PATH.

launch/snake.launch.py cannot be run here (``launch`` and ``launch_ros`` are not on PyPI): it is
compiled, and the executables and node names it uses are checked against the installed suite
and config/snake.yaml. Skipped, with the reason, only when colcon is not installed.
"""

from __future__ import annotations

import ast
import filecmp
import json
import os
import py_compile
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

PKGS = ["snake_model", "snake_bag", "snake_msgs_py", "snake_node_kit", "snake_sim",
        "snake_controller", "snake_tools", "snake_gym", "snake_study", "snake_bringup"]
REPO = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)
COLCON = PREFIX / "bin" / "colcon"
LAUNCH = REPO / "launch" / "snake.launch.py"
BUILD_TIMEOUT_S = 240.0

pytestmark = pytest.mark.timeout(BUILD_TIMEOUT_S + 60.0)


def clean_env() -> dict[str, str]:
    """This environment without the ROS and Python paths that sourcing a workspace sets."""
    env = dict(os.environ)
    for name in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH", "CMAKE_PREFIX_PATH"):
        env.pop(name, None)
    return env


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A colcon workspace holding a merged install of src/ (built once for this module)."""
    if not COLCON.is_file():
        pytest.skip(f"colcon is not installed in this venv ({COLCON} missing); it comes with "
                    "colcon-common-extensions from requirements.txt: run `make venv`")
    ws = tmp_path_factory.mktemp("colcon") / "ws"
    done = subprocess.run(["bash", str(REPO / "scripts" / "colcon-build.sh"), sys.prefix,
                           str(ws)], capture_output=True, text=True, env=clean_env(),
                          timeout=BUILD_TIMEOUT_S, check=False)
    assert done.returncode == 0, f"colcon build failed:\n{done.stdout}\n{done.stderr}"
    return ws


def sourced(ws: Path, command: str) -> subprocess.CompletedProcess:
    """Run ``command`` in bash after ``source install/setup.bash`` of ``ws``."""
    return subprocess.run(["bash", "-c", f"source install/setup.bash && {command}"], cwd=ws,
                          capture_output=True, text=True, env=clean_env(), timeout=120,
                          check=False)


def test_every_package_is_built_as_ament_python(workspace: Path) -> None:
    for pkg in PKGS:
        hook = workspace / "install" / "share" / pkg / "hook" / "ament_prefix_path.dsv"
        assert hook.is_file(), (
            f"{pkg} was not built as ament_python (no {hook}); "
            f"see {workspace}/log/latest_build/logger_all.log")


def test_the_ament_index_of_the_install_lists_the_five_packages(workspace: Path) -> None:
    code = ("from ament_index_python.packages import get_packages_with_prefixes as g; "
            "import json; print(json.dumps(g()))")
    done = sourced(workspace, f"{sys.executable} -c '{code}'")
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout)
    install = str(workspace / "install")
    assert {pkg: found.get(pkg) for pkg in PKGS} == {pkg: install for pkg in PKGS}


def test_snake_experiment_runs_from_the_install(workspace: Path) -> None:
    exe = workspace / "install" / "lib" / "snake_study" / "snake-experiment"
    assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing"
    done = sourced(workspace, f"{exe} --help")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: snake-experiment"), done.stdout
    # the workspace's copy of the code, not the venv's
    where = sourced(workspace, f"{sys.executable} -c 'import snake_study.experiment as m; "
                               "print(m.__file__)'")
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(workspace / "install"), where.stdout


def test_config_and_launch_are_installed_and_found_without_export(workspace: Path) -> None:
    install = workspace / "install"
    shared = install / "share" / "snake_bringup"
    assert filecmp.cmp(shared / "config" / "snake.yaml", REPO / "config" / "snake.yaml",
                       shallow=False)
    assert filecmp.cmp(shared / "launch" / "snake.launch.py", LAUNCH, shallow=False)
    site = install / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / \
        "site-packages"
    env = clean_env()
    env["PYTHONPATH"] = str(site)
    code = ("from snake_node_kit import share; "
            "print(share.share_file('snake_bringup', 'config/snake.yaml'))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    assert Path(done.stdout.strip()) == shared.resolve() / "config" / "snake.yaml"


# ------------------------------------------------------------------------- the launch file


def launch_nodes() -> list[dict[str, str]]:
    """The constant keyword arguments package/executable/name of every ``Node(...)`` call."""
    nodes = []
    for call in ast.walk(ast.parse(LAUNCH.read_text())):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            nodes.append({k.arg: k.value.value for k in call.keywords
                          if k.arg in ("package", "executable", "name")
                          and isinstance(k.value, ast.Constant)})
    return nodes


def test_the_launch_file_compiles(tmp_path: Path) -> None:
    py_compile.compile(str(LAUNCH), cfile=str(tmp_path / "snake.launch.pyc"), doraise=True)
    assert "def generate_launch_description" in LAUNCH.read_text()


def test_the_launch_file_starts_installed_executables_with_the_config_node_names() -> None:
    nodes = launch_nodes()
    assert {(n["package"], n["executable"]) for n in nodes} == {
        ("snake_sim", "simulator"), ("snake_controller", "controller"),
        ("snake_controller", "manipulability"), ("snake_tools", "snake-record"),
        ("snake_bringup", "snake-goal"), ("snake_bringup", "snake-realtime"),
        ("snake_tools", "snake-foxglove")}
    for n in nodes:
        exe = PREFIX / "lib" / n["package"] / n["executable"]
        assert exe.is_file(), f"launch file starts {n}, but {exe} is not installed"
    sections = set(yaml.safe_load((REPO / "config" / "snake.yaml").read_text()))
    named = {f"/**/{n['name']}" for n in nodes if "name" in n and n["executable"] != "snake-goal"}
    assert named == {"/**/simulator", "/**/controller", "/**/manipulability", "/**/recorder",
                     "/**/foxglove"}
    assert named <= sections, f"nodes without a section in config/snake.yaml: {named - sections}"


def test_the_launch_file_is_installed_with_snake_bringup() -> None:
    installed = PREFIX / "share" / "snake_bringup" / "launch" / "snake.launch.py"
    assert installed.is_file() and filecmp.cmp(installed, LAUNCH, shallow=False), (
        f"{installed} missing or stale: run `make venv`")
