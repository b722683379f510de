"""Tests of snake_bag: rosbag2 (Jazzy) MCAP bags written, read, recovered, summarised.

The independent checks are `rosbags` (opens the bag folder through metadata.yaml and
deserializes every message with ONLY the definitions stored in the bag), the `mcap` reader and
`mcap_ros2` (Foxglove's ROS 2 decoder, also from the stored definitions). Messages are
serialized by rclpy. metadata.yaml is checked by its keys and types (rosbag2 Jazzy, version 9),
not by its text.

Pitfall (docs/bags.md, "Facts the design rests on"): rclpy's serialize_message() appends 4
uninitialised bytes to messages that end in an empty float64 array (JointState with empty
effort, empty Float64MultiArray). The bag stores bytes verbatim, so such bytes are rejected by
strict readers (rosbags: "CDR message size mismatch") while rclpy itself reads them back. Test
data therefore fills every trailing array; test_serialize_message_padding_pitfall documents the
case. The recorder node uses raw
subscriptions, whose bytes are exact.
"""

from __future__ import annotations

import os
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import NamedTuple

import pytest
import yaml

rclpy_serialization = pytest.importorskip("rclpy.serialization")
rosbags_rosbag2 = pytest.importorskip("rosbags.rosbag2")
rosbags_typesys = pytest.importorskip("rosbags.typesys")
rosbags_metadata = pytest.importorskip("rosbags.rosbag2.metadata")

from geometry_msgs.msg import Point, PoseStamped  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, MultiArrayDimension  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from snake_bag import (  # noqa: E402
    DEFAULT_QOS_PROFILE,
    BagError,
    BagWarning,
    BagWriter,
    bag_info,
    qos_profiles_to_dicts,
    qos_profiles_yaml,
    read_bag,
    recover_bag,
)
from snake_bag.msgdefs import (  # noqa: E402
    DELIMITER,
    MsgDefinitionError,
    find_msg_file,
    full_definition,
    type_description_hash,
)
from snake_tools.bag_cli import main as cli_main  # noqa: E402

serialize_message = rclpy_serialization.serialize_message
deserialize_message = rclpy_serialization.deserialize_message
T0 = 1_700_000_000_000_000_000  # [ns]

TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/head_pose": "geometry_msgs/msg/PoseStamped",
    "/side_forces": "std_msgs/msg/Float64MultiArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/goal_path": "nav_msgs/msg/Path",
    "/markers": "visualization_msgs/msg/MarkerArray",
}


class Sample(NamedTuple):
    topic: str
    msg: object
    t: int  # log time [ns]
    raw: bytes  # serialized once: rclpy leaves alignment padding uninitialised (not repeatable)


def make_messages(rng, n_steps: int = 20) -> list[Sample]:
    """Real suite messages, interleaved, in log-time order."""
    out = []
    for k in range(n_steps):
        t = T0 + k * 10_000_000
        sec, nsec = divmod(t, 1_000_000_000)
        js = JointState(
            name=[f"joint_{i}" for i in range(1, 10)],
            position=rng.normal(size=9).tolist(),
            velocity=rng.normal(size=9).tolist(),
            effort=rng.normal(size=9).tolist(),  # filled: see the module docstring
        )
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
        pose = PoseStamped()
        pose.header.frame_id = "odom"
        pose.pose.position.x, pose.pose.position.y = rng.normal(size=2).tolist()
        pose.pose.orientation.w = 1.0
        forces = Float64MultiArray(data=rng.normal(size=10).tolist())
        forces.layout.dim = [MultiArrayDimension(label="wheel", size=10, stride=10)]
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        out += [
            ("/clock", clock, t),
            ("/joint_states", js, t + 1000),
            ("/head_pose", pose, t + 2000),
            ("/side_forces", forces, t + 3000),
        ]
        if k % 5 == 0:
            markers = MarkerArray()
            for i in range(3):
                m = Marker(ns="links", id=i, type=Marker.CYLINDER)
                m.header.frame_id = "odom"
                m.pose.position.x = float(rng.normal())
                m.points = [Point(x=float(x)) for x in rng.normal(size=2)]
                m.color.a = 1.0
                markers.markers.append(m)
            path = PathMsg()
            path.header.frame_id = "odom"
            for x in (0.0, 5.0):
                p = PoseStamped()
                p.pose.position.x = x
                path.poses.append(p)
            out += [("/markers", markers, t + 4000), ("/goal_path", path, t + 5000)]
    return [Sample(topic, msg, t, serialize_message(msg)) for topic, msg, t in out]


def write_bag(folder: Path, messages, **kwargs) -> Path:
    kwargs.setdefault("flush_period_s", None)
    with BagWriter(folder, **kwargs) as writer:
        for topic in TYPES:
            writer.add_topic(topic, TYPES[topic])
        for topic, _msg, t, raw in messages:
            writer.write(topic, raw, t, t - 500)
    return folder


