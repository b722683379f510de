"""``snake-bringup``: start the whole suite, one process per node, and stop it cleanly.

    snake-bringup [--config FILE] [--duration SIM_SECONDS] [--record DIR | --no-record]
                  [--no-goal] [--mode lockstep|free_running] [--composed | --loop in-process]
                  [--log-dir DIR] [--foxglove [PORT]] [--print-config]

Starts ``simulator``, ``manipulability`` and ``controller`` (and the recorder
unless ``--no-record``) as child processes of this Python, with the ROS
parameter file ``--config`` (default: the shipped ``config/snake.yaml``) and
``use_sim_time`` for every node but the simulator; sends the default goal (the
x axis toward +x, latched) unless ``--no-goal``; runs until the sim time
reaches ``--duration`` or Ctrl-C; then stops every node with SIGINT (SIGKILL
after a grace period) and exits 0. ``--duration D`` means the states at t = 0 .. D inclusive
(D = 30 s at 100 Hz: 3001 states, the last at 30.00 s; the last control period at or before
D): the simulator is given ``stop_at_s = D`` and stops stepping there itself, so a bag of
``--duration D`` ends at D exactly, at any load. If a node dies, or the simulator's clock
does not start, it stops the rest and exits 1 naming the node. A ``--config`` that rcl
would refuse (a YAML syntax error, a top level that is not node name -> ``ros__parameters``),
or whose values break the schema of a node it starts (``control_period_s: -0.01`` under
``simulator``: the rule is ``> 0``), is refused with one line naming the file, the line, the
node, the parameter, the value and the rule, exit 2, before anything starts (no log folder, no
bag); and so is a key that no node would use: under a section naming a node
(``controller:``, ``/**/controller:``) one that node does not declare, under ``/**:`` one
that no node of the suite declares, or a section matching no node
(:mod:`snake_bringup.config_check`; the nodes themselves refuse the same at start).
``--print-config`` prints, per node, each parameter's value and whether it came from the
file (its line), from snake-bringup's ``-p`` or from the default, and exits 0 without
starting anything. Each
node's output goes to ``LOG_DIR/<node>.log``. ``--foxglove [PORT]`` also starts the Foxglove bridge
(``snake-foxglove``, node ``foxglove``, on 127.0.0.1:PORT, default 8765).

When recording, a lockstep simulator steps at most ``RECORDER_WINDOW_STATES`` (100) states past
the newest state the recorder reports written (``record_progress``): the bag holds every state
at any load; it also steps at most ``MONITOR_WINDOW_STATES`` (5) states past the newest one
the manipulability monitor has answered (its ``alpha_m`` stamps), so its outputs (``alpha_m``,
``manipulability``) hold every state too (separate nodes only). The simulator holds t = 0
until its peers are matched: it is told how many subscribers of ``joint_states`` (controller,
manipulability and, when recording, the recorder, with ``--foxglove`` the bridge) and
publishers of ``joint_commands`` (the controller) to wait for.
With a goal, the simulator is started once the controller and the manipulability node (and the
recorder, which writes it first) have acknowledged the goal on ``goal_accepted``, so the first
state is answered with the goal in force.

With ``--composed`` the nodes run in one child process on one executor
(:mod:`snake_bringup.composed`, log ``suite.log``): the simulator is made there once the goal
is in; everything else is the same (a Foxglove bridge stays a process of its own). docs/ros.md
says when to pick which.

With ``--loop in-process`` the suite runs in the real-time mode (:mod:`snake_bringup.rt_edge`,
``snake-realtime``, log ``realtime.log``): the simulator core and the controller in one loop
process of their own, the nodes ``simulator``, ``controller`` and ``manipulability`` at its ROS
edge, every period recorded from the loop's own data (no separate recorder). A Foxglove bridge
stays a process of its own.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from snake_node_kit import share
from snake_node_kit.cli import positive_float, print_error

# the lockstep windows of snake-bringup and of the launch file: one setting each
from .launch_plan import MONITOR_WINDOW_STATES, RECORDER_WINDOW_STATES  # noqa: F401

__all__ = ["PROG", "main", "check_config", "default_config_path", "node_configs", "NodeProcess",
           "recorder_available"]

PROG = "snake-bringup"

STARTUP_TIMEOUT_S = 60.0
STOP_GRACE_S = 10.0
#: How long a node that did not stop gets to write its stacks (SIGUSR1) before SIGKILL [s].
STACK_DUMP_WAIT_S = 1.0
#: Packages whose install prefixes the children get in AMENT_PREFIX_PATH.
SUITE_PACKAGES = ("snake_model", "snake_bag", "snake_msgs_py", "snake_node_kit", "snake_sim",
                  "snake_controller", "snake_tools", "snake_bringup")


def default_config_path() -> Path:
    """The shipped ``config/snake.yaml`` of the installed snake_bringup.

    Looked up in the package's share folder (``AMENT_PREFIX_PATH`` first, then where the
    package is installed: see :mod:`snake_node_kit.share`), else in the source tree next to this
    module (``src/snake_bringup/config/``).

    Raises:
        ShareNotFoundError: neither has the file; the message says what was searched and how
            to install the suite.
    """
    try:
        return share.share_file("snake_bringup", Path("config") / "snake.yaml")
    except share.ShareNotFoundError:
        source = Path(__file__).resolve().parents[1] / "config" / "snake.yaml"
        if source.is_file():
            return source
        raise


@dataclass
class NodeProcess:
    """One child process running a node."""

    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None

    def start(self, env: dict[str, str]) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "wb")  # noqa: SIM115 - kept open for the child's lifetime
        self.proc = subprocess.Popen(
            self.argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
            start_new_session=True,
        )
        log.close()

    def poll(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    def interrupt(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass

    def dump_stack(self, wait_s: float = STACK_DUMP_WAIT_S) -> None:
        """Ask the node for its threads' stacks (SIGUSR1: :mod:`snake_node_kit.runner`), into
        its log, and give it up to ``wait_s`` [s] to write them."""
        if self.proc is None or self.proc.poll() is not None:
            return
        try:
            os.kill(self.proc.pid, signal.SIGUSR1)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + wait_s
        while self.proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

    def tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--config", type=Path, default=None,
                   help="ROS 2 parameter file (default: the shipped config/snake.yaml)")
    p.add_argument("--duration", type=positive_float("s"), default=None, metavar="SIM_SECONDS",
                   help="run the states at t = 0 .. SIM_SECONDS inclusive, then stop [s]: "
                        "30 at 100 Hz is 3001 states, the last at 30.00 s (the simulator "
                        "stops stepping there itself, so the bag ends there exactly; the last "
                        "control period at or before it; default: run until Ctrl-C)")
    rec = p.add_mutually_exclusive_group()
    rec.add_argument("--record", type=Path, default=None, metavar="DIR",
                     help="record every suite topic into the bag folder DIR")
    rec.add_argument("--no-record", action="store_true", help="do not record")
    p.add_argument("--no-goal", action="store_true", help="do not send the default goal")
    p.add_argument("--mode", choices=("lockstep", "free_running"), default=None,
                   help="override the simulator's mode parameter")
    p.add_argument("--composed", action="store_true",
                   help="run every node in one process on one executor (see docs/ros.md)")
    p.add_argument("--loop", choices=("nodes", "in-process"), default="nodes",
                   help="nodes: one process per node (default); in-process: the real-time "
                        "mode, simulator and controller in one loop process (snake-realtime)")
    p.add_argument("--log-dir", type=Path, default=None,
                   help="folder for the nodes' logs (default: next to the bag, or runs/)")
    p.add_argument("--foxglove", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                   help="also start the Foxglove bridge on ws://127.0.0.1:PORT (default 8765; "
                        "unauthenticated, loopback only)")
    p.add_argument("--print-config", action="store_true",
                   help="print each node's parameters, with where each value comes from (the "
                        "file and its line, -p or the default), and exit without starting")
    return p


def _node_argv(module: str, config: Path, *, sim_time: bool, extra: list[str]) -> list[str]:
    argv = [sys.executable, "-m", module, "--ros-args", "--params-file", str(config)]
    if sim_time:
        argv += ["-p", "use_sim_time:=true"]
    return argv + extra


def node_configs(names) -> dict[str, type]:
    """The configuration class (the parameter schema) of each suite node named."""
    out: dict[str, type] = {}
    for name in names:
        if name == "simulator":
            from snake_sim.node_config import SimulatorNodeConfig as cls
        elif name == "controller":
            from snake_controller.node_config import ControllerNodeConfig as cls
        elif name == "manipulability":
            from snake_controller.node_config import ManipulabilityNodeConfig as cls
        elif name == "recorder":
            from snake_tools.recorder_config import RecorderNodeConfig as cls
        elif name == "foxglove":
            from snake_tools.foxglove_config import FoxgloveNodeConfig as cls
        else:
            raise KeyError(f"no suite node {name!r}")
        out[name] = cls
    return out


def check_config(config: Path, nodes) -> dict[str, dict]:
    """Refuse a parameter file before any node starts: one that rcl would refuse (syntax,
    layout), one with a key that none of ``nodes`` (names) would use
    (:func:`snake_bringup.config_check.check_config`), or one whose values break the schema
    of a node in ``nodes``, as that node would at its start
    (:func:`snake_node_kit.params.check_parameter_file`).

    Returns the file's values per node (:func:`check_parameter_file`).

    Raises:
        ParameterFileError: one line naming the file, the line, the node, the parameter, the
            value and the rule.
    """
    from snake_node_kit.params import check_parameter_file

    from .config_check import check_config as check_keys

    check_keys(config, list(nodes))  # a key no node would use, a section matching none
    return check_parameter_file(config, node_configs(nodes))


def recorder_available() -> bool:
    """Whether the recorder node (snake_tools.recorder) can be imported."""
    try:
        import snake_tools.recorder  # noqa: F401
    except ImportError:
        return False
    return True


class _Refused(Exception):
    """Bad input found before anything starts: ``main`` prints it (one line) and exits 2."""


@dataclass
class _Plan:
    """What ``main`` runs: the checked arguments turned into paths and node processes."""

    config: Path
    record_dir: Path | None
    log_dir: Path
    end_ns: int  # the stamp of the last state of --duration [ns]; -1 without --duration
    sim_extra: list[str]  # the simulator's -p arguments, but stop_at_s
    stop_extra: list[str]  # its stop_at_s (none without --duration)
    nodes: list[NodeProcess]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``snake-bringup``: 0 stopped cleanly, 1 a node failed, 2 bad input."""
    args = _parser().parse_args(argv)
    try:
        plan = _plan(args)
    except _Refused as exc:
        print_error(PROG, exc.args[0])
        return 2
    if args.print_config:
        from .config_check import config_report

        shown = [n for n in plan.nodes if args.loop != "in-process" or n.name != "recorder"]
        print(config_report({n.name: n.argv for n in shown}), end="")
        return 0
    if args.loop == "in-process" or args.composed:
        plan.nodes = _suite_processes(args, plan)
    return _run(args, plan)


