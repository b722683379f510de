"""Reading MCAP files that mcap's readers refuse: cut off, killed while writing, or damaged.

This is the one part of the bag library written by hand, because the library gives up on such
files where a recorder's bag must still be read up to its last flush. Measured with mcap 1.6.0
on a 9.9 kB file of 300 messages in 6 zstd chunks, cut at a third, a half, 10 and 60 bytes
before its end:

- ``SeekingReader.get_summary()`` raises (``EndOfFile``, or ``RecordLengthLimitExceeded`` on
  whatever bytes it takes for a footer), and so does ``iter_messages()`` before the first
  message: 0 messages of 122-300 readable ones;
- ``StreamReader.records`` yields the records up to the cut and then raises ``struct.error`` or
  ``EndOfFile``, and it trusts the record lengths it meets: a chunk record cut in the middle
  is read short without a word and fails later in decompression, and a damaged length is
  taken as is. It cannot say where the readable part ends, nor skip a damaged chunk.

So the data section is walked here record by record (opcode and length first, checked against
the file size), each record parsed with mcap's record classes and each chunk decompressed by
mcap (:func:`.mcap_file.chunk_messages`); everything up to the first record that is cut off or
damaged is kept, and a damaged chunk loses only its own messages.
"""

from __future__ import annotations

import io
import struct
from typing import IO, Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import Channel, Header, Message, Metadata, Schema

from snake_bag.errors import BagError
from snake_bag.mcap_file import (
    DAMAGE_ERRORS,
    MAGIC,
    PROFILE,
    Block,
    FileIndex,
    check_channel,
    chunk_messages,
    opcode_name,
    read_chunk,
)

__all__ = ["loose_messages", "scan_header", "scan_records"]

_MESSAGE_PREFIX = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


class _StrictStream(ReadDataStream):
    """A ReadDataStream whose reads past the end fail (the base class returns short data)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


def _parse(cls: Any, body: bytes) -> Any:
    """Parse a record body with the mcap record class ``cls``; ValueError if it does not fit."""
    try:
        return cls.read(_StrictStream(io.BytesIO(body)))
    except DAMAGE_ERRORS as err:
        detail = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
        raise ValueError(f"malformed {cls.__name__} record ({detail})") from None


def _read_at(f: IO[bytes], offset: int, size: int, file_size: int) -> bytes:
    if offset < 0 or size < 0 or offset + size > file_size:
        raise ValueError(f"{size} bytes at byte {offset} lie beyond the end ({file_size} bytes)")
    f.seek(offset)
    data = f.read(size)
    if len(data) != size:
        raise ValueError(f"file ends at byte {offset + len(data)}, expected {size} bytes there")
    return data


def scan_header(f: IO[bytes], index: FileIndex) -> int | None:
    """Check magic, header record and profile; the offset after the header (None: cut off).

    Raises:
        BagError: not an MCAP file, or not profile ``ros2``.
    """
    f.seek(0)
    head = f.read(len(MAGIC))
    if head != MAGIC:
        if MAGIC.startswith(head):
            index.problem(
                f"file is cut off after {len(head)} bytes" if head else "file is empty (0 bytes)"
            )
            return None
        raise BagError(
            f"{index.path}: not an MCAP file (starts with {head.hex(' ')}, expected the MCAP "
            f"magic {MAGIC.hex(' ')})",
            index.path,
        )
    prefix = f.read(9)
    if len(prefix) < 9:
        index.problem(f"file is cut off inside the header record (size {index.size} bytes)")
        return None
    opcode = prefix[0]
    (length,) = struct.unpack("<Q", prefix[1:])
    if opcode != Opcode.HEADER:
        raise BagError(
            f"{index.path}: not a valid MCAP file (first record is {opcode_name(opcode)}, "
            "expected a header)",
            index.path,
        )
    body = f.read(length) if length <= index.size else b""
    if len(body) < length:
        index.problem(f"file is cut off inside the header record (size {index.size} bytes)")
        return None
    try:
        index.header = _parse(Header, body)
    except ValueError as err:
        raise BagError(f"{index.path}: unreadable MCAP header ({err})", index.path) from None
    if index.header.profile != PROFILE:
        raise BagError(
            f"{index.path}: MCAP profile is {index.header.profile!r}, expected {PROFILE!r} "
            "(not a ROS 2 bag)",
            index.path,
        )
    return len(MAGIC) + 9 + length


def scan_records(f: IO[bytes], index: FileIndex, start: int) -> None:
    """Walk the data section from ``start`` record by record, keeping whatever is readable.

    Fills ``index`` (schemas, channels, metadata, blocks, counts, problems, ``complete`` when
    footer and closing magic are reached, ``good_bytes``).

    Raises:
        BagError: a channel is not CDR.
    """
    # One loop over every record: message records outside chunks (one per message) are read
    # here without a further call; the rarer records are read by the helpers below.
    index.deep = True
    size = index.size
    pos = start
    loose: Block | None = None
    in_summary = False
    while True:
        if pos + 9 > size:
            _note_cut_prefix(index, pos)
            break
        prefix = _read_at(f, pos, 9, size)
        opcode = prefix[0]
        (length,) = struct.unpack_from("<Q", prefix, 1)
        end = pos + 9 + length
        if end > size or opcode == 0 or (opcode > 0x0F and opcode < 0x80):
            _note_bad_record(index, pos, opcode, length)
            break
        if opcode != Opcode.MESSAGE and loose is not None:
            index.blocks.append(loose)
            loose = None
        if opcode == Opcode.FOOTER:
            _check_closing_magic(f, index, pos, end)
            break
        if not in_summary:
            try:
                if opcode == Opcode.MESSAGE:
                    body = _read_at(f, pos + 9, length, size)
                    if length < _MESSAGE_PREFIX.size:
                        raise ValueError(f"message record of {length} bytes")
                    channel_id, _, log_time, _ = _MESSAGE_PREFIX.unpack_from(body)
                    index.note_message(channel_id, log_time)
                    if loose is None:
                        loose = Block(pos, 0, log_time, log_time, False)
                    loose.length = end - loose.offset
                    loose.start_ns = min(loose.start_ns, log_time)
                    loose.end_ns = max(loose.end_ns, log_time)
                elif opcode == Opcode.CHUNK:
                    _scan_chunk(f, index, pos, length)
                elif opcode == Opcode.DATA_END:
                    in_summary = True
                elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA):
                    _scan_definition(index, opcode, _read_at(f, pos + 9, length, size))
            except ValueError as err:
                index.problem(f"unreadable {opcode_name(opcode)} record at byte {pos} ({err})")
                break
        pos = end
        index.good_bytes = pos
    if loose is not None:
        index.blocks.append(loose)


def _note_cut_prefix(index: FileIndex, pos: int) -> None:
    """Note why the walk ends at ``pos``: no room left for a record's opcode and length."""
    if pos == index.size:
        index.problem(
            f"file ends at byte {pos} without a footer: the writer did not close it "
            "(killed?); the records before are readable"
        )
    else:
        index.problem(
            f"file is cut off at byte {index.size} inside a record header at byte {pos}"
        )