def rosbags_read(folder: Path):
    """Messages of the folder via rosbags, deserialized with the bag's own definitions only."""
    store = rosbags_typesys.get_typestore(rosbags_typesys.Stores.EMPTY)
    out = []
    with rosbags_rosbag2.Reader(folder) as reader:
        for conn in reader.connections:
            if conn.msgcount:
                assert conn.msgdef.data, f"no definition stored for {conn.topic}"
                store.register(rosbags_typesys.get_types_from_msg(conn.msgdef.data, conn.msgtype))
        for conn in reader.connections:
            if conn.msgcount:
                # The RIHS01 hash over the stored definitions equals the stored type hash: the
                # definitions are complete and correct down to the nested types.
                assert store.hash_rihs01(conn.msgtype) == conn.digest, conn.topic
        for conn, timestamp, raw in reader.messages():
            out.append((conn.topic, timestamp, store.deserialize_cdr(raw, conn.msgtype), raw))
        counts = {c.topic: c.msgcount for c in reader.connections}
    return out, counts


@pytest.fixture
def messages(rng):
    return make_messages(rng)


# ---------------------------------------------------------------------------------------------
# message definitions and QoS
# ---------------------------------------------------------------------------------------------


def test_full_definition_is_depth_first_sorted_and_unique():
    text = full_definition("geometry_msgs/PoseStamped")
    own = find_msg_file("geometry_msgs/msg/PoseStamped").read_text()
    assert text.startswith(own)
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    # PoseStamped: Pose (same package, so geometry_msgs/Pose) < std_msgs/Header, depth first.
    assert headers == [
        "MSG: geometry_msgs/Pose",
        "MSG: geometry_msgs/Point",
        "MSG: geometry_msgs/Quaternion",
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
    ]
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("MSG: "):
            assert lines[i - 1] == DELIMITER and len(DELIMITER) == 80 and set(DELIMITER) == {"="}
    # Each dependency text follows its header verbatim.
    time_msg = find_msg_file("builtin_interfaces/Time").read_text()
    assert text.endswith("MSG: builtin_interfaces/Time\n" + time_msg)
    marker_array = full_definition("visualization_msgs/msg/MarkerArray")
    names = [line[5:] for line in marker_array.splitlines() if line.startswith("MSG: ")]
    # Marker's fields sorted, each followed by its own not-yet-seen dependencies.
    assert names == [
        "visualization_msgs/Marker",
        "builtin_interfaces/Duration",
        "geometry_msgs/Point",
        "geometry_msgs/Pose",
        "geometry_msgs/Quaternion",
        "geometry_msgs/Vector3",
        "sensor_msgs/CompressedImage",
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "std_msgs/ColorRGBA",
        "visualization_msgs/MeshFile",
        "visualization_msgs/UVCoordinate",
    ]


def test_type_hash_matches_independent_computation():
    store = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
    for type_name in TYPES.values():
        assert type_description_hash(type_name) == store.hash_rihs01(type_name)
    assert type_description_hash("sensor_msgs/JointState").startswith("RIHS01_")


def test_unknown_and_malformed_types_are_named():
    with pytest.raises(MsgDefinitionError, match="nosuch_msgs"):
        full_definition("nosuch_msgs/msg/Thing")
    with pytest.raises(MsgDefinitionError, match="'JointState'"):
        full_definition("JointState")
    with pytest.raises(MsgDefinitionError, match="srv"):
        full_definition("std_srvs/srv/Trigger")


# rosbag2 Jazzy's metadata version 9, as rosbag2_storage/yaml.hpp and qos.cpp encode and decode
# it: every key in its order, with the type the decoder reads it as.
QOS_V9 = {
    "history": str,
    "depth": int,
    "reliability": str,
    "durability": str,
    "deadline": {"sec": int, "nsec": int},
    "lifespan": {"sec": int, "nsec": int},
    "liveliness": str,
    "liveliness_lease_duration": {"sec": int, "nsec": int},
    "avoid_ros_namespace_conventions": bool,
}
TOPIC_V9 = {
    "topic_metadata": {
        "name": str,
        "type": str,
        "serialization_format": str,
        "offered_qos_profiles": [QOS_V9],
        "type_description_hash": str,
    },
    "message_count": int,
}
FILE_V9 = {
    "path": str,
    "starting_time": {"nanoseconds_since_epoch": int},
    "duration": {"nanoseconds": int},
    "message_count": int,
}
METADATA_V9 = {
    "version": int,
    "storage_identifier": str,
    "duration": {"nanoseconds": int},
    "starting_time": {"nanoseconds_since_epoch": int},
    "message_count": int,
    "topics_with_message_count": [TOPIC_V9],
    "compression_format": str,
    "compression_mode": str,
    "relative_file_paths": [str],
    "files": [FILE_V9],
    "custom_data": (dict, type(None)),  # str -> str; an empty map is written as null
    "ros_distro": str,
}


