"""The composed suite (every node in one process, one executor) as ``snake-bringup --composed``.

One run in lockstep with the recorder, on a leased domain: the bag holds every state from
t = 0 without a gap, and the head trace equals the offline closed loop of the same scenario
(tau_k = controller(state_k) held over period k) up to the rounding of the state's trip
through messages.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import rosproc as rp  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from snake_bag import read_bag  # noqa: E402
from snake_msgs_py.conversions import time_ns  # noqa: E402

DURATION_S = 2.0
PERIOD_NS = 10_000_000


@pytest.fixture(scope="module")
def composed_bag(tmp_path_factory):
    rp.require_executables(("snake_bringup", "snake-bringup"), ("snake_bringup", "snake-composed"))
    root = tmp_path_factory.mktemp("composed")
    suite = rp.Suite(f"{__name__}", root)
    try:
        bag = root / "bag"
        rc, out = suite.run("snake_bringup", "snake-bringup", "--composed", "--mode", "lockstep",
                            "--duration", f"{DURATION_S:g}", "--record", str(bag),
                            "--log-dir", str(root / "logs"), timeout_s=180.0)
        assert rc == 0, out
        yield bag, out
    finally:
        rp.close_suite(suite)


def _by_stamp(bag, topic, msg_type) -> dict[int, object]:
    msgs = (deserialize_message(m.data, msg_type) for m in read_bag(bag, topics=[topic]))
    return {time_ns(m.header.stamp): m for m in msgs}


def test_composed_bringup_records_every_state_from_t0(composed_bag):
    bag, out = composed_bag
    assert "suite" in out
    states = _by_stamp(bag, "/joint_states", JointState)
    last = max(states) // PERIOD_NS
    assert last == round(DURATION_S * 100)  # t = 0 .. DURATION_S inclusive, not one more
    missing = [k for k in range(last + 1) if k * PERIOD_NS not in states]
    assert not missing, f"joint_states missing for periods {missing[:10]}"


def offline_head_trace(duration_s: float) -> np.ndarray:
    """(N+1, 2) head positions of the offline closed loop (shipped defaults, x-axis goal):
    tau_k = controller(state_k) held over period k, as in lockstep."""
    import snake_model as sm
    from snake_controller.config import ControllerConfig
    from snake_controller.factory import make_controller
    from snake_controller.paths import LinePath
    from snake_sim.core import SimConfig, Simulator

    params = sm.SnakeParams()
    sim = Simulator(params, SimConfig())
    ctl = make_controller("proposed", params, ControllerConfig(), LinePath((0.0, 0.0), (1.0, 0.0)))
    rep = sim.reset()
    trace = [rep.r.copy()]
    for _ in range(round(duration_s / sim.config.control_period_s)):
        rep = sim.step(ctl.compute(rep.t_s, rep.theta, rep.r, rep.r_dot).tau_Nm)
        trace.append(rep.r.copy())
    return np.array(trace)


def test_composed_lockstep_equals_the_offline_experiment(composed_bag):
    bag, _ = composed_bag
    poses = _by_stamp(bag, "/head_pose", PoseStamped)
    n = round(DURATION_S * 100)
    ros = np.array([[poses[k * PERIOD_NS].pose.position.x, poses[k * PERIOD_NS].pose.position.y]
                    for k in range(n + 1)])
    offline = offline_head_trace(DURATION_S)
    # the state crosses messages (yaw as a quaternion): equal up to rounding, not bit for bit
    np.testing.assert_allclose(ros, offline[: n + 1], rtol=0.0, atol=1e-9)
