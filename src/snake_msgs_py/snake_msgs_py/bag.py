"""rosbag2 (Jazzy) MCAP bags from raw CDR bytes: write, read, summarise and recover.

No rclpy here: the writer takes serialized messages (``bytes`` as a raw subscription delivers
them) and the reader gives them back; message definitions come from the installed ``.msg``
files (:mod:`snake_msgs_py.msgdefs`).

Bag layout (what ``ros2 bag record -s mcap`` writes in Jazzy)::

    NAME/                     the bag folder
      NAME_0.mcap             MCAP file, profile "ros2" (NAME_1.mcap, ... after a split)
      metadata.yaml           rosbag2_bagfile_information, version 9, written on close

Inside each MCAP file:

- one Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data the full
  definition text (the ``.msg`` then each nested definition once, see ``msgdefs``);
- one Channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` (the QoS
  list as YAML text, version 9 spelling: ``- history: keep_last\\n  depth: 10\\n ...``) and
  ``topic_type_hash`` (``RIHS01_...``). A channel (and its schema) is written together with the
  first message of its topic in that file;
- Message records: ``log_time`` = receive time, ``publish_time`` = source time [ns];
- a Metadata record named ``rosbag2`` with key ``serialized_metadata`` (metadata.yaml content
  without its top-level key) when the file is opened and again when it is closed, as rosbag2's
  MCAP storage plugin does; here it describes that file alone (rosbag2 puts the bag-wide
  metadata so far, which grows with every split; its reader takes only version, custom_data
  and ros_distro from it and recomputes the rest from the file);
- chunks compressed with zstd or lz4 (or not), with CRCs; a summary section (schemas, channels,
  statistics, chunk and metadata indexes) written on close.

Chunk compression lives inside the MCAP files, so metadata.yaml has ``compression_format: ""`` and
``compression_mode: ""``, exactly like a bag recorded with ``--storage-preset-profile zstd_fast``
(rosbag2's own ``compression_*`` fields are for whole-file or per-message compression, which
rosbag2 cannot combine with chunk compression).

Crash safety: :class:`BagWriter` closes the current chunk and hands the bytes to the operating
system every ``flush_period_s`` (default 0.2 s, from a background thread), so after a SIGKILL of
the writing process everything up to the last flush is on disk. Such a file has no summary and
rosbag2 tools refuse it; :func:`recover_bag` rewrites it (keeping the original as ``.orig``).

Reading (:func:`read_bag`, :func:`bag_info`) does not need metadata.yaml or a summary: it uses the
summary when present and otherwise scans the records, keeping everything up to the first record
that is cut off or damaged (a damaged chunk loses only that chunk).
"""

from __future__ import annotations

import datetime as _dt
import heapq
import io
import os
import re
import struct
import threading
import warnings
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer

from .msgdefs import (
    MsgDefinitionError,
    full_definition,
    normalize_type_name,
    type_description_hash,
)

try:  # both come with the mcap package; checked again where used
    import zstandard
except ImportError:  # pragma: no cover - depends on the environment
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover - depends on the environment
    lz4_frame = None

__all__ = [
    "BagError",
    "BagWarning",
    "BagMessage",
    "BagWriter",
    "RecoveryReport",
    "FileRecovery",
    "read_bag",
    "bag_info",
    "recover_bag",
    "format_info",
    "qos_profiles_to_dicts",
    "qos_profiles_yaml",
    "DEFAULT_COMPRESSION",
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_FLUSH_PERIOD_S",
    "DEFAULT_QOS_PROFILE",
    "METADATA_VERSION",
]

#: Chunk compression of new bags, chosen by measurement (2-core machine, 10 s of suite-like
#: traffic: 9100 messages on 10 topics, mean 160 B, chunk closed every 0.2 s): zstd (level 3)
#: wrote 166 k msg/s and a file of 0.44x the payload, lz4 181 k msg/s and 0.58x, none 192 k
#: msg/s and 1.35x (record and index overhead). Every variant is ~100x faster than a Python
#: subscriber can deliver messages, so the smallest file wins.
DEFAULT_COMPRESSION = "zstd"
#: Largest uncompressed chunk [bytes]; with the default flush period chunks are usually smaller.
DEFAULT_CHUNK_SIZE = 1024 * 1024
#: Period of the automatic flush [s] (ROS_NOTES: 1 s lost 11-49 messages on SIGKILL, 0.2 s lost 5).
DEFAULT_FLUSH_PERIOD_S = 0.2
#: rosbag2 metadata.yaml format written (Jazzy).
METADATA_VERSION = 9
#: MCAP profile of ROS 2 bags.
PROFILE = "ros2"

_MAGIC = b"\x89MCAP0\r\n"
_INT64_MAX = 2**63 - 1
#: What a default publisher offers as seen by ``ros2 bag record`` through the ROS graph with Fast
#: DDS in Jazzy: history and depth are not propagated (unknown, 0), durations are infinite.
DEFAULT_QOS_PROFILE: dict[str, Any] = {
    "history": "unknown",
    "depth": 0,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": {"sec": 9223372036, "nsec": 854775807},
    "lifespan": {"sec": 9223372036, "nsec": 854775807},
    "liveliness": "automatic",
    "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
    "avoid_ros_namespace_conventions": False,
}
_RECOVERY_RECORD = "snake_bag_recovery"
_COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}

try:
    from importlib.metadata import version as _dist_version

    _VERSION = _dist_version("snake_msgs_py")
except Exception:  # not installed (run from the source tree)
    _VERSION = "0.1.0"
_LIBRARY = f"snake_msgs_py/{_VERSION}; {LIBRARY_IDENTIFIER}"


class BagError(ValueError):
    """A bag cannot be written, read or recovered as asked.

    The message names the file (or topic) and what was wrong. ``path`` is the file or folder
    concerned (or None).
    """

    def __init__(self, message: str, path: os.PathLike | str | None = None):
        super().__init__(message)
        self.path = Path(path) if path is not None else None


class BagWarning(UserWarning):
    """A bag was read in part: a file is truncated or damaged (see the message)."""


