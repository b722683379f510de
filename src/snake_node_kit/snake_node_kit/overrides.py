"""Where a node's parameters come from, and refusing the ones no node declares.

rcl gives a node the entries of every ``--params-file`` section whose key matches its fully
qualified name (``/**``, ``/**/controller``, ``controller`` = ``/controller``,
``/ns/controller``) and every ``-p name:=value`` (``-p controller:name:=value`` for that
node only), and rclpy silently ignores an entry the node never declares: a misspelled key
(``modle: coulomb``) ran on with the default. This module reads those sources from the
command line itself, so that the suite can tell them apart and refuse a typo:

* :func:`command_line_entries` parses the ROS arguments of a command line into
  :class:`Entry` objects (name, value, section, where: file and line, or the ``-p``
  argument);
* :func:`section_matches` matches a section key to a node as rcl does; a section whose last
  part is a wildcard (``/**``, ``/ns/*``) is *shared*, one that ends in a name is *the
  node's own*;
* :func:`check_node_overrides` (every :class:`snake_node_kit.configured.ConfiguredNode` at
  start, the real-time edge for its nodes): a key given to the node that it does not declare
  is an error if it came from the node's own section or ``-p node:key``, or from no section
  at all (``parameter_overrides``); under a shared section it is an error only if no node
  of the suite declares it (the ``/**`` section of config/snake.yaml holds ``robot.*``,
  which the bridge does not declare); rclpy's own parameters (``use_sim_time``,
  ``qos_overrides.*``, ...) are always fine;
* :func:`check_file_sections` does the same for a whole file against a set of nodes before
  any starts (``snake-bringup --config``), also refusing a section that matches none;
* :func:`effective_values` says per parameter whether it comes from a file (and its line),
  from ``-p`` or from the default (``snake-bringup --print-config``, the nodes' debug log).

The suite's nodes are found through the entry-point group :data:`NODES_GROUP` (node name ->
its configuration class), which the node packages declare in their ``setup.cfg``.
Messages are one line: the key, the node, where it was given, and the closest known names
(difflib) or, without a close one, every known name.
"""

from __future__ import annotations

import difflib
import re
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from snake_node_kit.params import ParameterValueError, parameter_specs, read_parameter_file

__all__ = [
    "NODES_GROUP",
    "RCLPY_PARAMETERS",
    "Entry",
    "check_file_sections",
    "check_node_overrides",
    "command_line_entries",
    "effective_values",
    "is_rclpy_parameter",
    "names_a_node",
    "process_arguments",
    "section_matches",
    "set_process_arguments",
    "suite_parameters",
]

#: Entry-point group: node name -> ``module:ConfigClass`` of each node of the suite.
NODES_GROUP = "snake_node_kit.nodes"
#: Parameters rclpy declares on every node itself.
RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service",
                    "start_parameter_event_publisher")
_RCLPY_PREFIXES = ("qos_overrides.",)
#: How many close names a message offers.
_CLOSE = 3

_process_args: list[str] | None = None


def set_process_arguments(args: Sequence[str] | None) -> None:
    """Remember the command line rclpy was initialised with (None: ``sys.argv``)."""
    global _process_args
    _process_args = None if args is None else list(args)


def process_arguments() -> list[str]:
    """The command line rclpy was initialised with (:func:`set_process_arguments`)."""
    return list(sys.argv if _process_args is None else _process_args)


def is_rclpy_parameter(name: str) -> bool:
    """Whether ``name`` is one of rclpy's own parameters (always accepted)."""
    return name in RCLPY_PARAMETERS or name.startswith(_RCLPY_PREFIXES)


@dataclass(frozen=True)
class Entry:
    """One parameter value given on a command line.

    ``section`` is the node key as written (``/**``, ``controller``, ``/**/controller``);
    ``where`` names the source (``parameter file 'x.yaml', line 7`` or ``-p mode:=x``).
    """

    name: str
    value: Any
    section: str
    where: str

    @property
    def own(self) -> bool:
        """Whether the section names a node (rather than a wildcard shared by several)."""
        return names_a_node(self.section)


def _normal(section: str) -> str:
    return section if section.startswith("/") else "/" + section


def names_a_node(section: str) -> bool:
    """Whether a section key ends in a node name (``controller``, ``/**/controller``),
    not in a wildcard (``/**``, ``/ns/*``): a shared section."""
    return _normal(section).rsplit("/", 1)[-1] not in ("*", "**")


