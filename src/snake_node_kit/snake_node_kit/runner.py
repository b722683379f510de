"""Entry-point plumbing shared by the suite's executables: signals, executor, exit codes.

:func:`ros_process` is the life of a ROS process (signal handlers, rclpy init and shutdown);
:func:`run_node` builds on it and is the whole ``main()`` of a node executable (the three
nodes, the recorder); the replay tool, which publishes from its own loop, uses
:func:`ros_process` directly. Behaviour:

* SIGINT / SIGTERM stop the node cleanly, exit code 0: rclpy is initialised
  without its own signal handlers; a Python handler only sets a flag, and the
  spin loop (``spin_once`` with a short timeout) ends at the next turn, destroys
  the node and shuts rclpy down. So no callback ever runs on a context that a
  signal handler shut down under it (its publish would raise "publisher's
  context is invalid"), and no KeyboardInterrupt is raised at an arbitrary
  point (inside a compiled kernel it would surface as a SystemError). A second
  signal falls back to the default behaviour (KeyboardInterrupt / terminate), unless it
  comes within :data:`REPEAT_WINDOW_S` of the first: Ctrl-C of ``ros2 launch`` reaches a
  node twice at once (the terminal signals the whole process group, and launch forwards
  the signal to each process), and that is one request to stop, not two.
* A bad parameter (ParameterException from rclpy's descriptor checks, a
  ValueError of our schemas or cores, a snake_model error) prints one line
  ``<prog>: error: <message naming the parameter>`` to stderr (:mod:`snake_node_kit.cli`)
  and exits 2, without a traceback. Any other exception propagates (a crash exits
  non-zero).
* Stopping: after the spin loop a ``drain(node, executor)`` hook may spin on until the
  messages DDS already delivered are handled, and a ``finish(node)`` hook runs in any case
  before the node is destroyed (the recorder closes its bag there, also after an error).
  A node that must finish its work on a second signal too (the recorder) passes
  ``repeat_signal_exits=False``.
* The executor is the node's ``executor`` parameter
  (:func:`snake_node_kit.node_fields.executor_field`):
  ``events`` (``rclpy.experimental.EventsExecutor``, the default: about half
  the round-trip latency, see docs/ros.md) or ``single_threaded``. Both are
  driven by ``spin_once(timeout)`` in a loop: the EventsExecutor of this rclpy
  (Jazzy 7.1) never dispatches anything from ``spin()`` and ignores SIGINT
  there, while ``spin_once`` works with timers (also on sim time),
  subscriptions and services.
* ``-h`` / ``--help`` (outside ``--ros-args``) prints :func:`node_help` (what the node does,
  how to set its parameters, each declared parameter with default, unit and range) and exits
  0 before rclpy is initialised: no DDS participant is made.
* ``SIGUSR1`` prints the Python stack of every thread to stderr (:mod:`faulthandler`, from C:
  it works while the main thread is stuck inside a compiled call too) and the process goes
  on. snake-bringup and the tests send it to a node that did not stop within its grace
  period, just before they kill it, so its log says where it hung.
* Fast DDS profile: before rclpy is initialised, :func:`select_fastdds_profile` points
  ``FASTRTPS_DEFAULT_PROFILES_FILE`` (the name Fast DDS 2.14 reads) at the shipped
  ``share/snake_node_kit/config/fastdds.xml`` (heartbeats every 50 ms, 4 MiB socket buffers;
  see the file) unless a profile file is set already or ``SNAKE_FASTDDS_PROFILE=0``.
"""

from __future__ import annotations

import faulthandler
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from snake_node_kit.cli import print_error
from snake_node_kit.node_fields import DEFAULT_EXECUTOR, EXECUTORS

__all__ = ["EXECUTORS", "DEFAULT_EXECUTOR", "bad_input_errors", "help_requested",
           "make_executor", "node_help", "parameters_help", "register_stack_dump", "ros_process",
           "run_node", "select_fastdds_profile", "shutdown_quietly", "spin_until", "steady_clock",
           "stop_handler"]

#: Environment variables through which Fast DDS reads an XML profile file.
PROFILE_VARS = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")

#: Longest wait of one spin turn [s]: bounds the reaction time to a signal when idle.
_SPIN_TIMEOUT_S = 0.1
#: A repeated SIGINT/SIGTERM within this long [s] of the first is the same stop request.
REPEAT_WINDOW_S = 3.0


def steady_clock():
    """A steady (monotonic wall) clock for timers that must not follow sim time.

    Diagnostics, watchdogs and free-running stepping are wall-time matters; a timer on the
    ROS clock of a ``use_sim_time`` node follows /clock instead (with the EventsExecutor of
    this rclpy such a timer fired in a burst at start-up and then never again).
    """
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


