"""snake_msgs_py.cdr against rclpy: what the encoders write, rclpy reads as the same message,
and what rclpy writes, the decoders read back; damaged bytes raise MessageError."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import msg_builders as mb  # noqa: E402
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
    assert deserialize_message(raw, JointState) == mb.command_msg(5_000_000, names, tau)
    back = cdr.decode_joint_state(raw)
    assert back.position.size == 0 and back.velocity.size == 0
    np.testing.assert_array_equal(cx.command_torques(back, names), tau)


def test_any_command_from_rclpy_decodes_like_the_message():
    """Names out of order, other frames, empty arrays: the decoded command gives the same
    torques (or the same error) as the message object."""
    names = _names(5)
    msg = mb.command_msg(7, names[::-1], np.arange(5.0))
    msg.header.frame_id = "some_frame"
    msg.position = [1.0, 2.0]
    back = cdr.decode_joint_state(serialize_message(msg))
    np.testing.assert_array_equal(cx.command_torques(back, names), cx.command_torques(msg, names))
    bad = mb.command_msg(7, names[:4], np.zeros(4))
    with pytest.raises(cx.MessageError, match="4 joints, expected 5"):
        cx.command_torques(cdr.decode_joint_state(serialize_message(bad)), names)


def test_pose_twist_vector_float_encoders_match_the_builders():
    for t in STAMPS:
        x, y, yaw = RNG.normal(size=3)
        assert deserialize_message(cdr.PoseEncoder().encode(t, x, y, yaw),
                                   PoseStamped) == mb.pose_msg(t, x, y, yaw)
        assert deserialize_message(cdr.TwistEncoder().encode(t, x, y, yaw),
                                   TwistStamped) == mb.twist_msg(t, x, y, yaw)
        assert deserialize_message(cdr.VectorEncoder().encode(t, x, y),
                                   Vector3Stamped) == mb.vector_msg(t, x, y)
        assert deserialize_message(cdr.Float64Encoder().encode(x), Float64).data == x
        pose = cdr.decode_pose(serialize_message(mb.pose_msg(t, x, y, yaw)))
        assert pose.stamp_ns == t and pose.frame_id == "odom"
        assert tuple(pose.position) == (x, y, 0.0)
        twist = cdr.decode_twist(serialize_message(mb.twist_msg(t, x, y, yaw)))
        assert tuple(twist.linear) == (x, y, 0.0) and tuple(twist.angular) == (0.0, 0.0, yaw)


def test_state_from_decoded_equals_state_from_messages():
    names = _names(9)
    phi, phid, tau = RNG.normal(size=(3, 9))
    js = cx.joint_state_msg(3, names, phi, phid, tau)
    pose = mb.pose_msg(3, 0.4, -1.2, 2.9)
    twist = mb.twist_msg(3, 0.1, 0.2, -0.3)
    want = mb.state_from_messages(js, pose, twist, 10)
    got = cdr.state_from_decoded(
        *(cdr.decode_state_part(k, serialize_message(m))
          for k, m in (("joints", js), ("pose", pose), ("twist", twist))), 10)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)


def test_a_state_whose_orientation_is_not_a_unit_quaternion_is_refused():
    names = _names(3)
    js = serialize_message(cx.joint_state_msg(3, names, *RNG.normal(size=(3, 3))))
    twist = serialize_message(mb.twist_msg(3, 0.1, 0.2, -0.3))
    for q, ok in (((0.0, 0.0, 0.0, 0.0), False), ((0.0, 0.0, 0.6, 0.8), True),
                  ((0.0, 0.0, 0.6, 0.8 * (1 + 5e-4)), True), ((0.0, 0.0, 1.2, 1.6), False),
                  ((0.0, 0.0, 0.0, np.nan), False)):
        pose = mb.pose_msg(3, 0.4, -1.2, 0.0)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = q
        parts = [cdr.decode_state_part(k, d)
                 for k, d in (("joints", js), ("pose", serialize_message(pose)), ("twist", twist))]
        if ok:
            theta = cdr.state_from_decoded(*parts, 4)[0]
            assert theta[0] == pytest.approx(2 * np.arctan2(0.6, 0.8), abs=1e-3)
        else:
            with pytest.raises(cx.MessageError, match="unit quaternion"):
                cdr.state_from_decoded(*parts, 4)
            msg = deserialize_message(serialize_message(pose), PoseStamped)
            with pytest.raises(cx.MessageError, match="unit quaternion"):
                mb.state_from_messages(cx.joint_state_msg(3, names, *RNG.normal(size=(3, 3))),
                                       msg, mb.twist_msg(3, 0.1, 0.2, -0.3), 4)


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
    back_v, back_s = mb.wheel_slip_values(msg)
    np.testing.assert_array_equal(back_v, v)
    assert back_s.tolist() == [False, True, False]
    with pytest.raises(cx.MessageError, match="as many sliding flags"):
        cx.fill_wheel_slip(Float64MultiArray(), v, [True])
    with pytest.raises(cx.MessageError, match="2 x n"):
        mb.wheel_slip_values(Float64MultiArray(data=[1.0, 2.0, 3.0]))


# ------------------------------------------------------------------ the report's other types


def _same(a, b) -> bool:
    """Equality of decoded tuples holding arrays."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def _text(rng, longest=9) -> str:
    """A random string of 0 .. longest characters (odd lengths move the alignment)."""
    alphabet = "abcxyz_/0123456789é"
    return "".join(rng.choice(list(alphabet), size=int(rng.integers(0, longest + 1))))


