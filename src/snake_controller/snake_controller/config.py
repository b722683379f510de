"""Frozen, validated configuration of the controllers (``controller:`` of config/controller.yaml).

Every field is checked in ``__post_init__``; a bad value raises
:class:`ControllerConfigError` naming the field, the value and the rule.
Integers are accepted for float fields (YAML ``1`` for ``1.0``) and stored as
float; sequences are stored as tuples so the objects stay hashable.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from snake_model import schema as sc

from .errors import ControllerConfigError, PathError
from .paths import DEFAULT_LOOKAHEAD_M, CirclePath, DesiredPath, LinePath, PolylinePath

__all__ = [
    "ALPHA_M_FRAMES",
    "MEASURES",
    "PATH_KINDS",
    "ControllerConfig",
    "SerpenoidConfig",
    "PathConfig",
    "config_from_mapping",
    "load_controller_config",
]

#: Manipulability measures the head-tracking controller can optimise ("none": alpha_m = 0).
MEASURES = ("proposed", "ordinary", "none")
#: Kinds of desired path.
PATH_KINDS = ("line", "polyline", "circle")
#: Frames of the alpha_m candidate directions: relative to the head velocity, or world-fixed.
ALPHA_M_FRAMES = ("velocity", "world")


@sc.config(key="controller.serpenoid", error=ControllerConfigError, title="controller config")
@dataclasses.dataclass(frozen=True)
class SerpenoidConfig:
    """Hirose's open-loop serpenoid gait tracked by joint PD control (baseline).

        phi_ref_i(t) = a sin(omega t + 2 pi T (i - 1) / n),  i = 1 .. n-1    (eq. 21, erratum 10)
        tau_i = Kp (phi_ref_i - phi_i) + Kd (phi_ref_dot_i - phi_dot_i)

    With phi_j = theta_{j+1} - theta_j and the phase growing with i, a positive
    omega moves the crests of the body wave toward the head, which drives the
    robot tail first; a NEGATIVE omega sends the wave tailward and the robot
    moves head first. The default (omega < 0) moves the paper's robot forward.

    Attributes:
        a_rad: joint amplitude a [rad].
        T_waves: number of body waves along the n links T [-].
        omega_radps: angular frequency omega [rad/s] (< 0 moves head first).
        kp_Nm_per_rad: proportional gain Kp [N m/rad].
        kd_Nms_per_rad: derivative gain Kd [N m s/rad].
        phase0_rad: phase at t = 0 [rad].
    """

    a_rad: float = sc.field(0.3, unit="rad", low=0.0, high=math.pi, high_open=True,
                            description="joint amplitude a", read_only=False)
    T_waves: float = sc.field(1.0, unit="-", low=0.0, low_open=True,
                              description="body waves T along the n links", read_only=False)
    omega_radps: float = sc.field(-0.22, unit="rad/s", low=-100.0, high=100.0,
                                  description="angular frequency omega; < 0 moves head first",
                                  read_only=False)
    kp_Nm_per_rad: float = sc.field(5.0, unit="N m/rad", low=0.0,
                                    description="joint PD proportional gain Kp", read_only=False)
    kd_Nms_per_rad: float = sc.field(0.5, unit="N m s/rad", low=0.0,
                                     description="joint PD derivative gain Kd", read_only=False)
    phase0_rad: float = sc.field(0.0, unit="rad", low=-100.0, high=100.0,
                                 description="phase at t = 0", read_only=False)

    def __post_init__(self) -> None:
        sc.check_fields(self)


@sc.config(key="controller.path", error=ControllerConfigError, title="controller config")
@dataclasses.dataclass(frozen=True)
class PathConfig:
    """The desired head path (see :mod:`snake_controller.paths`).

    Attributes:
        kind: "line", "polyline" or "circle".
        start, direction: line through ``start`` [m] travelled along ``direction``.
        points: polyline waypoints [[x, y], ...] [m] (at least 2).
        center, radius_m, ccw: circle centre [m], radius [m], counter-clockwise travel.
    """

    kind: str = sc.field("line", choices=PATH_KINDS, description="kind of path")
    start: tuple[float, float] = sc.field((0.0, 0.0), kind="floats", length=2, unit="m",
                                          description="line: a point of the line")
    direction: tuple[float, float] = sc.field((1.0, 0.0), kind="floats", length=2, unit="-",
                                              description="line: direction of travel")
    points: tuple[tuple[float, float], ...] = sc.field(
        (), kind="pairs", unit="m", description="polyline: waypoints [[x, y], ...], at least 2")
    center: tuple[float, float] = sc.field((0.0, 0.0), kind="floats", length=2, unit="m",
                                           description="circle: centre")
    radius_m: float = sc.field(5.0, unit="m", low=0.0, low_open=True,
                               description="circle: radius")
    ccw: bool = sc.field(True, description="circle: travel counter-clockwise")

    def __post_init__(self) -> None:
        sc.check_fields(self)
        try:
            self.build()
        except PathError as exc:
            raise ControllerConfigError(f"path ({self.kind}): {exc}") from exc

    def build(self) -> DesiredPath:
        """The path object this configuration describes."""
        if self.kind == "line":
            return LinePath(self.start, self.direction)
        if self.kind == "polyline":
            return PolylinePath(self.points)
        return CirclePath(self.center, self.radius_m, self.ccw)


@sc.config(key="controller", error=ControllerConfigError, title="controller config")
@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Configuration of the head-tracking controller (paper Section 4) and its baselines.

    Control law (eqs. 22-24; docs/model.md, open choice "the alpha_m search"):

        alpha_t = k (v_t - r_dot),   |v_t| = v toward the path (look-ahead guidance)   (22)
        alpha   = w_t alpha_t + w_m alpha_m,   w_m = c |r_dot| / v                      (23)
        tau     = (F^T E)^+ [M~ alpha + (C~ + D~) r_dot]                                (24)

    alpha_m (norm ``alpha_m_norm_mps2``) is the best of ``n_directions`` evenly
    spaced directions, each scored by sigma2 of ``measure`` at the posture
    predicted ``horizon_s`` ahead by ``rollout_steps`` RK4 steps of
    theta_dot = F(theta) r_dot with r_ddot held at w_t alpha_t + w_m alpha_m.
    The directions start at the head velocity's direction (``alpha_m_frame``
    "velocity") or at the world +x axis ("world").

    Attributes:
        k_per_s: velocity gain k of eq. (22) [1/s].
        v_mps: desired head speed v = |v_t| [m/s].
        w_t: weight of alpha_t in eq. (23) [-].
        c_wm: c in w_m = c |r_dot| / v [-].
        measure: "proposed" (side force, eq. 20), "ordinary" (eq. 13) or "none" (alpha_m = 0).
        n_directions: number K of candidate directions of alpha_m [-].
        alpha_m_frame: "velocity" (candidates relative to r_dot) or "world" (world-fixed).
        horizon_s: rollout horizon H [s].
        rollout_steps: RK4 steps over the horizon [-].
        alpha_m_norm_mps2: |alpha_m| [m/s^2].
        lookahead_m: look-ahead distance L of the guidance law [m].
        tau_max_Nm: per-joint torque limit |tau_j| <= tau_max [N m], or None (no limit).
        rcond: relative eigenvalue cut-off of (F^T E)^+ in eq. (24) [-].
        pinv_rcond: relative cut-off of X^+ in eq. (19) (sigma of the proposed measure) [-].
        control_rate_hz: rate at which a node calls ``compute`` [Hz] (the core itself is
            memoryless; the rate is recorded here so the node and the simulator agree).
        plugin_config: path of a YAML or JSON file with a controller plugin's own settings
            ("" = none), handed to the plugin unchanged in every host; the built-in kinds
            ignore it (:func:`snake_controller.plugins.load_plugin_settings`, docs/plugins.md).
        serpenoid: the serpenoid baseline (:class:`SerpenoidConfig`).
        path: the desired path (:class:`PathConfig`).
    """

    k_per_s: float = sc.field(1.0, unit="1/s", low=0.0, low_open=True,
                              description="velocity gain k of eq. (22)", read_only=False)
    v_mps: float = sc.field(0.35, unit="m/s", low=0.0, low_open=True,
                            description="desired head speed v = |v_t|", read_only=False)
    w_t: float = sc.field(1.0, unit="-", low=0.0, description="weight of alpha_t in eq. (23)",
                          read_only=False)
    c_wm: float = sc.field(0.3, unit="-", low=0.0, description="c in w_m = c |r_dot| / v",
                           read_only=False)
    measure: str = sc.field("proposed", choices=MEASURES,
                            description="manipulability measure: proposed (side force, "
                                        "eq. 20), ordinary (eq. 13), none (alpha_m = 0)")
    n_directions: int = sc.field(16, unit="-", low=2, high=360,
                                 description="candidate directions K of alpha_m", read_only=False)
    alpha_m_frame: str = sc.field("velocity", choices=ALPHA_M_FRAMES,
                                  description="frame of the alpha_m candidate directions: "
                                              "velocity (start at r_dot), world (start at +x)")
    horizon_s: float = sc.field(0.5, unit="s", low=0.0, low_open=True, high=60.0,
                                description="rollout horizon H of the alpha_m search",
                                read_only=False)
    rollout_steps: int = sc.field(5, unit="-", low=1, high=10000,
                                  description="RK4 steps over the horizon", read_only=False)
    alpha_m_norm_mps2: float = sc.field(1.0, unit="m/s^2", low=0.0, low_open=True,
                                        description="|alpha_m|", read_only=False)
    lookahead_m: float = sc.field(DEFAULT_LOOKAHEAD_M, unit="m", low=0.0, low_open=True,
                                  description="look-ahead distance L of the guidance law",
                                  read_only=False)
    tau_max_Nm: float | None = sc.field(None, kind="float", unit="N m", low=0.0, low_open=True,
                                        nullable=True, ros_none=0.0, none_means="no limit",
                                        description="per-joint torque limit |tau_j| <= tau_max",
                                        read_only=False)
    rcond: float = sc.field(1e-10, unit="-", low=0.0, high=1.0, high_open=True,
                            description="relative eigenvalue cut-off of (F^T E)^+ in eq. (24)")
    pinv_rcond: float = sc.field(1e-10, unit="-", low=0.0, high=1.0, high_open=True,
                                 description="relative cut-off of X^+ in eq. (19)")
    control_rate_hz: float = sc.field(100.0, unit="Hz", low=0.0, low_open=True, ros=False,
                                      description="rate at which a node calls compute")
    plugin_config: str = sc.field("", description="a controller plugin's settings: path of a "
                                                  "YAML or JSON file it reads (empty: none; the "
                                                  "built-in kinds ignore it; docs/plugins.md)")
    serpenoid: SerpenoidConfig = sc.section(
        SerpenoidConfig, description="baseline: joint PD to phi_ref_i = "
                                     "a sin(omega t + phase0 + 2 pi T (i-1)/n)")
    path: PathConfig = sc.section(PathConfig, description="desired head path")

    def __post_init__(self) -> None:
        sc.check_fields(self)

    def replace(self, **changes: Any) -> ControllerConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def config_from_mapping(data: Mapping[str, Any], *, source: str = "mapping") -> ControllerConfig:
    """Build a :class:`ControllerConfig` from a mapping (nested ``serpenoid`` / ``path``).

    Unknown keys are an error; missing keys take their defaults.
    """
    return sc.from_mapping(ControllerConfig, data, source=source)


def load_controller_config(path: str | Path, *, section: str = "controller") -> ControllerConfig:
    """Read the ``section`` (default ``controller``) of a YAML file as a ControllerConfig.

    Raises :class:`ControllerConfigError` when the file cannot be read, the
    section is missing or not a mapping, or a value breaks its rule.
    """
    return sc.load_section(ControllerConfig, path, section)
