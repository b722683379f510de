"""Pure controller core of the wheeled snake (no rclpy): head tracking with manipulability.

Control law of Section 4 of Date, Hoshi and Sampei, with the choices the paper
leaves open (docs/model.md, "Choices the paper leaves open") made explicit and
configurable in :class:`ControllerConfig`:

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

``snake_controller.factory.make_controller(kind, params, config, path)`` builds
this controller for kind "proposed", "ordinary" or "none" (the measure of the
search; "none" is head tracking without the manipulability term) and the
serpenoid open-loop baseline for kind "serpenoid"
(:mod:`snake_controller.baselines`). All keep the contract of
:mod:`snake_controller.contract`: ``compute(t_s, theta, r, r_dot) -> ControlOutput``.
"""

from __future__ import annotations

import math

import numpy as np

from snake_model import SnakeParams

from .config import (
    ALPHA_M_FRAMES,
    MEASURES,
    ControllerConfig,
    PathConfig,
    SerpenoidConfig,
    config_from_mapping,
    load_controller_config,
)
from .contract import (
    STATUS_INVALID_TORQUE,
    STATUS_OK,
    STATUS_SATURATED,
    STATUS_SEARCH_FAILED,
    STATUS_SINGULAR,
    ControllerBase,
    ControlOutput,
    check_state,
    control_status,
)
from .errors import ControllerConfigError, ControllerError, PathError
from .paths import CirclePath, DesiredPath, LinePath, PolylinePath
from .search import FAST_PATH_TOL, control_step_kernel

__all__ = [
    "HeadTrackingController",
    # re-exported from snake_controller.contract and .config, so that a user of the
    # head-tracking law needs one import
    "STATUS_OK",
    "STATUS_SATURATED",
    "STATUS_SINGULAR",
    "STATUS_SEARCH_FAILED",
    "STATUS_INVALID_TORQUE",
    "ControlOutput",
    "check_state",
    "ALPHA_M_FRAMES",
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

_MEASURE_CODE = {"none": 0, "ordinary": 1, "proposed": 2}


class HeadTrackingController(ControllerBase):
    """Head tracking with the manipulability term (eqs. 22-24); see the module docstring.

    Args:
        params: the robot (:class:`snake_model.SnakeParams`).
        config: the controller configuration; ``config.measure`` selects the
            measure of the alpha_m search ("none": alpha_m = 0).
        path: the desired path (default: ``config.path.build()``).
    """

    def __init__(self, params: SnakeParams, config: ControllerConfig | None = None,
                 path: DesiredPath | None = None):
        super().__init__(params, config, path)
        config = self.config
        self.kind = config.measure
        self._code = _MEASURE_CODE[config.measure]
        self._tau_max = math.inf if config.tau_max_Nm is None else config.tau_max_Nm
        self._world_frame = config.alpha_m_frame == "world"
        p = params
        self._model = (p.m, p.l, p.J, p.D_xy, p.D_theta, p.D_phi, p.f_max)

    def tracking(self, r: np.ndarray, r_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(v_t, alpha_t)``: desired velocity [m/s] and eq. (22) [m/s^2] (validated r, r_dot)."""
        v_t, alpha_t, _ = self._tracking(r, r_dot)
        return v_t, alpha_t

    def _tracking(self, r, r_dot) -> tuple[np.ndarray, np.ndarray, float]:
        """``(v_t, alpha_t, cross-track error [m])`` from one closest-point query."""
        cfg = self.config
        direction, cross_track_m = self.path.guidance_and_cross_track(r, cfg.lookahead_m)
        v_t = cfg.v_mps * direction
        return v_t, cfg.k_per_s * (v_t - r_dot), cross_track_m

    def compute(self, t_s, theta, r, r_dot) -> ControlOutput:
        """Joint torques for the state (theta (n,) [rad], r (2,) [m], r_dot (2,) [m/s]).

        ``t_s`` [s] is validated but unused (the law is time invariant).
        Raises :class:`snake_model.StateError` for a malformed or non-finite input.
        """
        _, theta, r, r_dot = check_state(self.params, t_s, theta, r, r_dot)
        v_t, alpha_t, cross_track_m = self._tracking(r, r_dot)
        return self.law(theta, r_dot, alpha_t, v_t=v_t, cross_track_m=cross_track_m)

    def law(self, theta: np.ndarray, r_dot: np.ndarray, alpha_t: np.ndarray, *,
            v_t: np.ndarray | None = None, cross_track_m: float = math.nan,
            candidates: np.ndarray | None = None) -> ControlOutput:
        """Eqs. (23)-(24) for a given tracking term: the alpha_m search, the head acceleration
        alpha = w_t alpha_t + w_m alpha_m with w_m = c_wm |r_dot| / v, and the joint torques.

        :meth:`compute` calls it with eq. (22)'s alpha_t from the path; a monitor with its own
        tracking term (or none: alpha_t = 0) calls it directly and gets the same numbers.
        ``theta`` (n,) [rad], ``r_dot`` (2,) [m/s] and ``alpha_t`` (2,) [m/s^2] must be
        valid (float64, finite: :func:`snake_controller.contract.check_state`); ``v_t`` [m/s]
        and ``cross_track_m`` are only reported. ``candidates`` (n_directions,) receives each
        search direction's sigma2 (allocated when None).
        """
        cfg = self.config
        w_m = cfg.c_wm * math.hypot(r_dot[0], r_dot[1]) / cfg.v_mps
        m, l, J, D_xy, D_theta, D_phi, f_max = self._model
        sig = np.empty(cfg.n_directions if self._code else 0) if candidates is None \
            else candidates
        tau, amx, amy, idx, rank, n_sat, s2, _ = control_step_kernel(
            theta, r_dot[0], r_dot[1], alpha_t[0], alpha_t[1], cfg.w_t, w_m,
            cfg.alpha_m_norm_mps2, cfg.n_directions, cfg.horizon_s, cfg.rollout_steps,
            m, l, J, D_xy, D_theta, D_phi, f_max, cfg.rcond, cfg.pinv_rcond, FAST_PATH_TOL,
            self._code, self._tau_max, sig, self._world_frame,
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
            v_t=np.zeros(2) if v_t is None else v_t,
            w_m=w_m,
            sigma2=float(s2),
            sigma2_measure="proposed" if self._code == 0 else cfg.measure,
            candidate_sigma2=sig,
            best_index=int(idx),
            cross_track_m=cross_track_m,
            n_saturated=int(n_sat),
            rank=int(rank),
            status=control_status(invalid, self._code != 0 and idx < 0, int(rank), int(n_sat)),
        )
