"""``snake-record``: record the suite's topics into a rosbag2 (Jazzy) MCAP bag.

    snake-record [--output DIR] [--topics T ...] [--compression zstd|lz4|none]
                 [--split-size-mb MB] [--split-duration-s S] [--namespace NS] [--ros-args ...]

also ``python -m snake_tools.recorder`` and ``ros2 run snake_tools snake-record``. A ROS node
named ``recorder`` (parameters: :class:`snake_tools.recorder_config.RecorderNodeConfig`; the
command-line options override them)
that writes what it receives, byte for byte, with :class:`snake_bag.BagWriter`:

* **Topics.** Every topic of :data:`snake_msgs_py.conventions.SUITE_TOPICS` (default) or the
  given list. Names are resolved like any subscription (namespace, remaps). Suite topics have
  their type and QoS known in advance and are subscribed at start-up, so the first messages are
  not missed; other names are subscribed as soon as the ROS graph shows a publisher and its type
  (polled every ``discovery_period_s`` of wall time), so topics that appear late are recorded.
  Each change of the number of publishers a subscription has matched is logged (INFO
  ``/topic: N publisher(s) matched``): messages sent before that are not recorded.
* **QoS.** The subscription takes the suite's reliability and durability, history
  keep-last :data:`SUBSCRIPTION_DEPTH`. If a publisher offers less (best effort, or volatile on a
  transient-local topic), the subscription is recreated with what every publisher can match,
  as ``ros2 bag record`` adapts. The publishers' offered QoS profiles are stored per topic
  (channel metadata ``offered_qos_profiles``, for replay) when the topic is first seen with a
  publisher. ``goal_path`` is read as every goal subscriber of the suite reads it
  (:func:`snake_msgs_py.goal_sub.subscribe_goal`): a transient-local reader, so a latched goal
  published before the recorder started is recorded, and a volatile one, so a goal from
  ``ros2 topic pub`` is too; each goal is written once.
* **Bytes and times.** Raw subscriptions: the CDR bytes stored are exactly those received.
  ``log_time`` = the node clock's ``now()`` when the callback runs (sim time with
  ``use_sim_time:=true``, 0 before the first ``/clock``, as rosbag2 does; it advances in
  the simulator's ``clock_period_s`` steps); ``publish_time`` = the DDS source timestamp of
  the sample (the publisher's wall clock) with the default ``executor:=single_threaded``, the
  wall time of reception with ``executor:=events`` (this rclpy's EventsExecutor crashes on
  callbacks that take the message info; it handles several times more messages per second).
* **Goal acknowledgments.** Each ``goal_path`` message, once written, is flushed to the file
  and acknowledged on ``goal_accepted`` (std_msgs/Header: the goal's stamp, frame_id = this
  node's fully qualified name), so ``snake-goal`` knows the goal is in the bag.
* **Crash safety.** The bag's flush thread closes the open chunk every ``flush_period_s``
  (default 0.2 s): after a SIGKILL everything but the last flush period is on disk, and
  :func:`snake_bag.read_bag` / ``snake-bag recover`` read or repair it.
* **Stopping.** SIGINT and SIGTERM (handlers of our own: ``rclpy.init`` without rclpy's
  signal handlers) stop spinning, take what DDS has already delivered (up to 5 s, until the
  queues are empty), destroy the subscriptions, then close the bag (summary section and
  ``metadata.yaml``). Exit code 0; 2 for a bad parameter or an unusable output
  folder (one line on stderr).
* **Cut short.** On close the recorder compares the newest sim time it knows of (its clock,
  which with ``use_sim_time`` is the newest ``/clock`` its time source took, and the newest
  stamp it wrote on ``/clock``, the states, ``joint_commands`` and ``alpha_m``) with the
  newest state it wrote (:class:`StopCheck`). When the states lag by more than 1.5 state
  periods (messages left in DDS queues when the drain gave up, or states never delivered),
  it logs a warning naming the seconds missing and writes ``cut_short: "true"``,
  ``newest_sim_time_ns``, ``last_state_stamp_ns`` and ``missing_s`` into the bag's
  ``custom_data`` (``cut_short: "false"`` otherwise); ``snake-bag info`` reports it.
* **Periods.** Once a node named ``simulator`` in the recorder's namespace offers its
  parameter service, the recorder asks it (asynchronously, from the discovery timer) for
  :data:`SIMULATOR_PERIODS` and stores the answers in ``custom_data`` on close
  (``control_period_s: "0.01"``, ...): ``snake-bag info`` then counts the expected messages
  with the simulator's own periods instead of inferring them from the stamps.
* **Cost.** A subscription callback reads the clock and appends the bytes to the open chunk
  (the lock-protected writer compresses a chunk per flush), about 10-20 us per message; a
  single-threaded Python subscriber itself tops out at a few thousand messages per second
  (bench/bench_record.py measures both).
"""

