"""The base of the suite's nodes: parameters declared from a config class, a throttled log.

Every node of the suite is configured by one frozen schema dataclass (``SimulatorNodeConfig``,
``ControllerNodeConfig``, ...): its fields are the node's ROS parameters, declared and
validated at start by :func:`snake_node_kit.params.declare`, so a bad value stops the node
with a message naming it. A subclass names the class in ``CONFIG``; the validated instance
is ``self.cfg`` and the parameter list is ``Subclass.schema()`` (what ``--help``, the
parameter file generator and the tests read).

At start the node also refuses a key it was given but does not declare (a misspelled key
of a parameter file or of ``-p``: :func:`snake_node_kit.overrides.check_node_overrides`),
and logs at debug level which parameters were left at their defaults.

Run-time changes (``ros2 param set``): a subclass that overrides :meth:`on_config_changed`
makes the fields its ``CONFIG`` declares writable (``read_only=False``) writable; a change
is checked as at start (the field's rule, then the class's own rules) and refused with the
reason if it breaks one, and once rclpy has set it ``on_config_changed(old, new)`` applies
it and ``self.cfg`` is the new object. A node that does not override it keeps every
parameter read-only (nothing would apply a change).
"""

from __future__ import annotations

from typing import Any, ClassVar

from rclpy.node import Node

from snake_node_kit.logs import ThrottledLogger
from snake_node_kit.overrides import check_node_overrides, is_rclpy_parameter
from snake_node_kit.params import ParameterValueError, ParamSpec, declare, parameter_specs

__all__ = ["ConfiguredNode"]


class ConfiguredNode(Node):
    """A ``rclpy`` node whose parameters are the fields of ``CONFIG``.

    Args:
        name: the node's name.
        **kwargs: passed to ``rclpy.node.Node`` (context, namespace, parameter_overrides, ...).

    Attributes:
        cfg: the validated ``CONFIG`` instance built from the declared parameters (the
            current one, after run-time changes).
        log: a :class:`snake_node_kit.logs.ThrottledLogger` (warnings cheap when dropped).
    """

    CONFIG: ClassVar[type]
    #: When set, a bad parameter raises this (with the same message) instead of
    #: :class:`snake_node_kit.params.ParameterValueError` (a tool's own error type).
    CONFIG_ERROR: ClassVar[type[Exception] | None] = None

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.log = ThrottledLogger(self.get_logger())
        on_change = self._config_changed if self.applies_changes() else None
        try:
            self.cfg = declare(self, self.CONFIG, on_change=on_change)
            names = [s.name for s in self.schema()]
            check_node_overrides(self, names, argv=self._argv(kwargs.get("cli_args")))
        except ParameterValueError as err:
            if self.CONFIG_ERROR is None:
                raise
            raise self.CONFIG_ERROR(str(err)) from None
        given = getattr(self, "_parameter_overrides", {})
        defaulted = [n for n in names if n not in given]
        self.get_logger().debug(
            f"parameters at their defaults ({len(defaulted)} of {len(names)}): "
            + (", ".join(defaulted) or "none"))
        self.get_logger().debug(
            "parameters given: " + (", ".join(n for n in given if not is_rclpy_parameter(n))
                                    or "none"))

    @staticmethod
    def _argv(cli_args) -> list[str] | None:
        if not cli_args:
            return None
        from snake_node_kit.overrides import process_arguments

        return process_arguments() + ["--ros-args", *[a for a in cli_args if a != "--ros-args"]]

    @classmethod
    def applies_changes(cls) -> bool:
        """Whether the node applies run-time parameter changes (overrides
        :meth:`on_config_changed`); without, every parameter is read-only."""
        return cls.on_config_changed is not ConfiguredNode.on_config_changed

    @classmethod
    def schema(cls) -> list[ParamSpec]:
        """Every parameter of the node (the fields of ``CONFIG``, flattened; read-only
        unless the field is writable and the node applies changes)."""
        return parameter_specs(cls.CONFIG, read_only=not cls.applies_changes())

    def _config_changed(self, old: Any, new: Any) -> None:
        self.cfg = new
        self.on_config_changed(old, new)
        changed = ", ".join(f"{n}: {a!r} -> {b!r}" for n, a, b in _flat_diff(old, new))
        self.get_logger().info(f"parameters changed: {changed or 'none'}")

    def on_config_changed(self, old: Any, new: Any) -> None:
        """Apply an accepted run-time change: ``old`` and ``new`` are ``CONFIG`` instances
        (``new`` already checked; ``self.cfg`` is ``new``). Called after rclpy has set the
        parameter, from the executor thread. Override it to make the writable fields of
        ``CONFIG`` writable."""


def _flat_diff(old: Any, new: Any) -> list[tuple[str, Any, Any]]:
    from snake_node_kit.params import parameter_values

    a, b = parameter_values(old), parameter_values(new)
    return [(n, a[n], b[n]) for n in a if a[n] != b[n]]
