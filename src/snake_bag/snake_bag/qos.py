"""Offered QoS profiles in rosbag2's metadata version 9 form (channel metadata, metadata.yaml).

rosbag2 (Jazzy) stores the QoS profiles a topic's publishers offered as a list of mappings with
the keys of :data:`QOS_KEYS`, in that order: policies by rmw's names (``keep_last``,
``best_effort``, ...), durations as ``{sec, nsec}``. Version 8 and earlier spelled the policies
as integers; both are read.

The policy table is rosbags' (:mod:`rosbags.interfaces`: ``QosHistory``, ``QosReliability``,
``QosDurability``, ``QosLiveliness``), whose member names are rmw's policy names and whose values
are the integers of version <= 8. Two things of rosbags are not used: its ``parse_qos`` maps
any unknown policy to ``unknown`` without a word, where a bag writer must refuse it, and its
``dump_qos_v9`` lives in :mod:`rosbags.rosbag2`, whose import loads rosbags' whole reader and
writer stack (over 1 s on a loaded 2-core machine, against under 0.1 s for the enums).
The YAML text is PyYAML's (:func:`snake_bag.metadata.dump_yaml`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from enum import Enum
from typing import Any

import yaml
from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability

from snake_bag.errors import BagError
from snake_bag.metadata import dump_yaml

__all__ = [
    "DEFAULT_QOS_PROFILE",
    "QOS_KEYS",
    "qos_profiles_to_dicts",
    "qos_profiles_yaml",
]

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
#: Keys of one profile, in the order rosbag2 writes them.
QOS_KEYS = tuple(DEFAULT_QOS_PROFILE)
_DURATION_KEYS = ("deadline", "lifespan", "liveliness_lease_duration")
# rmw (Jazzy) has no string for the deprecated MANUAL_BY_NODE liveliness, so rosbag2 cannot
# write it; it is left out of the table.
_EXCLUDED = {"liveliness": {"manual_by_node"}}


def _names(enum: type[Enum], key: str) -> dict[int, str]:
    excluded = _EXCLUDED.get(key, set())
    return {m.value: m.name.lower() for m in enum if m.name.lower() not in excluded}


# Policy names (rmw's qos_string_conversions) by the integer values of metadata version <= 8.
_POLICIES: dict[str, dict[int, str]] = {
    "history": _names(QosHistory, "history"),
    "reliability": _names(QosReliability, "reliability"),
    "durability": _names(QosDurability, "durability"),
    "liveliness": _names(QosLiveliness, "liveliness"),
}


def _policy(key: str, value: Any, index: int) -> str:
    names = _POLICIES[key]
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


def _duration(key: str, value: Any, index: int) -> dict[str, int]:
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


def _one(profile: Any, index: int) -> dict[str, Any]:
    if isinstance(profile, Mapping):
        missing = [k for k in QOS_KEYS if k not in profile]
        if missing:
            raise BagError(f"QoS profile {index} lacks the keys {missing}: {dict(profile)!r}")

        def get(key: str) -> Any:
            return profile[key]
    else:
        missing = [k for k in QOS_KEYS if not hasattr(profile, k)]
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
    for key in QOS_KEYS:
        if key in _POLICIES:
            out[key] = _policy(key, get(key), index)
        elif key in _DURATION_KEYS:
            out[key] = _duration(key, get(key), index)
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
    return [_one(p, i) for i, p in enumerate(profiles)]


def qos_profiles_yaml(profiles: Any = None) -> str:
    """The ``offered_qos_profiles`` channel metadata string (YAML list, as rosbag2 Jazzy writes).

    Same inputs as :func:`qos_profiles_to_dicts`; ``[]`` for an empty list. Loading the text
    with any YAML parser gives back :func:`qos_profiles_to_dicts` of the input.
    """
    return dump_yaml(qos_profiles_to_dicts(profiles))
