#!/usr/bin/env python3
"""Throughput of the recorder (snake-record) and timing accuracy of snake-replay, over DDS.

Three measurements, each with real processes on their own ROS_DOMAIN_ID (137-139, loopback);
nothing is asserted, the tables are printed (and go into docs/bags.md):

1. ``suite``: simulator (free_running, real-time factor 1), controller and manipulability
   nodes with config/snake.yaml, and the recorder, for ``--suite-s`` seconds of wall time.
   Per topic: messages recorded, and messages expected: one per control period of sim time
   between the topic's first and last recorded stamp (a node that starts late, e.g. the
   controller before the goal, is not counted as loss); ``missing`` = stamps in that range
   that are not in the bag (a node that skips a state counts here too). Header-less topics
   (side_forces, manipulability*) are compared with the joint_states span by count.
2. ``flood``: one publisher process sends ~200-byte messages (std_msgs/Float64MultiArray of
   22 doubles, numbered) on one topic at 1k, 2k, 5k, 10k msg/s for ``--flood-s`` seconds
   each (reliable, keep-last 1000); loss = published - recorded, per rate, and the highest
   rate recorded without loss.
3. ``replay``: a bag of 100 Hz messages (``--replay-s`` seconds) is replayed into a
   subscriber in this process; for each message, the offset of its DDS source timestamp
   (when the replay published it) and of its reception from the intended time (the first
   message's time + the log-time difference): median, p90, p99 and max [ms].

    PYTHONPATH=test AMENT_PREFIX_PATH=$PWD/.venv \\
        .venv/bin/python bench/bench_record.py            # ~1.5 min
    ... bench/bench_record.py --only flood --flood-rates 1000 20000
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SRC = [ROOT / "src" / p for p in ("snake_model", "snake_bag", "snake_msgs_py", "snake_node_kit",
                                  "snake_sim", "snake_controller", "snake_tools", "snake_study",
                                  "snake_bringup")]
CONFIG = ROOT / "config" / "snake.yaml"
DOMAINS = {"suite": 137, "flood": 138, "replay": 139}
#: Topics with one message per state (control period): the simulator's, the controller's
#: command and the manipulability node's outputs.
PER_STATE = ("/clock", "/joint_states", "/head_pose", "/head_twist", "/side_forces",
             "/joint_commands", "/manipulability", "/manipulability_detail", "/alpha_m")


def env_for(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join(str(p) for p in SRC))
    return env


def start(args: list[str], domain: int, log: Path) -> subprocess.Popen:
    with open(log, "wb") as out:
        return subprocess.Popen([sys.executable, *args], stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env_for(domain))


def stop(proc: subprocess.Popen, timeout: float = 20.0) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def wait_for(text: str, log: Path, proc: subprocess.Popen, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in log.read_text(errors="replace"):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"no {text!r} in {log}:\n{log.read_text(errors='replace')}")
        time.sleep(0.05)


# ------------------------------------------------------------------------------ 1. suite


def bench_suite(tmp: Path, seconds: float) -> dict:
    import yaml
    from rclpy.serialization import deserialize_message

    from snake_bag import bag_info, read_bag
    from snake_msgs_py import conversions as cx
    from snake_msgs_py.conversions import message_class

    d = DOMAINS["suite"]
    bag = tmp / "suite"
    # A node-specific value in the params file wins over -p: edit a copy of the file instead.
    config = yaml.safe_load(CONFIG.read_text())
    config["simulator"]["ros__parameters"]["mode"] = "free_running"
    free = tmp / "snake-free-running.yaml"
    free.write_text(yaml.safe_dump(config))
    params = ["--ros-args", "--params-file", str(free)]
    sim_time = ["-p", "use_sim_time:=true"]
    rec = start(["-m", "snake_tools.recorder", "-o", str(bag), *params, *sim_time,
                 "-p", "discovery_period_s:=0.1"], d, tmp / "suite-recorder.log")
    nodes = [
        start(["-m", "snake_sim.node", *params], d, tmp / "suite-sim.log"),
        start(["-m", "snake_controller.node", *params, *sim_time], d, tmp / "suite-ctl.log"),
        start(["-m", "snake_controller.manipulability_node", *params, *sim_time], d,
              tmp / "suite-man.log"),
    ]
    for topic in ("/joint_commands", "/joint_states", "/alpha_m"):
        wait_for(f"{topic}: 1 publisher(s) matched", tmp / "suite-recorder.log", rec)
    # the latched goal, from a small publisher process that stays up
    pub = start(["-c", textwrap.dedent("""
        import signal, rclpy
        from rclpy.signals import SignalHandlerOptions
        from snake_msgs_py import conventions as cv, conversions as cx
        from nav_msgs.msg import Path
        stop = []
        signal.signal(signal.SIGINT, lambda *a: stop.append(1))
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        n = rclpy.create_node("bench_goal")
        p = n.create_publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        p.publish(cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]]))
        while not stop:
            rclpy.spin_once(n, timeout_sec=0.1)
        """)], d, tmp / "suite-goal.log")
    # An independent observer of the nodes' outputs: a stamp missing here too was never sent
    # (the node skipped that state), not lost by the recorder.
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from rclpy.signals import SignalHandlerOptions

    ctx = Context()
    rclpy.init(context=ctx, domain_id=d, signal_handler_options=SignalHandlerOptions.NO)
    obs = rclpy.create_node("bench_observer", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(obs)
    observed: dict[str, set[int]] = {"/joint_commands": set(), "/alpha_m": set()}
    for topic in observed:
        cls = message_class({"/joint_commands": "sensor_msgs/msg/JointState",
                             "/alpha_m": "geometry_msgs/msg/Vector3Stamped"}[topic])

        def on_msg(data: bytes, topic: str = topic, cls: type = cls) -> None:
            observed[topic].add(cx.time_ns(deserialize_message(data, cls).header.stamp))

        obs.create_subscription(cls, topic, on_msg, QoSProfile(depth=1000), raw=True)
    end = time.monotonic() + seconds  # the measured run (wall time)
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    for p in [*nodes, pub]:
        stop(p)
    stop(rec)
    obs.destroy_node()
    rclpy.try_shutdown(context=ctx)
    info = bag_info(bag)
    types = {t["name"]: t["type"] for t in info["topics"]}
    stamps: dict[str, list[int]] = {}
    counts: dict[str, int] = {}
    for m in read_bag(bag):
        counts[m.topic] = counts.get(m.topic, 0) + 1
        msg = deserialize_message(m.data, message_class(types[m.topic]))
        if m.topic == "/clock":
            stamps.setdefault(m.topic, []).append(cx.time_ns(msg.clock))
        elif hasattr(msg, "header"):
            stamps.setdefault(m.topic, []).append(cx.time_ns(msg.header.stamp))
    period = 10_000_000
    js = sorted(set(stamps.get("/joint_states", [])))
    span = (js[-1] - js[0]) // period + 1 if js else 0
    rows = []
    for topic in sorted(counts):
        got = counts[topic]
        distinct = len(set(stamps[topic])) if topic in stamps else None
        expected = span if topic in PER_STATE else None  # markers, diagnostics, goal: no
        # stamped topics: stamps of the recorded span not in the bag; others: count difference
        if expected is None:
            missing = None
        elif distinct is not None:  # gaps between its own first and last stamp
            mine = set(stamps[topic])
            missing = len(set(range(min(mine), max(mine) + 1, period)) - mine)
            expected = (max(mine) - min(mine)) // period + 1
        else:
            missing = expected - got
        row = {"topic": topic, "recorded": got, "distinct_stamps": distinct,
               "expected": expected, "missing": missing, "missing_not_sent": None}
        if topic in observed and distinct is not None and observed[topic]:
            mine = set(stamps[topic])
            lo, hi = max(min(mine), min(observed[topic])), min(max(mine), max(observed[topic]))
            gaps = set(range(min(mine), max(mine) + 1, period)) - mine
            row["missing_not_sent"] = len({g for g in gaps if lo <= g <= hi}
                                          - observed[topic])
        rows.append(row)
    return {"wall_s": seconds, "sim_span_s": span * period * 1e-9, "rows": rows,
            "messages": info["message_count"], "size_bytes": info["size_bytes"],
            "rate_msg_per_s": info["message_count"] / seconds}


# ------------------------------------------------------------------------------ 2. flood

_FLOOD_PUBLISHER = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray
    rates = [float(r) for r in sys.argv[1].split(",")]
    seconds = float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("flood")
    pub = node.create_publisher(Float64MultiArray, "/flood",
                                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(1.0)  # both sides of the match settled
    msg = Float64MultiArray(data=[0.0] * 22)
    for phase, rate in enumerate(rates):
        n = int(rate * seconds)
        t0 = time.monotonic()
        for i in range(n):
            target = t0 + i / rate
            while time.monotonic() < target:
                pass
            msg.data[0] = float(phase)
            msg.data[1] = float(i)
            pub.publish(msg)
        took = time.monotonic() - t0
        print(f"phase {phase} rate {rate:g} sent {n} in {took:.3f} s", flush=True)
        time.sleep(1.5)  # let the recorder drain
    pub.wait_for_all_acked()
    node.destroy_node()
    rclpy.shutdown()
""")


