"""Writing rosbag2 (Jazzy) MCAP bags from serialized CDR messages: :class:`BagWriter`.

No rclpy here: the writer takes serialized messages (``bytes`` as a raw subscription delivers
them); message definitions and type hashes come from the installed ``.msg`` files
(:mod:`snake_bag.msgdefs`). The MCAP file is written by mcap's ``Writer``, with the open chunk
built by :mod:`.chunk_builder` (the same bytes at a quarter of the cost per message); the
metadata (``metadata.yaml`` and the ``rosbag2`` metadata records) by :mod:`.metadata`.

Inside each MCAP file ``NAME_k.mcap`` (profile ``ros2``):

- one Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data the full
  definition text (the ``.msg`` then each nested definition once, see ``msgdefs``);
- one Channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` (the QoS
  list as YAML text, version 9 spelling, see :mod:`.qos`) and ``topic_type_hash``
  (``RIHS01_...``). A channel (and its schema) is registered with the first message of its
  topic in that file: mcap 1.6.0 leaves the schema and channel records of a channel without
  messages out of the data section, which validators reject;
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
rosbag2 tools refuse it; :func:`snake_bag.recover_bag` rewrites it.
"""

from __future__ import annotations

import io
import os
import threading
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, IndexType, Writer

from snake_bag import chunk_builder
from snake_bag.errors import BagError, BagWarning
from snake_bag.mcap_file import LIBRARY, PROFILE
from snake_bag.metadata import (
    INT64_MAX,
    FileStats,
    TopicInfo,
    bag_metadata,
    default_ros_distro,
    dump_yaml,
    write_metadata_yaml,
)
from snake_bag.msgdefs import (
    MsgDefinitionError,
    full_definition,
    normalize_type_name,
    type_description_hash,
)
from snake_bag.qos import qos_profiles_to_dicts

try:  # both come with the mcap package; checked again where used
    import zstandard
except ImportError:  # pragma: no cover - depends on the environment
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover - depends on the environment
    lz4_frame = None

__all__ = [
    "BagWriter",
    "COMPRESSIONS",
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_COMPRESSION",
    "DEFAULT_FLUSH_PERIOD_S",
    "compression_available",
]

#: Chunk compression of new bags, chosen by measurement (2-core machine, 10 s of suite-like
#: traffic: 9100 messages on 10 topics, mean 160 B, chunk closed every 0.2 s): zstd (level 3)
#: wrote 166 k msg/s and a file of 0.44x the payload, lz4 181 k msg/s and 0.58x, none 192 k
#: msg/s and 1.35x (record and index overhead). Every variant is ~100x faster than a Python
#: subscriber can deliver messages, so the smallest file wins.
DEFAULT_COMPRESSION = "zstd"
#: Largest uncompressed chunk [bytes]; with the default flush period chunks are usually smaller.
DEFAULT_CHUNK_SIZE = 1024 * 1024
#: Period of the automatic flush [s] (docs/bags.md, "Facts the design rests on": with SIGKILL,
#: 1 s lost 11-49 messages, 0.2 s lost 5).
DEFAULT_FLUSH_PERIOD_S = 0.2
#: Chunk compressions by name (mcap's CompressionType).
COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


def compression_available(name: str) -> bool:
    """True if chunk compression ``name`` (a key of :data:`COMPRESSIONS`) can be written here."""
    if name == "zstd":
        return zstandard is not None
    if name == "lz4":
        return lz4_frame is not None
    return name in COMPRESSIONS


_pack_message_header = chunk_builder.MESSAGE_HEADER.pack
_FAST_PATH_PROBLEM: list[str] = []  # why the chunk builder cannot be used (warned once)


def _fast_path_available() -> bool:
    """True if :mod:`.chunk_builder` fits the installed mcap; warns once per process if not."""
    if _FAST_PATH_PROBLEM:
        return False
    problem = chunk_builder.version_problem()
    if problem is None:
        return True
    _FAST_PATH_PROBLEM.append(problem)
    warnings.warn(
        f"snake_bag writes messages through mcap's Writer.add_message (about 4x the cost "
        f"per message): {problem}",
        BagWarning,
        stacklevel=3,
    )
    return False


