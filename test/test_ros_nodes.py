"""In-process tests of the ROS nodes: each test has a private rclpy Context on a leased domain.

The nodes run in the test's own executor (no DDS discovery between processes: in-process
matching is immediate); a test-side node sends commands, states and goals and records what
the nodes publish. Waits are bounded ``spin_until`` loops, never sleeps.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import msg_builders as mb  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.exceptions import ParameterException  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from rosproc import DomainLease  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray, Header  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

import snake_model as sm  # noqa: E402
from snake_controller.manipulability_node import ManipulabilityNode  # noqa: E402
from snake_controller.node import ControllerNode  # noqa: E402
from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402
from snake_node_kit.params import ParameterValueError  # noqa: E402
from snake_node_kit.runner import EXECUTORS, make_executor  # noqa: E402
from snake_sim.core import Simulator  # noqa: E402
from snake_sim.node import SimulatorNode  # noqa: E402

N = 10
NAMES = cv.joint_names(N)
PERIOD_NS = 10_000_000


@pytest.fixture(scope="module")
def domain_id():
    with DomainLease(__name__) as lease:
        old = {k: os.environ.get(k) for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE",)}
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        yield lease.domain_id
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class Harness:
    """A private Context, one executor, the nodes under test and a probe node."""

    def __init__(self, domain_id: int, executor: str = "single_threaded") -> None:
        self.context = Context()
        rclpy.init(args=[], context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        if executor == "single_threaded":
            self.executor = SingleThreadedExecutor(context=self.context)
        else:
            self.executor = make_executor(executor, self.context)
        self.nodes = []
        self.probe = self.add(rclpy.create_node("probe", context=self.context))
        self.received: dict[str, list] = {}

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def sim(self, **params) -> SimulatorNode:
        # the simulator starts once each state topic has a reader: the probe reads them all
        for msg_type, topic in ((PoseStamped, cv.TOPIC_HEAD_POSE),
                                (TwistStamped, cv.TOPIC_HEAD_TWIST)):
            if topic not in self.received:
                self.record(msg_type, topic)
        return self.add(SimulatorNode(context=self.context, parameter_overrides=overrides(params)))

    def controller(self, **params) -> ControllerNode:
        return self.add(ControllerNode(context=self.context, parameter_overrides=overrides(params)))

    def record(self, msg_type, topic: str) -> list:
        msgs = self.received.setdefault(topic, [])
        qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
        self.probe.create_subscription(msg_type, topic, msgs.append, qos)
        return msgs

    def publisher(self, msg_type, topic: str, qos=cv.QOS_STATE):
        return self.probe.create_publisher(msg_type, topic, qos)

    def spin_until(self, predicate, timeout_s: float = 5.0, what: str = "condition"):
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        """Spin for a fixed time: only where a test checks that nothing happens."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        for node in reversed(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown(context=self.context)


def overrides(params: dict) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in params.items()]


@pytest.fixture
def h(domain_id):
    harness = Harness(domain_id)
    yield harness
    harness.close()


def stamps(msgs) -> list[int]:
    return [cx.time_ns(m.header.stamp) for m in msgs]


def finite_state_msgs(msgs) -> bool:
    return all(np.isfinite(list(m.position) + list(m.velocity) + list(m.effort)).all()
               for m in msgs)


def command(stamp_ns: int, tau, names=NAMES) -> JointState:
    msg = JointState()
    msg.header.stamp = cx.time_msg(stamp_ns)
    msg.name = list(names)
    msg.effort = [float(t) for t in tau]
    return msg


def new_states(js: list, after_ns: int) -> list:
    return [m for m in js if cx.time_ns(m.header.stamp) > after_ns]


# ------------------------------------------------------------------------ simulator


def test_topic_names_are_relative_so_namespaces_apply(h):
    h.add(SimulatorNode(context=h.context, namespace="/snake1"))
    names = {t for t, _ in h.nodes[-1].get_topic_names_and_types()}
    for topic in (cv.TOPIC_JOINT_STATES, cv.TOPIC_HEAD_POSE, cv.TOPIC_HEAD_TWIST,
                  cv.TOPIC_SIDE_FORCES, cv.TOPIC_MARKERS, cv.TOPIC_JOINT_COMMANDS):
        assert not topic.startswith("/")
        assert f"/snake1/{topic}" in names, names
    assert "/clock" in names and "/diagnostics" in names
    services = {s for s, _ in h.nodes[-1].get_service_names_and_types()}
    assert {"/snake1/reset", "/snake1/pause"} <= services


def test_lockstep_waits_for_the_answer_then_steps_with_its_torque(h):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    clock = h.record(Clock, cv.TOPIC_CLOCK)
    sim = h.sim(republish_period_s=0.05)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: len(js) >= 3, what="re-published state 0")
    assert set(stamps(js)) == {0}, "the simulator stepped before any command"
    tau = np.linspace(-0.5, 0.5, N - 1)
    cmd.publish(command(0, tau))
    h.spin_until(lambda: PERIOD_NS in stamps(js), what="the state after the answer")
    after = next(m for m in js if cx.time_ns(m.header.stamp) == PERIOD_NS)
    np.testing.assert_allclose(after.effort, tau)  # the torque held over the period
    assert sim.counters["steps"] == 1 and sim.counters["commands"] == 1
    h.spin_until(lambda: clock and cx.time_ns(clock[-1].clock) == PERIOD_NS, what="/clock")
    lat = sim.latency_stats()
    assert lat["samples"] == 1 and 0.0 < lat["median_ms"] < 1e4


