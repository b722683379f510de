"""The suite's messages read from serialized CDR bytes into arrays and strings, without rclpy.

The readers of subscriptions (the controller, the manipulability node, the simulator's
command subscription) and of bags (``snake-report``) take a message's bytes as DDS or the bag
holds them and read them with ``struct`` and ``numpy.frombuffer``. Every length and count is
checked against the buffer: a short or inconsistent message raises
:class:`snake_msgs_py.fields.MessageError` (never ``IndexError`` or ``struct.error``), like
any unusable message. Bytes after the last field are ignored (rclpy's ``serialize_message``
may pad, docs/bags.md).

The format is what rclpy's ``serialize_message`` writes (test_cdr.py decodes rclpy's own bytes
of random messages): a 4-byte encapsulation header ``00 01 00 00`` (plain CDR, little endian),
then the fields in order, each primitive aligned to its size counted from the end of the
header (a byte has alignment 1, a uint32 4, a float64 8); a string is a uint32 length (with
the terminating NUL) and its bytes; a sequence a uint32 count and its elements. A
``std_msgs/Header`` is ``int32 sec, uint32 nanosec, string frame_id``.

The ``*_from_decoded`` functions give from the decoded tuples what
:mod:`snake_msgs_py.conversions` gives from message objects, through the same rules
(:mod:`snake_msgs_py.fields`).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from typing import NamedTuple, TypeVar

import numpy as np

from snake_msgs_py.fields import (
    MessageError,
    key_value_dict,
    path_points_from,
    stamp_ns,
    state_from_parts,
    torques_by_name,
    wheel_slip_split,
)
from snake_msgs_py.names import FRAME_ODOM

__all__ = [
    "CDR_LE_HEADER",
    "JointStateData",
    "PoseData",
    "TwistData",
    "VectorData",
    "DimensionData",
    "ArrayData",
    "PathData",
    "KeyValueData",
    "StatusData",
    "DiagnosticsData",
    "decode_header",
    "decode_float64",
    "decode_clock",
    "decode_joint_state",
    "decode_pose",
    "decode_twist",
    "decode_vector",
    "decode_float64_array",
    "decode_path",
    "decode_diagnostics",
    "decode_state_part",
    "state_from_decoded",
    "torques_from_decoded",
    "values_from_decoded",
    "wheel_slip_from_decoded",
    "path_points_from_decoded",
    "goal_from_bytes",
    "diagnostic_values_from_decoded",
]

#: Encapsulation header of plain little-endian CDR (what Fast DDS writes on x86 and ARM).
CDR_LE_HEADER = b"\x00\x01\x00\x00"
_HDR = len(CDR_LE_HEADER)
_U32 = struct.Struct("<I")
_U32X2 = struct.Struct("<II")
_STAMP = struct.Struct("<iI")
_BYTE = struct.Struct("<B")
_T = TypeVar("_T")


class JointStateData(NamedTuple):
    """A decoded sensor_msgs/JointState: stamp [ns], names, and the three arrays (copies)."""

    stamp_ns: int
    name: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class PoseData(NamedTuple):
    """A decoded geometry_msgs/PoseStamped: stamp [ns], frame, position (3,), orientation
    (x, y, z, w)."""

    stamp_ns: int
    frame_id: str
    position: np.ndarray
    orientation: np.ndarray


class TwistData(NamedTuple):
    """A decoded geometry_msgs/TwistStamped: stamp [ns], frame, linear (3,), angular (3,)."""

    stamp_ns: int
    frame_id: str
    linear: np.ndarray
    angular: np.ndarray


class VectorData(NamedTuple):
    """A decoded geometry_msgs/Vector3Stamped: stamp [ns], frame, vector (x, y, z)."""

    stamp_ns: int
    frame_id: str
    vector: np.ndarray


class DimensionData(NamedTuple):
    """A std_msgs/MultiArrayDimension: label, size, stride."""

    label: str
    size: int
    stride: int


class ArrayData(NamedTuple):
    """A decoded std_msgs/Float64MultiArray: the layout (dimensions, data_offset) and the data
    (a copy)."""

    dim: tuple[DimensionData, ...]
    data_offset: int
    data: np.ndarray


class PathData(NamedTuple):
    """A decoded nav_msgs/Path: stamp [ns], frame and the poses (each a PoseStamped)."""

    stamp_ns: int
    frame_id: str
    poses: tuple[PoseData, ...]


class KeyValueData(NamedTuple):
    """A diagnostic_msgs/KeyValue."""

    key: str
    value: str


class StatusData(NamedTuple):
    """A diagnostic_msgs/DiagnosticStatus: level (0 OK, 1 WARN, 2 ERROR, 3 STALE), name,
    message, hardware_id and the key/value pairs."""

    level: int
    name: str
    message: str
    hardware_id: str
    values: tuple[KeyValueData, ...]


class DiagnosticsData(NamedTuple):
    """A decoded diagnostic_msgs/DiagnosticArray: stamp [ns], frame and the statuses."""

    stamp_ns: int
    frame_id: str
    status: tuple[StatusData, ...]


# ------------------------------------------------------------------------------ reading


def _check_header(data: bytes) -> None:
    """The encapsulation header is plain little-endian CDR, and a Header's stamp follows."""
    if len(data) >= 2 and data[:2] != CDR_LE_HEADER[:2]:
        raise MessageError(f"not a little-endian CDR message ({bytes(data[:4])!r}, "
                           f"{len(data)} bytes)")
    if len(data) < _HDR + 8:
        raise MessageError(f"truncated message ({len(data)} bytes)")