def _plan(args: argparse.Namespace) -> _Plan:
    """Check the arguments and the parameter file and plan the node processes.

    Raises:
        _Refused: a missing or refused parameter file, a bad ``--foxglove`` port, a bag folder
            that exists or a recorder that is not installed, or options that exclude each other.
    """
    config = _config_path(args)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    record_dir = _record_dir(args, stamp)
    started = ["simulator", "manipulability", "controller"]
    started += ["recorder"] * (record_dir is not None) + ["foxglove"] * (args.foxglove is not None)
    try:  # every node gets the file: refuse it here, not in each node's log
        checked = check_config(config, started)
    except ValueError as exc:
        raise _Refused(exc) from None
    end_ns = -1
    if args.duration is not None:
        from snake_sim.core import SimConfig
        from snake_sim.timing import periods_in

        period_s = checked["simulator"].get("control_period_s", SimConfig().control_period_s)
        end_ns = periods_in(args.duration, period_s) * round(period_s * 1e9)
    if args.log_dir is not None:
        log_dir = args.log_dir
    elif record_dir is not None:
        log_dir = record_dir.parent / f"{record_dir.name}-logs"
    else:
        log_dir = Path("runs") / f"logs-{stamp}"
    sim_extra, stop_extra = _simulator_arguments(args, record_dir)
    plan = _Plan(config, record_dir, log_dir, end_ns, sim_extra, stop_extra, [])
    plan.nodes = _node_processes(args, plan)
    if args.composed and args.loop == "in-process":
        raise _Refused("--composed and --loop in-process exclude each other")
    return plan


