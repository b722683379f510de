"""Straightforward dense reference of the control step (tests' cross-check, benchmark baseline).

The same algorithm as :mod:`snake_controller.search` (same candidate
directions, same RK4 rollout, same scoring, same tie rule), written the
obvious way with the dense matrices of :mod:`snake_model.dense`: F = -A^-1 B
by a dense solve at every RK4 stage, sigma2 by an SVD of the manipulability
matrix built from M, C, D, X and ``pinv(X)``, and eq. (24) with
``pinv(F^T E)``. It is slow (tens of ms per step at n = 10) and exists only to
show that the compiled version computes the same thing, and how much faster.

Regularisation differs in one detail: ``np.linalg.pinv(F^T E, rcond)`` cuts
singular values below rcond * s_max, the compiled eq. (24) cuts eigenvalues
of (F^T E)(F^T E)^T below rcond * lambda_max; both give the same torques at
every posture where F^T E is not near rank loss.
"""

from __future__ import annotations

import math

import numpy as np

from snake_model import SnakeParams
from snake_model import dense as D

from .config import ControllerConfig
from .contract import ControlOutput, check_state, control_status
from .core import HeadTrackingController
from .paths import DesiredPath

__all__ = ["dense_rollout", "dense_search", "DenseReferenceController"]


def dense_rollout(params: SnakeParams, theta, r_dot, a, horizon_s: float, steps: int) -> np.ndarray:
    """theta(H) (n,) by RK4 of theta_dot = F(theta)(r_dot + a t), F by a dense solve (eq. 3)."""
    th = np.array(theta, dtype=float)
    r_dot = np.asarray(r_dot, dtype=float)
    a = np.asarray(a, dtype=float)
    h = horizon_s / steps

    def rate(x, t):
        return D.F_matrix(params, x) @ (r_dot + a * t)

    for k in range(steps):
        t = k * h
        k1 = rate(th, t)
        k2 = rate(th + 0.5 * h * k1, t + 0.5 * h)
        k3 = rate(th + 0.5 * h * k2, t + 0.5 * h)
        k4 = rate(th + h * k3, t + h)
        th = th + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return th


def dense_search(params: SnakeParams, config: ControllerConfig, theta, r_dot, base_accel,
                 w_m: float):
    """``(index, alpha_m (2,), scores (K,))`` of the alpha_m search, dense (see module docstring).

    ``base_accel`` is w_t alpha_t [m/s^2]; the measure is ``config.measure`` (not "none").
    """
    r_dot = np.asarray(r_dot, dtype=float)
    base_accel = np.asarray(base_accel, dtype=float)
    K = config.n_directions
    psi = math.atan2(r_dot[1], r_dot[0]) if r_dot @ r_dot > 0.0 else 0.0
    ang = psi + 2.0 * math.pi * np.arange(K) / K
    dirs = config.alpha_m_norm_mps2 * np.column_stack((np.cos(ang), np.sin(ang)))
    scores = np.full(K, -np.inf)
    for c in range(K):
        a = base_accel + w_m * dirs[c]
        th = dense_rollout(params, theta, r_dot, a, config.horizon_s, config.rollout_steps)
        s2 = D.manipulability(params, th, r_dot + a * config.horizon_s, config.measure,
                              rcond=config.pinv_rcond)[1]
        if np.all(np.isfinite(th)) and math.isfinite(s2):
            scores[c] = s2
    best = -1
    best_s = -np.inf
    for c in range(K):
        if scores[c] > best_s:
            best, best_s = c, scores[c]
    alpha_m = dirs[best].copy() if best >= 0 else np.zeros(2)
    return best, alpha_m, scores


class DenseReferenceController(HeadTrackingController):
    """:class:`HeadTrackingController` with the dense reference step (same outputs, slow)."""

    def __init__(self, params: SnakeParams, config: ControllerConfig | None = None,
                 path: DesiredPath | None = None):
        super().__init__(params, config, path)

    def compute(self, t_s, theta, r, r_dot) -> ControlOutput:
        _, theta, r, r_dot = check_state(self.params, t_s, theta, r, r_dot)
        cfg = self.config
        p = self.params
        v_t, alpha_t = self.tracking(r, r_dot)
        w_m = cfg.c_wm * math.hypot(r_dot[0], r_dot[1]) / cfg.v_mps
        if cfg.measure == "none":
            idx, alpha_m, scores = -1, np.zeros(2), np.empty(0)
        else:
            idx, alpha_m, scores = dense_search(p, cfg, theta, r_dot, cfg.w_t * alpha_t, w_m)
        alpha = cfg.w_t * alpha_t + w_m * alpha_m
        tau = D.inverse_dynamics(p, theta, r_dot, alpha, rcond=cfg.rcond)
        rank = int(np.linalg.matrix_rank(D.reduced_terms(p, theta, r_dot)[3]))
        n_sat = 0
        if cfg.tau_max_Nm is not None:
            n_sat = int(np.count_nonzero(np.abs(tau) > cfg.tau_max_Nm))
            tau = np.clip(tau, -cfg.tau_max_Nm, cfg.tau_max_Nm)
        measure = "proposed" if cfg.measure == "none" else cfg.measure
        s2 = D.manipulability(p, theta, r_dot, measure, rcond=cfg.pinv_rcond)[1]
        return ControlOutput(
            tau_Nm=tau,
            alpha_t=alpha_t,
            alpha_m=alpha_m,
            alpha=alpha,
            v_t=v_t,
            w_m=w_m,
            sigma2=float(s2),
            sigma2_measure=measure,
            candidate_sigma2=scores,
            best_index=int(idx),
            cross_track_m=self.path.cross_track_error(r),
            n_saturated=n_sat,
            rank=rank,
            status=control_status(False, cfg.measure != "none" and idx < 0, rank, n_sat),
        )
