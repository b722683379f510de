"""``snake-foxglove``: the suite live in Foxglove, through a Foxglove WebSocket server.

    snake-foxglove [--namespace NS ...] [--ros-args -p port:=8765 -p use_sim_time:=true ...]

also ``python -m snake_tools.foxglove_bridge`` and ``ros2 run snake_tools snake-foxglove``;
``snake-bringup --foxglove [PORT]`` starts it with the suite. A ROS node named ``foxglove``
(parameters: :class:`snake_tools.foxglove_config.FoxgloveNodeConfig`) that runs a
Foxglove WebSocket server on ``host:port`` (default ``127.0.0.1:8765``; **the server is
unauthenticated**: bind another address only on a network you trust) that serves clients
offering either ``foxglove.websocket.v1`` (Studio 1.x, Lichtblick) or ``foxglove.sdk.v1``
(the current Foxglove app) on that one port (:mod:`snake_tools.foxglove_ws`), and

* **forwards every suite topic** (:data:`snake_msgs_py.conventions.SUITE_TOPICS`) byte for
  byte: a raw subscription per topic (resolved against the node's namespace and remaps) and a
  Foxglove channel of the same resolved name, message encoding ``cdr``, schema encoding
  ``ros2msg`` with the full definition text the recorder stores in bags
  (:func:`snake_bag.msgdefs.full_definition`). Each topic is forwarded at most
  ``rate_hz.<topic>`` times a second of wall time (0 = every message). A message's log time
  is the node clock's ``now()`` on arrival (sim time with ``use_sim_time:=true``), and the
  server broadcasts the latest ``/clock`` as its time (capability ``time``);
* **publishes the head's frame** on ``/tf`` (``tf2_msgs/msg/TFMessage``, the transform
  odom -> head of every forwarded ``head_pose``: :func:`snake_msgs_py.cdr.tf_from_head_pose`,
  the same bytes the bags carry), so a 3D panel can follow ``head``;
* **publishes a 3D scene** on the channel ``scene`` (``foxglove.SceneUpdate``, protobuf,
  frame ``odom``) every ``scene_period_s`` of wall time after a new state: links and wheels,
  side-force arrows (red beyond ``force_warn_fraction`` f_max; ``force_scale_m_per_N``, or
  0: scaled from the run's recent forces, the scale written in the scene), the manipulability
  ellipse (the newest ``markers`` message that carries one: the simulator's markers do not
  replace it), alpha_m and sigma2 at the head, the goal path and the head trail
  (:mod:`snake_tools.foxglove_scene`);
* **accepts goals from Foxglove clients** (capability ``clientPublish``): a client channel
  on the node's resolved ``goal_path`` topic, encoding ``cdr`` (schema
  ``nav_msgs/msg/Path``) or ``json`` (the same fields as JSON), is decoded, checked by
  :func:`snake_msgs_py.conversions.path_points` (the same check as every goal the
  controller receives: frame ``odom``, >= 2 finite poses, not all equal) and published on
  ``goal_path`` (latched). Anything else a client sends (another topic, another encoding,
  bytes that do not decode, a goal that fails the check, more than
  :data:`CLIENT_QUEUE` messages waiting) is ignored, counted (``client_rejected``), logged
  (throttled) and reported to the clients as a server status. The controller still applies
  its own path contract (e.g. no two equal consecutive waypoints) and counts what it rejects.

Diagnostics (``/diagnostics``, status ``foxglove: bridge``) every ``diagnostics_period_s``:
``forwarded``, ``skipped`` (over the rate bound), ``scenes``, ``client_messages``,
``client_goals``, ``client_rejected``, ``rejected_states``, ``transforms`` (``/tf``
messages), ``send_dropped`` (messages the server's send queue had no room for: a client
slower than the data), ``port`` and ``pid``. Exit code 0
after SIGINT or SIGTERM; 2 for a bad parameter or a port that cannot be bound (one line on
stderr).
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from collections import deque
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from foxglove.messages import SceneUpdate
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import MarkerArray

from snake_bag.msgdefs import full_definition
from snake_msgs_py import cdr, cdr_decode
from snake_msgs_py import conventions as cv
from snake_msgs_py import conversions as cx
from snake_msgs_py.goal_sub import subscribe_goal
from snake_node_kit.configured import ConfiguredNode
from snake_node_kit.runner import run_node, steady_clock
from snake_tools.foxglove_config import OWN_NAMESPACE, FoxgloveConfigError, FoxgloveNodeConfig
from snake_tools.foxglove_scene import (
    SceneInput,
    SceneStyle,
    auto_force_scale_m_per_N,
    scene_update,
)
from snake_tools.foxglove_ws import SUBPROTOCOLS, ClientInbox, FoxgloveWsServer, ServerStartError

__all__ = [
    "CLIENT_ENCODINGS",
    "CLIENT_QUEUE",
    "MAX_CLIENT_MESSAGE_BYTES",
    "SCENE_TOPIC",
    "FoxgloveBridgeNode",
    "ellipse_points",
    "foxglove_schema",
    "goal_from_client",
    "path_from_json",
    "shown_namespaces",
    "main",
]

#: The scene channel (a Foxglove channel, not a ROS topic), resolved like a topic name.
SCENE_TOPIC = "scene"
#: Message encodings a client may publish goals in.
CLIENT_ENCODINGS = ("cdr", "json")
#: Client messages waiting to be handled at most; beyond that they are rejected.
CLIENT_QUEUE = 100
#: Largest client message accepted [bytes].
MAX_CLIENT_MESSAGE_BYTES = 1 << 20
#: Handle waiting client messages this often (wall) [s].
CLIENT_PERIOD_S = 0.05
#: Topics the scene is drawn from (their latest bytes are kept).
_SCENE_TOPICS = (cv.TOPIC_JOINT_STATES, cv.TOPIC_HEAD_POSE, cv.TOPIC_HEAD_TWIST,
                 cv.TOPIC_SIDE_FORCES, cv.TOPIC_WHEEL_SLIP, cv.TOPIC_ALPHA_M,
                 cv.TOPIC_MANIPULABILITY, cv.TOPIC_CLOCK)
#: Scenes over which the automatic side-force scale takes the median of each scene's largest
#: |f_i| (10 s at 0.1 s).
FORCE_WINDOW_SCENES = 100


def path_from_json(data: bytes) -> Path:
    """A nav_msgs/Path from its JSON form (``header.frame_id``, ``poses[].pose.position``,
    optionally ``poses[].header.frame_id``; other fields are ignored).

    Raises:
        cx.MessageError: not JSON, or a field has the wrong type.
    """
    try:
        obj = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise cx.MessageError(f"goal_path is not JSON: {exc}") from None
    try:
        frame = obj.get("header", {}).get("frame_id", "")
        poses = obj["poses"]
        if not isinstance(frame, str) or not isinstance(poses, list):
            raise TypeError("header.frame_id must be a string and poses a list")
        points = []
        for pose in poses:
            pose_frame = pose.get("header", {}).get("frame_id", "")
            pos = pose["pose"]["position"]
            xy = (pos.get("x", 0.0), pos.get("y", 0.0))
            if not isinstance(pose_frame, str) or not all(
                    isinstance(v, (int, float)) and not isinstance(v, bool) for v in xy):
                raise TypeError("poses[].pose.position.x/y must be numbers")
            points.append((pose_frame, float(xy[0]), float(xy[1])))
    except (AttributeError, KeyError, TypeError) as exc:
        raise cx.MessageError(f"goal_path JSON is not a nav_msgs/Path: {exc}") from None
    msg = Path()
    msg.header.frame_id = frame
    for pose_frame, x, y in points:
        pose = PoseStamped()
        pose.header.frame_id = pose_frame
        pose.pose.position.x = x
        pose.pose.position.y = y
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def ellipse_points(markers: MarkerArray) -> np.ndarray | None:
    """The manipulability ellipse's points (k, 2) [m] of a ``markers`` message (namespace
    ``ellipse``, as the manipulability node draws it), or None when it has none (the
    simulator's links, wheels and trail)."""
    for m in markers.markers:
        if m.ns == "ellipse":
            return np.array([(p.x, p.y) for p in m.points], dtype=np.float64).reshape(-1, 2)
    return None


def goal_from_client(topic: str, encoding: str, schema_name: str, data: bytes,
                     goal_topic: str, world_frame: str = cv.FRAME_ODOM
                     ) -> tuple[Path, np.ndarray]:
    """The goal a client sent and its points (k, 2) [m], checked like every goal.

    ``topic``, ``encoding`` and ``schema_name`` are those of the client's advertised channel;
    ``goal_topic`` is the resolved ``goal_path`` topic of the robot it is for, whose world
    frame is ``world_frame``.

    Raises:
        cx.MessageError: another topic, encoding or schema, too large, undecodable bytes, or a
            goal that :func:`snake_msgs_py.conversions.path_points` rejects.
    """
    if topic != goal_topic:
        raise cx.MessageError(f"clients may only publish on {goal_topic!r}, not {topic!r}")
    if encoding not in CLIENT_ENCODINGS:
        raise cx.MessageError(f"client encoding {encoding!r} is not one of {CLIENT_ENCODINGS}")
    if len(data) > MAX_CLIENT_MESSAGE_BYTES:
        raise cx.MessageError(f"client message of {len(data)} bytes is over "
                              f"{MAX_CLIENT_MESSAGE_BYTES}")
    if encoding == "json":
        msg = path_from_json(data)
    else:
        if schema_name not in ("nav_msgs/msg/Path", "nav_msgs/Path"):
            raise cx.MessageError(f"goal_path schema must be nav_msgs/msg/Path, got "
                                  f"{schema_name!r}")
        try:
            msg = deserialize_message(data, Path)
        except RuntimeError as exc:  # rclpy's RMWError: the bytes are not a Path
            raise cx.MessageError(f"goal_path bytes do not decode: {exc}") from None
    return msg, cx.path_points(msg, world_frame=world_frame)


def shown_namespaces(node_namespace: str, entries) -> list[tuple[str, bool]]:
    """The robots of the parameter ``namespaces``: ``(namespace, own)`` per entry, ``own``
    for :data:`OWN_NAMESPACE` (the node's namespace, whose topics are subscribed by their
    relative names so that remaps apply). A relative entry is resolved against the node's
    namespace (``snake1`` under ``/fleet`` is ``/fleet/snake1``), an absolute one is kept.

    Raises:
        FoxgloveConfigError: an entry is not a namespace, or a robot is named twice.
    """
    out: list[tuple[str, bool]] = []
    for entry in entries:
        own = entry == OWN_NAMESPACE
        name = node_namespace if own else entry if entry.startswith("/") else \
            node_namespace.rstrip("/") + "/" + entry
        try:
            ns = cv.check_namespace(name)
        except cv.NamespaceError as exc:
            raise FoxgloveConfigError(f"parameter 'namespaces': {exc}") from None
        if any(ns == seen for seen, _ in out):
            raise FoxgloveConfigError(
                f"parameter 'namespaces' names the robot {ns!r} twice: {list(entries)!r}")
        out.append((ns, own))
    return out


class _Robot:
    """What the bridge keeps of one robot (one namespace): its frames, the newest bytes of the
    topics its scene is drawn from, its trail, goal, ellipse and force peaks."""

    def __init__(self, namespace: str, own: bool, trail_points: int) -> None:
        self.namespace = namespace
        #: the robot's topics are the node's relative names (remaps apply), else absolute
        self.own = own
        self.frames = cv.frames(namespace)
        self.id_prefix = cv.frame_prefix(namespace)
        self.tf_encoder = cdr.head_transform_encoder(self.frames)
        self.latest: dict[str, bytes] = {}
        self.fresh = False
        self.trail: deque[tuple[float, float]] = deque(maxlen=trail_points)
        self.trail_next_ns: int | None = None
        self.trail_last_ns: int | None = None
        self.goal_xy: np.ndarray | None = None
        self.ellipse_xy: np.ndarray | None = None
        self.force_peaks: deque[float] = deque(maxlen=FORCE_WINDOW_SCENES)
        self.goal_topic = ""  # resolved by the node
        self.pub_goal: Any = None

    def topic(self, name: str) -> str:
        """The name to subscribe for suite topic ``name``: relative for the node's own
        namespace, else under this robot's namespace (``/clock`` stays absolute)."""
        return name if self.own else cv.robot_topic(self.namespace, name)


class FoxgloveBridgeNode(ConfiguredNode):
    """The bridge (see the module docstring). ``close()`` stops the server."""

    CONFIG = FoxgloveNodeConfig

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("foxglove", **kwargs)
        cfg: FoxgloveNodeConfig = self.cfg
        self._cfg = cfg
        self._params = cfg.robot
        self._style = SceneStyle(force_scale_m_per_N=cfg.force_scale_m_per_N,
                                 force_warn_fraction=cfg.force_warn_fraction,
                                 alpha_m_scale_m_per_mps2=cfg.alpha_m_scale_m_per_mps2,
                                 goal_ray_m=cfg.goal_ray_m)
        self.counters = dict(forwarded=0, skipped=0, scenes=0, rejected_states=0,
                             client_messages=0, client_goals=0, client_rejected=0,
                             transforms=0)
        self._inbox = ClientInbox(CLIENT_QUEUE)
        self.robots = [_Robot(ns, own, cfg.trail_points)
                       for ns, own in shown_namespaces(self.get_namespace(), cfg.namespaces)]
        self._latest_clock: bytes | None = None  # the node's /clock (as resolved)
        self._server = FoxgloveWsServer(
            cfg.host, cfg.port, "snake-foxglove", capabilities=["clientPublish", "time"],
            supported_encodings=list(CLIENT_ENCODINGS), inbox=self._inbox)
        try:
            self.port = self._server.start()
        except ServerStartError as exc:
            raise FoxgloveConfigError(
                f"cannot start the Foxglove server on {cfg.host}:{cfg.port} (parameters "
                f"'host', 'port'): {exc}") from None
        self._channels: dict[str, int] = {}
        subscriptions = []  # (name to subscribe, suite topic, robot or None for a shared one)
        for robot in self.robots:
            robot.goal_topic = self.resolve_topic_name(robot.topic(cv.TOPIC_GOAL_PATH))
            robot.pub_goal = self.create_publisher(Path, robot.topic(cv.TOPIC_GOAL_PATH),
                                                   cv.QOS_LATCHED)
            for topic in cv.SUITE_TOPICS:
                name = robot.topic(topic)
                if topic.startswith("/"):  # shared: once; a robot's own remapped copy too
                    own_copy = cv.robot_topic(robot.namespace, topic.lstrip("/"))
                    for shared in (topic, own_copy):
                        if self.resolve_topic_name(shared) not in self._channels:
                            self._channels[self.resolve_topic_name(shared)] = -1
                            subscriptions.append((shared, topic, robot))
                    continue
                if self.resolve_topic_name(name) not in self._channels:
                    self._channels[self.resolve_topic_name(name)] = -1
                    subscriptions.append((name, topic, robot))
        self._tf_channel = self._ros2_channel(cv.TOPIC_TF, cv.TF_TYPE)
        schema = SceneUpdate.get_schema()
        self._scene_topic = self.resolve_topic_name(SCENE_TOPIC)
        self._scene_channel = self._server.add_channel(
            self._scene_topic, encoding="protobuf", schema_name=schema.name,
            schema=bytes(schema.data), schema_encoding="protobuf")
        clock_name = self.resolve_topic_name(cv.TOPIC_CLOCK)
        for name, topic, robot in subscriptions:
            type_name, qos = cv.SUITE_TOPICS[topic]
            resolved = self.resolve_topic_name(name)
            channel = self._channels[resolved] = self._ros2_channel(resolved, type_name)
            # the node's own /clock gives the server time; a robot's remapped clock its own
            own_clock = topic == cv.TOPIC_CLOCK and resolved == clock_name
            forward = self._forwarder(topic, channel, cfg.rate_hz.for_topic(topic),
                                      None if own_clock else robot)
            if topic == cv.TOPIC_GOAL_PATH:  # latched and volatile goal publishers alike
                subscribe_goal(self, forward, topic=name)
            else:
                self.create_subscription(cx.message_class(type_name), name, forward, qos,
                                         raw=True)
        self._pub_diag = self.create_publisher(DiagnosticArray, cv.TOPIC_DIAGNOSTICS,
                                               cv.QOS_STATE)
        clock = steady_clock()
        self.create_timer(cfg.scene_period_s, self._publish_scene, clock=clock)
        self.create_timer(CLIENT_PERIOD_S, self._handle_clients, clock=clock)
        self.create_timer(cfg.diagnostics_period_s, self._publish_diagnostics, clock=clock)
        exposed = "" if cfg.host in ("127.0.0.1", "::1") else \
            " (not loopback: the server is unauthenticated)"
        shown = ", ".join(r.namespace for r in self.robots)
        self.get_logger().info(f"listening on ws://{cfg.host}:{self.port}{exposed}; "
                               f"subprotocols {', '.join(SUBPROTOCOLS)}; "
                               f"{len(self._channels)} topics, scene on {self._scene_topic}, "
                               f"frames on {cv.TOPIC_TF}; "
                               f"robot{'s' if len(self.robots) > 1 else ''} {shown}")

    def _ros2_channel(self, resolved: str, type_name: str) -> int:
        return self._server.add_channel(
            resolved, encoding="cdr", schema_name=type_name,
            schema=full_definition(type_name).encode(), schema_encoding="ros2msg")

    # ------------------------------------------------------------------ forwarding

    def _forwarder(self, topic: str, channel: int, rate_hz: float, robot: _Robot | None):
        """The callback of one subscription: keep what the scene of ``robot`` needs (None:
        the node's own /clock, the server's time), then forward within the rate bound."""
        min_gap_s = 1.0 / rate_hz if rate_hz > 0.0 else 0.0
        last = [-float("inf")]
        keep = robot is not None and topic in _SCENE_TOPICS
        head = robot is not None and topic == cv.TOPIC_HEAD_POSE
        goal = robot is not None and topic == cv.TOPIC_GOAL_PATH
        markers = robot is not None and topic == cv.TOPIC_MARKERS
        server_clock = robot is None
        server = self._server

        def on_bytes(data: bytes) -> None:
            if server_clock:
                self._latest_clock = data
            if keep:
                robot.latest[topic] = data
                robot.fresh = robot.fresh or topic == cv.TOPIC_JOINT_STATES
            if head:
                self._add_trail(robot, data)
            if goal:
                self._set_goal(robot, data)
            if markers:
                self._take_ellipse(robot, data)
            now = time.monotonic()
            if now - last[0] < min_gap_s:
                self.counters["skipped"] += 1
                return
            last[0] = now
            log_time = self.get_clock().now().nanoseconds
            server.log(channel, data, log_time)
            self.counters["forwarded"] += 1
            if head:
                self._log_transform(robot, data, log_time)

        return on_bytes

    def _log_transform(self, robot: _Robot, pose_bytes: bytes, log_time: int) -> None:
        try:
            tf = cdr.tf_from_head_pose(pose_bytes, robot.tf_encoder)
        except cx.MessageError as exc:
            self.counters["rejected_states"] += 1
            self.log.warn(f"no /tf for {robot.namespace}: {exc}", throttle_duration_sec=1.0)
            return
        self._server.log(self._tf_channel, tf, log_time)
        self.counters["transforms"] += 1

    @staticmethod
    def _take_ellipse(robot: _Robot, data: bytes) -> None:
        """Keep the ellipse of the newest markers message that has one (the simulator's
        markers, which have none, arrive in between)."""
        ellipse = ellipse_points(deserialize_message(data, MarkerArray))
        if ellipse is not None:
            robot.ellipse_xy = ellipse

    def _add_trail(self, robot: _Robot, data: bytes) -> None:
        try:
            pose = cdr_decode.decode_pose(data)
        except cx.MessageError:
            return  # counted and named where the scene is built
        t_ns = pose.stamp_ns
        if robot.trail_last_ns is not None and t_ns < robot.trail_last_ns:
            robot.trail.clear()  # time went back (a reset): a new trail
            robot.trail_next_ns = None
        robot.trail_last_ns = t_ns
        if robot.trail_next_ns is not None and t_ns < robot.trail_next_ns:
            return
        x, y = pose.position[0], pose.position[1]
        if np.isfinite(x) and np.isfinite(y):
            robot.trail.append((float(x), float(y)))
        robot.trail_next_ns = t_ns + round(self._cfg.trail_period_s * 1e9)

    @staticmethod
    def _set_goal(robot: _Robot, data: bytes) -> None:
        try:
            robot.goal_xy = cdr_decode.path_points_from_decoded(
                cdr_decode.decode_path(data), world_frame=robot.frames.world)
        except cx.MessageError:
            pass  # the controller rejects it too; the drawn goal stays the previous one

    # ------------------------------------------------------------------ scene

    def _decoded(self, robot: _Robot, topic: str, decode):
        """``decode`` of the robot's newest bytes on ``topic``; None when there are none yet
        or they do not decode (that part is left out of the scene, the rest is drawn)."""
        data = robot.latest.get(topic)
        if data is None:
            return None
        try:
            return decode(data)
        except cx.MessageError as exc:
            self.log.warn(f"scene of {robot.namespace} without {topic}: {exc}",
                          throttle_duration_sec=1.0)
            return None

    def _server_time_ns(self) -> int | None:
        """The time the server announces: the node's /clock, else the first robot's own
        (remapped) clock."""
        for data in [self._latest_clock] + [r.latest.get(cv.TOPIC_CLOCK) for r in self.robots]:
            if data is not None:
                try:
                    return cdr_decode.decode_clock(data)
                except cx.MessageError as exc:
                    self.log.warn(f"no server time: {exc}", throttle_duration_sec=1.0)
        return None

    def _publish_scene(self) -> None:
        clock_ns = self._server_time_ns()
        if clock_ns is not None:
            self._server.broadcast_time(clock_ns)
        for robot in self.robots:
            if robot.fresh:
                robot.fresh = False
                self._publish_robot_scene(robot)

    def _publish_robot_scene(self, robot: _Robot) -> None:
        parts = [robot.latest.get(t) for t in
                 (cv.TOPIC_JOINT_STATES, cv.TOPIC_HEAD_POSE, cv.TOPIC_HEAD_TWIST)]
        if any(p is None for p in parts):
            return
        try:
            joints = cdr_decode.decode_joint_state(parts[0], names=False)
            theta, r, _ = cdr_decode.state_from_decoded(
                joints, cdr_decode.decode_pose(parts[1]), cdr_decode.decode_twist(parts[2]),
                self._params.n_links)
        except cx.MessageError as exc:
            self.counters["rejected_states"] += 1
            self.log.warn(f"no scene of {robot.namespace}: {exc}", throttle_duration_sec=1.0)
            return
        sliding = self._decoded(robot, cv.TOPIC_WHEEL_SLIP,
                                lambda d: cdr_decode.wheel_slip_from_decoded(
                                    cdr_decode.decode_float64_array(d, what="wheel_slip"))[1])
        alpha = self._decoded(robot, cv.TOPIC_ALPHA_M, cdr_decode.decode_vector)
        sigma = self._decoded(robot, cv.TOPIC_MANIPULABILITY, cdr_decode.decode_float64)
        side = self._decoded(robot, cv.TOPIC_SIDE_FORCES,
                             lambda d: cdr_decode.values_from_decoded(
                                 cdr_decode.decode_float64_array(d, what="side_forces")))
        style = self._style
        if side is not None and len(side):
            robot.force_peaks.append(float(np.max(np.abs(side))))
        if self._cfg.force_scale_m_per_N == 0.0:  # from the run's own recent forces
            # the median of the recent scenes' largest |f_i|: a typical scene's longest
            # arrow is drawn 0.4-1 force_arrow_m long; the rare spikes are longer
            peak = float(np.median(robot.force_peaks)) if robot.force_peaks else 0.0
            style = dataclasses.replace(style, force_scale_m_per_N=auto_force_scale_m_per_N(
                peak, self._cfg.force_arrow_m))
        t_ns = joints.stamp_ns
        scene = SceneInput(
            t_ns=t_ns, theta=theta, r=r, side_forces=side, ellipse_xy=robot.ellipse_xy,
            alpha_m=None if alpha is None else alpha.vector[:2].copy(),
            sigma2=sigma,
            goal_xy=robot.goal_xy, trail_xy=list(robot.trail), sliding=sliding)
        self._server.log(self._scene_channel,
                         scene_update(self._params, scene, style, robot.frames,
                                      robot.id_prefix).encode(), t_ns)
        self.counters["scenes"] += 1

    # ------------------------------------------------------------------ clients

    def _reject(self, reason: str) -> None:
        self.counters["client_rejected"] += 1
        self.log.warn(f"ignored a client message: {reason}", throttle_duration_sec=1.0)
        self._server.publish_status(f"snake-foxglove ignored a message: {reason}",
                                    "warning", "snake-foxglove-client")

    def _handle_clients(self) -> None:
        messages, overflow = self._inbox.take()
        for _ in range(overflow):
            self.counters["client_messages"] += 1
            self._reject(f"more than {CLIENT_QUEUE} client messages waiting")
        for channel, data in messages:
            self.counters["client_messages"] += 1
            if channel is None:
                self._reject("message on a channel the client did not advertise")
                continue
            topic, encoding, schema_name = channel
            robot = next((r for r in self.robots if r.goal_topic == topic), None)
            if robot is None:
                self._reject(f"clients may only publish on "
                             f"{' or '.join(repr(r.goal_topic) for r in self.robots)}, "
                             f"not {topic!r}")
                continue
            try:
                msg, points = goal_from_client(topic, encoding, schema_name, data,
                                               robot.goal_topic, robot.frames.world)
            except cx.MessageError as exc:
                self._reject(str(exc))
                continue
            robot.pub_goal.publish(msg)
            self.counters["client_goals"] += 1
            self.get_logger().info(f"goal from a Foxglove client for {robot.namespace}: "
                                   f"{len(points)} points")

    def _publish_diagnostics(self) -> None:
        bad = self.counters["client_rejected"] + self.counters["rejected_states"]
        self._pub_diag.publish(cdr.diagnostics_bytes(
            self.get_clock().now().nanoseconds, f"{self.get_name()}: bridge", "snake_tools",
            "warn" if bad else "ok", f"ws://{self._cfg.host}:{self.port}",
            self.counters | {"port": self.port, "pid": os.getpid(),
                             "send_dropped": self._server.dropped}))

    def close(self) -> None:
        """Stop the WebSocket server (idempotent)."""
        self._server.stop()


def _finish(node: FoxgloveBridgeNode) -> None:
    node.close()


#: Every parameter of the bridge node (the fields of FoxgloveNodeConfig).
foxglove_schema = FoxgloveBridgeNode.schema


def _namespace_overrides(argv: list[str]) -> list:
    """``--namespace NS`` (repeated) of the command line, outside ``--ros-args``, as the
    ``namespaces`` parameter override (none without the option).

    Raises:
        SystemExit: argparse's exit 2 for an unknown option or a bad namespace.
    """
    import argparse

    from rclpy.parameter import Parameter
    from rclpy.utilities import remove_ros_args

    from snake_node_kit.cli import checked

    p = argparse.ArgumentParser(prog="snake-foxglove", add_help=False)
    p.add_argument("--namespace", action="append", default=None, metavar="NS",
                   type=checked(cv.check_namespace))
    args = p.parse_args(remove_ros_args(argv)[1:])
    if not args.namespace:
        return []
    return [Parameter("namespaces", Parameter.Type.STRING_ARRAY, list(args.namespace))]


def main(args: list[str] | None = None) -> int:
    """Entry point of ``snake-foxglove``: 0 after a signal, 2 for a bad parameter.

    ``--namespace NS`` (repeatable) names the robots to show (the parameter ``namespaces``);
    without it, the robot of the node's own namespace (``--ros-args -r __ns:=/snake1``).
    """
    from snake_node_kit.runner import help_requested

    argv = list(sys.argv if args is None else args)
    overrides = [] if help_requested(argv) else _namespace_overrides(argv)

    def factory() -> FoxgloveBridgeNode:
        return FoxgloveBridgeNode(parameter_overrides=overrides)

    return run_node(factory, "snake-foxglove", argv, parameters=FoxgloveNodeConfig,
                    finish=_finish, errors=(FoxgloveConfigError,))


if __name__ == "__main__":
    raise SystemExit(main())
