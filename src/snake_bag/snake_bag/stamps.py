"""Header stamps of a bag's messages and what they say about loss: periods, expected counts, gaps.

A message whose type begins with a ``std_msgs/Header`` (``JointState``, ``PoseStamped``, ...)
or with a ``builtin_interfaces/Time`` (``rosgraph_msgs/Clock``) carries its stamp at a fixed
place: after the 4-byte CDR encapsulation header, an int32 ``sec`` and a uint32 ``nanosec``
(:data:`STAMP_OFFSET`; the encoders of :mod:`snake_msgs_py.cdr` write it there). Reading it
needs 8 bytes of the message, no decoding, so the stamps of a large bag are read at the speed
of chunk decompression.

For a regular stream of period T (one message per control period, say) with stamps
``s_0 < s_1 < ... < s_m`` (each stamp counted once: the simulator re-publishes a state it is
waiting on with the same stamp)::

    expected = round((s_m - s_0) / T) + 1
    a gap    = a step s_{k+1} - s_k > 1.5 T; it misses round((s_{k+1} - s_k) / T) - 1 messages

T comes from the bag's ``custom_data`` when the writer stored it (:func:`metadata_period_ns`),
else it is the median of the positive stamp steps (:func:`infer_period_ns`), which a few gaps
do not move. Topics that are not regular streams get no expectation: event topics
(:data:`EVENT_BASENAMES`: a goal, its acknowledgments, logs, parameter events, published when
something happens, so the step between two stamps is no period), the other irregular topics
(:data:`IRREGULAR_BASENAMES`: markers, diagnostics, the recorder's progress), and stamps too
uneven around their median.

No rclpy here (the bag library imports no ROS), so the suite's topic names are spelled out
below; test_bag.py checks them against :mod:`snake_msgs_py.conventions`.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = [
    "GAP_FACTOR",
    "IRREGULAR_BASENAMES",
    "STAMP_OFFSET",
    "STATE_BASENAMES",
    "CONTROL_BASENAMES",
    "EVENT_BASENAMES",
    "EVENTS",
    "basename",
    "header_stamp_ns",
    "infer_period_ns",
    "metadata_period_ns",
    "stamp_first",
    "stream_summary",
]

#: Offset of ``header.stamp`` (or of a leading ``builtin_interfaces/Time``) in the CDR bytes.
STAMP_OFFSET = 4
#: A step between stamps larger than this many periods is a gap.
GAP_FACTOR = 1.5
#: The simulator's state topics (conventions.TOPIC_JOINT_STATES, _HEAD_POSE, _HEAD_TWIST).
STATE_BASENAMES = ("joint_states", "head_pose", "head_twist")
#: Topics stamped once per control period with the state they belong to: the states, the
#: controller's commands (stamped with the state answered) and the manipulability node's alpha_m.
CONTROL_BASENAMES = STATE_BASENAMES + ("joint_commands", "alpha_m")
#: Event topics: published when something happens (a goal, the acknowledgments of a goal, a
#: log line, a parameter change, a latched description), never periodically. Their stamps
#: (a goal's stamp is the wall clock of the one who sent it) have no period: no expected count.
EVENT_BASENAMES = ("goal_path", "goal_accepted", "rosout", "parameter_events", "tf_static",
                   "robot_description")
#: Topics that are stamped but not a regular stream: no expected count. The events, and
#: streams whose stamps are not their own times (markers, diagnostics, and record_progress:
#: the newest state written, reported at a wall-clock period).
IRREGULAR_BASENAMES = EVENT_BASENAMES + ("markers", "diagnostics", "record_progress")
#: ``no_expectation`` of an event topic.
EVENTS = "events (published when something happens, not periodically)"
#: A stream is regular when at least this share of its positive steps lie within
#: ``_REGULAR_TOLERANCE`` of the period (a gap is one step; jitter of wall stamps is small).
_REGULAR_SHARE = 0.5
_REGULAR_TOLERANCE = 0.25
_STAMP_LE = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")
_STAMP_FIELD_TYPES = ("std_msgs/Header", "Header", "std_msgs/msg/Header",
                      "builtin_interfaces/Time", "builtin_interfaces/msg/Time")


def basename(topic: str) -> str:
    """The last name of a topic (``/snake1/joint_states`` -> ``joint_states``)."""
    return topic.rstrip("/").rsplit("/", 1)[-1]


def stamp_first(definition: str) -> bool:
    """True if a ros2msg definition's first field is a Header or a builtin_interfaces/Time.

    ``definition``: the schema text (the type's ``.msg``, then its dependencies after a line
    of ``=``); only the first field of the top-level type counts. Constants and comments are
    skipped.
    """
    for line in definition.splitlines():
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        if text.startswith("==="):
            return False
        parts = text.split()
        if len(parts) >= 2 and ("=" in parts[1] or (len(parts) > 2 and parts[2][0] == "=")):
            continue  # a constant: TYPE NAME=VALUE
        return parts[0] in _STAMP_FIELD_TYPES
    return False


def header_stamp_ns(data: bytes | bytearray | memoryview) -> int | None:
    """The stamp [ns] of a Header-first (or Time-first) CDR message; None if too short.

    The encapsulation header's second byte says the byte order (1: little endian, 0: big).
    """
    if len(data) < STAMP_OFFSET + 8:
        return None
    unpack = _STAMP_LE if data[1] & 1 else _STAMP_BE
    sec, nanosec = unpack.unpack_from(data, STAMP_OFFSET)
    return sec * 1_000_000_000 + nanosec


def metadata_period_ns(custom_data: Mapping[str, Any], topic: str) -> tuple[int, str] | None:
    """(period [ns], custom_data key) of ``topic`` when the bag's writer stored it; else None.

    Keys, as strings of seconds: ``period_s:<topic>`` (that topic), ``control_period_s`` (the
    topics of :data:`CONTROL_BASENAMES`), ``clock_period_s`` (``/clock``, also a robot's
    ``/snake1/clock`` remapped into its namespace). A value that is not a positive finite
    number is ignored.
    """
    keys = [f"period_s:{topic}"]
    if basename(topic) in CONTROL_BASENAMES:
        keys.append("control_period_s")
    if basename(topic) == "clock":
        keys.append("clock_period_s")
    for key in keys:
        try:
            value = float(custom_data[key])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(value) and value > 0.0:
            return int(round(value * 1e9)), key
    return None


def infer_period_ns(stamps_ns: np.ndarray) -> int | None:
    """Median of the positive steps of sorted stamps [ns]; None with fewer than 2 stamps."""
    steps = np.diff(np.asarray(stamps_ns, dtype=np.int64))
    steps = steps[steps > 0]
    if steps.size == 0:
        return None
    return int(np.median(steps))


def _regular(steps: np.ndarray, period_ns: int) -> bool:
    if steps.size == 0:
        return False
    near = np.abs(steps - period_ns) <= _REGULAR_TOLERANCE * period_ns
    return bool(np.count_nonzero(near) >= _REGULAR_SHARE * steps.size)


def stream_summary(topic: str, stamps_ns: Any, *, stamped: bool,
                   custom_data: Mapping[str, Any]) -> dict[str, Any]:
    """Expected count and gaps of one topic from its stamps (module docstring).

    Args:
        topic: the topic name (its base name decides whether it is a regular stream).
        stamps_ns: the header stamps of its messages [ns], any order, repeats allowed.
        stamped: the type carries a stamp (:func:`stamp_first`).
        custom_data: the bag's custom_data (periods the writer stored).

    Returns a dict with ``stamped``, ``distinct_stamps``, ``first_stamp_ns``,
    ``last_stamp_ns``, ``period_ns``, ``period_source`` (a custom_data key, or ``"stamps"``
    for the median step), ``expected_count``, ``missing_count`` and ``gaps`` (a list of
    ``{"start_ns", "end_ns", "missing"}``: the stamps present on either side of the hole and
    how many messages it misses). Without an expectation (not stamped, an event topic
    (``no_expectation`` is :data:`EVENTS`), not a regular stream, fewer than 2 stamps)
    ``period_*``, ``expected_count``, ``missing_count`` and ``gaps`` are None and
    ``no_expectation`` says why; otherwise ``no_expectation`` is None.
    """
    out: dict[str, Any] = {
        "stamped": stamped, "distinct_stamps": None, "first_stamp_ns": None,
        "last_stamp_ns": None, "period_ns": None, "period_source": None,
        "expected_count": None, "missing_count": None, "gaps": None, "no_expectation": None,
    }
    if not stamped:
        out["no_expectation"] = "no header stamp"
        return out
    unique = np.unique(np.asarray(stamps_ns, dtype=np.int64))
    out["distinct_stamps"] = int(unique.size)
    if unique.size:
        out["first_stamp_ns"] = int(unique[0])
        out["last_stamp_ns"] = int(unique[-1])
    if basename(topic) in EVENT_BASENAMES:
        out["no_expectation"] = EVENTS
        return out
    if basename(topic) in IRREGULAR_BASENAMES:
        out["no_expectation"] = "not a regular stream"
        return out
    if unique.size < 2:
        out["no_expectation"] = "fewer than 2 stamps"
        return out
    steps = np.diff(unique)
    known = metadata_period_ns(custom_data, topic)
    if known is not None:
        period, source = known
    else:
        period, source = infer_period_ns(unique), "stamps"
        if not _regular(steps, period):
            out["no_expectation"] = "stamp steps too uneven for a period"
            return out
    out["period_ns"] = period
    out["period_source"] = source
    out["expected_count"] = int(round((unique[-1] - unique[0]) / period)) + 1
    at = np.flatnonzero(steps > GAP_FACTOR * period)
    gaps = [
        {"start_ns": int(unique[k]), "end_ns": int(unique[k + 1]),
         "missing": max(1, int(round(steps[k] / period)) - 1)}
        for k in at
    ]
    out["gaps"] = gaps
    out["missing_count"] = sum(g["missing"] for g in gaps)
    return out
