"""The per-period messages as serialized CDR bytes: written in place, read without objects.

At 1 kHz the cost of a message in rclpy is mostly Python objects: publishing a
``sensor_msgs/JointState`` converts the message object into C and serializes it, and a
subscription builds a new message object (a ``PoseStamped`` is six nested objects) for every
sample. The loop's own messages have a fixed layout for a given robot (the joint names, the
frame ``odom`` and the array lengths never change), so:

* the encoders hold one serialized message (a template made once) and write the stamp and the
  numpy values into it at fixed offsets; ``Publisher.publish`` takes the bytes as they are;
* the encoders of the other published messages (labelled arrays, diagnostics, goal
  acknowledgments, paths: :mod:`snake_msgs_py.cdr_encode`) are re-exported here too;
* the decoders (:mod:`snake_msgs_py.cdr_decode`, re-exported here) read a raw subscription's
  or a bag's bytes with ``struct`` and ``numpy.frombuffer`` and check every length against
  the buffer (a short or inconsistent message raises
  :class:`snake_msgs_py.fields.MessageError`, like any unusable message).

The format is what rclpy's ``serialize_message`` writes (test_cdr.py compares byte for byte
and decodes rclpy's own bytes): a 4-byte encapsulation header ``00 01 00 00`` (plain CDR,
little endian), then the fields in order, each primitive aligned to its size counted from the
end of the header; a string is a uint32 length (with the terminating NUL) and its bytes; a
sequence a uint32 count and its elements.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np

from snake_msgs_py.cdr_decode import (
    CDR_LE_HEADER,
    JointStateData,
    PoseData,
    TwistData,
    decode_header,
    decode_joint_state,
    decode_pose,
    decode_state_part,
    decode_twist,
    state_from_decoded,
)
from snake_msgs_py.cdr_encode import (
    DIAGNOSTIC_LEVEL_BYTES,
    LabelledArrayEncoder,
    Layout,
    WheelSlipEncoder,
    diagnostics_bytes,
    goal_ack_bytes,
    header_bytes,
    path_bytes,
)
from snake_msgs_py.fields import MessageError, stamp_parts
from snake_msgs_py.names import FRAME_ODOM, Frames, frames

#: The frames of a robot in the root namespace (odom, head).
ROOT_FRAMES = frames()

__all__ = [
    "CDR_LE_HEADER",
    "JointStateEncoder",
    "PoseEncoder",
    "TwistEncoder",
    "VectorEncoder",
    "Float64Encoder",
    "ClockEncoder",
    "TransformEncoder",
    "ROOT_FRAMES",
    "head_transform_encoder",
    "tf_from_head_pose",
    "LabelledArrayEncoder",
    "WheelSlipEncoder",
    "DIAGNOSTIC_LEVEL_BYTES",
    "diagnostics_bytes",
    "header_bytes",
    "goal_ack_bytes",
    "path_bytes",
    "JointStateData",
    "PoseData",
    "TwistData",
    "decode_header",
    "decode_joint_state",
    "decode_pose",
    "decode_twist",
    "decode_state_part",
    "state_from_decoded",
]

_HDR = len(CDR_LE_HEADER)
_STAMP = struct.Struct("<iI")


class _Encoder:
    """A serialized message with a stamp and float64 fields written in place."""

    __slots__ = ("_buf", "_stamp_at")

    def _write_stamp(self, t_ns: int) -> None:
        _STAMP.pack_into(self._buf, self._stamp_at, *stamp_parts(t_ns))

    def view(self, at: int, count: int) -> np.ndarray:
        return np.frombuffer(self._buf, dtype="<f8", count=count, offset=at)

    def bytes(self) -> bytes:
        """The serialized message as it is now."""
        return bytes(self._buf)


class JointStateEncoder(_Encoder):
    """sensor_msgs/JointState with fixed ``names`` (frame ''): ``encode`` writes stamp and
    values. With ``command=True`` only ``effort`` is carried (a joint command)."""

    __slots__ = ("_position", "_velocity", "_effort", "_n")

    def __init__(self, names: Sequence[str], *, command: bool = False) -> None:
        n = len(names)
        lay = Layout()
        stamp = lay.stamp()
        lay.string("")
        lay.u32(n)
        for name in names:
            lay.string(name)
        pos = lay.double_sequence(0 if command else n)
        vel = lay.double_sequence(0 if command else n)
        eff = lay.double_sequence(n)
        self._buf = lay.message()
        self._stamp_at = _HDR + stamp
        self._n = n
        self._position = None if command else self.view(_HDR + pos, n)
        self._velocity = None if command else self.view(_HDR + vel, n)
        self._effort = self.view(_HDR + eff, n)

    def encode(self, t_ns: int, position, velocity, effort) -> bytes:
        """A state: phi [rad], phi_dot [rad/s], tau [N m], each of length len(names)."""
        self._write_stamp(t_ns)
        self._position[:] = position
        self._velocity[:] = velocity
        self._effort[:] = effort
        return bytes(self._buf)

    def encode_command(self, state_stamp_ns: int, tau_Nm) -> bytes:
        """A command (``command=True``): the answered state's stamp and the torques [N m]."""
        self._write_stamp(state_stamp_ns)
        self._effort[:] = tau_Nm
        return bytes(self._buf)