def _stamp(rng) -> tuple[int, int]:
    sec = int(rng.integers(0, 2**31))
    return sec, int(rng.integers(0, 1_000_000_000))


def _random_array(rng):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=_text(rng), size=int(rng.integers(0, 2**32)),
                                          stride=int(rng.integers(0, 2**32)))
                      for _ in range(int(rng.integers(0, 4)))]
    msg.layout.data_offset = int(rng.integers(0, 2**32))
    msg.data = rng.normal(size=int(rng.integers(0, 10))).tolist()
    return msg


def _random_vector(rng):
    msg = Vector3Stamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = _stamp(rng)
    msg.header.frame_id = _text(rng)
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in rng.normal(size=3))
    return msg


def _random_path(rng):
    from nav_msgs.msg import Path

    msg = Path()
    msg.header.stamp.sec, msg.header.stamp.nanosec = _stamp(rng)
    msg.header.frame_id = _text(rng)
    for _ in range(int(rng.integers(0, 6))):
        pose = PoseStamped()
        pose.header.stamp.sec, pose.header.stamp.nanosec = _stamp(rng)
        pose.header.frame_id = _text(rng)
        p, q = pose.pose.position, pose.pose.orientation
        p.x, p.y, p.z, q.x, q.y, q.z, q.w = (float(v) for v in rng.normal(size=7))
        msg.poses.append(pose)
    return msg


