"""The rules for reading the suite's messages, over plain fields (no ROS import).

Each function takes the fields of a message as Python values or arrays and gives what the
suite uses, or raises :class:`MessageError` with a one-line reason. The same function serves
both ways of holding a message: :mod:`snake_msgs_py.conversions` passes the fields of rclpy
message objects, :mod:`snake_msgs_py.cdr_decode` those decoded from CDR bytes, so the two
cannot disagree about what a usable message is.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from snake_msgs_py.names import FRAME_ODOM

__all__ = [
    "QUATERNION_NORM_TOL",
    "MessageError",
    "NS_PER_S",
    "stamp_parts",
    "stamp_ns",
    "float_values",
    "torques_by_name",
    "WHEEL_SLIP_LABELS",
    "wheel_slip_split",
    "check_goal_ack",
    "path_points_from",
    "key_value_dict",
    "state_from_parts",
]


#: Largest accepted deviation of a head orientation quaternion's norm from 1 (float32
#: rounding of a normalized quaternion is about 1e-7).
QUATERNION_NORM_TOL = 1e-3


class MessageError(ValueError):
    """A received message cannot be used; the text says why."""


#: Labels of the two dimensions of a ``wheel_slip`` message (2 x n Float64MultiArray).
WHEEL_SLIP_LABELS = ("lateral_velocity_mps|sliding", "wheel")


def check_goal_ack(stamp_ns, node_name) -> None:
    """The rule of a goal acknowledgment (``goal_accepted``): the goal's stamp, an integer in
    [0, 2^63) ns, and the fully qualified (absolute) name of the node that took it.

    Raises:
        ValueError: either is not so (the text names it).
    """
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, (int, np.integer)) \
            or not 0 <= int(stamp_ns) < 2**63:
        raise ValueError(f"goal acknowledgment stamp must be an integer >= 0 [ns], "
                         f"got {stamp_ns!r}")
    if not isinstance(node_name, str) or not node_name.startswith("/"):
        raise ValueError(f"goal acknowledgment node name must be fully qualified "
                         f"(/namespace/name), got {node_name!r}")


#: Nanoseconds per second.
NS_PER_S = 1_000_000_000


def stamp_parts(t_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of builtin_interfaces/Time (int32, uint32) for integer
    nanoseconds ``t_ns``; every stamp the suite writes goes through here."""
    t_ns = int(t_ns)
    return t_ns // NS_PER_S, t_ns % NS_PER_S