def _bad_commands():
    ok = np.zeros(N - 1)
    return {
        "wrong length": command(0, ok[:-1], NAMES[:-1]),
        "efforts != names": command(0, ok[:-1], NAMES),
        "wrong names": command(0, ok, [f"j{i}" for i in range(N - 1)]),
        "duplicate names": command(0, ok, [NAMES[0]] * (N - 1)),
        "NaN": command(0, np.where(np.arange(N - 1) == 3, np.nan, 1.0)),
        "inf": command(0, np.where(np.arange(N - 1) == 0, np.inf, 1.0)),
    }


@pytest.mark.parametrize("case", sorted(_bad_commands()))
def test_malformed_command_gives_zero_torque_and_is_counted(h, case):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    sim = h.sim()
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: js, what="state 0")
    cmd.publish(_bad_commands()[case])
    h.spin_until(lambda: sim.counters["steps"] == 1, what="the step after the bad command")
    h.spin_until(lambda: PERIOD_NS in stamps(js), what="the state after the bad command")
    after = next(m for m in js if cx.time_ns(m.header.stamp) == PERIOD_NS)
    assert list(after.effort) == [0.0] * (N - 1)
    assert sim.counters["rejected"] == 1 and sim.counters["zero_torque_steps"] == 1
    assert finite_state_msgs(js)
    # the loop goes on with a good command
    cmd.publish(command(PERIOD_NS, np.full(N - 1, 0.2)))
    h.spin_until(lambda: 2 * PERIOD_NS in stamps(js), what="the next state")
    assert sim.counters["rejected"] == 1


def test_future_and_stale_stamps_are_rejected_in_lockstep(h):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    sim = h.sim(lockstep_timeout_s=30.0)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: js, what="state 0")
    cmd.publish(command(5 * PERIOD_NS, np.ones(N - 1)))  # from the future
    h.spin_until(lambda: sim.counters["future"] == 1, what="the future command")
    assert sim.counters["steps"] == 0
    cmd.publish(command(0, np.full(N - 1, 0.1)))
    h.spin_until(lambda: sim.counters["steps"] == 1, what="the step")
    cmd.publish(command(0, np.full(N - 1, 0.1)))  # again: answers a state already stepped
    h.spin_until(lambda: sim.counters["stale"] == 1, what="the stale command")
    assert sim.counters["steps"] == 1 and sim.counters["rejected"] == 0


def test_lockstep_timeout_steps_with_zero_torque_and_counts(h):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    sim = h.sim(lockstep_timeout_s=0.05)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: js, what="state 0")
    cmd.publish(command(0, np.full(N - 1, 0.3)))
    h.spin_until(lambda: sim.counters["timeouts"] >= 3, what="three timeouts")
    assert sim.counters["steps"] >= 4
    h.spin_until(lambda: len(set(stamps(js))) >= 5, what="the states")
    later = new_states(js, PERIOD_NS)
    assert later and all(list(m.effort) == [0.0] * (N - 1) for m in later)
    assert finite_state_msgs(js)


def _progress(stamp_ns: int) -> Header:
    msg = Header(frame_id="/recorder")
    msg.stamp = cx.time_msg(stamp_ns)
    return msg


def test_lockstep_steps_no_further_than_the_recorder_window(h):
    sim = h.sim(recorder_window_states=3, lockstep_timeout_s=30.0,
                start_joint_states_subscribers=0)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    progress = h.publisher(Header, cv.TOPIC_RECORD_PROGRESS, cv.QOS_RECORD_PROGRESS)
    h.spin_until(lambda: sim.connected, what="the start")

    def answer(k: int) -> None:
        cmd.publish(command(k * PERIOD_NS, np.zeros(N - 1)))

    for k in range(3):  # nothing recorded yet: states 0, 1, 2 may be stepped past
        answer(k)
        h.spin_until(lambda k=k: sim.counters["steps"] == k + 1, what=f"step {k + 1}")
    answer(3)
    h.spin_until(lambda: sim.counters["record_waits"] == 1, what="the wait for the recorder")
    h.spin_for(0.2)
    assert sim.counters["steps"] == 3  # state 3 is answered, but the recorder is behind
    progress.publish(_progress(2 * PERIOD_NS))  # states up to 2 are in the bag
    h.spin_until(lambda: sim.counters["steps"] == 4, what="the step the progress allows")
    for k in (4, 5):
        answer(k)
        h.spin_until(lambda k=k: sim.counters["steps"] == k + 1, what=f"step {k + 1}")
    answer(6)
    h.spin_for(0.2)
    assert sim.counters["steps"] == 6 and sim.counters["record_waits"] == 2
    assert sim.counters["timeouts"] == 0 and sim.counters["record_waits_expired"] == 0


@pytest.mark.parametrize("window, counter", [("recorder_window_states", "record_waits"),
                                             ("monitor_window_states", "monitor_waits")])
def test_lockstep_steps_on_when_the_waited_for_reader_reports_nothing(h, window, counter):
    """A recorder or monitor that reports no progress: one warning after the timeout, then
    the simulator steps on."""
    sim = h.sim(**{window: 1}, lockstep_timeout_s=0.3, start_joint_states_subscribers=0)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: sim.connected, what="the start")
    for k in range(3):
        cmd.publish(command(k * PERIOD_NS, np.zeros(N - 1)))
        h.spin_until(lambda k=k: sim.counters["steps"] == k + 1, timeout_s=10.0,
                     what=f"step {k + 1}")
    if counter == "monitor_waits":
        assert sim.counters["monitor_waits"] == 1
    assert sim.counters[f"{counter}_expired"] == 1  # one warning, then it steps on
    assert sim.counters["timeouts"] == 0