def make_executor(kind: str, context=None):
    """An executor of ``kind`` (one of :data:`EXECUTORS`) on ``context``."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if kind == "single_threaded":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    raise ValueError(f"parameter 'executor' must be one of {list(EXECUTORS)}, got {kind!r}")


def select_fastdds_profile(env=None) -> str | None:
    """Point Fast DDS at the suite's profile (config/fastdds.xml) in ``env`` (default
    ``os.environ``) unless a profile file is set there already or ``SNAKE_FASTDDS_PROFILE`` is
    ``0``; returns the profile file in force (None: Fast DDS's defaults). Must run before the
    process's first DDS participant is made (before ``rclpy.init``)."""
    import os

    from snake_node_kit.share import ShareNotFoundError, share_file

    env = os.environ if env is None else env
    for var in PROFILE_VARS:
        if env.get(var):
            return env[var]
    if env.get("SNAKE_FASTDDS_PROFILE", "1") == "0":
        return None
    try:
        path = str(share_file("snake_node_kit", "config/fastdds.xml", env))
    except ShareNotFoundError:
        return None  # an install without it (a source tree): Fast DDS's defaults
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = path  # the variable Fast DDS 2.14 (Jazzy) reads
    return path


def bad_input_errors(*extra: type[BaseException]) -> tuple[type[BaseException], ...]:
    """Exception types that mean a bad parameter or argument (exit 2 with one line), not a
    crash: rclpy's ParameterException, ValueError (our schemas), snake_model errors, ``extra``."""
    from rclpy.exceptions import ParameterException

    import snake_model as sm

    return (ValueError, sm.SnakeModelError, ParameterException, *extra)


def spin_until(executor, stop: threading.Event, context) -> None:
    """Spin ``executor`` with short turns until ``stop`` is set or ``context`` shuts down."""
    while not stop.is_set() and context.ok():
        executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)


def stop_handler(stop: threading.Event, previous: dict, repeat_signal_exits: bool,
                 clock: Callable[[], float] = time.monotonic):
    """The SIGINT/SIGTERM handler of :func:`ros_process`: sets ``stop``; a repeat more than
    :data:`REPEAT_WINDOW_S` after the first signal (by ``clock``), with
    ``repeat_signal_exits``, restores the ``previous`` handlers and raises the signal again
    under them."""
    first: list[float] = []

    def on_signal(signum, frame):  # noqa: ARG001 - signal handler signature
        stop.set()
        now = clock()
        if not first:
            first.append(now)
            return
        if repeat_signal_exits and now - first[0] > REPEAT_WINDOW_S:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            signal.raise_signal(signum)

    return on_signal


