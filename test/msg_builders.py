"""Message builders and readers that only the tests use (the nodes publish and read CDR bytes,
:mod:`snake_msgs_py.cdr`): message objects to publish, to write into bags and to check the
byte encoders and decoders against. The builders the benchmarks share stay in
:mod:`snake_msgs_py.conversions`."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from snake_msgs_py.conversions import fill_labelled_array, time_msg
from snake_msgs_py.fields import float_values, key_value_dict, state_from_parts, wheel_slip_split
from snake_msgs_py.names import FRAME_ODOM

__all__ = [
    "command_msg",
    "pose_msg",
    "twist_msg",
    "vector_msg",
    "labelled_array_msg",
    "labelled_array_values",
    "wheel_slip_values",
    "state_from_messages",
    "diagnostic_values",
]


def command_msg(state_stamp_ns: int, names: Sequence[str], tau_Nm) -> JointState:
    """Joint torque command: names + effort; stamp = stamp of the state it was computed from."""
    msg = JointState()
    msg.name = list(names)
    msg.header.stamp = time_msg(state_stamp_ns)
    msg.effort = np.asarray(tau_Nm, dtype=np.float64)
    return msg


def pose_msg(t_ns: int, x_m: float, y_m: float, yaw_rad: float) -> PoseStamped:
    """geometry_msgs/PoseStamped in frame odom: head point and heading theta_1."""
    msg = PoseStamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = FRAME_ODOM
    msg.pose.position.x = float(x_m)
    msg.pose.position.y = float(y_m)
    msg.pose.orientation.z = math.sin(0.5 * yaw_rad)
    msg.pose.orientation.w = math.cos(0.5 * yaw_rad)
    return msg


def twist_msg(t_ns: int, vx_mps: float, vy_mps: float, yaw_rate_radps: float) -> TwistStamped:
    """geometry_msgs/TwistStamped in frame odom: head velocity r_dot and theta_1_dot."""
    msg = TwistStamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = FRAME_ODOM
    msg.twist.linear.x = float(vx_mps)
    msg.twist.linear.y = float(vy_mps)
    msg.twist.angular.z = float(yaw_rate_radps)
    return msg


def vector_msg(t_ns: int, x: float, y: float, z: float = 0.0) -> Vector3Stamped:
    """geometry_msgs/Vector3Stamped in frame odom."""
    msg = Vector3Stamped()
    msg.header.stamp = time_msg(t_ns)
    msg.header.frame_id = FRAME_ODOM
    msg.vector.x = float(x)
    msg.vector.y = float(y)
    msg.vector.z = float(z)
    return msg


def labelled_array_msg(values, label: str) -> Float64MultiArray:
    """std_msgs/Float64MultiArray with one labelled dimension (size = stride = len)."""
    return fill_labelled_array(Float64MultiArray(), values, label)


def labelled_array_values(msg: Float64MultiArray) -> np.ndarray:
    """The data of a one-dimensional Float64MultiArray as an array."""
    return float_values(msg.data)


def wheel_slip_values(msg: Float64MultiArray) -> tuple[np.ndarray, np.ndarray]:
    """``(lateral_velocity_mps (n,), sliding (n,) bool)`` of a ``wheel_slip`` message
    (:func:`snake_msgs_py.fields.wheel_slip_split`; MessageError: not a 2 x n array)."""
    return wheel_slip_split(msg.data)


def state_from_messages(
    joints: JointState, pose: PoseStamped, twist: TwistStamped, n_links: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot state (theta (n,), r (2,), r_dot (2,)) from the three sim state messages
    (:func:`snake_msgs_py.fields.state_from_parts` of their fields)."""
    q = pose.pose.orientation
    return state_from_parts(joints.position, (pose.pose.position.x, pose.pose.position.y),
                            (q.x, q.y, q.z, q.w), (twist.twist.linear.x, twist.twist.linear.y),
                            n_links)


def diagnostic_values(status) -> dict[str, str]:
    """The key/value pairs of one diagnostic_msgs/DiagnosticStatus as a dict (last key wins)."""
    return key_value_dict((kv.key, kv.value) for kv in status.values)
