"""Pure controller core of the wheeled snake (no rclpy): head tracking with manipulability.

Control law of Section 4 of Date, Hoshi and Sampei, with the choices the paper
leaves open (NOTES) made explicit and configurable in :class:`ControllerConfig`:

    v_t     = v * guidance(r)              look-ahead point on the path (paths.py)
    alpha_t = k (v_t - r_dot)                                                    (22)
    alpha_m = argmax over K directions of sigma2(theta(H), r_dot(H))   (search.py)
    alpha   = w_t alpha_t + w_m alpha_m,   w_m = c |r_dot| / v                   (23)
    tau     = (F^T E)^+ [M~ alpha + (C~ + D~) r_dot]                             (24)
    tau_j   = clip(tau_j, -tau_max, tau_max)   (optional; clipped joints counted)

Regularisation (never NaN or inf):

* (F^T E)^+ of eq. (24) is the minimum-norm inverse through the 2x2
  (F^T E)(F^T E)^T, inverted on eigenvalues above ``rcond`` times the largest
  (straight / single-arc postures: rank 1, the unrealisable part of alpha is
  dropped); ``ControlOutput.rank`` reports the rank used.
* X^+ of eq. (19) inside the proposed measure uses ``pinv_rcond``; a sigma2
  that is not finite scores -inf in the search and is reported as 0.0.
* w_m = c |r_dot| / v vanishes at rest, so from rest the controller just
  tracks (alpha_m has no effect until the head moves).

``make_controller(kind, params, config, path)`` builds the head-tracking
controller for kind "proposed", "ordinary" or "none" (the measure of the
search; "none" is head tracking without the manipulability term) and the
serpenoid open-loop baseline for kind "serpenoid"
(:mod:`snake_controller.baselines`). All share
``compute(t_s, theta, r, r_dot) -> ControlOutput``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from snake_model import SnakeParams, StateError

from .config import (
    MEASURES,
    ControllerConfig,
    PathConfig,
    SerpenoidConfig,
    config_from_mapping,
    load_controller_config,
)
from .errors import ControllerConfigError, ControllerError, PathError
from .paths import CirclePath, DesiredPath, LinePath, PolylinePath
from .search import FAST_PATH_TOL, control_step_kernel

__all__ = [
    "CONTROLLER_KINDS",
    "STATUS_OK",
    "STATUS_SATURATED",
    "STATUS_SINGULAR",
    "STATUS_SEARCH_FAILED",
    "STATUS_INVALID_TORQUE",
    "ControlOutput",
    "HeadTrackingController",
    "make_controller",
    "check_state",
    # re-exported so that ``snake_controller.core`` is the one import of a node
    "MEASURES",
    "ControllerConfig",
    "SerpenoidConfig",
    "PathConfig",
    "config_from_mapping",
    "load_controller_config",
    "ControllerError",
    "ControllerConfigError",
    "PathError",
    "DesiredPath",
    "LinePath",
    "PolylinePath",
    "CirclePath",
]

#: Kinds accepted by :func:`make_controller`.
CONTROLLER_KINDS = ("proposed", "ordinary", "none", "serpenoid")

#: Everything nominal.
STATUS_OK = "ok"
#: At least one joint torque was clipped at tau_max (see ``n_saturated``).
STATUS_SATURATED = "saturated"
#: F^T E had rank < 2 at this posture: part of alpha cannot be produced (see ``rank``).
STATUS_SINGULAR = "singular"
#: No alpha_m candidate had a finite score; alpha_m = 0 was used.
STATUS_SEARCH_FAILED = "search_failed"
#: The torque came out non-finite (never observed; guarded): zero torque was sent.
STATUS_INVALID_TORQUE = "invalid_torque"

_MEASURE_CODE = {"none": 0, "ordinary": 1, "proposed": 2}


@dataclass(frozen=True)
class ControlOutput:
    """Result of one control step.

    Attributes:
        tau_Nm: (n-1,) joint torques to apply [N m] (after the torque limit).
        alpha_t: (2,) tracking acceleration of eq. (22) [m/s^2] (zeros for the serpenoid).
        alpha_m: (2,) manipulability acceleration [m/s^2] (zeros for "none"/serpenoid).
        alpha: (2,) commanded head acceleration w_t alpha_t + w_m alpha_m [m/s^2].
        v_t: (2,) desired head velocity [m/s].
        w_m: weight of alpha_m, c |r_dot| / v [-].
        sigma2: sigma2 of the current posture for ``sigma2_measure``.
        sigma2_measure: the measure of ``sigma2``: the searched one, or "proposed"
            for kind "none" and the serpenoid (monitoring only).
        candidate_sigma2: (K,) score of each alpha_m candidate (-inf: not finite);
            empty when no search ran.
        best_index: index of the chosen candidate, -1 when no search ran or it failed.
        cross_track_m: signed cross-track error of the head [m] (left positive).
        n_saturated: number of joints clipped at tau_max.
        rank: rank of F^T E used by eq. (24) (2 normally; -1 for the serpenoid).
        status: the most severe of the STATUS_* constants that applies
            (invalid_torque > search_failed > singular > saturated > ok).
    """

    tau_Nm: np.ndarray
    alpha_t: np.ndarray
    alpha_m: np.ndarray
    alpha: np.ndarray
    v_t: np.ndarray
    w_m: float
    sigma2: float
    sigma2_measure: str
    candidate_sigma2: np.ndarray
    best_index: int
    cross_track_m: float
    n_saturated: int
    rank: int
    status: str


def check_state(params: SnakeParams, t_s, theta, r, r_dot):
    """Validate one controller input; returns float64 copies ``(t, theta, r, r_dot)``.

    Raises :class:`snake_model.StateError` naming the argument for a wrong
    shape or a NaN/inf entry.
    """
    if isinstance(t_s, bool):
        raise StateError(f"t_s must be a finite number [s], got {t_s!r}")
    try:
        t = float(t_s)
    except (TypeError, ValueError):
        raise StateError(f"t_s must be a finite number [s], got {t_s!r}") from None
    if not math.isfinite(t):
        raise StateError(f"t_s must be a finite number [s], got {t_s!r}")
    out = [t]
    for name, value, size, unit in (
        ("theta", theta, params.n_links, "rad"),
        ("r", r, 2, "m"),
        ("r_dot", r_dot, 2, "m/s"),
    ):
        try:
            arr = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise StateError(f"{name} must be a ({size},) array [{unit}], got {value!r}") from None
        if arr.shape != (size,):
            raise StateError(f"{name} must have shape ({size},) [{unit}], got {arr.shape}")
        if not np.isfinite(arr).all():
            raise StateError(f"{name} holds NaN or inf: {arr.tolist()}")
        out.append(arr)
    return tuple(out)


def _status(invalid: bool, search_failed: bool, rank: int, n_sat: int) -> str:
    if invalid:
        return STATUS_INVALID_TORQUE
    if search_failed:
        return STATUS_SEARCH_FAILED
    if rank < 2:
        return STATUS_SINGULAR
    if n_sat > 0:
        return STATUS_SATURATED
    return STATUS_OK


class HeadTrackingController:
    """Head tracking with the manipulability term (eqs. 22-24); see the module docstring.

    Args:
        params: the robot (:class:`snake_model.SnakeParams`).
        config: the controller configuration; ``config.measure`` selects the
            measure of the alpha_m search ("none": alpha_m = 0).
        path: the desired path (default: ``config.path.build()``).
    """

    def __init__(self, params: SnakeParams, config: ControllerConfig | None = None,
                 path: DesiredPath | None = None):
        if not isinstance(params, SnakeParams):
            raise ControllerConfigError(f"params must be a SnakeParams, got {params!r}")
        config = ControllerConfig() if config is None else config
        if not isinstance(config, ControllerConfig):
            raise ControllerConfigError(f"config must be a ControllerConfig, got {config!r}")
        if path is None:
            path = config.path.build()
        if not isinstance(path, DesiredPath):
            raise ControllerConfigError(f"path must be a DesiredPath, got {path!r}")
        self.params = params
        self.config = config
        self.path = path
        self.kind = config.measure
        self._code = _MEASURE_CODE[config.measure]
        self._tau_max = math.inf if config.tau_max_Nm is None else config.tau_max_Nm
        p = params
        self._model = (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi, p.f_max)

    def tracking(self, r: np.ndarray, r_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(v_t, alpha_t)``: desired velocity [m/s] and eq. (22) [m/s^2] (validated r, r_dot)."""
        cfg = self.config
        v_t = cfg.v_mps * self.path.guidance(r, cfg.lookahead_m)
        return v_t, cfg.k_per_s * (v_t - r_dot)

    def compute(self, t_s, theta, r, r_dot) -> ControlOutput:
        """Joint torques for the state (theta (n,) [rad], r (2,) [m], r_dot (2,) [m/s]).

        ``t_s`` [s] is validated but unused (the law is time invariant).
        Raises :class:`snake_model.StateError` for a malformed or non-finite input.
        """
        _, theta, r, r_dot = check_state(self.params, t_s, theta, r, r_dot)
        cfg = self.config
        v_t, alpha_t = self.tracking(r, r_dot)
        w_m = cfg.c_wm * math.hypot(r_dot[0], r_dot[1]) / cfg.v_mps
        m, l, J, D_xy, D_theta, D_phi, f_max = self._model
        sig = np.empty(cfg.n_directions if self._code else 0)
        tau, amx, amy, idx, rank, n_sat, s2, _ = control_step_kernel(
            theta, r_dot[0], r_dot[1], alpha_t[0], alpha_t[1], cfg.w_t, w_m,
            cfg.alpha_m_norm_mps2, cfg.n_directions, cfg.horizon_s, cfg.rollout_steps,
            m, l, J, D_xy, D_theta, D_phi, f_max, cfg.rcond, cfg.pinv_rcond, FAST_PATH_TOL,
            self._code, self._tau_max, sig,
        )
        invalid = not np.isfinite(tau).all()
        if invalid:  # guarded, never observed: send no torque rather than NaN
            tau = np.zeros(self.params.n_joints)
        alpha_m = np.array([amx, amy])
        return ControlOutput(
            tau_Nm=tau,
            alpha_t=alpha_t,
            alpha_m=alpha_m,
            alpha=cfg.w_t * alpha_t + w_m * alpha_m,
            v_t=v_t,
            w_m=w_m,
            sigma2=float(s2),
            sigma2_measure="proposed" if self._code == 0 else cfg.measure,
            candidate_sigma2=sig,
            best_index=int(idx),
            cross_track_m=self.path.cross_track_error(r),
            n_saturated=int(n_sat),
            rank=int(rank),
            status=_status(invalid, self._code != 0 and idx < 0, int(rank), int(n_sat)),
        )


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
        from .baselines import SerpenoidController

        return SerpenoidController(params, config, path)
    raise ControllerConfigError(f"controller kind must be one of {CONTROLLER_KINDS}, got {kind!r}")