def bench_flood(tmp: Path, rates: list[float], seconds: float) -> dict:
    import struct

    from snake_bag import read_bag

    d = DOMAINS["flood"]
    bag = tmp / "flood"
    rec = start(["-m", "snake_tools.recorder", "-o", str(bag), "--topics", "/flood",
                 "--ros-args", "-p", "discovery_period_s:=0.1"], d, tmp / "flood-recorder.log")
    wait_for("recording", tmp / "flood-recorder.log", rec)
    pub = start(["-c", _FLOOD_PUBLISHER, ",".join(str(r) for r in rates), str(seconds)], d,
                tmp / "flood-pub.log")
    pub.wait(timeout=60 + len(rates) * (seconds + 3))
    stop(rec)
    sent = {}
    for line in (tmp / "flood-pub.log").read_text().splitlines():
        if line.startswith("phase"):
            parts = line.split()
            sent[int(parts[1])] = (int(parts[5]), float(parts[7]))
    got: dict[int, set[int]] = {}
    size = None
    for m in read_bag(bag):
        # CDR: 4-byte header, layout (dim seq len 0, data_offset), data length, doubles
        phase, index = struct.unpack_from("<dd", m.data, len(m.data) - 22 * 8)
        got.setdefault(int(phase), set()).add(int(index))
        size = len(m.data)
    rows = []
    for phase, rate in enumerate(rates):
        n, took = sent.get(phase, (0, float("nan")))
        rec_n = len(got.get(phase, ()))
        rows.append({"rate_msg_per_s": rate, "achieved_msg_per_s": n / took if took else None,
                     "published": n, "recorded": rec_n, "lost": n - rec_n})
    ok = [r["rate_msg_per_s"] for r in rows if r["lost"] == 0 and r["published"] > 0]
    return {"message_bytes": size, "seconds_per_rate": seconds, "rows": rows,
            "highest_lossless_msg_per_s": max(ok) if ok else None}


