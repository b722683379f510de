"""The packages are installed into the running venv the way ROS 2 tools expect.

These tests run under the venv's python (``make test``). They check the installed copy, not
the source tree: imports come from site-packages, the ament index finds each package under
``sys.prefix``, ``share/<pkg>/package.xml`` is there, and ``ros2 run PKG EXE`` would find every
console script under ``<prefix>/lib/<pkg>/``.
"""

from __future__ import annotations

import filecmp
import importlib
import os
import sys
import sysconfig
import xml.etree.ElementTree as ET
from importlib.metadata import distribution
from pathlib import Path

import pytest

PKGS = ["snake_model", "snake_bag", "snake_msgs_py", "snake_node_kit", "snake_sim",
        "snake_controller", "snake_tools", "snake_gym", "snake_study", "snake_bringup"]
REPO = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)
REINSTALL_HINT = "the venv holds a stale install: run `make venv` (or `make test`)"


def console_scripts(pkg: str) -> list[str]:
    dist = distribution(pkg)
    return sorted(ep.name for ep in dist.entry_points if ep.group == "console_scripts")


@pytest.fixture
def ament_prefix(monkeypatch: pytest.MonkeyPatch) -> Path:
    """AMENT_PREFIX_PATH pointing at this venv only, as ``make test`` sets it."""
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))
    return PREFIX


def test_running_inside_a_venv() -> None:
    assert sys.prefix != sys.base_prefix, "tests must run under the project venv's python"


@pytest.mark.parametrize("pkg", PKGS)
def test_imports_from_installed_copy(pkg: str) -> None:
    module = importlib.import_module(pkg)
    purelib = Path(sysconfig.get_paths()["purelib"]).resolve()
    location = Path(module.__file__).resolve()
    assert location.is_relative_to(purelib), (
        f"{pkg} imported from {location}, not from the venv's site-packages {purelib} "
        "(an editable install or src/ on sys.path would hide packaging faults)"
    )


@pytest.mark.parametrize("pkg", PKGS)
def test_ament_index_finds_package(pkg: str, ament_prefix: Path) -> None:
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    assert Path(get_package_prefix(pkg)) == ament_prefix
    share = Path(get_package_share_directory(pkg))
    assert share == ament_prefix / "share" / pkg
    marker = ament_prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg
    assert marker.is_file()


def test_make_test_sets_ament_prefix_path() -> None:
    """Under ``make test`` the environment itself (not only the fixture) points at the venv."""
    entries = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    assert entries, "AMENT_PREFIX_PATH is not set; run the tests with `make test`"
    assert Path(entries[0]).resolve() == PREFIX.resolve()


@pytest.mark.parametrize("pkg", PKGS)
def test_package_xml_installed(pkg: str) -> None:
    path = PREFIX / "share" / pkg / "package.xml"
    assert path.is_file(), f"{path} missing"
    root = ET.parse(path).getroot()
    assert root.tag == "package"
    assert root.get("format") == "3"
    assert root.findtext("name") == pkg
    assert root.findtext("version") == distribution(pkg).version
    assert root.findtext("license") == "Apache-2.0"
    assert root.findtext("export/build_type") == "ament_python"
    maintainer = root.find("maintainer")
    assert maintainer is not None and maintainer.get("email") == "maintainers@example.org"


def test_snake_model_has_no_ros_dependency() -> None:
    root = ET.parse(PREFIX / "share" / "snake_model" / "package.xml").getroot()
    deps = {e.text for e in root.iter() if e.tag.endswith("depend") and e.tag != "test_depend"}
    # the physics imports no ROS package and draws nothing: only numpy, scipy, numba and PyYAML
    assert deps == {"python3-numpy", "python3-scipy", "python3-numba", "python3-yaml"}


def test_snake_model_has_no_console_scripts() -> None:
    assert console_scripts("snake_model") == []


def test_snake_controller_does_not_depend_on_the_simulator() -> None:
    """The controller and the simulator are peers; only the packages on top (snake_study,
    snake_bringup) depend on both."""
    for pkg, peer in (("snake_controller", "snake_sim"), ("snake_sim", "snake_controller")):
        root = ET.parse(PREFIX / "share" / pkg / "package.xml").getroot()
        deps = {e.text for e in root.iter() if e.tag.endswith("depend")}
        assert peer not in deps and not {"snake_study", "snake_bringup"} & deps, (pkg,
                                                                          sorted(deps))
        src_dir = REPO / "src" / pkg / pkg
        importing = [p.name for p in src_dir.rglob("*.py")
                     if f"import {peer}" in p.read_text() or f"from {peer}" in p.read_text()]
        assert not importing, f"{pkg} imports {peer} in {importing}"


