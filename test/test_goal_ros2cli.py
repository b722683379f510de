"""A goal from the standard tool: the real ``ros2 topic pub --once`` against the suite's processes.

``ros2 topic pub`` publishes volatile (reliable, volatile, depth 10) and leaves the stamp 0;
the controller must take such a goal (its volatile goal reader), acknowledge it on
``goal_accepted`` with stamp 0, and follow it; a degenerate goal is refused with a log line
naming the problem and no acknowledgment. One leased domain, loopback only; simulator
(lockstep: it steps only once commands come) and controller are processes started like
``ros2 run``; waits are bounded polls, never sleeps for discovery.
"""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import rosproc as rp  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from ros2_command import run_ros2  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402

#: The command the README gives (x axis toward +x, frame odom, stamp left 0).
GOAL = ("{header: {frame_id: odom}, poses: [{pose: {position: {x: 0.0, y: 0.0}}}, "
        "{pose: {position: {x: 1.0, y: 0.0}}}]}")


def _pub(suite, goal: str) -> None:
    rc, out = run_ros2(suite, "topic", "pub", "--once", "/goal_path", "nav_msgs/msg/Path", goal,
                       timeout_s=60.0)
    assert rc == 0, out


@pytest.fixture
def world(tmp_path):
    rp.require_executables(("snake_sim", "simulator"), ("snake_controller", "controller"))
    suite = rp.Suite(__name__, tmp_path / "logs")
    try:
        yield suite
    finally:
        rp.close_suite(suite)


def test_ros2_topic_pub_once_goal_is_acknowledged_and_followed(world):
    obs = world.observer
    acks = obs.subscribe(Header, cv.TOPIC_GOAL_ACCEPTED, cv.QOS_GOAL_ACCEPTED)
    cmds = obs.subscribe(JointState, cv.TOPIC_JOINT_COMMANDS)
    poses = obs.subscribe(PoseStamped, cv.TOPIC_HEAD_POSE)
    world.start("snake_sim", "simulator")
    ctl = world.start("snake_controller", "controller", "--ros-args", "-p", "use_sim_time:=true")
    obs.wait_publishers(cmds, 1, timeout_s=60.0)
    obs.wait_publishers(acks, 1, timeout_s=60.0)  # the acknowledgment is volatile
    obs.wait_graph(lambda n: n.count_subscribers("/goal_path") >= 2, "the controller's readers")
    obs.wait_until(lambda: len(poses), 60.0, "the simulator's first state")
    assert not cmds.snapshot(), "commands before any goal"
    _pub(world, GOAL)
    ack = obs.wait_until(lambda: acks.snapshot(), 30.0, "the acknowledgment")[0]
    assert cx.goal_ack(ack) == (0, "/controller")  # the goal's own stamp, 0
    # followed: the lockstep loop runs on the controller's commands, the head along +x
    obs.wait_until(lambda: any(cx.time_ns(m.header.stamp) >= 5_000_000_000
                               for m in poses.snapshot()), 120.0, "5 s of sim time")
    by_stamp = {cx.time_ns(m.header.stamp): m.pose.position for m in poses.snapshot()}
    assert by_stamp[5_000_000_000].x - by_stamp[0].x > 1.0, (by_stamp[0], by_stamp[5_000_000_000])
    assert len(cmds) >= 500
    assert "new goal: LinePath of 2 poses" in ctl.output()
    assert "incompatible QoS" not in ctl.output(), ctl.output()
    assert len(acks) == 1  # once, though it matched one reader only


@pytest.mark.parametrize("goal, reason", [
    ("{header: {frame_id: odom}, poses: [{pose: {position: {x: 1.0}}}]}",
     "goal path has 1 poses, needs at least 2"),
    ("{header: {frame_id: odom}, poses: [{pose: {position: {x: 1.0, y: 2.0}}}, "
     "{pose: {position: {x: 1.0, y: 2.0}}}]}",
     "goal path points are all the same: 2 poses at [1.0, 2.0]"),
    ("{header: {frame_id: odom}, poses: [{pose: {position: {x: .nan}}}, "
     "{pose: {position: {x: 1.0}}}]}",
     "goal path holds NaN or inf coordinates: pose 0 is [nan, 0.0]"),
    ("{header: {frame_id: map}, poses: [{pose: {position: {x: 0.0}}}, "
     "{pose: {position: {x: 1.0}}}]}",
     "goal path frame is 'map', expected 'odom'"),
], ids=["one-pose", "equal-poses", "nan", "wrong-frame"])
def test_ros2_topic_pub_degenerate_goal_is_refused_with_its_reason(world, goal, reason):
    obs = world.observer
    acks = obs.subscribe(Header, cv.TOPIC_GOAL_ACCEPTED, cv.QOS_GOAL_ACCEPTED)
    ctl = world.start("snake_controller", "controller")
    obs.wait_graph(lambda n: n.count_subscribers("/goal_path") >= 2, "the controller's readers")
    # the acknowledgment is volatile: matched before the good goal goes, or it is not seen
    obs.wait_publishers(acks, 1, timeout_s=60.0)
    _pub(world, goal)
    ctl.wait_for_output(r"rejected goal_path: .*", 30.0)
    assert f"rejected goal_path: {reason}" in ctl.output(), ctl.output()
    # then a good goal is taken: its acknowledgment is the only one (none for the bad goal)
    _pub(world, GOAL)
    obs.wait_until(lambda: acks.snapshot(), 30.0, "the good goal's acknowledgment")
    assert [cx.goal_ack(m) for m in acks.snapshot()] == [(0, "/controller")]
