"""Reading rosbag2 (Jazzy) MCAP bags: :func:`read_bag` and the bag (folder) model under it.

A bag is a folder ``NAME/`` with ``NAME_0.mcap`` (``NAME_1.mcap``, ... after a split) and
``metadata.yaml``, or a lone ``.mcap`` file. Reading needs neither metadata.yaml nor a summary:
each file is indexed from its summary through mcap's reader when it is intact
(:func:`.mcap_file.index_from_summary`) and otherwise scanned record by record
(:mod:`.scan`), keeping everything up to the first record that is cut off or damaged. The
messages of all files are then merged in log-time order, chunk by chunk.
"""

from __future__ import annotations

import heapq
import os
import re
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, NamedTuple

from mcap.records import Message

from snake_bag.errors import BagError, BagWarning
from snake_bag.mcap_file import Block, FileIndex, chunk_messages, index_from_summary, read_chunk
from snake_bag.metadata import TopicInfo, load_metadata_yaml
from snake_bag.qos import qos_profiles_to_dicts
from snake_bag.scan import loose_messages, scan_header, scan_records

__all__ = [
    "Bag",
    "BagMessage",
    "index_file",
    "merged_messages",
    "open_bag",
    "read_bag",
    "topic_table",
]


class BagMessage(NamedTuple):
    """One message of a bag: serialized CDR bytes and the two times [ns]."""

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


def index_file(path: Path, *, deep: bool = False) -> FileIndex:
    """Read the structure of one MCAP file (summary if usable, else record by record).

    ``deep``: scan the records even when the summary is usable (recovery does).

    Raises:
        BagError: not an MCAP file, not profile ros2, a non-CDR channel, or unreadable (OS).
    """
    try:
        size = path.stat().st_size
        f = open(path, "rb")  # closed below
    except OSError as err:
        raise BagError(f"{path}: cannot open ({err.strerror or err})", path) from None
    index = FileIndex(path=path, size=size)
    with f:
        start = scan_header(f, index)
        if start is None:
            return index
        index.good_bytes = start
        if not deep and index_from_summary(f, index):
            return index
        scan_records(f, index, start)
    for channel_id in index.counts:
        if channel_id not in index.channels:
            index.problem(f"messages of channel {channel_id}, which has no channel record")
    return index


def block_messages(f: IO[bytes], index: FileIndex, block: Block) -> list[Message]:
    """The messages of a block, in record order; ValueError if the block is damaged."""
    f.seek(block.offset)
    raw = f.read(block.length)
    if len(raw) != block.length:
        raise ValueError(
            f"file ends at byte {block.offset + len(raw)}, the block needs {block.length} bytes"
        )
    if block.chunk:
        return chunk_messages(index, read_chunk(raw, block.offset))
    return loose_messages(raw, block.offset)


_SPLIT_RE = re.compile(r"^(.*)_(\d+)$")


def _file_order(path: Path) -> tuple[str, int, str]:
    match = _SPLIT_RE.match(path.stem)
    if match:
        return match.group(1), int(match.group(2)), path.name
    return path.stem, -1, path.name


@dataclass
class Bag:
    """A bag as found on disk: its files, their indexes, metadata.yaml and the problems met."""

    path: Path  # as given
    folder: Path | None  # the bag folder (None for a lone file)
    files: list[Path]
    indexes: list[FileIndex | None]  # None: unreadable (see problems)
    metadata_yaml: dict[str, Any] | None
    problems: list[str]
    errors: list[BagError]

    @property
    def readable(self) -> list[tuple[int, FileIndex]]:
        """(position in ``files``, index) of the files that could be read."""
        return [(i, s) for i, s in enumerate(self.indexes) if s is not None]

    @property
    def damaged(self) -> bool:
        """True if a file is unreadable, incomplete or damaged, or metadata.yaml is off."""
        return bool(self.problems) or any(s is None or not s.complete for s in self.indexes)