class BagMessage(NamedTuple):
    """One message of a bag: serialized CDR bytes and the two times [ns]."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


# ---------------------------------------------------------------------------------------------
# QoS profiles and YAML in the style rosbag2 (yaml-cpp) writes
# ---------------------------------------------------------------------------------------------

_QOS_KEYS = (
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
)
# Policy names (rmw's qos_string_conversions) and the integer values of metadata version <= 8.
_QOS_POLICIES: dict[str, dict[int, str]] = {
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"},
    "reliability": {
        0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available",
    },
    "durability": {
        0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown",
        4: "best_available",
    },
    "liveliness": {
        0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown",
        5: "best_available",
    },
}  # fmt: skip
_DURATION_KEYS = ("deadline", "lifespan", "liveliness_lease_duration")


def _qos_policy(key: str, value: Any, index: int) -> str:
    names = _QOS_POLICIES[key]
    if isinstance(value, bool):
        raise BagError(f"QoS profile {index}: {key}={value!r} is not a policy name")
    if isinstance(value, int):
        if value not in names:
            raise BagError(f"QoS profile {index}: {key}={value} is not a known policy value")
        return names[value]
    short = getattr(value, "short_key", None)  # rclpy policy enums
    if short is None and hasattr(value, "name") and not isinstance(value, str):
        short = str(value.name).lower()
    text = str(short if short is not None else value).lower()
    if text not in names.values():
        raise BagError(
            f"QoS profile {index}: {key}={value!r} is not one of {sorted(set(names.values()))}"
        )
    return text


def _qos_duration(key: str, value: Any, index: int) -> dict[str, int]:
    if isinstance(value, Mapping):
        try:
            sec, nsec = int(value["sec"]), int(value["nsec"])
        except (KeyError, TypeError, ValueError):
            raise BagError(
                f"QoS profile {index}: {key}={value!r} needs integer 'sec' and 'nsec'"
            ) from None
    elif hasattr(value, "nanoseconds"):  # rclpy.duration.Duration
        sec, nsec = divmod(int(value.nanoseconds), 1_000_000_000)
    elif hasattr(value, "sec") and hasattr(value, "nsec"):  # rmw_time_t-like
        sec, nsec = int(value.sec), int(value.nsec)
    elif isinstance(value, int) and not isinstance(value, bool):
        sec, nsec = divmod(value, 1_000_000_000)
    else:
        raise BagError(f"QoS profile {index}: {key}={value!r} is not a duration")
    if sec < 0 or not 0 <= nsec < 1_000_000_000:
        raise BagError(f"QoS profile {index}: {key}=({sec} s, {nsec} ns) is out of range")
    return {"sec": sec, "nsec": nsec}


def _qos_one(profile: Any, index: int) -> dict[str, Any]:
    if isinstance(profile, Mapping):
        missing = [k for k in _QOS_KEYS if k not in profile]
        if missing:
            raise BagError(f"QoS profile {index} lacks the keys {missing}: {dict(profile)!r}")

        def get(key: str) -> Any:
            return profile[key]
    else:
        missing = [k for k in _QOS_KEYS if not hasattr(profile, k)]
        if missing:
            raise BagError(
                f"QoS profile {index} ({type(profile).__name__}) lacks the attributes {missing}"
            )

        def get(key: str) -> Any:
            return getattr(profile, key)

    depth = get("depth")
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise BagError(f"QoS profile {index}: depth={depth!r} is not a non-negative integer")
    avoid = get("avoid_ros_namespace_conventions")
    if not isinstance(avoid, bool):
        raise BagError(
            f"QoS profile {index}: avoid_ros_namespace_conventions={avoid!r} is not a bool"
        )
    out: dict[str, Any] = {}
    for key in _QOS_KEYS:
        if key in _QOS_POLICIES:
            out[key] = _qos_policy(key, get(key), index)
        elif key in _DURATION_KEYS:
            out[key] = _qos_duration(key, get(key), index)
        elif key == "depth":
            out[key] = int(depth)
        else:
            out[key] = avoid
    return out


def qos_profiles_to_dicts(profiles: Any = None) -> list[dict[str, Any]]:
    """Normalize offered QoS profiles to rosbag2's version-9 form (list of dicts, rosbag2 order).

    ``profiles`` may be: None (one :data:`DEFAULT_QOS_PROFILE`); a YAML string as found in channel
    metadata or metadata.yaml (policy names or the integers of version <= 8; ``""`` means no
    profiles); a dict, or an object with the attributes of ``rclpy.qos.QoSProfile`` (as in
    ``node.get_publishers_info_by_topic(topic)[i].qos_profile``); or a sequence of those.
    Durations may be ``{"sec", "nsec"}``, ``rclpy.duration.Duration`` or integer nanoseconds.

    Raises:
        BagError: unreadable YAML, a missing key, an unknown policy or an out-of-range value.
    """
    if profiles is None:
        return [dict(DEFAULT_QOS_PROFILE)]
    if isinstance(profiles, str):
        if not profiles.strip():
            return []
        try:
            loaded = yaml.safe_load(profiles)
        except yaml.YAMLError as err:
            raise BagError(f"offered QoS profiles are not valid YAML: {err}") from None
        profiles = [] if loaded is None else loaded
    if isinstance(profiles, Mapping) or not isinstance(profiles, Sequence | Iterable):
        profiles = [profiles]
    return [_qos_one(p, i) for i, p in enumerate(profiles)]


_PLAIN_RE = re.compile(r"^[A-Za-z_/][A-Za-z0-9_./\-]*$")
_YAML_WORDS = {"true", "false", "null", "yes", "no", "on", "off", "y", "n", "~"}


def _yaml_scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if _PLAIN_RE.match(text) and text.lower() not in _YAML_WORDS:
        return text
    out = ['"']
    for ch in text:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\x{ord(ch):02x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _yaml_lines(value: Any, indent: int) -> list[str]:
    """Block-style YAML lines of a dict or list, as yaml-cpp's emitter writes them."""
    pad = " " * indent
    lines: list[str] = []
    if isinstance(value, Mapping):
        for key, item in value.items():
            if isinstance(item, Mapping | list | tuple):
                lines.append(f"{pad}{key}:")
                if len(item) == 0:
                    lines.append(f"{pad}  {'{}' if isinstance(item, Mapping) else '[]'}")
                else:
                    lines.extend(_yaml_lines(item, indent + 2))
            else:
                lines.append(f"{pad}{key}: {_yaml_scalar(item)}")
    else:
        for item in value:
            if isinstance(item, Mapping | list | tuple) and len(item) > 0:
                sub = _yaml_lines(item, indent + 2)
                sub[0] = f"{pad}- {sub[0].lstrip()}"
                lines.extend(sub)
            elif isinstance(item, Mapping):
                lines.append(f"{pad}- {{}}")
            elif isinstance(item, list | tuple):
                lines.append(f"{pad}- []")
            else:
                lines.append(f"{pad}- {_yaml_scalar(item)}")
    return lines


def _yaml_dump(value: Any) -> str:
    return "\n".join(_yaml_lines(value, 0))


def qos_profiles_yaml(profiles: Any = None) -> str:
    """The ``offered_qos_profiles`` channel metadata string rosbag2 (Jazzy) writes.

    Same inputs as :func:`qos_profiles_to_dicts`; ``[]`` for an empty list.
    """
    dicts = qos_profiles_to_dicts(profiles)
    return _yaml_dump(dicts) if dicts else "[]"


# ---------------------------------------------------------------------------------------------
# metadata.yaml
# ---------------------------------------------------------------------------------------------


@dataclass
class _FileStats:
    path: str  # relative to the bag folder
    start_ns: int = _INT64_MAX
    end_ns: int = 0
    message_count: int = 0
    topic_counts: dict[str, int] = field(default_factory=dict)

    def add(self, log_time_ns: int, topic: str = "") -> None:
        self.start_ns = min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)
        self.message_count += 1
        self.topic_counts[topic] = self.topic_counts.get(topic, 0) + 1

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns) if self.message_count else 0


@dataclass
class _TopicInfo:
    name: str
    type: str
    qos: list[dict[str, Any]]
    type_hash: str
    message_count: int = 0
    serialization_format: str = "cdr"


def _bag_metadata(
    topics: Iterable[_TopicInfo],
    files: Sequence[_FileStats],
    *,
    ros_distro: str,
    custom_data: Mapping[str, str] | None,
) -> dict[str, Any]:
    """rosbag2_bagfile_information (version 9) of a bag, in rosbag2's key order."""
    files = list(files)
    count = sum(f.message_count for f in files)
    with_messages = [f for f in files if f.message_count]
    start = min((f.start_ns for f in with_messages), default=_INT64_MAX)
    end = max((f.end_ns for f in with_messages), default=0)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(0, end - start) if with_messages else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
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


def _write_metadata_yaml(folder: Path, info: Mapping[str, Any]) -> Path:
    """Write ``folder/metadata.yaml`` atomically (temporary file, then rename)."""
    path = folder / "metadata.yaml"
    tmp = folder / "metadata.yaml.tmp"
    tmp.write_text(_yaml_dump({"rosbag2_bagfile_information": info}), encoding="utf-8")
    os.replace(tmp, path)
    return path


def _default_ros_distro() -> str:
    return os.environ.get("ROS_DISTRO") or "jazzy"


# ---------------------------------------------------------------------------------------------
# Writer
# ---------------------------------------------------------------------------------------------


@dataclass
class _Topic:
    name: str
    type: str
    qos: list[dict[str, Any]]
    qos_yaml: str
    type_hash: str
    definition: str
    message_count: int = 0


