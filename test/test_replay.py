"""Tests of snake-replay (snake_tools.replay): selection, timing plan, round trips over DDS.

* Pure parts (no DDS): topic selection (joint_commands left out by default), start offset,
  rate, synthesized /clock, the publishers' QoS from the recorded offered profiles.
* record -> replay -> record: the second bag holds the same bytes per topic, in the same
  order, published at the first bag's relative log times (within a loose tolerance: not a
  timing test).
* Lockstep: a short simulator + controller run (processes, config/snake.yaml) is recorded;
  its state topics, goal and /clock are replayed into a fresh controller process, whose
  commands must equal the recorded ones byte for byte, stamp by stamp.
* snake-report on that recorded bag writes the experiment's summary keys and the figures.
* Garbage, truncated and foreign input: a one-line error (exit 2) or what can be read.

Each test leases its own ROS_DOMAIN_ID; processes and helpers from test_recorder.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

import test_recorder  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64, Header  # noqa: E402
from test_recorder import (  # noqa: E402
    CONFIG,
    DEADLINE_S,
    QOS_DEEP,
    Proc,
    goal_msg,
    numbered,
    ros_env,
    start_recorder,
    wait_matched,
)

from snake_bag import BagWriter, bag_info, qos_profiles_to_dicts, read_bag  # noqa: E402
from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402
from snake_tools.replay import (  # noqa: E402
    CLOCK_TOPIC,
    DEFAULT_DEPTH,
    ReplayError,
    plan_replay,
    publisher_qos,
    schedule,
)

MS = 1_000_000
procs = test_recorder.procs  # fixtures
ros_side_factory = test_recorder.ros_side_factory


def make_bag(folder: Path, *, with_clock: bool = False, chunk_size: int = 1 << 20) -> Path:
    """/goal_path (latched) at 0, then 5 steps 10 ms apart of states and commands."""
    with BagWriter(folder, flush_period_s=None, chunk_size=chunk_size) as w:
        w.add_topic("/goal_path", "nav_msgs/msg/Path", [cv.QOS_LATCHED])
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", [cv.QOS_STATE])
        w.add_topic("/joint_commands", "sensor_msgs/msg/JointState", [cv.QOS_COMMAND])
        w.add_topic("/snake2/manipulability", "std_msgs/msg/Float64", None)
        if with_clock:
            w.add_topic(CLOCK_TOPIC, "rosgraph_msgs/msg/Clock", [cv.QOS_CLOCK])
        t0 = 5_000 * MS
        w.write("/goal_path", serialize_message(goal_msg()), t0)
        for k in range(5):
            t = t0 + 10 * MS * k
            msgs = numbered(k)
            if with_clock:
                w.write(CLOCK_TOPIC, serialize_message(msgs["/clock"]), t)
            w.write("/joint_states", serialize_message(msgs["/joint_states"]), t)
            w.write("/joint_commands", serialize_message(msgs["/joint_states"]), t + MS)
            w.write("/snake2/manipulability", serialize_message(Float64(data=float(k))), t + MS)
    return folder


def test_plan_selects_topics_and_leaves_commands_out(tmp_path):
    bag = make_bag(tmp_path / "b")
    plan = plan_replay(bag)
    assert sorted(plan.topics) == ["/goal_path", "/joint_states", "/snake2/manipulability"]
    assert plan.origin_ns == 5_000 * MS and not plan.synthesize_clock
    plan = plan_replay(bag, topics=["joint_commands", "manipulability"])
    assert sorted(plan.topics) == ["/joint_commands", "/snake2/manipulability"]
    plan = plan_replay(bag, exclude=["/goal_path", "manipulability"])
    assert sorted(plan.topics) == ["/joint_states"]
    with pytest.raises(ReplayError, match=r"no topic matches 'head_pose'.*'/joint_states'"):
        plan_replay(bag, topics=["head_pose"])
    with pytest.raises(ReplayError, match="past the end"):
        plan_replay(bag, start_s=1.0)
    with pytest.raises(ReplayError, match="--start"):
        plan_replay(bag, start_s=-1.0)
    with pytest.raises(ReplayError, match="no messages to replay"):
        plan_replay(bag, topics=["joint_states"], exclude=["joint_states"])
    assert plan_replay(bag).topics["/goal_path"].offered_qos[0]["durability"] == "transient_local"


def test_schedule_follows_log_times_rate_start_and_clock(tmp_path):
    bag = make_bag(tmp_path / "b")
    items = list(schedule(plan_replay(bag, topics=["joint_states"])))
    assert [round(i.at_s, 9) for i in items] == [0.0, 0.01, 0.02, 0.03, 0.04]
    assert [i.data for i in items] == [m.data for m in read_bag(bag, topics=["/joint_states"])]
    fast = list(schedule(plan_replay(bag, topics=["joint_states"]), rate=2.0))
    assert [round(i.at_s, 9) for i in fast] == [0.0, 0.005, 0.01, 0.015, 0.02]
    late = list(schedule(plan_replay(bag, topics=["joint_states"], start_s=0.025)))
    assert [round(i.at_s, 9) for i in late] == [0.005, 0.015]
    clocked = list(schedule(plan_replay(bag, topics=["joint_states", "joint_commands"],
                                        clock=True)))
    clocks = [i for i in clocked if i.topic == CLOCK_TOPIC]
    assert all(i.data is None for i in clocks)  # synthesized from the log times
    assert [i.log_time_ns for i in clocks] == sorted(
        {i.log_time_ns for i in clocked if i.topic != CLOCK_TOPIC})
    for before, after in zip(clocked, clocked[1:], strict=False):  # a clock precedes its time
        if after.topic != CLOCK_TOPIC:
            assert before.log_time_ns <= after.log_time_ns
    # The bag's own /clock is used (and added to --topics) when it has one.
    own = make_bag(tmp_path / "c", with_clock=True)
    plan = plan_replay(own, topics=["joint_states"], clock=True)
    assert CLOCK_TOPIC in plan.topics and not plan.synthesize_clock
    with pytest.raises(ReplayError, match="--rate"):
        list(schedule(plan, rate=0.0))


def test_publisher_qos_from_offered_profiles():
    latched = publisher_qos(qos_profiles_to_dicts([cv.QOS_LATCHED]))
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
    assert latched.reliability == ReliabilityPolicy.RELIABLE
    state = publisher_qos(qos_profiles_to_dicts([cv.QOS_STATE]))
    assert state.durability == DurabilityPolicy.VOLATILE and state.depth == DEFAULT_DEPTH
    graph = publisher_qos(qos_profiles_to_dicts(None))  # what Fast DDS's graph reports
    assert graph.reliability == ReliabilityPolicy.RELIABLE and graph.depth == DEFAULT_DEPTH
    mixed = qos_profiles_to_dicts([QoSProfile(depth=3, reliability=ReliabilityPolicy.BEST_EFFORT,
                                              durability=DurabilityPolicy.TRANSIENT_LOCAL)])
    q = publisher_qos(mixed)
    assert q.reliability == ReliabilityPolicy.BEST_EFFORT and q.depth == 3


def _run_cli(module: str, args: list[str], domain: int, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True,
                          env=ros_env(domain), cwd=str(cwd), timeout=60)


def test_garbage_truncated_and_foreign_input(tmp_path, lease):
    domain = lease()
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(np.random.default_rng(3).bytes(5000))
    res = _run_cli("snake_tools.replay", [str(garbage)], domain, tmp_path)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and "not an MCAP file" in res.stderr, res.stderr
    res = _run_cli("snake_tools.replay", [str(tmp_path / "missing")], domain, tmp_path)
    assert res.returncode == 2 and "no such bag" in res.stderr and "Traceback" not in res.stderr
    # A truncated bag: planned from what is readable, the problem reported.
    bag = make_bag(tmp_path / "t", chunk_size=300)  # a chunk per step or so
    data = (bag / "t_0.mcap").read_bytes()
    (bag / "metadata.yaml").unlink()
    seen = set()
    for cut in range(len(data) // 4, len(data), 97):  # cut inside the data section
        (bag / "t_0.mcap").write_bytes(data[:cut])
        plan = plan_replay(bag, topics=["joint_states"])
        assert plan.problems and all("t_0.mcap" in p for p in plan.problems)
        seen.add(len(list(schedule(plan))))
    assert {1, 2, 3, 4} <= seen  # every prefix of the steps, whatever the cut


# ------------------------------------------------------------------ DDS round trips


def test_record_replay_record_gives_the_same_messages(tmp_path, procs, ros_side_factory, lease):
    domain, domain2 = lease(), lease()
    side = ros_side_factory(domain)
    node = side.node
    goal = node.create_publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
    pubs = {name: node.create_publisher(type(msg), name, QOS_DEEP)
            for name, msg in numbered(0).items()}
    first = tmp_path / "first"
    rec = start_recorder(procs, domain, first)
    wait_matched(side, [goal, *pubs.values()])
    goal.publish(goal_msg())  # latched, just before the rest (the replay starts at it)
    for k in range(30):  # 0.3 s at ~100 Hz
        for name, msg in numbered(k).items():
            pubs[name].publish(msg)
        time.sleep(0.01)  # the publisher's pace, part of what is recorded
    for p in pubs.values():
        assert p.wait_for_all_acked(rclpy_duration(10))
    assert rec.stop() == 0, rec.text()

    second = tmp_path / "second"
    rec2 = start_recorder(procs, domain2, second)
    # --delay: the recorder's side of each match may complete just after the replay's side
    play = Proc("snake_tools.replay", [str(first), "--wait-subscribers", "1", "--delay", "0.3",
                                         "--ack-timeout", "1"], domain2,
                tmp_path / "replay.log")
    procs.append(play)
    assert play.wait(60) == 0, play.text()
    # 4 x 30 numbered, the goal and the first recorder's acknowledgment of it
    assert "published 122 messages" in play.text()
    assert rec2.stop() == 0, rec2.text()

    a, b = list(read_bag(first, strict=True)), list(read_bag(second, strict=True))
    topics = sorted({m.topic for m in a})
    # /tf: each recorder derives it from the head_pose it records (the replay leaves it out),
    # so the second bag's equals the first's byte for byte too
    assert topics == sorted({m.topic for m in b}) == [
        "/clock", "/goal_accepted", "/goal_path", "/head_pose", "/joint_states", "/side_forces",
        "/tf"]
    # the acknowledgments of the goal: the first recorder's (replayed), and the second
    # recorder's own of the replayed goal (same stamp, same node name; the bytes may differ
    # in trailing CDR padding, so compared decoded)
    def acks(bag):
        return [cx.goal_ack(deserialize_message(m.data, Header)) for m in bag
                if m.topic == "/goal_accepted"]

    assert acks(a) == [(0, "/recorder")]
    assert acks(b) == [(0, "/recorder")] * 2
    topics.remove("/goal_accepted")
    for topic in topics:
        sa = [m for m in a if m.topic == topic]
        sb = [m for m in b if m.topic == topic]
        assert [m.data for m in sa] == [m.data for m in sb], topic  # same bytes, same order
        if topic == "/goal_path":
            continue  # latched: logged when each recorder matched, not a timeline point
        # The replay promises to publish at the first bag's log times; the second bag's
        # publish times (DDS source timestamps: when the replay published) show that. Its log
        # times would add the second recorder's callback latency, which a loaded machine
        # stretches to 0.2 s and more (log_time is the clock when the callback runs).
        ta = np.array([m.log_time_ns for m in sa])
        tb = np.array([m.publish_time_ns for m in sb])
        err = np.abs((tb - tb[0]) - (ta - ta[0])) * 1e-9
        assert err.max() < 0.15, f"{topic}: relative times differ by up to {err.max():.3f} s"
    info = bag_info(second)
    qos = {t["name"]: t["offered_qos_profiles"] for t in info["topics"]}
    assert qos["/goal_path"][0]["durability"] == "transient_local"  # latched stays latched


def rclpy_duration(seconds: float):
    from rclpy.duration import Duration

    return Duration(seconds=seconds)


def wait_log(proc: Proc, text: str, timeout_s: float = DEADLINE_S) -> None:
    """Poll a process's log for a line (the recorder logs each publisher match)."""
    deadline = time.monotonic() + timeout_s
    while text not in proc.text():
        if proc.popen.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f"no {text!r} in {proc.log} (exit code {proc.popen.poll()}, "
                                 f"waited {timeout_s:g} s):\n{proc.text()}")
        time.sleep(0.02)


