#!/usr/bin/env python3
"""Throughput of snake-sweep on a local Dask cluster, and the engine's overhead per task.

Workload: ``--runs`` runs (default 12) of the proposed controller, ``--duration`` (default
10 s) of simulated time each, the default setup with the look-ahead varied per run (so every
task is a distinct run), submitted as :func:`snake_study.sweep_task.run_point` tasks.

For 1 and 2 workers (processes of a loopback LocalCluster, one thread each, started as
``snake-sweep`` starts it: :func:`snake_study.sweep.connect`), after a warm-up task on
every worker, it times from the first submit to the last result:

* runs per minute and the speed-up of 2 workers over 1;
* per task: the run itself (``run_s``, the closed loop as summary.json's ``wall_s``), the
  whole task on the worker (``task_s``: setup, run, summary, windows) and the engine's share
  = wall x workers / runs - task_s (scheduling, serialisation, transfer, waiting);
* the round trip of an empty task (submit -> result), the engine's fixed cost.

Numba's cache is warmed in this process first, as ``snake-sweep`` does. Start it from the
repository root with the suite installed in .venv::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_sweep.py [--runs N] [--duration S]

The speed-up is only meaningful on an otherwise idle machine (2 cores here); the output
says the load average at the start and the end.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from snake_study.sweep import connect
from snake_study.sweep_task import run_point, warm_up


def _noop() -> None:
    return None


def measure(workers: int, runs: int, duration_s: float) -> dict[str, float]:
    """Time ``runs`` tasks on a LocalCluster of ``workers``; returns the figures above."""
    client, cluster = connect(None, workers, 30.0)
    try:
        client.wait_for_workers(workers, timeout=60)
        # one warm task per worker: imports and the numba cache load are not timed
        warm = [client.submit(run_point, {}, "proposed", 0.05, (), pure=False,
                              workers=[w], allow_other_workers=False)
                for w in client.scheduler_info()["workers"]]
        client.gather(warm)
        trips = []
        for _ in range(20):
            t0 = time.perf_counter()
            client.submit(_noop, pure=False).result()
            trips.append(time.perf_counter() - t0)
        docs = [{"controller": {"lookahead_m": 1.0 + 0.05 * i}} for i in range(runs)]
        t0 = time.perf_counter()
        futs = [client.submit(run_point, d, "proposed", duration_s, (), pure=False)
                for d in docs]
        res = client.gather(futs)
        wall = time.perf_counter() - t0
    finally:
        client.close()
        cluster.close()
    task = statistics.fmean(r["task_s"] for r in res)
    run = statistics.fmean(r["run_s"] for r in res)
    return {"workers": workers, "wall_s": wall, "runs_per_min": 60.0 * runs / wall,
            "run_s": run, "task_s": task, "engine_s": wall * workers / runs - task,
            "noop_round_trip_ms": 1e3 * statistics.median(trips)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--duration", type=float, default=10.0, metavar="S")
    args = ap.parse_args()
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    warm_up({}, ("proposed",))
    print(f"numba cache warm in {time.perf_counter() - t0:.1f} s; {os.cpu_count()} CPUs, "
          f"load average {load0[0]:.2f} at the start")
    rows = [measure(w, args.runs, args.duration) for w in (1, 2)]
    print(f"\n{args.runs} runs of {args.duration:g} s (proposed, 10 links)\n")
    print("| workers | wall [s] | runs/min | run [s] | task [s] | engine per task [s] | "
          "empty task round trip [ms] |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['workers']} | {r['wall_s']:.1f} | {r['runs_per_min']:.1f} | "
              f"{r['run_s']:.3f} | {r['task_s']:.3f} | {r['engine_s']:.3f} | "
              f"{r['noop_round_trip_ms']:.1f} |")
    speedup = rows[1]["runs_per_min"] / rows[0]["runs_per_min"]
    one = rows[0]
    print(f"\nspeed-up 2 workers / 1: {speedup:.2f}x; engine share of a task with 1 worker: "
          f"{100 * one['engine_s'] / (one['engine_s'] + one['task_s']):.1f} % "
          f"(task - run = {one['task_s'] - one['run_s']:.3f} s of setup and summary)")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
