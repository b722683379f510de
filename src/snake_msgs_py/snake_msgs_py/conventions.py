"""Topic names, frames and QoS profiles of the suite: the one place they are defined.

The names, frames and type names live in :mod:`snake_msgs_py.names` (no ROS import) and are
re-exported here with the QoS profiles.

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

from snake_msgs_py import names

# every name of snake_msgs_py.names is one of this module's too (the suite imports either)
from snake_msgs_py.names import *  # noqa: F403

__all__ = [
    *names.__all__,
    "QOS_STATE",
    "QOS_COMMAND",
    "QOS_LATCHED",
    "QOS_GOAL_LIVE",
    "QOS_GOAL_ACCEPTED",
    "QOS_RECORD_PROGRESS",
    "QOS_CLOCK",
    "QOS_STREAM_PUBLISHER",
    "QOS_MARKERS",
    "reliable_qos",
    "SUITE_TOPICS",
]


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
#: Goals: latched, so a controller that starts after the goal was sent still gets it. Goal
#: publishers use it; every goal subscriber has a reader of it and one of QOS_GOAL_LIVE
#: (snake_msgs_py.goal_sub.subscribe_goal).
QOS_LATCHED = reliable_qos(1, latched=True)
#: The second goal reader: reliable, volatile, so it also matches a volatile goal publisher
#: (``ros2 topic pub``'s default QoS), which a transient-local reader does not.
QOS_GOAL_LIVE = reliable_qos(10)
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

#: QoS of each suite topic.
_TOPIC_QOS: dict[str, QoSProfile] = {
    names.TOPIC_CLOCK: QOS_CLOCK,
    names.TOPIC_JOINT_STATES: QOS_STATE,
    names.TOPIC_HEAD_POSE: QOS_STATE,
    names.TOPIC_HEAD_TWIST: QOS_STATE,
    names.TOPIC_SIDE_FORCES: QOS_STATE,
    names.TOPIC_WHEEL_SLIP: QOS_STATE,
    names.TOPIC_MARKERS: QOS_MARKERS,
    names.TOPIC_MANIPULABILITY: QOS_STATE,
    names.TOPIC_MANIPULABILITY_DETAIL: QOS_STATE,
    names.TOPIC_ALPHA_M: QOS_STATE,
    names.TOPIC_GOAL_PATH: QOS_LATCHED,
    names.TOPIC_GOAL_ACCEPTED: QOS_GOAL_ACCEPTED,
    names.TOPIC_JOINT_COMMANDS: QOS_COMMAND,
    names.TOPIC_DIAGNOSTICS: QOS_STATE,
}

#: Every suite topic with its type name (:data:`snake_msgs_py.names.TOPIC_TYPES`) and QoS
#: (used by the recorder and replay).
SUITE_TOPICS: dict[str, tuple[str, QoSProfile]] = {
    topic: (type_name, _TOPIC_QOS[topic]) for topic, type_name in names.TOPIC_TYPES.items()
}