def assert_schema(value, schema, where="metadata"):
    """``value`` (loaded YAML) has exactly the keys of ``schema``, in order, with its types."""
    if isinstance(schema, dict):
        assert isinstance(value, dict), f"{where}: {value!r} is not a mapping"
        assert list(value) == list(schema), f"{where}: keys {list(value)} != {list(schema)}"
        for key, sub in schema.items():
            assert_schema(value[key], sub, f"{where}.{key}")
    elif isinstance(schema, list):
        assert isinstance(value, list), f"{where}: {value!r} is not a list"
        for i, item in enumerate(value):
            assert_schema(item, schema[0], f"{where}[{i}]")
    else:
        assert isinstance(value, schema), f"{where}: {value!r} is not {schema}"
        assert schema is bool or not isinstance(value, bool), f"{where}: {value!r} is a bool"


def test_qos_yaml_matches_rosbag2_channel_metadata():
    text = qos_profiles_yaml(None)
    loaded = yaml.safe_load(text)
    assert loaded == [DEFAULT_QOS_PROFILE]
    assert_schema(loaded, [QOS_V9], "offered_qos_profiles")
    assert "&" not in text and "*" not in text  # no YAML anchors or aliases
    # rosbags (an independent reader) parses the string to the same policies.
    (parsed,) = rosbags_metadata.parse_qos(text)
    assert (parsed.history.name, parsed.reliability.name, parsed.durability.name) == (
        "UNKNOWN",
        "RELIABLE",
        "VOLATILE",
    )
    assert parsed.deadline == (9223372036, 854775807) and parsed.depth == 0
    # rclpy profiles (what get_publishers_info_by_topic gives) and version-8 integer YAML.
    rclpy_profile = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT)
    (d,) = qos_profiles_to_dicts([rclpy_profile])
    assert (d["history"], d["depth"], d["reliability"], d["durability"]) == (
        "keep_last",
        7,
        "best_effort",
        "volatile",
    )
    assert d["deadline"] == {"sec": 0, "nsec": 0}
    v8 = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 1\n"
    v8 += "    nsec: 5\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n"
    v8 += "  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n"
    v8 += "  avoid_ros_namespace_conventions: false"
    (d8,) = qos_profiles_to_dicts(v8)
    assert (d8["history"], d8["reliability"], d8["durability"], d8["liveliness"]) == (
        "unknown",
        "reliable",
        "volatile",
        "automatic",
    )
    assert d8["deadline"] == {"sec": 1, "nsec": 5}
    assert qos_profiles_to_dicts("") == [] and qos_profiles_yaml([]) == "[]"
    with pytest.raises(BagError, match="reliability='sometimes'"):
        qos_profiles_to_dicts([dict(DEFAULT_QOS_PROFILE, reliability="sometimes")])
    with pytest.raises(BagError, match="depth=-1"):
        qos_profiles_to_dicts([dict(DEFAULT_QOS_PROFILE, depth=-1)])
    with pytest.raises(BagError, match="lacks the keys"):
        qos_profiles_to_dicts([{"history": "keep_last"}])


# ---------------------------------------------------------------------------------------------
# writing and independent reading
# ---------------------------------------------------------------------------------------------


def test_bag_is_read_by_rosbags_with_its_own_definitions(tmp_path, messages):
    folder = write_bag(tmp_path / "suite", messages)
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "suite_0.mcap"]
    got, counts = rosbags_read(folder)
    expected_counts = {t: sum(1 for m in messages if m[0] == t) for t in TYPES}
    assert counts == expected_counts
    assert len(got) == len(messages)
    # rosbags yields log-time order; values equal the originals, bytes are verbatim.
    for (topic, t, decoded, raw), (topic0, msg0, t0, raw0) in zip(got, messages, strict=True):
        assert (topic, t) == (topic0, t0)
        assert raw == raw0
        if topic == "/joint_states":
            assert list(decoded.name) == msg0.name
            assert decoded.effort.tolist() == list(msg0.effort)
        elif topic == "/head_pose":
            assert decoded.pose.position.x == msg0.pose.position.x
            assert decoded.header.frame_id == "odom"
        elif topic == "/markers":
            assert [m.id for m in decoded.markers] == [0, 1, 2]
            assert decoded.markers[1].points[1].x == msg0.markers[1].points[1].x
        elif topic == "/goal_path":
            assert [p.pose.position.x for p in decoded.poses] == [0.0, 5.0]
        elif topic == "/clock":
            assert decoded.clock.sec == msg0.clock.sec