def _aligned(at: int, size: int) -> int:
    """``at`` (absolute offset) moved up to a multiple of ``size`` counted from the payload."""
    return at + (-(at - _HDR) % size)


def _count(data: bytes, at: int, min_bytes: int, what: str) -> tuple[int, int]:
    """The uint32 count of a sequence at ``at`` (aligned here) whose elements take at least
    ``min_bytes`` each; (count, offset of the first element)."""
    at = _aligned(at, 4)
    count = _U32.unpack_from(data, at)[0]
    if count * min_bytes > len(data) - at - 4:
        raise MessageError(f"{count} {what} at byte {at} cannot fit in {len(data)} bytes")
    return count, at + 4


def _string(data: bytes, at: int, keep: bool = True) -> tuple[str | None, int]:
    """The string whose uint32 length is at ``at`` (aligned here); (text, next offset)."""
    at = _aligned(at, 4)
    size = _U32.unpack_from(data, at)[0]
    end = at + 4 + size
    if size == 0 or end > len(data) or data[end - 1] != 0:
        raise MessageError(f"malformed string at byte {at}")
    return (bytes(data[at + 4:end - 1]).decode(errors="replace") if keep else None), end


def _doubles(data: bytes, at: int, count: int) -> tuple[np.ndarray, int]:
    """``count`` float64 at ``at`` (aligned here when count > 0); (copy, next offset)."""
    if count == 0:
        return np.empty(0), at
    at = _aligned(at, 8)
    end = at + 8 * count
    if end > len(data):
        raise MessageError(f"{count} float64 at byte {at} run past the end ({len(data)} bytes)")
    return np.frombuffer(data, dtype="<f8", count=count, offset=at).astype(np.float64), end


def _sequence(data: bytes, at: int) -> tuple[np.ndarray, int]:
    """A float64 sequence (uint32 count, values); (copy, next offset)."""
    count, at = _count(data, at, 8, "float64")
    return _doubles(data, at, count)


def _stamp_frame(data: bytes, at: int) -> tuple[int, str, int]:
    """A std_msgs/Header at ``at``: (stamp [ns], frame_id, next offset)."""
    at = _aligned(at, 4)
    sec, nanosec = _STAMP.unpack_from(data, at)
    frame, at = _string(data, at + 8)
    return stamp_ns(sec, nanosec), frame, at


def _decoding(what: str, read: Callable[[bytes], _T], data: bytes) -> _T:
    """``read(data)`` with every failure as a MessageError that names ``what``."""
    try:
        _check_header(data)
        return read(data)
    except (struct.error, IndexError) as exc:
        raise MessageError(f"{what}: truncated message ({len(data)} bytes): {exc}") from None
    except MessageError as exc:
        raise MessageError(f"{what}: {exc}") from None


# ------------------------------------------------------------------------------ decoders


def decode_header(data: bytes) -> tuple[int, str]:
    """(stamp [ns], frame_id) of a serialized message whose first field is a std_msgs/Header
    (any stamped message: nav_msgs/Path, PoseStamped, ...); the rest is not read.

    Raises:
        MessageError: not little-endian CDR, or too short for a header.
    """
    try:
        _check_header(data)
        stamp, frame, _ = _stamp_frame(data, _HDR)
    except struct.error as exc:
        raise MessageError(f"truncated header ({len(data)} bytes): {exc}") from None
    return stamp, frame