@contextmanager
def ros_process(args: list[str] | None = None, *,
                repeat_signal_exits: bool = True) -> Iterator[threading.Event]:
    """rclpy initialised without its signal handlers; yields the event SIGINT/SIGTERM set.

    The first signal only sets the event: the caller finishes its loop and cleans up. With
    ``repeat_signal_exits`` a second signal, more than :data:`REPEAT_WINDOW_S` after the
    first, takes the previous handlers' way out (KeyboardInterrupt / terminate); without,
    every signal just sets the event. On exit rclpy is shut down and the previous handlers
    are restored; after a stop signal they are set to ignore instead, so a repeat arriving
    while the process exits cannot kill it.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    on_signal = stop_handler(stop, previous, repeat_signal_exits)

    for sig in previous:
        signal.signal(sig, on_signal)
    register_stack_dump()
    select_fastdds_profile()
    from snake_node_kit.overrides import set_process_arguments

    set_process_arguments(args)  # the nodes read their parameter sources from it
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        yield stop
    finally:
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            # after a stop signal the process is on its way out: a repeat of that signal (the
            # terminal's and launch's Ctrl-C) may still come, and is ignored (Python resets
            # its own handlers to the default while it exits, but leaves an ignored signal
            # ignored, so the repeat cannot kill it there either)
            signal.signal(sig, signal.SIG_IGN if stop.is_set() else handler)


def register_stack_dump(signum: int = signal.SIGUSR1) -> None:
    """Make ``signum`` (default SIGUSR1) print every thread's Python stack to stderr and let the
    process go on (:func:`faulthandler.register`; a no-op where stderr has no file number)."""
    try:
        faulthandler.register(signum, file=sys.stderr, all_threads=True, chain=False)
    except (AttributeError, ValueError, OSError, RuntimeError):
        pass  # stderr replaced by an object without a file descriptor (an embedding host)


def help_requested(args: Sequence[str] | None = None) -> bool:
    """Whether the command line (default ``sys.argv``) asks for ``-h`` / ``--help`` outside its
    ``--ros-args`` part. Malformed ROS arguments answer False (rclpy.init reports them)."""
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if args is None else args)
    try:
        user = remove_ros_args(argv)
    except Exception:  # noqa: BLE001 - rcl's own error comes from rclpy.init
        return False
    return any(a in ("-h", "--help") for a in user)


def parameters_help(config: type, node_name: str | None = None, *,
                    read_only: bool = False) -> str:
    """How to set the ROS parameters of a node declared by ``config`` (a configuration class of
    :mod:`snake_model.schema`), then each one (:func:`snake_node_kit.params.parameter_help`).
    ``node_name`` (default: the configuration's key) names the parameter file's section;
    ``read_only``: the node applies no run-time change (every parameter is read-only)."""
    from snake_model import schema as sc
    from snake_node_kit.params import parameter_help, parameter_specs

    specs = parameter_specs(config, read_only=read_only)
    node_name = node_name or sc.config_info(config).key
    example = next((s for s in specs if not s.name.startswith("robot.")
                    and s.spec.kind in ("float", "int")), specs[0])
    return (
        "ROS parameters (read at start-up; rclpy rejects a value outside its range, and the\n"
        "node exits 2 naming it, as it does for a key it does not declare). Set them after\n"
        "--ros-args; those marked writable also with `ros2 param set NODE NAME VALUE`:\n"
        f"  -p NAME:=VALUE         one value, e.g. -p {example.name}:="
        f"{sc.format_yaml_value(example.default)}\n"
        "  --params-file FILE     a ROS 2 parameter file: a section per node name,\n"
        f"                         '{node_name}:' (or '/**:') holding 'ros__parameters:' with the\n"
        "                         names below nested at their dots (see config/snake.yaml of\n"
        "                         snake_bringup)\n"
        "  -p use_sim_time:=true  rclpy's own: follow /clock (every node but the simulator)\n"
        "\n" + parameter_help(specs)
    )


def node_help(prog: str, config: type | None, description: str = "",
              node_name: str | None = None, *, read_only: bool = False) -> str:
    """The ``--help`` text of a node executable: usage, ``description``, how it stops and what
    its exit codes mean, and :func:`parameters_help` of ``config`` (if given)."""
    text = (f"usage: {prog} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] "
            f"[-r __ns:=/NS] ...]\n\n")
    if description:
        text += description.strip() + "\n\n"
    text += ("Runs until SIGINT/SIGTERM (exit 0); a bad parameter prints one line naming it "
             "and exits 2.\n")
    if config is not None:
        text += "\n" + parameters_help(config, node_name, read_only=read_only)
    return text


def _module_summary(factory: Callable[[], object]) -> str:
    """The first paragraph of the docstring of the module that defines ``factory``, without
    its reST markup (``:mod:`x``` and ````x```` read as ``x``)."""
    import re

    module = sys.modules.get(getattr(factory, "__module__", ""), None)
    doc = getattr(module, "__doc__", None) or ""
    text = doc.strip().split("\n\n")[0]
    return re.sub(r"(?::\w+:)?`+([^`]+)`+", r"\1", text)


def shutdown_quietly(executor: Any, timeout_s: float = 1.0) -> None:
    """Shut ``executor`` down on the way out of a process, at most ``timeout_s`` [s] of
    waiting for its callbacks; an error there is not worth more than the exit itself."""
    try:
        executor.shutdown(timeout_sec=timeout_s)
    except Exception:  # noqa: BLE001 - best effort on the way out
        pass


def run_node(factory: Callable[[], object], prog: str, args: list[str] | None = None, *,
             parameters: type | None = None,
             description: str | None = None,
             executor: str | None = None,
             drain: Callable[[object, object], object] | None = None,
             finish: Callable[[object], object] | None = None,
             errors: tuple[type[BaseException], ...] = (),
             repeat_signal_exits: bool = True) -> int:
    """Init rclpy, build the node with ``factory()``, spin it until a signal; the exit code.

    Args:
        factory: builds the node (after rclpy is initialised).
        prog: the executable's name in error lines.
        args: the command line for rclpy (``--ros-args ...``); None = ``sys.argv``.
        parameters: the node's declared configuration class, listed by ``--help``; None =
            the factory's own ``CONFIG`` (a :class:`snake_node_kit.configured.ConfiguredNode`).
        description: the first part of ``--help``; None = the first paragraph of the
            docstring of the factory's module.
        executor: executor kind; None = the node's ``executor`` parameter, else
            :data:`DEFAULT_EXECUTOR`.
        drain: ``drain(node, executor)`` after a stop request, before ``finish``.
        finish: ``finish(node)`` before the node is destroyed, also after an error.
        errors: further exception types reported as bad input (exit 2).
        repeat_signal_exits: see :func:`ros_process`.

    Returns 0 after a signal or ``--help``, 2 for bad input (one line on stderr).
    """
    if parameters is None:
        parameters = getattr(factory, "CONFIG", None)
    if help_requested(args):
        applies = getattr(factory, "applies_changes", None)
        print(node_help(prog, parameters, _module_summary(factory) if description is None
                        else description,
                        read_only=not (callable(applies) and applies())), end="")
        return 0
    import rclpy
    from rclpy.executors import ExternalShutdownException

    bad_input = bad_input_errors(*errors)
    with ros_process(args, repeat_signal_exits=repeat_signal_exits) as stop:
        context = rclpy.get_default_context()
        node = None
        spinner = None
        try:
            node = factory()
            kind = executor
            if kind is None:
                kind = node.get_parameter("executor").value if node.has_parameter("executor") \
                    else DEFAULT_EXECUTOR
            spinner = make_executor(kind, context)
            spinner.add_node(node)
            spin_until(spinner, stop, context)
            if drain is not None:
                drain(node, spinner)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except bad_input as exc:
            print_error(prog, exc)
            return 2
        finally:
            if spinner is not None:
                shutdown_quietly(spinner)
            if node is not None:
                if finish is not None:
                    finish(node)
                node.destroy_node()
    return 0
