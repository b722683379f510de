"""The open chunk of an MCAP file, built for :class:`snake_bag.BagWriter`'s per-message path.

mcap's ``Writer.add_message`` builds a ``Message`` dataclass, passes it to
``ChunkBuilder.add_message``, whose ``RecordBuilder`` makes six ``struct.pack`` calls and two
seeks per record, and updates the statistics per message. Here a message is one
``struct.pack`` of its 31-byte record header (``<BQHIQQ``: opcode 0x05, record length, channel
id, sequence, log time, publish time) and two ``bytearray`` appends, and its message index
entry two ints appended to the channel's list (measured with mcap 1.6.0 on a loaded 2-core
machine, 131-byte messages into zstd chunks of 1 MiB, chunk writing included: 7.1 us per
message through ``add_message``, 0.8 us this way). Everything else stays mcap's:
:class:`ChunkBuilder` takes the place of the ``ChunkBuilder`` inside an mcap ``Writer``, which
still writes the file structure (header, schema and channel records into the chunk, chunk
records, compression, CRCs, message indexes, metadata, summary, footer) and calls
:meth:`ChunkBuilder.end` and :meth:`ChunkBuilder.reset` when it closes a chunk.

Byte for byte the same file as mcap's own chunk builder writes (test_bag_fast.py): the records
and indexes are packed in mcap's layout, the chunk's start and end log times are the minimum
and maximum over its messages, and the file's statistics (message count, counts per channel in
the order of each channel's first message, start and end log times), which mcap's
``add_message`` keeps per message, are added per chunk in :meth:`ChunkBuilder.reset`.

This reaches into private attributes of mcap's ``Writer`` (``_Writer__chunk_builder``,
``_Writer__statistics``, ``_Writer__finalize_chunk``), so it is pinned to mcap
:data:`PINNED_MCAP_VERSION`: :func:`install` raises :class:`FastPathUnavailable` for any other
version (or when those attributes are missing) and the writer falls back to mcap's
``add_message``.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

import mcap
from mcap._chunk_builder import ChunkBuilder as McapChunkBuilder
from mcap.data_stream import RecordBuilder
from mcap.writer import Writer

__all__ = [
    "PINNED_MCAP_VERSION",
    "ChunkBuilder",
    "FastPathUnavailable",
    "MessageIndexEntries",
    "install",
    "version_problem",
]

#: The mcap release whose Writer internals this module is written against.
PINNED_MCAP_VERSION = "1.6.0"

_OP_MESSAGE = 0x05
_OP_MESSAGE_INDEX = 0x07
#: Message record header: opcode, record length, channel id, sequence, log time, publish time.
MESSAGE_HEADER = struct.Struct("<BQHIQQ")
#: Bytes of a Message record besides its data (the record length counts 22 of them).
MESSAGE_OVERHEAD = MESSAGE_HEADER.size  # 31


class FastPathUnavailable(RuntimeError):
    """The installed mcap is not the one :class:`ChunkBuilder` is written against."""


def version_problem() -> str | None:
    """Why the chunk builder cannot be installed into this mcap's Writer; None if it can."""
    installed = getattr(mcap, "__version__", None)
    if installed != PINNED_MCAP_VERSION:
        return (
            f"mcap {installed} is installed; snake_bag's chunk builder is written against the "
            f"internals of mcap {PINNED_MCAP_VERSION}'s Writer"
        )
    if not callable(getattr(Writer, "_Writer__finalize_chunk", None)):
        return f"mcap {installed}'s Writer has no _Writer__finalize_chunk"
    return None


class MessageIndexEntries(list):
    """The message index of one channel in the open chunk: ``[log_time, offset, ...]``.

    ``write`` writes the MessageIndex record as mcap's ``MessageIndex.write`` does (opcode
    0x07, record length, channel id, entries length, then (log_time, offset) pairs).
    """

    __slots__ = ("channel_id",)

    def __init__(self, channel_id: int):
        super().__init__()
        self.channel_id = channel_id

    def write(self, stream: RecordBuilder) -> None:
        n = len(self)
        stream.write(
            struct.pack(f"<BQHI{n}Q", _OP_MESSAGE_INDEX, 6 + 8 * n, self.channel_id, 8 * n, *self)
        )


