#!/usr/bin/env python3
"""Speed of the ROS node suite with real processes: real-time factor, latency, rates, n.

Every run starts ``simulator``, ``controller`` and (unless noted) ``manipulability`` as their own
processes exactly like ``ros2 run`` (test/rosproc.py: own leased ROS_DOMAIN_ID, loopback only,
Fast DDS over UDPv4), sends the x-axis goal (latched) and reads the simulator's own
instrumentation from ``/diagnostics`` (the bench subscribes to nothing else, so it adds no
load to the loop):

* ``rtf``: sim time advanced / wall time, between two diagnostics snapshots taken after a
  warm-up (the simulator's own monotonic clock), in free-running mode with real_time_factor 1.
  The simulator is anchored to wall time and drops lag beyond max_lag_s (0.05 s)
  (``late`` periods), so a machine that cannot keep up shows rtf < 1.
* ``latency``: wall time from the simulator publishing a state to it receiving the command
  stamped with that state (median, p99 over the measurement window: latency_window is set to
  window x control rate).
* ``answered``: commands received / periods stepped in the window; ``stale``: periods stepped
  with zero torque because the newest command was older than command_timeout_s (0.05 s).
* ``deadline misses``: states of the window whose first answer arrived after the next state
  was published or due (one control period of wall time after the state); ``jitter``: p50 and
  p99 of |actual - scheduled| tick time of the simulator's free-running stepping timer (wall,
  over the same window as the latency).
* ``cpu``: CPU time of each process over the window / wall time (100 % = one core), and the
  machine's total busy share over the window from /proc/stat (includes foreign load).

"holds real time" = rtf >= 0.99, no late periods, answered >= 99 % and stale < 1 % of the
periods.

Sections (``--only``): ``executors`` (n = 10, 100 Hz, both executor kinds), ``rates``
(100-1000 Hz control, physics dt = the largest step <= 1 ms dividing the period), ``sizes``
(n = 4, 10, 30, 100 at 100 Hz), ``ratemap`` (for each n, the rates of ``--rates`` in
increasing order until one fails to hold real time twice in a row: the highest rate per n),
``lockstep`` (sim seconds per wall second, n = 10).

    PYTHONPATH=src/snake_model:src/snake_sim:src/snake_controller:src/snake_msgs_py:test \\
        AMENT_PREFIX_PATH=$PWD/.venv .venv/bin/python bench/bench_ros.py     # ~5 min
    ... bench/bench_ros.py --quick                                             # ~1.5 min
    ... bench/bench_ros.py --only rates --rates 100 400 --window-s 10 --json out.json

Nothing is asserted; the Markdown tables are printed (they go into docs/ros.md).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))

import rosproc as rp  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")


@dataclass
class Result:
    label: str
    mode: str
    n: int
    control_hz: float
    dt_ms: float
    executor: str
    window_s: float
    rtf: float
    latency_median_ms: float
    latency_p99_ms: float
    latency_samples: int
    answered: float
    stale: int
    late: int
    deadline_misses: int
    jitter_p50_ms: float
    jitter_p99_ms: float
    steps: int
    cpu_sim: float
    cpu_controller: float
    cpu_manipulability: float
    machine_busy: float
    holds: bool
    note: str = ""


def physics_dt_s(period_s: float) -> float:
    """The largest physics step <= 1 ms that divides the control period."""
    return period_s / math.ceil(period_s / 1e-3 - 1e-9)


def proc_cpu_s(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def machine_ticks() -> tuple[int, int]:
    """(busy, total) jiffies of all CPUs."""
    v = [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = v[3] + v[4]
    return sum(v) - idle, sum(v)


def run_world(*, n: int = 10, control_hz: float = 100.0, mode: str = "free_running",
              executor: str = "events", window_s: float = 20.0, warmup_s: float = 3.0,
              manipulability: bool = True, label: str = "") -> Result:
    period_s = 1.0 / control_hz
    dt_s = physics_dt_s(period_s)
    log_dir = Path(tempfile.mkdtemp(prefix="bench_ros-"))
    suite = rp.Suite(f"bench_ros.{label}", log_dir)
    try:
        obs = suite.observer
        obs.diagnostics()
        from nav_msgs.msg import Path as PathMsg

        from snake_msgs_py import conventions as cv
        from snake_msgs_py.conversions import path_msg

        goal = obs.publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        goal.publish(path_msg(0, [[0.0, 0.0], [1.0, 0.0]]))
        robot = ["-p", f"robot.n_links:={n}", "-p", f"executor:={executor}"]
        window_samples = max(10, round(window_s * control_hz))
        procs = {
            "sim": suite.start(
                "snake_sim", "simulator", "--ros-args", *robot, "-p", f"mode:={mode}",
                "-p", f"control_period_s:={period_s!r}", "-p", f"dt_s:={dt_s!r}",
                "-p", "diagnostics_period_s:=0.5", "-p", f"latency_window:={window_samples}",
            ),
            "controller": suite.start(
                "snake_controller", "controller", "--ros-args", *robot,
                "-p", "use_sim_time:=true", "-p", "diagnostics_period_s:=0.5",
            ),
        }
        if manipulability:
            procs["manipulability"] = suite.start(
                "snake_controller", "manipulability", "--ros-args", *robot,
                "-p", "use_sim_time:=true",
            )
        obs.wait_until(lambda: obs.counter("controller", "commands") > 0, 60.0,
                       "the first command")
        time.sleep(warmup_s)  # a measurement window, not a discovery wait

        def snapshot():
            wait_from = len(obs.diagnostics())
            obs.wait_until(lambda: len(obs.diagnostics()) > wait_from
                           and obs.latest_diagnostics("simulator") is not None, 10.0,
                           "fresh diagnostics")
            d = obs.latest_diagnostics("simulator")
            cpu = {k: proc_cpu_s(p.pid) for k, p in procs.items()}
            return d, cpu, machine_ticks(), time.monotonic()

        d0, c0, m0, w0 = snapshot()
        time.sleep(window_s)
        d1, c1, m1, w1 = snapshot()
        for name, p in procs.items():
            if not p.running:
                raise RuntimeError(f"{name} died:\n{p.output()}")
        wall = float(d1["wall_s"]) - float(d0["wall_s"])
        sim = float(d1["sim_time_s"]) - float(d0["sim_time_s"])
        steps = int(d1["steps"]) - int(d0["steps"])
        commands = int(d1["commands"]) - int(d0["commands"])
        stale = int(d1["timeouts"]) - int(d0["timeouts"])
        late = int(d1["late_periods"]) - int(d0["late_periods"])
        misses = int(d1.get("deadline_misses", -1)) - int(d0.get("deadline_misses", 0))
        span = w1 - w0
        cpu = {k: (c1[k] - c0[k]) / span for k in procs}
        rtf = sim / wall if wall > 0 else float("nan")
        answered = commands / steps if steps else float("nan")
        holds = (rtf >= 0.99 and late == 0 and answered >= 0.99
                 and stale < 0.01 * max(steps, 1)) if mode == "free_running" else False
        return Result(
            label=label, mode=mode, n=n, control_hz=control_hz, dt_ms=dt_s * 1e3,
            executor=executor, window_s=round(wall, 2), rtf=rtf,
            latency_median_ms=float(d1["latency_median_ms"]),
            latency_p99_ms=float(d1["latency_p99_ms"]),
            latency_samples=int(d1["latency_samples"]),
            answered=answered, stale=stale, late=late, deadline_misses=misses,
            jitter_p50_ms=float(d1.get("jitter_p50_ms", "nan")),
            jitter_p99_ms=float(d1.get("jitter_p99_ms", "nan")),
            steps=steps, cpu_sim=cpu["sim"], cpu_controller=cpu["controller"],
            cpu_manipulability=cpu.get("manipulability", float("nan")),
            machine_busy=(m1[0] - m0[0]) / max(1, m1[1] - m0[1]), holds=holds,
        )
    finally:
        left = suite.close()
        if left:
            print(f"bench_ros: killed leftover processes {left}", file=sys.stderr)


def run_safely(**kwargs) -> Result:
    """run_world, or a failed Result naming the error (an overloaded run may stop reporting)."""
    t0 = time.monotonic()
    try:
        r = run_world(**kwargs)
    except (AssertionError, RuntimeError) as exc:
        nan = float("nan")
        hz = kwargs.get("control_hz", 100.0)
        r = Result(label=kwargs.get("label", ""), mode=kwargs.get("mode", "free_running"),
                   n=kwargs.get("n", 10), control_hz=hz, dt_ms=physics_dt_s(1.0 / hz) * 1e3,
                   executor=kwargs.get("executor", "events"), window_s=nan, rtf=nan,
                   latency_median_ms=nan, latency_p99_ms=nan, latency_samples=0, answered=nan,
                   stale=-1, late=-1, deadline_misses=-1, jitter_p50_ms=nan,
                   jitter_p99_ms=nan, steps=0, cpu_sim=nan, cpu_controller=nan,
                   cpu_manipulability=nan, machine_busy=nan, holds=False,
                   note=str(exc).splitlines()[0])
    print(f"bench_ros: {r.label}: {time.monotonic() - t0:.0f} s"
          + (f" FAILED: {r.note}" if r.note else ""), file=sys.stderr, flush=True)
    return r


def table(results: list[Result], title: str) -> str:
    head = ("| n | control | dt | executor | mode | RTF | latency median / p99 [ms] | answered "
            "| stale / late | deadline misses | tick jitter p50 / p99 [ms] "
            "| CPU sim / ctl / manip | machine busy | holds RT |")
    rule = "|" + "---|" * 14
    lines = [f"**{title}**", "", head, rule]
    for r in results:
        lat = f"{r.latency_median_ms:.2f} / {r.latency_p99_ms:.2f}"
        cpu = (f"{100 * r.cpu_sim:.0f} / {100 * r.cpu_controller:.0f} / "
               f"{'-' if math.isnan(r.cpu_manipulability) else f'{100 * r.cpu_manipulability:.0f}'}"
               " %")
        holds = "-" if r.mode == "lockstep" else ("yes" if r.holds else "**no**")
        if r.note and r.note != "retry":
            holds = f"**no** ({r.note})"
        elif r.note == "retry":
            holds += " (retry)"
        lines.append(
            f"| {r.n} | {r.control_hz:g} Hz | {r.dt_ms:.3g} ms | {r.executor} | {r.mode} "
            f"| {r.rtf:.3f} | {lat} | {100 * r.answered:.1f} % | {r.stale} / {r.late} "
            f"| {r.deadline_misses} | {r.jitter_p50_ms:.2f} / {r.jitter_p99_ms:.2f} "
            f"| {cpu} | {100 * r.machine_busy:.0f} % | {holds} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sections = ["executors", "rates", "sizes", "ratemap", "lockstep"]
    p.add_argument("--only", nargs="+", default=sections, choices=sections)
    p.add_argument("--window-s", type=float, default=None,
                   help="measurement window per run [s wall] (default 20 for the n = 10 "
                   "100 Hz runs, 10 for the sweeps)")
    p.add_argument("--rates", nargs="+", type=float, default=[100, 200, 400, 800, 1000])
    p.add_argument("--sizes", nargs="+", type=int, default=[4, 10, 30, 100])
    p.add_argument("--quick", action="store_true", help="4 s windows, 1 s warm-up")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    main_w = args.window_s or (4.0 if args.quick else 20.0)
    sweep_w = args.window_s or (4.0 if args.quick else 10.0)
    warm = 1.0 if args.quick else 3.0
    try:
        rp.executable("snake_sim", "simulator")
    except rp.RosUnavailable as exc:
        print(f"bench_ros: {exc}", file=sys.stderr)
        return 2
    load = os.getloadavg()
    print(f"# bench_ros {time.strftime('%Y-%m-%d %H:%M')} on {platform.node()}: "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, load average at start "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}\n")
    out: dict[str, list[Result]] = {}

    def report(key: str, title: str, results: list[Result]) -> None:
        out[key] = results
        print(table(results, title) + "\n", flush=True)

    if "executors" in args.only:
        report("executors", "n = 10, 100 Hz control, 1 kHz physics, free running, all nodes",
               [run_safely(executor=ex, window_s=main_w, warmup_s=warm, label=f"exec-{ex}")
                for ex in ("events", "single_threaded")])
    if "rates" in args.only:
        report("rates", "Control rate sweep, n = 10, events executor, all nodes",
               [run_safely(control_hz=hz, window_s=sweep_w, warmup_s=warm, label=f"rate-{hz:g}")
                for hz in args.rates])
    if "sizes" in args.only:
        report("sizes", "Robot size, 100 Hz control, 1 kHz physics, events executor, all nodes",
               [run_safely(n=n, window_s=sweep_w, warmup_s=warm, label=f"n-{n}")
                for n in args.sizes])
    if "ratemap" in args.only:
        res = []
        for n in args.sizes:
            for hz in sorted(args.rates):
                r = run_safely(n=n, control_hz=hz, window_s=sweep_w, warmup_s=warm,
                               label=f"map-{n}-{hz:g}")
                res.append(r)
                if not r.holds:  # one retry: a single foreign stall > max_lag_s fails a run
                    r = run_safely(n=n, control_hz=hz, window_s=sweep_w, warmup_s=warm,
                                   label=f"map-{n}-{hz:g}-retry")
                    r.note = r.note or "retry"
                    res.append(r)
                if not r.holds:
                    break
        report("ratemap", "Highest control rate per n (rates tried upward; a failed rate is "
               "retried once)", res)
        for n in args.sizes:
            ok = [r.control_hz for r in res if r.n == n and r.holds]
            print(f"n = {n}: highest control rate holding real time "
                  + (f"{max(ok):g} Hz" if ok else "none of those tried"))
        print()
    if "lockstep" in args.only:
        res = [run_safely(mode="lockstep", executor=ex, window_s=sweep_w, warmup_s=warm,
                         label=f"lockstep-{ex}") for ex in ("events", "single_threaded")]
        report("lockstep", "Lockstep throughput, n = 10, 100 Hz control (RTF = sim s per wall s)",
               res)
    if "rates" in out:
        ok = [r.control_hz for r in out["rates"] if r.holds]
        print(f"highest control rate holding real time (n = 10): "
              f"{max(ok):g} Hz" if ok else "no control rate held real time")
    if args.json is not None:
        args.json.write_text(json.dumps({k: [asdict(r) for r in v] for k, v in out.items()},
                                        indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
