"""Conversions between suite messages and numpy arrays, with validation.

Functions that read a message raise :class:`MessageError` with a one-line
reason when the message is unusable (wrong length or names, NaN/inf, wrong
frame); nodes catch it, count the rejection, log it throttled and carry on.
The rules themselves are :mod:`snake_msgs_py.fields` (functions over plain fields), which
the readers of CDR bytes (:mod:`snake_msgs_py.cdr_decode`) apply too.

The nodes publish CDR bytes (:mod:`snake_msgs_py.cdr`); the message builders left here
(``*_msg``, ``fill_*``) are those the benchmarks use (bench/), also the messages the byte
encoders are checked against (test_cdr.py, test_cdr_encode.py). Builders and readers that only
tests use are in test/msg_builders.py.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension

from snake_msgs_py.fields import (
    WHEEL_SLIP_LABELS,
    MessageError,
    check_goal_ack,
    path_points_from,
    stamp_ns,
    stamp_parts,
    torques_by_name,
)
from snake_msgs_py.names import FRAME_ODOM

__all__ = [
    "MessageError",
    "message_class",
    "time_msg",
    "time_ns",
    "fill_labelled_array",
    "joint_state_msg",
    "command_torques",
    "fill_wheel_slip",
    "path_msg",
    "path_points",
    "goal_ack_msg",
    "goal_ack",
    "DIAGNOSTIC_LEVELS",
    "diagnostics_msg",
]


#: ``pkg/msg/Type`` or ``pkg/Type``: a ROS package name and a message name.
_TYPE_NAME = re.compile(r"^([a-z][a-z0-9_]*)/(?:msg/)?([A-Z][A-Za-z0-9]*)$")


def message_class(type_name: str) -> type:
    """The Python class of a ROS message type (``pkg/msg/Type`` or ``pkg/Type``).

    Raises:
        MessageError: malformed name, or the message package is not installed.
    """
    match = _TYPE_NAME.match(type_name) if isinstance(type_name, str) else None
    if match is None:
        raise MessageError(f"message type {type_name!r} is not of the form pkg/msg/Type or "
                           "pkg/Type")
    pkg, name = match.groups()
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise MessageError(
            f"message type {type_name!r}: Python package {pkg!r} with message {name!r} is not "
            "installed") from None


def time_msg(t_ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds."""
    sec, nanosec = stamp_parts(t_ns)
    return Time(sec=sec, nanosec=nanosec)


