"""``--help`` of the node executables: the declared parameters, printed without starting ROS.

In-process, ``main(["--help"])`` of each node must print its parameters and return 0 with
``runner.ros_process`` (rclpy.init) forbidden. As processes, the installed executables (as
``ros2 run`` finds them) run with ``ROS_DOMAIN_ID=not-a-number``, under which any rclpy.init
fails: exit 0 with the help proves no DDS participant was made.
"""

from __future__ import annotations

import subprocess

import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import rosproc as rp  # noqa: E402

from snake_node_kit import params, runner  # noqa: E402


def _mains():
    from snake_controller import manipulability_node, node
    from snake_sim import node as sim_node
    from snake_tools import foxglove_bridge

    return {
        "simulator": (sim_node.main, "dt_s", "[s]"),
        "controller": (node.main, "kind", "proposed"),
        "manipulability": (manipulability_node.main, "measure", "proposed"),
        "snake-foxglove": (foxglove_bridge.main, "port", "65535"),
    }


@pytest.fixture
def no_ros(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("--help started ROS")

    monkeypatch.setattr(runner, "ros_process", forbidden)


@pytest.mark.parametrize("prog", ["simulator", "controller", "manipulability", "snake-foxglove"])
@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_node_help_lists_parameters_and_returns_0_without_ros(no_ros, capsys, prog, flag):
    main, name, detail = _mains()[prog]
    assert main([prog, flag, "--ros-args", "-p", "use_sim_time:=true"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: {prog} [-h] [--ros-args")
    assert "--params-file FILE" in out and "-p NAME:=VALUE" in out
    entry = [line for line in out.splitlines() if line.startswith(f"  {name}: ")]
    assert len(entry) == 1, out
    following = out.split(entry[0] + "\n", 1)[1].splitlines()[0]
    assert detail in following or detail in entry[0], (entry, following)
    assert "  robot.m: " in out and "[kg]" in out  # shared robot parameters, with units


def test_help_inside_ros_args_is_not_taken_for_ours():
    assert runner.help_requested(["controller", "--help"])
    assert runner.help_requested(["-h"])
    assert not runner.help_requested(["controller", "--ros-args", "-p", "kind:=proposed"])
    assert not runner.help_requested(["controller"])


def test_parameter_help_gives_default_unit_range_and_description():
    from snake_sim.node_config import SimulatorNodeConfig

    specs = {s.name: s for s in params.parameter_specs(SimulatorNodeConfig)}
    text = params.parameter_help([specs["dt_s"]], width=100)
    head, *rest = text.splitlines()
    assert head == f"  dt_s: {specs['dt_s'].default!r}"
    body = " ".join(line.strip() for line in rest)
    assert body.startswith("[s] ") and specs["dt_s"].spec.description in body
    assert all(len(line) <= 100 for line in text.splitlines())


@pytest.mark.parametrize("pkg, exe, name", [
    ("snake_sim", "simulator", "dt_s"),
    ("snake_controller", "controller", "kind"),
    ("snake_controller", "manipulability", "measure"),
    ("snake_tools", "snake-foxglove", "port"),
    ("snake_tools", "snake-record", "compression"),
])
def test_installed_executables_print_help_without_dds(pkg, exe, name):
    rp.require_executables((pkg, exe))
    env = rp.ros_env(0)
    env["ROS_DOMAIN_ID"] = "not-a-number"  # rclpy.init would fail: help must not call it
    res = subprocess.run([str(rp.executable(pkg, exe)), "--help"], capture_output=True,
                         text=True, env=env, timeout=60)
    assert res.returncode == 0, res.stderr
    assert f"  {name}: " in res.stdout and "--params-file FILE" in res.stdout, res.stdout
    assert "RCLError" not in res.stderr