def _config_path(args: argparse.Namespace) -> Path:
    """The parameter file: ``--config`` or the shipped one (checked for ``--foxglove`` too).

    Raises:
        _Refused: no shipped file without ``--config``, a bad port, or no such file.
    """
    if args.config is not None:
        config = args.config
    else:
        try:
            config = default_config_path()
        except share.ShareNotFoundError as exc:
            raise _Refused(f"no --config FILE given, and the shipped parameter file is "
                           f"not found: {exc}") from None
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        raise _Refused(f"--foxglove PORT must be in 0..65535, got {args.foxglove}")
    if not config.is_file():
        raise _Refused(f"parameter file {str(config)!r} not found")
    return config


def _record_dir(args: argparse.Namespace, stamp: str) -> Path | None:
    """The bag folder: ``--record``, else ``runs/run-STAMP`` if the recorder is installed, None
    with ``--no-record``.

    Raises:
        _Refused: the recorder is not installed for ``--record``, or the folder exists.
    """
    if args.no_record:
        return None
    record_dir: Path | None = None
    if args.record is not None:
        record_dir = args.record
    elif recorder_available():
        record_dir = Path("runs") / f"run-{stamp}"
    if record_dir is not None and not recorder_available():
        raise _Refused("the recorder (snake_tools.recorder) is not installed")
    if record_dir is not None and record_dir.exists():
        raise _Refused(f"{str(record_dir)!r} exists already")
    return record_dir


