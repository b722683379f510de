"""The compiled copy of the layouts for one robot's step (numba): what the env runs per step.

:func:`clip_action` and :func:`step_terms` compute, in one compiled call each, what
:mod:`snake_gym.layout`'s free functions compute with several numpy calls: the clipped torque,
and after the physics the observation (:func:`snake_gym.layout.observe`), the progress and
the costs of the reward (:func:`snake_gym.layout.reward`) and the divergence test
(:func:`snake_gym.layout.divergence`, as a code; its text comes from that function). The
formulas and their order of operations are those of the layout module; the observation and
the progress are bit-equal to it, the costs equal to rounding (numpy's mean sums pairwise),
which test/test_gym_env.py holds. One numpy call costs about 1-3 us here, so the layout's
dozen calls per step would cost about as much as the physics itself.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["DIVERGED_JOINT", "DIVERGED_NON_FINITE", "DIVERGED_SPEED", "clip_action",
           "step_terms"]

#: Codes of :func:`step_terms`'s divergence test (0: none), in the layout's order of tests.
DIVERGED_NON_FINITE = 1
DIVERGED_SPEED = 2
DIVERGED_JOINT = 3


@njit(cache=True)
def clip_action(a: np.ndarray, tau_max: float, out: np.ndarray) -> bool:
    """out = clip(a, -tau_max, tau_max); False (out untouched) if ``a`` holds NaN or inf."""
    for j in range(a.shape[0]):
        if not math.isfinite(a[j]):
            return False
    for j in range(a.shape[0]):
        out[j] = min(max(a[j], -tau_max), tau_max)
    return True


@njit(cache=True)
def step_terms(theta: np.ndarray, phi_dot: np.ndarray, r: np.ndarray, r_dot: np.ndarray,
               f: np.ndarray, tau: np.ndarray, goal: np.ndarray, consts: np.ndarray,
               obs: np.ndarray) -> tuple[float, float, float, int]:
    """Observation into ``obs``; returns (s(r) [m], side-force cost [m], torque cost [m],
    divergence code).

    ``goal`` = (origin_x, origin_y, u_x, u_y) of the goal line; ``consts`` = (lookahead L
    [m], f_ref [N], tau_max [N m], T_c w_f [m], T_c w_tau [m], max head speed [m/s], max
    joint angle [rad]). The observation is written even for a state that diverges.
    """
    n = theta.shape[0]
    ok = True
    for i in range(n):
        if not math.isfinite(theta[i]):
            ok = False
    for i in range(2):
        if not (math.isfinite(r[i]) and math.isfinite(r_dot[i])):
            ok = False
    phi_max = 0.0
    for j in range(n - 1):
        phi = theta[j + 1] - theta[j]
        obs[j] = phi
        obs[n - 1 + j] = phi_dot[j]
        phi_max = max(phi_max, abs(phi))
    c, s = math.cos(theta[0]), math.sin(theta[0])
    vx, vy = r_dot[0], r_dot[1]
    ux, uy = goal[2], goal[3]
    progress = (r[0] - goal[0]) * ux + (r[1] - goal[1]) * uy
    ahead = progress + consts[0]
    dx = (goal[0] + ahead * ux) - r[0]
    dy = (goal[1] + ahead * uy) - r[1]
    k = 2 * (n - 1)
    obs[k] = c * vx + s * vy
    obs[k + 1] = -s * vx + c * vy
    obs[k + 2] = c * dx + s * dy
    obs[k + 3] = -s * dx + c * dy
    side = 0.0
    for i in range(n):
        q = f[i] / consts[1]
        side += q * q
    torque = 0.0
    for j in range(n - 1):
        q = tau[j] / consts[2]
        torque += q * q
    code = 0
    if not ok:
        code = DIVERGED_NON_FINITE
    elif math.hypot(vx, vy) > consts[5]:
        code = DIVERGED_SPEED
    elif phi_max > consts[6]:
        code = DIVERGED_JOINT
    return progress, consts[3] * (side / n), consts[4] * (torque / (n - 1)), code