@pytest.fixture(scope="module")
def lockstep_bag(tmp_path_factory):
    """A recorded 0.5 s lockstep run: simulator, controller, manipulability, recorder."""
    import test_recorder as tr
    from rosproc import DomainLease

    tmp = tmp_path_factory.mktemp("lockstep")
    held = DomainLease(f"{__name__}-lockstep")
    domain = held.domain_id
    side = tr.RosSide(domain)
    started: list[Proc] = []
    try:
        clock_ns = [-1]
        side.node.create_subscription(
            Clock, cv.TOPIC_CLOCK, lambda m: clock_ns.__setitem__(0, cx.time_ns(m.clock)),
            cv.QOS_CLOCK)
        goal = side.node.create_publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        params = ["--ros-args", "--params-file", str(CONFIG)]
        rec = start_recorder(started, domain, tmp / "live", *params, "-p", "use_sim_time:=true",
                             "-p", "discovery_period_s:=0.05")
        # a generous lockstep timeout: under load a stalled controller must not be replaced by
        # zero torque, or the run would differ from the offline experiment
        # and flow control on the recorder: the bag holds every state at any load. A window
        # of one state also keeps the recorder's log times (its sim clock at reception) next
        # to the stamps: a recorder that fell behind logs a backlog under one log time, which
        # a replay then sends as one burst that a keep-last-10 reader cannot take whole
        sim = Proc("snake_sim.node", [*params, "-p", "simulator:lockstep_timeout_s:=30.0",
                                      "-p", "simulator:recorder_window_states:=1"], domain,
                   tmp / "sim.log")
        ctl = Proc("snake_controller.node", [*params, "-p", "use_sim_time:=true"], domain,
                   tmp / "controller.log")
        man = Proc("snake_controller.manipulability_node", [*params, "-p", "use_sim_time:=true"],
                   domain, tmp / "manipulability.log")
        started += [sim, ctl, man]
        # The simulator waits for the first command, the controller for the goal: send it once
        # the recorder has matched the command and state publishers.
        wait_log(rec, "/joint_commands: 1 publisher(s) matched")
        wait_log(rec, "/joint_states: 1 publisher(s) matched")
        wait_log(rec, "/manipulability_detail: 1 publisher(s) matched")
        # and the goal's publisher (discovered on its own, up to seconds later under load):
        # the run lasts less than a second of wall time, a latched goal matched after it
        # would be missing from the bag this test replays
        wait_log(rec, "/goal_path: 1 publisher(s) matched")
        goal.publish(goal_msg())
        # generous: on a loaded 2-core machine the node processes may take long to start
        side.spin_until(lambda: clock_ns[0] >= 500 * MS, 120, "0.5 s of sim time")
        for p in (sim, ctl, man, rec):
            assert p.stop() == 0, p.text()
    finally:
        for p in started:
            if p.popen.poll() is None:
                p.popen.kill()
                p.popen.wait()
        side.close()
        held.release()
    return tmp / "live"


