"""``snake-goal``: send a goal path on ``goal_path`` and exit once the controller has it.

    snake-goal [--namespace NS] line [--start X Y] [--direction DX DY]   (default: the x axis)
    snake-goal circle --center X Y --radius R [--cw] [--segments K]
    snake-goal waypoints X1 Y1 X2 Y2 [X3 Y3 ...]

``--wait-s S`` and ``--keep`` go before or after the subcommand; negative numbers in any
notation (``-2``, ``-.5``, ``-1e3``, ``-1.5e-3``) are values (``line --start 0 -1e3``).

A path of 2 poses is a line through them (direction first -> second, extended
both ways); more poses are a polyline; a circle is sent as a closed polyline
of ``--segments`` points. A point equal to the one before it is dropped; a goal
the controller would reject (fewer than 2 distinct points, NaN/inf) is refused
here, exit 2, before anything is sent.

The goal is stamped with a stamp of its own (the wall clock in ns) and latched
(transient local). The tool waits for the controller (the node ``controller`` of
its namespace) to subscribe ``goal_path``, publishes, and waits for
acknowledgments on ``goal_accepted`` carrying that stamp: from the controller,
and from every other subscriber of ``goal_path`` that acknowledges goals (the
manipulability node, the recorder, or any node that also publishes
``goal_accepted``), every one it has seen since it started. It exits 0 once they all
have it and the graph has settled: no subscriber of ``goal_path`` without a node name yet,
none new for :data:`SETTLE_S` (two of the suite's Fast DDS announcement periods, see
``config/fastdds.xml``: a running recorder discovered late is still waited for). Exit 1 at
``--wait-s``,
naming on stderr the nodes that did not get it. With ``--keep`` it stays up
(latched) until Ctrl-C whatever the acknowledgments, so nodes started later
still get the goal. Remaps and namespaces work as for any node
(``--ros-args -r __ns:=/snake1``, or ``--namespace /snake1``). The goal is in the
world frame ``odom``, which every robot shares (``snake_msgs_py.names.frames``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from snake_msgs_py.names import check_namespace
from snake_node_kit.cli import (
    NumberArgumentParser,
    checked,
    finite_float,
    non_negative_float,
    print_error,
    print_warning,
    with_ros_namespace,
)

__all__ = [
    "ACKNOWLEDGING_NODES",
    "CONTROLLER_NODE",
    "SETTLE_S",
    "UNKNOWN_NODE",
    "AckTracker",
    "goal_points",
    "main",
    "sendable_points",
]

PROG = "snake-goal"
#: The node that must acknowledge the goal, in the tool's namespace.
CONTROLLER_NODE = "controller"
#: Names of the suite's nodes that acknowledge every goal they take. A goal_path subscriber
#: with one of these names is waited for even before its goal_accepted publisher shows in the
#: graph (endpoints of one process can be discovered one after the other).
ACKNOWLEDGING_NODES = ("controller", "manipulability", "recorder")
#: The graph has settled once no goal_path subscriber has appeared (or been named) for this
#: long [s, wall], counted from the tool's node creation: two announcement periods of the
#: suite's Fast DDS profile (0.5 s, config/fastdds.xml), so every running participant of the
#: suite has announced itself meanwhile. Measured with that profile under load 7 on 2 cores:
#: every goal_path subscriber of a running snake-bringup seen within 0.43 s of node creation.
SETTLE_S = 1.0
#: The node name the graph gives an endpoint before its participant's node list arrived.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"
#: Consecutive points closer than this [m] are one point (the controller's polyline refuses
#: zero-length segments, and its goal reader paths whose points are all within 1e-9 m).
SAME_POINT_M = 1e-9
#: Longest wait of one spin turn [s]: graph changes do not wake the executor, so it polls.
_TURN_S = 0.02


def goal_points(args: argparse.Namespace) -> np.ndarray:
    """(k, 2) points [m] of the goal described by the parsed arguments (as given)."""
    if args.kind == "line":
        start = np.array(args.start, dtype=float)
        d = np.array(args.direction, dtype=float)
        norm = float(np.hypot(*d))
        if not np.isfinite(norm) or norm == 0.0:
            raise ValueError(f"--direction must be a non-zero vector, got {args.direction}")
        return np.vstack((start, start + d / norm))
    if args.kind == "circle":
        if not (args.radius > 0.0 and math.isfinite(args.radius)):
            raise ValueError(f"--radius must be > 0, got {args.radius}")
        if args.segments < 8:
            raise ValueError(f"--segments must be >= 8, got {args.segments}")
        sign = -1.0 if args.cw else 1.0
        t = sign * np.linspace(0.0, 2.0 * math.pi, args.segments + 1)
        c = np.array(args.center, dtype=float)
        return c + args.radius * np.column_stack((np.cos(t), np.sin(t)))
    coords = np.array(args.coords, dtype=float)
    if coords.size % 2 or coords.size < 4:
        raise ValueError(
            f"waypoints need pairs X Y, at least two points; got {coords.size} numbers"
        )
    return coords.reshape(-1, 2)


def sendable_points(points_xy_m) -> tuple[np.ndarray, int]:
    """The points to send and how many repeated points were dropped.

    A point within :data:`SAME_POINT_M` of the point kept before it is dropped. What remains
    is checked with the controller's own reader (``snake_controller.paths.path_from_points``),
    so a goal that leaves here is one the controller accepts.

    Raises:
        ValueError: NaN/inf coordinates, or fewer than 2 distinct points (the message gives
            the points).
    """
    pts = np.asarray(points_xy_m, dtype=np.float64)
    if not np.isfinite(pts).all():
        bad = pts[~np.isfinite(pts).all(axis=1)]
        raise ValueError(f"goal coordinates must be finite, got {bad[0].tolist()}")
    keep = [0]
    for i in range(1, len(pts)):
        if math.hypot(*(pts[i] - pts[keep[-1]])) > SAME_POINT_M:
            keep.append(i)
    if len(keep) < 2:
        raise ValueError(
            f"the goal needs at least 2 distinct points, got {len(pts)} points that all "
            f"coincide at {pts[0].tolist()} (a zero-length path has no direction)"
        )
    out = pts[keep]
    from snake_controller.errors import PathError
    from snake_controller.paths import path_from_points

    try:
        path_from_points(out)
    except PathError as exc:
        raise ValueError(f"the controller would reject this goal: {exc}") from None
    return out, len(pts) - len(out)


#: Defaults of the options that go before or after the subcommand.
WAIT_S_DEFAULT = 10.0


def _common_options(*, defaults: bool) -> argparse.ArgumentParser:
    """The options every subcommand takes, as a parent parser.

    The top-level parser gets them with their defaults; each subcommand gets them with
    ``argparse.SUPPRESS`` defaults, so that ``snake-goal --keep line`` keeps the ``--keep``
    given before the subcommand (a subparser's defaults would overwrite it).
    """
    def default(value):
        return value if defaults else argparse.SUPPRESS

    common = NumberArgumentParser(add_help=False)
    common.add_argument("--wait-s", type=non_negative_float("s"),
                        default=default(WAIT_S_DEFAULT), metavar="S",
                        help="seconds to wait for the controller and the acknowledgments; "
                             f"exit 1 after (default {WAIT_S_DEFAULT:g})")
    common.add_argument("--keep", action="store_true", default=default(False),
                        help="stay up (latched) until Ctrl-C")
    common.add_argument("--namespace", default=default(None), metavar="NS",
                        type=checked(check_namespace),
                        help="the robot to send the goal to (its goal_path and controller); "
                             "the same as --ros-args -r __ns:=NS")
    return common


def _parser() -> argparse.ArgumentParser:
    """The parser; ``--wait-s`` and ``--keep`` go before or after the subcommand, and negative
    numbers in any notation (-2, -.5, -1e3, -1.5e-3) are values."""
    p = NumberArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                             parents=[_common_options(defaults=True)],
                             epilog="--wait-s and --keep go before or after the subcommand "
                                    "(snake-goal line --keep); negative numbers are values "
                                    "in any notation (line --start 0 -1e3). "
                                    "'snake-goal KIND --help' shows a kind's arguments.")
    sub = p.add_subparsers(dest="kind", required=True)
    common = [_common_options(defaults=False)]
    line = sub.add_parser("line", parents=common,
                          help="a straight line through --start along --direction")
    line.add_argument("--start", nargs=2, type=finite_float, default=(0.0, 0.0),
                      metavar=("X", "Y"), help="a point of the line [m] (default 0 0)")
    line.add_argument("--direction", nargs=2, type=finite_float, default=(1.0, 0.0),
                      metavar=("DX", "DY"), help="its direction, any length (default 1 0)")
    circ = sub.add_parser("circle", parents=common,
                          help="a circle, counter-clockwise unless --cw")
    circ.add_argument("--center", nargs=2, type=finite_float, required=True, metavar=("X", "Y"),
                      help="[m]")
    circ.add_argument("--radius", type=finite_float, required=True, help="[m]")
    circ.add_argument("--cw", action="store_true")
    circ.add_argument("--segments", type=int, default=72)
    wp = sub.add_parser("waypoints", parents=common,
                        help="a polyline through X1 Y1 X2 Y2 ...")
    wp.add_argument("coords", nargs="+", type=finite_float,
                    help="X1 Y1 X2 Y2 ...: the points [m], in pairs")
    return p


def fully_qualified(namespace: str, name: str) -> str:
    """``/ns/name`` of a node (``/name`` in the root namespace)."""
    return f"{namespace.rstrip('/')}/{name}"


@dataclass
class AckTracker:
    """Who must acknowledge the goal of ``stamp_ns`` and who did.

    ``controller`` (a fully qualified name) must always; so must every subscriber of the goal
    topic that acknowledges goals: it also publishes on the acknowledgment topic, or it bears
    one of :data:`ACKNOWLEDGING_NODES`' names. Every such subscriber seen at any
    :meth:`update` stays expected (the graph of a new participant fills in over time, and an
    endpoint may show before its node's name). Feed it the graph with :meth:`update` and the
    acknowledgments with :meth:`on_ack`; :meth:`settled` says whether the graph has been quiet
    for :data:`SETTLE_S` (``started_s``: when the tool's node was created, same clock).
    """

    stamp_ns: int
    controller: str
    started_s: float = 0.0
    subscribers: set[str] = field(default_factory=set)
    acknowledging: set[str] = field(default_factory=set)
    acked: list[str] = field(default_factory=list)
    #: goal_path subscribers whose node name is not known yet (at the last update)
    unnamed: int = 0
    #: when the last new subscriber (or one more unnamed endpoint) was seen [s]
    changed_s: float | None = None

    def update(self, subscribers, ack_publishers, now_s: float = 0.0) -> None:
        """Graph at ``now_s`` [s]: ``(namespace, name)`` of the goal topic's subscribers and
        of the acknowledgment topic's publishers."""
        subs = {(ns, name) for ns, name in subscribers if name != UNKNOWN_NODE}
        unnamed = sum(1 for _, name in subscribers if name == UNKNOWN_NODE)
        pubs = {fully_qualified(ns, name) for ns, name in ack_publishers}
        seen = {fully_qualified(ns, name) for ns, name in subs}
        if not seen <= self.subscribers or unnamed > self.unnamed:
            self.changed_s = now_s
        self.unnamed = unnamed
        self.subscribers |= seen
        self.acknowledging |= {fully_qualified(ns, name) for ns, name in subs
                               if name in ACKNOWLEDGING_NODES
                               or fully_qualified(ns, name) in pubs}

    def settled(self, now_s: float) -> bool:
        """No unnamed goal_path subscriber, and none new for :data:`SETTLE_S` until
        ``now_s`` (counted from ``started_s`` at the earliest)."""
        last = max(self.started_s, self.changed_s if self.changed_s is not None else -1e300)
        return self.unnamed == 0 and now_s - last >= SETTLE_S

    def on_ack(self, stamp_ns: int, node: str) -> bool:
        """Take one acknowledgment; True if it is for this goal and new."""
        if stamp_ns != self.stamp_ns or node in self.acked:
            return False
        self.acked.append(node)
        return True

    @property
    def expected(self) -> set[str]:
        return {self.controller} | self.acknowledging

    @property
    def missing(self) -> list[str]:
        return sorted(self.expected - set(self.acked))

    @property
    def controller_subscribed(self) -> bool:
        return self.controller in self.subscribers

    def why(self, node: str) -> str:
        if node not in self.subscribers:
            return f"{node} (no such subscriber of goal_path)"
        return f"{node} (subscribed, but no acknowledgment)"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``snake-goal``: 0 the goal arrived, 1 it did not in time, 2 bad input."""
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else [PROG, *argv]
    parser = _parser()
    args = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        pts, dropped = sendable_points(goal_points(args))
        argv = with_ros_namespace(argv, args.namespace)
    except ValueError as exc:
        print_error(PROG, exc)  # one line, before anything touches DDS
        return 2
    if dropped:
        print_warning(PROG, f"dropped {dropped} repeated point(s); sending {len(pts)}")

    import rclpy
    from nav_msgs.msg import Path
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Header

    from snake_msgs_py import cdr
    from snake_msgs_py import conventions as cv
    from snake_msgs_py import conversions as cx
    from snake_node_kit.runner import ros_process

    with ros_process(argv) as stop:
        node = rclpy.create_node("snake_goal")
        started_s = time.monotonic()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            # a stamp of its own (wall clock, also with use_sim_time): the acknowledgments
            # of this goal are told apart from those of earlier goals by it
            stamp_ns = time.time_ns()
            tracker = AckTracker(stamp_ns,
                                 fully_qualified(node.get_namespace(), CONTROLLER_NODE),
                                 started_s=started_s)
            reported = args.keep  # with --keep, acknowledgments are reported as they come

            def on_ack(msg: Header) -> None:
                if tracker.on_ack(*cx.goal_ack(msg)) and reported:
                    print(f"{PROG}: acknowledged by {msg.frame_id}", flush=True)

            node.create_subscription(Header, cv.TOPIC_GOAL_ACCEPTED, on_ack,
                                     cv.QOS_GOAL_ACCEPTED)
            pub = node.create_publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
            topic = pub.topic_name
            ack_topic = node.resolve_topic_name(cv.TOPIC_GOAL_ACCEPTED)

            def look() -> None:
                tracker.update(
                    [(i.node_namespace, i.node_name)
                     for i in node.get_subscriptions_info_by_topic(topic)],
                    [(i.node_namespace, i.node_name)
                     for i in node.get_publishers_info_by_topic(ack_topic)],
                    time.monotonic())

            deadline = time.monotonic() + args.wait_s
            look()
            while not tracker.controller_subscribed and not stop.is_set() \
                    and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=_TURN_S)
                look()
            pub.publish(cdr.path_bytes(stamp_ns, pts))
            while not stop.is_set():
                look()
                now = time.monotonic()
                if (not tracker.missing and tracker.settled(now)) or now >= deadline:
                    break
                executor.spin_once(timeout_sec=_TURN_S)
            if stop.is_set() and not args.keep:
                print(f"{PROG}: interrupted before the goal was acknowledged", file=sys.stderr)
                return 1
            missing = tracker.missing
            sent = f"sent a {args.kind} of {len(pts)} poses on {topic}"
            if missing:
                print(f"{PROG}: {sent}; not acknowledged within {args.wait_s:g} s by "
                      f"{', '.join(tracker.why(n) for n in missing)}", file=sys.stderr,
                      flush=True)
                if not args.keep:
                    return 1
            else:
                print(f"{PROG}: {sent}; acknowledged by {', '.join(tracker.acked)}", flush=True)
            if args.keep:
                reported = True
                while not stop.is_set():
                    executor.spin_once(timeout_sec=0.1)
            return 0
        finally:
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()


if __name__ == "__main__":
    raise SystemExit(main())
