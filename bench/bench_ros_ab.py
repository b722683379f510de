#!/usr/bin/env python3
"""Two installs of the suite side by side: bench_ros.run_world alternating between prefixes.

For "no worse than before" checks: build the other commit's install (e.g. ``git worktree add
../old <commit>`` and ``make -C ../old venv``), then

    AMENT_PREFIX_PATH=$PWD/.venv .venv/bin/python bench/bench_ros_ab.py \\
        --prefix new=$PWD/.venv --prefix old=$PWD/../old/.venv --rounds 3

Each round runs every prefix once (in turn, so slow drifts of the machine hit both), with the
nodes of that prefix (its ``lib/<pkg>/<exe>`` through AMENT_PREFIX_PATH), the bench's observer
and this process unchanged. Default: separate processes, free running at 100 Hz, n = 10, with
the recorder (``--no-record`` without). Prints one row per run and the medians per prefix.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))
sys.path.insert(0, str(REPO / "test"))

import bench_ros  # noqa: E402

KEYS = ("rtf", "latency_median_ms", "latency_p99_ms", "answered", "deadline_misses",
        "jitter_p99_ms", "us_sim", "us_controller")


def parse_prefixes(parser: argparse.ArgumentParser, items: list[str],
                   executable: str) -> list[tuple[str, str]]:
    """``NAME=PATH`` items as ``(name, path)``; an install without ``lib/<executable>`` is
    a parser error naming it."""
    prefixes = []
    for item in items:
        name, _, path = item.partition("=")
        if not path or not (Path(path) / "lib" / executable).exists():
            parser.error(f"--prefix {item!r}: no lib/{executable} under {path!r}")
        prefixes.append((name, path))
    return prefixes


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--prefix", action="append", required=True, metavar="NAME=PATH",
                   help="an install prefix (a venv made by make venv), named")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--control-hz", type=float, default=100.0)
    p.add_argument("--window-s", type=float, default=15.0)
    p.add_argument("--no-record", action="store_true")
    args = p.parse_args(argv)
    prefixes = parse_prefixes(p, args.prefix, "snake_sim/simulator")
    print(f"# bench_ros_ab ({os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}, "
          f"{time.strftime('%Y-%m-%d %H:%M')}): separate processes, free running, "
          f"{args.control_hz:g} Hz, n = 10, recorder {'off' if args.no_record else 'on'}, "
          f"{args.window_s:g} s windows\n")
    print("| round | install | " + " | ".join(KEYS) + " | bag / expected |")
    print("|---|---|" + "---|" * (len(KEYS) + 1))
    results: dict[str, list] = {name: [] for name, _ in prefixes}
    for k in range(args.rounds):
        for name, path in prefixes:
            os.environ["AMENT_PREFIX_PATH"] = path
            r = bench_ros.run_safely(control_hz=args.control_hz, window_s=args.window_s,
                                     warmup_s=2.0, record=not args.no_record,
                                     label=f"{name}-{k}")
            results[name].append(r)
            print(f"| {k + 1} | {name} | "
                  + " | ".join(f"{getattr(r, key):.3f}" for key in KEYS)
                  + f" | {r.bag_states} / {r.bag_expected} |", flush=True)
    print("\nmedians:\n")
    print("| install | " + " | ".join(KEYS) + " |")
    print("|---|" + "---|" * len(KEYS))
    for name, rows in results.items():
        print(f"| {name} | " + " | ".join(
            f"{statistics.median(getattr(r, key) for r in rows):.3f}" for key in KEYS) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