def _simulator_arguments(args: argparse.Namespace,
                         record_dir: Path | None) -> tuple[list[str], list[str]]:
    """The simulator's ``-p`` arguments from snake-bringup: (all but stop_at_s, stop_at_s)."""
    # node-qualified: a plain "-p mode:=..." loses against the file's "simulator:" entry
    sim_extra = [] if args.mode is None else ["-p", f"simulator:mode:={args.mode}"]
    # the simulator starts stepping once these are matched: controller + manipulability
    # (+ recorder) read joint_states, the controller writes joint_commands
    state_readers = 2 + (record_dir is not None) + (args.foxglove is not None)
    sim_extra += ["-p", f"simulator:start_joint_states_subscribers:={state_readers}",
                  "-p", "simulator:start_joint_commands_publishers:=1"]
    if not args.composed and args.loop == "nodes":
        # lockstep: never more than MONITOR_WINDOW_STATES states past what the monitor
        # answered (its own process; the composed and in-process suites are left as they are)
        sim_extra += ["-p", f"simulator:monitor_window_states:={MONITOR_WINDOW_STATES}"]
    if record_dir is not None:
        # lockstep: never more than RECORDER_WINDOW_STATES states past what the bag holds
        sim_extra += ["-p", f"simulator:recorder_window_states:={RECORDER_WINDOW_STATES}"]
    # the simulator stops stepping at the last state of --duration itself: stopping it from
    # here when /clock gets there would let it step on while the signal travels
    stop_extra = ([] if args.duration is None
                  else ["-p", f"simulator:stop_at_s:={float(args.duration)!r}"])
    return sim_extra, stop_extra


