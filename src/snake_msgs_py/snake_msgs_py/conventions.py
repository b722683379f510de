"""Topic names, frames and QoS profiles of the suite: the one place they are defined.

Every node, the recorder, the replay tool and the tests import these, so a
publisher and its subscriber cannot drift apart. Names are relative, so
``--ros-args -r __ns:=/snake1`` and remaps work; only ``/clock`` is absolute.
Frames follow REP 105 (``odom`` is the fixed world frame), units REP 103 (SI).

The topic contract (types, content, units) is tabled in ``docs/topics.md``.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

__all__ = [
    "FRAME_ODOM",
    "FRAME_HEAD",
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
    "QOS_STATE",
    "QOS_COMMAND",
    "QOS_LATCHED",
    "QOS_GOAL_ACCEPTED",
    "QOS_RECORD_PROGRESS",
    "QOS_CLOCK",
    "QOS_STREAM_PUBLISHER",
    "QOS_MARKERS",
    "reliable_qos",
    "SUITE_TOPICS",
    "joint_names",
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

TOPIC_JOINT_STATES = "joint_states"
TOPIC_HEAD_POSE = "head_pose"
TOPIC_HEAD_TWIST = "head_twist"
TOPIC_SIDE_FORCES = "side_forces"
#: Per-wheel lateral velocity and stick/slide state (std_msgs/Float64MultiArray, 2 x n:
#: snake_msgs_py.conversions.fill_wheel_slip), with side_forces, at side_forces_period_s.
TOPIC_WHEEL_SLIP = "wheel_slip"
TOPIC_CLOCK = "/clock"
TOPIC_MARKERS = "markers"
TOPIC_MANIPULABILITY = "manipulability"
TOPIC_MANIPULABILITY_DETAIL = "manipulability_detail"
TOPIC_ALPHA_M = "alpha_m"
TOPIC_GOAL_PATH = "goal_path"
#: Acknowledgments of goals (std_msgs/Header): stamp = the accepted goal's header.stamp,
#: frame_id = the fully qualified name of the node that took it (built by
#: :func:`snake_msgs_py.conversions.goal_ack_msg`). The controller and the manipulability node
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

def reliable_qos(depth: int, *, latched: bool = False) -> QoSProfile:
    """A reliable KEEP_LAST profile of ``depth``; ``latched`` makes it transient local.

    Every profile of the suite is one of these: reliable delivery (a lost state in lockstep
    would stall the loop until the re-publish), a bounded queue, and transient local only
    where a late subscriber must still get the last message (the goal).
    """
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise ValueError(f"QoS depth must be an integer >= 1, got {depth!r}")
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


#: State topics: every message matters in lockstep, so reliable; a short queue (a control
#: loop that falls behind wants the newest state, not a backlog).
QOS_STATE = reliable_qos(10)
#: Publishers of the per-period streams (states, side forces, manipulability, commands,
#: /clock): the same but keeping the last 1000 samples (1 s at 1 kHz), so that a reliable
#: reader that stalls for less than that (the recorder on a loaded machine) still gets every
#: message by retransmission. Readers keep their own depth; the depth does not affect matching.
QOS_STREAM_PUBLISHER = reliable_qos(1000)
#: Commands: reliable, only the newest matters.
QOS_COMMAND = reliable_qos(10)
#: Goals: latched, so a controller that starts after the goal was sent still gets it.
QOS_LATCHED = reliable_qos(1, latched=True)
#: Goal acknowledgments: reliable and latched, so a sender whose subscription matches only after
#: the acknowledgment was sent still gets it; a few deep (each node acknowledges each goal once,
#: and the sender picks its own by stamp).
QOS_GOAL_ACCEPTED = reliable_qos(10, latched=True)
#: Reliable, volatile: only the newest progress matters.
QOS_RECORD_PROGRESS = reliable_qos(10)
#: /clock as rclpy's time source subscribes to it (best effort, depth 1) accepts a
#: reliable publisher; the recorder subscribes reliable to lose no tick.
QOS_CLOCK = reliable_qos(1000)
#: Markers: visualisation only.
QOS_MARKERS = reliable_qos(5)

#: Every suite topic with its type name and QoS (used by the recorder and replay).
SUITE_TOPICS: dict[str, tuple[str, QoSProfile]] = {
    TOPIC_CLOCK: ("rosgraph_msgs/msg/Clock", QOS_CLOCK),
    TOPIC_JOINT_STATES: ("sensor_msgs/msg/JointState", QOS_STATE),
    TOPIC_HEAD_POSE: ("geometry_msgs/msg/PoseStamped", QOS_STATE),
    TOPIC_HEAD_TWIST: ("geometry_msgs/msg/TwistStamped", QOS_STATE),
    TOPIC_SIDE_FORCES: ("std_msgs/msg/Float64MultiArray", QOS_STATE),
    TOPIC_WHEEL_SLIP: ("std_msgs/msg/Float64MultiArray", QOS_STATE),
    TOPIC_MARKERS: ("visualization_msgs/msg/MarkerArray", QOS_MARKERS),
    TOPIC_MANIPULABILITY: ("std_msgs/msg/Float64", QOS_STATE),
    TOPIC_MANIPULABILITY_DETAIL: ("std_msgs/msg/Float64MultiArray", QOS_STATE),
    TOPIC_ALPHA_M: ("geometry_msgs/msg/Vector3Stamped", QOS_STATE),
    TOPIC_GOAL_PATH: ("nav_msgs/msg/Path", QOS_LATCHED),
    TOPIC_GOAL_ACCEPTED: ("std_msgs/msg/Header", QOS_GOAL_ACCEPTED),
    TOPIC_JOINT_COMMANDS: ("sensor_msgs/msg/JointState", QOS_COMMAND),
    TOPIC_DIAGNOSTICS: ("diagnostic_msgs/msg/DiagnosticArray", QOS_STATE),
}


def joint_names(n_links: int) -> list[str]:
    """``joint_1`` .. ``joint_{n-1}``: joint j joins links j and j+1."""
    return [f"joint_{j}" for j in range(1, n_links)]
