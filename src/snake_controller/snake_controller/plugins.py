"""Controllers from other installed packages: plugins found by entry point (no rclpy).

A controller plugin is a class in a distribution of its own, installed beside the suite
(pip, or a colcon workspace), and declared in its packaging as an entry point of the group
:data:`ENTRY_POINT_GROUP` (``snake_controller.controllers``)::

    # setup.cfg (or in pyproject.toml: [project.entry-points."snake_controller.controllers"])
    [options.entry_points]
    snake_controller.controllers =
        phase_gait = mypkg.gait:PhaseGait

It is chosen by the **kind** ``<package>/<name>``: ``<package>`` is the name of the
distribution that declares the entry point (normalised as a ROS package name: lower case,
runs of ``-``, ``_`` and ``.`` as one ``_``), ``<name>`` the entry point's name
(``mypkg/phase_gait``), wherever a built-in kind is accepted: ``controller.kind`` of the
controller node and of ``snake-realtime``, ``snake-experiment --controller``, a sweep's
``controllers:``. The package part is not written in the entry point: the installer knows
which distribution declared it, so two packages may both call a plugin ``gait`` and a kind can
only name the package it comes from (pluginlib's ``package/Class`` form, without repeating the
package in every declaration). A kind with a ``/`` is a plugin kind; the built-in kinds have
none.

The class is built as the built-ins are, ``cls(params, config, path)`` (it may subclass
:class:`snake_controller.contract.ControllerBase`); :func:`build_plugin` wraps it in a
:class:`CheckedController`, which checks every ``compute`` call against the contract
(:func:`snake_controller.contract.check_state` on the way in,
:func:`snake_controller.contract.check_output` on the way out) and raises
:class:`ControllerContractError` naming the kind when it is broken. Its own settings come
from the file ``config.plugin_config`` (:func:`load_plugin_settings`). docs/plugins.md is the
guide.

Errors: an unknown kind, a plugin whose entry point does not load (the import error is
named) or whose constructor raises: :class:`ControllerPluginError` (a
:class:`ControllerConfigError`), naming the kind.
"""

from __future__ import annotations

import re
import sys
from typing import Any

from snake_model import SnakeParams, StateError
from snake_model import schema as sc

from .config import ControllerConfig
from .contract import check_output, check_state
from .errors import ControllerContractError, ControllerPluginError
from .paths import DesiredPath

__all__ = [
    "ENTRY_POINT_GROUP",
    "CheckedController",
    "build_plugin",
    "is_plugin_kind",
    "load_plugin",
    "load_plugin_settings",
    "normalize_package",
    "plugin_entry_points",
    "plugin_kinds",
]

#: The entry-point group a controller plugin is declared in.
ENTRY_POINT_GROUP = "snake_controller.controllers"

_cache: dict[tuple[str, ...], dict[str, Any]] = {}


def normalize_package(name: str) -> str:
    """A distribution's name as the package part of a kind: lower case, runs of ``-``, ``_``,
    ``.`` as one ``_`` (``Snake-Controller.Example`` -> ``snake_controller_example``)."""
    return re.sub(r"[-_.]+", "_", name).lower()


def is_plugin_kind(kind: Any) -> bool:
    """Whether ``kind`` has the form of a plugin kind, ``<package>/<name>`` (a string with a
    ``/``; installed or not)."""
    return isinstance(kind, str) and "/" in kind


def plugin_entry_points() -> dict[str, Any]:
    """Every installed controller plugin: kind -> its ``importlib.metadata.EntryPoint`` (not
    loaded). Read once per ``sys.path`` (a new entry on the path reads again)."""
    key = tuple(sys.path)
    found = _cache.get(key)
    if found is None:
        from importlib.metadata import entry_points

        found = {}
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            dist = getattr(ep, "dist", None)
            package = normalize_package(dist.name) if dist is not None else "?"
            found.setdefault(f"{package}/{ep.name}", ep)
        _cache.clear()
        _cache[key] = found
    return found


def plugin_kinds() -> tuple[str, ...]:
    """The kinds of the installed controller plugins, sorted."""
    return tuple(sorted(plugin_entry_points()))


def load_plugin(kind: str) -> type:
    """The class of the installed plugin ``kind`` (its entry point loaded).

    Raises:
        ControllerPluginError: no such plugin is installed (the installed ones are listed),
            its entry point fails to load (the plugin, the entry point and the error named),
            or it does not name a class.
    """
    eps = plugin_entry_points()
    ep = eps.get(kind)
    if ep is None:
        raise ControllerPluginError(
            f"controller kind {kind!r}: no such plugin is installed (installed plugin kinds: "
            f"{list(eps) or 'none'}; a plugin is an entry point of the group "
            f"{ENTRY_POINT_GROUP!r}, docs/plugins.md)")
    try:
        cls = ep.load()
    except Exception as exc:  # noqa: BLE001 - any error of the plugin's import is named
        raise ControllerPluginError(
            f"controller plugin {kind!r} ({ep.name} = {ep.value}) failed to load: "
            f"{type(exc).__name__}: {exc}") from exc
    if not isinstance(cls, type):
        raise ControllerPluginError(f"controller plugin {kind!r} ({ep.name} = {ep.value}) is "
                                    f"not a class: {cls!r}")
    return cls