def _node_processes(args: argparse.Namespace, plan: _Plan) -> list[NodeProcess]:
    """One process per node: the recorder first (if recording), the bridge last (if asked)."""
    config, log_dir = plan.config, plan.log_dir
    nodes = [
        NodeProcess("simulator", _node_argv("snake_sim.node", config, sim_time=False,
                                            extra=plan.sim_extra + plan.stop_extra),
                    log_dir / "simulator.log"),
        NodeProcess("manipulability", _node_argv("snake_controller.manipulability_node", config,
                                                 sim_time=True, extra=[]),
                    log_dir / "manipulability.log"),
        NodeProcess("controller", _node_argv("snake_controller.node", config, sim_time=True,
                                             extra=[]), log_dir / "controller.log"),
    ]
    if args.foxglove is not None:
        nodes.append(NodeProcess(
            "foxglove",
            _node_argv("snake_tools.foxglove_bridge", config, sim_time=True,
                       extra=["-p", f"foxglove:port:={args.foxglove}"]),
            log_dir / "foxglove.log",
        ))
    if plan.record_dir is not None:
        nodes.insert(0, NodeProcess(
            "recorder",
            _node_argv("snake_tools.recorder", config, sim_time=True,
                       extra=["-p", f"output:={plan.record_dir}"]),
            log_dir / "recorder.log",
        ))
    return nodes


def _suite_processes(args: argparse.Namespace, plan: _Plan) -> list[NodeProcess]:
    """With ``--loop in-process`` or ``--composed``: the Foxglove bridge (if planned) and the
    one process that holds the suite (name ``suite``)."""
    config, record_dir = plan.config, plan.record_dir
    if args.loop == "in-process":
        argv = [sys.executable, "-m", "snake_bringup.rt_edge"]
        if record_dir is not None:
            argv += ["--record", str(record_dir)]
        if args.duration is not None:  # the loop stops there exactly (lockstep runs fast)
            argv += ["--duration", f"{args.duration!r}"]
        if not args.no_goal:  # period 0 runs with the goal, as in the other modes
            argv += ["--wait-for-goal", f"{STARTUP_TIMEOUT_S:g}"]
        argv += ["--ros-args", "--params-file", str(config), *plan.sim_extra]
        log = plan.log_dir / "realtime.log"
    else:
        argv = [sys.executable, "-m", "snake_bringup.composed"]
        if record_dir is not None:
            argv += ["--record", str(record_dir)]
        if not args.no_goal:
            argv += ["--wait-for-goal", f"{STARTUP_TIMEOUT_S:g}"]
        argv += ["--ros-args", "--params-file", str(config), *plan.sim_extra, *plan.stop_extra]
        log = plan.log_dir / "suite.log"
    return [n for n in plan.nodes if n.name == "foxglove"] + [NodeProcess("suite", argv, log)]