def test_mcap_records_match_rosbag2_layout(tmp_path, messages):
    qos = QoSProfile(depth=3, reliability=ReliabilityPolicy.BEST_EFFORT)
    folder = tmp_path / "b"
    with BagWriter(folder, flush_period_s=None) as writer:
        writer.add_topic("/joint_states", TYPES["/joint_states"], [qos])
        writer.add_topic("/clock", TYPES["/clock"])
        for topic, _msg, t, raw in messages:
            if topic in ("/joint_states", "/clock"):
                writer.write(topic, raw, t, t - 7)
    with open(folder / "b_0.mcap", "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {"sensor_msgs/msg/JointState", "rosgraph_msgs/msg/Clock"}
        for schema in schemas.values():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == full_definition(schema.name)
        channels = {c.topic: c for c in summary.channels.values()}
        js = channels["/joint_states"]
        assert js.message_encoding == "cdr"
        assert set(js.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert js.metadata["topic_type_hash"] == type_description_hash("sensor_msgs/msg/JointState")
        offered = yaml.safe_load(js.metadata["offered_qos_profiles"])
        assert_schema(offered, [QOS_V9], "offered_qos_profiles")
        assert offered == qos_profiles_to_dicts([qos])
        assert (offered[0]["history"], offered[0]["depth"], offered[0]["reliability"]) == (
            "keep_last",
            3,
            "best_effort",
        )
        clock_qos = channels["/clock"].metadata["offered_qos_profiles"]
        assert yaml.safe_load(clock_qos) == [DEFAULT_QOS_PROFILE]
        decoded = [(ch.topic, m.log_time, m.publish_time, m.data) for _, ch, m in
                   reader.iter_messages(log_time_order=True)]  # fmt: skip
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    wanted = [(t, lt, lt - 7, raw) for t, m, lt, raw in messages
              if t in ("/joint_states", "/clock")]  # fmt: skip
    assert decoded == wanted
    # The rosbag2 metadata record holds the same information as metadata.yaml.
    stored = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
    on_disk = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert stored == on_disk


def test_mcap_ros2_decodes_every_message(tmp_path, messages):
    """Foxglove's ROS 2 decoder reads every message from the schemas stored in the bag."""
    folder = write_bag(tmp_path / "b", messages)
    with open(folder / "b_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[Ros2DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(log_time_order=True))
    assert [(d.channel.topic, d.message.log_time) for d in decoded] == [
        (m.topic, m.t) for m in messages
    ]
    for d, sample in zip(decoded, messages, strict=True):
        got, msg0 = d.decoded_message, sample.msg
        assert d.schema.name == TYPES[sample.topic] and d.message.data == sample.raw
        if sample.topic == "/joint_states":
            assert list(got.name) == msg0.name and list(got.effort) == list(msg0.effort)
        elif sample.topic == "/head_pose":
            assert got.pose.position.x == msg0.pose.position.x and got.header.frame_id == "odom"
        elif sample.topic == "/markers":
            assert [m.id for m in got.markers] == [0, 1, 2]
            assert got.markers[1].points[1].x == msg0.markers[1].points[1].x
        elif sample.topic == "/side_forces":
            assert list(got.data) == list(msg0.data)


def test_metadata_yaml_has_rosbag2_v9_keys_and_types(tmp_path):
    folder = tmp_path / "meta"
    with BagWriter(
        folder, flush_period_s=None, ros_distro="jazzy", custom_data={"run": "sim 1", "n": "10"}
    ) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/Clock")
        writer.add_topic("/never", "std_msgs/msg/Float64")
        for k in range(3):
            writer.write("/clock", serialize_message(Clock()), T0 + k * 5)
    text = (folder / "metadata.yaml").read_text()
    assert "&" not in text and "*" not in text  # no YAML anchors or aliases
    loaded = yaml.safe_load(text)
    assert list(loaded) == ["rosbag2_bagfile_information"]
    meta = loaded["rosbag2_bagfile_information"]
    assert_schema(meta, METADATA_V9)
    default_qos = [DEFAULT_QOS_PROFILE]
    assert meta == {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": 10},
        "starting_time": {"nanoseconds_since_epoch": T0},
        "message_count": 3,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": "/clock",
                    "type": "rosgraph_msgs/msg/Clock",
                    "serialization_format": "cdr",
                    "offered_qos_profiles": default_qos,
                    "type_description_hash": type_description_hash("rosgraph_msgs/msg/Clock"),
                },
                "message_count": 3,
            },
            {
                "topic_metadata": {
                    "name": "/never",
                    "type": "std_msgs/msg/Float64",
                    "serialization_format": "cdr",
                    "offered_qos_profiles": default_qos,
                    "type_description_hash": type_description_hash("std_msgs/msg/Float64"),
                },
                "message_count": 0,
            },
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": ["meta_0.mcap"],
        "files": [
            {
                "path": "meta_0.mcap",
                "starting_time": {"nanoseconds_since_epoch": T0},
                "duration": {"nanoseconds": 10},
                "message_count": 3,
            }
        ],
        "custom_data": {"run": "sim 1", "n": "10"},  # values stay strings
        "ros_distro": "jazzy",
    }
    # The rosbag2 metadata records of the file (on open and on close) have the same form.
    with open(folder / "meta_0.mcap", "rb") as f:
        records = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 2
    for record in records:
        stored = yaml.safe_load(record.metadata["serialized_metadata"])
        assert_schema(stored, METADATA_V9, "serialized_metadata")
    assert yaml.safe_load(records[-1].metadata["serialized_metadata"]) == meta
    # rosbags reads the folder through this metadata.yaml.
    with rosbags_rosbag2.Reader(folder) as reader:
        assert (reader.message_count, reader.duration, reader.start_time) == (3, 11, T0)
        assert reader.ros_distro == "jazzy"
        assert {c.topic: c.msgcount for c in reader.connections} == {"/clock": 3, "/never": 0}
        qos = reader.connections[0].ext.offered_qos_profiles
        assert [(q.history.name, q.reliability.name) for q in qos] == [("UNKNOWN", "RELIABLE")]
    info = bag_info(folder)
    assert [(t["name"], t["message_count"]) for t in info["topics"]] == [
        ("/clock", 3),
        ("/never", 0),
    ]
    assert info["custom_data"] == {"run": "sim 1", "n": "10"} and info["ros_distro"] == "jazzy"
    # Without custom data the key is null, as rosbag2 writes an empty map.
    with BagWriter(tmp_path / "plain", flush_period_s=None) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/Clock")
    plain = yaml.safe_load((tmp_path / "plain" / "metadata.yaml").read_text())
    assert_schema(plain["rosbag2_bagfile_information"], METADATA_V9)
    assert plain["rosbag2_bagfile_information"]["custom_data"] is None
    assert plain["rosbag2_bagfile_information"]["starting_time"] == {
        "nanoseconds_since_epoch": 2**63 - 1
    }


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_compression_variants_are_readable(tmp_path, messages, compression):
    folder = write_bag(tmp_path / compression, messages, compression=compression)
    got, counts = rosbags_read(folder)
    assert len(got) == len(messages) == sum(counts.values())
    info = bag_info(folder)
    assert info["compression"] == compression and not info["damaged"]
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (meta["compression_format"], meta["compression_mode"]) == ("", "")


def test_split_by_size_and_duration(tmp_path, rng):
    messages = make_messages(rng, n_steps=300)  # 1320 messages, 236 kB of CDR
    limit = 60_000  # a file's fixed overhead (schemas twice, metadata) is about 25 kB here
    folder = tmp_path / "split"
    with BagWriter(folder, flush_period_s=None, split_size_bytes=limit) as writer:
        for topic in TYPES:
            writer.add_topic(topic, TYPES[topic])
        for i, (topic, _msg, t, raw) in enumerate(messages):
            writer.write(topic, raw, t)
            if i % 40 == 39:
                writer.flush()
    files = sorted(folder.glob("*.mcap"), key=lambda p: int(p.stem.split("_")[-1]))
    assert len(files) >= 4
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [p.name for p in files]
    assert [f["path"] for f in meta["files"]] == [p.name for p in files]
    assert sum(f["message_count"] for f in meta["files"]) == len(messages)
    for p, f in zip(files, meta["files"], strict=True):
        assert f["message_count"] == bag_info(p)["message_count"] > 0
        assert p.stat().st_size < 1.05 * limit  # the size estimate is good to a few percent
    got, counts = rosbags_read(folder)
    assert [(topic, t) for topic, t, _, _ in got] == [(m[0], m[2]) for m in messages]
    ours = list(read_bag(folder))
    assert [(m.topic, m.log_time_ns) for m in ours] == [(m[0], m[2]) for m in messages]
    # By duration: a new file once a message is more than 0.5 s after the file's first.
    folder2 = tmp_path / "split_t"
    with BagWriter(folder2, flush_period_s=None, split_duration_s=0.5) as writer:
        writer.add_topic("/clock", TYPES["/clock"])
        for k in range(31):  # 0 .. 3.0 s in steps of 0.1 s
            writer.write("/clock", serialize_message(Clock()), T0 + k * 100_000_000)
    counts = [f["message_count"] for f in bag_info(folder2)["files"]]
    assert counts == [6, 6, 6, 6, 6, 1]
    assert len(rosbags_read(folder2)[0]) == 31


def test_serialize_message_padding_pitfall(tmp_path):
    """Documented: empty trailing float64[] gets 4 stray bytes from rclpy; stored verbatim."""
    js = JointState(name=["a"], position=[1.0], velocity=[2.0], effort=[])
    raw = serialize_message(js)
    store = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
    exact = store.serialize_cdr(
        store.deserialize_cdr(raw[: len(raw) - 4], "sensor_msgs/msg/JointState"),
        "sensor_msgs/msg/JointState",
    )
    assert len(raw) == len(exact) + 4  # the pitfall, as measured
    folder = tmp_path / "pad"
    with BagWriter(folder, flush_period_s=None) as writer:
        writer.add_topic("/joint_states", TYPES["/joint_states"])
        writer.write("/joint_states", raw, T0)
        writer.write("/joint_states", bytes(exact), T0 + 1)
    stored = [m.data for m in read_bag(folder)]
    assert stored == [raw, bytes(exact)]  # verbatim
    assert deserialize_message(stored[0], JointState).position.tolist() == [1.0]
    with pytest.raises(Exception, match="size mismatch"):
        store.deserialize_cdr(stored[0], "sensor_msgs/msg/JointState")
    assert store.deserialize_cdr(stored[1], "sensor_msgs/msg/JointState").velocity.tolist() == [2.0]


# ---------------------------------------------------------------------------------------------
# writer behaviour
# ---------------------------------------------------------------------------------------------


def test_writer_rejects_bad_use(tmp_path):
    data = serialize_message(Clock())
    with pytest.raises(BagError, match="compression='gzip'"):
        BagWriter(tmp_path / "x", compression="gzip")
    occupied = tmp_path / "occupied"
    occupied.mkdir()
    (occupied / "old.txt").write_text("keep me")
    with pytest.raises(BagError, match="not empty"):
        BagWriter(occupied)
    writer = BagWriter(tmp_path / "w", flush_period_s=None)
    with pytest.raises(BagError, match="'clock'"):
        writer.add_topic("clock", "rosgraph_msgs/msg/Clock")
    with pytest.raises(BagError, match="nosuch_msgs"):
        writer.add_topic("/x", "nosuch_msgs/msg/X")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.add_topic("/clock", "rosgraph_msgs/Clock")  # same again: fine
    with pytest.raises(BagError, match="/clock was added with type rosgraph_msgs/msg/Clock"):
        writer.add_topic("/clock", "std_msgs/msg/Float64")
    with pytest.raises(BagError, match="/other was not added"):
        writer.write("/other", data, T0)
    with pytest.raises(BagError, match="must be bytes"):
        writer.write("/clock", "text", T0)
    with pytest.raises(BagError, match="log_time_ns=1.5"):
        writer.write("/clock", data, 1.5)
    with pytest.raises(BagError, match="too short"):
        writer.write("/clock", b"\x00\x01", T0)
    writer.write("/clock", data, T0)
    writer.close()
    writer.close()  # idempotent
    with pytest.raises(BagError, match="closed"):
        writer.write("/clock", data, T0 + 1)
    assert [m.log_time_ns for m in read_bag(tmp_path / "w")] == [T0]


def test_flush_makes_written_data_readable_before_close(tmp_path, messages):
    writer = BagWriter(tmp_path / "live", flush_period_s=None)
    for topic in TYPES:
        writer.add_topic(topic, TYPES[topic])
    for topic, _msg, t, raw in messages[:30]:
        writer.write(topic, raw, t)
    writer.flush()
    for topic, _msg, t, raw in messages[30:40]:  # not flushed: still in memory
        writer.write(topic, raw, t)
    snapshot = tmp_path / "snapshot"
    snapshot.mkdir()
    shutil.copy(tmp_path / "live" / "live_0.mcap", snapshot / "snapshot_0.mcap")
    writer.close()
    with pytest.warns(BagWarning, match="without a footer"):
        got = list(read_bag(snapshot))
    assert [(m.topic, m.log_time_ns) for m in got] == [(m[0], m[2]) for m in messages[:30]]


def test_concurrent_writers_and_flush_thread(tmp_path):
    folder = tmp_path / "threads"
    data = serialize_message(Clock())
    writer = BagWriter(folder, flush_period_s=0.001)
    writer.add_topic("/a", "rosgraph_msgs/msg/Clock")
    writer.add_topic("/b", "rosgraph_msgs/msg/Clock")
    errors = []

    def run(topic, offset):
        try:
            for k in range(2000):
                writer.write(topic, data, T0 + 2 * k + offset)
                if k % 500 == 0:
                    writer.flush()
        except Exception as err:  # reported below
            errors.append(err)

    threads = [
        threading.Thread(target=run, args=("/a", 0)),
        threading.Thread(target=run, args=("/b", 1)),
    ]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    writer.close()
    assert errors == []
    got = list(read_bag(folder, strict=True))
    assert len(got) == 4000
    assert [m.log_time_ns for m in got] == sorted(m.log_time_ns for m in got)
    assert bag_info(folder)["files"][0]["complete"]
    _, counts = rosbags_read(folder)
    assert counts == {"/a": 2000, "/b": 2000}


# ---------------------------------------------------------------------------------------------
# damaged, truncated and foreign input; recovery
# ---------------------------------------------------------------------------------------------


def _chunked_bag(tmp_path: Path, messages, every: int = 12) -> Path:
    folder = tmp_path / "orig"
    with BagWriter(folder, flush_period_s=None) as writer:
        for topic in TYPES:
            writer.add_topic(topic, TYPES[topic])
        for i, (topic, _msg, t, raw) in enumerate(messages):
            writer.write(topic, raw, t)
            if i % every == every - 1:
                writer.flush()  # one chunk per `every` messages
    return folder


def test_truncated_files_read_in_part_and_recover(tmp_path, rng, messages):
    original = _chunked_bag(tmp_path, messages)
    data = (original / "orig_0.mcap").read_bytes()
    expected = [(m.topic, m.log_time_ns, m.data) for m in read_bag(original, strict=True)]
    offsets = sorted({0, 5, 30, *rng.integers(31, len(data), size=9).tolist()})
    for offset in offsets:
        folder = tmp_path / f"cut{offset}"
        folder.mkdir()
        cut = folder / f"cut{offset}_0.mcap"
        cut.write_bytes(data[:offset])
        with pytest.raises(BagError, match=f"cut{offset}_0.mcap"):
            read_bag(folder, strict=True)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            got = [(m.topic, m.log_time_ns, m.data) for m in read_bag(folder)]
        assert any(issubclass(w.category, BagWarning) for w in caught)
        assert got == expected[: len(got)]  # an intact prefix
        info = bag_info(folder)
        assert info["damaged"] and info["message_count"] == len(got)
        assert cli_main(["info", str(folder)]) == 1

        report = recover_bag(folder)
        assert report.files[0].action == "rewritten"
        assert report.files[0].backup.read_bytes() == data[:offset]  # original kept
        assert report.message_count == len(got)
        after = [(m.topic, m.log_time_ns, m.data) for m in read_bag(folder, strict=True)]
        assert after == got
        info = bag_info(folder)
        assert not info["damaged"] and info["recovered"] and info["has_metadata_yaml"]
        rb, counts = rosbags_read(folder)
        assert [(topic, t, raw) for topic, t, _, raw in rb] == got
        assert recover_bag(folder).changed is False  # idempotent
    # Cutting only the summary section loses no message.
    folder = tmp_path / "nosummary"
    folder.mkdir()
    data_end = data.rindex(b"\x0f\x04\x00\x00\x00\x00\x00\x00\x00")  # DataEnd record
    (folder / "nosummary_0.mcap").write_bytes(data[: data_end + 13 + 20])
    assert recover_bag(folder).message_count == len(expected)


def test_damaged_chunk_loses_only_that_chunk(tmp_path, messages):
    original = _chunked_bag(tmp_path, messages)
    path = original / "orig_0.mcap"
    data = bytearray(path.read_bytes())
    with open(path, "rb") as f:
        chunk_indexes = make_reader(f).get_summary().chunk_indexes
    victim = chunk_indexes[2]
    middle = victim.chunk_start_offset + victim.chunk_length // 2
    data[middle : middle + 8] = bytes(b ^ 0xFF for b in data[middle : middle + 8])
    path.write_bytes(bytes(data))
    lost = {
        (m[0], m[2])
        for m in messages
        if victim.message_start_time <= m[2] <= victim.message_end_time
    }
    with pytest.raises(BagError, match="damaged"):
        list(read_bag(original, strict=True))
    with pytest.warns(BagWarning, match="damaged"):
        got = list(read_bag(original))
    assert {(m.topic, m.log_time_ns) for m in got} == {(m[0], m[2]) for m in messages} - lost
    report = recover_bag(original)
    assert report.files[0].action == "rewritten" and "damaged" in report.summary()
    assert report.message_count == len(messages) - len(lost)
    assert len(rosbags_read(original)[0]) == len(messages) - len(lost)


def test_foreign_files_give_clear_errors(tmp_path, rng, capsys):
    garbage = tmp_path / "garbage.mcap"
    junk = rng.bytes(5000)
    garbage.write_bytes(junk)
    with pytest.raises(BagError, match="garbage.mcap: not an MCAP file"):
        read_bag(garbage)
    with pytest.raises(BagError, match="not an MCAP file"):
        recover_bag(garbage)
    assert garbage.read_bytes() == junk and not (tmp_path / "garbage.mcap.orig").exists()
    assert cli_main(["info", str(garbage)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("snake-bag: error:") and "not an MCAP" in err[0]

    ros1 = tmp_path / "ros1.mcap"
    with open(ros1, "wb") as f:
        w = McapWriter(f)
        w.start(profile="ros1", library="test")
        w.finish()
    with pytest.raises(BagError, match="profile is 'ros1', expected 'ros2'"):
        bag_info(ros1)
    json_mcap = tmp_path / "json.mcap"
    with open(json_mcap, "wb") as f:
        w = McapWriter(f)
        w.start(profile="ros2", library="test")
        ch = w.register_channel("/j", "json", 0)
        w.add_message(ch, 1, b"{}", 1)
        w.finish()
    with pytest.raises(BagError, match="message encoding 'json', not 'cdr'"):
        list(read_bag(json_mcap))

    empty_dir = tmp_path / "empty"
    empty_dir.mkdir()
    with pytest.raises(BagError, match="not a rosbag2 MCAP bag"):
        bag_info(empty_dir)
    with pytest.raises(BagError, match="no such bag"):
        bag_info(tmp_path / "missing")
    sqlite = tmp_path / "sqlite"
    sqlite.mkdir()
    (sqlite / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n"
        "  relative_file_paths: [sqlite_0.db3]\n"
    )
    with pytest.raises(BagError, match="storage_identifier is 'sqlite3'"):
        read_bag(sqlite)

    # A real process: one line on stderr, exit code 2, no traceback.
    # the installed copy, as a user runs it (importing src/ would write caches into the tree)
    env = dict(os.environ)
    proc = subprocess.run(
        [sys.executable, "-m", "snake_tools.bag_cli", "recover", str(garbage)],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert "garbage.mcap: not an MCAP file" in proc.stderr


def test_cli_info_and_recover(tmp_path, messages, capsys):
    folder = write_bag(tmp_path / "cli", messages)
    assert cli_main(["info", str(folder)]) == 0
    out = capsys.readouterr().out
    assert f"Messages:          {len(messages)}" in out
    assert "/joint_states" in out and "sensor_msgs/msg/JointState" in out
    assert cli_main(["info", "--json", str(folder)]) == 0
    assert f'"message_count": {len(messages)}' in capsys.readouterr().out
    # Without metadata.yaml: readable, and recover only writes metadata.yaml.
    (folder / "metadata.yaml").unlink()
    info = bag_info(folder)
    assert not info["has_metadata_yaml"] and not info["damaged"]
    assert cli_main(["recover", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "metadata.yaml written" in out and "intact" in out
    assert not list(folder.glob("*.orig*"))
    assert len(rosbags_read(folder)[0]) == len(messages)


# ---------------------------------------------------------------------------------------------
# crash safety: SIGKILL of a writing process
# ---------------------------------------------------------------------------------------------

_CHILD = r"""
import struct, sys, time
from snake_bag import BagWriter
folder, template = sys.argv[1], bytearray.fromhex(sys.argv[2])
rate_hz, period_s = float(sys.argv[3]), float(sys.argv[4])
writer = BagWriter(folder, flush_period_s=period_s)
writer.add_topic("/data", "std_msgs/msg/Float64MultiArray")
t0 = time.monotonic()
i = 0
while True:
    delay = t0 + i / rate_hz - time.monotonic()
    if delay > 0:
        time.sleep(delay)
    template[-160:-152] = struct.pack("<d", float(i))  # first of the 20 doubles = index
    t = time.time_ns()
    writer.write("/data", bytes(template), t)
    sys.stdout.write(f"{i} {t}\n")
    sys.stdout.flush()
    i += 1
"""


def test_sigkill_loses_at_most_the_last_flush_period(tmp_path):
    rate_hz, period_s = 500.0, 0.2
    template = serialize_message(Float64MultiArray(data=[0.0] * 20))
    folder = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(folder), template.hex(), str(rate_hz), str(period_s)],
        stdout=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    deadline = time.monotonic() + 30.0
    while len(lines) < 600 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)  # ~1.2 s of writing (the child's start-up is not counted)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    reader.join(timeout=10)
    sent = [tuple(map(int, line.split())) for line in lines]
    assert len(sent) >= 600, "the writer did not run"
    assert not (folder / "metadata.yaml").exists()

    report = recover_bag(folder)
    assert report.files[0].action == "rewritten"
    got = list(read_bag(folder, strict=True))
    index = [int(struct.unpack("<d", m.data[-160:-152])[0]) for m in got]
    assert index == list(range(len(index)))  # everything up to the loss is there
    assert all(m.log_time_ns == sent[i][1] for i, m in zip(index, got, strict=True))
    assert all(m.data[:-160] == template[:-160] for m in got)
    lost_s = (sent[-1][1] - sent[len(index) - 1][1]) / 1e9
    assert lost_s <= period_s + 0.15, f"lost the last {lost_s:.3f} s ({len(sent) - len(index)})"
    assert len(rosbags_read(folder)[0]) == len(index)
