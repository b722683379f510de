"""``ros2 param dump`` of each node, passed back as the parameter file, reproduces the run.

A lockstep run of the suite (snake-bringup: simulator, controller, manipulability, recorder)
from a parameter file that changes some values; the real ``ros2 param dump`` of each node while
it runs; a second run from those dumps (concatenated: one section per node, ``/simulator:``,
... with rclpy's own ``use_sim_time`` and ``start_type_description_service``, arrays as YAML
lists, ``tau_max_Nm: 0.0`` for no limit). The dumps pass the unknown-key checks of
snake-bringup and of every node, and the two bags hold the same joint_states and joint_commands
(stamps and bytes) message for message over the first second of sim time.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

ROOT = Path(__file__).resolve().parents[1]
#: Sim time compared [ns], and how far each run goes [s] (the recorder may trail the simulator
#: by up to 100 states when it is stopped).
COMPARED_NS = 1_000_000_000
RUN_S = 2.5
#: Values of the first run that differ from the defaults: the dump must carry them.
CHANGED = {"controller": {"k_per_s": 1.5, "lookahead_m": 1.2, "tau_max_Nm": 3.0},
           "simulator": {"initial.head_xy_m": [0.0, 0.5]}}


def _first_file(tmp_path: Path) -> Path:
    text = (ROOT / "config" / "snake.yaml").read_text()
    for node, values in CHANGED.items():
        extra = "".join(f"    {k}: {v}\n" for k, v in values.items())
        text += f"\n/**/{node}:\n  ros__parameters:\n{extra}"
    f = tmp_path / "first.yaml"
    f.write_text(text)
    return f


def _states(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from snake_bag import read_bag
    from snake_msgs_py import conversions as cx

    out: dict[str, list[tuple[int, bytes]]] = {}
    for m in read_bag(bag, topics=["/joint_states", "/joint_commands"]):
        stamp = cx.time_ns(deserialize_message(m.data, JointState).header.stamp)
        seq = out.setdefault(m.topic, [])
        # a state re-published while its answer was on the way, or an answer re-sent for it,
        # is the same message again: kept once
        if stamp <= COMPARED_NS and (not seq or seq[-1] != (stamp, m.data)):
            seq.append((stamp, m.data))
    return out


def test_param_dump_fed_back_reproduces_the_lockstep_run(tmp_path):
    import yaml
    from ros2_command import ros2, run_ros2
    from rosgraph_msgs.msg import Clock
    from rosproc import Suite, require_executables

    from snake_msgs_py import conversions as cx

    ros2()  # skips without the ROS 2 command line
    require_executables(("snake_bringup", "snake-bringup"))
    suite = Suite("test_param_dump", tmp_path / "logs")
    try:
        clock = suite.observer.subscribe(Clock, "/clock")
        first = suite.start("snake_bringup", "snake-bringup", "--config",
                            str(_first_file(tmp_path)), "--record", str(tmp_path / "bag1"),
                            "--log-dir", str(tmp_path / "logs1"), name="bringup-1")
        suite.observer.wait_until(
            lambda: clock.last() is not None and cx.time_ns(clock.last().clock) >= 1e9 * RUN_S,
            120.0, f"{RUN_S} s of sim time in the first run")
        rc, out = run_ros2(suite, "daemon", "start")
        assert rc == 0, out
        dumps = {}
        for node in ("simulator", "controller", "manipulability"):
            rc, out = run_ros2(suite, "param", "dump", f"/{node}", timeout_s=60.0)
            assert rc == 0, out
            dumps[node] = yaml.safe_load(out)[f"/{node}"]["ros__parameters"]
            (tmp_path / f"{node}.yaml").write_text(out)
        run_ros2(suite, "daemon", "stop")
        first.signal(signal.SIGINT)
        assert first.wait(60.0) == 0, first.output()

        # what the dumps hold: the changed values, rclpy's own parameters, lists for arrays
        assert dumps["controller"]["k_per_s"] == 1.5 and dumps["controller"]["tau_max_Nm"] == 3.0
        assert dumps["controller"]["use_sim_time"] is True
        assert dumps["simulator"]["use_sim_time"] is False
        assert "start_type_description_service" in dumps["simulator"]
        assert dumps["simulator"]["initial"]["head_xy_m"] == [0.0, 0.5]
        assert dumps["manipulability"]["robot"]["n_links"] == 10

        both = tmp_path / "dumps.yaml"
        both.write_text("".join((tmp_path / f"{n}.yaml").read_text() for n in dumps))
        rc, out = suite.run("snake_bringup", "snake-bringup", "--config", str(both), "--record",
                            str(tmp_path / "bag2"), "--log-dir", str(tmp_path / "logs2"),
                            "--duration", f"{RUN_S:g}", timeout_s=180.0, name="bringup-2")
        assert rc == 0, out
    finally:
        assert suite.close() == []

    one, two = _states(tmp_path / "bag1"), _states(tmp_path / "bag2")
    states = one["/joint_states"]
    assert [s for s, _ in states] == [k * 10_000_000 for k in range(101)]  # every state
    assert len(one["/joint_commands"]) >= 100
    for topic in ("/joint_states", "/joint_commands"):
        assert len(one[topic]) == len(two[topic]), topic
        for k, (a, b) in enumerate(zip(one[topic], two[topic], strict=True)):
            assert a == b, f"{topic}: message {k} differs (stamps {a[0]} / {b[0]})"
    # the second run took the changed values from the dump: the head starts at y = 0.5 m
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message

    from snake_bag import read_bag

    pose = next(iter(read_bag(tmp_path / "bag2", topics=["/head_pose"])))
    assert deserialize_message(pose.data, PoseStamped).pose.position.y == 0.5