class PoseEncoder(_Encoder):
    """geometry_msgs/PoseStamped in ``frame_id`` (the robot's world frame, default odom):
    head point and heading (yaw about z)."""

    __slots__ = ("_values",)

    def __init__(self, frame_id: str = FRAME_ODOM) -> None:
        lay = Layout()
        stamp = lay.stamp()
        lay.string(frame_id)
        at = lay.doubles(7)  # position x y z, orientation x y z w
        self._buf = lay.message()
        self._stamp_at = _HDR + stamp
        self._values = self.view(_HDR + at, 7)

    def encode(self, t_ns: int, x_m: float, y_m: float, yaw_rad: float) -> bytes:
        self._write_stamp(t_ns)
        v = self._values
        v[0] = x_m
        v[1] = y_m
        v[5] = math.sin(0.5 * yaw_rad)
        v[6] = math.cos(0.5 * yaw_rad)
        return bytes(self._buf)


class TwistEncoder(_Encoder):
    """geometry_msgs/TwistStamped in ``frame_id`` (default odom): head velocity and yaw rate."""

    __slots__ = ("_values",)

    def __init__(self, frame_id: str = FRAME_ODOM) -> None:
        lay = Layout()
        stamp = lay.stamp()
        lay.string(frame_id)
        at = lay.doubles(6)  # linear x y z, angular x y z
        self._buf = lay.message()
        self._stamp_at = _HDR + stamp
        self._values = self.view(_HDR + at, 6)

    def encode(self, t_ns: int, vx_mps: float, vy_mps: float, yaw_rate_radps: float) -> bytes:
        self._write_stamp(t_ns)
        v = self._values
        v[0] = vx_mps
        v[1] = vy_mps
        v[5] = yaw_rate_radps
        return bytes(self._buf)


class VectorEncoder(_Encoder):
    """geometry_msgs/Vector3Stamped in ``frame_id`` (default odom)."""

    __slots__ = ("_values",)

    def __init__(self, frame_id: str = FRAME_ODOM) -> None:
        lay = Layout()
        stamp = lay.stamp()
        lay.string(frame_id)
        at = lay.doubles(3)
        self._buf = lay.message()
        self._stamp_at = _HDR + stamp
        self._values = self.view(_HDR + at, 3)

    def encode(self, t_ns: int, x: float, y: float, z: float = 0.0) -> bytes:
        self._write_stamp(t_ns)
        v = self._values
        v[0] = x
        v[1] = y
        v[2] = z
        return bytes(self._buf)


class Float64Encoder(_Encoder):
    """std_msgs/Float64 (no stamp)."""

    __slots__ = ("_values",)

    def __init__(self) -> None:
        lay = Layout()
        at = lay.doubles(1)
        self._buf = lay.message()
        self._stamp_at = -1
        self._values = self.view(_HDR + at, 1)

    def encode(self, value: float) -> bytes:
        self._values[0] = value
        return bytes(self._buf)


