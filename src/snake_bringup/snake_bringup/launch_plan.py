"""What ``ros2 launch snake_bringup snake.launch.py`` starts, from its arguments (no launch import).

The launch file declares :data:`ARGUMENTS`, hands their values (strings, as launch gives them)
to :func:`launch_plan` and turns the :class:`LaunchPlan` into launch_ros actions. Everything a
user can get wrong is checked here, before anything starts, and refused with
:class:`LaunchArgumentError`, one line naming the argument, its value and what it may be.

The overrides a launch argument makes (``mode:=``, ``contact:=``, ``controller:=``, the start
conditions of the simulator) go into parameter dictionaries passed **after** the parameter
file, the way launch_ros applies them: launch_ros writes each dictionary into a parameter file
of its own, given after ``config:=``'s, under the node's full name (``/snake1/simulator``).

Which file wins is decided by rcl per node section, in the order the sections first appear
over all files: a later value of a section seen before replaces the earlier one, and a section
that comes later overrides the ones before it. A dictionary for a node without a name of its
own (``snake-realtime`` holds three nodes, so it gets no ``__node`` remap) would land under
``/**``, which the shipped file opens with, so its node sections (``/**/simulator``) would beat
it; those overrides are written as ``/**/simulator`` and ``/**/controller`` sections instead
(:meth:`LaunchPlan.realtime_sections`), which replace the file's values.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from snake_node_kit.params import NODE_SECTION

__all__ = ["ARGUMENTS", "LOOPS", "LaunchArgumentError", "LaunchPlan", "launch_plan",
           "write_parameter_file"]

#: States a lockstep simulator steps at most past what the recorder reports written, here and
#: under ``snake-bringup`` (< the recorder's history depth of 1000, so a slow recorder delays
#: the run instead of losing states: a lockstep bag holds every state at any load).
RECORDER_WINDOW_STATES = 100
#: States a lockstep simulator steps at most past what the manipulability monitor answered,
#: here and under ``snake-bringup`` (< its state history depth of 10, so a slow monitor delays
#: the run instead of dropping states).
MONITOR_WINDOW_STATES = 5
#: Longest wait [s] of the real-time loop for the launch's goal (``--wait-for-goal``).
WAIT_FOR_GOAL_S = 60.0
#: Where the loop runs: ``nodes`` (simulator and controller as separate nodes) or
#: ``in-process`` (``snake-realtime``: the loop in a process of its own, the controller inside
#: the period, the nodes at its edge); the words of ``snake-bringup --loop``.
LOOPS = ("nodes", "in-process")
_BOOLS = {"true": True, "false": False, "1": True, "0": False}

#: name -> (default, description) of every launch argument (``ros2 launch ... --show-args``).
ARGUMENTS: dict[str, tuple[str, str]] = {
    "config": ("", "ROS parameter file of every node (default: the installed "
                   "share/snake_bringup/config/snake.yaml)"),
    "namespace": ("", "namespace of the robot's nodes, topics and services, e.g. /snake1 "
                      "(default: none)"),
    "loop": ("nodes", "where the control loop runs: nodes (separate simulator and controller "
                      "nodes) | in-process (snake-realtime: the loop in a process of its own)"),
    "mode": ("", "simulator stepping mode: lockstep | free_running (default: the file's)"),
    "contact": ("", "wheel contact model: exact | coulomb (default: the file's)"),
    "controller": ("", "controller kind: proposed | ordinary | none | serpenoid, or an installed "
                       "plugin's <package>/<name> (default: the file's)"),
    "plugin_config": ("", "settings file (YAML/JSON) of a controller plugin, e.g. "
                          "config/learned_gait.yaml for controller:=snake_gym/learned_gait "
                          "(default: the file's)"),
    "goal": ("true", "hold the default goal, the x axis toward +x (true | false)"),
    "record": ("false", "record a bag (true | false): the recorder node, or snake-realtime's "
                        "own bag with loop:=in-process"),
    "bag": ("", "bag folder when recording; must not exist (default: runs/launch-<time>)"),
    "use_foxglove": ("false", "also start the Foxglove bridge (true | false)"),
    "foxglove_port": ("8765", "port of the Foxglove bridge (0..65535)"),
}


class LaunchArgumentError(ValueError):
    """A launch argument value that is refused; the message names it and its choices."""


@dataclass(frozen=True)
class LaunchPlan:
    """The processes of one launch and the parameter overrides of each.

    Attributes:
        namespace: the nodes' namespace ("" = root).
        loop: one of :data:`LOOPS`.
        record: whether a bag is recorded, into ``bag``.
        goal: whether ``snake-goal --keep line`` holds the default goal.
        foxglove_port: port of the Foxglove bridge; None = no bridge.
        simulator, controller, recorder, foxglove: parameter overrides of each node (given
            after the parameter file).
        realtime_arguments: the command-line arguments of ``snake-realtime`` (loop in-process).
    """

    namespace: str
    loop: str
    record: bool
    bag: str
    goal: bool
    foxglove_port: int | None
    simulator: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=dict)
    recorder: dict[str, Any] = field(default_factory=dict)
    foxglove: dict[str, Any] = field(default_factory=dict)
    realtime_arguments: list[str] = field(default_factory=list)

    def realtime_sections(self) -> dict[str, dict[str, Any]]:
        """Overrides of ``snake-realtime``'s nodes as parameter file sections (module doc)."""
        out = {}
        for name, values in (("simulator", self.simulator), ("controller", self.controller)):
            if values:
                out[NODE_SECTION.format(name)] = {"ros__parameters": dict(values)}
        return out