def stamp_ns(sec: int, nanosec: int) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (the inverse of :func:`stamp_parts`)."""
    return int(sec) * NS_PER_S + int(nanosec)


def float_values(data) -> np.ndarray:
    """A float64 array field (``data`` of a Float64MultiArray, ``effort`` of a JointState) as
    an array, any length, unchecked."""
    return np.asarray(data, dtype=np.float64)


def torques_by_name(command_names: Sequence[str], effort, names: Sequence[str]) -> np.ndarray:
    """Torques (n-1,) [N m] of a joint command (``name`` and ``effort`` of a JointState), in
    the order of ``names``.

    The command must name every joint exactly once (any order) and carry one finite effort per
    name.
    """
    n = len(names)
    if len(effort) == n and list(command_names) == list(names):  # the usual order
        tau = np.array(effort, dtype=np.float64)
        if not np.isfinite(tau).all():
            raise MessageError("command effort holds NaN or inf")
        return tau
    if len(effort) != len(command_names):
        raise MessageError(f"command has {len(command_names)} names but {len(effort)} efforts")
    if len(command_names) != n:
        raise MessageError(f"command has {len(command_names)} joints, expected {n}")
    index = {name: i for i, name in enumerate(command_names)}
    if len(index) != n or set(index) != set(names):
        unknown = sorted(set(command_names) - set(names))
        raise MessageError(f"command joint names do not match: unknown {unknown[:5]}")
    tau = np.array([effort[index[name]] for name in names], dtype=np.float64)
    if not np.isfinite(tau).all():
        raise MessageError("command effort holds NaN or inf")
    return tau


def wheel_slip_split(data) -> tuple[np.ndarray, np.ndarray]:
    """``(lateral_velocity_mps (n,), sliding (n,) bool)`` of the ``data`` of a ``wheel_slip``
    message (2 x n: the velocities, then 1.0 for a sliding wheel, 0.0 for one that sticks).

    Raises:
        MessageError: not a 2 x n array.
    """
    values = np.asarray(data, dtype=np.float64)
    if values.size % 2 or values.size == 0:
        raise MessageError(f"wheel_slip must hold 2 x n values, got {values.size}")
    n = values.size // 2
    return values[:n].copy(), values[n:] != 0.0


def path_points_from(frame_id: str, pose_frames: Sequence[str], points_xy_m, *,
                     world_frame: str = FRAME_ODOM) -> np.ndarray:
    """(k, 2) points [m] of a goal path (nav_msgs/Path: its frame, the frame of each pose, the
    (x, y) of each pose), k >= 2, in the robot's world frame (``world_frame``:
    ``snake_msgs_py.names.frames(namespace).world``, odom), finite, not all equal."""
    if frame_id != world_frame:
        raise MessageError(f"goal path frame is {frame_id!r}, expected {world_frame!r}")
    if len(pose_frames) < 2:
        raise MessageError(f"goal path has {len(pose_frames)} poses, needs at least 2")
    for frame in pose_frames:
        if frame not in ("", world_frame):
            raise MessageError(f"goal path pose frame is {frame!r}, expected {world_frame!r}")
    pts = np.array(points_xy_m, dtype=float).reshape(len(pose_frames), 2)
    if not np.isfinite(pts).all():
        i = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
        raise MessageError(f"goal path holds NaN or inf coordinates: pose {i} is "
                           f"{pts[i].tolist()}")
    if np.max(np.linalg.norm(pts - pts[0], axis=1)) <= 1e-9:
        raise MessageError(f"goal path points are all the same: {len(pts)} poses at "
                           f"{pts[0].tolist()} (a zero-length path has no direction)")
    return pts


def key_value_dict(pairs: Iterable[tuple[str, str]]) -> dict[str, str]:
    """The (key, value) pairs of a diagnostic status as a dict (last key wins)."""
    return dict(pairs)


def state_from_parts(phi_rad, head_xy_m, quaternion_xyzw, r_dot_mps,
                     n_links: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot state (theta (n,), r (2,), r_dot (2,)) from the joint angles phi (n-1,), the head
    point, the head orientation as a quaternion (x, y, z, w) and the head velocity.

    theta_1 is the yaw of the quaternion, theta_{j+1} = theta_j + phi_j.

    Raises:
        MessageError: phi has not n-1 entries, anything is NaN/inf, or the quaternion is not a
            unit one (|q| off 1 by more than :data:`QUATERNION_NORM_TOL`: a zero quaternion,
            the default of an unset orientation, has no heading).
    """
    if len(phi_rad) != n_links - 1:
        raise MessageError(f"joint_states has {len(phi_rad)} positions, expected {n_links - 1}")
    phi = np.asarray(phi_rad, dtype=np.float64)
    qx, qy, qz, qw = (float(v) for v in quaternion_xyzw)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOL:  # NaN fails too
        raise MessageError(f"head_pose orientation is not a unit quaternion: |q| = {norm:.6g}")
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    r = np.array([float(head_xy_m[0]), float(head_xy_m[1])])
    r_dot = np.array([float(r_dot_mps[0]), float(r_dot_mps[1])])
    theta = yaw + np.concatenate(([0.0], np.cumsum(phi)))
    if not (np.isfinite(theta).all() and np.isfinite(r).all() and np.isfinite(r_dot).all()):
        raise MessageError("state messages hold NaN or inf")
    return theta, r, r_dot
