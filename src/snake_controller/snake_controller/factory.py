"""Controllers by kind: the one place that knows every controller of the suite."""

from __future__ import annotations

import dataclasses

import numpy as np

from snake_model import SnakeParams

from .baselines import SerpenoidController
from .config import MEASURES, ControllerConfig
from .contract import take_goal
from .core import HeadTrackingController
from .errors import ControllerConfigError
from .paths import DesiredPath, path_from_points

__all__ = ["CONTROLLER_KINDS", "ControllerFactory", "make_controller"]

#: Kinds accepted by :func:`make_controller`.
CONTROLLER_KINDS = ("proposed", "ordinary", "none", "serpenoid")


def make_controller(kind: str, params: SnakeParams, config: ControllerConfig | None = None,
                    path: DesiredPath | None = None):
    """The controller of ``kind`` (one of :data:`CONTROLLER_KINDS`).

    "proposed", "ordinary", "none": :class:`HeadTrackingController` with
    ``config.measure`` replaced by ``kind``. "serpenoid":
    :class:`snake_controller.baselines.SerpenoidController` (``config.serpenoid``).
    ``path`` defaults to ``config.path.build()``.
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
    raise ControllerConfigError(f"controller kind must be one of {CONTROLLER_KINDS}, got {kind!r}")


@dataclasses.dataclass(frozen=True)
class ControllerFactory:
    """What builds a controller, picklable (it crosses into the real-time loop's process).

    ``factory()`` is the controller of ``kind`` on the configured path (``config.path``);
    :meth:`take_goal` applies a goal's waypoints to a controller it built.
    """

    kind: str
    params: SnakeParams
    config: ControllerConfig = ControllerConfig()

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLER_KINDS:
            raise ControllerConfigError(
                f"controller kind must be one of {CONTROLLER_KINDS}, got {self.kind!r}")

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