def _alpha_m(stamp_ns: int) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = cx.time_msg(stamp_ns)
    msg.header.frame_id = "odom"
    return msg


def test_lockstep_steps_no_further_than_the_monitor_window(h):
    """monitor_window_states: the monitor's alpha_m stamps are its progress; the simulator
    does not step past a state while that many states are unanswered by it."""
    sim = h.sim(monitor_window_states=2, lockstep_timeout_s=30.0,
                start_joint_states_subscribers=0)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    monitor = h.publisher(Vector3Stamped, cv.TOPIC_ALPHA_M, cv.QOS_STREAM_PUBLISHER)
    h.spin_until(lambda: sim.connected and monitor.get_subscription_count() == 1,
                 what="the start and the alpha_m match")

    def answer(k: int) -> None:
        cmd.publish(command(k * PERIOD_NS, np.zeros(N - 1)))

    for k in range(2):  # nothing answered by the monitor yet: states 0, 1 may be stepped past
        answer(k)
        h.spin_until(lambda k=k: sim.counters["steps"] == k + 1, what=f"step {k + 1}")
    answer(2)
    h.spin_until(lambda: sim.counters["monitor_waits"] == 1, what="the wait for the monitor")
    h.spin_for(0.2)
    assert sim.counters["steps"] == 2  # state 2 is answered by the controller only
    assert not sim.monitor_caught_up()
    monitor.publish(_alpha_m(0))  # the monitor is done with state 0
    h.spin_until(lambda: sim.counters["steps"] == 3, what="the step the progress allows")
    answer(3)
    h.spin_for(0.2)
    assert sim.counters["steps"] == 3 and sim.counters["monitor_waits"] == 2
    monitor.publish(_alpha_m(3 * PERIOD_NS))  # caught up with the latest state
    h.spin_until(lambda: sim.counters["steps"] == 4, what="the next step")
    monitor.publish(_alpha_m(4 * PERIOD_NS))
    h.spin_until(sim.monitor_caught_up, what="the monitor at the latest state")
    assert sim.counters["timeouts"] == 0 and sim.counters["monitor_waits_expired"] == 0
    assert sim.counters["record_waits"] == 0  # no recorder waited for


def test_markers_go_on_after_a_reset(h):
    markers = h.record(MarkerArray, cv.TOPIC_MARKERS)
    sim = h.sim(marker_period_s=0.02, start_joint_states_subscribers=0)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: sim.connected, what="the start")

    def step_to(k: int) -> None:
        stamp = sim.state_stamp_ns
        cmd.publish(command(stamp, np.zeros(N - 1)))
        h.spin_until(lambda: sim.counters["steps"] == k, what=f"step {k}")

    for k in range(1, 11):
        step_to(k)
    client = h.probe.create_client(Trigger, cv.SERVICE_RESET)
    h.spin_until(client.service_is_ready, what="the reset service")
    future = client.call_async(Trigger.Request())
    h.spin_until(future.done, what="the reset")
    h.spin_for(0.05)
    before = len(markers)
    for k in range(11, 15):
        step_to(k)
    h.spin_for(0.05)
    # one marker every 2 periods of sim time, on the loop's clock: the reset state (stamp 11
    # periods) and the states after it go on at that period; on the simulator core's clock,
    # which restarts at 0, they would wait until 0.1 s of it had passed again
    assert len(markers) - before >= 2


def test_coulomb_wheels_report_their_slip_and_sliding_wheels_are_red(h):
    slip = h.record(Float64MultiArray, cv.TOPIC_WHEEL_SLIP)
    markers = h.record(MarkerArray, cv.TOPIC_MARKERS)
    sim = h.sim(start_joint_states_subscribers=0, marker_period_s=0.01,
                **{"contact.model": "coulomb", "contact.mu": 0.05})
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: sim.connected and slip, what="the first wheel_slip")
    for k in range(5):  # a strong torque on a slippery floor: wheels skid
        cmd.publish(command(k * PERIOD_NS, np.full(N - 1, 2.0)))
        h.spin_until(lambda k=k: sim.counters["steps"] == k + 1, what=f"step {k + 1}")
    h.spin_until(lambda: len(slip) >= 6 and len(markers) >= 6, what="six wheel_slip, markers")
    v_lat, sliding = mb.wheel_slip_values(slip[-1])
    rep = sim.sim.last_report
    np.testing.assert_array_equal(v_lat, rep.lateral_velocity_mps)
    np.testing.assert_array_equal(sliding, rep.sliding)
    assert sliding.any() and sim.counters["sliding_steps"] > 0
    wheels = next(m for m in markers[-1].markers if m.ns == "wheels")
    red = [c.r > 0.5 and c.g < 0.5 for c in wheels.colors]
    assert red == list(sliding)


def test_exact_wheels_publish_no_wheel_slip(h):
    slip = h.record(Float64MultiArray, cv.TOPIC_WHEEL_SLIP)
    sim = h.sim(start_joint_states_subscribers=0)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: sim.connected, what="the start")
    cmd.publish(command(0, np.zeros(N - 1)))
    h.spin_until(lambda: sim.counters["steps"] == 1, what="a step")
    h.spin_for(0.1)
    assert not slip and sim.counters["sliding_steps"] == 0