class BagWriter:
    """Write a rosbag2 (Jazzy) MCAP bag from serialized CDR messages.

    ``BagWriter(folder)`` creates the folder ``NAME/`` (which must not exist or be empty) and
    ``NAME/NAME_0.mcap``; ``close()`` finishes the file and writes ``NAME/metadata.yaml``.

    Args:
        folder: the bag folder; its name is the bag name.
        compression: chunk compression, ``"zstd"`` (default, see :data:`DEFAULT_COMPRESSION`),
            ``"lz4"`` or ``"none"``.
        chunk_size: largest uncompressed chunk [bytes] before a chunk is closed by size.
        flush_period_s: every so many seconds a background thread closes the current chunk and
            hands the file's bytes to the operating system, so that a killed process loses at
            most about this much recording. None or 0: only explicit :meth:`flush` calls.
        split_size_bytes: start a new file ``NAME_<k+1>.mcap`` before a message when the current
            file would reach this size if closed now (bytes written, plus estimates of the open
            chunk after compression and of the summary that closing adds). A file holds at
            least one message, so its fixed overhead (schemas twice, metadata records) sets the
            smallest useful value.
        split_duration_s: start a new file before a message whose log time is more than this
            after the first message of the current file (rosbag2's ``--max-bag-duration`` rule).
        fsync: also ``os.fsync`` the file on every flush (survives power loss, costs disk time).
        custom_data: string pairs stored as ``custom_data`` in metadata.yaml.
        ros_distro: stored as ``ros_distro``; default ``$ROS_DISTRO`` or ``"jazzy"``.

    Thread safety: every method takes one lock, so messages may be written from subscription
    callbacks while a timer (or the built-in flush thread) flushes.

    Raises:
        BagError: bad arguments, or the folder exists and is not empty.
    """

    def __init__(
        self,
        folder: os.PathLike | str,
        *,
        compression: str = DEFAULT_COMPRESSION,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_period_s: float | None = DEFAULT_FLUSH_PERIOD_S,
        split_size_bytes: int | None = None,
        split_duration_s: float | None = None,
        fsync: bool = False,
        custom_data: Mapping[str, str] | None = None,
        ros_distro: str | None = None,
    ):
        self._folder = Path(folder)
        if compression not in _COMPRESSIONS:
            raise BagError(
                f"compression={compression!r} is not one of {sorted(_COMPRESSIONS)}", self._folder
            )
        if compression == "zstd" and zstandard is None:
            raise BagError("compression='zstd' needs the 'zstandard' package", self._folder)
        if compression == "lz4" and lz4_frame is None:
            raise BagError("compression='lz4' needs the 'lz4' package", self._folder)
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise BagError(f"chunk_size={chunk_size!r} must be a positive integer [bytes]")
        if flush_period_s is not None and not flush_period_s >= 0:
            raise BagError(f"flush_period_s={flush_period_s!r} must be >= 0 [s] or None")
        if split_size_bytes is not None and (
            isinstance(split_size_bytes, bool)
            or not isinstance(split_size_bytes, int)
            or split_size_bytes < 1
        ):
            raise BagError(
                f"split_size_bytes={split_size_bytes!r} must be a positive integer or None"
            )
        if split_duration_s is not None and not split_duration_s > 0:
            raise BagError(f"split_duration_s={split_duration_s!r} must be > 0 [s] or None")
        if custom_data is not None:
            bad = {k: v for k, v in custom_data.items() if not isinstance(k, str)}
            bad.update({k: v for k, v in custom_data.items() if not isinstance(v, str)})
            if bad:
                raise BagError(f"custom_data keys and values must be str, got {bad!r}")
        if self._folder.exists():
            if not self._folder.is_dir() or any(self._folder.iterdir()):
                raise BagError(
                    f"bag folder {self._folder} already exists and is not empty; "
                    "refusing to overwrite a bag",
                    self._folder,
                )
        name = self._folder.name
        if not name:
            raise BagError(f"bag folder {folder!r} has no name")
        self._folder.mkdir(parents=True, exist_ok=True)

        self._name = name
        self._compression = compression
        self._chunk_size = chunk_size
        self._split_size = split_size_bytes
        self._split_duration_ns = (
            None if split_duration_s is None else int(round(split_duration_s * 1e9))
        )
        self._fsync = bool(fsync)
        self._custom_data = dict(custom_data) if custom_data else None
        self._ros_distro = ros_distro if ros_distro is not None else _default_ros_distro()

        self._lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._files: list[_FileStats] = []
        self._closed = False
        self._dirty = False
        self._thread_error: BaseException | None = None
        self._stream: io.BufferedWriter | None = None
        self._writer: Writer | None = None
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._pending_bytes = 0  # uncompressed bytes added since the file last grew
        self._pending_schema = False  # the open chunk holds schema/channel records
        self._ratio = 1.0  # compressed / uncompressed size of the last chunk written
        self._written = 0
        self._summary_bytes = 0  # estimated size of what finish() will add (summary, metadata)
        self._open_file()

        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        if flush_period_s:
            self._thread = threading.Thread(
                target=self._flush_loop,
                args=(float(flush_period_s),),
                name=f"snake-bag-flush[{name}]",
                daemon=True,
            )
            self._thread.start()

    # -- properties -------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        """The bag folder."""
        return self._folder

    @property
    def files(self) -> list[Path]:
        """The MCAP files written so far (the last one is open until close)."""
        return [self._folder / f.path for f in self._files]

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(f.message_count for f in self._files)

    @property
    def closed(self) -> bool:
        return self._closed

    # -- topics -----------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos_profiles: Any = None) -> None:
        """Declare a topic: its name (``/...``), message type and offered QoS profiles.

        The type's definition and hash are looked up now (so a missing message package fails
        here, not at the first message); the MCAP schema and channel are written with the
        topic's first message in each file. ``qos_profiles``: see :func:`qos_profiles_to_dicts`.
        Declaring the same topic again with the same type and QoS does nothing.

        Raises:
            BagError: bad topic name, unknown type, bad QoS, or the topic exists with another
                type or QoS, or the writer is closed.
        """
        if not isinstance(name, str) or not name.startswith("/") or len(name) < 2:
            raise BagError(f"topic name {name!r} must be a fully qualified name like '/foo'")
        try:
            type_full = normalize_type_name(type_name)
            definition = full_definition(type_full)
            type_hash = type_description_hash(type_full)
        except MsgDefinitionError as err:
            raise BagError(f"topic {name}: {err}") from None
        qos = qos_profiles_to_dicts(qos_profiles)
        qos_yaml = _yaml_dump(qos) if qos else "[]"
        with self._lock:
            self._check_open()
            old = self._topics.get(name)
            if old is not None:
                if old.type != type_full or old.qos != qos:
                    raise BagError(
                        f"topic {name} was added with type {old.type} and QoS {old.qos_yaml!r}; "
                        f"cannot add it again with type {type_full} and QoS {qos_yaml!r}"
                    )
                return
            self._topics[name] = _Topic(name, type_full, qos, qos_yaml, type_hash, definition)
            # Its entry in the closing rosbag2 metadata record (indented QoS YAML and names).
            self._summary_bytes += 2 * len(qos_yaml) + len(name) + len(type_full) + 250

    # -- writing ----------------------------------------------------------------------------
    def write(
        self,
        topic: str,
        cdr_bytes: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Append one serialized message.

        Args:
            topic: a topic declared with :meth:`add_topic`.
            cdr_bytes: the CDR serialization (with its 4-byte encapsulation header), stored as is.
            log_time_ns: receive time [ns] (MCAP log_time; rosbag2 orders playback by it).
            publish_time_ns: source time [ns] (MCAP publish_time); default ``log_time_ns``.

        Raises:
            BagError: unknown topic, bad data or times, writer closed, or the flush thread
                failed (the error it met).
        """
        if not isinstance(cdr_bytes, bytes):
            if not isinstance(cdr_bytes, bytearray | memoryview):
                raise BagError(
                    f"topic {topic}: message data must be bytes, got {type(cdr_bytes).__name__}"
                )
            cdr_bytes = bytes(cdr_bytes)
        if len(cdr_bytes) < 4:
            raise BagError(
                f"topic {topic}: {len(cdr_bytes)} bytes is too short for a CDR message "
                "(the encapsulation header alone has 4)"
            )
        if isinstance(log_time_ns, bool) or not isinstance(log_time_ns, int):
            raise BagError(f"topic {topic}: log_time_ns={log_time_ns!r} must be an int [ns]")
        if publish_time_ns is None:
            publish_time_ns = log_time_ns
        elif isinstance(publish_time_ns, bool) or not isinstance(publish_time_ns, int):
            raise BagError(
                f"topic {topic}: publish_time_ns={publish_time_ns!r} must be an int [ns] or None"
            )
        if not 0 <= log_time_ns <= _INT64_MAX or not 0 <= publish_time_ns <= _INT64_MAX:
            raise BagError(
                f"topic {topic}: times ({log_time_ns}, {publish_time_ns}) must be in [0, 2^63-1] ns"
            )
        with self._lock:
            self._check_open()
            info = self._topics.get(topic)
            if info is None:
                raise BagError(f"topic {topic} was not added; call add_topic() first")
            if self._should_split(log_time_ns):
                self._split()
            writer = self._writer
            assert writer is not None and self._stream is not None
            channel_id = self._channel_ids.get(topic)
            if channel_id is None:
                channel_id = self._register(info)
            writer.add_message(channel_id, log_time_ns, cdr_bytes, publish_time_ns, 0)
            info.message_count += 1
            self._files[-1].add(log_time_ns, topic)
            self._dirty = True
            # Track what is still in the open chunk, for the split-by-size estimate.
            written = self._stream.tell()
            if written != self._written:  # the writer closed a chunk by size
                self._note_growth(written)
            else:
                self._pending_bytes += len(cdr_bytes) + 31 + 16  # record + index entry

    def flush(self) -> None:
        """Close the open chunk and hand everything written to the operating system.

        After it returns, the messages written so far survive a kill of this process
        (:func:`recover_bag` restores them); with ``fsync=True`` also a power loss.
        """
        with self._lock:
            self._check_open()
            self._flush_locked()

    def close(self) -> None:
        """Finish the bag: close the current file (summary) and write metadata.yaml.

        Idempotent. Raises the error the flush thread met, if any, after closing.
        """
        if self._thread is not None:
            self._stop.set()
            if threading.current_thread() is not self._thread:
                self._thread.join()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._finish_file()
            _write_metadata_yaml(self._folder, self._metadata())
            error, self._thread_error = self._thread_error, None
        if error is not None:
            raise BagError(f"bag {self._folder}: periodic flush failed: {error}") from error

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- internals (called with the lock held) ----------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self._folder} is closed", self._folder)
        if self._thread_error is not None:
            raise BagError(
                f"bag {self._folder}: periodic flush failed: {self._thread_error}", self._folder
            ) from self._thread_error

    def _metadata(self, *, this_file_only: bool = False) -> dict[str, Any]:
        """metadata.yaml content; ``this_file_only``: as seen from the current file alone.

        rosbag2 embeds the bag-wide metadata so far in every file; here each file embeds its
        own view (topic counts and file entry of that file only), so the record does not grow
        with the number of files and stays true for a file read alone.
        """
        files = self._files[-1:] if this_file_only else self._files
        topics = [
            _TopicInfo(
                t.name,
                t.type,
                t.qos,
                t.type_hash,
                files[-1].topic_counts.get(t.name, 0) if this_file_only else t.message_count,
            )
            for t in self._topics.values()
        ]
        return _bag_metadata(
            topics, files, ros_distro=self._ros_distro, custom_data=self._custom_data
        )

    def _open_file(self) -> None:
        index = len(self._files)
        rel = f"{self._name}_{index}.mcap"
        path = self._folder / rel
        if path.exists():
            raise BagError(f"{path} already exists; refusing to overwrite it", path)
        self._stream = open(path, "xb")  # closed in _finish_file
        self._writer = Writer(
            self._stream,
            chunk_size=self._chunk_size,
            compression=_COMPRESSIONS[self._compression],
            index_types=IndexType.ALL,
            repeat_channels=True,
            repeat_schemas=True,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
        )
        self._writer.start(profile=PROFILE, library=_LIBRARY)
        self._files.append(_FileStats(rel))
        self._schema_ids = {}
        self._channel_ids = {}
        # rosbag2 writes its metadata into every file when it opens it (and again on close).
        opening = _yaml_dump(self._metadata(this_file_only=True))
        self._writer.add_metadata("rosbag2", {"serialized_metadata": opening})
        self._stream.flush()
        self._written = self._stream.tell()
        self._pending_bytes = 0
        # The closing metadata record (as long as the opening one, plus topics added later;
        # see add_topic), the statistics, summary offsets, footer and magic.
        self._summary_bytes = len(opening) + 400

    def _finish_file(self) -> None:
        writer, stream = self._writer, self._stream
        if writer is None or stream is None:
            return
        try:
            closing = _yaml_dump(self._metadata(this_file_only=True))
            writer.add_metadata("rosbag2", {"serialized_metadata": closing})
            writer.finish()
            stream.flush()
            if self._fsync:
                os.fsync(stream.fileno())
        finally:
            stream.close()
            self._writer = None
            self._stream = None
            self._dirty = False

    def _register(self, info: _Topic) -> int:
        writer = self._writer
        assert writer is not None
        schema_id = self._schema_ids.get(info.type)
        if schema_id is None:
            schema_id = writer.register_schema(
                name=info.type, encoding="ros2msg", data=info.definition.encode("utf-8")
            )
            self._schema_ids[info.type] = schema_id
        channel_id = writer.register_channel(
            topic=info.name,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={"offered_qos_profiles": info.qos_yaml, "topic_type_hash": info.type_hash},
        )
        self._channel_ids[info.name] = channel_id
        record_bytes = len(info.definition) + len(info.qos_yaml) + len(info.type_hash) + 150
        self._pending_bytes += record_bytes
        self._pending_schema = True
        self._summary_bytes += record_bytes  # schema and channel are repeated in the summary
        return channel_id

    def _note_growth(self, written: int) -> None:
        grown = written - self._written
        if self._pending_bytes > 0 and grown > 0:
            # Definitions compress far better than messages: learn the ratio from chunks of
            # messages only (until then 1, which overestimates).
            if not self._pending_schema:
                self._ratio = min(1.0, grown / self._pending_bytes)
            self._summary_bytes += 120  # chunk index (and message index offsets)
        self._written = written
        self._pending_bytes = 0
        self._pending_schema = False

    def _should_split(self, log_time_ns: int) -> bool:
        current = self._files[-1]
        if current.message_count == 0:
            return False
        if self._split_size is not None:
            estimate = self._written + self._pending_bytes * self._ratio + self._summary_bytes
            if estimate >= self._split_size:
                return True
        if self._split_duration_ns is not None:
            if log_time_ns - current.start_ns > self._split_duration_ns:
                return True
        return False

    def _split(self) -> None:
        self._finish_file()
        self._open_file()

    def _flush_locked(self) -> None:
        writer, stream = self._writer, self._stream
        if writer is None or stream is None:
            return
        writer.flush()
        if self._fsync:
            os.fsync(stream.fileno())
        self._note_growth(stream.tell())
        self._dirty = False

    def _flush_loop(self, period_s: float) -> None:
        while not self._stop.wait(period_s):
            with self._lock:
                if self._closed or not self._dirty or self._thread_error is not None:
                    continue
                try:
                    self._flush_locked()
                except Exception as err:  # reported by the next call
                    self._thread_error = err
                    return


# ---------------------------------------------------------------------------------------------
# Reading MCAP files without trusting them
# ---------------------------------------------------------------------------------------------

_OPCODE_NAMES = {int(v): k.lower() for k, v in vars(Opcode).items() if isinstance(v, int)}
_MESSAGE_PREFIX = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def _opname(opcode: int) -> str:
    return _OPCODE_NAMES.get(opcode, f"opcode 0x{opcode:02x}")


class _StrictStream(ReadDataStream):
    """A ReadDataStream whose reads past the end fail (the base class returns short data)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


def _parse(cls: Any, body: bytes) -> Any:
    """Parse a record body with the mcap record class ``cls``; ValueError if it does not fit."""
    stream = _StrictStream(io.BytesIO(body))
    try:
        return cls.read(stream)
    except (McapError, struct.error, UnicodeDecodeError) as err:
        detail = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
        raise ValueError(f"malformed {cls.__name__} record ({detail})") from None


def _decompress(chunk: Chunk) -> bytes:
    """Uncompressed records of a chunk, checked against its size and CRC (ValueError if bad)."""
    if chunk.uncompressed_size > 1 << 32:
        raise ValueError(f"chunk claims {chunk.uncompressed_size} bytes uncompressed (damaged)")
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd":
        if zstandard is None:
            raise ValueError("chunk is zstd-compressed but the 'zstandard' package is missing")
        try:
            data = zstandard.ZstdDecompressor().decompress(
                chunk.data, max_output_size=chunk.uncompressed_size
            )
        except zstandard.ZstdError as err:
            raise ValueError(f"zstd data is damaged ({err})") from None
    elif chunk.compression == "lz4":
        if lz4_frame is None:
            raise ValueError("chunk is lz4-compressed but the 'lz4' package is missing")
        try:
            data = lz4_frame.decompress(chunk.data)
        except RuntimeError as err:
            raise ValueError(f"lz4 data is damaged ({err})") from None
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(
            f"chunk holds {len(data)} bytes after decompression, its header says "
            f"{chunk.uncompressed_size}"
        )
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch (damaged data)")
    return data


def _iter_records(buf: bytes, base: int = 0) -> Iterator[tuple[int, int, memoryview]]:
    """(offset, opcode, body) of the records in ``buf``; ValueError at a cut-off record."""
    view = memoryview(buf)
    pos, end = 0, len(buf)
    while pos < end:
        if pos + 9 > end:
            raise ValueError(f"record header cut off at byte {base + pos}")
        opcode = view[pos]
        (length,) = struct.unpack_from("<Q", view, pos + 1)
        if pos + 9 + length > end:
            raise ValueError(
                f"{_opname(opcode)} record at byte {base + pos} needs {length} bytes, "
                f"only {end - pos - 9} remain"
            )
        yield pos + base, opcode, view[pos + 9 : pos + 9 + length]
        pos += 9 + length


@dataclass
class _Block:
    """A chunk, or a run of messages outside chunks, in one file."""

    offset: int  # of the chunk record, or of the first loose message record
    length: int  # bytes of the chunk record (with its 9-byte prefix), or of the whole run
    start_ns: int
    end_ns: int
    chunk: bool


@dataclass
class _Scan:
    """What could be read of one MCAP file."""

    path: Path
    size: int
    header: Header | None = None
    complete: bool = False  # footer and closing magic present (the writer closed the file)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    blocks: list[_Block] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)  # messages per channel id
    start_ns: int = _INT64_MAX
    end_ns: int = 0
    compressions: set[str] = field(default_factory=set)
    problems: list[str] = field(default_factory=list)
    bad_chunks: int = 0
    deep: bool = False  # records scanned one by one (summary not used)
    good_bytes: int = 0  # the readable part ends here

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def problem(self, text: str) -> None:
        self.problems.append(f"{self.path.name}: {text}")

    def note_message(self, channel_id: int, log_time_ns: int) -> None:
        self.counts[channel_id] = self.counts.get(channel_id, 0) + 1
        self.start_ns = min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)

    def topic_type(self, channel_id: int) -> tuple[str, str] | None:
        channel = self.channels.get(channel_id)
        if channel is None:
            return None
        schema = self.schemas.get(channel.schema_id)
        return channel.topic, (schema.name if schema is not None else "")

    def recovery_record(self) -> dict[str, str] | None:
        for record in reversed(self.metadata):
            if record.name == _RECOVERY_RECORD:
                return dict(record.metadata)
        return None

    def rosbag2_metadata(self) -> dict[str, Any] | None:
        """The last readable ``rosbag2`` metadata record (serialized_metadata), parsed."""
        for record in reversed(self.metadata):
            if record.name != "rosbag2":
                continue
            try:
                parsed = yaml.safe_load(record.metadata.get("serialized_metadata", ""))
            except yaml.YAMLError:
                continue
            if isinstance(parsed, dict):
                return parsed
        return None


