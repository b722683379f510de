"""The byte encoders of labelled arrays, diagnostics, goal acknowledgments and paths write
exactly what rclpy's serialize_message writes for the message the object builders make.

Exactly, except in the alignment padding: rclpy (Fast CDR) skips the padding bytes without
writing them, so there its buffer holds whatever the memory held (seen: ``66 61 73 74``);
the encoders write zeros. :func:`_same_bytes` allows a difference only there."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

import msg_builders as mb  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from snake_msgs_py import cdr  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402
from snake_msgs_py.cdr_decode import decode_path  # noqa: E402


def _same_bytes(ours: bytes, theirs: bytes) -> bool:
    """Equal length and header, and equal bytes but in runs that could be alignment padding:
    where ours differ they are zero, and the run (continued through our zeros) ends on a
    4-byte boundary of the payload within 7 bytes. With ``deserialize_message`` giving the
    same message (every value checked) this leaves only the padding free."""
    if len(ours) != len(theirs) or ours[:4] != theirs[:4]:
        return False
    i = 4
    while i < len(ours):
        if ours[i] == theirs[i]:
            i += 1
            continue
        start = i
        while i < len(ours) and ours[i] != theirs[i]:
            if ours[i]:
                return False
            i += 1
        while i < len(ours) and (i - 4) % 4 and ours[i] == 0:
            i += 1
        if (i - 4) % 4 or i - start > 7:
            return False
    return True


def _check(ours: bytes, msg) -> None:
    """``ours`` is the serialization of ``msg``: same bytes (but padding), same message."""
    theirs = serialize_message(msg)
    assert _same_bytes(ours, theirs), (ours.hex(), theirs.hex())
    assert deserialize_message(ours, type(msg)) == msg


_ALPHABET = list("abcxyz_/0123456789é: .")


def _text(rng, longest=11) -> str:
    """0 .. longest characters: empty and odd lengths move the alignment of what follows."""
    return "".join(rng.choice(_ALPHABET, size=int(rng.integers(0, longest + 1))))


def _stamp_ns(rng) -> int:
    return int(rng.integers(0, 2**31)) * 1_000_000_000 + int(rng.integers(0, 1_000_000_000))


@pytest.mark.parametrize("n", range(1, 31))
def test_labelled_array_encoder_is_serialize_message_of_the_builder(n):
    rng = np.random.default_rng(n)
    label = _text(rng)
    enc = cdr.LabelledArrayEncoder.labelled(label, n)
    for _ in range(3):  # rewritten in place: each encoding is the current values only
        values = rng.normal(size=n)
        _check(enc.encode(values), mb.labelled_array_msg(values, label))


@pytest.mark.parametrize("n", range(1, 31))
def test_wheel_slip_encoder_is_serialize_message_of_the_builder(n):
    from std_msgs.msg import Float64MultiArray

    rng = np.random.default_rng(100 + n)
    enc = cdr.WheelSlipEncoder(n)
    for _ in range(3):
        v, s = rng.normal(size=n), rng.random(n) < 0.5
        _check(enc.encode(v, s), cx.fill_wheel_slip(Float64MultiArray(), v, s))


def test_array_encoders_refuse_other_lengths_and_return_independent_bytes():
    enc = cdr.LabelledArrayEncoder.labelled("wheel", 3)
    a = enc.encode([1.0, 2.0, 3.0])
    b = enc.encode([4.0, 5.0, 6.0])
    assert a != b
    _check(a, mb.labelled_array_msg([1.0, 2.0, 3.0], "wheel"))
    with pytest.raises(cx.MessageError, match="holds 3 values, got 2"):
        enc.encode([1.0, 2.0])
    slip = cdr.WheelSlipEncoder(3)
    with pytest.raises(cx.MessageError, match="as many sliding flags"):
        slip.encode([0.1, 0.2, 0.3], [True])
    with pytest.raises(cx.MessageError, match="holds 3 wheels"):
        slip.encode([0.1, 0.2], [True, False])


def test_multidimensional_layout_matches_rclpy():
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    enc = cdr.LabelledArrayEncoder((("row", 2), ("col", 3), ("", 1)))
    values = np.arange(6.0)
    msg = Float64MultiArray(data=values.tolist())
    msg.layout.dim = [MultiArrayDimension(label="row", size=2, stride=6),
                      MultiArrayDimension(label="col", size=3, stride=3),
                      MultiArrayDimension(label="", size=1, stride=1)]
    _check(enc.encode(values), msg)
    # no data at all (not a message of the suite): rclpy's serialized length counts the
    # 8-byte alignment of the float64 elements there are none of, so its bytes run 4 past
    # the end of the message; the message itself is the same
    empty = cdr.LabelledArrayEncoder(()).encode([])
    theirs = serialize_message(Float64MultiArray())
    assert len(theirs) == len(empty) + 4 and _same_bytes(empty, theirs[:len(empty)])
    assert deserialize_message(empty, Float64MultiArray) == Float64MultiArray()


def _random_values(rng) -> dict:
    kinds = (lambda: int(rng.integers(-10**6, 10**6)), lambda: float(rng.normal()),
             lambda: _text(rng), lambda: bool(rng.integers(0, 2)))
    return {_text(rng) or f"k{i}": kinds[int(rng.integers(0, 4))]()
            for i in range(int(rng.integers(0, 30)))}


@pytest.mark.parametrize("seed", range(30))
def test_diagnostics_bytes_is_serialize_message_of_diagnostics_msg(seed):
    rng = np.random.default_rng(1000 + seed)
    t_ns = _stamp_ns(rng)
    args = (_text(rng), _text(rng), ("ok", "warn", "error")[seed % 3], _text(rng, 40),
            _random_values(rng))
    _check(cdr.diagnostics_bytes(t_ns, *args), cx.diagnostics_msg(cx.time_msg(t_ns), *args))


def test_diagnostics_of_empty_strings_and_no_values_and_unknown_level():
    _check(cdr.diagnostics_bytes(0, "", "", "ok", "", {}),
           cx.diagnostics_msg(cx.time_msg(0), "", "", "ok", "", {}))
    with pytest.raises(KeyError):
        cdr.diagnostics_bytes(0, "a", "b", "fine", "", {})


@pytest.mark.parametrize("seed", range(30))
def test_goal_ack_and_header_bytes_match_rclpy(seed):
    from std_msgs.msg import Header

    rng = np.random.default_rng(2000 + seed)
    t_ns, name = _stamp_ns(rng), "/" + _text(rng)
    _check(cdr.goal_ack_bytes(t_ns, name), cx.goal_ack_msg(t_ns, name))
    frame = _text(rng)
    _check(cdr.header_bytes(t_ns, frame), Header(stamp=cx.time_msg(t_ns), frame_id=frame))


def test_padding_tolerance_allows_only_padding():
    a = bytes(cdr.LabelledArrayEncoder.labelled("ab", 1).encode([1.5]))
    garbage = bytearray(a)
    garbage[32:36] = b"fast"  # the padding before the float64 data
    assert _same_bytes(a, bytes(garbage))
    for j in (8, 12, 16, 42):  # a length, a label byte, a size, the value
        changed = bytearray(a)
        changed[j] ^= 1
        assert not _same_bytes(a, bytes(changed)), j


@pytest.mark.parametrize("stamp, name, match", [
    (-1, "/controller", "stamp must be an integer >= 0"),
    (1.5, "/controller", "stamp must be an integer >= 0"),
    (True, "/controller", "stamp must be an integer >= 0"),
    (0, "controller", "must be fully qualified"),
])
def test_goal_ack_bytes_rejects_what_goal_ack_msg_rejects(stamp, name, match):
    with pytest.raises(ValueError, match=match):
        cdr.goal_ack_bytes(stamp, name)


@pytest.mark.parametrize("k", range(0, 31))
def test_path_bytes_is_serialize_message_of_path_msg(k):
    rng = np.random.default_rng(3000 + k)
    t_ns = _stamp_ns(rng)
    pts = rng.normal(size=(k, 2)) * 10.0
    _check(cdr.path_bytes(t_ns, pts), cx.path_msg(t_ns, pts))
    back = decode_path(cdr.path_bytes(t_ns, pts))  # and the decoder reads it back
    assert back.stamp_ns == t_ns and back.frame_id == "odom" and len(back.poses) == k
    np.testing.assert_array_equal(np.reshape([p.position[:2] for p in back.poses], (k, 2)), pts)


def test_clock_encoder_matches_rclpy():
    from rosgraph_msgs.msg import Clock

    rng = np.random.default_rng(4000)
    enc = cdr.ClockEncoder()
    for t_ns in [0, 1, 999_999_999, 2**31 * 1_000_000_000 - 1,
                 *(_stamp_ns(rng) for _ in range(20))]:
        _check(enc.encode(t_ns), Clock(clock=cx.time_msg(t_ns)))
