"""The Foxglove bridge (``snake-foxglove``): its pure parts, and the running process as a
Foxglove client sees it.

* Pure: the rate parameters cover every suite topic; the scene has one ``link_*`` and one
  ``side_force_*`` entity per link, and red arrows exactly beyond the warning fraction of
  f_max; client goals are decoded (CDR and JSON) and checked like every goal.
* Processes (one leased ROS domain, loopback only): simulator + controller + bridge, started
  like ``ros2 run``. A ``websockets`` client offering only ``foxglove.websocket.v1`` gets the
  head's frame on ``/tf`` and the scene on the same port; one speaking ``foxglove.sdk.v1`` sees
  every suite
  topic advertised with its ``ros2msg`` schema, subscribes, decodes live ``joint_states``
  with mcap_ros2 from the advertised schema, decodes the protobuf scene from its advertised
  descriptor set and counts n_links links, then publishes bad messages (ignored, counted,
  never reaching the controller) and one goal, which reaches the controller and starts the
  lockstep loop.
"""

from __future__ import annotations

import asyncio
import base64
import json
import re
import struct
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="rclpy (ROS 2 Jazzy wheels) is not installed")
pytest.importorskip("foxglove", reason="foxglove-sdk is not installed")

import msg_builders as mb  # noqa: E402
import rosproc as rp  # noqa: E402

from snake_bag.msgdefs import full_definition  # noqa: E402
from snake_model import SnakeParams  # noqa: E402
from snake_msgs_py import conventions as cv  # noqa: E402
from snake_msgs_py import conversions as cx  # noqa: E402
from snake_tools.foxglove_config import ForwardRates, FoxgloveNodeConfig, rate_key  # noqa: E402
from snake_tools.foxglove_scene import (  # noqa: E402
    LINK_PREFIX,
    SceneInput,
    SceneStyle,
    extended_goal,
    scene_update,
)

SUBPROTOCOL = "foxglove.sdk.v1"
SUBPROTOCOL_V1 = "foxglove.websocket.v1"
N_LINKS = SnakeParams().n_links


# ------------------------------------------------------------------------ pure parts


def test_every_suite_topic_has_a_rate_parameter() -> None:
    rates = ForwardRates()
    assert {rate_key(t) for t in cv.SUITE_TOPICS} == set(rates.__dataclass_fields__)
    assert all(rates.for_topic(t) >= 0.0 for t in cv.SUITE_TOPICS)


def test_the_host_must_be_an_address() -> None:
    assert FoxgloveNodeConfig().host == "127.0.0.1"
    with pytest.raises(ValueError, match="foxglove.host must be an IP address.*'my host'"):
        FoxgloveNodeConfig(host="my host")


