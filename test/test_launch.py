"""``ros2 launch snake_bringup snake.launch.py`` under the real launch_ros, and what it rests on.

* :mod:`snake_bringup.launch_plan` (no launch import): every argument's default, its checks
  (one line naming a refused value), where the overrides go;
* the stop handler of every node process: Ctrl-C of a launch reaches a node twice at once
  (the terminal signals the process group, launch forwards the signal), one stop request;
* the real ``ros2 launch`` (skips without the command line, see ``ros2_command.py``): in every loop
  and mode, recording; Ctrl-C of the launch's process group ends every process within 5 s,
  the bag holds every state and command up to its last state, ``snake-report`` reads it and
  the robot went along the default goal.
"""

from __future__ import annotations

import json
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from snake_bringup.launch_plan import (
    ARGUMENTS,
    LaunchArgumentError,
    launch_plan,
    write_parameter_file,
)

# ------------------------------------------------------------------------- the plan


def test_defaults_run_the_separate_nodes_with_the_goal_and_no_bag():
    plan = launch_plan({})
    assert (plan.namespace, plan.loop, plan.record, plan.goal, plan.foxglove_port) == \
        ("", "nodes", False, True, None)
    # no override of the file but the simulator's start conditions and, as under
    # snake-bringup, its wait for the manipulability monitor (lockstep)
    assert plan.simulator == {"start_joint_states_subscribers": 2,
                              "start_joint_commands_publishers": 1,
                              "monitor_window_states": 5}
    assert plan.controller == {} and plan.recorder == {}


def test_overrides_reach_the_nodes_that_declare_them(tmp_path):
    bag = str(tmp_path / "bag")
    plan = launch_plan({"mode": "free_running", "contact": "coulomb", "controller": "serpenoid",
                        "record": "true", "bag": bag, "use_foxglove": "True",
                        "foxglove_port": "9000", "namespace": "snake1"})
    assert plan.simulator["mode"] == "free_running"
    assert plan.simulator["contact.model"] == "coulomb"
    # readers of joint_states the simulator waits for: controller, monitor, recorder, bridge
    assert plan.simulator["start_joint_states_subscribers"] == 4
    assert plan.simulator["recorder_window_states"] > 0
    assert plan.controller == {"kind": "serpenoid"}
    assert plan.recorder == {"output": bag} and plan.foxglove == {"port": 9000}
    assert plan.namespace == "/snake1"


def test_the_real_time_loop_gets_node_sections_and_its_own_bag(tmp_path):
    import yaml

    bag = str(tmp_path / "bag")
    plan = launch_plan({"loop": "in-process", "mode": "free_running", "controller": "none",
                        "record": "true", "bag": bag})
    assert plan.recorder == {}  # the loop's edge writes the bag itself
    assert plan.realtime_arguments[:2] == ["--record", bag]
    assert "--wait-for-goal" in plan.realtime_arguments
    sections = plan.realtime_sections()
    assert sections == {"/**/simulator": {"ros__parameters": {"mode": "free_running"}},
                        "/**/controller": {"ros__parameters": {"kind": "none"}}}
    path = Path(write_parameter_file(sections, str(tmp_path)))
    from snake_node_kit.params import read_parameter_file

    assert read_parameter_file(path) == {"/**/simulator": {"mode": "free_running"},
                                         "/**/controller": {"kind": "none"}}
    assert yaml.safe_load(path.read_text()) == sections


@pytest.mark.parametrize("name, value, words", [
    ("mode", "fast", "mode:='fast': must be one of lockstep | free_running"),
    ("loop", "thread", "loop:='thread': must be one of nodes | in-process"),
    ("contact", "ice", "contact:='ice': must be one of exact | coulomb"),
    ("controller", "pid", "controller:='pid': must be one of proposed | ordinary | none"),
    ("record", "yes please", "record:='yes please': must be true or false"),
    ("goal", "2", "goal:='2': must be true or false"),
    ("use_foxglove", "", "use_foxglove:='': must be true or false"),
    ("foxglove_port", "70000", "foxglove_port:='70000': must be an integer in 0..65535"),
    ("namespace", "/snake 1", "namespace:='/snake 1': must be a ROS namespace"),
    ("namespace", "/1snake", "namespace:='/1snake': must be a ROS namespace"),
    ("plugin_config", "no/such/file.yaml", "plugin_config:='no/such/file.yaml': no such file"),
])
def test_a_refused_value_is_named_in_one_line(name, value, words):
    with pytest.raises(LaunchArgumentError) as err:
        launch_plan({name: value})
    assert words in str(err.value) and "\n" not in str(err.value)