def decode_float64(data: bytes, *, what: str = "Float64") -> float:
    """Decode a serialized std_msgs/Float64: one float64."""

    def read(data: bytes) -> float:
        return float(_doubles(data, _HDR, 1)[0][0])

    return _decoding(what, read, data)


def decode_clock(data: bytes, *, what: str = "clock") -> int:
    """Decode a serialized rosgraph_msgs/Clock: builtin_interfaces/Time clock; [ns]."""

    def read(data: bytes) -> int:
        sec, nanosec = _STAMP.unpack_from(data, _HDR)
        return stamp_ns(sec, nanosec)

    return _decoding(what, read, data)


def decode_joint_state(data: bytes, *, names: bool = True,
                       what: str = "joint_states") -> JointStateData:
    """Decode a serialized sensor_msgs/JointState: Header, string[] name, float64[] position,
    velocity, effort (arrays copied; ``names=False`` skips the names, which a state reader
    does not need: ``name`` is then empty). ``what`` names the message in errors."""

    def read(data: bytes) -> JointStateData:
        stamp, _, at = _stamp_frame(data, _HDR)
        count, at = _count(data, at, 5, "names")
        found = []
        if names:
            for _ in range(count):
                text, at = _string(data, at)
                found.append(text)
        else:  # skip them: lengths only
            unpack = _U32.unpack_from
            for _ in range(count):
                at += -(at - _HDR) % 4
                at += 4 + unpack(data, at)[0]
        position, at = _sequence(data, at)
        velocity, at = _sequence(data, at)
        effort, at = _sequence(data, at)
        return JointStateData(stamp, tuple(found), position, velocity, effort)

    return _decoding(what, read, data)


def decode_pose(data: bytes, *, what: str = "head_pose") -> PoseData:
    """Decode a serialized geometry_msgs/PoseStamped: Header, position (x, y, z), orientation
    (x, y, z, w), float64."""

    def read(data: bytes) -> PoseData:
        pose, _ = _pose_stamped(data, _HDR)
        return pose

    return _decoding(what, read, data)


def _pose_stamped(data: bytes, at: int) -> tuple[PoseData, int]:
    stamp, frame, at = _stamp_frame(data, at)
    values, at = _doubles(data, at, 7)
    return PoseData(stamp, frame, values[:3], values[3:]), at


def decode_twist(data: bytes, *, what: str = "head_twist") -> TwistData:
    """Decode a serialized geometry_msgs/TwistStamped: Header, linear (x, y, z), angular
    (x, y, z), float64."""

    def read(data: bytes) -> TwistData:
        stamp, frame, at = _stamp_frame(data, _HDR)
        values, _ = _doubles(data, at, 6)
        return TwistData(stamp, frame, values[:3], values[3:])

    return _decoding(what, read, data)


def decode_vector(data: bytes, *, what: str = "Vector3Stamped") -> VectorData:
    """Decode a serialized geometry_msgs/Vector3Stamped: Header, vector (x, y, z), float64."""

    def read(data: bytes) -> VectorData:
        stamp, frame, at = _stamp_frame(data, _HDR)
        values, _ = _doubles(data, at, 3)
        return VectorData(stamp, frame, values)

    return _decoding(what, read, data)


def decode_float64_array(data: bytes, *, what: str = "Float64MultiArray") -> ArrayData:
    """Decode a serialized std_msgs/Float64MultiArray: layout (MultiArrayDimension[] dim, each
    string label, uint32 size, uint32 stride; uint32 data_offset), float64[] data."""

    def read(data: bytes) -> ArrayData:
        count, at = _count(data, _HDR, 12, "dimensions")
        dims = []
        for _ in range(count):
            label, at = _string(data, at)
            at = _aligned(at, 4)
            size, stride = _U32X2.unpack_from(data, at)
            dims.append(DimensionData(label, size, stride))
            at += 8
        at = _aligned(at, 4)
        data_offset = _U32.unpack_from(data, at)[0]
        values, _ = _sequence(data, at + 4)
        return ArrayData(tuple(dims), data_offset, values)

    return _decoding(what, read, data)


def decode_path(data: bytes, *, what: str = "Path") -> PathData:
    """Decode a serialized nav_msgs/Path: Header, geometry_msgs/PoseStamped[] poses (each a
    Header and 7 float64, :func:`decode_pose`)."""

    def read(data: bytes) -> PathData:
        stamp, frame, at = _stamp_frame(data, _HDR)
        count, at = _count(data, at, 64, "poses")
        poses = []
        for _ in range(count):
            pose, at = _pose_stamped(data, at)
            poses.append(pose)
        return PathData(stamp, frame, tuple(poses))

    return _decoding(what, read, data)


