"""Two robots in one ROS domain under the real ``ros2 launch`` (skips without the command line,
see ros2_command.py): ``snake_two.launch.py`` runs /snake1 and /snake2, each recorded by its
own recorder, with one Foxglove bridge showing both.

* Each robot's lockstep bag equals a single-robot run of the same configuration
  (``snake.launch.py`` in the root namespace, with the same goal): message for message, the
  same bytes and header stamps on every stream the loop makes (states, commands, side
  forces, clock), the same ``/tf`` transforms with frame ids that differ by the prefix only
  (``snake1/head`` for ``head``); nothing of the other robot is in it.
* The bridge's scene (the protobuf SceneUpdate decoded from its advertised schema) holds both
  robots' entities (``snake1/link_1`` ..., ``snake2/link_1`` ...) in the shared ``odom``, and
  its ``/tf`` both head frames.
* snake-report picks one robot of a bag of several and names them when it is not told which.
"""

from __future__ import annotations

import asyncio
import base64
import re
import signal
import subprocess

import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")

import rosproc as rp  # noqa: E402

from snake_bag import read_bag  # noqa: E402
from snake_bag.stamps import header_stamp_ns  # noqa: E402
from snake_msgs_py import cdr_decode  # noqa: E402
from snake_msgs_py import names as nm  # noqa: E402

#: Sim time [s] each run goes to before Ctrl-C (lockstep runs faster than real time).
RUN_S = 1.5
#: Robot 2's goal line y [m] (the launch's lane_m).
LANE_M = 2.0
#: The loop's own stamped streams: in lockstep every message is the same in any run.
STREAMS = ("joint_states", "head_pose", "head_twist", "joint_commands", "clock")


def _clock_ns(data: bytes) -> int:
    return cdr_decode.decode_clock(data)


def _by_stamp(bag, topic: str) -> dict[int, bytes]:
    """The first message of each stamp on ``topic`` (the simulator re-publishes its initial
    state while it waits), by header stamp (``clock``: its time)."""
    out: dict[int, bytes] = {}
    for m in read_bag(bag, topics={topic}):
        stamp = _clock_ns(m.data) if topic.endswith("clock") else header_stamp_ns(m.data)
        out.setdefault(stamp, m.data)
    return out


def _distinct(bag, topic: str) -> list[bytes]:
    """The messages of ``topic`` in bag order, a message equal to the one before it dropped."""
    out: list[bytes] = []
    for m in read_bag(bag, topics={topic}):
        if not out or out[-1] != m.data:
            out.append(m.data)
    return out


def _tf_by_stamp(bag) -> dict[int, tuple]:
    from test_namespaces import _decode_tf

    out = {}
    for m in read_bag(bag, topics={"/tf"}):
        (t,) = _decode_tf(m.data).transforms
        stamp = t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec
        out.setdefault(stamp, (t.header.frame_id, t.child_frame_id, repr(t.transform)))
    return out


def _run_launch(suite, file: str, *args: str, clocks: list[str], name: str):
    """``ros2 launch snake_bringup FILE ARGS`` until every clock of ``clocks`` passed RUN_S,
    then Ctrl-C of its process group; its output."""
    from ros2_command import ros2_process
    from rosgraph_msgs.msg import Clock

    from snake_msgs_py.conversions import time_ns

    launch = ros2_process(suite, "launch", "snake_bringup", file, *args, name=name).start()
    seen = [suite.observer.subscribe(Clock, c, suite.observer.qos()) for c in clocks]
    rp.wait_for(lambda: all(s.last() is not None and time_ns(s.last().clock) >= RUN_S * 1e9
                            for s in seen) or not launch.running,
                90.0, f"sim time {RUN_S} s on {', '.join(clocks)}")
    assert launch.running, launch.output()
    return launch


def _stop(launch) -> str:
    """Ctrl-C of the launch's process group; its output once every recorder closed its bag.
    (How fast each node stops under Ctrl-C is test_launch.py's business: on a loaded machine
    launch's forwarded SIGINT can come more than 1 s after the terminal's, which a node
    takes as a second Ctrl-C.)"""
    launch.signal(signal.SIGINT)  # Ctrl-C in the terminal: the whole process group
    rc = launch.wait(30.0)
    out = launch.output()
    assert rc == 0, out
    assert "Traceback" not in out, out
    assert out.count("]: closed ") == out.count("recorder]: recording "), out
    return out


