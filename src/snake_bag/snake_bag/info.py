"""Summaries of bags: :func:`bag_info` (a dict, like ``ros2 bag info``) and :func:`format_info`.

The summary comes from the files (their summaries, or a scan when a file is damaged), not from
metadata.yaml, so that it is true for a killed recording too. Beyond ``ros2 bag info`` it says
what is missing: per topic the messages expected from the header stamps and the period, and
the gaps (:mod:`.stamps`); for the bag the data's own time span (the state stamps) beside the
log-time span, and whether the recording was cut short.
"""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Mapping
from typing import Any

from snake_bag.reader import Bag, block_messages, open_bag, topic_table
from snake_bag.stamps import (
    CONTROL_BASENAMES,
    EVENTS,
    GAP_FACTOR,
    STATE_BASENAMES,
    basename,
    header_stamp_ns,
    stamp_first,
    stream_summary,
)

__all__ = ["MAX_GAPS_SHOWN", "bag_info", "format_info", "gap_text", "topic_namespaces"]


def _size_text(n: int) -> str:
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{n} B"  # pragma: no cover


def _topic_stamps(bag: Bag, problems: list[str]) -> tuple[dict[str, list[int]], set[str]]:
    """Header stamps [ns] per topic of the Header-first topics, and the set of those topics.

    Reads only 8 bytes of each message of those topics (:func:`.stamps.header_stamp_ns`); a
    damaged block is skipped and noted in ``problems``.
    """
    stamps: dict[str, list[int]] = {}
    stamped: set[str] = set()
    for _, scan in bag.readable:
        wanted: dict[int, list[int]] = {}
        for channel_id, channel in scan.channels.items():
            schema = scan.schemas.get(channel.schema_id)
            text = bytes(schema.data).decode("utf-8", "replace") if schema is not None else ""
            if stamp_first(text):
                stamped.add(channel.topic)
                wanted[channel_id] = stamps.setdefault(channel.topic, [])
        if not wanted or not scan.blocks:
            continue
        with open(scan.path, "rb") as f:
            for block in scan.blocks:
                try:
                    messages = block_messages(f, scan, block)
                except ValueError as err:
                    text = (f"{scan.path.name}: block at byte {block.offset} is damaged ({err}); "
                            "its stamps are not counted")
                    if text not in problems:
                        problems.append(text)
                    continue
                for message in messages:
                    into = wanted.get(message.channel_id)
                    if into is not None:
                        stamp = header_stamp_ns(message.data)
                        if stamp is not None:
                            into.append(stamp)
    return stamps, stamped


def _data_span(topics: list[dict[str, Any]], custom: dict[str, Any]) -> dict[str, Any]:
    """The state topics' stamp span and the cut-short verdict (see :func:`bag_info`)."""
    states = [t for t in topics if basename(t["name"]) in STATE_BASENAMES
              and t["last_stamp_ns"] is not None]
    out: dict[str, Any] = {"data_start_ns": None, "data_end_ns": None, "data_duration_ns": None,
                           "cut_short": False, "cut_short_reasons": []}
    reasons: list[str] = out["cut_short_reasons"]
    if str(custom.get("cut_short", "")).lower() == "true":
        missing = custom.get("missing_s", "?")
        last = custom.get("last_state_stamp_ns")
        newest = custom.get("newest_sim_time_ns")
        detail = ""
        try:
            detail = (f" (states written up to {int(last) / 1e9:.3f} s, newest sim time "
                      f"{int(newest) / 1e9:.3f} s)")
        except (TypeError, ValueError):
            pass
        reasons.append(f"the recorder stopped {missing} s behind the simulation{detail} "
                       "(bag metadata)")
    if states:
        start = min(t["first_stamp_ns"] for t in states)
        end = max(t["last_stamp_ns"] for t in states)
        out.update(data_start_ns=start, data_end_ns=end, data_duration_ns=end - start)
        period = max((t["period_ns"] or 0) for t in states)
        others = [t for t in topics
                  if t["last_stamp_ns"] is not None and t["expected_count"] is not None
                  and basename(t["name"]) not in STATE_BASENAMES
                  and (basename(t["name"]) in CONTROL_BASENAMES or basename(t["name"]) == "clock")]
        if period and others:
            later = max(others, key=lambda t: t["last_stamp_ns"])
            if later["last_stamp_ns"] - end > GAP_FACTOR * period:
                reasons.append(
                    f"the state topics end at {end / 1e9:.3f} s but {later['name']} goes on "
                    f"to {later['last_stamp_ns'] / 1e9:.3f} s")
    out["cut_short"] = bool(reasons)
    return out


def topic_namespaces(names) -> dict[str, int]:
    """How many topics each namespace holds (``/snake1/joint_states`` is in ``/snake1``,
    ``/tf`` in ``/``), by namespace name: one robot per namespace in a bag of several."""
    out: dict[str, int] = {}
    for name in names:
        ns = name.rpartition("/")[0] or "/"
        out[ns] = out.get(ns, 0) + 1
    return dict(sorted(out.items()))