def build_plugin(kind: str, params: SnakeParams, config: ControllerConfig,
                 path: DesiredPath | None = None) -> CheckedController:
    """The plugin controller ``kind`` built as ``cls(params, config, path)``, contract-checked.

    Raises:
        ControllerPluginError: see :func:`load_plugin`; or its constructor raised (named), or
            what it built has no ``compute``, or follows goals without ``set_path``.
    """
    cls = load_plugin(kind)
    try:
        ctl = cls(params, config, path)
    except Exception as exc:  # noqa: BLE001 - the plugin's own error, named
        raise ControllerPluginError(f"controller plugin {kind!r}: {cls.__name__}(params, "
                                    f"config, path) raised {type(exc).__name__}: {exc}") from exc
    if not callable(getattr(ctl, "compute", None)):
        raise ControllerPluginError(f"controller plugin {kind!r}: {cls.__name__} has no "
                                    "compute(t_s, theta, r, r_dot) method")
    if getattr(ctl, "follows_goals", True) and not callable(getattr(ctl, "set_path", None)):
        raise ControllerPluginError(
            f"controller plugin {kind!r}: {cls.__name__} follows goals (follows_goals is "
            "true) but has no set_path(path); subclass snake_controller.contract."
            "ControllerBase or set follows_goals = False")
    return CheckedController(ctl, kind, params)


class CheckedController:
    """A plugin controller whose every ``compute`` keeps the contract, or raises.

    ``compute(t_s, theta, r, r_dot)`` checks the input (:func:`check_state`: the plugin gets
    float64 copies of the right shapes, finite), calls the plugin and checks its output
    (:func:`check_output`). A broken contract, or any exception of the plugin's ``compute``
    other than a :class:`snake_model.StateError`, raises :class:`ControllerContractError`
    naming the kind; ``violations`` counts them and ``last_violation`` holds the newest
    message. ``follows_goals``, ``set_path`` and every other attribute are the plugin's.
    """

    def __init__(self, controller: Any, kind: str, params: SnakeParams) -> None:
        self.controller = controller
        self.kind = kind
        self.params = params
        self._n_joints = params.n_joints
        self.violations = 0
        self.last_violation = ""

    @property
    def follows_goals(self) -> bool:
        """The plugin's ``follows_goals`` (True when it does not say)."""
        return bool(getattr(self.controller, "follows_goals", True))

    def set_path(self, path: DesiredPath) -> None:
        """The plugin's ``set_path`` (a new goal)."""
        self.controller.set_path(path)

    def __getattr__(self, name: str) -> Any:
        if name == "controller":  # not set yet (a copy being built): no recursion
            raise AttributeError(name)
        return getattr(self.controller, name)

    def _violated(self, exc: ControllerContractError) -> ControllerContractError:
        self.violations += 1
        self.last_violation = str(exc)
        return exc

    def compute(self, t_s, theta, r, r_dot):
        """The plugin's ControlOutput for the state, checked (class docstring).

        Raises:
            snake_model.StateError: a malformed input (named), or the plugin rejected it.
            ControllerContractError: the plugin broke the contract (kind and field named).
        """
        t, theta, r, r_dot = check_state(self.params, t_s, theta, r, r_dot)
        try:
            out = self.controller.compute(t, theta, r, r_dot)
        except ControllerContractError as exc:
            raise self._violated(exc) from None
        except StateError:
            raise
        except Exception as exc:  # noqa: BLE001 - the plugin's failure, named
            raise self._violated(ControllerContractError(
                f"controller {self.kind!r}: compute raised {type(exc).__name__}: {exc}")) \
                from exc
        try:
            check_output(out, self._n_joints, self.kind)
        except ControllerContractError as exc:
            raise self._violated(exc) from None
        except Exception as exc:  # noqa: BLE001 - an output too odd to check is a violation
            raise self._violated(ControllerContractError(
                f"controller {self.kind!r}: its output cannot be checked: "
                f"{type(exc).__name__}: {exc}")) from exc
        return out


def load_plugin_settings(config: ControllerConfig | str) -> dict[str, Any]:
    """A plugin's settings: the mapping in the file ``config.plugin_config`` (YAML, or JSON,
    which YAML reads too); ``{}`` when it is "" (no file) or the file is empty. A relative
    path is taken from the working directory of the process.

    Raises:
        ControllerPluginError: the file cannot be read, is not YAML/JSON or holds no mapping
            (named).
    """
    path = config.plugin_config if isinstance(config, ControllerConfig) else config
    if not isinstance(path, str):
        raise ControllerPluginError(f"controller.plugin_config must be a path (a string), "
                                    f"got {path!r}")
    if not path:
        return {}
    data = sc.read_yaml(path, ControllerPluginError, "controller.plugin_config")
    if not isinstance(data, dict):
        raise ControllerPluginError(f"controller.plugin_config {path!r} must hold a mapping "
                                    f"(key: value), got {type(data).__name__}")
    return data
