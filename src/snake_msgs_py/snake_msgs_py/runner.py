"""Entry-point plumbing shared by the suite's nodes: signals, executor choice, exit codes.

:func:`run_node` is the whole ``main()`` of a node executable:

* SIGINT / SIGTERM stop the node cleanly, exit code 0: rclpy is initialised
  without its own signal handlers; a Python handler only sets a flag, and the
  spin loop (``spin_once`` with a short timeout) ends at the next turn, destroys
  the node and shuts rclpy down. So no callback ever runs on a context that a
  signal handler shut down under it (its publish would raise "publisher's
  context is invalid"), and no KeyboardInterrupt is raised at an arbitrary
  point (inside a compiled kernel it would surface as a SystemError). A second
  signal falls back to the default behaviour (KeyboardInterrupt / terminate).
* A bad parameter (ParameterException from rclpy's descriptor checks, a
  ValueError of our schemas or cores, a snake_model error) prints one line
  ``<prog>: <message naming the parameter>`` to stderr and exits 2, without a
  traceback. Any other exception propagates (a crash exits non-zero).
* The executor is the node's ``executor`` parameter (:func:`executor_spec`):
  ``events`` (``rclpy.experimental.EventsExecutor``, the default: about half
  the round-trip latency, see docs/ros.md) or ``single_threaded``. Both are
  driven by ``spin_once(timeout)`` in a loop: the EventsExecutor of this rclpy
  (Jazzy 7.1) never dispatches anything from ``spin()`` and ignores SIGINT
  there, while ``spin_once`` works with timers (also on sim time),
  subscriptions and services.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

from .params import ParamSpec

__all__ = ["EXECUTORS", "DEFAULT_EXECUTOR", "executor_spec", "make_executor", "run_node",
           "steady_clock"]

#: Executor kinds of the ``executor`` parameter.
EXECUTORS = ("events", "single_threaded")
#: Measured default (docs/ros.md, bench/bench_ros.py).
DEFAULT_EXECUTOR = "events"
#: Longest wait of one spin turn [s]: bounds the reaction time to a signal when idle.
_SPIN_TIMEOUT_S = 0.1


def executor_spec() -> ParamSpec:
    """The ``executor`` parameter every node of the suite declares."""
    return ParamSpec(
        "executor", DEFAULT_EXECUTOR,
        "Executor spinning the node: events = rclpy.experimental.EventsExecutor (lower "
        "latency), single_threaded = rclpy.executors.SingleThreadedExecutor.",
        choices=EXECUTORS,
    )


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


def run_node(factory: Callable[[], object], prog: str, args: list[str] | None = None) -> int:
    """Init rclpy, build the node with ``factory()``, spin it until a signal; the exit code."""
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    import snake_model as sm

    stop = []
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}

    def on_signal(signum, frame):  # noqa: ARG001 - signal handler signature
        stop.append(signum)
        for sig, handler in previous.items():  # a second signal: the default behaviour
            signal.signal(sig, handler)

    for sig in previous:
        signal.signal(sig, on_signal)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    context = rclpy.get_default_context()
    node = None
    executor = None
    try:
        node = factory()
        kind = node.get_parameter("executor").value if node.has_parameter("executor") \
            else DEFAULT_EXECUTOR
        executor = make_executor(kind, context)
        executor.add_node(node)
        while not stop and context.ok():
            executor.spin_once(timeout_sec=_SPIN_TIMEOUT_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, sm.SnakeModelError, ParameterException) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    finally:
        if executor is not None:
            try:
                executor.shutdown(timeout_sec=1.0)
            except Exception:  # noqa: BLE001 - best effort on the way out
                pass
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
