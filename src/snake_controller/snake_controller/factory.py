"""Controllers by kind: the one place that knows every controller of the suite."""

from __future__ import annotations

from snake_model import SnakeParams

from .baselines import SerpenoidController
from .config import MEASURES, ControllerConfig
from .core import HeadTrackingController
from .errors import ControllerConfigError
from .paths import DesiredPath

__all__ = ["CONTROLLER_KINDS", "make_controller"]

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