def _commands(messages) -> dict[int, bytes]:
    out = {}
    for m in messages:
        stamp = cx.time_ns(deserialize_message(m.data, JointState).header.stamp)
        out.setdefault(stamp, m.data)
    return out


def test_controller_fed_by_replay_gives_the_recorded_commands(lockstep_bag, tmp_path, procs,
                                                              ros_side_factory, lease):
    domain = lease()
    """Replayed states + goal + /clock into a fresh controller: the recorded commands again.

    The replay is open loop (the live simulator waited for each command; the replay does
    not), so a controller that stalls falls behind and its keep-last-10 state queues drop
    states. Its first computation loads the compiled kernels (a few hundred ms), and the
    first messages can also miss a subscriber whose side of the DDS match completes a moment
    after the replay's. So the bag is replayed in a loop at half speed: the first pass warms
    the controller up, the second (the controller sees the time go back and starts again)
    must be answered completely. Every answer of either pass must equal the recorded command.
    """
    recorded = _commands(read_bag(lockstep_bag, topics=["/joint_commands"], strict=True))
    assert len(recorded) >= 40, f"only {len(recorded)} commands were recorded"
    side = ros_side_factory(domain)
    answers: list[tuple[int, bytes]] = []

    def on_command(data: bytes) -> None:
        answers.append((cx.time_ns(deserialize_message(data, JointState).header.stamp), data))

    sub = side.node.create_subscription(
        JointState, cv.TOPIC_JOINT_COMMANDS, on_command, QOS_DEEP, raw=True)
    params = ["--ros-args", "--params-file", str(CONFIG), "-p", "use_sim_time:=true"]
    ctl = Proc("snake_controller.node", params, domain, tmp_path / "controller.log")
    procs.append(ctl)
    side.spin_until(lambda: sub.get_publisher_count() >= 1, what="the fresh controller")
    play = Proc("snake_tools.replay",
                [str(lockstep_bag), "--topics", "joint_states", "head_pose", "head_twist",
                 "goal_path", "/clock", "--rate", "0.5", "--loop", "--wait-subscribers", "1",
                 "--ack-timeout", "0"], domain, tmp_path / "replay.log")
    procs.append(play)

    def second_pass() -> set[int]:
        stamps = [s for s, _ in answers]
        restart = next((i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1]), None)
        return set() if restart is None else set(stamps[restart:])

    try:
        side.spin_until(lambda: set(recorded) <= second_pass(), 60,
                        "every recorded stamp answered in the second pass")
    except AssertionError:
        missing = sorted(set(recorded) - second_pass())
        raise AssertionError(
            f"{len(missing)} of {len(recorded)} recorded stamps not answered (first "
            f"{missing[:5]}); controller log:\n{ctl.text()[-2000:]}\nreplay log:\n"
            f"{play.text()}") from None
    assert play.stop(signal.SIGTERM) == 0, play.text()
    assert ctl.stop() == 0, ctl.text()
    differ = sorted({s for s, data in answers if s in recorded and data != recorded[s]})
    assert not differ, f"{len(differ)} of {len(recorded)} commands differ, first at {differ[0]}"
    # and they are real torques, not zeros
    tau = [deserialize_message(recorded[s], JointState).effort for s in sorted(recorded)]
    assert np.abs(np.array(tau)).max() > 1e-3


