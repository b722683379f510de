"""Start only when connected, with the real executables as processes (like ``ros2 run``).

* A simulator whose peers are not there holds t = 0 in either mode: it publishes no state and
  steps nothing (its /diagnostics say ``connected`` False, sim time 0), and starts at state 0
  when a controller comes.
* ``snake-bringup --mode free_running --record DIR``: the bag holds the run from t = 0 (one
  state per period, none missing), the first state is answered and the first periods carry
  the controller's torque.

Each world has its own leased ROS_DOMAIN_ID; all traffic is loopback; waits are bounded polls
(on diagnostics, matched counts and received stamps), never sleeps for discovery.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import rosproc as rp  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402

PERIOD_NS = 10_000_000
#: Diagnostics messages of a waiting simulator observed before judging that it holds t = 0.
HELD_DIAGNOSTICS = 8
_STATE_TYPES = {cv.TOPIC_JOINT_STATES: JointState, cv.TOPIC_HEAD_POSE: PoseStamped,
                cv.TOPIC_HEAD_TWIST: TwistStamped}




@pytest.mark.parametrize("mode", ["free_running", "lockstep"])
def test_simulator_holds_t0_until_a_controller_is_matched(tmp_path, mode):
    rp.require_executables(("snake_sim", "simulator"), ("snake_controller", "controller"))
    suite = rp.Suite(f"{__name__}.hold-{mode}", tmp_path)
    try:
        obs = suite.observer
        js = obs.subscribe(JointState, cv.TOPIC_JOINT_STATES)
        diag = obs.diagnostics()
        goal = obs.publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        goal.publish(cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]]))
        sim = suite.start("snake_sim", "simulator", "--ros-args", "-p", f"mode:={mode}",
                          "-p", "diagnostics_period_s:=0.1")
        # the observer reads joint_states: only the joint_commands publisher is missing
        obs.wait_publishers(js, 1, timeout_s=30.0)
        obs.wait_until(lambda: obs.counter("simulator", "wall_s") >= 0.0, 30.0,
                       "the simulator's diagnostics")
        first = len(diag)
        obs.wait_until(lambda: len(diag) >= first + HELD_DIAGNOSTICS, 30.0,
                       f"{HELD_DIAGNOSTICS} diagnostics while waiting")
        held = obs.latest_diagnostics("simulator")
        assert held["steps"] == "0" and float(held["sim_time_s"]) == 0.0, held
        assert len(js) == 0, "a state was published before the controller was matched"
        assert held.get("connected") == "False", held
        assert sim.running, sim.output()

        ctl = suite.start("snake_controller", "controller", "--ros-args",
                          "-p", "use_sim_time:=true")
        obs.wait_until(lambda: obs.counter("simulator", "commands") >= 20, 60.0,
                       "20 answered states")
        st = [cx.time_ns(m.header.stamp) for m in js.snapshot()]
        assert st[0] == 0, f"first state stamped {st[0]} ns"
        assert np.all(np.diff(sorted(set(st))) == PERIOD_NS)
        started = obs.latest_diagnostics("simulator")
        assert started["connected"] == "True"
        assert "peers matched after" in sim.output()
        assert "STARTING WITHOUT ALL PEERS" not in sim.output()
        assert sim.stop() == 0 and ctl.stop() == 0
    finally:
        rp.close_suite(suite)


def test_simulator_starts_anyway_after_start_timeout(tmp_path):
    rp.require_executables(("snake_sim", "simulator"))
    suite = rp.Suite(f"{__name__}.timeout", tmp_path)
    try:
        obs = suite.observer
        js = obs.subscribe(JointState, cv.TOPIC_JOINT_STATES)
        sim = suite.start("snake_sim", "simulator", "--ros-args", "-p", "mode:=free_running",
                          "-p", "start_timeout_s:=0.5")
        obs.wait_until(lambda: len(js) >= 5, 60.0, "states after the start timeout")
        sim.wait_for_output(r"STARTING WITHOUT ALL PEERS: .*joint_commands publishers: 0 of 1",
                            10.0)
        # (the observer may be matched after the start: no claim on the first stamp)
        st = [cx.time_ns(m.header.stamp) for m in js.snapshot()]
        assert np.all(np.diff(st) == PERIOD_NS)
        assert sim.stop() == 0
    finally:
        rp.close_suite(suite)


def _bag_messages(folder: Path, topic: str, msg_type) -> list[tuple[int, object]]:
    from snake_bag import read_bag

    return [(m.log_time_ns, deserialize_message(m.data, msg_type))
            for m in read_bag(folder, topics=[topic])]


def test_free_running_bringup_records_from_t0_and_answers_the_first_state(tmp_path):
    rp.require_executables(("snake_bringup", "snake-bringup"), ("snake_sim", "simulator"))
    suite = rp.Suite(f"{__name__}.bringup", tmp_path)
    bag = tmp_path / "bag"
    try:
        p = suite.start("snake_bringup", "snake-bringup", "--mode", "free_running",
                        "--record", str(bag), "--duration", "3",
                        "--log-dir", str(tmp_path / "nodes"))
        rc = p.wait(180.0)
        assert rc == 0, p.output()
    finally:
        rp.close_suite(suite)
    states = _bag_messages(bag, "/" + cv.TOPIC_JOINT_STATES, JointState)
    st = [cx.time_ns(m.header.stamp) for _, m in states]
    assert st[0] == 0, f"the bag starts at {st[0] * 1e-9:g} s"
    # --duration 3: the states at t = 0 .. 3.00 s inclusive, not one more (the simulator
    # stops stepping there itself; free running, it would go on while the stop travels)
    assert st == [k * PERIOD_NS for k in range(301)], \
        f"{len(st)} states, the last at {st[-1] * 1e-9:.3f} s"
    commands = _bag_messages(bag, "/" + cv.TOPIC_JOINT_COMMANDS, JointState)
    answered = {cx.time_ns(m.header.stamp) for _, m in commands}
    assert 0 in answered, "the first state was not answered"
    # the state at k carries the torque of period k - 1: the controller's, from the start
    first_torque = next(k for k, (_, m) in enumerate(states) if np.any(m.effort))
    assert first_torque <= 50, f"zero torque for the first {first_torque} periods"
    sim_log = (tmp_path / "nodes" / "simulator.log").read_text()
    assert "peers matched after" in sim_log and "/joint_states subscribers: 3" in sim_log, sim_log


@pytest.mark.parametrize("duration, states", [("0.255", 26)])  # D between two periods
def test_lockstep_bringup_duration_is_exact(tmp_path, duration, states):
    """``snake-bringup --duration D --record DIR`` (what ``make demo`` runs with D = 30): the
    bag holds the states at t = 0 .. D inclusive (the last control period at or before D),
    one each, whatever the load; /clock ends there too."""
    rp.require_executables(("snake_bringup", "snake-bringup"))
    suite = rp.Suite(f"{__name__}.duration{duration}", tmp_path)
    bag = tmp_path / "bag"
    try:
        p = suite.start("snake_bringup", "snake-bringup", "--duration", duration,
                        "--record", str(bag), "--log-dir", str(tmp_path / "nodes"))
        rc = p.wait(180.0)
        assert rc == 0, p.output()
    finally:
        rp.close_suite(suite)
    for topic in (cv.TOPIC_JOINT_STATES, cv.TOPIC_HEAD_POSE, cv.TOPIC_HEAD_TWIST):
        msgs = _bag_messages(bag, "/" + topic, _STATE_TYPES[topic])
        stamps = sorted({cx.time_ns(m.header.stamp) for _, m in msgs})
        assert stamps == [k * PERIOD_NS for k in range(states)], \
            f"{topic}: {len(stamps)} states, the last at {stamps[-1] * 1e-9:.3f} s"
    from rosgraph_msgs.msg import Clock

    clock = [cx.time_ns(m.clock) for _, m in _bag_messages(bag, "/clock", Clock)]
    assert max(clock) == (states - 1) * PERIOD_NS
    sim_log = (tmp_path / "nodes" / "simulator.log").read_text()
    assert "stop_at_s reached" in sim_log, sim_log


def test_lockstep_bringup_monitor_outputs_hold_every_state(tmp_path):
    """Lockstep ``snake-bringup --record``: the simulator waits for the manipulability monitor
    too (monitor_window_states), so the bag holds an /alpha_m (stamped with its state) and a
    /manipulability for every state, the last one included."""
    rp.require_executables(("snake_bringup", "snake-bringup"))
    suite = rp.Suite(f"{__name__}.monitor", tmp_path)
    bag = tmp_path / "bag"
    states = 151  # --duration 1.5: t = 0 .. 1.50 s
    # a monitor slower than the controller (20x its candidate directions): unwaited for, it
    # falls more than its history depth behind and drops states
    config = tmp_path / "snake.yaml"
    text = (Path(__file__).resolve().parents[1] / "config" / "snake.yaml").read_text()
    head, sep, tail = text.partition("/**/manipulability:")
    config.write_text(head + sep + tail.replace("n_directions: 16", "n_directions: 320", 1))
    try:
        p = suite.start("snake_bringup", "snake-bringup", "--duration", "1.5",
                        "--config", str(config),
                        "--record", str(bag), "--log-dir", str(tmp_path / "nodes"))
        rc = p.wait(180.0)
        assert rc == 0, p.output()
    finally:
        rp.close_suite(suite)
    want = [k * PERIOD_NS for k in range(states)]
    js = _bag_messages(bag, "/" + cv.TOPIC_JOINT_STATES, JointState)
    assert sorted(cx.time_ns(m.header.stamp) for _, m in js) == want
    from geometry_msgs.msg import Vector3Stamped
    from std_msgs.msg import Float64

    alpha_m = sorted(cx.time_ns(m.header.stamp)
                     for _, m in _bag_messages(bag, "/" + cv.TOPIC_ALPHA_M, Vector3Stamped))
    missing = sorted(set(want) - set(alpha_m))
    assert alpha_m == want, f"/alpha_m: {len(alpha_m)} of {states}, missing {missing[:10]}"
    sigma2 = _bag_messages(bag, "/" + cv.TOPIC_MANIPULABILITY, Float64)
    assert len(sigma2) == states, f"/manipulability: {len(sigma2)} of {states}"
    sim_log = (tmp_path / "nodes" / "simulator.log").read_text()
    assert "manipulability monitor reported no progress" not in sim_log, sim_log
