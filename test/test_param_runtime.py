"""Run-time parameter changes (``ros2 param set``): applied, checked as at start, or refused.

In-process (a private Context, as test_ros_nodes.py): a changed controller gain gives the next
command that the core computes with that gain; a change breaking its rule is refused with the
reason and changes neither the parameter nor the torque; a read-only parameter is refused as
rclpy refuses it; the simulator re-times /clock. Then the real ``ros2 param describe / set /
get`` against a running controller process.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

from nav_msgs.msg import Path  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from test_ros_nodes import (  # noqa: E402
    PERIOD_NS,
    Harness,
    N,
    StateFeeder,
    command,
    domain_id,  # noqa: F401 - the module's leased domain fixture
    goal,
)

from snake_controller.config import ControllerConfig  # noqa: E402
from snake_controller.factory import make_controller  # noqa: E402
from snake_controller.manipulability_node import ManipulabilityNode  # noqa: E402
from snake_controller.node import ControllerNode  # noqa: E402
from snake_controller.paths import LinePath  # noqa: E402
from snake_model import SnakeParams  # noqa: E402
from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402
from snake_node_kit.params import parameter_help  # noqa: E402
from snake_sim.node import SimulatorNode  # noqa: E402


@pytest.fixture
def h(domain_id):  # noqa: F811 - the fixture imported above
    harness = Harness(domain_id)
    yield harness
    harness.close()


def _set(node, name: str, value):
    return node.set_parameters([Parameter(name, value=value)])[0]


def _expected(config: ControllerConfig, feed: StateFeeder) -> np.ndarray:
    ctl = make_controller("proposed", SnakeParams(), config, LinePath((0.0, 0.0), (1.0, 0.0)))
    return ctl.compute(0.0, feed.rep.theta, feed.rep.r, feed.rep.r_dot).tau_Nm


def test_a_set_gain_changes_the_next_torque_as_the_core_computes_it(h):
    cmds = h.record(JointState, cv.TOPIC_JOINT_COMMANDS)
    ctl = h.add(ControllerNode(context=h.context))
    feed = StateFeeder(h)
    goals = h.publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
    goals.publish(goal([[0.0, 0.0], [1.0, 0.0]]))
    h.spin_until(lambda: ctl.counters["goals"] == 1, what="the goal")
    path = ctl._controller.path

    def answer(k: int) -> np.ndarray:
        feed.publish(k * PERIOD_NS)
        h.spin_until(lambda: len(cmds) == k, what=f"command {k}")
        assert cx.time_ns(cmds[-1].header.stamp) == k * PERIOD_NS
        return np.array(cmds[-1].effort)

    before = answer(1)
    np.testing.assert_allclose(before, _expected(ControllerConfig(), feed), rtol=1e-9,
                               atol=1e-12)

    # two writable parameters at once, as `ros2 param load` or a second set would give them
    result = ctl.set_parameters_atomically([Parameter("k_per_s", value=3.0),
                                            Parameter("lookahead_m", value=0.4)])
    assert result.successful, result.reason
    changed = ControllerConfig(k_per_s=3.0, lookahead_m=0.4)
    assert (ctl.cfg.controller.k_per_s, ctl.cfg.controller.lookahead_m) == (3.0, 0.4)
    after = answer(2)
    np.testing.assert_allclose(after, _expected(changed, feed), rtol=1e-9, atol=1e-12)
    assert not np.allclose(after, before, rtol=1e-6), "the gain changed nothing"
    assert ctl._controller.path is path  # the goal in force stays

    # a torque limit set at run time saturates the next command
    assert _set(ctl, "tau_max_Nm", 0.05).successful
    limited = answer(3)
    np.testing.assert_allclose(limited, _expected(dataclasses.replace(changed, tau_max_Nm=0.05),
                                                  feed), rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(limited)) <= 0.05 + 1e-12 < np.max(np.abs(after))
    # ... and 0.0 (the ROS spelling of None) lifts it again
    assert _set(ctl, "tau_max_Nm", 0.0).successful
    assert ctl.cfg.controller.tau_max_Nm is None
    np.testing.assert_allclose(answer(4), after, rtol=1e-9, atol=1e-12)

    # a value breaking the field's rule (> 0; rclpy's descriptor range includes 0): refused
    # with the rule, and neither the parameter nor the torque changes
    bad = _set(ctl, "k_per_s", 0.0)
    assert not bad.successful
    assert re.search(r"k_per_s.*must be > 0, got 0\.0", bad.reason), bad.reason
    assert ctl.get_parameter("k_per_s").value == 3.0
    assert ctl.cfg.controller.k_per_s == 3.0
    np.testing.assert_allclose(answer(5), after, rtol=1e-9, atol=1e-12)

    # read-only: the structure of the run
    for name, value in (("kind", "none"), ("robot.n_links", 12), ("rcond", 1e-6)):
        refused = _set(ctl, name, value)
        assert not refused.successful
        assert refused.reason == f"Trying to set a read-only parameter: {name}.", refused.reason
    assert ctl.get_parameter("kind").value == "proposed"
    np.testing.assert_allclose(answer(6), after, rtol=1e-9, atol=1e-12)


def test_serpenoid_gains_change_at_run_time(h):
    cmds = h.record(JointState, cv.TOPIC_JOINT_COMMANDS)
    ctl = h.add(ControllerNode(context=h.context,
                               parameter_overrides=[Parameter("kind", value="serpenoid")]))
    feed = StateFeeder(h)
    assert _set(ctl, "serpenoid.kp_Nm_per_rad", 9.0).successful
    assert _set(ctl, "serpenoid.a_rad", 0.5).successful
    feed.publish(PERIOD_NS)
    h.spin_until(lambda: len(cmds) == 1, what="the command")
    config = ControllerConfig(serpenoid=dataclasses.replace(
        ControllerConfig().serpenoid, kp_Nm_per_rad=9.0, a_rad=0.5))
    ref = make_controller("serpenoid", SnakeParams(), config)
    expected = ref.compute(PERIOD_NS * 1e-9, feed.rep.theta, feed.rep.r, feed.rep.r_dot).tau_Nm
    np.testing.assert_allclose(cmds[0].effort, expected, rtol=1e-9, atol=1e-12)
    # the rule is a < pi, rclpy's descriptor range [0, pi] takes pi: the rule refuses it
    refused = _set(ctl, "serpenoid.a_rad", math.pi)
    assert not refused.successful and "must be < 3.14159" in refused.reason, refused.reason
    assert ctl.cfg.controller.serpenoid.a_rad == 0.5


def test_the_simulator_re_times_clock_and_refuses_read_only_parameters(h):
    clocks = h.record(Clock, cv.TOPIC_CLOCK)
    # no re-published states (they re-publish their clock): stepping is driven by this test
    sim = h.sim(start_joint_states_subscribers=0, republish_period_s=60.0)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: sim.connected, what="the start")

    def step_to(k: int) -> None:
        cmd.publish(command(sim.state_stamp_ns, np.zeros(N - 1)))
        h.spin_until(lambda: sim.counters["steps"] == k, what=f"step {k}")

    for k in range(1, 5):
        step_to(k)
    h.spin_until(lambda: 4 * PERIOD_NS in {cx.time_ns(c.clock) for c in clocks},
                 what="the clock of state 4")
    assert _set(sim, "clock_period_s", 0.03).successful
    for k in range(5, 15):
        step_to(k)
    h.spin_until(lambda: 13 * PERIOD_NS in {cx.time_ns(c.clock) for c in clocks},
                 what="the clock of state 13")
    seen = sorted({cx.time_ns(c.clock) for c in clocks})
    # every state up to 4, then one clock per 30 ms of sim time from the last one on
    assert seen == [k * PERIOD_NS for k in (0, 1, 2, 3, 4, 7, 10, 13)]
    for name, value in (("dt_s", 0.002), ("mode", "free_running"), ("contact.model", "coulomb"),
                        ("control_period_s", 0.02), ("executor", "single_threaded")):
        refused = _set(sim, name, value)
        assert not refused.successful
        assert "read-only" in refused.reason
    out_of_range = _set(sim, "marker_period_s", 5000.0)  # rclpy's descriptor range
    assert not out_of_range.successful and "marker_period_s" in out_of_range.reason
    assert sim.cfg.marker_period_s == 0.1


def test_manipulability_search_settings_change_at_run_time(h):
    man = h.add(ManipulabilityNode(context=h.context))
    assert _set(man, "n_directions", 24).successful
    assert man._sig.shape == (24,) and man._law.config.n_directions == 24
    assert _set(man, "marker_period_s", 0.5).successful
    assert man._marker_period_ns == 500_000_000
    assert not _set(man, "measure", "ordinary").successful


def test_help_and_descriptors_mark_what_is_writable():
    writable = {s.name for s in ControllerNode.schema() if not s.read_only}
    assert {"k_per_s", "v_mps", "w_t", "c_wm", "lookahead_m", "tau_max_Nm",
            "serpenoid.kp_Nm_per_rad", "serpenoid.omega_radps",
            "diagnostics_period_s"} <= writable
    assert not writable & {"kind", "executor", "rcond", "pinv_rcond"} and not any(
        n.startswith("robot.") for n in writable)
    assert {s.name for s in SimulatorNode.schema() if not s.read_only} == {
        "marker_period_s", "clock_period_s", "side_forces_period_s", "diagnostics_period_s"}
    text = parameter_help(ControllerNode.schema())
    assert "  lookahead_m: 2.0 (writable at run time)" in text
    assert "  kind: proposed\n" in text
    # a node that applies no change keeps every parameter read-only (its help says so)
    from snake_tools.foxglove_bridge import FoxgloveBridgeNode

    assert all(s.read_only for s in FoxgloveBridgeNode.schema())
    # the generated tables of docs/ros.md mark the same nodes' parameters writable
    import importlib.util
    from pathlib import Path

    from snake_tools.recorder import RecorderNode

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("gen_config", root / "scripts" / "gen_config.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    classes = {"simulator": SimulatorNode, "controller": ControllerNode,
               "manipulability": ManipulabilityNode, "recorder": RecorderNode,
               "foxglove": FoxgloveBridgeNode}
    assert set(gen.NODES) == set(classes)
    assert set(gen.APPLIES_CHANGES) == {n for n, c in classes.items() if c.applies_changes()}


# ------------------------------------------------------------------- the real ros2 command line


def test_ros2_param_describe_set_and_get_against_a_running_controller(tmp_path):
    from ros2_command import ros2, run_ros2
    from rosproc import Suite, require_executables, wait_for

    require_executables(("snake_controller", "controller"))
    ros2()  # skips without the ROS 2 command line, before any process is started
    suite = Suite("test_param_runtime-ros2", tmp_path)
    try:
        ctl = suite.start("snake_controller", "controller")
        ctl.wait_for_output(r"controller: proposed", 30.0)

        # a daemon of this domain: each `ros2 param` then asks it instead of spinning its own
        # discovery (--spin-time) every time
        rc, out = run_ros2(suite, "daemon", "start")
        assert rc == 0, out

        def ros2_param(*args: str) -> tuple[int, str]:
            return run_ros2(suite, "param", args[0], "/controller", *args[1:])

        def describe(name: str) -> str:
            rc, out = ros2_param("describe", name)
            return out if rc == 0 and "Parameter name" in out else ""

        out = wait_for(lambda: describe("lookahead_m"), 20.0, "ros2 param describe")
        assert "look-ahead distance L of the guidance law [m]. Range: > 0." in out
        assert "Additional constraints: > 0" in out
        assert "Min value" not in out  # an inclusive range cannot say > 0: the rule does
        assert "Read only: true" not in out
        closed = describe("n_directions")  # an integer rule >= 2, <= 360: the range says it
        assert "Min value: 2" in closed and "Max value: 360" in closed
        assert "Read only: true" in describe("kind")

        def param(*args: str) -> str:
            return ros2_param(*args)[1]

        assert "Set parameter successful" in param("set", "lookahead_m", "1.5")
        assert "Double value is: 1.5" in param("get", "lookahead_m")
        refused = param("set", "lookahead_m", "0.0")
        assert "Setting parameter failed" in refused and "must be > 0, got 0.0" in refused
        refused = param("set", "lookahead_m", "-1.0")  # the same rule, not rclpy's "Min: 0.0"
        assert "Setting parameter failed" in refused and "must be > 0, got -1.0" in refused
        assert "Double value is: 1.5" in param("get", "lookahead_m")
        ro = param("set", "kind", "none")
        assert "Setting parameter failed: Trying to set a read-only parameter: kind." in ro
        ctl.wait_for_output(r"parameters changed: lookahead_m: 2\.0 -> 1\.5", 10.0)
        assert ctl.running
    finally:
        try:
            run_ros2(suite, "daemon", "stop")
        finally:  # the controller goes whatever the daemon did
            assert suite.close() == []


def test_ros2_param_set_of_a_publish_period_on_the_real_time_edge(tmp_path):
    """In the real-time mode the simulator's publish periods are writable as on the separate
    simulator node: set, refused by the field's rule, and the markers then come at the new
    period."""
    from ros2_command import ros2, run_ros2
    from rosproc import Suite, require_executables, wait_for

    require_executables(("snake_bringup", "snake-realtime"))
    ros2()  # skips without the ROS 2 command line, before any process is started
    suite = Suite("test_param_runtime-edge", tmp_path)
    try:
        edge = suite.start("snake_bringup", "snake-realtime", "--rt-priority", "0",
                           "--ros-args", "-p", "simulator:mode:=free_running")
        edge.wait_for_output(r"loop process \d+ started", 60.0)
        rc, out = run_ros2(suite, "daemon", "start")  # one daemon of this domain, stopped below
        assert rc == 0, out

        def set_marker_period(value: str) -> str:
            return run_ros2(suite, "param", "set", "/simulator", "marker_period_s", value)[1]

        out = wait_for(lambda: (lambda o: o if "Set parameter" in o else "")(
            set_marker_period("0.5")), 30.0, "ros2 param set on the edge")
        assert "Set parameter successful" in out
        edge.wait_for_output(r"publish periods: .*markers 0\.5 s", 10.0)
        refused = set_marker_period("-1.0")
        assert "Setting parameter failed" in refused and "-1.0" in refused
        rc, got = run_ros2(suite, "param", "get", "/simulator", "marker_period_s")
        assert rc == 0 and "Double value is: 0.5" in got
        assert edge.running
    finally:
        try:
            run_ros2(suite, "daemon", "stop")
        finally:
            assert suite.close() == []
