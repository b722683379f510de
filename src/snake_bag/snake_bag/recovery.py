"""Recovery of killed, truncated or damaged bags: :func:`recover_bag`.

Every file is scanned record by record (:mod:`.scan`: the hand-written tolerance, since mcap's
readers give up on such files); a file that is not intact is rewritten with mcap's ``Writer``
from every message that could be read, the original kept beside it; metadata.yaml is then
written again (:mod:`.metadata`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.writer import Writer

from snake_bag.errors import BagError
from snake_bag.mcap_file import LIBRARY, PROFILE, RECOVERY_RECORD, FileIndex
from snake_bag.metadata import FileStats, bag_metadata, default_ros_distro, write_metadata_yaml
from snake_bag.reader import Bag, merged_messages, open_bag, topic_table
from snake_bag.writer import COMPRESSIONS, DEFAULT_COMPRESSION, compression_available

__all__ = ["FileRecovery", "RecoveryReport", "recover_bag"]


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


def _rewrite_file(bag: Bag, index: int, scan: FileIndex, target: Path, backup: Path) -> FileStats:
    """Write the readable messages of ``scan`` (log-time order) as a complete MCAP file."""
    if "zstd" in scan.compressions and compression_available("zstd"):
        compression = "zstd"
    elif "lz4" in scan.compressions and compression_available("lz4"):
        compression = "lz4"
    elif not scan.compressions and compression_available(DEFAULT_COMPRESSION):
        compression = DEFAULT_COMPRESSION
    else:
        compression = "none"
    stats = FileStats(target.name)
    with open(target, "wb") as stream:
        writer = Writer(stream, compression=COMPRESSIONS[compression], enable_crcs=True)
        library = scan.header.library if scan.header is not None else "unknown writer"
        writer.start(profile=PROFILE, library=f"{library}; recovered by {LIBRARY}")
        for record in scan.metadata:  # keep the rosbag2 (and any other) metadata records
            if record.name != RECOVERY_RECORD:
                writer.add_metadata(record.name, dict(record.metadata))
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for _, message in merged_messages(bag, strict=False, only=index):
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
                message.log_time,
                message.data,
                message.publish_time,
                message.sequence,
            )
            stats.add(message.log_time)
        writer.add_metadata(
            RECOVERY_RECORD,
            {
                "original_file": backup.name,
                "original_size_bytes": str(scan.size),
                "readable_bytes": str(scan.good_bytes),
                "messages_recovered": str(stats.message_count),
                "damaged_chunks": str(scan.bad_chunks),
                "problems": "; ".join(scan.problems),
                "recovered_by": LIBRARY,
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
    bag = open_bag(path, deep=True)
    if bag.errors:
        raise BagError(
            f"{bag.path}: cannot recover, not every file is a ROS 2 MCAP file: "
            + "; ".join(str(e) for e in bag.errors)
            + " (nothing was changed)",
            bag.path,
        )
    results: list[FileRecovery] = []
    file_stats: list[FileStats] = []
    for index, scan in bag.readable:
        file = scan.path
        if scan.complete and not scan.problems:
            results.append(FileRecovery(file, "kept", scan.message_count, None, scan.size))
            file_stats.append(FileStats(file.name, scan.start_ns, scan.end_ns, scan.message_count))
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
    final = open_bag(bag.folder if bag.folder is not None else bag.path)
    topics = topic_table(final)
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
            info = bag_metadata(
                topics,
                file_stats,
                ros_distro=str(source.get("ros_distro") or default_ros_distro()),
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
            metadata_path = write_metadata_yaml(bag.folder, info)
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
