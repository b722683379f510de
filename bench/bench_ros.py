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
* CPU per control period (second table of the ``loop`` and ``ratemap`` sections): each node's
  own ``cpu_s`` and ``work_cpu_s`` from its ``/diagnostics`` (snake_node_kit.cpu) over the
  window, divided by the periods it handled (simulator steps, controller commands,
  manipulability states): total, the node's own work (physics / control law / sigma2 search)
  and the rest (transport, executor, message handling); the recorder's process CPU per
  simulator step; the manipulability node's states / simulator steps; and, for recorded
  runs, the ``joint_states`` in the bag against the stamps 0 .. last the simulator published.
  A composed process reports the process total under the simulator.
* ``processes``: ``separate`` (one process per node, like ``ros2 run``) or ``composed``
  (``snake-composed``: all nodes on one executor); ``transport``: ``builtin`` = what the nodes
  get under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (rmw_fastrtps keeps Fast DDS's built-in
  shared memory + UDPv4 on loopback; FASTDDS_BUILTIN_TRANSPORTS is not honoured there),
  ``udp`` = UDPv4 only, through a profile XML written for the run (config/fastdds.xml plus
  one UDPv4 transport and ``useBuiltinTransports`` false; without config/fastdds.xml's
  settings when the profile is off).

"holds real time" = rtf >= 0.99, no late periods, answered >= 99 % and stale < 1 % of the
periods.

Sections (``--only``):

* ``loop``: the target runs: n = 10, free running, 1 kHz and 100 Hz control with 1 ms physics,
  simulator + controller + manipulability + recorder, separate and composed, for each of
  ``--transports``;
* ``profile``: 1 kHz and 400 Hz, separate with the recorder, each transport with and without
  the shipped Fast DDS profile (config/fastdds.xml; ``SNAKE_FASTDDS_PROFILE=0``);
* ``executors``: n = 10, 100 Hz, both executor kinds;
* ``rates``: 100-1000 Hz control, physics dt = the largest step <= 1 ms dividing the period;
* ``sizes``: n = 4, 10, 30, 100 at 100 Hz;
* ``ratemap``: for each n, separate and composed, the rates of ``--rates`` in increasing order
  until one fails to hold real time twice in a row: the highest rate per n;
* ``lockstep``: sim seconds per wall second, n = 10.

    PYTHONPATH=test \\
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
#: Whether the nodes select config/fastdds.xml in sections that do not choose (--no-profile).
USE_PROFILE = True
TRANSPORTS = ("builtin", "udp")


def transport_env(transport: str, profile: bool, tmp: Path) -> dict[str, str]:
    """Environment that gives the nodes ``transport`` with or without config/fastdds.xml."""
    if transport == "builtin":
        return {"SNAKE_FASTDDS_PROFILE": "1" if profile else "0"}
    if transport != "udp":
        raise ValueError(f"transport must be one of {TRANSPORTS}, got {transport!r}")
    base = ((REPO / "config" / "fastdds.xml").read_text() if profile else
            '<?xml version="1.0" encoding="UTF-8"?>\n<dds xmlns="http://www.eprosima.com">'
            '<profiles><participant profile_name="bench" is_default_profile="true"><rtps>'
            '</rtps></participant></profiles></dds>\n')
    xml = base.replace("<profiles>", "<profiles><transport_descriptors><transport_descriptor>"
                       "<transport_id>udp_only</transport_id><type>UDPv4</type>"
                       "</transport_descriptor></transport_descriptors>", 1)
    xml = xml.replace("<rtps>", "<rtps><userTransports><transport_id>udp_only</transport_id>"
                      "</userTransports><useBuiltinTransports>false</useBuiltinTransports>", 1)
    path = tmp / f"fastdds-udp{'-profile' if profile else ''}.xml"
    path.write_text(xml)
    return {"FASTRTPS_DEFAULT_PROFILES_FILE": str(path)}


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
    composed: bool = False
    transport: str = "builtin"
    profile: bool = True  # config/fastdds.xml selected (else Fast DDS's defaults)
    # CPU per control period [us]: whole process; the node's own work (physics, control law,
    # sigma2 search) from its cpu meter; transport + executor = the rest
    us_sim: float = float("nan")
    us_sim_work: float = float("nan")
    us_controller: float = float("nan")
    us_controller_work: float = float("nan")
    us_manipulability: float = float("nan")
    us_manipulability_work: float = float("nan")
    us_recorder: float = float("nan")
    manip_share: float = float("nan")  # manipulability states / simulator steps
    bag_states: int = -1  # joint_states in the bag
    bag_expected: int = -1  # states the simulator published (stamps 0 .. last)
    bag_gaps: int = -1  # published stamps missing from the bag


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