def test_a_plugin_settings_file_reaches_the_controller_as_an_absolute_path(tmp_path,
                                                                          monkeypatch):
    (tmp_path / "gait.yaml").write_text("a: 1\n")
    monkeypatch.chdir(tmp_path)  # relative to where ros2 launch runs
    plan = launch_plan({"plugin_config": "gait.yaml"})
    assert plan.controller == {"plugin_config": str(tmp_path / "gait.yaml")}


def test_an_existing_bag_folder_and_an_unknown_argument_are_refused(tmp_path):
    with pytest.raises(LaunchArgumentError, match="bag:=.*exists already"):
        launch_plan({"record": "true", "bag": str(tmp_path)})
    launch_plan({"record": "false", "bag": str(tmp_path)})  # not recording: not used
    with pytest.raises(LaunchArgumentError, match="unknown launch argument 'modes'"):
        launch_plan({"modes": "lockstep"})


def test_every_argument_is_declared_with_a_default_that_passes():
    assert set(ARGUMENTS) >= {"config", "namespace", "loop", "mode", "contact", "controller",
                              "goal", "record", "bag", "use_foxglove"}
    launch_plan({name: default for name, (default, _) in ARGUMENTS.items()})


# ------------------------------------------------------------------------- stop signals


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _handler(repeat: bool):
    from snake_node_kit.runner import stop_handler

    calls = []
    clock = _Clock()
    stop = threading.Event()
    previous = {signal.SIGINT: signal.getsignal(signal.SIGINT),
                signal.SIGTERM: signal.getsignal(signal.SIGTERM)}
    return stop_handler(stop, previous, repeat, clock), stop, clock, calls, previous


def test_a_signal_repeated_at_once_is_one_stop_request():
    handler, stop, clock, _, previous = _handler(repeat=True)
    try:
        signal.signal(signal.SIGINT, handler)
        handler(signal.SIGINT, None)
        assert stop.is_set()
        clock.t += 0.05  # launch's forwarded SIGINT right after the terminal's
        handler(signal.SIGINT, None)  # no KeyboardInterrupt
        assert signal.getsignal(signal.SIGINT) is handler
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)


def test_a_later_repeat_takes_the_previous_way_out_and_without_repeat_exits_never():
    handler, stop, clock, _, previous = _handler(repeat=True)
    try:
        signal.signal(signal.SIGINT, handler)
        handler(signal.SIGINT, None)
        clock.t += 5.0  # more than REPEAT_WINDOW_S: a second Ctrl-C of its own
        with pytest.raises(KeyboardInterrupt):
            handler(signal.SIGINT, None)
        assert signal.getsignal(signal.SIGINT) is previous[signal.SIGINT]
        quiet, stop2, clock2, _, _ = _handler(repeat=False)
        signal.signal(signal.SIGINT, quiet)
        for _ in range(3):
            quiet(signal.SIGINT, None)
            clock2.t += 5.0
        assert stop2.is_set() and signal.getsignal(signal.SIGINT) is quiet
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)


# ------------------------------------------------------------------------- ros2 launch

LAUNCH_RUNS = [
    pytest.param("nodes", "lockstep", id="nodes-lockstep"),
    pytest.param("nodes", "free_running", id="nodes-free_running"),
    pytest.param("in-process", "lockstep", id="in-process-lockstep"),
    pytest.param("in-process", "free_running", id="in-process-free_running"),
]
#: Sim time [s] a launch runs before Ctrl-C (lockstep runs faster than real time).
RUN_S = 2.0
STOP_S = 5.0


