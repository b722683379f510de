"""Assemble the simulator's three state messages that share one stamp.

The state of the robot arrives split over ``joint_states``, ``head_pose`` and
``head_twist``, all stamped with the same sim time. :class:`StateAssembler`
keeps the latest few stamps and hands out a complete triple once, as soon as
its third message arrives (in any order).
"""

from __future__ import annotations

from collections import OrderedDict

from .conversions import time_ns

__all__ = ["StateAssembler"]

_KEYS = ("joints", "pose", "twist")


class StateAssembler:
    """Match ``joint_states``, ``head_pose`` and ``head_twist`` by header stamp."""

    def __init__(self, keep: int = 8) -> None:
        self._keep = keep
        self._parts: OrderedDict[int, dict] = OrderedDict()
        self.dropped = 0  # incomplete stamps pushed out by newer ones

    def add(self, key: str, msg):
        """Store one message; ``(stamp_ns, joints, pose, twist)`` once complete, else None."""
        if key not in _KEYS:
            raise KeyError(key)
        stamp = time_ns(msg.header.stamp)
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

    def clear(self) -> None:
        self._parts.clear()
