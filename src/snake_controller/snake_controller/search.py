"""Compiled alpha_m search and control step of the head-tracking controller.

The paper says only that alpha_m, the constant-norm head acceleration that
"improves the manipulability", "is searched by a computing". The search used
here (docs/model.md, open choice "the alpha_m search"):

1. Candidates: K directions evenly spaced over the circle, starting at psi:

       alpha_m,c = A (cos(psi + 2 pi c / K), sin(psi + 2 pi c / K)),  c = 0 .. K-1,
       A = |alpha_m| [m/s^2].

   In the velocity frame (the default) psi = atan2(r_dot_y, r_dot_x), the
   direction of the current head velocity (at rest: the world +x axis), so
   candidate 0 means "speed up", K/2 "brake", K/4 "turn left". In the world
   frame (``world_frame`` true) psi = 0: the candidates are fixed world
   directions, candidate 0 is +x whatever the head does.

2. Rollout: with the head acceleration held at a_c = w_t alpha_t + w_m alpha_m,c
   over the horizon H, the head velocity is r_dot(t) = r_dot + a_c t and the
   no-sideslip constraint gives the posture exactly by

       theta_dot = F(theta) r_dot(t),   theta(0) = theta,                  (eq. 3, erratum 2)

   integrated with ``steps`` classical RK4 steps of h = H / steps (theta_dot from the
   O(n) head-to-tail recursion, :func:`snake_model.kernels.theta_dot_into`). The
   joint torques that would realise a_c are not needed: any head acceleration
   is realisable when F^T E has rank 2 (eq. 24), so the rollout is kinematic.

3. Score: sigma2 (the smaller semi-axis of the manipulability ellipse, eq. 13
   or eq. 20) of the chosen measure at the predicted state
   (theta(H), r_dot(H)); :func:`snake_model.kernels.sigma_kernel`. A score
   that is not finite (cannot happen with the model's kernels, but guarded)
   counts as -inf. The candidate with the largest score wins; ties go to the
   lowest index (the first strictly larger score wins). If no score is finite
   the search reports index -1 and alpha_m = 0.

A short horizon (H of about 0.5 s, close to greedy ascent of sigma2) behaves
like the paper; long horizons (>= 1-2 s) make the arg-max chatter and favour
braking (docs/model.md). Cost: K (4 steps + 1) O(n) kernel calls, all in one compiled
function with no Python in the loop.

Inverse dynamics (eq. 24) uses
:func:`snake_model.kernels.inverse_dynamics_kernel`, whose 2x2
(F^T E)(F^T E)^T is inverted only on eigenvalues above ``rcond`` times the
largest: at the singular straight or single-arc posture the unrealisable
part of alpha is dropped and tau stays finite.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from snake_model.kernels import inverse_dynamics_kernel, sigma_kernel, theta_dot_into

__all__ = [
    "FAST_PATH_TOL",
    "rollout_kernel",
    "candidate_angles",
    "search_kernel",
    "control_step_kernel",
]

#: Tolerance of the O(n) fast path of the proposed measure (as snake_model.manipulability).
FAST_PATH_TOL = 1e-8


@njit(cache=True)
def _rates(theta, vx, vy, l, out):
    """out[:] = theta_dot = F(theta) (vx, vy) [rad/s]."""
    theta_dot_into(theta, vx, vy, l, out)


@njit(cache=True)
def rollout_kernel(theta0, rdx, rdy, ax, ay, horizon_s, steps, l):
    """Posture theta(H) (n,) after ``steps`` RK4 steps of theta_dot = F(theta)(r_dot + a t).

    Args:
        theta0: (n,) initial link angles [rad].
        rdx, rdy: initial head velocity r_dot [m/s].
        ax, ay: head acceleration a held over the horizon [m/s^2].
        horizon_s: H [s]; steps: number of RK4 steps (h = H / steps).
        l: half link length [m].
    """
    n = theta0.shape[0]
    th = theta0.copy()
    tmp = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    h = horizon_s / steps
    for k in range(steps):
        t = k * h
        _rates(th, rdx + ax * t, rdy + ay * t, l, k1)
        for i in range(n):
            tmp[i] = th[i] + 0.5 * h * k1[i]
        tm = t + 0.5 * h
        _rates(tmp, rdx + ax * tm, rdy + ay * tm, l, k2)
        for i in range(n):
            tmp[i] = th[i] + 0.5 * h * k2[i]
        _rates(tmp, rdx + ax * tm, rdy + ay * tm, l, k3)
        for i in range(n):
            tmp[i] = th[i] + h * k3[i]
        te = t + h
        _rates(tmp, rdx + ax * te, rdy + ay * te, l, k4)
        for i in range(n):
            th[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return th


@njit(cache=True)
def candidate_angles(rdx, rdy, n_dir, world_frame=False):
    """Directions psi + 2 pi c / K (K,) [rad] of the alpha_m candidates.

    psi is the angle of r_dot (0 at rest), or 0 when ``world_frame`` is true.
    """
    if not world_frame and rdx * rdx + rdy * rdy > 0.0:
        psi = math.atan2(rdy, rdx)
    else:
        psi = 0.0
    out = np.empty(n_dir)
    for c in range(n_dir):
        out[c] = psi + 2.0 * math.pi * c / n_dir
    return out


@njit(cache=True)
def search_kernel(theta, rdx, rdy, bx, by, w_m, a_norm, n_dir, horizon_s, steps,
                  m, l, J, D_xy, D_theta, D_phi, f_max, pinv_rcond, fast_tol, proposed,
                  sig2_out, world_frame=False):
    """Best candidate of the alpha_m search (module docstring).

    Args:
        bx, by: the tracking part w_t alpha_t of the held acceleration [m/s^2].
        w_m: weight of alpha_m [-]; a_norm: |alpha_m| [m/s^2].
        sig2_out: (K,) filled with each candidate's score (-inf when not finite).
        world_frame: candidates at fixed world directions instead of relative to r_dot.

    Returns ``(index, alpha_m_x, alpha_m_y)``; index -1 and alpha_m = 0 when no
    score is finite.
    """
    ang = candidate_angles(rdx, rdy, n_dir, world_frame)
    best = -1
    best_s = -np.inf
    for c in range(n_dir):
        amx = a_norm * math.cos(ang[c])
        amy = a_norm * math.sin(ang[c])
        ax = bx + w_m * amx
        ay = by + w_m * amy
        th = rollout_kernel(theta, rdx, rdy, ax, ay, horizon_s, steps, l)
        ok = True
        for i in range(th.shape[0]):
            if not math.isfinite(th[i]):
                ok = False
                break
        s2 = -np.inf
        if ok:
            res = sigma_kernel(th, rdx + ax * horizon_s, rdy + ay * horizon_s, m, l, J, D_xy,
                               D_theta, D_phi, f_max, pinv_rcond, fast_tol, proposed)
            if math.isfinite(res[1]):
                s2 = res[1]
        sig2_out[c] = s2
        if s2 > best_s:
            best_s = s2
            best = c
    if best < 0:
        return -1, 0.0, 0.0
    return best, a_norm * math.cos(ang[best]), a_norm * math.sin(ang[best])


@njit(cache=True)
def control_step_kernel(theta, rdx, rdy, atx, aty, w_t, w_m, a_norm, n_dir, horizon_s, steps,
                        m, l, J, D_xy, D_theta, D_phi, f_max, rcond, pinv_rcond, fast_tol,
                        measure_code, tau_max, sig2_out, world_frame=False):
    """One control step: alpha_m search, eq. (23), eq. (24), torque limit, current sigma2.

    Args:
        atx, aty: alpha_t of eq. (22) [m/s^2].
        measure_code: 0 = none (no search, alpha_m = 0), 1 = ordinary, 2 = proposed.
        tau_max: per-joint torque limit [N m] (<= 0 or inf: no limit).
        sig2_out: (K,) candidate scores (untouched when measure_code == 0).
        world_frame: alpha_m candidates in the world frame (default: relative to r_dot).

    Returns ``(tau (n-1,), alpha_m_x, alpha_m_y, index, rank, n_saturated, sigma2_now,
    n_clamped_now)``; sigma2_now is sigma2 at (theta, r_dot) of the searched measure (the
    proposed one when measure_code == 0), 0.0 if it were not finite.
    """
    bx = w_t * atx
    by = w_t * aty
    amx = 0.0
    amy = 0.0
    idx = -1
    if measure_code != 0:
        idx, amx, amy = search_kernel(theta, rdx, rdy, bx, by, w_m, a_norm, n_dir, horizon_s,
                                      steps, m, l, J, D_xy, D_theta, D_phi, f_max, pinv_rcond,
                                      fast_tol, measure_code == 2, sig2_out, world_frame)
    ax = bx + w_m * amx
    ay = by + w_m * amy
    tau, rank = inverse_dynamics_kernel(theta, rdx, rdy, ax, ay, m, l, J, D_xy, D_theta, D_phi,
                                        rcond)
    n_sat = 0
    if tau_max > 0.0 and math.isfinite(tau_max):
        for j in range(tau.shape[0]):
            if tau[j] > tau_max:
                tau[j] = tau_max
                n_sat += 1
            elif tau[j] < -tau_max:
                tau[j] = -tau_max
                n_sat += 1
    res = sigma_kernel(theta, rdx, rdy, m, l, J, D_xy, D_theta, D_phi, f_max, pinv_rcond,
                       fast_tol, measure_code != 1)
    s2 = res[1]
    if not math.isfinite(s2):
        s2 = 0.0
    return tau, amx, amy, idx, rank, n_sat, s2, res[4]
