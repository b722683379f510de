"""ROS 2 parameters of a node from its declared configuration dataclass.

A node's parameters are the value fields of one frozen configuration class declared with
:mod:`snake_model.schema` (``SimulatorNodeConfig``, ``ControllerNodeConfig``, ...), under
their flat dotted names (``robot.m``, ``dt_s``, ``initial.phi_rad``). From that declaration:

* :func:`parameter_specs` gives one :class:`ParamSpec` per parameter: name, ROS default
  (``None`` spelled as the field declares, e.g. ``tau_max_Nm: 0.0``), a
  ``ParameterDescriptor`` (type, description with unit and choices, range, read-only) and
  :meth:`ParamSpec.check`, the field's own rule;
* :func:`declare` declares them on a node, so rclpy rejects an out-of-range value at start-up,
  checks every value and builds the configuration object back through
  :func:`snake_model.schema.from_flat` (the same ``from_mapping`` as the YAML files), and
  installs an on-set callback running the same checks on run-time changes of the writable
  ones (``read_only=False`` fields, when the node applies changes: ``on_change``);
* :func:`ros_parameter_file` and :func:`markdown_table` write the shipped parameter file
  ``config/snake.yaml`` and the tables of ``docs/ros.md`` (``scripts/gen_config.py``);
  :func:`parameter_help` the list that ``--help`` of a node executable prints;
* :func:`read_parameter_file` checks a ROS 2 parameter file the way rcl will read it (so a
  command that passes one to its nodes can refuse it with the file and line, before any node
  starts and fails with a traceback in its log); :func:`check_parameter_file` also checks the
  values each node would get against that node's schema, as :func:`declare` will.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)

from snake_model import schema as sc

__all__ = [
    "ParamSpec",
    "ParameterFileError",
    "ParameterValueError",
    "check_parameter_file",
    "declare",
    "NODE_SECTION",
    "markdown_table",
    "parameter_help",
    "parameter_specs",
    "parameter_values",
    "read_parameter_file",
    "ros_parameter_file",
    "schema_defaults",
]


class ParameterValueError(ValueError):
    """A parameter value breaks its rule; the message names parameter, value and rule."""


class ParameterFileError(ValueError):
    """A ROS 2 parameter file that rcl would refuse; the message names the file and the line."""


_TYPES = {
    "bool": ParameterType.PARAMETER_BOOL,
    "int": ParameterType.PARAMETER_INTEGER,
    "float": ParameterType.PARAMETER_DOUBLE,
    "str": ParameterType.PARAMETER_STRING,
    "floats": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "strs": ParameterType.PARAMETER_STRING_ARRAY,
}
#: Open ends of descriptor ranges (rclpy ranges are always two-sided).
_FLOAT_END = 1e300
_INT_END = 2**62


def _ros_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: its flat name, ROS default and the declared rule of its field."""

    name: str
    default: Any
    spec: sc.Spec

    @property
    def read_only(self) -> bool:
        """Whether ``ros2 param set`` is refused (the field's ``read_only``)."""
        return self.spec.read_only

    @property
    def meaning(self) -> str:
        """Description with unit and what the ROS spelling of None means."""
        s = self.spec
        text = s.description + (f" [{s.unit}]" if s.unit else "") + "."
        if s.nullable and s.none_means:
            text += f" {sc.format_yaml_value(s.ros_none)} = {s.none_means}."
        return text

    @property
    def description(self) -> str:
        """The descriptor's text: description with unit, choices, range, None spelling."""
        s = self.spec
        text = s.description + (f" [{s.unit}]" if s.unit else "") + "."
        if s.choices:
            text += f" One of: {', '.join(s.choices)}."
        rule = sc.rule_text(s) if not s.choices else ""
        if rule:
            text += f" Range: {rule}."
        if s.nullable and s.none_means:
            text += f" {sc.format_yaml_value(s.ros_none)} = {s.none_means}."
        return text

    def descriptor(self, *, ranged: bool = True) -> ParameterDescriptor:
        """The ``ParameterDescriptor``: type, description, read-only, inclusive range.

        rclpy ranges are inclusive, so an open bound (``> 0``) is declared as its closed end
        (``from_value = 0.0``) and ``additional_constraints`` gives the real rule.
        ``ranged=False`` leaves out the range and read-only: :func:`declare` declares with
        it, so that the field's own check (:meth:`check`, which names the real rule) runs
        before rclpy's range check (whose message says ``Min: 0.0`` for ``> 0``), and then
        sets the full descriptor.
        """
        s = self.spec
        if s.kind not in _TYPES:
            raise TypeError(f"parameter {self.name!r}: kind {s.kind!r} has no ROS type")
        d = ParameterDescriptor(name=self.name, type=_TYPES[s.kind],
                                description=self.description,
                                read_only=self.read_only and ranged,
                                additional_constraints=sc.rule_text(s))
        if not ranged:
            return d
        low, high, low_open, high_open = s.low, s.high, s.low_open, s.high_open
        if s.nullable and isinstance(s.ros_none, (int, float)):  # the None spelling is valid
            if low is not None and s.ros_none <= low:
                low, low_open = s.ros_none, False
            if high is not None and s.ros_none >= high:
                high, high_open = s.ros_none, False
        # a descriptor range is inclusive: an open end of an integer range is the next
        # integer; an open end of a float range is left to the field's rule (rclpy would
        # refuse only beyond it, with a message that shows the open end as included)
        if s.kind == "int":
            low = None if low is None else low + 1 if low_open else low
            high = None if high is None else high - 1 if high_open else high
        else:
            low = None if low_open else low
            high = None if high_open else high
        if s.kind == "float" and (low is not None or high is not None):
            d.floating_point_range = [FloatingPointRange(
                from_value=float(low if low is not None else -_FLOAT_END),
                to_value=float(high if high is not None else _FLOAT_END), step=0.0)]
        elif s.kind == "int" and (low is not None or high is not None):
            d.integer_range = [IntegerRange(
                from_value=int(low if low is not None else -_INT_END),
                to_value=int(high if high is not None else _INT_END), step=1)]
        return d

    def check(self, value: Any) -> Any:
        """The value (ints accepted for floats, arrays as lists) or ParameterValueError.

        The ROS spelling of None (``spec.ros_none``) is accepted as it is.
        """
        s = self.spec
        label = f"parameter {self.name!r}"
        if s.nullable and s.ros_none is not None:
            try:
                normal = sc.check_value(sc.Spec(kind=s.kind, length=s.length), value, label,
                                        ParameterValueError)
            except ParameterValueError:
                normal = None
            if normal is not None and _ros_value(normal) == _ros_value(s.ros_none):
                return _ros_value(normal)
        return _ros_value(sc.check_value(s, value, label, ParameterValueError))