async def _scene_session(port: int) -> dict:
    """Connect to the bridge; collect scenes and /tf until both robots were in them."""
    import websockets
    from test_foxglove import SUBPROTOCOL, FoxgloveClient, _protobuf_class
    from test_namespaces import _decode_tf

    ids: set[str] = set()
    frames: set[str] = set()
    heads: set[tuple[str, str]] = set()
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                  max_size=None) as ws:
        c = FoxgloveClient(ws)
        await c.pump(lambda: {"/scene", "/tf", "/snake1/joint_states",
                              "/snake2/joint_states"} <= set(c.channels), 20.0,
                     "the advertisements of both robots")
        scene_class = _protobuf_class(base64.b64decode(c.channels["/scene"]["schema"]),
                                      c.channels["/scene"]["schemaName"])
        await c.subscribe(["/scene", "/tf"])

        def both() -> bool:
            for _, data in c.messages.pop("/scene", []):
                for e in scene_class.FromString(data).entities:
                    ids.add(e.id)
                    frames.add(e.frame_id)
            for _, data in c.messages.pop("/tf", []):
                for t in _decode_tf(data).transforms:
                    heads.add((t.header.frame_id, t.child_frame_id))
            return {"snake1/link_1", "snake2/link_1"} <= ids and len(heads) >= 2

        await c.pump(both, 60.0, "scenes and /tf of both robots")
        channels = set(c.channels)
    return {"ids": ids, "frames": frames, "heads": heads, "channels": channels}


