"""One MCAP file of a bag: what it holds (:class:`FileIndex`), read through mcap's readers.

A file the writer closed has a summary section (schemas, channels, statistics, chunk and
metadata indexes). :func:`index_from_summary` takes all of it from ``mcap.reader.SeekingReader``
(``get_summary``, ``iter_metadata``), and :func:`chunk_messages` reads a chunk with mcap's
record classes and ``breakup_chunk`` (decompression, CRC check, record parsing). What is
written by hand here is only the check that the library may be trusted with a file: closing
magic and footer in place and the summary CRC right, because ``get_summary`` reads whatever
lies at the end of a file that was cut off (see :mod:`.scan`), and the guard that keeps one
damaged chunk from ending the reading of a file: ``SeekingReader.iter_messages`` stops at the
first chunk that fails (measured with mcap 1.6.0 on a file whose third of six chunks had 8
bytes flipped: 43 messages, then ``CRCValidationError``; without CRC validation a ``KeyError``
on a garbage channel id), so messages are read chunk by chunk and a damaged chunk loses only
its own messages.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as dist_version
from pathlib import Path
from typing import IO, Any

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import LIBRARY_IDENTIFIER

from snake_bag.errors import BagError
from snake_bag.metadata import INT64_MAX

try:  # comes with the mcap package
    from zstandard import ZstdError
except ImportError:  # pragma: no cover - depends on the environment
    ZstdError = McapError

__all__ = [
    "DAMAGE_ERRORS",
    "LIBRARY",
    "MAGIC",
    "PROFILE",
    "RECOVERY_RECORD",
    "Block",
    "FileIndex",
    "check_channel",
    "chunk_messages",
    "index_from_summary",
    "read_chunk",
    "opcode_name",
]

#: MCAP profile of ROS 2 bags.
PROFILE = "ros2"
#: The magic bytes at both ends of an MCAP file.
MAGIC = b"\x89MCAP0\r\n"
#: Name of the metadata record :func:`snake_bag.recover_bag` adds to a rewritten file.
RECOVERY_RECORD = "snake_bag_recovery"
#: Exceptions that mcap's record parsing and chunk decompression raise on damaged bytes.
DAMAGE_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    ValueError,  # CRCValidationError, UnicodeDecodeError
    struct.error,
    RuntimeError,  # lz4
    ZstdError,
)
_FOOTER_SIZE = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc
_MAX_CHUNK_BYTES = 1 << 32

try:
    _VERSION = dist_version("snake_bag")
except PackageNotFoundError:  # not installed (run from the source tree)
    _VERSION = "0.1.0"
#: The MCAP header's library field of files written here.
LIBRARY = f"snake_bag/{_VERSION}; {LIBRARY_IDENTIFIER}"

_OPCODE_NAMES = {int(v): k.lower() for k, v in vars(Opcode).items() if isinstance(v, int)}


def opcode_name(opcode: int) -> str:
    """Lower-case name of an MCAP record opcode (``chunk``, ``message``, ...)."""
    return _OPCODE_NAMES.get(opcode, f"opcode 0x{opcode:02x}")


@dataclass
class Block:
    """A chunk, or a run of messages outside chunks, in one file."""

    offset: int  # of the chunk record, or of the first loose message record
    length: int  # bytes of the chunk record (with its 9-byte prefix), or of the whole run
    start_ns: int
    end_ns: int
    chunk: bool


@dataclass
class FileIndex:
    """What could be read of one MCAP file: records, message blocks, counts and problems."""

    path: Path
    size: int
    header: Header | None = None
    complete: bool = False  # footer and closing magic present (the writer closed the file)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    blocks: list[Block] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)  # messages per channel id
    start_ns: int = INT64_MAX
    end_ns: int = 0
    compressions: set[str] = field(default_factory=set)
    problems: list[str] = field(default_factory=list)
    bad_chunks: int = 0
    deep: bool = False  # records scanned one by one (summary not used)
    good_bytes: int = 0  # the readable part ends here

    @property
    def message_count(self) -> int:
        """Messages counted in the readable part."""
        return sum(self.counts.values())

    def problem(self, text: str) -> None:
        """Note a problem (prefixed with the file name)."""
        self.problems.append(f"{self.path.name}: {text}")

    def note_message(self, channel_id: int, log_time_ns: int) -> None:
        """Count one message of ``channel_id`` logged at ``log_time_ns`` [ns]."""
        self.counts[channel_id] = self.counts.get(channel_id, 0) + 1
        self.start_ns = min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)

    def topic_type(self, channel_id: int) -> tuple[str, str] | None:
        """(topic, schema name) of a channel; None if the channel is unknown."""
        channel = self.channels.get(channel_id)
        if channel is None:
            return None
        schema = self.schemas.get(channel.schema_id)
        return channel.topic, (schema.name if schema is not None else "")

    def recovery_record(self) -> dict[str, str] | None:
        """The last ``snake_bag_recovery`` metadata record, if the file was recovered."""
        for record in reversed(self.metadata):
            if record.name == RECOVERY_RECORD:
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


def check_channel(index: FileIndex, channel: Channel) -> None:
    """Raise BagError if ``channel`` is not a CDR channel (the file is not a ROS 2 bag)."""
    if channel.message_encoding != "cdr":
        raise BagError(
            f"{index.path}: channel {channel.topic!r} has message encoding "
            f"{channel.message_encoding!r}, not 'cdr' (not a ROS 2 bag)",
            index.path,
        )


def _footer(f: IO[bytes], index: FileIndex) -> tuple[Footer, bytes] | None:
    """The footer record and its first 25 bytes (what its CRC covers), if the file ends well."""
    if index.size < 2 * len(MAGIC) + _FOOTER_SIZE:
        return None
    f.seek(index.size - len(MAGIC) - _FOOTER_SIZE)
    tail = f.read(_FOOTER_SIZE + len(MAGIC))
    if (
        tail[-len(MAGIC) :] != MAGIC
        or tail[0] != Opcode.FOOTER
        or struct.unpack_from("<Q", tail, 1)[0] != 20
    ):
        return None
    return Footer.read(ReadDataStream(io.BytesIO(tail[9:_FOOTER_SIZE]))), tail[:25]


def index_from_summary(f: IO[bytes], index: FileIndex) -> bool:
    """Fill ``index`` from the file's summary section (mcap's SeekingReader).

    False (``index`` left as it was, a problem noted if the summary exists but is damaged) if
    the file does not end with footer and magic, has no summary, the summary CRC is wrong,
    or the summary lacks statistics or a chunk index per chunk (messages outside chunks):
    then the records must be scanned (:func:`snake_bag.scan.scan_records`).

    Raises:
        BagError: a channel is not CDR.
    """
    found = _footer(f, index)
    if found is None:
        return False
    footer, crc_prefix = found
    footer_at = index.size - len(MAGIC) - _FOOTER_SIZE
    if footer.summary_start == 0 or not len(MAGIC) < footer.summary_start <= footer_at:
        return False
    if footer.summary_crc:
        f.seek(footer.summary_start)
        summary_bytes = f.read(footer_at - footer.summary_start)
        if zlib.crc32(crc_prefix, zlib.crc32(summary_bytes)) != footer.summary_crc:
            index.problem("summary section CRC mismatch; scanning the records instead")
            return False
    f.seek(0)
    try:
        reader = SeekingReader(f, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            return False
        statistics = summary.statistics
        if statistics.chunk_count != len(summary.chunk_indexes) or (
            statistics.message_count and not summary.chunk_indexes
        ):
            return False  # messages outside chunks, or no index: scan the records
        chunk_indexes = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        for chunk_index in chunk_indexes:
            if chunk_index.chunk_start_offset + chunk_index.chunk_length > footer.summary_start:
                raise ValueError(f"chunk index points past the data section: {chunk_index}")
        metadata = list(reader.iter_metadata())
    except DAMAGE_ERRORS as err:
        index.problem(
            f"unusable summary section ({type(err).__name__}: {err}); scanning the records instead"
        )
        return False
    for channel in summary.channels.values():
        check_channel(index, channel)
    index.schemas.update(summary.schemas)
    index.channels.update(summary.channels)
    index.metadata.extend(metadata)
    for chunk_index in chunk_indexes:
        index.blocks.append(
            Block(
                chunk_index.chunk_start_offset,
                chunk_index.chunk_length,
                chunk_index.message_start_time,
                chunk_index.message_end_time,
                True,
            )
        )
        index.compressions.add(chunk_index.compression)
    index.counts = {cid: n for cid, n in statistics.channel_message_counts.items() if n}
    if statistics.message_count:
        index.start_ns = statistics.message_start_time
        index.end_ns = statistics.message_end_time
    index.complete = True
    index.good_bytes = index.size
    return True


def read_chunk(chunk_record: bytes, offset: int) -> Chunk:
    """Parse a chunk record (opcode, length and body) with mcap's ``Chunk`` record class.

    Raises:
        ValueError: not a chunk record, or a malformed one.
    """
    if len(chunk_record) < 9 or chunk_record[0] != Opcode.CHUNK:
        raise ValueError(f"no chunk record at byte {offset}")
    try:
        return Chunk.read(ReadDataStream(io.BytesIO(chunk_record[9:])))
    except DAMAGE_ERRORS as err:
        raise ValueError(f"malformed chunk record ({type(err).__name__}: {err})") from None


def chunk_messages(index: FileIndex, chunk: Chunk) -> list[Message]:
    """The messages of one chunk, in record order.

    Schemas and channels inside the chunk are added to ``index`` (first one of an id wins).
    Decompression, CRC check and parsing are mcap's (``breakup_chunk``).

    Raises:
        ValueError: the chunk is damaged (nothing of it should be used then).
        BagError: a channel in it is not CDR.
    """
    if chunk.uncompressed_size > _MAX_CHUNK_BYTES:
        raise ValueError(f"chunk claims {chunk.uncompressed_size} bytes uncompressed")
    try:
        records = breakup_chunk(chunk, validate_crc=True)
    except DAMAGE_ERRORS as err:
        detail = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
        raise ValueError(detail) from None
    messages = []
    for record in records:
        if isinstance(record, Message):
            messages.append(record)
        elif isinstance(record, Schema):
            index.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            check_channel(index, record)
            index.channels.setdefault(record.id, record)
    return messages