def write_parameter_file(sections: Mapping[str, Any], directory: str | None = None) -> str:
    """``sections`` written as a ROS parameter file in a new temporary file; its path."""
    import tempfile

    import yaml

    with tempfile.NamedTemporaryFile("w", prefix="snake_launch_", suffix=".yaml",
                                     dir=directory, delete=False) as out:
        yaml.safe_dump(dict(sections), out, default_flow_style=False)
        return out.name


def _choice(name: str, value: str, choices, *, empty: bool = False) -> str:
    if (empty and value == "") or value in choices:
        return value
    allowed = " | ".join(choices) + (" (or empty: the file's)" if empty else "")
    raise LaunchArgumentError(f"launch argument {name}:={value!r}: must be one of {allowed}")


def _bool(name: str, value: str) -> bool:
    try:
        return _BOOLS[value.strip().lower()]
    except KeyError:
        raise LaunchArgumentError(
            f"launch argument {name}:={value!r}: must be true or false") from None


def _namespace(value: str) -> str:
    if value in ("", "/"):
        return ""
    ns = value if value.startswith("/") else "/" + value
    parts = ns[1:].split("/")
    ok = all(p and (p[0].isalpha() or p[0] == "_") and all(c.isalnum() or c == "_" for c in p)
             for p in parts)
    if not ok or ns.endswith("/"):
        raise LaunchArgumentError(
            f"launch argument namespace:={value!r}: must be a ROS namespace such as /snake1 "
            "(names of letters, digits and _, each starting with a letter or _, joined by /)")
    return ns


def _existing_file(name: str, value: str) -> str:
    """``value`` as an absolute path (the nodes may run elsewhere); it must name a file."""
    from pathlib import Path

    path = Path(value).expanduser().resolve()
    if not path.is_file():
        raise LaunchArgumentError(f"launch argument {name}:={value!r}: no such file ({path})")
    return str(path)


def _controller_kind(value: str) -> str:
    from snake_controller.errors import ControllerPluginError
    from snake_controller.factory import CONTROLLER_KINDS, check_kind
    from snake_controller.plugins import plugin_kinds

    if value == "":
        return value
    try:
        return check_kind(value)
    except ControllerPluginError:
        allowed = " | ".join(CONTROLLER_KINDS)
        raise LaunchArgumentError(
            f"launch argument controller:={value!r}: must be one of {allowed} or an installed "
            f"plugin's <package>/<name> (installed: {', '.join(plugin_kinds()) or 'none'}), "
            "or empty: the file's") from None


def _choices(config: type, name: str) -> tuple[str, ...]:
    from snake_node_kit.params import parameter_specs

    return next(s.spec.choices for s in parameter_specs(config) if s.name == name)


def launch_plan(values: Mapping[str, str], now: _dt.datetime | None = None) -> LaunchPlan:
    """The plan of one launch from its argument values (missing ones take their default).

    Raises:
        LaunchArgumentError: an unknown argument or a value that is refused (one line).
    """
    from snake_sim.node_config import SimulatorNodeConfig

    unknown = sorted(set(values) - set(ARGUMENTS))
    if unknown:
        raise LaunchArgumentError(f"unknown launch argument {unknown[0]!r}; the arguments are "
                                  f"{', '.join(ARGUMENTS)}")
    v = {name: str(values.get(name, default)) for name, (default, _) in ARGUMENTS.items()}
    loop = _choice("loop", v["loop"], LOOPS)
    mode = _choice("mode", v["mode"], _choices(SimulatorNodeConfig, "mode"), empty=True)
    contact = _choice("contact", v["contact"], _choices(SimulatorNodeConfig, "contact.model"),
                      empty=True)
    kind = _controller_kind(v["controller"])
    record, goal = _bool("record", v["record"]), _bool("goal", v["goal"])
    foxglove = _bool("use_foxglove", v["use_foxglove"])
    try:
        port = int(v["foxglove_port"])
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise LaunchArgumentError(f"launch argument foxglove_port:={v['foxglove_port']!r}: "
                                  "must be an integer in 0..65535")
    stamp = (now or _dt.datetime.now()).strftime("%Y%m%d-%H%M%S")
    bag = v["bag"] or f"runs/launch-{stamp}"
    if record:
        from pathlib import Path

        if Path(bag).exists():
            raise LaunchArgumentError(f"launch argument bag:={bag!r}: the folder exists "
                                      "already; name a new one")
    sim: dict[str, Any] = {}
    if mode:
        sim["mode"] = mode
    if contact:
        sim["contact.model"] = contact
    ctl: dict[str, Any] = {"kind": kind} if kind else {}
    if v["plugin_config"]:
        ctl["plugin_config"] = _existing_file("plugin_config", v["plugin_config"])
    rt_args: list[str] = []
    if loop == "nodes":
        # the simulator holds t = 0 until these are matched: controller and manipulability
        # (+ recorder, + bridge) read joint_states, the controller writes joint_commands
        sim["start_joint_states_subscribers"] = 2 + record + foxglove
        sim["start_joint_commands_publishers"] = 1
        sim["monitor_window_states"] = MONITOR_WINDOW_STATES
        if record:
            sim["recorder_window_states"] = RECORDER_WINDOW_STATES
    else:
        if record:
            rt_args += ["--record", bag]
        if goal:  # period 0 runs with the goal, as with the separate nodes
            rt_args += ["--wait-for-goal", f"{WAIT_FOR_GOAL_S:g}"]
    return LaunchPlan(
        namespace=_namespace(v["namespace"]), loop=loop, record=record, bag=bag, goal=goal,
        foxglove_port=port if foxglove else None, simulator=sim, controller=ctl,
        recorder={"output": bag} if record and loop == "nodes" else {},
        foxglove={"port": port} if foxglove else {}, realtime_arguments=rt_args)
