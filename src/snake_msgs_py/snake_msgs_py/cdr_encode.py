"""Serialized CDR bytes of the suite's other published messages, without message objects.

:mod:`snake_msgs_py.cdr` writes the loop's state messages in place; this module holds the
writer they are built with (:class:`Layout`) and the encoders of the rest of what the nodes
publish:

* :class:`LabelledArrayEncoder` / :class:`WheelSlipEncoder`: std_msgs/Float64MultiArray with
  fixed labelled dimensions (``side_forces``, ``wheel_slip``, ``manipulability_detail``), the
  values rewritten in place at every period;
* :func:`diagnostics_bytes`: diagnostic_msgs/DiagnosticArray with one status (``/diagnostics``,
  about 1 Hz, so its variable strings are written anew each time);
* :func:`header_bytes` / :func:`goal_ack_bytes`: std_msgs/Header (``goal_accepted``);
* :func:`path_bytes`: nav_msgs/Path in ``odom`` (``goal_path``).

The bytes are what rclpy's ``serialize_message`` writes for the equal message (test_cdr.py
compares them byte for byte): the header ``00 01 00 00`` (plain CDR, little endian), then the
fields in order, each primitive aligned to its size counted from the end of that header; a
string is a uint32 length (its UTF-8 bytes plus the terminating NUL) and those bytes; a
sequence a uint32 count and its elements. No ROS import.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence

import numpy as np

from snake_msgs_py.cdr_decode import CDR_LE_HEADER
from snake_msgs_py.fields import WHEEL_SLIP_LABELS, MessageError, check_goal_ack, stamp_parts
from snake_msgs_py.names import FRAME_ODOM

__all__ = [
    "Layout",
    "LabelledArrayEncoder",
    "WheelSlipEncoder",
    "DIAGNOSTIC_LEVEL_BYTES",
    "diagnostics_bytes",
    "header_bytes",
    "goal_ack_bytes",
    "path_bytes",
]

_HDR = len(CDR_LE_HEADER)
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_POINT_POSE = struct.Struct("<7d")


class Layout:
    """Builds a serialized message field by field and remembers where the values go.

    Offsets returned by the methods count from the end of the encapsulation header (the
    ``payload``); add ``len(CDR_LE_HEADER)`` for an offset in :meth:`message`.
    """

    __slots__ = ("payload",)

    def __init__(self) -> None:
        self.payload = bytearray()

    def align(self, size: int) -> None:
        self.payload += b"\x00" * (-len(self.payload) % size)

    def u32(self, value: int) -> None:
        self.align(4)
        self.payload += _U32.pack(value)

    def octet(self, value: int) -> None:
        """One byte (``byte``/``uint8``: no alignment)."""
        self.payload.append(value)

    def stamp(self, t_ns: int = 0) -> int:
        """A builtin_interfaces/Time (int32 sec, uint32 nanosec); returns its offset."""
        self.align(4)
        at = len(self.payload)
        self.payload += _STAMP.pack(*stamp_parts(t_ns))
        return at

    def string(self, text: str) -> None:
        raw = text.encode()
        self.u32(len(raw) + 1)
        self.payload += raw + b"\x00"

    def header(self, t_ns: int, frame_id: str) -> int:
        """A std_msgs/Header (stamp, frame_id); returns the offset of the stamp."""
        at = self.stamp(t_ns)
        self.string(frame_id)
        return at

    def doubles(self, count: int) -> int:
        """``count`` zero float64 (aligned); returns the offset of the first."""
        self.align(8)
        at = len(self.payload)
        self.payload += bytes(8 * count)
        return at

    def double_sequence(self, count: int) -> int:
        self.u32(count)
        return self.doubles(count) if count else len(self.payload)

    def message(self) -> bytearray:
        return bytearray(CDR_LE_HEADER) + self.payload


class LabelledArrayEncoder:
    """std_msgs/Float64MultiArray with fixed dimensions ``dims`` = ((label, size), ...):
    ``encode`` rewrites the data in place.

    Layout: ``MultiArrayLayout layout`` = ``MultiArrayDimension[] dim`` (each: string label,
    uint32 size, uint32 stride) and uint32 ``data_offset`` (0), then ``float64[] data``. The
    strides are row-major (stride_i = size_i * ... * size_last) and the data holds
    size_0 * ... * size_last values, as :func:`snake_msgs_py.conversions.fill_labelled_array`
    (one dimension, size = stride = len) and ``fill_wheel_slip`` (2 x n) lay them out.
    """

    __slots__ = ("_buf", "_data", "count")

    def __init__(self, dims: Sequence[tuple[str, int]]) -> None:
        sizes = [int(size) for _, size in dims]
        strides = [int(np.prod(sizes[i:], dtype=np.int64)) for i in range(len(sizes))]
        self.count = strides[0] if strides else 0
        lay = Layout()
        lay.u32(len(dims))
        for (label, _), size, stride in zip(dims, sizes, strides, strict=True):
            lay.string(label)
            lay.u32(size)
            lay.u32(stride)
        lay.u32(0)  # data_offset
        at = lay.double_sequence(self.count)
        self._buf = lay.message()
        self._data = np.frombuffer(self._buf, dtype="<f8", count=self.count, offset=_HDR + at)

    @classmethod
    def labelled(cls, label: str, size: int) -> LabelledArrayEncoder:
        """One dimension ``label`` of ``size`` values (``side_forces``: "wheel")."""
        return cls(((label, size),))

    def encode(self, values) -> bytes:
        """The message holding ``values`` (``count`` of them, flattened row-major).

        Raises:
            MessageError: not ``count`` values.
        """
        data = np.asarray(values, dtype=np.float64).ravel()
        if data.size != self.count:
            raise MessageError(f"Float64MultiArray encoder holds {self.count} values, got "
                               f"{data.size}")
        self._data[:] = data
        return bytes(self._buf)

    def bytes(self) -> bytes:
        """The serialized message as it is now."""
        return bytes(self._buf)


class WheelSlipEncoder(LabelledArrayEncoder):
    """A ``wheel_slip`` message of n wheels: 2 x n, row 0 the lateral velocity of each wheel
    [m/s], row 1 whether it slides (1.0) or sticks (0.0); dimensions ``WHEEL_SLIP_LABELS``."""

    __slots__ = ("_n",)

    def __init__(self, n_wheels: int) -> None:
        super().__init__(((WHEEL_SLIP_LABELS[0], 2), (WHEEL_SLIP_LABELS[1], n_wheels)))
        self._n = int(n_wheels)

    def encode(self, lateral_velocity_mps, sliding) -> bytes:  # type: ignore[override]
        """Raises MessageError: not n velocities and n sliding flags."""
        v = np.asarray(lateral_velocity_mps, dtype=np.float64).ravel()
        s = np.asarray(sliding, dtype=np.float64).ravel()
        if s.size != v.size:
            raise MessageError(f"wheel_slip needs as many sliding flags as velocities, got "
                               f"{s.size} and {v.size}")
        if v.size != self._n:
            raise MessageError(f"wheel_slip encoder holds {self._n} wheels, got {v.size}")
        n = self._n
        self._data[:n] = v
        self._data[n:] = s
        return bytes(self._buf)


#: diagnostic_msgs/DiagnosticStatus levels (``byte``) by the names the suite uses.
DIAGNOSTIC_LEVEL_BYTES = {"ok": 0, "warn": 1, "error": 2}


def diagnostics_bytes(stamp_ns: int, name: str, hardware_id: str, level: str, message: str,
                      values: Mapping[str, object]) -> bytes:
    """diagnostic_msgs/DiagnosticArray holding one status, as
    :func:`snake_msgs_py.conversions.diagnostics_msg` builds it: stamp ``stamp_ns`` [ns],
    frame_id '', level "ok" / "warn" / "error", ``values`` as key/value pairs in their order,
    each value as ``str(value)``.

    Layout: Header (stamp, frame_id), then ``DiagnosticStatus[] status``: byte level, string
    name, string message, string hardware_id, ``KeyValue[] values`` (string key, string value).

    Raises:
        KeyError: an unknown level (like the object builder).
    """
    level_byte = DIAGNOSTIC_LEVEL_BYTES[level]
    lay = Layout()
    lay.header(stamp_ns, "")
    lay.u32(1)
    lay.octet(level_byte)
    lay.string(name)
    lay.string(message)
    lay.string(hardware_id)
    lay.u32(len(values))
    for key, value in values.items():
        lay.string(str(key))
        lay.string(str(value))
    return bytes(lay.message())


def header_bytes(stamp_ns: int, frame_id: str) -> bytes:
    """std_msgs/Header: builtin_interfaces/Time stamp (int32 sec, uint32 nanosec), string
    frame_id."""
    lay = Layout()
    lay.header(stamp_ns, frame_id)
    return bytes(lay.message())


def goal_ack_bytes(stamp_ns: int, node_name: str) -> bytes:
    """The acknowledgment of an accepted goal (``goal_accepted``, std_msgs/Header): stamp =
    the goal's stamp [ns], frame_id = the fully qualified name of the node that took it
    (the bytes of :func:`snake_msgs_py.conversions.goal_ack_msg`).

    Raises:
        ValueError: a stamp that is not an integer in [0, 2^63) ns, or a name that is not
            absolute (:func:`snake_msgs_py.fields.check_goal_ack`).
    """
    check_goal_ack(stamp_ns, node_name)
    return header_bytes(int(stamp_ns), node_name)


def path_bytes(t_ns: int, points_xy_m) -> bytes:
    """nav_msgs/Path in frame odom through the (k, 2) points [m], as
    :func:`snake_msgs_py.conversions.path_msg` builds it: every pose has the path's header,
    the point (x, y, 0) and the identity orientation.

    Layout: Header, then ``geometry_msgs/PoseStamped[] poses``: each a Header and a Pose
    (position x y z, orientation x y z w: float64, aligned to 8).
    """
    pts = np.asarray(points_xy_m, dtype=np.float64)
    lay = Layout()
    lay.header(t_ns, FRAME_ODOM)
    lay.u32(len(pts))
    for x, y in pts:
        lay.header(t_ns, FRAME_ODOM)
        at = lay.doubles(7)
        _POINT_POSE.pack_into(lay.payload, at, float(x), float(y), 0.0, 0.0, 0.0, 0.0, 1.0)
    return bytes(lay.message())