def parameter_specs(cls: type, *, read_only: bool = False) -> list[ParamSpec]:
    """The ROS parameters of a declared configuration class, in declaration order.

    With ``read_only`` every parameter is read-only, whatever its field declares (a node that
    does not apply changes at run time: :func:`declare` without ``on_change``).
    """
    return [ParamSpec(f.name, _ros_value(f.default),
                      dataclasses.replace(f.spec, read_only=True) if read_only else f.spec)
            for f in sc.flat_fields(cls)]


def schema_defaults(specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Default values of a list of parameters, by name."""
    return {s.name: s.default for s in specs}


def parameter_values(config: Any) -> dict[str, Any]:
    """The ROS parameter values of a configuration instance, by flat name (None spelled)."""
    out = {}
    for f in sc.flat_fields(type(config)):
        value = config
        for part in f.path:
            value = getattr(value, part)
        out[f.name] = _ros_value(f.spec.ros_none if value is None else value)
    return out


def declare(node, cls: type, *,
            on_change: Callable[[Any, Any], None] | None = None) -> Any:
    """Declare the parameters of ``cls`` on ``node``; return the configuration they give.

    Each value is checked by its field's rule (:meth:`ParamSpec.check`), then the object is
    built with :func:`snake_model.schema.from_flat`, which runs the class's own checks
    (cross-field rules included).

    Run-time changes: the fields declared ``read_only=False`` are writable when ``on_change``
    is given (without it every parameter is read-only: nothing would apply a change). An
    on-set callback runs the same two checks on the changed values and refuses a change that
    breaks either, with the message as the reason (rclpy then sets nothing); once rclpy has
    set an accepted change, a post-set callback calls ``on_change(old, new)`` with the
    configuration objects before and after it.

    A parameter is declared with its type but without its range (``descriptor(ranged=False)``),
    its value checked by the field's rule, and then given its full descriptor (range,
    read-only) with ``set_descriptor``: so a value out of range is refused with the field's
    own message (``parameter 'control_period_s' must be > 0, got -0.01``), not rclpy's range
    message, which gives an open bound as ``Min: 0.0``.

    Raises:
        ParameterValueError: a value breaks its field's rule (rclpy raises its own
            exception for a value of the wrong type);
        the class's error: the values together break a rule of the class.
    """
    specs = parameter_specs(cls, read_only=on_change is None)
    by_name = {s.name: s for s in specs}
    values: dict[str, Any] = {}
    for spec in specs:
        param = node.declare_parameter(spec.name, spec.default, spec.descriptor(ranged=False))
        values[spec.name] = spec.check(param.value)
        node.set_descriptor(spec.name, spec.descriptor())
    source = f"the parameters of node {node.get_name()!r}"
    config = sc.from_flat(cls, values, source=source)
    current = [config]

    def changed_config(params) -> tuple[dict[str, Any], Any]:
        """The values and the configuration with ``params`` applied (raises ValueError)."""
        changed = dict(values)
        for p in params:
            spec = by_name.get(p.name)
            if spec is not None:
                changed[p.name] = spec.check(p.value)
        return changed, sc.from_flat(cls, changed, source=source)

    def on_set(params) -> SetParametersResult:
        if not any(p.name in by_name for p in params):
            return SetParametersResult(successful=True)  # rclpy's own (use_sim_time, ...)
        try:
            changed_config(params)
        except ValueError as exc:  # ParameterValueError and the class's errors
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def post_set(params) -> None:
        if not any(p.name in by_name for p in params):
            return
        changed, new = changed_config(params)  # accepted by on_set: it passes again
        old = current[0]
        values.update(changed)
        current[0] = new
        on_change(old, new)

    node.add_on_set_parameters_callback(on_set)
    if on_change is not None:
        node.add_post_set_parameters_callback(post_set)
    return config


# ------------------------------------------------------------------------ file text


def _nest(specs: Sequence[ParamSpec]) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    for s in specs:
        parts = s.name.split(".")
        node = tree
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = s
    return tree


def _tree_lines(tree: Mapping[str, Any], indent: int, column: int) -> list[str]:
    lines = []
    pad = " " * indent
    for key, item in tree.items():
        if isinstance(item, Mapping):
            lines.append(f"{pad}{key}:")
            lines.extend(_tree_lines(item, indent + 2, column))
            continue
        comment = sc.describe(item.spec, none_text=sc.format_yaml_value(item.spec.ros_none))
        if item.spec.kind == "strs":
            lines.extend(sc.commented(f"{pad}{key}:", comment, column))
            lines.extend(f"{pad}  - {sc.format_yaml_value(v)}" for v in item.default)
            continue
        lines.extend(sc.commented(f"{pad}{key}: {sc.format_yaml_value(item.default)}", comment,
                                  column))
    return lines


#: The section of a node in the shipped parameter file: ``/**/NAME`` is the node ``NAME`` in
#: any namespace (a plain ``NAME:`` is ``/NAME`` only, lost under ``-r __ns:=/snake1``).
NODE_SECTION = "/**/{}"


def ros_parameter_file(nodes: Mapping[str, type], *, shared_prefix: str = "robot.",
                       omit: Mapping[str, Sequence[str]] | None = None, header: str = "",
                       column: int = 36, section: str = NODE_SECTION) -> str:
    """A ROS 2 parameter file of the declared defaults of several nodes.

    Parameters whose names start with ``shared_prefix`` go once into the ``/**`` section
    (taken from the first node; every node must declare the same ones); the others into
    a section per node, keyed ``section.format(name)`` (:data:`NODE_SECTION`: any namespace).
    ``omit`` lists per node parameters left out of the file.
    Every key carries its description, unit and range as a comment.

    Raises:
        ValueError: the nodes disagree on a shared parameter.
    """
    omit = omit or {}
    lines = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    shared: list[ParamSpec] | None = None
    sections = []
    for node, cls in nodes.items():
        specs = [s for s in parameter_specs(cls) if s.name not in omit.get(node, ())]
        mine = [s for s in specs if s.name.startswith(shared_prefix)]
        if shared is None:
            shared = mine
        elif mine != shared:
            raise ValueError(f"node {node!r} declares other {shared_prefix}* parameters")
        sections.append((node, [s for s in specs if not s.name.startswith(shared_prefix)]))
    if shared:
        lines += ["", "/**:", "  ros__parameters:"]
        lines += _tree_lines(_nest(shared), 4, column)
    for node, specs in sections:
        lines += ["", f"{section.format(node)}:", "  ros__parameters:"]
        lines += _tree_lines(_nest(specs), 4, column)
    return "\n".join(lines) + "\n"


def markdown_table(specs: Sequence[ParamSpec]) -> str:
    """A Markdown table (parameter, default, range, meaning) of some parameters."""

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    rows = ["| parameter | default | range | meaning |", "|---|---|---|---|"]
    for s in specs:
        rule = " / ".join(f"`{c}`" for c in s.spec.choices) if s.spec.choices else \
            sc.rule_text(s.spec)
        default = sc.format_yaml_value(s.default)
        meaning = s.meaning + ("" if s.read_only else " Writable at run time.")
        rows.append(f"| `{s.name}` | `{cell(default)}` | {cell(rule)} | {cell(meaning)} |")
    return "\n".join(rows) + "\n"


def parameter_help(specs: Sequence[ParamSpec], *, width: int = 100) -> str:
    """The parameters as ``--help`` lists them: ``  name: default`` (YAML, as a parameter file
    spells it), then ``[unit] range; description`` indented and wrapped to ``width``."""
    import textwrap

    lines = []
    for s in specs:
        lines.append(f"  {s.name}: {sc.format_yaml_value(s.default)}"
                     + ("" if s.read_only else " (writable at run time)"))
        text = sc.describe(s.spec, none_text=sc.format_yaml_value(s.spec.ros_none))
        lines += textwrap.wrap(text, width, initial_indent=" " * 6, subsequent_indent=" " * 6,
                               break_on_hyphens=False)
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ parameter files

_PARAMS_KEY = "ros__parameters"
_RCL_BOOLS = {"true", "false", "yes", "no", "on", "off"}


def _rcl_type(node) -> str:
    """The type rcl gives a plain YAML scalar: bool, int, float or str (quoted: str)."""
    if node.style in ("'", '"'):
        return "str"
    text = node.value
    if text.lower() in _RCL_BOOLS:
        return "bool"
    try:
        int(text, 10)
        return "int"
    except ValueError:
        pass
    try:
        float(text)
        return "float"
    except ValueError:
        pass
    if text.lower() in (".inf", "-.inf", "+.inf", ".nan"):
        return "float"
    return "str"


def _kind(node) -> str:
    import yaml

    if isinstance(node, yaml.MappingNode):
        return "mapping"
    if isinstance(node, yaml.SequenceNode):
        return "list"
    return f"value {node.value!r}"


def read_parameter_file(path, *, lines: dict[tuple[str, str], int] | None = None
                        ) -> dict[str, dict[str, Any]]:
    """Check a ROS 2 parameter file as rcl reads it; its values by node name and flat name.

    (:func:`check_parameter_file` also checks the values against the nodes' schemas.)

    The file must be YAML whose top level maps node names (``controller``, ``/**``,
    ``/**/controller``, or namespaces nesting node names) to ``ros__parameters:``, which maps
    parameter names (nested at their dots) to a value: a bool, integer, float or string, or
    a list of values of one of those types.

    Returns ``{node key: {parameter name: value}}`` (node keys joined with ``/``, values as
    PyYAML reads them). ``lines``, when given, receives the line (1-based) of each key:
    ``lines[(node key, parameter name)]``.

    Raises:
        ParameterFileError: unreadable file, YAML syntax error, a file rcl would refuse, or
            an empty one (rcl reads it as no parameters at all: never what was meant); the
            one-line message names the file and the line.
    """
    out, found, _ = _read_parameter_file(path)
    if lines is not None:
        lines.update(found)
    return out


def _read_parameter_file(path) -> tuple[dict[str, dict[str, Any]], dict[tuple[str, str], int],
                                         dict[tuple[str, str], Any]]:
    """:func:`read_parameter_file`, the line (1-based) of each ``(node key, name)`` and the type
    rcl gives its value (:func:`_rcl_type`; a list of them for a list)."""
    from pathlib import Path

    import yaml

    path = Path(path)
    where = f"parameter file {str(path)!r}"
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterFileError(f"{where}: cannot read it: {exc}") from None

    def fail(node, problem: str):
        raise ParameterFileError(f"{where}, line {node.start_mark.line + 1}: {problem}")

    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f", line {mark.line + 1}" if mark is not None else ""
        problem = " ".join(p for p in (exc.context, exc.problem) if p)
        raise ParameterFileError(f"{where}{line}: YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise ParameterFileError(f"{where}: YAML syntax error: {exc}") from None
    expected = f"node names mapping to '{_PARAMS_KEY}:'"
    if root is None:
        raise ParameterFileError(f"{where}: the file is empty; expected {expected}")
    if not isinstance(root, yaml.MappingNode):
        fail(root, f"the top level must be {expected}, got a {_kind(root)}")

    out: dict[str, dict[str, Any]] = {}
    lines: dict[tuple[str, str], int] = {}
    rcl_types: dict[tuple[str, str], Any] = {}

    def key_of(node) -> str:
        if not isinstance(node, yaml.ScalarNode) or not node.value:
            fail(node, f"a key must be a non-empty name, got a {_kind(node)}")
        return node.value

    def parameters(mapping, prefix: str, values: dict[str, Any], node: str) -> None:
        for key_node, value in mapping.value:
            name = prefix + key_of(key_node)
            if isinstance(value, yaml.MappingNode):
                parameters(value, name + ".", values, node)
                continue
            lines[(node, name)] = key_node.start_mark.line + 1
            if isinstance(value, yaml.SequenceNode):
                types = []
                for item in value.value:
                    if not isinstance(item, yaml.ScalarNode):
                        fail(item, f"parameter {name!r}: a list holds values only, "
                                   f"got a {_kind(item)}")
                    types.append(_rcl_type(item))
                if len(set(types)) > 1:
                    fail(value, f"parameter {name!r}: the values of a list must have one "
                                f"type, got {', '.join(sorted(set(types)))}")
                rcl_types[(node, name)] = types
            elif value.value == "" and value.style is None:
                fail(key_node, f"parameter {name!r} has no value")
            else:
                rcl_types[(node, name)] = _rcl_type(value)
            values[name] = yaml.safe_load(yaml.serialize(value))

    sections = [0]  # ros__parameters sections read so far

    def names(mapping, prefix: str) -> None:
        for key_node, value in mapping.value:
            key = key_of(key_node)
            if key == _PARAMS_KEY:
                if not prefix:
                    fail(key_node, f"'{_PARAMS_KEY}' must be under a node name "
                                   "(e.g. 'controller:' or '/**:')")
                if not isinstance(value, yaml.MappingNode):
                    fail(value, f"{prefix}: '{_PARAMS_KEY}' must map parameter names to "
                                f"values, got a {_kind(value)}")
                parameters(value, "", out.setdefault(prefix, {}), prefix)
                sections[0] += 1
                continue
            node = f"{prefix}/{key}" if prefix else key
            if not isinstance(value, yaml.MappingNode) or not value.value:
                got = "nothing" if isinstance(value, yaml.ScalarNode) and value.value == "" \
                    else f"a {_kind(value)}"
                if prefix:  # a parameter straight under a node name
                    fail(key_node, f"{key!r} under {prefix!r} is not in a '{_PARAMS_KEY}:' "
                                   f"section (got {got}); write '{prefix}:', then "
                                   f"'  {_PARAMS_KEY}:', then the parameters")
                fail(key_node, f"top-level key {key!r} must be a node name holding "
                               f"'{_PARAMS_KEY}:', got {got}")
            before = sections[0]
            names(value, node)
            if sections[0] == before:
                fail(key_node, f"{node!r} holds no '{_PARAMS_KEY}:'")

    names(root, "")
    return out, lines, rcl_types


#: The rcl type each schema kind needs (rclpy does not convert an integer to a double).
_KIND_RCL = {"float": "float", "int": "int", "bool": "bool", "str": "str", "floats": "float",
             "strs": "str"}
_RCL_NAMES = {"float": "a float", "int": "an integer", "bool": "a bool", "str": "a string"}


def _as_rcl_reads(spec: ParamSpec, value: Any, rcl: Any) -> Any:
    """The value as rcl gives it to the node (PyYAML reads ``1e-10`` as a string, rcl as a
    double), or ParameterValueError when rcl's type is not the parameter's (rclpy refuses an
    integer for a double parameter: ``control_period_s: 1`` must be ``1.0``)."""
    want = _KIND_RCL.get(spec.spec.kind)
    items = rcl if isinstance(rcl, list) else [rcl]
    if want is not None and items and any(t != want for t in items):
        got = next(t for t in items if t != want)
        hint = " (write 1.0, not 1)" if want == "float" and got == "int" else ""
        raise ParameterValueError(
            f"parameter {spec.name!r} must be {_RCL_NAMES[want]}{hint}, got {value!r}, which "
            f"rcl reads as {_RCL_NAMES.get(got, got)}")

    def one(v: Any, t: str) -> Any:
        if t == "float" and isinstance(v, str):
            return float(v.lower().replace(".inf", "inf").replace(".nan", "nan"))
        if t == "str" and v is None:
            return "null"  # rcl takes the plain text
        return v

    if isinstance(rcl, list):
        return [one(v, t) for v, t in zip(value, rcl, strict=True)]
    return one(value, rcl)


def _node_key_pattern(key: str):
    """The node names a parameter file's node key applies to, as a regex of rcl's rules:
    ``/**`` any number of namespace levels, ``*`` one name; a key without a leading ``/``
    is taken from the root (``controller`` is ``/controller``)."""
    import re

    parts = []
    for token in ("/" + key.lstrip("/")).split("/")[1:]:
        if token == "**":
            parts.append("(/[^/]+)*")
        else:
            parts.append("/" + ".*".join(re.escape(p) for p in token.split("*"))
                         .replace(".*", "[^/]*"))
    return re.compile("".join(parts))


def check_parameter_file(path, nodes: Mapping[str, type]) -> dict[str, dict[str, Any]]:
    """:func:`read_parameter_file`, then the values of each node against its schema.

    ``nodes`` maps the fully qualified name of each node that will get the file
    (``/simulator``, or ``simulator`` for the root namespace) to its configuration class
    (``SimulatorNodeConfig``, ...). Every section that applies to a node (``/**``, its name,
    ``/**/name``, ... in file order, later ones winning as in rcl) gives it values; each of
    the node's declared parameters is checked for the type rcl gives it (an integer for a
    float parameter is refused, as rclpy refuses it) and by its field's rule
    (:meth:`ParamSpec.check`, as :func:`declare` does at the node's start), then the values
    together by the class (:func:`snake_model.schema.from_flat`: cross-field rules). Names a
    node does not declare are left alone (rcl ignores them too: ``/**`` holds the parameters
    of several nodes).

    Returns:
        the values per node name, as the checks took them.

    Raises:
        ParameterFileError: as :func:`read_parameter_file`, or a value that breaks a rule:
            one line naming the file, the line, the node, the parameter, the value and the
            rule (``parameter file 'f.yaml', line 7, node 'simulator': parameter
            'control_period_s' must be > 0, got -0.01``).
    """
    values, lines, rcl_types = _read_parameter_file(path)
    where = f"parameter file {str(path)!r}"
    out: dict[str, dict[str, Any]] = {}
    for node_name, cls in nodes.items():
        fqn = "/" + node_name.lstrip("/")
        specs = {s.name: s for s in parameter_specs(cls)}
        mine: dict[str, Any] = {}
        for key, section in values.items():
            if not _node_key_pattern(key).fullmatch(fqn):
                continue
            for name, value in section.items():
                spec = specs.get(name)
                if spec is None:
                    continue
                at = f"{where}, line {lines[(key, name)]}, node {node_name.lstrip('/')!r}"
                try:
                    mine[name] = spec.check(_as_rcl_reads(spec, value, rcl_types[(key, name)]))
                except ParameterValueError as exc:
                    raise ParameterFileError(f"{at}: {exc}") from None
        node = node_name.lstrip("/")
        try:
            sc.from_flat(cls, mine, source=f"{where} (node {node!r})")
        except ValueError as exc:
            raise ParameterFileError(f"{where}, node {node!r}: {exc}") from None
        out[node_name] = mine
    return out
