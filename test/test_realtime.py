"""snake-realtime: the loop process and its ROS edge, as a user runs them (DDS on loopback)."""

from __future__ import annotations

import json
import signal

import numpy as np
import pytest
import rosproc as rp
from sensor_msgs.msg import JointState

from snake_bag import bag_info
from snake_msgs_py import conventions as cv
from snake_study.load_bag import load_run
from snake_study.run import run_experiment
from snake_study.scenario import ExperimentSetup


def _require():
    rp.require_executables(("snake_bringup", "snake-realtime"))


def _topic_counts(bag) -> dict[str, int]:
    return {t["name"]: t["message_count"] for t in bag_info(bag)["topics"]}


def test_lockstep_bag_holds_every_period_and_equals_the_offline_experiment(tmp_path):
    _require()
    suite = rp.Suite(f"{__name__}.lockstep", tmp_path)
    try:
        bag = tmp_path / "bag"
        stats = tmp_path / "stats.json"
        rc, out = suite.run("snake_bringup", "snake-realtime", "--record", str(bag),
                            "--duration", "2", "--stats-json", str(stats), "--rt-priority", "0",
                            timeout_s=120.0)
        assert rc == 0, out
        numbers = json.loads(stats.read_text())
        assert numbers["steps"] == 200 and numbers["edge_records"] == 200
        assert numbers["record_overflows"] == 0
        assert numbers["loop_started"]["rclpy_loaded"] is False  # the loop process has no rclpy
        meta = bag_info(bag)["custom_data"]
        assert meta["simulator:mode"] == "'lockstep'" and meta["controller:kind"] == "'proposed'"
        assert (meta["record_overflows"], meta["periods_stepped"], meta["records_written"],
                meta["cut_short"]) == ("0", "200", "200", "false")
        counts = _topic_counts(bag)
        # /tf: the head's frame of every head_pose, for viewers (docs/foxglove.md)
        for topic in ("/joint_states", "/head_pose", "/head_twist", "/joint_commands",
                      "/manipulability", "/alpha_m", "/tf"):
            assert counts[topic] == 200, (topic, counts)
        # the independent readers take the bag as it is: rosbags from its stored definitions,
        # Foxglove's ROS 2 decoder every message
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
        from test_bag import rosbags_read

        _, rosbags_counts = rosbags_read(bag)
        assert rosbags_counts["/joint_states"] == 200
        decoded = 0
        for path in sorted(bag.glob("*.mcap")):
            with path.open("rb") as f:
                reader = make_reader(f, decoder_factories=[DecoderFactory()])
                decoded += sum(1 for _ in reader.iter_decoded_messages())
        assert decoded == sum(counts.values())
        run = load_run(bag)
        ref = run_experiment("proposed", ExperimentSetup(), 1.99)
        np.testing.assert_array_equal(run.r, ref.r)  # head positions bit for bit
        np.testing.assert_array_equal(run.r_dot, ref.r_dot)
        np.testing.assert_array_equal(run.tau, ref.tau)
    finally:
        assert suite.close() == []


def test_free_running_takes_a_goal_publishes_decimated_and_keeps_every_period_on_ctrl_c(
        tmp_path):
    _require()
    suite = rp.Suite(f"{__name__}.free", tmp_path)
    try:
        obs = suite.observer
        js = obs.subscribe(JointState, cv.TOPIC_JOINT_STATES)
        bag = tmp_path / "bag"
        stats = tmp_path / "stats.json"
        p = suite.start("snake_bringup", "snake-realtime", "--record", str(bag),
                        "--stats-json", str(stats), "--ros-args",
                        "-p", "simulator:mode:=free_running",
                        "-p", "simulator:control_period_s:=0.002")
        p.wait_for_output(r"loop process \d+ started", timeout_s=60.0)
        # snake-goal exits 0 only once the loop has the goal in force (goal_accepted)
        rc, out = suite.run("snake_bringup", "snake-goal", "line", "--start", "0", "1",
                            timeout_s=60.0)
        assert rc == 0, out
        assert "new goal in force in the loop: LinePath" in p.output()
        rp.wait_for(lambda: len(js) >= 100, 30.0, "100 published states")
        p.signal(signal.SIGINT)
        assert p.wait(30.0) == 0, p.output()
        numbers = json.loads(stats.read_text())
        steps = numbers["steps"]
        assert steps > 100 and numbers["edge_records"] == steps
        assert numbers["record_overflows"] == 0
        counts = _topic_counts(bag)
        assert counts["/joint_states"] == steps and counts["/joint_commands"] == steps
        assert counts["/goal_path"] == 1
        # published every publish_period_s = 10 ms of sim time: every fifth 2 ms period
        stamps = sorted({m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                         for m in js.snapshot()})
        assert set(np.diff(stamps)) == {10_000_000}
        run = load_run(bag)
        assert run.cross_track_m[-1] == pytest.approx(run.r[-1, 1] - 1.0, abs=0.3)
    finally:
        assert suite.close() == []


