#!/usr/bin/env python3
"""What one message of the loop costs in rclpy + Fast DDS, per transport and QoS.

One publisher (this process) sends a joint state of n = 10 (the simulator's ``joint_states``,
as CDR bytes from snake_msgs_py.cdr, ~400 bytes) at ``--rate-hz`` to ``--readers`` reader
processes, each a raw subscription on an EventsExecutor that only counts (the suite's nodes
read raw bytes the same way). Every configuration runs in this one process side by side,
alternating, ``--repeats`` times; printed per configuration (medians over the repeats):

* ``publish [us]``: median and p99 wall time of one ``Publisher.publish(bytes)`` (the writer's
  side of a period: Fast DDS writes synchronously in the calling thread);
* ``publish CPU [us]``: this process's CPU per message (all threads: the writer, Fast DDS's
  event and receive threads answering acknowledgements);
* ``reader CPU [us]``: a reader process's CPU per message received (executor, take, callback,
  Fast DDS's receive thread);
* ``received``: messages received / sent.

Configurations (``transport`` / ``qos``):

* ``localhost`` / ``reliable 1000``: what the suite runs: ROS_AUTOMATIC_DISCOVERY_RANGE=
  LOCALHOST, under which rmw_fastrtps keeps Fast DDS's built-in transports (shared memory and
  UDPv4; FASTDDS_BUILTIN_TRANSPORTS is not honoured there), QOS_STREAM_PUBLISHER;
* the same with ``reliable 10`` and ``best effort 10``;
* ``localhost async``: RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS (a Fast DDS thread sends);
* ``udp only`` and ``shm only``: a profile XML (written to a temporary directory) with
  ``useBuiltinTransports`` false and one UDPv4 (loopback) or shared-memory transport, plus
  UDPv4 on loopback for discovery in the shm case.

Nothing is asserted; a Markdown table is printed. Run from the repository root:

    PYTHONPATH=src/snake_msgs_py AMENT_PREFIX_PATH=$PWD/.venv .venv/bin/python \\
        bench/bench_publish.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))

import rosproc as rp  # noqa: E402

N_LINKS = 10

READER = textwrap.dedent("""
    import json, os, sys, time
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
    from sensor_msgs.msg import JointState
    rel, depth, stop_after = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("bench_reader")
    qos = QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE if rel == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT)
    count = [0, 0.0]
    def on_msg(data):
        if count[0] == 0:
            count[1] = time.process_time()
        count[0] += 1
    node.create_subscription(JointState, "bench_states", on_msg, qos, raw=True)
    ex = EventsExecutor()
    ex.add_node(node)
    print("READY", flush=True)
    deadline = time.monotonic() + stop_after
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    cpu = time.process_time() - count[1]
    print("RESULT " + json.dumps({"received": count[0], "cpu_s": cpu}), flush=True)
""")

UDP_ONLY = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com"><profiles>
  <transport_descriptors><transport_descriptor>
    <transport_id>udp_loopback</transport_id><type>UDPv4</type>
  </transport_descriptor></transport_descriptors>
  <participant profile_name="bench" is_default_profile="true"><rtps>
    <userTransports><transport_id>udp_loopback</transport_id></userTransports>
    <useBuiltinTransports>false</useBuiltinTransports>
  </rtps></participant>
</profiles></dds>
"""

SHM_ONLY = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com"><profiles>
  <transport_descriptors>
    <transport_descriptor><transport_id>shm</transport_id><type>SHM</type></transport_descriptor>
    <transport_descriptor><transport_id>udp</transport_id><type>UDPv4</type></transport_descriptor>
  </transport_descriptors>
  <participant profile_name="bench" is_default_profile="true"><rtps>
    <userTransports><transport_id>shm</transport_id><transport_id>udp</transport_id></userTransports>
    <useBuiltinTransports>false</useBuiltinTransports>
  </rtps></participant>