def test_absurd_torque_never_gives_nan(h):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    pose = h.record(PoseStamped, cv.TOPIC_HEAD_POSE)
    sim = h.sim()
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: js, what="state 0")
    cmd.publish(command(0, np.full(N - 1, 1e12)))  # finite, but the integration blows up
    h.spin_until(lambda: PERIOD_NS in stamps(js), what="the state after the period")
    assert sim.counters["unstable"] == 1
    assert finite_state_msgs(js)
    assert all(math.isfinite(m.pose.position.x) and math.isfinite(m.pose.position.y)
               for m in pose)


def test_state_that_diverges_even_without_torque_resets_the_robot(h):
    pose = h.record(PoseStamped, cv.TOPIC_HEAD_POSE)
    # nothing reads joint_states here: the simulator waits for the command publisher only
    sim = h.sim(start_joint_states_subscribers=0, **{"initial.head_xy_m": [2.0, 3.0]})
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: pose, what="state 0")
    cmd.publish(command(0, np.zeros(N - 1)))
    h.spin_until(lambda: sim.counters["steps"] == 1, what="a normal step")
    real_step = sim.sim.step

    def diverging(tau):
        raise sm.StateError("state became non-finite (test)")

    sim.sim.step = diverging  # every period blows up, whatever the torque
    cmd.publish(command(PERIOD_NS, np.full(N - 1, 0.5)))
    h.spin_until(lambda: sim.counters["diverged"] == 1, what="the divergence")
    assert sim.counters["unstable"] == 1
    h.spin_until(lambda: 2 * PERIOD_NS in stamps(pose), what="the state after it")
    after = next(m for m in pose if cx.time_ns(m.header.stamp) == 2 * PERIOD_NS)
    assert (after.pose.position.x, after.pose.position.y) == (2.0, 3.0)  # started over
    sim.sim.step = real_step
    cmd.publish(command(2 * PERIOD_NS, np.zeros(N - 1)))
    h.spin_until(lambda: sim.counters["steps"] == 3, what="stepping to go on")


def test_free_running_holds_the_latest_command_until_it_is_too_old(h):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    timeout_ns = 100_000_000  # 10 periods: a loaded machine may step several at once
    sim = h.sim(mode="free_running", command_timeout_s=timeout_ns * 1e-9)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    h.spin_until(lambda: len(js) >= 3, what="free-running states")
    assert sim.counters["steps"] >= 2  # no command needed to advance
    # stamped with the simulator's newest state, not the probe's newest (which may lag it)
    t_cmd = sim.state_stamp_ns
    tau = np.full(N - 1, 0.25)
    cmd.publish(command(t_cmd, tau))
    h.spin_until(lambda: sim.counters["timeouts"] >= 2, what="the command to go stale")
    after = new_states(js, t_cmd)
    held = [m for m in after if list(m.effort) == list(tau)]
    assert held, "the command was never applied"
    for m in after:
        # the state at T carries the torque applied from T - period, age T - period - t_cmd
        age = cx.time_ns(m.header.stamp) - PERIOD_NS - t_cmd
        if age > timeout_ns:
            assert list(m.effort) == [0.0] * (N - 1), f"stale command applied at age {age}"
        else:
            assert list(m.effort) in ([0.0] * (N - 1), list(tau))
    # a future-stamped command is unusable: zero torque from then on
    t_now = sim.state_stamp_ns
    cmd.publish(command(t_now + 100 * PERIOD_NS, tau))
    h.spin_until(lambda: sim.counters["future"] == 1, what="the future command")


def test_pause_stops_and_resumes_and_reset_returns_to_the_start(h):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    pose = h.record(PoseStamped, cv.TOPIC_HEAD_POSE)
    # no controller here: the simulator starts without a joint_commands publisher
    sim = h.sim(mode="free_running", real_time_factor=2.0, start_joint_commands_publishers=0,
                **{"initial.head_xy_m": [0.5, -0.25]})
    h.spin_until(lambda: len(js) >= 5, what="free-running states")

    def call(srv_type, name, request):
        client = h.probe.create_client(srv_type, name)
        h.spin_until(client.service_is_ready, what=f"service {name}")
        future = client.call_async(request)
        h.spin_until(future.done, what=f"{name} response")
        h.probe.destroy_client(client)
        return future.result()

    res = call(SetBool, cv.SERVICE_PAUSE, SetBool.Request(data=True))
    assert res.success and res.message == "paused"
    steps = sim.counters["steps"]
    h.spin_for(0.3)  # 60 periods would have passed at rtf 2
    assert sim.counters["steps"] == steps
    late = sim.counters["late_periods"]  # start-up on a loaded machine may have dropped some
    res = call(SetBool, cv.SERVICE_PAUSE, SetBool.Request(data=False))
    assert res.success and res.message == "running"
    h.spin_until(lambda: sim.counters["steps"] >= steps + 3, what="stepping to resume")
    # no catch-up burst after the pause: without re-anchoring, the 60 periods of the pause
    # would be due at once and 49 of them dropped (1 + 10 may be caught up). The policy itself
    # is tested with a fake clock in test_loop.py; here a stall of up to 0.25 s is tolerated.
    assert sim.counters["late_periods"] - late < 40
    # reset while paused: a running simulator may publish further states between reading
    # `before` and serving the reset, which would be taken for the reset state
    assert call(SetBool, cv.SERVICE_PAUSE, SetBool.Request(data=True)).success
    before = sim.state_stamp_ns
    res = call(Trigger, cv.SERVICE_RESET, Trigger.Request())
    assert res.success
    h.spin_until(lambda: any(cx.time_ns(m.header.stamp) > before for m in pose),
                 what="the reset state")
    reset = next(m for m in pose if cx.time_ns(m.header.stamp) > before)
    assert (reset.pose.position.x, reset.pose.position.y) == (0.5, -0.25)
    st = stamps(js)
    assert st == sorted(st), "sim time went back on reset"


