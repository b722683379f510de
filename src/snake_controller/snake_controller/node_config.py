"""Configurations of the controller and manipulability nodes, declared once (no rclpy).

The ROS parameters of node ``controller`` are the fields of :class:`ControllerNodeConfig`
and those of node ``manipulability`` the fields of :class:`ManipulabilityNodeConfig`: the
robot (``robot.*``), the node's choice of controller or measure, the controller core's
:class:`snake_controller.config.ControllerConfig` flattened (``k_per_s``, ...,
``serpenoid.*``; fields a node does not use are not its parameters) and the node's own
settings.
"""

from __future__ import annotations

import dataclasses

from snake_model import SnakeParams
from snake_model import schema as sc
from snake_node_kit.node_fields import (
    diagnostics_period_field,
    executor_field,
    marker_period_field,
    stream_period_field,
)

from .config import MEASURES, ControllerConfig
from .errors import ControllerConfigError
from .factory import kind_rule

__all__ = ["ControllerNodeConfig", "ManipulabilityNodeConfig", "MONITOR_MEASURES"]

#: Measures the manipulability node computes.
MONITOR_MEASURES = ("proposed", "ordinary")


@sc.config(key="controller", error=ControllerConfigError, title="controller parameter")
@dataclasses.dataclass(frozen=True)
class ControllerNodeConfig:
    """Parameters of the controller node.

    ``kind`` selects the controller (a built-in kind or an installed plugin's
    ``<package>/<name>``: :func:`snake_controller.factory.check_kind`); for the head-tracking
    kinds it is also the measure (``controller.measure`` follows it), the serpenoid baseline
    and the plugins keep the default measure.
    The desired path comes from the ``goal_path`` topic and the rate from the simulator,
    so ``path`` and ``control_rate_hz`` are not parameters.
    """

    robot: SnakeParams = sc.section(SnakeParams, description="the robot")
    # not a closed list of choices: a plugin installed beside the suite is a kind too
    kind: str = sc.field("proposed", validator=kind_rule,
                         description="controller: proposed | ordinary (head tracking with that "
                                     "manipulability term), none (tracking only), serpenoid "
                                     "(the baseline), or an installed plugin's "
                                     "PACKAGE/NAME (docs/plugins.md)")
    controller: ControllerConfig = sc.section(ControllerConfig, ros_prefix="",
                                              ros_skip=("measure", "path"),
                                              description="the control law")
    diagnostics_period_s: float = diagnostics_period_field()
    executor: str = executor_field()

    def __post_init__(self) -> None:
        sc.check_fields(self)
        if self.kind in MEASURES and self.controller.measure != self.kind:
            object.__setattr__(self, "controller", self.controller.replace(measure=self.kind))


@sc.config(key="manipulability", error=ControllerConfigError, title="manipulability parameter")
@dataclasses.dataclass(frozen=True)
class ManipulabilityNodeConfig:
    """Parameters of the manipulability monitor node.

    ``search`` holds the alpha_m search settings (the controller core's fields of the same
    names; its ``measure`` follows ``measure``).
    """

    robot: SnakeParams = sc.section(SnakeParams, description="the robot")
    measure: str = sc.field("proposed", choices=MONITOR_MEASURES,
                            description="measure of sigma2 and of the alpha_m search")
    search: ControllerConfig = sc.section(
        ControllerConfig, ros_prefix="",
        ros_skip=("measure", "tau_max_Nm", "rcond", "plugin_config", "serpenoid", "path"),
        description="the alpha_m search")
    marker_period_s: float = marker_period_field()
    detail_period_s: float = stream_period_field("manipulability_detail (both measures)")
    ellipse_scale_m: float = sc.field(0.5, unit="m", low=0.0, low_open=True, read_only=False,
                                      description="drawn length of the ellipse's major "
                                                  "semi-axis")
    diagnostics_period_s: float = diagnostics_period_field()
    executor: str = executor_field()

    def __post_init__(self) -> None:
        sc.check_fields(self)
        if self.search.measure != self.measure:
            object.__setattr__(self, "search", self.search.replace(measure=self.measure))