def _read_at(f: io.BufferedReader, offset: int, size: int) -> bytes:
    file_size = os.fstat(f.fileno()).st_size
    if offset < 0 or size < 0 or offset + size > file_size:
        raise ValueError(f"{size} bytes at byte {offset} lie beyond the end ({file_size} bytes)")
    f.seek(offset)
    data = f.read(size)
    if len(data) != size:
        raise ValueError(f"file ends at byte {offset + len(data)}, expected {size} bytes there")
    return data


def _check_channel(scan: _Scan, channel: Channel) -> None:
    if channel.message_encoding != "cdr":
        raise BagError(
            f"{scan.path}: channel {channel.topic!r} has message encoding "
            f"{channel.message_encoding!r}, not 'cdr' (not a ROS 2 bag)",
            scan.path,
        )


def _scan_header(f: io.BufferedReader, scan: _Scan) -> int | None:
    """Check magic and header; return the offset after the header (None: file cut off)."""
    head = f.read(8)
    if len(head) < 8 or head != _MAGIC:
        if _MAGIC.startswith(head):
            scan.problem(
                "file is empty (0 bytes)"
                if not head
                else f"file is cut off after {len(head)} bytes"
            )
            return None
        raise BagError(
            f"{scan.path}: not an MCAP file (starts with {head.hex(' ')}, expected the MCAP magic "
            f"{_MAGIC.hex(' ')})",
            scan.path,
        )
    prefix = f.read(9)
    if len(prefix) < 9:
        scan.problem(f"file is cut off inside the header record (size {scan.size} bytes)")
        return None
    opcode = prefix[0]
    (length,) = struct.unpack("<Q", prefix[1:])
    if opcode != Opcode.HEADER:
        raise BagError(
            f"{scan.path}: not a valid MCAP file (first record is {_opname(opcode)}, expected a "
            "header)",
            scan.path,
        )
    body = f.read(length) if length <= scan.size else b""
    if len(body) < length:
        scan.problem(f"file is cut off inside the header record (size {scan.size} bytes)")
        return None
    try:
        scan.header = _parse(Header, body)
    except ValueError as err:
        raise BagError(f"{scan.path}: unreadable MCAP header ({err})", scan.path) from None
    if scan.header.profile != PROFILE:
        raise BagError(
            f"{scan.path}: MCAP profile is {scan.header.profile!r}, expected {PROFILE!r} "
            "(not a ROS 2 bag)",
            scan.path,
        )
    return 8 + 9 + length