def test_recorded_lockstep_bag_is_complete_and_readable(lockstep_bag):
    info = bag_info(lockstep_bag)
    assert not info["damaged"] and info["has_metadata_yaml"]
    counts = {t["name"]: t["message_count"] for t in info["topics"]}
    for topic in ("/clock", "/joint_states", "/head_pose", "/head_twist", "/side_forces",
                  "/joint_commands", "/goal_path", "/manipulability"):
        assert topic in counts, topic
    assert counts["/goal_path"] == 1 and counts["/joint_states"] >= 50
    # every state, and the command answering it, from the first stamp to the last
    by_name = {t["name"]: t for t in info["topics"]}
    for topic in ("/joint_states", "/head_pose", "/head_twist", "/joint_commands"):
        t = by_name[topic]
        assert t["first_stamp_ns"] == 0 and t["missing_count"] == 0 and not t["gaps"], t
        assert t["distinct_stamps"] == t["expected_count"], t
    assert (by_name["/joint_states"]["last_stamp_ns"]
            - by_name["/joint_commands"]["last_stamp_ns"]) <= 10 * MS  # the last may be unanswered
    assert info["custom_data"]["use_sim_time"] == "true"
    assert info["custom_data"]["robot.n_links"] == "10"
    # sim-time log times: the recorder's clock is the newest /clock its time source took
    # (a depth-1 subscription of its own), so a message logged from a backlog of the
    # recorder's queue gets a later time than its stamp. The recorder is outside the
    # lockstep loop: how far it lags depends on the load (medians up to 40 ms and lags of
    # 220 ms were measured on a loaded 2-core machine), so only what the design promises
    # is checked: sim time, and a clock that never goes back.
    clocks = list(read_bag(lockstep_bag, topics=["/clock"]))
    log_ns = np.array([m.log_time_ns for m in clocks])
    diffs = log_ns - np.array([cx.time_ns(deserialize_message(m.data, Clock).clock)
                               for m in clocks])
    assert len(diffs) >= 50
    assert np.abs(diffs).max() < 5_000 * MS, diffs  # sim time, not wall time (~1.8e18 ns)
    assert (np.diff(log_ns) >= 0).all(), log_ns


