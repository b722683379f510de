"""The SPEC of a parameter sweep (``snake-sweep SPEC.yaml``): reading, checking, expanding.

A SPEC is a YAML mapping (docs/sweeps.md)::

    duration_s: 60                      # simulated time of every run [s]
    controllers: [proposed, ordinary]   # snake-experiment --controller kinds
    base:                               # a snake-experiment --config document
      controller: {n_directions: 16}
    grid:                               # dotted keys into base -> values; their product
      controller.lookahead_m: [1.0, 2.0]
      controller.horizon_s: [0.25, 0.5]
    points:                             # optional: explicit points, crossed with the grid
      - {controller.alpha_m_norm_mps2: 0.5, controller.n_directions: 8}
      - {controller.alpha_m_norm_mps2: 2.0, controller.n_directions: 32}
    description: free text              # optional

The sweep runs every controller at every point of product(grid) x points (``points``
absent: the grid alone; both absent: the base alone). ``points`` is how a fractional design
is written: its entries all set the same keys, none of them a grid key.

:func:`load_spec` checks everything before anything runs: an unknown top-level key, an
unknown dotted key, an empty list, a duplicate value, and every value the config loaders
reject (each value alone on the base, then every combined point) fail with a
:class:`SweepSpecError` that names the key. The point documents are built here
(:func:`point_document`), so that the run on a worker and ``snake-experiment --config``
read the same values.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from snake_controller.config import ControllerConfig
from snake_controller.errors import ControllerError, ControllerPluginError
from snake_controller.factory import CONTROLLER_KINDS, check_kind
from snake_model import ParameterError, SnakeParams
from snake_model import schema as sc
from snake_sim.core import SimConfig, SimConfigError

from .errors import ExperimentError
from .run import control_periods
from .scenario import CONFIG_SECTIONS, setup_from_mapping

__all__ = [
    "LOADER_ERRORS",
    "SECTION_CLASSES",
    "SPEC_KEYS",
    "SweepPoint",
    "SweepSpec",
    "SweepSpecError",
    "config_keys",
    "format_cell",
    "load_spec",
    "point_document",
    "spec_from_mapping",
]

#: Top-level keys of a SPEC.
SPEC_KEYS = ("duration_s", "controllers", "base", "grid", "points", "description")
#: The configuration class of each section of a --config document.
SECTION_CLASSES = {"robot": SnakeParams, "sim": SimConfig, "controller": ControllerConfig}
#: Errors of the config loaders (all ValueError), reported against the key that caused them.
LOADER_ERRORS = (ExperimentError, ParameterError, SimConfigError, ControllerError)


class SweepSpecError(ValueError):
    """A SPEC breaks a rule; the message names the key (dotted for grid keys) and the value."""


def config_keys() -> tuple[str, ...]:
    """Every dotted value key of a --config document (``controller.horizon_s``, ...)."""
    keys = []
    for name in CONFIG_SECTIONS:
        for ff in sc.flat_fields(SECTION_CLASSES[name], ros_only=False):
            keys.append(".".join((name, *ff.path)))
    return tuple(keys)


def format_cell(value: Any) -> str:
    """A grid value as CSV cell text: repr for floats (round-trip exact), JSON for lists."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return json.dumps(_plain(value))
    return str(value)