def _message(
    topic: str, cdr_bytes: Any, log_time_ns: Any, publish_time_ns: Any
) -> tuple[bytes, int]:
    """A message's ``(cdr_bytes, publish_time_ns)`` as written: the common case (bytes, int
    times in range) in one test; anything else (bytearray, int subclasses, errors) through
    :func:`_checked`'s full checks and messages."""
    if (
        type(cdr_bytes) is not bytes
        or len(cdr_bytes) < 4
        or type(log_time_ns) is not int
        or not 0 <= log_time_ns <= INT64_MAX
        or (
            publish_time_ns is not None
            and (type(publish_time_ns) is not int or not 0 <= publish_time_ns <= INT64_MAX)
        )
    ):
        return _checked(topic, cdr_bytes, log_time_ns, publish_time_ns)
    return cdr_bytes, log_time_ns if publish_time_ns is None else publish_time_ns


def _checked(
    topic: str, cdr_bytes: Any, log_time_ns: Any, publish_time_ns: Any
) -> tuple[bytes, int]:
    """The message data and publish time of :meth:`BagWriter.write`'s arguments, checked."""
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
    if not 0 <= log_time_ns <= INT64_MAX or not 0 <= publish_time_ns <= INT64_MAX:
        raise BagError(
            f"topic {topic}: times ({log_time_ns}, {publish_time_ns}) must be in [0, 2^63-1] ns"
        )
    return cdr_bytes, publish_time_ns


def _check_custom_data(values: Mapping[str, str]) -> None:
    bad = {k: v for k, v in values.items() if not isinstance(k, str) or not isinstance(v, str)}
    if bad:
        raise BagError(f"custom_data keys and values must be str, got {bad!r}")