def decode_diagnostics(data: bytes, *, what: str = "DiagnosticArray") -> DiagnosticsData:
    """Decode a serialized diagnostic_msgs/DiagnosticArray: Header, DiagnosticStatus[] status,
    each byte level, string name, message, hardware_id, KeyValue[] values (string key,
    value)."""

    def read(data: bytes) -> DiagnosticsData:
        stamp, frame, at = _stamp_frame(data, _HDR)
        count, at = _count(data, at, 20, "statuses")
        statuses = []
        for _ in range(count):
            level = _BYTE.unpack_from(data, at)[0]
            name, at = _string(data, at + 1)
            message, at = _string(data, at)
            hardware_id, at = _string(data, at)
            n_values, at = _count(data, at, 10, "key/value pairs")
            values = []
            for _ in range(n_values):
                key, at = _string(data, at)
                value, at = _string(data, at)
                values.append(KeyValueData(key, value))
            statuses.append(StatusData(level, name, message, hardware_id, tuple(values)))
        return DiagnosticsData(stamp, frame, tuple(statuses))

    return _decoding(what, read, data)


def decode_state_part(key: str, data: bytes):
    """One of the simulator's three state messages, by ``key`` of
    :class:`snake_msgs_py.sync.StateAssembler` ("joints" without names, "pose", "twist")."""
    if key == "joints":
        return decode_joint_state(data, names=False)
    if key == "pose":
        return decode_pose(data)
    if key == "twist":
        return decode_twist(data)
    raise KeyError(key)


# ------------------------------------------------------------------------------ to arrays


def state_from_decoded(joints: JointStateData, pose: PoseData, twist: TwistData,
                       n_links: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot state (theta, r, r_dot) from the three decoded state messages
    (:func:`snake_msgs_py.fields.state_from_parts`)."""
    return state_from_parts(joints.position, pose.position, pose.orientation, twist.linear,
                            n_links)


def torques_from_decoded(command: JointStateData, names: Sequence[str]) -> np.ndarray:
    """Torques (n-1,) [N m] of a decoded joint command in the order of ``names``
    (:func:`snake_msgs_py.fields.torques_by_name`, as ``conversions.command_torques``)."""
    return torques_by_name(command.name, command.effort, names)


def values_from_decoded(array: ArrayData) -> np.ndarray:
    """The data of a decoded Float64MultiArray (as ``labelled_array_values`` of
    test/msg_builders.py reads a message object)."""
    return array.data


def wheel_slip_from_decoded(array: ArrayData) -> tuple[np.ndarray, np.ndarray]:
    """``(lateral_velocity_mps (n,), sliding (n,) bool)`` of a decoded ``wheel_slip``
    (:func:`snake_msgs_py.fields.wheel_slip_split`, as ``wheel_slip_values`` of
    test/msg_builders.py)."""
    return wheel_slip_split(array.data)


def path_points_from_decoded(path: PathData, *, world_frame: str = FRAME_ODOM) -> np.ndarray:
    """(k, 2) points [m] of a decoded goal path (:func:`snake_msgs_py.fields.path_points_from`,
    as ``conversions.path_points``), in the robot's ``world_frame``."""
    return path_points_from(path.frame_id, [p.frame_id for p in path.poses],
                            [p.position[:2] for p in path.poses], world_frame=world_frame)


def goal_from_bytes(data: bytes, *,
                    world_frame: str = FRAME_ODOM) -> tuple[int, int, np.ndarray]:
    """``(stamp [ns], number of poses, (k, 2) points [m])`` of a serialized goal
    (nav_msgs/Path), checked as every goal is (:func:`path_points_from_decoded`) against the
    robot's ``world_frame`` (``snake_msgs_py.names.frames(namespace).world``).

    Raises:
        MessageError: not a Path, or not a usable goal (the message says why).
    """
    path = decode_path(data, what="goal_path")
    return path.stamp_ns, len(path.poses), path_points_from_decoded(path, world_frame=world_frame)


def diagnostic_values_from_decoded(status: StatusData) -> dict[str, str]:
    """The key/value pairs of a decoded diagnostic status as a dict (last key wins, as
    ``diagnostic_values`` of test/msg_builders.py)."""
    return key_value_dict(status.values)
