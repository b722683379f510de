#!/usr/bin/env python3
"""Write speed and file size of snake_bag.BagWriter per chunk compression (no DDS).

Traffic (``--seconds`` of it, default 10 s, n = 10 links): at 100 Hz joint_states (9 joints),
joint_commands, head_pose, head_twist, side_forces (10), /clock, manipulability,
manipulability_detail (8) and alpha_m; markers (MarkerArray of 12 markers) at 10 Hz. Values
follow seeded random walks. Messages are serialized with rclpy beforehand, so only the writer
is timed (BagWriter construction to close, metadata.yaml included). The writer is flushed
every 0.2 s of traffic time, as its flush thread does during recording (``flush_period_s=None``
here, so the timing is deterministic). Also: 20000 messages of 196 bytes
(Float64MultiArray of 22 doubles) on one topic, 5 kHz of log time.

Median of ``--rounds`` rounds (default 5); the order of the compressions rotates per round.
Reported: messages per second written, file size and its ratio to the payload bytes.

Per-message cost at the real-time edge (``--period``, also part of the default run): one
period's 9 messages of the suite traffic above (12-372 B, mean 131 B; no markers) per 1 ms of
log time, 5000 periods, zstd, the bag flushed every 200 periods (0.2 s, as the flush thread
does; not timed). Timed: the write calls of each 200-period block, as ``write()`` per message
and as one ``write_many()`` per period, through BagWriter's chunk builder ("new") and through
mcap's ``Writer.add_message`` ("old", ``_fast_path = False``), all in one process, variants
interleaved per repeat; the median over ``--repeats`` repeats (default 7) of wall time and of
thread CPU time per message.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_bag.py [--period]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

from snake_bag import BagWriter

T0 = 1_700_000_000_000_000_000  # [ns]
COMPRESSIONS = ("zstd", "lz4", "none")
TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/joint_commands": "sensor_msgs/msg/JointState",
    "/head_pose": "geometry_msgs/msg/PoseStamped",
    "/head_twist": "geometry_msgs/msg/TwistStamped",
    "/side_forces": "std_msgs/msg/Float64MultiArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/manipulability": "std_msgs/msg/Float64",
    "/manipulability_detail": "std_msgs/msg/Float64MultiArray",
    "/alpha_m": "geometry_msgs/msg/Vector3Stamped",
    "/markers": "visualization_msgs/msg/MarkerArray",
    "/small": "std_msgs/msg/Float64MultiArray",
}


def _walk(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    return np.cumsum(rng.normal(0.0, 0.01, (n, k)), axis=0)


def suite_traffic(rng: np.random.Generator, seconds: float) -> list[tuple[str, bytes, int]]:
    """(topic, cdr bytes, log time ns) of suite-like traffic, in log-time order."""
    n = int(seconds * 100)
    phi, tau, f, det = _walk(rng, n, 9), _walk(rng, n, 9), _walk(rng, n, 10), _walk(rng, n, 8)
    names = [f"joint_{i}" for i in range(1, 10)]
    out = []
    for i in range(n):
        t = T0 + i * 10_000_000
        sec, nsec = divmod(t, 1_000_000_000)
        js = JointState(name=names, position=phi[i].tolist(),
                        velocity=(phi[i] * 0.5).tolist(), effort=tau[i].tolist())
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
        # every trailing array filled: rclpy pads empty trailing float arrays (docs/bags.md)
        cmd = JointState(name=names, effort=tau[i].tolist(), position=[0.0] * 9,
                         velocity=[0.0] * 9)
        pose = PoseStamped()
        pose.header.frame_id = "odom"
        pose.pose.position.x = float(phi[i, 0])
        pose.pose.orientation.w = 1.0
        twist = TwistStamped()
        twist.header.frame_id = "odom"
        twist.twist.linear.x = float(phi[i, 1])
        forces = Float64MultiArray(data=f[i].tolist())
        forces.layout.dim = [MultiArrayDimension(label="wheel", size=10, stride=10)]
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        detail = Float64MultiArray(data=det[i].tolist())
        alpha = Vector3Stamped()
        alpha.header.frame_id = "odom"
        alpha.vector.x = float(det[i, 4])
        msgs = [("/joint_states", js), ("/joint_commands", cmd), ("/head_pose", pose),
                ("/head_twist", twist), ("/side_forces", forces), ("/clock", clock),
                ("/manipulability", Float64(data=float(det[i, 0]))),
                ("/manipulability_detail", detail), ("/alpha_m", alpha)]
        if i % 10 == 0:
            markers = MarkerArray(markers=[Marker(ns="links", id=k, type=Marker.CYLINDER)
                                           for k in range(12)])
            for k, m in enumerate(markers.markers):
                m.header.frame_id = "odom"
                m.pose.position.x = float(phi[i, k % 9])
                m.scale.x = 0.1
                m.color.a = 1.0
            msgs.append(("/markers", markers))
        for j, (topic, msg) in enumerate(msgs):
            out.append((topic, serialize_message(msg), t + j * 1000))
    return out


def small_traffic(rng: np.random.Generator, count: int) -> list[tuple[str, bytes, int]]:
    return [("/small", serialize_message(Float64MultiArray(data=rng.normal(size=22).tolist())),
             T0 + i * 200_000) for i in range(count)]


def write_once(msgs, compression: str, flush_every_ns: int, root: Path) -> tuple[float, int]:
    """Messages per second and total file size of one bag written from ``msgs``."""
    folder = Path(tempfile.mkdtemp(dir=root)) / "b"
    t0 = time.perf_counter()
    writer = BagWriter(folder, compression=compression, flush_period_s=None)
    for topic in sorted({m[0] for m in msgs}):
        writer.add_topic(topic, TYPES[topic])
    next_flush = msgs[0][2] + flush_every_ns
    for topic, data, t in msgs:
        if flush_every_ns and t >= next_flush:
            writer.flush()
            next_flush += flush_every_ns
        writer.write(topic, data, t)
    writer.close()
    elapsed = time.perf_counter() - t0
    size = sum(p.stat().st_size for p in folder.glob("*.mcap"))
    shutil.rmtree(folder.parent)
    return len(msgs) / elapsed, size


class _OldPathBagWriter(BagWriter):
    """Every message through mcap's Writer.add_message (BagWriter before its chunk builder)."""

    _fast_path = False