def section_matches(section: str, fqn: str) -> bool:
    """Whether rcl applies the section ``section`` of a parameter file to the node ``fqn``
    (``/ns/name``): ``**`` matches any number of name parts, ``*`` exactly one, a key
    without a leading ``/`` is taken from the root (``controller`` = ``/controller``)."""
    pattern = ""
    for part in _normal(section).split("/")[1:]:
        pattern += "(/[^/]+)*" if part == "**" else "/[^/]+" if part == "*" else \
            "/" + re.escape(part)
    return re.fullmatch(pattern, fqn) is not None


def _ros_segments(argv: Sequence[str]) -> Iterable[list[str]]:
    """The ``--ros-args ... [--]`` parts of a command line."""
    inside, part = False, []
    for arg in argv:
        if arg == "--ros-args":
            if inside:
                yield part
            inside, part = True, []
        elif inside and arg == "--":
            yield part
            inside, part = False, []
        elif inside:
            part.append(arg)
    if inside:
        yield part


def command_line_entries(argv: Sequence[str]) -> list[Entry]:
    """Every parameter value that the ROS arguments of ``argv`` give, in command-line order:
    the entries of each ``--params-file`` (read with
    :func:`snake_node_kit.params.read_parameter_file`, so a file rcl would refuse raises its
    :class:`~snake_node_kit.params.ParameterFileError`) and each ``-p`` / ``--param``.
    ``-p name:=value`` is in section ``/**``, ``-p node:name:=value`` in section ``node``."""
    import yaml

    out: list[Entry] = []
    for segment in _ros_segments(argv):
        args = iter(segment)
        for arg in args:
            if arg == "--params-file":
                path = next(args, None)
                if path is None:
                    break
                lines: dict[tuple[str, str], int] = {}
                sections = read_parameter_file(path, lines=lines)
                where = f"parameter file {path!r}"
                for section, values in sections.items():
                    out.extend(Entry(name, value, section,
                                     f"{where}, line {lines[(section, name)]}")
                               for name, value in values.items())
            elif arg in ("-p", "--param"):
                rule = next(args, None)
                if rule is None or ":=" not in rule:
                    continue
                target, text = rule.split(":=", 1)
                section, _, name = target.rpartition(":")
                try:
                    value = yaml.safe_load(text)
                except yaml.YAMLError:
                    value = text
                out.append(Entry(name, value, section or "/**", f"-p {rule}"))
    return out


def suite_parameters() -> dict[str, set[str]]:
    """The parameter names of every node of the suite that is installed, by node name (the
    entry-point group :data:`NODES_GROUP`)."""
    from importlib.metadata import entry_points

    out: dict[str, set[str]] = {}
    for ep in entry_points(group=NODES_GROUP):
        try:
            cls = ep.load()
        except ImportError:
            continue
        out.setdefault(ep.name, set()).update(s.name for s in parameter_specs(cls))
    return out


_SUITE = "no node of the suite"


def _unknown(name: str, entry: Entry | None, owner: str, known: Iterable[str]) -> str:
    """``node '/controller' has no parameter 'x' (where); did you mean 'y'?`` (``owner``: a
    node's name, or :data:`_SUITE`)."""
    known = sorted(set(known))
    where = "" if entry is None else f" ({entry.where}, section {entry.section!r})"
    close = difflib.get_close_matches(name, known, n=_CLOSE, cutoff=0.6)
    hint = (f"did you mean {' or '.join(repr(c) for c in close)}?" if close
            else f"known: {', '.join(known)}")
    has = "has a" if owner == _SUITE else "has no"
    return f"{owner} {has} parameter {name!r}{where}; {hint}"


def check_node_overrides(node, declared: Iterable[str], argv: Sequence[str] | None = None,
                         suite: Callable[[], Mapping[str, set[str]]] = suite_parameters
                         ) -> None:
    """Refuse what ``node`` was given but does not declare (see the module doc).

    ``declared`` are the node's own parameter names; ``argv`` the command line to tell the
    sections apart (default :func:`process_arguments`, plus the node's own ``cli_args``);
    ``suite()`` the parameter names of every node of the suite, read only when needed.

    Raises:
        ParameterValueError: one line naming every unknown key, where it was given, the
            node and the closest known names.
    """
    declared = set(declared)
    given = [name for name in getattr(node, "_parameter_overrides", {})
             if name not in declared and not is_rclpy_parameter(name)]
    if not given:
        return
    fqn = node.get_fully_qualified_name()
    if argv is None:
        argv = process_arguments()
    entries = [e for e in command_line_entries(argv) if section_matches(e.section, fqn)]
    problems = []
    suite_names: set[str] | None = None
    for name in given:
        mine = [e for e in entries if e.name == name]
        own = [e for e in mine if e.own]
        if own or not mine:
            problems.append(_unknown(name, own[0] if own else None, f"node {fqn!r}", declared))
            continue
        if suite_names is None:
            suite_names = set().union(*suite().values(), declared)
        if name not in suite_names:
            problems.append(_unknown(name, mine[0], _SUITE, suite_names))
    if problems:
        raise ParameterValueError("; ".join(problems))