class ChunkBuilder:
    """The open chunk: its records (``buffer``) and per-channel message indexes.

    Messages are added by the caller directly (see :class:`snake_bag.BagWriter`): append
    ``log_time`` and ``len(buffer)`` to ``index_of(channel_id)``, then the packed
    :data:`MESSAGE_HEADER` and the data to ``buffer``, and count it in ``num_messages``. The
    rest of the interface is the one mcap's ``Writer`` uses of its chunk builder.

    Args:
        statistics: the Writer's ``Statistics`` record; :meth:`reset` adds each written chunk's
            messages to it.
    """

    __slots__ = (
        "buffer",
        "message_indices",
        "num_messages",
        "message_start_time",
        "message_end_time",
        "_statistics",
    )

    def __init__(self, statistics: Any):
        self.buffer = bytearray()
        self.message_indices: dict[int, MessageIndexEntries] = {}
        self.num_messages = 0
        self.message_start_time = 0
        self.message_end_time = 0
        self._statistics = statistics

    @property
    def count(self) -> int:
        """Bytes in the open chunk (uncompressed)."""
        return len(self.buffer)

    def index_of(self, channel_id: int) -> MessageIndexEntries:
        """The open chunk's index of ``channel_id`` (a new, empty one for its first message)."""
        entries = self.message_indices.get(channel_id)
        if entries is None:
            entries = self.message_indices[channel_id] = MessageIndexEntries(channel_id)
        return entries

    def add_schema(self, schema: Any) -> None:
        record = RecordBuilder()
        schema.write(record)
        self.buffer += record.end()

    def add_channel(self, channel: Any) -> None:
        record = RecordBuilder()
        channel.write(record)
        self.buffer += record.end()

    def add_message(self, message: Any) -> None:
        # mcap's Writer.add_message counts the message in the statistics itself, and reset()
        # counts it again: messages are added by the caller (class docstring) instead.
        raise TypeError("snake_bag's ChunkBuilder takes messages from BagWriter, not add_message")

    def end(self) -> bytes:
        """The chunk's records; sets its start and end log time. Called by the Writer."""
        start, end = None, 0
        for entries in self.message_indices.values():
            times = entries[0::2]
            low, high = min(times), max(times)
            if start is None or low < start:
                start = low
            if high > end:
                end = high
        self.message_start_time = 0 if start is None else start
        self.message_end_time = end
        data = bytes(self.buffer)
        self.buffer.clear()
        return data

    def reset(self) -> None:
        """After the Writer wrote the chunk: count its messages in the file's statistics."""
        stats = self._statistics
        counts = stats.channel_message_counts
        for channel_id, entries in self.message_indices.items():
            counts[channel_id] += len(entries) >> 1
        if self.num_messages:
            if stats.message_count == 0 or self.message_start_time < stats.message_start_time:
                stats.message_start_time = self.message_start_time
            if self.message_end_time > stats.message_end_time:
                stats.message_end_time = self.message_end_time
            stats.message_count += self.num_messages
        self.message_indices.clear()
        self.buffer.clear()
        self.num_messages = 0
        self.message_start_time = 0
        self.message_end_time = 0


def install(writer: Writer) -> tuple[ChunkBuilder, Callable[[], None]]:
    """Put a :class:`ChunkBuilder` in place of a new ``writer``'s own (before ``start``).

    Returns the builder and the writer's bound ``__finalize_chunk`` (writes the open chunk
    and its message indexes if it holds a message, then calls ``reset``).

    Raises:
        FastPathUnavailable: see :func:`version_problem`, or the writer is not a fresh chunking
            Writer.
    """
    problem = version_problem()
    if problem is not None:
        raise FastPathUnavailable(problem)
    state = vars(writer)
    old = state.get("_Writer__chunk_builder")
    stats = state.get("_Writer__statistics")
    if not isinstance(old, McapChunkBuilder) or old.count or old.num_messages:
        raise FastPathUnavailable("the mcap Writer is not a new chunking writer")
    if stats is None or not hasattr(stats, "channel_message_counts"):
        raise FastPathUnavailable("the mcap Writer has no statistics record")
    builder = ChunkBuilder(stats)
    state["_Writer__chunk_builder"] = builder
    return builder, writer._Writer__finalize_chunk  # type: ignore[attr-defined]