def _random_diagnostics(rng):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    msg = DiagnosticArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = _stamp(rng)
    msg.header.frame_id = _text(rng)
    for _ in range(int(rng.integers(0, 4))):
        st = DiagnosticStatus(level=bytes([int(rng.integers(0, 4))]), name=_text(rng),
                              message=_text(rng), hardware_id=_text(rng))
        st.values = [KeyValue(key=_text(rng), value=_text(rng))
                     for _ in range(int(rng.integers(0, 4)))]
        msg.status.append(st)
    return msg


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _expected(msg):
    """What the decoder of ``msg``'s type must give, built from the message object."""
    from snake_msgs_py import cdr_decode as cd

    kind = type(msg).__name__
    if kind == "Float64MultiArray":
        return cd.ArrayData(tuple(cd.DimensionData(d.label, d.size, d.stride)
                                  for d in msg.layout.dim),
                            msg.layout.data_offset, np.array(msg.data, dtype=float))
    if kind == "Vector3Stamped":
        v = msg.vector
        return cd.VectorData(_ns(msg.header.stamp), msg.header.frame_id, np.array([v.x, v.y, v.z]))
    if kind == "Path":
        poses = tuple(cd.PoseData(_ns(p.header.stamp), p.header.frame_id,
                                  np.array([p.pose.position.x, p.pose.position.y,
                                            p.pose.position.z]),
                                  np.array([p.pose.orientation.x, p.pose.orientation.y,
                                            p.pose.orientation.z, p.pose.orientation.w]))
                      for p in msg.poses)
        return cd.PathData(_ns(msg.header.stamp), msg.header.frame_id, poses)
    statuses = tuple(cd.StatusData(msg_level[0], st.name, st.message, st.hardware_id,
                                   tuple(cd.KeyValueData(kv.key, kv.value) for kv in st.values))
                     for st in msg.status for msg_level in [st.level])
    return cd.DiagnosticsData(_ns(msg.header.stamp), msg.header.frame_id, statuses)


def _decoders():
    from snake_msgs_py import cdr_decode as cd

    return [(cd.decode_float64_array, _random_array), (cd.decode_vector, _random_vector),
            (cd.decode_path, _random_path), (cd.decode_diagnostics, _random_diagnostics)]


@pytest.mark.parametrize("which", range(4))
def test_report_type_decoders_read_rclpys_bytes_of_random_messages(which):
    decode, make = _decoders()[which]
    rng = np.random.default_rng(1000 + which)
    for _ in range(150):
        msg = make(rng)
        got = decode(serialize_message(msg))
        assert _same(got, _expected(msg)), (got, msg)


def test_empty_sequences_and_strings_decode():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from nav_msgs.msg import Path
    from std_msgs.msg import Float64MultiArray

    from snake_msgs_py import cdr_decode as cd

    array = cd.decode_float64_array(serialize_message(Float64MultiArray()))
    assert array.dim == () and array.data_offset == 0 and array.data.size == 0
    assert cd.decode_path(serialize_message(Path())) == (0, "", ())
    diag = cd.decode_diagnostics(serialize_message(DiagnosticArray(status=[DiagnosticStatus()])))
    assert diag == (0, "", (cd.StatusData(0, "", "", "", ()),))


def _first_complete_length(decode, raw: bytes) -> int:
    """Every prefix shorter than the returned length raises MessageError; every longer one
    (the rest is rclpy's padding) decodes to what the whole message decodes to."""
    full = decode(raw)
    first = None
    for cut in range(len(raw)):
        try:
            got = decode(raw[:cut])
        except cx.MessageError:
            assert first is None, f"a {cut}-byte prefix fails after a {first}-byte one decoded"
            continue
        assert _same(got, full), cut
        first = cut if first is None else first
    return len(raw) if first is None else first


@pytest.mark.parametrize("which", range(4))
def test_every_truncation_of_the_report_types_is_a_message_error(which):
    decode, make = _decoders()[which]
    rng = np.random.default_rng(2000 + which)
    for _ in range(25):
        raw = serialize_message(make(rng))
        assert _first_complete_length(decode, raw) >= len(raw) - 8  # at most rclpy's padding


def test_every_truncation_of_the_state_types_is_a_message_error():
    names = _names(4)
    for msg, decode in ((cx.joint_state_msg(9, names, *RNG.normal(size=(3, 4))),
                         cdr.decode_joint_state),
                        (mb.command_msg(9, names[::-1], RNG.normal(size=4)),
                         cdr.decode_joint_state),
                        (mb.pose_msg(9, 1.0, 2.0, 0.3), cdr.decode_pose),
                        (mb.twist_msg(9, 1.0, 2.0, 0.3), cdr.decode_twist)):
        raw = serialize_message(msg)
        assert _first_complete_length(decode, raw) >= len(raw) - 8