</profiles></dds>
"""


def configs(tmp: Path) -> list[dict]:
    (tmp / "udp.xml").write_text(UDP_ONLY)
    (tmp / "shm.xml").write_text(SHM_ONLY)
    base = {"SNAKE_FASTDDS_PROFILE": "0"}
    return [
        dict(name="localhost", qos=("reliable", 1000), env=dict(base)),
        dict(name="localhost", qos=("reliable", 10), env=dict(base)),
        dict(name="localhost", qos=("best_effort", 10), env=dict(base)),
        dict(name="localhost async", qos=("reliable", 1000),
             env=dict(base, RMW_FASTRTPS_PUBLICATION_MODE="ASYNCHRONOUS")),
        dict(name="udp only", qos=("reliable", 1000),
             env=dict(base, FASTRTPS_DEFAULT_PROFILES_FILE=str(tmp / "udp.xml"))),
        dict(name="shm only", qos=("reliable", 1000),
             env=dict(base, FASTRTPS_DEFAULT_PROFILES_FILE=str(tmp / "shm.xml"))),
    ]


def run_publisher(cfg: dict, domain_id: int, args) -> dict:
    """Child process body: publish and time (runs under cfg's environment)."""
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from snake_msgs_py.cdr import JointStateEncoder

    rel, depth = cfg["qos"]
    rclpy.init(domain_id=domain_id)
    node = rclpy.create_node("bench_writer")
    qos = QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE if rel == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT)
    pub = node.create_publisher(JointState, "bench_states", qos)
    enc = JointStateEncoder([f"joint_{i}" for i in range(N_LINKS - 1)] + ["head"])
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() < args.readers and time.monotonic() < deadline:
        time.sleep(0.01)
    matched = pub.get_subscription_count()
    time.sleep(0.5)  # let the readers' side of matching settle (not a discovery wait)
    period = 1.0 / args.rate_hz
    values = [0.1] * N_LINKS
    times = []
    cpu0 = time.process_time()
    t_next = time.perf_counter()
    for k in range(args.messages):
        data = enc.encode(k * 1_000_000, values, values, values)
        t0 = time.perf_counter()
        pub.publish(data)
        times.append(time.perf_counter() - t0)
        t_next += period
        left = t_next - time.perf_counter()
        if left > 0.0:
            time.sleep(left)  # no spinning: the process CPU is the messages' own
    cpu = time.process_time() - cpu0
    times.sort()
    node.destroy_node()
    rclpy.shutdown()
    return {"matched": matched, "publish_med_us": 1e6 * times[len(times) // 2],
            "publish_p99_us": 1e6 * times[int(0.99 * len(times))],
            "publish_cpu_us": 1e6 * cpu / args.messages}


def one_run(cfg: dict, args, log_dir: Path) -> dict:
    with rp.DomainLease(f"bench_publish.{cfg['name']}") as lease:
        env = rp.ros_env(lease.domain_id, **cfg["env"])
        rel, depth = cfg["qos"]
        stop_after = args.messages / args.rate_hz + 15.0
        readers = [subprocess.Popen([sys.executable, "-c", READER, rel, str(depth),
                                     str(stop_after)], env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.DEVNULL, text=True)
                   for _ in range(args.readers)]
        try:
            for r in readers:
                r.stdout.readline()  # READY
            child = subprocess.run(
                [sys.executable, __file__, "--child", json.dumps(cfg), str(lease.domain_id),
                 "--readers", str(args.readers), "--rate-hz", str(args.rate_hz),
                 "--messages", str(args.messages)],
                env=env, capture_output=True, text=True, timeout=stop_after + 30)
            out = json.loads(child.stdout.strip().splitlines()[-1])
            results = []
            for r in readers:
                line = ""
                for line in r.stdout:
                    if line.startswith("RESULT"):
                        break
                r.wait(timeout=stop_after + 5)
                results.append(json.loads(line.split(" ", 1)[1]))
        finally:
            for r in readers:
                if r.poll() is None:
                    r.kill()
        received = min(x["received"] for x in results)
        out["received"] = received / args.messages
        out["reader_cpu_us"] = statistics.median(
            1e6 * x["cpu_s"] / max(1, x["received"]) for x in results)
        return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--readers", type=int, default=2)
    p.add_argument("--rate-hz", type=float, default=1000.0)
    p.add_argument("--messages", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--quick", action="store_true", help="1000 messages, 2 repeats")
    p.add_argument("--child", nargs=2, metavar=("CFG", "DOMAIN"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(run_publisher(json.loads(args.child[0]), int(args.child[1]), args)))
        return 0
    if args.quick:
        args.messages, args.repeats = 1000, 2
    tmp = Path(tempfile.mkdtemp(prefix="bench_publish-"))
    cfgs = configs(tmp)
    runs: dict[int, list[dict]] = {i: [] for i in range(len(cfgs))}
    start = time.strftime("%Y-%m-%d %H:%M")
    load0 = os.getloadavg()[0]
    for _ in range(args.repeats):
        for i, cfg in enumerate(cfgs):  # alternating: each repeat runs every configuration
            try:
                runs[i].append(one_run(cfg, args, tmp))
            except Exception as exc:  # a configuration that fails is reported, not fatal
                print(f"{cfg['name']} {cfg['qos']}: failed: {exc}", file=sys.stderr)
    print(f"\nbench_publish, {start}, load {load0:.2f} at the start; joint_states n = "
          f"{N_LINKS} as CDR bytes, {args.rate_hz:g} Hz, {args.messages} messages, "
          f"{args.readers} reader processes, medians of {args.repeats} alternating repeats\n")
    print("| transport | qos | matched | publish median / p99 [us] | publish CPU [us] "
          "| reader CPU [us] | received |")
    print("|---|---|---|---|---|---|---|")
    for i, cfg in enumerate(cfgs):
        rs = runs[i]
        if not rs:
            print(f"| {cfg['name']} | {cfg['qos'][0]} {cfg['qos'][1]} | failed | | | | |")
            continue

        med = {key: statistics.median(r[key] for r in rs)
               for key in ("publish_med_us", "publish_p99_us", "publish_cpu_us", "reader_cpu_us")}
        matched = min(r["matched"] for r in rs)
        print(f"| {cfg['name']} | {cfg['qos'][0]} {cfg['qos'][1]} | {matched} "
              f"| {med['publish_med_us']:.1f} / {med['publish_p99_us']:.1f} "
              f"| {med['publish_cpu_us']:.1f} | {med['reader_cpu_us']:.1f} "
              f"| {100 * min(r['received'] for r in rs):.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
