"""Goals from latched and volatile publishers alike, each taken once, at no cost to the loop.

* :class:`snake_msgs_py.goal_sub.GoalTwins` without ROS: the two deliveries of one sample are
  one goal, a sample published again is a new one.
* In-process (a private Context per test, in-process matching is immediate): the controller
  node takes a goal from a volatile publisher (``ros2 topic pub``'s default QoS) and from a
  latched one exactly once each, a node started later still gets the latched goal, and a goal
  change neither builds a controller nor compiles a kernel.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from snake_msgs_py.goal_sub import LATCHED, LIVE, GoalTwins


def test_the_twin_of_a_latched_sample_is_dropped_in_either_order():
    t = GoalTwins()
    assert t.take(LATCHED, b"A") and not t.take(LIVE, b"A")
    assert t.take(LIVE, b"B") and not t.take(LATCHED, b"B")


def test_twins_are_paired_across_later_goals():
    """A then B from a latched writer, the live reader lagging: A's twin after B does not
    bring A back."""
    t = GoalTwins()
    taken = [d for r, d in [(LATCHED, b"A"), (LATCHED, b"B"), (LIVE, b"A"), (LIVE, b"B")]
             if t.take(r, d)]
    assert taken == [b"A", b"B"]


def test_a_volatile_goal_sent_again_is_taken_again():
    t = GoalTwins()
    assert [t.take(LIVE, b"A") for _ in range(3)] == [True, True, True]
    assert t.take(LIVE, b"B") and t.take(LIVE, b"A")


def test_a_late_latched_replay_has_no_twin_and_is_taken():
    t = GoalTwins()
    assert t.take(LATCHED, b"A")  # history replayed to a reader that matched late
    assert t.take(LATCHED, b"C") and not t.take(LIVE, b"C")


def test_bad_reader_and_memory_are_named():
    with pytest.raises(ValueError, match="goal reader must be 'latched' or 'live', got 'x'"):
        GoalTwins().take("x", b"")
    with pytest.raises(ValueError, match="memory must be an integer >= 1, got 0"):
        GoalTwins(0)


# ------------------------------------------------------------------------ in-process nodes

rclpy = pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")


@pytest.fixture
def ros():
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    ex = SingleThreadedExecutor(context=ctx)
    nodes = []

    class Ros:
        context = ctx
        executor = ex

        def add(self, node):
            nodes.append(node)
            ex.add_node(node)
            return node

        def spin_until(self, cond, timeout_s=10.0, what="condition"):
            deadline = time.monotonic() + timeout_s
            while not cond():
                assert time.monotonic() < deadline, f"timed out waiting for {what}"
                ex.spin_once(timeout_sec=0.01)

    try:
        yield Ros()
    finally:
        for node in reversed(nodes):
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)


def _acks(ros):
    from std_msgs.msg import Header

    from snake_msgs_py import conventions as cv

    probe = ros.add(rclpy.create_node("probe", context=ros.context))
    got = []
    probe.create_subscription(Header, cv.TOPIC_GOAL_ACCEPTED,
                              lambda m: got.append((m.stamp.sec, m.stamp.nanosec, m.frame_id)),
                              cv.QOS_GOAL_ACCEPTED)
    return probe, got


def _publisher(ros, node, latched: bool):
    from nav_msgs.msg import Path
    from rclpy.qos import QoSProfile

    from snake_msgs_py import conventions as cv

    # ros2 topic pub's default profile: reliable, volatile, keep last 10
    qos = cv.QOS_LATCHED if latched else QoSProfile(depth=10)
    return node.create_publisher(Path, cv.TOPIC_GOAL_PATH, qos)


@pytest.mark.parametrize("latched", [False, True], ids=["volatile", "latched"])
def test_controller_takes_each_goal_once_from_either_publisher(ros, latched):
    from snake_controller.node import ControllerNode
    from snake_msgs_py import cdr

    ctl = ros.add(ControllerNode(context=ros.context))
    probe, acks = _acks(ros)
    pub = _publisher(ros, probe, latched)
    readers = 2 if latched else 1  # a volatile writer does not match the latched reader
    ros.spin_until(lambda: pub.get_subscription_count() >= readers, what="the goal readers")
    pub.publish(cdr.path_bytes(0, np.array([[0.0, 0.0], [1.0, 0.0]])))  # stamp 0, as ros2 sends
    ros.spin_until(lambda: acks, what="the acknowledgment")
    pub.publish(cdr.path_bytes(5, np.array([[0.0, 1.0], [1.0, 1.0]])))
    ros.spin_until(lambda: len(acks) >= 2, what="the second acknowledgment")
    # let any twin delivery arrive: the acknowledgment topic stays at two
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        ros.executor.spin_once(timeout_sec=0.01)
    assert acks == [(0, 0, "/controller"), (0, 5, "/controller")]
    assert ctl.counters["goals"] == 2 and ctl.counters["rejected_goals"] == 0
    np.testing.assert_allclose(ctl._controller.path.start, [0.0, 1.0])


def test_a_node_started_later_gets_the_latched_goal(ros):
    from snake_controller.node import ControllerNode
    from snake_msgs_py import cdr

    probe, acks = _acks(ros)
    pub = _publisher(ros, probe, latched=True)
    pub.publish(cdr.path_bytes(7, np.array([[0.0, 0.0], [0.0, 1.0]])))
    ctl = ros.add(ControllerNode(context=ros.context))
    ros.spin_until(lambda: acks, what="the acknowledgment of the latched goal")
    assert acks == [(0, 7, "/controller")] and ctl.counters["goals"] == 1
    np.testing.assert_allclose(ctl._controller.path.direction, [0.0, 1.0])


def test_a_goal_change_builds_nothing_and_compiles_nothing(ros):
    """The controller and the manipulability node swap the path of the controller object they
    built at start: no new object, no new numba specialisation, well inside a period."""
    from snake_controller.manipulability_node import ManipulabilityNode
    from snake_controller.node import ControllerNode
    from snake_controller.paths import CirclePath, LinePath, PolylinePath
    from snake_controller.search import control_step_kernel
    from snake_msgs_py import cdr

    ctl = ros.add(ControllerNode(context=ros.context))
    man = ros.add(ManipulabilityNode(context=ros.context))
    law, man_law = ctl._law, man._law
    n = ctl._params.n_links
    theta = 0.3 * np.sin(np.arange(n, dtype=np.float64))
    signatures = list(control_step_kernel.signatures)
    circle = CirclePath((0.0, 5.0), 5.0)
    goals = [np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]]),
             np.array([circle.point_at(s) for s in np.linspace(0.0, 31.0, 73)])]
    worst_s = 0.0
    for k, pts in enumerate(goals):
        data = cdr.path_bytes(k, pts)
        for node in (ctl, man):
            t0 = time.perf_counter()
            node._on_goal(data)
            worst_s = max(worst_s, time.perf_counter() - t0)
        assert ctl._controller is law and man._law is man_law
        assert isinstance(law.path, (LinePath, PolylinePath)) and man_law.path is not None
        law.compute(0.0, theta, np.zeros(2), np.array([0.05, 0.0]))
        man._measure(theta, np.array([0.05, 0.0]), np.zeros(2), True)
    assert ctl.counters["goals"] == 3 and man.counters["goals"] == 3
    assert list(control_step_kernel.signatures) == signatures, "a goal change compiled"
    period_s = 0.01  # the default control period
    assert worst_s < period_s, f"a goal callback took {worst_s * 1e3:.2f} ms"