@pytest.mark.parametrize("which", range(4))
def test_damaged_bytes_give_a_message_error_or_a_value_never_another_exception(which):
    decode, make = _decoders()[which]
    rng = np.random.default_rng(3000 + which)
    for _ in range(300):
        raw = bytearray(serialize_message(make(rng)))
        for at in rng.integers(4, len(raw), size=int(rng.integers(1, 4))):
            raw[at] = int(rng.integers(0, 256))
        try:
            decode(bytes(raw))
        except cx.MessageError:
            pass
    for size in range(0, 80):
        junk = cdr.CDR_LE_HEADER + rng.integers(0, 256, size, dtype=np.uint8).tobytes()
        try:
            decode(junk)
        except cx.MessageError:
            pass
    with pytest.raises(cx.MessageError, match="little-endian"):
        decode(b"\x00\x00\x00\x00" + bytes(64))


def test_huge_counts_are_refused_before_any_loop():
    from snake_msgs_py import cdr_decode as cd

    raw = bytearray(serialize_message(cx.path_msg(1, [[0.0, 0.0], [1.0, 1.0]])))
    raw[24:28] = (2**32 - 1).to_bytes(4, "little")  # the pose count after "odom\0" + padding
    with pytest.raises(cx.MessageError, match="poses .* cannot fit"):
        cd.decode_path(bytes(raw))


# ------------------------------------------------------------------ decoded = message objects


def _both(fn_msg, fn_decoded, msg, decode, *args):
    """The object-based and the bytes-based function give the same value or the same error."""
    try:
        want = fn_msg(msg, *args)
    except cx.MessageError as exc:
        with pytest.raises(cx.MessageError) as got:
            fn_decoded(decode(serialize_message(msg)), *args)
        assert str(got.value) == str(exc)
        return None
    got = fn_decoded(decode(serialize_message(msg)), *args)
    assert _same(got, want)
    return got


def _path(points, frame="odom", pose_frame=None):
    msg = cx.path_msg(5, points)
    msg.header.frame_id = frame
    if pose_frame is not None:
        for p in msg.poses:
            p.header.frame_id = pose_frame
    return msg


@pytest.mark.parametrize("msg", [
    _path([[0.0, 0.0], [1.0, 0.5], [2.0, -1.0]]),
    _path([[0.0, 0.0], [1.0, 0.5]], pose_frame=""),
    _path([[0.0, 0.0], [1.0, 0.5]], frame="map"),
    _path([[0.0, 0.0]]),
    _path([]),
    _path([[0.0, 0.0], [1.0, 0.5]], pose_frame="base_link"),
    _path([[0.0, 0.0], [float("nan"), 0.5]]),
    _path([[1.0, 1.0], [1.0, 1.0]]),
])
def test_path_points_of_bytes_equal_those_of_the_message(msg):
    from snake_msgs_py import cdr_decode as cd

    _both(cx.path_points, cd.path_points_from_decoded, msg, cd.decode_path)


@pytest.mark.parametrize("names, effort", [
    (_names(5), [1.0, 2.0, 3.0, 4.0, 5.0]),
    (_names(5)[::-1], [1.0, 2.0, 3.0, 4.0, 5.0]),
    (_names(4), [1.0, 2.0, 3.0, 4.0]),
    (_names(5), [1.0, 2.0]),
    (_names(4) + ["joint_1"], [1.0] * 5),
    (_names(4) + ["wheel"], [1.0] * 5),
    (_names(5), [1.0, float("inf"), 0.0, 0.0, 0.0]),
])
def test_command_torques_of_bytes_equal_those_of_the_message(names, effort):
    from snake_msgs_py import cdr_decode as cd

    msg = mb.command_msg(3, names, np.array(effort))
    _both(cx.command_torques, cd.torques_from_decoded, msg, cdr.decode_joint_state, _names(5))


