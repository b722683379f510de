"""One robot per namespace: the frame rule, the topic rules of the tools, and the nodes under
``/snake1`` in process (topics, services and frames moved, nothing on the root namespace).

The shared world frame ``odom`` with prefixed robot frames (``snake1/head``) is the rule
(snake_msgs_py.names.frames); the process tests of two robots are test_two_robots.py.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from snake_bag.info import format_info, topic_namespaces
from snake_msgs_py import cdr, cdr_decode
from snake_msgs_py import names as nm
from snake_msgs_py.fields import MessageError
from snake_node_kit.cli import checked, with_ros_namespace

# ------------------------------------------------------------------------ the rules (no ROS)


@pytest.mark.parametrize("given, ns, head, prefix", [
    ("", "/", "head", ""),
    ("/", "/", "head", ""),
    ("/snake1", "/snake1", "snake1/head", "snake1/"),
    ("snake1", "/snake1", "snake1/head", "snake1/"),
    ("/snake1/", "/snake1", "snake1/head", "snake1/"),
    ("/fleet/snake_2", "/fleet/snake_2", "fleet/snake_2/head", "fleet/snake_2/"),
])
def test_frames_follow_the_namespace_and_share_the_world(given, ns, head, prefix):
    assert nm.check_namespace(given) == ns
    f = nm.frames(given)
    assert f.world == nm.FRAME_ODOM == "odom"  # shared by every robot
    assert f.head == head
    assert nm.frame_prefix(given) == prefix
    assert nm.robot_topic(given, "joint_states") == ns.rstrip("/") + "/joint_states"
    assert nm.robot_topic(given, "/clock") == "/clock"  # absolute names stay


@pytest.mark.parametrize("bad, token", [("//a", "''"), ("/1robot", "'1robot'"),
                                        ("/a b", "'a b'"), ("/a//b", "''"), ("/a-b", "'a-b'")])
def test_a_bad_namespace_is_refused_naming_it(bad, token):
    with pytest.raises(nm.NamespaceError, match=f"namespace {bad!r} is not a ROS namespace: "
                                                f"token {token}"):
        nm.frames(bad)
    import argparse

    with pytest.raises(argparse.ArgumentTypeError, match="is not a ROS namespace"):
        checked(nm.check_namespace)(bad)


def test_robot_namespaces_are_those_holding_joint_states():
    topics = ["/snake2/joint_states", "/snake1/head_pose", "/snake1/joint_states", "/tf",
              "/clock", "/a/b/joint_states", "/x/joint_statesX"]
    assert nm.robot_namespaces(topics) == ["/a/b", "/snake1", "/snake2"]
    assert nm.robot_namespaces(["/joint_states", "/tf"]) == ["/"]
    assert nm.split_namespace("/snake1/joint_states") == ("/snake1", "joint_states")
    assert nm.split_namespace("/tf") == ("/", "tf")
    assert topic_namespaces(topics) == {"/": 2, "/a/b": 1, "/snake1": 2, "/snake2": 1, "/x": 1}


def test_namespace_option_becomes_a_ros_remap_and_a_second_one_is_refused():
    assert with_ros_namespace(["snake-record"], None) == ["snake-record"]
    assert with_ros_namespace(["snake-record", "-o", "x"], "/snake1") == [
        "snake-record", "-o", "x", "--ros-args", "-r", "__ns:=/snake1"]
    with pytest.raises(ValueError, match="--namespace /snake1 and --ros-args -r __ns:=/b name "
                                         "two namespaces"):
        with_ros_namespace(["x", "--ros-args", "-r", "__ns:=/b"], "/snake1")


def _pose(frame: str, stamp_ns: int = 1_500_000_000) -> bytes:
    return cdr.PoseEncoder(frame).encode(stamp_ns, 1.0, 2.0, 0.5)


def _decode_tf(data: bytes):
    """A /tf message decoded by an independent decoder (mcap_ros2) from the shipped
    definition."""
    pytest.importorskip("mcap_ros2")
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    from snake_bag.msgdefs import full_definition

    schema = Schema(id=1, name=nm.TF_TYPE, encoding="ros2msg",
                    data=full_definition(nm.TF_TYPE).encode())
    return DecoderFactory().decoder_for("cdr", schema)(data)


def test_tf_of_a_robot_carries_its_prefixed_head_frame():
    pose = _pose("odom")
    (a,) = _decode_tf(cdr.tf_from_head_pose(pose)).transforms
    (b,) = _decode_tf(cdr.tf_from_head_pose(
        pose, cdr.head_transform_encoder(nm.frames("/snake1")))).transforms
    assert (a.header.frame_id, a.child_frame_id) == ("odom", "head")
    assert (b.header.frame_id, b.child_frame_id) == ("odom", "snake1/head")
    assert (b.header.stamp.sec, b.header.stamp.nanosec) == (1, 500_000_000)
    assert (b.transform.translation.x, b.transform.translation.y) == (1.0, 2.0)
    assert repr(b.transform) == repr(a.transform)
    # the pose must be in the robot's world frame (the encoder's parent)
    with pytest.raises(MessageError, match="head_pose: frame_id must be 'odom', got "
                                           "'snake1/odom'"):
        cdr.tf_from_head_pose(_pose("snake1/odom"),
                              cdr.head_transform_encoder(nm.frames("/snake1")))


def test_goal_check_takes_the_robots_world_frame():
    pts = np.array([[0.0, 0.0], [1.0, 0.0]])
    data = cdr.path_bytes(5, pts)
    for ns in ("/", "/snake1"):
        _, n, got = cdr_decode.goal_from_bytes(data, world_frame=nm.frames(ns).world)
        assert n == 2 and np.array_equal(got, pts)
    with pytest.raises(MessageError, match="goal path frame is 'odom', expected 'map'"):
        cdr_decode.goal_from_bytes(data, world_frame="map")


def decode_scene(data: bytes):
    """A foxglove.SceneUpdate decoded from its protobuf bytes with its own schema."""
    pytest.importorskip("google.protobuf")
    from foxglove.messages import SceneUpdate
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    schema = SceneUpdate.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name)).FromString(
        data)


def test_scene_of_a_robot_has_prefixed_ids_in_the_world_frame():
    pytest.importorskip("foxglove")
    import snake_model as sm
    from snake_tools.foxglove_scene import SceneInput, SceneStyle, scene_update

    p = sm.SnakeParams()
    theta = np.linspace(0.0, 0.3, p.n_links)
    scene = SceneInput(t_ns=1, theta=theta, r=np.zeros(2), side_forces=np.zeros(p.n_links),
                       ellipse_xy=None, alpha_m=None, sigma2=None, goal_xy=None, trail_xy=[],
                       sliding=None)
    root = decode_scene(scene_update(p, scene, SceneStyle()).encode())
    robot = decode_scene(scene_update(p, scene, SceneStyle(), nm.frames("/snake1"),
                                      nm.frame_prefix("/snake1")).encode())
    assert len(root.entities) > p.n_links
    assert [e.id for e in robot.entities] == ["snake1/" + e.id for e in root.entities]
    assert {e.frame_id for e in robot.entities} == {e.frame_id for e in root.entities} == {"odom"}


def test_bag_info_lists_the_namespaces_of_a_bag_of_several(tmp_path):
    from snake_bag import BagWriter, bag_info

    js = cdr.JointStateEncoder(nm.joint_names(3))
    with BagWriter(tmp_path / "two") as w:
        for ns in ("/snake1", "/snake2"):
            for topic in ("joint_states", "joint_commands"):
                name = nm.robot_topic(ns, topic)
                w.add_topic(name, "sensor_msgs/msg/JointState", [])
                w.write(name, js.encode(10, [0, 0], [0, 0], [0, 0]), 10, 10)
    info = bag_info(tmp_path / "two")
    assert info["namespaces"] == {"/snake1": 2, "/snake2": 2}
    assert "Namespaces:        /snake1 (2 topics), /snake2 (2 topics)" in format_info(info)


# ------------------------------------------------------------------------ nodes under /snake1

rclpy = pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rosproc import DomainLease  # noqa: E402

from snake_msgs_py import conventions as cv  # noqa: E402

#: The remaps of a robot that is a world of its own (its sim time, its diagnostics), as the
#: two-robot launch gives every node of a robot.
OWN_WORLD = ["--ros-args", "-r", "/clock:=clock", "-r", "/diagnostics:=diagnostics"]
#: Graph names every node has whatever its namespace (rcl's own).
RCL_TOPICS = {"/rosout", "/parameter_events"}


@pytest.fixture
def ctx():
    with DomainLease(__name__) as lease:
        old = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        context = Context()
        rclpy.init(args=[], context=context, domain_id=lease.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            yield context
        finally:
            rclpy.try_shutdown(context=context)
            if old is None:
                os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
            else:
                os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = old


def _spin_until(executor, predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        executor.spin_once(timeout_sec=0.01)


def test_a_robot_under_snake1_has_all_its_names_and_frames_there(ctx, tmp_path):
    """Simulator, controller, manipulability node and recorder under /snake1 (the remaps of
    a robot of its own): every topic and service is under /snake1, nothing is on the root
    namespace but rcl's own, the poses, twists, alpha_m and markers are in the shared odom,
    and the bag's /tf carries odom -> snake1/head."""
    from geometry_msgs.msg import PoseStamped, Vector3Stamped
    from nav_msgs.msg import Path
    from std_msgs.msg import Header
    from visualization_msgs.msg import MarkerArray

    from snake_bag import read_bag
    from snake_controller.manipulability_node import ManipulabilityNode
    from snake_controller.node import ControllerNode
    from snake_msgs_py import conversions as cx
    from snake_sim.node import SimulatorNode
    from snake_tools.recorder import RecorderNode

    ns = "/snake1"
    kw = dict(context=ctx, namespace=ns, cli_args=OWN_WORLD)
    sim_time = [Parameter("use_sim_time", value=True)]
    executor = SingleThreadedExecutor(context=ctx)
    probe = rclpy.create_node("probe", context=ctx, namespace=ns)
    got: dict[str, list] = {}
    for msg_type, topic in ((PoseStamped, cv.TOPIC_HEAD_POSE), (Vector3Stamped, cv.TOPIC_ALPHA_M),
                            (MarkerArray, cv.TOPIC_MARKERS), (Header, cv.TOPIC_GOAL_ACCEPTED)):
        got[topic] = []
        probe.create_subscription(msg_type, topic, got[topic].append,
                                  cv.QOS_GOAL_ACCEPTED if msg_type is Header else cv.QOS_STATE)
    nodes = [probe,
             SimulatorNode(parameter_overrides=[
                 Parameter("start_joint_states_subscribers", value=3),
                 Parameter("marker_period_s", value=0.05)], **kw),
             ControllerNode(parameter_overrides=sim_time, **kw),
             ManipulabilityNode(parameter_overrides=sim_time + [
                 Parameter("marker_period_s", value=0.05)], **kw),
             RecorderNode(output=tmp_path / "bag", parameter_overrides=sim_time, **kw)]
    sim, recorder = nodes[1], nodes[4]
    for node in nodes:
        executor.add_node(node)
    try:
        goal = probe.create_publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        goal.publish(cx.path_msg(7, [[0.0, 0.0], [1.0, 0.0]]))  # in odom: accepted
        _spin_until(executor, lambda: len(got[cv.TOPIC_GOAL_ACCEPTED]) >= 3, 10.0,
                    "the goal acknowledged by controller, manipulability and recorder")
        _spin_until(executor, lambda: sim.counters["steps"] >= 50 and got[cv.TOPIC_ALPHA_M]
                    and len(got[cv.TOPIC_MARKERS]) >= 2, 20.0, "50 lockstep steps")
        assert {a.frame_id for a in got[cv.TOPIC_GOAL_ACCEPTED]} == {
            f"{ns}/controller", f"{ns}/manipulability", f"{ns}/recorder"}
        topics = {t for t, _ in probe.get_topic_names_and_types()}
        services = {s for s, _ in probe.get_service_names_and_types()}
        outside = sorted(t for t in topics | services
                         if not t.startswith(ns + "/") and t not in RCL_TOPICS)
        assert outside == [], f"names outside {ns}: {outside}"
        for topic in (cv.TOPIC_JOINT_STATES, cv.TOPIC_HEAD_POSE, cv.TOPIC_JOINT_COMMANDS,
                      cv.TOPIC_ALPHA_M, cv.TOPIC_MANIPULABILITY, "clock", "diagnostics"):
            assert f"{ns}/{topic}" in topics, topics
        assert {f"{ns}/reset", f"{ns}/pause"} <= services
        assert {m.header.frame_id for m in got[cv.TOPIC_HEAD_POSE]} == {"odom"}
        assert {m.header.frame_id for m in got[cv.TOPIC_ALPHA_M]} == {"odom"}
        assert {m.header.frame_id for a in got[cv.TOPIC_MARKERS] for m in a.markers} == {"odom"}
    finally:
        recorder.close()
        for node in reversed(nodes):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown(timeout_sec=1.0)
    bag = list(read_bag(tmp_path / "bag"))
    names = {m.topic for m in bag}
    assert {n for n in names if not n.startswith(ns + "/")} == {"/tf"}, names
    assert f"{ns}/clock" in names and f"{ns}/joint_states" in names
    tf = [m for m in bag if m.topic == "/tf"]
    poses = [m for m in bag if m.topic == f"{ns}/head_pose"]
    assert len(tf) == len(poses) > 0
    frames = {(t.header.frame_id, t.child_frame_id)
              for m in tf for t in _decode_tf(m.data).transforms}
    assert frames == {("odom", "snake1/head")}
