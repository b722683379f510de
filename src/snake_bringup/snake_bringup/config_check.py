"""``snake-bringup --config``: refuse a key no node uses, and report where each value comes from.

rclpy ignores a parameter-file key that the node does not declare, so a typo
(``modle: coulomb``, ``control_perod_s: 0.01``) or a file cut short at a line end used to run
on with the defaults, without a word. Before any node starts, :func:`check_config` reads the
file as rcl will (:func:`snake_node_kit.params.read_parameter_file`) and refuses, with one line
naming the file, the line and the key, every key of a section naming a node (``controller:``,
``/**/controller:``, ``/ns/controller:``) that the node does not declare, every key of a shared
section (``/**:``) that no node of the suite declares, and a section that matches no node of
the suite. :func:`config_report` prints, per node that would start, each parameter's value
and whether it comes from the file (with its line), from snake-bringup's own ``-p`` or from
the default (``snake-bringup --print-config``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from snake_model import schema as sc
from snake_node_kit.overrides import (
    check_file_sections,
    command_line_entries,
    effective_values,
    is_rclpy_parameter,
    section_matches,
)
from snake_node_kit.params import ParamSpec, parameter_specs

__all__ = ["check_config", "config_report", "suite_specs"]


def suite_specs() -> dict[str, list[ParamSpec]]:
    """The parameters of every node of the suite, by node name."""
    from snake_controller.node_config import ControllerNodeConfig, ManipulabilityNodeConfig
    from snake_sim.node_config import SimulatorNodeConfig
    from snake_tools.foxglove_config import FoxgloveNodeConfig
    from snake_tools.recorder_config import RecorderNodeConfig

    classes = {"simulator": SimulatorNodeConfig, "controller": ControllerNodeConfig,
               "manipulability": ManipulabilityNodeConfig, "recorder": RecorderNodeConfig,
               "foxglove": FoxgloveNodeConfig}
    return {name: parameter_specs(cls) for name, cls in classes.items()}


def check_config(config: Path, started: Sequence[str], namespace: str = "") -> None:
    """Refuse the keys of ``config`` that the nodes ``started`` (names, in ``namespace``)
    and the rest of the suite would not use (module doc).

    Raises:
        snake_node_kit.params.ParameterFileError: a file rcl would refuse;
        snake_node_kit.params.ParameterValueError: an unknown key or section (one line).
    """
    specs = suite_specs()
    prefix = namespace.rstrip("/")
    entries = command_line_entries(["--ros-args", "--params-file", str(config)])
    nodes = {f"{prefix}/{name}": {s.name for s in specs[name]} for name in started}
    suite = {f"{prefix}/{name}": {s.name for s in s_list} for name, s_list in specs.items()}
    check_file_sections(entries, nodes, suite)


def config_report(argvs: Mapping[str, Sequence[str]], namespace: str = "") -> str:
    """Per node (name -> its command line), every parameter with its value and its source:
    ``parameter file 'F', line N``, ``-p ...`` or ``default``."""
    specs = suite_specs()
    prefix = namespace.rstrip("/")
    out = []
    for name, argv in argvs.items():
        fqn = f"{prefix}/{name}"
        entries = command_line_entries(argv)
        rows = effective_values(entries, fqn, specs[name])
        defaulted = sum(1 for *_, where in rows if where == "default")
        out.append(f"{fqn}: {len(rows) - defaulted} of {len(rows)} parameters given, "
                   f"{defaulted} at their defaults")
        own = {e.name: e for e in entries  # rclpy's own (use_sim_time): the last one wins
               if is_rclpy_parameter(e.name) and section_matches(e.section, fqn)}
        rows += [(e.name, e.value, e.where) for e in own.values()]
        width = max(len(f"{n}: {sc.format_yaml_value(v)}") for n, v, _ in rows) + 2
        for n, value, where in rows:
            text = f"{n}: {sc.format_yaml_value(value)}"
            out.append(f"  {text.ljust(width)}# {where}")
    return "\n".join(out) + "\n"
