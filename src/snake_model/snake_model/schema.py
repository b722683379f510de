"""Declared configuration schemas: every setting is described once, on its frozen dataclass.

A configuration class is a frozen dataclass decorated with :func:`config` (its dotted key,
e.g. ``"controller"``, its exception type and a title), whose fields are declared with
:func:`field` (a value: default, unit, range, choices, description, how ``None`` is spelled
where a ROS parameter cannot hold it) or :func:`section` (a nested configuration class).
Everything else is derived from that one declaration:

* :func:`check_fields` (called by the class's ``__post_init__``) checks and normalises every
  field (ints accepted for floats, sequences stored as tuples) and raises the class's own
  exception naming the dotted key, the value and the rule: ``controller.v_mps must be > 0,
  got 0.0``;
* :func:`from_mapping` builds an instance from nested mappings (YAML); an unknown key is an
  error naming the key and the known ones; :func:`load_section` reads one top-level section
  of a YAML file through it;
* :func:`flat_fields` / :func:`from_flat` flatten a class into dotted parameter names (the
  ROS parameters of a node) and build the instance back from such values;
* :func:`yaml_text` writes the commented YAML of an instance (unit, range and description
  per key): the shipped ``config/*.yaml`` files are generated with it.

Numbers in rules print as integers when they are (``> 0``, ``< 1``), else with ``repr``.
This module is pure Python (numpy only for sequence checks); ``yaml`` is imported only to
read files.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "KINDS",
    "ConfigInfo",
    "FlatField",
    "Section",
    "Spec",
    "check_fields",
    "check_value",
    "commented",
    "config",
    "config_info",
    "describe",
    "field",
    "flat_fields",
    "format_yaml_value",
    "from_flat",
    "from_mapping",
    "load_section",
    "read_yaml",
    "rule_text",
    "section",
    "to_mapping",
    "yaml_lines",
    "yaml_text",
]

#: Value kinds of :func:`field`: scalars, a tuple of floats (optionally of fixed length),
#: a tuple of (x, y) pairs, a tuple of non-empty strings.
KINDS = ("float", "int", "bool", "str", "floats", "pairs", "strs")

_METADATA_KEY = "snake_schema"


@dataclasses.dataclass(frozen=True)
class Spec:
    """The declared rule of one value field (see :func:`field`)."""

    kind: str
    unit: str = ""
    description: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    nullable: bool = False
    none_means: str = ""
    ros_none: Any = None
    length: int | None = None
    min_length: int = 0
    read_only: bool = True
    ros: bool = True
    validator: Callable[[Any], str | None] | None = None


@dataclasses.dataclass(frozen=True)
class Section:
    """A nested configuration field (see :func:`section`)."""

    cls: type
    description: str = ""
    ros_prefix: str | None = None
    ros_skip: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class ConfigInfo:
    """What :func:`config` attaches to a class: dotted key, exception type, title."""

    key: str
    error: type
    title: str


def config(*, key: str, error: type[Exception], title: str) -> Callable[[type], type]:
    """Class decorator: mark a frozen dataclass as a declared configuration.

    ``key`` prefixes the field names in messages (``"controller"`` gives
    ``controller.v_mps``), ``error`` is the exception its checks raise, ``title`` names the
    configuration in file messages (``"controller config"``). Apply it above
    ``@dataclasses.dataclass(frozen=True)``.
    """

    def mark(cls: type) -> type:
        cls.__snake_schema__ = ConfigInfo(key=key, error=error, title=title)
        return cls

    return mark


def config_info(cls: type) -> ConfigInfo:
    """The :class:`ConfigInfo` of a class decorated with :func:`config`.

    Raises:
        TypeError: the class is not a declared configuration.
    """
    info = getattr(cls, "__snake_schema__", None)
    if not isinstance(info, ConfigInfo) or not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a declared configuration (snake_model.schema.config)")
    return info


def field(default: Any = dataclasses.MISSING, *, kind: str | None = None, unit: str = "",
          description: str = "", low: float | None = None, high: float | None = None,
          low_open: bool = False, high_open: bool = False, choices: tuple[str, ...] = (),
          nullable: bool = False, none_means: str = "", ros_none: Any = None,
          length: int | None = None, min_length: int = 0, read_only: bool = True,
          ros: bool = True, default_factory: Callable[[], Any] | None = None,
          validator: Callable[[Any], str | None] | None = None) -> Any:
    """A declared value field of a configuration dataclass.

    Args:
        default: the default value (or ``default_factory``).
        kind: one of :data:`KINDS`; inferred from a bool/int/float/str default.
        unit: SI unit ("" for none, "-" for dimensionless).
        description: what the value is (one phrase, no unit).
        low, high: bounds; inclusive unless ``low_open`` / ``high_open``.
        choices: the allowed strings.
        nullable: ``None`` is allowed; ``none_means`` says what it means ("no limit").
        ros_none: how ``None`` is spelled as a ROS parameter (which cannot hold None).
        length: fixed number of entries (``floats``); ``min_length``: least number.
        read_only: the ROS parameter is read-only.
        ros: declared as a ROS parameter of the nodes that hold this class.
        validator: a further rule of a ``str`` value that a closed list of ``choices`` cannot
            say (e.g. "a built-in kind or an installed plugin's"): ``validator(value)`` returns
            None when the value is good, else the rule it breaks (``"must be one of ..."``),
            which the check raises as ``<key> <rule>, got <value>``.
    """
    if kind is None:
        sample = default_factory() if default_factory is not None else default
        kind = {bool: "bool", int: "int", float: "float", str: "str"}.get(type(sample))
        if kind is None:
            raise TypeError(f"field default {sample!r}: give kind= (one of {KINDS})")
    if kind not in KINDS:
        raise TypeError(f"field kind must be one of {KINDS}, got {kind!r}")
    spec = Spec(kind=kind, unit=unit, description=description, low=low, high=high,
                low_open=low_open, high_open=high_open, choices=tuple(choices),
                nullable=nullable, none_means=none_means, ros_none=ros_none, length=length,
                min_length=min_length, read_only=read_only, ros=ros, validator=validator)
    meta = {_METADATA_KEY: spec}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def section(cls: type, *, description: str = "", ros_prefix: str | None = None,
            ros_skip: tuple[str, ...] = ()) -> Any:
    """A nested configuration field holding an instance of ``cls`` (default: ``cls()``).

    ``ros_prefix`` is put before the nested names when flattened (default ``"<name>."``;
    ``""`` flattens the nested fields into the parent); ``ros_skip`` lists nested dotted
    names (relative to ``cls``) that are not parameters of the parent.
    """
    meta = {_METADATA_KEY: Section(cls=cls, description=description, ros_prefix=ros_prefix,
                                   ros_skip=tuple(ros_skip))}
    return dataclasses.field(default_factory=cls, metadata=meta)


def _declared(cls: type) -> Iterator[tuple[dataclasses.Field, Spec | Section]]:
    for f in dataclasses.fields(cls):
        decl = f.metadata.get(_METADATA_KEY)
        if decl is None:
            raise TypeError(f"{cls.__name__}.{f.name} is not declared with schema.field/section")
        yield f, decl


# ----------------------------------------------------------------------------- checks


def _num(x: float) -> str:
    """A bound as text: ``0`` for 0.0, ``1e-10`` stays ``1e-10``."""
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def rule_text(spec: Spec) -> str:
    """The range or choices of a value as text: ``> 0, <= 60``, ``proposed | ordinary``."""
    parts = []
    if spec.choices:
        parts.append(" | ".join(spec.choices))
    if spec.low is not None:
        parts.append(f"{'>' if spec.low_open else '>='} {_num(spec.low)}")
    if spec.high is not None:
        parts.append(f"{'<' if spec.high_open else '<='} {_num(spec.high)}")
    if spec.length is not None:
        parts.append(f"{spec.length} entries")
    elif spec.min_length:
        parts.append(f"at least {spec.min_length} entr{'y' if spec.min_length == 1 else 'ies'}")
    return ", ".join(parts)


def _is_number(value: Any) -> bool:
    return isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(
        value, (bool, np.bool_))


def _check_bounds(spec: Spec, v: float, value: Any, key: str, error: type) -> None:
    if spec.low is not None and (v <= spec.low if spec.low_open else v < spec.low):
        op = ">" if spec.low_open else ">="
        raise error(f"{key} must be {op} {_num(spec.low)}, got {value!r}")
    if spec.high is not None and (v >= spec.high if spec.high_open else v > spec.high):
        op = "<" if spec.high_open else "<="
        raise error(f"{key} must be {op} {_num(spec.high)}, got {value!r}")


def _float(spec: Spec, value: Any, key: str, error: type) -> float:
    if not _is_number(value):
        raise error(f"{key} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise error(f"{key} must be finite, got {value!r}")
    _check_bounds(spec, v, value, key, error)
    return v


def _floats(spec: Spec, value: Any, key: str, error: type) -> tuple[float, ...]:
    try:
        ndim = np.ndim(value)
    except ValueError:  # ragged nested sequence
        ndim = -1
    if isinstance(value, (str, bytes, Mapping)) or ndim != 1:
        raise error(f"{key} must be a sequence of numbers, got {value!r}")
    elem = dataclasses.replace(spec, kind="float", length=None, min_length=0)
    out = tuple(_float(elem, v, f"{key}[{i}]", error) for i, v in enumerate(value))
    if spec.length is not None and len(out) != spec.length:
        raise error(f"{key} must have {spec.length} entries, got {len(out)}: {value!r}")
    if len(out) < spec.min_length:
        raise error(f"{key} must have at least {spec.min_length} entries, got {value!r}")
    return out


def check_value(spec: Spec, value: Any, key: str, error: type[Exception]) -> Any:
    """Check one value against its declared rule; return it normalised.

    ``key`` names the value in the message (a dotted key, or ``parameter 'dt_s'``).
    Floats come back as ``float``, sequences as tuples.

    Raises:
        error: the value breaks the rule (message: key, rule, value).
    """
    if value is None:
        if spec.nullable:
            return None
        if spec.kind not in ("float", "int", "str", "bool"):
            raise error(f"{key} must be a sequence, got None")
    kind = spec.kind
    if kind == "float":
        return _float(spec, value, key, error)
    if kind == "int":
        if not isinstance(value, (numbers.Integral, np.integer)) or isinstance(
                value, (bool, np.bool_)):
            rule = rule_text(spec)
            raise error(f"{key} must be an integer{' ' + rule if rule else ''}, got {value!r}")
        _check_bounds(spec, int(value), value, key, error)
        return int(value)
    if kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise error(f"{key} must be true or false, got {value!r}")
        return bool(value)
    if kind == "str":
        if not isinstance(value, str):
            raise error(f"{key} must be a string, got {value!r}")
        if spec.choices and value not in spec.choices:
            raise error(f"{key} must be one of {spec.choices}, got {value!r}")
        if spec.validator is not None:
            broken = spec.validator(value)
            if broken:
                raise error(f"{key} {broken}, got {value!r}")
        return value
    if kind == "floats":
        return _floats(spec, value, key, error)
    if kind == "pairs":
        if isinstance(value, (str, bytes, Mapping)):
            raise error(f"{key} must be a list of [x, y] pairs, got {value!r}")
        try:
            items = tuple(value)
        except TypeError:
            raise error(f"{key} must be a list of [x, y] pairs, got {value!r}") from None
        pair = dataclasses.replace(spec, kind="floats", length=2, min_length=0)
        out = tuple(_floats(pair, p, f"{key}[{i}]", error) for i, p in enumerate(items))
        if len(out) < spec.min_length:
            raise error(f"{key} must have at least {spec.min_length} pairs, got {value!r}")
        return out
    # strs
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise error(f"{key} must be a list of strings, got {value!r}")
    items = tuple(value)
    bad = [v for v in items if not isinstance(v, str) or not v.strip()]
    if bad:
        raise error(f"{key} must hold non-empty strings, got {bad!r}")
    if len(items) < spec.min_length:
        raise error(f"{key} must have at least {spec.min_length} "
                    f"entr{'y' if spec.min_length == 1 else 'ies'}, got {list(items)!r}")
    return items


def check_fields(obj: Any) -> None:
    """Check and normalise every declared field of a configuration instance in place.

    Called first by the ``__post_init__`` of each declared class; cross-field rules follow
    there. A nested :func:`section` must hold an instance of its class.

    Raises:
        the class's error (:func:`config`): the first field that breaks its rule.
    """
    info = config_info(type(obj))
    for f, decl in _declared(type(obj)):
        key = f"{info.key}.{f.name}"
        value = getattr(obj, f.name)
        if isinstance(decl, Section):
            if not isinstance(value, decl.cls):
                name = decl.cls.__name__
                article = "an" if name[0] in "AEIOU" else "a"
                raise info.error(f"{key} must be {article} {name}, got "
                                 f"{type(value).__name__}: {value!r}")
            continue
        object.__setattr__(obj, f.name, check_value(decl, value, key, info.error))


# ------------------------------------------------------------------------ mappings


def from_mapping(cls: type, data: Any, *, source: str = "mapping") -> Any:
    """Build a declared configuration from a (nested) mapping, e.g. a YAML section.

    Missing keys take their defaults; a nested section may be a mapping, an instance or
    ``None`` (its defaults). ``source`` names where the data came from in messages.

    Raises:
        the class's error: ``data`` is not a mapping, an unknown key (the message lists the
        known ones), or a value breaking its rule.
    """
    info = config_info(cls)
    if not isinstance(data, Mapping):
        raise info.error(f"{info.key} in {source} must be a mapping, got {data!r}")
    fields = dict(_declared(cls))
    by_name = {f.name: decl for f, decl in fields.items()}
    unknown = sorted(set(data) - set(by_name), key=str)
    if unknown:
        raise info.error(f"unknown key(s) {unknown} in {info.key} ({source}); "
                         f"known: {list(by_name)}")
    kwargs = {}
    for name, value in data.items():
        decl = by_name[name]
        if isinstance(decl, Section):
            if value is None:
                continue
            if isinstance(value, Mapping):
                value = from_mapping(decl.cls, value, source=source)
        kwargs[name] = value
    return cls(**kwargs)


def to_mapping(obj: Any) -> dict[str, Any]:
    """The nested mapping of a configuration instance (tuples as lists, for YAML/JSON)."""
    out: dict[str, Any] = {}
    for f, decl in _declared(type(obj)):
        value = getattr(obj, f.name)
        if isinstance(decl, Section):
            out[f.name] = to_mapping(value)
        elif isinstance(value, tuple):
            out[f.name] = [list(v) if isinstance(v, tuple) else v for v in value]
        else:
            out[f.name] = value
    return out


def read_yaml(path: str | Path, error: type[Exception], what: str) -> Any:
    """The document of a YAML file, ``{}`` when it is empty.

    Raises ``error`` naming ``what`` and the path when the file cannot be read
    ("cannot read <what> '<path>': ...") or is not valid YAML ("<what> '<path>' is not valid
    YAML: ...").
    """
    import yaml  # local import: only needed for files

    where = repr(str(path))
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise error(f"cannot read {what} {where}: {exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{what} {where} is not valid YAML: {exc}") from exc
    return {} if data is None else data


def load_section(cls: type, path: str | Path, section: str, *, required: bool = True) -> Any:
    """Read the top-level key ``section`` of a YAML file as a ``cls`` (:func:`from_mapping`).

    With ``required=False`` a file without that key is read from its top level.

    Raises:
        the class's error: the file cannot be read or holds no mapping, the section is
        missing (``required``) or not a mapping, or a value breaks its rule.
    """
    info = config_info(cls)
    where = repr(str(path))
    data = read_yaml(path, info.error, f"{info.title} file")
    if not isinstance(data, Mapping):
        raise info.error(f"{info.title} file {where} must hold a mapping")
    if section in data:
        data = data[section]
        data = {} if data is None else data
    elif required:
        raise info.error(f"{info.title} file {where} has no top-level key {section!r}")
    return from_mapping(cls, data, source=where)


# ------------------------------------------------------------------- flat (ROS) names


@dataclasses.dataclass(frozen=True)
class FlatField:
    """One value field under its flat dotted name (a ROS parameter of a node).

    ``path`` is the attribute path from the root class (``("sim", "initial", "phi_rad")``);
    ``default`` is the root default's value, ``None`` already spelled as ``spec.ros_none``.
    """

    name: str
    path: tuple[str, ...]
    spec: Spec
    default: Any


def flat_fields(cls: type, *, ros_only: bool = True) -> list[FlatField]:
    """The value fields of ``cls`` under flat dotted names, in declaration order.

    Nested sections contribute ``<prefix><name>`` (prefix: the section's ``ros_prefix``,
    default ``"<field>."``). With ``ros_only`` (the ROS parameters) fields declared
    ``ros=False`` and the sections' ``ros_skip`` names are left out, and a default ``None``
    is spelled ``ros_none``.

    Raises:
        TypeError: a ROS parameter may be ``None`` but declares no ``ros_none`` spelling.
    """
    out: list[FlatField] = []

    def walk(c: type, obj: Any, prefix: str, path: tuple[str, ...], skip: tuple[str, ...]):
        for f, decl in _declared(c):
            value = getattr(obj, f.name)
            if ros_only and f.name in skip:
                continue
            if isinstance(decl, Section):
                pre = decl.ros_prefix if decl.ros_prefix is not None else f"{f.name}."
                inner = tuple(s[len(f.name) + 1:] for s in skip if s.startswith(f.name + "."))
                if ros_only:
                    inner += decl.ros_skip
                walk(decl.cls, value, prefix + pre, path + (f.name,), inner)
                continue
            if ros_only and not decl.ros:
                continue
            name = f"{prefix}{f.name}"
            if ros_only and decl.nullable and decl.ros_none is None:
                raise TypeError(f"{c.__name__}.{f.name} (parameter {name!r}) may be None: "
                                "declare how None is spelled (ros_none=...)")
            default = decl.ros_none if value is None and ros_only else value
            out.append(FlatField(name, path + (f.name,), decl, default))

    walk(cls, cls(), "", (), ())
    return out


def from_flat(cls: type, values: Mapping[str, Any], *, source: str = "parameters") -> Any:
    """Build ``cls`` from values by flat name (:func:`flat_fields`), through :func:`from_mapping`.

    A value equal to its field's ``ros_none`` spelling becomes ``None``; missing names take
    their defaults.

    Raises:
        the class's error: an unknown name, or a value breaking its rule.
    """
    info = config_info(cls)
    flat = {ff.name: ff for ff in flat_fields(cls)}
    unknown = sorted(set(values) - set(flat))
    if unknown:
        raise info.error(f"unknown parameter(s) {unknown} in {source}; known: {list(flat)}")
    nested: dict[str, Any] = {}
    for name, value in values.items():
        ff = flat[name]
        spec = ff.spec
        if spec.nullable and spec.ros_none is not None and _same(value, spec.ros_none):
            value = None
        node = nested
        for part in ff.path[:-1]:
            node = node.setdefault(part, {})
        node[ff.path[-1]] = value
    return from_mapping(cls, nested, source=source)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b or (
        _is_number(a) and _is_number(b) and float(a) == float(b))


# ------------------------------------------------------------------------ YAML text


def format_yaml_value(value: Any) -> str:
    """A value as YAML flow text that PyYAML and rcl read back to the same value.

    Floats always carry a ``.`` (``1.0``, ``1.0e-10``: PyYAML reads ``1e-10`` as a
    string); ``None`` is ``null``; strings are quoted only where plain text would be read
    as something else.
    """
    if value is None:
        return "null"
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (numbers.Integral, np.integer)):
        return str(int(value))
    if isinstance(value, (numbers.Real, np.floating)):
        text = repr(float(value))
        if "e" in text:
            mant, exp = text.split("e")
            if "." not in mant:
                mant += ".0"
            text = f"{mant}e{exp}"
        elif "." not in text and text not in ("inf", "-inf", "nan"):
            text += ".0"
        return text
    if isinstance(value, str):
        return _yaml_str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_yaml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as YAML")


def _yaml_str(s: str) -> str:
    import yaml  # local import: only needed to write files

    special = set(":#,[]{}&*!|>'\"%@`")
    if s and not (set(s) & special) and s.strip() == s:
        try:
            if yaml.safe_load(s) == s:
                return s
        except yaml.YAMLError:
            pass
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def describe(spec: Spec, *, none_text: str = "null") -> str:
    """The comment of a value: ``[unit] range; what None means; description``."""
    head = " ".join(p for p in (f"[{spec.unit}]" if spec.unit else "", rule_text(spec)) if p)
    parts = [head] if head else []
    if spec.nullable and spec.none_means:
        parts.append(f"{none_text} = {spec.none_means}")
    parts.append(spec.description)
    return "; ".join(p for p in parts if p)


def yaml_lines(cls: type, obj: Any, indent: int, column: int,
               skip: tuple[str, ...] = ()) -> list[str]:
    """The commented YAML lines of the fields of ``obj`` (see :func:`yaml_text`)."""
    lines: list[str] = []
    pad = " " * indent
    for f, decl in _declared(cls):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        if isinstance(decl, Section):
            inner = tuple(s[len(f.name) + 1:] for s in skip if s.startswith(f.name + "."))
            lines.extend(commented(f"{pad}{f.name}:", decl.description, column))
            lines.extend(yaml_lines(decl.cls, value, indent + 2, column, inner))
            continue
        lines.extend(commented(f"{pad}{f.name}: {format_yaml_value(value)}", describe(decl),
                               column))
    return lines


def commented(text: str, comment: str, column: int, width: int = 100) -> list[str]:
    """``text`` with ``# comment`` from ``column`` on, wrapped into lines of at most ``width``.

    Continuation lines carry the rest of the comment at the same column (``#   ...``).
    """
    if not comment:
        return [text]
    start = max(column, len(text) + 2)
    room = max(width - start - 2, 30)
    words, lines, line = comment.split(), [], ""
    for w in words:
        if line and len(line) + 1 + len(w) > room:
            lines.append(line)
            line = w
        else:
            line = f"{line} {w}" if line else w
    lines.append(line)
    first = f"{text}{' ' * (start - len(text))}# {lines[0]}"
    return [first] + [f"{' ' * start}#   {rest}" for rest in lines[1:]]


def yaml_text(obj: Any, section: str, *, header: str = "", column: int = 32) -> str:
    """The commented YAML of a configuration instance under the top-level key ``section``.

    ``header`` lines become ``#`` comments at the top; every key carries its description,
    unit and range as a comment starting at ``column``.
    """
    lines = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    lines.append(f"{section}:")
    lines.extend(yaml_lines(type(obj), obj, 2, column))
    return "\n".join(lines) + "\n"