def _scan_summary(f: io.BufferedReader, scan: _Scan) -> bool:
    """Fill ``scan`` from the summary section. False if there is none or it is unusable."""
    if scan.size < 8 + 9 + 8 + 29:
        return False
    try:
        tail = _read_at(f, scan.size - 8 - 29, 29 + 8)
    except ValueError:
        return False
    if (
        tail[-8:] != _MAGIC
        or tail[0] != Opcode.FOOTER
        or struct.unpack_from("<Q", tail, 1)[0] != 20
    ):
        return False
    footer = _parse(Footer, tail[9:29])
    footer_at = scan.size - 8 - 29
    if footer.summary_start == 0 or not 8 < footer.summary_start <= footer_at:
        return False
    summary = _read_at(f, footer.summary_start, footer_at - footer.summary_start)
    if footer.summary_crc:
        crc = zlib.crc32(tail[:25], zlib.crc32(summary))  # + footer up to its CRC
        if crc != footer.summary_crc:
            scan.problem("summary section CRC mismatch; scanning the records instead")
            return False
    statistics = None
    chunk_indexes: list[ChunkIndex] = []
    metadata_indexes: list[MetadataIndex] = []
    try:
        for _, opcode, body in _iter_records(summary, footer.summary_start):
            if opcode == Opcode.SCHEMA:
                schema = _parse(Schema, bytes(body))
                scan.schemas[schema.id] = schema
            elif opcode == Opcode.CHANNEL:
                channel = _parse(Channel, bytes(body))
                scan.channels[channel.id] = channel
            elif opcode == Opcode.STATISTICS:
                statistics = _parse(Statistics, bytes(body))
            elif opcode == Opcode.CHUNK_INDEX:
                chunk_indexes.append(_parse(ChunkIndex, bytes(body)))
            elif opcode == Opcode.METADATA_INDEX:
                metadata_indexes.append(_parse(MetadataIndex, bytes(body)))
        if statistics is None:
            return False
        indexed = statistics.chunk_count == len(chunk_indexes) and (
            statistics.message_count == 0 or chunk_indexes
        )
        if not indexed:  # messages outside chunks, or no index: scan the records
            return False
        for index in metadata_indexes:
            raw = _read_at(f, index.offset, index.length)
            if raw[0] != Opcode.METADATA:
                raise ValueError(f"metadata index points at a {_opname(raw[0])} record")
            scan.metadata.append(_parse(Metadata, raw[9:]))
        for index in sorted(chunk_indexes, key=lambda c: c.chunk_start_offset):
            if index.chunk_start_offset + index.chunk_length > footer.summary_start:
                raise ValueError(f"chunk index points past the data section: {index}")
            scan.blocks.append(
                _Block(
                    index.chunk_start_offset,
                    index.chunk_length,
                    index.message_start_time,
                    index.message_end_time,
                    True,
                )
            )
            scan.compressions.add(index.compression)
    except ValueError as err:
        scan.problem(f"unusable summary section ({err}); scanning the records instead")
        scan.schemas.clear()
        scan.channels.clear()
        scan.blocks.clear()
        scan.metadata.clear()
        scan.compressions.clear()
        return False
    for channel in scan.channels.values():
        _check_channel(scan, channel)
    scan.counts = {cid: n for cid, n in statistics.channel_message_counts.items() if n}
    if statistics.message_count:
        scan.start_ns = statistics.message_start_time
        scan.end_ns = statistics.message_end_time
    scan.complete = True
    scan.good_bytes = scan.size
    return True


def _chunk_inner(scan: _Scan, chunk: Chunk, offset: int) -> Iterator[tuple[int, memoryview]]:
    """Register the schemas/channels of a chunk; yield (opcode, body) of its messages.

    Raises ValueError if the chunk is damaged (nothing of it should be used then).
    """
    data = _decompress(chunk)
    records = list(_iter_records(data, 0))
    for _, opcode, body in records:
        if opcode == Opcode.SCHEMA:
            schema = _parse(Schema, bytes(body))
            scan.schemas.setdefault(schema.id, schema)
        elif opcode == Opcode.CHANNEL:
            channel = _parse(Channel, bytes(body))
            _check_channel(scan, channel)
            scan.channels.setdefault(channel.id, channel)
        elif opcode == Opcode.MESSAGE and len(body) < _MESSAGE_PREFIX.size:
            raise ValueError(f"message record of {len(body)} bytes in the chunk at byte {offset}")
    for _, opcode, body in records:
        if opcode == Opcode.MESSAGE:
            yield opcode, body