def test_two_robots_each_equal_a_single_robot_run_and_one_scene_shows_both(tmp_path):
    pytest.importorskip("websockets")
    pytest.importorskip("google.protobuf")
    pytest.importorskip("mcap_ros2")
    from ros2_command import ros2_process

    two = tmp_path / "two"
    suite = rp.Suite("two-robots", tmp_path / "logs")
    try:
        launch = _run_launch(suite, "snake_two.launch.py", "record:=true", f"bag:={two}",
                             "mode:=lockstep", f"lane_m:={LANE_M}", "use_foxglove:=true",
                             "foxglove_port:=0", clocks=["/snake1/clock", "/snake2/clock"],
                             name="two")
        port = int(launch.wait_for_output(r"listening on ws://127\.0\.0\.1:(\d+)",
                                          30.0).group(1))
        scene = asyncio.run(_scene_session(port))
        out = _stop(launch)
        assert "robots /snake1, /snake2" in out, out
        # the stamp of each simulator's last state, which its robot's bag must end with
        last_ns = {}
        for ns in ("snake1", "snake2"):
            m = re.search(rf"\[{ns}\.simulator\]: stopped: the last state is t = \S+ s "
                          r"\(stamp (\d+) ns\)", out)
            assert m, out
            last_ns[ns] = int(m.group(1))
        # the single-robot runs of the same configurations, in the root namespace: robot 1's
        # (the launch's default goal) and robot 2's (its lane, held by snake-goal)
        _stop(_run_launch(suite, "snake.launch.py", "record:=true", f"bag:={tmp_path / 'one'}",
                          "mode:=lockstep", clocks=["/clock"], name="one"))
        goal = ros2_process(suite, "run", "snake_bringup", "snake-goal", "--keep", "line",
                            "--start", "0", repr(LANE_M), name="goal").start()
        _stop(_run_launch(suite, "snake.launch.py", "record:=true", "goal:=false",
                          f"bag:={tmp_path / 'lane'}", "mode:=lockstep", clocks=["/clock"],
                          name="lane"))
        goal.stop()
    finally:
        rp.close_suite(suite)

    # (c) one scene with both robots, in the shared world frame, and both head frames
    assert {f"snake{k}/link_{i}" for k in (1, 2) for i in range(1, 11)} <= scene["ids"]
    assert scene["frames"] == {"odom"}
    assert scene["heads"] == {("odom", "snake1/head"), ("odom", "snake2/head")}
    assert not any(c.startswith("/joint_states") for c in scene["channels"])

    # (b) each robot's bag: its own topics only, equal to the single-robot run
    for ns, single in (("/snake1", tmp_path / "one"), ("/snake2", tmp_path / "lane")):
        bag = two / ns.strip("/")
        topics = {m.topic for m in read_bag(bag)}
        other = "/snake2" if ns == "/snake1" else "/snake1"
        assert not any(t.startswith(other) for t in topics), topics
        assert {t for t in topics if not t.startswith(ns + "/")} == {"/tf"}, topics
        # nothing lost on Ctrl-C: the recorder stopped with the launch, at the same signal as
        # its simulator, and still holds the last state that simulator published
        assert max(_by_stamp(bag, nm.robot_topic(ns, "joint_states"))) == last_ns[ns.strip("/")]
        for base in STREAMS:
            mine = _by_stamp(bag, nm.robot_topic(ns, base))
            theirs = _by_stamp(single, "/" + base)
            end = min(max(mine), max(theirs))
            assert end >= (RUN_S - 0.1) * 1e9, (base, end)
            # the states and /clock from t = 0 (the simulator waits for the recorder's
            # subscriptions); joint_commands from where both recorders had matched the
            # controller (a recorder's subscription to it is not a start condition of the
            # simulator, so its first commands can be missed in either run)
            start = 0 if base != "joint_commands" else max(min(mine), min(theirs))
            assert start <= end - 0.5e9, (ns, base, start, end)
            a = {s: d for s, d in mine.items() if start <= s <= end}
            b = {s: d for s, d in theirs.items() if start <= s <= end}
            assert sorted(a) == sorted(b), f"{ns} {base}: other stamps than the single run"
            differ = [s for s in a if a[s] != b[s]]
            assert not differ, f"{ns} {base}: {len(differ)} messages differ, first at {differ[0]}"
        # side_forces has no header: the same messages in the same order (repeats of a
        # re-published state dropped), as far as the shorter run goes
        mine_f, theirs_f = _distinct(bag, nm.robot_topic(ns, "side_forces")), \
            _distinct(single, "/side_forces")
        n = min(len(mine_f), len(theirs_f))
        assert n >= RUN_S * 50 and mine_f[:n] == theirs_f[:n], (ns, len(mine_f), len(theirs_f))
        mine, theirs = _tf_by_stamp(bag), _tf_by_stamp(single)
        end = min(max(mine), max(theirs))
        common = [s for s in mine if s <= end]
        assert common and sorted(common) == sorted(s for s in theirs if s <= end)
        prefix = nm.frame_prefix(ns)
        for s in common:
            parent, child, transform = mine[s]
            assert (parent, child) == ("odom", prefix + "head")
            assert (theirs[s][0], prefix + theirs[s][1], theirs[s][2]) == mine[s]

    # the robots went their own ways: robot 2 toward its lane, robot 1 along the x axis
    def last_y(ns: str) -> float:
        poses = _by_stamp(two / ns.strip("/"), nm.robot_topic(ns, "head_pose"))
        return float(cdr_decode.decode_pose(poses[max(poses)]).position[1])

    assert last_y("/snake2") > last_y("/snake1")

    # snake-report: one robot of a bag of several, by --namespace, or the namespaces named
    both = tmp_path / "both"
    _merge_bags([two / "snake1", two / "snake2"], both)
    report = rp.executable("snake_study", "snake-report")
    done = subprocess.run([report, str(both), "--out", str(tmp_path / "r"), "--no-figures"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "the bag holds 2 robots, in namespaces /snake1, /snake2; choose one with " \
           "--namespace" in done.stderr, done.stderr
    done = subprocess.run([report, str(both), "--namespace", "/snake2", "--out",
                           str(tmp_path / "r2"), "--no-figures"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


def _merge_bags(bags, out) -> None:
    """One bag holding every topic of ``bags`` (a recording of several robots)."""
    from snake_bag import BagWriter, bag_info

    with BagWriter(out) as w:
        for bag in bags:
            info = bag_info(bag)
            for t in info["topics"]:
                if t["name"] == "/tf" and bag != bags[0]:
                    continue
                w.add_topic(t["name"], t["type"], t["offered_qos_profiles"])
        for bag in bags:
            for m in read_bag(bag):
                if m.topic == "/tf" and bag != bags[0]:
                    continue
                w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)

