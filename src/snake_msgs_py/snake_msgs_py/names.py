"""Topic names, frames, message types and joint names of the suite, without any ROS import.

:mod:`snake_msgs_py.conventions` re-exports all of it next to the QoS profiles; a reader of
bags (``snake-report``) that needs no rclpy imports this module instead.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import NamedTuple

__all__ = [
    "FRAME_ODOM",
    "FRAME_HEAD",
    "Frames",
    "NamespaceError",
    "ROOT_NAMESPACE",
    "check_namespace",
    "frame_prefix",
    "frames",
    "robot_namespaces",
    "robot_topic",
    "split_namespace",
    "TOPIC_TF",
    "TF_TYPE",
    "TOPIC_JOINT_STATES",
    "TOPIC_HEAD_POSE",
    "TOPIC_HEAD_TWIST",
    "TOPIC_SIDE_FORCES",
    "TOPIC_WHEEL_SLIP",
    "TOPIC_CLOCK",
    "TOPIC_MARKERS",
    "TOPIC_MANIPULABILITY",
    "TOPIC_MANIPULABILITY_DETAIL",
    "TOPIC_ALPHA_M",
    "TOPIC_GOAL_PATH",
    "TOPIC_GOAL_ACCEPTED",
    "TOPIC_RECORD_PROGRESS",
    "TOPIC_JOINT_COMMANDS",
    "TOPIC_DIAGNOSTICS",
    "SERVICE_RESET",
    "SERVICE_PAUSE",
    "MANIPULABILITY_DETAIL_LABELS",
    "TOPIC_TYPES",
    "joint_names",
    "same_type",
]

FRAME_ODOM = "odom"
#: The head's frame (child of ``odom``: the head point, x along the head link's heading).
#: Its transform is written on :data:`TOPIC_TF` from every ``head_pose``: by the Foxglove
#: bridge (live) and into bags (the recorder, the real-time edge), so a viewer's camera can
#: follow the robot (docs/foxglove.md).
FRAME_HEAD = "head"
#: Frame transforms (``tf2_msgs/msg/TFMessage``). No node publishes it on DDS (the type is
#: not on PyPI); the bridge and the bag writers derive it from ``head_pose``
#: (:func:`snake_msgs_py.cdr.tf_from_head_pose`). Absolute, as in ROS.
TOPIC_TF = "/tf"
TF_TYPE = "tf2_msgs/msg/TFMessage"

ROOT_NAMESPACE = "/"
_NS_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class NamespaceError(ValueError):
    """A string that is not a ROS namespace (the message names it and the rule)."""


def check_namespace(namespace: str) -> str:
    """``namespace`` as a fully qualified ROS namespace: ``/`` or ``/a/b`` (a leading ``/`` is
    added to a relative ``a/b``; one trailing ``/`` is dropped).

    Raises:
        NamespaceError: an empty token (``//``), a token not made of letters, digits and ``_``,
            or one starting with a digit (rcl's rules for names).
    """
    if not isinstance(namespace, str):
        raise NamespaceError(f"namespace must be a string, got {namespace!r}")
    ns = namespace.strip()
    if not ns.startswith("/"):
        ns = "/" + ns
    if len(ns) > 1 and ns.endswith("/"):
        ns = ns[:-1]
    if ns == ROOT_NAMESPACE:
        return ns
    for token in ns[1:].split("/"):
        if not _NS_TOKEN.match(token):
            raise NamespaceError(
                f"namespace {namespace!r} is not a ROS namespace: token {token!r} must be "
                "letters, digits and '_', not starting with a digit (e.g. /snake1)")
    return ns


class Frames(NamedTuple):
    """The frame ids of one robot (docs/topics.md, "Frames").

    ``world``: the fixed frame every pose, twist, alpha_m, marker, goal and scene entity is
    expressed in; shared by all robots (``odom``), so several robots are drawn in one scene
    without a transform between worlds. ``head``: the robot's head frame, child of ``world``
    on ``/tf``, prefixed by the robot's namespace (``snake1/head``) so robots sharing ``/tf``
    do not overwrite each other's transform; plain ``head`` in the root namespace.
    """

    world: str
    head: str


def frame_prefix(namespace: str) -> str:
    """The prefix of a robot's own frames: ``""`` in the root namespace, ``snake1/`` for
    ``/snake1``, ``fleet/snake1/`` for ``/fleet/snake1`` (tf frame ids carry no leading ``/``).

    Raises:
        NamespaceError: ``namespace`` is not a ROS namespace (:func:`check_namespace`).
    """
    ns = check_namespace(namespace)
    return "" if ns == ROOT_NAMESPACE else ns[1:] + "/"


def frames(namespace: str = ROOT_NAMESPACE) -> Frames:
    """The frames of the robot whose nodes run in ``namespace`` (the one rule of the suite:
    the simulator, the markers, the real-time edge, the recorder's and the bridge's ``/tf``
    and the bag readers all take their frame ids from here).

    Raises:
        NamespaceError: ``namespace`` is not a ROS namespace.
    """
    return Frames(world=FRAME_ODOM, head=frame_prefix(namespace) + FRAME_HEAD)


def robot_topic(namespace: str, topic: str) -> str:
    """The fully qualified name of a suite topic of the robot in ``namespace``: a relative
    ``joint_states`` becomes ``/snake1/joint_states``; an absolute ``/clock`` stays itself.

    Raises:
        NamespaceError: ``namespace`` is not a ROS namespace.
    """
    if topic.startswith("/"):
        return topic
    ns = check_namespace(namespace)
    return ns.rstrip("/") + "/" + topic


def split_namespace(topic: str) -> tuple[str, str]:
    """(namespace, base name) of a fully qualified topic: ``/snake1/joint_states`` ->
    ``("/snake1", "joint_states")``, ``/joint_states`` -> ``("/", "joint_states")``."""
    head, _, base = topic.rpartition("/")
    return (head or ROOT_NAMESPACE), base


def robot_namespaces(topic_names: Iterable[str]) -> list[str]:
    """The namespaces (sorted) that hold a robot, i.e. a ``joint_states`` topic, among
    ``topic_names`` (a bag's or the ROS graph's fully qualified names)."""
    found = set()
    for name in topic_names:
        ns, base = split_namespace(name)
        if base == TOPIC_JOINT_STATES:
            found.add(ns)
    return sorted(found)

TOPIC_JOINT_STATES = "joint_states"
TOPIC_HEAD_POSE = "head_pose"
TOPIC_HEAD_TWIST = "head_twist"
TOPIC_SIDE_FORCES = "side_forces"
#: Per-wheel lateral velocity and stick/slide state (std_msgs/Float64MultiArray, 2 x n:
#: snake_msgs_py.cdr.WheelSlipEncoder), with side_forces, at side_forces_period_s.
TOPIC_WHEEL_SLIP = "wheel_slip"
TOPIC_CLOCK = "/clock"
TOPIC_MARKERS = "markers"
TOPIC_MANIPULABILITY = "manipulability"
TOPIC_MANIPULABILITY_DETAIL = "manipulability_detail"
TOPIC_ALPHA_M = "alpha_m"
TOPIC_GOAL_PATH = "goal_path"
#: Acknowledgments of goals (std_msgs/Header): stamp = the accepted goal's header.stamp,
#: frame_id = the fully qualified name of the node that took it (built by
#: :func:`snake_msgs_py.cdr.goal_ack_bytes`). The controller and the manipulability node
#: publish one per accepted goal (none for a rejected one), the recorder one per goal written
#: into its bag; ``snake-goal`` waits for them.
TOPIC_GOAL_ACCEPTED = "goal_accepted"
#: The recorder's progress: the newest joint_states stamp it has written (std_msgs/Header); a
#: lockstep simulator with recorder_window_states > 0 does not step further ahead than that.
TOPIC_RECORD_PROGRESS = "record_progress"
TOPIC_JOINT_COMMANDS = "joint_commands"
TOPIC_DIAGNOSTICS = "/diagnostics"

SERVICE_RESET = "reset"
SERVICE_PAUSE = "pause"

#: Entries of ``manipulability_detail`` (std_msgs/Float64MultiArray, in this order).
MANIPULABILITY_DETAIL_LABELS = (
    "sigma1_proposed",
    "sigma2_proposed",
    "sigma1_ordinary",
    "sigma2_ordinary",
    "alpha_m_x",
    "alpha_m_y",
    "n_clamped",
    "near_x_rank_loss",
)

#: Every suite topic with its message type name.
TOPIC_TYPES: dict[str, str] = {
    TOPIC_CLOCK: "rosgraph_msgs/msg/Clock",
    TOPIC_JOINT_STATES: "sensor_msgs/msg/JointState",
    TOPIC_HEAD_POSE: "geometry_msgs/msg/PoseStamped",
    TOPIC_HEAD_TWIST: "geometry_msgs/msg/TwistStamped",
    TOPIC_SIDE_FORCES: "std_msgs/msg/Float64MultiArray",
    TOPIC_WHEEL_SLIP: "std_msgs/msg/Float64MultiArray",
    TOPIC_MARKERS: "visualization_msgs/msg/MarkerArray",
    TOPIC_MANIPULABILITY: "std_msgs/msg/Float64",
    TOPIC_MANIPULABILITY_DETAIL: "std_msgs/msg/Float64MultiArray",
    TOPIC_ALPHA_M: "geometry_msgs/msg/Vector3Stamped",
    TOPIC_GOAL_PATH: "nav_msgs/msg/Path",
    TOPIC_GOAL_ACCEPTED: "std_msgs/msg/Header",
    TOPIC_JOINT_COMMANDS: "sensor_msgs/msg/JointState",
    TOPIC_DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}


def joint_names(n_links: int) -> list[str]:
    """``joint_1`` .. ``joint_{n-1}``: joint j joins links j and j+1."""
    return [f"joint_{j}" for j in range(1, n_links)]


def same_type(a: str, b: str) -> bool:
    """Whether two message type names name one type (``pkg/msg/Type`` = ``pkg/Type``)."""
    return a.replace("/msg/", "/") == b.replace("/msg/", "/")
