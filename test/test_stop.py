"""Ctrl-C in a terminal, as a user stops the suite: every process ends, every bag is complete.

A terminal's Ctrl-C signals its whole foreground process group; each command here runs in a
session of its own and gets SIGINT on its group (``RosProcess.signal``), so every process it
started receives it as it would from the terminal:

* ``snake-bringup`` in its three forms (separate nodes, ``--composed``, ``--loop in-process``),
  recording in lockstep: exit 0 within :data:`STOP_S`, nothing left running, and the bag holds
  every state and command from t = 0 up to the last state the simulator published (its log
  names the stamp; the real-time loop's edge writes one record per period stepped);
* ``ros2 run`` of the simulator and the controller with a recorder (the real command line,
  skipped without it): the same, for a bag recorded by ``snake-record``.
"""

from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from rosproc import Suite, close_suite, executable, require_executables, wait_for

#: Longest a stop may take [s] (wall), from the signal to the exit of every process.
STOP_S = 5.0
#: Sim time [s] each run reaches before the signal.
RUN_S = 1.0


def _clock_at_least(suite: Suite, seconds: float, proc) -> None:
    from rosgraph_msgs.msg import Clock

    from snake_msgs_py import conventions as cv
    from snake_msgs_py.conversions import time_ns

    clock = suite.observer.subscribe(Clock, cv.TOPIC_CLOCK, suite.observer.qos())
    wait_for(lambda: (clock.last() is not None and time_ns(clock.last().clock) >= seconds * 1e9)
             or not proc.running, 90.0, f"sim time {seconds} s on /clock")
    assert proc.running, proc.output()


def _interrupt(procs) -> float:
    """SIGINT to each process group (a terminal's Ctrl-C); seconds until all exited."""
    t0 = time.monotonic()
    for p in procs:
        p.signal(signal.SIGINT)
    for p in procs:
        rc = p.wait(STOP_S + 10.0)
        assert rc == 0, f"{p.name} exited with {rc}:\n{p.output()}"
    return time.monotonic() - t0


def _states_and_commands(bag: Path) -> tuple[list[int], list[int]]:
    """Stamps [ns] of the bag's joint_states and joint_commands, in order."""
    from snake_bag.reader import read_bag
    from snake_msgs_py.cdr_decode import decode_joint_state

    seen: dict[str, dict[int, bytes]] = {"/joint_states": {}, "/joint_commands": {}}
    for m in read_bag(bag, topics=tuple(seen), strict=True):
        stamp = decode_joint_state(m.data, names=False).stamp_ns
        # a state re-published while its answer was on the way (lockstep, before the first
        # command), or an answer re-sent for it, is the same message again: kept once
        assert seen[m.topic].setdefault(stamp, m.data) == m.data, \
            f"two different {m.topic} messages stamped {stamp}"
    return sorted(seen["/joint_states"]), sorted(seen["/joint_commands"])


def _assert_complete(bag: Path, period_ns: int, last_state_ns: int) -> None:
    """Every state from t = 0 to ``last_state_ns`` and a command for each (the last one may
    have no command yet: it was published as the stop came), no gap, no repeat."""
    info = subprocess.run([executable("snake_tools", "snake-bag"), "info", str(bag)],
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stdout + info.stderr
    states, commands = _states_and_commands(bag)
    assert states and states[-1] == last_state_ns, (states[-3:], last_state_ns)
    assert states == [k * period_ns for k in range(len(states))], "gaps in joint_states"
    assert commands == states[:len(commands)] and len(commands) >= len(states) - 1, \
        (len(commands), len(states))


def _logged_last_state_ns(text: str) -> int:
    m = re.findall(r"stopped: the last state is t = [0-9.]+ s \(stamp (\d+) ns\)", text)
    assert m, f"no stop line in the simulator's log:\n{text[-3000:]}"
    return int(m[-1])


PERIOD_NS = 10_000_000  # control_period_s of the shipped config


@pytest.mark.parametrize("form", ["separate", "composed", "in-process"])
def test_ctrl_c_of_snake_bringup_stops_everything_with_a_complete_bag(tmp_path, form):
    require_executables(("snake_bringup", "snake-bringup"))
    suite = Suite(f"stop-bringup-{form}", tmp_path / "logs")
    bag, logs = tmp_path / "bag", tmp_path / "run-logs"
    extra = {"separate": [], "composed": ["--composed"], "in-process": ["--loop", "in-process"]}
    try:
        run = suite.start("snake_bringup", "snake-bringup", "--record", str(bag), "--log-dir",
                          str(logs), *extra[form], name="bringup")
        _clock_at_least(suite, RUN_S, run)
        took = _interrupt([run])
        assert took < STOP_S, f"snake-bringup took {took:.1f} s to stop:\n{run.output()}"
    finally:
        close_suite(suite)  # fails if a process of the run is left
    if form == "in-process":
        text = (logs / "realtime.log").read_text()
        periods = int(re.findall(r"bag closed: .* \((\d+) periods\)", text)[-1])
        steps = int(re.findall(r"loop: (\d+) periods stepped", text)[-1])
        # one record per period stepped: state k and the torque applied over the period
        assert periods == steps, text[-2000:]
        last = (periods - 1) * PERIOD_NS
    else:
        name = "simulator.log" if form == "separate" else "suite.log"
        last = _logged_last_state_ns((logs / name).read_text())
    _assert_complete(bag, PERIOD_NS, last)


def test_ctrl_c_of_ros2_run_in_a_terminal_stops_each_node_and_keeps_the_bag(tmp_path):
    from ros2_command import ros2_process

    from snake_bringup.bringup import default_config_path

    config = str(default_config_path())
    suite = Suite("stop-ros2-run", tmp_path / "logs")
    bag = tmp_path / "bag"
    sim_time = ["-p", "use_sim_time:=true"]
    try:
        # each in a terminal of its own: its own process group, Ctrl-C signals all of it
        rec = ros2_process(suite, "run", "snake_tools", "snake-record", "--ros-args",
                           "--params-file", config, *sim_time, "-p", f"output:={bag}",
                           name="record").start()
        wait_for(lambda: "recording" in rec.output().lower() or not rec.running, 60.0,
                 "the recorder to start")
        ctl = ros2_process(suite, "run", "snake_controller", "controller", "--ros-args",
                           "--params-file", config, *sim_time,
                           # node-qualified: the file's controller section beats a plain -p
                           "-p", "controller:kind:=serpenoid",
                           name="controller").start()
        # the simulator waits for its own peers only: started once the recorder has the
        # controller's commands too, as a user starts it after the others are up
        rec.wait_for_output(r"/joint_commands: 1 publisher\(s\) matched", 60.0)
        sim = ros2_process(suite, "run", "snake_sim", "simulator", "--ros-args",
                           "--params-file", config,
                           "-p", "simulator:start_joint_states_subscribers:=2",
                           "-p", "simulator:recorder_window_states:=100",
                           name="simulator").start()
        _clock_at_least(suite, RUN_S, sim)
        # the order a user stops them in: the simulator first, then the others
        took = _interrupt([sim])
        took += _interrupt([ctl, rec])
        assert took < 2 * STOP_S, f"took {took:.1f} s"
        for p in (sim, ctl, rec):
            assert "Traceback" not in p.output(), p.output()
    finally:
        close_suite(suite)
    _assert_complete(bag, PERIOD_NS, _logged_last_state_ns(sim.output()))