def _scan_records(f: io.BufferedReader, scan: _Scan, start: int) -> None:
    """Scan the data section record by record, keeping whatever is readable."""
    scan.deep = True
    pos = start
    loose: _Block | None = None
    in_summary = False
    while True:
        if pos == scan.size:
            scan.problem(
                f"file ends at byte {pos} without a footer: the writer did not close it "
                "(killed?); the records before are readable"
            )
            break
        prefix = _read_at(f, pos, 9) if pos + 9 <= scan.size else None
        if prefix is None:
            scan.problem(
                f"file is cut off at byte {scan.size} inside a record header at byte {pos}"
            )
            break
        opcode = prefix[0]
        (length,) = struct.unpack_from("<Q", prefix, 1)
        end = pos + 9 + length
        if end > scan.size:
            scan.problem(
                f"file is cut off at byte {scan.size} inside a {_opname(opcode)} record that "
                f"starts at byte {pos} and needs {length} bytes (writer killed or file truncated)"
            )
            break
        if opcode == 0 or (opcode > 0x0F and opcode < 0x80):
            scan.problem(f"invalid record opcode 0x{opcode:02x} at byte {pos} (damaged file)")
            break
        if opcode != Opcode.MESSAGE and loose is not None:
            scan.blocks.append(loose)
            loose = None
        if opcode == Opcode.FOOTER:
            magic = _read_at(f, end, 8) if end + 8 <= scan.size else b""
            if magic == _MAGIC:
                scan.complete = True
                scan.good_bytes = end + 8
            else:
                scan.problem(f"footer at byte {pos} is not followed by the closing magic")
            break
        if in_summary:
            pos = end
            scan.good_bytes = pos
            continue
        try:
            if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA, Opcode.MESSAGE):
                body = _read_at(f, pos + 9, length)
                if opcode == Opcode.SCHEMA:
                    schema = _parse(Schema, body)
                    scan.schemas.setdefault(schema.id, schema)
                elif opcode == Opcode.CHANNEL:
                    channel = _parse(Channel, body)
                    _check_channel(scan, channel)
                    scan.channels.setdefault(channel.id, channel)
                elif opcode == Opcode.METADATA:
                    scan.metadata.append(_parse(Metadata, body))
                else:
                    if length < _MESSAGE_PREFIX.size:
                        raise ValueError(f"message record of {length} bytes")
                    channel_id, _, log_time, _ = _MESSAGE_PREFIX.unpack_from(body)
                    scan.note_message(channel_id, log_time)
                    if loose is None:
                        loose = _Block(pos, 0, log_time, log_time, False)
                    loose.length = end - loose.offset
                    loose.start_ns = min(loose.start_ns, log_time)
                    loose.end_ns = max(loose.end_ns, log_time)
            elif opcode == Opcode.CHUNK:
                chunk = _parse(Chunk, _read_at(f, pos + 9, length))
                scan.compressions.add(chunk.compression)
                try:
                    times = []
                    for _, body in _chunk_inner(scan, chunk, pos):
                        channel_id, _, log_time, _ = _MESSAGE_PREFIX.unpack_from(body)
                        times.append((channel_id, log_time))
                except ValueError as err:
                    scan.bad_chunks += 1
                    scan.problem(f"chunk at byte {pos} is damaged ({err}); its messages are lost")
                else:
                    for channel_id, log_time in times:
                        scan.note_message(channel_id, log_time)
                    if times:
                        scan.blocks.append(
                            _Block(
                                pos,
                                9 + length,
                                min(t for _, t in times),
                                max(t for _, t in times),
                                True,
                            )
                        )
            elif opcode == Opcode.DATA_END:
                in_summary = True
        except ValueError as err:
            scan.problem(f"unreadable {_opname(opcode)} record at byte {pos} ({err})")
            break
        pos = end
        scan.good_bytes = pos
    if loose is not None:
        scan.blocks.append(loose)


def _scan_file(path: Path, *, deep: bool = False) -> _Scan:
    """Read the structure of one MCAP file (summary if usable, else record by record).

    Raises:
        BagError: not an MCAP file, not profile ros2, a non-CDR channel, or unreadable (OS).
    """
    try:
        size = path.stat().st_size
        f = open(path, "rb")  # closed below
    except OSError as err:
        raise BagError(f"{path}: cannot open ({err.strerror or err})", path) from None
    scan = _Scan(path=path, size=size)
    with f:
        start = _scan_header(f, scan)
        if start is None:
            return scan
        scan.good_bytes = start
        if not deep and _scan_summary(f, scan):
            return scan
        _scan_records(f, scan, start)
    for channel_id in scan.counts:
        if channel_id not in scan.channels:
            scan.problem(f"messages of channel {channel_id}, which has no channel record")
    return scan


class _RawMessage(NamedTuple):
    channel_id: int
    sequence: int
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def _raw_message(body: memoryview) -> _RawMessage:
    channel_id, sequence, log_time, publish_time = _MESSAGE_PREFIX.unpack_from(body)
    return _RawMessage(
        channel_id, sequence, log_time, publish_time, bytes(body[_MESSAGE_PREFIX.size :])
    )


def _block_messages(f: io.BufferedReader, scan: _Scan, block: _Block) -> list[_RawMessage]:
    """The messages of a block, in record order; ValueError if the block is damaged."""
    raw = _read_at(f, block.offset, block.length)
    if block.chunk:
        if raw[0] != Opcode.CHUNK:
            raise ValueError(f"no chunk record at byte {block.offset}")
        chunk = _parse(Chunk, raw[9:])
        return [_raw_message(body) for _, body in _chunk_inner(scan, chunk, block.offset)]
    return [
        _raw_message(body)
        for _, opcode, body in _iter_records(raw, block.offset)
        if opcode == Opcode.MESSAGE
    ]


# ---------------------------------------------------------------------------------------------
# Bags (folders) and their files
# ---------------------------------------------------------------------------------------------

_SPLIT_RE = re.compile(r"^(.*)_(\d+)$")


def _file_order(path: Path) -> tuple[str, int, str]:
    match = _SPLIT_RE.match(path.stem)
    if match:
        return match.group(1), int(match.group(2)), path.name
    return path.stem, -1, path.name


@dataclass
class _Bag:
    path: Path  # as given
    folder: Path | None  # the bag folder (None for a lone file)
    files: list[Path]
    scans: list[_Scan | None]  # None: unreadable (see problems)
    metadata_yaml: dict[str, Any] | None
    problems: list[str]
    errors: list[BagError]

    @property
    def readable(self) -> list[tuple[int, _Scan]]:
        return [(i, s) for i, s in enumerate(self.scans) if s is not None]

    @property
    def damaged(self) -> bool:
        return bool(self.problems) or any(s is None or not s.complete for s in self.scans)


def _load_metadata_yaml(folder: Path, problems: list[str]) -> dict[str, Any] | None:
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


def _open_bag(path: os.PathLike | str, *, deep: bool = False) -> _Bag:
    """Find the files of a bag (folder or lone .mcap file) and scan them.

    Raises:
        BagError: nothing there, no MCAP file, or no readable file at all (the first file's
            error), or a lone file that is not a ROS 2 MCAP file.
    """
    given = Path(path)
    problems: list[str] = []
    info: dict[str, Any] | None = None
    if given.is_dir():
        folder: Path | None = given
        info = _load_metadata_yaml(given, problems)
        present = sorted(given.glob("*.mcap"), key=_file_order)
        if info is not None:
            files = [given / Path(str(p)).name for p in info["relative_file_paths"]]
            for missing in (p for p in files if not p.is_file()):
                problems.append(f"{missing.name}: listed in metadata.yaml but missing")
            files = [p for p in files if p.is_file()]
            for extra in (p for p in present if p not in files):
                problems.append(f"{extra.name}: not listed in metadata.yaml; ignored")
        else:
            files = present
        if not files:
            raise BagError(
                f"{given}: no metadata.yaml listing MCAP files and no *.mcap files: "
                "not a rosbag2 MCAP bag",
                given,
            )
    elif given.is_file():
        folder = None
        files = [given]
    else:
        raise BagError(f"{given}: no such bag folder or file", given)
    scans: list[_Scan | None] = []
    errors: list[BagError] = []
    for file in files:
        try:
            scan = _scan_file(file, deep=deep)
        except BagError as err:
            if len(files) == 1:
                raise
            errors.append(err)
            problems.append(str(err))
            scans.append(None)
            continue
        problems.extend(scan.problems)
        scans.append(scan)
    if all(s is None for s in scans):
        raise errors[0]
    return _Bag(given, folder, files, scans, info, problems, errors)


def _merged(
    bag: _Bag, *, strict: bool, only: int | None = None
) -> Iterator[tuple[_Scan, _RawMessage]]:
    """Messages of the readable files in log-time order (ties: file order, then record order).

    Blocks (chunks) are visited in the order of their first log time; a message is released
    once no block still to be read can hold an earlier one, so memory stays at about one chunk
    (chunks written in time order never overlap).
    """
    handles: dict[int, io.BufferedReader] = {}
    blocks: list[tuple[int, int, int, _Block]] = []
    for index, scan in bag.readable:
        if only is None or index == only:
            blocks.extend((b.start_ns, index, b.offset, b) for b in scan.blocks)
    blocks.sort(key=lambda item: item[:3])
    heap: list[tuple[int, int, int, int, _Scan, _RawMessage]] = []
    try:
        for start_ns, index, offset, block in blocks:
            while heap and heap[0][0] < start_ns:
                item = heapq.heappop(heap)
                yield item[4], item[5]
            scan = bag.scans[index]
            assert scan is not None
            f = handles.get(index)
            if f is None:
                f = handles[index] = open(scan.path, "rb")  # closed below
            try:
                items = _block_messages(f, scan, block)
            except ValueError as err:
                text = f"{scan.path.name}: block at byte {offset} is damaged ({err}); skipped"
                if strict:
                    raise BagError(text, scan.path) from None
                warnings.warn(text, BagWarning, stacklevel=3)
                continue
            for seq, message in enumerate(items):
                if message.channel_id in scan.channels:  # otherwise reported by the scan
                    heapq.heappush(heap, (message.log_time_ns, index, offset, seq, scan, message))
        while heap:
            item = heapq.heappop(heap)
            yield item[4], item[5]
    finally:
        for f in handles.values():
            f.close()


