"""The base of the suite's nodes: parameters declared from a config class, a throttled log.

Every node of the suite is configured by one frozen schema dataclass (``SimulatorNodeConfig``,
``ControllerNodeConfig``, ...): its fields are the node's ROS parameters, declared and
validated at start by :func:`snake_node_kit.params.declare`, so a bad value stops the node
with a message naming it. A subclass names the class in ``CONFIG``; the validated instance
is ``self.cfg`` and the parameter list is ``Subclass.schema()`` (what ``--help``, the
parameter file generator and the tests read).
"""

from __future__ import annotations

from typing import Any, ClassVar

from rclpy.node import Node

from snake_node_kit.logs import ThrottledLogger
from snake_node_kit.params import ParamSpec, declare, parameter_specs

__all__ = ["ConfiguredNode"]


class ConfiguredNode(Node):
    """A ``rclpy`` node whose parameters are the fields of ``CONFIG``.

    Args:
        name: the node's name.
        **kwargs: passed to ``rclpy.node.Node`` (context, namespace, parameter_overrides, ...).

    Attributes:
        cfg: the validated ``CONFIG`` instance built from the declared parameters.
        log: a :class:`snake_node_kit.logs.ThrottledLogger` (warnings cheap when dropped).
    """

    CONFIG: ClassVar[type]

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.log = ThrottledLogger(self.get_logger())
        self.cfg = declare(self, self.CONFIG)

    @classmethod
    def schema(cls) -> list[ParamSpec]:
        """Every parameter of the node (the fields of ``CONFIG``, flattened)."""
        return parameter_specs(cls.CONFIG)