# ------------------------------------------------------------------------------ 3. replay


def bench_replay(tmp: Path, seconds: float) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import serialize_message
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    from snake_bag import BagWriter
    from snake_msgs_py import conventions as cv
    from snake_msgs_py import conversions as cx

    d = DOMAINS["replay"]
    bag = tmp / "replay-src"
    n = int(seconds * 100)
    t0 = 1_000_000_000
    with BagWriter(bag, flush_period_s=None) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState", [cv.QOS_STATE])
        names = cv.joint_names(10)
        for k in range(n):
            t = t0 + k * 10_000_000
            msg = cx.joint_state_msg(t, names, [0.1] * 9, [0.2] * 9, [0.3] * 9)
            w.write("/joint_states", serialize_message(msg), t)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=d, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("replay_timing", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got: list[tuple[int, int, int]] = []  # stamp, source, received [ns]

    def on_msg(data: bytes, info: dict) -> None:
        from rclpy.serialization import deserialize_message

        stamp = cx.time_ns(deserialize_message(data, JointState).header.stamp)
        got.append((stamp, info["source_timestamp"], info["received_timestamp"]))

    node.create_subscription(JointState, "/joint_states", on_msg, cv.QOS_STATE, raw=True)
    play = start(["-m", "snake_tools.replay", str(bag), "--wait-subscribers", "1"], d,
                 tmp / "replay.log")
    deadline = time.monotonic() + seconds + 60
    while play.poll() is None and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.01)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    stop(play)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    arr = np.array(sorted(got), dtype=np.int64)
    intended = arr[:, 0] - arr[0, 0]
    out = {"messages": n, "received": len(got), "rate_hz": 100.0}
    for key, col in (("publish", 1), ("receive", 2)):
        offset_ms = ((arr[:, col] - arr[0, col]) - intended) * 1e-6
        a = np.abs(offset_ms)
        out[key] = {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)),
                    "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max())}
    latency = (arr[:, 2] - arr[:, 1]) * 1e-6
    out["dds_latency_ms"] = {"median": float(np.median(latency)),
                             "p99": float(np.percentile(latency, 99))}
    return out