def _bag_messages(bag: _Bag, *, strict: bool, topics: set[str] | None) -> Iterator[BagMessage]:
    for scan, message in _merged(bag, strict=strict):
        topic, type_name = scan.topic_type(message.channel_id) or ("", "")
        if topics is None or topic in topics:
            yield BagMessage(
                topic, type_name, message.data, message.log_time_ns, message.publish_time_ns
            )


def read_bag(
    path: os.PathLike | str,
    *,
    topics: Iterable[str] | None = None,
    strict: bool = False,
) -> Iterator[BagMessage]:
    """Iterate the messages of a bag in log-time order over all its files.

    ``path`` is a bag folder (files from metadata.yaml, or all ``*.mcap`` in split order when
    there is none) or a single ``.mcap`` file. Each item is a :class:`BagMessage`
    ``(topic, type, cdr bytes, log_time_ns, publish_time_ns)``.

    Truncated or damaged files (e.g. the writer was killed) are read up to the first unreadable
    record; a damaged chunk loses only its own messages. With ``strict=False`` (default) each
    such problem is reported as a :class:`BagWarning`; with ``strict=True`` it raises BagError
    before the first message (or when a damaged chunk is met).

    The files are scanned when this is called (so errors about the input are raised here); the
    messages are read lazily.

    Raises:
        BagError: no such bag, no readable MCAP file, a file that is not a ROS 2 MCAP file (not
            MCAP, another profile, non-CDR channels), or any problem when ``strict``.
    """
    bag = _open_bag(path)
    if bag.problems:
        if strict:
            raise BagError(f"{bag.path}: " + "; ".join(bag.problems), bag.path)
        for text in bag.problems:
            warnings.warn(text, BagWarning, stacklevel=2)
    wanted = None if topics is None else set(topics)
    return _bag_messages(bag, strict=strict, topics=wanted)


def _topic_table(bag: _Bag) -> list[_TopicInfo]:
    """Topics of the bag with message counts summed over the readable files.

    Type, QoS and hash come from the first file's channel; topics that metadata.yaml lists but
    no file has a channel for (declared, never received) are kept with count 0.
    """
    table: dict[str, _TopicInfo] = {}
    from_yaml: dict[str, _TopicInfo] = {}
    for entry in (bag.metadata_yaml or {}).get("topics_with_message_count", []) or []:
        try:
            meta = entry["topic_metadata"]
            from_yaml[str(meta["name"])] = _TopicInfo(
                str(meta["name"]),
                str(meta["type"]),
                qos_profiles_to_dicts(meta.get("offered_qos_profiles") or []),
                str(meta.get("type_description_hash") or ""),
                0,
                str(meta.get("serialization_format") or "cdr"),
            )
        except (BagError, KeyError, TypeError):
            continue
    for _, scan in bag.readable:
        for channel_id, channel in scan.channels.items():
            schema = scan.schemas.get(channel.schema_id)
            info = table.get(channel.topic)
            if info is None:
                try:
                    qos = qos_profiles_to_dicts(channel.metadata.get("offered_qos_profiles", ""))
                except BagError:
                    known = from_yaml.get(channel.topic)
                    qos = known.qos if known is not None else []
                info = table[channel.topic] = _TopicInfo(
                    channel.topic,
                    schema.name if schema is not None else "",
                    qos,
                    channel.metadata.get("topic_type_hash", ""),
                    0,
                    channel.message_encoding,
                )
            info.message_count += scan.counts.get(channel_id, 0)
    for name, info in from_yaml.items():
        table.setdefault(name, info)
    return list(table.values())


def _size_text(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{n} B"  # pragma: no cover


def bag_info(path: os.PathLike | str) -> dict[str, Any]:
    """Summary of a bag (folder or lone ``.mcap`` file), from its files (not metadata.yaml).

    Returns a dict with keys: ``path``; ``files`` (list of dicts: ``path``, ``size_bytes``,
    ``message_count``, ``start_ns``, ``end_ns``, ``complete`` (footer present), ``readable``,
    ``compression``); ``topics`` (list of dicts: ``name``, ``type``, ``message_count``,
    ``serialization_format``, ``type_description_hash``, ``offered_qos_profiles``);
    ``message_count``, ``start_ns``, ``end_ns``, ``duration_ns`` (None without messages);
    ``size_bytes``; ``compression`` (chunk compression: ``"zstd"``, ``"lz4"``, ``"none"`` or
    several joined by ``+``); ``storage_identifier``; ``ros_distro`` and ``custom_data`` (from
    the bag's rosbag2 metadata); ``has_metadata_yaml``; ``damaged`` (some file is truncated,
    damaged or unreadable: :func:`recover_bag` can fix it); ``recovered`` (files were rewritten
    by :func:`recover_bag` earlier); ``problems`` (list of one-line texts).

    Raises:
        BagError: as :func:`read_bag` (no bag, or nothing readable).
    """
    bag = _open_bag(path)
    files = []
    compressions: set[str] = set()
    for file, scan in zip(bag.files, bag.scans, strict=True):
        size = file.stat().st_size if file.exists() else 0
        if scan is None:
            files.append(
                {
                    "path": file.name,
                    "size_bytes": size,
                    "message_count": 0,
                    "start_ns": None,
                    "end_ns": None,
                    "complete": False,
                    "readable": False,
                    "compression": "",
                }
            )
            continue
        compressions |= scan.compressions
        files.append(
            {
                "path": file.name,
                "size_bytes": size,
                "message_count": scan.message_count,
                "start_ns": scan.start_ns if scan.message_count else None,
                "end_ns": scan.end_ns if scan.message_count else None,
                "complete": scan.complete,
                "readable": True,
                "compression": "+".join(sorted(c or "none" for c in scan.compressions)),
            }
        )
    count = sum(f["message_count"] for f in files)
    starts = [f["start_ns"] for f in files if f["start_ns"] is not None]
    ends = [f["end_ns"] for f in files if f["end_ns"] is not None]
    rosbag2_meta: dict[str, Any] = {}
    for _, scan in bag.readable:
        rosbag2_meta = scan.rosbag2_metadata() or rosbag2_meta
    source = bag.metadata_yaml or rosbag2_meta
    topics = [
        {
            "name": t.name,
            "type": t.type,
            "message_count": t.message_count,
            "serialization_format": t.serialization_format,
            "type_description_hash": t.type_hash,
            "offered_qos_profiles": t.qos,
        }
        for t in sorted(_topic_table(bag), key=lambda t: t.name)
    ]
    return {
        "path": str(bag.path),
        "files": files,
        "topics": topics,
        "message_count": count,
        "start_ns": min(starts) if starts else None,
        "end_ns": max(ends) if ends else None,
        "duration_ns": (max(ends) - min(starts)) if starts else None,
        "size_bytes": sum(f["size_bytes"] for f in files),
        "compression": "+".join(sorted(c or "none" for c in compressions)) or "none",
        "storage_identifier": "mcap",
        "ros_distro": source.get("ros_distro", ""),
        "custom_data": source.get("custom_data") or {},
        "has_metadata_yaml": bag.metadata_yaml is not None,
        "damaged": bag.damaged,
        "recovered": any(s.recovery_record() is not None for _, s in bag.readable),
        "problems": list(bag.problems),
    }


def _time_text(ns: int | None) -> str:
    if ns is None:
        return "-"
    stamp = _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.UTC)
    sec, nsec = divmod(ns, 1_000_000_000)
    return f"{stamp:%Y-%m-%d %H:%M:%S}.{nsec:09d} UTC ({sec}.{nsec:09d})"


def format_info(info: Mapping[str, Any]) -> str:
    """Human-readable text of a :func:`bag_info` dict (like ``ros2 bag info``)."""
    lines = [
        f"Bag:               {info['path']}",
        "Files:             "
        + ", ".join(f"{f['path']} ({_size_text(f['size_bytes'])})" for f in info["files"]),
        f"Bag size:          {_size_text(info['size_bytes'])}",
        f"Storage id:        {info['storage_identifier']}"
        + ("" if info["has_metadata_yaml"] else " (no metadata.yaml)"),
        f"ROS distro:        {info['ros_distro'] or '-'}",
        "Duration:          "
        + ("-" if info["duration_ns"] is None else f"{info['duration_ns'] / 1e9:.9f} s"),
        f"Start:             {_time_text(info['start_ns'])}",
        f"End:               {_time_text(info['end_ns'])}",
        f"Messages:          {info['message_count']}",
        f"Compression:       {info['compression']} (MCAP chunks)",
    ]
    if info["recovered"]:
        lines.append("Recovered:         yes (rewritten by snake-bag recover)")
    width = max((len(t["name"]) for t in info["topics"]), default=0)
    type_width = max((len(t["type"]) for t in info["topics"]), default=0)
    for i, topic in enumerate(info["topics"]):
        label = "Topic information: " if i == 0 else " " * 19
        lines.append(
            f"{label}{topic['name']:<{width}} | {topic['type']:<{type_width}} | "
            f"{topic['message_count']} msgs | {topic['serialization_format']}"
        )
    if not info["topics"]:
        lines.append("Topic information: -")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Recovery