def test_diagnostics_carry_counters_latency_and_rtf(h):
    from diagnostic_msgs.msg import DiagnosticArray

    diag = h.record(DiagnosticArray, cv.TOPIC_DIAGNOSTICS)
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    h.sim(diagnostics_period_s=0.05, mode="free_running")
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)

    def answer(msg):
        cmd.publish(command(cx.time_ns(msg.header.stamp), np.zeros(N - 1)))

    h.probe.create_subscription(JointState, cv.TOPIC_JOINT_STATES, answer, cv.QOS_STATE)
    h.spin_until(lambda: len(js) >= 20, what="20 states")
    first = len(diag)
    h.spin_until(lambda: len(diag) >= first + 2, what="diagnostics")
    values = {kv.key: kv.value for kv in diag[-1].status[0].values}
    for key in ("steps", "commands", "rejected", "future", "timeouts", "latency_median_ms",
                "latency_p99_ms", "latency_samples", "rtf", "sim_time_s"):
        assert key in values, key
    assert int(values["latency_samples"]) > 0
    assert float(values["latency_p99_ms"]) >= float(values["latency_median_ms"]) > 0.0
    assert float(values["rtf"]) > 0.0


@pytest.mark.parametrize(
    "name, value, rule",
    [
        ("dt_s", -1.0, "dt_s"),
        ("dt_s", 0.0, "must be > 0"),
        ("mode", "fast", "must be one of"),
        ("control_period_s", 0.0015, "integer multiple"),
        ("initial.phi_rad", [0.1, 0.2], "initial.phi_rad"),
        ("initial.head_xy_m", [1.0], "initial.head_xy_m"),
        ("executor", "multi", "must be one of"),
    ],
)
def test_simulator_rejects_bad_parameters_naming_them(h, name, value, rule):
    with pytest.raises((ParameterException, ValueError), match=rule) as info:
        SimulatorNode(context=h.context, parameter_overrides=overrides({name: value}))
    assert name in str(info.value)


@pytest.mark.parametrize("name, value", [("kind", "pid"), ("v_mps", 0.0),
                                         ("n_directions", 0), ("executor", "")])
def test_controller_rejects_bad_parameters_naming_them(h, name, value):
    with pytest.raises((ParameterException, ParameterValueError)) as info:
        ControllerNode(context=h.context, parameter_overrides=overrides({name: value}))
    assert name in str(info.value)


# ------------------------------------------------------------------------ controller


class StateFeeder:
    """Publishes simulator-core states as the simulator node would."""

    def __init__(self, h: Harness) -> None:
        self.js = h.publisher(JointState, cv.TOPIC_JOINT_STATES)
        self.pose = h.publisher(PoseStamped, cv.TOPIC_HEAD_POSE)
        self.twist = h.publisher(TwistStamped, cv.TOPIC_HEAD_TWIST)
        self.sim = Simulator(sm.SnakeParams())
        self.rep = self.sim.reset()

    def publish(self, t_ns: int, *, phi=None) -> None:
        rep = self.rep
        phi = rep.phi if phi is None else phi
        self.js.publish(cx.joint_state_msg(t_ns, NAMES, phi, rep.phi_dot, rep.tau_Nm))
        self.pose.publish(mb.pose_msg(t_ns, rep.r[0], rep.r[1], rep.yaw_rad))
        self.twist.publish(mb.twist_msg(t_ns, rep.r_dot[0], rep.r_dot[1], rep.yaw_rate_radps))


def goal(points, frame="odom", stamp_ns: int = 0) -> Path:
    msg = cx.path_msg(stamp_ns, points) if len(points) else Path()
    msg.header.frame_id = frame
    return msg


