#!/usr/bin/env python3
"""The real-time mode (snake-realtime) against the separate-process nodes, in one run.

Each real-time run starts ``snake-realtime`` as ``ros2 run`` would (test/rosproc.py: own leased
ROS_DOMAIN_ID, loopback) for a fixed sim duration, free running at real_time_factor 1,
recording every period, publishing at 100 Hz, and reads its ``--stats-json`` and its bag:

* ``rtf``: sim time / wall time of the loop (the loop process's own monotonic clock);
* ``late``: periods whose work ended after the next period's deadline, % of periods stepped;
  ``dropped``: periods dropped behind the clock (lag over max_lag_s);
* ``jitter``: p50 / p99 / max of the tick lateness, start of a period's work - its deadline;
* ``controlled``: periods with a controller output (no control error, no bad torque);
* ``bag``: joint_states in the bag / periods stepped; ``overflows``: records a full queue
  dropped (free running only; lockstep waits);
* CPU per period [us]: physics (the RK4 period), control (the controller, sigma2 search
  included), hand-off (packing a record, the queue), the loop process in all; in the edge:
  recording (decode + bag write), publishing (the 100 Hz topics), the edge process in all.

The separate-process baseline is bench_ros.run_world (simulator, controller, manipulability
and recorder as their own processes) at the same rate in the same run. ``--hogs 2`` adds two
CPU-bound processes (``while True: pass``) for the length of a run.

    AMENT_PREFIX_PATH=$PWD/.venv .venv/bin/python bench/bench_realtime.py            # ~6 min
    ... bench/bench_realtime.py --quick                                               # ~2 min
    ... bench/bench_realtime.py --only ratemap --sizes 4 10 30 100 --rates 500 1000 2000

Nothing is asserted; the Markdown tables are printed (they go into docs/ros.md).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO / "bench"))

import rosproc as rp  # noqa: E402


def _hog() -> None:  # pragma: no cover - a CPU burner
    while True:
        pass


def physics_dt_s(period_s: float) -> float:
    """The largest physics step <= 1 ms that divides the period."""
    k = math.ceil(period_s / 1e-3 - 1e-9)
    return period_s / k


def run_realtime(*, n: int = 10, control_hz: float = 1000.0, duration_s: float = 60.0,
                 rt_priority: int = 50, hogs: int = 0, mode: str = "free_running",
                 publish_hz: float = 100.0, label: str = "", qos: bool = False,
                 thread: bool = False) -> dict:
    period_s = 1.0 / control_hz
    log_dir = Path(tempfile.mkdtemp(prefix="bench_realtime-"))
    bag = log_dir / "bag"
    stats = log_dir / "stats.json"
    suite = rp.Suite(f"bench_realtime.{label}", log_dir)
    burners = [mp.Process(target=_hog, daemon=True) for _ in range(hogs)]
    try:
        for b in burners:
            b.start()
        args = ["--record", str(bag), "--duration", f"{duration_s:g}", "--stats-json", str(stats),
                "--rt-priority", str(rt_priority), *(["--cpu-latency-qos"] if qos else []),
                *(["--loop-thread"] if thread else []),
                "--ros-args",
                "-p", f"simulator:mode:={mode}", "-p", f"robot.n_links:={n}",
                "-p", f"simulator:control_period_s:={period_s!r}",
                "-p", f"simulator:dt_s:={physics_dt_s(period_s)!r}",
                "-p", f"simulator:publish_period_s:={1.0 / publish_hz!r}"]
        rc, out = suite.run("snake_bringup", "snake-realtime", *args,
                            timeout_s=duration_s * 3 + 120.0)
        if rc != 0:
            raise RuntimeError(f"snake-realtime exited {rc}:\n{out[-2000:]}")
        s = json.loads(stats.read_text())
        from snake_bag import bag_info

        counts = {t["name"]: t["message_count"] for t in bag_info(bag, stamps=False)["topics"]}
        steps = int(s["steps"])
        edge_periods = max(1, int(s["edge_records"]))
        return dict(
            label=label, n=n, control_hz=control_hz, hogs=hogs, scheduling=s["scheduling"],
            steps=steps, rtf=float(s["sim_time_s"]) / float(s["wall_s"]),
            late_pct=100.0 * int(s["late"]) / max(1, steps), dropped=int(s["late_periods"]),
            jitter_p50_ms=s.get("lateness_p50_ms", float("nan")),
            jitter_p99_ms=s.get("lateness_p99_ms", float("nan")),
            jitter_max_ms=s.get("lateness_max_ms", float("nan")),
            controlled=steps - int(s["control_errors"]) - int(s["bad_torques"]),
            bag_states=counts.get("/joint_states", 0), overflows=int(s["record_overflows"]),
            us_physics=1e6 * s["physics_cpu_s"] / max(1, steps),
            us_control=1e6 * s["control_cpu_s"] / max(1, steps),
            us_handoff=1e6 * s["handoff_cpu_s"] / max(1, steps),
            us_loop=1e6 * s["process_cpu_s"] / max(1, steps),
            us_record=1e6 * s["edge_record_cpu_s"] / edge_periods,
            us_publish=1e6 * s["edge_publish_cpu_s"] / edge_periods,
            us_edge=1e6 * s["edge_process_cpu_s"] / edge_periods,
        )
    finally:
        for b in burners:
            b.terminate()
            b.join(timeout=5.0)
        left = suite.close()
        if left:
            print(f"bench_realtime: killed leftover processes {left}", file=sys.stderr)


def holds(r: dict) -> bool:
    """Real time held: rtf >= 0.999, late <= 1 %, nothing dropped, every period in the bag."""
    return (r["rtf"] >= 0.999 and r["late_pct"] <= 1.0 and r["dropped"] == 0
            and r["bag_states"] == r["steps"] and r["controlled"] == r["steps"])


def _f(x, fmt=".2f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def rt_table(rows: list[dict], title: str) -> str:
    out = [f"### {title}", "",
           "| run | n | rate Hz | hogs | scheduling | rtf | late % | dropped | jitter p50 / p99 "
           "/ max ms | controlled | bag / steps | overflows | holds |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            out.append(f"| {r['label']} | {r['n']} | {r['control_hz']:g} | {r['hogs']} | "
                       f"failed: {r['error'][:80]} |||||||||")
            continue
        out.append(
            f"| {r['label']} | {r['n']} | {r['control_hz']:g} | {r['hogs']} | "
            f"{r['scheduling']} | {r['rtf']:.4f} | {r['late_pct']:.2f} | {r['dropped']} | "
            f"{_f(r['jitter_p50_ms'], '.3f')} / {_f(r['jitter_p99_ms'], '.3f')} / "
            f"{_f(r['jitter_max_ms'], '.2f')} | {r['controlled']} / {r['steps']} | "
            f"{r['bag_states']} / {r['steps']} | {r['overflows']} | "
            f"{'yes' if holds(r) else 'no'} |")
    return "\n".join(out)


def cpu_table(rows: list[dict], title: str) -> str:
    out = [f"### {title}", "",
           "| run | n | rate Hz | physics | control | hand-off | loop process | recording | "
           "publishing | edge process |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            continue
        out.append(f"| {r['label']} | {r['n']} | {r['control_hz']:g} | {r['us_physics']:.0f} | "
                   f"{r['us_control']:.0f} | {r['us_handoff']:.1f} | {r['us_loop']:.0f} | "
                   f"{r['us_record']:.0f} | {r['us_publish']:.0f} | {r['us_edge']:.0f} |")
    out.append("")
    out.append("CPU per period [us]; loop process = all its CPU / periods, edge process = all "
               "its CPU / records (publishing counts only the periods it publishes, spread over "
               "all).")
    return "\n".join(out)


def separate(control_hz: float, n: int, window_s: float, label: str) -> dict:
    import bench_ros

    r = bench_ros.run_safely(n=n, control_hz=control_hz, window_s=window_s,
                             warmup_s=2.0, record=True, label=label)
    return vars(r) if not isinstance(r, dict) else r


def sep_table(rows: list[dict], title: str) -> str:
    out = [f"### {title}", "",
           "| run | n | rate Hz | rtf | answered | late | jitter p50 / p99 ms | bag / expected |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r.get('label')} | {r.get('n')} | {r.get('control_hz', 0):g} | "
                   f"{_f(r.get('rtf'), '.3f')} | {_f(r.get('answered'), '.3f')} | "
                   f"{r.get('late')} | {_f(r.get('jitter_p50_ms'), '.2f')} / "
                   f"{_f(r.get('jitter_p99_ms'), '.2f')} | {r.get('bag_states')} / "
                   f"{r.get('bag_expected')} |")
    return "\n".join(out)


def safely(fn, **kw) -> dict:
    try:
        return fn(**kw)
    except Exception as exc:  # noqa: BLE001 - a failed run is a row of the table
        return dict(label=kw.get("label", ""), n=kw.get("n", 10),
                    control_hz=kw.get("control_hz", 0.0), hogs=kw.get("hogs", 0),
                    error=str(exc).splitlines()[0] if str(exc) else type(exc).__name__)


def main(argv: list[str] | None = None) -> int:
    sections = ["target", "boundary", "ratemap"]
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", nargs="+", default=sections, choices=sections)
    p.add_argument("--duration-s", type=float, default=None,
                   help="sim seconds per real-time run (default 60, --quick 10)")
    p.add_argument("--rates", nargs="+", type=float, default=[500, 1000, 2000, 4000])
    p.add_argument("--sizes", nargs="+", type=int, default=[4, 10, 30, 100])
    p.add_argument("--rounds", type=int, default=2, help="boundary: alternations (default 2)")
    p.add_argument("--hogs", type=int, default=2, help="CPU-bound processes beside (default 2)")
    p.add_argument("--no-qos", action="store_true",
                   help="rate map without --cpu-latency-qos")
    p.add_argument("--no-separate", action="store_true",
                   help="leave out the separate-process baseline")
    p.add_argument("--quick", action="store_true", help="10 s runs, 4 s baseline windows")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    duration = args.duration_s or (10.0 if args.quick else 60.0)
    window = 4.0 if args.quick else 15.0
    print(f"# bench_realtime ({platform.node()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}, {time.strftime('%Y-%m-%d %H:%M')})\n")
    results: dict[str, list] = {}
    if "target" in args.only:
        rows = []
        for prio, qos in ((50, False), (50, True), (0, False)):
            for hogs in (0, args.hogs):
                label = (f"realtime {'fifo' if prio else 'normal'}{' + qos' if qos else ''}"
                         f"{' + hogs' if hogs else ''}")
                rows.append(safely(run_realtime, control_hz=1000.0, duration_s=duration,
                                   rt_priority=prio, hogs=hogs, label=label, qos=qos))
        results["target"] = rows
        print(rt_table(rows, f"1 kHz, n = 10, {duration:g} s, every period recorded, "
                             "100 Hz publishing"))
        print()
        print(cpu_table(rows, "CPU per period, 1 kHz, n = 10"))
        print()
        if not args.no_separate:
            sep = [separate(1000.0, 10, window, "separate 1 kHz"),
                   separate(100.0, 10, window, "separate 100 Hz")]
            results["separate"] = sep
            print(sep_table(sep, "the separate processes in the same run (bench_ros.run_world, "
                                 "with the recorder)"))
            print()
    if "boundary" in args.only:
        # where the boundary goes: the same loop as a process of its own and as a thread of
        # the ROS edge process (rclpy's threads then share its GIL), alternating
        rows = []
        for _ in range(args.rounds):
            for thread in (False, True):
                rows.append(safely(run_realtime, control_hz=1000.0, duration_s=duration / 3,
                                   rt_priority=50, qos=True, thread=thread,
                                   label="loop thread in the edge" if thread
                                   else "loop process"))
        results["boundary"] = rows
        print(rt_table(rows, f"the boundary: process or thread, 1 kHz, n = 10, SCHED_FIFO 50, "
                             f"--cpu-latency-qos, {duration / 3:g} s each"))
        print()
    if "ratemap" in args.only:
        rows = []
        for n in args.sizes:
            fails = 0
            for rate in sorted(args.rates):
                r = safely(run_realtime, n=n, control_hz=rate, qos=not args.no_qos,
                           duration_s=min(duration, 10.0), label=f"map n={n}")
                rows.append(r)
                fails = 0 if ("error" not in r and holds(r)) else fails + 1
                if fails:
                    break
        results["ratemap"] = rows
        print(rt_table(rows, "rate map, real-time mode (SCHED_FIFO 50"
                             + ("" if args.no_qos else ", --cpu-latency-qos")
                             + "), 10 s each, up to the first rate that does not hold"))
        print()
        print(cpu_table(rows, "CPU per period, rate map"))
        best = {}
        for r in rows:
            if "error" not in r and holds(r):
                best[r["n"]] = max(best.get(r["n"], 0.0), r["control_hz"])
        print()
        print("highest rate held: " + ", ".join(f"n = {n}: {best.get(n, 0):g} Hz"
                                               for n in args.sizes))
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