@dataclass
class _Topic:
    name: str
    type: str
    qos: list[dict[str, Any]]
    qos_yaml: str
    type_hash: str
    definition: str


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

    Messages go into the open chunk through :mod:`.chunk_builder` (the same bytes as mcap's
    ``Writer.add_message`` at about a quarter of the cost: 1.7 us instead of 7 us per message
    of 12-372 B, bench/bench_bag.py ``--period``); with an mcap other than the one it is pinned
    to, through ``Writer.add_message`` (a :class:`BagWarning` says so, once per process).
    :meth:`write_many` takes the lock once for several messages.

    Raises:
        BagError: bad arguments, or the folder exists and is not empty.
    """

    #: False: every message through mcap's ``Writer.add_message`` (the reference the
    #: chunk builder's files are compared with, test_bag_fast.py).
    _fast_path = True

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
        if compression not in COMPRESSIONS:
            raise BagError(
                f"compression={compression!r} is not one of {sorted(COMPRESSIONS)}", self._folder
            )
        if not compression_available(compression):
            package = "zstandard" if compression == "zstd" else compression
            raise BagError(
                f"compression={compression!r} needs the {package!r} package", self._folder
            )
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
            _check_custom_data(custom_data)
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
        self._ros_distro = ros_distro if ros_distro is not None else default_ros_distro()

        self._lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._files: list[FileStats] = []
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
        self._may_split = split_size_bytes is not None or self._split_duration_ns is not None
        self._fast = self._fast_path and _fast_path_available()
        if not self._fast:
            self._add = self._add_plain
        self._chunk: chunk_builder.ChunkBuilder | None = None  # the open chunk (fast path)
        self._finalize_chunk: Any = None  # the Writer's own: writes the open chunk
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
        qos_yaml = dump_yaml(qos)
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
        cdr_bytes, publish_time_ns = _message(topic, cdr_bytes, log_time_ns, publish_time_ns)
        with self._lock:
            self._add(topic, cdr_bytes, log_time_ns, publish_time_ns)

    def write_many(
        self, items: Iterable[tuple[str, bytes | bytearray | memoryview, int, int | None]]
    ) -> None:
        """Append serialized messages: ``(topic, cdr_bytes, log_time_ns, publish_time_ns)`` each.

        The same as :meth:`write` for each item in order (the same checks; a bad item raises
        after the items before it are written), with the lock taken once: ``items`` is
        iterated with the lock held, so it must not call this writer.

        Raises:
            BagError: as :meth:`write`, or an item is not a 4-tuple.
        """
        with self._lock:
            add = self._add
            for item in items:
                try:
                    topic, cdr_bytes, log_time_ns, publish_time_ns = item
                except (TypeError, ValueError):
                    raise BagError(
                        f"write_many: item {item!r:.80} is not "
                        "(topic, cdr_bytes, log_time_ns, publish_time_ns)"
                    ) from None
                cdr_bytes, publish_time_ns = _message(topic, cdr_bytes, log_time_ns,
                                                      publish_time_ns)
                add(topic, cdr_bytes, log_time_ns, publish_time_ns)

    def _add(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append a checked message to the open chunk (:mod:`.chunk_builder`); lock held.

        Without the chunk builder the instance's ``_add`` is :meth:`_add_plain`.
        """
        if self._closed or self._thread_error is not None or self._chunk is None:
            self._check_open()
            if self._chunk is None:  # a split failed to open the next file
                raise BagError(f"bag {self._folder} has no open file", self._folder)
        channel_id = self._channel_ids.get(topic)
        if channel_id is None and topic not in self._topics:
            raise BagError(f"topic {topic} was not added; call add_topic() first")
        if self._may_split and self._should_split(log_time_ns):
            self._split()
            channel_id = None
        grew = False
        if channel_id is None:
            channel_id = self._register(self._topics[topic])
            # Registering can close a chunk that is over the size with the new records.
            grew = self._stream.tell() != self._written  # type: ignore[union-attr]
        chunk = self._chunk
        buffer = chunk.buffer
        entries = chunk.message_indices.get(channel_id)
        if entries is None:
            entries = chunk.index_of(channel_id)
        entries.append(log_time_ns)
        entries.append(len(buffer))
        buffer += _pack_message_header(
            0x05, 22 + len(data), channel_id, 0, log_time_ns, publish_time_ns
        )
        buffer += data
        chunk.num_messages += 1
        stats = self._file
        if log_time_ns < stats.start_ns:
            stats.start_ns = log_time_ns
        if log_time_ns > stats.end_ns:
            stats.end_ns = log_time_ns
        stats.message_count += 1
        counts = stats.topic_counts
        counts[topic] = counts.get(topic, 0) + 1
        self._dirty = True
        # Track what is still in the open chunk, for the split-by-size estimate (as below).
        if len(buffer) > self._chunk_size:  # mcap's rule for closing a chunk by size
            self._finalize_chunk()
            self._note_growth(self._stream.tell())  # type: ignore[union-attr]
        elif grew:
            self._note_growth(self._stream.tell())  # type: ignore[union-attr]
        else:
            self._pending_bytes += len(data) + 31 + 16  # record + index entry

    def _add_plain(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append a checked message through mcap's ``Writer.add_message``; lock held."""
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
        writer.add_message(channel_id, log_time_ns, data, publish_time_ns, 0)
        self._files[-1].add(log_time_ns, topic)
        self._dirty = True
        # Track what is still in the open chunk, for the split-by-size estimate.
        written = self._stream.tell()
        if written != self._written:  # the writer closed a chunk by size
            self._note_growth(written)
        else:
            self._pending_bytes += len(data) + 31 + 16  # record + index entry

    def update_custom_data(self, values: Mapping[str, str]) -> None:
        """Add (or replace) ``custom_data`` pairs; they are written when the bag is closed.

        The record written when a file is opened keeps the pairs known then; the closing
        record of the current file and metadata.yaml get all of them (a writer that is killed
        before :meth:`close` loses the update).

        Raises:
            BagError: a key or value is not a str, or the writer is closed.
        """
        _check_custom_data(values)
        with self._lock:
            self._check_open()
            self._custom_data = {**(self._custom_data or {}), **values} or None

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
            write_metadata_yaml(self._folder, self._metadata())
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
            TopicInfo(
                t.name,
                t.type,
                t.qos,
                t.type_hash,
                sum(f.topic_counts.get(t.name, 0) for f in files),
            )
            for t in self._topics.values()
        ]
        return bag_metadata(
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
            compression=COMPRESSIONS[self._compression],
            index_types=IndexType.ALL,
            repeat_channels=True,
            repeat_schemas=True,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
        )
        if self._fast:
            self._chunk, self._finalize_chunk = chunk_builder.install(self._writer)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._file = FileStats(rel)
        self._files.append(self._file)
        self._schema_ids = {}
        self._channel_ids = {}
        # rosbag2 writes its metadata into every file when it opens it (and again on close).
        opening = dump_yaml(self._metadata(this_file_only=True))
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
            closing = dump_yaml(self._metadata(this_file_only=True))
            writer.add_metadata("rosbag2", {"serialized_metadata": closing})
            writer.finish()
            stream.flush()
            if self._fsync:
                os.fsync(stream.fileno())
        finally:
            stream.close()
            self._writer = None
            self._stream = None
            self._chunk = None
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