def test_controller_answers_each_state_with_its_stamp_and_rejects_bad_goals(h):
    cmds = h.record(JointState, cv.TOPIC_JOINT_COMMANDS)
    acks = h.record(Header, cv.TOPIC_GOAL_ACCEPTED)
    ctl = h.controller()
    feed = StateFeeder(h)
    goals = h.publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)

    feed.publish(0)  # no goal yet: no command
    h.spin_until(lambda: ctl.counters["no_goal"] == 1, what="the state without a goal")
    assert cmds == []

    goals.publish(goal([[0.0, 0.0], [1.0, 0.0]], stamp_ns=7_000_000_001))
    h.spin_until(lambda: ctl.counters["goals"] == 1 and acks, what="the goal and its ack")
    assert [cx.goal_ack(a) for a in acks] == [(7_000_000_001, "/controller")]
    path = ctl._controller.path
    bad_goals = (goal([[1.0, 1.0]]), goal([]), goal([[0.0, 0.0], [1.0, 0.0]], frame="map"),
                 goal([[0.0, 0.0], [math.nan, 1.0]]), goal([[2.0, 2.0], [2.0, 2.0]]))
    for i, bad in enumerate(bad_goals, 1):  # one at a time: the goal queue is 1 deep (latched)
        goals.publish(bad)
        h.spin_until(lambda i=i: ctl.counters["rejected_goals"] == i, what=f"rejection {i}")
    assert ctl.counters["goals"] == 1
    assert ctl._controller.path is path  # the previous goal stays in force

    feed.publish(PERIOD_NS)
    h.spin_until(lambda: len(cmds) == 1, what="the command")
    c = cmds[0]
    assert cx.time_ns(c.header.stamp) == PERIOD_NS
    assert list(c.name) == NAMES and len(c.effort) == N - 1
    assert np.isfinite(c.effort).all() and np.any(c.effort)
    expected = ctl._controller.compute(0.0, feed.rep.theta, feed.rep.r, feed.rep.r_dot)
    np.testing.assert_allclose(c.effort, expected.tau_Nm, rtol=1e-9, atol=1e-12)

    # a re-published state (its answer may have been lost): the same answer, not recomputed
    feed.publish(PERIOD_NS)
    h.spin_until(lambda: len(cmds) == 2, what="the repeated answer")
    assert ctl.counters["resent"] == 1
    assert list(cmds[1].effort) == list(cmds[0].effort)
    feed.publish(2 * PERIOD_NS)
    h.spin_until(lambda: len(cmds) == 3, what="the next command")
    assert stamps(cmds) == [PERIOD_NS, PERIOD_NS, 2 * PERIOD_NS]
    assert len(acks) == 1  # the rejected goals were not acknowledged


def test_controller_rejects_malformed_states_and_survives_a_sim_restart(h):
    cmds = h.record(JointState, cv.TOPIC_JOINT_COMMANDS)
    ctl = h.controller()
    feed = StateFeeder(h)
    goals = h.publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
    goals.publish(goal([[0.0, 0.0], [1.0, 0.0]]))
    h.spin_until(lambda: ctl.counters["goals"] == 1, what="the goal")

    feed.publish(50 * PERIOD_NS, phi=np.full(N - 2, 0.1))  # one joint short
    bad = feed.rep.phi.copy()
    bad[2] = math.nan
    feed.publish(51 * PERIOD_NS, phi=bad)
    h.spin_until(lambda: ctl.counters["rejected_states"] == 2, what="two rejected states")
    # a zero quaternion (an orientation never set) has no heading: rejected, not read as yaw 0
    t_ns = 51 * PERIOD_NS + PERIOD_NS // 2
    rep = feed.rep
    feed.js.publish(cx.joint_state_msg(t_ns, NAMES, rep.phi, rep.phi_dot, rep.tau_Nm))
    zero = mb.pose_msg(t_ns, rep.r[0], rep.r[1], rep.yaw_rad)
    zero.pose.orientation.z = zero.pose.orientation.w = 0.0
    feed.pose.publish(zero)
    feed.twist.publish(mb.twist_msg(t_ns, rep.r_dot[0], rep.r_dot[1], rep.yaw_rate_radps))
    h.spin_until(lambda: ctl.counters["rejected_states"] == 3, what="the zero quaternion")
    assert cmds == []
    feed.publish(52 * PERIOD_NS)
    h.spin_until(lambda: len(cmds) == 1, what="a command")
    # the simulator restarts: its time goes back to 0
    feed.publish(0)
    h.spin_until(lambda: len(cmds) == 2, what="the answer after the restart")
    assert ctl.counters["restarts"] == 1
    assert stamps(cmds) == [52 * PERIOD_NS, 0]
    assert all(np.isfinite(m.effort).all() for m in cmds)


def test_manipulability_node_publishes_finite_measures(h):
    s2 = h.record(Float64, cv.TOPIC_MANIPULABILITY)
    detail = h.record(Float64MultiArray, cv.TOPIC_MANIPULABILITY_DETAIL)
    am = h.record(Vector3Stamped, cv.TOPIC_ALPHA_M)
    node = h.add(ManipulabilityNode(context=h.context))
    feed = StateFeeder(h)
    feed.publish(0)
    h.spin_until(lambda: s2 and detail and am, what="the manipulability outputs")
    p = sm.SnakeParams()
    expected = sm.manipulability(p, feed.rep.theta, feed.rep.r_dot, "proposed")[1]
    assert s2[0].data == pytest.approx(expected, rel=1e-9)
    assert len(detail[0].data) == len(cv.MANIPULABILITY_DETAIL_LABELS)
    assert np.isfinite(detail[0].data).all()
    assert math.hypot(am[0].vector.x, am[0].vector.y) == pytest.approx(1.0)  # |alpha_m|
    assert am[0].header.frame_id == cv.FRAME_ODOM
    feed.publish(PERIOD_NS, phi=np.full(N - 1, math.nan))
    h.spin_until(lambda: node.counters["rejected_states"] == 1, what="the rejected state")
    assert len(s2) == 1


