"""Loss is never silent: expected counts and gaps (snake-bag info), bags cut short, and
snake-report refusing gaps and taking the cross-track error from the goal in force.

The bags are written with the suite's own BagWriter from messages encoded by
snake_msgs_py.cdr (stamps on a 10 ms grid with chosen stamps left out), so every expected
count and gap below is known by construction.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

import msg_builders as mb  # noqa: E402
import rclpy  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from test_recorder import ros_side_factory  # noqa: E402, F401 - fixture
from test_report import experiment, write_suite_bag  # noqa: E402, F401 - fixture

from snake_bag import BagWriter, bag_info, format_info, read_bag  # noqa: E402
from snake_bag import stamps as st  # noqa: E402
from snake_bag.msgdefs import full_definition  # noqa: E402
from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402
from snake_msgs_py.cdr import JointStateEncoder, PoseEncoder, TwistEncoder  # noqa: E402
from snake_study.report import ReportError, load_run, main  # noqa: E402
from snake_tools.bag_cli import main as bag_main  # noqa: E402
from snake_tools.recorder import RecorderNode, StopCheck  # noqa: E402

PERIOD_NS = 10_000_000  # 10 ms


def _clock(t_ns: int) -> bytes:
    msg = Clock()
    msg.clock = cx.time_msg(t_ns)
    return serialize_message(msg)


def write_gapped_bag(folder: Path, *, steps: int = 100, skip=(), states_until: int | None = None,
                     custom_data=None, jitter_rng=None) -> Path:
    """/clock every period for ``steps`` periods; the three state topics the same, except
    periods in ``skip`` and from ``states_until`` on; a latched goal and header-less
    side_forces."""
    js, pose, twist = JointStateEncoder(cv.joint_names(3)), PoseEncoder(), TwistEncoder()
    with BagWriter(folder, flush_period_s=None, custom_data=custom_data) as w:
        for name in ("joint_states", "head_pose", "head_twist", "goal_path", "side_forces",
                     "/clock"):
            w.add_topic("/" + name.lstrip("/"), cv.SUITE_TOPICS[name][0])
        w.write("/goal_path", serialize_message(cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]])), 0)
        for k in range(steps):
            t = k * PERIOD_NS
            w.write("/clock", _clock(t), t)
            if k in skip or (states_until is not None and k >= states_until):
                continue
            w.write("/joint_states", js.encode(t, [0.1, 0.2], [0.0, 0.0], [0.0, 0.0]), t)
            w.write("/head_pose", pose.encode(t, 0.01 * k, 0.0, 0.0), t)
            w.write("/head_twist", twist.encode(t, 0.1, 0.0, 0.0), t)
            w.write("/side_forces",
                    serialize_message(mb.labelled_array_msg([0.0, 0.0, 0.0], "wheel")), t)
    return folder


# ------------------------------------------------------------------ stamps (pure)

def test_stamp_is_read_at_offset_4_of_header_first_messages():
    t_ns = 12 * 1_000_000_000 + 345_678_901
    assert st.header_stamp_ns(JointStateEncoder(["joint_1"]).encode(t_ns, [0], [0], [0])) == t_ns
    assert st.header_stamp_ns(PoseEncoder().encode(t_ns, 1.0, 2.0, 0.3)) == t_ns
    assert st.header_stamp_ns(_clock(t_ns)) == t_ns
    assert st.header_stamp_ns(b"\x00\x01\x00\x00\x01") is None  # too short
    assert st.stamp_first(full_definition("sensor_msgs/msg/JointState"))
    assert st.stamp_first(full_definition("rosgraph_msgs/msg/Clock"))
    assert st.stamp_first(full_definition("geometry_msgs/msg/Vector3Stamped"))
    assert not st.stamp_first(full_definition("std_msgs/msg/Float64MultiArray"))
    assert not st.stamp_first(full_definition("std_msgs/msg/Float64"))
    # the bag library spells the suite's names out (no rclpy): they must be the suite's
    assert st.STATE_BASENAMES == (cv.TOPIC_JOINT_STATES, cv.TOPIC_HEAD_POSE,
                                  cv.TOPIC_HEAD_TWIST)
    assert set(st.CONTROL_BASENAMES) - set(st.STATE_BASENAMES) == {
        cv.TOPIC_JOINT_COMMANDS, cv.TOPIC_ALPHA_M}
    assert {cv.TOPIC_GOAL_PATH, cv.TOPIC_MARKERS,
            cv.TOPIC_DIAGNOSTICS.strip("/")} <= set(st.IRREGULAR_BASENAMES)


def test_stream_summary_counts_gaps_and_ignores_repeats(rng):
    grid = np.arange(0, 50) * PERIOD_NS
    kept = np.delete(grid, [10, 11, 12, 30])  # a gap of 3 and a gap of 1
    jittered = np.concatenate([kept, kept[:5]])  # re-published states: repeated stamps
    rng.shuffle(jittered)
    out = st.stream_summary("/joint_states", jittered, stamped=True, custom_data={})
    assert out["period_ns"] == PERIOD_NS and out["period_source"] == "stamps"
    assert out["distinct_stamps"] == 46 and out["expected_count"] == 50
    assert out["missing_count"] == 4
    assert out["gaps"] == [
        {"start_ns": 9 * PERIOD_NS, "end_ns": 13 * PERIOD_NS, "missing": 3},
        {"start_ns": 29 * PERIOD_NS, "end_ns": 31 * PERIOD_NS, "missing": 1},
    ]
    # A period the writer stored wins over the stamps: 5 ms means every other one is missing.
    half = st.stream_summary("/joint_states", grid, stamped=True,
                             custom_data={"control_period_s": "0.005"})
    assert half["period_source"] == "control_period_s" and half["expected_count"] == 99
    assert half["missing_count"] == 49 and len(half["gaps"]) == 49
    for name in ("/goal_path", "/goal_accepted", "/diagnostics", "/snake1/markers"):
        assert st.stream_summary(name, grid, stamped=True, custom_data={})["expected_count"] is None
    flat = st.stream_summary("/side_forces", [], stamped=False, custom_data={})
    assert flat["gaps"] is None and flat["no_expectation"] == "no header stamp"
    uneven = np.cumsum(rng.integers(1, 1000, 60)) * 1_000_000
    assert st.stream_summary("/x", uneven, stamped=True, custom_data={})["gaps"] is None


# ------------------------------------------------------------------ snake-bag info

def test_info_names_expected_counts_and_gaps(tmp_path, capsys):
    bag = write_gapped_bag(tmp_path / "gaps", skip=range(20, 24))
    info = bag_info(bag)
    topics = {t["name"]: t for t in info["topics"]}
    for name in ("/joint_states", "/head_pose", "/head_twist"):
        t = topics[name]
        assert t["message_count"] == 96 and t["expected_count"] == 100, name
        assert t["gaps"] == [{"start_ns": 19 * PERIOD_NS, "end_ns": 24 * PERIOD_NS,
                              "missing": 4}], name
    assert topics["/clock"]["expected_count"] == 100 and topics["/clock"]["gaps"] == []
    assert topics["/goal_path"]["expected_count"] is None
    assert topics["/side_forces"]["expected_count"] is None
    assert info["missing_count"] == 12 and not info["cut_short"]
    assert info["data_duration_ns"] == 99 * PERIOD_NS
    text = format_info(info)
    assert text.count("gap after 0.190 s: 0.040 s missing (4 messages), next at 0.240 s") == 3
    assert "expected 100 (period 0.01 s), 4 missing in 1 gap" in text
    assert "(12 missing, see the gaps below)" in text
    assert bag_main(["info", str(bag), "--json"]) == 0
    as_json = json.loads(capsys.readouterr().out)
    assert as_json["topics"] == json.loads(json.dumps(info["topics"]))


def test_event_topics_get_no_period_and_are_shown_as_events(tmp_path, capsys):
    """goal_path and goal_accepted are events: a goal of the bring-up stamped 0 and one of
    snake-goal stamped with the wall clock are two stamps ~1.8e9 s apart, not a period."""
    from snake_msgs_py.cdr import goal_ack_bytes, path_bytes

    wall_ns = 1_780_000_000 * 1_000_000_000
    folder = tmp_path / "events"
    with BagWriter(folder, flush_period_s=None) as w:
        for name in ("goal_path", "goal_accepted", "/clock"):
            w.add_topic("/" + name.lstrip("/"), cv.SUITE_TOPICS[name][0])
        w.add_topic("/snake1/goal_accepted", cv.SUITE_TOPICS["goal_accepted"][0])
        for k in range(20):
            w.write("/clock", _clock(k * PERIOD_NS), k * PERIOD_NS)
        for i, stamp in enumerate((0, wall_ns)):
            w.write("/goal_path", path_bytes(stamp, np.array([[0.0, 0.0], [1.0, float(i)]])),
                    i * 10 * PERIOD_NS)
            for node in ("/controller", "/manipulability"):
                w.write("/goal_accepted", goal_ack_bytes(stamp, node), i * 10 * PERIOD_NS)
            for k in range(3):  # three goals, equally spaced: still events
                w.write("/snake1/goal_accepted", goal_ack_bytes(k * PERIOD_NS, "/snake1/c"),
                        k * PERIOD_NS)
    info = bag_info(folder)
    topics = {t["name"]: t for t in info["topics"]}
    for name in ("/goal_path", "/goal_accepted", "/snake1/goal_accepted"):
        t = topics[name]
        assert t["stamped"] and t["period_ns"] is None and t["expected_count"] is None, t
        assert t["missing_count"] is None and t["gaps"] is None, t
        assert t["no_expectation"] == st.EVENTS, t
    assert topics["/goal_accepted"]["distinct_stamps"] == 2
    assert topics["/clock"]["expected_count"] == 20  # a stream keeps its expectation
    assert info["missing_count"] == 0
    lines = format_info(info).splitlines()
    accepted = next(line for line in lines if "/goal_accepted " in line)
    assert accepted.endswith("| events (2 stamps), no period"), accepted
    for line in lines:
        if "goal_" in line:
            assert "expected" not in line and "(period" not in line, line
    assert bag_main(["info", str(folder), "--json"]) == 0
    as_json = {t["name"]: t for t in json.loads(capsys.readouterr().out)["topics"]}
    assert as_json["/goal_accepted"]["period_ns"] is None


def test_bag_whose_states_end_early_is_cut_short(tmp_path):
    bag = write_gapped_bag(tmp_path / "early", states_until=60)
    info = bag_info(bag)
    assert info["cut_short"] and info["data_duration_ns"] == 59 * PERIOD_NS
    assert info["duration_ns"] == 99 * PERIOD_NS  # the log-time span goes on
    assert "the state topics end at 0.590 s but /clock goes on to 0.990 s" in format_info(info)
    # The recorder's own verdict in the metadata is reported as such.
    meta = write_gapped_bag(tmp_path / "meta", custom_data={
        "cut_short": "true", "newest_sim_time_ns": str(3 * 10**9),
        "last_state_stamp_ns": str(99 * PERIOD_NS), "missing_s": "2.010"})
    info = bag_info(meta)
    assert info["cut_short"] and len(info["cut_short_reasons"]) == 1
    assert "stopped 2.010 s behind the simulation" in format_info(info)
    assert not bag_info(write_gapped_bag(tmp_path / "whole"))["cut_short"]


def test_stop_check_compares_the_newest_sim_time_with_the_last_state():
    check = StopCheck()
    assert check.verdict(5) == {}  # no state written
    for k in range(10):
        check.note_state(k * PERIOD_NS)
    check.note(10 * PERIOD_NS)  # a /clock one period ahead: not behind
    assert check.verdict(None) == {"cut_short": "false"}
    assert check.verdict(2 * 10**9) == {
        "cut_short": "true", "newest_sim_time_ns": str(2 * 10**9),
        "last_state_stamp_ns": str(9 * PERIOD_NS), "missing_s": "1.910"}


def test_recorder_stopped_behind_writes_cut_short(tmp_path, ros_side_factory, lease):  # noqa: F811
    """States to 1.0 s, /clock to 2.0 s: the bag says 1 s is missing; the periods are the
    ones the node named simulator declares."""
    side = ros_side_factory(lease(), "simulator")
    side.node.declare_parameter("control_period_s", 0.1)
    side.node.declare_parameter("clock_period_s", 0.1)
    folder = tmp_path / "behind"
    rec = RecorderNode(output=folder, topics=["joint_states", "/clock"], context=side.context,
                       parameter_overrides=[
                           rclpy.parameter.Parameter("use_sim_time", value=True),
                           rclpy.parameter.Parameter("discovery_period_s", value=0.05)])
    side.executor.add_node(rec)
    try:
        side.spin_until(lambda: bool(rec.periods), what="the simulator's periods")
        assert rec.periods == {"control_period_s": "0.1", "clock_period_s": "0.1"}
        js_pub = side.node.create_publisher(JointState, cv.TOPIC_JOINT_STATES, cv.QOS_STATE)
        clock_pub = side.node.create_publisher(Clock, "/clock", cv.QOS_STATE)
        side.spin_until(lambda: js_pub.get_subscription_count() == 1
                        and clock_pub.get_subscription_count() >= 2,  # + the time source
                        what="the recorder")
        names = cv.joint_names(3)
        for k in range(21):  # /clock to 2.0 s, states only to 1.0 s
            t = 10 * k * PERIOD_NS
            msg = Clock()
            msg.clock = cx.time_msg(t)
            clock_pub.publish(msg)
            if k <= 10:
                js_pub.publish(cx.joint_state_msg(t, names, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]))
        side.spin_until(lambda: rec.counts == {"/joint_states": 11, "/clock": 21},
                        what="32 messages recorded")
    finally:
        rec.destroy_node()
    info = bag_info(folder)
    custom = info["custom_data"]
    assert custom["cut_short"] == "true" and custom["missing_s"] == "1.000"
    assert custom["last_state_stamp_ns"] == str(10**9)
    assert int(custom["newest_sim_time_ns"]) == 2 * 10**9
    assert info["cut_short"] and "stopped 1.000 s behind" in format_info(info)
    topics = {t["name"]: t for t in info["topics"]}
    assert topics["/joint_states"]["period_source"] == "control_period_s"
    assert topics["/clock"]["period_source"] == "clock_period_s"
    assert topics["/joint_states"]["expected_count"] == 11


# ------------------------------------------------------------------ snake-report

def _drop(src: Path, dst: Path, drop) -> Path:
    """Copy a bag without the messages for which ``drop(topic, stamp_ns)`` is true."""
    with BagWriter(dst, flush_period_s=None,
                   custom_data=bag_info(src, stamps=False)["custom_data"]) as w:
        for m in read_bag(src):
            stamp = st.header_stamp_ns(m.data) if st.basename(m.topic) in st.CONTROL_BASENAMES \
                else None
            if stamp is not None and drop(m.topic, stamp):
                continue
            w.add_topic(m.topic, m.type)
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    return dst


def test_report_refuses_gaps_unless_allowed(tmp_path, experiment, capsys):  # noqa: F811
    full = write_suite_bag(tmp_path / "full", experiment)
    lost = range(30 * PERIOD_NS, 34 * PERIOD_NS)  # states 0.30 .. 0.33 s never recorded
    bag = _drop(full, tmp_path / "gaps",
                lambda topic, stamp: topic == "/joint_states" and stamp in lost)
    out = tmp_path / "report"
    assert main([str(bag), "--out", str(out), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("snake-report: error: ")
    assert "4 messages are missing" in err
    assert "/joint_states: 4 missing after 0.290 s (0.040 s)" in err and "--allow-gaps" in err
    assert not out.exists()
    with pytest.raises(ReportError, match="/joint_states: 4 missing after 0.290 s"):
        load_run(bag)

    assert main([str(bag), "--out", str(out), "--no-figures", "--allow-gaps"]) == 0
    captured = capsys.readouterr()
    assert "warning: /joint_states: 4 messages missing in 1 gaps" in captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_samples"] == len(experiment.t) - 4
    (gap,) = summary["bag"]["gaps"]
    assert gap["topic"] == "/joint_states" and gap["missing"] == 4
    assert (gap["after_s"], gap["next_s"], gap["length_s"]) == pytest.approx((0.29, 0.34, 0.04))
    assert summary["bag"]["missing_messages"] == {"/joint_states": 4}
    # The side_forces check does not blame the parameters for the missing states.
    assert not any("not the simulator's" in p for p in summary["problems"])


def test_missing_data_is_not_blamed_on_the_parameters(tmp_path, experiment):  # noqa: F811
    """A state lost together with the side forces of the state before would pair the next
    side_forces with the wrong state: that pair is not checked."""
    full = write_suite_bag(tmp_path / "full", experiment)
    k = 40
    sf_lost = {"n": 0}

    def drop(topic, stamp):
        return topic == "/joint_states" and stamp == k * PERIOD_NS

    # side_forces has no header: drop the one logged with state k - 1 by a second pass
    partial = _drop(full, tmp_path / "partial", drop)
    with BagWriter(tmp_path / "both", flush_period_s=None,
                   custom_data=bag_info(partial, stamps=False)["custom_data"]) as w:
        for m in read_bag(partial):
            if m.topic == "/side_forces" and m.log_time_ns == (k - 1) * PERIOD_NS:
                sf_lost["n"] += 1
                continue
            w.add_topic(m.topic, m.type)
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    assert sf_lost["n"] == 1
    run = load_run(tmp_path / "both", allow_gaps=True)
    assert run.provenance["side_force_check_max_abs_N"] < 1e-9
    assert not any("not the simulator's" in p for p in run.problems)
    assert any("/joint_states: 1 messages missing" in p for p in run.problems)


def test_cross_track_uses_the_goal_in_force(tmp_path, experiment):  # noqa: F811
    """A second goal y = 0.1 arrives at 0.5 s: rows from then on are measured from it."""
    full = write_suite_bag(tmp_path / "full", experiment)
    switch_ns = 50 * PERIOD_NS
    second = serialize_message(cx.path_msg(0, [[0.0, 0.1], [1.0, 0.1]]))
    with BagWriter(tmp_path / "two", flush_period_s=None,
                   custom_data=bag_info(full, stamps=False)["custom_data"]) as w:
        done = False
        for m in read_bag(full):
            if not done and m.log_time_ns >= switch_ns:
                w.write("/goal_path", second, switch_ns)
                done = True
            w.add_topic(m.topic, m.type)
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    run = load_run(tmp_path / "two")
    assert [t0 for t0, _ in run.goals] == [0.0, 0.5]
    y = run.r[:, 1]
    expected = np.where(run.t < 0.5 - 1e-12, y, y - 0.1)  # left of +x is +y
    np.testing.assert_allclose(run.cross_track_m, expected, rtol=0, atol=1e-12)
    out = tmp_path / "report"
    assert main([str(tmp_path / "two"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    second_half = run.t >= run.t[0] + 0.5 * (run.t[-1] - run.t[0])
    assert summary["rms_cross_track_m"] == pytest.approx(
        float(np.sqrt(np.mean(expected[second_half] ** 2))), rel=1e-9)
    assert summary["winding_amplitude_m"] == pytest.approx(float(np.ptp(expected[second_half])),
                                                          rel=1e-9)
    # the single-goal bag measures from the x axis, as the experiment does
    one = load_run(full)
    np.testing.assert_allclose(one.cross_track_m, one.r[:, 1], rtol=0, atol=1e-15)
    from snake_study.figures import goal_pieces

    pieces = goal_pieces(run)
    assert len(pieces) == 2
    np.testing.assert_allclose(pieces[0][:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(pieces[1][:, 1], 0.1, atol=1e-12)
