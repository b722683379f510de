"""Tests of the recorder (snake_tools.recorder): bags of real DDS traffic, read independently.

The recorder runs as a process (``python -m snake_tools.recorder``, as snake-bringup starts
it) on its own leased ROS_DOMAIN_ID (the ``lease`` fixture), loopback only. Test publishers
live in this process, in a private rclpy Context on the same domain.
Discovery is awaited by polling subscription counts with deadlines, never by sleeping.

Independent checks: ``rosbags`` opens the folder through metadata.yaml and deserializes every
message with only the definitions stored in the bag (helper from test_bag), and the ``mcap``
reader's records are decoded with rclpy.

Also holds the process helpers that test_replay.py and test_report.py import.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("rosbags.rosbag2")

import msg_builders as mb  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import (  # noqa: E402
    Float64,
    Float64MultiArray,
    Header,
    MultiArrayDimension,
    String,
)
from test_bag import rosbags_read  # noqa: E402

from snake_bag import BagWarning, bag_info, read_bag, recover_bag  # noqa: E402
from snake_msgs_py import cdr  # noqa: E402
from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402
from snake_node_kit.params import ParameterValueError  # noqa: E402
from snake_tools.recorder import (  # noqa: E402
    SUBSCRIPTION_DEPTH,
    RecorderError,
    RecorderNode,
    default_output,
    recorder_schema,
    subscription_qos,
)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "snake.yaml"
#: Longest wait for a condition that includes starting a node process and its discovery
#: (polled, so it costs nothing when things are quick). Discovery is immediate or ~2.5 s, but a
#: node process needs 1-3 s of CPU to start (rclpy, numpy, numba imports); on the 2-core
#: machine shared with other test suites (load 9-12) four processes started together printed
#: their first line only after 7-18 s, sometimes more than 20 s.
DEADLINE_S = 60.0
#: Test publishers keep every sample until acknowledged: a reliable keep-last-10 writer that
#: matches the recorder's reader before the reader matches it would drop all but the last 10
#: (the publisher-side match is not proof that the reader side is ready).
QOS_DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


# ------------------------------------------------------------------ helpers (shared)


def ros_env(domain: int) -> dict[str, str]:
    """Environment of a child ROS process: its own domain, loopback only.

    The child imports the suite from the venv, as this process does (``make venv`` installs
    it and warms numba's cache there). Not from ``src/``: a fresh clone has no numba cache in
    the source tree, so every node process would compile the kernels cold (about 10 s of CPU
    each, minutes of wall time on a loaded 2-core machine), miss the start-up deadlines, be
    killed before the cache was written, and fail the same way on the next run.
    """
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        PYTHONUNBUFFERED="1",
    )
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


class Proc:
    """A child process (``python -m MODULE ARGS``) with its output in a log file."""

    def __init__(self, module: str, args: list[str], domain: int, log: Path) -> None:
        self.log = log
        self._out = open(log, "wb")  # closed in wait()
        self.popen = subprocess.Popen(
            [sys.executable, "-m", module, *args], stdout=self._out, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, env=ros_env(domain), cwd=str(log.parent),
        )

    def send(self, sig: int) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(sig)

    def wait(self, timeout: float = 20.0) -> int:
        try:
            return self.popen.wait(timeout=timeout)
        finally:
            self._out.close()

    def stop(self, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
        """Signal the process, wait for it (SIGKILL after ``timeout``); its exit code."""
        self.send(sig)
        try:
            return self.wait(timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
            raise

    def text(self) -> str:
        return self.log.read_text(errors="replace")


class RosSide:
    """A private rclpy Context on ``domain`` with one node and an executor (this process)."""

    def __init__(self, domain: int, name: str = "test_side") -> None:
        # Read by rmw_fastrtps when the participant is created: loopback only.
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition: Callable[[], bool], timeout_s: float = DEADLINE_S,
                   what: str = "condition") -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros_side_factory():
    sides: list[RosSide] = []

    def make(domain: int, name: str = "test_side") -> RosSide:
        sides.append(RosSide(domain, name))
        return sides[-1]

    yield make
    for side in reversed(sides):
        side.close()


@pytest.fixture
def procs():
    """Processes started by a test; any still running at teardown are killed."""
    started: list[Proc] = []
    yield started
    for p in started:
        if p.popen.poll() is None:
            p.popen.kill()
            p.popen.wait()
        p._out.close()


def start_recorder(procs: list, domain: int, folder: Path, *extra: str,
                   log: Path | None = None) -> Proc:
    proc = Proc("snake_tools.recorder", ["-o", str(folder), *extra], domain,
                log or folder.parent / f"{folder.name}-recorder.log")
    procs.append(proc)
    return proc


def wait_matched(side: RosSide, publishers, count: int = 1, what: str = "the recorder") -> None:
    side.spin_until(lambda: all(p.get_subscription_count() >= count for p in publishers),
                    what=f"{what} to subscribe")


def goal_msg() -> PathMsg:
    return cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]])


def numbered(k: int):
    """Messages of four suite types, numbered k (every trailing array filled)."""
    t_ns = 10_000_000 * k
    js = cx.joint_state_msg(t_ns, cv.joint_names(4), [0.1 * k] * 3, [0.2] * 3, [0.3 * k] * 3)
    pose = mb.pose_msg(t_ns, 0.01 * k, -0.02 * k, 0.1)
    forces = Float64MultiArray(data=[float(k)] * 4)
    forces.layout.dim = [MultiArrayDimension(label="wheel", size=4, stride=4)]
    clock = Clock()
    clock.clock = cx.time_msg(t_ns)
    return {"/joint_states": js, "/head_pose": pose, "/side_forces": forces, "/clock": clock}


# ------------------------------------------------------------------ pure parts


def test_child_processes_import_the_installed_suite():
    """Children get the modules this process imported (the venv's, with numba's cache warm)."""
    import snake_bag
    import snake_bringup
    import snake_controller
    import snake_model
    import snake_msgs_py
    import snake_node_kit
    import snake_sim
    import snake_study
    import snake_tools

    packages = (snake_model, snake_bag, snake_msgs_py, snake_node_kit, snake_sim,
                snake_controller, snake_tools, snake_study, snake_bringup)
    mine = [m.__file__ for m in packages]
    names = ", ".join(m.__name__ for m in packages)
    code = f"import {names}; print('\\n'.join(m.__file__ for m in ({names})))"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=ros_env(0), timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == mine


def test_schema_helpers_and_errors():
    specs = {s.name: s for s in recorder_schema()}
    assert specs["topics"].default == list(cv.SUITE_TOPICS)
    assert specs["compression"].check("lz4") == "lz4"
    with pytest.raises(ParameterValueError, match="compression"):
        specs["compression"].check("gzip")
    with pytest.raises(ParameterValueError, match="'topics' must hold non-empty strings"):
        specs["topics"].check(["joint_states", ""])
    with pytest.raises(ParameterValueError, match="list of strings"):
        specs["topics"].check("joint_states")
    with pytest.raises(ParameterValueError, match="'topics' must have at least 1 entry"):
        specs["topics"].check([])
    with pytest.raises(ParameterValueError, match="flush_period_s"):
        specs["flush_period_s"].check(-1.0)
    import datetime as dt

    assert default_output(dt.datetime(2026, 1, 2, 3, 4, 5)) == Path("runs/bag-20260102-030405")
    assert cx.message_class("std_msgs/Float64") is Float64
    assert cx.message_class("std_msgs/msg/Float64") is Float64
    with pytest.raises(cx.MessageError, match="'nope_msgs'"):
        cx.message_class("nope_msgs/msg/Thing")
    with pytest.raises(cx.MessageError, match="not of the form"):
        cx.message_class("Float64")


def test_subscription_qos_matches_every_publisher():
    latched, state = cv.QOS_LATCHED, cv.QOS_STATE
    best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    q = subscription_qos(latched, [latched])
    assert (q.reliability, q.durability) == (ReliabilityPolicy.RELIABLE,
                                             DurabilityPolicy.TRANSIENT_LOCAL)
    assert q.depth == SUBSCRIPTION_DEPTH
    q = subscription_qos(latched, [latched, state])  # a volatile goal publisher joins
    assert q.durability == DurabilityPolicy.VOLATILE
    q = subscription_qos(state, [best_effort])
    assert q.reliability == ReliabilityPolicy.BEST_EFFORT
    q = subscription_qos(None, [])  # unknown topic, nothing offered yet: ask the most
    assert (q.reliability, q.durability) == (ReliabilityPolicy.RELIABLE,
                                             DurabilityPolicy.TRANSIENT_LOCAL)


def test_config_section_is_the_declared_defaults():
    section = yaml.safe_load(CONFIG.read_text())["/**/recorder"]["ros__parameters"]
    specs = {s.name: s for s in recorder_schema() if not s.name.startswith("robot.")}
    # output is per run: in the file, a node-specific value would win over -p output:=DIR
    assert set(section) == set(specs) - {"output"}
    for name, value in section.items():
        assert specs[name].check(value) == specs[name].check(specs[name].default), name


# ------------------------------------------------------------------ in-process node


def test_in_process_recorder_adapts_qos_and_records_late_topics(tmp_path, ros_side_factory,
                                                                lease):
    """A best-effort publisher on a suite topic and a late non-suite topic are both recorded."""
    side = ros_side_factory(lease())
    folder = tmp_path / "inproc"
    rec = RecorderNode(
        output=folder, topics=["manipulability", "/late/text"], context=side.context,
        parameter_overrides=[rclpy.parameter.Parameter("discovery_period_s", value=0.05),
                             rclpy.parameter.Parameter("split_size_mb", value=0.004)],
    )
    side.executor.add_node(rec)
    try:
        assert rec.subscribed == {"/manipulability": "std_msgs/msg/Float64"}
        pub = side.node.create_publisher(
            Float64, "manipulability", QoSProfile(depth=10,
                                                  reliability=ReliabilityPolicy.BEST_EFFORT))
        side.spin_until(lambda: pub.get_subscription_count() == 1,
                        what="the recorder to resubscribe best effort")
        late = side.node.create_publisher(String, "/late/text", 10)
        side.spin_until(lambda: late.get_subscription_count() == 1,
                        what="the recorder to find the late topic")
        assert rec.subscribed["/late/text"] == "std_msgs/msg/String"
        for k in range(20):
            pub.publish(Float64(data=float(k)))
            late.publish(String(data=f"late {k}"))
        side.spin_until(lambda: rec.counts == {"/manipulability": 20, "/late/text": 20},
                        what="40 messages recorded")
    finally:
        rec.destroy_node()
    info = bag_info(folder)
    assert not info["damaged"] and info["message_count"] == 40
    assert len(info["files"]) >= 2  # split by size (4 KiB): every file complete
    assert all(f["complete"] for f in info["files"])
    topics = {t["name"]: t for t in info["topics"]}
    assert topics["/manipulability"]["offered_qos_profiles"][0]["reliability"] == "best_effort"
    got = [deserialize_message(m.data, String).data
           for m in read_bag(folder, topics=["/late/text"])]
    assert got == [f"late {k}" for k in range(20)]
    with pytest.raises(RecorderError, match="already exists and is not empty"):
        RecorderNode(output=folder, context=side.context)


def test_recorder_acknowledges_a_goal_once_it_is_in_the_bag(tmp_path, ros_side_factory, lease):
    side = ros_side_factory(lease())
    folder = tmp_path / "goal"
    rec = RecorderNode(output=folder, topics=["goal_path", "manipulability"],
                       context=side.context)
    side.executor.add_node(rec)
    acks = []
    side.node.create_subscription(Header, cv.TOPIC_GOAL_ACCEPTED, acks.append,
                                  cv.QOS_GOAL_ACCEPTED)
    try:
        other = side.node.create_publisher(Float64, "manipulability", QOS_DEEP)
        goals = side.node.create_publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        wait_matched(side, [other, goals])
        other.publish(Float64(data=1.0))
        side.spin_until(lambda: rec.counts["/manipulability"] == 1, what="a non-goal message")
        goals.publish(cx.path_msg(123_456_789_012, [[0.0, 0.0], [3.0, 4.0]]))
        side.spin_until(lambda: acks, what="the recorder's acknowledgment")
        assert [cx.goal_ack(a) for a in acks] == [(123_456_789_012, "/recorder")]
        assert rec.counts["/goal_path"] == 1
        # acknowledged means on disk: a reader of the open bag (as after a kill) finds it
        with pytest.warns(BagWarning, match="without a footer"):  # still open
            found = [cx.time_ns(deserialize_message(m.data, PathMsg).header.stamp)
                     for m in read_bag(folder, topics=["/goal_path"])]
        assert found == [123_456_789_012]
    finally:
        rec.destroy_node()
    assert len(acks) == 1  # one per goal; none for other topics


# ------------------------------------------------------------------ processes


def test_recorded_bag_opens_in_independent_readers(tmp_path, procs, ros_side_factory, lease):
    """Known counts of several suite types, a goal latched before the recorder started and a
    topic that appears late are all in the bag; rosbags and the mcap reader decode them."""
    domain = lease()
    side = ros_side_factory(domain)
    node = side.node
    goal_pub = node.create_publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
    goal_pub.publish(goal_msg())  # before the recorder exists
    pubs = {
        "/joint_states": node.create_publisher(JointState, cv.TOPIC_JOINT_STATES, QOS_DEEP),
        "/head_pose": node.create_publisher(PoseStamped, cv.TOPIC_HEAD_POSE, QOS_DEEP),
        "/side_forces": node.create_publisher(Float64MultiArray, cv.TOPIC_SIDE_FORCES,
                                              QOS_DEEP),
        "/clock": node.create_publisher(Clock, cv.TOPIC_CLOCK, QOS_DEEP),
    }
    folder = tmp_path / "suite"
    topics = list(cv.SUITE_TOPICS) + ["/late/text"]
    rec = start_recorder(procs, domain, folder, "--topics", *topics,
                         "--ros-args", "-p", "discovery_period_s:=0.1")
    wait_matched(side, [goal_pub, *pubs.values()])
    n = 40
    sent: dict[str, list] = {name: [] for name in pubs}
    for k in range(n):
        for name, msg in numbered(k).items():
            pubs[name].publish(msg)
            sent[name].append(msg)
    late = node.create_publisher(String, "/late/text", QOS_DEEP)  # appears late
    wait_matched(side, [late], what="the recorder to find /late/text")
    for k in range(7):
        late.publish(String(data=f"late {k}"))
    for p in [*pubs.values(), late]:
        assert p.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
    assert rec.stop(signal.SIGINT) == 0, rec.text()

    # the recorder's own acknowledgment of the goal is on the bus, so in the bag too
    # /tf: the recorder's transform odom -> head of every head_pose (docs/foxglove.md)
    expected = {name: n for name in pubs} | {"/goal_path": 1, "/goal_accepted": 1,
                                             "/late/text": 7, cv.TOPIC_TF: n}
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["relative_file_paths"] == ["suite_0.mcap"]
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in meta["topics_with_message_count"] if t["message_count"]} == expected
    assert meta["custom_data"]["use_sim_time"] == "false"

    # rosbags: through metadata.yaml, only the bag's own definitions (and their RIHS01 hashes).
    got, counts = rosbags_read(folder)
    assert {k: v for k, v in counts.items() if v} == expected
    by_topic: dict[str, list] = {}
    for topic, _t, msg, _raw in got:
        by_topic.setdefault(topic, []).append(msg)
    assert [m.position.tolist() for m in by_topic["/joint_states"]] == [
        list(m.position) for m in sent["/joint_states"]]
    assert [m.data.tolist() for m in by_topic["/side_forces"]] == [
        list(m.data) for m in sent["/side_forces"]]
    assert [(m.clock.sec, m.clock.nanosec) for m in by_topic["/clock"]] == [
        (m.clock.sec, m.clock.nanosec) for m in sent["/clock"]]
    assert [p.pose.position.x for p in by_topic["/goal_path"][0].poses] == [0.0, 1.0]
    assert [m.data for m in by_topic["/late/text"]] == [f"late {k}" for k in range(7)]

    # mcap reader: profile, schemas, channels with QoS and type hash; rclpy decodes the bytes.
    with open(folder / "suite_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        for topic, channel in channels.items():
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_"), topic
        goal_qos = yaml.safe_load(channels["/goal_path"].metadata["offered_qos_profiles"])
        assert goal_qos[0]["durability"] == "transient_local"
        log_times, decoded = [], {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.topic == cv.TOPIC_TF:  # no Python class here: compared as bytes below
                decoded.setdefault(channel.topic, []).append(message.data)
                log_times.append(message.log_time)
                continue
            cls = cx.message_class(schema.name)
            decoded.setdefault(channel.topic, []).append(deserialize_message(message.data, cls))
            log_times.append(message.log_time)
            # publish time = the DDS source timestamp (wall clock): close to the log time here,
            # but the latched goal was published before the recorder started (any time before)
            if channel.topic == "/goal_path":
                assert message.publish_time <= message.log_time
            else:
                assert abs(message.publish_time - message.log_time) < 5e9
    assert {k: len(v) for k, v in decoded.items()} == expected
    assert decoded["/joint_states"] == sent["/joint_states"]
    assert decoded["/head_pose"] == sent["/head_pose"]
    # the transform of each head_pose, byte for byte (the recorder derives /tf from them)
    assert decoded[cv.TOPIC_TF] == [cdr.tf_from_head_pose(serialize_message(m))
                                    for m in sent["/head_pose"]]
    assert [m.transforms[0].child_frame_id for m in by_topic[cv.TOPIC_TF]] == ["head"] * n
    assert [cx.goal_ack(a) for a in decoded["/goal_accepted"]] == [(0, "/recorder")]
    assert log_times == sorted(log_times)


def test_sigint_and_sigterm_close_the_bag_cleanly(tmp_path, procs, ros_side_factory, lease):
    domain = lease()
    side = ros_side_factory(domain)
    pub = side.node.create_publisher(Float64, cv.TOPIC_MANIPULABILITY, QOS_DEEP)
    folders = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        folder = folders[sig] = tmp_path / f"bag_{sig.name}"
        if sig == signal.SIGINT:  # exactly as snake-bringup starts it (and stops it)
            rec = Proc("snake_tools.recorder",
                       ["--ros-args", "--params-file", str(CONFIG), "-p", "use_sim_time:=true",
                        "-p", f"output:={folder}"], domain, tmp_path / "bringup-style.log")
            procs.append(rec)
        else:
            rec = start_recorder(procs, domain, folder, "--compression", "lz4")
        wait_matched(side, [pub])
        for k in range(25):
            pub.publish(Float64(data=float(k)))
        assert pub.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        assert rec.stop(sig) == 0, rec.text()
        side.spin_until(lambda: pub.get_subscription_count() == 0, what="the recorder to leave")
    for sig, folder in folders.items():
        info = bag_info(folder)
        assert info["has_metadata_yaml"] and not info["damaged"], (sig, info["problems"])
        assert info["files"][0]["complete"]
        assert {t["name"]: t["message_count"] for t in info["topics"]}["/manipulability"] == 25
        values = [deserialize_message(m.data, Float64).data
                  for m in read_bag(folder, strict=True)]
        assert values == [float(k) for k in range(25)]


def test_sigkill_loses_at_most_the_last_second(tmp_path, procs, ros_side_factory, lease):
    domain = lease()
    side = ros_side_factory(domain)
    pub = side.node.create_publisher(Float64, cv.TOPIC_MANIPULABILITY, QOS_DEEP)
    folder = tmp_path / "killed"
    rec = start_recorder(procs, domain, folder)
    wait_matched(side, [pub])
    sent_at = []
    t_end = time.monotonic() + 1.5
    k = 0
    while time.monotonic() < t_end:  # 1.5 s at ~500 Hz
        pub.publish(Float64(data=float(k)))
        sent_at.append(time.monotonic())
        k += 1
        side.executor.spin_once(timeout_sec=0.002)
    rec.send(signal.SIGKILL)
    t_kill = time.monotonic()
    assert rec.wait() == -signal.SIGKILL
    assert not (folder / "metadata.yaml").exists()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        values = [deserialize_message(m.data, Float64).data for m in read_bag(folder)]
    assert any(issubclass(w.category, BagWarning) for w in caught)  # no summary: reported
    assert values == [float(i) for i in range(len(values))]  # a prefix, nothing out of order
    must_have = sum(1 for t in sent_at if t < t_kill - 1.0)
    assert len(values) >= must_have, f"lost more than the last second: {len(values)} < {must_have}"
    report = recover_bag(folder)
    assert report.message_count == len(values) and report.metadata_yaml is not None
    assert not bag_info(folder)["damaged"]
    assert len(rosbags_read(folder)[0]) == len(values)


def test_bad_output_and_parameters_exit_2_with_one_line(tmp_path, procs, lease):
    domain = lease()
    existing = tmp_path / "full"
    existing.mkdir()
    (existing / "x").write_text("x")
    rec = start_recorder(procs, domain, existing, log=tmp_path / "full.log")
    assert rec.wait() == 2
    lines = [ln for ln in rec.text().splitlines() if "snake-record" in ln]
    assert len(lines) == 1 and "already exists and is not empty" in lines[0], rec.text()
    assert "Traceback" not in rec.text()
    bad = start_recorder(procs, domain, tmp_path / "b", "--ros-args", "-p", "compression:=gzip",
                         log=tmp_path / "bad.log")
    assert bad.wait() == 2
    assert "compression" in bad.text() and "Traceback" not in bad.text()
