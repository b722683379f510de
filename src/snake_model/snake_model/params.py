"""Physical parameters of the wheeled snake (frozen, validated).

Conventions (see the package README / ``docs/model.md``):

* ``n_links`` links, link 1 carries the head.
* ``l`` is the **half** link length [m]: the wheel and centre of mass of a link
  sit ``l`` from each of its joints; joints are ``2 l`` apart.
* ``m`` [kg] and ``J`` [kg m^2] are the mass and the moment of inertia of one
  link about its centre of mass.
* Friction: force ``-D_xy * p_dot_i`` at each wheel [kg/s], torque
  ``-D_theta * theta_dot_i`` on each link [kg m^2/s], torque
  ``-D_phi * phi_dot_j`` in each joint [kg m^2/s].
* ``f_max`` [N] bounds the side (lateral) force a wheel can carry, eq. (18).

Defaults are the values of Section 4 of Date, Hoshi and Sampei.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import ParameterError

__all__ = ["SnakeParams", "load_params", "params_from_mapping"]


@dataclasses.dataclass(frozen=True)
class SnakeParams:
    """Immutable model parameters, SI units.

    Raises :class:`ParameterError` naming the field and the value when a
    value breaks its rule.
    """

    n_links: int = 10
    m: float = 0.68
    l: float = 0.5  # noqa: E741 - the paper's symbol (half link length) [m]
    J: float = 5.8e-3
    D_xy: float = 1.0e-3
    D_theta: float = 8.4e-3
    D_phi: float = 0.0
    f_max: float = 500.0

    def __post_init__(self) -> None:
        n = self.n_links
        if isinstance(n, bool) or not isinstance(n, int) or n < 3:
            raise ParameterError(f"n_links must be an integer >= 3, got {n!r}")
        for name in ("m", "l", "J", "f_max"):
            _check_float(name, getattr(self, name), positive=True)
        for name in ("D_xy", "D_theta", "D_phi"):
            _check_float(name, getattr(self, name), positive=False)
        # Store floats as float (YAML ints such as ``f_max: 500`` are fine).
        for name in ("m", "l", "J", "f_max", "D_xy", "D_theta", "D_phi"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def n_joints(self) -> int:
        """Number of active joints, ``n_links - 1``."""
        return self.n_links - 1

    def replace(self, **changes: Any) -> SnakeParams:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (for YAML/JSON output)."""
        return dataclasses.asdict(self)


def _check_float(name: str, value: Any, *, positive: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    if positive and value <= 0.0:
        raise ParameterError(f"{name} must be > 0, got {value!r}")
    if not positive and value < 0.0:
        raise ParameterError(f"{name} must be >= 0, got {value!r}")


_FIELDS = tuple(f.name for f in dataclasses.fields(SnakeParams))


def params_from_mapping(data: Mapping[str, Any], *, source: str = "mapping") -> SnakeParams:
    """Build :class:`SnakeParams` from a mapping; unknown keys are an error."""
    unknown = sorted(set(data) - set(_FIELDS))
    if unknown:
        raise ParameterError(
            f"unknown robot parameter(s) {unknown} in {source}; known: {list(_FIELDS)}"
        )
    return SnakeParams(**dict(data))


def load_params(path: str | Path, *, section: str = "robot") -> SnakeParams:
    """Load parameters from a YAML file.

    The file holds a mapping; the robot parameters are read from the key
    ``section`` (default ``robot``) when present, else from the top level.
    Missing fields take their defaults.
    """
    import yaml  # local import: only needed for files

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {str(path)!r}: {exc}") from exc
    data = yaml.safe_load(text) or {}
    if not isinstance(data, Mapping):
        raise ParameterError(f"parameter file {str(path)!r} must hold a mapping")
    if section in data:
        data = data[section] or {}
        if not isinstance(data, Mapping):
            raise ParameterError(f"section {section!r} of {str(path)!r} must be a mapping")
    return params_from_mapping(data, source=repr(str(path)))