def test_a_bad_parameter_is_one_line_and_exit_2(tmp_path):
    _require()
    suite = rp.Suite(f"{__name__}.bad", tmp_path)
    try:
        rc, out = suite.run("snake_bringup", "snake-realtime", "--ros-args",
                            "-p", "simulator:control_period_s:=0.0015", timeout_s=60.0)
        assert rc == 2, out
        assert "snake-realtime: error:" in out and "control_period_s" in out
        assert "Traceback" not in out
    finally:
        assert suite.close() == []


def test_bringup_runs_the_real_time_mode_for_its_duration(tmp_path):
    _require()
    suite = rp.Suite(f"{__name__}.bringup", tmp_path)
    try:
        bag = tmp_path / "bag"
        rc, out = suite.run("snake_bringup", "snake-bringup", "--loop", "in-process",
                            "--duration", "1", "--record", str(bag),
                            "--log-dir", str(tmp_path / "logs"), timeout_s=120.0)
        assert rc == 0, out
        log = (tmp_path / "logs" / "realtime.log").read_text()
        assert "no rclpy in it" in log and "new goal in force in the loop" in log
        counts = _topic_counts(bag)
        assert counts["/joint_states"] == 100 and counts["/joint_commands"] == 100
        rc, out = suite.run("snake_bringup", "snake-bringup", "--loop", "in-process",
                            "--composed", "--no-record", timeout_s=60.0)
        assert rc == 2 and "exclude each other" in out
    finally:
        assert suite.close() == []


def test_the_loop_as_a_thread_runs_and_says_what_it_shares(tmp_path):
    _require()
    suite = rp.Suite(f"{__name__}.thread", tmp_path)
    try:
        bag = tmp_path / "bag"
        # and the coulomb contact mode, whose wheels report their slip (none at mu = 50)
        rc, out = suite.run("snake_bringup", "snake-realtime", "--loop-thread", "--record",
                            str(bag), "--duration", "0.5", "--rt-priority", "0", "--ros-args",
                            "-p", "simulator:contact.model:=coulomb",
                            "-p", "simulator:contact.mu:=50.0", timeout_s=120.0)
        assert rc == 0, out
        assert "rclpy is loaded there" in out
        counts = _topic_counts(bag)
        assert counts["/joint_states"] == 50 and counts["/wheel_slip"] == 50
        from snake_study.metrics import run_summary

        summary = run_summary(load_run(bag))
        assert summary["sliding_fraction"] == 0.0 and summary["lock_in_s"] == 0.0
    finally:
        assert suite.close() == []


def test_the_loop_process_ends_when_its_edge_is_killed(tmp_path):
    """SIGKILL of the edge alone (not its process group): the loop process notices that its
    parent is gone (checked every STATS_PERIOD_S) and ends instead of running on unseen."""
    import os

    from snake_sim.realtime import STATS_PERIOD_S

    _require()
    suite = rp.Suite(f"{__name__}.orphan", tmp_path)
    try:
        p = suite.start("snake_bringup", "snake-realtime", "--rt-priority", "0", "--ros-args",
                        "-p", "simulator:mode:=free_running")
        loop_pid = int(p.wait_for_output(r"loop process (\d+) started", timeout_s=60.0)[1])

        def alive(pid: int) -> bool:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                return False
            # a zombie is gone but not yet reaped (its parent was killed: init reaps it)
            try:
                with open(f"/proc/{pid}/stat") as f:
                    return f.read().split(") ", 1)[1][0] != "Z"
            except FileNotFoundError:
                return False

        assert alive(loop_pid)
        os.kill(p.pid, signal.SIGKILL)
        rp.wait_for(lambda: not alive(loop_pid), 10 * STATS_PERIOD_S + 5.0,
                    f"the end of the orphaned loop process {loop_pid}")
    finally:
        suite.close()
