"""The bag consumer of the suite's messages, handed a writer (no rclpy).

As rosbag2 splits its writer from its transport, the suite has one writer
(:class:`snake_bag.BagWriter`: the file format) and one consumer that knows what a bag of the
suite holds (:class:`BagSink`); the hosts only feed it: the recorder (messages taken from DDS)
and the real-time edge (every period record of the loop). The sink owns

* **topic and QoS registration**: a topic is declared once, with the offered QoS profiles;
* **the /tf rule**: every ``head_pose`` written is followed by the ``/tf`` transform world ->
  head at the same log and publish times (``cdr.tf_from_head_pose``: a viewer's camera follows
  the head on playback, docs/foxglove.md); ``/tf`` is declared at its first message;
* **the metadata**: :func:`suite_metadata` is the common part of every bag's
  ``custom_data`` (who recorded, sim time, the robot's parameters).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from snake_bag import BagError, BagWriter
from snake_msgs_py import cdr
from snake_msgs_py import names as nm
from snake_msgs_py.fields import MessageError

__all__ = ["BagSink", "suite_metadata"]


def suite_metadata(recorded_by: str, *, use_sim_time: bool,
                   robot_values: Mapping[str, Any]) -> dict[str, str]:
    """``custom_data`` every bag of the suite starts with: ``recorded_by``, ``use_sim_time``
    and the robot's ``robot.*`` parameters (``repr`` of each value, as snake-report reads them).
    """
    return {"recorded_by": recorded_by, "use_sim_time": "true" if use_sim_time else "false",
            **{k: repr(v) for k, v in robot_values.items() if k.startswith("robot.")}}


class BagSink:
    """Messages of one robot into ``writer`` (module docstring).

    Args:
        writer: an open :class:`snake_bag.BagWriter`.
        head_pose_topic: the resolved ``head_pose`` topic whose messages give ``/tf``.
        frames: the robot's frames (:func:`snake_msgs_py.names.frames`).
        tf_qos: the QoS profile(s) ``/tf`` is declared with (the suite's state QoS).
    """

    def __init__(self, writer: BagWriter, *, head_pose_topic: str, tf_qos: Any,
                 frames: nm.Frames = cdr.ROOT_FRAMES) -> None:
        self.writer = writer
        self.head_pose_topic = head_pose_topic
        self._tf_qos = tf_qos
        self._tf_encoder = cdr.head_transform_encoder(frames)
        self._topics: set[str] = set()

    @property
    def closed(self) -> bool:
        return self.writer.closed

    def add_topic(self, name: str, type_name: str, qos: Any | Sequence[Any]) -> None:
        """Declare ``name`` once (a later call for the same topic is ignored)."""
        if name in self._topics:
            return
        self.writer.add_topic(name, type_name, qos)
        self._topics.add(name)

    def has_topic(self, name: str) -> bool:
        return name in self._topics

    def write(self, name: str, data: bytes, log_ns: int, publish_ns: int, *,
              tf: bytes | None = None) -> None:
        """Write one message; a ``head_pose`` brings its ``/tf`` (``tf``: its bytes when the
        host has them already, e.g. :meth:`snake_sim.streams.StateMessages.tf`; otherwise
        made from the pose, and left out for a pose that has none).

        Raises:
            BagError: as :meth:`snake_bag.BagWriter.write`.
        """
        self.writer.write(name, data, log_ns, publish_ns)
        if name == self.head_pose_topic:
            self._write_tf(data, log_ns, publish_ns, tf)

    def write_many(self, items: Sequence[tuple[str, bytes, int, int]], *,
                   tf: bytes | None = None) -> None:
        """Write ``(name, data, log_ns, publish_ns)`` items in order as :meth:`write` does
        (a ``head_pose`` brings its ``/tf`` right after it; ``tf``: its bytes), the writer's
        lock taken once (:meth:`snake_bag.BagWriter.write_many`)."""
        out = []
        for item in items:
            out.append(item)
            if item[0] == self.head_pose_topic:
                t = self._tf_of(item[1], tf)
                if t is not None:
                    out.append((nm.TOPIC_TF, t, item[2], item[3]))
        self.writer.write_many(out)

    def _tf_of(self, pose: bytes, tf: bytes | None) -> bytes | None:
        """The ``/tf`` of a pose (None: the pose has none), ``/tf`` declared at the first."""
        if tf is None:
            try:
                tf = cdr.tf_from_head_pose(pose, self._tf_encoder)
            except MessageError:
                return None  # the pose is recorded as it came; it has no transform
        if nm.TOPIC_TF not in self._topics:
            self.add_topic(nm.TOPIC_TF, nm.TF_TYPE, self._tf_qos)
        return tf

    def _write_tf(self, pose: bytes, log_ns: int, publish_ns: int, tf: bytes | None) -> None:
        tf = self._tf_of(pose, tf)
        if tf is None:
            return
        try:
            self.writer.write(nm.TOPIC_TF, tf, log_ns, publish_ns)
        except BagError:
            if not self.writer.closed:
                raise

    def update_metadata(self, values: Mapping[str, str]) -> None:
        self.writer.update_custom_data(dict(values))

    def close(self):
        return self.writer.close()
