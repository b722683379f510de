"""Summaries of bags: :func:`bag_info` (a dict, like ``ros2 bag info``) and :func:`format_info`.

The summary comes from the files (their summaries, or a scan when a file is damaged), not from
metadata.yaml, so that it is true for a killed recording too.
"""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Mapping
from typing import Any

from .reader import open_bag, topic_table

__all__ = ["bag_info", "format_info"]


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
    bag = open_bag(path)
    files = []
    compressions: set[str] = set()
    for file, scan in zip(bag.files, bag.indexes, strict=True):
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
        for t in sorted(topic_table(bag), key=lambda t: t.name)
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
    stamp = dt.datetime.fromtimestamp(ns / 1e9, tz=dt.UTC)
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
