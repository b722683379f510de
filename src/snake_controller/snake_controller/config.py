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

from .errors import ControllerConfigError, PathError
from .paths import DEFAULT_LOOKAHEAD_M, CirclePath, DesiredPath, LinePath, PolylinePath

__all__ = [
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


def _float(owner: str, name: str, value: Any, *, lo: float | None = None, lo_open: bool = True,
           hi: float | None = None, hi_open: bool = True) -> float:
    field = f"{owner}.{name}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ControllerConfigError(f"{field} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ControllerConfigError(f"{field} must be finite, got {value!r}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        rule = ">" if lo_open else ">="
        raise ControllerConfigError(f"{field} must be {rule} {lo}, got {value!r}")
    if hi is not None and (v >= hi if hi_open else v > hi):
        rule = "<" if hi_open else "<="
        raise ControllerConfigError(f"{field} must be {rule} {hi}, got {value!r}")
    return v


def _int(owner: str, name: str, value: Any, *, lo: int) -> int:
    field = f"{owner}.{name}"
    if isinstance(value, bool) or not isinstance(value, int):
        raise ControllerConfigError(f"{field} must be an integer, got {value!r}")
    if value < lo:
        raise ControllerConfigError(f"{field} must be >= {lo}, got {value!r}")
    return int(value)


def _vec2(owner: str, name: str, value: Any) -> tuple[float, float]:
    field = f"{owner}.{name}"
    try:
        seq = tuple(value)
    except TypeError:
        msg = f"{field} must be a pair of numbers [m], got {value!r}"
        raise ControllerConfigError(msg) from None
    if len(seq) != 2:
        raise ControllerConfigError(f"{field} must be a pair of numbers [m], got {value!r}")
    return (_float(owner, f"{name}[0]", seq[0]), _float(owner, f"{name}[1]", seq[1]))


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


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

    a_rad: float = 0.3
    T_waves: float = 1.0
    omega_radps: float = -0.22
    kp_Nm_per_rad: float = 5.0
    kd_Nms_per_rad: float = 0.5
    phase0_rad: float = 0.0

    def __post_init__(self) -> None:
        o = "serpenoid"
        _set(self, "a_rad", _float(o, "a_rad", self.a_rad, lo=0.0, lo_open=False, hi=math.pi))
        _set(self, "T_waves", _float(o, "T_waves", self.T_waves, lo=0.0))
        _set(self, "omega_radps", _float(o, "omega_radps", self.omega_radps))
        _set(self, "kp_Nm_per_rad", _float(o, "kp_Nm_per_rad", self.kp_Nm_per_rad, lo=0.0,
                                           lo_open=False))
        _set(self, "kd_Nms_per_rad", _float(o, "kd_Nms_per_rad", self.kd_Nms_per_rad, lo=0.0,
                                            lo_open=False))
        _set(self, "phase0_rad", _float(o, "phase0_rad", self.phase0_rad))


@dataclasses.dataclass(frozen=True)
class PathConfig:
    """The desired head path (see :mod:`snake_controller.paths`).

    Attributes:
        kind: "line", "polyline" or "circle".
        start, direction: line through ``start`` [m] travelled along ``direction``.
        points: polyline waypoints [[x, y], ...] [m] (at least 2).
        center, radius_m, ccw: circle centre [m], radius [m], counter-clockwise travel.
    """

    kind: str = "line"
    start: tuple[float, float] = (0.0, 0.0)
    direction: tuple[float, float] = (1.0, 0.0)
    points: tuple[tuple[float, float], ...] = ()
    center: tuple[float, float] = (0.0, 0.0)
    radius_m: float = 5.0
    ccw: bool = True

    def __post_init__(self) -> None:
        o = "path"
        if self.kind not in PATH_KINDS:
            raise ControllerConfigError(f"path.kind must be one of {PATH_KINDS}, got {self.kind!r}")
        _set(self, "start", _vec2(o, "start", self.start))
        _set(self, "direction", _vec2(o, "direction", self.direction))
        _set(self, "center", _vec2(o, "center", self.center))
        try:
            pts = tuple(self.points)
        except TypeError:
            raise ControllerConfigError(
                f"path.points must be a list of [x, y] pairs, got {self.points!r}"
            ) from None
        _set(self, "points", tuple(_vec2(o, f"points[{i}]", p) for i, p in enumerate(pts)))
        _set(self, "radius_m", _float(o, "radius_m", self.radius_m, lo=0.0))
        if not isinstance(self.ccw, bool):
            raise ControllerConfigError(f"path.ccw must be true or false, got {self.ccw!r}")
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

    Attributes:
        k_per_s: velocity gain k of eq. (22) [1/s].
        v_mps: desired head speed v = |v_t| [m/s].
        w_t: weight of alpha_t in eq. (23) [-].
        c_wm: c in w_m = c |r_dot| / v [-].
        measure: "proposed" (side force, eq. 20), "ordinary" (eq. 13) or "none" (alpha_m = 0).
        n_directions: number K of candidate directions of alpha_m [-].
        horizon_s: rollout horizon H [s].
        rollout_steps: RK4 steps over the horizon [-].
        alpha_m_norm_mps2: |alpha_m| [m/s^2].
        lookahead_m: look-ahead distance L of the guidance law [m].
        tau_max_Nm: per-joint torque limit |tau_j| <= tau_max [N m], or None (no limit).
        rcond: relative eigenvalue cut-off of (F^T E)^+ in eq. (24) [-].
        pinv_rcond: relative cut-off of X^+ in eq. (19) (sigma of the proposed measure) [-].
        control_rate_hz: rate at which a node calls ``compute`` [Hz] (the core itself is
            memoryless; the rate is recorded here so the node and the simulator agree).
        serpenoid: the serpenoid baseline (:class:`SerpenoidConfig`).
        path: the desired path (:class:`PathConfig`).
    """

    k_per_s: float = 1.0
    v_mps: float = 0.35
    w_t: float = 1.0
    c_wm: float = 0.3
    measure: str = "proposed"
    n_directions: int = 16
    horizon_s: float = 0.5
    rollout_steps: int = 5
    alpha_m_norm_mps2: float = 1.0
    lookahead_m: float = DEFAULT_LOOKAHEAD_M
    tau_max_Nm: float | None = None
    rcond: float = 1e-10
    pinv_rcond: float = 1e-10
    control_rate_hz: float = 100.0
    serpenoid: SerpenoidConfig = dataclasses.field(default_factory=SerpenoidConfig)
    path: PathConfig = dataclasses.field(default_factory=PathConfig)

    def __post_init__(self) -> None:
        o = "controller"
        _set(self, "k_per_s", _float(o, "k_per_s", self.k_per_s, lo=0.0))
        _set(self, "v_mps", _float(o, "v_mps", self.v_mps, lo=0.0))
        _set(self, "w_t", _float(o, "w_t", self.w_t, lo=0.0, lo_open=False))
        _set(self, "c_wm", _float(o, "c_wm", self.c_wm, lo=0.0, lo_open=False))
        if self.measure not in MEASURES:
            raise ControllerConfigError(
                f"controller.measure must be one of {MEASURES}, got {self.measure!r}"
            )
        _set(self, "n_directions", _int(o, "n_directions", self.n_directions, lo=2))
        _set(self, "horizon_s", _float(o, "horizon_s", self.horizon_s, lo=0.0))
        _set(self, "rollout_steps", _int(o, "rollout_steps", self.rollout_steps, lo=1))
        _set(self, "alpha_m_norm_mps2",
             _float(o, "alpha_m_norm_mps2", self.alpha_m_norm_mps2, lo=0.0))
        _set(self, "lookahead_m", _float(o, "lookahead_m", self.lookahead_m, lo=0.0))
        if self.tau_max_Nm is not None:
            _set(self, "tau_max_Nm", _float(o, "tau_max_Nm", self.tau_max_Nm, lo=0.0))
        _set(self, "rcond", _float(o, "rcond", self.rcond, lo=0.0, lo_open=False, hi=1.0))
        _set(self, "pinv_rcond",
             _float(o, "pinv_rcond", self.pinv_rcond, lo=0.0, lo_open=False, hi=1.0))
        _set(self, "control_rate_hz", _float(o, "control_rate_hz", self.control_rate_hz, lo=0.0))
        if isinstance(self.serpenoid, Mapping):
            _set(self, "serpenoid", _sub(SerpenoidConfig, self.serpenoid, "serpenoid"))
        if not isinstance(self.serpenoid, SerpenoidConfig):
            raise ControllerConfigError(
                f"controller.serpenoid must be a SerpenoidConfig or mapping, got {self.serpenoid!r}"
            )
        if isinstance(self.path, Mapping):
            _set(self, "path", _sub(PathConfig, self.path, "path"))
        if not isinstance(self.path, PathConfig):
            raise ControllerConfigError(
                f"controller.path must be a PathConfig or mapping, got {self.path!r}"
            )

    def replace(self, **changes: Any) -> ControllerConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def _sub(cls, data: Mapping[str, Any], section: str):
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ControllerConfigError(
            f"unknown key(s) {unknown} in controller.{section}; known: {known}"
        )
    return cls(**dict(data))


def config_from_mapping(data: Mapping[str, Any], *, source: str = "mapping") -> ControllerConfig:
    """Build a :class:`ControllerConfig` from a mapping (nested ``serpenoid`` / ``path``).

    Unknown keys are an error; missing keys take their defaults.
    """
    if not isinstance(data, Mapping):
        raise ControllerConfigError(f"controller configuration in {source} must be a mapping")
    known = [f.name for f in dataclasses.fields(ControllerConfig)]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ControllerConfigError(
            f"unknown controller key(s) {unknown} in {source}; known: {known}"
        )
    return ControllerConfig(**dict(data))


def load_controller_config(path: str | Path, *, section: str = "controller") -> ControllerConfig:
    """Read the ``section`` (default ``controller``) of a YAML file as a ControllerConfig.

    Raises :class:`ControllerConfigError` when the file cannot be read, the
    section is missing or not a mapping, or a value breaks its rule.
    """
    import yaml  # local import: only needed for files

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ControllerConfigError(f"cannot read controller config {str(path)!r}: {exc}") from exc
    data = yaml.safe_load(text) or {}
    if not isinstance(data, Mapping) or section not in data:
        raise ControllerConfigError(f"{str(path)!r} has no top-level key {section!r}")
    return config_from_mapping(data[section] or {}, source=repr(str(path)))