# ---------------------------------------------------------------------------------------------


@dataclass
class FileRecovery:
    """What :func:`recover_bag` did with one file."""

    path: Path
    action: str  # "kept" (intact) or "rewritten"
    message_count: int  # messages in the file now
    backup: Path | None = None  # the original, when rewritten
    original_size_bytes: int = 0
    problems: list[str] = field(default_factory=list)


@dataclass
class RecoveryReport:
    """Result of :func:`recover_bag`."""

    bag: Path
    files: list[FileRecovery]
    message_count: int
    topics: dict[str, int]
    start_ns: int | None
    end_ns: int | None
    metadata_yaml: Path | None  # written (None: a lone file, or nothing needed)
    metadata_backup: Path | None  # the metadata.yaml replaced, if any

    @property
    def changed(self) -> bool:
        """True if anything was written."""
        return self.metadata_yaml is not None or any(f.action != "kept" for f in self.files)

    def summary(self) -> str:
        """A few lines for people: what was rewritten, what is in the bag now."""
        lines = [f"Bag: {self.bag}"]
        for f in self.files:
            if f.action == "kept":
                lines.append(f"  {f.path.name}: intact, {f.message_count} messages")
            else:
                lines.append(
                    f"  {f.path.name}: rewritten, {f.message_count} messages recovered "
                    f"(original kept as {f.backup.name if f.backup else '-'})"
                )
                lines.extend(f"    problem: {p}" for p in f.problems)
        if self.metadata_yaml is not None:
            note = (
                f" (previous one kept as {self.metadata_backup.name})"
                if self.metadata_backup
                else ""
            )
            lines.append(f"  metadata.yaml written{note}")
        duration = "-" if self.start_ns is None else f"{(self.end_ns - self.start_ns) / 1e9:.3f} s"
        lines.append(f"  {self.message_count} messages, duration {duration}")
        for name, count in sorted(self.topics.items()):
            lines.append(f"    {name}: {count}")
        if not self.changed:
            lines.append("  nothing to do: the bag is intact")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()


def _backup_name(path: Path) -> Path:
    candidate = path.with_name(path.name + ".orig")
    k = 1
    while candidate.exists():
        candidate = path.with_name(f"{path.name}.orig{k}")
        k += 1
    return candidate


def _rewrite_file(bag: _Bag, index: int, scan: _Scan, target: Path, backup: Path) -> _FileStats:
    """Write the readable messages of ``scan`` (log-time order) as a complete MCAP file."""
    if "zstd" in scan.compressions and zstandard is not None:
        compression = "zstd"
    elif "lz4" in scan.compressions and lz4_frame is not None:
        compression = "lz4"
    elif not scan.compressions and zstandard is not None:
        compression = DEFAULT_COMPRESSION
    else:
        compression = "none"
    stats = _FileStats(target.name)
    with open(target, "wb") as stream:
        writer = Writer(stream, compression=_COMPRESSIONS[compression], enable_crcs=True)
        library = scan.header.library if scan.header is not None else "unknown writer"
        writer.start(profile=PROFILE, library=f"{library}; recovered by {_LIBRARY}")
        for record in scan.metadata:  # keep the rosbag2 (and any other) metadata records
            if record.name != _RECOVERY_RECORD:
                writer.add_metadata(record.name, dict(record.metadata))
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for _, message in _merged(bag, strict=False, only=index):
            new_id = channel_ids.get(message.channel_id)
            if new_id is None:
                channel = scan.channels[message.channel_id]
                schema_id = 0
                if channel.schema_id:
                    schema_id = schema_ids.get(channel.schema_id, 0)
                    schema = scan.schemas.get(channel.schema_id)
                    if schema_id == 0 and schema is not None:
                        schema_id = writer.register_schema(
                            schema.name, schema.encoding, schema.data
                        )
                        schema_ids[channel.schema_id] = schema_id
                new_id = writer.register_channel(
                    channel.topic, channel.message_encoding, schema_id, dict(channel.metadata)
                )
                channel_ids[message.channel_id] = new_id
            writer.add_message(
                new_id,
                message.log_time_ns,
                message.data,
                message.publish_time_ns,
                message.sequence,
            )
            stats.add(message.log_time_ns)
        writer.add_metadata(
            _RECOVERY_RECORD,
            {
                "original_file": backup.name,
                "original_size_bytes": str(scan.size),
                "readable_bytes": str(scan.good_bytes),
                "messages_recovered": str(stats.message_count),
                "damaged_chunks": str(scan.bad_chunks),
                "problems": "; ".join(scan.problems),
                "recovered_by": _LIBRARY,
            },
        )
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    return stats


def recover_bag(path: os.PathLike | str) -> RecoveryReport:
    """Make a killed, truncated or damaged bag readable by ROS tools again; nothing is deleted.

    Every file is scanned record by record. A file without summary (writer killed), cut off, or
    with damaged chunks is rewritten as a complete MCAP file holding every message that could
    be read (log-time order, same schemas, channels, QoS metadata and compression); the
    original is kept next to it as ``<file>.orig`` (``.orig1``, ... if that exists). Intact
    files are left alone. For a bag folder, ``metadata.yaml`` is then (re)written from the
    files when it was missing or anything was rewritten (a replaced one is kept as
    ``metadata.yaml.orig``). A lone ``.mcap`` file is recovered in place, without metadata.yaml.

    Rewritten files carry a metadata record ``snake_bag_recovery`` saying what was lost, so that
    :func:`bag_info` reports them as recovered.

    Raises:
        BagError: no such bag, or a file that is not a ROS 2 MCAP file (nothing is changed then).
    """
    bag = _open_bag(path, deep=True)
    if bag.errors:
        raise BagError(
            f"{bag.path}: cannot recover, not every file is a ROS 2 MCAP file: "
            + "; ".join(str(e) for e in bag.errors)
            + " (nothing was changed)",
            bag.path,
        )
    results: list[FileRecovery] = []
    file_stats: list[_FileStats] = []
    for index, scan in bag.readable:
        file = scan.path
        if scan.complete and not scan.problems:
            results.append(FileRecovery(file, "kept", scan.message_count, None, scan.size))
            file_stats.append(_FileStats(file.name, scan.start_ns, scan.end_ns, scan.message_count))
            continue
        backup = _backup_name(file)
        tmp = file.with_name(file.name + ".recovering")
        try:
            stats = _rewrite_file(bag, index, scan, tmp, backup)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        os.replace(file, backup)
        os.replace(tmp, file)
        results.append(
            FileRecovery(file, "rewritten", stats.message_count, backup, scan.size, scan.problems)
        )
        stats.path = file.name
        file_stats.append(stats)

    rewritten = any(r.action == "rewritten" for r in results)
    metadata_path = metadata_backup = None
    final = _open_bag(bag.folder if bag.folder is not None else bag.path)
    topics = _topic_table(final)
    if bag.folder is not None:
        listed = None
        if bag.metadata_yaml is not None:
            listed = [Path(str(p)).name for p in bag.metadata_yaml["relative_file_paths"]]
        if bag.metadata_yaml is None or rewritten or listed != [f.path for f in file_stats]:
            old = bag.metadata_yaml or {}
            rosbag2_meta: dict[str, Any] = {}
            for _, scan in final.readable:
                rosbag2_meta = scan.rosbag2_metadata() or rosbag2_meta
            source = old or rosbag2_meta
            custom = source.get("custom_data")
            info = _bag_metadata(
                topics,
                file_stats,
                ros_distro=str(source.get("ros_distro") or _default_ros_distro()),
                custom_data=(
                    {str(k): str(v) for k, v in custom.items()}
                    if isinstance(custom, Mapping)
                    else None
                ),
            )
            existing = bag.folder / "metadata.yaml"
            if existing.exists():
                metadata_backup = _backup_name(existing)
                os.replace(existing, metadata_backup)
            metadata_path = _write_metadata_yaml(bag.folder, info)
    with_messages = [f for f in file_stats if f.message_count]
    return RecoveryReport(
        bag=bag.path,
        files=results,
        message_count=sum(f.message_count for f in file_stats),
        topics={t.name: t.message_count for t in topics},
        start_ns=min((f.start_ns for f in with_messages), default=None),
        end_ns=max((f.end_ns for f in with_messages), default=None),
        metadata_yaml=metadata_path,
        metadata_backup=metadata_backup,
    )