def test_manipulability_node_acknowledges_accepted_goals_only(h):
    acks = h.record(Header, cv.TOPIC_GOAL_ACCEPTED)
    node = h.add(ManipulabilityNode(context=h.context, namespace="/snake1"))
    goals = h.probe.create_publisher(Path, "/snake1/goal_path", cv.QOS_LATCHED)
    acks_ns = []
    h.probe.create_subscription(Header, "/snake1/goal_accepted", acks_ns.append,
                                cv.QOS_GOAL_ACCEPTED)
    goals.publish(goal([[2.0, 2.0], [2.0, 2.0]], stamp_ns=5))  # all points equal: rejected
    h.spin_until(lambda: node.counters["rejected_goals"] == 1, what="the rejected goal")
    goals.publish(goal([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]], stamp_ns=6))
    h.spin_until(lambda: acks_ns, what="the acknowledgment")
    assert node.counters["goals"] == 1
    assert [cx.goal_ack(a) for a in acks_ns] == [(6, "/snake1/manipulability")]
    assert acks == []  # on the node's own namespace only


def test_manipulability_node_alpha_m_is_the_controllers(h):
    """The monitor runs the controller's own law: with a goal, its alpha_m is the one the
    controller core computes for the same state, path and search settings."""
    from snake_controller.core import HeadTrackingController
    from snake_controller.node_config import ManipulabilityNodeConfig
    from snake_controller.paths import path_from_points

    am = h.record(Vector3Stamped, cv.TOPIC_ALPHA_M)
    node = h.add(ManipulabilityNode(context=h.context))
    points = [[0.0, 0.0], [1.0, 0.5], [3.0, 0.5]]
    goals = h.publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
    goals.publish(goal(points, stamp_ns=3))
    h.spin_until(lambda: node.counters["goals"] == 1, what="the goal")
    feed = StateFeeder(h)
    feed.sim.reset()
    for _ in range(30):  # a state in motion, so that w_m and alpha_t are both non-zero
        feed.rep = feed.sim.step(np.full(N - 1, 0.5))
    feed.publish(PERIOD_NS)
    h.spin_until(lambda: am, what="alpha_m")
    rep = feed.rep
    cfg = ManipulabilityNodeConfig()
    law = HeadTrackingController(cfg.robot, cfg.search, path_from_points(np.array(points)))
    out = law.compute(0.0, rep.theta, rep.r, rep.r_dot)
    assert np.linalg.norm(out.alpha_t) > 0.1 and out.w_m > 0.0
    got = np.array([am[0].vector.x, am[0].vector.y])
    np.testing.assert_allclose(got, out.alpha_m, rtol=0, atol=1e-12)


# ------------------------------------------------------------------------ executors


@pytest.mark.parametrize("kind", EXECUTORS)
def test_lockstep_loop_runs_on_each_executor(domain_id, kind):
    """Simulator + controller in one executor of each kind: the loop advances."""
    h = Harness(domain_id, executor=kind)
    try:
        sim = h.sim()
        h.controller()
        goals = h.publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        goals.publish(goal([[0.0, 0.0], [1.0, 0.0]]))
        h.spin_until(lambda: sim.counters["steps"] >= 20, what="20 lockstep steps")
        assert sim.counters["timeouts"] == 0 and sim.counters["rejected"] == 0
        assert sim.counters["commands"] == sim.counters["steps"]
    finally:
        h.close()


# ------------------------------------------------------------------------ rates and decimation


def _run_lockstep_then_hold(h, steps: int, **sim_params):
    """Simulator (lockstep, 1 ms period) + controller until ``steps`` periods, then the
    controller leaves and the simulator waits; returns the simulator."""
    sim = h.sim(control_period_s=0.001, dt_s=0.001, republish_period_s=60.0,
                lockstep_timeout_s=60.0, **sim_params)
    ctl = h.controller()
    goals = h.publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
    goals.publish(goal([[0.0, 0.0], [1.0, 0.0]]))
    h.spin_until(lambda: sim.counters["steps"] >= steps, what=f"{steps} lockstep steps")
    h.executor.remove_node(ctl)
    h.nodes.remove(ctl)
    ctl.destroy_node()
    return sim