def check_file_sections(entries: Sequence[Entry], nodes: Mapping[str, Iterable[str]],
                        suite: Mapping[str, Iterable[str]] | None = None) -> None:
    """Refuse entries that no node will use, before any node starts.

    ``nodes`` maps the fully qualified name of each node that will get the entries to its
    parameter names; ``suite`` the names of every node of the suite (default: ``nodes``).
    An entry of a section that ends in a node name must be declared by every node it
    matches, and the section must match one of them (or a node of ``suite``); an entry of
    a shared section must be declared by some node.

    Raises:
        ParameterValueError: one line per problem joined by ``; `` (file, line, key, node,
            closest names).
    """
    nodes = {fqn: set(names) for fqn, names in nodes.items()}
    suite_sets = {("/" + k.lstrip("/")): set(v) for k, v in (suite or {}).items()}
    everything = set().union(*nodes.values(), *suite_sets.values())
    problems = []
    for e in entries:
        if is_rclpy_parameter(e.name):
            continue
        if not e.own:
            if e.name not in everything:
                problems.append(_unknown(e.name, e, _SUITE, everything))
            continue
        matched = [fqn for fqn in nodes if section_matches(e.section, fqn)]
        if not matched:
            matched_suite = [fqn for fqn in suite_sets if section_matches(e.section, fqn)]
            if not matched_suite:
                names = sorted(nodes) + sorted(set(suite_sets) - set(nodes))
                close = difflib.get_close_matches(_normal(e.section), names, n=_CLOSE)
                hint = (f"did you mean {' or '.join(repr(c) for c in close)}?" if close
                        else f"the nodes: {', '.join(names)}")
                problems.append(f"section {e.section!r} ({e.where}) matches no node of the "
                                f"suite; {hint}")
            elif not any(e.name in suite_sets[f] for f in matched_suite):
                problems.append(_unknown(e.name, e, f"node {matched_suite[0]!r}",
                                         suite_sets[matched_suite[0]]))
            continue
        for fqn in matched:
            if e.name not in nodes[fqn]:
                problems.append(_unknown(e.name, e, f"node {fqn!r}", nodes[fqn]))
    if problems:
        seen: dict[str, None] = dict.fromkeys(problems)  # one line per problem, in order
        raise ParameterValueError("; ".join(seen))


def effective_values(entries: Sequence[Entry], fqn: str, specs: Sequence[Any]
                     ) -> list[tuple[str, Any, str]]:
    """``(name, value, source)`` of each parameter of ``specs``
    (:class:`snake_node_kit.params.ParamSpec`) for node ``fqn``: the value rcl gives it and
    where it comes from (an entry's ``where``, or ``default``).

    Precedence as rcl's (measured with rclpy 7.1): rcl keeps one table per section key, in
    the order each key first appears over the whole command line (every parameter file and
    ``-p``, a plain ``-p`` being ``/**`` and ``-p node:name`` the key ``node``); a later value
    under a key replaces the earlier one, and a key that first appears later overrides the
    ones before it. So a plain ``-p`` after the shipped file (which opens with ``/**``) loses
    to its ``/**/simulator`` section, and a ``/**`` section of a later file that the first
    file did not have wins.
    """
    first: dict[str, int] = {}
    for i, e in enumerate(entries):
        first.setdefault(_normal(e.section), i)
    given: dict[str, Entry] = {}
    for e in sorted((e for e in entries if section_matches(e.section, fqn)),
                    key=lambda e: first[_normal(e.section)]):  # stable: order within a key
        given[e.name] = e
    out = []
    for spec in specs:
        e = given.get(spec.name)
        out.append((spec.name, spec.default, "default") if e is None
                   else (spec.name, e.value, e.where))
    return out
