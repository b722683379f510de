"""Topic names, frames, message types and joint names of the suite, without any ROS import.

:mod:`snake_msgs_py.conventions` re-exports all of it next to the QoS profiles; a reader of
bags (``snake-report``) that needs no rclpy imports this module instead.
"""

from __future__ import annotations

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
