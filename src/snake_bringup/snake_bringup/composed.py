"""``snake-composed``: the suite's nodes in one process, spun by one executor.

    snake-composed [--record DIR] [--no-manipulability] [--wait-for-goal S] [--ros-args ...]

also ``python -m snake_bringup.composed`` and ``snake-bringup --composed``. The simulator,
controller, manipulability (unless ``--no-manipulability``) and recorder (with ``--record``)
nodes are made in one rclpy context and added to one ``rclpy.experimental.EventsExecutor``;
``--ros-args`` apply to all of them as they would to separate processes (``--params-file``
entries and ``-p node:name:=value`` select a node by name). Every node but the simulator runs on
sim time, the recorder's callbacks take no message info (its ``executor`` is ``events``: its
``publish_time`` is the wall time of reception). With ``--wait-for-goal S`` the simulator is
made only once the controller (and the manipulability node) hold a ``goal_path`` (at most S
seconds of wall time, then it starts with a warning), so its first state is answered with the
goal in force; ``snake-bringup --composed`` passes it when it sends the goal.

Why: the nodes share one DDS participant, so a message between them goes through Fast DDS's
intra-process delivery, not through a socket, and no process switch lies on the loop; but
every callback of every node takes turns on one thread (one core), so the physics, the
control law and the sigma2 search must fit in one control period together. docs/ros.md
compares the two with bench/bench_ros.py and says when to pick which.

Stopping is as for the separate nodes (:mod:`snake_node_kit.runner`): SIGINT/SIGTERM end the
spin loop, the recorder takes what DDS has delivered and closes its bag, the nodes are
destroyed; exit 0, or 2 with one line for a bad parameter.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from snake_node_kit.cli import new_path, non_negative_float

__all__ = ["PROG", "composed_nodes", "main"]

PROG = "snake-composed"


def _sim_time_overrides(**more):
    from rclpy.parameter import Parameter

    return [Parameter("use_sim_time", Parameter.Type.BOOL, True)] + [
        Parameter(k, value=v) for k, v in more.items()]


def composed_nodes(*, record: Path | None = None, manipulability: bool = True,
                   simulator: bool = True, context=None) -> list:
    """The suite's nodes for one process: [recorder], [manipulability], controller, simulator.

    The simulator comes last (``simulator=False`` leaves it out, for :func:`simulator_node`):
    it holds t = 0 until its peers are matched, and in one participant they are matched as
    soon as they exist. ``context`` goes to every node. If a node cannot be made, those made
    already are destroyed (a recorder closes its bag) and the error propagates.

    Raises:
        the nodes' own errors for bad parameters (ValueError kinds, ParameterException,
        RecorderError).
    """
    from snake_controller.manipulability_node import ManipulabilityNode
    from snake_controller.node import ControllerNode

    nodes = []
    try:
        if record is not None:
            from snake_tools.recorder import RecorderNode

            nodes.append(RecorderNode(
                output=record, context=context,
                parameter_overrides=_sim_time_overrides(executor="events")))
        if manipulability:
            nodes.append(ManipulabilityNode(context=context,
                                            parameter_overrides=_sim_time_overrides()))
        nodes.append(ControllerNode(context=context, parameter_overrides=_sim_time_overrides()))
        if simulator:
            nodes.append(simulator_node(context))
    except BaseException:
        for node in reversed(nodes):
            node.destroy_node()
        raise
    return nodes


def simulator_node(context=None):
    """The simulator node (wall time: it owns /clock)."""
    from snake_sim.node import SimulatorNode

    return SimulatorNode(context=context)


def _has_goal(nodes) -> bool:
    """Whether every node that takes a goal_path has accepted one."""
    counts = [n.counters["goals"] for n in nodes if "goals" in getattr(n, "counters", {})]
    return bool(counts) and min(counts) > 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--record", type=new_path, default=None, metavar="DIR",
                   help="also record every suite topic into the bag folder DIR")
    p.add_argument("--no-manipulability", action="store_true",
                   help="leave the manipulability node out")
    p.add_argument("--wait-for-goal", type=non_negative_float("s"), default=0.0, metavar="S",
                   help="make the simulator once controller and manipulability hold a "
                        "goal_path, waiting at most S seconds (wall; default 0: at once)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the composed suite until SIGINT/SIGTERM; the exit code (0, or 2 for bad input)."""
    import rclpy
    from rclpy.utilities import remove_ros_args

    from snake_node_kit.cli import print_error
    from snake_node_kit.runner import (
        bad_input_errors,
        make_executor,
        ros_process,
        shutdown_quietly,
        spin_until,
    )
    from snake_tools.recorder import RecorderError

    argv = list(sys.argv if argv is None else argv)
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    bad_input = bad_input_errors(RecorderError)
    # every signal only asks to stop: a second Ctrl-C cannot cut the bag's summary short
    with ros_process(argv, repeat_signal_exits=False) as stop:
        context = rclpy.get_default_context()
        nodes: list = []
        executor = None
        recorder = None
        try:
            nodes = composed_nodes(record=args.record, simulator=False,
                                   manipulability=not args.no_manipulability)
            recorder = nodes[0] if args.record is not None else None
            executor = make_executor("events", context)
            for node in nodes:
                executor.add_node(node)
            deadline = time.monotonic() + args.wait_for_goal
            while (not _has_goal(nodes) and time.monotonic() < deadline
                   and not stop.is_set() and context.ok()):
                executor.spin_once(timeout_sec=0.01)
            if args.wait_for_goal > 0.0 and not _has_goal(nodes):
                nodes[-1].get_logger().warn(
                    f"no goal_path within --wait-for-goal {args.wait_for_goal:g} s: starting "
                    "the simulator without one")
            nodes.append(simulator_node(context))
            executor.add_node(nodes[-1])
            spin_until(executor, stop, context)
            # the simulator steps no more (in lockstep it would go on answering the
            # controller while the recorder drains): its last state is the bag's last
            nodes[-1].stop_stepping()
            nodes[-1].log_stop()
            if recorder is not None:
                recorder.drain(executor)
        except bad_input as exc:
            print_error(PROG, exc)
            return 2
        finally:
            if executor is not None:
                shutdown_quietly(executor)
            if recorder is not None:
                recorder.close()
            for node in reversed(nodes):
                node.destroy_node()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
