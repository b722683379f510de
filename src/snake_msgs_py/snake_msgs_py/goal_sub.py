"""Goals from every kind of publisher: ``goal_path`` read by two readers, each goal handed on once.

A goal publisher is either

* **latched** (transient local: ``snake-goal``, ``snake-bringup``, the Foxglove bridge), so
  that a node started after the goal was sent still gets it; or
* **volatile**, as ``ros2 topic pub`` publishes by default (reliable, volatile, depth 10).

A transient-local reader does not match a volatile writer (DDS: a reader may not ask for more
durability than the writer offers), and a volatile reader does not get what a latched writer
sent before they matched. So every ``goal_path`` subscriber of the suite holds one reader of
each (:func:`subscribe_goal`): :data:`~snake_msgs_py.conventions.QOS_LATCHED` and
:data:`~snake_msgs_py.conventions.QOS_GOAL_LIVE`. A latched writer matches both, so its sample
arrives twice; :class:`GoalTwins` pairs the two deliveries and passes the first one on.

Pairing rule (bytes only: the EventsExecutor of this rclpy gives no message info): a sample
that arrives on one reader while the very same bytes are waiting, unpaired, from the *other*
reader is the twin of that delivery and is dropped (the waiting entry is used up); anything
else is a new goal, handed on, and waits for its twin. A goal published again later (the
same bytes, a new sample) is handed on again, as it arrives on one reader more than the other.
Each reader keeps its unpaired deliveries in a short FIFO (:data:`TWIN_MEMORY`), since a
sample from a volatile writer, or the history a latched writer replays to a late reader, has
no twin.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable

__all__ = ["GOAL_READERS", "LATCHED", "LIVE", "TWIN_MEMORY", "GoalSubscription", "GoalTwins",
           "subscribe_goal"]

#: Reader names of :class:`GoalTwins`.
LATCHED = "latched"
LIVE = "live"
#: Readers per goal subscriber (a latched publisher's matched count grows by this per node).
GOAL_READERS = 2
#: Unpaired deliveries remembered per reader.
TWIN_MEMORY = 16


class GoalTwins:
    """Tells a new goal from the second delivery of one already handed on (no ROS in here)."""

    def __init__(self, memory: int = TWIN_MEMORY) -> None:
        if isinstance(memory, bool) or not isinstance(memory, int) or memory < 1:
            raise ValueError(f"GoalTwins memory must be an integer >= 1, got {memory!r}")
        self._unpaired = {LATCHED: deque(maxlen=memory), LIVE: deque(maxlen=memory)}
        self._lock = threading.Lock()

    def take(self, reader: str, data: bytes) -> bool:
        """True if the sample ``data`` that arrived on ``reader`` (:data:`LATCHED` or
        :data:`LIVE`) is a goal to hand on; False if it is the twin of one handed on."""
        if reader not in self._unpaired:
            raise ValueError(f"goal reader must be {LATCHED!r} or {LIVE!r}, got {reader!r}")
        data = bytes(data)
        other = LIVE if reader == LATCHED else LATCHED
        with self._lock:
            waiting = self._unpaired[other]
            try:
                waiting.remove(data)  # the oldest equal entry
            except ValueError:
                self._unpaired[reader].append(data)
                return True
            return False


class GoalSubscription:
    """The two ``goal_path`` readers of a node (:func:`subscribe_goal`)."""

    def __init__(self, node, subscriptions: list, twins: GoalTwins) -> None:
        self._node = node
        self.subscriptions = subscriptions
        self.twins = twins

    @property
    def topic_name(self) -> str:
        return self.subscriptions[0].topic_name

    def get_publisher_count(self) -> int:
        """Goal publishers matched: those of the volatile reader, which matches every reliable
        writer, latched or not."""
        return self.subscriptions[1].get_publisher_count()

    def destroy(self) -> None:
        for sub in self.subscriptions:
            self._node.destroy_subscription(sub)
        self.subscriptions = []


def _ignore(_event) -> None:
    pass


def subscribe_goal(node, callback: Callable[..., None], *, topic: str | None = None,
                   with_info: bool = False) -> GoalSubscription:
    """Subscribe ``node`` to ``goal_path`` (or ``topic``) with a latched and a volatile raw
    reader; ``callback(cdr_bytes)`` (``callback(cdr_bytes, info)`` with ``with_info``: not
    with the EventsExecutor) runs once per goal, whichever reader got it first (module doc)."""
    from nav_msgs.msg import Path
    from rclpy.event_handler import SubscriptionEventCallbacks

    from snake_msgs_py import conventions as cv

    topic = cv.TOPIC_GOAL_PATH if topic is None else topic
    twins = GoalTwins()

    def reader(name: str):
        if with_info:
            def on_sample(data: bytes, info) -> None:
                if twins.take(name, data):
                    callback(data, info)
        else:
            def on_sample(data: bytes) -> None:
                if twins.take(name, data):
                    callback(data)
        return on_sample

    # A volatile writer (ros2 topic pub) is incompatible with the latched reader by design
    # (the live reader takes its goals): no "incompatible QoS" warning for that one.
    quiet = SubscriptionEventCallbacks(incompatible_qos=_ignore)
    subs = [node.create_subscription(Path, topic, reader(LATCHED), cv.QOS_LATCHED,
                                     raw=True, event_callbacks=quiet),
            node.create_subscription(Path, topic, reader(LIVE), cv.QOS_GOAL_LIVE,
                                     raw=True)]
    return GoalSubscription(node, subs, twins)