def test_clock_and_side_forces_follow_their_sim_time_periods(h):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    clock = h.record(Clock, cv.TOPIC_CLOCK)
    forces = h.record(Float64MultiArray, cv.TOPIC_SIDE_FORCES)
    sim = _run_lockstep_then_hold(h, 30, clock_period_s=0.005, side_forces_period_s=0.003)
    last_ms = sim.state_stamp_ns // 1_000_000
    h.spin_until(lambda: js and cx.time_ns(js[-1].header.stamp) == sim.state_stamp_ns,
                 what="the last state")
    assert stamps(js) == [k * 1_000_000 for k in range(last_ms + 1)]
    want_clock = [k * 1_000_000 for k in range(0, last_ms + 1, 5)]
    h.spin_until(lambda: len(clock) >= len(want_clock), what="the /clock messages")
    h.spin_until(lambda: len(forces) >= last_ms // 3 + 1, what="the side_forces messages")
    h.spin_for(0.1)  # nothing more comes
    assert [cx.time_ns(c.clock) for c in clock] == want_clock
    assert len(forces) == last_ms // 3 + 1
    assert all(len(f.data) == N and np.isfinite(f.data).all() for f in forces)


def test_zero_periods_publish_clock_and_side_forces_with_every_state(h):
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    clock = h.record(Clock, cv.TOPIC_CLOCK)
    forces = h.record(Float64MultiArray, cv.TOPIC_SIDE_FORCES)
    sim = _run_lockstep_then_hold(h, 12, clock_period_s=0.0, side_forces_period_s=0.0)
    n_states = sim.state_stamp_ns // 1_000_000 + 1
    h.spin_until(lambda: len(js) == n_states and len(clock) == n_states
                 and len(forces) == n_states, what="one of each per state")
    assert [cx.time_ns(c.clock) for c in clock] == stamps(js)


def test_reused_messages_carry_each_state_own_values(h):
    """The simulator rewrites one message per topic: every received state is its own."""
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    pose = h.record(PoseStamped, cv.TOPIC_HEAD_POSE)
    sim = _run_lockstep_then_hold(h, 20)
    h.spin_until(lambda: len(pose) == sim.state_stamp_ns // 1_000_000 + 1, what="the poses")
    positions = [tuple(m.position) for m in js]
    assert len(set(positions)) == len(positions), "two states carry the same joint angles"
    assert all(m.name == NAMES for m in js)
    xs = [m.pose.position.x for m in pose]
    assert len(set(xs)) == len(xs)
    np.testing.assert_array_equal(js[-1].position, sim.sim.last_report.phi)


def test_manipulability_detail_follows_its_period_and_matches_sigma2(h):
    s2 = h.record(Float64, cv.TOPIC_MANIPULABILITY)
    detail = h.record(Float64MultiArray, cv.TOPIC_MANIPULABILITY_DETAIL)
    am = h.record(Vector3Stamped, cv.TOPIC_ALPHA_M)
    node = h.add(ManipulabilityNode(context=h.context,
                                    parameter_overrides=overrides({"detail_period_s": 0.003})))
    feed = StateFeeder(h)
    for k in range(10):
        feed.publish(k * 1_000_000)
        h.spin_until(lambda k=k: node.counters["states"] == k + 1, what=f"state {k}")
    h.spin_until(lambda: len(s2) == 10 and len(am) == 10 and len(detail) == 4,
                 what="sigma2 and alpha_m for every state, detail for 0, 3, 6, 9 ms")
    assert stamps(am) == [k * 1_000_000 for k in range(10)]
    label = cv.MANIPULABILITY_DETAIL_LABELS.index("sigma2_proposed")
    for i, k in enumerate((0, 3, 6, 9)):
        assert detail[i].data[label] == s2[k].data


@pytest.fixture
def h_events(domain_id):
    harness = Harness(domain_id, executor="events")
    yield harness
    harness.close()


def test_free_running_at_1_khz_rejects_bad_commands_with_zero_torque(h_events):
    """A NaN answer to every state at 1 kHz: each is counted, zero torque, no NaN out."""
    h = h_events
    js = h.record(JointState, cv.TOPIC_JOINT_STATES)
    sim = h.sim(mode="free_running", control_period_s=0.001, dt_s=0.001)
    cmd = h.publisher(JointState, cv.TOPIC_JOINT_COMMANDS, cv.QOS_COMMAND)
    bad = np.where(np.arange(N - 1) == 2, np.nan, 0.5)
    h.probe.create_subscription(
        JointState, cv.TOPIC_JOINT_STATES,
        lambda m: cmd.publish(command(cx.time_ns(m.header.stamp), bad)), cv.QOS_STATE)
    h.spin_until(lambda: sim.counters["rejected"] >= 100, timeout_s=60.0,
                 what="100 rejected commands")
    assert sim.counters["rejected"] == sim.counters["commands"]
    assert finite_state_msgs(js)
    assert all(list(m.effort) == [0.0] * (N - 1) for m in js)
    assert sim.counters["zero_torque_steps"] == sim.counters["steps"]


def test_cpu_meter_counts_the_wrapped_work_only():
    from snake_node_kit.cpu import CpuMeter

    meter = CpuMeter()
    t_end = time.thread_time() + 0.02
    while time.thread_time() < t_end:  # 20 ms of CPU outside the meter
        pass
    meter.start()
    t_end = time.thread_time() + 0.03
    while time.thread_time() < t_end:  # 30 ms inside
        pass
    meter.stop()
    values = {k: float(v) for k, v in meter.values().items()}
    assert 0.03 <= values["work_cpu_s"] < 0.045
    assert values["cpu_s"] >= values["work_cpu_s"] + 0.02


def test_throttled_logger_decides_per_call_site_before_rclpy():
    from snake_node_kit.logs import ThrottledLogger

    class Recorder:
        def __init__(self):
            self.lines = []

        def warning(self, msg):
            self.lines.append(("warn", msg))

        def error(self, msg):
            self.lines.append(("error", msg))

    rec = Recorder()
    log = ThrottledLogger(rec)
    sent = [log.warn(f"a {k}", 60.0) for k in range(5)]  # one call site: only the first
    assert sent == [True, False, False, False, False]
    assert log.error("b", 60.0)  # another call site
    assert [log.warn(f"c {k}", 0.0) for k in range(2)] == [True, True]  # no throttle
    assert [m for _, m in rec.lines] == ["a 0", "b", "c 0", "c 1"]
    assert [lv for lv, _ in rec.lines] == ["warn", "error", "warn", "warn"]


def test_throttled_logger_logs_warnings_and_errors_through_one_rclpy_logger():
    # rclpy refuses a second severity from one calling line: warn and error must reach it
    # from different lines
    import rclpy.logging

    from snake_node_kit.logs import ThrottledLogger

    log = ThrottledLogger(rclpy.logging.get_logger("throttled_logger_test"))
    assert log.warn("first a warning", 0.0)
    assert log.error("then an error", 0.0)
    assert log.warn("a warning again", 0.0)