def _protobuf_class(descriptor_set: bytes, name: str):
    """The message class ``name`` of a serialized protobuf FileDescriptorSet."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _scene(forces: np.ndarray, **extra):
    """The scene of a fixed posture, decoded from its protobuf bytes."""
    pytest.importorskip("google.protobuf")
    from foxglove.messages import SceneUpdate

    p = SnakeParams()
    theta = np.linspace(0.0, 0.9, p.n_links)
    update = scene_update(p, SceneInput(t_ns=1_500_000_000, theta=theta,
                                        r=np.array([1.0, 2.0]), side_forces=forces, **extra),
                          SceneStyle())
    schema = SceneUpdate.get_schema()
    assert (schema.name, schema.encoding) == ("foxglove.SceneUpdate", "protobuf")
    return _protobuf_class(schema.data, schema.name).FromString(update.encode())


def test_scene_entities_and_force_colours() -> None:
    p = SnakeParams()
    forces = np.zeros(p.n_links)
    forces[3] = 0.81 * p.f_max
    forces[4] = -0.79 * p.f_max
    trail = [(0.0, 0.0), (0.5, 0.1), (1.0, 0.3)]
    update = _scene(forces, alpha_m=np.array([0.1, -0.2]), sigma2=0.3,
                    goal_xy=np.array([[0.0, 0.0], [1.0, 0.0]]), trail_xy=trail,
                    ellipse_xy=np.array([[1, 2], [2, 2], [2, 3]], dtype=float))
    ids = [e.id for e in update.entities]
    assert sum(i.startswith(LINK_PREFIX) for i in ids) == p.n_links
    assert sum(i.startswith("side_force_") for i in ids) == p.n_links
    assert {"manipulability", "goal_path", "head_trail"} <= set(ids)
    assert all(e.frame_id == "odom" for e in update.entities)
    arrows = {e.id: e.arrows[0] for e in update.entities if e.id.startswith("side_force_")}
    red = {i for i, a in arrows.items() if a.color.r > 0.5}
    assert red == {"side_force_4"}  # 0.81 f_max: red; -0.79 f_max: not
    np.testing.assert_allclose(arrows["side_force_4"].shaft_length
                               + arrows["side_force_4"].head_length,
                               SceneStyle().force_scale_m_per_N * 0.81 * p.f_max)


def test_sliding_wheels_are_drawn_red() -> None:
    p = SnakeParams()
    sliding = np.zeros(p.n_links, dtype=bool)
    sliding[[1, 7]] = True
    update = _scene(np.zeros(p.n_links), sliding=sliding)
    wheels = {e.id: e.cylinders[0] for e in update.entities if e.id.startswith(LINK_PREFIX)}
    red = {i for i, w in wheels.items() if w.color.r > 0.5}
    assert red == {f"{LINK_PREFIX}2", f"{LINK_PREFIX}8"}


def test_extended_goal_moves_the_ends_along_the_segments() -> None:
    pts = extended_goal(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), 10.0)
    np.testing.assert_allclose(pts, [[-10.0, 0.0], [1.0, 0.0], [1.0, 11.0]])


def test_the_force_scale_comes_from_the_runs_forces() -> None:
    from snake_tools.foxglove_scene import auto_force_scale_m_per_N, force_scale_text

    # typical forces of a run are a few tenths of a newton (f_max = 500 N)
    assert auto_force_scale_m_per_N(0.1, 1.0) == pytest.approx(10.0)
    assert auto_force_scale_m_per_N(0.37, 1.0) == pytest.approx(2.0)  # 5 N/m
    assert auto_force_scale_m_per_N(0.0, 1.0) == 1.0
    assert auto_force_scale_m_per_N(float("nan"), 1.0) == 1.0
    rng = np.random.default_rng(17)
    for peak in 10.0 ** rng.uniform(-4, 4, 200):
        arrow = float(rng.uniform(0.1, 3.0))
        drawn = auto_force_scale_m_per_N(peak, arrow) * peak
        assert 0.4 * arrow * (1 - 1e-9) <= drawn <= arrow * (1 + 1e-9), (peak, arrow)
        n_per_m = 1.0 / auto_force_scale_m_per_N(peak, arrow)
        mantissa = n_per_m / 10.0 ** np.floor(np.log10(n_per_m) + 1e-12)
        assert min(abs(mantissa - m) for m in (1.0, 2.0, 5.0, 10.0)) < 1e-6, n_per_m
    with pytest.raises(ValueError, match="force arrow length must be positive.*-1"):
        auto_force_scale_m_per_N(1.0, -1.0)
    assert force_scale_text(10.0) == "side force: 1 m = 0.1 N"
    update = _scene(np.full(SnakeParams().n_links, 0.1))
    texts = [e.texts[0].text for e in update.entities if e.id == "force_scale"]
    assert texts == [force_scale_text(SceneStyle().force_scale_m_per_N)]


def test_the_ellipse_survives_the_simulators_markers() -> None:
    from snake_msgs_py.markers import manipulability_markers, robot_markers
    from snake_tools.foxglove_bridge import ellipse_points

    p = SnakeParams()
    robot = robot_markers(p, np.zeros(p.n_links), np.zeros(2), 0)
    manip = manipulability_markers(0, (1.0, 2.0), 2.0, 1.0, (1.0, 0.0), (0.1, 0.0))
    assert ellipse_points(robot) is None  # the bridge then keeps the previous ellipse
    pts = ellipse_points(manip)
    assert pts.shape == (49, 2)
    np.testing.assert_allclose(pts[0], [1.5, 2.0])  # head + 0.5 m along the major axis


def test_tf_from_head_pose_decodes_with_an_independent_decoder() -> None:
    pytest.importorskip("mcap_ros2")
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    from snake_msgs_py import cdr

    pose = cdr.PoseEncoder().encode(12_345_000_000, 1.5, -2.0, 0.7)
    data = cdr.tf_from_head_pose(pose)
    schema = Schema(id=1, name=cv.TF_TYPE, encoding="ros2msg",
                    data=full_definition(cv.TF_TYPE).encode())
    msg = DecoderFactory().decoder_for("cdr", schema)(data)
    (tf,) = msg.transforms
    assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "head")
    assert (tf.header.stamp.sec, tf.header.stamp.nanosec) == (12, 345_000_000)
    assert (tf.transform.translation.x, tf.transform.translation.y,
            tf.transform.translation.z) == (1.5, -2.0, 0.0)
    q = tf.transform.rotation
    np.testing.assert_allclose([q.x, q.y, q.z, q.w], [0.0, 0.0, np.sin(0.35), np.cos(0.35)])
    enc = cdr.TransformEncoder((("odom", "a"), ("a", "bb")))
    two = DecoderFactory().decoder_for("cdr", schema)(
        enc.encode(7, [(1, 2, 3), (4, 5, 6)], [(0, 0, 0, 1), (0, 0, 1, 0)]))
    assert [(t.header.frame_id, t.child_frame_id, t.transform.translation.z)
            for t in two.transforms] == [("odom", "a", 3.0), ("a", "bb", 6.0)]
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    in_map = PoseStamped()
    in_map.header.frame_id = "map"
    with pytest.raises(cx.MessageError, match="frame_id must be 'odom', got 'map'"):
        cdr.tf_from_head_pose(serialize_message(in_map))
    with pytest.raises(cx.MessageError, match="finite"):
        cdr.tf_from_head_pose(cdr.PoseEncoder().encode(0, float("nan"), 0.0, 0.0))


def test_one_port_serves_both_subprotocol_names() -> None:
    import websockets

    from snake_tools.foxglove_ws import ClientInbox, FoxgloveWsServer, ServerStartError

    inbox = ClientInbox(10)
    server = FoxgloveWsServer("127.0.0.1", 0, "test", capabilities=["clientPublish"],
                              supported_encodings=["json"], inbox=inbox)
    port = server.start()
    try:
        chan = server.add_channel("/x", encoding="cdr", schema_name="std_msgs/msg/String",
                                  schema=b"string data\n", schema_encoding="ros2msg")
        with pytest.raises(ServerStartError, match=f"cannot listen on 127.0.0.1:{port}"):
            FoxgloveWsServer("127.0.0.1", port, "second", capabilities=[],
                             supported_encodings=[], inbox=ClientInbox(1)).start()

        async def session(offer):
            try:
                async with websockets.connect(f"ws://127.0.0.1:{port}",
                                              subprotocols=offer) as ws:
                    c = FoxgloveClient(ws)
                    await c.pump(lambda: "/x" in c.channels, 5.0, "the advertisement")
                    await ws.send("{not json")  # answered with a status; the server lives
                    await ws.send(b"\x01\x07\x00\x00\x00payload")  # unadvertised channel
                    await c.advertise([{"id": 7, "topic": "/goal_path", "encoding": "json",
                                        "schemaName": "nav_msgs/msg/Path"}])
                    await c.subscribe(["/x"])
                    await c.pump(lambda: chan in inbox.subscribed, 5.0, "the subscription")
                    server.log(chan, b"\x00\x01\x00\x00abc", 42)
                    await c.publish(7, b"{}")
                    await c.pump(lambda: c.messages.get("/x"), 5.0, "a message")
                    return ws.subprotocol, c.messages["/x"][0]
            except websockets.exceptions.InvalidStatus as exc:
                return exc.response.status_code, None

        for offer, want in ((["foxglove.websocket.v1"], "foxglove.websocket.v1"),
                            (["foxglove.sdk.v1"], "foxglove.sdk.v1"),
                            (["foxglove.websocket.v1", "foxglove.sdk.v1"], "foxglove.sdk.v1"),
                            (["example.v1"], 400)):
            got, message = asyncio.run(session(offer))
            assert got == want, offer
            if message is not None:
                assert message == (42, b"\x00\x01\x00\x00abc")
        taken, overflow = inbox.take()
        # each accepted client's message on its own channel 7; the unadvertised one is not
        assert [(ch, data) for ch, data in taken] == \
            [(("/goal_path", "json", "nav_msgs/msg/Path"), b"{}")] * 3 and overflow == 0
    finally:
        server.stop()


def test_client_goals_are_checked_like_every_goal() -> None:
    from rclpy.serialization import serialize_message

    from snake_tools.foxglove_bridge import goal_from_client

    goal = "/goal_path"
    good = cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]])
    _, pts = goal_from_client(goal, "cdr", "nav_msgs/msg/Path", serialize_message(good), goal)
    np.testing.assert_allclose(pts, [[0.0, 0.0], [1.0, 0.0]])
    as_json = json.dumps({"header": {"frame_id": "odom"},
                          "poses": [{"pose": {"position": {"x": 0, "y": 1}}},
                                    {"pose": {"position": {"x": 2.5, "y": 1}}}]}).encode()
    _, pts = goal_from_client(goal, "json", "nav_msgs/msg/Path", as_json, goal)
    np.testing.assert_allclose(pts, [[0.0, 1.0], [2.5, 1.0]])
    bad_frame = cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]])
    bad_frame.header.frame_id = "map"
    cases = [
        (("/joint_commands", "cdr", "nav_msgs/msg/Path", serialize_message(good)),
         "may only publish on '/goal_path'"),
        ((goal, "protobuf", "nav_msgs/msg/Path", b"x"), "encoding 'protobuf'"),
        ((goal, "cdr", "sensor_msgs/msg/JointState", serialize_message(good)), "schema"),
        ((goal, "cdr", "nav_msgs/msg/Path", b"\x00\x01\x00\x00garbage"), "do not decode"),
        ((goal, "cdr", "nav_msgs/msg/Path", serialize_message(bad_frame)), "frame is 'map'"),
        ((goal, "json", "", b"{not json"), "not JSON"),
        ((goal, "json", "", b'{"poses": [{"pose": {"position": {"x": "a"}}}]}'), "numbers"),
        ((goal, "json", "", b'{"header": {"frame_id": "odom"}, "poses": []}'), "0 poses"),
    ]
    for args, match in cases:
        with pytest.raises(cx.MessageError, match=match):
            goal_from_client(*args, goal)


def _layout_module():
    import importlib.util
    import sys

    script = Path(__file__).resolve().parents[1] / "scripts" / "gen_foxglove_layout.py"
    spec = importlib.util.spec_from_file_location("gen_foxglove_layout", script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up here
    try:
        spec.loader.exec_module(module)
        texts = module.layout_json(), module.studio1_layout_json()
    finally:
        sys.modules.pop(spec.name, None)
    return module, texts


def test_the_shipped_layouts_are_the_generators_output() -> None:
    module, (text, studio1_text) = _layout_module()
    assert module.LAYOUT_PATH.read_text() == text, "run scripts/gen_foxglove_layout.py"
    assert module.STUDIO1_LAYOUT_PATH.read_text() == studio1_text, \
        "run scripts/gen_foxglove_layout.py"
    joints = [f"/joint_states.position[{j}]" for j in range(N_LINKS - 1)]

    # the current app's format
    layout = json.loads(text)
    assert set(layout) >= {"content", "userScripts"}
    panels = json.dumps(layout["content"])
    for needle in ('"ThreeDee"', '"/scene"', '"/markers"', "/manipulability.data",
                   *joints, "/head_pose.pose.position.x", "f_norm_N", "tau_norm_Nm"):
        assert needle in panels, needle
    scene = re.search(r'"panelType": "ThreeDee",\s*"config": (\{.*?"followTf": "head"[^}]*\})',
                      json.dumps(layout["content"], indent=1), re.S)
    assert scene, "the 3D panel follows the frame head"

    # Studio 1.x / Lichtblick: configById, a mosaic, userNodes
    old = json.loads(studio1_text)
    assert set(old) >= {"configById", "layout", "userNodes", "globalVariables"}
    ids = set(old["configById"])
    assert ids == {p.id for p in module.PANELS}
    assert {i.split("!")[0] for i in ids} == {"3D", "Plot"}

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(old["layout"])) == sorted(ids)  # every panel placed once
    three_d = old["configById"]["3D!snake"]
    assert (three_d["followTf"], three_d["followMode"]) == ("head", "follow-position")
    assert three_d["topics"] == {"/scene": {"visible": True}, "/markers": {"visible": True}}
    assert [p["value"] for p in old["configById"]["Plot!joints"]["paths"]] == joints
    for both in (text, studio1_text):
        assert "arrayExpansion" not in both  # Studio 1.x does not understand it

    # user scripts: the same source in both; imports without the .ts extension
    scripts_new = {k: v["sourceCode"] for k, v in layout["userScripts"].items()}
    scripts_old = {k: v["sourceCode"] for k, v in old["userNodes"].items()}
    assert scripts_new == scripts_old and set(scripts_new) == {"f_norm", "tau_norm"}
    for src in scripts_new.values():
        imports = re.findall(r'^import .* from "([^"]+)";$', src, re.M)
        assert imports == ["./types"], imports
        assert re.search(r'^export const output = "/snake_script/\w+";$', src, re.M)


# ------------------------------------------------------------------------ the process


def _ros2_decoder(channel: dict):
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=channel["id"], name=channel["schemaName"], encoding="ros2msg",
                    data=channel["schema"].encode())
    return DecoderFactory().decoder_for("cdr", schema)


class FoxgloveClient:
    """A minimal Foxglove WebSocket client: advertisements, subscriptions, client publish."""

    def __init__(self, ws) -> None:
        self.ws = ws
        self.channels: dict[str, dict] = {}  # topic -> advertised channel
        self.by_sub: dict[int, str] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = {}
        self.server_info: dict | None = None

    async def pump(self, until, timeout_s: float, what: str):
        """Handle incoming frames until ``until()`` is truthy (bounded)."""
        deadline = time.monotonic() + timeout_s
        while not until():
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
            try:
                frame = await asyncio.wait_for(self.ws.recv(), timeout=min(left, 0.1))
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "serverInfo":
                    self.server_info = msg
                elif msg["op"] == "advertise":
                    for ch in msg["channels"]:
                        self.channels[ch["topic"]] = ch
            elif frame[0] == 0x01:  # message data: sub id, log time, payload
                sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                topic = self.by_sub.get(sub_id)
                if topic is not None:
                    self.messages.setdefault(topic, []).append((log_time, frame[13:]))
        return until()

    async def subscribe(self, topics: list[str]) -> None:
        subs = []
        for topic in topics:
            sub_id = len(self.by_sub) + 1
            self.by_sub[sub_id] = topic
            subs.append({"id": sub_id, "channelId": self.channels[topic]["id"]})
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    async def advertise(self, channels: list[dict]) -> None:
        await self.ws.send(json.dumps({"op": "advertise", "channels": channels}))

    async def publish(self, channel_id: int, payload: bytes) -> None:
        await self.ws.send(struct.pack("<BI", 0x01, channel_id) + payload)


async def _v1_client_session(uri: str) -> dict:
    """A client offering only ``foxglove.websocket.v1`` (Studio 1.x, Lichtblick): the same
    port serves it; it gets the head's frame on /tf and the scene."""
    import websockets

    out: dict = {}
    async with websockets.connect(uri, subprotocols=[SUBPROTOCOL_V1], max_size=None) as ws:
        out["subprotocol"] = ws.subprotocol
        c = FoxgloveClient(ws)
        await c.pump(lambda: {"/tf", "/scene", "/joint_states"} <= set(c.channels), 15.0,
                     "the advertisements (v1 client)")
        out["channels"] = dict(c.channels)
        await c.subscribe(["/tf", "/scene"])
        await c.pump(lambda: c.messages.get("/tf") and c.messages.get("/scene"), 30.0,
                     "/tf and a scene (v1 client)")
        out["tf"] = list(c.messages["/tf"])
    return out


