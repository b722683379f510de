"""Controllers by kind: the one place that knows every controller of the suite.

A kind is a built-in kind (:data:`CONTROLLER_KINDS`) or the kind ``<package>/<name>`` of an
installed controller plugin (:mod:`snake_controller.plugins`, docs/plugins.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from snake_model import SnakeParams

from .baselines import SerpenoidController
from .config import MEASURES, ControllerConfig
from .contract import take_goal
from .core import HeadTrackingController
from .errors import ControllerConfigError, ControllerPluginError
from .paths import DesiredPath, path_from_points
from .plugins import build_plugin, is_plugin_kind, plugin_kinds

__all__ = ["CONTROLLER_KINDS", "ControllerFactory", "available_kinds", "check_kind",
           "kind_rule", "make_controller"]

#: The built-in kinds of :func:`make_controller` (a plugin's kind is ``<package>/<name>``).
CONTROLLER_KINDS = ("proposed", "ordinary", "none", "serpenoid")


def available_kinds() -> tuple[str, ...]:
    """The built-in kinds, then the kinds of the installed plugins (sorted)."""
    return CONTROLLER_KINDS + plugin_kinds()


def kind_rule(kind) -> str | None:
    """None when ``kind`` is a built-in kind or an installed plugin's kind (the plugin is not
    loaded), else the rule it breaks, listing the built-in and the installed plugin kinds (the
    ``validator`` of the node's ``kind`` parameter, :func:`snake_model.schema.field`)."""
    if isinstance(kind, str) and (kind in CONTROLLER_KINDS
                                  or (is_plugin_kind(kind) and kind in plugin_kinds())):
        return None
    return (f"must be one of the built-in kinds ({', '.join(CONTROLLER_KINDS)}) or an "
            f"installed plugin's <package>/<name> (installed: "
            f"{', '.join(plugin_kinds()) or 'none'}; docs/plugins.md)")


def check_kind(kind, what: str = "controller kind") -> str:
    """``kind`` if it is a built-in kind or an installed plugin's kind (the plugin is not
    loaded); ``what`` names the value in the message.

    Raises:
        ControllerPluginError: an unknown kind, naming it, the built-in kinds and the
            installed plugin kinds.
    """
    broken = kind_rule(kind)
    if broken:
        raise ControllerPluginError(f"{what} {broken}, got {kind!r}")
    return kind


def make_controller(kind: str, params: SnakeParams, config: ControllerConfig | None = None,
                    path: DesiredPath | None = None):
    """The controller of ``kind`` (:func:`check_kind`).

    "proposed", "ordinary", "none": :class:`HeadTrackingController` with
    ``config.measure`` replaced by ``kind``. "serpenoid":
    :class:`snake_controller.baselines.SerpenoidController` (``config.serpenoid``).
    ``<package>/<name>``: the installed plugin's class built with ``(params, config, path)``,
    its every step checked against the contract
    (:func:`snake_controller.plugins.build_plugin`). ``path`` defaults to
    ``config.path.build()``.

    Raises:
        ControllerConfigError: a config of the wrong type; :class:`ControllerPluginError` (a
            subclass) for an unknown kind or a plugin that does not load or build (named).
    """
    config = ControllerConfig() if config is None else config
    if not isinstance(config, ControllerConfig):
        raise ControllerConfigError(f"config must be a ControllerConfig, got {config!r}")
    if kind in MEASURES:
        if config.measure != kind:
            config = config.replace(measure=kind)
        return HeadTrackingController(params, config, path)
    if kind == "serpenoid":
        return SerpenoidController(params, config, path)
    check_kind(kind)  # an unknown kind raises here, naming what is available
    return build_plugin(kind, params, config, path)


@dataclasses.dataclass(frozen=True)
class ControllerFactory:
    """What builds a controller, picklable (it crosses into the real-time loop's process).

    ``factory()`` is the controller of ``kind`` on the configured path (``config.path``);
    :meth:`take_goal` applies a goal's waypoints to a controller it built. A plugin's kind is
    checked here (installed) and only resolved to its class by ``factory()``, in the process
    that calls it: what is pickled is the kind string, the robot and the configuration (its
    ``plugin_config`` with it).
    """

    kind: str
    params: SnakeParams
    config: ControllerConfig = ControllerConfig()

    def __post_init__(self) -> None:
        check_kind(self.kind)

    def __call__(self, path: DesiredPath | None = None):
        return make_controller(self.kind, self.params, self.config, path)

    def take_goal(self, controller, points_xy_m: np.ndarray) -> DesiredPath:
        """The path through ``points_xy_m`` ((k, 2) [m]), put in force by the goal rule
        (:func:`snake_controller.contract.take_goal`). Raises
        :class:`snake_controller.errors.PathError` naming a degenerate goal (nothing changes).
        """
        path = path_from_points(np.asarray(points_xy_m, dtype=np.float64))
        take_goal(controller, path)
        return path