@pytest.mark.parametrize("values", [[], [0.1], [0.1, 0.0], [0.1, -0.2, 1.0, 0.0], [1.0] * 7])
def test_arrays_and_wheel_slip_of_bytes_equal_those_of_the_message(values):
    from std_msgs.msg import Float64MultiArray

    from snake_msgs_py import cdr_decode as cd

    msg = Float64MultiArray(data=values)
    _both(mb.labelled_array_values, cd.values_from_decoded, msg, cd.decode_float64_array)
    _both(mb.wheel_slip_values, cd.wheel_slip_from_decoded, msg, cd.decode_float64_array)


def test_diagnostic_values_of_bytes_equal_those_of_the_message():
    from snake_msgs_py import cdr_decode as cd

    rng = np.random.default_rng(4)
    for _ in range(50):
        msg = _random_diagnostics(rng)
        decoded = cd.decode_diagnostics(serialize_message(msg))
        for st, got in zip(msg.status, decoded.status, strict=True):
            assert cd.diagnostic_values_from_decoded(got) == mb.diagnostic_values(st)
    msg = cx.diagnostics_msg(cx.time_msg(7), "sim", "snake_sim", "warn", "x",
                             {"slip_steps": 3, "slip_steps ": 4, "a": "b"})
    decoded = cd.decode_diagnostics(serialize_message(msg))
    assert decoded.status[0].level == 1 and decoded.stamp_ns == 7
    assert cd.diagnostic_values_from_decoded(decoded.status[0]) == {
        "slip_steps": "3", "slip_steps ": "4", "a": "b"}


def test_vector_of_bytes_carries_the_alpha_m_stamp():
    from snake_msgs_py import cdr_decode as cd

    raw = cdr.VectorEncoder().encode(1_234_567_891, 0.5, -0.25)
    got = cd.decode_vector(raw)
    assert (got.stamp_ns, got.frame_id) == (1_234_567_891, "odom")
    assert tuple(got.vector) == (0.5, -0.25, 0.0)


def test_float64_and_clock_decoders_read_rclpys_bytes():
    """The scalars the Foxglove scene takes (sigma2, the clock) from rclpy's bytes; every
    shorter prefix is a MessageError."""
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    from snake_msgs_py import cdr_decode as cd

    rng = np.random.default_rng(3001)
    for value in [0.0, -0.0, 1e-300, -2.5, np.inf, *rng.normal(size=20) * 1e3]:
        raw = serialize_message(Float64(data=float(value)))
        got = cd.decode_float64(raw)
        assert got == value and np.signbit(got) == np.signbit(value)
        for cut in range(len(raw)):
            with pytest.raises(cx.MessageError, match="Float64"):
                cd.decode_float64(raw[:cut])
    for t_ns in STAMPS:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        raw = serialize_message(Clock(clock=Time(sec=sec, nanosec=nsec)))
        assert cd.decode_clock(raw) == t_ns
        for cut in range(len(raw)):
            with pytest.raises(cx.MessageError, match="clock"):
                cd.decode_clock(raw[:cut])


def test_goal_from_bytes_gives_the_stamp_the_pose_count_and_the_checked_points():
    from snake_msgs_py import cdr_decode as cd

    points = [[0.0, 0.0], [1.0, 0.5], [3.0, -0.25]]
    msg = cx.path_msg(123_456_789_012, points)
    stamp, count, got = cd.goal_from_bytes(serialize_message(msg))
    assert (stamp, count) == (123_456_789_012, 3)
    np.testing.assert_array_equal(got, cx.path_points(msg))
    msg.header.frame_id = "map"
    with pytest.raises(cx.MessageError) as from_bytes:
        cd.goal_from_bytes(serialize_message(msg))
    with pytest.raises(cx.MessageError) as from_object:
        cx.path_points(msg)
    assert str(from_object.value) in str(from_bytes.value)