def node_rates(d0: dict | None, d1: dict | None, count_key: str) -> tuple[float, float, float]:
    """(periods counted, CPU us per count, own-work CPU us per count) between two
    diagnostics snapshots of one node (its cpu meter: cpu_s, work_cpu_s)."""
    nan = float("nan")
    if not d0 or not d1 or "cpu_s" not in d1 or "cpu_s" not in d0:
        return nan, nan, nan
    count = float(d1[count_key]) - float(d0[count_key])
    if count <= 0:
        return count, nan, nan
    cpu = float(d1["cpu_s"]) - float(d0["cpu_s"])
    work = float(d1["work_cpu_s"]) - float(d0["work_cpu_s"])
    return count, 1e6 * cpu / count, 1e6 * work / count


def bag_completeness(bag_dir: Path, period_ns: int) -> tuple[int, int, int]:
    """(joint_states in the bag, stamps 0 .. the last one, stamps missing) of a bag."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    from snake_bag import read_bag
    from snake_msgs_py.conversions import time_ns

    stamps = set()
    n = 0
    for m in read_bag(bag_dir, topics=["/joint_states"]):
        stamps.add(time_ns(deserialize_message(m.data, JointState).header.stamp))
        n += 1
    if not stamps:
        return 0, -1, -1
    expected = max(stamps) // period_ns + 1
    return n, expected, expected - len(stamps)


def run_world(*, n: int = 10, control_hz: float = 100.0, mode: str = "free_running",
              executor: str = "events", window_s: float = 20.0, warmup_s: float = 3.0,
              manipulability: bool = True, label: str = "", composed: bool = False,
              record: bool = False, transport: str = "builtin",
              recorder_executor: str = "events", profile: bool | None = None) -> Result:
    profile = USE_PROFILE if profile is None else profile
    period_s = 1.0 / control_hz
    dt_s = physics_dt_s(period_s)
    log_dir = Path(tempfile.mkdtemp(prefix="bench_ros-"))
    bag_dir = log_dir / "bag"
    suite = rp.Suite(f"bench_ros.{label}", log_dir)
    env = transport_env(transport, profile, log_dir)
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
        sim_args = ["-p", f"mode:={mode}", "-p", f"control_period_s:={period_s!r}",
                    "-p", f"dt_s:={dt_s!r}", "-p", "diagnostics_period_s:=0.5",
                    "-p", f"latency_window:={window_samples}",
                    "-p", f"start_joint_states_subscribers:={1 + manipulability + record}"]
        procs = {}
        if composed:
            args = ["--wait-for-goal", "30"] + (["--record", str(bag_dir)] if record else [])
            args += [] if manipulability else ["--no-manipulability"]
            procs["sim"] = suite.start("snake_bringup", "snake-composed", *args, "--ros-args",
                                       *robot, *sim_args, name="composed", **env)
        else:
            if record:
                procs["recorder"] = suite.start(
                    "snake_tools", "snake-record", "-o", str(bag_dir), "--ros-args",
                    "-p", "use_sim_time:=true", "-p", f"executor:={recorder_executor}", **env)
            procs["controller"] = suite.start(
                "snake_controller", "controller", "--ros-args", *robot,
                "-p", "use_sim_time:=true", "-p", "diagnostics_period_s:=0.5", **env)
            if manipulability:
                procs["manipulability"] = suite.start(
                    "snake_controller", "manipulability", "--ros-args", *robot,
                    "-p", "use_sim_time:=true", "-p", "diagnostics_period_s:=0.5", **env)
            procs["sim"] = suite.start("snake_sim", "simulator", "--ros-args", *robot,
                                       *sim_args, **env)
        obs.wait_until(lambda: obs.counter("controller", "commands") > 0, 60.0,
                       "the first command")
        time.sleep(warmup_s)  # a measurement window, not a discovery wait

        def snapshot():
            wait_from = len(obs.diagnostics())
            obs.wait_until(lambda: len(obs.diagnostics()) > wait_from
                           and obs.latest_diagnostics("simulator") is not None, 10.0,
                           "fresh diagnostics")
            d = {k: obs.latest_diagnostics(k) for k in ("simulator", "controller: ",
                                                        "manipulability: ")}
            cpu = {k: proc_cpu_s(p.pid) for k, p in procs.items()}
            return d, cpu, machine_ticks(), time.monotonic()

        d0, c0, m0, w0 = snapshot()
        time.sleep(window_s)
        d1, c1, m1, w1 = snapshot()
        for name, p in procs.items():
            if not p.running:
                raise RuntimeError(f"{name} died:\n{p.output()}")
        s0, s1 = d0["simulator"], d1["simulator"]
        wall = float(s1["wall_s"]) - float(s0["wall_s"])
        sim = float(s1["sim_time_s"]) - float(s0["sim_time_s"])
        steps = int(s1["steps"]) - int(s0["steps"])
        commands = int(s1["commands"]) - int(s0["commands"])
        stale = int(s1["timeouts"]) - int(s0["timeouts"])
        late = int(s1["late_periods"]) - int(s0["late_periods"])
        misses = int(s1.get("deadline_misses", -1)) - int(s0.get("deadline_misses", 0))
        span = w1 - w0
        cpu = {k: (c1[k] - c0[k]) / span for k in procs}
        rtf = sim / wall if wall > 0 else float("nan")
        answered = commands / steps if steps else float("nan")
        _, us_sim, us_sim_work = node_rates(s0, s1, "steps")
        _, us_ctl, us_ctl_work = node_rates(d0["controller: "], d1["controller: "], "commands")
        n_manip, us_man, us_man_work = node_rates(d0["manipulability: "],
                                                  d1["manipulability: "], "states")
        rec_cpu = (c1["recorder"] - c0["recorder"]) if "recorder" in procs else float("nan")
        bag = (-1, -1, -1)
        if record:
            procs["sim"].stop()  # composed: stops all, the recorder drains and closes
            for k in ("controller", "manipulability", "recorder"):
                if k in procs:
                    procs[k].stop()
            bag = bag_completeness(bag_dir, int(round(period_s * 1e9)))
        holds = (rtf >= 0.99 and late == 0 and answered >= 0.99
                 and stale < 0.01 * max(steps, 1)) if mode == "free_running" else False
        return Result(
            label=label, mode=mode, n=n, control_hz=control_hz, dt_ms=dt_s * 1e3,
            executor=executor, window_s=round(wall, 2), rtf=rtf,
            latency_median_ms=float(s1["latency_median_ms"]),
            latency_p99_ms=float(s1["latency_p99_ms"]),
            latency_samples=int(s1["latency_samples"]),
            answered=answered, stale=stale, late=late, deadline_misses=misses,
            jitter_p50_ms=float(s1.get("jitter_p50_ms", "nan")),
            jitter_p99_ms=float(s1.get("jitter_p99_ms", "nan")),
            steps=steps, cpu_sim=cpu["sim"], cpu_controller=cpu.get("controller", float("nan")),
            cpu_manipulability=cpu.get("manipulability", float("nan")),
            machine_busy=(m1[0] - m0[0]) / max(1, m1[1] - m0[1]), holds=holds,
            composed=composed, transport=transport, profile=profile, us_sim=us_sim,
            us_sim_work=us_sim_work,
            us_controller=us_ctl, us_controller_work=us_ctl_work, us_manipulability=us_man,
            us_manipulability_work=us_man_work,
            us_recorder=1e6 * rec_cpu / steps if steps else float("nan"),
            manip_share=n_manip / steps if steps and manipulability else float("nan"),
            bag_states=bag[0], bag_expected=bag[1], bag_gaps=bag[2],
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
                   note=str(exc).splitlines()[0], composed=kwargs.get("composed", False),
                   transport=kwargs.get("transport", "builtin"),
                   profile=kwargs.get("profile", True))
    print(f"bench_ros: {r.label}: {time.monotonic() - t0:.0f} s"
          + (f" FAILED: {r.note}" if r.note else ""), file=sys.stderr, flush=True)
    return r


def _f(x: float, fmt: str = ".0f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def table(results: list[Result], title: str) -> str:
    head = ("| n | control | dt | processes | transport | mode | RTF | latency median / p99 [ms] "
            "| answered | stale / late | deadline misses | tick jitter p50 / p99 [ms] "
            "| CPU sim / ctl / manip | machine busy | holds RT |")
    rule = "|" + "---|" * 15
    lines = [f"**{title}**", "", head, rule]
    for r in results:
        lat = f"{r.latency_median_ms:.2f} / {r.latency_p99_ms:.2f}"
        cpu = ("one process " + f"{100 * r.cpu_sim:.0f} %" if r.composed else
               f"{100 * r.cpu_sim:.0f} / {_f(100 * r.cpu_controller)} / "
               f"{_f(100 * r.cpu_manipulability)} %")
        holds = "-" if r.mode == "lockstep" else ("yes" if r.holds else "**no**")
        if r.note and r.note != "retry":
            holds = f"**no** ({r.note})"
        elif r.note == "retry":
            holds += " (retry)"
        lines.append(
            f"| {r.n} | {r.control_hz:g} Hz | {r.dt_ms:.3g} ms "
            f"| {'composed' if r.composed else 'separate'} "
            f"| {r.transport}{'' if r.profile else ' (no profile)'} | {r.mode} "
            f"| {r.rtf:.3f} | {lat} | {100 * r.answered:.1f} % | {r.stale} / {r.late} "
            f"| {r.deadline_misses} | {r.jitter_p50_ms:.2f} / {r.jitter_p99_ms:.2f} "
            f"| {cpu} | {100 * r.machine_busy:.0f} % | {holds} |"
        )
    return "\n".join(lines)


def cpu_table(results: list[Result], title: str) -> str:
    """CPU us per control period per node: total, own work, transport + executor."""
    head = ("| n | control | processes | transport | simulator total / work / rest "
            "| controller total / work / rest | manipulability total / work / rest "
            "| recorder total | manipulability states / steps | bag states / published "
            "(missing) |")
    lines = [f"**{title}**", "", head, "|" + "---|" * 10]

    def split(total: float, work: float) -> str:
        return f"{_f(total)} / {_f(work)} / {_f(total - work)}"

    for r in results:
        bag = ("-" if r.bag_states < 0 else
               f"{r.bag_states} / {r.bag_expected} ({r.bag_gaps})")
        lines.append(
            f"| {r.n} | {r.control_hz:g} Hz | {'composed' if r.composed else 'separate'} "
            f"| {r.transport}{'' if r.profile else ' (no profile)'} "
            f"| {split(r.us_sim, r.us_sim_work)} "
            f"| {split(r.us_controller, r.us_controller_work)} "
            f"| {split(r.us_manipulability, r.us_manipulability_work)} "
            f"| {_f(r.us_recorder)} | {_f(100 * r.manip_share, '.1f')} % | {bag} |")
    lines.append("")
    lines.append("CPU in us per control period. A composed process reports its whole CPU "
                 "under simulator total; each node's work is its own (cpu meter).")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sections = ["loop", "profile", "executors", "rates", "sizes", "ratemap", "lockstep"]
    p.add_argument("--only", nargs="+", default=sections, choices=sections)
    p.add_argument("--window-s", type=float, default=None,
                   help="measurement window per run [s wall] (default 20 for the n = 10 "
                   "100 Hz runs, 10 for the sweeps)")
    p.add_argument("--rates", nargs="+", type=float, default=[100, 200, 400, 800, 1000])
    p.add_argument("--sizes", nargs="+", type=int, default=[4, 10, 30, 100])
    p.add_argument("--transports", nargs="+", default=list(TRANSPORTS), choices=TRANSPORTS,
                   help="transports of the loop and profile sections (builtin = shared "
                        "memory + UDPv4, what the suite and the tests get; udp = UDPv4 only)")
    p.add_argument("--map-transport", default="builtin", choices=TRANSPORTS,
                   help="transport of the ratemap section")
    p.add_argument("--no-profile", action="store_true",
                   help="nodes use Fast DDS's defaults, not config/fastdds.xml "
                        "(SNAKE_FASTDDS_PROFILE=0), in the sections other than profile")
    p.add_argument("--quick", action="store_true", help="4 s windows, 1 s warm-up")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    global USE_PROFILE
    USE_PROFILE = not args.no_profile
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

    if "loop" in args.only:
        res = [run_safely(control_hz=hz, window_s=sweep_w, warmup_s=warm, record=True,
                          composed=comp, transport=tr,
                          label=f"loop-{hz:g}-{'composed' if comp else 'separate'}-{tr}")
               for hz in (1000.0, 100.0) for comp in (False, True) for tr in args.transports]
        report("loop", "The loop, n = 10, free running, physics dt = 1 ms, simulator + "
               "controller + manipulability + recorder", res)
        print(cpu_table(res, "CPU per control period of the loop runs") + "\n", flush=True)
    if "profile" in args.only:
        res = [run_safely(control_hz=hz, window_s=sweep_w, warmup_s=warm, record=True,
                          transport=tr, profile=prof,
                          label=f"profile-{hz:g}-{tr}-{'xml' if prof else 'none'}")
               for hz in (1000.0, 400.0) for tr in args.transports for prof in (False, True)]
        report("profile", "config/fastdds.xml against Fast DDS's defaults, n = 10, separate "
               "processes with the recorder", res)
        print(cpu_table(res, "CPU per control period of the profile runs") + "\n", flush=True)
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
        tr = args.map_transport
        for comp in (False, True):
            for n in args.sizes:
                for hz in sorted(args.rates):
                    kw = dict(n=n, control_hz=hz, window_s=sweep_w, warmup_s=warm,
                              composed=comp, transport=tr)
                    tag = f"map-{'composed' if comp else 'separate'}-{n}-{hz:g}"
                    r = run_safely(**kw, label=tag)
                    res.append(r)
                    if not r.holds:  # one retry: a single foreign stall fails a run
                        r = run_safely(**kw, label=f"{tag}-retry")
                        r.note = r.note or "retry"
                        res.append(r)
                    if not r.holds:
                        break
        report("ratemap", "Highest control rate per n, simulator + controller + "
               f"manipulability, {tr} (rates tried upward; a failed rate is retried once)", res)
        print(cpu_table(res, "CPU per control period of the ratemap runs") + "\n")
        for comp in (False, True):
            for n in args.sizes:
                ok = [r.control_hz for r in res if r.n == n and r.holds and r.composed == comp]
                print(f"{'composed' if comp else 'separate'}, n = {n}: highest control rate "
                      "holding real time " + (f"{max(ok):g} Hz" if ok else "none of those tried"))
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