def _note_bad_record(index: FileIndex, pos: int, opcode: int, length: int) -> None:
    """Note why the record at ``pos`` ends the walk: it is cut off, or its opcode is invalid."""
    if pos + 9 + length > index.size:
        index.problem(
            f"file is cut off at byte {index.size} inside a {opcode_name(opcode)} record that "
            f"starts at byte {pos} and needs {length} bytes (writer killed or file truncated)"
        )
    else:
        index.problem(f"invalid record opcode 0x{opcode:02x} at byte {pos} (damaged file)")


def _check_closing_magic(f: IO[bytes], index: FileIndex, pos: int, end: int) -> None:
    """After the footer at ``pos`` (ending at ``end``): complete if the closing magic follows."""
    size = index.size
    magic = _read_at(f, end, len(MAGIC), size) if end + len(MAGIC) <= size else b""
    if magic == MAGIC:
        index.complete = True
        index.good_bytes = end + len(MAGIC)
    else:
        index.problem(f"footer at byte {pos} is not followed by the closing magic")


def _scan_definition(index: FileIndex, opcode: int, body: bytes) -> None:
    """Add a schema, channel or metadata record (its body) to ``index``.

    Raises:
        ValueError: the record is malformed (BagError: a channel is not CDR).
    """
    if opcode == Opcode.SCHEMA:
        schema = _parse(Schema, body)
        index.schemas.setdefault(schema.id, schema)
    elif opcode == Opcode.CHANNEL:
        channel = _parse(Channel, body)
        check_channel(index, channel)
        index.channels.setdefault(channel.id, channel)
    else:
        index.metadata.append(_parse(Metadata, body))


def _scan_chunk(f: IO[bytes], index: FileIndex, pos: int, length: int) -> None:
    """Count the messages of the chunk record at ``pos`` and add its block to ``index``.

    A chunk whose content is damaged is counted in ``bad_chunks`` and noted; its messages are
    lost.

    Raises:
        ValueError: the chunk record itself is malformed.
    """
    chunk = read_chunk(_read_at(f, pos, 9 + length, index.size), pos)
    index.compressions.add(chunk.compression)
    try:
        times = [(m.channel_id, m.log_time) for m in chunk_messages(index, chunk)]
    except ValueError as err:
        index.bad_chunks += 1
        index.problem(f"chunk at byte {pos} is damaged ({err}); its messages are lost")
        return
    for channel_id, log_time in times:
        index.note_message(channel_id, log_time)
    if times:
        index.blocks.append(
            Block(pos, 9 + length, min(t for _, t in times), max(t for _, t in times), True)
        )


def loose_messages(run: bytes, offset: int) -> list[Message]:
    """The message records of a run of records outside chunks (as found by the scan).

    Raises:
        ValueError: a record of the run is cut off or malformed.
    """
    view = memoryview(run)
    pos, end = 0, len(run)
    out = []
    while pos < end:
        if pos + 9 > end:
            raise ValueError(f"record header cut off at byte {offset + pos}")
        opcode = view[pos]
        (length,) = struct.unpack_from("<Q", view, pos + 1)
        if pos + 9 + length > end:
            raise ValueError(
                f"{opcode_name(opcode)} record at byte {offset + pos} needs {length} bytes, "
                f"only {end - pos - 9} remain"
            )
        if opcode == Opcode.MESSAGE:
            body = bytes(view[pos + 9 : pos + 9 + length])
            try:
                out.append(Message.read(_StrictStream(io.BytesIO(body)), length))
            except DAMAGE_ERRORS as err:
                raise ValueError(
                    f"malformed message record at byte {offset + pos} ({err})"
                ) from None
        pos += 9 + length
    return out
