"""The setup of an offline experiment: robot, simulator and controller settings.

:func:`load_experiment_setup` reads one YAML file with optional ``robot:``, ``sim:`` and
``controller:`` sections, each through its package's loader
(:func:`snake_model.params_from_mapping`, :func:`snake_sim.core.sim_config_from_mapping`,
:func:`snake_controller.config.config_from_mapping`), into an :class:`ExperimentSetup`;
:func:`setup_from_mapping` does the same for a document already in memory (a sweep point),
with the same checks and messages.

The open choices of the paper's Section 4 (docs/model.md) are all keys of that document:
``controller.alpha_m_frame`` (candidates relative to r_dot or world-fixed),
``controller.horizon_s``, ``lookahead_m``, ``alpha_m_norm_mps2``, ``n_directions``, and the
start: ``sim.initial.serpenoid_a_rad`` / ``serpenoid_T`` (the near-straight start
phi_i = eps sin(2 pi (i-1)/n) is a = eps, T = 1) and ``sim.initial.head_velocity_mps``
(``[0.0, 0.0]``: the head at rest).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from snake_controller.config import ControllerConfig, config_from_mapping
from snake_model import SnakeParams, params_from_mapping
from snake_model import schema as sc
from snake_sim.core import SimConfig, sim_config_from_mapping

from .errors import ExperimentError
from .jsonutil import jsonable

__all__ = [
    "CONFIG_SECTIONS",
    "RATE_RTOL",
    "ExperimentSetup",
    "load_experiment_setup",
    "setup_from_mapping",
]

#: Top-level sections a ``--config`` file may hold (each optional).
CONFIG_SECTIONS = ("robot", "sim", "controller")
#: Relative tolerance of "the controller rate matches the simulator's control period".
RATE_RTOL = 1e-9


@dataclass(frozen=True)
class ExperimentSetup:
    """Everything a run needs besides the controller kind and the duration.

    Attributes:
        params: the robot (``robot:`` section, :func:`snake_model.load_params`).
        sim: the simulator settings (``sim:`` section, :func:`snake_sim.core.load_sim_config`).
        controller: the controller settings (``controller:`` section,
            :func:`snake_controller.config.load_controller_config`); its
            ``measure`` is replaced by the kind of each run.
        source: the config file the setup came from, or None (all defaults).
    """

    params: SnakeParams = dataclasses.field(default_factory=SnakeParams)
    sim: SimConfig = dataclasses.field(default_factory=SimConfig)
    controller: ControllerConfig = dataclasses.field(default_factory=ControllerConfig)
    source: str | None = None

    def __post_init__(self) -> None:
        for name, cls in (("params", SnakeParams), ("sim", SimConfig),
                          ("controller", ControllerConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ExperimentError(
                    f"setup.{name} must be a {cls.__name__}, got {getattr(self, name)!r}"
                )
        period = self.sim.control_period_s
        rate_period = 1.0 / self.controller.control_rate_hz
        if abs(rate_period - period) > RATE_RTOL * period:
            raise ExperimentError(
                f"controller.control_rate_hz = {self.controller.control_rate_hz!r} Hz does not "
                f"match sim.control_period_s = {period!r} s (the controller runs once per "
                "control period): set control_rate_hz = 1 / control_period_s"
            )

    def as_dict(self) -> dict[str, Any]:
        """The parameters used, JSON-ready (tuples become lists)."""
        return {
            "robot": self.params.as_dict(),
            "sim": jsonable(dataclasses.asdict(self.sim)),
            "controller": jsonable(dataclasses.asdict(self.controller)),
            "config_file": self.source,
        }


def load_experiment_setup(path: str | Path | None = None, *,
                          n_links: int | None = None) -> ExperimentSetup:
    """The setup from a YAML file with optional ``robot:``, ``sim:``, ``controller:`` sections.

    Each present section is read by its package's loader (same format as
    config/robot.yaml, config/sim.yaml, config/controller.yaml); a missing
    section takes the defaults. ``n_links`` (when given) overrides
    ``robot.n_links``. Raises :class:`ExperimentError` for an unreadable file or
    an unknown top-level key, and the loaders' errors (ParameterError,
    SimConfigError, ControllerConfigError: all ValueError) for bad values.
    """
    if path is None:
        return setup_from_mapping({}, source=None, n_links=n_links)
    data = sc.read_yaml(path, ExperimentError, "experiment config")
    return setup_from_mapping(data, source=str(path), n_links=n_links)


def setup_from_mapping(data: Any, *, source: str | None = "mapping",
                       n_links: int | None = None) -> ExperimentSetup:
    """The setup from a document with optional ``robot:``, ``sim:``, ``controller:`` sections.

    Each present section is read by its package's loader (a section that is null takes
    the defaults, as in a file); ``n_links`` (when given) overrides ``robot.n_links``.
    ``source`` names the document in messages and becomes ``ExperimentSetup.source``.
    Raises :class:`ExperimentError` when ``data`` is not a mapping or holds an unknown
    top-level key, and the loaders' errors (ParameterError, SimConfigError,
    ControllerConfigError: all ValueError, naming the dotted key) for bad values.
    """
    where = "mapping" if source is None else source
    if not isinstance(data, Mapping):
        raise ExperimentError(
            f"experiment config {where!r} must hold a mapping with optional sections "
            f"{list(CONFIG_SECTIONS)}, got {type(data).__name__}"
        )
    unknown = sorted(str(k) for k in set(data) - set(CONFIG_SECTIONS))
    if unknown:
        raise ExperimentError(
            f"unknown top-level key(s) {unknown} in {where!r}; known: {list(CONFIG_SECTIONS)}"
        )
    params, sim, ctl = SnakeParams(), SimConfig(), ControllerConfig()
    quoted = repr(where)

    def section(name: str) -> Any:
        value = data[name]
        return {} if value is None else value

    if "robot" in data:
        params = params_from_mapping(section("robot"), source=quoted)
    if "sim" in data:
        sim = sim_config_from_mapping(section("sim"), source=quoted)
    if "controller" in data:
        ctl = config_from_mapping(section("controller"), source=quoted)
    if n_links is not None:
        params = params.replace(n_links=n_links)
    setup = ExperimentSetup(params, sim, ctl, source)
    setup.sim.initial.theta(params.n_links)  # a posture of the wrong length fails here, clearly
    return setup
