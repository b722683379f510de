"""snake_msgs_py.cdr against rclpy: what the encoders write, rclpy reads as the same message,
and what rclpy writes, the decoders read back; damaged bytes raise MessageError."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from snake_msgs_py import cdr  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402

RNG = np.random.default_rng(20261216)
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 1234567890123, 2**31 * 1_000_000_000 - 1]


def _names(n):
    return [f"joint_{j}" for j in range(1, n + 1)]


@pytest.mark.parametrize("n", [1, 2, 3, 9, 29, 99])
def test_joint_state_encoder_round_trips_through_rclpy(n):
    names = _names(n)
    enc = cdr.JointStateEncoder(names)
    for t in STAMPS:
        a, b, c = RNG.normal(size=(3, n))
        raw = enc.encode(t, a, b, c)
        reference = cx.joint_state_msg(t, names, a, b, c)
        assert len(raw) == len(serialize_message(reference))
        assert deserialize_message(raw, JointState) == reference
        back = cdr.decode_joint_state(serialize_message(reference))
        assert back.stamp_ns == t and back.name == tuple(names)
        for got, want in ((back.position, a), (back.velocity, b), (back.effort, c)):
            np.testing.assert_array_equal(got, want)
        assert cdr.decode_joint_state(raw, names=False).name == ()


@pytest.mark.parametrize("n", [1, 4, 9])
def test_command_encoder_carries_names_and_effort_only(n):
    names = _names(n)
    tau = RNG.normal(size=n)
    raw = cdr.JointStateEncoder(names, command=True).encode_command(5_000_000, tau)
    assert deserialize_message(raw, JointState) == cx.command_msg(5_000_000, names, tau)
    back = cdr.decode_joint_state(raw)
    assert back.position.size == 0 and back.velocity.size == 0
    np.testing.assert_array_equal(cx.command_torques(back, names), tau)


def test_any_command_from_rclpy_decodes_like_the_message():
    """Names out of order, other frames, empty arrays: the decoded command gives the same
    torques (or the same error) as the message object."""
    names = _names(5)
    msg = cx.command_msg(7, names[::-1], np.arange(5.0))
    msg.header.frame_id = "some_frame"
    msg.position = [1.0, 2.0]
    back = cdr.decode_joint_state(serialize_message(msg))
    np.testing.assert_array_equal(cx.command_torques(back, names), cx.command_torques(msg, names))
    bad = cx.command_msg(7, names[:4], np.zeros(4))
    with pytest.raises(cx.MessageError, match="4 joints, expected 5"):
        cx.command_torques(cdr.decode_joint_state(serialize_message(bad)), names)


def test_pose_twist_vector_float_encoders_match_the_builders():
    for t in STAMPS:
        x, y, yaw = RNG.normal(size=3)
        assert deserialize_message(cdr.PoseEncoder().encode(t, x, y, yaw),
                                   PoseStamped) == cx.pose_msg(t, x, y, yaw)
        assert deserialize_message(cdr.TwistEncoder().encode(t, x, y, yaw),
                                   TwistStamped) == cx.twist_msg(t, x, y, yaw)
        assert deserialize_message(cdr.VectorEncoder().encode(t, x, y),
                                   Vector3Stamped) == cx.vector_msg(t, x, y)
        assert deserialize_message(cdr.Float64Encoder().encode(x), Float64).data == x
        pose = cdr.decode_pose(serialize_message(cx.pose_msg(t, x, y, yaw)))
        assert pose.stamp_ns == t and pose.frame_id == "odom"
        assert tuple(pose.position) == (x, y, 0.0)
        twist = cdr.decode_twist(serialize_message(cx.twist_msg(t, x, y, yaw)))
        assert tuple(twist.linear) == (x, y, 0.0) and tuple(twist.angular) == (0.0, 0.0, yaw)


def test_state_from_decoded_equals_state_from_messages():
    names = _names(9)
    phi, phid, tau = RNG.normal(size=(3, 9))
    js = cx.joint_state_msg(3, names, phi, phid, tau)
    pose = cx.pose_msg(3, 0.4, -1.2, 2.9)
    twist = cx.twist_msg(3, 0.1, 0.2, -0.3)
    want = cx.state_from_messages(js, pose, twist, 10)
    got = cdr.state_from_decoded(
        *(cdr.decode_state_part(k, serialize_message(m))
          for k, m in (("joints", js), ("pose", pose), ("twist", twist))), 10)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)


def test_encoders_reuse_their_buffer_but_return_independent_bytes():
    enc = cdr.JointStateEncoder(_names(3))
    first = enc.encode(1, [1.0, 2.0, 3.0], [0.0] * 3, [0.0] * 3)
    second = enc.encode(2, [4.0, 5.0, 6.0], [0.0] * 3, [0.0] * 3)
    assert list(deserialize_message(first, JointState).position) == [1.0, 2.0, 3.0]
    assert list(deserialize_message(second, JointState).position) == [4.0, 5.0, 6.0]


@pytest.mark.parametrize("cut", [0, 3, 4, 11, 20, 40, -9, -1])
def test_truncated_or_foreign_bytes_raise_message_error(cut):
    raw = cdr.JointStateEncoder(_names(9)).encode(5, np.ones(9), np.ones(9), np.ones(9))
    with pytest.raises(cx.MessageError, match="joint_states"):
        cdr.decode_joint_state(raw[:cut])
    pose = cdr.PoseEncoder().encode(5, 1.0, 2.0, 0.0)
    if 0 <= cut < len(pose) - 1 or cut < 0:
        with pytest.raises(cx.MessageError, match="head_pose"):
            cdr.decode_pose(pose[:cut])


def test_big_endian_or_garbage_is_refused():
    raw = cdr.TwistEncoder().encode(1, 0.0, 0.0, 0.0)
    with pytest.raises(cx.MessageError, match="little-endian"):
        cdr.decode_twist(b"\x00\x00" + raw[2:])
    with pytest.raises(cx.MessageError):
        cdr.decode_joint_state(bytes(RNG.integers(0, 255, 64, dtype=np.uint8)))
    with pytest.raises(KeyError):
        cdr.decode_state_part("clock", raw)


def test_decode_header_reads_the_stamp_and_frame_of_any_stamped_message():
    path = cx.path_msg(3_000_000_017, [[0.0, 0.0], [1.0, 2.0]])
    assert cdr.decode_header(serialize_message(path)) == (3_000_000_017, "odom")
    ack = cx.goal_ack_msg(42, "/snake1/controller")
    assert cdr.decode_header(serialize_message(ack)) == (42, "/snake1/controller")
    with pytest.raises(cx.MessageError, match="truncated header"):
        cdr.decode_header(serialize_message(path)[:14])


@pytest.mark.parametrize("stamp, name, match", [
    (-1, "/controller", "stamp must be an integer >= 0"),
    (1.5, "/controller", "stamp must be an integer >= 0"),
    (0, "controller", "must be fully qualified"),
])
def test_goal_ack_msg_rejects_bad_values_naming_them(stamp, name, match):
    with pytest.raises(ValueError, match=match):
        cx.goal_ack_msg(stamp, name)


def test_wheel_slip_messages_round_trip_and_refuse_odd_shapes():
    from std_msgs.msg import Float64MultiArray

    from snake_msgs_py import conversions as cx

    v = np.array([0.1, -0.2, 0.0])
    msg = cx.fill_wheel_slip(Float64MultiArray(), v, [False, True, False])
    assert [d.label for d in msg.layout.dim] == list(cx.WHEEL_SLIP_LABELS)
    back_v, back_s = cx.wheel_slip_values(msg)
    np.testing.assert_array_equal(back_v, v)
    assert back_s.tolist() == [False, True, False]
    with pytest.raises(cx.MessageError, match="as many sliding flags"):
        cx.fill_wheel_slip(Float64MultiArray(), v, [True])
    with pytest.raises(cx.MessageError, match="2 x n"):
        cx.wheel_slip_values(Float64MultiArray(data=[1.0, 2.0, 3.0]))
