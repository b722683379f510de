"""ROS 2 parameter files checked before any node gets them (params.read_parameter_file).

``snake-bringup --config FILE`` hands the file to every node; a file rcl refuses used to show
up as a traceback in each node's log. Here every bad file gets one line naming the file and
the line, and rcl itself (``rclpy.init(--params-file)``, no node, no DDS traffic) is asked
about the same files: what is refused here, rcl refuses too, and what rcl takes is taken.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import rosproc as rp  # noqa: E402

from snake_node_kit.params import ParameterFileError, read_parameter_file  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "snake.yaml"

#: name: (file text, line named, words of the message)
BAD = {
    "syntax": ("controller:\n  ros__parameters:\n    kind: proposed\n   bad: [1, 2\n", 4,
               "YAML syntax error"),
    "tab": ("controller:\n\tros__parameters: {}\n", 2, "YAML syntax error"),
    "list_top": ("- controller\n- simulator\n", 1, "the top level must be node names mapping "
                 "to 'ros__parameters:', got a list"),
    "flat": ("kind: proposed\n", 1, "top-level key 'kind' must be a node name holding "
             "'ros__parameters:'"),
    "no_section": ("controller:\n  kind: proposed\n", 2, "'kind' under 'controller' is not in a "
                   "'ros__parameters:' section"),
    "section_on_top": ("ros__parameters:\n  a: 1\n", 1, "must be under a node name"),
    "section_not_map": ("controller:\n  ros__parameters: 3\n", 2,
                        "'ros__parameters' must map parameter names to values, got a value '3'"),
    "no_value": ("controller:\n  ros__parameters:\n    kind:\n", 3,
                 "parameter 'kind' has no value"),
    "mixed_list": ("simulator:\n  ros__parameters:\n    initial:\n      phi_rad: [0, 0.1]\n", 4,
                   "parameter 'initial.phi_rad': the values of a list must have one type, "
                   "got float, int"),
    "quoted_in_list": ("c:\n  ros__parameters:\n    a: ['1', 2]\n", 3, "got int, str"),
    "nested_list": ("c:\n  ros__parameters:\n    a: [[1], [2]]\n", 3,
                    "a list holds values only, got a list"),
    "two_documents": ("c:\n  ros__parameters: {a: 1}\n---\nd: 1\n", 3, "single document"),
}

GOOD = {
    "namespaces": "/ns:\n  controller:\n    ros__parameters:\n      kind: proposed\n"
                  "      v: [1.0, 1e-10]\n/**:\n  ros__parameters:\n    robot: {m: 1.0}\n",
    "empty_section": "controller:\n  ros__parameters: {}\n",
    "empty_list_and_map": "controller:\n  ros__parameters:\n    a: []\n    b: {}\n",
    "null_text": "controller:\n  ros__parameters:\n    kind: null\n",
    "wildcards": "/**/controller:\n  ros__parameters:\n    kind: serpenoid\n",
}


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", list(BAD))
def test_bad_files_name_the_file_and_the_line(tmp_path, name):
    text, line, words = BAD[name]
    path = _write(tmp_path, name, text)
    with pytest.raises(ParameterFileError) as exc:
        read_parameter_file(path)
    message = str(exc.value)
    assert message.startswith(f"parameter file {str(path)!r}, line {line}: "), message
    assert words in message and "\n" not in message, message


def test_shipped_and_hand_written_good_files_are_read(tmp_path):
    values = read_parameter_file(CONFIG)
    assert {"/**", "/**/simulator", "/**/controller", "/**/manipulability", "/**/recorder",
            "/**/foxglove"} <= set(values)
    assert values["/**/controller"]["kind"] in ("proposed", "ordinary", "serpenoid")
    got = read_parameter_file(_write(tmp_path, "ns", GOOD["namespaces"]))
    assert got == {"/ns/controller": {"kind": "proposed", "v": [1.0, "1e-10"]},
                   "/**": {"robot.m": 1.0}}


def test_empty_missing_and_unreadable_files(tmp_path):
    with pytest.raises(ParameterFileError, match=r"empty\.yaml': the file is empty"):
        read_parameter_file(_write(tmp_path, "empty", ""))
    with pytest.raises(ParameterFileError, match="cannot read it"):
        read_parameter_file(tmp_path / "missing.yaml")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ParameterFileError, match="cannot read it"):
        read_parameter_file(binary)


@pytest.fixture(scope="module")
def rcl_verdicts(tmp_path_factory):
    """{name: None (rcl takes it) or rcl's error}, for every BAD and GOOD file and the
    shipped one, from ``rclpy.init(--ros-args --params-file FILE)`` in a child process."""
    tmp = tmp_path_factory.mktemp("rcl")
    files = {name: _write(tmp, name, text) for name, (text, _, _) in BAD.items()}
    files.update({name: _write(tmp, name, text) for name, text in GOOD.items()})
    files["shipped"] = CONFIG
    code = (
        "import sys, json, rclpy\n"
        "from rclpy.context import Context\n"
        "out = {}\n"
        "for name, path in json.loads(sys.argv[1]).items():\n"
        "    ctx = Context()\n"
        "    try:\n"
        "        rclpy.init(args=['x', '--ros-args', '--params-file', path], context=ctx)\n"
        "        out[name] = None\n"
        "        rclpy.try_shutdown(context=ctx)\n"
        "    except Exception as exc:\n"
        "        out[name] = str(exc).splitlines()[0]\n"
        "print(json.dumps(out))\n"
    )
    import json
    import sys

    with rp.DomainLease(__name__) as lease:
        env = rp.ros_env(lease.domain_id)
        res = subprocess.run([sys.executable, "-c", code,
                              json.dumps({k: str(v) for k, v in files.items()})],
                             capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", list(BAD))
def test_what_is_refused_here_rcl_refuses_too(rcl_verdicts, name):
    assert rcl_verdicts[name] is not None, f"rcl accepts {name!r}: {BAD[name][0]!r}"


@pytest.mark.parametrize("name", [*GOOD, "shipped"])
def test_what_rcl_takes_is_taken_here(rcl_verdicts, tmp_path, name):
    assert rcl_verdicts[name] is None, rcl_verdicts[name]
    read_parameter_file(CONFIG if name == "shipped" else _write(tmp_path, name, GOOD[name]))


# ------------------------------------------------------------------------ snake-bringup


def test_bringup_refuses_a_bad_config_before_starting_anything(tmp_path, monkeypatch, capsys):
    from snake_bringup import bringup

    def no_start(self, env):
        raise AssertionError(f"{self.name} was started with a bad --config")

    monkeypatch.setattr(bringup.NodeProcess, "start", no_start)
    text, line, words = BAD["no_section"]
    path = _write(tmp_path, "bad", text)
    logs = tmp_path / "logs"
    assert bringup.main(["--config", str(path), "--no-record", "--log-dir", str(logs)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"snake-bringup: error: parameter file {str(path)!r}, line {line}: ")
    assert words in err
    assert not logs.exists()


def test_bringup_executable_exits_2_with_one_line_for_a_yaml_syntax_error(tmp_path):
    rp.require_executables(("snake_bringup", "snake-bringup"))
    path = _write(tmp_path, "broken", BAD["syntax"][0])
    env = rp.ros_env(0)
    env["ROS_DOMAIN_ID"] = "not-a-number"  # any rclpy.init fails: nothing may start ROS
    res = subprocess.run([str(rp.executable("snake_bringup", "snake-bringup")), "--config",
                          str(path), "--no-record", "--log-dir", str(tmp_path / "logs")],
                         capture_output=True, text=True, env=env, timeout=120,
                         cwd=os.fspath(tmp_path))
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert res.stderr.splitlines() == [res.stderr.strip()], res.stderr
    assert f"'{path}', line 4: YAML syntax error" in res.stderr
    assert "Traceback" not in res.stderr + res.stdout