def bag_info(path: os.PathLike | str, *, stamps: bool = True) -> dict[str, Any]:
    """Summary of a bag (folder or lone ``.mcap`` file), from its files (not metadata.yaml).

    Returns a dict with keys: ``path``; ``files`` (list of dicts: ``path``, ``size_bytes``,
    ``message_count``, ``start_ns``, ``end_ns``, ``complete`` (footer present), ``readable``,
    ``compression``); ``topics`` (list of dicts: ``name``, ``type``, ``message_count``,
    ``serialization_format``, ``type_description_hash``, ``offered_qos_profiles``, and from
    the header stamps (:func:`.stamps.stream_summary`): ``stamped``, ``distinct_stamps``,
    ``first_stamp_ns``, ``last_stamp_ns``, ``period_ns``, ``period_source``,
    ``expected_count``, ``missing_count``, ``gaps`` (list of ``{start_ns, end_ns,
    missing}``), ``no_expectation``); ``message_count``, ``start_ns``, ``end_ns``,
    ``duration_ns`` (log time; None without messages); ``data_start_ns``, ``data_end_ns``,
    ``data_duration_ns`` (the stamps of the state topics joint_states, head_pose, head_twist;
    None without them); ``cut_short`` (bool) and ``cut_short_reasons`` (one line each: the
    recorder wrote ``cut_short`` into the metadata, or the state topics end more than 1.5
    periods before ``/clock`` or another control-rate topic); ``missing_count`` (summed over
    the topics; None if no topic has an expectation); ``size_bytes``; ``compression`` (chunk
    compression: ``"zstd"``, ``"lz4"``, ``"none"`` or several joined by ``+``);
    ``storage_identifier``; ``ros_distro`` and ``custom_data`` (from the bag's rosbag2
    metadata); ``has_metadata_yaml``; ``damaged`` (some file is truncated, damaged or
    unreadable: :func:`recover_bag` can fix it); ``recovered`` (files were rewritten by
    :func:`recover_bag` earlier); ``problems`` (list of one-line texts).

    ``stamps=False`` skips reading the messages (the stamp keys are then None): only the
    files' summaries are read.

    Raises:
        BagError: as :func:`read_bag` (no bag, or nothing readable).
    """
    bag = open_bag(path)
    problems = list(bag.problems)
    files, compressions = _file_entries(bag)
    starts = [f["start_ns"] for f in files if f["start_ns"] is not None]
    ends = [f["end_ns"] for f in files if f["end_ns"] is not None]
    source = _bag_metadata(bag)
    custom = source.get("custom_data") or {}
    topics = _topic_entries(bag, custom, problems, stamps=stamps)
    with_expectation = [t["missing_count"] for t in topics if t["missing_count"] is not None]
    return {
        "path": str(bag.path),
        "files": files,
        "topics": topics,
        "namespaces": topic_namespaces(t["name"] for t in topics),
        "message_count": sum(f["message_count"] for f in files),
        "start_ns": min(starts) if starts else None,
        "end_ns": max(ends) if ends else None,
        "duration_ns": (max(ends) - min(starts)) if starts else None,
        **_data_span(topics, custom),
        "missing_count": sum(with_expectation) if with_expectation else None,
        "size_bytes": sum(f["size_bytes"] for f in files),
        "compression": "+".join(sorted(c or "none" for c in compressions)) or "none",
        "storage_identifier": "mcap",
        "ros_distro": source.get("ros_distro", ""),
        "custom_data": custom,
        "has_metadata_yaml": bag.metadata_yaml is not None,
        "damaged": bag.damaged or len(problems) > len(bag.problems),
        "recovered": any(s.recovery_record() is not None for _, s in bag.readable),
        "problems": problems,
    }


def _file_entries(bag: Bag) -> tuple[list[dict[str, Any]], set[str]]:
    """The ``files`` entries of :func:`bag_info`, and the chunk compressions of all files."""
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
    return files, compressions


def _bag_metadata(bag: Bag) -> dict[str, Any]:
    """The bag's rosbag2 metadata: metadata.yaml if there is one, else the last readable file's
    ``rosbag2`` record (an empty dict if neither)."""
    rosbag2_meta: dict[str, Any] = {}
    for _, scan in bag.readable:
        rosbag2_meta = scan.rosbag2_metadata() or rosbag2_meta
    return bag.metadata_yaml or rosbag2_meta


def _topic_entries(
    bag: Bag, custom: Mapping[str, Any], problems: list[str], *, stamps: bool
) -> list[dict[str, Any]]:
    """The ``topics`` entries of :func:`bag_info`, by name.

    ``stamps``: read the header stamps (damaged blocks are noted in ``problems``); False reads
    no message and leaves the stamp keys None.
    """
    if stamps:
        by_topic, stamped = _topic_stamps(bag, problems)
    topics = []
    for t in sorted(topic_table(bag), key=lambda t: t.name):
        entry: dict[str, Any] = {
            "name": t.name,
            "type": t.type,
            "message_count": t.message_count,
            "serialization_format": t.serialization_format,
            "type_description_hash": t.type_hash,
            "offered_qos_profiles": t.qos,
        }
        if stamps:
            entry.update(stream_summary(t.name, by_topic.get(t.name, []),
                                        stamped=t.name in stamped, custom_data=custom))
        else:
            entry.update(stream_summary(t.name, [], stamped=False, custom_data=custom))
            entry["stamped"] = entry["no_expectation"] = None
        topics.append(entry)
    return topics