def test_snake_bringup_declares_the_start_up_commands() -> None:
    assert console_scripts("snake_bringup") == [
        "snake-bringup", "snake-composed", "snake-goal", "snake-realtime"]
    root = ET.parse(PREFIX / "share" / "snake_bringup" / "package.xml").getroot()
    deps = {e.text for e in root.iter() if e.tag == "exec_depend"}
    assert {"snake_model", "snake_sim", "snake_controller", "snake_msgs_py", "snake_tools"} <= deps
    assert not {"snake_study", "python3-matplotlib", "python3-distributed"} & deps


def test_snake_study_declares_the_offline_commands() -> None:
    assert console_scripts("snake_study") == [
        "snake-experiment", "snake-maps", "snake-report", "snake-sweep"]
    root = ET.parse(PREFIX / "share" / "snake_study" / "package.xml").getroot()
    deps = {e.text for e in root.iter() if e.tag == "exec_depend"}
    assert {"snake_model", "snake_sim", "snake_controller", "snake_bag"} <= deps
    assert not {"rclpy", "snake_bringup", "snake_tools"} & deps


def test_bringup_finds_the_installed_snake_yaml(ament_prefix: Path) -> None:
    """``snake-bringup`` without --config uses share/snake_bringup/config/snake.yaml."""
    from snake_bringup.bringup import default_config_path

    path = default_config_path()
    assert path == ament_prefix / "share" / "snake_bringup" / "config" / "snake.yaml"
    assert filecmp.cmp(path, REPO / "config" / "snake.yaml", shallow=False)


@pytest.mark.parametrize("pkg", PKGS)
def test_console_scripts_resolve_like_ros2_run(pkg: str, ament_prefix: Path) -> None:
    """Emulate ``ros2 run PKG EXE``: ament prefix, then the executable file lib/PKG/EXE."""
    from ament_index_python.packages import get_package_prefix

    libdir = Path(get_package_prefix(pkg)) / "lib" / pkg
    names = console_scripts(pkg)
    for name in names:
        exe = libdir / name
        assert exe.is_file(), f"`ros2 run {pkg} {name}` would not find {exe}"
        assert os.access(exe, os.X_OK), f"{exe} is not executable"
        assert exe.resolve() == (PREFIX / "bin" / name).resolve()
        shebang = exe.read_text().splitlines()[0]
        assert shebang.startswith("#!") and str(PREFIX) in shebang, shebang
    if libdir.exists():
        extra = sorted(p.name for p in libdir.iterdir() if p.name not in names)
        assert not extra, f"stale entries in {libdir}: {extra}"


@pytest.mark.parametrize("pkg", PKGS)
def test_installed_modules_match_source(pkg: str) -> None:
    """The installed copy is the current src/ tree (the install stamp re-ran after edits)."""
    src_dir = REPO / "src" / pkg / pkg
    module = importlib.import_module(pkg)
    installed_dir = Path(module.__file__).resolve().parent
    src_files = {p.relative_to(src_dir) for p in src_dir.rglob("*.py") if p.is_file()}
    installed = {p.relative_to(installed_dir) for p in installed_dir.rglob("*.py")}
    assert src_files, f"no python files under {src_dir}"
    assert src_files == installed, REINSTALL_HINT
    differing = [str(rel) for rel in sorted(src_files)
                 if not filecmp.cmp(src_dir / rel, installed_dir / rel, shallow=False)]
    assert not differing, f"{REINSTALL_HINT}; differing: {differing}"


@pytest.mark.parametrize("pkg", PKGS)
def test_package_config_installed(pkg: str) -> None:
    """Files in src/<pkg>/config/ (when the folder exists) are installed into share/<pkg>/config."""
    config = REPO / "src" / pkg / "config"
    files = sorted(p.name for p in config.glob("*") if p.is_file()) if config.is_dir() else []
    installed_dir = PREFIX / "share" / pkg / "config"
    installed = sorted(p.name for p in installed_dir.glob("*")) if installed_dir.is_dir() else []
    assert installed == files, REINSTALL_HINT


def test_venv_is_hidden_from_colcon() -> None:
    if PREFIX.resolve() != (REPO / ".venv").resolve():
        pytest.skip(f"not the repository's .venv ({PREFIX}); COLCON_IGNORE is its concern")
    assert (PREFIX / "COLCON_IGNORE").is_file()