from __future__ import annotations

import datetime as _dt
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header

from snake_bag import DEFAULT_COMPRESSION, BagError, BagWriter
from snake_bag.msgdefs import MsgDefinitionError, full_definition, normalize_type_name
from snake_bag.stamps import CONTROL_BASENAMES, GAP_FACTOR, header_stamp_ns
from snake_msgs_py import cdr
from snake_msgs_py import conventions as cv
from snake_msgs_py import conversions as cx
from snake_msgs_py.goal_sub import GoalSubscription, subscribe_goal
from snake_node_kit.cli import checked, print_error, with_ros_namespace
from snake_node_kit.configured import ConfiguredNode
from snake_node_kit.params import (
    ParamSpec,
    parameter_values,
)
from snake_node_kit.runner import run_node
from snake_tools.bag_sink import BagSink, suite_metadata
from snake_tools.recorder_config import COMPRESSIONS, RecorderError, RecorderNodeConfig

__all__ = [
    "RecorderNode",
    "COMPRESSIONS",
    "RecorderError",
    "SIMULATOR_PERIODS",
    "StopCheck",
    "SUBSCRIPTION_DEPTH",
    "default_output",
    "recorder_config_schema",
    "recorder_schema",
    "subscription_qos",
    "main",
]

#: History depth of the recorder's subscriptions: room for bursts while a callback waits.
SUBSCRIPTION_DEPTH = 1000
#: A stop request: drain for at most this long [s, wall] (:meth:`RecorderNode.drain`)...
DRAIN_MAX_S = 5.0
#: ... until no message came for this long while some publisher is still there [s, wall]
#: (five heartbeat periods of the suite's Fast DDS profile: time for a lost sample to come
#: again) ...
DRAIN_QUIET_S = 0.25
#: ... or for this long once every publisher is gone [s, wall].
DRAIN_GONE_QUIET_S = 0.05
#: The recorder reports the newest state it wrote (record_progress) this often [s, wall].
PROGRESS_PERIOD_S = 0.01


def recorder_config_schema() -> list[ParamSpec]:
    """The parameters a shared parameter file (config/snake.yaml ``recorder:``) may set.

    All of :func:`recorder_schema` but ``output``, which names one run's bag and belongs on the
    command line (``--output DIR`` or ``-p output:=DIR``, as snake-bringup passes it): rcl
    gives a node-specific value of a ``--params-file`` precedence over ``-p``, so an
    ``output`` in the file would silently win over the one given for the run.
    """
    return [s for s in recorder_schema() if s.name != "output"]


def default_output(now: _dt.datetime | None = None) -> Path:
    """``runs/bag-<YYYYmmdd-HHMMSS>`` for ``now`` (default: the local time now)."""
    stamp = (now or _dt.datetime.now()).strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"bag-{stamp}"


def _is_reliable(qos: Any) -> bool:
    return qos.reliability == ReliabilityPolicy.RELIABLE


def _is_transient(qos: Any) -> bool:
    return qos.durability == DurabilityPolicy.TRANSIENT_LOCAL