class _Watch:
    """What snake-bringup's own node sees while the suite runs: the sim time from ``/clock``,
    the goal's acknowledgements, and whether SIGINT or SIGTERM came."""

    def __init__(self) -> None:
        self.sim_ns = -1  # the newest /clock [ns]; -1 before the first
        self.acked: set[str] = set()  # the nodes that acknowledged the goal
        self.interrupted = False
        self.node = None
        self.executor = None

    def on_signal(self, signum, frame) -> None:  # noqa: ARG002 - signal handler signature
        self.interrupted = True

    def open(self, *, goal: bool) -> None:
        """Create the node ``snake_bringup``: read ``/clock`` and, with ``goal``, publish the
        default goal (latched) and read its acknowledgements."""
        import rclpy
        from nav_msgs.msg import Path as PathMsg
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from snake_msgs_py import conventions as cv
        from snake_msgs_py.cdr import path_bytes
        from snake_msgs_py.conversions import time_ns

        self.node = rclpy.create_node("snake_bringup")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

        def on_clock(msg):
            self.sim_ns = time_ns(msg.clock)

        self.node.create_subscription(Clock, cv.TOPIC_CLOCK, on_clock, cv.QOS_CLOCK)
        if goal:
            from std_msgs.msg import Header

            def on_ack(msg: Header) -> None:
                if time_ns(msg.stamp) == 0:  # the stamp of this goal
                    self.acked.add(msg.frame_id)

            self.node.create_subscription(Header, cv.TOPIC_GOAL_ACCEPTED, on_ack,
                                          cv.QOS_GOAL_ACCEPTED)
            goal_pub = self.node.create_publisher(PathMsg, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
            goal_pub.publish(path_bytes(0, [[0.0, 0.0], [1.0, 0.0]]))

    def spin_once(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def close(self) -> None:
        if self.node is not None:
            self.node.destroy_node()


def _dead(nodes: list[NodeProcess]) -> list[str]:
    """The nodes whose process has exited, with their exit codes."""
    return [f"{n.name} (exit code {n.poll()})" for n in nodes if n.poll() is not None]


def _run(args: argparse.Namespace, plan: _Plan) -> int:
    """Start the planned processes, run until done, interrupted or failed, and stop them all:
    the exit code of ``main`` (0 or 1)."""
    # the children find the suite's share through the ament index even without an export
    env = share.ros_environment(SUITE_PACKAGES)
    env.setdefault("PYTHONUNBUFFERED", "1")

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from snake_node_kit.runner import register_stack_dump

    register_stack_dump()  # SIGUSR1: where this process is, as in every node of the suite
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    watch = _Watch()
    # the process that holds the simulator: it starts last and stops first
    simulator = next(n for n in plan.nodes if n.name in ("simulator", "suite"))
    stop_reason = "done"
    failed: list[str] = []
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, watch.on_signal)
    signal.signal(signal.SIGTERM, watch.on_signal)
    try:
        watch.open(goal=not args.no_goal)
        _start(args, plan, env, watch, simulator)
        stop_reason, failed = _run_until_stop(args, plan, watch, simulator)
    except ExternalShutdownException:
        stop_reason = "interrupted"
    finally:
        failed += _stop(plan.nodes, simulator)
        watch.close()
        rclpy.try_shutdown()
        signal.signal(signal.SIGINT, previous)
    if failed:
        for n in plan.nodes:
            if any(f.startswith(n.name) for f in failed):
                print(f"--- last lines of {n.log_path}:\n{n.tail(60)}", file=sys.stderr)
        print(f"{PROG}: FAILED: {'; '.join(failed)}", file=sys.stderr)
        return 1
    print(f"snake-bringup: stopped ({stop_reason}); logs in {plan.log_dir}")
    if plan.record_dir is not None:
        print(f"snake-bringup: bag: {plan.record_dir}")
    return 0


def _start(args: argparse.Namespace, plan: _Plan, env: dict[str, str], watch: _Watch,
           simulator: NodeProcess) -> None:
    """Start every process, the one that holds the simulator last: with a goal and one
    process per node, once the nodes that take the goal have acknowledged it."""
    for n in plan.nodes:
        if n is not simulator:
            n.start(env)
    if not args.no_goal and not args.composed and args.loop == "nodes":
        # the simulator starts once the goal is in force: acknowledged by the nodes that
        # take it (a match seen by this publisher may not be one seen by the reader yet,
        # and a goal delivered later would leave the first states unanswered)
        takers = {"/controller", "/manipulability"} | (
            {"/recorder"} if plan.record_dir is not None else set())
        _wait_for_acks(watch, takers, plan.nodes)
    simulator.start(env)
    started = ", ".join(f"{n.name} (pid {n.proc.pid})" for n in plan.nodes)
    print(f"snake-bringup: started {started}; logs in {plan.log_dir}", flush=True)
    if plan.record_dir is not None:
        print(f"snake-bringup: recording into {plan.record_dir}")


def _wait_for_acks(watch: _Watch, takers: set[str], nodes: list[NodeProcess]) -> None:
    """Spin until every node in ``takers`` acknowledged the goal, a node died, a signal came or
    ``STARTUP_TIMEOUT_S`` passed (then warn and go on)."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while (not takers <= watch.acked and not watch.interrupted and not _dead(nodes)
           and time.monotonic() < deadline):
        watch.spin_once(0.01)
    if not takers <= watch.acked and not watch.interrupted and not _dead(nodes):
        print(f"{PROG}: warning: the goal was not acknowledged by "
              f"{', '.join(sorted(takers - watch.acked))} within {STARTUP_TIMEOUT_S:g} s; "
              "starting the simulator anyway", file=sys.stderr, flush=True)


def _run_until_stop(args: argparse.Namespace, plan: _Plan, watch: _Watch,
                    simulator: NodeProcess) -> tuple[str, list[str]]:
    """Spin, printing the sim time every 5 s of it, until the run ends: (why, failures).

    Why: ``done`` (the last state of ``--duration`` is out, or the real-time loop ran its
    ``--duration``), ``interrupted`` (a signal) or ``failure`` (a node died, or no ``/clock``
    within ``STARTUP_TIMEOUT_S``; the failures name them).
    """
    t0 = time.monotonic()
    last_report = -10.0
    while True:
        watch.spin_once(0.05)
        if watch.interrupted:
            return "interrupted", []
        if (args.loop == "in-process" and args.duration is not None
                and simulator.poll() == 0):
            return "done", []  # the real-time loop ran its --duration and stopped cleanly
        dead = _dead(plan.nodes)
        if dead:
            return "failure", dead
        t_sim = watch.sim_ns * 1e-9
        if watch.sim_ns < 0 and time.monotonic() - t0 > STARTUP_TIMEOUT_S:
            return "failure", [f"simulator (no /clock within {STARTUP_TIMEOUT_S:g} s)"]
        if plan.end_ns >= 0 and watch.sim_ns >= plan.end_ns:
            return "done", []  # the last state of --duration is out (the simulator stopped there)
        if t_sim - last_report >= 5.0:
            last_report = t_sim
            wall = time.monotonic() - t0
            print(f"snake-bringup: sim time {t_sim:6.1f} s, wall {wall:6.1f} s", flush=True)


def _stop(nodes: list[NodeProcess], simulator: NodeProcess) -> list[str]:
    """Stop every process with SIGINT, SIGKILL after ``STOP_GRACE_S``: the ones killed."""
    # the simulator first: it stops stepping and waits until its readers have the last
    # states (a recorder still takes them in); then controller first, recorder last
    if simulator.proc is not None:
        simulator.interrupt()
        grace = time.monotonic() + STOP_GRACE_S
        while simulator.poll() is None and time.monotonic() < grace:
            time.sleep(0.02)
    for n in reversed(nodes):
        if n.poll() is None:
            n.interrupt()
    killed = []
    deadline = time.monotonic() + STOP_GRACE_S
    for n in reversed(nodes):
        while n.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        if n.poll() is None:
            n.dump_stack()  # where it hangs, into its log (printed with the failure)
            n.kill()
            killed.append(f"{n.name} (did not stop within {STOP_GRACE_S:g} s)")
    for n in nodes:
        if n.proc is not None:
            n.proc.wait()
    return killed


if __name__ == "__main__":
    raise SystemExit(main())