PERIOD_VARIANTS = {
    "old write()": (_OldPathBagWriter, False),
    "old write_many()": (_OldPathBagWriter, True),
    "new write()": (BagWriter, False),
    "new write_many()": (BagWriter, True),
}


def period_once(period, cls, many: bool, periods: int, root: Path) -> tuple[float, float]:
    """Wall and thread CPU seconds per message of ``periods`` periods of ``period`` messages."""
    folder = Path(tempfile.mkdtemp(dir=root)) / "b"
    writer = cls(folder, flush_period_s=None)
    for topic, _, _ in period:
        writer.add_topic(topic, TYPES[topic])
    per = [(topic, data, t - period[0][2]) for topic, data, t in period]
    wall = cpu = 0.0
    block = 200  # 0.2 s of 1 kHz periods between flushes
    for start in range(0, periods, block):
        stamps = [T0 + p * 1_000_000 for p in range(start, min(start + block, periods))]
        w0, c0 = time.perf_counter(), time.thread_time()
        if many:
            for s in stamps:
                writer.write_many([(topic, data, s + o, s + o + 7) for topic, data, o in per])
        else:
            write = writer.write
            for s in stamps:
                for topic, data, o in per:
                    write(topic, data, s + o, s + o + 7)
        wall += time.perf_counter() - w0
        cpu += time.thread_time() - c0
        writer.flush()
    writer.close()
    shutil.rmtree(folder.parent)
    n = periods * len(period)
    return wall / n, cpu / n


def period_cost(rng: np.random.Generator, periods: int, repeats: int, root: Path) -> None:
    period = [m for m in suite_traffic(rng, 0.01) if m[0] != "/markers"]
    sizes = [len(d) for _, d, _ in period]
    print(f"\nper-message cost, {len(period)} messages per period ({min(sizes)}-{max(sizes)} B, "
          f"mean {sum(sizes) / len(sizes):.0f} B) x {periods} periods, zstd, median of "
          f"{repeats} repeats")
    results: dict[str, list[tuple[float, float]]] = {k: [] for k in PERIOD_VARIANTS}
    names = list(PERIOD_VARIANTS)
    for r in range(repeats):
        for name in names[r % len(names):] + names[:r % len(names)]:
            cls, many = PERIOD_VARIANTS[name]
            results[name].append(period_once(period, cls, many, periods, root))
    base = statistics.median(c for _, c in results["old write()"])
    print("| path | wall [us/msg] (median) | min | CPU [us/msg] (median) | min | "
          "CPU vs old write() |\n|---|---|---|---|---|---|")
    for name, runs in results.items():
        walls, cpus = [w * 1e6 for w, _ in runs], [c * 1e6 for _, c in runs]
        print(f"| {name} | {statistics.median(walls):.2f} | {min(walls):.2f} | "
              f"{statistics.median(cpus):.2f} | {min(cpus):.2f} | "
              f"{base * 1e6 / statistics.median(cpus):.2f}x |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="suite traffic length [s]")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--period", action="store_true",
                    help="only the per-message cost at the real-time edge")
    ap.add_argument("--periods", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    if args.period:
        root = Path(tempfile.mkdtemp(prefix="bench_bag_"))
        try:
            period_cost(rng, args.periods, args.repeats, root)
        finally:
            shutil.rmtree(root)
        return 0
    suite = suite_traffic(rng, args.seconds)
    small = small_traffic(rng, 20000)
    payload = sum(len(d) for _, d, _ in suite)
    print(f"suite traffic: {len(suite)} messages over {args.seconds:g} s, {payload} payload "
          f"bytes, mean {payload / len(suite):.0f} B; small messages {len(small[0][1])} B")
    root = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    try:
        cases = (("suite, flush every 0.2 s", suite, 200_000_000),
                 ("suite, no flush", suite, 0),
                 ("196 B x 20000 (5 kHz), flush every 0.2 s", small, 200_000_000))
        for label, msgs, flush in cases:
            results: dict[str, list[tuple[float, int]]] = {c: [] for c in COMPRESSIONS}
            for r in range(args.rounds):
                order = COMPRESSIONS[r % 3:] + COMPRESSIONS[:r % 3]
                for c in order:
                    results[c].append(write_once(msgs, c, flush, root))
            total = sum(len(d) for _, d, _ in msgs)
            print(f"\n{label}\n| compression | msg/s (median) | min | max | file [KiB] | "
                  "file / payload |\n|---|---|---|---|---|---|")
            for c, runs in results.items():
                rates = [x[0] for x in runs]
                size = runs[0][1]
                print(f"| {c} | {statistics.median(rates):.0f} | {min(rates):.0f} | "
                      f"{max(rates):.0f} | {size / 1024:.1f} | {size / total:.3f} |")
        period_cost(rng, args.periods, args.repeats, root)
    finally:
        shutil.rmtree(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