def subscription_qos(wanted: QoSProfile | None, offered: Sequence[Any]) -> QoSProfile:
    """The subscription profile that matches every offered publisher profile.

    Start from ``wanted`` (the suite profile; None: reliable, transient local, the most a
    subscriber can ask), then lower reliability to best effort if some publisher is best effort
    and durability to volatile if some publisher is volatile (a subscriber asking more than a
    publisher offers does not match it). History keep-last :data:`SUBSCRIPTION_DEPTH`.
    """
    reliable = True if wanted is None else _is_reliable(wanted)
    transient = True if wanted is None else _is_transient(wanted)
    if offered:
        reliable = reliable and all(_is_reliable(q) for q in offered)
        transient = transient and all(_is_transient(q) for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


#: Parameters of the simulator node stored in the bag's custom_data (see
#: :func:`snake_bag.stamps.metadata_period_ns`).
SIMULATOR_PERIODS = ("control_period_s", "clock_period_s")


class StopCheck:
    """Whether the states written lag behind the newest sim time known (no rclpy in here).

    The recorder notes the stamp of every state (``joint_states``) and of every other
    control-rate or ``/clock`` message it writes; :meth:`verdict` compares the newest of all,
    and the clock's time at the stop, with the newest state. The state period is the last
    positive step between state stamps.
    """

    def __init__(self) -> None:
        self.last_state_ns: int | None = None
        self.newest_ns: int | None = None
        self.state_step_ns: int | None = None

    def note_state(self, stamp_ns: int) -> None:
        """A state stamped ``stamp_ns`` [ns] was written."""
        last = self.last_state_ns
        if last is None or stamp_ns > last:
            if last is not None:
                self.state_step_ns = stamp_ns - last
            self.last_state_ns = stamp_ns
        self.note(stamp_ns)

    def note(self, stamp_ns: int) -> None:
        """A message stamped ``stamp_ns`` [ns] (sim time) was written."""
        if self.newest_ns is None or stamp_ns > self.newest_ns:
            self.newest_ns = stamp_ns

    def verdict(self, now_ns: int | None = None) -> dict[str, str]:
        """custom_data pairs for the bag: ``cut_short`` and, when it is ``"true"``,
        ``newest_sim_time_ns``, ``last_state_stamp_ns``, ``missing_s``. ``now_ns``: the sim
        time of the recorder's clock at the stop (None without sim time). Empty without states.
        """
        if self.last_state_ns is None:
            return {}
        newest = max(x for x in (self.newest_ns, now_ns) if x is not None)
        behind = newest - self.last_state_ns
        limit = GAP_FACTOR * self.state_step_ns if self.state_step_ns else 0
        if behind <= limit or behind <= 0:
            return {"cut_short": "false"}
        return {"cut_short": "true", "newest_sim_time_ns": str(newest),
                "last_state_stamp_ns": str(self.last_state_ns), "missing_s": f"{behind / 1e9:.3f}"}


@dataclass
class _Wanted:
    """A topic to record: resolved name, type (None until known) and the suite QoS."""

    name: str
    type: str | None
    suite_qos: QoSProfile | None
    subscription: Any = None
    qos: QoSProfile | None = None  # of the current subscription
    added: bool = False  # declared to the bag writer
    count: int = 0
    matched: int = 0  # publishers matched by the subscription at the last discovery


class RecorderNode(ConfiguredNode):
    """The recorder as a ROS 2 node; ``kwargs`` go to ``Node`` (tests pass ``context=``).

    ``output`` and ``topics`` override the parameters of the same names when given.
    Call :meth:`close` (or :meth:`stop`) to finish the bag; the node itself can be destroyed
    afterwards.

    Raises:
        RecorderError: unusable parameters or output folder (the message names them).
    """

    CONFIG = RecorderNodeConfig
    CONFIG_ERROR = RecorderError

    def __init__(self, *, output: str | Path | None = None,
                 topics: Sequence[str] | None = None, **kwargs) -> None:
        overrides = list(kwargs.pop("parameter_overrides", None) or [])
        if output is not None:
            overrides.append(Parameter("output", Parameter.Type.STRING, str(output)))
        if topics is not None:
            overrides.append(Parameter("topics", Parameter.Type.STRING_ARRAY, list(topics)))
        super().__init__("recorder", parameter_overrides=overrides, **kwargs)
        cfg: RecorderNodeConfig = self.cfg
        self._config = cfg
        folder = Path(cfg.output) if cfg.output else default_output()
        split_mb = cfg.split_size_mb
        split_s = cfg.split_duration_s
        use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self._wanted: dict[str, _Wanted] = {}
        for topic in cfg.topics:
            name = self.resolve_topic_name(topic)
            if name in self._wanted:
                continue
            suite = self._suite_entry(name)
            type_name = suite[0] if suite else None
            if type_name is not None:
                try:
                    full_definition(type_name)  # fail now, not at the first message
                    cx.message_class(type_name)
                except (MsgDefinitionError, cx.MessageError) as err:
                    raise RecorderError(f"topic {name}: {err}") from None
            self._wanted[name] = _Wanted(name, type_name, suite[1] if suite else None)
        try:
            self._writer = BagWriter(
                folder,
                compression=cfg.compression,
                flush_period_s=cfg.flush_period_s or None,
                split_size_bytes=int(split_mb * 1024 * 1024) if split_mb > 0 else None,
                split_duration_s=split_s if split_s > 0 else None,
                custom_data=suite_metadata("snake_tools.recorder", use_sim_time=use_sim_time,
                                           robot_values=parameter_values(cfg)),
            )
        except BagError as err:
            raise RecorderError(f"parameter 'output' = {str(folder)!r}: {err}") from None
        self._lock = threading.Lock()
        self._closed = False
        self._clock = self.get_clock()
        self._use_sim_time = use_sim_time
        self._stop_check = StopCheck()
        self._periods: dict[str, str] = {}
        self._period_client = None
        self._period_future = None
        self._state_topic = self.resolve_topic_name(cv.TOPIC_JOINT_STATES)
        self._stamped_topics = {self.resolve_topic_name(b) for b in CONTROL_BASENAMES}
        self._stamped_topics.add(self.resolve_topic_name(cv.TOPIC_CLOCK))
        self._goal_topic = self.resolve_topic_name(cv.TOPIC_GOAL_PATH)
        self._head_topic = self.resolve_topic_name(cv.TOPIC_HEAD_POSE)
        # the bag consumer: topic registration and the /tf rule, odom -> head (odom ->
        # snake1/head under /snake1: names.frames)
        self.frames = cv.frames(self.get_namespace())
        self._sink = BagSink(self._writer, head_pose_topic=self._head_topic,
                             tf_qos=[cv.QOS_STATE], frames=self.frames)
        self._pub_goal_ack = self.create_publisher(Header, cv.TOPIC_GOAL_ACCEPTED,
                                                   cv.QOS_GOAL_ACCEPTED)
        for wanted in self._wanted.values():
            if wanted.type is not None:
                self._subscribe(wanted, subscription_qos(wanted.suite_qos, []))
        # Wall-clock (steady) timer: with use_sim_time a ROS timer would wait for /clock.
        self._discovery_timer = self.create_timer(
            cfg.discovery_period_s, self.discover,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        # the newest state written, for a lockstep simulator's flow control (record_progress)
        self._pub_progress = self.create_publisher(Header, cv.TOPIC_RECORD_PROGRESS,
                                                   cv.QOS_RECORD_PROGRESS)
        self._progress_sent = -1
        self._progress_timer = self.create_timer(
            PROGRESS_PERIOD_S, self._report_progress,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()
        self.get_logger().info(
            f"recording {len(self._wanted)} topics into {folder} "
            f"({cfg.compression}, flush every {cfg.flush_period_s:g} s"
            f"{', sim time' if use_sim_time else ''})"
        )

    # ------------------------------------------------------------------ properties
    @property
    def path(self) -> Path:
        """The bag folder."""
        return self._writer.path

    @property
    def writer(self) -> BagWriter:
        return self._writer

    @property
    def counts(self) -> dict[str, int]:
        """Messages recorded so far, per resolved topic name."""
        return {w.name: w.count for w in self._wanted.values()}

    @property
    def periods(self) -> dict[str, str]:
        """The simulator's periods received so far (:data:`SIMULATOR_PERIODS`, as strings [s])."""
        return dict(self._periods)

    @property
    def subscribed(self) -> dict[str, str]:
        """Topics subscribed so far and their types."""
        return {w.name: w.type for w in self._wanted.values() if w.subscription is not None}

    # ------------------------------------------------------------------ internals
    def _suite_entry(self, name: str) -> tuple[str, QoSProfile] | None:
        for topic, entry in cv.SUITE_TOPICS.items():
            if self.resolve_topic_name(topic) == name:
                return entry
        return None

    def _callback(self, wanted: _Wanted) -> Callable[..., None]:
        writer = self._writer
        sink = self._sink
        clock = self._clock
        name = wanted.name
        check = self._stop_check
        note = (check.note_state if name == self._state_topic
                else check.note if name in self._stamped_topics else None)

        def record(data: bytes, now_ns: int, publish_ns: int) -> None:
            if not wanted.added:
                self._add_topic(wanted)
            try:
                sink.write(name, data, now_ns, publish_ns)  # a head_pose brings its /tf
            except BagError as err:
                if writer.closed:
                    return  # a callback racing with close(): the message is dropped
                raise RecorderError(f"cannot record a message of {name}: {err}") from err
            wanted.count += 1
            if note is not None:
                stamp = header_stamp_ns(data)
                if stamp is not None:
                    note(stamp)
            if goal:
                self._acknowledge_goal(data)

        goal = name == self._goal_topic

        def on_message(data: bytes, info: dict) -> None:
            now_ns = clock.now().nanoseconds
            record(data, now_ns, info.get("source_timestamp") or now_ns)

        def on_bytes(data: bytes) -> None:  # EventsExecutor: no message info
            record(data, clock.now().nanoseconds, time.time_ns())

        return on_bytes if self._config.executor == "events" else on_message

    def _report_progress(self) -> None:
        last = self._stop_check.last_state_ns
        if last is None or last <= self._progress_sent:
            return
        self._progress_sent = last
        self._pub_progress.publish(cdr.header_bytes(last, self.get_fully_qualified_name()))

    def _acknowledge_goal(self, data: bytes) -> None:
        """Flush the goal just written to the file, then acknowledge it on goal_accepted."""
        try:
            stamp_ns, _ = cdr.decode_header(data)
        except cx.MessageError as err:
            self.log.warn(f"recorded a goal_path without a readable header ({err}); "
                          "not acknowledged", throttle_duration_sec=10.0)
            return
        try:
            self._writer.flush()
        except BagError:
            if self._writer.closed:
                return
            raise
        self._pub_goal_ack.publish(cdr.goal_ack_bytes(stamp_ns, self.get_fully_qualified_name()))

    def _subscribe(self, wanted: _Wanted, qos: QoSProfile) -> None:
        if wanted.subscription is not None:
            self._unsubscribe(wanted)
        if wanted.name == self._goal_topic:
            # a latched and a volatile reader, each goal written once: goals from snake-goal
            # and from ros2 topic pub alike, so no QoS adaptation (wanted.qos stays None)
            wanted.subscription = subscribe_goal(self, self._callback(wanted), topic=wanted.name,
                                                 with_info=self._config.executor != "events")
            return
        wanted.subscription = self.create_subscription(
            cx.message_class(wanted.type), wanted.name, self._callback(wanted), qos, raw=True
        )
        wanted.qos = qos

    def _unsubscribe(self, wanted: _Wanted) -> None:
        if isinstance(wanted.subscription, GoalSubscription):
            wanted.subscription.destroy()
        else:
            self.destroy_subscription(wanted.subscription)
        wanted.subscription = None

    def _add_topic(self, wanted: _Wanted) -> None:
        """Declare the topic to the writer with the QoS its publishers offer now."""
        offered = [i.qos_profile for i in self.get_publishers_info_by_topic(wanted.name)]
        if not offered:  # not in the graph cache yet: what the suite (or we) use
            offered = [wanted.suite_qos or wanted.qos]
        self._sink.add_topic(wanted.name, wanted.type, offered)
        wanted.added = True

    def _ask_periods(self) -> None:
        """Ask the simulator for its periods once its parameter service is there (no waiting)."""
        if self._periods or self._period_future is not None:
            return
        if self._period_client is None:
            from rcl_interfaces.srv import GetParameters

            ns = self.get_namespace().rstrip("/")
            self._period_client = self.create_client(
                GetParameters, f"{ns}/simulator/get_parameters")
        if not self._period_client.service_is_ready():
            return
        from rcl_interfaces.msg import ParameterType
        from rcl_interfaces.srv import GetParameters

        future = self._period_client.call_async(
            GetParameters.Request(names=list(SIMULATOR_PERIODS)))
        self._period_future = future

        def done(fut) -> None:
            result = fut.result()
            values = {}
            for name, value in zip(SIMULATOR_PERIODS, result.values if result else [],
                                   strict=False):
                if value.type == ParameterType.PARAMETER_DOUBLE:
                    values[name] = repr(float(value.double_value))
            if values:
                self._periods = values
                self.get_logger().info(
                    "simulator periods: " + ", ".join(f"{k} {v}" for k, v in values.items()))
            else:
                self._period_future = None  # ask again at the next discovery

        future.add_done_callback(done)

    def discover(self) -> None:
        """Subscribe wanted topics that now have a publisher; adapt QoS to new publishers;
        ask the simulator for its periods."""
        if self._closed:
            return
        self._ask_periods()
        for wanted in self._wanted.values():
            if wanted.subscription is not None:
                matched = wanted.subscription.get_publisher_count()
                if matched != wanted.matched:
                    wanted.matched = matched
                    self.get_logger().info(f"{wanted.name}: {matched} publisher(s) matched")
            infos = self.get_publishers_info_by_topic(wanted.name)
            if not infos:
                continue
            if wanted.type is None:
                types = sorted({i.topic_type for i in infos})
                if len(types) != 1:
                    self.log.warn(
                        f"topic {wanted.name} is published with several types {types}; "
                        "not recorded", throttle_duration_sec=10.0,
                    )
                    continue
                try:
                    cx.message_class(types[0])
                    full_definition(types[0])
                except (cx.MessageError, MsgDefinitionError) as err:
                    self.log.warn(
                        f"topic {wanted.name}: {err}; not recorded", throttle_duration_sec=10.0
                    )
                    continue
                wanted.type = normalize_type_name(types[0])
                self._subscribe(wanted, subscription_qos(None, [i.qos_profile for i in infos]))
                self.get_logger().info(f"subscribed late topic {wanted.name} ({wanted.type})")
            else:
                need = subscription_qos(wanted.suite_qos, [i.qos_profile for i in infos])
                current = wanted.qos
                if current is not None and (
                    need.reliability != current.reliability or need.durability != current.durability
                ):
                    self.get_logger().info(
                        f"topic {wanted.name}: resubscribing with {need.reliability.name.lower()}"
                        f", {need.durability.name.lower()} to match its publishers"
                    )
                    self._subscribe(wanted, need)
            if not wanted.added:
                self._add_topic(wanted)

    def drain(self, executor, max_s: float = DRAIN_MAX_S, quiet_s: float = DRAIN_QUIET_S,
              gone_quiet_s: float = DRAIN_GONE_QUIET_S) -> int:
        """Spin ``executor`` until no message was written for ``quiet_s``, or for
        ``gone_quiet_s`` once no recorded topic has a publisher left (at most ``max_s``).

        Called before :meth:`close` on a stop request, so that messages DDS has already
        delivered (and acknowledged to reliable publishers) are written, not dropped with the
        subscriptions. A sample lost on the wire comes again only after the writer's next
        heartbeat (50 ms in the suite's Fast DDS profile) and the reader's NACK: on a loaded
        machine the last states of a run can arrive after a gap longer than one heartbeat, so
        the quiet while a publisher is still there is several heartbeats. A simulator leaves only
        after every reliable reader acknowledged its last states (``SimulatorNode.flush``), so
        once every publisher is gone a short quiet suffices. Quiet is measured in wall time,
        not in executor turns: other callbacks of the executor (timers, other nodes of a
        composed process) take turns too. Returns the number of messages written meanwhile.
        """
        start = total = sum(self.counts.values())
        now = time.monotonic()
        deadline = now + max_s
        last_change = now
        while now < deadline:
            quiet = now - last_change
            if quiet >= quiet_s or (quiet >= gone_quiet_s and not self._any_publisher()):
                break
            executor.spin_once(timeout_sec=0.01)
            count = sum(self.counts.values())
            now = time.monotonic()
            if count != total:
                total = count
                last_change = now
        return total - start

    def _any_publisher(self) -> bool:
        """Whether some recorded topic still has a matched publisher."""
        return any(w.subscription is not None and w.subscription.get_publisher_count() > 0
                   for w in self._wanted.values())

    def close(self) -> Path:
        """Destroy the subscriptions, then finish the bag (summary, metadata.yaml). Idempotent."""
        with self._lock:
            if self._closed:
                return self._writer.path
            self._closed = True
        self.destroy_timer(self._discovery_timer)
        if self._period_client is not None:
            self.destroy_client(self._period_client)
        for wanted in self._wanted.values():
            if wanted.subscription is not None:
                self._unsubscribe(wanted)
        now_ns = self._clock.now().nanoseconds if self._use_sim_time else None
        verdict = self._stop_check.verdict(now_ns or None)
        if verdict.get("cut_short") == "true":
            self.get_logger().warn(
                f"stopped behind the simulation: the last state written is stamped "
                f"{int(verdict['last_state_stamp_ns']) / 1e9:.3f} s, the newest sim time seen "
                f"{int(verdict['newest_sim_time_ns']) / 1e9:.3f} s: {verdict['missing_s']} s "
                "of states are missing at the end of the bag (recorded as cut_short)")
        if verdict or self._periods:
            self._writer.update_custom_data({**self._periods, **verdict})
        self._writer.close()
        return self._writer.path

    stop = close

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


# ------------------------------------------------------------------------------ CLI


def _parser():
    import argparse

    from snake_node_kit.runner import parameters_help

    p = argparse.ArgumentParser(
        prog="snake-record",
        description="Record the snake suite's topics into a rosbag2 (Jazzy) MCAP bag folder. "
                    "Options override the node's parameters (--ros-args -p NAME:=VALUE).",
        epilog=parameters_help(RecorderNodeConfig, read_only=True),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("-o", "--output", default=None, metavar="DIR",
                   help="bag folder to create (default: runs/bag-<timestamp>)")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                   help="topics to record (default: every suite topic)")
    p.add_argument("--compression", choices=COMPRESSIONS, default=None,
                   help=f"chunk compression (default {DEFAULT_COMPRESSION})")
    p.add_argument("--split-size-mb", type=float, default=None, metavar="MB",
                   help="start a new file before this size [MiB] (default: no split)")
    p.add_argument("--split-duration-s", type=float, default=None, metavar="S",
                   help="start a new file after this much log time [s] (default: no split)")
    p.add_argument("--namespace", default=None, metavar="NS", type=checked(cv.check_namespace),
                   help="record the robot of this namespace (its topics, /tf of its frames); "
                        "the same as --ros-args -r __ns:=NS")
    return p


#: Every parameter of the recorder node (the fields of RecorderNodeConfig).
recorder_schema = RecorderNode.schema


def main(argv: Sequence[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM; returns the exit code."""
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv if argv is None else argv)
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    try:
        argv = with_ros_namespace(argv, args.namespace)
    except ValueError as err:
        print_error("snake-record", err)
        return 2
    overrides = []
    if args.compression is not None:
        overrides.append(Parameter("compression", Parameter.Type.STRING, args.compression))
    if args.split_size_mb is not None:
        overrides.append(Parameter("split_size_mb", Parameter.Type.DOUBLE, args.split_size_mb))
    if args.split_duration_s is not None:
        overrides.append(
            Parameter("split_duration_s", Parameter.Type.DOUBLE, args.split_duration_s)
        )

    def finish(node: RecorderNode) -> None:
        t0 = time.monotonic()
        path = node.close()
        counts = node.counts
        node.get_logger().info(
            f"closed {path}: {sum(counts.values())} messages "
            f"({', '.join(f'{k} {v}' for k, v in counts.items() if v) or 'none'}) "
            f"in {time.monotonic() - t0:.2f} s"
        )

    # One executor thread (either kind): the raw subscriptions' callbacks and the discovery
    # timer share the bag writer. Every signal only asks to stop, so a second Ctrl-C cannot
    # cut the bag's summary short.
    return run_node(
        lambda: RecorderNode(output=args.output, topics=args.topics,
                             parameter_overrides=overrides),
        "snake-record", argv,
        drain=lambda node, executor: node.drain(executor), finish=finish,
        errors=(RecorderError,), repeat_signal_exits=False,
    )


if __name__ == "__main__":
    sys.exit(main())
