#!/usr/bin/env python3
"""The real-time mode of two installs side by side: bench_realtime.run_realtime alternating.

For "cheaper than before" checks of the loop process and the edge: build the other commit's
install (``git worktree add ../old <commit>`` and ``make -C ../old venv``), then

    AMENT_PREFIX_PATH=$PWD/.venv .venv/bin/python bench/bench_realtime_ab.py \\
        --prefix new=$PWD/.venv --prefix old=$PWD/../old/.venv --rounds 3

Each round runs every prefix once, in turn (so slow drifts of the machine hit both), the same
``snake-realtime`` run of that prefix (its ``lib/snake_bringup/snake-realtime``): 1 kHz, n = 10,
free running, every period recorded, 100 Hz publishing, SCHED_FIFO 50 where allowed. Prints
one row per run, then per prefix the medians of the CPU per period [us] of the loop process
(physics, control, hand-off, all) and of the edge process (recording, publishing, all), the
late periods and the real-time factor, and the ratios to the first prefix. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))
sys.path.insert(0, str(REPO / "test"))

import bench_realtime  # noqa: E402
import bench_ros_ab  # noqa: E402

KEYS = ("us_physics", "us_control", "us_handoff", "us_loop", "us_record", "us_publish",
        "us_edge", "late_pct", "rtf")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--prefix", action="append", required=True, metavar="NAME=PATH",
                   help="an install prefix (a venv made by make venv), named")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--duration-s", type=float, default=10.0, help="sim seconds per run")
    p.add_argument("--rt-priority", type=int, default=50)
    p.add_argument("--qos", action="store_true", help="--cpu-latency-qos in every run")
    args = p.parse_args(argv)
    prefixes = bench_ros_ab.parse_prefixes(p, args.prefix, "snake_bringup/snake-realtime")
    print(f"# bench_realtime_ab ({platform.node()}, {os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.2f}, {time.strftime('%Y-%m-%d %H:%M')}, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')})\n")
    print("| round | prefix | " + " | ".join(KEYS) + " |")
    print("|---" * (len(KEYS) + 2) + "|")
    rows: dict[str, list[dict]] = {name: [] for name, _ in prefixes}
    for rnd in range(args.rounds):
        for name, path in prefixes:
            os.environ["AMENT_PREFIX_PATH"] = path
            r = bench_realtime.safely(bench_realtime.run_realtime, control_hz=1000.0,
                                      duration_s=args.duration_s, rt_priority=args.rt_priority,
                                      qos=args.qos, label=f"{name}.{rnd}")
            if "error" in r:
                print(f"| {rnd} | {name} | error: {r['error'][:200]} |")
                continue
            rows[name].append(r)
            print(f"| {rnd} | {name} | " + " | ".join(f"{r[k]:.3f}" for k in KEYS) + " |",
                  flush=True)
    print("\nmedians per prefix, and the ratio to the first prefix:\n")
    print("| prefix | " + " | ".join(KEYS) + " |")
    print("|---" * (len(KEYS) + 1) + "|")
    base = None
    for name, _ in prefixes:
        if not rows[name]:
            continue
        med = {k: statistics.median(r[k] for r in rows[name]) for k in KEYS}
        base = base or med
        print(f"| {name} | " + " | ".join(
            f"{med[k]:.2f}" + (f" ({med[k] / base[k]:.2f}x)" if base[k] else "")
            for k in KEYS) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