def time_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time."""
    return stamp_ns(stamp.sec, stamp.nanosec)


def _float_array(values) -> np.ndarray:
    """Values as a float64 array: an array field takes it without a per-element Python loop."""
    return np.asarray(values, dtype=np.float64)


def joint_state_msg(t_ns: int, names: Sequence[str], position, velocity, effort) -> JointState:
    """sensor_msgs/JointState with the joint angles phi [rad], rates [rad/s] and torques [N m]."""
    msg = JointState()
    msg.name = list(names)
    msg.header.stamp = time_msg(t_ns)
    msg.position = _float_array(position)
    msg.velocity = _float_array(velocity)
    msg.effort = _float_array(effort)
    return msg


def command_torques(msg: JointState, names: Sequence[str]) -> np.ndarray:
    """Torques (n-1,) [N m] of a joint command, in the order of ``names``
    (:func:`snake_msgs_py.fields.torques_by_name` of its ``name`` and ``effort``).

    ``msg`` is a JointState or anything with ``name`` and ``effort`` (a decoded
    :class:`snake_msgs_py.cdr_decode.JointStateData`). The command must name every joint
    exactly once (any order) and carry one finite effort per name.
    """
    return torques_by_name(msg.name, msg.effort, names)


# The fill_* functions write into a message allocated once and reused every period (rclpy
# serializes in publish(), so the object may be reused at once).


def fill_labelled_array(msg: Float64MultiArray, values, label: str) -> Float64MultiArray:
    """Write values into a Float64MultiArray with one labelled dimension (size = stride =
    len); the layout is rewritten only when the length or label changes."""
    data = _float_array(values)
    dims = msg.layout.dim
    size = int(data.size)
    if len(dims) != 1 or dims[0].size != size or dims[0].label != label:
        msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=size)]
        msg.layout.data_offset = 0
    msg.data = data
    return msg


def fill_wheel_slip(msg: Float64MultiArray, lateral_velocity_mps, sliding) -> Float64MultiArray:
    """A ``wheel_slip`` message: a 2 x n Float64MultiArray, row 0 the lateral velocity of each
    wheel [m/s], row 1 whether it slides (1.0) or sticks (0.0); dimensions labelled
    ``WHEEL_SLIP_LABELS``. The layout is rewritten only when n changes."""
    v = _float_array(lateral_velocity_mps)
    s = np.asarray(sliding, dtype=np.float64).ravel()
    n = int(v.size)
    if s.size != n:
        raise MessageError(f"wheel_slip needs as many sliding flags as velocities, got "
                           f"{s.size} and {n}")
    dims = msg.layout.dim
    if len(dims) != 2 or dims[1].size != n:
        msg.layout.dim = [MultiArrayDimension(label=WHEEL_SLIP_LABELS[0], size=2, stride=2 * n),
                          MultiArrayDimension(label=WHEEL_SLIP_LABELS[1], size=n, stride=n)]
        msg.layout.data_offset = 0
    msg.data = np.concatenate((v, s))
    return msg


def path_msg(t_ns: int, points_xy_m) -> Path:
    """nav_msgs/Path in frame odom through the given (k, 2) points [m]."""
    pts = np.asarray(points_xy_m, dtype=np.float64)
    msg = Path()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = FRAME_ODOM
    for x, y in pts:
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x = float(x)
        pose.pose.position.y = float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def path_points(msg: Path, *, world_frame: str = FRAME_ODOM) -> np.ndarray:
    """(k, 2) points [m] of a goal path, k >= 2, in the robot's ``world_frame`` (odom),
    finite, not all equal (:func:`snake_msgs_py.fields.path_points_from`)."""
    return path_points_from(msg.header.frame_id, [p.header.frame_id for p in msg.poses],
                            [(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                            world_frame=world_frame)


def goal_ack_msg(stamp_ns: int, node_name: str) -> Header:
    """The acknowledgment of an accepted goal (topic ``goal_accepted``): a std_msgs/Header with
    stamp = the goal's ``header.stamp`` [ns] and frame_id = ``node_name``, the fully qualified
    name of the node that took it (``Node.get_fully_qualified_name()``, e.g. ``/controller``).

    Raises:
        ValueError: a stamp that is not an integer in [0, 2^63) ns, or a name that is not
            absolute.
    """
    check_goal_ack(stamp_ns, node_name)
    return Header(stamp=time_msg(stamp_ns), frame_id=node_name)


def goal_ack(msg: Header) -> tuple[int, str]:
    """(goal stamp [ns], fully qualified node name) of a goal acknowledgment."""
    return time_ns(msg.stamp), msg.frame_id


#: Levels of :func:`diagnostics_msg`, by name.
DIAGNOSTIC_LEVELS = {
    "ok": DiagnosticStatus.OK,
    "warn": DiagnosticStatus.WARN,
    "error": DiagnosticStatus.ERROR,
}


def diagnostics_msg(stamp: Time, name: str, hardware_id: str, level: str, message: str,
                    values: Mapping[str, object]) -> DiagnosticArray:
    """diagnostic_msgs/DiagnosticArray holding one status.

    ``level`` is "ok", "warn" or "error"; ``values`` become key/value pairs in their
    order, each value as ``str(value)``. Every node of the suite reports through this.
    """
    status = DiagnosticStatus(level=DIAGNOSTIC_LEVELS[level], name=name,
                              hardware_id=hardware_id, message=message)
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