class ClockEncoder(_Encoder):
    """rosgraph_msgs/Clock: one builtin_interfaces/Time ``clock`` (int32 sec, uint32 nanosec)."""

    __slots__ = ()

    def __init__(self) -> None:
        lay = Layout()
        stamp = lay.stamp()
        self._buf = lay.message()
        self._stamp_at = _HDR + stamp

    def encode(self, t_ns: int) -> bytes:
        self._write_stamp(t_ns)
        return bytes(self._buf)


class TransformEncoder(_Encoder):
    """tf2_msgs/msg/TFMessage with fixed frames: one geometry_msgs/TransformStamped per
    ``(parent, child)`` pair of ``frames``, all with the same stamp.

    ``TFMessage`` is ``geometry_msgs/TransformStamped[] transforms``; a TransformStamped is a
    Header (stamp, frame_id = the parent), child_frame_id, then the translation (x, y, z) and
    the rotation (x, y, z, w) as float64 (docs/topics.md, ``/tf``).
    """

    __slots__ = ("_stamps", "_values", "frames")

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        self.frames = tuple((str(parent), str(child)) for parent, child in frames)
        lay = Layout()
        lay.u32(len(frames))
        stamps, values = [], []
        for parent, child in frames:
            stamps.append(_HDR + lay.stamp())
            lay.string(parent)
            lay.string(child)
            values.append(_HDR + lay.doubles(7))
        self._buf = lay.message()
        self._stamp_at = stamps[0] if stamps else _HDR
        self._stamps = tuple(stamps)
        self._values = [self.view(at, 7) for at in values]

    def encode(self, t_ns: int, translations, rotations_xyzw) -> bytes:
        """The message at ``t_ns`` [ns]: translation (k, 3) [m] and rotation (k, 4) (unit
        quaternions x, y, z, w) of each child frame in its parent."""
        t_ns = int(t_ns)
        sec, nsec = stamp_parts(t_ns)
        for at, v, p, q in zip(self._stamps, self._values, translations, rotations_xyzw,
                               strict=True):
            _STAMP.pack_into(self._buf, at, sec, nsec)
            v[:3] = p
            v[3:] = q
        return bytes(self._buf)

    def encode_planar(self, t_ns: int, x_m: float, y_m: float, yaw_rad: float) -> bytes:
        """The message of a one-transform encoder for a planar pose: (x, y, 0) and the yaw
        about z, the same values a :class:`PoseEncoder` writes (``tf_from_head_pose`` of its
        bytes gives these bytes, without decoding them)."""
        sec, nsec = stamp_parts(int(t_ns))
        _STAMP.pack_into(self._buf, self._stamps[0], sec, nsec)
        v = self._values[0]
        v[0] = x_m
        v[1] = y_m
        v[5] = math.sin(0.5 * yaw_rad)
        v[6] = math.cos(0.5 * yaw_rad)
        return bytes(self._buf)


def head_transform_encoder(robot_frames: Frames = ROOT_FRAMES) -> TransformEncoder:
    """The encoder of a robot's ``/tf``: one transform, its world frame -> its head frame
    (``odom`` -> ``head``; ``odom`` -> ``snake1/head`` under ``/snake1``:
    :func:`snake_msgs_py.names.frames`)."""
    return TransformEncoder(((robot_frames.world, robot_frames.head),))


def tf_from_head_pose(data: bytes, encoder: TransformEncoder | None = None) -> bytes:
    """The ``/tf`` message (tf2_msgs/msg/TFMessage) of a serialized ``head_pose``
    (geometry_msgs/PoseStamped in the world frame): the transform world -> head with the
    pose's stamp, position and orientation. ``encoder``: the robot's
    :func:`head_transform_encoder` (default: the root namespace's, odom -> head); the pose
    must be in its parent frame.

    Raises:
        MessageError: the bytes are not a PoseStamped, its frame is not the encoder's parent
            frame, or a value is not finite.
    """
    enc = encoder if encoder is not None else head_transform_encoder()
    world = enc.frames[0][0]
    pose = decode_pose(data)
    if pose.frame_id != world:
        raise MessageError(f"head_pose: frame_id must be {world!r}, got {pose.frame_id!r}")
    if not (np.all(np.isfinite(pose.position)) and np.all(np.isfinite(pose.orientation))):
        raise MessageError("head_pose: position and orientation must be finite")
    return enc.encode(pose.stamp_ns, (pose.position,), (pose.orientation,))