def _topic_line(info: str, topic: str) -> str:
    return next(line for line in info.splitlines() if line.strip().startswith(topic + " "))


@pytest.mark.parametrize("loop, mode", LAUNCH_RUNS)
def test_ros2_launch_records_a_complete_bag_and_stops_on_ctrl_c(tmp_path, loop, mode):
    from ros2_command import ros2_process
    from rosgraph_msgs.msg import Clock
    from rosproc import Suite, close_suite, executable, wait_for

    from snake_msgs_py import conventions as cv
    from snake_msgs_py.conversions import time_ns

    suite = Suite(f"launch-{loop}-{mode}", tmp_path / "logs")
    bag = tmp_path / "bag"
    try:
        launch = ros2_process(suite, "launch", "snake_bringup", "snake.launch.py",
                              "record:=true", f"bag:={bag}", f"loop:={loop}", f"mode:={mode}",
                              name="launch").start()
        clock = suite.observer.subscribe(Clock, cv.TOPIC_CLOCK, suite.observer.qos())
        wait_for(lambda: (clock.last() is not None
                          and time_ns(clock.last().clock) >= RUN_S * 1e9)
                 or not launch.running, 60.0, f"sim time {RUN_S} s on /clock")
        assert launch.running, launch.output()
        launch.signal(signal.SIGINT)  # Ctrl-C in the terminal: the whole process group
        t0 = time.monotonic()
        rc = launch.wait(STOP_S + 5.0)
        took = time.monotonic() - t0
        out = launch.output()
        assert rc == 0, out
        assert took < STOP_S, f"the launch took {took:.1f} s to stop:\n{out}"
        assert "process has died" not in out and "Traceback" not in out, out
        assert f"mode {mode}" in out, out  # the override reached the simulator
    finally:
        close_suite(suite)

    info = subprocess.run([executable("snake_tools", "snake-bag"), "info", str(bag)],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stdout + info.stderr
    for topic in ("/joint_states", "/joint_commands", "/head_pose", "/head_twist"):
        assert "none missing" in _topic_line(info.stdout, topic), info.stdout
    report = subprocess.run([executable("snake_study", "snake-report"), str(bag), "--out",
                             str(tmp_path / "report"), "--no-figures"],
                            capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stdout + report.stderr
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert summary["duration_s"] >= RUN_S - 0.5, summary
    # the head went along the default goal, the x axis toward +x
    assert summary["distance_x_m"] > 0.2, summary


def test_ros2_launch_refuses_a_bad_argument_in_one_line_before_starting(tmp_path):
    from ros2_command import ros2_process
    from rosproc import Suite, close_suite

    suite = Suite("launch-bad-argument", tmp_path / "logs")
    try:
        launch = ros2_process(suite, "launch", "snake_bringup", "snake.launch.py",
                              "mode:=fast", name="launch").start()
        rc = launch.wait(60.0)
        out = launch.output()
    finally:
        close_suite(suite)
    assert rc != 0, out
    lines = [line for line in out.splitlines() if "mode:='fast'" in line]
    assert len(lines) == 1 and "lockstep | free_running" in lines[0], out
    assert "process started" not in out, out


def test_after_a_stop_signal_the_process_ignores_its_repeat():
    """Once ``ros_process`` has ended on a stop signal, SIGINT and SIGTERM are ignored (the
    repeat of Ctrl-C that launch forwards may come while the interpreter exits, when Python
    has reset its own handlers to the default); without a signal the old handlers return."""
    import os

    from snake_node_kit.runner import ros_process

    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with ros_process([]) as stop:
            os.kill(os.getpid(), signal.SIGINT)  # the handler only sets the event
            deadline = time.monotonic() + 5.0
            while not stop.is_set() and time.monotonic() < deadline:
                time.sleep(0.001)
            assert stop.is_set()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
        for sig, h in previous.items():
            signal.signal(sig, h)
        with ros_process([]):
            pass
        assert {sig: signal.getsignal(sig) for sig in previous} == previous
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)