def test_report_on_the_recorded_bag(lockstep_bag, tmp_path):
    report = pytest.importorskip("snake_study.report")
    out = tmp_path / "report"
    assert report.main([str(lockstep_bag), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    from snake_study.metrics import run_summary, summarize

    keys = set(summarize(np.arange(3.0), np.zeros((3, 2)), np.ones((3, 2)), np.ones((3, 9)),
                         np.ones((3, 10)), sigma2=np.ones(3), slip_steps=0, wall_s=1.0))
    assert keys <= set(summary)
    assert summary["n_samples"] >= 50
    # the kind comes from the controller's /diagnostics (1 Hz wall): maybe none in 0.5 s
    assert summary["controller"] in ("proposed", None)
    assert summary["bag"]["tau_source"] == "joint_commands"
    assert summary["bag"]["sigma2_source"].startswith("manipulability_detail")
    assert summary["bag"]["side_force_check_max_abs_N"] < 1e-9  # the bag's robot = the sim's
    from snake_study.figures import RUN_FIGURES

    assert sorted(p.name for p in out.glob("*.png")) == sorted(RUN_FIGURES)
    # Lockstep makes the ROS run the experiment's closed loop: same arithmetic, same numbers.
    from snake_study.run import run_experiment

    assert summary["bag"]["rows"] == summary["n_samples"] and summary["second_half_start_s"] > 0
    expected = run_summary(run_experiment("proposed", duration_s=summary["simulated_s"]))
    assert expected["n_samples"] == summary["n_samples"]
    for key in ("winding_amplitude_m", "mean_side_force_N", "mean_torque_Nm", "distance_x_m",
                "max_abs_side_force_N", "max_abs_torque_Nm", "rms_cross_track_m", "mean_sigma2",
                "mean_side_force_first_half_N", "mean_speed_mps", "kinetic_energy_end_J"):
        assert summary[key] == pytest.approx(expected[key], rel=1e-9), key


def test_looping_replay_with_synthesized_clock_stops_on_sigterm(tmp_path, procs,
                                                                ros_side_factory, lease):
    """--clock on a bag without /clock publishes the log times; SIGTERM ends a --loop: exit 0."""
    domain = lease()
    bag = make_bag(tmp_path / "b")
    side = ros_side_factory(domain)
    clocks: list[int] = []
    sub = side.node.create_subscription(
        Clock, CLOCK_TOPIC, lambda m: clocks.append(cx.time_ns(m.clock)), QOS_DEEP)
    play = Proc("snake_tools.replay", [str(bag), "--loop", "--clock", "--rate", "0.5",
                                         "--ack-timeout", "0"], domain, tmp_path / "loop.log")
    procs.append(play)
    side.spin_until(lambda: sub.get_publisher_count() >= 1, what="the replay")
    side.spin_until(lambda: clocks.count(5_000 * MS) >= 2, what="two passes of the loop")
    assert play.popen.poll() is None, play.text()
    assert play.stop(signal.SIGTERM) == 0
    assert "Traceback" not in play.text()
    log_times = {m.log_time_ns for m in read_bag(bag)}
    assert set(clocks) <= log_times and len(set(clocks)) == len(log_times)
    first = clocks.index(5_000 * MS)
    one_pass = clocks[first:clocks.index(5_000 * MS, first + 1)]
    assert one_pass == sorted(log_times)  # one Clock per distinct log time, in order
