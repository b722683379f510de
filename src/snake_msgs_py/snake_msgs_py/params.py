"""Declared parameter schemas for the suite's nodes.

Each node lists its parameters once as :class:`ParamSpec` entries (name,
default, description with unit, range, read-only). :func:`declare` declares
them all with ``ParameterDescriptor`` ranges, so rclpy itself rejects an
out-of-range value from a params file or the command line at start-up, and
returns a plain dict of the values. Runtime changes are refused for read-only
parameters and range-checked for the others by the same specs.

The schema is also what ``test/test_config_schema.py`` checks the shipped
``config/snake.yaml`` against.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)

__all__ = ["ParamSpec", "ParameterValueError", "declare", "robot_schema", "schema_defaults"]


class ParameterValueError(ValueError):
    """A parameter value breaks its rule; the message names parameter, value and rule."""


_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
    list: ParameterType.PARAMETER_DOUBLE_ARRAY,
}


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    ``low``/``high`` bound numbers (inclusive); ``choices`` bound strings;
    ``low_exclusive`` makes the lower bound strict (checked by :meth:`check`,
    since descriptor ranges are inclusive).
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    low_exclusive: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = True
    kind: type = field(default=type(None))

    def __post_init__(self) -> None:
        if self.kind is type(None):
            object.__setattr__(self, "kind", type(self.default))

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f" One of: {', '.join(self.choices)}."
        d = ParameterDescriptor(
            name=self.name,
            type=_TYPES[self.kind],
            description=text,
            read_only=self.read_only,
        )
        if self.kind is float and (self.low is not None or self.high is not None):
            d.floating_point_range = [
                FloatingPointRange(
                    from_value=float(self.low if self.low is not None else -1e300),
                    to_value=float(self.high if self.high is not None else 1e300),
                    step=0.0,
                )
            ]
        elif self.kind is int and (self.low is not None or self.high is not None):
            d.integer_range = [
                IntegerRange(
                    from_value=int(self.low if self.low is not None else -(2**62)),
                    to_value=int(self.high if self.high is not None else 2**62),
                    step=1,
                )
            ]
        return d

    def check(self, value: Any) -> Any:
        """Return the value (ints accepted for floats) or raise ParameterValueError."""
        if self.kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if self.kind is list:
            value = [float(v) for v in value]
            if not all(math.isfinite(v) for v in value):
                raise ParameterValueError(f"parameter {self.name!r}: {value!r} holds NaN or inf")
            return value
        if not isinstance(value, self.kind) or (self.kind is not bool and isinstance(value, bool)):
            raise ParameterValueError(
                f"parameter {self.name!r} must be {self.kind.__name__}, got {value!r}"
            )
        if self.kind is float and not math.isfinite(value):
            raise ParameterValueError(f"parameter {self.name!r} must be finite, got {value!r}")
        if self.low is not None:
            if value < self.low or (self.low_exclusive and value == self.low):
                op = ">" if self.low_exclusive else ">="
                raise ParameterValueError(
                    f"parameter {self.name!r} must be {op} {self.low}, got {value!r}"
                )
        if self.high is not None and value > self.high:
            raise ParameterValueError(
                f"parameter {self.name!r} must be <= {self.high}, got {value!r}"
            )
        if self.choices and value not in self.choices:
            raise ParameterValueError(
                f"parameter {self.name!r} must be one of {list(self.choices)}, got {value!r}"
            )
        return value


def robot_schema() -> list[ParamSpec]:
    """``robot.*`` parameters, mirroring snake_model.SnakeParams (paper Section 4 defaults)."""
    from snake_model import SnakeParams

    d = SnakeParams()
    return [
        ParamSpec(
            "robot.n_links", d.n_links, "Number of links (link 1 carries the head).", 3, 1000
        ),
        ParamSpec("robot.m", d.m, "Link mass [kg].", 0.0, None, low_exclusive=True),
        ParamSpec("robot.l", d.l, "HALF link length [m].", 0.0, None, low_exclusive=True),
        ParamSpec(
            "robot.J", d.J, "Link inertia about its centre [kg m^2].", 0.0, None, low_exclusive=True
        ),
        ParamSpec("robot.D_xy", d.D_xy, "Wheel translational friction [kg/s].", 0.0, None),
        ParamSpec("robot.D_theta", d.D_theta, "Link rotational friction [kg m^2/s].", 0.0, None),
        ParamSpec("robot.D_phi", d.D_phi, "Joint friction [kg m^2/s].", 0.0, None),
        ParamSpec(
            "robot.f_max",
            d.f_max,
            "Side force a wheel carries without slipping [N].",
            0.0,
            None,
            low_exclusive=True,
        ),
    ]


def schema_defaults(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Default values of a schema, by name."""
    return {s.name: s.default for s in specs}


def declare(node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare every spec on ``node`` and return the checked values by name.

    Raises ParameterValueError for the first value that breaks its rule (rclpy
    raises its own InvalidParameterValueException for values outside a
    descriptor range). Installs an on-set callback applying the same checks to
    runtime changes.
    """
    by_name = {s.name: s for s in specs}
    values: dict[str, Any] = {}
    for spec in specs:
        param = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        values[spec.name] = spec.check(param.value)

    def on_set(params) -> SetParametersResult:
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            try:
                spec.check(p.value)
            except ParameterValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    return values


def robot_params(values: dict[str, Any]):
    """snake_model.SnakeParams from the ``robot.*`` values of :func:`declare`."""
    from snake_model import SnakeParams

    fields = {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("robot.")}
    return SnakeParams(**fields)