async def _client_session(port: int, observer, bridge_pid: int) -> dict:
    import websockets
    from rclpy.serialization import serialize_message

    out: dict = {}
    uri = f"ws://127.0.0.1:{port}"
    out["v1"] = await _v1_client_session(uri)
    async with websockets.connect(uri, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        c = FoxgloveClient(ws)
        want = [f"/{t.lstrip('/')}" for t in cv.SUITE_TOPICS] + ["/scene"]
        await c.pump(lambda: set(want) <= set(c.channels), 15.0, "the advertisements")
        out["server_info"] = c.server_info
        out["channels"] = dict(c.channels)
        await c.subscribe(["/joint_states", "/scene", "/goal_path"])
        await c.pump(lambda: c.messages.get("/joint_states") and c.messages.get("/scene"),
                     30.0, "live joint_states and a scene")
        out["joint_states"] = list(c.messages["/joint_states"])
        out["scene"] = list(c.messages["/scene"])

        # bad client messages first: none may reach the controller
        await c.advertise([
            {"id": 1, "topic": "/goal_path", "encoding": "cdr", "schemaName": "nav_msgs/msg/Path"},
            {"id": 2, "topic": "/joint_commands", "encoding": "cdr",
             "schemaName": "sensor_msgs/msg/JointState"},
            {"id": 3, "topic": "/goal_path", "encoding": "json", "schemaName": "nav_msgs/msg/Path",
             "schemaEncoding": "jsonschema", "schema": "{}"},
        ])
        wrong_frame = cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]])
        wrong_frame.header.frame_id = "map"
        bad = [
            (1, b"\x00\x01\x00\x00 not a path"),
            (1, serialize_message(wrong_frame)),
            (2, serialize_message(mb.command_msg(0, cv.joint_names(N_LINKS),
                                                 [5.0] * (N_LINKS - 1)))),
            (3, b"{not json"),
        ]
        for channel_id, payload in bad:
            await c.publish(channel_id, payload)
        out["bad_sent"] = len(bad)

        def rejected() -> bool:
            return observer.counter("foxglove", "client_rejected", bridge_pid) >= len(bad)

        await c.pump(rejected, 15.0, "the bridge to count the bad client messages")
        out["controller_goals_before"] = observer.counter("controller", "goals")
        out["controller_rejected_before"] = observer.counter("controller", "rejected_goals")
        await c.publish(1, serialize_message(cx.path_msg(0, [[0.0, 0.0], [1.0, 0.0]])))
        await c.pump(lambda: observer.counter("controller", "goals") >= 1, 20.0,
                     "the client's goal at the controller")
        await c.pump(lambda: c.messages.get("/goal_path"), 10.0, "the goal forwarded back")
        out["goal_back"] = list(c.messages["/goal_path"])
        # the loop runs: a later state than t = 0 arrives over the WebSocket
        decode = _ros2_decoder(c.channels["/joint_states"])

        def moved() -> bool:
            last = c.messages["/joint_states"][-1][1]
            return cx.time_ns(decode(last).header.stamp) > 0 if last else False

        await c.pump(moved, 30.0, "joint_states after t = 0")
    return out


