"""The suite finds its share without exports (snake_node_kit.share), and says what to do otherwise.

* Without ``AMENT_PREFIX_PATH`` every package's prefix is the venv it is installed in (found
  from the installed Python package), with its share folder, shipped config and ``lib/<pkg>``
  executables; with the variable set, its entries come first, as for ``ros2 run``.
* A missing package, share folder or file raises :class:`ShareNotFoundError` naming what was
  searched and the fix (``make venv``, ``source install/setup.bash``, ``AMENT_PREFIX_PATH``).
* ``.venv/bin/snake-bringup`` runs a short (3 s) recorded session with ``AMENT_PREFIX_PATH`` removed
  from its environment, and without any installed share it fails with that message, exit 2.
"""

from __future__ import annotations

import filecmp
import os
import sys
from pathlib import Path

import pytest

from snake_node_kit import share

PKGS = ["snake_model", "snake_bag", "snake_msgs_py", "snake_node_kit", "snake_sim",
        "snake_controller", "snake_tools", "snake_gym", "snake_study", "snake_bringup"]
REPO = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)


def fake_prefix(root: Path, pkg: str, files: dict[str, str] | None = None) -> Path:
    """A prefix ``root`` holding ``pkg``'s ament index marker and the given share files."""
    (root / share.INDEX_DIR).mkdir(parents=True, exist_ok=True)
    (root / share.INDEX_DIR / pkg).write_text("")
    for relative, text in (files or {}).items():
        path = root / "share" / pkg / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


@pytest.mark.parametrize("pkg", PKGS)
def test_without_ament_prefix_path_the_installed_venv_is_the_prefix(pkg: str) -> None:
    assert share.package_prefix(pkg, env={}).resolve() == PREFIX.resolve()
    assert share.package_share(pkg, env={}).resolve() == (PREFIX / "share" / pkg).resolve()
    assert share.share_file(pkg, "package.xml", env={}).is_file()


def test_without_ament_prefix_path_the_shipped_config_and_executables_are_found() -> None:
    path = share.share_file("snake_bringup", Path("config") / "snake.yaml", env={})
    assert filecmp.cmp(path, REPO / "config" / "snake.yaml", shallow=False)
    exe = share.executable("snake_study", "snake-experiment", env={})
    assert exe == share.package_prefix("snake_study", env={}) / "lib" / "snake_study" / \
        "snake-experiment"
    assert os.access(exe, os.X_OK)


def test_ament_prefix_path_is_honoured_first(tmp_path: Path) -> None:
    other = fake_prefix(tmp_path / "other", "snake_bringup", {"config/snake.yaml": "x: 1\n"})
    empty = tmp_path / "empty"
    empty.mkdir()
    env = {"AMENT_PREFIX_PATH": os.pathsep.join([str(empty), str(other)])}
    assert share.candidate_prefixes("snake_bringup", env)[:2] == [empty, other]
    assert share.package_prefix("snake_bringup", env) == other
    assert share.share_file("snake_bringup", "config/snake.yaml", env).read_text() == "x: 1\n"
    # a package the variable does not hold is still found where it is installed
    assert share.package_prefix("snake_sim", env).resolve() == PREFIX.resolve()


def test_a_missing_package_names_what_was_searched_and_the_fix() -> None:
    with pytest.raises(share.ShareNotFoundError, match=r"package 'no_such_pkg' is not in the "
                       r"ament index.*AMENT_PREFIX_PATH unset.*make venv.*install/setup\.bash"):
        share.package_share("no_such_pkg", env={})
    with pytest.raises(share.ShareNotFoundError, match=r"AMENT_PREFIX_PATH='/nowhere'"):
        share.package_prefix("no_such_pkg", env={"AMENT_PREFIX_PATH": "/nowhere"})


def test_a_missing_share_folder_file_or_executable_says_reinstall(tmp_path: Path) -> None:
    bare = fake_prefix(tmp_path / "bare", "no_such_pkg")
    env = {"AMENT_PREFIX_PATH": str(bare)}
    with pytest.raises(share.ShareNotFoundError, match=r"share folder .* is missing.*reinstall"):
        share.package_share("no_such_pkg", env)
    with pytest.raises(share.ShareNotFoundError,
                       match=r"config/nothing\.yaml is not installed with 'snake_bringup'.*"
                             r"reinstall the package"):
        share.share_file("snake_bringup", "config/nothing.yaml", env={})
    with pytest.raises(share.ShareNotFoundError, match=r"no executable 'nothing'"):
        share.executable("snake_bringup", "nothing", env={})


def test_ros_environment_appends_missing_prefixes_only() -> None:
    env = share.ros_environment(PKGS, {"PATH": "/bin"})
    assert Path(env["AMENT_PREFIX_PATH"]).resolve() == PREFIX.resolve()
    assert env["PATH"] == "/bin"
    env = share.ros_environment(PKGS, {"AMENT_PREFIX_PATH": "/opt/ros/jazzy"})
    first, *rest = env["AMENT_PREFIX_PATH"].split(os.pathsep)
    assert first == "/opt/ros/jazzy" and [Path(p).resolve() for p in rest] == [PREFIX.resolve()]
    same = {"AMENT_PREFIX_PATH": str(PREFIX)}
    assert share.ros_environment(PKGS, same) == same
    # a package that is nowhere adds nothing (the child reports it)
    assert "AMENT_PREFIX_PATH" not in share.ros_environment(["no_such_pkg"], {})


def test_bringup_without_a_share_says_what_to_do(monkeypatch, capsys, tmp_path: Path) -> None:
    from snake_bringup import bringup

    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    monkeypatch.setattr(share, "candidate_prefixes", lambda pkg, env=None: [tmp_path])
    assert bringup.main(["--duration", "1", "--no-record"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("snake-bringup: error: no --config FILE given, and the shipped "
                          "parameter file is not found: package 'snake_bringup'"), err
    assert "make venv" in err and "source install/setup.bash" in err, err


def test_bringup_from_the_venv_runs_without_ament_prefix_path(tmp_path: Path) -> None:
    rp = pytest.importorskip("rosproc")
    pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")
    exe = PREFIX / "bin" / "snake-bringup"
    assert exe.is_file(), f"{exe} missing: run `make venv`"
    suite = rp.Suite(f"{__name__}.no_export", tmp_path)
    env = suite.env()
    env.pop("AMENT_PREFIX_PATH")
    bag = tmp_path / "bag"
    p = rp.RosProcess([exe, "--duration", "3", "--record", str(bag),
                       "--log-dir", str(tmp_path / "nodes")],
                      tmp_path / "bringup.log", env, "snake-bringup")
    suite.procs.append(p)
    try:
        p.start()
        rc = p.wait(180.0)
        assert rc == 0, p.output()
    finally:
        rp.close_suite(suite)
    assert (bag / "metadata.yaml").is_file(), p.output()