def open_bag(path: os.PathLike | str, *, deep: bool = False) -> Bag:
    """Find the files of a bag (folder or lone .mcap file) and index them (:func:`index_file`).

    Raises:
        BagError: nothing there, no MCAP file, or no readable file at all (the first file's
            error), or a lone file that is not a ROS 2 MCAP file.
    """
    given = Path(path)
    problems: list[str] = []
    info: dict[str, Any] | None = None
    if given.is_dir():
        folder: Path | None = given
        info = load_metadata_yaml(given, problems)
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
    indexes: list[FileIndex | None] = []
    errors: list[BagError] = []
    for file in files:
        try:
            index = index_file(file, deep=deep)
        except BagError as err:
            if len(files) == 1:
                raise
            errors.append(err)
            problems.append(str(err))
            indexes.append(None)
            continue
        problems.extend(index.problems)
        indexes.append(index)
    if all(i is None for i in indexes):
        raise errors[0]
    return Bag(given, folder, files, indexes, info, problems, errors)


def merged_messages(
    bag: Bag, *, strict: bool, only: int | None = None
) -> Iterator[tuple[FileIndex, Message]]:
    """Messages of the readable files in log-time order (ties: file order, then record order).

    ``only``: the messages of that file (position in ``bag.files``) alone. A damaged block is
    skipped with a BagWarning, or raises BagError when ``strict``.

    Blocks (chunks) are visited in the order of their first log time; a message is released
    once no block still to be read can hold an earlier one, so memory stays at about one chunk
    (chunks written in time order never overlap).
    """
    handles: dict[int, IO[bytes]] = {}
    blocks: list[tuple[int, int, int, Block]] = []
    for index, scan in bag.readable:
        if only is None or index == only:
            blocks.extend((b.start_ns, index, b.offset, b) for b in scan.blocks)
    blocks.sort(key=lambda item: item[:3])
    heap: list[tuple[int, int, int, int, FileIndex, Message]] = []
    try:
        for start_ns, index, offset, block in blocks:
            while heap and heap[0][0] < start_ns:
                item = heapq.heappop(heap)
                yield item[4], item[5]
            scan = bag.indexes[index]
            assert scan is not None
            f = handles.get(index)
            if f is None:
                f = handles[index] = open(scan.path, "rb")  # closed below
            try:
                items = block_messages(f, scan, block)
            except ValueError as err:
                text = f"{scan.path.name}: block at byte {offset} is damaged ({err}); skipped"
                if strict:
                    raise BagError(text, scan.path) from None
                warnings.warn(text, BagWarning, stacklevel=3)
                continue
            for seq, message in enumerate(items):
                if message.channel_id in scan.channels:  # otherwise reported by the scan
                    heapq.heappush(heap, (message.log_time, index, offset, seq, scan, message))
        while heap:
            item = heapq.heappop(heap)
            yield item[4], item[5]
    finally:
        for f in handles.values():
            f.close()


def _bag_messages(bag: Bag, *, strict: bool, topics: set[str] | None) -> Iterator[BagMessage]:
    for scan, message in merged_messages(bag, strict=strict):
        topic, type_name = scan.topic_type(message.channel_id) or ("", "")
        if topics is None or topic in topics:
            yield BagMessage(topic, type_name, message.data, message.log_time, message.publish_time)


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
    bag = open_bag(path)
    if bag.problems:
        if strict:
            raise BagError(f"{bag.path}: " + "; ".join(bag.problems), bag.path)
        for text in bag.problems:
            warnings.warn(text, BagWarning, stacklevel=2)
    wanted = None if topics is None else set(topics)
    return _bag_messages(bag, strict=strict, topics=wanted)


def topic_table(bag: Bag) -> list[TopicInfo]:
    """Topics of the bag with message counts summed over the readable files.

    Type, QoS and hash come from the first file's channel; topics that metadata.yaml lists but
    no file has a channel for (declared, never received) are kept with count 0.
    """
    table: dict[str, TopicInfo] = {}
    from_yaml: dict[str, TopicInfo] = {}
    for entry in (bag.metadata_yaml or {}).get("topics_with_message_count", []) or []:
        try:
            meta = entry["topic_metadata"]
            from_yaml[str(meta["name"])] = TopicInfo(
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
                info = table[channel.topic] = TopicInfo(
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