def test_bridge_process_as_a_foxglove_client_sees_it(lease, tmp_path: Path) -> None:
    rp.require_executables(("snake_sim", "simulator"), ("snake_controller", "controller"),
                           ("snake_tools", "snake-foxglove"))
    pytest.importorskip("websockets")
    pytest.importorskip("google.protobuf")
    pytest.importorskip("mcap_ros2")
    domain = lease()
    token = rp.new_token()
    env = rp.ros_env(domain, token)
    fast_diag = ["-p", "diagnostics_period_s:=0.2"]
    sim_time = ["-p", "use_sim_time:=true"]
    procs = {
        # state 0 waits for the controller and the bridge
        "sim": rp.RosProcess([rp.executable("snake_sim", "simulator"), "--ros-args", *fast_diag,
                              "-p", "start_joint_states_subscribers:=2"],
                             tmp_path / "simulator.log", env),
        "ctl": rp.RosProcess([rp.executable("snake_controller", "controller"), "--ros-args",
                              *fast_diag, *sim_time], tmp_path / "controller.log", env),
        "fox": rp.RosProcess([rp.executable("snake_tools", "snake-foxglove"), "--ros-args",
                              "-p", "port:=0", *fast_diag, *sim_time],
                             tmp_path / "foxglove.log", env),
    }
    observer = None
    try:
        for p in procs.values():
            p.start()
        port = int(procs["fox"].wait_for_output(r"listening on ws://127\.0\.0\.1:(\d+)",
                                                60.0).group(1))
        observer = rp.Observer(domain)
        observer.diagnostics()
        observer.wait_until(lambda: observer.counter("foxglove", "port", procs["fox"].pid) > 0,
                            30.0, "the bridge's diagnostics")
        out = asyncio.run(_client_session(port, observer, procs["fox"].pid))
        fox = observer.latest_diagnostics("foxglove", procs["fox"].pid)
        ctl_rejected = observer.counter("controller", "rejected_goals")
    finally:
        if observer is not None:
            observer.close()
        codes = {name: p.stop() for name, p in reversed(procs.items())}
        left = rp.processes_with_token(token)
    assert not left, f"processes left behind: {left}"
    assert codes["fox"] == 0, procs["fox"].output()

    capabilities = set(out["server_info"]["capabilities"])
    assert {"clientPublish", "time"} <= capabilities
    assert set(out["server_info"]["supportedEncodings"]) == {"cdr", "json"}
    for topic, (type_name, _) in cv.SUITE_TOPICS.items():
        ch = out["channels"][f"/{topic.lstrip('/')}"]
        assert (ch["encoding"], ch["schemaName"], ch["schemaEncoding"]) == \
            ("cdr", type_name, "ros2msg")
        assert ch["schema"] == full_definition(type_name)  # what the recorder stores
    assert out["channels"]["/scene"]["schemaName"] == "foxglove.SceneUpdate"

    decode = _ros2_decoder(out["channels"]["/joint_states"])
    js = decode(out["joint_states"][0][1])
    assert list(js.name) == cv.joint_names(N_LINKS) and len(js.position) == N_LINKS - 1

    scene_class = _protobuf_class(base64.b64decode(out["channels"]["/scene"]["schema"]),
                                  "foxglove.SceneUpdate")
    scene = scene_class.FromString(out["scene"][-1][1])
    ids = [e.id for e in scene.entities]
    assert sum(i.startswith(LINK_PREFIX) for i in ids) == N_LINKS, ids
    assert sum(i.startswith("side_force_") for i in ids) == N_LINKS, ids
    assert all(e.frame_id == "odom" for e in scene.entities)

    # the bad messages were ignored and counted; none reached the controller
    assert out["controller_goals_before"] <= 0
    assert int(fox["client_rejected"]) == out["bad_sent"]
    assert int(fox["client_goals"]) == 1
    assert ctl_rejected <= 0 and out["controller_rejected_before"] <= 0
    goal = _ros2_decoder(out["channels"]["/goal_path"])(out["goal_back"][-1][1])
    assert goal.header.frame_id == "odom" and len(goal.poses) == 2
    assert re.search(r"ignored a client message", procs["fox"].output())

    # a v1-only client on the same port: /tf carries odom -> head
    v1 = out["v1"]
    assert v1["subprotocol"] == SUBPROTOCOL_V1
    tf_channel = v1["channels"]["/tf"]
    assert (tf_channel["schemaName"], tf_channel["schemaEncoding"]) == (cv.TF_TYPE, "ros2msg")
    assert tf_channel["schema"] == full_definition(cv.TF_TYPE)
    (transform,) = _ros2_decoder(tf_channel)(v1["tf"][-1][1]).transforms
    assert (transform.header.frame_id, transform.child_frame_id) == ("odom", "head")
    assert np.isfinite(transform.transform.translation.x)
