"""rosbag2 (Jazzy) bag metadata, version 9: the model, and its YAML through PyYAML.

``metadata.yaml`` holds one mapping ``rosbag2_bagfile_information`` with the keys below, in
rosbag2's order (``rosbag2_storage/yaml.hpp``, ``convert<BagMetadata>::encode``); the MCAP
storage plugin stores the same mapping, without the top-level key, as the
``serialized_metadata`` of a Metadata record named ``rosbag2``::

    version: 9                                  int
    storage_identifier: mcap                    str
    duration: {nanoseconds}                     int
    starting_time: {nanoseconds_since_epoch}    int (2^63-1 when there is no message)
    message_count                               int
    topics_with_message_count: [{topic_metadata: {name, type, serialization_format,
        offered_qos_profiles (list of QoS mappings, see qos.py), type_description_hash},
        message_count}]
    compression_format, compression_mode        str ("" here: compression is inside the MCAP chunks)
    relative_file_paths                         list of str
    files: [{path, starting_time: {nanoseconds_since_epoch}, duration: {nanoseconds},
        message_count}]
    custom_data                                 mapping str -> str, or null when empty
    ros_distro                                  str

The typed model of these keys is rosbags' ``rosbags.rosbag2.metadata.Metadata`` (a TypedDict),
used here for the annotations only: importing it at run time would load rosbags' whole
reader and writer stack, and its field order is not rosbag2's.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from snake_bag.errors import BagError

if TYPE_CHECKING:
    from rosbags.rosbag2.metadata import Metadata

__all__ = [
    "INT64_MAX",
    "METADATA_VERSION",
    "FileStats",
    "TopicInfo",
    "bag_metadata",
    "default_ros_distro",
    "dump_yaml",
    "load_metadata_yaml",
    "write_metadata_yaml",
]

#: rosbag2 metadata.yaml format written (Jazzy).
METADATA_VERSION = 9
#: Largest int64: the starting time rosbag2 writes for a bag without messages [ns].
INT64_MAX = 2**63 - 1


class _BlockDumper(getattr(yaml, "CSafeDumper", yaml.SafeDumper)):  # type: ignore[misc]
    """PyYAML's safe dumper (libyaml when present) without anchors for repeated objects."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def dump_yaml(value: Any) -> str:
    """Block-style YAML text of ``value`` (mappings keep their order), without a final newline.

    Only plain data (dict, list, str, int, float, bool, None) is accepted, as PyYAML's safe
    dumper does; an empty list is written ``[]``.
    """
    text = yaml.dump(
        value,
        Dumper=_BlockDumper,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=1 << 30,  # never fold long strings
    )
    return text.removesuffix("...\n").rstrip("\n")


@dataclass
class FileStats:
    """Message count and log-time span of one MCAP file of a bag."""

    path: str  # relative to the bag folder
    start_ns: int = INT64_MAX
    end_ns: int = 0
    message_count: int = 0
    topic_counts: dict[str, int] = field(default_factory=dict)

    def add(self, log_time_ns: int, topic: str = "") -> None:
        """Count one message of ``topic`` logged at ``log_time_ns`` [ns]."""
        if log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if log_time_ns > self.end_ns:
            self.end_ns = log_time_ns
        self.message_count += 1
        self.topic_counts[topic] = self.topic_counts.get(topic, 0) + 1

    @property
    def duration_ns(self) -> int:
        """Last minus first log time [ns]; 0 without messages."""
        return max(0, self.end_ns - self.start_ns) if self.message_count else 0


@dataclass
class TopicInfo:
    """One entry of ``topics_with_message_count``."""

    name: str
    type: str
    qos: list[dict[str, Any]]  # version-9 QoS mappings (qos.qos_profiles_to_dicts)
    type_hash: str
    message_count: int = 0
    serialization_format: str = "cdr"


def bag_metadata(
    topics: Iterable[TopicInfo],
    files: Sequence[FileStats],
    *,
    ros_distro: str,
    custom_data: Mapping[str, str] | None,
) -> Metadata:
    """``rosbag2_bagfile_information`` (version 9) of a bag, in rosbag2's key order.

    Bag start and duration span the files that hold messages; ``custom_data`` is None (YAML
    null, as rosbag2 writes an empty map) when empty.
    """
    files = list(files)
    with_messages = [f for f in files if f.message_count]
    start = min((f.start_ns for f in with_messages), default=INT64_MAX)
    end = max((f.end_ns for f in with_messages), default=0)
    info: dict[str, Any] = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(0, end - start) if with_messages else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": [dict(q) for q in t.qos],
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                "duration": {"nanoseconds": f.duration_ns},
                "message_count": f.message_count,
            }
            for f in files
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro,
    }
    return info  # type: ignore[return-value]


def write_metadata_yaml(folder: Path, info: Mapping[str, Any]) -> Path:
    """Write ``folder/metadata.yaml`` atomically (temporary file, then rename); its path."""
    path = folder / "metadata.yaml"
    tmp = folder / "metadata.yaml.tmp"
    tmp.write_text(dump_yaml({"rosbag2_bagfile_information": dict(info)}) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def load_metadata_yaml(folder: Path, problems: list[str]) -> dict[str, Any] | None:
    """``rosbag2_bagfile_information`` of ``folder/metadata.yaml``; None if absent or unreadable.

    An unreadable file (bad YAML, no ``relative_file_paths`` list) is noted in ``problems``.

    Raises:
        BagError: the bag is not MCAP (``storage_identifier``) or uses rosbag2's whole-file or
            per-message compression (``compression_mode``).
    """
    path = folder / "metadata.yaml"
    if not path.is_file():
        return None
    try:
        loaded = yaml.safe_load(path.read_text(encoding="utf-8"))
        info = loaded["rosbag2_bagfile_information"]
        if not isinstance(info, dict) or not isinstance(info.get("relative_file_paths"), list):
            raise TypeError("no list relative_file_paths")
    except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
        problems.append(f"metadata.yaml is unreadable ({type(err).__name__}: {err}); ignored")
        return None
    storage = info.get("storage_identifier")
    if storage != "mcap":
        raise BagError(
            f"{path}: storage_identifier is {storage!r}; only MCAP bags ('mcap') are supported",
            path,
        )
    if str(info.get("compression_mode") or "").lower() not in ("", "none"):
        raise BagError(
            f"{path}: compression_mode {info.get('compression_mode')!r} (whole-file or "
            "per-message compression) is not supported; only MCAP chunk compression",
            path,
        )
    return info


def default_ros_distro() -> str:
    """``$ROS_DISTRO``, else ``"jazzy"``."""
    return os.environ.get("ROS_DISTRO") or "jazzy"