def _plain(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return value


@dataclass(frozen=True)
class SweepPoint:
    """One point of the sweep.

    Attributes:
        values: the grid and points keys of this point, in column order -> value.
        document: the full --config document (base with the values set).
        point_id: 12 hex digits of the SHA-256 of the document and the duration (as
            canonical JSON); the same run always gets the same id, whatever the sweep.
    """

    values: dict[str, Any]
    document: dict[str, Any]
    point_id: str

    def cells(self) -> tuple[str, ...]:
        """The values as CSV cells (:func:`format_cell`), in column order."""
        return tuple(format_cell(v) for v in self.values.values())


@dataclass(frozen=True)
class SweepSpec:
    """A checked SPEC and its expansion into points.

    Attributes:
        duration_s: simulated time of every run [s].
        controllers: controller kinds, each run at every point.
        base: the base --config document.
        keys: the swept dotted keys (grid keys, then points keys) = the leading CSV columns.
        points: every point, in sweep order.
        description: the SPEC's free text ("" when absent).
        source: where the SPEC came from.
    """

    duration_s: float
    controllers: tuple[str, ...]
    base: dict[str, Any]
    keys: tuple[str, ...]
    points: tuple[SweepPoint, ...]
    description: str = ""
    source: str = "mapping"

    @property
    def n_runs(self) -> int:
        """Number of runs: points x controllers."""
        return len(self.points) * len(self.controllers)


def point_document(base: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of ``base`` with each dotted key of ``values`` set (sections created).

    Raises :class:`SweepSpecError` when a dotted key runs into a value that is not a mapping.
    """
    doc = copy.deepcopy(_plain(base))
    for key, value in values.items():
        parts = key.split(".")
        node = doc
        for i, part in enumerate(parts[:-1]):
            nxt = node.get(part)
            if nxt is None:
                nxt = node[part] = {}
            elif not isinstance(nxt, dict):
                raise SweepSpecError(f"grid key {key!r}: base.{'.'.join(parts[:i + 1])} is "
                                     f"not a mapping ({nxt!r})")
            node = nxt
        node[parts[-1]] = copy.deepcopy(_plain(value))
    return doc


def _point_id(document: Mapping[str, Any], duration_s: float) -> str:
    text = json.dumps({"config": document, "duration_s": duration_s}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _check_document(doc: Mapping[str, Any], duration_s: float, what: str) -> None:
    try:
        setup = setup_from_mapping(doc, source="sweep point")
    except LOADER_ERRORS as exc:
        raise SweepSpecError(f"{what}: {exc}") from exc
    period = setup.sim.control_period_s
    if control_periods(duration_s, period) < 1:
        raise SweepSpecError(f"{what}: duration_s = {duration_s!r} s is shorter than one "
                             f"control period ({period!r} s)")


def _check_key(key: Any, known: frozenset[str], where: str) -> str:
    if not isinstance(key, str) or key not in known:
        section = str(key).split(".")[0]
        if section in CONFIG_SECTIONS:
            hint = f"known keys of {section}: " + str(
                sorted(k for k in known if k.startswith(section + ".")))
        else:
            hint = f"a key starts with one of {list(CONFIG_SECTIONS)}"
        raise SweepSpecError(f"{where} key {key!r} is not a config key; {hint}")
    return key


def _values(key: str, value: Any) -> list[Any]:
    if not isinstance(value, list):
        raise SweepSpecError(f"grid key {key!r} must map to a list of values, got {value!r}")
    if not value:
        raise SweepSpecError(f"grid key {key!r} has an empty list (give at least one value)")
    seen = set()
    for v in value:
        cell = format_cell(v)
        if cell in seen:
            raise SweepSpecError(f"grid key {key!r} lists the value {v!r} twice")
        seen.add(cell)
    return value


def spec_from_mapping(data: Any, *, source: str = "mapping") -> SweepSpec:
    """Check a SPEC mapping (module docstring) and expand it into points.

    Raises :class:`SweepSpecError` naming the key and the value: not a mapping, an unknown
    top-level or dotted key, a bad duration or controller list, an empty or duplicated
    list, a value the config loaders reject (alone on the base, or in a combined point).
    """
    if not isinstance(data, Mapping):
        raise SweepSpecError(f"SPEC {source} must hold a mapping with keys {list(SPEC_KEYS)}, "
                             f"got {type(data).__name__}")
    unknown = sorted(str(k) for k in set(data) - set(SPEC_KEYS))
    if unknown:
        raise SweepSpecError(f"unknown key(s) {unknown} in SPEC {source}; known: "
                             f"{list(SPEC_KEYS)}")
    if "duration_s" not in data:
        raise SweepSpecError(f"SPEC {source} has no duration_s (simulated time of a run [s])")
    d = data["duration_s"]
    if (isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d)
            or d <= 0):
        raise SweepSpecError(f"duration_s must be a finite number > 0 [s], got {d!r}")
    duration_s = float(d)
    kinds = data.get("controllers", ["proposed", "ordinary"])
    if not isinstance(kinds, list) or not kinds:
        raise SweepSpecError(f"controllers must be a non-empty list of controller kinds "
                             f"({list(CONTROLLER_KINDS)} or installed plugins' "
                             f"<package>/<name>), got {kinds!r}")
    for k in kinds:
        try:
            check_kind(k)
        except ControllerPluginError as exc:
            raise SweepSpecError(f"controllers: {k!r}: {exc}") from None
    if len(set(kinds)) != len(kinds):
        raise SweepSpecError(f"controllers lists a kind twice: {kinds!r}")
    base = data.get("base") or {}
    if not isinstance(base, Mapping):
        raise SweepSpecError(f"base must be a --config mapping (robot:, sim:, controller:), "
                             f"got {base!r}")
    base = _plain(base)
    _check_document(base, duration_s, "base")
    known = frozenset(config_keys())

    grid = data.get("grid") or {}
    if not isinstance(grid, Mapping):
        raise SweepSpecError(f"grid must map dotted keys to lists of values, got {grid!r}")
    grid_values = {_check_key(k, known, "grid"): _values(k, v) for k, v in grid.items()}

    entries = data.get("points")
    point_keys: list[str] = []
    if entries is not None:
        if not isinstance(entries, list) or not entries:
            raise SweepSpecError(f"points must be a non-empty list of mappings (dotted key -> "
                                 f"value), got {entries!r}")
        for i, e in enumerate(entries):
            if not isinstance(e, Mapping) or not e:
                raise SweepSpecError(f"points[{i}] must be a non-empty mapping, got {e!r}")
            keys = [_check_key(k, known, f"points[{i}]") for k in e]
            if i == 0:
                point_keys = keys
            elif set(keys) != set(point_keys):
                raise SweepSpecError(f"points[{i}] sets the keys {sorted(keys)}, points[0] "
                                     f"sets {sorted(point_keys)}: every entry sets the same keys")
            both = sorted(set(keys) & set(grid_values))
            if both:
                raise SweepSpecError(f"points[{i}] key {both[0]!r} is also a grid key")
        cells = [tuple(format_cell(e[k]) for k in point_keys) for e in entries]
        for i, c in enumerate(cells):
            if c in cells[:i]:
                raise SweepSpecError(f"points[{i}] repeats points[{cells.index(c)}]")
    keys = (*grid_values, *point_keys)

    # every value alone on the base names its key
    for key, vals in grid_values.items():
        for v in vals:
            _check_document(point_document(base, {key: v}), duration_s,
                            f"grid key {key!r} value {v!r}")
    for i, e in enumerate(entries or []):
        _check_document(point_document(base, e), duration_s, f"points[{i}]")

    combos = itertools.product(*grid_values.values())
    extra = [dict((k, e[k]) for k in point_keys) for e in entries] if entries else [{}]
    points = []
    for combo in combos:
        for e in extra:
            values = dict(zip(grid_values, combo, strict=True))
            values.update(e)
            doc = point_document(base, values)
            _check_document(doc, duration_s, "grid point " + ", ".join(
                f"{k} = {format_cell(v)}" for k, v in values.items()))
            points.append(SweepPoint(values=values, document=doc,
                                     point_id=_point_id(doc, duration_s)))
    description = data.get("description", "")
    if not isinstance(description, str):
        raise SweepSpecError(f"description must be text, got {description!r}")
    return SweepSpec(duration_s=duration_s, controllers=tuple(kinds), base=base, keys=keys,
                     points=tuple(points), description=description, source=source)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a SPEC file (:func:`spec_from_mapping`).

    Raises :class:`SweepSpecError` for an unreadable file, invalid YAML or a bad SPEC.
    """
    data = sc.read_yaml(path, SweepSpecError, "SPEC")
    return spec_from_mapping(data, source=repr(str(path)))

