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
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import schema as sc
from .errors import ParameterError

__all__ = ["SnakeParams", "load_params", "params_from_mapping"]


@sc.config(key="robot", error=ParameterError, title="robot parameter")
@dataclasses.dataclass(frozen=True)
class SnakeParams:
    """Immutable model parameters, SI units (declared schema: :mod:`snake_model.schema`).

    Raises :class:`ParameterError` naming the field and the value when a
    value breaks its rule. Integers are accepted for the float fields.
    """

    n_links: int = sc.field(10, unit="-", low=3, high=1000,
                            description="number of links (link 1 carries the head)")
    m: float = sc.field(0.68, unit="kg", low=0.0, low_open=True, description="link mass")
    l: float = sc.field(0.5, unit="m", low=0.0, low_open=True,  # noqa: E741 - the paper's symbol
                        description="HALF link length (links are 2 l long)")
    J: float = sc.field(5.8e-3, unit="kg m^2", low=0.0, low_open=True,
                        description="link moment of inertia about its centre")
    D_xy: float = sc.field(1.0e-3, unit="kg/s", low=0.0,
                           description="wheel translational friction")
    D_theta: float = sc.field(8.4e-3, unit="kg m^2/s", low=0.0,
                              description="link rotational friction")
    D_phi: float = sc.field(0.0, unit="kg m^2/s", low=0.0, description="joint friction")
    f_max: float = sc.field(500.0, unit="N", low=0.0, low_open=True,
                            description="side force a wheel carries without slipping")

    def __post_init__(self) -> None:
        sc.check_fields(self)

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


def params_from_mapping(data: Mapping[str, Any], *, source: str = "mapping") -> SnakeParams:
    """Build :class:`SnakeParams` from a mapping; unknown keys are an error.

    Raises:
        ParameterError: not a mapping, an unknown key (the known ones are listed) or a
            value breaking its rule.
    """
    return sc.from_mapping(SnakeParams, data, source=source)


def load_params(path: str | Path, *, section: str = "robot") -> SnakeParams:
    """Load parameters from a YAML file.

    The file holds a mapping; the robot parameters are read from the key
    ``section`` (default ``robot``) when present, else from the top level.
    Missing fields take their defaults.

    Raises:
        ParameterError: unreadable file, no mapping, unknown key or bad value.
    """
    return sc.load_section(SnakeParams, path, section, required=False)
