"""``snake-replay``: publish a rosbag2 (Jazzy) MCAP bag's messages with their original timing.

    snake-replay BAG [--rate R] [--topics T ...] [--exclude T ...] [--start S] [--loop]
                 [--clock] [--wait-subscribers N] [--wait-timeout S] [--delay S]
                 [--ack-timeout S] [--namespace NS] [--ros-args ...]

* **What.** Every topic of the bag except ``joint_commands`` (default: replaying the recorded
  commands into a running simulator would fight the controller; name it in ``--topics`` to
  replay it), or exactly the ``--topics`` given; minus ``--exclude``. Names match the bag's
  topic names, either exactly or without the leading namespace (``joint_states`` matches
  ``/joint_states`` and ``/snake1/joint_states``).
* **Bytes.** The stored CDR bytes are published as they are (raw publishing), so a subscriber
  gets exactly what the recorder received.
* **Timing.** Message k is published at ``t_start + (log_time_k - log_time_0) / R`` (wall,
  monotonic clock), where log_time_0 is the bag's first log time plus ``--start`` seconds;
  messages with equal log times go out back to back in bag order. The wait is a sleep to 1 ms
  before the deadline and a short busy wait after it (median error about 0.01-0.05 ms, see
  docs/bags.md). A bag recorded with sim time replays at sim-time pace.
* **QoS.** Each publisher offers what the recorded publishers offered (channel metadata
  ``offered_qos_profiles``): reliable if any of them was, transient local if any was (a
  latched goal stays latched for subscribers that join later, while the replay runs), history
  keep-last: the recorded depth for transient local (1 where the graph did not report one),
  at least :data:`DEFAULT_DEPTH` for volatile topics (room for reliable repair).
* **Clock.** ``--clock`` publishes ``/clock`` (rosgraph_msgs/Clock) so that nodes with
  ``use_sim_time`` follow the bag: the bag's own ``/clock`` messages if it has any (they are
  then replayed even if ``--topics`` leaves them out), else one Clock with the log time before
  each message whose log time is later than the last one sent. Without ``--clock`` a recorded
  ``/clock`` is replayed like any other selected topic.
* **Loop.** ``--loop`` starts again at the beginning after the last message (sim time then
  jumps back: nodes with use_sim_time see a time reset).
* **Start-up and end.** ``--wait-subscribers N`` waits (at most ``--wait-timeout`` s, then
  warns and goes on) until every replayed publisher has N subscribers, so that volatile
  messages are not published before anyone listens; ``--delay S`` then waits S seconds more.
  (The count is the replay's side of each DDS match; the subscriber's side may complete a
  moment later, and a volatile subscriber misses what was published before: give it
  ``--delay``, or ``--loop``.) At the end it waits up to
  ``--ack-timeout`` s (default 3.5: Fast DDS acknowledges on its 3 s heartbeat) for reliable
  subscribers to acknowledge everything sent.
* **Damaged bags** are read up to the damage (one warning line per problem); a file that is
  not a ROS 2 MCAP bag exits 2 with one line on stderr. SIGINT/SIGTERM stop the replay
  (exit 0).
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import threading
import time
import warnings
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from snake_bag import BagError, BagMessage, BagWarning, bag_info, read_bag
from snake_msgs_py.names import (
    TOPIC_CLOCK,
    TOPIC_DIAGNOSTICS,
    TOPIC_TF,
    check_namespace,
    robot_namespaces,
    split_namespace,
)
from snake_node_kit.cli import (
    checked,
    non_negative_float,
    positive_float,
    print_error,
    print_warning,
)
from snake_node_kit.runner import ros_process

__all__ = [
    "DEFAULT_DEPTH",
    "DEFAULT_EXCLUDED",
    "ReplayError",
    "ReplayPlan",
    "ScheduledMessage",
    "moved_topic",
    "plan_replay",
    "publisher_qos",
    "schedule",
    "main",
]

#: History depth of a replay publisher when the bag does not say (volatile topics). Deep, so
#: that reliable delivery to a subscriber that falls behind for a moment can repair from it.
DEFAULT_DEPTH = 1000
#: Topics left out unless named in --topics (by their last name component): the commands, and
#: ``/tf``, which the bag writers derive from ``head_pose`` for viewers (no node publishes it,
#: and its type, tf2_msgs, is not on PyPI; with a ROS install ``--topics /tf`` replays it).
DEFAULT_EXCLUDED = ("joint_commands", "tf")
CLOCK_TOPIC = "/clock"
#: Topics every robot of a bag shares (absolute names): kept with ``--namespace``.
_SHARED_TOPICS = (TOPIC_TF, TOPIC_CLOCK, TOPIC_DIAGNOSTICS)
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
#: Sleep until this long before a deadline, then busy-wait [s].
_SPIN_S = 0.001


class ReplayError(ValueError):
    """The replay cannot run as asked; the message names the bag, topic or option."""


@dataclass(frozen=True)
class ReplayTopic:
    """A topic to publish: bag name, type and the QoS profiles its publishers offered."""

    name: str
    type: str
    offered_qos: list[dict[str, Any]]
    message_count: int


@dataclass(frozen=True)
class ReplayPlan:
    """What :func:`schedule` replays: the bag, the topics and the timeline origin.

    ``origin_ns`` is the log time replayed at t = 0 (the bag's first log time + start);
    ``synthesize_clock``: publish /clock from the log times (the bag has no /clock).
    """

    bag: Path
    topics: dict[str, ReplayTopic]
    origin_ns: int
    end_ns: int
    synthesize_clock: bool
    problems: tuple[str, ...]
    #: the robot's namespace chosen with ``--namespace`` (None: every topic of the bag)
    namespace: str | None = None

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.origin_ns) * 1e-9


class ScheduledMessage(NamedTuple):
    """A message and when to publish it: seconds after the replay start (already / rate)."""

    at_s: float
    topic: str
    data: bytes | None  # None: a synthesized Clock of log_time_ns
    log_time_ns: int


def _matches(pattern: str, topic: str) -> bool:
    pattern = pattern.strip()
    if pattern.startswith("/"):
        return pattern == topic
    return topic == "/" + pattern or topic.endswith("/" + pattern)


def _in_namespace(topic: str, namespace: str) -> bool:
    """Whether a bag topic belongs to the robot of ``namespace``: under it, or one of the
    topics every robot shares (``/tf``, ``/clock``, ``/diagnostics``)."""
    ns, _ = split_namespace(topic)
    return ns == namespace or topic in _SHARED_TOPICS


def moved_topic(topic: str, recorded_ns: str | None, node_ns: str) -> str:
    """The name a recorded topic is published on: a topic of the robot recorded in
    ``recorded_ns`` moves into the replay node's namespace when that is not the root
    (``--namespace /snake1 --ros-args -r __ns:=/ghost``: ``/snake1/joint_states`` ->
    ``/ghost/joint_states``); every other topic keeps its recorded name."""
    if recorded_ns is None or node_ns == "/" or recorded_ns == node_ns:
        return topic
    ns, base = split_namespace(topic)
    if ns != recorded_ns:
        return topic
    return node_ns.rstrip("/") + "/" + base


def plan_replay(
    bag: str | Path,
    *,
    topics: Sequence[str] | None = None,
    exclude: Sequence[str] = (),
    start_s: float = 0.0,
    clock: bool = False,
    namespace: str | None = None,
) -> ReplayPlan:
    """Choose the topics and the timeline of a replay (no ROS needed).

    ``namespace``: only the topics of the robot in that namespace (``/snake1/...``) and the
    bag's topics shared by every robot (``/tf``, ``/clock``, ``/diagnostics``).

    Raises:
        BagError: not a readable bag.
        ReplayError: a ``--topics``/``--exclude`` name matches no topic of the bag, nothing is
            left to replay, or ``start_s`` is negative or past the end.
    """
    if not math.isfinite(start_s) or start_s < 0.0:
        raise ReplayError(f"--start must be a number of seconds >= 0, got {start_s!r}")
    info = bag_info(bag)
    available = {t["name"]: t for t in info["topics"]}
    if namespace is not None:
        ns = check_namespace(namespace)
        robots = robot_namespaces(available)
        if ns not in robots:
            raise ReplayError(f"{bag}: no robot in namespace {ns!r}; the bag holds "
                              f"{', '.join(robots) or 'none'} (namespaces of joint_states)")
        available = {n: t for n, t in available.items() if _in_namespace(n, ns)}
    for pattern in list(topics or ()) + list(exclude):
        if not any(_matches(pattern, name) for name in available):
            raise ReplayError(
                f"{bag}: no topic matches {pattern!r}; the bag has {sorted(available)}"
            )
    if topics:
        chosen = [n for n in available if any(_matches(p, n) for p in topics)]
    else:
        chosen = [
            n for n in available if not any(_matches(p, n) for p in DEFAULT_EXCLUDED)
        ]
    chosen = [n for n in chosen if not any(_matches(p, n) for p in exclude)]
    has_clock = CLOCK_TOPIC in available and available[CLOCK_TOPIC]["message_count"] > 0
    if clock and has_clock and CLOCK_TOPIC not in chosen:
        chosen.append(CLOCK_TOPIC)
    chosen = [n for n in chosen if available[n]["message_count"] > 0]
    if not chosen:
        raise ReplayError(f"{bag}: no messages to replay on the selected topics")
    if info["start_ns"] is None:
        raise ReplayError(f"{bag}: the bag holds no messages")
    origin = info["start_ns"] + int(round(start_s * 1e9))
    if origin > info["end_ns"]:
        raise ReplayError(
            f"--start {start_s:g} s is past the end of {bag} (duration "
            f"{info['duration_ns'] * 1e-9:.3f} s)"
        )
    return ReplayPlan(
        bag=Path(bag),
        topics={
            n: ReplayTopic(
                n, available[n]["type"], list(available[n]["offered_qos_profiles"]),
                available[n]["message_count"],
            )
            for n in sorted(chosen)
        },
        origin_ns=origin,
        end_ns=info["end_ns"],
        synthesize_clock=clock and not has_clock,
        problems=tuple(info["problems"]),
        namespace=None if namespace is None else check_namespace(namespace),
    )


def schedule(plan: ReplayPlan, rate: float = 1.0) -> Iterator[ScheduledMessage]:
    """The messages of one pass of ``plan`` with their publication times, lazily.

    ``at_s = (log_time - origin) / rate``; messages before the origin are skipped. With
    ``plan.synthesize_clock`` a Clock item (``data=None``) precedes every message whose log time
    is later than the last Clock's.

    Raises:
        ReplayError: rate not a positive finite number.
    """
    if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0.0):
        raise ReplayError(f"--rate must be a finite number > 0, got {rate!r}")
    last_clock = -1
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BagWarning)  # reported once by plan_replay's caller
        messages: Iterable[BagMessage] = read_bag(plan.bag, topics=set(plan.topics))
        for m in messages:
            if m.log_time_ns < plan.origin_ns:
                continue
            at = (m.log_time_ns - plan.origin_ns) * 1e-9 / rate
            if plan.synthesize_clock and m.log_time_ns > last_clock:
                last_clock = m.log_time_ns
                yield ScheduledMessage(at, CLOCK_TOPIC, None, m.log_time_ns)
            yield ScheduledMessage(at, m.topic, m.data, m.log_time_ns)


def publisher_qos(offered: Sequence[dict[str, Any]]):
    """rclpy QoSProfile for replaying a topic whose publishers offered ``offered`` (dicts).

    Reliable if any offered profile was reliable (or none is known), transient local if any
    was. History keep-last: transient local with the largest recorded depth (the number of
    latched messages; 1 if unknown, as Fast DDS reports none), volatile with at least
    :data:`DEFAULT_DEPTH`. Deadline, lifespan and liveliness keep rclpy's defaults.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = not offered or any(q.get("reliability") == "reliable" for q in offered)
    transient = any(q.get("durability") == "transient_local" for q in offered)
    depths = [int(q.get("depth") or 0) for q in offered if q.get("history") == "keep_last"]
    recorded = max(depths, default=0)
    if transient:  # the depth is the number of latched messages: keep it
        depth = recorded if recorded > 0 else 1
    else:  # only the re-send buffer of reliable delivery: deep
        depth = max(recorded, DEFAULT_DEPTH)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


def _sleep_until(deadline: float, stop: threading.Event) -> bool:
    """Wait until ``time.monotonic() >= deadline``; False if ``stop`` was set meanwhile."""
    while True:
        left = deadline - time.monotonic()
        if stop.is_set():
            return False
        if left <= 0.0:
            return True
        if left > _SPIN_S:
            time.sleep(min(left - _SPIN_S, 0.05))
        # else: busy-wait the last millisecond (time.sleep overshoots by 50-100 us)


class Replayer:
    """Publishers for a :class:`ReplayPlan` on ``node``, and the timed publishing loop."""

    def __init__(self, node, plan: ReplayPlan) -> None:
        from snake_msgs_py.conversions import MessageError, message_class

        self.node = node
        self.plan = plan
        self.publishers: dict[str, Any] = {}
        node_ns = node.get_namespace()
        for name, topic in plan.topics.items():
            try:
                cls = message_class(topic.type)
            except MessageError as err:
                raise ReplayError(f"topic {name}: {err}") from None
            self.publishers[name] = node.create_publisher(
                cls, moved_topic(name, plan.namespace, node_ns), publisher_qos(topic.offered_qos)
            )
        self._clock_cls = None
        if plan.synthesize_clock:
            from rclpy.qos import QoSProfile, ReliabilityPolicy
            from rosgraph_msgs.msg import Clock

            self._clock_cls = Clock
            self.publishers[CLOCK_TOPIC] = node.create_publisher(
                Clock, CLOCK_TOPIC,
                QoSProfile(depth=DEFAULT_DEPTH, reliability=ReliabilityPolicy.RELIABLE),
            )
        self.published = 0

    def wait_for_subscribers(self, count: int, timeout_s: float,
                             stop: threading.Event) -> list[str]:
        """Wait until every publisher has ``count`` subscribers; the topics still short."""
        deadline = time.monotonic() + timeout_s
        while True:
            short = [n for n, p in self.publishers.items() if p.get_subscription_count() < count]
            if not short or stop.is_set() or time.monotonic() >= deadline:
                return short
            time.sleep(0.01)

    def _clock_bytes(self, t_ns: int) -> bytes:
        from rclpy.serialization import serialize_message

        msg = self._clock_cls()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        return serialize_message(msg)

    def run(self, rate: float, stop: threading.Event, *, loop: bool = False) -> int:
        """Publish the plan (repeatedly with ``loop``) until done or ``stop``; messages sent."""
        while True:
            items = schedule(self.plan, rate)
            # The first item opens and scans the bag (milliseconds): the clock starts after.
            first = next(items, None)
            start = time.monotonic()
            for item in itertools.chain([first] if first is not None else [], items):
                # The next item is read (a chunk decompressed) after the previous one was
                # published, in the slack before its deadline.
                if not _sleep_until(start + item.at_s, stop):
                    return self.published
                data = item.data if item.data is not None else self._clock_bytes(item.log_time_ns)
                self.publishers[item.topic].publish(data)
                self.published += 1
            if not loop or stop.is_set():
                return self.published

    def wait_acked(self, timeout_s: float = 3.5) -> bool:
        """Wait (at most ``timeout_s`` in all) until reliable subscribers acknowledged all."""
        from rclpy.duration import Duration

        ok = True
        deadline = time.monotonic() + timeout_s
        for pub in self.publishers.values():
            left = max(0.0, deadline - time.monotonic())
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
        return ok


# ------------------------------------------------------------------------------ CLI

PROG = "snake-replay"


def _error(text: str) -> None:
    print_error(PROG, text)


def _warn(text: str) -> None:
    print_warning(PROG, text)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Publish the messages of a rosbag2 (Jazzy) MCAP bag with their original "
                    "timing and QoS (raw bytes).",
    )
    p.add_argument("bag", help="bag folder (NAME/ with NAME_k.mcap) or one .mcap file")
    p.add_argument("--rate", type=positive_float(), default=1.0, metavar="R",
                   help="speed factor: publish at log-time differences / R (default 1)")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                   help="replay only these topics (default: all but joint_commands)")
    p.add_argument("--exclude", nargs="+", default=[], metavar="TOPIC",
                   help="leave these topics out")
    p.add_argument("--start", type=non_negative_float(), default=0.0, metavar="S",
                   help="start S seconds (log time) into the bag (default 0)")
    p.add_argument("--loop", action="store_true", help="start again after the last message")
    p.add_argument("--clock", action="store_true",
                   help="publish /clock: the bag's own, else from the log times")
    p.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                   help="before starting, wait until each topic has N subscribers (default 0)")
    p.add_argument("--wait-timeout", type=non_negative_float(), default=10.0, metavar="S",
                   help="longest wait for --wait-subscribers [s] (default 10)")
    p.add_argument("--delay", type=non_negative_float(), default=0.0, metavar="S",
                   help="wait S seconds more before the first message (default 0)")
    p.add_argument("--ack-timeout", type=non_negative_float(), default=3.5, metavar="S",
                   help="at the end, wait this long for reliable subscribers to acknowledge "
                        "everything [s] (default 3.5: Fast DDS acknowledges on its 3 s "
                        "heartbeat)")
    p.add_argument("--namespace", default=None, metavar="NS", type=checked(check_namespace),
                   help="replay only the robot of this namespace (and the shared /tf, /clock, "
                        "/diagnostics); with --ros-args -r __ns:=OTHER its topics move there")
    p.add_argument("--quiet", action="store_true", help="no summary line at the end")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``snake-replay``; returns the exit code (0 done, 2 bad input)."""
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    if args.wait_subscribers < 0:
        _error(f"--wait-subscribers must be >= 0, got {args.wait_subscribers}")
        return 2
    try:
        plan = plan_replay(args.bag, topics=args.topics, exclude=args.exclude,
                           start_s=args.start, clock=args.clock, namespace=args.namespace)
    except (BagError, ReplayError) as err:
        _error(str(err))
        return 2
    except OSError as err:
        _error(f"{args.bag}: {err.strerror or err}")
        return 2
    for problem in plan.problems:
        _warn(f"{args.bag}: {problem} (replaying what is readable)")

    import rclpy

    # every signal only asks to stop: the publishing loop checks the event between messages
    with ros_process(argv, repeat_signal_exits=False) as stop:
        return _replay(rclpy.create_node("replay"), plan, args, stop)


def _replay(node, plan: ReplayPlan, args: argparse.Namespace, stop: threading.Event) -> int:
    """Publish ``plan`` from ``node`` until done or ``stop``; the exit code."""
    try:
        replayer = Replayer(node, plan)
        if args.wait_subscribers:
            short = replayer.wait_for_subscribers(args.wait_subscribers, args.wait_timeout, stop)
            if short:
                _warn(f"after {args.wait_timeout:g} s fewer than {args.wait_subscribers} "
                      f"subscribers on {', '.join(short)}; replaying anyway")
        if args.delay > 0 and stop.wait(args.delay):
            return 0
        if not args.quiet:
            print(f"{PROG}: replaying {len(replayer.publishers)} topics of {args.bag} "
                  f"({plan.duration_s:.3f} s of log time at rate {args.rate:g}"
                  f"{', looping' if args.loop else ''})", flush=True)
        t0 = time.monotonic()
        sent = replayer.run(args.rate, stop, loop=args.loop)
        wall = time.monotonic() - t0
        if args.ack_timeout > 0 and not replayer.wait_acked(args.ack_timeout):
            _warn(f"not every reliable subscriber acknowledged every message within "
                  f"{args.ack_timeout:g} s (they may have received them all the same)")
        if not args.quiet:
            print(f"{PROG}: published {sent} messages on {len(replayer.publishers)} topics "
                  f"in {wall:.3f} s (bag span {plan.duration_s:.3f} s, rate {args.rate:g})")
    except (BagError, ReplayError) as err:
        _error(str(err))
        return 2
    finally:
        node.destroy_node()
    return 0


if __name__ == "__main__":
    sys.exit(main())