def _time_text(ns: int | None) -> str:
    if ns is None:
        return "-"
    stamp = dt.datetime.fromtimestamp(ns / 1e9, tz=dt.UTC)
    sec, nsec = divmod(ns, 1_000_000_000)
    return f"{stamp:%Y-%m-%d %H:%M:%S}.{nsec:09d} UTC ({sec}.{nsec:09d})"


#: Gaps listed per topic in the text (the dict has all of them).
MAX_GAPS_SHOWN = 5


def gap_text(gap: Mapping[str, Any], period_ns: int | None) -> str:
    """One gap as text: ``after 1.230 s: 0.040 s missing (4 messages), next at 1.280 s``."""
    start, end = gap["start_ns"], gap["end_ns"]
    hole = (end - start - period_ns) if period_ns else end - start
    return (f"after {start / 1e9:.3f} s: {hole / 1e9:.3f} s missing ({gap['missing']} "
            f"message{'s' if gap['missing'] != 1 else ''}), next at {end / 1e9:.3f} s")


def _expectation_text(topic: Mapping[str, Any]) -> str:
    expected = topic.get("expected_count")
    if topic.get("no_expectation") == EVENTS:
        stamps = topic.get("distinct_stamps")
        return " | events" + ("" if stamps is None else
                              f" ({stamps} stamp{'s' if stamps != 1 else ''}), no period")
    if expected is None:
        return ""
    period = topic["period_ns"] / 1e9
    source = "" if topic["period_source"] == "stamps" else f" from {topic['period_source']}"
    gaps = topic["gaps"] or []
    loss = (f", {topic['missing_count']} missing in {len(gaps)} gap{'s' if len(gaps) != 1 else ''}"
            if gaps else ", none missing")
    return f" | expected {expected} (period {period:g} s{source}){loss}"


def format_info(info: Mapping[str, Any]) -> str:
    """Human-readable text of a :func:`bag_info` dict (like ``ros2 bag info``, plus the
    expected counts, the gaps, the data's duration and whether the bag was cut short)."""
    data = info.get("data_duration_ns")
    lines = [
        f"Bag:               {info['path']}",
        "Files:             "
        + ", ".join(f"{f['path']} ({_size_text(f['size_bytes'])})" for f in info["files"]),
        f"Bag size:          {_size_text(info['size_bytes'])}",
        f"Storage id:        {info['storage_identifier']}"
        + ("" if info["has_metadata_yaml"] else " (no metadata.yaml)"),
        f"ROS distro:        {info['ros_distro'] or '-'}",
        "Duration:          "
        + ("-" if info["duration_ns"] is None else f"{info['duration_ns'] / 1e9:.9f} s")
        + " (log time)",
        "Data duration:     "
        + ("-" if data is None else
           f"{data / 1e9:.9f} s (state stamps {info['data_start_ns'] / 1e9:.3f} s to "
           f"{info['data_end_ns'] / 1e9:.3f} s)"),
        f"Start:             {_time_text(info['start_ns'])}",
        f"End:               {_time_text(info['end_ns'])}",
        f"Messages:          {info['message_count']}"
        + ("" if not info.get("missing_count") else
           f" ({info['missing_count']} missing, see the gaps below)"),
        f"Compression:       {info['compression']} (MCAP chunks)",
    ]
    namespaces = info.get("namespaces") or {}
    if len(namespaces) > 1:
        lines.append("Namespaces:        " + ", ".join(
            f"{ns} ({n} topic{'s' if n != 1 else ''})" for ns, n in namespaces.items()))
    if info.get("cut_short"):
        lines.append("Cut short:         yes: " + "; ".join(info["cut_short_reasons"]))
    if info["recovered"]:
        lines.append("Recovered:         yes (rewritten by snake-bag recover)")
    width = max((len(t["name"]) for t in info["topics"]), default=0)
    type_width = max((len(t["type"]) for t in info["topics"]), default=0)
    for i, topic in enumerate(info["topics"]):
        label = "Topic information: " if i == 0 else " " * 19
        lines.append(
            f"{label}{topic['name']:<{width}} | {topic['type']:<{type_width}} | "
            f"{topic['message_count']} msgs | {topic['serialization_format']}"
            + _expectation_text(topic)
        )
        gaps = topic.get("gaps") or []
        for gap in gaps[:MAX_GAPS_SHOWN]:
            lines.append(" " * 21 + "gap " + gap_text(gap, topic["period_ns"]))
        if len(gaps) > MAX_GAPS_SHOWN:
            lines.append(" " * 21 + f"... {len(gaps) - MAX_GAPS_SHOWN} more gaps (--json)")
    if not info["topics"]:
        lines.append("Topic information: -")
    return "\n".join(lines)