# ------------------------------------------------------------------------------ main


def conditions() -> dict:
    load = os.getloadavg()
    return {"date": time.strftime("%Y-%m-%d %H:%M %Z"), "machine": platform.machine(),
            "cpus": os.cpu_count(), "python": platform.python_version(),
            "loadavg_1_5_15": [round(x, 2) for x in load]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=("suite", "flood", "replay"), nargs="+", default=None)
    ap.add_argument("--suite-s", type=float, default=20.0, help="suite run, wall [s]")
    ap.add_argument("--flood-s", type=float, default=3.0, help="seconds per flood rate")
    ap.add_argument("--flood-rates", type=float, nargs="+", default=[1000, 2000, 5000, 10000])
    ap.add_argument("--replay-s", type=float, default=10.0, help="replayed bag length [s]")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)
    which = args.only or ["suite", "flood", "replay"]
    results: dict = {"conditions": conditions()}
    with tempfile.TemporaryDirectory(prefix="bench_record_") as tmpdir:
        tmp = Path(tmpdir)
        if "suite" in which:
            s = results["suite"] = bench_suite(tmp, args.suite_s)
            print(f"\n## suite, free running, {s['wall_s']:g} s wall ({s['sim_span_s']:.2f} s "
                  f"sim), {s['messages']} messages, {s['rate_msg_per_s']:.0f} msg/s, "
                  f"{s['size_bytes'] / 1024:.0f} KiB")
            print("| topic | recorded | distinct stamps | expected | missing | of which never "
                  "sent (observer) |")
            print("|---|---|---|---|---|---|")
            for r in s["rows"]:
                never = r["missing_not_sent"]
                print(f"| `{r['topic']}` | {r['recorded']} | {r['distinct_stamps'] or '-'} | "
                      f"{r['expected'] or '-'} | {'-' if r['missing'] is None else r['missing']} "
                      f"| {'-' if never is None else never} |")
        if "flood" in which:
            f = results["flood"] = bench_flood(tmp, args.flood_rates, args.flood_s)
            print(f"\n## flood, {f['message_bytes']} B messages, {f['seconds_per_rate']:g} s "
                  "per rate")
            print("| rate [msg/s] | achieved | published | recorded | lost |")
            print("|---|---|---|---|---|")
            for r in f["rows"]:
                ach = r["achieved_msg_per_s"]
                print(f"| {r['rate_msg_per_s']:.0f} | {ach:.0f} | {r['published']} | "
                      f"{r['recorded']} | {r['lost']} |")
            print(f"highest rate without loss: {f['highest_lossless_msg_per_s']}")
        if "replay" in which:
            r = results["replay"] = bench_replay(tmp, args.replay_s)
            print(f"\n## replay timing, {r['messages']} messages at 100 Hz "
                  f"({r['received']} received)")
            print("| offset from intended | median [ms] | p90 | p99 | max |")
            print("|---|---|---|---|---|")
            for key in ("publish", "receive"):
                v = r[key]
                print(f"| {key} | {v['median_ms']:.3f} | {v['p90_ms']:.3f} | "
                      f"{v['p99_ms']:.3f} | {v['max_ms']:.3f} |")
            print(f"DDS latency median {r['dds_latency_ms']['median']:.3f} ms, "
                  f"p99 {r['dds_latency_ms']['p99']:.3f} ms")
    print(f"\nconditions: {json.dumps(results['conditions'])}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
