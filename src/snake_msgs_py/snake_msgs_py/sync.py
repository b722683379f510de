"""Assemble the simulator's three state messages that share one stamp.

The state of the robot arrives split over ``joint_states``, ``head_pose`` and
``head_twist``, all stamped with the same sim time. :class:`StateAssembler`
keeps the latest few stamps and hands out a complete triple once, as soon as
its third message arrives (in any order).
"""

from __future__ import annotations

from collections import OrderedDict

from snake_msgs_py.cdr import decode_state_part
from snake_msgs_py.conversions import time_ns

__all__ = ["StateAssembler", "subscribe_state"]

_KEYS = ("joints", "pose", "twist")


class StateAssembler:
    """Match ``joint_states``, ``head_pose`` and ``head_twist`` by header stamp."""

    def __init__(self, keep: int = 8) -> None:
        self._keep = keep
        self._parts: OrderedDict[int, dict] = OrderedDict()
        self.dropped = 0  # incomplete stamps pushed out by newer ones

    def add(self, key: str, msg):
        """Store one message; ``(stamp_ns, joints, pose, twist)`` once complete, else None."""
        return self.add_stamped(key, time_ns(msg.header.stamp), msg)

    def add_stamped(self, key: str, stamp: int, msg):
        """:meth:`add` with the stamp [ns] given (a decoded message of any form)."""
        if key not in _KEYS:
            raise KeyError(key)
        parts = self._parts.get(stamp)
        if parts is None:
            parts = self._parts[stamp] = {}
            while len(self._parts) > self._keep:
                self._parts.popitem(last=False)
                self.dropped += 1
        parts[key] = msg
        if len(parts) == 3:
            del self._parts[stamp]
            return stamp, parts["joints"], parts["pose"], parts["twist"]
        return None

    def add_raw(self, key: str, data: bytes):
        """:meth:`add` for the CDR bytes of a raw subscription (:func:`subscribe_state`):
        decoded with :func:`snake_msgs_py.cdr.decode_state_part`, which raises
        :class:`snake_msgs_py.conversions.MessageError` for damaged bytes (nothing is stored)."""
        part = decode_state_part(key, data)
        return self.add_stamped(key, part.stamp_ns, part)

    def clear(self) -> None:
        self._parts.clear()


def subscribe_state(node, callback, qos) -> list:
    """Raw subscriptions of ``joint_states``, ``head_pose`` and ``head_twist`` on ``node``:
    ``callback(key, cdr_bytes)`` with key "joints", "pose" or "twist" (decode with
    :func:`snake_msgs_py.cdr.decode_state_part`). Returns the subscriptions."""
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from sensor_msgs.msg import JointState

    from snake_msgs_py.conventions import TOPIC_HEAD_POSE, TOPIC_HEAD_TWIST, TOPIC_JOINT_STATES

    return [
        node.create_subscription(msg_type, topic, lambda data, key=key: callback(key, data),
                                 qos, raw=True)
        for key, msg_type, topic in (("joints", JointState, TOPIC_JOINT_STATES),
                                     ("pose", PoseStamped, TOPIC_HEAD_POSE),
                                     ("twist", TwistStamped, TOPIC_HEAD_TWIST))
    ]
