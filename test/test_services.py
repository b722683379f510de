"""``ros2 service call`` of the simulator's ``pause`` and ``reset``, on the separate simulator node
and on the real-time loop's edge (``snake-realtime``), with the real command line (skipped
without it, see ``ros2_command.py``).

* ``pause {data: true}`` answers success and sim time stops (no state more than one period
  past the answer's; the real-time edge still publishes the periods the loop had queued for
  it before the pause); ``{data: false}`` lets it go on;
* ``reset`` answers success and the next states start again from the initial pose (head at
  the origin) while sim time goes on.
"""

from __future__ import annotations

import time

import pytest
from rosproc import Suite, close_suite, require_executables, wait_for

PERIOD_NS = 10_000_000  # control_period_s of the shipped config
#: Wall time [s] a paused simulator is watched for not stepping.
PAUSED_WATCH_S = 0.5


@pytest.mark.parametrize("loop", ["nodes", "in-process"])
def test_pause_and_reset_answer_ros2_service_call(tmp_path, loop):
    from geometry_msgs.msg import PoseStamped
    from ros2_command import run_ros2
    from rosgraph_msgs.msg import Clock

    from snake_msgs_py import conventions as cv
    from snake_msgs_py.conversions import time_ns

    require_executables(("snake_bringup", "snake-bringup"))
    suite = Suite(f"services-{loop}", tmp_path / "logs")
    try:
        # the real-time loop free running (paced): in lockstep it runs about 100 times faster
        # than real time, and an observer keeps only the newest of its head poses
        mode = ["--mode", "free_running"] if loop == "in-process" else []
        run = suite.start("snake_bringup", "snake-bringup", "--no-record", "--loop", loop,
                          *mode, "--log-dir", str(tmp_path / "run-logs"), name="bringup")
        obs = suite.observer
        clock = obs.subscribe(Clock, cv.TOPIC_CLOCK, obs.qos())
        pose = obs.subscribe(PoseStamped, cv.TOPIC_HEAD_POSE, obs.qos())

        def now_ns() -> int:
            last = clock.last()
            return -1 if last is None else time_ns(last.clock)

        wait_for(lambda: now_ns() >= 1_000_000_000 or not run.running, 90.0, "sim time 1 s")
        assert run.running, run.output()
        wait_for(lambda: (pose.last() is not None and pose.last().pose.position.x > 0.1)
                 or not run.running, 60.0, "the head 0.1 m along the goal")
        assert run.running, run.output()

        rc, out = run_ros2(suite, "service", "call", "/pause", "std_srvs/srv/SetBool",
                           "{data: true}", timeout_s=60.0, name="pause")
        assert rc == 0 and "success=True" in out, out
        paused_at = now_ns()
        if loop == "in-process":
            # the loop stops at once; the edge still publishes the periods in its queue
            def settled():
                before = now_ns()
                time.sleep(0.2)
                return now_ns() == before

            wait_for(settled, 10.0, "the edge's queue to run dry after the pause")
            paused_at = now_ns()
        time.sleep(PAUSED_WATCH_S)  # a paused simulator must not step meanwhile
        assert now_ns() - paused_at <= 2 * PERIOD_NS, (paused_at, now_ns())

        rc, out = run_ros2(suite, "service", "call", "/pause", "std_srvs/srv/SetBool",
                           "{data: false}", timeout_s=60.0, name="resume")
        assert rc == 0 and "success=True" in out, out
        wait_for(lambda: now_ns() >= paused_at + 20 * PERIOD_NS, 30.0, "sim time going on")

        far = pose.last()
        before_ns = time_ns(far.header.stamp)
        rc, out = run_ros2(suite, "service", "call", "/reset", "std_srvs/srv/Trigger",
                           timeout_s=60.0, name="reset")
        assert rc == 0 and "success=True" in out, out

        def back_home():
            return [m for m in pose.snapshot() if time_ns(m.header.stamp) > before_ns
                    and abs(m.pose.position.x) < 0.02 and abs(m.pose.position.y) < 0.02]

        home = wait_for(back_home, 30.0, "a head pose back at the origin after the reset")
        assert time_ns(home[0].header.stamp) > before_ns  # sim time went on
    finally:
        close_suite(suite)
