"""ROS 2 message definitions as rosbag2 (Jazzy) stores them in MCAP schemas.

No rclpy is needed: the definitions are read from the ``.msg`` files that the message packages
install under ``<prefix>/share/<pkg>/msg/`` (the PyPI wheels put them in the venv), together with
the ``.json`` type description next to each ``.msg``, which holds the type hash (``RIHS01_...``).

Full definition text (what rosbag2's local message definition source writes as schema data, with
schema encoding ``ros2msg``)::

    <text of pkg/msg/Type.msg>
    \\n================================================================================\\n
    MSG: <dependency as spelled in the field, e.g. std_msgs/Header>\\n
    <text of the dependency's .msg>  (followed by its own dependencies, depth-first)
    ...

Each message's dependencies are visited in sorted order and every dependency appears once in the
whole text (depth-first, first visit wins). Field types without a package are taken from the
package of the message that uses them.

Where the package share folders are searched, in order: every prefix of ``AMENT_PREFIX_PATH``
(the ament index, as ``ros2`` tools do), then ``sys.prefix`` and ``sys.base_prefix``, and last
:data:`FALLBACK_SHARE`: definitions this package carries for types that are not on PyPI
(``tf2_msgs/msg/TFMessage``, for the ``/tf`` the bridge and the bags carry). A real install of
that package comes first. The fallback's ``.json`` holds only the type hash, computed from the
definition with rosbags' RIHS01 implementation (which gives the wheels' own hashes for their
types, e.g. geometry_msgs/msg/TransformStamped).
"""

from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

__all__ = [
    "MsgDefinitionError",
    "normalize_type_name",
    "find_msg_file",
    "full_definition",
    "type_description_hash",
    "DELIMITER",
    "FALLBACK_SHARE",
]

#: Share folder of message definitions carried by this package (searched last).
FALLBACK_SHARE = Path(__file__).resolve().parent / "share"

#: Line between two definitions in a full definition text (80 '=' characters).
DELIMITER = "=" * 80

_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")

# Built-in field types of the .msg format (no definition file). `time` and `duration` are ROS 1
# only and do not occur in ROS 2 packages.
_PRIMITIVES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)  # fmt: skip


class MsgDefinitionError(ValueError):
    """A message type name is malformed or its definition files cannot be found."""


def normalize_type_name(type_name: str) -> str:
    """Return ``pkg/msg/Type`` for ``pkg/msg/Type`` or ``pkg/Type``.

    Raises:
        MsgDefinitionError: the name is not of either form (services and actions are not message
            types).
    """
    if not isinstance(type_name, str):
        raise MsgDefinitionError(f"message type name must be a str, got {type_name!r}")
    match = _TYPE_RE.match(type_name)
    if match is None:
        raise MsgDefinitionError(
            f"message type name {type_name!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'"
        )
    return f"{match.group(1)}/msg/{match.group(2)}"


def _share_roots() -> list[Path]:
    roots: list[Path] = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            roots.append(Path(prefix) / "share")
    for prefix in (sys.prefix, sys.base_prefix):
        roots.append(Path(prefix) / "share")
    roots.append(FALLBACK_SHARE)
    unique: list[Path] = []
    for root in roots:
        if root not in unique:
            unique.append(root)
    return unique


@lru_cache(maxsize=512)
def _find_msg_file_cached(type_name: str, roots: tuple[Path, ...]) -> Path:
    pkg, _, name = normalize_type_name(type_name).split("/")
    for root in roots:
        candidate = root / pkg / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    searched = ", ".join(str(r / pkg / "msg") for r in roots)
    raise MsgDefinitionError(
        f"no definition file {name}.msg for message type {type_name!r} (searched: {searched}); "
        "is the message package installed?"
    )


def find_msg_file(type_name: str) -> Path:
    """Path of the ``.msg`` file of ``type_name`` (``pkg/msg/Type`` or ``pkg/Type``).

    Raises:
        MsgDefinitionError: malformed name or no such file in any share folder.
    """
    return _find_msg_file_cached(type_name, tuple(_share_roots()))


def _dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, as spelled (sorted, unique).

    A field line is ``TYPE[array suffix] NAME [default]``, a constant line
    ``TYPE NAME=VALUE``; comments start with ``#``. Unqualified types get ``package/``.
    """
    found: set[str] = set()
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]
        field_type = field_type.split("[", 1)[0]  # T[], T[3], T[<=3]
        field_type = field_type.split("<=", 1)[0]  # string<=10
        if not field_type or field_type in _PRIMITIVES:
            continue
        if "/" not in field_type:
            field_type = f"{package}/{field_type}"
        found.add(field_type)
    return sorted(found)


@lru_cache(maxsize=512)
def _full_definition_cached(type_name: str, roots: tuple[Path, ...]) -> str:
    root_type = normalize_type_name(type_name)
    seen: set[str] = set()

    def visit(name: str, depth: int) -> str:
        if depth > 50:
            raise MsgDefinitionError(f"message definition of {root_type!r} nests too deeply")
        path = _find_msg_file_cached(name, roots)
        text = path.read_text(encoding="utf-8")
        package = normalize_type_name(name).split("/")[0]
        parts = [text]
        for dep in _dependencies(text, package):
            if dep in seen:
                continue
            seen.add(dep)
            parts.append(f"\n{DELIMITER}\nMSG: {dep}\n")
            parts.append(visit(dep, depth + 1))
        return "".join(parts)

    return visit(root_type, 0)


def full_definition(type_name: str) -> str:
    """Full definition text of ``type_name`` as rosbag2 stores it (see the module docstring).

    Raises:
        MsgDefinitionError: malformed name, or a definition (of the type or of a nested type)
            cannot be found.
    """
    return _full_definition_cached(type_name, tuple(_share_roots()))


def type_description_hash(type_name: str) -> str:
    """The type hash ``RIHS01_<64 hex>`` of ``type_name`` from its ``.json`` type description.

    rosbag2 stores it as channel metadata ``topic_type_hash`` and as ``type_description_hash``
    in metadata.yaml. Returns ``""`` when the package ships no ``.json`` (pre-Iron packages);
    rosbag2 then also records an empty hash.

    Raises:
        MsgDefinitionError: malformed name, no ``.msg`` file, or an unreadable ``.json``.
    """
    full = normalize_type_name(type_name)
    json_path = find_msg_file(full).with_suffix(".json")
    if not json_path.is_file():
        return ""
    try:
        description = json.loads(json_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise MsgDefinitionError(f"cannot read type description {json_path}: {err}") from None
    for entry in description.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
