"""``snake-goal``: publish a goal path on ``goal_path`` and exit.

    snake-goal line [--start X Y] [--direction DX DY]        (default: the x axis toward +x)
    snake-goal circle --center X Y --radius R [--cw] [--segments K]
    snake-goal waypoints X1 Y1 X2 Y2 [X3 Y3 ...]

A path of 2 poses is a line through them (direction first -> second, extended
both ways); more poses are a polyline; a circle is sent as a closed polyline
of ``--segments`` points. The message is latched (transient local): the tool
waits up to ``--wait-s`` for a subscriber, publishes, waits until the
subscribers acknowledged it, and exits 0 (1 if nobody subscribed in time).
With ``--keep`` it stays up, so controllers started later still get the goal.
Remaps and namespaces work as for any node (``--ros-args -r __ns:=/snake1``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from snake_msgs_py.cli import finite_float, non_negative_float

__all__ = ["goal_points", "main"]


def goal_points(args: argparse.Namespace) -> np.ndarray:
    """(k, 2) points [m] of the goal described by the parsed arguments."""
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


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="snake-goal", description=__doc__.split("\n\n")[0])
    p.add_argument("--wait-s", type=non_negative_float("s"), default=10.0,
                   help="seconds to wait for a subscriber (default 10)")
    p.add_argument("--keep", action="store_true", help="stay up (latched) until Ctrl-C")
    sub = p.add_subparsers(dest="kind", required=True)
    line = sub.add_parser("line", help="a straight line through --start along --direction")
    line.add_argument("--start", nargs=2, type=finite_float, default=(0.0, 0.0),
                      metavar=("X", "Y"))
    line.add_argument("--direction", nargs=2, type=finite_float, default=(1.0, 0.0),
                      metavar=("DX", "DY"))
    circ = sub.add_parser("circle", help="a circle, counter-clockwise unless --cw")
    circ.add_argument("--center", nargs=2, type=finite_float, required=True, metavar=("X", "Y"))
    circ.add_argument("--radius", type=finite_float, required=True, help="[m]")
    circ.add_argument("--cw", action="store_true")
    circ.add_argument("--segments", type=int, default=72)
    wp = sub.add_parser("waypoints", help="a polyline through X1 Y1 X2 Y2 ...")
    wp.add_argument("coords", nargs="+", type=finite_float)
    return p


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else ["snake-goal", *argv]
    parser = _parser()
    args = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        pts = goal_points(args)
    except ValueError as exc:
        parser.error(str(exc))
    if not np.isfinite(pts).all():
        parser.error("goal coordinates must be finite")

    from nav_msgs.msg import Path
    from rclpy.duration import Duration
    from rclpy.executors import ExternalShutdownException

    from snake_msgs_py import conventions as cv
    from snake_msgs_py.conversions import path_msg

    rclpy.init(args=argv)
    node = None
    try:
        node = rclpy.create_node("snake_goal")
        pub = node.create_publisher(Path, cv.TOPIC_GOAL_PATH, cv.QOS_LATCHED)
        deadline = time.monotonic() + args.wait_s
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        msg = path_msg(node.get_clock().now().nanoseconds, pts)
        pub.publish(msg)
        topic = pub.topic_name
        if pub.get_subscription_count() == 0:
            if not args.keep:
                print(f"snake-goal: no subscriber on {topic} within {args.wait_s:g} s",
                      file=sys.stderr)
                return 1
        else:
            pub.wait_for_all_acked(Duration(seconds=max(1.0, args.wait_s)))
        print(f"snake-goal: sent a {args.kind} of {len(pts)} poses on {topic}")
        if args.keep:
            rclpy.spin(node)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
